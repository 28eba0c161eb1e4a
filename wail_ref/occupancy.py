r"""Occupancy measures and the Bellman flow (paper Sec. 2, Prop. 2.1 after Syed et al. 2008).

The restart chain :math:`M_\pi` starts at :math:`s \sim \mu_0`, plays :math:`a \sim \pi(\cdot|s)`,
then restarts with probability :math:`1-\gamma` or moves to :math:`s' \sim p(\cdot|s,a)`. Its
stationary distribution on :math:`\mathcal S\times\mathcal A` is the occupancy measure

.. math::
    \rho_\pi(s, a) = (1-\gamma)\,\pi(a\mid s) \sum_{t\ge 0} \gamma^t\, \mathbb P[S_t = s],

a probability measure, and the set :math:`\mathcal B` of such measures is cut out by the
Bellman flow equation

.. math::
    \sum_{a'} \rho(s', a') = (1-\gamma)\,\mu_0(s') + \gamma \sum_{s, a} p(s'\mid s, a)\,\rho(s, a),
    \qquad \rho \ge 0.

Everything is computed from the flow equation, never by simulation: by a sparse LU
factorisation up to 500 states, and above iteratively on the same sparse system (Neumann
series, handing over to BiCGSTAB when it contracts slowly) with a checked :math:`\ell_1`
residual (:math:`\lVert\rho - \rho_\pi\rVert_1 \le 10^{-12}` up to the double-precision floor
of :func:`state_occupancy`), which scales to :math:`10^6` states. The samplers exist only to give
tests and tutorials an independent Monte-Carlo route.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from wail_ref._validation import (
    as_finite_array,
    as_index_array,
    as_policy,
    as_reward,
    check_gamma,
    check_int,
    check_memory,
    check_nonnegative,
    check_positive,
    check_seed,
    readonly,
)
from wail_ref.mdp import FiniteMDP

__all__ = [
    "Trajectories",
    "bellman_flow_residual",
    "causal_entropy",
    "empirical_occupancy",
    "expected_return",
    "in_bellman_polytope",
    "occupancy_measure",
    "policy_from_occupancy",
    "policy_matrix",
    "sample_restart_chain",
    "sample_trajectories",
    "state_occupancy",
    "visit_frequencies",
]


def _check_mdp(mdp: object) -> FiniteMDP:
    if not isinstance(mdp, FiniteMDP):
        raise ValueError(f"mdp: expected a wail_ref.FiniteMDP, got {type(mdp).__name__}")
    return mdp


def _policy_weights(pi: np.ndarray) -> sp.csr_array:
    """:math:`\\Pi` of a validated (S, A) policy, built directly in CSR (no COO pass, no sort)."""
    S, A = pi.shape
    idx = np.int32 if S * A < np.iinfo(np.int32).max else np.int64
    return sp.csr_array(
        (pi.ravel(), np.arange(S * A, dtype=idx), np.arange(0, S * A + 1, A, dtype=idx)),
        shape=(S, S * A),
    )


def policy_matrix(mdp: FiniteMDP, policy: np.ndarray) -> sp.csr_array:
    r"""The sparse (S, S * A) matrix :math:`\Pi` with :math:`\Pi[s, sA + a] = \pi(a\mid s)`.

    Then :math:`P_\pi = \Pi\,T` is the state transition matrix of :math:`\pi`, where
    :math:`T` = ``mdp.transition_matrix`` is (S * A, S).
    """
    pi = as_policy(policy, mdp.n_states, mdp.n_actions)
    return _policy_weights(np.array(pi, copy=True))


#: :math:`P_\pi` is formed by the sparse product :math:`\Pi\,T` (which merges the entries that
#: several actions send to the same next state) when a sample of states shows at least this
#: fraction of T's entries to be such duplicates; otherwise :math:`P_\pi` keeps T's entries.
MERGE_MIN_DUPLICATE_FRACTION = 0.25


def _duplicate_fraction(T: sp.csr_array, S: int, A: int, n_sample: int = 1024) -> float:
    """Fraction of T's entries of evenly spaced sample states that repeat a next state of s."""
    states = np.unique(np.linspace(0, S - 1, min(S, n_sample)).astype(np.int64))
    start, stop = T.indptr[states * A], T.indptr[(states + 1) * A]
    lens = (stop - start).astype(np.int64)
    total = int(lens.sum())
    if total == 0:
        return 0.0
    pos = np.repeat(start - np.cumsum(lens) + lens, lens) + np.arange(total)
    keys = np.repeat(np.arange(states.size, dtype=np.int64), lens) * S + T.indices[pos]
    return 1.0 - np.unique(keys).size / total


def _policy_transitions(mdp: FiniteMDP, pi: np.ndarray) -> sp.csr_array:
    r""":math:`P_\pi = \Pi\,T`, (S, S) CSR, for a validated policy (the matrix the solvers use).

    Row s of :math:`P_\pi` is rows :math:`sA, \dots, sA + A - 1` of T scaled by
    :math:`\pi(a\mid s)`: T's own ``indices`` with ``indptr[::A]`` and one elementwise product,
    O(nnz) and no sparse product. A next state reached by several actions is then stored once
    per action; sparse products sum such duplicates. When they are many (a gridworld has 16
    entries per state for 4-5 distinct next states) the sparse product :math:`\Pi\,T` merges
    them first (4x fewer entries for every later product); for a random (Garnet) MDP there is
    nothing to merge and that product is what dominated (measured at S = 10^6: 1.9 s against
    0.16 s for the direct build; ``benchmarks/results/occupancy.json`` has the solve times).
    """
    T = mdp.transition_matrix
    S, A = mdp.n_states, mdp.n_actions
    if _duplicate_fraction(T, S, A) >= MERGE_MIN_DUPLICATE_FRACTION:
        return sp.csr_array(_policy_weights(pi) @ T)
    data = T.data * np.repeat(pi.ravel(), np.diff(T.indptr))
    return sp.csr_array((data, T.indices, T.indptr[::A].copy()), shape=(S, S))


#: Above this many states the flow equation is solved iteratively instead of by sparse LU
#: (measured in ``benchmarks/results/occupancy.json``: the LU of a 1000-state Garnet already
#: costs 17x power iteration, and a 10^4-state Garnet did not finish in 10 minutes: the LU of a
#: random sparse graph fills in catastrophically, so no direct method scales to Garnet).
DIRECT_SOLVE_MAX_STATES = 500

#: Every iterative solve stops at :math:`\lVert (I-\gamma X)x - b\rVert_1 \le` this
#: :math:`\times\,\lVert b\rVert_1` (checked in :math:`\ell_1`, whatever norm the method uses).
ITERATIVE_L1_RTOL = 1e-12

#: ``"hybrid"`` (what :func:`state_occupancy` uses above :data:`DIRECT_SOLVE_MAX_STATES`) runs
#: power iteration while every step shrinks the l1 residual by at least this factor and then
#: hands its iterate to BiCGSTAB. Measured rates: Garnet 0.31-0.33 for every step (power
#: iteration it stays: 28 products at S = 10^6, one matrix pass each, against 31 for BiCGSTAB);
#: gridworld 0.43, 0.56, ... rising to 0.9 (BiCGSTAB takes over at the third step).
HYBRID_MAX_POWER_RATE = 0.5

#: Power iteration counts as stagnant after this many steps without a new smallest residual.
STALL_STEPS = 100

_SOLVERS = ("auto", "lu", "power", "gmres", "bicgstab")


@dataclass
class _L1Target:
    r"""When an iterate x of :math:`(I - \gamma X)x = b` is accepted (l1 residual ``r1``).

    ``tau`` :math:`= 10^{-12}\lVert b\rVert_1` always suffices. A residual above it is accepted
    only if the iteration has stagnated *and* ``r1`` is below :meth:`floor`, four times the
    standard rounding bound :math:`(k+2)\,\epsilon\,(\lVert b\rVert_1 + (1+\gamma)\lVert
    x\rVert_1)` (k = longest row of X) on computing the residual itself: near it the computed
    residual says nothing more. (Example: a deterministic policy on a walled 50x50 gridworld at
    :math:`\gamma = 0.999`, where tau = 1e-15: BiCGSTAB stagnates at ~3e-15, about this
    bound, and power iteration at 5e-14, where rounding errors resonate with the eigenvalue
    :math:`-\gamma` of a 2-cycle.)
    """

    X: sp.sparray
    b1: float
    gamma: float
    _k: int | None = None

    @property
    def tau(self) -> float:
        return max(ITERATIVE_L1_RTOL * self.b1, 1e-300)

    def floor(self, x: np.ndarray) -> float:
        if self._k is None:
            X = self.X
            if X.nnz == 0:
                self._k = 0
            elif X.format == "csr":
                self._k = int(np.diff(X.indptr).max())
            else:  # csc: the rows are the entries of .indices
                self._k = int(np.bincount(X.indices, minlength=X.shape[0]).max())
        eps = float(np.finfo(np.float64).eps)
        return 4.0 * (self._k + 2) * eps * (self.b1 + (1.0 + self.gamma) * float(np.abs(x).sum()))


def _power(
    X: sp.sparray,
    b: np.ndarray,
    gamma: float,
    x: np.ndarray,
    target: _L1Target,
    give_up_rate: float | None = None,
) -> tuple[np.ndarray, bool]:
    """Neumann iteration from ``x`` until the l1 change (= residual of x) meets ``target``.

    Returns ``(x, True)`` when converged, ``(x, False)`` when it stagnates above the round-off
    floor (:data:`STALL_STEPS` steps without a new smallest residual) or, with
    ``give_up_rate``, as soon as one step shrinks the l1 residual by less than that factor (a
    Krylov method is then faster).
    """
    x = np.array(x, dtype=np.float64, copy=True)
    tau = target.tau
    prev = best = np.inf
    stall = 0
    for _ in range(100_000):
        x_new = X @ x
        x_new *= gamma
        x_new += b
        change = x_new - x
        x = x_new
        r1 = float(np.abs(change).sum())
        if r1 <= tau:
            return x, True
        if give_up_rate is not None and r1 > give_up_rate * prev:
            return x, False
        prev = r1
        if r1 < best:
            best, stall = r1, 0
        else:
            stall += 1
            if stall >= STALL_STEPS:
                return x, r1 <= target.floor(x)
    raise RuntimeError("power iteration did not converge in 100000 steps")


def _krylov(
    method: str,
    X: sp.sparray,
    b: np.ndarray,
    gamma: float,
    x: np.ndarray,
    target: _L1Target,
) -> np.ndarray:
    """scipy's BiCGSTAB/GMRES on v -> v - gamma X v until the l1 residual meets ``target``.

    BiCGSTAB gets the polynomial preconditioner I + gamma X; GMRES runs unpreconditioned.
    """
    n = b.shape[0]
    x = np.array(x, dtype=np.float64, copy=True)
    tau = target.tau

    def apply(v: np.ndarray) -> np.ndarray:
        y = X @ v
        y *= -gamma
        y += v
        return y

    def neumann(v: np.ndarray) -> np.ndarray:
        y = X @ v
        y *= gamma
        y += v
        return y

    op = spla.LinearOperator((n, n), matvec=apply, dtype=np.float64)
    # BiCGSTAB is preconditioned (on the right, so it still monitors the true residual) by the
    # first two Neumann terms I + gamma X of (I - gamma X)^{-1}: the same number of products
    # with X (86 for the 10^6-state gridworld) in half the iterations, hence half of BiCGSTAB's
    # ~20 vector operations per iteration, which cost as much as the products there (-25 % time).
    prec = spla.LinearOperator((n, n), matvec=neumann, dtype=np.float64)
    r = b - apply(x)
    r1 = float(np.abs(r).sum())
    for _ in range(4):
        if r1 <= tau:
            return x
        # The method stops on ||r||_2; translate the l1 target with the l1/l2 ratio of the
        # current residual (in [1, sqrt(n)]) and a factor 1/2, then check the l1 norm itself.
        atol = 0.5 * tau * float(np.linalg.norm(r)) / r1
        if method == "bicgstab":
            x_new, _ = spla.bicgstab(op, b, x0=x, rtol=0.0, atol=atol, M=prec, maxiter=2000)
        else:
            x_new, _ = spla.gmres(op, b, x0=x, rtol=0.0, atol=atol, restart=50, maxiter=200)
        r_new = b - apply(x_new)
        r1_new = float(np.abs(r_new).sum())
        if not r1_new < r1:  # breakdown or stagnation: keep the better iterate
            if r1 <= target.floor(x):
                return x
            break
        x, r, r1 = x_new, r_new, r1_new
    if r1 <= tau:
        return x
    # Fallback: the Neumann contraction (rate gamma in l1 for ||X||_1 <= 1) from the best iterate.
    x, done = _power(X, b, gamma, x, target)
    if not done:
        raise RuntimeError(
            f"{method} and power iteration stagnated above the l1 residual target "
            f"{tau:.1e} and the round-off floor {target.floor(x):.1e}; use solver='lu'"
        )
    return x


def _solve(
    X: sp.sparray,
    b: np.ndarray,
    gamma: float,
    solver: str = "auto",
    x0: np.ndarray | None = None,
) -> np.ndarray:
    r"""Solve :math:`(I - \gamma X)\,x = b` for a sparse (sub)stochastic X or its transpose.

    X is used as given (a CSC view such as ``P.T`` is applied as is: converting the transpose of
    a 10^6-state Garnet's :math:`P_\pi` to CSR alone costs ~4.5 s of CPU).

    ``"lu"``: sparse LU (SuperLU, COLAMD ordering) — exact to round-off, and fast while the fill-in
    stays small (any MDP up to ~10^3 states, gridworlds up to ~10^4); the LU of a random
    (Garnet) graph fills in catastrophically (a 10^4-state Garnet did not finish in 10 minutes).
    ``"power"``: the Neumann series :math:`x_{k+1} = b + \gamma X x_k` from ``x0`` (default b),
    a contraction with rate :math:`\gamma` (rate :math:`\gamma|\lambda_2|` on the error when
    ``x0`` has the exact total mass, see :func:`state_occupancy`); if rounding makes it stagnate
    above the target (seen at :math:`\gamma = 0.999`) BiCGSTAB continues from its iterate.
    ``"bicgstab"`` / ``"gmres"``: scipy's Krylov solvers (GMRES restarted every 50) on the
    operator :math:`v \mapsto v - \gamma X v`, warm-started at ``x0`` (BiCGSTAB right-preconditioned
    by the two-term Neumann polynomial :math:`I + \gamma X`); their :math:`\ell_2` stopping
    tolerance is derived from the :math:`\ell_1` target and the :math:`\ell_1` residual is then
    checked (up to 4 warm-started rounds, then power iteration from the best iterate; if that
    stagnates too, ``RuntimeError``).
    ``"hybrid"``: power iteration while each step shrinks the :math:`\ell_1` residual by at least
    :data:`HYBRID_MAX_POWER_RATE`, then BiCGSTAB from its iterate.

    Every iterative route returns x with :math:`\lVert(I-\gamma X)x-b\rVert_1 \le \tau =
    10^{-12}\lVert b\rVert_1` (:data:`ITERATIVE_L1_RTOL`) or raises — except that an iteration
    that has stagnated below four times the rounding bound of the residual itself,
    :math:`4(k+2)\,\epsilon\,(\lVert b\rVert_1 + (1+\gamma)\lVert x\rVert_1)` with k the
    longest row of X (:class:`_L1Target`), stops there. For :math:`X = P_\pi^\top`
    (:math:`\lVert X\rVert_1 \le 1`) the error is at most the residual over :math:`1-\gamma`:
    :math:`\lVert x - x^*\rVert_1 \le \lVert r\rVert_1/(1-\gamma)`.
    ``"auto"`` (the rule :mod:`wail_ref.planning` uses): LU up to
    :data:`DIRECT_SOLVE_MAX_STATES` states, else power iteration for :math:`\gamma \le 0.95` and
    GMRES above; :func:`state_occupancy` uses ``"hybrid"`` instead.
    """
    if solver not in (*_SOLVERS, "hybrid"):
        raise ValueError(
            f"solver: expected 'auto', 'lu', 'power', 'gmres' or 'bicgstab', got {solver!r}"
        )
    n = X.shape[0]
    if X.format not in ("csr", "csc"):
        X = sp.csr_array(X)
    if solver == "auto":
        if n <= DIRECT_SOLVE_MAX_STATES:
            solver = "lu"
        else:
            solver = "power" if gamma <= 0.95 else "gmres"
    if solver == "lu":
        M = sp.csc_array(sp.identity(n, format="csc") - gamma * sp.csc_array(X))
        return np.asarray(spla.spsolve(M, b))
    target = _L1Target(X, float(np.abs(b).sum()), gamma)
    x = b if x0 is None else np.asarray(x0, dtype=np.float64)
    if solver == "power":
        x, done = _power(X, b, gamma, x, target)
        if done:
            return x
        solver = "bicgstab"  # stagnated above the round-off floor: BiCGSTAB from its iterate
    if solver == "hybrid":
        x, done = _power(X, b, gamma, x, target, give_up_rate=HYBRID_MAX_POWER_RATE)
        if done:
            return x
        solver = "bicgstab"
    return _krylov(solver, X, b, gamma, x, target)


def _state_occupancy(mdp: FiniteMDP, pi: np.ndarray, solver: str) -> np.ndarray:
    """:func:`state_occupancy` for a validated (S, A) policy."""
    if solver not in _SOLVERS:
        raise ValueError(
            f"solver: expected 'auto', 'lu', 'power', 'gmres' or 'bicgstab', got {solver!r}"
        )
    if solver == "auto":
        solver = "lu" if mdp.n_states <= DIRECT_SOLVE_MAX_STATES else "hybrid"
    P_pi = _policy_transitions(mdp, pi)
    mu0 = np.asarray(mdp.mu0)
    # Start at mu0: it has the exact total mass 1 = sum(d), so the error has no component on
    # the Perron direction (which decays only like gamma^k) and power iteration contracts it
    # like gamma |lambda_2(P_pi)| (28 instead of 263 products for the 10^6-state Garnet).
    d = _solve(P_pi.T, (1.0 - mdp.gamma) * mu0, mdp.gamma, solver, x0=mu0)
    # The exact d is >= 0; round-off (LU) or the 1e-12 solve error can leave tiny negative
    # entries: clipping them moves d towards the exact d, so the l1 error bound still holds.
    return np.clip(d, 0.0, None)


def state_occupancy(mdp: FiniteMDP, policy: np.ndarray, solver: str = "auto") -> np.ndarray:
    r"""Normalised discounted state visitation :math:`d_\pi(s) = \sum_a \rho_\pi(s, a)`.

    .. math::
        d_\pi = (1-\gamma)\,(I - \gamma P_\pi^\top)^{-1} \mu_0,
        \qquad P_\pi[s, s'] = \sum_a \pi(a\mid s)\, p(s'\mid s, a).

    Up to :data:`DIRECT_SOLVE_MAX_STATES` states by sparse LU (exact to round-off); above,
    iteratively from :math:`\mu_0` (power iteration, handing over to BiCGSTAB when it contracts
    the residual by less than :data:`HYBRID_MAX_POWER_RATE` per step; :func:`_solve`), with
    :math:`\lVert d - d_\pi\rVert_1 \le 10^{-12}` (the :math:`\ell_1` flow residual is at most
    :math:`10^{-12}(1-\gamma)`), hence :math:`|\sum_s d(s) - 1| \le 10^{-12}`. Only an
    iteration stagnating at the double-precision floor stops above that flow residual, at most
    :math:`8(k+2)\epsilon` (k the most stored transitions into one state; error
    :math:`\le 8(k+2)\epsilon/(1-\gamma)`, still below :math:`10^{-12}` unless
    :math:`(k+2)/(1-\gamma) > 560`: large :math:`\gamma`, or many states funnelled into one).

    Parameters
    ----------
    mdp : FiniteMDP with S states
    policy : (S, A) array, rows summing to 1
    solver : ``"auto"`` (LU up to 500 states, else power iteration / BiCGSTAB as above),
        ``"lu"``, ``"power"``, ``"gmres"`` or ``"bicgstab"`` (see :func:`_solve`; every
        iterative one meets the same :math:`\ell_1` bound)

    Returns
    -------
    d : (S,) array, non-negative, sums to 1.
    """
    mdp = _check_mdp(mdp)
    pi = as_policy(policy, mdp.n_states, mdp.n_actions)
    return _state_occupancy(mdp, pi, solver)


def occupancy_measure(mdp: FiniteMDP, policy: np.ndarray, solver: str = "auto") -> np.ndarray:
    r"""Occupancy measure :math:`\rho_\pi` of ``policy`` (paper Sec. 2), by the Bellman flow.

    .. math::
        \rho_\pi(s, a) = \pi(a\mid s)\, d_\pi(s), \qquad
        d_\pi = (1-\gamma)\,(I - \gamma P_\pi^\top)^{-1}\mu_0,

    solved with a sparse LU factorisation of :math:`I - \gamma P_\pi^\top` (never by
    simulating), or for more than 500 states iteratively on the same sparse system (power
    iteration from :math:`\mu_0`, BiCGSTAB once that contracts slowly, :math:`\ell_1` residual
    checked; see :func:`state_occupancy` and :func:`_solve`), so it scales to
    :math:`S \sim 10^6`. Iterative results satisfy :math:`\lVert\rho - \rho_\pi\rVert_1 \le
    10^{-12}` (up to the double-precision floor described in :func:`state_occupancy`).

    Parameters
    ----------
    mdp : FiniteMDP
    policy : (S, A) array, ``policy[s, a] = pi(a|s)``, rows summing to 1
    solver : ``"auto"`` (LU up to 500 states, then power iteration / BiCGSTAB), ``"lu"``,
        ``"power"``, ``"gmres"`` or ``"bicgstab"``

    Returns
    -------
    rho : (S, A) array, non-negative, sums to 1, in :math:`\mathcal B` (flow residual ~1e-12).
    """
    mdp = _check_mdp(mdp)
    pi = as_policy(policy, mdp.n_states, mdp.n_actions)
    d = _state_occupancy(mdp, pi, solver)
    return d[:, None] * pi


def bellman_flow_residual(mdp: FiniteMDP, rho: np.ndarray) -> np.ndarray:
    r"""Residual of the Bellman flow equation for a measure ``rho`` on S x A.

    .. math::
        e(s') = \sum_{a'} \rho(s', a') - (1-\gamma)\,\mu_0(s')
                - \gamma \sum_{s, a} p(s'\mid s, a)\,\rho(s, a).

    Parameters
    ----------
    mdp : FiniteMDP
    rho : (S, A) array (any finite array; the sign of entries is not checked here)

    Returns
    -------
    residual : (S,) array; zero iff ``rho`` satisfies the flow equation.
    """
    mdp = _check_mdp(mdp)
    S, A = mdp.n_states, mdp.n_actions
    r = as_finite_array(rho, "rho", shape=(S, A))
    inflow = mdp.transition_matrix.T @ r.ravel()
    return r.sum(axis=1) - (1.0 - mdp.gamma) * np.asarray(mdp.mu0) - mdp.gamma * inflow


def in_bellman_polytope(mdp: FiniteMDP, rho: np.ndarray, atol: float = 1e-9) -> bool:
    r"""Membership test for :math:`\mathcal B = \{\rho \ge 0 : \text{Bellman flow holds}\}`.

    True iff :math:`\min \rho \ge -\mathrm{atol}` and :math:`\lVert e\rVert_\infty \le \mathrm{atol}`
    for the residual :math:`e` of :func:`bellman_flow_residual`. (Summing the flow equation over
    :math:`s'` shows that every member has total mass 1.)
    """
    mdp = _check_mdp(mdp)
    r = as_finite_array(rho, "rho", shape=(mdp.n_states, mdp.n_actions))
    if r.min() < -atol:
        return False
    return bool(np.max(np.abs(bellman_flow_residual(mdp, r))) <= atol)


def policy_from_occupancy(rho: np.ndarray, zero_tol: float = 0.0) -> np.ndarray:
    r"""Prop. 2.1's map :math:`\rho \mapsto \pi_\rho`, :math:`\pi_\rho(a\mid s) = \rho(s,a)/\sum_{a'}\rho(s,a')`.

    On :math:`\mathcal B` with :math:`\mu_0 > 0` every state has positive mass and the map is
    the inverse of :func:`occupancy_measure`. States whose total mass is :math:`\le`
    ``zero_tol`` (never visited, possible when :math:`\mu_0` has zeros) get the **uniform**
    policy: any choice there leaves :math:`\rho_\pi` unchanged, and uniform is the
    maximum-entropy one.

    Parameters
    ----------
    rho : (S, A) array, non-negative, positive total mass
    zero_tol : float >= 0, states with mass <= zero_tol count as unvisited

    Returns
    -------
    policy : (S, A) array, rows summing to 1.
    """
    zero_tol = check_positive(zero_tol, "zero_tol", allow_zero=True)
    r = as_finite_array(rho, "rho", ndim=2)
    check_nonnegative(r, "rho")
    if r.sum() <= 0:
        raise ValueError("rho: has zero total mass")
    mass = r.sum(axis=1, keepdims=True)
    visited = mass > zero_tol
    A = r.shape[1]
    safe = np.where(visited, mass, 1.0)
    return np.where(visited, r / safe, 1.0 / A)


def _neg_log_policy(pi: np.ndarray) -> np.ndarray:
    """Elementwise -log pi with the convention 0 * log 0 = 0 (returns 0 where pi == 0)."""
    out = np.zeros_like(pi)
    pos = pi > 0
    out[pos] = -np.log(pi[pos])
    return out


def causal_entropy(mdp: FiniteMDP, policy: np.ndarray) -> float:
    r"""The :math:`\gamma`-discounted causal entropy with the paper's normalisation (Eq. (MCEIRL)).

    .. math::
        H(\pi) = \frac{1}{1-\gamma}\,\mathbb E_{(s,a)\sim\rho_\pi}[-\log \pi(a\mid s)]
               = \mathbb E\Big[\sum_{t\ge0} \gamma^t\, \mathcal H(\pi(\cdot\mid S_t))\Big],

    with :math:`0\log 0 = 0`. The second form (expected discounted sum of per-step entropies
    along the MDP) is what the tests compute by a separate recursion.
    """
    mdp = _check_mdp(mdp)
    pi = as_policy(policy, mdp.n_states, mdp.n_actions)
    rho = occupancy_measure(mdp, pi)
    return float(np.sum(rho * _neg_log_policy(pi)) / (1.0 - mdp.gamma))


def expected_return(
    mdp: FiniteMDP, policy: np.ndarray, reward: np.ndarray | None = None
) -> float:
    r"""Expected discounted return :math:`\mathbb E[\sum_t \gamma^t r(S_t, A_t)] = \langle r, \rho_\pi\rangle/(1-\gamma)`.

    Parameters
    ----------
    mdp : FiniteMDP
    policy : (S, A) array
    reward : (S, A) array, optional; defaults to ``mdp.reward``.
    """
    mdp = _check_mdp(mdp)
    if reward is None:
        if mdp.reward is None:
            raise ValueError("reward: not given and the MDP has no reward")
        reward = mdp.reward
    r = as_reward(reward, mdp.n_states, mdp.n_actions)
    rho = occupancy_measure(mdp, policy)
    return float(np.sum(r * rho) / (1.0 - mdp.gamma))


# ----------------------------------------------------------------------------- samplers


@dataclass(frozen=True, eq=False)
class Trajectories:
    """A batch of N fixed-horizon trajectories (demonstrations) on a finite MDP.

    Attributes
    ----------
    states : (N, H + 1) int array, ``states[i, t]`` = :math:`s_t` of trajectory i
    actions : (N, H) int array, ``actions[i, t]`` = :math:`a_t`
    """

    states: np.ndarray
    actions: np.ndarray

    def __post_init__(self) -> None:
        s = np.asarray(self.states)
        a = np.asarray(self.actions)
        if s.ndim != 2 or a.ndim != 2:
            raise ValueError(
                f"states/actions: expected 2-d arrays (N, H + 1) and (N, H), got shapes "
                f"{s.shape} and {a.shape}"
            )
        if s.shape[0] != a.shape[0] or s.shape[1] != a.shape[1] + 1:
            raise ValueError(
                f"states/actions: expected one more state than actions per trajectory: "
                f"states {s.shape} vs actions {a.shape} (need (N, H + 1) and (N, H))"
            )
        s, a = as_index_array(s, "states"), as_index_array(a, "actions")
        object.__setattr__(self, "states", readonly(s))
        object.__setattr__(self, "actions", readonly(a))

    @property
    def n_trajectories(self) -> int:
        """Number of trajectories N."""
        return int(self.actions.shape[0])

    @property
    def horizon(self) -> int:
        """Number of actions H per trajectory."""
        return int(self.actions.shape[1])

    def __getitem__(self, idx: slice | int) -> Trajectories:
        """The sub-batch ``idx`` of trajectories (e.g. ``demos[:4]``)."""
        if isinstance(idx, int):
            idx = slice(idx, idx + 1)
        return Trajectories(self.states[idx], self.actions[idx])


def _sample_rows(T: sp.csr_array, rows: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Inverse-CDF sampling of one column per CSR row ``rows`` given uniforms ``u``."""
    cum = np.cumsum(T.data)
    start, stop = T.indptr[rows], T.indptr[rows + 1]
    base = np.where(start > 0, cum[np.maximum(start - 1, 0)], 0.0)
    mass = cum[stop - 1] - base
    k = np.searchsorted(cum, base + u * mass, side="right")
    k = np.clip(k, start, stop - 1)
    return T.indices[k]


def _sample_actions(pi: np.ndarray, states: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    cdf = np.cumsum(pi[states], axis=1)
    u = rng.uniform(size=(len(states), 1)) * cdf[:, -1:]
    return np.minimum((cdf <= u).sum(axis=1), pi.shape[1] - 1)


def _trajectory_bytes(n_trajectories: int, horizon: int, n_states: int, n_actions: int) -> int:
    """Peak bytes of :func:`sample_trajectories` (N, H, S, A): the int64 states (N, H + 1) and
    actions (N, H), then the larger of their read-only copies in :class:`Trajectories` (with
    its index check, 1 byte per state) and the temporaries of one sampling step (the (N, S)
    cumulative rows of the initial draw from ``mu0``, or the (N, A) ones of a policy draw:
    17 bytes per entry, plus about 8 vectors of N)."""
    N, H = int(n_trajectories), int(horizon)
    stored = 8 * N * (2 * H + 1)
    step = N * (17 * max(int(n_states), int(n_actions)) + 64)
    return stored + max(stored + N * (H + 1), step)


def sample_trajectories(
    mdp: FiniteMDP,
    policy: np.ndarray,
    n_trajectories: int,
    horizon: int,
    seed: int | np.random.Generator | None = 0,
) -> Trajectories:
    r"""Sample N trajectories of H steps: :math:`s_0\sim\mu_0,\ a_t\sim\pi(\cdot|s_t),\ s_{t+1}\sim p(\cdot|s_t,a_t)`.

    These are demonstrations (no restarts). Returns :class:`Trajectories` with states
    (N, H + 1) and actions (N, H). ``seed``: a non-negative int, ``None`` or a
    ``numpy.random.Generator`` (advanced in place). Above the memory limit
    (:func:`~wail_ref._validation.memory_limit`; estimate :func:`_trajectory_bytes`) it raises
    ``ValueError`` before allocating.
    """
    mdp = _check_mdp(mdp)
    N = check_int(n_trajectories, "n_trajectories", minimum=1)
    H = check_int(horizon, "horizon", minimum=1)
    check_memory(
        _trajectory_bytes(N, H, mdp.n_states, mdp.n_actions),
        "n_trajectories, horizon",
        f"sample_trajectories stores {N} trajectories of {H} steps ({N * (2 * H + 1)} int64 "
        "states and actions)",
    )
    pi = as_policy(policy, mdp.n_states, mdp.n_actions)
    rng = np.random.default_rng(check_seed(seed))
    A = mdp.n_actions
    T = mdp.transition_matrix
    states = np.empty((N, H + 1), dtype=np.int64)
    actions = np.empty((N, H), dtype=np.int64)
    states[:, 0] = _sample_actions(np.asarray(mdp.mu0)[None, :], np.zeros(N, dtype=int), rng)
    for t in range(H):
        a = _sample_actions(pi, states[:, t], rng)
        actions[:, t] = a
        states[:, t + 1] = _sample_rows(T, states[:, t] * A + a, rng.uniform(size=N))
    return Trajectories(states, actions)


def sample_restart_chain(
    mdp: FiniteMDP,
    policy: np.ndarray,
    n_steps: int,
    seed: int | np.random.Generator | None = 0,
    n_chains: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Run the paper's restart chain :math:`M_\pi` for ``n_steps`` steps.

    From :math:`(s, a)` the chain restarts at :math:`s'\sim\mu_0` with probability
    :math:`1-\gamma` and moves to :math:`s'\sim p(\cdot|s, a)` otherwise; then
    :math:`a'\sim\pi(\cdot|s')`. Its stationary law is :math:`\rho_\pi`, so the visit
    frequencies (:func:`visit_frequencies`) converge to :func:`occupancy_measure`.

    Returns ``(states, actions)``, int arrays of shape (n_chains, n_steps) (independent chains
    run side by side; use ``n_chains > 1`` for batched Monte Carlo). ``seed`` as in
    :func:`sample_trajectories`; the memory limit as there (16 bytes per step and chain, plus
    the temporaries of one step: the (n_chains, S) cumulative rows of the restart draw).
    """
    mdp = _check_mdp(mdp)
    n = check_int(n_steps, "n_steps", minimum=1)
    C = check_int(n_chains, "n_chains", minimum=1)
    check_memory(
        16 * C * n + C * (17 * max(mdp.n_states, mdp.n_actions) + 160),
        "n_steps, n_chains",
        f"sample_restart_chain stores {C} chains of {n} steps ({2 * C * n} int64 states and "
        "actions)",
    )
    pi = as_policy(policy, mdp.n_states, mdp.n_actions)
    rng = np.random.default_rng(check_seed(seed))
    A = mdp.n_actions
    T = mdp.transition_matrix
    mu = np.asarray(mdp.mu0)[None, :]
    zeros = np.zeros(C, dtype=int)
    states = np.empty((C, n), dtype=np.int64)
    actions = np.empty((C, n), dtype=np.int64)
    s = _sample_actions(mu, zeros, rng)
    for t in range(n):
        a = _sample_actions(pi, s, rng)
        states[:, t], actions[:, t] = s, a
        moved = _sample_rows(T, s * A + a, rng.uniform(size=C))
        restart = rng.uniform(size=C) >= mdp.gamma
        s = np.where(restart, _sample_actions(mu, zeros, rng), moved)
    return states, actions


def visit_frequencies(
    states: np.ndarray, actions: np.ndarray, n_states: int, n_actions: int
) -> np.ndarray:
    r"""Empirical frequencies :math:`\hat\rho(s, a) = \frac1N\sum_k \mathbf 1[s_k = s, a_k = a]`.

    Parameters
    ----------
    states, actions : int arrays of equal shape (any, e.g. (n_chains, n_steps)), indices in
        ``[0, n_states)`` and ``[0, n_actions)``
    n_states, n_actions : int >= 1

    Returns
    -------
    (S, A) array summing to 1.
    """
    S = check_int(n_states, "n_states", minimum=1)
    A = check_int(n_actions, "n_actions", minimum=1)
    s = as_index_array(states, "states", size=S)
    a = as_index_array(actions, "actions", size=A)
    if s.shape != a.shape or s.size == 0:
        raise ValueError(
            f"states/actions: need equal non-empty shapes, got {s.shape} and {a.shape}"
        )
    counts = np.bincount((s * A + a).ravel(), minlength=S * A)
    return (counts / s.size).reshape(S, A)


def empirical_occupancy(
    trajectories: Trajectories, gamma: float, n_states: int, n_actions: int
) -> np.ndarray:
    r"""Discount-weighted empirical occupancy of fixed-horizon trajectories.

    .. math::
        \hat\rho(s, a) = \frac{1-\gamma}{1-\gamma^H}\,\frac1N \sum_{i=1}^N \sum_{t=0}^{H-1}
        \gamma^t\, \mathbf 1[s^i_t = s,\ a^i_t = a],

    the plug-in estimate of :math:`\rho_\pi` from N trajectories of horizon H; the factor
    :math:`(1-\gamma)/(1-\gamma^H)` renormalises the truncated geometric weights so that
    :math:`\hat\rho` sums to 1 (it is unbiased for the occupancy of the H-truncated restart chain,
    and tends to :math:`\rho_\pi` as :math:`H\to\infty`).

    Returns an (S, A) array summing to 1.
    """
    if not isinstance(trajectories, Trajectories):
        raise ValueError(
            f"trajectories: expected wail_ref.Trajectories, got {type(trajectories).__name__}"
        )
    g = check_gamma(gamma)
    S = check_int(n_states, "n_states", minimum=1)
    A = check_int(n_actions, "n_actions", minimum=1)
    s, a = trajectories.states[:, :-1], trajectories.actions
    if s.max() >= S or a.max() >= A:
        raise ValueError(
            f"trajectories: indices out of range for n_states={S}, n_actions={A} "
            f"(max state {s.max()}, max action {a.max()})"
        )
    H = trajectories.horizon
    w = np.broadcast_to(g ** np.arange(H), s.shape)
    flat = np.bincount((s * A + a).ravel(), weights=w.ravel(), minlength=S * A)
    return (flat / flat.sum()).reshape(S, A)
