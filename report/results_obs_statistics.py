"""The imitation cells run with plain observation-statistics updates beside the same seeds run
with function-preserving updates: the evidence behind Hopper's and Walker2d's default
(``obs_norm_preserve``, ``continuous.config.TASK_DEFAULTS``), read from the committed sweep
tables, seed by seed at the same budget and protocol (:func:`report.paired_rows.seed_pairs`)."""

from __future__ import annotations

from report import statistics as S
from report._format import load
from report.paired_rows import paired_cells, scores, seed_pairs
from report.paper_values import TASK_NAMES

TITLE = "Plain against function-preserving observation-statistics updates, in imitation"
LEARNERS = ("wail", "gail")

#: ``(grid with plain updates, {task: the grid of the same seeds with function-preserving
#: updates}, the plain grid's TOML)``. BC trains no TRPO, so neither grid has a BC cell.
COMPARISONS = (
    ("plain_obs_statistics.json",
     {"hopper": "hopper_ten_seeds.json", "walker": "walker_ten_seeds.json"},
     "continuous/sweeps/plain_obs_statistics.toml"),
    ("plain_obs_statistics_all_pairs.json",
     {"hopper": "one_demo_five_seeds.json", "walker": "one_demo_five_seeds.json"},
     "continuous/sweeps/plain_obs_statistics_all_pairs.toml"),
)

VERDICTS = {"x": "plain ahead", "y": "function-preserving ahead", "undecided": "undecided"}


def pairs(plain: dict | None, preserving: dict | None, task: str, algo: str
          ) -> dict[int, list[tuple[int, float, float]]]:
    """Per demonstration subsampling k, ``(seed, function-preserving score, plain score)`` of
    the seeds that ``task`` / ``algo`` ran both ways at the same budget and protocol."""
    by_k: dict[int, list] = {}
    for triple in seed_pairs(plain, preserving, task, algo):
        by_k.setdefault(int(triple[2]["demo_subsample"]), []).append(triple)
    return {k: scores(ps) for k, ps in by_k.items()}


#: the paired sign test's verdicts, in :func:`report.paired_rows.paired_cells`' words
PAIRED_WORDS = ("plain ahead", "function-preserving ahead")


def row_text(task: str, algo: str, k: int, ps: list[tuple[int, float, float]], f
             ) -> tuple[str, str, str]:
    """One table row of the paired seeds ``ps``, its verdict and the paired sign test's: the
    paired comparison of :func:`report.paired_rows.paired_cells` (seeds, both means with their
    bootstrap intervals, the mean per-seed difference with its interval, the exact sign tests
    of the differences and their verdict), then P(plain > preserving) with its interval, the
    exact Mann–Whitney p and the verdict of :func:`report.statistics.compare` (plain as X)."""
    paired_text, _, paired = paired_cells(ps, PAIRED_WORDS, f)
    if len(ps) < 2:
        cells, verdict = "— | — | too few seeds", "too few seeds"
    else:
        c = S.compare([y for _, _, y in ps], [x for _, x, _ in ps])
        verdict = VERDICTS[c["verdict"]]
        p = c["p_improvement"]
        cells = (f"{f(p['estimate'], 2)} [{f(p['low'], 2)}, {f(p['high'], 2)}] | "
                 f"{f(c['mannwhitney_p'][0])} | {verdict}")
    return (f"| {TASK_NAMES.get(task, task)} | {algo.upper()} | {k} | {paired_text} {cells} |",
            verdict, paired)


def section(f) -> list[str]:
    """Markdown lines: per grid of :data:`COMPARISONS`, task, learner and k, the plain runs
    against the function-preserving runs of the same seeds."""
    out = [f"### {TITLE}\n",
           "Each row pairs a WAIL or GAIL run with plain statistics updates (`obs_norm_preserve "
           "= false`, the default on Hopper and Walker2d since 2026-12-25) with the committed run "
           "of the same task, learner, seed, budget and demonstration subsampling on the "
           "function-preserving updates (every other setting the same). Means with 95 % "
           "bootstrap intervals; the per-seed difference plain − preserving with its interval and "
           "the exact sign tests of those differences and their verdict; "
           "P(plain > preserving) with its interval; the verdict needs both that interval and "
           "the exact Mann–Whitney test ([statistics](statistics.md)). k is the demonstration "
           "subsampling: every k-th pair of the one trajectory (k = 20 is the paper's protocol, "
           "k = 1 all 1000 pairs).\n",
           "| task | learner | k | seeds | function-preserving | plain updates | plain − "
           "preserving, per seed | sign test p, plain higher / lower | sign test verdict | "
           "P(plain > preserving) | Mann–Whitney p | verdict | files |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    missing, rows, differ = [], 0, []
    for plain_file, baselines, toml in COMPARISONS:
        plain = load(plain_file)
        if plain is None:
            missing.append(f"`{plain_file}` (run `python -m continuous.sweep {toml} "
                           "--max-workers 1`)")
            continue
        for task, base_file in baselines.items():
            base = load(base_file)
            for algo in LEARNERS:
                for k, ps in sorted(pairs(plain, base, task, algo).items(), reverse=True):
                    text, verdict, paired = row_text(task, algo, k, ps, f)
                    out.append(text + f" `{plain_file}` / `{base_file}` |")
                    rows += 1
                    if verdict != paired and verdict != "too few seeds":
                        differ.append(f"{TASK_NAMES.get(task, task)} {algo.upper()} at k = {k} "
                                      f"({verdict} by the rule, {paired} by the sign test)")
    if not rows:
        out = out[:2]
    out.append("")
    if rows:
        out.append("The verdict is the decision table's rule, which compares the two sets of "
                   "runs; the sign test reads the same seeds as pairs (same demonstration "
                   "pairs, same BC initialisation, same environment seeds): its verdict needs the "
                   "interval of the mean difference to exclude 0 and the exact one-sided sign "
                   "test at 5 %. "
                   + ("They agree in every row." if not differ else
                      "They disagree in " + "; ".join(differ) + ": the claim there holds by one "
                      "test and not the other, and is no stronger than that.") + "\n")
    if missing:
        out.append("> **TODO** — not committed yet: " + "; ".join(missing) + ".\n")
    return out
