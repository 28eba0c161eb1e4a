"""TRPO pieces against independent computations: GAE, CG, Fisher-vector product, the step."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from torch.distributions import kl_divergence

from continuous.networks import CategoricalPolicy, GaussianPolicy, ValueNet
from continuous.rl.trpo import (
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


def _surrogate_gradient(policy, obs, act, adv):
    """Gradient of theta -> mean(exp(log pi_theta - log pi_old) A) at theta_old, by autograd."""
    theta0 = flat_params(policy).clone()
    with torch.no_grad():
        old_logp = policy.dist(obs).log_prob(act)

    def surr_of(theta):
        params, i = {}, 0
        for name, p in policy.named_parameters():
            params[name] = theta[i : i + p.numel()].view_as(p)
            i += p.numel()
        d = torch.func.functional_call(policy, params, (obs,), strict=False)
        return (torch.exp(d.log_prob(act) - old_logp) * adv).mean()

    return torch.autograd.functional.jacobian(surr_of, theta0)


@pytest.mark.parametrize("kind", ["gaussian", "categorical"])
@pytest.mark.parametrize("fvp_stride", [1, 3])
def test_trpo_step_equals_dense_natural_gradient_step(kind, fvp_stride):
    """The step trpo_step takes (the code path training runs: its CG on fisher_vector_product
    over every fvp_stride-th sample, its step size on all samples) against a dense route: the
    KL Hessian by torch.autograd.functional.hessian, solved by torch.linalg.solve, with
    cg_iters = n_params so that CG is exact up to rounding."""
    torch.manual_seed(3)
    torch.set_default_dtype(torch.float64)
    try:
        base = (GaussianPolicy(3, 2, hidden=(4,)) if kind == "gaussian"
                else CategoricalPolicy(3, 3, hidden=(4,)))
        with torch.no_grad():
            for p in base.parameters():
                p.add_(0.3 * torch.randn_like(p))
        policy = _DistWrapper(base)
        obs = torch.randn(12, 3)
        with torch.no_grad():
            act = base.dist(obs).sample()
        # large advantages (|g| ~ 1e7): CG's absolute residual_tol (|r|^2 < 1e-10) then stops
        # it only near rounding level; the step's direction and length do not depend on the scale
        adv = 1e6 * torch.randn(12)
        max_kl, damping = 0.01, 0.1
        theta0 = flat_params(base).clone()
        n = theta0.numel()
        eye = torch.eye(n)
        h_cg = _kl_hessian(policy, obs[::fvp_stride]) + damping * eye
        h_all = _kl_hessian(policy, obs) + damping * eye
        g = _surrogate_gradient(policy, obs, act, adv)
        s = torch.linalg.solve(h_cg, g)
        full_step = s * torch.sqrt(2.0 * max_kl / (s @ h_all @ s))
        res = trpo_step(base, obs, act, adv, max_kl=max_kl, damping=damping, cg_iters=n,
                        fvp_stride=fvp_stride)
        assert res.accepted and res.step_fraction > 0
        step = flat_params(base) - theta0
        # tolerance: rounding of n_params CG iterations in float64 on damped Fisher matrices
        # with condition numbers below 40 (measured relative error <= 2e-11)
        torch.testing.assert_close(step, res.step_fraction * full_step, rtol=1e-8, atol=1e-12)
        assert res.expected_improvement == pytest.approx(float(g @ full_step), rel=1e-7)
    finally:
        torch.set_default_dtype(torch.float32)


def test_fisher_vector_product_old_dist_argument():
    """Passing the old distribution gives the same product as computing it inside; a batch
    mismatch is refused."""
    policy, obs, _, _ = _step_data("gaussian", 4)
    v = torch.randn(flat_params(policy).numel())
    with torch.no_grad():
        old = detach_distribution(policy.dist(obs))
    torch.testing.assert_close(fisher_vector_product(policy, obs, v, 0.1, old_dist=old),
                               fisher_vector_product(policy, obs, v, 0.1), rtol=0, atol=0)
    with pytest.raises(ValueError, match="old_dist has batch shape"):
        fisher_vector_product(policy, obs[:5], v, old_dist=old)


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


def test_update_policy_bootstraps_truncation_and_cuts_the_trace(monkeypatch):
    """A hand-built batch, T = 4 steps of N = 3 environments, GAE by hand per episode:
    env 0 is truncated by the time limit at t = 1 (the step bootstraps V(final_obs)), env 1
    terminates at t = 1 (terminal_values, not V), env 2 ends at t = 2 with both flags
    (termination wins). Every episode end cuts the lambda-trace; the last step of the batch,
    not an episode end, bootstraps V(next_obs) and carries no trace beyond the batch."""
    import continuous.rl.trpo as trpo_mod
    from continuous.rl.rollout import RolloutBatch
    from continuous.rl.trpo import update_policy

    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    t_, n_, d = 4, 3, 3
    gamma, lam, c_term = 0.9, 0.8, 3.0
    # episodes of each env: (first step, last step, how it ended: "trunc", "term", "both", None)
    episodes = {0: [(0, 1, "trunc"), (2, 3, None)],
                1: [(0, 1, "term"), (2, 3, None)],
                2: [(0, 2, "both"), (3, 3, None)]}
    obs = rng.normal(size=(t_, n_, d))
    final = rng.normal(size=(t_, n_, d))  # final observation where an episode ends
    next_obs = np.zeros_like(obs)
    terminated = np.zeros((t_, n_), dtype=bool)
    truncated = np.zeros((t_, n_), dtype=bool)
    for i, eps in episodes.items():
        for a, b, end in eps:
            for t in range(a, b):
                next_obs[t, i] = obs[t + 1, i]
            next_obs[b, i] = final[b, i]
            terminated[b, i] = end in ("term", "both")
            truncated[b, i] = end in ("trunc", "both")
    rewards = rng.normal(size=(t_, n_))
    actions = rng.integers(0, 2, size=(t_, n_))
    policy = CategoricalPolicy(d, 2, hidden=(8,))
    value_net = ValueNet(d, hidden=(8,))
    with torch.no_grad():  # values of order 1, different for different states
        for p in value_net.parameters():
            p.add_(torch.randn_like(p))

    def v(x):  # the value net's output on one raw observation
        with torch.no_grad():
            xt = torch.as_tensor(x[None], dtype=torch.float32)
            return float(value_net(policy.normalizer(xt))[0])

    # the test is only meaningful if the three candidate next values differ
    assert abs(v(final[1, 0]) - v(obs[2, 0])) > 0.1 and abs(v(final[1, 0])) > 0.1
    assert abs(v(final[1, 1]) - c_term) > 0.1

    adv_hand = np.zeros((t_, n_))
    for i, eps in episodes.items():
        for a, b, end in eps:
            deltas = []
            for t in range(a, b + 1):
                if t < b:
                    v_next = v(obs[t + 1, i])
                elif end in ("term", "both"):
                    v_next = c_term
                else:  # truncated by the time limit, or cut by the end of the batch
                    v_next = v(final[b, i])
                deltas.append(rewards[t, i] + gamma * v_next - v(obs[t, i]))
            for t in range(a, b + 1):
                adv_hand[t, i] = sum((gamma * lam) ** (k - t) * deltas[k - a]
                                     for k in range(t, b + 1))
    values_hand = np.array([[v(obs[t, i]) for i in range(n_)] for t in range(t_)])
    ret_hand = adv_hand + values_hand

    seen = {}
    real_step, real_fit = trpo_mod.trpo_step, trpo_mod.fit_value

    def spy_step(policy_, obs_, act_, adv_, *args, **kwargs):
        seen["adv"] = adv_.clone()
        return real_step(policy_, obs_, act_, adv_, *args, **kwargs)

    def spy_fit(value_net_, opt_, obs_n_, returns_, *args, **kwargs):
        seen["returns"] = returns_.clone()
        return real_fit(value_net_, opt_, obs_n_, returns_, *args, **kwargs)

    monkeypatch.setattr(trpo_mod, "trpo_step", spy_step)
    monkeypatch.setattr(trpo_mod, "fit_value", spy_fit)
    opt = torch.optim.Adam(value_net.parameters(), lr=1e-3)
    batch = RolloutBatch(obs, actions, next_obs, rewards, terminated, truncated,
                         np.zeros((t_, n_), dtype=np.int64), (), ())
    res = update_policy(policy, value_net, opt, batch, rewards, terminal_values=c_term,
                        gamma=gamma, lam=lam, vf_epochs=1)
    # float32 networks: values agree to float32 rounding (values and rewards are O(1))
    np.testing.assert_allclose(seen["returns"].numpy().reshape(t_, n_), ret_hand, atol=1e-5)
    a = adv_hand.ravel()
    np.testing.assert_allclose(seen["adv"].numpy(), (a - a.mean()) / (a.std() + 1e-8), atol=1e-5)
    assert res.advantage_mean == pytest.approx(adv_hand.mean(), abs=1e-6)
    assert res.return_mean == pytest.approx(ret_hand.mean(), abs=1e-6)
