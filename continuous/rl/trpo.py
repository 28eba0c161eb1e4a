r"""Trust region policy optimisation (Schulman et al. 2015) with GAE (Schulman et al. 2016).

The policy step of WAIL (Algorithm 1, line "KL-constrained natural gradient step") and of the
expert training. One TRPO step solves

.. math::
    \max_\theta\; L(\theta) = \hat{\mathbb E}\Big[\frac{\pi_\theta(a\mid s)}
        {\pi_{\theta_\text{old}}(a\mid s)} \hat A(s,a)\Big]
    \quad\text{s.t.}\quad \bar D_{KL}(\theta_\text{old}, \theta) =
    \hat{\mathbb E}_s\big[D_{KL}(\pi_{\theta_\text{old}}(\cdot\mid s)\,\|\,\pi_\theta(\cdot\mid s))\big]
    \le \delta

by the natural-gradient direction :math:`s = H^{-1} g` (conjugate gradient on Fisher-vector
products :math:`Hv = \nabla_\theta\big((\nabla_\theta \bar D_{KL})^\top v\big)`), the maximal
step :math:`\sqrt{2\delta / s^\top H s}\, s`, and a backtracking line search that accepts the
first fraction of the step for which the measured KL is at most :math:`\delta` **and** the
surrogate improved. See Spinning Up's TRPO page for the derivation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical, Distribution, Independent, Normal, kl_divergence

from continuous.rl.rollout import RolloutBatch


def compute_gae(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    dones: np.ndarray,
    gamma: float,
    lam: float,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Generalised advantage estimates (Schulman et al. 2016, Eq. 16) and value targets.

    .. math::
        \delta_t = r_t + \gamma V'_t - V(s_t), \qquad
        \hat A_t = \delta_t + \gamma\lambda (1 - \text{done}_t)\, \hat A_{t+1},
        \qquad \hat R_t = \hat A_t + V(s_t)

    where :math:`V'_t` is the value of the state that *follows* step t: :math:`V(s_{t+1})`
    inside an episode, :math:`V(s_T)` of the final observation when the episode was truncated
    by the time limit, and the value of the terminal state when it terminated (0, or the value
    of the absorbing state :math:`r(s_\text{abs})/(1-\gamma)`, see :mod:`continuous.rewards`).
    ``done_t`` cuts the λ-trace at episode ends, whatever the reason.

    Parameters
    ----------
    rewards, values, next_values, dones : (T, N) arrays, time first, N parallel environments.
    gamma : discount in [0, 1].
    lam : GAE λ in [0, 1].

    Returns
    -------
    advantages, returns : (T, N) float64 arrays.
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    shape = rewards.shape
    if rewards.ndim != 2:
        raise ValueError(f"rewards must be (T, N), got shape {shape}")
    arrays = {}
    for name, x in (("values", values), ("next_values", next_values), ("dones", dones)):
        x = np.asarray(x, dtype=np.float64)
        if x.shape != shape:
            raise ValueError(f"{name} has shape {x.shape}, expected rewards' shape {shape}")
        arrays[name] = x
    for name, x in (("rewards", rewards), *arrays.items()):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name} contains NaN or inf")
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")
    if not 0.0 <= lam <= 1.0:
        raise ValueError(f"lam must be in [0, 1], got {lam}")
    v, nv, d = arrays["values"], arrays["next_values"], arrays["dones"]
    # the next two lines implement GAE-lambda as a backward recursion
    deltas = rewards + gamma * nv - v
    adv = np.zeros(shape)
    last = np.zeros(shape[1])
    for t in range(shape[0] - 1, -1, -1):
        last = deltas[t] + gamma * lam * (1.0 - d[t]) * last
        adv[t] = last
    return adv, adv + v


def conjugate_gradient(
    matvec: Callable[[torch.Tensor], torch.Tensor],
    b: torch.Tensor,
    n_iters: int = 10,
    residual_tol: float = 1e-10,
) -> torch.Tensor:
    r"""Solve :math:`Hx = b` for symmetric positive definite H given only :math:`v\mapsto Hv`.

    Standard CG (Nocedal & Wright, Alg. 5.2) from :math:`x_0 = 0`; stops after ``n_iters``
    iterations or when :math:`\|r\|^2 <` ``residual_tol``. Exact after ``len(b)`` iterations in
    exact arithmetic.

    Parameters
    ----------
    matvec : function (n,) -> (n,), the product with H.
    b : (n,) tensor.
    """
    if b.ndim != 1:
        raise ValueError(f"b must be a vector, got shape {tuple(b.shape)}")
    if n_iters < 1:
        raise ValueError(f"n_iters must be >= 1, got {n_iters}")
    x = torch.zeros_like(b)
    r = b.clone()
    p = b.clone()
    rr = r @ r
    for _ in range(n_iters):
        if rr < residual_tol:
            break
        hp = matvec(p)
        alpha = rr / (p @ hp)
        x = x + alpha * p
        r = r - alpha * hp
        rr_new = r @ r
        p = r + (rr_new / rr) * p
        rr = rr_new
    return x


def flat_params(module: nn.Module) -> torch.Tensor:
    """All trainable parameters of ``module`` concatenated into one vector."""
    return torch.cat([p.data.reshape(-1) for p in module.parameters() if p.requires_grad])


def set_flat_params(module: nn.Module, flat: torch.Tensor) -> None:
    """Inverse of :func:`flat_params`."""
    params = [p for p in module.parameters() if p.requires_grad]
    total = sum(p.numel() for p in params)
    if flat.ndim != 1 or flat.numel() != total:
        raise ValueError(f"flat vector has shape {tuple(flat.shape)}, module has {total} parameters")
    i = 0
    for p in params:
        n = p.numel()
        p.data.copy_(flat[i : i + n].view_as(p))
        i += n


def _flat_grad(y: torch.Tensor, params, create_graph: bool = False) -> torch.Tensor:
    grads = torch.autograd.grad(y, params, create_graph=create_graph, allow_unused=True)
    return torch.cat(
        [(g if g is not None else torch.zeros_like(p)).reshape(-1) for g, p in zip(grads, params, strict=True)]
    )


def detach_distribution(d: Distribution) -> Distribution:
    """A copy of a Gaussian / categorical policy distribution with no gradient (:math:`\\pi_{old}`)."""
    if isinstance(d, Independent):
        return Independent(detach_distribution(d.base_dist), d.reinterpreted_batch_ndims)
    if isinstance(d, Normal):
        return Normal(d.loc.detach(), d.scale.detach())
    if isinstance(d, Categorical):
        return Categorical(logits=d.logits.detach())
    raise TypeError(f"unsupported distribution {type(d).__name__}")


def mean_kl(policy: nn.Module, obs: torch.Tensor, old_dist: Distribution) -> torch.Tensor:
    r""":math:`\bar D_{KL} = \frac1B\sum_b D_{KL}(\pi_\text{old}(\cdot\mid s_b)\|\pi_\theta(\cdot\mid s_b))`."""
    return kl_divergence(old_dist, policy.dist(obs)).mean()


def fisher_vector_product(
    policy: nn.Module,
    obs: torch.Tensor,
    v: torch.Tensor,
    damping: float = 0.0,
    old_dist: Distribution | None = None,
) -> torch.Tensor:
    r"""Product of the Fisher matrix (Hessian of the mean KL at :math:`\theta_\text{old}`) with v.

    .. math::
        (H + \text{damping}\cdot I)\,v, \qquad
        H = \nabla^2_\theta\, \bar D_{KL}(\theta_\text{old}, \theta)\big|_{\theta=\theta_\text{old}},
        \qquad Hv = \nabla_\theta\big((\nabla_\theta \bar D_{KL})^\top v\big)

    This is the product :func:`trpo_step`'s conjugate gradient and step size use.

    Parameters
    ----------
    policy : module with ``dist(obs)``; its current parameters are :math:`\theta_\text{old}`.
    obs : (B, obs_dim) observations.
    v : (n_params,) vector.
    damping : Tikhonov damping added to H (the paper's TRPO table uses 0.01).
    old_dist : :math:`\pi_{\theta_\text{old}}(\cdot\mid s_b)` on ``obs`` without gradient (batch
        shape (B,)), to compute it once for many products; ``None``: from ``policy`` now.
    """
    params = [p for p in policy.parameters() if p.requires_grad]
    if old_dist is None:
        old = detach_distribution(policy.dist(obs))
    else:
        if tuple(old_dist.batch_shape) != (obs.shape[0],):
            raise ValueError(
                f"old_dist has batch shape {tuple(old_dist.batch_shape)}, "
                f"expected ({obs.shape[0]},) to match obs"
            )
        old = old_dist
    kl = mean_kl(policy, obs, old)
    g = _flat_grad(kl, params, create_graph=True)
    hv = _flat_grad(g @ v, params)
    return hv + damping * v


@dataclass(frozen=True)
class TRPOStepResult:
    """Outcome of one :func:`trpo_step`.

    Attributes
    ----------
    accepted : whether a step fraction passed the line search (else parameters unchanged).
    kl : measured mean KL between the old and the new policy (0 if rejected).
    surrogate_before, surrogate_after : :math:`L(\\theta_\\text{old})` and :math:`L(\\theta_\\text{new})`.
    expected_improvement : first-order prediction :math:`g^\\top \\Delta\\theta` for the full step.
    step_fraction : accepted fraction of the maximal step (0 if rejected).
    entropy : mean policy entropy after the step.
    """

    accepted: bool
    kl: float
    surrogate_before: float
    surrogate_after: float
    expected_improvement: float
    step_fraction: float
    entropy: float


def trpo_step(
    policy: nn.Module,
    obs: torch.Tensor,
    actions: torch.Tensor,
    advantages: torch.Tensor,
    max_kl: float = 0.01,
    damping: float = 0.1,
    cg_iters: int = 10,
    backtrack_iters: int = 10,
    backtrack_coeff: float = 0.5,
    fvp_stride: int = 1,
) -> TRPOStepResult:
    r"""One TRPO update of ``policy`` in place (module docstring gives the problem).

    The old policy :math:`\pi_{\theta_\text{old}}` is ``policy`` as passed in (its log-probs
    are recomputed here, with the normaliser statistics the policy holds now).

    Parameters
    ----------
    policy : Gaussian or categorical policy (``continuous.networks``).
    obs : (B, obs_dim) raw observations.
    actions : (B, act_dim) float or (B,) int actions.
    advantages : (B,) advantage estimates (normalise them beforehand if wanted).
    max_kl : trust region radius :math:`\delta` (paper's Table "TRPO training parameters": 0.01).
    damping : added to the Fisher matrix for the CG solve.
    cg_iters, backtrack_iters, backtrack_coeff : solver and line-search settings.
    fvp_stride : the Fisher-vector products of conjugate gradient use every ``fvp_stride``-th
        sample (OpenAI baselines' TRPO uses 5); the gradient, the step size
        :math:`\sqrt{2\delta/s^\top Hs}` and the line search's KL and surrogate use all of
        them, so the KL bound holds on the full batch whatever the stride.
    """
    if obs.ndim != 2 or obs.shape[0] == 0:
        raise ValueError(f"obs must be a non-empty (B, obs_dim) tensor, got {tuple(obs.shape)}")
    b = obs.shape[0]
    if advantages.shape != (b,):
        raise ValueError(f"advantages has shape {tuple(advantages.shape)}, expected ({b},)")
    if actions.shape[0] != b:
        raise ValueError(f"actions has {actions.shape[0]} rows, obs has {b}")
    if not max_kl > 0:
        raise ValueError(f"max_kl must be > 0, got {max_kl}")
    if not torch.isfinite(advantages).all():
        raise ValueError("advantages contain NaN or inf")
    if not isinstance(fvp_stride, int) or fvp_stride < 1:
        raise ValueError(f"fvp_stride must be a positive int, got {fvp_stride!r}")
    params = [p for p in policy.parameters() if p.requires_grad]
    with torch.no_grad():
        old_dist = detach_distribution(policy.dist(obs))
        old_logp = old_dist.log_prob(actions)

    def surrogate() -> torch.Tensor:
        return (torch.exp(policy.log_prob(obs, actions) - old_logp) * advantages).mean()

    loss = surrogate()
    g = _flat_grad(loss, params)
    surr_before = float(loss.detach())
    if not torch.isfinite(g).all() or float(g.norm()) == 0.0:
        return TRPOStepResult(False, 0.0, surr_before, surr_before, 0.0, 0.0,
                              float(old_dist.entropy().mean()))

    obs_sub = obs[::fvp_stride]
    old_sub = old_dist if fvp_stride == 1 else detach_distribution(policy.dist(obs_sub))

    def fvp(v: torch.Tensor) -> torch.Tensor:
        return fisher_vector_product(policy, obs_sub, v, damping, old_dist=old_sub)

    step_dir = conjugate_gradient(fvp, g, cg_iters)
    shs = float(step_dir @ fisher_vector_product(policy, obs, step_dir, damping, old_dist=old_dist))
    if not np.isfinite(shs) or shs <= 0:
        return TRPOStepResult(False, 0.0, surr_before, surr_before, 0.0, 0.0,
                              float(old_dist.entropy().mean()))
    full_step = step_dir * np.sqrt(2.0 * max_kl / shs)
    expected = float(g @ full_step)
    theta_old = flat_params(policy)
    frac = 1.0
    with torch.no_grad():
        for _ in range(backtrack_iters):
            set_flat_params(policy, theta_old + frac * full_step)
            new_dist = policy.dist(obs)
            kl = float(kl_divergence(old_dist, new_dist).mean())
            surr = float((torch.exp(new_dist.log_prob(actions) - old_logp) * advantages).mean())
            if np.isfinite(kl) and kl <= max_kl and surr > surr_before:
                return TRPOStepResult(True, kl, surr_before, surr, expected, frac,
                                      float(new_dist.entropy().mean()))
            frac *= backtrack_coeff
        set_flat_params(policy, theta_old)
    return TRPOStepResult(False, 0.0, surr_before, surr_before, expected, 0.0,
                          float(old_dist.entropy().mean()))


def fit_value(
    value_net: nn.Module,
    optimizer: torch.optim.Optimizer,
    obs_normalized: torch.Tensor,
    returns: torch.Tensor,
    epochs: int = 10,
    minibatch_size: int = 256,
    generator: torch.Generator | None = None,
) -> float:
    r"""Value regression :math:`\min_\phi \hat{\mathbb E}[(V_\phi(\bar s) - \hat R)^2]` by
    ``epochs`` passes of Adam over shuffled minibatches; returns the final full-batch MSE."""
    n = obs_normalized.shape[0]
    if returns.shape != (n,):
        raise ValueError(f"returns has shape {tuple(returns.shape)}, expected ({n},)")
    for _ in range(epochs):
        perm = torch.randperm(n, generator=generator)
        # one gather per epoch, then contiguous slices: the same minibatches as indexing with
        # perm[i : i + minibatch_size] each time, with one copy instead of n / minibatch_size
        obs_p, ret_p = obs_normalized[perm], returns[perm]
        for i in range(0, n, minibatch_size):
            loss = (value_net(obs_p[i : i + minibatch_size])
                    - ret_p[i : i + minibatch_size]).pow(2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    with torch.no_grad():
        return float((value_net(obs_normalized) - returns).pow(2).mean())


@dataclass(frozen=True)
class PolicyUpdateResult:
    """Diagnostics of :func:`update_policy` (TRPO step + value regression)."""

    trpo: TRPOStepResult
    value_loss: float
    explained_variance: float
    advantage_mean: float
    return_mean: float


def update_policy(
    policy: nn.Module,
    value_net: nn.Module,
    value_optimizer: torch.optim.Optimizer,
    batch: RolloutBatch,
    rewards: np.ndarray | None = None,
    terminal_values: np.ndarray | float = 0.0,
    *,
    gamma: float = 0.99,
    lam: float = 0.97,
    max_kl: float = 0.01,
    damping: float = 0.1,
    vf_epochs: int = 10,
    vf_minibatch: int = 256,
    generator: torch.Generator | None = None,
    fvp_stride: int = 1,
    cg_iters: int = 10,
) -> PolicyUpdateResult:
    r"""GAE advantages on ``rewards``, one :func:`trpo_step`, then :func:`fit_value`.

    The value of the state after step t is :math:`V(s_{t+1})` (``batch.next_obs``, which holds
    the final observation at time-limit truncations, so these are bootstrapped) except where
    the episode *terminated*, where it is ``terminal_values`` (0 for the true MDP; the
    absorbing state's value :math:`r(s_\text{abs})/(1-\gamma)` for learned rewards). Advantages
    are standardised before the TRPO step.

    Parameters
    ----------
    batch : the :class:`~continuous.rl.rollout.RolloutBatch` (``obs``, ``next_obs`` (T, N,
        obs_dim) raw observations; ``actions`` (T, N, act_dim) or (T, N); ``terminated``,
        ``dones`` (T, N)).
    rewards : (T, N) rewards to learn from (default ``batch.rewards``, the true ones).
    terminal_values : scalar or (T, N).
    gamma, lam, max_kl, damping : discount, GAE lambda, trust region, Fisher damping.
    vf_epochs, vf_minibatch, generator : value regression (:func:`fit_value`).
    fvp_stride, cg_iters : of :func:`trpo_step`.
    """
    obs, actions, next_obs = batch.obs, batch.actions, batch.next_obs
    terminated, dones = batch.terminated, batch.dones
    rewards = batch.rewards if rewards is None else rewards
    t_, n_ = rewards.shape
    obs_t = torch.as_tensor(obs.reshape(t_ * n_, -1), dtype=torch.float32)
    nobs_t = torch.as_tensor(next_obs.reshape(t_ * n_, -1), dtype=torch.float32)
    with torch.no_grad():
        obs_n = policy.normalizer(obs_t)
        values = value_net(obs_n).numpy().reshape(t_, n_)
        next_values = value_net(policy.normalizer(nobs_t)).numpy().reshape(t_, n_)
    next_values = np.where(terminated, terminal_values, next_values)
    adv, ret = compute_gae(rewards, values, next_values, dones.astype(np.float64), gamma, lam)
    adv_flat = adv.reshape(-1)
    adv_std = (adv_flat - adv_flat.mean()) / (adv_flat.std() + 1e-8)
    act_t = torch.as_tensor(actions.reshape(t_ * n_, *actions.shape[2:]))
    act_t = act_t.long() if policy.discrete else act_t.float()
    step = trpo_step(
        policy, obs_t, act_t, torch.as_tensor(adv_std, dtype=torch.float32), max_kl, damping,
        cg_iters=cg_iters, fvp_stride=fvp_stride,
    )
    ret_t = torch.as_tensor(ret.reshape(-1), dtype=torch.float32)
    vloss = fit_value(value_net, value_optimizer, obs_n, ret_t, vf_epochs, vf_minibatch, generator)
    var = float(np.var(ret))
    ev = float(1.0 - np.var(ret - values) / var) if var > 0 else float("nan")
    return PolicyUpdateResult(step, vloss, ev, float(adv.mean()), float(ret.mean()))
