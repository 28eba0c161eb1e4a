"""The survival-trap page: Humanoid WAIL's early survival trap and the absorbing input.

Called by :mod:`report.pages`. Every number comes from committed files: the
probe ``studies/survival_trap/absorbing_input_probe.json`` (:mod:`studies.survival_trap`)
and the ``metrics.jsonl`` / ``results.json`` of the Humanoid WAIL runs of two sweeps, the
default (``reduced_runs/``, DAC's absorbing indicator) and
``humanoid_absorbing_input_runs/`` (the absorbing input at its ground-cost distance).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from continuous._io import read_metrics
from report._format import ci_text, load
from report._format import f as fmt
from report._paths import locate
from report.paired_rows import paired_cells, scores, seed_pairs
from report.paper_values import TASK_NAMES
from report.results_drivers import _verdict

#: task -> arms (label, sweep whose ``NAME_runs/`` hold the runs, absorbing_input); the
#: default arm is reduced.toml's 1-demo WAIL cell of the task
ARMS = {"humanoid": (("indicator 1 (default)", "reduced", "flag"),
                     ("at cost c", "humanoid_absorbing_input", "cost")),
        "hopper": (("indicator 1 (default)", "reduced", "flag"),
                   ("at cost c", "absorbing_input_mujoco", "cost")),
        "walker": (("indicator 1 (default)", "reduced", "flag"),
                   ("at cost c", "absorbing_input_mujoco", "cost"))}
#: the early phase of a 2M-step Humanoid run (40 iterations of 5,120 steps)
EARLY_STEPS = 204_800


def probe_summary(doc: dict, first: int = 25) -> list[dict]:
    """Of the probe file (:mod:`studies.survival_trap`), per (env, seed, input): the first ``first`` iterations' minimum gap, episode length
    at the first and last of them, and the cosines at iteration 1 and ``first``."""
    rows = []
    for r in doc["records"]:
        it = r["iterations"][:first]
        rows.append({"env": r["env"], "seed": r["seed"], "absorbing_input": r["absorbing_input"],
                     "iterations": len(it),
                     "min_gap": min(x["gap_real_minus_abs"] for x in it),
                     "final_gap": it[-1]["gap_real_minus_abs"],
                     "length_first": it[0]["episode_length"],
                     "length_last": it[-1]["episode_length"],
                     "cos_abs_expert": (it[0]["cos_abs_expert"], it[-1]["cos_abs_expert"]),
                     "cos_abs_policy": (it[0]["cos_abs_policy_real"],
                                        it[-1]["cos_abs_policy_real"]),
                     "abs_mass_policy": float(np.mean([x["abs_mass_policy"] for x in it])),
                     "norm_z": (it[0]["norm_z_expert"], it[0]["norm_z_policy"])})
    return rows


def run_dirs(res_dir: Path, sweep: str, task: str = "humanoid", algo: str = "wail",
             absorbing_input: str = "flag") -> dict[int, Path]:
    """seed -> committed run directory of ``task`` / ``algo`` / 1 demo in ``NAME_runs/`` whose
    config has that ``absorbing_input`` (missing field = the indicator) and a metrics file."""
    out: dict[int, Path] = {}
    d = locate(res_dir, f"{sweep}_runs")
    if not d.is_dir():
        return out
    for run in sorted(d.glob(f"{task}__{algo}__d1__s*")):
        cf = run / "config.json"
        if not cf.is_file() or not (run / "metrics.jsonl").is_file():
            continue
        cfg = json.loads(cf.read_text())["config"]
        if cfg.get("absorbing_input", "flag") == absorbing_input:
            out[int(cfg["seed"])] = run
    return out


def run_summary(run: Path) -> dict:
    """What the section reports of one run, from its metrics.jsonl (and results.json if the
    run finished): the early minimum of the real-minus-absorbing potential gap and of the
    episode length, the last step at which the gap was negative, the final length (mean of the
    last 10 iterations) and the final normalised score."""
    recs = read_metrics(run)
    early = [r for r in recs if r["steps"] <= EARLY_STEPS]
    gaps = [(r["steps"], r["wail/abs_potential_gap"]) for r in recs
            if r.get("wail/abs_potential_gap") is not None]
    neg = [s for s, g in gaps if g < 0]
    lens = [r["train/episode_length"] for r in recs if r.get("train/episode_length")]
    res = run / "results.json"
    score = json.loads(res.read_text()).get("normalized_score") if res.is_file() else None
    return {"steps": recs[-1]["steps"] if recs else 0,
            "early_min_gap": min((r["wail/abs_potential_gap"] for r in early
                                  if r.get("wail/abs_potential_gap") is not None), default=None),
            "early_min_length": min((r["train/episode_length"] for r in early
                                     if r.get("train/episode_length")), default=None),
            "last_negative_gap_step": max(neg) if neg else None,
            "final_length": float(np.mean(lens[-10:])) if lens else None,
            "final_gap": gaps[-1][1] if gaps else None,
            "score": score}


def identical_quantities(run: Path, reference: Path) -> dict:
    """Compare two runs' metrics.jsonl over their common iterations: which logged quantities
    (``time/*`` left out) are equal in every common iteration, and which differ somewhere."""
    a, b = read_metrics(run), read_metrics(reference)
    n = min(len(a), len(b))
    keys = sorted({k for r in a[:n] for k in r} & {k for r in b[:n] for k in r})
    keys = [k for k in keys if not k.startswith("time/")]
    same = [k for k in keys if all(a[i].get(k) == b[i].get(k) for i in range(n))]
    return {"iterations": n, "steps": a[n - 1]["steps"] if n else 0, "same": same,
            "differ": [k for k in keys if k not in same]}


def _span(v: list[float]) -> str:
    return f"{min(v):.2f}" if min(v) == max(v) else f"{min(v):.2f} to {max(v):.2f}"


def section(res_dir: Path, f) -> list[str]:
    out = ["### Humanoid WAIL's early survival trap: the absorbing state's input, not its cost\n"]
    probe_p = locate(res_dir, "absorbing_input_probe.json")
    arms = {task: [(label, run_dirs(res_dir, sweep, task, absorbing_input=inp))
                   for label, sweep, inp in a] for task, a in ARMS.items()}
    if not probe_p.is_file() and not any(r for a in arms.values() for _, r in a):
        return [*out, "> **TODO** — no probe or runs yet: `python -m studies.survival_trap`, "
                "`python -m continuous.sweep studies/survival_trap/humanoid_absorbing_input.toml`.\n"]
    out.append(
        "With absorbing states a terminated episode continues in s_abs, whose reward-net input is "
        "`[0, φ]`: zero standardised features — the expert's centroid — and the indicator φ. DAC's φ = 1 "
        "puts the absorbing input at distance 1 from the expert's centroid, while the ground cost puts "
        "s_abs at c (the expert's diameter, ~32 on Humanoid) from every state-action. "
        "`--absorbing-input cost` sets φ = c. Below, the gap is the potential of the policy's real "
        "state-actions minus that of s_abs: negative means a terminated step pays more than a live "
        "one (dying is rewarded).\n")
    stopped = sorted(locate(res_dir, "humanoid_absorbing_cost_runs").glob("humanoid__wail__d1__s1__*"))
    default = run_dirs(res_dir, "reduced").get(1)
    if stopped and default is not None:
        cmp = identical_quantities(stopped[0], default)
        out.append(
            "**First hypothesis, refuted: the absorbing cost.** `studies/survival_trap/humanoid_absorbing_cost.toml` "
            "doubled c (seed 1, the trapped seed; stopped after "
            f"{cmp['iterations']} iterations, {cmp['steps']:,} steps, files in "
            "`studies/survival_trap/humanoid_absorbing_cost_runs/`). Against the default run of the same seed, "
            f"{len(cmp['same'])} of {len(cmp['same']) + len(cmp['differ'])} logged quantities are equal in every "
            "one of those iterations; the ones that differ: "
            + (", ".join(f"`{k}`" for k in cmp["differ"]) or "none")
            + ". With ε = 1e-3 the L2-regularised dual penalises only pairs whose potential difference "
            "exceeds their cost, and no pair whose cost the scale changes ever did: c never reached the "
            "gradient, so the trap is in the ascent itself.\n")
    if probe_p.is_file():
        doc = json.loads(probe_p.read_text())
        rows = sorted(probe_summary(doc), key=lambda r: (r["seed"], r["absorbing_input"] == "cost"))
        m = doc.get("machine", {})
        out.append(
            f"**The mechanism, first iterations** (`python -m studies.survival_trap`, file "
            f"`studies/survival_trap/absorbing_input_probe.json`, run {m.get('date', '?')}): the training loop "
            "itself (BC initialisation, then WAIL iterations; its logged quantities are the CLI run's, "
            "tests/test_survival_trap.py), measured on each iteration's whole rollout. cos(abs, ·) "
            "is the cosine between the parameter gradient of r(s_abs) and that of the expert's (or the "
            "policy's real samples') mean potential: which samples' updates carry the absorbing value along.\n")
        out.append("| seed | absorbing input | iterations | policy absorbing mass | min gap | gap at the end | "
                   "episode length, first → last | cos(abs, expert), first → last | cos(abs, policy), "
                   "first → last | mean ‖z‖ expert / policy |")
        out.append("|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            label = "indicator 1" if r["absorbing_input"] == "flag" else "at cost c"
            out.append(
                f"| {r['seed']} | {label} | {r['iterations']} | {f(r['abs_mass_policy'], 3)} | "
                f"{f(r['min_gap'], 2)} | {f(r['final_gap'], 2)} | {f(r['length_first'], 1)} → "
                f"{f(r['length_last'], 1)} | {f(r['cos_abs_expert'][0], 2)} → {f(r['cos_abs_expert'][1], 2)} | "
                f"{f(r['cos_abs_policy'][0], 2)} → {f(r['cos_abs_policy'][1], 2)} | "
                f"{f(r['norm_z'][0], 1)} / {f(r['norm_z'][1], 1)} |")
        flag = [r for r in rows if r["absorbing_input"] == "flag"]
        cost = [r for r in rows if r["absorbing_input"] == "cost"]
        if flag and cost:
            ratio = float(np.mean([r["norm_z"][1] / r["norm_z"][0] for r in rows]))
            out.append("")
            out.append(
                f"With the indicator the gap went negative in {sum(r['min_gap'] < 0 for r in flag)} of "
                f"{len(flag)} seeds and the episodes shortened in "
                f"{sum(r['length_last'] < r['length_first'] for r in flag)} of {len(flag)}; at cost c the gap "
                f"went negative in {sum(r['min_gap'] < 0 for r in cost)} of {len(cost)} and the episodes "
                f"lengthened in {sum(r['length_last'] > r['length_first'] for r in cost)} of {len(cost)}, "
                "although the absorbing state holds almost all of the policy's occupancy in both. At the "
                "first iteration the absorbing value's gradient points with the expert's (cosine "
                f"{_span([r['cos_abs_expert'][0] for r in flag])} with the indicator, against "
                f"{_span([r['cos_abs_expert'][0] for r in cost])} at cost c): the expert's updates, pushing "
                "its own samples up, lift the absorbing value with them, because its input sits at their "
                f"centroid; the policy's real samples, {ratio:.1f}x further out than the expert's (mean ‖z‖), fall fastest "
                "(the probe's `r_policy_real` against `r_abs`), and dying becomes the better deal.\n")
    out.append(
        f"**The whole runs** (1 demonstration, every 20th pair; Humanoid 2M steps and ε = 1e-3, Hopper "
        f"and Walker2d 1M; early = the first {EARLY_STEPS:,} steps, 40 iterations; the default rows are "
        "reduced.toml's WAIL cells, the others `studies/survival_trap/humanoid_absorbing_input.toml` "
        "and `absorbing_input_mujoco.toml`; metrics from the committed `*_runs/` directories).\n")
    out.append("| task | absorbing input | seed | steps | early min gap | early min episode length | last step "
               "with a negative gap | final episode length | final gap | normalised score |")
    out.append("|---|---|---|---|---|---|---|---|---|---|")
    verdicts = []
    never: dict[str, list[bool]] = {}
    for task, task_arms in arms.items():
        scores = []
        for label, runs in task_arms:
            if not runs:
                out.append(f"| {task} | {label} | — | not run yet | | | | | | |")
            done = []
            for seed, run in sorted(runs.items()):
                s = run_summary(run)
                if s["score"] is not None:
                    done.append(s["score"])
                score = f(s["score"], 3) if s["score"] is not None else "unfinished"
                last = s["last_negative_gap_step"]
                never.setdefault(label, []).append(last is None)
                out.append(f"| {task} | {label} | {seed} | {s['steps']:,} | {f(s['early_min_gap'], 2)} | "
                           f"{f(s['early_min_length'], 1)} | {'never' if last is None else f(last)} | "
                           f"{f(s['final_length'], 1)} | {f(s['final_gap'], 2)} | {score} |")
            scores.append(done)
        if all(scores):
            v = _verdict(scores[1], scores[0], "higher", "lower", "undecided")
            verdicts.append(f"{task}: at cost c {f(float(np.mean(scores[1])), 3)} ± "
                            f"{f(float(np.std(scores[1])), 3)} ({len(scores[1])} seeds) against "
                            f"{f(float(np.mean(scores[0])), 3)} ± {f(float(np.std(scores[0])), 3)} "
                            f"({len(scores[0])}): {v}")
    out.append("")
    if never:
        out.append("Runs whose gap was never negative: " + "; ".join(
            f"{label} {sum(v)} of {len(v)}" for label, v in never.items()) + ".\n")
    if verdicts:
        out.append("Normalised scores, mean ± std over the finished seeds (a difference is called one "
                   "only when the bootstrap interval of P(X > Y) excludes 1/2 and the exact Mann–Whitney "
                   "test rejects at 5 %, docs/results/statistics.md): " + "; ".join(verdicts) + ".\n")
    return out


#: the five-seed grid of the absorbing input at cost c (its sweep table, committed beside it)
FIVE_SEEDS = "absorbing_input_five_seeds.json"
#: task -> the table of the default-input cells of the same protocol and seeds (the comparison)
FLAG_TABLES = {"hopper": "one_demo_five_seeds.json", "walker": "walker_ten_seeds.json",
               "humanoid": "calibrated_budget.json"}
#: the tasks whose 5 seeds decide the default (Humanoid's 3 seeds at 3M are reported beside)
DECIDING = ("hopper", "walker")


def absorbing_pairs(cost: dict | None, flags: dict[str, dict | None], algo: str
                    ) -> dict[str, list[tuple[int, float, float]]]:
    """Per task, ``(seed, score with the indicator, score at cost c)`` of the seeds run both ways
    with the same budget, demonstrations and subsampling (only the absorbing input differs;
    :func:`report.paired_rows.seed_pairs`)."""
    out = {task: scores(seed_pairs(cost, flag_doc, task, algo)) for task, flag_doc in flags.items()}
    return {task: ps for task, ps in out.items() if ps}


def five_seed_section(f) -> list[str]:
    """Markdown lines: the absorbing input at cost c against the indicator on Hopper and
    Walker2d (and Humanoid, 3 seeds at its grid budget), WAIL and GAIL, paired seed by seed
    (:func:`absorbing_pairs`): per cell the two
    means and the mean paired difference with their bootstrap intervals and the exact sign
    test of the differences (:func:`report.statistics.against` at 0), and the reading."""
    out = ["### The absorbing input at five seeds: Hopper and Walker2d (and Humanoid at 3)\n"]
    cost = load(FIVE_SEEDS)
    cmd = ("python -m continuous.sweep studies/survival_trap/absorbing_input_five_seeds.toml "
           "--max-workers 1")
    flags = {t: load(n) for t, n in FLAG_TABLES.items()}
    pairs = {algo: absorbing_pairs(cost, flags, algo) for algo in ("wail", "gail")}
    if not any(pairs.values()):
        return [*out, f"> **TODO** — no seed is finished at cost c yet: run `{cmd}`.\n"]
    out.append(
        f"Command: `{cmd}` (file `studies/survival_trap/{FIVE_SEEDS}`, runs in "
        "`studies/survival_trap/absorbing_input_five_seeds_runs/`), against the same seeds with the "
        "indicator in " + ", ".join(f"`{n}` ({t})" for t, n in FLAG_TABLES.items())
        + ": 1 demonstration, every 20th pair, 1M steps (Humanoid: 3 seeds at 3M, the budget "
        "of its calibrated_budget.toml cells), the policy step of 2026-12-23 (function-preserving "
        "observation statistics, still Humanoid's default; Hopper's and Walker2d's until "
        "2026-12-25); only "
        "`absorbing_input` differs. A difference is (at cost c) − (indicator) per seed; it is called "
        "only when the bootstrap interval of the mean difference excludes 0 **and** the exact sign "
        "test of the differences rejects at 5 % (so 5 seeds, all on one side).\n")
    out.append("| task | learner | seeds | indicator: mean [95 % CI] | at cost c: mean [95 % CI] | "
               "difference: mean [95 % CI] | sign test p (cost c higher / lower) | verdict |")
    out.append("|---|---|---|---|---|---|---|---|")
    reading = []
    for algo, by_task in pairs.items():
        for task, ps in by_task.items():
            cells, v, verdict = paired_cells(ps, ("cost c higher", "cost c lower"), f)
            out.append(f"| {TASK_NAMES[task]} | {algo.upper()} | {cells}")
            reading.append((task, algo, len(ps), verdict, v))
    out.append("")
    out.append(default_reading(reading))
    return out


def default_reading(cells: list[tuple[str, str, int, str, dict]]) -> str:
    """The **Default** paragraph from the paired cells ``(task, learner, seeds, verdict,
    difference)``: decided once every :data:`DECIDING` task has both learners at 5 seeds; the
    indicator stays unless cost c is ahead in every deciding cell. Other cells with 2-4 seeds
    (Humanoid's) are quoted beside the decision, which they cannot move."""
    done = [c for c in cells if c[0] in DECIDING and c[2] >= 5]
    if len(done) < len(DECIDING) * 2:
        return (f"**Default:** not decided yet ({len(done)} of the {len(DECIDING) * 2} Hopper "
                "and Walker2d cells at 5 seeds); the indicator stays the default meanwhile.\n")

    def cell(c, seeds: bool = False) -> str:
        task, algo, n, _, v = c
        return (f"{TASK_NAMES[task]} {algo.upper()} ({ci_text(v['mean'], n)}, sign test p = "
                f"{fmt(min(v['p_above'], v['p_below']))}" + (f", {n} seeds)" if seeds else ")"))

    higher = [c for c in done if c[3] == "cost c higher"]
    lower = [c for c in done if c[3] == "cost c lower"]
    rest = [c for c in done if c[3] == "undecided"]
    few = [c for c in cells if c not in done and 1 < c[2] < 5]
    beside = ("" if not few else
              " Beside them, with too few seeds for the sign test to reject (it needs 5): "
              + "; ".join(cell(c, seeds=True) for c in few) + ".")
    if len(higher) == len(done):
        return ("**Default:** the input at cost c is ahead in every cell (" +
                "; ".join(map(cell, higher)) + "): it is the evidence for changing the default."
                + beside + "\n")
    if lower:
        return ("**Default: the indicator stays** (DAC's, every committed run's). At 5 paired "
                "seeds the input at cost c is lower in " + "; ".join(map(cell, lower))
                + (", and does not separate in " + "; ".join(map(cell, rest)) if rest else "")
                + (", and is higher in " + "; ".join(map(cell, higher)) if higher else "")
                + "." + ("" if higher else " Cost c keeps the potential gap from going negative "
                         "(above), but it does not make a better learner: where it separates at "
                         "all, it is worse.") + beside + "\n")
    return ("**Default:** no cell separates the two inputs at 5 seeds (" + "; ".join(map(cell, done))
            + "): the evidence does not move the default, so the indicator (DAC's, every committed "
            "run's) stays." + beside + "\n")

