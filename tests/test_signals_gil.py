"""SIGTERM is honoured within a second even while the run sits in a C call that holds
the GIL (issue 27): the ``fabkit`` program is an idle supervisor and the run is its
child (fabkit._util.supervise)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fabkit._util.fileio import InterruptedAfterCommit, OutputDir

# The run, stalled right after its output folder (lock, staging) is made, in a C loop
# that holds the GIL and never checks for signals -- as a potpourri3d / OCP call does:
# no Python handler nor watchdog thread of that process can run until it returns.
_STALLED = r"""
import collections, itertools, os, sys
from fabkit._util import fileio
_init = fileio.OutputDir.__init__
def init(self, *a, **k):
    _init(self, *a, **k)
    with open(os.environ["STALL_MARK"] + ".tmp", "w") as f:
        f.write(str(os.getpid()))
    os.replace(os.environ["STALL_MARK"] + ".tmp", os.environ["STALL_MARK"])
    collections.deque(itertools.repeat(None, 10**13), maxlen=0)
fileio.OutputDir.__init__ = init
from fabkit.run import cli
sys.exit(cli.main())
"""

#: the promise is 1 s; 0.5 s more for scheduling noise on a loaded 2-core machine
LIMIT = 1.5


def _tree(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (hidden ones too) with its bytes; folders as None."""
    out: dict[str, bytes] = {}
    for p in sorted(root.rglob("*")):
        out[p.relative_to(root).as_posix()] = b"<dir>" if p.is_dir() else p.read_bytes()
    return out


def _previous_run(out: Path) -> None:
    with OutputDir(out) as od:
        od.path("report.json").write_text('{"previous": true}\n')
        od.path("sheets/a.svg").write_text("<svg/>\n")
    (out / "mine.txt").write_text("the user's own file\n")


def _stalled_run(tmp_path: Path, out: Path, **env: str) -> tuple[subprocess.Popen[str], int]:
    mark = tmp_path / "stalled"
    proc = subprocess.Popen([sys.executable, "-c", _STALLED, "demo", "--quiet", "--out",
                             str(out)], env={**os.environ, "STALL_MARK": str(mark), **env},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 60
    while not mark.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the run never reached its stall: {proc.communicate()}")
        time.sleep(0.01)
    time.sleep(0.1)  # inside the C loop
    return proc, int(mark.read_text())


def _state(pid: int, want: str, wait: float = 10.0) -> bool:
    """Whether process ``pid`` reaches state ``want`` (R running, S sleeping, T stopped)
    within ``wait`` s."""
    until = time.monotonic() + wait
    while time.monotonic() < until:
        with open(f"/proc/{pid}/stat") as fh:
            if fh.read().rsplit(")", 1)[1].split()[0] == want:
                return True
        time.sleep(0.01)
    return False


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_sigterm_ends_a_run_stalled_in_c_holding_the_gil(tmp_path):
    out = tmp_path / "out"
    _previous_run(out)
    before = _tree(out)
    proc, child = _stalled_run(tmp_path, out)
    assert child != proc.pid  # the work runs in the supervisor's child
    # Ctrl-Z reaches the supervisor only: the run stops with it, and goes on with it
    proc.send_signal(signal.SIGTSTP)
    assert _state(child, "T") and _state(proc.pid, "T")
    proc.send_signal(signal.SIGCONT)
    assert _state(child, "R") and _state(proc.pid, "S")
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=10)
    finally:
        with pytest.raises(ProcessLookupError):  # nothing of the run is left
            os.killpg(proc.pid, signal.SIGKILL)
    took = time.monotonic() - t0
    assert took <= LIMIT, took
    assert proc.returncode == 130, err
    assert err == "error: interrupted; the output folder was left as it was\n"
    assert not _alive(child)
    assert _tree(out) == before  # byte for byte, and no staging folder left
    # the lock went with the child: the next run into the folder is not refused
    with OutputDir(out) as od:
        od.path("report.json").write_text("{}\n")


def test_without_the_supervisor_the_same_stall_is_deaf(tmp_path):
    """The stall above really is out of reach of a process's own handler and watchdog:
    with the supervisor turned off the run outlives the same limit and keeps its
    staging (so the test above could fail)."""
    out = tmp_path / "out"
    _previous_run(out)
    proc, child = _stalled_run(tmp_path, out, FABKIT_SUPERVISE="0")
    assert child == proc.pid
    proc.send_signal(signal.SIGTERM)
    try:
        with pytest.raises(subprocess.TimeoutExpired):
            proc.wait(timeout=LIMIT)
        assert any(p.name.startswith(".fabkit-stage-") for p in out.iterdir())
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()


# A run whose one command writes five known files and stalls (GIL held, in C) inside the
# commit, between two of its renames.
_STALLED_COMMIT = r"""
import collections, itertools, os, sys
from fabkit._util import fileio
from fabkit.run import commands
mark = os.environ["STALL_MARK"]
real_replace = os.replace
def replace(src, dst):
    if os.path.basename(str(dst)) == "f2.txt" and not os.path.exists(mark):
        with open(mark, "w") as f:
            f.write(str(os.getpid()))
        collections.deque(itertools.repeat(None, int(os.environ["STALL_N"])), maxlen=0)
    real_replace(src, dst)
def demo(args):
    with fileio.OutputDir(args.out) as od:
        for i in range(5):
            od.path(f"f{i}.txt").write_text(f"new {i}\n")
        os.replace = replace
    return 0
commands._cmd_demo = demo
from fabkit.run import cli
sys.exit(cli.main())
"""


def test_sigterm_inside_the_commit_waits_for_it_to_end(tmp_path):
    """The supervisor does not kill the run in the middle of its commit: it lets the
    commit finish (the folder is then the new run, byte for byte; a kill mid-commit
    would leave the previous run, restored) and still ends the process."""
    out = tmp_path / "out"
    _previous_run(out)
    mark = tmp_path / "stalled"
    # ~1.5 s of C loop at the ~7e7 items/s measured here: longer than the supervisor's
    # 0.5 s of waiting for the run to stop by itself, so the kill falls inside the commit
    proc = subprocess.Popen([sys.executable, "-c", _STALLED_COMMIT, "demo", "--out", str(out)],
                            env={**os.environ, "STALL_MARK": str(mark), "STALL_N": "100000000"},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 60
    while not (mark.exists() and mark.read_text()):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=30)
    finally:
        with pytest.raises(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert err == InterruptedAfterCommit.LINE + "\n"  # it says what is there
    tree = _tree(out)
    assert {k: v for k, v in tree.items() if not k.startswith(".")} == {
        "mine.txt": b"the user's own file\n", **{f"f{i}.txt": f"new {i}\n".encode()
                                                 for i in range(5)}}
    assert sorted(k for k in tree if k.startswith(".")) == [".fabkit-files"]


def test_a_run_killed_outright_is_reported_and_its_folder_recovered(tmp_path):
    """The run dies by SIGKILL (what the kernel's out-of-memory killer sends) after its
    staging is made: the supervisor says so in one line, exits 128 + 9 and removes the
    staging; the folder is as it was."""
    out = tmp_path / "out"
    _previous_run(out)
    before = _tree(out)
    script = _STALLED.replace("collections.deque(itertools.repeat(None, 10**13), maxlen=0)",
                              "os.kill(os.getpid(), 9)")
    assert script != _STALLED
    proc = subprocess.run([sys.executable, "-c", script, "demo", "--quiet", "--out", str(out)],
                          env={**os.environ, "STALL_MARK": str(tmp_path / "m")},
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 128 + signal.SIGKILL, proc.stderr
    assert proc.stderr.startswith("error: the run was killed by SIGKILL"), proc.stderr
    assert proc.stderr.count("\n") == 1
    assert _tree(out) == before


def test_the_run_writes_to_a_terminal_with_tostop():
    """The run is a background process group of the terminal (the supervisor is the
    foreground one, which takes Ctrl-C): with ``stty tostop`` its writes there must not
    stop it (SIGTTOU)."""
    import pty
    import select
    import termios
    pid, fd = pty.fork()
    if pid == 0:  # pragma: no cover - the forked child: a session on the new terminal
        try:
            attrs = termios.tcgetattr(0)
            attrs[3] |= termios.TOSTOP
            termios.tcsetattr(0, termios.TCSANOW, attrs)
            os.execv(sys.executable, [sys.executable, "-m", "fabkit", "--version"])
        finally:
            os._exit(99)
    out = b""
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([fd], [], [], 0.2)
            if ready:
                try:
                    chunk = os.read(fd, 4096)
                except OSError:  # EIO: the terminal's last writer is gone
                    break
                if not chunk:
                    break
                out += chunk
            elif os.waitpid(pid, os.WNOHANG)[0]:
                pid = 0
                break
    finally:
        if pid:
            try:
                _, status = os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:
                status = 0
            if not status and time.monotonic() >= deadline:
                os.kill(pid, signal.SIGKILL)
        os.close(fd)
    assert b"fabkit " in out, out
