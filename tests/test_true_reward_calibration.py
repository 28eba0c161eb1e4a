"""studies.true_reward_calibration: the budget rule on curves whose answer is known in closed
form, and its errors."""

from __future__ import annotations

import numpy as np
import pytest

from studies import true_reward_calibration as C


def test_saturating_curve_budget_is_tau_ln10():
    """r(s) = 1 - exp(-s / tau): the plateau is ~1, the curve reaches 0.9 of it at
    s = tau ln 10 (no smoothing: a window shorter than the spacing), the first evaluation at
    or after that is the budget, and the curve has plateaued."""
    tau = 2e6
    steps = np.arange(1, 401) * 5e4  # 20M steps, tau * 10
    cal = C.calibrate(steps, 1 - np.exp(-steps / tau), window=1.0)
    assert cal["plateau"] == pytest.approx(1 - np.exp(-10))
    want = tau * np.log(1 / (1 - 0.9 * cal["plateau"]))
    assert cal["budget"] == steps[np.searchsorted(steps, want)]
    assert cal["budget"] == pytest.approx(tau * np.log(10), abs=5e4)
    assert cal["plateaued"] and cal["late_rise"] < 1e-3


def test_a_linear_curve_has_not_plateaued_and_its_budget_is_at_90_percent():
    steps = np.arange(1, 101) * 1e5
    cal = C.calibrate(steps, steps / steps[-1], window=1.0)
    assert not cal["plateaued"] and cal["late_rise"] == pytest.approx(0.1, rel=0.02)
    assert cal["budget"] == pytest.approx(0.9 * steps[-1])


def test_a_short_run_is_not_judged_plateaued_on_its_last_few_evaluations():
    # a rise to 1 at 1M and flat to 1.2M, evaluated every 50k: the last 10 % (two
    # evaluations) equal the 10 % before, but over the last window (500k) against the window
    # before, the curve is still rising
    steps = np.arange(1, 25) * 5e4
    score = np.minimum(steps / 1e6, 1.0)
    cal = C.calibrate(steps, score)
    last, before = score[steps > 7e5].mean(), score[(steps > 2e5) & (steps <= 7e5)].mean()
    assert not cal["plateaued"] and cal["late_rise"] == pytest.approx(last - before)
    assert C.calibrate(steps, score, window=1e5)["plateaued"]  # judged on 10 %: 'plateaued'


def test_the_imitation_budget_caps_the_plateau_at_the_expert():
    # TRPO passes the expert (Ant): a saturating curve with plateau 2 reaches 0.9 x 1 long before
    # 0.9 x 2; the imitation budget is settled before the run plateaus. Below the expert
    # (plateau 0.5) the two budgets are the same.
    tau = 2e6
    steps = np.arange(1, 201) * 5e4
    for top in (2.0, 0.5):
        score = top * (1 - np.exp(-steps / tau))
        cal = C.calibrate(steps, score)
        sm = np.asarray(cal["smoothed"])
        want = steps[np.argmax(sm >= 0.9 * min(cal["plateau"], 1.0))]
        assert cal["imitation_budget"] == want
        assert (cal["imitation_budget"] < cal["budget"]) == (top > 1)
    short = C.calibrate(steps[:60], 2.0 * (1 - np.exp(-steps[:60] / tau)))
    assert not short["plateaued"] and short["plateau"] >= 1 and short["imitation_budget_settled"]
    low = C.calibrate(steps[:20], 0.5 * (1 - np.exp(-steps[:20] / tau)))
    assert not low["plateaued"] and not low["imitation_budget_settled"]


def test_a_low_curve_still_rising_has_not_plateaued():
    """Humanoid's case: a curve near 0.08 of the expert that rises by 0.01 over its last 10 %
    has risen by an eighth of its level, not plateaued, though 0.01 is far below 0.05 of the
    expert-random span; the same relative rise on a curve at 1 (0.125) is not a plateau either,
    and a rise of 2 % of the level is one."""
    steps = np.arange(1, 41) * 5e4  # 2M steps, the last 10 % = 200k < the window 500k
    for level, slope in ((0.08, 0.01), (1.0, 0.125), (0.5, 0.01)):
        # flat at `level` up to 1M, then a linear rise: over the last window against the one
        # before, the mean rises by `slope`
        score = level + slope * np.clip((steps - 1e6) / 5e5, 0, None)
        cal = C.calibrate(steps, score, window=5e5)
        assert cal["late_rise"] == pytest.approx(slope, rel=0.05)
        assert cal["plateaued"] == (slope <= 0.05 * cal["plateau"])
    assert not C.calibrate(steps, 0.08 + 0.01 * np.clip((steps - 1e6) / 5e5, 0, None))["plateaued"]


def test_smoothing_is_a_trailing_mean():
    steps = np.array([1.0, 2.0, 3.0, 4.0])
    assert C.smooth(steps, np.array([0.0, 2.0, 4.0, 6.0]), 2.0).tolist() == [0.0, 1.0, 3.0, 5.0]


def test_noise_smoothed_budget_against_the_noise_free_one():
    """With 5-episode noise (sd 0.05) on the saturating curve, the smoothed rule finds a budget
    within ~2 smoothing windows of the noise-free one."""
    tau, rng = 2e6, np.random.default_rng(0)
    steps = np.arange(1, 401) * 5e4
    clean = C.calibrate(steps, 1 - np.exp(-steps / tau), window=1.0)["budget"]
    noisy = C.calibrate(steps, 1 - np.exp(-steps / tau) + rng.normal(0, 0.05, steps.size))
    assert abs(noisy["budget"] - clean) <= 1e6


@pytest.mark.parametrize("steps,score,match", [
    ([1.0], [0.5], "same length >= 2"),
    ([1.0, 2.0], [0.5], "same length >= 2"),
    ([2.0, 1.0], [0.5, 0.6], "steps must increase"),
])
def test_bad_curves_are_named(steps, score, match):
    with pytest.raises(ValueError, match=match):
        C.calibrate(np.array(steps), np.array(score))


def test_a_late_dip_does_not_lower_the_plateau():
    steps = np.arange(1, 101) * 1e5
    score = np.minimum(steps / 5e6, 1.0)
    score[-3:] = 0.5  # three bad evaluations at the end
    cal = C.calibrate(steps, score, window=1.0)
    assert cal["plateau"] == pytest.approx(1.0)
    assert cal["budget"] == pytest.approx(4.5e6)
