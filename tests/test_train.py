"""End-to-end: smoke runs of every algorithm on CartPole and Hopper, exact resume after Ctrl-C,
the CLI's --help, plots; every bad input of the CLI as one ``error:`` line and exit 2; stopping
by SIGINT / SIGTERM (also in the final evaluation) and resuming; resume's checks (checkpoint,
metrics, demo fingerprint, orphan files, conflicting flags); race-free run directories; task
defaults alike through the library and the CLI; and (slow) WAIL learning CartPole."""

import dataclasses
import json
import multiprocessing as mp
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from continuous import train as train_mod
from continuous import trainer as trainer_mod
from continuous.demos.dataset import Demonstrations, save_demos
from continuous.demos.files import shipped_demos_path
from continuous.envs import env_spec, resolve_env_id
from continuous.networks import ScalarNet, make_policy
from continuous.plot import plot_groups, plot_runs
from continuous.rewards import reward_inputs
from continuous.train import (
    BASE_DEFAULTS,
    TASK_DEFAULTS,
    TrainConfig,
    check_config,
    main,
    make_run_dir,
    resume,
    train,
)

ROOT = Path(__file__).resolve().parents[1]

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def demo_files(tmp_path_factory):
    """Short demonstration files recorded from untrained policies (no shipped data needed)."""
    d = tmp_path_factory.mktemp("demos")
    out = {}
    for env in ("cartpole", "hopper"):
        spec = env_spec(env)
        torch.manual_seed(0)
        demos = Demonstrations.from_policy(make_policy(spec), spec, 2, seed=0)
        out[env] = d / f"{env}.npz"
        save_demos(demos, out[env])
    return out


def _tiny(env, algo, demo_file, out, **kw):
    base = dict(env=env, algo=algo, demos=1, steps=64, seed=0, out=str(out),
                demo_file=str(demo_file), n_envs=2, steps_per_env=16, vf_epochs=1,
                reward_minibatch=32, bc_epochs=4, bc_init_epochs=2, eval_episodes=2,
                progress=False, checkpoint_every=1)
    base.update(kw)
    return TrainConfig(**base)


@pytest.mark.parametrize("env", ["cartpole", "hopper"])
@pytest.mark.parametrize("algo", ["wail", "gail", "bc"])
def test_smoke_every_algo(tmp_path, demo_files, env, algo):
    cfg = _tiny(env, algo, demo_files[env], tmp_path)
    res = train(cfg)
    (run_dir,) = tmp_path.iterdir()
    assert run_dir.name.startswith(f"{env}__{algo}__d1__s0__")
    for f in ("config.json", "metrics.jsonl", "checkpoint.pt", "results.json", "final_model.pt"):
        assert (run_dir / f).exists(), f
    recs = [json.loads(ln) for ln in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert len(recs) >= 2
    assert res["eval_episodes"] == 2 and np.isfinite(res["eval_return_mean"])
    if algo == "bc":
        assert res["steps"] == 0 and "bc/loss" in recs[-1]
    else:
        assert res["steps"] == 64
        key = "wail/dual_objective" if algo == "wail" else "gail/disc_loss"
        assert all(np.isfinite(r[key]) for r in recs)
        assert all(r["trpo/kl"] <= cfg.max_kl * (1 + 1e-6) for r in recs)


def test_absorbing_input_cost_is_saved_and_reloaded(tmp_path, demo_files):
    """absorbing_input 'cost': the trainer's scaler carries the absorbing cost as the
    absorbing input; final_model.pt stores it, and the frozen reward reloaded from the run
    gives the trainer's rewards (the absorbing one included). 'flag' keeps the indicator 1."""
    from continuous.rewards import FrozenReward

    res = train(_tiny("hopper", "wail", demo_files["hopper"], tmp_path,
                      absorbing_input="cost"))
    run_dir = Path(res["run_dir"])
    doc = json.loads((run_dir / "config.json").read_text())
    final = torch.load(run_dir / "final_model.pt", weights_only=False)
    assert doc["config"]["absorbing_input"] == "cost"
    assert final["scaler"]["absorbing_flag"] == pytest.approx(doc["absorbing_cost"])
    frozen = FrozenReward.from_run(run_dir)
    assert frozen.scaler.absorbing_flag == pytest.approx(doc["absorbing_cost"])
    feats = torch.zeros(2, frozen.scaler.mean.shape[0])
    absorbing = torch.tensor([False, True])
    net = ScalarNet(feats.shape[1] + 1)
    net.load_state_dict(final["reward_net"])
    x = torch.cat([(feats - frozen.scaler.mean) / frozen.scaler.std * torch.tensor([[1.0], [0.0]]),
                   torch.tensor([[0.0], [doc["absorbing_cost"]]])], 1)
    with torch.no_grad():
        want = net(x).double().numpy()
    assert np.allclose(frozen(feats, absorbing), want, rtol=1e-6, atol=1e-6)
    flag = train(_tiny("hopper", "wail", demo_files["hopper"], tmp_path / "flag"))
    assert torch.load(Path(flag["run_dir"]) / "final_model.pt",
                      weights_only=False)["scaler"]["absorbing_flag"] == 1.0


@pytest.mark.parametrize("kw,msg", [
    (dict(policy_init="xavier"), "policy_init must be one of torch, orthogonal; got 'xavier'"),
    (dict(policy_hidden="64,x"), "policy_hidden must be comma-separated positive layer widths"),
    (dict(policy_hidden="64,0"), "policy_hidden must be comma-separated positive layer widths"),
    (dict(cost_route="mm"), "cost_route must be one of direct, matmul; got 'mm'"),
])
def test_policy_network_validation(kw, msg):
    with pytest.raises(ValueError, match=msg):
        check_config(TrainConfig(env="hopper", **kw))


def test_policy_hidden_given_as_a_tuple_is_stored_as_text():
    assert TrainConfig(env="hopper", policy_hidden=(64, 64)).policy_hidden == "64,64"


def test_policy_width_and_init_are_trained_saved_and_reloaded(tmp_path, demo_files):
    """A 64 x 64 orthogonally initialised policy trains, and its final policy reloads (the
    widths read from the saved weights) to the same actions as the trainer's."""
    from continuous.runs import load_final_policy

    res = train(_tiny("hopper", "gail", demo_files["hopper"], tmp_path, policy_hidden="64,64",
                      policy_init="orthogonal", bc_init_epochs=0))
    run_dir = Path(res["run_dir"])
    final = torch.load(run_dir / "final_model.pt", weights_only=False)
    assert final["policy"]["mean_net.0.weight"].shape[0] == 64
    pol = load_final_policy(run_dir, env_spec("hopper"))
    obs = torch.randn(4, env_spec("hopper").obs_dim)
    ref = make_policy(env_spec("hopper"), (64, 64))
    ref.load_state_dict(final["policy"])
    with torch.no_grad():
        assert torch.equal(pol.mode(obs), ref.mode(obs))


def test_absorbing_input_validation():
    with pytest.raises(ValueError, match="absorbing_input must be one of flag, cost; got 'big'"):
        check_config(TrainConfig(env="hopper", absorbing_input="big"))


def _metrics(run_dir):
    recs = [json.loads(ln) for ln in (run_dir / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if not k.startswith("time/")} for r in recs]


@pytest.mark.parametrize("kw,msg", [
    (dict(cost_obs_groups="qpos,qacc"),
     r"cost_obs_groups: unknown group 'qacc' \(Hopper-v5's groups: qpos, qvel; the actions "
     r"are always kept\)"),
    (dict(cost_obs_groups=","), r"cost_obs_groups: ',' selects no group \(Hopper-v5's groups"),
    (dict(env="cartpole", cost_obs_groups="qpos"),
     r"cost_obs_groups: CartPole-v1 has no named observation groups \(tasks with groups: "
     r"Hopper-v5"),
    (dict(algo="bc", cost_obs_groups="qpos"), r"cost_obs_groups chooses what a WAIL / GAIL "
                                              r"reward sees; algo 'bc' learns no reward"),
])
def test_cost_obs_groups_validation(kw, msg):
    with pytest.raises(ValueError, match=msg) as e:
        check_config(TrainConfig(**{"env": "hopper", **kw}))
    assert "\n" not in str(e.value)


def test_cost_obs_groups_reward_is_saved_and_reloaded_as_trained(tmp_path, demo_files):
    """A WAIL run whose cost sees Hopper's qvel and the actions: the reward net takes
    6 + 3 + 1 inputs, final_model.pt's scaler carries the columns, and the frozen reward of
    the run (reward transfer) and the plot's reward give the trainer's reward-net values on
    the same features (absorbing rows included); the cost shares logged are qvel's and the
    actions' only."""
    from continuous._io import atomic_write_json
    from continuous.plot import LearnedReward
    from continuous.rewards import FrozenReward

    cfg = check_config(_tiny("hopper", "wail", demo_files["hopper"], tmp_path,
                             cost_obs_groups="qvel", log_cost_shares=True,
                             reward_minibatch=256))
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    trainer = train_mod.Trainer(cfg, run_dir)
    atomic_write_json({"config": dataclasses.asdict(cfg)}, run_dir / "config.json")
    trainer.run()
    assert trainer.reward_net.net[0].weight.shape[1] == 6 + 3 + 1
    np.testing.assert_array_equal(trainer.scaler.columns.numpy(), np.arange(5, 14))
    final = torch.load(run_dir / "final_model.pt", weights_only=False)
    np.testing.assert_array_equal(np.asarray(final["scaler"]["columns"]), np.arange(5, 14))
    torch.manual_seed(5)
    feats = torch.randn(7, 14) * 2
    absorbing = torch.tensor([False, True, False, False, False, True, False])
    want = trainer._reward_fn()(feats, absorbing)
    with torch.no_grad():
        direct = trainer.reward_net(reward_inputs(feats, absorbing, trainer.scaler)).numpy()
    np.testing.assert_array_equal(want, direct)
    np.testing.assert_array_equal(FrozenReward.from_run(run_dir)(feats, absorbing), want)
    real = ~absorbing
    np.testing.assert_allclose(LearnedReward.from_run(run_dir)(feats[real]), want[real.numpy()],
                               rtol=0, atol=1e-6)
    for r in _metrics(run_dir):
        shares = {k: v for k, v in r.items() if k.startswith("cost_share/")}
        assert set(shares) == {"cost_share/qvel", "cost_share/actions"}
        assert sum(shares.values()) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("algo", ["wail", "gail"])
def test_log_cost_shares_changes_no_training_number(tmp_path, demo_files, algo):
    """A tiny Hopper run with log_cost_shares has the metrics of the run without it, apart
    from the cost_share/ keys (qpos, qvel, actions: in [0, 1], summing to 1), and the same
    final evaluation."""
    # 256 draws: real samples on both sides (a falling policy's mass is mostly absorbing)
    off = train(_tiny("hopper", algo, demo_files["hopper"], tmp_path / "off",
                      reward_minibatch=256))
    on = train(_tiny("hopper", algo, demo_files["hopper"], tmp_path / "on",
                     reward_minibatch=256, log_cost_shares=True))
    m_off, m_on = _metrics(Path(off["run_dir"])), _metrics(Path(on["run_dir"]))
    assert len(m_on) == len(m_off) >= 2
    for a, b in zip(m_on, m_off, strict=True):
        shares = {k: a.pop(k) for k in list(a) if k.startswith("cost_share/")}
        assert a == b
        assert set(shares) == {"cost_share/qpos", "cost_share/qvel", "cost_share/actions"}
        assert all(0 <= v <= 1 for v in shares.values())
        assert sum(shares.values()) == pytest.approx(1.0, rel=1e-12)
    for k in ("eval_return_mean", "eval_return_std", "steps"):
        assert on[k] == off[k]


@pytest.mark.parametrize("algo", ["wail", "bc"])
def test_resume_after_interrupt_reproduces_uninterrupted_run(tmp_path, demo_files, monkeypatch,
                                                             algo):
    kw = dict(steps=6 * 32, bc_epochs=6, checkpoint_every=2)
    cfg_a = _tiny("cartpole", algo, demo_files["cartpole"], tmp_path / "a", **kw)
    res_a = train(cfg_a)
    (dir_a,) = (tmp_path / "a").iterdir()

    # interrupt the second run with Ctrl-C during its 4th iteration
    method = "adversarial_iteration" if algo != "bc" else "bc_iteration"
    orig = getattr(train_mod.Trainer, method)
    calls = {"n": 0}

    def flaky(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return orig(self, *a, **k)

    monkeypatch.setattr(train_mod.Trainer, method, flaky)
    cfg_b = _tiny("cartpole", algo, demo_files["cartpole"], tmp_path / "b", **kw)
    with pytest.raises(SystemExit) as exc:
        train(cfg_b)
    assert exc.value.code == 130
    (dir_b,) = (tmp_path / "b").iterdir()
    assert len(_metrics(dir_b)) == 3 and not (dir_b / "results.json").exists()
    monkeypatch.setattr(train_mod.Trainer, method, orig)
    res_b = resume(dir_b)
    assert _metrics(dir_b) == _metrics(dir_a)
    assert res_b["eval_return_mean"] == res_a["eval_return_mean"]
    assert res_b["steps"] == res_a["steps"]


def test_missing_demos_message(tmp_path, monkeypatch):
    cfg = TrainConfig(env="cartpole", demo_file=str(tmp_path / "none.npz"), out=str(tmp_path),
                      progress=False)
    with pytest.raises(FileNotFoundError, match=r"demo_file: .*none\.npz does not exist"):
        train(cfg)
    # a task without shipped demonstrations says how to make them (every task ships some now:
    # an empty data directory stands in for a checkout without them)
    import continuous.demos.files as demos_mod

    monkeypatch.setattr(demos_mod, "DATA_DIR", tmp_path / "no_data")
    cfg = TrainConfig(env="ant", out=str(tmp_path), progress=False)
    with pytest.raises(FileNotFoundError, match=r"python -m continuous\.expert --env ant"):
        train(cfg)
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("field,value,msg", [("algo", "ppo", "algo must be one of"),
                                             ("epsilon", 0.0, "epsilon must be > 0"),
                                             ("reward_steps", 0, "reward_steps must be >= 1"),
                                             ("gamma", 1.0, "gamma"),
                                             ("obs_norm_warmup", -1,
                                              "obs_norm_warmup must be >= 0"),
                                             ("obs_norm_warmup", 128,
                                              "obs_norm_warmup is for runs that start from a "
                                              "fresh policy")])
def test_config_validation(tmp_path, demo_files, field, value, msg):
    cfg = dataclasses.replace(_tiny("cartpole", "wail", demo_files["cartpole"], tmp_path),
                              **{field: value})
    with pytest.raises(ValueError, match=msg):
        train(cfg)
    assert not any(tmp_path.iterdir())  # no empty run directory left behind


def test_help_lists_field_docstrings(capsys):
    with pytest.raises(SystemExit):
        train_mod.main(["--help"])
    out = capsys.readouterr().out
    assert "--epsilon" in out and "OT regularisation epsilon" in out
    assert "--resume" in out and "--algo" in out


def test_plot_writes_png(tmp_path, demo_files):
    train(_tiny("cartpole", "wail", demo_files["cartpole"], tmp_path / "r"))
    (run_dir,) = (tmp_path / "r").iterdir()
    png = plot_runs([run_dir], tmp_path / "c.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    png = plot_groups([run_dir], tmp_path / "g.png", keys=("train/episode_return",))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ------------------------------------------------------------------ the CLI: bad input


def _cli(demo_file, out, *extra):
    """Arguments of a tiny CartPole WAIL run of the CLI (later options override earlier)."""
    return ["--env", "cartpole", "--demo-file", str(demo_file), "--out", str(out),
            "--no-progress", "--steps", "64", "--n-envs", "2", "--steps-per-env", "16",
            "--vf-epochs", "1", "--reward-minibatch", "32", "--eval-episodes", "2",
            "--checkpoint-every", "1", *extra]

def test_demo_subsample_feeds_the_expert_occupancy_and_bc(tmp_path, demo_files, monkeypatch):
    """--demo-subsample k: the reward sees and BC fits exactly the kept pairs."""
    from continuous.demos.dataset import subsample_demos

    cfg = _tiny("hopper", "bc", demo_files["hopper"], tmp_path, demos=2, demo_subsample=4)
    tr = train_mod.Trainer(cfg, tmp_path)
    sub = subsample_demos(tr.demos, 4, seed=cfg.seed)
    assert 0 < sub.rows.size < tr.demos.observations.shape[0]
    assert int((~tr.expert.absorbing).sum()) == sub.rows.size
    seen = {}

    def fake_fit(policy, opt, obs, act, *a, **k):
        seen["obs"], seen["act"] = obs, act
        return [0.0]

    monkeypatch.setattr(trainer_mod, "fit_bc", fake_fit)
    tr.bc_iteration(1)
    np.testing.assert_array_equal(seen["obs"], tr.demos.observations[sub.rows])
    np.testing.assert_array_equal(seen["act"], tr.demos.actions[sub.rows])
    with pytest.raises(ValueError, match="demo_subsample"):
        train_mod.Trainer(dataclasses.replace(cfg, demo_subsample=0), tmp_path)


def test_bc_protocol_gail_runs_fit_bc_validated_once_on_the_kept_pairs(tmp_path, demo_files,
                                                                        monkeypatch):
    """--bc-protocol gail: one iteration of GAIL's protocol (shortened here) on the subsampled
    pairs, its split and kept snapshot in the metrics, then the usual evaluation."""
    from continuous.demos.dataset import subsample_demos
    from continuous.rl.bc import fit_bc_validated

    calls = []

    def spy(policy, opt, obs, act, **kw):
        calls.append((np.array(obs), kw))
        return fit_bc_validated(policy, opt, obs, act, steps=30, eval_every=10, **kw)

    monkeypatch.setattr(trainer_mod, "fit_bc_validated", spy)
    cfg = _tiny("hopper", "bc", demo_files["hopper"], tmp_path, demos=2, demo_subsample=2,
                bc_protocol="gail")
    tr = train_mod.Trainer(cfg, tmp_path)
    res = tr.run()
    assert len(calls) == 1
    sub = subsample_demos(tr.demos, 2, seed=cfg.seed)
    np.testing.assert_array_equal(calls[0][0], tr.demos.observations[sub.rows])
    lines = (tmp_path / "metrics.jsonl").read_text().splitlines()
    m = json.loads(lines[-1])
    assert len(lines) == 1 and m["bc/steps"] == 30 and m["bc/best_step"] in (0, 10, 20, 30)
    assert m["bc/train_pairs"] + m["bc/val_pairs"] == sub.rows.size
    assert m["bc/val_error"] <= m["bc/val_error_initial"]
    assert res["steps"] == 0 and np.isfinite(res["eval_return_mean"])


def _main_error(argv, capsys) -> str:
    """Run the CLI in-process; assert exit code 2 and one ``error:`` line; return it."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines[-1].startswith("error: "), err
    assert not any(ln.startswith("run directory") for ln in lines), err
    return lines[-1]


# (extra CLI options, what the one-line error must say); files: "FILE" -> a regular file,
# "TEXT" -> a non-npz text file, "NPY" -> a .npy array file (created by the test)
BAD_CLI = [
    (["--seed", "-1"], r"seed must satisfy 0 <= seed <= 2\*\*32 - 1 = 4294967295, got -1"),
    (["--seed", str(2**70)], r"seed must satisfy 0 <= seed <= 2\*\*32 - 1"),
    (["--out", "FILE"], r"out: .* is a file, not a directory"),
    (["--out", "FILE/sub"], r"out: .* lies under .*, which is a file"),
    (["--reward-minibatch", "1000000"],
     r"reward_minibatch: each WAIL reward step on n \+ n = 1000000 \+ 1000000 samples holds "
     r"\(n x n\) cost matrices, which would need about 43\.7 TiB of memory, more than the "
     r"limit of .*; use a smaller --reward-minibatch \(default 512\)"),
    (["--reward-lr", "inf"], r"reward_lr must be a finite number, got inf"),
    (["--entropy-weight", "nan"], r"entropy_weight must be a finite number, got nan"),
    (["--absorbing-cost", "nan"], r"absorbing_cost must be a finite number, got nan"),
    (["--max-kl=-inf"], r"max_kl must be a finite number"),
    (["--demo-file", "MISSING"], r"demo_file: .*missing\.npz does not exist"),
    (["--demo-file", "TEXT"], r"is not an \.npz demonstration file .*: it is not a zip archive"),
    (["--demo-file", "NPY"], r"is not an \.npz demonstration file .*: it is a single \.npy"),
    (["--algo", "foo"], r"algo must be one of wail, gail, bc(, rl)?; got 'foo'"),
    (["--env", "foo"], r"unknown env 'foo'"),
    (["--regularization", "l1"], r"regularization must be 'l2' or 'entropic'"),
    (["--steps", "-5"], r"steps must be >= 0, got -5"),
    (["--steps", str(10**30)], r"steps must be <= 10000000000 \(10\*\*10: at a few thousand "
                               r"environment steps per second a larger budget runs for months\), "
                               r"got 1000000000000000000000000000000"),
    (["--demo-subsample", "100000"],
     r"demo_subsample: a period of 100000 is longer than the longest demonstration used "
     r"\(\d+ steps, 1 trajectory\): each trajectory would keep a single pair"),
    (["--demos", "5"], r"asked for 5 demonstrations, the file has only 2"),
    (["--gamma", "1"], r"need 0 < gamma < 1"),
    (["--demo-subsample", "0"], r"demo_subsample must be >= 1, got 0"),
    (["--bc-protocol", "best"], r"bc_protocol must be one of epochs, gail; got 'best'"),
    (["--bc-protocol", "gail"], r"bc_protocol 'gail' is for algo bc; the BC initialisation of "
                                r"wail runs bc_init_epochs epochs"),
    (["--resume", "MISSING"], r"resume: .*missing\.npz does not exist"),
]


@pytest.mark.parametrize("extra,msg", BAD_CLI, ids=[" ".join(e) for e, _ in BAD_CLI])
def test_cli_bad_input_is_one_error_line_and_exit_2(tmp_path, demo_files, capsys, extra, msg):
    files = {"FILE": tmp_path / "a_file", "TEXT": tmp_path / "demos.txt",
             "NPY": tmp_path / "demos.npy", "MISSING": tmp_path / "missing.npz"}
    files["FILE"].write_text("x")
    files["TEXT"].write_text("not demonstrations\n")
    np.save(files["NPY"], np.zeros(3))
    extra = [str(files[e.split("/")[0]]) + e[len(e.split("/")[0]):]
             if e.split("/")[0] in files else e for e in extra]
    out = tmp_path / "runs"
    line = _main_error(_cli(demo_files["cartpole"], out, *extra), capsys)
    assert re.search(msg, line), line
    assert not out.exists() or not any(out.iterdir())  # no (partial) run directory


def test_reward_minibatch_guard_is_wail_refs_memory_limit(tmp_path, demo_files, monkeypatch,
                                                         capsys):
    """The guard of check_config is wail_ref's: the same limit (WAIL_REF_MEMORY_LIMIT, else half
    the RAM) and the same message; at 1 GiB a minibatch of 5000 (1.12 GiB) is refused (it used
    to be compared with all of the physical memory), 4096 (768 MiB) passes."""
    from wail_ref import _validation

    monkeypatch.setenv(_validation.MEMORY_LIMIT_ENV, "1GiB")
    base = _tiny("cartpole", "wail", demo_files["cartpole"], tmp_path)
    check_config(dataclasses.replace(base, reward_minibatch=4096))
    with pytest.raises(ValueError, match=r"^reward_minibatch: .* about 1\.12 GiB of memory, more "
                                         r"than the limit of 1 GiB \(WAIL_REF_MEMORY_LIMIT=1GiB\)"):
        check_config(dataclasses.replace(base, reward_minibatch=5000))
    check_config(dataclasses.replace(base, algo="gail", reward_minibatch=5000))  # no cost matrix
    line = _main_error(_cli(demo_files["cartpole"], tmp_path / "runs", "--reward-minibatch",
                            "5000"), capsys)
    assert "more than the limit of 1 GiB (WAIL_REF_MEMORY_LIMIT=1GiB)" in line
    monkeypatch.setenv(_validation.MEMORY_LIMIT_ENV, "lots")
    with pytest.raises(ValueError, match=r"^WAIL_REF_MEMORY_LIMIT: expected a positive number"):
        check_config(base)


def test_usage_errors_are_the_error_line_and_a_pointer_to_help(capsys):
    """argparse's own errors (an unknown option, a value of the wrong type): the error line and
    where the help is, not 37 lines of usage first."""
    for argv, msg in ((["--stepz", "10"], "unrecognized arguments: --stepz 10"),
                      (["--steps", "1e5"], "argument --steps: invalid int value: '1e5'")):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert err.splitlines() == [f"python -m continuous.train: error: {msg}",
                                    "see 'python -m continuous.train --help'"]


def test_help_states_the_steps_limit_and_what_steps_0_does(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert ("At most 10000000000 (10**10). 0 trains nothing: the run evaluates the initial "
            "policy (after the BC initialisation, if bc_init_epochs > 0)") in out


# ------------------------------------------------------------------ resume: bad checkpoints


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, demo_files):
    """A finished tiny CartPole WAIL run (copy it before changing it)."""
    out = tmp_path_factory.mktemp("tiny")
    res = train(_tiny("cartpole", "wail", demo_files["cartpole"], out))
    return Path(res["run_dir"])


def _copy(run_dir, tmp_path):
    d = tmp_path / run_dir.name
    shutil.copytree(run_dir, d)
    return d


BAD_CHECKPOINT = [
    ("truncated", lambda b: b[: len(b) // 2], r"is not a readable checkpoint"),
    ("random-bytes", lambda b: np.random.default_rng(0).bytes(4096),
     r"is not a readable checkpoint"),
    ("empty", lambda b: b"", r"is empty \(0 bytes\)"),
    ("wrong-object", [1, 2, 3], r"holds a list, not a continuous\.train checkpoint"),
    ("dict-missing-keys", {"policy": {}, "best_eval": 1.0},
     r"not a continuous\.train checkpoint \(it is an expert-training checkpoint"),
]


@pytest.mark.parametrize("name,corrupt,msg", BAD_CHECKPOINT, ids=[c[0] for c in BAD_CHECKPOINT])
def test_resume_bad_checkpoint_is_one_error_line(tmp_path, tiny_run, capsys, name, corrupt, msg):
    d = _copy(tiny_run, tmp_path)
    ck = d / "checkpoint.pt"
    if callable(corrupt):
        ck.write_bytes(corrupt(ck.read_bytes()))
    else:
        torch.save(corrupt, ck)
    line = _main_error(["--resume", str(d)], capsys)
    assert re.search(msg, line), line


def test_resume_without_checkpoint_or_dir(tmp_path, capsys):
    assert "does not exist" in _main_error(["--resume", str(tmp_path / "nope")], capsys)
    assert "no checkpoint.pt in" in _main_error(["--resume", str(tmp_path)], capsys)


def test_resume_reads_a_checkpoint_without_later_fields_with_the_values_it_ran_on(
        tmp_path, tiny_run, monkeypatch):
    """A checkpoint written before a field existed resumes with the value its run ran on
    (continuous.config.VALUES_BEFORE_FIELD), here made to differ from today's default."""
    from continuous import config as config_mod
    from continuous.runs import load_checkpoint

    d = _copy(tiny_run, tmp_path)
    st = load_checkpoint(d)
    before = not st["config"].pop("obs_norm_preserve")
    monkeypatch.setitem(config_mod.VALUES_BEFORE_FIELD, "obs_norm_preserve", before)
    seen = {}

    class Stop(Exception):
        pass

    def capture(cfg, run_dir):
        seen["cfg"] = cfg
        raise Stop

    monkeypatch.setattr(train_mod, "Trainer", capture)
    with pytest.raises(Stop):
        train_mod._resume(d, st, {})
    assert seen["cfg"].obs_norm_preserve is before


# ------------------------------------------------------------------ resume: what it checks


def test_torn_last_metrics_line_is_dropped_and_a_bad_middle_line_named(tmp_path, tiny_run,
                                                                       capsys):
    d = _copy(tiny_run, tmp_path)
    steps = torch.load(d / "checkpoint.pt", weights_only=False)["sampler"]["total_steps"]
    good = (d / "metrics.jsonl").read_text()
    with open(d / "metrics.jsonl", "a") as f:
        f.write('{"iteration": 3, "steps": 9')  # a kill in the middle of a write
    main(["--resume", str(d), "--steps", str(steps)])
    err = capsys.readouterr().err
    assert "dropped a torn last line" in err and "metrics.jsonl, line" in err
    assert (d / "metrics.jsonl").read_text() == good
    lines = good.splitlines()
    (d / "metrics.jsonl").write_text("\n".join([lines[0], "{garbage", *lines[1:]]) + "\n")
    line = _main_error(["--resume", str(d)], capsys)
    assert "metrics.jsonl, line 2: not a metrics record" in line


def test_resume_refuses_changed_demo_file(tmp_path, capsys):
    spec = env_spec("cartpole")
    torch.manual_seed(1)
    demo_file = tmp_path / "demos.npz"
    save_demos(Demonstrations.from_policy(make_policy(spec), spec, 2, seed=0), demo_file)
    res = train(_tiny("cartpole", "wail", demo_file, tmp_path / "runs"))
    cfg = json.loads((Path(res["run_dir"]) / "config.json").read_text())
    assert len(cfg["demo_sha256"]) == 64
    save_demos(Demonstrations.from_policy(make_policy(spec), spec, 2, seed=7), demo_file)
    capsys.readouterr()
    line = _main_error(["--resume", res["run_dir"]], capsys)
    assert "demonstration file" in line and "changed since the run started" in line



def test_resume_accepts_the_replay_file_made_from_its_demo_file(tmp_path, capsys):
    """A run recorded on a full demos file resumes on the replay file made from it (the
    replay rebuilds the same arrays, checked on load), and its fingerprint stays the full
    file's; a replay file made from another file is refused as before."""
    from continuous._io import file_sha256
    from continuous.demos.replay import save_replay_demos

    spec = env_spec("cartpole")
    torch.manual_seed(1)
    demo_file = tmp_path / "demos.npz"
    demos = Demonstrations.from_policy(make_policy(spec), spec, 2, seed=0)
    save_demos(demos, demo_file)
    res = train(_tiny("cartpole", "wail", demo_file, tmp_path / "runs"))
    d = Path(res["run_dir"])
    steps = torch.load(d / "checkpoint.pt", weights_only=False)["sampler"]["total_steps"]
    sha = file_sha256(demo_file)
    save_replay_demos(demos, np.arange(2), tmp_path / "other.npz", source_sha256="0" * 64)
    save_replay_demos(demos, np.arange(2), tmp_path / "replay.npz", source_sha256=sha)
    os.replace(tmp_path / "other.npz", demo_file)
    capsys.readouterr()
    assert "changed since the run started" in _main_error(["--resume", str(d)], capsys)
    os.replace(tmp_path / "replay.npz", demo_file)
    main(["--resume", str(d), "--steps", str(steps)])
    assert "changed since" not in capsys.readouterr().err


def test_resume_warns_about_conflicts_cleans_orphans_and_says_where(tmp_path, tiny_run, capsys):
    d = _copy(tiny_run, tmp_path)
    st = torch.load(d / "checkpoint.pt", weights_only=False)
    for name in ("checkpoint.pt.abc123.tmp", "results.json.x1y2.tmp"):
        (d / name).write_bytes(b"partial")
    main(["--resume", str(d), "--seed", "3", "--env", "CartPole-v1", "--epsilon", "0.5",
          "--steps", str(st["sampler"]["total_steps"])])
    out, err = capsys.readouterr()
    assert "warning: --resume continues with the checkpoint's settings; ignoring --seed 3 " \
           "(the run has 0), --epsilon 0.5 (the run has 0.01)" in err
    assert "--env" not in err.split("warning:")[1].split("\n")[0]  # the same env, other name
    assert f"resuming from iteration {st['iteration']} ({st['sampler']['total_steps']} steps)" \
           in err
    assert "removed checkpoint.pt.abc123.tmp" in err and "removed results.json.x1y2.tmp" in err
    assert not list(d.glob("*.tmp"))
    assert out.strip().splitlines()[-1].endswith(f"run directory {d}")


def test_resume_of_an_older_checkpoint_format(tmp_path, tiny_run, capsys):
    """Checkpoints written before the demo fingerprint (and with a field this version does
    not have) still resume, with warnings."""
    d = _copy(tiny_run, tmp_path)
    st = torch.load(d / "checkpoint.pt", weights_only=False)
    del st["demo_sha256"]
    st["config"]["an_old_option"] = 1
    torch.save(st, d / "checkpoint.pt")
    res = resume(d)
    err = capsys.readouterr().err
    assert "stores no demonstration fingerprint" in err and "an_old_option" in err
    assert res["eval_episodes"] == 2


# ------------------------------------------------------------------ stopping


def _wait_for_metrics(proc, out, n_lines, timeout=300.0) -> Path:
    deadline = time.time() + timeout
    while time.time() < deadline:
        runs = sorted(out.glob("cartpole__*")) if out.exists() else []
        if runs and (runs[0] / "metrics.jsonl").exists() and \
                (runs[0] / "metrics.jsonl").read_text().count("\n") >= n_lines:
            return runs[0]
        if proc.poll() is not None:
            raise AssertionError(f"run ended early: {proc.communicate()}")
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("no metrics line in time")


@pytest.mark.parametrize("sig,code,ignore_sigint", [(signal.SIGTERM, 143, False),
                                                    (signal.SIGINT, 130, True)],
                         ids=["SIGTERM", "SIGINT-in-background"])
def test_signal_saves_checkpoint_and_resume_finishes(tmp_path, demo_files, capsys, sig, code,
                                                     ignore_sigint):
    """SIGTERM is handled like Ctrl-C; so is SIGINT in a process started with SIGINT ignored
    (a background job of a script), where Python installs no handler of its own."""
    out = tmp_path / "runs"
    cmd = [sys.executable, "-m", "continuous.train",
           *_cli(demo_files["cartpole"], out, "--steps", "100000000", "--checkpoint-every", "1000")]
    pre = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if ignore_sigint else None
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=pre, env=env)
    run = _wait_for_metrics(proc, out, 2)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    name = signal.Signals(sig).name
    assert f"{name} during training: checkpoint saved at iteration" in err
    assert f"python -m continuous.train --resume {run}" in err and "Traceback" not in err
    # written by the stop alone (checkpoint_every 1000): the last whole iteration, which is the
    # 2nd metrics line's or, if the signal came between that line and the snapshot, the 1st's
    st = torch.load(run / "checkpoint.pt", weights_only=False)
    assert st["iteration"] >= 1
    steps = st["sampler"]["total_steps"]
    main(["--resume", str(run), "--steps", str(steps)])
    res = json.loads((run / "results.json").read_text())
    assert res["steps"] == steps and res["iterations"] == st["iteration"]


def test_ctrl_c_in_final_evaluation_gives_resume_hint(tmp_path, demo_files, monkeypatch, capsys):
    ref = train(_tiny("cartpole", "wail", demo_files["cartpole"], tmp_path / "a"))
    orig = trainer_mod.evaluate

    def interrupted(policy, spec, n, seed=0, **kw):
        if seed >= 5_000_000:  # the final evaluation
            raise KeyboardInterrupt
        return orig(policy, spec, n, seed=seed, **kw)

    monkeypatch.setattr(trainer_mod, "evaluate", interrupted)
    with pytest.raises(SystemExit) as exc:
        train(_tiny("cartpole", "wail", demo_files["cartpole"], tmp_path / "b"))
    assert exc.value.code == 130
    err = capsys.readouterr().err
    assert "SIGINT during the final evaluation: training is complete" in err
    assert "--resume" in err
    (run,) = (tmp_path / "b").iterdir()
    assert not (run / "results.json").exists()
    monkeypatch.setattr(trainer_mod, "evaluate", orig)
    res = resume(run)
    assert res["eval_return_mean"] == ref["eval_return_mean"] and res["steps"] == ref["steps"]


# ------------------------------------------------------------------ what a run prints


def test_run_prints_its_directory_and_the_rounding_of_steps(tmp_path, demo_files, capsys):
    main(_cli(demo_files["cartpole"], tmp_path / "runs", "--steps", "40"))
    out, err = capsys.readouterr()
    (run,) = (tmp_path / "runs").iterdir()
    assert f"run directory: {run}" in err
    assert "note: steps=40 is rounded up to 64: training runs whole iterations of " \
           "n_envs * steps_per_env = 32 steps" in err
    assert out.strip().splitlines()[-1].endswith(f"run directory {run}")
    # config.json is strict JSON (no bare NaN / Infinity)
    json.loads((run / "config.json").read_text(), parse_constant=lambda c: pytest.fail(c))
    assert json.loads((run / "results.json").read_text())["steps"] == 64


def test_the_rounding_note_is_for_a_chosen_budget_once(tmp_path, demo_files, capsys,
                                                       monkeypatch):
    """The task's default budget is rounded silently (``--help`` says how); a chosen one is
    noted on the first start only, not again on a resume."""
    seen = []

    def no_training(self, *a):
        seen.append(self.iteration)
        self.iteration = 3  # as if it had run: a later start is a resume

    monkeypatch.setattr(train_mod.Trainer, "_train_loop", no_training)
    monkeypatch.setattr(train_mod.Trainer, "finish", lambda self: {
        "env_id": "CartPole-v1", "algo": "wail", "demos": 1, "seed": 0, "eval_return_mean": 0.0,
        "eval_return_std": 0.0, "eval_episodes": 0, "normalized_score": None})
    args = [a for a in _cli(demo_files["cartpole"], tmp_path / "a") if a not in ("--steps", "64")]
    main(args)  # CartPole's default 200,000 steps: 196 iterations of 1024 with --n-envs 2 x 16
    assert "note: steps=" not in capsys.readouterr().err
    tr = train_mod.Trainer(train_mod.TrainConfig(env="cartpole", steps=40, n_envs=2,
                                                 steps_per_env=16, progress=False,
                                                 demo_file=str(demo_files["cartpole"])),
                           tmp_path)
    tr.run()
    assert "note: steps=40 is rounded up to 64" in capsys.readouterr().err
    tr.run()  # iteration 3 now: a resume
    assert "note: steps=" not in capsys.readouterr().err
    assert seen == [0, 0, 3]  # the CLI run, the first start, the resume


# ------------------------------------------------------------------ run directories


def _claim_run_dirs(cfg, barrier, queue, n):
    barrier.wait()
    got = []
    for _ in range(n):
        try:
            got.append(str(make_run_dir(cfg)))
        except Exception as e:
            got.append(f"ERROR {e!r}")
    queue.put(got)


def test_make_run_dir_is_race_free(tmp_path):
    """8 processes started at once, 30 run directories each (the issue saw 10 FileExistsError
    in 240 calls): every call gets its own new directory."""
    cfg = TrainConfig(env="cartpole", out=str(tmp_path))
    ctx = mp.get_context("fork")
    barrier, queue = ctx.Barrier(8), ctx.Queue()
    procs = [ctx.Process(target=_claim_run_dirs, args=(cfg, barrier, queue, 30))
             for _ in range(8)]
    for p in procs:
        p.start()
    got = [g for _ in procs for g in queue.get(timeout=60)]
    for p in procs:
        p.join(timeout=60)
    assert not [g for g in got if g.startswith("ERROR")]
    assert len(set(got)) == 240 == len(list(tmp_path.iterdir()))


# ------------------------------------------------------------------ task defaults


def test_task_defaults_are_task_dependent_fields():
    """Every per-task value overrides a field that TrainConfig leaves to the task (None)."""
    fields = {f.name: f.default for f in dataclasses.fields(TrainConfig)}
    assert set(BASE_DEFAULTS) <= set(fields)
    assert all(fields[k] is None for k in BASE_DEFAULTS)
    for env_id, d in TASK_DEFAULTS.items():
        assert resolve_env_id(env_id) == env_id
        assert set(d) <= set(BASE_DEFAULTS), env_id


def test_library_gets_the_task_defaults():
    """The issue's case: the library used to give MountainCar Hopper's settings."""
    cfg = TrainConfig(env="mountaincar")
    assert (cfg.max_kl, cfg.n_envs, cfg.steps, cfg.bc_init_epochs) == (0.01, 8, 500_000, 0)
    assert TrainConfig(env="mountaincar", max_kl=0.05).max_kl == 0.05  # given values win
    assert TrainConfig(env="hopper").max_kl == 0.01 == BASE_DEFAULTS["max_kl"]
    # the MuJoCo policy step (16 x 128, lambda 0.95, log-std 0); classic control keeps its own
    hop, cart = TrainConfig(env="hopper"), TrainConfig(env="cartpole")
    assert (hop.steps_per_env, hop.lam, hop.log_std_init) == (128, 0.95, 0.0)
    assert (cart.steps_per_env, cart.lam, cart.log_std_init) == (128, 0.97, -0.5)
    assert TrainConfig(env="ant").log_std_init == -0.5  # measured: 0 keeps Ant from walking


@pytest.mark.parametrize("env_id", [*sorted(TASK_DEFAULTS), "Hopper-v5"])
def test_library_and_cli_write_the_same_resolved_config(tmp_path, monkeypatch, env_id):
    """``python -m continuous.train --env X`` and ``train(TrainConfig(env=X))`` write the same
    config.json, whose task-dependent values are the task's table entries."""
    if not shipped_demos_path(env_id).exists():
        pytest.skip(f"no shipped demos for {env_id}")
    fake = {"env_id": env_id, "algo": "wail", "demos": 1, "seed": 0, "eval_return_mean": 0.0,
            "eval_return_std": 0.0, "eval_episodes": 0, "normalized_score": None}
    monkeypatch.setattr(train_mod.Trainer, "run", lambda self: dict(fake))
    monkeypatch.setattr(sys, "argv", ["x"])  # the same recorded command for both
    main(["--env", env_id, "--out", str(tmp_path / "cli"), "--no-progress"])
    train(TrainConfig(env=env_id, out=str(tmp_path / "lib"), progress=False))
    (cli,), (lib,) = (tmp_path / "cli").iterdir(), (tmp_path / "lib").iterdir()
    c_cli = json.loads((cli / "config.json").read_text())["config"]
    c_lib = json.loads((lib / "config.json").read_text())["config"]
    assert {k: v for k, v in c_cli.items() if k != "out"} == \
           {k: v for k, v in c_lib.items() if k != "out"}
    for k, base in BASE_DEFAULTS.items():
        assert c_cli[k] == TASK_DEFAULTS.get(env_id, {}).get(k, base), k


def test_help_shows_each_default_once(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert ("(default: 0.95; cartpole 0.97, acrobot 0.97, mountaincar 0.97, finite-garnet 0.97)"
            in out)
    assert "(default: None)" not in out


def test_trainer_is_the_algorithms_subclass_and_calls_its_callbacks(tmp_path, demo_files):
    """``Trainer(cfg)`` is the subclass of ``cfg.algo``; callbacks see each iteration's
    rollout and metrics, and a trust region set by ``on_iteration_start`` is the one TRPO
    uses (its KL stays inside it); a no-op callback changes no number."""
    from continuous.trainer import (
        TRAINERS,
        BCTrainer,
        FrozenRewardTrainer,
        GAILTrainer,
        TrainerCallback,
        WAILTrainer,
    )

    assert TRAINERS == {"wail": WAILTrainer, "gail": GAILTrainer, "rl": FrozenRewardTrainer,
                        "bc": BCTrainer}
    for algo, cls in (("wail", WAILTrainer), ("gail", GAILTrainer), ("bc", BCTrainer)):
        tr = train_mod.Trainer(_tiny("cartpole", algo, demo_files["cartpole"], tmp_path), None)
        assert type(tr) is cls and isinstance(tr, train_mod.Trainer)
        if tr.sampler is not None:
            tr.sampler.close()

    seen = {"batches": [], "metrics": [], "kl": []}

    class Spy(TrainerCallback):
        def on_iteration_start(self, trainer):
            trainer.max_kl = 1e-4 * (1 + trainer.iteration)
            seen["kl"].append(trainer.max_kl)

        def on_collect(self, trainer, batch):
            seen["batches"].append(batch)

        def on_iteration_end(self, trainer, metrics):
            seen["metrics"].append((trainer.iteration, metrics))

    cfg = _tiny("cartpole", "wail", demo_files["cartpole"], tmp_path, bc_init_epochs=0)
    tr = train_mod.Trainer(cfg, None, callbacks=[Spy()])
    for _ in range(2):
        tr.step()
    tr.sampler.close()
    assert [it for it, _ in seen["metrics"]] == [1, 2] and seen["kl"] == [1e-4, 2e-4]
    assert [b.n_steps for b in seen["batches"]] == [32, 32]
    for (_, m), kl in zip(seen["metrics"], seen["kl"], strict=True):
        assert m["trpo/kl"] <= kl * (1 + 1e-6)

    def run(callbacks):
        tr = train_mod.Trainer(cfg, None, callbacks=callbacks)
        out = [tr.step() for _ in range(2)]
        tr.sampler.close()
        return out

    assert run([TrainerCallback()]) == run([])

