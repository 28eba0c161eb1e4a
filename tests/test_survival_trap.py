"""studies.survival_trap: its hooks leave the training run unchanged (the probe's
iterations log what ``continuous.train`` logs for the same config), and its records are sane."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from continuous.train import TrainConfig, train
from report.results_trap import probe_summary
from studies.survival_trap import probe

torch.set_num_threads(1)
pytestmark = pytest.mark.filterwarnings("ignore:Converting a tensor with requires_grad")


def _cfg(out, absorbing_input):
    return TrainConfig(env="hopper", algo="wail", demos=1, steps=3 * 32, seed=0, out=str(out),
                       n_envs=2, steps_per_env=16, vf_epochs=1, reward_minibatch=32,
                       bc_init_epochs=2, eval_episodes=1, progress=False,
                       absorbing_input=absorbing_input)


@pytest.mark.parametrize("absorbing_input", ["flag", "cost"])
def test_probe_iterations_are_the_training_runs(tmp_path, absorbing_input):
    rows = probe(_cfg(tmp_path, absorbing_input), 3, log=lambda *_: None)
    res = train(_cfg(tmp_path, absorbing_input))
    logged = [json.loads(ln) for ln in
              (Path(res["run_dir"]) / "metrics.jsonl").read_text().splitlines()]
    assert len(logged) == len(rows) == 3
    for r, m in zip(rows, logged, strict=True):
        assert r["steps"] == m["steps"]
        assert r["episode_length"] == m["train/episode_length"]
        assert r["logged_dual_objective"] == m["wail/dual_objective"]
        assert r["logged_abs_potential_gap"] == m.get("wail/abs_potential_gap")
        assert -1 - 1e-9 <= r["cos_abs_expert"] <= 1 + 1e-9
        assert -1 - 1e-9 <= r["cos_abs_policy_real"] <= 1 + 1e-9
        assert 0 <= r["abs_mass_policy"] <= 1
        assert np.isclose(r["gap_real_minus_abs"], r["r_policy_real"] - r["r_abs"])
    (s,) = probe_summary({"records": [{"env": "hopper", "seed": 0, "absorbing_input": absorbing_input,
                                 "iterations": rows}]})
    assert s["min_gap"] == min(r["gap_real_minus_abs"] for r in rows)


def test_probe_refuses_a_config_without_absorbing_states(tmp_path):
    cfg = _cfg(tmp_path, "flag")
    cfg.absorbing = False
    with pytest.raises(ValueError, match="needs a WAIL config with absorbing states"):
        probe(cfg, 1)
