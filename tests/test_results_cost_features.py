"""report.results_cost_features: the contact-forces-left-out comparison pairs seeds only when
budget and protocol agree, leaves BC out, and its differences and verdicts match hand
computations on made-up grid tables."""

from __future__ import annotations

import numpy as np
import pytest

import report.results_cost_features as R
from report._format import ci_text, f


def _row(algo, seed, score, steps=2_000_896, k=20, task="ant"):
    return {"task": task, "algo": algo, "seed": seed, "demos": 1, "demo_subsample": k,
            "steps": steps, "normalized_score": score, "status": "ok"}


def test_pairs_need_the_same_budget_and_protocol():
    default = {"rows": [_row("wail", 0, 0.1), _row("wail", 1, 0.2, steps=1_000_000),
                        _row("gail", 0, 0.3, k=1), _row("bc", 0, 0.5),
                        _row("wail", 2, 0.4, task="hopper")]}
    left_out = {"rows": [_row("wail", 0, 0.15), _row("wail", 1, 0.3), _row("gail", 0, 0.2),
                         _row("bc", 0, 0.6), _row("wail", 2, 0.1)]}
    assert R.contact_force_pairs(left_out, default) == {"wail": [(0, 0.1, 0.15)]}


def test_section_differences_and_verdict(monkeypatch):
    # five seeds, every left-out run higher: the sign test gives p = 1/32 < 0.05
    a = [0.10, -0.20, 0.05, 0.00, -0.10]
    gain = [0.30, 0.10, 0.20, 0.40, 0.25]
    default = {"rows": [_row("wail", s, x) for s, x in enumerate(a)]}
    left_out = {"rows": [_row("wail", s, x + g) for s, (x, g) in enumerate(zip(a, gain, strict=True))]}
    monkeypatch.setattr(R, "load", lambda n: left_out if n == R.LEFT_OUT_FILE else default)
    text = "\n".join(R.contact_forces_section(f))
    mean_gain = float(np.mean(gain))
    assert f"{f(mean_gain)} [" in text
    assert "left out higher" in text
    assert f"{f(1 / 32)} / {f(1.0)}" in text
    assert "the evidence chooses `cost_obs_groups = \"qpos,qvel\"`" in text


def test_the_default_waits_for_five_wail_pairs_and_follows_their_verdict():
    up = [(s, 0.0, 0.5) for s in range(5)]
    assert "not decided yet (WAIL has 4 of the 5" in R.default_reading({"wail": up[:4]})
    assert "not decided yet (WAIL has 0" in R.default_reading({"gail": up})
    assert "the evidence chooses" in R.default_reading({"wail": up})
    down = [(s, 0.5, 0.0) for s in range(5)]
    assert "every feature stays in the cost" in R.default_reading({"wail": down})
    mixed = [(0, 0.0, 0.5), (1, 0.5, 0.0), (2, 0.0, 0.5), (3, 0.5, 0.0), (4, 0.0, 0.5)]
    assert "do not separate" in R.default_reading({"wail": mixed})
    # GAIL's verdict is said beside WAIL's undecided one, and does not choose the default
    text = R.default_reading({"wail": mixed, "gail": [(s, 0.1, 0.1 + 0.01 * (s + 1)) for s in range(5)]})
    assert "do not separate" in text and "every feature stays" in text
    assert "higher with only qpos and qvel by 0.030 on average over 5 seeds" in text
    assert "GAIL's" not in R.default_reading({"wail": mixed, "gail": mixed})


def test_the_default_reads_the_differences_its_section_passes_in():
    """``diffs`` given: those verdicts decide (no second bootstrap); the section's own
    differences give the same paragraph as computing them here."""
    from report.statistics import paired_difference

    mixed = [(0, 0.0, 0.5), (1, 0.5, 0.0), (2, 0.0, 0.5), (3, 0.5, 0.0), (4, 0.0, 0.5)]
    own = {"wail": paired_difference([(x, y) for _, x, y in mixed])["difference"]}
    assert R.default_reading({"wail": mixed}, "ant", own) == R.default_reading({"wail": mixed})
    says_above = {"wail": {**own["wail"], "verdict": "above"}}
    assert "the evidence chooses" in R.default_reading({"wail": mixed}, "ant", says_above)


def test_one_seed_is_undecided_without_an_interval(monkeypatch):
    default = {"rows": [_row("gail", 0, -0.11)]}
    left_out = {"rows": [_row("gail", 0, 0.05)]}
    monkeypatch.setattr(R, "load", lambda n: left_out if n == R.LEFT_OUT_FILE else default)
    text = "\n".join(R.contact_forces_section(f))
    assert f"{f(0.16)} [—]" in text
    assert "too few seeds" in text
    assert "| GAIL | 1 |" in text


def test_no_pair_is_a_todo(monkeypatch):
    monkeypatch.setattr(R, "load", lambda n: None)
    assert "TODO" in "\n".join(R.contact_forces_section(f))


@pytest.mark.parametrize("n", [1, 2])
def test_interval_text(n):
    """The pages' interval text (report._format.ci_text, shared with the survival-trap page)."""
    got = ci_text({"estimate": 0.5, "low": 0.1, "high": 0.9}, n)
    assert got == ("0.500 [—]" if n == 1 else "0.500 [0.100, 0.900]")


def test_late_trend_of_the_committed_runs(monkeypatch, tmp_path):
    # 20 iterations: the last two returns 10 % above the two before them in the left-out run
    for name, rets in (("lo", [100.0] * 16 + [100.0, 100.0, 110.0, 110.0]),
                       ("de", [50.0] * 20)):
        d = tmp_path / name / "ant__wail__d1__s0__x"
        d.mkdir(parents=True)
        d.joinpath("metrics.jsonl").write_text(
            "".join(f'{{"train/episode_return": {r}}}\n' for r in rets))
    monkeypatch.setattr(R, "LEFT_OUT_RUNS", tmp_path / "lo")
    monkeypatch.setattr(R, "DEFAULT_RUNS", tmp_path / "de")
    row = _row("wail", 0, 0.3) | {"run_dir": "runs/ant__wail__d1__s0__x"}
    monkeypatch.setattr(R, "load", lambda n: {"rows": [row]})
    text = "\n".join(R.contact_forces_section(f))
    assert f"| {f(0.0)} / {f(0.1)} |" in text
    assert "1 of the 1 left-out runs was" in text
    assert R._trend({"run_dir": "runs/missing"}, tmp_path) is None


def test_each_task_is_paired_and_defaulted_on_its_own(monkeypatch):
    # Ant: five seeds all higher (decided); Humanoid: one seed of each learner (not decided)
    default = {"rows": [_row("wail", s, 0.0) for s in range(5)]
               + [_row("wail", 0, 0.10, steps=3_000_000, task="humanoid"),
                  _row("gail", 0, 0.05, steps=3_000_000, task="humanoid")]}
    left_out = {"rows": [_row("wail", s, 0.5) for s in range(5)]
                + [_row("wail", 0, 0.30, steps=3_000_000, task="humanoid"),
                   _row("gail", 0, 0.01, steps=3_000_000, task="humanoid"),
                   _row("wail", 1, 0.9, steps=3_000_000, task="humanoid")]}  # no default seed 1
    monkeypatch.setattr(R, "load", lambda n: left_out if n == R.LEFT_OUT_FILE else default)
    text = "\n".join(R.contact_forces_section(f))
    assert f"| Humanoid | WAIL | 0 | {f(3_000_000)} | {f(0.10)} | {f(0.30)} | {f(0.20)} |" in text
    assert f"| Humanoid | GAIL | 1 | {f(0.05)} [—] | {f(0.01)} [—] | {f(-0.04)} [—] |" in text
    per_seed = text.split("| task | learner | seeds |")[0]
    assert "| Humanoid | WAIL | 1 |" not in per_seed  # seed 1 has no default run to pair with
    assert "**Default on Ant:** WAIL is better" in text
    assert "**Default on Humanoid:** not decided yet (WAIL has 1 of the 5" in text
    assert "0 of the 7 left-out runs were" in text  # the pairs, not the left-out rows (8)


def test_the_groups_left_out_add_up_to_the_observation():
    # each task's named groups cover its observation: the sizes the page quotes are the real ones
    import gymnasium as gym

    from continuous.obs_groups import OBS_GROUPS

    for task, env_id in (("ant", "Ant-v5"), ("humanoid", "Humanoid-v5")):
        env = gym.make(env_id)
        n = env.observation_space.shape[0]
        env.close()
        assert sum(k for _, k in OBS_GROUPS[env_id]) == n
        text = R.what_the_cost_sees(task, "qpos,qvel")
        assert f"of its {n} observation coordinates" in text and "cfrc_ext (78)" in text
