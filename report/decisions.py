"""The paper's claims, decided: each claim of Sec. 5 (and the two of its conclusion that the
results test) per task, confirmed / refuted / undecided, at which budget, on how many seeds,
with the interval and the test behind the word; and every one-demonstration cell on two scales
(the expert's and TRPO on the true reward at the same budget and policy step).

``python -m report`` writes the page ``docs/results/decisions.md`` from committed JSON only:
the reproduction grids' summaries (:data:`GRIDS`) and the configurations of their committed run
directories, the policy-step benchmark's runs (TRPO on the true reward), the reward-surface
files and the reward-transfer study.

The rules (``report.statistics``, measured in ``docs/results/statistics.md``):

* a claim about one cell ("WAIL approaches the expert") uses :func:`report.statistics.against`
  with the threshold :data:`NEAR_EXPERT`: confirmed when the bootstrap interval of the mean and
  the exact sign test both put the cell above it, refuted when both put it below;
* a claim that one learner is ahead of another uses :func:`report.statistics.compare`
  (bootstrap interval of P(X > Y) and the exact Mann–Whitney test); "refuted" is the other
  learner decided ahead; two learners that are level stay "undecided" (no test here can show
  "the same");
* the reward-surface claim pairs WAIL's and GAIL's runs of one seed and tests the paired
  differences of their Lipschitz p95 against 0 with the same one-cell rule.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np

from continuous.config import POLICY_STEP_FIELDS, TrainConfig, stored_config
from report import statistics as S
from report._format import f, load
from report._paths import RESULTS, ROOT, STUDIES
from report.paper_values import OUR_ENV_IDS as ENV_IDS
from report.paper_values import TASK_NAMES, paper_budget, paper_normalized
from report.results_drivers import TRANSFER_FILES, frozen_comparisons
from report.results_paper import METHOD_NAMES as NAMES
from report.results_paper import SURFACE_FILES, surface_pairs
from report.results_paper import without_copies as copies_removed

#: The reproduction grids the claims are read from, newest first: ``(summary, run folder)``
#: in ``benchmarks/results/``. A cell is taken from the grid with the most seeds (a tie: the
#: newer grid); a comparison from one grid only (both learners on the same policy step; BC,
#: which trains no TRPO, from whichever grid has its cell with the most seeds).
GRIDS = (("walker_forty_seeds.json", "walker_forty_seeds_runs"),
         ("mountaincar_twenty_seeds.json", "mountaincar_twenty_seeds_runs"),
         ("hopper_thirty_seeds.json", "hopper_thirty_seeds_runs"),
         ("plain_obs_statistics.json", "plain_obs_statistics_runs"),
         ("humanoid_calibrated_budget.json", "humanoid_calibrated_budget_runs"),
         ("hopper_ten_seeds.json", "hopper_ten_seeds_runs"),
         ("reacher_ten_seeds.json", "reacher_ten_seeds_runs"),
         ("classic_control_ten_seeds.json", "classic_control_ten_seeds_runs"),
         ("walker_ten_seeds.json", "walker_ten_seeds_runs"),
         ("calibrated_budget.json", "calibrated_budget_runs"),
         ("one_demo_five_seeds.json", "one_demo_five_seeds_runs"),
         ("reduced.json", "reduced_runs"))
#: What each grid of :data:`GRIDS` holds, for the page's introduction.
GRID_TEXT = {
    "walker_forty_seeds.json": "Walker2d's paper-protocol WAIL cell on today's policy step, 40 "
                               "seeds (seeds 0-9 are plain_obs_statistics.json's runs), for the "
                               "WAIL-near-the-expert row that 10 seeds left undecided",
    "mountaincar_twenty_seeds.json": "MountainCar's WAIL and BC cells at the ten-seed grid's "
                                     "settings, 20 seeds (seeds 0-9 are "
                                     "classic_control_ten_seeds.json's runs), for the "
                                     "WAIL-against-BC row that 10 seeds left undecided",
    "hopper_thirty_seeds.json": "Hopper's paper-protocol WAIL and GAIL cells on today's policy "
                                "step, 30 seeds (seeds 0-9 are plain_obs_statistics.json's "
                                "runs), for the WAIL-against-GAIL row that 10 seeds left "
                                "undecided",
    "plain_obs_statistics.json": "Hopper and Walker2d's paper-protocol WAIL and GAIL cells on "
                                 "today's policy step for those tasks (plain observation-"
                                 "statistics updates), 10 seeds; BC trains no TRPO, so its "
                                 "cells are the ten-seed grids'",
    "humanoid_calibrated_budget.json": "Humanoid at 15M, above its calibrated budget (14.3M), "
                                       "today's policy step, 5 seeds",
    "hopper_ten_seeds.json": "Hopper's paper-protocol cells, the earlier policy step with "
                             "function-preserving statistics updates, 10 seeds (seeds 0-4 are "
                             "one_demo_five_seeds.json's runs)",
    "reacher_ten_seeds.json": "Reacher at its calibrated budget, today's policy step, 10 seeds "
                              "(seeds 0-4 are calibrated_budget.json's runs)",
    "classic_control_ten_seeds.json": "CartPole, Acrobot and MountainCar at the reduced grid's "
                                      "budgets and settings, 10 seeds",
    "walker_ten_seeds.json": "Walker2d's paper-protocol cells, the earlier policy step with "
                             "function-preserving statistics updates, 10 seeds",
    "calibrated_budget.json": "HalfCheetah, Reacher and Ant at the budgets calibrated on "
                              "TRPO's true-reward curves, Humanoid at the largest budget that "
                              "fitted while its calibration had not plateaued (3M), today's policy step, 5 "
                              "seeds",
    "one_demo_five_seeds.json": "Hopper and Walker2d, the earlier policy step with "
                                "function-preserving statistics updates, 5 seeds",
    "reduced.json": "every task at 1M steps (Humanoid 2M; classic control 0.2-0.5M), the earlier "
                    "MuJoCo policy step, 3 seeds",
}

#: Grids that change what the ground cost and the reward net see (the feature study,
#: ``studies/cost_feature_groups``): ``(summary, run folder, task, label)``. Their WAIL and GAIL
#: cells get rows of their own beside the task's default-feature rows; BC sees no cost, so the
#: comparison with BC takes the task's own BC cell.
FEATURE_GRIDS = (("contact_forces_left_out.json",
                  STUDIES / "cost_feature_groups" / "contact_forces_left_out_runs", "ant",
                  "contact forces left out of the cost"),
                 ("contact_forces_left_out.json",
                  STUDIES / "cost_feature_groups" / "contact_forces_left_out_runs", "humanoid",
                  "only qpos and qvel in the cost"))

#: Grids that re-ran another grid's runs with later code (same settings and seeds, so the same
#: run names): ``(re-run, original)``; the page says how many final scores came out identical.
RERUNS = (("classic_control_ten_seeds.json", "reduced.json"),)

#: "Approaches expert behaviour" (Sec. 5: "only one expert trajectory is sufficient for WAIL to
#: approach expert behavior"): a normalised score of at least 0.75. The paper's own lowest
#: one-demonstration WAIL score that its text counts as approaching is HalfCheetah's 0.787.
NEAR_EXPERT = 0.75

#: Every k-th pair of each trajectory, the paper's protocol (about 50 pairs per trajectory,
#: continuous/sweeps/reduced.toml); Reacher's 50-step trajectories are kept whole.
PROTOCOL_K = {"cartpole": 10, "acrobot": 2, "mountaincar": 2, "reacher": 1}
CLASSIC = ("cartpole", "acrobot", "mountaincar")
#: The hard half of the table: the tasks whose budgets come from the true-reward calibration.
HARD = ("halfcheetah", "ant", "humanoid", "reacher")
MUJOCO = ("hopper", "walker", "halfcheetah", "ant", "humanoid", "reacher")
TASK_ORDER = CLASSIC + MUJOCO

#: The policy-step benchmark's runs of TRPO on the true reward (``benchmarks.bench_trpo_vs_sb3``)
#: and the reproduction grid's true-reward cells: the references of the second scale.
RL_RUNS = "trpo_vs_sb3_runs"
RL_GRIDS = (("reduced_true_reward.json", "reduced_true_reward_runs"),)


# ------------------------------------------------------------------------------------- data
def _signature(config: dict) -> tuple | None:
    """The policy-step values of a stored config, fields added since at the values of the runs
    made before them (:func:`continuous.config.stored_config`, as ``continuous.sweep`` compares
    configs); ``None`` if it no longer fits ``TrainConfig``."""
    try:
        full = dataclasses.asdict(stored_config(config, drop_unknown=True))
    except (TypeError, ValueError):
        return None
    return tuple(full[k] for k in POLICY_STEP_FIELDS)


def _run_config(folder: str, run_dir: str) -> dict | None:
    p = RESULTS / folder / Path(run_dir).name / "config.json"
    if not p.exists():
        return None
    return json.loads(p.read_text()).get("config")


def grid_cells(grids=GRIDS) -> list[dict]:
    """Every finished cell of the grids: ``{grid, task, algo, demos, k, steps, runs, seeds,
    policy_step, planned}`` (``policy_step``: the :data:`POLICY_STEP_FIELDS` values of its runs,
    ``None`` for BC, which trains no TRPO; ``planned``: the cell's grid points, finished or
    not)."""
    cells: dict[tuple, dict] = {}
    for name, folder in grids:
        d = load(name)
        if d is None:
            continue
        keys = [(name, r["task"], r["algo"], r["demos"], r.get("demo_subsample", 1))
                for r in d["rows"]]
        planned = Counter(keys)  # every grid point of a cell, finished or not
        for key, r in zip(keys, d["rows"], strict=True):
            if r.get("status") != "ok" or r.get("normalized_score") is None:
                continue
            c = cells.setdefault(key, {"grid": name, "task": r["task"], "algo": r["algo"],
                                       "demos": r["demos"], "k": r.get("demo_subsample", 1),
                                       "steps": r.get("steps") or 0, "runs": [], "seeds": [],
                                       "wall_s": [], "policy_step": None,
                                       "planned": planned[key]})
            c["runs"].append(float(r["normalized_score"]))
            if r.get("wall_time_s"):
                c["wall_s"].append(float(r["wall_time_s"]))
            c["seeds"].append(int(r["seed"]))
            if r["algo"] != "bc" and c["policy_step"] is None:
                cfg = _run_config(folder, r["run_dir"])
                c["policy_step"] = _signature(cfg) if cfg else None
    return list(cells.values())


def rl_references() -> list[dict]:
    """TRPO on the true reward: ``{env_id, steps, policy_step, runs, source}`` per (task,
    settings, budget), from the policy-step benchmark's runs and the true-reward grid."""
    refs: dict[tuple, dict] = {}

    def add(env_id, steps, sig, score, source):
        key = (env_id, sig, int(round(steps, -4)))
        refs.setdefault(key, {"env_id": env_id, "steps": steps, "policy_step": sig,
                              "runs": [], "source": source})["runs"].append(float(score))

    run_dir = RESULTS / RL_RUNS
    for p in sorted(run_dir.glob("*.json")) if run_dir.exists() else []:
        d = json.loads(p.read_text())
        if d.get("impl") != "ours" or d.get("normalized_score") is None:
            continue
        add(d["env_id"], d["steps"], _signature(d["settings"]), d["normalized_score"],
            f"benchmarks/results/{RL_RUNS}/")
    for name, folder in RL_GRIDS:
        d = load(name)
        for r in (d or {}).get("rows", []):
            if r.get("status") != "ok" or r.get("normalized_score") is None:
                continue
            cfg = _run_config(folder, r["run_dir"])
            add(r["env_id"], r["steps"], _signature(cfg) if cfg else None,
                r["normalized_score"], f"benchmarks/results/{name}")
    return list(refs.values())


def calibration_curves() -> list[dict]:
    """The true-reward calibration runs (``studies/true_reward_calibration``): per run its
    policy step and smoothed deterministic curve, a reference at any budget it ran past."""
    d = load("true_reward_calibration.json")
    out = []
    for r in (d or {}).get("runs", []):
        cfg = _run_config("true_reward_calibration_runs", r["run"]) or _run_config(
            "in_progress/true_reward_calibration/runs", r["run"])
        out.append({"env_id": r["env_id"], "policy_step": _signature(cfg) if cfg else None,
                    "steps": r["steps"], "smoothed": r["smoothed"],
                    "plateaued": bool(r.get("plateaued"))})
    return out


#: How far past its end a calibration curve that has plateaued by its rule is read (at its
#: last smoothed point): Humanoid's stopped at 14.7M, and its cells run 15.0M (2 % further).
PLATEAU_REACH = 0.05


def rl_reference_for(cell: dict, refs: list[dict], curves: list[dict] = ()) -> dict | None:
    """The TRPO-on-the-true-reward runs with ``cell``'s policy step and budget (within 1 %);
    else a calibration curve of that policy step that ran past the budget, read at it (its
    smoothed deterministic 5-episode evaluations, one seed: ``{"runs": [value], "curve": True}``),
    or one that plateaued by its rule and ends less than :data:`PLATEAU_REACH` short of the
    budget, read at its last point (and ``curve_end``: its last step)."""
    if cell["policy_step"] is None or not cell["steps"]:
        return None
    for r in refs:
        if (r["env_id"] == ENV_IDS.get(cell["task"]) and r["policy_step"] == cell["policy_step"]
                and abs(r["steps"] - cell["steps"]) <= 0.01 * cell["steps"]):
            return r
    for c in curves:
        if (c["env_id"] != ENV_IDS.get(cell["task"]) or c["policy_step"] != cell["policy_step"]
                or not c["steps"]):
            continue
        if c["steps"][-1] >= cell["steps"]:
            i = int(np.searchsorted(c["steps"], cell["steps"]))
            return {"env_id": c["env_id"], "runs": [float(c["smoothed"][i])], "curve": True}
        if c.get("plateaued") and c["steps"][-1] * (1 + PLATEAU_REACH) >= cell["steps"]:
            return {"env_id": c["env_id"], "runs": [float(c["smoothed"][-1])], "curve": True,
                    "curve_end": float(c["steps"][-1])}
    return None


def _curve_text(ref: dict, short: bool = False) -> str:
    """Where a calibration curve's reference was read: at the cell's budget, or (``curve_end``)
    at the last point of a curve that plateaued short of it."""
    if "curve_end" not in ref:
        return ("calibration curve at this budget" if short else
                "its calibration curve (1 seed, smoothed) at this budget")
    end = f"{ref['curve_end'] / 1e6:.1f}M"
    return (f"calibration curve's plateau (it ends at {end})" if short else
            f"its calibration curve's plateau (1 seed, smoothed; the curve ends at {end}, "
            "short of this budget, after it had plateaued)")


def fresh_policy_reference(cell: dict, refs: list[dict]) -> dict | None:
    """The TRPO-on-the-true-reward runs at ``cell``'s budget (within 1 %) with the policy step
    that today's defaults give a run from a fresh policy on its task (``--algo rl``), where
    that step differs from ``cell``'s: on Hopper and Walker2d such a run takes a warm-up of its
    observation statistics (``obs_norm_warmup``) that an imitation run, whose BC initialisation
    sets them, does not. ``None`` where the two steps agree or no such run is committed."""
    env_id = ENV_IDS.get(cell["task"])
    if env_id is None or not cell["steps"]:
        return None
    sig = _signature(dataclasses.asdict(TrainConfig(env=env_id, algo="rl", reward_from="env")))
    if sig is None or sig == cell["policy_step"]:
        return None
    return next((r for r in refs if r["env_id"] == env_id and r["policy_step"] == sig
                 and abs(r["steps"] - cell["steps"]) <= 0.01 * cell["steps"]), None)


def one_cell(cells: list[dict], task: str, algo: str, demos: int = 1) -> dict | None:
    """The cell (task, algo, demos, the paper's protocol) with the most seeds over the grids."""
    k = PROTOCOL_K.get(task, 20)
    found = [c for c in cells if (c["task"], c["algo"], c["demos"], c["k"]) == (task, algo, demos, k)]
    order = {name: i for i, (name, _) in enumerate(GRIDS)}
    return min(found, key=lambda c: (-len(c["runs"]), order.get(c["grid"], 99)), default=None)


def cell_pair(cells: list[dict], task: str, a: str, b: str, demos: int = 1):
    """Cells of ``a`` and ``b`` from one grid, the grid whose smaller cell is the largest. BC
    trains no TRPO: for a grid without a BC cell of its own (one that re-runs WAIL and GAIL on
    another policy step), a BC ``b`` is the task's BC cell with the most seeds
    (:func:`one_cell`), whichever grid holds it."""
    k = PROTOCOL_K.get(task, 20)
    best = None
    bc = one_cell(cells, task, b, demos) if b == "bc" else None
    for i, (name, _) in enumerate(GRIDS):
        x = [c for c in cells if (c["grid"], c["task"], c["algo"], c["demos"], c["k"])
             == (name, task, a, demos, k)]
        y = [c for c in cells if (c["grid"], c["task"], c["algo"], c["demos"], c["k"])
             == (name, task, b, demos, k)] or ([bc] if bc else [])
        if x and y:
            score = (min(len(x[0]["runs"]), len(y[0]["runs"])), -i)
            if best is None or score > best[0]:
                best = (score, x[0], y[0])
    return (best[1], best[2]) if best else (None, None)


#: Seeds a one-cell claim needs at the least (the exact sign test reaches p < 0.05 at 5 of 5).
MIN_SEEDS = 5


def calibrated_budgets() -> dict[str, float | None]:
    """Task -> the imitation budget its true-reward calibration chose (the plateau capped at the
    expert, ``studies.true_reward_calibration``; ``None``: not settled yet); tasks without a
    calibration run are absent."""
    d = load("true_reward_calibration.json")
    return {r["env"]: r["imitation_budget"] if r["imitation_budget_settled"] else None
            for r in (d or {}).get("runs", [])}


#: the grid that runs the hard tasks' cells at (at least) their calibrated budgets
CALIBRATED_GRID = ROOT / "continuous" / "sweeps" / "calibrated_budget.toml"


def grid_budgets() -> dict[str, int]:
    """Task -> the steps :data:`CALIBRATED_GRID` runs it at (its ``per_task`` steps, else the
    grid's own); tasks not in the grid are absent."""
    doc = tomllib.loads(CALIBRATED_GRID.read_text())
    per = doc.get("per_task", {})
    return {t: int(per.get(t, {}).get("steps", doc.get("steps", 0))) for t in doc["tasks"]}


#: A finished run's wall time per step stands for another budget only near its own: a
#: learner's cost per step moves as its policy does (Humanoid's episodes lengthen, so fewer
#: resets), so a 3M run's time scaled to 15M was about half of what 15M runs measured.
NEAR_BUDGET = (0.95, 1.25)


def measured_rate(task: str, algo: str, steps: float) -> tuple[float, int] | None:
    """Seconds per environment step of ``task``'s finished ``algo`` runs at about ``steps``
    (their budget within :data:`NEAR_BUDGET` times it), in the grids of :data:`GRIDS`, and
    the budget they ran: from the cell with the most timed runs; ``None`` where none ran there."""
    lo, hi = NEAR_BUDGET
    near = [c for c in grid_cells() if c["task"] == task and c["algo"] == algo
            and c.get("wall_s") and c["steps"] and lo * steps <= c["steps"] <= hi * steps]
    if not near:
        return None
    c = max(near, key=lambda c: len(c["wall_s"]))
    return float(np.mean(c["wall_s"])) / c["steps"], int(c["steps"])


def _cpu_hours(cells: list[dict], steps: float | None, runs: int) -> str:
    """About how long ``runs`` more runs of each cell's learner take at ``steps`` (``None``:
    the cell's own budget), one core each: at the wall time per step of finished runs near
    that budget (:func:`measured_rate`) where there are any, else the cell's own runs' mean
    wall time scaled linearly by the budget, and the text says which."""
    total, how = 0.0, []  # how: (learner, each phrase) of the cells scaled to ``steps``
    for c in cells:
        if not c.get("wall_s") or (c["algo"] != "bc" and not c["steps"]):
            return ""
        own = float(np.mean(c["wall_s"]))
        if c["algo"] == "bc" or steps is None or abs(steps / c["steps"] - 1) < 0.01:
            total += runs * own
            continue
        m = measured_rate(c["task"], c["algo"], steps)
        if m is not None:
            total += runs * m[0] * steps
            how.append((c["algo"], f"at the wall time of the {m[1] / 1e6:.1f}M runs"))
        else:
            total += runs * own * steps / c["steps"]
            how.append((c["algo"], f"scaled linearly from the {c['steps'] / 1e6:.1f}M runs"))
    if total < 180:
        return ", a few CPU-minutes"
    if len({h for _, h in how}) == 1:  # one way for every learner: said once
        note = f" ({how[0][1]})"
    else:
        note = f" ({'; '.join(f'{NAMES.get(a, a)} {h}' for a, h in how)})" if how else ""
    return f", ~{total / 3600:.1f} CPU-h" + note


def to_decide(cells: list[dict], verdict: str, n: int, plan: dict | None = None) -> str:
    """What would let an undecided row decide: for the MuJoCo tasks whose true-reward
    calibration chose a budget above the cells' (or is still running, or not started), runs at
    that budget; otherwise at least :data:`MIN_SEEDS` seeds per learner; at enough seeds, how
    many the runs' own difference would need (:func:`seeds_needed` of ``plan``, the row's runs:
    ``{"x": runs, "y": runs}`` or ``{"x": runs, "threshold": t}``). Decided rows: empty."""
    if verdict not in ("undecided", "not run") or not cells:
        return ""
    task = cells[0]["task"]
    trained = [c for c in cells if c["algo"] != "bc"]
    budgets = calibrated_budgets()
    if task in HARD and trained:
        steps = max(c["steps"] for c in trained)
        if task not in budgets:
            return "runs at the budget TRPO's true-reward calibration will set (not started)"
        b = budgets[task]
        if b is None:
            run_at = grid_budgets().get(task)
            if run_at is None or steps < 0.99 * run_at:
                return "runs at the budget TRPO's true-reward calibration will set (running)"
            # the calibration has not plateaued, and the grid runs the task at the largest
            # budget that fits: more seeds there, and a longer budget only as far as TRPO rises
            more = max(MIN_SEEDS - n, 0)
            return ((f"{more} more seed{'s' if more > 1 else ''} per learner at "
                     f"{run_at / 1e6:.1f}M" + _cpu_hours(cells, run_at, more) + "; " if more else "")
                    + f"{run_at / 1e6:.1f}M is the largest budget that fits "
                    f"(`{CALIBRATED_GRID.name}`); TRPO's true-reward curve had not plateaued when "
                    "its calibration stopped, so a longer budget may decide more")
        if steps < 0.99 * b:
            run_at = grid_budgets().get(task, b)
            if run_at < 0.99 * b:
                run_at = b
            where = ("" if run_at <= 1.01 * b else
                     f" ({run_at / 1e6:.1f}M in `{CALIBRATED_GRID.name}`)")
            return (f"{MIN_SEEDS} seeds per learner at the calibrated budget {b / 1e6:.1f}M"
                    + where + _cpu_hours(cells, run_at, MIN_SEEDS))
    if n < MIN_SEEDS:
        more = MIN_SEEDS - n
        return (f"{more} more seed{'s' if more > 1 else ''} per learner"
                + _cpu_hours(cells, None, more))
    return seeds_needed(plan, n, lambda m: _cpu_hours(cells, None, m - n))


def seeds_needed(plan: dict | None, n: int,
                 cost: Callable[[int], str] = lambda m: "") -> str:
    """What an undecided row at ``n`` seeds (enough to decide) would need: the seeds per
    learner at which the rule decides in 80 % of resamples of its runs
    (:func:`report.statistics.seeds_to_decide`, ``plan``: its keyword arguments), if the runs'
    difference holds, with ``cost(m)`` (e.g. its CPU-hours); without a plan, or past the
    largest size tried, only "more"."""
    ladder = [m for m in S.SEED_LADDER if m > n]
    if not plan or not ladder:
        return f"more seeds than {n} (the runs overlap)"
    m = S.seeds_to_decide(**plan, ladder=ladder)
    if m is None:
        return (f"more than {ladder[-1]} seeds per learner at the runs' difference (they "
                "may not differ at all)")
    return f"about {m} seeds per learner, if the runs' difference holds (power 0.8){cost(m)}"


def interim(*cells: dict) -> str:
    """For a row read from cells whose grid has not finished them (fewer runs than ``planned``):
    "interim: n of N planned seeds" (the fewest of the cells), since a verdict read before a
    grid reaches its planned size is a look at the data that the final one may overturn;
    else empty."""
    short = [(len(c["runs"]), c["planned"]) for c in cells if c.get("planned", 0) > len(c["runs"])]
    if not short:
        return ""
    n, planned = min(short)
    return f"interim: {n} of {planned} planned seeds"


# ----------------------------------------------------------------------------------- claims
def _interval(d: dict) -> str:
    return f"{f(d['estimate'])} [{f(d['low'])}, {f(d['high'])}]"


def _budget(cell: dict) -> str:
    if cell["algo"] == "bc":
        return "no environment steps"
    paper = paper_budget(cell["task"], cell["algo"])
    return f"{cell['steps'] / 1e6:.1f}M ({cell['steps'] / paper:.0%} of the paper's {paper / 1e6:g}M)"


def _where(cell: dict) -> str:
    return f"`{cell['grid']}`, seeds {', '.join(map(str, sorted(cell['seeds'])))}"


def threshold_row(claim: str, cell: dict | None, task: str, algo: str, want: str,
                  ref: dict | None = None, fresh: dict | None = None) -> dict:
    """A one-cell claim: ``want`` is 'above' (the claim: the cell is near the expert) or
    'below' (the claim: it is not). ``ref``: TRPO on the true reward at the cell's policy step
    and budget (:func:`rl_reference_for`); where it is itself below the threshold the evidence
    says so: then the threshold asks more than the policy step gets from the true reward
    (``fresh``, :func:`fresh_policy_reference`: and what TRPO at today's defaults for a run from
    a fresh policy reaches, where that differs)."""
    row = {"claim": claim, "task": task, "what": f"{NAMES[algo]}, 1 demonstration"}
    if cell is None:
        return row | {"verdict": "not run", "evidence": "—", "budget": "—", "source": "—", "n": 0}
    r = S.against(cell["runs"], NEAR_EXPERT)
    verdict = ("undecided" if r["verdict"] == "undecided" else
               "confirmed" if r["verdict"] == want else "refuted")
    p = r["p_above"] if want == "above" else r["p_below"]
    return row | {"verdict": verdict, "n": len(cell["runs"]), "budget": _budget(cell),
                  "interim": interim(cell),
                  "decide": to_decide([cell], verdict, len(cell["runs"]),
                                      {"x": cell["runs"], "threshold": NEAR_EXPERT}),
                  "source": _where(cell),
                  "evidence": f"mean {_interval(r['mean'])}; {sum(np.asarray(cell['runs']) > NEAR_EXPERT)} "
                              f"of {len(cell['runs'])} runs above {NEAR_EXPERT}, sign test "
                              f"(claim: {want}) p = {f(p)}" + _ceiling(ref, fresh)}


def _ceiling(ref: dict | None, fresh: dict | None = None) -> str:
    if ref is None or np.mean(ref["runs"]) >= NEAR_EXPERT:
        return ""
    warm = ""
    if fresh is not None:
        n = len(fresh["runs"])
        warmed = (f"{f(float(np.mean(fresh['runs'])))} with the warm-up of the observation "
                  f"statistics that today's defaults give such a run, "
                  f"{n} seed{'s' if n > 1 else ''}")
        if np.mean(fresh["runs"]) >= NEAR_EXPERT:
            return (f"; TRPO on the true reward reaches only {f(float(np.mean(ref['runs'])))} "
                    "at this budget from a random policy at the imitation runs' policy step, "
                    f"but {warmed}: the threshold is within what TRPO gets from the true reward "
                    "when its first statistics are set, as BC sets the imitation runs'")
        warm = f" ({warmed})"
    return (f"; TRPO on the true reward itself reaches only {f(float(np.mean(ref['runs'])))} "
            "at this budget from a random policy at the imitation runs' policy step" + warm
            + ", so on this expert's scale the threshold asks more than the policy step gets "
            "from the true reward: the row on TRPO's scale tests the imitation")


def reference_level(ref: dict) -> float:
    """What a cell is divided by on the scale of a TRPO expert: TRPO's mean on the true reward,
    or the expert's 1 where TRPO passes it (a TRPO expert better than ours would not be the
    demonstrator)."""
    return min(float(np.mean(ref["runs"])), 1.0)


def relative_row(claim: str, cell: dict | None, ref: dict | None, task: str,
                 fresh: dict | None = None) -> dict:
    """A one-cell claim on the scale of a TRPO expert: the cell's runs divided by TRPO's mean
    on the true reward with the same policy step and budget (:func:`rl_reference_for`), or by
    the expert's 1 where TRPO passes the expert (the demonstrations show no more than their
    demonstrator), near it (the claim) when the ratio is at least :data:`NEAR_EXPERT`. The
    reference's own seed spread is not in the interval (one calibration seed, or a few
    benchmark seeds). ``fresh`` (:func:`fresh_policy_reference`): TRPO at today's defaults for
    a run from a fresh policy, where its policy step differs; the evidence then gives the ratio
    and verdict against it too (the row's verdict stays the same-step one)."""
    row = {"claim": claim, "task": task, "what": "WAIL / TRPO on the true reward"}
    if cell is None or ref is None or np.mean(ref["runs"]) <= 0:
        why = "not run" if cell is None else "no TRPO reference"
        decide = "" if cell is None else "TRPO on the true reward with this policy step and budget"
        return row | {"verdict": why, "evidence": "—", "budget": "—", "source": "—", "n": 0,
                      "decide": decide}
    trpo, base = float(np.mean(ref["runs"])), reference_level(ref)
    ratios, r, verdict = _ratio_verdict(cell, ref)
    below = r["verdict"] == "below" or (r["verdict"] == "undecided"
                                        and r["mean"]["estimate"] < NEAR_EXPERT)
    p = r["p_below"] if below else r["p_above"]
    where = (_curve_text(ref) if ref.get("curve") else
             f"{len(ref['runs'])} seed{'s' if len(ref['runs']) > 1 else ''}")
    return row | {"verdict": verdict, "n": len(ratios), "budget": _budget(cell),
                  "interim": interim(cell),
                  "decide": to_decide([cell], verdict, len(ratios),
                                      {"x": ratios, "threshold": NEAR_EXPERT}),
                  "source": _where(cell),
                  "evidence": f"ratio {_interval(r['mean'])} (TRPO {f(trpo)}, {where}"
                              + ("; above the expert, so divided by the expert's 1"
                                 if trpo > base else "") + "); "
                              f"{int(np.sum(ratios > NEAR_EXPERT))} of {len(ratios)} runs above "
                              f"{NEAR_EXPERT}, sign test ({'below' if below else 'above'}) "
                              f"p = {f(p)}" + _fresh_text(cell, fresh)}


def _ratio_verdict(cell: dict, ref: dict) -> tuple[np.ndarray, dict, str]:
    """``cell``'s runs over :func:`reference_level` of ``ref``, :func:`report.statistics.against`
    of them at :data:`NEAR_EXPERT`, and its verdict in the table's words."""
    ratios = np.asarray(cell["runs"]) / reference_level(ref)
    r = S.against(ratios, NEAR_EXPERT)
    return ratios, r, {"above": "confirmed", "below": "refuted"}.get(r["verdict"], "undecided")


def _fresh_text(cell: dict, fresh: dict | None) -> str:
    """The evidence's clause on :func:`fresh_policy_reference`'s TRPO: its mean and seeds, the
    ratio against it with its interval, and the verdict the row would have against it."""
    if fresh is None or np.mean(fresh["runs"]) <= 0:
        return ""
    trpo = float(np.mean(fresh["runs"]))
    _, r, verdict = _ratio_verdict(cell, fresh)
    n = len(fresh["runs"])
    return (f"; against TRPO at today's defaults for a run from a fresh policy (a warm-up of "
            f"the observation statistics, which BC gives the imitation runs: {f(trpo)}, {n} "
            f"seed{'s' if n > 1 else ''}) the ratio is {_interval(r['mean'])}, {verdict}")


def compare_row(claim: str, x: dict | None, y: dict | None, task: str) -> dict:
    """X ahead of Y (the claim) against the runs of one grid."""
    if x is None or y is None:
        what = "1 demonstration"
        return {"claim": claim, "task": task, "what": what, "verdict": "not run", "evidence": "—",
                "budget": "—", "source": "—", "n": 0}
    c = S.compare(x["runs"], y["runs"])
    diff = S.interval_estimate("mean_difference", np.asarray(x["runs"]), np.asarray(y["runs"]))
    verdict = {"x": "confirmed", "y": "refuted"}.get(c["verdict"], "undecided")
    return {"claim": claim, "task": task,
            "what": f"{NAMES[x['algo']]} {f(float(np.mean(x['runs'])))} against "
                    f"{NAMES[y['algo']]} {f(float(np.mean(y['runs'])))}",
            "verdict": verdict, "n": min(len(x["runs"]), len(y["runs"])),
            "interim": interim(x, y),
            "decide": to_decide([x, y], verdict, min(len(x["runs"]), len(y["runs"])),
                                {"x": x["runs"], "y": y["runs"]}),
            "budget": _budget(x), "source": f"{_where(x)} / {len(y['runs'])} seeds",
            "evidence": f"P({NAMES[x['algo']]} > {NAMES[y['algo']]}) "
                        f"{_interval(c['p_improvement'])}, Mann–Whitney p = "
                        f"{f(c['mannwhitney_p'][0])}; difference of means {_interval(diff.as_dict())}"}


def _surface_budget(runs: list[dict], env: str, folder: str) -> str:
    """The training budget of a reward-surface group, read from its runs' ``results.json``
    (``steps``); "the runs' budget" where a run folder is not in this checkout, and each
    budget named where the group's runs differ."""
    # each run once: a run drawn on two PCA planes stands twice in ``runs``
    paths = {ROOT / r.get("run_dir", "") / "results.json" for r in runs
             if r["env_id"] == env and Path(r.get("run_dir", "")).parent.name == folder}
    if not paths or not all(p.is_file() for p in paths):
        return "the runs' budget"
    steps = {json.loads(p.read_text())["steps"] for p in paths}
    return ", ".join(f"{s / 1e6:.1f}M" for s in sorted(steps))


def _grid_rank(folder: str) -> int:
    """Position of a run folder's grid in :data:`GRIDS` (newest first); folders of no grid
    (benchmark and study runs) after every grid."""
    names = [folder_name for _, folder_name in GRIDS]
    return names.index(folder) if folder in names else len(names)


def surface_groups(runs: list[dict]) -> dict[tuple, tuple[list, list[tuple[str, int]]]]:
    """The reward-surface groups of the raw plane that the table reads, by the rule of the
    grid cells: per (task, N, every k-th pair), the run folder with the most paired seeds (a
    tie: the newer grid of :data:`GRIDS`). Returns ``{(env, N, k, pca, folder): (pairs,
    [(other folder, its seeds), ...])}``, the others being the groups of the same setting
    that it supersedes."""
    by_setting: dict[tuple, list[tuple[tuple, list]]] = {}
    for key, pairs in surface_pairs(runs).items():
        env, n, k, pca, _ = key
        if pca == "raw":  # another plane: another [0, 1] scale of the same runs
            by_setting.setdefault((env, n, k), []).append((key, pairs))
    out = {}
    for groups in by_setting.values():
        groups.sort(key=lambda g: (-len(g[1]), _grid_rank(g[0][4])))
        (key, pairs), rest = groups[0], groups[1:]
        out[key] = (pairs, [(g[0][4], len(g[1])) for g in rest])
    return dict(sorted(out.items()))


def surface_rows(claim: str) -> list[dict]:
    """WAIL's reward surface smoother than GAIL's: per (task, N, every k-th pair) from the
    grid with the most seeds (:func:`surface_groups`), the paired per-seed differences GAIL
    p95 − WAIL p95 on the picture's [0, 1] scale, against 0."""
    runs = [r for name in SURFACE_FILES for r in (load(name) or {}).get("runs", [])]
    own = surface_pairs(runs, "lipschitz")  # the rewards' own scales, for the evidence
    rows = []
    for (env, n, k, pca, folder), (pairs, others) in surface_groups(runs).items():
        lower = sum(w < g for _, w, g in own[(env, n, k, pca, folder)])
        d = [g - w for _, w, g in pairs]
        r = S.against(d, 0.0)
        verdict = {"above": "confirmed", "below": "refuted"}.get(r["verdict"], "undecided")
        p = r["p_above"] if r["verdict"] != "below" else r["p_below"]
        rows.append({"claim": claim, "task": env.split("-")[0],
                     "what": f"N = {n}, every {k}th pair" if k > 1 else f"N = {n}, all pairs",
                     "verdict": verdict, "n": len(pairs),
                     "budget": _surface_budget(runs, env, folder),
                     "plan": {"x": d, "threshold": 0.0},
                     "source": f"runs of `{folder}`, seeds {', '.join(str(s) for s, _, _ in pairs)}"
                               + "".join(f"; read instead of `{o}` ({m} seed{'s' if m > 1 else ''})"
                                         for o, m in others),
                     "evidence": f"GAIL − WAIL Lipschitz p95 {_interval(r['mean'])}; WAIL's the "
                                 f"smoother in {sum(x > 0 for x in d)} of {len(d)} seeds, sign "
                                 f"test p = {f(p)} (on the rewards' own scales, which do not "
                                 f"compare, WAIL's p95 is the lower in {lower} of {len(d)})"})
    return rows


def transfer_rows(claim: str, against: str = "survival") -> list[dict]:
    """A fresh policy trained on WAIL's frozen reward beats one trained on ``against``: the
    survival reward alone (the part of the reward that is not the gait) or GAIL's frozen −log D
    (the paper: GAIL's reward "becomes constant"), per task and source set."""
    # (the row's words, the evidence's words) for the reward compared with
    other, short = {"survival": ("survival only", "survival"),
                    "gail": ("frozen GAIL", "frozen GAIL")}[against]
    results = {name: load(name) for name, *_ in TRANSFER_FILES}  # each file read once
    # the seeds per task of the later set, which an undecided row of the first set points at
    later_n = {}
    for c in (results[TRANSFER_FILES[1][0]] or {"cells": []})["cells"]:
        later_n[c["task"]] = max(later_n.get(c["task"], 0), len(c["runs"]))
    rows = []
    for name, _, _, label in TRANSFER_FILES:
        d = results[name]
        if d is None:
            continue
        for pair in frozen_comparisons(d):
            task, w, s = pair["task"], pair["a"], pair["b"]
            if pair["reward"] != "wail" or pair["reference"] != against or not w or not s:
                continue
            c = S.compare(w, s)
            verdict = {"x": "confirmed", "y": "refuted"}.get(c["verdict"], "undecided")
            rows.append({"claim": claim, "task": TASK_NAMES.get(task, task),
                         "what": f"frozen WAIL {f(float(np.mean(w)))} against {other} "
                                 f"{f(float(np.mean(s)))} ({label})",
                         "verdict": verdict, "n": min(len(w), len(s)),
                         "plan": {"x": w, "y": s},
                         "budget": f"{d.get('steps', 0) / 1e6:.1f}M",
                         "source": f"`studies/reward_transfer/{name}`",
                         "evidence": f"P(frozen WAIL > {short}) {_interval(c['p_improvement'])}, "
                                     f"Mann–Whitney p = {f(c['mannwhitney_p'][0])}"})
            if name == "reward_transfer.json" and verdict == "undecided":
                # its source benchmarks ran seeds 0-2 only: more seeds come from the other set
                n = later_n.get(task)
                rows[-1]["decide"] = (f"its source runs have 3 seeds; {n or 'more'}: the rewards "
                                      "of the 16x128 policy step (`python -m studies.reward_transfer "
                                      "--sources paper_protocol`)")
    return rows


CLAIMS = {
    "one_demo": "One demonstration suffices for WAIL to approach expert behaviour, on every task",
    "one_demo_trpo": "One demonstration suffices, on the scale of a TRPO expert (as the "
                     "paper's): WAIL's score over TRPO's on the true reward at the same policy "
                     "step and budget (over the expert's where TRPO passes it)",
    "wail_gail": "WAIL ahead of GAIL with one demonstration",
    "wail_bc": "WAIL ahead of BC with one demonstration",
    "classic": "Classic control: all three methods near the expert with one demonstration",
    "bc_fails": "BC cannot imitate from one demonstration's subsampled pairs (MuJoCo but Reacher)",
    "reacher": "Reacher: BC near the expert, GAIL not, with one demonstration",
    "smooth": "WAIL's reward surface is smoother than GAIL's (Fig. 3)",
    "transfer": "WAIL's reward is a proper reward: it trains a fresh policy beyond survival",
    "transfer_gail": "WAIL's reward stays a reward, GAIL's does not (\"becomes constant\"): "
                     "frozen, WAIL's trains a fresh policy further than GAIL's",
}


def feature_cells() -> list[tuple[str, str, list[dict]]]:
    """``(task, label, cells)`` of every grid of :data:`FEATURE_GRIDS` that has finished runs
    of its task (:func:`grid_cells` of that grid alone)."""
    grids = {(name, folder): grid_cells(((name, folder),)) for name, folder, _, _ in FEATURE_GRIDS}
    out = []
    for name, folder, task, label in FEATURE_GRIDS:
        cells = [c for c in grids[name, folder] if c["task"] == task]
        if cells:
            out.append((task, label, cells))
    return out


def decision_rows(cells: list[dict], refs: list[dict] = (), curves: list[dict] = (),
                  variants: list[tuple[str, str, list[dict]]] = ()) -> list[dict]:
    """Every row of the decision table, claim by claim (``refs``, ``curves``: the TRPO
    references of :func:`rl_references` and :func:`calibration_curves`; ``variants``: the
    cells of :func:`feature_cells`, whose WAIL rows follow their task's, labelled)."""
    rows = []
    wail = {t: one_cell(cells, t, "wail") for t in TASK_ORDER}
    ref = {t: rl_reference_for(c, list(refs), list(curves)) if c else None
           for t, c in wail.items()}
    fresh = {t: fresh_policy_reference(c, list(refs)) if c else None for t, c in wail.items()}
    # (task, row label, cells, WAIL cell, its TRPO reference) of each variant with a WAIL cell
    alt = [(t, f"{TASK_NAMES[t]}, {label}", vc, w, rl_reference_for(w, list(refs), list(curves)))
           for t, label, vc in variants if (w := one_cell(vc, t, "wail"))]
    for t in TASK_ORDER:
        rows.append(threshold_row(CLAIMS["one_demo"], wail[t], TASK_NAMES[t], "wail", "above",
                                  ref[t], fresh[t]))
        rows += [threshold_row(CLAIMS["one_demo"], w, name, "wail", "above", r)
                 for vt, name, _, w, r in alt if vt == t]
    for t in MUJOCO:
        rows.append(relative_row(CLAIMS["one_demo_trpo"], wail[t], ref[t], TASK_NAMES[t],
                                 fresh[t]))
        rows += [relative_row(CLAIMS["one_demo_trpo"], w, r, name)
                 for vt, name, _, w, r in alt if vt == t]
    for key, other in (("wail_gail", "gail"), ("wail_bc", "bc")):
        for t in TASK_ORDER:
            x, y = cell_pair(cells, t, "wail", other)
            rows.append(compare_row(CLAIMS[key], x, y, TASK_NAMES[t]))
            for vt, name, vc, w, _ in alt:
                # BC sees no cost: its cell is the task's own
                y = one_cell(cells, t, "bc") if other == "bc" else one_cell(vc, t, other)
                if vt == t and y:
                    rows.append(compare_row(CLAIMS[key], w, y, name))
    for t in CLASSIC:
        for a in ("gail", "bc"):
            rows.append(threshold_row(CLAIMS["classic"], one_cell(cells, t, a), TASK_NAMES[t],
                                      a, "above"))
    for t in MUJOCO[:-1]:
        rows.append(threshold_row(CLAIMS["bc_fails"], one_cell(cells, t, "bc"), TASK_NAMES[t],
                                  "bc", "below"))
    rows.append(threshold_row(CLAIMS["reacher"], one_cell(cells, "reacher", "bc"), "Reacher",
                              "bc", "above"))
    rows.append(threshold_row(CLAIMS["reacher"], one_cell(cells, "reacher", "gail"), "Reacher",
                              "gail", "below"))
    rows += surface_rows(CLAIMS["smooth"])
    rows += transfer_rows(CLAIMS["transfer"])
    rows += transfer_rows(CLAIMS["transfer_gail"], against="gail")
    return rows


def rerun_lines() -> list[str]:
    """For each pair of :data:`RERUNS`: the runs both grids finished (matched by run name) and
    how many final normalised scores are identical, with the largest difference."""
    out = []
    for again, first in RERUNS:
        a, b = load(again), load(first)
        if not a or not b:
            continue
        def scores(d):
            return {Path(r["run_dir"]).name: float(r["normalized_score"]) for r in d["rows"]
                    if r.get("status") == "ok" and r.get("normalized_score") is not None}
        sa, sb = scores(a), scores(b)
        both = sorted(set(sa) & set(sb))
        if not both:
            continue
        diff = [abs(sa[n] - sb[n]) for n in both]
        out.append(f"- `{again}` re-ran {len(both)} finished runs of `{first}` (same settings "
                   f"and seeds) with later code: {sum(d == 0 for d in diff)} of {len(both)} "
                   f"final scores identical, largest difference {f(max(diff))}.")
    return out


# ------------------------------------------------------------------------------------- page
def default_decide(row: dict) -> str:
    """The last column for rows without cells of a grid (surfaces, transfer): seeds only."""
    if row["verdict"] not in ("undecided", "not run"):
        return ""
    if row["n"] < MIN_SEEDS:
        more = MIN_SEEDS - row["n"]
        return f"{more} more seed{'s' if more > 1 else ''}"
    return seeds_needed(row.get("plan"), row["n"])


def _counts(rows: list[dict]) -> str:
    out = []
    for v in ("confirmed", "refuted", "undecided", "not run", "no TRPO reference"):
        n = sum(r["verdict"] == v for r in rows)
        early = sum(r["verdict"] == v and bool(r.get("interim")) for r in rows)
        if n:
            out.append(f"{v} {n}" + (f" ({early} of them interim)" if early else ""))
    return ", ".join(out)


def without_copies(cells: list[dict]) -> list[dict]:
    """``cells`` less every cell whose runs (seed and score) are all in another grid's cell with
    the same task, learner, data, budget and policy step: a grid that extends another with more
    seeds starts from copies of its runs, and a re-run that came out identical is the same
    evidence. Equal sets keep the grid first in :data:`GRIDS`."""
    order = {name: i for i, (name, _) in enumerate(GRIDS)}
    return copies_removed(
        cells, cell=lambda c: (c["task"], c["algo"], c["demos"], c["k"], c["steps"],
                               c["policy_step"]),
        runs=lambda c: set(zip(c["seeds"], c["runs"], strict=True)),
        rank=lambda c: order.get(c["grid"], 99))


def two_scales(cells: list[dict], refs: list[dict], curves: list[dict] = ()) -> list[str]:
    """Every one-demonstration cell of the paper's protocol (a grid's copies of another's runs
    once, :func:`without_copies`): mean and IQM with intervals, and the mean relative to TRPO on
    the true reward at the same budget and policy step."""
    cells = without_copies(cells)
    out = ["| task | learner | grid, seeds | budget | mean [95 % CI] | IQM [95 % CI] | TRPO on the "
           "true reward (same step, budget): seeds, mean | imitation / min(TRPO, expert) | paper |",
           "|---|---|---|---|---|---|---|---|---|"]
    for t in TASK_ORDER:
        for a in ("wail", "gail", "bc"):
            k = PROTOCOL_K.get(t, 20)
            for c in sorted((c for c in cells if (c["task"], c["algo"], c["demos"], c["k"])
                             == (t, a, 1, k)), key=lambda c: c["grid"]):
                s = S.cell_summary(c["runs"])
                ref = rl_reference_for(c, refs, curves)
                rl = ("—" if not ref else
                      f"{_curve_text(ref, short=True)}, {f(ref['runs'][0])}" if ref.get("curve")
                      else f"{len(ref['runs'])}, {f(float(np.mean(ref['runs'])))}")
                ratio = (f(float(np.mean(c["runs"]) / reference_level(ref)))
                         if ref and np.mean(ref["runs"]) > 0 else "—")
                out.append(f"| {TASK_NAMES[t]} | {NAMES[a]} | {_where(c)} | {_budget(c)} | "
                           f"{_interval(s['mean'])} | {_interval(s['iqm'])} | {rl} | {ratio} | "
                           f"{f(paper_normalized(t, a, 1).mean)} |")
    return out


def aggregates(cells: list[dict]) -> list[str]:
    """Over the MuJoCo tasks: P(WAIL > GAIL), P(WAIL > BC) with intervals (the cells of one
    grid per task, as in the table) and the performance profiles."""
    out = []
    for other in ("gail", "bc"):
        xs, ys = {}, {}
        for t in MUJOCO:
            x, y = cell_pair(cells, t, "wail", other)
            if x and y:
                xs[t], ys[t] = x["runs"], y["runs"]
        if xs:
            ci = S.interval_estimate("p_improvement", [np.asarray(xs[t]) for t in xs],
                                     [np.asarray(ys[t]) for t in xs])
            out.append(f"- P(WAIL > {NAMES[other]}) over the {len(xs)} MuJoCo tasks, one "
                       f"demonstration: **{_interval(ci.as_dict())}** (tasks "
                       f"{', '.join(TASK_NAMES[t] for t in xs)})")
    taus = (0.25, 0.5, 0.75, 0.9)
    out.append("\nPerformance profiles over the MuJoCo tasks (fraction of runs with a normalised "
               "score above τ, averaged over tasks; each task's cell as in the table above):\n")
    out.append("| learner | tasks | " + " | ".join(f"τ = {t}" for t in taus) + " |")
    out.append("|---|---|" + "---|" * len(taus))
    for a in ("wail", "gail", "bc"):
        got = [one_cell(cells, t, a) for t in MUJOCO]
        got = [c for c in got if c]
        if got:
            prof = S.performance_profile([np.asarray(c["runs"]) for c in got], taus)
            out.append(f"| {NAMES[a]} | {len(got)} | " + " | ".join(f(float(v), 2) for v in prof)
                       + " |")
    return out


def grid_progress(table: dict) -> str:
    """For a grid table some of whose points have not finished: how many runs per learner
    have, e.g. ``" (so far finished: WAIL 1 of 5, GAIL 1 of 5, BC 5 of 5)"``; else empty."""
    rows = table.get("rows", [])
    if all(r.get("status") == "ok" for r in rows):
        return ""
    done: dict[str, list[int]] = {}
    for r in rows:
        d = done.setdefault(r["algo"], [0, 0])
        d[0] += r.get("status") == "ok"
        d[1] += 1
    return (" (so far finished: " + ", ".join(f"{NAMES.get(a, a)} {k} of {n}"
                                               for a, (k, n) in done.items()) + ")")


def build_page() -> str:
    """docs/results/decisions.md."""
    cells = grid_cells()
    refs, curves = rl_references(), calibration_curves()
    variants = feature_cells()
    rows = decision_rows(cells, refs, curves, variants)
    out = ["# The paper's claims, decided\n", "[← results](index.md)\n",
           "Each claim of the paper's Sec. 5 (and its Sec. 4 and conclusion's: WAIL's potential "
           "a proper reward, GAIL's not), per task: **confirmed**, "
           "**refuted** or **undecided**, with the budget, the seeds, the interval and the test. "
           "Computed by `python -m report` (`report/decisions.py`) from committed JSON: the "
           "reproduction grids in `benchmarks/results/` ("
           + "; ".join(f"`{name}`: {GRID_TEXT[name]}{grid_progress(load(name))}"
                       for name, _ in GRIDS if load(name))
           + "; a cell is read from the grid with the most seeds, a comparison from one grid), "
           + "".join(f"`studies/cost_feature_groups/{vc[0]['grid']}` (the {TASK_NAMES[t]} cells "
                     f"with {label}: rows of their own, labelled; BC sees no cost, so WAIL there "
                     f"is compared with the task's own BC cell), "
                     for t, label, vc in variants)
           + "the reward-surface files (per task and protocol, likewise the runs of the grid "
           "with the most paired seeds; the row names the groups it is read instead of) and the "
           "reward-transfer files in `studies/reward_transfer/`.\n",
           f"**Rules.** Near the expert means a normalised score ≥ {NEAR_EXPERT} (the paper's own "
           "lowest one-demonstration WAIL score it calls approaching the expert is HalfCheetah's "
           "0.787). On the scale of a TRPO expert, WAIL's runs are divided by what TRPO learns "
           "from the true reward with the same policy step and budget (the paper's experts are "
           "TRPO agents, and its imitation runs use their TRPO settings; ours are SAC agents "
           "that TRPO may never reach), with the same threshold; where TRPO passes our expert, "
           "the reference is the expert (1): the demonstrations cannot show more than "
           "their demonstrator does. The reference's own seed spread is not in that interval. A one-cell claim is decided when the 95 % bootstrap interval of the mean and the "
           "exact one-sided sign test (p < 0.05) agree, which takes at least 5 seeds on one side; "
           "a comparison when the interval of P(X > Y) excludes 1/2 and the exact Mann–Whitney "
           "test rejects at 5 % (never at 3 seeds against 3; "
           "[statistics](statistics.md)). \"Refuted\" is the opposite decided, not a failure to "
           "decide; level learners stay undecided. A claim is never stronger than its interval: "
           f"{sum(0 < r['n'] < MIN_SEEDS for r in rows)} of the rows below rest on fewer than "
           f"{MIN_SEEDS} seeds and cannot be more than undecided. **What would decide** an "
           "undecided row with enough seeds: the seeds per learner at which the rule decides "
           "with probability 0.8 when the row's runs are taken as the truth (resampled with "
           "replacement; `report.statistics.seeds_to_decide`: for a comparison its exact "
           "Mann–Whitney test, the stricter half; for one cell the sign test and the mean's "
           "interval), with the CPU-hours from the runs' wall time: a plan that holds only if "
           "the measured difference is the true one. A verdict marked **interim** is read "
           "from a grid that has not yet finished the seeds it plans: a look before the end, "
           "and looking at every stage raises the chance of a false call above the rule's 5 %, "
           "so the verdict at the planned size is the one that counts.\n",
           f"**Count:** {_counts(rows)} (of {len(rows)} rows).\n",
           "| claim | task | cell | verdict | seeds | budget | evidence | runs | what would decide it |",
           "|---|---|---|---|---|---|---|---|---|"]
    last = None
    for r in rows:
        claim = r["claim"] if r["claim"] != last else "〃"
        last = r["claim"]
        word = (f"**{r['verdict']}**" if r["verdict"] in ("confirmed", "refuted") else
                f"{r['verdict']} (fewer than 5 seeds: cannot be decided)"
                if r["verdict"] == "undecided" and 0 < r["n"] < 5 else r["verdict"])
        if r.get("interim"):
            word += f" ({r['interim']})"
        out.append(f"| {claim} | {r['task']} | {r['what']} | {word} | {r['n']} | {r['budget']} | "
                   f"{r['evidence']} | {r['source']} | {r.get('decide') or default_decide(r)} |")
    out.append("\n## Every one-demonstration cell on two scales\n")
    out.append("Normalised by the expert (1 = expert, 0 = random; our MuJoCo experts are SAC agents "
               "that TRPO may not reach) and relative to TRPO on the true reward with the same "
               "policy step and budget (the policy-step benchmark's runs, "
               "`benchmarks/results/trpo_vs_sb3_runs/`, and `reduced_true_reward.json`; — where no "
               "such run exists yet; where TRPO passes the expert the ratio is to the expert's 1, as in the decision table; WAIL and GAIL start from a BC-initialised policy, TRPO from a random one, so a ratio above 1 is possible). The paper's column is its one-demonstration score on its own "
               "scale (`report/paper_values.py`).\n")
    out.extend(two_scales(cells + [c for *_, vc in variants for c in vc], refs, curves))
    out.append("\n## Over tasks\n")
    out.extend(aggregates(cells))
    again = rerun_lines()
    if again:
        out.append("\n## Re-runs\n")
        out.extend(again)
    return "\n".join(out) + "\n"
