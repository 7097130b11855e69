"""How the pattern's curves become the panels' centre lines: the curves of a pattern, its
pieces between breakpoints, and resampling at the ruling spacing."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from fabkit._util.arrays import check_positive
from fabkit._util.arrays import dot as _dot
from fabkit._util.arrays import unit as _unit
from fabkit.errors import InvalidInput
from fabkit.strips.checks import _check_curve

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.curves import SurfaceCurve
    from fabkit.geometry.surface import Surface


#: Most rulings per panel that ``spacing="auto"`` samples (fine meshes).
MAX_AUTO_RULINGS = 400


def _curves_of(curves: Any) -> list[Any]:
    if hasattr(curves, "curves"):  # a Pattern
        curves = curves.curves
    if hasattr(curves, "points") and hasattr(curves, "tangents"):
        return [curves]
    try:
        return list(curves)
    except TypeError:
        raise InvalidInput(f"curves must be a sequence of SurfaceCurves or a Pattern, got "
                           f"{type(curves).__name__}") from None


def _pieces(curve: SurfaceCurve) -> list[SurfaceCurve]:
    """The geodesic pieces of a piecewise geodesic (split at its breakpoints)."""
    bp = np.asarray(curve.breakpoints)
    bp = bp[(bp > 0) & (bp < len(curve) - 1)]
    if not bp.size:
        return [curve]
    from fabkit.geometry.curve_ops import split
    out = []
    parts = split(curve, bp)
    for j, c in enumerate(parts):
        if len(c) < 2 or c.length <= 0:
            continue
        # at a breakpoint the sample's tangent belongs to one side only: give each piece
        # its own, the direction of its end segment (straight inside a face)
        T = np.array(c.tangents)
        N = np.asarray(c.normals)
        P = np.asarray(c.points)
        for end, d in ((0, P[1] - P[0]), (-1, P[-1] - P[-2])):
            if (end == 0 and j > 0) or (end == -1 and j < len(parts) - 1):
                d = d - float(d @ N[end]) * N[end]
                if np.linalg.norm(d) > 0:
                    T[end] = d / np.linalg.norm(d)
        out.append(type(c)(c.points, c.faces, c.barycentric, T, c.normals,
                           hit_boundary=c.hit_boundary, meta=dict(c.meta)))
    return out


def resample_for_panels(surface: Surface, curve: SurfaceCurve, spacing: float) -> SurfaceCurve:
    """The curve resampled at (nearly) uniform arc length ``spacing``.

    Traced geodesics have a sample at every edge crossing, some very close together;
    finite differences along the panel (its Gaussian curvature, the discrete conjugate
    rulings) are cleaner on uniform samples. New points are interpolated on the
    polyline and located on the surface (a point between two samples of a traced
    geodesic is already on it), and get the smooth surface normal there; tangents
    are blended from the two neighbouring samples and made orthogonal to the normal.
    The end points are kept (up to their projection onto the mesh), and so are
    breakpoints: each geodesic piece is resampled on its own.

    Parameters
    ----------
    surface : Surface
    curve : SurfaceCurve
    spacing : float
        Target distance between samples (model units), > 0.

    Returns
    -------
    SurfaceCurve
        With ``meta["resampled"] = spacing``.
    """
    h = check_positive(spacing, "spacing", surface.units)
    _check_curve(curve, "curve")
    pieces = _pieces(curve)
    parts = [_resample_piece(surface, c, h) for c in pieces]
    pts = np.concatenate([parts[0][0]] + [q[0][1:] for q in parts[1:]])
    fa = np.concatenate([parts[0][1]] + [q[1][1:] for q in parts[1:]])
    bary = np.concatenate([parts[0][2]] + [q[2][1:] for q in parts[1:]])
    nrm = np.concatenate([parts[0][3]] + [q[3][1:] for q in parts[1:]])
    tan = np.concatenate([parts[0][4]] + [q[4][1:] for q in parts[1:]])
    bps = np.cumsum([len(q[0]) - 1 for q in parts])[:-1]
    meta = dict(curve.meta)
    meta["resampled"] = h
    return type(curve)(pts, fa, bary, tan, nrm, hit_boundary=curve.hit_boundary,
                       breakpoints=bps.astype(np.int64), meta=meta)


def _resample_piece(surface: Surface, curve: SurfaceCurve, h: float) -> tuple[Any, ...]:
    p = np.asarray(curve.points, dtype=np.float64)
    s = np.asarray(curve.arc_length)
    L = float(s[-1])
    n = max(2, math.ceil(L / h - 1e-9) + 1)
    t = np.linspace(0.0, L, n)
    seg = np.clip(np.searchsorted(s, t, side="right") - 1, 0, len(p) - 2)
    ds = s[seg + 1] - s[seg]
    a = np.where(ds > 0, (t - s[seg]) / np.where(ds > 0, ds, 1.0), 0.0)[:, None]
    loc = surface.locate((1 - a) * p[seg] + a * p[seg + 1])
    pts, fa, bary = np.asarray(loc.points), np.asarray(loc.faces), np.asarray(loc.barycentric)
    nrm = np.asarray(surface.normal_at(fa, bary))
    T = np.asarray(curve.tangents, dtype=np.float64)
    tan = (1 - a) * T[seg] + a * T[seg + 1]
    tan[-1] = T[-1]  # the piece's own end frame (a breakpoint's outgoing side is the next)
    tan = _unit(tan - _dot(tan, nrm)[:, None] * nrm)
    return pts, fa, bary, nrm, tan
