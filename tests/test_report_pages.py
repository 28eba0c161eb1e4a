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
    on Ant the initial log-std is -0.5 (TASK_DEFAULTS), elsewhere 0; a label that differs in
    any setting is not it."""
    base = dict(n_envs=16, steps_per_env=128, lam=0.95, max_kl=0.01, cg_iters=10, fvp_stride=5,
                vf_epochs=10, vf_minibatch=256)
    cells = {"sb3": {}, "a": {"settings": base | {"log_std_init": 0.0}},
             "b": {"settings": base | {"log_std_init": -0.5}},
             "c": {"settings": base | {"log_std_init": -0.5, "max_kl": 0.02}}}
    assert policy_step.default_label("Ant-v5", cells) == "b"
    assert policy_step.default_label("Hopper-v5", cells) == "a"
    del cells["a"]
    assert policy_step.default_label("Hopper-v5", cells) is None
