"""The speed page's sections: training throughput against the simulator (Hopper, Ant,
Humanoid), exact W1 against POT / HiGHS / cvxpy and graph W1, occupancy measures at scale.

Each ``*_section`` takes the parsed committed JSON (``None``: not there yet) and returns the
section's Markdown lines.
"""

from __future__ import annotations

from report._format import f, machine, todo

#: The throughput files: task -> file name (``python -m benchmarks.bench_continuous --env TASK``).
THROUGHPUT_FILES = {"hopper": "bench_continuous.json", "ant": "bench_continuous_ant.json",
                    "humanoid": "bench_continuous_humanoid.json"}
#: Target ratio of training to random stepping on Hopper (the policy-step work's target).
TARGET = 0.85


def step_budget(us: dict, random_us: float, target: float = TARGET) -> dict:
    r"""Where the time of one environment step goes, against a target ratio.

    With :math:`t_r` the random-stepping time per step, :math:`t_s` the time per step of
    sampling with the policy and :math:`t_u` the rest (reward step, TRPO, value fit, GAE), the
    ratio to random stepping is :math:`t_r / (t_s + t_u)`; with a free update it is at most
    the *ceiling* :math:`t_r / t_s`, and the target ratio :math:`q` leaves
    :math:`t_r / q - t_s` per step for the update (negative: out of reach at this sampling cost).

    us : microseconds per environment step of each part (``sampling``, ``reward_step``,
    ``trpo_step``, ``fit_value``, ``other``); random_us : :math:`t_r`.
    """
    sampling = us["sampling"]
    update = sum(v for k, v in us.items() if k != "sampling")
    return {"ratio": random_us / (sampling + update), "ceiling": random_us / sampling,
            "update_us": update, "update_allowed_us": random_us / target - sampling}


def throughput_section(files: dict[str, dict | None]) -> list[str]:
    """Training throughput against random stepping of the same vector env, per task: the
    table of each file, the time per environment step by part, and the 0.85x target."""
    out = ["\n## Training throughput\n",
           "Command: `OMP_NUM_THREADS=1 nice python -m benchmarks.bench_continuous --env TASK`. Files: "
           + ", ".join(f"`benchmarks/results/{n}` ({t.capitalize()})" for t, n in THROUGHPUT_FILES.items())
           + ". Baseline: the same `SyncVectorEnv` stepped with random actions in the same process, "
           f"rounds alternating with training (ratios are per round, under the same load). Target: "
           f"training ≥ {TARGET}× the baseline's steps/s on Hopper, the same ratio reported for Ant and "
           "Humanoid.\n"]
    summary = []
    for task, name in THROUGHPUT_FILES.items():
        d = files.get(name)
        out.append(f"\n### {task.capitalize()} ({d.get('env_id') if d else '?'})\n")
        if d is None:
            out.append(todo(f"{task} throughput", f"python -m benchmarks.bench_continuous --env {task}"))
            continue
        try:
            out.extend(_throughput_table(d))
            rnd_us = d.get("random_stepping_us_per_step_median")
            for algo, t in d.get("training", {}).items():
                us = t.get("us_per_step_median")
                if not us or not rnd_us:
                    continue
                b = step_budget(us, rnd_us)
                summary.append((task, algo, t, us, rnd_us, b))
        except Exception as e:  # a file of another layout: say so, do not guess
            out.append(f"> **TODO** — unexpected format ({e!r}); see the file.\n")
    if summary:
        out.append("\n### Where the time of one environment step goes\n")
        out.append("Microseconds per environment step, medians over rounds (each part's median separately, so "
                   "the parts' ratio differs a little from the table's median of per-round ratios). *Ceiling*: "
                   "the ratio to random stepping if the update (reward step, TRPO step, value fit, GAE and the "
                   f"rest) cost nothing, random stepping over sampling with the policy; *update allowed at {TARGET}×*: "
                   "what the target leaves per step for the update at this sampling cost.\n")
        out.append("| task | algo | random stepping | sampling with the policy | reward step | TRPO step | value fit | rest "
                   f"| ratio | ceiling | update allowed at {TARGET}× |")
        out.append("|---|---|---|---|---|---|---|---|---|---|---|")
        for task, algo, t, us, rnd_us, b in summary:
            name = algo.upper() if "[" not in algo else f"WAIL, `{algo[5:-1]}`"
            out.append(f"| {task.capitalize()} | {name} | {f(rnd_us, 0)} | {f(us['sampling'], 0)} | "
                       f"{f(us.get('reward_step'), 0)} | {f(us.get('trpo_step'), 0)} | {f(us.get('fit_value'), 0)} | "
                       f"{f(us.get('other'), 0)} | {f(b['ratio'], 2)} | {f(b['ceiling'], 2)} | {round(b['update_allowed_us'])} |")
        out.append("\n(Where a file's load average was above its 2 cores, sampling can come out faster than random "
                   "stepping and the ceiling above 1: the load's noise, not a gain.)\n")
        base = {(task, algo): (t, us) for task, algo, t, us, _, _ in summary}
        for task, algo, t, us, _, _ in summary:
            if "[" not in algo or (task, "wail") not in base:
                continue
            t0, us0 = base[(task, "wail")]
            out.append(f"* {task.capitalize()}, WAIL with `{algo[5:-1]}` (same rounds): reward step "
                       f"{f(us0['reward_step'], 0)} → {f(us['reward_step'], 0)} µs per step "
                       f"({f(us0['reward_step'] / us['reward_step'], 1)}× faster), ratio to random stepping "
                       f"{f(t0['ratio_to_random_stepping_median'], 2)} → {f(t['ratio_to_random_stepping_median'], 2)} "
                       f"(median of rounds).")
        hop = [s for s in summary if s[0] == "hopper" and s[1] == "wail"]
        if hop:
            _, _, t, us, rnd_us, b = hop[0]
            met = t["ratio_to_random_stepping_median"] >= TARGET
            out.append(
                f"\n**Hopper against the {TARGET}× target: {'met' if met else 'not met'}** (WAIL "
                f"{f(t['ratio_to_random_stepping_median'], 2)}). "
                + ("" if met else
                   f"Sampling with the policy alone costs {f(us['sampling'] / rnd_us, 2)}× random stepping (the policy's "
                   f"forward pass, the observation normaliser and the rollout buffer on top of the simulator), so even a "
                   f"free update would reach only {f(b['ceiling'], 2)}×; "
                   + (f"the target leaves {b['update_allowed_us']:.0f} µs per step" if b["update_allowed_us"] > 0
                      else "the target leaves nothing per step (sampling alone is below it)")
                   + f" for an update that costs {f(b['update_us'], 0)} µs "
                   "(one reward step, one TRPO step, the value fit, GAE)"
                   + (f", so the update would have to be {b['update_us'] / b['update_allowed_us']:.1f}× cheaper"
                      if b["update_allowed_us"] > 0 else "")
                   + ". Its parts are the algorithm's own work (the value fit's Adam steps, the conjugate-gradient "
                   "solve, the reward's Adam steps), not overhead that a faster loop removes at the same numbers; "
                   "within one single-threaded process that steps the simulator and updates in turn, the target "
                   "needs the update to run beside the sampling (another core), which the one-run-per-core "
                   "campaign does not have to spare. What the update costs per sample is the knob (fewer value epochs, "
                   "larger batches per update), and those change the numbers, so they go through the policy step's "
                   "score check first ([policy step](policy_step.md)).")
                + "\n")
    return out


def _throughput_table(d: dict) -> list[str]:
    """One task's file: machine, load, random stepping (sync and async), the per-algorithm table."""
    out = [machine(d) + f"; load average before {[round(x, 1) for x in d.get('loadavg_before', [])]}\n"]
    rounds = d.get("rounds", [])
    out.append(f"{len(rounds)} rounds; in each, the same `SyncVectorEnv` ({d.get('n_envs')} envs, "
               f"{f(d.get('steps_per_iteration'))} steps per iteration) is stepped with random actions, then "
               f"{d.get('iterations_per_round')} training iterations of each algorithm run (demos: {d.get('demos')}). "
               f"Random stepping, median over rounds: {f(d.get('random_stepping_steps_per_s_median'), 0)} steps/s"
               + (f"; the same through `AsyncVectorEnv` (one process per env): "
                  f"{f(d.get('async_random_stepping_steps_per_s_median'), 0)} steps/s, so sync/async = "
                  f"{f(d.get('sync_over_async_median'), 2)}" if 'sync_over_async_median' in d else "")
               + ".\n")
    out.append("| algo | steps/s (median) | ratio to random stepping (median) | ratio per round | time sampling | "
               "time in TRPO step | time in value regression |")
    out.append("|---|---|---|---|---|---|---|")
    for algo, t in d.get("training", {}).items():
        per = ", ".join(f(x, 2) for x in t.get("ratio_per_round", []))
        name = algo.upper() if "[" not in algo else f"WAIL with `{algo[5:-1]}` (not the default)"
        out.append(f"| {name} | {f(t.get('steps_per_s_median'), 0)} | {f(t.get('ratio_to_random_stepping_median'), 2)} | {per} | "
                   f"{f(t.get('sampling_fraction_median'), 2)} | {f(t.get('trpo_step_fraction_median'), 2)} | "
                   f"{f(t.get('fit_value_fraction_median'), 2)} |")
    out.append("\n(Time fractions are shares of the training iteration's wall time.) "
               f"Peak RSS {f(d.get('peak_rss_mib'), 0)} MiB; WAIL at this rate: "
               f"{f(d.get('minutes_per_1M_steps_wail'), 1)} min per 1M steps.\n")
    return out


def ot_section(d: dict | None) -> list[str]:
    """Exact W1 with its potential against POT, HiGHS and cvxpy; graph W1 (``bench_ot.json``)."""
    out: list[str] = []
    out.append("\n## Exact W1 with its all-pairs Lipschitz potential vs POT, HiGHS, cvxpy; graph W1\n")
    out.append("Command: `nice python -m benchmarks.bench_ot`. File: `benchmarks/results/bench_ot.json`. "
               "Targets: `wasserstein` ≤ 1.2× POT's `ot.emd2` (the potential must cost little on top); "
               "graph W1 with 10^5 state-actions in < 10 s.\n")
    if d is None:
        out.append(todo("OT timings", "python -m benchmarks.bench_ot"))
    else:
        try:
            dense_src = {**d, "machine": d["dense_machine"]} if "dense_machine" in d else d
            out.append(machine(dense_src) + "\n")
            out.append("Dense (random point cloud in R^4, Euclidean cost, Dirichlet(1) measures; seconds, best of repeats):\n")
            out.append("| n | POT emd2 | ours (emd + potential) | ratio | abs. value diff. to POT | Lipschitz violation | HiGHS primal | HiGHS dual | cvxpy | peak heap ours (MiB) |")
            out.append("|---|---|---|---|---|---|---|---|---|---|")
            for r in d.get("dense", []):
                out.append(f"| {r['n']} | {f(r.get('pot_emd2_s'))} | {f(r.get('ours_emd_s'))} | {f(r.get('ratio_ours_vs_pot'), 2)} | "
                           f"{f(r.get('abs_value_diff_vs_pot'))} | {f(r.get('potential_lipschitz_violation'))} | {f(r.get('highs_primal_s'), 2)} | "
                           f"{f(r.get('highs_dual_s'), 2)} | {f(r.get('cvxpy_s'), 2)} | {f(r.get('heap_peak_mib_ours'), 1)} |")
            g = d.get("graph", {})
            gs = g.get("settings", {})
            out.append(f"\nGraph W1 (`wasserstein_graph`, Beckmann min-cost flow on `gridworld_sa_graph`; command "
                       f"`nice python -m benchmarks.bench_ot --only graph`); {machine(d)}; load average at start "
                       f"{', '.join(f(x, 2) for x in gs.get('load_average_at_start', []))}, niceness {gs.get('niceness', '?')}. "
                       "Each measurement runs in a fresh subprocess: wall and CPU seconds of the whole call (validation, components, "
                       "solve, potential repair), peak RSS of that process, primal-dual gap `value - <r, q - p>` (the certificate), "
                       "HiGHS IPM (`solver=\"ipm\"`) as the baseline at 10^4, and at 10^5 the same solver with LEMON's "
                       f"default pivot rule `block_search` as the baseline of the pivot rule used (`{gs.get('pivot_rule', '?').split()[0]}`).\n")
            chk = g.get("check_10x10_walls")
            if chk:
                out.append(f"Cross-check on a 10×10 grid with walls (n = {chk['n']}) against POT `ot.emd2` on the all-pairs shortest paths: "
                           f"abs. value difference {f(chk.get('network_abs_value_diff'))} (network), {f(chk.get('ipm_abs_value_diff'))} (IPM); "
                           f"all-pairs Lipschitz violation of the potential {f(chk.get('network_potential_lipschitz_violation'))} (network), "
                           f"{f(chk.get('ipm_potential_lipschitz_violation'))} (IPM).\n")
            wl = gs.get("workloads", {})
            if wl:
                out.append("Workloads: " + "; ".join(f"`{k}`: {v}" for k, v in wl.items()) + ".\n")
            out.append("| n (state-actions) | edges | workload | network wall s | network CPU s | peak RSS MiB | primal-dual gap | edge-Lipschitz violation | IPM wall s | IPM / network (CPU) | abs. value diff. to IPM | block_search wall s | block_search / default (wall) | load avg (1 min) | note |")
            out.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
            for r in g.get("grids", []):
                n_sa = r.get("n", 4 * r["side"] ** 2)
                la = r.get("load_average_before") or r.get("load_average_at_kill") or [None]
                out.append(f"| {f(n_sa)} | {f(r.get('edges'))} | {r.get('workload', '')} | {f(r.get('wall_s'), 2)} | {f(r.get('cpu_s'), 2)} | "
                           f"{f(r.get('peak_rss_mib'), 0)} | {f(r.get('dual_gap'))} | {f(r.get('edge_lipschitz_violation'))} | "
                           f"{f(r.get('ipm_wall_s'), 2)} | {f(r.get('ipm_over_network_cpu'), 1)} | {f(r.get('abs_value_diff_vs_ipm'))} | "
                           f"{f(r.get('block_search_wall_s'), 2)} | {f(r.get('block_search_over_default_wall'), 2)} | "
                           f"{f(la[0], 2)} | {r.get('note', '')} |")
        except Exception as e:
            out.append(f"> **TODO** — unexpected format ({e!r}); see the file.\n")
    return out


def occupancy_section(d: dict | None) -> list[str]:
    """Occupancy measures at scale (``occupancy.json``)."""
    out: list[str] = []
    out.append("\n## Occupancy measures at scale\n")
    out.append("Command: `python -m benchmarks.bench_occupancy`. File: `benchmarks/results/occupancy.json`. "
               f"Target: {d.get('target') if d else 'S = 10^6 under 3 s'}.\n")
    if d is None:
        out.append(todo("occupancy timings", "python -m benchmarks.bench_occupancy"))
    else:
        try:
            load_end = d.get("load_average_at_end")
            out.append(machine(d) + f"; target met: {d.get('target_met')}"
                       + ("" if load_end is None else f"; load average at the end {f(load_end[0], 2)} (1 min) on {d.get('machine', {}).get('cores', '?')} cores")
                       + "\n")
            out.append("Wall times are best-of-3 below 10^6 states, single runs at 10^6; `load` is the 1-minute load average "
                       "after the row (the machine is shared, so wall time exceeds CPU time when it is above the core count). "
                       "Solver `hybrid`: power iteration from μ0, handed to BiCGSTAB (preconditioned by I + γP_π^T) once a step "
                       "shrinks the ℓ1 residual by less than 0.5 — after 3 steps on gridworlds, never on Garnets; every "
                       "iterative route stops at an ℓ1 flow residual ≤ 1e-12 (1 − γ), i.e. ‖ρ − ρ_π‖₁ ≤ 1e-12 (unless it stagnates "
                       "at the double-precision floor, which only matters for γ near 1; see `wail_ref.occupancy.state_occupancy`). The power "
                       "iteration baseline is an independent loop from (1 − γ)μ0 on a CSR copy of P_π^T, stopped at a max-abs "
                       "change of 1e-12.\n")
            out.append("| MDP | S | solver | `occupancy_measure` wall (s) | CPU (s) | load | flow residual (max) | BiCGSTAB forced (s) | "
                       "GMRES forced (s) | power iteration baseline (s) | baseline / ours | sparse LU (s) |")
            out.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
            for r in d.get("rows", []):
                row_load = r.get("load_average")
                out.append(f"| {r['mdp']} | {f(r['n_states'])} | {r.get('solver')} | {f(r.get('occupancy_s'))} | {f(r.get('occupancy_cpu_s'))} | "
                           f"{'—' if row_load is None else f(row_load[0], 2)} | {f(r.get('flow_residual'))} | {f(r.get('bicgstab_s'))} | {f(r.get('gmres_s'))} | "
                           f"{f(r.get('power_iteration_s'))} | {f(r.get('power_vs_ours'), 2)} | {f(r.get('lu_s'))} |")
        except Exception as e:
            out.append(f"> **TODO** — unexpected format ({e!r}); see the file.\n")
    return out
