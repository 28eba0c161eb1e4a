"""The reproduction page's subsections on what the WAIL ground cost sees: each observation
group's share of the squared ground cost between expert and policy samples over a run
(``studies/cost_feature_groups.py``, runs trained with ``--log-cost-shares``), and Ant's cells
with the contact forces left out of the cost beside the same seeds with every feature
(``studies/cost_feature_groups/contact_forces_left_out.toml``)."""

from __future__ import annotations

import tomllib

from continuous.obs_groups import OBS_GROUPS
from report._format import ci_text, load
from report._paths import RESULTS, STUDIES
from report.paired_rows import paired_cells, scores, seed_pairs
from report.paper_values import OUR_ENV_IDS, TASK_NAMES
from report.results_paper import RISING, late_trend
from report.statistics import paired_difference

TITLE = "What the ground cost sees: each feature group's share of the cost"


def cost_features_section(f) -> list[str]:
    """Markdown lines: per run and feature group, the group's share of the features and its
    mean share of the squared ground cost over the first tenth, the last tenth and all of the
    run's iterations."""
    d = load("cost_feature_groups.json")
    out = [f"### {TITLE}\n"]
    if d is None or not d.get("runs"):
        out.append("> **TODO** — no run with `--log-cost-shares` is committed yet: train one "
                   "(e.g. `python -m continuous.train --env ant --algo wail --demo-subsample 20 "
                   "--log-cost-shares`), then `python -m studies.cost_feature_groups RUN_DIR`.\n")
        return out
    out.append(
        "Command: `python -m studies.cost_feature_groups RUN_DIR ...` (file "
        "`studies/cost_feature_groups/cost_feature_groups.json`; runs in "
        "`studies/cost_feature_groups/cost_shares_runs/`). Each iteration of a run trained with "
        "`--log-cost-shares` logs, for every feature group g of the ground cost's input (the "
        "task's observation groups, `continuous/obs_groups.py`, and the actions), "
        "share_g = Σ_{k∈g} S_k / Σ_k S_k with S_k = Σ_{i,j} (x̃_ik − ỹ_jk)², the standardised "
        "squared distances between the last reward minibatch's real policy and real expert "
        "samples: the part of the squared ground cost that the group carries. A group's share of "
        "the features is its number of coordinates over all of them, the share it would carry if "
        "every coordinate differed alike. The runs change no training number (monitoring only).\n")
    out.append("| run | score | group | coordinates | share of the features | share of the cost, "
               "first tenth | last tenth | whole run |")
    out.append("|---|---|---|---|---|---|---|---|")
    for r in d["runs"]:
        name = (f"{r['env_id']} {r['algo'].upper()} seed {r['seed']}, k = {r['demo_subsample']}"
                + (f", cost sees {r['cost_obs_groups']}" if r.get("cost_obs_groups") else ""))
        for i, (g, s) in enumerate(r["summary"].items()):
            out.append(f"| {name if i == 0 else '〃'} | "
                       f"{f(r.get('normalized_score')) if i == 0 else ''} | {g} | "
                       f"{f(s['features'])} | {f(s['feature_share'])} | {f(s['first_tenth'])} | "
                       f"{f(s['last_tenth'])} | {f(s['all'])} |")
    out.append("\n![each group's share of the ground cost over the run]"
               "(../studies/cost_feature_groups/cost_feature_groups.png)\n")
    return out


#: the study's grid: its cost input (the joint state only) and its tasks, in page order, read
#: from the grid file so that the page cannot describe another grid than the one that ran
LEFT_OUT_GRID = STUDIES / "cost_feature_groups" / "contact_forces_left_out.toml"
_GRID = tomllib.loads(LEFT_OUT_GRID.read_text())
LEFT_OUT_GROUPS: str = _GRID["cost_obs_groups"]
TASKS: tuple[str, ...] = tuple(_GRID["tasks"])
KEPT = " and ".join(LEFT_OUT_GROUPS.split(","))
LEFT_OUT_FILE = "contact_forces_left_out.json"
DEFAULT_FILE = "calibrated_budget.json"
#: the learners that have a cost (BC sees none)
LEARNERS = ("wail", "gail")
LEFT_OUT_TITLE = (f"Contact forces left out of the cost: "
                  f"{' and '.join(TASK_NAMES[t] for t in TASKS)}, paired seed by seed")
#: where each table's finished run directories are committed
LEFT_OUT_RUNS = STUDIES / "cost_feature_groups" / "contact_forces_left_out_runs"
DEFAULT_RUNS = RESULTS / "calibrated_budget_runs"


def _trend(row: dict, runs) -> float | None:
    """:func:`report.results_paper.late_trend` of a table row's committed run (``None``: not
    committed or too short)."""
    name = row.get("run_dir")
    m = runs / name.split("/")[-1] / "metrics.jsonl" if name else None
    return late_trend(m) if m is not None and m.is_file() else None


def _paired_rows(left_out: dict | None, default: dict | None, task: str
                 ) -> dict[str, list[tuple[int, dict, dict]]]:
    """Per learner, ``(seed, default row, left-out row)`` of the seeds run both ways at the same
    budget and protocol (:func:`report.paired_rows.seed_pairs`)."""
    out = {algo: seed_pairs(left_out, default, task, algo) for algo in LEARNERS}
    return {algo: ps for algo, ps in out.items() if ps}


def contact_force_pairs(left_out: dict | None, default: dict | None, task: str = "ant"
                        ) -> dict[str, list[tuple[int, float, float]]]:
    """Per learner, the seeds run both ways at the same budget and protocol:
    ``(seed, score with every feature in the cost, score with the contact forces left out)``.
    A default-grid row pairs only with a left-out row of the same algo, seed, steps, demos and
    demo subsampling."""
    return {algo: scores(ps) for algo, ps in _paired_rows(left_out, default, task).items()}


#: why the paper's Ant and Humanoid costs may not have seen contact forces at all
HISTORY = (
    "Why this matters for the reproduction: under MuJoCo 2.0, gym's Ant-v2/v3 and "
    "Humanoid-v2/v3 observed contact forces that were all zeros, because MuJoCo 2.0 stopped "
    "calling `mj_rnePostConstraint`, which fills `cfrc_ext`, by default (openai/gym issues "
    "1541 and 1711); gym's Ant-v4 then left the contact forces out of the observation by "
    "default (`use_contact_forces=False`, Farama-Foundation/Gymnasium issue 214 for the "
    "history). The paper (2019) does not say which MuJoCo it used, so its Ant and Humanoid "
    "costs may have seen zeros in those coordinates. Gymnasium's Ant-v5 and Humanoid-v5, used "
    "here, compute them (78 of Ant's 105 coordinates).\n")


def what_the_cost_sees(task: str, groups: str) -> str:
    """In words, the observation groups ``groups`` (comma-separated) of ``task`` that the cost
    sees and the ones it does not, with their sizes (:data:`continuous.obs_groups.OBS_GROUPS`)."""
    layout = dict(OBS_GROUPS[OUR_ENV_IDS[task]])
    kept = [g.strip() for g in groups.split(",")]
    n_kept, n_all = sum(layout[g] for g in kept), sum(layout.values())
    dropped = ", ".join(f"{g} ({n})" for g, n in layout.items() if g not in kept)
    return (f"{TASK_NAMES.get(task, task)}'s {' and '.join(kept)} ({n_kept} of its {n_all} "
            f"observation coordinates) and the actions, not {dropped}")


def contact_forces_section(f) -> list[str]:
    """Markdown lines: per task of the grid (Ant, Humanoid), WAIL and GAIL with the cost and
    the reward net seeing only the joint state (``studies/cost_feature_groups/
    contact_forces_left_out.toml``) against the same seeds with every feature
    (``calibrated_budget.toml``'s cells): per seed, and per learner the two means and the mean
    paired difference with their bootstrap intervals and the exact sign test of the
    differences (:func:`report.statistics.against` at 0)."""
    out = [f"### {LEFT_OUT_TITLE}\n"]
    left_out, default = load(LEFT_OUT_FILE), load(DEFAULT_FILE)
    paired = {task: ps for task in TASKS if (ps := _paired_rows(left_out, default, task))}
    cmd = ("python -m continuous.sweep studies/cost_feature_groups/contact_forces_left_out.toml "
           "--max-workers 1")
    if not paired:
        out.append("> **TODO** — no seed is finished both ways yet: run `" + cmd + "` and the "
                   "Ant and Humanoid cells of `continuous/sweeps/calibrated_budget.toml`.\n")
        return out
    sees = "; on ".join(what_the_cost_sees(t, LEFT_OUT_GROUPS).replace("'s ", ": ", 1)
                        for t in TASKS)
    out.append(
        f"Command: `{cmd}` (file `studies/cost_feature_groups/{LEFT_OUT_FILE}`), against the "
        f"cells of `continuous/sweeps/calibrated_budget.toml` (file "
        f"`benchmarks/results/{DEFAULT_FILE}`) of the same task and seeds: the only difference "
        f"is `cost_obs_groups = \"{LEFT_OUT_GROUPS}\"`, so the ground cost and the reward net "
        f"see on {sees} (the policy still sees the whole observation; the demonstrations are "
        "the shipped ones). 1 demonstration, every 20th pair, each task's calibrated budget "
        "(Humanoid: the largest that fits, 3M). A difference is (left out) − (everything), per "
        "seed; its verdict needs the bootstrap interval of the mean difference to exclude 0 "
        "**and** the exact sign test of the differences to reject at 5 % (so at least 5 seeds, "
        "all on one side).\n")
    out.append(HISTORY)
    out.append(f"| task | learner | seed | steps | cost sees everything | only {KEPT} | "
               "difference | late trend: everything / left out |")
    out.append("|---|---|---|---|---|---|---|---|")
    rising = n_pairs = 0
    for task, by_algo in paired.items():
        for algo, ps in by_algo.items():
            for seed, d, r in ps:
                a, b = float(d["normalized_score"]), float(r["normalized_score"])
                ta, tb = _trend(d, DEFAULT_RUNS), _trend(r, LEFT_OUT_RUNS)
                rising += tb is not None and tb > RISING
                n_pairs += 1
                out.append(f"| {TASK_NAMES.get(task, task)} | {algo.upper()} | {seed} | "
                           f"{f(r.get('steps'))} | {f(a)} | {f(b)} | {f(b - a)} | "
                           f"{f(ta)} / {f(tb)} |")
    out.append(f"\nThe late trend is the relative change of the mean training return from the "
               f"second-to-last to the last tenth of a run (`report.results_paper.late_trend`); "
               f"above {RISING:g} the run was still rising when its budget ended: "
               f"{rising} of the {n_pairs} left-out runs "
               f"{'was' if rising == 1 else 'were'}.\n")
    out.append("| task | learner | seeds | everything: mean [95 % CI] | left out: mean [95 % CI] "
               "| difference: mean [95 % CI] | sign test p (left out higher / lower) | verdict |")
    out.append("|---|---|---|---|---|---|---|---|")
    reading, defaults = [], []
    for task, by_algo in paired.items():
        name = TASK_NAMES.get(task, task)
        pairs = {algo: scores(ps) for algo, ps in by_algo.items()}
        diffs = {}
        for algo, ps in pairs.items():
            cells, v, verdict = paired_cells(ps, ("left out higher", "left out lower"), f)
            diffs[algo] = v
            n = len(ps)
            out.append(f"| {name} | {algo.upper()} | {cells}")
            reading.append(
                f"* **{name}, {algo.upper()}** ({n} seed{'s' if n != 1 else ''}): "
                f"leaving all but {KEPT} out of the cost moves the score by "
                f"{ci_text(v['mean'], n)} on average; "
                + ("too few seeds for the sign test to decide (it needs 5, all on one side)"
                   if n < 5 and v["verdict"] == "undecided" else
                   f"verdict: {verdict}") + ".")
        defaults.append(default_reading(pairs, task, diffs))
    out.append("\n" + "\n".join(reading) + "\n")
    out.extend(defaults)
    return out


def default_reading(pairs: dict[str, list[tuple[int, float, float]]], task: str = "ant",
                    diffs: dict[str, dict] | None = None) -> str:
    """The **Default** paragraph of ``task``: what its paired verdicts say about the cost's
    input. WAIL's verdict decides it (the cost is WAIL's; GAIL's discriminator input follows
    the same option and is reported beside it). ``diffs``: per learner, the ``difference`` of
    :func:`report.statistics.paired_difference` on ``pairs`` if the caller has computed it
    already (:func:`contact_forces_section`), else it is computed here."""
    name = TASK_NAMES.get(task, task)

    def difference(algo: str) -> dict:
        if diffs is not None and algo in diffs:
            return diffs[algo]
        return paired_difference([(x, y) for _, x, y in pairs[algo]])["difference"]
    w = pairs.get("wail", [])
    if len(w) < 5:
        return (f"**Default on {name}:** not decided yet (WAIL has {len(w)} of the 5 paired seeds "
                "the sign test needs); every committed run keeps every feature in the cost.\n")
    v = difference("wail")["verdict"]
    if v == "above":
        return (f"**Default on {name}:** WAIL is better with only {KEPT} in the cost in "
                f"every paired seed, and the bootstrap interval and the sign test agree: the "
                f"evidence chooses `cost_obs_groups = \"{LEFT_OUT_GROUPS}\"` (`--cost-obs-groups "
                f"{LEFT_OUT_GROUPS}`) for {name}'s WAIL (GAIL's discriminator takes the same "
                "option). `TrainConfig` keeps every feature as its library default: a per-task "
                "default would change the stored configuration of every committed run of the "
                "task, which the sweeps would then re-run instead of resuming or skipping "
                "(`continuous/sweeps/paper.toml` says how to run its cells the evidence's way). "
                f"The decision table (decisions.md) reads {name} both ways.\n")
    if v == "below":
        return (f"**Default on {name}:** WAIL is worse with only {KEPT} in the cost "
                "(interval and sign test agree): every feature stays in the cost.\n")
    g = pairs.get("gail", [])
    gv = difference("gail") if len(g) >= 5 else None
    gail = ("" if gv is None or gv["verdict"] not in ("above", "below") else
            f" GAIL's discriminator, which takes the same input, does separate: "
            f"{'higher' if gv['verdict'] == 'above' else 'lower'} with only {KEPT} by "
            f"{gv['mean']['estimate']:.3f} on average over {len(g)} seeds. The default follows WAIL, whose "
            "cost this option is for; a GAIL run can take `--cost-obs-groups "
            f"{LEFT_OUT_GROUPS}` on its own.")
    return (f"**Default on {name}:** at 5 paired seeds the two inputs do not separate for WAIL: "
            "the feature choice does not matter at this budget, and every feature stays in the "
            f"cost.{gail}\n")
