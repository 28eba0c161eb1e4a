"""``--algo rl --reward-from``: a fresh policy trained by TRPO on a frozen learned reward (the
paper's "proper reward" claim, Sec. 4 after Eq. (policy_gradient))."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from continuous.rewards import FrozenReward, reward_inputs
from continuous.train import TrainConfig, Trainer, train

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


@pytest.mark.parametrize("source", ["run", "survival"])
def test_rl_on_frozen_reward_trains_without_reward_updates(wail_run, tmp_path, source):
    reward_from = str(wail_run) if source == "run" else "survival"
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


def test_survival_reward_is_one_per_real_step():
    fr = FrozenReward.survival()
    r = fr(torch.zeros(3, 4), torch.tensor([False, True, False]))
    np.testing.assert_array_equal(r, [1.0, 0.0, 1.0])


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


def test_rl_refuses_an_absorbing_mismatch(wail_run, tmp_path):
    assert json.loads((wail_run / "config.json").read_text())["config"]["absorbing"]
    with pytest.raises(ValueError, match="absorbing"):
        Trainer(TrainConfig(algo="rl", reward_from=str(wail_run), absorbing=False,
                            out=str(tmp_path), **TINY), tmp_path)
