"""Panels that end at the surface boundary, pieces that cannot be panels, panel coverage.

* :func:`clip_to_boundary` trims every ruling of a strip where it leaves the design
  surface: each half-ruling (centre → left end, centre → right end) is followed on the
  surface by a geodesic with the same start point and direction (a binormal ruling is
  tangent to the surface there and the geodesic has no sideways curvature, so the two
  part by O(κ·d²) along the normal only). Where that geodesic meets the boundary before
  the half-width, the ruling is shortened to the length it ran. Strip ends then follow
  the boundary curve instead of being square, and nothing hangs over it.
* :func:`screen` sorts out pieces that cannot become panels (fewer than three distinct
  rulings, shorter than a minimum, degenerate): a short piece of a broken curve is
  merged into the neighbouring piece of the same curve; others are left out. Each one
  is returned with its reason and the area it leaves bare.
* :func:`panel_coverage` measures how much of the surface the panels really cover.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fabkit._util.arrays import dot as _dot
from fabkit.geometry.surface import Location, Surface
from fabkit.strips.binormal import binormal
from fabkit.strips.checks import _diagnose
from fabkit.strips.strip import ACROSS, Strip

__all__ = ["clip_to_boundary", "extend_ends", "merge_close_rulings", "panel_coverage", "screen",
           "strip_area", "trim_at_regression"]

#: A ruling whose segment holds the panel's edge of regression keeps this share of its
#: length from the centre towards it (:func:`trim_at_regression`).
REGRESSION_KEEP = 0.9


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def strip_area(strip: Strip) -> float:
    """Area of the ruled panel (sum of its quads' two triangles), length²."""
    L, R = strip.left, strip.right
    if len(L) < 2:
        return 0.0
    a = 0.5 * np.linalg.norm(np.cross(R[:-1] - L[:-1], L[1:] - L[:-1]), axis=1)
    b = 0.5 * np.linalg.norm(np.cross(R[1:] - L[1:], R[:-1] - R[1:]), axis=1)
    return float((a + b).sum())


def trim_at_regression(strip: Strip, surface: Surface | None = None) -> Strip:
    """Shorten the rulings whose segment holds the panel's edge of regression.

    Along ruling ``i`` (``v`` from its left end) ``x_u × x_v = a + v·b``: the panel folds
    over where its component along the centre's normal ``a + v_c·b`` changes sign, at
    ``v* = −(a·n_c)/(b·n_c)`` (:meth:`Strip.singular_rulings`); there |K| is unbounded
    (a joint trim carried the end rulings of a tangent-developable panel of the half
    tunnel past the apex their neighbours converge to: |K| 6.4·10²² /mm², ρ 4·10⁻¹² mm).
    The end on that side is moved to ``REGRESSION_KEEP`` of the way from the centre to
    ``v*``. ``a`` and ``b`` do not depend on the ends (the directrix is the centre
    curve), so the shortened panel is regular. ``meta["regression_trimmed"]`` counts
    the rulings; their diagnostics are recomputed (deviation too, with ``surface``).
    The strip itself when no ruling folds."""
    bad = strip.singular_rulings()
    if not bad.any():
        return strip
    _, a, b = strip._ruled_terms()
    vc = strip.center_offsets
    nc = a + vc[:, None] * b
    an, bn = np.einsum("ij,ij->i", a, nc), np.einsum("ij,ij->i", b, nc)
    w = np.asarray(strip.widths)
    r = strip.rulings
    left, right = np.array(strip.left, dtype=np.float64), np.array(strip.right, dtype=np.float64)
    L0 = np.asarray(strip.left, dtype=np.float64)
    for i in np.nonzero(bad)[0]:
        vs = float(np.clip(-an[i] / bn[i], 0.0, w[i])) if bn[i] != 0.0 else float(vc[i])
        v_new = vc[i] + REGRESSION_KEEP * (vs - vc[i])
        if vs <= vc[i]:
            left[i] = L0[i] + v_new * r[i]
        else:
            right[i] = L0[i] + v_new * r[i]
    out = replace(strip, left=left, right=right,
                  meta={**strip.meta, "regression_trimmed": int(bad.sum())})
    return _diagnose(out, surface)


def clip_to_boundary(strip: Strip, surface: Surface) -> tuple[Strip | None, dict[str, Any]]:
    """Trim the rulings of ``strip`` at the boundary of ``surface``.

    Returns
    -------
    strip : Strip or None
        The clipped strip (``meta["clipped_rulings"]``, its diagnostics recomputed), the
        strip itself when nothing reached past the boundary, or None when fewer than two
        rulings keep a length.
    info : dict
        ``clipped_rulings``, ``removed_rulings`` and ``trimmed_area`` (length²).
    """
    c = np.asarray(strip.center)
    k = len(c)
    loc = surface.locate(c)
    n = np.asarray(surface.normal_at(loc.faces, loc.barycentric))
    half = [np.asarray(strip.left) - c, np.asarray(strip.right) - c]
    lens = [np.linalg.norm(h, axis=1) for h in half]
    dirs = [_unit(h - np.einsum("ij,ij->i", h, n)[:, None] * n) for h in half]
    go = [(ln > 0) & (np.linalg.norm(d, axis=1) > 0) for ln, d in zip(lens, dirs)]
    frac = [np.ones(k), np.ones(k)]
    idx = [np.nonzero(g)[0] for g in go]
    sel = np.concatenate(idx)
    if sel.size:
        st = Location(loc.faces[sel], loc.barycentric[sel], np.asarray(loc.points)[sel],
                      np.zeros(sel.size))
        D = np.concatenate([dirs[0][idx[0]], dirs[1][idx[1]]])
        Ls = np.concatenate([lens[0][idx[0]], lens[1][idx[1]]])
        rays = surface.trace_geodesics(st, D, Ls)  # type: ignore[arg-type]
        ran = np.array([r.length if r.hit_boundary else np.inf for r in rays])
        f_all = np.clip(ran / np.maximum(Ls, 1e-300), 0.0, 1.0)
        frac[0][idx[0]] = f_all[:len(idx[0])]
        frac[1][idx[1]] = f_all[len(idx[0]):]
    for side in (0, 1):  # the straight ruling may still reach past: bisect its end
        frac[side] = _pull_in(surface, c, half[side], frac[side])
    clipped = (frac[0] < 1.0 - 1e-9) | (frac[1] < 1.0 - 1e-9)
    info: dict[str, Any] = {"clipped_rulings": int(clipped.sum()), "removed_rulings": 0,
                            "trimmed_area": 0.0}
    if not clipped.any():
        return strip, info
    left = c + frac[0][:, None] * half[0]
    right = c + frac[1][:, None] * half[1]
    width = np.linalg.norm(left - right, axis=1)
    scale = max(float(np.max(np.linalg.norm(np.asarray(strip.left) - strip.right, axis=1))),
                1e-300)
    keep = width > 1e-6 * scale
    info["removed_rulings"] = int((~keep).sum())
    if keep.sum() < 2:
        return None, {**info, "trimmed_area": strip_area(strip)}
    out = replace(strip, center=c[keep], left=left[keep], right=right[keep],
                  normals=np.asarray(strip.normals)[keep],
                  curve=strip.curve if keep.all() else None,
                  meta={**strip.meta, "clipped_rulings": int(clipped.sum())})
    info["trimmed_area"] = max(0.0, strip_area(strip) - strip_area(out))
    return _diagnose(out, surface), info


def _over(surface: Surface, pts: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Points that lie off to the side of the surface's boundary (their closest surface
    point is on a boundary edge or vertex, and they are not just above or below it)."""
    loc = surface.locate(pts)
    off = pts - np.asarray(loc.points)
    n = np.asarray(surface.face_normals)[loc.faces]
    side = np.linalg.norm(off - np.einsum("ij,ij->i", off, n)[:, None] * n, axis=1)
    w = np.asarray(loc.barycentric)
    fb = np.asarray(surface.is_boundary_vertex)[np.asarray(surface.faces)[loc.faces]]
    on = np.zeros(len(pts), bool)
    for k in range(3):
        a, b = (k + 1) % 3, (k + 2) % 3
        on |= (w[:, k] <= 1e-9) & fb[:, a] & fb[:, b]
        on |= (w[:, k] >= 1 - 1e-9) & fb[:, k]
    return on & (side > 1e-6 * float(surface.diagonal))


def _pull_in(surface: Surface, c: NDArray[np.float64], h: NDArray[np.float64],
             frac: NDArray[np.float64], iters: int = 12) -> NDArray[np.float64]:
    """Shorten ruling ends ``c + frac·h`` that hang over the boundary by bisection on
    the straight ruling (to 2⁻¹² of the half-width)."""
    frac = frac.copy()
    bad = np.nonzero(_over(surface, c + frac[:, None] * h))[0]
    if bad.size == 0:
        return frac
    lo = np.zeros(bad.size)
    hi = frac[bad].copy()
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        o = _over(surface, c[bad] + mid[:, None] * h[bad])
        hi = np.where(o, mid, hi)
        lo = np.where(o, lo, mid)
    frac[bad] = lo
    return frac


def _inside_interval(surface: Surface, a: NDArray[np.float64], b: NDArray[np.float64],
                     samples: int = 17, iters: int = 12
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """For segments a[i] → b[i], the parameters (lo, hi) of the part over the surface
    (not off to the side of its boundary), found on ``samples`` points and sharpened by
    bisection; ``ok`` False where no sample is over the surface."""
    k = len(a)
    t = np.linspace(0.0, 1.0, samples)
    P = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
    inside = ~_over(surface, P.reshape(-1, 3)).reshape(k, samples)
    ok = inside.any(axis=1)
    first = np.argmax(inside, axis=1)
    last = samples - 1 - np.argmax(inside[:, ::-1], axis=1)
    lo_in, hi_in = t[first], t[last]
    lo_out = np.where(first > 0, t[np.maximum(first - 1, 0)], lo_in)
    hi_out = np.where(last < samples - 1, t[np.minimum(last + 1, samples - 1)], hi_in)
    for _ in range(iters):
        m1, m2 = 0.5 * (lo_in + lo_out), 0.5 * (hi_in + hi_out)
        o1 = _over(surface, a + m1[:, None] * (b - a))
        o2 = _over(surface, a + m2[:, None] * (b - a))
        lo_out, lo_in = np.where(o1, m1, lo_out), np.where(o1, lo_in, m1)
        hi_out, hi_in = np.where(o2, m2, hi_out), np.where(o2, hi_in, m2)
    return lo_in, hi_in, np.asarray(ok, dtype=bool)


def extend_ends(strip: Strip, surface: Surface, *, reach: float = 0.75,
                rulings: int = 6) -> Strip:
    """Carry a panel whose centre line ends on the boundary on to the boundary curve.

    The last ruling of such a panel is a straight chord; where the boundary runs
    obliquely or bulges beyond it a strip of surface would stay bare. The panel is
    continued past that ruling by ``rulings`` rulings parallel to it (a developable,
    flat continuation) over ``reach`` × its width along the end tangent, each cut to
    the part that lies over the surface; those with nothing over it are left away.
    """
    from fabkit.patterns.metrics import end_on_boundary
    c = strip.curve
    if c is None or len(c) != len(strip) or len(strip) < 2:
        return strip
    at = end_on_boundary(surface, c)
    C, L, R, N = (np.asarray(x) for x in (strip.center, strip.left, strip.right,
                                          strip.normals))
    width = float(np.max(np.linalg.norm(L - R, axis=1)))
    parts: dict[int, tuple[Any, ...]] = {}
    for end, on in ((0, at[0]), (-1, at[1])):
        if not on:
            continue
        j = 0 if end == 0 else len(C) - 1
        nb = 1 if end == 0 else len(C) - 2
        t = _unit(C[j] - C[nb])
        steps = np.linspace(0.0, reach * width, rulings + 1)[1:]
        full_l = C[j] + 0.5 * width * _unit(L[j] - R[j])
        full_r = C[j] - 0.5 * width * _unit(L[j] - R[j])
        a = full_l[None] + steps[:, None] * t
        b = full_r[None] + steps[:, None] * t
        lo, hi, ok = _inside_interval(surface, a, b)
        keep = ok & (hi - lo > 1e-3)
        if not keep.any():
            continue
        # rulings stop at the first one with nothing over the surface
        stop = int(np.argmin(keep)) if not keep.all() else len(keep)
        if stop == 0:
            continue
        sl = slice(0, stop)
        cc = C[j][None] + steps[sl, None] * t
        ll = a[sl] + lo[sl, None] * (b[sl] - a[sl])
        rr = a[sl] + hi[sl, None] * (b[sl] - a[sl])
        parts[end] = (cc, ll, rr, np.repeat(N[j][None], stop, 0))
    if not parts:
        return strip
    head = parts.get(0)
    tail = parts.get(-1)
    seqs = []
    for k in range(4):
        arr = [C, L, R, N][k]
        pre = head[k][::-1] if head else arr[:0]
        post = tail[k] if tail else arr[:0]
        seqs.append(np.concatenate([pre, arr, post]))
    out = replace(strip, center=seqs[0], left=seqs[1], right=seqs[2], normals=seqs[3],
                  curve=None, meta={**strip.meta, "end_rulings": sum(len(p[0])
                                                                      for p in parts.values())})
    return _diagnose(out, surface)


def merge_close_rulings(strip: Strip, rel: float = 1e-3, surface: Surface | None = None
                        ) -> tuple[Strip, int]:
    """Drop rulings closer than ``rel`` × the median ruling spacing to their predecessor.

    Such near-duplicates (a curve sample next to a breakpoint, two rulings clipped at
    one boundary point) carry no shape but make two almost coincident rulings: their
    tiny triangles can flip in the development, and a thick panel built on them has
    quads a few µm long that no weld tolerance keeps closed. The end rulings are kept.

    Parameters
    ----------
    strip : Strip
    rel : float
        Spacing, relative to the median, at or below which a ruling is a duplicate.
    surface : Surface, optional
        The design surface: the diagnostics (Gaussian curvature per ruling, deviation,
        overhang) of a changed strip are recomputed on it (without it, all but the
        deviation and overhang).

    Returns
    -------
    strip : Strip
        The strip itself when nothing was dropped, else a copy with
        ``meta["merged_rulings"]``, its diagnostics recomputed, and its guiding curve
        at the kept samples (None where it had no sample per ruling).
    dropped : int
        Rulings dropped.
    """
    if not isinstance(strip, Strip) or len(strip) < 3:
        return strip, 0
    step = np.linalg.norm(np.diff(np.asarray(strip.center), axis=0), axis=1)
    close = step <= rel * float(np.median(step))  # close[i]: ruling i+1 sits on ruling i
    keep = np.ones(len(strip), bool)
    keep[1:] = ~close
    if close[-1]:  # keep the end ruling, drop its near twin before it
        keep[-1], keep[-2] = True, False
    if keep.all():
        return strip, 0
    n = int((~keep).sum())
    out = replace(strip, center=strip.center[keep], left=strip.left[keep],
                  right=strip.right[keep], normals=strip.normals[keep],
                  curve=_kept_samples(strip.curve, keep),
                  meta={**strip.meta, "merged_rulings": n})
    return _diagnose(out, surface), n


def _kept_samples(curve: Any, keep: NDArray[np.bool_]) -> Any:
    """The guiding curve at the kept rulings, where it has one sample per ruling (so the
    panel's κ and θ still come from the surface's shape tensor, not from the polyline's
    turning angles, which spike where a near-twin ruling went); else None."""
    if curve is None or len(curve) != len(keep):
        return None
    from fabkit.geometry.curves import SurfaceCurve
    idx = np.nonzero(keep)[0]
    bp = np.searchsorted(idx, np.intersect1d(np.asarray(curve.breakpoints), idx))
    return SurfaceCurve(curve.points[idx], curve.faces[idx], curve.barycentric[idx],
                        curve.tangents[idx], curve.normals[idx], curve.hit_boundary, bp,
                        dict(curve.meta))


def _distinct(strip: Strip) -> int:
    seg = np.linalg.norm(np.diff(np.asarray(strip.center), axis=0), axis=1)
    scale = max(float(seg.sum()), 1e-300)
    return int(1 + np.sum(seg > 1e-9 * scale))


def _length(strip: Strip) -> float:
    return float(np.linalg.norm(np.diff(np.asarray(strip.center), axis=0), axis=1).sum())


def _extend(surface: Surface, strip: Strip, length: float, at_end: bool) -> Strip | None:
    """The binormal panel of ``strip``'s guiding geodesic continued by ``length`` beyond
    one end (a geodesic traced on from the end point along the end tangent), clipped at
    the boundary; None when the strip has no guiding curve."""
    from fabkit.patterns.curves import _concat, reverse_curve
    c = strip.curve
    if c is None or strip.method != "binormal" or len(c) != len(strip):
        return None
    cur = c if at_end else reverse_curve(surface, c)
    loc = Location(cur.faces[-1:], cur.barycentric[-1:], cur.points[-1:], np.zeros(1))
    (ray,) = surface.trace_geodesics(loc, cur.tangents[-1:],  # type: ignore[arg-type]
                                     np.array([length]))
    if len(ray) < 2 or ray.length <= 0:
        return None
    joined = _concat(surface, [cur, ray], dict(c.meta), joints_are_breakpoints=False)
    if not at_end:
        joined = reverse_curve(surface, joined)
    width = float(strip.meta.get("width", np.median(strip.widths)))
    out = binormal(surface, joined, width, id=strip.id)
    out.meta.update({k: v for k, v in strip.meta.items()
                     if k in ("curve_index", "piece", "row", "neighbours", "fill")})
    clipped, _ = clip_to_boundary(out, surface)
    return clipped


def screen(strips: list[Strip], surface: Surface, min_length: float
           ) -> tuple[list[Strip], list[dict[str, Any]]]:
    """Keep strips that can be panels; merge or leave out the others.

    A strip with fewer than 3 distinct rulings or a centre line shorter than
    ``min_length`` cannot be a panel. Near-coincident rulings of the kept strips are
    merged (:func:`merge_close_rulings`). When a neighbouring piece of the same curve
    (``meta["curve_index"]``, consecutive ``meta["piece"]``) exists, that piece's
    geodesic is continued over the short one's length (the neighbour takes over its
    area: "merged"); otherwise the piece is left out.

    Returns
    -------
    kept : list of Strip
    dropped : list of dict
        ``{"id", "action": "merged"|"left out", "into", "reason", "area"}``; ``area``
        is the panel area the piece leaves bare (length², 0 when merged).
    """
    ok = [_distinct(s) >= 3 and _length(s) >= min_length for s in strips]
    out = list(strips)
    report: list[dict[str, Any]] = []
    gone: set[int] = set()
    for i, s in enumerate(strips):
        if ok[i]:
            continue
        n, ln = _distinct(s), _length(s)
        reason = (f"{n} distinct ruling(s), a panel needs 3" if n < 3 else
                  f"{ln:.4g} long, shorter than the minimum {min_length:.4g}")
        ci, pj = s.meta.get("curve_index"), s.meta.get("piece")
        merged = None
        for j, at_end in ((i - 1, True), (i + 1, False)):
            if not 0 <= j < len(strips) or j in gone or not ok[j] or ci is None:
                continue
            t = out[j]
            if t.meta.get("curve_index") != ci or not isinstance(pj, int) or \
                    t.meta.get("piece") != (pj - 1 if at_end else pj + 1):
                continue
            ext = _extend(surface, t, max(ln, 1e-9), at_end)
            if ext is not None and _distinct(ext) >= 3:
                out[j] = replace(ext, meta={**ext.meta,
                                            "merged": [*t.meta.get("merged", []), s.id]})
                merged = t.id
                break
        gone.add(i)
        report.append({"id": s.id, "action": "merged" if merged else "left out",
                       "into": merged, "reason": reason,
                       "area": 0.0 if merged else strip_area(s)})
    # near-coincident rulings go only now: merging above continues the guiding curves
    kept = [merge_close_rulings(s, surface=surface)[0] for i, s in enumerate(out)
            if i not in gone]
    return kept, report


def _meets(O: NDArray[np.float64], D: NDArray[np.float64], T: NDArray[np.float64],
           reach: float) -> NDArray[np.bool_]:
    """Möller-Trumbore, pair by pair: whether the line ``O[i] + t·D[i]`` (``D`` unit)
    meets the triangle ``T[i]`` (n, 3, 3) at ``|t| ≤ reach``."""
    A, e1, e2 = T[:, 0], T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    p = np.cross(D, e2)
    det = _dot(e1, p)
    good = np.abs(det) > 1e-12 * np.sqrt(_dot(e1, e1) * _dot(e2, e2))
    inv = np.where(good, 1.0 / np.where(good, det, 1.0), 0.0)
    sv = O - A
    u = _dot(sv, p) * inv
    q = np.cross(sv, e1)
    v = _dot(D, q) * inv
    t = _dot(e2, q) * inv
    return good & (u >= 0) & (v >= 0) & (u + v <= 1) & (np.abs(t) <= reach)


def _lines_meet(O: NDArray[np.float64], D: NDArray[np.float64], T: NDArray[np.float64],
                reach: float, near: int = 8) -> NDArray[np.bool_]:
    """Whether the line ``O[i] + t·D[i]`` (``D`` unit) meets one of the triangles ``T``
    (n, 3, 3) at ``|t| ≤ reach``.

    Panels stand a few mm off the surface, so the line from a point under a panel
    meets one of the few triangles whose centroids are nearest the point: those
    ``near`` (a k-d tree of the centroids) are tried first, by Möller-Trumbore
    (:func:`_meets`). For the points none of them settles, every triangle that can
    meet the line within the reach: one met there has a point within ``reach`` of
    ``O[i]``, so its centroid lies within ``reach + ρ`` (ρ the largest centroid-to-
    corner distance) — not a ray traced to infinity (trimesh's ray queries took 9 s
    for the 12,000 lines of a small patch, most of it on the lines under no panel)."""
    from scipy.spatial import cKDTree

    n = len(O)
    met = np.zeros(n, bool)
    if n == 0 or len(T) == 0:
        return met
    mid = T.mean(axis=1)
    tree = cKDTree(mid)
    k = min(near, len(T))
    _, f = tree.query(O, k=k)
    i = np.repeat(np.arange(n), k)
    met[i[_meets(O[i], D[i], T[np.reshape(f, -1)], reach)]] = True
    todo = np.flatnonzero(~met)
    rho = float(np.sqrt(np.max(np.sum((T - mid[:, None]) ** 2, axis=2))))
    radius = (reach + rho) * (1 + 1e-9) + 1e-12
    per = max(1.0, len(T) * min(1.0, (radius / (float(np.ptp(mid, axis=0).max()) + 1e-300))
                               ** 2))
    batch = max(1, int(2_000_000 // per))              # bounded memory per batch
    for c0 in range(0, len(todo), batch):
        pts = todo[c0:c0 + batch]
        pairs = cKDTree(O[pts]).sparse_distance_matrix(tree, radius, output_type="ndarray")
        if len(pairs):
            i, f = pts[pairs["i"]], pairs["j"]
            met[i[_meets(O[i], D[i], T[f], reach)]] = True
    return met


def panel_coverage(surface: Surface, strips: list[Strip], *, reach: float,
                   max_points: int = 12_000, seed: int = 0) -> dict[str, Any]:
    """Share of the surface area under the panels.

    Sample points are face centroids (an area-weighted random subset of at most
    ``max_points``, seeded). A point is under a panel when the line through it along
    the surface normal meets a panel within ``reach`` of it (panels stand off a curved
    surface by their deviation, a few mm; ``reach`` of about half a strip width is far
    beyond that and far below the distance to a panel on another part of the shell).

    Returns
    -------
    dict
        ``coverage`` (0..1), ``uncovered_area`` (length²), ``samples``.
    """
    fa = np.asarray(surface.face_areas)
    total = float(fa.sum())
    if not strips:
        return {"coverage": 0.0, "uncovered_area": total, "samples": 0}
    m = len(ACROSS)
    tris = []
    for s in strips:
        f = ACROSS[None, :, None]
        g = (np.asarray(s.left)[:, None, :] * (1 - f) + np.asarray(s.right)[:, None, :] * f)
        k = len(s)
        i = (np.arange(k - 1)[:, None] * m + np.arange(m - 1)[None, :]).ravel()
        G = g.reshape(-1, 3)
        tris.append(np.concatenate([np.stack([G[i], G[i + m], G[i + 1]], 1),
                                    np.stack([G[i + 1], G[i + m], G[i + m + 1]], 1)]))
    T = np.concatenate(tris)
    cen = np.asarray(surface.vertices)[np.asarray(surface.faces)].mean(1)
    nrm = np.asarray(surface.face_normals)
    w = fa
    if len(cen) > max_points:
        rng = np.random.default_rng(seed)
        pick = rng.choice(len(cen), size=max_points, replace=False, p=fa / total)
        cen, nrm = cen[pick], nrm[pick]
        w = np.full(max_points, total / max_points)
    under = _lines_meet(cen, nrm, T, float(reach))
    cov = float(w[under].sum() / w.sum())
    return {"coverage": cov, "uncovered_area": (1.0 - cov) * total, "samples": len(cen)}
