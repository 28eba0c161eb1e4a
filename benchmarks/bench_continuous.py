"""Benchmark: end-to-end WAIL / GAIL training throughput vs stepping the same vector env.

Run from the repository root (about a minute)::

    OMP_NUM_THREADS=1 nice python -m benchmarks.bench_continuous [--env hopper|ant|humanoid]

Baseline: the :class:`~gymnasium.vector.SyncVectorEnv` that training uses (same task, same
number of sub-environments, SAME_STEP autoreset) stepped with uniform random actions. Measured:
``continuous.train.Trainer.adversarial_iteration`` (sampling with the policy, reward steps,
TRPO with GAE and value regression) for ``--iterations`` iterations, timing the sampling part
separately. The same random stepping through gymnasium's ``AsyncVectorEnv`` (one process per
sub-environment) is measured too, to justify the synchronous choice. Baseline and training alternate in ``--rounds`` rounds (baseline, WAIL, GAIL) in
one process; ratios are per round (same load), and medians over rounds are reported.
``--variant vf_minibatch=1280`` also times WAIL with those ``TrainConfig`` overrides in the same
rounds (options that change the numbers, so not the defaults: their speed is measured, their
effect on the score is a separate experiment). Writes
``benchmarks/results/bench_continuous.json`` (Hopper; other tasks ``bench_continuous_{task}.json``)
with env-steps/s, ratios, the time split (sampling, reward step, TRPO step, value fit, the rest)
as fractions and as microseconds per environment step, peak memory and the machine's load
average (other processes on a shared machine slow everything). The batch defaults to the
task's ``TrainConfig`` (``--n-envs``, ``--steps-per-env`` override it).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import os
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from benchmarks._machine import peak_rss_mib, write_result
from continuous.demos.dataset import Demonstrations, save_demos
from continuous.demos.files import shipped_demos_path
from continuous.envs import env_spec, make_vector_env, resolve_env_id, short_name
from continuous.networks import make_policy
from continuous.rl import trpo
from continuous.train import TrainConfig, Trainer


def random_stepping(env: str, n_envs: int, n_steps: int, seed: int = 0,
                    asynchronous: bool = False) -> float:
    """Env-steps/s of the vector env under uniform random actions (``asynchronous``: the same
    sub-environments in gymnasium's AsyncVectorEnv, one process each, for comparison)."""
    if asynchronous:
        env_id = resolve_env_id(env)
        envs = gym.vector.AsyncVectorEnv([lambda: gym.make(env_id) for _ in range(n_envs)],
                                         autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    else:
        envs = make_vector_env(env, n_envs, seed)
    envs.reset(seed=seed)
    envs.action_space.seed(seed)
    t0 = time.perf_counter()
    for _ in range(n_steps // n_envs):
        envs.step(envs.action_space.sample())
    dt = time.perf_counter() - t0
    envs.close()
    return (n_steps // n_envs) * n_envs / dt


#: accumulated seconds in the functions of continuous.rl.trpo that training calls (reset per round)
_TIMERS: dict[str, list[float]] = {}


def _time_trpo_parts() -> None:
    """Wrap ``continuous.rl.trpo.trpo_step`` / ``fit_value`` with timers (once per process).

    ``update_policy`` looks them up as module globals at call time, so the wrappers time
    exactly the calls training makes.
    """
    for name in ("trpo_step", "fit_value"):
        orig = getattr(trpo, name)
        acc = _TIMERS.setdefault(name, [0.0])

        def timed(*a, _orig=orig, _acc=acc, **k):
            t = time.perf_counter()
            out = _orig(*a, **k)
            _acc[0] += time.perf_counter() - t
            return out

        setattr(trpo, name, timed)


class _TimedTrainer:
    """A Trainer whose ``adversarial_iteration`` calls can be timed in rounds (sampling and
    the reward step timed apart by wrapping the instance's methods)."""

    def __init__(self, cfg: TrainConfig, run_dir: Path):
        self.tr = Trainer(cfg, run_dir)
        self.tr.adversarial_iteration()  # warm-up (first-call allocations)
        self.sample_time = 0.0
        self.reward_time = 0.0
        orig = self.tr.sampler.collect
        orig_reward = self.tr._reward_step

        def timed(*a, **k):
            t = time.perf_counter()
            out = orig(*a, **k)
            self.sample_time += time.perf_counter() - t
            return out

        def timed_reward(*a, **k):
            t = time.perf_counter()
            out = orig_reward(*a, **k)
            self.reward_time += time.perf_counter() - t
            return out

        self.tr.sampler.collect = timed
        self.tr._reward_step = timed_reward

    def round(self, iterations: int) -> dict:
        """Env-steps/s of ``iterations`` iterations and the share spent sampling."""
        self.sample_time = 0.0
        self.reward_time = 0.0
        for v in _TIMERS.values():
            v[0] = 0.0
        s0 = self.tr.steps_done
        t0 = time.perf_counter()
        for _ in range(iterations):
            self.tr.adversarial_iteration()
        dt = time.perf_counter() - t0
        steps = self.tr.steps_done - s0
        parts = {"sampling": self.sample_time, "reward_step": self.reward_time,
                 **{k: v[0] for k, v in _TIMERS.items()}}
        parts["other"] = dt - sum(parts.values())
        return {"steps": steps, "seconds": dt, "steps_per_s": steps / dt,
                **{f"{k}_fraction": v / dt for k, v in parts.items()},
                "us_per_step": {k: 1e6 * v / steps for k, v in parts.items()}}


def parse_train_overrides(items: list[str], option: str) -> dict:
    """``["vf_minibatch=1280", "lam=0.95"]`` -> TrainConfig overrides (values as Python
    literals, else strings); a malformed item or an unknown key is refused naming ``option``
    (also :mod:`benchmarks.bench_trpo_vs_sb3`'s ``--set``)."""
    fields = {f.name for f in dataclasses.fields(TrainConfig)}
    over = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key.strip() not in fields:
            raise SystemExit(f"{option}: {item!r} is not KEY=VALUE with a TrainConfig field as "
                             "KEY")
        try:
            over[key.strip()] = ast.literal_eval(value.strip())
        except (ValueError, SyntaxError):
            over[key.strip()] = value.strip()
    return over


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="hopper")
    p.add_argument("--iterations", type=int, default=3, help="iterations per round")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--n-envs", type=int, default=None,
                   help="default: TrainConfig's for the task")
    p.add_argument("--steps-per-env", type=int, default=None,
                   help="default: TrainConfig's for the task")
    p.add_argument("--variant", action="append", default=[], metavar="KEY=VALUE[,KEY=VALUE]",
                   help="also time WAIL with these TrainConfig overrides in the same rounds "
                        "(e.g. vf_minibatch=1280: the speed a numerics-changing option buys); "
                        "repeatable")
    a = p.parse_args(argv)
    variants = {v: parse_train_overrides(v.split(","), f"--variant {v!r}") for v in a.variant}
    torch.set_num_threads(1)
    spec = env_spec(a.env)
    task_cfg = TrainConfig(env=a.env)
    a.n_envs = a.n_envs or task_cfg.n_envs
    a.steps_per_env = a.steps_per_env or task_cfg.steps_per_env
    with tempfile.TemporaryDirectory() as tmp:
        demo_file = shipped_demos_path(a.env)
        demo_note = "shipped"
        if not demo_file.exists():  # throughput does not depend on demo quality
            torch.manual_seed(0)
            demo_file = Path(tmp) / "demos.npz"
            save_demos(Demonstrations.from_policy(make_policy(spec), spec, 2), demo_file)
            demo_note = "untrained-policy demos (no shipped demos yet)"
        n_steps = a.iterations * a.n_envs * a.steps_per_env
        load_before = os.getloadavg()
        _time_trpo_parts()
        trainers = {}
        for algo in ("wail", "gail"):
            cfg = TrainConfig(env=a.env, algo=algo, demos=1, demo_file=str(demo_file),
                              n_envs=a.n_envs, steps_per_env=a.steps_per_env, progress=False)
            rd = Path(tmp) / algo
            rd.mkdir()
            trainers[algo] = _TimedTrainer(cfg, rd)
        for name, over in variants.items():
            cfg = TrainConfig(env=a.env, algo="wail", demos=1, demo_file=str(demo_file),
                              n_envs=a.n_envs, steps_per_env=a.steps_per_env, progress=False,
                              **over)
            rd = Path(tmp) / f"variant{len(trainers)}"
            rd.mkdir()
            trainers[f"wail[{name}]"] = _TimedTrainer(cfg, rd)
        rounds: list[dict] = []
        for k in range(a.rounds):  # interleaved, so that load changes hit all three alike
            rec = {"random_stepping_steps_per_s": random_stepping(a.env, a.n_envs, n_steps, k),
                   "async_random_stepping_steps_per_s": random_stepping(
                       a.env, a.n_envs, n_steps, k, asynchronous=True)}
            for algo, t in trainers.items():
                rec[algo] = t.round(a.iterations)
            rounds.append(rec)
    base = [r["random_stepping_steps_per_s"] for r in rounds]
    res = {}
    for algo in trainers:
        ratios = [r[algo]["steps_per_s"] / r["random_stepping_steps_per_s"] for r in rounds]
        res[algo] = {
            "steps_per_s_median": float(np.median([r[algo]["steps_per_s"] for r in rounds])),
            "ratio_to_random_stepping_median": float(np.median(ratios)),
            "ratio_per_round": ratios,
            "sampling_fraction_median": float(np.median(
                [r[algo]["sampling_fraction"] for r in rounds])),
            "trpo_step_fraction_median": float(np.median(
                [r[algo]["trpo_step_fraction"] for r in rounds])),
            "fit_value_fraction_median": float(np.median(
                [r[algo]["fit_value_fraction"] for r in rounds])),
            "reward_step_fraction_median": float(np.median(
                [r[algo]["reward_step_fraction"] for r in rounds])),
            "us_per_step_median": {k: float(np.median([r[algo]["us_per_step"][k]
                                                       for r in rounds]))
                                   for k in rounds[0][algo]["us_per_step"]},
        }
    payload = {
        "env_id": spec.env_id,
        "n_envs": a.n_envs,
        "steps_per_iteration": a.n_envs * a.steps_per_env,
        "iterations_per_round": a.iterations,
        "rounds": rounds,
        "demos": demo_note,
        "random_stepping_steps_per_s_median": float(np.median(base)),
        "async_random_stepping_steps_per_s_median": float(np.median(
            [r["async_random_stepping_steps_per_s"] for r in rounds])),
        "sync_over_async_median": float(np.median(
            [r["random_stepping_steps_per_s"] / r["async_random_stepping_steps_per_s"]
             for r in rounds])),
        "training": res,
        "variants": {f"wail[{k}]": v for k, v in variants.items()},
        "peak_rss_mib": peak_rss_mib(),
        "loadavg_before": load_before,
        "loadavg_after": os.getloadavg(),
        "torch_threads": torch.get_num_threads(),
        "minutes_per_1M_steps_wail": 1e6 / res["wail"]["steps_per_s_median"] / 60,
    }
    payload["random_stepping_us_per_step_median"] = 1e6 / payload[
        "random_stepping_steps_per_s_median"]
    # Hopper's file is the one the speed page (docs/results/speed.md) has always read; other tasks get their own
    name = "bench_continuous" if spec.env_id == "Hopper-v5" else (
        f"bench_continuous_{short_name(spec.env_id)}")
    out = write_result(name, payload)
    print(out)
    print({k: (round(v["steps_per_s_median"]), round(v["ratio_to_random_stepping_median"], 3))
           for k, v in res.items()}, "random:", [round(b) for b in base],
          "peak MiB", round(payload["peak_rss_mib"]), "load", np.round(load_before, 2))


if __name__ == "__main__":
    main()
