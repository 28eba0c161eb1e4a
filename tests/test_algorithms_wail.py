"""Tabular WAIL (Algorithm 1): exact mode vs an independent convex program, sampled mode on a
gridworld, the tabular natural-gradient step, and bad inputs."""

import warnings

import cvxpy as cp
import numpy as np
import pytest
import torch

from wail_ref import (
    FiniteMDP,
    causal_entropy,
    gridworld,
    occupancy_measure,
    sample_trajectories,
    soft_policy_evaluation,
    soft_value_iteration,
    value_iteration,
)
from wail_ref.algorithms import WAIL, mirror_policy_step, normalized_score
from wail_ref.costs import euclidean_cost
from wail_ref.regularized import maximize_ot_dual

torch.set_num_threads(1)
warnings.filterwarnings("ignore", message="Converting a tensor with requires_grad")


def _random_mdp(rng, S=3, A=2, gamma=0.8):
    P = rng.dirichlet(np.ones(S), size=(S, A))
    mu0 = 0.5 * rng.dirichlet(np.ones(S)) + 0.5 / S
    return FiniteMDP(
        P, mu0, gamma, state_features=rng.normal(size=(S, 2)), action_features=np.eye(A)
    )


def _convex_program(mdp, rho_e, cost, lam, eps):
    r"""min_rho -lam H(rho) + W_eps(rho, rho_E), W_eps in its primal (flow) form.

    The single-potential L2 dual max_r L(r) is, by Fenchel duality (-Omega = h^*, h(t) = eps t^2),
    min_{P >= 0, P1 - P^T 1 = rho - rho_E} <P, C> + eps sum_ij P_ij^2 / (rho_i b_j):
    jointly convex in (rho, P) (quad_over_lin), so the whole problem is one conic program.
    """
    S, A, g = mdp.n_states, mdp.n_actions, mdp.gamma
    n = S * A
    b = rho_e.ravel()
    rho = cp.Variable(n, nonneg=True)
    Pm = cp.Variable((n, n), nonneg=True)
    rho_s = cp.sum(rho.reshape((S, A), order="C"), axis=1)
    T = mdp.dense_P().reshape(n, S)
    cons = [
        rho_s == (1 - g) * mdp.mu0 + g * (T.T @ rho),
        cp.sum(Pm, axis=1) - cp.sum(Pm, axis=0) == rho - b,
    ]
    ent = cp.sum(cp.rel_entr(rho, cp.vec(cp.vstack([rho_s] * A).T, order="C")))
    quad = sum(cp.quad_over_lin(cp.multiply(Pm[i, :], 1 / np.sqrt(b)), rho[i]) for i in range(n))
    prob = cp.Problem(
        cp.Minimize(lam / (1 - g) * ent + cp.sum(cp.multiply(Pm, cost)) + eps * quad), cons
    )
    prob.solve(solver=cp.CLARABEL)
    return prob.value, rho.value.reshape(S, A)


def _objective(mdp, pi, rho_e, cost, lam, eps):
    rho = occupancy_measure(mdp, pi)
    w = maximize_ot_dual(rho.ravel(), rho_e.ravel(), cost, eps, "l2", "single").value
    return -lam * causal_entropy(mdp, pi) + w, rho


def test_convex_program_flow_form_matches_dual():
    """The flow form used below equals maximize_ot_dual's value at a fixed policy measure."""
    rng = np.random.default_rng(3)
    mdp = _random_mdp(rng)
    cost = euclidean_cost(mdp.sa_features())
    a = occupancy_measure(mdp, rng.dirichlet(np.ones(2), size=3)).ravel()
    b = rng.dirichlet(np.ones(6))
    Pm = cp.Variable((6, 6), nonneg=True)
    quad = sum(cp.quad_over_lin(cp.multiply(Pm[i, :], 1 / np.sqrt(b)), a[i]) for i in range(6))
    prob = cp.Problem(
        cp.Minimize(cp.sum(cp.multiply(Pm, cost)) + 0.1 * quad),
        [cp.sum(Pm, axis=1) - cp.sum(Pm, axis=0) == a - b],
    )
    prob.solve(solver=cp.CLARABEL)
    ref = maximize_ot_dual(a, b, cost, 0.1, "l2", "single").value
    assert prob.value == pytest.approx(ref, abs=1e-6)


@pytest.mark.parametrize(
    "seed", [0, pytest.param(1, marks=pytest.mark.slow), pytest.param(2, marks=pytest.mark.slow)]
)
def test_exact_wail_converges_to_convex_program(seed):
    """Exact-mode WAIL with the Danskin reward lands on argmin -lam H + W_eps (cvxpy), and the
    paper's potential reward lands near it (its fixed point omits the O(eps) penalty term)."""
    rng = np.random.default_rng(seed)
    mdp = _random_mdp(rng)
    cost = euclidean_cost(mdp.sa_features())
    rho_e = rng.dirichlet(np.ones(6)).reshape(3, 2)  # any measure (outside B: no kink at rho_E)
    lam, eps = 0.5, 0.1
    val, rho_star = _convex_program(mdp, rho_e, cost, lam, eps)
    f_unif, _ = _objective(mdp, np.full((3, 2), 0.5), rho_e, cost, lam, eps)
    common = dict(
        mode="exact",
        entropy_weight=lam,
        epsilon=eps,
        n_iterations=300,
        reward_steps=20,
        reward_lr=0.02,
        step_size=0.1,
        max_kl=None,
    )
    res = WAIL(policy_reward="dual_gradient", **common).fit(mdp, rho_e)
    f, rho = _objective(mdp, res.policy, rho_e, cost, lam, eps)
    assert f >= val - 1e-6  # nobody beats the optimum
    assert f - val < 5e-3 * max(1.0, f_unif - val)
    assert np.abs(rho - rho_star).sum() < 2e-2
    res_p = WAIL(policy_reward="potential", **common).fit(mdp, rho_e)
    f_p, _ = _objective(mdp, res_p.policy, rho_e, cost, lam, eps)
    assert val - 1e-6 <= f_p < val + 2e-2


def test_sampled_wail_gridworld_one_demo():
    """Sampled WAIL on a 5x5 gridworld: score >= 0.9 from one 50-step demonstration within a
    budget of 60 iterations x 10 rollouts x 50 steps = 30k environment samples."""
    mdp = gridworld(5, 5, start=(0, 0))
    expert = value_iteration(mdp).policy
    demos = sample_trajectories(mdp, expert, 1, 50, seed=0)
    res = WAIL(mode="sampled", n_iterations=60, n_rollouts=10, horizon=50).fit(mdp, demos, seed=0)
    assert res.info["env_samples"] == 60 * 10 * 50
    assert normalized_score(mdp, res.policy, expert) >= 0.9
    assert res.reward.shape == (mdp.n_states, mdp.n_actions)


def test_mirror_step_full_step_is_soft_policy_iteration():
    """With step_size * temperature = 1 the step is pi <- softmax(Q/alpha); iterating it with
    exact soft Q reaches soft_value_iteration's policy."""
    rng = np.random.default_rng(0)
    mdp = _random_mdp(rng, S=4, A=3, gamma=0.9)
    r = rng.normal(size=(4, 3))
    alpha = 0.5
    pi = np.full((4, 3), 1 / 3)
    for _ in range(200):
        _, q = soft_policy_evaluation(mdp, pi, r, alpha)
        pi, _ = mirror_policy_step(pi, q, alpha, 1 / alpha)
    ref = soft_value_iteration(mdp, r, alpha, method="value_iteration").policy
    np.testing.assert_allclose(pi, ref, atol=1e-7)


def test_mirror_step_respects_kl_radius():
    rng = np.random.default_rng(1)
    pi = rng.dirichlet(np.ones(4), size=5)
    q = 10 * rng.normal(size=(5, 4))
    w = np.full(5, 0.2)
    new, eta = mirror_policy_step(pi, q, 0.0, 10.0, state_weights=w, max_kl=0.01)
    kl = float(w @ (pi * np.log(pi / new)).sum(axis=1))
    assert eta < 10.0 and kl == pytest.approx(0.01, rel=1e-3)
    np.testing.assert_allclose(new.sum(axis=1), 1.0)


def test_mirror_step_is_the_proximal_argmax():
    """The closed form maximises <pi, Q_u> - KL(pi || pi_old)/eta state by state (checked
    against random perturbations on the simplex)."""
    rng = np.random.default_rng(2)
    pi = rng.dirichlet(np.ones(3), size=2)
    q = rng.normal(size=(2, 3))
    alpha, eta = 0.3, 1.5
    new, _ = mirror_policy_step(pi, q, alpha, eta)
    qu = q - alpha * np.log(pi)

    def score(p):
        return (p * qu).sum(axis=1) - (p * np.log(p / pi)).sum(axis=1) / eta

    for _ in range(200):
        p = np.abs(new + 0.05 * rng.normal(size=new.shape))
        p /= p.sum(axis=1, keepdims=True)
        assert np.all(score(new) >= score(p) - 1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"epsilon": 0.0}, "epsilon"),
        ({"epsilon": float("nan")}, "epsilon"),
        ({"regularization": "kl"}, "regularization"),
        ({"mode": "fast"}, "mode"),
        ({"n_iterations": 0}, "n_iterations"),
        ({"entropy_weight": -1.0}, "entropy_weight"),
        ({"entropy_weight": 0.5, "step_size": 10.0}, "step_size"),
        ({"max_kl": -0.1}, "max_kl"),
        ({"reward_steps": 0}, "reward_steps"),
        ({"policy_reward": "value"}, "policy_reward"),
        ({"reward_solver": "sgd"}, "reward_solver"),
        ({"expert_batch_size": 0}, "expert_batch_size"),
    ],
)
def test_bad_hyperparameters(kwargs, match):
    mdp = gridworld(2, 2)
    demos = sample_trajectories(mdp, np.full((4, 4), 0.25), 1, 5, seed=0)
    with pytest.raises(ValueError, match=match):
        WAIL(n_iterations=kwargs.pop("n_iterations", 2), **kwargs).fit(mdp, demos)


def test_bad_fit_arguments():
    mdp = gridworld(2, 2)
    demos = sample_trajectories(mdp, np.full((4, 4), 0.25), 1, 5, seed=0)
    w = WAIL(n_iterations=1)
    with pytest.raises(ValueError, match="mdp"):
        w.fit("grid", demos)
    with pytest.raises(ValueError, match="demonstrations"):
        w.fit(mdp, np.ones((4, 4)))  # does not sum to 1
    with pytest.raises(ValueError, match="demonstrations"):
        w.fit(mdp, np.full((3, 4), 1 / 12))  # wrong shape
    with pytest.raises(ValueError, match="demonstrations"):
        w.fit(gridworld(1, 2), demos)  # state indices out of range
    with pytest.raises(ValueError, match="seed"):
        w.fit(mdp, demos, seed=1.5)
