"""report.results_obs_statistics: plain-update runs pair with the function-preserving runs of
the same seed and protocol only, each k gets its own row, and the row's tests match values
computed by hand on made-up sweep tables."""

from __future__ import annotations

from math import comb

import report.results_obs_statistics as R
from report._format import f


def _row(algo, seed, score, k=20, task="walker", steps=1_001_472):
    return {"task": task, "algo": algo, "seed": seed, "demos": 1, "demo_subsample": k,
            "steps": steps, "normalized_score": score, "status": "ok"}


def test_pairs_split_by_k_and_need_the_same_seed_and_budget():
    base = {"rows": [_row("wail", 0, 0.5), _row("wail", 0, 0.6, k=1), _row("wail", 1, 0.7),
                     _row("wail", 2, 0.1, steps=2_000_000), _row("gail", 3, 0.2)]}
    plain = {"rows": [_row("wail", 0, 0.55), _row("wail", 0, 0.9, k=1), _row("wail", 2, 0.3),
                      _row("wail", 3, 0.8), _row("gail", 3, 0.4)]}
    assert R.pairs(plain, base, "walker", "wail") == {20: [(0, 0.5, 0.55)], 1: [(0, 0.6, 0.9)]}
    assert R.pairs(plain, base, "walker", "gail") == {20: [(3, 0.2, 0.4)]}
    assert R.pairs(plain, None, "walker", "wail") == {}


def _docs(plain_scores, base_scores, k=20):
    return ({"rows": [_row("wail", s, x, k) for s, x in enumerate(plain_scores)]},
            {"rows": [_row("wail", s, x, k) for s, x in enumerate(base_scores)]})


def test_five_seeds_all_higher_and_apart_decide_by_both_tests(monkeypatch):
    plain, base = _docs([0.9, 0.8, 0.95, 0.85, 0.7], [0.1, 0.3, 0.2, 0.4, 0.5])
    monkeypatch.setattr(R, "COMPARISONS", (("p.json", {"walker": "b.json"}, "p.toml"),))
    monkeypatch.setattr(R, "load", lambda n: plain if n == "p.json" else base)
    text = "\n".join(R.section(f))
    # every plain run above every preserving run: P(X > Y) = 1, exact Mann-Whitney two-sided
    # p = 2 / C(10, 5); every difference positive: sign test p = 1/2^5 one-sided
    assert f"| {f(2 / comb(10, 5))} | plain ahead |" in text
    assert f"{f(1 / 32)} / {f(1.0)}" in text
    assert "| 1.00 [1.00, 1.00] |" in text
    assert "They agree in every row." in text
    assert "| Walker2d | WAIL | 20 | 5 |" in text


def test_the_page_says_where_the_set_rule_and_the_paired_test_disagree(monkeypatch):
    # plain above preserving in rank (96 of the 100 pairs of runs: Mann-Whitney decides), but
    # two seeds' pairs go the other way, so 8 of 10 differences are positive: sign test
    # p = P(Bin(10, 1/2) >= 8) = 56/1024 > 0.05
    plain_scores = [0.80 + 0.01 * i for i in range(8)] + [0.30, 0.31]
    base_scores = [0.10 + 0.01 * i for i in range(8)] + [0.40, 0.41]
    plain, base = _docs(plain_scores, base_scores)
    monkeypatch.setattr(R, "COMPARISONS", (("p.json", {"walker": "b.json"}, "p.toml"),))
    monkeypatch.setattr(R, "load", lambda n: plain if n == "p.json" else base)
    text = "\n".join(R.section(f))
    assert f"{f(56 / 1024)} / " in text
    assert "| 0.96 [" in text
    assert "Walker2d WAIL at k = 20 (" in text and "undecided by the sign test" in text


def test_a_missing_grid_is_a_todo_with_its_command(monkeypatch):
    monkeypatch.setattr(R, "COMPARISONS", (("p.json", {"walker": "b.json"}, "grid.toml"),))
    monkeypatch.setattr(R, "load", lambda n: None)
    text = "\n".join(R.section(f))
    assert "**TODO**" in text and "continuous.sweep grid.toml" in text
    assert "| Walker2d |" not in text
