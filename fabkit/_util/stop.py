"""The stop flag: a SIGTERM asks every stage of a run to stop within a second.

:data:`STOP` is a one-element int64 array. :mod:`fabkit.run.signals` sets ``STOP[0]``
from a watchdog thread woken by the C-level signal handler (so it is set even while the
main thread sits in a long compiled loop); compiled kernels receive the array as an
argument and poll it every few thousand iterations, returning early when it is non-zero;
Python loops call :func:`check_stop`.

Examples
--------
>>> from fabkit._util.stop import STOP, check_stop, stop_requested
>>> stop_requested()
False
>>> check_stop()
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["POLL", "STOP", "STOPPED", "check_stop", "clear_stop", "polling", "request_stop",
           "stop_requested", "with_stop"]

#: non-zero once a stop was asked for (shared with compiled kernels, which poll it)
STOP: NDArray[np.int64] = np.zeros(1, np.int64)

#: compiled loops poll :data:`STOP` every ``POLL`` iterations
POLL = 4096

#: what a compiled loop returns when it saw :data:`STOP` set and returned early
STOPPED = -2


def request_stop() -> None:
    """Ask every stage to stop (the watchdog calls this on SIGTERM)."""
    STOP[0] = 1


def clear_stop() -> None:
    """Forget a stop request (tests)."""
    STOP[0] = 0


def stop_requested() -> bool:
    """Whether a stop was asked for."""
    return bool(STOP[0])


def check_stop() -> None:
    """Raise :class:`KeyboardInterrupt` when a stop was asked for (the run unwinds and
    its staging folder is removed, as for a SIGTERM that reached Python)."""
    if STOP[0]:
        raise KeyboardInterrupt


@functools.cache
def polling(kernel: Callable[..., Any] | None) -> Callable[..., Any] | None:
    """``kernel`` -- a compiled loop whose last argument is the stop flag and which
    returns :data:`STOPPED` when it found it set -- as a function of the other arguments
    that passes :data:`STOP` and raises :class:`KeyboardInterrupt` on :data:`STOPPED`
    (any other result is returned). None stays None (numba not installed).

    Examples
    --------
    >>> def count(n, stop):
    ...     for i in range(n):
    ...         if (i & 4095) == 0 and stop[0] != 0:
    ...             return STOPPED
    ...     return n
    >>> polling(count)(10)
    10
    """
    if kernel is None:
        return None
    k = kernel

    @functools.wraps(k)
    def run(*args: Any) -> Any:
        out = k(*args, STOP)
        if isinstance(out, int) and out == STOPPED:
            raise KeyboardInterrupt
        return out
    return run


def with_stop(loader: Callable[[], Any]) -> Callable[[], Any]:
    """A kernel loader (``numba_*_kernel()``: the jitted kernel or None) whose kernel
    comes through :func:`polling`."""
    @functools.wraps(loader)
    def load() -> Any:
        return polling(loader())
    return load
