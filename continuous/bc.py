r"""Behaviour cloning: maximum likelihood of the expert's actions with Adam (paper Sec. 5).

.. math::
    \max_\theta\; \frac1L \sum_{t=1}^{L} \log \pi_\theta(a^E_t \mid s^E_t)
"""

from __future__ import annotations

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
