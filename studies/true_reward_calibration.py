r"""Each hard task's imitation budget, read off TRPO's learning curve on the task's *true* reward.

Run from the repository root (seconds; reads committed run files only)::

    python -m studies.true_reward_calibration [RUN_DIR ...]

With no arguments it reads every run of ``continuous/sweeps/true_reward_calibration.toml``:
finished ones in ``benchmarks/results/true_reward_calibration_runs/``, unfinished ones (their
committed checkpoint and ``metrics.jsonl``) in
``benchmarks/results/in_progress/true_reward_calibration/runs/``. Writes
``studies/true_reward_calibration/true_reward_calibration.json`` and ``.png``.

**The rule** (:func:`calibrate`). The curve is the deterministic evaluations the run logs every
25 iterations (``eval/return_mean``, 5 episodes), normalised by the shipped expert and random
returns; each point is smoothed by the mean of the evaluations within ``window`` steps before it
(default 500k, ~10 evaluations). The *plateau* :math:`P` is the largest smoothed value (a late
dip of a few evaluations does not lower it; the smoothing keeps one lucky evaluation from
raising it). The run has *plateaued* if the mean of the evaluations in the last 10 % of its steps
(at least ``window``: a short run is not judged on two or three noisy evaluations) exceeds the
mean over as many steps before that by at most ``rise`` (default 0.05) *times the plateau*;
otherwise the plateau is only a lower bound. The rise is relative because a fixed 0.05 of the
expert–random span says nothing about a curve that is itself near 0: until 2026-12-24 the rule
used that absolute threshold, and it called Humanoid plateaued at 0.078 after 2M steps, a rise
of 0.010 (13 % of its level) over the last 10 %; the run went on, and its smoothed curve stood
at 0.089 by 2.7M. The other tasks' verdicts are the same under both thresholds (their late
rises are 1-3 % of their plateaus). The *budget* is the smallest step count at which
the smoothed curve reaches :math:`0.9\,P` (within 10 % of the plateau):

.. math::
    B = \min\{s : \bar r(s) \ge 0.9\,P\},\qquad
    \bar r(s) = \operatorname{mean}\{r_i : s - w < s_i \le s\}.

Where the run has not plateaued, :math:`B` is a budget at which TRPO has 90 % of what it had
*when the run stopped*, and the page says so.

**The imitation budget** is the same rule with the plateau capped at the expert's score (1):

.. math::
    B_\text{imit} = \min\{s : \bar r(s) \ge 0.9\,\min(P, 1)\}.

The demonstrations show the expert, not a better policy, so where TRPO passes our expert (Ant:
the shipped SAC expert is weaker than TRPO on the true reward) the budget that lets TRPO reach
the expert's level is the one imitation needs; elsewhere (:math:`P \le 1`) it is :math:`B`. It
is *settled* once the run has plateaued, has finished, or has a plateau of at least 1 (the
first step at 90 % of the expert does not move as the curve goes on rising).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from benchmarks._machine import write_result
from continuous.runs import expert_reference
from report._paths import RESULTS

HERE = Path(__file__).resolve().parent / "true_reward_calibration"
FINISHED = RESULTS / "true_reward_calibration_runs"
IN_PROGRESS = RESULTS / "in_progress" / "true_reward_calibration" / "runs"


def curve(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(steps, deterministic return)`` of every monitoring evaluation of a run, in order."""
    steps, returns = [], []
    for ln in (run_dir / "metrics.jsonl").read_text().splitlines():
        if ln.strip():
            rec = json.loads(ln)
            if rec.get("eval/return_mean") is not None:
                steps.append(rec["steps"])
                returns.append(rec["eval/return_mean"])
    return np.asarray(steps, dtype=float), np.asarray(returns, dtype=float)


def smooth(steps: np.ndarray, values: np.ndarray, window: float) -> np.ndarray:
    """The trailing mean of ``values`` over the points within ``window`` steps before each."""
    return np.array([values[(steps > s - window) & (steps <= s)].mean() for s in steps])


def calibrate(steps: np.ndarray, score: np.ndarray, window: float = 5e5, level: float = 0.9,
              rise: float = 0.05, finished: bool = False) -> dict:
    """The rule of the module docstring on one normalised curve: ``plateau``, ``plateaued``,
    ``late_rise`` (the mean over the last 10 % of the steps, at least ``window``, minus the mean
    over as many steps before; plateaued if at most ``rise`` times the plateau), ``budget``
    (steps), ``imitation_budget`` (the plateau capped at the expert's 1) with
    ``imitation_budget_settled`` (``finished``: the run reached its budget) and the smoothed
    curve. ``steps`` increasing, one score per step count."""
    steps, score = np.asarray(steps, float), np.asarray(score, float)
    if steps.size < 2 or steps.shape != score.shape:
        raise ValueError(f"steps and score must be 1-d of the same length >= 2, got "
                         f"{steps.shape} and {score.shape}")
    if np.any(np.diff(steps) <= 0):
        raise ValueError("steps must increase")
    sm = smooth(steps, score, window)
    plateau = float(sm.max())
    end = steps[-1]
    w = max(0.1 * end, window)
    last = score[steps > end - w]
    before = score[(steps > end - 2 * w) & (steps <= end - w)]
    late_rise = float(last.mean() - before.mean()) if last.size and before.size else None

    def first_at(target: float) -> float | None:  # first step with smoothed >= level x target
        return float(steps[np.argmax(sm >= level * target)]) if plateau > 0 else None

    budget, imitation = first_at(plateau), first_at(min(plateau, 1.0))
    plateaued = late_rise is not None and late_rise <= rise * max(plateau, 0.0)
    return {"plateau": plateau, "plateaued": plateaued,
            "late_rise": late_rise, "budget": budget, "imitation_budget": imitation,
            "imitation_budget_settled": imitation is not None and (
                plateaued or finished or plateau >= 1.0),
            "level": level, "window": window, "rise": rise, "smoothed": sm.tolist()}


def _run_dirs() -> list[Path]:
    found = {}
    for parent in (IN_PROGRESS, FINISHED):  # a finished run replaces its in-progress copy
        if parent.exists():
            for d in sorted(parent.iterdir()):
                if (d / "metrics.jsonl").exists():
                    found[d.name] = d
    return list(found.values())


def study(run_dirs: list[Path]) -> dict:
    """Every run's curve, normalised, with its calibration."""
    rows = []
    for d in run_dirs:
        cfg = json.loads((d / "config.json").read_text())
        env = cfg["config"]["env"]
        ref = expert_reference(env)
        steps, ret = curve(d)
        score = (ret - ref["random"]) / (ref["expert"] - ref["random"])
        finished = (d / "results.json").exists()
        cal = calibrate(steps, score, finished=finished)
        rows.append({"run": d.name, "env": env, "env_id": cfg["env_id"],
                     "finished": finished,
                     "budget_asked": cfg["config"]["steps"], "steps_done": float(steps[-1]),
                     "reference": ref, "steps": steps.tolist(), "score": score.tolist(),
                     **cal})
    return {"runs": rows}


def draw(data: dict, path: Path) -> None:
    """The normalised curves, smoothed, with each plateau's 90 % line and budget (dotted), and
    the imitation budget (dash-dotted) where TRPO passes the expert."""
    import matplotlib  # plotting only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for r in data["runs"]:
        s = np.asarray(r["steps"]) / 1e6
        line, = ax.plot(s, r["score"], alpha=0.25, lw=0.8)
        ax.plot(s, r["smoothed"], color=line.get_color(), lw=1.8,
                label=f"{r['env_id']}{'' if r['finished'] else ' (running)'}")
        if r["budget"] is not None:
            ax.axvline(r["budget"] / 1e6, color=line.get_color(), ls=":", lw=1)
            ax.axhline(r["level"] * r["plateau"], color=line.get_color(), ls="--", lw=0.8)
        if r["imitation_budget"] not in (None, r["budget"]):  # TRPO passes the expert
            ax.axvline(r["imitation_budget"] / 1e6, color=line.get_color(), ls="-.", lw=1)
    ax.set_xlabel("environment steps (millions)")
    ax.set_ylabel("normalised score (deterministic, 5 episodes)")
    ax.set_title("TRPO on the true reward: budget = first step at 90 % of the plateau")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m studies.true_reward_calibration",
                                 description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dirs", nargs="*", type=Path,
                    help="calibration run directories (default: the committed ones)")
    a = ap.parse_args(argv)
    dirs = a.run_dirs or _run_dirs()
    if not dirs:
        ap.exit(2, "error: no calibration run directory found\n")
    data = study(dirs)
    out = write_result("true_reward_calibration", data, HERE)
    draw(data, HERE / "true_reward_calibration.png")
    print(out)


if __name__ == "__main__":
    main()
