"""Study: is the learned reward a *proper* reward after training?

The paper argues (Sec. 4, after Eq. (policy_gradient)) that WAIL's Kantorovich potential "is a
valid reward function after training, whereas the surrogate reward of GAIL becomes constant".
This re-trains a fresh policy (random initialisation, no BC, no demonstrations, no reward
updates) by TRPO + GAE on the *frozen* final reward of each committed 1-demo imitation run
(``python -m continuous.train --algo rl --reward-from RUN_DIR``), and on the survival-only
reward (1 per live step, 0 once absorbed: ``--reward-from survival``), which measures how much
of either learned reward is survival. Seed s re-trains on the reward of the imitation run of
seed s; 1M steps, the imitation runs' policy settings (``TASK_DEFAULTS``), monitoring every 10
iterations (5 deterministic episodes).

Run from the repository root (about 14 CPU-minutes per MuJoCo run; resumable: finished runs
are read back, interrupted ones resume from their checkpoint)::

    OMP_NUM_THREADS=1 nohup nice python -m studies.reward_transfer > scratch/rt.log 2>&1 &
    python -m studies.reward_transfer --no-run        # only summarise what has finished

Writes ``studies/reward_transfer/reward_transfer.json`` (each run: its final 50-episode score, the
source run's own score, the monitored curve) and ``reward_transfer.png``; the run directories go
to ``studies/reward_transfer/reward_transfer_runs/`` (``--out``), whose small files are committed.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from benchmarks._machine import RESULTS_DIR, write_result
from continuous.train import TrainConfig, package_relative, resume, train
from studies.stability import monitored_returns

HERE = Path(__file__).resolve().parent / "reward_transfer"  # this study's grids and results

#: Committed imitation benchmarks whose run directories hold the rewards to transfer.
SOURCES = {"hopper": "bench_continuous_imitation", "walker": "bench_continuous_imitation_walker"}
REWARDS = ("wail", "gail", "survival")


def source_run(task: str, algo: str, seed: int) -> tuple[Path, float]:
    """The committed imitation run of ``task``/``algo``/``seed`` (repo-relative directory) and
    its own final normalised score."""
    name = SOURCES[task]
    data = json.loads((RESULTS_DIR / f"{name}.json").read_text())
    for r in data["runs"]:
        if r["algo"] == algo and r["seed"] == seed:
            d = RESULTS_DIR / f"{name}_runs" / Path(r["run_dir"]).name
            if not (d / "final_model.pt").exists():
                raise FileNotFoundError(f"{d}: no final_model.pt (the source run's reward)")
            # repo-relative (as the run is started from the root), so config.json is portable
            return Path(package_relative(d)), r["normalized_score"]
    raise KeyError(f"{name}.json has no {algo} run of seed {seed}")


def run_one(out: Path, task: str, reward: str, seed: int, steps: int, do_run: bool) -> dict | None:
    """Train (or resume, or read back) one transfer run; ``None`` if not finished."""
    rd = out / f"{task}__rl__{reward}__s{seed}"
    src, src_score = (Path("survival"), None) if reward == "survival" else \
        source_run(task, reward, seed)
    if not (rd / "results.json").exists():
        if not do_run:
            return None
        if (rd / "checkpoint.pt").exists():
            resume(rd)
        else:
            train(TrainConfig(env=task, algo="rl", reward_from=str(src), seed=seed, steps=steps,
                              progress=False, out=package_relative(out), monitor_episodes=5,
                              monitor_every=10), run_dir=rd)
    res = json.loads((rd / "results.json").read_text())
    return {"task": task, "reward": reward, "seed": seed, "run": package_relative(rd),
            "reward_from": str(src), "source_score": src_score,
            "final": res["normalized_score"], "return_mean": res["eval_return_mean"],
            "length_mean": res.get("eval_length_mean"), "steps": res.get("steps"),
            "monitor_returns": [v for _, _, v in monitored_returns(rd)]}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m studies.reward_transfer", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=list(SOURCES), choices=list(SOURCES))
    p.add_argument("--rewards", nargs="+", default=list(REWARDS), choices=list(REWARDS))
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--out", type=Path, default=HERE / "reward_transfer_runs",
                   help="run directories (default: committed beside the JSON)")
    p.add_argument("--no-run", action="store_true", help="only summarise finished runs")
    a = p.parse_args(argv)
    path = HERE / "reward_transfer.json"
    old = json.loads(path.read_text()) if path.exists() else {}
    cells = {(c["task"], c["reward"]): c for c in old.get("cells", [])}
    for task in a.tasks:
        for reward in a.rewards:
            rows = [r for s in a.seeds
                    if (r := run_one(a.out, task, reward, s, a.steps, not a.no_run))]
            if not rows:
                continue
            fin = [r["final"] for r in rows]
            src = [r["source_score"] for r in rows if r["source_score"] is not None]
            cells[(task, reward)] = {
                "task": task, "reward": reward, "n": len(rows), "runs": rows,
                "final_mean": float(np.mean(fin)), "final_std": float(np.std(fin)),
                "source_mean": float(np.mean(src)) if src else None}
            write_result("reward_transfer", out_dir=HERE, payload={
                "steps": a.steps, "policy_init": "random (no BC)",
                "cells": sorted(cells.values(), key=lambda c: (c["task"], c["reward"]))})
    if cells:
        _plot(sorted(cells.values(), key=lambda c: (c["task"], c["reward"])),
              HERE / "reward_transfer.png")
    for c in sorted(cells.values(), key=lambda c: (c["task"], c["reward"])):
        print(f"{c['task']:>7} {c['reward']:>8}: n={c['n']} final {c['final_mean']:.3f} "
              f"+- {c['final_std']:.3f}" + (f" (source {c['source_mean']:.3f})"
                                             if c["source_mean"] is not None else ""))


def _plot(cells: list[dict], out: Path) -> None:
    import matplotlib  # imported here: only the figure needs it, with the Agg backend set first

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({c["task"] for c in cells})
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.5 * len(tasks), 3.3), squeeze=False,
                             sharey=True)
    for ax, task in zip(axes[0], tasks, strict=True):
        cs = [c for c in cells if c["task"] == task]
        for i, c in enumerate(cs):
            fin = [r["final"] for r in c["runs"]]
            ax.bar(i, np.mean(fin), yerr=np.std(fin), color=f"C{i}", alpha=0.7, capsize=3)
            ax.scatter([i] * len(fin), fin, color="k", s=8, zorder=3)
            if c["source_mean"] is not None:
                ax.hlines(c["source_mean"], i - 0.4, i + 0.4, colors="k", linestyles="--", lw=1)
        ax.set_xticks(range(len(cs)), [f"frozen {c['reward']}" for c in cs])
        ax.set_title(f"{task}: TRPO from scratch on a frozen reward")
        ax.grid(alpha=0.3, axis="y")
    axes[0][0].set_ylabel("normalised score (dashed: the source run)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
