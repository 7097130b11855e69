"""Closest points on a triangle mesh for many query points at once.

:class:`FaceLocator` keeps a k-d tree (:class:`scipy.spatial.cKDTree`) of the face
centroids and, per face, the radius of the ball around its centroid that holds the
triangle. A query is exact, not a nearest-centroid guess:

1. the ``k`` faces with the nearest centroids give an upper bound ``ub`` on the
   distance (the exact distance to the best of them);
2. a face outside the ``k`` nearest centroids is at least ``d_k - r_max`` away
   (``d_k`` the distance to the k-th centroid, ``r_max`` the largest face radius);
   points with ``ub <= d_k - r_max`` are done, the others are asked again with twice
   the ``k``;
3. distances are exact closest points on the triangles
   (Ericson's Voronoi-region test compiled with numba when it is installed, else
   :func:`trimesh.triangles.closest_point`, vectorised over all pairs); of equal
   distances the lowest face id wins.

Queries of many points (``GRID_MIN_POINTS``) go, when numba is installed, to one
compiled call instead (:func:`fabkit.geometry._kernels._grid_kernel`): a uniform grid of
cells lists the faces whose bounding boxes meet each cell; from a point's cell the
cells are visited ring by ring, skipping those farther than the best face so far,
until no cell left can hold a closer face. It evaluates the same closest points with
the same arithmetic and tie rule, so it returns the same arrays; points not settled
within ``GRID_RINGS`` rings (far from the surface) go on to the k-d tree search.

Points still open at ``k = MAX_CANDIDATES`` (far from the surface, or a mesh of very
uneven triangles) take every face whose centroid lies within ``ub + r_max`` (one ball
query; evaluated in groups of bounded size). Without numba, those go to the fallback
(trimesh's R-tree query) instead.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from fabkit.geometry._kernels import numba_closest_kernel, numba_grid_kernel

__all__ = ["FaceLocator"]

#: Nearest centroids whose exact distance sets the first upper bound.
K_FIRST = 8
#: Largest k of the nearest-centroid rounds; points still open then (far from the
#: surface) take every face whose centroid is within their bound + r_max.
MAX_CANDIDATES = 64
#: Point-face pairs evaluated at once in that last step (bounds the memory).
MAX_PAIRS = 2_000_000
#: Query points per chunk (bounds the candidate arrays).
CHUNK = 4096
#: Queries of at least this many points use the compiled grid search (when numba is
#: installed): its grid is built on first use, which few points do not repay.
GRID_MIN_POINTS = 2048
#: Largest number of grid cells, and of cell entries, per face.
GRID_CELLS = 8
#: Rings of cells the grid search visits around a point's cell before it hands the
#: point (far from the surface) to the k-d tree search.
GRID_RINGS = 2


class FaceLocator:
    """Exact closest points on the faces of a mesh (see the module docstring).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    fallback : callable, optional
        ``fallback(points) -> (closest (q, 3), distance (q,), face (q,))`` for the points
        with too many candidates (the surface passes trimesh's R-tree query).
    """

    def __init__(self, vertices: NDArray[np.float64], faces: NDArray[np.int64],
                 fallback: Any = None) -> None:
        from scipy.spatial import cKDTree

        self._tri = np.ascontiguousarray(vertices[faces])  # (m, 3, 3)
        self._centroid = self._tri.mean(axis=1)
        self._radius = np.sqrt(((self._tri - self._centroid[:, None]) ** 2).sum(axis=2)).max(1)
        self._rmax = float(self._radius.max())
        self._tree = cKDTree(self._centroid)
        self._fallback = fallback

    def query(self, points: NDArray[np.float64]
              ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
        """Closest points, distances and faces of ``points``.

        Parameters
        ----------
        points : (q, 3) float

        Returns
        -------
        closest : (q, 3) float64
        distance : (q,) float64
        face : (q,) int64
        """
        q = len(points)
        closest = np.empty((q, 3))
        dist = np.empty(q)
        face = np.empty(q, np.int64)
        kernel = numba_grid_kernel()
        if kernel is not None and q >= GRID_MIN_POINTS and bool(np.isfinite(points).all()):
            g = self._grid()
            pts = np.ascontiguousarray(points, dtype=np.float64)
            kernel(self._tri, g[0], g[1], g[2], g[3], g[4], g[5], GRID_RINGS, pts, closest,
                   dist, face)
            far = np.flatnonzero(face < 0)  # not settled near their cell: the k-d tree
            for lo in range(0, len(far), CHUNK):
                i = far[lo:lo + CHUNK]
                closest[i], dist[i], face[i] = self._query(pts[i])
            return closest, dist, face
        for lo in range(0, q, CHUNK):
            sl = slice(lo, min(lo + CHUNK, q))
            closest[sl], dist[sl], face[sl] = self._query(points[sl])
        return closest, dist, face

    def _grid(self) -> tuple[Any, ...]:
        """The uniform grid of the compiled search (built on first use): ``(lo (3,), h,
        dims (3,), cstart (cells + 1,), cface, slack)``; cell ``c`` lists the faces whose
        bounding boxes meet it, in ``cface[cstart[c]:cstart[c + 1]]``.

        The cell side starts at twice the median bounding-box extent of the faces (a
        face meets at most 8 cells) and grows while the grid would hold more than
        ``GRID_CELLS`` cells or entries per face."""
        got: tuple[Any, ...] | None = getattr(self, "_grid_cache", None)
        if got is not None:
            return got
        bmin, bmax = self._tri.min(axis=1), self._tri.max(axis=1)
        lo = bmin.min(axis=0)
        ext = np.maximum(bmax.max(axis=0) - lo, 0.0)
        m = len(self._tri)
        h = max(2.0 * float(np.median((bmax - bmin).max(axis=1))),
                1e-9 * float(ext.max()), 1e-300)
        while True:
            dims = np.maximum(np.floor(ext / h).astype(np.int64) + 1, 1)
            c0 = np.clip(np.floor((bmin - lo) / h).astype(np.int64), 0, dims - 1)
            c1 = np.clip(np.floor((bmax - lo) / h).astype(np.int64), 0, dims - 1)
            span = c1 - c0 + 1
            count = span.prod(axis=1)
            if (float(dims.prod()) <= GRID_CELLS * m + 64
                    and float(count.sum()) <= GRID_CELLS * m + 64):
                break
            h *= 1.5
        total = int(count.sum())
        owner = np.repeat(np.arange(m, dtype=np.int64), count)
        local = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(count) - count, count)
        sx, sy = span[owner, 0], span[owner, 1]
        ix = c0[owner, 0] + local % sx
        iy = c0[owner, 1] + (local // sx) % sy
        iz = c0[owner, 2] + local // (sx * sy)
        cell = (iz * dims[1] + iy) * dims[0] + ix
        order = np.argsort(cell, kind="stable")
        cstart = np.zeros(int(dims.prod()) + 1, np.int64)
        np.cumsum(np.bincount(cell, minlength=int(dims.prod())), out=cstart[1:])
        scale = float(np.abs(lo).max() + ext.max())
        got = (np.ascontiguousarray(lo, dtype=np.float64), float(h), dims, cstart,
               np.ascontiguousarray(owner[order]), 1e-12 * scale + 1e-9 * h)
        self._grid_cache = got
        return got

    def _exact(self, fid: NDArray[np.int64], pts: NDArray[np.float64]
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        kernel = numba_closest_kernel()
        if kernel is None:  # numba is optional: trimesh's vectorised version
            from trimesh.triangles import closest_point

            cp = closest_point(self._tri[fid], pts)
            return cp, np.sqrt(((cp - pts) ** 2).sum(axis=1))
        cp = np.empty((len(fid), 3))
        d = np.empty(len(fid))
        kernel(self._tri, np.ascontiguousarray(fid), np.ascontiguousarray(pts), cp, d)
        return cp, d

    def _query(self, p: NDArray[np.float64]
               ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
        q = len(p)
        m = len(self._centroid)
        closest = np.empty((q, 3))
        dist = np.empty(q)
        face = np.empty(q, np.int64)
        todo = np.arange(q)
        k = min(K_FIRST, m)
        slack = 1e-9 * self._rmax  # rounding of the bound
        while todo.size:
            pk = p[todo]
            dc, near = self._tree.query(pk, k=k)
            near = np.asarray(near, dtype=np.int64).reshape(len(todo), k)
            dc = np.asarray(dc).reshape(len(todo), k)
            cp, d = self._exact(near.ravel(), np.repeat(pk, k, axis=0))
            d = d.reshape(-1, k)
            cp = cp.reshape(-1, k, 3)
            # of equal distances the lowest face id: sort by (distance, face) per row
            j = np.lexsort((near, d), axis=1)[:, 0] if k > 1 else np.zeros(len(todo), np.int64)
            r = np.arange(len(todo))
            ub = d[r, j]
            # a face outside the k nearest centroids is at least d_k - r_max away
            done = (k == m) | (ub + slack <= dc[:, -1] - self._rmax)
            i = todo[done]
            closest[i], dist[i], face[i] = cp[r[done], j[done]], ub[done], near[r[done], j[done]]
            todo, ub = todo[~done], ub[~done]
            if todo.size and 2 * k > MAX_CANDIDATES and k < m:
                if self._fallback is not None and numba_closest_kernel() is None:
                    c2, d2, f2 = self._fallback(p[todo])
                    closest[todo], dist[todo] = c2, d2
                    face[todo] = np.asarray(f2, dtype=np.int64)
                else:
                    self._ball(p, todo, ub + slack + self._rmax, closest, dist, face)
                break
            k = min(2 * k, m)
        return closest, dist, face

    def _ball(self, p: NDArray[np.float64], todo: NDArray[np.int64],
              radius: NDArray[np.float64], closest: NDArray[np.float64],
              dist: NDArray[np.float64], face: NDArray[np.int64]) -> None:
        """Points far from the surface: every face with its centroid within ``radius``
        (upper bound + r_max) of the point, in groups of at most ``MAX_PAIRS`` pairs."""
        balls = self._tree.query_ball_point(p[todo], radius, return_sorted=False)
        sizes = np.fromiter((len(b) for b in balls), np.int64, len(todo))
        ends = np.cumsum(sizes)
        lo = 0
        while lo < len(todo):
            before = int(ends[lo - 1]) if lo else 0
            hi = max(lo + 1, int(np.searchsorted(ends, before + MAX_PAIRS, side="right")))
            cand = np.concatenate([np.asarray(b, dtype=np.int64) for b in balls[lo:hi]])
            owner = np.repeat(todo[lo:hi], sizes[lo:hi])
            cp, d = self._exact(cand, p[owner])
            order = np.lexsort((cand, d, owner))
            first = np.ones(order.size, bool)
            first[1:] = owner[order[1:]] != owner[order[:-1]]
            b = order[first]
            closest[owner[b]], dist[owner[b]], face[owner[b]] = cp[b], d[b], cand[b]
            lo = hi
