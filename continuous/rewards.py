r"""Learned rewards: the WAIL Kantorovich potential, the GAIL discriminator, absorbing states.

WAIL (Algorithm 1, reward step) ascends the regularised OT dual of Eq. (reg_ot),

.. math::
    \max_w\; \sum_j b_j\, r_w(y_j) - \sum_i a_i\, r_w(x_i)
        + \sum_{i,j} a_i b_j\, \Omega_{d,\varepsilon}\big(r_w(y_j) - r_w(x_i) - d(x_i, y_j)\big)

with source :math:`x_i` = policy state-actions (weights :math:`a`), target :math:`y_j` =
expert state-actions (weights :math:`b`), Euclidean ground cost :math:`d` on concatenated
:math:`[s, a]` features scaled by :class:`FeatureScaler` (truncated at twice the absorbing
cost, :func:`ground_cost`), and :math:`\Omega` from :mod:`wail_ref.regularized` (L2 by default,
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
  ``absorbing_cost`` :math:`c` (default: the diameter of the expert's scaled features), 0
  between two absorbing ones, and the real–real cost is truncated at :math:`2c` so that the
  cost stays a metric;
* in the policy step the value after a terminal transition is that of staying absorbed,
  :math:`r(s_\text{abs})/(1-\gamma)` (:func:`policy_rewards`), instead of 0.

With this, :math:`r \to r + c` adds :math:`c` to *every* step of every (infinite) trajectory:
the dual objective is unchanged (weights sum to one on both sides) and, with the value function
shifted by :math:`c/(1-\gamma)`, every GAE advantage is unchanged, so the policy gradient is
too (``tests/test_rewards.py`` checks both, and that the zero-terminal-value convention fails).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F

from continuous._io import read_json, read_torch
from continuous.envs import EnvSpec, env_spec
from continuous.networks import ScalarNet
from continuous.obs_groups import OBS_GROUPS, obs_group_columns, parse_obs_groups
from continuous.rl.rollout import env_action
from wail_ref.regularized import ot_dual_objective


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
    r"""Policy occupancy samples from a :class:`~continuous.rl.rollout.RolloutBatch`.

    Each real step has weight 1; each episode that terminated at step :math:`T` (1-based
    length) adds an absorbing sample of weight :math:`H - T`, :math:`H` = the time limit.
    Actions are clipped to the bounds as the environment received them.
    """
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
    r"""Expert occupancy samples from :class:`~continuous.demos.dataset.Demonstrations` (same scheme).

    Without ``rows`` every pair has weight 1. With ``rows`` (m,) (kept pairs, e.g.
    :attr:`continuous.demos.dataset.DemoSubsample.rows`) and ``weights`` (m,) (the real steps each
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
    r"""Per-feature affine map :math:`\tilde x = (x - \mu_E) / \sigma` before the ground
    cost and the reward net (``identity()`` to use raw features).

    :math:`\mu_E` is the expert's mean; the scale of feature :math:`k` is

    .. math::
        \sigma_k = \max(\sigma_{E,k},\ \sigma_{R,k}) \quad (\text{or } 1 \text{ if both }
        < 10^{-6})

    with :math:`\sigma_E` the expert's std and :math:`\sigma_R` the std under uniformly random
    actions (:func:`random_reference_features`). Standardising by the expert alone (the old
    rule, with a :math:`10^{-3}` floor) turns a feature that is constant in the demonstrations
    (Reacher's target with one demo; MountainCar's never-taken action) into a coordinate of
    size :math:`10^3`, so one feature decides every distance. With the max, a feature is never
    magnified beyond its natural spread in the environment, and features the expert varies
    keep the expert's scale. The map is fixed for the whole run, so the ground cost, and hence
    the objective, does not drift during training.

    With ``columns`` (:meth:`with_columns`) the map keeps only those feature columns,
    :math:`\tilde x = (x_C - \mu_{E,C}) / \sigma_C`: the coordinates the ground cost and the
    reward net see (``TrainConfig.cost_obs_groups``, :func:`cost_feature_columns`). ``mean``
    and ``std`` stay those of all :math:`D` features (the selection does not change a kept
    feature's scale).
    """

    mean: torch.Tensor
    std: torch.Tensor
    absorbing_flag: float = 1.0
    """Value of the absorbing indicator in the reward net's input (:func:`reward_inputs`): 1
    (DAC's indicator, the default) or the absorbing cost :math:`c` (``TrainConfig.
    absorbing_input = "cost"``: the absorbing input then lies at distance :math:`c` from the
    expert's centroid, as in the ground cost)."""
    columns: torch.Tensor | None = None
    """(k,) int64 sorted feature indices the map keeps (``None``: all :math:`D`)."""

    @property
    def feature_dim(self) -> int:
        """Length of a scaled feature vector: ``len(columns)``, or :math:`D` without columns
        (the reward net's input is one longer, :func:`reward_inputs`)."""
        return int(self.mean.shape[0] if self.columns is None else self.columns.shape[0])

    def with_columns(self, columns) -> FeatureScaler:
        """This scaler keeping only the feature ``columns`` (a non-empty, strictly increasing
        sequence of indices in ``0 .. D-1``); ``None`` keeps all."""
        if columns is None:
            return dataclasses.replace(self, columns=None)
        c = torch.as_tensor(np.asarray(columns), dtype=torch.long)
        d = int(self.mean.shape[0])
        if c.ndim != 1 or c.numel() == 0 or bool((c < 0).any()) or bool((c >= d).any()) or (
                c.numel() > 1 and not bool((c[1:] > c[:-1]).all())):
            raise ValueError(f"columns must be a non-empty increasing (k,) index array in "
                             f"0 .. {d - 1}, got {c.tolist()}")
        return dataclasses.replace(self, columns=c)

    def state_dict(self) -> dict:
        """What ``final_model.pt`` stores (``"scaler"``); :meth:`from_state` reads it back.
        ``"columns"`` is stored only when set."""
        out = {"mean": self.mean, "std": self.std, "absorbing_flag": self.absorbing_flag}
        if self.columns is not None:
            out["columns"] = self.columns
        return out

    @staticmethod
    def from_state(state: dict) -> FeatureScaler:
        """The scaler of :meth:`state_dict` (files written before ``absorbing_flag`` existed
        used the indicator 1; files without ``columns`` saw every feature)."""
        sc = FeatureScaler(torch.as_tensor(state["mean"]), torch.as_tensor(state["std"]),
                           float(state.get("absorbing_flag", 1.0)))
        return sc.with_columns(state.get("columns"))

    @staticmethod
    def from_samples(samples: OccupancySamples, reference: torch.Tensor | None = None
                     ) -> FeatureScaler:
        """Weighted mean and std of the real (non-absorbing) expert samples; ``reference``
        (R, D): features whose per-feature std floors the expert's (see class docstring)."""
        real = ~samples.absorbing
        x, w = samples.features[real].double(), samples.weights[real]
        w = w / w.sum()
        mu = (w[:, None] * x).sum(0)
        sd = torch.sqrt((w[:, None] * (x - mu) ** 2).sum(0))
        if reference is not None:
            ref = torch.as_tensor(reference).double()
            if ref.ndim != 2 or ref.shape[1] != x.shape[1] or ref.shape[0] < 2:
                raise ValueError(f"reference must be (R >= 2, {x.shape[1]}), got "
                                 f"{tuple(ref.shape)}")
            sd = torch.maximum(sd, ref.std(0, correction=0))
        sd = torch.where(sd < 1e-6, torch.ones_like(sd), sd)
        return FeatureScaler(mu.float(), sd.float())

    @staticmethod
    def identity(dim: int) -> FeatureScaler:
        """No standardisation."""
        return FeatureScaler(torch.zeros(dim), torch.ones(dim))

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        if self.columns is None:
            return (x - self.mean) / self.std
        c = self.columns
        return (x[..., c] - self.mean[c]) / self.std[c]


def cost_feature_columns(spec: EnvSpec, cost_obs_groups: str = "") -> np.ndarray | None:
    """Indices into :math:`[s, a]` (:func:`sa_features`) of the features the ground cost and
    the reward net see: ``None`` for ``cost_obs_groups`` ``""`` (all), else the columns of the
    named observation groups (:data:`continuous.obs_groups.OBS_GROUPS`, in observation order)
    followed by every action column ``obs_dim .. obs_dim + act_dim - 1``. ``ValueError``
    (:func:`continuous.obs_groups.parse_obs_groups`) for a bad selection."""
    names = parse_obs_groups(spec.env_id, cost_obs_groups)
    if not names:
        return None
    obs = obs_group_columns(spec.env_id, names)
    return np.concatenate([obs, spec.obs_dim + np.arange(spec.act_dim, dtype=np.int64)])


def cost_feature_groups(spec: EnvSpec, cost_obs_groups: str = "") -> tuple[tuple[str, int], ...]:
    """(name, length) blocks of the scaled features, in the order the scaler returns them: the
    kept observation groups (all of the task's groups for ``""``; one ``"observation"`` block
    for a task without groups), then ``"actions"`` (``act_dim``; one-hot width if Discrete)."""
    names = parse_obs_groups(spec.env_id, cost_obs_groups)
    if spec.env_id in OBS_GROUPS:
        obs = tuple((n, k) for n, k in OBS_GROUPS[spec.env_id] if not names or n in names)
    else:
        obs = (("observation", spec.obs_dim),)
    return (*obs, ("actions", spec.act_dim))


def cost_shares(x: OccupancySamples, y: OccupancySamples, scaler: FeatureScaler,
                groups) -> dict[str, float | None]:
    r"""Each feature group's share of the squared scaled distance between the real samples of
    ``x`` (n) and ``y`` (m), over all n x m pairs:

    .. math::
        S_k = \sum_{i,j} (\tilde x_{ik} - \tilde y_{jk})^2
            = m \sum_i (\tilde x_{ik} - \bar x_k)^2 + n \sum_j (\tilde y_{jk} - \bar y_k)^2
              + n m (\bar x_k - \bar y_k)^2, \qquad
        \text{share}_g = \sum_{k \in g} S_k \Big/ \sum_k S_k

    (the untruncated ground cost's square, absorbing samples left out). ``groups``: (name,
    length) blocks covering ``scaler.feature_dim`` (:func:`cost_feature_groups`). Returns
    ``{"cost_share/{name}": share}``; the shares sum to 1, and are ``None`` when either side
    has no real sample or every distance is 0. Uses no random numbers.
    """
    groups = tuple(groups)
    if sum(k for _, k in groups) != scaler.feature_dim:
        raise ValueError(f"groups cover {sum(k for _, k in groups)} features, the scaler "
                         f"gives {scaler.feature_dim}")
    keys = [f"cost_share/{n}" for n, _ in groups]
    zx = scaler(x.features[~x.absorbing].double())
    zy = scaler(y.features[~y.absorbing].double())
    n, m = zx.shape[0], zy.shape[0]
    if n == 0 or m == 0:
        return dict.fromkeys(keys)
    mx, my = zx.mean(0), zy.mean(0)
    s = m * ((zx - mx) ** 2).sum(0) + n * ((zy - my) ** 2).sum(0) + n * m * (mx - my) ** 2
    total = float(s.sum())
    if not total > 0:
        return dict.fromkeys(keys)
    out, start = {}, 0
    for key, (_, k) in zip(keys, groups, strict=True):
        out[key] = float(s[start:start + k].sum()) / total
        start += k
    return out


def random_reference_features(spec: EnvSpec, n_steps: int = 2000, seed: int = 0
                              ) -> torch.Tensor:
    r"""(n_steps, D) :math:`[s, a]` features of uniformly random actions in the task (episodes
    restarted as they end), the environment's natural spread used by :class:`FeatureScaler`.

    One environment seeded with ``seed`` (actions from its action space seeded with ``seed``);
    these steps are preprocessing, not training steps.
    """
    env = gym.make(spec.env_id)
    try:
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        os_, as_ = [], []
        for _ in range(int(n_steps)):
            a = env.action_space.sample()
            os_.append(np.asarray(obs, dtype=np.float64))
            as_.append(a)
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                obs, _ = env.reset()
    finally:
        env.close()
    acts = np.asarray(as_)
    return sa_features(np.asarray(os_), env_action(spec, acts), spec)


def reward_inputs(features: torch.Tensor, absorbing: torch.Tensor, scaler: FeatureScaler
                  ) -> torch.Tensor:
    r"""Network input :math:`[\tilde x\,(1 - \text{abs}),\ \phi\,\text{abs}]`, (B, D + 1),
    :math:`\phi` = ``scaler.absorbing_flag`` (1 by default).

    With :math:`\phi = 1` the absorbing input :math:`[0, 1]` sits next to the expert's
    centroid :math:`\tilde x = 0` (distance 1, against the ground cost's :math:`c`), so a
    smooth network starts out ranking it with the expert; :math:`\phi = c` puts it at the
    ground cost's distance (docs/results/survival_trap.md)."""
    z = scaler(features) * (~absorbing)[:, None].float()
    return torch.cat([z, absorbing[:, None].float() * float(scaler.absorbing_flag)], 1)


#: ``ground_cost``'s routes -> torch.cdist's compute modes (``continuous.config.COST_ROUTES``).
_CDIST_MODES = {"direct": "donot_use_mm_for_euclid_dist", "matmul": "use_mm_for_euclid_dist"}


def ground_cost(x: OccupancySamples, y: OccupancySamples, scaler: FeatureScaler,
                absorbing_cost: float, truncate: bool = False, route: str = "direct"
                ) -> torch.Tensor:
    r"""(n, m) ground cost between scaled state-action samples, absorbing state included:

    .. math::
        d(x, y) = \min\big(\|\tilde x - \tilde y\|_2,\ 2c\big), \qquad
        d(x, s_\text{abs}) = c, \qquad d(s_\text{abs}, s_\text{abs}) = 0

    with :math:`c` = ``absorbing_cost``. The truncation at :math:`2c` is what keeps :math:`d`
    a metric on real state-actions plus the absorbing point: without it, two real points
    farther apart than :math:`2c` violate :math:`d(x,y) \le d(x,s_\text{abs}) +
    d(s_\text{abs},y)`, and Prop. 3.1's single-potential dual needs the triangle inequality
    (``docs/propositions.md``). A truncated metric is a metric; only pairs more than two
    absorbing costs apart are affected (logged as ``wail/cost_truncated_frac``). Training with
    absorbing states passes ``truncate=True``; ``truncate=False`` (the default, and runs
    without absorbing states) gives the plain Euclidean cost between real samples.

    ``route`` computes :math:`\|\tilde x - \tilde y\|_2`: ``"direct"`` from the differences
    (exact zeros on the diagonal and exact symmetry, so ``check_metric``'s audit holds to
    1e-9), ``"matmul"`` as :math:`\sqrt{|\tilde x|^2 + |\tilde y|^2 - 2\tilde x^\top\tilde y}`
    through one matrix product (torch's ``use_mm_for_euclid_dist``; the same distances to
    about 1e-12 between distinct points, and several times faster with hundreds of features:
    Humanoid's 365, ``docs/results/speed.md``; points that coincide get about 1e-7, not 0).
    """
    if route not in _CDIST_MODES:
        raise ValueError(f"route must be one of {', '.join(_CDIST_MODES)}; got {route!r}")
    c = torch.cdist(scaler(x.features.double()), scaler(y.features.double()),
                    compute_mode=_CDIST_MODES[route])
    if truncate:
        c = torch.clamp(c, max=2.0 * float(absorbing_cost))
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
                        regularization: str = "l2", absorbing_cost: float = 1.0,
                        truncate: bool = False, cost: torch.Tensor | None = None
                        ) -> torch.Tensor:
    r"""The regularised OT dual of Eq. (reg_ot) for the potential ``reward_net`` (a scalar
    to *maximise*), evaluated by :func:`wail_ref.regularized.ot_dual_objective` on the weighted
    samples ``source`` (policy) and ``target`` (expert), with the cost of :func:`ground_cost`
    (``cost``: that (n, m) matrix computed beforehand, which the caller may reuse)."""
    r_s = reward_net(reward_inputs(source.features, source.absorbing, scaler)).double()
    r_t = reward_net(reward_inputs(target.features, target.absorbing, scaler)).double()
    if cost is None:
        cost = ground_cost(source, target, scaler, absorbing_cost, truncate)
    elif cost.shape != (source.features.shape[0], target.features.shape[0]):
        raise ValueError(f"cost has shape {tuple(cost.shape)}, expected "
                         f"({source.features.shape[0]}, {target.features.shape[0]})")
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
    batch : :class:`~continuous.rl.rollout.RolloutBatch`.

    Returns
    -------
    rewards : (T, N) :math:`\hat r(s_t, a_t)`; for :meth:`LearnedReward.environment` the
        rollout's own rewards ``batch.rewards``.
    terminal_values : (T, N) value after a terminal step: :math:`\hat r(s_\text{abs})/(1-\gamma)`
        with absorbing states, else 0 (always 0 for the environment's reward: the MDP's own
        termination).
    """
    if getattr(reward_fn, "kind", None) == "env":
        rewards = np.array(batch.rewards, dtype=np.float64)  # a copy, as the learned rewards are
        return rewards, np.zeros_like(rewards)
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


@dataclass(frozen=True, eq=False)
class LearnedReward:
    r"""The learned reward as a function: one object for the policy step (the current reward
    net during WAIL / GAIL training, a frozen one for re-training a fresh policy on it,
    ``--algo rl``), the learners' results (:mod:`continuous.learners`) and the reward plots
    (:mod:`continuous.plot`). :meth:`from_run` is the one reader of a run's ``final_model.pt``.

    ``kind`` is ``"wail"`` (the potential :math:`r_w`), ``"gail"`` (:math:`-\log D =
    \operatorname{softplus}(-f)`), ``"survival"`` (1 per real step, 0 in the absorbing state:
    the return is the episode length, the baseline that shows how much of a learned reward
    is survival) or ``"env"`` (the environment's reward: :meth:`environment`). The paper
    (Sec. 4, after Eq. (policy_gradient)) argues that WAIL's potential is a valid reward after
    training while GAIL's surrogate becomes constant; re-training from scratch on each
    measures that claim.

    Attributes
    ----------
    kind : ``"wail"``, ``"gail"``, ``"survival"`` or ``"env"`` (also as ``algo``).
    net : the reward / discriminator network (:class:`continuous.networks.ScalarNet`), or
        ``None`` for ``survival`` / ``env``.
    scaler : the :class:`FeatureScaler` applied to :math:`[s, a]` (with the feature columns of
        ``TrainConfig.cost_obs_groups``, if any).
    absorbing : whether the reward was learned with absorbing states.
    spec : the task's :class:`~continuous.envs.EnvSpec` (needed by :meth:`state_actions`
        and :meth:`absorbing_value`; ``None`` if unknown).
    """

    kind: str
    net: torch.nn.Module | None
    scaler: FeatureScaler | None
    absorbing: bool = True
    spec: EnvSpec | None = None

    @property
    def algo(self) -> str:
        """``kind`` (the algorithm that learned the reward)."""
        return self.kind

    @property
    def env_id(self) -> str | None:
        """The task's gymnasium id (``None`` if ``spec`` is unknown)."""
        return None if self.spec is None else self.spec.env_id

    @staticmethod
    def from_run(run_dir, what: str = "reward_from") -> LearnedReward:
        """The final reward of a finished ``continuous.train`` run (``final_model.pt`` and the
        run's ``config.json`` for its absorbing-state setting); the saved scaler carries the
        feature columns the reward saw (``TrainConfig.cost_obs_groups``). Raises ``FileNotFoundError``
        (not a finished run) or ``ValueError`` naming the file (empty, truncated or torn, not a
        WAIL / GAIL model; :func:`continuous._io.read_torch`, :func:`~continuous._io.read_json`);
        messages start with ``what`` (the option or argument that named the run)."""
        run_dir = Path(run_dir)
        fm, cf = run_dir / "final_model.pt", run_dir / "config.json"
        if not fm.is_file() or not cf.is_file():
            raise FileNotFoundError(f"{what}: {run_dir} is not a finished run (needs "
                                    "final_model.pt and config.json)")
        cfg = read_json(cf, what, require=("config",))["config"]
        model = read_torch(fm, what)
        if not isinstance(model, dict) or model.get("algo") not in ("wail", "gail"):
            raise ValueError(f"{what}: {fm} holds no learned WAIL/GAIL reward "
                             f"(algo {model.get('algo') if isinstance(model, dict) else None!r}"
                             "; only WAIL and GAIL learn a reward)")
        missing = [k for k in ("reward_net", "scaler") if k not in model]
        if missing:
            raise ValueError(f"{what}: {fm} lacks the keys {missing} of a final model")
        sd = model["reward_net"]
        net = ScalarNet(int(sd["net.0.weight"].shape[1]))
        net.load_state_dict(sd)
        net.requires_grad_(False)
        if not isinstance(cfg, dict):
            raise ValueError(f"{what}: {cf}: 'config' is a {type(cfg).__name__}, not an "
                             "object")
        sc = FeatureScaler.from_state(model["scaler"])
        if sc.feature_dim + 1 != int(sd["net.0.weight"].shape[1]):
            raise ValueError(f"{what}: {fm}: the reward net takes "
                             f"{int(sd['net.0.weight'].shape[1])} inputs but its scaler gives "
                             f"{sc.feature_dim} features (+1 absorbing input)")
        spec = env_spec(model["env_id"]) if "env_id" in model else None
        return LearnedReward(model["algo"], net, sc, bool(cfg.get("absorbing", True)), spec)

    @staticmethod
    def survival() -> LearnedReward:
        """1 per real step, 0 in the absorbing state."""
        return LearnedReward("survival", None, None, True)

    @staticmethod
    def environment() -> LearnedReward:
        """The environment's own reward and a terminal value of 0 (TRPO on the true task: the
        return the policy step reaches from scratch at a given budget, the reference for
        imitation runs of that budget). Not a function of the features: :func:`policy_rewards`
        reads it from the rollout (``RolloutBatch.rewards``); calling it is an error.
        ``absorbing`` is ``False``: the MDP's own termination, whatever the run's absorbing
        setting."""
        return LearnedReward("env", None, None, False)

    def __call__(self, features, absorbing=None) -> np.ndarray:
        """Rewards (B,) float64 of feature rows (B, D) (tensor or array,
        :func:`sa_features`) with absorbing flags (B,) bool (default: all real); no gradient.
        For observations and actions use :meth:`state_actions`."""
        if self.kind == "env":
            raise ValueError("the environment's reward is not a function of state-action "
                             "features: read it from the rollout (RolloutBatch.rewards)")
        x = torch.as_tensor(np.asarray(features, dtype=np.float32)
                            if not isinstance(features, torch.Tensor) else features)
        if absorbing is None:
            absorbing = torch.zeros(x.shape[0], dtype=torch.bool)
        absorbing = torch.as_tensor(absorbing)
        if absorbing.dtype != torch.bool:
            raise TypeError(f"absorbing must be bool flags, got dtype {absorbing.dtype}: for "
                            "observations and actions call state_actions(observations, "
                            "actions)")
        if self.kind == "survival":
            return (~absorbing).double().numpy()
        with torch.no_grad():
            out = self.net(reward_inputs(x, absorbing, self.scaler))
            return (out if self.kind == "wail" else gail_reward(out)).double().numpy()

    def state_actions(self, observations: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Rewards of B real state-actions: observations (B, obs_dim), actions (B,) indices or
        (B, act_dim); returns (B,) float64 (needs ``spec``)."""
        return self(sa_features(observations, actions, self._spec()))

    def absorbing_value(self) -> float:
        """Reward of the absorbing state (:mod:`continuous.rewards`; needs ``spec``)."""
        spec = self._spec()
        d = spec.obs_dim + spec.act_dim
        return float(self(torch.zeros(1, d), torch.ones(1, dtype=torch.bool))[0])

    def scaled(self, features) -> np.ndarray:
        r"""Features in the standardised space of the ground cost, :math:`(x - \mu_E)/\sigma_E`."""
        return self.scaler(torch.as_tensor(np.asarray(features, dtype=np.float32))).double().numpy()

    def _spec(self) -> EnvSpec:
        if self.spec is None:
            raise ValueError("this LearnedReward has no spec (the task): give one to "
                             "evaluate state-actions")
        return self.spec


#: The name of :class:`LearnedReward` in earlier versions (the policy step's frozen reward).
FrozenReward = LearnedReward
