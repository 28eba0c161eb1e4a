r"""The tabular learners' interface for the neural code: ``continuous.WAIL(...).fit(env, demos, seed)``.

:mod:`wail_ref.algorithms` has frozen dataclasses of hyper-parameters with
``fit(mdp, demonstrations, seed) -> LearnerResult(policy, reward, info)``. The classes here
have the same shape over the machinery of ``python -m continuous.train``: ``fit`` builds a
:class:`~continuous.config.TrainConfig`, a :class:`~continuous.trainer.Trainer` (with the
in-memory demonstrations), runs its iterations (BC pre-training, then
:meth:`~continuous.trainer.Trainer.adversarial_iteration` until ``steps``) and returns a
:class:`NeuralLearnerResult`: the policy network, the learned reward
(:class:`continuous.rewards.LearnedReward`: ``reward.state_actions(observations, actions)``,
``reward(features)``) and the per-iteration metrics. It writes no files
(``train`` and the CLI, which also checkpoint and evaluate, stay as they are).

``env`` is a gymnasium task (short name or id) or a :class:`wail_ref.FiniteMDP`, which is run
through :mod:`continuous.finite_env` (registered on the fly). On a finite MDP the defaults
follow the exact problem: the learner's discount is ``mdp.gamma``, features are not
standardised (the ground cost is then the tabular one-hot metric
:func:`continuous.finite_env.onehot_cost`), the policy starts random, and
:meth:`NeuralLearnerResult.policy_table` / :meth:`~NeuralLearnerResult.reward_table` give
(S, A) arrays to compare with the tabular side; ``info["policy_tables"]`` has one per iteration.

**Entropy weight.** ``entropy_weight`` here is the paper's :math:`\lambda` with
``wail_ref``'s convention (:math:`\min_\pi -\lambda H(\pi) + \dots`, :math:`H` with its
:math:`1/(1-\gamma)`), the same number one passes to :class:`wail_ref.WAIL`. The neural policy
step adds :math:`-\lambda_c\log\pi_{\text{old}}` to every step's reward
(``TrainConfig.entropy_weight`` :math:`=\lambda_c`), which is MaxEnt RL at temperature
:math:`\lambda_c`; the two agree when :math:`\lambda_c = \lambda/(1-\gamma)`
(:func:`wail_ref.temperature_for`), which is what ``fit`` passes (tested in
``tests/test_learners.py``: TRPO with ``TrainConfig.entropy_weight`` :math:`=\alpha` converges to
``soft_value_iteration(..., temperature=alpha)``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from continuous.config import BASE_DEFAULTS, TASK_DEFAULTS, TrainConfig
from continuous.demos.dataset import Demonstrations
from continuous.envs import env_spec, resolve_env_id
from continuous.finite_env import env_id_for, finite_mdp_of, policy_table
from continuous.networks import ScalarNet, make_policy
from continuous.rewards import FeatureScaler, LearnedReward, wail_dual_objective
from continuous.trainer import Trainer, TrainerCallback
from wail_ref import FiniteMDP, Trajectories, temperature_for

__all__ = ["BC", "GAIL", "WAIL", "LearnedReward", "NeuralLearnerResult", "fit_potential", "soft_rl"]


@dataclass(frozen=True, eq=False)
class NeuralLearnerResult:
    r"""What the neural learners' ``fit`` returns (the counterpart of
    :class:`wail_ref.LearnerResult`).

    Attributes
    ----------
    policy : the policy network (``dist``, ``mode``, ``sample``; :mod:`continuous.networks`).
    reward : :class:`~continuous.rewards.LearnedReward` (the live reward net: it follows
        training) or None (BC).
    info : dict with ``wall_time_s``, ``env_samples`` (training steps sampled), ``iterations``,
        ``uses_model`` (False), ``metrics`` (one dict per iteration, the keys of
        ``metrics.jsonl``), ``config`` (the :class:`~continuous.train.TrainConfig` as a dict),
        ``temperature`` (per-step entropy weight used) and, on finite MDPs, ``policy_tables``
        and ``reward_tables`` (one (S, A) array per iteration).
    mdp : the :class:`wail_ref.FiniteMDP` behind the env, or None for other tasks.
    """

    policy: torch.nn.Module
    reward: LearnedReward | None
    info: dict[str, Any]
    mdp: FiniteMDP | None = None

    def _need_mdp(self) -> FiniteMDP:
        if self.mdp is None:
            raise ValueError("this result is not from a finite MDP: no (S, A) tables")
        return self.mdp

    def policy_table(self) -> np.ndarray:
        """(S, A) action probabilities at every state (finite MDPs)."""
        return policy_table(self.policy, self._need_mdp().n_states)

    def reward_table(self) -> np.ndarray:
        """(S, A) learned reward at every state-action (finite MDPs)."""
        mdp = self._need_mdp()
        if self.reward is None:
            raise ValueError("this learner learns no reward (BC)")
        return _reward_table(self.reward, mdp.n_states, mdp.n_actions)


def _reward_table(reward: LearnedReward, S: int, A: int) -> np.ndarray:
    obs = np.repeat(np.eye(S, dtype=np.float32), A, axis=0)
    return reward.state_actions(obs, np.tile(np.arange(A), S)).reshape(S, A)


def _resolve_env(env: object, demonstrations: object) -> tuple[str, FiniteMDP | None]:
    prefer = demonstrations.env_id if isinstance(demonstrations, Demonstrations) else None
    if isinstance(env, FiniteMDP):
        return env_id_for(env, prefer=prefer), env
    if isinstance(env, str):
        env_id = resolve_env_id(env)
        return env_id, finite_mdp_of(env_id)
    raise ValueError(
        f"env: expected a task name / gymnasium id or a wail_ref.FiniteMDP, got {type(env).__name__}")


def _check_demos(demonstrations: object) -> Demonstrations:
    if isinstance(demonstrations, Trajectories):
        raise ValueError(
            "demonstrations: wail_ref.Trajectories have a fixed horizon, so their unweighted steps "
            "are not the discounted occupancy the neural reward step samples; record them in the "
            "finite env with continuous.finite_env.sample_demonstrations (geometric episodes)")
    if not isinstance(demonstrations, Demonstrations):
        raise ValueError("demonstrations: expected continuous.demos.Demonstrations, got "
                         f"{type(demonstrations).__name__}")
    return demonstrations


def _config(algo: str, env_id: str, mdp: FiniteMDP | None, demos: Demonstrations | None,
            seed: int, fields: Mapping[str, Any], entropy_weight: float | None,
            extra: Mapping[str, Any]) -> TrainConfig:
    """TrainConfig defaults < TASK_DEFAULTS < finite-MDP facts < ``extra`` < explicit fields."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"seed: expected an integer, got {seed!r}")
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    bad = sorted(set(extra) - names)
    if bad:
        raise ValueError(f"config: unknown TrainConfig fields {bad}")
    kw: dict[str, Any] = dict(TASK_DEFAULTS.get(env_id, {}))
    if mdp is not None:
        # reward_steps 50: the finite-MDP loop settles at the exact optimum only when the
        # potential keeps up with the policy (benchmarks/results/bench_finite_mdp.json, loop)
        kw.update(gamma=mdp.gamma, standardize=False, bc_init_epochs=0,
                  reward_steps=TASK_DEFAULTS["wail_ref/FiniteGarnet-v0"]["reward_steps"])
    kw.update(extra)
    kw.update({k: v for k, v in fields.items() if v is not None})
    gamma = kw.get("gamma", BASE_DEFAULTS["gamma"])
    if entropy_weight is not None:
        if entropy_weight < 0:
            raise ValueError(f"entropy_weight: must be >= 0, got {entropy_weight}")
        kw["entropy_weight"] = temperature_for(entropy_weight, gamma) if entropy_weight > 0 else 0.0
    kw.update(env=env_id, algo=algo, seed=int(seed), progress=False)
    if demos is not None:
        kw["demos"] = demos.n_trajectories
    return TrainConfig(**kw)


def _run(trainer: Trainer, cfg: TrainConfig, mdp: FiniteMDP | None,
         callback: Callable[[int, Trainer, dict], None] | None) -> NeuralLearnerResult:
    """The loop of :meth:`Trainer.run` without files: BC pre-training, then iterations."""
    t0 = time.perf_counter()
    metrics: list[dict] = []
    tables: list[np.ndarray] = []
    rtables: list[np.ndarray] = []
    reward = None if cfg.algo == "bc" else LearnedReward(cfg.algo, trainer.reward_net,
                                                         trainer.scaler, cfg.absorbing,
                                                         trainer.spec)

    def record(m: dict) -> None:
        metrics.append({"iteration": trainer.iteration, "steps": trainer.steps_done, **m})
        if mdp is not None:
            tables.append(policy_table(trainer.policy, mdp.n_states))
            if reward is not None:
                rtables.append(_reward_table(reward, mdp.n_states, mdp.n_actions))
        if callback is not None:
            callback(trainer.iteration, trainer, m)

    trainer.pretrain()
    while not trainer.budget_spent():
        record(trainer.step())
    if trainer.sampler is not None:
        trainer.sampler.close()
    info: dict[str, Any] = {
        "wall_time_s": time.perf_counter() - t0,
        "env_samples": int(trainer.steps_done),
        "iterations": int(trainer.iteration),
        "uses_model": False,
        "metrics": metrics,
        "config": dataclasses.asdict(cfg),
        "temperature": float(cfg.entropy_weight),
    }
    if mdp is not None:
        info["policy_tables"] = tables
        if reward is not None:
            info["reward_tables"] = rtables
    return NeuralLearnerResult(trainer.policy, reward, info, mdp)


@dataclass(frozen=True)
class WAIL:
    r"""Neural WAIL (Algorithm 1): the regularised OT dual on minibatches, TRPO + GAE.

    Every field left at None takes the ``python -m continuous.train`` default for the task
    (``TrainConfig`` and ``TASK_DEFAULTS``; on finite MDPs the choices of the module
    docstring). Units are those of ``TrainConfig`` except ``entropy_weight``.

    Attributes
    ----------
    steps : environment steps of training.
    entropy_weight : the paper's :math:`\lambda` (``wail_ref`` convention; module docstring).
    epsilon, regularization : :math:`\varepsilon` and :math:`\Omega` of Eq. (reg_ot).
    reward_lr, reward_steps, reward_minibatch : Adam on the potential, steps per iteration,
        policy and expert samples per minibatch.
    max_kl : TRPO trust region.
    config : any other ``TrainConfig`` field (e.g. ``{"n_envs": 4, "standardize": True}``).
    """

    steps: int | None = None
    entropy_weight: float | None = None
    epsilon: float | None = None
    regularization: str | None = None
    reward_lr: float | None = None
    reward_steps: int | None = None
    reward_minibatch: int | None = None
    max_kl: float | None = None
    config: Mapping[str, Any] = field(default_factory=dict)
    name: str = "WAIL"
    _algo = "wail"

    def _fields(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("steps", "epsilon", "regularization", "reward_lr",
                                              "reward_steps", "reward_minibatch", "max_kl")}

    def train_config(self, env: object, demonstrations: Demonstrations, seed: int = 0
                     ) -> TrainConfig:
        """The :class:`~continuous.train.TrainConfig` that :meth:`fit` runs (same arguments):
        ``python -m continuous.train`` with these fields reproduces the run."""
        demos = _check_demos(demonstrations)
        env_id, mdp = _resolve_env(env, demos)
        return _config(self._algo, env_id, mdp, demos, seed, self._fields(),
                       self.entropy_weight, self.config)

    def fit(self, env: object, demonstrations: Demonstrations, seed: int = 0,
            callback: Callable[[int, Trainer, dict], None] | None = None,
            callbacks: Sequence[TrainerCallback] = ()) -> NeuralLearnerResult:
        """Learn from ``demonstrations`` on ``env`` (never reading its reward).

        Parameters
        ----------
        env : task name / gymnasium id, or a :class:`wail_ref.FiniteMDP`.
        demonstrations : :class:`continuous.demos.dataset.Demonstrations` of that task (all are used).
        seed : seeds the environments, networks and minibatches.
        callback : optional ``callback(iteration, trainer, metrics)`` after every iteration.
        callbacks : :class:`~continuous.trainer.TrainerCallback` hooks of the Trainer (e.g. a
            trust-region schedule through ``on_iteration_start``).

        Returns
        -------
        NeuralLearnerResult (the last iterate's policy and reward).
        """
        demos = _check_demos(demonstrations)
        env_id, mdp = _resolve_env(env, demos)
        cfg = _config(self._algo, env_id, mdp, demos, seed, self._fields(),
                      self.entropy_weight, self.config)
        return _run(Trainer(cfg, None, demos=demos, callbacks=callbacks), cfg, mdp, callback)


@dataclass(frozen=True)
class GAIL(WAIL):
    r"""Neural GAIL: the discriminator :math:`D = \sigma(f)` (1 on the policy) by the logistic
    loss, policy reward :math:`-\log D`; fields as :class:`WAIL` (``epsilon`` and
    ``regularization`` unused)."""

    name: str = "GAIL"
    _algo = "gail"


@dataclass(frozen=True)
class BC:
    """Neural behavioural cloning (maximum likelihood with Adam); no environment steps.

    Attributes
    ----------
    epochs, lr, minibatch : ``TrainConfig.bc_epochs``, ``bc_lr``, ``bc_minibatch`` (None: defaults).
    config : other ``TrainConfig`` fields.
    """

    epochs: int | None = None
    lr: float | None = None
    minibatch: int | None = None
    config: Mapping[str, Any] = field(default_factory=dict)
    name: str = "BC"

    def fit(self, env: object, demonstrations: Demonstrations, seed: int = 0,
            callback: Callable[[int, Trainer, dict], None] | None = None,
            callbacks: Sequence[TrainerCallback] = ()) -> NeuralLearnerResult:
        """Clone the demonstrated actions; ``reward`` is None (as :class:`wail_ref.BC`);
        ``callback``, ``callbacks`` as in :meth:`WAIL.fit`."""
        demos = _check_demos(demonstrations)
        env_id, mdp = _resolve_env(env, demos)
        fields = {"bc_epochs": self.epochs, "bc_lr": self.lr, "bc_minibatch": self.minibatch}
        cfg = _config("bc", env_id, mdp, demos, seed, fields, None, self.config)
        return _run(Trainer(cfg, None, demos=demos, callbacks=callbacks), cfg, mdp, callback)


def soft_rl(env: object, reward: np.ndarray | Callable, temperature: float, *, steps: int,
            seed: int = 0, config: Mapping[str, Any] | None = None,
            callback: Callable[[int, Trainer, dict], None] | None = None,
            callbacks: Sequence[TrainerCallback] = ()) -> NeuralLearnerResult:
    r"""The neural policy step alone: TRPO + GAE on a fixed reward with the entropy term, the
    counterpart of ``wail_ref.soft_value_iteration(mdp, reward, temperature)``.

    .. math:: \max_\pi\ \mathbb E\Big[\sum_t \gamma^t\big(r(S_t, A_t) - \alpha\log\pi(A_t\mid S_t)\big)\Big]

    It runs :meth:`Trainer.adversarial_iteration` with ``TrainConfig.entropy_weight`` :math:`=
    \alpha` and the Trainer's ``reward_fn`` hook set to ``reward`` (the reward network's steps
    still run on one uniform-policy demonstration, one step of 8 samples, and are not used).

    Parameters
    ----------
    env : a :class:`wail_ref.FiniteMDP` (then ``reward`` may be an (S, A) table) or a task.
    reward : (S, A) array (finite MDPs) or ``fn(features (B, D), absorbing (B,)) -> (B,)``.
    temperature : :math:`\alpha \ge 0` (per step; for the paper's :math:`\lambda` pass
        ``wail_ref.temperature_for(lam, gamma)``).
    steps, seed, config : training steps, seed, other ``TrainConfig`` fields.
    callback, callbacks : as in :meth:`WAIL.fit`.
    """
    env_id, mdp = _resolve_env(env, None)
    if not temperature >= 0:
        raise ValueError(f"temperature: must be >= 0, got {temperature}")
    if callable(reward):
        fn = reward
    else:
        if mdp is None:
            raise ValueError("reward: a table needs a finite MDP; pass a callable for this task")
        table = torch.as_tensor(np.array(reward, dtype=np.float64))
        if tuple(table.shape) != (mdp.n_states, mdp.n_actions):
            raise ValueError(f"reward: expected shape {(mdp.n_states, mdp.n_actions)}, "
                             f"got {tuple(table.shape)}")
        S = mdp.n_states

        def fn(feat: torch.Tensor, absorbing: torch.Tensor) -> np.ndarray:
            s, a = feat[:, :S].argmax(1), feat[:, S:].argmax(1)
            return table[s, a].numpy()

    spec = env_spec(env_id)
    torch.manual_seed(seed)
    dummy = Demonstrations.from_policy(make_policy(spec), spec, 1, seed=seed, deterministic=False)
    extra = {"reward_steps": 1, "reward_minibatch": 8, **(config or {})}
    cfg = _config("wail", env_id, mdp, dummy, seed, {"steps": steps}, None, extra)
    cfg = dataclasses.replace(cfg, entropy_weight=float(temperature))
    res = _run(Trainer(cfg, None, demos=dummy, reward_fn=fn, callbacks=callbacks), cfg, mdp,
               callback)
    info = {k: v for k, v in res.info.items() if k != "reward_tables"}
    return NeuralLearnerResult(res.policy, None, info, mdp)


def fit_potential(source, target, epsilon: float, regularization: str = "l2", *,
                  steps: int = 1000, minibatch: int | None = 512, lr: float = 3e-4,
                  scaler: FeatureScaler | None = None, absorbing_cost: float = 1.0,
                  seed: int = 0, net: torch.nn.Module | None = None,
                  callback: Callable[[int, torch.nn.Module], None] | None = None
                  ) -> torch.nn.Module:
    r"""The neural reward step alone, for fixed measures: Adam ascent of Eq. (reg_ot) on the
    potential network, the counterpart of ``wail_ref.regularized.maximize_ot_dual``.

    Each step draws ``minibatch`` i.i.d. samples from ``source`` (policy) and from ``target``
    (expert) (:meth:`~continuous.rewards.OccupancySamples.sample`), evaluates
    :func:`continuous.rewards.wail_dual_objective` and takes one Adam step, as
    :meth:`Trainer.adversarial_iteration` does (``minibatch=None``: the whole weighted
    samples every step, i.e. deterministic gradient ascent on the exact objective).

    Parameters
    ----------
    source, target : :class:`~continuous.rewards.OccupancySamples`.
    epsilon, regularization : of :math:`\Omega`.
    steps, minibatch, lr : Adam steps, samples per side, learning rate.
    scaler : feature scaling (default identity); absorbing_cost : as in the Trainer.
    seed : seeds the network (unless ``net`` is given) and the minibatches.
    net : a :class:`continuous.networks.ScalarNet` to continue from (default: a new one).
    callback : ``callback(step, net)`` after each step.

    Returns
    -------
    the trained :class:`continuous.networks.ScalarNet` (input :func:`continuous.rewards.reward_inputs`).
    """
    d = source.features.shape[1]
    scaler = FeatureScaler.identity(d) if scaler is None else scaler
    if net is None:
        torch.manual_seed(seed)
        net = ScalarNet(d + 1)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    gen = torch.Generator().manual_seed(seed)
    for k in range(int(steps)):
        xs = source if minibatch is None else source.sample(minibatch, gen)
        ys = target if minibatch is None else target.sample(minibatch, gen)
        loss = -wail_dual_objective(net, xs, ys, scaler, epsilon, regularization, absorbing_cost)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if callback is not None:
            callback(k, net)
    return net
