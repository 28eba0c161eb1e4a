r"""BC protocol ablation: why our BC learns from 25 subsampled demonstrations and the
paper's does not.

With the paper's data protocol (every 20th pair of each 1000-step trajectory) our BC scores
0.921 on Hopper with 25 demonstrations, the paper's 0.097 (Table ``tbl:fullexp``; it reaches
0.888 only at 50). The paper describes its BC only as "trained via maximizing the
log-likelihood of the expert demonstrations with Adam" and follows GAIL's setup, whose code
(``openai/imitation``, Ho & Ermon 2016) differs from ours in two places this benchmark varies:

* **training protocol** -- ours (:func:`continuous.rl.bc.fit_bc`, ``continuous.train --algo bc``):
  every pair, ``bc_epochs`` = 2000 shuffled passes with minibatches of 256, the last
  parameters, i.e. 2000 Adam steps at N <= 5 (<= 256 pairs) and 10,000 at N = 25;
  GAIL's (:func:`continuous.rl.bc.fit_bc_validated`): 70 % of the pairs for training, 30 % held
  out, 20,000 Adam steps on minibatches of 128 drawn with replacement, the snapshot (every
  1000 steps) with the smallest held-out squared error of the mean action;
* **demonstration actions** -- ours: the expert's mean action (the shipped demos, ``mean``);
  GAIL's pipeline: actions *sampled* from the stochastic expert (``deterministic_expert:
  false``), here 50 new trajectories of the shipped expert with Gaussian actions
  (``sampled``, drawn from ``--sampled-seed``; the first N of them are the N-demo set). The
  sampled trajectories differ from the mean-action ones in two ways at once, noisier labels and
  other (worse, shorter) trajectories, so a third set separates them: the shipped trajectories'
  states with labels :math:`\mathrm{clip}(a + \sigma_E\odot\xi)`, :math:`\xi\sim\mathcal
  N(0, I)` and :math:`\sigma_E` the expert's standard deviation (``noisy``: the same states and
  pair counts as ``mean``, the label noise of ``sampled``; noise drawn from ``--sampled-seed``).

Both protocols share everything else: the policy (two tanh layers of 100, observation
normalisation by the kept expert pairs, Adam lr 1e-3), the subsampling (every 20th pair from a
per-trajectory offset drawn from the run's seed, :func:`continuous.demos.dataset.subsample_demos`),
and the final evaluation of ``continuous.train`` (50 deterministic episodes, env seed
5,000,000 + seed, normalised by the shipped ``stats.json``). Cell (ours, mean actions) re-runs
the reduced grid's BC runs; their scores must come out the same.

25 demonstrations are shipped; for N = 50 the ``mean`` set (hence ``noisy``) appends 25 new
trajectories of the same expert with its mean action (env seeds from ``--extra-seed``), so
its first 25 are the shipped ones. Run from the repository root (5-50 CPU-seconds per run,
90 runs per task; finished runs are kept in the JSON and skipped on a re-run, so a killed
run loses at most one)::

    python -m studies.bc_protocol                    # Hopper, N = 1, 4, 10, 25, 50, seeds 0-2
    python -m studies.bc_protocol --tasks hopper,walker

Writes ``studies/bc_protocol/bc_protocol.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks._machine import write_result
from continuous._io import atomic_write_json
from continuous.demos.dataset import Demonstrations, save_demos
from continuous.demos.files import load_demos, shipped_demos_path
from continuous.envs import env_spec
from continuous.networks import load_expert_policy
from continuous.rl.bc import fit_bc_validated
from continuous.train import TrainConfig, Trainer, expert_reference, normalized_score

HERE = Path(__file__).resolve().parent / "bc_protocol"  # this study's grids and results

NAME = "bc_protocol"
PROTOCOLS = ("ours", "gail")
ACTIONS = ("mean", "noisy", "sampled")
#: GAIL's BC settings (openai/imitation: scripts/imitate_mj.py defaults, im_pipeline.yaml's
#: --max_iter 20001; the learning rate 1e-3 is also ours): fit_bc_validated's defaults, which
#: ``continuous.train --bc-protocol gail`` runs
GAIL_BC = {k: inspect.signature(fit_bc_validated).parameters[k].default
           for k in ("steps", "batch_size", "train_frac", "eval_every")}
SUBSAMPLE = 20
N_SAMPLED = 50


def shipped_expert(task: str) -> torch.nn.Module:
    """The policy of ``continuous/data/{task}/expert_policy.pt``."""
    path = shipped_demos_path(task).parent / "expert_policy.pt"
    return load_expert_policy(str(path), env_spec(task))


def sampled_demos(task: str, seed: int) -> Demonstrations:
    """``N_SAMPLED`` trajectories of the shipped expert with actions drawn from its Gaussian
    (episode k: env seed ``seed + k``, actions from a generator seeded by ``seed``)."""
    return Demonstrations.from_policy(shipped_expert(task), env_spec(task), N_SAMPLED,
                                      seed=seed, deterministic=False)


def noisy_labels(demos: Demonstrations, std: np.ndarray, spec, seed: int) -> Demonstrations:
    r"""``demos`` with every action replaced by :math:`\mathrm{clip}(a + \sigma\odot\xi)`,
    :math:`\xi\sim\mathcal N(0, I)` from ``numpy.random.default_rng(seed)``, clipped to the
    action bounds (as the environment clips a sampled action, and as the sampled demos store
    it); states, rewards and boundaries unchanged."""
    rng = np.random.default_rng(seed)
    noisy = demos.actions + rng.standard_normal(demos.actions.shape) * np.asarray(std)
    noisy = np.clip(noisy, spec.action_low, spec.action_high).astype(demos.actions.dtype)
    return dataclasses.replace(demos, actions=noisy)


def concatenate(a: Demonstrations, b: Demonstrations) -> Demonstrations:
    """The trajectories of ``a``, then those of ``b`` (same task)."""
    if a.env_id != b.env_id:
        raise ValueError(f"demonstrations of {a.env_id} and {b.env_id} cannot be joined")
    return Demonstrations(
        np.concatenate([a.observations, b.observations]), np.concatenate([a.actions, b.actions]),
        np.concatenate([a.rewards, b.rewards]),
        np.concatenate([a.episode_boundaries, b.episode_boundaries[1:] + a.observations.shape[0]]),
        np.concatenate([a.terminated, b.terminated]),
        np.concatenate([a.final_observations, b.final_observations]), a.env_id)


def mean_action_demos(task: str, shipped: Demonstrations, n: int, seed: int) -> Demonstrations:
    """``task``'s ``shipped`` demonstrations, extended to ``n`` trajectories (if more) by new
    ones of the shipped expert with its mean action, episode k with env seed ``seed + k``."""
    spec = env_spec(task)
    if n <= shipped.n_trajectories:
        return shipped
    extra = Demonstrations.from_policy(shipped_expert(task), spec, n - shipped.n_trajectories,
                                       seed=seed, deterministic=True)
    return concatenate(shipped, extra)


def write_noisy_demos(task: str, out_dir: Path, seed: int) -> Path:
    """Write :func:`noisy_labels` of ``task``'s shipped demonstrations (the expert's standard
    deviation, noise from ``seed``: the benchmark's ``noisy`` set for N <= 25) to
    ``out_dir/demos.npz`` with a ``stats.json`` that says how it was made."""
    spec = env_spec(task)
    shipped = load_demos(shipped_demos_path(task), spec)
    std = expert_std(task)
    noisy = noisy_labels(shipped, std, spec, seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    save_demos(noisy, out_dir / "demos.npz")
    atomic_write_json({
        "env_id": spec.env_id,
        "how": f"the shipped demonstrations (continuous/data/{task}/demos.npz) with every action "
               "replaced by clip(a + sigma * xi), xi ~ N(0, I), sigma = the shipped expert's "
               "Gaussian standard deviation (studies.bc_protocol.noisy_labels)",
        "command": f"python -m studies.bc_protocol --tasks {task} --write-demos "
                   f"{out_dir.parent.as_posix()} --sampled-seed {seed}",
        "source": f"continuous/data/{task}/demos.npz", "seed": seed, "expert_std": std.tolist(),
        "n_trajectories": noisy.n_trajectories,
        "return_mean": float(np.mean(noisy.returns)),
    }, out_dir / "stats.json")
    return out_dir


def expert_std(task: str) -> np.ndarray:
    """The shipped expert's Gaussian standard deviation, (act_dim,); ``ValueError`` for an
    expert whose noise depends on the state (a SAC expert's squashed Gaussian)."""
    log_std = getattr(shipped_expert(task), "log_std", None)
    if not isinstance(log_std, torch.nn.Parameter):
        raise ValueError(f"{task}: the shipped expert has no state-independent standard "
                         "deviation (a SAC expert's depends on the state), so its noisy-label "
                         "set is not defined; use a task with a TRPO expert")
    return log_std.detach().exp().numpy().astype(np.float64)


def run_cell(task: str, protocol: str, demos: Demonstrations, n: int, seed: int) -> dict:
    """One BC run (``continuous.train``'s Trainer with ``bc_protocol`` 'epochs' for ours,
    'gail' for GAIL's); returns its row of the table."""
    cfg = TrainConfig(env=task, algo="bc", demos=n, seed=seed, demo_subsample=SUBSAMPLE,
                      bc_protocol="epochs" if protocol == "ours" else "gail", progress=False)
    t0 = time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        tr = Trainer(cfg, Path(tmp), demos=demos)
        rows = tr.demo_subsample.rows
        res = tr.run()
        last = json.loads((Path(tmp) / "metrics.jsonl").read_text().splitlines()[-1])
    row = {"pairs": len(rows)}
    if protocol == "ours":
        row["adam_steps"] = tr.bc_epochs_done * -(-len(rows) // tr.cfg.bc_minibatch)
    else:
        row.update(adam_steps=last["bc/steps"], train_pairs=last["bc/train_pairs"],
                   val_pairs=last["bc/val_pairs"], best_step=last["bc/best_step"],
                   best_val_error=last["bc/val_error"],
                   first_val_error=last["bc/val_error_initial"])
    row.update(return_mean=res["eval_return_mean"], return_std=res["eval_return_std"],
               length_mean=res["eval_length_mean"], normalized_score=res["normalized_score"],
               cpu_s=time.process_time() - t0)
    return row


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", default="hopper", help="comma-separated MuJoCo tasks")
    p.add_argument("--demos", default="1,4,10,25,50", help="comma-separated N")
    p.add_argument("--seeds", default="0,1,2", help="comma-separated run seeds")
    p.add_argument("--extra-seed", type=int, default=7_100_000,
                   help="env seed of the mean-action trajectories added beyond the shipped ones")
    p.add_argument("--sampled-seed", type=int, default=7_000_000,
                   help="env / action seed of the sampled-action demonstrations and of the "
                        "label noise")
    p.add_argument("--write-demos", type=Path, metavar="DIR",
                   help="only write the noisy-label version of each task's shipped "
                        "demonstrations to DIR/{task}_noisy_labels/ (demos.npz, stats.json), for "
                        "runs of continuous.train --demo-file; no BC runs")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    tasks = [t for t in a.tasks.split(",") if t]
    try:
        ns = [int(x) for x in a.demos.split(",")]
        seeds = [int(x) for x in a.seeds.split(",")]
        stds = {task: expert_std(task) for task in tasks}  # also names an unknown task
    except ValueError as e:
        raise SystemExit(f"error: {e}") from None
    if not tasks or min(ns) < 1 or min(seeds) < 0:
        raise SystemExit("error: --tasks must name a task, --demos be >= 1, --seeds >= 0")
    if a.write_demos is not None:
        for task in tasks:
            print(write_noisy_demos(task, a.write_demos / f"{task}_noisy_labels", a.sampled_seed))
        return
    if max(ns) > N_SAMPLED:
        raise SystemExit(f"error: --demos: at most {N_SAMPLED} (the sampled-action set), got {max(ns)}")
    out = HERE / f"{NAME}.json"
    # n_sampled is not a setting: the first N sampled trajectories do not depend on how many
    # are drawn (episode k has env seed sampled_seed + k, one action generator in order)
    settings = {"subsample": SUBSAMPLE, "gail_bc": GAIL_BC, "sampled_seed": a.sampled_seed,
                "extra_seed": a.extra_seed}
    command = " ".join(["python -m studies.bc_protocol",
                        *(sys.argv[1:] if argv is None else argv)])
    old = json.loads(out.read_text()) if out.exists() else {}
    runs = old.get("runs", []) if old.get("settings") == settings else []
    done = {(r["task"], r["protocol"], r["actions"], r["demos"], r["seed"]) for r in runs}
    sampled_info = dict(old.get("sampled_demos", {})) if runs else {}
    # every invocation that added runs to this file, in order
    commands = list(old.get("commands", [])) if runs else []
    if command not in commands:
        commands.append(command)
    for task in tasks:
        shipped = load_demos(shipped_demos_path(task), env_spec(task))
        mean_set = mean_action_demos(task, shipped, max(ns), a.extra_seed)
        std = stds[task]
        sets = {"mean": mean_set, "noisy": noisy_labels(mean_set, std, env_spec(task),
                                                       a.sampled_seed)}
        todo = [(pr, ac, n, s) for ac in ACTIONS for pr in PROTOCOLS for n in ns for s in seeds
                if (task, pr, ac, n, s) not in done
                and n <= (N_SAMPLED if ac == "sampled" else mean_set.n_trajectories)]
        shipped_return = float(np.mean(shipped.returns))
        if any(ac == "sampled" for _, ac, _, _ in todo) or task not in sampled_info:
            sets["sampled"] = sampled_demos(task, a.sampled_seed)
            d = sets["sampled"]
            sampled_info[task] = {
                "return_mean": float(np.mean(d.returns)),
                "length_mean": float(np.mean(d.lengths)),
                "normalized_score": normalized_score(float(np.mean(d.returns)),
                                                     expert_reference(task)),
                "mean_actions_return_mean": shipped_return,
                "n_trajectories": N_SAMPLED, "expert_std": std.tolist()}
        for pr, ac, n, s in todo:
            row = {"task": task, "protocol": pr, "actions": ac, "demos": n, "seed": s,
                   **run_cell(task, pr, sets[ac], n, s)}
            runs.append(row)
            print(f"{task} {pr:4s} {ac:7s} N={n:2d} s{s}: normalised "
                  f"{row['normalized_score']:.3f} ({row['pairs']} pairs, {row['cpu_s']:.0f} s)",
                  flush=True)
            write_result(NAME, out_dir=HERE, payload={"settings": settings, "sampled_demos": sampled_info,
                                "runs": runs, "commands": commands})
    print(write_result(NAME, out_dir=HERE, payload={"settings": settings, "sampled_demos": sampled_info, "runs": runs,
                              "commands": commands}))


if __name__ == "__main__":
    main()
