"""report.paired_rows: rows pair only under the same task, learner, seed and protocol (steps
within one iteration), and an unfinished row or a missing table pairs with nothing."""

from __future__ import annotations

from report.paired_rows import ITERATION_STEPS, same_protocol, seed_pairs


def _row(seed, score, algo="wail", task="hopper", steps=1_001_472, k=20, status="ok"):
    return {"task": task, "algo": algo, "seed": seed, "demos": 1, "demo_subsample": k,
            "steps": steps, "normalized_score": score, "status": status}


def test_same_protocol_allows_one_iteration_of_steps_and_nothing_else():
    a = _row(0, 0.1)
    assert same_protocol(a, _row(0, 0.2, steps=a["steps"] + ITERATION_STEPS))
    assert not same_protocol(a, _row(0, 0.2, steps=a["steps"] + ITERATION_STEPS + 1))
    assert not same_protocol(a, _row(0, 0.2, k=1))
    assert not same_protocol(a, {**_row(0, 0.2), "demos": 4})


def test_seed_pairs_match_seed_learner_task_and_protocol():
    baseline = {"rows": [_row(0, 0.1), _row(1, 0.2, k=1), _row(1, 0.25), _row(2, 0.3, algo="gail"),
                         _row(3, 0.4, task="walker"), _row(4, None), _row(5, 0.6, status="failed")]}
    treated = {"rows": [_row(s, 1.0 + s) for s in range(6)] + [_row(7, 0.7)]}
    got = seed_pairs(treated, baseline, "hopper", "wail")
    assert [(s, d["normalized_score"], r["normalized_score"]) for s, d, r in got] == [
        (0, 0.1, 1.0), (1, 0.25, 2.0)]
    assert seed_pairs(None, baseline, "hopper", "wail") == []
    assert seed_pairs(treated, None, "hopper", "wail") == []
