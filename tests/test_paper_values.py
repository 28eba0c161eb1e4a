"""``report.paper_values``: the transcribed tables are complete, and the normalisation is
the paper's (expert 1, random 0) on the paper's own expert and random returns."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

import report.paper_values as pv

CLASSIC = ("cartpole", "acrobot", "mountaincar")
MUJOCO = ("hopper", "walker", "halfcheetah", "ant", "humanoid", "reacher")


def test_nine_tasks_everywhere():
    assert len(pv.TASKS) == 9 and set(pv.TASKS) == set(CLASSIC + MUJOCO)
    for table in (pv.REFERENCES, pv.TRPO_PARAMETERS, pv.WAIL_PARAMETERS, pv.PAPER_ENV_IDS,
                  pv.OUR_ENV_IDS, pv.PAPER_MAX_EPISODE_STEPS, pv.OUR_MAX_EPISODE_STEPS):
        assert set(table) == set(pv.TASKS)
    assert set(pv.FULLEXP) | set(pv.FULLEXP_REACHER) == set(pv.TASKS)
    assert set(pv.FULLEXP) & set(pv.FULLEXP_REACHER) == set()


def test_dataset_sizes_and_methods_are_the_papers():
    for task in CLASSIC:
        assert pv.paper_demo_counts(task) == (1, 4, 7, 10)
    for task in ("hopper", "walker", "halfcheetah", "ant"):
        assert pv.paper_demo_counts(task) == (1, 4, 10, 25, 50)
    for task in ("humanoid", "reacher"):
        assert pv.paper_demo_counts(task) == (1, 4, 10, 25, 50, 80, 100)
    for task in pv.TASKS:
        want = ("bc", "gail", "wail", "gail_entropy") if task == "reacher" else ("bc", "gail", "wail")
        assert pv.paper_methods(task) == want
        for d in pv.paper_demo_counts(task):  # every cell of the table is filled
            for m in want:
                assert pv.paper_return(task, m, d).std >= 0
    # 12 rows x 3 (classic) + 5 x 3 x 4 (Hopper..Ant) + 7 x 3 (Humanoid) + 7 x 4 (Reacher)
    n = sum(len(pv.paper_demo_counts(t)) * len(pv.paper_methods(t)) for t in pv.TASKS)
    assert n == 36 + 60 + 21 + 28
    n_rows = sum(len(v) for v in pv.FULLEXP.values()) + len(pv.FULLEXP_REACHER["reacher"])
    assert n_rows == 12 + 20 + 7 + 7


def test_environment_versions_and_horizons():
    assert all(pv.PAPER_ENV_IDS[t].endswith("-v2") for t in MUJOCO)
    assert all(pv.OUR_ENV_IDS[t].endswith("-v5") for t in MUJOCO)
    assert {t: pv.PAPER_MAX_EPISODE_STEPS[t] for t in CLASSIC} == dict.fromkeys(CLASSIC, 500)
    assert {t: pv.PAPER_MAX_EPISODE_STEPS[t] for t in MUJOCO} == dict.fromkeys(MUJOCO, 2000)
    gym = pytest.importorskip("gymnasium")
    from continuous.envs import ENV_IDS

    assert {t: ENV_IDS[t] for t in pv.TASKS} == pv.OUR_ENV_IDS
    for task, env_id in pv.OUR_ENV_IDS.items():  # ours: the registered TimeLimits
        assert gym.spec(env_id).max_episode_steps == pv.OUR_MAX_EPISODE_STEPS[task], env_id


def test_the_papers_expert_maps_to_one_and_its_random_policy_to_zero():
    for task in pv.TASKS:
        ref = pv.REFERENCES[task]
        assert pv.normalized(ref.expert.mean, ref.expert.mean, ref.random.mean) == 1.0
        assert pv.normalized(ref.random.mean, ref.expert.mean, ref.random.mean) == 0.0


def test_cells_recomputed_by_hand_from_the_table_text():
    # Hopper-v2, WAIL, 1 demo: 7091.54 +- 4.43; expert 7089.25, random 17.68
    got = pv.paper_normalized("hopper", "wail", 1)
    assert got.mean == pytest.approx((7091.54 - 17.68) / (7089.25 - 17.68), rel=1e-12)
    assert got.mean == pytest.approx(1.000324, abs=1e-6)  # above the expert
    assert got.std == pytest.approx(4.43 / 7071.57, rel=1e-12)
    # HalfCheetah-v2, GAIL, 1 demo: -6647.73, below the random policy's -1321.26
    assert pv.paper_normalized("halfcheetah", "gail", 1).mean == pytest.approx(
        -5326.47 / 10098.74, rel=1e-12)
    # Reacher-v2 (its own table), BC, 1 demo: -559.91; expert -231.18, random -4370.74
    assert pv.paper_normalized("reacher", "bc", 1).mean == pytest.approx(
        3810.83 / 4139.56, rel=1e-12)
    # MountainCar-v0, WAIL, 10 demos: -104.10; expert -98.38, random -500.00
    assert pv.paper_normalized("mountaincar", "wail", 10).mean == pytest.approx(
        395.90 / 401.62, rel=1e-12)


@given(st.floats(-1e4, 1e4), st.floats(1.0, 1e4), st.floats(-3.0, 3.0))
def test_normalized_is_the_affine_map_fixing_random_and_expert(random, span, t):
    expert = random + span
    assert pv.normalized(random + t * span, expert, random) == pytest.approx(t, abs=1e-9)


def test_budgets_from_the_parameter_tables():
    assert pv.paper_budget("cartpole", "wail") == 20000 * 200 == 4_000_000
    assert pv.paper_budget("hopper", "gail") == pv.paper_budget("hopper", "wail") == 25_000_000
    assert pv.paper_budget("ant", "wail") == 75_000_000  # "Ant requires more iterations"
    assert pv.paper_budget("ant", "gail") == 25_000_000
    assert pv.paper_budget("humanoid", "wail") == 75_000_000
    assert pv.paper_budget("reacher", "gail_entropy") == 10_000_000
    assert all(pv.paper_budget(t, "bc") == 0 for t in pv.TASKS)


def test_missing_cells_and_bad_scales_raise():
    with pytest.raises(KeyError, match="has no hopper result with 7 demos"):
        pv.paper_return("hopper", "wail", 7)
    with pytest.raises(KeyError, match="gail_entropy"):
        pv.paper_return("hopper", "gail_entropy", 1)
    with pytest.raises(KeyError, match="unknown task"):
        pv.paper_return("pendulum", "wail", 1)
    with pytest.raises(ValueError, match="no scale"):
        pv.normalized(1.0, 2.0, 2.0)
