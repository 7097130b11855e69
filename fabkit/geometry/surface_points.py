"""Curve points as geometry-central surface points (vertex, edge or face points) for the
signed heat method, and the walk joining consecutive points across the mesh.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import check_indices
from fabkit.errors import GeometryError, InvalidInput
from fabkit.geometry.surface import Surface

__all__: list[str] = []

_BARY_EPS = 1e-9  # a barycentric coordinate below this puts a point on an edge / vertex


class _SurfacePoints:
    """How our curve points (face + barycentric) become geometry-central's surface points
    for the signed heat solver: its edge numbering, the vertex / edge / face kind of each
    point, and the walk that joins consecutive points across the mesh. A base of
    :class:`~fabkit.geometry.distance.DistanceSolver`, which sets the attributes below."""

    surface: Surface
    _V: NDArray[np.float64]
    _F: NDArray[np.int64]
    _gc: tuple[NDArray[np.int64], NDArray[np.int64]] | None
    _gc_ord: NDArray[np.int64]
    _vf: tuple[NDArray[np.int64], NDArray[np.int64]] | None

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

