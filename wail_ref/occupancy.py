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

Everything is computed exactly from the flow equation with a sparse LU factorisation; the
samplers exist only to give tests and tutorials an independent Monte-Carlo route.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from wail_ref._validation import (
    as_finite_array,
    as_policy,
    as_reward,
    check_gamma,
    check_int,
    check_nonnegative,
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


def policy_matrix(mdp: FiniteMDP, policy: np.ndarray) -> sp.csr_array:
    r"""The sparse (S, S * A) matrix :math:`\Pi` with :math:`\Pi[s, sA + a] = \pi(a\mid s)`.

    Then :math:`P_\pi = \Pi\,T` is the state transition matrix of :math:`\pi`, where
    :math:`T` = ``mdp.transition_matrix`` is (S * A, S).
    """
    S, A = mdp.n_states, mdp.n_actions
    pi = as_policy(policy, S, A)
    rows = np.repeat(np.arange(S), A)
    cols = np.arange(S * A)
    return sp.csr_array((pi.ravel(), (rows, cols)), shape=(S, S * A))


#: Above this many states the flow equation is solved iteratively instead of by sparse LU
#: (measured in ``benchmarks/results/occupancy.json``: the LU of a 1000-state Garnet already
#: costs 17x power iteration, and a 10^4-state Garnet did not finish in 10 minutes).
DIRECT_SOLVE_MAX_STATES = 500


def _solve(X: sp.sparray, b: np.ndarray, gamma: float, solver: str = "auto") -> np.ndarray:
    r"""Solve :math:`(I - \gamma X)\,x = b` for a sparse (sub)stochastic X (or its transpose).

    ``"lu"``: sparse LU (SuperLU, COLAMD ordering) — exact to round-off, and fast while the fill-in
    stays small (any MDP up to ~10^3 states, gridworlds up to ~10^4). ``"power"``: the Neumann
    series :math:`x_{k+1} = b + \gamma X x_k`, an exact contraction with rate :math:`\gamma`
    (about :math:`\log(10^{-13})/\log\gamma` sparse products: 280 at :math:`\gamma = 0.9`).
    ``"gmres"``: restarted GMRES, whose iteration count grows far more slowly as
    :math:`\gamma\to 1`. Both iterative routes stop at an :math:`\ell_1` residual of about
    1e-12 :math:`\lVert b\rVert_1` (power; GMRES: 1e-13 in :math:`\ell_2`) and GMRES raises
    if it ends above 1e-11 :math:`\lVert b\rVert_1`. We write the Neumann
    iteration ourselves (a three-line loop scipy does not ship) because the LU of a random
    (Garnet) graph fills in catastrophically — a 10^4-state Garnet did not finish in 10 minutes —
    and, measured in ``benchmarks/results/occupancy.json``, plain iteration beats GMRES at the
    moderate discounts of our MDPs. ``"auto"``: LU up to :data:`DIRECT_SOLVE_MAX_STATES` states,
    else power iteration for :math:`\gamma \le 0.95` and GMRES above.
    """
    n = X.shape[0]
    X = sp.csr_array(X)
    # residuals are measured in l1 relative to ||b||_1: ||x - x*||_1 <= ||M x - b||_1 / (1 - gamma)
    scale = max(float(np.sum(np.abs(b))), 1e-300)
    if solver == "auto":
        if n <= DIRECT_SOLVE_MAX_STATES:
            solver = "lu"
        else:
            solver = "power" if gamma <= 0.95 else "gmres"
    if solver not in ("lu", "power", "gmres"):
        raise ValueError(f"solver: expected 'auto', 'lu', 'power' or 'gmres', got {solver!r}")
    if solver == "power":
        x = b.copy()
        for _ in range(100_000):
            x_new = b + gamma * (X @ x)
            done = np.sum(np.abs(x_new - x)) <= 1e-12 * scale  # change == residual of x
            x = x_new
            if done:
                return x
        raise RuntimeError("power iteration did not converge in 100000 steps; use solver='gmres'")
    M = (sp.identity(n, format="csr") - gamma * X).tocsr()
    if solver == "lu":
        return np.asarray(spla.spsolve(sp.csc_array(M), b))
    x, _ = spla.gmres(M, b, rtol=1e-13, atol=0.0, restart=50, maxiter=200)
    resid = float(np.sum(np.abs(M @ x - b)))
    if resid > 1e-11 * scale:
        raise RuntimeError(
            f"{solver} did not converge (residual {resid:.2e}); retry with solver='lu'"
        )
    return x


def state_occupancy(mdp: FiniteMDP, policy: np.ndarray, solver: str = "auto") -> np.ndarray:
    r"""Normalised discounted state visitation :math:`d_\pi(s) = \sum_a \rho_\pi(s, a)`.

    .. math::
        d_\pi = (1-\gamma)\,(I - \gamma P_\pi^\top)^{-1} \mu_0,
        \qquad P_\pi[s, s'] = \sum_a \pi(a\mid s)\, p(s'\mid s, a).

    Parameters
    ----------
    mdp : FiniteMDP with S states
    policy : (S, A) array, rows summing to 1
    solver : ``"auto"``, ``"lu"``, ``"power"`` or ``"gmres"`` (see :func:`_solve`)

    Returns
    -------
    d : (S,) array, non-negative, sums to 1.
    """
    mdp = _check_mdp(mdp)
    Pi = policy_matrix(mdp, policy)
    P_pi = (Pi @ mdp.transition_matrix).tocsr()
    d = _solve(P_pi.T, (1.0 - mdp.gamma) * np.asarray(mdp.mu0), mdp.gamma, solver)
    # The exact d is >= 0; LU round-off can leave entries of order -1e-17: clip those only.
    return np.clip(d, 0.0, None)


def occupancy_measure(mdp: FiniteMDP, policy: np.ndarray, solver: str = "auto") -> np.ndarray:
    r"""Occupancy measure :math:`\rho_\pi` of ``policy`` (paper Sec. 2), by the Bellman flow.

    .. math::
        \rho_\pi(s, a) = \pi(a\mid s)\, d_\pi(s), \qquad
        d_\pi = (1-\gamma)\,(I - \gamma P_\pi^\top)^{-1}\mu_0,

    solved with a sparse LU factorisation of :math:`I - \gamma P_\pi^\top` (never by
    simulating), or iteratively (Neumann series / GMRES) on the same sparse system for large
    MDPs whose LU fills in (see :func:`_solve`), so it scales to :math:`S \sim 10^6`.

    Parameters
    ----------
    mdp : FiniteMDP
    policy : (S, A) array, ``policy[s, a] = pi(a|s)``, rows summing to 1
    solver : ``"auto"`` (LU up to 500 states, then power iteration, or GMRES for
        :math:`\gamma > 0.95`), ``"lu"``, ``"power"`` or ``"gmres"``

    Returns
    -------
    rho : (S, A) array, non-negative, sums to 1, in :math:`\mathcal B` (flow residual ~1e-12).
    """
    mdp = _check_mdp(mdp)
    pi = as_policy(policy, mdp.n_states, mdp.n_actions)
    d = state_occupancy(mdp, pi, solver)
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
    zero_tol : float, states with mass <= zero_tol count as unvisited

    Returns
    -------
    policy : (S, A) array, rows summing to 1.
    """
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
        for name, x in (("states", s), ("actions", a)):
            if x.size and (not np.issubdtype(x.dtype, np.integer) or x.min() < 0):
                raise ValueError(f"{name}: expected non-negative integer indices")
        object.__setattr__(self, "states", readonly(s.astype(np.int64)))
        object.__setattr__(self, "actions", readonly(a.astype(np.int64)))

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


def sample_trajectories(
    mdp: FiniteMDP,
    policy: np.ndarray,
    n_trajectories: int,
    horizon: int,
    seed: int | np.random.Generator = 0,
) -> Trajectories:
    r"""Sample N trajectories of H steps: :math:`s_0\sim\mu_0,\ a_t\sim\pi(\cdot|s_t),\ s_{t+1}\sim p(\cdot|s_t,a_t)`.

    These are demonstrations (no restarts). Returns :class:`Trajectories` with states
    (N, H + 1) and actions (N, H).
    """
    mdp = _check_mdp(mdp)
    N = check_int(n_trajectories, "n_trajectories", minimum=1)
    H = check_int(horizon, "horizon", minimum=1)
    pi = as_policy(policy, mdp.n_states, mdp.n_actions)
    rng = np.random.default_rng(seed)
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
    seed: int | np.random.Generator = 0,
    n_chains: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Run the paper's restart chain :math:`M_\pi` for ``n_steps`` steps.

    From :math:`(s, a)` the chain restarts at :math:`s'\sim\mu_0` with probability
    :math:`1-\gamma` and moves to :math:`s'\sim p(\cdot|s, a)` otherwise; then
    :math:`a'\sim\pi(\cdot|s')`. Its stationary law is :math:`\rho_\pi`, so the visit
    frequencies (:func:`visit_frequencies`) converge to :func:`occupancy_measure`.

    Returns ``(states, actions)``, int arrays of shape (n_chains, n_steps) (independent chains
    run side by side; use ``n_chains > 1`` for batched Monte Carlo).
    """
    mdp = _check_mdp(mdp)
    n = check_int(n_steps, "n_steps", minimum=1)
    C = check_int(n_chains, "n_chains", minimum=1)
    pi = as_policy(policy, mdp.n_states, mdp.n_actions)
    rng = np.random.default_rng(seed)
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
    """Empirical frequencies of (s, a) pairs in arrays of equal shape, as an (S, A) array."""
    s = np.asarray(states).ravel()
    a = np.asarray(actions).ravel()
    if s.shape != a.shape or s.size == 0:
        raise ValueError(f"states/actions: need equal non-empty shapes, got {s.shape}, {a.shape}")
    counts = np.bincount(s * n_actions + a, minlength=n_states * n_actions)
    return (counts / s.size).reshape(n_states, n_actions)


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
