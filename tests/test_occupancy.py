"""Occupancy measures, the Bellman flow and Prop. 2.1, each against an independent route."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize
from hypothesis import given, settings
from hypothesis import strategies as st

import wail_ref as w
from tests.strategies import mdp_and_policy, mdps, random_stochastic, rngs
from wail_ref.occupancy import (
    MERGE_MIN_DUPLICATE_FRACTION,
    _duplicate_fraction,
    _policy_transitions,
    policy_matrix,
)

SETTINGS = settings(max_examples=40, deadline=None)


def dense_occupancy(mdp: w.FiniteMDP, pi: np.ndarray) -> np.ndarray:
    """Independent dense route: Neumann-free solve of d = (1-g) mu0 + g P_pi^T d by numpy."""
    P = mdp.dense_P()
    P_pi = np.einsum("sa,sat->st", pi, P)
    d = np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi.T, (1 - mdp.gamma) * mdp.mu0)
    return d[:, None] * pi


# --------------------------------------------------------------------------- golden cases


def test_golden_two_state_path():
    """s0 -> s1 -> s1 ..., mu0 = delta_0: d = ((1-g), g) by hand."""
    g = 0.7
    P = np.array([[[0.0, 1.0]], [[0.0, 1.0]]])
    mdp = w.FiniteMDP(P, np.array([1.0, 0.0]), g)
    rho = w.occupancy_measure(mdp, np.ones((2, 1)))
    np.testing.assert_allclose(rho, [[1 - g], [g]], atol=1e-14)


def test_golden_single_state_is_policy_and_entropy():
    """One state: rho = pi, and H(uniform over 2 actions) = log 2 / (1 - gamma)."""
    g = 0.9
    mdp = w.FiniteMDP(np.ones((1, 2, 1)), np.ones(1), g)
    pi = np.array([[0.5, 0.5]])
    np.testing.assert_allclose(w.occupancy_measure(mdp, pi), pi, atol=1e-15)
    assert w.causal_entropy(mdp, pi) == pytest.approx(np.log(2) / (1 - g), abs=1e-12)


def test_golden_two_cycle():
    """s0 <-> s1 deterministic cycle from s0: d0 = (1-g) sum g^{2k} = 1/(1+g)."""
    g = 0.5
    P = np.array([[[0.0, 1.0]], [[1.0, 0.0]]])
    mdp = w.FiniteMDP(P, np.array([1.0, 0.0]), g)
    rho = w.occupancy_measure(mdp, np.ones((2, 1)))
    np.testing.assert_allclose(rho.ravel(), [1 / (1 + g), g / (1 + g)], atol=1e-14)


# --------------------------------------------------------------------------- properties


@SETTINGS
@given(mdp_and_policy(positive_mu0=False))
def test_occupancy_is_in_B_and_sums_to_one(mp):
    mdp, pi = mp
    rho = w.occupancy_measure(mdp, pi)
    assert rho.min() >= 0
    assert rho.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.max(np.abs(w.bellman_flow_residual(mdp, rho))) < 1e-12
    assert w.in_bellman_polytope(mdp, rho)
    np.testing.assert_allclose(rho, dense_occupancy(mdp, pi), atol=1e-12)


@SETTINGS
@given(mdp_and_policy())
def test_round_trip_pi_rho_pi(mp):
    """Prop. 2.1: with mu0 > 0, pi -> rho_pi -> pi_rho is the identity."""
    mdp, pi = mp
    back = w.policy_from_occupancy(w.occupancy_measure(mdp, pi))
    np.testing.assert_allclose(back, pi, atol=1e-10)


@SETTINGS
@given(mdps(), rngs)
def test_lp_points_of_B_are_occupancies_of_their_own_policy(mdp, rng):
    """Every vertex of B found by HiGHS with a random objective satisfies rho = rho_{pi_rho}."""
    S, A = mdp.n_states, mdp.n_actions
    # Flow constraints E rho = (1-g) mu0 with E[s', (s,a)] = 1[s = s'] - g p(s'|s,a).
    E = np.kron(np.eye(S), np.ones((1, A))) - mdp.gamma * mdp.dense_P().reshape(S * A, S).T
    c = rng.normal(size=S * A)
    res = scipy.optimize.linprog(
        c, A_eq=E, b_eq=(1 - mdp.gamma) * mdp.mu0, bounds=(0, None), method="highs"
    )
    assert res.status == 0
    rho = res.x.reshape(S, A)
    assert w.in_bellman_polytope(mdp, rho, atol=1e-9)
    again = w.occupancy_measure(mdp, w.policy_from_occupancy(rho))
    np.testing.assert_allclose(again, rho, atol=1e-9)


@SETTINGS
@given(mdps(positive_mu0=False), rngs)
def test_round_trip_rho_pi_rho_on_random_points_of_B(mdp, rng):
    """rho -> pi_rho -> rho_{pi_rho} on mixtures of occupancies (B is convex), any mu0."""
    S, A = mdp.n_states, mdp.n_actions
    rhos = [w.occupancy_measure(mdp, random_stochastic(rng, (S, A))) for _ in range(3)]
    lam = rng.dirichlet(np.ones(3))
    rho = sum(lk * r for lk, r in zip(lam, rhos, strict=True))
    assert w.in_bellman_polytope(mdp, rho, atol=1e-12)
    again = w.occupancy_measure(mdp, w.policy_from_occupancy(rho))
    np.testing.assert_allclose(again, rho, atol=1e-11)


@SETTINGS
@given(mdp_and_policy())
def test_expected_return_three_routes(mp):
    """<r, rho>/(1-g) == mu0 . V (policy evaluation) == dense Bellman solve."""
    mdp, pi = mp
    ret = w.expected_return(mdp, pi)
    v, q = w.policy_evaluation(mdp, pi)
    assert ret == pytest.approx(float(mdp.mu0 @ v), rel=1e-10, abs=1e-10)
    P_pi = np.einsum("sa,sat->st", pi, mdp.dense_P())
    v_dense = np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi, (pi * mdp.reward).sum(1))
    np.testing.assert_allclose(v, v_dense, atol=1e-10)
    np.testing.assert_allclose((pi * q).sum(1), v, atol=1e-10)


@SETTINGS
@given(mdp_and_policy(positive_mu0=False))
def test_causal_entropy_equals_discounted_per_step_entropy_recursion(mp):
    """H(pi) = E_rho[-log pi]/(1-g) equals the recursion h_V = H(pi(.|s)) + g P_pi h_V at mu0."""
    mdp, pi = mp
    with np.errstate(divide="ignore", invalid="ignore"):
        per_state = -np.nansum(np.where(pi > 0, pi * np.log(pi), 0.0), axis=1)
    P_pi = np.einsum("sa,sat->st", pi, mdp.dense_P())
    # value iteration of the per-step entropy (an iterative route, not a linear solve)
    hv = np.zeros(mdp.n_states)
    for _ in range(2000):
        hv = per_state + mdp.gamma * P_pi @ hv
    assert w.causal_entropy(mdp, pi) == pytest.approx(float(mdp.mu0 @ hv), rel=1e-9, abs=1e-9)


def test_expected_return_matches_monte_carlo():
    """Discounted returns of sampled trajectories agree within 4 standard errors."""
    mdp = w.garnet(8, 3, 3, gamma=0.8, seed=3)
    rng = np.random.default_rng(0)
    pi = random_stochastic(rng, (8, 3))
    H = 120  # gamma^H ~ 2e-12: truncation negligible
    traj = w.sample_trajectories(mdp, pi, 4000, H, seed=1)
    disc = mdp.gamma ** np.arange(H)
    returns = (mdp.reward[traj.states[:, :-1], traj.actions] * disc).sum(axis=1)
    se = returns.std(ddof=1) / np.sqrt(len(returns))
    assert abs(returns.mean() - w.expected_return(mdp, pi)) < 4 * se


def test_restart_chain_visits_converge_to_occupancy():
    """The paper's restart chain M_pi has stationary law rho_pi (multinomial 5-sigma bound)."""
    mdp = w.gridworld(3, 3, slip=0.1, gamma=0.8)
    pi = random_stochastic(np.random.default_rng(1), (9, 4))
    states, actions = w.sample_restart_chain(mdp, pi, 2000, seed=2, n_chains=200)
    freq = w.visit_frequencies(states[:, 200:], actions[:, 200:], 9, 4)
    rho = w.occupancy_measure(mdp, pi)
    n = states[:, 200:].size
    # samples are correlated along a chain; 200 chains x 1800 steps, mixing time ~ 1/(1-g) = 5:
    # inflate the binomial standard error by sqrt(2 * 5) to be conservative.
    se = np.sqrt(rho * (1 - rho) / n) * np.sqrt(10)
    assert np.all(np.abs(freq - rho) < 5 * se + 1e-12)


def test_empirical_occupancy_of_long_trajectories_converges():
    mdp = w.chain(5, slip=0.2, gamma=0.7)
    pi = np.full((5, 2), 0.5)
    traj = w.sample_trajectories(mdp, pi, 20000, 80, seed=4)
    emp = w.empirical_occupancy(traj, mdp.gamma, 5, 2)
    assert emp.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(emp, w.occupancy_measure(mdp, pi), atol=0.01)


def test_sparse_and_dense_and_solvers_agree():
    dense = w.gridworld(6, 7, walls=[(2, 2), (3, 4)], slip=0.2, sparse=False)
    sparse = w.gridworld(6, 7, walls=[(2, 2), (3, 4)], slip=0.2, sparse=True)
    assert sparse.is_sparse and not dense.is_sparse
    np.testing.assert_array_equal(dense.dense_P(), sparse.dense_P())
    pi = random_stochastic(np.random.default_rng(0), (dense.n_states, 4))
    a = w.occupancy_measure(dense, pi, solver="lu")
    for solver in ("gmres", "power", "bicgstab"):
        np.testing.assert_allclose(a, w.occupancy_measure(sparse, pi, solver=solver), atol=1e-12)
    # 1600 / 600 states: "auto" iterates (gridworld: power hands over to BiCGSTAB; Garnet: power
    # iteration throughout, on P_pi built without the sparse product)
    for big in (w.gridworld(40, 40, slip=0.1), w.garnet(600, 3, 4, gamma=0.95, seed=2)):
        pib = random_stochastic(np.random.default_rng(1), (big.n_states, big.n_actions))
        lu = w.occupancy_measure(big, pib, solver="lu")
        for solver in ("auto", "bicgstab", "power"):
            rho = w.occupancy_measure(big, pib, solver=solver)
            assert np.abs(rho - lu).sum() <= 1e-12  # the documented l1 guarantee
            assert np.abs(w.bellman_flow_residual(big, rho)).sum() <= 1e-12 * (1 - big.gamma)
    np.testing.assert_allclose(a, dense_occupancy(dense, pi), atol=1e-12)


def test_policy_transitions_both_builds_equal_the_dense_product():
    """P_pi from T's own entries (Garnet: few duplicates) or from Pi @ T (gridworld: merged)."""
    rng = np.random.default_rng(3)
    for mdp, merged in ((w.garnet(60, 3, 4, seed=1), False), (w.gridworld(5, 6, slip=0.2), True)):
        S, A = mdp.n_states, mdp.n_actions
        T = mdp.transition_matrix
        before = (T.data.copy(), T.indices.copy(), T.indptr.copy())
        frac = _duplicate_fraction(T, S, A)
        assert (frac >= MERGE_MIN_DUPLICATE_FRACTION) == merged
        pi = random_stochastic(rng, (S, A))
        P = _policy_transitions(mdp, pi)
        np.testing.assert_allclose(
            P.toarray(), np.einsum("sa,sat->st", pi, mdp.dense_P()), atol=1e-15
        )
        for got, want in zip((T.data, T.indices, T.indptr), before, strict=True):
            np.testing.assert_array_equal(got, want)  # the MDP's matrix is shared, not changed


def test_policy_from_occupancy_uniform_on_unvisited_states():
    rho = np.array([[0.2, 0.3], [0.0, 0.0], [0.5, 0.0]])
    pi = w.policy_from_occupancy(rho)
    np.testing.assert_allclose(pi, [[0.4, 0.6], [0.5, 0.5], [1.0, 0.0]])


def test_policy_matrix_gives_state_transitions():
    mdp = w.garnet(4, 2, 2, seed=0)
    pi = np.full((4, 2), 0.5)
    P_pi = (policy_matrix(mdp, pi) @ mdp.transition_matrix).toarray()
    np.testing.assert_allclose(P_pi, 0.5 * mdp.P.sum(axis=1), atol=1e-15)


# --------------------------------------------------------------------------- bad input


@pytest.fixture
def small():
    return w.garnet(3, 2, 2, seed=0)


@pytest.mark.parametrize(
    ("policy", "match"),
    [
        (np.full((3, 2), 0.6), r"policy: each row .* row \(0,\) sums to 1.2"),
        (np.array([[1.5, -0.5], [0.5, 0.5], [0.5, 0.5]]), "policy: entries must be non-negative"),
        (np.full((2, 2), 0.5), r"policy: expected shape \(3, 2\), got \(2, 2\)"),
        (np.full((3, 2), np.nan), "policy: contains NaN"),
        (np.full(6, 1 / 6), r"policy: expected shape \(3, 2\), got \(6,\)"),
    ],
)
def test_bad_policy_is_named(small, policy, match):
    with pytest.raises(ValueError, match=match):
        w.occupancy_measure(small, policy)
    with pytest.raises(ValueError, match=match):
        w.causal_entropy(small, policy)


def test_bad_rho_and_other_arguments(small):
    with pytest.raises(ValueError, match=r"rho: expected shape \(3, 2\)"):
        w.bellman_flow_residual(small, np.ones((2, 2)) / 4)
    with pytest.raises(ValueError, match="rho: entries must be non-negative"):
        w.policy_from_occupancy(np.array([[0.5, -0.1], [0.6, 0.0]]))
    with pytest.raises(ValueError, match="rho: contains NaN"):
        w.policy_from_occupancy(np.array([[np.nan, 0.1]]))
    with pytest.raises(ValueError, match=r"mdp: expected a wail_ref\.FiniteMDP"):
        w.occupancy_measure("not an mdp", np.ones((3, 2)) / 2)
    with pytest.raises(ValueError, match="reward: expected shape"):
        w.expected_return(small, np.ones((3, 2)) / 2, np.ones(3))
    with pytest.raises(ValueError, match="solver: expected"):
        w.occupancy_measure(small, np.ones((3, 2)) / 2, solver="magic")
    with pytest.raises(ValueError, match="n_trajectories: must be >= 1"):
        w.sample_trajectories(small, np.ones((3, 2)) / 2, 0, 5)
    traj = w.sample_trajectories(small, np.ones((3, 2)) / 2, 2, 5)
    with pytest.raises(ValueError, match="gamma: must lie in the open interval"):
        w.empirical_occupancy(traj, 1.0, 3, 2)
    with pytest.raises(ValueError, match="trajectories: indices out of range"):
        w.empirical_occupancy(traj, 0.9, 1, 2)
    with pytest.raises(ValueError, match="one more state than actions"):
        w.Trajectories(np.zeros((2, 5), int), np.zeros((2, 5), int))


@given(st.integers(1, 4))
@settings(max_examples=5, deadline=None)
def test_trajectories_slice(k):
    mdp = w.chain(4)
    traj = w.sample_trajectories(mdp, np.full((4, 2), 0.5), 5, 7, seed=k)
    sub = traj[:k]
    assert sub.n_trajectories == k and sub.horizon == 7
    np.testing.assert_array_equal(sub.states, traj.states[:k])
