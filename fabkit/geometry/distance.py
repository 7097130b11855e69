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

from fabkit._util.arrays import as_float_array, check_indices, check_positive
from fabkit._util.arrays import frozen as _ro
from fabkit.errors import GeometryError, InvalidInput
from fabkit.geometry.curves import Location, SurfaceCurve
from fabkit.geometry.isolines import curve_from_locations, face_gradients, isolines
from fabkit.geometry.surface import Surface
from fabkit.geometry.surface_points import _SurfacePoints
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



# ---------------------------------------------------------------------- the solver
_SOLVERS: weakref.WeakKeyDictionary[Surface, DistanceSolver] = weakref.WeakKeyDictionary()


class DistanceSolver(_SurfacePoints):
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


