"""report.results_trap: the run summary is read off metrics.jsonl as documented."""

import json

from report.results_trap import EARLY_STEPS, run_dirs, run_summary, section


def _run(d, seed, gaps, lengths, absorbing_input=None, score=None):
    d.mkdir(parents=True)
    cfg = {"seed": seed, **({} if absorbing_input is None else {"absorbing_input": absorbing_input})}
    (d / "config.json").write_text(json.dumps({"config": cfg}))
    step = 5120
    with open(d / "metrics.jsonl", "w") as fh:
        for i, (g, ln) in enumerate(zip(gaps, lengths, strict=True)):
            fh.write(json.dumps({"steps": (i + 1) * step, "wail/abs_potential_gap": g,
                                 "train/episode_length": ln}) + "\n")
    if score is not None:
        (d / "results.json").write_text(json.dumps({"normalized_score": score}))


def test_run_summary_and_arms(tmp_path):
    n_early = EARLY_STEPS // 5120
    gaps = [-1.0] * 3 + [0.5] * (n_early - 3) + [-2.0, 3.0]
    lengths = [20.0] * n_early + [5.0, 100.0]
    _run(tmp_path / "reduced_runs" / "humanoid__wail__d1__s1__aa", 1, gaps, lengths, score=0.2)
    _run(tmp_path / "x_runs" / "humanoid__wail__d1__s0__bb", 0, [1.0, 2.0], [30.0, 40.0], "cost")
    s = run_summary(tmp_path / "reduced_runs" / "humanoid__wail__d1__s1__aa")
    assert s["early_min_gap"] == -1.0          # the late -2.0 is outside the early phase
    assert s["early_min_length"] == 20.0       # so is the late 5.0
    assert s["last_negative_gap_step"] == (n_early + 1) * 5120
    assert s["final_gap"] == 3.0 and s["score"] == 0.2
    assert s["final_length"] == sum(lengths[-10:]) / 10
    assert set(run_dirs(tmp_path, "reduced")) == {1}
    assert run_dirs(tmp_path, "reduced", absorbing_input="cost") == {}
    assert set(run_dirs(tmp_path, "x", absorbing_input="cost")) == {0}
    assert run_summary(tmp_path / "x_runs" / "humanoid__wail__d1__s0__bb")["last_negative_gap_step"] is None


def test_section_without_files_says_todo(tmp_path):
    text = "\n".join(section(tmp_path, str))
    assert "TODO" in text


def test_identical_quantities(tmp_path):
    from report.results_trap import identical_quantities

    for name, w1 in (("a", [1.0, 2.0, 3.0]), ("b", [1.0, 2.5])):
        d = tmp_path / name
        d.mkdir()
        with open(d / "metrics.jsonl", "w") as fh:
            for i, w in enumerate(w1):
                fh.write(json.dumps({"steps": 10 * (i + 1), "gap": -1.0 * i, "wail/w1_real": w,
                                     "time/wall_s": float(i + len(name))}) + "\n")
    cmp = identical_quantities(tmp_path / "a", tmp_path / "b")
    assert cmp["iterations"] == 2 and cmp["steps"] == 20
    assert cmp["same"] == ["gap", "steps"] and cmp["differ"] == ["wail/w1_real"]


def _row(task, algo, seed, score, steps=1_001_472, k=20):
    return {"task": task, "algo": algo, "seed": seed, "normalized_score": score, "steps": steps,
            "demos": 1, "demo_subsample": k, "status": "ok"}


def test_absorbing_pairs_pair_seeds_of_the_same_protocol_only():
    from report.results_trap import absorbing_pairs

    cost = {"rows": [_row("hopper", "wail", s, 0.9 + 0.01 * s) for s in range(5)]
            + [_row("walker", "wail", 0, 0.5)]}
    flag = {"hopper": {"rows": [_row("hopper", "wail", s, 0.8) for s in range(4)]
                       + [_row("hopper", "wail", 4, 0.8, k=1),         # another protocol: no pair
                          _row("hopper", "wail", 3, 0.1, k=1)]},       # beside seed 3's k = 20 row
            "walker": {"rows": [_row("walker", "wail", 0, 0.7, steps=1_003_520),  # one iteration off
                                _row("walker", "gail", 0, 0.1)]}}
    got = absorbing_pairs(cost, flag, "wail")
    assert got == {"hopper": [(s, 0.8, 0.9 + 0.01 * s) for s in range(4)],
                   "walker": [(0, 0.7, 0.5)]}
    assert absorbing_pairs(cost, flag, "gail") == {}


def test_five_seed_section_decides_only_at_five_seeds_all_on_one_side(monkeypatch):
    from report import results_trap as T

    def fake(name, higher):
        rows = [_row(t, a, s, (0.9 if higher else 0.5) + 0.01 * s)
                for t in T.FLAG_TABLES for a in ("wail", "gail") for s in range(5)]
        return {"rows": rows}

    for higher, verdict, default in ((True, "cost c higher", "ahead in every cell"),
                                     (False, "cost c lower", "the indicator stays")):
        docs = {T.FIVE_SEEDS: fake(T.FIVE_SEEDS, higher)}
        docs.update({n: {"rows": [_row(t, a, s, 0.7 + 0.001 * s) for a in ("wail", "gail")
                                  for s in range(5)]} for t, n in T.FLAG_TABLES.items()})
        monkeypatch.setattr(T, "load", docs.get)
        text = "\n".join(T.five_seed_section(lambda x, nd=3: f"{x:.{nd}f}"))
        # Humanoid's cells too are decided at 5 seeds here; the default reads Hopper and Walker2d
        assert text.count(f"| {verdict} |") == 2 * len(T.FLAG_TABLES), text
        assert default in text


def test_the_default_names_each_deciding_cell_and_its_verdict():
    from report.results_trap import default_reading

    v = {"mean": {"estimate": -0.3, "low": -0.5, "high": -0.1}, "p_above": 1.0, "p_below": 1 / 32}
    u = {"mean": {"estimate": 0.02, "low": -0.05, "high": 0.1}, "p_above": 0.5, "p_below": 0.8}
    up = {"mean": {"estimate": 0.2, "low": 0.1, "high": 0.3}, "p_above": 1 / 32, "p_below": 1.0}
    cells = [("hopper", "wail", 5, "undecided", u), ("walker", "wail", 5, "cost c lower", v),
             ("hopper", "gail", 5, "undecided", u), ("walker", "gail", 4, "undecided", u)]
    assert "not decided yet (3 of the 4" in default_reading(cells)
    cells[3] = ("walker", "gail", 5, "undecided", u)
    text = default_reading([*cells, ("humanoid", "wail", 3, "cost c higher", up)])
    assert text.startswith("**Default: the indicator stays**")
    assert "lower in Walker2d WAIL (-0.300 [-0.500, -0.100], sign test p = 0.031)" in text
    assert "does not separate in Hopper WAIL" in text
    # Humanoid's 3 seeds cannot move the default: quoted beside it, not among the deciding cells
    deciding, beside = text.split(" Beside them, with too few seeds")
    assert "Humanoid" not in deciding
    assert "Humanoid WAIL (0.200 [0.100, 0.300], sign test p = 0.031, 3 seeds)" in beside
    one_seed = default_reading([*cells, ("humanoid", "gail", 1, "undecided", u)])
    assert "Humanoid" not in one_seed and "Beside them" not in one_seed  # 1 seed: no interval
    assert "where it separates at all, it is worse" in text
    cells[0] = ("hopper", "wail", 5, "cost c higher", up)
    mixed = default_reading(cells)
    assert "is higher in Hopper WAIL" in mixed and "it is worse" not in mixed
    assert "ahead in every cell" in default_reading(
        [(t, a, 5, "cost c higher", up) for t in ("hopper", "walker") for a in ("wail", "gail")])
    assert "no cell separates" in default_reading(
        [(t, a, 5, "undecided", u) for t in ("hopper", "walker") for a in ("wail", "gail")])
