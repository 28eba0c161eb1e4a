"""studies.sweep_store: finished runs are committed, interrupted ones carried and resumed."""

from pathlib import Path

from studies import sweep_store


def _run(d: Path, finished: bool) -> Path:
    d.mkdir(parents=True)
    (d / "config.json").write_text("{}")
    (d / "metrics.jsonl").write_text("{}\n")
    (d / "checkpoint.pt").write_bytes(b"x" * 10)
    if finished:
        (d / "results.json").write_text("{}")
        (d / "final_model.pt").write_bytes(b"m")
    return d


def test_collect_then_restore_round_trip(tmp_path):
    runs = tmp_path / "sweep" / "runs"
    _run(runs / "a", finished=True)
    _run(runs / "b", finished=False)
    _run(runs / "c.stale1", finished=True)
    done, carry = tmp_path / "done", tmp_path / "carry"

    new = sweep_store.collect(runs, done, carry)
    assert [p.name for p in new] == ["a"]
    assert sorted(f.name for f in (done / "a").iterdir()) == sorted(sweep_store.KEEP)
    assert not (done / "a" / "checkpoint.pt").exists()  # scratch checkpoints are not committed
    assert sorted(f.name for f in (carry / "b").iterdir()) == sorted(sweep_store.CARRY)
    assert not (done / "c.stale1").exists()

    # the interrupted run finishes in a later session: it moves from carry to done
    (runs / "b" / "results.json").write_text("{}")
    assert [p.name for p in sweep_store.collect(runs, done, carry)] == ["b"]
    assert not carry.exists()
    assert sweep_store.collect(runs, done, carry) == []  # nothing new

    fresh = tmp_path / "fresh" / "runs"
    _run(tmp_path / "carry2" / "d", finished=False)
    out = sweep_store.restore(fresh, tmp_path / "carry2", done)
    assert sorted(p.name for p in out) == ["a", "b", "d"]
    assert (fresh / "d" / "checkpoint.pt").exists() and (fresh / "a" / "results.json").exists()
    (fresh / "a" / "results.json").write_text('{"kept": 1}')
    assert sweep_store.restore(fresh, done) == []  # an existing run directory is left alone
    assert (fresh / "a" / "results.json").read_text() == '{"kept": 1}'


def test_a_run_re_made_since_it_was_committed_is_copied_again(tmp_path):
    runs = tmp_path / "sweep" / "runs"
    _run(runs / "a", finished=True)
    done, carry = tmp_path / "done", tmp_path / "carry"
    sweep_store.collect(runs, done, carry)
    (runs / "a" / "results.json").write_text('{"normalized_score": 0.5}')  # re-run (stale)
    assert [p.name for p in sweep_store.collect(runs, done, carry)] == ["a"]
    assert (done / "a" / "results.json").read_text() == '{"normalized_score": 0.5}'


def test_cli_refuses_names_that_would_overwrite_other_results(capsys):
    import pytest

    for name in ("bench_continuous", "reward_lr", "../x"):
        with pytest.raises(SystemExit) as e:
            sweep_store.main(["collect", name, "--sweeps-dir", "/nonexistent"])
        assert e.value.code == 2
        assert "name:" in capsys.readouterr().err


def test_an_interrupted_copy_of_a_committed_run_is_not_carried(tmp_path):
    done, carry = tmp_path / "done", tmp_path / "carry"
    _run(tmp_path / "elsewhere" / "a", finished=True)
    sweep_store.collect(tmp_path / "elsewhere", done, carry)  # finished in another checkout
    _run(tmp_path / "here" / "a", finished=False)  # this checkout's stale restored copy
    assert sweep_store.collect(tmp_path / "here", done, carry) == []
    assert not carry.exists()


# ---------------------------------------------------------------------------- settle
GRID = """tasks = ["cartpole"]
algos = ["wail", "gail", "bc"]
demos = 1
seeds = [0]
steps = 256
out = "benchmarks/results/in_progress/tiny"
finished = "results/tiny_runs"
"""


def _point_run(sweep, algo: str, out: Path, finished: bool) -> Path:
    """A run directory whose config.json is the grid point's (so the sweep takes it for the
    point's run), finished or interrupted, without training anything."""
    import dataclasses
    import json

    p = next(p for p in sweep.points if p.algo == algo)
    d = _run(out / "runs" / p.name, finished=False)
    (d / "config.json").write_text(json.dumps({"config": dataclasses.asdict(p.config())}))
    if finished:
        (d / "results.json").write_text(json.dumps({"normalized_score": 0.5, "steps": 256}))
        (d / "final_model.pt").write_bytes(b"m")
    return d


def test_settle_commits_the_whole_grid_from_a_scratch_checkout(tmp_path, monkeypatch):
    import json

    from continuous.sweep import load_sweep

    scratch, main = tmp_path / "scratch", tmp_path / "main"
    (scratch / "grids").mkdir(parents=True)
    (main / "results").mkdir(parents=True)
    (scratch / "grids" / "tiny.toml").write_text(GRID)
    monkeypatch.chdir(scratch)
    sweep = load_sweep("grids/tiny.toml")
    out = Path("benchmarks/results/in_progress/tiny")
    wail = _point_run(sweep, "wail", out, finished=True)
    gail = _point_run(sweep, "gail", out, finished=False)
    # a narrowed copy of the grid (one learner) has rewritten out's table with one row
    (out / "sweep_results.json").write_text('{"rows": [{"algo": "wail"}]}')

    c = sweep_store.settle("grids/tiny.toml", dest=main)
    assert (c["ok"], c["points"], c["copied"], c["carried"]) == (1, 3, 1, 1)
    kept = main / "results" / "tiny_runs" / wail.name
    assert sorted(f.name for f in kept.iterdir()) == sorted(sweep_store.KEEP)
    carried = main / out / "runs" / gail.name
    assert sorted(f.name for f in carried.iterdir()) == sorted(sweep_store.CARRY)
    assert not (main / out / "runs" / wail.name).exists()
    table = json.loads((main / "results" / "tiny.json").read_text())
    assert table["sweep"] == "grids/tiny.toml" and table["n_runs"] == 3  # the whole grid
    assert [(r["algo"], r["status"]) for r in table["rows"]] == [
        ("wail", "ok"), ("gail", "pending"), ("bc", "pending")]
    assert table["rows"][0]["normalized_score"] == 0.5
    assert (main / "results" / "tiny.csv").read_text().count("\n") == 4
    assert sorted(p.name for p in (main / "results").iterdir()) == [
        "tiny.csv", "tiny.json", "tiny_runs"]  # no temporary left behind

    # GAIL finishes in the scratch checkout: its carried checkpoint gives way to the run
    (gail / "results.json").write_text('{"normalized_score": 0.25}')
    c = sweep_store.settle("grids/tiny.toml", dest=main)
    assert (c["ok"], c["copied"], c["removed"], c["carried"]) == (2, 1, 1, 0)
    assert not (main / out / "runs").exists()
    assert sweep_store.settle("grids/tiny.toml", dest=main)["copied"] == 0  # nothing new


def test_settle_in_the_same_checkout_removes_the_finished_checkpoints(tmp_path, monkeypatch):
    from continuous.sweep import load_sweep

    (tmp_path / "results").mkdir()
    (tmp_path / "tiny.toml").write_text(GRID)
    monkeypatch.chdir(tmp_path)
    out = Path("benchmarks/results/in_progress/tiny")
    sweep = load_sweep("tiny.toml")
    wail = _point_run(sweep, "wail", out, finished=True)
    bc = _point_run(sweep, "bc", out, finished=False)
    c = sweep_store.settle("tiny.toml")
    assert (c["ok"], c["copied"], c["removed"], c["carried"]) == (1, 1, 1, 0)
    assert not wail.exists() and (bc / "checkpoint.pt").exists()  # resumes where it is
    assert (Path("results/tiny_runs") / wail.name / "results.json").exists()


def test_settle_names_the_argument_it_cannot_use(tmp_path, monkeypatch, capsys):
    import pytest

    monkeypatch.chdir(tmp_path)
    Path("no_finished.toml").write_text(GRID.replace('finished = "results/tiny_runs"\n', ""))
    Path("bad_finished.toml").write_text(GRID.replace("tiny_runs", "tiny"))
    for grid, msg in [("missing.toml", "name:"), ("no_finished.toml", "names no `finished`"),
                      ("bad_finished.toml", "X_runs")]:
        with pytest.raises(SystemExit) as e:
            sweep_store.main(["settle", grid])
        assert e.value.code == 2 and msg in capsys.readouterr().err
    with pytest.raises(SystemExit):
        sweep_store.main(["settle", "no_finished.toml", "--dest", "nowhere"])
    assert "--dest" in capsys.readouterr().err
