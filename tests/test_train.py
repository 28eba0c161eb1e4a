"""End-to-end: smoke runs of every algorithm on CartPole and Hopper, exact resume after Ctrl-C,
the CLI's --help, plots; and (slow) WAIL learning CartPole from one demonstration."""

import dataclasses
import json

import numpy as np
import pytest
import torch

from continuous import train as train_mod
from continuous.demos import Demonstrations, save_demos
from continuous.envs import env_spec
from continuous.networks import make_policy
from continuous.plot import plot_groups, plot_runs
from continuous.train import TrainConfig, resume, train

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


def _metrics(run_dir):
    recs = [json.loads(ln) for ln in (run_dir / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if not k.startswith("time/")} for r in recs]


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


def test_missing_demos_message(tmp_path):
    cfg = TrainConfig(env="cartpole", demo_file=str(tmp_path / "none.npz"), out=str(tmp_path),
                      progress=False)
    with pytest.raises(FileNotFoundError, match=r"python -m continuous\.expert --env cartpole"):
        train(cfg)


@pytest.mark.parametrize("field,value,msg", [("algo", "ppo", "algo must be one of"),
                                             ("epsilon", 0.0, "epsilon must be > 0"),
                                             ("reward_steps", 0, "reward_steps must be >= 1"),
                                             ("gamma", 1.0, "gamma")])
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


def test_expert_training_and_export(tmp_path):
    from continuous.demos import load_demos
    from continuous.expert import build_config, export_expert, train_expert

    cfg, _ = build_config(["--env", "cartpole", "--steps", "2048", "--n-envs", "2",
                           "--steps-per-env", "256", "--run-dir", str(tmp_path / "run"),
                           "--out-dir", str(tmp_path / "data"), "--n-demos", "2",
                           "--final-episodes", "5", "--eval-every", "2"])
    assert cfg.max_kl == 0.01  # CartPole's task default applies where no option was given
    train_expert(cfg, log=lambda *_: None)
    stats = export_expert(cfg, log=lambda *_: None)
    assert stats["training_finished"] and stats["policy_steps"] <= stats["training_steps_total"]
    assert stats["expert_return"]["n_episodes"] == 5
    d = load_demos(tmp_path / "data" / "demos.npz", "cartpole")
    assert d.n_trajectories == 2
    assert np.mean(d.returns) == pytest.approx(stats["demos"]["mean_return"])
    assert stats["published"]["paper_expert"] == 500.0


def test_scripted_expert_export_is_labelled_and_loadable(tmp_path):
    from continuous.demos import load_demos
    from continuous.expert import build_config, export_scripted

    cfg, _ = build_config(["--env", "mountaincar", "--scripted", "--out-dir", str(tmp_path),
                           "--n-demos", "2", "--final-episodes", "3"])
    stats = export_scripted(cfg, log=lambda *_: None)
    assert stats["scripted"] is True and stats["training_steps_total"] == 0
    assert stats["expert_return"]["n_episodes"] == stats["random_return"]["n_episodes"] == 3
    d = load_demos(tmp_path / "demos.npz", "mountaincar")
    assert d.n_trajectories == 2
    assert np.mean(d.returns) == pytest.approx(stats["demos"]["mean_return"])
    # the scripted controller reaches the goal, which a random policy never does in 200 steps
    assert stats["expert_return"]["mean"] > stats["random_return"]["mean"] == -200.0


def test_demo_subsample_feeds_the_expert_occupancy_and_bc(tmp_path, demo_files, monkeypatch):
    """--demo-subsample k: the reward sees and BC fits exactly the kept pairs."""
    from continuous.demos import subsample_demos

    cfg = _tiny("hopper", "bc", demo_files["hopper"], tmp_path, demos=2, demo_subsample=4)
    tr = train_mod.Trainer(cfg, tmp_path)
    sub = subsample_demos(tr.demos, 4, seed=cfg.seed)
    assert 0 < sub.rows.size < tr.demos.observations.shape[0]
    assert int((~tr.expert.absorbing).sum()) == sub.rows.size
    seen = {}

    def fake_fit(policy, opt, obs, act, *a, **k):
        seen["obs"], seen["act"] = obs, act
        return [0.0]

    monkeypatch.setattr(train_mod, "fit_bc", fake_fit)
    tr.bc_iteration(1)
    np.testing.assert_array_equal(seen["obs"], tr.demos.observations[sub.rows])
    np.testing.assert_array_equal(seen["act"], tr.demos.actions[sub.rows])
    with pytest.raises(ValueError, match="demo_subsample"):
        train_mod.Trainer(dataclasses.replace(cfg, demo_subsample=0), tmp_path)
