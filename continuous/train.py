"""Train WAIL, GAIL or BC from shipped demonstrations: ``python -m continuous.train``.

Example::

    python -m continuous.train --env hopper --algo wail --demos 1 --steps 1000000 --seed 0

One iteration of WAIL (Algorithm 1) / GAIL:

1. sample ``n_envs * steps_per_env`` steps with the policy (true rewards are recorded for
   monitoring only and never used for learning);
2. ``reward_steps`` Adam steps on the reward: WAIL ascends the regularised OT dual
   (Eq. (reg_ot), :func:`continuous.rewards.wail_dual_objective`) on minibatches of
   (policy, expert) state-action pairs; GAIL descends the discriminator's logistic loss;
3. one TRPO step (with GAE and value regression) on the reward
   :math:`\\hat r(s,a) - \\lambda \\log\\pi_{\\theta_\\text{old}}(a\\mid s)` (Eq. (policy_gradient)),
   with absorbing states for terminated episodes (see :mod:`continuous.rewards`).

BC maximises the expert actions' likelihood with Adam and uses no environment steps except
for evaluation.

Run directory ``{out}/{env}__{algo}__d{demos}__s{seed}__{time}/``: ``config.json``,
``metrics.jsonl`` (one JSON object per iteration; keys namespaced ``train/``, ``eval/``,
``trpo/``, ``value/``, ``wail/``, ``gail/``, ``bc/``, ``time/``; documented in docs),
``checkpoint.pt`` (atomic, every ``checkpoint_every`` iterations and on Ctrl-C),
``results.json`` (final evaluation: ``eval_episodes`` deterministic episodes, mean, std and
normalized score (expert = 1, random = 0) against the shipped expert's ``stats.json``).
``--resume RUN_DIR`` continues exactly where the checkpoint stopped (RNG and simulator states
are saved).
"""

from __future__ import annotations

import argparse
import copy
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
    add_dataclass_arguments,
    atomic_torch_save,
    atomic_write_json,
    dataclass_from_args,
    rng_state,
    seed_everything,
    set_rng_state,
)
from continuous.bc import fit_bc
from continuous.demos import load_demos, shipped_demos_path
from continuous.envs import (
    RunningMeanStd,
    discounted_return_std,
    env_spec,
    resolve_env_id,
    short_name,
)
from continuous.networks import ScalarNet, ValueNet, make_policy
from continuous.rewards import (
    FeatureScaler,
    demo_samples,
    expert_diameter,
    gail_discriminator_loss,
    gail_reward,
    policy_rewards,
    reward_inputs,
    rollout_samples,
    wail_dual_objective,
)
from continuous.rollout import Sampler, evaluate
from continuous.trpo import update_policy

ALGOS = ("wail", "gail", "bc")


@dataclass
class TrainConfig:
    """Settings of an imitation run (per-task defaults in ``TASK_DEFAULTS``)."""

    env: str = "hopper"
    """Task: short name (hopper, walker, halfcheetah, reacher, cartpole, acrobot, mountaincar,
    ...) or a gymnasium id."""
    algo: str = "wail"
    """wail | gail | bc."""
    demos: int = 1
    """Number of expert trajectories used (the first N of the demo file)."""
    steps: int = 1_000_000
    """Environment steps of training (WAIL/GAIL); BC uses bc_epochs instead."""
    seed: int = 0
    """Seed of environments, networks and minibatches."""
    out: str = "runs"
    """Parent directory of the run directory."""
    demo_file: str = ""
    """Demonstration .npz (default: the file shipped in continuous/data/{env}/)."""
    n_envs: int = 16
    """Parallel environments (SyncVectorEnv)."""
    steps_per_env: int = 320
    """Steps per environment per iteration (batch = n_envs * steps_per_env; the paper's
    50000 is too large for a 1M-step budget)."""
    gamma: float = 0.99
    """Discount factor (paper's TRPO table: 0.995 for MuJoCo with 2000-step episodes)."""
    lam: float = 0.97
    """GAE lambda (paper's tau)."""
    max_kl: float = 0.02
    """TRPO trust region radius (paper: 0.01; 0.02 learns about twice as fast per step on
    Hopper, measured with the expert training, and still passes the KL check every step)."""
    damping: float = 0.1
    """Fisher damping in conjugate gradient (paper lists 0.01; 0.1 is steadier on small
    batches)."""
    fvp_stride: int = 5
    """Fisher-vector products in conjugate gradient use every k-th sample (as OpenAI
    baselines' TRPO); the KL bound is still checked on the whole batch."""
    vf_lr: float = 1e-3
    """Adam learning rate of the value network."""
    vf_epochs: int = 10
    """Value regression passes per iteration."""
    vf_minibatch: int = 256
    """Value regression minibatch size."""
    log_std_init: float = -0.5
    """Initial log std of the Gaussian policy."""
    entropy_weight: float = 0.0
    """lambda of Eq. (policy_gradient): the reward is r - lambda log pi_old(a|s). Per step, so it
    is the MaxEnt temperature; wail_ref's entropy_weight lambda corresponds to
    lambda / (1 - gamma) here (wail_ref.temperature_for; continuous.learners converts)."""
    scale_rewards: bool = True
    """Divide learned rewards by the running std of the discounted return (positive scaling:
    the optimal policy is unchanged)."""
    epsilon: float = 0.01
    """OT regularisation epsilon (paper's WAIL table: 0.01 for Hopper/Walker/CartPole)."""
    regularization: str = "l2"
    """Omega: l2 (paper) or entropic."""
    reward_lr: float = 3e-4
    """Adam learning rate of the reward / discriminator (paper: 0.01, too large for Adam on
    our batch sizes)."""
    reward_steps: int = 5
    """Reward (or discriminator) Adam steps per iteration (K)."""
    reward_minibatch: int = 512
    """Policy and expert samples per reward minibatch (the cost matrix is this squared)."""
    standardize: bool = True
    """Standardise [s, a] by the expert's mean and std before the ground cost and the reward
    net."""
    absorbing: bool = True
    """Absorbing states for terminated episodes (DAC), so the reward's constant cannot pay the
    agent to survive or to fall; see continuous.rewards."""
    absorbing_cost: float = -1.0
    """Ground cost between a real and the absorbing state-action (<0: the expert features'
    diameter)."""
    bc_epochs: int = 2000
    """BC: passes over the demonstrations (2000, as the imitation library's Hopper BC)."""
    bc_lr: float = 1e-3
    """BC: Adam learning rate."""
    bc_minibatch: int = 256
    """BC: minibatch size."""
    bc_init_epochs: int = 200
    """WAIL/GAIL: BC pre-training epochs of the initial policy weights theta^(0), an input of
    Algorithm 1 (0 = random initialisation as in the paper's experiments). On Hopper with one
    demonstration it more than doubles the return reached after 300k steps."""
    eval_episodes: int = 50
    """Episodes of the final evaluation (deterministic policy)."""
    monitor_episodes: int = 0
    """If > 0, also evaluate this many deterministic episodes every monitor_every iterations."""
    monitor_every: int = 10
    """Iterations between monitoring evaluations."""
    checkpoint_every: int = 5
    """Iterations between checkpoints."""
    progress: bool = True
    """Show a tqdm progress bar."""


#: Per-task overrides of the defaults (applied unless given on the command line).
TASK_DEFAULTS: dict[str, dict] = {
    # classic control: the paper's max KL 0.01 and random initial policy (measured: CartPole
    # WAIL reaches 500 in ~100k steps this way; with BC init + max KL 0.02 it was slower)
    "CartPole-v1": dict(n_envs=8, steps_per_env=128, steps=200_000, bc_epochs=200, max_kl=0.01,
                        bc_init_epochs=0),
    "Acrobot-v1": dict(n_envs=8, steps_per_env=128, steps=300_000, epsilon=0.001, max_kl=0.01,
                       bc_init_epochs=0),
    "MountainCar-v0": dict(n_envs=8, steps_per_env=128, steps=500_000, epsilon=0.001,
                           max_kl=0.01, bc_init_epochs=0),
    "HalfCheetah-v5": dict(epsilon=0.001),
    "Reacher-v5": dict(epsilon=0.001),
    # a finite MDP (continuous.finite_env): the MDP's discount, the tabular one-hot metric
    # (no standardisation), random initial policy
    "wail_ref/FiniteGarnet-v0": dict(gamma=0.9, standardize=False, bc_init_epochs=0, n_envs=8,
                                     steps_per_env=128, steps=200_000, max_kl=0.01,
                                     reward_minibatch=256, entropy_weight=0.1),
}


def expert_reference(env: str) -> dict | None:
    """Expert and random returns from the shipped ``stats.json`` (``None`` if not shipped)."""
    p = shipped_demos_path(env).parent / "stats.json"
    if not p.exists():
        return None
    s = json.loads(p.read_text())
    return {"expert": s["expert_return"]["mean"], "random": s["random_return"]["mean"],
            "expert_training_finished": s.get("training_finished"), "stats_file": str(p)}


def normalized_score(ret: float, ref: dict | None) -> float | None:
    """(ret - random) / (expert - random) (paper Sec. 5: expert = 1, random = 0)."""
    if ref is None or ref["expert"] == ref["random"]:
        return None
    return (ret - ref["random"]) / (ref["expert"] - ref["random"])


class Trainer:
    """State of one run; :meth:`run` executes it (see module docstring)."""

    def __init__(self, cfg: TrainConfig, run_dir: Path | None, demos=None, reward_fn=None):
        """``demos``: in-memory :class:`~continuous.demos.Demonstrations` instead of the file;
        ``reward_fn``: a fixed reward ``(features, absorbing) -> (B,) array`` for the policy
        step instead of the learned one (the reward steps still run, unused). Both are hooks
        of :mod:`continuous.learners`; the CLI passes neither."""
        if cfg.algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, got {cfg.algo!r}")
        if cfg.regularization not in ("l2", "entropic"):
            raise ValueError(f"regularization must be 'l2' or 'entropic', got {cfg.regularization!r}")
        for name in ("demos", "n_envs", "steps_per_env", "reward_steps", "reward_minibatch",
                     "vf_minibatch", "bc_minibatch", "eval_episodes", "checkpoint_every",
                     "fvp_stride", "monitor_every"):
            if getattr(cfg, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(cfg, name)}")
        for name in ("steps", "vf_epochs", "bc_epochs", "bc_init_epochs", "monitor_episodes",
                     "entropy_weight"):
            if getattr(cfg, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(cfg, name)}")
        for name in ("epsilon", "reward_lr", "vf_lr", "bc_lr", "max_kl"):
            if not getattr(cfg, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(cfg, name)}")
        if not (0 < cfg.gamma < 1 and 0 <= cfg.lam <= 1):
            raise ValueError(f"need 0 < gamma < 1 and 0 <= lam <= 1, got {cfg.gamma}, {cfg.lam}")
        self.cfg, self.run_dir = cfg, run_dir
        torch.set_num_threads(1)
        self.spec = env_spec(cfg.env)
        demo_file = Path(cfg.demo_file) if cfg.demo_file else shipped_demos_path(cfg.env)
        if demos is not None:
            demos.check_spec(self.spec)
            demo_file = None
        elif not demo_file.exists():
            raise FileNotFoundError(
                f"no demonstrations for {self.spec.env_id} at {demo_file}: train and export an "
                f"expert first with `python -m continuous.expert --env {cfg.env}` or pass "
                "--demo-file"
            )
        self.demos = (demos.first(cfg.demos) if demos is not None
                      else load_demos(demo_file, self.spec, cfg.demos))
        self.fixed_reward = reward_fn
        self.demo_file = demo_file
        seed_everything(cfg.seed)
        self.policy = make_policy(self.spec, log_std_init=cfg.log_std_init)
        self.value = ValueNet(self.spec.obs_dim)
        self.vopt = torch.optim.Adam(self.value.parameters(), lr=cfg.vf_lr)
        d_feat = self.spec.obs_dim + self.spec.act_dim
        self.reward_net = ScalarNet(d_feat + 1)
        self.ropt = torch.optim.Adam(self.reward_net.parameters(), lr=cfg.reward_lr)
        self.expert = demo_samples(self.demos, self.spec, cfg.absorbing)
        self.scaler = (FeatureScaler.from_samples(self.expert) if cfg.standardize
                       else FeatureScaler.identity(d_feat))
        self.absorbing_cost = (cfg.absorbing_cost if cfg.absorbing_cost >= 0
                               else expert_diameter(self.expert, self.scaler))
        self.obs_rms = RunningMeanStd(self.spec.obs_dim)
        self.ret_rms = RunningMeanStd(1)
        self.ret_acc = np.zeros(cfg.n_envs)
        self.iteration = 0
        self.bc_epochs_done = 0
        self.recent_returns: list[float] = []
        self.sampler = Sampler(self.spec, cfg.n_envs, cfg.seed) if cfg.algo != "bc" else None
        self.bc_opt = torch.optim.Adam(self.policy.parameters(), lr=cfg.bc_lr)
        if cfg.algo == "bc" or cfg.bc_init_epochs > 0:
            # BC sees only expert states: normalise by their statistics
            self.obs_rms.update(self.demos.observations)
            self.policy.normalizer.set_stats(self.obs_rms.mean, self.obs_rms.var,
                                             self.obs_rms.count)
        self.wall_time = 0.0

    # ---------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict:
        """Everything needed to continue exactly."""
        return copy.deepcopy({
            "policy": self.policy.state_dict(),
            "value": self.value.state_dict(),
            "value_optimizer": self.vopt.state_dict(),
            "reward_net": self.reward_net.state_dict(),
            "reward_optimizer": self.ropt.state_dict(),
            "bc_optimizer": self.bc_opt.state_dict(),
            "sampler": self.sampler.state_dict() if self.sampler else None,
            "obs_rms": dict(self.obs_rms.__dict__),
            "ret_rms": dict(self.ret_rms.__dict__),
            "ret_acc": self.ret_acc,
            "iteration": self.iteration,
            "bc_epochs_done": self.bc_epochs_done,
            "recent_returns": list(self.recent_returns),
            "wall_time": self.wall_time,
            "rng": rng_state(),
            "config": dataclasses.asdict(self.cfg),
        })

    def load_state_dict(self, st: dict) -> None:
        """Restore :meth:`state_dict`."""
        self.policy.load_state_dict(st["policy"])
        self.value.load_state_dict(st["value"])
        self.vopt.load_state_dict(st["value_optimizer"])
        self.reward_net.load_state_dict(st["reward_net"])
        self.ropt.load_state_dict(st["reward_optimizer"])
        self.bc_opt.load_state_dict(st["bc_optimizer"])
        if self.sampler is not None:
            self.sampler.load_state_dict(st["sampler"])
        self.obs_rms.__dict__.update(st["obs_rms"])
        self.ret_rms.__dict__.update(st["ret_rms"])
        self.ret_acc = np.array(st["ret_acc"])
        self.iteration = st["iteration"]
        self.bc_epochs_done = st["bc_epochs_done"]
        self.recent_returns = list(st["recent_returns"])
        self.wall_time = st["wall_time"]
        set_rng_state(st["rng"])

    def save(self, snapshot: dict | None = None) -> None:
        """Write ``checkpoint.pt`` atomically (``snapshot``: a previously taken state)."""
        atomic_torch_save(snapshot if snapshot is not None else self.state_dict(),
                          self.run_dir / "checkpoint.pt")

    # ---------------------------------------------------------------- one iteration
    @property
    def steps_done(self) -> int:
        """Environment steps used for training so far."""
        return self.sampler.total_steps if self.sampler else 0

    def _reward_fn(self):
        if self.fixed_reward is not None:
            return self.fixed_reward
        net, scaler, algo = self.reward_net, self.scaler, self.cfg.algo

        def fn(feat, absorbing):
            out = net(reward_inputs(feat, absorbing, scaler))
            return (out if algo == "wail" else gail_reward(out)).numpy()

        return fn

    def adversarial_iteration(self) -> dict:
        """Sample, update the reward, take a TRPO step; returns the iteration's metrics."""
        cfg, spec = self.cfg, self.spec
        batch = self.sampler.collect(self.policy, cfg.steps_per_env)
        m: dict = {}
        source = rollout_samples(batch, spec, cfg.absorbing)
        for _ in range(cfg.reward_steps):
            xs = source.sample(cfg.reward_minibatch)
            ys = self.expert.sample(cfg.reward_minibatch)
            if cfg.algo == "wail":
                obj = wail_dual_objective(self.reward_net, xs, ys, self.scaler, cfg.epsilon,
                                          cfg.regularization, self.absorbing_cost)
                loss = -obj
            else:
                loss = gail_discriminator_loss(self.reward_net, xs, ys, self.scaler)
            self.ropt.zero_grad()
            loss.backward()
            self.ropt.step()
        with torch.no_grad():
            r_s = self.reward_net(reward_inputs(xs.features, xs.absorbing, self.scaler))
            r_t = self.reward_net(reward_inputs(ys.features, ys.absorbing, self.scaler))
            if cfg.algo == "wail":
                m["wail/dual_objective"] = float(-loss)
                m["wail/potential_gap"] = float(r_t.mean() - r_s.mean())
            else:
                m["gail/disc_loss"] = float(loss)
                m["gail/policy_acc"] = float((r_s > 0).float().mean())
                m["gail/expert_acc"] = float((r_t < 0).float().mean())
        rewards, terminal_values = policy_rewards(self._reward_fn(), batch, spec, cfg.gamma,
                                                  cfg.absorbing)
        m["reward/mean"] = float(rewards.mean())
        m["reward/absorbing_value"] = float(terminal_values.flat[0]) if cfg.absorbing else 0.0
        if cfg.entropy_weight > 0:
            with torch.no_grad():
                o = torch.as_tensor(batch.obs.reshape(-1, spec.obs_dim), dtype=torch.float32)
                a = torch.as_tensor(batch.actions.reshape(o.shape[0], *batch.actions.shape[2:]))
                logp = self.policy.log_prob(o, a.long() if spec.discrete else a.float())
            rewards = rewards - cfg.entropy_weight * logp.numpy().reshape(rewards.shape)
        if cfg.scale_rewards:
            k = 1.0 / discounted_return_std(rewards, batch.dones, self.ret_acc, self.ret_rms,
                                            cfg.gamma)
            rewards, terminal_values = rewards * k, terminal_values * k
        upd = update_policy(
            self.policy, self.value, self.vopt, batch.obs, batch.actions, batch.next_obs,
            rewards, batch.terminated, batch.dones, terminal_values, cfg.gamma, cfg.lam,
            cfg.max_kl, cfg.damping, cfg.vf_epochs, cfg.vf_minibatch, fvp_stride=cfg.fvp_stride,
        )
        self.obs_rms.update(batch.obs.reshape(-1, spec.obs_dim))
        self.policy.normalizer.set_stats(self.obs_rms.mean, self.obs_rms.var, self.obs_rms.count)
        self.recent_returns = (self.recent_returns + list(batch.episode_returns))[-20:]
        m.update({
            "train/episode_return": float(np.mean(self.recent_returns))
            if self.recent_returns else None,
            "train/episode_length": float(np.mean(batch.episode_lengths))
            if batch.episode_lengths else None,
            "train/episodes": len(batch.episode_returns),
            "trpo/kl": upd.trpo.kl,
            "trpo/accepted": upd.trpo.accepted,
            "trpo/step_fraction": upd.trpo.step_fraction,
            "trpo/entropy": upd.trpo.entropy,
            "value/loss": upd.value_loss,
            "value/explained_variance": upd.explained_variance,
        })
        return m

    def bc_iteration(self, epochs: int) -> dict:
        """``epochs`` epochs of behaviour cloning."""
        losses = fit_bc(self.policy, self.bc_opt, self.demos.observations, self.demos.actions,
                        epochs, self.cfg.bc_minibatch)
        self.bc_epochs_done += epochs
        return {"bc/loss": losses[-1], "bc/epochs": self.bc_epochs_done}

    # ---------------------------------------------------------------- the loop
    def run(self) -> dict:
        """Train until the budget is spent, then evaluate and write ``results.json``."""
        cfg = self.cfg
        metrics_path = self.run_dir / "metrics.jsonl"
        _truncate_metrics(metrics_path, self.iteration)
        is_bc = cfg.algo == "bc"
        bc_chunk = max(1, cfg.bc_epochs // 20)
        if not is_bc and cfg.bc_init_epochs > 0 and self.iteration == 0:
            self.bc_iteration(cfg.bc_init_epochs)
        batch = cfg.n_envs * cfg.steps_per_env
        total = cfg.bc_epochs if is_bc else -(-cfg.steps // batch) * batch  # whole iterations
        bar = None
        if cfg.progress:
            from tqdm import tqdm

            bar = tqdm(total=total, initial=self.bc_epochs_done if is_bc else self.steps_done,
                       unit="epoch" if is_bc else "step", dynamic_ncols=True,
                       desc=f"{short_name(self.spec.env_id)} {cfg.algo}")
        snapshot = self.state_dict()
        interrupted = False
        try:
            with open(metrics_path, "a") as mf:
                while (self.bc_epochs_done < cfg.bc_epochs) if is_bc else (
                        self.steps_done < cfg.steps):
                    t0 = time.time()
                    s0 = self.steps_done
                    if is_bc:
                        m = self.bc_iteration(min(bc_chunk, cfg.bc_epochs - self.bc_epochs_done))
                    else:
                        m = self.adversarial_iteration()
                    self.iteration += 1
                    dt = time.time() - t0
                    self.wall_time += dt
                    if cfg.monitor_episodes > 0 and (
                            self.iteration % cfg.monitor_every == 0 or is_bc):
                        ev = evaluate(self.policy, self.spec, cfg.monitor_episodes,
                                      seed=10_000 + self.iteration)
                        m["eval/return_mean"] = ev.mean
                    rec = {"iteration": self.iteration, "steps": self.steps_done, **m,
                           "time/iteration_s": dt,
                           "time/steps_per_s": (self.steps_done - s0) / dt if dt > 0 else None,
                           "time/wall_s": self.wall_time}
                    mf.write(json.dumps(rec) + "\n")
                    mf.flush()
                    snapshot = self.state_dict()
                    if self.iteration % cfg.checkpoint_every == 0:
                        self.save(snapshot)
                    if bar is not None:
                        bar.update((m["bc/epochs"] - bar.n) if is_bc else (self.steps_done - s0))
                        post = {}
                        if rec.get("time/steps_per_s"):
                            post["sps"] = f"{rec['time/steps_per_s']:.0f}"
                        if m.get("train/episode_return") is not None:
                            post["ret"] = f"{m['train/episode_return']:.1f}"
                        if "wail/dual_objective" in m:
                            post["W"] = f"{m['wail/dual_objective']:.3f}"
                        if "gail/disc_loss" in m:
                            post["D"] = f"{m['gail/disc_loss']:.3f}"
                        if "bc/loss" in m:
                            post["nll"] = f"{m['bc/loss']:.3f}"
                        if "eval/return_mean" in m:
                            post["eval"] = f"{m['eval/return_mean']:.1f}"
                        bar.set_postfix(post)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if bar is not None:
                bar.close()
        self.save(snapshot)
        if interrupted:
            print(f"\ninterrupted: checkpoint saved at iteration {snapshot['iteration']}; "
                  f"continue with\n  python -m continuous.train --resume {self.run_dir}",
                  file=sys.stderr)
            raise SystemExit(130)
        return self.finish()

    def finish(self) -> dict:
        """Final evaluation, learned reward saved, ``results.json`` written."""
        cfg = self.cfg
        ev = evaluate(self.policy, self.spec, cfg.eval_episodes, seed=5_000_000 + cfg.seed)
        ref = expert_reference(cfg.env)
        results = {
            "env_id": self.spec.env_id,
            "algo": cfg.algo,
            "demos": cfg.demos,
            "seed": cfg.seed,
            "steps": self.steps_done,
            "iterations": self.iteration,
            "wall_time_s": self.wall_time,
            "eval_return_mean": ev.mean,
            "eval_return_std": ev.std,
            "eval_episodes": len(ev.returns),
            "eval_length_mean": float(np.mean(ev.lengths)),
            "normalized_score": normalized_score(ev.mean, ref),
            "reference": ref,
            "demo_file": str(self.demo_file),
            "demo_return_mean": float(np.mean(self.demos.returns)),
        }
        if ref is None:
            results["note"] = "no shipped stats.json: normalized score unavailable"
        atomic_torch_save({"policy": self.policy.state_dict(),
                           "reward_net": self.reward_net.state_dict(),
                           "scaler": {"mean": self.scaler.mean, "std": self.scaler.std},
                           "env_id": self.spec.env_id, "algo": cfg.algo},
                          self.run_dir / "final_model.pt")
        atomic_write_json(results, self.run_dir / "results.json")
        if self.sampler is not None:
            self.sampler.close()
        return results


def _truncate_metrics(path: Path, iteration: int) -> None:
    """Drop metric lines written after the checkpoint we resume from."""
    if not path.exists():
        return
    keep = [ln for ln in path.read_text().splitlines()
            if ln.strip() and json.loads(ln)["iteration"] <= iteration]
    path.write_text("".join(ln + "\n" for ln in keep))


def make_run_dir(cfg: TrainConfig) -> Path:
    """``{out}/{env}__{algo}__d{demos}__s{seed}__{time}`` (created)."""
    name = short_name(resolve_env_id(cfg.env))
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path(cfg.out) / f"{name}__{cfg.algo}__d{cfg.demos}__s{cfg.seed}__{stamp}"
    d, k = base, 1
    while d.exists():
        d = Path(f"{base}_{k}")
        k += 1
    d.mkdir(parents=True)
    return d


def train(cfg: TrainConfig, run_dir: Path | None = None) -> dict:
    """Create a run directory (unless given), train, evaluate; returns ``results.json``."""
    created = run_dir is None
    run_dir = run_dir or make_run_dir(cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    try:
        trainer = Trainer(cfg, run_dir)
    except Exception:
        if created and not any(run_dir.iterdir()):
            run_dir.rmdir()  # leave no empty run directory behind a bad configuration
        raise
    atomic_write_json({"config": dataclasses.asdict(cfg), "env_id": trainer.spec.env_id,
                       "command": "python -m continuous.train " + shlex.join(sys.argv[1:]),
                       "absorbing_cost": trainer.absorbing_cost},
                      run_dir / "config.json")
    return trainer.run()


def resume(run_dir: str | Path, **overrides) -> dict:
    """Continue the run in ``run_dir`` from its checkpoint (``overrides``: e.g. ``steps``)."""
    run_dir = Path(run_dir)
    ck_path = run_dir / "checkpoint.pt"
    if not ck_path.exists():
        raise FileNotFoundError(f"no checkpoint.pt in {run_dir}")
    st = torch.load(ck_path, weights_only=False)
    cfg = TrainConfig(**(st["config"] | overrides))
    trainer = Trainer(cfg, run_dir)
    trainer.load_state_dict(st)
    return trainer.run()


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m continuous.train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_dataclass_arguments(p, TrainConfig)
    p.add_argument("--resume", metavar="RUN_DIR", default=None,
                   help="continue the run in RUN_DIR from its checkpoint (other options but "
                        "--steps / --progress are taken from the checkpoint)")
    args = p.parse_args(argv)
    try:
        if args.resume:
            over = {k: getattr(args, k) for k in ("steps", "progress", "bc_epochs")
                    if getattr(args, k) is not None}
            res = resume(args.resume, **over)
        else:
            env_id = resolve_env_id(args.env or TrainConfig.env)
            over = {k: v for k, v in TASK_DEFAULTS.get(env_id, {}).items()
                    if getattr(args, k) is None}
            cfg = dataclass_from_args(TrainConfig, args, **over)
            if cfg.algo not in ALGOS:
                p.error(f"--algo must be one of {ALGOS}")
            res = train(cfg)
    except (FileNotFoundError, ValueError) as e:
        p.exit(2, f"error: {e}\n")
    ns = res["normalized_score"]
    print(f"{res['env_id']} {res['algo']} d{res['demos']} s{res['seed']}: "
          f"return {res['eval_return_mean']:.1f} +- {res['eval_return_std']:.1f} over "
          f"{res['eval_episodes']} episodes"
          + (f", normalized {ns:.3f}" if ns is not None else " (no expert reference)"))


if __name__ == "__main__":
    main()
