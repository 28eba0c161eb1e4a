"""The generated results pages under docs/results/ match the JSON they are built from."""

from __future__ import annotations

import json

import pytest

from report import decision_rules, policy_step


@pytest.mark.parametrize("mod, source", [(policy_step, policy_step.SUMMARY),
                                         (decision_rules, decision_rules.SOURCE)])
def test_page_is_current(mod, source):
    page = mod.build_page(json.loads(source.read_text()))
    assert mod.PAGE.read_text() == page, f"run python -m {mod.__name__}"


def test_policy_step_page_states_every_run():
    summary = json.loads(policy_step.SUMMARY.read_text())
    text = policy_step.PAGE.read_text()
    for cells in summary["tasks"].values():
        for c in cells.values():
            for x in c["normalized_score"]:
                assert f"{x:.3f}" in text


def test_policy_step_names_the_label_that_runs_todays_defaults():
    """The page's "ours" row is the label whose settings are the task's TrainConfig defaults:
    on Ant the initial log-std is -0.5 (TASK_DEFAULTS), elsewhere 0; on Hopper the statistics
    updates are plain (obs_norm_preserve False) after a warm-up of one rollout (a run from a
    fresh policy), on HalfCheetah function-preserving without one; a label that differs in any
    setting is not it, and one recorded before obs_norm_preserve existed ran the
    function-preserving updates."""
    # a recorded run's settings hold every field that existed (here: before policy_init,
    # policy_hidden and the observation-normalisation options)
    base = dict(n_envs=16, steps_per_env=128, gamma=0.99, lam=0.95, max_kl=0.01, damping=0.1,
                cg_iters=10, fvp_stride=5, vf_lr=1e-3, vf_epochs=10, vf_minibatch=256)
    cells = {"sb3": {}, "a": {"settings": base | {"log_std_init": 0.0}},
             "b": {"settings": base | {"log_std_init": -0.5}},
             "c": {"settings": base | {"log_std_init": -0.5, "max_kl": 0.02}},
             "d": {"settings": base | {"log_std_init": 0.0, "obs_norm_preserve": False}},
             "e": {"settings": base | {"log_std_init": 0.0, "obs_norm_preserve": False,
                                       "obs_norm_warmup": 128}}}
    assert policy_step.default_label("Ant-v5", cells) == "b"
    assert policy_step.default_label("HalfCheetah-v5", cells) == "a"
    assert policy_step.default_label("Hopper-v5", cells) == "e"
    del cells["e"]  # plain updates without the warm-up are not today's defaults for TRPO
    assert policy_step.default_label("Hopper-v5", cells) is None
    del cells["a"]
    assert policy_step.default_label("HalfCheetah-v5", cells) is None
    # a run recorded before policy_init / policy_hidden existed ran their defaults; one that
    # sets sb3's initialisation is not today's defaults
    cells = {"a_orthogonal": {"settings": base | {"log_std_init": 0.0,
                                                   "policy_init": "orthogonal"}},
             "z": {"settings": base | {"log_std_init": 0.0}}}
    assert policy_step.default_label("HalfCheetah-v5", cells) == "z"


def test_policy_step_reads_a_change_against_its_base_label_on_the_same_seeds():
    def cell(scores, seeds):
        return {"seeds": seeds, "normalized_score": scores, "settings": {}, "curves": [],
                "steps_per_s_mean": 1.0}
    tasks = {"Ant-v5": {"fast_logstd-0.5": cell([0.7, 0.8, 0.9], [0, 1, 2]),
                        "fast_logstd-0.5_orthogonal": cell([0.5, 0.6], [0, 2])}}
    text = "\n".join(policy_step._reading(tasks))
    assert ("changing only the initialisation (sb3's orthogonal one) gives 0.550 (2 seeds) "
            "against 0.800 for 'fast_logstd-0.5' on the same seed(s)") in text
