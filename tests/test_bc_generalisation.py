"""studies/bc_generalisation.py: the relative error against its formula, the nearest-neighbour
predictor against scipy's KD-tree, the pair sets of one run partition the shipped pairs, and a
"BC policy" that is the expert itself has no error on any set."""

import dataclasses
import json

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from continuous.demos.files import load_demos, shipped_demos_path
from continuous.envs import env_spec
from continuous.networks import make_policy
from continuous.rl.rollout import env_action
from continuous.train import TrainConfig
from studies.bc_generalisation import (
    find_runs,
    mean_action,
    measure_run,
    nearest_neighbour_actions,
    relative_error,
)
from studies.bc_protocol import shipped_expert


def test_relative_error_is_the_mean_squared_error_over_the_variance():
    rng = np.random.default_rng(0)
    p, t = rng.normal(size=(7, 3)), rng.normal(size=(7, 3))
    by_hand = sum((p[i, j] - t[i, j]) ** 2 for i in range(7) for j in range(3)) / 21 / 0.5
    assert relative_error(p, t, 0.5) == pytest.approx(by_hand, rel=1e-12)
    assert relative_error(p[:0], t[:0], 0.5) is None
    with pytest.raises(ValueError, match="one shape"):
        relative_error(p, t[:, :2], 0.5)


def test_nearest_neighbour_matches_a_kd_tree_on_standardised_states():
    rng = np.random.default_rng(1)
    train = rng.normal(size=(300, 5)) * np.array([1.0, 10.0, 0.1, 3.0, 1.0]) + 2.0
    acts = rng.normal(size=(300, 2))
    query = rng.normal(size=(501, 5)) * 3.0
    got = nearest_neighbour_actions(train, acts, query, chunk=64)  # several chunks
    mu, sd = train.mean(0), train.std(0)
    _, idx = cKDTree((train - mu) / sd).query((query - mu) / sd)
    np.testing.assert_array_equal(got, acts[idx])


def _run_dir(tmp_path, state_dict, demos=2, k=20, seed=3):
    cfg = TrainConfig(env="hopper", algo="bc", demos=demos, seed=seed, demo_subsample=k)
    d = tmp_path / f"hopper__bc__d{demos}__s{seed}"
    d.mkdir()
    (d / "config.json").write_text(json.dumps({"config": dataclasses.asdict(cfg)}))
    (d / "results.json").write_text(json.dumps({"normalized_score": 0.5}))
    torch.save({"policy": state_dict}, d / "final_model.pt")
    return d


def _shipped():
    return load_demos(shipped_demos_path("hopper"), env_spec("hopper")), shipped_expert("hopper")


def test_the_expert_as_its_own_bc_policy_has_no_error(tmp_path):
    shipped, expert = _shipped()
    r = measure_run(_run_dir(tmp_path, expert.state_dict()), shipped, expert, episodes=1,
                    env_seed=0)
    for name, e in r["errors"].items():
        assert e is not None and e < 1e-10, name
    assert r["on_policy_episode_length"] > 100  # the expert stays up


def test_the_pair_sets_partition_the_shipped_pairs(tmp_path):
    shipped, expert = _shipped()
    spec = env_spec("hopper")
    torch.manual_seed(0)
    pol = make_policy(spec)
    with torch.no_grad():
        pol.mean_net[-1].weight.normal_()  # a policy far from the expert
    r = measure_run(_run_dir(tmp_path, pol.state_dict()), shipped, expert, episodes=1,
                    env_seed=0)
    lengths = shipped.lengths
    n_used = int(lengths[:2].sum())
    n_train = r["train_pairs"]
    assert n_train == pytest.approx(n_used / 20, abs=2)  # one pair in 20 of 2 trajectories
    e = r["errors"]
    direct = relative_error(mean_action(pol, shipped.observations, spec),
                            env_action(spec, np.asarray(shipped.actions)), r["action_var"])
    pooled = (n_train * e["train"] + (n_used - n_train) * e["held_out_same"]
              + (len(shipped.actions) - n_used) * e["held_out_other"]) / len(shipped.actions)
    assert pooled == pytest.approx(direct, rel=1e-9)
    assert r["nearest_neighbour"]["held_out_same"] > 0


def test_find_runs_keeps_finished_bc_runs_on_the_shipped_demonstrations(tmp_path):
    _, expert = _shipped()
    res = tmp_path / "results"
    (res / "x_runs").mkdir(parents=True)
    keep = _run_dir(res / "x_runs", expert.state_dict())
    other = _run_dir(res / "x_runs", expert.state_dict(), seed=4)
    cfg = json.loads((other / "config.json").read_text())
    cfg["config"]["demo_file"] = "elsewhere/demos.npz"
    (other / "config.json").write_text(json.dumps(cfg))
    unfinished = _run_dir(res / "x_runs", expert.state_dict(), seed=5)
    (unfinished / "final_model.pt").unlink()
    assert find_runs(res) == [keep]
    assert find_runs(res, {"walker"}) == []


@pytest.mark.parametrize("argv, msg", [
    (["--tasks", "foo"], "--tasks: unknown env 'foo'"),
    (["--tasks", ","], "--tasks must name at least one task"),
    (["--episodes", "0"], "--episodes must be >= 1"),
])
def test_cli_bad_arguments_end_in_one_error_line(argv, msg):
    import studies.bc_generalisation as bg

    with pytest.raises(SystemExit, match=msg):
        bg.main(argv)
