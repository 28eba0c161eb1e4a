"""Study: what the 1-demonstration Reacher policies learned (the Reacher / MountainCar follow-up).

Run from the repository root (seconds; reads the committed run files only)::

    python -m studies.reacher_one_demo

Reacher-v5 draws a new target every episode, and the target is part of the observation
(``obs[4:6]``; ``obs[8:10]`` is fingertip − target). One demonstration therefore shows the
expert reaching *one* target. This probe rolls out the final deterministic policy of each
committed 1-demo Reacher run (``studies/reacher_one_demo/reacher_mountaincar_runs/``: WAIL,
GAIL, BC, seeds 0-2) and the shipped expert for ``--episodes`` episodes on the same env seeds
and splits what they do:

* the two terms of the true reward, :math:`r = -\\lVert p_{tip} - p_{target}\\rVert
  - w_c \\lVert a\\rVert^2` (``reward_dist_weight`` 1, ``reward_control_weight`` :math:`w_c` read
  from the env), summed over the episode: the control part from the clipped actions sent to the
  env, the distance part as the rest of the return;
* the share of saturated action coordinates (|a| ≥ the bound before clipping);
* the mean distance of the fingertip to the episode's own target and to the target of the
  demonstration (:math:`p_{tip} = obs[4:6] + obs[8:10]`): a policy that learned "go where the
  demo's target was" is near the second and far from the first.

Writes ``studies/reacher_one_demo/reacher_one_demo.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from benchmarks._machine import write_result
from continuous.demos.dataset import Demonstrations
from continuous.demos.files import load_demos, shipped_demos_path
from continuous.envs import env_spec
from continuous.networks import load_expert_policy
from continuous.runs import load_final_policy

HERE = Path(__file__).resolve().parent / "reacher_one_demo"  # this study's grids and results
RUNS = HERE / "reacher_mountaincar_runs"


def probe(policy, spec, demo_target: np.ndarray, episodes: int, seed: int,
          control_weight: float) -> dict:
    """Deterministic rollouts of ``policy``: reward split, saturation, distances (see module)."""
    ro = Demonstrations.from_policy(policy, spec, episodes, seed=seed, deterministic=True)
    obs, act = ro.observations, ro.actions
    low, high = np.asarray(spec.action_low), np.asarray(spec.action_high)
    clipped = np.clip(act, low, high)
    ctrl = -control_weight * (clipped ** 2).sum(axis=1)
    tip = obs[:, 4:6] + obs[:, 8:10]
    out = {
        "return_mean": float(np.mean(ro.returns)),
        "control_part_mean": float(ctrl.sum() / episodes),
        "saturated_fraction": float(np.mean((act <= low) | (act >= high))),
        "dist_to_own_target_mean": float(np.linalg.norm(obs[:, 8:10], axis=1).mean()),
        "dist_to_demo_target_mean": float(np.linalg.norm(tip - demo_target, axis=1).mean()),
        "episodes": episodes,
    }
    # reward = distance term + control term, so the distance part is the rest of the return
    out["distance_part_mean"] = out["return_mean"] - out["control_part_mean"]
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=1000, help="env seed of the first episode")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    spec = env_spec("reacher")
    env = gym.make(spec.env_id)
    control_weight = float(env.unwrapped._reward_control_weight)
    env.close()
    demo = load_demos(shipped_demos_path("reacher"), spec, 1)
    demo_target = demo.observations[0, 4:6].astype(float)
    runs = []
    for rd in sorted(RUNS.glob("reacher__*")):
        cfg = json.loads((rd / "config.json").read_text())["config"]
        pol = load_final_policy(rd, spec)
        res = json.loads((rd / "results.json").read_text())
        runs.append({"run": rd.name, "algo": cfg["algo"], "seed": cfg["seed"],
                     "normalized_score": res["normalized_score"],
                     **probe(pol, spec, demo_target, a.episodes, a.seed, control_weight)})
        print(f"{rd.name}: {runs[-1]}")
    expert = load_expert_policy(shipped_demos_path("reacher").parent / "expert_policy.pt", spec)
    ref = probe(expert, spec, demo_target, a.episodes, a.seed, control_weight)
    print("expert:", ref)
    payload = {
        "env_id": spec.env_id,
        "reward_control_weight": control_weight,
        "demo_target": demo_target.tolist(),
        "demo_control_part": float(-control_weight * (np.clip(
            demo.actions, spec.action_low, spec.action_high) ** 2).sum()),
        "episodes": a.episodes, "seed": a.seed,
        "expert": ref,
        "runs": runs,
    }
    print(write_result("reacher_one_demo", payload, HERE))


if __name__ == "__main__":
    main()
