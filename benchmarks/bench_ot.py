"""Benchmark: exact W1 + all-pairs 1-Lipschitz potential vs POT, HiGHS and cvxpy; graph W1.

Run from the repository root (takes a few minutes; results are checkpointed after every
measurement into ``benchmarks/results/bench_ot.json``)::

    nice python -m benchmarks.bench_ot                # full run (dense and graph parts)
    nice python -m benchmarks.bench_ot --only graph   # graph part only; keeps the dense results
    nice python -m benchmarks.bench_ot --quick        # smaller sizes, for a smoke test

Dense part: for n state-actions, a random point cloud in R^4 (a stand-in for ``sa_features``)
gives the Euclidean cost; the measures are Dirichlet(1) (full support, the hardest case for
the network simplex). ``wail_ref.wasserstein(method="emd")`` (validation + POT network
simplex + c-transform completion + all-pairs Lipschitz certificate) is timed against POT's
``ot.emd2`` on the same arrays (interleaved, best of ``repeats``); the independent routes
(HiGHS primal / dual, cvxpy) are timed while they stay under a time budget, and skipped above
it (recorded as such).

Graph part: ``wasserstein_graph`` (default ``solver="network"``) on ``gridworld_sa_graph``
grids of side 50, 158, 500 (1e4, 1e5, 1e6 state-actions), for three workloads (full-support
Dirichlet measures, Dirichlet measures on random 1% supports, one unit of mass moved corner to
corner), each measurement in a fresh
subprocess (wall and CPU time, peak RSS, load average, primal-dual gap, edge-Lipschitz
violation, flow-divergence residual) that is killed after ``--graph-budget`` seconds. Baselines,
each in its own subprocess: HiGHS IPM (``solver="ipm"``) at 1e4, and at 1e5 the same network
simplex with LEMON's default pivot rule ``block_search`` instead of ours (``candidate_list``).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import time
import tracemalloc

import numpy as np

import wail_ref.ot
from benchmarks._machine import RESULTS_DIR, peak_rss_mib, write_result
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
    import ot as pot  # imported here: the graph subprocesses never load POT (memory baseline)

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


# --------------------------------------------------------------------------------------------
# graph part: every measurement runs in a fresh subprocess (per-solve peak RSS, hard timeout)
# --------------------------------------------------------------------------------------------

GRAPH_WORKLOADS = {
    "dirichlet": "source and target Dirichlet(1) on all state-actions (full support)",
    "sparse_1pct": "source and target Dirichlet(1) on independent random 1% subsets",
    "point_pair": "unit mass moved from the first to the last state-action (corner to corner)",
}


def _graph_measures(n: int, workload: str, rng: np.random.Generator):
    if workload == "dirichlet":
        return rng.dirichlet(np.ones(n)), rng.dirichlet(np.ones(n))
    if workload == "point_pair":
        p, q = np.zeros(n), np.zeros(n)
        p[0], q[-1] = 1.0, 1.0
        return p, q
    out = []
    for _ in range(2):
        k = max(1, n // 100)
        x = np.zeros(n)
        x[rng.choice(n, k, replace=False)] = rng.dirichlet(np.ones(k))
        out.append(x)
    return out[0], out[1]


def _hwm_mib() -> float:
    """Peak RSS of this process image in MiB (``VmHWM``: unlike ``ru_maxrss`` it is not
    inherited from the parent across fork + exec); falls back to :func:`peak_rss_mib`."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return peak_rss_mib()


def graph_case(spec: dict) -> dict:
    """One measurement (run in a child process): build, solve, certify; print as JSON."""
    t0 = time.perf_counter()
    g = gridworld_sa_graph(spec["side"], spec["side"])
    t_build = time.perf_counter() - t0
    n = g.n_nodes
    p, q = _graph_measures(n, spec["workload"], np.random.default_rng(spec["seed"]))
    gc.collect()
    row = {
        "n": n,
        "edges": g.n_edges,
        "build_graph_s": t_build,
        "rss_before_solve_mib": _hwm_mib(),
        "load_average_before": os.getloadavg(),
    }
    if "pivot_rule" in spec:  # baseline runs: LEMON's own default pivot rule
        wail_ref.ot._PIVOT_RULE = spec["pivot_rule"]
    row["pivot_rule"] = wail_ref.ot._PIVOT_RULE if spec["solver"] == "network" else None
    c0, t0 = time.process_time(), time.perf_counter()
    res = wasserstein_graph(p, q, g, solver=spec["solver"])
    row["wall_s"] = time.perf_counter() - t0
    row["cpu_s"] = time.process_time() - c0
    row["peak_rss_mib"] = _hwm_mib()
    row["load_average_after"] = os.getloadavg()
    row["value"] = res.value
    row["dual_value"] = float(res.potential.ravel() @ (q - p))
    row["dual_gap"] = res.dual_gap
    u, v = g.edges[:, 0], g.edges[:, 1]
    r = res.potential.ravel()
    row["edge_lipschitz_violation"] = float(np.max(np.abs(r[u] - r[v]) - g.weights))
    div = np.bincount(v, weights=res.flow, minlength=n) - np.bincount(u, weights=res.flow, minlength=n)
    row["divergence_residual"] = float(np.abs(div - (q - p)).max())
    return row


def _run_case(spec: dict, timeout_s: float) -> dict:
    cmd = [sys.executable, "-m", "benchmarks.bench_ot", "--graph-case", json.dumps(spec)]
    t0 = time.perf_counter()
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired:
        return {
            "timed_out": True,
            "wall_s": None,
            "note": f"killed after {time.perf_counter() - t0:.0f} s (budget {timeout_s:.0f} s)",
            "load_average_at_kill": os.getloadavg(),
        }
    if done.returncode != 0:
        raise RuntimeError(f"graph case {spec} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def graph(sides, budget_s, ipm_max_n, pivot_baseline_n, out, save):
    import ot as pot  # imported here, as in dense(): the graph subprocesses never load POT

    rng = np.random.default_rng(1)
    # correctness anchor: a small gridworld with walls against ot.emd on the all-pairs metric
    g = gridworld_sa_graph(10, 10, walls=[(3, k) for k in range(7)])
    d = graph_shortest_path_cost(g)
    p, q = rng.dirichlet(np.ones(g.n_nodes)), rng.dirichlet(np.ones(g.n_nodes))
    t_e, w_e = _timed(pot.emd2, p, q, d, numItermax=10**8)
    chk = {"n": g.n_nodes, "pot_emd2_allpairs_s": t_e}
    for solver in ("network", "ipm"):
        t, r = _timed(wasserstein_graph, p, q, g, solver=solver)
        chk[f"{solver}_s"] = t
        chk[f"{solver}_abs_value_diff"] = abs(r.value - float(w_e))
        chk[f"{solver}_dual_gap"] = r.dual_gap
        chk[f"{solver}_potential_lipschitz_violation"] = lipschitz_violation(r.potential, d)
    out["check_10x10_walls"] = chk
    save()
    rows = out.setdefault("grids", [])
    for side in sides:
        for workload in GRAPH_WORKLOADS:
            spec = {"side": side, "workload": workload, "seed": 1000 + side, "solver": "network"}
            row = {"side": side, "workload": workload, "solver": "network", **_run_case(spec, budget_s)}
            if row.get("n", side * side * 4) <= ipm_max_n:
                base = _run_case({**spec, "solver": "ipm"}, budget_s)
                row["ipm_wall_s"] = base.get("wall_s")
                row["ipm_cpu_s"] = base.get("cpu_s")
                row["ipm_peak_rss_mib"] = base.get("peak_rss_mib")
                row["ipm_dual_gap"] = base.get("dual_gap")
                if base.get("wall_s") and row.get("wall_s"):
                    row["ipm_over_network_wall"] = base["wall_s"] / row["wall_s"]
                    row["ipm_over_network_cpu"] = base["cpu_s"] / row["cpu_s"]
                    row["abs_value_diff_vs_ipm"] = abs(base["value"] - row["value"])
            if abs(row.get("n", side * side * 4) - pivot_baseline_n) < 0.05 * pivot_baseline_n:
                base = _run_case({**spec, "pivot_rule": "block_search"}, budget_s)
                row["block_search_wall_s"] = base.get("wall_s")
                row["block_search_cpu_s"] = base.get("cpu_s")
                if base.get("wall_s") and row.get("wall_s"):
                    row["block_search_over_default_wall"] = base["wall_s"] / row["wall_s"]
                    row["abs_value_diff_vs_block_search"] = abs(base["value"] - row["value"])
            rows.append(row)
            print({k: v for k, v in row.items() if not k.startswith("load")}, flush=True)
            save()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    ap.add_argument("--budget", type=float, default=60.0, help="per-measurement budget (s)")
    ap.add_argument(
        "--only", choices=("all", "dense", "graph"), default="all",
        help="run one part; the other part's results already in the JSON are kept",
    )
    ap.add_argument(
        "--graph-budget", type=float, default=2400.0,
        help="wall-clock limit of one graph measurement (its subprocess is killed after it)",
    )
    ap.add_argument("--graph-case", help=argparse.SUPPRESS)  # internal: one child measurement
    args = ap.parse_args()
    if args.graph_case:
        print(json.dumps(graph_case(json.loads(args.graph_case))))
        return
    sizes = [100, 200] if args.quick else [250, 500, 1000, 2000, 4000]
    sides = [10, 20] if args.quick else [50, 158, 500]
    repeats = 1 if args.quick else 3
    name = NAME + ("_quick" if args.quick else "")
    old = {}
    path = RESULTS_DIR / f"{name}.json"
    if args.only != "all" and path.exists():
        old = json.loads(path.read_text())
    payload: dict = {
        "description": (
            "Exact W1 + all-pairs 1-Lipschitz potential (wail_ref.wasserstein, method='emd') "
            "vs POT ot.emd2 on the same arrays (best of repeats, interleaved); independent "
            "routes HiGHS primal/dual and cvxpy (CLARABEL) while under budget; graph W1 "
            "(Beckmann min-cost flow; solver='network': LEMON network simplex via pylmcf, "
            "baseline solver='ipm': HiGHS IPM without crossover) on gridworld S x A graphs."
        ),
        "target": {"ratio_ours_vs_pot": "<= 1.2", "graph_1e5_s": "< 10"},
        "settings": old.get("settings") if args.only == "graph" and "settings" in old else {
            "repeats": repeats,
            "budget_s": args.budget,
            "quick": args.quick,
            "thread_env": {
                k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
            },
            "load_average_at_start": os.getloadavg(),
        },
    }
    if args.only == "graph":
        payload["dense"] = old.get("dense", [])
        if "machine" in old:
            payload["dense_machine"] = old.get("dense_machine", old["machine"])
    if args.only == "dense" and "graph" in old:
        payload["graph"] = old["graph"]

    def save() -> None:
        write_result(name, payload)

    if args.only in ("all", "dense"):
        dense(sizes, repeats, args.budget, payload, save)
    if args.only in ("all", "graph"):
        out = payload["graph"] = {
            "settings": {
                "workloads": GRAPH_WORKLOADS,
                "solver": "network (default of wasserstein_graph); ipm baseline at n <= 1e4",
                "pivot_rule": f"{wail_ref.ot._PIVOT_RULE} (default); LEMON's block_search as the "
                "baseline at n ~ 1e5 (block_search_* keys)",
                "timing": "wall_s and cpu_s (process time) of wasserstein_graph in a fresh "
                "subprocess (validation, components, solve, potential repair, certificate)",
                "memory": "peak_rss_mib: peak RSS of that subprocess; rss_before_solve_mib: "
                "its peak before the call (graph and measures built)",
                "graph_budget_s": args.graph_budget,
                "thread_env": {
                    k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
                },
                "load_average_at_start": os.getloadavg(),
                "niceness": os.nice(0),
            }
        }
        graph(
            sides, args.graph_budget, 10_000 if not args.quick else 2_000,
            100_000 if not args.quick else 1_600, out, save,
        )
    print("wrote", write_result(name, payload))


if __name__ == "__main__":
    main()
