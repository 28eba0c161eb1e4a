"""Two sweep tables' rows paired seed by seed: the rows of one task and learner that ran under
the same protocol in both, so that a per-seed difference isolates the one setting the two grids
differ in (the absorbing input, the features the cost sees, ...)."""

from __future__ import annotations

from collections.abc import Callable

from report._format import ci_text
from report.statistics import paired_difference

#: what a row must share with its pair besides task, algo and seed
PROTOCOL = ("steps", "demos", "demo_subsample")
#: the steps of one TRPO iteration (2,048): two runs of one budget may stop an iteration apart
ITERATION_STEPS = 2048


def table_rows(doc: dict | None, task: str, algo: str) -> dict[int, list[dict]]:
    """seed -> the finished rows of ``task`` / ``algo`` of a sweep table (a grid may hold
    several protocols per seed, e.g. k = 1 and k = 20); ``doc`` ``None`` gives ``{}``."""
    out: dict[int, list[dict]] = {}
    for r in (doc or {}).get("rows", []):
        if (r.get("task") == task and r.get("algo") == algo and r.get("status", "ok") == "ok"
                and r.get("normalized_score") is not None):
            out.setdefault(int(r["seed"]), []).append(r)
    return out


def same_protocol(a: dict, b: dict) -> bool:
    """Two rows agree on every key of :data:`PROTOCOL` (steps: within one iteration)."""
    return all((abs(int(a[k]) - int(b[k])) <= ITERATION_STEPS) if k == "steps"
               else a.get(k) == b.get(k) for k in PROTOCOL)


def seed_pairs(treated: dict | None, baseline: dict | None, task: str, algo: str
               ) -> list[tuple[int, dict, dict]]:
    """``(seed, baseline row, treated row)``, by seed, for every finished row of ``treated``
    whose seed has a finished ``baseline`` row of the same task, learner and protocol
    (:func:`same_protocol`; the first such row where a seed has several)."""
    base = table_rows(baseline, task, algo)
    out = []
    for seed, rows in sorted(table_rows(treated, task, algo).items()):
        for r in rows:
            d = next((d for d in base.get(seed, []) if same_protocol(d, r)), None)
            if d is not None:
                out.append((seed, d, r))
    return out


def scores(pairs: list[tuple[int, dict, dict]]) -> list[tuple[int, float, float]]:
    """``(seed, baseline score, treated score)`` of :func:`seed_pairs`' rows (their
    ``normalized_score``)."""
    return [(seed, float(d["normalized_score"]), float(r["normalized_score"]))
            for seed, d, r in pairs]


def paired_cells(ps: list[tuple[int, float, float]], words: tuple[str, str],
                 f: Callable[[float], str]) -> tuple[str, dict, str]:
    """The paired comparison of :func:`scores`' ``ps`` as the end of a table row, ``seeds |
    baseline mean [CI] | treated mean [CI] | difference [CI] | sign test p higher / lower |
    verdict |`` (:func:`report.statistics.paired_difference`), the verdict in ``words``
    (treated higher, treated lower) or ``undecided``; returns ``(cells, difference,
    verdict)``."""
    p = paired_difference([(x, y) for _, x, y in ps])
    v, n = p["difference"], p["n"]
    verdict = {"above": words[0], "below": words[1], "undecided": "undecided"}[v["verdict"]]
    return (f"{n} | {ci_text(p['x'], n)} | {ci_text(p['y'], n)} | {ci_text(v['mean'], n)} | "
            f"{f(v['p_above'])} / {f(v['p_below'])} | {verdict} |", v, verdict)
