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
