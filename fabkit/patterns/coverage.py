"""Designer's source curves and evolution that covers the whole surface (paper 1, §2.2).

Two levers of the paper's pattern design live here:

* **The source curve** (§2.2, Fig. 5: "starting from a source geodesic somewhere in
  the given surface"; §2.1, Fig. 4: the *locus* of extremal distance for parallel
  transport). :func:`source_curve` turns what a designer names into a curve on the
  surface: a polyline file, a boundary loop (``"boundary:N"``), or the longest side
  of the boundary (``"longest"``). A boundary source is not used as a curve itself
  (its panel would hang half off the surface): for evolution, the source geodesic is
  fitted to the level set at half a width from it, by the same fit the evolution uses
  for every next curve, so the first strip lies against that boundary.
* **Covering the surface.** Evolution from one source stops where the level sets
  become too short or the geodesics cannot hold the band; on a negatively curved
  shell a large part can stay bare. :func:`evolve_covering` measures what is left,
  and continues in every uncovered region wide enough for a strip with a new source
  (an evolution on that region alone), until the coverage reaches the target or
  nothing more fits. Regions left bare are returned with the reason.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from fabkit.errors import FabkitError, GeometryError, InvalidInput
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.distance import DistanceSolver, curve_from_locations
from fabkit.geometry.surface import Surface
from fabkit.patterns.evolution import evolve
from fabkit.patterns.fitting import _fit_curve, _Fitter
from fabkit.patterns.metrics import distance_to_curves, pattern_metrics
from fabkit.patterns.value import Pattern, _fingerprint

__all__ = ["boundary_sides", "evolve_covering", "source_curve", "uncovered_regions"]

SOURCE_HELP = ("a polyline file (.csv/.txt with x y z rows, or .json [[x, y, z], ...]) in "
               "model units, 'boundary:N' (boundary loop N, longest first), or 'longest' "
               "(the longest side of the boundary)")


# ============================================================================ boundary curves
def _loop_curve(surface: Surface, loop: NDArray[np.int64], closed: bool,
                name: str) -> SurfaceCurve:
    """A curve through boundary vertices: each point in the face of its outgoing edge."""
    F = surface.faces
    edge_face: dict[tuple[int, int], int] = {}
    for f, tri in enumerate(F.tolist()):
        for k in range(3):
            a, b = tri[k], tri[(k + 1) % 3]
            edge_face[(a, b)] = f
            edge_face.setdefault((b, a), f)
    vs = [*loop.tolist(), *([int(loop[0])] if closed else [])]
    faces, bary = [], []
    for i, v in enumerate(vs):
        a, b = (v, vs[i + 1]) if i + 1 < len(vs) else (vs[i - 1], v)
        f = edge_face[(a, b)]
        w = np.zeros(3)
        w[F[f].tolist().index(v)] = 1.0
        faces.append(f)
        bary.append(w)
    return curve_from_locations(surface, np.array(faces), np.array(bary), hit_boundary=True,
                                meta={"method": "boundary", "source": name,
                                      "closed": False, "ends_on_boundary": [True, True]})


def boundary_sides(surface: Surface, corner_deg: float = 35.0
                   ) -> list[tuple[int, NDArray[np.int64], float]]:
    """The boundary split at its corners: ``(loop index, vertex ids, length)`` for each
    side, longest first. A corner is a boundary vertex where the boundary turns by more
    than ``corner_deg`` in the tangent plane; a loop without corners is one side."""
    V = surface.vertices
    N = surface.vertex_normals
    out = []
    for li, loop in enumerate(surface.boundary_loops):
        P = V[loop]
        din = P - np.roll(P, 1, axis=0)
        dout = np.roll(P, -1, axis=0) - P
        n = N[loop]
        din = din - np.einsum("ij,ij->i", din, n)[:, None] * n
        dout = dout - np.einsum("ij,ij->i", dout, n)[:, None] * n
        c = np.einsum("ij,ij->i", din, dout) / np.maximum(
            np.linalg.norm(din, axis=1) * np.linalg.norm(dout, axis=1), 1e-300)
        turn = np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))
        corners = np.nonzero(turn > corner_deg)[0]
        if corners.size == 0:
            seg = np.linalg.norm(dout, axis=1)
            out.append((li, np.append(loop, loop[0]), float(seg.sum())))
            continue
        ring = np.roll(loop, -int(corners[0]))
        cs = [*np.sort((corners - corners[0]) % len(loop)).tolist(), len(loop)]
        for a, b in itertools.pairwise(cs):
            idx = np.arange(a, b + 1) % len(loop)
            side = ring[idx]
            if len(side) >= 2:
                length = float(np.linalg.norm(np.diff(V[side], axis=0), axis=1).sum())
                out.append((li, side, length))
    out.sort(key=lambda t: -t[2])
    return out


def _read_polyline(path: Path, scale: float) -> NDArray[np.float64]:
    if not path.exists():
        raise InvalidInput(f"source curve file {str(path)!r} does not exist; give {SOURCE_HELP}")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInput(f"could not read source curve file {str(path)!r}: {exc}") from None
    try:
        if path.suffix.lower() == ".json":
            import json
            data = json.loads(text)
            if isinstance(data, dict):
                data = data.get("points")
            pts = np.asarray(data, dtype=np.float64)
        else:
            rows = [ln.replace(",", " ").replace(";", " ").split() for ln in text.splitlines()]
            rows = [r for r in rows if r and not r[0].startswith("#")]
            pts = np.asarray([[float(x) for x in r] for r in rows], dtype=np.float64)
    except (ValueError, TypeError) as exc:
        raise InvalidInput(f"source curve file {str(path)!r} must hold x y z rows of numbers: "
                           f"{exc}") from None
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2 or not np.isfinite(pts).all():
        raise InvalidInput(f"source curve file {str(path)!r} must hold at least 2 finite x y z "
                           f"points, got an array of shape {pts.shape}")
    return pts * scale


def _densify(pts: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    out = [pts[:1]]
    for a, b in itertools.pairwise(pts):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        out.append(a + t * (b - a))
    return np.concatenate(out)


def source_curve(surface: Surface, spec: str, *, width: float | None = None,
                 tolerance: float = 0.07, scale: float = 1.0, base: Path | None = None,
                 role: str = "evolution") -> SurfaceCurve:
    """The curve a designer names, on ``surface``.

    Parameters
    ----------
    surface : Surface
    spec : str
        ``"longest"`` (longest boundary side, split at corners), ``"boundary:N"``
        (boundary loop N, longest first), or a polyline file path.
    width : float, optional
        Strip width (model units of ``surface``). For ``role="evolution"`` a boundary
        source becomes the geodesic fitted at ``width / 2`` from it (see module doc).
    tolerance : float
        Band of that fit (relative to the width).
    scale : float
        Factor from the file's coordinates to ``surface``'s (the file is in the model's
        declared unit; the surface may have been converted to mm).
    base : Path, optional
        Folder a relative file path is resolved against.
    role : {"evolution", "locus"}
        ``"locus"``: the curve itself (parallel transport's locus of extremal distance).

    Raises
    ------
    InvalidInput
        Unknown spec, a loop index out of range, a file that is missing, malformed or
        off the surface.
    GeometryError
        No geodesic could be fitted beside a boundary source.
    """
    from fabkit.patterns.pattern import as_surface_curve
    if not isinstance(spec, str) or not spec.strip():
        raise InvalidInput(f"source must be {SOURCE_HELP}, got {spec!r}")
    spec = spec.strip()
    boundary = False
    if spec == "longest" or spec.startswith("boundary:"):
        if not surface.boundary_loops:
            raise InvalidInput(f"source {spec!r}: the surface {surface.name!r} has no boundary; "
                               "give a polyline file")
        boundary = True
        if spec == "longest":
            _, side, _ = boundary_sides(surface)[0]
            closed = bool(side[0] == side[-1])
            verts = side[:-1] if closed else side
            curve = _loop_curve(surface, verts, closed, "longest")
        else:
            try:
                n = int(spec.split(":", 1)[1])
            except ValueError:
                raise InvalidInput(f"source {spec!r}: N in boundary:N must be an integer"
                                   ) from None
            loops = surface.boundary_loops
            if not 0 <= n < len(loops):
                raise InvalidInput(f"source {spec!r}: the surface has {len(loops)} boundary "
                                   f"loop(s), numbered 0..{len(loops) - 1} (longest first)")
            curve = _loop_curve(surface, loops[n], True, spec)
    else:
        p = Path(spec)
        if base is not None and not p.is_absolute():
            p = base / p
        pts = _read_polyline(p, scale)
        pts = _densify(pts, 0.5 * surface.mean_edge_length)
        curve = as_surface_curve(surface, pts, name=f"source curve {p.name}")
    if not boundary or role == "locus":
        return curve
    if width is None:
        raise InvalidInput("a boundary source for evolution needs the strip width")
    return _beside(surface, curve, width, tolerance, spec)


def _beside(surface: Surface, curve: SurfaceCurve, width: float, tolerance: float,
            spec: str) -> SurfaceCurve:
    """The geodesic fitted to the level set at width/2 from a boundary curve, on the side
    where the surface is."""
    solver = DistanceSolver.for_surface(surface)
    band = 1.6 * width + 6.0 * surface.mean_edge_length
    fld = _solve(lambda: solver.from_curve(curve, band=band), surface)
    best: tuple[float, SurfaceCurve, float] | None = None
    for sgn in (1.0, -1.0):
        for lv in fld.isolines(sgn * 0.5 * width):
            if best is None or lv.length > best[0]:
                best = (lv.length, lv, sgn)
    if best is None or best[0] < width:
        raise InvalidInput(f"source {spec!r}: the surface is narrower than half a strip "
                           f"({0.5 * width:g} {surface.units}) beside that boundary; give a "
                           "smaller width or another source")
    _, level, sgn = best
    fitter = _Fitter(surface, fld, sgn * 0.5 * width, width, tolerance, 2.0 * surface.diagonal,
                     40)
    fitted = _fit_curve(surface, fitter, level, max(0.05 * width, 3 * surface.mean_edge_length),
                        200, {"generation": 0, "component": 0, "side": "source"})
    return SurfaceCurve(fitted.points, fitted.faces, fitted.barycentric, fitted.tangents,
                        fitted.normals, fitted.hit_boundary, fitted.breakpoints,
                        {**fitted.meta, "method": "source-beside-boundary", "source": spec})


def _solve(fn: Any, surface: Surface) -> Any:
    """Run a distance solve; a raw solver failure becomes a GeometryError with advice."""
    try:
        return fn()
    except FabkitError:
        raise
    except (ValueError, RuntimeError, ArithmeticError) as exc:
        raise GeometryError(
            f"the geodesic distance solver failed on {surface.name!r} ({exc}); try a mesh "
            "with better-shaped triangles (remesh), a smaller tolerance, another source "
            "(--source) or another pattern method") from None


# ============================================================================ coverage
def uncovered_regions(surface: Surface, curves: list[SurfaceCurve], width: float
                      ) -> list[NDArray[np.int64]]:
    """Edge-connected sets of faces none of whose corners is within half a panel width
    of a curve (``width``, or the curve's ``meta["panel_width"]`` for a filler; a
    curve's free ends do not cover past them), largest area first."""
    d, _ = distance_to_curves(surface, surface.vertices, surface.vertex_normals, curves,
                              width)
    near = np.asarray(d <= 1.0)
    bare = np.asarray(~near[surface.faces].any(axis=1), dtype=bool)
    unc = np.nonzero(bare)[0]
    if unc.size == 0:
        return []
    pos = np.full(surface.n_faces, -1)
    pos[unc] = np.arange(len(unc))
    adj = surface.face_adjacency[unc]
    ok = (adj >= 0) & bare[np.maximum(adj, 0)]
    r = np.repeat(np.arange(len(unc)), 3)[ok.ravel()]
    cc = pos[adj[ok]]
    n, lab = connected_components(coo_matrix((np.ones(len(r)), (r, cc)),
                                             shape=(len(unc), len(unc))), directed=False)
    fa = surface.face_areas[unc]
    area = np.bincount(lab, weights=fa, minlength=n)
    return [unc[lab == j] for j in np.argsort(-area, kind="stable")]


def _aligned_source(surface: Surface, sub: Surface, vmap: NDArray[np.int64],
                    curves: list[SurfaceCurve], width: float, tolerance: float
                    ) -> tuple[SurfaceCurve, int] | None:
    """The next row beside the curves already laid, inside a bare region: the geodesic
    fitted to the level set at one ``width`` from the nearest curves (what the evolution
    itself takes as the next row, §2.2), so the region's strips meet the strips beside
    it instead of starting from the region's middle; and the index of the curve it
    was laid beside. None where the region holds no such level set a width long (a
    band narrower than a strip, a region away from every curve)."""
    from fabkit.geometry.distance import DistanceField
    d, near = distance_to_curves(surface, surface.vertices[vmap],
                                 surface.vertex_normals[vmap], curves, width,
                                 free_ends=False)
    if not np.isfinite(d).all():
        return None
    fld = DistanceField(sub, 0.5 * width * d)
    levels = [lv for lv in fld.isolines(width) if lv.length >= width]
    if not levels:
        return None
    level = max(levels, key=lambda lv: lv.length)
    try:
        fitter = _Fitter(sub, fld, width, width, tolerance, 2.0 * sub.diagonal, 40)
        fitted = _fit_curve(sub, fitter, level, max(0.05 * width, 3 * sub.mean_edge_length),
                            200, {"generation": 0, "component": 0, "side": "source"})
    except (InvalidInput, GeometryError):
        return None
    if fitted.length < width:
        return None
    # the curve it was laid beside: the nearest one at most of its samples
    loc_v = sub.faces[fitted.faces]
    kk = near[loc_v[np.arange(len(loc_v)), np.argmax(fitted.barycentric, axis=1)]]
    kk = kk[kk >= 0]
    if kk.size == 0:
        return None
    src = SurfaceCurve(fitted.points, fitted.faces, fitted.barycentric, fitted.tangents,
                       fitted.normals, fitted.hit_boundary, fitted.breakpoints,
                       {**fitted.meta, "method": "region_source_beside"})
    return src, int(np.bincount(kk).argmax())


def _separator(rows: list[list[int]], fill_rows: list[list[int]], beside: int,
               src_index: int) -> list[list[int]]:
    """Empty rows to put before a region's rows (``alternate``): at least one, so its
    first row is no neighbour of the last row before it, and two where that gives the
    region's source row the parity it needs — a carrying (even) row beside a seam row,
    a seam row beside a carrying one (a region laid from its middle: carrying)."""
    src_row = next((j for j, r in enumerate(fill_rows) if src_index in r), 0)
    if beside >= 0:
        row_of = next(j for j, r in enumerate(rows) if beside in r)
        want = 0 if row_of % 2 == 1 else 1
    else:
        want = 0
    pad = 1 if (len(rows) + 1 + src_row) % 2 == want else 2
    return [[] for _ in range(pad)]


def _region_info(surface: Surface, faces: NDArray[np.int64], reason: str) -> dict[str, Any]:
    fa = surface.face_areas[faces]
    cen = surface.vertices[surface.faces[faces]].mean(1)
    return {"area": float(fa.sum()), "faces": len(faces),
            "centroid": ((cen * fa[:, None]).sum(0) / max(fa.sum(), 1e-300)).tolist(),
            "reason": reason}


def _grow(surface: Surface, faces: NDArray[np.int64], rings: int) -> NDArray[np.int64]:
    mask = np.zeros(surface.n_faces, bool)
    mask[faces] = True
    for _ in range(rings):
        nb = surface.face_adjacency[mask]
        mask[nb[nb >= 0]] = True
    return np.nonzero(mask)[0]


def _region_source(sub: Surface, width: float) -> SurfaceCurve | None:
    """A source geodesic for a bare region, boundary to boundary.

    The surface's default source (through the area centroid along the longest axis)
    when it is at least a width long. On a curved or bent region the centroid lies off
    the surface and its closest point can sit on the boundary, giving a geodesic of
    zero length (the half tunnel's bare flank): then the source runs through the
    region's innermost vertex (farthest from its boundary), along the one of the
    region's two principal axes or their diagonals that gives the longest geodesic.
    None when no geodesic could be traced.
    """
    from scipy.spatial import cKDTree

    from fabkit.patterns import default_source
    from fabkit.patterns.curves import _trace_both
    best: SurfaceCurve | None = None
    try:
        best = default_source(sub)
    except (InvalidInput, GeometryError):
        best = None
    if best is not None and best.length >= width:
        return best
    V = sub.vertices
    bnd = np.asarray(sub.is_boundary_vertex, dtype=bool)
    if not bnd.any() or bnd.all():
        return best
    inner = np.nonzero(~bnd)[0]
    d, _ = cKDTree(V[bnd]).query(V[inner])
    loc = sub.locate(V[inner[int(np.argmax(d))]][None])
    n = np.asarray(sub.normal_at(loc.faces, loc.barycentric))[0]
    w = sub.vertex_areas
    c = (w[:, None] * V).sum(0) / w.sum()
    _, _, vt = np.linalg.svd((V - c) * np.sqrt(w)[:, None], full_matrices=False)
    dirs = np.stack([vt[0], vt[1], vt[0] + vt[1], vt[0] - vt[1]])
    dirs -= (dirs @ n)[:, None] * n
    ok = np.linalg.norm(dirs, axis=1) > 1e-9
    if not ok.any():
        return best
    dirs = dirs[ok] / np.linalg.norm(dirs[ok], axis=1, keepdims=True)
    from fabkit.geometry.curves import Location
    r = np.zeros(len(dirs), dtype=np.int64)
    starts = Location(loc.faces[r], loc.barycentric[r], np.asarray(loc.points)[r],
                      np.asarray(loc.distance)[r])
    for cand in _trace_both(sub, starts, dirs, 2.0 * sub.diagonal):
        if len(cand) >= 2 and (best is None or cand.length > best.length):
            best = SurfaceCurve(cand.points, cand.faces, cand.barycentric, cand.tangents,
                                cand.normals, cand.hit_boundary, cand.breakpoints,
                                {**cand.meta, "method": "region_source"})
    return best


def evolve_covering(surface: Surface, width: float, *, tolerance: float = 0.07,
                    source: SurfaceCurve | None = None, target: float = 0.95,
                    max_rounds: int = 4, max_regions: int = 12,
                    max_curves: int = 500, alternate: bool = False) -> Pattern:
    """Evolution (§2.2) that continues into what the first evolution left bare.

    A bare region's evolution starts from a source geodesic through the region's middle
    (:func:`_region_source`), or with ``alternate`` from the next row beside the curves
    already laid (below).

    Parameters
    ----------
    surface : Surface
    width : float
        Asked distance between curves (model units).
    tolerance : float
        Band of the evolution (relative).
    source : SurfaceCurve, optional
        The first source (default: :func:`fabkit.patterns.default_source`).
    target : float
        Coverage share to reach (default 0.95).
    max_rounds, max_regions : int
        Continuation rounds, and regions tried per round.
    max_curves : int
        Curves at most over all evolutions.
    alternate : bool
        The curves of even rows carry panels that reach the curves beside them
        (tangent-developable panels, two spacings wide). A region's evolution then
        starts from the next row beside the curves already laid (the geodesic fitted to
        the level set one ``width`` from them, in the region: what the evolution itself
        takes as its next row), a seam row beside a carrying one, a carrying row beside
        a seam, and its rows are kept apart from the rows before them by one or two
        empty rows (for that parity); so its panels reach the curve they were laid
        beside instead of stopping half a panel short of it (from the region's middle,
        on the half tunnel at 1.5 m panels: 2 spacings from curve 37, a 925 mm gap).
        A region holding no such row (a band narrower than a strip) starts from its
        middle. Binormal panels (each curve a panel one spacing wide) do not need it:
        there the region's middle covers it as well (half tunnel 0.884 vs 0.880).

    Returns
    -------
    Pattern
        The curves of all evolutions: the first one's rows, then one row group per
        region (``params["rows"]``; a region's source row laid beside curve ``j`` has
        ``meta["beside"] = j``). ``metrics`` are the first evolution's widths plus
        ``coverage``/``gap_area``/``gaps`` over all curves; ``metrics["continuation"]``
        lists each region filled (area, curves, coverage after) and
        ``metrics["uncovered"]`` each region left bare with the reason.

    Raises
    ------
    GeometryError
        The distance solver failed on the first evolution (with what to try).
    InvalidInput
        As :func:`fabkit.patterns.evolve` (width too large, …).
    """
    from fabkit.patterns.patches import sub_surface
    first = _solve(lambda: evolve(surface, source=source, width=width, tolerance=tolerance,
                                  max_curves=max_curves), surface)
    curves = list(first.curves)
    rows = [list(r) for r in first.params["rows"]]
    nws = list(first.neighbour_widths)
    filled: list[dict[str, Any]] = []
    bare: list[dict[str, Any]] = []
    failed: list[tuple[NDArray[np.int64], str]] = []  # regions tried in vain, and why
    tried: set[tuple[int, int]] = set()
    min_area = 0.25 * width * width
    sliver_area = 0.05 * width * width  # a filler strip a quarter width long, w/5 wide
    cov = float(first.metrics["coverage"])
    for rnd in range(max_rounds):
        if cov >= target or len(curves) >= max_curves:
            break
        progress = False
        for reg in uncovered_regions(surface, curves, width)[:max_regions]:
            # a region is tried once; what a fill leaves of it is a new region
            key = (int(reg.min()), len(reg))
            area = float(surface.face_areas[reg].sum())
            if area < sliver_area or key in tried:
                continue
            # a sliver between diverging neighbours (too small for an evolution of its
            # own) takes one filler strip of half the width along its own geodesic
            sliver = area < min_area
            tried.add(key)
            grown = _grow(surface, reg, 1)
            pat = None
            why = ""
            # a full-width strip first; a bare band narrower than that (between the last
            # curve and the boundary) takes a filler strip of half the width
            fill: list[SurfaceCurve] = []
            fill_rows: list[list[int]] = []
            fill_nw: list[Any] = []
            w_fill = width
            beside = -1  # the curve the region's source row was laid beside
            src_sub: SurfaceCurve | None
            try:
                sub, vmap = sub_surface(surface, grown, name=f"{surface.name}-gap")
                aligned = (_aligned_source(surface, sub, vmap, curves, width, tolerance)
                           if alternate and not sliver else None)
                if aligned is not None:
                    src_sub, beside = aligned
                else:
                    src_sub = _region_source(sub, 0.5 * width if sliver else width)
            except (InvalidInput, GeometryError) as exc:
                failed.append((reg, "no strip fits: " + " ".join(str(exc).split())))
                continue
            if sliver:
                if src_sub is not None and src_sub.length >= 0.25 * width:
                    fill, fill_rows, w_fill = [src_sub], [[0]], 0.5 * width
                    fill_nw = [np.full((len(src_sub), 2), np.nan)]
                else:
                    why = ("a sliver between diverging neighbour curves whose own geodesic "
                           "is shorter than a panel's minimum (a quarter width)")
            for w_try in () if sliver else (width, 0.5 * width):
                try:
                    pat = _solve(lambda sub=sub, w_try=w_try, src_sub=src_sub: evolve(
                        sub, source=src_sub, width=w_try, tolerance=tolerance,
                        max_curves=max(2, max_curves - len(curves))), sub)
                    fill, fill_rows = list(pat.curves), pat.params["rows"]
                    fill_nw = list(pat.neighbour_widths)
                    w_fill = w_try
                    break
                except (InvalidInput, GeometryError) as exc:
                    why = " ".join(str(exc).split())
                    one = src_sub is not None and src_sub.length >= 0.25 * width and (
                        "no room for a second curve" in why
                        or (w_try < width and "larger than the surface across" in why))
                    if one:
                        # room for one strip only: the region's own source geodesic,
                        # clipped to the region's boundary by the panels (trim)
                        assert src_sub is not None
                        fill, fill_rows, w_fill = [src_sub], [[0]], w_try
                        fill_nw = [np.full((len(src_sub), 2), np.nan)]
                        break
            if not fill:
                failed.append((reg, f"no strip fits: {why}"))
                continue
            k0 = len(curves)
            i_src = int(pat.params.get("source_index", 0)) if pat is not None else 0
            for i, c in enumerate(fill):
                meta = {**c.meta, "continuation": len(filled) + 1}
                if w_fill < width:
                    meta["panel_width"] = w_fill
                if i == i_src and beside >= 0:
                    meta["beside"] = beside  # laid one width from that curve
                curves.append(SurfaceCurve(c.points, grown[np.asarray(c.faces)],
                                           c.barycentric, c.tangents, c.normals,
                                           c.hit_boundary, c.breakpoints, meta))
            if alternate:
                rows.extend(_separator(rows, fill_rows, beside, i_src))
            rows.extend([[k0 + i for i in r] for r in fill_rows])
            nws.extend(fill_nw)
            filled.append({"round": rnd + 1, "area": area, "curves": len(fill),
                           "width": w_fill,
                           "centroid": _region_info(surface, reg, "")["centroid"]})
            progress = True
        cov_new, _ = _coverage_of(surface, curves, width)
        if filled:
            filled[-1]["coverage_after"] = cov_new
        cov = cov_new
        if not progress:
            break
    metrics = dict(first.metrics)
    if filled:
        m_all, _ = pattern_metrics(surface, curves, width, tolerance)
        for name in ("coverage", "gap_area", "n_gaps", "gaps"):
            metrics[name] = m_all[name]
        metrics["n_curves"] = len(curves)
        metrics["curve_lengths"] = [float(c.length) for c in curves]
    # what stays bare at the end, with the reason of a failed attempt on it (a region
    # tried in vain early may have been filled from a neighbouring one later)
    for reg in uncovered_regions(surface, curves, width):
        area = float(surface.face_areas[reg].sum())
        hits = [(np.intersect1d(reg, f).size, why) for f, why in failed]
        hits = [h for h in hits if h[0] > 0]
        if hits:
            why = max(hits, key=lambda h: h[0])[1]
        elif area < sliver_area:
            why = ("narrower than a strip: a sliver between diverging neighbour curves "
                   "(the surface's Gaussian curvature)")
        elif cov >= target:
            why = (f"not filled: the curves already cover {100 * cov:.1f} % of the surface "
                   f"(target {100 * target:.0f} %)")
        else:
            why = "the continuation found no room for a strip here"
        bare.append(_region_info(surface, reg, why))
    bare.sort(key=lambda b: -b["area"])
    metrics["continuation"] = filled
    metrics["uncovered"] = bare[:20]
    metrics["coverage_target"] = target
    params = {**first.params, "rows": rows, "continuation_rounds": len({f["round"]
                                                                         for f in filled})}
    return Pattern(tuple(curves), params, metrics, tuple(nws), first.breakpoint_paths,
                   surface.units, _fingerprint(surface))


def _coverage_of(surface: Surface, curves: list[SurfaceCurve], width: float
                 ) -> tuple[float, Any]:
    from fabkit.patterns.metrics import _coverage
    return _coverage(surface, curves, width)
