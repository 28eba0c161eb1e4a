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


@pytest.mark.parametrize("seed", range(3))
def test_mce_irl_matches_feature_expectations(seed):
    """Expert = a random full-support policy (its features lie inside the achievable set):
    at l2 = 0 the model's feature expectations, recomputed from the returned policy, match."""
    rng = np.random.default_rng(seed)
    mdp = _random_mdp(rng)
    rho_e = occupancy_measure(mdp, random_stochastic(rng, (4, 3)))
    phi = rng.normal(size=(12, 3))
    res = MCEIRL(features=phi, l2=0.0, entropy_weight=1.0, max_iter=500, gtol=1e-10).fit(mdp, rho_e)
    mu_model = phi.T @ occupancy_measure(mdp, res.policy).ravel()
    np.testing.assert_allclose(mu_model, phi.T @ rho_e.ravel(), atol=1e-5)
    # the returned policy is soft-optimal for the returned reward (independent planner route)
    ref = soft_value_iteration(mdp, res.reward, 1.0 / (1 - mdp.gamma), method="value_iteration")
    np.testing.assert_allclose(res.policy, ref.policy, atol=1e-6)
    np.testing.assert_allclose(res.reward.ravel(), phi @ res.info["theta"])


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
