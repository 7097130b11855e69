"""Patterns by parallel transport (paper 1, §2.1, Figs. 3–4): sample a user curve at a
spacing, parallel-transport a vector along it and shoot the geodesic through every sample
in ±V_i; the extremal distance between neighbours then sits near the chosen curve.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import check_positive
from fabkit._util.arrays import unit as _unit
from fabkit.errors import InvalidInput
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.surface import Surface
from fabkit.patterns.curves import _trace_both, as_surface_curve, default_source
from fabkit.patterns.metrics import pattern_metrics
from fabkit.patterns.value import Pattern, _fingerprint

__all__ = ["parallel_transport"]


# ============================================================================ §2.1 transport
def _resample(surface: Surface, curve: SurfaceCurve, spacing: float
              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Points at arc-length multiples of ``spacing`` from the curve's start, and the
    dense polyline (curve points with the samples inserted) to transport along."""
    s = curve.arc_length
    n = math.floor(s[-1] / spacing + 1e-9)
    st = np.arange(n + 1) * spacing
    st = st[st <= s[-1] + 1e-9 * max(1.0, s[-1])]
    P = curve.points
    x = np.stack([np.interp(st, s, P[:, k]) for k in range(3)], 1)
    return st, x


def parallel_transport(surface: Surface, *, width: float,
                       curve: SurfaceCurve | ArrayLike | None = None,
                       angle: float = math.pi / 2, length: float | None = None,
                       offset: float = 0.0) -> Pattern:
    """Geodesics through samples of a curve, directed by parallel transport (§2.1).

    The curve is sampled at ``width`` (the spacing of the geodesics along it); the vector
    V_0 at the first sample makes ``angle`` with the curve tangent (measured in the tangent
    plane, counter-clockwise seen from the front) and is transported along the curve by Fig.
    3 (project onto the next tangent plane, renormalise); the geodesic through each sample
    P_i runs in ±V_i (two rays joined into one curve). The extremal neighbour distance then
    lies near the chosen curve: maximal where K > 0, minimal where K < 0 (Jacobi fields);
    the location of the extremes along every strip is reported in ``metrics["strips"]`` as
    ``s_at_min`` / ``s_at_max``, the arc length from the chosen curve.

    Parameters
    ----------
    surface : Surface
    width : float
        Arc length between samples of the chosen curve, model units, > 0.
    curve : SurfaceCurve or (k, 3) float, optional
        The chosen curve (locus of the extremal distances), on the surface; by default
        :func:`default_source` (the geodesic through the centre along the longest axis).
    angle : float
        Angle of V_0 to the curve tangent, radians (π/2: across the curve).
    length : float, optional
        Length of each ray (default: twice the bounding-box diagonal, i.e. to the
        boundary).
    offset : float
        Arc length of the first sample from the curve's start, in ``[0, width)``.

    Returns
    -------
    Pattern
        ``params["method"] == "parallel_transport"``; every curve's
        ``meta["start_index"]`` is the index of its sample on the chosen curve.
    """
    src = default_source(surface) if curve is None else as_surface_curve(surface, curve)
    spacing = width
    sp = check_positive(width, "width", surface.units)
    if sp >= src.length:
        raise InvalidInput(f"width must be smaller than the length of the chosen curve "
                           f"{src.length:.6g} {surface.units}, got {spacing!r}")
    a = float(angle)
    if not math.isfinite(a):
        raise InvalidInput(f"angle must be a finite number of radians, got {angle!r}")
    if abs(math.sin(a)) < 1e-3:
        raise InvalidInput(f"angle must not be parallel to the curve (sin(angle) ≈ 0), got "
                           f"{angle!r} rad; the geodesics would run along the curve")
    off = check_positive(offset, "offset", surface.units, allow_zero=True)
    if off >= sp:
        raise InvalidInput(f"offset must be in [0, width), got {offset!r}")
    ray_len = 2.0 * surface.diagonal if length is None else check_positive(length, "length")
    st, x = _resample(surface, src, sp)
    s = src.arc_length
    if off:
        st = st + off
        st = st[st <= s[-1]]
        x = np.stack([np.interp(st, s, src.points[:, k]) for k in range(3)], 1)
    # transport along the dense polyline: curve points with the samples merged in
    order = np.argsort(np.concatenate([s, st]), kind="stable")
    dense = np.concatenate([src.points, x])[order]
    is_sample = np.concatenate([np.zeros(len(s), bool), np.ones(len(st), bool)])[order]
    loc0 = surface.locate(x[:1])
    n0 = surface.normal_at(loc0.faces, loc0.barycentric)[0]
    seg = int(np.clip(np.searchsorted(s, st[0], side="right") - 1, 0, len(s) - 2))
    t0 = src.points[seg + 1] - src.points[seg]
    t0 = _unit(t0 - (t0 @ n0) * n0)
    v0 = math.cos(a) * t0 + math.sin(a) * np.cross(n0, t0)
    V = np.asarray(surface.transport_vectors(dense, v0))[is_sample]
    loc = surface.locate(x)
    geos = _trace_both(surface, loc, V, ray_len)
    curves = []
    for i, g in enumerate(geos):
        curves.append(SurfaceCurve(g.points, g.faces, g.barycentric, g.tangents, g.normals,
                                   g.hit_boundary, g.breakpoints,
                                   {**g.meta, "method": "parallel_transport", "sample": i,
                                    "sample_arc_length": float(st[i])}))
    metrics, nw = pattern_metrics(surface, curves, sp)
    # where along each strip are the extremes?
    for k, strip in enumerate(metrics["strips"]):
        c = curves[k]
        w = nw[k][:, 1]
        ok = np.isfinite(w)
        if not ok.any():
            continue
        sarc = c.arc_length - c.arc_length[c.meta["start_index"]]
        strip["s_at_min"] = float(sarc[ok][np.argmin(w[ok])])
        strip["s_at_max"] = float(sarc[ok][np.argmax(w[ok])])
        strip["width_at_curve"] = float(w[c.meta["start_index"]]) \
            if np.isfinite(w[c.meta["start_index"]]) else None
    s_max = [st["s_at_max"] for st in metrics["strips"] if "s_at_max" in st]
    s_min = [st["s_at_min"] for st in metrics["strips"] if "s_at_min" in st]
    if s_max:
        # Jacobi fields: the extreme that sits on the chosen curve is a maximum where the
        # neighbours converge away from it (K > 0) and a minimum where they diverge (K < 0)
        med_max = float(np.median(np.abs(s_max)))
        med_min = float(np.median(np.abs(s_min)))
        metrics["extremum_at_curve"] = "max" if med_max <= med_min else "min"
        metrics["s_at_max_median"] = med_max
        metrics["s_at_min_median"] = med_min
    params = {"method": "parallel_transport", "width": sp, "spacing": sp, "angle": a, "offset": off,
              "ray_length": ray_len, "n_samples": len(curves)}
    return Pattern(tuple(curves), params, metrics, tuple(nw), (), surface.units,
                   _fingerprint(surface))


