r"""Exact 1-Wasserstein distance between occupancy measures and its potential as a reward.

Proposition 3.1 of the WAIL paper: for a metric :math:`d` on :math:`\mathcal S\times\mathcal A`
the apprenticeship-learning inner problem is the Kantorovich–Rubinstein dual

.. math::

    W_1^d(\rho_\pi, \rho_E) = \min_{P \in U(\rho_\pi, \rho_E)} \langle P, D\rangle
    = \max_{r \in \mathrm{Lip}_1(d)} \langle r, \rho_E\rangle - \langle r, \rho_\pi\rangle ,

with :math:`U(p, q) = \{P \ge 0 : P\mathbf 1 = p, P^\top \mathbf 1 = q\}`. Here ``source`` is
:math:`\rho_\pi` (:math:`p`) and ``target`` is :math:`\rho_E` (:math:`q`), so the maximising
reward (the *potential*) is high on the expert. Both measures are indexed by the flat
state-action index ``s * A + a``.

How the potential is made 1-Lipschitz on **all** pairs. LP solvers return Kantorovich duals
:math:`(u, v)` with :math:`u_i + v_j \le D_{ij}` only on :math:`\mathrm{supp}\,p\times
\mathrm{supp}\,q` (and arbitrary values elsewhere). We keep :math:`v` on :math:`J =
\mathrm{supp}\, q` and take its c-transform, which is the lower McShane–Whitney extension

.. math:: r(x) = -v^{c}(x) = \max_{j\in J}\; v_j - D(x, j) .

For a metric :math:`D` this :math:`r` is 1-Lipschitz on every pair (a max of 1-Lipschitz
functions), :math:`r \ge v` on :math:`J` and :math:`-r = v^c \ge u` on :math:`\mathrm{supp}\,p`,
so :math:`\langle r, q - p\rangle \ge \langle u, p\rangle + \langle v, q\rangle = W_1`: it is
optimal. Its Lipschitz property is then *certified* on all :math:`n^2` pairs (:math:`O(n^2)`);
a failure can only mean that ``cost`` violates the triangle inequality, and raises.

The potential is determined up to an additive constant (the measures have equal mass); we
return the one with :math:`\langle r, (p + q)/2\rangle = 0`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog
from scipy.sparse import csgraph

from wail_ref._validation import (
    as_finite_array,
    as_index_array,
    as_probability_array,
    check_int,
    check_memory,
)
from wail_ref.costs import WeightedGraph, _check_metric_basics, as_cost_matrix, as_graph

#: Methods accepted by :func:`wasserstein`.
METHODS = ("emd", "highs_primal", "highs_dual", "cvxpy")
#: Solvers accepted by :func:`wasserstein_graph`.
GRAPH_SOLVERS = ("network", "ipm", "simplex")

_BLOCK_ELEMENTS = 1 << 22  # ~32 MiB of float64 per temporary block

#: Peak bytes per transported pair (support of source x support of target) of each method of
#: :func:`wasserstein`, measured as the growth of peak RSS: POT's network simplex 33 B at
#: n = 6000 (the plan and LEMON's arcs), HiGHS 1.07 kB (primal) and 1.20 kB (dual, per ordered
#: pair of the union of the supports) at n = 700, cvxpy/CLARABEL 1.47 kB at n = 200.
_BYTES_PER_PAIR = {"emd": 32, "highs_primal": 1100, "highs_dual": 1200, "cvxpy": 1500}


@dataclass(frozen=True)
class OTResult:
    r"""Result of :func:`wasserstein`.

    Attributes
    ----------
    value : float, :math:`W_1^d(\text{source}, \text{target})`.
    plan : (n, n) ndarray or None, an optimal coupling over flat indices (rows: source,
        columns: target); ``None`` for the dual-only method ``"highs_dual"``.
    potential : ndarray with the shape of ``source``, a 1-Lipschitz reward :math:`r` with
        ``value == <r, target> - <r, source>`` (Prop. 3.1), centred so that
        :math:`\langle r, (p+q)/2\rangle = 0`.
    """

    value: float
    plan: np.ndarray | None
    potential: np.ndarray


@dataclass(frozen=True)
class GraphOTResult:
    r"""Result of :func:`wasserstein_graph` (W1 for a graph's shortest-path metric).

    Attributes
    ----------
    value : float, :math:`\sum_e w_e |f_e|` of the returned flow (the primal value
        :math:`\min_f \sum_e w_e |f_e|` subject to :math:`\operatorname{div} f = q-p`).
    flow : (m,) ndarray, optimal signed flow on each edge, positive from ``edges[e, 0]`` to
        ``edges[e, 1]``.
    potential : ndarray with the shape of ``source``: node reward :math:`r` with
        :math:`|r_u - r_v| \le w_{uv}` on every edge (hence 1-Lipschitz for the shortest-path
        metric) and ``value == <r, target> - <r, source>`` up to ``dual_gap``.
    dual_gap : float, the optimality certificate ``value - <r, target - source>`` (primal
        minus dual value, both on the real edge lengths; :math:`\ge 0` up to rounding by weak
        duality, so a tiny gap proves both the flow and the potential optimal).
    """

    value: float
    flow: np.ndarray
    potential: np.ndarray
    dual_gap: float = 0.0


def _as_measure_pair(source: object, target: object) -> tuple[np.ndarray, np.ndarray, tuple]:
    """Validate two probability arrays of the same shape; return flat copies and the shape."""
    p = as_probability_array(source, "source", ndim=(1, 2))
    q = as_probability_array(target, "target", ndim=(1, 2))
    if p.shape != q.shape:
        raise ValueError(
            f"target: expected the shape of source {p.shape}, got {q.shape} "
            "(both are measures on the same state-action space)"
        )
    return p.ravel(), q.ravel(), p.shape


def _row_blocks(n_rows: int, n_cols: int):
    step = max(1, _BLOCK_ELEMENTS // max(1, n_cols))
    for r0 in range(0, n_rows, step):
        yield slice(r0, min(n_rows, r0 + step))


def lipschitz_extension(values: object, support: object, cost: object) -> np.ndarray:
    r"""Smallest 1-Lipschitz extension (lower McShane–Whitney / c-transform) of a function.

    .. math:: r(x) = \max_{k}\; \text{values}_k - C(x, \text{support}_k), \qquad x = 0..n-1

    For a metric :math:`C` the result is 1-Lipschitz on all pairs, and it coincides with
    ``values`` on ``support`` exactly when ``values`` is already 1-Lipschitz there.

    Parameters
    ----------
    values : (k,) array, function values on the support points.
    support : (k,) int array of distinct indices into ``0..n-1``.
    cost : (n, n) array, the metric.

    Returns
    -------
    (n,) float64 ndarray.
    """
    c, _ = _check_metric_basics(cost, "cost", None)
    n = c.shape[0]
    idx = np.asarray(support)
    if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"support: expected a non-empty 1-D integer array, got {idx!r:.60}")
    idx = as_index_array(idx, "support", size=n)
    v = as_finite_array(values, "values")
    if v.shape != idx.shape:
        raise ValueError(
            f"values: expected shape {idx.shape} (one per support point), got {v.shape}"
        )
    v = as_finite_array(v, "values")
    return _extend(v, idx, c)


def _extend(v: np.ndarray, idx: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``max_k v_k - c[:, idx_k]`` computed in row blocks (no validation)."""
    n = c.shape[0]
    out = np.empty(n)
    full = idx.size == n and np.array_equal(idx, np.arange(n))
    for rows in _row_blocks(n, idx.size):
        block = c[rows] if full else c[rows][:, idx]
        out[rows] = np.max(v[None, :] - block, axis=1)
    return out


def lipschitz_violation(reward: object, cost: object) -> float:
    r"""Largest violation of the 1-Lipschitz constraint by a reward, over **all** pairs.

    .. math:: \max_{i, j}\; \big(r_i - r_j - C_{ij}\big)_+

    Parameters
    ----------
    reward : (n,) or (S, A) array (flattened in ``s * A + a`` order), finite.
    cost : (n, n) array, finite and :math:`\ge 0` (any ground cost; NaN would hide
        violations, so it raises).
    """
    r = as_finite_array(reward, "reward", ndim=(1, 2)).ravel()
    if r.size == 0:
        raise ValueError("reward: is empty")
    c = as_cost_matrix(cost, r.size, "cost")
    return _violation(r, c)[0]


def _violation(r: np.ndarray, c: np.ndarray) -> tuple[float, tuple[int, int]]:
    n = r.size
    worst, arg = 0.0, (0, 0)
    for rows in _row_blocks(n, n):
        ex = r[rows, None] - r[None, :] - c[rows]
        k = int(np.argmax(ex))
        m = float(ex.flat[k])
        if m > worst:
            worst, arg = m, (rows.start + k // n, k % n)
    return worst, arg


def _finish_potential(
    v_target: np.ndarray, J: np.ndarray, c: np.ndarray, p: np.ndarray, q: np.ndarray, tol: float
) -> np.ndarray:
    """c-transform completion, centring and the all-pairs Lipschitz certificate."""
    r = _extend(v_target, J, c)
    r -= float(r @ (0.5 * (p + q)))
    worst, (i, j) = _violation(r, c)
    if worst > tol:
        raise ValueError(
            f"cost: violates the triangle inequality: the c-transform potential breaks the "
            f"1-Lipschitz bound by {worst:.3g} at pair ({i}, {j}) (tolerance {tol:.3g}). W1 with a "
            "single reward (Prop. 3.1) needs a metric; audit the cost with "
            "wail_ref.costs.check_metric, or use its shortest-path closure."
        )
    return r


def wasserstein(
    source: object,
    target: object,
    cost: object,
    method: str = "emd",
    *,
    max_iter: int = 100_000_000,
) -> OTResult:
    r"""Exact :math:`W_1^d(\rho_\pi, \rho_E)` with an optimal plan and an all-pairs 1-Lipschitz reward.

    .. math::

        W_1^d(p, q) = \min_{P \ge 0,\ P\mathbf 1 = p,\ P^\top\mathbf 1 = q} \sum_{ij} P_{ij} D_{ij}
        = \max_{r:\ r_i - r_j \le D_{ij}\ \forall i,j} \langle r, q\rangle - \langle r, p\rangle

    (Prop. 3.1; the reward :math:`r` is the Kantorovich potential, high on the target).

    Parameters
    ----------
    source : (S, A) or (n,) array, :math:`p = \rho_\pi`, non-negative, sums to 1 (tolerance
        1e-8).
    target : same shape, :math:`q = \rho_E`.
    cost : (n, n) array, a metric :math:`D` over flat indices ``s * A + a`` (finite, >= 0,
        zero diagonal and symmetric within :math:`10^{-9}(1+\max D)`; the triangle inequality is
        certified a posteriori through the potential, see the module docstring).
    method : ``"emd"`` (POT network simplex, default), ``"highs_primal"`` (scipy HiGHS on the
        transport LP), ``"highs_dual"`` (scipy HiGHS on the sup over 1-Lipschitz rewards on
        :math:`\mathrm{supp}\,p\cup\mathrm{supp}\,q`) or ``"cvxpy"`` (transport LP, CLARABEL).
        All solve the problem restricted to the supports. Memory: about 32 bytes per pair of
        support points for ``"emd"`` and 1.1-1.5 kB for the LP routes (``_BYTES_PER_PAIR``);
        above the memory limit (half the RAM, or ``WAIL_REF_MEMORY_LIMIT`` bytes) a
        ``ValueError`` says so before anything is allocated.
    max_iter : int, iteration cap for the network simplex (``"emd"``).

    Returns
    -------
    OTResult(value, plan, potential). ``value`` is the primal cost :math:`\langle P, D\rangle`
    for the primal methods and :math:`\langle r, q - p\rangle` for ``"highs_dual"``.

    Notes
    -----
    Every route ends with the same c-transform completion and all-pairs certificate, so a cost
    that breaks the triangle inequality raises ``ValueError`` whenever no single 1-Lipschitz
    reward attains the route's value (always for the primal routes when :math:`W_c` exceeds
    the Lipschitz sup). Use :func:`wail_ref.costs.check_metric` to audit a cost up front
    (:math:`O(n^3)`).
    """
    p, q, shape = _as_measure_pair(source, target)
    n = p.size
    if method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    max_iter = check_int(max_iter, "max_iter", minimum=1)
    I = np.flatnonzero(p > 0)
    J = np.flatnonzero(q > 0)
    full = I.size == n and J.size == n
    # before touching the (n, n) cost: refuse what cannot fit (estimates: _BYTES_PER_PAIR)
    pairs = np.union1d(I, J).size ** 2 if method == "highs_dual" else I.size * J.size
    check_memory(
        _BYTES_PER_PAIR[method] * pairs + (0 if full or method == "highs_dual" else 16 * n * n),
        "source, target",
        f"wasserstein(method={method!r}) transports between supports of {I.size} and {J.size} "
        f"points (n = {n})",
    )
    c, tol = _check_metric_basics(cost, "cost", None)
    if c.shape != (n, n):
        raise ValueError(
            f"cost: expected shape ({n}, {n}) to match source/target {shape}, got {c.shape}"
        )
    c_ij = c if full else c[np.ix_(I, J)]
    plan, cost_value = None, None
    if method == "emd":
        v, plan_ij, cost_value = _solve_emd(p[I], q[J], c_ij, max_iter)
    elif method == "highs_primal":
        v, plan_ij = _solve_highs_primal(p[I], q[J], c_ij)
    elif method == "cvxpy":
        v, plan_ij = _solve_cvxpy(p[I], q[J], c_ij)
    else:
        v, plan_ij = _solve_highs_dual(p, q, c, I, J), None
    r = _finish_potential(v, J, c, p, q, tol)
    if plan_ij is not None:
        value = float(np.sum(plan_ij * c_ij)) if cost_value is None else cost_value
        if full:
            plan = plan_ij
        else:
            plan = np.zeros((n, n))
            plan[np.ix_(I, J)] = plan_ij
    else:
        value = float(r @ (q - p))
    return OTResult(value, plan, r.reshape(shape))


def _solve_emd(a: np.ndarray, b: np.ndarray, c: np.ndarray, max_iter: int):
    import ot  # lazy: POT loads only when an exact OT solve runs

    plan, log = ot.emd(a, b, c, numItermax=max_iter, log=True)
    if log.get("warning") is not None:
        raise RuntimeError(f"ot.emd did not converge: {log['warning']}")
    return np.asarray(log["v"], dtype=float), np.asarray(plan), float(log["cost"])


def _transport_constraints(k: int, m: int) -> sp.csr_array:
    """Row sums then column sums of a (k, m) plan flattened row-major."""
    rows = sp.kron(sp.eye_array(k), np.ones((1, m)))
    cols = sp.kron(np.ones((1, k)), sp.eye_array(m))
    return sp.vstack([rows, cols]).tocsr()


def _solve_highs_primal(a: np.ndarray, b: np.ndarray, c: np.ndarray):
    k, m = c.shape
    b = b * (a.sum() / b.sum())  # equal masses (a perturbation below the 1e-8 input tolerance)
    res = linprog(
        c.ravel(),
        A_eq=_transport_constraints(k, m),
        b_eq=np.concatenate([a, b]),
        bounds=(0, None),
        method="highs",
    )
    if res.status != 0:
        raise RuntimeError(f"HiGHS (transport LP) failed: {res.message}")
    # marginals = d(objective)/d(b_eq): the duals (u, v) with u_i + v_j <= C_ij
    duals = np.asarray(res.eqlin.marginals)
    return duals[k:], np.maximum(res.x.reshape(k, m), 0.0)


def _solve_highs_dual(p, q, c, I, J) -> np.ndarray:
    K = np.union1d(I, J)
    k = K.size
    ck = c[np.ix_(K, K)]
    ii, jj = np.nonzero(~np.eye(k, dtype=bool))
    rows = np.arange(ii.size)
    # r_i - r_j <= C_ij on every ordered pair of support points
    a_ub = sp.csr_array(
        (
            np.concatenate([np.ones(ii.size), -np.ones(ii.size)]),
            (np.concatenate([rows, rows]), np.concatenate([ii, jj])),
        ),
        shape=(ii.size, k),
    )
    bounds = [(None, None)] * k
    bounds[0] = (0.0, 0.0)  # the objective is invariant to constants: pin one value
    res = linprog(-(q[K] - p[K]), A_ub=a_ub, b_ub=ck[ii, jj], bounds=bounds, method="highs")
    if res.status != 0:
        raise RuntimeError(f"HiGHS (Lipschitz dual LP) failed: {res.message}")
    r_k = np.asarray(res.x)
    return r_k[np.searchsorted(K, J)]


def _solve_cvxpy(a: np.ndarray, b: np.ndarray, c: np.ndarray):
    import cvxpy as cp  # lazy: cvxpy takes about a second to import; only the convex solvers need it

    k, m = c.shape
    b = b * (a.sum() / b.sum())
    plan = cp.Variable((k, m), nonneg=True)
    rows = cp.sum(plan, axis=1) == a
    cols = cp.sum(plan, axis=0) == b
    prob = cp.Problem(cp.Minimize(cp.sum(cp.multiply(c, plan))), [rows, cols])
    prob.solve(solver=cp.CLARABEL)
    if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        raise RuntimeError(f"cvxpy transport LP failed: status {prob.status}")
    # cvxpy's equality duals enter the Lagrangian as +y^T(Ax - b): u = -y_rows, v = -y_cols
    v = -np.asarray(cols.dual_value, dtype=float).ravel()
    return v, np.maximum(np.asarray(plan.value), 0.0)


# --------------------------------------------------------------------------------------------
# Graph metrics: Beckmann's minimum-cost flow
# --------------------------------------------------------------------------------------------


def wasserstein_graph(
    source: object,
    target: object,
    graph: object,
    *,
    weights: object | None = None,
    solver: str = "network",
) -> GraphOTResult:
    r"""W1 for the shortest-path metric of a graph, as a minimum-cost flow (Beckmann).

    .. math::

        W_1^{d_G}(p, q) = \min_{f \in \mathbb R^{E}} \sum_{e} w_e |f_e|
        \ \text{ s.t. }\ B f = q - p
        \;=\; \max_{r:\ |r_u - r_v| \le w_{uv}\ \forall \{u,v\}\in E} \langle r, q - p\rangle

    with :math:`B` the node-edge incidence matrix (:math:`+1` at the head, :math:`-1` at the
    tail) — Prop. 3.1 of the WAIL paper for the metric :math:`d_G`. Only the :math:`m` edges
    are used, so the all-pairs cost matrix is never formed.

    Solvers. ``"network"`` (default): LEMON's network simplex (compiled, through ``pylmcf``)
    on the directed graph with both arcs of every edge, uncapacitated. It needs int64 data, so
    supplies :math:`q - p` are scaled by :math:`2^{59}` and rounded (the rounding is repaired so
    that every connected component balances exactly: :math:`|\tilde b_i - b_i| \le 2^{-60}`
    except at one node per component), and lengths by the power of two :math:`s_w` with
    :math:`n\, s_w \max_e w_e \le 2^{60}` (so that path sums of at most :math:`n-1` arcs, i.e.
    the simplex-tree potentials, stay below LEMON's artificial cost :math:`2^{62}` and no int64
    sum overflows; flow values stay below :math:`2^{60}`). The flow is then optimal for lengths
    rounded to a relative :math:`2^{-1}/(s_w \min_e w_e)` (about :math:`10^{-12}` for a
    :math:`10^6`-node gridworld), ``value`` is computed on the real lengths, and the LEMON node
    potentials (residual shortest-path distances for the rounded lengths) divided by
    :math:`s_w` are made exactly edge-Lipschitz for the *real* lengths by the graph c-transform
    :math:`r(x) = \max_{j \in \mathrm{supp}\,q} r_j - d_G(x, j)` (one multi-source Dijkstra).
    ``dual_gap`` certifies the result.
    ``"ipm"``: HiGHS' interior point method without crossover through ``highspy`` (relative
    accuracy ~1e-8; falls back to ``scipy.optimize.linprog`` when highspy is missing),
    ``"simplex"``: HiGHS' dual simplex; both on the edge LP (:math:`f = f^+ - f^-`), with the
    equality duals completed by the same c-transform. These are the independent routes.

    Cost (``benchmarks/results/bench_ot.json``, graph section; ``solver="network"``, one
    process on 2 shared cores, load average ~1-2, wall seconds of the whole call): on
    ``gridworld_sa_graph`` with full-support Dirichlet measures, 0.25 s at :math:`10^4`
    state-actions (HiGHS IPM: 12x the CPU time), 8.3 s at :math:`10^5` (peak RSS 270 MiB),
    and not finished within 2400 s at :math:`10^6`; with 1%-support measures 0.09 s, 2.9 s and
    240 s (200 s CPU, peak RSS 1.9 GiB) at :math:`10^4, 10^5, 10^6`; one unit of mass moved
    across the grid 0.09 s, 1.5 s and 86 s (55 s CPU). LEMON's pivot rule is
    ``candidate_list``: its default ``block_search`` is 1.18-1.37x slower at :math:`10^5` on
    all three workloads (same optimum). The network simplex scales as :math:`n^{1.2}`-
    :math:`n^{1.9}` on the workloads that finish, and worse than :math:`n^2` for full support
    from :math:`10^5` to :math:`10^6`: full-support measures at :math:`10^6` are out of
    reach. Its pivot search scans arcs in node-label order: keep neighbouring nodes at nearby
    labels (the row-major gridworld labels do). Primal-dual gaps :math:`\le 3\cdot 10^{-13}`
    in absolute value throughout.

    Parameters
    ----------
    source, target : (S, A) or (n,) probability arrays, n = number of nodes.
    graph : :class:`~wail_ref.costs.WeightedGraph`, an adjacency matrix of edge lengths, or an
        (m, 2) edge list (with ``weights``), undirected.
    solver : ``"network"``, ``"ipm"`` or ``"simplex"`` (see above).

    Returns
    -------
    GraphOTResult(value, flow, potential, dual_gap).
    """
    p, q, shape = _as_measure_pair(source, target)
    n = p.size
    g = as_graph(graph, weights=weights, n_nodes=n)
    if g.n_nodes != n:
        raise ValueError(f"graph: has {g.n_nodes} nodes but source/target have {n} entries")
    if solver not in GRAPH_SOLVERS:
        raise ValueError(f"solver: expected one of {GRAPH_SOLVERS}, got {solver!r}")
    keep = g.edges[:, 0] != g.edges[:, 1]
    edges, w = g.edges[keep], g.weights[keep]
    m = edges.shape[0]
    adj = WeightedGraph(n, edges, w).adjacency()
    n_comp, labels = csgraph.connected_components(adj, directed=False)
    b = q - p
    comp_excess = np.bincount(labels, weights=b, minlength=n_comp)
    if np.abs(comp_excess).max() > 1e-8:
        k = int(np.abs(comp_excess).argmax())
        raise ValueError(
            f"graph: is disconnected and component {k} holds {comp_excess[k]:+.3g} more target than "
            "source mass, so no flow exists (W1 is infinite)"
        )
    if m == 0:  # no edges: every component is a single node and b = 0 on it
        return GraphOTResult(0.0, np.zeros(0), np.zeros(shape))
    if solver == "network":
        flow, y = _solve_flow_network(n, edges, w, b, labels, n_comp)
    else:
        cols = np.arange(m)
        inc = sp.csr_array(
            (
                np.concatenate([np.ones(m), -np.ones(m)]),
                (np.concatenate([edges[:, 1], edges[:, 0]]), np.concatenate([cols, cols])),
            ),
            shape=(n, m),
        )
        a_eq = sp.hstack([inc, -inc]).tocsc()
        # equal component masses: project b onto the range of B (a change below the input
        # tolerance)
        b_eq = b - (comp_excess / np.bincount(labels, minlength=n_comp))[labels]
        x, y = _solve_flow_lp(np.concatenate([w, w]), a_eq, b_eq, solver)
        flow = x[:m] - x[m:]
    value = float(w @ np.abs(flow))
    r = _graph_extension(y, np.flatnonzero(q > 0), adj, labels, n_comp)
    r -= float(r @ (0.5 * (p + q)))
    gap = value - float(r @ b)
    return GraphOTResult(value, flow, r.reshape(shape), gap)


#: int64 scaling of :func:`_solve_flow_network`: supplies by ``2**_SUPPLY_BITS``; lengths by the
#: power of two ``s_w`` with ``n * s_w * max(w) <= 2**_PATH_COST_BITS``.
_SUPPLY_BITS = 59
_PATH_COST_BITS = 60
#: LEMON pivot rule. LEMON's default ``block_search`` took 1.18-1.37x the wall time of
#: ``candidate_list`` on every gridworld workload at 1e5 state-actions (bench_ot.json, graph
#: section, ``block_search_*`` keys); the optimum (value) does not depend on it.
_PIVOT_RULE = "candidate_list"


def _solve_flow_network(
    n: int, edges: np.ndarray, w: np.ndarray, b: np.ndarray, labels: np.ndarray, n_comp: int
) -> tuple[np.ndarray, np.ndarray]:
    r"""Uncapacitated min-cost flow by LEMON's network simplex (``pylmcf``) on int64 data.

    Returns the signed edge flow (real units, divergence :math:`\tilde b \approx b`) and node
    potentials :math:`y` (real length units) with :math:`y_v - y_u \le \tilde w_{uv}` on every
    arc and equality on arcs carrying flow, :math:`\tilde w` the rounded lengths.

    Overflow bounds (int64 < :math:`2^{63}`): the total supply :math:`T = \sum_i \tilde
    b_i^+ \le 2^{59}(1 + 2^{-59} n) < 2^{60}` bounds every arc flow (the arc capacity is
    :math:`T`); every integer length is at most :math:`2^{60}/n`, so any path or tree
    potential is below :math:`2^{60}` and LEMON's artificial cost :math:`2^{62}` plus a
    potential difference stays below :math:`2^{63}`. The cost total :math:`\sum` flow
    :math:`\times` length, which may overflow, is never formed in integers (the value is
    recomputed in float64 on the real lengths).
    """
    try:
        import pylmcf  # lazy: the LEMON bindings load only for solver='network'
    except ImportError as exc:  # pragma: no cover - pylmcf is a runtime dependency
        raise ImportError(
            "solver='network' needs pylmcf (pip install pylmcf); or use solver='ipm'"
        ) from exc
    m = edges.shape[0]
    s_b = 2.0**_SUPPLY_BITS
    # supplies: LEMON's supply is out - in = p - q
    supply = np.rint(-b * s_b).astype(np.int64)
    # repair: each component must balance exactly; its integer excess (rounding, at most n/2
    # units, plus the float error of its mass) goes to its node of largest |supply|
    by_comp = np.lexsort((np.abs(supply), labels))
    first = np.flatnonzero(np.diff(labels[by_comp], prepend=-1))
    last = np.append(first[1:], n) - 1
    supply[by_comp[last]] -= np.add.reduceat(supply[by_comp], first)
    total = int(supply[supply > 0].sum())
    # lengths: largest power of two with n * s_w * max(w) <= 2**60
    s_w = 2.0 ** np.floor(_PATH_COST_BITS - np.log2(float(n) * float(w.max())))
    tails = np.concatenate([edges[:, 0], edges[:, 1]])
    heads = np.concatenate([edges[:, 1], edges[:, 0]])
    order = np.lexsort((heads, tails))  # pylmcf wants arcs sorted by (tail, head)
    cost = np.rint(np.concatenate([w, w])[order] * s_w).astype(np.int64)
    net = pylmcf.Graph(n, tails[order].astype(np.int64), heads[order].astype(np.int64))
    net.set_node_supply(supply)
    net.set_edge_costs(cost)
    net.set_edge_capacities(np.full(2 * m, max(total, 1), dtype=np.int64))
    net.set_pivot_rule(_PIVOT_RULE)
    try:
        net.solve()
    except RuntimeError as exc:  # pragma: no cover - components balance, so always feasible
        raise RuntimeError(f"network simplex (min-cost flow) failed: {exc}") from exc
    arc_flow = np.empty(2 * m)
    arc_flow[order] = np.asarray(net.result(), dtype=float)
    flow = (arc_flow[:m] - arc_flow[m:]) / s_b
    y = np.asarray(net.potentials(), dtype=float) / s_w
    return flow, y


def _solve_flow_lp(cost: np.ndarray, a_eq: sp.csc_array, b_eq: np.ndarray, solver: str):
    """min cost^T x s.t. a_eq x = b_eq, x >= 0 with HiGHS; returns (x, row duals)."""
    if solver == "ipm":
        try:
            import highspy  # lazy: HiGHS' own bindings load only for solver='ipm'
        except ImportError:  # scipy's bundled HiGHS (always crosses over: slower)
            highspy = None
        if highspy is not None:
            h = highspy.Highs()
            h.setOptionValue("output_flag", False)
            h.setOptionValue("solver", "ipm")
            h.setOptionValue("run_crossover", "off")
            lp = highspy.HighsLp()
            n_rows, n_cols = a_eq.shape
            lp.num_col_, lp.num_row_ = n_cols, n_rows
            lp.col_cost_ = cost
            lp.col_lower_ = np.zeros(n_cols)
            lp.col_upper_ = np.full(n_cols, np.inf)
            lp.row_lower_ = b_eq
            lp.row_upper_ = b_eq
            lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
            lp.a_matrix_.start_ = a_eq.indptr
            lp.a_matrix_.index_ = a_eq.indices
            lp.a_matrix_.value_ = a_eq.data
            lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = n_cols, n_rows
            h.passModel(lp)
            h.run()
            status = h.getModelStatus()
            if status != highspy.HighsModelStatus.kOptimal:
                raise RuntimeError(
                    f"HiGHS IPM (min-cost flow LP) failed: {h.modelStatusToString(status)}"
                )
            sol = h.getSolution()
            return np.asarray(sol.col_value), np.asarray(sol.row_dual)
    method = "highs-ipm" if solver == "ipm" else "highs-ds"
    res = linprog(cost, A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method=method)
    if res.status != 0:
        raise RuntimeError(f"HiGHS (min-cost flow LP) failed: {res.message}")
    return np.asarray(res.x), np.asarray(res.eqlin.marginals, dtype=float)


def _graph_extension(
    y: np.ndarray, J: np.ndarray, adj: sp.csr_array, labels: np.ndarray, n_comp: int
) -> np.ndarray:
    r""":math:`r(x) = \max_{j\in J} y_j - d_G(x, j)` by Dijkstra from a super-source.

    The super-source :math:`z` gets an edge of length :math:`y_{\max} - y_j + 1 > 0` to each
    :math:`j\in J`, so :math:`d(z, x) = y_{\max} + 1 - r(x)`. Nodes of components without any
    :math:`j` get 0 (they carry no mass).
    """
    n = adj.shape[0]
    out = np.zeros(n)
    if J.size == 0:
        return out
    shift = float(y[J].max()) + 1.0
    lens = shift - y[J]
    big = sp.block_array([[adj, None], [None, sp.csr_array((1, 1))]]).tocoo()
    rows = np.concatenate([big.row, np.full(J.size, n), J])
    cols = np.concatenate([big.col, J, np.full(J.size, n)])
    vals = np.concatenate([big.data, lens, lens])
    aug = sp.csr_array((vals, (rows, cols)), shape=(n + 1, n + 1))
    dist = csgraph.dijkstra(aug, directed=False, indices=n)[:n]
    reach = np.isfinite(dist)
    out[reach] = shift - dist[reach]
    return out
