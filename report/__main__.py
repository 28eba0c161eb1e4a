"""``python -m report [--check]``: write every page of ``docs/results/`` from the committed JSON
(``--check``: write nothing, exit 1 if a page is out of date)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from report import decision_rules, decisions, pages, policy_step
from report._paths import PAGES


def all_pages() -> dict[str, str]:
    """Every page of docs/results/, ``{file name: text}``."""
    out = pages.build()
    out["policy_step.md"] = policy_step.build_page(json.loads(policy_step.SUMMARY.read_text()))
    out["statistics.md"] = decision_rules.build_page(json.loads(decision_rules.SOURCE.read_text()))
    out["decisions.md"] = decisions.build_page()
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m report", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true",
                    help="write nothing; exit 1 if a page is out of date")
    ap.add_argument("--out-dir", type=Path, default=PAGES,
                    help="the folder of the pages (default: docs/results/ of this checkout)")
    a = ap.parse_args(argv)
    out_dir = a.out_dir
    texts = all_pages()
    if a.check:
        stale = [n for n, t in texts.items()
                 if not (out_dir / n).exists() or (out_dir / n).read_text() != t]
        for n in stale:
            print(f"{out_dir / n} is out of date: run python -m report")
        if stale:
            sys.exit(1)
        print(f"{len(texts)} pages in {out_dir} are up to date")
        return
    out_dir.mkdir(parents=True, exist_ok=True)
    for n, t in texts.items():
        (out_dir / n).write_text(t)
        print(out_dir / n)
    policy_step.draw_figure(json.loads(policy_step.SUMMARY.read_text()), policy_step.FIGURE)


if __name__ == "__main__":
    main()
