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

Two sets of source runs (``--sources``, :data:`SOURCE_SETS`), each with its own results:

* ``first_policy_step`` (default): the 1-demo, all-pairs runs of the first MuJoCo policy step
  (``bench_continuous_imitation*.json``, seeds 0-2); its committed runs were re-trained with the
  policy settings of that time (a run started now takes today's); ``reward_transfer.json``,
  ``reward_transfer_runs/``.
* ``paper_protocol``: the 1-demo, every-20th-pair runs of the policy step of 2026-12-23
  (Hopper from ``hopper_ten_seeds.json``, Walker2d from ``walker_ten_seeds.json``;
  function-preserving observation statistics, those tasks' default until 2026-12-25), seeds
  0-9, re-trained with the settings of that step (a run started now takes today's: on
  these two tasks plain statistics updates after a one-rollout warm-up, ``obs_norm_warmup``); ``reward_transfer_paper_protocol.json``,
  ``reward_transfer_paper_protocol_runs/``. (Its seeds 0-4 ran first, when Hopper's grid was
  ``one_demo_five_seeds.json``: the same runs, whose directories ``hopper_ten_seeds.toml``
  copies, so their ``config.json`` names that folder.)

Run from the repository root (about 2-5 CPU-minutes per MuJoCo run on the 16x128 policy step, 6-14
on the first; resumable: finished runs are read back, interrupted ones resume from their
checkpoint)::

    OMP_NUM_THREADS=1 nohup nice python -m studies.reward_transfer > scratch/rt.log 2>&1 &
    python -m studies.reward_transfer --sources paper_protocol --rewards wail survival
    python -m studies.reward_transfer --no-run        # only summarise what has finished

Writes ``studies/reward_transfer/{name}.json`` (each run: its final 50-episode score, the
source run's own score, the monitored curve) and ``{name}.png``; the run directories go
to ``studies/reward_transfer/{name}_runs/`` (``--out``), whose small files are committed.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks._machine import RESULTS_DIR, write_result
from continuous.train import TrainConfig, package_relative, resume, train
from studies.stability import monitored_returns

HERE = Path(__file__).resolve().parent / "reward_transfer"  # this study's grids and results

@dataclass(frozen=True)
class SourceSet:
    """Where the rewards to transfer come from: per task, a committed result in
    ``benchmarks/results/`` (a benchmark's ``runs`` or a sweep table's ``rows``) whose run
    directories are in ``{name}_runs/``, the demonstration subsampling ``k`` of the runs taken
    (``None``: the file has one), the results' name in this study's folder, and the seeds."""

    files: dict[str, str]
    k: int | None
    name: str
    seeds: tuple[int, ...]


#: The committed imitation runs whose rewards are transferred (module docstring).
SOURCE_SETS = {
    "first_policy_step": SourceSet({"hopper": "bench_continuous_imitation",
                                    "walker": "bench_continuous_imitation_walker"},
                                   None, "reward_transfer", (0, 1, 2)),
    "paper_protocol": SourceSet({"hopper": "hopper_ten_seeds", "walker": "walker_ten_seeds"},
                                20, "reward_transfer_paper_protocol", tuple(range(10))),
}
REWARDS = ("wail", "gail", "survival")
#: the tasks some source set has runs of
TASKS = sorted({t for s in SOURCE_SETS.values() for t in s.files})


def source_run(task: str, algo: str, seed: int,
               sources: SourceSet = SOURCE_SETS["first_policy_step"]) -> tuple[Path, float]:
    """The committed imitation run of ``task``/``algo``/``seed`` in ``sources`` (repo-relative
    directory) and its own final normalised score."""
    name = sources.files[task]
    data = json.loads((RESULTS_DIR / f"{name}.json").read_text())
    for r in data.get("runs", data.get("rows", [])):
        if r["algo"] != algo or r["seed"] != seed or r.get("status", "ok") != "ok":
            continue
        if sources.k is not None and r.get("demo_subsample", 1) != sources.k:
            continue
        d = RESULTS_DIR / f"{name}_runs" / Path(r["run_dir"]).name
        if not (d / "final_model.pt").exists():
            raise FileNotFoundError(f"{d}: no final_model.pt (the source run's reward)")
        # repo-relative (as the run is started from the root), so config.json is portable
        return Path(package_relative(d)), r["normalized_score"]
    raise KeyError(f"{name}.json has no finished {algo} run of seed {seed}"
                   + (f" with every {sources.k}th pair" if sources.k else ""))


def run_one(out: Path, task: str, reward: str, seed: int, steps: int, do_run: bool,
            sources: SourceSet = SOURCE_SETS["first_policy_step"]) -> dict | None:
    """Train (or resume, or read back) one transfer run; ``None`` if not finished."""
    rd = out / f"{task}__rl__{reward}__s{seed}"
    src, src_score = (Path("survival"), None) if reward == "survival" else \
        source_run(task, reward, seed, sources)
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
    p.add_argument("--sources", default="first_policy_step", choices=list(SOURCE_SETS),
                   help="which committed imitation runs give the rewards (module docstring)")
    p.add_argument("--tasks", nargs="+", default=TASKS, choices=TASKS)
    p.add_argument("--rewards", nargs="+", default=list(REWARDS), choices=list(REWARDS))
    p.add_argument("--seeds", type=int, nargs="+", default=None,
                   help="default: the source set's seeds")
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--out", type=Path, default=None,
                   help="run directories (default: {name}_runs/, committed beside the JSON)")
    p.add_argument("--no-run", action="store_true", help="only summarise finished runs")
    a = p.parse_args(argv)
    sources = SOURCE_SETS[a.sources]
    seeds = list(sources.seeds) if a.seeds is None else a.seeds
    out = HERE / f"{sources.name}_runs" if a.out is None else a.out
    path = HERE / f"{sources.name}.json"
    old = json.loads(path.read_text()) if path.exists() else {}
    cells = {(c["task"], c["reward"]): c for c in old.get("cells", [])}
    changed = False  # a summary that moves no cell leaves the JSON (and its timestamp) alone
    for task in a.tasks:
        for reward in a.rewards:
            rows = [r for s in seeds
                    if (r := run_one(out, task, reward, s, a.steps, not a.no_run, sources))]
            if not rows:
                continue
            fin = [r["final"] for r in rows]
            src = [r["source_score"] for r in rows if r["source_score"] is not None]
            cell = {
                "task": task, "reward": reward, "n": len(rows), "runs": rows,
                "final_mean": float(np.mean(fin)), "final_std": float(np.std(fin)),
                "source_mean": float(np.mean(src)) if src else None}
            if cells.get((task, reward)) == cell:
                continue
            cells[(task, reward)], changed = cell, True
            write_result(sources.name, out_dir=HERE, payload={
                "steps": a.steps, "policy_init": "random (no BC)", "sources": a.sources,
                "source_files": sources.files, "source_k": sources.k,
                "cells": sorted(cells.values(), key=lambda c: (c["task"], c["reward"]))})
    png = HERE / f"{sources.name}.png"
    if cells and (changed or not png.exists()):
        _plot(sorted(cells.values(), key=lambda c: (c["task"], c["reward"])), png)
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
