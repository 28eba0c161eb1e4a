"""The in-memory demonstrations (:class:`Demonstrations`, the arrays of a demonstration file
of :mod:`continuous.demos.files`, checked on creation), their subsampling and :func:`save_demos`."""

from __future__ import annotations

import io
import os
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch

from continuous._io import atomic_write_bytes
from continuous.envs import EnvSpec
from continuous.rl.rollout import env_action


def _check_env_id(env_id: str, spec: EnvSpec) -> None:
    if env_id != spec.env_id:
        raise ValueError(f"demonstrations were recorded on {env_id!r}, not {spec.env_id!r}")


def _check_count(n, what: str) -> int:
    """``n`` as an int, or ``ValueError`` unless it is a positive int (not a bool)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"{what} must be a positive int, got {n!r}")
    return int(n)


def _readonly(x: np.ndarray) -> np.ndarray:
    x = np.array(x, copy=True)
    x.setflags(write=False)
    return x


@dataclass(frozen=True)
class Demonstrations:
    """Expert trajectories in the file format of :mod:`continuous.demos.files` (read-only arrays, checked on creation)."""

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    episode_boundaries: np.ndarray
    terminated: np.ndarray
    final_observations: np.ndarray
    env_id: str

    def __post_init__(self):
        obs = np.asarray(self.observations)
        if obs.ndim != 2:
            raise ValueError(f"observations must be (L, obs_dim), got shape {obs.shape}")
        length = obs.shape[0]
        if length == 0:
            raise ValueError("demonstrations are empty: observations has 0 rows")
        b = np.asarray(self.episode_boundaries)
        if b.ndim != 1 or b.shape[0] < 2:
            raise ValueError(f"episode_boundaries must be (n + 1,) with n >= 1, got {b.shape}")
        if not np.issubdtype(b.dtype, np.integer):
            raise ValueError(f"episode_boundaries must be integers, got dtype {b.dtype}")
        if b[0] != 0 or b[-1] != length or np.any(np.diff(b) <= 0):
            raise ValueError(
                "episode_boundaries must increase strictly from 0 to the number of transitions "
                f"({length}); got first {b[0]}, last {b[-1]}, min step {np.diff(b).min()}"
            )
        n = b.shape[0] - 1
        act = np.asarray(self.actions)
        if act.shape[0] != length or act.ndim not in (1, 2):
            raise ValueError(
                f"actions must be (L,) or (L, act_dim) with L = {length}, got shape {act.shape}"
            )
        checks = (("rewards", self.rewards, (length,)), ("terminated", self.terminated, (n,)),
                  ("final_observations", self.final_observations, (n, obs.shape[1])))
        for name, x, shape in checks:
            if np.asarray(x).shape != shape:
                raise ValueError(f"{name} has shape {np.asarray(x).shape}, expected {shape}")
        for name in ("observations", "actions", "rewards", "final_observations"):
            x = np.asarray(getattr(self, name))
            if not np.issubdtype(x.dtype, np.number):
                raise ValueError(f"{name} must be numeric, got dtype {x.dtype}")
            if not np.all(np.isfinite(x)):
                bad = int(np.sum(~np.isfinite(x)))
                raise ValueError(f"{name} contains {bad} NaN/inf entries")
        if np.asarray(self.terminated).dtype != bool:
            raise ValueError(f"terminated must be bool, got dtype {np.asarray(self.terminated).dtype}")
        for name in ("observations", "actions", "rewards", "episode_boundaries", "terminated",
                     "final_observations"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))
        object.__setattr__(self, "env_id", str(self.env_id))

    @property
    def n_trajectories(self) -> int:
        """Number of trajectories n."""
        return int(self.episode_boundaries.shape[0] - 1)

    @property
    def lengths(self) -> np.ndarray:
        """(n,) lengths of the trajectories."""
        return np.diff(self.episode_boundaries)

    @property
    def returns(self) -> np.ndarray:
        """(n,) undiscounted true returns of the trajectories."""
        return np.add.reduceat(self.rewards.astype(np.float64), self.episode_boundaries[:-1])

    @property
    def episode_step(self) -> np.ndarray:
        """(L,) index of each transition inside its trajectory."""
        return np.arange(self.observations.shape[0]) - np.repeat(
            self.episode_boundaries[:-1], self.lengths
        )

    def first(self, n: int) -> Demonstrations:
        """The first ``n`` trajectories (``--demos N``)."""
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"number of demonstrations must be a positive int, got {n!r}")
        if n > self.n_trajectories:
            raise ValueError(
                f"asked for {n} demonstrations, the file has only {self.n_trajectories}"
            )
        end = int(self.episode_boundaries[n])
        return Demonstrations(
            self.observations[:end], self.actions[:end], self.rewards[:end],
            self.episode_boundaries[: n + 1], self.terminated[:n],
            self.final_observations[:n], self.env_id,
        )

    def check_spec(self, spec: EnvSpec) -> None:
        """Raise ``ValueError`` unless the demos fit the env: id, observation and action dims,
        action dtype and range."""
        _check_env_id(self.env_id, spec)
        if self.observations.shape[1] != spec.obs_dim:
            raise ValueError(
                f"observations have dimension {self.observations.shape[1]}, "
                f"{spec.env_id} has {spec.obs_dim}"
            )
        a = self.actions
        if spec.discrete:
            if a.ndim != 1 or not np.issubdtype(a.dtype, np.integer):
                raise ValueError(
                    f"{spec.env_id} has Discrete actions: actions must be (L,) integers, "
                    f"got shape {a.shape} dtype {a.dtype}"
                )
            if a.min() < 0 or a.max() >= spec.act_dim:
                raise ValueError(
                    f"actions must lie in [0, {spec.act_dim}), got range [{a.min()}, {a.max()}]"
                )
        else:
            if a.ndim != 2 or a.shape[1] != spec.act_dim:
                raise ValueError(
                    f"actions have shape {a.shape}, {spec.env_id} needs (L, {spec.act_dim})"
                )
            lo, hi = np.asarray(spec.action_low), np.asarray(spec.action_high)
            if np.any(a < lo - 1e-6) or np.any(a > hi + 1e-6):
                raise ValueError(f"actions lie outside the action bounds [{lo}, {hi}]")

    @classmethod
    def from_policy(cls, policy, spec: EnvSpec, n_trajectories: int, seed: int = 0,
                    deterministic: bool = True) -> Demonstrations:
        """Record ``n_trajectories`` episodes of ``policy`` (mean / arg-max action if
        ``deterministic``); episode k is seeded with ``seed + k``."""
        env = gym.make(spec.env_id)
        obs_l, act_l, rew_l, bounds, term, finals = [], [], [], [0], [], []
        gen = torch.Generator().manual_seed(seed)
        for k in range(n_trajectories):
            obs, _ = env.reset(seed=seed + k)
            while True:
                with torch.no_grad():
                    o = torch.as_tensor(obs, dtype=torch.float32)[None]
                    if deterministic:
                        a = policy.mode(o)[0]
                    elif spec.discrete:
                        a = torch.multinomial(policy.dist(o).probs, 1, generator=gen)[0, 0]
                    else:
                        a = policy.sample(o, generator=gen)[0]
                a = env_action(spec, a.numpy())
                nxt, r, te, tr, _ = env.step(a)
                obs_l.append(obs)
                act_l.append(a)
                rew_l.append(r)
                obs = nxt
                if te or tr:
                    bounds.append(len(obs_l))
                    term.append(bool(te))
                    finals.append(nxt)
                    break
        env.close()
        return cls(
            np.asarray(obs_l, dtype=np.float32),
            np.asarray(act_l, dtype=np.int64 if spec.discrete else np.float32),
            np.asarray(rew_l, dtype=np.float32),
            np.asarray(bounds, dtype=np.int64),
            np.asarray(term, dtype=bool),
            np.asarray(finals, dtype=np.float32),
            spec.env_id,
        )


#: Mixed into the seed of the subsampling offsets so that they are independent of every other
#: stream drawn from the run's seed.
_SUBSAMPLE_STREAM = 0x5AB5


@dataclass(frozen=True)
class DemoSubsample:
    r"""Every k-th state-action pair of each trajectory, from a random per-trajectory offset.

    GAIL's experiments (Ho & Ermon 2016; ``data_subsamp_freq`` = 20 on 1000-step MuJoCo
    trajectories), followed by the WAIL paper (Sec. 5, "each expert trajectory contains about 50
    state-action pairs"), keep from trajectory :math:`j` (length :math:`T_j`, first row
    :math:`b_j`) the pairs

    .. math::
        K_j = \{\, b_j + o_j + i k_j \;:\; i \ge 0,\ o_j + i k_j < T_j \,\}, \qquad
        k_j = \min(k, T_j), \quad o_j \sim \mathcal U\{0, \dots, k_j - 1\}.

    Each step of the trajectory is kept with probability :math:`1/k_j`, so a kept pair stands
    for :math:`k_j` real steps: the weights :math:`w_t = k_j` make
    :math:`\sum_{t \in K_j} w_t f(s_t, a_t)` an unbiased (Horvitz-Thompson) estimate of the
    full trajectory's :math:`\sum_{t < T_j} f(s_t, a_t)`, and its real mass
    :math:`k_j |K_j|` differs from :math:`T_j` by less than :math:`k_j` (the rounding of
    :math:`T_j / k_j`). The absorbing-state weight :math:`H - T_j` of a terminated trajectory
    depends on :math:`T_j` only and is unchanged (:func:`continuous.rewards.demo_samples`).
    ``k = 1`` keeps every pair with weight 1.

    Attributes
    ----------
    k : the subsampling period :math:`k \ge 1`.
    offsets : (n,) int64, :math:`o_j`.
    rows : (m,) int64, the kept rows of the demonstration arrays, increasing.
    weights : (m,) float64, :math:`k_j` of each kept row's trajectory.
    """

    k: int
    offsets: np.ndarray
    rows: np.ndarray
    weights: np.ndarray


def subsample_offsets(lengths: np.ndarray, k: int, seed: int) -> np.ndarray:
    r"""(n,) offsets :math:`o_j \sim \mathcal U\{0..\min(k, T_j) - 1\}`; trajectory j's draw
    comes from its own stream ``SeedSequence([stream, seed, j])``, so it does not depend on how
    many trajectories are used (``--demos N`` keeps the first N, their offsets unchanged)."""
    k = _check_period(k)
    return np.array([np.random.default_rng([_SUBSAMPLE_STREAM, int(seed), j]).integers(
        min(k, int(t))) for j, t in enumerate(np.asarray(lengths))], dtype=np.int64)


def _check_period(k) -> int:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"demo_subsample (the period k) must be an int >= 1, got {k!r}")
    return int(k)


def check_demo_subsample(demos: Demonstrations, k) -> int:
    """Return the period ``k`` (``--demo-subsample``) after checking that it is an int >= 1
    and no longer than the longest trajectory of ``demos``: a longer period keeps one pair per
    trajectory, as the longest length would, which no one asks for on purpose (``ValueError``
    naming ``demo_subsample``, the period and the longest length)."""
    k = _check_period(k)
    longest, n = int(demos.lengths.max()), demos.n_trajectories
    if k > longest:
        raise ValueError(
            f"demo_subsample: a period of {k} is longer than the longest demonstration used "
            f"({longest} steps, {n} {'trajectory' if n == 1 else 'trajectories'}): each "
            f"trajectory would keep a single pair; use a period of at most {longest}")
    return k


def subsample_demos(demos: Demonstrations, k: int, seed: int = 0,
                    offsets: np.ndarray | None = None) -> DemoSubsample:
    r"""The pairs :math:`K_j` of :class:`DemoSubsample` for every trajectory of ``demos``
    (``offsets``: given :math:`o_j`, each in ``[0, min(k, T_j))``; default: drawn by
    :func:`subsample_offsets` from ``seed``)."""
    k = _check_period(k)
    lengths = demos.lengths
    if offsets is None:
        offsets = subsample_offsets(lengths, k, seed)
    offsets = np.asarray(offsets, dtype=np.int64)
    k_j = np.minimum(k, lengths)
    if offsets.shape != lengths.shape or np.any(offsets < 0) or np.any(offsets >= k_j):
        raise ValueError(f"offsets must be ({lengths.shape[0]},) with 0 <= o_j < min(k, T_j), "
                         f"got {offsets.tolist()}")
    rows, weights = [], []
    for b, t, o, kj in zip(demos.episode_boundaries[:-1], lengths, offsets, k_j, strict=True):
        r = np.arange(b + o, b + t, kj, dtype=np.int64)
        rows.append(r)
        weights.append(np.full(r.shape[0], float(kj)))
    return DemoSubsample(k, _readonly(offsets), _readonly(np.concatenate(rows)),
                         _readonly(np.concatenate(weights)))


def save_demos(demos: Demonstrations, path: str | os.PathLike) -> None:
    """Write ``demos`` in the file format of :mod:`continuous.demos.files` (atomic: temporary file, then rename)."""
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        observations=demos.observations,
        actions=demos.actions,
        rewards=demos.rewards,
        episode_boundaries=demos.episode_boundaries,
        terminated=demos.terminated,
        final_observations=demos.final_observations,
        env_id=np.array(demos.env_id),
    )
    atomic_write_bytes(path, buf.getvalue())
