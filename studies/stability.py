"""Late collapse at a glance: final score minus best monitored score, for every run.

Run from the repository root (seconds; reads committed run files only)::

    python -m studies.stability [RUN_DIR ...]

With no arguments it reads every run directory committed under ``benchmarks/results/*_runs/``
that has ``metrics.jsonl`` (with monitoring evaluations, ``eval/return_mean``) and
``results.json``. For each run it reports the best monitored deterministic return (5 episodes
every 10 iterations), the final 50-episode evaluation, and their difference, all as normalised
scores with the run's own reference (``results.json``'s ``reference``: the shipped expert's and
a random policy's returns). A run that converged and kept its policy has a difference near 0
(monitoring uses 5 episodes, so ±0.05 is noise); a large negative value is a policy that was
found and then lost (issue: CartPole WAIL seed 0 reached 500 by iteration ~80 and ended at 340).
Writes ``studies/stability/stability.json`` and ``stability.png``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from benchmarks._machine import write_result
from report._paths import result_dirs

HERE = Path(__file__).resolve().parent / "stability"  # this study's grids and results


def monitored_returns(run_dir: Path) -> list[tuple[int, int, float]]:
    """(iteration, steps, deterministic return) of every monitoring evaluation of a run."""
    evals = []
    for ln in (run_dir / "metrics.jsonl").read_text().splitlines():
        if ln.strip():
            rec = json.loads(ln)
            if rec.get("eval/return_mean") is not None:
                evals.append((rec["iteration"], rec["steps"], rec["eval/return_mean"]))
    return evals


def run_stability(run_dir: Path) -> dict | None:
    """The stability record of one run, or ``None`` when it has no monitoring evaluations."""
    res = json.loads((run_dir / "results.json").read_text())
    ref = res.get("reference")
    evals = monitored_returns(run_dir)
    if not evals or ref is None or ref["expert"] == ref["random"]:
        return None

    def norm(x: float) -> float:
        return (x - ref["random"]) / (ref["expert"] - ref["random"])

    best = max(evals, key=lambda e: e[2])
    return {"run": run_dir.name, "env_id": res["env_id"], "algo": res["algo"],
            "seed": res["seed"], "best_monitored": norm(best[2]), "best_iteration": best[0],
            "best_steps": best[1], "final": res["normalized_score"],
            "final_minus_best": res["normalized_score"] - norm(best[2]),
            "n_monitor_evals": len(evals)}


def plot(records: list[dict], out: Path) -> Path:
    """Horizontal bars of final − best per run, grouped by task and algorithm."""
    import matplotlib  # imported here: only the figure needs it, with the Agg backend set first

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = sorted(records, key=lambda r: (r["env_id"], r["algo"], r["seed"]))
    colors = {"wail": "tab:blue", "gail": "tab:orange", "bc": "tab:green", "rl": "tab:gray"}
    fig, ax = plt.subplots(figsize=(7, 0.28 * len(recs) + 1.2))
    y = range(len(recs))
    ax.barh(list(y), [r["final_minus_best"] for r in recs],
            color=[colors.get(r["algo"], "k") for r in recs])
    ax.set_yticks(list(y), [f"{r['env_id']} {r['algo']} s{r['seed']}" for r in recs], fontsize=7)
    ax.axvline(0, color="k", lw=0.8)
    ax.axvspan(-0.05, 0.05, color="0.9", zorder=0)
    ax.set_xlabel("final score − best monitored score (normalised; grey: ±0.05 noise band)")
    ax.invert_yaxis()
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m studies.stability", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dirs", nargs="*", type=Path)
    p.add_argument("--name", default="stability")
    a = p.parse_args(argv)
    dirs = a.run_dirs or sorted(d for base in result_dirs() for d in base.glob("*_runs/*")
                                if (d / "metrics.jsonl").exists()
                                and (d / "results.json").exists())
    records = [r for d in dirs if (r := run_stability(d)) is not None]
    if not records:
        p.exit(2, "error: no run with monitoring evaluations and results.json\n")
    write_result(a.name, out_dir=HERE, payload={"runs": records,
                          "worst": min(records, key=lambda r: r["final_minus_best"])})
    plot(records, HERE / f"{a.name}.png")
    for r in records:
        print(f"{r['env_id']:>15} {r['algo']:>4} s{r['seed']}: best {r['best_monitored']:.3f} "
              f"(it {r['best_iteration']}), final {r['final']:.3f}, "
              f"final-best {r['final_minus_best']:+.3f}")


if __name__ == "__main__":
    main()
