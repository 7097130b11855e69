"""Start states of straightest geodesics: 3D points (or face + barycentric locations) and
3D directions turned into (face, 2D point, 2D direction) in the walk's per-face frames,
with starts on edges and vertices resolved by the θ/2 rule.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import as_float_array
from fabkit.errors import InvalidInput, format_ids
from fabkit.geometry.curves import Location
from fabkit.geometry.geodesic_frames import GeodesicFrames, _tangent_fans
from fabkit.settings import tol

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.surface import Surface

__all__ = []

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


