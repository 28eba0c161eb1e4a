"""TRPO + GAE experts on the true reward: their configuration, training and export.

:func:`train_expert` runs (or resumes, from ``run_dir``: default ``scratch/experts/{env}``)
TRPO on the true reward (:func:`continuous.rl.trpo.update_policy`); :func:`export_expert`
writes into ``out_dir`` (default ``{run_dir}/export``):

* ``expert_policy.pt``: ``{"state_dict", "env_id", "hidden", "discrete"}`` of the chosen
  policy (the observation-normalisation statistics are buffers inside the state_dict);
* ``demos.npz``: ``n_demos`` trajectories of the expert, in the format of
  :mod:`continuous.demos.files`, with ``demo_actions="mean"`` (default: the deterministic
  expert's mean / arg-max action) or ``"sampled"`` (actions drawn from the expert's Gaussian /
  categorical policy, as the paper samples demonstrations from the expert policy); with
  ``replace_shipped``, a file over 8 MB is written as ``demos.replay.npz`` (reset seeds +
  actions, :mod:`continuous.demos.replay`; the full file goes to ``{run_dir}/demos_full.npz``);
* ``stats.json``: how it was made (command, seed, steps, iterations, config, demo actions)
  and the expert's and a uniform-random policy's returns over 50 episodes beside the
  published references (:mod:`continuous.experts.export`).

Only ``replace_shipped`` writes into the package's shipped data ``continuous/data/{env}/``.
:class:`ExpertConfig` is also the configuration of the scripted experts
(:mod:`continuous.experts.scripted`). The command line is ``python -m continuous.expert``
(:mod:`continuous.expert`).

Expert training differs from the paper's TRPO table where our budget requires it (batch
8192 instead of 50000 steps, max KL 0.02, gamma 0.99 and 1000-step episodes of the v5 tasks);
rewards are scaled by a running standard deviation of the discounted return, which leaves the
optimal policy unchanged and makes the value regression well conditioned.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from continuous._io import (
    atomic_torch_save,
    atomic_write_json,
    check_fields,
    check_seed,
    package_relative,
    prepare_dir,
    read_json,
    read_torch,
    rng_state,
    seed_everything,
    set_rng_state,
)
from continuous.demos.files import save_export_demos
from continuous.envs import (
    RunningMeanStd,
    discounted_return_std,
    env_spec,
    fill_task_defaults,
    resolve_env_id,
    short_name,
)
from continuous.experts.export import (
    choose_policy,
    export_candidates,
    policy_references,
    read_checkpoints,
    reference_stats,
    require_run_dir,
    return_stats,
)
from continuous.networks import ValueNet, make_policy
from continuous.rl.rollout import Sampler, evaluate
from continuous.rl.trpo import update_policy

DATA_DIR = Path(__file__).resolve().parents[1] / "data"


@dataclass
class ExpertConfig:
    """Settings of expert training.

    Fields whose default is ``None`` are task-dependent: on construction each one not given is
    set to ``TASK_DEFAULTS[env_id][name]``, else ``BASE_DEFAULTS[name]`` (the CLI does the
    same). :func:`check_expert_config` validates a config.
    """

    env: str = "hopper"
    """Task: short name (hopper, walker, halfcheetah, reacher, cartpole, ...) or gymnasium id."""
    steps: int | None = None
    """Total environment steps of TRPO training. Task-dependent."""
    seed: int = 0
    """Seed of environments, networks and sampling."""
    n_envs: int | None = None
    """Parallel environments in the SyncVectorEnv. Task-dependent."""
    steps_per_env: int | None = None
    """Steps per environment per iteration (batch = n_envs * steps_per_env). Task-dependent."""
    gamma: float = 0.99
    """Discount factor."""
    lam: float | None = None
    """GAE lambda (the paper's tau). Task-dependent."""
    max_kl: float | None = None
    """TRPO trust region radius. Task-dependent."""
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
    scale_rewards: bool | None = None
    """Divide rewards by the running std of the discounted return (VecNormalize-style).
    Task-dependent."""
    eval_every: int | None = None
    """Evaluate the deterministic policy every this many iterations (keeps the best).
    Task-dependent."""
    eval_episodes: int = 10
    """Episodes per periodic evaluation."""
    checkpoint_every: int = 5
    """Save a checkpoint every this many iterations."""
    n_demos: int | None = None
    """Demonstration trajectories to export. Task-dependent."""
    demo_actions: str = "mean"
    """Actions of the exported demonstrations: mean (the deterministic expert's mean / arg-max
    action) or sampled (drawn from the expert's policy distribution, as the paper samples
    demonstrations from the expert policy)."""
    final_episodes: int = 50
    """Episodes of the final expert and random-policy evaluations."""
    run_dir: str = ""
    """Checkpoint directory (default: scratch/experts/{env} under the working directory);
    training resumes from it."""
    out_dir: str = ""
    """Export directory (default: {run_dir}/export)."""
    replace_shipped: bool = False
    """Export into the package's shipped data continuous/data/{env}/, replacing the shipped
    expert (not with --out-dir)."""

    def __post_init__(self):
        fill_task_defaults(self, BASE_DEFAULTS, TASK_DEFAULTS)


#: Values of the task-dependent ``ExpertConfig`` fields (``None`` there) for tasks that
#: ``TASK_DEFAULTS`` does not override.
BASE_DEFAULTS: dict = dict(steps=10_000_000, n_envs=16, steps_per_env=512, lam=0.97,
                           max_kl=0.02, scale_rewards=True, eval_every=20, n_demos=25)

#: Per-task values of task-dependent ``ExpertConfig`` fields (used where not given).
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


def check_expert_config(cfg: ExpertConfig) -> None:
    """Raise ``ValueError`` naming the field of ``cfg`` that is wrong: a type, NaN / inf, the
    env, the seed (``0 <= seed <= 2**32 - 1``), a count below 1, a rate or discount out of
    range, ``demo_actions``, or ``replace_shipped`` together with ``out_dir``."""
    if not isinstance(cfg, ExpertConfig):
        raise TypeError(f"cfg must be an ExpertConfig, got {type(cfg).__name__}")
    check_fields(cfg)
    resolve_env_id(cfg.env)
    check_seed(cfg.seed)
    for name in ("steps", "n_envs", "steps_per_env", "vf_minibatch", "eval_every",
                 "eval_episodes", "checkpoint_every", "n_demos", "final_episodes"):
        if getattr(cfg, name) < 1:
            raise ValueError(f"{name} must be >= 1, got {getattr(cfg, name)}")
    if cfg.vf_epochs < 0 or cfg.damping < 0:
        raise ValueError(f"vf_epochs and damping must be >= 0, got {cfg.vf_epochs}, {cfg.damping}")
    for name in ("max_kl", "vf_lr"):
        if not getattr(cfg, name) > 0:
            raise ValueError(f"{name} must be > 0, got {getattr(cfg, name)}")
    if not (0 < cfg.gamma < 1 and 0 <= cfg.lam <= 1):
        raise ValueError(f"need 0 < gamma < 1 and 0 <= lam <= 1, got {cfg.gamma}, {cfg.lam}")
    if cfg.demo_actions not in ("mean", "sampled"):
        raise ValueError(f"demo_actions must be 'mean' or 'sampled', got {cfg.demo_actions!r}")
    if cfg.replace_shipped and cfg.out_dir:
        raise ValueError("replace_shipped writes into the shipped data directory: do not also "
                         f"give out_dir ({cfg.out_dir!r})")


def _paths(cfg: ExpertConfig) -> tuple[Path, Path]:
    """(run directory, export directory) of ``cfg`` (defaults in :class:`ExpertConfig`)."""
    name = short_name(resolve_env_id(cfg.env))
    run_dir = Path(cfg.run_dir) if cfg.run_dir else Path("scratch") / "experts" / name
    if cfg.out_dir:
        out_dir = Path(cfg.out_dir)
    else:
        out_dir = DATA_DIR / name if cfg.replace_shipped else run_dir / "export"
    return run_dir, out_dir


def _load(path: Path) -> dict:
    """``torch.load`` of a file of the run directory; ``ValueError`` naming it if empty,
    truncated or unreadable (:func:`continuous._io.read_torch`) or not an expert checkpoint."""
    d = read_torch(path, "run_dir")
    if isinstance(d, dict) and d.get("learner", "trpo") != "trpo":
        raise ValueError(f"{path} belongs to a {d['learner'].upper()} expert run: pass "
                         f"--learner {d['learner']} or another --run-dir")
    if not isinstance(d, dict) or "policy" not in d:
        raise ValueError(f"{path} is not a checkpoint of continuous.expert")
    return d


def _check_run_env(run_dir: Path, spec) -> None:
    """Refuse a run directory whose ``config.json`` / checkpoint belongs to another env."""
    env_id = None
    cfg_path, ck_path = run_dir / "config.json", run_dir / "checkpoint.pt"
    if cfg_path.is_file():
        stored = read_json(cfg_path, "run_dir")  # names the file: empty, torn, not JSON
        env_id, learner = stored.get("env_id"), stored.get("learner", "trpo")
        if learner != "trpo":
            raise ValueError(f"run_dir: {run_dir} holds a {learner.upper()} expert run: pass "
                             f"--learner {learner} or another --run-dir")
    elif ck_path.is_file():
        env_id = resolve_env_id(_load(ck_path).get("config", {}).get("env", spec.env_id))
    if env_id is not None and env_id != spec.env_id:
        raise ValueError(f"run_dir: {run_dir} holds an expert run on {env_id}, not "
                         f"{spec.env_id}: pass another --run-dir")


def train_expert(cfg: ExpertConfig, log=print) -> Path:
    """Run (or resume) TRPO on the true reward; returns the run directory."""
    check_expert_config(cfg)
    torch.set_num_threads(1)
    spec = env_spec(cfg.env)
    run_dir, _ = _paths(cfg)
    prepare_dir(run_dir, "run_dir")
    _check_run_env(run_dir, spec)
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
        ck = _load(ckpt_path)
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
    atomic_write_json(dataclasses.asdict(cfg) | {"env_id": spec.env_id, "learner": "trpo",
                                                 "command": command},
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
                policy, value, vopt, b, rew, 0.0, gamma=cfg.gamma, lam=cfg.lam,
                max_kl=cfg.max_kl, damping=cfg.damping, vf_epochs=cfg.vf_epochs,
                vf_minibatch=cfg.vf_minibatch,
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


def export_expert(cfg: ExpertConfig, log=print) -> dict:
    """Choose the better of ``best.pt`` / ``final.pt`` / ``checkpoint.pt`` over
    ``final_episodes`` deterministic episodes and write policy, demos and stats.json."""
    check_expert_config(cfg)
    torch.set_num_threads(1)
    spec = env_spec(cfg.env)
    run_dir, out_dir = _paths(cfg)
    train_command = f"python -m continuous.expert --env {cfg.env} --run-dir {run_dir}"
    require_run_dir(run_dir, train_command)
    _check_run_env(run_dir, spec)
    files = read_checkpoints(run_dir, _load, train_command)
    ck = files.get("checkpoint.pt")
    candidates = export_candidates(files, lambda c: {"policy": c["policy"],
                                                     "iteration": c["iteration"],
                                                     "steps": c["sampler"]["total_steps"]})
    chosen, ev, pol, d = choose_policy(
        candidates, lambda _: make_policy(spec), spec, cfg.final_episodes, run_dir, log,
        lambda d: f"it {d['iteration']} steps {d['steps']}")
    ev_sto, ev_rand, demos = policy_references(pol, spec, cfg.final_episodes, cfg.n_demos,
                                               cfg.demo_actions)
    prepare_dir(out_dir, "out_dir")
    atomic_torch_save({"state_dict": pol.state_dict(), "env_id": spec.env_id,
                       "hidden": [100, 100], "discrete": spec.discrete},
                      out_dir / "expert_policy.pt")
    demo_file = save_export_demos(demos, out_dir, cfg.replace_shipped,
                                  keep_full=run_dir / "demos_full.npz")
    command = "python -m continuous.expert " + " ".join(
        f"--{k.replace('_', '-')} {shlex.quote(str(v))}"
        for k, v in dataclasses.asdict(cfg).items() if k in ("env", "steps", "seed"))
    if (run_dir / "config.json").exists():
        command = read_json(run_dir / "config.json", "run_dir").get("command", command)
    total_steps = ck["sampler"]["total_steps"] if ck is not None else d["steps"]
    final = candidates.get("final.pt")
    if final is None and (run_dir / "final.pt").exists():
        final = _load(run_dir / "final.pt")
    stats = {
        "env_id": spec.env_id,
        "scripted": False,
        "how": "TRPO+GAE on the true reward (continuous.expert)",
        "learner": "TRPO",
        "command": command,
        # run_dir / out_dir relative to the checkout when inside it: no machine paths in stats
        "config": {**dataclasses.asdict(cfg),
                   **{k: package_relative(v) for k in ("run_dir", "out_dir")
                      if (v := getattr(cfg, k))}},
        "seed": cfg.seed,
        "checkpoint": chosen,
        "policy_iteration": d["iteration"],
        "policy_steps": d["steps"],
        "training_steps_total": total_steps,
        # finished = the training loop ended having reached the configured budget
        "training_finished": final is not None and final["steps"] >= cfg.steps,
        "expert_return": return_stats(ev),
        "expert_return_stochastic": {"mean": ev_sto.mean, "std": ev_sto.std,
                                     "mean_length": float(np.mean(ev_sto.lengths))},
        **reference_stats(ev_rand, demos, spec, cfg.demo_actions, demo_file),
    }
    atomic_write_json(stats, out_dir / "stats.json")
    log(f"exported {chosen} to {out_dir}: expert {ev.mean:.1f} +- {ev.std:.1f}, "
        f"random {ev_rand.mean:.1f}")
    return stats
