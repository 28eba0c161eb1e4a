"""Environments: short names, task defaults, vector environments, observation normalisation.

Every task is a gymnasium environment batched with :class:`gymnasium.vector.SyncVectorEnv`
(on a 2-core machine the synchronous vector env is faster than the asynchronous one, whose
inter-process traffic costs more than a MuJoCo step). The vector env uses gymnasium's
``SAME_STEP`` autoreset: when a sub-environment's episode ends, ``step`` returns the first
observation of the next episode and puts the last observation of the finished one in
``infos["final_obs"]``, so that a rollout never wastes a step on a reset.

Observation normalisation (:class:`RunningMeanStd`) follows Schulman et al.'s TRPO/PPO code:
running mean and variance of the raw observations, updated from each rollout batch and stored
*inside* the policy (as buffers of :class:`continuous.networks.ObsNormalizer`) so that a saved
policy state_dict carries the statistics it was trained with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

#: Short task names used on the command line, mapped to gymnasium ids.
ENV_IDS: dict[str, str] = {
    "hopper": "Hopper-v5",
    "walker": "Walker2d-v5",
    "halfcheetah": "HalfCheetah-v5",
    "ant": "Ant-v5",
    "humanoid": "Humanoid-v5",
    "reacher": "Reacher-v5",
    "cartpole": "CartPole-v1",
    "acrobot": "Acrobot-v1",
    "mountaincar": "MountainCar-v0",
    "finite-garnet": "wail_ref/FiniteGarnet-v0",
}

# A finite MDP of wail_ref as a gymnasium task (continuous.finite_env); registered by name, so
# that the module is imported only when the env is made. The time limit is
# finite_env.default_time_limit(0.9): the episode is cut with probability 1 - gamma per step.
if "wail_ref/FiniteGarnet-v0" not in gym.registry:
    gym.register("wail_ref/FiniteGarnet-v0", entry_point="continuous.finite_env:finite_garnet_env",
                 max_episode_steps=175)

#: Tasks whose episodes end early when the agent becomes unhealthy (termination = failure).
#: Classic-control Acrobot and MountainCar end on success instead; CartPole ends on failure.
EARLY_TERMINATION_FAILURE = {"Hopper-v5", "Walker2d-v5", "Ant-v5", "Humanoid-v5", "CartPole-v1"}


def resolve_env_id(name: str) -> str:
    """Return the gymnasium id for a short name (``"hopper"``) or a full id (``"Hopper-v5"``).

    Raises ``ValueError`` listing the known short names when ``name`` is neither.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"env name must be a non-empty string, got {name!r}")
    key = name.lower()
    if key in ENV_IDS:
        return ENV_IDS[key]
    if name in gym.registry:
        return name
    raise ValueError(
        f"unknown env {name!r}: use a short name ({', '.join(sorted(ENV_IDS))}) "
        "or a registered gymnasium id such as 'Hopper-v5'"
    )


def short_name(env_id: str) -> str:
    """Inverse of :func:`resolve_env_id` where a short name exists, else a lower-cased id."""
    for k, v in ENV_IDS.items():
        if v == env_id:
            return k
    return env_id.lower().replace("/", "_")


@dataclass(frozen=True)
class EnvSpec:
    """Static facts about a task that networks and demo files are checked against.

    Attributes
    ----------
    env_id : gymnasium id.
    obs_dim : length of a flat observation vector.
    discrete : True for a ``Discrete`` action space, False for ``Box``.
    act_dim : action vector length for ``Box``; the number of actions for ``Discrete``.
    action_low, action_high : bounds of a ``Box`` action space (``None`` if discrete).
    max_episode_steps : the TimeLimit of the registered env.
    """

    env_id: str
    obs_dim: int
    discrete: bool
    act_dim: int
    action_low: tuple[float, ...] | None
    action_high: tuple[float, ...] | None
    max_episode_steps: int

    @property
    def action_feature_dim(self) -> int:
        """Length of an action's feature vector: ``act_dim`` (Box) or one-hot width (Discrete)."""
        return self.act_dim


def env_spec(name: str) -> EnvSpec:
    """Build the :class:`EnvSpec` of a task by instantiating it once (cheap)."""
    env_id = resolve_env_id(name)
    env = gym.make(env_id)
    try:
        obs_space, act_space = env.observation_space, env.action_space
        if not isinstance(obs_space, gym.spaces.Box) or len(obs_space.shape) != 1:
            raise ValueError(f"{env_id}: only flat Box observation spaces are supported")
        max_steps = env.spec.max_episode_steps if env.spec is not None else None
        if max_steps is None:
            raise ValueError(f"{env_id}: needs a TimeLimit (max_episode_steps)")
        if isinstance(act_space, gym.spaces.Discrete):
            return EnvSpec(env_id, int(obs_space.shape[0]), True, int(act_space.n), None, None,
                           int(max_steps))
        if isinstance(act_space, gym.spaces.Box) and len(act_space.shape) == 1:
            return EnvSpec(
                env_id,
                int(obs_space.shape[0]),
                False,
                int(act_space.shape[0]),
                tuple(float(x) for x in act_space.low),
                tuple(float(x) for x in act_space.high),
                int(max_steps),
            )
        raise ValueError(f"{env_id}: action space {act_space} is not Discrete or flat Box")
    finally:
        env.close()


def make_vector_env(name: str, n_envs: int, seed: int) -> gym.vector.SyncVectorEnv:
    """``n_envs`` copies of the task in a :class:`~gymnasium.vector.SyncVectorEnv`.

    Sub-environment ``i`` is seeded with ``seed + i`` on the first ``reset`` (the caller does
    ``envs.reset(seed=seed)``); the autoreset mode is ``SAME_STEP`` (see module docstring).
    """
    if not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"n_envs must be a positive int, got {n_envs!r}")
    env_id = resolve_env_id(name)
    fns = [lambda: gym.make(env_id) for _ in range(n_envs)]
    return gym.vector.SyncVectorEnv(fns, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)


class RunningMeanStd:
    r"""Running mean and variance of vectors, merged batch by batch (Chan et al. 1979).

    .. math::
        \delta = \bar x_B - \mu,\quad n' = n + n_B,\quad
        \mu' = \mu + \delta\, n_B / n',\quad
        M_2' = n\sigma^2 + n_B \sigma_B^2 + \delta^2 n n_B / n',\quad \sigma'^2 = M_2' / n'

    Parameters
    ----------
    dim : length of the vectors.
    """

    def __init__(self, dim: int):
        self.mean = np.zeros(dim, dtype=np.float64)
        self.var = np.ones(dim, dtype=np.float64)
        self.count = 0.0

    def update(self, x: np.ndarray) -> None:
        """Merge a batch ``x`` of shape (B, dim)."""
        x = np.asarray(x, dtype=np.float64).reshape(-1, self.mean.shape[0])
        if x.shape[0] == 0:
            return
        b_mean, b_var, b_n = x.mean(0), x.var(0), float(x.shape[0])
        if self.count == 0:
            self.mean, self.var, self.count = b_mean, b_var, b_n
            return
        delta = b_mean - self.mean
        tot = self.count + b_n
        m2 = self.var * self.count + b_var * b_n + delta**2 * self.count * b_n / tot
        self.mean = self.mean + delta * b_n / tot
        self.var = m2 / tot
        self.count = tot


def discounted_return_std(rewards: np.ndarray, dones: np.ndarray, ret: np.ndarray,
                          rms: RunningMeanStd, gamma: float) -> float:
    r"""Running std of the discounted return, for reward scaling (VecNormalize-style).

    Accumulates :math:`R_t = \gamma R_{t-1} + r_t` per environment (reset to 0 after an
    episode ends), merges the batch of :math:`R_t` into ``rms`` and returns
    :math:`\sqrt{\operatorname{Var}[R] + 10^{-8}}`. Dividing rewards by this positive constant
    leaves the optimal policy unchanged.

    Parameters
    ----------
    rewards, dones : (T, N) arrays of one rollout batch.
    ret : (N,) running discounted return per environment, updated in place.
    rms : one-dimensional :class:`RunningMeanStd`, updated in place.
    """
    rets = np.zeros_like(rewards)
    for t in range(rewards.shape[0]):
        ret[:] = ret * gamma + rewards[t]
        rets[t] = ret
        ret[dones[t]] = 0.0
    rms.update(rets.reshape(-1, 1))
    return math.sqrt(rms.var[0] + 1e-8)


def fill_task_defaults(cfg, base: dict, per_task: dict) -> None:
    """Set each task-dependent field of the config dataclass ``cfg`` that is still ``None`` to
    ``per_task[env_id][name]``, else ``base[name]`` (``env_id`` resolved from ``cfg.env``).
    The ``__post_init__`` of ``TrainConfig`` and ``ExpertConfig``: library and CLI alike."""
    unset = [k for k in base if getattr(cfg, k) is None]
    if unset:
        task = per_task.get(resolve_env_id(cfg.env), {})
        for k in unset:
            setattr(cfg, k, task.get(k, base[k]))
