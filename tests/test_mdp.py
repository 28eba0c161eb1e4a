"""FiniteMDP validation and the generators."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import wail_ref as w


def test_frozen_and_read_only():
    mdp = w.garnet(4, 2, 2, seed=1)
    with pytest.raises(ValueError):
        mdp.P[0, 0, 0] = 1.0
    with pytest.raises(AttributeError):
        mdp.gamma = 0.5  # type: ignore[misc]
    assert (mdp.n_states, mdp.n_actions, mdp.n_state_actions) == (4, 2, 8)


def test_generators_are_seeded_and_valid():
    a, b = w.garnet(6, 3, 3, seed=5), w.garnet(6, 3, 3, seed=5)
    np.testing.assert_array_equal(a.P, b.P)
    assert not np.array_equal(a.P, w.garnet(6, 3, 3, seed=6).P)
    np.testing.assert_allclose(a.P.sum(-1), 1.0, atol=1e-12)
    assert a.sa_features().shape == (18, 2 + 3)


def test_gridworld_moves_walls_and_slip():
    g = w.gridworld(2, 3, walls=[(0, 1)], slip=0.3)
    # free cells row-major: (0,0) (0,2) (1,0) (1,1) (1,2)
    assert g.n_states == 5
    cells = w.mdp.gridworld_cells(g)
    assert [tuple(c) for c in cells] == [(0, 0), (0, 2), (1, 0), (1, 1), (1, 2)]
    # from (0,0), "right" hits the wall -> stays with prob 0.7; down -> (1,0) w.p. 0.1
    np.testing.assert_allclose(g.P[0, 1, 0], 0.7 + 0.1 + 0.1)  # right, up, left all stay
    np.testing.assert_allclose(g.P[0, 1, 2], 0.1)
    assert g.reward[4].tolist() == [1.0] * 4 and g.reward[:4].sum() == 0
    # features: [row, col, dr, dc] of state-action s*A + a
    np.testing.assert_array_equal(g.sa_features()[1 * 4 + 2], [0, 2, 1, 0])


def test_chain_dynamics():
    c = w.chain(3, slip=0.25)
    np.testing.assert_allclose(c.P[1, 1], [0.25, 0, 0.75])
    np.testing.assert_allclose(c.P[0, 0], [0.75, 0.25, 0])  # left end reflects


def test_sparse_P_round_trip_and_validation():
    g = w.gridworld(3, 3, slip=0.1)
    T = sp.csr_array(g.P.reshape(9 * 4, 9))
    s = w.FiniteMDP(T, g.mu0, g.gamma)
    assert s.is_sparse and s.n_actions == 4
    np.testing.assert_array_equal(s.dense_P(), g.P)
    bad = T.copy()
    bad.data[0] += 0.5
    with pytest.raises(ValueError, match=r"P: each row p\(\.\|s, a\) must sum to 1"):
        w.FiniteMDP(bad, g.mu0, g.gamma)
    with pytest.raises(ValueError, match=r"P: a sparse P must have shape \(S \* A, S\)"):
        w.FiniteMDP(sp.csr_array(np.ones((5, 3)) / 3), np.ones(3) / 3, 0.9)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"gamma": 1.0}, r"gamma: must lie in the open interval \(0, 1\)"),
        ({"gamma": 0.0}, "gamma: must lie in the open interval"),
        ({"gamma": float("nan")}, "gamma: must lie in the open interval"),
        ({"mu0": np.array([0.5, 0.6])}, "mu0: must sum to 1"),
        ({"mu0": np.array([1.5, -0.5])}, "mu0: entries must be non-negative"),
        ({"mu0": np.ones(3) / 3}, r"mu0: expected shape \(2,\), got \(3,\)"),
        ({"P": np.ones((2, 2)) / 2}, "P: expected an array with ndim 3"),
        ({"P": np.ones((2, 1, 3)) / 3}, r"P: expected shape \(S, A, S\)"),
        ({"P": np.array([[[0.5, 0.6]], [[1.0, 0.0]]])}, r"P: each row .* row \(0, 0\) sums to 1.1"),
        ({"P": np.array([[[1.5, -0.5]], [[1.0, 0.0]]])}, "P: entries must be non-negative"),
        ({"P": np.array([[[np.nan, 1.0]], [[1.0, 0.0]]])}, "P: contains NaN"),
        ({"reward": np.ones((3, 1))}, r"reward: expected shape \(2, 1\)"),
        ({"state_features": np.ones((3, 2))}, "state_features: expected 2 rows"),
    ],
)
def test_bad_mdp_arguments_are_named(kwargs, match):
    args = {"P": np.array([[[0.5, 0.5]], [[1.0, 0.0]]]), "mu0": np.array([0.5, 0.5]), "gamma": 0.9}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        w.FiniteMDP(**args)


def test_bad_generator_arguments():
    with pytest.raises(ValueError, match="branching: must be <= n_states"):
        w.garnet(3, 2, 4)
    with pytest.raises(ValueError, match=r"goal: .* is a wall"):
        w.gridworld(2, 2, walls=[(1, 1)], goal=(1, 1))
    with pytest.raises(ValueError, match="slip: must lie in"):
        w.gridworld(2, 2, slip=1.5)
    with pytest.raises(ValueError, match="sa_features: this MDP has no"):
        w.FiniteMDP(np.ones((1, 1, 1)), np.ones(1), 0.5).sa_features()
