"""Fuzzing the ``fabkit`` program's signal handling (:mod:`fabkit._util.supervise`).

A case is a real ``fabkit`` process (the supervisor and its child) whose one command
writes a few files into an ``--out`` that holds a previous run and a file of the user,
and a SIGTERM or SIGINT sent at a random moment: while it writes, while it sits in a C
call that holds the GIL (before its writes, or between two renames of its commit), or
in Python sleeps. After each case these must hold, or the case is a bug:

1. the program ends within :data:`LIMIT` s of the signal (plus the rest of a commit
   under way, which the supervisor lets finish);
2. exit 0 (the run was complete before the signal) or 130 with one ``error:
   interrupted`` line and no traceback;
3. ``--out`` is byte for byte the previous run or the new one, with no staging or
   moved-aside folder, and the user's file as it was;
4. no process of the run is left.

``python fuzz/supervised.py --cases N [--seed S] [--keep-going]``; failing cases go to
``fuzz/corpus/supervised/`` (JSON), replayed by ``tests/test_fuzz.py``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

__all__ = ["random_case", "run_case"]

_HERE = Path(__file__).resolve().parent
CORPUS = _HERE / "corpus" / "supervised"

#: the promise is 1 s; 0.5 s for process scheduling on a loaded machine
LIMIT = 1.5

# The command: writes FILES files (a little Python work between them), then commits;
# STALL picks where a C loop holding the GIL runs: "open" (after the output folder is
# made), "commit" (at the RENAME-th rename of the commit, STALL_N items), "sleep" (Python
# sleeps, a stage that lets the handler run) or "none".
_RUN = r"""
import collections, itertools, os, sys, time
from fabkit._util import fileio
from fabkit.run import commands
env = os.environ
mark = env["FZ_MARK"]
def say(what):
    with open(mark + "." + what, "w") as f:
        f.write(repr(time.monotonic()))
def c_stall(n):
    collections.deque(itertools.repeat(None, n), maxlen=0)
real_replace = os.replace
seen = [0]
def replace(src, dst):
    seen[0] += 1
    if seen[0] == int(env["FZ_RENAME"]):
        say("commit_stall")
        c_stall(int(env["FZ_STALL_N"]))
        say("commit_stall_done")
    real_replace(src, dst)
def demo(args):
    with fileio.OutputDir(args.out) as od:
        say("open")
        if env["FZ_STALL"] == "open":
            c_stall(10**13)
        for i in range(int(env["FZ_FILES"])):
            od.path(f"f{i}.txt").write_text(f"new {i}\n")
            if env["FZ_STALL"] == "sleep":
                time.sleep(0.05)
            sum(range(20000))
        if env["FZ_STALL"] == "commit":
            os.replace = replace
        say("commit")
    os.replace = real_replace
    say("done")
    return 0
commands._cmd_demo = demo
from fabkit.run import cli
sys.exit(cli.main())
"""


def random_case(rng: random.Random) -> dict[str, Any]:
    """One random case (a JSON-able dict)."""
    files = rng.randint(1, 6)
    return {"files": files, "stall": rng.choice(["none", "open", "commit", "sleep"]),
            "rename": rng.randint(1, files + 2), "stall_n": rng.choice([10**6, 3 * 10**7, 10**8]),
            "delay": round(rng.uniform(0.0, 0.8), 3),
            "signal": rng.choice(["SIGTERM", "SIGTERM", "SIGINT"])}


def _tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): b"<dir>" if p.is_dir() else p.read_bytes()
            for p in sorted(root.rglob("*"))}


def _read_time(p: Path) -> float | None:
    try:
        return float(p.read_text())
    except (OSError, ValueError):
        return None


def run_case(case: dict[str, Any], base: Path) -> float:
    """Run one case in a fresh folder under ``base``; return the seconds from the signal
    to the program's end. AssertionError names a broken invariant."""
    from fabkit._util.fileio import OutputDir
    work = Path(tempfile.mkdtemp(dir=base, prefix="fz-sup-"))
    out = work / "out"
    with OutputDir(out) as od:
        od.path("report.json").write_text('{"previous": true}\n')
        od.path("sheets/a.svg").write_text("<svg/>\n")
    (out / "mine.txt").write_text("the user's own file\n")
    old = _tree(out)
    script = work / "run.py"
    script.write_text(_RUN)
    mark = work / "mark"
    env = {**os.environ, "FZ_MARK": str(mark), "FZ_FILES": str(case["files"]),
           "FZ_STALL": case["stall"], "FZ_RENAME": str(case["rename"]),
           "FZ_STALL_N": str(case["stall_n"])}
    proc = subprocess.Popen([sys.executable, str(script), "demo", "--out", str(out)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not Path(f"{mark}.open").exists():
            assert proc.poll() is None, f"ended before its output folder: {proc.communicate()}"
            assert time.monotonic() < deadline, "never opened its output folder"
            time.sleep(0.005)
        time.sleep(case["delay"])
        sent = time.monotonic()
        proc.send_signal(getattr(signal, case["signal"]))
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            raise AssertionError("still running 60 s after the signal") from None
        took = time.monotonic() - sent
        begun = _read_time(Path(f"{mark}.commit_stall"))
        ended = _read_time(Path(f"{mark}.commit_stall_done"))
        allowed = LIMIT
        if begun is not None and ended is not None and begun < sent < ended:
            allowed += ended - sent  # the supervisor lets the commit end
        elif begun is not None and ended is None and sent > begun:
            allowed += 60  # killed inside the stall: not expected, checked by the tree
        assert took <= allowed, f"ended {took:.2f} s after the signal (allowed {allowed:.2f})"
        assert "Traceback" not in err, err
        new = {k: v for k, v in old.items() if not k.startswith(".") and k not in
               ("report.json", "sheets", "sheets/a.svg")}
        new.update({f"f{i}.txt": f"new {i}\n".encode() for i in range(case["files"])})
        tree = _tree(out)
        visible = {k: v for k, v in tree.items() if not k.startswith(".")}
        hidden = sorted(k for k in tree if k.startswith("."))
        assert hidden == [".fabkit-files"], f"left behind: {hidden}"
        if proc.returncode == 0:
            assert visible == new, "exit 0 without the new run's files"
        else:
            assert proc.returncode == 130, f"exit {proc.returncode}: {err}"
            assert err.count("error: interrupted") == 1, err
            before = {k: v for k, v in old.items() if not k.startswith(".")}
            assert visible in (new, before), f"a mix of runs: {sorted(visible)}"
            from fabkit._util.fileio import InterruptedAfterCommit
            said_new = InterruptedAfterCommit.LINE in err
            assert said_new == (visible == new), f"the line does not say what is there: {err}"
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        else:
            raise AssertionError("a process of the run was still alive")
        return took
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
        import shutil
        shutil.rmtree(work, ignore_errors=True)


def save_case(case: dict[str, Any]) -> Path:
    CORPUS.mkdir(parents=True, exist_ok=True)
    text = json.dumps(case, sort_keys=True)
    p = CORPUS / (hashlib.sha1(text.encode()).hexdigest()[:16] + ".json")
    p.write_text(text + "\n")
    return p


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--base", default=tempfile.gettempdir())
    ap.add_argument("--keep-going", action="store_true")
    a = ap.parse_args()
    rng = random.Random(a.seed)
    bad = 0
    kinds: dict[str, int] = {}
    took: dict[str, list[float]] = {}
    for i in range(a.cases):
        case = random_case(rng)
        kinds[case["stall"]] = kinds.get(case["stall"], 0) + 1
        try:
            took.setdefault(case["stall"], []).append(run_case(case, Path(a.base)))
        except AssertionError as exc:
            bad += 1
            print(f"case {i} {case}: {exc} -> {save_case(case)}")
            if not a.keep_going:
                return 1
    spread = "; signal to exit (median / max s): " + ", ".join(
        f"{k} {sorted(v)[len(v) // 2]:.2f} / {max(v):.2f}" for k, v in sorted(took.items()))
    print(f"{a.cases} cases ({kinds}), {bad} failed{spread}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
