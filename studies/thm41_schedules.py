"""Study: Theorem 4.1 schedules, the exact apprenticeship routes, and GAIL vs WAIL rewards.

Run from the repository root (about 2-4 minutes on one core; checkpointed after each part into
``studies/thm41_schedules/thm41_schedules.json``)::

    nice python -m studies.thm41_schedules            # full run
    nice python -m studies.thm41_schedules --quick    # fewer iterations

Parts
-----
``schedules``: tabular Algorithm 1 (``wail_tabular``) on a 4-state, 3-action MDP (gamma = 0.9,
lambda = 0.05, L2 epsilon = 0.01, expert 0.9-greedy), for KL schedules with
sum sqrt(delta_k) < inf (power p = 4, p = 2.5, geometric) and = inf (constant, harmonic):
distance to the exact optimum of Eq. (claim), objective gap, the a-priori ball radius
sum sqrt(2 delta_k)/(1-gamma), the certified gap of the limit and the smallest slack of every
proof inequality (``proof_checks``), plus how often the paper's literal step bound fails.
``epsilon_bias``: the harmonic schedule's plateau distance for epsilon in {0.05, 0.01, 0.002}.
``routes``: agreement of the primal / adversarial / IRL_psi programs and their solve times
for growing n = S * A. ``gail_vs_wail``: reward spreads and recovered policies vs lambda.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks._machine import peak_rss_mib, write_result
from wail_ref import (
    FiniteMDP,
    occupancy_measure,
    soft_value_iteration,
    temperature_for,
    value_iteration,
)
from wail_ref.apprenticeship import (
    adversarial_apprenticeship,
    apprenticeship_dual_value,
    apprenticeship_objective,
    gail_apprenticeship,
    irl_psi,
    wasserstein_apprenticeship,
)
from wail_ref.convergence import (
    kl_schedule,
    proof_checks,
    regularized_apprenticeship,
    schedule_ball_radius,
    wail_tabular,
)
from wail_ref.costs import euclidean_cost
from wail_ref.ot import lipschitz_violation

HERE = Path(__file__).resolve().parent / "thm41_schedules"  # this study's grids and results


def _random_mdp(S: int, A: int, seed: int, gamma: float = 0.9) -> FiniteMDP:
    rng = np.random.default_rng(seed)
    return FiniteMDP(
        rng.dirichlet(np.ones(S), size=(S, A)), 0.5 * rng.dirichlet(np.ones(S)) + 0.5 / S, gamma,
        state_features=rng.normal(size=(S, 2)), action_features=np.eye(A),
    )


def _expert(mdp: FiniteMDP, seed: int, greedy: float = 0.9) -> np.ndarray:
    rng = np.random.default_rng(seed + 1000)
    S, A = mdp.n_states, mdp.n_actions
    return np.eye(A)[rng.integers(0, A, size=S)] * greedy + (1 - greedy) / A


def schedules(n_iter: int) -> list[dict]:
    # the same problem as tests/test_convergence.py::_problem
    rng = np.random.default_rng(1)
    mdp = FiniteMDP(
        rng.dirichlet(np.ones(4), size=(4, 3)), 0.5 * rng.dirichlet(np.ones(4)) + 0.5 / 4, 0.9,
        state_features=rng.normal(size=(4, 2)), action_features=np.eye(3),
    )
    pi_E = np.eye(3)[rng.integers(0, 3, size=4)] * 0.9 + 0.1 / 3
    D = euclidean_cost(mdp.sa_features())
    rho_E = occupancy_measure(mdp, pi_E)
    lam = 0.05
    ref = wasserstein_apprenticeship(mdp, rho_E, D, lam)
    runs = [
        ("power", 1e-2, {"power": 4.0}, True),
        ("power", 1e-4, {"power": 4.0}, True),
        ("power", 1e-2, {"power": 2.5}, True),
        ("geometric", 1e-2, {"ratio": 0.9}, True),
        ("harmonic", 1e-2, {}, False),
        ("constant", 1e-3, {}, False),
        ("constant", 1e-4, {}, False),
    ]
    out = []
    for kind, d0, kw, summable in runs:
        deltas = kl_schedule(kind, n_iter, d0, **kw)
        t0 = time.perf_counter()
        res = wail_tabular(mdp, rho_E, D, lam, deltas, optimum=ref.occupancy,
                           optimal_objective=ref.objective)
        secs = time.perf_counter() - t0
        pc = proof_checks(res, rho_E, D)
        radius = schedule_ball_radius(kind, d0, mdp.gamma, **kw)
        tail = schedule_ball_radius(kind, d0, mdp.gamma, start=n_iter, **kw)
        fields = ("kl_slack", "pinsker_slack", "occupancy_slack", "dual_step_slack",
                  "corrected_bound_slack", "paper_bound_slack", "occupancy_paper_slack",
                  "cauchy_slack", "occupancy_cauchy_slack")
        checkpoints = sorted({0, 10, 100, n_iter // 4, n_iter // 2, n_iter})
        out.append({
            "schedule": kind, "delta0": d0, **kw, "summable_sqrt": summable,
            "iterations": n_iter, "seconds": round(secs, 2),
            "ball_radius_l1": radius, "start_distance_l1": float(res.distance_to_optimum[0]),
            "distance_to_optimum_l1": {str(k): float(res.distance_to_optimum[k]) for k in checkpoints},
            "objective_gap": {str(k): float(res.objective[k] - ref.objective) for k in checkpoints},
            "wasserstein": {str(k): float(res.wasserstein[k]) for k in checkpoints},
            "dual_value": {str(k): float(res.dual_values[k]) for k in checkpoints},
            "certified_limit_gap_l1": (
                float(res.distance_to_optimum[-1] - tail) if np.isfinite(tail) else None
            ),
            "total_occupancy_path_l1": float(res.occupancy_l1.sum()),
            "min_slack": {f: float(getattr(pc, f).min()) for f in fields},
            "paper_bound_violations": int(np.sum(pc.paper_bound_slack < -1e-9)),
            "rejected_steps": int(np.sum(res.step_fraction == 0)),
        })
        print(out[-1]["schedule"], d0, kw, out[-1]["distance_to_optimum_l1"][str(n_iter)],
              out[-1]["objective_gap"][str(n_iter)], f"{secs:.1f}s", flush=True)
    return out


def epsilon_bias(n_iter: int) -> list[dict]:
    rng = np.random.default_rng(1)
    mdp = FiniteMDP(
        rng.dirichlet(np.ones(4), size=(4, 3)), 0.5 * rng.dirichlet(np.ones(4)) + 0.5 / 4, 0.9,
        state_features=rng.normal(size=(4, 2)), action_features=np.eye(3),
    )
    pi_E = np.eye(3)[rng.integers(0, 3, size=4)] * 0.9 + 0.1 / 3
    D = euclidean_cost(mdp.sa_features())
    rho_E = occupancy_measure(mdp, pi_E)
    ref = wasserstein_apprenticeship(mdp, rho_E, D, 0.05)
    out = []
    for eps, steps in ((0.05, 10), (0.01, 10), (0.002, 50)):
        res = wail_tabular(mdp, rho_E, D, 0.05, kl_schedule("harmonic", n_iter, 1e-2),
                           epsilon=eps, reward_steps=steps, optimum=ref.occupancy,
                           optimal_objective=ref.objective)
        reg_value, reg_rho = regularized_apprenticeship(mdp, rho_E, D, 0.05, eps)
        final = res.occupancies[-1].reshape(reg_rho.shape)
        out.append({"epsilon": eps, "reward_steps": steps,
                    "final_distance_l1": float(res.distance_to_optimum[-1]),
                    "final_objective_gap": float(res.objective[-1] - ref.objective),
                    "regularized_optimum_distance_to_exact_l1": float(
                        np.abs(reg_rho - ref.occupancy).sum()),
                    "final_distance_to_regularized_optimum_l1": float(
                        np.abs(final - reg_rho).sum()),
                    "regularized_optimal_value": reg_value,
                    "final_step_distance_l1": float(res.occupancy_l1[-1])})
        print("eps", eps, out[-1], flush=True)
    return out


def routes() -> list[dict]:
    out = []
    for S, A in ((3, 2), (5, 3), (8, 4), (12, 5)):
        mdp = _random_mdp(S, A, seed=S)
        D = euclidean_cost(mdp.sa_features())
        rho_E = occupancy_measure(mdp, _expert(mdp, S, 0.8))
        lam = 0.05
        row = {"S": S, "A": A, "n": S * A}
        t = time.perf_counter()
        res = wasserstein_apprenticeship(mdp, rho_E, D, lam)
        row["primal_seconds"] = time.perf_counter() - t
        t = time.perf_counter()
        adv = adversarial_apprenticeship(mdp, rho_E, D, lam)
        row["adversarial_seconds"] = time.perf_counter() - t
        t = time.perf_counter()
        irl = irl_psi(mdp, rho_E, D, lam)
        row["irl_seconds"] = time.perf_counter() - t
        p_indep = apprenticeship_objective(mdp, res.policy, rho_E, D, lam)
        alpha = temperature_for(lam, mdp.gamma)
        row.update({
            "objective_primal_minus_independent": res.objective - p_indep,
            "objective_adversarial_minus_primal": adv.value - res.objective,
            "objective_irl_minus_primal": irl.value - res.objective,
            "certified_duality_gap": p_indep - apprenticeship_dual_value(mdp, res.reward, rho_E, lam),
            "reward_lipschitz_violation": lipschitz_violation(res.reward, D),
            "policy_soft_optimality_error": float(np.abs(
                soft_value_iteration(mdp, res.reward, alpha).policy - res.policy).max()),
            "policy_adversarial_error": float(np.abs(adv.policy - res.policy).max()),
            "policy_rl_irl_error": float(np.abs(irl.policy - res.policy).max()),
        })
        out.append(row)
        print(row, flush=True)
    return out


def gail_vs_wail() -> list[dict]:
    rng = np.random.default_rng(5)
    S, A = 4, 3
    mdp = FiniteMDP(
        rng.dirichlet(np.ones(S), size=(S, A)), np.full(S, 1 / S), 0.9,
        state_features=rng.normal(size=(S, 2)), action_features=np.eye(A),
    )
    D = euclidean_cost(mdp.sa_features())
    out = []
    for greedy in (0.8, 1.0):
        pi_E = np.eye(A)[rng.integers(0, A, size=S)] * greedy + (1 - greedy) / A
        rho_E = occupancy_measure(mdp, pi_E)
        on = rho_E > 0
        mode = np.eye(A)[pi_E.argmax(axis=1)]
        for lam in (1.0, 0.3, 0.1, 0.03, 0.01, 0.003):
            g = gail_apprenticeship(mdp, rho_E, lam)
            w = wasserstein_apprenticeship(mdp, rho_E, D, lam)
            alpha = temperature_for(lam, mdp.gamma)
            out.append({
                "expert_greedy": greedy, "lambda": lam,
                "gail_distance_l1": float(np.abs(g.occupancy - rho_E).sum()),
                "wail_distance_l1": float(np.abs(w.occupancy - rho_E).sum()),
                "gail_cost_spread_on_support": float(np.ptp(g.cost[on])),
                "gail_cost_spread_all": float(np.ptp(g.cost)),
                "wail_reward_spread": float(np.ptp(w.reward)),
                "gail_soft_rl_recovers_gail_policy": float(np.abs(
                    soft_value_iteration(mdp, -g.cost, alpha).policy - g.policy).max()),
                "wail_soft_rl_recovers_wail_policy": float(np.abs(
                    soft_value_iteration(mdp, w.reward, alpha).policy - w.policy).max()),
                "gail_greedy_is_expert_mode": bool(np.array_equal(
                    value_iteration(mdp, -g.cost).policy, mode)),
                "wail_greedy_is_expert_mode": bool(np.array_equal(
                    value_iteration(mdp, w.reward).policy, mode)),
            })
            print(out[-1], flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    n_iter = 500 if args.quick else 3000
    payload: dict = {"description": __doc__.split("\n\n")[0], "quick": args.quick}
    for name, fn in (("routes", routes), ("gail_vs_wail", gail_vs_wail),
                     ("schedules", lambda: schedules(n_iter)),
                     ("epsilon_bias", lambda: epsilon_bias(n_iter))):
        t = time.perf_counter()
        payload[name] = fn()
        payload[f"{name}_seconds"] = round(time.perf_counter() - t, 2)
        payload["peak_rss_mib"] = round(peak_rss_mib(), 1)
        write_result("thm41_schedules", payload, HERE)


if __name__ == "__main__":
    main()
