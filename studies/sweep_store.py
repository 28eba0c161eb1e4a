"""Carry a long sweep across sessions: commit its finished runs, resume its interrupted ones.

A sweep of :mod:`continuous.sweep` writes its run directories under ``runs/sweeps/{name}/``,
which git ignores (checkpoints are large and scratch). A grid that takes longer than one session
is kept in the repository in two parts::

    python -m studies.sweep_store collect reduced   # after (or during) a session's sweep
    python -m studies.sweep_store restore reduced   # at the start of the next session
    python -m continuous.sweep continuous/sweeps/reduced.toml   # skips / resumes the rest

``collect NAME`` copies the small files of every *finished* run of ``runs/sweeps/NAME/runs/``
(``config.json``, ``results.json``, ``metrics.jsonl``, ``final_model.pt``: about 0.2 MB) into
``benchmarks/results/NAME_runs/``, and of every *interrupted* one (a ``checkpoint.pt`` and no
``results.json``) its checkpoint, config and metrics into
``benchmarks/results/in_progress/NAME/`` (removed there once the run has finished), and copies
the sweep's table and figure (``sweep_results.json`` / ``.csv``, ``sweep_normalized_score.png``)
to ``benchmarks/results/NAME.json`` / ``.csv`` / ``.png`` (the sweep rewrites them after every
finished run; ``python -m continuous.sweep CONFIG --table-only`` rewrites them from the finished
runs without running any). ``restore NAME`` puts both back where the sweep finds them (an
existing run directory is left alone): the finished runs are then skipped (their config matches
the grid point) and the interrupted ones resume from their checkpoint. A finished run that was
re-made since it was committed (moved aside as stale and run again) is copied again. The table's
``run_dir`` column is relative to the sweep's output directory (``runs/NAME/...``); the
committed copy of run ``runs/X`` is ``benchmarks/results/NAME_runs/X``.

The committed files go beside the grid: a study's grid ``studies/{study}/NAME.toml`` keeps its
table and run folder in ``studies/{study}/`` (``NAME.json``, ``NAME_runs/``), a shipped grid of
``continuous/sweeps/`` in ``benchmarks/results/``. Interrupted runs are carried in
``benchmarks/results/in_progress/NAME/`` either way.

A grid whose ``out`` lies in ``benchmarks/results/in_progress/`` and that names a ``finished``
folder (``calibrated_budget.toml``, ``contact_forces_left_out.toml``) is carried by the
repository itself; ``settle`` brings it up to date after (or during) a session::

    python -m studies.sweep_store settle continuous/sweeps/calibrated_budget.toml

``settle GRID.toml`` copies the small files of each of the grid's finished runs into its
``finished`` folder and removes the run's directory from the committed ``out`` (its checkpoint
is no longer needed), and writes the table of the *whole* grid beside that folder
(``X_runs/`` → ``X.json``, ``X.csv``), from the grid file itself. That matters when the grid was
run in pieces from narrowed copies of the file (one seed, one learner; ``continuous.sweep``'s
``--only-seeds`` / ``--only-algos`` keep the whole grid's table instead): each such piece
rewrote ``{out}/sweep_results.json`` with only its own points, under the copy's name. ``--dest ROOT``
writes into another checkout (runs made in a scratch worktree, committed from the main one):
there the interrupted runs' checkpoints are copied into ``out`` as well.

Names that would overwrite another result file (``NAME.json`` exists and is not a sweep table)
or whose grid lies in ``studies/ablation/`` (that study collects its sweeps itself, ``python -m
studies.ablation --collect``) are refused.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
from pathlib import Path

from benchmarks._machine import RESULTS_DIR
from continuous import sweep as sw

STUDIES_DIR = Path(__file__).resolve().parent
SELF_COLLECTING = STUDIES_DIR / "ablation"  # its grids' runs are collected by studies.ablation
SWEEPS_DIR = Path("runs/sweeps")
IN_PROGRESS = RESULTS_DIR / "in_progress"  # interrupted sweep runs carried to the next session
KEEP = ("config.json", "results.json", "metrics.jsonl", "final_model.pt")
CARRY = ("config.json", "checkpoint.pt", "metrics.jsonl")
TABLE = {"sweep_results.json": ".json", "sweep_results.csv": ".csv",
         "sweep_normalized_score.png": ".png"}


def _same_files(a: Path, b: Path, names: tuple[str, ...]) -> bool:
    """Whether ``a`` and ``b`` both hold each of ``names``, byte for byte the same."""
    return all((a / fn).exists() and (b / fn).exists()
               and (a / fn).read_bytes() == (b / fn).read_bytes() for fn in names)


def _copy_files(src: Path, dst: Path, names: tuple[str, ...]) -> None:
    """Copy those of ``names`` that ``src`` holds into ``dst`` (made if missing)."""
    dst.mkdir(parents=True, exist_ok=True)
    for fn in names:
        if (src / fn).exists():
            shutil.copy2(src / fn, dst / fn)


def collect(sweep_runs: Path, finished_dst: Path, carry_dst: Path) -> list[Path]:
    """Copy the small files of the finished runs of ``sweep_runs`` to ``finished_dst/{run}``
    and the resumable state of the interrupted ones to ``carry_dst/{run}``; returns the newly
    copied finished runs. A run carried before and finished since is removed from
    ``carry_dst``."""
    new = []
    # a name starting with "." is a sweep's copy still in progress (continuous.sweep.adopt_finished)
    for rd in sorted(p for p in sweep_runs.glob("*")
                     if p.is_dir() and ".stale" not in p.name and not p.name.startswith(".")):
        carry = carry_dst / rd.name
        if not (rd / "results.json").exists():
            if (finished_dst / rd.name / "results.json").exists():
                # an old interrupted copy of a run committed as finished (e.g. restored before
                # it finished elsewhere): nothing to carry
                if carry.exists():
                    shutil.rmtree(carry)
                continue
            if (rd / "checkpoint.pt").exists():
                _copy_files(rd, carry, CARRY)
            continue
        if carry.exists():
            shutil.rmtree(carry)
        dst = finished_dst / rd.name
        if _same_files(dst, rd, ("config.json", "results.json")):
            continue  # already committed (a run re-made since, e.g. stale, is copied again)
        _copy_files(rd, dst, KEEP)
        new.append(dst)
    if carry_dst.exists() and not any(carry_dst.iterdir()):
        carry_dst.rmdir()
    return new


def restore(sweep_runs: Path, *sources: Path) -> list[Path]:
    """Copy every run directory under ``sources`` (carried interrupted runs first, then the
    committed finished ones) to ``sweep_runs/{run}`` where none exists; returns those
    copied."""
    out = []
    for src in sources:
        for rd in sorted(p for p in src.glob("*") if p.is_dir()):
            dst = sweep_runs / rd.name
            if not dst.exists():
                shutil.copytree(rd, dst)
                out.append(dst)
    return out


def settle(grid: str | os.PathLike, out: str | os.PathLike | None = None,
           dest: str | os.PathLike | None = None) -> dict[str, int]:
    """Bring the committed state of grid ``grid`` up to date with its runs under ``out``
    (default: the grid's own, :func:`continuous.sweep.default_out`), writing into the checkout
    ``dest`` (default: this one). Each finished run's :data:`KEEP` files go to the grid's first
    ``finished`` folder and its directory under ``dest/out`` is removed; when ``out`` lies in
    :data:`IN_PROGRESS` and ``dest`` is another checkout, each interrupted run's :data:`CARRY`
    files go to ``dest/out/runs/{run}``; the table of every grid point (finished here or in the
    ``finished`` folder; the others ``pending`` or ``failed``) is written as ``X.json`` and
    ``X.csv`` beside the ``finished`` folder ``X_runs``. Returns counts: ``copied`` (finished
    runs new in ``finished``), ``carried``, ``removed``, ``ok`` (finished points in the table)
    and ``points``. Paths in the grid file are relative to the current directory."""
    sweep = sw.load_sweep(grid)
    if not sweep.finished:
        raise ValueError(f"grid: {grid} names no `finished` folder; settle needs one (or use "
                         "`collect NAME` for a grid under runs/sweeps/)")
    finished = Path(sweep.finished[0])
    if finished.is_absolute() or not finished.name.endswith("_runs"):
        raise ValueError(f"grid: its finished folder {finished} is not a relative X_runs "
                         "folder (the table is written beside it as X.json)")
    out = Path(out) if out is not None else sw.default_out(grid, sweep)
    if out.is_absolute():
        out = out.relative_to(Path.cwd())
    dest = Path(dest) if dest is not None else Path(".")
    elsewhere = dest.resolve() != Path.cwd().resolve()
    carried_in_repo = out.parts[:3] == IN_PROGRESS.relative_to(RESULTS_DIR.parent.parent).parts
    counts = dict(copied=0, carried=0, removed=0, ok=0, points=len(sweep.points))
    rows = []
    for p in sweep.points:
        src, kept, here = out / "runs" / p.name, dest / finished / p.name, dest / out / "runs" / p.name
        status = sw.point_status(p, src)
        if status == "done":
            if not _same_files(src, kept, ("config.json", "results.json")):
                _copy_files(src, kept, KEEP)
                counts["copied"] += 1
        elif status == "resume" and carried_in_repo and elsewhere:
            _copy_files(src, here, CARRY)
            counts["carried"] += 1
        # a run finished here is now in `kept` as well (its status there need not be re-read)
        if status == "done" or sw.point_status(p, kept) == "done":
            if carried_in_repo and here.exists():
                shutil.rmtree(here)
                counts["removed"] += 1
            record = {"status": "ok", "results": json.loads((kept / "results.json").read_text())}
            counts["ok"] += 1
        else:
            record = sw.not_run_record(src)
        rows.append(sw.result_row(p, record, out))
    stem = finished.name.removesuffix("_runs")
    with tempfile.TemporaryDirectory(dir=dest / finished.parent) as tmp:
        for written, ext in zip(sw.write_table(rows, sweep.axes, Path(tmp), sweep.source),
                                (".json", ".csv"), strict=True):
            os.replace(written, dest / finished.parent / f"{stem}{ext}")
    if carried_in_repo and (dest / out / "runs").is_dir() and not any((dest / out / "runs").iterdir()):
        (dest / out / "runs").rmdir()
    return counts


def home(name: str) -> Path:
    """Where the committed files of grid ``name`` go: the folder of its TOML if a study holds
    it (``studies/{study}/{name}.toml``), else ``benchmarks/results/``."""
    grids = sorted(STUDIES_DIR.glob(f"*/{name}.toml"))
    return grids[0].parent if grids else RESULTS_DIR


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m studies.sweep_store", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("action", choices=("collect", "restore", "settle"))
    p.add_argument("name", help="collect / restore: the sweep's name (its TOML stem, e.g. "
                                "reduced); settle: the grid file (GRID.toml)")
    p.add_argument("--sweeps-dir", type=Path, default=SWEEPS_DIR,
                   help="collect / restore: where the sweeps write (default: runs/sweeps)")
    p.add_argument("--out", default=None,
                   help="settle: the grid's output directory (default: its 'out', else "
                        "runs/sweeps/STEM)")
    p.add_argument("--dest", default=None,
                   help="settle: the checkout to write into (default: this one)")
    a = p.parse_args(argv)
    if a.action == "settle":
        if a.dest is not None and not Path(a.dest).is_dir():
            p.error(f"--dest: {a.dest} is not a directory")
        try:
            c = settle(a.name, out=a.out, dest=a.dest)
        except FileNotFoundError as e:
            p.error(f"name: {e}")
        except ValueError as e:  # the message names the argument
            p.error(str(e))
        print(f"{c['ok']} of {c['points']} points finished; {c['copied']} runs newly copied to "
              f"the finished folder, {c['removed']} finished run directories removed from out, "
              f"{c['carried']} interrupted runs carried")
        return
    if not a.name or "/" in a.name or a.name.startswith("."):
        p.error(f"name: {a.name!r} is not a sweep name (a TOML stem such as 'reduced')")
    dst = home(a.name)
    if dst == SELF_COLLECTING:
        p.error(f"name: {a.name!r} is an ablation sweep: use python -m studies.ablation "
                "--collect / --restore")
    table = dst / f"{a.name}.json"
    if table.exists():
        try:
            doc = json.loads(table.read_text())
        except ValueError:
            doc = None
        if not (isinstance(doc, dict) and "columns" in doc and "rows" in doc):
            p.error(f"name: {table} exists and is not a sweep table; choose another name")
    sweep_out = a.sweeps_dir / a.name
    finished, carry = dst / f"{a.name}_runs", IN_PROGRESS / a.name
    if a.action == "collect":
        if not (sweep_out / "runs").is_dir():
            p.error(f"name: {sweep_out / 'runs'} does not exist (nothing to collect)")
        new = collect(sweep_out / "runs", finished, carry)
        for fn, ext in TABLE.items():
            if (sweep_out / fn).exists():
                shutil.copy2(sweep_out / fn, dst / f"{a.name}{ext}")
        n_carry = len(list(carry.glob("*"))) if carry.exists() else 0
        print(f"{len(new)} finished runs copied to {finished}; {n_carry} interrupted in {carry}")
    else:
        out = restore(sweep_out / "runs", carry, finished)
        print(f"{len(out)} run directories restored under {sweep_out / 'runs'}")


if __name__ == "__main__":
    main()
