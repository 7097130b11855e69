"""Closest points between rulings, points and polylines, and the curve parameter the
tangent-developable steps interpolate over (paper 1 §3.1, steps 2–3)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from fabkit._util.arrays import dot as _dot

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.curves import SurfaceCurve


def _line_polyline(c: NDArray[np.float64], r: NDArray[np.float64], P: NDArray[np.float64],
                   side: float, vmax: NDArray[np.float64] | float,
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Closest points between ruling lines ``c_i + v·r_i`` and a polyline.

    Only points with ``sign(v) == side`` and ``|v| ≤ vmax`` count. Returns, per
    line, ``v`` of the closest point, the distance, and whether the closest point
    on the polyline was clamped to one of its two end points.
    """
    k = len(c)
    p0, d = P[:-1], np.diff(P, axis=0)
    m = len(d)
    vmax_a = np.broadcast_to(np.asarray(vmax, dtype=np.float64), (k,))
    best_v = np.zeros(k)
    best_d = np.full(k, np.inf)
    best_end = np.zeros(k, bool)
    chunk = max(1, 2_000_000 // max(m, 1))
    cc = _dot(d, d)
    for s0 in range(0, k, chunk):
        sl = slice(s0, s0 + chunk)
        w0 = c[sl, None, :] - p0[None, :, :]                        # (n, m, 3)
        b = r[sl] @ d.T                                               # (n, m)
        dd = np.einsum("nj,nmj->nm", r[sl], w0)
        e = np.einsum("mj,nmj->nm", d, w0)
        den = cc[None, :] - b * b
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(den > 1e-12 * cc[None, :], (e - dd * b) / den, 0.0)
        s = np.clip(s, 0.0, 1.0)
        v = s * b - dd
        gap = w0 + v[..., None] * r[sl, None, :] - s[..., None] * d[None, :, :]
        dist = np.linalg.norm(gap, axis=2)
        ok = (np.sign(v) == side) & (np.abs(v) <= vmax_a[sl, None])
        dist = np.where(ok, dist, np.inf)
        j = np.argmin(dist, axis=1)
        n = np.arange(len(j))
        best_d[sl] = dist[n, j]
        best_v[sl] = v[n, j]
        best_end[sl] = ((j == 0) & (s[n, j] <= 0.0)) | ((j == m - 1) & (s[n, j] >= 1.0))
    return best_v, best_d, best_end


class PolylineIndex:
    """A polyline's segments and the k-d trees of its vertices and segment midpoints,
    built once for repeated closest-point queries against it (:func:`_segment_of`; the
    joint trim queries the same seam curves at every evaluation)."""

    def __init__(self, P: NDArray[np.float64]) -> None:
        self.P = np.asarray(P, dtype=np.float64)
        self.p0, self.d = self.P[:-1], np.diff(self.P, axis=0)
        self.cc = np.maximum(_dot(self.d, self.d), 1e-300)
        self.half = 0.5 * float(np.sqrt(self.cc.max()))
        self._trees: tuple[Any, Any] | None = None

    def trees(self) -> tuple[Any, Any]:
        if self._trees is None:
            self._trees = (cKDTree(self.P), cKDTree(self.p0 + 0.5 * self.d))
        return self._trees


class PolylineSet:
    """Several polylines for closest-point queries in which each point asks its own one
    (:meth:`closest`): the joint trim asks, at every evaluation, where each trim point of
    every panel lies on its seam curve, hundreds of polylines on a large pattern.

    The polylines lie side by side along x, ``pitch`` apart, in one k-d tree of vertices
    and one of segment midpoints (shifted copies: they choose candidates only; distances
    are computed from the given coordinates). The nearest vertex of a point's own
    polyline at distance ρ bounds the answer, so the candidates are its own segments
    with midpoints within ρ + (its longest segment)/2, as in :func:`_segment_of`. A point
    whose nearest vertex in the tree is another polyline's (far from its own) is asked
    of its own polyline alone."""

    def __init__(self, polylines: list[NDArray[np.float64]]) -> None:
        Ps = [np.asarray(P, dtype=np.float64).reshape(-1, 3) for P in polylines]
        if not Ps or any(len(P) < 2 for P in Ps):
            raise ValueError("PolylineSet needs polylines of at least two points")
        self.polylines = Ps
        nv = np.array([len(P) for P in Ps], np.int64)
        self.vstart = np.concatenate([[0], np.cumsum(nv)]).astype(np.int64)
        self.sstart = np.concatenate([[0], np.cumsum(nv - 1)]).astype(np.int64)
        V = np.concatenate(Ps)
        seg = np.concatenate([np.arange(a, b - 1) for a, b in zip(self.vstart[:-1],
                                                                  self.vstart[1:])])
        self.p0, self.d = V[seg], V[seg + 1] - V[seg]
        self.cc = np.maximum(_dot(self.d, self.d), 1e-300)
        self.owner_v = np.repeat(np.arange(len(Ps)), nv)
        self.owner_s = np.repeat(np.arange(len(Ps)), nv - 1)
        self.half = np.zeros(len(Ps))
        np.maximum.at(self.half, self.owner_s, 0.5 * np.sqrt(self.cc))
        lo = V.min(axis=0)
        span = float(np.max(V.max(axis=0) - lo))
        self.pitch = 4.0 * span + 1.0
        self.lo = lo
        # rounding of the shifted coordinates, covered by the candidates' radius
        self.margin = 1e-12 * (self.pitch * len(Ps) + span + 1.0)
        self._tv = cKDTree(self._shifted(V, self.owner_v))
        self._tm = cKDTree(self._shifted(self.p0 + 0.5 * self.d, self.owner_s))
        self._own: dict[int, PolylineIndex] = {}

    def _shifted(self, X: NDArray[np.float64], which: NDArray[np.int64]) -> NDArray[np.float64]:
        Y = X - self.lo
        Y[:, 0] += self.pitch * which
        return Y

    def closest(self, X: NDArray[np.float64], which: NDArray[np.int64],
                ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """:func:`_point_polyline` of every point ``X[i]`` on polyline ``which[i]``."""
        X = np.asarray(X, dtype=np.float64).reshape(-1, 3)
        which = np.asarray(which, dtype=np.int64)
        n = len(X)
        j = np.zeros(n, np.int64)                    # global segment index
        sj = np.zeros(n)
        Xs = self._shifted(X, which)
        rho, iv = self._tv.query(Xs)
        own = self.owner_v[iv] == which
        pts = np.flatnonzero(own)
        if pts.size:
            near = self._tm.query_ball_point(
                Xs[pts], rho[pts] + self.half[which[pts]] * (1 + 1e-9) + self.margin,
                return_sorted=False)
            owner, cand = _flattened(near, pts)
            keep = self.owner_s[cand] == which[owner]
            at, seg, par = _first_closest(X, owner[keep], cand[keep], self.p0, self.d,
                                          self.cc)
            j[at], sj[at] = seg, par
        for i in np.flatnonzero(~own).tolist():     # far from its own polyline
            m = int(which[i])
            ix = self._own.setdefault(m, PolylineIndex(self.polylines[m]))
            jl, sl = _segment_of(X[i:i + 1], ix.P, ix)
            j[i], sj[i] = self.sstart[m] + jl[0], sl[0]
        q = self.p0[j] + sj[:, None] * self.d[j]
        t = self.d[j] / np.sqrt(self.cc[j])[:, None]
        return q, t, (sj > 0.0) & (sj < 1.0)


def _point_polyline(X: NDArray[np.float64], P: NDArray[np.float64],
                    index: PolylineIndex | None = None,
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Closest points on a polyline: ``q`` (n, 3), unit segment direction (n, 3), and
    whether ``q`` is inside its segment (not at a polyline vertex). ``index``: the
    polyline's :class:`PolylineIndex`, for repeated queries."""
    j, sj = _segment_of(X, P, index)
    d = np.diff(P, axis=0)
    q = P[:-1][j] + sj[:, None] * d[j]
    t = d[j] / np.sqrt(np.maximum(_dot(d[j], d[j]), 1e-300))[:, None]
    return q, t, (sj > 0.0) & (sj < 1.0)


def _segment_of(X: NDArray[np.float64], P: NDArray[np.float64],
                index: PolylineIndex | None = None,
                ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Where the closest points of ``X`` on the polyline ``P`` are: segment index ``j``
    (n,) and parameter ``s`` in [0, 1] on it (the point ``(1 − s) P[j] + s P[j+1]``).

    Long polylines (a refined mesh's curves have thousands of samples) are searched
    through a k-d tree: the nearest vertex at distance ρ bounds the answer, so only the
    segments whose midpoints lie within ρ + (longest segment)/2 are candidates; of
    equally near segments the first is taken, as a search over all of them would."""
    ix = index if index is not None else PolylineIndex(P)
    p0, d, cc = ix.p0, ix.d, ix.cc
    m = len(d)
    n = len(X)
    if n * m <= 20_000:
        w = X[:, None, :] - p0[None]
        s = np.clip(np.einsum("nmj,mj->nm", w, d) / cc[None], 0.0, 1.0)
        g = w - s[..., None] * d[None]
        j = np.argmin(np.einsum("nmj,nmj->nm", g, g), axis=1)
        return j.astype(np.int64), s[np.arange(n), j]
    vertices, midpoints = ix.trees()
    rho, _ = vertices.query(X)
    near = midpoints.query_ball_point(X, rho + ix.half * (1 + 1e-9) + 1e-12,
                                      return_sorted=False)
    owner, cand = _flattened(near, np.arange(n))
    _, j, s = _first_closest(X, owner, cand, p0, d, cc)
    return j, s


def _flattened(near: Any, rows: NDArray[np.int64]
               ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """A k-d tree ball query's candidate lists (one per point ``rows[i]``) as flat
    arrays: the point of each candidate and the candidate."""
    cnt = np.fromiter((len(c) for c in near), np.int64, len(rows))
    cand = np.fromiter((i for c in near for i in c), np.int64, int(cnt.sum()))
    return np.repeat(rows, cnt), cand


def _first_closest(X: NDArray[np.float64], owner: NDArray[np.int64], cand: NDArray[np.int64],
                   p0: NDArray[np.float64], d: NDArray[np.float64], cc: NDArray[np.float64]
                   ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Of the candidate segments ``cand`` (start ``p0``, direction ``d``, squared length
    ``cc``) of the points ``X[owner]``: for each point, the closest one, of equally
    close ones the first. Returns the points (ascending), their segments and the
    parameters ``s`` in [0, 1] on them."""
    w = X[owner] - p0[cand]
    s = np.clip(_dot(w, d[cand]) / cc[cand], 0.0, 1.0)
    g = w - s[:, None] * d[cand]
    dist = _dot(g, g)
    order = np.lexsort((cand, dist, owner))  # by point, then distance, then segment
    first = order[np.r_[0, np.flatnonzero(np.diff(owner[order])) + 1]]
    return owner[first], cand[first], s[first]


def _side_of(p: NDArray[np.float64], B: NDArray[np.float64], P: NDArray[np.float64],
             ) -> tuple[float, float]:
    """Which side (+1 = +B, −1) a neighbour polyline is on, and its median distance.

    Measured from the neighbour's points to their closest points on the curve ``p``,
    over those whose closest point is not an end of the curve (beyond its ends a
    neighbour of another length swings to either side); all points if fewer than three
    are inside."""
    sign, h, _ = _alongside(p, B, P)
    return sign, h


def _alongside(p: NDArray[np.float64], B: NDArray[np.float64], P: NDArray[np.float64],
               ) -> tuple[float, float, bool]:
    """:func:`_side_of`, and whether the polyline runs alongside the curve (at least
    three of its points have their closest point inside the curve, not at an end)."""
    q, _, inside = _point_polyline(P, p)
    _, j = cKDTree(p).query(q)  # B at the curve's sample nearest the foot
    off = _dot(P - q, B[j])
    along = int(inside.sum()) >= 3
    use = inside if along else np.ones(len(P), bool)
    return ((1.0 if float(np.median(off[use])) >= 0 else -1.0),
            float(np.median(np.abs(off[use]))), along)


def _fill(s: NDArray[np.float64], values: NDArray[np.float64],
          ok: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Replace values where ``ok`` is False by linear interpolation over ``s`` (held
    constant beyond the first/last good sample)."""
    if ok.all():
        return values
    return np.interp(s, s[ok], values[ok])


def _param(curve: SurfaceCurve) -> NDArray[np.float64]:
    s = np.asarray(curve.arc_length, dtype=np.float64)
    if np.any(np.diff(s) <= 0):
        s = s + 1e-9 * (s[-1] + 1.0) * np.arange(len(s)) / max(len(s) - 1, 1)
    return s
