"""Fuzzing the output folder and the job runner's commit (:class:`fabkit._util.fileio.OutputDir`).

A case is a byte string read as a program of operations on one ``--out`` folder:

- the user puts files there (random names: unicode, long, dots, names fabkit also
  writes), folders, and symbolic links (to a file or folder *outside*, or dangling);
- a run stages files of random names (sub-folders included) and commits, while
  one ``os.replace`` of the commit, chosen by the case, raises an ``OSError`` (EXDEV,
  ENOSPC: another filesystem, a full disk), or a real SIGTERM arrives there (held back
  by the commit, it lands after it);
- a second run opens the same folder while the first holds it (a concurrent run);
- a run is killed after its staging (no commit, no clean-up: what SIGKILL leaves) and the
  next run recovers.

After every operation these must hold, or the case is a bug:

1. nothing outside the folder changed (a sentinel tree beside it, the link targets);
2. the user's files are exactly as they were (never overwritten, moved or deleted);
3. after a commit the folder holds exactly the new run's files (a success) or exactly
   the previous run's (a failure, or the run was refused), byte for byte;
4. no staging or moved-aside folder is left once the next run has opened the folder.

``python fuzz/outdir.py --cases N [--base /dev/shm] [--keep-going]`` runs random cases
(seeded); failures are saved into ``fuzz/corpus/outdir/``, which ``tests/test_fuzz.py``
replays on the temporary folder and on ``/dev/shm`` (another filesystem, tmpfs).
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import hashlib
import os
import random
import shutil
import signal
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["random_case", "run_case"]

_NAMES = ["report.json", "a.txt", "sheets/layers_01.svg", "sheets/x.dxf", "deep/er/f.bin",
          "ü.txt", "x" * 200 + ".txt", "..txt", "-rf", "README.txt", "sheets", " space.txt",
          "parts.csv", "日本.svg", "a.b.c"]
_HERE = Path(__file__).resolve().parent
CORPUS = _HERE / "corpus" / "outdir"


class _Reader:
    def __init__(self, data: bytes) -> None:
        self.data, self.i = data, 0

    def byte(self) -> int:
        if self.i >= len(self.data):
            raise EOFError
        self.i += 1
        return self.data[self.i - 1]

    def pick(self, seq: list[str]) -> str:
        return seq[self.byte() % len(seq)]


def _snapshot(root: Path, skip_hidden: bool = True) -> dict[str, bytes | str]:
    """Every file (bytes), link (its target) and folder (``"<dir>"``) under ``root``,
    without following links."""
    out: dict[str, bytes | str] = {}
    if not root.exists():
        return out
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        for n in dirnames + filenames:
            p = Path(dirpath) / n
            rel = p.relative_to(root).as_posix()
            if skip_hidden and rel.split("/")[0].startswith(".fabkit"):
                continue
            if p.is_symlink():
                out[rel] = "->" + os.readlink(p)
            elif p.is_dir():
                out[rel] = "<dir>"
            else:
                out[rel] = p.read_bytes()
    return out


@contextlib.contextmanager
def _replace_fault(at: int, kind: int) -> Iterator[list[int]]:
    """The ``at``-th ``os.replace`` from now raises (kind 0: EXDEV, 1: ENOSPC) or sends
    this process a SIGTERM first and then goes on (kind 2)."""
    real = os.replace
    calls = [0]

    def fake(src: object, dst: object, **kw: object) -> None:
        calls[0] += 1
        if calls[0] == at:
            if kind == 2:
                os.kill(os.getpid(), signal.SIGTERM)
            else:
                code = errno.EXDEV if kind == 0 else errno.ENOSPC
                raise OSError(code, os.strerror(code), str(dst))
        real(src, dst, **kw)  # type: ignore[arg-type]

    os.replace = fake  # type: ignore[assignment]
    try:
        yield calls
    finally:
        os.replace = real


_why: list[str] = []


def run_case(data: bytes, base: Path) -> None:
    """Replay one case in a fresh folder under ``base``; raise AssertionError on a
    broken invariant (the message says which)."""
    from fabkit._util.fileio import OutputDir
    from fabkit.errors import FabkitError
    work = Path(tempfile.mkdtemp(prefix="fabkit-outfuzz-", dir=base))
    from fabkit.run.signals import _handler
    old_handler = signal.signal(signal.SIGTERM, _handler)  # fabkit's own handler
    try:
        out, outside = work / "out", work / "outside"
        outside.mkdir()
        (outside / "keep.txt").write_text("not yours to touch")
        (outside / "sheets").mkdir()
        out.mkdir()
        before_outside = _snapshot(outside, skip_hidden=False)
        user: dict[str, bytes | str] = {}   # what the user put there
        mine: dict[str, bytes] = {}         # what the last successful run wrote
        r = _Reader(data)
        run_no = 0
        try:
            while True:
                op = r.byte() % 6
                if op == 0:                              # the user adds a file
                    name = r.pick(_NAMES)
                    p = out / name
                    ups = [q for q in p.parents if out in q.parents]
                    if os.path.lexists(p) or any(q.is_symlink() or (q.exists() and not q.is_dir())
                                                 for q in ups):
                        continue
                    p.parent.mkdir(parents=True, exist_ok=True)
                    p.write_bytes(b"user " + name.encode())
                elif op == 1:                            # the user adds a link
                    name = r.pick(["sheets", "link.txt", "report.json", "deep"])
                    p = out / name
                    if os.path.lexists(p):
                        continue
                    target = r.pick([str(outside / "keep.txt"), str(outside / "sheets"),
                                     str(outside / "missing"), ".."])
                    os.symlink(target, p)
                elif op in (2, 3):                       # a run commits (maybe faulted)
                    run_no += 1
                    names = sorted({r.pick(_NAMES) for _ in range(1 + r.byte() % 4)})
                    fault_at, kind = r.byte() % 12, r.byte() % 3
                    content = {n: f"run {run_no} {n}".encode() for n in names}
                    prev = _snapshot(out)
                    try:
                        od = OutputDir(out)
                        try:
                            for n, c in content.items():
                                od.path(n).write_bytes(c)
                            with _replace_fault(fault_at if op == 3 else 0, kind):
                                od.commit()
                        except BaseException:
                            od.abort()
                            raise
                        ok = True
                    except KeyboardInterrupt:            # the SIGTERM, after the commit
                        _why.append("interrupt")
                        ok = all((out / n).is_file() and (out / n).read_bytes() == c
                                 for n, c in content.items())
                    except FabkitError as exc:
                        _why.append(str(exc)[:200])
                        ok = False
                    now = _snapshot(out)
                    if ok:
                        for n, c in content.items():
                            assert now.get(n) == c, f"run {run_no}: {n!r} is not the new file"
                        for n in mine:
                            if n not in content:
                                assert n not in now or now[n] != mine[n], \
                                    f"run {run_no}: old file {n!r} of the previous run kept"
                        mine = dict(content)
                    else:
                        assert now == prev, f"run {run_no} failed ({_why[-1]}) and changed " \
                            f"the folder: {sorted(set(now) ^ set(prev))[:5]}"
                elif op == 4:                            # a concurrent second run
                    first = OutputDir(out)
                    try:
                        first.path("a.txt").write_bytes(b"first")
                        try:
                            OutputDir(out).abort()
                        except FabkitError as exc:
                            if "another fabkit run" not in str(exc):
                                raise AssertionError(f"second run: {exc}") from None
                        else:
                            raise AssertionError("a second run opened a locked folder")
                    finally:
                        first.abort()
                else:                                    # killed after its staging
                    od = OutputDir(out)
                    od.path("killed.txt").write_bytes(b"never committed")
                    od._release()                        # the lock goes with the process
                    nxt = OutputDir(out)                 # the next run recovers
                    left = [p.name for p in out.iterdir() if p.name.startswith(".fabkit-")
                            and p.name not in (".fabkit-files", ".fabkit-lock")
                            and p != nxt.staging]
                    nxt.abort()
                    assert not left, f"staging left behind after recovery: {left}"
                # invariants after every operation
                assert _snapshot(outside, skip_hidden=False) == before_outside, \
                    "something outside --out changed"
                now = _snapshot(out)
                for rel, v in _snapshot(out).items():
                    if rel not in mine and rel not in user and v != "<dir>":
                        user[rel] = v                   # a file the user just made
                for rel, v in user.items():
                    assert now.get(rel) == v, f"the user's {rel!r} was changed or removed"
        except EOFError:
            pass
    finally:
        signal.signal(signal.SIGTERM, old_handler)
        shutil.rmtree(work, ignore_errors=True)
        from fabkit._util.stop import clear_stop
        from fabkit.run import signals
        clear_stop()                 # this process goes on (the tests replay cases in theirs)
        signals.reset()


def random_case(rng: random.Random, n_ops: int = 12) -> bytes:
    """A random program of about ``n_ops`` operations."""
    return bytes(rng.randrange(256) for _ in range(n_ops * 8))


def save_case(data: bytes) -> Path:
    CORPUS.mkdir(parents=True, exist_ok=True)
    p = CORPUS / hashlib.sha1(data).hexdigest()[:16]
    p.write_bytes(data)
    return p


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--base", default=tempfile.gettempdir())
    ap.add_argument("--keep-going", action="store_true")
    a = ap.parse_args()
    rng = random.Random(a.seed)
    bad = 0
    for i in range(a.cases):
        data = random_case(rng)
        try:
            run_case(data, Path(a.base))
        except AssertionError as exc:
            bad += 1
            print(f"case {i}: {exc} -> {save_case(data)}")
            if not a.keep_going:
                return 1
    print(f"{a.cases} cases, {bad} failed")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
