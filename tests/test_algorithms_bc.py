"""Behavioural cloning = empirical action frequencies (counted independently), smoothing."""

import numpy as np
import pytest

from tests.strategies import random_stochastic
from wail_ref import (
    FiniteMDP,
    gridworld,
    occupancy_measure,
    policy_from_occupancy,
    sample_trajectories,
)
from wail_ref.algorithms import BC


def _counts_by_loop(demos, S, A):
    c = np.zeros((S, A))
    for traj_s, traj_a in zip(demos.states, demos.actions, strict=True):
        for s, a in zip(traj_s[:-1], traj_a, strict=True):
            c[s, a] += 1
    return c


@pytest.mark.parametrize("seed", range(5))
def test_bc_equals_empirical_action_frequencies(seed):
    rng = np.random.default_rng(seed)
    mdp = gridworld(4, 4, slip=0.2)
    pi = random_stochastic(rng, (16, 4), sparsity=0.5)
    demos = sample_trajectories(mdp, pi, 3, 20, seed=seed)
    res = BC().fit(mdp, demos)
    c = _counts_by_loop(demos, 16, 4)
    seen = c.sum(axis=1) > 0
    np.testing.assert_allclose(res.policy[seen], c[seen] / c[seen].sum(axis=1, keepdims=True))
    np.testing.assert_allclose(res.policy[~seen], 0.25)  # documented: uniform where unseen
    assert res.info["unseen_states"] == int((~seen).sum())
    assert res.info["env_samples"] == 0 and res.reward is None


def test_bc_smoothing_by_hand():
    """Two visits of state 0 with action 1, kappa = 1, A = 4: (2 + 1) / (2 + 4) = 1/2."""
    mdp = gridworld(1, 2)
    from wail_ref import Trajectories

    demos = Trajectories(np.array([[0, 0, 1]]), np.array([[1, 1]]))
    pi = BC(smoothing=1.0).fit(mdp, demos).policy
    np.testing.assert_allclose(pi[0], [1 / 6, 1 / 2, 1 / 6, 1 / 6])
    np.testing.assert_allclose(pi[1], 0.25)


def test_bc_on_an_occupancy_is_its_policy():
    rng = np.random.default_rng(0)
    P = rng.dirichlet(np.ones(3), size=(3, 2))
    mdp = FiniteMDP(P, np.ones(3) / 3, 0.9)
    rho = occupancy_measure(mdp, random_stochastic(rng, (3, 2)))
    np.testing.assert_allclose(BC().fit(mdp, rho).policy, policy_from_occupancy(rho))


def test_bc_bad_inputs():
    mdp = gridworld(2, 2)
    demos = sample_trajectories(mdp, np.full((4, 4), 0.25), 1, 5, seed=0)
    with pytest.raises(ValueError, match="smoothing"):
        BC(smoothing=-1.0).fit(mdp, demos)
    with pytest.raises(ValueError, match="demonstrations"):
        BC().fit(mdp, "demos")
    with pytest.raises(ValueError, match="mdp"):
        BC().fit(None, demos)
