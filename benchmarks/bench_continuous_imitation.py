"""Benchmark: WAIL vs GAIL vs BC on Hopper-v5 with 1 demonstration, 1M steps, 3 seeds.

Run from the repository root (about 1.5 hours on a busy 2-core machine; resumable: finished
runs are skipped, an interrupted run is resumed from its checkpoint)::

    OMP_NUM_THREADS=1 nohup nice python -m benchmarks.bench_continuous_imitation \\
        > scratch/bench_imitation.log 2>&1 &

Each run is ``python -m continuous.train`` with the defaults (plus monitoring evaluations
every 10 iterations for the curves) into ``runs/bench_imitation/``. After every run the
summary ``benchmarks/results/bench_continuous_imitation.json`` (per-run final 50-episode
returns, normalized scores, wall times; per-algorithm mean and std over seeds) and the curves
``benchmarks/results/bench_continuous_imitation.png`` are rewritten, and the run's small files
(``config.json``, ``metrics.jsonl``, ``results.json``, ``final_model.pt``: policy and learned
reward) are copied to ``benchmarks/results/bench_continuous_imitation_runs/RUN_NAME/`` for
notebook 06 and the docs.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np

from benchmarks._machine import RESULTS_DIR, peak_rss_mib, write_result
from continuous.envs import resolve_env_id
from continuous.plot import plot_runs
from continuous.train import TASK_DEFAULTS, TrainConfig, resume, train


def _find(out: Path, prefix: str) -> Path | None:
    runs = sorted(out.glob(prefix + "*"))
    return runs[-1] if runs else None


#: small files of a finished run committed with the summary (curves, reward surface, config)
KEEP = ("config.json", "metrics.jsonl", "results.json", "final_model.pt")


def _keep(run_dir: Path, dest: Path) -> None:
    """Copy a finished run's small files to ``dest`` (atomically per file)."""
    dest.mkdir(parents=True, exist_ok=True)
    for name in KEEP:
        src = run_dir / name
        if src.exists():
            tmp = dest / (name + ".tmp")
            shutil.copyfile(src, tmp)
            os.replace(tmp, dest / name)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="hopper")
    p.add_argument("--demos", type=int, default=1)
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--algos", nargs="+", default=["wail", "gail", "bc"])
    p.add_argument("--out", default="runs/bench_imitation")
    p.add_argument("--name", default="bench_continuous_imitation")
    p.add_argument("--extra", default="{}", help="JSON dict of TrainConfig overrides")
    a = p.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    extra = json.loads(a.extra)
    summary: dict = {"env": a.env, "demos": a.demos, "steps": a.steps, "seeds": a.seeds,
                     "overrides": extra, "runs": []}
    run_dirs = []
    for seed in a.seeds:
        for algo in a.algos:
            prefix = f"{a.env}__{algo}__d{a.demos}__s{seed}__"
            rd = _find(out, prefix)
            if rd is not None and (rd / "results.json").exists():
                res = json.loads((rd / "results.json").read_text())
            elif rd is not None and (rd / "checkpoint.pt").exists():
                print(f"resuming {rd}", flush=True)
                res = resume(rd, progress=False)
            else:
                kw = dict(TASK_DEFAULTS.get(resolve_env_id(a.env), {}))  # keyed by env id
                kw.update(env=a.env, algo=algo, demos=a.demos, steps=a.steps, seed=seed,
                          out=str(out), progress=False, monitor_episodes=5, monitor_every=10)
                kw.update(extra)
                t0 = time.time()
                print(f"start {prefix} at {time.strftime('%H:%M:%S')}", flush=True)
                res = train(TrainConfig(**kw))
                print(f"done {prefix} in {time.time() - t0:.0f}s: {res['eval_return_mean']:.1f}"
                      f" normalized {res['normalized_score']}", flush=True)
                rd = _find(out, prefix)
            run_dirs.append(rd)
            _keep(rd, RESULTS_DIR / f"{a.name}_runs" / rd.name)
            summary["runs"].append({"run_dir": str(rd), **{k: res[k] for k in (
                "algo", "seed", "steps", "wall_time_s", "eval_return_mean", "eval_return_std",
                "eval_length_mean", "normalized_score")}})
            per_algo = {}
            for algo_ in a.algos:
                sc = [r["normalized_score"] for r in summary["runs"] if r["algo"] == algo_
                      and r["normalized_score"] is not None]
                ret = [r["eval_return_mean"] for r in summary["runs"] if r["algo"] == algo_]
                wall = [r["wall_time_s"] for r in summary["runs"] if r["algo"] == algo_]
                if ret:
                    per_algo[algo_] = {"n_seeds": len(ret),
                                       "normalized_mean": float(np.mean(sc)) if sc else None,
                                       "normalized_std": float(np.std(sc)) if sc else None,
                                       "return_mean": float(np.mean(ret)),
                                       "wall_minutes_mean": float(np.mean(wall)) / 60}
            summary["per_algo"] = per_algo
            summary["peak_rss_mib"] = peak_rss_mib()
            summary["reference"] = res.get("reference")
            write_result(a.name, summary)
            try:
                plot_runs(run_dirs, RESULTS_DIR / f"{a.name}.png")
            except Exception as e:  # plotting must not stop the benchmark
                print(f"plot failed: {e}", flush=True)
    print(json.dumps(summary["per_algo"], indent=1))


if __name__ == "__main__":
    main()
