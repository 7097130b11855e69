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

import math
import warnings
import weakref
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import as_float_array, check_indices
from fabkit.errors import GeometryError, InvalidInput, format_ids
from fabkit.geometry._kernels import (
    numba_frame_kernel,
    numba_points_kernel,
    numba_walk_kernel,
    run_walk_kernel,
)
from fabkit.geometry.curves import Location, SurfaceCurve
from fabkit.settings import tol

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
_CACHE: weakref.WeakKeyDictionary[Any, GeodesicFrames] = weakref.WeakKeyDictionary()


# ---------------------------------------------------------------------------- precomputation
class GeodesicFrames:
    """Per-face 2D frames, unfolding rotations and vertex fans of a surface.

    Built once per surface (see :func:`frames`) and shared by every trace.

    Attributes
    ----------
    X, Y : (m, 3) float64
        Orthonormal in-plane axes of each face's frame (corner 0 at the origin,
        corner 1 on +X, ``X × Y`` = face normal).
    P : (3m, 2) float64
        2D position of corner ``k`` of face ``f`` at row ``3f + k``.
    U : (3m, 2) float64
        Unit direction of edge ``k`` (corner k → k+1) of each face, in its frame.
    L : (3m,) float64
        Edge lengths.
    step : (m, 9) float64
        Packed per-face data the walk gathers each step: outward edge normals
        (x of edges 0-2, y of edges 0-2) and edge-line offsets.
    twin : (3m,) int64
        Opposite half-edge (``-1`` on the boundary).
    rot : (3m, 2) float64
        ``(cos, sin)`` of the rotation taking a direction in the face of a
        half-edge to the frame of its twin's face (the unfolding about the edge).
    corner_start : (3m,) float64
        Global fan angle at which each corner's wedge starts (NaN for corners of
        boundary vertices); wedges of one vertex are consecutive.
    fan_start : (w,) float64
        ``corner_start`` of the fan wedges, sorted; ``fan_corner`` names them.
    fan_ptr : (n + 1,) int64
        Wedges of vertex ``v`` are ``fan_start[fan_ptr[v]:fan_ptr[v+1]]``.
    theta : (n,) float64
        Total angle around each vertex.
    """

    def __init__(self, surface: Surface) -> None:
        v, f = surface.vertices, surface.faces
        m = len(f)
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        nrm = surface.face_normals
        e01 = b - a
        X = e01 / np.linalg.norm(e01, axis=1, keepdims=True)
        Y = np.cross(nrm, X)
        ac = c - a
        P = np.zeros((m, 3, 2))
        P[:, 1, 0] = np.linalg.norm(e01, axis=1)
        P[:, 2, 0] = np.einsum("ij,ij->i", ac, X)
        P[:, 2, 1] = np.einsum("ij,ij->i", ac, Y)
        E = np.roll(P, -1, axis=1) - P
        L = np.linalg.norm(E, axis=2)
        U = E / L[:, :, None]
        Nout = np.stack([U[:, :, 1], -U[:, :, 0]], axis=2)  # right of a CCW edge = outside
        C = np.einsum("ijk,ijk->ij", Nout, P)
        self.X, self.Y = X, Y
        self.P = P.reshape(-1, 2)
        self.U = U.reshape(-1, 2)
        self.L = L.reshape(-1)
        #: mean and shortest half-edge length, once (every trace sizes its walk by them)
        self.L_mean = float(np.mean(self.L)) if len(self.L) else 0.0
        self.L_min = float(np.min(self.L)) if len(self.L) else 1.0
        self.step = np.ascontiguousarray(np.concatenate([Nout[:, :, 0], Nout[:, :, 1], C], 1))
        twin = np.asarray(surface.halfedge_twin, dtype=np.int64)
        self.twin = twin
        # unfolding rotation: edge a->b has direction U[h] in f and -U[twin] in g
        tw = np.where(twin >= 0, twin, 0)
        uf, ug = self.U, -self.U[tw]
        cos = ug[:, 0] * uf[:, 0] + ug[:, 1] * uf[:, 1]
        sin = ug[:, 1] * uf[:, 0] - ug[:, 0] * uf[:, 1]
        self.rot = np.where((twin >= 0)[:, None], np.stack([cos, sin], 1), np.nan)
        self.he = np.ascontiguousarray(np.concatenate(
            [self.P, self.U, self.L[:, None], np.nan_to_num(self.rot)], axis=1))
        self.bary_coef = np.stack([P[:, 1, 0], P[:, 2, 0], P[:, 2, 1]], 1)  # a, bx, by
        self.corner_angle = np.asarray(surface.corner_angles).reshape(-1)
        self.theta = np.asarray(surface.vertex_angle_sums, dtype=np.float64)
        self.faces = f
        self._build_fans(surface)

    def _build_fans(self, surface: Surface) -> None:
        f = self.faces
        m3 = 3 * len(f)
        corner_vertex = f.reshape(-1)
        h = np.arange(m3)
        # next corner counter-clockwise around the same vertex: across the edge that
        # enters the corner ((c + 2) % 3), whose twin starts at this vertex
        nxt = self.twin[3 * (h // 3) + (h % 3 + 2) % 3]
        interior = ~np.asarray(surface.is_boundary_vertex)
        nv = surface.n_vertices
        first = np.full(nv, -1, dtype=np.int64)
        first[corner_vertex[::-1]] = h[::-1]  # smallest corner id of each vertex
        verts = np.nonzero(interior & (first >= 0))[0]
        starts = first[verts]
        rec_v, rec_h, rec_k = [], [], []
        cur = starts.copy()
        alive = np.ones(len(verts), bool)
        k = 0
        valence = np.bincount(corner_vertex, minlength=nv)
        maxval = int(valence.max()) if nv else 0
        while alive.any() and k <= maxval:
            idx = np.nonzero(alive)[0]
            rec_v.append(verts[idx])
            rec_h.append(cur[idx])
            rec_k.append(np.full(len(idx), k))
            cur[idx] = nxt[cur[idx]]
            alive[idx] = (cur[idx] >= 0) & (cur[idx] != starts[idx])
            k += 1
        corner_start = np.full(m3, np.nan)
        if rec_v:
            rv = np.concatenate(rec_v)
            rh = np.concatenate(rec_h)
            rk = np.concatenate(rec_k)
            order = np.lexsort((rk, rv))
            rv, rh = rv[order], rh[order]
            ang = self.corner_angle[rh]
            cs = np.concatenate([[0.0], np.cumsum(ang)[:-1]])
            corner_start[rh] = cs
            self.fan_start = cs
            self.fan_corner = rh
            self.fan_ptr = np.searchsorted(rv, np.arange(nv + 1))
            # a vertex whose fan does not close (non-manifold vertex) is treated as boundary
            covered = np.bincount(rv, minlength=nv)
            bad = interior & (covered != valence)
            if bad.any():
                corner_start[np.isin(corner_vertex, np.nonzero(bad)[0])] = np.nan
        else:
            self.fan_start = np.zeros(0)
            self.fan_corner = np.zeros(0, np.int64)
            self.fan_ptr = np.zeros(nv + 1, np.int64)
        self.corner_start = corner_start
        self.corner_vertex = corner_vertex

    # ---------------------------------------------------------------- helpers
    def to3d(self, faces: NDArray[np.int64], d2: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n, 3) 3D vectors of 2D frame vectors ``d2`` (n, 2) in ``faces``."""
        return d2[:, :1] * self.X[faces] + d2[:, 1:] * self.Y[faces]

    def to2d(self, faces: NDArray[np.int64], d3: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n, 2) frame components of 3D vectors (the normal part is dropped)."""
        return np.stack([np.einsum("ij,ij->i", d3, self.X[faces]),
                         np.einsum("ij,ij->i", d3, self.Y[faces])], 1)

    def bary(self, faces: NDArray[np.int64], p2: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n, 3) barycentric coordinates of 2D frame points ``p2`` in ``faces``."""
        co = self.bary_coef[faces]
        w2 = p2[:, 1] / co[:, 2]
        w1 = (p2[:, 0] - co[:, 1] * w2) / co[:, 0]
        return np.stack([1.0 - w1 - w2, w1, w2], 1)

    def fan_angle(self, corners: NDArray[np.int64], d2: NDArray[np.float64]) -> NDArray[np.float64]:
        """Global fan angle of directions ``d2`` (n, 2) leaving corner ids ``corners``.

        The angle is measured counter-clockwise from the corner's first edge and
        clamped to the corner's wedge; NaN for boundary corners.
        """
        u = self.U[corners]
        phi = np.arctan2(u[:, 0] * d2[:, 1] - u[:, 1] * d2[:, 0],
                         u[:, 0] * d2[:, 0] + u[:, 1] * d2[:, 1])
        phi = np.clip(phi, 0.0, self.corner_angle[corners])
        return self.corner_start[corners] + phi

    def wedge_index(self, vertices: NDArray[np.int64], angle: NDArray[np.float64]
                    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Fan entry whose wedge holds fan ``angle`` at interior ``vertices``, and the
        angle inside that wedge."""
        th = self.theta[vertices]
        lo, hi = self.fan_ptr[vertices], self.fan_ptr[vertices + 1] - 1
        base = self.fan_start[lo]
        rel = np.mod(angle - base, th)
        idx = np.clip(np.searchsorted(self.fan_start, base + rel, side="right") - 1, lo, hi)
        beta = np.clip(base + rel - self.fan_start[idx], 0.0,
                       self.corner_angle[self.fan_corner[idx]])
        return idx, beta

    def wedge_at(self, vertices: NDArray[np.int64],
                 angle: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Corner whose wedge holds fan ``angle`` at interior ``vertices``, and the
        direction (n, 2) at that angle in the corner's face frame."""
        idx, beta = self.wedge_index(vertices, angle)
        corner = self.fan_corner[idx]
        u = self.U[corner]
        cb, sb = np.cos(beta), np.sin(beta)
        d = np.stack([u[:, 0] * cb - u[:, 1] * sb, u[:, 0] * sb + u[:, 1] * cb], 1)
        return corner, d


class _TangentFans:
    """The vertex fans seen in the vertex tangent planes (vertex normals).

    For fan entry ``i`` of vertex ``v``: ``start[i]`` is the angle of the wedge's
    first edge projected onto the tangent plane, measured counter-clockwise from
    the projected first edge of the fan in the basis ``(bx[v], by[v])``, and
    ``span[i]`` the projected wedge angle (positive increments, summing to 2π for a
    star-shaped projection). 3D tangent directions and fan angles map onto each
    other piecewise linearly, wedge by wedge (projected wedge ↔ true corner).
    """

    def __init__(self, surface: Surface, fr: GeodesicFrames) -> None:
        counts = np.diff(fr.fan_ptr)
        nv = len(counts)
        vid = np.repeat(np.arange(nv), counts)
        corners = fr.fan_corner
        nrm = surface.vertex_normals
        e = fr.to3d(corners // 3, fr.U[corners])
        e -= np.einsum("ij,ij->i", e, nrm[vid])[:, None] * nrm[vid]
        bx = np.zeros((nv, 3))
        has = np.nonzero(counts > 0)[0]
        first = e[fr.fan_ptr[has]]
        bx[has] = first / np.linalg.norm(first, axis=1, keepdims=True)
        by = np.cross(nrm, bx)
        ang = np.mod(np.arctan2(np.einsum("ij,ij->i", e, by[vid]),
                                np.einsum("ij,ij->i", e, bx[vid])), 2 * np.pi)
        nxt = np.empty_like(ang)
        nxt[:-1] = ang[1:]
        last = fr.fan_ptr[has + 1] - 1
        nxt[last] = 2 * np.pi
        span = np.mod(nxt - ang, 2 * np.pi)
        span[last] = 2 * np.pi - ang[last]
        start = np.zeros_like(ang)
        cs = np.cumsum(span)
        start[:] = cs - span
        start -= np.repeat(start[fr.fan_ptr[has]], counts[has])  # per vertex from 0
        self.bx, self.by, self.start, self.span, self.vid = bx, by, start, span, vid

    def to_fan(self, fr: GeodesicFrames, v: int, d3: NDArray[np.float64]) -> float:
        """Fan angle of the 3D tangent direction ``d3`` at interior vertex ``v``."""
        lo, hi = int(fr.fan_ptr[v]), int(fr.fan_ptr[v + 1])
        beta = float(np.mod(np.arctan2(d3 @ self.by[v], d3 @ self.bx[v]), 2 * np.pi))
        i = lo + int(np.clip(np.searchsorted(self.start[lo:hi], beta, side="right") - 1,
                             0, hi - lo - 1))
        frac = (beta - self.start[i]) / self.span[i] if self.span[i] > 0 else 0.0
        frac = min(max(frac, 0.0), 1.0)
        return float(fr.fan_start[i] + frac * fr.corner_angle[fr.fan_corner[i]])

    def from_fan(self, fr: GeodesicFrames, vertices: NDArray[np.int64],
                 angle: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n, 3) unit tangent directions at fan ``angle`` of interior ``vertices``."""
        idx, beta = fr.wedge_index(vertices, angle)
        ca = fr.corner_angle[fr.fan_corner[idx]]
        frac = np.where(ca > 0, beta / np.where(ca > 0, ca, 1.0), 0.0)
        proj = self.start[idx] + frac * self.span[idx]
        return (np.cos(proj)[:, None] * self.bx[vertices]
                + np.sin(proj)[:, None] * self.by[vertices])


_TFANS: weakref.WeakKeyDictionary[Any, _TangentFans] = weakref.WeakKeyDictionary()


def _tangent_fans(surface: Surface) -> _TangentFans:
    tf = _TFANS.get(surface)
    if tf is None:
        tf = _TangentFans(surface, frames(surface))
        _TFANS[surface] = tf
    return tf


def frames(surface: Surface) -> GeodesicFrames:
    """The (cached) :class:`GeodesicFrames` of ``surface``."""
    fr = _CACHE.get(surface)
    if fr is None:
        fr = GeodesicFrames(surface)
        _CACHE[surface] = fr
    return fr


# ---------------------------------------------------------------------------- input
def _start_state(surface: Surface, fr: GeodesicFrames, starts: Any,
                 directions: ArrayLike, vertex_tol: float
                 ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64],
                            NDArray[np.int64], NDArray[np.int64]]:
    """Start faces, 2D points, 2D unit directions, excluded-edge masks and start corners."""
    if isinstance(starts, Location):
        loc = starts
    else:
        pts = as_float_array(np.atleast_2d(np.asarray(starts, dtype=np.float64)), (-1, 3),
                             "starts")
        loc = surface.locate(pts)
        limit = tol.on_surface * surface.diagonal
        far = np.nonzero(loc.distance > limit)[0]
        if far.size:
            raise InvalidInput(
                f"starts {format_ids(far.tolist())} are {float(loc.distance[far].max()):.6g} "
                f"{surface.units} from the surface, more than {limit:.6g} "
                f"(tol.on_surface × diagonal); give start points on the surface",
                ids=far.tolist())
    n = len(loc)
    d3 = as_float_array(np.atleast_2d(np.asarray(directions, dtype=np.float64)), (-1, 3),
                        "directions")
    if len(d3) == 1 and n > 1:
        d3 = np.repeat(d3, n, axis=0)
    if len(d3) != n:
        raise InvalidInput(f"directions must have one row per start ({n}), got {len(d3)}")
    face = np.array(loc.faces, dtype=np.int64)
    w = np.array(loc.barycentric, dtype=np.float64)
    mag = np.linalg.norm(d3, axis=1)
    zero = np.nonzero(~(mag > 0))[0]
    if zero.size:
        raise InvalidInput(f"directions {format_ids(zero.tolist())} are zero vectors; give a "
                           "non-zero tangent direction for every start", ids=zero.tolist())
    d2 = fr.to2d(face, d3)
    m2 = np.linalg.norm(d2, axis=1)
    normal = np.nonzero(m2 <= 1e-9 * mag)[0]
    if normal.size:
        raise InvalidInput(f"directions {format_ids(normal.tolist())} are normal to the surface "
                           "at their start; give a direction with a tangential part",
                           ids=normal.tolist())
    d2 = d2 / m2[:, None]
    # a start on an edge heading out of its face starts in the neighbour instead
    # (no zero-length first step)
    at_e = np.nonzero((w.min(axis=1) <= vertex_tol) & (w.max(axis=1) < 1.0 - vertex_tol))[0]
    if at_e.size:
        k = (np.argmin(w[at_e], axis=1) + 1) % 3  # edge k is opposite corner k + 2
        h = 3 * face[at_e] + k
        nk = fr.step[face[at_e]]
        out = nk[np.arange(at_e.size), k] * d2[at_e, 0] + nk[np.arange(at_e.size), 3 + k] \
            * d2[at_e, 1] > 0
        g = fr.twin[h]
        sw = out & (g >= 0)
        if sw.any():
            i, hs, gs = at_e[sw], h[sw], g[sw]
            sp = w[i, (k[sw] + 1) % 3] / (w[i, k[sw]] + w[i, (k[sw] + 1) % 3])  # along k
            cs = fr.rot[hs]
            d2[i] = np.stack([cs[:, 0] * d2[i, 0] - cs[:, 1] * d2[i, 1],
                              cs[:, 1] * d2[i, 0] + cs[:, 0] * d2[i, 1]], 1)
            face[i] = gs // 3
            j = gs % 3
            w[i] = 0.0
            w[i, j] = sp
            w[i, (j + 1) % 3] = 1.0 - sp
    # 2D start points from barycentrics
    P = fr.P.reshape(-1, 3, 2)[face]
    p2 = np.einsum("ij,ijk->ik", w, P)
    excl = np.zeros(n, np.int64)
    corner = np.full(n, -1, np.int64)
    at_v = np.nonzero(w.max(axis=1) >= 1.0 - vertex_tol)[0]
    if at_v.size:
        c = np.argmax(w[at_v], axis=1)
        h = 3 * face[at_v] + c
        inner = ~np.isnan(fr.corner_start[h])
        for i, hh in zip(at_v[inner].tolist(), h[inner].tolist()):
            corner[i], d2[i] = _vertex_start(surface, fr, hh, d3[i])
        for i, hh in zip(at_v[~inner].tolist(), h[~inner].tolist()):
            got = _boundary_vertex_start(surface, fr, hh, d3[i])
            if got is not None:
                corner[i], d2[i] = got
        vi = at_v[inner | (corner[at_v] >= 0)]
        if vi.size:
            face[vi] = corner[vi] // 3
            cc = corner[vi] % 3
            p2[vi] = fr.P[corner[vi]]
            excl[vi] = (1 << cc) | (1 << ((cc + 2) % 3))
    return face, p2, d2, excl, corner


def _boundary_vertex_start(surface: Surface, fr: GeodesicFrames, h: int,
                           d3: NDArray[np.float64]) -> tuple[int, NDArray[np.float64]] | None:
    """Corner and 2D direction leaving boundary vertex ``fr.corner_vertex[h]`` into
    the incident face whose corner holds ``d3`` projected onto its plane (the one
    most aligned with ``d3`` if several do); None if ``d3`` points off the surface."""
    v = int(fr.corner_vertex[h])
    corners = np.nonzero(fr.corner_vertex == v)[0]
    fc = corners // 3
    d2 = fr.to2d(fc, np.tile(d3, (corners.size, 1)))
    ln = np.linalg.norm(d2, axis=1)
    u = fr.U[corners]
    phi = np.arctan2(u[:, 0] * d2[:, 1] - u[:, 1] * d2[:, 0], (u * d2).sum(axis=1))
    inside = (ln > 1e-9 * np.linalg.norm(d3)) & (phi >= -1e-12) & \
        (phi <= fr.corner_angle[corners] + 1e-12)
    if not inside.any():
        return None
    i = int(np.argmax(np.where(inside, ln, -1.0)))
    return int(corners[i]), d2[i] / ln[i]


def _vertex_start(surface: Surface, fr: GeodesicFrames, h: int,
                  d3: NDArray[np.float64]) -> tuple[int, NDArray[np.float64]]:
    """Corner id and 2D direction leaving an interior vertex along the 3D direction ``d3``.

    A direction lying in the plane of an incident face, inside its corner, leaves
    through that face unchanged. Any other direction is projected onto the vertex
    tangent plane (vertex normal) and its angle there is mapped piecewise
    linearly onto the fan of corner wedges (each projected wedge onto its true
    corner angle).
    """
    v = int(fr.corner_vertex[h])
    lo, hi = int(fr.fan_ptr[v]), int(fr.fan_ptr[v + 1])
    corners = fr.fan_corner[lo:hi]
    mag = float(np.linalg.norm(d3))
    fn = surface.face_normals[corners // 3]
    in_plane = np.abs(fn @ d3) <= 1e-12 * mag
    if in_plane.any():
        cands = corners[in_plane]
        d2 = fr.to2d(cands // 3, np.tile(d3, (cands.size, 1))) / mag
        u = fr.U[cands]
        phi = np.arctan2(u[:, 0] * d2[:, 1] - u[:, 1] * d2[:, 0], (u * d2).sum(axis=1))
        inside = (phi >= -1e-12) & (phi <= fr.corner_angle[cands] + 1e-12)
        if inside.any():
            i = int(np.argmax(inside))
            return int(cands[i]), d2[i] / np.linalg.norm(d2[i])
    angle = np.array([_tangent_fans(surface).to_fan(fr, v, d3)])
    corner, d = fr.wedge_at(np.array([v]), angle)
    return int(corner[0]), d[0]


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


class _Walk:
    """Raw records of a batch walk (see :func:`_walk`)."""

    def __init__(self) -> None:
        # edge crossings: ray, step, half-edge crossed, edge parameter, outgoing dir (2D)
        self.cross: list[tuple[Any, ...]] = []
        # full records: ray, step, face_out, bary (3), dout (2), face_in, din (2)
        self.full: list[tuple[NDArray[Any], ...]] = []
        self.stopped: NDArray[np.int64] = np.zeros(0, np.int64)
        self.vertex_events: NDArray[np.int64] = np.zeros(0, np.int64)


def _walk(fr: GeodesicFrames, face: NDArray[np.int64], p2: NDArray[np.float64],
          d2: NDArray[np.float64], excl: NDArray[np.int64], lens: NDArray[np.float64],
          vtol: float, max_steps: int) -> _Walk:
    """Advance all rays together, one face step per iteration."""
    n = len(face)
    W = _Walk()
    W.stopped = np.zeros(n, np.int64)  # 0 length, 1 boundary, 2 max_steps
    W.vertex_events = np.zeros(n, np.int64)
    ids = np.arange(n)
    W.full.append((ids.copy(), np.full(n, -1), face.copy(), fr.bary(face, p2), d2.copy(),
                   face.copy(), d2.copy()))
    f = face.copy()
    px, py = p2[:, 0].copy(), p2[:, 1].copy()
    dx, dy = d2[:, 0].copy(), d2[:, 1].copy()
    rem = lens.copy()
    ex = excl.copy()
    act = ids.copy()
    S, twin, P, HE = fr.step, fr.twin, fr.P, fr.he
    EXM = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1 == 1  # excluded-edge masks
    ar = np.arange(n)
    step = 0
    inf = np.inf
    while act.size:
        if step >= max_steps:
            W.stopped[act] = 2
            q = np.stack([px, py], 1)
            d = np.stack([dx, dy], 1)
            W.full.append((act, np.full(act.size, step), f, fr.bary(f, q), d, f, d))
            break
        G = S[f]
        nx, ny = G[:, 0:3], G[:, 3:6]
        den = nx * dx[:, None]
        den += ny * dy[:, None]
        num = G[:, 6:9] - nx * px[:, None]
        num -= ny * py[:, None]
        bad = EXM[ex]
        bad |= den <= 0.0
        np.maximum(num, 0.0, out=num)
        den[bad] = 1.0
        num /= den
        num[bad] = inf
        k = num.argmin(axis=1)
        tk = num[ar, k]
        stuck = tk == inf
        if stuck.any():  # rounding left no exit: run to the nearest corner ahead
            k, tk = _unstick(fr, f, px, py, dx, dy, k, tk, stuck)
        h = 3 * f + k
        Hh = HE[h]
        # exit point, its parameter along the exit edge, and the state across it
        s = ((px + tk * dx - Hh[:, 0]) * Hh[:, 2] + (py + tk * dy - Hh[:, 1]) * Hh[:, 3]) \
            / Hh[:, 4]
        np.clip(s, 0.0, 1.0, out=s)
        g_h = twin[h]
        Hg = HE[g_h]  # -1 (boundary) reads the last row: those rays are handled below
        lg = (1.0 - s) * Hg[:, 4]
        npx = Hg[:, 0] + lg * Hg[:, 2]
        npy = Hg[:, 1] + lg * Hg[:, 3]
        ndx = Hh[:, 5] * dx - Hh[:, 6] * dy
        ndy = Hh[:, 6] * dx + Hh[:, 5] * dy
        done = tk >= rem
        atv = (s <= vtol) | (s >= 1.0 - vtol)
        bnd = g_h < 0
        special = done | atv | bnd
        rem = rem - tk
        if not special.any():  # the common step: every ray crosses an edge
            W.cross.append((act, step, h, s, ndx, ndy))
            f, px, py, dx, dy = g_h // 3, npx, npy, ndx, ndy
            ex = np.left_shift(1, g_h % 3)
            step += 1
            continue
        cross = ~special
        atv &= ~done
        bnd &= ~(done | atv)
        keep = cross.copy()
        if cross.any():
            W.cross.append((act[cross], step, h[cross], s[cross], ndx[cross], ndy[cross]))
        if done.any():
            r = np.nonzero(done)[0]
            rr = rem[r] + tk[r]
            q = np.stack([px[r] + rr * dx[r], py[r] + rr * dy[r]], 1)
            d = np.stack([dx[r], dy[r]], 1)
            W.full.append((act[r], np.full(r.size, step), f[r], fr.bary(f[r], q), d, f[r], d))
        if bnd.any():
            r = np.nonzero(bnd)[0]
            W.stopped[act[r]] = 1
            w = np.zeros((r.size, 3))
            kr = k[r]
            w[np.arange(r.size), kr] = 1.0 - s[r]
            w[np.arange(r.size), (kr + 1) % 3] = s[r]
            d = np.stack([dx[r], dy[r]], 1)
            W.full.append((act[r], np.full(r.size, step), f[r], w, d, f[r], d))
        nf = np.where(cross, g_h // 3, f)
        nex = np.where(cross, np.left_shift(1, g_h % 3), ex)
        npx = np.where(cross, npx, px)
        npy = np.where(cross, npy, py)
        ndx = np.where(cross, ndx, dx)
        ndy = np.where(cross, ndy, dy)
        if atv.any():
            r = np.nonzero(atv)[0]
            corner = np.where(s[r] <= vtol, h[r], 3 * f[r] + (k[r] + 1) % 3)
            dnew, fnew, ok_v = _vertex_rule(fr, corner, dx[r], dy[r])
            rb = r[~ok_v]
            if rb.size:  # boundary (or non-manifold) vertex: stop there
                W.stopped[act[rb]] = 1
                cb = corner[~ok_v]
                w = np.zeros((rb.size, 3))
                w[np.arange(rb.size), cb % 3] = 1.0
                d = np.stack([dx[rb], dy[rb]], 1)
                W.full.append((act[rb], np.full(rb.size, step), f[rb], w, d, f[rb], d))
            rg = r[ok_v]
            if rg.size:
                c_new = fnew[ok_v]
                fo = c_new // 3
                cc = c_new % 3
                w = np.zeros((rg.size, 3))
                w[np.arange(rg.size), cc] = 1.0
                dn = dnew[ok_v]
                W.full.append((act[rg], np.full(rg.size, step), fo, w, dn, f[rg],
                               np.stack([dx[rg], dy[rg]], 1)))
                W.vertex_events[act[rg]] += 1
                nf[rg] = fo
                Pc = P[c_new]
                npx[rg], npy[rg] = Pc[:, 0], Pc[:, 1]
                ndx[rg], ndy[rg] = dn[:, 0], dn[:, 1]
                nex[rg] = (1 << cc) | (1 << ((cc + 2) % 3))
                keep[rg] = True
        f, px, py, dx, dy, ex = nf, npx, npy, ndx, ndy, nex
        if not keep.all():
            act, f, px, py, dx, dy, rem, ex = (a[keep] for a in (act, f, px, py, dx, dy, rem, ex))
            ar = np.arange(act.size)
        step += 1
    return W


def _unstick(fr: GeodesicFrames, f: NDArray[np.int64], px: NDArray[np.float64],
             py: NDArray[np.float64], dx: NDArray[np.float64], dy: NDArray[np.float64],
             k: NDArray[np.int64], tk: NDArray[np.float64], stuck: NDArray[np.bool_]
             ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """For rays with no admissible exit (direction along an edge by rounding): run to
    the corner farthest ahead, as an exit at the start of the edge leaving it."""
    r = np.nonzero(stuck)[0]
    Pc = fr.P.reshape(-1, 3, 2)[f[r]]
    ahead = (Pc[:, :, 0] - px[r, None]) * dx[r, None] + (Pc[:, :, 1] - py[r, None]) * dy[r, None]
    c = np.argmax(ahead, axis=1)
    k = k.copy()
    tk = tk.copy()
    k[r] = c
    tk[r] = np.maximum(ahead[np.arange(r.size), c], 0.0)
    return k, tk


def _vertex_rule(fr: GeodesicFrames, corner: NDArray[np.int64], dx: NDArray[np.float64],
                 dy: NDArray[np.float64]
                 ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
    """Polthier–Schmies: leave vertex so that both sides get half the total angle.

    ``corner`` is the corner (half-edge id) of the current face where the ray
    arrives with direction (dx, dy). Returns the outgoing 2D direction, the
    outgoing corner id and a mask of rays at interior vertices (others stop).
    """
    ok = ~np.isnan(fr.corner_start[corner])
    dnew = np.zeros((corner.size, 2))
    cnew = corner.copy()
    if ok.any():
        c = corner[ok]
        back = -np.stack([dx[ok], dy[ok]], 1)
        a_in = fr.fan_angle(c, back)
        v = fr.corner_vertex[c]
        cc, d = fr.wedge_at(v, a_in + 0.5 * fr.theta[v])
        dnew[ok] = d
        cnew[ok] = cc
    return dnew, cnew, ok


Records = tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64],
                NDArray[np.int64], NDArray[np.float64]]


def _records(fr: GeodesicFrames, W: _Walk) -> Records:
    """Samples of all rays, ray-major in walk order: ray, face_out, bary, dout, face_in, din."""
    parts: list[list[NDArray[Any]]] = [[] for _ in range(8)]
    for rec in W.full:
        ray, st, fo, w, do, fi, di = rec
        for lst, a in zip(parts, (ray, st, fo, w, do, fi, di)):
            lst.append(a)
    if W.cross:
        ray = np.concatenate([c[0] for c in W.cross])
        st = np.repeat(np.array([c[1] for c in W.cross]), [len(c[0]) for c in W.cross])
        h = np.concatenate([c[2] for c in W.cross])
        s = np.concatenate([c[3] for c in W.cross])
        do = np.stack([np.concatenate([c[4] for c in W.cross]),
                       np.concatenate([c[5] for c in W.cross])], 1)
        g = fr.twin[h]
        fo = g // 3
        j = g % 3
        w = np.zeros((len(h), 3))
        ar = np.arange(len(h))
        w[ar, j] = s
        w[ar, (j + 1) % 3] = 1.0 - s
        cs = fr.rot[h]
        di = np.stack([cs[:, 0] * do[:, 0] + cs[:, 1] * do[:, 1],
                       -cs[:, 1] * do[:, 0] + cs[:, 0] * do[:, 1]], 1)
        for lst, a in zip(parts, (ray, st, fo, w, do, h // 3, di)):
            lst.append(a)
    ray, st, fo, w, do, fi, di = (np.concatenate(p) for p in parts[:7])
    order = np.argsort(ray * (int(st.max()) + 2) + st + 1)  # keys are unique
    return ray[order], fo[order], w[order], do[order], fi[order], di[order]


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


# ---------------------------------------------------------------------------- transport
def transport_vectors(surface: Surface, points: ArrayLike | SurfaceCurve,
                       vector: ArrayLike) -> NDArray[np.float64]:
    """Transport a unit vector along a polyline on the surface (paper 1, Fig. 3).

    ``V_0`` is ``vector`` projected onto the tangent plane at ``P_0`` and
    normalised; ``V_i`` is ``V_{i-1}`` orthogonally projected onto the tangent
    plane at ``P_i`` and renormalised. Tangent planes use the smooth
    (interpolated vertex) normal at each point's closest surface point, or the
    curve's own normals when a :class:`SurfaceCurve` is given.

    Parameters
    ----------
    surface : Surface
    points : (k, 3) float or SurfaceCurve
        The polyline ``P_0 … P_{k-1}``.
    vector : (3,) float
        The vector at ``P_0`` (must not be normal to the surface there).

    Returns
    -------
    (k, 3) float64
        Unit tangent vectors ``V_i`` (read-only).

    Raises
    ------
    InvalidInput
        Bad shapes, non-finite values, a zero or normal vector, or a projection
        that vanishes (a polyline step turning the tangent plane by 90°).
    """
    if isinstance(points, SurfaceCurve):
        nrm = np.asarray(points.normals)
    else:
        pts = as_float_array(points, (-1, 3), "points")
        if len(pts) == 0:
            raise InvalidInput("points must hold at least one point, got none")
        loc = surface.locate(pts)
        nrm = surface.normal_at(loc.faces, loc.barycentric)
    vec = as_float_array(vector, (3,), "vector")
    k = len(nrm)
    out = np.empty((k, 3))
    cur = vec
    for i in range(k):  # inherently sequential: each step depends on the previous one
        ni = nrm[i]
        cur = cur - (cur @ ni) * ni
        ln = math.sqrt(float(cur @ cur))
        if not ln > 1e-12 * (1.0 + float(np.abs(vec).max())):
            raise InvalidInput(
                f"vector became normal to the surface at point {i} during transport "
                "(zero projection); give a tangent vector and a finer polyline", ids=[i])
        cur = cur / ln
        out[i] = cur
    out.flags.writeable = False
    return out


def transport_field(surface: Surface, source_vertices: ArrayLike, vectors: ArrayLike,
                    t_coef: float = 1.0) -> NDArray[np.float64]:
    """Parallel-transport tangent vectors from a few vertices to the whole surface.

    Uses potpourri3d's vector heat method (Sharp, Soliman, Crane 2019): the
    result at every vertex is the vector transported along shortest geodesics
    from the nearest sources (blended between sources). Its intrinsic vertex
    tangent spaces (angles rescaled by 2π/θ around interior vertices) are
    converted exactly through the vertex fans, and the results are projected
    onto the vertex tangent planes. Accuracy is that of the heat method: on a
    plane about 3e-3 at interior vertices of a 15 × 15 grid, lower (≈0.1) at
    boundary vertices next to corners.

    Parameters
    ----------
    surface : Surface
    source_vertices : (s,) int
        Vertex ids holding the given vectors.
    vectors : (s, 3) or (3,) float
        3D vectors at the sources; projected onto each source's tangent plane.
    t_coef : float
        Diffusion time factor of the heat method (1 = potpourri3d's default).

    Returns
    -------
    (n, 3) float64
        A unit tangent vector at every vertex (read-only).

    Raises
    ------
    InvalidInput
        Indices out of range, mismatched counts, zero or normal vectors.
    """

    src = check_indices(np.atleast_1d(np.asarray(source_vertices)), surface.n_vertices,
                        "source_vertices", "vertices").reshape(-1)
    if src.size == 0:
        raise InvalidInput("source_vertices must name at least one vertex, got none")
    vec = as_float_array(np.atleast_2d(np.asarray(vectors, dtype=np.float64)), (-1, 3),
                         "vectors")
    if len(vec) == 1 and len(src) > 1:
        vec = np.repeat(vec, len(src), axis=0)
    if len(vec) != len(src):
        raise InvalidInput(f"vectors must have one row per source vertex ({len(src)}), "
                           f"got {len(vec)}")
    solver = _vector_heat(surface, t_coef)
    bx, by, _bn = solver.get_tangent_frames()
    # geometry-central's vertex tangent spaces rescale angles around a vertex by
    # 2π/θ from the reference edge bx (not at boundary vertices); undo it both ways
    full = np.where(surface.is_boundary_vertex, surface.vertex_angle_sums, 2 * np.pi)
    scale = full / np.maximum(np.asarray(surface.vertex_angle_sums), 1e-300)
    cx, cy = np.einsum("ij,ij->i", vec, bx[src]), np.einsum("ij,ij->i", vec, by[src])
    ln = np.hypot(cx, cy)
    bad = np.nonzero(~(ln > 1e-12 * np.maximum(np.linalg.norm(vec, axis=1), 1e-300)))[0]
    if bad.size:
        raise InvalidInput(f"vectors {format_ids(bad.tolist())} are zero or normal to the "
                           "surface at their source vertex; give tangent vectors",
                           ids=bad.tolist())
    phi = np.mod(np.arctan2(cy, cx), 2 * np.pi) * scale[src]
    fr = frames(surface)
    ref = _reference_fan_angle(surface, fr, bx)
    inner_src = np.nonzero(~np.isnan(ref[src]))[0]
    tfan = _tangent_fans(surface)
    for i in inner_src.tolist():  # through the fan of corner wedges
        v = int(src[i])
        fan = tfan.to_fan(fr, v, vec[i])
        phi[i] = np.mod(fan - ref[v], fr.theta[v]) * scale[v]
    v2 = np.stack([np.cos(phi), np.sin(phi)], 1)
    res = np.asarray(solver.transport_tangent_vectors(src.tolist(), v2.tolist()))
    ang = np.mod(np.arctan2(res[:, 1], res[:, 0]), 2 * np.pi) / scale
    out = np.cos(ang)[:, None] * bx + np.sin(ang)[:, None] * by
    inner = np.nonzero(~np.isnan(ref))[0]
    if inner.size:  # interior vertices: back through the fan onto the tangent plane
        out[inner] = tfan.from_fan(fr, inner, ref[inner] + ang[inner])
    nn = np.linalg.norm(out, axis=1, keepdims=True)
    nn[nn == 0] = 1.0
    out = np.ascontiguousarray(out / nn)
    out.flags.writeable = False
    return out


def _reference_fan_angle(surface: Surface, fr: GeodesicFrames,
                         bx: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n,) fan angle of the edge geometry-central uses as each vertex's reference
    direction (the outgoing edge closest to its basis vector ``bx``); NaN at the
    boundary."""
    ref = np.full(len(fr.theta), np.nan)
    counts = np.diff(fr.fan_ptr)
    if not counts.sum():
        return ref
    vid = np.repeat(np.arange(len(counts)), counts)
    corners = fr.fan_corner
    e = fr.to3d(corners // 3, fr.U[corners])
    dots = np.einsum("ij,ij->i", e, bx[vid])
    order = np.lexsort((-dots, vid))
    has = np.nonzero(counts > 0)[0]
    best = order[fr.fan_ptr[has]]
    ref[has] = fr.fan_start[best]
    return ref


_VHEAT: weakref.WeakKeyDictionary[Any, dict[float, Any]] = weakref.WeakKeyDictionary()


def _vector_heat(surface: Surface, t_coef: float) -> Any:
    import potpourri3d as pp3d

    d = _VHEAT.setdefault(surface, {})
    if t_coef not in d:
        try:
            d[t_coef] = pp3d.MeshVectorHeatSolver(np.array(surface.vertices),
                                                  np.array(surface.faces), t_coef)
        except RuntimeError as exc:  # geometry-central: e.g. non-finite cotan weights
            raise GeometryError(
                f"the vector heat solver (potpourri3d) failed on surface {surface.name!r}: "
                f"{exc}; remesh it to better-shaped triangles") from None
    return d[t_coef]
