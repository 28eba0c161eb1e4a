"""``continuous.experts.sac`` (``python -m continuous.expert --learner sac``): a tiny SAC run on
InvertedPendulum-v5 (action bounds +-3, early terminations) trains, checkpoints, resumes with the
step counter continuing and the saved weights and optimiser states loaded as saved, stops on
SIGTERM with a usable checkpoint, and exports files that ``load_demos`` and
``load_expert_policy`` accept; the exported policy, with stable-baselines3 unimportable, acts as
stable-baselines3's own ``predict(deterministic=True)``; bad input is one ``error:`` line."""

import json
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

pytest.importorskip("stable_baselines3")

from continuous.demos.dataset import Demonstrations
from continuous.demos.files import load_demos
from continuous.envs import env_spec
from continuous.expert import main as expert_main
from continuous.experts import sac as expert_sac
from continuous.experts.sac import (
    SACRun,
    build_config,
    export_sac_expert,
    load_model_state,
    make_model,
    train_sac_expert,
)
from continuous.networks import SquashedGaussianPolicy, load_expert_policy

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[1]
QUIET = dict(log=lambda *_: None)
ENV = "InvertedPendulum-v5"
S1, S2, LS = 300, 500, 100  # first segment, after the resume, learning_starts


def _args(run_dir, *extra):
    return ["--env", ENV, "--learning-starts", str(LS), "--batch-size", "32",
            "--net-arch", "32,32", "--buffer-size", "2000", "--eval-every", "100",
            "--eval-episodes", "2", "--checkpoint-every", "100", "--n-demos", "3",
            "--final-episodes", "3", "--run-dir", str(run_dir), *extra]


def _ck(run):
    return torch.load(Path(run) / "checkpoint.pt", weights_only=False)


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory):
    """A run trained to S1 steps, its checkpoint kept, then resumed to S2 with a refill (no
    replay_buffer.pkl kept) (copy before use)."""
    base = tmp_path_factory.mktemp("sac")
    run = base / "run"
    cfg, _ = build_config(_args(run, "--steps", str(S1), "--no-keep-replay-buffer"))
    train_sac_expert(cfg, **QUIET)
    assert not (run / "replay_buffer.pkl").exists()
    shutil.copytree(run, base / "at_s1")
    cfg, _ = build_config(_args(run, "--steps", str(S2), "--no-keep-replay-buffer"))
    train_sac_expert(cfg, **QUIET)
    return base


def _copy(src, tmp_path, name="run"):
    d = tmp_path / name
    shutil.copytree(src, d)
    return d


def test_steps_and_updates_count_as_stated(sac_run):
    """Updates start after learning_starts (one per step: train_freq = gradient_steps = 1);
    the resume continues the step counter and spends learning_starts refill steps without
    updates."""
    ck1, ck2 = _ck(sac_run / "at_s1"), _ck(sac_run / "run")
    assert ck1["num_timesteps"] == ck1["steps"] == S1
    assert ck1["n_updates"] == S1 - LS and ck1["resumes"] == []
    assert ck2["num_timesteps"] == S2
    (r,) = ck2["resumes"]
    assert (r["at_step"], r["gradient_updates"], r["refill_steps"]) == (S1, S1 - LS, LS)
    assert r["refill_actions"] == "policy"
    assert r["replay_buffer"] == "refilled (no replay_buffer.pkl)"
    assert ck2["n_updates"] == (S1 - LS) + (S2 - S1 - LS)
    assert ck2["sb3_version"] == __import__("stable_baselines3").__version__
    log = [json.loads(x) for x in (sac_run / "run" / "log.jsonl").read_text().splitlines()]
    phases = {rec["steps"]: rec["phase"] for rec in log}
    assert phases[S1 + LS] == "refill" and phases[S2] == "train"
    assert all("eval/return_mean" in rec for rec in log)


def test_resume_loads_the_saved_weights_and_optimiser_states(sac_run, tmp_path):
    run = _copy(sac_run / "run", tmp_path)
    ck = _ck(run)
    log = run / "log.jsonl"
    kept = log.read_text()
    # what a kill -9 after the checkpoint leaves: a later record, a torn line, a temporary file
    log.write_text(kept + json.dumps({"steps": S2 + 1}) + "\n" + '{"steps": 5')
    (run / "checkpoint.pt.abc123.tmp").write_bytes(b"half")
    cfg, _ = build_config(_args(run, "--steps", str(S2 + 100)))
    r = SACRun(cfg, **QUIET)
    assert log.read_text() == kept and not list(run.glob("*.tmp"))
    assert r.model.num_timesteps == S2 and r.refill == LS
    got = r.model.get_parameters()
    assert set(got) == set(ck["params"]) >= {"policy", "actor.optimizer", "critic.optimizer",
                                             "ent_coef_optimizer"}
    for k, v in ck["params"]["policy"].items():
        assert torch.equal(got["policy"][k], v), k
    for name in ("actor.optimizer", "critic.optimizer", "ent_coef_optimizer"):
        saved, loaded = ck["params"][name]["state"], got[name]["state"]
        assert saved.keys() == loaded.keys()
        for i in saved:
            for k in saved[i]:
                assert torch.equal(torch.as_tensor(saved[i][k]), torch.as_tensor(loaded[i][k]))
    assert torch.equal(r.model.log_ent_coef.detach(), ck["log_ent_coef"])
    # the checkpoint's copy of the actor is the actor
    pol = r.policy()
    for k, v in ck["policy"].items():
        assert torch.equal(pol.state_dict()[k], v), k


def test_resume_loads_the_replay_buffer_saved_at_the_stop(tmp_path):
    """With keep_replay_buffer (the default) the stop writes replay_buffer.pkl; the resume
    loads it (the stopped run's transitions, no refill: every later step updates). A checkpoint
    written after it (a periodic one), a file with another fill or a torn file make the resume
    refill for refill_steps instead, which a resume may change."""
    run = tmp_path / "run"
    cfg, _ = build_config(_args(run, "--steps", str(S1)))
    r1 = SACRun(cfg, **QUIET)
    r1.train()
    saved = r1.model.replay_buffer
    assert (run / "replay_buffer.pkl").is_file() and _ck(run)["replay_buffer_steps"] == S1
    cfg, _ = build_config(_args(run, "--steps", str(S2)))
    r2 = SACRun(cfg, **QUIET)
    assert r2.refill == 0 and r2.resumes[-1]["replay_buffer"] == "restored"
    assert r2.resumes[-1]["refill_actions"] is None
    rb = r2.model.replay_buffer
    assert rb is not saved and (rb.pos, rb.full) == (saved.pos, saved.full) == (S1, False)
    for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
        np.testing.assert_array_equal(getattr(rb, name), getattr(saved, name), err_msg=name)
    r2.train()
    assert _ck(run)["n_updates"] == (S1 - LS) + (S2 - S1)
    assert r2.model.replay_buffer.pos == S2

    cfg, _ = build_config(_args(run, "--steps", str(S2 + 200), "--refill-steps", "30"))
    ck = _ck(run)
    ck["replay_buffer_steps"] = None  # what a periodic checkpoint after the stop's records
    torch.save(ck, run / "checkpoint.pt")
    r = SACRun(cfg, **QUIET)
    assert r.refill == 30 and r.resumes[-1]["replay_buffer"] == (
        f"refilled (the checkpoint of step {S2} was written after replay_buffer.pkl, by a "
        "periodic checkpoint or a kill)")
    ck["replay_buffer_steps"], ck["replay_buffer_fill"] = S2, [2000, 7, False]
    torch.save(ck, run / "checkpoint.pt")
    r = SACRun(cfg, **QUIET)
    assert r.refill == 30 and r.resumes[-1]["replay_buffer"] == (
        f"refilled (replay_buffer.pkl holds ['ReplayBuffer', 2000, {S2}, False], the "
        "checkpoint recorded ReplayBuffer [2000, 7, False])")
    ck["replay_buffer_fill"] = [2000, S2, False]
    torch.save(ck, run / "checkpoint.pt")
    assert SACRun(cfg, **QUIET).resumes[-1]["replay_buffer"] == "restored"
    (run / "replay_buffer.pkl").write_bytes(b"torn")
    r = SACRun(cfg, **QUIET)
    assert r.refill == 30 and r.resumes[-1]["replay_buffer"].startswith(
        "refilled (replay_buffer.pkl unreadable: ")


def test_resume_refuses_other_hyperparameters(sac_run, tmp_path, capsys):
    run = _copy(sac_run / "run", tmp_path)
    with pytest.raises(SystemExit) as exc:
        expert_main(["--learner", "sac", *_args(run, "--steps", "900", "--learning-rate",
                                                "0.001")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert re.fullmatch(r"error: run_dir: .* was trained with other hyper-parameters: "
                        r"learning_rate 0\.001 \(checkpoint: 0\.0003\); .*", err), err
    assert _ck(run)["num_timesteps"] == S2  # untouched


@pytest.fixture(scope="module")
def exported(sac_run, tmp_path_factory):
    """The S2 run exported from final.pt only (best.pt removed), so that the exported actor
    is the checkpoint's."""
    base = tmp_path_factory.mktemp("sac_export")
    run = _copy(sac_run / "run", base)
    (run / "best.pt").unlink()
    cfg, _ = build_config(_args(run, "--steps", str(S2), "--export-only"))
    stats = export_sac_expert(cfg, **QUIET)
    return run, stats


def test_export_writes_the_project_formats(exported):
    run, stats = exported
    out = run / "export"
    assert sorted(p.name for p in out.iterdir()) == ["demos.npz", "expert_policy.pt",
                                                     "stats.json"]
    spec = env_spec(ENV)
    d = load_demos(out / "demos.npz", ENV)
    assert d.n_trajectories == 3
    assert np.mean(d.returns) == pytest.approx(stats["demos"]["mean_return"])
    pol = load_expert_policy(out / "expert_policy.pt", spec)
    assert isinstance(pol, SquashedGaussianPolicy)
    with torch.no_grad():
        act = pol.mode(torch.tensor(d.observations)).numpy()
    np.testing.assert_allclose(act, d.actions, atol=1e-6)  # demo actions: the mean action
    assert np.all(np.abs(d.actions) <= 3.0)
    assert stats["checkpoint"] == "final.pt" and stats["training_finished"] is True
    assert stats["learner"] == "SAC (stable-baselines3 " + \
        __import__("stable_baselines3").__version__ + ")"
    assert stats["training_steps_total"] == S2 and stats["refill_steps_total"] == LS
    assert stats["gradient_updates"] == _ck(run)["n_updates"]
    assert stats["hyperparameters"]["learning_starts"] == LS
    assert stats["hyperparameters"]["ent_coef"] == "auto"
    assert stats["expert_return"]["n_episodes"] == stats["random_return"]["n_episodes"] == 3
    assert [r["at_step"] for r in stats["resumes"]] == [S1]
    json.loads((out / "stats.json").read_text(), parse_constant=lambda c: pytest.fail(c))


def test_exported_policy_without_sb3_acts_as_sb3_predict(exported, tmp_path):
    """Independent route: stable-baselines3's ``predict(deterministic=True)`` of the model
    rebuilt from the checkpoint, against the exported file loaded in a process where
    stable-baselines3 cannot be imported."""
    run, _ = exported
    obs = load_demos(run / "export" / "demos.npz", ENV).observations.astype(np.float32)
    np.save(tmp_path / "obs.npy", obs)
    code = "\n".join([
        "import sys",
        "sys.modules['stable_baselines3'] = None",
        "import numpy as np, torch",
        "from continuous.networks import load_expert_policy",
        f"pol = load_expert_policy({str(run / 'export' / 'expert_policy.pt')!r})",
        f"obs = torch.as_tensor(np.load({str(tmp_path / 'obs.npy')!r}))",
        "with torch.no_grad():",
        "    a = pol.mode(obs).numpy()",
        "assert not [k for k, m in sys.modules.items() if k.startswith('stable_baselines3') and m]",
        f"np.save({str(tmp_path / 'act.npy')!r}, a)",
    ])
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=600)
    cfg, _ = build_config(_args(run, "--steps", str(S2)))
    spec = env_spec(ENV)
    model = make_model(cfg, spec)
    load_model_state(model, _ck(run))
    ref, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(np.load(tmp_path / "act.npy"), ref, rtol=0, atol=1e-6)
    assert np.abs(ref).max() > 1e-3  # the actions are not trivially zero


def test_export_only_needs_no_sb3(sac_run, tmp_path, monkeypatch):
    run = _copy(sac_run / "run", tmp_path)
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    cfg, _ = build_config(_args(run, "--steps", str(S2), "--export-only", "--final-episodes",
                                "2", "--n-demos", "1"))
    stats = export_sac_expert(cfg, **QUIET)
    assert stats["learner"].startswith("SAC (stable-baselines3 ")


def test_sampled_actions_follow_the_squashed_gaussian():
    """``deterministic=False`` records a = l + (tanh(u) + 1)(h - l) / 2, u ~ N(mu(s), sigma(s)):
    atanh of the rescaled actions, standardised by the policy's own mu and sigma, is N(0, 1)
    (4-sigma bounds on the sample mean and std); ``deterministic=True`` records tanh(mu)."""
    spec = env_spec(ENV)
    torch.manual_seed(0)
    pol = SquashedGaussianPolicy(spec.obs_dim, spec.act_dim, spec.action_low, spec.action_high,
                                 (16,))
    with torch.no_grad():
        pol.log_std.weight.zero_()
        pol.log_std.bias.fill_(-2.0)  # sigma = 0.135: tanh far from saturation
        pol.mu.weight.mul_(0.1)
    sampled = Demonstrations.from_policy(pol, spec, 100, seed=0, deterministic=False)
    assert sampled.observations.shape[0] > 300
    lo, hi = np.asarray(spec.action_low), np.asarray(spec.action_high)
    with torch.no_grad():
        mu, log_std = pol.mean_and_log_std(torch.tensor(sampled.observations))
    u = np.arctanh(2 * (sampled.actions.astype(np.float64) - lo) / (hi - lo) - 1)
    z = (u - mu.numpy()) / np.exp(log_std.numpy())
    assert abs(z.mean()) < 4 / np.sqrt(z.size)
    assert abs(z.std() - 1) < 4 / np.sqrt(2 * z.size)
    mean = Demonstrations.from_policy(pol, spec, 1, seed=0, deterministic=True)
    with torch.no_grad():
        m = pol.mode(torch.tensor(mean.observations)).numpy()
        mu0, _ = pol.mean_and_log_std(torch.tensor(mean.observations))
    np.testing.assert_allclose(m, lo + (np.tanh(mu0.numpy()) + 1) * (hi - lo) / 2, atol=1e-6)
    np.testing.assert_allclose(mean.actions, m, atol=1e-6)


def _wait_for_log(proc, run: Path, timeout: float = 600.0) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if (run / "log.jsonl").exists() and (run / "log.jsonl").read_text().count("\n") >= 1:
            return
        if proc.poll() is not None:
            raise AssertionError(f"run ended early: {proc.communicate()}")
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("no log line in time")


def test_sigterm_saves_a_checkpoint_that_resumes(tmp_path):
    run = tmp_path / "run"
    args = _args(run, "--steps", "100000000")
    args[args.index("--eval-every") + 1] = "50"  # the first log line comes at step 50
    args[args.index("--checkpoint-every") + 1] = "1000000"  # only the stop writes it
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-m", "continuous.expert", "--learner", "sac",
                             *args], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    _wait_for_log(proc, run)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143, err
    assert "SIGTERM during training: checkpoint saved at step" in err and "Traceback" not in err
    assert "python -m continuous.expert --learner sac --env InvertedPendulum-v5" in err
    ck = _ck(run)
    steps = ck["num_timesteps"]
    assert steps >= 50 and not list(run.glob("*.tmp"))
    cfg, _ = build_config(_args(run, "--steps", str(steps + LS + 20)))
    train_sac_expert(cfg, **QUIET)
    ck2 = _ck(run)
    assert ck2["num_timesteps"] == steps + LS + 20
    # the stop wrote the replay buffer too: no refill, every step after the resume updates once
    # learning_starts is reached (the stop may come before it: the warm-up then goes on)
    assert ck["replay_buffer_steps"] == steps and ck2["resumes"][0]["replay_buffer"] == "restored"
    assert ck2["n_updates"] == ck["n_updates"] + (steps + LS + 20) - max(steps, LS)
    assert ck2["resumes"][0]["at_step"] == steps


# (CLI options after `python -m continuous.expert`, what the one-line error must say); RUN: a
# SAC run directory, TRPO: a directory with a TRPO run's config.json, EMPTY: an empty one
BAD_CLI = [
    (["--learner", "ppo"], r"unknown learner 'ppo': use trpo \(default\) or sac"),
    (["--learner"], r"--learner needs a value"),
    (["--learner", "sac", "--env", "cartpole"], r"env: SAC needs a Box action space"),
    (["--learner", "sac", "--env", "foo"], r"unknown env 'foo'"),
    (["--learner", "sac", "--ent-coef", "-1"], r"ent_coef must be 'auto', 'auto_X' or a number"),
    (["--learner", "sac", "--net-arch", "64,x"], r"net_arch must be comma-separated positive"),
    (["--learner", "sac", "--tau", "0"], r"need 0 < tau <= 1"),
    (["--learner", "sac", "--learning-starts", "-1"], r"learning_starts must be >= 0"),
    (["--learner", "sac", "--refill-steps", "-1"], r"refill_steps must be >= 0"),
    (["--learner", "sac", "--demo-actions", "median"], r"demo_actions must be 'mean' or"),
    (["--learner", "sac", "--export-only", "--run-dir", "EMPTY"],
     r"run_dir: no final\.pt, best\.pt or checkpoint\.pt in .*: nothing to export"),
    (["--learner", "sac", "--run-dir", "TRPO"],
     r"run_dir: .* holds a TRPO expert run, not a SAC one"),
    (["--env", ENV, "--run-dir", "RUN", "--export-only"],
     r"run_dir: .* holds a SAC expert run: pass --learner sac"),
    (["--learner", "sac", "--env", "hopper", "--run-dir", "RUN", "--export-only"],
     r"run_dir: .* holds an expert run on InvertedPendulum-v5, not Hopper-v5"),
]


@pytest.mark.parametrize("argv,msg", BAD_CLI, ids=[" ".join(a) for a, _ in BAD_CLI])
def test_cli_bad_input_is_one_error_line_and_exit_2(tmp_path, sac_run, capsys, argv, msg):
    paths = {"RUN": sac_run / "run", "EMPTY": tmp_path / "empty", "TRPO": tmp_path / "trpo"}
    paths["EMPTY"].mkdir()
    paths["TRPO"].mkdir()
    (paths["TRPO"] / "config.json").write_text(json.dumps({"env_id": "Ant-v5"}))
    argv = [str(paths[a]) if a in paths else a for a in argv]
    if "--run-dir" not in argv:
        argv += ["--run-dir", str(tmp_path / "run")]
    with pytest.raises(SystemExit) as exc:
        expert_main(argv)
    assert exc.value.code == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    assert re.search(msg, lines[0]), lines[0]
    assert not (tmp_path / "run").exists()


def test_missing_extra_names_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(SystemExit) as exc:
        expert_main(["--learner", "sac", "--env", ENV, "--run-dir", str(tmp_path / "run")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --learner sac needs stable-baselines3 >= 2.3")
    assert '.[expert-sac]"' in err and "\n" not in err
    assert not (tmp_path / "run").exists()


def test_help_lists_the_sac_options(capsys):
    with pytest.raises(SystemExit):
        expert_main(["--learner", "sac", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for opt in ("--learning-starts", "--buffer-size", "--tau", "--ent-coef", "--export-only",
                "--replace-shipped", "--demo-actions"):
        assert opt in out
    assert "(default: 1000000; humanoid 2000000)" in out
    assert "(default: '')" not in out and "(default: None)" not in out


def test_rl_zoo_defaults():
    """RL Zoo's MuJoCo SAC settings (hyperparams/sac.yml on SB3's defaults)."""
    ant, hum = expert_sac.SACConfig(env="ant"), expert_sac.SACConfig(env="humanoid")
    assert (ant.steps, hum.steps) == (1_000_000, 2_000_000)
    assert (ant.learning_rate, ant.buffer_size, ant.batch_size, ant.tau, ant.gamma,
            ant.train_freq, ant.gradient_steps, ant.learning_starts, ant.ent_coef,
            ant.hidden) == (3e-4, 1_000_000, 256, 0.005, 0.99, 1, 1, 10_000, "auto", (256, 256))
