"""Networks: shapes, log-densities against closed forms, normalisation saved with the policy."""

import math

import numpy as np
import pytest
import torch

from continuous.envs import env_spec
from continuous.networks import (
    CategoricalPolicy,
    GaussianPolicy,
    ObsNormalizer,
    ScalarNet,
    ValueNet,
    hidden_of,
    make_policy,
    mlp,
    orthogonal_init_,
)

torch.set_num_threads(1)


def test_mlp_is_two_by_hundred_tanh():
    net = mlp(11, 3)
    linears = [m for m in net if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(11, 100), (100, 100), (100, 3)]
    assert sum(isinstance(m, torch.nn.Tanh) for m in net) == 2


def test_gaussian_log_prob_matches_closed_form():
    torch.manual_seed(0)
    pi = GaussianPolicy(4, 3, log_std_init=-0.3)
    obs, act = torch.randn(5, 4), torch.randn(5, 3)
    mu = pi.mode(obs)
    sd = math.exp(-0.3)
    ref = (-0.5 * ((act - mu) / sd) ** 2 - math.log(sd) - 0.5 * math.log(2 * math.pi)).sum(1)
    torch.testing.assert_close(pi.log_prob(obs, act), ref, rtol=1e-5, atol=1e-5)
    # state-independent std: one parameter per action dimension
    assert pi.log_std.shape == (3,)
    assert pi.dist(obs).base_dist.scale.shape == (5, 3)


def test_categorical_log_prob_matches_log_softmax():
    torch.manual_seed(0)
    pi = CategoricalPolicy(4, 3)
    with torch.no_grad():
        for p in pi.parameters():
            p.add_(torch.randn_like(p))
    obs = torch.randn(6, 4)
    act = torch.tensor([0, 1, 2, 0, 1, 2])
    logits = pi.logits_net(pi.normalizer(obs))
    ref = logits - torch.logsumexp(logits, 1, keepdim=True)
    torch.testing.assert_close(pi.log_prob(obs, act), ref[torch.arange(6), act])
    assert torch.equal(pi.mode(obs), logits.argmax(1))


def test_normalizer_is_in_state_dict_and_applied():
    pi = GaussianPolicy(2, 1)
    pi.normalizer.set_stats(np.array([1.0, -2.0]), np.array([4.0, 9.0]), 10)
    sd = pi.state_dict()
    assert {"normalizer.mean", "normalizer.var", "normalizer.count"} <= set(sd)
    pi2 = GaussianPolicy(2, 1)
    pi2.load_state_dict(sd)
    x = torch.tensor([[3.0, 1.0]])
    torch.testing.assert_close(pi2.normalizer(x), torch.tensor([[1.0, 1.0]]), rtol=1e-6,
                               atol=1e-6)
    torch.testing.assert_close(pi2.mode(x), pi.mode(x))


def test_normalizer_clips():
    n = ObsNormalizer(1)
    assert float(n(torch.tensor([[1e6]]))) == 10.0


@pytest.mark.parametrize("env,cls", [("cartpole", CategoricalPolicy), ("hopper", GaussianPolicy)])
def test_make_policy_by_action_space(env, cls):
    spec = env_spec(env)
    pi = make_policy(spec)
    assert isinstance(pi, cls)
    a = pi.dist(torch.zeros(7, spec.obs_dim)).sample()
    assert a.shape == ((7,) if spec.discrete else (7, spec.act_dim))


def test_value_and_scalar_net_shapes():
    assert ValueNet(5)(torch.zeros(3, 5)).shape == (3,)
    assert ScalarNet(6)(torch.zeros(4, 6)).shape == (4,)


@pytest.mark.parametrize("policy_cls", ["gaussian", "categorical"])
def test_set_stats_with_preserve_keeps_policy_and_value_unchanged(policy_cls):
    """W' = W diag(s1/s0), b' = b + W (m1 - m0)/s0 (ObsNormalizer.set_stats): the networks'
    functions of the raw observation are unchanged, far outliers included."""
    from continuous.networks import input_layer

    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    pi = (GaussianPolicy(4, 2, obs_clip=None) if policy_cls == "gaussian"
          else CategoricalPolicy(4, 3, obs_clip=None))
    v = ValueNet(4)
    with torch.no_grad():  # undo the small last-layer init, so that outputs depend on s
        [m for m in pi.modules() if isinstance(m, torch.nn.Linear)][-1].weight.mul_(100)
    pi.normalizer.set_stats(rng.normal(size=4), rng.uniform(1e-6, 3, size=4), 10)
    obs = torch.as_tensor(np.concatenate([rng.normal(size=(50, 4)),
                                          1e3 * rng.normal(size=(5, 4))]), dtype=torch.float32)
    with torch.no_grad():
        d0, v0 = pi.dist(obs), v(pi.normalizer(obs))
        pi.normalizer.set_stats(rng.normal(size=4) * 5, rng.uniform(1e-3, 50, size=4), 20,
                                preserve=(input_layer(pi), input_layer(v)))
        d1, v1 = pi.dist(obs), v(pi.normalizer(obs))
    from torch.distributions import kl_divergence

    assert float(kl_divergence(d0, d1).max()) < 1e-6
    torch.testing.assert_close(v1, v0, rtol=1e-4, atol=1e-4)
    # without preserve the same update changes the policy: the check can fail
    pi.normalizer.set_stats(np.zeros(4), np.ones(4), 30)
    with torch.no_grad():
        assert float(kl_divergence(d1, pi.dist(obs)).max()) > 1e-3


def test_set_stats_preserve_refuses_clipping():
    from continuous.networks import input_layer

    pi = GaussianPolicy(2, 1)  # clip 10 (experts)
    with pytest.raises(ValueError, match="clip=None"):
        pi.normalizer.set_stats(np.zeros(2), np.ones(2), 1, preserve=(input_layer(pi),))


def test_orthogonal_init_gives_orthogonal_weights_of_the_stated_gains():
    """sb3's initialisation: W W^T = g^2 I (rows orthonormal up to the gain; the fat layers'
    columns) for g = sqrt 2 on hidden layers, 0.01 on the policy output, 1 on the value output,
    zero biases; checked against the defining property, not against torch's routine."""
    torch.manual_seed(0)
    spec = env_spec("hopper")
    pol = make_policy(spec, (64, 64), init="orthogonal")
    val = ValueNet(spec.obs_dim, (64, 64), init="orthogonal")
    for net, out_gain in ((pol.mean_net, 0.01), (val.net, 1.0)):
        linears = [m for m in net if isinstance(m, torch.nn.Linear)]
        for i, m in enumerate(linears):
            g = out_gain if i == len(linears) - 1 else math.sqrt(2)
            w = m.weight.detach().double()
            gram = w @ w.T if w.shape[0] <= w.shape[1] else w.T @ w
            assert torch.allclose(gram, g * g * torch.eye(gram.shape[0], dtype=torch.float64),
                                  atol=1e-5 * g * g)
            assert torch.count_nonzero(m.bias) == 0


def test_orthogonal_init_returns_the_net_and_hidden_of_reads_widths():
    net = mlp(5, 2, (7, 3))
    assert orthogonal_init_(net, 1.0) is net
    pol = make_policy(env_spec("hopper"), (64, 32))
    assert hidden_of(pol.state_dict(), "mean_net.") == (64, 32)
    with pytest.raises(ValueError, match="init must be one of torch, orthogonal; got 'xavier'"):
        make_policy(env_spec("hopper"), init="xavier")
    with pytest.raises(ValueError, match="init must be one of torch, orthogonal; got 'xavier'"):
        ValueNet(3, init="xavier")
    # a categorical policy takes the same initialisation (nothing is silently left at torch's)
    cat = make_policy(env_spec("cartpole"), (64, 64), init="orthogonal")
    w = cat.logits_net[0].weight.detach().double()
    assert torch.allclose(w.T @ w, 2 * torch.eye(w.shape[1], dtype=torch.float64), atol=1e-5)
