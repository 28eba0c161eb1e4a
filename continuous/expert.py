"""Train an expert with TRPO+GAE on the true reward and write its demonstrations.

``python -m continuous.expert --env hopper`` trains (resuming from ``--run-dir`` when a
checkpoint is there), then exports into ``continuous/data/{env}/``:

* ``expert_policy.pt``: ``{"state_dict", "env_id", "hidden", "discrete"}`` of the chosen
  policy (the observation-normalisation statistics are buffers inside the state_dict);
* ``demos.npz``: ``n_demos`` trajectories of the deterministic (mean-action) expert, in the
  format of :mod:`continuous.demos`;
* ``stats.json``: how it was made (command, seed, steps, iterations, config) and the expert's
  and a uniform-random policy's returns over 50 episodes beside the published references.

``--export-only`` skips training and exports from the checkpoints in ``--run-dir`` (e.g. to
ship an interim expert while training goes on, labelled with the steps it has had).

Expert training differs from the paper's TRPO table where our budget requires it (batch
8192 instead of 50000 steps, max KL 0.02, gamma 0.99 and 1000-step episodes of the v5 tasks);
rewards are scaled by a running standard deviation of the discounted return, which leaves the
optimal policy unchanged and makes the value regression well conditioned.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from continuous._io import (
    add_dataclass_arguments,
    atomic_torch_save,
    atomic_write_json,
    dataclass_from_args,
    rng_state,
    seed_everything,
    set_rng_state,
)
from continuous.envs import (
    RunningMeanStd,
    discounted_return_std,
    env_spec,
    resolve_env_id,
    short_name,
)
from continuous.networks import ValueNet, make_policy
from continuous.rollout import Sampler, evaluate
from continuous.trpo import update_policy

DATA_DIR = Path(__file__).resolve().parent / "data"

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


@dataclass
class ExpertConfig:
    """Settings of expert training (per-task defaults in ``TASK_DEFAULTS``)."""

    env: str = "hopper"
    """Task: short name (hopper, walker, halfcheetah, reacher, cartpole, ...) or gymnasium id."""
    steps: int = 10_000_000
    """Total environment steps of TRPO training."""
    seed: int = 0
    """Seed of environments, networks and sampling."""
    n_envs: int = 16
    """Parallel environments in the SyncVectorEnv."""
    steps_per_env: int = 512
    """Steps per environment per iteration (batch = n_envs * steps_per_env)."""
    gamma: float = 0.99
    """Discount factor."""
    lam: float = 0.97
    """GAE lambda (the paper's tau)."""
    max_kl: float = 0.02
    """TRPO trust region radius."""
    damping: float = 0.1
    """Damping added to the Fisher matrix in conjugate gradient."""
    vf_lr: float = 1e-3
    """Adam learning rate of the value network."""
    vf_epochs: int = 10
    """Passes of value regression per iteration."""
    vf_minibatch: int = 256
    """Minibatch size of value regression."""
    log_std_init: float = 0.0
    """Initial log standard deviation of the Gaussian policy."""
    scale_rewards: bool = True
    """Divide rewards by the running std of the discounted return (VecNormalize-style)."""
    eval_every: int = 20
    """Evaluate the deterministic policy every this many iterations (keeps the best)."""
    eval_episodes: int = 10
    """Episodes per periodic evaluation."""
    checkpoint_every: int = 5
    """Save a checkpoint every this many iterations."""
    n_demos: int = 25
    """Demonstration trajectories to export."""
    final_episodes: int = 50
    """Episodes of the final expert and random-policy evaluations."""
    run_dir: str = ""
    """Checkpoint directory (default scratch/experts/{env}); training resumes from it."""
    out_dir: str = ""
    """Export directory (default continuous/data/{env})."""


#: Per-task overrides of the ``ExpertConfig`` defaults (applied unless given on the CLI).
TASK_DEFAULTS: dict[str, dict] = {
    "CartPole-v1": dict(steps=300_000, n_envs=8, steps_per_env=256, max_kl=0.01, n_demos=10,
                        eval_every=5, scale_rewards=False),
    "Acrobot-v1": dict(steps=500_000, n_envs=8, steps_per_env=256, max_kl=0.01, n_demos=10,
                       eval_every=5),
    "MountainCar-v0": dict(steps=1_000_000, n_envs=8, steps_per_env=256, max_kl=0.01,
                           n_demos=10, eval_every=5),
    "Reacher-v5": dict(steps=3_000_000, lam=0.95),
    "HalfCheetah-v5": dict(lam=0.95),
}


def _paths(cfg: ExpertConfig) -> tuple[Path, Path]:
    env_id = resolve_env_id(cfg.env)
    name = short_name(env_id)
    root = Path(__file__).resolve().parent.parent
    run_dir = Path(cfg.run_dir) if cfg.run_dir else root / "scratch" / "experts" / name
    out_dir = Path(cfg.out_dir) if cfg.out_dir else DATA_DIR / name
    return run_dir, out_dir


def train_expert(cfg: ExpertConfig, log=print) -> Path:
    """Run (or resume) TRPO on the true reward; returns the run directory."""
    torch.set_num_threads(1)
    spec = env_spec(cfg.env)
    run_dir, _ = _paths(cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    ckpt_path = run_dir / "checkpoint.pt"
    seed_everything(cfg.seed)
    policy = make_policy(spec, log_std_init=cfg.log_std_init)
    value = ValueNet(spec.obs_dim)
    vopt = torch.optim.Adam(value.parameters(), lr=cfg.vf_lr)
    sampler = Sampler(spec, cfg.n_envs, cfg.seed)
    obs_rms, ret_rms = RunningMeanStd(spec.obs_dim), RunningMeanStd(1)
    ret_acc = np.zeros(cfg.n_envs)
    it, best = 0, -np.inf
    if ckpt_path.exists():
        ck = torch.load(ckpt_path, weights_only=False)
        policy.load_state_dict(ck["policy"])
        value.load_state_dict(ck["value"])
        vopt.load_state_dict(ck["value_optimizer"])
        sampler.load_state_dict(ck["sampler"])
        obs_rms.__dict__.update(ck["obs_rms"])
        ret_rms.__dict__.update(ck["ret_rms"])
        ret_acc = ck["ret_acc"]
        it, best = ck["iteration"], ck["best_eval"]
        set_rng_state(ck["rng"])
        log(f"resumed from {ckpt_path} at iteration {it}, {sampler.total_steps} steps")
    command = "python -m continuous.expert " + shlex.join(sys.argv[1:])
    atomic_write_json(dataclasses.asdict(cfg) | {"env_id": spec.env_id, "command": command},
                      run_dir / "config.json")

    def save() -> None:
        atomic_torch_save(
            {
                "policy": policy.state_dict(),
                "value": value.state_dict(),
                "value_optimizer": vopt.state_dict(),
                "sampler": sampler.state_dict(),
                "obs_rms": dict(obs_rms.__dict__),
                "ret_rms": dict(ret_rms.__dict__),
                "ret_acc": ret_acc,
                "iteration": it,
                "best_eval": best,
                "rng": rng_state(),
                "config": dataclasses.asdict(cfg),
            },
            ckpt_path,
        )

    recent: list[float] = []
    t0, s0 = time.time(), sampler.total_steps
    with open(run_dir / "log.jsonl", "a") as logf:
        while sampler.total_steps < cfg.steps:
            b = sampler.collect(policy, cfg.steps_per_env)
            rew = b.rewards
            if cfg.scale_rewards:
                rew = rew / discounted_return_std(rew, b.dones, ret_acc, ret_rms, cfg.gamma)
            upd = update_policy(
                policy, value, vopt, b.obs, b.actions, b.next_obs, rew, b.terminated, b.dones,
                0.0, cfg.gamma, cfg.lam, cfg.max_kl, cfg.damping, cfg.vf_epochs, cfg.vf_minibatch,
            )
            obs_rms.update(b.obs.reshape(-1, spec.obs_dim))
            policy.normalizer.set_stats(obs_rms.mean, obs_rms.var, obs_rms.count)
            it += 1
            recent = (recent + list(b.episode_returns))[-50:]
            rec = {
                "iteration": it,
                "steps": sampler.total_steps,
                "time": time.time(),
                "steps_per_s": (sampler.total_steps - s0) / max(time.time() - t0, 1e-9),
                "train/episode_return": float(np.mean(recent)) if recent else None,
                "train/episode_length": float(np.mean(b.episode_lengths))
                if b.episode_lengths else None,
                "trpo/kl": upd.trpo.kl,
                "trpo/accepted": upd.trpo.accepted,
                "trpo/step_fraction": upd.trpo.step_fraction,
                "trpo/entropy": upd.trpo.entropy,
                "value/loss": upd.value_loss,
                "value/explained_variance": upd.explained_variance,
            }
            if it % cfg.eval_every == 0:
                ev = evaluate(policy, spec, cfg.eval_episodes, seed=1_000_000 + it)
                rec["eval/return_mean"], rec["eval/return_std"] = ev.mean, ev.std
                rec["eval/length_mean"] = float(np.mean(ev.lengths))
                if ev.mean > best:
                    best = ev.mean
                    atomic_torch_save({"policy": policy.state_dict(), "iteration": it,
                                       "steps": sampler.total_steps, "eval": ev.mean},
                                      run_dir / "best.pt")
            logf.write(json.dumps(rec) + "\n")
            logf.flush()
            if it % 5 == 0 or "eval/return_mean" in rec:
                log(
                    f"it {it} steps {sampler.total_steps} ({rec['steps_per_s']:.0f}/s) "
                    f"ret {rec['train/episode_return']} kl {upd.trpo.kl:.4f} "
                    f"ent {upd.trpo.entropy:.2f} ev {upd.explained_variance:.2f}"
                    + (f" EVAL {rec['eval/return_mean']:.1f}" if "eval/return_mean" in rec
                       else "")
                )
            if it % cfg.checkpoint_every == 0:
                save()
    save()
    atomic_torch_save({"policy": policy.state_dict(), "iteration": it,
                       "steps": sampler.total_steps}, run_dir / "final.pt")
    sampler.close()
    return run_dir


def _return_stats(ev) -> dict:
    """Return and episode-length summary of a deterministic-policy evaluation."""
    return {"mean": ev.mean, "std": ev.std, "n_episodes": len(ev.returns),
            "mean_length": float(np.mean(ev.lengths)), "min_length": int(np.min(ev.lengths)),
            "deterministic": True}


def _reference_stats(ev_rand, demos, spec) -> dict:
    """The ``stats.json`` entries shared by trained and scripted experts: the random policy's
    return, the demos' summary, the published references and the creation time."""
    return {
        "random_return": {"mean": ev_rand.mean, "std": ev_rand.std,
                          "n_episodes": len(ev_rand.returns),
                          "policy": "uniform random actions"},
        "demos": {"file": "demos.npz", "n_trajectories": demos.n_trajectories,
                  "mean_return": float(np.mean(demos.returns)),
                  "mean_length": float(np.mean(demos.lengths)), "deterministic": True},
        "published": PUBLISHED.get(spec.env_id, {}),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def export_expert(cfg: ExpertConfig, log=print) -> dict:
    """Choose the better of ``best.pt`` / ``final.pt`` / ``checkpoint.pt`` over
    ``final_episodes`` deterministic episodes and write policy, demos and stats.json."""
    from continuous.demos import Demonstrations, save_demos

    torch.set_num_threads(1)
    spec = env_spec(cfg.env)
    run_dir, out_dir = _paths(cfg)
    candidates = {}
    ck = None
    for name in ("final.pt", "best.pt", "checkpoint.pt"):
        p = run_dir / name
        if p.exists():
            d = torch.load(p, weights_only=False)
            if name == "checkpoint.pt":
                ck = d
                d = {"policy": d["policy"], "iteration": d["iteration"],
                     "steps": d["sampler"]["total_steps"]}
            candidates[name] = d
    if not candidates:
        raise FileNotFoundError(f"no checkpoint in {run_dir}: train first")
    if "final.pt" in candidates:
        candidates.pop("checkpoint.pt", None)
    results = {}
    for name, d in candidates.items():
        pol = make_policy(spec)
        pol.load_state_dict(d["policy"])
        ev = evaluate(pol, spec, cfg.final_episodes, seed=2_000_000)
        results[name] = (ev, pol, d)
        log(f"{name}: it {d['iteration']} steps {d['steps']}: {ev.mean:.1f} +- {ev.std:.1f} "
            f"(len {np.mean(ev.lengths):.0f})")
    chosen = max(results, key=lambda k: results[k][0].mean)
    ev, pol, d = results[chosen]
    ev_sto = evaluate(pol, spec, cfg.final_episodes, seed=2_000_000, deterministic=False)
    ev_rand = evaluate(None, spec, cfg.final_episodes, seed=3_000_000)
    demos = Demonstrations.from_policy(pol, spec, cfg.n_demos, seed=4_000_000)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_torch_save({"state_dict": pol.state_dict(), "env_id": spec.env_id,
                       "hidden": [100, 100], "discrete": spec.discrete},
                      out_dir / "expert_policy.pt")
    save_demos(demos, out_dir / "demos.npz")
    command = "python -m continuous.expert " + " ".join(
        f"--{k.replace('_', '-')} {shlex.quote(str(v))}"
        for k, v in dataclasses.asdict(cfg).items() if k in ("env", "steps", "seed"))
    if (run_dir / "config.json").exists():
        command = json.loads((run_dir / "config.json").read_text()).get("command", command)
    total_steps = ck["sampler"]["total_steps"] if ck is not None else d["steps"]
    stats = {
        "env_id": spec.env_id,
        "scripted": False,
        "how": "TRPO+GAE on the true reward (continuous.expert)",
        "command": command,
        "config": dataclasses.asdict(cfg),
        "seed": cfg.seed,
        "checkpoint": chosen,
        "policy_iteration": d["iteration"],
        "policy_steps": d["steps"],
        "training_steps_total": total_steps,
        "training_finished": (run_dir / "final.pt").exists(),
        "expert_return": _return_stats(ev),
        "expert_return_stochastic": {"mean": ev_sto.mean, "std": ev_sto.std,
                                     "mean_length": float(np.mean(ev_sto.lengths))},
        **_reference_stats(ev_rand, demos, spec),
    }
    atomic_write_json(stats, out_dir / "stats.json")
    log(f"exported {chosen} to {out_dir}: expert {ev.mean:.1f} +- {ev.std:.1f}, "
        f"random {ev_rand.mean:.1f}")
    return stats


class ScriptedMountainCar(torch.nn.Module):
    """Energy pumping for MountainCar: push in the direction of the velocity (action 2 if
    velocity >= 0, else 0). A *scripted* expert (``stats.json`` says so): TRPO was not run on
    this sparse-reward task, where a uniform random policy never reached the goal in 50
    evaluation episodes, so on-policy TRPO would get no learning signal without extra
    exploration. Note gymnasium's v0 has a 200-step limit (the paper used 500)."""

    discrete = True

    def mode(self, obs: torch.Tensor) -> torch.Tensor:
        """Action indices (B,)."""
        return torch.where(obs[:, 1] >= 0, 2, 0)


SCRIPTED = {"MountainCar-v0": ScriptedMountainCar}


def export_scripted(cfg: ExpertConfig, log=print) -> dict:
    """Evaluate the scripted expert of the task and write demos and stats.json (no policy
    weights: ``expert_policy.pt`` names the controller)."""
    from continuous.demos import Demonstrations, save_demos

    spec = env_spec(cfg.env)
    if spec.env_id not in SCRIPTED:
        raise ValueError(f"no scripted expert for {spec.env_id} (have {sorted(SCRIPTED)})")
    _, out_dir = _paths(cfg)
    pol = SCRIPTED[spec.env_id]()
    ev = evaluate(pol, spec, cfg.final_episodes, seed=2_000_000)
    ev_rand = evaluate(None, spec, cfg.final_episodes, seed=3_000_000)
    demos = Demonstrations.from_policy(pol, spec, cfg.n_demos, seed=4_000_000)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_torch_save({"scripted": type(pol).__name__, "env_id": spec.env_id,
                       "discrete": spec.discrete}, out_dir / "expert_policy.pt")
    save_demos(demos, out_dir / "demos.npz")
    stats = {
        "env_id": spec.env_id,
        "scripted": True,
        "how": f"scripted controller continuous.expert.{type(pol).__name__}: "
               + " ".join((type(pol).__doc__ or "").split()),
        "command": f"python -m continuous.expert --env {cfg.env} --scripted",
        "seed": cfg.seed,
        "training_steps_total": 0,
        "training_finished": None,
        "expert_return": _return_stats(ev),
        **_reference_stats(ev_rand, demos, spec),
    }
    atomic_write_json(stats, out_dir / "stats.json")
    log(f"exported scripted expert to {out_dir}: {ev.mean:.1f} +- {ev.std:.1f}, "
        f"random {ev_rand.mean:.1f}")
    return stats


def build_config(argv=None) -> tuple[ExpertConfig, argparse.Namespace]:
    """Parse the command line; per-task defaults fill options not given."""
    p = argparse.ArgumentParser(prog="python -m continuous.expert", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_dataclass_arguments(p, ExpertConfig)
    p.add_argument("--export-only", action="store_true",
                   help="skip training; export from the checkpoints in --run-dir")
    p.add_argument("--no-export", action="store_true", help="train only")
    p.add_argument("--scripted", action="store_true",
                   help="export the task's scripted expert instead of training (MountainCar)")
    args = p.parse_args(argv)
    env_id = resolve_env_id(args.env or ExpertConfig.env)
    over = {k: v for k, v in TASK_DEFAULTS.get(env_id, {}).items() if getattr(args, k) is None}
    return dataclass_from_args(ExpertConfig, args, **over), args


def main(argv=None) -> None:
    cfg, args = build_config(argv)
    if args.scripted:
        export_scripted(cfg)
        return
    if not args.export_only:
        run_dir = train_expert(cfg)
        print(f"training done: {run_dir}")
    if not args.no_export:
        if args.export_only:
            export_expert(cfg)
        else:  # a fresh interpreter, so that a long job exports with the current code
            cmd = [sys.executable, "-m", "continuous.expert", "--export-only"]
            for k, v in dataclasses.asdict(cfg).items():
                if isinstance(v, bool):
                    cmd.append(f"--{'' if v else 'no-'}{k.replace('_', '-')}")
                else:
                    cmd += [f"--{k.replace('_', '-')}", str(v)]
            subprocess.run(cmd, check=True, env=os.environ.copy())


if __name__ == "__main__":
    main()
