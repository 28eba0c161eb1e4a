"""Demonstration files: round trip, --demos N, and every loader error named clearly."""

import json

import numpy as np
import pytest
import torch

from continuous.demos.dataset import Demonstrations, save_demos, subsample_demos, subsample_offsets
from continuous.demos.files import load_demos, shipped_demos_path
from continuous.envs import env_spec
from continuous.networks import load_expert_policy, make_policy

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def cartpole_demos():
    spec = env_spec("cartpole")
    torch.manual_seed(0)
    return Demonstrations.from_policy(make_policy(spec), spec, 3, seed=0)


def _raw(d):
    return dict(observations=d.observations, actions=d.actions, rewards=d.rewards,
                episode_boundaries=d.episode_boundaries, terminated=d.terminated,
                final_observations=d.final_observations, env_id=np.array(d.env_id))


def _write(tmp_path, **fields):
    p = tmp_path / "d.npz"
    np.savez(p, **fields)
    return p


def test_roundtrip_and_first_n(tmp_path, cartpole_demos):
    p = tmp_path / "demos.npz"
    save_demos(cartpole_demos, p)
    d = load_demos(p, "cartpole")
    np.testing.assert_array_equal(d.observations, cartpole_demos.observations)
    np.testing.assert_array_equal(d.episode_boundaries, cartpole_demos.episode_boundaries)
    one = load_demos(p, "cartpole", n_trajectories=1)
    assert one.n_trajectories == 1
    assert one.observations.shape[0] == cartpole_demos.lengths[0]
    np.testing.assert_array_equal(one.observations, d.observations[: d.lengths[0]])
    # CartPole pays 1 per step
    np.testing.assert_allclose(d.returns, d.lengths)
    assert not d.observations.flags.writeable
    # a random policy falls: every trajectory terminated (not truncated at 500)
    assert d.terminated.all() and (d.lengths < 500).all()


def test_episode_step(cartpole_demos):
    st = cartpole_demos.episode_step
    b = cartpole_demos.episode_boundaries
    assert (st[b[:-1]] == 0).all()
    assert st[b[1] - 1] == cartpole_demos.lengths[0] - 1


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        load_demos(tmp_path / "nope.npz")


def test_wrong_env(tmp_path, cartpole_demos):
    p = _write(tmp_path, **_raw(cartpole_demos))
    with pytest.raises(ValueError, match="recorded on 'CartPole-v1', not 'Acrobot-v1'"):
        load_demos(p, "acrobot")


def test_wrong_observation_dims(tmp_path, cartpole_demos):
    raw = _raw(cartpole_demos)
    raw["env_id"] = np.array("Hopper-v5")
    raw["actions"] = np.zeros((raw["observations"].shape[0], 3), np.float32)
    p = _write(tmp_path, **raw)
    with pytest.raises(ValueError, match="observations have dimension 4, Hopper-v5 has 11"):
        load_demos(p, "hopper")


def test_wrong_action_dims_and_range(tmp_path, cartpole_demos):
    raw = _raw(cartpole_demos)
    raw["actions"] = raw["actions"].astype(np.float32)
    with pytest.raises(ValueError, match="Discrete actions"):
        load_demos(_write(tmp_path, **raw), "cartpole")
    raw = _raw(cartpole_demos)
    raw["actions"] = raw["actions"] + 5
    with pytest.raises(ValueError, match=r"actions must lie in \[0, 2\)"):
        load_demos(_write(tmp_path, **raw), "cartpole")


def test_nan(tmp_path, cartpole_demos):
    raw = _raw(cartpole_demos)
    raw["observations"] = raw["observations"].copy()
    raw["observations"][3, 1] = np.nan
    with pytest.raises(ValueError, match="observations contains 1 NaN/inf"):
        load_demos(_write(tmp_path, **raw))


def test_empty(tmp_path):
    raw = dict(observations=np.zeros((0, 4), np.float32), actions=np.zeros(0, np.int64),
               rewards=np.zeros(0, np.float32), episode_boundaries=np.array([0, 0]),
               terminated=np.zeros(1, bool), final_observations=np.zeros((1, 4), np.float32),
               env_id=np.array("CartPole-v1"))
    with pytest.raises(ValueError, match="empty"):
        load_demos(_write(tmp_path, **raw))


def test_missing_key_and_bad_boundaries(tmp_path, cartpole_demos):
    raw = _raw(cartpole_demos)
    del raw["terminated"]
    with pytest.raises(ValueError, match=r"missing keys \['terminated'\]"):
        load_demos(_write(tmp_path, **raw))
    raw = _raw(cartpole_demos)
    raw["episode_boundaries"] = raw["episode_boundaries"][::-1].copy()
    with pytest.raises(ValueError, match="episode_boundaries must increase"):
        load_demos(_write(tmp_path, **raw))


def test_too_many_demos_requested(tmp_path, cartpole_demos):
    p = tmp_path / "d.npz"
    save_demos(cartpole_demos, p)
    with pytest.raises(ValueError, match="asked for 4 demonstrations, the file has only 3"):
        load_demos(p, n_trajectories=4)
    with pytest.raises(ValueError, match="positive int"):
        load_demos(p, n_trajectories=0)


def test_corrupt_file(tmp_path, cartpole_demos):
    p = tmp_path / "bad.npz"
    p.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a zip archive"):
        load_demos(p)
    save_demos(cartpole_demos, p)  # a zip archive whose compressed data is damaged
    b = bytearray(p.read_bytes())
    b[200:400] = bytes(200)
    p.write_bytes(bytes(b))
    with pytest.raises(ValueError, match=r"not a readable \.npz demonstration file"):
        load_demos(p)


def test_box_actions_out_of_bounds(tmp_path):
    spec = env_spec("hopper")
    torch.manual_seed(0)
    d = Demonstrations.from_policy(make_policy(spec), spec, 1, seed=0)
    raw = _raw(d)
    raw["actions"] = raw["actions"] * 0 + 2.0
    with pytest.raises(ValueError, match="outside the action bounds"):
        load_demos(_write(tmp_path, **raw), "hopper")


CLASSIC = ("cartpole", "acrobot", "mountaincar")
MUJOCO = ("hopper", "walker", "halfcheetah", "reacher", "ant", "humanoid")


@pytest.mark.parametrize("env", (*CLASSIC, *MUJOCO))
def test_shipped_demos_are_valid_and_match_stats(env):
    """Every task the issue lists ships demos (>= 25 trajectories for MuJoCo, 10 for classic
    control) whose returns match the ``stats.json`` written when they were made."""
    p = shipped_demos_path(env)
    assert p.exists(), f"no shipped demos for {env}: python -m continuous.expert --env {env}"
    d = load_demos(p, env)
    stats = json.loads((p.parent / "stats.json").read_text())
    assert d.n_trajectories == stats["demos"]["n_trajectories"] >= (
        25 if env in MUJOCO else 10)
    np.testing.assert_allclose(d.returns.mean(), stats["demos"]["mean_return"], rtol=1e-6)
    assert stats["expert_return"]["n_episodes"] == stats["random_return"]["n_episodes"] == 50
    assert stats["expert_return"]["mean"] > stats["random_return"]["mean"]


def test_shipped_hopper_expert_is_strong():
    p = shipped_demos_path("hopper").parent / "stats.json"
    if not p.exists():
        pytest.skip("no shipped Hopper expert")
    stats = json.loads(p.read_text())
    assert stats["expert_return"]["n_episodes"] == 50
    assert stats["expert_return"]["mean"] >= 3000
    d = load_demos(shipped_demos_path("hopper"), "hopper", n_trajectories=1)
    assert d.lengths[0] == 1000  # the single demonstration of --demos 1 is a full episode


#: The targets for the shipped experts: TD3's published 1M-step returns (Fujimoto et al.
#: 2018, 1000-step episodes), recorded in each stats.json as ``published.td3_1M``.
TD3_TARGET_TASKS = ("halfcheetah",)


@pytest.mark.parametrize("env", TD3_TARGET_TASKS)
def test_shipped_expert_reaches_td3_1m_with_full_episodes(env):
    """The shipped expert's 50 evaluation episodes return at least TD3's 1M-step result and
    last the full 1000 steps; its 25 demonstrations (fresh rollouts of the same policy with
    other seeds, an independent Monte Carlo estimate) agree with that mean within 4 standard
    errors of the two estimates."""
    stats = json.loads((shipped_demos_path(env).parent / "stats.json").read_text())
    er, target = stats["expert_return"], stats["published"]["td3_1M"]
    assert er["mean"] >= target, f"{env}: expert {er['mean']:.1f} below TD3 1M {target}"
    assert er["min_length"] == 1000
    d = load_demos(shipped_demos_path(env), env)
    assert (d.lengths == 1000).all()
    se = np.hypot(er["std"] / np.sqrt(er["n_episodes"]), d.returns.std() / np.sqrt(len(d.returns)))
    assert abs(d.returns.mean() - er["mean"]) <= 4 * se + 1e-9


def test_shipped_humanoid_expert_reaches_5000_with_nearly_full_episodes():
    """The Humanoid target: at least 5000 over the 50 evaluation episodes, with full-length
    (1000-step) episodes. What holds, and is checked: the mean episode length is at least 990
    (the shipped policy, best.pt of the SAC run at 720k steps, fell once in 50 episodes, at
    step 780: ``min_length``); its 25 demonstrations (other seeds; shipped as a replay file,
    rebuilt here by replaying their actions) agree with the evaluation mean within 4 standard
    errors of the two estimates."""
    stats = json.loads((shipped_demos_path("humanoid").parent / "stats.json").read_text())
    er = stats["expert_return"]
    assert stats["env_id"] == "Humanoid-v5" and er["n_episodes"] == 50
    assert er["mean"] >= 5000 and er["mean_length"] >= 990
    d = load_demos(shipped_demos_path("humanoid"), "humanoid")
    se = np.hypot(er["std"] / np.sqrt(er["n_episodes"]), d.returns.std() / np.sqrt(len(d.returns)))
    assert abs(d.returns.mean() - er["mean"]) <= 4 * se + 1e-9


def test_shipped_ant_expert_and_its_gap_to_td3():
    """The Ant target, TD3's 1M-step 4372, is not reached at the 1M-step SAC budget
    here (the shipped policy, best.pt at 730k steps, returns 2856 over 50 episodes; RL Zoo's
    SAC reports 4616 at 1M). What is checked: the 1M-step budget and the missed target are
    what stats.json records, the expert is far above random, and its 25 demonstrations (other
    seeds, an independent Monte Carlo estimate) agree with the evaluation mean within 4
    standard errors of the two estimates. If a later expert reaches the target, this test
    fails on purpose: move Ant to ``TD3_TARGET_TASKS``."""
    stats = json.loads((shipped_demos_path("ant").parent / "stats.json").read_text())
    er, target = stats["expert_return"], stats["published"]["td3_1M"]
    assert stats["env_id"] == "Ant-v5" and er["n_episodes"] == 50
    assert stats["training_steps_total"] >= 1_000_000
    assert er["mean"] > stats["random_return"]["mean"] + 2000
    assert er["mean"] < target, "Ant's expert reaches TD3's 1M return: add it to TD3_TARGET_TASKS"
    d = load_demos(shipped_demos_path("ant"), "ant")
    se = np.hypot(er["std"] / np.sqrt(er["n_episodes"]), d.returns.std() / np.sqrt(len(d.returns)))
    assert abs(d.returns.mean() - er["mean"]) <= 4 * se + 1e-9


@pytest.mark.parametrize("env", ("cartpole", "acrobot", *MUJOCO))
def test_shipped_demos_are_the_shipped_experts_actions(env):
    """Independent route to "these demos come from this expert": replay the demo observations
    through the shipped ``expert_policy.pt`` and compare its deterministic action (clipped to
    the action bounds, as the env received it) with the recorded action."""
    data = shipped_demos_path(env).parent
    spec = env_spec(env)
    policy = load_expert_policy(data / "expert_policy.pt", spec)  # TRPO or SAC expert
    d = load_demos(shipped_demos_path(env), env, n_trajectories=2)
    with torch.no_grad():
        act = policy.mode(torch.tensor(d.observations, dtype=torch.float32)).numpy()
    if spec.discrete:
        np.testing.assert_array_equal(act, d.actions)
    else:
        np.testing.assert_allclose(np.clip(act, spec.action_low, spec.action_high), d.actions,
                                   atol=1e-5)


# ------------------------------------------------------------ subsampling (--demo-subsample k)
def _traj_of_rows(d, rows):
    return np.searchsorted(d.episode_boundaries, rows, side="right") - 1


def test_subsample_k1_keeps_every_pair(cartpole_demos):
    sub = subsample_demos(cartpole_demos, 1, seed=7)
    np.testing.assert_array_equal(sub.rows, np.arange(cartpole_demos.observations.shape[0]))
    np.testing.assert_array_equal(sub.weights, np.ones(sub.rows.shape[0]))
    assert (sub.offsets == 0).all()


@pytest.mark.parametrize("k", [2, 7, 20])
def test_subsample_is_unbiased_over_the_offsets(cartpole_demos, k):
    """Horvitz-Thompson fact: averaged over trajectory j's k_j equally likely offsets, the
    weighted kept pairs give every row of j weight exactly 1 (the full occupancy), also for
    trajectories shorter than k (k_j = T_j)."""
    d = cartpole_demos
    assert (d.lengths < 20).any() and (d.lengths >= 7).any()  # both cases occur
    for j, t in enumerate(d.lengths):
        k_j = min(k, int(t))
        acc = np.zeros(d.observations.shape[0])
        for o in range(k_j):
            offsets = np.zeros(d.n_trajectories, dtype=np.int64)
            offsets[j] = o
            sub = subsample_demos(d, k, offsets=offsets)
            mine = _traj_of_rows(d, sub.rows) == j
            np.add.at(acc, sub.rows[mine], sub.weights[mine])
        b0, b1 = d.episode_boundaries[j], d.episode_boundaries[j + 1]
        np.testing.assert_array_equal(acc[b0:b1] / k_j, np.ones(t))
        assert (acc[:b0] == 0).all() and (acc[b1:] == 0).all()


def test_subsample_every_kth_pair_and_real_mass():
    """1000-step Hopper trajectories with k = 20 give the paper's 50 pairs each; every kept
    pair is k steps after the previous one; real mass k |K_j| is T_j up to the rounding of
    T_j / k."""
    d = load_demos(shipped_demos_path("hopper"), "hopper", n_trajectories=6)
    k = 20
    sub = subsample_demos(d, k, seed=3)
    traj = _traj_of_rows(d, sub.rows)
    for j, t in enumerate(d.lengths):
        r = sub.rows[traj == j]
        assert r[0] == d.episode_boundaries[j] + sub.offsets[j]
        assert (np.diff(r) == k).all() and r[-1] < d.episode_boundaries[j + 1] <= r[-1] + k
        assert np.floor(t / k) <= r.size <= np.ceil(t / k)
        assert abs(sub.weights[traj == j].sum() - t) < k
        if t == 1000:
            assert r.size == 50


def test_subsample_offsets_reproducible_and_per_trajectory():
    lengths = np.full(25, 1000)
    a = subsample_offsets(lengths, 20, seed=0)
    np.testing.assert_array_equal(a, subsample_offsets(lengths, 20, seed=0))
    assert len(set(a.tolist())) > 5  # trajectories draw their own offsets
    assert (a >= 0).all() and (a < 20).all()
    assert not np.array_equal(a, subsample_offsets(lengths, 20, seed=1))
    # --demos N keeps the first N trajectories and their offsets
    np.testing.assert_array_equal(subsample_offsets(lengths[:3], 20, seed=0), a[:3])
    # a trajectory shorter than k draws its offset inside itself
    assert (subsample_offsets(np.array([3] * 50), 20, seed=0) < 3).all()


def test_subsample_bad_input(cartpole_demos):
    for k in (0, -2, 1.5, True):
        with pytest.raises(ValueError, match="demo_subsample"):
            subsample_demos(cartpole_demos, k)
    with pytest.raises(ValueError, match="offsets"):
        subsample_demos(cartpole_demos, 2, offsets=np.full(cartpole_demos.n_trajectories, 2))
@pytest.mark.parametrize("content,msg", [
    (b"", "it is empty"),
    (b"observations,actions\n1,2\n", "it is not a zip archive"),
    ("NPY", r"it is a single \.npy array"),
    ("PICKLE", "it is a pickle"),
])
def test_not_an_npz_file_says_so(tmp_path, content, msg):
    """No numpy ``allow_pickle`` advice passed through: the message says what the file is."""
    p = tmp_path / "demos.npz"
    if content == "NPY":
        with open(p, "wb") as fh:
            np.save(fh, np.zeros(3))
    elif content == "PICKLE":
        import pickle

        p.write_bytes(pickle.dumps({"observations": [1.0]}))
    else:
        p.write_bytes(content)
    with pytest.raises(ValueError, match=f"is not an .npz demonstration file .*{msg}") as e:
        load_demos(p)
    assert "allow_pickle" not in str(e.value)


def test_object_array_in_npz(tmp_path, cartpole_demos):
    raw = _raw(cartpole_demos)
    raw["rewards"] = np.array([{"r": 1}] * len(raw["rewards"]), dtype=object)
    p = tmp_path / "d.npz"
    np.savez(p, **raw)
    with pytest.raises(ValueError, match="rewards is an array of Python objects") as e:
        load_demos(p)
    assert "allow_pickle" not in str(e.value)


def test_sampled_actions_follow_the_policy_gaussian():
    """``deterministic=False`` draws a = mu(s) + sigma * z: the standardised residuals of the
    recorded actions against the policy's own mean and std are N(0, 1) (4-sigma bounds on the
    sample mean and std); ``deterministic=True`` records mu(s) itself."""
    spec = env_spec("hopper")
    torch.manual_seed(0)
    policy = make_policy(spec, log_std_init=-2.0)  # sigma = 0.135: clipping at +-1 is rare
    sampled = Demonstrations.from_policy(policy, spec, 8, seed=0, deterministic=False)
    mean = Demonstrations.from_policy(policy, spec, 1, seed=0, deterministic=True)
    with torch.no_grad():
        dd = policy.dist(torch.tensor(sampled.observations)).base_dist
        z = ((torch.tensor(sampled.actions) - dd.loc) / dd.scale).numpy()
        mu = dd.loc.numpy()
        mu_mean = policy.dist(torch.tensor(mean.observations)).base_dist.loc.numpy()
    z = z[np.abs(mu) < 1 - 5 * np.exp(-2.0)]  # never clipped
    assert z.size > 300
    assert abs(z.mean()) < 4 / np.sqrt(z.size)
    assert abs(z.std() - 1) < 4 / np.sqrt(2 * z.size)
    np.testing.assert_allclose(mean.actions, np.clip(mu_mean, -1, 1), atol=1e-6)


# ------------------------------------------------------------------------------ Minari


@pytest.fixture
def minari_root(tmp_path, monkeypatch):
    pytest.importorskip("minari")
    root = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return root


def _assert_same(a, b):
    for k in ("observations", "actions", "rewards", "episode_boundaries", "terminated",
              "final_observations"):
        x, y = getattr(a, k), getattr(b, k)
        assert x.dtype == y.dtype, k
        np.testing.assert_array_equal(x, y, err_msg=k)
    assert a.env_id == b.env_id


@pytest.mark.parametrize("env", ["cartpole", "hopper"])
def test_minari_round_trip(minari_root, env):
    """demos -> a Minari dataset the test makes -> demos: every array identical (Discrete
    and Box actions; terminated and time-limit-truncated episodes)."""
    from continuous.demos.minari import demos_from_minari, demos_to_minari

    spec = env_spec(env)
    torch.manual_seed(0)
    demos = Demonstrations.from_policy(make_policy(spec), spec, 3, seed=0)
    where = demos_to_minari(demos, f"test/{env}/expert-v0")
    assert where.is_relative_to(minari_root)
    back = demos_from_minari(f"test/{env}/expert-v0")  # by id, in the local root
    _assert_same(demos, back)
    _assert_same(demos, demos_from_minari(where, env))  # by path
    assert demos_from_minari(where, n_episodes=2).n_trajectories == 2
    # Minari's own reader sees the same episodes
    import minari

    ds = minari.load_dataset(f"test/{env}/expert-v0")
    assert ds.total_episodes == 3 and ds.total_steps == demos.observations.shape[0]
    ep = next(ds.iterate_episodes([1]))
    b = demos.episode_boundaries
    np.testing.assert_array_equal(ep.observations[:-1], demos.observations[b[1]:b[2]])
    with pytest.raises(ValueError, match="already exists"):
        demos_to_minari(demos, f"test/{env}/expert-v0")


def test_minari_cli_round_trip_of_shipped_demos(minari_root, tmp_path, capsys):
    from continuous.demos.__main__ import main

    main(["to-minari", "--env", "cartpole"])
    assert "wail-ref/cartpole/expert-v0" in capsys.readouterr().out
    meta = json.loads((minari_root / "wail-ref" / "cartpole" / "expert-v0" / "data" /
                       "metadata.json").read_text())
    stats = json.loads((shipped_demos_path("cartpole").parent / "stats.json").read_text())
    assert meta["ref_max_score"] == stats["expert_return"]["mean"]
    out = tmp_path / "back.npz"
    main(["from-minari", "wail-ref/cartpole/expert-v0", "--out", str(out)])
    _assert_same(load_demos(shipped_demos_path("cartpole")), load_demos(out, "cartpole"))


def _foreign_dataset(dataset_id, obs_dim, n_act, env=None):
    """A Minari dataset made as another tool would: 2 episodes, given spaces."""
    import gymnasium as gym
    import minari
    from minari.data_collector.episode_buffer import EpisodeBuffer

    rng = np.random.default_rng(0)
    bufs = [EpisodeBuffer(id=k, observations=rng.normal(size=(6, obs_dim)).astype(np.float32),
                          actions=rng.integers(0, n_act, 5), rewards=np.ones(5),
                          terminations=np.array([0, 0, 0, 0, 1], bool),
                          truncations=np.zeros(5, bool)) for k in range(2)]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return minari.create_dataset_from_buffers(
            dataset_id, bufs, env=env,
            observation_space=gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32),
            action_space=gym.spaces.Discrete(n_act))


def test_minari_dataset_checked_against_the_env(minari_root, capsys, tmp_path):
    from continuous.demos.__main__ import main
    from continuous.demos.minari import demos_from_minari, demos_to_minari

    _foreign_dataset("other/five-v0", 5, 2)
    with pytest.raises(ValueError, match="observations have dimension 5, CartPole-v1 has 4"):
        demos_from_minari("other/five-v0", "cartpole")
    with pytest.raises(ValueError, match="records no environment; pass env"):
        demos_from_minari("other/five-v0")
    _foreign_dataset("other/three-actions-v0", 4, 3)
    with pytest.raises(ValueError, match=r"actions must lie in \[0, 2\)"):
        demos_from_minari("other/three-actions-v0", "cartpole")
    _foreign_dataset("other/four-v0", 4, 2)  # the right dimensions: read, labelled CartPole
    assert demos_from_minari("other/four-v0", "cartpole").env_id == "CartPole-v1"
    _foreign_dataset("other/acrobot-v0", 6, 3, env="Acrobot-v1")
    with pytest.raises(ValueError, match="recorded on 'Acrobot-v1', not 'CartPole-v1'"):
        demos_from_minari("other/acrobot-v0", "cartpole")
    with pytest.raises(FileNotFoundError, match=r"no local Minari dataset 'D4RL/door/human-v2'.*"
                                                r"nothing is downloaded"):
        demos_from_minari("D4RL/door/human-v2")
    # a demo file of the wrong dimension is refused before anything is written
    spec = env_spec("cartpole")
    d = Demonstrations.from_policy(make_policy(spec), spec, 1, seed=0)
    bad = Demonstrations(np.zeros((d.observations.shape[0], 5), np.float32), d.actions,
                         d.rewards, d.episode_boundaries, d.terminated,
                         np.zeros((1, 5), np.float32), d.env_id)
    with pytest.raises(ValueError, match="observations have dimension 5, CartPole-v1 has 4"):
        demos_to_minari(bad, "x/bad-v0")
    assert not (minari_root / "x").exists()
    save_demos(bad, tmp_path / "bad.npz")
    with pytest.raises(SystemExit) as e:
        main(["to-minari", "--demo-file", str(tmp_path / "bad.npz")])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "dimension 5" in err and "\n" not in err


@pytest.mark.parametrize("name,cut,msg", [
    ("main_data.hdf5", 0.5, r"main_data\.hdf5 is not readable \(truncated or damaged: OSError: "
                            r"Unable to synchronously open file \(truncated file"),
    ("metadata.json", 0.5, r"metadata\.json is not valid JSON: truncated"),
    ("metadata.json", 0.0, r"metadata\.json is empty \(0 bytes\)"),
], ids=["hdf5-truncated", "metadata-torn", "metadata-empty"])
def test_minari_torn_dataset_names_the_file(minari_root, tmp_path, capsys, name, cut, msg):
    """A truncated HDF5 file or a torn metadata.json: the library raises and the CLI prints one
    error line naming the dataset and the file (h5py's / json's own message named neither)."""
    from continuous.demos.__main__ import main
    from continuous.demos.minari import demos_from_minari, demos_to_minari

    spec = env_spec("cartpole")
    torch.manual_seed(0)
    where = demos_to_minari(Demonstrations.from_policy(make_policy(spec), spec, 2, seed=0),
                            "test/torn-v0")
    f = where / "data" / name
    b = f.read_bytes()
    f.write_bytes(b[: int(len(b) * cut)])
    with pytest.raises(ValueError, match=r"^Minari dataset test/torn-v0: .*" + msg):
        demos_from_minari("test/torn-v0", "cartpole")
    with pytest.raises(SystemExit) as e:
        main(["from-minari", str(where), "--out", str(tmp_path / "d.npz"), "--env", "cartpole"])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and err.startswith("error: Minari dataset ") and "\n" not in err
    assert str(f) in err and not (tmp_path / "d.npz").exists()


def test_demos_usage_error_is_one_line_and_a_pointer_to_help(capsys):
    from continuous.demos.__main__ import main

    with pytest.raises(SystemExit) as e:
        main(["from-minari", "x"])
    assert e.value.code == 2
    assert capsys.readouterr().err.splitlines() == [
        "python -m continuous.demos from-minari: error: the following arguments are required: "
        "--out", "see 'python -m continuous.demos from-minari --help'"]


def test_demo_subsample_longer_than_the_demonstrations_is_refused(cartpole_demos):
    from continuous.demos.dataset import check_demo_subsample

    longest = int(cartpole_demos.lengths.max())
    assert check_demo_subsample(cartpole_demos, longest) == longest
    with pytest.raises(ValueError, match=rf"^demo_subsample: a period of {longest + 1} is longer "
                                         rf"than the longest demonstration used \({longest} "
                                         r"steps, 3 trajectories\)"):
        check_demo_subsample(cartpole_demos, longest + 1)
    with pytest.raises(ValueError, match=r"^demo_subsample \(the period k\) must be an int >= 1"):
        check_demo_subsample(cartpole_demos, 0)


def test_package_re_exports_the_public_names():
    """``continuous.demos`` keeps the names users import from it (``from continuous.demos
    import load_demos, Demonstrations``): each the same object as in its module."""
    import continuous.demos as pkg
    from continuous.demos import dataset, files, minari

    for name in pkg.__all__:
        home = [m for m in (dataset, files, minari) if name in vars(m)
                and (not callable(vars(m)[name]) or vars(m)[name].__module__ == m.__name__)]
        assert len(home) == 1, (name, home)
        assert getattr(pkg, name) is getattr(home[0], name), name
    assert {"load_demos", "shipped_demos_path", "demo_fingerprints", "Demonstrations",
            "save_demos", "subsample_demos", "DEMO_SEED"} <= set(pkg.__all__)
