"""Minari (Farama's standard for offline datasets of gymnasium tasks; optional, ``pip install
".[minari]"``): :func:`demos_from_minari` reads a *local* dataset (never downloads) and
:func:`demos_to_minari` writes one. From the command line (:mod:`continuous.demos.__main__`)::

    python -m continuous.demos from-minari NAME_OR_PATH --out demos.npz [--env hopper]
    python -m continuous.demos to-minari --env hopper [--dataset-id wail-ref/hopper/expert-v0]
    python -m continuous.train --env hopper --demo-file demos.npz

A converter rather than a training option: training keeps one validated on-disk format, so
``--demos N``, the demo file's fingerprint checked on ``--resume`` and ``results.json``'s
``demo_file`` work the same for every source, and Minari stays out of the training path.
Minari episode ``k`` (observations ``(T + 1, obs_dim)``, actions, rewards, terminations and
truncations ``(T,)``) is trajectory ``k``: ``observations[:-1]``, ``final_observations[k] =
observations[-1]``, ``terminated[k] = terminations[-1]`` (a termination before the last step
is an error).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from continuous._io import read_json
from continuous.demos.dataset import Demonstrations
from continuous.envs import EnvSpec, env_spec


def _import_minari():
    try:
        import minari  # lazy: Minari is the optional extra minari
    except ImportError:
        raise ImportError("Minari is not installed: pip install \".[minari]\" (or "
                          "\"minari[hdf5]\")") from None
    return minari


def _minari_data_path(dataset: str | os.PathLike) -> Path:
    """The ``data/`` directory of a local Minari dataset given by path or by id."""
    minari = _import_minari()
    p = Path(dataset)
    for cand in (p / "data", p):
        if (cand / "metadata.json").is_file():
            return cand
    from minari.storage.datasets_root_dir import get_dataset_path  # lazy: the extra minari

    root = os.environ.get("MINARI_DATASETS_PATH") or str(Path.home() / ".minari" / "datasets")
    if p.is_absolute() or str(dataset).startswith("."):
        raise FileNotFoundError(f"no Minari dataset at {p} (no data/metadata.json there)")
    data = Path(get_dataset_path(str(dataset))) / "data"
    if not (data / "metadata.json").is_file():
        local = sorted(minari.list_local_datasets())
        raise FileNotFoundError(
            f"no local Minari dataset {str(dataset)!r} under {root} (set MINARI_DATASETS_PATH "
            f"or give the dataset's directory; nothing is downloaded); local datasets: "
            f"{local if local else 'none'}")
    return data


def _read_episodes(ds, indices, unreadable):
    """``ds.iterate_episodes(indices)``, with the storage's errors (h5py's ``OSError`` of a
    truncated file, ...) raised as ``unreadable(error)`` (a ``ValueError`` naming the file)."""
    it = iter(ds.iterate_episodes(indices))
    while True:
        try:
            ep = next(it)
        except StopIteration:
            return
        except (OSError, KeyError, ValueError, RuntimeError) as e:
            raise unreadable(e) from None
        yield ep


def demos_from_minari(dataset: str | os.PathLike, env: str | EnvSpec | None = None,
                      n_episodes: int | None = None) -> Demonstrations:
    """Read a local Minari dataset as :class:`Demonstrations` (never downloads).

    Parameters
    ----------
    dataset : a dataset id in the local Minari root (``$MINARI_DATASETS_PATH``, default
        ``~/.minari/datasets``), or the path of a dataset directory (the one holding
        ``data/``, or ``data/`` itself).
    env : the task to check against (default: the dataset's ``env_spec``; required when the
        dataset has none). A dataset recorded on another task is refused.
    n_episodes : read only the first N episodes (``None``: all).

    Returns
    -------
    Demonstrations whose observations, actions and bounds are checked against the task
    (:meth:`Demonstrations.check_spec`): a dataset of the wrong dimension raises
    ``ValueError`` naming the mismatch; a torn ``metadata.json`` or a truncated data file
    (HDF5) raises ``ValueError`` naming that file.
    """
    minari = _import_minari()
    data = _minari_data_path(dataset)
    # a torn metadata.json is named here (Minari's reader passes json's message on without it)
    read_json(data / "metadata.json", f"Minari dataset {dataset}")
    stored = sorted(str(f) for f in data.iterdir() if f.name != "metadata.json")

    def unreadable(e: Exception) -> ValueError:
        first = (str(e).strip().splitlines() or [""])[0]
        return ValueError(f"Minari dataset {dataset}: {' / '.join(stored) or data} is not "
                          f"readable (truncated or damaged: {type(e).__name__}: {first}); "
                          "write the dataset again")

    if n_episodes is not None and (not isinstance(n_episodes, int) or n_episodes < 1):
        raise ValueError(f"n_episodes must be a positive int, got {n_episodes!r}")
    try:
        ds = minari.MinariDataset(data)
        indices = list(ds.episode_indices)[:n_episodes]
    except (OSError, KeyError, ValueError, RuntimeError) as e:
        raise unreadable(e) from None
    ds_env = ds.env_spec.id if ds.env_spec is not None else None
    if env is None:
        if ds_env is None:
            raise ValueError(f"Minari dataset {dataset}: records no environment; pass env "
                             "(--env) to say which task it belongs to")
        env = ds_env
    spec = env if isinstance(env, EnvSpec) else env_spec(env)
    if ds_env is not None and ds_env != spec.env_id:
        raise ValueError(f"Minari dataset {dataset} was recorded on {ds_env!r}, not "
                         f"{spec.env_id!r}")
    if not indices:
        raise ValueError(f"Minari dataset {dataset} has no episodes")
    obs_l, act_l, rew_l, bounds, term, finals = [], [], [], [0], [], []
    for ep in _read_episodes(ds, indices, unreadable):
        o, a = ep.observations, ep.actions
        if not isinstance(o, np.ndarray) or o.ndim != 2:
            raise ValueError(f"Minari dataset {dataset}, episode {ep.id}: observations must be "
                             f"a (T + 1, obs_dim) array (flat Box), got "
                             f"{type(o).__name__} {getattr(o, 'shape', '')}")
        t = len(ep.rewards)
        if o.shape[0] != t + 1:
            raise ValueError(f"Minari dataset {dataset}, episode {ep.id}: {o.shape[0]} "
                             f"observations for {t} steps (expected {t + 1})")
        te = np.asarray(ep.terminations, dtype=bool)
        if te[:-1].any():
            raise ValueError(f"Minari dataset {dataset}, episode {ep.id}: terminates before "
                             "its last step")
        obs_l.append(o[:-1])
        act_l.append(np.asarray(a))
        rew_l.append(np.asarray(ep.rewards))
        finals.append(o[-1])
        term.append(bool(te[-1]))
        bounds.append(bounds[-1] + t)
    actions = np.concatenate(act_l)
    if spec.discrete:
        actions = actions.reshape(-1)
        if not np.all(actions == np.round(actions)):
            raise ValueError(f"Minari dataset {dataset}: {spec.env_id} has Discrete actions, "
                             "the dataset's are not integers")
        actions = actions.astype(np.int64)
    else:
        actions = actions.astype(np.float32)
    try:
        demos = Demonstrations(
            np.concatenate(obs_l).astype(np.float32), actions,
            np.concatenate(rew_l).astype(np.float32), np.asarray(bounds, dtype=np.int64),
            np.asarray(term, dtype=bool), np.asarray(finals, dtype=np.float32), spec.env_id)
        demos.check_spec(spec)
    except ValueError as e:
        raise ValueError(f"Minari dataset {dataset}: {e}") from None
    return demos


def demos_to_minari(demos: Demonstrations, dataset_id: str, stats: dict | None = None,
                    description: str | None = None) -> Path:
    """Write ``demos`` as a new local Minari dataset ``dataset_id`` (HDF5 storage, in the
    Minari root ``$MINARI_DATASETS_PATH``); returns its directory.

    ``demos`` are checked against their task first (a file of the wrong dimension raises
    ``ValueError``). ``stats``: a ``stats.json`` dict; its expert and random returns become
    the dataset's ``ref_max_score`` / ``ref_min_score`` (so that Minari's normalised score is
    this project's). An existing dataset of that id is never overwritten (``ValueError``).
    """
    minari = _import_minari()
    # lazy: Minari is the optional extra minari
    from minari.data_collector.episode_buffer import EpisodeBuffer
    from minari.storage.datasets_root_dir import get_dataset_path

    spec = env_spec(demos.env_id)
    demos.check_spec(spec)
    target = Path(get_dataset_path(dataset_id))
    if target.exists():
        raise ValueError(f"a Minari dataset {dataset_id!r} already exists at {target}: choose "
                         "another --dataset-id or delete it (minari delete)")
    b = demos.episode_boundaries
    buffers = []
    for k in range(demos.n_trajectories):
        s, e = int(b[k]), int(b[k + 1])
        term, trunc = np.zeros(e - s, bool), np.zeros(e - s, bool)
        (term if demos.terminated[k] else trunc)[-1] = True
        buffers.append(EpisodeBuffer(
            id=k, observations=np.concatenate([demos.observations[s:e],
                                               demos.final_observations[k:k + 1]]),
            actions=np.array(demos.actions[s:e]), rewards=np.array(demos.rewards[s:e]),
            terminations=term, truncations=trunc))
    refs = {}
    if stats is not None and "expert_return" in stats and "random_return" in stats:
        refs = dict(ref_max_score=float(stats["expert_return"]["mean"]),
                    ref_min_score=float(stats["random_return"]["mean"]))
    with warnings.catch_warnings():  # Minari warns about each unset optional metadata field
        warnings.simplefilter("ignore", UserWarning)
        minari.create_dataset_from_buffers(
            dataset_id, buffers, env=spec.env_id, algorithm_name="wail-ref continuous.expert",
            author="wail-ref", description=description or (
                f"{demos.n_trajectories} expert demonstrations of {spec.env_id} exported from "
                "wail-ref's continuous.demos"), data_format="hdf5", **refs)
    return target
