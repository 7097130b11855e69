"""Settings that apply across fabkit: numerical tolerances (:data:`tol`) and size
limits (:data:`limits`), in one documented place.

Examples
--------
>>> from fabkit.settings import tol, limits, check_count
>>> tol.merge > 0
True
>>> check_count("faces", 10, limits.max_faces)
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

from fabkit.errors import InvalidInput, LimitExceeded

__all__ = ["Limits", "Tolerance", "check_count", "check_file_size", "check_output_size", "limits",
           "set_limits", "tol"]



@dataclass
class Tolerance:
    """Numerical tolerances (relative ones are relative to the bounding-box diagonal).

    Attributes
    ----------
    zero : float
        Absolute zero for dimensionless quantities (barycentric coords, cosines).
    merge : float
        Relative distance under which vertices are welded when a file is loaded.
    degenerate_area : float
        Relative (to diagonal²) area under which a face counts as degenerate.
    on_surface : float
        Relative distance within which a point counts as lying on a surface.
    planar : float
        Absolute angle (radians) under which a facet counts as planar.
    strict : bool
        Extra invariant checks (the tests switch this on).
    """

    zero: float = 1e-12
    merge: float = 1e-9
    degenerate_area: float = 1e-14
    on_surface: float = 1e-2
    planar: float = 1e-8
    strict: bool = False


tol = Tolerance()

def _env(name: str, default: int) -> int:
    try:
        return int(os.environ.get(name, default))
    except ValueError:
        return default


@dataclass(frozen=True)
class Limits:
    """Size limits.

    Attributes
    ----------
    max_faces : int
        Largest mesh accepted (faces), checked from the file's header or face lines
        before it is parsed. One million: the heat-method distance solver (potpourri3d)
        needs about 3.5 GB there and failed with ``bad_alloc`` at 7 GB on 2M faces.
    max_panels : int
        Most strip panels or origami facets in one run.
    max_output_mb : int
        Largest total size of a run's output folder, in MiB.
    max_input_mb : int
        Largest mesh or CAD file read, in MiB, checked before parsing (a 1 GB garbage
        OBJ took 6.9 GB of memory in trimesh).
    max_crease_mb : int
        Largest crease-pattern file (FOLD, SVG, ORIPA, DXF) read, in MiB.
    max_segments : int
        Most line segments in one crease-pattern drawing (SVG, ORIPA, DXF).
    max_pairs : int
        Most pairs of segments whose boxes overlap, counted (in bounded chunks) before
        the drawing is split into a planar graph: each pair costs about 200 bytes there
        and may add a vertex (a 4,000-line grid has 4M pairs, 4M crossings).
    max_elements : int
        Most vertices, edges or faces in a FOLD file (each counted on its own).
    """

    max_faces: int = _env("FABKIT_MAX_FACES", 1_000_000)
    max_panels: int = _env("FABKIT_MAX_PANELS", 20_000)
    max_output_mb: int = _env("FABKIT_MAX_OUTPUT_MB", 4096)
    max_input_mb: int = _env("FABKIT_MAX_INPUT_MB", 256)
    max_crease_mb: int = _env("FABKIT_MAX_CREASE_MB", 32)
    max_segments: int = _env("FABKIT_MAX_SEGMENTS", 10_000)
    max_pairs: int = _env("FABKIT_MAX_PAIRS", 1_000_000)
    max_elements: int = _env("FABKIT_MAX_ELEMENTS", 200_000)


limits = Limits()


def set_limits(**kw: int) -> Limits:
    """Replace the active limits (returns the new ones)."""
    global limits
    limits = replace(limits, **kw)
    return limits


def check_count(what: str, n: int, limit: int) -> None:
    """Raise :class:`LimitExceeded` when ``n`` exceeds ``limit``."""
    if n > limit:
        raise LimitExceeded(f"{what}: {n} is more than the limit of {limit}; raise the limit "
                            f"(fabkit.settings.set_limits or FABKIT_MAX_{what.upper()}) or make "
                            "the input smaller")


def check_file_size(path: str | os.PathLike[str], what: str, limit_mb: int, env: str) -> int:
    """Refuse, before it is opened for parsing, a file that is not a regular file (a FIFO
    or device would block or never end) or is larger than ``limit_mb`` MiB; return its
    size in bytes."""
    import stat as _stat
    p = Path(path)
    try:
        st = p.stat()
    except OSError as exc:
        raise InvalidInput(f"{what} {_short(p)} cannot be read: {exc.strerror}") from None
    if not _stat.S_ISREG(st.st_mode):
        raise InvalidInput(f"{what} {_short(p)} is not a regular file (a pipe, device or "
                           "socket); give a file")
    if st.st_size > limit_mb * 2**20:
        raise LimitExceeded(f"{what} {_short(p)} is {st.st_size / 2**20:.1f} MiB, more than "
                            f"the limit of {limit_mb} MiB; make the file smaller or raise "
                            f"the limit ({env} or fabkit.settings.set_limits)")
    return st.st_size


def _short(p: Path, n: int = 120) -> str:
    s = repr(str(p))
    return s if len(s) <= n else s[: n - 5] + "…'"


def check_output_size(folder: str | os.PathLike[str], limit_mb: int | None = None) -> int:
    """Total bytes under ``folder``; raise when over the limit."""
    total = sum(p.stat().st_size for p in Path(folder).rglob("*") if p.is_file())
    lim = (limits.max_output_mb if limit_mb is None else limit_mb) * 1024 * 1024
    if total > lim:
        raise LimitExceeded(f"output: {total / 2**20:.1f} MiB is more than the limit of "
                            f"{lim / 2**20:.0f} MiB; raise FABKIT_MAX_OUTPUT_MB or write fewer "
                            "formats")
    return total
