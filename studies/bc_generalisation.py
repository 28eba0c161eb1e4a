r"""BC's generalisation error on the expert's states: why BC's score rises with N on
Hopper and Walker2d and stays at ≈ 0 on HalfCheetah with the paper's protocol.

With every 20th pair our BC reaches 0.92 on Hopper with 25 demonstrations and 0.016 on
HalfCheetah (``reduced.json``; with all pairs, ``halfcheetah_bc_all_pairs.json``, HalfCheetah's
rises to 0.66 at N = 25), although every run fits its training pairs almost exactly. This
benchmark measures, for every committed finished BC run of a MuJoCo locomotion task
(``--tasks``) trained on the shipped demonstrations, how well the fitted policy's mean
action :math:`\mu_\theta` predicts the expert's :math:`a_E` on states it was *not* trained on,
as the fraction of the expert's action variance it leaves unexplained,

.. math::
    e(P) = \frac{\frac1{|P|}\sum_{(s, a_E)\in P}\frac1{d}\lVert \mathrm{clip}(\mu_\theta(s))
           - a_E\rVert_2^2}{\frac1d\sum_{j=1}^d \mathrm{Var}(a_{E,j})}

(actions clipped to the bounds, as the environment applies them; the variance over all pairs of
the 25 shipped trajectories), on four sets :math:`P` of pairs:

* ``train``: the pairs the run was fitted on;
* ``held_out_same``: the other pairs of the N demonstrated trajectories (every-k-th runs only):
  the states *between* the kept ones;
* ``held_out_other``: the shipped trajectories N+1..25 (N < 25 only): new expert trajectories;
* ``on_policy``: the states the BC policy itself visits (``--episodes`` deterministic
  episodes, env seeds ``--env-seed`` + k), labelled with the shipped expert's mean action at
  those states -- the quantity in which compounding-error bounds for BC are stated (Ross and
  Bagnell 2010, Thm. 2.1: the return gap grows as :math:`T^2\epsilon` with :math:`\epsilon` the
  error on the learner's own state distribution).

Beside them a learner-free route to the first held-out error: ``nearest_neighbour`` predicts each
held-out pair by the action of the nearest training state (Euclidean, states standardised by the
training pairs' mean and standard deviation), so it says how much the expert's action varies
between the kept pairs whatever the network. For the labels of ``on_policy`` to be the function
the demonstrations hold, the benchmark first checks that the expert's mean action reproduces the
shipped demonstration actions (``label_check``: largest absolute difference; the shipped
demonstrations store the mean action).

Run from the repository root (a few CPU-seconds per run)::

    python -m studies.bc_generalisation

Writes ``studies/bc_generalisation/bc_generalisation.json``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np
import torch
from scipy.stats import spearmanr

from benchmarks._machine import RESULTS_DIR, write_result
from continuous.demos.dataset import Demonstrations, subsample_demos
from continuous.demos.files import load_demos, shipped_demos_path
from continuous.envs import EnvSpec, env_spec
from continuous.rl.rollout import env_action
from continuous.runs import load_final_policy
from continuous.train import stored_config
from report._paths import result_dirs
from studies.bc_protocol import shipped_expert

NAME = "bc_generalisation"
ROOT = RESULTS_DIR.parent.parent
HERE = Path(__file__).resolve().parent / "bc_generalisation"  # this study's grids and results
#: the default tasks: MuJoCo locomotion, where a BC policy's errors compound along one long
#: episode (Reacher is left out: its goal is part of the state and changes every episode, so its
#: held-out errors would measure generalisation to new goals, not compounding)
LOCOMOTION = ("hopper", "walker", "halfcheetah", "ant", "humanoid")
#: the committed run directories searched (each ``{config,results}.json`` + ``final_model.pt``)
RUN_GLOBS = ("*_runs/*/results.json", "*_runs/*/runs/*/results.json")
ERROR_SETS = ("train", "held_out_same", "held_out_other", "on_policy")


def relative_error(pred: np.ndarray, target: np.ndarray, action_var: float) -> float | None:
    r""":math:`\frac1{n d}\sum_i\lVert p_i - t_i\rVert^2` divided by ``action_var``; ``None``
    for no rows. ``pred``, ``target``: (n, d)."""
    if pred.shape != target.shape or pred.ndim != 2:
        raise ValueError(f"pred and target must be (n, d) of one shape, got {pred.shape} and "
                         f"{target.shape}")
    if pred.shape[0] == 0:
        return None
    return float(((pred - target) ** 2).mean() / action_var)


def nearest_neighbour_actions(train_obs: np.ndarray, train_actions: np.ndarray,
                              query_obs: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """For each query state, the action of the nearest training state (Euclidean distance after
    standardising every coordinate by the training states' mean and standard deviation).
    ``train_obs`` (m, obs_dim), ``train_actions`` (m, act_dim), ``query_obs`` (n, obs_dim) ->
    (n, act_dim). Written here (not scipy's KD-tree) because the query is a plain argmin over
    at most a few thousand training states."""
    mu, sd = train_obs.mean(0), train_obs.std(0)
    sd = np.where(sd > 1e-8, sd, 1.0)
    z_train = (train_obs - mu) / sd
    z_q = (query_obs - mu) / sd
    idx = np.empty(len(z_q), dtype=np.int64)
    sq_train = (z_train ** 2).sum(1)
    for i in range(0, len(z_q), chunk):
        q = z_q[i : i + chunk]
        d2 = sq_train[None, :] - 2.0 * q @ z_train.T  # + |q|^2, constant per row
        idx[i : i + chunk] = d2.argmin(1)
    return train_actions[idx]


def mean_action(policy: torch.nn.Module, obs: np.ndarray, spec: EnvSpec) -> np.ndarray:
    """The policy's mean action at ``obs`` (n, obs_dim), clipped to the action bounds."""
    with torch.no_grad():
        a = policy.mode(torch.as_tensor(np.array(obs, dtype=np.float32))).numpy()
    return env_action(spec, a)


def find_runs(res_dir: Path | list[Path], tasks: set[str] | None = None) -> list[Path]:
    """Committed finished BC run directories of continuous-action tasks under ``res_dir`` (a
    folder or a list of them)
    trained on the shipped demonstrations (no ``demo_file``), sorted; of several with the same
    (task, N, k, seed) -- a sweep that re-ran another's cell -- the first in that order."""
    found: dict[Path, tuple] = {}
    bases = [res_dir] if isinstance(res_dir, Path) else list(res_dir)
    for g in RUN_GLOBS:
        for p in (q for base in bases for q in base.glob(g)):
            d = p.parent
            if not (d / "final_model.pt").exists() or not (d / "config.json").exists():
                continue
            cfg = json.loads((d / "config.json").read_text())["config"]
            if cfg.get("algo") != "bc" or cfg.get("demo_file"):
                continue
            if tasks is not None and cfg["env"] not in tasks:
                continue
            if env_spec(cfg["env"]).discrete:
                continue
            found[d] = (cfg["env"], cfg["demos"], cfg.get("demo_subsample", 1), cfg["seed"])
    seen, kept = set(), []
    for d in sorted(found):
        if found[d] not in seen:
            seen.add(found[d])
            kept.append(d)
    return kept


def measure_run(run_dir: Path, shipped: Demonstrations, expert: torch.nn.Module,
                episodes: int, env_seed: int) -> dict:
    """The errors of one BC run (module docstring); ``shipped``: the task's 25 shipped
    demonstrations, ``expert``: its shipped expert."""
    cfg = stored_config(json.loads((run_dir / "config.json").read_text())["config"])
    res = json.loads((run_dir / "results.json").read_text())
    spec = env_spec(cfg.env)
    policy = load_final_policy(run_dir, spec)
    policy.eval()
    used = load_demos(shipped_demos_path(cfg.env), spec, cfg.demos)
    rows = subsample_demos(used, cfg.demo_subsample, cfg.seed).rows
    n_used = used.observations.shape[0]  # the first N trajectories are the first n_used rows
    obs = np.asarray(shipped.observations)
    a_e = env_action(spec, np.asarray(shipped.actions))
    var = float(a_e.var(0).mean())
    pred = mean_action(policy, obs, spec)
    train = np.zeros(len(obs), bool)
    train[rows] = True
    same = np.zeros(len(obs), bool)
    same[:n_used] = True
    same &= ~train
    other = np.zeros(len(obs), bool)
    other[n_used:] = True
    errors = {"train": relative_error(pred[train], a_e[train], var),
              "held_out_same": relative_error(pred[same], a_e[same], var),
              "held_out_other": relative_error(pred[other], a_e[other], var)}
    nn = {}
    for name, m in (("held_out_same", same), ("held_out_other", other)):
        if m.any():
            nn[name] = relative_error(nearest_neighbour_actions(obs[train], a_e[train], obs[m]),
                                      a_e[m], var)
        else:
            nn[name] = None
    visited = Demonstrations.from_policy(policy, spec, episodes, seed=env_seed,
                                         deterministic=True)
    errors["on_policy"] = relative_error(np.asarray(visited.actions),
                                         mean_action(expert, visited.observations, spec), var)
    return {"task": cfg.env, "demos": cfg.demos, "subsample": cfg.demo_subsample,
            "seed": cfg.seed, "run_dir": _relative(run_dir),
            "normalized_score": res["normalized_score"], "train_pairs": int(train.sum()),
            "action_var": var, "errors": errors, "nearest_neighbour": nn,
            "on_policy_episode_length": float(np.mean(visited.lengths)),
            "on_policy_return": float(np.mean(visited.returns))}


def _relative(path: Path) -> str:
    """``path`` relative to the repository root where it lies under it (committed runs)."""
    try:
        return path.resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return path.as_posix()


def cells(runs: list[dict]) -> list[dict]:
    """Per (task, subsample, N): seed-means of the score and of every error."""
    groups: dict[tuple, list[dict]] = {}
    for r in runs:
        groups.setdefault((r["task"], r["subsample"], r["demos"]), []).append(r)
    out = []
    for (task, k, n), rs in sorted(groups.items()):
        def m(vals):
            vals = [v for v in vals if v is not None]
            return statistics.fmean(vals) if vals else None
        out.append({"task": task, "subsample": k, "demos": n, "seeds": len(rs),
                    "normalized_score": m(r["normalized_score"] for r in rs),
                    "errors": {e: m(r["errors"][e] for r in rs) for e in ERROR_SETS},
                    "nearest_neighbour": {e: m(r["nearest_neighbour"][e] for r in rs)
                                          for e in ("held_out_same", "held_out_other")}})
    return out


def spearman(x: list[float], y: list[float]) -> float:
    """Spearman's rank correlation (scipy.stats.spearmanr)."""
    return float(spearmanr(x, y).statistic)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", default=",".join(LOCOMOTION), help="comma-separated tasks")
    p.add_argument("--episodes", type=int, default=5,
                   help="deterministic episodes of each BC policy for the on-policy error")
    p.add_argument("--env-seed", type=int, default=8_000_000,
                   help="env seed of the first on-policy episode")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    tasks = {t for t in a.tasks.split(",") if t}
    try:
        for t in tasks:
            env_spec(t)
    except ValueError as e:
        raise SystemExit(f"error: --tasks: {e}") from None
    if not tasks:
        raise SystemExit("error: --tasks must name at least one task")
    if a.episodes < 1:
        raise SystemExit(f"error: --episodes must be >= 1, got {a.episodes}")
    dirs = find_runs(result_dirs(), tasks)
    if not dirs:
        raise SystemExit("error: no committed finished BC run of a continuous-action task found "
                         "under benchmarks/results/ or studies/*/")
    runs, label_check, shipped_cache = [], {}, {}
    for d in dirs:
        task = json.loads((d / "config.json").read_text())["config"]["env"]
        if task not in shipped_cache:
            spec = env_spec(task)
            shipped = load_demos(shipped_demos_path(task), spec)
            expert = shipped_expert(task)
            shipped_cache[task] = (shipped, expert)
            label_check[task] = float(np.abs(
                mean_action(expert, shipped.observations, spec)
                - env_action(spec, np.asarray(shipped.actions))).max())
        shipped, expert = shipped_cache[task]
        r = measure_run(d, shipped, expert, a.episodes, a.env_seed)
        runs.append(r)
        print(f"{r['task']} N={r['demos']} k={r['subsample']} seed {r['seed']}: score "
              f"{r['normalized_score']:.3f}, errors "
              + ", ".join(f"{k} {v:.4f}" for k, v in r["errors"].items() if v is not None),
              flush=True)
    corr = {}
    for task in [*sorted({r["task"] for r in runs}), "all"]:
        rs = [r for r in runs if task in ("all", r["task"])]
        if len(rs) >= 4:
            corr[task] = {"on_policy": spearman([r["errors"]["on_policy"] for r in rs],
                                                [r["normalized_score"] for r in rs]),
                          "runs": len(rs)}
    command = " ".join(["python -m studies.bc_generalisation",
                        *(sys.argv[1:] if argv is None else argv)])
    out = write_result(NAME, out_dir=HERE, payload={
        "command": command,
        "settings": {"episodes": a.episodes, "env_seed": a.env_seed,
                     "error": "squared error of the clipped mean action per action dimension, "
                              "divided by the mean per-dimension variance of the shipped "
                              "expert actions"},
        "label_check": label_check, "spearman_score_vs_on_policy_error": corr,
        "cells": cells(runs), "runs": runs})
    print(out)


if __name__ == "__main__":
    main()
