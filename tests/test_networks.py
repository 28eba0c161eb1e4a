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
    make_policy,
    mlp,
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
