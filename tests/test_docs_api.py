"""The API sections of ``docs/algorithms/*.md`` match the docstrings (``docs/gen_api.py``).

A failure means a docstring or signature changed without regenerating the pages: run
``python docs/gen_api.py`` from the repository root and commit the Markdown it rewrites.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GEN_PATH = ROOT / "docs" / "gen_api.py"


def _load_generator():
    spec = importlib.util.spec_from_file_location("gen_api", GEN_PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("gen_api", module)
    spec.loader.exec_module(module)
    return module


gen = _load_generator()


def _page_text(page: str) -> str:
    path = gen.page_path(page)
    if not path.exists():
        pytest.skip(f"{path.relative_to(ROOT)} is missing: no API block to check")
    return path.read_text(encoding="utf-8")


@pytest.mark.parametrize("page", list(gen.API_OBJECTS))
def test_api_blocks_are_current(page):
    text = _page_text(page)
    new, stale = gen.regenerate(page, text)
    if stale:
        # first differing line, to say what drifted
        old_lines, new_lines = text.splitlines(), new.splitlines()
        k = next(
            (i for i, (a, b) in enumerate(zip(old_lines, new_lines, strict=False)) if a != b),
            min(len(old_lines), len(new_lines)),
        )
        committed = old_lines[k] if k < len(old_lines) else "<end of file>"
        generated = new_lines[k] if k < len(new_lines) else "<end of file>"
        pytest.fail(
            f"docs/algorithms/{page}.md: block(s) {stale} differ from the docstrings "
            f"(line {k + 1}: committed {committed!r}, generated {generated!r}); "
            "run `python docs/gen_api.py` and commit the result"
        )


def test_check_reports_a_stale_block_and_rewrite_only_touches_the_block(tmp_path, monkeypatch):
    page = "bc"
    text = _page_text(page)
    start, end = f"<!-- api:{page}:start -->", f"<!-- api:{page}:end -->"
    tampered = text.replace(end, "stale line\n" + end)
    assert tampered != text
    (tmp_path / f"{page}.md").write_text(tampered, encoding="utf-8")
    monkeypatch.setattr(gen, "PAGES_DIR", tmp_path)
    monkeypatch.setattr(gen, "API_OBJECTS", {page: gen.API_OBJECTS[page]})

    messages: list[str] = []
    assert gen.main(["--check"], echo=messages.append) == 1
    assert len(messages) == 1 and f"{page}.md" in messages[0] and f"api:{page}" in messages[0]
    assert (tmp_path / f"{page}.md").read_text(encoding="utf-8") == tampered  # check: no write

    assert gen.main([], echo=messages.append) == 0
    assert (tmp_path / f"{page}.md").read_text(encoding="utf-8") == text
    assert gen.main(["--check"], echo=messages.append) == 0
    # outside the markers nothing moved
    assert text.split(start)[0] == tampered.split(start)[0]
    assert text.split(end)[1] == tampered.split(end)[1]


def test_missing_markers_are_an_error(tmp_path, monkeypatch):
    (tmp_path / "bc.md").write_text("# BC\n\nno markers here\n", encoding="utf-8")
    monkeypatch.setattr(gen, "PAGES_DIR", tmp_path)
    monkeypatch.setattr(gen, "API_OBJECTS", {"bc": gen.API_OBJECTS["bc"]})
    messages: list[str] = []
    assert gen.main(["--check"], echo=messages.append) == 2
    assert "api:bc:start" in messages[0]


def test_docstring_rendering():
    doc = (
        "Summary with ``code`` and :math:`x^2`, see :func:`~wail_ref.ot.wasserstein`.\n"
        "\n"
        ".. math::\n"
        "\n"
        "    a = b\n"
        "    + c\n"
        "\n"
        "====  =====\n"
        "kind  value\n"
        "====  =====\n"
        "one   :math:`1`\n"
        "====  =====\n"
        "\n"
        "Parameters\n"
        "----------\n"
        "x : (n,) array, the\n"
        "    input.\n"
        "a, b : floats; c : int.\n"
        "\n"
        "Returns\n"
        "-------\n"
        "A wrapped sentence\n"
        "over two lines.\n"
        "\n"
        "Notes\n"
        "-----\n"
        "Prose stays prose.\n"
    )
    assert gen.render_docstring(doc) == (
        "Summary with `code` and $x^2$, see `wail_ref.ot.wasserstein`.\n"
        "\n"
        "\n"
        "$$a = b + c$$\n"
        "\n"
        "| kind | value |\n"
        "|---|---|\n"
        "| one | $1$ |\n"
        "\n"
        "**Parameters**\n"
        "\n"
        "- `x`: (n,) array, the input.\n"
        "- `a, b`: floats; c : int.\n"
        "\n"
        "**Returns**\n"
        "\n"
        "- A wrapped sentence\n"
        "  over two lines.\n"
        "\n"
        "**Notes**\n"
        "\n"
        "Prose stays prose."
    )


def test_signature_shows_keyword_only_and_drops_self():
    def f(a, b=1, *, c="x", **kw):  # pragma: no cover - only inspected
        pass

    class K:
        def m(self, a, *args, d=None):  # pragma: no cover - only inspected
            pass

    assert gen.signature("mod.f", f, False) == "def f(a, b=1, *, c='x', **kw)"
    assert gen.signature("mod.K.m", K.m, True) == "def m(a, *args, d=None)"
    assert gen.signature("mod.K", K, False) == "class K()"
