r"""Finite discounted MDPs :math:`(\mathcal S, \mathcal A, p, r, \mu_0, \gamma)` (paper Sec. 2).

:class:`FiniteMDP` is a frozen, validated value object; its arrays are read-only. Generators
build seeded Garnet MDPs, gridworlds (with walls, slip and coordinates as features) and chains.

Conventions used everywhere in ``wail_ref``:

- ``P[s, a, s'] = p(s' | s, a)``, shape (S, A, S);
- a state-action pair :math:`(s, a)` has the flat index ``s * A + a``;
- a policy is an (S, A) array with rows summing to 1, ``policy[s, a] = \pi(a | s)``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from wail_ref._validation import (
    as_finite_array,
    as_probability_array,
    check_gamma,
    check_int,
    check_memory,
    check_real,
    check_rows_stochastic,
    check_seed,
    readonly,
)

__all__ = ["FiniteMDP", "chain", "garnet", "gridworld"]


def _int32_indices(T: sp.csr_array) -> sp.csr_array:
    """``T`` with int32 ``indices``/``indptr`` when they fit (the generators' COO route gives int64).

    Same matrix, same data array; 4 bytes less per stored entry, which every sparse product with
    ``T`` (and with :math:`P_\\pi` built from it) streams: about 20 % off a 10^6-state Garnet
    product, measured for ``occupancy_measure``.
    """
    if T.indices.dtype == np.int32 or max(T.nnz, *T.shape) >= np.iinfo(np.int32).max:
        return T
    return sp.csr_array(
        (T.data, T.indices.astype(np.int32), T.indptr.astype(np.int32)), shape=T.shape
    )


#: Rows of a sparse ``P`` whose sums are checked at once (:func:`_check_sparse_rows`).
ROW_CHECK_CHUNK = 1 << 20


def _check_sparse_rows(T: sp.csr_array, A: int, chunk: int = ROW_CHECK_CHUNK) -> None:
    """Raise ``ValueError`` naming the first row ``(s, a)`` of ``T`` that does not sum to 1.

    The sums are taken ``chunk`` rows at a time, so that the check needs memory in proportion
    to the chunk, not to the number of rows (an empty sparse P of 4 * 10^8 rows used to end in
    scipy's MemoryError here); the first bad chunk stops it.
    """
    nrows = T.shape[0]
    for start in range(0, nrows, chunk):
        part = T if nrows <= chunk else T[start : start + chunk]
        sums = np.asarray(part.sum(axis=1)).ravel()
        bad = np.flatnonzero(np.abs(sums - 1.0) > 1e-8)
        if bad.size:
            raise ValueError(
                f"P: each row p(.|s, a) must sum to 1 (tolerance 1e-08); (s, a) = "
                f"{divmod(start + int(bad[0]), A)} sums to {sums[bad[0]]:.12g}"
            )


@dataclass(frozen=True, eq=False)
class FiniteMDP:
    r"""An infinite-horizon discounted MDP :math:`(\mathcal S, \mathcal A, p, r, \mu_0, \gamma)`.

    Parameters
    ----------
    P : (S, A, S) array, or a scipy.sparse (S * A, S) matrix
        Transition kernel, ``P[s, a, s'] = p(s' | s, a)``; every ``P[s, a]`` must sum to 1.
        The sparse form (row ``s * A + a``) is what large MDPs (S up to 10^6) use; every
        algorithm works on :attr:`transition_matrix`, which is sparse in both cases.
    mu0 : (S,) array
        Initial-state distribution :math:`\mu_0`. The paper assumes :math:`\mu_0(s) > 0` for all
        s (needed for Prop. 2.1's bijection); zeros are allowed here and documented where they
        matter.
    gamma : float
        Discount factor in the open interval (0, 1).
    reward : (S, A) array, optional
        A "true" reward :math:`r(s, a)` (used for experts and scores; imitation never sees it).
    state_features, action_features : (S, ds) and (A, da) arrays, optional
        Coordinates used by ground costs: the paper's :math:`x = [s, a]` concatenates them.
    name : str
        Label used in reprs and experiment records.

    Raises ``ValueError`` naming the argument for wrong shapes, NaN/inf, negative
    probabilities, rows of ``P`` not summing to 1 (with the offending ``(s, a)``), ``mu0`` not a
    distribution, or ``gamma`` outside (0, 1). Nothing is renormalised.
    """

    P: np.ndarray | sp.sparray
    mu0: np.ndarray
    gamma: float
    reward: np.ndarray | None = None
    state_features: np.ndarray | None = None
    action_features: np.ndarray | None = None
    name: str = field(default="mdp")
    _T: sp.csr_array = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if sp.issparse(self.P):
            if self.P.dtype.kind not in "biuf":
                raise ValueError(
                    f"P: expected a real sparse matrix, got dtype {self.P.dtype} (complex values "
                    "are not allowed)"
                )
            if not (self.P.format == "csr" and self.P.dtype == np.float64):
                # a copy: a row pointer per row plus data and indices per stored entry
                check_memory(
                    8 * (self.P.shape[0] + 1) + 24 * self.P.nnz,
                    "P",
                    f"converting this sparse P ({self.P.format}, {self.P.dtype}, shape "
                    f"{self.P.shape}, {self.P.nnz} stored entries) to float64 CSR",
                )
            T = sp.csr_array(self.P, dtype=np.float64)
            nrows, S = T.shape
            if S == 0 or nrows == 0 or nrows % S != 0:
                raise ValueError(
                    f"P: a sparse P must have shape (S * A, S) with rows s * A + a, got {T.shape}"
                )
            A = nrows // S
            if T.nnz and not np.all(np.isfinite(T.data)):
                raise ValueError("P: contains NaN or inf")
            if T.nnz and T.data.min() < 0:
                k = int(np.argmin(T.data))
                row = int(np.searchsorted(T.indptr, k, side="right") - 1)
                raise ValueError(
                    f"P: entries must be non-negative, found {T.data[k]:.3g} at "
                    f"(s, a) = {divmod(row, A)}"
                )
            _check_sparse_rows(T, A)
            T.sort_indices()
            T = _int32_indices(T)
            P_stored = T
        else:
            P = as_finite_array(self.P, "P", ndim=3)
            S, A, S2 = P.shape
            if S != S2 or S == 0 or A == 0:
                raise ValueError(f"P: expected shape (S, A, S) with S, A >= 1, got {P.shape}")
            check_rows_stochastic(P, "P")  # names the first (s, a) whose row does not sum to 1
            P_stored = readonly(P)
            T = _int32_indices(sp.csr_array(P.reshape(S * A, S)))
        mu0 = as_probability_array(self.mu0, "mu0", shape=(S,))
        gamma = check_gamma(self.gamma)
        object.__setattr__(self, "P", P_stored)
        object.__setattr__(self, "_T", T)
        object.__setattr__(self, "mu0", readonly(mu0))
        object.__setattr__(self, "gamma", gamma)
        if self.reward is not None:
            r = as_finite_array(self.reward, "reward", shape=(S, A))
            object.__setattr__(self, "reward", readonly(r))
        if self.state_features is not None:
            f = as_finite_array(self.state_features, "state_features", ndim=(1, 2))
            f = f.reshape(f.shape[0], -1)
            if f.shape[0] != S:
                raise ValueError(
                    f"state_features: expected {S} rows (one per state), got shape {f.shape}"
                )
            object.__setattr__(self, "state_features", readonly(f))
        if self.action_features is not None:
            g = as_finite_array(self.action_features, "action_features", ndim=(1, 2))
            g = g.reshape(g.shape[0], -1)
            if g.shape[0] != A:
                raise ValueError(
                    f"action_features: expected {A} rows (one per action), got shape {g.shape}"
                )
            object.__setattr__(self, "action_features", readonly(g))

    @property
    def transition_matrix(self) -> sp.csr_array:
        r"""``P`` as a sparse (S * A, S) CSR matrix, row ``s * A + a`` = :math:`p(\cdot | s, a)`."""
        return self._T

    @property
    def is_sparse(self) -> bool:
        """True when ``P`` was given (and is stored) as a sparse (S * A, S) matrix."""
        return sp.issparse(self.P)

    def dense_P(self) -> np.ndarray:
        """``P`` as a dense (S, A, S) array.

        Raises ``ValueError`` when the dense copy of a sparse ``P`` (8 S^2 A bytes) exceeds the
        memory limit (half the RAM, or ``WAIL_REF_MEMORY_LIMIT`` bytes).
        """
        if not self.is_sparse:
            return self.P
        S, A = self.n_states, self.n_actions
        check_memory(
            8 * S * A * S,
            "P",
            f"a dense (S, A, S) copy of this sparse P (S={S}, A={A}) has {S * A * S} entries "
            "(use transition_matrix, which is sparse, instead)",
        )
        return self._T.toarray().reshape(S, A, S)

    @property
    def n_states(self) -> int:
        """Number of states S."""
        return int(self._T.shape[1])

    @property
    def n_actions(self) -> int:
        """Number of actions A."""
        return int(self._T.shape[0] // self._T.shape[1])

    @property
    def n_state_actions(self) -> int:
        """Number of state-action pairs S * A (size of the flat index ``s * A + a``)."""
        return self.n_states * self.n_actions

    def sa_features(self, action_scale: float = 1.0) -> np.ndarray:
        r"""Concatenated features :math:`x = [\phi(s), \kappa\,\psi(a)]` of every pair, flat order.

        Returns an (S * A, ds + da) array whose row ``s * A + a`` is the paper's vector
        :math:`[s, a]` (Sec. 3, ground cost :math:`d(x, y) = \lVert x - y\rVert`).
        ``action_scale`` :math:`\kappa` weighs the action block against the state block.
        """
        if self.state_features is None or self.action_features is None:
            raise ValueError(
                "sa_features: this MDP has no state_features/action_features; pass them to "
                "FiniteMDP or use a generator that sets them (gridworld, chain)"
            )
        S, A = self.n_states, self.n_actions
        s_part = np.repeat(self.state_features, A, axis=0)
        a_part = np.tile(self.action_features, (S, 1)) * float(action_scale)
        return np.hstack([s_part, a_part])

    def with_reward(self, reward: np.ndarray | None) -> FiniteMDP:
        """A copy of this MDP with another (validated) reward table."""
        return FiniteMDP(
            self.P, self.mu0, self.gamma, reward, self.state_features, self.action_features,
            self.name,
        )

    def __repr__(self) -> str:
        return (
            f"FiniteMDP(name={self.name!r}, n_states={self.n_states}, "
            f"n_actions={self.n_actions}, gamma={self.gamma})"
        )


def garnet(
    n_states: int,
    n_actions: int,
    branching: int,
    *,
    gamma: float = 0.9,
    seed: int | np.random.Generator | None = 0,
    feature_dim: int = 2,
    sparse: bool | None = None,
) -> FiniteMDP:
    r"""Random Garnet MDP (Archibald et al., 1995; Bhatnagar et al., 2009).

    Each :math:`(s, a)` draws ``branching`` next states uniformly (with replacement, so a few
    rows reach fewer distinct states; repeated draws add their mass) with probabilities from a
    uniform stick-breaking (gaps of sorted uniforms). Rewards are :math:`\mathcal U[0, 1)` per
    (s, a); :math:`\mu_0` is uniform (so :math:`\mu_0 > 0`, as the paper assumes). States get
    random Gaussian features (dimension ``feature_dim``) and actions one-hot features, so that
    ``sa_features`` and Euclidean ground costs are defined.

    ``sparse`` stores ``P`` as a sparse (S * A, S) matrix (default: when S > 3000). ``seed``:
    a non-negative int, ``None`` or a ``numpy.random.Generator``.

    Memory: about 64 bytes per drawn transition (S A ``branching``, measured peak 59) plus, for
    a dense ``P``, 16 S^2 A bytes; above the memory limit (half the RAM, or
    ``WAIL_REF_MEMORY_LIMIT`` bytes) it raises ``ValueError`` before allocating.
    """
    S = check_int(n_states, "n_states", minimum=1)
    A = check_int(n_actions, "n_actions", minimum=1)
    b = check_int(branching, "branching", minimum=1)
    if b > S:
        raise ValueError(f"branching: must be <= n_states={S}, got {b}")
    seed = check_seed(seed)
    feature_dim = check_int(feature_dim, "feature_dim", minimum=1)
    use_sparse = S > 3000 if sparse is None else bool(sparse)
    dense = "" if use_sparse else f" into a dense P of {S * A * S} entries (sparse=True avoids it)"
    check_memory(
        64 * S * A * b + (0 if use_sparse else 16 * S * A * S),
        "n_states, n_actions, branching",
        f"garnet({S}, {A}, {b}) draws {S * A * b} transitions{dense}",
    )
    rng = np.random.default_rng(seed)
    nxt = rng.integers(0, S, size=(S * A, b))
    cuts = np.sort(rng.uniform(size=(S * A, b - 1)), axis=1)
    probs = np.diff(cuts, axis=1, prepend=0.0, append=1.0)
    rows = np.repeat(np.arange(S * A), b)
    T = sp.coo_array((probs.ravel(), (rows, nxt.ravel())), shape=(S * A, S)).tocsr()
    T.sum_duplicates()
    T.data /= np.repeat(np.asarray(T.sum(axis=1)).ravel(), np.diff(T.indptr))  # rounding only
    P = T if use_sparse else T.toarray().reshape(S, A, S)
    reward = rng.uniform(size=(S, A))
    return FiniteMDP(
        P,
        np.full(S, 1.0 / S),
        gamma,
        reward=reward,
        state_features=rng.normal(size=(S, feature_dim)),
        action_features=np.eye(A),
        name=f"garnet(S={S},A={A},b={b},seed={seed})",
    )


#: Gridworld action order and unit moves (row, column): up, right, down, left.
GRID_MOVES = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]], dtype=float)


def gridworld(
    height: int,
    width: int,
    *,
    walls: Iterable[tuple[int, int]] = (),
    goal: tuple[int, int] | None = None,
    start: tuple[int, int] | None = None,
    slip: float = 0.0,
    gamma: float = 0.9,
    goal_reward: float = 1.0,
    step_reward: float = 0.0,
    sparse: bool | None = None,
) -> FiniteMDP:
    r"""A 4-action gridworld with walls, slip and coordinates as features.

    Actions are up, right, down, left (:data:`GRID_MOVES`). With probability ``1 - slip`` the
    intended move happens, otherwise one of the other three moves is taken uniformly; a move
    into a wall or off the grid leaves the agent in place. Wall cells are not states: the state
    index enumerates free cells row-major. The reward is ``goal_reward`` for any action taken in
    the ``goal`` cell (default: the last free cell, bottom-right) plus ``step_reward``
    everywhere; the chain is not absorbing (the restart of :math:`M_\pi` plays that role).
    ``mu0`` is the point mass on ``start`` if given, else uniform over free cells (the paper's
    :math:`\mu_0 > 0`).

    State features are (row, col); action features are the unit move vectors, so
    :math:`d([s, a], [s', a'])` mixes distance on the grid and difference of headings.
    ``sparse`` stores ``P`` as a sparse (S * A, S) matrix (default: when S > 3000).

    Memory: about 56 bytes per stored transition (16 per state, measured peak 51) plus 9 bytes
    per grid cell plus, for a dense ``P``, 64 S^2 bytes; above the memory limit (half the RAM, or
    ``WAIL_REF_MEMORY_LIMIT`` bytes) it raises ``ValueError`` before allocating.
    """
    H = check_int(height, "height", minimum=1)
    W = check_int(width, "width", minimum=1)
    slip = check_real(slip, "slip")
    if not 0.0 <= slip <= 1.0:
        raise ValueError(f"slip: must lie in [0, 1], got {slip}")
    wall_cells = set()
    for w in walls:
        i, j = (int(v) for v in w)
        if not (0 <= i < H and 0 <= j < W):
            raise ValueError(f"walls: cell {(i, j)} is outside the {H}x{W} grid")
        wall_cells.add((i, j))
    if len(wall_cells) == H * W:
        raise ValueError("walls: every cell is a wall")
    S, A = H * W - len(wall_cells), 4
    use_sparse = S > 3000 if sparse is None else bool(sparse)
    dense = "" if use_sparse else f" in a dense P of {S * A * S} entries (sparse=True avoids it)"
    # checked before the (H, W) cell arrays (9 bytes per cell) exist: gridworld(10**5, 10**5)
    # would otherwise allocate 9.3 GiB of them first
    check_memory(
        56 * S * A * A + (0 if use_sparse else 16 * S * A * S) + 9 * H * W,
        "height, width",
        f"gridworld({H}, {W}) has {S} states and {S * A * A} stored transitions{dense}",
    )
    free = np.ones((H, W), dtype=bool)
    if wall_cells:
        free[tuple(np.array(sorted(wall_cells)).T)] = False
    index = np.full((H, W), -1, dtype=np.int64)
    cells = np.argwhere(free)  # row-major order
    index[cells[:, 0], cells[:, 1]] = np.arange(S)

    def state_of(cell: tuple[int, int] | None, what: str) -> int:
        i, j = (int(v) for v in cell)  # type: ignore[union-attr]
        if not (0 <= i < H and 0 <= j < W) or index[i, j] < 0:
            raise ValueError(f"{what}: {(i, j)} is a wall or outside the {H}x{W} grid")
        return int(index[i, j])

    goal_state = S - 1 if goal is None else state_of(goal, "goal")
    # dest[k, b]: state reached from state k by move b (stay put when blocked)
    dest = np.empty((S, A), dtype=np.int64)
    for b, (di, dj) in enumerate(GRID_MOVES.astype(int)):
        ni, nj = cells[:, 0] + di, cells[:, 1] + dj
        inside = (ni >= 0) & (ni < H) & (nj >= 0) & (nj < W)
        target = np.full(S, -1, dtype=np.int64)
        target[inside] = index[ni[inside], nj[inside]]
        dest[:, b] = np.where(target >= 0, target, np.arange(S))
    # row k*A + a gets (1 - slip) on dest[k, a] and slip / 3 on each other move
    weights = np.full((A, A), slip / 3.0)
    np.fill_diagonal(weights, 1.0 - slip)
    rows = np.repeat(np.arange(S * A), A)
    cols = np.repeat(dest, A, axis=0).ravel()  # for row (k, a): dest[k, b] for b = 0..A-1
    vals = np.tile(weights.ravel(), S)
    T = sp.coo_array((vals, (rows, cols)), shape=(S * A, S)).tocsr()
    T.sum_duplicates()
    T.eliminate_zeros()
    P = T if use_sparse else T.toarray().reshape(S, A, S)
    reward = np.full((S, A), check_real(step_reward, "step_reward"))
    reward[goal_state, :] += check_real(goal_reward, "goal_reward")
    if start is not None:
        mu0 = np.zeros(S)
        mu0[state_of(start, "start")] = 1.0
    else:
        mu0 = np.full(S, 1.0 / S)
    return FiniteMDP(
        P,
        mu0,
        gamma,
        reward=reward,
        state_features=cells.astype(float),
        action_features=GRID_MOVES.copy(),
        name=f"gridworld({H}x{W},slip={slip})",
    )


def gridworld_cells(mdp: FiniteMDP) -> np.ndarray:
    """The (row, col) cell of each state of a :func:`gridworld` MDP, shape (S, 2) ints."""
    if mdp.state_features is None or mdp.state_features.shape[1] != 2:
        raise ValueError("mdp: not a gridworld (needs (S, 2) state_features of cells)")
    return mdp.state_features.astype(int)


def chain(
    n_states: int,
    *,
    slip: float = 0.0,
    gamma: float = 0.9,
    start: int = 0,
) -> FiniteMDP:
    r"""A chain of ``n_states`` states with actions left (0) and right (1).

    The intended move succeeds with probability ``1 - slip`` and goes the other way otherwise;
    the ends reflect. Reward 1 for any action at the right end. ``mu0`` is a point mass on
    ``start``. Features: state position and action direction (-1, +1).

    ``P`` is dense: 32 S^2 bytes at the peak (the array and the validated copy); above the
    memory limit (half the RAM, or ``WAIL_REF_MEMORY_LIMIT`` bytes) it raises ``ValueError``
    before allocating.
    """
    S = check_int(n_states, "n_states", minimum=1)
    slip = check_real(slip, "slip")
    if not 0.0 <= slip <= 1.0:
        raise ValueError(f"slip: must lie in [0, 1], got {slip}")
    start = check_int(start, "start")
    if not start < S:
        raise ValueError(f"start: must be a state index in [0, {S}), got {start}")
    check_memory(
        32 * S * S, "n_states", f"chain({S}) stores a dense (S, 2, S) P of {2 * S * S} entries"
    )
    P = np.zeros((S, 2, S))
    for s in range(S):
        left, right = max(s - 1, 0), min(s + 1, S - 1)
        P[s, 0, left] += 1.0 - slip
        P[s, 0, right] += slip
        P[s, 1, right] += 1.0 - slip
        P[s, 1, left] += slip
    reward = np.zeros((S, 2))
    reward[S - 1, :] = 1.0
    mu0 = np.zeros(S)
    mu0[int(start)] = 1.0
    return FiniteMDP(
        P,
        mu0,
        gamma,
        reward=reward,
        state_features=np.arange(S, dtype=float)[:, None],
        action_features=np.array([[-1.0], [1.0]]),
        name=f"chain(S={S},slip={slip})",
    )
