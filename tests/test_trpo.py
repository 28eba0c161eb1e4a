"""TRPO pieces against independent computations: GAE, CG, Fisher-vector product, the step."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from torch.distributions import kl_divergence

from continuous.networks import CategoricalPolicy, GaussianPolicy, ValueNet
from continuous.trpo import (
    compute_gae,
    conjugate_gradient,
    detach_distribution,
    fisher_vector_product,
    fit_value,
    flat_params,
    set_flat_params,
    trpo_step,
)

torch.set_num_threads(1)


def naive_gae(r, v, nv, d, gamma, lam):
    """A_t = sum_l (gamma lam)^l delta_{t+l}, summed until the episode's end (direct sum)."""
    t_, n_ = r.shape
    delta = r + gamma * nv - v
    adv = np.zeros_like(r)
    for i in range(n_):
        for t in range(t_):
            total, coef = 0.0, 1.0
            for k in range(t, t_):
                total += coef * delta[k, i]
                if d[k, i]:
                    break
                coef *= gamma * lam
            adv[t, i] = total
    return adv


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    t_=st.integers(1, 12),
    n_=st.integers(1, 3),
    gamma=st.floats(0.0, 1.0),
    lam=st.floats(0.0, 1.0),
)
def test_gae_matches_naive_sum(seed, t_, n_, gamma, lam):
    rng = np.random.default_rng(seed)
    r, v, nv = (rng.normal(size=(t_, n_)) for _ in range(3))
    d = rng.random((t_, n_)) < 0.3
    adv, ret = compute_gae(r, v, nv, d, gamma, lam)
    np.testing.assert_allclose(adv, naive_gae(r, v, nv, d, gamma, lam), atol=1e-10)
    np.testing.assert_allclose(ret, adv + v, atol=1e-12)


def test_gae_lambda_one_zero_value_is_discounted_return_to_go():
    # golden case by hand: rewards 1, 2, 3 then done, gamma 0.5 -> 1 + 1 + 0.75, 2 + 1.5, 3
    r = np.array([[1.0], [2.0], [3.0]])
    z = np.zeros_like(r)
    d = np.array([[0.0], [0.0], [1.0]])
    adv, _ = compute_gae(r, z, z, d, gamma=0.5, lam=1.0)
    np.testing.assert_allclose(adv[:, 0], [2.75, 3.5, 3.0])


def test_gae_validation():
    with pytest.raises(ValueError, match="values has shape"):
        compute_gae(np.zeros((3, 2)), np.zeros((3, 1)), np.zeros((3, 2)), np.zeros((3, 2)), 0.9,
                    0.9)
    with pytest.raises(ValueError, match="NaN"):
        compute_gae(np.full((2, 1), np.nan), *(np.zeros((2, 1)),) * 3, 0.9, 0.9)
    with pytest.raises(ValueError, match="gamma"):
        compute_gae(*(np.zeros((2, 1)),) * 4, 1.5, 0.9)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 12))
def test_conjugate_gradient_solves_spd(seed, n):
    rng = np.random.default_rng(seed)
    m = rng.normal(size=(n, n))
    a = torch.as_tensor(m @ m.T + 0.5 * np.eye(n))
    b = torch.as_tensor(rng.normal(size=n))
    x = conjugate_gradient(lambda v: a @ v, b, n_iters=3 * n, residual_tol=1e-20)
    np.testing.assert_allclose(x.numpy(), np.linalg.solve(a.numpy(), b.numpy()), rtol=1e-6,
                               atol=1e-8)


def _kl_hessian(policy, obs):
    """Full Hessian of theta -> mean KL(pi_old || pi_theta) at theta_old, by autograd."""
    theta0 = flat_params(policy).clone()
    old = detach_distribution(policy.dist(obs))

    def kl_of(theta):
        # functional call: rebuild parameters from the flat vector
        params, i = {}, 0
        for name, p in policy.named_parameters():
            params[name] = theta[i : i + p.numel()].view_as(p)
            i += p.numel()
        d = torch.func.functional_call(policy, params, (obs,), strict=False)
        return kl_divergence(old, d).mean()

    return torch.autograd.functional.hessian(kl_of, theta0)


class _DistWrapper(torch.nn.Module):
    """Make ``policy.dist`` the forward so torch.func.functional_call can use it."""

    def __init__(self, policy):
        super().__init__()
        self.policy = policy

    def forward(self, obs):
        return self.policy.dist(obs)

    def dist(self, obs):
        return self.policy.dist(obs)


@pytest.mark.parametrize("kind", ["gaussian", "categorical"])
def test_fisher_vector_product_equals_kl_hessian(kind):
    torch.manual_seed(0)
    torch.set_default_dtype(torch.float64)
    try:
        base = (GaussianPolicy(3, 2, hidden=(4,)) if kind == "gaussian"
                else CategoricalPolicy(3, 3, hidden=(4,)))
        with torch.no_grad():  # move away from the near-zero last layer
            for p in base.parameters():
                p.add_(0.3 * torch.randn_like(p))
        policy = _DistWrapper(base)
        obs = torch.randn(7, 3)
        h = _kl_hessian(policy, obs)
        v = torch.randn(h.shape[0])
        for damping in (0.0, 0.1):
            fvp = fisher_vector_product(policy, obs, v, damping)
            torch.testing.assert_close(fvp, h @ v + damping * v, rtol=1e-7, atol=1e-9)
        # the Fisher matrix is symmetric positive semi-definite
        assert torch.linalg.eigvalsh(h).min() > -1e-9
    finally:
        torch.set_default_dtype(torch.float32)


def _step_data(kind, seed):
    torch.manual_seed(seed)
    policy = GaussianPolicy(4, 2) if kind == "gaussian" else CategoricalPolicy(4, 3)
    obs = torch.randn(256, 4)
    with torch.no_grad():
        act = policy.dist(obs).sample()
    adv = torch.randn(256)
    return policy, obs, act, adv


@pytest.mark.parametrize("kind", ["gaussian", "categorical"])
@pytest.mark.parametrize("max_kl", [0.001, 0.01, 0.05])
@pytest.mark.parametrize("fvp_stride", [1, 5])
def test_trpo_step_respects_kl_and_improves_surrogate(kind, max_kl, fvp_stride):
    policy, obs, act, adv = _step_data(kind, seed=int(max_kl * 1000))
    with torch.no_grad():
        old = detach_distribution(policy.dist(obs))
        old_logp = old.log_prob(act)
    res = trpo_step(policy, obs, act, adv, max_kl=max_kl, fvp_stride=fvp_stride)
    assert res.accepted
    with torch.no_grad():  # measure independently of the step's own bookkeeping
        new = policy.dist(obs)
        kl = float(kl_divergence(old, new).mean())
        surr_new = float((torch.exp(new.log_prob(act) - old_logp) * adv).mean())
    surr_old = float(adv.mean())  # ratio = 1 at theta_old
    assert kl <= max_kl * (1 + 1e-5)
    assert surr_new > surr_old
    assert abs(kl - res.kl) < 1e-6 and abs(surr_new - res.surrogate_after) < 1e-6
    # the step is not vacuous: it uses a good part of the trust region
    assert kl > 0.05 * max_kl


def test_trpo_step_rejects_when_nothing_improves():
    policy, obs, act, _ = _step_data("gaussian", 1)
    theta = flat_params(policy).clone()
    res = trpo_step(policy, obs, act, torch.zeros(obs.shape[0]))
    assert not res.accepted
    torch.testing.assert_close(flat_params(policy), theta)


def test_trpo_step_validation():
    policy, obs, act, adv = _step_data("gaussian", 2)
    with pytest.raises(ValueError, match="advantages has shape"):
        trpo_step(policy, obs, act, adv[:-1])
    with pytest.raises(ValueError, match="max_kl"):
        trpo_step(policy, obs, act, adv, max_kl=0.0)
    with pytest.raises(ValueError, match="NaN"):
        trpo_step(policy, obs, act, adv * float("nan"))


def test_flat_params_roundtrip():
    p = GaussianPolicy(3, 2)
    theta = flat_params(p) + 1.0
    set_flat_params(p, theta)
    torch.testing.assert_close(flat_params(p), theta)
    with pytest.raises(ValueError, match="flat vector"):
        set_flat_params(p, torch.zeros(3))


def test_fit_value_fits_a_smooth_function():
    torch.manual_seed(0)
    x = torch.randn(256, 3)
    y = torch.sin(x[:, 0]) + 0.5 * x[:, 1]
    v = ValueNet(3)
    opt = torch.optim.Adam(v.parameters(), lr=3e-3)
    with torch.no_grad():
        before = float((v(x) - y).pow(2).mean())
    after = fit_value(v, opt, x, y, epochs=40, minibatch_size=32)
    assert after < 0.05 * before
