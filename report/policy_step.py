"""Write ``docs/results/policy_step.md``: our TRPO beside sb3-contrib's on the true reward.

Reads ``benchmarks/results/trpo_vs_sb3.json`` (``python -m benchmarks.bench_trpo_vs_sb3
summarize``) and draws ``docs/figures/policy_step_curves.png`` from the learning curves it
holds. Every number on the page comes from those files.

Run: ``python -m report.policy_step`` (``--check``: write nothing, exit 1 if the page or the
figure is out of date).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from continuous.config import POLICY_STEP_FIELDS, VALUES_BEFORE_FIELD, TrainConfig
from report import statistics as S
from report._page import page_main

ROOT = Path(__file__).resolve().parents[1]
SUMMARY = ROOT / "benchmarks" / "results" / "trpo_vs_sb3.json"
PAGE = ROOT / "docs" / "results" / "policy_step.md"
FIGURE = ROOT / "docs" / "figures" / "policy_step_curves.png"

#: What each label of ours means (the overrides are in the JSON; this is the reading).
LABELS = {
    "before": "the defaults before this comparison (16 x 320 steps per update, lambda 0.97, "
              "max KL 0.02, initial log-std -0.5)",
    "fast": "16 x 128 steps per update, lambda 0.95, max KL 0.01, initial log-std 0 (CG and "
            "value fit as before), function-preserving observation-statistics updates; the defaults "
            "now on HalfCheetah, Humanoid and Reacher (Ant: log-std -0.5), on Hopper and "
            "Walker2d until 2026-12-25",
    "zoo": "sb3-contrib's settings in our code: 2 x 1024 steps, lambda 0.95, max KL 0.01, "
           "25 CG steps on every sample, 20 value epochs of 128, initial log-std 0",
    "fast_batch5120": "'fast' with 16 x 320 steps per update (the old batch)",
    "fast_logstd-0.5": "'fast' with the old initial log-std -0.5",
    "fast_kl0.04": "'fast' with max KL 0.04 (the RL Zoo's HalfCheetah target KL)",
    "zoo_kl0.04": "'zoo' with max KL 0.04: sb3-contrib's HalfCheetah settings in our code",
    "fast_orthogonal": "'fast' with sb3's initialisation of the policy and value nets "
                       "(orthogonal, gain sqrt 2; output gains 0.01 and 1)",
    "fast_orthogonal_64x64": "'fast_orthogonal' with sb3's 64 x 64 networks",
    "fast_64x64": "'fast' with sb3's 64 x 64 networks (PyTorch's initialisation)",
    "fast_logstd-0.5_orthogonal": "'fast_logstd-0.5' (Ant's defaults) with sb3's initialisation",
    "fast_warmup": "'fast' whose observation statistics are set before the first update from "
                   "one 16 x 128 rollout of the fresh policy (obs_norm_warmup 128), so that its "
                   "networks read standardised observations from the start; later updates "
                   "preserve the networks' functions as before",
    "fast_obsnorm": "'fast_warmup' with plain statistics updates (obs_norm_preserve False): the "
                    "networks' inputs stay standardised as the states drift, as under sb3's "
                    "VecNormalize; the defaults now on Hopper and Walker2d for a run from a "
                    "fresh policy",
    "fast_logstd-0.5_obsnorm": "'fast_logstd-0.5' (Ant's defaults) with the observation "
                               "normalisation of 'fast_obsnorm'",
    "fast_plainstats": "'fast' with plain statistics updates (obs_norm_preserve False) and no "
                       "warm-up: the policy step of the imitation runs on Hopper and Walker2d, "
                       "whose BC initialisation sets the first statistics (the reference of "
                       "their WAIL / TRPO rows)",
}

#: Labels that run sb3-contrib's own settings in our code: against sb3-contrib on the same
#: seeds they separate the settings from the implementation.
SB3_SETTINGS_LABELS = ("zoo", "zoo_kl0.04")

def _setting(settings: dict, key: str):
    """A label's value of ``key``; a run recorded before the field existed ran the value of
    :data:`continuous.config.VALUES_BEFORE_FIELD` (else the field's default)."""
    if key in settings:
        return settings[key]
    if key in VALUES_BEFORE_FIELD:
        return VALUES_BEFORE_FIELD[key]
    return next(fl.default for fl in dataclasses.fields(TrainConfig) if fl.name == key)


def default_label(env_id: str, cells: dict) -> str | None:
    """The label of ours whose settings are today's defaults for ``env_id`` (the
    :data:`continuous.config.POLICY_STEP_FIELDS` of ``TrainConfig`` for TRPO on the true
    reward, the fields that the decision table's references are matched on), else ``None``:
    the row that says where the shipped policy step stands against sb3-contrib."""
    cfg = TrainConfig(env=env_id, algo="rl", reward_from="env")
    want = {k: getattr(cfg, k) for k in POLICY_STEP_FIELDS}
    for label, c in sorted(cells.items()):
        if label != "sb3" and all(_setting(c["settings"], k) == v for k, v in want.items()):
            return label
    return None


def _scores_on(cell: dict, seeds: list[int]) -> list[float]:
    """``cell``'s normalised scores on those of ``seeds`` that it ran (paired comparisons)."""
    return [cell["normalized_score"][cell["seeds"].index(sd)] for sd in seeds
            if sd in cell["seeds"]]


def _fmt(x: float, nd: int = 3) -> str:
    return f"{x:.{nd}f}"


def _interval(d: dict, nd: int = 3) -> str:
    return f"{_fmt(d['estimate'], nd)} [{_fmt(d['low'], nd)}, {_fmt(d['high'], nd)}]"


def _short(env_id: str) -> str:
    return env_id.split("-")[0]


def build_page(summary: dict) -> str:
    """The page's Markdown from the summary JSON."""
    tasks = summary["tasks"]
    m = summary["machine"]
    lines = [
        "# The policy step beside sb3-contrib's TRPO",
        "",
        "[← results](index.md) · [TRPO + GAE](../algorithms/trpo.md)",
        "",
        "Every imitation run here is TRPO on a learned reward, so the policy step bounds what "
        "WAIL and GAIL can show. `benchmarks/bench_trpo_vs_sb3.py` trains our TRPO "
        "(`python -m continuous.train --algo rl --reward-from env`) and sb3-contrib's `TRPO` "
        "with the RL Baselines3 Zoo's tuned MuJoCo settings on each task's true reward for 1M "
        "steps, and scores both with the same evaluator (50 deterministic episodes on unseen "
        "seeds, normalised by the shipped expert: expert 1, random 0). Throughput is training "
        "steps over training wall time, one single-threaded run per core, with other work on "
        "the machine at times (each run file records its load average; an in-process ratio to "
        "random stepping is `benchmarks/bench_continuous.py`'s) "
        f"({m['cpu']}, {m['cores']} cores; torch {m['versions']['torch']}, "
        f"mujoco {m['versions']['mujoco']}; sb3-contrib in the run files).",
        "",
        "Intervals are 95 % stratified-bootstrap intervals over seeds (`report.statistics`); "
        "with 3 seeds they are wide, and the verdict of P(ours > sb3) needs the exact "
        "Mann–Whitney test too, which 3 seeds against 3 can never pass (smallest p = 0.1): "
        "at 3 seeds \"undecided\" is the only honest verdict, and the table says so.",
        "",
        "## Score and speed per task",
        "",
        "| task | implementation | seeds | normalised score per seed | mean [95 % CI] | "
        "steps/s | score / sb3 | speed / sb3 | ours − sb3 [95 % CI] | P(ours > sb3) [95 % CI] | "
        "verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for env_id, cells in tasks.items():
        base, default = cells.get("sb3"), default_label(env_id, cells)
        order = ["sb3", *sorted(k for k in cells if k != "sb3")]
        for label in order:
            c = cells.get(label)
            if c is None:
                continue
            runs = ", ".join(_fmt(x) for x in c["normalized_score"])
            mean_ci = S.interval_estimate("mean", np.asarray(c["normalized_score"])).as_dict()
            one = len(c["seeds"]) < 2  # no interval from one seed
            name = ("sb3-contrib" if label == "sb3" else f"ours: {label}"
                    + (" (today's defaults)" if label == default else ""))
            row = [_short(env_id), name,
                   str(len(c["seeds"])), runs,
                   f"{_fmt(mean_ci['estimate'])} [—]" if one else _interval(mean_ci),
                   f"{c['steps_per_s_mean']:.0f}"]
            if label == "sb3" or base is None:
                row += ["", "", "", "", ""]
            else:
                cmp = S.compare(c["normalized_score"], base["normalized_score"])
                verdict = {"x": "ours ahead", "y": "sb3 ahead"}.get(cmp["verdict"], "undecided")
                diff = S.interval_estimate("mean_difference", c["normalized_score"],
                                           base["normalized_score"]).as_dict()
                few = min(len(c["seeds"]), len(base["seeds"])) < 2
                row += [f"{c['score_ratio_to_sb3']:.2f}", f"{c['speed_ratio_to_sb3']:.2f}",
                        f"{_fmt(diff['estimate'])} [—]" if few else _interval(diff),
                        "—" if few else _interval(cmp["p_improvement"], 2),
                        "too few seeds" if few else verdict]
            lines.append("| " + " | ".join(row) + " |")
    lines += _reading(tasks)
    seen: dict[str, dict] = {}
    for cells in tasks.values():
        for label, c in cells.items():
            if label != "sb3":
                seen.setdefault(label, c["settings"])
    # the policy-step fields in which the labels differ (the others are the same for all)
    keys = [k for k in POLICY_STEP_FIELDS
            if len({str(_setting(st, k)) for st in seen.values()}) > 1]
    lines += ["", "## What the labels are", "",
              "| label | settings | " + " | ".join(keys) + " |",
              "|---|---|" + "---|" * len(keys)]
    for label, st in sorted(seen.items()):
        lines.append(f"| {label} | {LABELS.get(label, '')} | "
                     + " | ".join(str(_setting(st, k)) for k in keys) + " |")
    zoo = next((c["settings"] for cells in tasks.values() for k, c in cells.items()
                if k == "sb3"), None)
    if zoo is not None:
        lines += ["", "sb3-contrib (RL Zoo, `hyperparams/trpo.yml`): "
                  + ", ".join(f"{k} {v}" for k, v in zoo.items())
                  + "; 64 x 64 tanh networks, initial log-std 0, `VecNormalize` "
                  "(observations and rewards). HalfCheetah: target KL 0.04."]
    lines += ["", "## Learning curves", "",
              "Mean true return of the last 20 training episodes (stochastic policy) after "
              "each update, per seed.", "",
              f"![learning curves](../figures/{FIGURE.name})", ""]
    return "\n".join(lines)


#: One-setting changes of a label (most of "fast"): label -> (the label it changes, what it tests).
ABLATIONS = {
    "fast_batch5120": ("fast", "the batch (16 x 320 = 5120 steps per update instead of 2048)"),
    "fast_logstd-0.5": ("fast", "the initial log-std (-0.5 instead of 0)"),
    "fast_kl0.04": ("fast", "the KL bound (0.04, the RL Zoo's HalfCheetah setting, instead of 0.01)"),
    "fast_orthogonal": ("fast", "the initialisation (sb3's orthogonal one)"),
    "fast_orthogonal_64x64": ("fast", "the initialisation and the width (sb3's orthogonal 64 x 64 "
                                      "networks)"),
    "fast_64x64": ("fast", "the width (sb3's 64 x 64 networks)"),
    "fast_logstd-0.5_orthogonal": ("fast_logstd-0.5", "the initialisation (sb3's orthogonal one)"),
    "fast_warmup": ("fast", "the first observation statistics (from a rollout of the fresh "
                            "policy instead of mean 0 and variance 1)"),
    "fast_obsnorm": ("fast", "the observation normalisation (sb3's: statistics from the first "
                             "rollout, then updated without preserving the networks' functions)"),
    "fast_logstd-0.5_obsnorm": ("fast_logstd-0.5", "the observation normalisation (as "
                                                   "'fast_obsnorm')"),
    "fast_plainstats": ("fast", "the statistics updates (plain instead of function-preserving, "
                                "no warm-up)"),
}


def _mean_text(c: dict) -> str:
    n = len(c["seeds"])
    return f"{np.mean(c['normalized_score']):.3f} ({n} seed{'s' if n > 1 else ''})"


def _reading(tasks: dict) -> list[str]:
    """Computed sentences: ours against sb3-contrib per task, the earlier defaults, and each
    one-setting change of "fast" against "fast" on the same seeds."""
    out = ["", "## Reading", ""]
    for env_id, cells in tasks.items():
        fast, sb3, before = cells.get("fast"), cells.get("sb3"), cells.get("before")
        ours = cells.get(default_label(env_id, cells) or "")
        parts = []
        if ours and sb3:
            diff = S.interval_estimate("mean_difference", ours["normalized_score"],
                                       sb3["normalized_score"]).as_dict()
            level = ("too few seeds for an interval (2 or more on each side)"
                     if min(len(ours["seeds"]), len(sb3["seeds"])) < 2 else
                     "at least level with sb3-contrib (the interval of the difference lies "
                     "above 0)" if diff["low"] >= 0 else
                     "below sb3-contrib (the interval lies below 0)" if diff["high"] < 0 else
                     "the interval contains 0: neither ahead at these seeds")
            few = min(len(ours["seeds"]), len(sb3["seeds"])) < 2
            if not few and (diff["low"] >= 0 or diff["high"] < 0):
                cmp = S.compare(ours["normalized_score"], sb3["normalized_score"])
                if cmp["verdict"] == "undecided":
                    p = cmp["mannwhitney_p"][0]
                    level += (f", but the exact rank test gives p = {p:.2f} at "
                              f"{len(ours['seeds'])} against {len(sb3['seeds'])} seeds, so the "
                              "verdict is undecided")
            parts.append(f"ours at today's defaults {_mean_text(ours)} against sb3-contrib's "
                         f"{_mean_text(sb3)}: "
                         f"difference {_fmt(diff['estimate']) if few else _interval(diff)}, "
                         f"{level}; "
                         f"{ours['steps_per_s_mean'] / sb3['steps_per_s_mean']:.1f} times "
                         "its steps per second")
        if fast and before:
            parts.append(f"the earlier defaults reach {_mean_text(before)}")
        for label, (base_label, what) in ABLATIONS.items():
            c, base = cells.get(label), cells.get(base_label)
            if c and base:
                same = _scores_on(base, c["seeds"])
                if not same:
                    continue
                text = (f"changing only {what} gives {_mean_text(c)} against "
                        f"{np.mean(same):.3f} for '{base_label}' on the same seed(s)")
                if len(c["seeds"]) >= 2 and len(same) >= 2:
                    d = S.interval_estimate("mean_difference", c["normalized_score"], same)
                    text += f" (difference {_interval(d.as_dict())})"
                parts.append(text)
        for label in SB3_SETTINGS_LABELS:
            c = cells.get(label)
            if c and sb3:
                same = _scores_on(sb3, c["seeds"])
                if same:
                    parts.append(f"sb3-contrib's settings in our code ('{label}') give "
                                 f"{_mean_text(c)} against sb3-contrib's {np.mean(same):.3f} "
                                 "on the same seed(s)")
        if parts:
            out.append(f"* **{_short(env_id)}**: " + "; ".join(parts) + ".")
    return out if len(out) > 3 else []


def draw_figure(summary: dict, path: Path) -> None:
    """Learning curves per task, one colour per implementation / label, one line per seed."""
    import matplotlib  # imported here: only the figure needs it, with the Agg backend set first

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(summary["tasks"])
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.4), squeeze=False)
    labels = sorted({lb for c in summary["tasks"].values() for lb in c})
    colours = {lb: f"C{i}" for i, lb in enumerate(labels)}
    for ax, env_id in zip(axes[0], tasks, strict=True):
        for label, c in summary["tasks"][env_id].items():
            for k, curve in enumerate(c["curves"]):
                ax.plot([p[0] / 1e6 for p in curve], [p[1] for p in curve], lw=0.8,
                        color=colours[label], label=label if k == 0 else None)
        ax.set_title(env_id)
        ax.set_xlabel("environment steps (M)")
        ax.set_ylabel("training return")
        ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, metadata={"Software": None})
    plt.close(fig)


def main(argv=None) -> None:
    page_main("python -m report.policy_step", __doc__, SUMMARY, PAGE, build_page,
              lambda summary: draw_figure(summary, FIGURE), argv)


if __name__ == "__main__":
    main()
