"""studies.replay_sensitivity: the unperturbed replay is exact, a perturbed one drifts, and the
experts-and-data page's section reads its rows."""

import json

import numpy as np
import torch

from continuous.demos.dataset import Demonstrations
from continuous.envs import env_spec
from continuous.networks import make_policy
from report.results_experts import replay_section
from studies import replay_sensitivity as rs


def _f(x, nd=None):
    return "—" if x is None else (f"{x:.{nd}f}" if nd is not None else f"{x:,}")


def test_replay_is_exact_unperturbed_and_drifts_perturbed():
    torch.manual_seed(0)
    spec = env_spec("hopper")
    demos = Demonstrations.from_policy(make_policy(spec), spec, 2, seed=11, deterministic=False)
    seeds = 11 + np.arange(2)
    for k in range(2):
        r0 = rs.replay_perturbed(demos, seeds, k, 0.0)
        assert r0["max_deviation"] == 0 and r0["replay_length"] == r0["recorded_length"]
        np.testing.assert_allclose(r0["replay_return"], r0["recorded_return"], rtol=1e-5)
        r1 = rs.replay_perturbed(demos, seeds, k, 1e-3)
        assert r1["max_deviation"] > 0 and r1["eps"] == 1e-3 and r1["mujoco"] == r0["mujoco"]


def test_cli_writes_and_merges_records_and_the_section_reads_them(tmp_path, capsys):
    out = tmp_path / "rs.json"
    rs.main(["--env", "hopper", "--trajectories", "1", "--eps", "0", "1e-6", "--out", str(out)])
    rs.main(["--env", "hopper", "--trajectories", "1", "--eps", "0", "--out", str(out)])
    d = json.loads(out.read_text())
    assert [r["eps"] for r in d["records"]] == [0.0]  # the rerun replaced its env's records
    assert d["machine"]["versions"]["mujoco"] == d["records"][0]["mujoco"]
    other = dict(d["records"][0], mujoco="0.0.0", max_deviation=0.5)
    d["records"].append(other)
    text = "\n".join(replay_section(d, _f, lambda what, cmd: f"TODO {what}"))
    mj = d["records"][0]["mujoco"]
    exact = d["records"][0]["max_deviation"] == 0
    assert (f"replays exactly with mujoco {mj}" in text) == exact
    assert "not with 0.0.0 (largest deviation 0.5" in text
    assert "TODO" in "\n".join(replay_section(None, _f, lambda what, cmd: f"TODO {what}"))
