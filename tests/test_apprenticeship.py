"""Prop. 3.1 / 3.2, the exact Wasserstein apprenticeship solution, RL o IRL_psi and GAIL as OT.

Every test compares independent computations of one number: HiGHS LPs (psi, psi*), POT's network
simplex (W1), cvxpy exponential-cone programs (three different formulations of Eq. (claim)),
soft value iteration, and closed forms. Tolerances are stated next to each assertion; the
cvxpy routes run CLARABEL at 1e-10 gap/feasibility tolerances, which leaves objective errors of
~1e-9 and policy errors of ~1e-6 (an interior-point policy error is ~sqrt of the gap).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog
from scipy.spatial.distance import jensenshannon

from tests.strategies import mdps, random_stochastic, rngs
from wail_ref import FiniteMDP, occupancy_measure, soft_value_iteration, temperature_for
from wail_ref.apprenticeship import (
    adversarial_apprenticeship,
    apprenticeship_dual_value,
    apprenticeship_objective,
    flow_constraints,
    gail_apprenticeship,
    gail_discriminator,
    gail_objective,
    irl_psi,
    irl_psi_objective,
    jensen_shannon,
    psi,
    psi_conjugate,
    soft_optimal_value,
    wasserstein_apprenticeship,
    wasserstein_apprenticeship_graph,
)
from wail_ref.costs import euclidean_cost
from wail_ref.ot import lipschitz_violation, wasserstein

SETTINGS = settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
small_mdps = mdps(min_states=2, max_states=5, min_actions=2, max_actions=3)


def _setup(mdp: FiniteMDP, rng: np.random.Generator, sparse_expert: bool = False):
    S, A = mdp.n_states, mdp.n_actions
    D = euclidean_cost(mdp.sa_features())
    pi_E = random_stochastic(rng, (S, A), 0.5 if sparse_expert else 0.0)
    pi = random_stochastic(rng, (S, A))
    return D, occupancy_measure(mdp, pi_E), occupancy_measure(mdp, pi), pi


# --------------------------------------------------------------------------------------------
# Prop. 3.2: psi and psi*
# --------------------------------------------------------------------------------------------


@SETTINGS
@given(mdp=small_mdps, rng=rngs, sparse=st.booleans())
def test_psi_conjugate_equals_wasserstein(mdp, rng, sparse):
    """Prop. 3.2: psi*(rho_pi - rho_E) = W_d(rho_pi, rho_E) (dual LP vs network simplex)."""
    D, rho_E, rho, _ = _setup(mdp, rng, sparse)
    w = wasserstein(rho, rho_E, D).value
    assert psi_conjugate(mdp, rho - rho_E, rho_E, D) == pytest.approx(w, abs=1e-7)


@SETTINGS
@given(mdp=small_mdps, rng=rngs)
def test_fenchel_young_and_equality_at_minus_potential(mdp, rng):
    """<c, x> - psi(c) <= psi*(x) for random c; equality (and psi = 0) at c = -potential."""
    D, rho_E, rho, _ = _setup(mdp, rng)
    x = rho - rho_E
    ot = wasserstein(rho, rho_E, D)
    conj = psi_conjugate(mdp, x, rho_E, D)
    for scale in (0.1, 1.0, 10.0):
        c = scale * rng.normal(size=x.shape)
        assert np.sum(c * x) - psi(mdp, c, rho_E, D) <= conj + 1e-8
    c_star = -ot.potential
    assert psi(mdp, c_star, rho_E, D) == pytest.approx(0.0, abs=1e-8)
    assert np.sum(c_star * x) - psi(mdp, c_star, rho_E, D) == pytest.approx(conj, abs=1e-7)


@SETTINGS
@given(mdp=small_mdps, rng=rngs)
def test_psi_conjugate_is_infinite_off_the_bellman_polytope(mdp, rng):
    """psi*(x) = +inf when x + rho_E violates the flow equation or has a negative entry."""
    D, rho_E, rho, _ = _setup(mdp, rng)
    S, A = mdp.n_states, mdp.n_actions
    # (a) flow violated: move mass 1e-3 between two states (stays a probability measure)
    bad = rho.copy()
    t = 1e-3 * min(1.0, bad[0].sum() / 1e-3)
    bad[0] -= t * bad[0] / bad[0].sum()
    bad[1, 0] += t
    assert np.abs(flow_constraints(mdp)[0] @ bad.ravel() - flow_constraints(mdp)[1]).max() > 1e-6
    assert psi_conjugate(mdp, bad - rho_E, rho_E, D) == math.inf
    # (b) flow holds (affine extrapolation of two members of B) but an entry is negative
    rho2 = occupancy_measure(mdp, random_stochastic(rng, (S, A)))
    diff = rho2 - rho
    if np.abs(diff).max() < 1e-6:
        return
    ratios = np.where(diff < 0, rho2 / np.where(diff < 0, -diff, 1.0), np.inf)
    t_neg = float(ratios.min()) + 0.05  # rho2 + t diff has a negative entry
    ext = rho2 + t_neg * diff
    assert ext.min() < 0
    assert np.abs(flow_constraints(mdp)[0] @ ext.ravel() - flow_constraints(mdp)[1]).max() < 1e-9
    assert psi_conjugate(mdp, ext - rho_E, rho_E, D) == math.inf


@SETTINGS
@given(mdp=small_mdps, rng=rngs)
def test_psi_is_convex_nonnegative_and_invariant(mdp, rng):
    """Midpoint convexity; psi >= 0 when rho_E in B; invariance to constants and shaping."""
    D, rho_E, _, _ = _setup(mdp, rng)
    c1, c2 = rng.normal(size=rho_E.shape) * 2, rng.normal(size=rho_E.shape) * 2
    p1, p2 = psi(mdp, c1, rho_E, D), psi(mdp, c2, rho_E, D)
    assert psi(mdp, 0.5 * (c1 + c2), rho_E, D) <= 0.5 * (p1 + p2) + 1e-9
    assert p1 >= -1e-9 and p2 >= -1e-9
    assert psi(mdp, c1 + 3.7, rho_E, D) == pytest.approx(p1, abs=1e-8)
    M, _ = flow_constraints(mdp)
    shaping = (M.T @ rng.normal(size=mdp.n_states)).reshape(c1.shape)
    assert psi(mdp, c1 + shaping, rho_E, D) == pytest.approx(p1, abs=1e-7)


def test_psi_conjugate_for_a_non_metric_cost_is_the_ot_cost_not_the_lipschitz_ipm():
    """With D = squared Euclidean (no triangle inequality) psi* is the OT cost of D, which
    exceeds the sup over D-Lipschitz rewards: Prop. 3.2 holds, Prop. 3.1's single reward does not."""
    import ot as pot

    # three states on a line (positions 0, 1, 2), actions do not move; D = squared distance,
    # so D(0, 2) = 4 > D(0, 1) + D(1, 2) = 2
    S, A = 3, 2
    P = np.zeros((S, A, S))
    P[np.arange(S), :, np.arange(S)] = 1.0
    mdp = FiniteMDP(
        P, np.array([0.8, 0.1, 0.1]), 0.9,
        state_features=np.arange(S, dtype=float)[:, None], action_features=0.1 * np.eye(A),
    )
    D = euclidean_cost(mdp.sa_features()) ** 2
    rho = occupancy_measure(mdp, np.full((S, A), 0.5))
    rho_E = np.array([[0.05, 0.05], [0.05, 0.05], [0.4, 0.4]])  # not in B: psi needs no more
    ot_cost = float(pot.emd2(rho.ravel(), rho_E.ravel(), D))
    conj = psi_conjugate(mdp, rho - rho_E, rho_E, D)
    assert conj == pytest.approx(ot_cost, abs=1e-7)
    n = D.shape[0]
    ii, jj = np.nonzero(~np.eye(n, dtype=bool))
    a_ub = np.zeros((ii.size, n))
    a_ub[np.arange(ii.size), ii] = 1.0
    a_ub[np.arange(ii.size), jj] = -1.0
    res = linprog(-(rho_E - rho).ravel(), A_ub=a_ub, b_ub=D[ii, jj], bounds=(None, None))
    lipschitz_sup = -res.fun
    assert lipschitz_sup < conj - 1.0  # 2.6 (direct transport) vs 1.4 (hops via state 1)


# --------------------------------------------------------------------------------------------
# Eq. (claim): exact solution and its cross-checks
# --------------------------------------------------------------------------------------------


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mdp=small_mdps, rng=rngs, lam=st.sampled_from([0.03, 0.1, 0.5]), sparse=st.booleans())
def test_apprenticeship_primal_adversarial_and_irl_routes_agree(mdp, rng, lam, sparse):
    """Three convex programs (primal in (rho, T); max over Lip(1) rewards; IRL_psi) and the
    independent objective evaluation agree; the reward is a 1-Lipschitz saddle potential."""
    D, rho_E, _, _ = _setup(mdp, rng, sparse)
    alpha = temperature_for(lam, mdp.gamma)
    res = wasserstein_apprenticeship(mdp, rho_E, D, lam)
    adv = adversarial_apprenticeship(mdp, rho_E, D, lam)
    irl = irl_psi(mdp, rho_E, D, lam)
    primal_indep = apprenticeship_objective(mdp, res.policy, rho_E, D, lam)
    # values (objective error of the solvers ~1e-9)
    assert res.objective == pytest.approx(primal_indep, abs=1e-7)
    assert adv.value == pytest.approx(res.objective, abs=1e-7)
    assert irl.value == pytest.approx(res.objective, abs=1e-7)
    # certified duality gap: weak duality g(r) <= P(pi) for Lipschitz r, computed by
    # soft value iteration (g) and network simplex + causal entropy (P)
    g_star = apprenticeship_dual_value(mdp, res.reward, rho_E, lam)
    assert lipschitz_violation(res.reward, D) < 1e-7
    assert lipschitz_violation(adv.reward, D) < 1e-7
    assert -1e-7 < primal_indep - g_star < 1e-6
    assert apprenticeship_dual_value(mdp, adv.reward, rho_E, lam) == pytest.approx(
        primal_indep, abs=1e-6
    )
    # saddle point: the policy is soft-optimal for the reward, the reward is an OT potential
    soft = soft_value_iteration(mdp, res.reward, alpha).policy
    assert np.abs(soft - res.policy).max() < 1e-4
    w = wasserstein(res.occupancy, rho_E, D).value
    assert np.sum(res.reward * (rho_E - res.occupancy)) == pytest.approx(w, abs=1e-6)
    assert res.wasserstein == pytest.approx(w, abs=1e-6)
    # the routes find the same (unique, strictly concave entropy) policy
    assert np.abs(adv.policy - res.policy).max() < 1e-4
    # Prop. 3.2: RL(IRL_psi(pi_E)) is the Wasserstein apprenticeship solution
    assert np.abs(irl.policy - res.policy).max() < 1e-4
    assert irl_psi_objective(mdp, irl.cost, rho_E, D, lam) == pytest.approx(irl.value, abs=1e-6)
    assert irl_psi_objective(mdp, -res.reward, rho_E, D, lam) == pytest.approx(
        irl.value, abs=1e-6
    )
    M, _ = flow_constraints(mdp)  # J is invariant under potential shaping c -> c + M^T w
    shaped = irl.cost + (M.T @ rng.normal(size=mdp.n_states)).reshape(irl.cost.shape)
    assert irl_psi_objective(mdp, shaped, rho_E, D, lam) == pytest.approx(irl.value, abs=1e-6)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mdp=small_mdps, rng=rngs)
def test_graph_flow_route_on_the_complete_graph_equals_the_dense_route(mdp, rng):
    """Complete graph with Euclidean edge lengths: its shortest-path metric is the Euclidean
    cost, so the Beckmann-flow program must reproduce the dense (rho, plan) program."""
    D, rho_E, _, _ = _setup(mdp, rng)
    n = D.shape[0]
    iu, ju = np.triu_indices(n, k=1)
    keep = D[iu, ju] > 0
    edges = np.stack([iu[keep], ju[keep]], axis=1)
    lam = 0.1
    fl = wasserstein_apprenticeship_graph(mdp, rho_E, edges, lam, weights=D[iu, ju][keep])
    dense = wasserstein_apprenticeship(mdp, rho_E, D, lam)
    assert fl.objective == pytest.approx(dense.objective, abs=1e-7)
    assert np.abs(fl.policy - dense.policy).max() < 1e-4
    assert lipschitz_violation(fl.reward, D) < 1e-7


def test_graph_flow_route_matches_the_dense_route_on_a_gridworld():
    """Beckmann-flow formulation (m edges) vs the dense (rho, plan) program on the graph's
    shortest-path metric: same value, policy, a 1-Lipschitz soft-optimal reward, exact W."""
    from wail_ref import gridworld, value_iteration
    from wail_ref.costs import graph_shortest_path_cost, gridworld_sa_graph
    from wail_ref.ot import wasserstein_graph

    mdp = gridworld(3, 3, slip=0.1)
    graph = gridworld_sa_graph(3, 3)
    D = graph_shortest_path_cost(graph)
    rho_E = occupancy_measure(mdp, 0.9 * value_iteration(mdp).policy + 0.1 / 4)
    lam = 0.05
    fl = wasserstein_apprenticeship_graph(mdp, rho_E, graph, lam)
    dense = wasserstein_apprenticeship(mdp, rho_E, D, lam)
    assert fl.objective == pytest.approx(dense.objective, abs=1e-7)
    assert fl.objective == pytest.approx(
        apprenticeship_objective(mdp, fl.policy, rho_E, D, lam), abs=1e-7
    )
    assert np.abs(fl.policy - dense.policy).max() < 1e-4
    assert lipschitz_violation(fl.reward, D) < 1e-7
    soft = soft_value_iteration(mdp, fl.reward, temperature_for(lam, mdp.gamma)).policy
    assert np.abs(soft - fl.policy).max() < 1e-4
    assert fl.wasserstein == pytest.approx(
        wasserstein_graph(fl.occupancy, rho_E, graph).value, abs=1e-7
    )


def test_soft_optimal_value_matches_entropy_plus_return():
    """(1 - gamma) mu0 . V_soft = <r, rho> + lambda H at the soft-optimal policy."""
    from wail_ref import causal_entropy

    rng = np.random.default_rng(0)
    S, A, lam = 4, 3, 0.2
    mdp = FiniteMDP(random_stochastic(rng, (S, A, S)), np.full(S, 1 / S), 0.9)
    r = rng.normal(size=(S, A))
    pol = soft_value_iteration(mdp, r, temperature_for(lam, mdp.gamma)).policy
    direct = float(np.sum(r * occupancy_measure(mdp, pol))) + lam * causal_entropy(mdp, pol)
    assert soft_optimal_value(mdp, r, lam) == pytest.approx(direct, abs=1e-9)


@pytest.mark.parametrize("deterministic", [False, True])
def test_expert_recovered_as_entropy_weight_vanishes(deterministic):
    """rho*(lambda) -> rho_E. A full-support expert is recovered exactly below a threshold
    (W is a sharp minimum: W >= min_{i!=j} D_ij * TV); a deterministic one at a rate ~ exp(-c/lambda)."""
    rng = np.random.default_rng(7)
    S, A = 5, 3
    mdp = FiniteMDP(
        random_stochastic(rng, (S, A, S)), 0.5 * rng.dirichlet(np.ones(S)) + 0.5 / S, 0.9,
        state_features=rng.normal(size=(S, 2)), action_features=np.eye(A),
    )
    D = euclidean_cost(mdp.sa_features())
    if deterministic:
        pi_E = np.eye(A)[rng.integers(0, A, size=S)]
    else:
        pi_E = random_stochastic(rng, (S, A))
    rho_E = occupancy_measure(mdp, pi_E)
    errs = [
        np.abs(wasserstein_apprenticeship(mdp, rho_E, D, lam).occupancy - rho_E).sum()
        for lam in (0.3, 0.03, 0.003)
    ]
    assert errs[0] > errs[2]
    assert errs[2] < (1e-3 if deterministic else 1e-6)


# --------------------------------------------------------------------------------------------
# GAIL as OT with a constant ground cost
# --------------------------------------------------------------------------------------------


@SETTINGS
@given(rng=rngs, n=st.integers(2, 12), kappa=st.floats(0.0, 5.0))
def test_gail_discriminator_value_and_vacuous_constraint(rng, n, kappa):
    """D* = rho_pi/(rho_pi + rho_E) maximises GAIL's objective with value 2 JS - log 4 (scipy's
    jensenshannon); with cost kappa >= 0 the OT constraint f + g <= kappa always holds."""
    p = rng.dirichlet(np.ones(n))
    q = rng.dirichlet(np.ones(n))
    d_star = gail_discriminator(p, q)
    best = gail_objective(d_star, p, q)
    js = float(jensenshannon(p, q)) ** 2  # scipy returns sqrt(JS), natural log
    assert jensen_shannon(p, q) == pytest.approx(js, abs=1e-12)
    assert best == pytest.approx(2 * js - math.log(4), abs=1e-10)
    for _ in range(5):
        other = np.clip(d_star + 0.2 * rng.normal(size=n), 1e-6, 1 - 1e-6)
        assert gail_objective(other, p, q) <= best + 1e-12
        f, g = np.log1p(-other), np.log(other)
        assert np.all(f[:, None] + g[None, :] <= kappa)


def test_gail_optimum_cost_is_constant_at_the_expert_and_uninformative():
    """At rho_pi = rho_E, D* = 1/2 and -log D* = log 2 everywhere: soft-RL on it returns the
    uniform policy, not the expert; WAIL's potential is a non-constant reward whose
    soft-optimal policy is the apprenticeship solution."""
    rng = np.random.default_rng(11)
    S, A, lam = 4, 3, 0.01
    mdp = FiniteMDP(
        random_stochastic(rng, (S, A, S)), np.full(S, 1 / S), 0.9,
        state_features=rng.normal(size=(S, 2)), action_features=np.eye(A),
    )
    D = euclidean_cost(mdp.sa_features())
    pi_E = np.eye(A)[rng.integers(0, A, size=S)] * 0.9 + 0.1 / A
    rho_E = occupancy_measure(mdp, pi_E)
    d_at_expert = gail_discriminator(rho_E, rho_E)
    np.testing.assert_array_equal(d_at_expert, 0.5)
    alpha = temperature_for(lam, mdp.gamma)
    uniform = soft_value_iteration(mdp, -np.log(d_at_expert), alpha).policy
    np.testing.assert_allclose(uniform, 1.0 / A, atol=1e-12)
    wail = wasserstein_apprenticeship(mdp, rho_E, D, lam)
    assert np.ptp(wail.reward) > 0.1
    assert np.abs(soft_value_iteration(mdp, wail.reward, alpha).policy - wail.policy).max() < 1e-4
    assert np.abs(wail.policy - pi_E).max() < 1e-4  # lambda = 0.01 recovers this expert
    assert np.abs(uniform - pi_E).max() > 0.5


def test_gail_exact_optimum_envelope_and_support_indicator_cost():
    """GAIL's exact optimum at lambda is soft-optimal for its final reward -log D* (envelope
    theorem: d(2 JS)/d rho_pi = log D*). For a deterministic expert and small lambda that
    reward is log 2 on supp rho_E and 0 off it (D* = 1/2 resp. 1): an indicator of the
    expert's support. It is still a valid reward here: greedy RL on it returns the expert, as
    greedy RL on WAIL's potential does."""
    from wail_ref import causal_entropy, value_iteration

    rng = np.random.default_rng(5)
    S, A = 4, 3
    mdp = FiniteMDP(
        random_stochastic(rng, (S, A, S)), np.full(S, 1 / S), 0.9,
        state_features=rng.normal(size=(S, 2)), action_features=np.eye(A),
    )
    D = euclidean_cost(mdp.sa_features())
    pi_E = np.eye(A)[rng.integers(0, A, size=S)]
    rho_E = occupancy_measure(mdp, pi_E)
    on = rho_E > 0
    spreads = []
    for lam in (0.3, 0.03, 0.003):
        g = gail_apprenticeship(mdp, rho_E, lam)
        alpha = temperature_for(lam, mdp.gamma)
        soft = soft_value_iteration(mdp, -g.cost, alpha).policy
        assert np.abs(soft - g.policy).max() < 1e-4
        js = jensen_shannon(g.occupancy, rho_E)
        assert g.objective == pytest.approx(
            -lam * causal_entropy(mdp, g.policy) + 2 * js - math.log(4), abs=1e-7
        )
        spreads.append(np.ptp(g.cost[on]))
    assert spreads[0] > 0.1 and spreads[2] < 1e-6  # constant on the support as lambda -> 0
    np.testing.assert_allclose(-g.cost[on], math.log(2), atol=1e-6)
    np.testing.assert_allclose(-g.cost[~on], 0.0, atol=1e-6)
    wail = wasserstein_apprenticeship(mdp, rho_E, D, 0.003)
    np.testing.assert_array_equal(value_iteration(mdp, -g.cost).policy, pi_E)
    np.testing.assert_array_equal(value_iteration(mdp, wail.reward).policy, pi_E)


# --------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------


def test_arguments_are_validated():
    rng = np.random.default_rng(0)
    S, A = 3, 2
    mdp = FiniteMDP(
        random_stochastic(rng, (S, A, S)), np.full(S, 1 / S), 0.9,
        state_features=rng.normal(size=(S, 2)), action_features=np.eye(A),
    )
    D = euclidean_cost(mdp.sa_features())
    rho_E = occupancy_measure(mdp, np.full((S, A), 0.5))
    with pytest.raises(ValueError, match="c: expected shape"):
        psi(mdp, np.zeros(S * A + 1), rho_E, D)
    with pytest.raises(ValueError, match="rho_E: must sum to 1"):
        psi(mdp, np.zeros((S, A)), rho_E * 2, D)
    with pytest.raises(ValueError, match="cost: expected shape"):
        psi_conjugate(mdp, np.zeros((S, A)), rho_E, D[:-1, :-1])
    with pytest.raises(ValueError, match="x: contains NaN"):
        psi_conjugate(mdp, np.full((S, A), np.nan), rho_E, D)
    with pytest.raises(ValueError, match="entropy_weight"):
        wasserstein_apprenticeship(mdp, rho_E, D, -1.0)
    with pytest.raises(ValueError, match="mdp: expected"):
        irl_psi("not an mdp", rho_E, D)
    with pytest.raises(ValueError, match="discriminator"):
        gail_objective(np.full((S, A), 1.5), rho_E, rho_E)
