"""The ``fabkit`` program as two processes: an idle supervisor and the run.

A Python signal handler runs only between bytecodes of the main thread, and no Python
thread runs at all while a compiled call holds the GIL (a potpourri3d / geometry-central
solve, OCP, parts of scipy): a process cannot promise to honour SIGTERM within a second
by itself. So :func:`supervise` forks before any work: the child (in a process group of
its own, ended with its parent through ``PR_SET_PDEATHSIG``) runs the command; the
parent does nothing but wait for the child, its signals and the child's messages on a
pipe:

========  =====================================================================
``R p``   an output folder ``p`` was opened (``C p``: and created by this run), also
          a batch job's folder that a worker process writes
``S p``   a staging folder ``p`` exists (``s p``: it is gone again)
``B``     a commit begins (``D``: the new run is in place; ``E``: the commit is over,
          complete or undone)
``M``     the child printed its ``error: interrupted`` line
========  =====================================================================

On SIGTERM, SIGINT or SIGHUP the parent forwards the signal (the child unwinds by
itself when it can: its staging removed, its own line printed, exit 130). If the child
is still alive :data:`FORWARD_WAIT` seconds later, the parent stops it (``SIGSTOP``,
so the messages read next are all it did), lets a commit under way finish
(``SIGCONT`` until ``E``; a commit is a few renames), kills the child's process group,
removes its staging folders, recovers the folders of its batch workers under their
locks (a worker's commit cut short is undone as the next run would), and exits 130 (129
for SIGHUP). The lock of the output folder is an ``flock`` of the child, released with it.

The API and in-process calls of :func:`fabkit.run.cli.main` (``argv`` given) never
fork. ``FABKIT_SUPERVISE=0`` turns the supervisor off. Ctrl-Z (SIGTSTP, which reaches
only the supervisor) stops the run's group with it, and continuing it continues the run.
"""

from __future__ import annotations

import contextlib
import os
import select
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

__all__ = ["FORWARD_WAIT", "enabled", "notify", "supervise", "supervised"]

#: seconds the child has to stop by itself after a forwarded signal
FORWARD_WAIT = 0.5
#: longest wait for a commit under way to end before the child is killed anyway
COMMIT_WAIT = 30.0
#: seconds the child has to end by itself after a commit it was let finish
AFTER_COMMIT = 0.3
#: seconds the parent tries for a worker folder's lock after the kill
LOCK_WAIT = 0.2

_FD: list[int] = []  # the child's end of the pipe (empty: not supervised)
_WRITE = threading.Lock()


def supervised() -> bool:
    """Whether this process is the run of a supervisor (it then reports on the pipe)."""
    return bool(_FD)


def notify(kind: str, path: str | os.PathLike[str] | None = None) -> None:
    """Tell the supervisor (if any) one fact: see the table in the module docstring."""
    if not _FD:
        return
    line = kind.encode()
    if path is not None:
        line += b" " + os.fsencode(os.path.abspath(path)).hex().encode()
    with _WRITE, contextlib.suppress(OSError):  # a supervisor gone: nobody to tell
        os.write(_FD[0], line + b"\n")


def enabled() -> bool:
    """Whether :func:`supervise` would fork here (POSIX, main thread, not turned off)."""
    return (hasattr(os, "fork") and hasattr(signal, "pthread_sigmask")
            and os.environ.get("FABKIT_SUPERVISE", "1") != "0" and not _FD
            and threading.current_thread() is threading.main_thread())


def _pdeathsig(signum: int) -> None:
    with contextlib.suppress(OSError, AttributeError):
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signum, 0, 0, 0)  # PR_SET_PDEATHSIG


_CAUGHT = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)


def supervise() -> int | None:
    """Fork; return ``None`` in the child (which goes on with the command) and, in the
    parent, the exit code of the whole program once the child is done.

    Returns
    -------
    int or None
        The child's exit code (``128 + n`` when a signal ``n`` killed it), 130 after a
        SIGTERM / SIGINT the parent had to enforce (129 for SIGHUP); ``None`` in the child
        and where :func:`enabled` is False.
    """
    if not enabled():
        return None
    for stream in (sys.stdout, sys.stderr):  # nothing buffered is written twice
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    held = {*_CAUGHT, signal.SIGCHLD, signal.SIGTSTP}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held)  # none is lost around the fork
    r, w = os.pipe()
    parent = os.getpid()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        with contextlib.suppress(OSError):
            os.setpgid(0, 0)
        # a process group of its own is a background group of the terminal: with
        # ``stty tostop`` its writes there would stop it (SIGTTOU); ignored, they proceed
        signal.signal(signal.SIGTTOU, signal.SIG_IGN)
        _pdeathsig(signal.SIGTERM)
        _FD.append(w)
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
        if os.getppid() != parent:  # the parent died before prctl
            os.kill(os.getpid(), signal.SIGTERM)
        return None
    os.close(w)
    with contextlib.suppress(OSError):
        os.setpgid(pid, pid)  # also here: no signal to the group can miss the child
    return _Parent(pid, r).run(old)


class _Parent:
    def __init__(self, pid: int, fd: int) -> None:
        self.pid = pid
        self.fd: int | None = fd
        os.set_blocking(fd, False)
        self.buf = b""
        self.status: int | None = None  # the child's wait status once reaped
        self.commits = 0
        self.reported = False
        self.complete = False  # the last commit put the new run in place, nothing opened since
        self.stages: set[str] = set()
        self.roots: dict[str, bool] = {}  # folder -> created by this run
        self.wake = os.pipe()
        os.set_blocking(self.wake[1], False)
        os.set_blocking(self.wake[0], False)

    # ------------------------------------------------------------------ plumbing
    def run(self, old_mask: set[int | signal.Signals]) -> int:
        for s in (*_CAUGHT, signal.SIGCHLD, signal.SIGTSTP):
            signal.signal(s, lambda *a: None)
        signal.set_wakeup_fd(self.wake[1], warn_on_full_buffer=False)
        signal.pthread_sigmask(signal.SIG_SETMASK,
                               old_mask - {signal.SIGCHLD, signal.SIGTSTP, *_CAUGHT})
        while True:
            if self._reap(os.WNOHANG):
                return self._finished()
            sig = self._pump(1.0)
            if sig is not None:
                return self._terminate(sig)

    def _reap(self, flags: int) -> bool:
        if self.status is not None:
            return True
        try:
            pid, st = os.waitpid(self.pid, flags)
        except ChildProcessError:
            self.status = 0
            return True
        if pid == 0:
            return False
        if os.WIFSTOPPED(st):
            return False
        self.status = st
        self._drain()
        return True

    def _pump(self, timeout: float) -> int | None:
        """Wait up to ``timeout`` s for messages or signals; the first signal that ends
        the run, if one came."""
        fds = [self.wake[0]] + ([self.fd] if self.fd is not None else [])
        try:
            ready, _, _ = select.select(fds, [], [], max(timeout, 0.0))
        except InterruptedError:  # pragma: no cover - retried by Python (PEP 475)
            ready = []
        if self.fd is not None and self.fd in ready:
            self._drain()
        sig = None
        if self.wake[0] in ready:
            with contextlib.suppress(BlockingIOError):
                for b in os.read(self.wake[0], 256):
                    if b in _CAUGHT and sig is None:
                        sig = b
                    elif b == signal.SIGTSTP and sig is None:
                        self._suspend()
        return sig

    def _suspend(self) -> None:
        """Ctrl-Z reaches this process (the terminal's foreground group): stop the run's
        group too, stop, and continue it when this process is continued."""
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.pid, signal.SIGSTOP)
        os.kill(os.getpid(), signal.SIGSTOP)  # returns once continued (fg, bg, SIGCONT)
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.pid, signal.SIGCONT)

    def _drain(self) -> None:
        while self.fd is not None:
            try:
                data = os.read(self.fd, 65536)
            except BlockingIOError:
                return
            except OSError:
                data = b""
            if not data:
                os.close(self.fd)
                self.fd = None
                return
            self.buf += data
            *lines, self.buf = self.buf.split(b"\n")
            for line in lines:
                self._message(line)

    def _message(self, line: bytes) -> None:
        kind, _, arg = line.decode("ascii", "replace").partition(" ")
        try:
            path = os.fsdecode(bytes.fromhex(arg)) if arg else ""
        except ValueError:
            return
        if kind == "B":
            self.commits += 1
        elif kind == "E":
            self.commits = max(self.commits - 1, 0)
        elif kind == "D":
            self.complete = True
        elif kind == "M":
            self.reported = True
        elif kind == "S":
            self.stages.add(path)
            self.complete = False
        elif kind == "s":
            self.stages.discard(path)
        elif kind in ("R", "C"):
            self.roots[path] = self.roots.get(path, False) or kind == "C"

    # ------------------------------------------------------------------ outcomes
    def _finished(self) -> int:
        assert self.status is not None
        code = os.waitstatus_to_exitcode(self.status)
        if code >= 0:
            return code
        sig = -code
        self._clean_up()
        name = _signame(sig)
        hint = " (often: the system ran out of memory; make the job smaller)" \
            if sig == signal.SIGKILL else ""
        _say(f"error: the run was killed by {name}{hint}; its output folders hold the "
             "previous run's files or, where a commit was complete, the new ones")
        return 128 + sig

    def _terminate(self, sig: int) -> int:
        start = time.monotonic()
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, sig)  # a child that can stop by itself does, cleanly
        while time.monotonic() < start + FORWARD_WAIT:
            if self._reap(os.WNOHANG):
                return self._ended_by(sig)
            self._pump(min(0.02, start + FORWARD_WAIT - time.monotonic()))
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signal.SIGSTOP)
        if self._stopped():
            return self._ended_by(sig)
        self._drain()  # stopped: this is everything it did
        if self.commits:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGCONT)
            until = time.monotonic() + COMMIT_WAIT
            while self.commits and time.monotonic() < until:
                if self._reap(os.WNOHANG):
                    return self._ended_by(sig)
                self._pump(0.01)
            # the commit is over and the interrupt it held back unwinds the run: a moment
            # to end by itself (and say what is in the folder)
            until = time.monotonic() + AFTER_COMMIT
            while time.monotonic() < until:
                if self._reap(os.WNOHANG):
                    return self._ended_by(sig)
                self._pump(0.01)
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.pid, signal.SIGKILL)
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signal.SIGKILL)
        self._reap(0)
        return self._ended_by(sig, killed=True)

    def _stopped(self) -> bool:
        """Wait for the SIGSTOP to take; True when the child exited instead."""
        try:
            _, st = os.waitpid(self.pid, os.WUNTRACED)
        except ChildProcessError:
            self.status = 0
            return True
        if os.WIFSTOPPED(st):
            return False
        self.status = st
        self._drain()
        return True

    def _ended_by(self, sig: int, killed: bool = False) -> int:
        """The run is over after signal ``sig``: end what is left of its process group
        (batch workers), clean up, say so once, and give the exit code."""
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.pid, signal.SIGKILL)
        self._clean_up()
        if not killed and self.status is not None:
            c = os.waitstatus_to_exitcode(self.status)
            if c >= 0:
                return c  # it stopped by itself and said so
        if not self.reported:
            from fabkit._util.fileio import InterruptedAfterCommit
            _say(InterruptedAfterCommit.LINE if self.complete else
                 "error: interrupted; the output folder was left as it was")
        return 129 if sig == signal.SIGHUP else 130

    def _clean_up(self) -> None:
        for st in sorted(self.stages):
            shutil.rmtree(st, ignore_errors=True)
        from fabkit._util.fileio import recover_folder
        for root, created in sorted(self.roots.items(), reverse=True):  # inner first
            recover_folder(Path(root), created=created, wait=LOCK_WAIT)


def _signame(sig: int) -> str:
    try:
        return signal.Signals(sig).name
    except ValueError:
        return f"signal {sig}"


def _say(line: str) -> None:
    with contextlib.suppress(OSError, ValueError):
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
