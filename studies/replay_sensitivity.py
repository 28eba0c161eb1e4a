r"""How fast an open-loop replay of a demonstration drifts: why replay files check a digest.

A replay file (:mod:`continuous.demos.replay`) rebuilds a trajectory by stepping the
environment from its reset seed with the recorded actions. That is exact on the same build and
CPU; this benchmark measures what a tiny difference would do. For each perturbation
:math:`\varepsilon`, trajectory k is reset with its seed, :math:`\varepsilon` is added to every
initial joint velocity (``qvel``, then ``set_state``), and the recorded actions are replayed
open loop. Recorded per step: the relative deviation

.. math::
    \delta_t = \frac{\lVert o_t - o^{\mathrm{rec}}_t \rVert_\infty}
                    {1 + \lVert o^{\mathrm{rec}}_t \rVert_\infty},

(float32 observations, as stored), reported at fixed steps, the step the replayed episode ends
(against the recorded length) and its return. :math:`\varepsilon = 0` is the replay the loader
does: it must give :math:`\delta_t = 0` everywhere. ::

    python -m studies.replay_sensitivity [--env humanoid] [--trajectories 3]
        [--eps 0 1e-12 1e-9 1e-6] [--out studies/replay_sensitivity/replay_sensitivity.json]

The JSON has the machine, versions and one record per (trajectory, eps) with the mujoco version
it ran on; a rerun replaces the records of its environment and mujoco version. To replay on
another build without touching the environment (what showed that Hopper's and Walker2d's files
were recorded with mujoco 4.0.1)::

    pip install --no-deps --target /tmp/mj401 mujoco==4.0.1 mujoco-core==4.0.1 mujoco-studio==4.0.1
    PYTHONPATH=/tmp/mj401 python -m studies.replay_sensitivity --env hopper --eps 0
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

from benchmarks._machine import machine_info
from continuous._io import atomic_write_json
from continuous.demos.files import DEMO_SEED, load_demos, shipped_demos_path
from continuous.demos.replay import is_replay_file, read_replay_header

HERE = Path(__file__).resolve().parent / "replay_sensitivity"  # this study's grids and results

NAME = "replay_sensitivity"
REPORT_STEPS = (10, 50, 100, 200, 300, 500, 999)


def replay_perturbed(demos, seeds, k: int, eps: float) -> dict:
    """Replay trajectory ``k`` of ``demos`` (reset seed ``seeds[k]``) open loop with ``eps``
    added to the initial joint velocities; the record described in the module docstring."""
    env = gym.make(demos.env_id)
    b0, b1 = int(demos.episode_boundaries[k]), int(demos.episode_boundaries[k + 1])
    rec = demos.observations[b0:b1]
    obs, _ = env.reset(seed=int(seeds[k]))
    if eps:
        u = env.unwrapped
        u.set_state(u.data.qpos.copy(), u.data.qvel.copy() + eps)
        obs = u._get_obs()
    dev, ret, ended = [], 0.0, None
    t0 = time.perf_counter()
    for t in range(b1 - b0):
        o = np.asarray(obs, dtype=np.float32)
        dev.append(float(np.abs(o - rec[t]).max() / (1 + np.abs(rec[t]).max())))
        obs, r, te, tr, _ = env.step(demos.actions[b0 + t].astype(np.float64))
        ret += float(r)
        if (te or tr) and t < b1 - b0 - 1:
            ended = t + 1
            break
    wall = time.perf_counter() - t0
    env.close()
    return {"env_id": demos.env_id, "mujoco": mujoco.__version__, "trajectory": k, "eps": eps,
            "recorded_length": b1 - b0, "replay_length": ended or b1 - b0,
            "recorded_return": float(demos.rewards[b0:b1].sum()), "replay_return": ret,
            "max_deviation": max(dev),
            "deviation_at": {str(s): dev[s] for s in REPORT_STEPS if s < len(dev)},
            "first_step_above_1e-3": next((t for t, d in enumerate(dev) if d > 1e-3), None),
            "steps_per_s": len(dev) / wall}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m studies.replay_sensitivity",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="humanoid")
    p.add_argument("--trajectories", type=int, default=3)
    p.add_argument("--eps", type=float, nargs="+", default=[0.0, 1e-12, 1e-9, 1e-6])
    p.add_argument("--out", default=str(HERE / f"{NAME}.json"))
    a = p.parse_args(argv)
    path = shipped_demos_path(a.env)
    demos = load_demos(path, a.env, n_trajectories=a.trajectories)
    seeds = (read_replay_header(path)["seeds"] if is_replay_file(path)
             else DEMO_SEED + np.arange(demos.n_trajectories))
    records = []
    for k in range(demos.n_trajectories):
        for eps in a.eps:
            r = replay_perturbed(demos, seeds, k, eps)
            print(f"{r['env_id']} trajectory {k} eps {eps:g}: length {r['replay_length']} / "
                  f"{r['recorded_length']}, return {r['replay_return']:.1f} / "
                  f"{r['recorded_return']:.1f}, max deviation {r['max_deviation']:.3g}")
            records.append(r)
    out = Path(a.out)
    old = json.loads(out.read_text()).get("records", []) if out.is_file() else []
    keep = [r for r in old if (r["env_id"], r["mujoco"]) != (demos.env_id, records[0]["mujoco"])]
    stats = path.parent / "stats.json"
    created = json.loads(stats.read_text()).get("created") if stats.is_file() else None
    for r in records:
        r["demos_created"] = created  # when the file was exported (which build recorded it)
        r["demo_file"] = path.name
    atomic_write_json({"benchmark": NAME, "machine": machine_info(), "records": keep + records},
                      out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
