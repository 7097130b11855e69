"""Per-surface precomputation of the straightest-geodesic walk (Polthier & Schmies 1998):
per-face 2D frames, the unfolding rotation across every edge, and the per-vertex face fans
(corners in counter-clockwise order with cumulative angles) for the θ/2 vertex rule; built
once per surface and cached (:func:`frames`).
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.surface import Surface

__all__ = ["GeodesicFrames", "frames"]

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

