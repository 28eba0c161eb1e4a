"""Argument validation shared by every public function of ``wail_ref``.

Each checker raises :class:`ValueError` that names the argument and the defect (shapes shown
both ways, the offending index, the tolerance used), so that bad input never reaches numpy and
never yields a silently wrong answer. Nothing here renormalises: a distribution that does not sum
to 1 within tolerance is an error, not something to fix quietly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: Default absolute tolerance for "sums to 1" checks.
PROBABILITY_ATOL = 1e-8


def as_finite_array(
    x: object,
    name: str,
    *,
    ndim: int | Sequence[int] | None = None,
    shape: tuple[int | None, ...] | None = None,
    dtype: type = np.float64,
) -> np.ndarray:
    """Convert ``x`` to a float array and check dimensions, shape and finiteness.

    ``shape`` may contain ``None`` for free axes. Raises ``ValueError`` naming ``name``.
    """
    try:
        arr = np.asarray(x, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{name}: cannot be converted to a {np.dtype(dtype).name} array ({exc})"
        ) from None
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else tuple(ndim)
        if arr.ndim not in allowed:
            want = " or ".join(str(d) for d in allowed)
            raise ValueError(
                f"{name}: expected an array with ndim {want}, got ndim {arr.ndim} "
                f"(shape {arr.shape})"
            )
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            want is None or got == want for got, want in zip(arr.shape, shape, strict=False)
        )
        if not ok:
            shown = tuple("*" if s is None else s for s in shape)
            raise ValueError(f"{name}: expected shape {shown}, got {arr.shape}")
    if arr.size and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(
            f"{name}: contains NaN or inf (first at index {tuple(int(i) for i in bad)}: "
            f"{arr[tuple(bad)]})"
        )
    return arr


def check_gamma(gamma: object, name: str = "gamma") -> float:
    """Return ``gamma`` as a float after checking that it lies in the open interval (0, 1)."""
    try:
        g = float(gamma)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number in (0, 1), got {gamma!r}") from None
    if not math.isfinite(g) or not 0.0 < g < 1.0:
        raise ValueError(f"{name}: must lie in the open interval (0, 1), got {gamma!r}")
    return g


def check_positive(x: object, name: str, *, allow_zero: bool = False) -> float:
    """Return ``x`` as a float after checking it is finite and > 0 (or >= 0)."""
    try:
        v = float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {x!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        cmp = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name}: must be finite and {cmp}, got {x!r}")
    return v


def check_nonnegative(arr: np.ndarray, name: str) -> None:
    """Raise if any entry of ``arr`` is negative (reports the first offending index)."""
    if arr.size and arr.min() < 0:
        bad = np.argwhere(arr < 0)[0]
        raise ValueError(
            f"{name}: entries must be non-negative, found {arr[tuple(bad)]:.3g} at index "
            f"{tuple(int(i) for i in bad)}"
        )


def as_probability_array(
    x: object,
    name: str,
    *,
    shape: tuple[int | None, ...] | None = None,
    ndim: int | Sequence[int] | None = None,
    atol: float = PROBABILITY_ATOL,
) -> np.ndarray:
    r"""Check that ``x`` is a probability vector/array: finite, :math:`\ge 0`, total mass 1.

    The whole array must sum to 1 within ``atol`` (e.g. an occupancy measure of shape (S, A)).
    """
    arr = as_finite_array(x, name, ndim=ndim, shape=shape)
    if arr.size == 0:
        raise ValueError(f"{name}: is empty")
    check_nonnegative(arr, name)
    total = float(arr.sum())
    if abs(total - 1.0) > atol:
        raise ValueError(f"{name}: must sum to 1 (tolerance {atol:g}), sums to {total:.12g}")
    return arr


def check_rows_stochastic(arr: np.ndarray, name: str, *, atol: float = PROBABILITY_ATOL) -> None:
    """Check that ``arr[..., :]`` are distributions over the last axis; name the first bad row."""
    check_nonnegative(arr, name)
    sums = arr.sum(axis=-1)
    bad = np.abs(sums - 1.0) > atol
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{name}: each row over the last axis must sum to 1 (tolerance {atol:g}); "
            f"row {idx} sums to {sums[idx]:.12g}"
        )


def as_policy(
    policy: object, n_states: int, n_actions: int, name: str = "policy", atol: float = 1e-8
) -> np.ndarray:
    r"""Validate a stochastic policy :math:`\pi(a\mid s)` given as an (S, A) array of rows summing to 1."""
    arr = as_finite_array(policy, name, shape=(n_states, n_actions))
    check_rows_stochastic(arr, name, atol=atol)
    return arr


def as_reward(reward: object, n_states: int, n_actions: int, name: str = "reward") -> np.ndarray:
    """Validate a reward (or cost) table of shape (S, A) with finite entries."""
    return as_finite_array(reward, name, shape=(n_states, n_actions))


def check_int(x: object, name: str, *, minimum: int = 0) -> int:
    """Return ``x`` as an int after checking it is an integer >= ``minimum``."""
    if isinstance(x, bool) or not isinstance(x, int | np.integer):
        raise ValueError(f"{name}: expected an integer, got {x!r}")
    if int(x) < minimum:
        raise ValueError(f"{name}: must be >= {minimum}, got {x}")
    return int(x)


def readonly(arr: np.ndarray) -> np.ndarray:
    """Return a read-only copy of ``arr`` (used by frozen value objects)."""
    out = np.array(arr, copy=True)
    out.setflags(write=False)
    return out
