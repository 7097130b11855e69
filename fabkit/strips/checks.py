"""Input checks shared by the panel methods, the Darboux frame of a curve's samples, and
the diagnosis every panel carries in ``meta`` (paper 1 §4: Gaussian curvature, deviation)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from fabkit._util.arrays import check_finite, check_positive
from fabkit._util.arrays import dot as _dot
from fabkit._util.arrays import unit as _unit
from fabkit.errors import InvalidInput
from fabkit.strips.strip import (
    Strip,
    _deviation,
)

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.curves import SurfaceCurve
    from fabkit.geometry.surface import Surface


def _check_curve(curve: Any, name: str) -> None:
    pts = getattr(curve, "points", None)
    if pts is None or not hasattr(curve, "tangents") or not hasattr(curve, "normals"):
        raise InvalidInput(f"{name} must be a SurfaceCurve (points, tangents, normals), "
                           f"got {type(curve).__name__}")
    if len(pts) < 2:
        raise InvalidInput(f"{name} must have at least 2 points, got {len(pts)}; "
                           "trace a longer curve or drop it")
    check_finite(np.asarray(pts), f"{name}.points")
    if not float(np.linalg.norm(np.diff(np.asarray(pts, dtype=np.float64), axis=0),
                                axis=1).sum()) > 0:
        raise InvalidInput(f"{name} has zero length (all {len(pts)} points coincide); "
                           "a panel needs a curve to follow")
    check_finite(np.asarray(curve.tangents), f"{name}.tangents")
    check_finite(np.asarray(curve.normals), f"{name}.normals")


def _frame(curve: SurfaceCurve) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                          NDArray[np.float64]]:
    """Orthonormal Darboux frame (T, N, B = T × N) of a curve's samples."""
    N = _unit(np.asarray(curve.normals, dtype=np.float64))
    T = np.asarray(curve.tangents, dtype=np.float64)
    T = _unit(T - _dot(T, N)[:, None] * N)
    bad = np.linalg.norm(T, axis=1) < 0.5
    if bad.any():
        raise InvalidInput(f"curve tangents at samples {np.nonzero(bad)[0][:10].tolist()} are "
                           "zero or parallel to the surface normal; the Darboux frame is "
                           "undefined there", ids=np.nonzero(bad)[0].tolist())
    return T, N, np.cross(T, N)


def _check_width(width: Any, units: str) -> float:
    return check_positive(width, "width", units)


def _check_threshold(threshold: Any) -> float:
    try:
        t = float(threshold)
    except (TypeError, ValueError):
        raise InvalidInput(f"threshold must be an angle in radians, got {threshold!r}") from None
    if not (math.isfinite(t) and 0.0 < t < math.pi / 2):
        raise InvalidInput(f"threshold must be in (0°, 90°) (given in radians), got {t!r} rad "
                           f"({math.degrees(t):.4g}°); the paper uses 20° = "
                           f"{math.radians(20):.4f} rad")
    return t


def _diagnose(strip: Strip, surface: Surface | None) -> Strip:
    """Fill ``strip.meta`` with Gaussian curvature and deviation (item 4 of the issue)."""
    K = strip.gaussian_curvature()
    Kx = strip.gaussian_extreme()
    strip.meta["gaussian"] = K
    strip.meta["gaussian_extreme"] = Kx
    kmax = float(np.max(np.abs(Kx))) if len(Kx) else 0.0
    strip.meta["abs_gaussian_max"] = kmax
    strip.meta["abs_gaussian_mean"] = float(np.mean(np.abs(K)))
    strip.meta["rho_min"] = 1.0 / math.sqrt(kmax) if kmax > 0 else math.inf
    strip.meta["singular_rulings"] = int(strip.singular_rulings().sum())
    if surface is not None:
        dmax, dmean, omax, ofrac = _deviation(surface, strip)
        strip.meta["deviation_max"] = dmax
        strip.meta["deviation_mean"] = dmean
        strip.meta["overhang_max"] = omax
        strip.meta["overhang_fraction"] = ofrac
    return strip
