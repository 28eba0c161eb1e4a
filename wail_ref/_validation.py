"""Argument validation shared by every public function of ``wail_ref``.

Each checker raises :class:`ValueError` that names the argument and the defect (shapes shown
both ways, the offending index, the tolerance used), so that bad input never reaches numpy and
never yields a silently wrong answer. Nothing here renormalises: a distribution that does not sum
to 1 within tolerance is an error, not something to fix quietly.

Type errors (a string where a number belongs, a float where an index belongs) raise
``ValueError`` too, with the same "argument: what was wrong" message, so that one ``except
ValueError`` catches every bad argument.

**Memory guard.** Constructors whose output grows faster than their arguments (dense
transition arrays, all-pairs cost matrices, transport plans) first estimate the bytes they
would allocate and call :func:`check_memory`, which refuses with a ``ValueError`` that says how
much would be needed. The limit (:func:`memory_limit`) is :data:`MEMORY_LIMIT_FRACTION` (one
half) of the machine's physical memory, or the value of the environment variable
``WAIL_REF_MEMORY_LIMIT`` (bytes, e.g. ``2e9``, or with a binary unit: ``512MiB``, ``16GiB``).
"""

from __future__ import annotations

import math
import numbers
import os
import re
from collections.abc import Sequence

import numpy as np

#: Default absolute tolerance for "sums to 1" checks.
PROBABILITY_ATOL = 1e-8

#: Fraction of the machine's physical memory that one call may plan to allocate (see
#: :func:`memory_limit`).
MEMORY_LIMIT_FRACTION = 0.5
#: Environment variable that overrides the memory limit (bytes, or a number with a unit
#: ``KiB``/``MiB``/``GiB``/``TiB``; ``K``, ``M``, ``G``, ``T`` and ``KB``... mean the same).
MEMORY_LIMIT_ENV = "WAIL_REF_MEMORY_LIMIT"
#: Used when the operating system does not report its physical memory.
FALLBACK_PHYSICAL_MEMORY = 16 * 2**30

_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def format_bytes(nbytes: float) -> str:
    """``nbytes`` in binary units, 3 significant digits (``14.6 TiB``)."""
    value = float(nbytes)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(value) < 1024 or unit == "PiB":
            return f"{value:.0f} B" if unit == "B" else f"{value:.3g} {unit}"
        value /= 1024
    raise AssertionError("unreachable")


def physical_memory() -> int:
    """Physical memory in bytes (``os.sysconf``; :data:`FALLBACK_PHYSICAL_MEMORY` if unknown)."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return FALLBACK_PHYSICAL_MEMORY
    return int(total) if total > 0 else FALLBACK_PHYSICAL_MEMORY


def memory_limit() -> tuple[int, str]:
    """The memory limit of :func:`check_memory` in bytes, and where it comes from (for messages).

    ``WAIL_REF_MEMORY_LIMIT`` if set, else :data:`MEMORY_LIMIT_FRACTION` of
    :func:`physical_memory`. Read at every call, so it can be changed at run time.
    """
    raw = os.environ.get(MEMORY_LIMIT_ENV, "").strip()
    if raw:
        m = re.fullmatch(r"([0-9.eE+]+)\s*([KMGT]?)(?:i?B)?", raw, flags=re.IGNORECASE)
        try:
            value = float(m.group(1)) * _UNITS[m.group(2).upper()] if m else math.nan
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise ValueError(
                f"{MEMORY_LIMIT_ENV}: expected a positive number of bytes such as 2e9 or 16GiB, "
                f"got {raw!r}"
            )
        return int(value), f"{MEMORY_LIMIT_ENV}={raw}"
    total = physical_memory()
    return int(MEMORY_LIMIT_FRACTION * total), (
        f"{MEMORY_LIMIT_FRACTION:.0%} of this machine's {format_bytes(total)} of RAM; "
        f"set {MEMORY_LIMIT_ENV} to change it"
    )


def check_memory(nbytes: float, name: str, what: str, *, limit: float | None = None) -> None:
    """Refuse (``ValueError`` naming ``name``) when ``nbytes`` exceeds the memory limit.

    ``what`` says what would be allocated, e.g. ``"chain(1000000) stores a dense (S, 2, S) P"``.
    ``nbytes`` is an estimate of the peak of the call (Python ints, so no overflow); ``limit``
    overrides :func:`memory_limit`.
    """
    if limit is None:
        lim, source = memory_limit()
    else:
        lim, source = int(limit), "limit passed by the caller"
    if nbytes > lim:
        raise ValueError(
            f"{name}: {what}, which would need about {format_bytes(nbytes)} of memory, more than "
            f"the limit of {format_bytes(lim)} ({source})"
        )


def _to_array(x: object, name: str, dtype: type) -> np.ndarray:
    """``np.asarray(x, dtype)`` that refuses complex and string input instead of casting it."""
    kind = getattr(getattr(x, "dtype", None), "kind", None)
    if kind is None and not isinstance(x, np.ndarray):
        try:
            kind = np.asarray(x).dtype.kind
        except (TypeError, ValueError):
            kind = None  # ragged lists and the like: the conversion below names the problem
    if kind == "c":
        raise ValueError(f"{name}: complex values are not allowed (a real array is required)")
    if kind in ("U", "S"):
        raise ValueError(f"{name}: expected numbers, got an array of strings")
    try:
        return np.asarray(x, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{name}: cannot be converted to a {np.dtype(dtype).name} array ({exc})"
        ) from None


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
    arr = _to_array(x, name, dtype)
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


def check_real(x: object, name: str, *, what: str = "a real number") -> float:
    """Return ``x`` as a float after checking that it is a real number.

    Accepted: Python and numpy ints and floats, and 0-d real numpy arrays. Refused: ``bool``,
    strings (``'0.9'`` is not silently parsed), complex numbers and everything else. Finiteness
    is the caller's business (:func:`check_positive`, :func:`check_gamma`).
    """
    ok = isinstance(x, numbers.Real) or (
        isinstance(x, np.ndarray) and x.ndim == 0 and x.dtype.kind in "iuf"
    )
    if not ok or isinstance(x, bool | np.bool_):
        raise ValueError(f"{name}: expected {what}, got {x!r} of type {type(x).__name__}")
    return float(x)  # type: ignore[arg-type]


def check_gamma(gamma: object, name: str = "gamma") -> float:
    """Return ``gamma`` as a float after checking that it lies in the open interval (0, 1)."""
    g = check_real(gamma, name, what="a number in (0, 1)")
    if not math.isfinite(g) or not 0.0 < g < 1.0:
        raise ValueError(f"{name}: must lie in the open interval (0, 1), got {gamma!r}")
    return g


def check_positive(x: object, name: str, *, allow_zero: bool = False) -> float:
    """Return ``x`` as a float after checking it is a real number, finite and > 0 (or >= 0)."""
    v = check_real(x, name, what="a number")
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


def check_seed(
    seed: object, name: str = "seed", *, allow_none: bool = True, allow_generator: bool = True
) -> int | np.random.Generator | np.random.SeedSequence | None:
    """Check a seed for ``np.random.default_rng`` and return it unchanged (ints as ``int``).

    Accepted: a non-negative integer, and unless disallowed ``None`` (fresh entropy), a
    ``numpy.random.Generator`` (used as is) or a ``numpy.random.SeedSequence``.
    """
    if isinstance(seed, int | np.integer) and not isinstance(seed, bool | np.bool_):
        if seed < 0:
            raise ValueError(f"{name}: must be a non-negative integer, got {seed}")
        return int(seed)
    if seed is None and allow_none:
        return None
    if allow_generator and isinstance(seed, np.random.Generator | np.random.SeedSequence):
        return seed
    accepted = ["a non-negative integer"]
    if allow_none:
        accepted.append("None")
    if allow_generator:
        accepted.append("a numpy.random.Generator or SeedSequence")
    raise ValueError(
        f"{name}: expected {', '.join(accepted[:-1])}{' or ' if len(accepted) > 1 else ''}"
        f"{accepted[-1]}, got {seed!r} of type {type(seed).__name__}"
    )


def as_index_array(x: object, name: str, *, size: int | None = None) -> np.ndarray:
    """Return ``x`` as an int64 array of indices, checking integer dtype and ``0 <= x < size``.

    A float array is refused even when its values are whole (an index is not a measurement);
    the message names the first offending entry.
    """
    arr = np.asarray(x)
    if arr.size == 0:
        return arr.astype(np.int64)
    if arr.dtype.kind not in "iu":
        raise ValueError(f"{name}: expected integer indices, got dtype {arr.dtype}")
    bad = arr < 0 if size is None else (arr < 0) | (arr >= size)
    if np.any(bad):
        k = tuple(int(i) for i in np.argwhere(bad)[0])
        where = "non-negative" if size is None else f"in [0, {size})"
        raise ValueError(f"{name}: indices must be {where}, found {arr[k]} at position {k}")
    return arr.astype(np.int64, copy=False)


def check_cvxpy_solver(solver: object, name: str = "solver") -> str:
    """Return ``solver`` (upper case) after checking it names an installed cvxpy solver.

    The message lists the installed ones (``cvxpy.installed_solvers()``); whether the solver
    handles the problem's cones is checked when solving.
    """
    import cvxpy as cp  # lazy: cvxpy takes about a second to import; only the convex solvers need it

    installed = cp.installed_solvers()
    if not isinstance(solver, str) or solver.upper() not in installed:
        raise ValueError(
            f"{name}: {solver!r} is not an installed cvxpy solver; installed: "
            f"{', '.join(installed)}"
        )
    return solver.upper()


def readonly(arr: np.ndarray) -> np.ndarray:
    """Return a read-only copy of ``arr`` (used by frozen value objects)."""
    out = np.array(arr, copy=True)
    out.setflags(write=False)
    return out
