"""Curves of a pattern: reversal, joining the two rays of a geodesic, conversion of
user curves, and the default source geodesic (paper 1, §2.2: the pattern grows from a
source curve).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import as_float_array, check_indices
from fabkit._util.arrays import unit as _unit
from fabkit.errors import InvalidInput
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.distance import curve_from_locations
from fabkit.geometry.surface import Surface
from fabkit.settings import tol

__all__ = ["as_surface_curve", "default_source", "dominant_curvature", "join_rays",
           "reverse_curve"]

SOURCE_DIRECTIONS = ("longest", "shortest", "max_curvature", "min_curvature",
                     "dominant_curvature")
# ============================================================================ curve helpers


def reverse_curve(surface: Surface, curve: SurfaceCurve) -> SurfaceCurve:
    """The same curve run backwards, keeping the tracer's convention that ``faces[i]``
    is the face of the segment from sample ``i`` to ``i + 1``."""
    k = len(curve)
    faces = np.asarray(curve.faces)[::-1].copy()
    pts = np.asarray(curve.points)[::-1]
    if k >= 2:
        faces[:-1] = np.asarray(curve.faces)[:-1][::-1]
    bary = surface.barycentric(faces, pts)
    bary = np.clip(bary, 0.0, None)
    bary /= bary.sum(1, keepdims=True)
    n = len(curve) - 1
    bp = np.sort(n - np.asarray(curve.breakpoints, dtype=np.int64))
    return SurfaceCurve(surface.point_at(faces, bary), faces, bary,
                        -np.asarray(curve.tangents)[::-1], np.asarray(curve.normals)[::-1],
                        hit_boundary=curve.hit_boundary, breakpoints=bp, meta=dict(curve.meta))


def _concat(surface: Surface, parts: list[SurfaceCurve], meta: dict[str, Any],
            joints_are_breakpoints: bool = True) -> SurfaceCurve:
    """Concatenate curves whose last/first points coincide; joints become breakpoints."""
    pts: list[NDArray[np.float64]] = []
    fac: list[NDArray[np.int64]] = []
    bar: list[NDArray[np.float64]] = []
    tan: list[NDArray[np.float64]] = []
    nrm: list[NDArray[np.float64]] = []
    bps: list[int] = []
    off = 0
    for i, c in enumerate(parts):
        sl = slice(0 if i == 0 else 1, None)
        if i > 0:
            # the joint keeps the outgoing part's face: faces[j] is the face of the
            # segment j -> j + 1 (the tracer's convention)
            fac[-1] = np.concatenate([fac[-1][:-1], c.faces[:1]])
            bar[-1] = np.concatenate([bar[-1][:-1], c.barycentric[:1]])
            if joints_are_breakpoints:
                bps.append(off - 1)
        bps.extend((np.asarray(c.breakpoints) + off - (0 if i == 0 else 1)).tolist())
        pts.append(c.points[sl])
        fac.append(c.faces[sl])
        bar.append(c.barycentric[sl])
        t = np.array(c.tangents[sl])
        tan.append(t)
        nrm.append(c.normals[sl])
        off += len(c) - (0 if i == 0 else 1)
    P = np.concatenate(pts)
    T = np.concatenate(tan)
    B = np.unique(np.array([b for b in bps if 0 < b < len(P) - 1], dtype=np.int64))
    return SurfaceCurve(P, np.concatenate(fac), np.concatenate(bar), T, np.concatenate(nrm),
                        hit_boundary=any(c.hit_boundary for c in parts), breakpoints=B,
                        meta=meta)


def join_rays(surface: Surface, backward: SurfaceCurve, forward: SurfaceCurve,
              meta: dict[str, Any] | None = None) -> SurfaceCurve:
    """One geodesic from two rays shot from the same point in opposite directions.

    The result runs along ``forward``; ``meta["start_index"]`` is the index of the
    common start point and ``meta["ends_on_boundary"]`` says which ends stopped at the
    mesh boundary.
    """
    back = reverse_curve(surface, backward)
    c = _concat(surface, [back, forward], {}, joints_are_breakpoints=False)
    m = dict(meta or {})
    m.update(start_index=len(back) - 1,
             ends_on_boundary=[bool(backward.hit_boundary), bool(forward.hit_boundary)])
    return SurfaceCurve(c.points, c.faces, c.barycentric, c.tangents, c.normals,
                        hit_boundary=c.hit_boundary, breakpoints=c.breakpoints, meta=m)


def as_surface_curve(surface: Surface, curve: SurfaceCurve | ArrayLike,
                     name: str = "source curve") -> SurfaceCurve:
    """Check a curve against ``surface`` or locate an xyz polyline (k, 3) on it.

    Raises
    ------
    InvalidInput
        Face ids outside the surface, points farther than ``tol.on_surface`` ×
        diagonal from it, fewer than two points.
    """
    far = tol.on_surface * surface.diagonal
    if isinstance(curve, SurfaceCurve):
        if len(curve) < 2:
            raise InvalidInput(f"{name} needs at least 2 points, got {len(curve)}")
        check_indices(curve.faces, surface.n_faces, f"{name} faces", "faces")
        dev = np.linalg.norm(surface.point_at(curve.faces, curve.barycentric) - curve.points,
                             axis=1)
        if dev.max() > far:
            raise InvalidInput(f"{name} points are up to {dev.max():.6g} {surface.units} from "
                               f"where their face ids and barycentrics put them on this "
                               f"surface; the curve belongs to another surface")
        return curve
    pts = as_float_array(curve, (-1, 3), name)
    if len(pts) < 2:
        raise InvalidInput(f"{name} needs at least 2 points, got {len(pts)}")
    loc = surface.locate(pts)
    off = np.nonzero(loc.distance > far)[0]
    if off.size:
        raise InvalidInput(
            f"{name} is off the surface: points {off[:10].tolist()} are up to "
            f"{float(loc.distance[off].max()):.6g} {surface.units} away (more than "
            f"{far:.6g} = tol.on_surface × diagonal); give points on the surface",
            ids=off.tolist())
    return curve_from_locations(surface, loc.faces, loc.barycentric,
                                meta={"method": "polyline"})


def _trace_both(surface: Surface, starts: Any, dirs: NDArray[np.float64],
                length: float | NDArray[np.float64]) -> list[SurfaceCurve]:
    """Geodesics through ``starts`` in ±dirs, each joined into one curve."""
    n = len(dirs)
    lens = np.broadcast_to(np.asarray(length, dtype=np.float64), (n,))
    st: Any
    if hasattr(starts, "faces"):
        from fabkit.geometry.curves import Location
        st = Location(np.concatenate([starts.faces] * 2),
                      np.concatenate([starts.barycentric] * 2),
                      np.concatenate([starts.points] * 2),
                      np.concatenate([starts.distance] * 2))
    else:
        st = np.concatenate([starts, starts])
    rays = surface.trace_geodesics(st, np.concatenate([dirs, -dirs]),
                                   np.concatenate([lens, lens]))
    return [join_rays(surface, rays[n + i], rays[i]) for i in range(n)]


# ============================================================================ default source
def _centre_frame(surface: Surface) -> tuple[Any, NDArray[np.float64], NDArray[np.float64]]:
    """The area centroid's closest surface point, the unit normal there and the
    principal axes of the area-weighted vertex cloud (rows: longest first)."""
    w = surface.vertex_areas
    c = (w[:, None] * surface.vertices).sum(0) / w.sum()
    loc = surface.locate(c[None])
    n = np.asarray(surface.normal_at(loc.faces, loc.barycentric))[0]
    _, _, vt = np.linalg.svd((surface.vertices - c) * np.sqrt(w)[:, None],
                             full_matrices=False)
    return loc, n, vt


def dominant_curvature(surface: Surface) -> tuple[NDArray[np.float64], float]:
    """The direction the surface is most curved in, taken over the whole surface, in the
    tangent plane at its centre; and how marked it is.

    The area integral of the absolute shape operator, ``Σ a (|κ1| d1 d1ᵀ + |κ2| d2 d2ᵀ)``
    over the vertices (area ``a``, principal curvatures and directions), projected onto
    the tangent plane at the centre: its main axis, and the ratio of its two eigenvalues
    as the anisotropy (1 on a sphere: no direction preferred; large on a barrel vault
    or a tube).

    Curves running along this direction have rulings conjugate to them running along
    the least curved one, where a straight ruling leaves the surface least: a
    tangent-developable panel along a curve of tangent ``t`` leaves Φ by
    ``|K| / |κ_n(t)| · v²/2`` at distance ``v`` across it (its ruling's normal curvature
    over the square of the sine of its angle to ``t``), smallest where ``|κ_n(t)|`` is
    largest.

    Returns
    -------
    direction : (3,) float
        Unit vector in the tangent plane at the centre.
    anisotropy : float
        ≥ 1 (``inf`` if the second eigenvalue vanishes); a flat surface gives the
        longest axis and 1.
    """
    direction, aniso, _ = _dominant(surface)
    return direction, aniso


def _dominant(surface: Surface
              ) -> tuple[NDArray[np.float64], float, NDArray[np.float64]]:
    """:func:`dominant_curvature`, and the longest axis in the tangent plane at the
    centre (the second axis where the longest is normal there) it is measured from."""
    cv = surface.curvature()
    a = np.asarray(surface.vertex_areas)
    T = np.zeros((3, 3))
    for k, d in ((cv.k1, cv.d1), (cv.k2, cv.d2)):
        wt, dd = a * np.abs(np.asarray(k)), np.asarray(d)
        ok = np.isfinite(wt) & np.isfinite(dd).all(axis=1)
        T += np.einsum("i,ij,ik->jk", wt[ok], dd[ok], dd[ok])
    _, n, vt = _centre_frame(surface)
    e1 = vt[0] - (vt[0] @ n) * n
    if np.linalg.norm(e1) < 1e-9:
        e1 = vt[1] - (vt[1] @ n) * n
    e1 = _unit(e1)
    e2 = np.cross(n, e1)
    E = np.stack([e1, e2])
    val, vec = np.linalg.eigh(E @ T @ E.T)
    if val[1] <= 1e-9 * float(np.sum(a)) / max(float(surface.diagonal), 1e-300):
        return e1, 1.0, e1             # flat (mean |κ| below 1e-9 / diagonal): no direction
    direction = _unit(vec[:, 1] @ E)
    aniso = float(val[1] / val[0]) if val[0] > 1e-300 * max(val[1], 1.0) else float("inf")
    return direction, max(aniso, 1.0), e1


def default_source(surface: Surface, direction: str | ArrayLike = "longest") -> SurfaceCurve:
    """A source geodesic for patterns: through the centre of the surface, boundary to
    boundary.

    Parameters
    ----------
    surface : Surface
    direction : {"longest", "shortest", "max_curvature", "min_curvature", \
            "dominant_curvature"} or (3,) float
        ``"longest"``: the principal axis of the area-weighted vertex cloud (the
        direction of greatest extent); ``"shortest"``: the second axis;
        ``"max_curvature"`` / ``"min_curvature"``: the principal curvature direction
        at the centre (:mod:`fabkit.geometry.curvature`); ``"dominant_curvature"``: the
        direction the whole surface is most curved in (:func:`dominant_curvature`); or
        an explicit vector, projected onto the tangent plane at the centre.

    Returns
    -------
    SurfaceCurve
        ``meta["method"] == "default_source"``, ``meta["start_index"]`` the centre.
    """
    loc, _, vt = _centre_frame(surface)
    if isinstance(direction, str):
        if direction not in SOURCE_DIRECTIONS:
            raise InvalidInput(f"direction must be one of {', '.join(SOURCE_DIRECTIONS)} or "
                               f"a vector, got {direction!r}")
        if direction in ("longest", "shortest"):
            d = vt[0] if direction == "longest" else vt[1]
        elif direction == "dominant_curvature":
            d, _ = dominant_curvature(surface)
        else:
            k = surface.curvature().at(loc.faces, loc.barycentric)
            d = np.asarray(k.d1 if direction == "max_curvature" else k.d2)[0]
    else:
        d = as_float_array(direction, (3,), "direction")
    n = surface.normal_at(loc.faces, loc.barycentric)[0]
    d = d - (d @ n) * n
    if np.linalg.norm(d) < 1e-9 * max(1.0, float(np.linalg.norm(direction if not
                                                                  isinstance(direction, str)
                                                                  else [1.0]))):
        raise InvalidInput("direction is normal to the surface at its centre; give a "
                           "tangent direction")
    (curve,) = _trace_both(surface, loc, _unit(d)[None], 2.0 * surface.diagonal)
    return SurfaceCurve(curve.points, curve.faces, curve.barycentric, curve.tangents,
                        curve.normals, curve.hit_boundary, curve.breakpoints,
                        {**curve.meta, "method": "default_source",
                         "direction": direction if isinstance(direction, str) else "vector"})


