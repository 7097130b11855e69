"""Panel surfaces along geodesics (paper 1, "Tiling Freeform Shapes With Straight Panels", §3–§4).

Two ways to turn the curves of a geodesic pattern into ruled panel surfaces
(:class:`fabkit.strips.strip.Strip`):

* :func:`binormal` (§3.2, Fig. 15) — the ruling through ``P(t)`` runs along the
  binormal ``B = T × N`` of the Darboux frame, half the panel width each side.
  Simple and exactly defined; the panel twists with the geodesic torsion
  (K = −τ_g² on the centre line).
* :func:`tangent_developable` (§3.1, Figs. 9–10) — the panel is the developable
  surface circumscribed to the design surface Φ along an even-indexed geodesic:
  rulings conjugate to the tangent, near-tangent rulings replaced by interpolation,
  trimmed at the odd neighbours and globally optimised.

:func:`evaluate` measures what §4 and Figs. 12 and 16 look at: Gaussian curvature
of each panel, deviation from Φ, and gaps / overlaps between neighbouring panels;
it lives in :mod:`fabkit.strips.strip` next to the model and is importable from here
(the Fig. 16 colour map is :func:`fabkit.exporters.plots.plot_strips`).

Examples
--------
>>> import numpy as np
>>> from fabkit.geometry.builtin import cylinder
>>> from fabkit.geometry.curves import SurfaceCurve
>>> s = cylinder(radius=500.0, height=600.0, angle=1.0, resolution=21)
>>> t = np.linspace(-0.3, 0.3, 31)
>>> p = np.stack([500 * np.cos(t), 500 * np.sin(t), 0 * t], 1)
>>> loc = s.locate(p)
>>> c = SurfaceCurve(p, loc.faces, loc.barycentric,
...                  np.stack([-np.sin(t), np.cos(t), 0 * t], 1),
...                  np.stack([np.cos(t), np.sin(t), 0 * t], 1))
>>> strip = binormal(s, c, width=100.0)
>>> bool(np.allclose(strip.widths, 100.0))
True
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import least_squares

from fabkit._util.arrays import check_finite, check_positive
from fabkit._util.arrays import dot as _dot
from fabkit._util.arrays import unit as _unit
from fabkit.errors import GeometryError, InvalidInput
from fabkit.geometry.curvature import DirectionStatus
from fabkit.strips.smoothing import local_polynomial, local_quadratic
from fabkit.strips.strip import (
    ACROSS,
    PanelEvaluation,
    SeamEvaluation,
    Strip,
    StripsEvaluation,
    _deviation,
    evaluate,
)
from fabkit.strips.trim_opt import SparseResiduals, TrimPlan, optimise_trims

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.curves import SurfaceCurve
    from fabkit.geometry.surface import Surface

__all__ = [
    "CONJUGATE",
    "DEFAULT_WEIGHTS",
    "MAX_AUTO_RULINGS",
    "METHODS",
    "OPTIMIZE",
    "PanelEvaluation",
    "SeamEvaluation",
    "StripsEvaluation",
    "binormal",
    "conjugate_rulings",
    "evaluate",
    "resample_for_panels",
    "smooth_conjugate",
    "smooth_frame",
    "strips_from_pattern",
    "tangent_developable",
]

#: Panel-surface methods known to :func:`strips_from_pattern`.
METHODS = ("binormal", "tangent-developable")
#: Sources of the conjugate rulings of step 1 (see :func:`conjugate_rulings`;
#: ``"smooth"`` is :func:`smooth_conjugate`).
CONJUGATE = ("smooth", "discrete", "curvature")

#: Default kernel width of :func:`smooth_conjugate`, in mean edge lengths of the mesh.
CONJUGATE_BANDWIDTH = 2.0

#: Most rulings per panel that ``spacing="auto"`` samples (fine meshes).
MAX_AUTO_RULINGS = 400

#: Default weights of the global optimisation of step 4 (see :func:`tangent_developable`).
DEFAULT_WEIGHTS = {"neighbour": 1.0, "surface": 1.0, "geodesic": 1.0, "smooth": 1.0,
                   "developable": 1.0, "regularise": 0.01, "seam": 1.0}
#: Step-4 modes of :func:`tangent_developable` (``True`` is ``"trim"``).
OPTIMIZE = ("trim", "free")


# ---------------------------------------------------------------------------- helpers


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


# ---------------------------------------------------------------------------- binormal
def smooth_frame(surface: Surface, curve: SurfaceCurve, bandwidth: float | None = None,
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Darboux frame (T, N, B = T × N) of a curve, smoothed along it (robust to jitter).

    On an irregular mesh the surface normal interpolated at the samples of a curve
    (and the tangent of a traced polyline, which turns at every edge) is only accurate
    to first order: its *derivative* along the curve — which is what the twist of a
    binormal panel, K = −τ_g², is made of — carries an O(1) error that does not shrink
    under refinement (the worst ruling of a binormal panel on a jittered cylinder was
    1.8–3× the exact −τ_g²). Here

    1. N is the osculating-jet normal (Cazals & Pouget 2003, second order) interpolated
       at the samples; T is the curve's own tangent;
    2. both are smoothed by local-quadratic regression in arc length with a Gaussian
       kernel of standard deviation ``bandwidth`` (degree 2, so that the rotation of
       the frame is not flattened and the ends are not pulled inwards);
    3. T is made orthogonal to N, and B = T × N.

    Parameters
    ----------
    surface : Surface
    curve : SurfaceCurve
        k ≥ 2 samples.
    bandwidth : float, optional
        Kernel width (model units); default 0.75 × the mesh's mean edge length, which
        averages over a few faces — far below the scale on which a smooth design
        surface's τ_g changes.

    Returns
    -------
    T, N, B : (k, 3) float64
        Unit vectors, right-handed.
    """
    p = np.asarray(curve.points, dtype=np.float64)
    k = len(p)
    T0, N0, _ = _frame(curve)
    if k < 3:
        return _frame(curve)
    h = 0.75 * float(surface.mean_edge_length) if bandwidth is None else check_positive(
        bandwidth, "bandwidth", surface.units)
    at = surface.curvature(estimator="jet").at(curve.faces, curve.barycentric)
    n = np.asarray(at.normals, dtype=np.float64)
    n = np.where((_dot(n, N0) < 0)[:, None], -n, n)       # the curve's side of the surface
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    y = np.concatenate([n, T0], axis=1)
    # a normal fitted at the boundary rests on half a neighbourhood (and on a
    # Loop-subdivided mesh on the boundary-curve rule): samples in faces that touch the
    # boundary count 1/20, so the frame there follows the interior (the roof: |K| at
    # the last rulings of short panels 20-100× the interior's)
    near = np.asarray(surface.is_boundary_vertex)[surface.faces[np.asarray(curve.faces)]]\
        .any(axis=1)
    trust = np.where(near & ~near.all(), 0.05, 1.0)
    sm = np.empty_like(y)
    # a piecewise geodesic keeps its kinks: each piece between breakpoints on its own
    cuts = sorted({0, k, *(int(b) for b in np.asarray(curve.breakpoints).ravel()
                          if 0 < int(b) < k)})
    for a, b in itertools.pairwise(cuts):
        hi = min(b + 1, k)                               # a breakpoint ends one piece
        sm[a:hi] = (local_quadratic(s[a:hi], y[a:hi], h, trust[a:hi])[0] if hi - a >= 3
                    else y[a:hi])
    n_s, t_s = sm[:, :3], sm[:, 3:]
    N = _unit(n_s)
    T = _unit(t_s - _dot(t_s, N)[:, None] * N)
    bad = ~np.all(np.isfinite(T), axis=1) | (np.linalg.norm(T, axis=1) < 0.5)
    T[bad], N[bad] = T0[bad], N0[bad]
    return T, N, np.cross(T, N)


def binormal(surface: Surface, curve: SurfaceCurve, width: float, *, id: str = "S0",
             normals: str = "auto", smooth: bool | float = True) -> Strip:
    """Binormal panel surface of a geodesic (paper 1, §3.2, Fig. 15).

    The ruling through each sample ``P`` runs along ``B = T × N``; its end points
    ``L = P + (w/2)·B`` and ``R = P − (w/2)·B`` are half the panel width away.

    Parameters
    ----------
    surface : Surface
        The design surface Φ (for the deviation diagnostics).
    curve : SurfaceCurve
        The central geodesic with its Darboux frame, k ≥ 2 samples.
    width : float
        Panel width in model units, > 0.
    id : str
        Panel id.
    normals : {"auto", "curve", "smooth"}
        The surface normal N of the frame: the curve's own (``"curve"``), or the smooth
        (interpolated vertex) normal of Φ at the samples (``"smooth"``). ``"auto"`` takes
        the curve's unless they are piecewise-constant face normals
        (``curve.meta["normals"] == "face"``), whose jumps from face to face would
        twist the panel (|K| 100× too large on the roof).
    smooth : bool or float
        ``True`` (default): the Darboux frame is smoothed along the curve
        (:func:`smooth_frame`, bandwidth 0.75 mean edges) so the panel's twist K = −τ_g²
        holds on irregular meshes; a number is the bandwidth (model units); ``False``
        takes the frame of the curve's samples as it is (``normals`` then chooses N).

    Returns
    -------
    Strip
        ``center``, ``left``, ``right`` of shape (k, 3); ``meta`` holds ``gaussian``
        (k,) K at the centre line (= −τ_g² for a geodesic), ``gaussian_extreme``,
        ``abs_gaussian_max``, ``rho_min``, ``deviation_max``, ``deviation_mean``.

    Raises
    ------
    InvalidInput
        ``width`` ≤ 0 or not finite; a curve with fewer than 2 points or a broken frame.
    """
    w = _check_width(width, surface.units)
    _check_curve(curve, "curve")
    if normals not in ("auto", "curve", "smooth"):
        raise InvalidInput(f"normals must be one of auto, curve, smooth, got {normals!r}")
    if normals == "smooth" or (normals == "auto" and curve.meta.get("normals") == "face"):
        n = np.asarray(surface.normal_at(curve.faces, curve.barycentric))
        curve = type(curve)(curve.points, curve.faces, curve.barycentric, curve.tangents, n,
                            hit_boundary=curve.hit_boundary, breakpoints=curve.breakpoints,
                            meta={**curve.meta, "normals": "smooth"})
    if smooth is not False and len(curve.points) >= 3:
        _, N, B = smooth_frame(surface, curve, None if smooth is True else float(smooth))
    else:
        _, N, B = _frame(curve)
    c = np.asarray(curve.points, dtype=np.float64)
    strip = Strip(c, c + 0.5 * w * B, c - 0.5 * w * B, N, id=id, method="binormal",
                  surface=surface, curve=curve, meta={"width": w,
                                                      "frame": "smooth" if smooth is not False
                                                      else "samples"})
    return _diagnose(strip, surface)


# ---------------------------------------------------------------------------- conjugacy
def smooth_conjugate(surface: Surface, curve: SurfaceCurve, bandwidth: float | None = None,
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                                NDArray[np.float64], NDArray[np.bool_]]:
    """Rulings of the tangent developable from a smoothed field of tangent planes.

    The developable circumscribed to Φ along a curve ``c`` is the envelope of the
    tangent planes ``n(s)·(x − c(s)) = 0``; its ruling through ``c(s)`` is their
    characteristic line, direction ``n × n′`` — conjugate to the tangent, since
    ``n′ = −S(T)`` (paper 1, §3.1). That line passes through ``c(s)`` exactly when
    ``n·c′ = 0``, and then ``det(c′, r, r′) = 0``: the ruled surface ``c + v·r`` is
    developable whatever the trim ``v(s)``. On an irregular mesh the normals at the
    samples of a traced polyline are accurate to first order and ``n′`` is noise
    (the discrete rulings of a jittered cylinder were off the generators by 7–11°), so
    here

    1. the curve points and the osculating-jet normals (Cazals & Pouget 2003) at the
       samples are smoothed together by local-quadratic regression in arc length
       (Gaussian kernel of standard deviation ``bandwidth``);
    2. the normal is made orthogonal to the tangent ``t`` of the smoothed curve c̃
       and unit;
    3. the ruling is ``r = n × n′``, oriented so that ``r·B ≥ 0``; ``t`` and ``n′`` are
       the second-order differences over the samples with which the panel's K is
       measured (:meth:`Strip.gaussian_curvature`).

    Samples in faces touching the boundary count 1/20 in the fits (a jet there rests
    on half a neighbourhood), as in :func:`smooth_frame`; a piecewise geodesic is
    smoothed piece by piece.

    Parameters
    ----------
    surface : Surface
    curve : SurfaceCurve
        k ≥ 3 samples.
    bandwidth : float, optional
        Kernel width (model units); default :data:`CONJUGATE_BANDWIDTH` (2) × the mesh's mean
        edge length.

    Returns
    -------
    center : (k, 3) float64
        The smoothed curve ``c̃`` (within O(h²κ) of the samples: the panel's centre line).
    tangents, normals : (k, 3) float64
        ``t`` and ``n`` (unit, ``n·t = 0``).
    rulings : (k, 3) float64
        Unit ``n × n′`` in the plane of ``t`` and ``B = t × n``.
    defined : (k,) bool
        False where ``|n′|`` is below 1e-8 per mean edge (Φ flat along the curve).
    """
    p = np.asarray(curve.points, dtype=np.float64)
    k = len(p)
    h = CONJUGATE_BANDWIDTH * float(surface.mean_edge_length) if bandwidth is None \
        else check_positive(bandwidth, "bandwidth", surface.units)
    _, N0, _ = _frame(curve)
    at = surface.curvature(estimator="jet").at(curve.faces, curve.barycentric)
    n = np.asarray(at.normals, dtype=np.float64)
    n = np.where((_dot(n, N0) < 0)[:, None], -n, n)
    s = _param(curve)
    near = np.asarray(surface.is_boundary_vertex)[surface.faces[np.asarray(curve.faces)]]\
        .any(axis=1)
    trust = np.where(near & ~near.all(), 0.05, 1.0)
    y = np.concatenate([p, n], axis=1)
    val = np.empty_like(y)
    cuts = sorted({0, k, *(int(b) for b in np.asarray(curve.breakpoints).ravel()
                          if 0 < int(b) < k)})
    for a, b in itertools.pairwise(cuts):
        hi = min(b + 1, k)
        val[a:hi] = (local_polynomial(s[a:hi], y[a:hi], h, trust[a:hi], degree=3)[0]
                     if hi - a >= 5 else y[a:hi])
    # The panel's K is measured with second-order differences over the samples
    # (Strip.gaussian_curvature); the tangent and the derivative of the normal are the
    # same differences of the smoothed fields, so that the panel c̃ + v·r is
    # developable to the accuracy of that measurement (the fitted derivatives of the
    # regression differ from the derivatives of its values by O(h²): |K| 100× larger
    # at the ends on the roof of inspired_mesh).
    c, N = val[:, :3], _unit(val[:, 3:])
    u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])
    if np.any(np.diff(u) <= 0):
        u = s
    order: Literal[1, 2] = 2 if k >= 3 else 1
    # A polyline on a faceted mesh dips between its vertices (chord sagitta, h²/8R):
    # its slope along N is noise of O(h/R) that would tilt the tangent plane of the
    # panel (1.4° off the generators on a cylinder). Move the centre along N by
    # δ = −∫ c̃′·N ds (zero mean) so that its tangent lies in the plane ⟂ N.
    slope = _dot(np.gradient(c, u, axis=0, edge_order=order), N)
    delta = np.concatenate([[0.0], np.cumsum(0.5 * (slope[1:] + slope[:-1]) * np.diff(u))])
    delta = -(delta - delta.mean())
    c = c + delta[:, None] * N
    t = np.gradient(c, u, axis=0, edge_order=order)
    t = _unit(t - _dot(t, N)[:, None] * N)
    N1 = np.gradient(N, u, axis=0, edge_order=order)
    r = np.cross(N, N1)
    B = np.cross(t, N)
    rate = np.linalg.norm(N1, axis=1)
    scale = 1.0 / max(float(surface.mean_edge_length), 1e-300)
    defined = (rate > 1e-8 * scale) & (np.linalg.norm(r, axis=1) > 1e-12) \
        & np.all(np.isfinite(r), axis=1)
    r = _unit(np.where(defined[:, None], r, B))
    r = np.where((_dot(r, B) < 0)[:, None], -r, r)
    return c, t, N, r, defined


def conjugate_rulings(surface: Surface, curve: SurfaceCurve, method: str = "discrete",
                      ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Directions conjugate to the curve tangent: the rulings of the tangent developable.

    Parameters
    ----------
    surface : Surface
    curve : SurfaceCurve
    method : {"smooth", "discrete", "curvature"}
        ``"smooth"``: :func:`smooth_conjugate` (characteristic lines of the smoothed
        tangent planes; needs k ≥ 3, else as ``"discrete"``).
        ``"discrete"``: the intersection line of consecutive tangent planes,
        ``r_i = n_{i−1} × n_{i+1}`` (one-sided at the ends), with ``n`` the smooth
        surface normal at the samples — the characteristic line of the envelope of
        tangent planes along the curve, which is conjugate to T (``n × n′ = −N × S(T)``).
        ``"curvature"``: from the shape tensor S of :mod:`fabkit.geometry.curvature`
        (Rusinkiewicz's estimator interpolated at the samples), ``U ∝ N × S(T)``, so
        that ``II(T, U) = 0`` (:func:`fabkit.geometry.curvature.conjugate_direction`).

    Returns
    -------
    rulings : (k, 3) float64
        Unit directions in the tangent plane, oriented so that ``r · B ≥ 0``.
    defined : (k,) bool
        False where the conjugate direction is undefined (S(T) ≈ 0: the surface is
        flat along T); those rulings are filled by interpolation.
    """
    if method not in CONJUGATE:
        raise InvalidInput(f"conjugate must be one of {', '.join(CONJUGATE)}, got {method!r}")
    T, N, B = _frame(curve)
    p = np.asarray(curve.points, dtype=np.float64)
    k = len(p)
    if method == "smooth" and k >= 3:
        _, _, _, r, defined = smooth_conjugate(surface, curve)
        return r, defined
    if method in ("discrete", "smooth"):
        n = np.asarray(surface.normal_at(curve.faces, curve.barycentric))
        lo = np.concatenate([[0], np.arange(k - 2), [k - 2]])
        hi = np.concatenate([[1], np.arange(2, k), [k - 1]])
        r = np.cross(n[lo], n[hi])
        ds = np.linalg.norm(p[hi] - p[lo], axis=1)
        rate = np.linalg.norm(r, axis=1) / np.where(ds > 0, ds, np.inf)  # ≈ |S(T)|
    else:
        at = surface.curvature().at(curve.faces, curve.barycentric)
        conj = at.conjugate(T)
        r = np.nan_to_num(np.asarray(conj.directions, dtype=np.float64))
        rate = np.linalg.norm(np.einsum("kij,kj->ki", at.tensor, T), axis=1)
        rate[np.asarray(conj.status) == DirectionStatus.FLAT] = 0.0
    r = r - _dot(r, N)[:, None] * N
    # flat along T (|S(T)| tiny compared with the mesh's resolution): undefined
    scale = 1.0 / max(float(surface.mean_edge_length), 1e-300)
    defined = (rate > 1e-8 * scale) & (np.linalg.norm(r, axis=1) > 1e-12)
    r = _unit(r)
    r = np.where((_dot(r, B) < 0)[:, None], -r, r)
    return r, defined


# ---------------------------------------------------------------------------- distances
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


def _point_polyline(X: NDArray[np.float64], P: NDArray[np.float64],
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Closest points on a polyline: ``q`` (n, 3), unit segment direction (n, 3), and
    whether ``q`` is inside its segment (not at a polyline vertex)."""
    p0, d = P[:-1], np.diff(P, axis=0)
    m = len(d)
    cc = np.maximum(_dot(d, d), 1e-300)
    q = np.empty_like(X)
    t = np.empty_like(X)
    inside = np.empty(len(X), bool)
    chunk = max(1, 2_000_000 // max(m, 1))
    for s0 in range(0, len(X), chunk):
        x = X[s0:s0 + chunk]
        w = x[:, None, :] - p0[None]
        s = np.clip(np.einsum("nmj,mj->nm", w, d) / cc[None], 0.0, 1.0)
        g = w - s[..., None] * d[None]
        j = np.argmin(np.einsum("nmj,nmj->nm", g, g), axis=1)
        n = np.arange(len(j))
        sj = s[n, j]
        q[s0:s0 + chunk] = p0[j] + sj[:, None] * d[j]
        t[s0:s0 + chunk] = d[j] / np.sqrt(cc[j])[:, None]
        inside[s0:s0 + chunk] = (sj > 0.0) & (sj < 1.0)
    return q, t, inside


def _side_of(p: NDArray[np.float64], B: NDArray[np.float64], P: NDArray[np.float64],
             ) -> tuple[float, float]:
    """Which side (+1 = +B, −1) a neighbour polyline is on, and its median distance."""
    q, _, _ = _point_polyline(p, P)
    off = _dot(q - p, B)
    return (1.0 if float(np.median(off)) >= 0 else -1.0), float(np.median(np.abs(off)))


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


# ---------------------------------------------------------------------------- step 4
class _TrimProblem(SparseResiduals):
    """Least-squares problem of step 4 for one panel: variables A_i, B_i (6k values).

    Residual blocks (all in model length units, multiplied by their weights):

    * ``neighbour`` — ``A_i − q(A_i)`` with q the closest point of the neighbour
      geodesic (its distance field; Jacobian ``I − t tᵀ`` inside a segment); where a
      side has no neighbour, ``A_i − A_i⁰`` (the width trim);
    * ``surface`` — signed distance of points sampled on the segment A_iB_i to Φ
      (Φ's distance field linearised at the closest point: ``n·(P − q)``);
    * ``geodesic`` — the guiding geodesic stays on its ruling at the same place,
      ``c_i − (1−λ_i)A_i − λ_i B_i`` (the panel stays tangent to Φ along s_i);
    * ``smooth`` — second differences of the trim curves;
    * ``developable`` — planarity of each quad A_i B_i B_{i+1} A_{i+1}, the discrete
      developability of the ruled strip (0 keeps the paper's formulation exactly,
      which only "hopes not to lose too much developability");
    * ``regularise`` — a small pull to the start positions.
    """

    def __init__(self, surface: Surface, center: NDArray[np.float64], lam: NDArray[np.float64],
                 nbr: tuple[NDArray[np.float64] | None, NDArray[np.float64] | None],
                 has_nbr: tuple[NDArray[np.bool_], NDArray[np.bool_]],
                 A0: NDArray[np.float64], B0: NDArray[np.float64],
                 weights: dict[str, float]) -> None:
        self.surface = surface
        self.c = center
        self.lam = lam
        self.nbr = nbr
        self.has_nbr = has_nbr
        self.k = k = len(center)
        self.x0 = np.concatenate([A0.ravel(), B0.ravel()])
        self.w = weights
        self.fr = ACROSS
        a = A0[1:] - A0[:-1]
        b = B0[:-1] - A0[:-1]
        n0 = np.linalg.norm(np.cross(a, b), axis=1) * np.maximum(np.linalg.norm(a, axis=1),
                                                                  1e-300)
        wref = float(np.median(np.linalg.norm(B0 - A0, axis=1)))
        self.dev_scale = np.where(n0 > 0, wref / np.where(n0 > 0, n0, 1.0), 0.0)
        self._key: bytes | None = None
        self._val: tuple[NDArray[np.float64], sp.csr_matrix] | None = None
        self.nvar = 6 * k

    # index helpers
    def _ia(self, i: NDArray[np.int64]) -> NDArray[np.int64]:
        return 3 * i

    def _ib(self, i: NDArray[np.int64]) -> NDArray[np.int64]:
        return 3 * self.k + 3 * i

    def evaluate(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], sp.csr_matrix]:
        key = x.tobytes()
        if key == self._key and self._val is not None:
            return self._val
        k = self.k
        A = x[:3 * k].reshape(k, 3)
        B = x[3 * k:].reshape(k, 3)
        idx = np.arange(k)
        res: list[NDArray[np.float64]] = []
        rows: list[NDArray[np.int64]] = []
        cols: list[NDArray[np.int64]] = []
        vals: list[NDArray[np.float64]] = []
        nrow = 0
        eye = np.eye(3)

        def block3(r3: NDArray[np.float64], col_bases: list[NDArray[np.int64]],
                   mats: list[NDArray[np.float64]]) -> None:
            """Add residual rows r3 (n, 3) with 3×3 Jacobian blocks at col_bases."""
            nonlocal nrow
            n = len(r3)
            rb = nrow + 3 * np.arange(n)
            for cb, M in zip(col_bases, mats):
                M = np.broadcast_to(M, (n, 3, 3))
                rows.append(np.broadcast_to(rb[:, None, None] + np.arange(3)[None, :, None],
                                            (n, 3, 3)).ravel())
                cols.append(np.broadcast_to(cb[:, None, None] + np.arange(3)[None, None, :],
                                            (n, 3, 3)).ravel())
                vals.append(M.ravel())
            res.append(r3.ravel())
            nrow += 3 * n

        def block1(r1: NDArray[np.float64], col_bases: list[NDArray[np.int64]],
                   grads: list[NDArray[np.float64]]) -> None:
            """Add scalar residual rows r1 (n,) with 1×3 gradients at col_bases."""
            nonlocal nrow
            n = len(r1)
            rb = nrow + np.arange(n)
            for cb, g in zip(col_bases, grads):
                rows.append(np.repeat(rb, 3))
                cols.append((cb[:, None] + np.arange(3)[None, :]).ravel())
                vals.append(np.asarray(g).reshape(n, 3).ravel())
            res.append(r1)
            nrow += n

        w = self.w
        # neighbour geodesics (distance fields of the single geodesics)
        x0A = self.x0[:3 * k].reshape(k, 3)
        x0B = self.x0[3 * k:].reshape(k, 3)
        for X, X0, P, has, base in ((A, x0A, self.nbr[0], self.has_nbr[0], self._ia(idx)),
                                    (B, x0B, self.nbr[1], self.has_nbr[1], self._ib(idx))):
            if w["neighbour"] <= 0:
                break
            r3 = X - X0
            M = np.broadcast_to(eye, (k, 3, 3)).copy()
            if P is not None and has.any():
                q, t, inside = _point_polyline(X[has], P)
                r3[has] = X[has] - q
                M[has] -= inside[:, None, None] * (t[:, :, None] * t[:, None, :])
            block3(w["neighbour"] * r3, [base], [w["neighbour"] * M])
        # design surface (distance field of Φ, point-to-tangent-plane)
        if w["surface"] > 0:
            f = self.fr
            P = (A[:, None, :] * (1 - f)[None, :, None] + B[:, None, :] * f[None, :, None])
            loc = self.surface.locate(P.reshape(-1, 3))
            nrm = np.asarray(self.surface.face_normals)[loc.faces]
            ws = w["surface"] / math.sqrt(len(f))
            r1 = ws * _dot(nrm, P.reshape(-1, 3) - np.asarray(loc.points))
            ii = np.repeat(idx, len(f))
            ff = np.tile(f, k)
            block1(r1, [self._ia(ii), self._ib(ii)],
                   [ws * (1 - ff)[:, None] * nrm, ws * ff[:, None] * nrm])
        # the guiding geodesic stays on its ruling
        if w["geodesic"] > 0:
            lam = self.lam
            r3 = w["geodesic"] * (self.c - (1 - lam)[:, None] * A - lam[:, None] * B)
            block3(r3, [self._ia(idx), self._ib(idx)],
                   [-w["geodesic"] * (1 - lam)[:, None, None] * eye,
                    -w["geodesic"] * lam[:, None, None] * eye])
        # smooth trim curves
        if w["smooth"] > 0 and k >= 3:
            i = np.arange(1, k - 1)
            for X, off in ((A, 0), (B, 3 * k)):
                r3 = w["smooth"] * (X[i - 1] - 2 * X[i] + X[i + 1])
                block3(r3, [off + 3 * (i - 1), off + 3 * i, off + 3 * (i + 1)],
                       [w["smooth"] * eye, -2 * w["smooth"] * eye, w["smooth"] * eye])
        # developability: planar quads A_i B_i B_{i+1} A_{i+1}
        if w["developable"] > 0 and k >= 2:
            i = np.arange(k - 1)
            a = A[i + 1] - A[i]
            b = B[i] - A[i]
            c = B[i + 1] - A[i]
            bxc, cxa, axb = np.cross(b, c), np.cross(c, a), np.cross(a, b)
            sc = (w["developable"] * self.dev_scale)[:, None]
            r1 = sc[:, 0] * _dot(a, bxc)
            block1(r1, [self._ia(i), self._ia(i + 1), self._ib(i), self._ib(i + 1)],
                   [-sc * (bxc + cxa + axb), sc * bxc, sc * cxa, sc * axb])
        if w["regularise"] > 0:
            r = w["regularise"] * (x - self.x0)
            rows.append(nrow + np.arange(self.nvar))
            cols.append(np.arange(self.nvar))
            vals.append(np.full(self.nvar, w["regularise"]))
            res.append(r)
            nrow += self.nvar
        return self._store(key, res, rows, cols, vals, nrow)


def _check_weights(weights: dict[str, float] | None) -> dict[str, float]:
    out = dict(DEFAULT_WEIGHTS)
    for key, val in (weights or {}).items():
        if key not in DEFAULT_WEIGHTS:
            raise InvalidInput(f"unknown optimisation weight {key!r}; known weights: "
                               f"{', '.join(DEFAULT_WEIGHTS)}")
        out[key] = check_positive(val, f"weights[{key!r}]", allow_zero=True)
    return out


# ---------------------------------------------------------------------------- tangent developable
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


def tangent_developable(surface: Surface, curves: Any, width: float | None = None,
                        threshold: float = math.radians(20.0), *, conjugate: str = "smooth",
                        optimize: bool | str = True, weights: dict[str, float] | None = None,
                        max_nfev: int = 50, spacing: float | str | None = "auto",
                        split_at_breakpoints: bool = True) -> list[Strip]:
    """Developable panels circumscribed to Φ along the even geodesics (paper 1, §3.1).

    The four steps of the paper, for each geodesic ``s_i`` with even ``i``:

    1. rulings ``U_i(x)`` conjugate to the tangent ``T_i(x)`` (see
       :func:`conjugate_rulings`) — the tangent developable Ψ_i, tangent to Φ along s_i;
    2. rulings enclosing less than ``threshold`` with ``T_i`` (or undefined, where Φ is
       flat along T) are deleted and the holes filled by interpolating the ruling angle
       in the (T, B) plane over arc length;
    3. each ruling is trimmed at the points ``A_i(x)``, ``B_i(x)`` closest to the
       neighbour geodesics ``s_{i−1}``, ``s_{i+1}`` (line-to-polyline closest points);
       a side without a neighbour is trimmed at ``width/2`` from the curve, or, with
       ``width=None``, mirrors the other side;
    4. the trim points are optimised globally (:func:`scipy.optimize.least_squares`,
       sparse Jacobian) so that the trim curves are smooth, on the neighbour geodesics
       and meet their neighbours' (``optimize="trim"``, all panels in one problem,
       rulings kept); or ``A_i``, ``B_i`` per panel, also pulling the ruling segments
       onto Φ (``optimize="free"``, the paper's formulation, :class:`_TrimProblem`);
       developability is reported before and after.

    With ``conjugate="smooth"`` (default) step 1 takes the characteristic lines of the
    smoothed tangent planes along the smoothed curve (:func:`smooth_conjugate`): the
    panel is developable by construction wherever no ruling had to be deleted, on
    irregular meshes too.

    Beyond the paper: rulings that cross their neighbours inside the trimmed panel
    (``Strip.singular_rulings``) are deleted and filled like the near-tangent ones
    (up to six rounds); where the filled fan still turns too fast its turning rate is
    limited so the edge of regression stays off the panel (``rate_limited_rulings``,
    those rulings are then only nearly conjugate); step 4 keeps the quads planar
    (weight ``developable``; 0 is the paper's formulation), and an optimum that would
    fold rulings over each other is retried with a stronger pull to the start, or not
    taken.

    Parameters
    ----------
    surface : Surface
        The design surface Φ.
    curves : sequence of SurfaceCurve, or a Pattern (its ``.curves``)
        The geodesics ``s_0, s_1, …`` in order across the pattern (neighbours adjacent).
    width : float, optional
        Panel width (model units) used where a curve has no neighbour on a side.
        Required for a single curve.
    threshold : float
        Radians in (0, π/2); the paper's 20° by default.
    conjugate : {"smooth", "discrete", "curvature"}
        How step 1 gets conjugate directions (see :func:`conjugate_rulings`).
    optimize : bool or {"trim", "free"}
        Step 4. ``True`` / ``"trim"`` (default): the trims of all panels together, their
        rulings kept (:func:`fabkit.strips.trim_opt.optimise_trims`: on the neighbour
        geodesics, facing edges meeting across shared seams, smooth), so the panels stay
        as developable as steps 1–3 made them; ``"free"``: the paper's per-panel
        optimisation of ``A_i``, ``B_i`` (:class:`_TrimProblem`, which also pulls the
        rulings onto Φ but puts |K| back up 30–70× on irregular meshes); ``False``: the
        trimmed tangent developables of step 3.
    weights : dict, optional
        Weights of step 4 (keys of :data:`DEFAULT_WEIGHTS`).
    max_nfev : int
        Evaluation budget of the optimiser (it stops earlier at 1e-6 relative change).
    spacing : float, "auto" or None
        Resample each panel's guiding curve at this arc-length step first
        (:func:`resample_for_panels`): traced geodesics have a sample at every edge crossing, and
        finite differences over very close samples make the panel's measured K noisy.
        ``"auto"`` is half the mean edge length of ``surface`` (at most
        :data:`MAX_AUTO_RULINGS` rulings per panel); ``None`` keeps the samples as given.
    split_at_breakpoints : bool
        A piecewise geodesic (``curve.breakpoints``, e.g. from the evolution method)
        gets one panel per geodesic piece: at a breakpoint the tangent, and with it the
        conjugate rulings, jump, and a panel across it would not unfold straight.

    Returns
    -------
    list of Strip
        One panel per even-indexed curve ``s_0, s_2, s_4, …`` (per geodesic piece of
        it with ``split_at_breakpoints``) in that order (ids ``S0, S1, …``;
        ``meta["curve_index"]`` is the curve's index ``i``, ``meta["piece"]`` the
        piece). Each panel
        covers the band between its odd neighbours, so the odd curves carry no panel:
        they are the seams where neighbouring panels meet. ``meta`` also holds
        ``gaussian``/``abs_gaussian_max`` (after step 4), ``developability`` (before /
        after), ``deleted_rulings``, ``trim`` per side, ``fit`` (``neighbour_distance_max``
        and ``deviation_max`` before and after step 4), ``deviation_max``/``deviation_mean``
        of the final panel and the optimiser's report (``optimization``).

    Raises
    ------
    InvalidInput
        ``width`` ≤ 0, ``threshold`` outside (0°, 90°), a curve with < 2 points, no
        curves, a single curve without ``width``, unknown ``conjugate`` or weights.
    GeometryError
        Both neighbours of a curve lie on the same side of it (curves out of order).
    """
    cs = _curves_of(curves)
    if not cs:
        raise InvalidInput("curves must hold at least one curve, got none")
    for j, c in enumerate(cs):
        _check_curve(c, f"curves[{j}]")
    thr = _check_threshold(threshold)
    w = None if width is None else _check_width(width, surface.units)
    if conjugate not in CONJUGATE:
        raise InvalidInput(f"conjugate must be one of {', '.join(CONJUGATE)}, got {conjugate!r}")
    wts = _check_weights(weights)
    auto = isinstance(spacing, str)
    if auto:
        if spacing != "auto":
            raise InvalidInput(f"spacing must be a length > 0, 'auto' or None, got {spacing!r}")
        spacing = 0.5 * float(surface.mean_edge_length)
    h = None if spacing is None else check_positive(spacing, "spacing", surface.units)
    if len(cs) == 1 and w is None:
        raise InvalidInput("width is needed for a single curve (it has no neighbours to trim "
                           "at); pass width=... in model units")
    nfev = int(max_nfev)
    if nfev < 1:
        raise InvalidInput(f"max_nfev must be >= 1, got {max_nfev!r}")
    mode = _check_optimize(optimize)
    out: list[Strip] = []
    plans: list[TrimPlan] = []
    for i in range(0, len(cs), 2):
        pieces = _pieces(cs[i]) if split_at_breakpoints else [cs[i]]
        for j, piece in enumerate(pieces):
            hp = max(h, piece.length / MAX_AUTO_RULINGS) if (h is not None and auto) else h
            guide = resample_for_panels(surface, piece, hp) if hp is not None else piece
            st, plan = _tangent_developable_one(surface, cs, i, guide, w, thr, conjugate, mode,
                                                wts, nfev, f"S{len(out)}")
            st.meta["piece"] = j
            out.append(st)
            plans.append(plan)
    if mode == "trim":
        trims, report = optimise_trims(plans, wts, nfev)
        out = [_retrimmed(surface, st, pl, v, report) for st, pl, v in zip(out, plans, trims)]
    for st in out:
        st.meta.pop("_has", None)
        st.meta.pop("_nb", None)
    return out


def _check_optimize(optimize: Any) -> str | None:
    if optimize is True:
        return "trim"
    if optimize is False or optimize is None:
        return None
    if optimize in OPTIMIZE:
        return str(optimize)
    raise InvalidInput(f"optimize must be True, False or one of {', '.join(OPTIMIZE)}, got "
                       f"{optimize!r}")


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


def _tangent_developable_one(surface: Surface, cs: list[Any], i: int, curve: SurfaceCurve,
                             width: float | None, thr: float, conjugate: str,
                             optimize: str | None, weights: dict[str, float], max_nfev: int,
                             sid: str) -> tuple[Strip, TrimPlan]:
    T, N, B = _frame(curve)
    p = np.asarray(curve.points, dtype=np.float64)
    k = len(p)
    s = _param(curve)
    # step 1: conjugate rulings
    if conjugate == "smooth" and k >= 3:
        # the panel is tangent to the smoothed planes along the smoothed curve, which
        # lies on each ruling: developable by construction (see smooth_conjugate)
        p, T, N, r, defined = smooth_conjugate(surface, curve)
        B = np.cross(T, N)
    else:
        r, defined = conjugate_rulings(surface, curve, conjugate)
    # step 2: delete near-tangent rulings, interpolate the angle in the (T, B) plane
    theta = np.arctan2(_dot(r, B), _dot(r, T))  # in [0, π] since r·B ≥ 0
    enclosed = np.minimum(theta, np.pi - theta)
    keep = defined & (enclosed >= thr)
    n_threshold = int((~keep).sum())
    # step 3: trim at the neighbours
    sides: dict[float, int] = {}
    spacing: dict[float, float] = {}
    for j in (i - 1, i + 1):
        if 0 <= j < len(cs):
            sign, h = _side_of(p, B, np.asarray(cs[j].points))
            if sign in sides:
                raise GeometryError(
                    f"curves {sides[sign]} and {j}, both neighbours of curve {i}, lie on the same "
                    f"side of it; give the curves in order across the pattern", ids=[i, j],
                    kind="curves")
            sides[sign], spacing[sign] = j, h
    # Rulings that still cross their neighbours inside the trimmed panel (an edge of
    # regression through it, the "weird" rulings of §3.1) are deleted and filled too.
    n_singular = 0
    for _ in range(6):
        theta_f = _fill(s, theta, keep) if keep.any() else np.full(k, np.pi / 2)
        r = np.cos(theta_f)[:, None] * T + np.sin(theta_f)[:, None] * B
        v, has, trim = _trim(p, r, s, cs, sides, spacing, width, thr, i)
        sing = Strip(p, p + v[1.0][:, None] * r, p + v[-1.0][:, None] * r, N,
                     id=sid).singular_rulings() & keep
        if not sing.any() or int((keep & ~sing).sum()) < 2:
            break
        keep &= ~sing
        n_singular += int(sing.sum())
    # Still folding (a fan of filled rulings turning too fast): limit the turning rate
    # so that the edge of regression stays outside the trimmed panel.
    n_limited = 0
    for alpha in (0.9, 0.7, 0.5):
        sing = Strip(p, p + v[1.0][:, None] * r, p + v[-1.0][:, None] * r, N,
                     id=sid).singular_rulings()
        if not sing.any():
            break
        limited = _limit_turning(s, theta_f, v[1.0], v[-1.0], alpha)
        n_limited = int(np.sum(np.abs(limited - theta_f) > 1e-12))
        theta_f = limited
        r = np.cos(theta_f)[:, None] * T + np.sin(theta_f)[:, None] * B
        v, has, trim = _trim(p, r, s, cs, sides, spacing, width, thr, i)
    A0 = p + v[1.0][:, None] * r
    B0 = p + v[-1.0][:, None] * r
    lam = v[1.0] / (v[1.0] - v[-1.0])
    before = Strip(p, A0, B0, N, id=sid)
    Kb = np.abs(before.gaussian_extreme())
    meta: dict[str, Any] = {
        "curve_index": i, "width": width, "threshold": thr, "conjugate": conjugate,
        "neighbours": {"left": sides.get(1.0), "right": sides.get(-1.0)},
        "trim": {"left": trim[1.0], "right": trim[-1.0]},
        "deleted_rulings": int((~keep).sum()), "deleted_mask": ~keep,
        "deleted_by_threshold": n_threshold, "deleted_singular": n_singular,
        "rate_limited_rulings": n_limited,
    }
    nb = (np.asarray(cs[sides[1.0]].points) if 1.0 in sides else None,
          np.asarray(cs[sides[-1.0]].points) if -1.0 in sides else None)
    fit_before = {"neighbour_distance_max": _nbr_dist(A0, B0, nb, has),
                  "deviation_max": _deviation(surface, before)[0]}
    A, Bt = A0, B0
    # Where rulings were deleted (near-tangent, undefined or folding) or rate-limited,
    # the filled fan is no longer developable: that panel gets the paper's free step 4
    # (its quads made planar) before the joint trim, which then keeps its new rulings.
    filled = bool((~keep).any() or n_limited > 0)
    meta["free_step"] = optimize == "free" or (optimize == "trim" and filled)
    if meta["free_step"]:
        # If the optimum folds rulings over each other where the start did not, retry
        # with a stronger pull to the start; keep the start if that does not help.
        n0 = int(before.singular_rulings().sum())
        wts = dict(weights)
        for attempt in range(3):
            prob = _TrimProblem(surface, p, lam, nb, (has[1.0], has[-1.0]), A0, B0, wts)
            sol = least_squares(prob.fun, prob.x0, jac=prob.jac, method="trf",
                                tr_solver="lsmr", x_scale=1.0, max_nfev=max_nfev, ftol=1e-6,
                                xtol=1e-8, gtol=1e-8)
            A = sol.x[:3 * k].reshape(k, 3)
            Bt = sol.x[3 * k:].reshape(k, 3)
            r0 = prob.fun(prob.x0)
            meta["optimization"] = {
                "success": bool(sol.success), "status": int(sol.status),
                "nfev": int(sol.nfev), "cost_initial": float(0.5 * r0 @ r0),
                "cost_final": float(sol.cost), "message": str(sol.message), "weights": wts,
                "attempts": attempt + 1, "kept_start": False}
            if int(Strip(p, A, Bt, N).singular_rulings().sum()) <= n0:
                break
            wts = {**wts, "regularise": max(10 * wts["regularise"], 0.1)}
        else:
            A, Bt = A0, B0
            meta["optimization"]["kept_start"] = True
    if optimize == "trim" and meta["free_step"]:
        meta["optimization_free"] = meta.pop("optimization")
        rr = _unit(A - Bt)
        q = Bt + _dot(p - Bt, rr)[:, None] * rr       # the curve point on each new ruling
        plan = TrimPlan(q, rr, N, {1.0: _dot(A - q, rr), -1.0: _dot(Bt - q, rr)}, has,
                        {1.0: sides.get(1.0), -1.0: sides.get(-1.0)}, {1.0: nb[0], -1.0: nb[1]})
    else:
        plan = TrimPlan(p, r, N, v, has, {1.0: sides.get(1.0), -1.0: sides.get(-1.0)},
                        {1.0: nb[0], -1.0: nb[1]})
    strip = Strip(p, A, Bt, N, id=sid, method="tangent-developable", surface=surface,
                  curve=curve, meta=meta)
    _diagnose(strip, surface)
    Ka = np.abs(strip.gaussian_extreme())
    meta["developability"] = {
        "before": {"abs_gaussian_max": float(Kb.max()), "abs_gaussian_mean": float(Kb.mean())},
        "after": {"abs_gaussian_max": float(Ka.max()), "abs_gaussian_mean": float(Ka.mean())}}
    meta["fit"] = {"before": fit_before,
                   "after": {"neighbour_distance_max": _nbr_dist(A, Bt, nb, has),
                             "deviation_max": strip.meta["deviation_max"]}}
    meta["_has"], meta["_nb"] = has, nb
    return strip, plan


def _retrimmed(surface: Surface, st: Strip, plan: TrimPlan, v: dict[float, Any],
               report: dict[str, Any]) -> Strip:
    """The panel with the trims of the joint step 4 (same rulings)."""
    meta = {key: val for key, val in st.meta.items() if not key.startswith("_")}
    has, nb = st.meta["_has"], st.meta["_nb"]
    p, r = plan.center, plan.rulings
    A, Bt = p + v[1.0][:, None] * r, p + v[-1.0][:, None] * r
    out = Strip(p, A, Bt, plan.normals, id=st.id, method=st.method, surface=surface,
                curve=st.curve, meta=meta)
    _diagnose(out, surface)
    Ka = np.abs(out.gaussian_extreme())
    meta["developability"]["after"] = {"abs_gaussian_max": float(Ka.max()),
                                       "abs_gaussian_mean": float(Ka.mean())}
    meta["fit"]["after"] = {"neighbour_distance_max": _nbr_dist(A, Bt, nb, has),
                            "deviation_max": out.meta["deviation_max"]}
    meta["optimization"] = report
    return out


def _limit_turning(s: NDArray[np.float64], theta: NDArray[np.float64],
                   v_left: NDArray[np.float64], v_right: NDArray[np.float64],
                   alpha: float) -> NDArray[np.float64]:
    """Rate-limit the ruling angle θ(s) in the (T, B) frame so rulings do not cross.

    For rulings ``r = cos θ T + sin θ B`` along a geodesic, the normal component of
    ``x_s × x_v`` is ``v θ′ − sin θ``: the panel is regular over ``v ∈ [v_right,
    v_left]`` while ``−sin θ / |v_right| < θ′ < sin θ / v_left``. A forward and a
    backward pass clamp each step to ``alpha`` times those bounds.
    """
    th = np.array(theta, dtype=np.float64)
    ds = np.diff(s)
    up = alpha / np.maximum(np.abs(v_left), 1e-300)
    dn = alpha / np.maximum(np.abs(v_right), 1e-300)
    for i in range(len(th) - 1):  # forward: θ_{i+1} − θ_i within the bounds at i
        sn = max(math.sin(th[i]), 1e-6) * ds[i]
        th[i + 1] = min(max(th[i + 1], th[i] - dn[i] * sn), th[i] + up[i] * sn)
    for i in range(len(th) - 2, -1, -1):  # backward: the same bounds at i + 1
        sn = max(math.sin(th[i + 1]), 1e-6) * ds[i]
        th[i] = min(max(th[i], th[i + 1] - up[i + 1] * sn), th[i + 1] + dn[i + 1] * sn)
    return np.clip(th, 1e-3, np.pi - 1e-3)


def _trim(p: NDArray[np.float64], r: NDArray[np.float64], s: NDArray[np.float64],
          cs: list[Any], sides: dict[float, int], spacing: dict[float, float],
          width: float | None, thr: float, i: int,
          ) -> tuple[dict[float, NDArray[np.float64]], dict[float, NDArray[np.bool_]],
                     dict[float, str]]:
    """Step 3: ruling parameters ``v`` of the trim points on the left (+1) and right (−1).

    At the point of each ruling closest to the neighbour geodesic on that side; where a
    ruling does not reach it (beyond its ends, or passing far from it) ``v`` is
    interpolated along the curve; a side without neighbour is trimmed at ``width/2`` or
    mirrors the other side.
    """
    k = len(p)
    v: dict[float, NDArray[np.float64]] = {}
    has: dict[float, NDArray[np.bool_]] = {}
    trim: dict[float, str] = {}
    for sign in (1.0, -1.0):
        if sign in sides:
            P = np.asarray(cs[sides[sign]].points, dtype=np.float64)
            vmax = 2.0 * spacing[sign] / math.sin(thr) + 1e-12
            vv, dist, at_end = _line_polyline(p, r, P, sign, vmax)
            ok = np.isfinite(dist) & (dist <= 0.5 * np.abs(vv)) \
                & ~(at_end & (dist > 1e-3 * np.abs(vv)))
            if ok.any():
                v[sign], has[sign], trim[sign] = _fill(s, vv, ok), ok, "neighbour"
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


def _nbr_dist(A: NDArray[np.float64], B: NDArray[np.float64],
              nb: tuple[NDArray[np.float64] | None, NDArray[np.float64] | None],
              has: dict[float, NDArray[np.bool_]]) -> float:
    out = 0.0
    for X, P, m in ((A, nb[0], has[1.0]), (B, nb[1], has[-1.0])):
        if P is not None and m.any():
            q, _, _ = _point_polyline(X[m], P)
            out = max(out, float(np.linalg.norm(X[m] - q, axis=1).max()))
    return out


# ---------------------------------------------------------------------------- resampling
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


# ---------------------------------------------------------------------------- convenience
def strips_from_pattern(surface: Surface, curves: Any, width: float | None = None,
                        method: str = "binormal", **kw: Any) -> list[Strip]:
    """Panel surfaces for the curves of a pattern (what the CLI calls).

    Parameters
    ----------
    surface : Surface
    curves : sequence of SurfaceCurve or a Pattern (its ``.curves``)
        In order across the pattern.
    width : float, optional
        Panel width (model units); by default the width the Pattern was made for
        (``pattern.params["width"]``). Required for ``"binormal"``; for
        ``"tangent-developable"`` it trims sides without a neighbour.
    method : {"binormal", "tangent-developable"}
    **kw
        Passed on to :func:`tangent_developable` (``threshold``, ``conjugate``,
        ``spacing``, …); for ``"binormal"`` only ``spacing`` (resample the curves first
        with :func:`resample_for_panels`, default: as given).

    Returns
    -------
    list of Strip
        Ids ``S0, S1, …`` in order: one per curve for ``"binormal"``, one per
        even-indexed curve for ``"tangent-developable"`` (see there); a piecewise
        geodesic gives one panel per piece unless ``split_at_breakpoints=False``.
        ``meta["curve_index"]`` and ``meta["piece"]`` say where each panel came from.
    """
    if method not in METHODS:
        raise InvalidInput(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if width is None:
        params = getattr(curves, "params", None)
        if isinstance(params, dict) and params.get("width") is not None:
            width = float(params["width"])
    cs = _curves_of(curves)
    if not cs:
        raise InvalidInput("curves must hold at least one curve, got none")
    for j, c in enumerate(cs):
        _check_curve(c, f"curves[{j}]")
    if method == "binormal":
        spacing = kw.pop("spacing", None)
        split_bp = bool(kw.pop("split_at_breakpoints", True))
        if kw:
            raise InvalidInput(f"method 'binormal' takes no options {sorted(kw)}; only "
                               "spacing and split_at_breakpoints")
        if width is None:
            raise InvalidInput("width is needed for method 'binormal'; pass width=... in "
                               "model units")
        out: list[Strip] = []
        for i, c in enumerate(cs):
            for j, piece in enumerate(_pieces(c) if split_bp else [c]):
                guide = (resample_for_panels(surface, piece, spacing) if spacing is not None
                         else piece)
                st = binormal(surface, guide, width, id=f"S{len(out)}")
                st.meta.update(curve_index=i, piece=j)
                out.append(st)
        return out
    return tangent_developable(surface, cs, width, **kw)
