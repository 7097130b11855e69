"""Binormal panels (paper 1 §3.2, Fig. 15): the ruling through ``P(t)`` runs along the
binormal ``B = T × N`` of the (smoothed) Darboux frame, half the panel width each side.
The panel twists with the geodesic torsion (K = −τ_g² on the centre line)."""

from __future__ import annotations

import itertools
import math
import warnings
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from fabkit._util.arrays import check_positive
from fabkit._util.arrays import dot as _dot
from fabkit._util.arrays import unit as _unit
from fabkit.errors import InvalidInput
from fabkit.geometry.curvature import jet_normal_spacing, jet_normals_at
from fabkit.strips.checks import _check_curve, _check_width, _diagnose, _frame
from fabkit.strips.smoothing import local_quadratic
from fabkit.strips.strip import (
    Strip,
)

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.curves import SurfaceCurve
    from fabkit.geometry.surface import Surface


#: Weight of frame samples in faces that touch the mesh boundary (see smooth_frame).
_BOUNDARY_TRUST = 0.05

#: Turn of the surface normal per mean edge (radians: spacing × largest |κ| along the
#: curve) above which the mesh is too coarse for the twist of a binormal panel. Measured
#: on jittered cylinders, spheres and paraboloids (n = 9-13, seeds 1, 5; as given and
#: refined 1-2 times) and the Rhino hypar: worst ruling within 5.8 % of −τ_g² up to
#: 0.19 rad, 9.6 % at 0.22 rad (the cylinder at n = 11), 12-30 % at the ends at
#: 0.28 rad (n = 9).
COARSE_TURN = 0.23


def _warn_if_coarse(surface: Surface, curve: SurfaceCurve) -> None:
    """Warn (once per surface) where the mesh is too coarse for an honest twist."""
    if surface.__dict__.get("_cache_binormal_coarse_warned"):
        return
    cv = surface.curvature(estimator="jet")
    corners = surface.faces[np.asarray(curve.faces)].ravel()
    kk = np.maximum(np.abs(cv.k1[corners]), np.abs(cv.k2[corners]))
    kmax = float(np.nanmax(kk)) if np.isfinite(kk).any() else 0.0
    h = jet_normal_spacing(surface)
    turn = h * kmax
    if turn > COARSE_TURN:
        surface.__dict__["_cache_binormal_coarse_warned"] = True
        u = surface.units
        warnings.warn(
            f"{surface.name}: mesh too coarse for the twist of binormal panels: the normal "
            f"turns {turn:.2f} rad ({math.degrees(turn):.0f}°) per mean edge (edge "
            f"{h:.3g} {u} × curvature {kmax:.3g} /{u}), more than {COARSE_TURN} rad; the "
            f"panels' K = −τ_g² can be 10-30 % off near the mesh boundary (within 10 % "
            f"up to {COARSE_TURN} rad). Remesh the design in the modeller with edges of at most "
            f"{COARSE_TURN / kmax:.3g} {u} (refining here adds no information)",
            RuntimeWarning, stacklevel=3)


def smooth_frame(surface: Surface, curve: SurfaceCurve, bandwidth: float | None = None,
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Darboux frame (T, N, B = T × N) of a curve, smoothed along it (robust to jitter).

    On an irregular mesh the surface normal interpolated at the samples of a curve
    (and the tangent of a traced polyline, which turns at every edge) is only accurate
    to first order: its *derivative* along the curve — which is what the twist of a
    binormal panel, K = −τ_g², is made of — carries an O(1) error that does not shrink
    under refinement (the worst ruling of a binormal panel on a jittered cylinder was
    1.8–3× the exact −τ_g²). Here

    1. N is the normal of the degree-4 osculating jets (Cazals & Pouget 2003) at the
       samples, each face corner's jet evaluated at the sample and blended
       (:func:`fabkit.geometry.curvature.jet_normals_at`; on a refined mesh the input's
       normals, interpolated); T is the curve's own tangent. Degree 2 left errors of
       0.1-0.4° in the normal where the curvature changes and at the mesh boundary,
       where the fit sees one side only: the end rulings of panels on coarse jittered
       meshes 10-24 % off −τ_g²;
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
        Kernel width (model units); default 0.75 × the mean edge length of the mesh
        the normals were fitted on (the input of a refinement:
        :func:`fabkit.geometry.curvature.jet_normal_spacing`), which averages over a few
        faces — far below the scale on which a smooth design surface's τ_g changes.

    Warns
    -----
    RuntimeWarning
        Once per surface, where the normal turns more than :data:`COARSE_TURN` per
        mean edge along the curve: the mesh is too coarse for an honest twist.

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
    _warn_if_coarse(surface, curve)
    h = 0.75 * jet_normal_spacing(surface) if bandwidth is None else check_positive(
        bandwidth, "bandwidth", surface.units)
    n = jet_normals_at(surface, curve.faces, curve.barycentric)
    n = np.where((_dot(n, N0) < 0)[:, None], -n, n)       # the curve's side of the surface
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    y = np.concatenate([n, T0], axis=1)
    # a normal fitted at the boundary rests on half a neighbourhood: samples in faces
    # that touch the boundary count 1/20, so the frame there follows the interior (the
    # roof, then refined by Loop subdivision: |K| at the last rulings of short panels
    # 20-100× the interior's; the boundary kink of that refinement is gone, see
    # fabkit.geometry.refine)
    near = np.asarray(surface.is_boundary_vertex)[surface.faces[np.asarray(curve.faces)]]\
        .any(axis=1)
    trust = np.where(near & ~near.all(), _BOUNDARY_TRUST, 1.0)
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


def binormal_frame(surface: Surface, curve: SurfaceCurve, *, normals: str = "auto",
                   smooth: bool | float = True
                   ) -> tuple[SurfaceCurve, NDArray[np.float64], NDArray[np.float64]]:
    """The curve (its normals the smooth ones where ``normals`` asks) and the surface
    normal N and binormal B of each sample that :func:`binormal` rules along (its
    ``normals`` and ``smooth``). A piece of a longer curve takes its rows of the whole
    curve's frame: smoothed over a handful of samples alone, the end samples of a short
    piece rest on one side (a fill of six samples along the lilium's boundary had its
    end ruling turned 14° against 3° of geodesic torsion: |K| 32× the largest τ_g² of
    the surface)."""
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
    return curve, N, B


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
    curve, N, B = binormal_frame(surface, curve, normals=normals, smooth=smooth)
    c = np.asarray(curve.points, dtype=np.float64)
    strip = Strip(c, c + 0.5 * w * B, c - 0.5 * w * B, N, id=id, method="binormal",
                  surface=surface, curve=curve, meta={"width": w,
                                                      "frame": "smooth" if smooth is not False
                                                      else "samples"})
    return _diagnose(strip, surface)
