"""continuous.rl.bc: the held-out split of GAIL's BC protocol, the snapshot it keeps (checked by
recomputing the held-out error of the returned policy in numpy), reproducibility, bad input."""

import numpy as np
import pytest
import torch

from continuous.networks import GaussianPolicy
from continuous.rl.bc import fit_bc, fit_bc_validated


def _policy(seed: int, obs_dim: int = 3, act_dim: int = 2) -> GaussianPolicy:
    torch.manual_seed(seed)
    return GaussianPolicy(obs_dim, act_dim, hidden=(16, 16), obs_clip=None)


def _numpy_mean_action(policy: GaussianPolicy, obs: np.ndarray) -> np.ndarray:
    """The policy's mean action by hand: normalise, then tanh layers, then the last affine map."""
    sd = {k: v.detach().numpy().astype(np.float64) for k, v in policy.state_dict().items()}
    z = (obs - sd["normalizer.mean"]) / np.sqrt(sd["normalizer.var"] + 1e-8)
    lin = sorted({k.rsplit(".", 1)[0] for k in sd if k.startswith("mean_net.")},
                 key=lambda k: int(k.split(".")[1]))
    for i, name in enumerate(lin):
        z = z @ sd[f"{name}.weight"].T + sd[f"{name}.bias"]
        if i < len(lin) - 1:
            z = np.tanh(z)
    return z


def _held_out_mse(policy, obs, act, rows) -> float:
    return float(((_numpy_mean_action(policy, obs[rows]) - act[rows]) ** 2).sum(1).mean())


def test_split_is_a_partition_with_the_stated_sizes():
    rng = np.random.default_rng(0)
    obs, act = rng.normal(size=(20, 3)), rng.normal(size=(20, 2))
    pol = _policy(0)
    res = fit_bc_validated(pol, torch.optim.Adam(pol.parameters(), 1e-3), obs, act, steps=3,
                           eval_every=1, generator=torch.Generator().manual_seed(0))
    assert len(res.train_rows) == int(0.7 * 20) == 14 and len(res.val_rows) == 6
    assert sorted(np.concatenate([res.train_rows, res.val_rows]).tolist()) == list(range(20))
    assert res.snapshot_steps == (0, 1, 2, 3) and len(res.losses) == 3


def test_kept_policy_is_the_snapshot_with_the_smallest_held_out_error():
    # pure-noise labels on few pairs: training fits the noise, the held-out error goes up again,
    # so the kept snapshot is not the last one
    rng = np.random.default_rng(1)
    obs, act = rng.normal(size=(12, 3)), rng.normal(size=(12, 2))
    pol = _policy(1)
    res = fit_bc_validated(pol, torch.optim.Adam(pol.parameters(), 1e-2), obs, act,
                           steps=1500, batch_size=8, eval_every=50,
                           generator=torch.Generator().manual_seed(1))
    assert res.best_step == res.snapshot_steps[int(np.argmin(res.val_error))]
    kept = _held_out_mse(pol, obs, act, res.val_rows)
    assert kept == pytest.approx(min(res.val_error), rel=1e-4)
    assert res.best_step < res.snapshot_steps[-1]
    assert kept < res.val_error[-1] - 1e-3


def test_learns_a_noiseless_map_and_draws_minibatches_with_replacement():
    # 35 training pairs and minibatches of 128, as with N = 1 at k = 20 (50 pairs)
    rng = np.random.default_rng(2)
    obs = rng.normal(size=(50, 3))
    act = np.tanh(obs @ rng.normal(size=(3, 2)) * 0.5)
    pol = _policy(2)
    res = fit_bc_validated(pol, torch.optim.Adam(pol.parameters(), 3e-3), obs, act,
                           steps=1500, eval_every=100,
                           generator=torch.Generator().manual_seed(2))
    assert len(res.train_rows) == 35
    assert _held_out_mse(pol, obs, act, res.val_rows) < 0.1 * res.val_error[0]


def test_same_generator_seed_same_result_and_fit_bc_unchanged():
    rng = np.random.default_rng(3)
    obs, act = rng.normal(size=(30, 3)), rng.normal(size=(30, 2))
    outs = []
    for _ in range(2):
        pol = _policy(3)
        r = fit_bc_validated(pol, torch.optim.Adam(pol.parameters(), 1e-3), obs, act,
                             steps=40, eval_every=10, generator=torch.Generator().manual_seed(3))
        outs.append((r, [p.detach().clone() for p in pol.parameters()]))
    assert outs[0][0].val_error == outs[1][0].val_error
    assert all(torch.equal(a, b) for a, b in zip(outs[0][1], outs[1][1], strict=True))
    pol = _policy(3)
    assert len(fit_bc(pol, torch.optim.Adam(pol.parameters(), 1e-3), obs, act, 2)) == 2


@pytest.mark.parametrize("kwargs, match", [
    (dict(steps=0), "steps must be a positive integer"),
    (dict(batch_size=-1), "batch_size must be a positive integer"),
    (dict(eval_every=1.5), "eval_every must be a positive integer"),
    (dict(train_frac=1.0), r"train_frac must lie in \(0, 1\)"),
    (dict(train_frac=0.0), r"train_frac must lie in \(0, 1\)"),
])
def test_bad_arguments_are_named(kwargs, match):
    pol = _policy(4)
    obs, act = np.zeros((10, 3)), np.zeros((10, 2))
    with pytest.raises(ValueError, match=match):
        fit_bc_validated(pol, torch.optim.Adam(pol.parameters()), obs, act, **kwargs)


def test_too_few_pairs_or_mismatched_rows_are_named():
    pol = _policy(5)
    opt = torch.optim.Adam(pol.parameters())
    with pytest.raises(ValueError, match="needs more pairs than the 1 given"):
        fit_bc_validated(pol, opt, np.zeros((1, 3)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="obs has 4 rows but actions has 3"):
        fit_bc_validated(pol, opt, np.zeros((4, 3)), np.zeros((3, 2)))
    bad = np.zeros((4, 2))
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match="actions contains 1 NaN/inf entries"):
        fit_bc_validated(pol, opt, np.zeros((4, 3)), bad)
