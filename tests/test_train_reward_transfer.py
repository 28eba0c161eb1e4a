"""``--algo rl --reward-from``: a fresh policy trained by TRPO on a frozen learned reward (the
paper's "proper reward" claim, Sec. 4 after Eq. (policy_gradient))."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from continuous.rewards import FrozenReward, reward_inputs
from continuous.train import TrainConfig, Trainer, check_config, train

TINY = dict(env="cartpole", n_envs=2, steps_per_env=64, steps=256, eval_episodes=2,
            bc_init_epochs=0, progress=False, max_kl=0.01)


@pytest.fixture(scope="module")
def wail_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    train(TrainConfig(algo="wail", out=str(out), **TINY))
    return next(out.iterdir())


def test_frozen_reward_equals_the_trained_network(wail_run):
    """FrozenReward.from_run gives the saved network's potential on the saved scaler (route 2:
    the network rebuilt by hand from final_model.pt)."""
    fr = FrozenReward.from_run(wail_run)
    model = torch.load(wail_run / "final_model.pt", weights_only=False)
    from continuous.networks import ScalarNet
    from continuous.rewards import FeatureScaler

    net = ScalarNet(model["reward_net"]["net.0.weight"].shape[1])
    net.load_state_dict(model["reward_net"])
    sc = FeatureScaler(model["scaler"]["mean"], model["scaler"]["std"])
    feat = torch.randn(20, 6)
    absorbing = torch.tensor([False] * 19 + [True])
    with torch.no_grad():
        want = net(reward_inputs(feat, absorbing, sc)).numpy()
    np.testing.assert_allclose(fr(feat, absorbing), want, rtol=1e-6)
    assert fr.kind == "wail" and fr.absorbing


@pytest.mark.parametrize("source", ["run", "survival", "env"])
def test_rl_on_frozen_reward_trains_without_reward_updates(wail_run, tmp_path, source):
    reward_from = str(wail_run) if source == "run" else source
    cfg = TrainConfig(algo="rl", reward_from=reward_from, out=str(tmp_path), **TINY)
    tr = Trainer(cfg, tmp_path)
    w0 = [p.clone() for p in tr.frozen.net.parameters()] if tr.frozen.net is not None else []
    m = tr.adversarial_iteration()
    assert not any(k.startswith(("wail/", "gail/")) for k in m)  # no reward step
    if tr.frozen.net is not None:
        for p, q in zip(w0, tr.frozen.net.parameters(), strict=True):
            assert torch.equal(p, q)
    assert m["trpo/kl"] <= cfg.max_kl + 1e-6
    tr.sampler.close()
    res = train(TrainConfig(algo="rl", reward_from=reward_from, out=str(tmp_path / "o"), **TINY))
    assert res["algo"] == "rl" and np.isfinite(res["eval_return_mean"])


@pytest.mark.parametrize("absorbing", [True, False])
def test_env_reward_is_the_rollouts_own_reward(tmp_path, absorbing):
    """reward_from env: the policy step's rewards are the environment's (route 2: the rollout
    batch's rewards, captured as the sampler returns them; MountainCar's -1 per step tells them
    from survival's +1), the terminal value is 0, whatever the absorbing setting."""
    cfg = TrainConfig(algo="rl", reward_from="env", out=str(tmp_path), absorbing=absorbing,
                      **{**TINY, "env": "mountaincar"})
    tr = Trainer(cfg, tmp_path)
    seen = []
    collect = tr.sampler.collect

    def spy(*a, **k):
        seen.append(collect(*a, **k))
        return seen[-1]

    tr.sampler.collect = spy
    m = tr.adversarial_iteration()
    tr.sampler.close()
    assert m["reward/mean"] == pytest.approx(float(np.mean(seen[0].rewards)), abs=0.0)
    assert m["reward/mean"] == -1.0 and m["reward/absorbing_value"] == 0.0
    with pytest.raises(ValueError, match="not a function of state-action"):
        tr.frozen(torch.zeros(1, 3), torch.zeros(1, dtype=torch.bool))


def test_survival_reward_is_one_per_real_step():
    fr = FrozenReward.survival()
    r = fr(torch.zeros(3, 4), torch.tensor([False, True, False]))
    np.testing.assert_array_equal(r, [1.0, 0.0, 1.0])


def test_rl_defaults_to_no_bc_initialisation_on_every_task():
    # MuJoCo's task default is 200 BC epochs; a fresh policy must not need --bc-init-epochs 0
    for env in ("hopper", "walker", "cartpole"):
        cfg = check_config(TrainConfig(env=env, algo="rl", reward_from="survival"))
        assert cfg.bc_init_epochs == 0
    assert TrainConfig(env="hopper", algo="wail").bc_init_epochs == 200


@pytest.mark.parametrize("kw,match", [
    (dict(algo="rl"), "needs reward_from"),
    (dict(algo="rl", reward_from="survival", bc_init_epochs=5), "bc_init_epochs must be 0"),
    (dict(algo="wail", reward_from="survival"), "only used with algo rl"),
    (dict(algo="rl", reward_from="/nonexistent/run"), "not a finished run"),
])
def test_rl_configuration_errors(tmp_path, kw, match):
    base = {k: v for k, v in TINY.items() if k not in kw}
    with pytest.raises((ValueError, FileNotFoundError), match=match):
        Trainer(TrainConfig(out=str(tmp_path), **base, **kw), tmp_path)


# a half-written final_model.pt, a torn config.json: one error line naming the file, no run dir
TORN_RUN_FILES = [
    ("final_model.pt", lambda b: b[: len(b) // 2],
     r"^error: reward_from: .*final_model\.pt is not a readable checkpoint \(truncated"),
    ("final_model.pt", lambda b: b"",
     r"^error: reward_from: .*final_model\.pt is empty \(0 bytes\)"),
    ("config.json", lambda b: b[: len(b) // 2],
     r"^error: reward_from: .*config\.json is not valid JSON: truncated \(the text ends inside "
     r"the document\)"),
    ("config.json", lambda b: b"[1, 2]\n",
     r"^error: reward_from: .*config\.json holds a JSON list, not a JSON object"),
]


@pytest.mark.parametrize("name,corrupt,msg", TORN_RUN_FILES,
                         ids=["model-truncated", "model-empty", "config-torn", "config-list"])
def test_reward_from_a_torn_run_file_is_one_error_line(wail_run, tmp_path, capsys, name,
                                                       corrupt, msg):
    import re
    import shutil

    from continuous.train import main

    d = tmp_path / "src"
    shutil.copytree(wail_run, d)
    (d / name).write_bytes(corrupt((d / name).read_bytes()))
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        main(["--env", "cartpole", "--algo", "rl", "--reward-from", str(d), "--out", str(out),
              "--no-progress"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err and len(lines) == 1 and re.search(msg, lines[0]), err
    assert not out.exists()  # refused before a run directory is made


def test_rl_refuses_an_absorbing_mismatch(wail_run, tmp_path):
    assert json.loads((wail_run / "config.json").read_text())["config"]["absorbing"]
    with pytest.raises(ValueError, match="absorbing"):
        Trainer(TrainConfig(algo="rl", reward_from=str(wail_run), absorbing=False,
                            out=str(tmp_path), **TINY), tmp_path)


def _agreement_on_held_out_expert_states(run_dir) -> float:
    """Fraction of the states of the shipped demos 2..N (not used for training) on which the
    run's deterministic policy takes the expert's recorded action."""
    from continuous.demos.files import load_demos, shipped_demos_path
    from continuous.envs import env_spec
    from continuous.networks import make_policy

    spec = env_spec("cartpole")
    demos = load_demos(shipped_demos_path("cartpole"), spec, None)
    n1 = int(demos.lengths[0])
    fm = torch.load(run_dir / "final_model.pt", weights_only=False)
    pi = make_policy(spec, obs_clip=fm.get("obs_clip", 10.0))
    pi.load_state_dict(fm["policy"])
    with torch.no_grad():
        a = pi.mode(torch.tensor(demos.observations[n1:], dtype=torch.float32)).numpy()
    return float((a == demos.actions[n1:]).mean())


def test_wail_imitates_cartpole_beyond_survival(tmp_path):
    """On CartPole survival *is* the task, so reaching 500 does not show imitation. WAIL from
    one demo (30k steps) must reach >= 475 *and* agree with the expert's actions on held-out
    expert states clearly more often than a policy trained the same way on the survival-only
    reward (measured: WAIL 0.651 / 0.613, survival 0.506 / 0.531 on seeds 0 / 1; GAIL 0.59)."""
    kw = dict(env="cartpole", demos=1, steps=30_000, seed=0, n_envs=8, steps_per_env=128,
              max_kl=0.01, bc_init_epochs=0, eval_episodes=10, progress=False,
              checkpoint_every=50, reward_lr=3e-4)  # the rate the numbers were measured at
    res_w = train(TrainConfig(algo="wail", out=str(tmp_path / "w"), **kw))
    train(TrainConfig(algo="rl", reward_from="survival", out=str(tmp_path / "s"), **kw))
    assert res_w["eval_return_mean"] >= 475
    agree_w = _agreement_on_held_out_expert_states(next((tmp_path / "w").iterdir()))
    agree_s = _agreement_on_held_out_expert_states(next((tmp_path / "s").iterdir()))
    assert agree_w >= agree_s + 0.05, (agree_w, agree_s)
