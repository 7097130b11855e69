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

import numpy as np
from numpy.typing import NDArray

__all__ = ["POLL", "STOP", "check_stop", "clear_stop", "request_stop", "stop_requested"]

#: non-zero once a stop was asked for (shared with compiled kernels, which poll it)
STOP: NDArray[np.int64] = np.zeros(1, np.int64)

#: compiled loops poll :data:`STOP` every ``POLL`` iterations
POLL = 4096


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
