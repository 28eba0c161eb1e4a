"""The finite-MDP gymnasium env: its sampled occupancy is the exact one, and it is a task like
any other (registration, Sampler resume, shipped expert and demonstrations)."""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from continuous import finite_env as fe
from continuous.demos.files import load_demos, shipped_demos_path
from continuous.envs import ENV_IDS, env_spec, resolve_env_id, short_name
from continuous.rewards import demo_samples, rollout_samples
from continuous.rl.rollout import Sampler
from wail_ref import (
    FiniteMDP,
    euclidean_cost,
    expected_return,
    garnet,
    occupancy_measure,
    sample_restart_chain,
    soft_value_iteration,
    visit_frequencies,
)

torch.set_num_threads(1)


def _small_mdp(seed=1, S=4, A=2, gamma=0.8):
    return fe.onehot_mdp(garnet(S, A, 2, gamma=gamma, seed=seed))


def _random_policy(S, A, seed):
    return np.random.default_rng(seed).dirichlet(np.ones(A), size=S)


def test_named_task_is_registered_with_its_short_name():
    assert ENV_IDS["finite-garnet"] == fe.FINITE_GARNET_ID
    assert resolve_env_id("finite-garnet") == fe.FINITE_GARNET_ID
    assert short_name(fe.FINITE_GARNET_ID) == "finite-garnet"
    spec = env_spec("finite-garnet")
    assert (spec.obs_dim, spec.discrete, spec.act_dim) == (10, True, 3)
    assert spec.max_episode_steps == fe.default_time_limit(0.9) == 175
    assert 0.9**175 <= 1e-8 < 0.9**174


def test_register_any_mdp_is_idempotent_and_rejects_bad_input():
    mdp = _small_mdp()
    a, b = fe.register_finite_mdp(mdp), fe.register_finite_mdp(mdp)
    assert a == b and a in gym.registry
    assert fe.mdp_digest(fe.finite_mdp_of(a)) == fe.mdp_digest(mdp)
    assert fe.register_finite_mdp(mdp, geometric_cut=False) != a
    with pytest.raises(ValueError, match=r"mdp: expected a wail_ref\.FiniteMDP"):
        fe.register_finite_mdp("garnet")
    with pytest.raises(ValueError, match="cut_signal"):
        fe.FiniteMDPEnv(mdp, cut_signal="done")
    env = fe.FiniteMDPEnv(mdp)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action: expected an index in"):
        env.step(2)


def test_transitions_follow_P_and_mu0():
    """Independent route: one-step frequencies from each (s, a) against P, chi-square-free
    bound (4 standard errors per entry)."""
    mdp = _small_mdp(seed=3)
    env = fe.FiniteMDPEnv(mdp, geometric_cut=False)
    env.reset(seed=0)
    S, A, n = mdp.n_states, mdp.n_actions, 2000
    P = mdp.dense_P()
    for s in range(S):
        for a in range(A):
            nxt = np.zeros(S)
            for _ in range(n):
                env.state = s
                obs, *_ = env.step(a)
                assert obs.sum() == 1.0
                nxt += obs
            se = np.sqrt(P[s, a] * (1 - P[s, a]) / n)
            assert np.all(np.abs(nxt / n - P[s, a]) <= 4 * se + 1e-12)
    starts = np.array([env.reset()[0] for _ in range(4000)]).mean(0)
    se = np.sqrt(mdp.mu0 * (1 - mdp.mu0) / 4000)
    assert np.all(np.abs(starts - mdp.mu0) <= 4 * se)


def test_episode_length_is_geometric_and_return_estimates_discounted_return():
    mdp = _small_mdp(seed=4, gamma=0.75)
    env = gym.make(fe.register_finite_mdp(mdp))
    pi = _random_policy(mdp.n_states, mdp.n_actions, 0)
    rng = np.random.default_rng(0)
    lengths, returns = [], []
    obs, _ = env.reset(seed=0)
    for _ in range(1500):
        total, t, done = 0.0, 0, False
        while not done:
            a = rng.choice(mdp.n_actions, p=pi[int(obs.argmax())])
            obs, r, term, trunc, _ = env.step(a)
            assert not term
            total, t, done = total + r, t + 1, trunc
        lengths.append(t)
        returns.append(total)
        obs, _ = env.reset()
    lengths, returns = np.array(lengths), np.array(returns)
    # T ~ Geom(1 - gamma): E[T] = 1 / (1 - gamma) = 4, Var[T] = gamma / (1 - gamma)^2
    assert abs(lengths.mean() - 4.0) < 4 * np.sqrt(0.75 / 0.25**2 / lengths.size)
    se_r = returns.std() / np.sqrt(returns.size)
    assert abs(returns.mean() - expected_return(mdp, pi)) < 4 * se_r


@pytest.mark.parametrize("seed", [0])
def test_sampled_occupancy_agrees_with_occupancy_measure(seed):
    """The neural code's occupancy samples (rollout_samples over a Sampler batch) estimate
    wail_ref.occupancy_measure: their error is of the size of the Monte Carlo error of the same
    number of steps of wail_ref's restart chain (sample_restart_chain, a separate sampler)."""
    mdp = _small_mdp(seed=seed + 5)
    S, A = mdp.n_states, mdp.n_actions
    pi = _random_policy(S, A, seed)
    rho = occupancy_measure(mdp, pi)
    env_id = fe.register_finite_mdp(mdp)
    spec = env_spec(env_id)
    sampler = Sampler(spec, 8, seed)
    net = fe.exact_policy_network(pi)
    torch.manual_seed(seed)
    sampler.collect(net, 30)  # burn-in: the chains start at mu0, not at rho
    batch = sampler.collect(net, 800)
    occ, absorbed = fe.samples_occupancy(rollout_samples(batch, spec), S, A)
    assert absorbed == 0.0
    err = np.abs(occ - rho).sum()
    # the Monte Carlo error of the same number of restart-chain steps, mean over 20 draws
    ref = np.mean([np.abs(visit_frequencies(*sample_restart_chain(mdp, pi, 800, seed=k,
                                                                   n_chains=8), S, A) - rho).sum()
                   for k in range(20)])
    assert err < 4 * ref
    assert err < 0.1  # 6400 steps on 8 state-actions


def test_cut_as_termination_or_no_cut_does_not_give_the_occupancy():
    """The two alternatives of the module docstring, measured: a cut reported as termination
    puts mass H - T on the absorbing state; no cut gives undiscounted frequencies."""
    mdp = _small_mdp(seed=7, gamma=0.7)
    S, A = mdp.n_states, mdp.n_actions
    pi = _random_policy(S, A, 2)
    rho = occupancy_measure(mdp, pi)
    torch.manual_seed(0)
    net = fe.exact_policy_network(pi)
    out = {}
    for name, kw in {"truncated": {}, "terminated": {"cut_signal": "terminated"},
                     "no_cut": {"geometric_cut": False, "max_episode_steps": 10}}.items():
        spec = env_spec(fe.register_finite_mdp(mdp, **kw))
        b = Sampler(spec, 8, 0).collect(net, 600)
        out[name] = fe.samples_occupancy(rollout_samples(b, spec), S, A)
    assert np.abs(out["truncated"][0] - rho).sum() < 0.08
    occ, absorbed = out["terminated"]
    assert absorbed > 0.5  # E[H - T] >> E[T] for H = 52, E[T] = 3.3
    assert np.abs(occ - rho).sum() > 0.5
    assert np.abs(out["no_cut"][0] - rho).sum() > 0.1


def test_sampler_resume_is_exact_on_the_finite_env():
    spec = env_spec("finite-garnet")
    torch.manual_seed(0)
    net = fe.exact_policy_network(fe.finite_garnet_expert())
    s1 = Sampler(spec, 3, 0)
    s1.collect(net, 17)
    st = s1.state_dict()
    torch.manual_seed(5)
    b1 = s1.collect(net, 30)
    s2 = Sampler(spec, 3, 99)
    s2.load_state_dict(st)
    torch.manual_seed(5)
    b2 = s2.collect(net, 30)
    np.testing.assert_array_equal(b1.obs, b2.obs)
    np.testing.assert_array_equal(b1.actions, b2.actions)
    np.testing.assert_array_equal(b1.truncated, b2.truncated)


def test_exact_policy_network_reproduces_the_table():
    pi = _random_policy(7, 3, 4)
    pi[0] = [1.0, 0.0, 0.0]
    net = fe.exact_policy_network(pi)
    np.testing.assert_allclose(fe.policy_table(net, 7), pi, atol=1e-6)
    with pytest.raises(ValueError, match="policy"):
        fe.exact_policy_network(np.ones((3, 2)))


def test_onehot_cost_is_the_neural_ground_cost():
    from continuous.rewards import FeatureScaler, ground_cost

    mdp = _small_mdp()
    samples = fe.occupancy_samples(np.full((4, 2), 1 / 8))
    c = ground_cost(samples, samples, FeatureScaler.identity(6), 1.0).numpy()
    np.testing.assert_allclose(c, fe.onehot_cost(mdp), atol=1e-6)
    s, a = np.divmod(np.arange(8), 2)
    pencil = np.sqrt(2.0 * (s[:, None] != s[None]) + 2.0 * (a[:, None] != a[None]))
    np.testing.assert_allclose(fe.onehot_cost(mdp), pencil)
    assert np.allclose(euclidean_cost(fe.onehot_mdp(mdp).sa_features()), pencil)


def test_demonstrations_occupancy_is_what_the_reward_step_samples():
    mdp = _small_mdp(seed=2)
    env_id = fe.register_finite_mdp(mdp)
    d = fe.sample_demonstrations(env_id, _random_policy(4, 2, 1), 5, seed=3)
    occ = fe.demonstrations_occupancy(d, 4, 2)
    spec = env_spec(env_id)
    via_samples, absorbed = fe.samples_occupancy(demo_samples(d, spec), 4, 2)
    assert absorbed == 0.0
    np.testing.assert_allclose(occ, via_samples, atol=1e-12)
    assert isinstance(fe.finite_mdp_of(env_id), FiniteMDP)


def test_shipped_finite_garnet_data():
    """The shipped expert is the exact soft-optimal policy (recomputed here), its network
    computes it, the demos are its episodes and stats.json matches them."""
    p = shipped_demos_path("finite-garnet")
    stats = json.loads((p.parent / "stats.json").read_text())
    d = load_demos(p, "finite-garnet")
    assert d.n_trajectories == stats["demos"]["n_trajectories"] >= 10
    np.testing.assert_allclose(d.returns.mean(), stats["demos"]["mean_return"], rtol=1e-6)
    mdp = fe.finite_garnet_mdp()
    pi = soft_value_iteration(mdp, mdp.reward, stats["expert_temperature"]).policy
    ck = torch.load(p.parent / "expert_policy.pt", weights_only=False)
    np.testing.assert_allclose(ck["policy_table"], pi, atol=1e-9)
    from continuous.networks import make_policy

    net = make_policy(env_spec("finite-garnet"), hidden=tuple(ck["hidden"]))
    net.load_state_dict(ck["state_dict"])
    np.testing.assert_allclose(fe.policy_table(net, 10), pi, atol=1e-6)
    assert stats["expert_return_exact"] == pytest.approx(expected_return(mdp, pi), rel=1e-9)
    assert stats["expert_return"]["mean"] > stats["random_return"]["mean"]
    s = d.observations.argmax(1)
    assert np.all(pi[s, d.actions] > 0)  # every demonstrated action is one the expert takes
