"""How often does each rule for "these two cells differ" fire when they do not?

A results page that compares learners over a few seeds needs a rule that says "separated" or
"undecided". This study draws both cells of a comparison from one normal distribution (no
difference) and from two distributions a shift apart, many times, and counts how often each
rule calls a difference:

* ``screen``: the means are further apart than both cells' standard deviations (ddof 0), the
  rule the results page used before;
* ``welch``: Welch's t-test, two-sided, at 5 %;
* ``bootstrap_poi``: the 95 % stratified percentile-bootstrap interval of P(X > Y) excludes
  1/2 (Agarwal et al. 2021, :func:`report.statistics.interval_estimate`);
* ``mannwhitney``: the two-sided Mann–Whitney U test at 5 % (exact without ties);
* ``verdict``: :func:`report.statistics.compare`, which requires both of the last two.

Run (about a minute on one core)::

    python -m studies.decision_rules

writes ``studies/decision_rules/decision_rules.json``: per number of seeds and shift (in units
of the common standard deviation), the fraction of trials in which each rule fired, with its
Monte Carlo standard error, and the screen's rate in closed form
(:func:`screen_rate_exact`).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
from scipy import integrate, stats

from report import statistics as S

RESULTS = Path(__file__).resolve().parent / "decision_rules"


def rules(x: np.ndarray, y: np.ndarray, seed: int = 0) -> dict[str, bool]:
    """Which rules call x and y different (module docstring)."""
    cmp = S.compare(x, y, seed=seed)
    ci = cmp["p_improvement"]
    return {
        "screen": bool(abs(x.mean() - y.mean()) > max(x.std(), y.std())),
        "welch": bool(stats.ttest_ind(x, y, equal_var=False).pvalue < 0.05),
        "bootstrap_poi": bool(ci["low"] > 0.5 or ci["high"] < 0.5),
        "mannwhitney": bool(cmp["mannwhitney_p"][0] < 0.05),
        "verdict": cmp["verdict"] != "undecided",
    }


def screen_rate_exact(n_seeds: int, shift: float) -> float:
    r"""The ``screen`` rule's call rate in closed form, an independent route to its Monte Carlo
    rate: with cells :math:`N(\Delta, 1)` and :math:`N(0, 1)` of n runs each, the mean difference
    :math:`D \sim N(\Delta, 2/n)` is independent of the standard deviations (ddof 0), each
    with :math:`n s^2 \sim \chi^2_{n-1}`, so with :math:`M = \max(s_1, s_2)`,
    :math:`F_M = F_s^2` and

    .. math:: P(|D| > M) = \int_0^\infty 2 F_s(m) f_s(m)\, P(|D| > m)\, dm .
    """
    n = n_seeds
    sd = np.sqrt(2.0 / n)

    def integrand(m: float) -> float:
        f_s = stats.chi2.pdf(n * m * m, n - 1) * 2 * n * m  # density of s at m
        big_d = stats.norm.sf((m - shift) / sd) + stats.norm.cdf((-m - shift) / sd)
        return 2.0 * stats.chi2.cdf(n * m * m, n - 1) * f_s * big_d

    return float(integrate.quad(integrand, 0.0, np.inf)[0])


def call_rates(n_seeds: int, shift: float, trials: int, seed: int) -> dict:
    """Fraction of ``trials`` in which each rule fires, cells N(0, 1) and N(shift, 1) with
    ``n_seeds`` runs each; standard errors sqrt(p (1 - p) / trials)."""
    rng = np.random.default_rng(seed)
    counts: dict[str, int] = {}
    for t in range(trials):
        x, y = rng.normal(shift, 1.0, n_seeds), rng.normal(0.0, 1.0, n_seeds)
        for k, v in rules(x, y, seed=t).items():
            counts[k] = counts.get(k, 0) + int(v)
    return {k: {"rate": c / trials, "se": float(np.sqrt(c / trials * (1 - c / trials) / trials))}
            for k, c in counts.items()}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m studies.decision_rules", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trials", type=int, default=2000)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    rows = []
    for n in (3, 5, 10):
        for shift in (0.0, 1.0, 2.0):
            rows.append({"n_seeds": n, "shift": shift,
                         "rates": call_rates(n, shift, a.trials, a.seed + 1000 * n),
                         "screen_exact": screen_rate_exact(n, shift)})
            print(rows[-1])
    RESULTS.mkdir(exist_ok=True)
    out = RESULTS / "decision_rules.json"
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"trials": a.trials, "seed": a.seed, "rows": rows}, indent=1)
                   + "\n")
    os.replace(tmp, out)
    print(out)


if __name__ == "__main__":
    main()
