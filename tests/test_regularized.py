"""Regularised OT dual of Eq. (reg_ot): formula, POT conventions, eps -> 0 limit."""

from __future__ import annotations

import numpy as np
import ot as pot
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from wail_ref.costs import euclidean_cost
from wail_ref.ot import wasserstein
from wail_ref.regularized import (
    maximize_ot_dual,
    omega,
    ot_dual_objective,
    ot_dual_objective_two_potentials,
)

SETTINGS = settings(max_examples=15, deadline=None)
# POT's smooth_ot_dual passes options that scipy 1.17 deprecates; not our concern here
pytestmark = pytest.mark.filterwarnings("ignore:scipy.optimize:DeprecationWarning")


def _problem(seed: int, n: int = 8, zero: bool = False):
    rng = np.random.default_rng(seed)
    c = euclidean_cost(rng.normal(size=(n, 2)))
    p, q = rng.dirichlet(np.ones(n)), rng.dirichlet(np.ones(n))
    if zero:
        p[:2] = 0.0
        q[1:3] = 0.0
        p, q = p / p.sum(), q / q.sum()
    return p, q, c


def test_omega_formulas():
    z = torch.tensor([-2.0, 0.0, 0.5], dtype=torch.float64)
    torch.testing.assert_close(omega(z, 0.5, "entropic"), -0.5 * torch.exp(z / 0.5))
    assert float(omega(torch.tensor(0.0), 0.3, "entropic")) == pytest.approx(-0.3)
    # L2: no penalty on the feasible side, -(1/(4 eps)) z^2 beyond
    torch.testing.assert_close(
        omega(z, 0.5, "l2"), torch.tensor([0.0, 0.0, -0.25 / 2.0], dtype=torch.float64)
    )


@SETTINGS
@given(st.integers(1, 6), st.integers(1, 6), st.integers(0, 2**32 - 1), st.sampled_from([0.1, 1.0]))
def test_objective_equals_pot_stochastic_losses(n, m, seed, eps):
    rng = np.random.default_rng(seed)
    xs, xt = rng.normal(size=(n, 2)), rng.normal(size=(m, 2))
    u, v = rng.normal(size=n), rng.normal(size=m)
    ws, wt = rng.dirichlet(np.ones(n)), rng.dirichlet(np.ones(m))
    c = pot.dist(xs, xt, metric="euclidean")
    t = torch.from_numpy
    for reg, loss in (
        ("l2", pot.stochastic.loss_dual_quadratic),
        ("entropic", pot.stochastic.loss_dual_entropic),
    ):
        want = loss(u, v, xs, xt, reg=eps, ws=ws, wt=wt, metric="euclidean")
        got = ot_dual_objective_two_potentials(t(v), t(u), t(c), eps, reg, t(ws), t(wt))
        assert float(got) == pytest.approx(float(want), rel=1e-12, abs=1e-12)
        # single potential = two potentials with f = r_target, g = -r_source
        single = ot_dual_objective(t(-u), t(v), t(c), eps, reg, t(ws), t(wt))
        assert float(single) == pytest.approx(float(want), rel=1e-12, abs=1e-12)
        # default weights are uniform (the minibatch case)
        unif = loss(u, v, xs, xt, reg=eps, metric="euclidean")
        got_unif = ot_dual_objective_two_potentials(t(v), t(u), t(c), eps, reg)
        assert float(got_unif) == pytest.approx(float(unif), rel=1e-12, abs=1e-12)


def test_objective_gradient_matches_finite_differences():
    p, q, c = _problem(0, n=5)
    t = torch.from_numpy
    for reg in ("l2", "entropic"):
        r = torch.randn(5, dtype=torch.float64, requires_grad=True)
        assert torch.autograd.gradcheck(
            lambda x, reg=reg: ot_dual_objective(x, x, t(c), 0.2, reg, t(p), t(q)), (r,)
        )


@pytest.mark.parametrize("seed", [0, 1])
def test_two_potential_l2_matches_pot_smooth_ot_dual_uniform(seed):
    n = 7
    _, _, c = _problem(seed, n)
    a = b = np.full(n, 1.0 / n)
    s = c.max()  # normalise the cost for POT; the plan is invariant, the value scales by s
    for eps in (0.3, 0.05):
        ours = maximize_ot_dual(a, b, c, eps, "l2", "two")
        # weighted L2 eps * sum P^2 / (a_i b_j) == POT's (gamma / 2) ||P||^2, gamma = 2 eps n m
        gamma = 2 * (eps / s) * n * n
        plan = pot.smooth.smooth_ot_dual(
            a, b, c / s, gamma, reg_type="l2", stopThr=1e-14, numItermax=10_000
        )
        primal = s * (np.sum(plan * c / s) + 0.5 * gamma * np.sum(plan**2))
        assert ours.value == pytest.approx(primal, rel=1e-7)


@pytest.mark.parametrize("zero", [False, True])
def test_two_potential_entropic_matches_pot_kl_and_sinkhorn(zero):
    p, q, c = _problem(4, 8, zero=zero)
    eps = 0.05
    ours = maximize_ot_dual(p, q, c, eps, "entropic", "two")
    s = c.max()
    I, J = np.flatnonzero(p), np.flatnonzero(q)
    a, b, m = p[I], q[J], c[np.ix_(I, J)]

    def primal(plan):  # <P, C> + eps KL(P | a x b) - eps
        return np.sum(plan * m) + eps * np.sum(plan * np.log(plan / np.outer(a, b))) - eps

    plan, log = pot.sinkhorn(
        a, b, m / s, eps / s, method="sinkhorn_log", stopThr=1e-14, numItermax=100_000, log=True
    )
    assert ours.value == pytest.approx(primal(plan), rel=1e-7)
    kl_plan = pot.smooth.smooth_ot_dual(
        a, b, m / s, eps / s, reg_type="kl", stopThr=1e-14, numItermax=10_000
    )
    assert ours.value == pytest.approx(primal(kl_plan), rel=1e-6)
    # potentials: f_j = eps log(v_j / b_j), g_i = eps log(u_i / a_i), up to (f + k, g - k)
    f = eps * (log["log_v"] - np.log(b))
    g = eps * (log["log_u"] - np.log(a))
    ours_sum = ours.reward[J][None, :] + ours.source_potential[I][:, None]
    np.testing.assert_allclose(ours_sum, f[None, :] + g[:, None], atol=1e-6)


@settings(max_examples=8, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from([1.0, 0.1, 0.02]),
    st.sampled_from(["l2", "entropic"]),
)
def test_single_potential_value_is_at_most_two_potential_value(seed, eps, reg):
    p, q, c = _problem(seed, 6, zero=seed % 2 == 0)
    single = maximize_ot_dual(p, q, c, eps, reg, "single")
    two = maximize_ot_dual(p, q, c, eps, reg, "two")
    assert single.value <= two.value + 1e-9
    np.testing.assert_allclose(single.source_potential, -single.reward)
    assert np.all(np.isfinite(single.reward)) and np.all(np.isfinite(two.reward))


def _slope(eps, gaps):
    return float(np.polyfit(np.log(eps), np.log(gaps), 1)[0])


def test_eps_to_zero_converges_to_w1_at_a_linear_rate():
    p, q, c = _problem(7, 8)
    w1 = wasserstein(p, q, c).value
    eps = np.array([0.1, 0.03, 0.01, 0.003])
    l2 = [maximize_ot_dual(p, q, c, e, "l2", "single") for e in eps]
    ent = [maximize_ot_dual(p, q, c, e, "entropic", "single") for e in eps]
    l2_two = [maximize_ot_dual(p, q, c, e, "l2", "two") for e in eps]
    gap_l2 = np.array([r.value - w1 for r in l2])
    gap_ent = np.abs([r.value - w1 for r in ent])
    # L2 penalty vanishes on Lip(1), so its sup is >= W1; the excess is Theta(eps)
    assert np.all(gap_l2 >= -1e-9)
    assert 0.8 <= _slope(eps, gap_l2) <= 1.2
    assert gap_l2[-1] <= 2 * eps[-1]
    # entropic: |value - W1| -> 0 at least linearly (measured slope ~1.1-1.2 here)
    assert np.all(np.diff(gap_ent) < 0)
    assert _slope(eps, gap_ent) >= 0.9
    # single and two potentials meet in the limit for a metric cost
    gap_two = np.array([t.value - s.value for t, s in zip(l2_two, l2, strict=True)])
    assert np.all(gap_two >= -1e-9) and np.all(np.diff(gap_two) < 0)
    assert gap_two[-1] <= 0.05 * gap_two[0]
    # the maximiser violates Lip(1) by an amount that shrinks (linearly) with eps
    viol = np.array([r.lipschitz_violation for r in l2])
    assert np.all(np.diff(viol) < 0) and _slope(eps, viol) >= 0.8


def test_zero_mass_points_get_a_finite_extension():
    p, q, c = _problem(2, 8)
    p[:3] = 0.0
    q[:3] = 0.0  # points 0, 1, 2 carry no mass at all
    p, q = p / p.sum(), q / q.sum()
    res = maximize_ot_dual(p, q, c, 0.05, "l2", "single")
    r = res.reward
    # extension r(x) = max_j r_j - C_xj adds no violation of r(y) - r(x) <= d(x, y)
    J = np.flatnonzero(q)
    assert np.all(r[J][None, :] - r[:3, None] - c[:3][:, J] <= 1e-12)
    assert res.gradient_norm < 1e-6


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"epsilon": 0.0}, "epsilon: must be finite and > 0"),
        ({"regularization": "kl"}, "regularization: expected one of"),
        ({"potentials": "three"}, "potentials: expected one of"),
        ({"target": np.array([0.5, 0.5])}, "target: expected the shape"),
        ({"source": np.array([0.5, 0.6, -0.1])}, "source: entries must be non-negative"),
        ({"target": np.array([0.5, 0.6, 0.1])}, "target: must sum to 1"),
        ({"cost": np.zeros((2, 3))}, r"cost: expected shape \(3, 3\)"),
        ({"cost": np.full((3, 3), np.nan)}, "cost: contains NaN"),
    ],
)
def test_maximize_bad_input(kwargs, match):
    args = {
        "source": np.array([0.2, 0.3, 0.5]),
        "target": np.array([0.5, 0.5, 0.0]),
        "cost": euclidean_cost(np.array([0.0, 1.0, 2.0])),
        "epsilon": 0.1,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        maximize_ot_dual(**args)


def test_objective_bad_input():
    r = torch.zeros(3, dtype=torch.float64)
    c = torch.zeros(3, 3, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"cost: expected shape \(3, 4\)"):
        ot_dual_objective(r, torch.zeros(4, dtype=torch.float64), c, 0.1)
    with pytest.raises(ValueError, match="r_source: contains NaN"):
        ot_dual_objective(torch.full((3,), float("nan")), r, c, 0.1)
    with pytest.raises(ValueError, match="source_weights: must sum to 1"):
        ot_dual_objective(r, r, c, 0.1, source_weights=torch.ones(3))
    with pytest.raises(ValueError, match="target_weights: entries must be non-negative"):
        ot_dual_objective(r, r, c, 0.1, target_weights=torch.tensor([2.0, -1.0, 0.0]))
    with pytest.raises(ValueError, match="f: expected a 1-D tensor"):
        ot_dual_objective_two_potentials(torch.zeros(3, 1), r, c, 0.1)
    with pytest.raises(ValueError, match="epsilon"):
        omega(r, -1.0)
