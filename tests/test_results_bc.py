"""``report.results_bc``: the BC generalisation subsection of docs/results/experts.md, built from a
synthetic ``bc_generalisation.json``."""

from __future__ import annotations

import statistics

from report._format import f
from report.results_bc import bc_generalisation_section
from studies.bc_generalisation import cells


def _run(task, n, k, seed, score, same, other, own):
    return {"task": task, "demos": n, "subsample": k, "seed": seed, "normalized_score": score,
            "errors": {"train": 1e-4, "held_out_same": same, "held_out_other": other,
                       "on_policy": own},
            "nearest_neighbour": {"held_out_same": None if same is None else 2 * same,
                                  "held_out_other": None if other is None else 2 * other}}


def _doc():
    runs = [_run("hopper", 25, 20, s, x, 0.005, None, 0.01 + s / 100)
            for s, x in enumerate((0.9, 0.95, 0.8))]
    runs += [_run("halfcheetah", 25, 20, s, 0.01, 0.09, None, 1.5) for s in range(3)]
    runs += [_run("halfcheetah", 4, 20, s, 0.0, 0.2, 0.25, 1.4) for s in range(2)]
    runs += [_run("halfcheetah", 1, 1, 0, 0.02, None, 0.4, 2.0)]
    return {"settings": {"episodes": 5}, "label_check": {"hopper": 1e-6, "halfcheetah": 3e-6},
            "spearman_score_vs_on_policy_error": {"all": {"on_policy": -0.8123, "runs": 9},
                                                  "hopper": {"on_policy": -0.5, "runs": 3}},
            "cells": cells(runs), "runs": runs}


def test_the_table_has_one_row_per_cell_with_the_seed_means():
    text = "\n".join(bc_generalisation_section(_doc(), f))
    rows = [ln for ln in text.splitlines() if ln.startswith("| Hopper") or ln.startswith("| HalfCheetah")]
    assert len(rows) == 4
    hop = next(r for r in rows if r.startswith("| Hopper | 25 "))
    assert f"| {f(statistics.fmean([0.9, 0.95, 0.8]))} |" in hop
    assert f"| {f(statistics.fmean([0.01, 0.02, 0.03]))} |" in hop  # own-states error
    one = next(r for r in rows if r.startswith("| HalfCheetah | 1 "))
    assert "all pairs" in one and "| — |" in one  # no skipped pairs with k = 1


def test_the_reading_is_computed_from_the_file():
    text = " ".join(bc_generalisation_section(_doc(), f))
    assert f"to {f(3e-6)}" in text  # the largest label difference
    # the tasks ordered by their skipped-pair error at the largest N with k = 20
    assert text.index(f"Hopper (N = 25) {f(0.005)}") < text.index(f"HalfCheetah (N = 25) {f(0.09)}")
    assert f"HalfCheetah {f(0.2)} (4), {f(0.09)} (25)" in text
    assert (f"HalfCheetah's error at N = 25 ({f(0.09)}) is nearest to Hopper at N = 25 "
            f"({f(0.005)}, score {f(statistics.fmean([0.9, 0.95, 0.8]))})") in text
    assert f"{f(-0.8123)} over all 9 runs" in text and "Hopper -0.500 (3 runs)" in text
    assert (f"HalfCheetah N = 1: score {f(0.02)}, other-trajectory error {f(0.4)}, own-states "
            f"error {f(2.0)}") in text


def test_no_file_no_section():
    assert bc_generalisation_section(None, f) == []
    assert bc_generalisation_section({"cells": []}, f) == []
