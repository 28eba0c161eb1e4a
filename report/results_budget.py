"""The reproduction page's subsection on our step budget: TRPO on the environment's own reward
(``continuous.train --algo rl --reward-from env``, the sweep
``continuous/sweeps/reduced_true_reward.toml``) beside our imitation cells at the same budget and
the paper's WAIL at its own, and how much every committed run was still improving at its end."""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import report.paper_values as pv
from report.results_paper import METHOD_NAMES, OurCell, runs_dir, steps_text

TITLE = "What TRPO reaches on the true reward at our budget, and whether the runs were still improving"


#: the settings of an algo-rl cell on the environment's reward (the sweep tables the frozen
#: reward as a column: ``continuous.sweep.DATA_COLUMNS``)
ENV_REWARD = 'reward_from="env"'


def rl_reference_cells(cells: list[OurCell]) -> dict[str, OurCell]:
    """Per task, the algo-rl cells on the true reward (settings :data:`ENV_REWARD`), pooled
    over files."""
    out: dict[str, list[OurCell]] = {}
    for c in cells:
        if c.method == "rl" and c.settings == ENV_REWARD:
            out.setdefault(c.task, []).append(c)
    return {t: OurCell(t, "rl", cs[0].demos, cs[0].demo_subsample, ENV_REWARD, ", ".join(sorted(
        {c.source for c in cs})), tuple(x for c in cs for x in c.scores), max(c.steps for c in cs))
        for t, cs in out.items()}


def late_gain(metrics: list[dict], expert: float, random: float, frac: float = 0.25) -> float | None:
    r"""How much a run's training return still rose over the last ``frac`` of its steps:
    :math:`(\bar R_\text{end} - \bar R_\text{before}) / (R_E - R_\text{rand})`, with
    :math:`\bar R` the mean of ``train/episode_return`` (the stochastic policy's true return,
    mean of its last 20 episodes) over the iterations in the last 5 % of the steps and over those
    in the 5 % before the last ``frac``. ``metrics``: the rows of a run's ``metrics.jsonl``;
    ``None`` if either window is empty."""
    rows = [(r["steps"], r["train/episode_return"]) for r in metrics
            if r.get("train/episode_return") is not None]
    if not rows:
        return None
    total = rows[-1][0]

    def window(hi):
        v = [x for st, x in rows if hi - 0.05 * total < st <= hi]
        return statistics.fmean(v) if v else None
    end, before = window(total), window((1.0 - frac) * total)
    if end is None or before is None:
        return None
    return (end - before) / (expert - random)


def late_gains(res_dir: Path, task: str, sources: set[str]) -> dict[tuple[str, int, int],
                                                                    list[float]]:
    """:func:`late_gain` of every committed finished run of ``task`` from the result files
    ``sources`` (``X.json``: its runs in ``res_dir/X_runs/``, each with ``metrics.jsonl`` and the
    normalisation of its ``results.json``), by (algo, N, k); BC runs (no training return) and
    runs on other demonstrations are left out."""
    out: dict[tuple[str, int, int], list[float]] = {}
    paths = sorted(p for src in sources for p in runs_dir(res_dir, src).glob("*/results.json"))
    for p in paths:
        res = json.loads(p.read_text())
        cfg = json.loads((p.parent / "config.json").read_text())["config"]
        if cfg.get("env") != task or res.get("algo") == "bc" or cfg.get("demo_file"):
            continue
        ref = res.get("reference") or {}
        if ref.get("expert") is None or ref.get("random") is None:
            continue
        g = late_gain([json.loads(ln) for ln in (p.parent / "metrics.jsonl").read_text().splitlines()
                       if ln.strip()], ref["expert"], ref["random"])
        if g is not None:
            out.setdefault((res["algo"], cfg["demos"], cfg.get("demo_subsample", 1)), []).append(g)
    return out


def budget_section(cells: list[OurCell], f, res_dir: Path | None = None) -> list[str]:
    """The subsection: per task with an RL reference run, TRPO on the true reward against our
    imitation cells of the same step budget (default settings; every N) and the paper's WAIL."""
    ref = rl_reference_cells(cells)
    if not ref:
        return []
    out = [f"\n### {TITLE}\n",
           "`python -m continuous.sweep continuous/sweeps/reduced_true_reward.toml` trains TRPO on the "
           "environment's own reward (`continuous.train --algo rl --reward-from env`: every TRPO setting "
           "of the imitation runs, a random initial policy, no demonstrations) for the imitation runs' "
           "step budget. Its score, on the same normalised scale, is what our policy step reaches on the "
           "true task in that many steps from scratch; an imitation run can exceed it (it starts from "
           "BC, and its learned reward can be easier to climb than the true one). Mean ± std over "
           "seeds; imitation cells with default settings, N (pairs kept per trajectory) as in the "
           "tables above. *Late gain*: how much the training return (the stochastic policy's true "
           "return) still rose over the last quarter of the budget, normalised (`late_gain`: the "
           "last 5 % of the steps against the 5 % before the last quarter), mean over seeds — "
           "clearly above 0 means the run was still improving when the budget ended.\n",
           "| task | steps | TRPO on the true reward | method | ours at the same budget: N = score | "
           "paper (its steps) |",
           "|---|---|---|---|---|---|"]
    text = []
    for task in pv.TASKS:
        if task not in ref:
            continue
        c = ref[task]
        first = True
        for m in ("wail", "gail", "bc"):
            ours = sorted((x for x in cells if x.task == task and x.method == m
                           and not x.settings and (m == "bc" or x.steps == c.steps)),
                          key=lambda x: (x.demo_subsample, x.demos))
            if not ours:
                continue
            paper = ", ".join(f"{d}: {f(pv.paper_normalized(task, m, d).mean)}"
                              for d in pv.paper_demo_counts(task))
            out.append(
                (f"| {task} | {steps_text(c.steps)} | {f(c.mean)} ± {f(c.std)} ({len(c.scores)}) | "
                 if first else "| | | | ")
                + f"{METHOD_NAMES[m]} | "
                + ", ".join(f"{x.demos}{'' if x.demo_subsample == 1 else f' (k = {x.demo_subsample})'}"
                            f": {f(x.mean)}" for x in ours)
                + f" | {paper} ({steps_text(pv.paper_budget(task, m))}) |")
            first = False
        adv = [x for x in cells if x.task == task and x.method in ("wail", "gail")
               and not x.settings and x.steps == c.steps]
        if res_dir is not None:
            # the runs of the cells in the table: the reference's files and the imitation cells'
            gains = late_gains(res_dir, task, {*c.source.split(", "), *(x.source for x in adv)})
            if gains:
                text.append(f"{task}, late gain: " + "; ".join(
                    f"{'TRPO on the true reward' if a == 'rl' else METHOD_NAMES.get(a, a)}"
                    + ("" if a == "rl" else f" N = {n}" + ("" if k == 1 else f" (k = {k})"))
                    + f" {f(statistics.fmean(v))} ({len(v)})"
                    for (a, n, k), v in sorted(gains.items(), key=lambda kv: (kv[0][0] != "rl", kv[0])))
                    + ".")
        if adv:
            best = max(adv, key=lambda x: x.mean)
            text.append(f"{task}: TRPO on the true reward reaches {f(c.mean)} in "
                        f"{steps_text(c.steps)} steps; the best imitation cell at that budget "
                        f"({METHOD_NAMES[best.method]}, N = {best.demos}) {f(best.mean)}, "
                        f"{f(best.mean / c.mean, 2) + ' times that' if c.mean > 0 else '—'}; the paper's "
                        f"WAIL ranges {f(min(pv.paper_normalized(task, 'wail', d).mean for d in pv.paper_demo_counts(task)))}"
                        f"–{f(max(pv.paper_normalized(task, 'wail', d).mean for d in pv.paper_demo_counts(task)))} "
                        f"at {steps_text(pv.paper_budget(task, 'wail'))}.")
    if text:
        out.append("\n" + " ".join(text) + "\n")
    return out
