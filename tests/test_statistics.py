"""report.statistics: the estimators of Agarwal et al. (2021) against hand computations and
independent routes (a hand-rolled stratified bootstrap, exact enumeration of resamples and of
rank assignments)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from report import statistics as S


# ------------------------------------------------------------------ point estimates by hand
def test_iqm_by_hand():
    # 8 runs: trim_mean cuts 2 from each end -> mean(3, 4, 5, 6)
    assert S.iqm(np.arange(1, 9)) == pytest.approx(4.5)
    # 5 runs: int(1.25) = 1 cut from each end -> mean(2, 3, 4); the outlier 100 is gone
    assert S.iqm([1, 2, 3, 4, 100]) == pytest.approx(3.0)
    # pooled over tasks: [1, 2] and [3, 4, 5, 6, 7, 8] are the 8 runs above
    assert S.iqm([np.array([1.0, 2.0]), np.array([3.0, 4, 5, 6, 7, 8])]) == pytest.approx(4.5)
    # rliable's (runs, tasks) layout
    assert S.iqm(np.arange(1, 9, dtype=float).reshape(4, 2)) == pytest.approx(4.5)


def test_mean_pools_runs():
    assert S.mean([np.array([0.0, 1.0]), np.array([2.0])]) == pytest.approx(1.0)


def test_probability_of_improvement_by_hand():
    # x = 1 loses to every 2 (0), x = 2 ties (1/2 each), x = 3 wins (1 each): (0 + 1.5 + 3) / 9
    assert S.probability_of_improvement([1, 2, 3], [2, 2, 2]) == pytest.approx(0.5)
    assert S.probability_of_improvement([3, 4, 5], [0, 1, 2]) == pytest.approx(1.0)
    # two tasks averaged: 1 and 0.5
    assert S.probability_of_improvement(
        [np.array([3.0, 4, 5]), np.array([1.0, 2, 3])],
        [np.array([0.0, 1, 2]), np.array([2.0, 2, 2])]) == pytest.approx(0.75)
    # P(X > Y) + P(Y > X) = 1 (ties split)
    rng = np.random.default_rng(0)
    x, y = rng.integers(0, 4, 7).astype(float), rng.integers(0, 4, 5).astype(float)
    assert (S.probability_of_improvement(x, y) + S.probability_of_improvement(y, x)
            == pytest.approx(1.0))


def test_performance_profile_by_hand():
    f = S.performance_profile([np.array([0.1, 0.5, 0.9]), np.array([1.0, 2.0])],
                              [0.0, 0.5, 1.0])
    # task 1: 3/3, 1/3, 0/3; task 2: 2/2, 2/2, 1/2
    np.testing.assert_allclose(f, [1.0, (1 / 3 + 1) / 2, 0.25])


# ------------------------------------------------------------------ the bootstrap
def _hand_bootstrap(tasks, stat, n, rng):
    """Stratified bootstrap by hand: resample each task's runs on their own (n resamples at
    once), pool them, apply ``stat`` row-wise; the 2.5 % and 97.5 % quantiles."""
    pooled = np.concatenate([t[rng.integers(0, t.size, (n, t.size))] for t in tasks], axis=1)
    return np.quantile(stat(pooled), [0.025, 0.975])


def _rowwise_mean(a):
    return a.mean(axis=1)


def _rowwise_iqm(a):
    # by hand, not scipy's trim_mean: sort, drop floor(N/4) from each end, average
    g = a.shape[1] // 4
    return np.sort(a, axis=1)[:, g:a.shape[1] - g].mean(axis=1)


def test_interval_matches_a_hand_rolled_stratified_bootstrap():
    rng = np.random.default_rng(1)
    tasks = [rng.normal(0.8, 0.1, 10), rng.normal(0.3, 0.2, 10)]
    for name, fn in (("mean", _rowwise_mean), ("iqm", _rowwise_iqm)):
        ci = S.interval_estimate(name, tasks, n_resamples=20_000, seed=0)
        lo, hi = _hand_bootstrap(tasks, fn, 20_000, np.random.default_rng(2))
        assert ci.estimate == pytest.approx(fn(np.concatenate(tasks)[None, :])[0])
        # two Monte Carlo routes with 20,000 resamples each: quantiles agree to ~1e-2
        assert ci.low == pytest.approx(lo, abs=0.01)
        assert ci.high == pytest.approx(hi, abs=0.01)


def test_interval_of_the_mean_against_exact_enumeration():
    # every one of the 4**4 = 256 resamples of 4 runs is equally likely: the exact bootstrap
    # distribution of the mean; the Monte Carlo percentiles fall between its 2 % and 3 %
    # (97 % and 98 %) quantiles
    x = np.array([0.0, 1.0, 2.0, 10.0])
    means = np.sort([np.mean(c) for c in itertools.product(x, repeat=4)])
    ci = S.interval_estimate("mean", x, n_resamples=50_000, seed=0)
    assert np.quantile(means, 0.02) <= ci.low <= np.quantile(means, 0.03)
    assert np.quantile(means, 0.97) <= ci.high <= np.quantile(means, 0.98)


def test_bootstrap_is_stratified():
    # each task constant: every stratified resample has the same mean, so the interval is a
    # point; a pooled bootstrap (runs drawn across tasks) would spread from 0 to 1
    ci = S.interval_estimate("mean", [np.zeros(3), np.ones(3)])
    assert ci.low == ci.high == pytest.approx(0.5)


def test_a_single_run_is_held_fixed():
    # one run resamples to itself: the interval of the difference is that of the other mean
    x = np.array([0.2, 0.4, 0.9])
    one = S.interval_estimate("mean_difference", x, [0.5], seed=0)
    alone = S.interval_estimate("mean", x, seed=0)
    assert one.estimate == pytest.approx(x.mean() - 0.5)
    assert one.low == pytest.approx(alone.low - 0.5) and one.high == pytest.approx(alone.high - 0.5)
    assert S.interval_estimate("mean", [0.7]).low == 0.7


def test_p_improvement_interval_contains_the_estimate_and_stays_in_0_1():
    rng = np.random.default_rng(3)
    x, y = rng.normal(0.1, 1, 6), rng.normal(0, 1, 6)
    ci = S.interval_estimate("p_improvement", x, y, seed=0)
    assert 0 <= ci.low <= ci.estimate <= ci.high <= 1
    assert ci.estimate == pytest.approx(S.probability_of_improvement(x, y))
    assert ci.n_runs == (6, 6)


def test_mean_difference_interval_matches_a_hand_rolled_bootstrap():
    rng = np.random.default_rng(4)
    x, y = rng.normal(1.0, 0.3, 8), rng.normal(0.5, 0.2, 6)
    ci = S.interval_estimate("mean_difference", x, y, n_resamples=20_000, seed=0)
    assert ci.estimate == pytest.approx(x.mean() - y.mean())
    r = np.random.default_rng(5)
    d = (x[r.integers(0, 8, (20_000, 8))].mean(1) - y[r.integers(0, 6, (20_000, 6))].mean(1))
    lo, hi = np.quantile(d, [0.025, 0.975])
    assert ci.low == pytest.approx(lo, abs=0.01) and ci.high == pytest.approx(hi, abs=0.01)


# ------------------------------------------------------------------ tests and verdicts
def _exact_mw_p(x, y):
    """Two-sided exact Mann-Whitney p by enumerating every assignment of the pooled values
    to x (no ties): the fraction with |U - nk/2| >= the observed one."""
    pooled = np.concatenate([x, y])
    n, k = len(x), len(y)

    def u(xs, ys):
        return sum(a > b for a in xs for b in ys)

    u0 = abs(u(x, y) - n * k / 2)
    hits = total = 0
    for idx in itertools.combinations(range(n + k), n):
        rest = [i for i in range(n + k) if i not in idx]
        hits += abs(u(pooled[list(idx)], pooled[rest]) - n * k / 2) >= u0 - 1e-12
        total += 1
    return hits / total


@pytest.mark.parametrize("x, y", [([3, 4, 5], [0, 1, 2]), ([0.3, 2.0, 1.1, 5.0], [0.1, 0.7, 4.0]),
                                  ([1, 6, 7, 8, 9], [2, 3, 4, 5, 10])])
def test_mannwhitney_p_is_the_exact_enumeration(x, y):
    x, y = np.asarray(x, float), np.asarray(y, float)
    assert S.mannwhitney_p(x, y) == pytest.approx(_exact_mw_p(x, y))


def test_three_seeds_never_decide_five_can():
    # complete separation: the bootstrap interval of P(X > Y) is [1, 1] at any size, but the
    # exact test's smallest two-sided p-value at 3 vs 3 is 2 / 20 = 0.1
    three = S.compare([3, 4, 5], [0, 1, 2])
    assert three["p_improvement"]["low"] == 1.0
    assert three["mannwhitney_p"][0] == pytest.approx(0.1)
    assert three["verdict"] == "undecided"
    five = S.compare([5, 6, 7, 8, 9], [0, 1, 2, 3, 4])
    assert five["mannwhitney_p"][0] == pytest.approx(2 / 252)
    assert five["verdict"] == "x"
    assert S.compare([0, 1, 2, 3, 4], [5, 6, 7, 8, 9])["verdict"] == "y"


def test_compare_over_tasks():
    out = S.compare({"a": [5, 6, 7, 8, 9], "b": [1, 2, 3, 4, 5.5]},
                    {"a": [0, 1, 2, 3, 4], "b": [1.5, 2.5, 3.5, 4.5, 5]})
    # task a: 25 of 25 pairs won; task b: 0 + 1 + 2 + 3 + 5 = 11 of 25
    assert out["p_improvement"]["estimate"] == pytest.approx((1.0 + 11 / 25) / 2)
    assert out["verdict"] == "undecided"  # task b decides nothing
    with pytest.raises(ValueError, match="same task keys"):
        S.compare({"a": [1.0]}, {"b": [1.0]})


@pytest.mark.parametrize("bad, match", [
    ([1.0, np.nan], r"^scores: task 0 contains NaN"),
    ([np.array([1.0]), np.array([])], r"^scores: task 1 must be a non-empty"),
    ([], r"^scores: no tasks"),
])
def test_bad_scores_name_the_argument(bad, match):
    with pytest.raises(ValueError, match=match):
        S.iqm(bad)


def test_bad_statistic_and_confidence():
    with pytest.raises(ValueError, match=r"^statistic must be"):
        S.interval_estimate("median", [1.0, 2.0])
    with pytest.raises(ValueError, match=r"^confidence must be in \(0, 1\)"):
        S.interval_estimate("mean", [1.0, 2.0], confidence=95)
    with pytest.raises(ValueError, match=r"^statistic .mean_difference. needs other"):
        S.interval_estimate("mean_difference", [1.0, 2.0])
    with pytest.raises(ValueError, match=r"^statistic .p_improvement. needs other"):
        S.interval_estimate("p_improvement", [1.0, 2.0])


# ------------------------------------------------------------------ one cell against a threshold
def test_sign_test_p_by_hand():
    # 5 runs all above: P(Bin(5, 1/2) >= 5) = 1/32; 4 of 5: (5 + 1) / 32
    assert S.sign_test_p([0.9, 0.95, 1.0, 0.81, 0.99], 0.8, "greater") == pytest.approx(1 / 32)
    assert S.sign_test_p([0.9, 0.95, 1.0, 0.7, 0.99], 0.8, "greater") == pytest.approx(6 / 32)
    # the other side of the same runs: P(Bin(5, 1/2) >= 1) = 31 / 32
    assert S.sign_test_p([0.9, 0.95, 1.0, 0.7, 0.99], 0.8, "less") == pytest.approx(31 / 32)
    # a run at the threshold is dropped: 3 of 3 left -> 1/8
    assert S.sign_test_p([0.8, 0.9, 0.95, 1.0], 0.8, "greater") == pytest.approx(1 / 8)
    assert S.sign_test_p([0.8, 0.8], 0.8, "less") == 1.0
    with pytest.raises(ValueError, match="alternative must be 'greater' or 'less'"):
        S.sign_test_p([1.0], 0.5, "two-sided")


def test_sign_test_p_against_enumeration():
    """The p-value is the share of the 2**n sign patterns with at least as many runs above."""
    x = np.array([0.3, 0.9, 0.7, 0.95, 0.6, 0.99])
    k = int(np.sum(x > 0.5))
    patterns = list(itertools.product([0, 1], repeat=x.size))
    want = sum(sum(p) >= k for p in patterns) / len(patterns)
    assert S.sign_test_p(x, 0.5, "greater") == pytest.approx(want)


def test_against_needs_five_runs_on_one_side():
    three = [0.95, 0.97, 0.99]
    assert S.against(three, 0.75)["verdict"] == "undecided"  # p = 1/8 however far above
    five = [0.90, 0.95, 0.97, 0.99, 1.0]
    assert S.against(five, 0.75)["verdict"] == "above"
    assert S.against([0.1, 0.05, 0.0, 0.2, 0.12], 0.75)["verdict"] == "below"
    # 9 of 10 above (sign test p = 11/1024) but one run far below pulls the mean under: undecided
    mixed = [0.8, 0.81, 0.82, 0.83, 0.84, 0.85, 0.86, 0.87, 0.88, -5.0]
    assert S.sign_test_p(mixed, 0.75, "greater") == pytest.approx(11 / 1024)
    assert S.against(mixed, 0.75)["verdict"] == "undecided"
    r = S.against(five, 0.75)
    assert r["mean"]["estimate"] == pytest.approx(np.mean(five))
    assert r["p_above"] == pytest.approx(1 / 32) and r["p_below"] == pytest.approx(1.0)


def test_paired_difference_by_hand():
    """Five seeds, y above x in every one: the differences' mean is their average, the sign
    test's p is 1/32 (all 5 on one side) and the verdict 'above'; each arm's mean is its own."""
    pairs = [(0.1, 0.5), (0.2, 0.3), (0.0, 0.6), (0.3, 0.4), (0.1, 0.9)]
    got = S.paired_difference(pairs)
    assert got["n"] == 5
    assert got["x"]["estimate"] == pytest.approx(0.14)
    assert got["y"]["estimate"] == pytest.approx(0.54)
    d = got["difference"]
    assert d["mean"]["estimate"] == pytest.approx(0.4)
    assert d["p_above"] == pytest.approx(1 / 32) and d["p_below"] == pytest.approx(1.0)
    assert d["verdict"] == "above"
    assert S.paired_difference(pairs[:3])["difference"]["verdict"] == "undecided"  # 1/8 > 5 %


def test_seeds_to_decide_against_noethers_formula():
    """Two normal cells a standard deviation apart, P(X > Y) = Φ(1/√2) = 0.760: Noether's
    (1987) sample size for the Mann–Whitney test, m = (z_{0.975} + z_{0.8})² / (6 (p − 1/2)²)
    = 19.3 per learner, against the resampling estimate from 2000 draws of each (a simulation
    from the normal itself puts the 0.8 crossing at 18-19; tolerance ±4 for the approximation
    and the 1000 resamples' noise)."""
    from scipy.stats import norm

    rng = np.random.default_rng(1)
    x, y = rng.normal(1.0, 1.0, 2000), rng.normal(0.0, 1.0, 2000)
    p = norm.cdf(1 / np.sqrt(2))
    noether = (norm.ppf(0.975) + norm.ppf(0.8)) ** 2 / (6 * (p - 0.5) ** 2)
    got = S.seeds_to_decide(x, y, ladder=range(8, 40))
    assert abs(got - noether) <= 4
    # the other way round the runs lean the other way: the same size
    assert abs(S.seeds_to_decide(y, x, ladder=range(8, 40)) - noether) <= 4


def test_seeds_to_decide_one_sample_against_the_binomial():
    """70 % of runs above the threshold: the exact power of the one-sided 5 % sign test at m
    runs is P(Bin(m, 0.7) ≥ c_m), c_m the smallest count with P(Bin(m, 1/2) ≥ c_m) < 0.05;
    the smallest m with power ≥ 0.8, computed here from scipy's binomial, against the
    resampling estimate (the power saw-tooths in m, so ±5)."""
    from scipy import stats

    def exact_power(m):
        c = next(k for k in range(m + 2) if k > m or stats.binom.sf(k - 1, m, 0.5) < 0.05)
        return stats.binom.sf(c - 1, m, 0.7)

    exact = next(m for m in range(5, 100) if exact_power(m) >= 0.8)
    # the runs below lie just under the threshold, so the mean's interval (mean 0.852, s 0.073)
    # clears it long before the signs do: the sign test alone sets the size
    runs = np.r_[np.full(70, 0.9), np.full(30, 0.74)]
    got = S.seeds_to_decide(runs, threshold=0.75, ladder=range(5, 100))
    assert abs(got - exact) <= 5
    # the same runs read as 'below' a threshold above them all: 5 runs decide (p = 1/32)
    assert S.seeds_to_decide(runs, threshold=2.0) == 5


def test_seeds_to_decide_one_sample_waits_for_the_mean():
    """Runs far below the threshold hold the mean back: 70 % at 0.9 and 30 % at 0.5 (mean 0.78,
    s = 0.183) have the signs decided at ~37 runs, but the mean's interval 0.78 ± 1.96 s/√m
    clears 0.75 only for m > (1.96 · 0.183 / 0.03)² = 143: not within 100."""
    runs = np.r_[np.full(70, 0.9), np.full(30, 0.5)]
    assert S.seeds_to_decide(runs, threshold=0.75) is None
    # and at 0.6 instead of 0.5 (mean 0.81, s 0.137): m > (1.96 · 0.137 / 0.06)² = 20.1, so the
    # signs (~37) decide again
    runs = np.r_[np.full(70, 0.9), np.full(30, 0.6)]
    assert 30 <= S.seeds_to_decide(runs, threshold=0.75, ladder=range(5, 100)) <= 45


def test_seeds_to_decide_edges():
    separated = S.seeds_to_decide([1.0, 1.1, 1.2], [0.0, 0.1, 0.2])
    assert separated == S.SEED_LADDER[0]  # every resample separated: 5 against 5 rejects
    assert S.seeds_to_decide([0.1, 0.2, 0.3], [0.3, 0.2, 0.1]) is None  # lean neither way
    assert S.seeds_to_decide([0.8, 0.7], threshold=0.75) is None
    # a small shift among wide spreads: not within 100 seeds
    rng = np.random.default_rng(0)
    assert S.seeds_to_decide(rng.normal(0.05, 1, 500), rng.normal(0, 1, 500)) is None
    with pytest.raises(ValueError, match="either y"):
        S.seeds_to_decide([1.0], [0.0], threshold=0.5)
    with pytest.raises(ValueError, match="power"):
        S.seeds_to_decide([1.0], [0.0], power=1.0)
