"""The reproduction page's subsection on each hard task's imitation budget: TRPO's learning
curve on the task's true reward (``continuous/sweeps/true_reward_calibration.toml``) and the
budget the rule of ``studies/true_reward_calibration.py`` reads off it."""

from __future__ import annotations

from report._format import load
from report.paper_values import paper_budget

TITLE = "Each hard task's imitation budget, from TRPO on its true reward"


def _state(r: dict) -> str:
    """A run is finished (its budget), stopped (plateaued by the rule before it: the sweep was
    stopped there, its checkpoint is committed and resumes) or still running."""
    if r["finished"]:
        return "finished"
    return ("stopped, plateaued by the rule (checkpoint committed)" if r["plateaued"]
            else "running (checkpoint committed)")


def calibration_section(f) -> list[str]:
    """Markdown lines: one row per calibration run (finished or still running)."""
    d = load("true_reward_calibration.json")
    out = [f"### {TITLE}\n"]
    if d is None:
        out.append("> **TODO** — no calibration yet: `python -m continuous.sweep "
                   "continuous/sweeps/true_reward_calibration.toml`, then `python -m "
                   "studies.true_reward_calibration`.\n")
        return out
    r0 = d["runs"][0] if d["runs"] else {}
    out.append(
        "Command: `python -m continuous.sweep continuous/sweeps/true_reward_calibration.toml` (TRPO "
        "with every setting of the imitation runs, one seed, on the environment's reward), read by "
        "`python -m studies.true_reward_calibration` (file "
        "`studies/true_reward_calibration/true_reward_calibration.json`). **Rule:** the curve is the "
        "deterministic 5-episode evaluation every 25 iterations, normalised by the shipped expert; "
        f"smoothed by a trailing mean over {f(r0.get('window', 5e5) / 1e6, 1)}M steps; the plateau is "
        "the largest smoothed value; the budget is the first step at which the smoothed curve is "
        f"within {1 - r0.get('level', 0.9):.0%} of the plateau. \"Plateaued\": the evaluations of "
        "the last 10 % of the run's steps (at least one smoothing window) average at most "
        f"{r0.get('rise', 0.05):.0%} of the plateau above those of as many steps before (relative: "
        "an absolute 0.05 called Humanoid's curve plateaued at 0.078 after 2M steps, and it went "
        "on rising); where not, "
        "the plateau is a lower bound and so is the budget. **The imitation budget** caps the "
        "plateau at the expert's score (1): the first step at 90 % of the lesser of the plateau "
        "and the expert. The demonstrations show the expert, not a better policy, so where TRPO "
        "passes our expert (our SAC experts are not all beyond TRPO) imitation needs the budget "
        "at which TRPO reaches the expert's level; it is settled once the run has plateaued, has "
        "finished or has passed the expert. The imitation grids run at it (or a round budget "
        "above it, stated in their TOML).\n")
    out.append("| task | steps run (asked) | state | plateau (normalised) | late rise | plateaued | "
               "budget by the rule | imitation budget | paper's WAIL budget |")
    out.append("|---|---|---|---|---|---|---|---|---|")
    for r in d["runs"]:
        budget = "—" if r["budget"] is None else f"{r['budget'] / 1e6:.1f}M"
        imit = r["imitation_budget"]
        imit = ("—" if imit is None else f"{imit / 1e6:.1f}M" + (
            "" if r["imitation_budget_settled"] else " (not settled)"))
        out.append(
            f"| {r['env_id']} | {r['steps_done'] / 1e6:.1f}M ({r['budget_asked'] / 1e6:g}M) | "
            f"{_state(r)} | "
            f"{f(r['plateau'])} | {f(r['late_rise'])} | {f(r['plateaued'])} | "
            f"{budget} | {imit} | "
            f"{paper_budget(r['env'], 'wail') / 1e6:g}M |")
    out.append("\n![TRPO on the true reward, calibration curves]"
               "(../studies/true_reward_calibration/true_reward_calibration.png)\n")
    return out
