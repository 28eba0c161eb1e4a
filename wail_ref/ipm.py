r"""Integral probability metrics between occupancy measures (WAIL paper, Sec. 3).

If the reward class :math:`\mathcal R` is closed under negation, the inner problem of
apprenticeship learning (Eq. (reg_AL)) is the IPM

.. math::

    \phi_{\mathcal R}(\rho_E, \rho_\pi) = \sup_{r \in \mathcal R}
    \langle r, \rho_E\rangle - \langle r, \rho_\pi\rangle .

With ``source`` :math:`p = \rho_\pi`, ``target`` :math:`q = \rho_E` and :math:`\delta = q - p`:

* total variation, :math:`\mathcal R = \{\lVert r\rVert_\infty \le 1\}`:
  :math:`\phi = \lVert \delta\rVert_1`, :math:`r^\star = \operatorname{sign}\delta` (note:
  this is *twice* the usual total-variation distance :math:`\tfrac12\lVert\delta\rVert_1`);
* MMD, :math:`\mathcal R = \{\lVert r\rVert_{\mathcal H} \le 1\}` for the RKHS of a kernel with
  Gram matrix :math:`K`: :math:`\phi = \sqrt{\delta^\top K\delta}`,
  :math:`r^\star = K\delta/\phi` (the witness function);
* Wasserstein, :math:`\mathcal R = \mathrm{Lip}_1(d)`: :math:`\phi = W_1^d` (Prop. 3.1).

Every IPM is computed both by its closed form and as the supremum over its function class
(a convex program solved by cvxpy), and the maximising reward is returned.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from wail_ref._validation import as_finite_array, check_positive
from wail_ref.costs import _check_metric_basics, euclidean_cost
from wail_ref.ot import _as_measure_pair, wasserstein

KINDS = ("tv", "mmd", "w1")
IPM_METHODS = ("closed_form", "sup")


@dataclass(frozen=True)
class IPMResult:
    r"""Result of :func:`ipm`.

    Attributes
    ----------
    value : float, :math:`\phi_{\mathcal R}(\text{target}, \text{source})`.
    reward : ndarray with the shape of ``source``: a maximiser :math:`r^\star \in \mathcal R`,
        with ``value == <reward, target> - <reward, source>`` (up to solver tolerance for
        ``method="sup"``).
    """

    value: float
    reward: np.ndarray


def gaussian_kernel(features: object, bandwidth: float) -> np.ndarray:
    r"""Gaussian (RBF) Gram matrix :math:`K_{ij} = \exp(-\lVert x_i - x_j\rVert^2 / (2\sigma^2))`.

    Parameters
    ----------
    features : (n, k) array (e.g. ``mdp.sa_features()``).
    bandwidth : float :math:`\sigma > 0`.

    Returns
    -------
    (n, n) symmetric positive-definite (for distinct rows) float64 ndarray.
    """
    sigma = check_positive(bandwidth, "bandwidth")
    d = euclidean_cost(features)
    return np.exp(-(d**2) / (2.0 * sigma**2))


def _as_kernel(kernel: object, n: int) -> np.ndarray:
    if kernel is None:
        raise ValueError("kernel: required for kind='mmd' (an (n, n) PSD Gram matrix)")
    k = as_finite_array(kernel, "kernel", ndim=2)
    if k.shape != (n, n):
        raise ValueError(f"kernel: expected shape ({n}, {n}) to match the measures, got {k.shape}")
    scale = 1.0 + float(np.abs(k).max())
    if np.abs(k - k.T).max() > 1e-9 * scale:
        raise ValueError("kernel: must be symmetric (tolerance 1e-9 * (1 + max|K|))")
    k = 0.5 * (k + k.T)
    lam_min = float(np.linalg.eigvalsh(k)[0])
    if lam_min < -1e-8 * scale:
        raise ValueError(
            f"kernel: must be positive semi-definite, smallest eigenvalue {lam_min:.3g} "
            "(tolerance -1e-8 * (1 + max|K|))"
        )
    return k


def ipm(
    source: object,
    target: object,
    kind: str = "tv",
    cost: object | None = None,
    kernel: object | None = None,
    method: str = "closed_form",
) -> IPMResult:
    r"""Integral probability metric :math:`\sup_{r\in\mathcal R}\langle r, q\rangle - \langle r, p\rangle`.

    Parameters
    ----------
    source : (S, A) or (n,) probability array :math:`p = \rho_\pi` (sums to 1, tol. 1e-8).
    target : same shape, :math:`q = \rho_E`.
    kind : ``"tv"`` (:math:`\lVert r\rVert_\infty\le1`), ``"mmd"`` (RKHS unit ball; needs
        ``kernel``) or ``"w1"`` (:math:`\mathrm{Lip}_1(d)`; needs the metric ``cost``).
    cost : (n, n) metric, for ``kind="w1"``.
    kernel : (n, n) positive semi-definite Gram matrix, for ``kind="mmd"``.
    method : ``"closed_form"`` or ``"sup"`` (cvxpy: an LP for TV and W1 — the latter over all
        :math:`n(n-1)` Lipschitz constraints — and an SOCP for MMD).

    Returns
    -------
    IPMResult(value, reward).

    Notes
    -----
    MMD sup route: by the representer theorem the maximiser over the RKHS ball lies in
    :math:`\{ \sum_i \alpha_i k(x_i, \cdot)\}`, with :math:`\lVert r\rVert_{\mathcal H}^2 =
    \alpha^\top K\alpha` and values :math:`r = K\alpha`; the SOCP is
    :math:`\max_\alpha \delta^\top K\alpha` s.t. :math:`\lVert L^\top\alpha\rVert_2\le 1`,
    :math:`K = LL^\top`.
    """
    p, q, shape = _as_measure_pair(source, target)
    n = p.size
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    if method not in IPM_METHODS:
        raise ValueError(f"method: expected one of {IPM_METHODS}, got {method!r}")
    if kind != "w1" and cost is not None:
        raise ValueError(f"cost: only used by kind='w1', got kind={kind!r}")
    if kind != "mmd" and kernel is not None:
        raise ValueError(f"kernel: only used by kind='mmd', got kind={kind!r}")
    delta = q - p
    if kind == "tv":
        value, reward = _tv(delta) if method == "closed_form" else _tv_sup(delta)
    elif kind == "mmd":
        k = _as_kernel(kernel, n)
        value, reward = _mmd(delta, k) if method == "closed_form" else _mmd_sup(delta, k)
    else:
        if cost is None:
            raise ValueError("cost: required for kind='w1' (an (n, n) metric)")
        if method == "closed_form":
            res = wasserstein(p, q, cost, method="emd")
            value, reward = res.value, res.potential.ravel()
        else:
            c, _ = _check_metric_basics(cost, "cost", None)
            if c.shape != (n, n):
                raise ValueError(
                    f"cost: expected shape ({n}, {n}) to match the measures, got {c.shape}"
                )
            value, reward = _w1_sup(delta, c)
    return IPMResult(float(value), np.asarray(reward, dtype=float).reshape(shape))


def _tv(delta: np.ndarray) -> tuple[float, np.ndarray]:
    return float(np.abs(delta).sum()), np.sign(delta)


def _mmd(delta: np.ndarray, k: np.ndarray) -> tuple[float, np.ndarray]:
    kd = k @ delta
    value = float(np.sqrt(max(float(delta @ kd), 0.0)))
    if value == 0.0:
        return 0.0, np.zeros_like(delta)
    return value, kd / value


def _solve(prob) -> None:
    import cvxpy as cp  # lazy: cvxpy takes about a second to import; only the convex solvers need it

    prob.solve(solver=cp.CLARABEL)
    if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        raise RuntimeError(f"cvxpy: {prob.status}")


def _tv_sup(delta: np.ndarray) -> tuple[float, np.ndarray]:
    import cvxpy as cp  # lazy: cvxpy takes about a second to import; only the convex solvers need it

    r = cp.Variable(delta.size)
    prob = cp.Problem(cp.Maximize(delta @ r), [cp.norm(r, "inf") <= 1])
    _solve(prob)
    return float(prob.value), np.asarray(r.value)


def _mmd_sup(delta: np.ndarray, k: np.ndarray) -> tuple[float, np.ndarray]:
    import cvxpy as cp  # lazy: cvxpy takes about a second to import; only the convex solvers need it

    lam, vec = np.linalg.eigh(k)
    keep = lam > 1e-12 * max(1.0, float(lam.max()))
    factor = vec[:, keep] * np.sqrt(lam[keep])  # K ~= factor @ factor.T
    if not keep.any():
        return 0.0, np.zeros_like(delta)
    alpha = cp.Variable(delta.size)
    prob = cp.Problem(cp.Maximize((k @ delta) @ alpha), [cp.norm(factor.T @ alpha, 2) <= 1])
    _solve(prob)
    return float(prob.value), k @ np.asarray(alpha.value)


def _w1_sup(delta: np.ndarray, c: np.ndarray) -> tuple[float, np.ndarray]:
    import cvxpy as cp  # lazy: cvxpy takes about a second to import; only the convex solvers need it

    n = delta.size
    ii, jj = np.nonzero(~np.eye(n, dtype=bool))
    rows = np.arange(ii.size)
    diff = sp.csr_array(
        (np.r_[np.ones(ii.size), -np.ones(ii.size)], (np.r_[rows, rows], np.r_[ii, jj])),
        shape=(ii.size, n),
    )
    r = cp.Variable(n)
    # r_i - r_j <= C_ij for all i != j, and r_0 = 0 (the objective ignores constants)
    prob = cp.Problem(cp.Maximize(delta @ r), [diff @ r <= c[ii, jj], r[0] == 0])
    _solve(prob)
    return float(prob.value), np.asarray(r.value)
