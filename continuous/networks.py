"""Policy, value, reward and discriminator networks (paper Sec. 5: 2x100 tanh MLPs).

=================  ==============================  ==============================================
Symbol             Shape                           Description
=================  ==============================  ==============================================
``obs``            (B, obs_dim)                    raw observations (normalised inside the policy)
``act``            (B, act_dim) float / (B,) int   Box actions / Discrete action indices
``pi.dist(obs)``   Normal / Categorical, batch B   :math:`\\pi_\\theta(\\cdot\\mid s)`
``pi.log_prob``    (B,)                            :math:`\\log\\pi_\\theta(a\\mid s)`
``V(obs_n)``       (B,)                            value of *normalised* observations
``r_w(x)``         (B,)                            Kantorovich potential / reward on features x
``D(x)``           (B,)                            discriminator logit; :math:`D=\\sigma(\\text{logit})`
=================  ==============================  ==============================================

The Gaussian policy has a state-independent log standard deviation (one parameter per action
dimension), as in Schulman et al. (2015); sampled actions are clipped to the Box bounds only
when sent to the environment, the stored (unclipped) action is the one whose log-probability
the policy gradient uses.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical, Independent, Normal


def mlp(in_dim: int, out_dim: int, hidden: tuple[int, ...] = (100, 100)) -> nn.Sequential:
    """Tanh MLP ``in_dim -> hidden... -> out_dim`` (paper Sec. 5: two layers of 100 units)."""
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        layers += [nn.Linear(d, h), nn.Tanh()]
        d = h
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


class ObsNormalizer(nn.Module):
    r"""Fixed affine normalisation :math:`\bar s = (s-\mu)/\sigma`, :math:`\sigma =
    \sqrt{\sigma^2_\text{run}+10^{-8}}`, optionally clipped to :math:`\pm` ``clip``.

    The statistics are buffers (saved in ``state_dict``), set from a
    :class:`continuous.envs.RunningMeanStd` with :meth:`set_stats`; they are not trained.
    ``clip=None`` disables clipping, which makes :meth:`set_stats` with ``preserve`` exactly
    function-preserving (see there). Experts are trained with ``clip=10``; imitation learners
    use ``clip=None`` (``docs/algorithms/trpo.md``, "Observation normalisation").
    """

    def __init__(self, dim: int, clip: float | None = 10.0):
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("var", torch.ones(dim))
        self.register_buffer("count", torch.zeros(()))
        self.clip = clip

    def set_stats(self, mean: np.ndarray, var: np.ndarray, count: float,
                  preserve: Sequence[nn.Linear] = ()) -> None:
        r"""Copy running statistics into the buffers.

        ``preserve`` lists the linear layers that read this normaliser's output (the first
        layer of the policy and of the value net). They are re-parameterised so that their
        outputs, hence the networks' functions of the *raw* observation, are unchanged:

        .. math::
            W' = W\,\mathrm{diag}(\sigma_1/\sigma_0), \qquad
            b' = b + W\,(\mu_1 - \mu_0)/\sigma_0

        since :math:`W (s-\mu_0)/\sigma_0 + b = W' (s-\mu_1)/\sigma_1 + b'`. This holds
        for every :math:`s` when ``clip`` is None (raises otherwise), so a statistics update
        cannot move the policy outside TRPO's trust region: it changes only the coordinates
        in which the next steps are taken.
        """
        m1 = torch.as_tensor(np.asarray(mean, dtype=np.float64))
        v1 = torch.as_tensor(np.asarray(var, dtype=np.float64))
        if m1.shape != self.mean.shape or v1.shape != self.var.shape:
            raise ValueError(f"mean and var must have shape {tuple(self.mean.shape)}, got "
                             f"{tuple(m1.shape)} and {tuple(v1.shape)}")
        if not (torch.isfinite(m1).all() and torch.isfinite(v1).all() and (v1 >= 0).all()):
            raise ValueError("mean and var must be finite, var nonnegative")
        if preserve:
            if self.clip is not None:
                raise ValueError("preserve needs clip=None: clipping is not function-preserving")
            m0, s0 = self.mean.double(), torch.sqrt(self.var.double() + 1e-8)
            s1 = torch.sqrt(v1 + 1e-8)
            with torch.no_grad():
                for layer in preserve:
                    w = layer.weight.double()
                    layer.bias.copy_((layer.bias.double() + w @ ((m1 - m0) / s0)).float())
                    layer.weight.copy_((w * (s1 / s0)[None, :]).float())
        self.mean.copy_(m1.float())
        self.var.copy_(v1.float())
        self.count.fill_(float(count))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        z = (obs - self.mean) / torch.sqrt(self.var + 1e-8)
        return z if self.clip is None else z.clamp(-self.clip, self.clip)


def input_layer(net: nn.Module) -> nn.Linear:
    """The first linear layer of a policy, value or scalar net (the one reading its input)."""
    for m in net.modules():
        if isinstance(m, nn.Linear):
            return m
    raise ValueError(f"{type(net).__name__} has no linear layer")


class GaussianPolicy(nn.Module):
    r"""Diagonal Gaussian :math:`\pi_\theta(a\mid s)=\mathcal N(\mu_\theta(\bar s),
    \mathrm{diag}(e^{2\log\sigma}))` with state-independent :math:`\log\sigma`.

    :math:`\bar s` is the normalised observation (:class:`ObsNormalizer`).
    """

    discrete = False

    def __init__(self, obs_dim: int, act_dim: int, hidden=(100, 100), log_std_init: float = 0.0,
                 obs_clip: float | None = 10.0):
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.normalizer = ObsNormalizer(obs_dim, obs_clip)
        self.mean_net = mlp(obs_dim, act_dim, hidden)
        # small last layer: initial actions near 0 (Andrychowicz et al. 2021, "What matters")
        with torch.no_grad():
            self.mean_net[-1].weight.mul_(0.01)
            self.mean_net[-1].bias.zero_()
        self.log_std = nn.Parameter(torch.full((act_dim,), float(log_std_init)))

    def dist(self, obs: torch.Tensor) -> Independent:
        """Action distribution for raw observations ``obs`` (B, obs_dim)."""
        mu = self.mean_net(self.normalizer(obs))
        return Independent(Normal(mu, self.log_std.exp().expand_as(mu)), 1)

    def log_prob(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """:math:`\\log\\pi(a\\mid s)`, shape (B,)."""
        return self.dist(obs).log_prob(act)

    def mode(self, obs: torch.Tensor) -> torch.Tensor:
        """Deterministic action: the mean."""
        return self.mean_net(self.normalizer(obs))

    def sample(self, obs: torch.Tensor) -> torch.Tensor:
        r""":math:`a = \mu(\bar s) + \sigma \odot \xi`, :math:`\xi \sim \mathcal N(0, I)`
        (torch global RNG; the fast path of ``dist(obs).sample()``)."""
        mu = self.mean_net(self.normalizer(obs))
        return mu + self.log_std.exp() * torch.randn_like(mu)


class CategoricalPolicy(nn.Module):
    r"""Softmax policy :math:`\pi_\theta(a\mid s)=\mathrm{softmax}(f_\theta(\bar s))_a`."""

    discrete = True

    def __init__(self, obs_dim: int, n_actions: int, hidden=(100, 100),
                 obs_clip: float | None = 10.0):
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, n_actions
        self.normalizer = ObsNormalizer(obs_dim, obs_clip)
        self.logits_net = mlp(obs_dim, n_actions, hidden)
        with torch.no_grad():
            self.logits_net[-1].weight.mul_(0.01)
            self.logits_net[-1].bias.zero_()

    def dist(self, obs: torch.Tensor) -> Categorical:
        """Action distribution for raw observations ``obs`` (B, obs_dim)."""
        return Categorical(logits=self.logits_net(self.normalizer(obs)))

    def log_prob(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """:math:`\\log\\pi(a\\mid s)`, shape (B,); ``act`` holds integer indices."""
        return self.dist(obs).log_prob(act.long())

    def mode(self, obs: torch.Tensor) -> torch.Tensor:
        """Deterministic action: the arg-max."""
        return self.logits_net(self.normalizer(obs)).argmax(-1)

    def sample(self, obs: torch.Tensor) -> torch.Tensor:
        """Action indices drawn from the softmax (torch global RNG)."""
        return self.dist(obs).sample()


def make_policy(spec, hidden=(100, 100), log_std_init: float = 0.0,
                obs_clip: float | None = 10.0) -> nn.Module:
    """Gaussian policy for Box actions, categorical for Discrete (``spec``: ``EnvSpec``);
    ``obs_clip``: see :class:`ObsNormalizer`."""
    if spec.discrete:
        return CategoricalPolicy(spec.obs_dim, spec.act_dim, hidden, obs_clip)
    return GaussianPolicy(spec.obs_dim, spec.act_dim, hidden, log_std_init, obs_clip)


class ValueNet(nn.Module):
    """State value :math:`V_\\phi(\\bar s)` of *normalised* observations, shape (B,)."""

    def __init__(self, obs_dim: int, hidden=(100, 100)):
        super().__init__()
        self.net = mlp(obs_dim, 1, hidden)

    def forward(self, obs_normalized: torch.Tensor) -> torch.Tensor:
        return self.net(obs_normalized).squeeze(-1)


class ScalarNet(nn.Module):
    """A 2x100 tanh MLP from feature vectors (B, in_dim) to scalars (B,).

    Used both as the WAIL reward / Kantorovich potential :math:`r_w(x)` and as the GAIL
    discriminator logit (:mod:`continuous.rewards` builds the features ``x``).
    """

    def __init__(self, in_dim: int, hidden=(100, 100)):
        super().__init__()
        self.in_dim = in_dim
        self.net = mlp(in_dim, 1, hidden)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)
