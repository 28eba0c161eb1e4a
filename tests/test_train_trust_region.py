"""The observation-statistics update stays inside TRPO's trust region (issue: BC-initialised
statistics from the expert's states, merged with the first policy batch, used to move the
Hopper policy by KL 3.4 against max_kl 0.02)."""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch.distributions import kl_divergence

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
    on the batch states, is at most max_kl (the line search's bound) + 1e-5 float slack."""
    cfg = TrainConfig(env="hopper", n_envs=4, steps_per_env=128, bc_init_epochs=50,
                      progress=False, seed=0)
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


def test_short_run_from_bc_init_keeps_the_bc_score(tmp_path):
    """Two WAIL iterations after BC initialisation do not lose the BC policy's return
    (deterministic evaluation on the same seeds; before the fix: 2130 -> 790)."""
    cfg = TrainConfig(env="hopper", progress=False, seed=0)
    tr = Trainer(cfg, tmp_path)
    tr.bc_iteration(cfg.bc_init_epochs)
    bc = evaluate(tr.policy, tr.spec, 5, seed=77).mean
    for _ in range(2):
        tr.adversarial_iteration()
    after = evaluate(tr.policy, tr.spec, 5, seed=77).mean
    tr.sampler.close()
    assert after >= 0.8 * bc, (bc, after)
    assert np.isfinite(after)
