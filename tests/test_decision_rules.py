"""studies.decision_rules: the Monte Carlo call rates against the closed form, and the committed
JSON against both (a rule's rate under "no difference" is its false-call rate)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from studies import decision_rules as D


def test_screen_closed_form_against_monte_carlo():
    # the closed form (an integral over max(s1, s2)) against a plain simulation of the rule
    rng = np.random.default_rng(0)
    for n, shift in ((3, 0.0), (5, 1.0)):
        x = rng.normal(shift, 1.0, (200_000, n))
        y = rng.normal(0.0, 1.0, (200_000, n))
        hits = np.abs(x.mean(1) - y.mean(1)) > np.maximum(x.std(1), y.std(1))
        assert D.screen_rate_exact(n, shift) == pytest.approx(hits.mean(), abs=0.005)


def test_three_seeds_cannot_give_a_verdict():
    rates = D.call_rates(3, 0.0, trials=150, seed=1)
    assert rates["verdict"]["rate"] == 0.0  # the exact test's smallest p at 3 vs 3 is 0.1
    assert rates["mannwhitney"]["rate"] == 0.0


def test_committed_rates_agree_with_the_closed_form_and_hold_the_level():
    data = json.loads((D.RESULTS / "decision_rules.json").read_text())
    assert {(r["n_seeds"], r["shift"]) for r in data["rows"]} >= {(3, 0.0), (5, 0.0), (10, 0.0)}
    for r in data["rows"]:
        sc = r["rates"]["screen"]
        se = np.sqrt(r["screen_exact"] * (1 - r["screen_exact"]) / data["trials"])
        assert abs(sc["rate"] - D.screen_rate_exact(r["n_seeds"], r["shift"])) < 4 * se
        if r["shift"] == 0.0:
            # the exact test (and so the verdict) holds its 5 % level; the screen does not
            assert r["rates"]["verdict"]["rate"] <= 0.05 + 4 * r["rates"]["verdict"]["se"]
            if r["n_seeds"] <= 5:
                assert sc["rate"] > 0.1
