"""What the expert exporters share (:mod:`continuous.experts.trpo`, TRPO, and
:mod:`continuous.experts.sac`, SAC): finding the run's checkpoints, choosing the best of them,
the reference evaluations and demonstrations of the chosen policy, the published reference
returns and the ``stats.json`` summaries of an evaluation."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from continuous.demos.dataset import Demonstrations
from continuous.demos.files import DEMO_SEED
from continuous.envs import EnvSpec
from continuous.rl.rollout import EvalResult, evaluate

#: The checkpoint files an expert run may leave, in the order they are read.
CHECKPOINT_FILES = ("final.pt", "best.pt", "checkpoint.pt")
#: Evaluation seeds of the export: the candidates and the chosen policy's stochastic episodes
#: (unseen by training, whose episodes start at the run's seed), and the random policy.
EVAL_SEED, RANDOM_SEED = 2_000_000, 3_000_000

#: Expert returns reported by the paper (Table "Environments details", gym v2 tasks with
#: 2000-step episodes for MuJoCo, so not directly comparable to the v5 / 1000-step tasks) and
#: TD3 (Fujimoto et al. 2018, Table 1, 1M steps, v1 tasks, 1000-step episodes).
PUBLISHED = {
    "CartPole-v1": {"paper_expert": 500.00, "paper_random": 23.10},
    "Acrobot-v1": {"paper_expert": -69.04, "paper_random": -494.72},
    "MountainCar-v0": {"paper_expert": -98.38, "paper_random": -500.00},
    "Hopper-v5": {"paper_expert": 7089.25, "paper_random": 17.68, "td3_1M": 3564.07},
    "Walker2d-v5": {"paper_expert": 8281.99, "paper_random": 1.04, "td3_1M": 4682.82},
    "HalfCheetah-v5": {"paper_expert": 8777.48, "paper_random": -1321.26, "td3_1M": 9636.95},
    "Ant-v5": {"paper_expert": 7580.65, "paper_random": -489.26, "td3_1M": 4372.44},
    "Humanoid-v5": {"paper_expert": 8266.71, "paper_random": 103.72},
    "Reacher-v5": {"paper_expert": -231.18, "paper_random": -4370.74, "td3_1M": -3.60},
}


def return_stats(ev) -> dict:
    """Return and episode-length summary of a deterministic-policy evaluation."""
    return {"mean": ev.mean, "std": ev.std, "n_episodes": len(ev.returns),
            "mean_length": float(np.mean(ev.lengths)), "min_length": int(np.min(ev.lengths)),
            "deterministic": True}


def reference_stats(ev_rand, demos, spec, demo_actions: str = "mean",
                     demo_file: str = "demos.npz") -> dict:
    """The ``stats.json`` entries shared by trained and scripted experts: the random policy's
    return, the demos' summary (``actions``: ``mean`` or ``sampled``; ``file``: the name they
    were written under), the published references and the creation time."""
    return {
        "random_return": {"mean": ev_rand.mean, "std": ev_rand.std,
                          "n_episodes": len(ev_rand.returns),
                          "policy": "uniform random actions"},
        "demos": {"file": demo_file, "n_trajectories": demos.n_trajectories,
                  "mean_return": float(np.mean(demos.returns)),
                  "mean_length": float(np.mean(demos.lengths)),
                  "deterministic": demo_actions == "mean", "actions": demo_actions},
        "published": PUBLISHED.get(spec.env_id, {}),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def export_in_fresh_interpreter(module: str, cfg) -> None:
    """Run ``python -m {module} --export-only`` with every field of the dataclass ``cfg`` as
    its option, in a fresh interpreter, so that a long training job exports with the current
    code; ``SystemExit`` with its exit code if it fails."""
    cmd = [sys.executable, "-m", module, "--export-only"]
    for k, v in dataclasses.asdict(cfg).items():
        if isinstance(v, bool):
            cmd.append(f"--{'' if v else 'no-'}{k.replace('_', '-')}")
        else:
            cmd += [f"--{k.replace('_', '-')}", str(v)]
    rc = subprocess.run(cmd, env=os.environ.copy()).returncode
    if rc:
        raise SystemExit(rc)


def require_run_dir(run_dir: Path, train_command: str) -> None:
    """``FileNotFoundError`` naming ``run_dir`` and the command that trains it unless it is a
    directory."""
    if not run_dir.is_dir():
        raise FileNotFoundError(
            f"run_dir: {run_dir} " + ("is not a directory" if run_dir.exists() else
                                      "does not exist") + f": nothing to export; train first "
            f"with `{train_command}`")


def read_checkpoints(run_dir: Path, load: Callable[[Path], dict],
                     train_command: str) -> dict[str, dict]:
    """Every file of :data:`CHECKPOINT_FILES` in ``run_dir``, read by ``load``;
    ``FileNotFoundError`` naming ``run_dir`` and the training command when there is none."""
    files = {name: load(run_dir / name) for name in CHECKPOINT_FILES
             if (run_dir / name).exists()}
    if not files:
        raise FileNotFoundError(
            f"run_dir: no {', '.join(CHECKPOINT_FILES[:-1])} or {CHECKPOINT_FILES[-1]} in "
            f"{run_dir}: nothing to export; train first with `{train_command}`")
    return files


def export_candidates(files: dict[str, dict],
                      from_checkpoint: Callable[[dict], dict] = lambda d: d) -> dict[str, dict]:
    """The files of :func:`read_checkpoints` the export chooses among: ``final.pt`` and
    ``best.pt``, and ``checkpoint.pt`` (as ``from_checkpoint`` makes it a candidate) only where
    training has not written ``final.pt``."""
    out = {k: v for k, v in files.items() if k != "checkpoint.pt"}
    if "checkpoint.pt" in files and "final.pt" not in files:
        out["checkpoint.pt"] = from_checkpoint(files["checkpoint.pt"])
    return out


def choose_policy(candidates: dict[str, dict], build: Callable[[dict], torch.nn.Module],
                  spec: EnvSpec, episodes: int, run_dir: Path, log: Callable[[str], Any],
                  describe: Callable[[dict], str]) -> tuple[str, EvalResult, torch.nn.Module,
                                                            dict]:
    """The candidate whose policy has the highest mean return over ``episodes`` deterministic
    episodes (seeds from :data:`EVAL_SEED`): ``(file name, evaluation, policy, contents)``.

    ``candidates`` maps a file name to its contents, whose ``"policy"`` is a state dict;
    ``build(contents)`` makes the empty policy it loads into (a ``ValueError`` naming the file
    when it does not fit ``spec``); ``describe(contents)`` starts each logged line."""
    results = {}
    for name, d in candidates.items():
        pol = build(d)
        try:
            pol.load_state_dict(d["policy"])
        except RuntimeError:
            raise ValueError(f"{run_dir / name}: the policy does not fit {spec.env_id}") from None
        ev = evaluate(pol, spec, episodes, seed=EVAL_SEED)
        results[name] = (ev, pol, d)
        log(f"{name}: {describe(d)}: {ev.mean:.1f} +- {ev.std:.1f} "
            f"(len {np.mean(ev.lengths):.0f})")
    chosen = max(results, key=lambda k: results[k][0].mean)
    return (chosen, *results[chosen])


def policy_references(policy: torch.nn.Module, spec: EnvSpec, episodes: int, n_demos: int,
                      demo_actions: str) -> tuple[EvalResult, EvalResult, Demonstrations]:
    """What ``stats.json`` reports beside the chosen policy's deterministic return: its
    stochastic return (seeds from :data:`EVAL_SEED`), the uniform random policy's (from
    :data:`RANDOM_SEED`), each over ``episodes`` episodes, and ``n_demos`` demonstrations
    (seeds from ``DEMO_SEED``; ``demo_actions``: ``mean`` or ``sampled``)."""
    ev_sto = evaluate(policy, spec, episodes, seed=EVAL_SEED, deterministic=False)
    ev_rand = evaluate(None, spec, episodes, seed=RANDOM_SEED)
    demos = Demonstrations.from_policy(policy, spec, n_demos, seed=DEMO_SEED,
                                       deterministic=demo_actions == "mean")
    return ev_sto, ev_rand, demos
