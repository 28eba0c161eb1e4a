r"""Ground costs :math:`d` on the state-action space :math:`\mathcal S \times \mathcal A`.

Proposition 3.1 of the WAIL paper needs a *metric* :math:`d` on :math:`\mathcal S\times\mathcal A`:
only then is the Kantorovich dual of :math:`W_1^d` a supremum over a single 1-Lipschitz reward.
This module builds the three kinds of ground cost the project uses, all indexed by the flat
state-action index ``s * A + a`` (the order of :meth:`FiniteMDP.sa_features`):

* :func:`euclidean_cost` — the paper's choice :math:`d(x, y) = \lVert x - y\rVert_2` on the
  concatenated feature vectors :math:`x = [s, a]`;
* :func:`graph_shortest_path_cost` — the shortest-path metric of a weighted graph (e.g. the
  gridworld graph of :func:`gridworld_sa_graph`), for problems small enough that the all-pairs
  matrix fits in memory (the graph itself is what :func:`wail_ref.ot.wasserstein_graph` uses at
  scale);
* any user matrix, validated by :func:`as_cost_matrix` (a ground cost) or :func:`check_metric`
  (a metric, with a report of triangle-inequality violations).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph
from scipy.spatial.distance import cdist

from wail_ref._validation import (
    _to_array,
    as_finite_array,
    check_int,
    check_memory,
    check_nonnegative,
    readonly,
)

#: Grid moves (up, right, down, left) used by :func:`wail_ref.mdp.gridworld` as action features.
_GRID_MOVES = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]], dtype=float)


def as_cost_matrix(cost: object, n: int, name: str = "cost") -> np.ndarray:
    r"""Validate a ground cost :math:`C \in \mathbb R_{\ge 0}^{n\times n}` and return it as float64.

    Checks the shape ``(n, n)``, finiteness and :math:`C_{ij} \ge 0`. It does *not* require a
    metric (use :func:`check_metric` for that): regularised OT (:mod:`wail_ref.regularized`)
    accepts any ground cost.

    Parameters
    ----------
    cost : (n, n) array-like
    n : int, the number of state-action pairs :math:`|\mathcal S||\mathcal A|`.
    name : str, the argument name used in error messages.

    Returns
    -------
    (n, n) float64 ndarray (C-contiguous; not copied when already so).
    """
    n = check_int(n, "n", minimum=1)
    arr = as_finite_array(cost, name, ndim=2)
    if arr.shape != (n, n):
        raise ValueError(
            f"{name}: expected shape ({n}, {n}) to match the measures, got {arr.shape}"
        )
    check_nonnegative(arr, name)
    return np.ascontiguousarray(arr)


def _check_metric_basics(cost: object, name: str, atol: float | None) -> tuple[np.ndarray, float]:
    """Shape (n, n), finite, >= 0, zero diagonal, symmetric; returns (array, tolerance).

    Fast path (this runs before every exact OT solve): min and max detect NaN/inf and negative
    entries in one pass each, and exact symmetry is tested before the tolerance check.
    """
    arr = _to_array(cost, name, np.float64)  # refuses complex and string input
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or arr.shape[0] == 0:
        raise ValueError(
            f"{name}: expected a non-empty square (n, n) matrix, got shape {arr.shape}"
        )
    lo, hi = float(arr.min()), float(arr.max())
    if not (np.isfinite(lo) and np.isfinite(hi)):
        as_finite_array(arr, name)  # raises, naming the first NaN/inf
    if lo < 0:
        check_nonnegative(arr, name)
    tol = float(atol) if atol is not None else 1e-9 * (1.0 + hi)
    diag = np.abs(np.diagonal(arr))
    if diag.max() > tol:
        i = int(diag.argmax())
        raise ValueError(
            f"{name}: diagonal must be zero (tolerance {tol:.3g}); "
            f"{name}[{i}, {i}] = {arr[i, i]:.6g}"
        )
    if not np.array_equal(arr, arr.T):
        asym = np.abs(arr - arr.T)
        if asym.max() > tol:
            i, j = (int(v) for v in np.unravel_index(asym.argmax(), asym.shape))
            raise ValueError(
                f"{name}: must be symmetric (tolerance {tol:.3g}); {name}[{i}, {j}] = "
                f"{arr[i, j]:.6g} but {name}[{j}, {i}] = {arr[j, i]:.6g}"
            )
    return np.ascontiguousarray(arr), tol


@dataclass(frozen=True)
class MetricReport:
    r"""Triangle-inequality audit of a cost matrix (returned by :func:`check_metric`).

    Attributes
    ----------
    n : int, size of the matrix.
    n_violations : int, number of ordered triples :math:`(i, k, j)` with
        :math:`C_{ij} > C_{ik} + C_{kj} + \text{atol}`.
    max_violation : float, :math:`\max_{i,k,j} (C_{ij} - C_{ik} - C_{kj})_+`.
    worst_triple : (i, k, j) attaining ``max_violation`` or ``None`` when there is none.
    atol : float, the tolerance used.
    """

    n: int
    n_violations: int
    max_violation: float
    worst_triple: tuple[int, int, int] | None
    atol: float

    @property
    def is_metric(self) -> bool:
        """True when no triple violates the triangle inequality beyond ``atol``."""
        return self.n_violations == 0


def check_metric(
    cost: object, name: str = "cost", *, atol: float | None = None, block: int = 64
) -> MetricReport:
    r"""Validate a (pseudo-)metric matrix and audit the triangle inequality.

    Raises ``ValueError`` (naming ``name``) unless :math:`C` is a finite non-empty square matrix
    with :math:`C_{ij}\ge 0`, :math:`C_{ii} = 0` and :math:`C_{ij} = C_{ji}` (within ``atol``,
    default :math:`10^{-9}(1+\max|C|)`). The triangle inequality

    .. math:: C_{ij} \le C_{ik} + C_{kj} \qquad \forall i, j, k

    is *reported*, not enforced: a cost violating it is a legitimate ground cost for OT, but
    Prop. 3.1's reduction of the OT dual to one 1-Lipschitz reward needs it. The audit costs
    :math:`O(n^3)` time and :math:`O(n^2\,\text{block})` memory.

    Parameters
    ----------
    cost : (n, n) array-like.
    name : str, argument name for error messages.
    atol : float, optional tolerance.
    block : int, number of intermediate points ``k`` processed at once.

    Returns
    -------
    MetricReport
    """
    arr, tol = _check_metric_basics(cost, name, atol)
    block = check_int(block, "block", minimum=1)
    n = arr.shape[0]
    count = 0
    worst = 0.0
    worst_triple: tuple[int, int, int] | None = None
    for k0 in range(0, n, block):
        ks = np.arange(k0, min(n, k0 + block))
        # excess[k, i, j] = C_ij - C_ik - C_kj
        excess = arr[None, :, :] - arr[:, ks].T[:, :, None] - arr[ks, :][:, None, :]
        count += int(np.count_nonzero(excess > tol))
        m = float(excess.max())
        if m > worst:
            kk, i, j = np.unravel_index(int(excess.argmax()), excess.shape)
            worst, worst_triple = m, (int(i), int(ks[kk]), int(j))
    if worst <= tol:
        worst_triple = None
    return MetricReport(n, count, max(worst, 0.0), worst_triple, tol)


def euclidean_cost(features: object) -> np.ndarray:
    r"""Euclidean ground cost between the rows of a feature matrix (the paper's choice, Sec. 3).

    .. math:: C_{ij} = d(x_i, x_j) = \lVert x_i - x_j \rVert_2, \qquad x_i = [s, a] \in \mathbb R^k

    For a :class:`~wail_ref.mdp.FiniteMDP` pass ``mdp.sa_features()``, whose rows are the
    concatenated state and action features in the flat order ``s * A + a``.

    The result takes :math:`8n^2` bytes: above the memory limit (half the RAM, or
    ``WAIL_REF_MEMORY_LIMIT`` bytes) a ``ValueError`` says so before anything is allocated.

    Parameters
    ----------
    features : (n, k) array-like, finite (a 1-D array is read as (n, 1)).

    Returns
    -------
    (n, n) float64 ndarray: exactly symmetric with an exactly zero diagonal.
    """
    x = as_finite_array(features, "features", ndim=(1, 2))
    if x.ndim == 1:
        x = x[:, None]
    if x.shape[0] == 0:
        raise ValueError("features: is empty (expected at least one row)")
    n = x.shape[0]
    check_memory(8 * n * n, "features", f"the cost between its {n} rows is an (n, n) matrix")
    c = cdist(x, x, metric="euclidean")
    np.fill_diagonal(c, 0.0)
    return c


@dataclass(frozen=True)
class WeightedGraph:
    r"""An undirected graph with non-negative edge lengths, stored as an edge list.

    Attributes
    ----------
    n_nodes : int
    edges : (m, 2) int64 ndarray of node pairs :math:`\{u, v\}` (read-only).
    weights : (m,) float64 ndarray of lengths :math:`w_e > 0` (read-only).
    """

    n_nodes: int
    edges: np.ndarray
    weights: np.ndarray

    def __post_init__(self) -> None:
        n = check_int(self.n_nodes, "n_nodes", minimum=1)
        e = np.asarray(self.edges)
        if e.size == 0:
            e = np.zeros((0, 2), dtype=np.int64)
        if e.ndim != 2 or e.shape[1] != 2:
            raise ValueError(f"edges: expected shape (m, 2), got {e.shape}")
        if not np.issubdtype(e.dtype, np.integer):
            if not np.all(np.isfinite(e)) or np.any(e != np.round(e)):
                raise ValueError("edges: entries must be integer node indices")
        e = e.astype(np.int64)
        if e.size and (e.min() < 0 or e.max() >= n):
            raise ValueError(
                f"edges: node indices must lie in [0, {n}), found [{e.min()}, {e.max()}]"
            )
        w = as_finite_array(self.weights, "weights", ndim=1)
        if w.shape[0] != e.shape[0]:
            raise ValueError(
                f"weights: expected {e.shape[0]} entries (one per edge), got {w.shape[0]}"
            )
        if w.size and w.min() <= 0:
            raise ValueError(f"weights: edge lengths must be > 0, found {w.min():.3g}")
        object.__setattr__(self, "n_nodes", n)
        object.__setattr__(self, "edges", readonly(e))
        object.__setattr__(self, "weights", readonly(w))

    @property
    def n_edges(self) -> int:
        """Number of undirected edges m."""
        return int(self.edges.shape[0])

    def adjacency(self) -> sp.csr_array:
        """Symmetric (n, n) sparse adjacency matrix of edge lengths (parallel edges: shortest)."""
        n = self.n_nodes
        if self.n_edges == 0:
            return sp.csr_array((n, n))
        u, v = self.edges[:, 0], self.edges[:, 1]
        keep = u != v  # self-loops never shorten a path
        u, v, w = u[keep], v[keep], self.weights[keep]
        rows = np.concatenate([u, v])
        cols = np.concatenate([v, u])
        vals = np.concatenate([w, w])
        # parallel edges: keep the shortest (csr would sum duplicates)
        key = np.lexsort((vals, cols, rows))
        rows, cols, vals = rows[key], cols[key], vals[key]
        first = np.ones(rows.shape[0], dtype=bool)
        first[1:] = (rows[1:] != rows[:-1]) | (cols[1:] != cols[:-1])
        return sp.csr_array((vals[first], (rows[first], cols[first])), shape=(n, n))


def as_graph(
    graph: object, *, weights: object | None = None, n_nodes: int | None = None, name: str = "graph"
) -> WeightedGraph:
    """Coerce a :class:`WeightedGraph`, a scipy sparse / dense adjacency matrix of edge lengths
    (zero = no edge) or an (m, 2) edge list (with ``weights``, default 1, and ``n_nodes``,
    default ``max index + 1``) into a :class:`WeightedGraph`."""
    if isinstance(graph, WeightedGraph):
        if weights is not None:
            raise ValueError(f"weights: must be None when {name} is a WeightedGraph")
        return graph
    if sp.issparse(graph):
        a = sp.coo_array(graph)
        if a.shape[0] != a.shape[1]:
            raise ValueError(f"{name}: adjacency matrix must be square, got shape {a.shape}")
        data = as_finite_array(a.data, f"{name} (edge lengths)")
        keep = data != 0
        return WeightedGraph(a.shape[0], np.stack([a.row[keep], a.col[keep]], axis=1), data[keep])
    arr = np.asarray(graph)
    if arr.ndim == 2 and arr.shape[0] == arr.shape[1] and weights is None and arr.shape[1] != 2:
        adj = as_finite_array(arr, f"{name} (adjacency matrix)")
        r, c = np.nonzero(adj)
        return WeightedGraph(adj.shape[0], np.stack([r, c], axis=1), adj[r, c])
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(
            f"{name}: expected a WeightedGraph, a square adjacency matrix or an (m, 2) edge list, "
            f"got shape {arr.shape}"
        )
    m = arr.shape[0]
    w = np.ones(m) if weights is None else weights
    if n_nodes is None:
        n_nodes = int(np.asarray(arr).max()) + 1 if m else 1
    return WeightedGraph(n_nodes, arr, w)


def graph_shortest_path_cost(
    graph: object, *, weights: object | None = None, n_nodes: int | None = None
) -> np.ndarray:
    r"""All-pairs shortest-path metric of an undirected weighted graph (Dijkstra, scipy.csgraph).

    .. math:: C_{ij} = \min_{\text{paths } i = v_0, \dots, v_L = j} \sum_{l} w_{v_{l-1} v_l}

    This is a metric whenever the graph is connected; a disconnected graph raises
    ``ValueError`` (the distance would be infinite). Memory is :math:`O(n^2)`: for large graphs
    use :func:`wail_ref.ot.wasserstein_graph`, which never forms this matrix.

    Parameters
    ----------
    graph : WeightedGraph, (n, n) adjacency matrix of lengths (dense or scipy sparse), or an
        (m, 2) edge list together with ``weights`` (m,) (default all 1) and ``n_nodes``.

    Returns
    -------
    (n, n) float64 ndarray (about :math:`24n^2` bytes at the peak, checked first against the
    memory limit: half the RAM, or ``WAIL_REF_MEMORY_LIMIT`` bytes).
    """
    g = as_graph(graph, weights=weights, n_nodes=n_nodes)
    n = g.n_nodes
    check_memory(
        24 * n * n,
        "graph",
        f"the all-pairs distances of its {n} nodes form an (n, n) matrix (wasserstein_graph "
        "works on the edges instead)",
    )
    dist = csgraph.shortest_path(g.adjacency(), method="D", directed=False)
    if not np.all(np.isfinite(dist)):
        i, j = np.argwhere(~np.isfinite(dist))[0]
        raise ValueError(f"graph: is disconnected (no path from node {i} to node {j})")
    dist = 0.5 * (dist + dist.T)
    np.fill_diagonal(dist, 0.0)
    return dist


def grid_state_graph(
    height: int, width: int, walls: Iterable[tuple[int, int]] = ()
) -> WeightedGraph:
    r"""4-neighbour graph on the free cells of a ``height x width`` grid (unit edge lengths).

    Nodes are the free cells in row-major order, i.e. the state index of
    :func:`wail_ref.mdp.gridworld` with the same ``walls``.
    """
    H = check_int(height, "height", minimum=1)
    W = check_int(width, "width", minimum=1)
    free = np.ones((H, W), dtype=bool)
    for w in walls:
        i, j = (int(v) for v in w)
        if not (0 <= i < H and 0 <= j < W):
            raise ValueError(f"walls: cell {(i, j)} is outside the {H}x{W} grid")
        free[i, j] = False
    if not free.any():
        raise ValueError("walls: every cell is a wall")
    index = np.full((H, W), -1, dtype=np.int64)
    cells = np.argwhere(free)
    index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
    right = free[:, :-1] & free[:, 1:]
    down = free[:-1, :] & free[1:, :]
    e_r = np.stack([index[:, :-1][right], index[:, 1:][right]], axis=1)
    e_d = np.stack([index[:-1, :][down], index[1:, :][down]], axis=1)
    edges = np.concatenate([e_r, e_d], axis=0)
    return WeightedGraph(len(cells), edges, np.ones(len(edges)))


def state_action_graph(state_graph: WeightedGraph, action_cost: object) -> WeightedGraph:
    r"""Cartesian product of a state graph with a complete graph on the actions.

    Node ``s * A + a``; edges :math:`\{(s, a), (s', a)\}` of length :math:`w_{ss'}` for every
    state edge and every action, and :math:`\{(s, a), (s, a')\}` of length
    ``action_cost[a, a']`` for :math:`a < a'`. Its shortest-path metric is
    :math:`d((s,a),(s',a')) = d_{\mathcal S}(s,s') + d_{\mathcal A}(a,a')` where
    :math:`d_{\mathcal A}` is the shortest-path closure of ``action_cost``.

    Parameters
    ----------
    state_graph : WeightedGraph on S nodes.
    action_cost : (A, A) symmetric array with zero diagonal and positive off-diagonal entries.
    """
    if not isinstance(state_graph, WeightedGraph):
        raise ValueError("state_graph: expected a WeightedGraph (see grid_state_graph / as_graph)")
    ac, _ = _check_metric_basics(action_cost, "action_cost", None)
    A = ac.shape[0]
    S = state_graph.n_nodes
    iu, ju = np.triu_indices(A, k=1)
    if iu.size and ac[iu, ju].min() <= 0:
        raise ValueError("action_cost: off-diagonal entries must be > 0")
    a = np.arange(A)
    se = state_graph.edges
    move_edges = (se[:, None, :] * A + a[None, :, None]).reshape(-1, 2)
    move_w = np.repeat(state_graph.weights, A)
    s = np.arange(S)[:, None]
    turn_edges = np.stack([(s * A + iu).ravel(), (s * A + ju).ravel()], axis=1)
    turn_w = np.tile(ac[iu, ju], S)
    return WeightedGraph(
        S * A, np.concatenate([move_edges, turn_edges]), np.concatenate([move_w, turn_w])
    )


def gridworld_sa_graph(
    height: int,
    width: int,
    walls: Iterable[tuple[int, int]] = (),
    action_cost: object | None = None,
) -> WeightedGraph:
    r"""Graph on :math:`\mathcal S\times\mathcal A` of :func:`wail_ref.mdp.gridworld` (same indexing).

    The product (:func:`state_action_graph`) of the free-cell 4-neighbour grid with the complete
    graph on the 4 moves (up, right, down, left). ``action_cost`` defaults to the Euclidean
    distance between the move vectors (:math:`\sqrt 2` for a quarter turn, 2 for a reversal), so
    that along one coordinate the graph metric agrees with the Euclidean cost on
    ``mdp.sa_features()``; in general it is the :math:`\ell_1`-type combination
    :math:`d_{\text{grid}}(s, s') + \lVert a - a' \rVert_2` (a metric that respects walls).
    """
    g = grid_state_graph(height, width, walls)
    if action_cost is None:
        action_cost = cdist(_GRID_MOVES, _GRID_MOVES)
    return state_action_graph(g, action_cost)
