"""Hygiene of the tutorials and the Markdown docs (the notebooks themselves run under nbmake).

* notebooks are committed without outputs (CI executes them) and are valid nbformat;
* each opens with a Markdown cell that says what it shows, and reads no file by a path that
  only exists in a development checkout (``../shared``, absolute paths);
* every relative link in ``docs/*.md`` and ``README.md`` points at a file that exists (there is
  no docs build to catch a broken one).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
DOCS = [*sorted((ROOT / "docs").rglob("*.md")), ROOT / "README.md"]


def test_there_are_seven_tutorials():
    names = [p.stem for p in NOTEBOOKS]
    assert len(names) == 7, names
    assert [n[:2] for n in names] == ["01", "02", "03", "04", "05", "06", "07"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_valid_and_stripped(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{path.name} cell {i} has outputs: strip them before committing"
            assert cell.execution_count is None, f"{path.name} cell {i} has an execution count"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_says_what_it_shows_and_uses_no_dev_paths(path):
    nb = nbformat.read(path, as_version=4)
    first = nb.cells[0]
    assert first.cell_type == "markdown" and "What this notebook shows" in first.source
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    assert "../shared" not in code and "/work/" not in code
    assert "import wail_ref" in code


_LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


@pytest.mark.parametrize("path", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(path):
    text = path.read_text(encoding="utf-8")
    broken = []
    for target in _LINK.findall(text):
        if re.match(r"^[a-z]+:", target):  # http:, https:, mailto:
            continue
        if not (path.parent / target).exists():
            broken.append(target)
    assert not broken, f"{path.relative_to(ROOT)}: broken links {broken}"
