"""docs/results.md's subsection "Resuming a SAC expert", from
``benchmarks/results/sac_resume.json`` (``python -m benchmarks.sac_resume``)."""

from __future__ import annotations

from collections.abc import Callable

TITLE = "Resuming a SAC expert"


def _evals(s: dict, f: Callable) -> str:
    return ", ".join(f(e[1], 0) for e in s["evals"]) or "—"


def _actions(r: dict) -> str:
    """How a resume's refill acted: "the policy" or "uniform random actions"."""
    a = r.get("refill_actions", "policy")
    return "the policy" if a == "policy" else f"{a} actions"


def sac_resume_section(d: dict | None, f: Callable, todo: Callable) -> list[str]:
    """Markdown lines: one row per measured resume (task, step, how the buffer came back, the
    evaluations and training return before and after), then what the rows show."""
    out = [f"\n### {TITLE}\n"]
    if d is None:
        return [*out, todo("the resume measurement",
                           "python -m benchmarks.sac_resume scratch/experts/humanoid_sac")]
    out.append(
        "Command: `python -m benchmarks.sac_resume RUN_DIR ...` (file `benchmarks/results/sac_resume.json`). "
        "`checkpoint.pt` holds no replay buffer; a resume either loads `replay_buffer.pkl` (written at the "
        "stop since 2026-12-22) or refills the buffer with `refill_steps` steps of the current policy "
        "and no updates (`continuous.expert_sac`). Per resume: the 10-episode evaluations of the "
        "deterministic policy (every 10k steps) in the window before the resume and in the same window "
        "after its refill (cut at the next resume), and the training return (the stochastic policy's "
        "recent episodes) at the last row of each window.\n")
    out.append("| task | resume at step | replay buffer | window (steps) | evaluations before | evaluations after | "
               "training return before → after |")
    out.append("|---|---|---|---|---|---|---|")
    for r in d["resumes"]:
        b, a = r["before"], r["after"]
        cut = " (cut by the next resume)" if r.get("after_cut_by_next_resume") else ""
        how = "" if r["replay_buffer"] == "restored" else (
            f", {f(r['refill_steps'])} refill steps of {_actions(r)}")
        out.append(f"| {r['env_id']} | {f(r['at_step'])} | {r['replay_buffer']}{how} | "
                   f"{f(r['window'])} | {_evals(b, f)} (mean {f(b['eval_mean'], 0)}) | "
                   f"{_evals(a, f)} (mean {f(a['eval_mean'], 0)}){cut} | "
                   f"{f(b['train_return_last'], 0)} → {f(a['train_return_last'], 0)} |")
    out.append("")
    noisy = [r for r in d["resumes"] if len(r.get("during_refill", {}).get("evals", [])) >= 5]
    for r in noisy:
        ev = [e[1] for e in r["during_refill"]["evals"]]
        out.append(f"How noisy one evaluation is: the {r['env_id']} policy of step {f(r['at_step'])}, not updated "
                   f"during its {f(r['refill_steps'])}-step refill, was evaluated {len(ev)} times there and scored "
                   f"{f(min(ev), 0)} to {f(max(ev), 0)} (mean {f(sum(ev) / len(ev), 0)}).")
    if noisy:
        out.append("")
    return out
