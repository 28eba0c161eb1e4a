r"""What the WAIL ground cost sees: each observation group's share of the cost over a run.

Run from the repository root (seconds; reads committed run files only)::

    python -m studies.cost_feature_groups RUN_DIR [RUN_DIR ...]

Each run must have been trained with ``--log-cost-shares``: every iteration then logs
``cost_share/{group}`` (``continuous.rewards.cost_shares``), the group's part of the squared
scaled ground-cost distance between the expert's and the policy's real samples of that reward
step,

.. math::
    \text{share}_g = \sum_{k\in g} S_k \Big/ \sum_k S_k, \qquad
    S_k = \sum_{i,j} (\tilde x_{ik} - \tilde y_{jk})^2,

so the shares of one iteration sum to 1 (groups: ``continuous.obs_groups``, e.g. Ant-v5's
``qpos``, ``qvel``, ``cfrc_ext`` and the actions). For each run this writes the mean share of
each group over the first and the last tenth of the iterations and over the whole run, and each
group's share of the *features* (its number of coordinates over all of them: the share it
would have if every coordinate differed alike). Writes
``studies/cost_feature_groups/cost_feature_groups.json`` and ``.png``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from benchmarks._machine import write_result
from continuous._io import read_metrics
from continuous.envs import env_spec
from continuous.rewards import cost_feature_groups

HERE = Path(__file__).resolve().parent / "cost_feature_groups"
PREFIX = "cost_share/"


def shares(rows: list[dict]) -> tuple[list[str], np.ndarray, np.ndarray]:
    """``(groups, iterations, shares)``: the logged groups in their order, the iterations that
    logged them and the (iterations, groups) array of shares."""
    groups: list[str] = []
    for r in rows:
        for k in r:
            if k.startswith(PREFIX) and k[len(PREFIX):] not in groups:
                groups.append(k[len(PREFIX):])
    if not groups:
        return groups, np.zeros(0, dtype=int), np.zeros((0, 0))
    keep = [r for r in rows if all(r.get(PREFIX + g) is not None for g in groups)]
    its = np.array([r["iteration"] for r in keep], dtype=int)
    arr = np.array([[r[PREFIX + g] for g in groups] for r in keep], dtype=float).reshape(-1, len(groups))
    return groups, its, arr


def summarize(groups: list[str], arr: np.ndarray, feature_counts: dict[str, int]) -> dict:
    """Mean share per group over the first tenth, the last tenth and all iterations, and the
    group's share of the features."""
    if arr.shape[0] == 0:
        raise ValueError("the run logged no cost_share/ metrics (train it with --log-cost-shares)")
    n = arr.shape[0]
    tenth = max(1, n // 10)
    total = sum(feature_counts.values())
    return {g: {"first_tenth": float(arr[:tenth, i].mean()),
                "last_tenth": float(arr[-tenth:, i].mean()),
                "all": float(arr[:, i].mean()),
                "features": feature_counts.get(g, 0),
                "feature_share": feature_counts.get(g, 0) / total if total else None}
            for i, g in enumerate(groups)}


def study(run_dirs: list[Path]) -> dict:
    rows_out = []
    for d in run_dirs:
        doc = json.loads((d / "config.json").read_text())
        cfg = doc["config"]
        spec = env_spec(cfg["env"])
        counts = dict(cost_feature_groups(spec, cfg.get("cost_obs_groups", "")))
        groups, its, arr = shares(read_metrics(d))
        res = d / "results.json"
        rows_out.append({"run": d.name, "env_id": doc["env_id"], "algo": cfg["algo"],
                         "seed": cfg["seed"], "demo_subsample": cfg.get("demo_subsample", 1),
                         "cost_obs_groups": cfg.get("cost_obs_groups", ""),
                         "normalized_score": (json.loads(res.read_text()).get("normalized_score")
                                              if res.exists() else None),
                         "iterations": its.tolist(), "groups": groups,
                         "shares": arr.tolist(), "summary": summarize(groups, arr, counts)})
    return {"runs": rows_out}


def draw(data: dict, path: Path) -> None:
    """Each run's group shares over its iterations (stacked)."""
    import matplotlib  # plotting only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = data["runs"]
    fig, axes = plt.subplots(1, len(runs), figsize=(5 * len(runs), 3.4), squeeze=False)
    for ax, r in zip(axes[0], runs, strict=True):
        arr = np.asarray(r["shares"])
        ax.stackplot(r["iterations"], arr.T, labels=r["groups"])
        ax.set_title(f"{r['env_id']} {r['algo'].upper()} seed {r['seed']}", fontsize=9)
        ax.set_xlabel("iteration")
        ax.set_ylabel("share of the squared ground cost")
        ax.set_ylim(0, 1)
        ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m studies.cost_feature_groups",
                                 description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dirs", nargs="+", type=Path,
                    help="run directories trained with --log-cost-shares")
    a = ap.parse_args(argv)
    try:
        data = study(a.run_dirs)
    except (ValueError, OSError) as e:
        ap.exit(2, f"error: {e}\n")
    out = write_result("cost_feature_groups", data, HERE)
    draw(data, HERE / "cost_feature_groups.png")
    print(out)


if __name__ == "__main__":
    main()
