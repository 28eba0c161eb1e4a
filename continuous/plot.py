"""Training curves of runs: ``python -m continuous.plot RUN_DIR... [--out curves.png]``.

One panel per metric (true episode return during training, monitoring evaluations, the WAIL
dual objective / GAIL discriminator loss / BC loss, policy entropy), x axis = environment
steps. BC uses no environment steps: next to other runs its final evaluation is drawn as a
dashed level, alone its curves are against iterations. Each run is one colour, labelled by
its directory name.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

PANELS = (
    ("train/episode_return", "true episode return (monitoring)"),
    ("eval/return_mean", "deterministic evaluation return"),
    ("wail/dual_objective", "WAIL regularised OT dual (W estimate)"),
    ("gail/disc_loss", "GAIL discriminator loss"),
    ("bc/loss", "BC negative log-likelihood"),
    ("trpo/entropy", "policy entropy"),
)


def _save(fig, out: str | Path) -> Path:
    """Lay out, write ``fig`` as a PNG to ``out`` (parents created), close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def read_metrics(run_dir: str | Path) -> list[dict]:
    """The records of ``RUN_DIR/metrics.jsonl``."""
    p = Path(run_dir) / "metrics.jsonl"
    if not p.exists():
        raise FileNotFoundError(f"no metrics.jsonl in {run_dir}")
    return [json.loads(ln) for ln in p.read_text().splitlines() if ln.strip()]


def plot_runs(run_dirs: list[str | Path], out: str | Path) -> Path:
    """Draw the panels that at least one run has, save a PNG to ``out``, return its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {Path(d).name: read_metrics(d) for d in run_dirs}
    present = [(k, t) for k, t in PANELS
               if any(any(r.get(k) is not None for r in recs) for recs in runs.values())]
    if not present:
        raise ValueError("none of the runs has a plottable metric")
    fig, axes = plt.subplots(1, len(present), figsize=(4.5 * len(present), 3.6), squeeze=False)
    colors = {name: f"C{i % 10}" for i, name in enumerate(runs)}
    present_x = [n for n, recs in runs.items() if any(r.get("steps") for r in recs)]
    for ax, (key, title) in zip(axes[0], present, strict=True):
        for name, recs in runs.items():
            env_free = all(not r.get("steps") for r in recs)  # BC: no environment steps
            pts = [(r["iteration"] if env_free else r["steps"], r[key])
                   for r in recs if r.get(key) is not None]
            if not pts:
                continue
            xs, ys = zip(*pts, strict=True)
            if env_free and key == "eval/return_mean" and len(present_x) > 0:
                # BC uses no environment steps: its last evaluation as a dashed level
                ax.axhline(ys[-1], color=colors[name], ls="--", lw=1.2)
            else:
                ax.plot(xs, ys, label=name, lw=1.2, color=colors[name])
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("environment steps" if present_x else "iterations", fontsize=8)
        ax.grid(alpha=0.3)
    handles = [plt.Line2D([], [], color=c, label=n) for n, c in colors.items()]
    axes[0][0].legend(handles=handles, fontsize=6)
    return _save(fig, out)


def _group_name(run_dir: Path) -> str:
    """``{env}__{algo}__d{demos}`` of a run directory name (seed and time dropped)."""
    return "__".join(run_dir.name.split("__")[:3])


def plot_groups(run_dirs: list[str | Path], out: str | Path,
                keys=("eval/return_mean", "train/episode_return")) -> Path:
    """Mean +- std over seeds of each ``{env}__{algo}__d{demos}`` group, one panel per key,
    on the union grid of environment steps (linear interpolation); BC (no environment steps)
    as a dashed level: the mean of its runs' final evaluations (``results.json``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups: dict[str, list[list[dict]]] = {}
    finals: dict[str, list[float]] = {}
    for d in run_dirs:
        groups.setdefault(_group_name(Path(d)), []).append(read_metrics(d))
        res = Path(d) / "results.json"
        if res.exists():
            finals.setdefault(_group_name(Path(d)), []).append(
                json.loads(res.read_text())["eval_return_mean"])
    fig, axes = plt.subplots(1, len(keys), figsize=(5.5 * len(keys), 3.8), squeeze=False)
    for ax, key in zip(axes[0], keys, strict=True):
        for i, (name, runs) in enumerate(sorted(groups.items())):
            color = f"C{i % 10}"
            curves = [[(r["steps"], r[key]) for r in recs if r.get(key) is not None]
                      for recs in runs]
            curves = [c for c in curves if c]
            if not curves:
                continue
            if all(x == 0 for c in curves for x, _ in c):  # BC
                fin = finals.get(name, [])
                use_final = key == "eval/return_mean" and len(fin) == len(curves)
                level = float(np.mean(fin if use_final else [c[-1][1] for c in curves]))
                what = "final 50-episode eval" if use_final else "last value"
                ax.axhline(level, color=color, ls="--",
                           label=f"{name} (n={len(curves)}, {what})")
                continue
            grid = np.unique(np.concatenate([[x for x, _ in c] for c in curves]))
            ys = np.array([np.interp(grid, *zip(*c, strict=True)) for c in curves])
            m, sd = ys.mean(0), ys.std(0)
            ax.plot(grid, m, color=color, label=f"{name} (n={len(curves)})")
            ax.fill_between(grid, m - sd, m + sd, color=color, alpha=0.2)
        ax.set_title(dict(PANELS).get(key, key) + ": mean +- std over seeds", fontsize=9)
        ax.set_xlabel("environment steps", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _save(fig, out)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m continuous.plot", description=__doc__)
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    p.add_argument("--out", default=None,
                   help="PNG path (default: RUN_DIR/curves.png of the first run)")
    p.add_argument("--group", action="store_true",
                   help="average over seeds: one mean +- std curve per env/algo/demos")
    a = p.parse_args(argv)
    out = a.out or Path(a.run_dirs[0]) / "curves.png"
    print((plot_groups if a.group else plot_runs)(a.run_dirs, out))


if __name__ == "__main__":
    main()
