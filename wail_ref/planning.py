r"""Planning on a finite MDP: policy evaluation, value iteration and soft (MaxEnt) planning.

Soft planning solves the "RL" half of the paper's problems. The paper's RL objective with an
entropy weight :math:`\lambda` (Eq. (MCEIRL), Sec. 4 "Policy gradient") is

.. math::
    \min_\pi\; -\lambda H(\pi) - \mathbb E_{\rho_\pi}[r]
    \;=\; \min_\pi\; -\lambda H(\pi) - \langle r, \rho_\pi\rangle .

With :math:`H(\pi) = \mathbb E_{\rho_\pi}[-\log\pi]/(1-\gamma)` and
:math:`\mathbb E[\sum_t\gamma^t f(S_t, A_t)] = \langle f, \rho_\pi\rangle/(1-\gamma)`,
multiplying the objective by :math:`-1/(1-\gamma)` gives

.. math::
    \max_\pi\; \mathbb E\Big[\sum_t \gamma^t \big(r(S_t, A_t) - \alpha \log\pi(A_t\mid S_t)\big)\Big],
    \qquad \alpha = \frac{\lambda}{1-\gamma},

the MaxEnt RL problem at **temperature** :math:`\alpha`, solved by the soft Bellman equations
:math:`Q = r + \gamma P V`, :math:`V(s) = \alpha\log\sum_a e^{Q(s,a)/\alpha}`,
:math:`\pi(a\mid s) = e^{(Q(s,a) - V(s))/\alpha}`. Use :func:`temperature_for` to convert.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp

from wail_ref._validation import as_policy, as_reward, check_gamma, check_int, check_positive
from wail_ref.mdp import FiniteMDP
from wail_ref.occupancy import _check_mdp, _neg_log_policy, _solve, policy_matrix

__all__ = [
    "PlanningResult",
    "policy_evaluation",
    "soft_policy_evaluation",
    "soft_value_iteration",
    "temperature_for",
    "value_iteration",
]


@dataclass(frozen=True)
class PlanningResult:
    """Output of a planner.

    Attributes
    ----------
    policy : (S, A) array, the (soft-)optimal policy
    q : (S, A) array, its (soft) action values
    v : (S,) array, its (soft) state values
    iterations : int, sweeps or policy-iteration steps used
    """

    policy: np.ndarray
    q: np.ndarray
    v: np.ndarray
    iterations: int


def _reward_of(mdp: FiniteMDP, reward: np.ndarray | None) -> np.ndarray:
    if reward is None:
        if mdp.reward is None:
            raise ValueError("reward: not given and the MDP has no reward")
        reward = mdp.reward
    return as_reward(reward, mdp.n_states, mdp.n_actions)


def temperature_for(entropy_weight: float, gamma: float) -> float:
    r"""Temperature :math:`\alpha = \lambda/(1-\gamma)` of MaxEnt RL that solves the paper's
    :math:`\min_\pi -\lambda H(\pi) - \langle r, \rho_\pi\rangle` (derivation in the module doc).

    ``entropy_weight`` :math:`\lambda > 0` and ``gamma`` :math:`\in (0, 1)` must be real numbers."""
    lam = check_positive(entropy_weight, "entropy_weight")
    return lam / (1.0 - check_gamma(gamma))


def _check_finite_values(
    x: np.ndarray | float, mdp: FiniteMDP, r: np.ndarray, what: str, temperature: float = 0.0
) -> None:
    r"""Raise ``ValueError`` naming the reward (and temperature) when values left float64.

    Values are bounded by :math:`(\max|r| + \alpha\log A)/(1-\gamma)`, which the message
    shows; a finiteness check on the result is what decides (no fixed cap on the reward).
    """
    if np.all(np.isfinite(x)):
        return
    m = float(np.max(np.abs(r)))
    g = mdp.gamma
    with np.errstate(over="ignore", divide="ignore"):
        bound = (m + temperature * math.log(mdp.n_actions)) / (1.0 - g)
        ratio = bound / temperature if temperature else 0.0

    def show(x: float) -> str:
        return f"{x:.3g}" if math.isfinite(x) else "beyond the largest float64 (1.8e308)"

    if not temperature:
        raise ValueError(
            f"reward: the {what} are not finite in float64: max |reward| = {m:.3g} and gamma = "
            f"{g:g} bound them by max |reward| / (1 - gamma) = {show(bound)}, and one "
            "overflowing step is enough; rescale the reward"
        )
    raise ValueError(
        f"reward, temperature: the {what} are not finite in float64: max |reward| = {m:.3g}, "
        f"temperature = {temperature:.3g} and gamma = {g:g} bound them by (max |reward| + "
        f"temperature log A) / (1 - gamma) = {show(bound)}, and the soft-max divides them by "
        f"the temperature ({show(ratio)}); rescale the reward or the temperature"
    )


def _backup(mdp: FiniteMDP, r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bellman backup :math:`Q = r + \\gamma P V` of shape (S, A)."""
    return r + mdp.gamma * (mdp.transition_matrix @ v).reshape(mdp.n_states, mdp.n_actions)


def policy_evaluation(
    mdp: FiniteMDP, policy: np.ndarray, reward: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    r"""Exact values of ``policy``: :math:`V = (I-\gamma P_\pi)^{-1} r_\pi`, :math:`Q = r + \gamma P V`.

    Here :math:`r_\pi(s) = \sum_a \pi(a|s) r(s,a)`. Returns ``(v (S,), q (S, A))``; note
    :math:`\mu_0\cdot V = \langle r, \rho_\pi\rangle/(1-\gamma)` (tested).
    """
    mdp = _check_mdp(mdp)
    r = _reward_of(mdp, reward)
    pi = as_policy(policy, mdp.n_states, mdp.n_actions)
    Pi = policy_matrix(mdp, pi)
    P_pi = (Pi @ mdp.transition_matrix).tocsr()
    with np.errstate(over="ignore", invalid="ignore"):
        v = _solve(P_pi, (pi * r).sum(axis=1), mdp.gamma)
        q = _backup(mdp, r, v)
    _check_finite_values(q, mdp, r, "values of the policy")
    return v, q


def soft_policy_evaluation(
    mdp: FiniteMDP, policy: np.ndarray, reward: np.ndarray, temperature: float
) -> tuple[np.ndarray, np.ndarray]:
    r"""Values of ``policy`` for the entropy-regularised reward :math:`r - \alpha\log\pi`.

    .. math::
        V^\pi = (I - \gamma P_\pi)^{-1}\Big(\sum_a \pi(a|s)\,[r(s,a) - \alpha \log\pi(a|s)]\Big),
        \qquad Q^\pi = r + \gamma P V^\pi .

    :math:`\mu_0 \cdot V^\pi = \langle r,\rho_\pi\rangle/(1-\gamma) + \alpha H(\pi)`.
    Returns ``(v (S,), q (S, A))``.
    """
    mdp = _check_mdp(mdp)
    r = _reward_of(mdp, reward)
    alpha = check_positive(temperature, "temperature", allow_zero=True)
    pi = as_policy(policy, mdp.n_states, mdp.n_actions)
    Pi = policy_matrix(mdp, pi)
    P_pi = (Pi @ mdp.transition_matrix).tocsr()
    with np.errstate(over="ignore", invalid="ignore"):
        v = _solve(P_pi, (pi * (r + alpha * _neg_log_policy(pi))).sum(axis=1), mdp.gamma)
        q = _backup(mdp, r, v)
    _check_finite_values(q, mdp, r, "soft values of the policy", alpha)
    return v, q


def value_iteration(
    mdp: FiniteMDP,
    reward: np.ndarray | None = None,
    *,
    tol: float = 1e-10,
    max_iterations: int = 100_000,
) -> PlanningResult:
    r"""Optimal control by value iteration, :math:`V \leftarrow \max_a [r + \gamma P V]`.

    Stops when :math:`\lVert V_{k+1}-V_k\rVert_\infty < \mathrm{tol}\,(1-\gamma)/\gamma \cdot
    \max(1, \lVert V\rVert_\infty)`, which bounds the error of :math:`V` by ``tol`` (relative
    for large values, which round-off would otherwise keep from ever converging). The policy is
    greedy (first maximiser, one-hot). A reward so large that the values overflow float64
    (:math:`\max|r|/(1-\gamma)` beyond ~1.8e308) raises ``ValueError`` at the first
    non-finite sweep.
    """
    mdp = _check_mdp(mdp)
    r = _reward_of(mdp, reward)
    check_positive(tol, "tol")
    n_max = check_int(max_iterations, "max_iterations", minimum=1)
    v = np.zeros(mdp.n_states)
    threshold = tol * (1.0 - mdp.gamma) / mdp.gamma
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(1, n_max + 1):
            q = _backup(mdp, r, v)
            v_new = q.max(axis=1)
            delta = np.max(np.abs(v_new - v))
            _check_finite_values(delta, mdp, r, f"values after sweep {k}")
            v = v_new
            if delta < threshold * max(1.0, float(np.max(np.abs(v)))):
                break
        q = _backup(mdp, r, v)
    _check_finite_values(q, mdp, r, "action values")
    policy = np.zeros_like(q)
    policy[np.arange(mdp.n_states), q.argmax(axis=1)] = 1.0
    return PlanningResult(policy, q, v, k)


def _softmax_policy(q: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    v = alpha * logsumexp(q / alpha, axis=1)
    return np.exp((q - v[:, None]) / alpha), v


def soft_value_iteration(
    mdp: FiniteMDP,
    reward: np.ndarray | None,
    temperature: float,
    *,
    tol: float = 1e-10,
    method: str = "policy_iteration",
    max_iterations: int = 100_000,
) -> PlanningResult:
    r"""Soft-optimal (MaxEnt) policy at temperature :math:`\alpha` for reward :math:`r`.

    Solves the soft Bellman optimality equations

    .. math::
        Q(s,a) = r(s,a) + \gamma \sum_{s'} p(s'|s,a) V(s'),\quad
        V(s) = \alpha \log \sum_a e^{Q(s,a)/\alpha},\quad
        \pi(a|s) = e^{(Q(s,a)-V(s))/\alpha},

    i.e. :math:`\max_\pi \mathbb E[\sum_t \gamma^t (r - \alpha\log\pi)]`. For the paper's
    :math:`\min_\pi -\lambda H(\pi) - \langle r, \rho_\pi\rangle` use
    :math:`\alpha = \lambda/(1-\gamma)` (:func:`temperature_for`; derivation in the module doc).

    Parameters
    ----------
    mdp : FiniteMDP
    reward : (S, A) array or None (then ``mdp.reward``)
    temperature : float > 0, :math:`\alpha`
    method : ``"policy_iteration"`` (soft policy iteration: exact soft evaluation of
        :math:`\pi_k` then :math:`\pi_{k+1} = \mathrm{softmax}(Q^{\pi_k}/\alpha)`; converges in a
        handful of steps) or ``"value_iteration"`` (fixed-point sweeps, a
        :math:`\gamma`-contraction; an independent route used by the tests)
    tol : float, sup-norm tolerance on V, relative to :math:`\max(1, \lVert V\rVert_\infty)`

    Returns
    -------
    PlanningResult with policy (S, A), q (S, A), v (S,).
    """
    mdp = _check_mdp(mdp)
    r = _reward_of(mdp, reward)
    alpha = check_positive(temperature, "temperature")
    check_positive(tol, "tol")
    n_max = check_int(max_iterations, "max_iterations", minimum=1)
    if method == "value_iteration":
        v = np.zeros(mdp.n_states)
        threshold = tol * (1.0 - mdp.gamma) / mdp.gamma
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(1, n_max + 1):
                pi, v_new = _softmax_policy(_backup(mdp, r, v), alpha)
                delta = np.max(np.abs(v_new - v))
                _check_finite_values(delta, mdp, r, f"soft values after sweep {k}", alpha)
                v = v_new
                if delta < threshold * max(1.0, float(np.max(np.abs(v)))):
                    break
            q = _backup(mdp, r, v)
            pi, _ = _softmax_policy(q, alpha)
        _check_finite_values(q, mdp, r, "soft action values", alpha)
        return PlanningResult(pi, q, v, k)
    if method != "policy_iteration":
        raise ValueError(
            f"method: expected 'policy_iteration' or 'value_iteration', got {method!r}"
        )
    pi = np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)
    v_old = None
    for k in range(1, n_max + 1):
        v, q = soft_policy_evaluation(mdp, pi, r, alpha)
        with np.errstate(over="ignore", invalid="ignore"):
            pi, v_greedy = _softmax_policy(q, alpha)
        _check_finite_values(v_greedy, mdp, r, f"soft values of step {k}", alpha)
        # soft policy improvement is monotone; v_greedy - v >= 0 bounds the remaining gain
        gap = np.max(np.abs(v_greedy - v))
        scale = max(1.0, float(np.max(np.abs(v))))  # relative: |v| ~ 1e6 cannot reach 1e-10
        if gap < tol * scale * (1.0 - mdp.gamma) or (
            v_old is not None and np.max(np.abs(v - v_old)) <= tol * scale
        ):
            break
        v_old = v
    v, q = soft_policy_evaluation(mdp, pi, r, alpha)
    with np.errstate(over="ignore", invalid="ignore"):
        pi, v = _softmax_policy(q, alpha)
    _check_finite_values(v, mdp, r, "soft values", alpha)
    return PlanningResult(pi, q, v, k)
