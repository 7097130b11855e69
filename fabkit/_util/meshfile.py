"""How many faces a mesh file holds, read from its header (PLY, OFF, binary STL) or by
counting its face lines (OBJ, ASCII STL) in bounded chunks — before any parser
allocates for them.

Examples
--------
>>> import tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "t.obj"
>>> _ = p.write_text("v 0 0 0\\nv 1 0 0\\nv 0 1 0\\nf 1 2 3\\n")
>>> face_count_hint(p, "obj")
1
"""

from __future__ import annotations

import os
import re
from pathlib import Path

__all__ = ["face_count_hint"]

_CHUNK = 1 << 22  # 4 MiB


def face_count_hint(path: str | os.PathLike[str], ext: str) -> int | None:
    """The number of faces the file declares or holds, or None when the format does not
    tell cheaply (GLB) or the header is unreadable (the parser then reports it).

    Parameters
    ----------
    path : path-like
        A regular file (check it with :func:`fabkit.settings.check_file_size` first).
    ext : str
        Its format: ``"ply"``, ``"off"``, ``"stl"``, ``"obj"`` (others give None).
    """
    p = Path(path)
    try:
        if ext == "ply":
            return _ply(p)
        if ext == "off":
            return _off(p)
        if ext == "stl":
            return _stl(p)
        if ext == "obj":
            return _count_lines(p, (b"f ", b"f\t"))
    except (OSError, ValueError):
        return None
    return None


def _ply(p: Path) -> int | None:
    with open(p, "rb") as fh:
        head = fh.read(1 << 16)
    end = head.find(b"end_header")
    if end < 0:
        return None
    m = re.search(rb"^element\s+face\s+(\d{1,30})\s*$", head[:end], re.M)
    return int(m.group(1)) if m else None


def _off(p: Path) -> int | None:
    with open(p, "rb") as fh:
        head = fh.read(1 << 16)
    words: list[bytes] = []
    for line in head.splitlines():
        line = line.split(b"#", 1)[0].strip()
        if line:
            words.extend(line.split())
        if len(words) >= 4:
            break
    if not words or not words[0].endswith(b"OFF"):
        return None
    counts = words[1:4]
    if len(counts) < 2 or not all(w.isdigit() and len(w) < 30 for w in counts[:2]):
        return None
    return int(counts[1])


def _stl(p: Path) -> int | None:
    size = p.stat().st_size
    with open(p, "rb") as fh:
        head = fh.read(84)
    if len(head) == 84:
        n = int.from_bytes(head[80:84], "little")
        if 84 + 50 * n == size:
            return n
    if head.lstrip().lower().startswith(b"solid"):
        return _count_lines(p, (b"facet",), strip=True)
    return None


def _count_lines(p: Path, starts: tuple[bytes, ...], strip: bool = False) -> int:
    """Lines that begin with one of ``starts`` (after leading blanks with ``strip``),
    counted chunk by chunk in constant memory."""
    n = 0
    rest = b""
    with open(p, "rb") as fh:
        while True:
            chunk = fh.read(_CHUNK)
            if not chunk:
                break
            buf = rest + chunk
            cut = buf.rfind(b"\n") + 1
            lines, rest = buf[:cut], buf[cut:]
            n += _count_in(b"\n" + lines, starts, strip)
    n += _count_in(b"\n" + rest, starts, strip)
    return n


def _count_in(buf: bytes, starts: tuple[bytes, ...], strip: bool) -> int:
    if strip:
        return sum(1 for ln in buf.split(b"\n") if ln.lstrip().startswith(starts))
    return sum(buf.count(b"\n" + s) for s in starts)
