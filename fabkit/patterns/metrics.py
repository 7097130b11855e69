"""Metrics of geodesic patterns: widths between neighbouring curves, coverage, gaps.

Widths are geodesic distances between neighbouring curves, estimated by
:func:`curve_distance`: the closest point on the neighbour polyline, with the chord turned
into arc length by the turning angle of the surface normals (exact on spheres and
cylinders). For strips a few edges wide this is far more accurate than a mesh distance
field, whose error is of the order of an edge length.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from fabkit._util.arrays import check_positive
from fabkit._util.arrays import unit as _unit
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.surface import Surface

__all__ = ["breakpoint_paths", "curve_distance", "distance_to_curves", "end_on_boundary",
           "pattern_metrics"]


def end_on_boundary(surface: Surface, curve: SurfaceCurve) -> tuple[bool, bool]:
    """Whether the first / last sample lies on a boundary edge or vertex."""
    out = []
    for i in (0, len(curve) - 1):
        f = int(curve.faces[i])
        w = curve.barycentric[i]
        on = False
        for k in range(3):  # edge k joins corners k, k+1; on it the opposite weight is 0
            if surface.face_adjacency[f, k] < 0 and w[(k + 2) % 3] < 1e-7:
                on = True
        if not on:
            vs = surface.faces[f][w > 1 - 1e-7]
            on = bool(vs.size and surface.is_boundary_vertex[vs].any())
        out.append(on)
    return out[0], out[1]


def curve_distance(points: ArrayLike, normals: ArrayLike, curve: SurfaceCurve,
                   max_distance: float | None = None
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Geodesic distance estimate from points to a curve, and the foot parameter.

    The foot is the closest point of the polyline (point-to-segment). The chord c to it
    becomes an arc length by the circular-arc rule d = c·(α/2)/sin(α/2), α the angle
    between the surface normals at the two ends, measured in the plane spanned by the
    chord and the mean normal. That is exact on spheres and cylinders and has a relative
    error of O((c·Δκ)²) elsewhere, far below the O(h) error of a mesh distance field for
    strips a few edges wide.

    Parameters
    ----------
    points : (k, 3) float
    normals : (k, 3) float
        Unit surface normals at ``points``.
    curve : SurfaceCurve
    max_distance : float, optional
        Only distances up to this are wanted: points whose nearest sample is farther
        than ``max_distance`` + half the longest segment (so the polyline, and the
        estimate, which is never below the chord to it, is farther than
        ``max_distance``) get ``inf`` and foot 0 without further work; the others get
        exactly the values computed without it.

    Returns
    -------
    distance : (k,) float64
    foot : (k,) float64
        Fractional sample index of the foot on ``curve`` (0 … len − 1).
    """
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    N = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    Q = curve.points
    if len(Q) < 2:
        d = np.linalg.norm(P - Q[0], axis=1)
        return d, np.zeros(len(P))
    if max_distance is not None:
        seg = np.diff(Q, axis=0)
        reach = float(max_distance) + 0.5 * float(np.sqrt(np.einsum("ij,ij->i", seg,
                                                                       seg).max()))
        # the nearest sample is the same with the bound wherever it lies within it
        near, k = cKDTree(Q).query(P, distance_upper_bound=reach * (1.0 + 1e-12))
        sel = np.nonzero(np.isfinite(near))[0]
        dist = np.full(len(P), np.inf)
        foot = np.zeros(len(P))
        if sel.size:
            dist[sel], foot[sel] = _estimate(P[sel], N[sel], curve, k[sel])
        return dist, foot
    _, k = cKDTree(Q).query(P)
    return _estimate(P, N, curve, k)


def _estimate(P: NDArray[np.float64], N: NDArray[np.float64], curve: SurfaceCurve,
              k: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`curve_distance` of points ``P`` (normals ``N``) whose nearest sample is
    ``k``: the foot on the segments either side of it, and the circular-arc rule."""
    Q = curve.points
    best = np.full(len(P), np.inf)
    foot = np.zeros(len(P))
    for off in (-1, 0):
        i0 = np.clip(k + off, 0, len(Q) - 2)
        a, b = Q[i0], Q[i0 + 1]
        ab = b - a
        t = np.clip(np.einsum("ij,ij->i", P - a, ab) / np.maximum(
            np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
        x = a + t[:, None] * ab
        dd = np.linalg.norm(P - x, axis=1)
        better = dd < best
        best[better] = dd[better]
        foot[better] = (i0 + t)[better]
    j = np.clip(np.floor(foot).astype(np.int64), 0, len(Q) - 2)
    t = foot - j
    Nq = _unit((1 - t)[:, None] * curve.normals[j] + t[:, None] * curve.normals[j + 1])
    xq = (1 - t)[:, None] * Q[j] + t[:, None] * Q[j + 1]
    chord = xq - P
    nm = _unit(N + Nq)
    axis = _unit(np.cross(chord, nm))  # normal of the plane of chord and mean normal
    n1 = _unit(N - np.einsum("ij,ij->i", N, axis)[:, None] * axis)
    n2 = _unit(Nq - np.einsum("ij,ij->i", Nq, axis)[:, None] * axis)
    alpha = np.arccos(np.clip(np.einsum("ij,ij->i", n1, n2), -1.0, 1.0))
    half = 0.5 * alpha
    factor = np.where(half > 1e-8, half / np.maximum(np.sin(half), 1e-300), 1.0)
    return best * factor, foot


def _groups(n: int, groups: list[list[int]] | None) -> list[list[int]]:
    return [[i] for i in range(n)] if groups is None else [list(g) for g in groups]


def _widths_between(curves: list[SurfaceCurve], groups: list[list[int]]
                    ) -> tuple[list[NDArray[np.float64]], list[NDArray[np.int64]]]:
    """(k_i, 2) distance of each sample of curve i to the nearest curve of the group
    before and after its own, and (k_i, 2) which curve that is (-1: none). NaN where the
    foot on the neighbour is one of its (open) end points: the strip has left it."""
    group_of = {i: k for k, g in enumerate(groups) for i in g}
    out, who = [], []
    for i, c in enumerate(curves):
        w = np.full((len(c), 2), np.nan)
        owner = np.full((len(c), 2), -1, dtype=np.int64)
        k = group_of[i]
        for col, kk in ((0, k - 1), (1, k + 1)):
            if not 0 <= kk < len(groups):
                continue
            for j in groups[kk]:
                d, foot = curve_distance(c.points, c.normals, curves[j])
                if not curves[j].meta.get("closed", False):
                    end = (foot <= 1e-9) | (foot >= len(curves[j]) - 1 - 1e-9)
                    d[end] = np.nan
                better = np.isfinite(d) & ~(w[:, col] <= d)
                w[better, col] = d[better]
                owner[better, col] = j
        out.append(w)
        who.append(owner)
    return out, who


def pattern_metrics(surface: Surface, curves: list[SurfaceCurve], width: float,
                    tolerance: float | None = None, panel_width: float | None = None,
                    groups: list[list[int]] | None = None
                    ) -> tuple[dict[str, Any], list[NDArray[np.float64]]]:
    """Measure a pattern: per-strip widths, deviation, coverage and gaps.

    Widths are geodesic distances between neighbouring curves estimated by
    :func:`curve_distance` (closest point on the neighbour polyline, chord turned into
    arc length by the normals' turning angle).

    Parameters
    ----------
    surface : Surface
    curves : list of SurfaceCurve
        Ordered across the surface.
    width : float
        The nominal width (asked width or spacing), model units.
    tolerance : float, optional
        Relative band for ``fraction_within`` (default 0.07).
    panel_width : float, optional
        Width of the panel centred on each curve for coverage (default ``width``).
    groups : list of list of int, optional
        Curves in successive rows across the surface (several where a level set split);
        neighbours are the curves of the rows before and after. Default: one curve per
        row, in order.

    Returns
    -------
    metrics : dict
        ``strips``: list of ``{"curves": [i, i+1], "width_min", "width_mean",
        "width_max", "deviation_max", "deviation_mean", "fraction_within"}``;
        ``width_deviation_max`` and ``fraction_within`` over all samples (distance to
        the nearest neighbour); ``coverage`` (share of the surface area within
        ``panel_width/2`` of a curve); ``gap_area``, ``n_gaps`` and ``gaps`` (uncovered
        connected regions: area, centroid, face count, largest first);
        ``n_breakpoints``; ``curve_lengths``.
    neighbour_widths : list of (k_i, 2) arrays
    """
    w0 = check_positive(width, "width", surface.units)
    tau = 0.07 if tolerance is None else float(tolerance)
    pw = w0 if panel_width is None else check_positive(panel_width, "panel_width")
    rows = _groups(len(curves), groups)
    nw, who = _widths_between(curves, rows)
    strips: list[dict[str, Any]] = []
    all_dev = []
    pairs = [(i, j) for k in range(len(rows) - 1) for i in rows[k] for j in rows[k + 1]]
    for i, j in pairs:
        vals = np.concatenate([nw[i][who[i][:, 1] == j, 1], nw[j][who[j][:, 0] == i, 0]])
        vals = vals[np.isfinite(vals)]
        if vals.size == 0 and (len(rows[0]) > 1 or any(len(r) > 1 for r in rows)):
            continue  # components of split rows that do not face each other
        if vals.size == 0:
            strips.append({"curves": [i, j], "width_min": None, "width_mean": None,
                           "width_max": None, "deviation_max": None, "deviation_mean": None,
                           "fraction_within": None})
            continue
        dev = np.abs(vals - w0) / w0
        strips.append({"curves": [i, j], "width_min": float(vals.min()),
                       "width_mean": float(vals.mean()), "width_max": float(vals.max()),
                       "deviation_max": float(dev.max()), "deviation_mean": float(dev.mean()),
                       "fraction_within": float(np.mean(dev <= tau))})
    for i in range(len(curves)):
        row = nw[i]
        ok = ~np.all(np.isnan(row), axis=1)
        if ok.any():
            all_dev.append(np.abs(np.nanmin(row[ok], axis=1) - w0) / w0)
    dev_all = np.concatenate(all_dev) if all_dev else np.zeros(0)
    cov, gaps = _coverage(surface, curves, pw)
    metrics = {
        "width": w0, "panel_width": pw, "tolerance": tau, "n_curves": len(curves),
        "n_breakpoints": int(sum(len(c.breakpoints) for c in curves)),
        "strips": strips,
        "width_deviation_max": float(dev_all.max()) if dev_all.size else None,
        "fraction_within": float(np.mean(dev_all <= tau)) if dev_all.size else None,
        "coverage": cov,
        "gap_area": float(sum(g["area"] for g in gaps)),
        "n_gaps": len(gaps),
        "gaps": gaps[:20],
        "curve_lengths": [float(c.length) for c in curves],
    }
    return metrics, nw


def distance_to_curves(surface: Surface, points: NDArray[np.float64],
                       normals: NDArray[np.float64], curves: list[SurfaceCurve],
                       width: float, free_ends: bool = True, reach: float | None = None
                       ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Distance of each point to the nearest curve in half panel widths (``width``, or
    a filler's narrower ``meta["panel_width"]``; with ``free_ends`` a curve's free ends
    do not reach past them), and the index of that curve (−1 where none reaches).
    With ``reach`` (half widths) points farther from a curve get ``inf`` for it
    without the exact measure (:func:`curve_distance`'s ``max_distance``)."""
    d = np.full(len(points), np.inf)
    near = np.full(len(points), -1, dtype=np.int64)
    for k, c in enumerate(curves):
        half = 0.5 * float(c.meta.get("panel_width") or width)
        di, foot = curve_distance(points, normals, c,
                                  max_distance=None if reach is None else reach * half)
        if free_ends:
            # beyond a free end the panel stops: a foot at the end counts only if the
            # end is on the boundary
            a, b = c.meta.get("ends_on_boundary") or end_on_boundary(surface, c)
            end = ((foot <= 1e-9) & (not a)) | ((foot >= len(c) - 1 - 1e-9) & (not b))
            di[end] = np.inf
        di = di / half
        closer = di < d
        d[closer] = di[closer]
        near[closer] = k
    return d, near


def _coverage(surface: Surface, curves: list[SurfaceCurve], panel_width: float
              ) -> tuple[float, list[dict[str, Any]]]:
    """Share of the area within panel_width/2 of a curve, and the uncovered regions."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if not curves:
        return 0.0, []
    # only vertices within the half width count (the rest stay uncovered by it)
    d, _ = distance_to_curves(surface, surface.vertices, surface.vertex_normals, curves,
                              panel_width, reach=1.0)
    covered_v = d <= 1.0
    fa = surface.face_areas
    covered_f = covered_v[surface.faces].sum(1) / 3.0
    cov = float((covered_f * fa).sum() / fa.sum())
    unc = np.nonzero(~covered_v[surface.faces].any(axis=1))[0]
    gaps: list[dict[str, Any]] = []
    if unc.size:
        adj = surface.face_adjacency[unc]
        mask = np.zeros(surface.n_faces, bool)
        mask[unc] = True
        pos = np.full(surface.n_faces, -1)
        pos[unc] = np.arange(len(unc))
        rows, cols = [], []
        for k in range(3):
            nb = adj[:, k]
            ok = (nb >= 0) & mask[np.maximum(nb, 0)]
            rows.append(np.nonzero(ok)[0])
            cols.append(pos[nb[ok]])
        r, c_ = np.concatenate(rows), np.concatenate(cols)
        g = coo_matrix((np.ones(len(r)), (r, c_)), shape=(len(unc), len(unc)))
        ncomp, lab = connected_components(g, directed=False)
        area = np.bincount(lab, weights=fa[unc], minlength=ncomp)
        cen = surface.vertices[surface.faces[unc]].mean(1)
        cx = np.stack([np.bincount(lab, weights=cen[:, k] * fa[unc], minlength=ncomp)
                       for k in range(3)], 1) / area[:, None]
        for j in np.argsort(-area, kind="stable"):
            gaps.append({"area": float(area[j]), "centroid": cx[j].tolist(),
                         "faces": int(np.sum(lab == j))})
    return cov, gaps


def breakpoint_paths(curves: list[SurfaceCurve], width: float,
                     groups: list[list[int]] | None = None) -> list[NDArray[np.float64]]:
    """Chain each breakpoint to the nearest unclaimed breakpoint of the row before
    (within 2·width); chains of two or more points are the breakpoint paths."""
    paths: list[list[NDArray[np.float64]]] = []
    open_: dict[int, int] = {}  # breakpoint index on the previous row -> path id
    prev_pts = np.zeros((0, 3))
    for row in _groups(len(curves), groups):
        chunks = [curves[i].points[curves[i].breakpoints] for i in row
                  if len(curves[i].breakpoints)]
        pts = np.vstack(chunks) if chunks else np.zeros((0, 3))
        new_open: dict[int, int] = {}
        claimed: set[int] = set()
        for b, p in enumerate(pts):
            pid = -1
            if len(prev_pts):
                dist = np.linalg.norm(prev_pts - p, axis=1)
                for j in np.argsort(dist, kind="stable"):
                    if dist[j] > 2.0 * width:
                        break
                    if int(j) not in claimed and int(j) in open_:
                        pid = open_[int(j)]
                        claimed.add(int(j))
                        break
            if pid < 0:
                paths.append([])
                pid = len(paths) - 1
            paths[pid].append(p)
            new_open[b] = pid
        open_ = new_open
        prev_pts = pts
    return [np.array(p) for p in paths if len(p) >= 2]
