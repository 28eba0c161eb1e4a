"""report.decisions: each rule gives confirmed / refuted / undecided where the hand-made runs
say it must, a cell and a comparison come from the right grid, the policy step of a stored
config is read with later fields at their defaults (or the values of the runs before them), and the page's table counts its rows."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from report import decisions as D
from report import statistics as S


def _cell(task, algo, runs, grid="one_demo_five_seeds.json", k=None, steps=1_001_472, step=("s",)):
    return {"grid": grid, "task": task, "algo": algo, "demos": 1,
            "k": D.PROTOCOL_K.get(task, 20) if k is None else k, "steps": 0 if algo == "bc" else steps,
            "runs": list(runs), "seeds": list(range(len(runs))),
            "policy_step": None if algo == "bc" else step}


@pytest.mark.parametrize("runs,want,verdict", [
    ([0.9, 0.95, 0.97, 0.99, 1.0], "above", "confirmed"),
    ([0.9, 0.95, 0.97, 0.99, 1.0], "below", "refuted"),
    ([0.1, 0.0, 0.05, 0.2, 0.12], "below", "confirmed"),
    ([0.1, 0.0, 0.05, 0.2, 0.12], "above", "refuted"),
    ([0.95, 0.97, 0.99], "above", "undecided"),          # 3 seeds: sign test p = 1/8
    ([0.9, 0.95, 0.1, 0.99, 1.0], "above", "undecided"),  # 4 of 5: p = 6/32
])
def test_threshold_row(runs, want, verdict):
    row = D.threshold_row("c", _cell("hopper", "wail", runs), "Hopper", "wail", want)
    assert row["verdict"] == verdict and row["n"] == len(runs)


def test_threshold_row_without_a_cell():
    assert D.threshold_row("c", None, "Ant", "wail", "above")["verdict"] == "not run"


@pytest.mark.parametrize("x,y,verdict", [
    ([0.9, 0.95, 0.97, 0.99, 1.0], [0.1, 0.2, 0.3, 0.4, 0.5], "confirmed"),
    ([0.1, 0.2, 0.3, 0.4, 0.5], [0.9, 0.95, 0.97, 0.99, 1.0], "refuted"),
    ([0.9, 0.95, 0.97], [0.1, 0.2, 0.3], "undecided"),  # 3 against 3 never decides
    ([0.1, 0.9, 0.3, 0.7, 0.5], [0.2, 0.8, 0.4, 0.6, 0.45], "undecided"),
])
def test_compare_row(x, y, verdict):
    row = D.compare_row("c", _cell("hopper", "wail", x), _cell("hopper", "gail", y), "Hopper")
    assert row["verdict"] == verdict


def test_cells_come_from_the_grid_with_more_seeds_and_comparisons_from_one_grid():
    five = _cell("walker", "wail", [0.9] * 5)
    three = _cell("walker", "wail", [0.5] * 3, grid="reduced.json")
    gail3 = _cell("walker", "gail", [0.4] * 3, grid="reduced.json")
    other_k = _cell("walker", "wail", [0.1] * 9, k=1)
    cells = [three, five, gail3, other_k]
    assert D.one_cell(cells, "walker", "wail") is five      # most seeds at the protocol's k
    x, y = D.cell_pair(cells, "walker", "wail", "gail")
    assert (x, y) == (three, gail3)                          # the only grid with both
    gail5 = _cell("walker", "gail", [0.4] * 5)
    assert D.cell_pair([*cells, gail5], "walker", "wail", "gail") == (five, gail5)
    assert D.one_cell(cells, "ant", "wail") is None


def test_a_grid_without_bc_is_compared_with_the_tasks_bc_cell_and_one_with_bc_with_its_own():
    plain = _cell("walker", "wail", [0.9] * 10, grid="plain_obs_statistics.json")
    wail10 = _cell("walker", "wail", [0.7] * 10, grid="walker_ten_seeds.json")
    bc10 = _cell("walker", "bc", [0.1] * 10, grid="walker_ten_seeds.json", steps=0)
    bc5 = _cell("walker", "bc", [0.2] * 5, steps=0)  # one_demo_five_seeds.json
    cells = [wail10, bc10, plain, bc5]
    assert D.cell_pair(cells, "walker", "wail", "bc") == (plain, bc10)  # newer grid, task's BC
    # a grid's own BC cell wins over another grid's: without the plain grid, the ten-seed pair
    assert D.cell_pair([wail10, bc10, bc5], "walker", "wail", "bc") == (wail10, bc10)
    # GAIL is never borrowed: it trains on the policy step
    gail10 = _cell("walker", "gail", [0.5] * 10, grid="walker_ten_seeds.json")
    assert D.cell_pair([*cells, gail10], "walker", "wail", "gail") == (wail10, gail10)


def test_rl_reference_matches_policy_step_and_budget():
    refs = [{"env_id": "Hopper-v5", "steps": 1_001_472, "policy_step": ("s",), "runs": [1.0]},
            {"env_id": "Hopper-v5", "steps": 1_003_520, "policy_step": ("old",), "runs": [0.4]},
            {"env_id": "Hopper-v5", "steps": 5_000_000, "policy_step": ("s",), "runs": [1.1]}]
    assert D.rl_reference_for(_cell("hopper", "wail", [0.9]), refs) is refs[0]
    assert D.rl_reference_for(_cell("hopper", "wail", [0.9], step=("old",), steps=1_003_520),
                              refs) is refs[1]
    assert D.rl_reference_for(_cell("walker", "wail", [0.9]), refs) is None
    assert D.rl_reference_for(_cell("hopper", "bc", [0.9]), refs) is None


def test_signature_fills_later_fields_with_their_defaults():
    """Fields added later are filled with their defaults, except those whose runs before them
    ran another value (continuous.config.VALUES_BEFORE_FIELD: Hopper's obs_norm_preserve)."""
    from continuous.config import VALUES_BEFORE_FIELD, TrainConfig

    old = {"env": "hopper", "algo": "wail", "n_envs": 16, "steps_per_env": 320, "gamma": 0.99,
           "lam": 0.97, "max_kl": 0.02, "log_std_init": -0.5}  # no cg_iters, fvp_stride, ...
    sig = D._signature(old)
    want = TrainConfig(env="hopper", n_envs=16, steps_per_env=320, lam=0.97, max_kl=0.02,
                       log_std_init=-0.5, **VALUES_BEFORE_FIELD)
    assert sig == tuple(getattr(want, k) for k in D.POLICY_STEP_FIELDS)
    assert D._signature({"no_such_field_anywhere": 1, "env": "hopper"}) is not None


@pytest.mark.parametrize("change", [{"policy_init": "orthogonal"}, {"policy_hidden": "64,64"},
                                    {"log_std_init": -0.5}, {"obs_norm_preserve": False},
                                    {"obs_norm_warmup": 128}])
def test_a_variant_of_the_network_is_another_policy_step(change):
    # the policy-step benchmark's variants (sb3's initialisation, a 64 x 64 policy) share every
    # TRPO setting with the defaults: pooled, they would move the reference of every cell
    base = {"env": "walker", "algo": "rl", "n_envs": 16, "steps_per_env": 128, "lam": 0.95,
            "max_kl": 0.01, "log_std_init": 0.0}
    assert D._signature(base) != D._signature({**base, **change})


def test_the_page_counts_its_rows():
    text = D.build_page()
    rows = [ln for ln in text.split("\n## ")[0].splitlines() if ln.startswith("| ")
            and not ln.startswith("| claim")]
    count = text.split("**Count:** ")[1].split(" (of ")[0]
    count = re.sub(r" \(\d+ of them interim\)", "", count)
    total = sum(int(part.rsplit(" ", 1)[1]) for part in count.split(", "))
    assert total == len(rows) == int(text.split(" (of ")[1].split(" rows")[0])
    for verdict in ("confirmed", "refuted", "undecided"):
        got = sum(f"| **{verdict}** |" in ln or f"| {verdict} |" in ln
                  or f"| {verdict} (fewer than 5 seeds" in ln
                  or f"| **{verdict}** (interim" in ln or f"| {verdict} (interim" in ln
                  for ln in rows)
        assert (f"{verdict} {got}" in count) == (got > 0)
    assert np.all([ln.count("|") == 10 for ln in rows])


def test_rl_reference_falls_back_to_a_calibration_curve_past_the_budget():
    curves = [{"env_id": "HalfCheetah-v5", "policy_step": ("s",), "steps": [1e6, 5e6, 9e6, 2e7],
               "smoothed": [0.1, 0.4, 0.5, 0.55]}]
    ref = D.rl_reference_for(_cell("halfcheetah", "wail", [0.3], steps=9_000_000), [], curves)
    assert ref["curve"] and ref["runs"] == [0.5]
    assert D.rl_reference_for(_cell("halfcheetah", "wail", [0.3], steps=30_000_000), [],
                              curves) is None  # the curve stops before this budget
    assert D.rl_reference_for(_cell("halfcheetah", "wail", [0.3], step=("old",)), [],
                              curves) is None


def test_a_plateaued_curve_is_read_a_little_past_its_end():
    curve = {"env_id": "Humanoid-v5", "policy_step": ("s",), "steps": [1e6, 7e6, 14.7e6],
             "smoothed": [0.05, 0.2, 0.227]}
    at_15m = _cell("humanoid", "wail", [0.4], steps=15_000_000)  # 2 % past the curve's end
    assert D.rl_reference_for(at_15m, [], [curve]) is None  # still rising: not read past its end
    ref = D.rl_reference_for(at_15m, [], [curve | {"plateaued": True}])
    assert ref["runs"] == [0.227] and ref["curve_end"] == 14.7e6
    assert "ends at 14.7M" in D._curve_text(ref) and "plateau" in D._curve_text(ref, short=True)
    # beyond PLATEAU_REACH (here 20 % past the end) a plateaued curve is not read either
    far = _cell("humanoid", "wail", [0.4], steps=14.7e6 * 1.2)
    assert D.rl_reference_for(far, [], [curve | {"plateaued": True}]) is None


def test_grid_progress_counts_finished_runs_per_learner():
    rows = [{"algo": "wail", "status": "ok"}, {"algo": "wail", "status": "pending"},
            {"algo": "bc", "status": "ok"}, {"algo": "gail", "status": "failed"}]
    assert D.grid_progress({"rows": rows}) == (" (so far finished: WAIL 1 of 2, BC 1 of 1, "
                                               "GAIL 0 of 1)")
    assert D.grid_progress({"rows": rows[:1] + rows[2:3]}) == ""


def test_every_grid_is_described_on_the_page():
    assert {name for name, _ in D.GRIDS} == set(D.GRID_TEXT)


@pytest.mark.parametrize("runs,ref,verdict", [
    # 0.40 / 0.50 = 0.8 > 0.75 on every seed: near TRPO although below 0.75 on the expert's scale
    ([0.40, 0.41, 0.42, 0.43, 0.44], [0.5], "confirmed"),
    ([0.20, 0.21, 0.22, 0.23, 0.24], [0.5, 0.5], "refuted"),     # ratios 0.40-0.48
    ([0.40, 0.41, 0.42], [0.5], "undecided"),                    # 3 seeds: p = 1/8
])
def test_relative_row_divides_by_trpo(runs, ref, verdict):
    cell = _cell("halfcheetah", "wail", runs)
    row = D.relative_row("c", cell, {"runs": ref}, "HalfCheetah")
    assert row["verdict"] == verdict and row["n"] == len(runs)
    # the threshold rule on the expert's scale says the opposite for the first case
    if verdict == "confirmed":
        assert D.threshold_row("c", cell, "HalfCheetah", "wail", "above")["verdict"] == "refuted"
    # the reported ratio is the mean of the runs over TRPO's mean
    assert f"ratio {D.f(float(np.mean(runs)) / float(np.mean(ref)))}" in row["evidence"]


def test_relative_row_divides_by_the_expert_where_trpo_passes_it():
    # TRPO on Ant's true reward passes our SAC expert: the demonstrations show the expert, so
    # imitation is measured against it (1), not against a policy better than its demonstrator
    cell = _cell("ant", "wail", [0.80, 0.82, 0.85, 0.90, 0.95])
    row = D.relative_row("c", cell, {"runs": [1.8]}, "Ant")
    assert row["verdict"] == "confirmed" and "divided by the expert's 1" in row["evidence"]
    assert f"ratio {D.f(float(np.mean(cell['runs'])))}" in row["evidence"]
    assert D.relative_row("c", cell, {"runs": [2.0, 2.2]}, "Ant")["verdict"] == "confirmed"


def test_relative_row_without_a_reference():
    cell = _cell("humanoid", "wail", [0.1] * 5)
    assert D.relative_row("c", cell, None, "Humanoid")["verdict"] == "no TRPO reference"
    assert D.relative_row("c", cell, {"runs": [-0.1]}, "Humanoid")["verdict"] == "no TRPO reference"
    assert D.relative_row("c", None, None, "Humanoid")["verdict"] == "not run"


def test_rerun_lines_count_identical_scores(monkeypatch):
    def row(name, score):
        return {"status": "ok", "normalized_score": score, "run_dir": f"runs/{name}"}
    files = {"again.json": {"rows": [row("a", 0.5), row("b", 0.7), row("c", 0.1)]},
             "first.json": {"rows": [row("a", 0.5), row("b", 0.75), row("d", 0.3)]}}
    monkeypatch.setattr(D, "RERUNS", (("again.json", "first.json"),))
    monkeypatch.setattr(D, "load", files.get)
    (line,) = D.rerun_lines()
    assert "re-ran 2 finished runs" in line and "1 of 2 final scores identical" in line
    assert "largest difference 0.050" in line


def test_to_decide_names_seeds_or_the_calibrated_budget(monkeypatch):
    monkeypatch.setattr(D, "calibrated_budgets", lambda: {"halfcheetah": 9e6, "ant": None})
    monkeypatch.setattr(D, "grid_cells", lambda *a: [])  # no runs timed at the longer budget
    hopper = _cell("hopper", "wail", [0.5] * 3) | {"wall_s": [600.0] * 3}
    # 2 more seeds of a 10-minute run: 1/3 CPU-hour
    assert D.to_decide([hopper], "undecided", 3) == "2 more seeds per learner, ~0.3 CPU-h"
    assert D.to_decide([hopper], "confirmed", 3) == ""
    cheetah = _cell("halfcheetah", "wail", [0.1] * 3, steps=1e6) | {"wall_s": [360.0] * 3}
    # 5 runs of 9M steps at 360 s per 1M: 4.5 CPU-hours
    assert D.to_decide([cheetah], "undecided", 3) == ("5 seeds per learner at the calibrated "
                                                      "budget 9.0M, ~4.5 CPU-h (scaled "
                                                      "linearly from the 1.0M runs)")
    ant = _cell("ant", "wail", [0.1] * 3)
    assert "running" in D.to_decide([ant], "undecided", 3)
    assert "not started" in D.to_decide([_cell("humanoid", "wail", [0.1] * 3)], "undecided", 3)
    five = _cell("hopper", "wail", [0.5] * 5) | {"wall_s": [1.0] * 5}
    assert D.to_decide([five], "undecided", 5) == "more seeds than 5 (the runs overlap)"


def test_to_decide_quotes_the_budget_the_grid_runs(monkeypatch, tmp_path):
    grid = tmp_path / "calibrated_budget.toml"
    grid.write_text('tasks = ["ant", "reacher"]\nsteps = 500_000\n'
                    '[per_task.ant]\nsteps = 2_000_000\n')
    monkeypatch.setattr(D, "CALIBRATED_GRID", grid)
    monkeypatch.setattr(D, "grid_cells", lambda *a: [])
    assert D.grid_budgets() == {"ant": 2_000_000, "reacher": 500_000}
    monkeypatch.setattr(D, "calibrated_budgets", lambda: {"ant": 1.43e6, "reacher": 0.61e6})
    ant = _cell("ant", "wail", [0.1] * 3, steps=1e6) | {"wall_s": [900.0] * 3}
    # the grid runs Ant above its calibrated budget: 5 runs of 2M at 900 s per 1M, 2.5 CPU-h
    assert D.to_decide([ant], "undecided", 3) == ("5 seeds per learner at the calibrated budget "
                                                  "1.4M (2.0M in `calibrated_budget.toml`), "
                                                  "~2.5 CPU-h (scaled linearly from the 1.0M "
                                                  "runs)")
    # a grid at the calibrated budget (to rounding) is not quoted twice
    monkeypatch.setattr(D, "calibrated_budgets", lambda: {"ant": 1.995e6, "reacher": 0.61e6})
    assert "in `calibrated_budget.toml`" not in D.to_decide([ant], "undecided", 3)
    monkeypatch.setattr(D, "calibrated_budgets", lambda: {"ant": 1.43e6, "reacher": 0.61e6})
    # a grid below the calibrated budget is not quoted: the calibrated budget is what decides
    reacher = _cell("reacher", "wail", [0.1] * 3, steps=1e5) | {"wall_s": [5.0] * 3}
    assert D.to_decide([reacher], "undecided", 3) == ("5 seeds per learner at the calibrated "
                                                      "budget 0.6M, a few CPU-minutes")


def test_to_decide_at_the_largest_budget_that_fits(monkeypatch, tmp_path):
    # a calibration that has not plateaued (budget None) and a grid that runs the task anyway
    grid = tmp_path / "calibrated_budget.toml"
    grid.write_text('tasks = ["humanoid"]\n[per_task.humanoid]\nsteps = 3_000_000\n')
    monkeypatch.setattr(D, "CALIBRATED_GRID", grid)
    monkeypatch.setattr(D, "calibrated_budgets", lambda: {"humanoid": None})
    monkeypatch.setattr(D, "grid_cells", lambda *a: [])
    hum = _cell("humanoid", "wail", [0.1] * 3, steps=3e6) | {"wall_s": [2400.0] * 3}
    # 2 more runs of 3M at 2400 s per run: 1.3 CPU-h
    got = D.to_decide([hum], "undecided", 3)
    assert got.startswith("2 more seeds per learner at 3.0M, ~1.3 CPU-h; 3.0M is the largest")
    five = _cell("humanoid", "wail", [0.1] * 5, steps=3e6) | {"wall_s": [2400.0] * 5}
    assert D.to_decide([five], "undecided", 5).startswith("3.0M is the largest budget that fits")
    # cells below the grid's budget (an older, shorter grid) wait for the calibration
    short = _cell("humanoid", "wail", [0.1] * 3, steps=2e6)
    assert "running" in D.to_decide([short], "undecided", 3)


def test_to_decide_at_enough_seeds_plans_from_the_runs(monkeypatch):
    monkeypatch.setattr(D, "calibrated_budgets", lambda: {})
    runs = [0.9] * 8 + [0.74] * 2  # 8 of 10 above 0.75: sign test p = 0.055, undecided
    cell = _cell("hopper", "wail", runs) | {"wall_s": [600.0] * 10}
    plan = {"x": runs, "threshold": D.NEAR_EXPERT}
    m = S.seeds_to_decide(**plan, ladder=[k for k in S.SEED_LADDER if k > 10])
    # at 80 % above, 20-30 runs give the sign test power 0.8 (the binomial: P(Bin(25, 0.8) >= 18)
    # = 0.89, P(Bin(15, 0.8) >= 12) = 0.65)
    assert m in (20, 30)
    assert D.to_decide([cell], "undecided", 10, plan) == (
        f"about {m} seeds per learner, if the runs' difference holds (power 0.8), "
        f"~{(m - 10) * 600 / 3600:.1f} CPU-h")
    assert D.to_decide([cell], "undecided", 10) == "more seeds than 10 (the runs overlap)"
    level = {"x": [0.9, 0.5] * 5, "threshold": 0.7}  # as many runs below as above
    assert D.to_decide([cell], "undecided", 10, level).startswith("more than 100 seeds")
    assert D.default_decide({"verdict": "undecided", "n": 10, "plan": level}).startswith(
        "more than 100 seeds")


def test_a_verdict_from_an_unfinished_grid_is_interim(monkeypatch):
    def row(algo, seed, status="ok", score=0.9):
        return {"task": "hopper", "algo": algo, "demos": 1, "demo_subsample": 20, "seed": seed,
                "status": status, "normalized_score": score if status == "ok" else None,
                "steps": 1_000_000, "run_dir": f"runs/{algo}{seed}"}
    table = {"rows": [row("wail", s) for s in range(6)] + [row("wail", 6, "pending")]
             + [row("gail", s, score=0.5) for s in range(7)]}
    monkeypatch.setattr(D, "load", lambda name: table if name == "g.json" else None)
    monkeypatch.setattr(D, "_run_config", lambda *a: None)
    wail, gail = sorted(D.grid_cells((("g.json", "g_runs"),)), key=lambda c: c["algo"] != "wail")
    assert (len(wail["runs"]), wail["planned"], len(gail["runs"]), gail["planned"]) == (6, 7, 7, 7)
    assert D.interim(wail, gail) == "interim: 6 of 7 planned seeds"
    assert D.interim(gail) == ""
    assert D.compare_row("c", wail, gail, "Hopper")["interim"] == "interim: 6 of 7 planned seeds"


def test_cpu_hours_use_runs_timed_near_the_budget(monkeypatch):
    monkeypatch.setattr(D, "calibrated_budgets", lambda: {"humanoid": 14e6})
    short = [_cell("humanoid", a, [0.1] * 5, steps=3e6) | {"wall_s": [1200.0] * 5}
             for a in ("wail", "gail")]
    # a 15M GAIL run took 12,000 s (0.8 ms per step); WAIL has only its 3M runs
    long_gail = _cell("humanoid", "gail", [0.05], steps=15e6) | {"wall_s": [12_000.0]}
    far = _cell("humanoid", "wail", [0.3], steps=30e6) | {"wall_s": [1.0]}  # 2.1x: not near
    monkeypatch.setattr(D, "grid_cells", lambda *a: [long_gail, far, *short])
    assert D.measured_rate("humanoid", "gail", 14e6) == (0.0008, 15_000_000)
    assert D.measured_rate("humanoid", "wail", 14e6) is None
    # 5 GAIL runs of 14M at 0.8 ms per step (15.56 h) + 5 WAIL runs of 1200 s x 14/3 (7.78 h)
    got = D.to_decide(short, "undecided", 5)
    assert got == ("5 seeds per learner at the calibrated budget 14.0M, ~23.3 CPU-h (WAIL "
                   "scaled linearly from the 3.0M runs; GAIL at the wall time of the 15.0M runs)")
    # both learners timed at 15M: the way is said once (5 x 14M x 0.8 ms, twice: 31.1 h)
    long_wail = long_gail | {"algo": "wail"}
    monkeypatch.setattr(D, "grid_cells", lambda *a: [long_gail, long_wail, *short])
    assert D._cpu_hours(short, 14e6, 5) == ", ~31.1 CPU-h (at the wall time of the 15.0M runs)"
    # at the cells' own budget nothing is scaled, so the text names no method
    assert D._cpu_hours(short, 3e6, 2) == ", ~1.3 CPU-h"


def test_a_grid_that_copies_another_grids_runs_is_listed_once():
    five = _cell("reacher", "wail", [0.1, 0.9, 0.2, 0.8, 0.3], grid="calibrated_budget.json")
    ten = _cell("reacher", "wail", [0.1, 0.9, 0.2, 0.8, 0.3, 0.5, 0.6, 0.7, 0.4, 0.0],
                grid="reacher_ten_seeds.json")
    other = _cell("reacher", "wail", [0.1, 0.9, 0.2], grid="reduced.json", step=("old",))
    assert D.without_copies([five, ten, other]) == [ten, other]  # another policy step stays
    twin = {**five, "grid": "reacher_ten_seeds.json"}  # equal runs: the grid first in GRIDS
    assert D.without_copies([five, twin]) == [twin]
    moved = {**five, "runs": [0.1, 0.9, 0.2, 0.8, 0.31]}  # one score differs: both stay
    assert D.without_copies([moved, ten]) == [moved, ten]


def test_a_threshold_out_of_trpos_reach_is_said_beside_the_verdict():
    c = _cell("halfcheetah", "wail", [0.47, 0.33, 0.50, 0.61, 0.21])
    low = {"runs": [0.495], "curve": True}
    row = D.threshold_row("c", c, "HalfCheetah", "wail", "above", low)
    assert row["verdict"] == "refuted" and "reaches only 0.495" in row["evidence"]
    high = D.threshold_row("c", c, "HalfCheetah", "wail", "above", {"runs": [0.9, 1.0]})
    assert "reaches only" not in high["evidence"] and high["verdict"] == "refuted"


def test_a_feature_variant_gets_rows_of_its_own_and_the_tasks_bc(monkeypatch):
    monkeypatch.setattr(D, "surface_rows", lambda claim: [])
    monkeypatch.setattr(D, "transfer_rows", lambda claim, against="survival": [])
    monkeypatch.setattr(D, "calibrated_budgets", lambda: {})
    g = "calibrated_budget.json"
    cells = [_cell("ant", "wail", [0.0, 0.1, -0.1, 0.05, 0.0], grid=g),
             _cell("ant", "gail", [0.0] * 5, grid=g),
             _cell("ant", "bc", [-0.1, -0.08, -0.09, -0.11, -0.1], grid=g)]
    left_out = [_cell("ant", "wail", [0.5, 0.6, 0.4, 0.55, 0.45], grid="left_out.json"),
                _cell("ant", "gail", [0.0, 0.01], grid="left_out.json")]
    base = D.decision_rows(cells)
    rows = D.decision_rows(cells, variants=[("ant", "features dropped", left_out)])
    mine = [r for r in rows if r["task"] == "Ant, features dropped"]
    # one row per WAIL claim: threshold, TRPO scale, against GAIL, against BC
    assert len(rows) == len(base) + 4 and len(mine) == 4
    claims = [r["claim"] for r in mine]
    assert claims == [D.CLAIMS[k] for k in ("one_demo", "one_demo_trpo", "wail_gail", "wail_bc")]
    vs_bc = mine[3]
    # BC from the task's own grid (5 seeds), WAIL from the variant's: 5 against 5, all higher
    assert vs_bc["source"] == "`left_out.json`, seeds 0, 1, 2, 3, 4 / 5 seeds"
    assert vs_bc["verdict"] == "confirmed"
    assert mine[2]["n"] == 2 and mine[2]["verdict"] == "undecided"
    # the variant's rows follow the task's own row of the same claim
    i = rows.index(mine[0])
    assert rows[i - 1]["task"] == "Ant" and rows[i - 1]["claim"] == mine[0]["claim"]


def test_surface_budget_reads_the_runs_steps(monkeypatch, tmp_path):
    """Two runs of one group trained for 1,001,472 steps: one budget; a third of another
    length is named beside it; a run folder not in the checkout gives no number."""
    monkeypatch.setattr(D, "ROOT", tmp_path)
    runs = []
    for i, steps in enumerate((1_001_472, 1_001_472, 2_000_896)):
        d = tmp_path / "grid_runs" / f"run{i}"
        d.mkdir(parents=True)
        (d / "results.json").write_text(json.dumps({"steps": steps}))
        runs.append({"env_id": "Hopper-v5", "run_dir": f"grid_runs/run{i}"})
    assert D._surface_budget(runs[:2], "Hopper-v5", "grid_runs") == "1.0M"
    assert D._surface_budget(runs, "Hopper-v5", "grid_runs") == "1.0M, 2.0M"
    missing = [*runs, {"env_id": "Hopper-v5", "run_dir": "grid_runs/gone"}]
    assert D._surface_budget(missing, "Hopper-v5", "grid_runs") == "the runs' budget"
    assert D._surface_budget(runs, "Walker2d-v5", "grid_runs") == "the runs' budget"


def test_transfer_rows_one_per_task_and_source_set(monkeypatch):
    """Frozen WAIL above survival in 5 of 5 seeds (today's set): confirmed; in 3 of 3 (the
    first set): undecided, and the row points at the set with 5 seeds."""
    def cell(task, reward, finals):
        return {"task": task, "reward": reward, "runs": [{"final": x} for x in finals]}
    files = {"reward_transfer.json": {"steps": 1_000_000, "cells": [
                 cell("hopper", "wail", [0.5, 0.6, 0.7]), cell("hopper", "survival", [0.2, 0.3, 0.25])]},
             "reward_transfer_paper_protocol.json": {"steps": 1_000_000, "cells": [
                 cell("hopper", "wail", [0.5, 0.6, 0.7, 0.8, 0.9]),
                 cell("hopper", "survival", [0.1, 0.2, 0.3, 0.25, 0.15])]}}
    monkeypatch.setattr(D, "load", lambda name: files.get(name))
    first, today = D.transfer_rows("c")
    assert first["verdict"] == "undecided" and "--sources paper_protocol" in first["decide"]
    assert first["decide"].startswith("its source runs have 3 seeds; 5: the rewards")
    assert "first policy step" in first["what"] and first["n"] == 3
    assert today["verdict"] == "confirmed" and "every 20th pair" in today["what"]
    assert today["n"] == 5 and "decide" not in today


def test_transfer_rows_against_frozen_gail(monkeypatch):
    """Frozen WAIL below frozen GAIL in 5 of 5 seeds: refuted; a set without GAIL cells: no row."""
    def cell(task, reward, finals):
        return {"task": task, "reward": reward, "runs": [{"final": x} for x in finals]}
    files = {"reward_transfer_paper_protocol.json": {"steps": 1_000_000, "cells": [
        cell("walker", "wail", [0.1, 0.2, 0.15, 0.12, 0.18]),
        cell("walker", "gail", [0.5, 0.6, 0.7, 0.8, 0.9]),
        cell("walker", "survival", [0.1, 0.2, 0.3, 0.25, 0.15])]},
        "reward_transfer.json": {"steps": 1_000_000, "cells": [cell("hopper", "wail", [0.5])]}}
    monkeypatch.setattr(D, "load", lambda name: files.get(name))
    (row,) = D.transfer_rows("c", against="gail")
    assert row["verdict"] == "refuted" and row["task"] == "Walker2d"
    assert "against frozen GAIL 0.700" in row["what"] and "P(frozen WAIL > frozen GAIL)" in row["evidence"]


def test_surface_rows_read_each_setting_from_the_grid_with_the_most_seeds():
    """Per (task, N, k): the folder with the most paired seeds (a tie: the newer grid of
    GRIDS); the other plane's runs and unpaired seeds do not count."""
    def run(folder, seed, algo, pca="raw", env="Hopper-v5", k=20):
        return {"env_id": env, "demos": 1, "demo_subsample": k, "pca": pca, "seed": seed,
                "algo": algo, "run_dir": f"x/{folder}/r{seed}{algo}",
                "lipschitz_scaled": {"p95": 0.1}, "lipschitz": {"p95": 0.1}}

    new, old = D.GRIDS[0][1], D.GRIDS[-1][1]
    runs = ([run(old, s, a) for s in range(3) for a in ("wail", "gail")]
            + [run(new, s, a) for s in range(2) for a in ("wail", "gail")]
            + [run(new, s, a, pca="demo") for s in range(2, 6) for a in ("wail", "gail")]
            + [run(new, 9, "wail")])
    groups = D.surface_groups(runs)
    assert list(groups) == [("Hopper-v5", 1, 20, "raw", old)]
    assert [s for s, _, _ in groups[("Hopper-v5", 1, 20, "raw", old)][0]] == [0, 1, 2]
    assert groups[("Hopper-v5", 1, 20, "raw", old)][1] == [(new, 2)]
    tie = ([run(old, s, a) for s in range(2) for a in ("wail", "gail")]
           + [run(new, s, a) for s in range(2) for a in ("wail", "gail")]
           + [run(old, 0, a, env="Walker2d-v5") for a in ("wail", "gail")])
    assert set(D.surface_groups(tie)) == {("Hopper-v5", 1, 20, "raw", new),
                                          ("Walker2d-v5", 1, 20, "raw", old)}


def test_a_fresh_policys_reference_is_the_rl_defaults_step_where_it_differs():
    """On Walker2d an imitation run's policy step (no warm-up: BC sets the statistics) differs
    from what today's defaults give TRPO from a fresh policy (a warm-up); the WAIL / TRPO row
    then reads its ratio against both, each with the rule's verdict."""
    import dataclasses

    from continuous.config import TrainConfig

    def sig(env, **kw):
        return D._signature(dataclasses.asdict(TrainConfig(env=env, **kw)))

    imitation, fresh = sig("walker", algo="wail"), sig("walker", algo="rl", reward_from="env")
    assert imitation != fresh
    same_step = {"env_id": "Walker2d-v5", "steps": 1_001_472, "policy_step": imitation,
                 "runs": [0.5, 0.5], "source": "s"}
    warm = {**same_step, "policy_step": fresh, "runs": [1.0, 0.8]}   # mean 0.9
    cell = _cell("walker", "wail", [0.9, 0.92, 0.88, 0.9, 0.91], step=imitation)
    assert D.fresh_policy_reference(cell, [same_step, warm]) is warm
    assert D.fresh_policy_reference(cell, [same_step]) is None
    # HalfCheetah keeps the function-preserving updates: one step for both, no second reference
    cheetah = _cell("halfcheetah", "wail", [0.5] * 5, step=sig("halfcheetah", algo="wail"))
    cheetah_rl = {**warm, "env_id": "HalfCheetah-v5", "policy_step": sig(
        "halfcheetah", algo="rl", reward_from="env")}
    assert D.fresh_policy_reference(cheetah, [cheetah_rl]) is None
    row = D.relative_row("c", cell, same_step, "Walker2d", warm)
    # against 0.5: every ratio 1.8 (confirmed); against 0.9: every ratio near 1 (confirmed)
    assert row["verdict"] == "confirmed"
    from report._format import f

    ratio = np.mean([0.9, 0.92, 0.88, 0.9, 0.91]) / 0.9
    assert f"the ratio is {f(ratio)} [" in row["evidence"]
    assert row["evidence"].endswith("confirmed")
    low = D.relative_row("c", _cell("walker", "wail", [0.3, 0.31, 0.29, 0.3, 0.32],
                                    step=imitation), same_step, "Walker2d", warm)
    # 0.304 / 0.5 = 0.61 and / 0.9 = 0.34: both below 0.75 in all 5 runs
    assert low["verdict"] == "refuted" and low["evidence"].endswith("refuted")


def test_the_near_expert_row_says_what_trpo_reaches_at_both_steps():
    same_step, cell = {"runs": [0.5, 0.6]}, _cell("walker", "wail", [0.9] * 5)
    alone = D.threshold_row("c", cell, "Walker2d", "wail", "above", same_step)["evidence"]
    assert "reaches only 0.550" in alone and "asks more" in alone and "warm-up" not in alone
    high = D.threshold_row("c", cell, "Walker2d", "wail", "above", same_step,
                           {"runs": [0.8, 0.9]})["evidence"]
    assert "but 0.850 with the warm-up" in high and "within what TRPO gets" in high
    low = D.threshold_row("c", cell, "Walker2d", "wail", "above", same_step,
                          {"runs": [0.6]})["evidence"]
    assert "(0.600 with the warm-up" in low and "1 seed)" in low and "asks more" in low
    # TRPO at the cell's own step above the threshold: nothing to say
    assert "TRPO" not in D.threshold_row("c", cell, "Walker2d", "wail", "above",
                                         {"runs": [0.9]}, {"runs": [0.95]})["evidence"]
