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

Also here: the scripted expert controllers (:data:`SCRIPTED`) and
:func:`load_expert_policy`, the reader of every ``expert_policy.pt``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical, Independent, Normal

from continuous._io import read_torch
from continuous.envs import env_spec


def mlp(in_dim: int, out_dim: int, hidden: tuple[int, ...] = (100, 100),
        activation: type[nn.Module] = nn.Tanh) -> nn.Sequential:
    """MLP ``in_dim -> hidden... -> out_dim`` with ``activation`` after each hidden layer
    (default tanh; paper Sec. 5: two layers of 100 units)."""
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        layers += [nn.Linear(d, h), activation()]
        d = h
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


#: Initialisations of the policy and value nets (``TrainConfig.policy_init``).
INITS = ("torch", "orthogonal")


def orthogonal_init_(net: nn.Sequential, output_gain: float) -> nn.Sequential:
    r"""stable-baselines3's initialisation of an :func:`mlp`, in place: orthogonal weights
    (Saxe et al. 2014) of gain :math:`\sqrt 2` on the hidden layers and ``output_gain`` on the
    last (sb3: 0.01 for a policy's action mean, 1 for a value), biases 0. Returns ``net``."""
    linears = [m for m in net if isinstance(m, nn.Linear)]
    with torch.no_grad():
        for i, layer in enumerate(linears):
            nn.init.orthogonal_(layer.weight, gain=output_gain if i == len(linears) - 1
                                else float(np.sqrt(2.0)))
            layer.bias.zero_()
    return net


def _init_policy_head(net: nn.Sequential, init: str) -> nn.Sequential:
    """A policy's :func:`mlp` with a small last layer, so that the initial actions (means or
    logits) are near 0 (Andrychowicz et al. 2021, "What matters"): "torch" scales PyTorch's
    default last layer by 0.01 and zeroes its bias, "orthogonal" is :func:`orthogonal_init_`
    with output gain 0.01."""
    if init == "orthogonal":
        return orthogonal_init_(net, output_gain=0.01)
    with torch.no_grad():
        net[-1].weight.mul_(0.01)
        net[-1].bias.zero_()
    return net


def hidden_of(state: dict, prefix: str) -> tuple[int, ...]:
    """The hidden widths of an :func:`mlp` saved in a state dict under ``prefix`` (e.g.
    ``"mean_net."``): the output sizes of its linear layers but the last."""
    sizes = [(int(k[len(prefix):].split(".")[0]), v.shape[0]) for k, v in state.items()
             if k.startswith(prefix) and k.endswith(".weight")]
    return tuple(n for _, n in sorted(sizes)[:-1])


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
                 obs_clip: float | None = 10.0, init: str = "torch"):
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.normalizer = ObsNormalizer(obs_dim, obs_clip)
        self.mean_net = _init_policy_head(mlp(obs_dim, act_dim, hidden), init)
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

    def sample(self, obs: torch.Tensor, generator: torch.Generator | None = None
               ) -> torch.Tensor:
        r""":math:`a = \mu(\bar s) + \sigma \odot \xi`, :math:`\xi \sim \mathcal N(0, I)`
        (``generator``, default the torch global RNG; the fast path of ``dist(obs).sample()``)."""
        mu = self.mean_net(self.normalizer(obs))
        if generator is None:
            return mu + self.log_std.exp() * torch.randn_like(mu)
        return mu + self.log_std.exp() * torch.randn(mu.shape, generator=generator)


class CategoricalPolicy(nn.Module):
    r"""Softmax policy :math:`\pi_\theta(a\mid s)=\mathrm{softmax}(f_\theta(\bar s))_a`."""

    discrete = True

    def __init__(self, obs_dim: int, n_actions: int, hidden=(100, 100),
                 obs_clip: float | None = 10.0, init: str = "torch"):
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, n_actions
        self.normalizer = ObsNormalizer(obs_dim, obs_clip)
        self.logits_net = _init_policy_head(mlp(obs_dim, n_actions, hidden), init)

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
                obs_clip: float | None = 10.0, init: str = "torch") -> nn.Module:
    """Gaussian policy for Box actions, categorical for Discrete (``spec``: ``EnvSpec``);
    ``obs_clip``: see :class:`ObsNormalizer`; ``init``: one of :data:`INITS` ("torch":
    PyTorch's default with the last layer scaled by 0.01; "orthogonal": :func:`orthogonal_init_`
    with output gain 0.01)."""
    if init not in INITS:
        raise ValueError(f"init must be one of {', '.join(INITS)}; got {init!r}")
    if spec.discrete:
        return CategoricalPolicy(spec.obs_dim, spec.act_dim, hidden, obs_clip, init)
    return GaussianPolicy(spec.obs_dim, spec.act_dim, hidden, log_std_init, obs_clip, init)


#: Clamp of the squashed Gaussian's log standard deviation (stable-baselines3's
#: ``LOG_STD_MIN`` / ``LOG_STD_MAX``, from Haarnoja et al.'s original SAC code).
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


class SquashedGaussianPolicy(nn.Module):
    r"""The SAC actor (Haarnoja et al. 2018, Eq. (21) and App. C): a tanh-squashed Gaussian
    rescaled to the Box bounds,

    .. math::
        u = \mu_\theta(s) + \sigma_\theta(s) \odot \xi, \quad \xi \sim \mathcal N(0, I),
        \qquad a = \ell + \tfrac12 (\tanh u + 1) \odot (h - \ell),

    where :math:`\log\sigma_\theta(s)` is clamped to ``[LOG_STD_MIN, LOG_STD_MAX]`` and
    :math:`[\ell, h]` are the action bounds. The deterministic action (:meth:`mode`) is
    :math:`\ell + \frac12(\tanh\mu_\theta(s) + 1)(h - \ell)`, what stable-baselines3's
    ``predict(obs, deterministic=True)`` returns.

    The parameter names are those of stable-baselines3's ``sac.policies.Actor``
    (``latent_pi``: ReLU MLP on the *raw* observation, ``mu``, ``log_std``), so that its
    ``state_dict`` loads here as it is (:meth:`from_sb3_actor`); loading needs torch only.

    ==========  ==============  ============================================
    Symbol      Shape           Description
    ==========  ==============  ============================================
    ``obs``     (B, obs_dim)    raw observations (no normalisation)
    ``mode``    (B, act_dim)    deterministic action, inside the bounds
    ``sample``  (B, act_dim)    action drawn from the squashed Gaussian
    ==========  ==============  ============================================
    """

    discrete = False

    def __init__(self, obs_dim: int, act_dim: int, action_low: Sequence[float],
                 action_high: Sequence[float], hidden: tuple[int, ...] = (256, 256)):
        super().__init__()
        self.obs_dim, self.act_dim, self.hidden = obs_dim, act_dim, tuple(hidden)
        low = torch.as_tensor(np.asarray(action_low, dtype=np.float32))
        high = torch.as_tensor(np.asarray(action_high, dtype=np.float32))
        if low.shape != (act_dim,) or high.shape != (act_dim,) or not bool((low < high).all()):
            raise ValueError(f"action bounds must be ({act_dim},) with low < high, got "
                             f"{tuple(low.shape)} and {tuple(high.shape)}")
        if not (torch.isfinite(low).all() and torch.isfinite(high).all()):
            raise ValueError("action bounds must be finite for a squashed Gaussian")
        self.register_buffer("action_low", low)
        self.register_buffer("action_high", high)
        body = mlp(obs_dim, 1, hidden, nn.ReLU)
        self.latent_pi = nn.Sequential(*list(body)[:-1])
        last = hidden[-1] if hidden else obs_dim
        self.mu = nn.Linear(last, act_dim)
        self.log_std = nn.Linear(last, act_dim)

    def _rescale(self, squashed: torch.Tensor) -> torch.Tensor:
        r""":math:`\ell + \frac12 (y + 1)(h - \ell)` for :math:`y \in [-1, 1]`."""
        return self.action_low + 0.5 * (squashed + 1.0) * (self.action_high - self.action_low)

    def mean_and_log_std(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        r""":math:`\mu_\theta(s)` and the clamped :math:`\log\sigma_\theta(s)`, each (B, act_dim)."""
        z = self.latent_pi(obs)
        return self.mu(z), self.log_std(z).clamp(LOG_STD_MIN, LOG_STD_MAX)

    def mode(self, obs: torch.Tensor) -> torch.Tensor:
        """Deterministic action: the squashed, rescaled mean."""
        return self._rescale(torch.tanh(self.mu(self.latent_pi(obs))))

    def sample(self, obs: torch.Tensor, generator: torch.Generator | None = None
               ) -> torch.Tensor:
        """An action drawn from the squashed Gaussian (``generator``, default the torch
        global RNG)."""
        mu, log_std = self.mean_and_log_std(obs)
        xi = torch.randn(mu.shape, generator=generator)
        return self._rescale(torch.tanh(mu + log_std.exp() * xi))

    @classmethod
    def from_sb3_actor(cls, actor, action_low: Sequence[float], action_high: Sequence[float]
                       ) -> SquashedGaussianPolicy:
        """A copy of a stable-baselines3 SAC ``Actor`` (no gSDE, flat observations)."""
        if getattr(actor, "use_sde", False):
            raise ValueError("the SAC actor uses gSDE: only the plain squashed Gaussian is "
                             "supported")
        lin = [m for m in actor.latent_pi if isinstance(m, nn.Linear)]
        obs_dim = lin[0].in_features if lin else actor.mu.in_features
        pol = cls(obs_dim, actor.mu.out_features, action_low, action_high,
                  tuple(m.out_features for m in lin))
        sd = {k: v for k, v in actor.state_dict().items()
              if k.startswith(("latent_pi.", "mu.", "log_std."))}
        pol.load_state_dict(sd | {"action_low": pol.action_low,
                                  "action_high": pol.action_high})
        return pol


class ScriptedMountainCar(nn.Module):
    """Energy pumping for MountainCar: push in the direction of the velocity (action 2 if
    velocity >= 0, else 0). A *scripted* expert (``stats.json`` says so): TRPO was not run on
    this sparse-reward task, where a uniform random policy never reached the goal in 50
    evaluation episodes, so on-policy TRPO would get no learning signal without extra
    exploration. Note gymnasium's v0 has a 200-step limit (the paper used 500)."""

    discrete = True

    def mode(self, obs: torch.Tensor) -> torch.Tensor:
        """Action indices (B,)."""
        return torch.where(obs[:, 1] >= 0, 2, 0)


#: The scripted experts by task (``expert_policy.pt`` files with ``scripted`` name one).
SCRIPTED = {"MountainCar-v0": ScriptedMountainCar}


def load_expert_policy(ck: dict | str, spec=None) -> nn.Module:
    """The policy of an ``expert_policy.pt`` (a path or the loaded dict), ready for
    ``mode`` / ``sample``; with ``spec`` (an ``EnvSpec``), ``ValueError`` unless it was made
    for that task.

    Formats, by the file's ``kind``: absent (the TRPO experts of :mod:`continuous.experts.trpo` and
    finite-garnet's exact expert): :func:`make_policy` with ``hidden``, observation
    normalisation in the ``state_dict``; ``"sac"`` (:mod:`continuous.experts.sac`):
    :class:`SquashedGaussianPolicy` with ``obs_dim``, ``hidden`` and the action bounds. A file with
    ``scripted`` gives the named controller of :data:`SCRIPTED`. Needs torch only
    (never stable-baselines3)."""
    if not isinstance(ck, dict):
        path, ck = ck, read_torch(ck, "expert policy")  # names the file: empty, truncated
        if not isinstance(ck, dict):
            raise ValueError(f"expert policy: {path} holds a {type(ck).__name__}, not an "
                             "expert_policy.pt dict")
    if spec is not None and ck.get("env_id") != spec.env_id:
        raise ValueError(f"the expert policy is for {ck.get('env_id')!r}, not {spec.env_id!r}")
    if "scripted" in ck:
        return SCRIPTED[ck["env_id"]]()
    kind = ck.get("kind")
    if kind == "sac":
        pol = SquashedGaussianPolicy(ck["obs_dim"], len(ck["action_low"]), ck["action_low"],
                                     ck["action_high"], tuple(ck["hidden"]))
    elif kind is None:
        if spec is None:
            spec = env_spec(ck["env_id"])
        pol = make_policy(spec, hidden=tuple(ck["hidden"]))
    else:
        raise ValueError(f"unknown expert policy kind {kind!r} (known: 'sac', or none for "
                         "TRPO experts)")
    pol.load_state_dict(ck["state_dict"])
    pol.eval()
    return pol


class ValueNet(nn.Module):
    """State value :math:`V_\\phi(\\bar s)` of *normalised* observations, shape (B,)."""

    def __init__(self, obs_dim: int, hidden=(100, 100), init: str = "torch"):
        super().__init__()
        if init not in INITS:
            raise ValueError(f"init must be one of {', '.join(INITS)}; got {init!r}")
        self.net = mlp(obs_dim, 1, hidden)
        if init == "orthogonal":
            orthogonal_init_(self.net, output_gain=1.0)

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
