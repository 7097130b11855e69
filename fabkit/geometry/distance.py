"""Geodesic distance fields, shortest paths and isolines on a
:class:`~fabkit.geometry.surface.Surface`.

The numerics are potpourri3d's (geometry-central, C++):

* distance from points: the heat method (Crane, Weischedel, Wardetzky 2013),
  ``MeshHeatMethodDistanceSolver`` on an intrinsic Delaunay triangulation;
* signed distance from curves: the signed heat method (Feng & Crane 2024),
  ``MeshSignedHeatSolver`` — positive on the **left** of the curve (seen from the
  front of the surface, walking along the curve). It is run without its "ZeroSet"
  constraint and shifted to zero mean on the curve (the constraint shrinks the field of
  curves that kink inside a face), one solve per curve, optionally on a band sub-mesh;
* shortest paths: edge flips (Sharp & Crane 2020), ``EdgeFlipGeodesicSolver``.

Fast marching is deliberately not used: it is up to 56% wrong on meshes with obtuse
triangles. Isolines are extracted by our own vectorised marching triangles so that every
point keeps its face id and barycentric coordinates.

potpourri3d segfaults on out-of-range indices; every index that reaches it here comes
from a validated :class:`Surface` or is checked with :func:`fabkit._util.arrays.check_indices`
first.

Examples
--------
>>> from fabkit.geometry.builtin import plane
>>> s = plane(2.0, 2.0, resolution=11, units="m")
>>> field = distance_from_points(s, [0])
>>> d = float(field.values[-1])  # opposite corner: 2·√2 m, up to the heat method's smoothing
>>> abs(d - 2 * 2 ** 0.5) / d < 0.05
True
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import as_float_array, check_indices, check_positive, check_shape
from fabkit._util.arrays import frozen as _ro
from fabkit.errors import GeometryError, InvalidInput
from fabkit.geometry.curves import Location, SurfaceCurve
from fabkit.geometry.surface import Surface
from fabkit.settings import tol

__all__ = [
    "DistanceField",
    "DistanceSolver",
    "curve_from_locations",
    "distance_from_curve",
    "distance_from_points",
    "isolines",
    "shortest_path",
]

_BARY_EPS = 1e-9  # a barycentric coordinate below this puts a point on an edge / vertex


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


# ---------------------------------------------------------------------- the field value
@dataclass(frozen=True, eq=False)
class DistanceField:
    """A scalar field on the vertices of a surface, linear in each face.

    Attributes
    ----------
    surface : Surface
    values : (n,) float64
        Value at each vertex (model units for distances).
    kind : str
        ``"points"``, ``"curve"`` or ``"scalar"``.
    signed : bool
        True for a signed distance (positive on the left of the source curve).
    meta : dict
        Sources and solver settings.
    """

    surface: Surface
    values: NDArray[np.float64]
    kind: str = "scalar"
    signed: bool = False
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        v = np.asarray(self.values, dtype=np.float64).reshape(-1)
        if len(v) != self.surface.n_vertices:
            raise InvalidInput(f"values must have one entry per vertex "
                               f"({self.surface.n_vertices}), got {len(v)}")
        object.__setattr__(self, "values", _ro(v))

    def at(self, faces: ArrayLike, barycentric: ArrayLike) -> NDArray[np.float64]:
        """(k,) field values at surface points given by face ids and barycentrics."""
        f = check_indices(np.asarray(faces).reshape(-1), self.surface.n_faces, "faces",
                          "faces")
        w = np.asarray(barycentric, dtype=np.float64).reshape(-1, 3)
        return np.einsum("ij,ij->i", w, self.values[self.surface.faces[f]])

    def at_points(self, points: ArrayLike, max_distance: float | None = None
                  ) -> NDArray[np.float64]:
        """(k,) field values at the closest surface points of xyz ``points`` (k, 3)."""
        loc = self.surface.locate(points, max_distance=max_distance)
        return self.at(loc.faces, loc.barycentric)

    def at_curve(self, curve: SurfaceCurve) -> NDArray[np.float64]:
        """(k,) field values at the samples of a :class:`SurfaceCurve`."""
        return self.at(curve.faces, curve.barycentric)

    @property
    def face_gradients(self) -> NDArray[np.float64]:
        """(m, 3) gradient of the piecewise linear field in each face (read-only)."""
        g = self.__dict__.get("_grad")
        if g is None:
            g = _ro(face_gradients(self.surface, self.values))
            object.__setattr__(self, "_grad", g)
        return g

    def gradient_at(self, faces: ArrayLike) -> NDArray[np.float64]:
        """(k, 3) gradient of the field in the given faces only (no full-mesh pass)."""
        f = check_indices(np.asarray(faces).reshape(-1), self.surface.n_faces, "faces",
                          "faces")
        return face_gradients(self.surface, self.values, f)

    def isolines(self, value: float = 0.0, min_points: int = 2) -> list[SurfaceCurve]:
        """Level sets ``field == value`` as curves (see :func:`isolines`)."""
        return isolines(self.surface, self.values, value, min_points=min_points)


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


# ---------------------------------------------------------------------- the solver
_SOLVERS: weakref.WeakKeyDictionary[Surface, DistanceSolver] = weakref.WeakKeyDictionary()


class DistanceSolver:
    """Distance computations on one surface, holding the potpourri3d precomputation.

    The heat, signed-heat and edge-flip solvers are built lazily and kept, so repeated
    queries only pay for back-substitution. :meth:`for_surface` returns the one cached
    solver of a surface.

    Parameters
    ----------
    surface : Surface
    t_coef : float
        Heat-flow time as a multiple of h² (mean edge length squared); 1 is the
        authors' default. Larger values smooth the result.
    """

    def __init__(self, surface: Surface, t_coef: float = 1.0) -> None:
        if not isinstance(surface, Surface):
            raise InvalidInput(f"surface must be a fabkit Surface, got {type(surface).__name__}")
        self.surface = surface
        self.t_coef = check_positive(t_coef, "t_coef")
        self._V = np.ascontiguousarray(surface.vertices, dtype=np.float64)
        self._F = np.ascontiguousarray(surface.faces, dtype=np.int64)
        self._heat: Any = None
        self._signed: Any = None
        self._flip: Any = None
        self._gc: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None
        self._gc_ord: NDArray[np.int64] = np.zeros(0, dtype=np.int64)
        self._vf: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None

    @classmethod
    def for_surface(cls, surface: Surface) -> DistanceSolver:
        """The cached solver of ``surface`` (built on first use, default settings)."""
        if not isinstance(surface, Surface):
            raise InvalidInput(f"surface must be a fabkit Surface, got {type(surface).__name__}")
        s = _SOLVERS.get(surface)
        if s is None:
            s = cls(surface)
            _SOLVERS[surface] = s
        return s

    # ------------------------------------------------------------------ lazy pp3d objects
    def _gc_call(self, fn: Any, *args: Any) -> Any:
        """Call into geometry-central; its RuntimeErrors (non-finite Laplacian entries on
        needle triangles, failed factorisations) become a GeometryError that says why."""
        from fabkit._util.native import native_output
        try:
            with native_output() as printed:   # its diagnostics go into the message
                return fn(*args)
        except RuntimeError as exc:
            angle = float(np.degrees(self.surface.corner_angles.min()))
            said = " ".join(" ".join(printed).split())[:200]
            raise GeometryError(
                f"the geodesic distance solver (potpourri3d / geometry-central) failed on "
                f"surface {self.surface.name!r}: {exc}{f' ({said})' if said else ''}; its "
                f"smallest triangle angle is {angle:.3g}°: remesh the surface to "
                "better-shaped triangles") from None

    @property
    def heat(self) -> Any:
        if self._heat is None:
            import potpourri3d as pp3d
            self._heat = self._gc_call(pp3d.MeshHeatMethodDistanceSolver, self._V, self._F,
                                       self.t_coef, True)
        return self._heat

    @property
    def signed_heat(self) -> Any:
        if self._signed is None:
            import potpourri3d as pp3d
            self._signed = self._gc_call(pp3d.MeshSignedHeatSolver, self._V, self._F,
                                         self.t_coef)
        return self._signed

    @property
    def edge_flip(self) -> Any:
        if self._flip is None:
            import potpourri3d as pp3d
            self._flip = self._gc_call(pp3d.EdgeFlipGeodesicSolver, self._V, self._F)
        return self._flip

    def _gc_edges(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """geometry-central's edge numbering: edges in order of first appearance of a
        half-edge (face-major), oriented like that half-edge. Returns ``(index of each of
        our half-edges' edge, (E, 2) tail/head vertices)``. Checked against potpourri3d's
        marching triangles output."""
        if self._gc is None:
            he = self.surface.halfedges
            he_edge = self.surface.halfedge_edge
            first = np.full(len(self.surface.edges_unique), len(he), dtype=np.int64)
            np.minimum.at(first, he_edge, np.arange(len(he)))
            order = np.argsort(first, kind="stable")
            rank = np.empty_like(order)
            rank[order] = np.arange(len(order))
            self._gc = (rank[he_edge], he[first[order]])
            self._gc_ord = order
        return self._gc

    def _gc_order(self) -> NDArray[np.int64]:
        """Our unique-edge index of each geometry-central edge."""
        self._gc_edges()
        return self._gc_ord

    def _vertex_faces(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        if self._vf is None:
            flat = self._F.ravel()
            order = np.argsort(flat, kind="stable")
            ptr = np.zeros(self.surface.n_vertices + 1, dtype=np.int64)
            np.add.at(ptr, flat + 1, 1)
            self._vf = (np.cumsum(ptr), order // 3)
        return self._vf

    # ------------------------------------------------------------------ distance from points
    def from_vertices(self, vertices: ArrayLike) -> DistanceField:
        """Geodesic distance to the nearest of the given source vertices (heat method).

        Parameters
        ----------
        vertices : int or (s,) int
            Source vertex indices.
        """
        idx = check_indices(np.atleast_1d(np.asarray(vertices)).reshape(-1),
                            self.surface.n_vertices, "source vertices", "vertices")
        if idx.size == 0:
            raise InvalidInput("source vertices must hold at least one vertex index, got none")
        if idx.size == 1:
            d = self._gc_call(self.heat.compute_distance, int(idx[0]))
        else:
            d = self._gc_call(self.heat.compute_distance_multisource,
                              [int(i) for i in np.unique(idx)])
        return DistanceField(self.surface, np.asarray(d, dtype=np.float64), "points", False,
                             {"sources": idx.tolist(), "method": "heat"})

    def from_points(self, points: ArrayLike | Location) -> DistanceField:
        """Geodesic distance to the nearest of the given source points.

        ``points`` are vertex indices (int array), xyz (k, 3) or a :class:`Location`.
        Points that are not vertices are moved to the nearest corner of their face (the
        heat method takes vertex sources); the largest such move is in
        ``field.meta["snap_distance"]``.
        """
        if isinstance(points, Location):
            loc = points
        else:
            arr = np.asarray(points)
            if arr.ndim <= 1 and (arr.size == 0 or np.issubdtype(arr.dtype, np.integer)):
                return self.from_vertices(arr)
            loc = self.surface.locate(arr, max_distance=tol.on_surface * self.surface.diagonal)
        corner = np.argmax(loc.barycentric, axis=1)
        verts = self.surface.faces[loc.faces, corner]
        snap = np.linalg.norm(self.surface.vertices[verts] - loc.points, axis=1)
        fld = self.from_vertices(verts)
        fld.meta["snap_distance"] = float(snap.max()) if snap.size else 0.0
        return fld

    # ------------------------------------------------------------------ distance from curves
    def surface_points(self, faces: ArrayLike, barycentric: ArrayLike,
                       closed: bool = False) -> list[tuple[int, list[float]]]:
        """Convert curve samples to geometry-central surface points, inserting a point
        on every mesh edge the curve crosses (the signed heat method needs each segment
        inside one face).

        Returns
        -------
        list of (element index, barycentric list)
            ``(v, [])`` a vertex, ``(e, [t])`` an edge point, ``(f, [b0, b1, b2])`` a face
            point, in geometry-central's numbering.
        """
        s = self.surface
        f = check_indices(np.asarray(faces).reshape(-1), s.n_faces, "curve faces", "faces")
        w = np.asarray(barycentric, dtype=np.float64).reshape(-1, 3)
        if len(f) != len(w) or len(f) < 2:
            raise InvalidInput(f"a source curve needs at least 2 points with one face each, "
                               f"got {len(f)} faces and {len(w)} barycentrics")
        w = np.clip(w, 0.0, None)
        w /= w.sum(1, keepdims=True)
        if closed and not (f[0] == f[-1] and np.allclose(w[0], w[-1], atol=1e-12)):
            f = np.append(f, f[0])
            w = np.vstack([w, w[:1]])
        kind, el, b = self._classify_all(f, w)
        # consecutive samples that share no face are joined by a walk across the mesh
        gap = np.nonzero(~self._share_face(kind[:-1], el[:-1], kind[1:], el[1:]))[0] + 1
        gel, gnb, gb = self._gc_points(kind, el, b)
        if gap.size:
            pieces: list[list[tuple[int, list[float]]]] = []
            lo = 0
            for k in gap.tolist():
                pieces.append(self._as_list(gel[lo:k], gnb[lo:k], gb[lo:k]))
                pieces.append(self._walk(f[k - 1], w[k - 1], f[k], w[k],
                                         self._tuple(kind, el, b, k - 1),
                                         self._tuple(kind, el, b, k)))
                lo = k
            pieces.append(self._as_list(gel[lo:], gnb[lo:], gb[lo:]))
            flat = [q for piece in pieces for q in piece]
            gel = np.array([q[0] for q in flat], dtype=np.int64)
            gnb = np.array([len(q[1]) for q in flat], dtype=np.int64)
            gb = np.zeros((len(flat), 3))
            for i, q in enumerate(flat):
                gb[i, :len(q[1])] = q[1]
        # edge points at an edge end are vertices; drop repeats (zero-length segments
        # make the signed heat solve singular)
        _, gc_edges = self._gc_edges()
        V = self._V
        t = gb[:, 0]
        end = (gnb == 1) & ((t < 1e-12) | (t > 1.0 - 1e-12))
        gel = np.where(end, gc_edges[np.where(end, gel, 0), np.where(t < 0.5, 0, 1)], gel)
        gnb = np.where(end, 0, gnb)
        xyz = np.empty((len(gel), 3))
        for n_b in (0, 1, 3):
            m = gnb == n_b
            if not m.any():
                continue
            if n_b == 0:
                xyz[m] = V[gel[m]]
            elif n_b == 1:
                e, tt = gc_edges[gel[m]], gb[m, :1]
                xyz[m] = (1.0 - tt) * V[e[:, 0]] + tt * V[e[:, 1]]
            else:
                xyz[m] = np.einsum("ij,ijk->ik", gb[m], V[self._F[gel[m]]])
        keep = self._keep_distinct(xyz, 1e-12 * self.surface.diagonal)
        canon = self._as_list(gel[keep], gnb[keep], gb[keep])
        if len(canon) < 2:
            raise InvalidInput("the source curve has zero length; give at least two "
                               "distinct points")
        return self._drop_touches(canon)

    def _classify_all(self, f: NDArray[np.int64], w: NDArray[np.float64]
                      ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
        """:meth:`_classify` of every sample: kind (0 vertex, 1 edge, 2 face), element
        (vertex, our half-edge, face) and (k, 3) data (the edge parameter in column 0,
        or the barycentrics)."""
        small = w < _BARY_EPS
        ns = small.sum(axis=1)
        kind = np.where(ns >= 2, 0, np.where(ns == 1, 1, 2))
        el = f.copy()
        b = w.copy()
        r = np.arange(len(f))
        v = kind == 0
        el[v] = self._F[f[v], np.argmax(w[v], axis=1)]
        e = kind == 1
        j = np.argmax(small[e], axis=1)
        k = (j + 1) % 3  # edge k joins corners k, k+1 (opposite corner j)
        we = w[e]
        re = r[: int(e.sum())]
        b[e, 0] = we[re, (k + 1) % 3] / (we[re, k] + we[re, (k + 1) % 3])
        el[e] = 3 * f[e] + k
        return kind, el, b

    def _tuple(self, kind: NDArray[np.int64], el: NDArray[np.int64], b: NDArray[np.float64],
               i: int) -> tuple[str, int, Any]:
        """Sample ``i`` of :meth:`_classify_all` as :meth:`_classify` gives it."""
        kd = int(kind[i])
        if kd == 0:
            return ("v", int(el[i]), None)
        if kd == 1:
            return ("e", int(el[i]), float(b[i, 0]))
        return ("f", int(el[i]), b[i])

    def _incident_faces(self, kind: NDArray[np.int64], el: NDArray[np.int64]
                        ) -> NDArray[np.int64]:
        """Faces incident to each sample, (k, m) padded with -1 (cf. :meth:`_incident`)."""
        ptr, fac = self._vertex_faces()
        n = len(kind)
        v = kind == 0
        val = ptr[el[v] + 1] - ptr[el[v]]
        m = max(2, int(val.max()) if val.size else 1)
        out = np.full((n, m), -1, dtype=np.int64)
        f_ = kind == 2
        out[f_, 0] = el[f_]
        e = kind == 1
        out[e, :2] = self.surface.edge_faces[self.surface.halfedge_edge[el[e]]]
        if v.any():
            rows = np.repeat(np.nonzero(v)[0], val)
            start = np.repeat(ptr[el[v]], val)
            col = np.arange(len(rows)) - np.repeat(np.cumsum(val) - val, val)
            out[rows, col] = fac[start + col]
        return out

    def _share_face(self, ka: NDArray[np.int64], ea: NDArray[np.int64],
                    kb: NDArray[np.int64], eb: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether samples a and b (pairwise) have a face in common."""
        if len(ka) == 0:
            return np.zeros(0, bool)
        ia = self._incident_faces(ka, ea)
        ib = self._incident_faces(kb, eb)
        hit = (ia[:, :, None] == ib[:, None, :]) & (ia[:, :, None] >= 0)
        return hit.any(axis=(1, 2))

    def _gc_points(self, kind: NDArray[np.int64], el: NDArray[np.int64],
                   b: NDArray[np.float64]
                   ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
        """:meth:`_gc_point` of every sample: geometry-central element, number of
        barycentric values (0 vertex, 1 edge, 3 face) and (k, 3) values."""
        he_gc, gc_edges = self._gc_edges()
        gel = el.copy()
        gb = b.copy()
        nb = np.where(kind == 0, 0, np.where(kind == 1, 1, 3))
        e = kind == 1
        if e.any():
            he = el[e]
            ge = he_gc[he]
            tail = self.surface.halfedges[he, 0]
            gb[e, 0] = np.where(tail == gc_edges[ge, 0], b[e, 0], 1.0 - b[e, 0])
            gel[e] = ge
        return gel, nb, gb

    @staticmethod
    def _as_list(gel: NDArray[np.int64], nb: NDArray[np.int64], gb: NDArray[np.float64]
                 ) -> list[tuple[int, list[float]]]:
        rows = gb.tolist()
        return [(e, r[:n]) for e, n, r in zip(gel.tolist(), nb.tolist(), rows)]

    @staticmethod
    def _keep_distinct(xyz: NDArray[np.float64], eps: float) -> NDArray[np.bool_]:
        """Points farther than ``eps`` from the last kept one (the first is kept)."""
        n = len(xyz)
        keep = np.ones(n, bool)
        if n < 2:
            return keep
        step = np.sqrt(((xyz[1:] - xyz[:-1]) ** 2).sum(axis=1))
        keep[1:] = step > eps
        # after a dropped point, compare with the last kept one instead
        last = 0
        for i in range(1, n):
            if not keep[i - 1] or not keep[i]:
                keep[i] = bool(np.sqrt(((xyz[i] - xyz[last]) ** 2).sum()) > eps)
            if keep[i]:
                last = i
        return keep

    def _gc_incident(self, p: tuple[int, list[float]]) -> set[int]:
        el, b = p
        if len(b) == 3:
            return {el}
        if len(b) == 1:
            order = self._gc_order()
            return {int(x) for x in self.surface.edge_faces[order[el]] if x >= 0}
        ptr, fac = self._vertex_faces()
        return {int(x) for x in fac[ptr[el]:ptr[el + 1]]}

    def _drop_touches(self, pts: list[tuple[int, list[float]]]
                      ) -> list[tuple[int, list[float]]]:
        """Drop edge/vertex points where the curve touches the boundary of a face and
        returns into it (previous, this and next point in one face). geometry-central's
        signed heat method mis-integrates such a V inside one face (checked: distances
        35% short on the far side); the straight segment that replaces it stays in the
        same triangle."""
        if len(pts) < 3:
            return pts
        inc = [self._gc_incident(p) for p in pts]
        out = [pts[0]]
        out_inc = [inc[0]]
        for i in range(1, len(pts) - 1):
            if len(pts[i][1]) != 3 and (out_inc[-1] & inc[i] & inc[i + 1]):
                continue
            out.append(pts[i])
            out_inc.append(inc[i])
        out.append(pts[-1])
        return out

    def _classify(self, face: int, w: NDArray[np.float64]) -> tuple[str, int, Any]:
        """A sample as ("v", vertex, None), ("e", halfedge, t) or ("f", face, w)."""
        small = w < _BARY_EPS
        if small.sum() >= 2:
            return ("v", int(self._F[face, int(np.argmax(w))]), None)
        if small.sum() == 1:
            j = int(np.argmax(small))
            k = (j + 1) % 3  # edge k joins corners k, k+1 (opposite corner j)
            t = w[(k + 1) % 3] / (w[k] + w[(k + 1) % 3])
            return ("e", 3 * face + k, float(t))
        return ("f", face, w)

    def _incident(self, p: tuple[str, int, Any]) -> set[int]:
        if p[0] == "f":
            return {p[1]}
        if p[0] == "e":
            e = self.surface.halfedge_edge[p[1]]
            return {int(x) for x in self.surface.edge_faces[e] if x >= 0}
        ptr, fac = self._vertex_faces()
        return {int(x) for x in fac[ptr[p[1]]:ptr[p[1] + 1]]}

    def _gc_point(self, p: tuple[str, int, Any]) -> tuple[int, list[float]]:
        if p[0] == "v":
            return (p[1], [])
        if p[0] == "f":
            return (p[1], [float(x) for x in p[2]])
        he_gc, gc_edges = self._gc_edges()
        e = int(he_gc[p[1]])
        tail = int(self.surface.halfedges[p[1], 0])
        t = p[2] if tail == gc_edges[e, 0] else 1.0 - p[2]
        return (e, [float(t)])

    def _walk(self, fa: int, wa: NDArray[np.float64], fb: int, wb: NDArray[np.float64],
              pa: tuple[str, int, Any], pb: tuple[str, int, Any]
              ) -> list[tuple[int, list[float]]]:
        """Edge points where the straight segment a→b (re-aimed in every face) crosses the
        mesh, for consecutive samples that share no face."""
        s = self.surface
        q = s.point_at([fb], [wb])[0]
        target = self._incident(pb)
        for start in sorted(self._incident(pa)):
            face = start
            cur = s.point_at([fa], [wa])[0]
            out: list[tuple[int, list[float]]] = []
            came: int = -1
            for _ in range(10_000):
                if face in target:
                    return out
                tri = s.vertices[s.faces[face]]
                bc = s.barycentric([face], [cur])[0]
                bq = s.barycentric([face], [q])[0]
                dirn = bq - bc
                best, exit_k = np.inf, -1
                for j in range(3):
                    k = (j + 1) % 3
                    if dirn[j] < -1e-15 and k != came:
                        tj = -bc[j] / dirn[j]
                        if tj < best:
                            best, exit_k = tj, k
                if exit_k < 0 or not np.isfinite(best):
                    break
                t_par = max(best, 0.0)
                newb = np.clip(bc + t_par * dirn, 0.0, None)
                newb /= newb.sum()
                cur = newb @ tri
                nxt = int(s.face_adjacency[face, exit_k])
                if nxt < 0:
                    break
                he = 3 * face + exit_k
                j = (exit_k + 2) % 3
                newb[j] = 0.0
                t = newb[(exit_k + 1) % 3] / max(newb[exit_k] + newb[(exit_k + 1) % 3], 1e-300)
                out.append(self._gc_point(("e", he, float(t))))
                twin = int(s.halfedge_twin[he])
                came = twin % 3
                face = nxt
            continue
        raise GeometryError(
            f"consecutive curve points in faces {fa} and {fb} could not be joined across the "
            "mesh; pass a denser curve (points in the same or neighbouring faces)",
            ids=[int(fa), int(fb)], kind="faces")

    def from_curve(self, curve: SurfaceCurve | tuple[ArrayLike, ArrayLike],
                   signed: bool = True, closed: bool | None = None,
                   band: float | None = None) -> DistanceField:
        """Geodesic distance from a curve on the surface (signed heat method).

        Parameters
        ----------
        curve : SurfaceCurve or (faces, barycentric)
            The source curve; consecutive samples should lie in the same or neighbouring
            faces (a straight walk joins farther ones).
        signed : bool
            Signed distance, positive on the left of the curve seen from the front of the
            surface. With ``signed=False`` the magnitude is returned; it is the distance to
            the curve where the nearest curve point is not an end point (curves that run
            boundary to boundary), and near the continuation of a free end otherwise.
        closed : bool, optional
            Join the last point to the first (default: ``curve.meta["closed"]``).
        band : float, optional
            Solve only on the faces within this (Euclidean) distance of the curve, a
            sub-mesh that holds every shortest path of length < ``band`` to the curve, so
            distances below ``band`` are those of the whole surface up to the heat
            method's boundary effect (a few edge lengths from the band's rim). Vertices
            outside get NaN. Much faster for narrow bands on large meshes; ignored when
            the band covers most of the surface.

        Returns
        -------
        DistanceField
        """
        return self.from_curves([curve], signed=signed, closed=closed, band=band)

    def from_curves(self, curves: Sequence[SurfaceCurve | tuple[ArrayLike, ArrayLike]],
                    signed: bool = True, closed: bool | None = None,
                    band: float | None = None) -> DistanceField:
        """Geodesic distance from several curves at once (one signed heat solve); see
        :meth:`from_curve`. Each curve is signed on its own left."""
        items: list[tuple[NDArray[np.int64], NDArray[np.float64], bool]] = []
        if not isinstance(curves, list | tuple) or len(curves) == 0:
            raise InvalidInput("curves must be a non-empty list of SurfaceCurves or "
                               f"(faces, barycentric) pairs, got {type(curves).__name__}")
        for curve in curves:
            faces: Any
            bary: Any
            cl = closed
            if isinstance(curve, SurfaceCurve):
                faces, bary = curve.faces, curve.barycentric
                if cl is None:
                    cl = bool(curve.meta.get("closed", False))
            else:
                try:
                    faces, bary = curve
                except (TypeError, ValueError):
                    raise InvalidInput("curve must be a SurfaceCurve or a (faces, barycentric)"
                                       f" pair, got {type(curve).__name__}") from None
            f = check_indices(np.asarray(faces).reshape(-1), self.surface.n_faces,
                              "curve faces", "faces")
            items.append((f, np.asarray(bary, dtype=np.float64).reshape(-1, 3), bool(cl)))
        if len(items) > 1:
            # one solve per curve, then the nearest curve's signed value: a single solve
            # without the ZeroSet constraint leaves each curve at its own offset
            parts = [self.from_curves([(f, b)], signed=signed, closed=cl, band=band)
                     for f, b, cl in items]
            vals = np.stack([q.values for q in parts])
            mag = np.where(np.isnan(vals), np.inf, np.abs(vals))
            pick = np.argmin(mag, axis=0)
            d = vals[pick, np.arange(vals.shape[1])]
            return DistanceField(self.surface, d, "curve", bool(signed),
                                 {"method": "signed_heat", "n_curves": len(items),
                                  "band": band})
        if band is not None:
            r = check_positive(band, "band", self.surface.units)
            sub = self._band(items, r)
            if sub is not None:
                sub_solver, vmap, fmap = sub
                inner = sub_solver.from_curves([(fmap[f], b) for f, b, _ in items],
                                               signed=signed, closed=closed)
                d = np.full(self.surface.n_vertices, np.nan)
                d[vmap] = inner.values
                return DistanceField(self.surface, d, "curve", bool(signed),
                                     {**inner.meta, "band": r,
                                      "band_faces": sub_solver.surface.n_faces})
        pts = [self.surface_points(f, b, closed=cl) for f, b, cl in items]
        # level_set_constraint="None", then shift so the curves are the zero set (length-
        # weighted mean). The default "ZeroSet" pins phi = 0 at every curve point: where a
        # piecewise geodesic kinks inside a face three non-collinear zeros force phi ≡ 0
        # there, and the whole field shrinks (measured: 22% short on a 16-kink closed
        # curve on a sphere, exact with the shift)
        solver = self.signed_heat
        d = np.asarray(self._gc_call(lambda: solver.compute_distance(
            pts, level_set_constraint="None")),
                       dtype=np.float64)
        if not np.all(np.isfinite(d)):
            raise GeometryError("the signed heat solve returned non-finite distances; "
                                "check the surface for near-degenerate triangles")
        d -= self._curve_mean([q for c in pts for q in c], d, [len(c) for c in pts])
        if not signed:
            d = np.abs(d)
        return DistanceField(self.surface, d, "curve", bool(signed),
                             {"method": "signed_heat", "n_curves": len(pts),
                              "n_source_points": sum(len(c) for c in pts)})

    def _curve_mean(self, pts: list[tuple[int, list[float]]], d: NDArray[np.float64],
                    counts: list[int] | None = None) -> float:
        """Length-weighted mean of a vertex field along curves of surface points
        (``counts`` points per curve; no segment joins two curves)."""
        _, gc_edges = self._gc_edges()
        V, F = self._V, self._F
        xs, vs = [], []
        for el, b in pts:
            if len(b) == 0:
                xs.append(V[el])
                vs.append(d[el])
            elif len(b) == 1:
                a, c = gc_edges[el]
                xs.append((1.0 - b[0]) * V[a] + b[0] * V[c])
                vs.append((1.0 - b[0]) * d[a] + b[0] * d[c])
            else:
                w = np.asarray(b)
                xs.append(w @ V[F[el]])
                vs.append(float(w @ d[F[el]]))
        X, U = np.asarray(xs), np.asarray(vs)
        seg = np.linalg.norm(np.diff(X, axis=0), axis=1)
        if counts is not None and len(counts) > 1:
            seg[np.cumsum(counts)[:-1] - 1] = 0.0  # no segment between two curves
        if seg.sum() <= 0:
            return float(U.mean())
        return float(np.sum(0.5 * (U[1:] + U[:-1]) * seg) / seg.sum())

    def _band(self, items: list[tuple[NDArray[np.int64], NDArray[np.float64], bool]],
              r: float) -> tuple[DistanceSolver, NDArray[np.int64], NDArray[np.int64]] | None:
        """Sub-mesh solver of the faces within ``r`` of the curve (vertex-manifold, only
        the components the curve touches), its vertex map (sub -> parent) and the face map
        (parent -> sub, -1 outside); None when it would hold most of the surface."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import cKDTree

        s = self.surface
        chunks = []
        for f_i, b_i, _ in items:
            P = s.point_at(f_i, b_i)
            if len(P) < 2:
                chunks.append(P)
                continue
            seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
            k = np.maximum(1, np.ceil(seg / (0.25 * r)).astype(np.int64))
            t = np.concatenate([np.arange(n) / n for n in k])
            i0 = np.repeat(np.arange(len(seg)), k)
            chunks.append(np.vstack([P[i0] + t[:, None] * (P[i0 + 1] - P[i0]), P[-1:]]))
        f = np.concatenate([f_i for f_i, _, _ in items])
        dv, _ = cKDTree(np.vstack(chunks)).query(s.vertices, distance_upper_bound=r)
        F = s.faces
        sel = np.isfinite(dv)[F].any(axis=1)
        sel[f] = True
        ptr, fac = self._vertex_faces()
        for _ in range(10):  # close pinched vertices (two fans meeting at one vertex)
            he = s.halfedges.reshape(-1, 3, 2)[sel].reshape(-1, 2)
            twin_in = s.halfedge_twin.reshape(-1, 3)[sel].reshape(-1)
            tw_face = np.where(twin_in >= 0, twin_in // 3, -1)
            open_ = (tw_face < 0) | ~sel[np.maximum(tw_face, 0)]
            starts = np.bincount(he[open_, 0], minlength=s.n_vertices)
            pinched = np.nonzero(starts > 1)[0]
            if pinched.size == 0:
                break
            for v in pinched:
                sel[fac[ptr[v]:ptr[v + 1]]] = True
        # keep the components that hold the curve
        idx = np.nonzero(sel)[0]
        pos = np.full(s.n_faces, -1)
        pos[idx] = np.arange(len(idx))
        adj = s.face_adjacency[idx]
        ok = (adj >= 0) & sel[np.maximum(adj, 0)]
        rows = np.repeat(np.arange(len(idx)), 3)[ok.ravel()]
        cols = pos[adj[ok]]
        g = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(idx), len(idx)))
        _, lab = connected_components(g, directed=False)
        keep = np.isin(lab, np.unique(lab[pos[f]]))
        idx = idx[keep]
        if len(idx) > 0.6 * s.n_faces:
            return None
        fmap = np.full(s.n_faces, -1, dtype=np.int64)
        fmap[idx] = np.arange(len(idx))
        vmap, inv = np.unique(F[idx], return_inverse=True)
        sub = Surface(s.vertices[vmap], inv.reshape(-1, 3), units=s.units, name=s.name + "-band")
        return DistanceSolver(sub, self.t_coef), vmap.astype(np.int64), fmap

    # ------------------------------------------------------------------ shortest paths
    def shortest_path(self, a: int | ArrayLike, b: int | ArrayLike,
                      max_iterations: int | None = None) -> SurfaceCurve:
        """Shortest geodesic between two points (edge-flip geodesics).

        ``a`` and ``b`` are vertex indices or xyz points (moved to the nearest vertex).
        The path is locally shortest and usually globally shortest; it starts as the
        Dijkstra edge path and is straightened, so it may end in a different homotopy
        class only when the Dijkstra path does.

        Returns
        -------
        SurfaceCurve
            With ``meta["length"]`` and the end vertex ids.
        """
        va, vb = self._as_vertex(a, "a"), self._as_vertex(b, "b")
        if va == vb:
            raise InvalidInput(f"shortest_path needs two different points, got vertex {va} "
                               "twice")
        xyz = np.asarray(self.edge_flip.find_geodesic_path(va, vb, max_iterations),
                         dtype=np.float64)
        loc = self.surface.locate(xyz)
        keep = np.ones(len(xyz), bool)
        keep[1:] = np.linalg.norm(np.diff(xyz, axis=0), axis=1) > tol.zero * self.surface.diagonal
        c = curve_from_locations(self.surface, loc.faces[keep], loc.barycentric[keep],
                                 meta={"method": "edge_flip", "vertices": [va, vb]})
        c.meta["length"] = c.length
        return c

    def _as_vertex(self, p: int | ArrayLike, name: str) -> int:
        arr = np.asarray(p)
        if arr.ndim == 0 and np.issubdtype(arr.dtype, np.integer):
            return int(check_indices(arr.reshape(1), self.surface.n_vertices, name)[0])
        xyz = as_float_array(arr.reshape(-1), (3,), name)
        loc = self.surface.locate(xyz[None], max_distance=tol.on_surface * self.surface.diagonal)
        corner = int(np.argmax(loc.barycentric[0]))
        return int(self.surface.faces[loc.faces[0], corner])


# ---------------------------------------------------------------------- one-shot functions
def distance_from_points(surface: Surface, points: ArrayLike | Location) -> DistanceField:
    """Geodesic distance from vertices / points (heat method); see
    :meth:`DistanceSolver.from_points`. Uses the surface's cached solver."""
    return DistanceSolver.for_surface(surface).from_points(points)


def distance_from_curve(surface: Surface, curve: SurfaceCurve | tuple[ArrayLike, ArrayLike],
                        signed: bool = True) -> DistanceField:
    """Signed geodesic distance from a curve (signed heat method); see
    :meth:`DistanceSolver.from_curve`. Uses the surface's cached solver."""
    return DistanceSolver.for_surface(surface).from_curve(curve, signed=signed)


def shortest_path(surface: Surface, a: int | ArrayLike, b: int | ArrayLike) -> SurfaceCurve:
    """Shortest geodesic between two points as a :class:`SurfaceCurve`; see
    :meth:`DistanceSolver.shortest_path`."""
    return DistanceSolver.for_surface(surface).shortest_path(a, b)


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
