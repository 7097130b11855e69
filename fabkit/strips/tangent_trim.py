"""Step 3 of the tangent developables and the panels over what they leave bare: the
seam curves a panel along a curve is trimmed at (:func:`_seam_curves`), the trim of its
rulings there (:func:`_trim`), and the binormal panels of ``fill="binormal"`` over the
stretches where no developable tangent to Φ follows the curve (:func:`_binormal_fills`)
(:func:`fabkit.strips.tangent_developable`)."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from fabkit._util.arrays import unit as _unit
from fabkit.errors import GeometryError
from fabkit.strips.checks import _diagnose
from fabkit.strips.polyline import _alongside, _fill, _line_polyline, _side_of
from fabkit.strips.strip import Strip
from fabkit.strips.trim_opt import TrimPlan

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.curves import SurfaceCurve
    from fabkit.geometry.surface import Surface

#: A ruling that reaches no seam curve is trimmed no farther than this times
#: max(width/2, the seam's median distance) (step 3, :func:`_trim`).
CLIP_UNREACHED = 1.5

#: Under gaps="cut", a ruling reaches its seam curve only within this many half widths
#: across (:func:`_trim`).
WIDE_SIDE = 3.0

#: A bare stretch shorter than this times the width gets no binormal panel (a run
#: screens out panels shorter than a quarter of the width).
FILL_MIN = 0.25


def _seam_curves(cs: list[Any], i: int, p: NDArray[np.float64], B: NDArray[np.float64],
                 candidates: list[int] | None
                 ) -> tuple[dict[float, int], dict[float, float], int | None]:
    """The curves a panel along curve ``i`` (points ``p``, binormals ``B``) is trimmed
    at: by side (+1 left, −1 right) the curve's index and its distance, and a neighbour
    ignored (both on one side) or None. With ``candidates`` (rows) the nearest curve
    alongside on each side, else the curves before and after it in the list."""
    sides: dict[float, int] = {}
    spacing: dict[float, float] = {}
    dropped = None
    if candidates is not None:       # rows: the nearest curve alongside on each side
        for j in candidates:
            sign, h, along = _alongside(p, B, np.asarray(cs[j].points))
            if along and (sign not in sides or h < spacing[sign]):
                sides[sign], spacing[sign] = j, h
    else:                            # the curves before and after it in the list
        for j in (i - 1, i + 1):
            if 0 <= j < len(cs):
                sign, h = _side_of(p, B, np.asarray(cs[j].points))
                if sign in sides:
                    # Both neighbours on one side (curves out of order, or crossing curves of
                    # a pattern on a doubly curved surface): the nearer one trims that side,
                    # the other side is trimmed as if it had no neighbour.
                    far = j if h >= spacing[sign] else sides[sign]
                    warnings.warn(
                        f"curves {sides[sign]} and {j}, both neighbours of curve {i}, lie on the "
                        f"same side of it; its panel ignores curve {far} (give the curves in order "
                        "across the pattern)", RuntimeWarning, stacklevel=5)
                    dropped = far
                    if far == j:
                        continue
                sides[sign], spacing[sign] = j, h
    return sides, spacing, dropped


def _trim(p: NDArray[np.float64], r: NDArray[np.float64], s: NDArray[np.float64],
          cs: list[Any], sides: dict[float, int], spacing: dict[float, float],
          width: float | None, thr: float, i: int, clip: bool = True,
          miss: dict[float, NDArray[np.float64]] | None = None,
          ) -> tuple[dict[float, NDArray[np.float64]], dict[float, NDArray[np.bool_]],
                     dict[float, str]]:
    """Step 3: ruling parameters ``v`` of the trim points on the left (+1) and right (−1).

    At the point of each ruling closest to the neighbour geodesic on that side; where a
    ruling does not reach it (beyond its ends, or passing far from it) ``v`` is
    interpolated along the curve; a side without neighbour is trimmed at ``width/2`` or
    mirrors the other side. With ``miss`` (a dict, filled here): by side with a
    neighbour, how far each ruling passes from it (inf where it does not reach it).
    """
    k = len(p)
    v: dict[float, NDArray[np.float64]] = {}
    has: dict[float, NDArray[np.bool_]] = {}
    trim: dict[float, str] = {}
    reach = None
    if clip and width is not None and sides:
        # a seam curve met farther than WIDE_SIDE half widths across (along the ruling:
        # divided by the sine of its angle to the tangent) is not this panel's seam but
        # a curve beyond a hole of the pattern: such rulings do not reach it (the half
        # tunnel at 500 mm had panels 4-7 m wide, rulings square to the curve, trimmed
        # at a curve two rows away)
        tg = np.gradient(p, axis=0)
        tg /= np.maximum(np.linalg.norm(tg, axis=1), 1e-300)[:, None]
        sn = np.maximum(np.linalg.norm(np.cross(tg, r), axis=1), math.sin(thr))
        reach = WIDE_SIDE * 0.5 * width / sn
    for sign in (1.0, -1.0):
        if sign in sides:
            P = np.asarray(cs[sides[sign]].points, dtype=np.float64)
            vmax = 2.0 * spacing[sign] / math.sin(thr) + 1e-12
            vv, dist, at_end = _line_polyline(p, r, P, sign, vmax)
            ok = np.isfinite(dist) & (dist <= 0.5 * np.abs(vv)) \
                & ~(at_end & (dist > 1e-3 * np.abs(vv)))
            if reach is not None:
                ok &= np.abs(vv) <= reach
            if miss is not None:
                miss[sign] = np.where(ok, dist, np.inf)
            if ok.any():
                v[sign], has[sign], trim[sign] = _fill(s, vv, ok), ok, "neighbour"
                if clip and width is not None:
                    # (not under gaps="fill": its interpolated fans must span the holes,
                    # clipped they left gaps of half the width on the roof)
                    # a ruling that does not reach the seam curve (beyond its end, or
                    # passing far from it) is trimmed no farther than CLIP_UNREACHED ×
                    # the seam's median distance or half the width: holding on the
                    # nearest seam trim ran an edge of a 7 m wide panel end 3 m into the
                    # next panel (2.4 m overlap on libigl's roof at a 10° threshold); a
                    # factor 1 also shortened ordinary rulings (gaps 2.1 → 2.9 % at 0.8 m)
                    lim = CLIP_UNREACHED * max(0.5 * width, spacing[sign])
                    v[sign][~ok] = sign * np.minimum(np.abs(v[sign][~ok]), lim)
                continue
        has[sign] = np.zeros(k, bool)
        if width is not None:
            v[sign], trim[sign] = np.full(k, sign * 0.5 * width), "width"
    for sign in (1.0, -1.0):
        if sign not in v:
            if -sign not in v:
                raise GeometryError(f"curve {i}: no neighbour geodesic is reached by the rulings "
                                    "and no width was given; pass width=...", ids=[i],
                                    kind="curves")
            v[sign], trim[sign] = -v[-sign], "mirror"
    return v, has, trim


def _sub_curve(curve: SurfaceCurve, a: int, b: int) -> Any:
    """Samples ``a:b`` of the guiding curve (it has one sample per ruling)."""
    from fabkit.geometry.curves import SurfaceCurve as _SC
    bp = np.asarray(curve.breakpoints)
    bp = bp[(bp > a) & (bp < b - 1)] - a
    return _SC(curve.points[a:b], curve.faces[a:b], curve.barycentric[a:b],
               curve.tangents[a:b], curve.normals[a:b], curve.hit_boundary, bp,
               dict(curve.meta))


def _binormal_fills(surface: Surface, cs: list[Any], candidates: list[int] | None,
                    guide: Any, got: list[Strip], width: float, where: dict[str, Any]
                    ) -> list[tuple[Strip, TrimPlan]]:
    """Binormal panels (``fill="binormal"``) over the stretches of ``guide`` (a piece of
    curve ``where["curve_index"]``) that its tangent pieces ``got`` leave bare, each one
    sample into the pieces beside it; each side trimmed at its seam curve as the tangent
    pieces' rulings are (the evaluation pairs panels by these seam curves); with each
    its step 3 trims as a :class:`~fabkit.strips.trim_opt.TrimPlan`, for the joint trim
    (:func:`refill`)."""
    from fabkit.strips.binormal import binormal_frame

    k = len(guide.points)
    runs = sorted(tuple(r) for r in got[0].meta["cut"]["rulings"]) if got else []
    holes, a = [], 0
    for r0, r1 in runs:
        if r0 > a:
            holes.append((a, r0))
        a = max(a, r1)
    if a < k:
        holes.append((a, k))
    u = np.asarray(guide.arc_length)
    out = []
    frame = None       # the whole guide's (binormal_frame), for every fill along it
    for a, b in holes:
        a0, b0 = max(a - 1, 0), min(b + 1, k)
        if b0 - a0 < 2 or u[b0 - 1] - u[a0] < FILL_MIN * width:
            continue
        if frame is None:
            frame = binormal_frame(surface, guide)
        sub = guide if (a0, b0) == (0, k) else _sub_curve(guide, a0, b0)
        c = np.asarray(guide.points, dtype=np.float64)[a0:b0]
        B = frame[2][a0:b0]
        st = Strip(c, c + 0.5 * width * B, c - 0.5 * width * B, frame[1][a0:b0],
                   method="binormal", surface=surface, curve=sub,
                   meta={"width": width, "frame": "smooth"})
        # each side trimmed at its seam curve like the tangent pieces (step 3; the
        # curves run width/2 apart only on average: a fill of fixed width left gaps of
        # 45 % of the width on the half tunnel)
        p = np.asarray(st.center)
        r = _unit(np.asarray(st.left) - np.asarray(st.right))
        with warnings.catch_warnings():          # said already, if at all, by the panels
            warnings.simplefilter("ignore", RuntimeWarning)
            sides, spacing, ignored = _seam_curves(cs, where["curve_index"], p, r, candidates)
        v, has, trim = _trim(p, r, u[a0:b0] - u[a0], cs, sides, spacing, width,
                             math.pi / 2, where["curve_index"], True)
        lim = CLIP_UNREACHED * 0.5 * width       # a far seam curve: no farther than this
        v = {sg: np.clip(vv, -lim, lim) for sg, vv in v.items()}  # (refill clips alike)
        plan = TrimPlan(p, r, np.asarray(st.normals), v,
                        {sg: has.get(sg, np.zeros(len(p), bool)) for sg in (1.0, -1.0)},
                        {sg: sides.get(sg) for sg in (1.0, -1.0)},
                        {sg: (np.asarray(cs[sides[sg]].points, dtype=np.float64)
                              if sg in sides else None) for sg in (1.0, -1.0)})
        meta = {**st.meta, **where, "fill": "binormal",
                "span": (float(u[a0]), float(u[b0 - 1])), "guide_length": float(u[-1]),
                "neighbours": {"left": sides.get(1.0), "right": sides.get(-1.0),
                               "ignored": ignored},
                "trim": {"left": trim[1.0], "right": trim[-1.0]}}
        out.append((refill(surface, replace(st, meta=meta), plan, v, width), plan))
    return out


def refill(surface: Surface, fill: Strip, plan: TrimPlan, v: dict[float, NDArray[np.float64]],
           width: float) -> Strip:
    """The binormal fill ``fill`` (its id, normals, curve and meta) with its rulings
    ``plan`` trimmed at ``v`` — step 3's trims, or the joint trim's — no farther than the
    step 3 clip; diagnosed."""
    lim = CLIP_UNREACHED * 0.5 * width
    p, r = plan.center, plan.rulings
    vv = {sg: np.clip(v[sg], -lim, lim) for sg in (1.0, -1.0)}
    return _diagnose(Strip(p, p + vv[1.0][:, None] * r, p + vv[-1.0][:, None] * r,
                           fill.normals, id=fill.id, method=fill.method, surface=surface,
                           curve=fill.curve, meta=fill.meta), surface)


def secant_fill(surface: Surface, fill: Strip, plan: TrimPlan, width: float, kind: str
                ) -> tuple[Strip, TrimPlan]:
    """The binormal fill moved along the surface normals at its curve by the midpoint of
    its signed distances to Φ (:func:`fabkit.strips.placement.secant_offset`), as the
    secant tangent-developable panels beside it are moved along theirs: each ruling
    translated by the same distance (it stays normal to Φ's normal there), so the fill
    cuts Φ as they do and their facing edges meet at the same height over the seam
    curve (unmoved fills beside moved panels overlapped them by up to 2.2 % of the width
    on the igloo); re-trimmed at the plan's trims, ``meta["placement"]`` of ``kind``."""
    from fabkit.strips.placement import secant_offset
    d = secant_offset(surface, fill, plan.normals)
    moved = replace(plan, center=plan.center + d * plan.normals)
    meta = {**fill.meta, "placement": {"kind": kind, "offset": d}}
    return refill(surface, replace(fill, meta=meta), moved, plan.v, width), moved
