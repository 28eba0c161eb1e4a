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
