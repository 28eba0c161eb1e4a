"""Sweep runner: grid parsing and its errors, the shipped configs, and on a local Ray the smoke
grid, skip-on-rerun, resume of a half-finished sweep and a failing run that does not stop it."""

import dataclasses
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from continuous import sweep as sw
from continuous import train as train_mod
from continuous.sweep import SweepConfigError, load_sweep, parse_sweep, run_sweep
from continuous.train import TASK_DEFAULTS, train

torch.set_num_threads(1)
SWEEPS = sw.Path(sw.__file__).parent / "sweeps"
#: a tiny CartPole run (4 iterations of 2 x 32 steps), checkpoint after every iteration
TINY = dict(steps=256, n_envs=2, steps_per_env=32, eval_episodes=2, bc_init_epochs=0,
            bc_epochs=5, reward_minibatch=64, vf_epochs=1, checkpoint_every=1)


# ---------------------------------------------------------------------------- parsing
def test_grid_is_the_product_of_the_axes_with_per_task_tables():
    s = parse_sweep({"tasks": ["cartpole", "hopper"], "algos": ["wail", "bc"], "demos": [1, 4],
                     "seeds": [0, 1], "epsilon": [0.01, 0.001], "vf_epochs": 3,
                     "per_task": {"hopper": {"algos": ["wail"], "demos": [1, 4, 10],
                                             "steps": 1000, "epsilon": 0.1}}})
    cart = [p for p in s.points if p.task == "cartpole"]
    hop = [p for p in s.points if p.task == "hopper"]
    assert len(cart) == 2 * 2 * 2 * 2 and len(hop) == 1 * 3 * 2
    assert s.axes == ("epsilon",)
    assert {(p.algo, p.demos, p.seed, dict(p.overrides)["epsilon"]) for p in cart} == {
        (a, d, r, e) for a in ("wail", "bc") for d in (1, 4) for r in (0, 1)
        for e in (0.01, 0.001)}
    assert {p.demos for p in hop} == {1, 4, 10} and {p.algo for p in hop} == {"wail"}
    c = hop[0].config()
    assert (c.steps, c.epsilon, c.vf_epochs, c.env) == (1000, 0.1, 3, "hopper")
    c = cart[0].config()  # TASK_DEFAULTS under the sweep's keys
    assert c.n_envs == TASK_DEFAULTS["CartPole-v1"]["n_envs"] and c.vf_epochs == 3
    assert c.steps == TASK_DEFAULTS["CartPole-v1"]["steps"] and not c.progress
    assert len({p.name for p in s.points}) == len(s.points)  # one directory per point


def test_run_names_are_deterministic_and_follow_the_overrides():
    a = parse_sweep({"tasks": ["cartpole"], "algos": ["wail"], "epsilon": 1}).points[0]
    b = parse_sweep({"tasks": ["CartPole-v1"], "algos": ["wail"], "epsilon": 1.0}).points[0]
    c = parse_sweep({"tasks": ["cartpole"], "algos": ["wail"], "epsilon": 2.0}).points[0]
    assert a.name == b.name and a.name.startswith("cartpole__wail__d1__s0__")
    assert a.config() == b.config()
    assert c.name != a.name


@pytest.mark.parametrize("cfg,msg", [
    ({"tasks": ["hoper"], "algos": ["wail"]}, r"tasks\[0\]: unknown task 'hoper'"),
    ({"tasks": ["hopper"], "algos": ["wail"], "per_task": {"hoper": {"steps": 1}}},
     r"per_task\.hoper: unknown task"),
    ({"tasks": ["hopper"], "algos": ["wail"], "epsilom": 0.1},
     r"unknown key 'epsilom'.*did you mean 'epsilon'"),
    ({"tasks": ["hopper"], "algos": ["wail"], "per_task": {"hopper": {"stepz": 1}}},
     r"unknown key per_task\.hopper\.'stepz'"),
    ({"tasks": [], "algos": ["wail"]}, "empty grid: 'tasks'"),
    ({"tasks": ["hopper"], "algos": ["wail"], "demos": []}, "empty grid: demos"),
    ({"tasks": ["hopper"], "algos": ["wail"], "per_task": {"hopper": {"seeds": []}}},
     r"empty grid: per_task\.hopper\.seeds"),
    ({"tasks": ["hopper"], "algos": ["wail"], "steps": "many"}, "steps: expected int, got str"),
    ({"tasks": ["hopper"], "algos": ["wail"], "steps": 1.5}, "steps: expected int, got float"),
    ({"tasks": ["hopper"], "algos": ["wail"], "absorbing": 1}, "absorbing: expected bool"),
    ({"tasks": ["hopper"], "algos": ["wail"], "epsilon": [0.1, "x"]}, r"epsilon\[1\]: expected"),
    ({"tasks": ["hopper"], "algos": ["wail"], "env": "walker"}, "'env' is set by the sweep"),
    ({"tasks": ["hopper"], "algos": ["ppo"]}, r"algos\[0\]: unknown algo 'ppo'"),
    ({"tasks": ["hopper"]}, "missing key 'algos'"),
    ({"algos": ["wail"]}, "missing key 'tasks'"),
    ({"tasks": ["hopper", "Hopper-v5"], "algos": ["wail"]}, "duplicate"),
    ({"tasks": ["hopper"], "algos": ["wail"], "per_task": {"hopper": {"out": "x"}}},
     "only allowed at the top level"),
    # seeds and demos checked as train checks them, at parse time (not inside each Ray task)
    ({"tasks": ["hopper"], "algos": ["wail"], "seeds": [0, -1]},
     r"^seeds\[1\] must satisfy 0 <= seeds\[1\] <= 2\*\*32 - 1 = 4294967295, got -1"),
    ({"tasks": ["hopper"], "algos": ["wail"], "seeds": 2**40},
     r"^seeds must satisfy 0 <= seeds <= 2\*\*32 - 1"),
    ({"tasks": ["hopper"], "algos": ["wail"], "per_task": {"hopper": {"seeds": [-3]}}},
     r"^per_task\.hopper\.seeds\[0\] must satisfy"),
    ({"tasks": ["hopper"], "algos": ["wail"], "demos": [1, 0]}, r"^demos\[1\] must be >= 1, got 0"),
])
def test_config_errors_name_the_key(cfg, msg):
    with pytest.raises(SweepConfigError, match=msg):
        parse_sweep(cfg)


def test_toml_errors_name_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('tasks = ["hopper"]\nalgos = ["wail"]\nstepz = 3\n')
    with pytest.raises(SweepConfigError, match=r"bad\.toml: unknown key 'stepz'"):
        load_sweep(p)
    p.write_text("tasks = [\n")
    with pytest.raises(SweepConfigError, match="not valid TOML"):
        load_sweep(p)
    with pytest.raises(SystemExit) as e:
        sw.main([str(p), "--dry-run"])
    assert e.value.code == 2


def test_bad_seed_fails_at_dry_run(tmp_path, capsys):
    p = tmp_path / "neg.toml"
    p.write_text('tasks = ["cartpole"]\nalgos = ["wail"]\nseeds = [-1]\n')
    with pytest.raises(SystemExit) as e:
        sw.main([str(p), "--dry-run"])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and err.startswith("error: ") and "\n" not in err
    assert "neg.toml: seeds[0] must satisfy 0 <= seeds[0] <= 2**32 - 1" in err


def test_usage_error_is_one_line_and_a_pointer_to_help(capsys):
    with pytest.raises(SystemExit) as e:
        sw.main(["x.toml", "--max-workerz", "2"])
    assert e.value.code == 2
    assert capsys.readouterr().err.splitlines() == [
        "python -m continuous.sweep: error: unrecognized arguments: --max-workerz 2",
        "see 'python -m continuous.sweep --help'"]


def _free_port() -> int:
    """A local TCP port with nothing listening (bound, then released)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_address_with_nothing_listening_fails_at_once(tmp_path, capsys):
    """--address HOST:PORT where nothing listens: one error line naming the address within a
    few seconds (Ray itself retried for minutes), no cluster needed; a malformed address is
    named too."""
    import time

    toml = tmp_path / "one.toml"
    toml.write_text('tasks = ["cartpole"]\nalgos = ["bc"]\nbc_epochs = 1\n')
    addr = f"127.0.0.1:{_free_port()}"
    t0 = time.monotonic()
    with pytest.raises(SystemExit) as e:
        sw.main([str(toml), "--address", addr, "--out", str(tmp_path / "o"), "--no-progress"])
    assert time.monotonic() - t0 < 30  # the connection check is at most ADDRESS_TIMEOUT_S
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert e.value.code == 2 and len(err) == 1, err
    assert err[0].startswith(f"error: --address: no Ray cluster answers at {addr} ")
    assert "check that its head runs there" in err[0]
    with pytest.raises(SystemExit) as e:
        sw.main([str(toml), "--address", "nohost", "--out", str(tmp_path / "o"),
                 "--no-progress"])
    assert e.value.code == 2
    assert "--address: expected HOST:PORT (e.g. 127.0.0.1:6379) or 'auto', got 'nohost'" in (
        capsys.readouterr().err)
    with pytest.raises(ConnectionError, match=r"^--address: no Ray cluster answers"):
        sw.check_address(f"ray://{addr}", timeout=1.0)


def test_torn_results_json_is_not_a_finished_point(tmp_path, monkeypatch):
    """A results.json cut short (a kill while it was written) is neither counted as finished
    nor crashes the table: the point resumes from its checkpoint (or runs afresh without one)
    and ends with the results of the run that was cut off."""
    s = parse_sweep({"tasks": ["cartpole"], "algos": ["wail"], **TINY})
    (pt,) = s.points
    out = tmp_path / "sweep"
    d = out / "runs" / pt.name
    first = sw.execute_point(pt, d)
    assert first["status"] == "ok" and sw.point_status(pt, d) == "done"
    res = d / "results.json"
    good = res.read_bytes()
    for torn in (good[: len(good) // 2], b"", b"[]"):
        res.write_bytes(torn)
        assert sw.point_status(pt, d) == "resume"
    # the table of a sweep with a torn results.json: the point is pending, not a crash
    with monkeypatch.context() as m:
        m.setattr(sw, "_start_ray", lambda *a, **k: pytest.fail("table-only must not run"))
        rows = run_sweep(s, out, progress=False, plot=False, run=False)
    assert [r["status"] for r in rows] == ["pending"]
    again = sw.execute_point(pt, d)
    assert again["status"] == "ok" and again["action"] == "resume"
    assert json.loads(res.read_text())["eval_return_mean"] == first["results"][
        "eval_return_mean"]
    res.write_bytes(good[:10])
    (d / "checkpoint.pt").unlink()
    assert sw.point_status(pt, d) == "new"


def test_shipped_configs():
    smoke = load_sweep(SWEEPS / "smoke.toml")
    assert [(p.task, p.algo) for p in smoke.points] == [("cartpole", "wail"), ("cartpole", "bc")]
    assert all(p.config().steps <= 4096 for p in smoke.points)
    paper = load_sweep(SWEEPS / "paper.toml")
    per = {}
    for p in paper.points:
        per.setdefault(p.task, set()).add(p.demos)
    # dataset sizes of Tables tbl:fullexp and tbl:fullexp_reacher
    assert per["cartpole"] == per["acrobot"] == per["mountaincar"] == {1, 4, 7, 10}
    assert per["hopper"] == per["walker"] == per["halfcheetah"] == per["ant"] == {1, 4, 10, 25, 50}
    assert per["humanoid"] == per["reacher"] == {1, 4, 10, 25, 50, 80, 100}
    # budgets = batch x iterations of Tables tbl:trpo_parameters / tbl:wail_parameters
    budget = {"cartpole": 20000 * 200, "hopper": 50000 * 500, "ant": 50000 * 1500,
              "humanoid": 50000 * 1500, "reacher": 50000 * 200}
    for p in paper.points:
        c = p.config()
        if p.task in budget:
            assert c.steps == budget[p.task], p.task
            assert c.n_envs * c.steps_per_env == (20000 if p.task == "cartpole" else 50000)
        assert c.max_kl == 0.01 and c.damping == 0.01
    reduced = load_sweep(SWEEPS / "reduced.toml")
    assert len(reduced.points) == 9 * 3 * 3 + 3 * 3 * 3 * 3
    assert {p.task for p in reduced.points if p.demos == 25} == {"hopper", "walker",
                                                                "halfcheetah"}
    assert {p.config().demo_subsample for p in reduced.points if p.task == "hopper"} == {20}


# ---------------------------------------------------------------------------- on Ray
@pytest.fixture(scope="module")
def local_ray():
    """One local Ray for the module (start-up costs seconds), started as the sweep starts it;
    run_sweep then uses it as it is."""
    pytest.importorskip("ray")
    saved = {k: os.environ.get(k) for k in ("PYTHONPATH", "RAY_worker_niceness")}
    ray, started = sw._start_ray(None, num_cpus=2)
    assert started
    yield ray
    ray.shutdown()
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def test_local_workers_keep_the_drivers_priority(local_ray):
    """Ray's default would run them 15 nice levels below the driver (capped at 19)."""
    niceness = local_ray.remote(num_cpus=1)(lambda: os.nice(0))
    assert local_ray.get(niceness.remote()) == os.nice(0)


def _rows(out):
    return json.loads((out / "sweep_results.json").read_text())["rows"]


def _metric_lines(run_dir):
    return (run_dir / "metrics.jsonl").read_text().splitlines()


def test_smoke_sweep_then_rerun_skips_everything(local_ray, tmp_path, monkeypatch, capsys):
    out = tmp_path / "smoke"
    rows = run_sweep(load_sweep(SWEEPS / "smoke.toml"), out, progress=False)
    assert [(r["algo"], r["status"]) for r in rows] == [("wail", "ok"), ("bc", "ok")]
    for r in rows:
        res = json.loads((out / r["run_dir"] / "results.json").read_text())
        assert r["return_mean"] == res["eval_return_mean"] and r["steps"] == res["steps"]
        cfg = json.loads((out / r["run_dir"] / "config.json").read_text())["config"]
        assert cfg["env"] == "cartpole" and cfg["steps"] == 2048 and cfg["n_envs"] == 2
    assert rows[0]["steps"] == 2048 and rows[1]["steps"] == 0
    csv_lines = (out / "sweep_results.csv").read_text().splitlines()
    assert csv_lines[0].startswith("task,env_id,algo,demos,seed") and len(csv_lines) == 3
    assert (out / "sweep_normalized_score.png").read_bytes()[:4] == b"\x89PNG"
    table = (out / "sweep_results.json").read_bytes()
    stamps = {r["run_dir"]: os.stat(out / r["run_dir"] / "results.json").st_mtime_ns
              for r in rows}

    # second invocation (the CLI): nothing is submitted, nothing rewritten, same table
    def no_ray(address):
        raise AssertionError("a finished sweep must not start runs")

    monkeypatch.setattr(sw, "_start_ray", no_ray)
    capsys.readouterr()
    sw.main([str(SWEEPS / "smoke.toml"), "--out", str(out), "--no-progress"])
    assert "2 of 2 runs already finished (skipped)" in capsys.readouterr().out
    assert (out / "sweep_results.json").read_bytes() == table
    assert stamps == {r: os.stat(out / r / "results.json").st_mtime_ns for r in stamps}


def test_a_fresh_out_adopts_the_runs_finished_in_a_finished_folder(local_ray, tmp_path,
                                                                   monkeypatch, capsys):
    # a fresh clone has the committed finished runs ({grid}_runs) but not the sweep's out
    # folder: with `finished`, nothing finished is run again, and the table is the same
    first = tmp_path / "first"
    rows = run_sweep(load_sweep(SWEEPS / "smoke.toml"), first, progress=False, plot=False)
    monkeypatch.setattr(sw, "_start_ray", lambda *a, **k: pytest.fail("nothing to run"))
    sweep = dataclasses.replace(load_sweep(SWEEPS / "smoke.toml"),
                                finished=(str(tmp_path / "missing"), str(first / "runs")))
    fresh = tmp_path / "fresh"
    again = run_sweep(sweep, fresh, progress=False, plot=False)
    assert [(r["run_dir"], r["normalized_score"]) for r in again] == [
        (r["run_dir"], r["normalized_score"]) for r in rows]
    assert f"2 finished runs copied from {first / 'runs'}" in capsys.readouterr().out
    for r in rows:
        assert ((fresh / r["run_dir"] / "results.json").read_bytes()
                == (first / r["run_dir"] / "results.json").read_bytes())
    # another configuration in the finished folder is not taken for this grid's run
    other = parse_sweep({"tasks": ["cartpole"], "algos": ["wail"], **TINY,
                         "finished": str(first / "runs")})
    assert sw.adopt_finished(other, tmp_path / "other" / "runs") == {}
    # two sweeps of one grid started side by side: when the other has put the run in place
    # between the check and the copy, its copy stays, nothing fails and no temporary is left
    racing = tmp_path / "racing" / "runs"
    found = sw.finished_elsewhere

    def the_other_sweep_first(point, folders):
        folder = found(point, folders)
        shutil.copytree(Path(folder) / point.name, racing / point.name)
        (racing / point.name / "theirs").write_text("")
        return folder

    monkeypatch.setattr(sw, "finished_elsewhere", the_other_sweep_first)
    assert sw.adopt_finished(sweep, racing) == {}
    assert sorted(p.name for p in racing.iterdir()) == sorted(p.name for p in sweep.points)
    assert all((racing / p.name / "theirs").exists() for p in sweep.points)


def test_a_copy_abandoned_by_a_killed_sweep_is_removed_and_a_live_ones_is_kept(tmp_path):
    # a sweep killed in the middle of adopt_finished's copy leaves its hidden temporary behind;
    # the next adoption in that folder removes it, but not the copy of a sweep still running
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    runs = tmp_path / "runs"
    dead = runs / f".cartpole__wail__d1__s0__abc.{gone.pid}.x1y2{sw.ADOPT_SUFFIX}"
    live = runs / f".cartpole__wail__d1__s1__abc.{os.getpid()}.z3w4{sw.ADOPT_SUFFIX}"
    unnamed = runs / f".cartpole__wail__d1__s2__abc.k5q6{sw.ADOPT_SUFFIX}"
    for d in (dead, live, unnamed):
        (d / "deep").mkdir(parents=True)
        (d / "deep" / "results.json").write_text("{}")
    nothing_finished = dataclasses.replace(load_sweep(SWEEPS / "smoke.toml"), finished=())
    assert sw.adopt_finished(nothing_finished, runs) == {}
    assert not dead.exists() and live.is_dir() and unnamed.is_dir()
    assert sw.remove_abandoned_copies(runs) == []
    assert sw.remove_abandoned_copies(tmp_path / "missing") == []


@pytest.mark.parametrize("grid,match", [
    ({"finished": 3}, "finished: expected a folder"),
    ({"finished": ["a", 1]}, "finished: expected a folder"),
    ({"per_task": {"cartpole": {"finished": "a"}}}, "only allowed at the top level"),
])
def test_finished_is_a_top_level_folder_list(grid, match):
    with pytest.raises(SweepConfigError, match=match):
        parse_sweep({"tasks": ["cartpole"], "algos": ["wail"], **grid})


def test_half_finished_sweep_resumes(local_ray, tmp_path, monkeypatch):
    """Seed 0 finished by an earlier sweep, seed 1 interrupted (Ctrl-C in its 3rd iteration,
    checkpoint of iteration 2), seed 2 never started: the full sweep skips seed 0, resumes seed
    1 from its checkpoint to the same result as an uninterrupted run, runs seed 2."""
    grid = {"tasks": ["cartpole"], "algos": ["wail"], **TINY}
    out = tmp_path / "sweep"
    run_sweep(parse_sweep({**grid, "seeds": [0]}), out, progress=False, plot=False)
    full = parse_sweep({**grid, "seeds": [0, 1, 2]})
    p0, p1, p2 = full.points
    d0, d1, d2 = (out / "runs" / p.name for p in full.points)
    assert sw.point_status(p0, d0) == "done"
    before0 = (d0 / "results.json").read_bytes()
    # the table of a half-done grid, running nothing (--table-only)
    with monkeypatch.context() as m:
        m.setattr(sw, "_start_ray", lambda *a, **k: pytest.fail("table-only must not run"))
        rows = run_sweep(full, out, progress=False, plot=False, run=False)
    assert [r["status"] for r in rows] == ["ok", "pending", "pending"]
    assert [r["status"] for r in _rows(out)] == ["ok", "pending", "pending"]
    assert rows[0]["normalized_score"] is not None and rows[1]["normalized_score"] is None

    orig = train_mod.Trainer.adversarial_iteration
    calls = {"n": 0}

    def flaky(self):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return orig(self)

    monkeypatch.setattr(train_mod.Trainer, "adversarial_iteration", flaky)
    d1.mkdir(parents=True)
    with pytest.raises(SystemExit):
        train(p1.config(d1.parent), d1)
    monkeypatch.setattr(train_mod.Trainer, "adversarial_iteration", orig)
    assert sw.point_status(p1, d1) == "resume" and sw.point_status(p2, d2) == "new"
    first_lines = _metric_lines(d1)
    assert len(first_lines) == 2

    rows = run_sweep(full, out, progress=False, plot=False)
    assert [r["status"] for r in rows] == ["ok"] * 3
    assert (d0 / "results.json").read_bytes() == before0  # skipped
    assert _metric_lines(d1)[:2] == first_lines  # continued, not restarted (timings kept)
    # the resumed run equals an uninterrupted run of the same configuration
    ref = train(p1.config(tmp_path / "ref"), tmp_path / "ref" / "r")
    res1 = json.loads((d1 / "results.json").read_text())
    assert res1["eval_return_mean"] == ref["eval_return_mean"]
    assert res1["steps"] == ref["steps"] == 256

    def strip(lines):
        return [{k: v for k, v in json.loads(ln).items() if not k.startswith("time/")}
                for ln in lines]

    assert strip(_metric_lines(d1)) == strip(_metric_lines(tmp_path / "ref" / "r"))
    # a changed configuration is not taken for a finished run; a config.json written before
    # a TrainConfig field was added still matches (the field compares at its default)
    cfg_path = d2 / "config.json"
    stored = json.loads(cfg_path.read_text())
    del stored["config"]["demo_subsample"]
    cfg_path.write_text(json.dumps(stored))
    assert sw.point_status(p2, d2) == "done"
    stored["config"]["steps"] = 512
    cfg_path.write_text(json.dumps(stored))
    assert sw.point_status(p2, d2) == "stale"
    assert sw.config_difference(p2, d2) == ["steps"]
    # the same configuration on another demonstration file (a re-exported expert) is stale too
    stored["config"]["steps"] = 256
    stored["demo_sha256"] = "0" * 64
    cfg_path.write_text(json.dumps(stored))
    assert sw.config_difference(p2, d2) == ["demo_sha256"]
    assert sw.point_status(p2, d2) == "stale"
    del stored["demo_sha256"]  # recorded before the fingerprint: not checked
    cfg_path.write_text(json.dumps(stored))
    assert sw.point_status(p2, d2) == "done"


def test_failing_run_is_recorded_and_does_not_stop_the_others(local_ray, tmp_path, monkeypatch):
    # the table is rewritten after each finished run (then once at the end): what the table
    # says while the second run is going on is recorded here
    seen, write = [], sw.write_table
    monkeypatch.setattr(sw, "write_table", lambda rows, *a: seen.append(
        [r["status"] for r in rows]) or write(rows, *a))
    toml = tmp_path / "fail.toml"
    # epsilon = -1 passes the sweep's type check and raises in Trainer; it runs first, and with
    # one worker the second run starts only after the first has failed
    toml.write_text('tasks = ["cartpole"]\nalgos = ["wail"]\nepsilon = [-1.0, 0.01]\n'
                    + "".join(f"{k} = {v}\n" for k, v in TINY.items()))
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        sw.main([str(toml), "--out", str(out), "--max-workers", "1", "--no-progress"])
    assert e.value.code == 1
    bad, good = _rows(out)
    assert bad["status"] == "failed" and bad["epsilon"] == -1.0
    assert "epsilon must be > 0" in bad["error"] and bad["return_mean"] is None
    err = (out / bad["run_dir"] / "error.txt").read_text()
    assert "epsilon must be > 0" in err and "Traceback" in err
    assert good["status"] == "ok" and good["epsilon"] == 0.01 and good["steps"] == 256
    csv_text = (out / "sweep_results.csv").read_text()
    assert "failed" in csv_text and csv_text.splitlines()[0].count("epsilon") == 1
    assert (out / "sweep_normalized_score.png").exists()
    assert seen == [["failed", "pending"], ["failed", "ok"], ["failed", "ok"]]
    # --table-only keeps the failure (from error.txt) instead of calling it pending
    rows = run_sweep(load_sweep(toml), out, progress=False, plot=False, run=False)
    assert [r["status"] for r in rows] == ["failed", "ok"]
    assert "epsilon must be > 0" in rows[0]["error"]
    with pytest.raises(SystemExit) as e:
        sw.main([str(toml), "--out", str(tmp_path / "typo"), "--table-only"])
    assert e.value.code == 2 and not (tmp_path / "typo").exists()


def test_only_tasks_runs_part_of_the_grid_and_tabulates_all(local_ray, tmp_path, capsys):
    toml = tmp_path / "two.toml"
    toml.write_text('tasks = ["cartpole", "acrobot"]\nalgos = ["bc"]\n'
                    + "".join(f"{k} = {v}\n" for k, v in TINY.items()))
    out = tmp_path / "out"
    sw.main([str(toml), "--out", str(out), "--only-tasks", "CartPole-v1", "--no-progress"])
    assert "1 of 2 runs ok, 1 not run (--only-*)" in capsys.readouterr().out
    assert [(r["task"], r["status"]) for r in _rows(out)] == [("cartpole", "ok"),
                                                              ("acrobot", "pending")]
    for bad, msg in (("hopper", "not a task of this grid"), ("nosuch", "unknown task")):
        with pytest.raises(SystemExit) as e:
            sw.main([str(toml), "--out", str(out), "--only-tasks", bad, "--no-progress"])
        assert e.value.code == 2 and msg in capsys.readouterr().err


def test_only_algos_and_seeds_select_points_by_every_axis_and_name_a_typo():
    """The selection is the intersection of the three filters, counted against the grid's
    own Cartesian product; a value off an axis is an error naming the argument."""
    s = parse_sweep({"tasks": ["cartpole", "acrobot"], "algos": ["wail", "gail", "bc"],
                     "seeds": [0, 1, 2], "per_task": {}})
    pts = s.points
    assert sw.selected_points(s) == set(range(len(pts))) and len(pts) == 18
    want = {i for i, p in enumerate(pts)
            if p.task == "acrobot" and p.algo in ("wail", "bc") and p.seed == 2}
    got = sw.selected_points(s, only_tasks=["Acrobot-v1"], only_algos=["wail", "bc"],
                             only_seeds=[2])
    assert got == want and len(got) == 2
    assert len(sw.selected_points(s, only_seeds=[0, 1])) == 12
    for kw, msg in (({"only_algos": ["sac"]}, "only_algos: 'sac' is not on this grid's axis"),
                    ({"only_seeds": [7]}, "only_seeds: 7 is not on this grid's axis"),
                    ({"only_tasks": ["hopper"]}, "only_tasks: 'hopper' is not a task")):
        with pytest.raises(SweepConfigError, match=msg):
            sw.selected_points(s, **kw)


def test_dry_run_lists_only_the_selected_points(tmp_path, capsys):
    p = tmp_path / "grid.toml"
    p.write_text('tasks = ["cartpole"]\nalgos = ["wail", "gail"]\nseeds = [0, 1, 2]\n')
    sw.main([str(p), "--out", str(tmp_path / "out"), "--dry-run", "--only-seeds", "1,2",
             "--only-algos", "gail"])
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[1].rsplit("/", 1)[1].split("__")[1:4] for ln in lines[:-1]] == [
        ["gail", "d1", "s1"], ["gail", "d1", "s2"]]
    assert lines[-1] == "2 runs (of the grid's 6): 2 new"
    with pytest.raises(SystemExit) as e:
        sw.main([str(p), "--dry-run", "--only-seeds", "3"])
    assert e.value.code == 2 and "only_seeds: 3 is not on this grid's axis" in (
        capsys.readouterr().err)


def test_only_seeds_runs_part_of_the_grid_and_rejects_a_non_integer(local_ray, tmp_path,
                                                                    capsys):
    toml = tmp_path / "seeds.toml"
    toml.write_text('tasks = ["cartpole"]\nalgos = ["bc"]\nseeds = [0, 1]\n'
                    + "".join(f"{k} = {v}\n" for k, v in TINY.items()))
    out = tmp_path / "out"
    sw.main([str(toml), "--out", str(out), "--only-seeds", "1", "--only-algos", "bc",
             "--no-progress"])
    assert "1 of 2 runs ok, 1 not run (--only-*)" in capsys.readouterr().out
    assert [(r["seed"], r["status"]) for r in _rows(out)] == [(0, "pending"), (1, "ok")]
    for args, msg in ((["--only-seeds", "x1"], "--only-seeds: x1 is not an integer seed"),
                      (["--only-seeds", "5"], "only_seeds: 5 is not on this grid's axis"),
                      (["--only-algos", "gail"], "only_algos: 'gail' is not on this grid")):
        with pytest.raises(SystemExit) as e:
            sw.main([str(toml), "--out", str(out), *args, "--no-progress"])
        assert e.value.code == 2 and msg in capsys.readouterr().err


def test_the_table_names_a_runs_demonstrations_and_frozen_reward_axis_or_not(tmp_path):
    """A fixed demo_file / reward_from (not an axis) still gets its column, so a reader of the
    table (report.results_paper) cannot take those runs for runs on the shipped demos."""
    s = parse_sweep({"tasks": ["cartpole"], "algos": ["bc", "rl"], "demo_file": "x/demos.npz",
                     "per_task": {}})
    ok = {"status": "ok", "results": {"steps": 0, "normalized_score": 0.5}}
    rows = [sw.result_row(p, ok, tmp_path) for p in s.points if p.algo == "bc"]
    sw.write_table(rows, s.axes, tmp_path, "s.toml")
    doc = json.loads((tmp_path / "sweep_results.json").read_text())
    assert s.axes == () and "demo_file" in doc["columns"] and "reward_from" not in doc["columns"]
    assert doc["rows"][0]["demo_file"] == "x/demos.npz"
    rl = parse_sweep({"tasks": ["cartpole"], "algos": ["rl"], "reward_from": "env"}).points[0]
    assert sw.result_row(rl, ok, tmp_path)["reward_from"] == "env"
    plain = parse_sweep({"tasks": ["cartpole"], "algos": ["bc"]}).points[0]
    sw.write_table([sw.result_row(plain, ok, tmp_path)], (), tmp_path, "s.toml")
    doc = json.loads((tmp_path / "sweep_results.json").read_text())
    assert doc["columns"] == list(sw.COLUMNS)  # a grid on the shipped demos: as before


def test_grid_point_cli_args_reproduce_the_config():
    """The command recorded in config.json gives the same TrainConfig through the CLI parser."""
    import argparse

    from continuous._io import add_dataclass_arguments, dataclass_from_args

    p = parse_sweep({"tasks": ["cartpole"], "algos": ["gail"], "absorbing": False,
                     "epsilon": 0.5, "demo_subsample": 3}).points[0]
    ap = argparse.ArgumentParser()
    add_dataclass_arguments(ap, train_mod.TrainConfig)
    args = ap.parse_args(p.cli_args("runs"))
    over = {k: v for k, v in TASK_DEFAULTS["CartPole-v1"].items() if getattr(args, k) is None}
    assert dataclass_from_args(train_mod.TrainConfig, args, **over) == p.config("runs")


STUDY_GRIDS = sorted((SWEEPS.parents[1] / "studies").glob("*/*.toml"))


@pytest.mark.parametrize("toml", [*sorted(SWEEPS.glob("*.toml")), *STUDY_GRIDS],
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_shipped_sweep_expands_to_valid_configs(toml):
    # a typo in a shipped grid (or a demo file that is not there) fails here, not hours into a
    # sweep; check_config is what train() runs before it writes anything
    from continuous.train import check_config, demo_path

    sweep = load_sweep(toml)
    assert sweep.points
    for pt in sweep.points:
        cfg = check_config(pt.config())
        if cfg.demo_file:
            assert demo_path(cfg).is_file(), f"{toml.name}: {cfg.demo_file} is not there"


def test_every_shipped_grid_point_is_a_valid_run():
    # a grid whose point fails check_config would only fail when that run starts, maybe hours in
    from continuous.config import check_config

    root = SWEEPS.parent.parent
    grids = sorted(SWEEPS.glob("*.toml")) + sorted((root / "studies").glob("*/*.toml"))
    assert len(grids) > 10
    for path in grids:
        for p in load_sweep(path).points:
            try:
                check_config(p.config())
            except ValueError as e:
                raise AssertionError(f"{path.relative_to(root)}: {p.name}: {e}") from e
