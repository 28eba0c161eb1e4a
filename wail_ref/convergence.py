r"""Theorem 4.1 on a finite MDP: tabular Algorithm 1 with exact occupancy measures.

Algorithm 1 alternates a gradient-ascent step on the regularised single-potential OT dual
(Eq. (reg_ot))

.. math::

    L_w(\theta) = \langle r_w, \rho_E\rangle - \langle r_w, \rho_{\pi_\theta}\rangle
    + \sum_{x, y}\rho_{\pi_\theta}(x)\rho_E(y)\,\Omega_{d,\varepsilon}\big(r_w(y) - r_w(x) - d(x,y)\big)
    = \sum_x \rho_{\pi_\theta}(x)\, h_w(x),\qquad h_w(x) = \sum_y \rho_E(y) F_w(x, y),

(:math:`F_w(x,y) = r_w(y) - r_w(x) + \Omega(\cdot)`) with a KL-constrained natural-gradient
(TRPO) step of size :math:`\delta_k` on the entropy-regularised return :math:`\langle r_w,
\rho_\pi\rangle + \lambda H(\pi)`. Here the reward is a table (:math:`w = r`), the policy a
tabular softmax (:math:`\pi_\theta(a|s) \propto e^{\theta_{sa}}`) and every expectation is exact.

**Tabular TRPO step.** With :math:`\alpha = \lambda/(1-\gamma)` and the soft advantage
:math:`\tilde A = Q^{\pi}_{\mathrm{soft}} - \alpha\log\pi - V^\pi_{\mathrm{soft}}`, the policy
gradient of :math:`J = \langle r,\rho_\pi\rangle + \lambda H(\pi) = (1-\gamma)\mu_0^\top
V^\pi_{\mathrm{soft}}` is :math:`\partial J/\partial\theta_{sa} = d_\pi(s)\pi(a|s)\tilde A(s,a)`,
the Fisher matrix of the state-averaged KL is :math:`F = \sum_s d_\pi(s)(\mathrm{diag}\,\pi_s -
\pi_s\pi_s^\top)`, so the natural gradient is :math:`F^{+}\nabla J = \tilde A` and the TRPO
step is

.. math::

    \theta_{k+1} = \theta_k + \beta_k \tilde A_k,\qquad
    \beta_k = \sqrt{2\delta_k / \textstyle\sum_s d_k(s)\sum_a \pi_k(a|s)\tilde A_k(s,a)^2},

followed by TRPO's backtracking line search (halve :math:`\beta_k` until the *exact* mean KL
:math:`\bar{\mathrm{KL}}_k = \sum_s d_k(s)\,\mathrm{KL}(\pi_k(\cdot|s)\,\|\,\pi_{k+1}(\cdot|s))
\le \delta_k` and the exact objective does not decrease).

**What the proof of Theorem 4.1 uses, as checkable inequalities** (recorded per step):

1. Pinsker + Jensen: :math:`\mathbb E_{d_k}\lVert\pi_{k+1} - \pi_k\rVert_1 \le
   \sqrt{2\bar{\mathrm{KL}}_k} \le \sqrt{2\delta_k}`;
2. occupancy perturbation (missing in the paper): :math:`\lVert\rho_{k+1} - \rho_k\rVert_1 \le
   \mathbb E_{d_k}\lVert\pi_{k+1}-\pi_k\rVert_1/(1-\gamma)`;
3. :math:`|L_w(\theta_{k+1}) - L_w(\theta_k)| \le M_w\lVert\rho_{k+1}-\rho_k\rVert_1` with
   :math:`M_w = \max_{x, y}|F_w(x,y)|` (the paper's :math:`M`).

Chained, :math:`|\Delta L_w| \le M_w\sqrt{2\delta_k}/(1-\gamma)`; the paper states
:math:`M_w\sqrt{2\delta_k}` (its :math:`d_{TV}(\pi_k, \pi_{k+1})` is a TV between policies,
but :math:`L_w` depends on the occupancy measure). Either way
:math:`\sum_k\sqrt{\delta_k} < \infty` makes :math:`(L_w(\theta_k))_k` and :math:`(\rho_k)_k`
Cauchy; it also confines every iterate to the ball :math:`\lVert\rho_k - \rho_0\rVert_1 \le
\sum_k\sqrt{2\delta_k}/(1-\gamma)`, which is why the limit need not be the optimum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import zeta

from wail_ref._validation import (
    as_finite_array,
    as_policy,
    as_probability_array,
    check_cvxpy_solver,
    check_int,
    check_memory,
    check_positive,
    readonly,
)
from wail_ref.apprenticeship import (
    _entropy_term,
    _solve_cvxpy,
    flow_constraints,
    wasserstein_apprenticeship,
)
from wail_ref.costs import as_cost_matrix
from wail_ref.mdp import FiniteMDP
from wail_ref.occupancy import _check_mdp, _neg_log_policy
from wail_ref.ot import wasserstein
from wail_ref.planning import temperature_for

__all__ = [
    "Algorithm1Result",
    "ProofChecks",
    "kl_schedule",
    "proof_checks",
    "regularized_apprenticeship",
    "regularized_dual",
    "schedule_ball_radius",
    "trpo_step",
    "wail_tabular",
]

SCHEDULES = ("constant", "harmonic", "power", "geometric")


def kl_schedule(kind: str, n_iterations: int, delta0: float, *, power: float = 4.0,
                ratio: float = 0.5) -> np.ndarray:
    r"""KL step bounds :math:`\delta_k`, :math:`k = 0, \dots, K-1`.

    ============  ==========================  ==================================
    kind          :math:`\delta_k`            :math:`\sum_k\sqrt{\delta_k}`
    ============  ==========================  ==================================
    constant      :math:`\delta_0`            :math:`\infty`
    harmonic      :math:`\delta_0/(k+1)`      :math:`\infty`
    power         :math:`\delta_0/(k+1)^p`    :math:`<\infty` iff :math:`p > 2`
    geometric     :math:`\delta_0 q^k`        :math:`\sqrt{\delta_0}/(1-\sqrt q)`
    ============  ==========================  ==================================

    Returns
    -------
    (K,) float ndarray. Above the memory limit (:func:`~wail_ref._validation.memory_limit`;
    about 24 bytes per iteration: the result and two (K,) temporaries) it raises
    ``ValueError`` before allocating.
    """
    if kind not in SCHEDULES:
        raise ValueError(f"kind: expected one of {SCHEDULES}, got {kind!r}")
    K = check_int(n_iterations, "n_iterations", minimum=1)
    check_memory(24 * K, "n_iterations", f"kl_schedule returns {K} float64 step bounds")
    d0 = check_positive(delta0, "delta0")
    k = np.arange(K, dtype=float)
    if kind == "constant":
        return np.full(K, d0)
    if kind == "harmonic":
        return d0 / (k + 1.0)
    if kind == "power":
        p = check_positive(power, "power")
        return d0 / (k + 1.0) ** p
    qr = check_positive(ratio, "ratio")
    if qr >= 1:
        raise ValueError(f"ratio: must lie in (0, 1), got {ratio!r}")
    return d0 * qr**k


def schedule_ball_radius(kind: str, delta0: float, gamma: float, *, start: int = 0,
                         power: float = 4.0, ratio: float = 0.5) -> float:
    r"""Analytic :math:`\sum_{k\ge k_0}\sqrt{2\delta_k}/(1-\gamma)`: the radius (in
    :math:`\ell_1` on occupancy measures) of the ball that contains every later iterate.

    Infinite for ``"constant"``, ``"harmonic"`` and ``"power"`` with :math:`p \le 2`. For
    ``"power"`` the tail :math:`\sum_{k\ge k_0}(k+1)^{-p/2}` is evaluated with the Hurwitz zeta
    function.
    """
    d0 = check_positive(delta0, "delta0")
    k0 = check_int(start, "start", minimum=0)
    scale = np.sqrt(2.0 * d0) / (1.0 - float(gamma))
    if kind in ("constant", "harmonic"):
        return float("inf")
    if kind == "power":
        s = check_positive(power, "power") / 2.0
        return float("inf") if s <= 1 else float(scale * zeta(s, k0 + 1.0))
    if kind == "geometric":
        sq = np.sqrt(check_positive(ratio, "ratio"))
        return float(scale * sq**k0 / (1.0 - sq))
    raise ValueError(f"kind: expected one of {SCHEDULES}, got {kind!r}")


def _omega_and_derivative(z: np.ndarray, eps: float, regularization: str):
    if regularization == "l2":
        zp = np.maximum(z, 0.0)
        return -zp * zp / (4.0 * eps), -zp / (2.0 * eps)
    if regularization == "entropic":
        e = np.exp(np.minimum(z / eps, 700.0))
        return -eps * e, -e
    raise ValueError(f"regularization: expected 'l2' or 'entropic', got {regularization!r}")


def regularized_dual(
    reward: object,
    rho: object,
    rho_E: object,
    cost: object,
    epsilon: float,
    regularization: str = "l2",
) -> tuple[float, np.ndarray, np.ndarray, float]:
    r"""The single-potential regularised OT dual :math:`L_r(\rho)` of Eq. (reg_ot) and its pieces.

    .. math::

        L_r(\rho) = \sum_{x,y}\rho(x)\rho_E(y) F_r(x, y),\quad
        F_r(x,y) = r(y) - r(x) + \Omega_{d,\varepsilon}(r(y) - r(x) - d(x,y)),

    (equal to :func:`wail_ref.regularized.ot_dual_objective` with ``r_source = r_target = r``;
    tested). Closed-form derivatives, :math:`\Omega'` the derivative of the penalty and
    :math:`G_{xy} = \rho(x)\rho_E(y)\Omega'(z_{xy})`:

    .. math::

        \nabla_r L = \rho_E - \rho + G^\top\mathbf 1 - G\mathbf 1,\qquad
        h_r(x) = \frac{\partial L}{\partial\rho(x)} = \sum_y\rho_E(y) F_r(x, y) .

    Parameters
    ----------
    reward : (S, A) or (n,) reward table; rho, rho_E : probability arrays with n entries;
    cost : (n, n); epsilon : float > 0; regularization : ``"l2"`` or ``"entropic"``.

    Returns
    -------
    (value, gradient wrt the reward (shape of ``reward``), h (n,), M) with
    :math:`M = \max_{x,\,y\in\mathrm{supp}\,\rho_E}|F_r(x,y)|`.
    """
    r_arr = as_finite_array(reward, "reward", ndim=(1, 2))
    r = r_arr.ravel()
    p = as_probability_array(rho, "rho", ndim=(1, 2)).ravel()
    q = as_probability_array(rho_E, "rho_E", ndim=(1, 2)).ravel()
    for name, arr in (("rho", p), ("rho_E", q)):
        if arr.size != r.size:
            raise ValueError(f"{name}: expected {r.size} entries (one per reward entry), got {arr.size}")
    D = as_cost_matrix(cost, r.size, "cost")
    eps = check_positive(epsilon, "epsilon")
    value, grad, h, M = _dual_pieces(r, p, q, D, eps, regularization)
    return value, grad.reshape(r_arr.shape), h, M


def _dual_pieces(r, p, q, D, eps, regularization):
    """:func:`regularized_dual` on validated flat arrays (the inner loop)."""
    z = r[None, :] - r[:, None] - D  # z[x, y] = r(y) - r(x) - d(x, y)
    om, dom = _omega_and_derivative(z, eps, regularization)
    F = r[None, :] - r[:, None] + om
    h = F @ q
    G = p[:, None] * q[None, :] * dom
    grad = q - p + G.sum(axis=0) - G.sum(axis=1)
    M = float(np.abs(F[:, q > 0]).max())
    return float(p @ h), grad, h, M


def _softmax(theta: np.ndarray) -> np.ndarray:
    z = theta - theta.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def _state_kl(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Per-state KL(p(.|s) || q(.|s)) with 0 log 0 = 0 (q > 0 assumed)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(p > 0, p * (np.log(p) - np.log(q)), 0.0)
    return t.sum(axis=1)


class _DenseMDP:
    """Dense linear algebra for the small MDPs of this module (the library routines are sparse
    and validate every call, ~1 ms each; these are ~20 us). Cross-checked in the tests."""

    def __init__(self, mdp: FiniteMDP) -> None:
        self.P = mdp.dense_P()
        self.mu0 = np.asarray(mdp.mu0, dtype=float)
        self.gamma = mdp.gamma
        self.eye = np.eye(mdp.n_states)

    def state_occupancy(self, pi: np.ndarray) -> np.ndarray:
        P_pi = np.einsum("sa,sat->st", pi, self.P)
        d = np.linalg.solve(self.eye - self.gamma * P_pi.T, (1.0 - self.gamma) * self.mu0)
        return np.clip(d, 0.0, None)

    def soft_evaluation(self, pi: np.ndarray, r: np.ndarray, alpha: float):
        """(v, q) of ``pi`` for the reward r - alpha log pi (soft_policy_evaluation)."""
        P_pi = np.einsum("sa,sat->st", pi, self.P)
        rhs = np.sum(pi * (r + alpha * _neg_log_policy(pi)), axis=1)
        v = np.linalg.solve(self.eye - self.gamma * P_pi, rhs)
        return v, r + self.gamma * self.P @ v

    def soft_objective(self, pi: np.ndarray, r: np.ndarray, alpha: float) -> float:
        return float((1.0 - self.gamma) * self.mu0 @ self.soft_evaluation(pi, r, alpha)[0])


def trpo_step(
    mdp: FiniteMDP,
    theta: np.ndarray,
    reward: np.ndarray,
    entropy_weight: float,
    delta: float,
    *,
    max_backtracks: int = 40,
) -> tuple[np.ndarray, float]:
    r"""One exact tabular TRPO step (module docstring) on :math:`\langle r,\rho_\pi\rangle + \lambda H(\pi)`.

    .. math:: \theta' = \theta + 2^{-j}\sqrt{2\delta/\mathbb E_{d}[\mathbb E_\pi \tilde A^2]}\;\tilde A,

    with the smallest :math:`j \ge 0` such that :math:`\bar{\mathrm{KL}} \le \delta` and the
    exact objective does not decrease; if no :math:`j \le` ``max_backtracks`` is accepted the
    step is rejected.

    Parameters
    ----------
    mdp : FiniteMDP; theta : (S, A) logits; reward : (S, A); entropy_weight : float > 0;
    delta : float >= 0, the KL bound :math:`\delta_k` (0: no step).

    Returns
    -------
    (new theta (S, A), accepted step fraction :math:`2^{-j}` or 0.0).
    """
    dense = mdp if isinstance(mdp, _DenseMDP) else _DenseMDP(_check_mdp(mdp))
    theta = as_finite_array(theta, "theta", ndim=2)
    reward = as_finite_array(reward, "reward", shape=theta.shape)
    pi = _softmax(theta)
    alpha = temperature_for(entropy_weight, dense.gamma)
    v, q = dense.soft_evaluation(pi, reward, alpha)
    adv = q - alpha * np.log(pi) - v[:, None]  # soft advantage, E_pi[adv] = 0
    d = dense.state_occupancy(pi)
    quad = float(np.sum(d[:, None] * pi * adv * adv))
    if quad <= 1e-30 or delta == 0:
        return theta.copy(), 0.0
    beta = np.sqrt(2.0 * delta / quad)
    j0 = dense.soft_objective(pi, reward, alpha)
    frac = 1.0
    for _ in range(max_backtracks + 1):
        th = theta + frac * beta * adv
        pi_new = _softmax(th)
        kl = float(d @ _state_kl(pi, pi_new))
        if kl <= delta and dense.soft_objective(pi_new, reward, alpha) >= j0 - 1e-15:
            return th - th.max(axis=1, keepdims=True), frac
        frac *= 0.5
    return theta.copy(), 0.0


@dataclass(frozen=True)
class Algorithm1Result:
    r"""Trace of :func:`wail_tabular` (all arrays read-only; K iterations).

    Attributes
    ----------
    policy, reward : (S, A) final :math:`\pi_K`, :math:`r_K`.
    deltas : (K,) the schedule :math:`\delta_k`.
    occupancies : (K+1, S*A) :math:`\rho_k` (flat).
    rewards : (K+1, S*A) :math:`r_k` (flat).
    dual_values : (K+1,) :math:`L_{w_k}(\theta_k)` (reward before its update at step k).
    wasserstein : (K+1,) exact :math:`W_d(\rho_k, \rho_E)`.
    objective : (K+1,) :math:`-\lambda H(\pi_k) + W_d(\rho_k,\rho_E)`.
    distance_to_optimum : (K+1,) :math:`\lVert\rho_k - \rho^*\rVert_1` to the exact optimum of
        Eq. (claim) (:func:`wail_ref.apprenticeship.wasserstein_apprenticeship`).
    kl_mean, kl_max : (K,) exact :math:`\bar{\mathrm{KL}}_k` and :math:`\max_s\mathrm{KL}_s`.
    policy_l1 : (K,) :math:`\mathbb E_{d_k}\lVert\pi_{k+1}-\pi_k\rVert_1`.
    occupancy_l1 : (K,) :math:`\lVert\rho_{k+1}-\rho_k\rVert_1`.
    step_fraction : (K,) accepted line-search fraction (0 = rejected).
    optimum : (S, A) :math:`\rho^*` used for ``distance_to_optimum``.
    optimal_objective : float, the optimal value of Eq. (claim).
    gamma, entropy_weight, epsilon : floats; regularization : str.
    """

    policy: np.ndarray
    reward: np.ndarray
    deltas: np.ndarray
    occupancies: np.ndarray
    rewards: np.ndarray
    dual_values: np.ndarray
    wasserstein: np.ndarray
    objective: np.ndarray
    distance_to_optimum: np.ndarray
    kl_mean: np.ndarray
    kl_max: np.ndarray
    policy_l1: np.ndarray
    occupancy_l1: np.ndarray
    step_fraction: np.ndarray
    optimum: np.ndarray
    optimal_objective: float
    gamma: float
    entropy_weight: float
    epsilon: float
    regularization: str


def wail_tabular(
    mdp: FiniteMDP,
    rho_E: object,
    cost: object,
    entropy_weight: float,
    deltas: object,
    *,
    epsilon: float = 0.01,
    regularization: str = "l2",
    reward_lr: float | None = None,
    reward_steps: int = 10,
    init_policy: object | None = None,
    init_reward: object | None = None,
    optimum: object | None = None,
    optimal_objective: float | None = None,
) -> Algorithm1Result:
    r"""Algorithm 1 (WAIL) on a finite MDP with exact occupancy measures.

    For :math:`k = 0, \dots, K-1`:

    .. math::

        r_{k+1} = r_k + \alpha_r\nabla_r L_{r}(\rho_{\pi_k})\ \ (\text{``reward_steps`` times}),
        \qquad
        \theta_{k+1} = \mathrm{TRPO}_{\delta_k}\big(\theta_k;\ \langle r_{k+1},\rho\rangle
        + \lambda H\big)

    (:func:`regularized_dual`, :func:`trpo_step`). The policy step uses the freshly updated
    reward ("following the reward update", Sec. 4) and the entropy with a **plus** sign
    (Eq. (policy_gradient); Algorithm 1's line 6 prints :math:`-\lambda\nabla_\theta H`, a sign
    typo: minimising entropy would contradict Eq. (claim)).

    Parameters
    ----------
    mdp : FiniteMDP (n = S * A); rho_E : (S, A) expert occupancy; cost : (n, n) metric.
    entropy_weight : float > 0, :math:`\lambda`.
    deltas : (K,) positive KL bounds :math:`\delta_k` (see :func:`kl_schedule`).
    epsilon, regularization : the OT regulariser :math:`\Omega_{d,\varepsilon}`.
    reward_lr : gradient step :math:`\alpha_r` (default :math:`\varepsilon/2`, below
        :math:`1/\mathrm{Lip}(\nabla_r L) \ge \varepsilon/2` for L2).
    reward_steps : int >= 1, reward ascent steps per iteration.
    init_policy : (S, A) full-support policy (default uniform); init_reward : (S, A)
        (default 0).
    optimum, optimal_objective : the exact solution of Eq. (claim) (computed with
        :func:`wail_ref.apprenticeship.wasserstein_apprenticeship` when not given).

    Returns
    -------
    Algorithm1Result
    """
    mdp = _check_mdp(mdp)
    S, A, n = mdp.n_states, mdp.n_actions, mdp.n_state_actions
    q = as_probability_array(rho_E, "rho_E", shape=(S, A))
    D = as_cost_matrix(cost, n, "cost")
    lam = check_positive(entropy_weight, "entropy_weight")
    dl = as_finite_array(deltas, "deltas", ndim=1)
    if dl.size == 0 or dl.min() < 0:
        raise ValueError("deltas: expected a non-empty 1-D array of non-negative KL bounds")
    eps = check_positive(epsilon, "epsilon")
    lr = eps / 2.0 if reward_lr is None else check_positive(reward_lr, "reward_lr")
    n_r = check_int(reward_steps, "reward_steps", minimum=1)
    if init_policy is None:
        theta = np.zeros((S, A))
    else:
        pi0 = as_policy(init_policy, S, A, "init_policy")
        if pi0.min() <= 0:
            raise ValueError("init_policy: must have full support (softmax logits are log pi)")
        theta = np.log(pi0)
    r = np.zeros(n) if init_reward is None else as_finite_array(
        init_reward, "init_reward", shape=(S, A)).ravel().copy()
    if optimum is None or optimal_objective is None:
        ref = wasserstein_apprenticeship(mdp, q, D, lam)
        optimum, optimal_objective = ref.occupancy, ref.objective
    rho_opt = as_probability_array(optimum, "optimum", shape=(S, A)).ravel()

    _omega_and_derivative(np.zeros(1), eps, regularization)  # validates `regularization`
    K = dl.size
    occs = np.empty((K + 1, n))
    rews = np.empty((K + 1, n))
    L = np.empty(K + 1)
    W = np.empty(K + 1)
    obj = np.empty(K + 1)
    kl_mean, kl_max = np.empty(K), np.empty(K)
    pol_l1, occ_l1, frac = np.empty(K), np.empty(K), np.empty(K)

    def record(k: int, pi: np.ndarray, rho: np.ndarray) -> None:
        occs[k], rews[k] = rho.ravel(), r
        L[k] = _dual_pieces(r, rho.ravel(), q.ravel(), D, eps, regularization)[0]
        W[k] = wasserstein(rho / rho.sum(), q, D).value
        ent = float(np.sum(rho * _neg_log_policy(pi)) / (1.0 - mdp.gamma))
        obj[k] = -lam * ent + W[k]

    dense = _DenseMDP(mdp)

    def occupancy(pi: np.ndarray) -> np.ndarray:
        return dense.state_occupancy(pi)[:, None] * pi

    pi = _softmax(theta)
    rho = occupancy(pi)
    for k in range(K):
        record(k, pi, rho)
        for _ in range(n_r):
            r = r + lr * _dual_pieces(r, rho.ravel(), q.ravel(), D, eps, regularization)[1]
        theta, frac[k] = trpo_step(dense, theta, r.reshape(S, A), lam, float(dl[k]))
        pi_new = _softmax(theta)
        rho_new = occupancy(pi_new)
        d = rho.sum(axis=1)
        kl_s = _state_kl(pi, pi_new)
        kl_mean[k], kl_max[k] = float(d @ kl_s), float(kl_s.max())
        pol_l1[k] = float(d @ np.abs(pi_new - pi).sum(axis=1))
        occ_l1[k] = float(np.abs(rho_new - rho).sum())
        pi, rho = pi_new, rho_new
    record(K, pi, rho)
    dist = np.abs(occs - rho_opt[None, :]).sum(axis=1)
    ro = readonly
    return Algorithm1Result(
        policy=ro(pi), reward=ro(r.reshape(S, A)), deltas=ro(dl), occupancies=ro(occs),
        rewards=ro(rews), dual_values=ro(L), wasserstein=ro(W), objective=ro(obj),
        distance_to_optimum=ro(dist), kl_mean=ro(kl_mean), kl_max=ro(kl_max),
        policy_l1=ro(pol_l1), occupancy_l1=ro(occ_l1), step_fraction=ro(frac),
        optimum=ro(rho_opt.reshape(S, A)), optimal_objective=float(optimal_objective),
        gamma=mdp.gamma, entropy_weight=lam, epsilon=eps, regularization=regularization,
    )


@dataclass(frozen=True)
class ProofChecks:
    r"""The inequalities of the proof of Theorem 4.1, evaluated on a trace (:func:`proof_checks`).

    All "slack" arrays are (right side - left side) per step and must be :math:`\ge 0` up to
    round-off for the inequality to hold.

    Attributes
    ----------
    dual_values : (K+1,) :math:`L_{w}(\theta_k)` for the fixed reward :math:`w`.
    M : float, :math:`\max_{x,\,y\in\mathrm{supp}\,\rho_E}|F_w(x,y)|`.
    kl_slack : (K,) :math:`\delta_k - \bar{\mathrm{KL}}_k`.
    pinsker_slack : (K,) :math:`\sqrt{2\bar{\mathrm{KL}}_k} - \mathbb E_{d_k}\lVert\Delta\pi\rVert_1`.
    occupancy_slack : (K,) :math:`\mathbb E_{d_k}\lVert\Delta\pi\rVert_1/(1-\gamma) -
        \lVert\Delta\rho\rVert_1`.
    dual_step_slack : (K,) :math:`M\lVert\Delta\rho\rVert_1 - |\Delta L_w|`.
    corrected_bound_slack : (K,) :math:`M\sqrt{2\delta_k}/(1-\gamma) - |\Delta L_w|`.
    paper_bound_slack : (K,) :math:`M\sqrt{2\delta_k} - |\Delta L_w|` (the paper's inequality).
    occupancy_paper_slack : (K,) :math:`\sqrt{2\delta_k} - \lVert\Delta\rho\rVert_1` (what the
        paper's bound needs of the occupancies).
    cauchy_slack : (K+1,) :math:`M\sum_{i\ge k}\sqrt{2\delta_i}/(1-\gamma) - \max_{m\ge k}|L_w(\theta_m)
        - L_w(\theta_k)|` (finite tail only).
    occupancy_cauchy_slack : (K+1,) the same for :math:`\max_{m\ge k}\lVert\rho_m-\rho_k\rVert_1`.
    """

    dual_values: np.ndarray
    M: float
    kl_slack: np.ndarray
    pinsker_slack: np.ndarray
    occupancy_slack: np.ndarray
    dual_step_slack: np.ndarray
    corrected_bound_slack: np.ndarray
    paper_bound_slack: np.ndarray
    occupancy_paper_slack: np.ndarray
    cauchy_slack: np.ndarray
    occupancy_cauchy_slack: np.ndarray


def proof_checks(
    result: Algorithm1Result, rho_E: object, cost: object, reward: object | None = None
) -> ProofChecks:
    r"""Evaluate the proof's inequalities (module docstring) on a trace, for a **fixed** reward.

    Parameters
    ----------
    result : Algorithm1Result; rho_E : (S, A) the expert occupancy used for it;
    cost : (n, n); reward : (S, A) the fixed :math:`w` (default: the final reward).

    Returns
    -------
    ProofChecks
    """
    occ = result.occupancies
    n = occ.shape[1]
    q = as_probability_array(rho_E, "rho_E").ravel()
    if q.size != n:
        raise ValueError(f"rho_E: expected {n} entries to match the trace, got {q.size}")
    D = as_cost_matrix(cost, n, "cost")
    w = result.reward.ravel() if reward is None else as_finite_array(reward, "reward").ravel()
    if w.size != n:
        raise ValueError(f"reward: expected {n} entries to match the trace, got {w.size}")
    _, _, h, M = regularized_dual(w, occ[0], q, D, result.epsilon, result.regularization)
    Lw = occ @ h  # L_w(theta_k) = <rho_k, h_w>, h_w does not depend on rho
    dL = np.abs(np.diff(Lw))
    g = 1.0 - result.gamma
    sq = np.sqrt(2.0 * result.deltas)
    tail = np.concatenate([np.cumsum(sq[::-1])[::-1], [0.0]]) / g
    dev_L = np.empty(Lw.size)
    dev_rho = np.empty(Lw.size)
    for k in range(Lw.size):
        dev_L[k] = np.abs(Lw[k:] - Lw[k]).max()
        dev_rho[k] = np.abs(occ[k:] - occ[k]).sum(axis=1).max()
    return ProofChecks(
        dual_values=readonly(Lw),
        M=M,
        kl_slack=readonly(result.deltas - result.kl_mean),
        pinsker_slack=readonly(np.sqrt(2.0 * np.maximum(result.kl_mean, 0)) - result.policy_l1),
        occupancy_slack=readonly(result.policy_l1 / g - result.occupancy_l1),
        dual_step_slack=readonly(M * result.occupancy_l1 - dL),
        corrected_bound_slack=readonly(M * sq / g - dL),
        paper_bound_slack=readonly(M * sq - dL),
        occupancy_paper_slack=readonly(sq - result.occupancy_l1),
        cauchy_slack=readonly(M * tail - dev_L),
        occupancy_cauchy_slack=readonly(tail - dev_rho),
    )


def regularized_apprenticeship(
    mdp: FiniteMDP,
    rho_E: object,
    cost: object,
    entropy_weight: float,
    epsilon: float,
    *,
    rho: object | None = None,
    solver: str = "CLARABEL",
) -> tuple[float, np.ndarray]:
    r"""The L2-regularised problem Algorithm 1 targets, :math:`\min_{\rho\in\mathcal B}
    -\lambda H(\rho) + \max_r L_r(\rho)`, solved exactly (or :math:`\max_r L_r(\rho)` at a fixed
    :math:`\rho`).

    **Primal of the single-potential dual.** With :math:`-\Omega(z) = z_+^2/(4\varepsilon) =
    \sup_{t\ge0} zt - \varepsilon t^2` and :math:`P_{xy} = \rho(x)\rho_E(y)t_{xy}`,

    .. math::

        \max_r L_r(\rho) = \min_{P\ge 0,\ P^\top\mathbf 1 - P\mathbf 1 = \rho_E - \rho}
        \langle P, D\rangle + \varepsilon\sum_{x,y}\frac{P_{xy}^2}{\rho(x)\rho_E(y)},

    a quadratically penalised *transshipment* (one potential on both marginals turns the two
    marginal constraints into one divergence constraint; :math:`\varepsilon\to0` gives
    Beckmann's form of :math:`W_1`). The perspective :math:`P^2/\rho` is jointly convex, so
    the outer problem is one conic program (cvxpy: ``quad_over_lin`` per row, ``rel_entr``).

    Parameters
    ----------
    mdp : FiniteMDP; rho_E : (S, A); cost : (n, n); entropy_weight : float > 0;
    epsilon : float > 0; rho : (S, A) fixed occupancy (then only the inner max is solved and
    the entropy term is omitted) or None.

    Returns
    -------
    (value, rho (S, A)): the optimal value and occupancy (``rho`` itself when given).
    """
    import cvxpy as cp  # lazy: cvxpy takes about a second to import; only the convex solvers need it

    mdp = _check_mdp(mdp)
    S, A, n = mdp.n_states, mdp.n_actions, mdp.n_state_actions
    q = as_probability_array(rho_E, "rho_E", shape=(S, A)).ravel()
    D = as_cost_matrix(cost, n, "cost")
    lam = check_positive(entropy_weight, "entropy_weight")
    eps = check_positive(epsilon, "epsilon")
    solver = check_cvxpy_solver(solver)
    J = np.flatnonzero(q > 0)
    if rho is None:
        x = cp.Variable(n, nonneg=True)
        M, b = flow_constraints(mdp)
        cons = [M @ x == b]
        I = np.arange(n)
    else:
        p = as_probability_array(rho, "rho", shape=(S, A)).ravel()
        I = np.flatnonzero(p > 0)
        x, cons = p, []
    P = cp.Variable((I.size, J.size), nonneg=True)
    inflow = np.zeros((n, J.size))
    inflow[J, np.arange(J.size)] = 1.0
    outflow = np.zeros((n, I.size))
    outflow[I, np.arange(I.size)] = 1.0
    # divergence: P^T 1 (mass arriving at targets y) - P 1 (mass leaving sources x)
    cons.append(inflow @ cp.sum(P, axis=0) - outflow @ cp.sum(P, axis=1) == q - x)
    scaled = P @ np.diag(1.0 / np.sqrt(q[J]))
    pen = sum(cp.quad_over_lin(scaled[k, :], x[i]) for k, i in enumerate(I))
    obj = cp.sum(cp.multiply(D[np.ix_(I, J)], P)) + eps * pen
    if rho is None:
        obj = obj + lam / (1.0 - mdp.gamma) * _entropy_term(cp, x, S, A)
    prob = cp.Problem(cp.Minimize(obj), cons)
    _solve_cvxpy(
        prob, solver, "regularized_apprenticeship", lam=lam if rho is None else 0.0,
        gamma=mdp.gamma, scale=float(D.max()), scale_what="the largest cost",
    )
    rho_val = np.maximum(np.asarray(x.value if rho is None else x, dtype=float), 0.0)
    return float(prob.value), rho_val.reshape(S, A)
