"""Tabular GAIL: the discriminator's closed-form optimum, D -> 1/2 at GAIL's optimum, inputs."""

import numpy as np
import pytest
from scipy.special import expit

from tests.strategies import random_stochastic
from wail_ref import FiniteMDP, gridworld, occupancy_measure, sample_trajectories
from wail_ref.algorithms import GAIL, discriminator_objective
from wail_ref.algorithms._common import Adam


def _random_mdp(rng, S=4, A=2, gamma=0.8):
    P = rng.dirichlet(np.ones(S), size=(S, A))
    mu0 = 0.5 * rng.dirichlet(np.ones(S)) + 0.5 / S
    return FiniteMDP(
        P, mu0, gamma, state_features=rng.normal(size=(S, 2)), action_features=np.eye(A)
    )


def test_discriminator_gradient_matches_finite_differences():
    rng = np.random.default_rng(0)
    w = rng.normal(size=6)
    a, b = rng.dirichlet(np.ones(6)), rng.dirichlet(np.ones(6))
    _, g = discriminator_objective(w, a, b)
    h = 1e-6
    fd = [
        (discriminator_objective(w + h * e, a, b)[0] - discriminator_objective(w - h * e, a, b)[0])
        / (2 * h)
        for e in np.eye(6)
    ]
    np.testing.assert_allclose(g, fd, atol=1e-8)


def test_discriminator_ascent_reaches_closed_form():
    """Adam ascent on the tabular discriminator objective reaches D* = a / (a + b)."""
    rng = np.random.default_rng(1)
    a, b = rng.dirichlet(np.ones(8)), rng.dirichlet(np.ones(8))
    w, opt = np.zeros(8), Adam(8, 0.05)
    for _ in range(3000):
        w = w + opt.ascent_step(discriminator_objective(w, a, b)[1])
    np.testing.assert_allclose(expit(w), a / (a + b), atol=1e-4)


def test_exact_gail_discriminator_tends_to_one_half():
    """At GAIL's optimum (no entropy, expert full-support and in the policy class) the policy's
    occupancy equals the expert's and D = 1/2 on the support: the cost log D is constant."""
    rng = np.random.default_rng(2)
    mdp = _random_mdp(rng)
    pi_e = random_stochastic(rng, (4, 2))
    rho_e = occupancy_measure(mdp, pi_e)
    res = GAIL(
        mode="exact", n_iterations=400, entropy_weight=0.0, disc_lr=0.05, step_size=1.0, max_kl=0.01
    ).fit(mdp, rho_e)
    rho = occupancy_measure(mdp, res.policy)
    assert np.abs(rho - rho_e).sum() < 0.02
    np.testing.assert_allclose(res.info["discriminator"], 0.5, atol=0.02)
    # reward -log D is then ~ log 2 everywhere: uninformative
    np.testing.assert_allclose(res.info["reward_last"], np.log(2), atol=0.05)
    np.testing.assert_allclose(res.reward, np.log(2), atol=0.1)  # second-half average


def test_sampled_gail_counts_samples():
    mdp = gridworld(3, 3, start=(0, 0))
    demos = sample_trajectories(mdp, np.full((9, 4), 0.25), 2, 10, seed=0)
    res = GAIL(n_iterations=3, n_rollouts=4, horizon=7).fit(mdp, demos, seed=0)
    assert res.info["env_samples"] == 3 * 4 * 7
    np.testing.assert_allclose(res.policy.sum(axis=1), 1.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"disc_lr": 0.0}, "disc_lr"),
        ({"disc_steps": 0}, "disc_steps"),
        ({"mode": "model"}, "mode"),
        ({"entropy_weight": -0.1}, "entropy_weight"),
        ({"entropy_weight": 1.0, "step_size": 1.0}, "step_size"),
        ({"n_rollouts": 0}, "n_rollouts"),
        ({"horizon": 0}, "horizon"),
        ({"max_kl": 0.0}, "max_kl"),
    ],
)
def test_bad_hyperparameters(kwargs, match):
    mdp = gridworld(2, 2)
    demos = sample_trajectories(mdp, np.full((4, 4), 0.25), 1, 5, seed=0)
    with pytest.raises(ValueError, match=match):
        GAIL(n_iterations=2, **kwargs).fit(mdp, demos)


def test_bad_fit_arguments():
    mdp = gridworld(2, 2)
    with pytest.raises(ValueError, match="demonstrations"):
        GAIL(n_iterations=1).fit(mdp, [[1.0, 0.0]])
    with pytest.raises(ValueError, match="demonstrations"):
        GAIL(n_iterations=1).fit(mdp, np.full((4, 4), np.nan))
