"""Where the committed results live: the timed benchmarks' ``benchmarks/results/`` and one
folder per study, ``studies/{study}/`` (each beside the module that writes it)."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
STUDIES = ROOT / "studies"
DOCS = ROOT / "docs"
FIGURES = DOCS / "figures"
PAGES = DOCS / "results"


def study_dirs() -> list[Path]:
    """Every study's folder, ``studies/{study}/``, sorted."""
    return sorted(d for d in STUDIES.iterdir() if d.is_dir() and not d.name.startswith(("_", ".")))


def result_dirs() -> list[Path]:
    """``benchmarks/results/`` first, then every study's folder."""
    return [RESULTS, *study_dirs()]


def find_result(name: str) -> Path:
    """The committed file ``name`` (e.g. ``stability.json``): in ``benchmarks/results/`` or in a
    study's folder (the first that has it; ``benchmarks/results/{name}`` when none does)."""
    for d in result_dirs():
        if (d / name).exists():
            return d / name
    return RESULTS / name


def locate(res_dir: Path, name: str) -> Path:
    """``res_dir / name``; for the committed results (``res_dir`` is ``benchmarks/results/``) a
    name that a study's folder holds instead is found there (a test's folder is taken as is)."""
    p = res_dir / name
    if p.exists() or Path(res_dir).resolve() != RESULTS:
        return p
    return find_result(name)


def source_dirs(res_dir: Path) -> list[tuple[Path, Path]]:
    """``(folder, base)`` pairs to read result files from: ``res_dir`` itself (names shown
    relative to it), and for the committed results also every study's folder (names shown
    relative to the repository root, ``studies/{study}/NAME.json``)."""
    if Path(res_dir).resolve() != RESULTS:
        return [(Path(res_dir), Path(res_dir))]
    return [(RESULTS, RESULTS), *((d, ROOT) for d in study_dirs())]
