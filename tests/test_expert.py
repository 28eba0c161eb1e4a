"""``continuous.expert``: training and export (trained and scripted experts), every bad input as
one ``error:`` line and exit 2, exports that never touch the shipped data unless asked, and
``--demo-actions sampled`` drawing the demonstrations' actions from the expert's policy."""

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from continuous.demos.files import load_demos
from continuous.envs import env_spec
from continuous.expert import build_config, main
from continuous.experts import trpo as expert_trpo
from continuous.experts.scripted import export_scripted
from continuous.experts.trpo import ExpertConfig, export_expert, train_expert
from continuous.networks import make_policy

torch.set_num_threads(1)
QUIET = dict(log=lambda *_: None)


def _args(run_dir, *extra):
    return ["--env", "cartpole", "--steps", "2048", "--n-envs", "2", "--steps-per-env", "256",
            "--run-dir", str(run_dir), "--n-demos", "2", "--final-episodes", "5",
            "--eval-every", "2", *extra]


@pytest.fixture(scope="module")
def expert_run(tmp_path_factory):
    """A run directory of a short CartPole expert training (copy it before exporting)."""
    run = tmp_path_factory.mktemp("expert") / "run"
    cfg, _ = build_config(_args(run))
    train_expert(cfg, **QUIET)
    return run


def _copy(run, tmp_path):
    d = tmp_path / "run"
    shutil.copytree(run, d)
    return d


def test_expert_training_and_export(tmp_path, expert_run):
    run = _copy(expert_run, tmp_path)
    cfg, _ = build_config(_args(run, "--out-dir", str(tmp_path / "data")))
    assert cfg.max_kl == 0.01  # CartPole's task default applies where no option was given
    stats = export_expert(cfg, **QUIET)
    assert stats["training_finished"] and stats["policy_steps"] <= stats["training_steps_total"]
    assert stats["expert_return"]["n_episodes"] == 5
    d = load_demos(tmp_path / "data" / "demos.npz", "cartpole")
    assert d.n_trajectories == 2
    assert np.mean(d.returns) == pytest.approx(stats["demos"]["mean_return"])
    assert stats["published"]["paper_expert"] == 500.0
    assert stats["demos"]["actions"] == "mean" and stats["demos"]["deterministic"] is True
    # the same export with a larger budget than was trained is labelled unfinished
    cfg, _ = build_config(_args(run, "--out-dir", str(tmp_path / "d2"), "--steps", "10000"))
    assert export_expert(cfg, **QUIET)["training_finished"] is False


def test_library_config_gets_the_task_defaults():
    cfg = ExpertConfig(env="cartpole")
    assert (cfg.max_kl, cfg.n_demos, cfg.scale_rewards) == (0.01, 10, False)
    assert ExpertConfig(env="hopper").max_kl == 0.02


def test_scripted_expert_export_is_labelled_and_loadable(tmp_path):
    cfg, _ = build_config(["--env", "mountaincar", "--scripted", "--out-dir", str(tmp_path),
                           "--n-demos", "2", "--final-episodes", "3"])
    stats = export_scripted(cfg, **QUIET)
    assert stats["scripted"] is True and stats["training_steps_total"] == 0
    assert stats["expert_return"]["n_episodes"] == stats["random_return"]["n_episodes"] == 3
    d = load_demos(tmp_path / "demos.npz", "mountaincar")
    assert d.n_trajectories == 2
    assert np.mean(d.returns) == pytest.approx(stats["demos"]["mean_return"])
    # the scripted controller reaches the goal, which a random policy never does in 200 steps
    assert stats["expert_return"]["mean"] > stats["random_return"]["mean"] == -200.0


# (CLI options, what the one-line error must say); FILE: a regular file, EMPTY: an empty
# directory, MISSING: a path that does not exist, RUN: the CartPole expert's run directory
BAD_CLI = [
    (["--env", "foo"], r"unknown env 'foo'"),
    (["--run-dir", "FILE"], r"run_dir: .* is a file, not a directory"),
    (["--run-dir", "FILE/sub"], r"run_dir: .* lies under .*, which is a file"),
    (["--export-only", "--run-dir", "EMPTY"],
     r"run_dir: no final\.pt, best\.pt or checkpoint\.pt in .*: nothing to export"),
    (["--export-only", "--run-dir", "MISSING"], r"run_dir: .* does not exist: nothing to export"),
    (["--n-demos", "0"], r"n_demos must be >= 1, got 0"),
    (["--steps", "-1"], r"steps must be >= 1, got -1"),
    (["--seed", "-1"], r"seed must satisfy 0 <= seed <= 2\*\*32 - 1"),
    (["--lam", "nan"], r"lam must be a finite number, got nan"),
    (["--demo-actions", "median"], r"demo_actions must be 'mean' or 'sampled', got 'median'"),
    (["--replace-shipped", "--out-dir", "MISSING"], r"replace_shipped .* do not also give out_dir"),
    (["--env", "mountaincar", "--scripted", "--demo-actions", "sampled"],
     r"scripted expert is deterministic"),
    (["--env", "acrobot", "--run-dir", "RUN", "--export-only"],
     r"run_dir: .* holds an expert run on CartPole-v1, not Acrobot-v1"),
    (["--env", "acrobot", "--run-dir", "RUN", "--steps", "10"],
     r"run_dir: .* holds an expert run on CartPole-v1, not Acrobot-v1"),
]


@pytest.mark.parametrize("argv,msg", BAD_CLI, ids=[" ".join(a) for a, _ in BAD_CLI])
def test_cli_bad_input_is_one_error_line_and_exit_2(tmp_path, expert_run, capsys, argv, msg):
    paths = {"FILE": tmp_path / "a_file", "EMPTY": tmp_path / "empty",
             "MISSING": tmp_path / "missing", "RUN": expert_run}
    paths["FILE"].write_text("x")
    paths["EMPTY"].mkdir()
    argv = [str(paths[a.split("/")[0]]) + a[len(a.split("/")[0]):]
            if a.split("/")[0] in paths else a for a in argv]
    if "--run-dir" not in argv:
        argv += ["--run-dir", str(tmp_path / "run")]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert re.search(msg, lines[0]), lines[0]
    assert not (tmp_path / "run").exists()  # nothing trained or written


def test_help_states_each_default_once(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "(default: '')" not in out and "(default: None)" not in out
    opts = re.split(r" (?=--[a-z])", out.split("options:")[1])
    for o in opts:
        assert o.count("default") <= 1, o
    assert "(default: scratch/experts/{env} under the working directory)" in out
    assert "(default: {run_dir}/export)" in out


def test_default_export_never_touches_the_shipped_data(tmp_path, expert_run, monkeypatch):
    shipped = tmp_path / "package_data"
    (shipped / "cartpole").mkdir(parents=True)
    (shipped / "cartpole" / "demos.npz").write_bytes(b"shipped")
    monkeypatch.setattr(expert_trpo, "DATA_DIR", shipped)
    run = _copy(expert_run, tmp_path)
    main(_args(run, "--export-only", "--final-episodes", "2"))
    assert sorted(p.name for p in (run / "export").iterdir()) == [
        "demos.npz", "expert_policy.pt", "stats.json"]
    assert (shipped / "cartpole" / "demos.npz").read_bytes() == b"shipped"
    # only --replace-shipped writes there
    main(_args(run, "--export-only", "--final-episodes", "2", "--replace-shipped"))
    assert load_demos(shipped / "cartpole" / "demos.npz", "cartpole").n_trajectories == 2


@pytest.mark.parametrize("actions", ["mean", "sampled"])
def test_demo_actions(tmp_path, expert_run, actions):
    """Replay the exported demos' observations through the exported policy: ``mean`` records
    its arg-max action exactly; ``sampled`` disagrees with it at the rate that the policy's
    own probabilities predict, sum_t (1 - p_t(argmax)), within 4 binomial standard deviations
    (+1 for discreteness)."""
    run = _copy(expert_run, tmp_path)
    out = tmp_path / "export"
    cfg, _ = build_config(_args(run, "--export-only", "--out-dir", str(out), "--n-demos", "10",
                                "--final-episodes", "2", "--demo-actions", actions))
    stats = export_expert(cfg, **QUIET)
    assert stats["demos"]["actions"] == actions == stats["config"]["demo_actions"]
    assert stats["demos"]["deterministic"] is (actions == "mean")
    spec = env_spec("cartpole")
    ck = torch.load(out / "expert_policy.pt", weights_only=False)
    policy = make_policy(spec, hidden=tuple(ck["hidden"]))
    policy.load_state_dict(ck["state_dict"])
    d = load_demos(out / "demos.npz", "cartpole")
    with torch.no_grad():
        o = torch.tensor(d.observations)
        mode = policy.mode(o).numpy()
        p_mode = policy.dist(o).probs.numpy()[np.arange(len(mode)), mode]
    mismatches = int(np.sum(mode != d.actions))
    if actions == "mean":
        assert mismatches == 0
    else:
        q = 1.0 - p_mode.astype(np.float64)
        assert q.sum() > 20  # the test has power: a barely trained policy is far from greedy
        assert abs(mismatches - q.sum()) <= 4 * np.sqrt(np.sum(q * (1 - q))) + 1


def test_stats_json_is_strict_json(tmp_path, expert_run):
    run = _copy(expert_run, tmp_path)
    cfg, _ = build_config(_args(run, "--export-only", "--final-episodes", "2"))
    export_expert(cfg, **QUIET)
    json.loads((Path(run) / "export" / "stats.json").read_text(),
               parse_constant=lambda c: pytest.fail(c))
