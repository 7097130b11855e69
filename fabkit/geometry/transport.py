"""Discrete parallel transport along a polyline (paper 1, Fig. 3: the projection
scheme) and transport of a vector field over the whole surface (potpourri3d's vector heat
method).
"""

from __future__ import annotations

import math
import weakref
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import as_float_array, check_indices
from fabkit.errors import GeometryError, InvalidInput, format_ids
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.geodesic_frames import GeodesicFrames, _tangent_fans, frames

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.surface import Surface

__all__ = ["transport_field", "transport_vectors"]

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
