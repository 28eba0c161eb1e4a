"""Demonstration files: one documented format, a validated loader, shipped data access.

File format (``numpy.savez_compressed``), for ``n`` trajectories with ``L`` transitions in all:

=======================  ======================  ===========================================
key                      shape / dtype           meaning
=======================  ======================  ===========================================
``observations``         (L, obs_dim) float32    :math:`s_t` of every transition, trajectory
                                                 after trajectory
``actions``              (L, act_dim) float32    the action the environment received (Box:
                         or (L,) int64           clipped to the bounds; Discrete: index)
``rewards``              (L,) float32            true reward (evaluation only, never learned)
``episode_boundaries``   (n + 1,) int64          trajectory k is rows ``b[k]:b[k+1]``;
                                                 ``b[0] = 0``, ``b[n] = L``, increasing
``terminated``           (n,) bool               trajectory k ended in a terminal state (not
                                                 by the time limit), see absorbing states in
                                                 :mod:`continuous.rewards`
``final_observations``   (n, obs_dim) float32    the observation after the last action
``env_id``               () str                  gymnasium id the demos were recorded on
=======================  ======================  ===========================================

:func:`load_demos` checks every key, dtype, shape and finiteness and that the file belongs to
the environment asked for, and raises ``FileNotFoundError`` / ``ValueError`` naming the
problem. ``n_trajectories`` (the CLI's ``--demos N``) keeps the *first* N trajectories;
:func:`~continuous.demos.dataset.subsample_demos` (the CLI's ``--demo-subsample k``) keeps
every k-th pair of each, as in GAIL's and the WAIL paper's experiments.

A task whose ``demos.npz`` would be too large to ship (Humanoid: 25 MB) ships
``demos.replay.npz`` instead: reset seeds and actions, from which :mod:`continuous.demos.replay`
rebuilds the same arrays bit for bit (checked by a digest per trajectory); :func:`load_demos`
reads either, and :func:`shipped_demos_path` returns whichever the task has. The in-memory
type :class:`~continuous.demos.dataset.Demonstrations` and its subsampling live in
:mod:`continuous.demos.dataset`, below both this module and :mod:`continuous.demos.replay`.
Minari conversion is in :mod:`continuous.demos.minari`, the command line
(``python -m continuous.demos``) in :mod:`continuous.demos.__main__`.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from continuous._io import file_sha256
from continuous.demos.dataset import Demonstrations, _check_count, _check_env_id, save_demos
from continuous.demos.replay import (
    is_replay_file,
    read_replay_header,
    replay_demos,
    save_replay_demos,
)
from continuous.envs import EnvSpec, env_spec, resolve_env_id, short_name
from continuous.networks import load_expert_policy

DATA_DIR = Path(__file__).resolve().parents[1] / "data"

_KEYS = ("observations", "actions", "rewards", "episode_boundaries", "terminated",
         "final_observations", "env_id")


#: Reset seed of the first exported demonstration (trajectory k: ``DEMO_SEED + k``), apart from
#: the seeds of training and evaluation episodes.
DEMO_SEED = 4_000_000


def shipped_demos_path(env: str) -> Path:
    """Path of the demonstrations shipped for ``env``: ``continuous/data/{env}/demos.npz``, or
    ``demos.replay.npz`` (:mod:`continuous.demos.replay`) when only that one is there."""
    d = DATA_DIR / short_name(resolve_env_id(env))
    full, replay = d / "demos.npz", d / "demos.replay.npz"
    return replay if replay.is_file() and not full.is_file() else full


def demo_fingerprints(path: str | os.PathLike) -> frozenset[str]:
    """SHA-256 fingerprints under which a run's recorded demonstration file counts as the same:
    the file's own, and for a replay file also that of the full file it was made from (its
    ``source_sha256``): every successful load of a replay file rebuilds that file's arrays bit
    for bit (:func:`continuous.demos.replay.replay_demos` checks a digest per trajectory), so a
    run recorded on the full file trained on the same demonstrations."""
    own = file_sha256(path)
    if not is_replay_file(path):
        return frozenset({own})
    source = read_replay_header(path)["source_sha256"]
    return frozenset({own, source} if source else {own})


def load_demos(
    path: str | os.PathLike, env: str | EnvSpec | None = None, n_trajectories: int | None = None
) -> Demonstrations:
    """Load and validate a demonstration file.

    Parameters
    ----------
    path : the ``.npz`` file.
    env : short name, gymnasium id or :class:`EnvSpec` to check the demos against (optional).
    n_trajectories : keep only the first N trajectories (``None``: all).

    Raises
    ------
    FileNotFoundError : the file does not exist.
    ValueError : a key is missing, a shape/dtype is wrong, values are NaN/inf, the file is
        empty, or it belongs to another environment.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"demonstration file not found: {path}"
                                + (" (it is a directory)" if path.is_dir() else ""))
    if is_replay_file(path):
        head = read_replay_header(path)
        spec = None
        if env is not None:  # a file of another task fails here, before its replay
            spec = env if isinstance(env, EnvSpec) else env_spec(env)
            try:
                _check_env_id(head["env_id"], spec)
            except ValueError as e:
                raise ValueError(f"{path}: {e}") from None
        n = n_trajectories
        if n is not None:
            _check_count(n, "number of demonstrations")
        demos = replay_demos(path, None if n is None else min(int(n), head["seeds"].shape[0]))
        if spec is not None:
            try:
                demos.check_spec(spec)
            except ValueError as e:
                raise ValueError(f"{path}: {e}") from None
        return demos if n is None else demos.first(n)
    if not zipfile.is_zipfile(path):
        with open(path, "rb") as fh:
            head = fh.read(6)
        kind = ("empty" if not head else "a single .npy array" if head == b"\x93NUMPY"
                else "a pickle" if head[:1] == b"\x80" else "not a zip archive")
        raise ValueError(f"{path} is not an .npz demonstration file (a numpy.savez zip "
                         f"archive of the keys {list(_KEYS)}): it is {kind}")
    try:
        with np.load(path, allow_pickle=False) as f:
            files = list(f.files)
            data = {}
            for k in _KEYS:
                if k in files:
                    try:
                        data[k] = f[k]
                    except ValueError as e:
                        if "allow_pickle" not in str(e):
                            raise
                        raise ValueError(f"{path}: {k} is an array of Python objects; "
                                         "demonstration files hold numeric arrays only") from None
    except ValueError as e:
        if str(e).startswith(str(path)):
            raise
        raise ValueError(f"{path} is not a readable .npz demonstration file: {e}") from None
    except Exception as e:  # truncated or corrupt archive
        raise ValueError(f"{path} is not a readable .npz demonstration file "
                         f"({type(e).__name__}: {e})") from None
    missing = [k for k in _KEYS if k not in data]
    if missing:
        raise ValueError(f"{path}: missing keys {missing} (has {sorted(files)})")
    data["env_id"] = str(data["env_id"])
    try:
        demos = Demonstrations(**data)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    if env is not None:
        spec = env if isinstance(env, EnvSpec) else env_spec(env)
        try:
            demos.check_spec(spec)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from None
    if n_trajectories is not None:
        demos = demos.first(n_trajectories)
    return demos


#: The largest demonstration file the repository ships (bytes): an exporter writing shipped data
#: (``--replace-shipped``) writes a larger ``demos.npz`` as ``demos.replay.npz`` instead.
SHIP_LIMIT = 8_000_000


def save_export_demos(demos: Demonstrations, out_dir: str | os.PathLike, shipped: bool,
                      keep_full: str | os.PathLike | None = None, seed: int = DEMO_SEED,
                      limit: int = SHIP_LIMIT) -> str:
    """Write an exporter's demonstrations (trajectory k reset with ``seed + k``) into
    ``out_dir`` and return the file name: ``demos.npz``, or, for ``shipped`` data whose
    ``demos.npz`` is larger than ``limit`` bytes, ``demos.replay.npz``
    (:func:`continuous.demos.replay.save_replay_demos`, checked by replaying; the full file is
    moved to ``keep_full`` when given, else removed). The other of the two names is removed
    from ``out_dir``, so that no stale file of an earlier export is left beside the new one."""
    out = Path(out_dir)
    full, replay = out / "demos.npz", out / "demos.replay.npz"
    save_demos(demos, full)
    if not shipped or full.stat().st_size <= limit:
        replay.unlink(missing_ok=True)
        return full.name
    save_replay_demos(demos, seed + np.arange(demos.n_trajectories), replay,
                      source_sha256=file_sha256(full))
    if keep_full is not None:
        Path(keep_full).parent.mkdir(parents=True, exist_ok=True)
        os.replace(full, keep_full)
    else:
        full.unlink()
    return replay.name


def expert_demos(env: str, n_trajectories: int = 25, seed: int = DEMO_SEED) -> Demonstrations:
    """``n_trajectories`` episodes of ``env``'s shipped expert (``expert_policy.pt``) with its
    deterministic action, episode k reset with ``seed + k``: the exporters' recipe
    (:mod:`continuous.experts.trpo`, :mod:`continuous.experts.sac`), so on the machine that exported
    them these are the shipped demonstrations."""
    n_trajectories = _check_count(n_trajectories, "n_trajectories")
    spec = env_spec(env)
    path = shipped_demos_path(env).parent / "expert_policy.pt"
    if not path.is_file():
        raise FileNotFoundError(f"env: no shipped expert for {spec.env_id} (looked for {path})")
    return Demonstrations.from_policy(load_expert_policy(str(path), spec), spec,
                                      n_trajectories, seed=seed, deterministic=True)
