"""Behavioural cloning: empirical action frequencies counted by a plain loop, the likelihood\nit maximises, the smoothing and unvisited-state convention, the occupancy limit."""

import math
from fractions import Fraction

import numpy as np
import pytest

from tests.strategies import random_stochastic
from wail_ref import (
    FiniteMDP,
    Trajectories,
    gridworld,
    occupancy_measure,
    sample_trajectories,
)
from wail_ref.algorithms import BC


def _actions_by_state(demos):
    """{state: [actions taken there, in order]} by a plain loop over the demonstrated pairs."""
    taken = {}
    for traj_s, traj_a in zip(demos.states.tolist(), demos.actions.tolist(), strict=True):
        for s, a in zip(traj_s[:-1], traj_a, strict=True):
            taken.setdefault(s, []).append(a)
    return taken


def _demos(seed):
    rng = np.random.default_rng(seed)
    mdp = gridworld(4, 4, slip=0.2)
    pi = random_stochastic(rng, (16, 4), sparsity=0.5)
    return mdp, sample_trajectories(mdp, pi, 3, 20, seed=seed)


@pytest.mark.parametrize("seed", range(5))
def test_bc_equals_empirical_action_frequencies(seed):
    """At every demonstrated state the policy is the exact fraction of the visits at which
    each action was taken (counted with list.count, as Fractions)."""
    mdp, demos = _demos(seed)
    res = BC().fit(mdp, demos)
    taken = _actions_by_state(demos)
    assert 0 < len(taken) < 16  # some states seen, some not (the convention test covers those)
    for s, acts in taken.items():
        freq = [float(Fraction(acts.count(a), len(acts))) for a in range(4)]
        np.testing.assert_allclose(res.policy[s], freq, rtol=1e-12, atol=1e-15, err_msg=f"{s}")
    assert res.info["unseen_states"] == 16 - len(taken)
    assert res.info["env_samples"] == 0 and res.reward is None


def _penalised_log_likelihood(policy, demos, kappa, states):
    """sum over demonstrated pairs of log pi(a|s) + kappa sum_{s in states, a} log pi(a|s)
    (the log-posterior under a Dirichlet(kappa + 1) prior), by a plain loop."""
    total = 0.0
    for traj_s, traj_a in zip(demos.states.tolist(), demos.actions.tolist(), strict=True):
        for s, a in zip(traj_s[:-1], traj_a, strict=True):
            total += math.log(policy[s, a]) if policy[s, a] > 0 else -math.inf
    if kappa > 0:
        for s in states:
            for a in range(policy.shape[1]):
                total += kappa * math.log(policy[s, a]) if policy[s, a] > 0 else -math.inf
    return total


@pytest.mark.parametrize("kappa", [0.0, 0.5, 2.0])
@pytest.mark.parametrize("seed", range(3))
def test_bc_maximises_the_likelihood(seed, kappa):
    """Maximum likelihood (kappa = 0) or maximum a posteriori (Dirichlet(kappa + 1) prior,
    which the additive smoothing is), checked by its definition: moving any state's action
    distribution towards a random one, (1 - eps) pi + eps q, lowers the objective."""
    mdp, demos = _demos(seed)
    pi = BC(smoothing=kappa).fit(mdp, demos).policy
    assert (pi >= 0).all()  # a policy: the maximisation is over the simplex of each state
    np.testing.assert_allclose(pi.sum(axis=1), 1.0, atol=1e-12)
    states = sorted(_actions_by_state(demos)) if kappa == 0 else range(16)
    best = _penalised_log_likelihood(pi, demos, kappa, states)
    rng = np.random.default_rng(100 + seed)
    for _ in range(20):
        s = int(rng.choice(list(states)))
        q = rng.dirichlet(np.ones(4))
        for eps in (1e-3, 0.1, 0.5):
            moved = pi.copy()
            moved[s] = (1 - eps) * pi[s] + eps * q
            assert _penalised_log_likelihood(moved, demos, kappa, states) < best


@pytest.mark.parametrize("kappa", [0.0, 0.5, 2.0])
def test_bc_smoothing_and_unvisited_state_convention(kappa):
    """The documented convention, counted by a plain loop: (n(s,a) + kappa) / (n(s) + kappa A)
    at visited states, uniform 1/A at states the demonstrations never visit."""
    mdp, demos = _demos(7)
    pi = BC(smoothing=kappa).fit(mdp, demos).policy
    taken = _actions_by_state(demos)
    k = Fraction(kappa)
    for s in range(16):
        acts = taken.get(s, [])
        if acts:
            want = [float((acts.count(a) + k) / (len(acts) + 4 * k)) for a in range(4)]
        else:
            want = [0.25] * 4
        np.testing.assert_allclose(pi[s], want, rtol=1e-12, err_msg=f"state {s}")
    assert len(taken) < 16


def test_bc_smoothing_by_hand():
    """Two visits of state 0 with action 1, kappa = 1, A = 4: (2 + 1) / (2 + 4) = 1/2."""
    mdp = gridworld(1, 2)
    demos = Trajectories(np.array([[0, 0, 1]]), np.array([[1, 1]]))
    pi = BC(smoothing=1.0).fit(mdp, demos).policy
    np.testing.assert_allclose(pi[0], [1 / 6, 1 / 2, 1 / 6, 1 / 6])
    np.testing.assert_allclose(pi[1], 0.25)


def test_bc_on_an_occupancy_is_its_policy():
    """Given an occupancy measure (the infinite-data limit), BC returns the policy that
    generated it (every state is visited: mu0 has full support)."""
    rng = np.random.default_rng(0)
    P = rng.dirichlet(np.ones(3), size=(3, 2))
    mdp = FiniteMDP(P, np.ones(3) / 3, 0.9)
    pi = random_stochastic(rng, (3, 2))
    rho = occupancy_measure(mdp, pi)
    np.testing.assert_allclose(BC().fit(mdp, rho).policy, pi, rtol=1e-12, atol=1e-15)


def test_bc_bad_inputs():
    mdp = gridworld(2, 2)
    demos = sample_trajectories(mdp, np.full((4, 4), 0.25), 1, 5, seed=0)
    with pytest.raises(ValueError, match="smoothing"):
        BC(smoothing=-1.0).fit(mdp, demos)
    with pytest.raises(ValueError, match="demonstrations"):
        BC().fit(mdp, "demos")
    with pytest.raises(ValueError, match="mdp"):
        BC().fit(None, demos)
