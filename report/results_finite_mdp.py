"""The halves-meet page's section, from ``bench_finite_mdp.json`` (called by :mod:`report.pages`).

Every number is read from the JSON; the sentences around them say what the numbers are, and the
findings quote them (a finding whose numbers are missing is left out).
"""

from __future__ import annotations

TITLE = "The two halves meet: neural WAIL on a finite MDP against the exact solution"


def _pick(seq, k):
    return seq[k] if seq and -len(seq) <= k < len(seq) else None


def section(d: dict | None, f, machine, todo) -> list[str]:
    """Markdown lines of the section; ``f``, ``machine``, ``todo`` are :mod:`report._format`'s helpers."""
    out = [f"\n## {TITLE}\n"]
    out.append(
        "Command: `OMP_NUM_THREADS=1 nice python -m benchmarks.bench_finite_mdp` (sections `env`, `reward`, "
        "`policy`, `loop`; `--only` reruns some). File: `benchmarks/results/bench_finite_mdp.json`. The "
        "neural code of `continuous/` runs on `finite-garnet` (`continuous/finite_env.py`: a Garnet MDP with 10 "
        "states, 3 actions, γ = 0.9, one-hot observations, episodes cut with probability 1 − γ per step and the cut "
        "reported as a truncation; expert = the exact soft-optimal policy of the true reward at temperature 0.05, "
        "20 shipped demonstrations), where `wail_ref` computes the exact answers. Ground cost on both sides: the "
        "Euclidean cost of the one-hot [s, a] features (`finite_env.onehot_cost`). λ is the paper's entropy weight "
        "(`wail_ref` convention, temperature λ/(1 − γ)). The calls on both sides are mapped in "
        "[api_map.md](api_map.md); notebook 07 draws the curves. Fast versions of each check are tests in "
        "`tests/test_finite_env.py` and `tests/test_learners.py`.\n")
    if d is None:
        out.append(todo("the finite-MDP checks", "python -m benchmarks.bench_finite_mdp"))
        return out
    out.append(machine(d) + "\n")
    sec = d.get("sections", {})
    try:
        _env(sec.get("env"), out, f)
        _reward(sec.get("reward"), out, f)
        _policy(sec.get("policy"), out, f)
        _loop(sec.get("loop"), out, f)
    except Exception as e:  # format changed
        out.append(f"> **TODO** — `bench_finite_mdp.json` has an unexpected format ({e!r}); see the file.\n")
    return out


def _cpu(s) -> str:
    return (f" ({s.get('cpu_s_total', 0):.0f} CPU s, {s.get('wall_s', 0):.0f} s wall; load average at the end "
            f"{s.get('load_average_at_end', [0])[0]:.1f}{'; QUICK sizes' if s.get('quick') else ''})")


def _env(e, out, f):
    out.append("### The environment: sampled occupancy against `occupancy_measure`\n")
    if e is None:
        out.append("> **TODO** — section `env` not run yet.\n")
        return
    out.append(f"ℓ1 distance between the occupancy the neural code samples (`rewards.rollout_samples` of a `Sampler` batch, "
               f"{e['n_envs']} envs, after 50 burn-in steps, absorbing mass counted as error) and the exact ρ_π, mean over "
               f"{len(e['seeds'])} seeds, against the number of steps n; `limit` is the exact n → ∞ error of the variant "
               f"and `slope` the log-log slope over n (Monte Carlo: −1/2){_cpu(e)}.\n")
    for pname, res in e["policies"].items():
        out.append(f"**{pname} policy**\n")
        out.append("| sampling | " + " | ".join(f"n = {f(n)}" for n in e["n"]) + " | slope | limit | absorbing mass |")
        out.append("|---|" + "---|" * (len(e["n"]) + 3))
        for name, r in res.items():
            out.append(f"| {name} | " + " | ".join(f(x) for x in r["l1_mean"]) + f" | {f(r['slope_loglog'], 2)} | "
                       f"{f(r.get('l1_limit_exact'))} | {f(_pick(r.get('absorbing_mass'), -1))} |")
        out.append("")
    out.append("*Reading.* Only the geometric cut reported as a truncation (and wail_ref's own samplers) has a zero "
               "limit. Reported as a termination, each cut episode gets an absorbing sample of weight H − T "
               "(`continuous.rewards.rollout_samples`), which takes almost all of the mass: geometric termination is a "
               "time-limit truncation of a non-terminating MDP, not a failure. Without a cut the steps follow the "
               "undiscounted visitation of the first H steps, whose limit is not ρ_π for either time limit.\n")


def _reward(r, out, f):
    out.append("### Check 1 — the reward step against `maximize_ot_dual` and the Kantorovich potential\n")
    if r is None:
        out.append("> **TODO** — section `reward` not run yet.\n")
        return
    out.append(f"Fixed policy ({r['policy']}) and expert ({r['expert']}) measures; `learners.fit_potential` = the "
               f"Trainer's reward step alone (2×100 tanh `ScalarNet` on one-hot [s, a, absorbing] inputs, Adam lr "
               f"{f(r['lr'])}, `OccupancySamples.sample` minibatches, `rewards.wail_dual_objective`, L2 Ω). Gap = exact "
               f"maximum of the regularised dual (L-BFGS) − the dual at the network's potential, both on the exact "
               f"measures; potential distances are weighted ℓ2 distances after centring ({r['weights_for_potential_distance']}). "
               f"W1 = {f(r['W1'], 4)}{_cpu(r)}.\n")
    out.append("| ε | W_ε − W1 (exact) | Lipschitz violation of the exact W_ε potential | exact W_ε potential to the Kantorovich potential | neural gap (full batch), by steps | neural potential to the exact W_ε one | neural potential to the Kantorovich one | neural ⟨r, ρ_E − ρ_π⟩ − W1 |")
    out.append("|---|---|---|---|---|---|---|---|")
    for row in r["epsilon_limit"]:
        fb = row["full_batch"]
        gaps = ", ".join(f"{k}: {f(g)}" for k, g in zip(fb["steps"], fb["gap"], strict=True))
        out.append(f"| {f(row['epsilon'])} | {f(row['exact_minus_W1'])} | {f(row['exact_violation'])} | "
                   f"{f(row['exact_distance_to_kantorovich'])} | {gaps} | {f(fb['potential_distance'][-1])} | "
                   f"{f(fb['distance_to_kantorovich'][-1])} | {f(fb['transport_value'][-1] - r['W1'])} |")
    mb = r.get("minibatch", [])
    if mb:
        out.append(f"\nMinibatches (ε = {f(mb[0]['epsilon'])}, each step draws B policy and B expert samples):\n")
        out.append("| B | " + " | ".join(f"gap after {k} steps" for k in mb[0]["steps"]) + " | potential distance at the end | CPU s |")
        out.append("|---|" + "---|" * (len(mb[0]["steps"]) + 2))
        for row in mb:
            out.append(f"| {row['minibatch']} | " + " | ".join(f(g) for g in row["gap"]) +
                       f" | {f(row['potential_distance'][-1])} | {f(row['cpu_s'], 1)} |")
    sm = r.get("samples", [])
    if sm:
        out.append("\nThe policy measure from n rollout steps (the Trainer's `rollout_samples`, minibatches of 256), "
                   "evaluated on the exact problem:\n")
        out.append("| n steps | ‖ρ̂_π − ρ_π‖₁ | gap of the exact optimum of the sampled problem | neural gap at the end | neural potential distance |")
        out.append("|---|---|---|---|---|")
        for row in sm:
            out.append(f"| {f(row['n_steps'])} | {f(row['l1_rho_hat'])} | {f(row['exact_optimum_of_sampled_problem_gap'])} | "
                       f"{f(row['gap'][-1])} | {f(row['potential_distance'][-1])} |")
    out.append("\n*Reading.* On the exact measures the neural reward step reaches the exact optimum of the same "
               "regularised dual (the full-batch gap column); minibatches leave a noise floor that shrinks with B "
               "(the minibatch objective is unbiased, `tests/test_rewards.py`), and rollout samples add the statistical "
               "error of ρ̂_π, of the size of the exact optimum of the sampled problem. As ε → 0 the regularised "
               "potential approaches the Kantorovich potential; the L2 single-potential value approaches W1 from "
               "above.\n")


def _policy(p, out, f):
    out.append("### Check 2 — the policy step against `soft_value_iteration`\n")
    if p is None:
        out.append("> **TODO** — section `policy` not run yet.\n")
        return
    out.append(f"`continuous.soft_rl` (the Trainer's TRPO + GAE step, reward r − λ_c log π_old with λ_c = "
               f"`TrainConfig.entropy_weight`) on the fixed {p['reward']}, {p['iterations']} iterations of "
               f"{f(p['batch'])} steps. Targets: ρ of `soft_value_iteration(r*, temperature)` at the temperature "
               f"λ/(1 − γ) = {f(p['temperature'])} (\"right\"; it is π* itself: ‖ρ − ρ*‖₁ = "
               f"{f(p['pi_star_vs_soft_optimal_l1'])}) and at λ = {f(p['lambda'])} (\"wrong\"); the two are "
               f"{f(p['right_vs_wrong_target_l1'])} apart. Tail = last 20 % of the iterations; soft-value gap = "
               f"μ0·(V*_α − V^π_α) ≥ 0{_cpu(p)}.\n")
    out.append("| run | ‖ρ − ρ_right‖₁ final | tail mean | tail-average occupancy | ‖ρ − ρ_wrong‖₁ tail-average | soft-value gap final | CPU s |")
    out.append("|---|---|---|---|---|---|---|")
    for name, r in p["runs"].items():
        out.append(f"| {name} | {f(r['right']['final_l1'])} | {f(r['right']['tail_mean_l1'])} | "
                   f"{f(r['right']['tail_average_occupancy_l1'])} | {f(r['wrong']['tail_average_occupancy_l1'])} | "
                   f"{f(r['soft_value_gap'][-1])} | {f(r['cpu_s'], 1)} |")
    out.append("\n*Reading.* With `TrainConfig.entropy_weight` = λ/(1 − γ) the neural policy step converges to the "
               "soft-optimal policy of the tabular temperature (and with it to the exact optimum π*); with λ it "
               "converges to another policy, the soft optimum at temperature λ. The conventions agree only through "
               "`temperature_for`: `continuous.WAIL(entropy_weight=λ)` converts, `TrainConfig.entropy_weight` is "
               "per step. The last iterate of a constant trust region keeps a noise floor that a decaying one "
               "removes.\n")


def _loop(lp, out, f):
    out.append("### Check 3 — the whole loop against `wasserstein_apprenticeship` and tabular Algorithm 1\n")
    if lp is None:
        out.append("> **TODO** — section `loop` not run yet.\n")
        return
    ex = lp["exact"]
    out.append(f"λ = {f(lp['lambda'])} (temperature {f(lp['temperature'])}), L2 ε = {f(lp['epsilon'])}, expert "
               f"measure = {lp['expert_measure']}. Exact optimum of Eq. (claim) on that measure "
               f"(`wasserstein_apprenticeship`): objective −λH + W = {f(ex['objective'], 4)}, "
               f"‖ρ* − ρ̂_E‖₁ = {f(ex['l1_rho_star_to_rho_E'])} (to the true expert's ρ: "
               f"{f(ex['l1_rho_star_to_true_expert'])}); the uniform policy starts {f(ex['l1_uniform_to_rho_star'])} away. "
               f"The ε-regularised program (`regularized_apprenticeship`) has its optimum ρ_ε at "
               f"{f(ex['l1_rho_reg_to_rho_star'])} from ρ*; the fixed point of Algorithm 1 with the potential as reward "
               f"(exact measures, best-response reward: `wail_ref.WAIL(mode=\"exact\", reward_solver=\"lbfgs\")`), which "
               f"is what the neural loop samples, is at {f(ex['l1_fixed_point_to_rho_star'])} from ρ* (objective gap "
               f"{f(ex['fixed_point_objective_gap'])}). Exact GAIL optimum (`gail_apprenticeship`): ‖ρ_G − ρ̂_E‖₁ = "
               f"{f(ex['l1_gail_to_rho_E'])}. Neural runs: `continuous.WAIL` / `GAIL` with 1024 steps per iteration, "
               f"50 Adam reward steps per iteration (the finite task's default; lr 1e-3, minibatch 256), trust region 0.01 unless said. Tail = last 20 % of "
               f"the iterations; \"tail-average\" = the occupancy averaged over it (a mixture policy); \"greedy\" = "
               f"the arg-max policy that the CLI's deterministic evaluation runs{_cpu(lp)}.\n")
    out.append("| run | iterations | ‖ρ − ρ*‖₁ at 10 | at the end | tail mean | tail-average | objective gap, tail-average | tail-average to ρ_ε | tail-average to the fixed point | greedy final | CPU s |")
    out.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, r in lp["runs"].items():
        if "iterations" in r:  # the sampled tabular learners: one fit per iteration count
            for it, l1, g in zip(r["iterations"], r["l1"], r["objective_gap"], strict=True):
                out.append(f"| {name} | {it} | — | {f(l1)} | — | — | {f(g)} (final) | — | — | — | — |")
            continue
        l1 = r["l1"]
        out.append(f"| {name} | {len(l1) - (1 if name.startswith('tabular Algorithm') else 0)} | {f(_pick(l1, 9))} | "
                   f"{f(l1[-1])} | {f(r.get('tail_mean_l1'))} | {f(r.get('tail_average_occupancy_l1'))} | "
                   f"{f(r.get('tail_average_objective_gap'))} | {f(r.get('tail_average_l1_to_rho_reg'))} | "
                   f"{f(r.get('tail_average_l1_to_fixed_point'))} | "
                   f"{f(r.get('greedy_final_l1'))} | {f(r.get('cpu_s'), 1)} |")
    out.append("\n(GAIL rows: distances to the exact GAIL optimum ρ_G and gaps of −λH + 2 JS − log 4.)\n")
    extra = []
    if "l1_rho_star_at_lambda_times_1_minus_gamma" in ex:
        extra.append(f"the exact optimum at λ(1 − γ) (what the unconverted entropy weight solves) is "
                     f"{f(ex['l1_rho_star_at_lambda_times_1_minus_gamma'])} from ρ*")
    if "l1_rho_star_of_gamma_0.99_problem_in_the_0.9_mdp" in ex:
        extra.append(f"the exact optimum of the γ = 0.99 problem, run in the γ = 0.9 MDP, is "
                     f"{f(ex['l1_rho_star_of_gamma_0.99_problem_in_the_0.9_mdp'])} from ρ*")
    if extra:
        out.append("For the ablations: " + "; ".join(extra) + ".\n")
    out.append(_attribution(lp, f))


def _attribution(lp: dict, f) -> str:
    """The attribution paragraph, read off the table: each ablation's tail-average distance to
    ρ* against its reference row of the same seed (the default; for a "5 reward steps" ablation
    the 5-step row), judged against the spread between the reference's seeds (a difference
    inside it is not attributed to the change)."""
    runs, ex = lp["runs"], lp["exact"]
    key = "tail_average_occupancy_l1"

    def family(prefix: str) -> dict[str, float]:
        return {k: r[key] for k, r in runs.items() if k.startswith(prefix) and key in r}

    fams = {"default": family("neural WAIL (defaults"),
            "5 steps": family("neural WAIL, 5 reward steps")}
    if len(fams["default"]) < 2:
        return "*Attribution*: needs the default run on two seeds.\n"

    def ref_of(fam: dict[str, float]) -> tuple[float, float, float, float]:
        s0 = next(v for k, v in fam.items() if k.endswith("[seed 0]"))
        return s0, min(fam.values()), max(fam.values()), max(fam.values()) - min(fam.values())

    d0, dlo, dhi, dspread = ref_of(fams["default"])
    parts = [f"*Attribution* (tail-average ‖ρ − ρ*‖₁; seed noise = the spread between a reference "
             f"row's two seeds). The default (50 reward steps per iteration) ends {f(dlo)}–{f(dhi)} "
             f"from ρ*."]
    dflt = [r for k, r in runs.items() if k.startswith("neural WAIL (defaults")]
    if all("tail_average_l1_to_rho_reg" in r for r in dflt):
        reg = [r["tail_average_l1_to_rho_reg"] for r in dflt]
        fp = [r["tail_average_l1_to_fixed_point"] for r in dflt]
        parts.append(
            f"It is nearer still to ρ_ε, the optimum of the ε-regularised program ({f(min(reg))}–{f(max(reg))}; "
            f"ρ_ε is {f(ex['l1_rho_reg_to_rho_star'])} from ρ*), and far from the fixed point of the "
            f"potential-as-reward loop with a best-response reward ({f(min(fp))}–{f(max(fp))}): with a "
            f"warm-started reward that takes a few gradient steps per iteration the loop behaves like "
            f"primal–dual ascent on the regularised program (our reading, as `policy_reward=\"dual_gradient\"` "
            f"does in the tabular learner), not like the best-response iteration.")
    if len(fams["5 steps"]) >= 2:
        f0, flo, fhi, fspread = ref_of(fams["5 steps"])
        parts.append(f"With 5 reward steps (the MuJoCo default) it ends {f(flo)}–{f(fhi)}: the "
                     f"potential lags the policy, and the last iterate oscillates instead of settling "
                     f"(the l1 curves).")
    else:
        f0 = fspread = None
    for name, r in runs.items():
        if not name.startswith("ablation:") or key not in r:
            continue
        five = "5 reward steps" in name and f0 is not None
        ref, spread = (f0, fspread) if five else (d0, dspread)
        d = r[key] - ref
        verdict = ("within seed noise" if abs(d) <= spread else
                   f"{'worse' if d > 0 else 'better'} by {f(abs(d))}")
        parts.append(f"{name.removeprefix('ablation: ')}: {f(r[key])} against "
                     f"{'the 5-step' if five else 'the default'} seed 0 ({f(ref)}), {verdict};")
    parts.append(
        "(two seeds give only a rough noise level; the 8x-samples row is worse than its reference and we "
        "have not found why: more policy samples alone do not remove the oscillation);")
    parts.append(
        f"for comparison, the exact optimum moves by {f(ex.get('l1_rho_star_at_lambda_times_1_minus_gamma'))} "
        f"when λ is not converted (so a change in that row is the loop's dynamics at a 1/(1 − γ) times lower "
        f"temperature, not a different optimum) and by {f(ex.get('l1_rho_star_of_gamma_0.99_problem_in_the_0.9_mdp'))} "
        f"when the learner's γ is wrong (a different problem). The idealised fixed point of the "
        f"potential-as-reward loop (exact measures, best-response reward) is {f(ex['l1_fixed_point_to_rho_star'])} "
        f"from ρ*, and tabular Algorithm 1 on exact measures ends "
        f"{f(runs.get('tabular Algorithm 1, exact measures (wail_tabular, delta 0.01)', {}).get(key))} from ρ* "
        f"(tail-average); the absorbing-state machinery is inert here because the MDP never terminates (the "
        f"cut is a truncation, see the environment table).")
    return " ".join(parts) + "\n"
