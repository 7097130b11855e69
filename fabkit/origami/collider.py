"""Facet–facet collisions of a folded state (edges of one facet through the triangles of
another), the test that stops a simulated path at the first contact."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from fabkit.origami.triangulate import facet_triangles

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.origami.crease import CreaseMesh


def _seg_tri(p0: NDArray[np.float64], p1: NDArray[np.float64], a: NDArray[np.float64],
             b: NDArray[np.float64], c: NDArray[np.float64], eps: float) -> NDArray[np.bool_]:
    """Segments p0→p1 crossing the interiors of triangles abc (Möller–Trumbore, vectorised)."""
    e1, e2, dv = b - a, c - a, p1 - p0
    h = np.cross(dv, e2)
    det = np.einsum("ij,ij->i", e1, h)
    scale = np.linalg.norm(dv, axis=1) * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    ok = np.abs(det) > 1e-9 * np.maximum(scale, 1e-300)
    f = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p0 - a
    u = f * np.einsum("ij,ij->i", s, h)
    q = np.cross(s, e1)
    v = f * np.einsum("ij,ij->i", dv, q)
    w = f * np.einsum("ij,ij->i", e2, q)
    return ok & (u > eps) & (v > eps) & (u + v < 1 - eps) & (w > eps) & (w < 1 - eps)


class _Collider:
    """Facet-facet intersection test of a posed crease mesh (triangles of every facet)."""

    def __init__(self, mesh: CreaseMesh) -> None:
        tris, owner = facet_triangles(mesh)
        self.tris, self.owner = tris, owner
        self.mesh = mesh
        # facet pairs sharing an edge never collide before |ρ| = π (excluded)
        adj = mesh.face_adjacency
        nf = mesh.n_faces
        self._adjacent = set((adj[:, 0] * nf + adj[:, 1]).tolist()) | set(
            (adj[:, 1] * nf + adj[:, 0]).tolist())

    def first_collision(self, x: NDArray[np.float64]) -> tuple[int, int] | None:
        """The pair of facets (ids, smallest first) whose interiors cross, or None."""
        from scipy.spatial import cKDTree
        T = x[self.tris]                                  # (t, 3, 3)
        cen = T.mean(1)
        T = cen[:, None] + (1 - 1e-7) * (T - cen[:, None])   # facets sharing a vertex
        rad = np.linalg.norm(T - cen[:, None], axis=2).max(1)
        pairs = cKDTree(cen).query_pairs(2.0 * float(rad.max()), output_type="ndarray")
        if len(pairs) == 0:
            return None
        i, j = pairs[:, 0], pairs[:, 1]
        fi, fj = self.owner[i], self.owner[j]
        nf = self.mesh.n_faces
        keep = (fi != fj) & ~np.isin(fi * nf + fj, np.fromiter(self._adjacent, np.int64))
        keep &= np.linalg.norm(cen[i] - cen[j], axis=1) <= rad[i] + rad[j]
        i, j = i[keep], j[keep]
        if i.size == 0:
            return None
        hit = np.zeros(len(i), dtype=bool)
        for A, B in ((i, j), (j, i)):
            for k in range(3):
                hit |= _seg_tri(T[A, k], T[A, (k + 1) % 3], T[B, 0], T[B, 1], T[B, 2], 1e-9)
        if not hit.any():
            return None
        # the smallest facet pair among the crossings, not the first in the k-d tree's
        # pair order (which its build and the SciPy version decide)
        a = self.owner[i[hit]]
        b = self.owner[j[hit]]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        h = int(np.lexsort((hi, lo))[0])
        return (int(lo[h]), int(hi[h]))
