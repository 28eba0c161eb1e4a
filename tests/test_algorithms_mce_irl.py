"""MCE-IRL (discounted, linear features): feature matching, soft optimality, inputs."""

import numpy as np
import pytest

from tests.strategies import random_stochastic
from wail_ref import FiniteMDP, gridworld, occupancy_measure, soft_value_iteration
from wail_ref.algorithms import MCEIRL


def _random_mdp(rng, S=4, A=3, gamma=0.85):
    P = rng.dirichlet(np.ones(S), size=(S, A))
    mu0 = 0.5 * rng.dirichlet(np.ones(S)) + 0.5 / S
    return FiniteMDP(
        P, mu0, gamma, state_features=rng.normal(size=(S, 2)), action_features=np.eye(A)
    )


def _feature_expectations_dense(mdp, policy, phi):
    """mu_pi = Phi^T rho_pi with d_pi = (1 - gamma) (I - gamma P_pi^T)^{-1} mu0 by a dense
    numpy solve (independent of wail_ref.occupancy, which the learner's gradient uses)."""
    P = np.asarray(mdp.P)
    p_pi = np.einsum("sa,sat->st", policy, P)
    d = (1 - mdp.gamma) * np.linalg.solve(np.eye(P.shape[0]) - mdp.gamma * p_pi.T, mdp.mu0)
    return phi.T @ (d[:, None] * policy).ravel()


def _soft_values_dense(mdp, r, alpha):
    """V = alpha log sum_a exp((r + gamma P V) / alpha) by fixed-point sweeps from 0: a
    gamma-contraction, so after k sweeps the error is at most gamma^k |V| (< 1e-18 here)."""
    P = np.asarray(mdp.P)
    v = np.zeros(P.shape[0])
    for _ in range(int(np.ceil(np.log(1e-20) / np.log(mdp.gamma)))):
        z = (r + mdp.gamma * P @ v) / alpha
        m = z.max(axis=1)
        v = alpha * (m + np.log(np.exp(z - m[:, None]).sum(axis=1)))
    return v


# L-BFGS-B stops on max|grad g| <= gtol or when g's relative decrease falls below scipy's
# default ftol = 2.2e-9; with gtol = 1e-10 the second stops it (measured: feature gaps
# 7e-8 .. 2e-6 at the returned theta). A gradient of size e costs about e^2 / (2 L) of
# objective (L the curvature, O(1) here), so ftol allows e ~ sqrt(2 L ftol |g|) ~ 1e-4 at
# worst; 1e-5 is the tolerance, 5x the largest gap measured.
FEATURE_TOL = 1e-5


@pytest.mark.parametrize("l2", [0.0, 0.1])
@pytest.mark.parametrize("seed", range(3))
def test_mce_irl_matches_feature_expectations(seed, l2):
    """Expert = a random full-support policy (its features lie inside the achievable set).
    At the returned reward, by routes independent of the learner's own gradient:
    the reward is linear in the features; the model's feature expectations, from the returned
    policy by a dense linear solve, satisfy the stationarity mu_E - mu_pi - l2 theta = 0;
    theta is a stationary point of the dual g(theta) = theta.mu_E - (1-gamma) mu0.V_soft -
    l2/2 |theta|^2 by central finite differences of g (soft values by a test-local fixed
    point); and the returned policy is soft-optimal for the returned reward."""
    rng = np.random.default_rng(seed)
    mdp = _random_mdp(rng)
    rho_e = occupancy_measure(mdp, random_stochastic(rng, (4, 3)))
    phi = rng.normal(size=(12, 3))
    lam = 1.0
    res = MCEIRL(features=phi, l2=l2, entropy_weight=lam, max_iter=500, gtol=1e-10).fit(
        mdp, rho_e
    )
    # the reward is theta^T phi for some theta: least squares recovers it with zero residual
    theta, *_ = np.linalg.lstsq(phi, res.reward.ravel(), rcond=None)
    np.testing.assert_allclose(phi @ theta, res.reward.ravel(), atol=1e-12)
    np.testing.assert_allclose(theta, res.info["theta"], atol=1e-10)
    mu_e = phi.T @ rho_e.ravel()
    mu_model = _feature_expectations_dense(mdp, res.policy, phi)
    np.testing.assert_allclose(mu_e - mu_model - l2 * theta, 0.0, atol=FEATURE_TOL)
    # the learner's reported gap (its stopping diagnostic) is the true one
    assert res.info["feature_gap"] == pytest.approx(np.abs(mu_e - mu_model).max(), abs=1e-10)
    alpha = lam / (1 - mdp.gamma)

    def g(t):
        v = _soft_values_dense(mdp, (phi @ t).reshape(4, 3), alpha)
        return t @ mu_e - (1 - mdp.gamma) * mdp.mu0 @ v - 0.5 * l2 * t @ t

    h = 1e-5  # central differences: truncation ~h^2, rounding ~1e-16 |g| / h, both < 1e-9
    grad_fd = np.array([(g(theta + h * e) - g(theta - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(grad_fd, 0.0, atol=FEATURE_TOL)
    # the returned policy is soft-optimal for the returned reward (independent planner route)
    ref = soft_value_iteration(mdp, res.reward, alpha, method="value_iteration")
    np.testing.assert_allclose(res.policy, ref.policy, atol=1e-6)


def test_one_hot_mce_irl_recovers_a_soft_optimal_expert():
    """With one-hot features, matching features = matching occupancy: a soft-optimal expert at
    the same temperature is recovered exactly (the max-causal-entropy identifiability)."""
    rng = np.random.default_rng(5)
    mdp = _random_mdp(rng)
    alpha = 0.5 / (1 - mdp.gamma)
    pi_e = soft_value_iteration(mdp, rng.normal(size=(4, 3)), alpha).policy
    rho_e = occupancy_measure(mdp, pi_e)
    res = MCEIRL(features="one_hot", l2=0.0, entropy_weight=0.5, max_iter=1000, gtol=1e-11).fit(
        mdp, rho_e
    )
    np.testing.assert_allclose(occupancy_measure(mdp, res.policy), rho_e, atol=1e-5)
    np.testing.assert_allclose(res.policy, pi_e, atol=1e-4)


def test_mce_irl_bad_inputs():
    mdp = gridworld(2, 2)
    rho = np.full((4, 4), 1 / 16)
    with pytest.raises(ValueError, match="features"):
        MCEIRL(features=np.ones((3, 2))).fit(mdp, rho)
    with pytest.raises(ValueError, match="features"):
        MCEIRL(features="tabular").fit(mdp, rho)
    with pytest.raises(ValueError, match="entropy_weight"):
        MCEIRL(entropy_weight=0.0).fit(mdp, rho)
    with pytest.raises(ValueError, match="l2"):
        MCEIRL(l2=-1.0).fit(mdp, rho)
    with pytest.raises(ValueError, match="max_iter"):
        MCEIRL(max_iter=0).fit(mdp, rho)


def test_mce_irl_gtol_binds_once_ftol_is_lowered():
    """L-BFGS-B stops at whichever of ftol / gtol binds first; the default ftol usually does, so a
    user asking for a tight gtol must lower ftol too, and ``info["stop"]`` says which stopped it."""
    rng = np.random.default_rng(5)
    mdp = _random_mdp(rng)
    pi_e = soft_value_iteration(mdp, rng.normal(size=(4, 3)), 0.5 / (1 - mdp.gamma)).policy
    rho_e = occupancy_measure(mdp, pi_e)
    kw = dict(features="one_hot", l2=0.0, entropy_weight=0.5, max_iter=2000)
    loose = MCEIRL(**kw, gtol=1e-8).fit(mdp, rho_e)
    tight = MCEIRL(**kw, gtol=1e-8, ftol=1e-30).fit(mdp, rho_e)
    assert "REDUCTION" in loose.info["stop"].upper()  # scipy's ftol test stopped it
    assert "PROJECTED GRADIENT" in tight.info["stop"].upper()  # now gtol does
    # the gradient of the dual is the feature gap: a gtol stop bounds it, an ftol stop need not
    assert np.abs(tight.info["feature_gap"]).max() <= 1e-8
    assert np.abs(loose.info["feature_gap"]).max() > 1e-8
    with pytest.raises(ValueError, match="ftol"):
        MCEIRL(ftol=0.0).fit(mdp, rho_e)
