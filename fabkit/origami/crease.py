"""Crease meshes: rigid facets joined by fold edges, stored FOLD-style.

:class:`CreaseMesh` holds flat parallel arrays named after the FOLD format
(``vertices_coords``, ``edges_vertices``, ``edges_assignment``,
``faces_vertices``) plus the kind of every fold edge in the sense of the BDFFPQ
paper (Tachi, §2.3): an ordinary foldline ``"FL"`` (0 in the developed state,
±π flat-folded) or a complementary foldline ``"CFL"`` (±π developed, 0
flat-folded). Arrays are converted once on entry and read-only; derived data
(edge-face incidence, vertex stars in cyclic order, sector angles, interior
vertices, face adjacency across fold edges) is cached.

The coordinates are a *reference state*: any configuration in which every facet
has its true shape. For a plain crease pattern this is the developed (flat) sheet;
the generators of eggbox, hybrid and cylindrical meshes give a semi-folded 3D
state, which is what the paper's design method (Eqs. 8-9) works on.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import as_float_array, check_indices
from fabkit._util.caching import cached, readonly
from fabkit.errors import GeometryError, InvalidInput, format_ids

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.origami.conditions import ConditionReport
    from fabkit.origami.fold_path import FoldPath
    from fabkit.origami.kinematics import ClosureReport, Motion

__all__ = ["ASSIGNMENTS", "FOLD_EDGES", "CreaseMesh", "VertexStar", "check_t"]

#: FOLD 1.2 edge assignments: Boundary, Mountain, Valley, Flat, Unassigned, Cut, Join.
ASSIGNMENTS = ("B", "M", "V", "F", "U", "C", "J")
#: Assignments of edges that rotate during folding.
FOLD_EDGES = ("M", "V", "U")
KINDS = ("FL", "CFL", "")


_readonly = readonly


def check_t(t: Any) -> float:
    """Return ``t`` as float after checking ``0 <= t <= π``.

    Raises
    ------
    InvalidInput
        If ``t`` is not a finite number in ``[0, π]``.
    """
    try:
        v = float(t)
    except (TypeError, ValueError):
        raise InvalidInput(f"folding parameter t must be a number in [0, pi], got {t!r}") from None
    if not np.isfinite(v) or v < 0.0 or v > np.pi:
        raise InvalidInput(f"folding parameter t must be in [0, pi] (0 developed, pi "
                           f"flat-folded), got {t!r}; clip it to the interval")
    return v


def _signs(asg: NDArray[np.str_]) -> NDArray[np.float64]:
    return np.where(asg == "V", 1.0, np.where(asg == "M", -1.0, 0.0))


@dataclass(frozen=True)
class VertexStar:
    """The edges and facets around one vertex, in counter-clockwise order.

    Attributes
    ----------
    vertex : int
        The centre vertex.
    edges : (k,) int64
        Incident edges ``e_0 .. e_{k-1}`` in cyclic (counter-clockwise) order.
    faces : (k,) int64
        ``faces[i]`` is the facet between ``edges[i]`` and ``edges[i+1]``
        (-1 for the open gap of a boundary vertex).
    sectors : (k,) float64
        Sector angle θ_i of ``faces[i]`` at the vertex, radians (0 for a gap).
    closed : bool
        True for an interior vertex (the facet fan closes).
    """

    vertex: int
    edges: NDArray[np.int64]
    faces: NDArray[np.int64]
    sectors: NDArray[np.float64]
    closed: bool

    @property
    def degree(self) -> int:
        """Number of incident edges."""
        return len(self.edges)


class CreaseMesh:
    """A polyhedral surface of rigid facets hinged along fold edges (FOLD-style arrays).

    Parameters
    ----------
    vertices_coords : (n, 2) or (n, 3) float
        Reference state of the vertices in model units (2D coordinates get z = 0).
    edges_vertices : (m, 2) int
        Edges as vertex index pairs.
    edges_assignment : (m,) str
        One FOLD letter per edge: ``B`` boundary, ``M`` mountain, ``V`` valley, ``F`` flat,
        ``U`` unassigned, ``C`` cut, ``J`` join. Lower case is accepted.
    faces_vertices : sequence of sequences of int, optional
        Facets as vertex loops, counter-clockwise seen from the front. Derived from the
        planar crease pattern when missing (2D reference states only).
    edges_kind : (m,) str, optional
        ``"FL"`` or ``"CFL"`` per fold edge (``""`` for boundary, flat, cut and join
        edges). Default: every fold edge is an ordinary foldline.
    edges_fold_angle : (m,) float, optional
        Target fold angle per edge in radians (valley positive; NaN = unknown), as read
        from FOLD ``edges_foldAngle``.
    units : str
        Length unit of the coordinates (written as FOLD ``frame_unit``).
    fields : dict, optional
        Other FOLD keys to keep (file metadata, custom ``ns:key`` entries, ...).
    frames : list of dict, optional
        Extra FOLD frames (``file_frames``) to keep.

    Raises
    ------
    InvalidInput
        Bad shapes, NaN coordinates, indices out of range (naming the rows), unknown
        assignment letters or kinds, degenerate or repeated edges, faces with fewer than
        three vertices.
    GeometryError
        Non-manifold edges (more than two facets) or inconsistent facet orientation.

    Examples
    --------
    >>> m = CreaseMesh([[0, 0], [1, 0], [1, 1], [0, 1]],
    ...                [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]],
    ...                ["B", "B", "B", "B", "V"], [[0, 1, 2], [0, 2, 3]])
    >>> m.n_faces, m.fold_edges.tolist()
    (2, [4])
    """

    def __init__(self, vertices_coords: ArrayLike, edges_vertices: ArrayLike,
                 edges_assignment: Any, faces_vertices: Any = None, *,
                 edges_kind: Any = None, edges_fold_angle: ArrayLike | None = None,
                 units: str = "mm", fields: dict[str, Any] | None = None,
                 frames: list[dict[str, Any]] | None = None) -> None:
        coords, self.dim = _coords_of(vertices_coords)
        n = len(coords)
        ev = _edges_of(edges_vertices, n)
        m = len(ev)
        asg = _assignments(edges_assignment, m)
        kinds = _kinds(edges_kind, asg)
        fa = _fold_angles_of(edges_fold_angle, m)
        if not isinstance(units, str) or not units:
            raise InvalidInput(f"units must be a non-empty string such as 'mm', got {units!r}")
        self.units = units
        self._fields: dict[str, Any] = copy.deepcopy(dict(fields or {}))
        self._frames: tuple[dict[str, Any], ...] = tuple(copy.deepcopy(list(frames or [])))
        self._coords = _readonly(coords)
        self._ev = _readonly(ev)
        self._asg = _readonly(asg)
        self._kind = _readonly(kinds)
        self._fa = _readonly(fa)
        if faces_vertices is None:
            from fabkit.origami.planar import planar_faces
            faces = planar_faces(self._coords, self._ev, self._asg)
        else:
            faces = _faces(faces_vertices, n)
        self._faces = self._complete_edges(faces)
        try:
            self._check_manifold()
        except GeometryError:
            if self.dim != 2:
                raise
            # a 2D crease pattern with mixed facet orientation: list every facet CCW
            for k in [k for k in self.__dict__ if k.startswith("_cache_")]:
                del self.__dict__[k]
            self._faces = tuple(_readonly(_ccw(self._coords, f)) for f in self._faces)
            self._check_manifold()
        self._frozen = True

    def __setattr__(self, name: str, value: Any) -> None:
        if self.__dict__.get("_frozen"):
            raise AttributeError(f"CreaseMesh is immutable (cannot set {name!r}); build a new "
                                 "one, e.g. with with_coords()")
        object.__setattr__(self, name, value)

    @property
    def fields(self) -> Mapping[str, Any]:
        """Other FOLD keys kept from the file (read-only view)."""
        return MappingProxyType(self._fields)

    @property
    def frames(self) -> tuple[dict[str, Any], ...]:
        """Extra FOLD frames kept from the file (``file_frames``)."""
        return self._frames

    # ------------------------------------------------------------------ construction
    def _complete_edges(self, faces: list[NDArray[np.int64]]) -> tuple[NDArray[np.int64], ...]:
        """Add facet sides missing from edges_vertices (as 'F' edges); orient facets."""
        n = self.n_vertices
        known = np.minimum(self._ev[:, 0], self._ev[:, 1]) * n + np.maximum(self._ev[:, 0],
                                                                            self._ev[:, 1])
        flat = np.concatenate(faces).astype(np.int64)
        lens = np.asarray([len(f) for f in faces])
        start = np.r_[0, np.cumsum(lens)[:-1]]
        face = np.repeat(np.arange(len(faces)), lens)
        corner = np.arange(len(flat)) - start[face]
        nxt = flat[start[face] + (corner + 1) % lens[face]]
        key = np.minimum(flat, nxt) * n + np.maximum(flat, nxt)
        missing = ~np.isin(key, known)
        if missing.any():
            uk, first = np.unique(key[missing], return_index=True)
            order = np.argsort(first)
            uk = uk[order]
            extra = np.column_stack([uk // n, uk % n]).astype(np.int64)
            k = len(extra)
            self._ev = _readonly(np.vstack([self._ev, extra]))
            self._asg = _readonly(np.concatenate([self._asg, np.full(k, "F")]))
            self._kind = _readonly(np.concatenate([self._kind, np.full(k, "",
                                                                       dtype=self._kind.dtype)]))
            self._fa = _readonly(np.concatenate([self._fa, np.zeros(k)]))
            self._fields.pop("faces_edges", None)
            self._fields.pop("edges_faces", None)
        return tuple(_readonly(f) for f in faces)

    def _check_manifold(self) -> None:
        _ = self.edges_faces                     # raises on inconsistent orientation
        over = self.__dict__.get("_overfull", [])
        if over:
            raise GeometryError(
                f"edges {format_ids(over)} are shared by more than two facets; a crease mesh "
                "must be a manifold surface", ids=over, kind="edges")

    # ------------------------------------------------------------------ FOLD-style arrays
    @property
    def vertices_coords(self) -> NDArray[np.float64]:
        """(n, 3) float64 reference coordinates (read-only)."""
        return self._coords

    @property
    def edges_vertices(self) -> NDArray[np.int64]:
        """(m, 2) int64 vertex pairs."""
        return self._ev

    @property
    def edges_assignment(self) -> NDArray[np.str_]:
        """(m,) FOLD assignment letters."""
        return self._asg

    @property
    def edges_kind(self) -> NDArray[np.str_]:
        """(m,) ``"FL"``, ``"CFL"`` or ``""`` (edges that do not fold)."""
        return self._kind

    @property
    def edges_fold_angle(self) -> NDArray[np.float64]:
        """(m,) target fold angle in radians as given (NaN = unknown)."""
        return self._fa

    @property
    def faces_vertices(self) -> tuple[NDArray[np.int64], ...]:
        """Facets as counter-clockwise vertex loops (one read-only int64 array each)."""
        return self._faces

    # short names
    @property
    def vertices(self) -> NDArray[np.float64]:
        """(n, 3) reference coordinates (alias of :attr:`vertices_coords`)."""
        return self._coords

    @property
    def edges(self) -> NDArray[np.int64]:
        """(m, 2) edges (alias of :attr:`edges_vertices`)."""
        return self._ev

    @property
    def assignment(self) -> NDArray[np.str_]:
        """(m,) assignment letters (alias of :attr:`edges_assignment`)."""
        return self._asg

    @cached
    def faces(self) -> NDArray[np.int64]:
        """(f, k) int64 facets; rows of shorter facets are padded with -1."""
        k = max(len(f) for f in self._faces)
        out = np.full((len(self._faces), k), -1, dtype=np.int64)
        for i, f in enumerate(self._faces):
            out[i, :len(f)] = f
        return out

    @property
    def n_vertices(self) -> int:
        """Number of vertices."""
        return len(self._coords)

    @property
    def n_edges(self) -> int:
        """Number of edges."""
        return len(self._ev)

    @property
    def n_faces(self) -> int:
        """Number of facets."""
        return len(self._faces)

    @cached
    def is_quad(self) -> bool:
        """True if every facet is a quadrilateral."""
        return all(len(f) == 4 for f in self._faces)

    # ------------------------------------------------------------------ topology
    @cached
    def _edge_keys(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        n = self.n_vertices
        key = np.minimum(self._ev[:, 0], self._ev[:, 1]) * n + np.maximum(self._ev[:, 0],
                                                                          self._ev[:, 1])
        order = np.argsort(key)
        return key[order], order

    def edge_ids(self, a: ArrayLike, b: ArrayLike) -> NDArray[np.int64]:
        """Edge index of each vertex pair ``(a[i], b[i])`` (-1 if there is no such edge)."""
        a = np.asarray(a, dtype=np.int64)
        b = np.asarray(b, dtype=np.int64)
        n = self.n_vertices
        key = np.minimum(a, b) * n + np.maximum(a, b)
        skey, order = self._edge_keys
        pos = np.clip(np.searchsorted(skey, key), 0, len(skey) - 1)
        return np.where(skey[pos] == key, order[pos], -1)

    @cached
    def _face_start(self) -> NDArray[np.int64]:
        """(f + 1,) offset of every facet's first half-edge."""
        start = np.zeros(self.n_faces + 1, dtype=np.int64)
        np.cumsum([len(f) for f in self._faces], out=start[1:])
        return start

    @cached
    def halfedges(self) -> NDArray[np.int64]:
        """(h, 4) int64 rows ``(face, corner, tail, head)`` of every facet side."""
        start = self._face_start
        lens = np.diff(start)
        flat = np.concatenate(self._faces).astype(np.int64)
        face = np.repeat(np.arange(self.n_faces), lens)
        corner = np.arange(len(flat)) - start[face]
        return np.column_stack([face, corner, flat, flat[self.halfedge_next]]).astype(np.int64)

    @cached
    def halfedge_next(self) -> NDArray[np.int64]:
        """(h,) index of the next half-edge in the same facet."""
        start = self._face_start
        lens = np.diff(start)
        face = np.repeat(np.arange(self.n_faces), lens)
        corner = np.arange(start[-1]) - start[face]
        return (start[face] + (corner + 1) % lens[face]).astype(np.int64)

    @cached
    def halfedge_prev(self) -> NDArray[np.int64]:
        """(h,) index of the previous half-edge in the same facet."""
        start = self._face_start
        lens = np.diff(start)
        face = np.repeat(np.arange(self.n_faces), lens)
        corner = np.arange(start[-1]) - start[face]
        return (start[face] + (corner - 1) % lens[face]).astype(np.int64)

    @cached
    def halfedge_edges(self) -> NDArray[np.int64]:
        """(h,) int64 edge index of every half-edge."""
        he = self.halfedges
        return self.edge_ids(he[:, 2], he[:, 3])

    @cached
    def faces_edges(self) -> tuple[NDArray[np.int64], ...]:
        """Edge index of every facet side, ``faces_edges[f][i]`` joins corners i and i+1."""
        he_e = self.halfedge_edges
        st = self._face_start
        return tuple(_readonly(he_e[st[i]:st[i + 1]].copy()) for i in range(self.n_faces))

    @cached
    def edges_faces(self) -> NDArray[np.int64]:
        """(m, 2) int64: column 0 the facet with the edge as (u→v) side, 1 the other; -1 none.

        ``u, v = edges_vertices[e]``. Cut edges (``C``) keep both facets but do not join
        them (see :attr:`face_adjacency`).
        """
        he = self.halfedges
        e = self.halfedge_edges
        ef = np.full((self.n_edges, 2), -1, dtype=np.int64)
        forward = self._ev[e, 0] == he[:, 2]
        over: list[int] = []
        bad_dir: list[int] = []
        for col, mask in ((0, forward), (1, ~forward)):
            ee, ff = e[mask], he[mask, 0]
            uniq, cnt = np.unique(ee, return_counts=True)
            bad_dir.extend(uniq[cnt > 1].tolist())
            ef[ee, col] = ff
        # an edge used twice in the same direction: inconsistent orientation or non-manifold
        total = np.bincount(e, minlength=self.n_edges)
        over = np.nonzero(total > 2)[0].tolist()
        if over:
            self.__dict__["_overfull"] = over
        elif bad_dir:
            bad = sorted(set(bad_dir))
            raise GeometryError(
                f"facets are not consistently oriented (edges {format_ids(bad)} are traversed "
                "twice in the same direction); list every facet counter-clockwise",
                ids=bad, kind="edges")
        return ef

    @cached
    def face_adjacency(self) -> NDArray[np.int64]:
        """(k, 3) int64 rows ``(f, g, edge)``: facets joined by a hinge (every non-cut edge)."""
        ef = self.edges_faces
        keep = (ef[:, 0] >= 0) & (ef[:, 1] >= 0) & (self._asg != "C")
        idx = np.nonzero(keep)[0]
        return np.column_stack([ef[idx, 0], ef[idx, 1], idx]).astype(np.int64)

    @cached
    def fold_adjacency(self) -> NDArray[np.int64]:
        """(k, 3) rows ``(f, g, edge)`` of :attr:`face_adjacency` whose edge folds (M, V, U)."""
        adj = self.face_adjacency
        return adj[np.isin(self._asg[adj[:, 2]], FOLD_EDGES)]

    @cached
    def fold_edges(self) -> NDArray[np.int64]:
        """Indices of edges that rotate (M, V, U) and have two facets."""
        ef = self.edges_faces
        mask = np.isin(self._asg, FOLD_EDGES) & (ef[:, 0] >= 0) & (ef[:, 1] >= 0)
        return np.nonzero(mask)[0].astype(np.int64)

    @cached
    def boundary_edges(self) -> NDArray[np.int64]:
        """Edges with fewer than two joined facets (or cut)."""
        ef = self.edges_faces
        mask = (ef[:, 0] < 0) | (ef[:, 1] < 0) | (self._asg == "C")
        return np.nonzero(mask)[0].astype(np.int64)

    @cached
    def vertex_stars(self) -> tuple[VertexStar, ...]:
        """:class:`VertexStar` of every vertex (facet fan in counter-clockwise order)."""
        he = self.halfedges
        he_e = self.halfedge_edges
        n = self.n_vertices
        # corner c of face f at vertex v: outgoing side (v -> next) and incoming (prev -> v)
        prev_idx = self.halfedge_prev
        out_edge = he_e                      # edge (v -> next) of corner at tail v
        in_edge = he_e[prev_idx]             # edge (prev -> v)
        corner_v = he[:, 2]
        ang = self.corner_angles_flat
        cut = self._asg == "C"
        m = self.n_edges
        # next corner counter-clockwise around the same vertex: the one whose out edge is
        # this corner's in edge (none across a cut)
        key_out = corner_v * m + out_edge
        so = np.argsort(key_out)
        key_in = corner_v * m + in_edge
        pos = np.clip(np.searchsorted(key_out[so], key_in), 0, len(so) - 1)
        nxt = np.where((key_out[so][pos] == key_in) & ~cut[in_edge], so[pos], -1)
        has_prev = np.zeros(len(he), dtype=bool)
        has_prev[nxt[nxt >= 0]] = True
        order = np.lexsort((has_prev, corner_v))     # per vertex: corners without prev first
        bounds = np.searchsorted(corner_v[order], np.arange(n + 1))
        nxt_l, out_l, in_l = nxt.tolist(), out_edge.tolist(), in_edge.tolist()
        face_l, ang_l = he[:, 0].tolist(), ang.tolist()
        order_l, bounds_l = order.tolist(), bounds.tolist()
        empty_i = _readonly(np.zeros(0, np.int64))
        empty_f = _readonly(np.zeros(0))
        stars: list[VertexStar] = []
        for v in range(n):
            lo, hi = bounds_l[v], bounds_l[v + 1]
            if lo == hi:
                stars.append(VertexStar(v, empty_i, empty_i, empty_f, False))
                continue
            c = order_l[lo]
            seq_e: list[int] = []
            seq_f: list[int] = []
            seq_a: list[float] = []
            closed = False
            for _ in range(hi - lo):
                seq_e.append(out_l[c])
                seq_f.append(face_l[c])
                seq_a.append(ang_l[c])
                c2 = nxt_l[c]
                if c2 < 0:
                    seq_e.append(in_l[c])
                    seq_f.append(-1)
                    seq_a.append(0.0)
                    break
                if c2 == order_l[lo]:
                    closed = True
                    break
                c = c2
            stars.append(VertexStar(v, _readonly(np.asarray(seq_e, np.int64)),
                                    _readonly(np.asarray(seq_f, np.int64)),
                                    _readonly(np.asarray(seq_a)),
                                    closed and len(seq_f) == hi - lo))
        return tuple(stars)

    @cached
    def interior_vertices(self) -> NDArray[np.int64]:
        """Vertices whose facet fan closes (sorted)."""
        return np.asarray([s.vertex for s in self.vertex_stars if s.closed], dtype=np.int64)

    @cached
    def fold_stars(self) -> tuple[VertexStar, ...]:
        """Interior vertex stars over the fold edges only (M, V, U), one per vertex with folds.

        Flat (``F``), join and other non-folding edges are not foldlines: the facets on
        both sides of one move as a single rigid panel, so the sectors between two
        consecutive fold edges are summed. ``faces[i]`` is the first facet after
        ``edges[i]`` (counter-clockwise); a vertex whose edges are all flat has no star
        here (it does not fold).
        """
        folds = np.isin(self._asg, FOLD_EDGES)
        out: list[VertexStar] = []
        for s in self.vertex_stars:
            if not s.closed:
                continue
            idx = np.nonzero(folds[s.edges])[0]
            if idx.size == 0:
                continue
            if idx.size == s.degree:
                out.append(s)
                continue
            twice = np.r_[s.sectors, s.sectors]
            secs = [float(np.sum(twice[i0:i1]))
                    for i0, i1 in zip(idx, np.r_[idx[1:], idx[0] + s.degree])]
            out.append(VertexStar(s.vertex, _readonly(s.edges[idx].copy()),
                                  _readonly(s.faces[idx].copy()),
                                  _readonly(np.asarray(secs)), True))
        return tuple(out)

    @cached
    def stars4(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
        """Interior stars with four fold edges, as arrays ``(vertices (k,), edges (k, 4),
        faces (k, 4))`` (see :attr:`fold_stars`: flat edges do not count)."""
        rows = [s for s in self.fold_stars if s.degree == 4]
        vs = np.asarray([s.vertex for s in rows], dtype=np.int64)
        es = np.asarray([s.edges for s in rows], dtype=np.int64).reshape(-1, 4)
        fs = np.asarray([s.faces for s in rows], dtype=np.int64).reshape(-1, 4)
        return _readonly(vs), _readonly(es), _readonly(fs)

    @cached
    def sectors4(self) -> NDArray[np.float64]:
        """(k, 4) sector angles θ_i of the stars of :attr:`stars4` (facet angles between
        consecutive fold edges, summed across flat edges)."""
        rows = [s.sectors for s in self.fold_stars if s.degree == 4]
        return np.asarray(rows, dtype=np.float64).reshape(-1, 4)

    # ------------------------------------------------------------------ geometry
    def corner_angles_of(self, coords: ArrayLike) -> NDArray[np.float64]:
        """Angle of every facet corner (aligned with :attr:`halfedges`) for other coordinates.

        Parameters
        ----------
        coords : (n, 3) float
            Vertex positions (any state; the angles are intrinsic to rigid facets).

        Returns
        -------
        (h,) float64
            Radians in ``[0, π]``.
        """
        x = np.asarray(coords, dtype=np.float64)
        he = self.halfedges
        prev_v = he[self.halfedge_prev, 2]
        p = x[he[:, 2]]
        a = x[he[:, 3]] - p
        b = x[prev_v] - p
        cr = np.linalg.norm(np.cross(a, b), axis=1)
        return np.arctan2(cr, np.einsum("ij,ij->i", a, b))

    @cached
    def corner_angles_flat(self) -> NDArray[np.float64]:
        """(h,) sector angle of every facet corner of the reference state (radians)."""
        return self.corner_angles_of(self._coords)

    def newell_of(self, coords: ArrayLike) -> NDArray[np.float64]:
        """(f, 3) Newell vectors (twice the vector area) of the facets for ``coords``."""
        x = np.asarray(coords, dtype=np.float64)
        he = self.halfedges
        cr = np.cross(x[he[:, 2]], x[he[:, 3]])
        return np.add.reduceat(cr, self._face_start[:-1], axis=0)

    @cached
    def face_normals(self) -> NDArray[np.float64]:
        """(f, 3) unit Newell normals of the facets in the reference state."""
        out = self.newell_of(self._coords)
        ln = np.linalg.norm(out, axis=1)
        bad = np.nonzero(ln <= 1e-300)[0]
        if bad.size:
            raise GeometryError(f"facets {format_ids(bad.tolist())} have zero area",
                                ids=bad.tolist(), kind="faces")
        return out / ln[:, None]

    @cached
    def diagonal(self) -> float:
        """Bounding-box diagonal of the reference state (model units)."""
        x = self._coords
        return float(np.linalg.norm(x.max(0) - x.min(0))) or 1.0

    @cached
    def is_flat(self) -> bool:
        """True if the reference state lies in a plane (a crease pattern or a flat state)."""
        x = self._coords - self._coords.mean(0)
        s = np.linalg.svd(x, compute_uv=False)
        return bool(s[-1] <= 1e-9 * max(s[0], 1e-300))

    @cached
    def reference_fold_angles(self) -> NDArray[np.float64]:
        """(m,) signed fold angle of every edge in the reference state (valley positive).

        Edges without two joined facets get 0. Where the two facets are coplanar and
        overlap (a flat-folded hinge) the angle is ±π with the sign of the assignment
        (π for ``U``).
        """
        from fabkit.origami.kinematics import dihedral_angles
        return dihedral_angles(self, self._coords)

    # ------------------------------------------------------------------ derived meshes
    def with_coords(self, coords: ArrayLike) -> CreaseMesh:
        """The same crease mesh with another reference state (e.g. a designed one)."""
        x = as_float_array(coords, (self.n_vertices, 3), "coords")
        return CreaseMesh(x, self._ev, self._asg, [f.tolist() for f in self._faces],
                          edges_kind=self._kind, edges_fold_angle=self._fa, units=self.units,
                          fields=dict(self._fields), frames=list(self._frames))

    def triangles(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Fan triangulation of the facets: ``(triangles (t, 3), facet of each (t,))``."""
        tris: list[list[int]] = []
        owner: list[int] = []
        for i, f in enumerate(self._faces):
            for k in range(1, len(f) - 1):
                tris.append([int(f[0]), int(f[k]), int(f[k + 1])])
                owner.append(i)
        return np.asarray(tris, np.int64), np.asarray(owner, np.int64)

    # ------------------------------------------------------------------ delegates
    @classmethod
    def load(cls, path: str | os.PathLike[str], **kw: Any) -> CreaseMesh:
        """Read a FOLD (``.fold``) or Origami Simulator SVG (``.svg``) crease pattern."""
        from fabkit.origami.fold_io import load
        return load(path, **kw)

    def save(self, path: str | os.PathLike[str], **kw: Any) -> None:
        """Write FOLD 1.2 (see :func:`fabkit.origami.fold_io.save`)."""
        from fabkit.origami.fold_io import save
        save(self, path, **kw)

    @cached
    def motion(self) -> Motion:
        """The one-DOF rigid folding motion (Eq. 3), see :class:`fabkit.origami.Motion`."""
        from fabkit.origami.kinematics import Motion
        return Motion(self)

    def simulate(self, **kw: Any) -> FoldPath:
        """Fold rigidly along a path of states (any vertex degree; Tachi 2009).

        See :func:`fabkit.origami.simulate.simulate` for the options (driving creases,
        target state, step, facets rigid or bending). :meth:`fold` keeps the closed form
        of the one-DOF BDFFPQ motion.
        """
        from fabkit.origami.simulate import simulate
        return simulate(self, **kw)

    def fold_angles(self, t: float) -> NDArray[np.float64]:
        """(m,) signed fold angle of every edge at folding parameter ``t`` in [0, π]."""
        return self.motion.fold_angles(t)

    def fold(self, t: float) -> NDArray[np.float64]:
        """(n, 3) vertex positions at folding parameter ``t`` (0 developed, π flat-folded)."""
        return self.motion.fold(t)

    def facet_transforms(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Rigid motion ``x ↦ R[f] x + p[f]`` of every facet at ``t`` (reference → folded)."""
        return self.motion.facet_transforms(t)

    def developed(self) -> NDArray[np.float64]:
        """(n, 3) vertex positions of the developed state (t = 0)."""
        return self.motion.fold(0.0)

    def flat_folded(self) -> NDArray[np.float64]:
        """(n, 3) vertex positions of the flat-folded state (t = π)."""
        return self.motion.fold(np.pi)

    def closure(self, t: float) -> ClosureReport:
        """Loop-closure residuals (Eq. 10) around every interior vertex and hole at ``t``."""
        return self.motion.closure(t)

    def conditions(self) -> ConditionReport:
        """Developability, flat-foldability, planarity, Kawasaki, Maekawa per vertex."""
        from fabkit.origami.conditions import check_conditions
        return check_conditions(self)

    def __repr__(self) -> str:
        return (f"CreaseMesh({self.n_vertices} vertices, {self.n_edges} edges, "
                f"{self.n_faces} facets, units={self.units!r})")


# ---------------------------------------------------------------------- input helpers
def _ccw(x: NDArray[np.float64], f: NDArray[np.int64]) -> NDArray[np.int64]:
    """A 2D facet loop, reversed if it runs clockwise (FOLD asks for counter-clockwise)."""
    p = x[f]
    area = float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))
    return f[::-1].copy() if area < 0 else f


def _ragged(a: Any) -> bool:
    """True for a list whose rows differ in length or are not sequences."""
    if isinstance(a, np.ndarray) or isinstance(a, str | bytes):
        return False
    try:
        rows = list(a)
    except TypeError:
        return False
    lens = set()
    for r in rows:
        if isinstance(r, str | bytes | dict) or not hasattr(r, "__len__"):
            return True
        lens.add(len(r))
    return len(lens) > 1



def _coords_of(vertices_coords: ArrayLike) -> tuple[NDArray[np.float64], int]:
    """(n, 3) vertex coordinates (2D patterns get z = 0) and the input's dimension."""
    if _ragged(vertices_coords):
        raise InvalidInput("vertices_coords rows must all have 2 or all have 3 coordinates")
    try:
        v = np.asarray(vertices_coords, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"vertices_coords must be rows of 2 or 3 numbers: {exc}") from None
    if v.ndim != 2 or v.shape[1] not in (2, 3):
        raise InvalidInput(f"vertices_coords must have shape (n, 2) or (n, 3), got {v.shape}")
    dim = int(v.shape[1])
    coords = as_float_array(v, (-1, dim), "vertices_coords")
    if dim == 2:
        coords = np.column_stack([coords, np.zeros(len(coords))])
    if len(coords) < 3:
        raise InvalidInput(f"a crease mesh needs at least 3 vertices, got {len(coords)}")
    return coords, dim


def _edges_of(edges_vertices: ArrayLike, n: int) -> NDArray[np.int64]:
    """(m, 2) vertex indices of the edges: integers in range, no loops, no duplicates."""
    if _ragged(edges_vertices):
        raise InvalidInput("edges_vertices rows must all be vertex pairs [u, v]")
    try:
        ev = np.asarray(edges_vertices)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"edges_vertices must be vertex pairs [u, v]: {exc}") from None
    if ev.dtype == object or ev.dtype.kind in "USb":
        raise InvalidInput(f"edges_vertices must hold integer vertex indices, got "
                           f"{ev.dtype} values")
    if ev.size == 0:
        raise InvalidInput("edges_vertices is empty; a crease mesh needs edges")
    if ev.dtype.kind == "f" and not np.all(np.abs(ev[np.isfinite(ev)]) <= 2.0 ** 53):
        raise InvalidInput("edges_vertices holds numbers far outside any vertex index")
    if ev.ndim != 2 or ev.shape[1] != 2:
        raise InvalidInput(f"edges_vertices must have shape (m, 2), got {ev.shape}")
    ev = check_indices(ev, n, "edges_vertices", "vertices")
    loops = np.nonzero(ev[:, 0] == ev[:, 1])[0]
    if loops.size:
        raise InvalidInput(f"edges_vertices rows {format_ids(loops.tolist())} join a vertex "
                           "to itself; remove them", ids=loops.tolist(), kind="edges")
    key = np.sort(ev, axis=1)
    _, first, counts = np.unique(key[:, 0] * n + key[:, 1], return_index=True,
                                 return_counts=True)
    if (counts > 1).any():
        dup = sorted(first[counts > 1].tolist())
        raise InvalidInput(f"edges {format_ids(dup)} are listed more than once in "
                           "edges_vertices; remove the duplicates", ids=dup, kind="edges")
    return np.asarray(ev, dtype=np.int64)


def _fold_angles_of(edges_fold_angle: ArrayLike | None, m: int) -> NDArray[np.float64]:
    """(m,) FOLD target fold angles (NaN where unknown; None entries are unknown)."""
    if edges_fold_angle is None:
        return np.full(m, np.nan)
    try:
        fa = np.asarray([np.nan if x is None else x for x in np.asarray(
            edges_fold_angle, dtype=object).ravel()], dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInput("edges_fold_angle must hold one number (or null) per "
                           "edge") from None
    if fa.shape != (m,):
        raise InvalidInput(f"edges_fold_angle must have one entry per edge ({m}), "
                           f"got {fa.shape[0]}")
    if np.isinf(fa).any():
        bad = np.nonzero(np.isinf(fa))[0].tolist()
        raise InvalidInput(f"edges_fold_angle is infinite on edges {format_ids(bad)}",
                           ids=bad, kind="edges")
    return fa

def _assignments(asg: Any, m: int) -> NDArray[np.str_]:
    if asg is None:
        return np.full(m, "U")
    if isinstance(asg, str):
        raise InvalidInput("edges_assignment must be a sequence of letters, one per edge, "
                           f"got the string {asg!r}")
    if isinstance(asg, dict) or not hasattr(asg, "__iter__"):
        raise InvalidInput(f"edges_assignment must be a list of letters, got {type(asg).__name__}")
    vals = [str(a).strip().upper() if a is not None else "U" for a in list(asg)]
    if len(vals) != m:
        raise InvalidInput(f"edges_assignment must have one letter per edge ({m}), "
                           f"got {len(vals)}")
    bad = [i for i, a in enumerate(vals) if a not in ASSIGNMENTS]
    if bad:
        shown = sorted({vals[i] for i in bad})
        raise InvalidInput(
            f"edges_assignment holds unknown letters {shown} on edges {format_ids(bad)}; "
            f"expected one of {', '.join(ASSIGNMENTS)}", ids=bad, kind="edges")
    return np.asarray(vals, dtype="<U1")


def _kinds(kinds: Any, asg: NDArray[np.str_]) -> NDArray[np.str_]:
    folds = np.isin(asg, FOLD_EDGES)
    if kinds is None:
        return np.where(folds, "FL", "").astype("<U3")
    if isinstance(kinds, str | bytes | dict) or not hasattr(kinds, "__iter__"):
        raise InvalidInput(f"edges_kind must be a list with 'FL', 'CFL' or '' per edge, got "
                           f"{type(kinds).__name__}")
    vals = ["" if k is None else str(k).strip().upper() for k in list(kinds)]
    if len(vals) != len(asg):
        raise InvalidInput(f"edges_kind must have one entry per edge ({len(asg)}), "
                           f"got {len(vals)}")
    bad = [i for i, k in enumerate(vals) if k not in KINDS]
    if bad:
        raise InvalidInput(f"edges_kind must be 'FL', 'CFL' or '' per edge, got "
                           f"{sorted({vals[i] for i in bad})} on edges {format_ids(bad)}",
                           ids=bad, kind="edges")
    out = np.asarray(vals, dtype="<U3")
    out[folds & (out == "")] = "FL"
    out[~folds] = ""
    return out


def _faces(faces: Any, n: int) -> list[NDArray[np.int64]]:
    arr = None
    if isinstance(faces, np.ndarray) and faces.ndim == 2:
        arr = faces
    elif not _ragged(faces):
        try:
            arr = np.asarray(faces)
        except (TypeError, ValueError):
            arr = None
        if arr is not None and (arr.ndim != 2 or arr.dtype == object):
            arr = None
    if arr is not None and arr.size and np.issubdtype(arr.dtype, np.integer):
        if arr.shape[1] < 3:
            raise InvalidInput(f"faces_vertices rows {format_ids(list(range(len(arr))))} need at "
                               "least 3 distinct vertices", ids=list(range(len(arr))),
                               kind="faces")
        bad_idx = np.nonzero(((arr < 0) | (arr >= n)).any(1))[0].tolist()
        if bad_idx:
            raise InvalidInput(
                f"faces_vertices rows {format_ids(bad_idx)} refer to vertices outside "
                f"0..{n - 1}; there are only {n} vertices", ids=bad_idx, kind="faces")
        srt = np.sort(arr, axis=1)
        bad_len = np.nonzero((srt[:, 1:] == srt[:, :-1]).any(1))[0].tolist()
        if bad_len:
            raise InvalidInput(
                f"faces_vertices rows {format_ids(bad_len)} need at least 3 distinct vertices",
                ids=bad_len, kind="faces")
        a64 = arr.astype(np.int64)
        return list(a64)
    return _faces_ragged(faces, n)


def _faces_ragged(faces: Any, n: int) -> list[NDArray[np.int64]]:
    try:
        rows = [list(f) for f in faces]
    except TypeError:
        raise InvalidInput("faces_vertices must be a sequence of vertex loops") from None
    out: list[NDArray[np.int64]] = []
    bad_len: list[int] = []
    bad_idx: list[int] = []
    for i, r in enumerate(rows):
        if any(x is None for x in r):
            r = [x for x in r if x is not None]
        try:
            arr = np.asarray(r)
        except (ValueError, TypeError):  # nested or ragged entries inside one loop
            arr = np.asarray([], dtype=object)
        if arr.ndim != 1 or (arr.size == 0 and len(r)):
            raise InvalidInput(f"faces_vertices row {i} must be a flat list of vertex indices, "
                               f"got {str(r)[:80]}", ids=[i], kind="faces")
        if arr.size and not np.issubdtype(arr.dtype, np.integer):
            if not np.issubdtype(arr.dtype, np.number) or not np.all(np.isfinite(arr)) \
                    or not np.all(arr == np.round(arr)) or np.any(np.abs(arr) > 2.0 ** 53):
                raise InvalidInput(f"faces_vertices row {i} must hold integer vertex indices, "
                                   f"got {r!r}", ids=[i], kind="faces")
        arr = arr.astype(np.int64)
        if len(arr) < 3 or len(np.unique(arr)) != len(arr):
            bad_len.append(i)
        if arr.size and ((arr < 0) | (arr >= n)).any():
            bad_idx.append(i)
        out.append(arr)
    if not out:
        raise InvalidInput("faces_vertices is empty; give at least one facet")
    if bad_idx:
        raise InvalidInput(
            f"faces_vertices rows {format_ids(bad_idx)} refer to vertices outside 0..{n - 1}; "
            f"there are only {n} vertices", ids=bad_idx, kind="faces")
    if bad_len:
        raise InvalidInput(
            f"faces_vertices rows {format_ids(bad_len)} need at least 3 distinct vertices",
            ids=bad_len, kind="faces")
    return out
