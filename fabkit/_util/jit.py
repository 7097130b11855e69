"""Optional numba compilation of plain-Python kernels.

A kernel is written in the subset of Python that numba compiles and is also valid
plain Python; its caller keeps a vectorised numpy path for when numba is not
installed. :func:`njit_or_none` is the one place that decides which one runs.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

__all__ = ["njit_or_none"]


@functools.cache
def njit_or_none(fn: Callable[..., Any]) -> Callable[..., Any] | None:
    """``fn`` jitted by numba (nopython, GIL released, cached on disk), or None without numba.

    Compiled once per process (the result is cached); the caller then uses its numpy
    path on None.
    """
    try:
        import numba
    except ImportError:  # optional dependency
        return None
    return numba.njit(cache=True, nogil=True)(fn)  # type: ignore[no-any-return]
