"""``studies.reward_transfer``: each source set finds the committed imitation run of the task,
learner, seed and demonstration subsampling it names (checked against the run's own
config.json and results.json, a second route to the same run), and says what is missing."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from studies.reward_transfer import SOURCE_SETS, source_run

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", list(SOURCE_SETS))
@pytest.mark.parametrize("task", ["hopper", "walker"])
def test_source_runs_are_the_runs_the_set_names(name, task):
    sources = SOURCE_SETS[name]
    for algo in ("wail", "gail"):
        for seed in sources.seeds:
            run, score = source_run(task, algo, seed, sources)
            config = json.loads((ROOT / run / "config.json").read_text())["config"]
            assert (config["env"], config["algo"], config["seed"]) == (task, algo, seed)
            if sources.k is not None:
                assert config["demo_subsample"] == sources.k
            result = json.loads((ROOT / run / "results.json").read_text())
            assert result["normalized_score"] == pytest.approx(score, abs=1e-12)


def test_a_seed_without_a_source_run_is_named():
    with pytest.raises(KeyError, match="no finished wail run of seed 99 with every 20th pair"):
        source_run("hopper", "wail", 99, SOURCE_SETS["paper_protocol"])
