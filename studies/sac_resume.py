"""What a resume does to a SAC expert run (``continuous.experts.sac``): for every resume of the
given run directories, the periodic evaluations (10 episodes of the deterministic policy, every
``eval_every`` steps) and the training return (mean of the stochastic policy's last episodes)
in a window before the resume and in the same window after its refill, with how the replay
buffer came back (restored from ``replay_buffer.pkl``, or refilled for how many steps).

Run: ``python -m studies.sac_resume RUN_DIR [RUN_DIR ...]`` (each with ``checkpoint.pt`` and
``log.jsonl``). Entries already in the output file (default
``studies/sac_resume/sac_resume.json``) that the given directories do not hold are kept, so a
measurement from a run directory that was later discarded stays in the record; an entry the
directories hold again is replaced. Reading the file needs no run directory:
``docs/results/experts.md``'s section "Resuming a SAC expert" is written from it
(``report.results_experts``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import torch

from benchmarks._machine import machine_info
from continuous._io import atomic_write_json
from continuous.experts.sac import read_log

HERE = Path(__file__).resolve().parent / "sac_resume"  # this study's grids and results

ROOT = Path(__file__).resolve().parents[1]
OUT = HERE / "sac_resume.json"


def _mean(xs: list[float]) -> float | None:
    return statistics.fmean(xs) if xs else None


def resume_windows(log: list[dict], resumes: list[dict], window: int) -> list[dict]:
    r"""One record per resume: the ``log.jsonl`` rows with steps in :math:`(a - w, a]` (before;
    :math:`a` the resume's step, :math:`w` = ``window``) and in :math:`(a + f, a + f + w]`
    (after; :math:`f` its refill steps), cut at the next resume, and the refill's rows (the
    resumed policy, not updated); each with the evaluations' ``(steps, return mean, episode
    length)``, their mean, and the training return at the last row of each window; and how many
    training steps after the refill the training return took to come back to its value at the
    resume once it fell below it (``regained_train_return_after``, over the whole log up to the
    next resume; 0 if it never fell)."""
    out = []
    for i, r in enumerate(resumes):
        a, fill = int(r["at_step"]), int(r["refill_steps"])
        nxt = int(resumes[i + 1]["at_step"]) if i + 1 < len(resumes) else None
        prev = int(resumes[i - 1]["at_step"]) if i else None

        def rows(lo, hi, phase="train"):
            return [x for x in log if lo < x["steps"] <= hi and x.get("phase", "train") == phase]
        before = rows(max(a - window, prev or 0), a)
        hi = a + fill + window if nxt is None else min(a + fill + window, nxt)
        after = rows(a + fill, hi)

        def summary(rs):
            ev = [(x["steps"], x["eval/return_mean"], x["eval/length_mean"]) for x in rs
                  if x.get("eval/return_mean") is not None]
            tr = [x["train/episode_return"] for x in rs if x.get("train/episode_return") is not None]
            return {"evals": ev, "eval_mean": _mean([e[1] for e in ev]),
                    "train_return_last": tr[-1] if tr else None, "steps_covered":
                    (rs[-1]["steps"] - rs[0]["steps"]) if rs else 0}
        # training steps after the refill until the training return, once it fell below its
        # value at the resume, is back at it (0: it never fell; None: not back within the log,
        # or the next resume came first). The training return averages the last 100 episodes,
        # the refill's among them, so it lags the policy.
        b = summary(before)["train_return_last"]
        seq = [(x["steps"], x["train/episode_return"]) for x in rows(a + fill, nxt or float("inf"))
               if x.get("train/episode_return") is not None]
        fell = next((k for k, (_, v) in enumerate(seq) if b is not None and v < b), None)
        back = None if b is None or not seq else 0 if fell is None else next(
            (st - (a + fill) for st, v in seq[fell:] if v >= b), None)
        out.append({"at_step": a, "refill_steps": fill,
                    "regained_train_return_after": back,
                    "refill_actions": r.get("refill_actions", "policy"),
                    "replay_buffer": r.get("replay_buffer") or "refilled (before replay_buffer.pkl existed)",
                    "gradient_updates": r.get("gradient_updates"), "time": r.get("time"),
                    "before": summary(before), "after": summary(after),
                    "during_refill": summary(rows(a, a + fill, "refill")),
                    "after_cut_by_next_resume": nxt is not None and nxt < a + fill + window})
    return out


def measure(run_dir: Path, window: int) -> list[dict]:
    """:func:`resume_windows` of one SAC run directory, each record with its task."""
    ck = torch.load(run_dir / "checkpoint.pt", map_location="cpu", weights_only=False)
    if ck.get("learner") != "sac":
        raise ValueError(f"run_dir: {run_dir} is not a SAC expert run (learner {ck.get('learner')!r})")
    log = read_log(run_dir / "log.jsonl")
    recs = resume_windows(log, ck["resumes"], window)
    for r in recs:
        r["env_id"] = ck["env_id"]
        r["run_steps"] = int(ck["num_timesteps"])
        r["window"] = window
    return recs


def merge(old: list[dict], new: list[dict]) -> list[dict]:
    """``old`` entries whose (env_id, at_step, refill_steps, refill_actions) ``new`` does not
    hold, then ``new``; sorted by task and step."""
    key = lambda r: (r["env_id"], r["at_step"], r["refill_steps"],  # noqa: E731
                     str(r.get("refill_actions", "policy")))  # None: a restored buffer
    have = {key(r) for r in new}
    return sorted([r for r in old if key(r) not in have] + new, key=key)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m studies.sac_resume", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dirs", nargs="+", type=Path)
    p.add_argument("--window", type=int, default=30_000,
                   help="steps before the resume and after its refill (default 30000)")
    p.add_argument("--out", type=Path, default=OUT)
    a = p.parse_args(argv)
    if a.window < 1:
        print(f"error: --window must be >= 1, got {a.window}", file=sys.stderr)
        raise SystemExit(2)
    try:
        new = [r for d in a.run_dirs for r in measure(d, a.window)]
    except (OSError, ValueError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    old = json.loads(a.out.read_text())["resumes"] if a.out.is_file() else []
    atomic_write_json({"machine": machine_info(), "window": a.window,
                       "resumes": merge(old, new)}, a.out, allow_nan=False)
    print(f"wrote {a.out}: {len(new)} resumes measured")


if __name__ == "__main__":
    main()
