r"""Tabular analogue of the paper's experiments (Fig. 2, Fig. 3) for WAIL, GAIL, BC, MCE-IRL.

Run: ``python -m studies.tabular_experiments [--seeds 10] [--quick]`` (about 4 min on one
core, 8 min on a loaded one; ``--quick`` runs 2 seeds); ``--sensitivity`` runs only the
one-at-a-time hyper-parameter check of WAIL and GAIL (about 2 min). Resumable: finished (task, N, learner) cells are
checkpointed in ``studies/tabular_experiments/tabular_scores.partial.json`` (atomic writes).

Outputs
-------
- ``studies/tabular_experiments/tabular_scores.json``: normalized score (expert = 1, uniform = 0, exact
  returns) vs number of demonstrations N in {1, 4, 7, 10}, mean ± std over seeds, with wall
  time and environment samples per learner; reward transfer; exact-mode WAIL vs
  :func:`wail_ref.apprenticeship.wasserstein_apprenticeship`; machine info.
- ``docs/figures/tabular_scores.png`` (Fig. 2 analogue), ``docs/figures/tabular_rewards.png``
  (Fig. 3 analogue: WAIL potential vs GAIL :math:`-\log D` on the gridworld, N = 1 and 10).

Tasks (expert = optimal policy of the true reward, by value iteration; demonstrations of 50
steps from :math:`\mu_0`):

- ``gridworld``: 5x5, a 2-cell wall, goal bottom-right, :math:`\mu_0` uniform on the left column.
- ``gridworld_slip``: the same with slip 0.2.
- ``garnet``: Garnet(S=20, A=4, b=3), uniform :math:`\mu_0`, random rewards.
- ``recovery``: 7x7, slip 0.3, :math:`\mu_0` = 0.95 on the top-left cell + 0.05 uniform: the
  expert's few demonstrations miss most states, which the learner reaches by slipping (where
  BC has no data; its compounding-error failure mode).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from functools import partial
from pathlib import Path

import numpy as np
import torch

from benchmarks._machine import machine_info
from wail_ref import (
    FiniteMDP,
    garnet,
    gridworld,
    sample_trajectories,
    soft_value_iteration,
    temperature_for,
    value_iteration,
)
from wail_ref.algorithms import (
    BC,
    GAIL,
    MCEIRL,
    WAIL,
    LearnerResult,
    expert_occupancy,
    normalized_score,
)
from wail_ref.apprenticeship import wasserstein_apprenticeship
from wail_ref.costs import euclidean_cost
from wail_ref.occupancy import causal_entropy, occupancy_measure
from wail_ref.ot import wasserstein

HERE = Path(__file__).resolve().parent / "tabular_experiments"  # this study's grids and results

FIG_DIR = Path(__file__).resolve().parent.parent / "docs" / "figures"
N_DEMOS = (1, 4, 7, 10)
HORIZON = 50
WALL = ((2, 1), (2, 2))
MOVED_WALL = ((2, 2), (2, 3))


def _with_mu0(g: FiniteMDP, mu0: np.ndarray, name: str) -> FiniteMDP:
    return FiniteMDP(g.P, mu0, g.gamma, g.reward, g.state_features, g.action_features, name=name)


def _left_column(g: FiniteMDP, name: str) -> FiniteMDP:
    mu0 = (g.state_features[:, 1] == 0).astype(float)
    return _with_mu0(g, mu0 / mu0.sum(), name)


def make_tasks() -> dict[str, FiniteMDP]:
    """The four benchmark MDPs (module docstring)."""
    rec = gridworld(7, 7, slip=0.3)
    mu0 = np.full(rec.n_states, 0.05 / rec.n_states)
    mu0[0] += 0.95
    return {
        "gridworld": _left_column(gridworld(5, 5, walls=WALL), "gridworld"),
        "gridworld_slip": _left_column(gridworld(5, 5, walls=WALL, slip=0.2), "gridworld_slip"),
        "garnet": garnet(20, 4, 3, seed=1),
        "recovery": _with_mu0(rec, mu0, "recovery"),
    }


def make_learners() -> dict[str, object]:
    """The four learners with the hyper-parameters used for every task (not tuned per task)."""
    budget = {"n_iterations": 100, "n_rollouts": 10, "horizon": HORIZON}
    return {
        "WAIL": WAIL(mode="sampled", **budget),
        "GAIL": GAIL(mode="sampled", **budget),
        "BC": BC(),
        "MCE-IRL": MCEIRL(),
    }


def _atomic_json(path: Path, obj: dict) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1, default=float))
    os.replace(tmp, path)


def run_scores(tasks, learners, seeds, partial_path: Path) -> dict:
    """Normalized score of every learner on every task for every N and seed (resumable)."""
    done = json.loads(partial_path.read_text()) if partial_path.exists() else {}
    for tname, mdp in tasks.items():
        expert = value_iteration(mdp).policy
        for N in N_DEMOS:
            for lname, learner in learners.items():
                key = f"{tname}|{N}|{lname}"
                if key in done and len(done[key]["scores"]) >= len(seeds):
                    continue
                rec = {"scores": [], "wall_time_s": [], "env_samples": []}
                for seed in seeds:
                    demos = sample_trajectories(mdp, expert, N, HORIZON, seed=1000 + seed)
                    res = learner.fit(mdp, demos, seed=seed)
                    rec["scores"].append(normalized_score(mdp, res.policy, expert))
                    rec["wall_time_s"].append(res.info["wall_time_s"])
                    rec["env_samples"].append(res.info["env_samples"])
                done[key] = rec
                _atomic_json(partial_path, done)
                s = np.array(rec["scores"])
                print(f"{key}: {s.mean():.3f} ± {s.std():.3f}", flush=True)
    return done


def summarize(raw: dict, tasks, learners) -> dict:
    """Mean ± std table behind the figure."""
    table = {}
    for tname in tasks:
        table[tname] = {}
        for lname in learners:
            rows = [raw[f"{tname}|{N}|{lname}"] for N in N_DEMOS]
            table[tname][lname] = {
                "N": list(N_DEMOS),
                "mean": [float(np.mean(r["scores"])) for r in rows],
                "std": [float(np.std(r["scores"])) for r in rows],
                "wall_time_s_mean": [float(np.mean(r["wall_time_s"])) for r in rows],
                "env_samples": [int(np.mean(r["env_samples"])) for r in rows],
            }
    return table


# ------------------------------------------------------------------ reward quality / transfer


def _transfer_reward(old: FiniteMDP, new: FiniteMDP, reward: np.ndarray) -> np.ndarray:
    """Map a reward on ``old``'s cells to ``new``'s; cells new to ``new`` take the reward of the
    nearest old cell (Euclidean on (row, col)), same action."""
    oc, nc = old.state_features, new.state_features
    d = ((nc[:, None, :] - oc[None, :, :]) ** 2).sum(axis=2)
    return reward[d.argmin(axis=1)]


def _replan(mdp: FiniteMDP, reward: np.ndarray, learner) -> np.ndarray:
    r"""The RL step each learner itself runs: soft-optimal at its temperature
    :math:`\lambda/(1-\gamma)` (greedy value iteration when :math:`\lambda = 0`)."""
    lam = getattr(learner, "entropy_weight", 0.0)
    if lam > 0:
        return soft_value_iteration(mdp, reward, temperature_for(lam, mdp.gamma)).policy
    return value_iteration(mdp, reward).policy


class _W1Optimum:
    r"""Not a learner: the exact saddle point of :math:`\min_\pi -\lambda H + W_1`
    (:func:`~wail_ref.apprenticeship.wasserstein_apprenticeship`), the limit exact-mode WAIL
    aims at, with its Kantorovich potential as the reward."""

    name = "W1-optimum"
    entropy_weight = 0.01

    def fit(self, mdp, demonstrations, seed=0):
        t0 = time.perf_counter()
        res = wasserstein_apprenticeship(
            mdp,
            expert_occupancy(mdp, demonstrations),
            euclidean_cost(mdp.sa_features()),
            self.entropy_weight,
        )
        info = {"wall_time_s": time.perf_counter() - t0, "env_samples": 0, "uses_model": True}
        return LearnerResult(res.policy, res.reward, info)


def run_transfer(seeds) -> dict:
    r"""Re-optimise each learned reward (:func:`_replan`) under changed dynamics.

    Rewards are learned on ``gridworld`` (slip 0, wall at (2,1),(2,2)); targets: slip 0.3, and
    the wall moved to (2,2),(2,3). The score is the normalized true return in the new MDP
    (its own expert and uniform policy). BC has no reward: its policy is transferred as is
    (``BC-policy``), as are the others' policies for reference. Besides the four learners of
    the score table: exact-mode WAIL and GAIL (they read ``P``) and the exact W1 saddle point.
    """
    base = make_tasks()["gridworld"]
    mu0 = base.mu0
    targets = {
        "slip_0.3": _with_mu0(gridworld(5, 5, walls=WALL, slip=0.3), mu0, "slip"),
    }
    moved = gridworld(5, 5, walls=MOVED_WALL)
    targets["moved_wall"] = _left_column(moved, "moved_wall")
    expert = value_iteration(base).policy
    learners = make_learners()
    learners["WAIL-exact"] = WAIL(
        mode="exact",
        epsilon=0.01,
        n_iterations=300,
        reward_steps=20,
        reward_lr=0.02,
        step_size=0.1,
        max_kl=None,
        name="WAIL-exact",
    )
    learners["GAIL-exact"] = GAIL(mode="exact", n_iterations=300, max_kl=0.01, name="GAIL-exact")
    learners["W1-optimum"] = _W1Optimum()
    out: dict = {}
    for N in (1, 10):
        fits = {name: [] for name in learners}
        for seed in seeds:
            demos = sample_trajectories(base, expert, N, HORIZON, seed=1000 + seed)
            for name in fits:
                fits[name].append(learners[name].fit(base, demos, seed=seed))
        for tname, new in targets.items():
            new_expert = value_iteration(new).policy
            row = {}
            for name, results in fits.items():
                scores, pol_scores = [], []
                for res in results:
                    pol = _transfer_reward(base, new, res.policy)
                    pol_scores.append(normalized_score(new, pol, new_expert))
                    if res.reward is not None:
                        r_new = _transfer_reward(base, new, res.reward)
                        scores.append(
                            normalized_score(new, _replan(new, r_new, learners[name]), new_expert)
                        )
                if scores:
                    row[f"{name}-reward"] = {
                        "mean": float(np.mean(scores)),
                        "std": float(np.std(scores)),
                    }
                row[f"{name}-policy"] = {
                    "mean": float(np.mean(pol_scores)),
                    "std": float(np.std(pol_scores)),
                }
            out[f"N={N}|{tname}"] = row
            print(
                "transfer", N, tname, {k: round(v["mean"], 3) for k, v in row.items()}, flush=True
            )
    return out


def reward_heatmaps(path: Path) -> dict:
    """WAIL potential vs GAIL -log D on the gridworld (max over actions, scaled to [0, 1])."""
    import matplotlib  # imported here: only the figure needs it, with the Agg backend set first

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mdp = make_tasks()["gridworld"]
    expert = value_iteration(mdp).policy
    learners = make_learners()
    cells = mdp.state_features.astype(int)
    H, W = cells.max(axis=0) + 1
    fig, axes = plt.subplots(2, 2, figsize=(5.2, 5.0))
    stats = {}
    for col, N in enumerate((1, 10)):
        demos = sample_trajectories(mdp, expert, N, HORIZON, seed=1000)
        visited = np.unique(demos.states)
        for row, name in enumerate(("WAIL", "GAIL")):
            res = learners[name].fit(mdp, demos, seed=0)
            v = res.reward.max(axis=1)
            v = (v - v.min()) / max(v.max() - v.min(), 1e-12)
            img = np.full((H, W), np.nan)
            img[cells[:, 0], cells[:, 1]] = v
            ax = axes[row, col]
            ax.imshow(img, cmap="viridis", vmin=0, vmax=1)
            ax.plot(cells[visited, 1], cells[visited, 0], "r.", ms=4)
            label = "potential $r_w$" if name == "WAIL" else r"$-\log D$"
            ax.set_title(f"{name} {label}, N={N}", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
            # smoothness: mean |difference| between grid neighbours of the scaled reward
            diffs = [
                abs(img[i, j] - img[i2, j2])
                for i in range(H)
                for j in range(W)
                for i2, j2 in ((i + 1, j), (i, j + 1))
                if i2 < H and j2 < W and not np.isnan(img[i, j]) and not np.isnan(img[i2, j2])
            ]
            stats[f"{name}|N={N}"] = {"neighbour_abs_diff": float(np.mean(diffs))}
    fig.suptitle("Learned rewards (scaled to [0,1]); red: demonstrated states", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=70)
    plt.close(fig)
    return stats


def _apprenticeship_objective(mdp, rho_e, cost, lam, pi, rho_pi) -> float:
    r""":math:`-\lambda H(\pi) + W_d(\rho_\pi, \rho_E)` with the exact W1 (network simplex)."""
    return -lam * causal_entropy(mdp, pi) + wasserstein(rho_pi, rho_e, cost).value


def exact_limit() -> dict:
    r"""Exact-mode WAIL at small :math:`\varepsilon` vs the exact optimum of
    :math:`\min_\pi -\lambda H(\pi) + W_d(\rho_\pi,\rho_E)` (wasserstein_apprenticeship)."""
    out = {}
    mdp = make_tasks()["gridworld"]
    expert = value_iteration(mdp).policy
    cost = euclidean_cost(mdp.sa_features())
    demos = sample_trajectories(mdp, expert, 10, HORIZON, seed=1000)
    rho_e = expert_occupancy(mdp, demos)
    for lam in (0.05,):
        t0 = time.perf_counter()
        ref = wasserstein_apprenticeship(mdp, rho_e, cost, lam)
        t_ref = time.perf_counter() - t0
        for eps in (0.1, 0.01):
            w = WAIL(
                mode="exact",
                epsilon=eps,
                entropy_weight=lam,
                n_iterations=300,
                reward_steps=20,
                reward_lr=0.02,
                step_size=0.1,
                max_kl=None,
                policy_reward="potential",
            )
            res = w.fit(mdp, rho_e)
            rho = occupancy_measure(mdp, res.policy)
            objective = partial(_apprenticeship_objective, mdp, rho_e, cost, lam)
            out[f"lambda={lam}|epsilon={eps}"] = {
                "wail_objective": objective(res.policy, rho),
                "optimum_objective": float(ref.objective),
                "optimum_objective_recomputed": objective(ref.policy, ref.occupancy),
                "rho_l1_distance": float(np.abs(rho - ref.occupancy).sum()),
                "wail_score": normalized_score(mdp, res.policy, expert),
                "optimum_score": normalized_score(mdp, ref.policy, expert),
                "wail_wall_time_s": res.info["wall_time_s"],
                "cvxpy_wall_time_s": t_ref,
            }
            print("exact limit", lam, eps, out[f"lambda={lam}|epsilon={eps}"], flush=True)
    return out


SENSITIVITY = (
    ("WAIL", {}),
    ("WAIL", {"epsilon": 0.01}),
    ("WAIL", {"epsilon": 0.2}),
    ("WAIL", {"reward_steps": 20}),
    ("WAIL", {"reward_lr": 0.02}),
    ("WAIL", {"max_kl": 0.02}),
    ("WAIL", {"entropy_weight": 0.0}),
    ("WAIL", {"fill_unseen": False}),
    ("WAIL", {"policy_reward": "dual_gradient"}),
    ("GAIL", {}),
    ("GAIL", {"disc_steps": 20}),
    ("GAIL", {"disc_lr": 0.02}),
    ("GAIL", {"max_kl": 0.02}),
    ("GAIL", {"entropy_weight": 0.01}),
)


def run_sensitivity(n_seeds: int = 6) -> dict:
    """One-at-a-time hyper-parameter changes of sampled WAIL and GAIL (gridworld, garnet;
    N = 1, 4): how much of the gap between them is tuning. Not used to pick the defaults."""
    tasks = make_tasks()
    out: dict = {}
    for tname in ("gridworld", "garnet"):
        mdp = tasks[tname]
        expert = value_iteration(mdp).policy
        for N in (1, 4):
            for name, kw in SENSITIVITY:
                cls = WAIL if name == "WAIL" else GAIL
                learner = cls(n_iterations=100, **kw)
                sc = []
                for seed in range(n_seeds):
                    demos = sample_trajectories(mdp, expert, N, HORIZON, seed=1000 + seed)
                    sc.append(
                        normalized_score(mdp, learner.fit(mdp, demos, seed=seed).policy, expert)
                    )
                key = f"{tname}|N={N}|{name}|{json.dumps(kw, sort_keys=True)}"
                out[key] = {"mean": float(np.mean(sc)), "std": float(np.std(sc))}
                print(key, f"{np.mean(sc):.3f} ± {np.std(sc):.3f}", flush=True)
    return out


def plot_scores(table: dict, path: Path) -> None:
    """Fig. 2 analogue: score vs N, mean ± std, one panel per task."""
    import matplotlib  # imported here: only the figure needs it, with the Agg backend set first

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(table), figsize=(11, 2.8), sharey=True)
    for ax, (tname, rows) in zip(axes, table.items(), strict=True):
        for lname, r in rows.items():
            ax.errorbar(r["N"], r["mean"], yerr=r["std"], marker="o", ms=3, capsize=2, label=lname)
        ax.set_title(tname, fontsize=9)
        ax.set_xlabel("demonstrations N", fontsize=8)
        ax.set_xticks(list(N_DEMOS))
        ax.axhline(1.0, color="gray", lw=0.5)
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("normalized score", fontsize=8)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=70)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds per (task, N, learner)")
    parser.add_argument("--quick", action="store_true", help="2 seeds, for a smoke run")
    parser.add_argument(
        "--sensitivity",
        action="store_true",
        help="only the hyper-parameter sensitivity of WAIL/GAIL -> tabular_sensitivity.json",
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.sensitivity:
        t0 = time.perf_counter()
        sens = {"machine": machine_info(), "seeds": 6, "results": run_sensitivity()}
        sens["total_wall_time_s"] = time.perf_counter() - t0
        HERE.mkdir(parents=True, exist_ok=True)
        _atomic_json(HERE / "tabular_sensitivity.json", sens)
        return
    seeds = list(range(2 if args.quick else args.seeds))
    HERE.mkdir(parents=True, exist_ok=True)
    FIG_DIR.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    tasks, learners = make_tasks(), make_learners()
    partial = HERE / "tabular_scores.partial.json"
    resumed = partial.exists()
    raw = run_scores(tasks, learners, seeds, partial)
    table = summarize(raw, tasks, learners)
    plot_scores(table, FIG_DIR / "tabular_scores.png")
    heat = reward_heatmaps(FIG_DIR / "tabular_rewards.png")
    transfer = run_transfer(seeds)
    limit = exact_limit()
    result = {
        "description": "Normalized score (expert=1, uniform=0, exact returns) vs demonstrations "
        "N (50 steps each), mean/std over seeds; see studies/tabular_experiments.py",
        "machine": machine_info(),
        "seeds": seeds,
        "learners": {k: repr(v) for k, v in learners.items()},
        "scores": table,
        "reward_smoothness": heat,
        "reward_transfer": transfer,
        "exact_wail_vs_apprenticeship": limit,
        "total_wall_time_s": time.perf_counter() - t0,
        "scores_resumed_from_checkpoint": resumed,
    }
    _atomic_json(HERE / "tabular_scores.json", result)
    partial.unlink()  # the checkpoint only serves interrupted runs
    print(f"done in {result['total_wall_time_s']:.0f} s", flush=True)


if __name__ == "__main__":
    main()
