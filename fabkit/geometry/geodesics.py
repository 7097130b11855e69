"""Straightest geodesics, discrete parallel transport and vector-field transport.

Straightest geodesics follow Polthier & Schmies (1998): a straightest geodesic is
straight inside every face, straight after unfolding two faces about their shared
edge, and at a vertex of total angle θ it leaves so that the angles on its left
and on its right are both θ/2. Tracing is a face walk done for many rays at once:
the state of a ray is (face, 2D point and 2D unit direction in a per-face frame,
remaining length), and one loop over *steps* advances every active ray together
(intersect the ray with the face's edges, move to the exit edge, unfold the
direction into the neighbour with a precomputed rotation). Rays that reach a
vertex are turned by the θ/2 rule using per-vertex face fans (corners in
counter-clockwise order with cumulative angles) precomputed once per surface.

The walk is exact up to rounding: points on edges are kept as edge parameters, so
they stay on the mesh; the polyline between two consecutive samples lies in one
face (the face recorded with the first sample).

Two engines run the same walk: the vectorised numpy batch step (always
available) and, when the optional ``numba`` package is installed, the same rules
compiled per ray (:mod:`fabkit.geometry._kernels`), which is several times faster
(benchmarks/bench_trace.py compares both with potpourri3d's tracer).

Parallel transport along a polyline is the projection scheme of Fig. 3 of
"Tiling Freeform Shapes With Straight Panels"; transport of a vector field over
the whole surface uses potpourri3d's vector heat method.

Examples
--------
>>> from fabkit.geometry.builtin import plane
>>> s = plane(2.0, 2.0, resolution=5)
>>> c = trace_geodesic(s, [0.1, 0.05, 0.0], [1.0, 0.3, 0.0], 0.5)
>>> round(c.length, 12), c.hit_boundary
(0.5, False)
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit.errors import InvalidInput, format_ids
from fabkit.geometry._kernels import (
    numba_frame_kernel,
    numba_points_kernel,
    numba_walk_kernel,
    run_walk_kernel,
)
from fabkit.geometry.curves import Location, SurfaceCurve
from fabkit.geometry.geodesic_frames import GeodesicFrames, frames
from fabkit.geometry.geodesic_starts import _start_state
from fabkit.geometry.geodesic_walk import Records, _records, _walk
from fabkit.geometry.transport import transport_field, transport_vectors

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.surface import Surface

__all__ = [
    "GeodesicFrames",
    "frames",
    "trace_geodesic",
    "trace_geodesics",
    "transport_field",
    "transport_vectors",
]

NORMALS = ("smooth", "face")
ENGINES = ("auto", "numba", "numpy")


# ---------------------------------------------------------------------------- tracing
def trace_geodesics(surface: Surface, starts: ArrayLike | Location, directions: ArrayLike,
                    lengths: ArrayLike, *, normals: str = "smooth",
                    vertex_tol: float = 1e-9, max_steps: int | None = None,
                    engine: str = "auto") -> list[SurfaceCurve]:
    """Trace many straightest geodesics at once.

    Parameters
    ----------
    surface : Surface
    starts : (n, 3) float or Location
        Start points (located on the surface; they must lie within
        ``tol.on_surface`` × diagonal of it) or an exact :class:`Location`.
    directions : (n, 3) or (3,) float
        Start directions; projected onto the start face's plane (or, at a vertex,
        onto the vertex tangent plane) and normalised.
    lengths : (n,) or scalar float
        Arc length of each geodesic, in surface units, > 0.
    normals : {"smooth", "face"}
        Surface normal stored with each sample: ``"smooth"`` interpolates the
        angle-weighted vertex normals (what the binormal strip method wants; the
        tangent is then the bisector of the incoming and outgoing directions
        projected off that normal), ``"face"`` uses the normal of the sample's
        face and the outgoing direction in it (exactly orthogonal, piecewise
        constant).
    vertex_tol : float
        An edge crossing within this fraction of the edge length from a corner
        counts as passing through the vertex (Polthier–Schmies θ/2 rule).
    max_steps : int, optional
        Cap on face steps per ray (default: generous, from length and the
        shortest edge); a capped curve warns and carries ``meta["stopped"] ==
        "max_steps"``.
    engine : {"auto", "numba", "numpy"}
        ``"numpy"`` advances all rays together with one vectorised step per
        iteration; ``"numba"`` runs the same walk compiled (the optional numba
        dependency, ~10× faster); ``"auto"`` uses numba when it is installed.
        Both give the same samples up to rounding.

    Returns
    -------
    list of SurfaceCurve
        One per start. ``faces[i]`` is the face of the segment from sample ``i``
        to ``i + 1`` (so interpolating barycentrics within it stays on the mesh);
        ``hit_boundary`` is True when the ray stopped at the boundary (an edge
        without neighbour or a boundary vertex); ``meta`` holds ``length`` (true
        traced length), ``length_requested``, ``stopped`` (``"length"``,
        ``"boundary"`` or ``"max_steps"``), ``vertex_events`` and ``normals``.

    Raises
    ------
    InvalidInput
        Starts off the surface, zero or normal directions, non-positive lengths,
        mismatched counts, unknown ``normals``.
    """
    if normals not in NORMALS:
        raise InvalidInput(f"normals must be one of {', '.join(NORMALS)}, got {normals!r}")
    fr = frames(surface)
    if len(np.atleast_1d(np.asarray(lengths, dtype=float))) == 0 or (
            not isinstance(starts, Location) and np.size(starts) == 0):
        return []  # nothing to trace
    face, p2, d2, excl, _ = _start_state(surface, fr, starts, directions, vertex_tol)
    n = len(face)
    lens = np.asarray(lengths, dtype=np.float64)
    if lens.ndim == 0:
        lens = np.full(n, float(lens))
    lens = lens.reshape(-1)
    if len(lens) != n:
        raise InvalidInput(f"lengths must be a scalar or one per start ({n}), got {len(lens)}")
    bad = np.nonzero(~(np.isfinite(lens) & (lens > 0)))[0]
    if bad.size:
        raise InvalidInput(f"lengths must be > 0 {surface.units}, got {lens[bad[0]]!r} "
                           f"(geodesics {format_ids(bad.tolist())})", ids=bad.tolist())
    if max_steps is None:
        shortest = fr.L_min
        max_steps = int(min(1e7, 20 + 8 * float(lens.max()) / max(shortest, 1e-300)))
    if engine not in ENGINES:
        raise InvalidInput(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    kernel = numba_walk_kernel() if engine in ("auto", "numba") else None
    if engine == "numba" and kernel is None:
        raise InvalidInput("engine='numba' needs the numba package (pip install numba); "
                           "use engine='numpy' or 'auto'")
    recs: Any
    if kernel is not None:
        recs, stopped, vev = run_walk_kernel(kernel, fr, face, p2, d2, excl, lens,
                                             float(vertex_tol), int(max_steps))
        used = "numba"
    else:
        walk = _walk(fr, face, p2, d2, excl, lens, float(vertex_tol), int(max_steps))
        recs, stopped, vev = _records(fr, walk), walk.stopped, walk.vertex_events
        used = "numpy"
    return _assemble(surface, fr, recs, stopped, vev, lens, normals, used)


def trace_geodesic(surface: Surface, start: ArrayLike, direction: ArrayLike, length: float,
                   **kw: Any) -> SurfaceCurve:
    """Trace one straightest geodesic; see :func:`trace_geodesics` for the parameters.

    Parameters
    ----------
    surface : Surface
    start : (3,) float
        Start point on the surface.
    direction : (3,) float
        Start direction (projected onto the tangent plane).
    length : float
        Arc length, > 0.

    Returns
    -------
    SurfaceCurve
    """
    s = np.asarray(start, dtype=np.float64)
    if s.shape != (3,):
        raise InvalidInput(f"start must be one point of shape (3,), got {s.shape}; use "
                           "trace_geodesics for many")
    return trace_geodesics(surface, s[None], np.reshape(np.asarray(direction, float), (1, -1)),
                           [length], **kw)[0]





_NO_FRAME = np.zeros((0, 3))


class _FrameBatch:
    """The walk records of one batch, turned into Darboux frames (unit tangents and
    normals of every sample) the first time any curve of the batch asks for them."""

    def __init__(self, surface: Surface, fr: GeodesicFrames, recs: Records, normals: str,
                 engine: str) -> None:
        self._args: tuple[Any, ...] | None = (surface, fr, recs, normals, engine)
        self._tn: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None

    def frames(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if self._tn is None:
            assert self._args is not None
            surface, fr, recs, normals, engine = self._args
            _ray, fo, w, do, fi, di = recs
            frame_kernel = numba_frame_kernel() if engine == "numba" else None
            if frame_kernel is not None:
                pts = np.empty((len(fo), 3))
                tan = np.empty((len(fo), 3))
                nrm = np.empty((len(fo), 3))
                frame_kernel(fo, w, do, fi, di, fr.X, fr.Y, surface.vertices, surface.faces,
                             surface.vertex_normals, surface.face_normals,
                             normals == "smooth", pts, tan, nrm)
            else:
                _, tan, nrm = _darboux(surface, fr, recs, normals)
            tan.flags.writeable = False
            nrm.flags.writeable = False
            self._tn = (tan, nrm)
            self._args = None  # the records are no longer needed
        return self._tn


def _rebuild_curve(*args: Any) -> SurfaceCurve:
    return SurfaceCurve(*args)


class _TracedCurve(SurfaceCurve):
    """A traced :class:`SurfaceCurve` whose tangents and normals are read from its
    batch's frames on first access (points, faces and barycentrics are there at once).
    Behaves as a SurfaceCurve in every way; pickles as a plain one."""

    @property  # type: ignore[override]
    def tangents(self) -> NDArray[np.float64]:
        d = self.__dict__
        if "_tangents" not in d:
            self._fill()
        return d["_tangents"]  # type: ignore[no-any-return]

    @tangents.setter
    def tangents(self, value: NDArray[np.float64]) -> None:  # dataclass __init__ / replace
        self.__dict__["_tangents"] = value

    @property  # type: ignore[override]
    def normals(self) -> NDArray[np.float64]:
        d = self.__dict__
        if "_normals" not in d:
            self._fill()
        return d["_normals"]  # type: ignore[no-any-return]

    @normals.setter
    def normals(self, value: NDArray[np.float64]) -> None:
        self.__dict__["_normals"] = value

    def _fill(self) -> None:
        d = self.__dict__
        batch, lo, hi = d.pop("_batch")
        tan, nrm = batch.frames()
        d["_tangents"], d["_normals"] = tan[lo:hi], nrm[lo:hi]

    def __reduce__(self) -> Any:
        return (_rebuild_curve, (self.points, self.faces, self.barycentric, self.tangents,
                                 self.normals, self.hit_boundary, self.breakpoints,
                                 self.meta))


def _assemble(surface: Surface, fr: GeodesicFrames, recs: Records, stopped_codes: NDArray[Any],
              vertex_events: NDArray[Any], lens: NDArray[np.float64],
              normals: str, engine: str) -> list[SurfaceCurve]:
    """Turn walk records into one :class:`SurfaceCurve` per ray: xyz now, the Darboux
    frames of the whole batch when a curve first asks for them."""
    n = len(lens)
    ray, fo, w = recs[0], recs[1], recs[2]
    points_kernel = numba_points_kernel() if engine == "numba" else None
    if points_kernel is not None:
        pts = np.empty((len(fo), 3))
        points_kernel(np.ascontiguousarray(fo), np.ascontiguousarray(w), surface.vertices,
                      surface.faces, pts)
    else:
        pts = surface.point_at(fo, w)
    batch = _FrameBatch(surface, fr, recs, normals, engine)
    counts = np.bincount(ray, minlength=n)
    ends = np.cumsum(counts)
    names = ("length", "boundary", "max_steps")
    seg = np.zeros(len(pts))
    seg[1:] = np.sqrt(((pts[1:] - pts[:-1]) ** 2).sum(axis=1))
    seg[ends[:-1]] = 0.0  # no segment between two rays
    traced = np.bincount(ray, weights=seg, minlength=n).tolist()
    # one read-only batch; each curve holds row slices of it (no copies)
    for a in (pts, fo, w):
        a.flags.writeable = False
    codes = np.asarray(stopped_codes).tolist()
    events = np.asarray(vertex_events).tolist()
    lens_l = lens.tolist()
    out: list[SurfaceCurve] = []
    capped = []
    lo = 0
    for i, hi in enumerate(ends.tolist()):
        stopped = names[int(codes[i])]
        if stopped == "max_steps":
            capped.append(i)
        c = _TracedCurve._from_views(
            pts[lo:hi], fo[lo:hi], w[lo:hi], _NO_FRAME, _NO_FRAME,
            hit_boundary=stopped == "boundary",
            meta={"method": "straightest", "length": traced[i],
                  "length_requested": lens_l[i], "stopped": stopped,
                  "vertex_events": int(events[i]), "normals": normals,
                  "engine": engine})
        del c.__dict__["tangents"], c.__dict__["normals"]  # read from the batch instead
        c.__dict__["_batch"] = (batch, lo, hi)
        out.append(c)
        lo = hi
    if capped:
        warnings.warn(f"geodesics {format_ids(capped)} stopped after max_steps face steps "
                      "before reaching their length; raise max_steps", stacklevel=3)
    return out


def _darboux(surface: Surface, fr: GeodesicFrames, recs: Records,
             normals: str) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """xyz, unit tangents and unit normals of walk samples (vectorised numpy)."""
    _ray, fo, w, do, fi, di = recs
    pts = surface.point_at(fo, w)
    t_out = fr.to3d(fo, do)
    if normals == "face":
        return pts, t_out, surface.face_normals[fo]
    nrm = surface.normal_at(fo, w)
    tan = fr.to3d(fi, di) + t_out
    tan -= np.einsum("ij,ij->i", tan, nrm)[:, None] * nrm
    ln = np.linalg.norm(tan, axis=1)
    degenerate = ln < 1e-12
    if degenerate.any():  # a reversal (cannot happen for geodesics); fall back
        tan[degenerate] = t_out[degenerate]
        ln[degenerate] = np.linalg.norm(tan[degenerate], axis=1)
    tan /= ln[:, None]
    return pts, tan, nrm


