r"""Behaviour cloning: maximum likelihood of the expert's actions with Adam (paper Sec. 5).

.. math::
    \max_\theta\; \frac1L \sum_{t=1}^{L} \log \pi_\theta(a^E_t \mid s^E_t)

Two protocols: :func:`fit_bc` (this package's BC, ``continuous.train --algo bc``: every pair,
``bc_epochs`` shuffled passes, the last parameters) and :func:`fit_bc_validated` (GAIL's
experiments: a 70/30 train / held-out split, a fixed number of Adam steps on minibatches drawn
with replacement, the snapshot with the smallest held-out error), which
``studies/bc_protocol.py`` compares.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


def bc_loss(policy: torch.nn.Module, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """Negative mean log-likelihood of ``actions`` (B, act_dim) / (B,) under ``policy``."""
    return -policy.log_prob(obs, actions).mean()


def fit_bc(policy: torch.nn.Module, optimizer: torch.optim.Optimizer, obs: np.ndarray,
           actions: np.ndarray, epochs: int, minibatch_size: int = 256,
           generator: torch.Generator | None = None) -> list[float]:
    """``epochs`` passes of Adam over shuffled minibatches; returns the loss of each epoch
    (mean over its minibatches)."""
    o = torch.as_tensor(np.array(obs, dtype=np.float32))
    a = torch.as_tensor(np.array(actions))
    a = a.long() if policy.discrete else a.float()
    n = o.shape[0]
    losses = []
    for _ in range(epochs):
        perm = torch.randperm(n, generator=generator)
        tot, k = 0.0, 0
        for i in range(0, n, minibatch_size):
            idx = perm[i : i + minibatch_size]
            loss = bc_loss(policy, o[idx], a[idx])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            tot += float(loss.detach())
            k += 1
        losses.append(tot / k)
    return losses


@dataclass(frozen=True)
class ValidatedBC:
    """What :func:`fit_bc_validated` did: the split, the snapshots it scored and the one kept.

    Attributes
    ----------
    train_rows, val_rows : (n_train,), (n_val,) indices into the pairs given, disjoint, their
        union all of them.
    snapshot_steps : (m,) the Adam step counts at which the policy was scored (0 first).
    val_error : (m,) the held-out error of each snapshot (squared error of the mean action for
        a Gaussian policy, negative log-likelihood for a categorical one).
    best_step : the snapshot kept (the first one with the smallest ``val_error``).
    losses : (steps,) the training minibatch loss of every step.
    """

    train_rows: np.ndarray
    val_rows: np.ndarray
    snapshot_steps: tuple[int, ...]
    val_error: tuple[float, ...]
    best_step: int
    losses: tuple[float, ...]


def _held_out_error(policy: torch.nn.Module, o: torch.Tensor, a: torch.Tensor) -> float:
    with torch.no_grad():
        if policy.discrete:
            return float(bc_loss(policy, o, a))
        return float(((policy.mode(o) - a) ** 2).sum(dim=1).mean())


def fit_bc_validated(policy: torch.nn.Module, optimizer: torch.optim.Optimizer,
                     obs: np.ndarray, actions: np.ndarray, steps: int = 20_000,
                     batch_size: int = 128, train_frac: float = 0.7, eval_every: int = 1000,
                     generator: torch.Generator | None = None) -> ValidatedBC:
    r"""Behaviour cloning with a held-out split and snapshot selection, as GAIL's experiments
    ran it (Ho & Ermon 2016; their code, ``openai/imitation``: ``scripts/imitate_mj.py --mode
    bclone`` with the pipeline's ``--max_iter 20001``, and ``scripts/im_pipeline.py``, which
    evaluates "the policy with the best validation accuracy").

    A random :math:`\lfloor f n\rfloor` of the ``n`` pairs (``train_frac`` :math:`f`) form the
    training set :math:`T`, the rest the held-out set :math:`V`. Each of ``steps`` Adam steps
    descends :math:`-\frac1B\sum_{i\in\mathcal B}\log\pi_\theta(a_i\mid s_i)` on :math:`B` =
    ``batch_size`` pairs drawn from :math:`T` *with replacement*. At step 0 and every
    ``eval_every`` steps the policy is scored on :math:`V`,

    .. math::
        e(\theta) = \frac1{|V|}\sum_{i\in V}\lVert\mu_\theta(s_i) - a_i\rVert_2^2

    (Gaussian: the mean action :math:`\mu_\theta`, independent of the standard deviation;
    categorical: the negative log-likelihood), and the policy is left with the parameters of
    the snapshot with the smallest :math:`e` (the first, on ties). Compare :func:`fit_bc`
    (this package's default): all pairs, ``epochs`` passes, the last parameters.

    ``obs`` (n, obs_dim), ``actions`` (n, act_dim) or (n,); ``n >= 2`` so that both sets are
    non-empty. ``ValueError`` for bad arguments.
    """
    o = torch.as_tensor(np.array(obs, dtype=np.float32))
    a = torch.as_tensor(np.array(actions))
    a = a.long() if policy.discrete else a.float()
    n = o.shape[0]
    for name, v in (("steps", steps), ("batch_size", batch_size), ("eval_every", eval_every)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name} must be a positive integer, got {v!r}")
    if not 0.0 < train_frac < 1.0:
        raise ValueError(f"train_frac must lie in (0, 1), got {train_frac!r}")
    if a.shape[0] != n:
        raise ValueError(f"obs has {n} rows but actions has {a.shape[0]}")
    for name, x in (("obs", o), ("actions", a)):
        if x.is_floating_point() and not torch.isfinite(x).all():
            raise ValueError(f"{name} contains {int((~torch.isfinite(x)).sum())} NaN/inf entries")
    n_train = int(train_frac * n)
    if n_train < 1 or n_train == n:
        raise ValueError(f"a train/validation split with train_frac={train_frac} needs more "
                         f"pairs than the {n} given (both sets must be non-empty)")
    perm = torch.randperm(n, generator=generator)
    train_rows, val_rows = perm[:n_train], perm[n_train:]
    o_t, a_t, o_v, a_v = o[train_rows], a[train_rows], o[val_rows], a[val_rows]
    snap_steps, errors, losses = [0], [_held_out_error(policy, o_v, a_v)], []
    best = {k: v.detach().clone() for k, v in policy.state_dict().items()}
    best_err, best_step = errors[0], 0
    for step in range(1, steps + 1):
        idx = torch.randint(n_train, (batch_size,), generator=generator)
        loss = bc_loss(policy, o_t[idx], a_t[idx])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
        if step % eval_every == 0:
            err = _held_out_error(policy, o_v, a_v)
            snap_steps.append(step)
            errors.append(err)
            if err < best_err:
                best_err, best_step = err, step
                best = {k: v.detach().clone() for k, v in policy.state_dict().items()}
    policy.load_state_dict(best)
    return ValidatedBC(train_rows.numpy(), val_rows.numpy(), tuple(snap_steps), tuple(errors),
                       best_step, tuple(losses))
