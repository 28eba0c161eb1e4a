"""On-policy sampling from a vector environment, with a capturable state for exact resume.

:class:`Sampler` owns a :class:`gymnasium.vector.SyncVectorEnv`, the current observation of
each sub-environment and the running (true-reward) return and length of each unfinished
episode. :meth:`Sampler.collect` runs the policy for ``T`` steps in all ``N`` environments and
returns a :class:`RolloutBatch` (time first). :meth:`Sampler.state_dict` captures everything
needed to continue bit-for-bit: the simulator state of every sub-environment (MuJoCo's full
integration state, or a classic-control env's ``state``), its RNG, its TimeLimit counter, the
current observations and the episode accumulators.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch

from continuous.envs import EnvSpec, make_vector_env


@dataclass(frozen=True)
class RolloutBatch:
    """``T`` steps of ``N`` environments (arrays are (T, N, ...), time first).

    Attributes
    ----------
    obs : (T, N, obs_dim) raw observations :math:`s_t`.
    actions : (T, N, act_dim) float (unclipped Gaussian samples) or (T, N) int.
    next_obs : (T, N, obs_dim) the state after the step: the final observation of an episode
        when it ended at t (``infos["final_obs"]``), otherwise :math:`s_{t+1}`.
    rewards : (T, N) true environment rewards (expert training and monitoring only).
    terminated : (T, N) bool, the episode ended in a terminal state at t (MDP termination).
    truncated : (T, N) bool, the episode was cut by the time limit at t (not an MDP event).
    episode_step : (T, N) int, index of step t inside its episode (0 for the first step).
    episode_returns, episode_lengths : true returns and lengths of episodes finished in the batch.
    """

    obs: np.ndarray
    actions: np.ndarray
    next_obs: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    episode_step: np.ndarray
    episode_returns: tuple[float, ...]
    episode_lengths: tuple[int, ...]

    @property
    def dones(self) -> np.ndarray:
        """(T, N) bool, the episode ended at t for either reason."""
        return self.terminated | self.truncated

    @property
    def n_steps(self) -> int:
        """Number of environment steps in the batch, ``T * N``."""
        return int(self.rewards.size)


def env_action(spec: EnvSpec, actions: np.ndarray) -> np.ndarray:
    """The action sent to the environment: clipped to the Box bounds, or int indices."""
    if spec.discrete:
        return actions.astype(np.int64)
    return np.clip(actions, np.asarray(spec.action_low), np.asarray(spec.action_high))


def _env_state(env: gym.Env) -> dict:
    base = env.unwrapped
    st: dict = {"np_random": copy.deepcopy(base.np_random.bit_generator.state)}
    # TimeLimit counter and OrderEnforcing flag live on wrappers
    e = env
    while isinstance(e, gym.Wrapper):
        if hasattr(e, "_elapsed_steps"):
            st["elapsed_steps"] = e._elapsed_steps
        e = e.env
    if hasattr(base, "data") and hasattr(base, "model"):  # MuJoCo
        import mujoco  # lazy: only the MuJoCo tasks need the simulator's bindings

        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        buf = np.empty(mujoco.mj_stateSize(base.model, spec))
        mujoco.mj_getState(base.model, base.data, buf, spec)
        st["mujoco"] = buf
    else:  # classic control
        st["attrs"] = {
            k: copy.deepcopy(getattr(base, k))
            for k in ("state", "steps_beyond_terminated")
            if hasattr(base, k)
        }
    return st


def _set_env_state(env: gym.Env, st: dict) -> None:
    base = env.unwrapped
    base.np_random.bit_generator.state = st["np_random"]
    e = env
    while isinstance(e, gym.Wrapper):
        if hasattr(e, "_elapsed_steps") and "elapsed_steps" in st:
            e._elapsed_steps = st["elapsed_steps"]
        if hasattr(e, "_has_reset"):
            e._has_reset = True
        e = e.env
    if "mujoco" in st:
        import mujoco  # lazy: only the MuJoCo tasks need the simulator's bindings

        mujoco.mj_setState(base.model, base.data, st["mujoco"], mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(base.model, base.data)
    else:
        for k, v in st["attrs"].items():
            setattr(base, k, copy.deepcopy(v))


class Sampler:
    """Runs a policy in ``n_envs`` copies of a task (see module docstring).

    Parameters
    ----------
    spec : the task's :class:`~continuous.envs.EnvSpec`.
    n_envs : number of parallel sub-environments.
    seed : seeds the sub-environments (``seed + i``) on the first reset.
    """

    def __init__(self, spec: EnvSpec, n_envs: int, seed: int):
        self.spec = spec
        self.n_envs = n_envs
        self.envs = make_vector_env(spec.env_id, n_envs, seed)
        obs, _ = self.envs.reset(seed=seed)
        self.obs = np.asarray(obs, dtype=np.float64)
        self.ep_return = np.zeros(n_envs)
        self.ep_len = np.zeros(n_envs, dtype=np.int64)
        self.total_steps = 0

    def collect(self, policy: torch.nn.Module, n_steps: int, deterministic: bool = False
                ) -> RolloutBatch:
        """Run ``policy`` for ``n_steps`` steps in every sub-environment (torch global RNG)."""
        if n_steps < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps}")
        n, d = self.n_envs, self.spec.obs_dim
        obs_b = np.zeros((n_steps, n, d))
        nobs_b = np.zeros((n_steps, n, d))
        act_shape = (n_steps, n) if self.spec.discrete else (n_steps, n, self.spec.act_dim)
        act_b = np.zeros(act_shape, dtype=np.int64 if self.spec.discrete else np.float64)
        rew_b = np.zeros((n_steps, n))
        term_b = np.zeros((n_steps, n), dtype=bool)
        trunc_b = np.zeros((n_steps, n), dtype=bool)
        step_b = np.zeros((n_steps, n), dtype=np.int64)
        ep_returns: list[float] = []
        ep_lengths: list[int] = []
        for t in range(n_steps):
            with torch.inference_mode():  # same numbers as no_grad, ~12% less overhead
                o = torch.as_tensor(self.obs, dtype=torch.float32)
                a = policy.mode(o) if deterministic else policy.sample(o)
            a = a.numpy()
            obs_b[t] = self.obs
            act_b[t] = a
            step_b[t] = self.ep_len
            nxt, rew, term, trunc, infos = self.envs.step(env_action(self.spec, a))
            nxt = np.asarray(nxt, dtype=np.float64)
            done = np.logical_or(term, trunc)
            nobs_b[t] = nxt
            if done.any():  # the state after an ending step is its final observation
                fin = infos["final_obs"]
                for i in np.flatnonzero(done):
                    nobs_b[t, i] = fin[i]
            rew_b[t], term_b[t], trunc_b[t] = rew, term, trunc
            self.ep_return += rew
            self.ep_len += 1
            for i in np.flatnonzero(done):
                ep_returns.append(float(self.ep_return[i]))
                ep_lengths.append(int(self.ep_len[i]))
                self.ep_return[i] = 0.0
                self.ep_len[i] = 0
            self.obs = nxt
        self.total_steps += n_steps * n
        return RolloutBatch(obs_b, act_b, nobs_b, rew_b, term_b, trunc_b, step_b,
                            tuple(ep_returns), tuple(ep_lengths))

    def state_dict(self) -> dict:
        """Everything needed to continue sampling exactly (picklable)."""
        return {
            "envs": [_env_state(e) for e in self.envs.envs],
            "obs": self.obs.copy(),
            "ep_return": self.ep_return.copy(),
            "ep_len": self.ep_len.copy(),
            "total_steps": self.total_steps,
        }

    def load_state_dict(self, st: dict) -> None:
        """Restore a :meth:`state_dict` (the env must be the same task with the same n_envs)."""
        if len(st["envs"]) != self.n_envs:
            raise ValueError(f"state has {len(st['envs'])} envs, sampler has {self.n_envs}")
        for e, s in zip(self.envs.envs, st["envs"], strict=True):
            _set_env_state(e, s)
        self.obs = st["obs"].copy()
        self.ep_return = st["ep_return"].copy()
        self.ep_len = st["ep_len"].copy()
        self.total_steps = st["total_steps"]

    def close(self) -> None:
        """Close the vector env."""
        self.envs.close()


@dataclass(frozen=True)
class EvalResult:
    """Returns and lengths of ``n_episodes`` evaluation episodes."""

    returns: tuple[float, ...]
    lengths: tuple[int, ...]

    @property
    def mean(self) -> float:
        """Mean return."""
        return float(np.mean(self.returns))

    @property
    def std(self) -> float:
        """Standard deviation of the return."""
        return float(np.std(self.returns))


def evaluate(policy: torch.nn.Module | None, spec: EnvSpec, n_episodes: int = 50, seed: int = 0,
             deterministic: bool = True, n_envs: int = 10) -> EvalResult:
    """Run ``n_episodes`` full episodes with ``policy`` (``None``: uniform random actions).

    Episodes are distributed over ``n_envs`` sub-environments seeded from ``seed``; exactly the
    first ``n_episodes`` finished episodes are kept. Does not touch the torch global RNG when
    ``deterministic`` (stochastic evaluation uses a private generator seeded by ``seed``).
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    n_envs = min(n_envs, n_episodes)
    envs = make_vector_env(spec.env_id, n_envs, seed)
    obs, _ = envs.reset(seed=seed)
    envs.action_space.seed(seed)
    gen = torch.Generator().manual_seed(seed)
    ep_ret, ep_len = np.zeros(n_envs), np.zeros(n_envs, dtype=np.int64)
    returns: list[float] = []
    lengths: list[int] = []
    # each env runs whole episodes; to avoid bias toward short episodes, env i contributes
    # only its first ceil(n_episodes / n_envs) episodes
    quota = -(-n_episodes // n_envs)
    count = np.zeros(n_envs, dtype=np.int64)
    per_env: list[list[tuple[float, int]]] = [[] for _ in range(n_envs)]
    while (count < quota).any():
        if policy is None:
            a = envs.action_space.sample()
        else:
            with torch.inference_mode():
                o = torch.as_tensor(obs, dtype=torch.float32)
                if deterministic:
                    a = policy.mode(o)
                elif spec.discrete:
                    a = torch.multinomial(policy.dist(o).probs, 1, generator=gen).squeeze(-1)
                else:
                    a = policy.sample(o, generator=gen)
            a = env_action(spec, a.numpy())
        obs, rew, term, trunc, _ = envs.step(a)
        ep_ret += rew
        ep_len += 1
        for i in np.flatnonzero(np.logical_or(term, trunc)):
            if count[i] < quota:
                per_env[i].append((float(ep_ret[i]), int(ep_len[i])))
                count[i] += 1
            ep_ret[i], ep_len[i] = 0.0, 0
    envs.close()
    flat = [x for k in range(quota) for lst in per_env for x in lst[k : k + 1]][:n_episodes]
    returns = [r for r, _ in flat]
    lengths = [n for _, n in flat]
    return EvalResult(tuple(returns), tuple(lengths))
