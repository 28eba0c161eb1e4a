"""``benchmarks.results_budget``: the policy step's ceiling subsection, from synthetic cells."""

from __future__ import annotations

import statistics

import benchmarks.paper_values as pv
from benchmarks.make_results_md import f
from benchmarks.results_budget import budget_ceiling_section, ceiling_cells
from benchmarks.results_paper import OurCell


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


def test_ceiling_pools_the_rl_cells_of_a_task():
    c = ceiling_cells(CELLS)["halfcheetah"]
    assert sorted(c.scores) == [0.3, 0.4, 0.5] and c.source == "rl.json, rl2.json"


def test_the_section_compares_the_same_budget_only():
    text = "\n".join(budget_ceiling_section(CELLS, f))
    assert f"{f(0.4)} ± {f(statistics.pstdev([0.3, 0.5, 0.4]))} (3)" in text
    wail = next(ln for ln in text.splitlines() if "| WAIL |" in ln)
    assert f"1 (k = 20): {f(0.15)}, 25 (k = 20): {f(0.3)}" in wail
    assert "0.456" not in wail and "10 (k = 20)" not in wail
    assert f"1: {f(pv.paper_normalized('halfcheetah', 'wail', 1).mean)}" in wail
    # the best imitation cell (WAIL N = 25, 0.30) as a fraction of the ceiling (0.40)
    assert f"(WAIL, N = 25) {f(0.3)}, {f(0.75, 2)} of it" in text


def test_no_ceiling_run_no_section():
    assert budget_ceiling_section([c for c in CELLS if c.method != "rl"], f) == []
