"""The command line every page writer of ``report/`` shares: build the page from its JSON,
write it (``--check``: compare only, exit 1 when the committed page is out of date)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path


def page_main(prog: str, doc: str, source: Path, page: Path, build: Callable[[dict], str],
              after_write: Callable[[dict], None] | None = None, argv=None) -> None:
    """``python -m PROG [--check]``: ``build(json of source)`` written to ``page`` (then
    ``after_write(data)``, e.g. a figure), or with ``--check`` compared with it."""
    ap = argparse.ArgumentParser(prog=prog, description=doc,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true",
                    help="write nothing; exit 1 if the page is out of date")
    a = ap.parse_args(argv)
    data = json.loads(source.read_text())
    text = build(data)
    if a.check:
        if not page.exists() or page.read_text() != text:
            print(f"{page} is out of date: run {prog}")
            sys.exit(1)
        return
    page.parent.mkdir(parents=True, exist_ok=True)
    page.write_text(text)
    if after_write is not None:
        after_write(data)
    print(page)
