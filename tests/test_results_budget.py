"""``report.results_budget``: the step-budget subsection (TRPO on the true reward beside the imitation cells), from synthetic cells."""

from __future__ import annotations

import statistics

import pytest

import report.paper_values as pv
from report._format import f
from report.results_budget import budget_section, rl_reference_cells
from report.results_paper import OurCell


def _cell(method, demos, scores, steps=1_000_000, k=20, settings="", src="a.json", task="halfcheetah"):
    return OurCell(task, method, demos, k, settings, src, tuple(scores), steps)


ENV = 'reward_from="env"'
CELLS = [_cell("rl", 1, (0.3, 0.5), settings=ENV, src="rl.json"),
         _cell("rl", 1, (0.4,), settings=ENV, src="rl2.json"),
         _cell("rl", 1, (0.99,), settings='reward_from="runs/x"'),  # a learned reward: not it
         _cell("wail", 1, (0.1, 0.2)), _cell("wail", 25, (0.25, 0.35)),
         _cell("gail", 4, (0.2,)), _cell("bc", 1, (0.0,), steps=0),
         _cell("wail", 1, (0.456,), settings="epsilon=0.1"),  # an ablation: not shown
         _cell("wail", 10, (0.8,), steps=2_000_000)]  # another budget: not shown


def test_the_rl_reference_pools_the_rl_cells_of_a_task():
    c = rl_reference_cells(CELLS)["halfcheetah"]
    assert sorted(c.scores) == [0.3, 0.4, 0.5] and c.source == "rl.json, rl2.json"


def test_the_section_compares_the_same_budget_only():
    text = "\n".join(budget_section(CELLS, f))
    assert f"{f(0.4)} ± {f(statistics.pstdev([0.3, 0.5, 0.4]))} (3)" in text
    wail = next(ln for ln in text.splitlines() if "| WAIL |" in ln)
    assert f"1 (k = 20): {f(0.15)}, 25 (k = 20): {f(0.3)}" in wail
    assert "0.456" not in wail and "10 (k = 20)" not in wail
    assert f"1: {f(pv.paper_normalized('halfcheetah', 'wail', 1).mean)}" in wail
    # the best imitation cell (WAIL N = 25, 0.30) as a multiple of the RL reference (0.40)
    assert f"(WAIL, N = 25) {f(0.3)}, {f(0.75, 2)} times that" in text


def test_no_rl_reference_run_no_section():
    assert budget_section([c for c in CELLS if c.method != "rl"], f) == []


def test_late_gain_is_the_normalised_rise_over_the_last_quarter():
    from report.results_budget import late_gain

    # training return = steps / 10 at steps 10, 20, ..., 1000 (expert 100, random 0)
    rows = [{"steps": s, "train/episode_return": s / 10} for s in range(10, 1001, 10)]
    end = statistics.fmean(s / 10 for s in range(960, 1001, 10))      # (950, 1000]
    before = statistics.fmean(s / 10 for s in range(710, 751, 10))    # (700, 750]
    assert late_gain(rows, 100.0, 0.0) == pytest.approx((end - before) / 100.0)
    assert late_gain(rows, 200.0, 100.0) == pytest.approx((end - before) / 100.0)
    flat = [{"steps": s, "train/episode_return": 5.0} for s in range(10, 1001, 10)]
    assert late_gain(flat, 100.0, 0.0) == 0.0
    assert late_gain([{"steps": 10, "train/episode_return": None}], 1.0, 0.0) is None


def test_the_section_reads_the_late_gain_of_committed_runs(tmp_path):
    import json

    d = tmp_path / "a_runs" / "halfcheetah__wail__d1__s0"  # the runs of CELLS' a.json
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"config": {"env": "halfcheetah", "demos": 1,
                                                          "demo_subsample": 20}}))
    (d / "results.json").write_text(json.dumps({"algo": "wail", "reference": {
        "expert": 100.0, "random": 0.0}}))
    (d / "metrics.jsonl").write_text("\n".join(json.dumps(
        {"steps": s, "train/episode_return": s / 10}) for s in range(10, 1001, 10)))
    text = "\n".join(budget_section(CELLS, f, tmp_path))
    assert f"WAIL N = 1 (k = 20) {f(0.25)} (1)" in text
    (tmp_path / "a_runs").rename(tmp_path / "z_runs")  # a file no cell of the table comes from
    assert "late gain" not in "\n".join(budget_section(CELLS, f, tmp_path))
