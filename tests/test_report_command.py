"""``python -m report``: its options, the pages it writes and checks, paths from result files
shown repo-relative, and that it builds the pages without torch."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from report import __main__ as cli
from report._format import repo_path

ROOT = Path(__file__).resolve().parents[1]
PAGES = ROOT / "docs" / "results"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "report", *args],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )


def test_help_prints_usage_and_writes_nothing():
    page = PAGES / "index.md"
    before, mtime = page.read_bytes(), page.stat().st_mtime_ns
    r = _run("--help")
    assert r.returncode == 0, r.stderr
    assert "usage: python -m report" in r.stdout
    assert page.read_bytes() == before and page.stat().st_mtime_ns == mtime
    assert _run("--no-such-option").returncode == 2
    assert page.stat().st_mtime_ns == mtime


def test_out_dir_and_check(tmp_path):
    assert _run("--out-dir", str(tmp_path)).returncode == 0
    texts = cli.all_pages()
    assert sorted(p.name for p in tmp_path.glob("*.md")) == sorted(texts)
    for name, text in texts.items():
        assert (tmp_path / name).read_text() == text  # the same pages as the in-process build
    assert _run("--check", "--out-dir", str(tmp_path)).returncode == 0
    edited = tmp_path / "speed.md"
    edited.write_text(edited.read_text() + "edited by hand\n")
    r = _run("--check", "--out-dir", str(tmp_path))
    assert r.returncode == 1 and "speed.md is out of date" in r.stdout
    assert edited.read_text().endswith("edited by hand\n")  # --check writes nothing


def test_committed_pages_are_current():
    for name, text in cli.all_pages().items():
        assert (PAGES / name).read_text() == text, f"{name}: run python -m report"


def test_index_links_every_page():
    index = (PAGES / "index.md").read_text()
    for name in cli.all_pages():
        if name != "index.md":
            assert f"]({name})" in index, name


def test_pages_build_without_torch():
    code = ("import sys\n"
            "class Block:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'torch' or name.startswith('torch.'):\n"
            "            raise ImportError('torch blocked')\n"
            "sys.meta_path.insert(0, Block())\n"
            "from report import __main__ as cli\n"
            "cli.all_pages()\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr


def test_repo_path_accepts_relative_and_foreign_absolute_paths():
    rel = "continuous/data/hopper/stats.json"
    assert repo_path(rel) == rel
    assert repo_path(str(ROOT / rel)) == rel
    assert repo_path("/some/other/checkout/" + rel) == rel  # older files: other machines
    assert repo_path(None) == "?"
    assert repo_path("/nowhere/known.json") == "/nowhere/known.json"


def test_committed_results_hold_no_absolute_paths():
    for base in (ROOT / "benchmarks" / "results", ROOT / "studies"):
        for p in sorted(base.rglob("*.json")):
            text = p.read_text()
            for key in ("stats_file", "demo_file", "out", "run_dir", "run", "reward_from",
                        "out_dir"):
                assert f'"{key}": "/' not in text, f"{p}: absolute {key}"
