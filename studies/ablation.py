"""Ablation table: what drives the Hopper / Walker2d imitation result?

Run from the repository root (seconds; reads committed run files only)::

    python -m studies.ablation                       # table + figure from committed runs
    python -m studies.ablation --collect runs/sweeps  # first copy finished sweep runs in
    python -m studies.ablation --restore runs/sweeps  # next session: put interrupted ones back

Cells (1 demonstration with all its pairs, 1M steps, seeds 0-2, ``TASK_DEFAULTS`` otherwise):
the defaults are the committed benchmark runs (``bench_continuous_imitation*.json``; their
numerics are those of the ablation runs' code, checked bit-identical on a 2-iteration Hopper
run), the others come from the sweeps ``studies/ablation/*.toml``: WAIL with the
real-to-absorbing ground cost at 0.5x / 2x the expert's feature diameter or with absorbing
states off, GAIL with absorbing states off, WAIL and GAIL without BC initialisation, WAIL with
50 reward steps per iteration or reward lr 1e-4, and demonstrations with sampled actions.

``--collect DIR`` copies the small files of every *finished* run of ``DIR/{sweep}/runs/``
(``config.json``, ``results.json``, ``metrics.jsonl``, ``final_model.pt``) into
``studies/ablation/ablation_runs/{sweep}/``. Per run the table records the final
50-episode normalised score, the best monitored one, the episode length, and the late-training
(last 20 iterations) means of the attribution metrics: the survival gap
``wail/abs_potential_gap`` relative to the absorbing cost (1 = pinned at the Lipschitz bound),
the policy's absorbing mass in the reward minibatch, and ``wail/w1_real``; and early-training
(first 40 policy iterations) means: the survival incentive (a live step's mean reward minus the
absorbing step's), GAIL's discriminator accuracy, ``wail/w1_real`` and the episode length. Writes
``studies/ablation/ablation.json`` and ``ablation.png``.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from benchmarks._machine import RESULTS_DIR, write_result
from studies import sweep_store
from studies.stability import run_stability

HERE = Path(__file__).resolve().parent / "ablation"  # this study's grids and results
RUNS = HERE / "ablation_runs"
IN_PROGRESS = sweep_store.IN_PROGRESS
TAIL = 20  # iterations averaged for the late-training attribution metrics
EARLY = 40  # first policy iterations averaged for the early-training metrics


@dataclass(frozen=True)
class Cell:
    """One ablation cell: where its runs are and which settings select them."""

    label: str
    task: str
    algo: str
    source: str  # a committed benchmark's name, or a sweep's (its TOML stem)
    select: dict = field(default_factory=dict)  # config values a sweep run must have


BENCH = {"hopper": "bench_continuous_imitation", "walker": "bench_continuous_imitation_walker"}
CELLS = [
    Cell("WAIL, absorbing cost 1x (default)", "hopper", "wail", BENCH["hopper"]),
    Cell("WAIL, absorbing cost 0.5x", "hopper", "wail", "absorbing_cost",
         {"absorbing_cost_scale": 0.5}),
    Cell("WAIL, absorbing cost 2x", "hopper", "wail", "absorbing_cost",
         {"absorbing_cost_scale": 2.0}),
    Cell("WAIL, absorbing off", "hopper", "wail", "no_absorbing"),
    Cell("WAIL, no BC init", "hopper", "wail", "no_bc_init"),
    Cell("GAIL, absorbing on (default)", "hopper", "gail", BENCH["hopper"]),
    Cell("GAIL, absorbing off", "hopper", "gail", "no_absorbing"),
    Cell("GAIL, no BC init", "hopper", "gail", "no_bc_init"),
    Cell("WAIL, 50 reward steps per iteration", "hopper", "wail", "reward_steps"),
    Cell("WAIL, reward lr 1e-4", "hopper", "wail", "reward_lr"),
    Cell("WAIL, sampled-action demos", "hopper", "wail", "sampled_demos"),
    Cell("GAIL, sampled-action demos", "hopper", "gail", "sampled_demos"),
    Cell("BC, sampled-action demos", "hopper", "bc", "sampled_demos"),
    Cell("BC", "hopper", "bc", BENCH["hopper"]),
    Cell("WAIL, absorbing cost 1x (default)", "walker", "wail", BENCH["walker"]),
    Cell("WAIL, absorbing off", "walker", "wail", "no_absorbing"),
    Cell("WAIL, 50 reward steps per iteration", "walker", "wail", "reward_steps"),
    Cell("WAIL, reward lr 1e-4", "walker", "wail", "reward_lr"),
    Cell("GAIL, absorbing on (default)", "walker", "gail", BENCH["walker"]),
    Cell("GAIL, absorbing off", "walker", "gail", "no_absorbing"),
    Cell("BC", "walker", "bc", BENCH["walker"]),
]
SWEEPS = sorted({c.source for c in CELLS if not c.source.startswith("bench_")})


def collect(sweeps_dir: Path) -> list[Path]:
    """Copy the small files of finished sweep runs into :data:`RUNS` ``/{sweep}``; returns the
    new ones. Interrupted runs go to :data:`IN_PROGRESS` ``/{sweep}/{run}`` (checkpoint,
    config, metrics: under 1 MB each), so that a later session resumes them after
    ``--restore`` (:func:`studies.sweep_store.collect`)."""
    new = []
    for sweep in SWEEPS:
        new += sweep_store.collect(sweeps_dir / sweep / "runs", RUNS / sweep, IN_PROGRESS / sweep)
    return new


def restore(sweeps_dir: Path) -> list[Path]:
    """Copy the carried interrupted runs back to ``sweeps_dir/{sweep}/runs/{run}`` (where the
    sweep resumes them), and the committed finished ones (which the sweep then skips: their
    ``results.json`` and ``config.json`` are there); an existing directory is left alone."""
    out = []
    for sweep in SWEEPS:
        out += sweep_store.restore(sweeps_dir / sweep / "runs", IN_PROGRESS / sweep, RUNS / sweep)
    return out


def _cell_runs(cell: Cell) -> list[Path]:
    if cell.source.startswith("bench_"):
        data = json.loads((RESULTS_DIR / f"{cell.source}.json").read_text())
        return [RESULTS_DIR / f"{cell.source}_runs" / Path(r["run_dir"]).name
                for r in data["runs"] if r["algo"] == cell.algo]
    out = []
    for rd in sorted((RUNS / cell.source).glob(f"{cell.task}__{cell.algo}__*")):
        cfg = json.loads((rd / "config.json").read_text())["config"]
        if all(cfg.get(k) == v for k, v in cell.select.items()):
            out.append(rd)
    return out


def summarise(rd: Path) -> dict:
    """One run's scores and late-training attribution metrics."""
    res = json.loads((rd / "results.json").read_text())
    conf = json.loads((rd / "config.json").read_text())
    recs = [json.loads(ln) for ln in (rd / "metrics.jsonl").read_text().splitlines()
            if ln.strip()]
    recs = [r for r in recs if "trpo/kl" in r]  # policy iterations (not BC-only records)
    tail = recs[-TAIL:]

    def tail_mean(key: str) -> float | None:
        v = [r[key] for r in tail if r.get(key) is not None]
        return float(np.mean(v)) if v else None

    early = recs[:EARLY]

    def early_mean(fn) -> float | None:
        v = [fn(r) for r in early]
        v = [x for x in v if x is not None]
        return float(np.mean(v)) if v else None

    gamma = conf["config"]["gamma"]
    absorbing = conf["config"]["absorbing"]
    st = run_stability(rd) or {}
    abs_cost = conf.get("absorbing_cost")
    gap = tail_mean("wail/abs_potential_gap")
    return {"run": str(rd.relative_to(HERE.parent.parent)), "seed": res["seed"],
            "final": res["normalized_score"], "best_monitored": st.get("best_monitored"),
            "return_mean": res["eval_return_mean"], "length_mean": res.get("eval_length_mean"),
            "absorbing": conf["config"]["absorbing"], "absorbing_cost": abs_cost,
            "abs_potential_gap_tail": gap,
            "abs_gap_over_cost_tail": (gap / abs_cost if gap is not None and abs_cost
                                       and conf["config"]["absorbing"] else None),
            "abs_mass_policy_tail": tail_mean("wail/abs_mass_policy"),
            "w1_real_tail": tail_mean("wail/w1_real"),
            "entropy_final": recs[-1]["trpo/entropy"] if recs else None,
            # early training: the per-step reward of a live step over the absorbing state's
            # (reward/mean - (1 - gamma) * reward/absorbing_value: the survival incentive), the
            # discriminator's accuracy (GAIL) and the episode length
            "survival_incentive_early": early_mean(
                lambda r: r["reward/mean"] - (1 - gamma) * r["reward/absorbing_value"]
                if absorbing and "reward/absorbing_value" in r else None),
            "disc_acc_early": early_mean(
                lambda r: 0.5 * (r["gail/expert_acc"] + r["gail/policy_acc"])
                if "gail/expert_acc" in r else None),
            "w1_real_early": early_mean(lambda r: r.get("wail/w1_real")),
            "length_early": early_mean(lambda r: r.get("train/episode_length"))}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m studies.ablation", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--collect", type=Path, metavar="DIR",
                   help="sweep output root holding {sweep}/runs/ (e.g. runs/sweeps)")
    p.add_argument("--restore", type=Path, metavar="DIR",
                   help="copy the carried interrupted runs back under DIR/{sweep}/runs/ and exit")
    a = p.parse_args(argv)
    if a.restore is not None:
        for d in restore(a.restore):
            print(f"restored {d}")
        return
    if a.collect is not None:
        for d in collect(a.collect):
            print(f"collected {d}")
    cells = []
    for c in CELLS:
        rows = [summarise(rd) for rd in _cell_runs(c)]
        fin = [r["final"] for r in rows]
        cells.append({"label": c.label, "task": c.task, "algo": c.algo, "source": c.source,
                      "select": c.select, "n": len(rows), "runs": rows,
                      "final_mean": float(np.mean(fin)) if rows else None,
                      "final_std": float(np.std(fin)) if rows else None})
    write_result("ablation", out_dir=HERE, payload={"demos": 1, "steps": 1_000_000, "tail_iterations": TAIL,
                                      "early_iterations": EARLY, "cells": cells})
    plot(cells, HERE / "ablation.png")
    for c in cells:
        s = (f"{c['final_mean']:.3f} +- {c['final_std']:.3f}" if c["n"] else "not run")
        print(f"{c['task']:>7} {c['label']:<36} n={c['n']} {s}")


def plot(cells: list[dict], out: Path) -> Path:
    """Final normalised score per cell (bar: mean, dots: seeds), one panel per task."""
    import matplotlib  # imported here: only the figure needs it, with the Agg backend set first

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(dict.fromkeys(c["task"] for c in cells))
    fig, axes = plt.subplots(1, len(tasks), figsize=(6.5 * len(tasks), 3.8), squeeze=False)
    colors = {"wail": "C0", "gail": "C1", "bc": "C2"}
    for ax, task in zip(axes[0], tasks, strict=True):
        cs = [c for c in cells if c["task"] == task]
        for i, c in enumerate(cs):
            if not c["n"]:
                ax.text(i, 0.02, "not run", rotation=90, ha="center", va="bottom", fontsize=7)
                continue
            fin = [r["final"] for r in c["runs"]]
            ax.bar(i, np.mean(fin), color=colors[c["algo"]], alpha=0.6)
            ax.scatter([i] * len(fin), fin, color="k", s=8, zorder=3)
        ax.set_xticks(range(len(cs)), [c["label"] for c in cs], rotation=60, ha="right",
                      fontsize=7)
        ax.set_title(f"{task}, 1 demo, 1M steps")
        ax.axhline(1.0, color="k", lw=0.5)
        ax.grid(alpha=0.3, axis="y")
    axes[0][0].set_ylabel("final normalised score")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


if __name__ == "__main__":
    main()
