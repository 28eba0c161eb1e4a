"""The neural code (``continuous``) on a finite MDP against the exact answers of ``wail_ref``.

Run from the repository root (sections are saved as they finish into
``benchmarks/results/bench_finite_mdp.json``; ``--only`` reruns some and keeps the others)::

    OMP_NUM_THREADS=1 nice python -m benchmarks.bench_finite_mdp
    OMP_NUM_THREADS=1 nice python -m benchmarks.bench_finite_mdp --only reward policy

The task is ``finite-garnet`` (``continuous.finite_env``: Garnet S = 10, A = 3, gamma = 0.9,
one-hot features, episodes cut with probability 1 - gamma per step, expert = the exact
soft-optimal policy at temperature 0.05, its 20 shipped demonstrations). Ground cost: the
Euclidean cost of the one-hot [s, a] features, the same matrix on both sides
(``finite_env.onehot_cost``). About 8 CPU-minutes in all.

Sections
--------
``env``: l1 distance of the neural code's occupancy samples (``rewards.rollout_samples`` of a
``Sampler`` batch) to ``wail_ref.occupancy_measure`` against the number of steps, for the
geometric cut reported as truncation (ours), as termination (absorbing states), and no cut
(time limits 10 and 175); wail_ref's restart chain and discount-weighted fixed-horizon
trajectories as references.
``reward`` (check 1): ``learners.fit_potential`` (ScalarNet, Adam, minibatches of
``OccupancySamples.sample``, ``wail_dual_objective``) for a fixed policy (uniform) and expert
measure: gap to ``maximize_ot_dual`` against steps, minibatch size and rollout samples; the
epsilon -> 0 limit against the Kantorovich potential of ``wasserstein``.
``policy`` (check 2): ``continuous.soft_rl`` (TRPO + GAE through the Trainer) on the exact
saddle-point reward r* of ``wasserstein_apprenticeship``: distance to
``soft_value_iteration(r*, temperature_for(lambda, gamma))`` with the right and the wrong entropy
convention, and with a decaying trust region.
``loop`` (check 3): ``continuous.WAIL`` / ``continuous.GAIL`` from the demonstrations against
``wasserstein_apprenticeship`` / ``gail_apprenticeship`` on the demonstrations' measure, tabular
Algorithm 1 (``wail_tabular``, exact measures) and ``wail_ref.WAIL`` / ``GAIL`` (sampled) on the
same MDP, and ablations that attribute the remaining gap.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np
import torch

import continuous
import wail_ref
from benchmarks._machine import RESULTS_DIR, peak_rss_mib, write_result
from continuous import finite_env as fe
from continuous.demos.files import load_demos, shipped_demos_path
from continuous.envs import env_spec
from continuous.learners import fit_potential
from continuous.rewards import FeatureScaler, reward_inputs, rollout_samples
from continuous.rl.rollout import Sampler
from continuous.train import TASK_DEFAULTS
from continuous.trainer import TrainerCallback
from wail_ref import (
    causal_entropy,
    empirical_occupancy,
    jensen_shannon,
    occupancy_measure,
    sample_restart_chain,
    sample_trajectories,
    soft_value_iteration,
    temperature_for,
    visit_frequencies,
    wasserstein,
)
from wail_ref.apprenticeship import (
    apprenticeship_objective,
    gail_apprenticeship,
    wasserstein_apprenticeship,
)
from wail_ref.convergence import regularized_apprenticeship, wail_tabular
from wail_ref.regularized import maximize_ot_dual, ot_dual_objective

NAME = "bench_finite_mdp"
LAMBDA = 0.01  # the paper's entropy weight (wail_ref convention); temperature 0.1 at gamma 0.9
EPSILON = 0.05  # L2 regularisation of the loop (the tabular WAIL default)
SECTIONS = ("env", "reward", "policy", "loop")


def _l1(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).sum())


def _problem() -> dict:
    mdp = fe.finite_garnet_mdp()
    demos = load_demos(shipped_demos_path("finite-garnet"), "finite-garnet")
    S, A = mdp.n_states, mdp.n_actions
    return {"mdp": mdp, "demos": demos, "S": S, "A": A, "C": fe.onehot_cost(mdp),
            "rho_E_hat": fe.demonstrations_occupancy(demos, S, A),
            "expert": fe.finite_garnet_expert()}


# ----------------------------------------------------------------------------- env


def _limit_error(mdp, pi, rho, geometric_cut=True, cut_signal="truncated",
                 max_episode_steps=None) -> float:
    """The n -> infinity l1 error of each variant, exactly (absorbing mass counted as error).

    Cut as truncation: 0 up to the time limit's gamma^H. Cut as termination: a fraction
    m = E[T]/H = (1 - gamma^H)/((1 - gamma) H) of the weight stays on real pairs, distributed
    as rho, so the error is 2 (1 - m). No cut: the steps are distributed as
    (1/H) sum_{t<H} P[S_t, A_t], computed by propagating mu0 through P_pi.
    """
    H = fe.default_time_limit(mdp.gamma) if max_episode_steps is None else max_episode_steps
    g = mdp.gamma
    if geometric_cut and cut_signal == "terminated":
        return float(2.0 * (1.0 - (1.0 - g**H) / ((1.0 - g) * H)))
    if geometric_cut:
        return 0.0
    S, A = pi.shape
    T = mdp.transition_matrix
    d = np.asarray(mdp.mu0, dtype=float)
    acc = np.zeros((S, A))
    for _ in range(H):
        sa = d[:, None] * pi
        acc += sa
        d = T.T @ sa.ravel()
    return _l1(acc / H, rho)



def env_section(quick: bool) -> dict:
    P = _problem()
    mdp, S, A = P["mdp"], P["S"], P["A"]
    rng = np.random.default_rng(0)
    policies = {"expert": P["expert"], "random": rng.dirichlet(np.ones(A), size=S)}
    n_envs, T = 8, (64 if quick else 2048)
    ns = [n_envs * t for t in (16, 64, 256, 1024, 2048) if t <= T]
    seeds = (0, 1)
    variants = {
        "geometric cut, truncated (ours)": {},
        "geometric cut, terminated (absorbing states)": {"cut_signal": "terminated"},
        "no cut, time limit 10": {"geometric_cut": False, "max_episode_steps": 10},
        "no cut, time limit 175": {"geometric_cut": False, "max_episode_steps": 175},
    }
    out: dict = {"n": ns, "n_envs": n_envs, "seeds": list(seeds), "policies": {}}
    for pname, pi in policies.items():
        rho = occupancy_measure(mdp, pi)
        net = fe.exact_policy_network(pi)
        res: dict = {}
        for vname, kw in variants.items():
            spec = env_spec(fe.register_finite_mdp(mdp, **kw))
            errs, absm = [], []
            for seed in seeds:
                torch.manual_seed(seed)
                s = Sampler(spec, n_envs, seed)
                s.collect(net, 50)  # burn-in (the chains start at mu0)
                b = s.collect(net, T)
                row, row_abs = [], []
                for n in ns:
                    t = n // n_envs
                    sub = type(b)(b.obs[:t], b.actions[:t], b.next_obs[:t], b.rewards[:t],
                                  b.terminated[:t], b.truncated[:t], b.episode_step[:t], (), ())
                    occ, ab = fe.samples_occupancy(rollout_samples(sub, spec), S, A)
                    row.append(_l1(occ + 0.0, rho) + ab)  # absorbing mass counts as error
                    row_abs.append(ab)
                errs.append(row)
                absm.append(row_abs)
            e = np.mean(errs, axis=0)
            res[vname] = {"l1_mean": e.tolist(), "l1_per_seed": errs,
                          "absorbing_mass": np.mean(absm, axis=0).tolist(),
                          "slope_loglog": float(np.polyfit(np.log(ns), np.log(e), 1)[0]),
                          "l1_limit_exact": _limit_error(mdp, pi, rho, **kw)}
        # wail_ref's own samplers, same numbers of steps
        errs_rc, errs_fh = [], []
        for seed in seeds:
            st, ac = sample_restart_chain(mdp, pi, T, seed=seed, n_chains=n_envs)
            errs_rc.append([_l1(visit_frequencies(st[:, :n // n_envs], ac[:, :n // n_envs], S, A),
                                rho) for n in ns])
            H = fe.default_time_limit(mdp.gamma)
            tr = sample_trajectories(mdp, pi, max(1, ns[-1] // H), H, seed=seed)
            errs_fh.append([_l1(empirical_occupancy(tr[:max(1, n // H)], mdp.gamma, S, A), rho)
                            for n in ns])
        for vname, errs in (("wail_ref restart chain", errs_rc),
                            ("wail_ref discounted fixed-horizon trajectories (H = 175)", errs_fh)):
            e = np.mean(errs, axis=0)
            res[vname] = {"l1_mean": e.tolist(), "l1_per_seed": errs,
                          "slope_loglog": float(np.polyfit(np.log(ns), np.log(e), 1)[0])}
        out["policies"][pname] = res
    return out


# ----------------------------------------------------------------------------- reward


def _table_inputs(S: int, A: int) -> torch.Tensor:
    s = fe.occupancy_samples(np.full((S, A), 1.0 / (S * A)))
    return reward_inputs(s.features, s.absorbing, FeatureScaler.identity(S + A))


def reward_section(quick: bool) -> dict:
    P = _problem()
    mdp, S, A, C = P["mdp"], P["S"], P["A"], P["C"]
    rho_pi = occupancy_measure(mdp, np.full((S, A), 1.0 / A))
    rho_E = occupancy_measure(mdp, P["expert"])
    src, tgt = fe.occupancy_samples(rho_pi), fe.occupancy_samples(rho_E)
    inp = _table_inputs(S, A)
    w = 0.5 * (rho_pi + rho_E).ravel()
    Ct = torch.as_tensor(C)
    a_t, b_t = torch.as_tensor(rho_pi.ravel()), torch.as_tensor(rho_E.ravel())
    W = wasserstein(rho_pi, rho_E, C)
    steps = 100 if quick else 1000
    marks = [k for k in (50, 100, 300, 1000) if k <= steps]

    def table(net):
        with torch.no_grad():
            return net(inp).double().numpy()

    def L(r, eps):
        t = torch.as_tensor(r)
        return float(ot_dual_objective(t, t, Ct, eps, "l2", a_t, b_t))

    def dist(r, r0):
        d = np.ravel(r) - np.ravel(r0)
        d = d - w @ d
        return float(np.sqrt(w @ d**2))

    def run(eps, exact, minibatch, source=src, lr=1e-3, seed=0):
        rec = {"steps": [], "gap": [], "potential_distance": [],
               "distance_to_kantorovich": [], "transport_value": []}
        t0 = time.process_time()

        def cb(k, net):
            if k + 1 in marks:
                r = table(net)
                rec["steps"].append(k + 1)
                rec["gap"].append(exact.value - L(r, eps))
                rec["potential_distance"].append(dist(r, exact.reward))
                rec["distance_to_kantorovich"].append(dist(r, W.potential))
                rec["transport_value"].append(float(r @ (rho_E - rho_pi).ravel()))

        fit_potential(source, tgt, eps, steps=steps, minibatch=minibatch, lr=lr, seed=seed,
                      callback=cb)
        rec["cpu_s"] = time.process_time() - t0
        return rec

    out: dict = {"policy": "uniform", "expert": "exact soft-optimal (temperature 0.05)",
                 "W1": W.value, "lr": 1e-3, "regularization": "l2",
                 "weights_for_potential_distance": "(rho_pi + rho_E)/2, centred",
                 "epsilon_limit": [], "minibatch": [], "samples": []}
    eps_list = (0.1, 0.03) if quick else (0.1, 0.03, 0.01)
    exacts = {}
    for eps in eps_list:
        ex = maximize_ot_dual(rho_pi, rho_E, C, eps)
        exacts[eps] = ex
        row = {"epsilon": eps, "exact_value": ex.value, "exact_minus_W1": ex.value - W.value,
               "exact_violation": ex.lipschitz_violation,
               "exact_distance_to_kantorovich": dist(ex.reward, W.potential),
               "exact_transport_value": float(ex.reward.ravel() @ (rho_E - rho_pi).ravel()),
               "full_batch": run(eps, ex, None)}
        out["epsilon_limit"].append(row)
        print(f"  reward eps={eps}: gap {row['full_batch']['gap'][-1]:.2e}", flush=True)
    eps = 0.03
    for B in (64,) if quick else (16, 64, 256):
        out["minibatch"].append({"epsilon": eps, "minibatch": B, **run(eps, exacts[eps], B)})
        print(f"  reward B={B}: gap {out['minibatch'][-1]['gap'][-1]:.2e}", flush=True)
    spec = env_spec("finite-garnet")
    uniform_net = fe.exact_policy_network(np.full((S, A), 1.0 / A))
    for t in (16,) if quick else (16, 128, 1024):
        torch.manual_seed(0)
        sam = Sampler(spec, 8, 0)
        sam.collect(uniform_net, 50)
        samples = rollout_samples(sam.collect(uniform_net, t), spec)
        rho_hat, _ = fe.samples_occupancy(samples, S, A)
        ex_hat = maximize_ot_dual(rho_hat, rho_E, C, eps)
        rec = run(eps, exacts[eps], 256, source=samples)
        out["samples"].append({
            "epsilon": eps, "n_steps": 8 * t, "l1_rho_hat": _l1(rho_hat, rho_pi),
            "exact_optimum_of_sampled_problem_gap": exacts[eps].value - L(ex_hat.reward.ravel(), eps),
            "sampled_problem_value_minus_exact": ex_hat.value - exacts[eps].value, **rec})
        print(f"  reward n={8 * t}: gap {rec['gap'][-1]:.2e}", flush=True)
    return out


# ----------------------------------------------------------------------------- policy


class _KLDecay(TrainerCallback):
    """Trust region delta_k = delta0 / (1 + k / k0)^power of iteration k (0-based), set on the
    Trainer before each iteration (``Trainer.max_kl``); sum sqrt(delta_k) < inf for power > 2."""

    def __init__(self, delta0: float, k0: float, power: float = 2.0):
        self.delta0, self.k0, self.power = delta0, k0, power

    def on_iteration_start(self, trainer):
        trainer.max_kl = self.delta0 / (1.0 + trainer.iteration / self.k0) ** self.power


def _kl_decay(delta0: float, k0: float, power: float = 2.0) -> list[TrainerCallback]:
    """The Trainer callbacks of the schedule :class:`_KLDecay`."""
    return [_KLDecay(delta0, k0, power)]


def _tail(occs: list, target: np.ndarray, frac: float = 0.2) -> dict:
    k = max(1, int(len(occs) * frac))
    last = [_l1(o, target) for o in occs[-k:]]
    return {"tail_iterations": k, "tail_mean_l1": float(np.mean(last)),
            "tail_average_occupancy_l1": _l1(np.mean(occs[-k:], axis=0), target),
            "final_l1": _l1(occs[-1], target)}


def policy_section(quick: bool) -> dict:
    P = _problem()
    mdp, C = P["mdp"], P["C"]
    ex = wasserstein_apprenticeship(mdp, P["rho_E_hat"], C, LAMBDA)
    r_star = ex.reward
    alpha = temperature_for(LAMBDA, mdp.gamma)
    right = soft_value_iteration(mdp, r_star, alpha)
    wrong = soft_value_iteration(mdp, r_star, LAMBDA)
    rho_right, rho_wrong = occupancy_measure(mdp, right.policy), occupancy_measure(mdp, wrong.policy)
    iters = 3 if quick else 60
    base = {"n_envs": 8, "steps_per_env": 128}
    runs = {
        "TrainConfig.entropy_weight = lambda/(1-gamma) (right)": (alpha, {"max_kl": 0.01}, None),
        "TrainConfig.entropy_weight = lambda (wrong)": (LAMBDA, {"max_kl": 0.01}, None),
        "right, max_kl 0.04 / (1 + k/10)^2": (alpha, {"max_kl": 0.04}, _kl_decay(0.04, 10.0)),
    }
    out: dict = {
        "reward": "saddle-point reward r* of wasserstein_apprenticeship (lambda = 0.01)",
        "lambda": LAMBDA, "temperature": alpha, "iterations": iters,
        "batch": base["n_envs"] * base["steps_per_env"],
        "pi_star_vs_soft_optimal_l1": _l1(occupancy_measure(mdp, ex.policy), rho_right),
        "right_vs_wrong_target_l1": _l1(rho_right, rho_wrong), "runs": {}}
    for name, (temp, cfg, cb) in runs.items():
        t0 = time.process_time()
        res = continuous.soft_rl(mdp, r_star, temp, steps=iters * 1024, seed=0,
                                 config={**base, **cfg}, callbacks=cb or ())
        occs = [occupancy_measure(mdp, p) for p in res.info["policy_tables"]]
        v_opt = float(mdp.mu0 @ right.v)
        soft_gap = []
        for p in res.info["policy_tables"]:
            v, _ = wail_ref.soft_policy_evaluation(mdp, p, r_star, alpha)
            soft_gap.append(v_opt - float(mdp.mu0 @ v))
        out["runs"][name] = {
            "l1_to_right": [_l1(o, rho_right) for o in occs],
            "l1_to_wrong": [_l1(o, rho_wrong) for o in occs],
            "soft_value_gap": soft_gap,
            "right": _tail(occs, rho_right), "wrong": _tail(occs, rho_wrong),
            "cpu_s": time.process_time() - t0,
            "max_kl_last": res.info["config"]["max_kl"] if cb is None else 0.04 / (1 + (iters - 1) / 10) ** 2,
        }
        print(f"  policy {name}: right {out['runs'][name]['right']}", flush=True)
    return out


# ----------------------------------------------------------------------------- loop


def _gail_objective(mdp, pi, rho_E, lam) -> float:
    rho = occupancy_measure(mdp, pi)
    return float(-lam * causal_entropy(mdp, pi) + 2 * jensen_shannon(rho, rho_E) - math.log(4))


def loop_section(quick: bool) -> dict:
    P = _problem()
    mdp, S, A, C, demos, rho_E = P["mdp"], P["S"], P["A"], P["C"], P["demos"], P["rho_E_hat"]
    lam, eps = LAMBDA, EPSILON
    iters = 3 if quick else 100
    iters_abl = 3 if quick else 60
    t0 = time.process_time()
    exact = wasserstein_apprenticeship(mdp, rho_E, C, lam)
    reg_value, rho_reg = regularized_apprenticeship(mdp, rho_E, C, lam, eps)
    gail_ex = gail_apprenticeship(mdp, rho_E, lam)
    # the fixed point of Algorithm 1 with the potential as reward (idealised: exact measures,
    # best-response reward), which the neural loop samples
    fp = wail_ref.WAIL(mode="exact", n_iterations=10 if quick else 200, epsilon=eps, entropy_weight=lam,
                       reward_solver="lbfgs", max_kl=0.01, step_size=1.0).fit(mdp, rho_E)
    rho_fp = occupancy_measure(mdp, fp.policy)
    rho_star = exact.occupancy
    J_star = exact.objective
    uniform = np.full((S, A), 1.0 / A)
    out: dict = {
        "lambda": lam, "temperature": temperature_for(lam, mdp.gamma), "epsilon": eps,
        "expert_measure": "unweighted step frequencies of the 20 shipped demonstrations",
        "exact": {
            "objective": J_star, "wasserstein": exact.wasserstein,
            "l1_rho_star_to_rho_E": _l1(rho_star, rho_E),
            "l1_rho_star_to_true_expert": _l1(rho_star, occupancy_measure(mdp, P["expert"])),
            "l1_uniform_to_rho_star": _l1(occupancy_measure(mdp, uniform), rho_star),
            "regularized_objective": reg_value, "l1_rho_reg_to_rho_star": _l1(rho_reg, rho_star),
            "l1_fixed_point_to_rho_star": _l1(rho_fp, rho_star),
            "l1_fixed_point_to_rho_reg": _l1(rho_fp, rho_reg),
            "fixed_point_objective_gap": apprenticeship_objective(mdp, fp.policy, rho_E, C, lam) - J_star,
            "gail_objective": gail_ex.objective, "l1_gail_to_rho_E": _l1(gail_ex.occupancy, rho_E),
            "cpu_s": time.process_time() - t0,
        },
        "runs": {},
    }
    print(f"  loop exact: {out['exact']}", flush=True)

    def curves(tables, target, objective, J_opt, extra_targets=()):
        occs = [occupancy_measure(mdp, p) for p in tables]
        d = {"l1": [_l1(o, target) for o in occs],
             "objective_gap": [objective(p) - J_opt for p in tables], **_tail(occs, target)}
        k = d["tail_iterations"]
        avg_pi = wail_ref.policy_from_occupancy(np.mean(occs[-k:], axis=0))
        d["tail_average_objective_gap"] = objective(avg_pi) - J_opt
        for name, t in extra_targets:
            d[f"tail_average_l1_to_{name}"] = _l1(np.mean(occs[-k:], axis=0), t)
        # deterministic evaluation: the arg-max policy the Trainer's evaluate() runs
        last = tables[-1]
        greedy = np.eye(A)[last.argmax(1)]
        d["greedy_final_l1"] = _l1(occupancy_measure(mdp, greedy), target)
        return d

    def wail_obj(p):
        return apprenticeship_objective(mdp, p, rho_E, C, lam)

    def gail_obj(p):
        return _gail_objective(mdp, p, rho_E, lam)

    # reward_steps: the finite task's default (50) unless a row says otherwise
    base = {"reward_lr": 1e-3, "reward_minibatch": 256, "max_kl": 0.01}
    wail_runs = {
        "neural WAIL (defaults of the finite task, 50 reward steps per iteration)": (
            {}, iters, None, (0, 1)),
        "neural WAIL, 5 reward steps per iteration (the MuJoCo default)": (
            {"reward_steps": 5}, iters, None, (0, 1)),
        "neural WAIL, decaying trust region 0.04/(1+k/10)^2": ({"max_kl": 0.04}, iters,
                                                             _kl_decay(0.04, 10.0), (0,)),
    }
    ablations = {
        "ablation: entropy weight not converted (TrainConfig.entropy_weight = lambda)": {
            "entropy_weight": lam, "_no_convert": True},
        "ablation: feature standardisation on (as on MuJoCo: expert-centred, scale max(std_E, std_random))": {"standardize": True},
        "ablation: learner gamma 0.99 (TrainConfig default) on the gamma = 0.9 MDP": {"gamma": 0.99},
        "ablation: reward minibatch 32": {"reward_minibatch": 32},
        # with 5 reward steps the loop oscillates (the row above): is that the sampling noise of
        # ~1000-step occupancy estimates, which 8x the policy samples would reduce?
        "ablation: 5 reward steps and 8192 policy steps per iteration (8x)": {
            "reward_steps": 5, "steps_per_env": 1024},
    }
    for name, (cfg, n_it, cb, seeds) in wail_runs.items():
        for seed in seeds if not quick else (0,):
            t1 = time.process_time()
            res = continuous.WAIL(entropy_weight=lam, epsilon=eps, steps=n_it * 1024,
                                  config={**base, **cfg}).fit(mdp, demos, seed=seed, callbacks=cb or ())
            d = curves(res.info["policy_tables"], rho_star, wail_obj, J_star,
                       (("fixed_point", rho_fp), ("rho_reg", rho_reg), ("rho_E", rho_E)))
            d["cpu_s"] = time.process_time() - t1
            d["dual_objective"] = [m["wail/dual_objective"] for m in res.info["metrics"]]
            out["runs"][f"{name} [seed {seed}]"] = d
            print(f"  loop {name} seed {seed}: tail avg l1 {d['tail_average_occupancy_l1']:.3f}",
                  flush=True)
    for name, cfg in list(ablations.items())[: 2 if quick else None]:
        cfg = dict(cfg)
        t1 = time.process_time()
        task = TASK_DEFAULTS["wail_ref/FiniteGarnet-v0"]
        batch = (cfg.get("n_envs", task["n_envs"])  # policy steps per iteration
                 * cfg.get("steps_per_env", task["steps_per_env"]))
        if cfg.pop("_no_convert", False):
            learner = continuous.WAIL(epsilon=eps, steps=iters_abl * batch, config={**base, **cfg})
        else:
            learner = continuous.WAIL(entropy_weight=lam, epsilon=eps, steps=iters_abl * batch,
                                      config={**base, **cfg})
        res = learner.fit(mdp, demos, seed=0)
        d = curves(res.info["policy_tables"], rho_star, wail_obj, J_star,
                   (("fixed_point", rho_fp), ("rho_E", rho_E)))
        d["cpu_s"] = time.process_time() - t1
        out["runs"][name] = d
        print(f"  loop {name}: tail avg l1 {d['tail_average_occupancy_l1']:.3f}", flush=True)
    # the exact problem each of two ablations actually solves
    lam_wrong = lam * (1 - mdp.gamma)
    ex_wrong = wasserstein_apprenticeship(mdp, rho_E, C, lam_wrong)
    out["exact"]["l1_rho_star_at_lambda_times_1_minus_gamma"] = _l1(ex_wrong.occupancy, rho_star)
    gam = wail_ref.FiniteMDP(mdp.P, mdp.mu0, 0.99, mdp.reward, mdp.state_features,
                             mdp.action_features)
    ex_g = wasserstein_apprenticeship(gam, rho_E, C, lam)
    out["exact"]["l1_rho_star_of_gamma_0.99_problem_in_the_0.9_mdp"] = _l1(
        occupancy_measure(mdp, ex_g.policy), rho_star)
    # tabular Algorithm 1 on the same MDP: exact measures (curve), and sampled
    tab = wail_tabular(mdp, rho_E, C, lam, np.full(iters, 0.01), epsilon=eps, reward_steps=5,
                       optimum=rho_star, optimal_objective=J_star)
    occs = [o.reshape(S, A) for o in tab.occupancies]
    out["runs"]["tabular Algorithm 1, exact measures (wail_tabular, delta 0.01)"] = {
        "l1": [float(x) for x in tab.distance_to_optimum],
        "objective_gap": [float(x) - J_star for x in tab.objective], **_tail(occs, rho_star)}
    for n_it in sorted({3, 10, 30, iters}):
        t1 = time.process_time()
        r = wail_ref.WAIL(mode="sampled", n_iterations=n_it, epsilon=eps, entropy_weight=lam,
                          n_rollouts=20, horizon=50, max_kl=0.01).fit(mdp, rho_E, seed=0)
        out["runs"].setdefault("tabular WAIL, sampled (20 rollouts x 50 steps)", {}).setdefault(
            "iterations", []).append(n_it)
        rr = out["runs"]["tabular WAIL, sampled (20 rollouts x 50 steps)"]
        rr.setdefault("l1", []).append(_l1(occupancy_measure(mdp, r.policy), rho_star))
        rr.setdefault("objective_gap", []).append(wail_obj(r.policy) - J_star)
        rr["cpu_s"] = rr.get("cpu_s", 0.0) + time.process_time() - t1
    # GAIL
    g_star = gail_ex.occupancy
    for label, extra in (("", {}), (", 5 discriminator steps per iteration", {"reward_steps": 5})):
        for seed in (0,):
            t1 = time.process_time()
            res = continuous.GAIL(entropy_weight=lam, steps=iters * 1024,
                                  config={**base, **extra}).fit(mdp, demos, seed=seed)
            d = curves(res.info["policy_tables"], g_star, gail_obj, gail_ex.objective,
                       (("rho_E", rho_E),))
            d["cpu_s"] = time.process_time() - t1
            out["runs"][f"neural GAIL{label} [seed {seed}]"] = d
            print(f"  loop GAIL{label} seed {seed}: tail avg l1 "
                  f"{d['tail_average_occupancy_l1']:.3f}", flush=True)
    for n_it in sorted({3, 10, 30, iters}):
        r = wail_ref.GAIL(mode="sampled", n_iterations=n_it, entropy_weight=lam, n_rollouts=20,
                          horizon=50, max_kl=0.01).fit(mdp, rho_E, seed=0)
        rr = out["runs"].setdefault("tabular GAIL, sampled (20 rollouts x 50 steps)", {})
        rr.setdefault("iterations", []).append(n_it)
        rr.setdefault("l1", []).append(_l1(occupancy_measure(mdp, r.policy), g_star))
        rr.setdefault("objective_gap", []).append(gail_obj(r.policy) - gail_ex.objective)
    return out


# ----------------------------------------------------------------------------- main


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m benchmarks.bench_finite_mdp", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    p.add_argument("--quick", action="store_true", help="tiny sizes (a smoke run)")
    p.add_argument("--name", default=NAME, help="result file name (benchmarks/results/NAME.json)")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    path = RESULTS_DIR / f"{a.name}.json"
    payload = json.loads(path.read_text()) if path.exists() else {}
    payload.pop("benchmark", None)
    payload.pop("machine", None)
    payload.setdefault("sections", {})
    fns = {"env": env_section, "reward": reward_section, "policy": policy_section,
           "loop": loop_section}
    for name in a.only:
        t0, c0 = time.time(), time.process_time()
        print(f"section {name}", flush=True)
        res = fns[name](a.quick)
        res["wall_s"] = time.time() - t0
        res["cpu_s_total"] = time.process_time() - c0
        res["load_average_at_end"] = list(os.getloadavg())
        res["quick"] = a.quick
        if path.exists():  # merge: another process may have written other sections meanwhile
            payload["sections"] = json.loads(path.read_text()).get("sections", {})
        payload["sections"][name] = res
        payload["peak_rss_mib"] = peak_rss_mib()
        payload["command"] = "OMP_NUM_THREADS=1 nice python -m benchmarks.bench_finite_mdp"
        write_result(a.name, payload)
        print(f"section {name} done: {res['cpu_s_total']:.0f} CPU s, {res['wall_s']:.0f} s", flush=True)


if __name__ == "__main__":
    main()
