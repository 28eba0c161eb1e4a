"""Sweeps of imitation runs on Ray: ``python -m continuous.sweep CONFIG.toml``.

Example::

    python -m continuous.sweep continuous/sweeps/smoke.toml            # local Ray, all cores
    python -m continuous.sweep continuous/sweeps/paper.toml --address auto --out /shared/paper
    python -m continuous.sweep continuous/sweeps/reduced.toml --dry-run  # what would run
    python -m continuous.sweep continuous/sweeps/reduced.toml --table-only  # table so far
    python -m continuous.sweep continuous/sweeps/reduced.toml --only-tasks hopper,walker
    python -m continuous.sweep continuous/sweeps/hopper_thirty_seeds.toml --only-seeds 17,18

**The grid (TOML).** Top-level keys:

=================  ===========================================================================
``tasks``          list of task short names (``hopper``, ...) or gymnasium ids (required)
``algos``          list out of ``wail``, ``gail``, ``bc`` (required)
``demos``          number(s) of demonstrations (default 1)
``seeds``          seed(s) (default 0)
``out``            output directory (default ``runs/sweeps/{toml stem}``; ``--out`` wins)
``finished``       folder(s) that hold finished run directories of this grid (e.g. the
                   committed ``benchmarks/results/{grid}_runs``): a point with no directory in
                   ``{out}/runs`` whose run is finished there (same checks as a skip) is
                   copied into ``{out}/runs`` and skipped, so a fresh clone resumes a grid
                   from its committed checkpoints without re-running what already finished
any field of       a :class:`~continuous.train.TrainConfig` override (``steps``, ``epsilon``,
``TrainConfig``    ``demo_subsample``, ...)
``[per_task.X]``   overrides of any of the keys above (except ``tasks``, ``out``,
                   ``finished``) for task X
=================  ===========================================================================

A scalar is fixed, a list is a grid axis; the grid is the Cartesian product of the axes of each
task (its ``per_task`` table replacing the global value key by key), tasks after tasks. A run's
configuration is ``TASK_DEFAULTS`` of its task (as on the command line), then the global keys,
then the task's table. Errors name the key: unknown task, unknown key (with the nearest
``TrainConfig`` field), empty list (empty grid), wrong type (``int`` fields take integers,
``float`` fields integers or floats, ``bool`` fields ``true``/``false``), a seed outside
``0 <= seed <= 2**32 - 1`` or a number of demonstrations below 1 (at parse time, so that
``--dry-run`` shows it and no Ray task meets it). ``env``, ``algo``,
``seed`` and ``progress`` are set by the sweep and cannot be given.

**A run** is one :mod:`continuous.train` run directory,
``{out}/runs/{task}__{algo}__d{demos}__s{seed}__{hash}``, ``hash`` = 8 hex digits of the
run's explicit overrides (so a re-run finds it and two grids with different settings never share
a directory). On every invocation each grid point is

* **skipped** when its ``results.json`` is readable and its ``config.json`` holds the same
  configuration (``out`` and ``progress`` aside; fields added to ``TrainConfig`` later compare at
  the values of the runs made before them, :data:`continuous.config.VALUES_BEFORE_FIELD`) and
  the demonstration file it would train on has the recorded fingerprint (``demo_sha256``: a
  re-exported expert is not taken for the old one's finished run);
* **resumed** from ``checkpoint.pt`` (:func:`continuous.train.resume`) when it was interrupted
  (or its ``results.json`` is empty or truncated: a kill while it was written);
* **moved aside** to ``{dir}.stale{N}`` and run afresh when its configuration differs (e.g. a
  changed default) or its demonstration file has changed;
* otherwise run from scratch (also a point whose torn ``results.json`` has no checkpoint
  beside it). A run that raises is recorded (``error.txt`` with the traceback
  in its directory, ``status = failed`` and the error in the table) and the others go on; the
  next invocation retries it.

Runs are Ray tasks of one CPU each (each run single-threaded). Without ``--address`` a local
Ray is started in-process with as many CPUs as the machine has; ``--address ADDR`` joins an
existing cluster (``ray start --head`` on one machine, ``ray start --address ...`` on the
others): then the project must be installed on every node and ``--out`` must be a directory
that every node sees at the same path (a shared filesystem), since the runs write there. An
address where nothing accepts a connection fails within :data:`ADDRESS_TIMEOUT_S` seconds with
one line naming it (Ray itself would retry for minutes).
``--max-workers N`` keeps at most N runs in flight. If nothing is left to run, Ray is not
started at all.

**Output** (in ``{out}``): ``sweep_results.json`` and ``sweep_results.csv``, one row per grid
point (:data:`COLUMNS`, then the values of the grid's extra axes and, where a point sets them,
its :data:`DATA_COLUMNS` -- the demonstration file, the frozen reward -- axis or not), and
``sweep_normalized_score.png``: normalised score (expert 1, random 0; paper Fig. 2) against the
number of demonstrations, one panel per task, one line per algorithm (and extra-axis value), mean
+- std over seeds. The table and the figure are rewritten after every finished run (a run still to
do is ``pending``, one whose last attempt failed ``failed``), so an interrupted sweep leaves
current ones; ``--table-only`` writes the table
and the figure of the runs finished so far and runs nothing. A progress bar counts runs done /
total (with ETA); each run finished in this invocation prints one summary line. Exit status 1
if a run failed.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import difflib
import hashlib
import io
import json
import os
import shlex
import shutil
import socket
import sys
import tempfile
import time
import tomllib
import traceback
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from continuous._io import CLIParser, atomic_write_bytes, atomic_write_json, check_seed, read_json
from continuous.demos.files import demo_fingerprints
from continuous.envs import ENV_IDS, resolve_env_id, short_name
from continuous.plot import save_figure
from continuous.train import (
    ALGOS,
    TASK_DEFAULTS,
    TrainConfig,
    demo_path,
    package_relative,
    resume,
    stored_config,
    train,
)

#: The grid's own axes (TOML key -> TrainConfig field).
AXES = {"algos": "algo", "demos": "demos", "seeds": "seed"}
#: TrainConfig fields the sweep sets itself (key -> what to write instead).
RESERVED = {"env": "list the tasks under 'tasks'", "algo": "use 'algos'", "seed": "use 'seeds'",
            "progress": "the sweep shows one progress bar; runs never show theirs"}
#: Fields that do not change a run's result: left out of the hash and of the config match.
NOT_COMPARED = ("out", "progress")
#: Columns of the results table (then the grid's extra axes and the DATA_COLUMNS set).
COLUMNS = ("task", "env_id", "algo", "demos", "seed", "demo_subsample", "steps",
           "return_mean", "return_std", "episode_length", "normalized_score", "wall_time_s",
           "status", "error", "run_dir")
#: settings that change what a run learns from (its demonstrations, a frozen reward): tabled
#: whenever a point sets them, axis or not, so that no reader of the table takes a run on other
#: data for one on the shipped demonstrations
DATA_COLUMNS = ("demo_file", "reward_from")

def _base_type(t):
    """``X`` for ``X | None`` (task-dependent fields default to None: the sweep sets values)."""
    args = [a for a in typing.get_args(t) if a is not type(None)]
    return args[0] if len(args) == 1 else t


_FIELD_TYPES: dict[str, type] = {k: _base_type(t)
                                 for k, t in typing.get_type_hints(TrainConfig).items()}


class SweepConfigError(ValueError):
    """A sweep TOML that cannot be expanded into a grid (the message names the key)."""


@dataclass(frozen=True)
class GridPoint:
    """One run of the grid: its task, algorithm, number of demos, seed and explicit overrides.

    Attributes
    ----------
    task : the task as written in ``tasks``.
    algo, demos, seed : the grid's own axes.
    overrides : sorted ``(field, value)`` pairs of the other ``TrainConfig`` keys given in the
        TOML for this point (values of list axes resolved).
    axes : names of the overrides that are grid axes (list-valued) for this task.
    """

    task: str
    algo: str
    demos: int
    seed: int
    overrides: tuple[tuple[str, Any], ...] = ()
    axes: tuple[str, ...] = ()

    @property
    def env_id(self) -> str:
        """Gymnasium id of the task."""
        return resolve_env_id(self.task)

    @property
    def key(self) -> str:
        """8 hex digits of the SHA-1 of the explicit overrides (JSON, sorted keys)."""
        blob = json.dumps({k: v for k, v in self.overrides if k not in NOT_COMPARED},
                          sort_keys=True)
        return hashlib.sha1(blob.encode()).hexdigest()[:8]

    @property
    def name(self) -> str:
        """Run directory name ``{task}__{algo}__d{demos}__s{seed}__{key}``."""
        return (f"{short_name(self.env_id)}__{self.algo}__d{self.demos}__s{self.seed}__"
                f"{self.key}")

    def config(self, out: str | Path = "runs") -> TrainConfig:
        """``TASK_DEFAULTS`` of the task, then the overrides, then the grid axes."""
        kw = dict(TASK_DEFAULTS.get(self.env_id, {}))
        kw.update(dict(self.overrides))
        env_id = self.env_id  # "cartpole" and "CartPole-v1" give the same stored config
        env = short_name(env_id) if env_id in ENV_IDS.values() else self.task
        kw.update(env=env, algo=self.algo, demos=self.demos, seed=self.seed, out=str(out),
                  progress=False)
        return TrainConfig(**kw)

    def cli_args(self, out: str | Path) -> list[str]:
        """The ``python -m continuous.train`` options giving the same configuration (the CLI
        applies ``TASK_DEFAULTS`` the same way)."""
        args = ["--env", self.task, "--algo", self.algo, "--demos", str(self.demos),
                "--seed", str(self.seed)]
        for k, v in self.overrides:
            opt = "--" + k.replace("_", "-")
            if isinstance(v, bool):
                args.append(opt if v else "--no-" + k.replace("_", "-"))
            else:
                args += [opt, str(v)]
        return [*args, "--out", str(out), "--no-progress"]


@dataclass(frozen=True)
class Sweep:
    """An expanded grid: its points in order, the extra axes, the TOML's ``out``."""

    points: tuple[GridPoint, ...]
    axes: tuple[str, ...]
    out: str | None = None
    source: str = "<dict>"
    #: the TOML's ``finished`` folders, in order
    finished: tuple[str, ...] = ()


# ---------------------------------------------------------------------------- parsing
def _type_name(v) -> str:
    return {bool: "bool", int: "int", float: "float", str: "str", list: "list",
            dict: "table"}.get(type(v), type(v).__name__)


def _coerce(where: str, v, typ: type):
    """``v`` as a value of a ``TrainConfig`` field of type ``typ`` (ints accepted for floats)."""
    ok = {bool: isinstance(v, bool),
          int: isinstance(v, int) and not isinstance(v, bool),
          float: isinstance(v, (int, float)) and not isinstance(v, bool),
          str: isinstance(v, str)}.get(typ)
    if ok is None:
        raise SweepConfigError(f"{where}: fields of type {typ} cannot be set from a sweep")
    if not ok:
        raise SweepConfigError(f"{where}: expected {typ.__name__}, got {_type_name(v)} {v!r}")
    return float(v) if typ is float else v


def _values(where: str, v, typ: type) -> tuple[list, bool]:
    """(values, is_axis): a list is an axis (non-empty, no duplicates), a scalar is fixed."""
    if isinstance(v, dict):
        raise SweepConfigError(f"{where}: expected a {typ.__name__} or a list, got a table")
    if not isinstance(v, list):
        return [_coerce(where, v, typ)], False
    if not v:
        raise SweepConfigError(f"empty grid: {where} is an empty list")
    vals = [_coerce(f"{where}[{i}]", x, typ) for i, x in enumerate(v)]
    if len(set(vals)) != len(vals):
        raise SweepConfigError(f"{where} has duplicate values: {v!r}")
    return vals, True


def _unknown_key(where: str, key: str, allowed) -> SweepConfigError:
    near = difflib.get_close_matches(key, list(allowed), n=1)
    hint = f"; did you mean {near[0]!r}?" if near else ""
    return SweepConfigError(
        f"unknown key {where}{key!r}: not a TrainConfig field nor a sweep key "
        f"({', '.join(AXES)}, tasks, out, per_task){hint}")


def _check_task(where: str, name) -> str:
    if not isinstance(name, str):
        raise SweepConfigError(f"{where}: expected a task name, got {_type_name(name)} {name!r}")
    try:
        return resolve_env_id(name)
    except ValueError:
        raise SweepConfigError(
            f"{where}: unknown task {name!r} (known: {', '.join(ENV_IDS)}, or a registered "
            "gymnasium id)") from None


#: The keys of the grid itself, not of its runs (top level only).
TOP_ONLY = ("tasks", "out", "finished", "per_task")


def _check_table(where: str, table: dict, allow_top: bool) -> None:
    allowed = set(_FIELD_TYPES) | set(AXES) | (set(TOP_ONLY) if allow_top else set())
    for key in table:
        if key in RESERVED:
            raise SweepConfigError(f"{where}{key!r} is set by the sweep: {RESERVED[key]}")
        if not allow_top and key in TOP_ONLY:
            raise SweepConfigError(f"{where}{key!r} is only allowed at the top level")
        if key not in allowed:
            raise _unknown_key(where, key, allowed)


def parse_sweep(data: dict, source: str = "<dict>") -> Sweep:
    """Expand a sweep configuration (the parsed TOML, see module docstring) into its grid.

    Raises :class:`SweepConfigError` naming the offending key.
    """
    if not isinstance(data, dict):
        raise SweepConfigError(f"a sweep configuration is a table, got {_type_name(data)}")
    _check_table("", data, allow_top=True)
    if "tasks" not in data:
        raise SweepConfigError("missing key 'tasks': the list of tasks to run")
    tasks = data["tasks"] if isinstance(data["tasks"], list) else [data["tasks"]]
    if not tasks:
        raise SweepConfigError("empty grid: 'tasks' is an empty list")
    ids = [_check_task(f"tasks[{i}]", t) for i, t in enumerate(tasks)]
    if len(set(ids)) != len(ids):
        raise SweepConfigError(f"tasks has duplicate entries: {tasks!r}")
    out = data.get("out")
    if out is not None and not isinstance(out, str):
        raise SweepConfigError(f"out: expected str, got {_type_name(out)} {out!r}")
    finished = data.get("finished", [])
    finished = [finished] if isinstance(finished, str) else finished
    if not isinstance(finished, list) or not all(isinstance(x, str) for x in finished):
        raise SweepConfigError(f"finished: expected a folder (str) or a list of folders, got "
                               f"{_type_name(data.get('finished'))} {data.get('finished')!r}")
    per_task_raw = data.get("per_task", {})
    if not isinstance(per_task_raw, dict):
        raise SweepConfigError(f"per_task: expected tables [per_task.TASK], got "
                               f"{_type_name(per_task_raw)}")
    per_task: dict[str, dict] = {}
    for name, table in per_task_raw.items():
        env_id = _check_task(f"per_task.{name}", name)
        if not isinstance(table, dict):
            raise SweepConfigError(f"per_task.{name}: expected a table, got {_type_name(table)}")
        _check_table(f"per_task.{name}.", table, allow_top=False)
        if env_id in per_task:
            raise SweepConfigError(f"per_task.{name}: a second table for {env_id}")
        per_task[env_id] = table
    common = {k: v for k, v in data.items() if k not in TOP_ONLY}
    points: list[GridPoint] = []
    all_axes: list[str] = []
    for task, env_id in zip(tasks, ids, strict=True):
        table = per_task.get(env_id, {})
        merged = {**common, **table}
        where = {k: (f"per_task.{task}.{k}" if k in table else k) for k in merged}
        if "algos" not in merged:
            raise SweepConfigError(f"missing key 'algos' (for task {task!r}): a list out of "
                                   f"{ALGOS}")
        algos, _ = _values(where["algos"], merged["algos"], str)
        for i, a in enumerate(algos):
            if a not in ALGOS:
                raise SweepConfigError(f"{where['algos']}[{i}]: unknown algo {a!r} "
                                       f"(one of {ALGOS})")
        demos, _ = _values(where.get("demos", "demos"), merged.get("demos", TrainConfig.demos),
                           int)
        seeds, seeds_axis = _values(where.get("seeds", "seeds"),
                                    merged.get("seeds", TrainConfig.seed), int)
        for i, s in enumerate(seeds):  # as train checks it, before any run is started
            w = where.get("seeds", "seeds")
            try:
                check_seed(s, f"{w}[{i}]" if seeds_axis else w)
            except ValueError as e:
                raise SweepConfigError(str(e)) from None
        for i, d in enumerate(demos):
            if d < 1:
                w = where.get("demos", "demos")
                raise SweepConfigError(f"{w}[{i}] must be >= 1, got {d}")
        fixed, axes = {}, {}
        for k, v in merged.items():
            if k in AXES:
                continue
            vals, is_axis = _values(where[k], v, _FIELD_TYPES[k])
            (axes if is_axis else fixed)[k] = vals if is_axis else vals[0]
        for k in axes:
            if k not in all_axes:
                all_axes.append(k)
        combos: list[dict] = [{}]
        for k, vals in axes.items():
            combos = [{**c, k: v} for c in combos for v in vals]
        for algo in algos:
            for d in demos:
                for s in seeds:
                    for c in combos:
                        ov = tuple(sorted({**fixed, **c}.items()))
                        points.append(GridPoint(task, algo, d, s, ov, tuple(axes)))
    return Sweep(tuple(points), tuple(all_axes), out, source, tuple(finished))


def load_sweep(path: str | os.PathLike) -> Sweep:
    """Read and expand a sweep TOML file (:func:`parse_sweep`)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"sweep configuration not found: {path}")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SweepConfigError(f"{path}: not valid TOML: {e}") from None
    try:
        return parse_sweep(data, source=str(path))
    except SweepConfigError as e:
        raise SweepConfigError(f"{path}: {e}") from None


# ---------------------------------------------------------------------------- one run
def _comparable(config: dict) -> dict | None:
    """A stored ``config.json`` config as the current ``TrainConfig`` sees it (fields added
    since at the values of the runs made before them, :func:`continuous.config.stored_config`,
    the others at their defaults), without ``NOT_COMPARED``; ``None`` if it no longer fits."""
    try:
        d = dataclasses.asdict(stored_config(config))
    except TypeError:
        return None
    return {k: v for k, v in d.items() if k not in NOT_COMPARED}


def config_difference(point: GridPoint, run_dir: Path) -> list[str] | None:
    """Fields in which ``run_dir/config.json`` differs from the grid point (``None``: no
    ``config.json``; ``[]``: the same)."""
    p = run_dir / "config.json"
    if not p.exists():
        return None
    try:
        doc = read_json(p, "config.json", require=("config",))
        stored = _comparable(doc["config"])
    except (ValueError, KeyError, TypeError, OSError):
        stored = None
    want = _comparable(dataclasses.asdict(point.config()))
    if stored is None:
        return ["<unreadable config.json>"]
    diff = [k for k in want if stored.get(k) != want[k]]
    if not diff and _demo_changed(point, doc.get("demo_sha256")):
        diff.append("demo_sha256")
    return diff


def _demo_changed(point: GridPoint, stored_sha: str | None) -> bool:
    """Whether the demonstration file the point would train on now differs from the one the
    run recorded (``config.json``'s ``demo_sha256``): a re-exported expert must not be taken
    for the finished run of the old one (a replay file counts as the full file it was made
    from, :func:`continuous.demos.files.demo_fingerprints`). Runs recorded before the fingerprint, runs on
    in-memory demos, and points whose demo file is missing (they fail when run) count as
    unchanged."""
    if not stored_sha or stored_sha == "in-memory":
        return False
    try:
        now = demo_fingerprints(demo_path(point.config()))
    except FileNotFoundError:
        return False
    return stored_sha not in now


def _results(run_dir: Path) -> dict | None:
    """``run_dir/results.json`` if it is a readable JSON object, else ``None`` (missing, or
    empty / truncated / torn: :func:`continuous._io.read_json`)."""
    try:
        return read_json(run_dir / "results.json", "results.json")
    except (ValueError, OSError):
        return None


def point_status(point: GridPoint, run_dir: Path) -> str:
    """``done`` (readable results and matching config), ``stale`` (another config), ``resume``
    (checkpoint, matching config), ``retry`` (an earlier attempt failed) or ``new``. A
    ``results.json`` that is empty or truncated (a kill while it was written) does not make a
    point ``done``: it is resumed or re-run, as a torn ``config.json`` is moved aside."""
    diff = config_difference(point, run_dir)
    if diff:
        return "stale"
    if diff == [] and _results(run_dir) is not None:
        return "done"
    if diff == [] and (run_dir / "checkpoint.pt").exists():
        return "resume"
    return "retry" if (run_dir / "error.txt").exists() else "new"


def finished_elsewhere(point: GridPoint, folders: tuple[str, ...]) -> str | None:
    """The first of ``folders`` in which ``point``'s run is finished (status ``done``), else
    ``None``."""
    return next((f for f in folders if point_status(point, Path(f) / point.name) == "done"),
                None)


#: the suffix of :func:`adopt_finished`'s temporary copies, ``.{run}.{pid}.{random}.adopt``
ADOPT_SUFFIX = ".adopt"


def _process_alive(pid: int) -> bool:
    if os.name == "nt":
        return True  # there os.kill(pid, 0) terminates the process: every copy is left alone
    try:
        os.kill(pid, 0)  # signal 0: only asks whether the process exists
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # it exists, under another user
    return True


def remove_abandoned_copies(runs: Path) -> list[Path]:
    """Remove the temporary copies ``.{run}.{pid}.{random}.adopt`` in ``runs`` whose process
    ``pid`` no longer runs on this machine (a sweep killed while it copied a finished run in);
    returns those removed. A copy of a live process, or one whose name holds no process id, is
    left alone, and so is every copy on Windows (where asking with ``os.kill`` would kill)."""
    removed = []
    for d in sorted(runs.glob(f".*{ADOPT_SUFFIX}")) if runs.is_dir() else []:
        parts = d.name[1:].split(".")
        if len(parts) < 4 or not parts[-3].isdigit() or _process_alive(int(parts[-3])):
            continue
        shutil.rmtree(d, ignore_errors=True)
        removed.append(d)
    return removed


def adopt_finished(sweep: Sweep, runs: Path) -> dict[str, int]:
    """Copy into ``runs`` every point's run that has no directory there and is finished in one
    of ``sweep.finished`` (:func:`finished_elsewhere`); returns the number copied per folder.
    A directory already in ``runs`` (a checkpoint to resume, another config) is left alone.

    Each run is copied into a temporary sibling and renamed into place, so two sweeps of one
    grid started side by side (``--only-algos``/``--only-seeds``) never see a half-copied run
    and never fail on each other's copy: whoever renames second drops its own. The temporary's
    name holds the copying process's id; one left by a process that is gone (killed in the
    middle of a copy) is removed (:func:`remove_abandoned_copies`)."""
    copied: dict[str, int] = {}
    remove_abandoned_copies(runs)
    for p in sweep.points:
        if (runs / p.name).exists() or (folder := finished_elsewhere(p, sweep.finished)) is None:
            continue
        runs.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{p.name}.{os.getpid()}.", suffix=ADOPT_SUFFIX,
                                    dir=runs))
        shutil.copytree(Path(folder) / p.name, tmp, dirs_exist_ok=True)
        try:
            tmp.rename(runs / p.name)
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
            if not (runs / p.name).is_dir():
                raise  # not the race: the run could not be put in place
            continue  # another sweep put the same finished run there first
        copied[folder] = copied.get(folder, 0) + 1
    return copied


def _move_aside(run_dir: Path) -> Path:
    k = 1
    while (dest := run_dir.with_name(f"{run_dir.name}.stale{k}")).exists():
        k += 1
    run_dir.rename(dest)
    return dest


def execute_point(point: GridPoint, run_dir: str | Path) -> dict:
    """Skip, resume or run one grid point in ``run_dir`` (what a Ray task executes); never
    raises: returns ``{"status": "ok" | "failed", "action", "results" | "error",
    "elapsed_s"}`` and writes ``error.txt`` (traceback) for a failure."""
    run_dir = Path(run_dir)
    t0 = time.time()
    action = point_status(point, run_dir)
    argv = sys.argv
    try:
        if action == "done":
            res = read_json(run_dir / "results.json", "results.json")
        else:
            if action == "stale":
                _move_aside(run_dir)
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / "error.txt").unlink(missing_ok=True)
            if action == "resume":
                res = resume(run_dir, progress=False)
            else:
                # config.json records "python -m continuous.train <argv>": the equivalent options,
                # with out relative to the checkout when it lies inside it (train() is given
                # run_dir itself, so the recorded out is only a record)
                out = package_relative(run_dir.parent)
                sys.argv = ["continuous.train", *point.cli_args(out)]
                res = train(point.config(out), run_dir)
        return {"status": "ok", "action": action, "results": res,
                "elapsed_s": time.time() - t0}
    except (Exception, SystemExit) as e:
        msg = f"{type(e).__name__}: {e}"
        try:
            run_dir.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(run_dir / "error.txt",
                               (f"{point.name}\n{msg}\n\n{traceback.format_exc()}").encode())
        except OSError:
            pass
        return {"status": "failed", "action": action, "error": msg,
                "elapsed_s": time.time() - t0}
    finally:
        sys.argv = argv


# ---------------------------------------------------------------------------- the table
def result_row(point: GridPoint, record: dict, out: Path) -> dict:
    """One table row (:data:`COLUMNS`, the point's extra axes and its :data:`DATA_COLUMNS`
    where set) of a finished record."""
    ov = dict(point.overrides)
    cfg = point.config()
    run_dir = out / "runs" / point.name
    row = {"task": short_name(point.env_id), "env_id": point.env_id, "algo": point.algo,
           "demos": point.demos, "seed": point.seed,
           "demo_subsample": cfg.demo_subsample,
           "status": record["status"], "error": record.get("error"),
           "run_dir": str(run_dir.relative_to(out))}
    res = record.get("results") or {}
    row.update(steps=res.get("steps"), return_mean=res.get("eval_return_mean"),
               return_std=res.get("eval_return_std"),
               episode_length=res.get("eval_length_mean"),
               normalized_score=res.get("normalized_score"),
               wall_time_s=res.get("wall_time_s"))
    for k in point.axes:
        row[k] = ov[k]
    for k in DATA_COLUMNS:
        if getattr(cfg, k):
            row[k] = getattr(cfg, k)
    return row


def write_table(rows: list[dict], axes: tuple[str, ...], out: Path, source: str) -> list[Path]:
    """``sweep_results.json`` and ``sweep_results.csv`` in ``out``."""
    extra = [a for a in axes if a not in COLUMNS]
    extra += [k for k in DATA_COLUMNS if k not in extra and any(r.get(k) for r in rows)]
    cols = [*COLUMNS[:6], *extra, *COLUMNS[6:]]
    full = [{c: r.get(c) for c in cols} for r in rows]
    doc = {"sweep": source, "n_runs": len(rows),
           "n_ok": sum(r["status"] == "ok" for r in rows),
           "n_failed": sum(r["status"] == "failed" for r in rows),
           "columns": cols, "rows": full}
    atomic_write_json(doc, out / "sweep_results.json")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in full:
        w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    atomic_write_bytes(out / "sweep_results.csv", buf.getvalue().encode())
    return [out / "sweep_results.json", out / "sweep_results.csv"]


def plot_sweep(rows: list[dict], out_png: str | Path, axes: tuple[str, ...] = ()) -> Path:
    """Normalised score vs number of demonstrations (paper Fig. 2): one panel per task, one
    line per algorithm (and value of the extra axes), mean +- std over the seeds' runs with
    ``status == ok``; the panel title states the training budget(s)."""
    import matplotlib  # lazy: only the figure needs matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: after choosing the Agg backend

    tasks = list(dict.fromkeys(r["task"] for r in rows))
    ncol = min(3, len(tasks))
    nrow = -(-len(tasks) // ncol)
    fig, axs = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 3.5 * nrow), squeeze=False)
    extra = [a for a in axes if a != "demo_subsample"] + (
        ["demo_subsample"] if "demo_subsample" in axes else [])
    def label(r: dict) -> str:
        return r["algo"].upper() + "".join(f", {a}={r[a]}" for a in extra if r.get(a) is not None)

    colors = {lab: f"C{i % 10}" for i, lab in enumerate(sorted({label(r) for r in rows}))}
    for ax, task in zip(axs.flat, tasks, strict=False):
        mine = [r for r in rows if r["task"] == task]
        lines: dict[str, dict[int, list[float]]] = {}
        for r in mine:
            if r["status"] != "ok" or r["normalized_score"] is None:
                continue
            lines.setdefault(label(r), {}).setdefault(r["demos"], []).append(
                r["normalized_score"])
        for lab, by_d in sorted(lines.items()):
            xs = sorted(by_d)
            m = np.array([np.mean(by_d[x]) for x in xs])
            sd = np.array([np.std(by_d[x]) for x in xs])
            n = max(len(v) for v in by_d.values())
            ax.errorbar(xs, m, yerr=sd, marker="o", capsize=3, color=colors[lab],
                        label=f"{lab} (n={n})")
            ax.fill_between(xs, m - sd, m + sd, color=colors[lab], alpha=0.15)
        budgets = sorted({r["steps"] for r in mine if r["status"] == "ok" and r["steps"]})
        n_failed = sum(r["status"] != "ok" for r in mine)
        title = task + (f" ({', '.join(f'{b:,}' for b in budgets)} steps)" if budgets else "")
        if n_failed:
            title += f", {n_failed} failed"
        ax.set_title(title, fontsize=9)
        if not lines:
            ax.text(0.5, 0.5, "no normalised score\n(no finished run or no expert reference)",
                    ha="center", va="center", transform=ax.transAxes, fontsize=8)
        ax.axhline(1.0, color="k", ls=":", lw=0.8)
        ax.axhline(0.0, color="k", ls=":", lw=0.8)
        ax.set_xlabel("expert demonstrations", fontsize=8)
        ax.set_ylabel("normalised score (expert 1, random 0)", fontsize=8)
        ax.set_xticks(sorted({r["demos"] for r in mine}))
        ax.grid(alpha=0.3)
        if lines:
            ax.legend(fontsize=7)
    for ax in list(axs.flat)[len(tasks):]:
        ax.set_visible(False)
    return save_figure(fig, out_png)


# ---------------------------------------------------------------------------- the driver
def _summary(point: GridPoint, rec: dict, run_dir: Path) -> str:
    head = f"{short_name(point.env_id)} {point.algo} d{point.demos} s{point.seed}"
    head += "".join(f" {k}={v}" for k, v in point.overrides if k in point.axes)
    if rec["status"] != "ok":
        return f"{head}: FAILED ({rec.get('error')}); see {run_dir / 'error.txt'}"
    r = rec["results"]
    ns = r.get("normalized_score")
    return (f"{head}: return {r['eval_return_mean']:.1f} +- {r['eval_return_std']:.1f}, "
            f"length {r['eval_length_mean']:.0f}"
            + (f", normalised {ns:.3f}" if ns is not None else "")
            + f", {r['steps']:,} steps, {rec['elapsed_s']:.0f} s ({rec['action']})")


#: Seconds :func:`check_address` waits for the Ray head at ``--address`` to accept a connection.
ADDRESS_TIMEOUT_S = 5.0


def check_address(address: str, timeout: float = ADDRESS_TIMEOUT_S) -> None:
    """Raise ``ConnectionError`` (one line naming the address and what to check) unless the
    Ray head at ``address`` (``HOST:PORT`` or ``ray://HOST:PORT``) accepts a TCP connection
    within ``timeout`` seconds; ``ValueError`` if ``address`` has no port. ``auto`` is left to
    Ray, which fails at once when it finds no cluster. Without this check Ray retries the
    connection to an address where nothing listens for minutes."""
    if address in ("auto", "local"):
        return
    hostport = address.split("://", 1)[-1]
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ValueError(f"--address: expected HOST:PORT (e.g. 127.0.0.1:6379) or 'auto', got "
                         f"{address!r}")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as e:
        why = "timed out" if isinstance(e, TimeoutError) else (e.strerror or str(e))
        raise ConnectionError(
            f"--address: no Ray cluster answers at {hostport} within {timeout:g} s ({why}): "
            f"check that its head runs there ('ray start --head --port {port}' on {host} prints "
            "the address to use) and that the port is reachable from this machine") from None


def _start_ray(address: str | None, num_cpus: int | None = None, attempts: int = 3):
    """``(ray, started)``: the Ray of this process if initialised, else a new local one
    (``num_cpus``, default all cores) or a connection to the cluster at ``address`` (checked
    first by :func:`check_address`: an address where nothing listens fails within
    :data:`ADDRESS_TIMEOUT_S` seconds). A local start that times out (Ray gives its raylet
    30 s, which an overloaded machine can miss) is retried up to ``attempts`` times."""
    if address is not None:
        check_address(address)
    try:
        import ray  # lazy: Ray is the optional extra sweep
    except ImportError:
        raise SystemExit("the sweep runs on Ray: pip install '.[sweep]' (or pip install "
                         "'ray>=2.9')") from None
    if ray.is_initialized():
        return ray, False
    if address is not None:
        ray.init(address=address, log_to_driver=False, configure_logging=False)
        return ray, True
    # the workers import this package from where the driver found it
    root = str(Path(__file__).resolve().parents[1])
    pp = os.environ.get("PYTHONPATH", "")
    if root not in pp.split(os.pathsep):
        os.environ["PYTHONPATH"] = root + (os.pathsep + pp if pp else "")
    # Ray lowers its workers' priority by 15 by default (measured: a driver at nice 10 gets
    # workers at 19), so the runs, which are the sweep's work, lose the CPU to anything else
    # on the machine; a local sweep's workers keep the driver's niceness (a user's own
    # RAY_worker_niceness wins)
    os.environ.setdefault("RAY_worker_niceness", "0")
    for k in range(attempts):
        try:
            ray.init(num_cpus=num_cpus or os.cpu_count(), include_dashboard=False,
                     log_to_driver=False, configure_logging=False)
            return ray, True
        except Exception as e:
            if "timed out during startup" not in str(e) or k == attempts - 1:
                raise
            ray.shutdown()
            print(f"Ray start-up timed out (attempt {k + 1} of {attempts}); retrying",
                  file=sys.stderr)
    raise AssertionError("unreachable")


def selected_points(sweep: Sweep, only_tasks: list[str] | None = None,
                    only_algos: list[str] | None = None,
                    only_seeds: list[int] | None = None) -> set[int]:
    """Indices of the grid points whose task is in ``only_tasks`` (task names or gymnasium
    ids), algorithm in ``only_algos`` and seed in ``only_seeds``; ``None`` leaves that axis
    free. A value that is not on the grid's axis raises ``SweepConfigError`` naming the
    argument, so a typo cannot silently select nothing. The points keep their names (a run
    directory's name depends on its point only), so a selection resumes and tabulates the
    same runs as the whole grid."""
    points = sweep.points
    tasks = None
    if only_tasks is not None:
        grid_ids = {p.env_id for p in points}
        tasks = set()
        for t in only_tasks:
            try:
                env_id = resolve_env_id(t)
            except (KeyError, ValueError) as e:
                raise SweepConfigError(f"only_tasks: unknown task {t!r} ({e})") from None
            if env_id not in grid_ids:
                raise SweepConfigError(f"only_tasks: {t!r} is not a task of this grid "
                                       f"({', '.join(sorted({p.task for p in points}))})")
            tasks.add(env_id)
    for arg, values, axis in (("only_algos", only_algos, {p.algo for p in points}),
                              ("only_seeds", only_seeds, {p.seed for p in points})):
        for v in values or ():
            if v not in axis:
                raise SweepConfigError(f"{arg}: {v!r} is not on this grid's axis "
                                       f"({', '.join(map(str, sorted(axis)))})")
    return {i for i, p in enumerate(points)
            if (tasks is None or p.env_id in tasks)
            and (only_algos is None or p.algo in only_algos)
            and (only_seeds is None or p.seed in only_seeds)}


def run_sweep(sweep: Sweep, out: str | Path, address: str | None = None,
              max_workers: int | None = None, progress: bool = True,
              plot: bool = True, run: bool = True,
              only_tasks: list[str] | None = None, only_algos: list[str] | None = None,
              only_seeds: list[int] | None = None) -> list[dict]:
    """Run every grid point not yet finished (Ray tasks), then write the table and the figure;
    returns the table rows in grid order. The table (and, with ``plot``, the figure) is
    rewritten after every finished run, so an interrupted sweep leaves a current one.
    ``run=False`` runs nothing: the table and the figure of the runs finished so far (the
    others ``pending``). ``only_tasks`` (task names or gymnasium ids), ``only_algos`` and
    ``only_seeds`` run only the points with those values (see ``selected_points``); the table
    still covers the whole grid. A Ray already initialised in this process is used as it is
    (and left running)."""
    if max_workers is not None and max_workers < 1:
        raise ValueError(f"max_workers must be >= 1, got {max_workers}")
    selected = selected_points(sweep, only_tasks, only_algos, only_seeds)
    out = Path(out)
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    adopted = adopt_finished(sweep, runs)
    points = sweep.points
    records: dict[int, dict] = {}
    todo = []
    for i, p in enumerate(points):
        if point_status(p, runs / p.name) == "done":
            records[i] = execute_point(p, runs / p.name)  # reads results.json
        elif i in selected:
            todo.append(i)
    bar = tqdm(total=len(points), initial=len(records), unit="run", desc="sweep",
               dynamic_ncols=True, disable=not progress)
    for folder, n in adopted.items():
        bar.write(f"{n} finished runs copied from {folder}")
    if records:
        bar.write(f"{len(records)} of {len(points)} runs already finished (skipped)")
    started = False
    ray = None

    def table() -> list[dict]:
        return [result_row(p, records.get(i) or not_run_record(runs / p.name), out)
                for i, p in enumerate(points)]

    try:
        if todo and run:
            ray, started = _start_ray(address)
            task = ray.remote(num_cpus=1, max_retries=1)(execute_point)
            limit = max_workers or len(todo)
            queue = list(todo)
            pending: dict = {}
            while queue or pending:
                while queue and len(pending) < limit:
                    i = queue.pop(0)
                    pending[task.remote(points[i], str((runs / points[i].name).resolve()))] = i
                (ref,), _ = ray.wait(list(pending), num_returns=1)
                i = pending.pop(ref)
                try:
                    rec = ray.get(ref)
                except Exception as e:  # the worker died (killed, out of memory)
                    rec = {"status": "failed", "action": "lost", "error":
                           f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}",
                           "elapsed_s": 0.0}
                records[i] = rec
                bar.update(1)
                bar.write(_summary(points[i], rec, runs / points[i].name))
                rows_now = table()
                write_table(rows_now, sweep.axes, out, sweep.source)
                if plot:
                    plot_sweep(rows_now, out / "sweep_normalized_score.png", sweep.axes)
    except KeyboardInterrupt:
        bar.write("interrupted: finished runs are kept and interrupted ones resume from their "
                  "checkpoints; rerun the same command to continue")
        raise SystemExit(130) from None
    finally:
        bar.close()
        if started:
            ray.shutdown()
        rows = table()
        write_table(rows, sweep.axes, out, sweep.source)
        if plot and rows:
            plot_sweep(rows, out / "sweep_normalized_score.png", sweep.axes)
    return rows


def not_run_record(run_dir: Path) -> dict:
    """The record of a point not run in this invocation: ``failed`` (with the error of its
    ``error.txt``) if an earlier attempt failed, else ``pending``."""
    err = run_dir / "error.txt"
    if err.exists():
        lines = err.read_text(errors="replace").splitlines()
        return {"status": "failed", "error": lines[1] if len(lines) > 1 else "see error.txt"}
    return {"status": "pending"}


def default_out(path: str | Path, sweep: Sweep) -> Path:
    """``out`` of the TOML, else ``runs/sweeps/{stem}``."""
    return Path(sweep.out) if sweep.out else Path("runs") / "sweeps" / Path(path).stem


def main(argv=None) -> None:
    p = CLIParser(prog="python -m continuous.sweep", description=__doc__,
                  formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("config", metavar="CONFIG.toml", help="the grid (see above)")
    p.add_argument("--address", default=None,
                   help="join this Ray cluster (e.g. 'auto' or 'HOST:6379') instead of starting "
                        "a local Ray with all cores")
    p.add_argument("--out", default=None,
                   help="output directory (default: the TOML's 'out', else runs/sweeps/STEM)")
    p.add_argument("--max-workers", type=int, default=None,
                   help="at most this many runs at once (default: as many as Ray schedules)")
    p.add_argument("--dry-run", action="store_true",
                   help="list the grid points, their run directories and status; run nothing")
    p.add_argument("--table-only", action="store_true",
                   help="write the table and the figure of the runs finished so far (the others "
                        "'pending'); run nothing")
    p.add_argument("--only-tasks", default=None, metavar="TASK[,TASK...]",
                   help="run only these tasks' points of the grid (e.g. while another task's "
                        "expert is still training); the table still covers the whole grid")
    p.add_argument("--only-algos", default=None, metavar="ALGO[,ALGO...]",
                   help="run only these algorithms' points (e.g. 'wail,gail')")
    p.add_argument("--only-seeds", default=None, metavar="SEED[,SEED...]",
                   help="run only these seeds' points (e.g. '17,18'); with --only-algos and "
                        "--only-tasks a point must match all three. Run names are the whole "
                        "grid's, so the table still covers the whole grid")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    a = p.parse_args(argv)
    try:
        sweep = load_sweep(a.config)
    except (FileNotFoundError, SweepConfigError) as e:
        p.exit(2, f"error: {e}\n")
    out = Path(a.out) if a.out else default_out(a.config, sweep)

    def listed(text: str | None) -> list[str] | None:
        return [t.strip() for t in text.split(",") if t.strip()] if text else None

    seeds = listed(a.only_seeds)
    if seeds is not None:
        bad = [s for s in seeds if not s.lstrip("-").isdigit()]
        if bad:
            p.error(f"--only-seeds: {', '.join(bad)} is not an integer seed")
        seeds = [int(s) for s in seeds]
    only = {"only_tasks": listed(a.only_tasks), "only_algos": listed(a.only_algos),
            "only_seeds": seeds}
    if a.dry_run:
        try:
            chosen = selected_points(sweep, **only)
        except SweepConfigError as e:
            p.exit(2, f"error: {' '.join(str(e).split())}\n")
        counts: dict[str, int] = {}
        for i, pt in enumerate(sweep.points):
            if i not in chosen:
                continue
            run_dir = out / "runs" / pt.name
            st = point_status(pt, run_dir)
            if not run_dir.exists() and finished_elsewhere(pt, sweep.finished):
                st = "done"  # finished in a `finished` folder: adopt_finished copies it
            counts[st] = counts.get(st, 0) + 1
            print(f"{st:7s} {run_dir}  "
                  + shlex.join(pt.cli_args(out / "runs")[:-3]))
        print(f"{len(chosen)} runs"
              + (f" (of the grid's {len(sweep.points)})" if len(chosen) < len(sweep.points)
                 else "") + ": " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())))
        return
    if a.max_workers is not None and a.max_workers < 1:
        p.error("--max-workers must be >= 1")
    if a.table_only and not (out / "runs").is_dir():
        p.exit(2, f"error: --table-only: {out / 'runs'} does not exist (no run of this sweep "
                  "to tabulate; check --out)\n")
    try:
        rows = run_sweep(sweep, out, address=a.address, max_workers=a.max_workers,
                         progress=not a.no_progress, run=not a.table_only, **only)
    except (SweepConfigError, ConnectionError, ValueError) as e:
        # the message names the argument (only_tasks, only_algos, only_seeds, --address)
        p.exit(2, f"error: {' '.join(str(e).split())}\n")
    if a.table_only:
        n = sum(r["status"] == "ok" for r in rows)
        print(f"{n} of {len(rows)} runs finished; table {out / 'sweep_results.csv'}, figure "
              f"{out / 'sweep_normalized_score.png'}")
        return
    failed = [r for r in rows if r["status"] == "failed"]
    n_ok = sum(r["status"] == "ok" for r in rows)
    n_pending = len(rows) - n_ok - len(failed)  # points left out by --only-*
    print(f"{n_ok} of {len(rows)} runs ok" + (f", {n_pending} not run (--only-*)"
                                               if n_pending else "")
          + f"; table {out / 'sweep_results.csv'}, figure {out / 'sweep_normalized_score.png'}")
    if failed:
        print(f"{len(failed)} failed: " + ", ".join(r["run_dir"] for r in failed),
              file=sys.stderr)
        raise SystemExit(1)


if __name__ == "__main__":
    # run the importable module's main, so that Ray pickles continuous.sweep.execute_point and
    # GridPoint by reference, not as __main__ objects
    from continuous.sweep import main as _main

    _main()
