"""Study: does a converged WAIL policy get lost late in training? CartPole, 1 demo.

Run from the repository root (about 1.5 CPU-minutes per run; resumable: finished runs are
read back, not re-run)::

    OMP_NUM_THREADS=1 nohup nice python -m studies.late_collapse > scratch/lc.log 2>&1 &

Issue: with the shipped CartPole defaults, WAIL seed 0 reached 500 by iteration ~80, held it,
then decayed (final normalised score 0.666), while GAIL held 500 on three seeds. This runs WAIL
on CartPole (``TASK_DEFAULTS``, 200k steps, monitoring every 5 iterations with 5 deterministic
episodes) for several seeds under each candidate cause's remedy:

* ``base``: the CartPole defaults before this study (reward lr 3e-4; now 1e-4);
* ``lr1e-4``: reward learning rate 3e-4 → 1e-4 (the potential follows minibatch noise less once
  the measures match);
* ``ent0.01``: entropy weight λ = 0.01 (Eq. (policy_gradient)'s causal-entropy term, against
  entropy collapse);

and records per run the final 50-episode score, the best monitored score, final − best, the
fraction of monitoring evaluations at the maximum return after the first one there (how well
the policy *holds*), and the policy entropy at the end. Writes
``studies/late_collapse/late_collapse.json`` and ``late_collapse.png``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from benchmarks._machine import write_result
from continuous.train import TASK_DEFAULTS, TrainConfig, train
from studies.stability import monitored_returns, run_stability

HERE = Path(__file__).resolve().parent / "late_collapse"  # this study's grids and results

CONFIGS = {"base": {"reward_lr": 3e-4}, "lr1e-4": {"reward_lr": 1e-4}, "ent0.01": {"entropy_weight": 0.01}}


def _run_dir(out: Path, name: str, seed: int) -> Path | None:
    runs = sorted(d for d in (out / name).glob(f"cartpole__wail__d1__s{seed}__*")
                  if (d / "results.json").exists())
    return runs[-1] if runs else None


def summarise(run_dir: Path) -> dict:
    """Final score, best monitored score and how well the maximum is held, for one run
    (:func:`studies.stability.run_stability` plus the holding statistics)."""
    st = run_stability(run_dir)
    ev = monitored_returns(run_dir)
    top = max(v for _, _, v in ev)
    first = next(i for i, (_, _, v) in enumerate(ev) if v == top)
    recs = [json.loads(ln) for ln in (run_dir / "metrics.jsonl").read_text().splitlines()
            if ln.strip()]
    res = json.loads((run_dir / "results.json").read_text())
    return {"run": st["run"], "seed": st["seed"], "final": st["final"],
            "best_monitored": st["best_monitored"], "final_minus_best": st["final_minus_best"],
            "first_best_iteration": st["best_iteration"],
            "held_fraction_after_first_best": float(np.mean([v == top for _, _, v in ev[first:]])),
            "monitor_returns": [v for _, _, v in ev],
            "final_entropy": recs[-1]["trpo/entropy"], "iterations": res["iterations"]}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m studies.late_collapse", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    p.add_argument("--out", type=Path, default=Path("runs/late_collapse"))
    p.add_argument("--no-run", action="store_true", help="only summarise finished runs")
    a = p.parse_args(argv)
    summary: dict = {"env": "cartpole", "algo": "wail", "demos": 1, "configs": {}}
    for name in a.configs:
        rows = []
        for seed in a.seeds:
            rd = _run_dir(a.out, name, seed)
            if rd is None and not a.no_run:
                kw = dict(TASK_DEFAULTS["CartPole-v1"]) | CONFIGS[name]
                train(TrainConfig(env="cartpole", algo="wail", seed=seed, progress=False,
                                  out=str(a.out / name), monitor_episodes=5, monitor_every=5,
                                  **kw))
                rd = _run_dir(a.out, name, seed)
            if rd is not None:
                rows.append(summarise(rd))
        fm = [r["final_minus_best"] for r in rows]
        summary["configs"][name] = {
            "overrides": CONFIGS[name], "runs": rows, "n": len(rows),
            "final_mean": float(np.mean([r["final"] for r in rows])) if rows else None,
            "final_minus_best_mean": float(np.mean(fm)) if rows else None,
            "n_lost": int(sum(x < -0.05 for x in fm)),
            "held_mean": float(np.mean([r["held_fraction_after_first_best"] for r in rows]))
            if rows else None}
        write_result("late_collapse", summary, HERE)
    _plot(summary, HERE / "late_collapse.png")
    for name, c in summary["configs"].items():
        print(f"{name:>8}: n={c['n']} final {c['final_mean']:.3f}, final-best "
              f"{c['final_minus_best_mean']:+.3f}, lost {c['n_lost']}, held {c['held_mean']:.2f}")


def _plot(summary: dict, out: Path) -> None:
    import matplotlib  # imported here: only the figure needs it, with the Agg backend set first

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary["configs"])
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.2), squeeze=False,
                             sharey=True)
    for ax, name in zip(axes[0], names, strict=True):
        for r in summary["configs"][name]["runs"]:
            ax.plot(np.arange(1, len(r["monitor_returns"]) + 1) * 5, r["monitor_returns"],
                    lw=1, label=f"s{r['seed']} final {r['final']:.2f}")
        ax.set_title(f"WAIL CartPole, {name}")
        ax.set_xlabel("iteration")
        ax.legend(fontsize=6)
    axes[0][0].set_ylabel("monitored return (5 det. episodes)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
