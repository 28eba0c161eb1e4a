r"""Prop. 3.1 and Prop. 3.2 of the WAIL paper, solved exactly on finite MDPs.

Notation. :math:`n = |\mathcal S||\mathcal A|`, measures are (S, A) arrays (flat index
``s * A + a``), :math:`D` is the (n, n) ground cost, :math:`\lambda` the entropy weight and
:math:`H(\pi) = \mathbb E_{\rho_\pi}[-\log\pi]/(1-\gamma)` the paper's causal entropy (with its
:math:`1/(1-\gamma)`; the paper's :math:`\mathbb E_\pi[r] = \langle r, \rho_\pi\rangle` has
none). The Bellman polytope is written with the flow matrix :math:`M \in \mathbb R^{S\times n}`,

.. math::

    \mathcal B = \{\rho \ge 0 : M\rho = b\},\qquad
    M_{s',(s,a)} = \mathbb 1[s = s'] - \gamma\, p(s'\mid s,a),\qquad b = (1-\gamma)\mu_0 .

In occupancy coordinates the conditional entropy is a relative entropy,

.. math::

    H(\rho) = -\frac{1}{1-\gamma}\sum_{s,a} \rho_{sa}\log\frac{\rho_{sa}}{\sum_{a'}\rho_{sa'}}
            = -\frac{1}{1-\gamma}\sum_{s,a}\mathrm{rel\_entr}\big(\rho_{sa}, (E\rho)_s\big),

(:math:`E` sums over actions), concave in :math:`\rho` and strictly concave on
:math:`\mathcal B` (Ho & Ermon 2016, Lemma 3.1). Soft planning for a reward :math:`r` at the
paper's weight :math:`\lambda` is MaxEnt RL at temperature :math:`\alpha = \lambda/(1-\gamma)`
(:func:`wail_ref.planning.temperature_for`), and

.. math::

    \max_{\rho\in\mathcal B}\ \langle r,\rho\rangle + \lambda H(\rho) = (1-\gamma)\,\mu_0^\top V^*_\alpha(r),
    \qquad V^*_\alpha(s) = \alpha \log\sum_a e^{(r(s,a) + \gamma P_{sa}^\top V^*_\alpha)/\alpha} .

Every convex program below is small and dense: the transport plan has :math:`n^2` entries, so
the exact routes are meant for :math:`n \lesssim 200` (the cvxpy ones for :math:`n \lesssim
60`); see ``docs/propositions.md`` for timings.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from wail_ref._validation import (
    as_finite_array,
    as_probability_array,
    check_cvxpy_solver,
    check_positive,
)
from wail_ref.costs import as_cost_matrix, as_graph
from wail_ref.mdp import FiniteMDP
from wail_ref.occupancy import (
    _check_mdp,
    _neg_log_policy,
    causal_entropy,
    occupancy_measure,
    policy_from_occupancy,
)
from wail_ref.ot import wasserstein
from wail_ref.planning import soft_value_iteration, temperature_for

__all__ = [
    "ApprenticeshipResult",
    "GAILResult",
    "IRLResult",
    "SaddlePointResult",
    "adversarial_apprenticeship",
    "apprenticeship_dual_value",
    "apprenticeship_objective",
    "flow_constraints",
    "gail_apprenticeship",
    "gail_discriminator",
    "gail_objective",
    "irl_psi",
    "irl_psi_objective",
    "jensen_shannon",
    "psi",
    "psi_conjugate",
    "soft_optimal_value",
    "wasserstein_apprenticeship",
    "wasserstein_apprenticeship_graph",
]


# --------------------------------------------------------------------------------------------
# shared pieces
# --------------------------------------------------------------------------------------------


def flow_constraints(mdp: FiniteMDP, sparse: bool = False) -> tuple[np.ndarray, np.ndarray]:
    r"""The Bellman flow system :math:`M\rho = b` that cuts out :math:`\mathcal B` (Sec. 2).

    .. math:: M_{s',(s,a)} = \mathbb 1[s=s'] - \gamma\,p(s'\mid s,a), \qquad b = (1-\gamma)\mu_0 .

    Returns
    -------
    M : (S, S * A) dense ndarray, or scipy.sparse CSR array when ``sparse`` (columns in the
        flat order ``s * A + a``)
    b : (S,) ndarray
    """
    mdp = _check_mdp(mdp)
    S, A = mdp.n_states, mdp.n_actions
    E = sp.kron(sp.eye_array(S), np.ones((1, A)))
    M = (E - mdp.gamma * mdp.transition_matrix.T).tocsr()
    b = (1.0 - mdp.gamma) * np.asarray(mdp.mu0, dtype=float)
    return (M, b) if sparse else (M.toarray(), b)


def _measure(x: object, mdp: FiniteMDP, name: str) -> np.ndarray:
    """A probability array of shape (S, A), returned flat and rescaled to mass exactly 1."""
    arr = as_probability_array(x, name, shape=(mdp.n_states, mdp.n_actions))
    flat = arr.ravel().astype(float)
    return flat / flat.sum()


def _cost(cost: object, mdp: FiniteMDP) -> np.ndarray:
    return as_cost_matrix(cost, mdp.n_state_actions, "cost")


def _table(x: object, mdp: FiniteMDP, name: str) -> np.ndarray:
    return as_finite_array(x, name, shape=(mdp.n_states, mdp.n_actions)).ravel()


#: Tolerances passed to CLARABEL (its defaults, 1e-8, leave policy errors of ~1e-5: the
#: policy error of an interior-point solution scales like the square root of the gap).
CLARABEL_TOLERANCES = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}


#: Above this ratio of the entropy coefficient :math:`\lambda/(1-\gamma)` to the scale of the
#: other term, a failed solve is blamed on ``entropy_weight`` (``ValueError``). Measured on a
#: 3-state Garnet (max D = 1.9): CLARABEL solves :func:`wasserstein_apprenticeship` up to a
#: ratio of 5e6 and fails ('unbounded', or a solver error) from 5e7.
ILL_CONDITIONED_ENTROPY_RATIO = 1e5


def _solve_cvxpy(
    prob, solver: str, what: str, *, lam: float, gamma: float, scale: float, scale_what: str
) -> None:
    r"""Solve with tight tolerances; accept OPTIMAL and OPTIMAL_INACCURATE, raise otherwise.

    "Inaccurate" here means CLARABEL stopped short of the 1e-10 targets, typically still at
    ~1e-9; every result is certified independently by the tests, never trusted on status.
    Every program here is feasible and bounded, so any other status is a numerical failure:
    when the entropy coefficient :math:`\lambda/(1-\gamma)` exceeds
    :data:`ILL_CONDITIONED_ENTROPY_RATIO` times ``scale`` (the size of the other term) it is
    a ``ValueError`` naming ``entropy_weight``, else a ``RuntimeError``. A solver without
    exponential cones is a ``ValueError`` naming ``solver``.
    """
    import cvxpy as cp  # lazy: cvxpy takes about a second to import; only the convex solvers need it

    kwargs = CLARABEL_TOLERANCES if solver == "CLARABEL" else {}
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            prob.solve(solver=solver, **kwargs)
    except cp.error.SolverError as exc:
        if "cannot solve" in str(exc):
            raise ValueError(
                f"solver: cvxpy's {solver!r} cannot solve {what}, an exponential-cone program; "
                "use an installed solver with exponential cones, e.g. 'CLARABEL' (the default) "
                "or 'SCS'"
            ) from None
        status = f"a solver error ({exc})"
    else:
        if prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            return
        status = f"status {prob.status!r}"
    coef = lam / (1.0 - gamma)
    ratio = coef / scale if scale > 0 else math.inf
    detail = (
        f"entropy_weight = {lam:g} gives the entropy term the coefficient lambda / (1 - gamma) "
        f"= {coef:.3g}, {ratio:.2g} times {scale_what} ({scale:.3g})"
    )
    if ratio > ILL_CONDITIONED_ENTROPY_RATIO:
        raise ValueError(
            f"entropy_weight: {what} failed numerically, cvxpy ({solver}) returned {status} for "
            f"a problem that is always feasible and bounded: {detail}. Ratios beyond about 1e6 "
            "break the solve; the optimal policy depends only on this ratio, so rescale "
            "entropy_weight (or the cost) to a moderate one"
        )
    raise RuntimeError(f"{what}: cvxpy ({solver}) returned {status} ({detail})")


def soft_optimal_value(mdp: FiniteMDP, reward: object, entropy_weight: float) -> float:
    r"""The soft-RL value :math:`\max_{\pi}\ \langle r, \rho_\pi\rangle + \lambda H(\pi)`.

    .. math:: \max_{\rho\in\mathcal B} \langle r,\rho\rangle + \lambda H(\rho)
              = (1-\gamma)\,\mu_0^\top V^*_{\alpha}(r), \qquad \alpha = \lambda/(1-\gamma),

    computed with :func:`wail_ref.planning.soft_value_iteration` (module docstring).

    Parameters
    ----------
    mdp : FiniteMDP; reward : (S, A) array; entropy_weight : float > 0, :math:`\lambda`.
    """
    mdp = _check_mdp(mdp)
    r = _table(reward, mdp, "reward").reshape(mdp.n_states, mdp.n_actions)
    alpha = temperature_for(entropy_weight, mdp.gamma)
    res = soft_value_iteration(mdp, r, alpha)
    return float((1.0 - mdp.gamma) * np.asarray(mdp.mu0) @ res.v)


def apprenticeship_objective(
    mdp: FiniteMDP, policy: object, rho_E: object, cost: object, entropy_weight: float
) -> float:
    r"""The primal objective of Eq. (claim), :math:`-\lambda H(\pi) + W_d(\rho_\pi, \rho_E)`.

    Computed from :func:`wail_ref.causal_entropy` and :func:`wail_ref.ot.wasserstein`
    (network simplex): independent of every convex program in this module.

    Parameters
    ----------
    mdp : FiniteMDP; policy : (S, A); rho_E : (S, A) probability array; cost : (n, n);
    entropy_weight : float >= 0.
    """
    mdp = _check_mdp(mdp)
    lam = check_positive(entropy_weight, "entropy_weight", allow_zero=True)
    q = _measure(rho_E, mdp, "rho_E")
    rho = occupancy_measure(mdp, policy)
    w = wasserstein(rho / rho.sum(), q.reshape(rho.shape), _cost(cost, mdp)).value
    return float(-lam * causal_entropy(mdp, policy) + w)


# --------------------------------------------------------------------------------------------
# Prop. 3.2: psi and its conjugate
# --------------------------------------------------------------------------------------------


def psi(mdp: FiniteMDP, c: object, rho_E: object, cost: object) -> float:
    r"""The cost regulariser of Prop. 3.2, as one LP over (occupancy, transport plan).

    .. math::

        \psi(c) = \sup_{\rho\in\mathcal B}\ \langle c, \rho - \rho_E\rangle - W_d(\rho, \rho_E)
        = -\langle c,\rho_E\rangle + \max_{\rho,\,T}\ \langle c,\rho\rangle - \langle D, T\rangle
        \quad\text{s.t.}\quad T\mathbf 1 = \rho,\ T^\top\mathbf 1 = \rho_E,\ M\rho = b,\
        T \ge 0,\ \rho\ge 0,

    where :math:`W_d` is the primal transport cost (for a non-metric :math:`D` this is the OT
    cost, not a sup over 1-Lipschitz rewards). Solved with HiGHS
    (``scipy.optimize.linprog``): :math:`n + n^2` variables, :math:`2n + S` equalities. Always
    finite (the feasible set is a non-empty polytope). Properties (tested): convex in
    :math:`c`; :math:`\psi(c + k\mathbf 1) = \psi(c)`; if :math:`\rho_E\in\mathcal B` then
    :math:`\psi \ge 0` and, for a metric, :math:`\psi(-r) = 0` for every 1-Lipschitz :math:`r`.

    Parameters
    ----------
    mdp : FiniteMDP with S states, A actions, n = S * A
    c : (S, A) array, the cost :math:`c = -r`
    rho_E : (S, A) probability array (sums to 1, tolerance 1e-8; rescaled to mass 1)
    cost : (n, n) ground cost :math:`D \ge 0`

    Returns
    -------
    float
    """
    mdp = _check_mdp(mdp)
    cvec = _table(c, mdp, "c")
    q = _measure(rho_E, mdp, "rho_E")
    D = _cost(cost, mdp)
    n = q.size
    M, b = flow_constraints(mdp)
    J = np.flatnonzero(q > 0)  # columns of T outside supp rho_E are forced to 0
    m = J.size
    # variables x = [rho (n), T (n, m) row-major]
    row_sums = sp.hstack([-sp.eye_array(n), sp.kron(sp.eye_array(n), np.ones((1, m)))])
    col_sums = sp.hstack([sp.csr_array((m, n)), sp.kron(np.ones((1, n)), sp.eye_array(m))])
    flow = sp.hstack([sp.csr_array(M), sp.csr_array((M.shape[0], n * m))])
    a_eq = sp.vstack([row_sums, col_sums, flow]).tocsc()
    b_eq = np.concatenate([np.zeros(n), q[J], b])
    obj = np.concatenate([-cvec, D[:, J].ravel()])
    res = linprog(obj, A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    if res.status != 0:
        raise RuntimeError(f"psi: HiGHS failed on the (rho, plan) LP: {res.message}")
    return float(-res.fun - cvec @ q)


def psi_conjugate(mdp: FiniteMDP, x: object, rho_E: object, cost: object) -> float:
    r"""The convex conjugate :math:`\psi^*(x) = \sup_c \langle c, x\rangle - \psi(c)` as one LP.

    **Derivation (LP duality).** Write :math:`\psi(c) + \langle c,\rho_E\rangle` as the LP of
    :func:`psi` with multipliers :math:`u` for :math:`T\mathbf 1 - \rho = 0`, :math:`v` for
    :math:`T^\top\mathbf 1 = \rho_E` and :math:`w` for :math:`M\rho = b`. Its dual is

    .. math::

        \psi(c) + \langle c,\rho_E\rangle = \min_{u, v, w}\ \langle v,\rho_E\rangle + \langle w, b\rangle
        \ \text{ s.t. }\ u = M^\top w - c\ (\rho\text{ free}),\quad u_i + v_j \ge -D_{ij}\ (T\ge0),

    i.e. :math:`\psi(c) = \min_{v,w} \langle v - c, \rho_E\rangle + \langle w, b\rangle` s.t.
    :math:`c_i - (M^\top w)_i - v_j \le D_{ij}`. Hence :math:`-\psi(c)` is a max over
    :math:`(v, w)` and the sup over :math:`c` merges into **one LP**

    .. math::

        \psi^*(x) = \sup_{c,\,v,\,w}\ \langle c, x + \rho_E\rangle - \langle v, \rho_E\rangle
        - \langle w, b\rangle \quad\text{s.t.}\quad c_i - (M^\top w)_i - v_j \le D_{ij}\ \ \forall i, j .

    Substituting :math:`g = c - M^\top w` (free) the objective is :math:`\langle g, p\rangle -
    \langle v, \rho_E\rangle + \langle w, Mp - b\rangle` with :math:`p = x + \rho_E`: it is
    unbounded in :math:`w` unless :math:`Mp = b`, unbounded in :math:`g_i \to -\infty` unless
    :math:`p \ge 0`, and otherwise it is the Kantorovich dual of :math:`W_d(p, \rho_E)`
    (potentials :math:`(g, -v)`). So

    .. math::

        \psi^*(x) = \begin{cases} W_d(x + \rho_E, \rho_E) & x + \rho_E \in \mathcal B \\
        +\infty & \text{otherwise,}\end{cases}

    which is Prop. 3.2 (:math:`\psi^*(\rho_\pi - \rho_E) = W_d(\rho_\pi,\rho_E)`) with the
    paper's :math:`f` extended by :math:`+\infty` off :math:`\bar{\mathcal B}` (that extension is
    what makes :math:`f^{**} = f` true). Only the closed form above is derived here; the LP is
    solved as written (HiGHS, :math:`2n + S` variables, :math:`n|\mathrm{supp}\,\rho_E|` rows),
    so the tests compare two independent computations. Membership of :math:`x + \rho_E` in
    :math:`\mathcal B` is decided by HiGHS's unboundedness detection (its feasibility and
    optimality tolerances are 1e-7): a flow residual well below that gives a finite value.

    Parameters
    ----------
    mdp : FiniteMDP; x : (S, A) array; rho_E : (S, A) probability array; cost : (n, n) ground
        cost (any non-negative matrix; for a non-metric cost the value is the OT cost).

    Returns
    -------
    float, ``math.inf`` when the LP is unbounded.
    """
    mdp = _check_mdp(mdp)
    xvec = _table(x, mdp, "x")
    q = _measure(rho_E, mdp, "rho_E")
    D = _cost(cost, mdp)
    n = q.size
    M, b = flow_constraints(mdp)
    J = np.flatnonzero(q > 0)  # v_j for j outside supp rho_E has zero weight and is free: drop
    m = J.size
    # variables z = [c (n), v (m), w (S)], constraint rows indexed (i, j) row-major
    ii = np.repeat(np.arange(n), m)
    jj = np.tile(np.arange(m), n)
    rows = np.arange(n * m)
    a_c = sp.csr_array((np.ones(n * m), (rows, ii)), shape=(n * m, n))
    a_v = sp.csr_array((-np.ones(n * m), (rows, jj)), shape=(n * m, m))
    a_w = sp.csr_array(-M.T[ii])  # -(M^T w)_i
    a_ub = sp.hstack([a_c, a_v, a_w]).tocsc()
    b_ub = D[:, J].ravel()
    obj = -np.concatenate([xvec + q, -q[J], -b])  # linprog minimises
    res = linprog(obj, A_ub=a_ub, b_ub=b_ub, bounds=(None, None), method="highs")
    if res.status == 3:
        return math.inf
    if res.status != 0:
        raise RuntimeError(f"psi_conjugate: HiGHS failed on the dual LP: {res.message}")
    return float(-res.fun)


# --------------------------------------------------------------------------------------------
# Prop. 3.1 / Eq. (claim): the exact entropy-regularised Wasserstein apprenticeship problem
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ApprenticeshipResult:
    r"""Result of :func:`wasserstein_apprenticeship`.

    Attributes
    ----------
    policy : (S, A) :math:`\pi^* = \pi_{\rho^*}`.
    occupancy : (S, A) :math:`\rho_{\pi^*}` (recomputed from ``policy``, exactly in
        :math:`\mathcal B`).
    reward : (S, A) saddle-point Kantorovich potential :math:`r^*`, centred so that
        :math:`\langle r^*, (\rho^* + \rho_E)/2\rangle = 0`.
    objective : float, optimal value :math:`-\lambda H(\pi^*) + W_d(\rho^*, \rho_E)` (solver).
    wasserstein : float, :math:`W_d(\rho^*, \rho_E)` (:math:`\langle D, T^*\rangle`).
    entropy : float, :math:`H(\pi^*)` (paper's normalisation).
    plan : (n, n) optimal transport plan :math:`T^*` (rows: policy, columns: expert).
    entropy_weight : float, :math:`\lambda`.
    """

    policy: np.ndarray
    occupancy: np.ndarray
    reward: np.ndarray
    objective: float
    wasserstein: float
    entropy: float
    plan: np.ndarray
    entropy_weight: float


def _entropy_term(cp, rho, S: int, A: int):
    """:math:`\\sum_{sa} \\mathrm{rel\\_entr}(\\rho_{sa}, \\sum_{a'}\\rho_{sa'}) = -(1-\\gamma) H`."""
    broadcast = sp.kron(sp.eye_array(S), np.ones((A, A))).tocsr()  # (E^T E), sparse
    rho_state = broadcast @ rho  # state marginal broadcast to every (s, a)
    return cp.sum(cp.rel_entr(rho, rho_state))


def wasserstein_apprenticeship(
    mdp: FiniteMDP,
    rho_E: object,
    cost: object,
    entropy_weight: float,
    *,
    solver: str = "CLARABEL",
) -> ApprenticeshipResult:
    r"""Exact solution of Eq. (claim): :math:`\arg\min_\pi -\lambda H(\pi) + W_d(\rho_\pi, \rho_E)`.

    Solved as one exponential-cone program in :math:`(\rho, T)` (cvxpy):

    .. math::

        \min_{\rho,\,T\ge 0}\ \frac{\lambda}{1-\gamma}\sum_{s,a}\mathrm{rel\_entr}\big(\rho_{sa},
        (E\rho)_s\big) + \langle D, T\rangle
        \quad\text{s.t.}\quad T\mathbf 1 = \rho\ [u],\quad T^\top\mathbf 1 = \rho_E\ [v],\quad
        M\rho = b\ [w].

    **The reward.** With the Lagrangian :math:`\mathcal L = -\lambda H(\rho) + \langle D,
    T\rangle + \langle u, T\mathbf 1 - \rho\rangle + \langle v, T^\top\mathbf 1 - \rho_E\rangle +
    \langle w, M\rho - b\rangle` (cvxpy's sign convention for equality duals), stationarity in
    :math:`\rho` reads :math:`\nabla(-\lambda H)(\rho^*) = u - M^\top w`, which is exactly the
    optimality condition of :math:`\min_{\rho\in\mathcal B} -\lambda H(\rho) - \langle u,
    \rho\rangle`: the policy is soft-optimal for the reward :math:`r^* = u` (temperature
    :math:`\lambda/(1-\gamma)`; :math:`\nabla(-\lambda H) = \frac{\lambda}{1-\gamma}\log\pi`,
    so :math:`r^* = \frac{\lambda}{1-\gamma}\log\pi^* + M^\top w` is :math:`\log\pi^*` up to
    potential shaping). Stationarity in :math:`T` gives :math:`-u_i - v_j \le D_{ij}` with
    equality on :math:`\mathrm{supp}\,T^*`, so :math:`(-r^*, -v)` is an optimal Kantorovich
    pair and, since every :math:`\rho^*_i > 0`, :math:`-r^*_i = \min_j D_{ij} + v_j`: for a
    metric :math:`D`, :math:`r^*` is 1-Lipschitz and :math:`W_d(\rho^*,\rho_E) = \langle r^*,
    \rho_E - \rho^*\rangle`. So :math:`(\rho^*, r^*)` is the saddle point of
    :math:`\min_\rho\max_{r\in\mathrm{Lip}_1} -\lambda H(\rho) + \langle r, \rho_E - \rho\rangle`
    and :math:`r^*` maximises :func:`apprenticeship_dual_value` (checked against
    :func:`adversarial_apprenticeship` and :func:`irl_psi`). Sign summary: primal in
    :math:`\rho` is :math:`-\lambda H + W`; the reward is the multiplier of the *policy*
    marginal, high on the expert; its negation is the GAIL-style cost :math:`c^*`.

    Parameters
    ----------
    mdp : FiniteMDP (S states, A actions, n = S * A); :math:`\mu_0 > 0` makes :math:`\rho^* > 0`.
    rho_E : (S, A) probability array (any measure, e.g. an empirical one).
    cost : (n, n) ground cost; a metric for the Lipschitz property of the reward.
    entropy_weight : float > 0, :math:`\lambda`.
    solver : cvxpy solver name with exponential-cone support (``"CLARABEL"``, ``"SCS"``).

    Returns
    -------
    ApprenticeshipResult. Sizes: :math:`n^2` plan variables; n = 15 solves in ~0.03 s, n = 60
    in ~0.15 s (CLARABEL, one core). For graph metrics on larger MDPs use
    :func:`wasserstein_apprenticeship_graph` (:math:`O(m)` flow variables).
    """
    import cvxpy as cp  # lazy: cvxpy takes about a second to import; only the convex solvers need it

    mdp = _check_mdp(mdp)
    lam = check_positive(entropy_weight, "entropy_weight")
    solver = check_cvxpy_solver(solver)
    q = _measure(rho_E, mdp, "rho_E")
    D = _cost(cost, mdp)
    S, A, n = mdp.n_states, mdp.n_actions, mdp.n_state_actions
    M, b = flow_constraints(mdp)
    J = np.flatnonzero(q > 0)
    rho = cp.Variable(n, nonneg=True)
    T = cp.Variable((n, J.size), nonneg=True)
    marg_pi = cp.sum(T, axis=1) == rho
    cons = [marg_pi, cp.sum(T, axis=0) == q[J], M @ rho == b]
    coef = lam / (1.0 - mdp.gamma)
    objective = coef * _entropy_term(cp, rho, S, A) + cp.sum(cp.multiply(D[:, J], T))
    prob = cp.Problem(cp.Minimize(objective), cons)
    _solve_cvxpy(
        prob, solver, "wasserstein_apprenticeship", lam=lam, gamma=mdp.gamma,
        scale=float(D.max()), scale_what="the largest cost",
    )
    rho_star = np.maximum(np.asarray(rho.value), 0.0).reshape(S, A)
    policy = policy_from_occupancy(rho_star)
    occ = occupancy_measure(mdp, policy)
    r = np.asarray(marg_pi.dual_value, dtype=float).ravel()
    r = r - float(r @ (0.5 * (occ.ravel() + q)))
    plan = np.zeros((n, n))
    plan[:, J] = np.maximum(np.asarray(T.value), 0.0)
    return ApprenticeshipResult(
        policy=policy,
        occupancy=occ,
        reward=r.reshape(S, A),
        objective=float(prob.value),
        wasserstein=float(np.sum(plan * D)),
        entropy=float(np.sum(occ * _neg_log_policy(policy)) / (1.0 - mdp.gamma)),
        plan=plan,
        entropy_weight=lam,
    )


def wasserstein_apprenticeship_graph(
    mdp: FiniteMDP,
    rho_E: object,
    graph: object,
    entropy_weight: float,
    *,
    weights: object | None = None,
    solver: str = "CLARABEL",
) -> ApprenticeshipResult:
    r"""Eq. (claim) for the shortest-path metric of a graph on :math:`\mathcal S\times\mathcal A`,
    with :math:`W_1` in Beckmann's minimum-cost-flow form (no :math:`n^2` plan).

    .. math::

        \min_{\rho,\,f}\ \frac{\lambda}{1-\gamma}\sum_{s,a}\mathrm{rel\_entr}\big(\rho_{sa},
        (E\rho)_s\big) + \sum_e w_e |f_e|
        \quad\text{s.t.}\quad B f = \rho_E - \rho\ [y],\quad M\rho = b,

    :math:`B` the node-edge incidence matrix (+1 at ``edges[e, 1]``, -1 at ``edges[e, 0]``), as
    in :func:`wail_ref.ot.wasserstein_graph`. Stationarity in :math:`f` gives
    :math:`|y_u - y_v| \le w_{uv}` on every edge (so :math:`-y` is 1-Lipschitz for the graph
    metric) and in :math:`\rho` gives :math:`\nabla(-\lambda H) = -y - M^\top w`: the reward is
    :math:`r^* = -y`, soft-optimal and a Kantorovich potential, exactly as in
    :func:`wasserstein_apprenticeship` (which it matches on
    :func:`wail_ref.costs.graph_shortest_path_cost`; tested). Variables: :math:`n + m`.

    Parameters
    ----------
    mdp : FiniteMDP (n = S * A nodes); rho_E : (S, A); graph : WeightedGraph, adjacency matrix
        or edge list (see :func:`wail_ref.costs.as_graph`), connected; entropy_weight : float > 0.

    Returns
    -------
    ApprenticeshipResult with ``plan`` = the (m,) optimal signed edge flow.
    """
    import cvxpy as cp  # lazy: cvxpy takes about a second to import; only the convex solvers need it

    mdp = _check_mdp(mdp)
    lam = check_positive(entropy_weight, "entropy_weight")
    solver = check_cvxpy_solver(solver)
    q = _measure(rho_E, mdp, "rho_E")
    S, A, n = mdp.n_states, mdp.n_actions, mdp.n_state_actions
    g = as_graph(graph, weights=weights, n_nodes=n)
    if g.n_nodes != n:
        raise ValueError(f"graph: has {g.n_nodes} nodes but the MDP has {n} state-actions")
    keep = g.edges[:, 0] != g.edges[:, 1]
    edges, w_e = g.edges[keep], g.weights[keep]
    m = edges.shape[0]
    cols = np.arange(m)
    inc = sp.csr_array(
        (np.concatenate([np.ones(m), -np.ones(m)]),
         (np.concatenate([edges[:, 1], edges[:, 0]]), np.concatenate([cols, cols]))),
        shape=(n, m),
    )
    M, b = flow_constraints(mdp, sparse=True)
    rho = cp.Variable(n, nonneg=True)
    f = cp.Variable(m)
    div = inc @ f == q - rho
    objective = lam / (1.0 - mdp.gamma) * _entropy_term(cp, rho, S, A) + w_e @ cp.abs(f)
    prob = cp.Problem(cp.Minimize(objective), [div, M @ rho == b])
    _solve_cvxpy(
        prob, solver, "wasserstein_apprenticeship_graph", lam=lam, gamma=mdp.gamma,
        scale=float(w_e.max()) if m else 0.0, scale_what="the longest edge",
    )
    policy = policy_from_occupancy(np.maximum(np.asarray(rho.value), 0.0).reshape(S, A))
    occ = occupancy_measure(mdp, policy)
    r = -np.asarray(div.dual_value, dtype=float).ravel()
    r = r - float(r @ (0.5 * (occ.ravel() + q)))
    flow = np.asarray(f.value, dtype=float)
    return ApprenticeshipResult(
        policy=policy,
        occupancy=occ,
        reward=r.reshape(S, A),
        objective=float(prob.value),
        wasserstein=float(w_e @ np.abs(flow)),
        entropy=float(np.sum(occ * _neg_log_policy(policy)) / (1.0 - mdp.gamma)),
        plan=flow,
        entropy_weight=lam,
    )


def apprenticeship_dual_value(
    mdp: FiniteMDP, reward: object, rho_E: object, entropy_weight: float
) -> float:
    r"""The adversarial (dual) function :math:`g(r) = \langle r, \rho_E\rangle - \max_\pi [\langle r,
    \rho_\pi\rangle + \lambda H(\pi)]`.

    .. math::

        \min_{\rho\in\mathcal B}\max_{r\in\mathrm{Lip}_1} -\lambda H(\rho) + \langle r, \rho_E - \rho\rangle
        = \max_{r\in\mathrm{Lip}_1} g(r),\qquad
        \nabla g(r) = \rho_E - \rho_{\pi_r},

    (Sion's minimax theorem; :math:`\pi_r` the soft-optimal policy, Danskin). :math:`g` is
    concave and :math:`g(r + k) = g(r)`. Weak duality: :math:`g(r) \le -\lambda H(\pi) +
    W_d(\rho_\pi,\rho_E)` for every 1-Lipschitz :math:`r` and every :math:`\pi`, which the tests
    use as a certified duality gap. Computed with :func:`soft_optimal_value`.
    """
    mdp = _check_mdp(mdp)
    q = _measure(rho_E, mdp, "rho_E")
    r = _table(reward, mdp, "reward")
    return float(r @ q - soft_optimal_value(mdp, r.reshape(mdp.n_states, mdp.n_actions), entropy_weight))


@dataclass(frozen=True)
class SaddlePointResult:
    r"""Result of :func:`adversarial_apprenticeship`.

    Attributes
    ----------
    reward : (S, A) maximiser :math:`r^*` of :math:`g` over 1-Lipschitz rewards (centred as in
        :class:`ApprenticeshipResult`).
    policy : (S, A) soft-optimal policy for ``reward`` (``soft_value_iteration``).
    occupancy : (S, A) its occupancy measure.
    value : float, :math:`\max g` (solver value).
    """

    reward: np.ndarray
    policy: np.ndarray
    occupancy: np.ndarray
    value: float


def _soft_bellman_constraint(cp, mdp: FiniteMDP, r_expr, V, alpha: float):
    r""":math:`V_s \ge \alpha\log\sum_a \exp((r_{sa} + \gamma P_{sa}^\top V)/\alpha)` for all s."""
    S, A = mdp.n_states, mdp.n_actions
    T = mdp.transition_matrix.toarray()
    Q = cp.reshape(r_expr + mdp.gamma * (T @ V), (S, A), order="C")
    return alpha * cp.log_sum_exp(Q / alpha, axis=1) <= V


def adversarial_apprenticeship(
    mdp: FiniteMDP,
    rho_E: object,
    cost: object,
    entropy_weight: float,
    *,
    solver: str = "CLARABEL",
) -> SaddlePointResult:
    r"""The adversarial route to Eq. (claim): :math:`\max_{r\in\mathrm{Lip}_1(D)} g(r)` (reward player).

    The soft-optimal value is the least supersolution of the soft Bellman equation,
    :math:`\mu_0^\top V^*_\alpha(r) = \min\{\mu_0^\top V : V \ge \mathcal T_\alpha^r V\}`, so

    .. math::

        \max_{r,\,V}\ \langle r, \rho_E\rangle - (1-\gamma)\,\mu_0^\top V
        \quad\text{s.t.}\quad V_s \ge \alpha\log\sum_a e^{(r_{sa} + \gamma P_{sa}^\top V)/\alpha},
        \quad r_i - r_j \le D_{ij}\ \ \forall i,j,\quad \textstyle\sum_i r_i = 0,

    one convex (log-sum-exp / exponential-cone) program, :math:`\alpha = \lambda/(1-\gamma)`. It
    shares no formulation with :func:`wasserstein_apprenticeship` (no occupancy, no plan): the
    two meet only through strong duality. The returned policy is recomputed by soft value
    iteration on the returned reward.

    Parameters
    ----------
    mdp : FiniteMDP; rho_E : (S, A) probability array; cost : (n, n) (a metric);
    entropy_weight : float > 0; solver : cvxpy solver with exponential cones.
    """
    import cvxpy as cp  # lazy: cvxpy takes about a second to import; only the convex solvers need it

    mdp = _check_mdp(mdp)
    lam = check_positive(entropy_weight, "entropy_weight")
    solver = check_cvxpy_solver(solver)
    q = _measure(rho_E, mdp, "rho_E")
    D = _cost(cost, mdp)
    S, A, n = mdp.n_states, mdp.n_actions, mdp.n_state_actions
    alpha = temperature_for(lam, mdp.gamma)
    r = cp.Variable(n)
    V = cp.Variable(S)
    off = ~np.eye(n, dtype=bool)
    ii, jj = np.nonzero(off)
    cons = [
        _soft_bellman_constraint(cp, mdp, r, V, alpha),
        r[ii] - r[jj] <= D[ii, jj],
        cp.sum(r) == 0,
    ]
    obj = r @ q - (1.0 - mdp.gamma) * (np.asarray(mdp.mu0) @ V)
    prob = cp.Problem(cp.Maximize(obj), cons)
    _solve_cvxpy(
        prob, solver, "adversarial_apprenticeship", lam=lam, gamma=mdp.gamma,
        scale=float(D.max()), scale_what="the largest cost",
    )
    r_val = np.asarray(r.value, dtype=float).reshape(S, A)
    pol = soft_value_iteration(mdp, r_val, alpha).policy
    occ = occupancy_measure(mdp, pol)
    r_val = r_val - float(r_val.ravel() @ (0.5 * (occ.ravel() + q)))
    return SaddlePointResult(reward=r_val, policy=pol, occupancy=occ, value=float(prob.value))


# --------------------------------------------------------------------------------------------
# Prop. 3.2: IRL_psi and RL o IRL_psi
# --------------------------------------------------------------------------------------------


def irl_psi_objective(
    mdp: FiniteMDP, c: object, rho_E: object, cost: object, entropy_weight: float = 1.0
) -> float:
    r"""The IRL objective of Eq. (GAIL_IRL) with the regulariser of Prop. 3.2.

    .. math::

        J(c) = -\psi(c) + \min_\pi\big(-\lambda H(\pi) + \langle c, \rho_\pi\rangle\big)
        - \langle c, \rho_E\rangle
        = \inf_{\rho\in\mathcal B}\big(W_d(\rho,\rho_E) - \langle c,\rho\rangle\big)
        + \min_\pi\big(-\lambda H(\pi) + \langle c,\rho_\pi\rangle\big),

    (the paper has :math:`\lambda = 1`). Computed from :func:`psi` (HiGHS LP) and
    :func:`soft_optimal_value` at reward :math:`-c`. Concave in :math:`c`, invariant under
    :math:`c \to c + M^\top w` (potential shaping, constants included) for every
    :math:`\rho_E`.
    """
    mdp = _check_mdp(mdp)
    cvec = _table(c, mdp, "c")
    q = _measure(rho_E, mdp, "rho_E")
    rl = -soft_optimal_value(mdp, -cvec.reshape(mdp.n_states, mdp.n_actions), entropy_weight)
    return float(-psi(mdp, c, rho_E, cost) + rl - cvec @ q)


@dataclass(frozen=True)
class IRLResult:
    r"""Result of :func:`irl_psi`.

    Attributes
    ----------
    cost : (S, A) a maximiser :math:`c^*` of :func:`irl_psi_objective` (unique only up to
        constants and potential shaping).
    value : float, :math:`J(c^*)` (solver value).
    policy : (S, A) :math:`\mathrm{RL}(c^*) = \arg\min_\pi -\lambda H(\pi) + \langle c^*,
        \rho_\pi\rangle` by soft value iteration on the reward :math:`-c^*`.
    occupancy : (S, A) its occupancy measure.
    """

    cost: np.ndarray
    value: float
    policy: np.ndarray
    occupancy: np.ndarray


def irl_psi(
    mdp: FiniteMDP,
    rho_E: object,
    cost: object,
    entropy_weight: float = 1.0,
    *,
    solver: str = "CLARABEL",
) -> IRLResult:
    r""":math:`\mathrm{IRL}_\psi(\pi_E)` of Prop. 3.2 and the policy :math:`\mathrm{RL}(\mathrm{IRL}_\psi(\pi_E))`.

    **How the concave maximisation is solved.** Both terms of :math:`J(c)` are minima that
    dualise into maxima: the LP dual of :func:`psi` (derived in :func:`psi_conjugate`) gives
    :math:`-\psi(c) - \langle c,\rho_E\rangle = \max_{v, w} -\langle v,\rho_E\rangle - \langle w,
    b\rangle` s.t. :math:`c_i - (M^\top w)_i - v_j \le D_{ij}`, and the soft-RL term is
    :math:`-(1-\gamma)\min\{\mu_0^\top V : V \ge \mathcal T_\alpha^{-c}V\}`. So

    .. math::

        \max_c J(c) = \max_{c, v, w, V}\ -\langle v,\rho_E\rangle - \langle w, b\rangle
        - (1-\gamma)\mu_0^\top V \ \text{ s.t. }\
        c_i - (M^\top w)_i - v_j \le D_{ij},\
        V_s \ge \alpha\log\sum_a e^{(-c_{sa} + \gamma P_{sa}^\top V)/\alpha},

    one convex program (cvxpy, exponential cones), :math:`\alpha = \lambda/(1-\gamma)`.
    :math:`J(c + M^\top w) = J(c)` for every :math:`w` (both infima are over
    :math:`\mathcal B`, where :math:`\langle M^\top w, \rho\rangle = \langle w, b\rangle`),
    constants included (:math:`M^\top\mathbf 1 = (1-\gamma)\mathbf 1`), so we impose
    :math:`Mc = 0` (:math:`c \perp` potential shaping) without loss; without it the
    interior-point iterates drift along the shaping directions (observed: costs so large that
    soft value iteration on them never met its tolerance). Its supergradient
    view: :math:`\partial J(c) \ni \rho_{\mathrm{RL}(c)} - \hat\rho(c)` with :math:`\hat\rho(c)`
    the maximiser inside :math:`\psi(c)`, so at the optimum the learner's and the "Wasserstein
    projection" occupancies coincide. Prop. 3.2 predicts :math:`\mathrm{RL}(c^*) =` the solution
    of :func:`wasserstein_apprenticeship` (tested).

    Parameters
    ----------
    mdp : FiniteMDP; rho_E : (S, A) probability array; cost : (n, n) ground cost;
    entropy_weight : float > 0 (the paper's Eq. (GAIL_IRL) has 1); solver : cvxpy solver.
    """
    import cvxpy as cp  # lazy: cvxpy takes about a second to import; only the convex solvers need it

    mdp = _check_mdp(mdp)
    lam = check_positive(entropy_weight, "entropy_weight")
    solver = check_cvxpy_solver(solver)
    q = _measure(rho_E, mdp, "rho_E")
    D = _cost(cost, mdp)
    S, A, n = mdp.n_states, mdp.n_actions, mdp.n_state_actions
    alpha = temperature_for(lam, mdp.gamma)
    M, b = flow_constraints(mdp)
    J = np.flatnonzero(q > 0)
    c = cp.Variable(n)
    v = cp.Variable(J.size)
    w = cp.Variable(S)
    V = cp.Variable(S)
    g = c - M.T @ w
    cons = [
        cp.reshape(g, (n, 1), order="C") - cp.reshape(v, (1, J.size), order="C") <= D[:, J],
        _soft_bellman_constraint(cp, mdp, -c, V, alpha),
        M @ c == 0,  # fixes the shaping (and constant) freedom of J, see the docstring
    ]
    obj = -(v @ q[J]) - w @ b - (1.0 - mdp.gamma) * (np.asarray(mdp.mu0) @ V)
    prob = cp.Problem(cp.Maximize(obj), cons)
    _solve_cvxpy(
        prob, solver, "irl_psi", lam=lam, gamma=mdp.gamma, scale=float(D.max()),
        scale_what="the largest cost",
    )
    c_val = np.asarray(c.value, dtype=float).reshape(S, A)
    pol = soft_value_iteration(mdp, -c_val, alpha).policy
    return IRLResult(
        cost=c_val, value=float(prob.value), policy=pol, occupancy=occupancy_measure(mdp, pol)
    )


# --------------------------------------------------------------------------------------------
# Sec. 3, "Relation to GAIL": OT with a constant ground cost
# --------------------------------------------------------------------------------------------


def jensen_shannon(p: object, q: object) -> float:
    r"""Jensen–Shannon divergence (natural log) :math:`\mathrm{JS}(p, q) = \tfrac12 \mathrm{KL}(p\|m) +
    \tfrac12\mathrm{KL}(q\|m)`, :math:`m = (p+q)/2`, in :math:`[0, \log 2]`.

    Parameters
    ----------
    p, q : probability arrays of the same shape (sum to 1, tolerance 1e-8).
    """
    a = as_probability_array(p, "p")
    b = as_probability_array(q, "q")
    if a.shape != b.shape:
        raise ValueError(f"q: expected the shape of p {a.shape}, got {b.shape}")
    m = 0.5 * (a + b)
    kl_a = np.sum(a[a > 0] * np.log(a[a > 0] / m[a > 0]))
    kl_b = np.sum(b[b > 0] * np.log(b[b > 0] / m[b > 0]))
    return float(0.5 * (kl_a + kl_b))


def gail_discriminator(rho_pi: object, rho_E: object) -> np.ndarray:
    r"""The optimal GAIL discriminator :math:`D^* = \rho_\pi / (\rho_\pi + \rho_E)` (pointwise).

    It maximises :func:`gail_objective`: the integrand :math:`\rho_E\log(1-D) + \rho_\pi\log D`
    is concave in :math:`D` with stationary point :math:`D^*`. Entries outside
    :math:`\mathrm{supp}(\rho_\pi + \rho_E)` are set to :math:`1/2` (they carry no mass).

    Parameters
    ----------
    rho_pi, rho_E : probability arrays of the same shape.

    Returns
    -------
    ndarray of that shape, values in [0, 1].
    """
    p = as_probability_array(rho_pi, "rho_pi")
    q = as_probability_array(rho_E, "rho_E")
    if p.shape != q.shape:
        raise ValueError(f"rho_E: expected the shape of rho_pi {p.shape}, got {q.shape}")
    s = p + q
    out = np.full(p.shape, 0.5)
    pos = s > 0
    out[pos] = p[pos] / s[pos]
    return out


def gail_objective(discriminator: object, rho_pi: object, rho_E: object) -> float:
    r"""GAIL's inner objective, the OT dual of Eq. (ot_IRL) at :math:`(f, g) = (\log(1-D), \log D)`.

    .. math::

        \mathbb E_{\rho_E}[\log(1 - D)] + \mathbb E_{\rho_\pi}[\log D]
        \;\le\; \max_D(\cdot) = 2\,\mathrm{JS}(\rho_\pi,\rho_E) - \log 4 \;\le\; 0 .

    With a constant ground cost :math:`d \equiv \kappa \ge 0` the constraint
    :math:`f(y) + g(x) = \log(1-D(y)) + \log D(x) \le 0 \le \kappa` always holds, which is the
    paper's "recovers GAIL" remark; note however that the OT value with a constant cost is
    :math:`\kappa` (every coupling costs :math:`\kappa`), not GAIL's maximum: GAIL's objective
    is the OT dual restricted to that parametrised family of potentials.

    Parameters
    ----------
    discriminator : array in (0, 1) where the measures have mass; rho_pi, rho_E : probability
        arrays of its shape. Terms with zero mass count as 0.
    """
    p = as_probability_array(rho_pi, "rho_pi")
    q = as_probability_array(rho_E, "rho_E")
    Dm = as_finite_array(discriminator, "discriminator", shape=p.shape)
    if q.shape != p.shape:
        raise ValueError(f"rho_E: expected the shape of rho_pi {p.shape}, got {q.shape}")
    if np.any((Dm <= 0) & (p > 0)) or np.any((Dm >= 1) & (q > 0)) or Dm.min() < 0 or Dm.max() > 1:
        raise ValueError("discriminator: values must lie in [0, 1], in (0, 1] where rho_pi > 0 "
                         "and in [0, 1) where rho_E > 0")
    total = 0.0
    if np.any(q > 0):
        total += float(np.sum(q[q > 0] * np.log1p(-Dm[q > 0])))
    if np.any(p > 0):
        total += float(np.sum(p[p > 0] * np.log(Dm[p > 0])))
    return total


@dataclass(frozen=True)
class GAILResult:
    r"""Result of :func:`gail_apprenticeship`.

    Attributes
    ----------
    policy, occupancy : (S, A) the GAIL optimum :math:`\pi_G`, :math:`\rho_G`.
    discriminator : (S, A) :math:`D^* = \rho_G/(\rho_G + \rho_E)`.
    cost : (S, A) GAIL's final cost :math:`\log D^*` (reward :math:`-\log D^*`).
    objective : float, :math:`-\lambda H(\pi_G) + 2\,\mathrm{JS}(\rho_G,\rho_E) - \log 4`.
    """

    policy: np.ndarray
    occupancy: np.ndarray
    discriminator: np.ndarray
    cost: np.ndarray
    objective: float


def gail_apprenticeship(
    mdp: FiniteMDP, rho_E: object, entropy_weight: float, *, solver: str = "CLARABEL"
) -> GAILResult:
    r"""Exact GAIL optimum :math:`\min_\pi -\lambda H(\pi) + \max_D \mathbb E_\pi[\log D] +
    \mathbb E_{\pi_E}[\log(1-D)]` (Ho & Ermon 2016, Eq. (GAIL_Prop32) with :math:`\psi_{GA}`).

    With :math:`D^*` substituted the inner max is
    :math:`\sum \mathrm{rel\_entr}(\rho_E, \rho+\rho_E) + \mathrm{rel\_entr}(\rho, \rho+\rho_E)`
    :math:`= 2\,\mathrm{JS} - \log 4`, convex in :math:`\rho`, so the problem is one
    exponential-cone program over :math:`\rho\in\mathcal B`. By the envelope theorem
    :math:`\partial_\rho (2\mathrm{JS} - \log 4) = \log D^*`, so :math:`\pi_G` is soft-optimal
    for the reward :math:`-\log D^*` at temperature :math:`\lambda/(1-\gamma)` (tested). When
    :math:`\rho_G \to \rho_E` (:math:`\lambda \to 0`, representable expert) :math:`D^* \to 1/2`
    on the support and the cost becomes the constant :math:`-\log 2`.

    Parameters
    ----------
    mdp : FiniteMDP; rho_E : (S, A) probability array; entropy_weight : float > 0.
    """
    import cvxpy as cp  # lazy: cvxpy takes about a second to import; only the convex solvers need it

    mdp = _check_mdp(mdp)
    lam = check_positive(entropy_weight, "entropy_weight")
    solver = check_cvxpy_solver(solver)
    q = _measure(rho_E, mdp, "rho_E")
    S, A, n = mdp.n_states, mdp.n_actions, mdp.n_state_actions
    M, b = flow_constraints(mdp)
    rho = cp.Variable(n, nonneg=True)
    js = cp.sum(cp.rel_entr(q, rho + q)) + cp.sum(cp.rel_entr(rho, rho + q))
    obj = lam / (1.0 - mdp.gamma) * _entropy_term(cp, rho, S, A) + js
    prob = cp.Problem(cp.Minimize(obj), [M @ rho == b])
    _solve_cvxpy(
        prob, solver, "gail_apprenticeship", lam=lam, gamma=mdp.gamma, scale=math.log(2.0),
        scale_what="the largest Jensen-Shannon divergence, log 2",
    )
    rho_star = np.maximum(np.asarray(rho.value), 0.0).reshape(S, A)
    pol = policy_from_occupancy(rho_star)
    occ = occupancy_measure(mdp, pol)
    disc = gail_discriminator(occ, q.reshape(S, A))
    with np.errstate(divide="ignore"):
        cost_g = np.log(disc)
    return GAILResult(pol, occ, disc, cost_g, float(prob.value))
