"""What the expert exporters share (:mod:`continuous.experts.trpo`, TRPO, and
:mod:`continuous.experts.sac`, SAC): the published reference returns and the ``stats.json``
summaries of an evaluation."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import time

import numpy as np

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
