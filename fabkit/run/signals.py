"""The one SIGTERM handler: a termination becomes a KeyboardInterrupt, so that output
staging is cleaned up on the way out, and is remembered for the exit code (130).

Python runs a signal handler only between bytecodes of the main thread, so a SIGTERM
that arrives while the main thread sits in one long compiled call (a numba kernel, a
solver) would wait for that call to end. :func:`install` with ``watchdog=True`` (the
``fabkit`` program does this) also starts a watchdog thread woken by the C-level
handler through :func:`signal.set_wakeup_fd`: it sets the stop flag
(:data:`fabkit._util.stop.STOP`), which compiled kernels poll and return on, and when
the process is still alive :data:`GRACE` seconds later (a stage that neither polls the
flag nor lets the handler run), it removes the staging folders of the open output
folders and ends the process with exit code 130 — never inside a commit, which is
completed or undone first (the next run finishes the recovery if even that is cut).

A thread cannot run while a compiled call holds the GIL (potpourri3d, OCP, parts of
scipy), so the ``fabkit`` program does not rely on the watchdog alone: it runs the work
in a child process under an idle supervisor (:mod:`fabkit._util.supervise`) that ends it
within a second whatever it is doing; this handler and the watchdog run in that child.
SIGINT gets the same handler: both are held back inside a commit.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from typing import Any

from fabkit._util.stop import request_stop

__all__ = ["GRACE", "install", "mark_reported", "reset", "terminated"]

_TERMINATED = False
_REPORTED = False
_WATCHDOG: list[threading.Thread] = []

#: seconds between a SIGTERM and the watchdog ending a process that did not stop itself
GRACE = float(os.environ.get("FABKIT_TERM_GRACE", "0.8") or 0.8)
#: longest wait for a commit under way before the watchdog ends the process anyway
COMMIT_WAIT = 30.0


def _handler(signum: int, frame: Any) -> None:
    global _TERMINATED
    _TERMINATED = _TERMINATED or signum == signal.SIGTERM
    request_stop()
    from fabkit._util.fileio import defer_interrupt
    if defer_interrupt():  # inside a commit: raised when it is complete
        return
    raise KeyboardInterrupt


def install(watchdog: bool = False) -> None:
    """Install the handler (from the main thread only; a second call changes nothing).

    Parameters
    ----------
    watchdog : bool
        Also start the watchdog thread (only for a process that is the ``fabkit``
        program: it ends the process on SIGTERM, which a library caller would not want).
    """
    if threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGTERM, _handler)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        # Ctrl-C (or the supervisor passing it on) is also held back inside a commit:
        # Python's own handler raised KeyboardInterrupt there when a thread other than
        # the main one took the signal, and cut the commit between its last renames
        signal.signal(signal.SIGINT, _handler)
    if watchdog and not _WATCHDOG:
        _start_watchdog()


def _start_watchdog() -> None:
    r, w = os.pipe()
    os.set_blocking(w, False)
    try:
        old = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    except ValueError:  # not the main thread of the main interpreter
        os.close(r)
        os.close(w)
        return
    if old != -1:  # someone (an event loop) already listens: leave it theirs
        signal.set_wakeup_fd(old)
        os.close(r)
        os.close(w)
        return
    t = threading.Thread(target=_watch, args=(r,), name="fabkit-sigterm-watchdog", daemon=True)
    _WATCHDOG.append(t)
    t.start()


def _watch(fd: int) -> None:
    while True:
        try:
            data = os.read(fd, 64)
        except OSError:
            return
        if not data:
            return
        if signal.SIGALRM in data:  # a batch job's timeout: compiled kernels return
            request_stop()
        if signal.SIGTERM in data:
            break
    global _TERMINATED
    _TERMINATED = True
    request_stop()
    deadline = time.monotonic() + GRACE
    while time.monotonic() < deadline:
        time.sleep(0.02)
    from fabkit._util import fileio
    waited = time.monotonic() + COMMIT_WAIT
    while fileio.committing() and time.monotonic() < waited:
        time.sleep(0.02)
    for st in fileio.live_staging():
        import shutil
        shutil.rmtree(st, ignore_errors=True)
    with contextlib.suppress(OSError, ValueError):
        if not _REPORTED:
            sys.stderr.write((fileio.InterruptedAfterCommit.LINE if fileio.completed_last()
                              else "error: interrupted; the output folder was left as it "
                                   "was") + "\n")
        sys.stderr.flush()
    os._exit(130)


def reset() -> None:
    """Forget an earlier SIGTERM (a new command in the same process, the tests)."""
    global _TERMINATED, _REPORTED
    _TERMINATED = _REPORTED = False


def mark_reported(notify: bool = True) -> None:
    """The command prints its ``error: interrupted`` line (the watchdog prints none);
    with ``notify``, it has printed it (the supervisor prints none either)."""
    global _REPORTED
    _REPORTED = True
    if notify:
        from fabkit._util import supervise
        supervise.notify("M")


def terminated() -> bool:
    """Whether a SIGTERM arrived in this process."""
    return _TERMINATED
