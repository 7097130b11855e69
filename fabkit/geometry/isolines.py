"""Curves from face + barycentric locations, per-face gradients of vertex fields, and
isolines of a vertex field by vectorised marching triangles (every point keeps its face id
and barycentric coordinates).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import as_float_array, check_indices, check_shape
from fabkit.errors import GeometryError, InvalidInput
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.surface import Surface
from fabkit.settings import tol

__all__ = ["curve_from_locations", "face_gradients", "isolines"]

# ---------------------------------------------------------------------- curves from locations
def curve_from_locations(surface: Surface, faces: ArrayLike, barycentric: ArrayLike, *,
                         breakpoints: ArrayLike = (), hit_boundary: bool = False,
                         meta: dict[str, Any] | None = None) -> SurfaceCurve:
    """Build a :class:`SurfaceCurve` from face ids and barycentrics, with its Darboux frame.

    Tangents are central differences (one-sided at the ends and at breakpoints, where a
    piecewise geodesic may turn) projected into the tangent plane of the interpolated
    vertex normal.

    Parameters
    ----------
    surface : Surface
    faces : (k,) int
    barycentric : (k, 3) float
    breakpoints : (b,) int, optional
        Indices of the points where the tangent may jump.
    hit_boundary : bool
    meta : dict, optional

    Returns
    -------
    SurfaceCurve
    """
    f = check_indices(np.asarray(faces).reshape(-1), surface.n_faces, "faces", "faces")
    w = as_float_array(np.asarray(barycentric, dtype=np.float64).reshape(-1, 3), (-1, 3),
                       "barycentric")
    if len(f) != len(w):
        raise InvalidInput(f"faces and barycentric must have the same length, got {len(f)} "
                           f"and {len(w)}")
    if len(f) < 2:
        raise InvalidInput(f"a surface curve needs at least 2 points, got {len(f)}")
    bp = np.asarray(breakpoints, dtype=np.int64).reshape(-1)
    pts = surface.point_at(f, w)
    nrm = surface.normal_at(f, w)
    fwd = np.empty_like(pts)
    fwd[:-1] = pts[1:] - pts[:-1]
    fwd[-1] = fwd[-2]
    bwd = np.empty_like(pts)
    bwd[1:] = pts[1:] - pts[:-1]
    bwd[0] = bwd[1]
    tan = fwd + bwd
    if bp.size:  # at a breakpoint take the outgoing direction
        inner = bp[(bp > 0) & (bp < len(pts) - 1)]
        tan[inner] = fwd[inner]
    tan = tan - np.einsum("ij,ij->i", tan, nrm)[:, None] * nrm
    ln = np.linalg.norm(tan, axis=1)
    bad = ln <= tol.zero * max(surface.diagonal, 1.0)
    if bad.all():
        raise GeometryError("curve points all coincide; a curve needs distinct points")
    if bad.any():  # repeated points: borrow the nearest good tangent
        good = np.nonzero(~bad)[0]
        idx = good[np.clip(np.searchsorted(good, np.nonzero(bad)[0]), 0, len(good) - 1)]
        tan[bad] = tan[idx]
        ln[bad] = ln[idx]
    tan /= ln[:, None]
    return SurfaceCurve(pts, f, w, tan, nrm, hit_boundary=hit_boundary, breakpoints=bp,
                        meta=dict(meta or {}))



def face_gradients(surface: Surface, values: ArrayLike,
                   faces: NDArray[np.int64] | None = None) -> NDArray[np.float64]:
    """(m, 3) gradient in each face (or in ``faces`` only) of the linear interpolant of
    vertex ``values`` (n,)."""
    u = np.asarray(values, dtype=np.float64)
    sel = slice(None) if faces is None else faces
    v, f = surface.vertices, surface.faces[sel]
    n = surface.face_normals[sel]
    g = np.zeros((len(f), 3))
    for k in range(3):
        e = v[f[:, (k + 2) % 3]] - v[f[:, (k + 1) % 3]]  # edge opposite corner k, CCW
        g += u[f[:, k], None] * np.cross(n, e)
    return g / (2.0 * surface.face_areas[sel][:, None])



# ---------------------------------------------------------------------- isolines
def isolines(surface: Surface, values: ArrayLike, isovalue: float = 0.0,
             min_points: int = 2) -> list[SurfaceCurve]:
    """Level sets of a piecewise linear vertex field by marching triangles.

    The isovalue is moved off vertex values by 1e-9 of the value range (an isovalue that
    hits a vertex exactly would fragment the curves); every point then lies strictly
    inside a mesh edge. Curves are oriented with larger values on their **left** (seen
    from the front), the convention of the signed heat method, so an isoline of a signed
    distance runs parallel to its source.

    Parameters
    ----------
    surface : Surface
    values : (n,) float
        One value per vertex.
    isovalue : float
    min_points : int
        Drop components with fewer points.

    Returns
    -------
    list of SurfaceCurve
        Longest first. Points sit on mesh edges; each is stored in the face of its outgoing
        segment. ``meta`` holds ``isovalue`` (the nudged value used), ``closed`` and
        ``edges`` (unique edge id of each point).
    """
    u = check_shape(np.asarray(values, dtype=np.float64).reshape(-1), (-1,), "values")
    if len(u) != surface.n_vertices:
        raise InvalidInput(f"values must have one entry per vertex ({surface.n_vertices}), "
                           f"got {len(u)}")
    if np.isinf(u).any():
        raise InvalidInput("values must be finite (NaN marks vertices without a value), "
                           "got infinite entries")
    undefined = np.isnan(u)
    if undefined.all():
        return []
    try:
        iso = float(isovalue)
    except (TypeError, ValueError):
        raise InvalidInput(f"isovalue must be a number, got {isovalue!r}") from None
    if not np.isfinite(iso):
        raise InvalidInput(f"isovalue must be finite, got {isovalue!r}")
    rng = float(np.nanmax(u) - np.nanmin(u)) or 1.0
    eps = 1e-9 * rng
    for _ in range(8):
        if not np.any(np.abs(u - iso) < eps):
            break
        iso += eps
    s = u - iso
    F = surface.faces
    sf = s[F]                                   # (m, 3)
    above = sf > 0
    cross = above != np.roll(above, -1, axis=1)  # halfedge k crosses (corners k, k+1)
    if undefined.any():
        cross[undefined[F].any(axis=1)] = False
    fc = np.nonzero(cross.any(axis=1))[0]
    if fc.size == 0:
        return []
    ck = cross[fc]                               # (c, 3), exactly two per face
    kk = np.argsort(~ck, axis=1, kind="stable")[:, :2]  # the two crossed edge slots
    he = 3 * fc[:, None] + kk                    # (c, 2) halfedge ids
    s0 = sf[fc[:, None], kk]
    s1 = sf[fc[:, None], (kk + 1) % 3]
    t = s0 / (s0 - s1)                           # param along halfedge (corner k -> k+1)
    v = surface.vertices
    p0 = v[F[fc[:, None], kk]]
    p1 = v[F[fc[:, None], (kk + 1) % 3]]
    pts = p0 + t[..., None] * (p1 - p0)          # (c, 2, 3)
    grad = face_gradients(surface, u, fc)
    d = pts[:, 1] - pts[:, 0]
    left = np.cross(surface.face_normals[fc], d)
    flip = np.einsum("ij,ij->i", left, grad) < 0
    he[flip] = he[flip][:, ::-1]
    t[flip] = t[flip][:, ::-1]
    edge = surface.halfedge_edge[he]             # (c, 2) unique edge ids
    # directed links edge -> edge, one per face
    n_e = len(surface.edges_unique)
    nxt = np.full(n_e, -1, dtype=np.int64)
    nxt_row = np.full(n_e, -1, dtype=np.int64)
    nxt[edge[:, 0]] = edge[:, 1]
    nxt_row[edge[:, 0]] = np.arange(len(fc))
    has_in = np.zeros(n_e, bool)
    has_in[edge[:, 1]] = True
    prv_row = np.full(n_e, -1, dtype=np.int64)
    prv_row[edge[:, 1]] = np.arange(len(fc))
    starts = [int(e) for e in edge[:, 0] if not has_in[e]]
    visited = np.zeros(n_e, bool)
    curves: list[SurfaceCurve] = []

    def point_of(e: int, row: int, slot: int) -> tuple[int, NDArray[np.float64]]:
        h = int(he[row, slot])
        f = h // 3
        k = h % 3
        w = np.zeros(3)
        w[k] = 1.0 - t[row, slot]
        w[(k + 1) % 3] = t[row, slot]
        return f, w

    def chain(e0: int, closed: bool) -> None:
        fl: list[int] = []
        wl: list[NDArray[np.float64]] = []
        el: list[int] = []
        e = e0
        while True:
            visited[e] = True
            row = int(nxt_row[e])
            if row >= 0:
                f, w = point_of(e, row, 0)
            else:  # last point: stored in the face of its incoming segment
                f, w = point_of(e, int(prv_row[e]), 1)
            fl.append(f)
            wl.append(w)
            el.append(e)
            if row < 0:
                break
            e = int(nxt[e])
            if visited[e]:
                if closed:
                    fl.append(fl[0])
                    wl.append(wl[0])
                    el.append(el[0])
                break
        if len(fl) >= max(min_points, 2):
            curves.append(curve_from_locations(
                surface, np.array(fl), np.array(wl),
                meta={"method": "isoline", "isovalue": iso, "closed": closed,
                      "edges": el}))

    for e0 in starts:
        if not visited[e0]:
            chain(e0, closed=False)
    for e0 in edge[:, 0].tolist():
        if not visited[e0]:
            chain(int(e0), closed=True)
    curves.sort(key=lambda c: -c.length)
    return curves
