"""The number and text formatters every results page shares, and the loader of committed JSON."""

from __future__ import annotations

import json
from pathlib import Path, PurePosixPath

from report._paths import ROOT, find_result


def repo_path(path):
    """A path from a result file, shown relative to the repository root.

    New files store it relative already (``continuous/data/hopper/stats.json``); older ones
    hold the absolute path of the machine they ran on, which is cut to the part from the
    first top-level directory of this repository on (``.../continuous/data/...``).
    """
    if not path:
        return "?"
    p = PurePosixPath(str(path))
    if not p.is_absolute():
        return str(p)
    try:
        return Path(path).relative_to(ROOT).as_posix()
    except ValueError:
        pass
    tops = {d.name for d in ROOT.iterdir() if d.is_dir()}
    for k, part in enumerate(p.parts):
        if part in tops:
            return PurePosixPath(*p.parts[k:]).as_posix()
    return str(p)


def load(name):
    """The committed result file ``name`` (``benchmarks/results/`` or a study's folder), parsed;
    ``None`` if there is none."""
    p = find_result(name)
    return json.loads(p.read_text()) if p.exists() else None


def f(x, nd=3):
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int,)) and not isinstance(x, bool):
        return f"{x:,}"
    if isinstance(x, float):
        if x != 0 and (abs(x) < 10 ** -nd or abs(x) >= 1e5):
            return f"{x:.2e}"
        return f"{x:.{nd}f}"
    return str(x)


def machine(d):
    m = d.get("machine", {})
    v = m.get("versions", {})
    return (f"machine: {m.get('cpu', '?')}, {m.get('cores', '?')} cores, {m.get('memory_gib', '?')} GiB; "
            f"python {m.get('python', '?')}, numpy {v.get('numpy', '?')}, torch {v.get('torch', '?')}, "
            f"POT {v.get('pot', '?')}; run {m.get('date', '?')}")


def ci_text(ci: dict, n: int, nd: int = 3) -> str:
    """``mean [low, high]`` of an interval dict (``estimate``, ``low``, ``high``); ``mean [—]``
    when it rests on one seed (no interval)."""
    if n < 2:
        return f"{f(ci['estimate'], nd)} [—]"
    return f"{f(ci['estimate'], nd)} [{f(ci['low'], nd)}, {f(ci['high'], nd)}]"


def todo(what, cmd):
    return f"> **TODO** — no result file yet for {what}. Produce it with `{cmd}`; this section will then quote it.\n"
