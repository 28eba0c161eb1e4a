"""studies/bc_protocol.py's data helpers: label noise keeps the states and has the stated
standard deviation where no clipping happens; joined demonstrations keep every trajectory."""

import numpy as np
import pytest

from continuous.demos.dataset import Demonstrations
from continuous.envs import env_spec
from studies.bc_protocol import concatenate, noisy_labels


def _demos(lengths, seed=0, env_id="Hopper-v5", obs_dim=11, act_dim=3, scale=0.1):
    rng = np.random.default_rng(seed)
    n = sum(lengths)
    return Demonstrations(rng.normal(size=(n, obs_dim)).astype(np.float32),
                          (scale * rng.normal(size=(n, act_dim))).astype(np.float32),
                          rng.normal(size=n).astype(np.float32),
                          np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
                          np.array([True] * len(lengths)),
                          rng.normal(size=(len(lengths), obs_dim)).astype(np.float32), env_id)


def test_noisy_labels_keep_the_states_and_add_the_stated_noise():
    spec = env_spec("hopper")
    d = _demos([4000, 3000])
    std = np.array([0.05, 0.1, 0.2])
    nd = noisy_labels(d, std, spec, seed=3)
    np.testing.assert_array_equal(nd.observations, d.observations)
    np.testing.assert_array_equal(nd.episode_boundaries, d.episode_boundaries)
    assert nd.actions.min() >= min(spec.action_low) and nd.actions.max() <= max(spec.action_high)
    noise = nd.actions.astype(np.float64) - d.actions
    # |a| <= ~0.5 and 0.2 * 2.5 < 0.5: clipping at +-1 is rare, so the sample std is sigma
    np.testing.assert_allclose(noise.std(0), std, rtol=0.05)
    np.testing.assert_allclose(noise.mean(0), 0.0, atol=4 * std.max() / np.sqrt(len(noise)))
    # the same seed, the same labels; the first rows do not depend on how many follow
    again = noisy_labels(d.first(1), std, spec, seed=3)
    np.testing.assert_array_equal(again.actions, nd.actions[:4000])


def test_noisy_labels_clip_to_the_action_bounds():
    spec = env_spec("hopper")
    d = _demos([500], scale=0.0)
    nd = noisy_labels(d, np.array([5.0, 5.0, 5.0]), spec, seed=0)
    assert np.isclose(np.abs(nd.actions), 1.0).mean() > 0.7


def test_concatenate_keeps_every_trajectory_in_order():
    a, b = _demos([3, 5], seed=1), _demos([4], seed=2)
    c = concatenate(a, b)
    assert c.n_trajectories == 3 and c.lengths.tolist() == [3, 5, 4]
    np.testing.assert_array_equal(c.first(2).observations, a.observations)
    np.testing.assert_array_equal(c.observations[8:], b.observations)
    np.testing.assert_array_equal(c.final_observations[2], b.final_observations[0])
    with pytest.raises(ValueError, match="cannot be joined"):
        concatenate(a, _demos([2], env_id="Walker2d-v5"))


def test_a_cell_of_gails_protocol_runs_end_to_end(monkeypatch):
    # GAIL's protocol (continuous.train --bc-protocol gail) shortened to 40 steps (the benchmark
    # takes 20,000): the split, the kept snapshot and the evaluation of continuous.train on the
    # shipped Hopper demonstrations
    import functools

    import continuous.trainer as trainer_mod
    import studies.bc_protocol as bp
    from continuous.demos.files import load_demos, shipped_demos_path
    from continuous.rl.bc import fit_bc_validated

    monkeypatch.setattr(trainer_mod, "fit_bc_validated",
                        functools.partial(fit_bc_validated, steps=40, eval_every=10))
    demos = load_demos(shipped_demos_path("hopper"), env_spec("hopper"))
    row = bp.run_cell("hopper", "gail", demos, 1, 0)
    assert row["pairs"] == 50 and (row["train_pairs"], row["val_pairs"]) == (35, 15)
    assert row["best_step"] in (0, 10, 20, 30, 40) and row["adam_steps"] == 40
    assert row["best_val_error"] <= row["first_val_error"]
    assert np.isfinite(row["return_mean"]) and row["normalized_score"] is not None


def test_cli_refuses_more_demonstrations_than_the_sampled_set():
    import studies.bc_protocol as bp

    with pytest.raises(SystemExit, match="--demos: at most 50"):
        bp.main(["--demos", "1,60"])


def test_written_noisy_demos_are_the_benchmarks_noisy_set_and_say_how(tmp_path):
    import json

    from continuous.demos.files import load_demos, shipped_demos_path
    from studies.bc_protocol import expert_std, write_noisy_demos

    spec = env_spec("hopper")
    out = write_noisy_demos("hopper", tmp_path / "hopper_noisy_labels", seed=11)
    got = load_demos(out / "demos.npz", spec)
    shipped = load_demos(shipped_demos_path("hopper"), spec)
    np.testing.assert_array_equal(got.observations, shipped.observations)
    np.testing.assert_array_equal(got.actions, noisy_labels(shipped, expert_std("hopper"),
                                                            spec, seed=11).actions)
    st = json.loads((out / "stats.json").read_text())
    assert st["seed"] == 11 and st["n_trajectories"] == shipped.n_trajectories
    assert "--write-demos" in st["command"] and "--sampled-seed 11" in st["command"]


@pytest.mark.parametrize("argv, msg", [
    (["--tasks", "foo"], "unknown env 'foo'"),
    (["--tasks", "halfcheetah"], "no state-independent standard deviation"),
    (["--demos", "1,x"], "invalid literal"),
    (["--demos", "0"], "--demos be >= 1"),
])
def test_cli_bad_arguments_end_in_one_error_line(argv, msg):
    import studies.bc_protocol as bp

    with pytest.raises(SystemExit, match=msg):
        bp.main(argv)
