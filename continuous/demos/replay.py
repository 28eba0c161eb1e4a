r"""Compact demonstration files: the reset seeds and the actions, replayed into observations.

A trajectory of a gymnasium task whose dynamics are deterministic (every task here: MuJoCo and
the classic-control tasks) is a function of its reset seed and its actions,

.. math::
    s_0 = \mathrm{reset}(\text{seed}_k), \qquad s_{t+1} = f(s_t, a_t),

so a demonstration file need not store the observations: Humanoid-v5's 25 demonstrations
(24,205 pairs of 348-dimensional float32 observations) are 25 MB as a ``demos.npz`` and 1.5 MB
as seeds + actions. :func:`replay_demos` rebuilds the observations by stepping the environment
and checks every trajectory against a SHA-256 digest of the arrays it was made from, so a
replay file loads as *the same arrays* as the full file or not at all.

File format (``numpy.savez_compressed``), ``n`` trajectories, ``L`` transitions in all:

=======================  ======================  ===========================================
key                      shape / dtype           meaning
=======================  ======================  ===========================================
``format``               () str                  ``"wail-ref/replay/1"``
``env_id``               () str                  gymnasium id (``gymnasium.make`` defaults)
``seeds``                (n,) int64              ``env.reset(seed=seeds[k])`` of trajectory k
``actions``              (L, act_dim) float32    as in :mod:`continuous.demos.files`
                         or (L,) int64
``rewards``              (L,) float32            the recorded rewards (checked by the replay)
``episode_boundaries``   (n + 1,) int64          as in :mod:`continuous.demos.files`
``terminated``           (n,) bool               as in :mod:`continuous.demos.files`
``trajectory_sha256``    (n,) str                :func:`trajectory_digest` of trajectory k
``source_sha256``        () str                  SHA-256 of the full file it was made from
``made_with``            () str                  mujoco / gymnasium / numpy versions
=======================  ======================  ===========================================

Why a digest and not a tolerance: open-loop replay is chaotic. Measured on Humanoid-v5
(2026-12-22, mujoco 4.2.0): adding 1e-12 to the initial joint velocities and replaying the
recorded actions changes the observations by 5e-6 (relative) after 300 steps and the humanoid
falls at step 596 instead of finishing 1000. The same build on the same CPU replays bit for bit
(every trajectory of the shipped file); another MuJoCo build or CPU may round differently,
and then the replay is not the demonstration (measured: Hopper's shipped demonstrations,
recorded with mujoco 4.0.1, replay exactly with 4.0.1 and not with 4.1.0; HalfCheetah's,
recorded with 4.2.0, replay with 4.0.1 into a run of return 302 instead of 11,704; Humanoid's
replay exactly with 4.0.1, 4.1.0 and 4.2.0: ``studies.replay_sensitivity``). :func:`replay_demos` refuses it, naming the first
step whose reward differs, and the error says how to regenerate the demonstrations on that
machine from the shipped expert (``python -m continuous.demos from-expert``).

:func:`save_replay_demos` replays before it writes, so a file whose actions do not rebuild the
given demonstrations (a wrong seed, a non-deterministic environment, actions the environment
received in another precision) is never written.
"""

from __future__ import annotations

import functools
import hashlib
import io
import os
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np

from continuous._io import atomic_write_bytes
from continuous.demos.dataset import Demonstrations
from continuous.envs import env_spec

FORMAT = "wail-ref/replay/1"
_KEYS = ("format", "env_id", "seeds", "actions", "rewards", "episode_boundaries", "terminated",
         "trajectory_sha256", "source_sha256", "made_with")


def trajectory_digest(observations: np.ndarray, final_observation: np.ndarray,
                      rewards: np.ndarray, terminated: bool) -> str:
    r"""Hex SHA-256 of one trajectory's rebuilt arrays: the bytes of its float32 observations
    ``(T, obs_dim)``, final observation ``(obs_dim,)``, float32 rewards ``(T,)`` and the
    terminated flag, in that order (C order, little-endian)."""
    h = hashlib.sha256()
    for x in (observations, final_observation, rewards):
        h.update(np.ascontiguousarray(x, dtype="<f4").tobytes())
    h.update(b"\x01" if terminated else b"\x00")
    return h.hexdigest()


def _versions() -> str:
    try:
        import mujoco  # lazy: only the version is read; classic-control tasks work without it
        mj = mujoco.__version__
    except ImportError:  # classic control only
        mj = "none"
    return f"mujoco {mj}, gymnasium {gym.__version__}, numpy {np.__version__}"


class ReplayMismatch(ValueError):
    """A replay does not rebuild the recorded trajectory (``k``: its index, ``step``: the first
    step that differs, or ``None`` when only the digest does)."""

    def __init__(self, message: str, k: int, step: int | None):
        super().__init__(message)
        self.k, self.step = k, step


def _replay(env_id: str, seeds: np.ndarray, actions: np.ndarray, boundaries: np.ndarray,
            discrete: bool):
    """Yield ``(k, observations (T, obs_dim) float32, final (obs_dim,), rewards (T,) float32,
    terminated, ended_at)`` per trajectory; ``ended_at`` is the step after which the
    environment ended the episode early, ``-1`` if it had not ended at the recorded end, and
    ``None`` if it ended exactly there."""
    env = gym.make(env_id)
    try:
        for k, seed in enumerate(seeds):
            b0, b1 = int(boundaries[k]), int(boundaries[k + 1])
            obs, _ = env.reset(seed=int(seed))
            obs_l, rew_l, te, tr, ended_at = [], [], False, False, None
            for i in range(b0, b1):
                if te or tr:
                    ended_at = i - b0
                    break
                obs_l.append(obs)
                # float64, as the recorders send it (``env_action`` clips to float64 bounds):
                # a reward computed from the action itself (Hopper's control cost) rounds
                # differently in float32
                a = int(actions[i]) if discrete else actions[i].astype(np.float64)
                obs, r, te, tr, _ = env.step(a)
                rew_l.append(r)
            if ended_at is None and not (te or tr):
                ended_at = -1  # still running at the recorded end
            yield (k, np.asarray(obs_l, dtype=np.float32), np.asarray(obs, dtype=np.float32),
                   np.asarray(rew_l, dtype=np.float32), bool(te), ended_at)
    finally:
        env.close()


def save_replay_demos(demos, seeds, path: str | os.PathLike, source_sha256: str = "") -> None:
    """Write ``demos`` (a :class:`continuous.demos.dataset.Demonstrations`) as a replay file with reset
    seeds ``seeds`` ((n,) ints; trajectory k was recorded after ``env.reset(seed=seeds[k])``),
    after checking that replaying its actions rebuilds every trajectory exactly.

    Raises ``ValueError`` naming the argument: ``seeds`` of the wrong length or not integers,
    or the trajectory (and step) whose replay differs, with the likely cause.
    """
    seeds = np.asarray(seeds)
    n = demos.n_trajectories
    if seeds.shape != (n,) or not np.issubdtype(seeds.dtype, np.integer):
        raise ValueError(f"seeds must be ({n},) integers (one reset seed per trajectory), got "
                         f"shape {seeds.shape}, dtype {seeds.dtype}")
    spec = env_spec(demos.env_id)
    b = demos.episode_boundaries
    digests = [trajectory_digest(demos.observations[b[k]:b[k + 1]], demos.final_observations[k],
                                 demos.rewards[b[k]:b[k + 1]], bool(demos.terminated[k]))
               for k in range(n)]
    for k, obs, final, rew, te, ended_at in _replay(demos.env_id, seeds, demos.actions, b,
                                                     spec.discrete):
        want = demos.observations[b[k]:b[k + 1]]
        m = min(obs.shape[0], want.shape[0])
        bad = np.flatnonzero(np.any(obs[:m] != want[:m], axis=1))
        rec = demos.rewards[b[k]:b[k + 1]]
        where = ""
        if bad.size:
            where = f"observation {int(bad[0])} differs"
            if bad[0] == 0:
                where += f" (the first one: is seeds[{k}] = {int(seeds[k])} its reset seed?)"
        elif ended_at is not None:
            where = ("the environment did not end the episode at its recorded end"
                     if ended_at < 0 else f"the environment ended it after step {ended_at}")
        elif np.any(rew != rec):
            where = f"reward {int(np.flatnonzero(rew != rec)[0])} differs"
        elif te != bool(demos.terminated[k]) or np.any(final != demos.final_observations[k]):
            where = "the final observation or the terminated flag differs"
        if where:
            raise ValueError(
                f"demos: replaying trajectory {k} of {demos.env_id} from reset seed "
                f"{int(seeds[k])} does not rebuild it: {where}. A replay file needs the seed "
                "each trajectory was reset with, a deterministic environment, and the actions "
                "exactly as the environment received them")
    buf = io.BytesIO()
    np.savez_compressed(
        buf, format=np.array(FORMAT), env_id=np.array(demos.env_id),
        seeds=seeds.astype(np.int64), actions=demos.actions, rewards=demos.rewards,
        episode_boundaries=demos.episode_boundaries, terminated=demos.terminated,
        trajectory_sha256=np.array(digests), source_sha256=np.array(source_sha256),
        made_with=np.array(_versions()))
    atomic_write_bytes(path, buf.getvalue())


def is_replay_file(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a zip archive with a ``format`` member (a replay file)."""
    try:
        with zipfile.ZipFile(path) as z:
            return "format.npy" in z.namelist()
    except (zipfile.BadZipFile, OSError):
        return False


def read_replay_header(path: str | os.PathLike) -> dict:
    """The arrays of a replay file, checked for keys, shapes and dtypes (no replay)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as f:
            missing = [k for k in _KEYS if k not in f.files]
            if missing:
                raise ValueError(f"{path}: replay file without keys {missing}")
            d = {k: f[k] for k in _KEYS}
    except ValueError as e:
        if str(e).startswith(str(path)):
            raise
        raise ValueError(f"{path} is not a readable replay file: {e}") from None
    for k in ("format", "env_id", "source_sha256", "made_with"):
        d[k] = str(d[k])
    if d["format"] != FORMAT:
        raise ValueError(f"{path}: format {d['format']!r}, this version reads {FORMAT!r}")
    b = d["episode_boundaries"]
    n = b.shape[0] - 1 if b.ndim == 1 else -1
    for name, shape in (("seeds", (n,)), ("terminated", (n,)), ("trajectory_sha256", (n,))):
        if n < 1 or d[name].shape != shape:
            raise ValueError(f"{path}: {name} has shape {d[name].shape}, expected ({n},) for "
                             f"episode_boundaries of shape {b.shape}")
    if not np.issubdtype(b.dtype, np.integer) or b[0] != 0 or np.any(np.diff(b) <= 0):
        raise ValueError(f"{path}: episode_boundaries must be integers increasing strictly from "
                         f"0, got {b[:5].tolist()}...")
    length = int(b[-1])
    for name in ("actions", "rewards"):
        if d[name].ndim < 1 or d[name].shape[0] != length:
            raise ValueError(f"{path}: {name} has shape {d[name].shape}, expected {length} rows "
                             "(episode_boundaries[-1])")
    if not np.issubdtype(d["seeds"].dtype, np.integer):
        raise ValueError(f"{path}: seeds must be integers, got dtype {d['seeds'].dtype}")
    for name in ("actions", "rewards"):
        x = d[name]
        if not np.issubdtype(x.dtype, np.number) or not np.all(np.isfinite(x)):
            raise ValueError(f"{path}: {name} must be finite numbers (dtype {x.dtype})")
    return d


@functools.lru_cache(maxsize=8)
def _replay_cached(path: str, size: int, mtime_ns: int, n: int):
    """The rebuilt trajectories of ``path`` (first ``n``); keyed by the file's size and mtime,
    so that a changed file is replayed again. Demonstrations are immutable, so sharing one
    rebuilt copy between loads is safe (Humanoid's 25 take ~16 s to replay)."""
    d = read_replay_header(path)
    spec = env_spec(d["env_id"])
    length = d["rewards"].shape[0]
    want = (length,) if spec.discrete else (length, spec.act_dim)
    if d["actions"].shape != want:  # before stepping the env with them
        raise ValueError(f"{path}: actions have shape {d['actions'].shape}, {spec.env_id} "
                         f"needs {want}")
    b = d["episode_boundaries"][: n + 1]
    obs_l, finals = [], []
    for k, obs, final, rew, te, ended_at in _replay(d["env_id"], d["seeds"][:n], d["actions"],
                                                     b, spec.discrete):
        rec = d["rewards"][b[k]:b[k + 1]]
        digest_ok = ended_at is None and trajectory_digest(obs, final, rew, te) == str(
            d["trajectory_sha256"][k])
        if not digest_ok:
            m = min(rew.shape[0], rec.shape[0])
            diff = np.flatnonzero(rew[:m] != rec[:m])
            step = int(diff[0]) if diff.size else None
            if step is not None:
                what = (f"the first reward that differs is at step {step} ({rew[step]:.6g} here, "
                        f"{rec[step]:.6g} recorded)")
            elif ended_at is not None and ended_at >= 0:
                step, what = ended_at, f"the episode ended after step {ended_at} here"
            elif ended_at is not None:
                what = "the episode did not end at its recorded end here"
            else:
                what = "the rewards agree but the observations' digest does not"
            raise ReplayMismatch(
                f"{path}: replaying trajectory {k} (reset seed {int(d['seeds'][k])}) on this "
                f"machine does not rebuild the recorded demonstration: {what}. The file was made "
                f"with {d['made_with']}; this machine has {_versions()}. Replay is exact on the "
                "same build and CPU, but another build can round differently and the "
                "difference grows (chaotic dynamics). Regenerate the demonstrations here from "
                f"the shipped expert: `python -m continuous.demos from-expert --env "
                f"{d['env_id']} --out demos.npz`, then train with --demo-file demos.npz", k, step)
        obs_l.append(obs)
        finals.append(final)
    return Demonstrations(np.concatenate(obs_l), d["actions"][: b[-1]], d["rewards"][: b[-1]],
                          b.astype(np.int64), d["terminated"][:n], np.stack(finals), d["env_id"])


def replay_demos(path: str | os.PathLike, n_trajectories: int | None = None):
    """Rebuild the demonstrations of a replay file (the first ``n_trajectories``, default all)
    by stepping its environment from each recorded reset seed with the recorded actions.

    Returns a :class:`continuous.demos.dataset.Demonstrations` equal, array for array, to the file it
    was made from. Raises ``ValueError`` for a malformed file or ``n_trajectories`` out of
    range, and :class:`ReplayMismatch` (a ``ValueError``) when a trajectory's replay does not
    match its digest.
    """
    path = Path(path).resolve()
    d = read_replay_header(path)
    n_all = d["seeds"].shape[0]
    n = n_all if n_trajectories is None else n_trajectories
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= n_all:
        raise ValueError(f"n_trajectories must be an int in [1, {n_all}], got {n_trajectories!r}")
    st = path.stat()
    return _replay_cached(str(path), st.st_size, st.st_mtime_ns, int(n))
