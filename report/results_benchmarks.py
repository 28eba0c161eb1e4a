"""The 'What drives the result' page's first sections: the one-demonstration imitation
benchmarks (``benchmarks/results/bench_continuous_imitation*.json``), their reproduction
check, what the fixes changed, stability, late collapse, Reacher and MountainCar."""

from __future__ import annotations

import json

from report._format import f, load, machine, repo_path, todo
from report._paths import find_result
from report.results_drivers import _verdict, reacher_section


def imitation_section(name: str, title: str, intro: str) -> list[str]:
    """One imitation benchmark's file (``benchmarks/results/{name}.json``): settings, the
    per-algorithm table, every run, its figure."""
    out: list[str] = []
    d = load(f"{name}.json")
    out.append(f"## {title}\n")
    out.append(intro + f" File: `benchmarks/results/{name}.json`.\n")
    if d is None:
        out.append(todo(title, "python -m benchmarks.bench_continuous_imitation"))
        return out
    try:
        out.append(machine(d) + (f"; overrides of the defaults: `{json.dumps(d['overrides'])}`" if d.get("overrides") else "") + "\n")
        ref = d.get("reference", {})
        out.append(f"Normalised score = (return − random) / (expert − random) with expert {f(ref.get('expert'), 1)} and "
                   f"random {f(ref.get('random'), 1)} (50-episode means from `{repo_path(ref.get('stats_file'))}`).\n")
        out.append("| algo | seeds done | normalised score (mean ± std) | return (mean) | wall time per run (min) |")
        out.append("|---|---|---|---|---|")
        for algo, s in d.get("per_algo", {}).items():
            out.append(f"| {algo.upper()} | {s.get('n_seeds')} | {f(s.get('normalized_mean'))} ± {f(s.get('normalized_std')) if s.get('n_seeds', 0) > 1 else '— (1 seed)'} | "
                       f"{f(s.get('return_mean'), 1)} | {f(s.get('wall_minutes_mean'), 1)} |")
        out.append("\nPer run (final evaluation: 50 deterministic episodes):\n")
        out.append("| algo | seed | env steps | return | mean episode length | normalised |")
        out.append("|---|---|---|---|---|---|")
        for r in d.get("runs", []):
            out.append(f"| {r['algo'].upper()} | {r['seed']} | {f(r.get('steps'))} | {f(r.get('eval_return_mean'), 1)} ± "
                       f"{f(r.get('eval_return_std'), 1)} | {f(r.get('eval_length_mean'), 1)} | {f(r.get('normalized_score'))} |")
        seeds_needed = len(d.get("seeds", [])) or 3
        if any(s.get("n_seeds", 0) < seeds_needed for s in d.get("per_algo", {}).values()):
            out.append(f"\n> **TODO** — the benchmark is still running: not every algorithm has its {seeds_needed} seeds yet. "
                       "Re-generate this page when it finishes.")
        if not ref.get("expert_training_finished", True):
            out.append("\n> Note: the expert's training was stopped before its step budget (`training_finished: false` "
                       "in `stats.json`); the shipped policy is whichever of its saved checkpoints returned most over 50 episodes, and a score above 1 means "
                       "the imitator's 50 evaluation episodes returned more than the expert's 50.")
        if find_result(f"{name}.png").exists():
            out.append(f"\n![{title}: training curves](../benchmarks/results/{name}.png)\n")
    except Exception as e:  # format changed
        out.append(f"> **TODO** — `{name}.json` has an unexpected format ({e!r}); see the file.\n")
    return out


def benchmarks_section() -> list[str]:
    """The one-demonstration benchmarks of Hopper and Walker2d (and the random-initialisation
    ablation), with the reproduction check of their runs."""
    out: list[str] = []
    out.extend(imitation_section(
        "bench_continuous_imitation",
        "Neural imitation on Hopper-v5: WAIL vs GAIL vs BC, 1 demonstration, 1M steps",
        "Command: `OMP_NUM_THREADS=1 nohup nice python -m benchmarks.bench_continuous_imitation` "
        "(each run is `python -m continuous.train --env hopper --algo ALGO --demos 1 --seed S` with "
        "the defaults, whose WAIL and GAIL start from a BC-initialised policy θ⁽⁰⁾, 200 epochs). "
        "Target: WAIL's normalised score ≥ 0.9 within 1M steps, mean over 3 seeds; 1M steps in ≤ 15 min. "
        "Re-run on 2026-12-16 with the normaliser and feature-scaling fixes (code at commit 3b60bbc: function-preserving observation-statistics "
        "updates, feature scale max(expert, random-action std), ground cost truncated at twice the absorbing cost); the "
        "numbers before the fixes were WAIL 0.952 ± 0.052, GAIL 0.755 ± 0.206, BC 0.902 ± 0.044 (git history of this file)."))
    d = load("bench_continuous_imitation_repro.json")
    if d is not None:
        out.append("### Reproduction from the saved configuration\n")
        out.append(f"Command: `python -m benchmarks.check_reproduction` (file `benchmarks/results/bench_continuous_imitation_repro.json`, "
                   f"{machine(d)}). **This check is of the code before those fixes (commit 85afed7); the runs it compared "
                   f"are no longer committed, and it has not been repeated for the re-run above.** Runs of that benchmark were started again from scratch with the same code and "
                   f"seeds, on another day and under a different machine load, and their final evaluations compared with "
                   f"the summary (dated {d.get('summary_date')}):\n")
        out.append("| algo | seed | return (re-run) | return (summary) | normalised (re-run) | identical (return mean/std, length, score, steps) | wall time re-run / summary (s) |")
        out.append("|---|---|---|---|---|---|---|")
        for r in d.get("compared", []):
            out.append(f"| {r['algo'].upper()} | {r['seed']} | {f(r['rerun']['eval_return_mean'], 4)} | {f(r['committed']['eval_return_mean'], 4)} | "
                       f"{f(r['rerun']['normalized_score'], 4)} | {f(r['identical'])} | {f(r['rerun_wall_time_s'], 0)} / {f(r['committed_wall_time_s'], 0)} |")
        out.append("\nThe small files (config, `metrics.jsonl`, `results.json`, `final_model.pt`) of the current benchmark runs are committed in "
                   "`benchmarks/results/bench_continuous_imitation_runs/` (notebook 06 draws their curves and reward surfaces). "
                   "Wall times differ with the load of the shared machine; the throughput section below measures speed.\n")

    out.extend(imitation_section(
        "bench_continuous_imitation_nobcinit",
        "Ablation: random initial policy (the paper's θ⁽⁰⁾)",
        "Command: `python -m benchmarks.bench_continuous_imitation --algos wail gail --extra '{\"bc_init_epochs\": 0}' "
        "--name bench_continuous_imitation_nobcinit --out runs/bench_nobcinit`: as above but WAIL and GAIL start "
        "from a random policy, as in the paper's experiments."))

    if load("bench_continuous_imitation_walker.json") is not None:
        out.extend(imitation_section(
            "bench_continuous_imitation_walker",
            "Neural imitation on Walker2d-v5: WAIL vs GAIL vs BC, 1 demonstration, 1M steps",
            "Command: `OMP_NUM_THREADS=1 nohup nice python -m benchmarks.bench_continuous_imitation --env walker "
            "--name bench_continuous_imitation_walker --out runs/bench_walker` (defaults as for Hopper). Re-run on "
            "2026-12-16 with the same fixes (commit 3b60bbc), all three seeds with the same code; before the fixes: "
            "WAIL 0.977 ± 0.015, GAIL 0.841 ± 0.175, BC 0.744 ± 0.139. Run files: "
            "`benchmarks/results/bench_continuous_imitation_walker_runs/`."))
    return out


def findings() -> list[str]:
    """Headline change, late collapse (stability), CartPole study, Reacher / MountainCar."""
    out: list[str] = []
    out.append("### What the fixes changed, and what the headline now says\n")
    parts, names = [], set()
    for name, task in (("bench_continuous_imitation", "Hopper"),
                       ("bench_continuous_imitation_walker", "Walker2d")):
        d = load(f"{name}.json")
        if d is None:
            continue
        names |= {r["run_dir"].rsplit("/", 1)[-1] for r in d.get("runs", [])}
        by = {}
        for r in d.get("runs", []):
            if r.get("normalized_score") is not None:
                by.setdefault(r["algo"], []).append(r["normalized_score"])
        for other in ("gail", "bc"):
            if by.get("wail") and by.get(other):
                parts.append(f"{task}, WAIL {f(sum(by['wail']) / len(by['wail']))} against "
                             f"{other.upper()} {f(sum(by[other]) / len(by[other]))}: "
                             + _verdict(by["wail"], by[other], "WAIL ahead", "WAIL behind",
                                        "undecided") + f" ({len(by['wail'])} against "
                             f"{len(by[other])} seeds)")
    # the benchmarks' runs (names) that found a policy and lost it (final below best
    # monitored by > 0.1)
    lost = "".join(
        f" {r['env_id'].split('-')[0]} {r['algo'].upper()} seed {r['seed']} found a policy "
        f"monitored at {f(r['best_monitored'])} ("
        f"{'epoch chunk' if r['algo'] == 'bc' else 'iteration'} {r['best_iteration']}) and ended at "
        f"{f(r['final'])} (stability below)."
        for r in (load("stability.json") or {"runs": []})["runs"]
        if r["run"] in names and r["final_minus_best"] < -0.1)
    out.append("With the trust-region-safe normaliser and the metric-preserving feature scaling, on "
               "one demonstration's 1000 pairs at 1M steps (the benchmarks above; rule of "
               "[statistics](statistics.md)): " + "; ".join(parts) + "." + lost + " The 5-seed re-runs on the "
               "16x128 policy step are `one_demo_five_seeds.json`, and with plain statistics "
               "updates (today's on these tasks) `plain_obs_statistics_all_pairs.json` "
               "([the claims, decided](decisions.md)). "
               "What moves which number is attributed by the ablation grid below (absorbing cost, "
               "absorbing states off, BC init off, sampled-action demos) and its computed reading, "
               "\"What drives the result\".\n")
    d = load("stability.json")
    if d is not None:
        out.append("### Stability: final score minus best monitored score\n")
        out.append("Command: `python -m studies.stability` (file `studies/stability/stability.json`, "
                   f"{machine(d)}). For every committed run with monitoring evaluations (5 deterministic episodes "
                   "every 10 iterations; BC every chunk of epochs): the best monitored normalised score, the final "
                   "50-episode score, and their difference. The best of ~20 noisy 5-episode evaluations is biased "
                   "upwards, so differences down to about −0.1 are noise; below that a policy was found and lost.\n")
        out.append("| task | algo | seed | best monitored (iteration) | final | final − best |")
        out.append("|---|---|---|---|---|---|")
        for r in sorted(d["runs"], key=lambda r: (r["env_id"], r["algo"], r["seed"])):
            out.append(f"| {r['env_id']} | {r['algo'].upper()} | {r['seed']} | {f(r['best_monitored'])} ({r['best_iteration']}) | "
                       f"{f(r['final'])} | {f(r['final_minus_best'])} |")
        if find_result("stability.png").exists():
            out.append("\n![final minus best monitored score](../studies/stability/stability.png)\n")
    d = load("late_collapse.json")
    if d is not None:
        out.append("### Late collapse on CartPole: the reward's learning rate\n")
        out.append("Command: `OMP_NUM_THREADS=1 nice python -m studies.late_collapse` (file "
                   f"`studies/late_collapse/late_collapse.json`, {machine(d)}). WAIL, CartPole, 1 demo, 200k steps, "
                   "shipped CartPole defaults of 2026-12-16 (reward lr 3e-4) and two remedies, one per suspected cause. "
                   "'Lost' = final − best < −0.05; 'held' = fraction of monitoring evaluations at the maximum after the first one there.\n")
        out.append("| config | overrides | seeds | final score (mean) | final − best (mean) | runs lost | held |")
        out.append("|---|---|---|---|---|---|---|")
        for name, c in d["configs"].items():
            out.append(f"| {name} | `{json.dumps(c['overrides'])}` | {c['n']} | {f(c['final_mean'])} | "
                       f"{f(c['final_minus_best_mean'])} | {c['n_lost']} | {f(c['held_mean'], 2)} |")
        out.append("\nReading: once the policy matches the expert, the real-state part of the potential has nothing left "
                   "to measure: `wail/w1_real` sits at its 512-sample noise floor (~1.0 on CartPole) and "
                   "`wail/potential_gap_real` changes sign from one iteration to the next (−0.24 … 0.89 over iterations "
                   "181–193 of seed 0), while the survival part (`wail/abs_potential_gap`) stays pinned near the absorbing "
                   "cost (3.5–4.2 against c = 4.65). Each reward step re-fits that noise, and the policy follows it. A "
                   "3× smaller reward learning rate follows it less and kept every seed; an entropy bonus did not "
                   "remove the effect. The CartPole default is now reward lr 1e-4 (`TASK_DEFAULTS`). Walker2d WAIL "
                   "seed 0 shows the same signature at the MuJoCo default (3e-4); the lower rate on MuJoCo is the "
                   "ablation cell 'WAIL, reward lr 1e-4' below (its computed reading says what it changed).\n")
        if find_result("late_collapse.png").exists():
            out.append("![CartPole monitored returns per config](../studies/late_collapse/late_collapse.png)\n")
    d = load("reacher_mountaincar.json")
    if d is not None:
        out.append("### Reacher-v5 and MountainCar-v0 after the scaling fix, 1 demonstration\n")
        out.append("Command: `python -m continuous.sweep studies/reacher_one_demo/reacher_mountaincar.toml` (its "
                   "`sweep_results.json` and figure copied to `studies/reacher_one_demo/reacher_mountaincar.*`). Budgets: the task defaults, MountainCar "
                   "500k steps, Reacher 1M steps (the paper: 4M / 10M, 20000 and 50000 steps x 200 iterations, Table tbl:trpo_parameters). Before the fix neither task trained (a feature "
                   "constant in the demos became a coordinate of size 1000).\n")
        out.append("| task | algo | seed | steps | return | normalised | status |")
        out.append("|---|---|---|---|---|---|---|")
        for r in d["rows"]:
            out.append(f"| {r['task']} | {r['algo'].upper()} | {r['seed']} | {f(r.get('steps'))} | "
                       f"{f(r.get('return_mean'), 1)} | {f(r.get('normalized_score'))} | {r.get('status')} |")
        if find_result("reacher_mountaincar.png").exists():
            out.append("\n![Reacher and MountainCar, normalised score](../studies/reacher_one_demo/reacher_mountaincar.png)\n")
        out.extend(reacher_section(load("reacher_one_demo.json"), f))
    return out
