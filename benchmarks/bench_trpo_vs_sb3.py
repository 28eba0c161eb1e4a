"""Benchmark: our TRPO beside sb3-contrib's, on the environment's true reward.

Every imitation run here is TRPO on a learned reward, so the policy step bounds what WAIL and
GAIL can show. This measures it against the field's well-kept TRPO, sb3-contrib's ``TRPO``
with the RL Baselines3 Zoo's tuned MuJoCo settings (``hyperparams/trpo.yml``: 2 envs x 1024
steps per update, value minibatches of 128, 20 critic epochs at Adam lr 1e-3, GAE lambda 0.95,
25 conjugate-gradient steps, damping 0.1, target KL 0.01 (HalfCheetah 0.04), observation and
reward normalisation by ``VecNormalize``). Ours runs as a user runs it::

    python -m continuous.train --env ENV --algo rl --reward-from env --seed S [overrides]

Both are scored by the same evaluator (:func:`continuous.rl.rollout.evaluate`: 50 deterministic
episodes from seed ``5_000_000 + S``, the seeds of every ``results.json``), normalised by the
shipped expert's ``stats.json``; throughput is training steps over training wall time
(sampling and updates, the final evaluation excluded). Each run writes one JSON file
(``benchmarks/results/trpo_vs_sb3_runs/{env}__{impl}__s{seed}.json``, with its learning curve:
the mean of the last 20 training episodes' true returns after every update), so the grid can
be run a few runs at a time, one single-threaded process per core::

    OMP_NUM_THREADS=1 python -m benchmarks.bench_trpo_vs_sb3 run --env hopper --impl sb3 --seed 0
    OMP_NUM_THREADS=1 python -m benchmarks.bench_trpo_vs_sb3 run --env hopper --impl ours \\
        --seed 0 --label zoo --set n_envs=2 steps_per_env=1024 lam=0.95 ...
    python -m benchmarks.bench_trpo_vs_sb3 summarize

Each run file records every setting it ran with (``settings``) beside the overrides it was
given (``overrides``). To re-run a label, give its recorded values of every field whose default
has changed since, not only its overrides: e.g. ``fast_plainstats`` ran before
``obs_norm_warmup`` became one rollout on Hopper and Walker2d, so it is now
``--set obs_norm_preserve=False obs_norm_warmup=0`` (docs/results/policy_step.md lists each
label's values of the policy-step fields).

``summarize`` writes ``benchmarks/results/trpo_vs_sb3.json``: per task and implementation
(ours under each label), the seeds, mean and standard deviation of the normalised score and the
steps/s, and the ratio of each of ours to sb3-contrib's in score and in speed. The
sb3-contrib side needs the optional extra ``pip install ".[trpo-reference]"``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks._machine import RESULTS_DIR, machine_info, write_result
from benchmarks.bench_continuous import parse_train_overrides
from continuous.envs import env_spec, resolve_env_id, short_name
from continuous.rl.rollout import evaluate
from continuous.train import TrainConfig, expert_reference, normalized_score, train

RUNS_DIR = RESULTS_DIR / "trpo_vs_sb3_runs"

#: The RL Zoo's tuned sb3-contrib TRPO settings for MuJoCo (``&mujoco-defaults`` of
#: ``hyperparams/trpo.yml``), per-task overrides below.
ZOO_MUJOCO = dict(n_envs=2, n_steps=1024, batch_size=128, gamma=0.99, gae_lambda=0.95,
                  sub_sampling_factor=1, cg_max_steps=25, cg_damping=0.1, n_critic_updates=20,
                  learning_rate=1e-3)
ZOO_TASK = {"HalfCheetah-v5": dict(target_kl=0.04)}

#: Evaluation seeds: those of ``continuous.train``'s final evaluation (``Trainer.finish``).
EVAL_SEED_OFFSET = 5_000_000


class _SB3Deterministic(torch.nn.Module):
    """sb3 policy + frozen ``VecNormalize`` statistics, seen through the interface of our
    policies that :func:`continuous.rl.rollout.evaluate` uses (``mode``, ``discrete``)."""

    discrete = False

    def __init__(self, model, vec_normalize):
        super().__init__()
        self.model, self.vec_normalize = model, vec_normalize

    def mode(self, obs: torch.Tensor) -> torch.Tensor:
        o = self.vec_normalize.normalize_obs(obs.numpy())
        a, _ = self.model.predict(o, deterministic=True)
        return torch.as_tensor(a)


def run_sb3(env: str, seed: int, steps: int) -> dict:
    """Train sb3-contrib's TRPO with the Zoo's settings; curve, speed and final evaluation."""
    import sb3_contrib  # optional extra (trpo-reference): imported only here
    from sb3_contrib import TRPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    env_id = resolve_env_id(env)
    hp = ZOO_MUJOCO | ZOO_TASK.get(env_id, {})
    n_envs = hp.pop("n_envs")
    venv = VecNormalize(make_vec_env(env_id, n_envs=n_envs, seed=seed), gamma=hp["gamma"])
    model = TRPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **hp)
    curve: list[dict] = []

    class _Curve(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            buf = list(self.model.ep_info_buffer)[-20:]
            if buf:
                curve.append({"steps": int(self.num_timesteps),
                              "episode_return": float(np.mean([e["r"] for e in buf]))})

    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=_Curve())
    wall = time.perf_counter() - t0
    venv.training = False
    ev = evaluate(_SB3Deterministic(model, venv), env_spec(env_id), 50,
                  seed=EVAL_SEED_OFFSET + seed)
    return {"impl": "sb3", "label": "sb3", "settings": {"n_envs": n_envs, **hp},
            "steps": int(model.num_timesteps), "wall_time_s": wall,
            "eval_return_mean": ev.mean, "eval_return_std": ev.std,
            "eval_length_mean": float(np.mean(ev.lengths)), "curve": curve,
            "sb3_contrib": sb3_contrib.__version__}


def run_ours(env: str, seed: int, steps: int, overrides: dict) -> dict:
    """``continuous.train`` with ``algo rl, reward_from env`` and ``overrides``."""
    cfg = TrainConfig(env=env, algo="rl", reward_from="env", seed=seed, steps=steps,
                      progress=False, eval_episodes=50, **overrides)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = dataclasses.replace(cfg, out=tmp)
        res = train(cfg)
        rows = [json.loads(ln) for ln in
                (Path(res["run_dir"]) / "metrics.jsonl").read_text().splitlines()]
    curve = [{"steps": r["steps"], "episode_return": r["train/episode_return"]}
             for r in rows if r.get("train/episode_return") is not None]
    settings = {k: v for k, v in dataclasses.asdict(cfg).items()
                if k not in ("out", "progress", "seed", "env")}
    return {"impl": "ours", "settings": settings, "overrides": overrides,
            "steps": res["steps"], "wall_time_s": res["wall_time_s"],
            "eval_return_mean": res["eval_return_mean"],
            "eval_return_std": res["eval_return_std"],
            "eval_length_mean": res["eval_length_mean"], "curve": curve}


def run_one(env: str, impl: str, seed: int, steps: int, label: str, overrides: dict) -> Path:
    """Run one (task, implementation, seed) and write its JSON file atomically."""
    torch.set_num_threads(1)
    env_id = resolve_env_id(env)
    rec = run_sb3(env, seed, steps) if impl == "sb3" else run_ours(env, seed, steps, overrides)
    if impl == "ours":
        rec["label"] = label
    ref = expert_reference(env)
    rec.update({"env_id": env_id, "seed": seed, "budget": steps,
                "steps_per_s": rec["steps"] / rec["wall_time_s"],
                "normalized_score": normalized_score(rec["eval_return_mean"], ref),
                "reference": ref, "machine": machine_info(),
                "load_average": os.getloadavg()})
    RUNS_DIR.mkdir(parents=True, exist_ok=True)
    out = RUNS_DIR / f"{short_name(env_id)}__{rec['label']}__s{seed}.json"
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(rec, indent=1) + "\n")
    os.replace(tmp, out)
    return out


def summarize(runs_dir: Path = RUNS_DIR) -> dict:
    """Per task and label: seeds, normalised score and steps/s (mean, std ddof 1, per seed),
    and each label's ratios to sb3 (mean score over mean score, mean speed over mean speed)."""
    cells: dict[tuple[str, str], list[dict]] = {}
    for p in sorted(runs_dir.glob("*.json")):
        r = json.loads(p.read_text())
        cells.setdefault((r["env_id"], r["label"]), []).append(r)
    tasks: dict[str, dict] = {}
    for (env_id, label), rs in sorted(cells.items()):
        rs.sort(key=lambda r: r["seed"])
        sc = np.array([r["normalized_score"] for r in rs], dtype=float)
        sp = np.array([r["steps_per_s"] for r in rs], dtype=float)
        tasks.setdefault(env_id, {})[label] = {
            "impl": rs[0]["impl"], "settings": rs[0]["settings"],
            "overrides": rs[0].get("overrides", {}), "budget": rs[0]["budget"],
            "seeds": [r["seed"] for r in rs],
            "normalized_score": sc.tolist(), "return_mean": [r["eval_return_mean"] for r in rs],
            "score_mean": float(sc.mean()), "score_std": float(sc.std(ddof=1)) if len(sc) > 1
            else None, "steps_per_s": sp.tolist(), "steps_per_s_mean": float(sp.mean()),
            "curves": [[[p["steps"], p["episode_return"]] for p in r["curve"]] for r in rs]}
    for cell in tasks.values():
        base = cell.get("sb3")
        for label, c in cell.items():
            if base is not None and label != "sb3":
                c["score_ratio_to_sb3"] = c["score_mean"] / base["score_mean"]
                c["speed_ratio_to_sb3"] = c["steps_per_s_mean"] / base["steps_per_s_mean"]
    return {"tasks": tasks}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m benchmarks.bench_trpo_vs_sb3",
                                description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="one (task, implementation, seed) -> its JSON file")
    r.add_argument("--env", required=True)
    r.add_argument("--impl", choices=("ours", "sb3"), required=True)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--steps", type=int, default=1_000_000)
    r.add_argument("--label", default="default",
                   help="name of our settings in the summary (ours only)")
    r.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE",
                   help="TrainConfig overrides (ours only)")
    sub.add_parser("summarize", help="collect the run files into trpo_vs_sb3.json")
    a = p.parse_args(argv)
    if a.cmd == "run":
        over = parse_train_overrides(a.set, "--set")
        if a.impl == "sb3" and (over or a.label != "default"):
            p.error("--set and --label are for --impl ours")
        print(run_one(a.env, a.impl, a.seed, a.steps, a.label, over), file=sys.stderr)
    else:
        print(write_result("trpo_vs_sb3", summarize()), file=sys.stderr)


if __name__ == "__main__":
    main()
