"""Planning: policy evaluation, value iteration and soft (MaxEnt) planning vs independent routes."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize
from hypothesis import given, settings

import wail_ref as w
from tests.strategies import mdp_and_policy, mdps, random_stochastic, rngs

SETTINGS = settings(max_examples=30, deadline=None)


def lp_optimal_value(mdp: w.FiniteMDP) -> float:
    """Primal MDP LP: max <r, rho> over B (Syed et al. 2008); optimum / (1-g) = mu0 . V*."""
    S, A = mdp.n_states, mdp.n_actions
    E = np.kron(np.eye(S), np.ones((1, A))) - mdp.gamma * mdp.dense_P().reshape(S * A, S).T
    res = scipy.optimize.linprog(
        -mdp.reward.ravel(), A_eq=E, b_eq=(1 - mdp.gamma) * mdp.mu0, bounds=(0, None),
        method="highs",
    )
    assert res.status == 0
    return -res.fun / (1 - mdp.gamma)


def soft_objective(mdp, pi, alpha):
    """E[sum_t g^t (r - alpha log pi)] = <r, rho>/(1-g) + alpha H(pi), from occupancy/entropy."""
    return w.expected_return(mdp, pi) + alpha * w.causal_entropy(mdp, pi)


@SETTINGS
@given(mdps())
def test_value_iteration_matches_lp(mdp):
    res = w.value_iteration(mdp, tol=1e-11)
    assert float(mdp.mu0 @ res.v) == pytest.approx(lp_optimal_value(mdp), abs=1e-7)
    # greedy policy attains it
    assert w.expected_return(mdp, res.policy) == pytest.approx(float(mdp.mu0 @ res.v), abs=1e-8)


@SETTINGS
@given(mdps(), rngs)
def test_soft_policy_iteration_and_soft_value_iteration_agree(mdp, rng):
    alpha = float(rng.choice([0.05, 0.3, 2.0]))
    a = w.soft_value_iteration(mdp, None, alpha, method="policy_iteration", tol=1e-11)
    b = w.soft_value_iteration(mdp, None, alpha, method="value_iteration", tol=1e-11)
    np.testing.assert_allclose(a.v, b.v, atol=1e-8)
    np.testing.assert_allclose(a.policy, b.policy, atol=1e-7)
    # the soft value at mu0 is the achieved entropy-regularised objective
    assert float(mdp.mu0 @ a.v) == pytest.approx(soft_objective(mdp, a.policy, alpha), abs=1e-8)


@SETTINGS
@given(mdps(), rngs)
def test_soft_optimal_policy_beats_random_perturbations(mdp, rng):
    """pi* maximises E[sum g^t (r - alpha log pi)]: no random perturbation does better."""
    alpha = 0.5
    res = w.soft_value_iteration(mdp, None, alpha)
    best = soft_objective(mdp, res.policy, alpha)
    for scale in (1e-3, 1e-1, 1.0):
        noise = random_stochastic(rng, (mdp.n_states, mdp.n_actions))
        other = (1 - scale) * res.policy + scale * noise
        assert soft_objective(mdp, other, alpha) <= best + 1e-10


@SETTINGS
@given(mdps(), rngs)
def test_temperature_solves_the_papers_objective(mdp, rng):
    """alpha = lambda/(1-g) minimises the paper's -lambda H(pi) - <r, rho_pi> (no 1/(1-g))."""
    lam = float(rng.choice([0.01, 0.1, 1.0]))
    res = w.soft_value_iteration(mdp, None, w.temperature_for(lam, mdp.gamma))

    def paper(pi):
        return -lam * w.causal_entropy(mdp, pi) - float(
            np.sum(mdp.reward * w.occupancy_measure(mdp, pi))
        )

    best = paper(res.policy)
    for _ in range(5):
        other = 0.7 * res.policy + 0.3 * random_stochastic(rng, (mdp.n_states, mdp.n_actions))
        assert paper(other) >= best - 1e-10
    # a wrong temperature (lambda itself) is generally not optimal for the paper's objective
    wrong = w.soft_value_iteration(mdp, None, lam).policy
    assert paper(wrong) >= best - 1e-10


@SETTINGS
@given(mdp_and_policy())
def test_soft_policy_evaluation_identity(mp):
    mdp, pi = mp
    alpha = 0.3
    v, _ = w.soft_policy_evaluation(mdp, pi, mdp.reward, alpha)
    assert float(mdp.mu0 @ v) == pytest.approx(soft_objective(mdp, pi, alpha), abs=1e-9)
    v0, _ = w.policy_evaluation(mdp, pi)
    np.testing.assert_allclose(w.soft_policy_evaluation(mdp, pi, mdp.reward, 0.0)[0], v0, atol=1e-12)


def test_low_temperature_soft_policy_approaches_optimal_value():
    mdp = w.gridworld(4, 4, slip=0.1, gamma=0.9)
    opt = w.value_iteration(mdp)
    soft = w.soft_value_iteration(mdp, None, 1e-3)
    assert w.expected_return(mdp, soft.policy) == pytest.approx(float(mdp.mu0 @ opt.v), abs=1e-2)


def test_bad_planning_inputs():
    mdp = w.chain(3)
    with pytest.raises(ValueError, match="temperature: must be finite and > 0"):
        w.soft_value_iteration(mdp, None, 0.0)
    with pytest.raises(ValueError, match=r"reward: expected shape \(3, 2\)"):
        w.value_iteration(mdp, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="method: expected"):
        w.soft_value_iteration(mdp, None, 1.0, method="newton")
    bare = w.FiniteMDP(mdp.P, mdp.mu0, 0.9)
    with pytest.raises(ValueError, match="reward: not given and the MDP has no reward"):
        w.value_iteration(bare)
    with pytest.raises(ValueError, match="entropy_weight"):
        w.temperature_for(-1.0, 0.9)


def test_huge_rewards_converge_with_relative_tolerance():
    """|V| ~ 1e8: an absolute 1e-10 is below round-off; both routes must still stop and agree."""
    mdp = w.garnet(5, 3, 3, seed=1)
    r = mdp.reward * 1e7
    a = w.soft_value_iteration(mdp, r, 1.0, max_iterations=5000)
    b = w.soft_value_iteration(mdp, r, 1.0, method="value_iteration", max_iterations=5000)
    assert a.iterations < 100 and b.iterations < 5000
    np.testing.assert_allclose(a.v, b.v, rtol=1e-8)
