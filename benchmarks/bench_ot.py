"""Benchmark: exact W1 + all-pairs 1-Lipschitz potential vs POT, HiGHS and cvxpy; graph W1.

Run from the repository root (takes a few minutes; results are checkpointed after every
measurement into ``benchmarks/results/bench_ot.json``)::

    nice python -m benchmarks.bench_ot            # full run
    nice python -m benchmarks.bench_ot --quick    # smaller sizes, for a smoke test

Dense part: for n state-actions, a random point cloud in R^4 (a stand-in for ``sa_features``)
gives the Euclidean cost; the measures are Dirichlet(1) (full support, the hardest case for
the network simplex). ``wail_ref.wasserstein(method="emd")`` (validation + POT network
simplex + c-transform completion + all-pairs Lipschitz certificate) is timed against POT's
``ot.emd2`` on the same arrays (interleaved, best of ``repeats``); the independent routes
(HiGHS primal / dual, cvxpy) are timed while they stay under a time budget, and skipped above
it (recorded as such). Graph part: ``wasserstein_graph`` on ``gridworld_sa_graph`` grids of
1e4, 1e5, 1e6 state-actions; the 1e6 LP is only attempted when the extrapolated time fits the
budget.
"""

from __future__ import annotations

import argparse
import gc
import os
import time
import tracemalloc

import numpy as np
import ot as pot

from benchmarks._machine import peak_rss_mib, write_result
from wail_ref.costs import euclidean_cost, graph_shortest_path_cost, gridworld_sa_graph
from wail_ref.ot import lipschitz_violation, wasserstein, wasserstein_graph

NAME = "bench_ot"


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return time.perf_counter() - t0, out


def _heap_peak_mib(fn, *args, **kwargs) -> float:
    """Peak of Python-tracked allocations (numpy arrays included; POT's C++ heap is not)."""
    gc.collect()
    tracemalloc.start()
    fn(*args, **kwargs)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 2**20


def dense(sizes, repeats, budget_s, payload, save):
    rng = np.random.default_rng(0)
    rows = payload.setdefault("dense", [])
    measured: dict[str, tuple[int, float]] = {}  # method -> (n, seconds) of its last run
    for n in sizes:
        x = rng.normal(size=(n, 4))
        cost = euclidean_cost(x)
        p, q = rng.dirichlet(np.ones(n)), rng.dirichlet(np.ones(n))
        row = {"n": n}
        t_pot, t_ours = [], []
        for _ in range(repeats):  # interleave to share machine noise
            t, w_pot = _timed(pot.emd2, p, q, cost, numItermax=100_000_000)
            t_pot.append(t)
            t, res = _timed(wasserstein, p, q, cost, method="emd")
            t_ours.append(t)
        row["pot_emd2_s"] = min(t_pot)
        row["ours_emd_s"] = min(t_ours)
        row["ratio_ours_vs_pot"] = min(t_ours) / min(t_pot)
        row["abs_value_diff_vs_pot"] = abs(res.value - float(w_pot))
        row["potential_lipschitz_violation"] = lipschitz_violation(res.potential, cost)
        row["dual_gap"] = abs(res.value - float(res.potential @ (q - p)))
        row["heap_peak_mib_pot_emd2"] = _heap_peak_mib(pot.emd2, p, q, cost, numItermax=10**8)
        row["heap_peak_mib_ours"] = _heap_peak_mib(wasserstein, p, q, cost)
        row["cost_matrix_mib"] = cost.nbytes / 2**20
        for method in ("highs_primal", "highs_dual", "cvxpy"):
            key = f"{method}_s"
            if method in measured:
                # LP work grows ~6x per doubling of n here; skip when that busts the budget
                n_prev, t_prev = measured[method]
                estimate = t_prev * 6.0 ** np.log2(n / n_prev)
                if estimate > budget_s:
                    row[key] = None
                    row[f"{method}_note"] = (
                        f"skipped: measured {t_prev:.1f} s at n={n_prev}; extrapolated "
                        f"{estimate:.0f} s here (x6 per doubling) > budget {budget_s:.0f} s"
                    )
                    continue
            t, r = _timed(wasserstein, p, q, cost, method=method)
            measured[method] = (n, t)
            row[key] = t
            row[f"{method}_ratio_vs_pot"] = t / min(t_pot)
            row[f"{method}_abs_value_diff_vs_pot"] = abs(r.value - float(w_pot))
        row["peak_rss_mib_so_far"] = peak_rss_mib()
        rows.append(row)
        print(row, flush=True)
        save()
        del cost
        gc.collect()


def graph(sides, budget_s, payload, save):
    rng = np.random.default_rng(1)
    out = payload.setdefault("graph", {})
    # correctness anchor: a small gridworld against ot.emd on the all-pairs metric
    g = gridworld_sa_graph(10, 10, walls=[(3, k) for k in range(7)])
    d = graph_shortest_path_cost(g)
    p, q = rng.dirichlet(np.ones(g.n_nodes)), rng.dirichlet(np.ones(g.n_nodes))
    t_g, r_g = _timed(wasserstein_graph, p, q, g)
    t_e, w_e = _timed(pot.emd2, p, q, d, numItermax=10**8)
    out["check_10x10_walls"] = {
        "n": g.n_nodes,
        "graph_ipm_s": t_g,
        "pot_emd2_allpairs_s": t_e,
        "abs_value_diff": abs(r_g.value - float(w_e)),
        "potential_lipschitz_violation": lipschitz_violation(r_g.potential, d),
    }
    save()
    rows = out.setdefault("grids", [])
    last = None
    for side in sides:
        t0 = time.perf_counter()
        g = gridworld_sa_graph(side, side)
        t_build = time.perf_counter() - t0
        n = g.n_nodes
        p = rng.dirichlet(np.ones(n))
        q = rng.dirichlet(np.ones(n))
        row = {"side": side, "n": n, "edges": g.n_edges, "build_graph_s": t_build}
        if last is not None and last[1] * (n / last[0]) ** 1.6 > budget_s:
            row["lp_s"] = None
            row["note"] = (
                f"LP skipped: {last[1]:.1f} s at n={last[0]}, extrapolated "
                f"{last[1] * (n / last[0]) ** 1.6:.0f} s (> budget {budget_s:.0f} s; observed "
                "scaling of HiGHS IPM here is ~n^1.5)"
            )
        else:
            t, res = _timed(wasserstein_graph, p, q, g)
            row["lp_s"] = t
            row["value"] = res.value
            row["dual_gap"] = abs(res.value - float(res.potential @ (q - p)))
            u, v = g.edges[:, 0], g.edges[:, 1]
            row["edge_lipschitz_violation"] = float(
                np.max(np.abs(res.potential[u] - res.potential[v]) - g.weights)
            )
            last = (n, t)
        row["peak_rss_mib_so_far"] = peak_rss_mib()
        rows.append(row)
        print(row, flush=True)
        save()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    ap.add_argument("--budget", type=float, default=60.0, help="per-measurement budget (s)")
    args = ap.parse_args()
    sizes = [100, 200] if args.quick else [250, 500, 1000, 2000, 4000]
    sides = [10, 20] if args.quick else [50, 158, 500]
    repeats = 1 if args.quick else 3
    payload: dict = {
        "description": (
            "Exact W1 + all-pairs 1-Lipschitz potential (wail_ref.wasserstein, method='emd') "
            "vs POT ot.emd2 on the same arrays (best of repeats, interleaved); independent "
            "routes HiGHS primal/dual and cvxpy (CLARABEL) while under budget; graph W1 "
            "(Beckmann min-cost flow, HiGHS IPM without crossover) on gridworld S x A graphs."
        ),
        "target": {"ratio_ours_vs_pot": "<= 1.2", "graph_1e5_s": "< 10"},
        "settings": {
            "repeats": repeats,
            "budget_s": args.budget,
            "quick": args.quick,
            "thread_env": {
                k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
            },
            "load_average_at_start": os.getloadavg(),
        },
    }

    def save() -> None:
        write_result(NAME + ("_quick" if args.quick else ""), payload)

    dense(sizes, repeats, args.budget, payload, save)
    graph(sides, args.budget * 5, payload, save)
    print("wrote", write_result(NAME + ("_quick" if args.quick else ""), payload))


if __name__ == "__main__":
    main()
