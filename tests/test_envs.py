"""Environments: names, specs, running statistics, sampler bookkeeping and exact state capture."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from continuous.envs import ENV_IDS, RunningMeanStd, env_spec, resolve_env_id, short_name
from continuous.networks import make_policy
from continuous.rl.rollout import Sampler, env_action, evaluate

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


def _obs_group_sources(env_id: str, u) -> dict:
    """Each group of ``OBS_GROUPS[env_id]`` read from the simulator data directly (gymnasium's
    ``_get_obs`` of the installed version, default kwargs), independently of the layout."""
    qpos, qvel, d = u.data.qpos.flatten(), u.data.qvel.flatten(), u.data
    if env_id in ("Hopper-v5", "Walker2d-v5"):
        return {"qpos": qpos[1:], "qvel": np.clip(qvel, -10, 10)}
    if env_id == "HalfCheetah-v5":
        return {"qpos": qpos[1:], "qvel": qvel}
    if env_id == "Ant-v5":
        return {"qpos": qpos[2:], "qvel": qvel, "cfrc_ext": u.contact_forces[1:].flatten()}
    if env_id == "Humanoid-v5":
        return {"qpos": qpos[2:], "qvel": qvel, "cinert": d.cinert[1:].flatten(),
                "cvel": d.cvel[1:].flatten(), "qfrc_actuator": d.qfrc_actuator[6:].flatten(),
                "cfrc_ext": d.cfrc_ext[1:].flatten()}
    if env_id == "Reacher-v5":
        return {"cos_qpos": np.cos(qpos[:2]), "sin_qpos": np.sin(qpos[:2]),
                "target_qpos": qpos[2:], "qvel": qvel[:2],
                "fingertip_minus_target": (u.get_body_com("fingertip")
                                           - u.get_body_com("target"))[:2]}
    raise KeyError(env_id)


def test_obs_groups_tile_the_observation_and_match_the_simulator_data():
    """For every task with groups: the lengths add up to the observation size, and after a
    few random steps (Ant, Humanoid: until a contact force is nonzero) each group's slice of
    the observation equals the simulator data it is built from (``_obs_group_sources``)."""
    from continuous.obs_groups import OBS_GROUPS, obs_group_slices

    for env_id, groups in OBS_GROUPS.items():
        env = gym.make(env_id)
        try:
            assert sum(n for _, n in groups) == env.observation_space.shape[0], env_id
            env.action_space.seed(0)
            env.reset(seed=0)
            sl = obs_group_slices(env_id)
            for t in range(200):
                obs, *_ = env.step(env.action_space.sample())
                if t >= 4 and ("cfrc_ext" not in sl or np.abs(obs[sl["cfrc_ext"]]).max() > 0):
                    break
            src = _obs_group_sources(env_id, env.unwrapped)
            assert list(sl) == list(src), env_id
            for name, s in sl.items():
                np.testing.assert_allclose(obs[s], src[name], rtol=1e-12, atol=1e-12,
                                           err_msg=f"{env_id} {name}")
            if env_id in ("Ant-v5", "Humanoid-v5"):
                assert np.abs(obs[sl["cfrc_ext"]]).max() > 0, env_id  # a real check
        finally:
            env.close()


def test_parse_obs_groups_errors_name_the_field_and_the_known_groups():
    from continuous.obs_groups import obs_group_columns, parse_obs_groups

    assert parse_obs_groups("Ant-v5", "") == ()
    assert parse_obs_groups("Ant-v5", " qvel , qpos") == ("qpos", "qvel")  # observation order
    np.testing.assert_array_equal(obs_group_columns("Ant-v5", ("qvel", "qpos")), np.arange(27))
    with pytest.raises(ValueError, match=r"cost_obs_groups: unknown group 'cfrc' \(Ant-v5's "
                                         r"groups: qpos, qvel, cfrc_ext; the actions"):
        parse_obs_groups("Ant-v5", "qpos,cfrc")
    with pytest.raises(ValueError, match=r"cost_obs_groups: ' , ' selects no group"):
        parse_obs_groups("Ant-v5", " , ")
    with pytest.raises(ValueError, match="cost_obs_groups: group 'qpos' given twice"):
        parse_obs_groups("Ant-v5", "qpos,qpos")
    with pytest.raises(ValueError, match="cost_obs_groups: CartPole-v1 has no named "
                                         "observation groups"):
        parse_obs_groups("CartPole-v1", "qpos")
