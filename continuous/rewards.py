r"""Learned rewards: the WAIL Kantorovich potential, the GAIL discriminator, absorbing states.

WAIL (Algorithm 1, reward step) ascends the regularised OT dual of Eq. (reg_ot),

.. math::
    \max_w\; \sum_j b_j\, r_w(y_j) - \sum_i a_i\, r_w(x_i)
        + \sum_{i,j} a_i b_j\, \Omega_{d,\varepsilon}\big(r_w(y_j) - r_w(x_i) - d(x_i, y_j)\big)

with source :math:`x_i` = policy state-actions (weights :math:`a`), target :math:`y_j` =
expert state-actions (weights :math:`b`), Euclidean ground cost :math:`d` on concatenated
:math:`[s, a]` features, and :math:`\Omega` from :mod:`wail_ref.regularized` (L2 by default,
entropic as an option): one implementation shared with the tabular code. The potential is high
on the expert; the policy is trained on the reward :math:`r_w(s,a)` (Eq. (policy_gradient)).

GAIL's discriminator :math:`D(s,a) = \sigma(f(s,a))` is trained to be 1 on the policy and 0 on
the expert (Ho & Ermon 2016, Eq. 17), and the policy's *cost* is :math:`\log D(s,a)` (paper
Sec. 5), i.e. its reward is :math:`-\log D(s,a) = \operatorname{softplus}(-f(s,a)) > 0`.

**Termination and the reward's constant (absorbing states).** A Kantorovich potential is
defined up to an additive constant :math:`c`. In an episodic task that terminates early, a
constant reward changes the return of a trajectory by :math:`c \times` its length, so the
sign of :math:`c` alone decides whether falling early is good or bad (GAIL's positive reward
:math:`-\log D` hides a survival bonus). Following DAC (Kostrikov et al. 2019) we make the MDP
non-terminating: a terminated episode goes on in an *absorbing state* :math:`s_\text{abs}`
whose reward :math:`r(s_\text{abs})` is learned like any other. Then

* features are :math:`[s, a, 0]` for real state-actions and :math:`[0, 0, 1]` for the absorbing
  state (:func:`reward_inputs`);
* in the occupancy samples, an episode that terminated after :math:`T` of the time limit's
  :math:`H` steps contributes one absorbing sample of weight :math:`H - T` (the absorbing steps
  it would have had up to the time limit), both for the policy and for the expert
  (:func:`rollout_samples`, :func:`demo_samples`);
* the ground cost between a real and the absorbing state-action is a constant
  ``absorbing_cost`` (default: the diameter of the expert's standardised features), 0 between
  two absorbing ones;
* in the policy step the value after a terminal transition is that of staying absorbed,
  :math:`r(s_\text{abs})/(1-\gamma)` (:func:`policy_rewards`), instead of 0.

With this, :math:`r \to r + c` adds :math:`c` to *every* step of every (infinite) trajectory:
the dual objective is unchanged (weights sum to one on both sides) and, with the value function
shifted by :math:`c/(1-\gamma)`, every GAE advantage is unchanged, so the policy gradient is
too (``tests/test_rewards.py`` checks both, and that the zero-terminal-value convention fails).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from continuous.envs import EnvSpec


def sa_features(obs: np.ndarray | torch.Tensor, actions, spec: EnvSpec) -> torch.Tensor:
    """Concatenated :math:`[s, a]` features, (B, obs_dim + act_dim); Discrete actions one-hot."""
    o = torch.as_tensor(np.array(obs, dtype=np.float32))
    if o.ndim != 2 or o.shape[1] != spec.obs_dim:
        raise ValueError(f"obs must be (B, {spec.obs_dim}), got {tuple(o.shape)}")
    if spec.discrete:
        a = F.one_hot(torch.as_tensor(np.array(actions)).long(), spec.act_dim).float()
    else:
        a = torch.as_tensor(np.array(actions, dtype=np.float32))
    if a.shape != (o.shape[0], spec.act_dim):
        raise ValueError(f"actions give features {tuple(a.shape)}, expected ({o.shape[0]}, "
                         f"{spec.act_dim})")
    return torch.cat([o, a], dim=1)


@dataclass(frozen=True)
class OccupancySamples:
    r"""Weighted state-action samples of an occupancy measure, absorbing state included.

    Attributes
    ----------
    features : (B, D) float tensor of :math:`[s, a]` (zeros for absorbing samples).
    absorbing : (B,) bool tensor, the sample is the absorbing state.
    weights : (B,) float64 tensor, nonnegative, summing to 1.
    """

    features: torch.Tensor
    absorbing: torch.Tensor
    weights: torch.Tensor

    def __post_init__(self):
        b = self.features.shape[0]
        if self.absorbing.shape != (b,) or self.weights.shape != (b,):
            raise ValueError(f"absorbing {tuple(self.absorbing.shape)} and weights "
                             f"{tuple(self.weights.shape)} must be ({b},)")
        if b == 0:
            raise ValueError("no samples")
        if (self.weights < 0).any() or abs(float(self.weights.sum()) - 1.0) > 1e-6:
            raise ValueError("weights must be nonnegative and sum to 1 (tolerance 1e-6)")

    def sample(self, n: int, generator: torch.Generator | None = None) -> OccupancySamples:
        """``n`` i.i.d. draws with probabilities ``weights``, returned with uniform weights."""
        idx = torch.multinomial(self.weights, n, replacement=True, generator=generator)
        return OccupancySamples(self.features[idx], self.absorbing[idx],
                                torch.full((n,), 1.0 / n, dtype=torch.float64))


def _with_absorbing(feat: torch.Tensor, weights: np.ndarray, abs_weights: np.ndarray
                    ) -> OccupancySamples:
    n_abs = int((abs_weights > 0).sum())
    feats = torch.cat([feat, torch.zeros(n_abs, feat.shape[1])], 0)
    absorbing = torch.cat([torch.zeros(feat.shape[0], dtype=torch.bool),
                           torch.ones(n_abs, dtype=torch.bool)])
    w = np.concatenate([weights, abs_weights[abs_weights > 0]]).astype(np.float64)
    return OccupancySamples(feats, absorbing, torch.as_tensor(w / w.sum()))


def rollout_samples(batch, spec: EnvSpec, use_absorbing: bool = True) -> OccupancySamples:
    r"""Policy occupancy samples from a :class:`~continuous.rollout.RolloutBatch`.

    Each real step has weight 1; each episode that terminated at step :math:`T` (1-based
    length) adds an absorbing sample of weight :math:`H - T`, :math:`H` = the time limit.
    Actions are clipped to the bounds as the environment received them.
    """
    from continuous.rollout import env_action

    obs = batch.obs.reshape(-1, spec.obs_dim)
    act = env_action(spec, batch.actions.reshape(obs.shape[0], *batch.actions.shape[2:]))
    feat = sa_features(obs, act, spec)
    w = np.ones(obs.shape[0])
    abs_w = np.zeros(0)
    if use_absorbing:
        term = batch.terminated.reshape(-1)
        abs_w = np.maximum(spec.max_episode_steps - (batch.episode_step.reshape(-1)[term] + 1), 0)
    return _with_absorbing(feat, w, abs_w.astype(np.float64))


def demo_samples(demos, spec: EnvSpec, use_absorbing: bool = True,
                 rows: np.ndarray | None = None, weights: np.ndarray | None = None
                 ) -> OccupancySamples:
    r"""Expert occupancy samples from :class:`~continuous.demos.Demonstrations` (same scheme).

    Without ``rows`` every pair has weight 1. With ``rows`` (m,) (kept pairs, e.g.
    :attr:`continuous.demos.DemoSubsample.rows`) and ``weights`` (m,) (the real steps each
    stands for, :math:`k_j`; default 1) the real samples are the kept pairs with those weights,
    and a terminated trajectory's absorbing sample keeps its weight :math:`H - T_j` of the full
    length :math:`T_j`, so real vs absorbing mass stays that of the full trajectories.
    """
    if rows is None:
        if weights is not None:
            raise ValueError("weights given without rows")
        feat = sa_features(demos.observations, demos.actions, spec)
        w = np.ones(feat.shape[0])
    else:
        rows = np.asarray(rows)
        if rows.ndim != 1 or not np.issubdtype(rows.dtype, np.integer) or rows.size == 0:
            raise ValueError(f"rows must be a non-empty (m,) integer array, got shape "
                             f"{rows.shape} dtype {rows.dtype}")
        feat = sa_features(demos.observations[rows], demos.actions[rows], spec)
        w = np.ones(rows.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
        if w.shape != rows.shape or not np.all(w > 0):
            raise ValueError(f"weights must be ({rows.shape[0]},) and positive, got shape "
                             f"{w.shape}")
    abs_w = np.zeros(0)
    if use_absorbing:
        abs_w = np.where(demos.terminated,
                         np.maximum(spec.max_episode_steps - demos.lengths, 0), 0)
    return _with_absorbing(feat, w, abs_w.astype(np.float64))


@dataclass(frozen=True)
class FeatureScaler:
    """Affine standardisation :math:`(x - \\mu_E) / \\sigma_E` by expert feature statistics
    (``identity()`` to use raw features). ``sigma`` is floored at ``1e-3``."""

    mean: torch.Tensor
    std: torch.Tensor

    @staticmethod
    def from_samples(samples: OccupancySamples) -> FeatureScaler:
        """Weighted mean and std of the real (non-absorbing) expert samples."""
        real = ~samples.absorbing
        x, w = samples.features[real].double(), samples.weights[real]
        w = w / w.sum()
        mu = (w[:, None] * x).sum(0)
        sd = torch.sqrt((w[:, None] * (x - mu) ** 2).sum(0)).clamp_min(1e-3)
        return FeatureScaler(mu.float(), sd.float())

    @staticmethod
    def identity(dim: int) -> FeatureScaler:
        """No standardisation."""
        return FeatureScaler(torch.zeros(dim), torch.ones(dim))

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std


def reward_inputs(features: torch.Tensor, absorbing: torch.Tensor, scaler: FeatureScaler
                  ) -> torch.Tensor:
    """Network input :math:`[\\tilde x (1 - \\text{abs}), \\text{abs}]`, (B, D + 1)."""
    z = scaler(features) * (~absorbing)[:, None].float()
    return torch.cat([z, absorbing[:, None].float()], 1)


def ground_cost(x: OccupancySamples, y: OccupancySamples, scaler: FeatureScaler,
                absorbing_cost: float) -> torch.Tensor:
    r"""(n, m) Euclidean cost :math:`\|\tilde x_i - \tilde y_j\|_2` between scaled features;
    ``absorbing_cost`` between a real and an absorbing sample; 0 between two absorbing ones."""
    c = torch.cdist(scaler(x.features).double(), scaler(y.features).double())
    xa, ya = x.absorbing[:, None], y.absorbing[None, :]
    c = torch.where(xa ^ ya, torch.full_like(c, float(absorbing_cost)), c)
    return torch.where(xa & ya, torch.zeros_like(c), c)


def expert_diameter(samples: OccupancySamples, scaler: FeatureScaler, max_points: int = 2000,
                    seed: int = 0) -> float:
    """Largest distance between two real expert samples (on at most ``max_points`` of them):
    the default ``absorbing_cost``."""
    real = samples.features[~samples.absorbing]
    if real.shape[0] > max_points:
        g = torch.Generator().manual_seed(seed)
        real = real[torch.randperm(real.shape[0], generator=g)[:max_points]]
    z = scaler(real).double()
    return float(torch.cdist(z, z).max())


def wail_dual_objective(reward_net: torch.nn.Module, source: OccupancySamples,
                        target: OccupancySamples, scaler: FeatureScaler, epsilon: float,
                        regularization: str = "l2", absorbing_cost: float = 1.0
                        ) -> torch.Tensor:
    r"""The regularised OT dual of Eq. (reg_ot) for the potential ``reward_net`` (a scalar
    to *maximise*), evaluated by :func:`wail_ref.regularized.ot_dual_objective` on the weighted
    samples ``source`` (policy) and ``target`` (expert)."""
    from wail_ref.regularized import ot_dual_objective

    r_s = reward_net(reward_inputs(source.features, source.absorbing, scaler)).double()
    r_t = reward_net(reward_inputs(target.features, target.absorbing, scaler)).double()
    cost = ground_cost(source, target, scaler, absorbing_cost)
    return ot_dual_objective(r_s, r_t, cost, epsilon, regularization=regularization,
                             source_weights=source.weights, target_weights=target.weights)


def gail_discriminator_loss(disc_net: torch.nn.Module, source: OccupancySamples,
                            target: OccupancySamples, scaler: FeatureScaler) -> torch.Tensor:
    r"""Weighted logistic loss of :math:`D=\sigma(f)`, 1 on the policy, 0 on the expert:

    .. math::
        \mathcal L = -\sum_i a_i \log D(x_i) - \sum_j b_j \log(1 - D(y_j))
    """
    f_s = disc_net(reward_inputs(source.features, source.absorbing, scaler)).double()
    f_t = disc_net(reward_inputs(target.features, target.absorbing, scaler)).double()
    return (source.weights * F.softplus(-f_s)).sum() + (target.weights * F.softplus(f_t)).sum()


def gail_reward(logits: torch.Tensor) -> torch.Tensor:
    r"""Policy reward :math:`-\log D = \operatorname{softplus}(-f)` (cost :math:`\log D`)."""
    return F.softplus(-logits)


def policy_rewards(reward_fn, batch, spec: EnvSpec, gamma: float, use_absorbing: bool = True
                   ) -> tuple[np.ndarray, np.ndarray]:
    r"""Learned per-step rewards and terminal values for a rollout.

    Parameters
    ----------
    reward_fn : maps (features (B, D), absorbing (B,) bool) to rewards (B,) (no grad needed).
    batch : :class:`~continuous.rollout.RolloutBatch`.

    Returns
    -------
    rewards : (T, N) :math:`\hat r(s_t, a_t)`.
    terminal_values : (T, N) value after a terminal step: :math:`\hat r(s_\text{abs})/(1-\gamma)`
        with absorbing states, else 0.
    """
    from continuous.rollout import env_action

    t_, n_ = batch.rewards.shape
    obs = batch.obs.reshape(t_ * n_, spec.obs_dim)
    act = env_action(spec, batch.actions.reshape(t_ * n_, *batch.actions.shape[2:]))
    feat = sa_features(obs, act, spec)
    with torch.no_grad():
        r = np.asarray(reward_fn(feat, torch.zeros(t_ * n_, dtype=torch.bool)), dtype=np.float64)
        if use_absorbing:
            r_abs = float(np.asarray(reward_fn(torch.zeros(1, feat.shape[1]),
                                               torch.ones(1, dtype=torch.bool)))[0])
            tv = r_abs / (1.0 - gamma)
        else:
            tv = 0.0
    return r.reshape(t_, n_), np.full((t_, n_), tv)
