r"""Regularised optimal transport dual, Eq. (reg_ot) of the WAIL paper (torch).

The paper replaces the hard 1-Lipschitz constraint of Prop. 3.1 by a penalty:

.. math::

    W_{d,\varepsilon}(\rho_\pi, \rho_E) = \sup_{r}\ \mathbb E_{y\sim\rho_E}[r(y)]
    - \mathbb E_{x\sim\rho_\pi}[r(x)]
    + \mathbb E_{(x,y)\sim\rho_\pi\times\rho_E}\big[\Omega_{d,\varepsilon}(r(y) - r(x) - d(x,y))\big],

.. math::

    \Omega_\varepsilon(z) = -\varepsilon\, e^{z/\varepsilon} \ \text{(entropic)}, \qquad
    \Omega_\varepsilon(z) = -\tfrac{1}{4\varepsilon}\, (z)_+^2 \ \text{(L2)} .

This is the single-potential restriction :math:`f = r,\ g = -r` of the standard two-potential
regularised dual (Genevay et al. 2016, Seguy et al. 2018, Blondel et al. 2018)

.. math::

    D_\varepsilon(f, g) = \sum_j b_j f_j + \sum_i a_i g_i
    + \sum_{ij} a_i b_j\, \Omega_\varepsilon(f_j + g_i - C_{ij}),

with source weights :math:`a` (:math:`\rho_\pi`, index ``i``), target weights :math:`b`
(:math:`\rho_E`, index ``j``). Hence single :math:`\le` two-potential value.

**Primal of the two-potential dual.** :math:`-\Omega_\varepsilon = h^*` is the convex conjugate
of :math:`h(t) = \varepsilon t^2` (L2) or :math:`h(t) = \varepsilon (t\log t - t)` (entropic) on
:math:`t\ge 0`; Fenchel duality gives

.. math::

    \max_{f,g} D_\varepsilon = \min_{P\in U(a,b)} \langle P, C\rangle
    + \sum_{ij} a_i b_j\, h\!\Big(\frac{P_{ij}}{a_i b_j}\Big)
    = \min_{P\in U(a, b)} \langle P, C\rangle +
    \begin{cases} \varepsilon \sum_{ij} P_{ij}^2/(a_i b_j) & \text{L2}\\
    \varepsilon\,\mathrm{KL}(P\,\|\,a\otimes b) - \varepsilon & \text{entropic,}\end{cases}

with :math:`P_{ij} = a_i b_j (-\Omega_\varepsilon)'(f_j + g_i - C_{ij})` at the optimum.

**Conversion to POT.** (i) ``ot.stochastic.loss_dual_quadratic(u, v, ..., reg, ws, wt)`` and
``loss_dual_entropic`` are exactly :math:`D_\varepsilon` with ``u = g``, ``v = f``,
``reg = epsilon``, ``ws = a``, ``wt = b``. (ii) ``ot.smooth.smooth_ot_dual(a, b, M, reg,
reg_type)`` uses the *unweighted* regulariser :math:`\Omega(T) = \tfrac\gamma2\lVert
T\rVert_F^2` (``"l2"``) or :math:`\gamma\sum T\log T` (``"kl"``). For L2 our weighted
regulariser equals POT's only for uniform weights, :math:`a_ib_j = 1/(nm)`, with
:math:`\gamma = 2\varepsilon nm` (and then ``alpha = g``, ``beta = f``). For KL,
:math:`\varepsilon\,\mathrm{KL}(P\|a\otimes b) = \varepsilon\sum P\log P - \varepsilon(\sum_i
a_i\log a_i + \sum_j b_j\log b_j)` on :math:`U(a,b)`, a constant shift: :math:`\gamma =
\varepsilon` and the same plan. (iii) ``ot.sinkhorn(a, b, M, reg)`` returns
:math:`P = \mathrm{diag}(u) e^{-M/\text{reg}} \mathrm{diag}(v)`; with ``reg = epsilon``,
:math:`f_j = \varepsilon\log(v_j/b_j)`, :math:`g_i = \varepsilon\log(u_i/a_i)` (up to
:math:`f + c, g - c`). Cost normalisation: :math:`P` and :math:`\varepsilon\,\mathrm{value}/s`
are unchanged under :math:`(C, \varepsilon) \to (C/s, \varepsilon/s)`, so POT can be run on
:math:`C/\max C` with ``reg = epsilon / max C`` and the value multiplied back by
:math:`\max C`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import minimize

from wail_ref._validation import (
    as_finite_array,
    as_probability_array,
    check_int,
    check_nonnegative,
    check_positive,
)

REGULARIZATIONS = ("l2", "entropic")
POTENTIALS = ("single", "two")


def _check_reg(regularization: str) -> str:
    if regularization not in REGULARIZATIONS:
        raise ValueError(
            f"regularization: expected one of {REGULARIZATIONS}, got {regularization!r}"
        )
    return regularization


def _as_tensor(x: object, name: str, ndim: int) -> torch.Tensor:
    if not isinstance(x, torch.Tensor):
        x = torch.as_tensor(as_finite_array(x, name))
    elif x.is_complex():
        raise ValueError(f"{name}: complex values are not allowed (a real tensor is required)")
    if x.dim() != ndim:
        raise ValueError(f"{name}: expected a {ndim}-D tensor, got shape {tuple(x.shape)}")
    if not x.is_floating_point():
        x = x.to(torch.get_default_dtype())
    if x.numel() and not bool(torch.isfinite(x).all()):
        raise ValueError(f"{name}: contains NaN or inf")
    return x


def omega(z: torch.Tensor, epsilon: float, regularization: str = "l2") -> torch.Tensor:
    r"""The penalty :math:`\Omega_{d,\varepsilon}` of Eq. (reg_ot), elementwise.

    .. math::

        \Omega_\varepsilon(z) = \begin{cases} -\varepsilon\, e^{z/\varepsilon} &
        \text{entropic} \\ -\frac{1}{4\varepsilon} (z)_+^2 & \text{L2} \end{cases},
        \qquad z = r(y) - r(x) - d(x, y).

    Parameters
    ----------
    z : tensor of any shape (NaN/inf are not checked here: this is the inner loop).
    epsilon : float > 0.
    regularization : ``"l2"`` or ``"entropic"``.
    """
    eps = check_positive(epsilon, "epsilon")
    _check_reg(regularization)
    if not isinstance(z, torch.Tensor):
        z = torch.as_tensor(np.asarray(z, dtype=np.float64))
    if regularization == "entropic":
        return -eps * torch.exp(z / eps)
    return -torch.relu(z).square() / (4.0 * eps)


def _weights(w: object, n: int, name: str, like: torch.Tensor) -> torch.Tensor:
    if w is None:
        return torch.full((n,), 1.0 / n, dtype=like.dtype, device=like.device)
    t = _as_tensor(w, name, 1).to(dtype=like.dtype, device=like.device)
    if t.shape[0] != n:
        raise ValueError(f"{name}: expected {n} entries, got {t.shape[0]}")
    if bool((t < 0).any()):
        raise ValueError(f"{name}: entries must be non-negative, found {float(t.detach().min()):.3g}")
    atol = 1e-8 if t.dtype == torch.float64 else 1e-5
    total = float(t.detach().sum())
    if abs(total - 1.0) > atol:
        raise ValueError(f"{name}: must sum to 1 (tolerance {atol:g}), sums to {total:.12g}")
    return t


def ot_dual_objective_two_potentials(
    f: torch.Tensor,
    g: torch.Tensor,
    cost: torch.Tensor,
    epsilon: float,
    regularization: str = "l2",
    source_weights: torch.Tensor | None = None,
    target_weights: torch.Tensor | None = None,
) -> torch.Tensor:
    r"""Two-potential regularised OT dual :math:`D_\varepsilon(f, g)` (module docstring).

    .. math:: \sum_j b_j f_j + \sum_i a_i g_i + \sum_{ij} a_i b_j\,
              \Omega_\varepsilon(f_j + g_i - C_{ij})

    Parameters
    ----------
    f : (m,) tensor, target potential (on :math:`\rho_E` points).
    g : (n,) tensor, source potential (on :math:`\rho_\pi` points).
    cost : (n, m) tensor, :math:`C_{ij} = d(x_i, y_j)`.
    epsilon : float > 0; regularization : ``"l2"`` or ``"entropic"``.
    source_weights : (n,) tensor :math:`a` summing to 1 (default uniform).
    target_weights : (m,) tensor :math:`b` summing to 1 (default uniform).

    Returns
    -------
    0-d tensor (differentiable in ``f``, ``g`` and ``cost``).
    """
    f = _as_tensor(f, "f", 1)
    g = _as_tensor(g, "g", 1).to(dtype=f.dtype)
    cost = _as_tensor(cost, "cost", 2).to(dtype=f.dtype)
    n, m = g.shape[0], f.shape[0]
    if tuple(cost.shape) != (n, m):
        raise ValueError(
            f"cost: expected shape ({n}, {m}) = (len(g), len(f)), got {tuple(cost.shape)}"
        )
    a = _weights(source_weights, n, "source_weights", g)
    b = _weights(target_weights, m, "target_weights", f)
    pen = omega(f[None, :] + g[:, None] - cost, epsilon, regularization)
    return b @ f + a @ g + a @ pen @ b


def ot_dual_objective(
    r_source: torch.Tensor,
    r_target: torch.Tensor,
    cost: torch.Tensor,
    epsilon: float,
    regularization: str = "l2",
    source_weights: torch.Tensor | None = None,
    target_weights: torch.Tensor | None = None,
) -> torch.Tensor:
    r"""Single-potential objective of Eq. (reg_ot): one reward :math:`r` on both measures.

    .. math::

        L(r) = \sum_j b_j\, r(y_j) - \sum_i a_i\, r(x_i)
        + \sum_{ij} a_i b_j\, \Omega_\varepsilon\big(r(y_j) - r(x_i) - d(x_i, y_j)\big)

    Exact occupancy measures: ``r_source = r_target = r`` over all state-actions with weights
    :math:`a = \rho_\pi`, :math:`b = \rho_E` and ``cost`` the (n, n) metric. Minibatches
    (``continuous/``): rewards of sampled policy / expert state-actions, uniform weights (the
    default) and their (n, m) pairwise cost. Equals
    ``ot_dual_objective_two_potentials(f=r_target, g=-r_source, ...)``.

    Parameters
    ----------
    r_source : (n,) tensor, rewards :math:`r(x_i)` at source (policy) points.
    r_target : (m,) tensor, rewards :math:`r(y_j)` at target (expert) points.
    cost : (n, m) tensor; epsilon, regularization, weights as in
        :func:`ot_dual_objective_two_potentials`.

    Returns
    -------
    0-d tensor, to be maximised over the reward.
    """
    r_source = _as_tensor(r_source, "r_source", 1)
    return ot_dual_objective_two_potentials(
        r_target, -r_source, cost, epsilon, regularization, source_weights, target_weights
    )


@dataclass(frozen=True)
class RegularizedOTResult:
    r"""Result of :func:`maximize_ot_dual`.

    Attributes
    ----------
    value : float, the maximum of the (single- or two-potential) regularised dual.
    reward : ndarray with the shape of ``target``: :math:`f` (for ``potentials="single"`` the
        reward :math:`r`, defined on the common space).
    source_potential : ndarray with the shape of ``source``: :math:`g` (:math:`= -r` for
        ``"single"``).
    lipschitz_violation : float, :math:`\max_{i\in\mathrm{supp}\,a,\,j\in\mathrm{supp}\,b}
        (f_j + g_i - C_{ij})_+`, i.e. :math:`(r(y) - r(x) - d(x,y))_+` for ``"single"``: how far
        the maximiser is from the hard constraint of Eq. (ot_IRL).
    n_iterations : int, L-BFGS iterations (all stages of the epsilon continuation).
    gradient_norm : float, max-abs gradient of the objective at the returned point.
    """

    value: float
    reward: np.ndarray
    source_potential: np.ndarray
    lipschitz_violation: float
    n_iterations: int
    gradient_norm: float


#: Entropic penalty: below ``epsilon = ENTROPIC_EPSILON_FLOOR * max C`` the term
#: :math:`e^{z/\varepsilon}` overflows float64 (:math:`z/\varepsilon > 709`) for a violation
#: :math:`z` as small as the rounding error of :math:`r(y) - r(x) - d(x, y)`, about
#: :math:`\epsilon_{\text{mach}} \max C`; :func:`maximize_ot_dual` refuses such epsilon up front.
ENTROPIC_EPSILON_FLOOR = float(np.finfo(np.float64).eps) / 709.0


def _raise_overflow(
    eps: float, eps_k: float, stage: int, n_stages: int, scale: float, regularization: str
) -> None:
    """The ``ValueError`` of :func:`maximize_ot_dual` when the objective left float64."""
    where = f" (continuation stage {stage} of {n_stages}, at epsilon = {eps_k:.3g})"
    if regularization == "entropic":
        why = (
            "the entropic penalty -epsilon exp(z / epsilon) overflows once a violation z of "
            "r(y) - r(x) <= d(x, y) exceeds 709 epsilon, which rounding errors alone reach when "
            f"epsilon / max C is tiny (here max C = {scale:.3g}); use a larger epsilon (L-BFGS "
            "already loses accuracy below about 1e-3 max C) or regularization='l2'"
        )
    else:
        why = f"use a larger epsilon (max C = {scale:.3g})"
    raise ValueError(
        f"epsilon: the regularised dual is not finite in float64 for epsilon = {eps:g}"
        f"{where if n_stages > 1 else ''}: {why}"
    )


def maximize_ot_dual(
    source: object,
    target: object,
    cost: object,
    epsilon: float,
    regularization: str = "l2",
    potentials: str = "single",
    *,
    max_iter: int = 20_000,
    gtol: float = 1e-12,
) -> RegularizedOTResult:
    r"""Exact maximisation of the regularised dual for tabular measures (L-BFGS, float64).

    Maximises :math:`L(r)` (``potentials="single"``, Eq. (reg_ot)) or :math:`D_\varepsilon(f,
    g)` (``"two"``), both concave, with ``scipy.optimize.minimize(method="L-BFGS-B")`` on
    torch autograd gradients in float64 (entropic: warm-started along epsilon = max C,
    max C / 4, ..., epsilon; entropic two-potential: on the semi-dual in :math:`f`, with
    :math:`g` its exact soft c-transform, a log-sum-exp). Only potentials on the supports enter the objective;
    off the supports they are filled by c-transforms (``"two"``: :math:`f(y) = \min_{i}
    C_{iy} - g_i`, :math:`g(x) = \min_j C_{xj} - f_j`; ``"single"``, on points of neither
    support: :math:`r(x) = \max_{j} r_j - C_{xj}`); for a metric cost these add no
    violation of :math:`r(y) - r(x) \le d(x, y)` beyond the one reported on the supports.
    A ``RuntimeWarning`` is issued when L-BFGS stops with a max-abs gradient above 1e-6
    (seen for the entropic penalty below :math:`\varepsilon \approx 10^{-3}\max C`, where
    :math:`e^{z/\varepsilon}` is too stiff for float64 line searches); a ``ValueError`` naming
    ``epsilon`` when the objective overflows float64 (checked after every continuation stage;
    for the entropic single potential refused up front below :data:`ENTROPIC_EPSILON_FLOOR`
    :math:`\times \max C`, about :math:`3\cdot 10^{-19}\max C`).

    Parameters
    ----------
    source : (S, A) or (n,) probability array :math:`a = \rho_\pi` (sums to 1, tol. 1e-8).
    target : probability array :math:`b = \rho_E`; for ``"single"`` the shape of ``source``.
    cost : (n, m) array, :math:`C \ge 0` over flat indices (``"single"``: (n, n)).
    epsilon : float > 0; regularization : ``"l2"`` or ``"entropic"``.
    potentials : ``"single"`` (the paper's reward) or ``"two"`` (standard :math:`(f, g)`).
    max_iter, gtol : L-BFGS limits (``gtol`` on the max-abs projected gradient).

    Returns
    -------
    RegularizedOTResult
    """
    eps = check_positive(epsilon, "epsilon")
    _check_reg(regularization)
    if potentials not in POTENTIALS:
        raise ValueError(f"potentials: expected one of {POTENTIALS}, got {potentials!r}")
    max_iter = check_int(max_iter, "max_iter", minimum=1)
    gtol = check_positive(gtol, "gtol")
    a_arr = as_probability_array(source, "source", ndim=(1, 2))
    b_arr = as_probability_array(target, "target", ndim=(1, 2))
    a, b = a_arr.ravel(), b_arr.ravel()
    n, m = a.size, b.size
    if potentials == "single" and a_arr.shape != b_arr.shape:
        raise ValueError(
            f"target: expected the shape of source {a_arr.shape} for potentials='single' "
            f"(one reward on one space), got {b_arr.shape}"
        )
    c = as_finite_array(cost, "cost", ndim=2)
    if c.shape != (n, m):
        raise ValueError(f"cost: expected shape ({n}, {m}) to match source/target, got {c.shape}")
    check_nonnegative(c, "cost")
    I, J = np.flatnonzero(a > 0), np.flatnonzero(b > 0)
    a_t = torch.from_numpy(a[I].copy())
    b_t = torch.from_numpy(b[J].copy())
    c_t = torch.from_numpy(np.ascontiguousarray(c[np.ix_(I, J)]))
    eps_cur = eps  # the epsilon of the current continuation stage (read by the closures)

    if potentials == "single":
        K = np.union1d(I, J)
        pos_i = torch.from_numpy(np.searchsorted(K, I))
        pos_j = torch.from_numpy(np.searchsorted(K, J))

        def split(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            return x[pos_j], -x[pos_i]

        x0 = np.zeros(K.size)
    elif regularization == "entropic":
        # semi-dual: g is the exact (soft c-transform) maximiser given f,
        # g_i = -eps log sum_j b_j exp((f_j - C_ij) / eps), computed stably by logsumexp
        log_b = torch.log(b_t)

        def split(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            g = -eps_cur * torch.logsumexp(log_b[None, :] + (x[None, :] - c_t) / eps_cur, dim=1)
            return x, g

        x0 = np.zeros(J.size)
    else:

        def split(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            return x[: J.size], x[J.size :]

        x0 = np.zeros(J.size + I.size)

    def neg_objective(x: np.ndarray) -> tuple[float, np.ndarray]:
        xt = torch.from_numpy(x).requires_grad_(True)
        f, g = split(xt)
        pen = omega(f[None, :] + g[:, None] - c_t, eps_cur, regularization)
        obj = b_t @ f + a_t @ g + a_t @ pen @ b_t
        (-obj).backward()
        return -float(obj.detach()), xt.grad.numpy().copy()

    # entropic: continuation in epsilon (warm starts from max C down to epsilon, factor 4)
    # keeps the first L-BFGS steps of a stiff small-epsilon problem from overflowing exp(z/eps)
    scale = float(c_t.max()) if c_t.numel() else 0.0
    floor = ENTROPIC_EPSILON_FLOOR * scale
    # (the entropic two-potential semi-dual is a log-sum-exp: stable at any epsilon)
    if regularization == "entropic" and potentials == "single" and eps < floor:
        raise ValueError(
            f"epsilon: {eps:g} is below the float64 floor of the entropic penalty, "
            f"eps_machine * max C / 709 = {floor:.3g} (max C = {scale:.3g}): exp(z / epsilon) "
            "overflows for a violation z = r(y) - r(x) - d(x, y) as small as its own rounding "
            "error; use a larger epsilon (L-BFGS already loses accuracy below about 1e-3 max C) "
            "or regularization='l2'"
        )
    schedule = [eps]
    while regularization == "entropic" and schedule[-1] * 4.0 < scale:
        schedule.append(schedule[-1] * 4.0)
    x, n_iter = x0, 0
    for stage, eps_k in enumerate(reversed(schedule), start=1):
        eps_cur = eps_k
        res = minimize(
            neg_objective,
            x,
            jac=True,
            method="L-BFGS-B",
            options={
                "maxiter": max_iter,
                "maxfun": 4 * max_iter,
                "gtol": gtol,
                "ftol": 1e-16,
                "maxcor": 30,
            },
        )
        if not (np.isfinite(res.fun) and np.all(np.isfinite(res.x))):
            _raise_overflow(eps, eps_k, stage, len(schedule), scale, regularization)
        x, n_iter = res.x, n_iter + int(res.nit)
    value, grad = neg_objective(res.x)
    if not (np.isfinite(value) and np.all(np.isfinite(grad))):
        _raise_overflow(eps, eps, len(schedule), len(schedule), scale, regularization)
    xt = torch.from_numpy(res.x)
    f_j, g_i = (t.numpy() for t in split(xt))
    violation = float(np.maximum(f_j[None, :] + g_i[:, None] - c[np.ix_(I, J)], 0.0).max())
    if potentials == "single":
        r = np.empty(n)
        r[K] = res.x
        rest = np.setdiff1d(np.arange(n), K)
        if rest.size:
            r[rest] = np.max(r[J][None, :] - c[np.ix_(rest, J)], axis=1)
        reward, source_potential = r.reshape(a_arr.shape), (-r).reshape(a_arr.shape)
    else:
        f = np.empty(m)
        g = np.empty(n)
        f[J], g[I] = f_j, g_i
        rest_j = np.setdiff1d(np.arange(m), J)
        rest_i = np.setdiff1d(np.arange(n), I)
        if rest_j.size:
            f[rest_j] = np.min(c[np.ix_(I, rest_j)] - g_i[:, None], axis=0)
        if rest_i.size:
            g[rest_i] = np.min(c[np.ix_(rest_i, J)] - f_j[None, :], axis=1)
        reward, source_potential = f.reshape(b_arr.shape), g.reshape(a_arr.shape)
    gnorm = float(np.abs(grad).max()) if grad.size else 0.0
    if gnorm > 1e-6:
        warnings.warn(
            f"maximize_ot_dual: L-BFGS stopped with max |gradient| = {gnorm:.3g} "
            f"(epsilon={eps:g}, {regularization}); the value may be inaccurate",
            RuntimeWarning,
            stacklevel=2,
        )
    return RegularizedOTResult(
        value=-value,
        reward=reward,
        source_potential=source_potential,
        lipschitz_violation=violation,
        n_iterations=n_iter,
        gradient_norm=gnorm,
    )
