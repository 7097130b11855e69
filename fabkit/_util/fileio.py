"""Atomic file output: write into a temporary sibling, then rename.

Every writer in fabkit goes through :func:`atomic_write` (one file) or
:class:`OutputDir` (a set of files that appear together or not at all).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import secrets
import shutil
import signal
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path, PurePosixPath
from typing import IO, Any

from fabkit._util.supervise import notify
from fabkit.errors import ExportError

__all__ = ["InterruptedAfterCommit", "OutputDir", "atomic_write", "recover_folder",
           "set_lock_wait", "sha256_file", "write_json"]


def _check_parent(path: Path) -> None:
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.exists():
        raise ExportError(f"output folder {str(parent)!r} does not exist; create it first")
    if not os.access(parent, os.W_OK):
        raise ExportError(f"output folder {str(parent)!r} is not writable")


def _umask_mode(fd: int) -> None:
    """Give a ``mkstemp`` file (0600) the mode an ordinary ``open`` would: 0666 less the umask."""
    mask = os.umask(0o022)
    os.umask(mask)
    os.fchmod(fd, 0o666 & ~mask)


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "w", **kw: Any) -> Iterator[IO[Any]]:
    """Open a temporary sibling of ``path`` for writing; rename it over ``path`` on success.

    On any exception the temporary file is removed and ``path`` is untouched.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_write(d / "a.txt") as f:
    ...     _ = f.write("hi")
    >>> (d / "a.txt").read_text()
    'hi'
    """
    path = Path(path)
    _check_parent(path)
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".part", dir=path.parent)
    _umask_mode(fd)
    os.close(fd)
    try:
        with open(tmp, mode, **kw) as f:
            yield f
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_json(path: str | os.PathLike[str], data: Any) -> Path:
    """``data`` as JSON (keys sorted, no NaN) written atomically to ``path``; returns it."""
    p = Path(path)
    text = json.dumps(data, sort_keys=True, allow_nan=False)
    with atomic_write(p, "w", encoding="utf-8") as f:
        f.write(text)
    return p


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary sibling path for libraries that write by file name.

    The temporary file keeps the suffix of ``path`` (writers dispatch on it) and is
    renamed over ``path`` when the block ends without error.
    """
    path = Path(path)
    _check_parent(path)
    fd, tmp = tempfile.mkstemp(prefix="." + path.stem + ".", suffix=".part" + path.suffix,
                               dir=path.parent)
    _umask_mode(fd)
    os.close(fd)
    try:
        yield Path(tmp)
        if not Path(tmp).exists() or Path(tmp).stat().st_size == 0:
            raise ExportError(f"writing {str(path)!r} produced no data")
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class InterruptedAfterCommit(KeyboardInterrupt):
    """A SIGTERM / SIGINT that arrived during a commit, raised once the commit is
    complete: the output folder holds the new run's files."""

    #: the ``error:`` line of the command line (and of its supervisor) for it
    LINE = ("error: interrupted after the output folder was complete; it holds the new "
            "run's files")


#: wait for the lock of a busy output folder instead of refusing (``fabkit --wait``)
LOCK_WAIT = False

_HIDDEN = ".fabkit"  # every name fabkit keeps for itself inside an output folder starts so


#: signals held back while the lock and staging are made and during a commit (SIGALRM is
#: the per-job timeout of a batch worker)
_HELD = {signal.SIGTERM, signal.SIGINT, signal.SIGALRM}

#: output folders open in this process (their staging folders), for the SIGTERM watchdog
_LIVE: dict[int, OutputDir] = {}
#: commits under way in this process (the watchdog never ends the process inside one)
_COMMITTING = [0]
#: an interrupt that arrived during a commit, raised once the commit is complete
_DEFERRED = [False]
#: the last output folder of this process was committed (and none opened since)
_COMPLETE = [False]


def completed_last() -> bool:
    """Whether the last output folder opened in this process was committed: an
    interrupt now leaves the new run's files in place."""
    return _COMPLETE[0]


def forget_completed() -> None:
    """A new command in the same process: no output folder of it was committed yet."""
    _COMPLETE[0] = False


def defer_interrupt() -> bool:
    """For a signal handler: True (and the interrupt is remembered, then raised as
    KeyboardInterrupt when the commit is complete) while a commit is under way."""
    if _COMMITTING[0] > 0:
        _DEFERRED[0] = True
        return True
    return False


def live_staging() -> list[Path]:
    """Staging folders of the output folders open in this process."""
    return [o.staging for o in list(_LIVE.values()) if o.staging != o.root]


def committing() -> bool:
    """Whether a commit is under way in this process (then it must finish or be undone)."""
    return _COMMITTING[0] > 0


def set_lock_wait(wait: bool) -> None:
    """Whether :class:`OutputDir` waits for a busy folder (True) or refuses at once."""
    global LOCK_WAIT
    LOCK_WAIT = bool(wait)


class OutputDir:
    """A folder whose files appear all together or not at all.

    Files are written into a hidden staging folder *inside* ``root`` (so on its own
    filesystem); :meth:`commit` moves the previous run's files (those listed in its
    manifest ``.fabkit-files``) aside as a whole into a hidden folder, renames the new
    files into place, writes the new manifest with one atomic rename, and only then
    deletes the moved-aside files. Any failure (an ``OSError`` such as EXDEV or a full
    disk, a clash with a file fabkit did not write) restores the previous run; SIGTERM
    and SIGINT are held back during the commit, so it completes or is undone.

    An advisory lock (``flock`` on the folder itself) is held from construction to the
    end: a second run into the same folder is refused (or waits, with
    :data:`LOCK_WAIT`). Staging left by a killed run is recognised by the lock: whoever
    holds it is the only writer, so any other staging folder is stale.

    Files of the user are never overwritten: a staged name that exists in ``root`` but
    is not in the previous manifest is refused, as is any path through a symbolic link
    inside ``root``. ``claims`` (glob patterns relative to ``root``) are checked already
    at construction, before any work.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp()) / "out"
    >>> with OutputDir(d) as out:
    ...     _ = out.path("a.txt").write_text("x")
    >>> sorted(p.name for p in d.iterdir() if not p.name.startswith("."))
    ['a.txt']
    """

    MANIFEST = ".fabkit-files"

    def __init__(self, root: str | os.PathLike[str], claims: Sequence[str] = ()) -> None:
        self.root = Path(root)
        self.written: list[str] = []
        self.staging = self.root  # until the staging folder exists (abort stays harmless)
        self._stage: Path | None = None
        self._lock_fd: int | None = None
        self._created = False
        # SIGTERM / SIGINT are held back while the lock and the staging folder are made
        # (in this thread; where another thread takes the signal, the handler's exception
        # still lands here, and the staging is removed again)
        old_sigs = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
        try:
            try:
                self._open(claims)
                _LIVE[id(self)] = self
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, old_sigs)  # a held signal lands
        except BaseException as exc:
            if self._stage is not None:
                shutil.rmtree(self._stage, ignore_errors=True)
            self._release()
            if isinstance(exc, OSError) and not isinstance(exc, ExportError):
                # ENAMETOOLONG, ELOOP, EACCES on a path component ...
                raise ExportError(f"cannot create output folder {_short(self.root)}: "
                                  f"{exc.strerror or exc}") from None
            raise

    def _open(self, claims: Sequence[str]) -> None:
        parent = self.root.parent if str(self.root.parent) else Path(".")
        if not parent.exists():
            raise ExportError(f"cannot create output folder {_short(self.root)}: "
                              f"{_short(parent)} does not exist")
        if self.root.is_symlink():
            raise ExportError(f"output folder {_short(self.root)} is a symbolic link; give "
                              "the real folder")
        if self.root.exists() and not self.root.is_dir():
            raise ExportError(f"output path {_short(self.root)} exists and is not a folder")
        if not self.root.exists():
            try:
                self.root.mkdir()
                self._created = True
            except FileExistsError:
                pass
            except OSError as exc:
                raise ExportError(f"cannot create output folder {_short(self.root)}: "
                                  f"{exc.strerror}") from None
        try:
            self._lock()
            notify("C" if self._created else "R", self.root)  # the supervisor recovers it
            self._recover()
            self.old = self._read_manifest()
            self._check_claims(claims)
            # the name first, so that an interrupt right after mkdir knows what to remove
            self._stage = self.root / f"{_HIDDEN}-stage-{secrets.token_hex(6)}"
            try:
                notify("S", self._stage)  # before it exists: a kill right after leaves none
                _COMPLETE[0] = False
                os.mkdir(self._stage, 0o700)
                self.staging = self._stage
            except OSError as exc:
                raise ExportError(f"output folder {_short(self.root)} is not writable: "
                                  f"{exc.strerror}") from None
        except BaseException:
            self._release()
            raise

    # ------------------------------------------------------------------ lock
    def _lock(self) -> None:
        try:
            fd = os.open(self.root, os.O_RDONLY | os.O_DIRECTORY)
        except OSError as exc:
            raise ExportError(f"cannot open output folder {_short(self.root)}: "
                              f"{exc.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if LOCK_WAIT else fcntl.LOCK_NB))
        except BlockingIOError:
            os.close(fd)
            raise ExportError(f"another fabkit run is writing into {_short(self.root)}; wait "
                              "for it to finish, pass --wait, or use another --out") from None
        except OSError as exc:
            os.close(fd)
            raise ExportError(f"cannot lock output folder {_short(self.root)}: "
                              f"{exc.strerror}") from None
        self._lock_fd = fd

    def _release(self) -> None:
        _LIVE.pop(id(self), None)
        if self._lock_fd is not None:
            with contextlib.suppress(OSError):
                os.close(self._lock_fd)  # closing the descriptor drops the flock
            self._lock_fd = None
        if self._created:
            with contextlib.suppress(OSError):
                self.root.rmdir()  # only if empty: a failed first run leaves nothing
            self._created = False

    # ------------------------------------------------------------------ manifest
    def _read_manifest(self) -> set[str]:
        m = self.root / self.MANIFEST
        if m.is_symlink() or not m.is_file():
            return set()
        out = set()
        for line in m.read_text(encoding="utf-8", errors="replace").splitlines():
            if line.startswith("#") or not line:
                continue
            if _safe_rel(line):
                out.add(line)
        return out

    def _recover(self) -> None:
        """Under the lock: undo or finish what a killed run left (staging, moved-aside)."""
        _recover_root(self.root)

    def _check_claims(self, claims: Sequence[str]) -> None:
        mine = {r.split("/")[0] for r in self.old}
        for pat in claims:
            for p in self.root.glob(pat):
                rel = p.relative_to(self.root).as_posix()
                if p.name.startswith(_HIDDEN) or rel in self.old or (p.is_dir()
                                                                      and rel in mine
                                                                      and not p.is_symlink()):
                    continue
                if p.is_dir() and not p.is_symlink():
                    continue  # a real folder is fine; its files are checked one by one
                raise ExportError(_clash(self.root, rel))

    # ------------------------------------------------------------------ writing
    def path(self, name: str) -> Path:
        """Path inside the staging folder for output file ``name`` (sub-folders allowed)."""
        rel = Path(name).as_posix()
        if not _safe_rel(rel):
            raise ExportError(f"output file name {name!r} must stay inside the output folder")
        p = self.staging / rel
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
        except (FileExistsError, NotADirectoryError):
            raise ExportError(f"output file name {name!r} needs a folder where this run "
                              "already wrote a file of that name") from None
        if rel not in self.written:
            self.written.append(rel)
        return p

    def commit(self) -> list[Path]:
        """Put the staged files in place of the previous run's; return their final paths."""
        staged = sorted(p.relative_to(self.staging).as_posix()
                        for p in self.staging.rglob("*")
                        if (p.is_file() or p.is_symlink())
                        and not any(part.startswith(_HIDDEN)
                                    for part in p.relative_to(self.staging).parts))
        for rel in staged:  # refuse before anything moves
            dst = self.root / rel
            if not _no_link_inside(self.root, rel):
                raise ExportError(f"{_short(self.root / rel)}: a symbolic link inside the "
                                  "output folder is in the way; fabkit does not follow links "
                                  "there. Remove it or use another --out")
            for d in list(Path(rel).parents)[:-1]:
                q = self.root / d
                if os.path.lexists(q) and not q.is_dir() and d.as_posix() not in self.old:
                    raise ExportError(_clash(self.root, d.as_posix()))  # a file of the user
            if os.path.lexists(dst) and (rel not in self.old or dst.is_dir()
                                         or dst.is_symlink()):
                raise ExportError(_clash(self.root, rel))
        tok = self.staging.name[len(_HIDDEN + "-stage-"):]
        aside = self.root / f"{_HIDDEN}-old-{tok}"
        old_sigs = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
        moved: list[str] = []
        placed: list[str] = []
        made: list[Path] = []
        _COMMITTING[0] += 1
        notify("B")  # the supervisor lets the commit end before it kills this process
        try:
            try:
                aside.mkdir()
                (aside / ".pending").write_text("".join(r + "\n" for r in staged),
                                                encoding="utf-8")
                for rel in sorted(self.old):
                    src = self.root / rel
                    if not _no_link_inside(self.root, rel) or not os.path.lexists(src) \
                            or (src.is_dir() and not src.is_symlink()):
                        continue
                    (aside / rel).parent.mkdir(parents=True, exist_ok=True)
                    os.replace(src, aside / rel)
                    moved.append(rel)
                for rel in staged:
                    dst = self.root / rel
                    for d in reversed(list(Path(rel).parents)[:-1]):
                        q = self.root / d
                        if not q.exists():
                            q.mkdir()
                            made.append(q)
                        elif not q.is_dir() or q.is_symlink():
                            raise NotADirectoryError(errno.ENOTDIR, "a file is where the "
                                                     "output needs a folder", str(q))
                    if os.path.lexists(dst):
                        raise FileExistsError(errno.EEXIST, "appeared during the commit",
                                              str(dst))
                    os.replace(self.staging / rel, dst)
                    placed.append(rel)
                tmp = self.staging / (self.MANIFEST + ".new")
                tmp.write_text(f"# txn {tok}\n" + "".join(r + "\n" for r in staged),
                               encoding="utf-8")
                os.replace(tmp, self.root / self.MANIFEST)
                notify("D")  # the new run is in place
                _COMPLETE[0] = True
            except BaseException as exc:
                # an OSError, or an interrupt that reached Python anyway (a signal taken by
                # another thread runs its Python handler here, whatever this thread blocks)
                self._undo(aside, moved, placed, made)
                if not isinstance(exc, OSError):
                    raise
                raise ExportError(f"could not put the new files into {_short(self.root)}: "
                                  f"{exc.strerror or exc} ({_short(exc.filename or '')}); "
                                  "the previous run's files were restored and nothing new "
                                  "was kept") from None
            shutil.rmtree(aside, ignore_errors=True)
            for rel in moved:  # folders the previous run made and this one no longer uses
                for d in list(Path(rel).parents)[:-1]:
                    with contextlib.suppress(OSError):
                        (self.root / d).rmdir()
            shutil.rmtree(self.staging, ignore_errors=True)
            notify("s", self.staging)
        finally:
            _COMMITTING[0] -= 1
            notify("E")
            signal.pthread_sigmask(signal.SIG_SETMASK, old_sigs)
        self._created = False
        self._release()
        if _DEFERRED[0] and not committing():
            _DEFERRED[0] = False
            raise InterruptedAfterCommit  # the signal that came during the (complete) commit
        return [self.root / r for r in staged]

    def _undo(self, aside: Path, moved: list[str], placed: list[str], made: list[Path]) -> None:
        for rel in reversed(placed):
            with contextlib.suppress(OSError):
                os.replace(self.root / rel, self.staging / rel)
        for q in reversed(made):
            with contextlib.suppress(OSError):
                q.rmdir()
        for rel in reversed(moved):
            with contextlib.suppress(OSError):
                os.replace(aside / rel, self.root / rel)
        shutil.rmtree(aside, ignore_errors=True)

    def abort(self) -> None:
        """Drop everything staged; the folder stays as it was."""
        if self.staging != self.root:
            shutil.rmtree(self.staging, ignore_errors=True)
            notify("s", self.staging)
        self._release()

    def __enter__(self) -> OutputDir:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            try:
                self.commit()
            except BaseException:
                self.abort()
                raise
        else:
            self.abort()


def _recover_root(root: Path) -> None:
    """Under the lock: undo or finish what a killed run left (staging, moved-aside)."""
    done = _txn_of(root / OutputDir.MANIFEST)
    for p in sorted(root.glob(_HIDDEN + "-old-*")):
        tok = p.name[len(_HIDDEN + "-old-"):]
        if p.is_symlink() or not p.is_dir():
            continue
        if tok != done:  # its commit never finished: the previous run goes back
            pending = _manifest_entries(p / ".pending")
            for rel in pending:
                q = root / rel
                if _no_link_inside(root, rel) and q.is_file() and not q.is_symlink():
                    q.unlink()
            for src in sorted(x for x in p.rglob("*") if not x.is_dir()):
                rel = src.relative_to(p).as_posix()
                if rel == ".pending":
                    continue
                dst = root / rel
                if _no_link_inside(root, rel) and not os.path.lexists(dst):
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(src, dst)
        shutil.rmtree(p, ignore_errors=True)
    for p in root.glob(_HIDDEN + "-stage-*"):
        if not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)


def recover_folder(root: Path, created: bool = False, wait: float = 0.0) -> bool:
    """Recover output folder ``root`` after its writer was killed (the supervisor calls
    this): under its lock (tried for ``wait`` seconds), remove stale staging and undo or
    finish a cut commit, as the next run into it would; remove ``root`` itself when the
    killed run ``created`` it and it is empty. Return whether the lock was had."""
    try:
        fd = os.open(root, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    except OSError:
        return False
    try:
        until = time.monotonic() + wait
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= until:
                    return False
                time.sleep(0.01)
            except OSError:
                return False
        with contextlib.suppress(OSError):
            _recover_root(root)
        if created:
            with contextlib.suppress(OSError):
                root.rmdir()  # only if empty
        return True
    finally:
        os.close(fd)


def _short(p: Any, n: int = 120) -> str:
    s = repr(str(p))
    return s if len(s) <= n else s[: n - 5] + "…'"


def _clash(root: Path, rel: str) -> str:
    return (f"{_short(root / rel)} exists and was not written by fabkit (it is not in the "
            f"previous run's {OutputDir.MANIFEST}); fabkit does not overwrite your files: "
            "move it away or use another --out")


def _safe_rel(rel: str) -> bool:
    p = PurePosixPath(rel)
    return bool(rel) and not p.is_absolute() and "\\" not in rel and \
        all(part not in ("", ".", "..") for part in rel.split("/"))


def _no_link_inside(root: Path, rel: str) -> bool:
    """No component of ``rel`` below ``root`` (the leaf included) is a symbolic link."""
    if not _safe_rel(rel):
        return False
    q = root
    for part in rel.split("/"):
        q = q / part
        if q.is_symlink():
            return False
    return True


def _manifest_entries(path: Path) -> list[str]:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return []
    return [x for x in lines if x and not x.startswith("#") and _safe_rel(x)]


def _txn_of(manifest: Path) -> str | None:
    try:
        with open(manifest, encoding="utf-8", errors="replace") as f:
            first = f.readline().strip()
    except OSError:
        return None
    return first[6:] if first.startswith("# txn ") else None


def sha256_file(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
