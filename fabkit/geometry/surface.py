"""Freeform surfaces as triangle meshes.

:class:`Surface` is the one container every geometric method works on. It holds
float64 vertices and int64 faces converted once on entry, validates them (finite
coordinates, indices in range, no degenerate faces, manifold and consistently
oriented), and caches derived data as read-only arrays.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import as_float_array, check_indices, readonly
from fabkit._util.caching import cached
from fabkit.errors import GeometryError, InvalidInput, format_ids
from fabkit.geometry.curves import Location
from fabkit.settings import tol

if TYPE_CHECKING:  # pragma: no cover
    import trimesh

    from fabkit.geometry.curves import SurfaceCurve

__all__ = ["CAD_FORMATS", "MESH_FORMATS", "Location", "Surface"]  # Location lives in curves

MESH_FORMATS = ("obj", "stl", "ply", "off", "glb", "gltf")
#: CAD formats read through :mod:`fabkit.exporters.cad_in` (NURBS faces, Rhino models).
CAD_FORMATS = ("step", "stp", "iges", "igs", "brep", "brp", "3dm")
UNITS = ("mm", "cm", "m", "in")
#: Largest coordinate accepted (model units): squares of lengths stay far from overflow.
MAX_COORDINATE = 1e12




class Surface:
    """A triangle mesh surface with cached differential and topological data.

    Parameters
    ----------
    vertices : (n, 3) float
        Vertex coordinates in model units.
    faces : (m, 3) int
        Triangles as vertex indices, counter-clockwise seen from the front.
    units : str
        Length unit of the coordinates: one of ``"mm"``, ``"cm"``, ``"m"``, ``"in"``.
        Never guessed; written into every output file.
    repair : bool
        If True, inconsistent face orientation is fixed instead of raising.
    name : str
        A name for reports.

    Raises
    ------
    InvalidInput
        Non-finite coordinates, indices out of range, empty arrays, unknown units.
    GeometryError
        Non-manifold edges, or inconsistent orientation with ``repair=False``.

    Examples
    --------
    >>> import numpy as np
    >>> s = Surface([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    >>> float(s.area)
    0.5
    """

    def __init__(self, vertices: ArrayLike, faces: ArrayLike, units: str = "mm",
                 repair: bool = False, name: str = "surface") -> None:
        if units not in UNITS:
            raise InvalidInput(f"units must be one of {', '.join(UNITS)}, got {units!r}")
        v = as_float_array(vertices, (-1, 3), "vertices")
        try:
            f_raw = np.asarray(faces)
        except (TypeError, ValueError) as exc:  # ragged rows: quads mixed with triangles
            raise InvalidInput(f"faces must be an (m, 3) array of vertex indices (triangles), "
                               f"could not convert: {str(exc)[:100]}") from None
        if f_raw.ndim != 2 or (f_raw.size and f_raw.shape[1] != 3):
            raise InvalidInput(f"faces must have shape (m, 3) (triangles), got {f_raw.shape}")
        if len(v) < 3:
            raise InvalidInput(f"a surface needs at least 3 vertices, got {len(v)}")
        if len(f_raw) == 0:
            raise InvalidInput("a surface needs at least one face, got none")
        big = float(np.abs(v).max())
        if big > MAX_COORDINATE:
            rows = np.nonzero(np.abs(v).max(axis=1) > MAX_COORDINATE)[0].tolist()
            raise InvalidInput(
                f"vertices hold coordinates up to {big:.3g} {units}, beyond the "
                f"{MAX_COORDINATE:.0e} that geometry solvers handle (rows {format_ids(rows)}); "
                "check the file's units or scale the model", ids=rows)
        f = check_indices(f_raw, len(v), "faces", "vertices")
        f = self._drop_degenerate(v, f)
        v, f = self._drop_unreferenced(v, f)
        self.units = units
        self.name = name
        #: Exact geometry behind a tessellated CAD surface (``project(points, faces)``
        #: → closest points, normals, distances), or None for a plain mesh.
        self.exact: Any = None
        #: (m,) CAD face id of each triangle (CAD input), or None.
        self.face_ids: NDArray[np.int64] | None = None
        self._vertices = readonly(v)
        self._faces = readonly(f)
        self._check_manifold()
        if not self._orientation_consistent():
            if not repair:
                bad = self._inconsistent_edges()
                raise GeometryError(
                    f"faces are not consistently oriented (edges traversed twice in the same "
                    f"direction: {format_ids(bad)}); pass repair=True to reorient them",
                    ids=bad, kind="edges")
            self._faces = readonly(self._reoriented())
            for key in [k for k in self.__dict__ if k.startswith("_cache_")]:
                del self.__dict__[key]  # derived from the old orientation

    # ------------------------------------------------------------------ construction
    @staticmethod
    def _drop_degenerate(v: NDArray[np.float64], f: NDArray[np.int64]) -> NDArray[np.int64]:
        repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
        diag = float(np.linalg.norm(v.max(0) - v.min(0))) or 1.0
        cr = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        area = 0.5 * np.linalg.norm(cr, axis=1)
        bad = repeated | (area <= tol.degenerate_area * diag * diag)
        if bad.all():
            raise InvalidInput(f"all {len(f)} faces are degenerate (zero area); "
                               "the mesh has no surface")
        if bad.any():
            warnings.warn(f"dropped {int(bad.sum())} degenerate faces (zero area or repeated "
                          f"vertices): {format_ids(np.nonzero(bad)[0].tolist())}",
                          stacklevel=3)
            f = f[~bad]
        return f

    @staticmethod
    def _drop_unreferenced(v: NDArray[np.float64], f: NDArray[np.int64]
                           ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Remove vertices no face uses (isolated points, or left by dropped faces).

        Solvers on the mesh (heat method, vector heat) fail on vertices without
        faces; the faces are reindexed and the count is reported.
        """
        used = np.zeros(len(v), bool)
        used[f.ravel()] = True
        if used.all():
            return v, f
        n = int((~used).sum())
        warnings.warn(f"dropped {n} vertices that no face uses: "
                      f"{format_ids(np.nonzero(~used)[0].tolist())}", stacklevel=4)
        new = np.cumsum(used) - 1
        return v[used], new[f]

    @classmethod
    def load(cls, path: str | os.PathLike[str], units: str = "mm", repair: bool = False,
             max_faces: int | None = None, width: float | None = None) -> Surface:
        """Read a mesh file (OBJ, STL, PLY, OFF, GLB) through trimesh, or a CAD file.

        STL files are welded (coincident vertices merged) so that the mesh has
        connectivity. ``max_faces`` rejects larger files with a clear error.

        CAD files (STEP, IGES, BREP, Rhino 3dm: :data:`CAD_FORMATS`) are read, sewn and
        tessellated by :func:`fabkit.exporters.cad_in.load_surface` (loaded on first
        use); ``width`` (the panel width, model units) sets their tessellation, and the
        surface keeps ``face_ids`` and the ``exact`` NURBS for closest-point queries.

        Raises
        ------
        InvalidInput
            Missing, empty, unreadable or unsupported file; no triangles in it.
        """
        p = Path(path)
        if not p.exists():
            raise InvalidInput(f"mesh file {str(p)!r} does not exist")
        if p.is_dir():
            raise InvalidInput(f"mesh file {str(p)!r} is a folder, expected a file")
        ext = p.suffix.lower().lstrip(".")
        _preflight(p, ext, max_faces)  # size and face count before any parser allocates
        if ext in CAD_FORMATS:
            import importlib
            # OCP and rhino3dm live under exporters/; the reader is looked up by name
            cad_in = importlib.import_module("fabkit.exporters.cad_in")
            return cad_in.load_surface(p, units=units, repair=True, max_faces=max_faces,  # type: ignore[no-any-return]
                                       width=width)
        if ext not in MESH_FORMATS:
            raise InvalidInput(f"mesh file {str(p)!r} has unknown format {ext!r}; "
                               f"known formats: {', '.join(MESH_FORMATS + CAD_FORMATS)}")
        if p.stat().st_size == 0:
            raise InvalidInput(f"mesh file {str(p)!r} is empty")
        import trimesh  # loaded on first use: a second of start-up for every command
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                loaded = trimesh.load(str(p), file_type=ext, force="mesh", process=False)
        except Exception as exc:  # trimesh raises many types on garbage
            raise InvalidInput(f"could not read mesh file {str(p)!r}: "
                               f"{type(exc).__name__}: {exc}") from None
        if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
            raise InvalidInput(f"mesh file {str(p)!r} holds no triangles")
        v = np.asarray(loaded.vertices, dtype=np.float64)
        f = np.asarray(loaded.faces)
        if max_faces is None:
            from fabkit.settings import limits
            max_faces = limits.max_faces
        if len(f) > max_faces:
            from fabkit.errors import LimitExceeded
            raise LimitExceeded(f"mesh file {str(p)!r} has {len(f)} faces, more than the "
                                f"limit max_faces={max_faces}; raise the limit or decimate")
        if ext == "stl" or ext in ("glb", "gltf"):
            v, f = weld(v, f)
        return cls(v, f, units=units, repair=repair, name=p.stem)

    @classmethod
    def from_trimesh(cls, mesh: trimesh.Trimesh, units: str = "mm", **kw: Any) -> Surface:
        """Wrap a :class:`trimesh.Trimesh` (its arrays are copied)."""
        return cls(np.array(mesh.vertices), np.array(mesh.faces), units=units, **kw)

    # ------------------------------------------------------------------ raw data
    @property
    def vertices(self) -> NDArray[np.float64]:
        """(n, 3) float64 vertex coordinates (read-only)."""
        return self._vertices

    @property
    def faces(self) -> NDArray[np.int64]:
        """(m, 3) int64 triangles (read-only)."""
        return self._faces

    @property
    def n_vertices(self) -> int:
        return len(self._vertices)

    @property
    def n_faces(self) -> int:
        return len(self._faces)

    def __repr__(self) -> str:
        return (f"Surface(name={self.name!r}, vertices={self.n_vertices}, "
                f"faces={self.n_faces}, units={self.units!r})")

    # ------------------------------------------------------------------ topology
    @cached
    def halfedges(self) -> NDArray[np.int64]:
        """(3m, 2) directed edges ``(f[i], f[i+1])``, face-major (half-edge 3*f + k)."""
        f = self._faces
        return np.stack([f, np.roll(f, -1, axis=1)], axis=2).reshape(-1, 2)

    @cached
    def _edge_sort(self) -> tuple[NDArray[np.int64], NDArray[np.bool_], NDArray[np.int64]]:
        """One stable sort of the half-edges by undirected edge: (order, first, edge id).

        Everything edge-related (unique edges, twins, edge faces, manifoldness and
        orientation checks) is read off this single sort.
        """
        he = self.halfedges
        n = self.n_vertices
        codes = np.minimum(he[:, 0], he[:, 1]) * n + np.maximum(he[:, 0], he[:, 1])
        order = np.argsort(codes, kind="stable")
        sc = codes[order]
        first = np.ones(len(sc), bool)
        first[1:] = sc[1:] != sc[:-1]
        edge_sorted = np.cumsum(first) - 1
        return order, first, edge_sorted

    @cached
    def edges_unique(self) -> NDArray[np.int64]:
        """(e, 2) undirected edges, sorted vertex pairs, lexicographically sorted."""
        order, first, _ = self._edge_sort
        he = self.halfedges[order[first]]
        return np.sort(he, axis=1)

    @cached
    def halfedge_edge(self) -> NDArray[np.int64]:
        """(3m,) index into :attr:`edges_unique` of each half-edge."""
        order, _, edge_sorted = self._edge_sort
        out = np.empty(len(order), dtype=np.int64)
        out[order] = edge_sorted
        return out

    @cached
    def edge_faces(self) -> NDArray[np.int64]:
        """(e, 2) the faces on each edge; -1 where the edge is on the boundary."""
        order, first, edge_sorted = self._edge_sort
        out = np.full((int(first.sum()), 2), -1, dtype=np.int64)
        faces = order // 3
        out[edge_sorted[first], 0] = faces[first]
        out[edge_sorted[~first], 1] = faces[~first]
        return out

    @cached
    def halfedge_twin(self) -> NDArray[np.int64]:
        """(3m,) the opposite half-edge of each half-edge; -1 on the boundary."""
        order, first, _ = self._edge_sort
        twin = np.full(len(order), -1, dtype=np.int64)
        pair = np.nonzero(~first[1:])[0]
        a, b = order[pair], order[pair + 1]
        twin[a] = b
        twin[b] = a
        return twin

    @cached
    def face_adjacency(self) -> NDArray[np.int64]:
        """(m, 3) neighbour face across edge k of each face (edge k = corners k, k+1); -1 on
        the boundary."""
        twin = self.halfedge_twin
        adj = np.where(twin >= 0, twin // 3, -1)
        return adj.reshape(-1, 3)

    @cached
    def boundary_edges(self) -> NDArray[np.int64]:
        """(b, 2) directed boundary half-edges, oriented as in their face."""
        return self.halfedges[self.halfedge_twin < 0]

    @cached
    def boundary_loops(self) -> list[NDArray[np.int64]]:
        """Closed boundary loops as vertex index arrays (longest first)."""
        be = self.boundary_edges
        nxt = dict(zip(be[:, 0].tolist(), be[:, 1].tolist()))
        loops: list[NDArray[np.int64]] = []
        seen: set[int] = set()
        for start in be[:, 0].tolist():
            if start in seen:
                continue
            loop = [start]
            seen.add(start)
            cur = nxt[start]
            while cur != start and cur not in seen:
                loop.append(cur)
                seen.add(cur)
                cur = nxt.get(cur, start)
            loops.append(readonly(np.array(loop, dtype=np.int64)))
        loops.sort(key=len, reverse=True)
        return loops

    @cached
    def is_boundary_vertex(self) -> NDArray[np.bool_]:
        """(n,) True for vertices on the boundary."""
        out = np.zeros(self.n_vertices, bool)
        out[self.boundary_edges.ravel()] = True
        return out

    def _check_manifold(self) -> None:
        _, first, edge_sorted = self._edge_sort
        counts = np.bincount(edge_sorted, minlength=int(first.sum()))
        bad = np.nonzero(counts > 2)[0]
        if bad.size:
            pairs = [tuple(self.edges_unique[e].tolist()) for e in bad[:10]]
            raise GeometryError(
                f"mesh has {bad.size} non-manifold edges (shared by more than two faces), "
                f"e.g. vertex pairs {pairs}; split or remove the extra faces",
                ids=bad.tolist(), kind="edges")

    def _same_direction_pairs(self) -> NDArray[np.int64]:
        """Edges whose two half-edges run the same way (manifold mesh assumed)."""
        order, first, edge_sorted = self._edge_sort
        pair = np.nonzero(~first[1:])[0]
        he = self.halfedges
        same = he[order[pair], 0] == he[order[pair + 1], 0]
        return edge_sorted[pair[same] + 1]

    def _orientation_consistent(self) -> bool:
        return len(self._same_direction_pairs()) == 0

    def _inconsistent_edges(self) -> list[int]:
        return sorted(int(e) for e in self._same_direction_pairs())

    def _reoriented(self) -> NDArray[np.int64]:
        import trimesh
        mesh = trimesh.Trimesh(self._vertices, self._faces, process=False)
        trimesh.repair.fix_winding(mesh)
        return np.asarray(mesh.faces, dtype=np.int64)

    # ------------------------------------------------------------------ geometry
    @cached
    def face_normals(self) -> NDArray[np.float64]:
        """(m, 3) unit face normals."""
        v, f = self._vertices, self._faces
        cr = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        return cr / np.linalg.norm(cr, axis=1, keepdims=True)

    @cached
    def face_areas(self) -> NDArray[np.float64]:
        """(m,) face areas."""
        v, f = self._vertices, self._faces
        cr = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        return 0.5 * np.linalg.norm(cr, axis=1)

    @cached
    def corner_angles(self) -> NDArray[np.float64]:
        """(m, 3) interior angle of each face at each corner."""
        v, f = self._vertices, self._faces
        out = np.empty(f.shape)
        for k in range(3):
            a = v[f[:, (k + 1) % 3]] - v[f[:, k]]
            b = v[f[:, (k + 2) % 3]] - v[f[:, k]]
            out[:, k] = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1),
                                   np.einsum("ij,ij->i", a, b))
        return out

    @cached
    def vertex_angle_sums(self) -> NDArray[np.float64]:
        """(n,) total angle θ around each vertex."""
        return np.bincount(self._faces.ravel(), weights=self.corner_angles.ravel(),
                           minlength=self.n_vertices).astype(np.float64)

    @cached
    def angle_defect(self) -> NDArray[np.float64]:
        """(n,) discrete Gaussian curvature 2π − θ (π − θ on the boundary)."""
        full = np.where(self.is_boundary_vertex, np.pi, 2 * np.pi)
        return full - self.vertex_angle_sums

    @cached
    def vertex_normals(self) -> NDArray[np.float64]:
        """(n, 3) unit vertex normals, angle-weighted."""
        w = self.corner_angles
        n = np.zeros((self.n_vertices, 3))
        for k in range(3):
            np.add.at(n, self._faces[:, k], self.face_normals * w[:, k:k + 1])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        norm[norm == 0] = 1.0
        return n / norm

    @cached
    def vertex_areas(self) -> NDArray[np.float64]:
        """(n,) barycentric vertex areas (a third of each incident face)."""
        return np.bincount(self._faces.ravel(), weights=np.repeat(self.face_areas / 3, 3),
                           minlength=self.n_vertices).astype(np.float64)

    @cached
    def area(self) -> float:
        """Total surface area."""
        return float(self.face_areas.sum())

    @cached
    def bounds(self) -> NDArray[np.float64]:
        """(2, 3) min and max corner of the bounding box."""
        return np.stack([self._vertices.min(0), self._vertices.max(0)])

    @cached
    def diagonal(self) -> float:
        """Length of the bounding-box diagonal."""
        b = self.bounds
        return float(np.linalg.norm(b[1] - b[0]))

    @cached
    def edge_lengths(self) -> NDArray[np.float64]:
        """(e,) length of each unique edge."""
        e = self.edges_unique
        return np.linalg.norm(self._vertices[e[:, 1]] - self._vertices[e[:, 0]], axis=1)

    @cached
    def mean_edge_length(self) -> float:
        return float(self.edge_lengths.mean())

    @cached
    def trimesh(self) -> trimesh.Trimesh:
        """The surface as a :class:`trimesh.Trimesh` (shares no memory; do not modify)."""
        import trimesh
        return trimesh.Trimesh(np.array(self._vertices), np.array(self._faces), process=False)

    # ------------------------------------------------------------------ locator
    @cached
    def _locator(self) -> Any:
        """The :class:`~fabkit.geometry.locate.FaceLocator` of the faces (built once)."""
        from fabkit.geometry.locate import FaceLocator

        def rtree(p: NDArray[np.float64]) -> Any:
            return self.trimesh.nearest.on_surface(p)
        return FaceLocator(self._vertices, self._faces, fallback=rtree)

    def locate(self, points: ArrayLike, max_distance: float | None = None) -> Location:
        """Closest surface points of many query points, as face ids and barycentrics.

        Vectorised over all points; the spatial index (a k-d tree of face centroids,
        :mod:`fabkit.geometry.locate`) is built once per surface. Exact: of equal
        distances the lowest face id wins.

        Parameters
        ----------
        points : (n, 3) float
        max_distance : float, optional
            Raise if a point is farther than this from the surface.

        Returns
        -------
        Location
        """
        pts = as_float_array(np.atleast_2d(points), (-1, 3), "points")
        closest, dist, tri = self._locator.query(pts)
        bary = self.barycentric(tri, closest)
        if max_distance is not None:
            far = np.nonzero(dist > max_distance)[0]
            if far.size:
                raise InvalidInput(
                    f"points {format_ids(far.tolist())} are {float(dist[far].max()):.6g} "
                    f"{self.units} from the surface, more than max_distance={max_distance:g}; "
                    "give points on (or near) the surface", ids=far.tolist())
        return Location(tri, bary, np.asarray(closest, dtype=np.float64),
                        np.asarray(dist, dtype=np.float64))

    def barycentric(self, faces: ArrayLike, points: ArrayLike) -> NDArray[np.float64]:
        """(n, 3) barycentric coordinates of ``points`` in ``faces`` (projected to the plane)."""
        fid = np.asarray(faces, dtype=np.int64)
        p = np.asarray(points, dtype=np.float64)
        tri = self._vertices[self._faces[fid]]
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        v0, v1, v2 = b - a, c - a, p - a
        d00 = np.einsum("ij,ij->i", v0, v0)
        d01 = np.einsum("ij,ij->i", v0, v1)
        d11 = np.einsum("ij,ij->i", v1, v1)
        d20 = np.einsum("ij,ij->i", v2, v0)
        d21 = np.einsum("ij,ij->i", v2, v1)
        den = d00 * d11 - d01 * d01
        w1 = (d11 * d20 - d01 * d21) / den
        w2 = (d00 * d21 - d01 * d20) / den
        return np.stack([1 - w1 - w2, w1, w2], axis=1)

    def point_at(self, faces: ArrayLike, barycentric: ArrayLike) -> NDArray[np.float64]:
        """(n, 3) xyz of surface points given by face ids and barycentric coordinates."""
        fid, w = self._face_bary(faces, barycentric)
        return np.einsum("ij,ijk->ik", w, self._vertices[self._faces[fid]])

    def _face_bary(self, faces: ArrayLike, barycentric: ArrayLike
                   ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Face ids checked to lie in 0..n_faces-1 (no wrap-around of -1) and (n, 3)
        finite barycentrics, one row per id."""
        fid = check_indices(np.atleast_1d(np.asarray(faces)), self.n_faces, "faces", "faces")
        w = as_float_array(np.atleast_2d(np.asarray(barycentric)), (len(fid), 3),
                           "barycentric")
        return fid.reshape(-1), w

    def normal_at(self, faces: ArrayLike, barycentric: ArrayLike) -> NDArray[np.float64]:
        """(n, 3) unit normals interpolated from vertex normals (smooth shading)."""
        fid, w = self._face_bary(faces, barycentric)
        n = np.einsum("ij,ijk->ik", w, self.vertex_normals[self._faces[fid]])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    # ------------------------------------------------------------------ delegations
    # Geometric methods live in their own modules; these are the names users type.
    def curvature(self, **kw: Any) -> Any:
        """Per-vertex principal curvatures and directions (see :mod:`fabkit.geometry.curvature`)."""
        from fabkit.geometry.curvature import curvature
        return curvature(self, **kw)

    def trace_geodesic(self, start: ArrayLike, direction: ArrayLike, length: float,
                       **kw: Any) -> SurfaceCurve:
        """Trace one straightest geodesic (see :func:`fabkit.geometry.geodesics.trace_geodesic`)."""
        from fabkit.geometry.geodesics import trace_geodesic
        return trace_geodesic(self, start, direction, length, **kw)

    def trace_geodesics(self, starts: ArrayLike, directions: ArrayLike, lengths: ArrayLike,
                        **kw: Any) -> list[SurfaceCurve]:
        """Trace many straightest geodesics at once (see :mod:`fabkit.geometry.geodesics`)."""
        from fabkit.geometry.geodesics import trace_geodesics
        return trace_geodesics(self, starts, directions, lengths, **kw)

    def transport_vectors(self, points: ArrayLike, vector: ArrayLike) -> NDArray[np.float64]:
        """Transport ``vector`` along a polyline on the surface (paper 1, Fig. 3)."""
        from fabkit.geometry.geodesics import transport_vectors
        return transport_vectors(self, points, vector)


def weld(vertices: NDArray[np.float64], faces: NDArray[Any],
         rel_tol: float | None = None) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Merge vertices closer than ``rel_tol`` × bounding-box diagonal."""
    v = np.asarray(vertices, dtype=np.float64)
    if len(v) == 0:
        return v, np.asarray(faces, dtype=np.int64)
    if not np.all(np.isfinite(v)):
        return v, np.asarray(faces, dtype=np.int64)  # Surface() reports the NaNs
    diag = float(np.linalg.norm(v.max(0) - v.min(0))) or 1.0
    q = np.round(v / (diag * (rel_tol or tol.merge))).astype(np.int64)
    _, first, inverse = np.unique(q, axis=0, return_index=True, return_inverse=True)
    f = np.asarray(faces)
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        return v, f.astype(np.int64)  # Surface() reports the bad indices
    return v[first], inverse.reshape(-1)[f].astype(np.int64)


def _preflight(p: Path, ext: str, max_faces: int | None) -> None:
    """Refuse a file too large to read, or one that declares more faces than the limit,
    before it is parsed (fabkit.settings: max_input_mb, max_faces)."""
    from fabkit import settings
    from fabkit._util.meshfile import face_count_hint
    from fabkit.errors import LimitExceeded
    lim = settings.limits
    settings.check_file_size(p, "mesh file", lim.max_input_mb, "FABKIT_MAX_INPUT_MB")
    if ext not in MESH_FORMATS:
        return
    n = face_count_hint(p, ext)
    cap = lim.max_faces if max_faces is None else max_faces
    if n is not None and n > cap:
        raise LimitExceeded(f"mesh file {str(p)[-100:]!r} has {n} faces, more than the limit "
                            f"max_faces={cap}; decimate it, or raise the limit "
                            "(FABKIT_MAX_FACES or fabkit.settings.set_limits)")
