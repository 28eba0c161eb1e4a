"""``benchmarks.make_results_md``: its options, and paths from result files shown repo-relative."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import benchmarks.make_results_md as mrm

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "results.md"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "benchmarks.make_results_md", *args],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )


def test_help_prints_usage_and_writes_nothing():
    before, mtime = PAGE.read_bytes(), PAGE.stat().st_mtime_ns
    r = _run("--help")
    assert r.returncode == 0, r.stderr
    assert "usage: python -m benchmarks.make_results_md" in r.stdout
    assert PAGE.read_bytes() == before and PAGE.stat().st_mtime_ns == mtime
    assert _run("--no-such-option").returncode == 2
    assert PAGE.stat().st_mtime_ns == mtime


def test_output_and_check(tmp_path):
    out = tmp_path / "results.md"
    assert _run("--output", str(out)).returncode == 0
    assert out.read_text() == mrm.TEXT  # the same page as the in-process build
    assert _run("--check", "--output", str(out)).returncode == 0
    out.write_text(out.read_text() + "edited by hand\n")
    r = _run("--check", "--output", str(out))
    assert r.returncode == 1 and "out of date" in r.stdout
    assert out.read_text().endswith("edited by hand\n")  # --check writes nothing


def test_repo_path_accepts_relative_and_foreign_absolute_paths():
    rel = "continuous/data/hopper/stats.json"
    assert mrm.repo_path(rel) == rel
    assert mrm.repo_path(str(ROOT / rel)) == rel
    assert mrm.repo_path("/some/other/checkout/" + rel) == rel  # older files: other machines
    assert mrm.repo_path(None) == "?"
    assert mrm.repo_path("/nowhere/known.json") == "/nowhere/known.json"


def test_committed_results_hold_no_absolute_paths():
    for p in sorted((ROOT / "benchmarks" / "results").rglob("*.json")):
        text = p.read_text()
        for key in ("stats_file", "demo_file", "out", "run_dir", "run", "reward_from",
                    "out_dir"):
            assert f'"{key}": "/' not in text, f"{p}: absolute {key}"
