"""Environments: names, specs, running statistics, sampler bookkeeping and exact state capture."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from continuous.envs import ENV_IDS, RunningMeanStd, env_spec, resolve_env_id, short_name
from continuous.networks import make_policy
from continuous.rollout import Sampler, env_action, evaluate

torch.set_num_threads(1)


def test_short_names_and_full_ids():
    assert resolve_env_id("hopper") == "Hopper-v5"
    assert resolve_env_id("Hopper-v5") == "Hopper-v5"
    assert resolve_env_id("CartPole-v1") == "CartPole-v1"
    assert ENV_IDS["mountaincar"] == "MountainCar-v0"
    assert short_name("Walker2d-v5") == "walker"
    with pytest.raises(ValueError, match="unknown env 'hoper'"):
        resolve_env_id("hoper")


@pytest.mark.parametrize(
    "name,obs_dim,discrete,act_dim",
    [("cartpole", 4, True, 2), ("acrobot", 6, True, 3), ("mountaincar", 2, True, 3),
     ("hopper", 11, False, 3)],
)
def test_env_spec(name, obs_dim, discrete, act_dim):
    s = env_spec(name)
    assert (s.obs_dim, s.discrete, s.act_dim) == (obs_dim, discrete, act_dim)
    assert s.max_episode_steps > 0


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 1000), sizes=st.lists(st.integers(1, 20), min_size=1, max_size=5))
def test_running_mean_std_equals_batch_statistics(seed, sizes):
    rng = np.random.default_rng(seed)
    batches = [rng.normal(3.0, 2.0, size=(n, 3)) for n in sizes]
    rms = RunningMeanStd(3)
    for b in batches:
        rms.update(b)
    allx = np.concatenate(batches)
    np.testing.assert_allclose(rms.mean, allx.mean(0), atol=1e-10)
    np.testing.assert_allclose(rms.var, allx.var(0), atol=1e-10)
    assert rms.count == allx.shape[0]


@pytest.mark.parametrize("env", ["cartpole", "hopper"])
def test_sampler_next_obs_and_episode_bookkeeping(env):
    spec = env_spec(env)
    torch.manual_seed(0)
    pi = make_policy(spec)
    s = Sampler(spec, 3, seed=0)
    b = s.collect(pi, 120)
    done = b.dones
    # inside an episode next_obs is the following observation (episode ends: the next test)
    inside = ~done[:-1]
    np.testing.assert_array_equal(b.next_obs[:-1][inside], b.obs[1:][inside])
    assert done.any()
    # episode_step restarts at 0 after each end and counts up otherwise
    steps = b.episode_step
    assert np.all(steps[1:][done[:-1]] == 0)
    assert np.all(steps[1:][~done[:-1]] == steps[:-1][~done[:-1]] + 1)
    assert sum(b.episode_lengths) <= b.n_steps
    assert len(b.episode_returns) == int(done.sum())
    if env == "cartpole":  # reward 1 per step
        np.testing.assert_allclose(b.episode_returns, b.episode_lengths)
    s.close()


@pytest.mark.parametrize("env,end", [("cartpole", "terminated"), ("reacher", "truncated")])
def test_sampler_episode_end_next_obs_is_the_final_observation(env, end):
    """Replay every sub-environment as a plain gymnasium env (no vector env, no autoreset,
    no ``infos``), seeded as the sampler seeds it, with the sampler's actions: each step's
    next_obs, reward and end flags are what the plain env's ``step`` returned, so at an
    episode end next_obs is the last observation of the finished episode, not the reset
    observation that follows in obs. CartPole ends by termination (the pole falls), Reacher
    by its 50-step time limit."""
    spec = env_spec(env)
    torch.manual_seed(0)
    pi = make_policy(spec)
    n_envs, seed, n_steps = 2, 7, 70
    s = Sampler(spec, n_envs, seed=seed)
    b = s.collect(pi, n_steps)
    s.close()
    flags = getattr(b, end)
    assert flags.any() and not (b.truncated if end == "terminated" else b.terminated).any()
    for i in range(n_envs):
        plain = gym.make(spec.env_id)
        o, _ = plain.reset(seed=seed + i)
        for t in range(n_steps):
            np.testing.assert_array_equal(b.obs[t, i], o, err_msg=f"obs t={t} env {i}")
            a = env_action(spec, b.actions[t, i])
            o2, r, term, trunc, _ = plain.step(int(a) if spec.discrete else a)
            np.testing.assert_array_equal(b.next_obs[t, i], o2, err_msg=f"next_obs t={t}")
            assert (b.rewards[t, i], b.terminated[t, i], b.truncated[t, i]) == (r, term, trunc)
            if term or trunc:
                o, _ = plain.reset()  # the vector env's autoreset: no new seed
                if t + 1 < n_steps:  # the final observation is not the reset one
                    assert not np.array_equal(b.next_obs[t, i], b.obs[t + 1, i])
            else:
                o = o2
        plain.close()


@pytest.mark.parametrize("env", ["cartpole", "hopper"])
def test_sampler_state_dict_continues_exactly(env):
    spec = env_spec(env)
    torch.manual_seed(1)
    pi = make_policy(spec)
    a = Sampler(spec, 2, seed=3)
    a.collect(pi, 37)
    st_ = a.state_dict()
    rng = torch.get_rng_state()
    ref = a.collect(pi, 50)
    b = Sampler(spec, 2, seed=99)  # different seed: everything must come from the state
    b.load_state_dict(st_)
    torch.set_rng_state(rng)
    got = b.collect(pi, 50)
    for k in ("obs", "actions", "next_obs", "rewards", "terminated", "truncated",
              "episode_step"):
        np.testing.assert_array_equal(getattr(got, k), getattr(ref, k), err_msg=k)
    assert got.episode_returns == ref.episode_returns


def test_env_action_clips_box_and_casts_discrete():
    h = env_spec("hopper")
    np.testing.assert_array_equal(env_action(h, np.array([[2.0, -3.0, 0.5]])), [[1.0, -1.0, 0.5]])
    c = env_spec("cartpole")
    assert env_action(c, np.array([1.0])).dtype == np.int64


def test_evaluate_random_cartpole_matches_published_scale():
    # a uniform random policy on CartPole survives about 22 steps (paper: 23.10 +- 12.69)
    ev = evaluate(None, env_spec("cartpole"), n_episodes=50, seed=0)
    assert len(ev.returns) == 50
    assert 15 < ev.mean < 32
    np.testing.assert_allclose(ev.returns, ev.lengths)
