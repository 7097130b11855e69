"""Tangent developables where the tangent developable breaks down (issue 19, paper 1 §3.1).

Oracles on jittered meshes (tests/_meshes.py): on a cylinder the direction conjugate to a
tangent at angle ψ from the generators is the generator, so the rulings a threshold
deletes are exactly those with ψ < threshold and the cut panels are pieces of the
cylinder; on the hyperbolic paraboloid z = xy/c the line y = 0 is a ruling of the
surface, asymptotic everywhere (its conjugate direction is the tangent itself); a
ruled surface that is developable (a cylinder) is left as it is by
:func:`discrete_developable`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from _meshes import cylinder, jittered, paraboloid

from fabkit import strips as S
from fabkit.errors import GeometryError, InvalidInput
from fabkit.geometry.curves import SurfaceCurve
from fabkit.strips.conjugate import discrete_developable, smooth_conjugate
from fabkit.strips.strip import Strip

R = 500.0
DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def jcyl():
    return jittered(cylinder(R, 1.6, 1000.0), 29, seed=11)


def _on(surface, p, T, N):
    loc = surface.locate(p)
    return SurfaceCurve(np.asarray(loc.points), loc.faces, loc.barycentric, T, N)


def _v_curve(surface, psi_end, psi_mid, n=121, half=300.0):
    """A curve on the cylinder whose angle ψ to the generators runs psi_end → psi_mid →
    psi_end linearly in z over z ∈ [−half, half]; also ψ at the samples and arc length."""
    z = np.linspace(-half, half, n)
    psi = psi_mid + (psi_end - psi_mid) * np.abs(z) / half
    dphi = np.tan(psi) / R
    phi = np.concatenate([[0.0], np.cumsum(0.5 * (dphi[1:] + dphi[:-1]) * np.diff(z))])
    p = np.stack([R * np.cos(phi), R * np.sin(phi), z], 1)
    T = np.stack([-R * np.sin(phi) * dphi, R * np.cos(phi) * dphi, np.ones_like(z)], 1)
    N = np.stack([np.cos(phi), np.sin(phi), 0 * z], 1)
    T /= np.linalg.norm(T, axis=1)[:, None]
    return _on(surface, p, T, N), psi, z


def test_a_near_asymptotic_stretch_cuts_the_panel_in_two(jcyl):
    thr = math.radians(20.0)
    c, psi, z = _v_curve(jcyl, math.radians(60.0), math.radians(5.0))
    with pytest.warns(RuntimeWarning, match=r"of the even curves' length has no panel.*"
                      r"along curves 0 \("):
        td = S.tangent_developable(jcyl, [c], width=100.0, threshold=thr)
    assert len(td) == 2
    assert [t.id for t in td] == ["S0", "S1"]
    cut = td[0].meta["cut"]
    assert cut["pieces"] == 2 and [t.meta["cut"]["index"] for t in td] == [0, 1]
    # the hole is where ψ < 20°: |z| < 300·(20 − 5)/(60 − 5) = 81.8 mm, arc length
    # ∫ dz / cos ψ. The uncovered length runs from the last kept ruling before it to the
    # first after it: up to one ruling spacing h more on each side. The rulings (jet
    # normals of a jittered mesh) are within ~1° of the generators and ψ moves
    # 0.18°/mm, so each end can move by ~6 mm: 12 mm of slack either way
    inside = psi < thr
    dz = np.gradient(z)
    hole = float(np.sum(dz[inside] / np.cos(psi[inside])))
    h = float(np.median(np.diff(td[0].arc_length)))
    assert hole - 12.0 < cut["uncovered_length"] < hole + 2 * h + 12.0
    for t in td:
        # the pieces are pieces of the cylinder: rulings along the generators, K = 0
        assert np.degrees(np.arccos(np.abs(t.rulings[:, 2]).min())) < 2.0
        assert t.meta["abs_gaussian_max"] < 1e-6 / R ** 2
        assert t.meta["singular_rulings"] == 0
        # and outside the hole, which ends at |z| = 81.8 mm (same slack as above)
        assert np.all(np.abs(t.center[:, 2]) > 300.0 * 15.0 / 55.0 - 12.5)
    # the paper's interpolation keeps one panel across the hole
    (one,) = S.tangent_developable(jcyl, [c], width=100.0, threshold=thr, gaps="fill",
                                   optimize=False)
    assert one.meta["cut"]["pieces"] == 1 and one.meta["deleted_rulings"] > 0


def test_bad_gaps(jcyl):
    c, _, _ = _v_curve(jcyl, math.radians(60.0), math.radians(40.0), n=21)
    with pytest.raises(InvalidInput, match="gaps must be one of cut, fill, got 'hole'"):
        S.tangent_developable(jcyl, [c], width=100.0, gaps="hole")


def test_asymptotic_everywhere_gives_no_panel_and_says_why():
    """On z = xy/c the line y = 0 is straight (a geodesic) and asymptotic: the tangent
    developable degenerates to the line itself."""
    cc = 1000.0
    s = jittered(lambda u, v: np.stack([400 * u, 400 * v, 160000 * u * v / cc], 1), 21,
                 seed=5)
    x = np.linspace(-300.0, 300.0, 41)
    p = np.stack([x, 0 * x, 0 * x], 1)
    T = np.tile(np.array([1.0, 0.0, 0.0]), (len(x), 1))
    N = np.stack([0 * x, -x / cc, np.ones_like(x)], 1)
    N /= np.linalg.norm(N, axis=1)[:, None]
    c = _on(s, p, T, N)
    with pytest.raises(GeometryError, match="no tangent-developable panel"):
        S.tangent_developable(s, [c], width=100.0)
    (filled,) = S.tangent_developable(s, [c], width=100.0, gaps="fill", optimize=False)
    assert filled.meta["deleted_rulings"] == len(filled)


def test_discrete_developable_leaves_a_developable_panel_alone():
    """Generators of an exact cylinder along a helix: det(c′, r, r′) = 0 analytically;
    the Newton step must not turn them (to rounding)."""
    s = np.linspace(0.0, 600.0, 61)
    psi = math.radians(50.0)
    phi = s * math.sin(psi) / R
    c = np.stack([R * np.cos(phi), R * np.sin(phi), s * math.cos(psi)], 1)
    N = np.stack([np.cos(phi), np.sin(phi), 0 * phi], 1)
    r = np.tile(np.array([0.0, 0.0, 1.0]), (len(s), 1))
    out, turned = discrete_developable(c, r, N)
    assert turned < 1e-9
    assert np.allclose(out, r, atol=1e-9)


def test_discrete_developable_zeroes_the_measured_curvature_on_a_jittered_paraboloid():
    """z = a x² + b y² along the geodesic y = 0 (a plane of symmetry): the smoothed
    characteristic lines leave the O(h²) of the panel's second-order differences; the
    turned rulings make the measured K vanish, move by well under a degree and stay
    conjugate to the tangent: II(t, r) = 0 with the analytic Hessian."""
    a, b = 2.5e-4, 1.0e-4
    s = jittered(paraboloid(2000.0, a, b), 25, seed=3)
    x = np.linspace(-800.0, 800.0, 41)
    p = np.stack([x, 0 * x, a * x * x], 1)
    T = np.stack([np.ones_like(x), 0 * x, 2 * a * x], 1)
    T /= np.linalg.norm(T, axis=1)[:, None]
    N = np.stack([-2 * a * x, 0 * x, np.ones_like(x)], 1)
    N /= np.linalg.norm(N, axis=1)[:, None]
    c = _on(s, p, T, N)
    cen, t, n, r, defined = smooth_conjugate(s, c)
    assert defined.all()
    w = 200.0

    def strip(rr):
        return Strip(cen, cen + 0.5 * w * rr, cen - 0.5 * w * rr, n)

    k0 = np.abs(strip(r).gaussian_extreme()).max()
    r1, turned = discrete_developable(cen, r, n)
    k1 = np.abs(strip(r1).gaussian_extreme()).max()
    kmax = 4 * a * b
    assert k0 > 1e-12 * kmax  # there is something to remove
    # K ∝ det²: rounding of det (~1e-16 of |c′||r′| ~ 1/R) leaves ~1e-30 of 1/R²; a
    # margin of 1e8 over that
    assert k1 < 1e-20 * kmax
    assert np.degrees(turned) < 0.5
    assert np.allclose(np.einsum("ij,ij->i", r1, n), 0.0, atol=1e-12)  # in the tangent plane
    # conjugate to t: II(t, r) = fxx tx rx + fyy ty ry (+ cross terms, zero here) over
    # √(1 + |∇f|²); relative to |II(t, t)| — measured ≤ 0.02 before and after
    xx = cen[:, 0]
    g = np.sqrt(1 + 4 * a * a * xx * xx)
    ii_tr = (2 * a * t[:, 0] * r1[:, 0] + 2 * b * t[:, 1] * r1[:, 1]) / g
    ii_tt = (2 * a * t[:, 0] ** 2 + 2 * b * t[:, 1] ** 2) / g
    assert np.abs(ii_tr / ii_tt).max() < 0.05


def test_a_curve_covered_end_to_end_does_not_warn(jcyl):
    """ψ from 35° to 25°, everywhere above the 20° threshold (and the curve, φ ≤ 0.5
    rad, on the 1.6 rad wide mesh): one panel over the whole curve, no warning."""
    import warnings

    c, _, _ = _v_curve(jcyl, math.radians(35.0), math.radians(25.0), n=41, half=200.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        (t,) = S.tangent_developable(jcyl, [c], width=100.0)
    assert t.meta["cut"]["uncovered_length"] == 0.0


def test_anchored_offset_follows_the_slope_and_holds_to_the_target():
    """_anchored_offset minimises Σ w (δ − e)² + L² Σ Δu (δ′ + σ̄)²: where the target e is
    the (trapezoid) integral −∫σ both terms vanish and δ = e for any L; with L → 0
    δ → e; with L large and e = 0, δ′ = −σ̄ and δ has zero weighted mean."""
    from fabkit.strips.conjugate import _anchored_offset

    rng = np.random.default_rng(4)
    u = np.cumsum(rng.uniform(0.5, 1.5, 40))
    sigma = 0.01 * np.sin(u / 3.0) + 0.002
    e = -np.concatenate([[0.0], np.cumsum(0.5 * (sigma[1:] + sigma[:-1]) * np.diff(u))])
    for length in (0.1, 3.0, 1e3):
        assert np.allclose(_anchored_offset(u, sigma, e, length), e, atol=1e-9)
    other = rng.normal(0.0, 0.05, len(u))
    assert np.allclose(_anchored_offset(u, sigma, other, 1e-6), other, atol=1e-9)
    d = _anchored_offset(u, sigma, np.zeros_like(u), 1e4)
    sb = 0.5 * (sigma[1:] + sigma[:-1])
    assert np.allclose(np.diff(d) / np.diff(u), -sb, atol=1e-6)
    wt = np.gradient(u)  # the trapezoid weights up to the end halves
    wt[0], wt[-1] = 0.5 * (u[1] - u[0]), 0.5 * (u[-1] - u[-2])
    assert abs(np.sum(wt * d)) < 1e-6 * np.sum(wt) * np.abs(d).max()


def test_bad_anchor(jcyl):
    c, _, _ = _v_curve(jcyl, math.radians(35.0), math.radians(25.0), n=21, half=200.0)
    with pytest.raises(InvalidInput, match="anchor"):
        S.tangent_developable(jcyl, [c], width=100.0, anchor=-1.0)


def test_an_anchored_centre_stays_on_a_jittered_cylinder(jcyl):
    """anchor=1 holds the centre line to Φ and tilts the planes by the slope left over:
    on the cylinder the rulings must stay generators (the unanchored ones are within
    0.02°; the tilt costs up to 0.9° here, 2° is the bound used above), K = 0, and the
    centre within 1 mm of the exact cylinder (the facets' sag e²/8R is 0.2–0.3 mm)."""
    c, _, _ = _v_curve(jcyl, math.radians(35.0), math.radians(25.0), n=41, half=200.0)
    (t,) = S.tangent_developable(jcyl, [c], width=100.0, anchor=1.0)
    assert np.degrees(np.arccos(np.abs(t.rulings[:, 2]).min())) < 2.0
    assert t.meta["abs_gaussian_max"] < 1e-6 / R ** 2
    assert np.abs(np.linalg.norm(t.center[:, :2], axis=1) - R).max() < 1.0


def test_a_seam_curve_that_ends_early_does_not_stretch_the_panel(jcyl):
    """Along the circle z = 0 of the cylinder the rulings are the generators; the
    neighbour curve covers only φ < 0, drifting from z = 20 to 100 there. Beyond its end
    the rulings reach no seam: they are trimmed at CLIP_UNREACHED (1.5) × the seam's
    median distance 60 (more than half the width 100) = 90, not held at its last trim
    100."""
    from fabkit.strips.tangent import CLIP_UNREACHED

    def arc(z, phi):
        p = np.stack([R * np.cos(phi), R * np.sin(phi), z], 1)
        T = np.stack([-np.sin(phi), np.cos(phi), 0 * phi], 1)
        N = np.stack([np.cos(phi), np.sin(phi), 0 * phi], 1)
        return _on(jcyl, p, T, N)

    phi0 = np.linspace(-0.6, 0.6, 61)
    phi1 = np.linspace(-0.6, -0.05, 28)
    z1 = 20.0 + 80.0 * (phi1 + 0.6) / 0.55
    c0, c1 = arc(0 * phi0, phi0), arc(z1, phi1)
    (t,) = S.tangent_developable(jcyl, [c0, c1], width=100.0, optimize=False)
    phi = np.arctan2(t.center[:, 1], t.center[:, 0])
    up = np.maximum(t.left[:, 2], t.right[:, 2])  # the side of c1 (z > 0)
    # reached (inside c1's span): on c1, within 1.5 mm (jittered mesh, a 0.3 mm/mm slope)
    inside = (phi > -0.5) & (phi < -0.15)
    assert np.allclose(up[inside], np.interp(phi[inside], phi1, z1), atol=1.5)
    # beyond c1's end (φ > 0.1, a ruling spacing past it): the limit
    assert np.allclose(up[phi > 0.1], CLIP_UNREACHED * float(np.median(z1)), atol=1.5)


# ------------------------------------------------------------------- rows of curves
def _arc(surface, z, half=0.7, n=81):
    """The horizontal arc at height ``z`` on the cylinder (its conjugate direction is
    the generator, so a panel on it is a piece of the cylinder)."""
    a = np.linspace(-half, half, n)
    p = np.stack([R * np.cos(a), R * np.sin(a), np.full(n, z)], 1)
    T = np.stack([-np.sin(a), np.cos(a), 0 * a], 1)
    N = np.stack([np.cos(a), np.sin(a), 0 * a], 1)
    return _on(surface, p, T, N)


def test_rows_say_which_curves_are_neighbours(jcyl):
    """Arcs at z = −2h … 2h given out of order with ``rows`` in order across: the panels
    lie on the arcs of even rows (z = −2h, 0, 2h) and each reaches the arcs of the rows
    beside it, so the middle one spans z ∈ [−h, h] and it shares a seam with each of
    the others (evaluate pairs them by their seam curves)."""
    h = 80.0
    zs = [0.0, -h, h, -2 * h, 2 * h]
    cs = [_arc(jcyl, z) for z in zs]
    rows = [[3], [1], [0], [2], [4]]
    td = S.tangent_developable(jcyl, cs, width=2 * h, rows=rows)
    assert [t.meta["curve_index"] for t in td] == [3, 0, 4]
    assert [t.meta["row"] for t in td] == [0, 2, 4]
    mid = td[1]
    assert {mid.meta["neighbours"]["left"], mid.meta["neighbours"]["right"]} == {1, 2}
    z = np.concatenate([mid.left[:, 2], mid.right[:, 2]])
    assert np.abs(np.abs(z) - h).max() < 0.02 * h
    ev = S.evaluate(td, jcyl)
    assert sorted((se.a, se.b) for se in ev.seams) == [("S0", "S1"), ("S1", "S2")]
    assert ev.max_gap < 0.01 * 2 * h and ev.max_overlap < 0.01 * 2 * h


def test_a_row_of_several_curves_takes_the_nearest_alongside(jcyl):
    """A row with two arcs on the same side (a level set in two components): each side of
    the panel is trimmed at the nearer one that runs alongside it."""
    h = 80.0
    cs = [_arc(jcyl, 0.0), _arc(jcyl, h), _arc(jcyl, 3 * h), _arc(jcyl, 200.0, half=0.05)]
    td = S.tangent_developable(jcyl, cs, width=2 * h, rows=[[0], [2, 3, 1]])
    (t,) = td
    side = {t.meta["neighbours"]["left"], t.meta["neighbours"]["right"]} - {None}
    assert side == {1}
    assert np.abs(np.maximum(t.left[:, 2], t.right[:, 2]) - h).max() < 0.02 * h


@pytest.mark.parametrize("rows", [[[0], [1]], [[0, 1], [1, 2]], [["a"], [1, 2]], 5])
def test_bad_rows(jcyl, rows):
    cs = [_arc(jcyl, z) for z in (0.0, 80.0, 160.0)]
    with pytest.raises(InvalidInput, match="rows must"):
        S.tangent_developable(jcyl, cs, width=160.0, rows=rows)


def test_panels_on_a_real_roof_leave_it_as_a_straight_ruling_tangent_to_it_must():
    """A panel tangent to Φ along its centre leaves Φ, a distance v out along a ruling,
    by κ_n(r)·v²/2 (second order; κ_n the normal curvature along the ruling), so that is
    what its deviation must be. On libigl's roof (metres, 1.2 m panels of a
    parallel-transport pattern) with the default anchor: median over panels of the
    per-ruling ratio 1.08, centre lines ≤ 14 mm off Φ (measured); the unanchored
    centre lines drift up to 34 mm off and the ratio is 2.06."""
    from fabkit import patterns
    from fabkit.geometry.surface import Surface

    s = Surface.load(DATA / "meshes" / "inspired_mesh.obj", units="m")
    cs = patterns.parallel_transport(s, width=0.6).curves
    cv = s.curvature(estimator="jet")
    td = S.tangent_developable(s, cs, width=1.2)
    assert len(td) > 20
    f = np.linspace(0.0, 1.0, 9)
    medians, centre = [], 0.0
    for t in td:
        c = np.asarray(t.center)
        lc = s.locate(c)
        centre = max(centre, float(np.asarray(lc.distance).max()))
        ratios = []
        for end in (np.asarray(t.left), np.asarray(t.right)):
            v = np.linalg.norm(end - c, axis=1)
            pts = c[:, None] + f[None, :, None] * (end - c)[:, None]
            d = np.asarray(s.locate(pts.reshape(-1, 3)).distance).reshape(len(c), -1).max(1)
            kn = np.abs(cv.at(lc.faces, lc.barycentric).normal_curvature((end - c) / v[:, None]))
            bound = 0.5 * kn * v ** 2
            ok = bound > 1e-3 * 1.2  # rulings whose bound is above the mesh's faceting
            ratios.append(d[ok] / bound[ok])
        r = np.concatenate(ratios)
        if len(r):
            medians.append(float(np.median(r)))
    assert len(medians) > 20
    assert 0.7 < float(np.median(medians)) < 1.4
    assert centre < 0.025


def test_closest_segments_of_a_long_polyline_are_those_of_the_full_search():
    """_segment_of searches long polylines through a k-d tree of segment midpoints,
    bounded by the nearest vertex: the segment and its parameter must be those of the
    search over every segment (random points around a 3,000-sample helix with noise, and
    points exactly on its vertices, where two segments tie and the first is taken)."""
    from fabkit.strips.polyline import _segment_of

    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 6.0, 3000)
    P = np.stack([5 * np.cos(t), 5 * np.sin(t), 0.3 * t + 0.01 * rng.standard_normal(3000)], 1)
    X = np.concatenate([P[rng.integers(0, 3000, 600)] + 0.7 * rng.standard_normal((600, 3)),
                        P[rng.integers(1, 2999, 50)]])
    p0, d = P[:-1], np.diff(P, axis=0)
    w = X[:, None] - p0[None]
    s_all = np.clip(np.einsum("nmj,mj->nm", w, d) / np.einsum("mj,mj->m", d, d), 0.0, 1.0)
    g = w - s_all[..., None] * d
    dist = np.einsum("nmj,nmj->nm", g, g)
    j, s = _segment_of(X, P)
    assert len(X) * len(d) > 20_000                    # the k-d tree path
    best = dist.min(axis=1)
    assert np.allclose(dist[np.arange(len(X)), j], best, rtol=1e-12, atol=1e-24)
    assert np.allclose(p0[j] + s[:, None] * d[j],
                       p0[dist.argmin(1)] + s_all[np.arange(len(X)), dist.argmin(1)][:, None]
                       * d[dist.argmin(1)], atol=1e-12)


def test_polyline_set_asks_each_point_of_its_own_polyline():
    """PolylineSet.closest (the joint trim's query of all panels at once) gives each
    point the closest point of its own polyline, as the search over every segment of
    that polyline does: three helices of different sampling, overlapping in space (so a
    point's nearest vertex is often another polyline's), points around them, points on
    their vertices (ties: the first segment) and points far from their own polyline."""
    from fabkit.strips.polyline import PolylineSet

    rng = np.random.default_rng(11)
    polys = []
    for n, z0 in ((3000, 0.0), (400, 0.2), (57, -0.1)):
        t = np.linspace(0.0, 6.0, n)
        polys.append(np.stack([5 * np.cos(t), 5 * np.sin(t), z0 + 0.3 * t
                               + 0.01 * rng.standard_normal(n)], 1))
    X, which = [], []
    for m, P in enumerate(polys):
        X += [P[rng.integers(0, len(P), 300)] + 0.7 * rng.standard_normal((300, 3)),
              P[rng.integers(1, len(P) - 1, 20)], 40.0 * rng.standard_normal((10, 3))]
        which += [m] * 330
    Xa, wa = np.concatenate(X), np.array(which)
    rng.shuffle(order := np.arange(len(Xa)))
    Xa, wa = Xa[order], wa[order]
    q, t, inside = PolylineSet(polys).closest(Xa, wa)
    for m, P in enumerate(polys):
        sel = wa == m
        p0, d = P[:-1], np.diff(P, axis=0)
        w = Xa[sel][:, None] - p0[None]
        s_all = np.clip(np.einsum("nmj,mj->nm", w, d) / np.einsum("mj,mj->m", d, d), 0, 1)
        g = w - s_all[..., None] * d
        j = np.einsum("nmj,nmj->nm", g, g).argmin(axis=1)
        n = np.arange(len(j))
        assert np.allclose(q[sel], p0[j] + s_all[n, j][:, None] * d[j], atol=1e-12)
        assert np.allclose(t[sel], d[j] / np.linalg.norm(d[j], axis=1)[:, None], atol=1e-12)
        assert np.array_equal(inside[sel], (s_all[n, j] > 0) & (s_all[n, j] < 1))
