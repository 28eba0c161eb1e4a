"""continuous.config: a stored configuration that predates a field is read with the value its
run ran on (``VALUES_BEFORE_FIELD``), not with today's default, by every reader of stored
configs; so changing a default cannot re-label an older run."""

from __future__ import annotations

import dataclasses

import pytest

from continuous import config as C


def _old(**over) -> dict:
    """A Hopper WAIL config as a run made before the fields of VALUES_BEFORE_FIELD stored it."""
    d = dataclasses.asdict(C.TrainConfig(env="hopper", algo="wail")) | over
    for k in C.VALUES_BEFORE_FIELD:
        d.pop(k)
    return d


def test_missing_fields_take_the_values_of_older_runs_and_stored_ones_are_kept():
    got = C.stored_config_fields(_old())
    assert {k: got[k] for k in C.VALUES_BEFORE_FIELD} == C.VALUES_BEFORE_FIELD
    kept = C.stored_config_fields(_old() | {"obs_norm_preserve": False})
    assert kept["obs_norm_preserve"] is False


def test_unknown_keys_are_refused_unless_dropped():
    with pytest.raises(TypeError, match="removed_setting"):
        C.stored_config(_old(removed_setting=3))
    assert C.stored_config(_old(removed_setting=3), drop_unknown=True).env == "hopper"
    with pytest.raises(TypeError, match="must be a dict"):
        C.stored_config_fields([("env", "hopper")])


@pytest.fixture
def preserve_differs_from_default(monkeypatch):
    """Make the value older runs ran on differ from today's default, as after a default change:
    a reader that fills missing fields from the defaults then gives the wrong value."""
    default = C.TrainConfig(env="hopper", algo="wail").obs_norm_preserve
    monkeypatch.setitem(C.VALUES_BEFORE_FIELD, "obs_norm_preserve", not default)
    return not default


def test_every_reader_of_stored_configs_uses_the_values_before_the_field(
        preserve_differs_from_default, tmp_path):
    from continuous import sweep
    from report import decisions, policy_step, results_paper

    before = preserve_differs_from_default
    assert C.stored_config(_old()).obs_norm_preserve is before
    assert sweep._comparable(_old())["obs_norm_preserve"] is before
    sig = decisions._signature(_old())
    assert sig[decisions.POLICY_STEP_FIELDS.index("obs_norm_preserve")] is before
    got = results_paper.config_settings(_old())  # a setting, or named by an earlier step
    assert (got.get("obs_norm_preserve") is before
            or C.EARLIER_POLICY_STEPS[got["policy_step"]].get("obs_norm_preserve") is before)
    assert policy_step._setting({}, "obs_norm_preserve") is before


def test_hopper_runs_made_before_the_plain_statistics_default_read_as_the_earlier_step():
    """Hopper's default is now plain statistics updates; a Hopper run stored before the field
    existed ran function-preserving ones and is labelled with that earlier policy step, while
    a run stored with today's defaults is labelled with none."""
    from report import results_paper

    assert C.TrainConfig(env="hopper").obs_norm_preserve is False
    got = results_paper.config_settings(_old())
    assert C.EARLIER_POLICY_STEPS[got["policy_step"]] == {"obs_norm_preserve": True}
    now = dataclasses.asdict(C.TrainConfig(env="hopper", algo="wail"))
    assert results_paper.config_settings(now) == {}
    # Ant's default kept the function-preserving updates: its older runs are today's step
    ant = dataclasses.asdict(C.TrainConfig(env="ant", algo="wail"))
    ant.pop("obs_norm_preserve")
    assert results_paper.config_settings(ant) == {}


@pytest.mark.parametrize("env, algo, over, want", [
    # plain statistics updates (Hopper, Walker2d) from a fresh policy: one rollout's warm-up
    ("hopper", "rl", {"reward_from": "env"}, "one rollout"),
    ("walker", "rl", {"reward_from": "env"}, "one rollout"),
    ("walker", "wail", {"bc_init_epochs": 0}, "one rollout"),
    # BC sets the first statistics from the expert's states: no warm-up (it is refused there)
    ("walker", "wail", {}, 0),
    ("hopper", "gail", {}, 0),
    ("hopper", "bc", {}, 0),
    # function-preserving updates: no warm-up, as in every run before the option
    ("ant", "rl", {"reward_from": "env"}, 0),
    ("halfcheetah", "rl", {"reward_from": "env"}, 0),
    ("cartpole", "wail", {}, 0),
    ("walker", "rl", {"reward_from": "env", "obs_norm_preserve": True}, 0),
    ("ant", "rl", {"reward_from": "env", "obs_norm_preserve": False}, "one rollout"),
    # given: kept
    ("walker", "rl", {"reward_from": "env", "obs_norm_warmup": 0}, 0),
    ("walker", "rl", {"reward_from": "env", "obs_norm_warmup": 64}, 64),
])
def test_the_warm_up_is_one_rollout_exactly_where_plain_updates_start_from_a_fresh_policy(
        env, algo, over, want):
    cfg = C.check_config(C.TrainConfig(env=env, algo=algo, **over))
    assert cfg.obs_norm_warmup == (cfg.steps_per_env if want == "one rollout" else want)


def test_a_stored_run_without_the_warm_up_field_reads_as_no_warm_up():
    """A Walker2d TRPO run stored before obs_norm_warmup existed ran without it, although a
    run from today's defaults takes it."""
    d = dataclasses.asdict(C.TrainConfig(env="walker", algo="rl", reward_from="env",
                                         obs_norm_preserve=False))
    assert d["obs_norm_warmup"] == d["steps_per_env"]
    d.pop("obs_norm_warmup")
    assert C.stored_config(d).obs_norm_warmup == 0
