"""The speed page's throughput section: the per-step budget against the 0.85x target, computed by
hand on a small example, and the section's text for a met, a missed and a missing file."""

from __future__ import annotations

import pytest

from report.results_speed import THROUGHPUT_FILES, step_budget, throughput_section


def _file(sampling_us: float, update_us: float, random_us: float = 100.0) -> dict:
    us = {"sampling": sampling_us, "reward_step": update_us / 2, "trpo_step": update_us / 4,
          "fit_value": update_us / 4, "other": 0.0}
    ratio = random_us / (sampling_us + update_us)
    return {"env_id": "Hopper-v5", "n_envs": 16, "steps_per_iteration": 2048, "rounds": [{}, {}],
            "iterations_per_round": 2, "demos": "shipped", "loadavg_before": [1.0, 1.0, 1.0],
            "random_stepping_steps_per_s_median": 1e6 / random_us,
            "random_stepping_us_per_step_median": random_us,
            "training": {"wail": {"steps_per_s_median": 1e6 / (sampling_us + update_us),
                                  "ratio_to_random_stepping_median": ratio,
                                  "ratio_per_round": [ratio, ratio], "us_per_step_median": us}}}


def test_step_budget_by_hand():
    # random 100 us, sampling 110 us, update 40 us: ratio 100/150, ceiling 100/110, and the
    # 0.85x target leaves 100/0.85 - 110 = 7.647 us for the update
    b = step_budget({"sampling": 110.0, "reward_step": 10.0, "trpo_step": 10.0,
                     "fit_value": 15.0, "other": 5.0}, 100.0)
    assert b["ratio"] == pytest.approx(2 / 3)
    assert b["ceiling"] == pytest.approx(100 / 110)
    assert b["update_us"] == pytest.approx(40.0)
    assert b["update_allowed_us"] == pytest.approx(100 / 0.85 - 110)


def test_section_says_whether_hopper_meets_the_target():
    missed = "\n".join(throughput_section({"bench_continuous.json": _file(110.0, 40.0)}))
    assert "**Hopper against the 0.85× target: not met** (WAIL 0.67)" in missed
    assert "even a free update would reach only 0.91×" in missed
    # the two other tasks' files are missing: a TODO each, naming the command
    assert missed.count("**TODO**") == len(THROUGHPUT_FILES) - 1
    assert "python -m benchmarks.bench_continuous --env humanoid" in missed
    met = "\n".join(throughput_section({"bench_continuous.json": _file(100.0, 10.0)}))
    assert "**Hopper against the 0.85× target: met** (WAIL 0.91)" in met
    assert "free update" not in met


def test_a_variant_is_read_against_the_default_of_the_same_rounds():
    d = _file(110.0, 40.0)
    v = _file(110.0, 20.0)["training"]["wail"]
    v["us_per_step_median"]["reward_step"] = 5.0  # 20 -> 5 us: 4x faster
    d["training"]["wail[cost_route=matmul]"] = v
    text = "\n".join(throughput_section({"bench_continuous.json": d}))
    assert ("Hopper, WAIL with `cost_route=matmul` (same rounds): reward step 20 → 5 µs per step "
            "(4.0× faster), ratio to random stepping 0.67 → 0.77") in text
    assert "| Hopper | WAIL, `cost_route=matmul` |" in text
