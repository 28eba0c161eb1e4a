"""Ground costs on S x A: Euclidean, shortest-path graph metrics, metric audit."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import floyd_warshall

from wail_ref.costs import (
    MetricReport,
    WeightedGraph,
    as_cost_matrix,
    check_metric,
    euclidean_cost,
    graph_shortest_path_cost,
    grid_state_graph,
    gridworld_sa_graph,
)

SETTINGS = settings(max_examples=25, deadline=None)


@st.composite
def point_clouds(draw, max_n: int = 12, max_dim: int = 4) -> np.ndarray:
    n = draw(st.integers(1, max_n))
    k = draw(st.integers(1, max_dim))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return rng.normal(size=(n, k)) * draw(st.sampled_from([1e-3, 1.0, 1e3]))


@SETTINGS
@given(point_clouds())
def test_euclidean_cost_matches_pairwise_norms_and_is_a_metric(x):
    c = euclidean_cost(x)
    brute = np.array([[np.sqrt(np.sum((xi - xj) ** 2)) for xj in x] for xi in x])
    np.testing.assert_allclose(c, brute, rtol=1e-12, atol=1e-12 * (1 + brute.max()))
    assert np.array_equal(c, c.T) and np.all(np.diagonal(c) == 0)
    assert check_metric(c).is_metric


def _brute_triangle(c: np.ndarray, tol: float) -> tuple[int, float]:
    n = c.shape[0]
    count, worst = 0, 0.0
    for i, k, j in itertools.product(range(n), repeat=3):
        ex = c[i, j] - c[i, k] - c[k, j]
        count += ex > tol
        worst = max(worst, ex)
    return count, worst


@SETTINGS
@given(st.integers(2, 7), st.integers(0, 2**32 - 1))
def test_check_metric_counts_triangle_violations_like_brute_force(n, seed):
    rng = np.random.default_rng(seed)
    a = rng.exponential(size=(n, n)) ** 3  # heavy tails: often not a metric
    c = np.triu(a, 1) + np.triu(a, 1).T
    rep = check_metric(c, block=3)
    count, worst = _brute_triangle(c, rep.atol)
    assert rep.n_violations == count
    assert rep.max_violation == pytest.approx(worst if worst > 0 else 0.0, abs=1e-12)
    if rep.worst_triple is not None:
        i, k, j = rep.worst_triple
        assert c[i, j] - c[i, k] - c[k, j] == pytest.approx(rep.max_violation)


def test_check_metric_golden_violation():
    # d(0, 2) = 5 > d(0, 1) + d(1, 2) = 2: violated by 3 through k = 1, in both orientations
    c = np.array([[0.0, 1.0, 5.0], [1.0, 0.0, 1.0], [5.0, 1.0, 0.0]])
    rep = check_metric(c)
    assert isinstance(rep, MetricReport)
    assert not rep.is_metric and rep.n_violations == 2
    assert rep.max_violation == pytest.approx(3.0)
    assert rep.worst_triple in {(0, 1, 2), (2, 1, 0)}


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (np.ones((2, 3)), "square"),
        (np.array([[0.0, np.nan], [np.nan, 0.0]]), "NaN"),
        (np.array([[0.0, -1.0], [-1.0, 0.0]]), "non-negative"),
        (np.array([[1.0, 1.0], [1.0, 0.0]]), "diagonal"),
        (np.array([[0.0, 1.0], [2.0, 0.0]]), "symmetric"),
    ],
)
def test_check_metric_rejects_non_metrics_naming_the_argument(bad, match):
    with pytest.raises(ValueError, match=match) as err:
        check_metric(bad, name="my_cost")
    assert "my_cost" in str(err.value)


def test_as_cost_matrix_validation():
    c = as_cost_matrix([[0, 2], [1, 0]], 2)  # any non-negative matrix is a ground cost
    assert c.dtype == np.float64
    with pytest.raises(ValueError, match=r"cost: expected shape \(3, 3\)"):
        as_cost_matrix(np.zeros((2, 2)), 3)
    with pytest.raises(ValueError, match=r"cost: .*NaN"):
        as_cost_matrix(np.array([[0, np.nan], [0, 0]]), 2)
    with pytest.raises(ValueError, match=r"cost: .*non-negative"):
        as_cost_matrix(np.array([[0, -1], [0, 0]]), 2)


@st.composite
def random_graphs(draw, max_n: int = 9):
    n = draw(st.integers(2, max_n))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    # a random spanning tree plus random extra edges keeps it connected
    edges = [(int(rng.integers(i)), i) for i in range(1, n)]
    edges += [
        tuple(int(v) for v in rng.integers(n, size=2)) for _ in range(draw(st.integers(0, 2 * n)))
    ]
    weights = rng.uniform(0.1, 3.0, size=len(edges))
    return WeightedGraph(n, np.array(edges), weights)


@SETTINGS
@given(random_graphs())
def test_graph_shortest_path_cost_matches_floyd_warshall(g):
    dense = np.full((g.n_nodes, g.n_nodes), np.inf)
    np.fill_diagonal(dense, 0.0)
    for (u, v), w in zip(g.edges, g.weights, strict=True):
        if u != v:
            dense[u, v] = dense[v, u] = min(dense[u, v], w)
    expected = floyd_warshall(np.where(np.isinf(dense), 0, dense), directed=False)
    got = graph_shortest_path_cost(g)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    assert check_metric(got).is_metric
    # the edge-list and adjacency-matrix inputs give the same metric
    np.testing.assert_allclose(graph_shortest_path_cost(g.edges, weights=g.weights), got)
    np.testing.assert_allclose(graph_shortest_path_cost(g.adjacency()), got)


def test_graph_shortest_path_cost_rejects_disconnected_graph():
    with pytest.raises(ValueError, match="disconnected"):
        graph_shortest_path_cost(np.array([[0, 1], [2, 3]]))
    with pytest.raises(ValueError, match="weights"):
        graph_shortest_path_cost(np.array([[0, 1]]), weights=[-1.0])


def test_gridworld_sa_graph_metric_is_grid_plus_heading_distance():
    h, w = 3, 4
    g = gridworld_sa_graph(h, w)
    assert g.n_nodes == h * w * 4
    d = graph_shortest_path_cost(g)
    moves = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]], dtype=float)
    cells = np.argwhere(np.ones((h, w), dtype=bool))
    # without walls: Manhattan distance on cells + Euclidean distance between move vectors
    for x, y in itertools.product(range(g.n_nodes), repeat=2):
        (s, a), (t, b) = divmod(x, 4), divmod(y, 4)
        want = np.abs(cells[s] - cells[t]).sum() + np.linalg.norm(moves[a] - moves[b])
        assert d[x, y] == pytest.approx(want)


def test_gridworld_sa_graph_indexing_matches_the_mdp_and_respects_walls():
    from wail_ref.mdp import gridworld

    walls = [(0, 1), (1, 1)]
    mdp = gridworld(3, 3, walls=walls)
    g = gridworld_sa_graph(3, 3, walls=walls)
    assert g.n_nodes == mdp.n_state_actions
    d = graph_shortest_path_cost(g)
    feats = mdp.sa_features()
    # same action, so the feature distance is the straight-line cell distance; walls only
    # lengthen paths: graph metric >= Euclidean cell distance, equal along a free row
    e = euclidean_cost(feats)
    assert np.all(d >= e - 1e-12)
    s0 = int(np.flatnonzero((mdp.state_features == [0, 0]).all(1))[0])
    s2 = int(np.flatnonzero((mdp.state_features == [0, 2]).all(1))[0])
    assert d[s0 * 4, s2 * 4] == pytest.approx(6.0)  # around the wall: down 2, right 2, up 2
    assert grid_state_graph(3, 3, walls).n_nodes == mdp.n_states
