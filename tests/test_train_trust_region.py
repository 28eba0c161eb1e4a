"""The observation-statistics update stays inside TRPO's trust region (issue: BC-initialised
statistics from the expert's states, merged with the first policy batch, used to move the
Hopper policy by KL 3.4 against max_kl 0.02)."""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch.distributions import kl_divergence

from continuous.networks import input_layer
from continuous.rl.rollout import evaluate
from continuous.rl.trpo import detach_distribution
from continuous.train import TrainConfig, Trainer


def _capturing(trainer: Trainer) -> dict:
    cap: dict = {}
    orig = trainer.sampler.collect

    def collect(policy, steps):
        cap["batch"] = orig(policy, steps)
        return cap["batch"]

    trainer.sampler.collect = collect
    return cap


def test_iteration_kl_including_statistics_update_within_max_kl(tmp_path):
    """KL(pi_before || pi_after) over a whole iteration (TRPO step *and* statistics update),
    on the batch states, is at most max_kl (the line search's bound) + 1e-5 float slack, with
    function-preserving statistics updates (Hopper's default is the plain ones: below)."""
    cfg = TrainConfig(env="hopper", n_envs=4, steps_per_env=128, bc_init_epochs=50,
                      progress=False, seed=0, obs_norm_preserve=True)
    tr = Trainer(cfg, tmp_path)
    tr.bc_iteration(cfg.bc_init_epochs)
    cap = _capturing(tr)
    for _ in range(3):
        before = copy.deepcopy(tr.policy)
        m = tr.adversarial_iteration()
        o = torch.as_tensor(cap["batch"].obs.reshape(-1, tr.spec.obs_dim), dtype=torch.float32)
        with torch.no_grad():
            kl = float(kl_divergence(detach_distribution(before.dist(o)), tr.policy.dist(o)).mean())
        assert kl <= cfg.max_kl + 1e-5, (kl, m["trpo/kl"])
        assert abs(kl - m["trpo/kl"]) < 1e-5  # the statistics update added nothing
    tr.sampler.close()


def test_plain_statistics_updates_leave_the_trust_region_after_bc_init(tmp_path):
    """With plain statistics updates (obs_norm_preserve False, Hopper's default) the first
    iteration after BC initialisation moves the policy further than max_kl on the batch
    states: the statistics move from the expert's states to the BC policy's, and the BC
    policy's function with them. The TRPO step itself stays inside (``trpo/kl``)."""
    cfg = TrainConfig(env="hopper", n_envs=4, steps_per_env=128, bc_init_epochs=50,
                      progress=False, seed=0, obs_norm_preserve=False)
    tr = Trainer(cfg, tmp_path)
    tr.bc_iteration(cfg.bc_init_epochs)
    cap = _capturing(tr)
    before = copy.deepcopy(tr.policy)
    m = tr.adversarial_iteration()
    o = torch.as_tensor(cap["batch"].obs.reshape(-1, tr.spec.obs_dim), dtype=torch.float32)
    with torch.no_grad():
        kl = float(kl_divergence(detach_distribution(before.dist(o)), tr.policy.dist(o)).mean())
    tr.sampler.close()
    assert m["trpo/kl"] <= cfg.max_kl + 1e-5
    assert kl > 10 * cfg.max_kl, (kl, m["trpo/kl"])


def test_short_run_from_bc_init_keeps_the_bc_score(tmp_path):
    """Two WAIL iterations after BC initialisation do not lose the BC policy's return
    (deterministic evaluation on the same seeds; before the fix: 2130 -> 790), with
    function-preserving statistics updates."""
    cfg = TrainConfig(env="hopper", progress=False, seed=0, obs_norm_preserve=True)
    tr = Trainer(cfg, tmp_path)
    tr.bc_iteration(cfg.bc_init_epochs)
    bc = evaluate(tr.policy, tr.spec, 5, seed=77).mean
    for _ in range(2):
        tr.adversarial_iteration()
    after = evaluate(tr.policy, tr.spec, 5, seed=77).mean
    tr.sampler.close()
    assert after >= 0.8 * bc, (bc, after)
    assert np.isfinite(after)


def _rl_trainer(tmp_path, **kw) -> Trainer:
    # no warm-up unless asked for (Hopper's defaults give plain-update runs from a fresh
    # policy one): these tests compare runs that differ in one setting
    kw.setdefault("obs_norm_warmup", 0)
    cfg = TrainConfig(env="hopper", algo="rl", reward_from="env", n_envs=4, steps_per_env=64,
                      progress=False, seed=0, **kw)
    return Trainer(cfg, tmp_path)


def test_obs_norm_warmup_sets_the_statistics_of_the_fresh_policys_rollout(tmp_path):
    """With ``obs_norm_warmup`` the normaliser holds the mean and variance of the warm-up
    rollout's observations (numpy on the captured batch), the steps count, and the fresh
    networks are not re-parameterised: their weights are those of a run without warm-up."""
    plain = _rl_trainer(tmp_path / "b")
    tr = _rl_trainer(tmp_path / "a", obs_norm_warmup=32)
    cap = _capturing(tr)
    tr.pretrain()
    obs = cap["batch"].obs.reshape(-1, tr.spec.obs_dim)
    assert obs.shape[0] == 4 * 32 and tr.steps_done == 4 * 32
    norm = tr.policy.normalizer
    np.testing.assert_allclose(norm.mean.numpy(), obs.mean(0), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(norm.var.numpy(), obs.var(0), rtol=1e-5, atol=1e-7)
    for net in ("policy", "value"):
        a = dict(getattr(tr, net).named_parameters())
        b = dict(getattr(plain, net).named_parameters())
        assert all(torch.equal(a[k], b[k]) for k in a), net
    plain.pretrain()  # without warm-up: nothing runs, the statistics stay the identity
    assert plain.steps_done == 0 and float(plain.policy.normalizer.var.sum()) == tr.spec.obs_dim
    tr.sampler.close()
    plain.sampler.close()


def test_obs_norm_preserve_false_moves_only_the_statistics(tmp_path):
    """One iteration from the same fresh state, with and without function-preserving
    statistics updates: the same TRPO step, the same statistics, and first layers related by
    the re-parameterisation W_preserved = W_plain diag(sigma_1 / sigma_0), b_preserved = b_plain
    + W_plain (mu_1 - mu_0) / sigma_0 (here mu_0 = 0, sigma_0 = 1)."""
    kept = _rl_trainer(tmp_path / "a", obs_norm_preserve=True)  # the trainer seeds torch's global RNG: one at a time
    cap = _capturing(kept)
    m_kept = kept.adversarial_iteration()
    moved = _rl_trainer(tmp_path / "b", obs_norm_preserve=False)
    m_moved = moved.adversarial_iteration()
    assert m_kept["trpo/kl"] == m_moved["trpo/kl"]
    nk, nm = kept.policy.normalizer, moved.policy.normalizer
    assert torch.equal(nk.mean, nm.mean) and torch.equal(nk.var, nm.var)
    obs = cap["batch"].obs.reshape(-1, kept.spec.obs_dim)
    s1 = np.sqrt(obs.var(0) + 1e-8)
    for net in ("policy", "value"):
        wk, wm = input_layer(getattr(kept, net)), input_layer(getattr(moved, net))
        np.testing.assert_allclose(wk.weight.detach().numpy(),
                                   wm.weight.detach().numpy() * s1[None, :], rtol=1e-5,
                                   atol=1e-6)
        np.testing.assert_allclose(wk.bias.detach().numpy(),
                                   (wm.bias.detach().double().numpy()
                                    + wm.weight.detach().double().numpy() @ obs.mean(0)),
                                   rtol=1e-5, atol=1e-5)
    # the preserved policy is the post-step one on raw observations; the other is not
    o = torch.as_tensor(obs[:64], dtype=torch.float32)
    with torch.no_grad():
        assert not torch.allclose(kept.policy.mode(o), moved.policy.mode(o), atol=1e-4)
    kept.sampler.close()
    moved.sampler.close()
