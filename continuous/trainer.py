"""The training loop of ``python -m continuous.train``: :class:`Trainer` (one run: sampling, the
reward step of its algorithm, the TRPO policy step, metrics, checkpoints, stop signals), its
callbacks (:class:`TrainerCallback`) and the stop-signal handling (the run directory's files:
:mod:`continuous.runs`).

:class:`Trainer` holds what every algorithm shares; each algorithm is a subclass that overrides
its reward step: :class:`WAILTrainer` (dual ascent on Eq. (reg_ot)), :class:`GAILTrainer` (the
discriminator's logistic loss), :class:`FrozenRewardTrainer` (``algo="rl"``: a fixed reward,
no reward step) and :class:`BCTrainer` (no environment steps: behaviour-cloning epochs).
``Trainer(cfg, ...)`` builds the subclass of ``cfg.algo`` (:data:`TRAINERS`). The iteration of
WAIL / GAIL is described in :mod:`continuous.train`.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import json
import shlex
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch
from tqdm import tqdm

from continuous._io import (
    atomic_torch_save,
    atomic_write_json,
    file_sha256,
    package_relative,
    rng_state,
    seed_everything,
    set_rng_state,
)
from continuous.config import TrainConfig, check_config, parse_hidden
from continuous.demos.dataset import subsample_demos
from continuous.demos.files import load_demos
from continuous.envs import (
    RunningMeanStd,
    discounted_return_std,
    env_spec,
    short_name,
)
from continuous.networks import ScalarNet, ValueNet, input_layer, make_policy
from continuous.rewards import (
    FeatureScaler,
    LearnedReward,
    cost_feature_columns,
    cost_feature_groups,
    cost_shares,
    demo_samples,
    expert_diameter,
    gail_discriminator_loss,
    ground_cost,
    policy_rewards,
    random_reference_features,
    reward_inputs,
    rollout_samples,
    wail_dual_objective,
)
from continuous.rl.bc import fit_bc, fit_bc_validated
from continuous.rl.rollout import RolloutBatch, Sampler, evaluate
from continuous.rl.trpo import update_policy
from continuous.runs import (
    _truncate_metrics,
    demo_path,
    expert_reference,
    normalized_score,
)


class _Stop(KeyboardInterrupt):
    """Raised by the SIGINT / SIGTERM handlers of :class:`_StopSignals`."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _StopSignals:
    """Context manager: SIGINT and SIGTERM raise :class:`_Stop` inside it (installed
    explicitly, since a process started in the background with SIGINT ignored gets no Python
    handler); the previous handlers are restored on exit. A no-op outside the main thread."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __enter__(self) -> _StopSignals:
        self.previous = {}
        if threading.current_thread() is threading.main_thread():
            for s in self.SIGNALS:
                self.previous[s] = signal.signal(s, self._raise)
        return self

    @staticmethod
    def _raise(signum, frame):
        raise _Stop(signum)

    def ignore(self) -> None:
        """Ignore further stop signals until exit (while the checkpoint is written)."""
        for s in self.previous:
            signal.signal(s, signal.SIG_IGN)

    def __exit__(self, *exc) -> None:
        for s, h in self.previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


class TrainerCallback:
    """Hooks into :class:`Trainer`'s iterations (in the manner of stable-baselines3's callbacks):
    subclass and override the ones needed; pass instances as ``Trainer(..., callbacks=[...])``
    (or ``callbacks=`` of :mod:`continuous.learners`' ``fit`` / ``soft_rl``). A hook may read
    the trainer and change its documented per-iteration settings (:attr:`Trainer.max_kl`);
    the default hooks do nothing, so a run with no callbacks computes what it did before."""

    def on_iteration_start(self, trainer: Trainer) -> None:
        """Before iteration ``trainer.iteration + 1`` (``trainer.iteration`` done so far)."""

    def on_collect(self, trainer: Trainer, batch: RolloutBatch) -> None:
        """After the policy's rollout of an adversarial / RL iteration, before the reward and
        policy steps use it."""

    def on_iteration_end(self, trainer: Trainer, metrics: dict) -> None:
        """After iteration ``trainer.iteration`` with its metrics (before the monitoring
        evaluation, the metrics line and the checkpoint)."""


class Trainer:
    """State of one run; :meth:`run` executes it (see the module docstring).

    ``Trainer(cfg, ...)`` returns the subclass of :data:`TRAINERS` for ``cfg.algo``; the
    subclasses override the reward step (:meth:`_reward_loss` and :meth:`_reward_metrics`, or
    :meth:`_reward_step` as a whole) and BC the iteration itself (:meth:`iterate`).
    """

    #: ``TrainConfig.algo`` of the subclass.
    algo: ClassVar[str | None] = None

    def __new__(cls, cfg: TrainConfig | None = None, *args, **kwargs):
        if cls is Trainer:  # an unknown algo gets the base class, whose check_config says so
            cls = TRAINERS.get(getattr(cfg, "algo", None), Trainer)
        return super().__new__(cls)

    def __init__(self, cfg: TrainConfig, run_dir: Path | None, demos=None, reward_fn=None,
                 callbacks: Sequence[TrainerCallback] = ()):
        """``demos``: in-memory :class:`~continuous.demos.dataset.Demonstrations` instead of the file;
        ``reward_fn``: a fixed reward ``(features, absorbing) -> (B,) array`` for the policy
        step instead of the learned one (the reward steps still run, unused). Both are hooks
        of :mod:`continuous.learners`; the CLI passes neither. ``callbacks``:
        :class:`TrainerCallback` instances called around each iteration."""
        check_config(cfg)
        self.cfg, self.run_dir = cfg, run_dir
        self.callbacks = list(callbacks)
        torch.set_num_threads(1)
        self.spec = env_spec(cfg.env)
        self.frozen: LearnedReward | None = self._frozen_reward()
        if demos is not None:
            demos.check_spec(self.spec)
            demo_file = None
            self.demos = demos.first(cfg.demos)
        else:
            demo_file = demo_path(cfg)
            self.demos = load_demos(demo_file, self.spec, cfg.demos)
        self.fixed_reward = reward_fn
        # the expert pairs the learner sees (k = 1: all of them, weight 1)
        self.demo_subsample = subsample_demos(self.demos, cfg.demo_subsample, cfg.seed)
        self.demo_file = demo_file
        seed_everything(cfg.seed)
        # no observation clipping: statistics updates are then exactly function-preserving
        # (ObsNormalizer.set_stats with preserve; docs/algorithms/trpo.md)
        hidden = parse_hidden(cfg.policy_hidden)
        self.policy = make_policy(self.spec, hidden, log_std_init=cfg.log_std_init,
                                  obs_clip=None, init=cfg.policy_init)
        self.value = ValueNet(self.spec.obs_dim, hidden, init=cfg.policy_init)
        # foreach: the same numbers as the default loop, fewer kernel launches
        self.vopt = torch.optim.Adam(self.value.parameters(), lr=cfg.vf_lr, foreach=True)
        d_feat = self.spec.obs_dim + self.spec.act_dim
        # the [s, a] columns the ground cost and the reward net see (None: all of them)
        self.cost_columns = cost_feature_columns(self.spec, cfg.cost_obs_groups)
        # made for every algorithm (its initialisation draws from the seeded RNG)
        self.reward_net = ScalarNet((d_feat if self.cost_columns is None
                                     else len(self.cost_columns)) + 1)
        self.ropt = torch.optim.Adam(self.reward_net.parameters(), lr=cfg.reward_lr,
                                     foreach=True)
        self.expert = demo_samples(self.demos, self.spec, cfg.absorbing,
                                   self.demo_subsample.rows, self.demo_subsample.weights)
        reference = (random_reference_features(self.spec, cfg.reference_steps, cfg.seed)
                     if cfg.standardize and cfg.reference_steps > 1 else None)
        self.scaler = (FeatureScaler.from_samples(self.expert, reference) if cfg.standardize
                       else FeatureScaler.identity(d_feat))
        if self.cost_columns is not None:
            self.scaler = self.scaler.with_columns(self.cost_columns)
        self.absorbing_cost = (cfg.absorbing_cost if cfg.absorbing_cost >= 0 else
                               cfg.absorbing_cost_scale * expert_diameter(self.expert,
                                                                          self.scaler))
        if cfg.absorbing_input == "cost":
            self.scaler = dataclasses.replace(self.scaler, absorbing_flag=self.absorbing_cost)
        self.obs_rms = RunningMeanStd(self.spec.obs_dim)
        self.ret_rms = RunningMeanStd(1)
        self.ret_acc = np.zeros(cfg.n_envs)
        self.iteration = 0
        self.bc_epochs_done = 0
        self.recent_returns: list[float] = []
        #: The TRPO trust region of the next policy step (``cfg.max_kl``; a callback may
        #: schedule it).
        self.max_kl = cfg.max_kl
        self.sampler = self._make_sampler()
        self.bc_opt = torch.optim.Adam(self.policy.parameters(), lr=cfg.bc_lr)
        if self._fits_expert_states():
            # BC sees only expert states: normalise by their statistics
            self.obs_rms.update(self.demos.observations[self.demo_subsample.rows])
            self._set_obs_stats()
        self.wall_time = 0.0

    # ---------------------------------------------------------------- what a variant sets
    def _frozen_reward(self) -> LearnedReward | None:
        """The fixed reward of the policy step (``None``: the one being learned)."""
        return None

    def _make_sampler(self) -> Sampler | None:
        """The vector environment of the rollouts (``None``: no environment steps)."""
        return Sampler(self.spec, self.cfg.n_envs, self.cfg.seed)

    def _fits_expert_states(self) -> bool:
        """Whether the policy is first fitted to the expert (BC initialisation), so that the
        observation statistics start as the expert states'."""
        return self.cfg.bc_init_epochs > 0

    def _set_obs_stats(self, preserve: bool | None = None) -> None:
        """Copy ``obs_rms`` into the policy; with ``preserve`` (default
        ``cfg.obs_norm_preserve``) re-parameterising the first layers of the policy and the
        value net so that neither function changes (the trust region stays intact)."""
        if preserve is None:
            preserve = self.cfg.obs_norm_preserve
        self.policy.normalizer.set_stats(
            self.obs_rms.mean, self.obs_rms.var, self.obs_rms.count,
            preserve=(input_layer(self.policy), input_layer(self.value)) if preserve else ())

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
            "demo_sha256": self.demo_sha256,
        })

    @functools.cached_property
    def demo_sha256(self) -> str:
        """SHA-256 of the demonstration file (stored in checkpoints; resume checks it);
        ``"in-memory"`` for demonstrations passed to the constructor."""
        return "in-memory" if self.demo_file is None else file_sha256(self.demo_file)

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
        if self.frozen is not None:
            return self.frozen
        # the current reward net, evaluated the way a frozen one is (one route for both)
        return LearnedReward(self.cfg.algo, self.reward_net, self.scaler, self.cfg.absorbing,
                             self.spec)

    def _reward_loss(self, xs, ys) -> torch.Tensor:
        """The loss one Adam step of the reward minimises on minibatches ``xs`` (policy) and
        ``ys`` (expert) of :class:`~continuous.rewards.OccupancySamples`."""
        raise NotImplementedError(f"{type(self).__name__} learns no reward")

    def _reward_metrics(self, loss, xs, ys, r_s, r_t) -> dict:
        """Metrics of the last reward step (``r_s``, ``r_t``: the net on ``xs``, ``ys``)."""
        return {}

    def _reward_step(self, batch) -> dict:
        """``reward_steps`` Adam steps on :meth:`_reward_loss` (WAIL dual ascent / GAIL
        logistic loss)."""
        cfg, spec = self.cfg, self.spec
        m: dict = {}
        source = rollout_samples(batch, spec, cfg.absorbing)
        for _ in range(cfg.reward_steps):
            xs = source.sample(cfg.reward_minibatch)
            ys = self.expert.sample(cfg.reward_minibatch)
            loss = self._reward_loss(xs, ys)
            self.ropt.zero_grad()
            loss.backward()
            self.ropt.step()
        with torch.no_grad():
            r_s = self.reward_net(reward_inputs(xs.features, xs.absorbing, self.scaler))
            r_t = self.reward_net(reward_inputs(ys.features, ys.absorbing, self.scaler))
            m.update(self._reward_metrics(loss, xs, ys, r_s, r_t))
            if cfg.log_cost_shares:  # monitoring: no random draw, no training number changes
                m.update(cost_shares(xs, ys, self.scaler,
                                     cost_feature_groups(spec, cfg.cost_obs_groups)))
        return m

    def adversarial_iteration(self) -> dict:
        """Sample, update the reward, take a TRPO step; returns the iteration's metrics."""
        cfg, spec = self.cfg, self.spec
        batch = self.sampler.collect(self.policy, cfg.steps_per_env)
        for cb in self.callbacks:
            cb.on_collect(self, batch)
        m: dict = {}
        m.update(self._reward_step(batch))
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
            self.policy, self.value, self.vopt, batch, rewards, terminal_values,
            gamma=cfg.gamma, lam=cfg.lam, max_kl=self.max_kl, damping=cfg.damping,
            vf_epochs=cfg.vf_epochs, vf_minibatch=cfg.vf_minibatch, fvp_stride=cfg.fvp_stride,
            cg_iters=cfg.cg_iters,
        )
        self.obs_rms.update(batch.obs.reshape(-1, spec.obs_dim))
        self._set_obs_stats()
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
        """``epochs`` epochs of behaviour cloning (``bc_protocol`` 'gail': the whole protocol,
        once; ``epochs`` unused)."""
        rows = self.demo_subsample.rows
        if self.cfg.bc_protocol == "gail":
            fit = fit_bc_validated(self.policy, self.bc_opt, self.demos.observations[rows],
                                   self.demos.actions[rows],
                                   generator=torch.Generator().manual_seed(self.cfg.seed))
            self.bc_epochs_done = 1  # the protocol ran
            return {"bc/loss": fit.losses[-1], "bc/epochs": 1, "bc/steps": len(fit.losses),
                    "bc/best_step": fit.best_step, "bc/val_error": min(fit.val_error),
                    "bc/val_error_initial": fit.val_error[0],
                    "bc/train_pairs": len(fit.train_rows), "bc/val_pairs": len(fit.val_rows)}
        losses = fit_bc(self.policy, self.bc_opt, self.demos.observations[rows],
                        self.demos.actions[rows], epochs, self.cfg.bc_minibatch)
        self.bc_epochs_done += epochs
        return {"bc/loss": losses[-1], "bc/epochs": self.bc_epochs_done}

    def iterate(self) -> dict:
        """One iteration of the algorithm (:meth:`adversarial_iteration`; BC: epochs)."""
        return self.adversarial_iteration()

    def pretrain(self) -> None:
        """What runs before the first iteration: ``bc_init_epochs`` epochs of BC, if any;
        else, with ``obs_norm_warmup`` > 0, one rollout of the fresh policy whose observations
        set the normaliser's statistics without preserving the networks' functions (fresh
        networks: nothing to preserve; the steps count, the rollout is not trained on)."""
        cfg = self.cfg
        if cfg.bc_init_epochs > 0:
            self.bc_iteration(cfg.bc_init_epochs)
        elif cfg.obs_norm_warmup > 0 and self.sampler is not None:
            batch = self.sampler.collect(self.policy, cfg.obs_norm_warmup)
            self.obs_rms.update(batch.obs.reshape(-1, self.spec.obs_dim))
            self._set_obs_stats(preserve=False)

    def step(self) -> dict:
        """:meth:`iterate` with the callbacks around it; counts the iteration and returns its
        metrics."""
        for cb in self.callbacks:
            cb.on_iteration_start(self)
        m = self.iterate()
        self.iteration += 1
        for cb in self.callbacks:
            cb.on_iteration_end(self, m)
        return m

    def budget(self) -> int:
        """The run's length in :meth:`progress` units: ``steps`` rounded up to whole
        iterations of ``n_envs * steps_per_env`` steps."""
        batch = self.cfg.n_envs * self.cfg.steps_per_env
        return -(-self.cfg.steps // batch) * batch

    def progress(self) -> int:
        """How much of :meth:`budget` is done (environment steps)."""
        return self.steps_done

    def budget_spent(self) -> bool:
        """Whether training is complete."""
        return self.steps_done >= self.cfg.steps

    #: Unit of :meth:`progress` on the progress bar.
    progress_unit: ClassVar[str] = "step"
    #: Evaluate (``monitor_episodes``) after every iteration, not every ``monitor_every``-th.
    monitor_each_iteration: ClassVar[bool] = False

    # ---------------------------------------------------------------- the loop
    def run(self) -> dict:
        """Train until the budget is spent, then evaluate and write ``results.json``.

        SIGINT (Ctrl-C) or SIGTERM, during training or the final evaluation: the checkpoint of
        the last completed iteration is saved, the resume command printed to stderr, and
        ``SystemExit(128 + signal number)`` raised (130 for SIGINT, 143 for SIGTERM). The
        handlers are installed here (main thread only) and the previous ones restored after.
        """
        cfg = self.cfg
        metrics_path = self.run_dir / "metrics.jsonl"
        _truncate_metrics(metrics_path, self.iteration)
        total = self.budget()
        if self.sampler is not None and total != cfg.steps and self.iteration == 0 and (
                cfg.steps != TrainConfig(env=cfg.env).steps):  # not the task's default
            # said once, for a budget the user chose (the default's rounding is in --help)
            print(f"note: steps={cfg.steps} is rounded up to {total}: training runs whole "
                  f"iterations of n_envs * steps_per_env = {cfg.n_envs * cfg.steps_per_env} "
                  "steps", file=sys.stderr)
        # what a stop saves: the state after the last whole iteration (before BC init at first)
        self._snapshot = self.state_dict()
        phase = "training"
        with _StopSignals() as stop:
            try:
                if self.iteration == 0:
                    self.pretrain()
                self._train_loop(metrics_path, total)
                self.save(self._snapshot)
                phase = "the final evaluation"
                return self.finish()
            except KeyboardInterrupt as e:
                stop.ignore()  # a second signal must not interrupt the checkpoint write
                snapshot = self._snapshot
                self.save(snapshot)
                signum = getattr(e, "signum", signal.SIGINT)
                done = ("training is complete, the final evaluation did not run"
                        if phase != "training" else
                        f"checkpoint saved at iteration {snapshot['iteration']}")
                print(f"\n{signal.Signals(signum).name} during {phase}: {done}; "
                      f"run directory {self.run_dir}; continue with\n"
                      f"  python -m continuous.train --resume {shlex.quote(str(self.run_dir))}",
                      file=sys.stderr)
                raise SystemExit(128 + signum) from None

    def _train_loop(self, metrics_path: Path, total: int) -> None:
        """The iterations of :meth:`run`; ``self._snapshot`` is the state after the last
        completed one (metrics line written)."""
        cfg = self.cfg
        bar = None
        if cfg.progress:
            bar = tqdm(total=total, initial=self.progress(), unit=self.progress_unit,
                       dynamic_ncols=True, desc=f"{short_name(self.spec.env_id)} {cfg.algo}")
        try:
            with open(metrics_path, "a") as mf:
                while not self.budget_spent():
                    t0 = time.time()
                    s0 = self.steps_done
                    m = self.step()
                    dt = time.time() - t0
                    self.wall_time += dt
                    if cfg.monitor_episodes > 0 and (
                            self.iteration % cfg.monitor_every == 0
                            or self.monitor_each_iteration):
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
                    self._snapshot = snapshot
                    if self.iteration % cfg.checkpoint_every == 0:
                        self.save(snapshot)
                    if bar is not None:
                        bar.update(self.progress() - bar.n)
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
        finally:
            if bar is not None:
                bar.close()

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
            "demo_file": None if self.demo_file is None else package_relative(self.demo_file),
            "demo_return_mean": float(np.mean(self.demos.returns)),
        }
        if ref is None:
            results["note"] = "no shipped stats.json: normalized score unavailable"
        atomic_torch_save({"policy": self.policy.state_dict(), "obs_clip": None,
                           "reward_net": self.reward_net.state_dict(),
                           "scaler": self.scaler.state_dict(),
                           "env_id": self.spec.env_id, "algo": cfg.algo},
                          self.run_dir / "final_model.pt")
        atomic_write_json(results, self.run_dir / "results.json")
        if self.sampler is not None:
            self.sampler.close()
        return results


class WAILTrainer(Trainer):
    """WAIL: the reward step ascends the regularised OT dual (Eq. (reg_ot),
    :func:`continuous.rewards.wail_dual_objective`)."""

    algo = "wail"

    def _reward_loss(self, xs, ys) -> torch.Tensor:
        cfg = self.cfg
        cost = self._cost(xs, ys)
        obj = wail_dual_objective(self.reward_net, xs, ys, self.scaler, cfg.epsilon,
                                  cfg.regularization, self.absorbing_cost,
                                  truncate=cfg.absorbing, cost=cost)
        return -obj

    def _cost(self, xs, ys) -> torch.Tensor:
        """The ground cost between the minibatches ``xs`` and ``ys``, computed once for the
        reward step's loss and kept for its metrics (the same samples: the same matrix)."""
        last = getattr(self, "_last_cost", None)
        if last is not None and last[0] is xs and last[1] is ys:
            return last[2]
        cost = ground_cost(xs, ys, self.scaler, self.absorbing_cost, truncate=self.cfg.absorbing,
                           route=self.cfg.cost_route)
        self._last_cost = (xs, ys, cost)
        return cost

    def _reward_metrics(self, loss, xs, ys, r_s, r_t) -> dict:
        m = {"wail/dual_objective": float(-loss),
             "wail/potential_gap": float(r_t.mean() - r_s.mean())}
        m.update(self._wail_split_metrics(xs, ys, r_s, r_t))
        return m

    def _wail_split_metrics(self, xs, ys, r_s, r_t) -> dict:
        r"""The dual objective's real and absorbing parts, logged apart: absorbing masses of
        the minibatch, the exact W1 between the *real* policy and expert samples (each
        renormalised, same ground cost; POT's network simplex; every ``w1_every``-th iteration,
        counted from 0), the real-sample potential gap,
        the gap between real policy samples and the absorbing state, and the fraction of
        real pairs whose cost is truncated at twice the absorbing cost."""
        import ot  # lazy: POT loads only for the W1 monitoring of WAIL runs

        out: dict = {"wail/abs_mass_policy": float(xs.absorbing.double().mean()),
                     "wail/abs_mass_expert": float(ys.absorbing.double().mean())}
        xr, yr = ~xs.absorbing, ~ys.absorbing
        if xr.any() and yr.any():
            sub = self._cost(xs, ys)[xr][:, yr]
            a = np.full(int(xr.sum()), 1.0 / int(xr.sum()))
            b = np.full(int(yr.sum()), 1.0 / int(yr.sum()))
            if self.cfg.w1_every and self.iteration % self.cfg.w1_every == 0:
                out["wail/w1_real"] = float(ot.emd2(a, b, sub.numpy()))
            out["wail/potential_gap_real"] = float(r_t[yr].mean() - r_s[xr].mean())
            out["wail/cost_truncated_frac"] = (
                float((sub >= 2.0 * self.absorbing_cost - 1e-12).double().mean())
                if self.cfg.absorbing else 0.0)
        if self.cfg.absorbing and xr.any():
            r_abs = self.reward_net(reward_inputs(xs.features[:1] * 0, torch.ones(1, dtype=torch.bool),
                                                  self.scaler))
            out["wail/abs_potential_gap"] = float(r_s[xr].mean() - r_abs[0])
        return out


class GAILTrainer(Trainer):
    """GAIL: the reward step descends the discriminator's logistic loss
    (:func:`continuous.rewards.gail_discriminator_loss`)."""

    algo = "gail"

    def _reward_loss(self, xs, ys) -> torch.Tensor:
        return gail_discriminator_loss(self.reward_net, xs, ys, self.scaler)

    def _reward_metrics(self, loss, xs, ys, r_s, r_t) -> dict:
        return {"gail/disc_loss": float(loss),
                "gail/policy_acc": float((r_s > 0).float().mean()),
                "gail/expert_acc": float((r_t < 0).float().mean())}


class FrozenRewardTrainer(Trainer):
    """``algo="rl"``: TRPO on a fixed reward (``reward_from``: a finished WAIL / GAIL run's,
    ``survival`` or the environment's ``env``); no reward step."""

    algo = "rl"

    def _frozen_reward(self) -> LearnedReward:
        cfg = self.cfg
        frozen = (LearnedReward.survival() if cfg.reward_from == "survival"
                  else LearnedReward.environment() if cfg.reward_from == "env"
                  else LearnedReward.from_run(cfg.reward_from))
        if frozen.kind != "env" and frozen.absorbing != cfg.absorbing:
            raise ValueError(f"absorbing={cfg.absorbing} but the reward of "
                             f"{cfg.reward_from} was learned with absorbing="
                             f"{frozen.absorbing}")
        return frozen

    def _reward_step(self, batch) -> dict:
        return {}


class BCTrainer(Trainer):
    """BC: epochs of behaviour cloning on the expert pairs (``bc_protocol`` 'gail': GAIL's
    validated protocol, once); no environment steps except for evaluation."""

    algo = "bc"
    monitor_each_iteration = True

    def _make_sampler(self) -> None:
        return None

    def _fits_expert_states(self) -> bool:
        return True

    def pretrain(self) -> None:
        pass

    def iterate(self) -> dict:
        cfg = self.cfg
        chunk = max(1, cfg.bc_epochs // 20)
        return self.bc_iteration(min(chunk, cfg.bc_epochs - self.bc_epochs_done))

    def budget(self) -> int:
        """Epochs, or one run of GAIL's protocol."""
        return 1 if self.cfg.bc_protocol == "gail" else self.cfg.bc_epochs

    def progress(self) -> int:
        return self.bc_epochs_done

    def budget_spent(self) -> bool:
        return self.bc_epochs_done >= self.budget()

    @property
    def progress_unit(self) -> str:
        return "run" if self.cfg.bc_protocol == "gail" else "epoch"


#: The :class:`Trainer` of each ``TrainConfig.algo``.
TRAINERS: dict[str, type[Trainer]] = {
    "wail": WAILTrainer, "gail": GAILTrainer, "rl": FrozenRewardTrainer, "bc": BCTrainer}
