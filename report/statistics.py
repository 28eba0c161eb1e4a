r"""Interval estimates for comparing learners over a few seeds (Agarwal et al. 2021).

"Deep RL at the edge of the statistical precipice" (NeurIPS 2021) replaces point estimates over
a handful of runs by interval estimates of robust aggregates. Its reference implementation,
``rliable`` 1.2.0, pins ``arch < 8``, and arch 7.2 does not import beside pandas 3, so the same
estimators are built here on :mod:`scipy.stats` (``trim_mean``, ``mannwhitneyu``,
``bootstrap``). Scores are normalised scores, one array of runs (seeds) per task.

Estimators (``scores[m]``: the runs of task m, :math:`n_m` of them; M tasks):

* **IQM**, the interquartile mean: the mean of the middle 50 % of all runs pooled over tasks,
  ``scipy.stats.trim_mean(x, 0.25)`` (rliable's ``aggregate_iqm``). For one task it is the
  IQM of its seeds.
* **Mean** of all runs pooled (each task weighted by its number of runs; with equal run counts
  the mean of the per-task means).
* **Probability of improvement** :math:`P(X > Y) = \frac1M\sum_m \frac{1}{n_m k_m}
  \sum_{i,j}\big[\mathbb 1(x_{mi} > y_{mj}) + \tfrac12\mathbb 1(x_{mi} = y_{mj})\big]`, the
  Mann–Whitney U statistic over :math:`n_m k_m` per task, averaged over tasks.
* **Performance profile** :math:`\hat F(\tau) = \frac1M\sum_m \frac{1}{n_m}\sum_i
  \mathbb 1(x_{mi} > \tau)`, the fraction of runs above each threshold, averaged over tasks.

Confidence intervals are **stratified percentile bootstraps** (rliable's default): each task's
runs are resampled with replacement, independently of the other tasks and of the other
learner's runs (``scipy.stats.bootstrap`` with one sample per task and per learner, unpaired),
the statistic recomputed, and the :math:`\alpha/2, 1-\alpha/2` quantiles taken. With 3 seeds a
task has only 10 distinct resamples; the interval is then wide and its coverage below nominal,
so a comparison whose interval excludes "no difference" at 3 seeds is strong evidence and one
that does not is *undecided*, not "equal".

**Seeds to decide** (:func:`seeds_to_decide`) is a planning figure for an undecided cell: the
fewest seeds per learner at which the rule decides with probability 0.8 (for two cells its exact
Mann–Whitney test; for one cell the sign test and the mean's interval), when the committed runs
are taken as the truth (resampled with replacement, the bootstrap estimate of a test's power).
It assumes the observed difference is the true one, which at few seeds it need not be.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = [
    "Interval",
    "against",
    "cell_summary",
    "compare",
    "interval_estimate",
    "iqm",
    "mannwhitney_p",
    "mean",
    "performance_profile",
    "probability_of_improvement",
    "seeds_to_decide",
    "sign_test_p",
]

Scores = Sequence[np.ndarray] | np.ndarray


@dataclass(frozen=True)
class Interval:
    """A point estimate with its stratified-bootstrap confidence interval.

    Attributes
    ----------
    estimate : the statistic on the observed runs.
    low, high : bounds of the ``confidence`` percentile-bootstrap interval.
    confidence : nominal coverage, e.g. 0.95.
    n_runs : number of runs per task (of the first learner, then the second, if two).
    """

    estimate: float
    low: float
    high: float
    confidence: float
    n_runs: tuple[int, ...]

    def excludes(self, value: float) -> bool:
        """Whether ``value`` lies outside ``[low, high]``."""
        return bool(value < self.low or value > self.high)

    def as_dict(self) -> dict:
        """JSON-ready ``{estimate, low, high, confidence, n_runs}``."""
        return {"estimate": self.estimate, "low": self.low, "high": self.high,
                "confidence": self.confidence, "n_runs": list(self.n_runs)}


def _tasks(scores: Scores, name: str) -> list[np.ndarray]:
    """``scores`` as a list of 1-d float arrays, one per task (a 1-d array or a list of numbers
    is one task; a 2-d array is rliable's (runs, tasks) layout)."""
    if not isinstance(scores, np.ndarray) and len(scores) == 0:
        raise ValueError(f"{name}: no tasks")
    if not isinstance(scores, np.ndarray) and all(np.ndim(x) == 0 for x in scores):
        scores = np.asarray(scores, dtype=float)
    if isinstance(scores, np.ndarray) and scores.ndim == 1:
        scores = [scores]
    elif isinstance(scores, np.ndarray) and scores.ndim == 2:
        # rliable's layout: (runs, tasks)
        scores = [scores[:, m] for m in range(scores.shape[1])]
    out = []
    for m, x in enumerate(scores):
        x = np.asarray(x, dtype=float)
        if x.ndim != 1 or x.size == 0:
            raise ValueError(f"{name}: task {m} must be a non-empty 1-d array of runs, got "
                             f"shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name}: task {m} contains NaN or inf")
        out.append(x)
    if not out:
        raise ValueError(f"{name}: no tasks")
    return out


# The statistics on per-task arrays whose last axis holds the runs (leading axes: bootstrap
# resamples), so that scipy.stats.bootstrap can evaluate all resamples at once (it passes
# axis=-1, the only axis they support).
def _iqm(*tasks: np.ndarray, axis: int = -1) -> np.ndarray:
    return stats.trim_mean(np.concatenate(tasks, axis=-1), 0.25, axis=-1)


def _mean(*tasks: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(np.concatenate(tasks, axis=-1), axis=-1)


def _poi(xs: Sequence[np.ndarray], ys: Sequence[np.ndarray]) -> np.ndarray:
    # per task: (#{x > y} + #{x = y} / 2) / (n k), the Mann-Whitney U statistic over n k
    vals = [((x[..., :, None] > y[..., None, :]) + 0.5 * (x[..., :, None] == y[..., None, :])
             ).mean(axis=(-2, -1)) for x, y in zip(xs, ys, strict=True)]
    return np.mean(vals, axis=0)


def iqm(scores: Scores) -> float:
    r"""Interquartile mean of all runs pooled over tasks: ``trim_mean(x, 0.25)``.

    .. math:: \mathrm{IQM}(x) = \frac{1}{N - 2g}\sum_{i = g + 1}^{N - g} x_{(i)},
        \qquad g = \lfloor N/4 \rfloor

    (``scipy.stats.trim_mean`` cuts ``int(0.25 * N)`` runs from each end.)
    """
    return float(_iqm(*_tasks(scores, "scores")))


def mean(scores: Scores) -> float:
    """Mean of all runs pooled over tasks."""
    return float(_mean(*_tasks(scores, "scores")))


def _two(x: Scores, y: Scores) -> tuple[list[np.ndarray], list[np.ndarray]]:
    xs, ys = _tasks(x, "x"), _tasks(y, "y")
    if len(xs) != len(ys):
        raise ValueError(f"x and y must have the same number of tasks, got {len(xs)} and "
                         f"{len(ys)}")
    return xs, ys


def probability_of_improvement(x: Scores, y: Scores) -> float:
    r""":math:`P(X > Y)`: per task the Mann–Whitney :math:`U_{xy}/(n k)` (ties count 1/2),
    averaged over tasks (module docstring). ``x`` and ``y`` have the same tasks in the same
    order; run counts may differ."""
    return float(_poi(*_two(x, y)))


def performance_profile(scores: Scores, taus: Sequence[float]) -> np.ndarray:
    r""":math:`\hat F(\tau)`, the fraction of runs with score :math:`> \tau`, averaged over
    tasks; shape ``(len(taus),)``."""
    xs = _tasks(scores, "scores")
    t = np.asarray(taus, dtype=float)
    return np.mean([(x[:, None] > t[None, :]).mean(axis=0) for x in xs], axis=0)


def _bootstrap(stat: Callable[..., np.ndarray], flat: list[np.ndarray], confidence: float,
               n_resamples: int, seed: int) -> tuple[float, float]:
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if all(np.ptp(x) == 0 for x in flat):  # every resample equals the observed runs
        v = float(stat(*flat))
        return v, v
    # a sample of one run (or of equal runs) resamples to itself: held fixed, since
    # scipy.stats.bootstrap needs two or more observations in each sample it resamples
    free = [k for k, x in enumerate(flat) if np.ptp(x) > 0]

    def stat_free(*arrays, axis=-1):
        full = list(flat)
        shape = arrays[0].shape[:-1]
        for k in range(len(flat)):
            if k not in free:
                full[k] = np.broadcast_to(flat[k], (*shape, flat[k].size))
        for k, arr in zip(free, arrays, strict=True):
            full[k] = arr
        return stat(*full)

    res = stats.bootstrap([flat[k] for k in free], stat_free, n_resamples=n_resamples,
                          vectorized=True, axis=-1, paired=False, confidence_level=confidence,
                          method="percentile", rng=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def interval_estimate(statistic: str, scores: Scores, other: Scores | None = None, *,
                      confidence: float = 0.95, n_resamples: int = 20_000,
                      seed: int = 0) -> Interval:
    """``statistic`` ('iqm', 'mean'; 'p_improvement' or 'mean_difference', mean of ``scores``
    minus mean of ``other``, of ``scores`` over ``other``) with its
    stratified percentile-bootstrap interval: each task's runs (of each learner) resampled with
    replacement on their own (module docstring); ``seed`` fixes the resamples."""
    if statistic in ("iqm", "mean"):
        if other is not None:
            raise ValueError(f"statistic {statistic!r} takes one set of scores")
        flat = _tasks(scores, "scores")
        stat = _iqm if statistic == "iqm" else _mean
    elif statistic in ("p_improvement", "mean_difference"):
        if other is None:
            raise ValueError(f"statistic {statistic!r} needs other (the runs of Y)")
        xs, ys = _two(scores, other)
        flat, m = xs + ys, len(xs)

        if statistic == "p_improvement":
            def stat(*arrays, axis=-1):
                return _poi(arrays[:m], arrays[m:])
        else:
            def stat(*arrays, axis=-1):
                return _mean(*arrays[:m]) - _mean(*arrays[m:])
    else:
        raise ValueError(f"statistic must be 'iqm', 'mean', 'p_improvement' or "
                         f"'mean_difference', got {statistic!r}")
    lo, hi = _bootstrap(stat, flat, confidence, n_resamples, seed)
    return Interval(float(stat(*flat)), lo, hi, confidence, tuple(x.size for x in flat))


def cell_summary(runs: Sequence[float], confidence: float = 0.95, seed: int = 0) -> dict:
    """One cell (a task and learner): seeds, mean and IQM each with its bootstrap interval."""
    x = np.asarray(runs, dtype=float)
    return {"n": int(x.size), "runs": x.tolist(),
            "mean": interval_estimate("mean", x, confidence=confidence, seed=seed).as_dict(),
            "iqm": interval_estimate("iqm", x, confidence=confidence, seed=seed).as_dict()}


def compare(x: Mapping[str, Sequence[float]] | Sequence[float],
            y: Mapping[str, Sequence[float]] | Sequence[float],
            confidence: float = 0.95, seed: int = 0) -> dict:
    """P(X > Y) with its interval, for one task (two run lists) or several (two dicts with the
    same task keys), the exact two-sided Mann–Whitney p-value of each task, and the verdict.

    The verdict is ``"x"`` (X ahead) or ``"y"`` only when the bootstrap interval of
    P(X > Y) excludes 1/2 **and** every task's exact Mann–Whitney test rejects "same
    distribution" at level ``1 - confidence`` in that direction; otherwise ``"undecided"``.
    The bootstrap interval alone calls two samples of one distribution "different" far more
    often than 5 % at few seeds (measured in ``benchmarks/results/decision_rules.json``: about
    a fifth of the time at 3 seeds), while the exact test holds its level at any size (and at
    3 seeds against 3 it can never reject: its smallest two-sided p-value is 0.1).
    """
    if isinstance(x, Mapping):
        if not isinstance(y, Mapping) or set(x) != set(y):
            raise ValueError("x and y must be dicts with the same task keys")
        keys = sorted(x)
        xs = [np.asarray(x[k], float) for k in keys]
        ys = [np.asarray(y[k], float) for k in keys]
    else:
        xs, ys = [np.asarray(x, float)], [np.asarray(y, float)]
    ci = interval_estimate("p_improvement", xs, ys, confidence=confidence, seed=seed)
    alpha = 1.0 - confidence
    p_values = [mannwhitney_p(a, b) for a, b in zip(xs, ys, strict=True)]
    tests = all(p < alpha for p in p_values)
    verdict = ("x" if ci.low > 0.5 and tests else "y" if ci.high < 0.5 and tests
               else "undecided")
    return {"p_improvement": ci.as_dict(), "mannwhitney_p": p_values, "verdict": verdict}


def mannwhitney_p(x: Sequence[float], y: Sequence[float]) -> float:
    """Two-sided p-value of the Mann–Whitney U test of "x and y come from one distribution":
    exact (all rank assignments) without ties, else the normal approximation with tie
    correction (``scipy.stats.mannwhitneyu`` ``method='auto'``)."""
    x, y = _tasks(x, "x")[0], _tasks(y, "y")[0]
    return float(stats.mannwhitneyu(x, y, alternative="two-sided", method="auto").pvalue)


def sign_test_p(x: Sequence[float], threshold: float, alternative: str) -> float:
    r"""Exact one-sided sign test of the runs ``x`` against ``threshold``: with :math:`k` of the
    :math:`n` runs that differ from it above (``alternative="greater"``; ``"less"``: below),
    :math:`p = P(\mathrm{Bin}(n, 1/2) \ge k)` (``scipy.stats.binomtest``), the chance of so
    many on that side if the median were ``threshold``. Runs equal to it are left out; none
    left: 1."""
    if alternative not in ("greater", "less"):
        raise ValueError(f"alternative must be 'greater' or 'less', got {alternative!r}")
    x = _tasks(x, "x")[0]
    d = x[x != threshold] - threshold
    if d.size == 0:
        return 1.0
    k = int(np.sum(d > 0)) if alternative == "greater" else int(np.sum(d < 0))
    return float(stats.binomtest(k, d.size, 0.5, alternative="greater").pvalue)


def against(x: Sequence[float], threshold: float, confidence: float = 0.95,
            seed: int = 0) -> dict:
    """Whether one cell's runs lie above or below ``threshold`` (e.g. "near the expert"):
    the mean with its bootstrap interval, the exact one-sided sign tests, and the verdict.

    The verdict is ``"above"`` only when the bootstrap interval of the mean lies above
    ``threshold`` **and** the sign test "more runs above than a median at the threshold
    gives" rejects at level ``1 - confidence`` (so at least 5 runs, all above: p = 1/32);
    ``"below"`` likewise; otherwise ``"undecided"``. As in :func:`compare`, the percentile
    interval alone is too eager at few seeds, the exact test holds its level at any size.
    Each direction is a one-sided test at ``1 - confidence`` of its own claim."""
    ci = interval_estimate("mean", x, confidence=confidence, seed=seed)
    alpha = 1.0 - confidence
    p_above = sign_test_p(x, threshold, "greater")
    p_below = sign_test_p(x, threshold, "less")
    verdict = ("above" if ci.low > threshold and p_above < alpha else
               "below" if ci.high < threshold and p_below < alpha else "undecided")
    return {"threshold": threshold, "mean": ci.as_dict(), "p_above": p_above,
            "p_below": p_below, "verdict": verdict}


def paired_difference(pairs: Sequence[tuple[float, float]], confidence: float = 0.95,
                      seed: int = 0) -> dict:
    r"""Two arms run on the same seeds, ``pairs`` = :math:`(x_i, y_i)` per seed: each arm's mean
    with its bootstrap interval (``x``, ``y``: :meth:`Interval.as_dict`) and :func:`against` at 0
    of the differences :math:`d_i = y_i - x_i` (``difference``: its mean with the interval, the
    exact sign tests and the verdict ``above`` (y higher), ``below`` or ``undecided``)."""
    x = [float(a) for a, _ in pairs]
    y = [float(b) for _, b in pairs]
    return {"n": len(x),
            "x": interval_estimate("mean", x, confidence=confidence, seed=seed).as_dict(),
            "y": interval_estimate("mean", y, confidence=confidence, seed=seed).as_dict(),
            "difference": against([b - a for a, b in zip(x, y, strict=True)], 0.0,
                                  confidence=confidence, seed=seed)}


#: The seed counts per learner :func:`seeds_to_decide` tries, fewest first.
SEED_LADDER = (5, 10, 15, 20, 30, 40, 60, 80, 100)


def seeds_to_decide(x: Sequence[float], y: Sequence[float] | None = None, *,
                    threshold: float | None = None, power: float = 0.8,
                    confidence: float = 0.95, ladder: Sequence[int] = SEED_LADDER,
                    draws: int = 1000, seed: int = 0) -> int | None:
    r"""The fewest seeds :math:`m` per learner (from ``ladder``) at which the exact test of the
    rule rejects at level :math:`\alpha = 1 - \text{confidence}` in the direction the runs
    lean, in at least ``power`` of ``draws`` resamples: :math:`m` runs drawn with replacement
    from ``x`` (and :math:`m` from ``y``). Two samples (``y`` given): the two-sided
    Mann–Whitney test of :func:`compare`, with the resample's :math:`\hat P(X > Y)` on the
    runs' side of 1/2; one sample (``threshold`` given): the one-sided sign test of
    :func:`against` on the side where more runs lie, together with that rule's other half, the
    mean's interval beyond the threshold, here by its normal approximation
    :math:`\bar x \mp z_{1-\alpha/2}\, s/\sqrt m` (:math:`s` with ddof 0, the bootstrap's
    standard error of a mean), since runs far on the other side can hold the mean back after
    the signs have decided.

    This is the bootstrap estimate of the test's power with the observed runs as the truth, so
    it is a plan, not a promise: the difference measured at few seeds is itself uncertain. For
    two samples the rule's other half, the bootstrap interval of :math:`P(X > Y)`, is the
    looser one at these sizes (:func:`compare`), so it is not simulated. ``None``: no
    difference to detect (the runs lean neither way) or none of ``ladder`` reaches ``power``.
    Shapes: ``x`` (n,), ``y`` (k,)."""
    if (y is None) == (threshold is None):
        raise ValueError("give either y (two samples) or threshold (one sample), not both")
    if not 0.0 < power < 1.0:
        raise ValueError(f"power must lie in (0, 1), got {power}")
    x = _tasks(x, "x")[0]
    rng = np.random.default_rng(seed)
    alpha = 1.0 - confidence
    if y is not None:
        y = _tasks(y, "y")[0]
        lean = probability_of_improvement(x, y) - 0.5
        if lean == 0:
            return None
        for m in ladder:
            xs = rng.choice(x, size=(draws, m))
            ys = rng.choice(y, size=(draws, m))
            test = stats.mannwhitneyu(xs, ys, alternative="two-sided", method="auto", axis=1)
            u = test.statistic / (m * m)  # U of x over m m: the resample's P(X > Y)
            if np.mean((test.pvalue < alpha) & (np.sign(u - 0.5) == np.sign(lean))) >= power:
                return int(m)
        return None
    above, below = int(np.sum(x > threshold)), int(np.sum(x < threshold))
    if above == below:
        return None
    z = stats.norm.ppf(1.0 - alpha / 2)
    for m in ladder:
        xs = rng.choice(x, size=(draws, m))
        k = np.sum(xs > threshold if above > below else xs < threshold, axis=1)
        n = np.sum(xs != threshold, axis=1)
        p = np.where(n > 0, stats.binom.sf(k - 1, np.maximum(n, 1), 0.5), 1.0)
        half = z * xs.std(axis=1) / np.sqrt(m)
        beyond = (xs.mean(axis=1) - half > threshold if above > below
                  else xs.mean(axis=1) + half < threshold)
        if np.mean((p < alpha) & beyond) >= power:
            return int(m)
    return None
