"""docs/results.md's subsection on the policy step's ceiling at our budget: TRPO on the
environment's own reward (``continuous.train --algo rl --reward-from env``, the sweep
``continuous/sweeps/issue12_rl_ceiling.toml``) beside our imitation cells at the same budget and
the paper's WAIL at its own."""

from __future__ import annotations

import benchmarks.paper_values as pv
from benchmarks.results_paper import METHOD_NAMES, OurCell, steps_text

TITLE = "What TRPO itself reaches at our budget: the policy step's ceiling"


#: the settings of an algo-rl cell on the environment's reward (the sweep tables the frozen
#: reward as a column: ``continuous.sweep.DATA_COLUMNS``)
ENV_REWARD = 'reward_from="env"'


def ceiling_cells(cells: list[OurCell]) -> dict[str, OurCell]:
    """Per task, the algo-rl cells on the true reward (settings :data:`ENV_REWARD`), pooled
    over files."""
    out: dict[str, list[OurCell]] = {}
    for c in cells:
        if c.method == "rl" and c.settings == ENV_REWARD:
            out.setdefault(c.task, []).append(c)
    return {t: OurCell(t, "rl", cs[0].demos, cs[0].demo_subsample, ENV_REWARD, ", ".join(sorted(
        {c.source for c in cs})), tuple(x for c in cs for x in c.scores), max(c.steps for c in cs))
        for t, cs in out.items()}


def budget_ceiling_section(cells: list[OurCell], f) -> list[str]:
    """The subsection: per task with a ceiling run, TRPO on the true reward against our
    imitation cells of the same step budget (default settings; every N) and the paper's WAIL."""
    ceil = ceiling_cells(cells)
    if not ceil:
        return []
    out = [f"\n### {TITLE}\n",
           "`python -m continuous.sweep continuous/sweeps/issue12_rl_ceiling.toml` trains TRPO on the "
           "environment's own reward (`continuous.train --algo rl --reward-from env`: every TRPO setting "
           "of the imitation runs, a random initial policy, no demonstrations) for the imitation runs' "
           "step budget. Its score, on the same normalised scale, is what our policy step reaches on the "
           "true task in that many steps; an imitation run can beat it only through its BC "
           "initialisation. Mean ± std over seeds; imitation cells with default settings, "
           "N (pairs kept per trajectory) as in the tables above.\n",
           "| task | steps | TRPO on the true reward | method | ours at the same budget: N = score | "
           "paper (its steps) |",
           "|---|---|---|---|---|---|"]
    text = []
    for task in pv.TASKS:
        if task not in ceil:
            continue
        c = ceil[task]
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
        if adv:
            best = max(adv, key=lambda x: x.mean)
            text.append(f"{task}: TRPO on the true reward reaches {f(c.mean)} in "
                        f"{steps_text(c.steps)} steps; the best imitation cell at that budget "
                        f"({METHOD_NAMES[best.method]}, N = {best.demos}) {f(best.mean)}, "
                        f"{f(best.mean / c.mean, 2) if c.mean > 0 else '—'} of it; the paper's "
                        f"WAIL ranges {f(min(pv.paper_normalized(task, 'wail', d).mean for d in pv.paper_demo_counts(task)))}"
                        f"–{f(max(pv.paper_normalized(task, 'wail', d).mean for d in pv.paper_demo_counts(task)))} "
                        f"at {steps_text(pv.paper_budget(task, 'wail'))}.")
    if text:
        out.append("\n" + " ".join(text) + "\n")
    return out
