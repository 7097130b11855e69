"""Rulings conjugate to a curve's tangent (paper 1 §3.1, step 1): the characteristic lines
of the surface's tangent planes along the curve, from a smoothed tangent-plane field or
from the discrete / curvature-tensor estimates."""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.linalg import solve_banded, solveh_banded

from fabkit._util.arrays import check_positive
from fabkit._util.arrays import dot as _dot
from fabkit._util.arrays import unit as _unit
from fabkit.errors import InvalidInput
from fabkit.geometry.curvature import DirectionStatus
from fabkit.strips.checks import _frame
from fabkit.strips.polyline import _param
from fabkit.strips.smoothing import local_polynomial

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.curves import SurfaceCurve
    from fabkit.geometry.surface import Surface


#: Sources of the conjugate rulings of step 1 (see :func:`conjugate_rulings`;
#: ``"smooth"`` is :func:`smooth_conjugate`).
CONJUGATE = ("smooth", "discrete", "curvature")


#: Default kernel width of :func:`smooth_conjugate`, in mean edge lengths of the mesh.
CONJUGATE_BANDWIDTH = 2.0

#: Default ``anchor`` of :func:`fabkit.strips.tangent_developable`, in kernel widths:
#: the panels' centre lines held to Φ over longer stretches (:func:`smooth_conjugate`).
TANGENT_ANCHOR = 2.0


def smooth_conjugate(surface: Surface, curve: SurfaceCurve, bandwidth: float | None = None,
                     anchor: float | None = None,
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
    2. c̃ is moved along the normal by δ, ``δ′ = −c̃′·n`` (with ``anchor``: over
       short lengths, δ held to Φ over ``anchor`` × ``bandwidth``,
       :func:`_anchored_offset`); its tangent ``t`` is made orthogonal to the normal;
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
    anchor : float, optional
        In kernel widths: over longer stretches the centre line stays on Φ, and the
        slope that leaves tilts the planes. None (the default here): δ is the zero-mean
        integral of the slope, which drifts (12–37 mm on libigl's roof, the floor of
        the deviation at narrow widths); :func:`fabkit.strips.tangent_developable`
        passes :data:`TANGENT_ANCHOR` (2). Measured on the roof, 1.2 m panels, None →
        2: the centre within 34 → 14 mm of Φ, the worst panel's deviation 3.3 → 2.5 %
        of its own width (secant 2.5 → 1.5 %), its ratio to the geometric minimum
        κ_n·v²/2 of a straight ruling 2.0 → 1.2 in the median, seam gaps 1.6 → 1.8 %
        of the width; rulings on a jittered cylinder's circles stay within 0.01° of
        the generators (an oblique curve: up to 0.9° at ``anchor=1``).

    Returns
    -------
    center : (k, 3) float64
        The smoothed curve moved by δ (within O(h²κ) of the samples and of Φ: the
        panel's centre line).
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
    # panel (1.4° off the generators on a cylinder). The centre moves along N by δ
    # with δ′ = −c̃′·N so that its tangent lies in the plane ⟂ N (default: δ its
    # integral, zero mean — a random walk of the slope noise, the centre lines of
    # inspired_mesh's panels 12–37 mm off Φ); with ``anchor`` δ is also held to Φ over
    # that many kernel widths (:func:`_anchored_offset`), and the slope that leaves
    # (smoothed over the kernel) tilts N about B. The tangent is then made ⟂ N (tilting
    # N by the raw slope instead makes n′ noisy: rulings 3° off a cylinder's generators).
    slope = _dot(np.gradient(c, u, axis=0, edge_order=order), N)
    if anchor is None:  # δ = −∫ c̃′·N ds, zero mean
        delta = np.concatenate([[0.0], np.cumsum(0.5 * (slope[1:] + slope[:-1]) * np.diff(u))])
        delta = -(delta - delta.mean())
    else:
        loc = surface.locate(c)
        e = -_dot(c - np.asarray(loc.points), N)  # δ that puts each sample on Φ
        delta = _anchored_offset(u, slope, e, check_positive(anchor, "anchor") * h)
    c = c + delta[:, None] * N
    t = np.gradient(c, u, axis=0, edge_order=order)
    if anchor is not None and k >= 5:
        # the slope the anchor leaves (smooth, over the anchor length) tilts the planes
        # about B so that n·c′ ≈ 0 and the rulings n × n′ stay on the centre
        lam = local_polynomial(u, _dot(t, N)[:, None], h, degree=2)[0][:, 0]
        tu = _unit(t)
        N = _unit(N - lam[:, None] * tu)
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


def _anchored_offset(u: NDArray[np.float64], slope: NDArray[np.float64],
                     target: NDArray[np.float64], length: float) -> NDArray[np.float64]:
    """Offset δ(u) along the normal: ``δ′ = −slope`` over lengths below ``length``, ``δ =
    target`` (the surface) over longer ones.

    Minimises ``Σ wᵢ (δᵢ − targetᵢ)² + length² Σ Δuᵢ ((δᵢ₊₁ − δᵢ)/Δuᵢ + σ̄ᵢ)²`` (σ̄ the
    mean slope over the interval, wᵢ the trapezoid weights): a tridiagonal system.
    """
    k = len(u)
    du = np.maximum(np.diff(u), 1e-300)
    wt = np.zeros(k)
    wt[:-1] += 0.5 * du
    wt[1:] += 0.5 * du
    sb = 0.5 * (slope[1:] + slope[:-1])
    c = length ** 2 / du  # coupling of δᵢ, δᵢ₊₁
    diag = wt.copy()
    diag[:-1] += c
    diag[1:] += c
    rhs = wt * target
    rhs[:-1] += length ** 2 * sb
    rhs[1:] -= length ** 2 * sb
    ab = np.zeros((3, k))
    ab[0, 1:] = -c
    ab[1] = diag
    ab[2, :-1] = -c
    return np.asarray(solve_banded((1, 1), ab, rhs), dtype=np.float64)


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


def discrete_developable(center: NDArray[np.float64], rulings: NDArray[np.float64],
                         normals: NDArray[np.float64], max_turn: float = math.radians(3.0),
                         iterations: int = 12) -> tuple[NDArray[np.float64], float]:
    """Turn each ruling in its tangent plane so the ruled panel is developable as measured.

    The characteristic lines of :func:`smooth_conjugate` make ``det(c′, r, r′)``
    vanish for the continuous fields; with the second-order differences over the
    samples by which :meth:`Strip.gaussian_curvature` measures the panel it is
    O(h²), and |K| = det²/|x_u × x_v|⁴ grows near an edge of regression (|K| 1e-5 –
    4e-2 of the surface's |K|max at the end rulings of a roof's panels). Here the
    angle ``θ_i`` of each ruling about the normal ``n_i`` solves the k equations
    ``det_i(θ) = 0`` of that very measurement (banded Jacobian by grouped finite
    differences: ``det_i`` depends on ``θ_{i−2..i+2}`` at most; Levenberg–Marquardt
    damping), turns bounded by ``max_turn``. In the continuum
    ``det = −sin θ (κ_n cos θ + τ_g sin θ)`` has the conjugate direction as its root,
    so the rulings move by the O(h²) of the
    differences, and only where they are far from asymptotic.

    The other discrete notion of developability, planar quads between consecutive
    rulings (``det(c_{i+1} − c_i, r_i, r_{i+1}) = 0``, k − 1 conditions), cannot hold
    with these k at the same time. With the measured det zeroed, the largest distance
    of a quad corner from the plane of the other three was 4.6e-4 of the width on
    libigl's roof and 2.5e-3 on an 81-vertex hypar whose panels have 6–21 rulings
    (5.6e-4 without the turn, which leaves the measured |K| at 3.3e-4 of the
    surface's |K|max there).

    Parameters
    ----------
    center : (k, 3) float64
        Centre curve (on every ruling).
    rulings : (k, 3) float64
        Unit rulings ⟂ ``normals``.
    normals : (k, 3) float64
        Unit normals of the panel's tangent planes along the centre.
    max_turn : float
        Largest turn of a ruling (radians): near an asymptotic direction the
        condition is ill-posed (∂det/∂θ → 0) and the ruling stops there.
    iterations : int
        Jacobian evaluations at most.

    Returns
    -------
    rulings : (k, 3) float64
        The turned rulings (the input where a step did not reduce ``max |det|``).
    turned : float
        Largest angle (radians) a ruling was turned by.
    """
    from fabkit.strips.strip import Strip, _spaced

    c = np.asarray(center, dtype=np.float64)
    r0 = np.asarray(rulings, dtype=np.float64)
    N = np.asarray(normals, dtype=np.float64)
    k = len(c)
    if k < 3:
        return r0, 0.0
    e2 = np.cross(N, r0)  # r(θ) = cos θ r0 + sin θ e2

    u = np.asarray(Strip(c, c - r0, c + r0, N).arc_length)
    fast = bool(_spaced(u).all()) and bool(np.all(np.diff(u) > 0))
    dd = np.gradient(c, u, axis=0, edge_order=2)

    def det(th: NDArray[np.float64]) -> NDArray[np.float64]:
        r = np.cos(th)[:, None] * r0 + np.sin(th)[:, None] * e2
        if not fast:  # the measurement itself (it skips near-duplicate samples)
            return np.asarray(Strip(c, c - r, c + r, N)._ruled_terms()[0])
        # what Strip._ruled_terms computes when every sample is used
        dr = np.gradient(r, u, axis=0, edge_order=2)
        return _dot(dd, np.cross(r, dr))

    th = np.zeros(k)
    f = det(th)
    cost = float(f @ f)
    done = 1e-12 * float(np.abs(f).max())  # K ∝ det²: 1e-24 of the start's
    step = 1e-7
    lam = -1.0
    # the band of J: row j + d of column j, |d| ≤ 2 (det_i depends on θ_{i−2..i+2})
    jc = np.repeat(np.arange(k), 5)
    jr = jc + np.tile(np.arange(-2, 3), k)
    inb = (jr >= 0) & (jr < k)
    jr, jc = jr[inb], jc[inb]
    D = np.empty((5, k))
    for _ in range(int(iterations)):
        if float(np.abs(f).max()) <= done:
            break
        for m in range(5):  # grouped finite differences: columns 5 apart share no row
            x = th.copy()
            x[m::5] += step
            D[m] = (det(x) - f) / step
        J = sparse.csr_array((D[jc % 5, jr], (jr, jc)), shape=(k, k))
        JtJ, g = J.T @ J, J.T @ f
        # JᵀJ has bandwidth 4: its upper band for the banded Cholesky
        band = np.zeros((5, k))
        for d in range(5):
            band[4 - d, d:] = JtJ.diagonal(d)
        if lam < 0:
            lam = 1e-6 * max(float(np.mean(band[4])), 1e-300)
        for _ in range(8):  # Levenberg–Marquardt: raise the damping until the cost falls
            A = band.copy()
            A[4] += lam
            try:
                dth = solveh_banded(A, -g)
            except (np.linalg.LinAlgError, ValueError):
                dth = np.full(k, np.nan)
            if np.all(np.isfinite(dth)):
                new = np.clip(th + dth, -max_turn, max_turn)
                fn = det(new)
                if float(fn @ fn) < cost:
                    lam *= 0.3
                    break
            lam *= 10.0
        else:
            break
        th, f, cost = new, fn, float(fn @ fn)
    r = np.cos(th)[:, None] * r0 + np.sin(th)[:, None] * e2
    return r, float(np.abs(th).max())
