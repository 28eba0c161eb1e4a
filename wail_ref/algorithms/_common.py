r"""Pieces shared by the tabular learners: results, demonstrations, the policy step, rollouts.

**The KL-constrained natural-gradient step in the tabular case.** Eq. (policy_gradient) of the
paper ascends :math:`\langle \hat r, \rho_\pi\rangle + \lambda H(\pi)` treating
:math:`\hat r - \lambda\log\pi_{\text{old}}` as a fixed reward (with :math:`H =
\mathbb E_\rho[-\log\pi]/(1-\gamma)`; the entropy sign in Algorithm 1's update line is a typo,
the text says "regularizing the policy causal entropy"). Dividing by :math:`1-\gamma`, this is
MaxEnt RL at temperature :math:`\alpha = \lambda/(1-\gamma)`
(:func:`wail_ref.planning.temperature_for`) whose per-step surrogate reward is
:math:`u(s,a) = \hat r(s,a) - \alpha\log\pi_{\text{old}}(a|s)`. Its action value under
:math:`\pi_{\text{old}}` is

.. math::

    Q_u(s, a) = u(s, a) + \gamma \sum_{s'} p(s'|s,a) V(s') = Q(s, a) - \alpha\log\pi_{\text{old}}(a|s),

with :math:`(V, Q)` the soft values of :func:`wail_ref.planning.soft_policy_evaluation`.
For a tabular softmax policy :math:`\pi_\theta(a|s)\propto e^{\theta_{sa}}` the Fisher matrix
of the state-occupancy-weighted log-likelihood is block diagonal and the natural gradient of
the surrogate is :math:`F^{-1}\nabla_\theta = A_u/(1-\gamma)` (Kakade 2001; Agarwal et al. 2021,
Lemma 15), so the natural step :math:`\theta \leftarrow \theta + \eta F^{-1}\nabla_\theta` is
the mirror-descent (soft policy iteration) update

.. math::

    \pi_{\text{new}}(a|s) \propto \pi_{\text{old}}(a|s)\, e^{\eta' Q_u(s,a)}
    = \pi_{\text{old}}(a|s)^{\,1-\eta'\alpha}\; e^{\eta' Q(s,a)},
    \qquad \eta' = \eta/(1-\gamma),

the entropy-regularised NPG of Cen et al. (2021). ``step_size`` is :math:`\eta'` (units
1/reward); :math:`\eta'\alpha = 1` is soft policy iteration, :math:`\pi_{\text{new}} =
\mathrm{softmax}(Q/\alpha)`, so ``step_size * temperature <= 1`` is required. It is also the
exact solution of the per-state proximal problem :math:`\max_\pi \sum_a \pi(a|s) Q_u(s,a) -
\tfrac{1}{\eta'}\mathrm{KL}(\pi\,\|\,\pi_{\text{old}})`. TRPO's trust region
:math:`\bar D_{\mathrm{KL}} = \mathbb E_{s\sim d_{\pi_{\text{old}}}}
\mathrm{KL}(\pi_{\text{old}}(\cdot|s)\,\|\,\pi_{\text{new}}(\cdot|s)) \le \delta` is enforced,
when ``max_kl`` is given, by bisection on the step: the KL grows monotonically with it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from wail_ref._validation import (
    as_probability_array,
    check_int,
    check_memory,
    check_positive,
    check_seed,
)
from wail_ref.mdp import FiniteMDP
from wail_ref.occupancy import (
    Trajectories,
    _check_mdp,
    _trajectory_bytes,
    empirical_occupancy,
    expected_return,
    sample_trajectories,
)

__all__ = [
    "Learner",
    "LearnerResult",
    "expert_occupancy",
    "mirror_policy_step",
    "normalized_score",
    "uniform_policy",
]


@dataclass(frozen=True, eq=False)
class LearnerResult:
    r"""What every learner's ``fit`` returns.

    Attributes
    ----------
    policy : (S, A) ndarray, the imitation policy :math:`\pi(a|s)` (rows sum to 1).
    reward : (S, A) ndarray or None, the learned reward (WAIL: the Kantorovich potential
        :math:`r_w`; GAIL: :math:`-\log D`; MCE-IRL: :math:`\theta^\top\phi`; BC: None).
    info : dict with at least ``wall_time_s`` (float), ``env_samples`` (int, environment
        transitions sampled with a learner policy; 0 for BC and the model-based modes),
        ``iterations`` (int) and ``uses_model`` (bool, whether the learner read ``mdp.P``).
    """

    policy: np.ndarray
    reward: np.ndarray | None
    info: dict[str, Any] = field(default_factory=dict)


class Learner(Protocol):
    """The common interface: a frozen dataclass of hyper-parameters with ``fit``."""

    name: str

    def fit(
        self, mdp: FiniteMDP, demonstrations: Trajectories | np.ndarray, seed: int = 0
    ) -> LearnerResult:
        """Learn from expert ``demonstrations`` on ``mdp`` (never reading ``mdp.reward``)."""
        ...


def uniform_policy(mdp: FiniteMDP) -> np.ndarray:
    """The uniform random policy, (S, A) with entries 1/A."""
    return np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)


def check_demonstrations(mdp: FiniteMDP, demonstrations: object) -> Trajectories | np.ndarray:
    """Validate demonstrations: :class:`Trajectories` with indices in range, or an (S, A)
    expert occupancy measure (non-negative, sums to 1 within 1e-8)."""
    S, A = mdp.n_states, mdp.n_actions
    if isinstance(demonstrations, Trajectories):
        if demonstrations.n_trajectories == 0 or demonstrations.horizon == 0:
            raise ValueError("demonstrations: need at least one trajectory with one step")
        smax, amax = int(demonstrations.states.max()), int(demonstrations.actions.max())
        if smax >= S or amax >= A:
            raise ValueError(
                f"demonstrations: indices out of range for the MDP (n_states={S}, "
                f"n_actions={A}); found max state {smax}, max action {amax}"
            )
        return demonstrations
    if isinstance(demonstrations, np.ndarray | list | tuple):
        return as_probability_array(demonstrations, "demonstrations", shape=(S, A))
    raise ValueError(
        "demonstrations: expected wail_ref.Trajectories or an (S, A) occupancy array, got "
        f"{type(demonstrations).__name__}"
    )


def expert_occupancy(mdp: FiniteMDP, demonstrations: Trajectories | np.ndarray) -> np.ndarray:
    r"""The expert measure :math:`\hat\rho_E` (S, A): the discount-weighted
    :func:`~wail_ref.occupancy.empirical_occupancy` of trajectories, or the array itself."""
    demonstrations = check_demonstrations(mdp, demonstrations)
    if isinstance(demonstrations, Trajectories):
        return empirical_occupancy(demonstrations, mdp.gamma, mdp.n_states, mdp.n_actions)
    return np.asarray(demonstrations, dtype=float)


def check_fit_args(mdp: object, demonstrations: object, seed: object):
    """Shared validation of ``fit(mdp, demonstrations, seed)``."""
    mdp = _check_mdp(mdp)
    demos = check_demonstrations(mdp, demonstrations)
    return mdp, demos, check_seed(seed, allow_none=False, allow_generator=False)


def _log(pi: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(pi)


def _mirror(log_pi: np.ndarray, adv: np.ndarray, step: float) -> np.ndarray:
    logits = log_pi + step * adv
    p = np.exp(logits - logits.max(axis=1, keepdims=True))
    return p / p.sum(axis=1, keepdims=True)


def _mean_kl(pi_old: np.ndarray, pi_new: np.ndarray, weights: np.ndarray) -> float:
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(pi_old > 0, pi_old * (np.log(pi_old) - np.log(pi_new)), 0.0)
    return float(weights @ terms.sum(axis=1))


def mirror_policy_step(
    policy: np.ndarray,
    q: np.ndarray,
    temperature: float,
    step_size: float,
    *,
    state_weights: np.ndarray | None = None,
    max_kl: float | None = None,
    mask: np.ndarray | None = None,
) -> tuple[np.ndarray, float]:
    r"""One KL-constrained natural-gradient step for a tabular softmax policy (module doc).

    .. math::

        \log\pi_{\text{new}}(a|s) = \log\pi_{\text{old}}(a|s)
        + \eta'\big(Q(s,a) - \alpha\log\pi_{\text{old}}(a|s)\big) - \log Z(s),

    with :math:`\eta'` = ``step_size`` shrunk by bisection until
    :math:`\mathbb E_{s\sim w}\mathrm{KL}(\pi_{\text{old}}\|\pi_{\text{new}}) \le` ``max_kl``.

    Parameters
    ----------
    policy : (S, A) current policy :math:`\pi_{\text{old}}`.
    q : (S, A) soft action values :math:`Q = \hat r + \gamma P V^{\pi_{\text{old}}}_{\text{soft}}`
        (or a sample estimate of :math:`Q - \alpha\log\pi_{\text{old}}` plus
        :math:`\alpha\log\pi_{\text{old}}`; only differences across actions matter).
    temperature : :math:`\alpha \ge 0`; step_size : :math:`\eta' > 0` with
        :math:`\eta'\alpha \le 1`.
    state_weights : (S,) state distribution for the mean KL (default uniform).
    max_kl : trust-region radius :math:`\delta` or None (no constraint).
    mask : (S, A) bool, entries whose :math:`Q` is known (sampled mode); unknown entries get
        zero advantage, i.e. keep their logit.

    Returns
    -------
    (new policy (S, A), step actually taken).
    """
    alpha = check_positive(temperature, "temperature", allow_zero=True)
    eta = check_positive(step_size, "step_size")
    if eta * alpha > 1.0 + 1e-12:
        raise ValueError(
            f"step_size: step_size * temperature must be <= 1 (soft policy iteration), got "
            f"{eta} * {alpha} = {eta * alpha}"
        )
    log_pi = _log(policy)
    finite = np.isfinite(log_pi)
    adv = np.where(finite, q - alpha * np.where(finite, log_pi, 0.0), 0.0)
    if mask is not None:
        # baseline: the policy-weighted mean over visited actions (an estimate of V(s)), so
        # unvisited actions (advantage 0) keep their probability relative to an average action
        w = np.where(mask, policy, 0.0)
        base = (w * adv).sum(axis=1, keepdims=True) / np.maximum(
            w.sum(axis=1, keepdims=True), 1e-300
        )
        adv = np.where(mask, adv - base, 0.0)
    else:
        adv = adv - adv.max(axis=1, keepdims=True)
    new = _mirror(log_pi, adv, eta)
    if max_kl is None:
        return new, eta
    delta = check_positive(max_kl, "max_kl")
    S = policy.shape[0]
    w = np.full(S, 1.0 / S) if state_weights is None else np.asarray(state_weights, float)
    if _mean_kl(policy, new, w) <= delta:
        return new, eta
    lo, hi = 0.0, eta
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if _mean_kl(policy, _mirror(log_pi, adv, mid), w) <= delta:
            lo = mid
        else:
            hi = mid
    return _mirror(log_pi, adv, lo), lo


@dataclass
class RolloutBatch:
    """A batch of on-policy rollouts and their discount-weighted occupancy."""

    trajectories: Trajectories
    occupancy: np.ndarray
    n_samples: int


def check_rollout_memory(
    algo: str, n_rollouts: int, horizon: int, mdp: FiniteMDP, mode: str = "sampled"
) -> None:
    """Refuse (``ValueError`` naming ``n_rollouts, horizon``) the rollouts of one iteration of
    sampled mode when they would exceed the memory limit: :func:`rollout`'s trajectories
    (:func:`~wail_ref.occupancy._trajectory_bytes`) plus about 48 bytes per step for
    :func:`monte_carlo_q` (returns, per-step rewards and their index temporaries)."""
    if mode != "sampled":
        return
    N, H = int(n_rollouts), int(horizon)
    check_memory(
        _trajectory_bytes(N, H, mdp.n_states, mdp.n_actions) + 48 * N * H,
        "n_rollouts, horizon",
        f"{algo} samples {N} rollouts of {H} steps per iteration",
    )


def rollout(mdp: FiniteMDP, policy: np.ndarray, n: int, horizon: int, rng) -> RolloutBatch:
    """Sample ``n`` trajectories of ``horizon`` steps from :math:`\\mu_0` (env samples = n*H)."""
    traj = sample_trajectories(mdp, policy, n, horizon, seed=rng)
    occ = empirical_occupancy(traj, mdp.gamma, mdp.n_states, mdp.n_actions)
    return RolloutBatch(traj, occ, n * horizon)


def monte_carlo_q(
    mdp: FiniteMDP,
    batch: RolloutBatch,
    reward: np.ndarray,
    policy: np.ndarray,
    temperature: float,
    v_boot: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Every-visit Monte-Carlo estimate of :math:`Q_u` for :math:`u = \hat r - \alpha\log\pi`.

    .. math:: G_t = \sum_{k=t}^{H-1}\gamma^{k-t} u(s_k, a_k) + \gamma^{H-t}\,\hat V(s_H),

    bootstrapped at the horizon with the previous critic ``v_boot``. Returns ``(q_hat (S, A)
    with :math:`\hat Q_u + \alpha\log\pi` on visited pairs, visited mask (S, A), v_hat (S,) the
    per-state mean of :math:`G_t`, NaN where unvisited)``.
    """
    S, A, g = mdp.n_states, mdp.n_actions, mdp.gamma
    s, a = batch.trajectories.states, batch.trajectories.actions
    N, H = a.shape
    log_pi = np.log(np.maximum(policy, 1e-300))
    u = reward[s[:, :-1], a] - temperature * log_pi[s[:, :-1], a]
    G = np.empty((N, H))
    nxt = v_boot[s[:, -1]]
    for t in range(H - 1, -1, -1):
        nxt = u[:, t] + g * nxt
        G[:, t] = nxt
    flat = (s[:, :-1] * A + a).ravel()
    cnt = np.bincount(flat, minlength=S * A).reshape(S, A)
    tot = np.bincount(flat, weights=G.ravel(), minlength=S * A).reshape(S, A)
    mask = cnt > 0
    q_u = np.where(mask, tot / np.maximum(cnt, 1), 0.0)
    ns = cnt.sum(axis=1)
    v_hat = np.where(ns > 0, tot.sum(axis=1) / np.maximum(ns, 1), np.nan)
    return q_u + temperature * log_pi * mask, mask, v_hat


def normalized_score(
    mdp: FiniteMDP,
    policy: np.ndarray,
    expert_policy: np.ndarray,
    reward: np.ndarray | None = None,
) -> float:
    r"""The paper's Fig. 2 score: expert = 1, uniform random = 0.

    .. math::

        \mathrm{score}(\pi) = \frac{J(\pi) - J(\pi_{\text{unif}})}{J(\pi_E) - J(\pi_{\text{unif}})},
        \qquad J(\pi) = \langle r, \rho_\pi\rangle/(1-\gamma),

    computed exactly (:func:`~wail_ref.occupancy.expected_return`) instead of from 50 sampled
    trajectories. ``reward`` defaults to ``mdp.reward``.
    """
    j_e = expected_return(mdp, expert_policy, reward)
    j_u = expected_return(mdp, uniform_policy(mdp), reward)
    if abs(j_e - j_u) < 1e-12:
        raise ValueError("expert_policy: its return equals the uniform policy's; score undefined")
    return float((expected_return(mdp, policy, reward) - j_u) / (j_e - j_u))


class Adam:
    r"""Adam (Kingma & Ba 2015) on one flat parameter vector, returning the ascent increment.

    .. math:: m \leftarrow \beta_1 m + (1-\beta_1) g,\quad v \leftarrow \beta_2 v + (1-\beta_2) g^2,
              \quad \Delta = \mathrm{lr}\,\hat m / (\sqrt{\hat v} + 10^{-8})

    (numpy; avoids importing ``torch.optim``, whose first import costs seconds).
    """

    def __init__(self, n: int, lr: float, betas: tuple[float, float] = (0.9, 0.999)) -> None:
        self.lr, (self.b1, self.b2) = lr, betas
        self.m, self.v, self.t = np.zeros(n), np.zeros(n), 0

    def ascent_step(self, grad: np.ndarray) -> np.ndarray:
        """Increment to *add* to the parameters to ascend along ``grad``."""
        self.t += 1
        self.m = self.b1 * self.m + (1 - self.b1) * grad
        self.v = self.b2 * self.v + (1 - self.b2) * grad**2
        m_hat = self.m / (1 - self.b1**self.t)
        v_hat = self.v / (1 - self.b2**self.t)
        return self.lr * m_hat / (np.sqrt(v_hat) + 1e-8)


class Timer:
    """Wall-clock timer for ``info['wall_time_s']``."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0


def check_common(
    n_iterations: int, entropy_weight: float, step_size: float, gamma: float, mode: str
) -> float:
    """Validate shared hyper-parameters; return the temperature :math:`\\lambda/(1-\\gamma)`."""
    check_int(n_iterations, "n_iterations", minimum=1)
    lam = check_positive(entropy_weight, "entropy_weight", allow_zero=True)
    eta = check_positive(step_size, "step_size")
    if mode not in ("exact", "sampled"):
        raise ValueError(f"mode: expected 'exact' or 'sampled', got {mode!r}")
    alpha = lam / (1.0 - gamma)
    if eta * alpha > 1.0 + 1e-12:
        raise ValueError(
            f"step_size: step_size * entropy_weight / (1 - gamma) must be <= 1, got "
            f"{eta} * {alpha:.6g} = {eta * alpha:.6g} (reduce step_size below {1 / alpha:.6g})"
        )
    return alpha
