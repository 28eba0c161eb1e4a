"""studies.cost_feature_groups: the per-group summaries against hand computations on a made-up
run, and the error for a run without cost shares."""

from __future__ import annotations

import json

import numpy as np
import pytest

from continuous.envs import env_spec
from continuous.rewards import cost_feature_groups
from studies import cost_feature_groups as C


def _run(tmp_path, shares_per_iteration, with_shares=True):
    d = tmp_path / "hopper__wail__d1__s0__x"
    d.mkdir()
    d.joinpath("config.json").write_text(json.dumps(
        {"config": {"env": "hopper", "algo": "wail", "seed": 0, "demo_subsample": 20,
                    "cost_obs_groups": ""}, "env_id": "Hopper-v5"}))
    groups = [g for g, _ in cost_feature_groups(env_spec("hopper"))]
    lines = []
    for i, sh in enumerate(shares_per_iteration):
        rec = {"iteration": i + 1, "steps": 2048 * (i + 1)}
        if with_shares:
            rec |= {f"cost_share/{g}": v for g, v in zip(groups, sh, strict=True)}
        lines.append(json.dumps(rec))
    d.joinpath("metrics.jsonl").write_text("\n".join(lines) + "\n")
    return d, groups


def test_summary_by_hand(tmp_path):
    # 20 iterations: qvel's share falls from 0.8 to 0.2 in equal steps, qpos holds 0.1
    qvel = np.linspace(0.8, 0.2, 20)
    rows = [(0.1, v, 0.9 - v) for v in qvel]
    d, groups = _run(tmp_path, rows)
    assert groups == ["qpos", "qvel", "actions"]
    (r,) = C.study([d])["runs"]
    s = r["summary"]
    assert s["qvel"]["first_tenth"] == pytest.approx(qvel[:2].mean())
    assert s["qvel"]["last_tenth"] == pytest.approx(qvel[-2:].mean())
    assert s["qvel"]["all"] == pytest.approx(0.5)
    assert s["qpos"]["all"] == pytest.approx(0.1)
    assert sum(s[g]["all"] for g in groups) == pytest.approx(1.0)
    spec = env_spec("hopper")
    assert s["actions"]["features"] == spec.act_dim
    assert s["qpos"]["feature_share"] == pytest.approx(
        s["qpos"]["features"] / (spec.obs_dim + spec.act_dim))


def test_a_run_without_cost_shares_is_named(tmp_path):
    d, _ = _run(tmp_path, [(0.1, 0.5, 0.4)], with_shares=False)
    with pytest.raises(ValueError, match="--log-cost-shares"):
        C.study([d])
