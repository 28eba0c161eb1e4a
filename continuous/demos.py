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
:func:`subsample_demos` (the CLI's ``--demo-subsample k``) keeps every k-th pair of each, as in
GAIL's and the WAIL paper's experiments.

A task whose ``demos.npz`` would be too large to ship (Humanoid: 25 MB) ships
``demos.replay.npz`` instead: reset seeds and actions, from which :mod:`continuous.demo_replay`
rebuilds the same arrays bit for bit (checked by a digest per trajectory); :func:`load_demos`
reads either, and :func:`shipped_demos_path` returns whichever the task has. The in-memory
type :class:`Demonstrations` and its subsampling live in :mod:`continuous.demonstrations`
(re-exported here), below both this module and :mod:`continuous.demo_replay`.

Minari (Farama's standard for offline datasets of gymnasium tasks; optional, ``pip install
".[minari]"``): :func:`demos_from_minari` reads a *local* dataset (never downloads) and
:func:`demos_to_minari` writes one. From the command line::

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
import sys
import warnings
import zipfile
from pathlib import Path

import numpy as np

from continuous._io import CLIParser, file_sha256, read_json
from continuous.demo_replay import (
    is_replay_file,
    read_replay_header,
    replay_demos,
    save_replay_demos,
)

# the Demonstrations type and its subsampling, re-exported here where users import them from
from continuous.demonstrations import (  # noqa: F401
    _SUBSAMPLE_STREAM,
    Demonstrations,
    DemoSubsample,
    _check_count,
    _check_env_id,
    _check_period,
    _readonly,
    check_demo_subsample,
    save_demos,
    subsample_demos,
    subsample_offsets,
)
from continuous.envs import EnvSpec, env_spec, resolve_env_id, short_name
from continuous.networks import load_expert_policy

DATA_DIR = Path(__file__).resolve().parent / "data"

_KEYS = ("observations", "actions", "rewards", "episode_boundaries", "terminated",
         "final_observations", "env_id")


#: Reset seed of the first exported demonstration (trajectory k: ``DEMO_SEED + k``), apart from
#: the seeds of training and evaluation episodes.
DEMO_SEED = 4_000_000


def shipped_demos_path(env: str) -> Path:
    """Path of the demonstrations shipped for ``env``: ``continuous/data/{env}/demos.npz``, or
    ``demos.replay.npz`` (:mod:`continuous.demo_replay`) when only that one is there."""
    d = DATA_DIR / short_name(resolve_env_id(env))
    full, replay = d / "demos.npz", d / "demos.replay.npz"
    return replay if replay.is_file() and not full.is_file() else full


def demo_fingerprints(path: str | os.PathLike) -> frozenset[str]:
    """SHA-256 fingerprints under which a run's recorded demonstration file counts as the same:
    the file's own, and for a replay file also that of the full file it was made from (its
    ``source_sha256``): every successful load of a replay file rebuilds that file's arrays bit
    for bit (:func:`continuous.demo_replay.replay_demos` checks a digest per trajectory), so a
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
    (:func:`continuous.demo_replay.save_replay_demos`, checked by replaying; the full file is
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
    (:mod:`continuous.expert`, :mod:`continuous.expert_sac`), so on the machine that exported
    them these are the shipped demonstrations."""
    n_trajectories = _check_count(n_trajectories, "n_trajectories")
    spec = env_spec(env)
    path = shipped_demos_path(env).parent / "expert_policy.pt"
    if not path.is_file():
        raise FileNotFoundError(f"env: no shipped expert for {spec.env_id} (looked for {path})")
    return Demonstrations.from_policy(load_expert_policy(str(path), spec), spec,
                                      n_trajectories, seed=seed, deterministic=True)


# ------------------------------------------------------------------------------- Minari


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


def main(argv=None) -> None:
    """``python -m continuous.demos``: convert demonstrations from and to Minari, compact them
    into a replay file, regenerate them from a shipped expert."""
    p = CLIParser(prog="python -m continuous.demos",
                                description="Convert demonstrations between this project's "
                                            ".npz format and local Minari datasets, write a "
                                            "compact replay file (seeds + actions), or record "
                                            "them anew from a task's shipped expert.")
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("compact", help="write a demos .npz as a replay file (reset seeds and "
                                       "actions; checked by replaying before it is written)")
    c.add_argument("demo_file", help="the demos .npz to compact")
    c.add_argument("--seed", type=int, default=DEMO_SEED,
                   help=f"reset seed of trajectory 0; trajectory k: seed + k (default "
                        f"{DEMO_SEED}, the exporters' seed)")
    c.add_argument("--out", default=None, help="default: demos.replay.npz next to demo_file")
    e = sub.add_parser("from-expert", help="record demonstrations of a task's shipped expert "
                                           "(deterministic actions), as the exporters do")
    e.add_argument("--env", required=True)
    e.add_argument("--out", required=True, help="the .npz file to write")
    e.add_argument("--n", type=int, default=25, help="trajectories (default 25)")
    e.add_argument("--seed", type=int, default=DEMO_SEED,
                   help=f"reset seed of trajectory 0 (default {DEMO_SEED})")
    f = sub.add_parser("from-minari", help="write a local Minari dataset as a demos .npz")
    f.add_argument("dataset", metavar="NAME_OR_PATH",
                   help="dataset id in $MINARI_DATASETS_PATH, or a dataset directory")
    f.add_argument("--out", required=True, help="the .npz file to write")
    f.add_argument("--env", default=None, help="task to check against (default: the "
                                               "dataset's environment)")
    f.add_argument("--episodes", type=int, default=None, help="first N episodes only")
    t = sub.add_parser("to-minari", help="write demonstrations as a local Minari dataset")
    t.add_argument("--env", default=None, help="export the shipped demos of this task")
    t.add_argument("--demo-file", default=None, help="export this .npz instead")
    t.add_argument("--dataset-id", default=None,
                   help="Minari id (default wail-ref/{env}/expert-v0)")
    a = p.parse_args(argv)
    try:
        if a.cmd == "compact":
            src = Path(a.demo_file)
            demos = load_demos(src)
            out = Path(a.out) if a.out else src.parent / "demos.replay.npz"
            save_replay_demos(demos, a.seed + np.arange(demos.n_trajectories), out,
                              source_sha256=file_sha256(src))
            print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB, {src} is "
                  f"{src.stat().st_size / 1e6:.2f} MB): {demos.n_trajectories} trajectories "
                  f"of {demos.env_id}, replay checked")
        elif a.cmd == "from-expert":
            demos = expert_demos(a.env, a.n, a.seed)
            save_demos(demos, a.out)
            print(f"wrote {demos.n_trajectories} trajectories ({demos.observations.shape[0]} "
                  f"steps, mean return {float(np.mean(demos.returns)):.1f}) of the shipped "
                  f"{demos.env_id} expert to {a.out}")
        elif a.cmd == "from-minari":
            demos = demos_from_minari(a.dataset, a.env, a.episodes)
            save_demos(demos, a.out)
            print(f"wrote {demos.n_trajectories} trajectories ({demos.observations.shape[0]} "
                  f"steps) of {demos.env_id} to {a.out}")
        else:
            if (a.env is None) == (a.demo_file is None):
                raise ValueError("give exactly one of --env (shipped demos) and --demo-file")
            path = Path(a.demo_file) if a.demo_file else shipped_demos_path(a.env)
            demos = load_demos(path, a.env)
            stats_path = path.parent / "stats.json"
            stats = None
            if stats_path.is_file():
                s = read_json(stats_path, "stats")
                stats = s if s.get("env_id") == demos.env_id else None
            dataset_id = a.dataset_id or f"wail-ref/{short_name(demos.env_id)}/expert-v0"
            where = demos_to_minari(demos, dataset_id, stats)
            print(f"wrote {demos.n_trajectories} trajectories of {demos.env_id} as Minari "
                  f"dataset {dataset_id} ({where})")
    except (ValueError, OSError, ImportError) as e:
        print("error: " + " ".join(str(e).split("\n")), file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
