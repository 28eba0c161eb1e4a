"""Time ``occupancy_measure`` on sparse gridworld and Garnet MDPs, S = 10^2 ... 10^6 (A = 4).

Baselines run in the same process on the same MDP and policy:
  * dense ``numpy.linalg.solve`` of (I - gamma P_pi^T) d = (1 - gamma) mu0, where it fits (S <= 4000);
  * a separate power iteration d <- (1 - gamma) mu0 + gamma P_pi^T d to a change of 1e-12;
  * sparse LU (where it finishes) and GMRES forced through the same public function.
Run it on an otherwise idle machine: under CPU contention multi-threaded BLAS inside GMRES
slows by 10x (measured here while a training job ran), and the JSON records the load average
(after each row, and at the end) and the CPU time of ``occupancy_measure`` next to its wall time.
Target: S = 10^6 in under 3 s on the 2-core machine.

Run: ``python -m benchmarks.bench_occupancy`` -> ``benchmarks/results/occupancy.json``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import scipy.sparse as sp

import wail_ref as w
from benchmarks._machine import peak_rss_mib, write_result
from wail_ref.occupancy import policy_matrix


def _best_of(fn, repeats: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def _best_of_cpu(fn, repeats: int) -> tuple[float, float, object]:
    """Best wall time, best CPU time of this process (``time.process_time``) and the result."""
    wall, cpu, out = float("inf"), float("inf"), None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        wall = min(wall, time.perf_counter() - t)
        cpu = min(cpu, time.process_time() - c)
    return wall, cpu, out


def dense_solve(mdp: w.FiniteMDP, pi: np.ndarray) -> np.ndarray:
    P_pi = (policy_matrix(mdp, pi) @ mdp.transition_matrix).toarray()
    d = np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi.T, (1 - mdp.gamma) * mdp.mu0)
    return d[:, None] * pi


def power_iteration(mdp: w.FiniteMDP, pi: np.ndarray, tol: float = 1e-12) -> tuple[np.ndarray, int]:
    P_piT = sp.csr_array((policy_matrix(mdp, pi) @ mdp.transition_matrix).T)
    b = (1 - mdp.gamma) * np.asarray(mdp.mu0)
    d = b.copy()
    for k in range(1, 100_000):
        d_new = b + mdp.gamma * (P_piT @ d)
        if np.max(np.abs(d_new - d)) < tol:
            return d_new[:, None] * pi, k
        d = d_new
    return d[:, None] * pi, k


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--max-states", type=int, default=10**6)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rows = []
    sizes = [s for s in (10**2, 10**3, 10**4, 10**5, 10**6) if s <= args.max_states]
    for S in sizes:
        side = round(np.sqrt(S))
        builders = {
            "gridworld": lambda side=side: w.gridworld(side, side, slip=0.1, gamma=0.9, sparse=True),
            "garnet": lambda S=S: w.garnet(S, 4, 5, gamma=0.9, seed=0, sparse=True),
        }
        for kind, build in builders.items():
            t = time.perf_counter()
            mdp = build()
            t_build = time.perf_counter() - t
            rng = np.random.default_rng(0)
            pi = rng.dirichlet(np.ones(4), size=mdp.n_states)
            reps = args.repeats if mdp.n_states <= 10**5 else 1
            t_ours, cpu_ours, rho = _best_of_cpu(
                lambda mdp=mdp, pi=pi: w.occupancy_measure(mdp, pi), reps
            )
            resid = float(np.max(np.abs(w.bellman_flow_residual(mdp, rho))))
            row = {
                "mdp": kind,
                "n_states": mdp.n_states,
                "n_actions": 4,
                "nnz_P": int(mdp.transition_matrix.nnz),
                # "hybrid": power iteration from mu0, handed to BiCGSTAB once a step shrinks
                # the l1 residual by less than HYBRID_MAX_POWER_RATE (see wail_ref.occupancy)
                "solver": "lu" if mdp.n_states <= w.occupancy.DIRECT_SOLVE_MAX_STATES else "hybrid",
                "build_s": round(t_build, 4),
                "occupancy_s": t_ours,
                "occupancy_cpu_s": cpu_ours,
                "flow_residual": resid,
                "flow_residual_l1": float(np.sum(np.abs(w.bellman_flow_residual(mdp, rho)))),
            }
            if mdp.n_states <= (20_000 if kind == "gridworld" else 1_000):
                t_lu, _ = _best_of(
                    lambda mdp=mdp, pi=pi: w.occupancy_measure(mdp, pi, solver="lu"), reps
                )
                row.update(lu_s=t_lu, lu_vs_ours=t_lu / t_ours)
            else:
                row.update(
                    lu_s=None,
                    lu_skipped=(
                        "fill-in: the LU of a random graph this large does not finish"
                        if kind == "garnet"
                        else "not run above 20,000 states (time)"
                    ),
                )
            # the other iterative routes of the same function, forced
            for solver in ("gmres", "bicgstab"):
                t_it, _ = _best_of(
                    lambda mdp=mdp, pi=pi, solver=solver: w.occupancy_measure(
                        mdp, pi, solver=solver
                    ),
                    reps,
                )
                row.update({f"{solver}_s": t_it, f"{solver}_vs_ours": t_it / t_ours})
            t_pow, (rho_pow, iters) = _best_of(lambda mdp=mdp, pi=pi: power_iteration(mdp, pi), reps)
            row.update(
                power_iteration_s=t_pow,
                power_iterations=iters,
                power_vs_ours=t_pow / t_ours,
                max_abs_diff_power=float(np.max(np.abs(rho_pow - rho))),
            )
            if mdp.n_states <= 4000:
                t_dense, rho_dense = _best_of(lambda mdp=mdp, pi=pi: dense_solve(mdp, pi), reps)
                row.update(
                    dense_solve_s=t_dense,
                    dense_vs_ours=t_dense / t_ours,
                    max_abs_diff_dense=float(np.max(np.abs(rho_dense - rho))),
                )
            row["load_average"] = os.getloadavg()
            rows.append(row)
            print(row, flush=True)
    target = [r for r in rows if r["n_states"] >= 10**6]
    out = write_result(
        "occupancy",
        {
            "description": __doc__.strip().splitlines()[0],
            "load_average_at_end": os.getloadavg(),
            "peak_rss_mib": peak_rss_mib(),
            "target": "S = 1e6 under 3 s",
            "target_met": {r["mdp"]: r["occupancy_s"] < 3.0 for r in target},
            "rows": rows,
        },
    )
    print("wrote", out)


if __name__ == "__main__":
    main()
