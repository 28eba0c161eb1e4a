"""The results pages' sections on what drives the result: the ablation table, the reward transfer,
the Reacher follow-up and the computed comparisons.

Called by :mod:`report.pages` with the parsed JSON of
``studies/ablation/ablation.json`` (``python -m studies.ablation``) and
``reward_transfer.json`` (``python -m studies.reward_transfer``); every number comes from
those files, and each comparison sentence is computed from them (a difference is called one only
when it exceeds both cells' seed standard deviations).
"""

from __future__ import annotations

import numpy as np

from report import statistics as S

#: The word for a comparison the statistics cannot decide (report.statistics.compare).
UNDECIDED = "undecided"


def _verdict(a: list[float], b: list[float], above: str, below: str, same: str) -> str:
    """Compare two cells' seeds with :func:`report.statistics.compare`: ``above`` / ``below``
    ("by" the difference of means) only when the 95 % bootstrap interval of P(a > b) excludes
    1/2 **and** the exact Mann–Whitney test rejects at 5 % (at 3 seeds against 3 it never can:
    docs/results/statistics.md), else ``same``; with fewer than 2 seeds in either cell nothing
    is called. (The earlier screen, means further apart than both seed standard deviations,
    called two cells of one distribution different 29 % of the time at 3 seeds.)"""
    if min(len(a), len(b)) < 2:
        return "too few seeds to compare yet"
    verdict = S.compare(a, b)["verdict"]
    if verdict == "undecided":
        return same
    diff = float(np.mean(a) - np.mean(b))
    return f"{above if verdict == 'x' else below} by {abs(diff):.3f}"


def ablation_section(d: dict | None, f, machine) -> list[str]:
    out = ["### What drives the result: the ablation grid\n"]
    if d is None:
        return [*out, "> **TODO** — no `ablation.json` yet: run the sweeps "
                "`studies/ablation/*.toml`, then `python -m studies.ablation "
                "--collect runs/sweeps`.\n"]
    out.append(
        "Command: the sweeps `studies/ablation/*.toml`, then `python -m studies.ablation "
        f"--collect runs/sweeps` (file `studies/ablation/ablation.json`, {machine(d)}; run files in "
        "`studies/ablation/ablation_runs/`). 1 demonstration (all 1000 pairs), 1M steps, seeds "
        "0–2; the default cells are the committed headline runs (same code numerics: a 2-iteration Hopper run "
        f"is bit-identical). Late-training columns average the last {d['tail_iterations']} iterations: the "
        "survival gap `wail/abs_potential_gap` divided by the absorbing cost (1 = pinned at the Lipschitz "
        "bound of the potential between a real and the absorbing state-action) and the policy's absorbing "
        "mass in the reward minibatch.\n")
    out.append(
        f"Early-training columns average the first {d.get('early_iterations', 40)} policy iterations: the survival "
        "incentive (a live step's mean reward minus the absorbing step's, in reward units) and GAIL's "
        "discriminator accuracy (mean of its expert and policy accuracies; 0.5 = cannot tell them apart).\n")
    out.append("| task | cell | seeds | final score, mean ± std | per seed | episode length | survival gap / cost | policy absorbing mass | final entropy | early: survival incentive | early: GAIL disc. accuracy |")
    out.append("|---|---|---|---|---|---|---|---|---|---|---|")

    def avg(rows, k):
        v = [r[k] for r in rows if r.get(k) is not None]
        return float(np.mean(v)) if v else None

    for c in d["cells"]:
        rows = c["runs"]
        if not rows:
            out.append(f"| {c['task']} | {c['label']} | 0 | not run yet | — | — | — | — | — | — | — |")
            continue
        seeds = ", ".join(f"{f(r['final'])}" for r in sorted(rows, key=lambda r: r["seed"]))
        out.append(f"| {c['task']} | {c['label']} | {c['n']} | {f(c['final_mean'])} ± {f(c['final_std'])} | "
                   f"{seeds} | {f(avg(rows, 'length_mean'), 0)} | {f(avg(rows, 'abs_gap_over_cost_tail'), 2)} | "
                   f"{f(avg(rows, 'abs_mass_policy_tail'), 3)} | {f(avg(rows, 'entropy_final'), 2)} | "
                   f"{f(avg(rows, 'survival_incentive_early'), 2)} | {f(avg(rows, 'disc_acc_early'), 2)} |")
    # computed comparisons: each cell against its task's default cell of the same algorithm
    default = {(c["task"], c["algo"]): c for c in d["cells"]
               if ("default" in c["label"] or c["label"] == "BC") and c["runs"]}
    lines = []
    for c in d["cells"]:
        ref = default.get((c["task"], c["algo"]))
        if ref is None or ref is c or not c["runs"]:
            continue
        a = [r["final"] for r in c["runs"]]
        b = [r["final"] for r in ref["runs"]]
        part = "" if len(a) == len(ref["runs"]) else f" ({len(a)} of {len(ref['runs'])} seeds so far)"
        verdict = _verdict(a, b, "higher", "lower", f"{UNDECIDED} at these seeds")
        lines.append(f"{c['task']} {c['label']}{part}: {f(float(np.mean(a)))} against the default's "
                     f"{f(float(np.mean(b)))}, {verdict}")
    if lines:
        out.append("\nEach cell against its default (computed; 'higher / lower' only when the bootstrap "
                   "interval of P(cell > default) excludes 1/2 and the exact Mann–Whitney test rejects "
                   "at 5 %, docs/results/statistics.md): " + "; ".join(lines) + ".\n")
    missing = sum(1 for c in d["cells"] if not c["runs"])
    if missing:
        out.append(f"\n{missing} of {len(d['cells'])} cells are not run yet, so no conclusion on what drives "
                   "the result is drawn here; the sweeps resume where they stopped.\n")
    return out


#: The reward-transfer results (``python -m studies.reward_transfer --sources NAME``), in page
#: order: ``(file, source set, what the source runs are, the same in a few words)``.
TRANSFER_FILES = (
    ("reward_transfer.json", "first_policy_step",
     "1-demo runs on every pair of the first MuJoCo policy step (`bench_continuous_imitation*.json`), "
     "re-trained with the policy settings of that time", "first policy step, every pair"),
    ("reward_transfer_paper_protocol.json", "paper_protocol",
     "1-demo runs on every 20th pair (the paper's protocol) of the policy step of 2026-12-23 "
     "(`hopper_ten_seeds.json` for Hopper, `walker_ten_seeds.json` for Walker2d; "
     "function-preserving observation statistics, those tasks' default until 2026-12-25), "
     "re-trained with the settings of that step", "16x128 step, every 20th pair"),
)


def frozen_comparisons(d: dict) -> list[dict]:
    """The comparisons of one reward-transfer result, task by task (sorted): frozen WAIL and
    frozen GAIL against the survival-only reward, then frozen WAIL against frozen GAIL. Each row
    holds ``task``, ``reward``, ``reference``, both cells (``cell``, ``ref_cell``) and their
    seeds' final scores (``a``, ``b``); a pair with a cell missing from the file gives no row.
    The transfer page and the drivers page word the verdicts of these same rows."""
    cells = {(c["task"], c["reward"]): c for c in d["cells"]}
    out = []
    for task in sorted({c["task"] for c in d["cells"]}):
        for rew, ref in (("wail", "survival"), ("gail", "survival"), ("wail", "gail")):
            a, b = cells.get((task, rew)), cells.get((task, ref))
            if a is not None and b is not None:
                out.append({"task": task, "reward": rew, "reference": ref, "cell": a,
                            "ref_cell": b, "a": [r["final"] for r in a["runs"]],
                            "b": [r["final"] for r in b["runs"]]})
    return out


def transfer_section(d: dict | None, f, machine, name: str = "reward_transfer.json",
                     sources: str = "first_policy_step", what: str = "") -> list[str]:
    """The reward-transfer table of one source set (:data:`TRANSFER_FILES`) and its computed
    comparisons against the survival-only reward."""
    flag = "" if sources == "first_policy_step" else f" --sources {sources}"
    out = ["### The paper's \"proper reward\" claim in continuous control: reward transfer"
           + (f" ({what})" if what else "") + "\n"]
    if d is None:
        return [*out, f"> **TODO** — no `{name}` yet: `python -m studies.reward_transfer{flag}`.\n"]
    out.append(
        f"Command: `OMP_NUM_THREADS=1 nice python -m studies.reward_transfer{flag}` (file "
        f"`studies/reward_transfer/{name}`, {machine(d)}). A fresh policy ({d['policy_init']}) "
        f"trained by TRPO for {f(d['steps'])} steps on a *frozen* reward, no demonstrations: the final potential "
        "of a committed 1-demo WAIL run, the final −log D of a GAIL run (seed s re-trains on the reward of the "
        "imitation run of seed s), or the survival-only reward (1 per live step, 0 once absorbed). The source "
        "column is the imitation run's own final score. Scores are normalised with the true reward.\n")
    out.append("| task | frozen reward | seeds | final score, mean ± std | per seed | episode length | source runs' score |")
    out.append("|---|---|---|---|---|---|---|")
    cells = {(c["task"], c["reward"]): c for c in d["cells"]}
    for c in d["cells"]:
        rows = sorted(c["runs"], key=lambda r: r["seed"])
        seeds = ", ".join(f(r["final"]) for r in rows)
        lens = [r["length_mean"] for r in rows if r.get("length_mean") is not None]
        out.append(f"| {c['task']} | {c['reward']} | {c['n']} | {f(c['final_mean'])} ± {f(c['final_std'])} | "
                   f"{seeds} | {f(float(np.mean(lens)), 0) if lens else '—'} | {f(c['source_mean'])} |")
    lines = []
    for row in frozen_comparisons(d):
        ref = "survival-only" if row["reference"] == "survival" else "frozen GAIL"
        verdict = _verdict(row["a"], row["b"], f"above {ref}", f"below {ref}",
                           f"{UNDECIDED} against {ref} at these seeds")
        if row["reference"] == "survival":
            lines.append(f"{row['task']}, frozen {row['reward'].upper()}: "
                         f"{f(float(np.mean(row['a'])))}, {verdict}")
        else:
            lines.append(f"{row['task']}, frozen WAIL {f(row['cell']['final_mean'])} against "
                         f"frozen GAIL {f(row['ref_cell']['final_mean'])}: {verdict}")
    if lines:
        out.append("\nComputed comparisons: " + "; ".join(lines) + ".\n")
    # per seed: an expert-level policy, one that survives the whole episode without the
    # expert's return (stands or idles, as survival-only does), or one that falls early
    per = []
    for task in sorted({c["task"] for c in d["cells"]}):
        for rew in ("wail", "gail"):
            c = cells.get((task, rew))
            if c is None:
                continue
            rows = c["runs"]
            hi = sum(r["final"] >= 0.9 for r in rows)
            full = sum(r["final"] < 0.9 and (r.get("length_mean") or 0) >= 990 for r in rows)
            short = len(rows) - hi - full
            per.append(f"{task}, frozen {rew.upper()}: {hi} of {len(rows)} seeds reach ≥ 0.9, {full} "
                       f"survive full-length episodes below 0.9, {short} fall early (mean length < 990)")
    if per:
        out.append("\nPer seed: " + "; ".join(per) + ".\n")
    return out


def reacher_section(d: dict | None, f) -> list[str]:
    """What the 1-demo Reacher policies learned (``studies/reacher_one_demo/reacher_one_demo.json``,
    ``python -m studies.reacher_one_demo``); each sentence is computed from the file."""
    if d is None:
        return ["> **TODO** — no `reacher_one_demo.json` yet: `python -m studies.reacher_one_demo`.\n"]
    out = [f"**What the 1-demo Reacher policies learned** (`python -m studies.reacher_one_demo`, file "
           f"`studies/reacher_one_demo/reacher_one_demo.json`; the final deterministic policy of each run above, run "
           f"files in `studies/reacher_one_demo/reacher_mountaincar_runs/`, and the shipped expert, "
           f"{d['episodes']} episodes each on the same env seeds). Reacher draws a new target each episode and "
           "the target is in the observation, so one demonstration shows one target. The return splits "
           f"into the distance term and the control term −{f(d['reward_control_weight'], 2)}·‖a‖².\n",
           "| policy | seed | normalised | return | distance part | control part | saturated action coords | "
           "fingertip to its own target | fingertip to the demo's target |",
           "|---|---|---|---|---|---|---|---|---|"]

    def row(name, seed, r):
        return (f"| {name} | {seed} | {f(r.get('normalized_score'))} | {f(r['return_mean'], 1)} | "
                f"{f(r['distance_part_mean'], 1)} | {f(r['control_part_mean'], 1)} | "
                f"{f(r['saturated_fraction'], 2)} | {f(r['dist_to_own_target_mean'], 3)} | "
                f"{f(r['dist_to_demo_target_mean'], 3)} |")

    out.append(row("expert (shipped)", "—", d["expert"]))
    runs = sorted(d["runs"], key=lambda r: (r["algo"], r["seed"]))
    out.extend(row(r["algo"].upper(), r["seed"], r) for r in runs)
    # computed reading: which runs sit nearer the demo's target than their own, which fail by control
    demo_near = [r for r in runs if r["dist_to_demo_target_mean"] < r["dist_to_own_target_mean"]]
    below = [r for r in runs if r["normalized_score"] < 0]
    ctrl_fail = [r for r in below if r["control_part_mean"] < r["distance_part_mean"]]
    ex = d["expert"]
    text = (f"\nReading (computed): the expert's fingertip stays {f(ex['dist_to_own_target_mean'], 3)} from "
            f"its own target on average and {f(ex['dist_to_demo_target_mean'], 3)} from the demo's; "
            f"{len(demo_near)} of {len(runs)} learned policies are nearer the **demo's** target than their own "
            f"({', '.join(sorted({r['algo'].upper() for r in demo_near}))}): with one demonstration they learned "
            "to reach where the demonstrated target was, not the target in front of them, so their score "
            "comes mostly from small actions, not from reaching.")
    if below:
        text += (f" {len(ctrl_fail)} of the {len(below)} runs below zero lose it on the control term "
                 "rather than the distance term: "
                 + "; ".join(f"{r['algo'].upper()} seed {r['seed']}: control {f(r['control_part_mean'], 1)} of "
                             f"{f(r['return_mean'], 1)}, {f(r['saturated_fraction'], 2)} of action coordinates "
                             "saturated" for r in ctrl_fail)
                 + " — the policy swings the arm at full torque, which its learned reward did not "
                   "penalise although the demo's actions are tiny (control part "
                   f"{f(d['demo_control_part'], 2)} over its 50 steps).")
    out.append(text + " One demonstration does not identify the task on Reacher; the paper's 1-demo "
               "Reacher cells (Table tbl:fullexp_reacher) should be read with that in mind.\n")
    return out


#: The comparisons of the conclusion: (question, task, cell label, reference cell label), each
#: cell identified by (task, label) in ablation.json.
QUESTIONS = (
    ("absorbing states, WAIL", "walker", "WAIL, absorbing off", "WAIL, absorbing cost 1x (default)"),
    ("absorbing states, GAIL", "walker", "GAIL, absorbing off", "GAIL, absorbing on (default)"),
    ("absorbing states, WAIL", "hopper", "WAIL, absorbing off", "WAIL, absorbing cost 1x (default)"),
    ("absorbing states, GAIL", "hopper", "GAIL, absorbing off", "GAIL, absorbing on (default)"),
    ("survival constant 0.5x", "hopper", "WAIL, absorbing cost 0.5x", "WAIL, absorbing cost 1x (default)"),
    ("survival constant 2x", "hopper", "WAIL, absorbing cost 2x", "WAIL, absorbing cost 1x (default)"),
    ("BC initialisation, WAIL", "hopper", "WAIL, no BC init", "WAIL, absorbing cost 1x (default)"),
    ("BC initialisation, GAIL", "hopper", "GAIL, no BC init", "GAIL, absorbing on (default)"),
    ("sampled-action demos, WAIL", "hopper", "WAIL, sampled-action demos", "WAIL, absorbing cost 1x (default)"),
    ("sampled-action demos, GAIL", "hopper", "GAIL, sampled-action demos", "GAIL, absorbing on (default)"),
    ("sampled-action demos, BC", "hopper", "BC, sampled-action demos", "BC"),
    ("50 reward steps, WAIL", "hopper", "WAIL, 50 reward steps per iteration", "WAIL, absorbing cost 1x (default)"),
    ("50 reward steps, WAIL", "walker", "WAIL, 50 reward steps per iteration", "WAIL, absorbing cost 1x (default)"),
    ("reward lr 1e-4, WAIL", "hopper", "WAIL, reward lr 1e-4", "WAIL, absorbing cost 1x (default)"),
    ("reward lr 1e-4, WAIL", "walker", "WAIL, reward lr 1e-4", "WAIL, absorbing cost 1x (default)"),
    ("WAIL against GAIL, no BC init", "hopper", "WAIL, no BC init", "GAIL, no BC init"),
    ("WAIL against GAIL, sampled-action demos", "hopper", "WAIL, sampled-action demos", "GAIL, sampled-action demos"),
    ("WAIL against GAIL (defaults)", "hopper", "WAIL, absorbing cost 1x (default)", "GAIL, absorbing on (default)"),
    ("WAIL against GAIL (defaults)", "walker", "WAIL, absorbing cost 1x (default)", "GAIL, absorbing on (default)"),
    ("WAIL against BC (defaults)", "hopper", "WAIL, absorbing cost 1x (default)", "BC"),
    ("WAIL against BC (defaults)", "walker", "WAIL, absorbing cost 1x (default)", "BC"),
)


def _mean_of(cell: dict | None, key: str) -> float | None:
    v = [r[key] for r in (cell or {}).get("runs", []) if r.get(key) is not None]
    return float(np.mean(v)) if v else None


def comparisons(d: dict) -> list[dict]:
    """Each of :data:`QUESTIONS` with both cells' seeds, the difference of means and the
    verdict of :func:`_verdict` ("higher by x" / "lower by x" / "undecided" / too few)."""
    cells = {(c["task"], c["label"]): c for c in d["cells"]}
    out = []
    for q, task, label, ref in QUESTIONS:
        a, b = cells.get((task, label)), cells.get((task, ref))
        sa = [r["final"] for r in (a or {}).get("runs", [])]
        sb = [r["final"] for r in (b or {}).get("runs", [])]
        out.append({"question": q, "task": task, "cell": label, "reference": ref,
                    "n": len(sa), "n_ref": len(sb),
                    "mean": float(np.mean(sa)) if sa else None,
                    "mean_ref": float(np.mean(sb)) if sb else None,
                    "verdict": _verdict(sa, sb, "higher", "lower", UNDECIDED),
                    "p_improvement": S.probability_of_improvement(sa, sb)
                    if sa and sb else None})
    return out


def conclusion_section(d: dict | None, transfers: list[tuple[str, str, dict]], f
                       ) -> list[str]:
    """The conclusion, "what drives the result": every comparison of the ablation file (a
    table), then the reading, whose claims are each conditioned on a computed verdict (a claim
    whose comparison is undecided or not run is not made). ``transfers`` holds each reward-transfer
    result that exists as ``(its file, its source set in a few words, the result)``, in
    :data:`TRANSFER_FILES` order; the ablation's random-start claim reads the one of its own
    policy step (file ``TRANSFER_FILES[0][0]``)."""
    transfer = next((tr for name, _, tr in transfers if name == TRANSFER_FILES[0][0]), None)
    if d is None:
        return []
    rows = comparisons(d)
    out = ["### What drives the result: the comparisons, computed\n",
           "Each line compares two cells of the ablation table above (1 demonstration, 1M steps, seeds 0–2); "
           "'higher / lower by x' only when the 95 % bootstrap interval of P(cell > reference) excludes "
           "1/2 and the exact Mann–Whitney test rejects at 5 %, else 'undecided' "
           "(`report.statistics.compare`; at 3 seeds against 3 the test can never reject, so every "
           "3-seed line here is undecided: docs/results/statistics.md).\n",
           "| question | task | cell | seeds | mean | reference | seeds | mean | verdict |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['question']} | {r['task']} | {r['cell']} | {r['n']} | {f(r['mean'])} | {r['reference']} | "
                   f"{r['n_ref']} | {f(r['mean_ref'])} | {r['verdict'] if r['n'] else 'not run'} |")
    v = {(r["question"], r["task"]): r for r in rows}

    def says(q, task, word):
        r = v.get((q, task))
        return r is not None and r["n"] >= 2 and r["verdict"].startswith(word)

    claims = []
    if says("absorbing states, WAIL", "walker", "lower"):
        gail_too = says("absorbing states, GAIL", "walker", "lower")
        claims.append(
            "**Absorbing states are what lets WAIL work on a task that terminates.** Without them "
            f"Walker2d WAIL falls from {f(v[('absorbing states, WAIL', 'walker')]['mean_ref'])} to "
            f"{f(v[('absorbing states, WAIL', 'walker')]['mean'])}: the potential's per-step reward turns "
            "negative, so ending the episode pays (termination bias). "
            + ("GAIL loses too." if gail_too else
               "GAIL does not need them (−log D > 0 pays for every live step; its off cell is "
               f"{v[('absorbing states, GAIL', 'walker')]['verdict']} from on)."))
    sc = [q for q in ("survival constant 0.5x", "survival constant 2x") if says(q, "hopper", "lower")
          or says(q, "hopper", "higher")]
    if sc:
        claims.append("**The size of the survival constant moves the score**: on Hopper " + "; ".join(
            f"{q[len('survival constant '):]} the diameter is {v[(q, 'hopper')]['verdict']}" for q in sc) + ".")
    elif all(v.get((q, "hopper"), {}).get("n", 0) >= 2 for q in ("survival constant 0.5x", "survival constant 2x")):
        claims.append("The size of the survival constant (0.5× and 2× the diameter) is undecided against the "
                      "default on Hopper at 3 seeds.")
    r = v.get(("BC initialisation, WAIL", "hopper"))
    if r and r["n"] >= 2:
        claims.append(f"Without BC initialisation Hopper WAIL scores {f(r['mean'])} against {f(r['mean_ref'])} "
                      f"({r['verdict']}).")
    parts = []
    for algo in ("WAIL", "GAIL", "BC"):
        r = v.get((f"sampled-action demos, {algo}", "hopper"))
        if r and r["n"] >= 2:
            parts.append(f"{algo} {f(r['mean'])} against {f(r['mean_ref'])} ({r['verdict']})")
    if parts:
        claims.append("**Demonstrations with the expert's sampled actions** (the paper's protocol) against its "
                      "mean actions, Hopper: " + "; ".join(parts) + "."
                      + (" The action noise costs BC, which regresses on it, most; the adversarial methods "
                         "match state-action distributions and keep their score."
                         if says("sampled-action demos, BC", "hopper", "lower") else ""))
    r = v.get(("WAIL against GAIL, no BC init", "hopper"))
    cells = {(c["task"], c["label"]): c for c in d["cells"]}
    if r and r["n"] >= 2 and r["n_ref"] >= 2 and r["verdict"].startswith("higher"):
        acc = lambda label: _mean_of(cells.get(("hopper", label)), "disc_acc_early")  # noqa: E731
        gail_seeds = ", ".join(f(x["final"]) for x in sorted(
            cells[("hopper", "GAIL, no BC init")]["runs"], key=lambda x: x["seed"]))
        claims.append(
            "**From a random initial policy (the paper's θ⁽⁰⁾) WAIL is ahead of GAIL on Hopper**: "
            f"{f(r['mean'])} against {f(r['mean_ref'])} ({r['verdict']}; GAIL's seeds {gail_seeds}). In the "
            "first iterations GAIL's "
            f"discriminator tells policy from expert at accuracy {f(acc('GAIL, no BC init'), 2)} (from the "
            f"BC-initialised policy: {f(acc('GAIL, absorbing on (default)'), 2)}). BC initialisation hides "
            "the difference: it starts both near the expert.")
        if transfer is not None:
            sv = {(c["task"], c["reward"]): c for c in transfer["cells"]}.get(("hopper", "survival"))
            wail_seeds = [x["final"] for x in cells[("hopper", "WAIL, no BC init")]["runs"]]
            if sv and sv["n"] >= 2 and min(wail_seeds) > max(x["final"] for x in sv["runs"]):
                stands = all((x.get("length_mean") or 0) >= 990 for x in sv["runs"])
                claims.append(
                    f"A survival-only reward from the same random start scores {f(sv['final_mean'])}"
                    + (" (full-length episodes: the policy learns to stand)" if stands else "")
                    + ": WAIL's potential teaches the gait beyond survival in every seed, GAIL's "
                    "discriminator not reliably at this budget — consistent with the "
                    "paper's argument that the Lipschitz potential gives a usable signal where the "
                    "JS discriminator saturates, though not a proof of it.")
    parts, lr_runs, ref_runs = [], [], []
    for task in ("hopper", "walker"):
        r = v.get(("reward lr 1e-4, WAIL", task))
        if r and r["n"] >= 2:
            parts.append(f"{task} {f(r['mean'])} against {f(r['mean_ref'])} at 3e-4 ({r['verdict']})")
            lr_runs += [(task, x) for x in cells[(task, "WAIL, reward lr 1e-4")]["runs"]]
            ref_runs += [(task, x) for x in (cells.get((task, r["reference"])) or {}).get("runs", [])]

    def lost(runs):
        mon = [(t, x) for t, x in runs if x.get("best_monitored") is not None]
        return [(t, x) for t, x in mon if x["final"] - x["best_monitored"] < -0.05], len(mon)

    if parts:
        (lo, n_lo), (lo_ref, n_ref) = lost(lr_runs), lost(ref_runs)

        def which(runs):
            return ", ".join(f"{t} seed {x['seed']} {f(x['final'])} after {f(x['best_monitored'])}"
                             for t, x in runs) or "none"

        claims.append(
            "**A smaller reward learning rate (1e-4)**, CartPole's remedy for late collapse, on MuJoCo "
            "WAIL: " + "; ".join(parts) + "."
            + (f" Runs whose final score is more than 0.05 below their best monitored one: {len(lo)} of "
               f"{n_lo} at 1e-4 ({which(lo)}), {len(lo_ref)} of {n_ref} at 3e-4 ({which(lo_ref)}); the "
               "best monitored score is the maximum of about 20 five-episode evaluations, so it is "
               "biased upward and a small gap may be evaluation noise." if n_lo else ""))
    for task in ("hopper", "walker"):
        r = v.get(("WAIL against GAIL (defaults)", task))
        if r and r["n"] >= 2 and r["n_ref"] >= 2:
            claims.append(f"With everything on, WAIL against GAIL on {task}: {f(r['mean'])} vs "
                          f"{f(r['mean_ref'])} ({r['verdict']}).")
        r = v.get(("WAIL against BC (defaults)", task))
        if r and r["n"] >= 2 and r["n_ref"] >= 2 and r["verdict"] != UNDECIDED:
            claims.append(f"Against BC on {task}: {f(r['mean'])} vs {f(r['mean_ref'])} ({r['verdict']}).")
    for _, label, tr in transfers:
        against: dict[str, tuple[dict, list[str]]] = {}  # task -> (WAIL cell, sentences)
        for row in frozen_comparisons(tr):
            w, s = row["cell"], row["ref_cell"]
            if row["reward"] != "wail" or w["n"] < 2 or s["n"] < 2:
                continue
            name = ("the survival-only reward" if row["reference"] == "survival"
                    else "frozen GAIL")
            verdict = _verdict(row["a"], row["b"], "above", "below", "undecided against")
            word, _, by = verdict.partition(" by ")
            against.setdefault(row["task"], (w, []))[1].append(
                f"{word} {name} ({f(s['final_mean'])})" + (f" by {by}" if by else ""))
        for task, (w, parts_t) in against.items():
            claims.append(f"Re-trained from scratch on the frozen WAIL potential ({label}, "
                          f"{w['n']} seeds), {task} scores {f(w['final_mean'])}: "
                          + "; ".join(parts_t) + ".")
    no_edge = all(v.get(("WAIL against GAIL (defaults)", t), {}).get("verdict") == UNDECIDED
                  for t in ("hopper", "walker"))
    no_bc_edge = says("WAIL against GAIL, no BC init", "hopper", "higher")
    if no_edge and says("absorbing states, WAIL", "walker", "lower"):
        claims.append(
            "**So:** with the defaults (BC initialisation, 1 demonstration with all its pairs) nothing in "
            "this grid shows WAIL ahead of GAIL (undecided on either task); what WAIL cannot do "
            "without is the absorbing state, and its learned reward acts, late in training, mostly as a "
            "survival bonus whose size is the absorbing cost (the survival-gap column above)"
            + ("; WAIL's advantage shows where the paper put it, from a random initial policy, where "
               "GAIL's discriminator saturates." if no_bc_edge else
               ". The neural result is driven by the DAC absorbing-state construction around the "
               "potential, not shown to be driven by optimal transport."))
    apart = [r for r in rows if r["verdict"] == UNDECIDED and r["n"] >= 2 and r["n_ref"] >= 2
             and r["p_improvement"] in (0.0, 1.0)]
    if apart:
        claims.append(
            "**Undecided, but every seed of one cell lies beyond every seed of the other** (P = "
            "1 or 0; more seeds would decide these first): " + "; ".join(
                f"{r['question']} on {r['task']}, {f(r['mean'])} against {f(r['mean_ref'])}"
                for r in apart) + ".")
    if claims:
        out.append("\n**Reading.** " + " ".join(claims) + "\n")
    return out
