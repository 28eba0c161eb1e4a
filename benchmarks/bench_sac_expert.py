"""Benchmark: SAC expert training throughput (``continuous.experts.sac``), to plan CPU-hours.

Run from the repository root (about a minute of CPU per task on an idle core)::

    OMP_NUM_THREADS=1 nice python -m benchmarks.bench_sac_expert [--envs ant humanoid]

For each task, the model of ``python -m continuous.expert --learner sac`` (RL Zoo's settings,
single thread) first runs its ``learning_starts`` steps of uniform random warm-up, then
``--steps`` steps of training (one gradient step of batch 256 per environment step), timed
both in wall-clock seconds and in this process's CPU seconds (``time.process_time``). On a
shared machine the wall-clock rate measures the share of a core the process got; the CPU-time
rate is what an idle core would give (up to cache and SMT contention) and is the one to plan
with. Also recorded: uniform-random stepping of the bare env (the simulator's share) and the
size of one ``checkpoint.pt``. Writes ``benchmarks/results/bench_sac_expert.json`` (``--name``).
"""

from __future__ import annotations

import argparse
import io
import os
import sys
import time

import gymnasium as gym
import torch

from benchmarks._machine import peak_rss_mib, write_result
from continuous.envs import env_spec
from continuous.experts.sac import SACConfig, actor_policy, make_model, model_state, require_sb3


def _rates(fn, n: int) -> dict:
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return {"steps": n, "wall_s": wall, "cpu_s": cpu, "steps_per_wall_s": n / wall,
            "steps_per_cpu_s": n / cpu}


def random_stepping(env_id: str, n: int, seed: int = 0) -> dict:
    """Env-steps per second of the bare task under uniform random actions."""
    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)

    def run():
        for _ in range(n):
            _, _, te, tr, _ = env.step(env.action_space.sample())
            if te or tr:
                env.reset()

    out = _rates(run, n)
    env.close()
    return out


def bench(env: str, steps: int, learning_starts: int | None = None) -> dict:
    """Warm-up and training rates of the SAC expert model on ``env`` (``learning_starts``:
    the warm-up length, default the task's), and its checkpoint size."""
    cfg = SACConfig(env=env)
    if learning_starts is not None:
        cfg.learning_starts = learning_starts
    spec = env_spec(env)
    model = make_model(cfg, spec)
    warm = _rates(lambda: model.learn(cfg.learning_starts, reset_num_timesteps=False),
                  cfg.learning_starts)
    assert model._n_updates == 0
    train = _rates(lambda: model.learn(steps, reset_num_timesteps=False), steps)
    assert model._n_updates == steps  # one update per step after the warm-up
    buf = io.BytesIO()
    torch.save(model_state(model) | {"policy": actor_policy(model, spec).state_dict()}, buf)
    return {"env_id": spec.env_id, "obs_dim": spec.obs_dim, "act_dim": spec.act_dim,
            "learning_starts": cfg.learning_starts, "warmup": warm, "train": train,
            "random_stepping": random_stepping(spec.env_id, 5000),
            "checkpoint_bytes": buf.getbuffer().nbytes, "config_steps": cfg.steps}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m benchmarks.bench_sac_expert",
                                description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", nargs="+", default=["ant", "humanoid"])
    p.add_argument("--steps", type=int, default=2000, help="training steps timed (default 2000)")
    p.add_argument("--learning-starts", type=int, default=None,
                   help="warm-up steps before the timed training (default: the task's, 10000); "
                        "the training rate does not depend on it")
    p.add_argument("--name", default="bench_sac_expert",
                   help="result file benchmarks/results/NAME.json (default bench_sac_expert)")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    load_before = list(os.getloadavg())
    results = {}
    for env in args.envs:
        r = bench(env, args.steps, args.learning_starts)
        # CPU-hours of the task's default budget at the measured training rate
        r["config_steps_cpu_hours"] = r["config_steps"] / r["train"]["steps_per_cpu_s"] / 3600
        results[env] = r
        print(f"{r['env_id']}: train {r['train']['steps_per_cpu_s']:.0f} steps/CPU-s "
              f"({r['train']['steps_per_wall_s']:.0f}/wall-s), warm-up "
              f"{r['warmup']['steps_per_cpu_s']:.0f}/CPU-s, random stepping "
              f"{r['random_stepping']['steps_per_cpu_s']:.0f}/CPU-s, checkpoint "
              f"{r['checkpoint_bytes'] / 2**20:.1f} MiB; {r['config_steps']} steps = "
              f"{r['config_steps_cpu_hours']:.1f} CPU-h", flush=True)
    out = write_result(args.name, {
        "results": results, "threads": torch.get_num_threads(),
        "loadavg_before": load_before, "command": "python -m benchmarks.bench_sac_expert "
        + " ".join(argv if argv is not None else sys.argv[1:]), "loadavg_after": list(os.getloadavg()),
        "peak_rss_mib": peak_rss_mib(), "seed": 0,
        "sb3_version": require_sb3().__version__,
    })
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
