"""Theorem 4.1: tabular Algorithm 1 with exact occupancy measures, and its proof's steps.

Findings these tests pin down (see docs/propositions.md, "Theorem 4.1"):

* every inequality of the proof that can be checked holds once the occupancy-perturbation
  factor 1/(1-gamma) is inserted; the paper's literal bound |L_k - L_{k+1}| <= M sqrt(2 delta_k)
  is false (a two-state counterexample);
* under the theorem's own hypothesis sum_k sqrt(delta_k) < inf the iterates stay in an l1-ball
  of radius sum_k sqrt(2 delta_k)/(1-gamma) around the start, so the limit is *not* the optimum
  when the start is farther away: the policy freezes (certified, not just observed);
* with a divergent schedule (harmonic) the iterates approach the optimum up to the bias of
  the regularised dual;
* the weaker reading ("pi_K is the soft best response to the returned r_K") fails too for
  the summable schedules and holds for the harmonic one.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings

from tests.strategies import mdps, random_stochastic, rngs
from wail_ref import (
    FiniteMDP,
    occupancy_measure,
    soft_policy_evaluation,
    soft_value_iteration,
    temperature_for,
)
from wail_ref.apprenticeship import wasserstein_apprenticeship
from wail_ref.convergence import (
    _DenseMDP,
    _softmax,
    _state_kl,
    kl_schedule,
    proof_checks,
    regularized_apprenticeship,
    regularized_dual,
    schedule_ball_radius,
    trpo_step,
    wail_tabular,
)
from wail_ref.costs import euclidean_cost
from wail_ref.regularized import maximize_ot_dual, ot_dual_objective

SETTINGS = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
ROUNDOFF = 1e-7  # slack allowed in the proof inequalities (sqrt of ~1e-16 KLs, LU round-off)


def _problem(seed: int = 1, S: int = 4, A: int = 3, gamma: float = 0.9, lam: float = 0.05):
    rng = np.random.default_rng(seed)
    mdp = FiniteMDP(
        random_stochastic(rng, (S, A, S)), 0.5 * rng.dirichlet(np.ones(S)) + 0.5 / S, gamma,
        state_features=rng.normal(size=(S, 2)), action_features=np.eye(A),
    )
    D = euclidean_cost(mdp.sa_features())
    pi_E = np.eye(A)[rng.integers(0, A, size=S)] * 0.9 + 0.1 / A
    rho_E = occupancy_measure(mdp, pi_E)
    ref = wasserstein_apprenticeship(mdp, rho_E, D, lam)
    return mdp, D, rho_E, lam, ref


@pytest.fixture(scope="module")
def problem():
    return _problem()


# --------------------------------------------------------------------------------------------
# building blocks
# --------------------------------------------------------------------------------------------


@SETTINGS
@given(mdp=mdps(min_states=2, max_states=5, min_actions=2, max_actions=3), rng=rngs)
def test_regularized_dual_matches_shared_objective_and_autograd(mdp, rng):
    """L_r(rho) and its reward gradient equal wail_ref.regularized.ot_dual_objective and torch
    autograd; L = <rho, h> with h = dL/drho."""
    S, A = mdp.n_states, mdp.n_actions
    D = euclidean_cost(mdp.sa_features())
    p = occupancy_measure(mdp, random_stochastic(rng, (S, A))).ravel()
    q = occupancy_measure(mdp, random_stochastic(rng, (S, A), 0.5)).ravel()
    r = rng.normal(size=S * A)
    for reg, eps in (("l2", 0.05), ("entropic", 0.5)):
        value, grad, h, M = regularized_dual(r, p, q, D, eps, reg)
        rt = torch.tensor(r, requires_grad=True)
        obj = ot_dual_objective(rt, rt, torch.tensor(D), eps, reg, torch.tensor(p), torch.tensor(q))
        obj.backward()
        assert value == pytest.approx(float(obj.detach()), abs=1e-10)
        np.testing.assert_allclose(grad, rt.grad.numpy(), atol=1e-10)
        assert p @ h == pytest.approx(value, abs=1e-12)
        assert M >= np.abs(h).max() - 1e-12


def test_regularized_transshipment_primal_equals_the_single_potential_dual(problem):
    """max_r L_r(rho) (L-BFGS on the dual, wail_ref.regularized) = the penalised transshipment
    primal (cvxpy); the regularised optimum of min_rho -lambda H + max_r L_r tends to the exact
    optimum of Eq. (claim) as epsilon -> 0."""
    mdp, D, rho_E, lam, ref = problem
    rng = np.random.default_rng(3)
    rho = occupancy_measure(mdp, random_stochastic(rng, (mdp.n_states, mdp.n_actions)))
    for eps in (0.05, 0.01):
        primal, _ = regularized_apprenticeship(mdp, rho_E, D, lam, eps, rho=rho)
        dual = maximize_ot_dual(rho, rho_E, D, eps, "l2", "single").value
        assert primal == pytest.approx(dual, abs=1e-7)
    dists = [
        np.abs(regularized_apprenticeship(mdp, rho_E, D, lam, eps)[1] - ref.occupancy).sum()
        for eps in (0.05, 0.01, 0.002)
    ]
    assert dists[0] > dists[1] > dists[2] and dists[2] < 0.01


def test_dense_helpers_match_the_library():
    mdp, _, _, lam, _ = _problem(seed=2)
    rng = np.random.default_rng(0)
    pi = random_stochastic(rng, (mdp.n_states, mdp.n_actions))
    r = rng.normal(size=pi.shape)
    dense = _DenseMDP(mdp)
    alpha = temperature_for(lam, mdp.gamma)
    np.testing.assert_allclose(
        dense.state_occupancy(pi)[:, None] * pi, occupancy_measure(mdp, pi), atol=1e-12
    )
    v, q = dense.soft_evaluation(pi, r, alpha)
    v_ref, q_ref = soft_policy_evaluation(mdp, pi, r, alpha)
    np.testing.assert_allclose(v, v_ref, atol=1e-10)
    np.testing.assert_allclose(q, q_ref, atol=1e-10)


def test_trpo_step_respects_kl_improves_and_saturates_the_quadratic_model(problem):
    """Exact mean KL <= delta, the soft objective increases, and KL/delta -> 1 as delta -> 0
    (the step solves the quadratic trust-region model)."""
    mdp, _, _, lam, _ = problem
    rng = np.random.default_rng(4)
    theta = rng.normal(size=(mdp.n_states, mdp.n_actions))
    r = rng.normal(size=theta.shape)
    dense = _DenseMDP(mdp)
    alpha = temperature_for(lam, mdp.gamma)
    pi = _softmax(theta)
    j0 = dense.soft_objective(pi, r, alpha)
    for delta in (1e-2, 1e-4, 1e-6):
        th, frac = trpo_step(mdp, theta, r, lam, delta)
        new = _softmax(th)
        kl = float(dense.state_occupancy(pi) @ _state_kl(pi, new))
        assert kl <= delta
        assert dense.soft_objective(new, r, alpha) > j0
        assert frac > 0
        # the un-backtracked step (softmax ignores the per-state shift trpo_step applies)
        full = _softmax(theta + (th - theta) / frac)
        kl_full = float(dense.state_occupancy(pi) @ _state_kl(pi, full))
        if delta <= 1e-4:
            assert kl_full / delta == pytest.approx(1.0, abs=0.03)


def test_schedules_and_ball_radius():
    closed_form = np.sqrt(2e-2) / 0.1 * np.pi**2 / 6  # sum_k 1/k^2 = pi^2/6
    assert schedule_ball_radius("power", 1e-2, 0.9) == pytest.approx(closed_form, rel=1e-12)
    head = np.sum(np.sqrt(2 * kl_schedule("power", 50, 1e-2))) / 0.1
    assert schedule_ball_radius("power", 1e-2, 0.9, start=50) == pytest.approx(
        closed_form - head, rel=1e-9
    )
    geo = kl_schedule("geometric", 200, 1e-2, ratio=0.5)
    assert schedule_ball_radius("geometric", 1e-2, 0.9) == pytest.approx(
        np.sum(np.sqrt(2 * geo)) / 0.1, rel=1e-9
    )
    assert schedule_ball_radius("harmonic", 1e-2, 0.9) == np.inf
    assert schedule_ball_radius("power", 1e-2, 0.9, power=2.0) == np.inf
    with pytest.raises(ValueError, match="kind"):
        kl_schedule("cosine", 10, 1e-2)


# --------------------------------------------------------------------------------------------
# the proof's inequalities along real runs
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind, delta0", [("harmonic", 1e-2), ("power", 1e-2)])
def test_proof_inequalities_hold_along_algorithm_1(problem, kind, delta0):
    """Pinsker + Jensen, the occupancy perturbation bound, |dL_w| <= M ||d rho||_1, the
    corrected step bound M sqrt(2 delta)/(1-gamma) and both Cauchy tails, for a fixed w."""
    mdp, D, rho_E, lam, ref = problem
    res = wail_tabular(
        mdp, rho_E, D, lam, kl_schedule(kind, 300, delta0),
        optimum=ref.occupancy, optimal_objective=ref.objective,
    )
    for w in (None, ref.reward):
        pc = proof_checks(res, rho_E, D, reward=w)
        for name in (
            "kl_slack", "pinsker_slack", "occupancy_slack", "dual_step_slack",
            "corrected_bound_slack", "cauchy_slack", "occupancy_cauchy_slack",
        ):
            assert getattr(pc, name).min() >= -ROUNDOFF, name
    # the trace is consistent with the library: final occupancy and exact W
    np.testing.assert_allclose(res.occupancies[-1].reshape(res.policy.shape),
                               occupancy_measure(mdp, res.policy), atol=1e-12)
    assert np.all(res.objective >= ref.objective - 1e-7)  # the optimum is a lower bound


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mdp=mdps(min_states=2, max_states=5, min_actions=2, max_actions=3), rng=rngs)
def test_proof_inequalities_and_ball_confinement_on_random_mdps(mdp, rng):
    """On random MDPs and experts: the checkable proof inequalities hold along 100 steps of a
    summable schedule, every iterate stays in the ball of radius R around rho_0, and when
    ||rho_0 - rho*||_1 > R the limit is provably not the optimum (||rho_K - rho*|| >= gap - R)."""
    S, A = mdp.n_states, mdp.n_actions
    D = euclidean_cost(mdp.sa_features())
    rho_E = occupancy_measure(mdp, random_stochastic(rng, (S, A), 0.5))
    lam = 0.05
    ref = wasserstein_apprenticeship(mdp, rho_E, D, lam)
    res = wail_tabular(
        mdp, rho_E, D, lam, kl_schedule("power", 100, 1e-4, power=4.0),
        optimum=ref.occupancy, optimal_objective=ref.objective,
    )
    pc = proof_checks(res, rho_E, D)
    for name in ("kl_slack", "pinsker_slack", "occupancy_slack", "dual_step_slack",
                 "corrected_bound_slack", "cauchy_slack", "occupancy_cauchy_slack"):
        assert getattr(pc, name).min() >= -ROUNDOFF, name
    radius = schedule_ball_radius("power", 1e-4, mdp.gamma, power=4.0)
    assert np.abs(res.occupancies - res.occupancies[0]).sum(axis=1).max() <= radius + 1e-12
    start_gap = res.distance_to_optimum[0]
    assert res.distance_to_optimum[-1] >= start_gap - radius - 1e-12


def test_paper_step_bound_is_false_without_the_horizon_factor():
    """Two states; state 1 absorbing, action 1 at state 0 moves there. Raising pi(1|0) from
    0.001 to 0.01 has mean KL 6e-3, yet moves ~0.4 of the occupancy mass from state 0 to 1
    (gamma = 0.99): |dL_w| = 0.40 > M sqrt(2 delta) = 0.11, while the corrected bound
    M sqrt(2 delta)/(1-gamma) = 11 holds. A tabular TRPO step of that size does the same."""
    S, A, gamma = 2, 2, 0.99
    P = np.zeros((S, A, S))
    P[0, 0, 0] = P[0, 1, 1] = 1.0
    P[1, :, 1] = 1.0
    mdp = FiniteMDP(P, np.array([0.99, 0.01]), gamma,
                    state_features=np.array([[0.0], [1.0]]), action_features=0.01 * np.eye(A))
    D = euclidean_cost(mdp.sa_features())
    rho_E = occupancy_measure(mdp, np.array([[0.0, 1.0], [0.5, 0.5]]))
    w = -D[:, 2]  # r(x) = -d(x, (1, a0)): 1-Lipschitz, high at the expert's state

    def pol(p):
        return np.array([[1 - p, p], [0.5, 0.5]])

    def step(pi0, pi1):
        r0, r1 = occupancy_measure(mdp, pi0), occupancy_measure(mdp, pi1)
        delta = float(r0.sum(axis=1) @ _state_kl(pi0, pi1))
        L0, _, _, M = regularized_dual(w, r0, rho_E, D, 0.01)
        L1 = regularized_dual(w, r1, rho_E, D, 0.01)[0]
        return abs(L1 - L0), M, delta, np.abs(r1 - r0).sum()

    dL, M, delta, drho = step(pol(0.001), pol(0.01))
    assert delta == pytest.approx(6.07e-3, rel=0.01)
    assert dL > 3 * M * np.sqrt(2 * delta)  # the paper's inequality fails by a factor > 3
    assert dL <= M * drho <= M * np.sqrt(2 * delta) / (1 - gamma)
    assert drho > 5 * np.sqrt(2 * delta)
    theta, frac = trpo_step(mdp, np.log(pol(0.001)), w.reshape(S, A), 0.01, delta)
    assert frac > 0
    dL_t, M_t, delta_t, _ = step(pol(0.001), _softmax(theta))
    assert delta_t <= delta and dL_t > M_t * np.sqrt(2 * delta)


# --------------------------------------------------------------------------------------------
# does the limit equal the optimum?
# --------------------------------------------------------------------------------------------


#: The Algorithm 1 runs the tests below share (one run each, ~15-25 s on one core):
#: (schedule kind, delta0, schedule keywords, iterations).
RUNS = {
    "power-1e-4": ("power", 1e-4, {"power": 4.0}, 400),  # summable sqrt(delta_k)
    "power-1e-2": ("power", 1e-2, {"power": 4.0}, 400),  # summable sqrt(delta_k)
    "harmonic": ("harmonic", 1e-2, {}, 600),  # divergent sum
}


@pytest.fixture(scope="module")
def algorithm1_runs(problem):
    mdp, D, rho_E, lam, ref = problem
    return {
        name: wail_tabular(
            mdp, rho_E, D, lam, kl_schedule(kind, K, delta0, **kw),
            optimum=ref.occupancy, optimal_objective=ref.objective,
        )
        for name, (kind, delta0, kw, K) in RUNS.items()
    }


def test_summable_schedule_freezes_the_policy_far_from_the_optimum(problem, algorithm1_runs):
    """Theorem 4.1's hypothesis sum sqrt(delta_k) < inf holds for delta_k = delta0/(k+1)^4, but
    every iterate (and the limit) lies within R = sum_k sqrt(2 delta_k)/(1-gamma) of rho_0 in l1.
    (a) delta0 = 1e-4: ||rho_0 - rho*||_1 = 0.99 > R = 0.23, so the limit cannot be the optimum,
    whatever the rewards do. (b) delta0 = 1e-2 (R = 2.3, vacuous a priori): the run certifies
    the limit's gap, ||rho_inf - rho*|| >= ||rho_K - rho*|| - tail_K > 0.5."""
    mdp, D, rho_E, _, ref = problem
    rho0 = occupancy_measure(mdp, np.full(ref.policy.shape, 1.0 / mdp.n_actions))
    start_gap = np.abs(rho0 - ref.occupancy).sum()
    for name in ("power-1e-4", "power-1e-2"):
        _, delta0, _, K = RUNS[name]
        res = algorithm1_runs[name]
        radius = schedule_ball_radius("power", delta0, mdp.gamma, power=4.0)
        if delta0 == 1e-4:
            assert start_gap > radius + 0.5  # (a): the conclusion is impossible
        assert np.abs(res.occupancies - res.occupancies[0]).sum(axis=1).max() <= radius
        tail = schedule_ball_radius("power", delta0, mdp.gamma, start=K, power=4.0)
        assert res.distance_to_optimum[-1] - tail > 0.5  # (b): certified gap of the limit
        assert res.objective[-1] - ref.objective > 0.1  # far from the optimal value
        pc = proof_checks(res, rho_E, D)
        assert pc.cauchy_slack.min() >= -ROUNDOFF  # ... while L_w(theta_k) is Cauchy, as claimed


def test_divergent_schedule_approaches_the_optimum(problem, algorithm1_runs):
    """delta_k = 1e-2/(k+1) violates the hypothesis (sum sqrt(delta_k) = inf) and is the one
    that converges: the distance to rho* falls from ~1 to the regularisation bias (< 0.1)."""
    ref = problem[-1]
    res = algorithm1_runs["harmonic"]
    assert res.distance_to_optimum[0] > 0.9
    assert res.distance_to_optimum[-1] < 0.1
    assert res.objective[-1] - ref.objective < 5e-3


#: ||rho(soft best response to r_K) - rho_K||_1 that counts as "pi_K is the soft best response
#: to r_K": 3 % of the harmonic run's own distance to the exact optimum (0.036, the epsilon
#: bias) and 200x the 4.5e-6 measured for it, so that the statement survives round-off in a
#: 600-step trajectory; the summable runs measure 0.98-1.02, ~1000x beyond it.
BEST_RESPONSE_TOL = 1e-3


def test_summable_schedules_do_not_even_give_a_soft_best_response(problem, algorithm1_runs):
    """The weaker reading of Theorem 4.1: "Algorithm 1 returns r* and its optimal policy" read as
    "pi_K is (soft-)optimal for the returned r_K", whatever r_K is. Independent route: soft
    policy iteration on r_K at alpha = lambda/(1-gamma) (``soft_value_iteration``, the same
    temperature as the TRPO step), its occupancy by the Bellman flow, compared with rho_K.
    Summable schedules (the theorem's hypothesis): ~1 of the occupancy mass is misplaced, as
    much as against rho* (the policy froze while the reward kept learning); the harmonic
    (divergent) schedule: within BEST_RESPONSE_TOL. So the refutation covers both readings."""
    mdp, _, _, lam, _ = problem
    alpha = temperature_for(lam, mdp.gamma)
    gaps = {}
    for name, res in algorithm1_runs.items():
        best = soft_value_iteration(mdp, res.reward, alpha).policy
        rho_best = occupancy_measure(mdp, best)
        gaps[name] = float(np.abs(rho_best - res.occupancies[-1].reshape(best.shape)).sum())
    assert gaps["power-1e-4"] > 0.5, gaps
    assert gaps["power-1e-2"] > 0.5, gaps
    assert gaps["harmonic"] < BEST_RESPONSE_TOL, gaps
    # the policy step itself is a best-response step: at k = 0 (r_0 = 0, pi_0 uniform) the
    # uniform policy is the soft best response to the zero reward
    res = algorithm1_runs["power-1e-4"]
    rho_best0 = occupancy_measure(mdp, soft_value_iteration(mdp, np.zeros_like(best), alpha).policy)
    assert np.abs(rho_best0.ravel() - res.occupancies[0]).sum() < 1e-12


def test_wail_tabular_validates_arguments(problem):
    mdp, D, rho_E, lam, ref = problem
    with pytest.raises(ValueError, match="deltas"):
        wail_tabular(mdp, rho_E, D, lam, [-1.0], optimum=ref.occupancy, optimal_objective=0.0)
    with pytest.raises(ValueError, match="init_policy"):
        wail_tabular(mdp, rho_E, D, lam, [1e-2], init_policy=np.eye(mdp.n_states, mdp.n_actions),
                     optimum=ref.occupancy, optimal_objective=0.0)
    with pytest.raises(ValueError, match="regularization"):
        wail_tabular(mdp, rho_E, D, lam, [1e-2], regularization="l1",
                     optimum=ref.occupancy, optimal_objective=0.0)
