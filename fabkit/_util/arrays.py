"""Array helpers shared by every layer.

Input checks convert once on entry (float64 / int64, C-contiguous) and raise
:class:`fabkit.errors.InvalidInput` with a message naming the parameter; values are
frozen with :func:`frozen` (a read-only copy) or :func:`readonly` (read-only, no copy
when already contiguous); :func:`unit` and :func:`dot` work row-wise on ``(..., 3)``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit.errors import InvalidInput, format_ids

__all__ = ["as_float_array", "check_finite", "check_indices", "check_positive", "check_shape",
           "dot", "frozen", "longest_run", "norm", "readonly", "unit"]


def frozen(a: ArrayLike, dtype: Any = np.float64) -> NDArray[Any]:
    """A read-only copy of ``a`` as ``dtype``."""
    arr = np.array(a, dtype=dtype, copy=True)
    arr.flags.writeable = False
    return arr


def readonly(a: ArrayLike) -> NDArray[Any]:
    """``a`` as a C-contiguous array with the write flag off (no copy when it already is)."""
    arr = np.ascontiguousarray(a)
    arr.flags.writeable = False
    return arr


def unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rows of ``v`` scaled to length one (zero rows stay zero)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def dot(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise dot product of ``(..., k)`` arrays."""
    return np.einsum("...i,...i->...", a, b)


def norm(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise length of ``(..., k)`` arrays."""
    return np.sqrt(np.einsum("...i,...i->...", a, a))


def check_shape(a: ArrayLike, shape: tuple[int, ...], name: str,
                dtype: Any = np.float64) -> NDArray[Any]:
    """Return ``a`` as an array of ``dtype`` with the given shape (-1 = any length).

    Raises
    ------
    InvalidInput
        If ``a`` cannot be converted or its shape does not match.
    """
    try:
        raw = np.asarray(a)
        if np.iscomplexobj(raw) and not np.issubdtype(np.dtype(dtype), np.complexfloating):
            raise InvalidInput(f"{name} must hold real numbers, got complex values (dtype "
                               f"{raw.dtype}); pass the real part if that is what you mean")
        arr = raw.astype(dtype, copy=False)
    except (TypeError, ValueError, OverflowError) as exc:
        if isinstance(exc, InvalidInput):
            raise
        raise InvalidInput(
            f"{name} must be an array of numbers of one shape (no ragged rows), could not "
            f"convert: {str(exc)[:120]}") from None
    if arr.ndim != len(shape) or any(s != -1 and s != d for s, d in zip(shape, arr.shape)):
        want = "(" + ", ".join("n" if s == -1 else str(s) for s in shape) + ")"
        raise InvalidInput(f"{name} must have shape {want}, got {arr.shape}")
    return np.ascontiguousarray(arr)


def as_float_array(a: ArrayLike, shape: tuple[int, ...], name: str) -> NDArray[np.float64]:
    """``check_shape`` + ``check_finite`` for float64 data."""
    arr = check_shape(a, shape, name, np.float64)
    check_finite(arr, name)
    return arr


def check_finite(a: NDArray[Any], name: str) -> None:
    """Raise if ``a`` holds NaN or inf; the message names the first bad rows."""
    bad = ~np.isfinite(a)
    if bad.any():
        rows = np.unique(np.nonzero(bad)[0]) if a.ndim > 0 else np.array([0])
        raise InvalidInput(
            f"{name} holds NaN or infinite values (rows {format_ids(rows.tolist())}); "
            "fix or remove them", ids=rows.tolist())


def check_indices(idx: ArrayLike, n: int, name: str, of: str = "vertices") -> NDArray[np.int64]:
    """Return ``idx`` as int64 after checking every entry is in ``[0, n)``."""
    arr = np.asarray(idx)
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        if not np.issubdtype(arr.dtype, np.floating) or not np.all(np.isfinite(arr)) \
                or not np.all(arr == np.round(arr)):
            raise InvalidInput(f"{name} must hold integer indices into {of}, got dtype {arr.dtype}")
    arr = arr.astype(np.int64, copy=False)
    if arr.size:
        bad_rows = np.nonzero(np.any((arr < 0) | (arr >= n), axis=-1) if arr.ndim > 1
                              else (arr < 0) | (arr >= n))[0]
        if bad_rows.size:
            raise InvalidInput(
                f"{name} refer to {of} outside 0..{n - 1} (rows {format_ids(bad_rows.tolist())}); "
                f"there are only {n} {of}", ids=bad_rows.tolist())
    return np.ascontiguousarray(arr)


def check_positive(value: Any, name: str, unit: str = "", allow_zero: bool = False) -> float:
    """Return ``value`` as float after checking it is finite and > 0 (or >= 0)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be a number, got {value!r}") from None
    ok = math.isfinite(v) and (v >= 0 if allow_zero else v > 0)
    if not ok:
        rel = ">= 0" if allow_zero else "> 0"
        u = f" {unit}" if unit else ""
        raise InvalidInput(f"{name} must be {rel}{u}, got {value!r}")
    return v


def longest_run(mask: ArrayLike) -> tuple[int, int]:
    """(start, length) of the longest run of consecutive True in ``mask`` (the first
    one on a tie); (0, 0) when there is none."""
    m = np.asarray(mask, dtype=bool).ravel()
    best, run, start, best_start = 0, 0, 0, 0
    for i, good in enumerate(m.tolist()):
        if good:
            if run == 0:
                start = i
            run += 1
            if run > best:
                best, best_start = run, start
        else:
            run = 0
    return best_start, best
