"""The reproduction page's section "Ours beside the paper" (called by :mod:`report.pages`).

Our side is read from every committed result file under ``benchmarks/results/`` that holds
final evaluations per run, in either of two formats (:func:`read_runs`):

* a benchmark summary of ``benchmarks.bench_continuous_imitation`` (``env``, ``demos``,
  ``overrides``, ``runs`` with ``algo``, ``seed``, ``steps``, ``normalized_score``);
* a sweep table ``sweep_results.json`` of ``continuous.sweep`` (``columns``, ``rows`` with
  ``task``, ``algo``, ``demos``, ``seed``, ``demo_subsample``, ``steps``,
  ``normalized_score``, ``status``, then the sweep's extra axes), under any file name.

The paper's side is :mod:`report.paper_values`. Each side is on its own normalised scale
(its own expert and random policy); nothing is converted across the two.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from continuous.config import EARLIER_POLICY_STEPS, TrainConfig, stored_config_fields
from report import paper_values as pv
from report._paths import RESULTS, ROOT, locate, source_dirs

TITLE = "Ours beside the paper"

#: The standard columns of a sweep table (``continuous.sweep.COLUMNS``, copied so that the
#: page builds without importing torch; ``tests/test_results_paper.py`` checks they agree).
SWEEP_COLUMNS = ("task", "env_id", "algo", "demos", "seed", "demo_subsample", "steps",
                 "return_mean", "return_std", "episode_length", "normalized_score",
                 "wall_time_s", "status", "error", "run_dir")

METHOD_NAMES = {"bc": "BC", "gail": "GAIL", "wail": "WAIL",
                "gail_entropy": "GAIL, λ = 0.001"}


def _settings(d: dict) -> str:
    return ", ".join(f"{k}={json.dumps(v)}" for k, v in sorted(d.items()))


def _method(algo: str, settings: dict) -> str:
    """The paper's column of one of our runs: GAIL with an entropy bonus is the Reacher
    table's "GAIL, λ = 0.001" column, whatever its weight (the settings column shows it)."""
    if algo == "gail" and (settings.get("entropy_weight") or 0) > 0:
        return "gail_entropy"
    return algo


#: TrainConfig fields never shown as settings: the grid's own columns, and fields that do not
#: change what a run computes (monitoring evaluates in its own environments and, with the
#: deterministic policy, does not touch the torch RNG: continuous.rl.rollout.evaluate;
#: log_cost_shares only logs the cost's shares per feature group, drawing no random number)
NOT_SETTINGS = ("env", "algo", "demos", "seed", "steps", "demo_subsample", "out", "progress",
                "checkpoint_every", "monitor_episodes", "monitor_every", "log_cost_shares",
                "w1_every")


#: The policy step of runs made with today's defaults (``OurCell.policy_step``).
CURRENT_POLICY_STEP = "current"
#: The policy step of the result files in the older format (a ``runs`` list; their committed
#: run configs hold 16 x 320 steps, lambda 0.97, max KL 0.02, log-std -0.5), all made before
#: the MuJoCo policy step changed.
OLDER_FORMAT_POLICY_STEP = "16x320, λ 0.97, KL 0.02, log σ₀ −0.5 (until 2026-12-23)"


def config_settings(config: dict) -> dict | None:
    """The fields of a run's ``config.json`` config that differ from today's ``TrainConfig``
    defaults for its task and algorithm (``None`` if it no longer fits ``TrainConfig``): what
    the run set, scalar overrides of a grid included, which the sweep table has no column for.

    A run whose config holds exactly the values of one of ``EARLIER_POLICY_STEPS`` ran on that
    policy step: those fields are then not settings of the run, and the step's name is returned
    under ``"policy_step"`` (the results keep runs of different policy steps apart)."""
    try:
        base = dataclasses.asdict(TrainConfig(env=config["env"], algo=config["algo"]))
        config = stored_config_fields(config)
    except (KeyError, TypeError, ValueError):
        return None
    out = {k: v for k, v in config.items()
           if k not in NOT_SETTINGS and k in base and base[k] != v}
    for name, step in EARLIER_POLICY_STEPS.items():
        if any(base.get(k) != v for k, v in step.items()) and all(
                config.get(k) == v for k, v in step.items()):
            out = {k: v for k, v in out.items() if k not in step}
            out["policy_step"] = name
            break
    return out


def read_runs(doc: dict, runs_dir: Path | None = None) -> list[dict] | None:
    """The finished runs of a result file as rows ``task, method, demos, seed, demo_subsample,
    steps, score, settings`` (``None`` if the file is in neither format). Failed sweep rows
    are left out. A run without ``demo_subsample`` predates the option and used every pair.

    A sweep row's settings are read from its run's ``config.json`` in ``runs_dir`` where that
    is committed (:func:`config_settings`: a scalar override such as ``epsilon = 0.001`` has no
    column in the table), else from the table's extra columns (the grid's list axes)."""
    if not isinstance(doc, dict):
        return None
    if isinstance(doc.get("runs"), list) and "per_algo" in doc and "env" in doc:
        over = dict(doc.get("overrides") or {})
        k = int(over.pop("demo_subsample", 1))
        return [{"task": doc["env"], "method": _method(r["algo"], over),
                 "demos": int(r.get("demos", doc["demos"])), "seed": r["seed"],
                 "demo_subsample": int(r.get("demo_subsample", k)), "steps": r.get("steps"),
                 "score": r.get("normalized_score"), "settings": _settings(over),
                 "policy_step": OLDER_FORMAT_POLICY_STEP}
                for r in doc["runs"] if r.get("normalized_score") is not None]
    cols = doc.get("columns")
    if isinstance(doc.get("rows"), list) and isinstance(cols, list) and {
            "task", "algo", "demos", "normalized_score"} <= set(cols):
        axes = [c for c in cols if c not in SWEEP_COLUMNS]
        out = []
        for r in doc["rows"]:
            if r.get("status", "ok") != "ok" or r.get("normalized_score") is None:
                continue
            ax = {a: r.get(a) for a in axes}
            run = Path(r["run_dir"]).name if r.get("run_dir") else None
            cf = runs_dir / run / "config.json" if runs_dir is not None and run else None
            if cf is not None and cf.is_file():
                got = config_settings(json.loads(cf.read_text())["config"])
                ax = got if got is not None else ax
            step = ax.pop("policy_step", CURRENT_POLICY_STEP)
            out.append({"task": r["task"], "method": _method(r["algo"], ax),
                        "demos": int(r["demos"]), "seed": r.get("seed"),
                        "demo_subsample": int(r.get("demo_subsample") or 1),
                        "steps": r.get("steps"), "score": r["normalized_score"],
                        "settings": _settings(ax), "run": run, "policy_step": step})
        return out
    return None


@dataclass(frozen=True)
class OurCell:
    """Our runs of one paper cell from one file with one protocol: per-seed normalised scores
    (each a 50-episode mean), the largest env-step count of its runs, and where they are."""

    task: str
    method: str
    demos: int
    demo_subsample: int
    settings: str
    source: str
    scores: tuple[float, ...]
    steps: int
    #: the runs' ``metrics.jsonl`` files where they are committed (a sweep's ``NAME_runs/``)
    metrics: tuple[Path, ...] = ()
    #: the TRPO settings the runs used: CURRENT_POLICY_STEP or an earlier one's name
    policy_step: str = CURRENT_POLICY_STEP

    @property
    def mean(self) -> float:
        return statistics.fmean(self.scores)

    @property
    def std(self) -> float:
        """Population std over seeds (ddof 0, as the benchmark summaries)."""
        return statistics.pstdev(self.scores) if len(self.scores) > 1 else 0.0


def runs_dir(res_dir: Path, result_file: str | Path) -> Path:
    """Where the committed run directories of a result file are: ``NAME_runs/`` beside
    ``NAME.json`` (``result_file`` relative to ``res_dir``)."""
    rel = Path(result_file).with_suffix("").as_posix() + "_runs"
    if rel.startswith("studies/") and Path(res_dir).resolve() == RESULTS:
        return ROOT / rel  # a study's result file, named from the repository root
    return res_dir / rel


def collect(res_dir: Path) -> list[OurCell]:
    """Every group (file, task, method, demos, demo_subsample, settings) of our runs on one of
    the paper's tasks, from the JSON files under ``res_dir`` (run directories skipped; for
    the committed results also those of every study's folder, :func:`report._paths.source_dirs`)."""
    groups: dict[tuple, list[dict]] = {}
    files = [(p, base) for folder, base in source_dirs(res_dir) for p in sorted(folder.rglob("*.json"))]
    for p, base in files:
        if any(part.endswith("_runs") for part in p.relative_to(base).parts[:-1]):
            continue  # a run's own config.json / results.json
        try:
            rows = read_runs(json.loads(p.read_text()), runs_dir(res_dir, p.relative_to(base)))
        except (ValueError, KeyError, TypeError):
            rows = None
        for r in rows or []:
            if r["task"] not in pv.TASKS:
                continue
            key = (r["task"], r["method"], r["demos"], r["demo_subsample"], r["settings"],
                   p.relative_to(base).as_posix(), r["policy_step"])
            groups.setdefault(key, []).append(r)
    groups = _without_copies(groups)

    def metrics(src: str, rows: list[dict]) -> tuple[Path, ...]:
        d = runs_dir(res_dir, src)
        return tuple(d / r["run"] / "metrics.jsonl" for r in rows
                     if r.get("run") and (d / r["run"] / "metrics.jsonl").is_file())

    return [OurCell(t, m, d, k, s, src, tuple(float(r["score"]) for r in rows),
                    max(int(r["steps"] or 0) for r in rows), metrics(src, rows), step)
            for (t, m, d, k, s, src, step), rows in sorted(groups.items())]


def without_copies(items: list, cell: Callable, runs: Callable, rank: Callable) -> list:
    """``items`` less every item whose runs are all among another item's of the same cell: a
    grid that extends another with more seeds starts from copies of its runs (same settings,
    same run names), and an identical re-run is the same evidence, so a cell is shown once,
    from the item that holds the most of its runs. ``cell(item)``: what must match;
    ``runs(item)``: a set of (run, score) pairs (empty: never a copy); ``rank(item)``: which of
    two items with equal sets stays (the lower)."""
    def copied(x):
        mine = runs(x)
        return bool(mine) and any(
            o is not x and cell(o) == cell(x) and mine <= (theirs := runs(o))
            and (mine < theirs or rank(o) < rank(x)) for o in items)

    return [x for x in items if not copied(x)]


def _without_copies(groups: dict[tuple, list[dict]]) -> dict[tuple, list[dict]]:
    """:func:`without_copies` on :func:`collect`'s groups (key: task, method, demos, k,
    settings, file, policy step): runs by run name and score, equal sets keep the first file by
    name."""
    keys = without_copies(
        list(groups), cell=lambda k: (*k[:5], k[6]),
        runs=lambda k: {(r["run"], float(r["score"])) for r in groups[k] if r.get("run")},
        rank=lambda k: k[5])
    return {k: groups[k] for k in keys}


def newest_policy_step(cells: list[OurCell]) -> list[OurCell]:
    """The cells of the newest policy step that each (task, method, demos, demo_subsample,
    settings) has: today's where it was run, else the latest earlier one's
    (``EARLIER_POLICY_STEPS`` lists them oldest first; never two steps pooled)."""
    order = [CURRENT_POLICY_STEP, *reversed(EARLIER_POLICY_STEPS)]

    def rank(c: OurCell) -> int:
        return order.index(c.policy_step) if c.policy_step in order else len(order)

    def key(c: OurCell) -> tuple:
        return (c.task, c.method, c.demos, c.demo_subsample, c.settings)

    best: dict[tuple, int] = {}
    for c in cells:
        best[key(c)] = min(best.get(key(c), len(order) + 1), rank(c))
    return [c for c in cells if rank(c) == best[key(c)]]


def _settings_text(c: OurCell) -> str:
    """The settings column: overrides (or 'defaults'), and the policy step if not today's."""
    text = c.settings or "defaults"
    return text if c.policy_step == CURRENT_POLICY_STEP else f"{text}, policy step {c.policy_step}"


#: A run is "still rising" when the mean training return of its last tenth of iterations is
#: above that of the tenth before by more than this fraction of the latter's magnitude.
RISING = 0.05


def late_trend(metrics: Path) -> float | None:
    r"""Relative change of the mean ``train/episode_return`` from the second-to-last to the last
    tenth of a run's iterations, :math:`(\bar R_{10} - \bar R_9) / \max(|\bar R_9|, 1)`
    (``None`` for fewer than 20 iterations with a training return, e.g. BC)."""
    rets = []
    for ln in Path(metrics).read_text().splitlines():
        try:
            r = json.loads(ln).get("train/episode_return")
        except (json.JSONDecodeError, AttributeError):
            continue
        if isinstance(r, (int, float)):
            rets.append(float(r))
    if len(rets) < 20:
        return None
    m = len(rets) // 10
    last, prev = statistics.fmean(rets[-m:]), statistics.fmean(rets[-2 * m:-m])
    return (last - prev) / max(abs(prev), 1.0)


def still_rising(cell: OurCell) -> tuple[int, int]:
    """(runs still rising at the end of the budget, runs with a measurable trend) of ``cell``."""
    trends = [t for t in (late_trend(p) for p in cell.metrics) if t is not None]
    return sum(t > RISING for t in trends), len(trends)


#: Grids (TOML stems) stopped for good before their last grid points: they do not resume, and
#: the cells they did not reach stay missing.
STOPPED = frozenset({"absorbing_input_mujoco", "reduced_true_reward"})


def sweep_progress(res_dir: Path) -> list[tuple[str, int, int]]:
    """``(file, finished, total)`` of each committed sweep table that still has rows to run
    (status ``pending``): a grid that goes on across sessions."""
    out = []
    for p, base in ((q, base) for folder, base in source_dirs(res_dir)
                    for q in sorted(folder.glob("*.json"))):
        try:
            doc = json.loads(p.read_text())
        except ValueError:
            continue
        rows = doc.get("rows") if isinstance(doc, dict) and "columns" in doc else None
        if not isinstance(rows, list):
            continue
        status = [r.get("status") for r in rows if isinstance(r, dict)]
        if "pending" in status:
            out.append((p.relative_to(base).as_posix(), status.count("ok"), len(status)))
    return out


def steps_text(n: int | None) -> str:
    """Environment steps, short: 0, 501k, 1M, 25M."""
    if n is None:
        return "—"
    if n == 0:
        return "0"
    if n >= 1_000_000:
        return f"{n / 1e6:.3g}M"
    return f"{n / 1e3:.3g}k"


def _pairs(k: int) -> str:
    if k == 1:
        return "all pairs (k = 1)"
    suffix = "th" if 10 <= k % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"every {k}{suffix} pair (k = {k})"


def _stats_path(task: str, root: Path) -> Path:
    """The shipped expert's ``stats.json`` of ``task`` (it exists once the expert ships)."""
    return root / "continuous" / "data" / task / "stats.json"


def _ours_stats(task: str, root: Path) -> str:
    p = _stats_path(task, root)
    if not p.exists():
        return "no shipped expert yet"
    st = json.loads(p.read_text())
    return (f"expert {st['expert_return']['mean']:.1f}, random {st['random_return']['mean']:.1f} "
            f"(`continuous/data/{task}/stats.json`)")


def section(res_dir: Path, root: Path, f, cells: list[OurCell] | None = None) -> list[str]:
    """Markdown lines of the section; ``f`` is make_results_md's number formatter; ``cells``:
    :func:`collect` of ``res_dir`` when the caller has it already."""
    cells = collect(res_dir) if cells is None else cells
    by_cell: dict[tuple, list[OurCell]] = {}
    for c in cells:
        by_cell.setdefault((c.task, c.method, c.demos), []).append(c)
    grid = [(t, m, d) for t in pv.TASKS for d in pv.paper_demo_counts(t)
            for m in pv.paper_methods(t)]
    n_run = sum(key in by_cell for key in grid)
    sources = sorted({c.source for c in cells})
    out = [f"\n## {TITLE}\n"]
    out.append(
        "The paper's numbers are transcribed in `report/paper_values.py` (returns: Tables "
        "`tbl:fullexp` and `tbl:fullexp_reacher`; its expert and random returns: "
        "`tbl:trpo_environment`; its budgets: `tbl:trpo_parameters` × `tbl:wail_parameters`). Ours "
        "are read from every committed file under `benchmarks/results/` and `studies/*/` that holds per-run final "
        "evaluations (a `bench_continuous_imitation` summary or a sweep's `sweep_results.json`; "
        "`report/results_paper.py`), now: " + ", ".join(f"`{s}`" for s in sources) + ".\n")
    progress = sweep_progress(res_dir)
    running = [p for p in progress if Path(p[0]).stem not in STOPPED]
    stopped = [p for p in progress if Path(p[0]).stem in STOPPED]
    if running:
        out.append("Sweeps still running (their tables are committed as runs finish; the cells below "
                   "show the finished runs): " + "; ".join(
                       f"`{src}` {done} of {total} grid points finished" for src, done, total in running)
                   + ".\n")
    if stopped:
        out.append("Sweeps stopped for good (they will not resume; the grid points they did not "
                   "reach are simply missing below): " + "; ".join(
                       f"`{src}` {done} of {total} grid points finished" for src, done, total in stopped)
                   + ".\n")
    out.append(
        "How to read it. Each side is normalised on **its own** scale, (return − random) / "
        "(expert − random) with its own expert and random policy: the paper's on gym v2 tasks "
        "with episodes of up to 2000 steps (500 on classic control), ours on gymnasium v5 with the "
        "registered limits (1000 MuJoCo, 50 Reacher, 200 MountainCar, 500 CartPole / Acrobot) and "
        "its own experts (on the MuJoCo locomotion tasks about half to two thirds of the paper's "
        "expert return; each task's line gives both), so 1.0 is a different target on each side. The paper's ± is the std of "
        "the return over its 50 evaluation trajectories of one policy, divided by expert − "
        "random (it states no number of seeds); ours is the std over seeds (ddof 0) of each "
        "seed's 50-episode mean. Steps are environment steps per run (BC uses none). The paper "
        "keeps \"about 50 state-action pairs\" per demonstration (Sec. 5); ours use all pairs "
        "(k = 1) or every k-th (`--demo-subsample k`). Our WAIL and GAIL start from a "
        "BC-initialised policy on MuJoCo by default (the paper: a random θ⁽⁰⁾); a run's "
        "overrides of the defaults are in the settings column. **not run**: no committed result "
        f"of ours for that cell yet ({n_run} of the paper's {len(grid)} cells have one).\n")
    for task in pv.TASKS:
        ref = pv.REFERENCES[task]
        out.append(
            f"**{pv.PAPER_ENV_IDS[task].split('-')[0]}** — paper: {pv.PAPER_ENV_IDS[task]}, up to "
            f"{pv.PAPER_MAX_EPISODE_STEPS[task]} steps per episode, expert {ref.expert.mean:.2f}, "
            f"random {ref.random.mean:.2f}; ours: {pv.OUR_ENV_IDS[task]}, up to "
            f"{pv.OUR_MAX_EPISODE_STEPS[task]} steps, {_ours_stats(task, root)}.\n")
        out.append("| N | method | paper return | paper normalised | paper steps | "
                   "ours normalised (mean ± std over seeds) | seeds | our steps | our demo pairs | "
                   "settings; file |")
        out.append("|---|---|---|---|---|---|---|---|---|---|")
        for d in pv.paper_demo_counts(task):
            for m in pv.paper_methods(task):
                r, s = pv.paper_return(task, m, d), pv.paper_normalized(task, m, d)
                budget = steps_text(pv.paper_budget(task, m))
                if task == "ant" and m.startswith("gail"):
                    # not stated in the paper: paper_budget reads it as the experts' 500 iterations
                    budget += " (not stated; the experts' budget, WAIL's is 75M)"
                paper = (f"| {d} | {METHOD_NAMES[m]} | {r.mean:.2f} ± {r.std:.2f} | "
                         f"{f(s.mean)} ± {f(s.std)} | {budget} |")
                ours = by_cell.get((task, m, d))
                if not ours:
                    out.append(paper + " not run | — | — | — | — |")
                for c in ours or []:
                    out.append(paper + f" {f(c.mean)} ± {f(c.std)} | {len(c.scores)} | "
                               f"{steps_text(c.steps)} | {_pairs(c.demo_subsample)} | "
                               f"{_settings_text(c)}; `{c.source}` |")
        out.append("")
    out += agreement_paragraph(cells, f)
    return out


#: Two normalised scores "agree" when they differ by at most this, or by at most the larger of the
#: two spreads (ours over seeds, the paper's over its evaluation trajectories).
AGREE_TOL = 0.1


def agreement(cells: list[OurCell]) -> dict:
    """Where our default-settings cells (2 or more seeds) agree with the paper's normalised score
    and where not (:data:`AGREE_TOL`), per protocol (all pairs vs subsampled), and the effect of
    subsampling where both protocols were run for the same task, method and N."""
    rows = []
    for c in newest_policy_step(cells):
        if c.settings or len(c.scores) < 2 or c.demos not in pv.paper_demo_counts(c.task) \
                or c.method not in pv.paper_methods(c.task):
            continue
        paper = pv.paper_normalized(c.task, c.method, c.demos)
        tol = max(AGREE_TOL, c.std, paper.std)
        rows.append({"task": c.task, "method": c.method, "demos": c.demos, "k": c.demo_subsample,
                     "ours": c.mean, "paper": paper.mean, "agree": abs(c.mean - paper.mean) <= tol,
                     "source": c.source, "rising": still_rising(c)})
    # one row per (task, method, N, protocol): a repeat in another file (the same runs' settings
    # re-run) is listed once, from the first file
    by: dict[tuple, dict] = {}
    for r in rows:
        by.setdefault((r["task"], r["method"], r["demos"], r["k"] > 1), r)
    uniq = list(by.values())
    pairs = []
    for (t, m, d, sub), r in sorted(by.items()):
        if sub and (t, m, d, False) in by:
            pairs.append({"task": t, "method": m, "demos": d, "k": r["k"],
                          "all_pairs": by[(t, m, d, False)]["ours"], "subsampled": r["ours"],
                          "paper": r["paper"]})
    return {"rows": uniq, "subsampling": pairs}


def agreement_paragraph(cells: list[OurCell], f) -> list[str]:
    """The computed "where we agree and where we do not" paragraph of the section."""
    a = agreement(cells)
    if not a["rows"]:
        return []
    out = [f"**Where we agree with the paper and where not** (computed from the cells above: our "
           f"default-settings cells with 2 or more seeds; 'agree' = the two normalised scores differ by "
           f"at most {AGREE_TOL} or by at most the larger spread; each side on its own scale)."]
    for sub, name in ((False, "all pairs of each demonstration (k = 1)"),
                      (True, "the paper's protocol, about 50 pairs per demonstration (k > 1)")):
        rs = [r for r in a["rows"] if (r["k"] > 1) == sub]
        if not rs:
            continue
        off = [r for r in rs if not r["agree"]]
        out.append(f"With {name}: {len(rs) - len(off)} of {len(rs)} cells agree"
                   + ("" if not off else "; not: " + "; ".join(
                       f"{r['task']} {METHOD_NAMES[r['method']]} N = {r['demos']}: ours "
                       f"{f(r['ours'])}, paper {f(r['paper'])}{_rising_text(r)}" for r in off)) + ".")
    low = [r for r in a["rows"] if not r["agree"] and r["ours"] < r["paper"]
           and r["rising"][1]]
    if low:
        n_rising = sum(r["rising"][0] == r["rising"][1] for r in low)
        out.append(f"Of the {len(low)} adversarial cells below the paper, {n_rising} "
                   f"{'was' if n_rising == 1 else 'were'} still rising "
                   f"in every seed at the end of our budget ('rising': the last tenth of the "
                   f"iterations' training return above the tenth before by more than "
                   f"{RISING:.0%}): there the budget, far below the paper's, is a reason we cannot "
                   "rule out; in the others at least one seed was not rising by this measure "
                   "(its training return flat or falling over the last fifth of its iterations).")
    if a["subsampling"]:
        out.append("The protocol matters where both were run: " + "; ".join(
            f"{p['task']} {METHOD_NAMES[p['method']]} N = {p['demos']}: all pairs {f(p['all_pairs'])}, "
            f"{_pairs(p['k']).split(' (')[0]} {f(p['subsampled'])} (paper {f(p['paper'])})"
            for p in a["subsampling"]) + ".")
    return [" ".join(out) + "\n"]


def _rising_text(r: dict) -> str:
    up, n = r.get("rising", (0, 0))
    return f" (rising at the end in {up} of {n} seeds)" if n and r["ours"] < r["paper"] else ""


SURFACE_TITLE = "Reward surfaces (the paper's Fig. 3 method)"

#: The reward-surface files the page quotes, in order (``python -m continuous.plot
#: reward-surface RUN_DIR... --json benchmarks/results/NAME``).
SURFACE_FILES = ("reward_surface_hopper_d1.json", "reward_surface_hopper_k20.json",
                 "reward_surface_hopper_k20_seeds12.json", "reward_surface_walker_k20.json",
                 "reward_surface_walker_k20_seeds12.json", "reward_surface_humanoid_k20.json",
                 "reward_surface_humanoid_k20_std.json",
                 "reward_surface_hopper_k20_ten_seeds.json",
                 "reward_surface_hopper_all_pairs_five_seeds.json",
                 "reward_surface_walker_k20_ten_seeds.json",
                 "reward_surface_walker_all_pairs_five_seeds.json",
                 "reward_surface_reacher_all_pairs_ten_seeds.json",
                 "reward_surface_ant_k20_five_seeds.json",
                 "reward_surface_humanoid_k20_five_seeds.json")


def _surface_heading(d: dict) -> str:
    runs = d.get("runs", [])
    envs = ", ".join(sorted({r["env_id"] for r in runs}))
    ns = ", ".join(str(n) for n in sorted({r["demos"] for r in runs}))
    pairs = "; ".join(_pairs(k) for k in sorted({r.get("demo_subsample", 1) for r in runs}))
    seeds = sorted({r.get("seed", 0) for r in runs})
    planes = sorted({r.get("pca", "raw") for r in runs} - {"raw"})
    return (f"### {envs}, N = {ns}, {pairs}, run seed{'s' if len(seeds) > 1 else ''} "
            + ", ".join(map(str, seeds)) + "".join(f", {p} PCA plane" for p in planes))


def surface_pairs(runs: list[dict], scale: str = "lipschitz_scaled"
                  ) -> dict[tuple, list[tuple[int, float, float]]]:
    """The reward-surface runs paired by seed: ``{(env_id, N, k, PCA plane, run folder):
    [(seed, WAIL p95, GAIL p95), ...]}``, Lipschitz p95 on the picture's [0, 1] scale (``scale
    = "lipschitz"``: on the reward's own scale), seeds in order; a seed with only one of the two
    methods, and a group with no pair, are left out. The run folder is the grid the runs came
    from (another grid: another policy step)."""
    groups: dict[tuple, dict[int, dict[str, float]]] = {}
    for r in runs:
        key = (r["env_id"], r["demos"], r.get("demo_subsample", 1), r.get("pca", "raw"),
               Path(r.get("run_dir", "")).parent.name)
        groups.setdefault(key, {}).setdefault(r.get("seed", 0), {})[r["algo"]] = \
            r[scale]["p95"]
    out = {}
    for key, by_seed in sorted(groups.items()):
        pairs = [(s, by["wail"], by["gail"]) for s, by in sorted(by_seed.items())
                 if {"wail", "gail"} <= by.keys()]
        if pairs:
            out[key] = pairs
    return out


def surface_comparison(runs: list[dict], f) -> list[str]:
    """Per (task, N, pairs): WAIL's and GAIL's Lipschitz p95 on the picture's [0, 1] scale,
    paired by run seed (:func:`surface_pairs`), and which surface is the smoother by that number
    (the paper's claim: WAIL's); with several seeds, their means, the per-seed values and in how
    many seeds WAIL's is the smoother."""
    groups = surface_pairs(runs)
    several = len({key[-1] for key in groups}) > 1
    out = []
    for (env, n, k, pca, folder), pairs in groups.items():
        if pca != "raw":  # the board's reward range, hence the [0, 1] scale, depends on the plane
            k_label = f"{_pairs(k)}, {pca} PCA plane"
        else:
            k_label = _pairs(k)
        if several:
            k_label += f", runs of `{folder}`"
        if len(pairs) == 1:
            _, w, g = pairs[0]
            verdict = ("WAIL's surface is the smoother" if w < g else
                       "GAIL's surface is the smoother" if g < w else "equal")
            out.append(f"{env}, N = {n}, {k_label}: p95 on the [0, 1] scale WAIL {f(w)}, "
                       f"GAIL {f(g)} ({verdict}; ratio GAIL / WAIL {f(g / w) if w else '—'})")
            continue
        ws, gs = [w for _, w, _ in pairs], [g for _, _, g in pairs]
        wins = sum(w < g for _, w, g in pairs)
        out.append(f"{env}, N = {n}, {k_label}, {len(pairs)} seeds: p95 on the [0, 1] scale "
                   f"WAIL {f(statistics.fmean(ws))} ({', '.join(f(w) for w in ws)}), GAIL "
                   f"{f(statistics.fmean(gs))} ({', '.join(f(g) for g in gs)}); WAIL's surface is "
                   f"the smoother in {wins} of {len(pairs)} seeds")
    return out


def surface_scale_check(runs: list[dict]) -> str | None:
    """Whether WAIL's surface is the smoother on the rewards' own scales too: over the seed
    pairs of :func:`surface_pairs` on the raw PCA plane (the unscaled Lipschitz numbers do not
    depend on the plane), in how many WAIL's unscaled p95 is the lower, per task, and in how many
    its reward range on the board is the wider. ``None`` without pairs."""
    raw = [r for r in runs if r.get("pca", "raw") == "raw"]
    own = surface_pairs(raw, "lipschitz")
    if not own:
        return None
    span = {(r["env_id"], r["demos"], r.get("demo_subsample", 1),
             Path(r.get("run_dir", "")).parent.name, r.get("seed", 0), r["algo"]):
            r["board_reward_max"] - r["board_reward_min"] for r in raw}
    per_task: dict[str, list[int]] = {}
    wider = total = 0
    for (env, n, k, _, folder), pairs in own.items():
        c = per_task.setdefault(env.split("-")[0], [0, 0])
        for s, w, g in pairs:
            c[0] += w < g
            c[1] += 1
            total += 1
            wider += span[(env, n, k, folder, s, "wail")] > span[(env, n, k, folder, s, "gail")]
    lower = sum(c[0] for c in per_task.values())
    return (f"**On the rewards' own scales** (the Lipschitz p95 before the [0, 1] rescaling, the "
            f"same seed pairs): WAIL's is the lower in {lower} of {total} pairs ("
            + ", ".join(f"{t} {c[0]} of {c[1]}" for t, c in sorted(per_task.items()))
            + f"), and WAIL's reward range on the board is the wider in {wider} of {total}. "
            "These two scales do not compare (GAIL's −log D is in nats, WAIL's potential in units "
            "of the ground cost), so the claim is read on the picture's [0, 1] scale, as the "
            "paper draws it; where the two orders differ, WAIL's surface looks the smoother "
            "because its range is the wider, not because its slopes are smaller.\n")


def reward_surface_section(docs: list[tuple[str, dict | None]], root: Path, f,
                           todo) -> list[str]:
    """Markdown lines of the reward-surface section from the JSON files ``docs`` (``(name,
    content or None)``) written by ``python -m continuous.plot reward-surface ... --json
    benchmarks/results/NAME``; what is not drawn yet (N = 25, Humanoid) is computed from them."""
    out = [f"\n## {SURFACE_TITLE}\n"]
    out.append(
        "The paper's Fig. 3 (`fig:reward_surface_humanoid`, and `fig:reward_surface` per task) "
        "draws the learned reward — r(s, a) for WAIL, −log D(s, a) for GAIL — on a 2-D board: the "
        "expert's state-actions projected by PCA, each grid point mapped back by the inverse PCA, "
        "the reward rescaled to [0, 1]; it reports no numbers, only that WAIL's surface is "
        "\"obviously much smoother\". `continuous/plot.py` draws the same board for a finished run "
        "and adds a number for that claim: the empirical Lipschitz constant of the reward along "
        "random segments from the run's expert pairs to state-actions of its final stochastic "
        "policy, in the standardised [s, a] space of the ground cost (`segment_lipschitz`: per "
        "segment the largest slope over its steps; max over all, 95th percentile and median of the "
        "per-segment maxima). An unregularised Kantorovich potential has L ≤ 1 there; GAIL's "
        "−log D has no such scale, so the two rewards compare on the picture's [0, 1] scale "
        "(Lipschitz / the reward's range on the board). Files: "
        + ", ".join(f"`benchmarks/results/{name}`" for name, _ in docs) + ".\n")
    runs = []
    for name, d in docs:
        if d is None:
            out.append(todo(f"the reward surfaces of `{name}`",
                            "python -m continuous.plot reward-surface RUN_DIR... --out "
                            f"docs/figures/{Path(name).stem}.png --json benchmarks/results/{name}"))
            continue
        runs.extend(d.get("runs", []))
        out.append(f"\n{_surface_heading(d)}\n")
        out.append(f"Command: `{d.get('command')}` (settings {json.dumps(d.get('settings'))}).\n")
        out.append("| run | algo | N | PCA plane, variance share | expert pairs | policy pairs | "
                   "reward range on the board | Lipschitz max / p95 / median | on the [0, 1] "
                   "scale: max / p95 / median |")
        out.append("|---|---|---|---|---|---|---|---|---|")
        for r in d.get("runs", []):
            lip, sc = r["lipschitz"], r["lipschitz_scaled"]
            ex = r.get("pca_explained")
            plane = r.get("pca", "raw") + (f", {f(sum(ex), 2)}" if ex else "")
            out.append(
                f"| `{Path(r['run_dir']).name}` | {r['algo'].upper()} | {r['demos']} | {plane} | "
                f"{r['expert_pairs']}, {_pairs(r.get('demo_subsample', 1))} | {r['policy_pairs']} "
                f"({r.get('policy_episodes')} episodes) | [{f(r['board_reward_min'])}, "
                f"{f(r['board_reward_max'])}] | {f(lip['max'])} / {f(lip['p95'])} / "
                f"{f(lip['median'])} | {f(sc['max'])} / {f(sc['p95'])} / {f(sc['median'])} |")
        fig = d.get("figure")
        if fig and (root / fig).exists():
            rel = (Path(fig).relative_to("docs").as_posix() if fig.startswith("docs/")
                   else f"../{fig}")
            out.append(f"\n![reward surfaces of the runs above]({rel})\n")
    if not runs:
        return out
    comp = surface_comparison(runs, f)
    if comp:
        out.append("**Smoothness, computed** (the Lipschitz p95 of each WAIL / GAIL pair of the "
                   "same task, N, pairs and seed, over every board above): " + "; ".join(comp)
                   + ".\n")
    scale = surface_scale_check(runs)
    if scale:
        out.append(scale)
    # one entry per run: the Lipschitz numbers do not depend on the board's PCA plane
    wail = list({r["run_dir"]: r for r in runs if r["algo"] == "wail"}.values())
    over = [r for r in wail if r["lipschitz"]["max"] > 1.0]
    if wail:
        out.append(
            f"**WAIL's Lipschitz constant, computed:** above 1 on {len(over)} of {len(wail)} WAIL "
            "runs drawn" + (f" (largest {f(max(r['lipschitz']['max'] for r in over))})" if over else "")
            + ". The reward net is trained on the regularised dual, whose penalty Ω_ε only charges "
            "violations r(y) − r(x) > d(x, y) on the sampled policy × expert pairs, and only "
            "softly (L2), so 1-Lipschitz is approximate, and not enforced off those pairs.\n")
    ns = {r["demos"] for r in runs}
    envs = {r["env_id"] for r in runs}
    missing = []
    if 25 not in ns:
        missing.append("no N = 25 run is drawn")
    if not any(e.startswith("Humanoid") for e in envs):
        why = ("it has no shipped expert yet, hence no demonstrations and no runs"
               if not _stats_path("humanoid", root).exists()
               else "no finished Humanoid run is drawn yet")
        missing.append(f"Humanoid — the task of the paper's Fig. 3 — is not drawn: {why}")
    if missing:
        out.append("**Not drawn yet.** " + "; ".join(missing) + ". The surfaces above are of "
                   + ", ".join(sorted(envs)) + " (N = " + ", ".join(map(str, sorted(ns)))
                   + "; run seeds " + ", ".join(map(str, sorted({r.get("seed", 0) for r in runs})))
                   + ", as named in each table).\n")
    return out


FIGURE = "docs/figures/fig2_ours_beside_paper.png"
COLORS = {"bc": "tab:green", "gail": "tab:blue", "wail": "tab:red", "gail_entropy": "tab:purple"}
JITTER = {"bc": 0.94, "gail": 1.0, "wail": 1.06, "gail_entropy": 1.12}
#: The figure's y range; the paper's cells outside it are drawn at the edge with their value.
Y_RANGE = (-0.6, 1.4)


def figure_series(cells: list[OurCell]) -> dict[str, list[dict]]:
    """The data of the Fig.-2-style figure, per task: one series per (side, method, protocol),
    each with its points ``(demos, mean, std, n)`` sorted by ``demos``. The paper's side is
    :func:`report.paper_values.paper_normalized` (its own scale, ± over its 50 evaluation
    trajectories); ours is every :class:`OurCell` with default settings (± over seeds), split by
    ``demo_subsample`` (the paper's ~50 pairs per trajectory vs all pairs). A cell with
    non-default settings (an ablation) is not drawn."""
    out: dict[str, list[dict]] = {}
    for task in pv.TASKS:
        series = []
        for m in pv.paper_methods(task):
            pts = [(d, pv.paper_normalized(task, m, d)) for d in pv.paper_demo_counts(task)]
            series.append({"side": "paper", "method": m, "demo_subsample": None,
                           "points": [(d, s.mean, s.std, None) for d, s in pts]})
        ours: dict[tuple, list] = {}
        for c in newest_policy_step(cells):  # the paper's methods only (not algo rl's runs)
            if c.task == task and not c.settings and c.method in pv.paper_methods(task):
                ours.setdefault((c.method, c.demo_subsample), []).append(c)
        for (m, k), cs in sorted(ours.items()):
            by_d: dict[int, list[float]] = {}
            for c in cs:  # the same cell in two files (e.g. a re-run): pool their seeds
                by_d.setdefault(c.demos, []).extend(c.scores)
            pts = [(d, statistics.fmean(v), statistics.pstdev(v) if len(v) > 1 else 0.0, len(v))
                   for d, v in sorted(by_d.items())]
            series.append({"side": "ours", "method": m, "demo_subsample": k, "points": pts})
        out[task] = series
    return out


def plot_figure(cells: list[OurCell], out: str | Path) -> Path:
    """Fig. 2 of the paper, with ours beside it: normalised score against the number of
    demonstrations, one panel per task, the three methods in colour; the paper dashed (its own
    expert/random scale), ours solid (filled markers: the paper's ~50 pairs per trajectory,
    hollow: all pairs, k = 1), error bars ± std over seeds. Each side is on its own scale."""
    import matplotlib  # imported here: only the figure needs it, with the Agg backend set first

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = figure_series(cells)
    fig, axes = plt.subplots(3, 3, figsize=(13, 11))
    for ax, task in zip(axes.flat, pv.TASKS, strict=True):
        for s in data[task]:
            d = [p[0] for p in s["points"]]
            y = [p[1] for p in s["points"]]
            e = [p[2] for p in s["points"]]
            name = METHOD_NAMES[s["method"]]
            if s["side"] == "paper":
                yc = [min(max(v, Y_RANGE[0]), Y_RANGE[1]) for v in y]
                ax.plot(d, yc, ls="--", lw=1.2, color=COLORS[s["method"]], alpha=0.8,
                        label=f"paper {name}")
                for di, v, vc in zip(d, y, yc, strict=True):
                    if v != vc:  # off the scale (e.g. the paper's Reacher GAIL, N = 1: -47)
                        ax.annotate(f"{v:.1f}", (di, vc), fontsize=6, color=COLORS[s["method"]],
                                    xytext=(3, 3 if v < vc else -9), textcoords="offset points")
            else:
                k = s["demo_subsample"]
                # ours jittered in x by method, so that overlapping error bars stay readable
                d = [di * JITTER[s["method"]] for di in d]
                ax.errorbar(d, y, yerr=e, ls="-", lw=1.8, marker="o", ms=6, capsize=3,
                            color=COLORS[s["method"]],
                            mfc=COLORS[s["method"]] if k != 1 else "white",
                            label=f"ours {name}, " + ("all pairs" if k == 1 else f"k = {k}"))
        ax.set_xscale("log")
        ax.set_ylim(Y_RANGE[0] - 0.05, Y_RANGE[1] + 0.05)
        ax.set_title(f"{pv.PAPER_ENV_IDS[task]} / {pv.OUR_ENV_IDS[task]}", fontsize=9)
        ax.axhline(1.0, color="grey", lw=0.5)
        ax.axhline(0.0, color="grey", lw=0.5)
        ax.set_xlabel("demonstrations")
        ax.legend(fontsize=6, loc="best")
    for ax in axes[:, 0]:
        ax.set_ylabel("normalised score")
    fig.suptitle("Fig. 2 beside ours: dashed the paper (Tables tbl:fullexp, tbl:fullexp_reacher), "
                 "solid ours (budgets in docs/results/reproduction.md);\neach side normalised by its own expert "
                 "and random returns; values off the scale are printed at the edge", fontsize=9)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv=None) -> None:
    """``python -m report.results_paper [--out PNG]``: draw the Fig.-2-style figure from
    the committed result files (``benchmarks/results/``) and the transcribed paper tables."""
    root = Path(__file__).resolve().parents[1]
    ap = argparse.ArgumentParser(prog="python -m report.results_paper", description=main.__doc__)
    ap.add_argument("--results", type=Path, default=root / "benchmarks" / "results")
    ap.add_argument("--out", type=Path, default=root / FIGURE)
    args = ap.parse_args(argv)
    print(f"wrote {plot_figure(collect(args.results), args.out)}")


if __name__ == "__main__":
    main()


BC_PROTOCOL_TITLE = "Why our BC learns from subsampled demonstrations and the paper's does not"
BC_ACTION_NAMES = {"mean": "mean actions", "noisy": "noisy labels", "sampled": "sampled actions"}
BC_VARIANTS = tuple((p, a) for a in BC_ACTION_NAMES for p in ("ours", "gail"))
BC_VARIANT_NAMES = {(p, a): f"{pn}, {an}" for p, pn in (("ours", "ours"), ("gail", "GAIL's BC"))
                    for a, an in BC_ACTION_NAMES.items()}


def bc_protocol_cells(doc: dict) -> dict[tuple[str, str, str, int], list[float]]:
    """Per-seed normalised scores of ``studies/bc_protocol/bc_protocol.json`` by (task,
    protocol, actions, N)."""
    cells: dict[tuple[str, str, str, int], list[float]] = {}
    for r in doc.get("runs", []):
        if r.get("normalized_score") is not None:
            cells.setdefault((r["task"], r["protocol"], r["actions"], r["demos"]), []).append(
                r["normalized_score"])
    return cells


def bc_protocol_section(doc: dict | None, res_dir: Path, f) -> list[str]:
    """The experts-and-data page's subsection on the BC protocol ablation (``python -m
    studies.bc_protocol``): ours beside the paper's BC per N, with GAIL's BC protocol and
    noisy-label and sampled-action demonstrations, and the computed reading."""
    if not doc or not doc.get("runs"):
        return []
    cells = bc_protocol_cells(doc)
    st = doc["settings"]
    g = st["gail_bc"]
    out = [f"\n### {BC_PROTOCOL_TITLE}\n",
           f"`python -m studies.bc_protocol` (`studies/bc_protocol/bc_protocol.json`): BC with the paper's "
           f"protocol: {_pairs(st['subsample'])}; normalised score, mean ± std over seeds (per-seed "
           f"50-episode means), beside the paper's BC (Table `tbl:fullexp`, its own scale). Two things vary. "
           f"*Protocol*: ours (`continuous.train --algo bc`: every pair, 2000 shuffled epochs of minibatches of "
           f"256, the last parameters) or GAIL's (its code, `openai/imitation`: {g['train_frac']:.0%} of the "
           f"pairs to train on, the rest held out, {g['steps']:,} Adam steps on minibatches of "
           f"{g['batch_size']} drawn with replacement, the snapshot of every {g['eval_every']:,} steps with the "
           f"smallest held-out squared error of the mean action; `continuous.train --algo bc --bc-protocol gail`, i.e. `continuous.rl.bc.fit_bc_validated`). *Actions*: "
           f"the expert's mean action (our shipped demonstrations: *mean actions*), actions sampled from the "
           f"expert's Gaussian (GAIL's pipeline records its demonstrations with `deterministic_expert: "
           f"false`; here new trajectories of the shipped expert: *sampled actions*, which changes the labels "
           f"and the trajectories at once), or the shipped trajectories' states with their mean actions plus "
           f"the expert's Gaussian noise, clipped to the action bounds (*noisy labels*: the states and pair "
           f"counts of *mean actions*, the label noise of *sampled actions*). Everything else is shared: "
           f"policy, Adam lr 1e-3, subsampling offsets, the final evaluation of `continuous.train`. 25 "
           f"demonstrations are shipped: at N = 50 the mean-action set (and with it the noisy-label one) "
           f"appends 25 new mean-action trajectories of the same expert.\n"]
    ours_cells = collect(res_dir)  # every committed result file, for the all-pairs runs
    for task in sorted({k[0] for k in cells}):
        ns = sorted({k[3] for k in cells if k[0] == task})
        variants = [v for v in BC_VARIANTS if any((task, *v, n) in cells for n in ns)]
        out.append(f"**{task}**\n")
        out.append("| N | paper BC | " + " | ".join(BC_VARIANT_NAMES[v] for v in variants) + " |")
        out.append("|---" * (2 + len(variants)) + "|")
        for n in ns:
            paper = (f(pv.paper_normalized(task, "bc", n).mean) if n in pv.paper_demo_counts(task)
                     else "—")
            row = []
            for v in variants:
                s = cells.get((task, *v, n), [])
                row.append(f"{f(statistics.fmean(s))} ± {f(statistics.pstdev(s))} ({len(s)})"
                           if s else "—")
            out.append(f"| {n} | {paper} | " + " | ".join(row) + " |")
        out.extend(_bc_protocol_reading(doc, task, cells, ns, variants, res_dir, ours_cells, f))
    return out


def _bc_protocol_reading(doc, task, cells, ns, variants, res_dir: Path,
                         ours_cells: list[OurCell], f) -> list[str]:
    """The computed sentences under one task's table."""
    text = []
    # the (ours, mean) cells re-run the reduced grid's BC runs: same numbers expected
    grid = {}
    for p in sorted(locate(res_dir, "reduced_runs").glob(f"{task}__bc__d*__s*__*/results.json")):
        r = json.loads(p.read_text())
        grid[(r["demos"], r["seed"])] = r["normalized_score"]
    ours = [r for r in doc["runs"] if r["task"] == task and r["protocol"] == "ours"
            and r["actions"] == "mean" and (r["demos"], r["seed"]) in grid]
    if ours:
        dev = max(abs(r["normalized_score"] - grid[(r["demos"], r["seed"])]) for r in ours)
        text.append(f"The {len(ours)} runs of (ours, mean actions) re-run the reduced grid's BC runs of the "
                    f"same N and seed: largest difference {f(dev)}.")
    paper_ns = [n for n in ns if n in pv.paper_demo_counts(task)]
    paper = {n: pv.paper_normalized(task, "bc", n).mean for n in paper_ns}
    # per N, the variant nearest the paper's BC (every variant with that N)
    near = []
    for n in paper_ns:
        have = [(abs(statistics.fmean(cells[(task, *v, n)]) - paper[n]), v) for v in variants
                if (task, *v, n) in cells]
        if have:
            dist, v = min(have, key=lambda t: t[0])
            near.append(f"N = {n} {BC_VARIANT_NAMES[v]} ({f(dist)} away)")
    if near:
        text.append("Nearest to the paper's BC: " + "; ".join(near) + ".")
    for v in variants:
        ok = [n for n in paper_ns if (task, *v, n) in cells]
        if len(ok) < 2:
            continue
        d = {n: abs(statistics.fmean(cells[(task, *v, n)]) - paper[n]) for n in ok}
        run = [n for n in ok if d[n] <= AGREE_TOL]  # the N where it agrees with the paper
        if run:
            rest = [n for n in ok if n not in run]
            text.append(f"{BC_VARIANT_NAMES[v][0].upper() + BC_VARIANT_NAMES[v][1:]} is within "
                        f"{AGREE_TOL} of the paper at N = {', '.join(map(str, run))} (largest "
                        f"distance {f(max(d[n] for n in run))})"
                        + ("" if not rest else "; not at N = " + ", ".join(
                            f"{n} ({f(statistics.fmean(cells[(task, *v, n)]))} against "
                            f"{f(paper[n])})" for n in rest)) + ".")
    both = [n for n in ns if all((task, pr, a, n) in cells for pr in ("ours", "gail")
                                 for a in ("mean", "noisy"))]
    if both:
        m = {(pr, a, n): statistics.fmean(cells[(task, pr, a, n)]) for pr in ("ours", "gail")
             for a in ("mean", "noisy") for n in both}
        text.append("Label noise alone (the same states and pairs), mean actions → noisy labels: "
                    + "; ".join(f"N = {n}: ours {f(m[('ours', 'mean', n)])} → {f(m[('ours', 'noisy', n)])}, "
                                f"GAIL's {f(m[('gail', 'mean', n)])} → {f(m[('gail', 'noisy', n)])}"
                                + (f" (paper {f(paper[n])})" if n in paper else "")
                                for n in both) + ".")
    sd = doc.get("sampled_demos", {}).get(task)
    if sd:
        noise = ", ".join(f(x, 2) for x in sd.get("expert_std", []))
        text.append(f"The {sd.get('n_trajectories', '')} sampled-action demonstrations themselves score "
                    f"{f(sd['normalized_score'])} (return {f(sd['return_mean'], 1)}, mean length "
                    f"{f(sd['length_mean'], 1)}; the shipped mean-action ones return "
                    f"{f(sd['mean_actions_return_mean'], 1)}): with sampled actions BC imitates a weaker "
                    f"teacher on shorter trajectories (fewer pairs per N)"
                    + (f"; the expert's σ per action dimension: {noise}." if noise else "."))
    # runs of continuous.train on the noisy-label file that `--write-demos benchmarks/data`
    # writes, with every pair (hopper_bc_noisy_all_pairs.toml): do more pairs average the noise?
    noisy_file = f'demo_file="benchmarks/data/{task}_noisy_labels/demos.npz"'
    allp = sorted((c for c in ours_cells if c.task == task and c.method == "bc"
                   and c.demo_subsample == 1 and c.settings == noisy_file), key=lambda c: c.demos)
    if allp:
        text.append("With every pair of the same noisy-label trajectories (k = 1, "
                    + ", ".join(sorted({f"`{c.source}`" for c in allp})) + "), ours: "
                    + "; ".join(f"N = {c.demos} {f(c.mean)} ± {f(c.std)} ({len(c.scores)})"
                                + (f" (paper, ~50 pairs: {f(pv.paper_normalized(task, 'bc', c.demos).mean)})"
                                   if c.demos in pv.paper_demo_counts(task) else "")
                                for c in allp) + ".")
    kept = []
    for a, name in BC_ACTION_NAMES.items():
        bs = sorted(r["best_step"] for r in doc["runs"] if r["task"] == task
                    and r["protocol"] == "gail" and r["actions"] == a)
        if bs:
            kept.append(f"{name} {f(int(statistics.median(bs)))} ({f(bs[0])}–{f(bs[-1])})")
    if kept:
        text.append(f"The snapshot GAIL's BC keeps, median Adam step of "
                    f"{f(doc['settings']['gail_bc']['steps'])} (range): " + "; ".join(kept) + ".")
    return ["\n" + " ".join(text) + "\n"] if text else []
