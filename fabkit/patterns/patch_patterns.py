"""Step 3 of the segmentation (paper 1, §2.2): a geodesic pattern on one patch — the best of
the evolution from the cut family's direction, the family moved across, parallel transport
centred on the patch and the single best geodesic — and the coverage within tolerance that
decides between them (step 4)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from fabkit._util.arrays import unit as _unit
from fabkit.errors import FabkitError
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.surface import Surface
from fabkit.patterns.curves import default_source
from fabkit.patterns.evolution import evolve
from fabkit.patterns.metrics import _coverage, pattern_metrics
from fabkit.patterns.value import Pattern, _fingerprint


def coverage_within(surface: Surface, curves: list[SurfaceCurve],
                    widths: list[NDArray[np.float64]], held: list[bool], width: float,
                    tolerance: float) -> dict[str, float]:
    """Share of the surface covered by panels whose width holds the tolerance.

    A vertex is covered within tolerance when it lies within ``w·(1 + τ)/2`` of a
    curve (neighbours up to ``w·(1 + τ)`` apart leave no gap beyond the tolerance;
    beyond a free end of a curve its panel stops) and the strip there holds: the
    distance from the foot sample to the nearest neighbour curve is within
    ``w·(1 ± τ)`` (or no neighbour faces it: the panel's edge is free there, at a seam
    or the boundary, and the panel itself has width w), or the curve is the single
    geodesic of a patch whose one panel covers it (``held``). Faces count by the share
    of their covered corners, weighted by area.

    Parameters
    ----------
    surface : Surface
    curves : list of SurfaceCurve
        All curves, on ``surface``.
    widths : list of (k_i,) float64
        Distance from every sample of curve ``i`` to its nearest neighbour (NaN: no
        neighbour faces it).
    held : list of bool
        Per curve: a single-strip patch that holds (its width needs no neighbour).
    width, tolerance : float
        Asked width (model units) and relative tolerance.

    Returns
    -------
    dict
        ``coverage_within`` (share of the area covered within tolerance),
        ``coverage`` (covered by a panel of width ``w·(1 + τ)`` at all) and
        ``width_off_area`` (share covered only where the width leaves the tolerance).
    """
    from fabkit.patterns.metrics import curve_distance, end_on_boundary
    V = surface.vertices
    hw = 0.5 * width * (1.0 + tolerance)
    near = np.zeros(len(V), bool)
    good = np.zeros(len(V), bool)
    for c, nw, ok1 in zip(curves, widths, held):
        d, foot = curve_distance(V, surface.vertex_normals, c)
        a, b = c.meta.get("ends_on_boundary") or end_on_boundary(surface, c)
        end = ((foot <= 1e-9) & (not a)) | ((foot >= len(c) - 1 - 1e-9) & (not b))
        inside = (d <= hw) & ~end
        near |= inside
        if ok1:
            good |= inside
            continue
        if len(nw) != len(c) or not len(nw):
            continue
        j = np.clip(np.rint(foot).astype(np.int64), 0, len(c) - 1)
        wj = nw[j]
        # no neighbour faces the sample: the panel's free edge meets a seam or the
        # boundary, its own width is w by construction
        holds = ~np.isfinite(wj) | (np.abs(wj - width) <= tolerance * width)
        good |= inside & holds
    fa = surface.face_areas
    tot = float(fa.sum())
    share = lambda m: float((m[surface.faces].mean(1) * fa).sum() / tot)  # noqa: E731
    cw, cv = share(good), share(near)
    return {"coverage_within": cw, "coverage": cv, "width_off_area": cv - cw}


def _make_pattern(surface: Surface, width: float, tolerance: float, method: str,
                  kw: dict[str, Any], along: NDArray[np.float64] | None = None
                  ) -> tuple[Pattern | None, dict[str, Any]]:
    """The patch's pattern and its metrics; a patch that takes no pattern (too small for
    two curves, a solver failure) gets ``within_tolerance = False`` and the reason.

    ``along`` (3,): the direction of the family the patch was cut from at its centre;
    the evolution's source geodesic runs that way, so the patch's curves continue the
    cut family's direction (a narrow end piece keeps strips along it). For the
    evolution, candidates are tried and the best kept:

    * the evolution from that source, and, where its panels leave more than τ of the
      patch bare, the same family moved across so that it reaches both patch borders
      (:func:`_centred_source`);
    * parallel transport (paper 1, §2.1, Fig. 4: "applied ... to previously selected
      patches") with the locus across the family, its samples centred on it;
    * one geodesic (:func:`_one_strip`) where no candidate holds.

    A candidate that holds beats one that does not; among equals, the one whose panels
    cover most of the patch within tolerance (:func:`coverage_within`) wins."""
    pat, out = _attempt(surface, width, tolerance, method, kw, along)
    if method != "evolution":
        return pat, out
    cands: list[tuple[Pattern, dict[str, Any]]] = [] if pat is None else [(pat, out)]
    if pat is None or (out.get("coverage") or 0.0) < 1.0 - tolerance:
        src = (kw.get("source") if isinstance(kw.get("source"), SurfaceCurve)
               else pat.curves[int(pat.params["source_index"])] if pat is not None
               else None)
        if src is None:
            try:
                src = default_source(surface, direction="longest" if along is None
                                     else along)
            except (FabkitError, ValueError):
                src = None
        moved = None if src is None else _centred_source(surface, width, src)
        if moved is not None:
            cp, cout = _attempt(surface, width, tolerance, method,
                                {**kw, "source": moved}, along)
            if cp is not None:
                cout["centred_source"] = float(moved.meta["offset"])
                cands.append((cp, cout))
    alt, aout = _attempt(surface, width, tolerance, "parallel-transport", {}, along)
    if alt is not None:
        aout["instead_of_evolution"] = (out.get("error") or "the evolution did not hold"
                                        if not out["within_tolerance"]
                                        else "it covers more of the patch")
        cands.append((alt, aout))
    if not any(c[1]["within_tolerance"] for c in cands):
        one = _one_strip(surface, width, tolerance, method, along)
        if one is not None:
            cands.append(one)
    if not cands:
        return pat, out
    for cp, cout in cands:
        cout["coverage_within"] = _patch_coverage(surface, cp, width, tolerance)
    return max(cands, key=lambda c: (bool(c[1]["within_tolerance"]),
                                     round(float(c[1]["coverage_within"]), 9)))


def _patch_coverage(surface: Surface, pat: Pattern, width: float, tolerance: float
                    ) -> float:
    """:func:`coverage_within` of one patch's pattern on the patch."""
    widths = [pat.nearest_widths(i) if i < len(pat.neighbour_widths)
              else np.full(len(c), np.nan) for i, c in enumerate(pat.curves)]
    return coverage_within(surface, list(pat.curves), widths, [False] * len(pat.curves),
                           width, tolerance)["coverage_within"]


def _best_offset(values: NDArray[np.float64], areas: NDArray[np.float64], width: float,
                 n: int = 20) -> float:
    """Offset δ ∈ [−w/2, w/2) of the family of curves at signed distances δ + k·w from a
    source whose panels cover most area: a vertex at signed distance v is covered by
    the panel of curve k = round((v − δ)/w), which exists when its band (|v − δ − k·w|
    < w/2) holds at least w² of area, i.e. the curve is at least a width long (the
    evolution drops shorter level sets)."""
    best, score = 0.0, -1.0
    for d in (np.arange(n) / n - 0.5) * width:
        k = np.rint((values - d) / width).astype(np.int64)
        k -= k.min()
        band = np.bincount(k, weights=areas)
        sc = float(areas[band[k] >= width * width].sum())
        if sc > score + 1e-9 * float(areas.sum()) or (abs(sc - score) <= 1e-9 * float(
                areas.sum()) and abs(d) < abs(best)):
            best, score = float(d), sc
    return best


def _centred_source(surface: Surface, width: float, src: SurfaceCurve
                    ) -> SurfaceCurve | None:
    """The geodesic parallel to ``src`` that centres an evolution's family on the patch.

    The family of curves at signed distances δ + k·w from ``src`` whose panels cover
    most of the patch (:func:`_best_offset`) has its curve nearest ``src`` at offset δ;
    the new source starts δ across from the middle sample of ``src`` (along the
    geodesic normal to it) and runs in the direction ``src`` had there, turned by the
    parallel transport along the short geodesic across. None where no shift is needed
    (|δ| below a tenth of a width) or the trace fails."""
    from fabkit.geometry.curves import Location
    from fabkit.geometry.distance import DistanceSolver
    from fabkit.patterns.curves import _trace_both
    try:
        fld = DistanceSolver.for_surface(surface).from_curve(src)
    except (FabkitError, ValueError, RuntimeError, ArithmeticError):
        return None
    vals = np.asarray(fld.values, dtype=np.float64)
    wa = surface.vertex_areas
    ok = np.isfinite(vals)
    if not ok.any():
        return None
    vals, wa = vals[ok], wa[ok]
    delta = _best_offset(vals, wa, width)
    if abs(delta) < 0.1 * width:
        return None
    i = len(src) // 2
    f, b = np.asarray(src.faces)[i:i + 1], np.asarray(src.barycentric)[i:i + 1]
    loc: Any = Location(np.repeat(f, 2), np.repeat(b, 2, axis=0),
                   np.repeat(src.points[i:i + 1], 2, axis=0), np.zeros(2))
    across = _unit(np.cross(src.normals[i], src.tangents[i]))
    try:
        rays = surface.trace_geodesics(loc, np.stack([across, -across]), abs(delta))
    except (FabkitError, ValueError, RuntimeError):
        return None
    best: tuple[float, SurfaceCurve] | None = None
    for ray in rays:  # the side whose end has the signed distance δ
        if len(ray) < 2 or ray.length < 0.5 * abs(delta):
            continue
        got = float(fld.at(ray.faces[-1:], ray.barycentric[-1:])[0])
        if best is None or abs(got - delta) < best[0]:
            best = (abs(got - delta), ray)
    if best is None or best[0] > 0.5 * abs(delta):
        return None
    ray = best[1]
    t_end = _unit(ray.tangents[-1])
    n_end = _unit(ray.normals[-1])
    # src's tangent is normal to the ray at its start; transported along the geodesic
    # ray it stays normal to it: ± n × t, the sign of src's tangent
    d_end = _unit(np.cross(n_end, t_end))
    if float(np.dot(np.cross(src.normals[i], _unit(ray.tangents[0])), src.tangents[i])) < 0:
        d_end = -d_end
    start = Location(ray.faces[-1:], ray.barycentric[-1:], ray.points[-1:], np.zeros(1))
    try:
        (curve,) = _trace_both(surface, start, d_end[None], 2.0 * surface.diagonal)
    except (FabkitError, ValueError, RuntimeError):
        return None
    if len(curve) < 2 or curve.length < width:
        return None
    return SurfaceCurve(curve.points, curve.faces, curve.barycentric, curve.tangents,
                        curve.normals, curve.hit_boundary, curve.breakpoints,
                        {**curve.meta, "method": "centred_source", "offset": delta})


def _across(surface: Surface, along: NDArray[np.float64] | None) -> SurfaceCurve:
    """A geodesic through the patch centre across the family direction ``along``."""
    if along is None:
        return default_source(surface, direction="shortest")
    wv = surface.vertex_areas
    c = (wv[:, None] * surface.vertices).sum(0) / wv.sum()
    loc = surface.locate(c[None])
    n = surface.normal_at(loc.faces, loc.barycentric)[0]
    return default_source(surface, direction=np.cross(n, along))


def _attempt(surface: Surface, width: float, tolerance: float, method: str,
             kw: dict[str, Any], along: NDArray[np.float64] | None
             ) -> tuple[Pattern | None, dict[str, Any]]:
    area = float(surface.area)
    if along is not None and method == "evolution" and "source" not in kw:
        try:
            kw = {**kw, "source": default_source(surface, direction=along)}
        except (FabkitError, ValueError):
            pass
    try:
        if method == "level-set":
            from fabkit.patterns.levelset import level_set
            pat = level_set(surface, width=width, tolerance=tolerance, **kw)
        elif method == "parallel-transport":
            from fabkit.patterns.pattern import parallel_transport
            locus = _across(surface, along)
            L = float(locus.length)
            off = 0.5 * (L - math.floor(L / width) * width)  # samples centred on it
            pat = parallel_transport(surface, width=width, curve=locus,
                                     offset=min(off, 0.999 * width), **kw)
        else:
            pat = evolve(surface, width=width, tolerance=tolerance, **kw)
    except (FabkitError, ValueError, RuntimeError, ArithmeticError) as exc:
        why = " ".join(str(exc).split())
        return None, {"area": area, "n_strips": 0, "width_deviation_max": None,
                      "fraction_within": None, "n_breakpoints": 0, "coverage": 0.0,
                      "within_tolerance": False, "error": why}
    m = pat.metrics
    dev = m.get("width_deviation_max")
    n_strips = max(len(pat.curves) - 1, 0)
    ok = dev is not None and dev <= tolerance and n_strips >= 1
    if method == "evolution":
        ok = ok and m.get("n_breakpoints", 0) == 0
    out = {"area": area, "n_strips": n_strips, "method": method,
           "width_deviation_max": dev, "fraction_within": m.get("fraction_within"),
           "n_breakpoints": int(m.get("n_breakpoints", 0)), "coverage": m.get("coverage"),
           "within_tolerance": bool(ok)}
    if method == "level-set":
        out["kappa_rms"] = m["level_set"]["final"]["kappa_rms"]
    return pat, out


def _one_strip(surface: Surface, width: float, tolerance: float, method: str,
               along: NDArray[np.float64] | None) -> tuple[Pattern, dict[str, Any]] | None:
    """A patch narrower than two strips: the one geodesic whose panel covers most of it
    (:func:`_best_geodesic`). It holds when one panel of width w·(1 + τ) centred on it
    covers the whole patch (every vertex within w·(1 + τ)/2 of the curve)."""
    src = _best_geodesic(surface, width, tolerance, along)
    if src is None:
        return None
    full, _ = _coverage(surface, [src], width * (1.0 + tolerance))
    metrics, nw = pattern_metrics(surface, [src], width, tolerance)
    metrics["single_strip"] = True
    metrics["coverage_within"] = full
    params = {"method": method, "width": width, "tolerance": tolerance, "rows": [[0]],
              "source_index": 0, "single_strip": True}
    pat = Pattern((src,), params, metrics, tuple(nw), (), surface.units, _fingerprint(surface))
    out = {"area": float(surface.area), "n_strips": 0, "panels": 1,
           "width_deviation_max": None, "fraction_within": None, "n_breakpoints": 0,
           "coverage": metrics["coverage"], "single_strip": True,
           "within_tolerance": bool(full >= 1.0 - 1e-12)}
    return pat, out


def _best_geodesic(surface: Surface, width: float, tolerance: float,
                   along: NDArray[np.float64] | None, n_starts: int = 4,
                   n_dirs: int = 6) -> SurfaceCurve | None:
    """The geodesic (boundary to boundary, at least ``width`` long) whose panel of width
    w·(1 + τ) covers most of the patch.

    Candidates start at the patch centre and at the ``n_starts`` vertices farthest from
    the patch boundary (spread: each at least a width from the others), in ``along``
    (the cut family's direction) and ``n_dirs`` directions evenly around the normal: on
    a bent or L-shaped patch the geodesic through the centroid along the principal axis
    can leave the patch after a few centimetres."""
    from fabkit.patterns.curves import _trace_both
    V = surface.vertices
    bnd = np.nonzero(surface.is_boundary_vertex)[0]
    starts: list[int] = []
    if bnd.size and bnd.size < len(V):
        depth, _ = cKDTree(V[bnd]).query(V)
        for v in np.argsort(-depth, kind="stable").tolist():
            if depth[v] <= 0 or len(starts) >= n_starts:
                break
            if all(np.linalg.norm(V[v] - V[u]) >= width for u in starts):
                starts.append(v)
    cands: list[SurfaceCurve] = []
    try:
        d0 = "longest" if along is None else along
        cands.append(default_source(surface, direction=d0))
    except (FabkitError, ValueError):
        pass
    if starts:
        fs, bs = [], []
        for v in starts:  # a face at the vertex, the vertex's corner weight 1
            f, k = np.argwhere(surface.faces == v)[0]
            b = np.zeros(3)
            b[k] = 1.0
            fs.append(int(f))
            bs.append(b)
        fa = np.asarray(fs, dtype=np.int64)
        ba = np.asarray(bs)
        n = surface.normal_at(fa, ba)
        e1 = _unit(np.cross(n, np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])))
        e2 = np.cross(n, e1)
        dirs, sf, sb = [], [], []
        for i in range(len(starts)):
            ang = np.pi * np.arange(n_dirs) / n_dirs  # a geodesic runs both ways
            dd = np.cos(ang)[:, None] * e1[i] + np.sin(ang)[:, None] * e2[i]
            if along is not None:
                a = along - (along @ n[i]) * n[i]
                if np.linalg.norm(a) > 1e-12:
                    dd = np.vstack([dd, _unit(a)[None]])
            dirs.append(dd)
            sf.extend([fa[i]] * len(dd))
            sb.extend([ba[i]] * len(dd))
        from fabkit.geometry.curves import Location
        D = np.vstack(dirs)
        sfa = np.asarray(sf, dtype=np.int64)
        sba = np.asarray(sb)
        P = np.einsum("ij,ijk->ik", sba, V[surface.faces[sfa]])
        loc = Location(sfa, sba, P, np.zeros(len(sfa)))
        try:
            cands.extend(_trace_both(surface, loc, D, 2.0 * surface.diagonal))
        except (FabkitError, ValueError, RuntimeError):
            pass
    best, score = None, -1.0
    for c in cands:
        if len(c) < 2 or c.length < width:
            continue
        cov, _ = _coverage(surface, [c], width * (1.0 + tolerance))
        if cov > score + 1e-12:
            best, score = c, cov
    if best is None:
        return None
    return SurfaceCurve(best.points, best.faces, best.barycentric, best.tangents,
                        best.normals, best.hit_boundary, best.breakpoints,
                        {**best.meta, "method": "single_strip"})
