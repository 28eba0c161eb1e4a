"""Write ``docs/results/statistics.md``: how the results pages decide "separated" or
"undecided", and how often each rule is wrong, from ``studies/decision_rules/decision_rules.json``
(``python -m studies.decision_rules``).

Run: ``python -m report.decision_rules`` (``--check``: write nothing, exit 1 if out of date).
"""

from __future__ import annotations

from pathlib import Path

from report._page import page_main

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "studies" / "decision_rules" / "decision_rules.json"
PAGE = ROOT / "docs" / "results" / "statistics.md"

RULES = {
    "screen": "means further apart than both seed std's (ddof 0): the pages' rule until now",
    "welch": "Welch's t-test, two-sided, 5 %",
    "bootstrap_poi": "95 % stratified-bootstrap interval of P(X > Y) excludes 1/2 "
                     "(Agarwal et al. 2021)",
    "mannwhitney": "Mann–Whitney U test, two-sided, 5 % (exact without ties)",
    "verdict": "both of the last two (`report.statistics.compare`): the rule of the pages made "
               "from now on (policy_step.md); the other pages of `python -m report` still show the screen",
}


def build_page(data: dict) -> str:
    """The page's Markdown from the study's JSON."""
    rows = data["rows"]
    lines = [
        "# Deciding between learners over a few seeds",
        "",
        "[← results](index.md)",
        "",
        "A comparison of two learners on one task is two small samples of normalised scores, one "
        "per seed. `report.statistics` gives, per cell, the mean and the interquartile mean "
        "(IQM) with 95 % stratified percentile-bootstrap intervals, and per comparison the "
        "probability of improvement P(X > Y) (the Mann–Whitney statistic over all pairs of "
        "runs, averaged over tasks) with its interval, following Agarwal et al. (2021, "
        "\"Deep RL at the edge of the statistical precipice\"); performance profiles are there "
        "for the comparisons over tasks. The reference implementation `rliable` 1.2.0 pins "
        "`arch < 8`, which does not import beside pandas 3, so these are built on "
        "`scipy.stats` and tested against hand computations, a hand-rolled bootstrap and exact "
        "enumeration (`tests/test_statistics.py`).",
        "",
        "**How often each rule calls a difference** (`studies/decision_rules.py`: both cells "
        f"drawn {data['trials']} times from N(shift, 1) and N(0, 1); at shift 0 the rate is the "
        "rule's false-call rate, at shift > 0 its power; ± one Monte Carlo standard error):",
        "",
        "| seeds per cell | shift (in std) | " + " | ".join(RULES) + " | screen, closed form |",
        "|---|---|" + "---|" * (len(RULES) + 1),
    ]
    for r in rows:
        cells = [f"{r['rates'][k]['rate']:.3f} ± {r['rates'][k]['se']:.3f}" for k in RULES]
        lines.append(f"| {r['n_seeds']} | {r['shift']:g} | " + " | ".join(cells)
                     + f" | {r['screen_exact']:.3f} |")
    by = {(r["n_seeds"], r["shift"]): r["rates"] for r in rows}
    exact3 = next(r["screen_exact"] for r in rows if (r["n_seeds"], r["shift"]) == (3, 0.0))
    s3, b3 = by[(3, 0.0)]["screen"]["rate"], by[(3, 0.0)]["bootstrap_poi"]["rate"]
    b5 = by[(5, 0.0)]["bootstrap_poi"]["rate"]
    lines += [
        "",
        "| rule | meaning |", "|---|---|",
        *[f"| {k} | {v} |" for k, v in RULES.items()],
        "",
        "**Reading.** The old screen calls two cells of one distribution \"separated\" "
        f"{s3:.0%} of the time at 3 seeds (closed form {exact3:.3f}). The bootstrap interval of "
        f"P(X > Y) alone is not much better at few seeds ({b3:.0%} at 3, {b5:.0%} at 5): with "
        "3 runs a cell has only 10 distinct resamples and complete separation gives the "
        "interval [1, 1]. The verdict therefore also requires the exact Mann–Whitney test, which "
        "holds its level at every size and **cannot reject at 3 seeds against 3** (its smallest "
        "two-sided p-value is 2/20 = 0.1): on these pages, a 3-seed comparison is never more "
        "than \"undecided\", whatever its means; at 5 seeds against 5 at most 2 of the 25 "
        "pairs of runs may be out of order (U >= 23, p = 0.032), and 10 seeds are what a "
        "shift of one standard deviation needs to be found about half the time.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> None:
    page_main("python -m report.decision_rules", __doc__, SOURCE, PAGE, build_page, argv=argv)


if __name__ == "__main__":
    main()
