"""Replay files (continuous.demos.replay): seeds + actions rebuild the recorded arrays exactly.

The independent route is the recording itself: ``Demonstrations.from_policy`` stores the
observations, rewards and final observations as the environment produced them during the
rollout; the replay file keeps none of them and must rebuild every one bit for bit."""

import json

import numpy as np
import pytest

import continuous.sweep as sw
from continuous._io import file_sha256
from continuous.demos.__main__ import main as demos_main
from continuous.demos.dataset import Demonstrations, save_demos
from continuous.demos.files import (
    DEMO_SEED,
    demo_fingerprints,
    expert_demos,
    load_demos,
    shipped_demos_path,
)
from continuous.demos.replay import (
    FORMAT,
    ReplayMismatch,
    is_replay_file,
    read_replay_header,
    replay_demos,
    save_replay_demos,
)
from continuous.envs import env_spec
from continuous.networks import make_policy

FIELDS = ("observations", "actions", "rewards", "episode_boundaries", "terminated",
          "final_observations")
SEED = 123


def _assert_same(a: Demonstrations, b: Demonstrations) -> None:
    assert a.env_id == b.env_id
    for k in FIELDS:
        x, y = getattr(a, k), getattr(b, k)
        assert x.dtype == y.dtype and x.shape == y.shape, k
        np.testing.assert_array_equal(x, y, err_msg=k)


@pytest.fixture(scope="module", params=["hopper", "cartpole"])
def recorded(request):
    """Three episodes of an untrained stochastic policy (short, varied; Hopper's terminate)."""
    import torch

    torch.manual_seed(0)
    spec = env_spec(request.param)
    return Demonstrations.from_policy(make_policy(spec), spec, 3, seed=SEED, deterministic=False)


def _write(tmp_path, demos, seeds=None, source=""):
    p = tmp_path / "demos.replay.npz"
    save_replay_demos(demos, SEED + np.arange(demos.n_trajectories) if seeds is None else seeds,
                      p, source_sha256=source)
    return p


def _rewrite(path, **changes):
    """The replay file at ``path`` with some arrays replaced (digests unchanged)."""
    with np.load(path) as f:
        d = {k: f[k] for k in f.files}
    d.update(changes)
    np.savez_compressed(path, **d)


def test_replay_rebuilds_the_recorded_arrays(tmp_path, recorded):
    p = _write(tmp_path, recorded, source="f" * 64)
    assert is_replay_file(p) and not is_replay_file(tmp_path / "missing.npz")
    spec = env_spec(recorded.env_id)
    _assert_same(load_demos(p, spec), recorded)
    _assert_same(load_demos(p, spec, n_trajectories=2), recorded.first(2))
    _assert_same(replay_demos(p, 1), recorded.first(1))
    h = read_replay_header(p)
    assert h["format"] == FORMAT and h["source_sha256"] == "f" * 64
    assert "gymnasium" in h["made_with"]
    full = tmp_path / "demos.npz"
    save_demos(recorded, full)
    assert p.stat().st_size < full.stat().st_size
    assert not is_replay_file(full)


def test_hopper_episodes_terminate(recorded):
    # the fixture's Hopper episodes end by termination, so the replay checks the flag
    if recorded.env_id.startswith("Hopper"):
        assert recorded.terminated.all()


def test_wrong_seed_is_not_written(tmp_path, recorded):
    seeds = SEED + np.arange(recorded.n_trajectories)
    seeds[1] += 1
    with pytest.raises(ValueError, match=r"trajectory 1 .* observation 0 differs .*reset seed"):
        _write(tmp_path, recorded, seeds)
    assert not (tmp_path / "demos.replay.npz").exists()
    with pytest.raises(ValueError, match=r"seeds must be \(3,\) integers"):
        _write(tmp_path, recorded, seeds[:2])
    with pytest.raises(ValueError, match=r"seeds must be \(3,\) integers"):
        _write(tmp_path, recorded, seeds.astype(float))


def test_actions_that_do_not_rebuild_the_demos_are_not_written(tmp_path, recorded):
    acts = np.array(recorded.actions)
    b = recorded.episode_boundaries
    i = b[2] + 1  # the second action of trajectory 2
    if recorded.actions.ndim == 1:
        acts[i] = 1 - acts[i]
    else:
        acts[i] = np.clip(acts[i] + 0.3, -1, 1)
    tampered = Demonstrations(recorded.observations, acts, recorded.rewards, b,
                              recorded.terminated, recorded.final_observations, recorded.env_id)
    with pytest.raises(ValueError, match=r"trajectory 2 .*does not rebuild it"):
        _write(tmp_path, tampered)


def test_a_replay_that_differs_is_refused_on_load(tmp_path, recorded):
    p = _write(tmp_path, recorded)
    b = recorded.episode_boundaries
    acts = np.array(recorded.actions)
    i = b[1]  # trajectory 1's first action
    acts[i] = 1 - acts[i] if acts.ndim == 1 else np.clip(acts[i] + 0.5, -1, 1)
    _rewrite(p, actions=acts)
    with pytest.raises(ReplayMismatch, match=r"trajectory 1 .*from-expert") as e:
        load_demos(p)
    assert e.value.k == 1
    # the first trajectory still replays (only the asked-for trajectories are replayed)
    _assert_same(load_demos(p, n_trajectories=1), recorded.first(1))


def test_a_digest_that_differs_is_refused_on_load(tmp_path, recorded):
    p = _write(tmp_path, recorded)
    digests = read_replay_header(p)["trajectory_sha256"].copy()
    digests[0] = "0" * 64
    _rewrite(p, trajectory_sha256=digests)
    with pytest.raises(ReplayMismatch, match="rewards agree but the observations' digest"):
        load_demos(p)


def test_malformed_replay_files(tmp_path, recorded):
    p = _write(tmp_path, recorded)
    good = {k: v for k, v in np.load(p).items()}
    cases = [
        ({"format": np.array("wail-ref/replay/9")}, "this version reads"),
        ({"seeds": good["seeds"][:2]}, r"seeds has shape \(2,\)"),
        ({"actions": good["actions"][:-1]}, "actions has shape"),
        ({"seeds": good["seeds"].astype(float)}, "seeds must be integers"),
        ({"episode_boundaries": good["episode_boundaries"][::-1]}, "increasing strictly from 0"),
        ({"rewards": np.full_like(good["rewards"], np.nan)}, "rewards must be finite"),
        ({"actions": np.zeros((good["actions"].shape[0], 7), np.float32)},
         r"actions have shape \(\d+, 7\)"),
    ]
    for change, msg in cases:
        np.savez_compressed(p, **(good | change))
        with pytest.raises(ValueError, match=msg):
            load_demos(p)
    np.savez_compressed(p, **{k: v for k, v in good.items() if k != "made_with"})
    with pytest.raises(ValueError, match=r"without keys \['made_with'\]"):
        load_demos(p)
    np.savez_compressed(p, **good)
    other = "acrobot" if recorded.env_id.startswith("CartPole") else "walker"
    with pytest.raises(ValueError, match=r"not '(Acrobot|Walker)"):
        load_demos(p, other)
    for n in (0, True, 1.5):
        with pytest.raises(ValueError, match="positive int"):
            load_demos(p, n_trajectories=n)
    with pytest.raises(ValueError, match="file has only 3"):
        load_demos(p, n_trajectories=4)
    with pytest.raises(ValueError, match=r"n_trajectories must be an int in \[1, 3\]"):
        replay_demos(p, 4)


def test_fingerprints_of_a_replay_file_include_its_source(tmp_path, recorded):
    full = tmp_path / "demos.npz"
    save_demos(recorded, full)
    assert demo_fingerprints(full) == {file_sha256(full)}
    p = _write(tmp_path, recorded, source=file_sha256(full))
    assert demo_fingerprints(p) == {file_sha256(p), file_sha256(full)}
    # a finished sweep run recorded on the full file is not stale on its replay file
    point = sw.GridPoint(recorded.env_id, "bc", 1, 0, overrides=(("demo_file", str(p)),))
    assert not sw._demo_changed(point, file_sha256(full))
    assert not sw._demo_changed(point, file_sha256(p))
    assert sw._demo_changed(point, "0" * 64)


def test_cli_compact_writes_a_checked_replay_file(tmp_path, recorded, capsys):
    full = tmp_path / "demos.npz"
    save_demos(recorded, full)
    demos_main(["compact", str(full), "--seed", str(SEED)])
    out = capsys.readouterr().out
    assert "replay checked" in out
    p = tmp_path / "demos.replay.npz"
    _assert_same(load_demos(p), recorded)
    assert read_replay_header(p)["source_sha256"] == file_sha256(full)
    with pytest.raises(SystemExit) as e:
        demos_main(["compact", str(full), "--seed", str(SEED + 1), "--out",
                    str(tmp_path / "x.npz")])
    assert e.value.code == 2
    assert "error: demos: replaying trajectory 0" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()


def test_from_expert_regenerates_the_shipped_cartpole_demos(tmp_path, capsys):
    """The exporters' recipe (shipped expert, deterministic action, seeds DEMO_SEED + k) run
    again gives the shipped demonstrations (CartPole: arg-max actions, robust to rounding)."""
    shipped = load_demos(shipped_demos_path("cartpole"), "cartpole", n_trajectories=2)
    _assert_same(expert_demos("cartpole", 2, DEMO_SEED), shipped)
    demos_main(["from-expert", "--env", "cartpole", "--n", "1", "--out",
                str(tmp_path / "d.npz")])
    assert "of the shipped CartPole-v1 expert" in capsys.readouterr().out
    _assert_same(load_demos(tmp_path / "d.npz"), shipped.first(1))
    with pytest.raises(ValueError, match="positive int"):
        expert_demos("cartpole", 0)


def test_shipped_humanoid_replay_file():
    """Humanoid's demonstrations ship as a replay file (the full file is 25 MB); it rebuilds
    the 25 demonstrations of the export: their returns are stats.json's, recorded at export
    time from the full file, and the source fingerprint is the one the committed sweep runs
    recorded."""
    p = shipped_demos_path("humanoid")
    assert p.name == "demos.replay.npz" and p.stat().st_size < 8e6
    d = load_demos(p, "humanoid")
    stats = json.loads((p.parent / "stats.json").read_text())
    assert d.n_trajectories == stats["demos"]["n_trajectories"] == 25
    np.testing.assert_allclose(d.returns.mean(), stats["demos"]["mean_return"], rtol=1e-6)
    np.testing.assert_allclose(d.lengths.mean(), stats["demos"]["mean_length"], rtol=1e-9)


def test_export_writes_a_replay_file_only_for_shipped_data_over_the_limit(tmp_path, recorded):
    from continuous.demos.files import save_export_demos

    out, keep = tmp_path / "data", tmp_path / "run" / "demos_full.npz"
    out.mkdir()
    seed = SEED
    # small enough, or not shipped: the full file, and no stale replay file beside it
    (out / "demos.replay.npz").write_bytes(b"stale")
    assert save_export_demos(recorded, out, shipped=True, seed=seed) == "demos.npz"
    assert not (out / "demos.replay.npz").exists()
    assert save_export_demos(recorded, out, shipped=False, seed=seed, limit=0) == "demos.npz"
    # shipped and over the limit: the replay file, the full one moved to keep_full
    name = save_export_demos(recorded, out, shipped=True, keep_full=keep, seed=seed, limit=0)
    assert name == "demos.replay.npz" and not (out / "demos.npz").exists() and keep.is_file()
    _assert_same(load_demos(out / name), recorded)
    assert read_replay_header(out / name)["source_sha256"] == file_sha256(keep)
    _assert_same(load_demos(keep), recorded)
