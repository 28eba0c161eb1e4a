"""Exact W1 and its Kantorovich potential as a reward (Prop. 3.1), and graph W1."""

from __future__ import annotations

import numpy as np
import ot as pot
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wail_ref.costs import (
    WeightedGraph,
    euclidean_cost,
    graph_shortest_path_cost,
    gridworld_sa_graph,
)
from wail_ref.ot import (
    METHODS,
    OTResult,
    lipschitz_extension,
    lipschitz_violation,
    wasserstein,
    wasserstein_graph,
)

SETTINGS = settings(max_examples=20, deadline=None)


def _measure(rng: np.random.Generator, n: int, zero_frac: float) -> np.ndarray:
    w = rng.exponential(size=n)
    w[rng.random(n) < zero_frac] = 0.0
    if w.sum() == 0:
        w[rng.integers(n)] = 1.0
    return w / w.sum()


@st.composite
def ot_problems(draw, max_n: int = 14):
    """Random point cloud -> Euclidean metric, and two measures with some zero-mass points."""
    n = draw(st.integers(1, max_n))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    x = rng.normal(size=(n, draw(st.integers(1, 3))))
    zf = draw(st.sampled_from([0.0, 0.3, 0.6]))
    return _measure(rng, n, zf), _measure(rng, n, zf), euclidean_cost(x)


def _check_contract(res: OTResult, p, q, c, value_tol: float):
    r = res.potential.ravel()
    assert res.potential.shape == np.shape(p)
    # 1-Lipschitz on ALL pairs, including state-actions without mass on either side
    assert lipschitz_violation(r, c) <= 1e-9 * (1 + c.max())
    # the reward attains the value (Prop. 3.1), high on the target
    assert res.value == pytest.approx(r @ (np.ravel(q) - np.ravel(p)), abs=value_tol)
    assert r @ np.ravel(0.5 * (np.ravel(p) + np.ravel(q))) == pytest.approx(0.0, abs=1e-10)
    if res.plan is not None:
        np.testing.assert_allclose(res.plan.sum(1), np.ravel(p), atol=value_tol)
        np.testing.assert_allclose(res.plan.sum(0), np.ravel(q), atol=value_tol)
        assert res.plan.min() >= 0
        assert res.value == pytest.approx(np.sum(res.plan * c), abs=value_tol)


@SETTINGS
@given(ot_problems())
def test_lp_routes_agree_with_pot_emd2(problem):
    p, q, c = problem
    expected = pot.emd2(p, q, c)  # POT's own value, independent of our completion
    for method in ("emd", "highs_primal", "highs_dual"):
        res = wasserstein(p, q, c, method=method)
        assert res.value == pytest.approx(expected, abs=1e-9), method
        _check_contract(res, p, q, c, value_tol=1e-9)


@settings(max_examples=5, deadline=None)
@given(ot_problems(max_n=8))
def test_cvxpy_route_agrees(problem):
    p, q, c = problem
    res = wasserstein(p, q, c, method="cvxpy")
    assert res.value == pytest.approx(pot.emd2(p, q, c), abs=1e-6)
    _check_contract(res, p, q, c, value_tol=1e-6)


def test_golden_line():
    # three points on a line at 0, 1, 3; move mass 1/2 from 0 to 1 and 1/2 from 1 to 3
    c = euclidean_cost(np.array([0.0, 1.0, 3.0]))
    p, q = np.array([0.5, 0.5, 0.0]), np.array([0.0, 0.5, 0.5])
    for method in METHODS:
        res = wasserstein(p, q, c, method=method)
        assert res.value == pytest.approx(1.5, abs=1e-7)  # = integral |F_p - F_q| = 1/2 + 2/2
        r = res.potential
        # on the support of the transport the reward grows at slope 1 along the line
        assert r[1] - r[0] == pytest.approx(1.0, abs=1e-7)
        assert r[2] - r[1] == pytest.approx(2.0, abs=1e-7)


def test_state_action_shape_and_zero_mass_completion():
    rng = np.random.default_rng(3)
    S, A = 6, 3
    c = euclidean_cost(rng.normal(size=(S * A, 2)))
    p = np.zeros((S, A))
    q = np.zeros((S, A))
    p[0, 0], p[1, 2] = 0.5, 0.5
    q[4, 1] = 1.0  # 15 of 18 state-actions carry no mass at all
    res = wasserstein(p, q, c)
    assert res.potential.shape == (S, A) and res.plan.shape == (S * A, S * A)
    _check_contract(res, p, q, c, 1e-12)
    assert res.value == pytest.approx(0.5 * c[0, 13] + 0.5 * c[5, 13])


def test_identical_measures_have_zero_distance():
    rng = np.random.default_rng(0)
    c = euclidean_cost(rng.normal(size=(7, 2)))
    p = _measure(rng, 7, 0.3)
    for method in ("emd", "highs_primal", "highs_dual"):
        assert wasserstein(p, p, c, method=method).value == pytest.approx(0.0, abs=1e-12)


def test_non_metric_cost_is_refused_with_a_clear_message():
    # d(0, 2) = 5 > d(0, 1) + d(1, 2): the single-potential dual cannot reach W_c
    c = np.array([[0.0, 1.0, 5.0], [1.0, 0.0, 1.0], [5.0, 1.0, 0.0]])
    p, q = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    assert pot.emd2(p, q, c) == pytest.approx(5.0)  # transport on the raw cost
    for method in METHODS:
        with pytest.raises(ValueError, match="cost: violates the triangle inequality"):
            wasserstein(p, q, c, method=method)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"source": np.ones(3) / 3, "target": np.ones(4) / 4}, "target: expected the shape"),
        ({"source": np.array([1.5, -0.5, 0.0])}, "source: entries must be non-negative"),
        ({"target": np.array([0.5, 0.4, 0.0])}, "target: must sum to 1"),
        ({"cost": np.zeros((2, 2))}, r"cost: expected shape \(3, 3\)"),
        ({"cost": np.full((3, 3), np.nan)}, "cost: contains NaN"),
        ({"cost": np.array([[0, 1, 2], [1, 0, 1], [2, 3, 0.0]])}, "cost: must be symmetric"),
        ({"source": np.array([np.nan, 0.5, 0.5])}, "source: contains NaN"),
        ({"method": "sinkhorn"}, "method: expected one of"),
    ],
)
def test_bad_input(kwargs, match):
    args = {
        "source": np.array([0.2, 0.3, 0.5]),
        "target": np.array([0.5, 0.5, 0.0]),
        "cost": euclidean_cost(np.array([0.0, 1.0, 2.0])),
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        wasserstein(**args)


@SETTINGS
@given(st.integers(1, 6), st.integers(0, 2**32 - 1))
def test_lipschitz_extension_is_the_smallest_lipschitz_extension(n_support, seed):
    rng = np.random.default_rng(seed)
    c = euclidean_cost(rng.normal(size=(10, 2)))
    idx = rng.choice(10, size=n_support, replace=False)
    # a 1-Lipschitz function restricted to the support: distance to a random point
    z = int(rng.integers(10))
    vals = -c[z, idx]
    low = lipschitz_extension(vals, idx, c)
    high = np.min(vals[None, :] + c[:, idx], axis=1)  # upper McShane extension
    np.testing.assert_allclose(low[idx], vals, atol=1e-12)
    assert lipschitz_violation(low, c) <= 1e-12
    assert np.all(low <= high + 1e-12)
    assert np.all(low <= -c[z] + 1e-12)  # below every other extension


# --------------------------------------------------------------------------------------------
# graph W1 (Beckmann min-cost flow) vs ot.emd on the all-pairs shortest-path metric
# --------------------------------------------------------------------------------------------


@st.composite
def grid_problems(draw):
    h, w = draw(st.integers(1, 4)), draw(st.integers(2, 4))
    cells = [(i, j) for i in range(h) for j in range(w)]
    walls = draw(st.lists(st.sampled_from(cells), max_size=min(2, len(cells) - 1), unique=True))
    g = gridworld_sa_graph(h, w, walls=walls)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    zf = draw(st.sampled_from([0.0, 0.5, 0.9]))
    return g, _measure(rng, g.n_nodes, zf), _measure(rng, g.n_nodes, zf)


@SETTINGS
@given(grid_problems())
def test_graph_w1_matches_emd_on_shortest_path_metric(problem):
    g, p, q = problem
    from scipy.sparse.csgraph import connected_components

    n_comp, labels = connected_components(g.adjacency(), directed=False)
    if n_comp > 1:  # walls may cut the grid; keep the mass in one component
        keep = labels == labels[np.argmax(p)]
        p, q = p * keep, q * keep
        if q.sum() == 0:
            q = p.copy()
        p, q = p / p.sum(), q / q.sum()
        idx = np.flatnonzero(keep)
        d = graph_shortest_path_cost(WeightedGraph(idx.size, *_subgraph(g, idx)))
        expected = pot.emd2(p[idx], q[idx], d)
    else:
        d = graph_shortest_path_cost(g)
        idx = np.arange(g.n_nodes)
        expected = pot.emd2(p, q, d)
    for solver, tol in (("network", 1e-9), ("ipm", 1e-7), ("simplex", 1e-9)):
        res = wasserstein_graph(p, q, g, solver=solver)
        assert res.value == pytest.approx(expected, abs=tol), solver
        r = res.potential
        assert r @ (q - p) == pytest.approx(res.value, abs=tol)
        assert res.dual_gap == pytest.approx(res.value - r @ (q - p), abs=1e-12)
        # weak duality: gap >= 0 for an exactly feasible flow. The network simplex's flow is
        # exact (up to the 2**-59 supply rounding); the HiGHS flows are feasible only to the
        # solver's tolerance, so their gap can dip below 0 by that much (seen in CI: -2.2e-12).
        assert (-1e-12 if solver == "network" else -tol) <= res.dual_gap <= tol, solver
        # edge-Lipschitz, hence Lipschitz for the shortest-path metric on all pairs
        u, v = g.edges[:, 0], g.edges[:, 1]
        assert np.all(np.abs(r[u] - r[v]) <= g.weights + 1e-9)
        assert lipschitz_violation(r[idx], d) <= 1e-9
        # the flow has the right divergence: inflow - outflow = q - p
        div = np.zeros(g.n_nodes)
        np.add.at(div, u, -res.flow)
        np.add.at(div, v, res.flow)
        np.testing.assert_allclose(div, q - p, atol=1e-7)


def _subgraph(g: WeightedGraph, idx: np.ndarray):
    pos = np.full(g.n_nodes, -1)
    pos[idx] = np.arange(idx.size)
    e = pos[g.edges]
    ok = (e >= 0).all(1)
    return e[ok], g.weights[ok]


@st.composite
def random_graph_problems(draw):
    """Random graphs (possibly disconnected, with parallel edges and self-loops) with random
    lengths spanning several orders of magnitude, and measures that balance per component."""
    n = draw(st.integers(2, 12))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    m = draw(st.integers(1, 3 * n))
    edges = rng.integers(0, n, size=(m, 2))
    lengths = np.exp(rng.uniform(-3.0, 3.0, size=m))
    g = WeightedGraph(n, edges, lengths)
    from scipy.sparse.csgraph import connected_components

    _, labels = connected_components(g.adjacency(), directed=False)
    zf = draw(st.sampled_from([0.0, 0.5]))
    p, q = _measure(rng, n, zf), _measure(rng, n, zf)
    # move q's mass so that every component holds the same mass under p and q
    for c in np.unique(labels):
        idx = labels == c
        if p[idx].sum() == 0:
            q[idx] = 0.0
        elif q[idx].sum() == 0:
            q[idx] = p[idx]
        else:
            q[idx] *= p[idx].sum() / q[idx].sum()
    return g, p, q / q.sum()


@SETTINGS
@given(random_graph_problems())
def test_graph_w1_network_matches_highs_on_random_graphs(problem):
    g, p, q = problem
    res = wasserstein_graph(p, q, g)  # default solver: "network"
    ref_simplex = wasserstein_graph(p, q, g, solver="simplex")
    ref_ipm = wasserstein_graph(p, q, g, solver="ipm")
    scale = 1.0 + float(g.weights.max())
    assert res.value == pytest.approx(ref_simplex.value, abs=1e-9 * scale)
    assert res.value == pytest.approx(ref_ipm.value, abs=1e-7 * scale)
    assert abs(res.dual_gap) <= 1e-9 * scale
    r = res.potential
    assert r @ (q - p) == pytest.approx(res.value, abs=1e-9 * scale)
    u, v = g.edges[:, 0], g.edges[:, 1]
    assert np.max(np.abs(r[u] - r[v]) - g.weights) <= 1e-9
    # the flow lives on the edges without self-loops and has divergence q - p
    keep = u != v
    assert res.flow.shape == (int(keep.sum()),)
    div = np.zeros(g.n_nodes)
    np.add.at(div, u[keep], -res.flow)
    np.add.at(div, v[keep], res.flow)
    np.testing.assert_allclose(div, q - p, atol=1e-12)


def test_graph_w1_network_large_gridworld_with_walls_matches_ipm():
    """A 30 x 30 grid (3360 state-actions, a wall with a gap) against HiGHS IPM."""
    walls = [(15, k) for k in range(25)]
    g = gridworld_sa_graph(30, 30, walls=walls)
    rng = np.random.default_rng(7)
    p, q = rng.dirichlet(np.ones(g.n_nodes)), rng.dirichlet(np.ones(g.n_nodes))
    res = wasserstein_graph(p, q, g)
    ref = wasserstein_graph(p, q, g, solver="ipm")
    assert res.value == pytest.approx(ref.value, abs=1e-7)
    assert abs(res.dual_gap) <= 1e-10
    u, v = g.edges[:, 0], g.edges[:, 1]
    assert np.max(np.abs(res.potential[u] - res.potential[v]) - g.weights) <= 1e-9


def test_graph_w1_inputs_and_errors():
    edges = np.array([[0, 1], [1, 2]])
    p, q = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    for solver in ("network", "ipm", "simplex"):
        res = wasserstein_graph(p, q, edges, weights=[1.0, 2.0], solver=solver)
        assert res.value == pytest.approx(3.0)
        assert res.potential[2] - res.potential[0] == pytest.approx(3.0, abs=1e-7)
        with pytest.raises(ValueError, match="graph: is disconnected"):
            wasserstein_graph(
                np.array([1.0, 0, 0, 0]),
                np.array([0, 0, 0, 1.0]),
                np.array([[0, 1], [2, 3]]),
                solver=solver,
            )
    res = wasserstein_graph(p, q, WeightedGraph(3, edges, np.array([1.0, 2.0])))
    assert res.potential[2] - res.potential[0] == pytest.approx(3.0, abs=1e-12)
    assert res.dual_gap == pytest.approx(0.0, abs=1e-15)
    # equal measures: zero flow, zero value
    same = wasserstein_graph(np.ones(3) / 3, np.ones(3) / 3, edges, weights=[1.0, 2.0])
    assert same.value == 0.0 and not same.flow.any()
    with pytest.raises(ValueError, match="graph: has 3 nodes"):
        wasserstein_graph(np.ones(4) / 4, np.ones(4) / 4, WeightedGraph(3, edges, np.ones(2)))
    with pytest.raises(ValueError, match="solver"):
        wasserstein_graph(p, q, edges, solver="networkx")
    with pytest.raises(ValueError, match="weights"):
        wasserstein_graph(p, q, edges, weights=[1.0, -2.0])
    with pytest.raises(ValueError, match="target"):
        wasserstein_graph(p, np.array([0.5, 0.5]), edges)
    with pytest.raises(ValueError, match="source"):
        wasserstein_graph(np.array([0.5, 0.6, 0.0]), q, edges)
