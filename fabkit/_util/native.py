"""What native libraries print: geometry-central (through potpourri3d) writes solver
diagnostics such as ``Solver internals->factorization error: 1`` straight to the
process's file descriptors, where no Python code can catch them. :func:`native_output`
holds them back for the span of a call so that the caller can put them into its own
error message instead of a stray line on the user's terminal."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import threading
from collections.abc import Iterator

__all__ = ["native_output"]

_LOCK = threading.RLock()   # fds 1 and 2 are process-wide: one capture at a time


@contextlib.contextmanager
def native_output() -> Iterator[list[str]]:
    """Capture what native code writes to fds 1 and 2 inside the block.

    Yields a list that holds, after the block, one string: the captured text (empty
    when nothing was written). Where the descriptors cannot be duplicated (closed
    standard streams) the block runs uncaptured and the list stays empty.
    """
    text: list[str] = []
    with _LOCK:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        try:
            saved = (os.dup(1), os.dup(2))
        except OSError:
            yield text
            return
        with tempfile.TemporaryFile() as tmp:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
            try:
                yield text
            finally:
                os.dup2(saved[0], 1)
                os.dup2(saved[1], 2)
                os.close(saved[0])
                os.close(saved[1])
                tmp.seek(0)
                text.append(tmp.read(64 * 1024).decode("utf-8", "replace").strip())
