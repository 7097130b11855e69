"""Panel surfaces along geodesics: binormal and tangent-developable methods (paper 1, §3–§4).

Oracles: a helix on a circular cylinder (geodesic torsion τ_g = sin ψ cos ψ / R, binormal
panel K = −τ_g²/(1 + u²τ_g²)², tangent developable = the cylinder), the hyperbolic
paraboloid z = xy as a ruled surface (K = −1/(1 + x² + y²)²), conjugate directions of a
graph from its analytic Hessian, and strips on a plane with known gaps.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

from fabkit import strips as S
from fabkit.errors import FabkitError, GeometryError, InvalidInput
from fabkit.exporters.plots import plot_strips
from fabkit.geometry.builtin import cylinder, plane, roof
from fabkit.geometry.curves import SurfaceCurve
from fabkit.strips import tangent as SM
from fabkit.strips import trim_opt as TO
from fabkit.strips.strip import Strip

R = 500.0
PSI = math.radians(50.0)
TAU = math.sin(PSI) * math.cos(PSI) / R


# ---------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def cyl():
    return cylinder(radius=R, height=2000.0, angle=2.4, resolution=(49, 41))


def _curve(surface, p, T, N):
    loc = surface.locate(p)
    return SurfaceCurve(p, loc.faces, loc.barycentric, T, N)


def helix(surface, z0=0.0, n=91, length=800.0, psi=PSI):
    """Geodesic of the cylinder at angle ``psi`` from the generators, unit-speed samples."""
    s = np.linspace(-length / 2, length / 2, n)
    phi = s * math.sin(psi) / R
    p = np.stack([R * np.cos(phi), R * np.sin(phi), z0 + s * math.cos(psi)], 1)
    T = np.stack([-math.sin(psi) * np.sin(phi), math.sin(psi) * np.cos(phi),
                  np.full_like(phi, math.cos(psi))], 1)
    N = np.stack([np.cos(phi), np.sin(phi), 0 * phi], 1)
    return _curve(surface, p, T, N)


L_, W_, H_ = 4000.0, 3000.0, 900.0


def roof_f(x, y):
    a, b = 0.8 * np.pi / L_, 0.8 * np.pi / W_
    g = 1 + 0.15 * x / L_
    z = H_ * np.cos(a * x) * np.cos(b * y) * g
    fx = H_ * np.cos(b * y) * (-a * np.sin(a * x) * g + np.cos(a * x) * 0.15 / L_)
    fy = -H_ * b * np.cos(a * x) * g * np.sin(b * y)
    fxx = H_ * np.cos(b * y) * (-a * a * np.cos(a * x) * g - 2 * a * np.sin(a * x) * 0.15 / L_)
    fyy = -H_ * b * b * np.cos(a * x) * g * np.cos(b * y)
    fxy = -H_ * b * np.sin(b * y) * (-a * np.sin(a * x) * g + np.cos(a * x) * 0.15 / L_)
    return z, fx, fy, fxx, fxy, fyy


def roof_line(surface, y0, x0=-1700.0, x1=1700.0, n=69):
    """The surface curve over the line y = y0 (a geodesic for y0 = 0 by symmetry)."""
    x = np.linspace(x0, x1, n)
    y = np.full_like(x, y0)
    z, fx, fy, *_ = roof_f(x, y)
    p = np.stack([x, y, z], 1)
    T = np.stack([np.ones_like(x), 0 * x, fx], 1)
    N = np.stack([-fx, -fy, np.ones_like(x)], 1)
    return _curve(surface, p, T / np.linalg.norm(T, axis=1)[:, None],
                  N / np.linalg.norm(N, axis=1)[:, None])


@pytest.fixture(scope="module")
def roof_setup():
    s = roof(resolution=41)
    ys = np.linspace(-400.0, 400.0, 9)  # spacing 100 mm
    return s, [roof_line(s, y) for y in ys]


# ---------------------------------------------------------------------------- Strip model
def test_ruled_gaussian_curvature_of_hyperbolic_paraboloid():
    # z = xy is ruled by x(u, v) = (u, 0, 0) + v (0, 1, u); K = -1 / (1 + x² + y²)²
    u = np.linspace(-1.0, 1.0, 201)
    left = np.stack([u, 0 * u, 0 * u], 1)
    right = np.stack([u, np.ones_like(u), u], 1)
    center = 0.5 * (left + right)
    st = Strip(center, left, right, np.tile([0, 0, 1.0], (len(u), 1)))
    f = np.array([0.0, 0.3, 0.7, 1.0])
    K = st.gaussian_curvature(f)
    pts = st.left[:, None, :] + f[None, :, None] * (st.right - st.left)[:, None, :]
    Kex = -1.0 / (1 + pts[..., 0] ** 2 + pts[..., 1] ** 2) ** 2
    assert np.max(np.abs(K / Kex - 1)) < 1e-3
    K0 = st.gaussian_curvature()
    Kc = -1.0 / (1 + center[:, 0] ** 2 + center[:, 1] ** 2) ** 2
    assert np.max(np.abs(K0 / Kc - 1)) < 1e-3
    # the extreme along each ruling is at least as negative as any sample
    assert np.all(st.gaussian_extreme() <= K.min(axis=1) + 1e-12)


def test_developable_strip_has_zero_gaussian_curvature():
    # a strip of a cone (rulings through the apex) is developable
    t = np.linspace(0.0, 1.5, 60)
    d = np.stack([np.cos(t), np.sin(t), np.ones_like(t)], 1)
    left, right = 100.0 * d, 300.0 * d
    st = Strip(0.5 * (left + right), left, right, np.tile([0, 0, 1.0], (len(t), 1)))
    assert np.max(np.abs(st.gaussian_curvature([0, 0.5, 1]))) < 1e-12
    assert np.allclose(st.widths, 200.0 * math.sqrt(2))
    assert np.allclose(st.center_offsets, 100.0 * math.sqrt(2))


@pytest.mark.parametrize(("omega", "singular"), [(0.005, False), (0.02, True)])
def test_singular_rulings_detect_crossing_rulings(omega, singular):
    # planar strip, centre line along x, rulings turning at rate omega about z:
    # x_u × x_v = (sin θ − v·omega) ẑ flips sign at |v| = 1/omega (rulings cross there)
    u = np.linspace(-20.0, 20.0, 81)
    th = np.pi / 2 + omega * u
    r = np.stack([np.cos(th), np.sin(th), 0 * u], 1)
    c = np.stack([u, 0 * u, 0 * u], 1)
    st = Strip(c, c - 100.0 * r, c + 100.0 * r, np.tile([0, 0, 1.0], (len(u), 1)))
    assert bool(st.singular_rulings().any()) is singular
    assert bool(st.singular_rulings().all()) is singular
    assert np.max(np.abs(st.gaussian_curvature([0.1, 0.5, 0.9]))) < 1e-12  # planar


def test_trim_at_regression_stops_each_ruling_short_of_the_fold():
    """A panel whose rulings reach past their edge of regression (the joint trim did
    that on the half tunnel: |K| 6.4e22 /mm²) keeps REGRESSION_KEEP of each such ruling
    from its centre to the fold, and is regular after; analytic on two panels."""
    from fabkit.strips.trim import REGRESSION_KEEP, trim_at_regression

    # a cone strip whose left ends lie past the apex (the origin): the fold is the apex
    t = np.linspace(0.0, 1.5, 40)
    d = np.stack([np.cos(t), np.sin(t), np.ones_like(t)], 1)
    st = Strip(200.0 * d, -50.0 * d, 300.0 * d, np.tile([0, 0, 1.0], (len(t), 1)))
    assert st.singular_rulings().all()
    out = trim_at_regression(st)
    assert not out.singular_rulings().any()
    np.testing.assert_allclose(out.left, (1.0 - REGRESSION_KEEP) * 200.0 * d, atol=1e-6)
    np.testing.assert_allclose(out.right, st.right)
    assert out.meta["regression_trimmed"] == len(t)
    assert np.max(np.abs(out.gaussian_extreme())) < 1e-12          # a cone: developable
    # planar rulings turning at rate omega: x_u × x_v = (sin θ − v·omega) ẑ, the fold at
    # v = sin θ / omega on the right; the left halves (v < 0) never fold and stay
    u = np.linspace(-20.0, 20.0, 81)
    omega = 0.02
    th = np.pi / 2 + omega * u
    r = np.stack([np.cos(th), np.sin(th), 0 * u], 1)
    c = np.stack([u, 0 * u, 0 * u], 1)
    st = Strip(c, c - 100.0 * r, c + 100.0 * r, np.tile([0, 0, 1.0], (len(u), 1)))
    out = trim_at_regression(st)
    assert not out.singular_rulings().any()
    np.testing.assert_allclose(np.linalg.norm(out.right - c, axis=1),
                               REGRESSION_KEEP * np.sin(th) / omega, rtol=1e-3)
    np.testing.assert_allclose(out.left, st.left)
    # a regular panel is returned as it is
    ok = Strip(c, c - 10.0 * r, c + 10.0 * r, np.tile([0, 0, 1.0], (len(u), 1)))
    assert trim_at_regression(ok) is ok


def test_strip_gaussian_needs_two_rulings():
    st = Strip([[0, 0, 0]], [[0, 1, 0]], [[0, -1, 0]], [[0, 0, 1]], id="P7")
    with pytest.raises(InvalidInput, match=r"P7.*at least 2 rulings"):
        st.gaussian_curvature()


# ---------------------------------------------------------------------------- binormal
def test_binormal_helix_matches_analytic_gaussian_curvature(cyl):
    c = helix(cyl)
    w = 600.0
    st = S.binormal(cyl, c, w, id="H")
    assert st.method == "binormal" and st.id == "H" and st.surface is cyl
    f = np.linspace(0.0, 1.0, 7)
    K = st.gaussian_curvature(f)
    u = w * f - w / 2
    Kex = -TAU ** 2 / (1 + u ** 2 * TAU ** 2) ** 2
    assert np.max(np.abs(K / Kex[None, :] - 1)) < 0.02
    # the edges really are less curved than the centre line (the formula is not flat in u)
    assert Kex[0] / Kex[3] < 0.9
    assert st.meta["abs_gaussian_max"] == pytest.approx(TAU ** 2, rel=0.02)
    assert st.meta["rho_min"] == pytest.approx(1 / TAU, rel=0.01)
    assert np.allclose(st.meta["gaussian"], -TAU ** 2, rtol=0.02)


def test_binormal_geometry(cyl):
    c = helix(cyl)
    st = S.binormal(cyl, c, 120.0)
    assert st.center.shape == st.left.shape == st.right.shape == (len(c), 3)
    assert np.allclose(st.widths, 120.0)
    assert np.allclose(np.linalg.norm(st.left - st.center, axis=1), 60.0)
    B = np.cross(c.tangents, c.normals)
    raw = S.binormal(cyl, c, 120.0, smooth=False)   # the curve's own frame, as given
    assert np.allclose(raw.rulings, -B, atol=1e-12)  # left → right is −B
    assert np.allclose(np.einsum("ij,ij->i", raw.left - raw.center, B), 60.0)
    # the smoothed frame (jet normals, local-quadratic in arc length) of an exact helix
    # frame stays within 1e-4 rad of it (jet normals on this grid: ~3e-6 rad)
    assert np.max(np.linalg.norm(st.rulings + B, axis=1)) < 1e-4
    assert st.meta["frame"] == "smooth" and raw.meta["frame"] == "samples"
    mesh = st.to_trimesh()
    assert len(mesh.faces) == 2 * (len(c) - 1)
    # a narrow binormal strip hugs the cylinder: deviation ≈ (w/2)² / (2R) + chord error
    assert st.meta["deviation_max"] < 60.0 ** 2 / (2 * R) + 1.0


# ---------------------------------------------------------------------------- tangent developable
@pytest.mark.parametrize("conjugate", ["discrete", "curvature"])
def test_tangent_developable_on_cylinder_is_the_cylinder(cyl, conjugate):
    d = 250.0
    cs = [helix(cyl, z0) for z0 in (-d, 0.0, d)]
    out = S.tangent_developable(cyl, cs, conjugate=conjugate)
    assert [t.id for t in out] == ["S0", "S1"]
    assert [t.meta["curve_index"] for t in out] == [0, 2]
    for t in out:
        assert t.method == "tangent-developable"
        # rulings along the generators (the z-axis)
        assert np.min(np.abs(t.rulings[:, 2])) > 1 - 1e-4
        assert t.meta["abs_gaussian_max"] < 1e-4 * TAU ** 2
        dev = t.meta["developability"]
        assert dev["before"]["abs_gaussian_max"] < 1e-4 * TAU ** 2
        assert dev["after"]["abs_gaussian_max"] < 1e-4 * TAU ** 2
        # trimmed at the neighbour helix (offset d along the generator) on one side and
        # mirrored on the other (no neighbour, no width)
        assert set(t.meta["trim"].values()) == {"neighbour", "mirror"}
        assert np.allclose(t.widths, 2 * d, rtol=1e-3)
        # the resampled guiding curve sits on the mesh, the neighbour helix on the true
        # cylinder: they differ by the chord sag R(1 − cos(Δφ/2)) ≈ 0.16 mm
        assert t.meta["fit"]["after"]["neighbour_distance_max"] < 0.25
        assert t.meta["deviation_max"] < 0.4  # chord sag of the mesh only
    # the outer panels of curves 0 and 2 meet exactly on curve 1: no gap, no overlap
    ev = S.evaluate(out, cyl)
    assert len(ev.seams) == 1
    assert ev.seams[0].max_gap < 0.1 and ev.seams[0].max_overlap < 0.1
    # both edges end at the ends of the 800 mm helix 1, each within the 0.25 mm fit
    # tolerance: coverage ≥ 1 − 2·0.25/800 = 0.99938 (measured 1 − 1.0e-6: 0.4 µm apart)
    assert ev.seams[0].coverage > 1 - 2 * 0.25 / 800.0


def test_tangent_developable_single_curve_trims_at_half_width(cyl):
    out = S.tangent_developable(cyl, [helix(cyl)], width=200.0, optimize=False)
    (t,) = out
    assert t.meta["trim"] == {"left": "width", "right": "width"}
    assert np.allclose(t.widths, 200.0)
    assert np.allclose(t.center_offsets, 100.0)
    assert "optimization" not in t.meta


def _varying_angle_curve(surface, psi0, psi1, n=121):
    """A curve on the cylinder whose angle to the generators runs from psi0 to psi1."""
    z = np.linspace(-300.0, 300.0, n)
    psi = np.linspace(psi0, psi1, n)
    dphi = np.tan(psi) / R
    phi = np.concatenate([[0.0], np.cumsum(0.5 * (dphi[1:] + dphi[:-1]) * np.diff(z))])
    p = np.stack([R * np.cos(phi), R * np.sin(phi), z], 1)
    T = np.stack([-R * np.sin(phi) * dphi, R * np.cos(phi) * dphi, np.ones_like(z)], 1)
    N = np.stack([np.cos(phi), np.sin(phi), 0 * z], 1)
    return _curve(surface, p, T / np.linalg.norm(T, axis=1)[:, None], N), psi


def test_threshold_deletes_near_tangent_rulings_and_fills_them(cyl):
    c, psi = _varying_angle_curve(cyl, math.radians(5), math.radians(60))
    thr = math.radians(20)
    t = S.tangent_developable(cyl, [c], width=100.0, threshold=thr, optimize=False,
                              spacing=None, gaps="fill")[0]
    # the conjugate of T on a cylinder is the generator, at angle psi from T
    expected = int(np.sum(psi < thr))
    assert abs(t.meta["deleted_rulings"] - expected) <= 1
    T = c.tangents
    ang = np.arccos(np.abs(np.einsum("ij,ij->i", t.rulings, T)))
    assert np.min(ang) >= thr - 1e-3
    kept = ~t.meta["deleted_mask"]
    assert np.min(np.abs(t.rulings[kept, 2])) > 1 - 1e-4
    # a smaller threshold deletes fewer rulings
    t2 = S.tangent_developable(cyl, [c], width=100.0, threshold=math.radians(10),
                               optimize=False, spacing=None, gaps="fill")[0]
    assert t2.meta["deleted_rulings"] < t.meta["deleted_rulings"]


def test_conjugate_rulings_match_analytic_hessian(roof_setup):
    s, cs = roof_setup
    for c in (cs[1], cs[6]):
        x, y = c.points[:, 0], c.points[:, 1]
        _, fx, fy, fxx, fxy, fyy = roof_f(x, y)
        T = c.tangents
        hx = fxx * T[:, 0] + fxy * T[:, 1]
        hy = fxy * T[:, 0] + fyy * T[:, 1]
        U = np.stack([-hy, hx, fx * -hy + fy * hx], 1)  # Tᵀ Hess U = 0, lifted to the graph
        U /= np.linalg.norm(U, axis=1)[:, None]
        for method in ("discrete", "curvature"):
            r, ok = S.conjugate_rulings(s, c, method)
            assert ok.all()
            err = np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", r, U)), 0, 1)))
            assert np.median(err) < 2.0, method
            assert np.max(err[2:-2]) < 8.0, method


def test_roof_tangent_developable_far_less_curved_than_binormal(roof_setup):
    s, cs = roof_setup
    spacing = 100.0
    td = S.tangent_developable(s, cs, width=2 * spacing)
    assert [t.meta["curve_index"] for t in td] == [0, 2, 4, 6, 8]
    bn = [S.binormal(s, cs[t.meta["curve_index"]], 2 * spacing) for t in td]
    k_td = max(t.meta["abs_gaussian_max"] for t in td)
    k_bn = max(b.meta["abs_gaussian_max"] for b in bn)
    assert k_td < 0.1 * k_bn, (k_td, k_bn)
    for t in td:
        dev = t.meta["developability"]
        assert dev["after"]["abs_gaussian_max"] <= dev["before"]["abs_gaussian_max"] \
            + 1e-2 * k_bn
        assert t.meta["optimization"]["cost_final"] < t.meta["optimization"]["cost_initial"]
    # one joint problem for all panels: trims of 5 panels, the 4 seams tied
    assert td[0].meta["optimization"]["unknowns"] == sum(2 * len(t) for t in td)
    assert td[0].meta["optimization"]["seams"] == 4
    # the panels tile the roof almost watertight (Fig. 12): seams within 2% of the width
    ev = S.evaluate(td, s)
    assert len(ev.seams) == 4
    assert ev.max_gap < 0.02 * 2 * spacing and ev.max_overlap < 0.02 * 2 * spacing
    assert min(se.coverage for se in ev.seams) > 0.8
    d = ev.to_dict()
    assert d["abs_gaussian_max"] == pytest.approx(k_td)


def test_paper_weights_without_developability_term(roof_setup):
    s, cs = roof_setup
    a = S.tangent_developable(s, cs[:3], width=200.0, weights={"developable": 0.0},
                              optimize="free")[0]
    b = S.tangent_developable(s, cs[:3], width=200.0, optimize="free")[0]
    assert a.meta["optimization"]["weights"]["developable"] == 0.0
    for t in (a, b):  # the free optimum pulls the trims onto the neighbour geodesics
        assert t.meta["fit"]["after"]["neighbour_distance_max"] \
            < t.meta["fit"]["before"]["neighbour_distance_max"]
    # keeping the quads planar gives a more developable panel than the paper's terms alone
    assert b.meta["abs_gaussian_max"] < a.meta["abs_gaussian_max"]


def test_curves_out_of_order_warn_and_the_farther_neighbour_is_ignored(roof_setup):
    s, cs = roof_setup
    # curve 2 (cs[2]) has its neighbours cs[4] (200 mm off) and cs[5] (300 mm) on one side
    with pytest.warns(RuntimeWarning, match="same side of it; its panel ignores curve 3"):
        td = S.tangent_developable(s, [cs[3], cs[4], cs[2], cs[5]], width=200.0,
                                   optimize=False)
    t = next(t for t in td if t.meta["curve_index"] == 2)
    assert t.meta["neighbours"]["ignored"] == 3
    # trimmed at cs[4] on one side (within WIDE_SIDE = 3 half widths), at width/2 =
    # 100 mm on the other
    assert sorted(t.meta["trim"].values()) == ["neighbour", "width"]
    off = t.center_offsets if t.meta["trim"]["left"] == "width" else t.widths - t.center_offsets
    assert np.allclose(off, 100.0)
    with pytest.raises(GeometryError, match="same side of it and no width"), \
            pytest.warns(RuntimeWarning, match="same side"):
        S.tangent_developable(s, [cs[3], cs[4], cs[2], cs[5]], optimize=False)


def test_a_seam_curve_beyond_a_hole_is_not_reached(roof_setup):
    """Under gaps="cut" a ruling reaches its seam curve only within WIDE_SIDE half widths
    across (tangent_trim._trim): a curve 400 mm off is the seam of a 300 mm panel (3 ×
    150 = 450 mm) but not of a 200 mm one (3 × 100 = 300 mm), which is trimmed at half
    its width instead (the half tunnel at 500 mm had panels 4-7 m wide, trimmed at a
    curve beyond a hole of the pattern)."""
    from fabkit.strips.tangent_trim import WIDE_SIDE
    s, cs = roof_setup
    assert WIDE_SIDE == 3.0
    wide = S.tangent_developable(s, [cs[2], cs[6]], width=300.0, optimize=False)[0]
    assert "neighbour" in wide.meta["trim"].values()
    assert np.median(wide.widths) > 400.0
    narrow = S.tangent_developable(s, [cs[2], cs[6]], width=200.0, optimize=False)[0]
    assert sorted(narrow.meta["trim"].values()) == ["width", "width"]
    assert np.allclose(narrow.widths, 200.0, rtol=1e-6)


# ---------------------------------------------------------------------------- evaluation
def _flat_strip(y0, y1, sid, n=41):
    x = np.linspace(-200.0, 200.0, n)
    left = np.stack([x, np.full_like(x, y1), 0 * x], 1)
    right = np.stack([x, np.full_like(x, y0), 0 * x], 1)
    return Strip(0.5 * (left + right), left, right, np.tile([0, 0, 1.0], (n, 1)), id=sid)


@pytest.mark.parametrize(("b0", "gap"), [(110.0, 10.0), (90.0, -10.0), (100.0, 0.0)])
def test_seam_gap_and_overlap_on_plane(b0, gap):
    s = plane(width=1000.0, height=1000.0, resolution=11)
    a = _flat_strip(0.0, 100.0, "A")
    b = _flat_strip(b0, b0 + 100.0, "B")
    ev = S.evaluate([a, b], s)
    (se,) = ev.seams
    assert se.max_gap == pytest.approx(max(gap, 0.0), abs=1e-9)
    assert se.max_overlap == pytest.approx(max(-gap, 0.0), abs=1e-9)
    assert se.gap_area == pytest.approx(max(gap, 0.0) * 400.0, rel=1e-9, abs=1e-9)
    assert se.overlap_area == pytest.approx(max(-gap, 0.0) * 400.0, rel=1e-9, abs=1e-9)
    assert se.coverage == pytest.approx(1.0)
    assert se.max_step < 1e-9
    assert ev.panels[0].abs_gaussian_max == 0.0
    assert ev.panels[0].deviation_max < 1e-9
    assert math.isinf(ev.panels[0].rho_min) and ev.to_dict()["panels"][0]["rho_min"] is None



def test_all_seams_at_once_give_each_seam_its_own_values():
    # four panels with different gaps, widths (different medians and reaches) and
    # sample counts, wavy edges; the second is so narrow that the next seam's edge lies
    # within the first seam's reach (a search mixing seams would pick it where the
    # first seam's own edge ends): the batched seams (one k-d tree pair, per-seam sums)
    # equal the seams evaluated one by one, bit for bit
    from fabkit.strips import evaluation as ST

    rng = np.random.default_rng(5)
    ss, y = [], 0.0
    for i, (w, n) in enumerate([(40.0, 9), (12.0, 7), (40.0, 11), (35.0, 8)]):
        x = np.sort(rng.uniform(-200.0, 200.0, n))
        wav = 2.0 * np.sin(x / 37.0 + i)
        left = np.stack([x, y + w + wav, 0 * x], 1)
        right = np.stack([x, y + wav, 0 * x], 1)
        ss.append(Strip(0.5 * (left + right), left, right, np.tile([0, 0, 1.0], (n, 1)),
                        id=f"P{i}"))
        y += w + rng.uniform(-3.0, 3.0)
    s = plane(width=1000.0, height=1000.0, resolution=11)
    pairs = ST._neighbour_pairs(ss)
    each = [ST._seam(a, b, s) for a, b in pairs]
    together = S.evaluate(ss, s).seams
    assert len(together) == len(each) == 3
    assert together == each
    assert np.array_equal(ST._group_medians([np.array([3.0, 1.0]), np.array([5.0, 2, 9])]),
                          [2.0, 5.0])



def test_batched_curvature_and_facing_edges_equal_each_panels_own():
    # panels of every branch of Strip._ruled_terms: irregular samples, a cluster of
    # samples far closer than the others (the _spaced scan drops some and gives them
    # their neighbour's terms), evenly spaced ones (numpy's uniform formula), 2 rulings
    # (first-order differences), one with its terms kept already; twisted rulings so K
    # is not 0. The batch gives each panel the values of its own methods, bit for bit,
    # and the facing edges of every pair are the ones _facing_edge picks pair by pair.
    from fabkit.strips import evaluation as ST
    from fabkit.strips.strip import _spaced

    rng = np.random.default_rng(11)
    ss = []
    for i, n in enumerate([9, 12, 7, 2, 10, 6]):
        x = np.sort(rng.uniform(0.0, 300.0, n))
        if i == 1:
            x[4:8] = x[4] + np.array([0.0, 1e-3, 2e-3, 3e-3])
        if i == 2:
            x = np.linspace(0.0, 300.0, n)
        z = 0.002 * (x - 150.0) ** 2 + 3.0 * i
        tw = 0.3 * np.sin(x / 50.0 + i)
        half = np.stack([0 * x, 20.0 * np.cos(tw), 20.0 * np.sin(tw)], 1)
        y = 45.0 * i + rng.uniform(-2, 2, n)
        if i == 1:
            y[4:8] = y[4]
        c = np.stack([x, y, z], 1)
        ss.append(Strip(c, c + half, c - half, np.tile([0, 0, 1.0], (n, 1)), id=f"P{i}"))
    ss[4].gaussian_extreme()  # its terms are kept
    assert not _spaced(ss[1].arc_length).all()
    kmax, kmean = ST._curvature_maxima(ss)
    for s, km, kn in zip(ss, kmax, kmean, strict=True):
        assert km == float(np.abs(s.gaussian_extreme()).max())
        assert kn == float(np.abs(s.gaussian_curvature()).mean())
    assert min(kmax) > 0  # twisted: the comparison is not of zeros
    pairs = [(ss[i], ss[i + 1]) for i in range(len(ss) - 1)] + [(ss[3], ss[0])]
    trees: dict = {}
    each = [(ST._facing_edge(a, b, trees)[0], ST._facing_edge(b, a, trees)[0])
            for a, b in pairs]
    together = ST._facing_edges(pairs)  # compiled nearest rulings (with numba)
    assert all(x[0] is y[0] and x[1] is y[1] for x, y in zip(each, together, strict=True))
    with pytest.MonkeyPatch.context() as mp:  # the k-d tree vote in two halves
        mp.setattr(ST, "numba_nearest_kernel", lambda: None)
        halves = ST._facing_edges(pairs)
    assert all(x[0] is y[0] and x[1] is y[1] for x, y in zip(each, halves, strict=True))
    assert {id(e[0]) for e in together} != {id(p[0].left) for p in pairs}  # both sides occur


@pytest.mark.parametrize("dx", [-1e-6, 1e-6, 3.3, -27.5])
def test_seam_coverage_is_the_overlap_length(dx):
    # B's edge is A's edge slid by dx along the seam: they face each other over 400 − |dx|
    # of A's 400 mm, also when |dx| is a micrometre or not a multiple of the 10 mm samples
    s = plane(width=1000.0, height=1000.0, resolution=11)
    a = _flat_strip(0.0, 100.0, "A")
    b = _flat_strip(100.0, 200.0, "B")
    sh = np.array([dx, 0.0, 0.0])
    b = Strip(b.center + sh, b.left + sh, b.right + sh, b.normals, id="B")
    (se,) = S.evaluate([a, b], s).seams
    assert se.coverage == pytest.approx(1.0 - abs(dx) / 400.0, abs=1e-12)


def test_plot_strips_writes_colour_map(cyl, tmp_path):
    import matplotlib.image as mpimg
    st = S.binormal(cyl, helix(cyl), 400.0)
    out = tmp_path / "k.png"
    plot_strips([st], out)
    img = mpimg.imread(out)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    rgb = (img[..., :3] * 255).astype(int)
    colours = {tuple(c) for c in rgb.reshape(-1, 3)[::7]}
    assert len(colours) > 20  # a colour map, not a blank canvas
    # red (|K| max at the centre line) and blue-ish (smaller |K| at the edges) both appear
    assert np.any((rgb[..., 0] > 150) & (rgb[..., 2] < 80))
    assert list(tmp_path.iterdir()) == [out]  # written atomically, no leftovers


def test_resample_uniform_on_surface(cyl):
    c = helix(cyl, n=37)
    r = S.resample_for_panels(cyl, c, 10.0)
    seg = np.linalg.norm(np.diff(r.points, axis=0), axis=1)
    assert seg.max() - seg.min() < 1e-3 * seg.mean()  # uniform along the polyline
    assert seg.mean() <= 10.0
    assert np.allclose(r.points[[0, -1]], c.points[[0, -1]], atol=0.5)  # mesh chord error
    assert np.allclose(cyl.point_at(r.faces, r.barycentric), r.points, atol=1e-6)
    assert np.allclose(np.einsum("ij,ij->i", r.tangents, r.normals), 0, atol=1e-12)
    assert r.meta["resampled"] == 10.0


# ---------------------------------------------------------------------------- convenience
def test_strips_from_pattern(roof_setup):
    s, cs = roof_setup
    bn = S.strips_from_pattern(s, cs[:4], 100.0)
    assert [b.id for b in bn] == ["S0", "S1", "S2", "S3"]
    pattern = SimpleNamespace(curves=cs[:5])
    td = S.strips_from_pattern(s, pattern, 100.0, method="tangent-developable",
                               optimize=False, spacing=100.0)
    assert [t.id for t in td] == ["S0", "S1", "S2"]
    assert all(t.curve.meta["resampled"] == 100.0 for t in td)


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("width", [0.0, -2.0, float("nan"), "wide"])
def test_bad_width(cyl, width):
    c = helix(cyl, n=11)
    with pytest.raises(InvalidInput, match="width must be"):
        S.binormal(cyl, c, width)
    with pytest.raises(InvalidInput, match="width must be"):
        S.tangent_developable(cyl, [c], width=width)


@pytest.mark.parametrize("thr", [0.0, -0.1, math.pi / 2, 2.0, float("nan")])
def test_bad_threshold(cyl, thr):
    with pytest.raises(InvalidInput, match=r"threshold must be in \(0°, 90°\)"):
        S.tangent_developable(cyl, [helix(cyl, n=11)], width=10.0, threshold=thr)


def test_short_curve(cyl):
    c = helix(cyl, n=11)
    one = SurfaceCurve(c.points[:1], c.faces[:1], c.barycentric[:1], c.tangents[:1],
                       c.normals[:1])
    with pytest.raises(InvalidInput, match="at least 2 points, got 1"):
        S.binormal(cyl, one, 10.0)
    with pytest.raises(InvalidInput, match=r"curves\[1\] must have at least 2 points"):
        S.tangent_developable(cyl, [c, one], width=10.0)
    k = len(c)
    dot = SurfaceCurve(np.repeat(c.points[:1], k, 0), np.repeat(c.faces[:1], k),
                       np.repeat(c.barycentric[:1], k, 0), c.tangents, c.normals)
    with pytest.raises(InvalidInput, match="zero length"):
        S.binormal(cyl, dot, 10.0)


def test_other_bad_input(cyl, tmp_path):
    c = helix(cyl, n=11)
    with pytest.raises(InvalidInput, match="at least one curve"):
        S.tangent_developable(cyl, [])
    with pytest.raises(InvalidInput, match="width is needed for a single curve"):
        S.tangent_developable(cyl, [c])
    with pytest.raises(InvalidInput, match="conjugate must be one of"):
        S.tangent_developable(cyl, [c], width=10.0, conjugate="jet")
    with pytest.raises(InvalidInput, match="unknown optimisation weight 'smoothness'"):
        S.tangent_developable(cyl, [c], width=10.0, weights={"smoothness": 1.0})
    with pytest.raises(InvalidInput, match="weights"):
        S.tangent_developable(cyl, [c], width=10.0, weights={"smooth": -1.0})
    with pytest.raises(InvalidInput, match="method must be one of binormal, tangent-developable"):
        S.strips_from_pattern(cyl, [c], 10.0, method="geodesic")
    with pytest.raises(InvalidInput, match="width is needed for method 'binormal'"):
        S.strips_from_pattern(cyl, [c], None)
    with pytest.raises(InvalidInput, match="must be a SurfaceCurve"):
        S.binormal(cyl, np.zeros((4, 3)), 10.0)
    with pytest.raises(InvalidInput, match="strips must hold at least one"):
        S.evaluate([])
    with pytest.raises(InvalidInput, match=r"must end in \.png"):
        plot_strips([S.binormal(cyl, c, 10.0)], tmp_path / "k.svg")
    with pytest.raises(InvalidInput, match="spacing must be > 0"):
        S.resample_for_panels(cyl, c, 0.0)
    with pytest.raises(InvalidInput, match="spacing must be a length > 0, 'auto' or None"):
        S.tangent_developable(cyl, [c], width=10.0, spacing="fine")
    with pytest.raises(InvalidInput, match="binormal' takes no options"):
        S.strips_from_pattern(cyl, [c], 10.0, threshold=0.3)
    bad = SurfaceCurve(c.points, c.faces, c.barycentric, c.normals, c.normals)
    with pytest.raises(InvalidInput, match="parallel to the surface normal"):
        S.binormal(cyl, bad, 10.0)
    # every error is a FabkitError and a ValueError
    with pytest.raises(FabkitError):
        S.binormal(cyl, c, -1.0)
    with pytest.raises(ValueError, match="width"):
        S.binormal(cyl, c, -1.0)


def test_trim_jacobian_matches_finite_differences(roof_setup):
    # step 4's analytic sparse Jacobian against central differences of its residuals
    s, cs = roof_setup
    st = S.tangent_developable(s, cs[:5], spacing=150.0, optimize=False)[1]
    p, A0, B0 = st.center, st.left, st.right
    lam = np.linalg.norm(A0 - p, axis=1) / np.linalg.norm(B0 - A0, axis=1)
    k = len(p)
    nb = (np.asarray(cs[st.meta["neighbours"]["left"]].points),
          np.asarray(cs[st.meta["neighbours"]["right"]].points))
    prob = TO._TrimProblem(s, p, lam, nb, (np.ones(k, bool), np.ones(k, bool)), A0, B0,
                          dict(S.DEFAULT_WEIGHTS))
    rng = np.random.default_rng(3)
    x = prob.x0 + rng.normal(scale=2.0, size=prob.x0.shape)
    J = prob.jac(x).toarray()
    h = 1e-4
    Jfd = np.empty_like(J)
    for j in range(len(x)):
        e = np.zeros_like(x)
        e[j] = h
        Jfd[:, j] = (prob.fun(x + e) - prob.fun(x - e)) / (2 * h)
    row_err = np.max(np.abs(J - Jfd), axis=1) / (np.max(np.abs(Jfd), axis=1) + 1e-12)
    # exact wherever closest points stay inside their face / segment
    assert np.mean(row_err < 1e-6) > 0.99
    assert J.shape == (len(prob.fun(x)), 6 * k)


def test_overhang_beyond_the_boundary_is_not_deviation():
    s = plane(width=1000.0, height=1000.0, resolution=11)
    ev = S.evaluate([_flat_strip(400.0, 600.0, "O")], s)
    (p,) = ev.panels
    assert p.overhang_max == pytest.approx(100.0)
    assert p.overhang_fraction == pytest.approx(0.4)  # y = 550 and 600 of 400..600
    assert p.deviation_max < 1e-9
    assert ev.to_dict()["overhang_max"] == pytest.approx(100.0)


PSI2 = math.radians(30.0)


def _broken_helix(surface, psi1=PSI, psi2=PSI2, n=41, length=400.0):
    """Two helix pieces at different angles joined at a breakpoint (piecewise geodesic)."""
    s = np.linspace(0.0, length, n)
    phi1, z1 = s * math.sin(psi1) / R, s * math.cos(psi1) - 300.0
    phi2 = phi1[-1] + s[1:] * math.sin(psi2) / R
    z2 = z1[-1] + s[1:] * math.cos(psi2)
    phi, z = np.concatenate([phi1, phi2]), np.concatenate([z1, z2])
    psi = np.concatenate([np.full(n, psi1), np.full(n - 1, psi2)])
    p = np.stack([R * np.cos(phi), R * np.sin(phi), z], 1)
    T = np.stack([-np.sin(psi) * np.sin(phi), np.sin(psi) * np.cos(phi), np.cos(psi)], 1)
    N = np.stack([np.cos(phi), np.sin(phi), 0 * phi], 1)
    loc = surface.locate(p)
    return SurfaceCurve(p, loc.faces, loc.barycentric, T, N, breakpoints=[n - 1])


def test_broken_geodesic_gives_one_panel_per_piece(cyl):
    c = _broken_helix(cyl)
    psi2 = math.radians(30)
    tau2 = math.sin(psi2) * math.cos(psi2) / R
    a, b = S.strips_from_pattern(cyl, [c], 200.0)
    assert (a.id, b.id) == ("S0", "S1")
    assert (a.meta["piece"], b.meta["piece"]) == (0, 1)
    assert np.allclose(a.meta["gaussian"], -TAU ** 2, rtol=0.02)
    assert np.allclose(b.meta["gaussian"], -tau2 ** 2, rtol=0.02)
    assert np.allclose(a.center[-1], b.center[0])  # the panels meet at the breakpoint
    # one panel across the breakpoint has a spurious spike of |K| at the kink
    (whole,) = S.strips_from_pattern(cyl, [c], 200.0, split_at_breakpoints=False)
    assert whole.meta["abs_gaussian_max"] > 2 * TAU ** 2
    td = S.tangent_developable(cyl, [c], width=200.0)
    assert [t.meta["piece"] for t in td] == [0, 1]
    for t in td:
        assert np.min(np.abs(t.rulings[:, 2])) > 1 - 1e-4
    # resampling keeps the breakpoint as a sample
    r = S.resample_for_panels(cyl, c, 15.0)
    assert len(r.breakpoints) == 1
    assert np.allclose(r.points[r.breakpoints[0]], c.points[40], atol=0.5)


def test_gaussian_curvature_ignores_near_duplicate_samples(cyl):
    # a traced geodesic may have two samples a hair apart (an edge crossed next to a
    # vertex); the panel's K must not blow up there
    c = helix(cyl, n=61)
    p = c.points.copy()
    p[30] = p[29] + 1e-4 * (p[30] - p[29])  # 0.01 % of a step after sample 29
    loc = cyl.locate(p)
    T = c.tangents.copy()
    T[30] = T[29]
    bad = SurfaceCurve(loc.points, loc.faces, loc.barycentric, T, c.normals)
    st = S.binormal(cyl, bad, 300.0)
    assert np.allclose(st.meta["gaussian"], -TAU ** 2, rtol=0.05)


def test_panels_on_an_evolved_pattern():
    # the real pipeline: evolution-method pattern (piecewise geodesics) -> panels
    from fabkit import patterns
    s = roof(resolution=31)
    w = 400.0
    pat = patterns.evolve(s, width=w)
    n_pieces = sum(len(c.breakpoints) + 1 for c in pat.curves)
    bn = S.strips_from_pattern(s, pat, w)
    assert [b.id for b in bn] == [f"S{j}" for j in range(len(bn))]
    assert len(bn) <= n_pieces
    assert all(len(b.curve.breakpoints) == 0 for b in bn)
    assert sorted({b.meta["curve_index"] for b in bn}) == list(range(len(pat.curves)))
    ev = S.evaluate(bn, s)
    assert ev.seams and all(0 < se.coverage <= 1 for se in ev.seams)
    assert ev.deviation_max < 0.1 * w
    td = S.strips_from_pattern(s, pat.curves[:3], w, method="tangent-developable")
    assert {t.meta["curve_index"] for t in td} == {0, 2}
    k_td = np.median([t.meta["abs_gaussian_max"] for t in td])
    k_bn = np.median([b.meta["abs_gaussian_max"] for b in bn if b.meta["curve_index"] in (0, 2)])
    assert k_td < k_bn


@settings(max_examples=25, deadline=None)
@given(seed=hst.integers(0, 2 ** 31 - 1), scale=hst.floats(0.05, 20.0),
       shift=hst.tuples(*[hst.floats(-1e3, 1e3)] * 3))
def test_panel_gaussian_curvature_is_similarity_equivariant(seed, scale, shift):
    # K of the ruled panel does not see rigid motions and scales as 1/s²
    from scipy.spatial.transform import Rotation
    u = np.linspace(-1.0, 1.0, 41)
    left = np.stack([u, 0 * u, 0 * u], 1)
    right = np.stack([u, np.ones_like(u), u], 1)
    normals = np.tile([0, 0, 1.0], (len(u), 1))
    a = Strip(0.5 * (left + right), left, right, normals)
    Rm = Rotation.random(random_state=seed).as_matrix()

    def move(x):
        return scale * x @ Rm.T + np.asarray(shift)

    b = Strip(move(a.center), move(a.left), move(a.right), normals @ Rm.T)
    f = [0.0, 0.5, 1.0]
    assert np.allclose(b.gaussian_curvature(f) * scale ** 2, a.gaussian_curvature(f),
                       rtol=1e-6, atol=1e-12)
    assert np.allclose(b.gaussian_extreme() * scale ** 2, a.gaussian_extreme(), rtol=1e-6)
    assert np.array_equal(b.singular_rulings(), a.singular_rulings())


def test_binormal_uses_smooth_normals_for_face_normal_curves(roof_setup):
    s, cs = roof_setup
    c = cs[2]
    fn = np.asarray(s.face_normals)[c.faces]
    T = c.tangents - np.einsum("ij,ij->i", c.tangents, fn)[:, None] * fn
    faced = SurfaceCurve(c.points, c.faces, c.barycentric, T, fn, meta={"normals": "face"})
    smooth = S.binormal(s, c, 200.0)
    auto = S.binormal(s, faced, 200.0)
    raw = S.binormal(s, faced, 200.0, normals="curve", smooth=False)
    smoothed = S.binormal(s, faced, 200.0, normals="curve")  # jet normals, smoothed
    assert smoothed.meta["abs_gaussian_max"] < 2 * smooth.meta["abs_gaussian_max"]
    assert auto.meta["abs_gaussian_max"] < 2 * smooth.meta["abs_gaussian_max"]
    assert raw.meta["abs_gaussian_max"] > 10 * smooth.meta["abs_gaussian_max"]
    with pytest.raises(InvalidInput, match="normals must be one of"):
        S.binormal(s, c, 200.0, normals="vertex")


def test_turning_rate_limit_keeps_the_fan_regular():
    # planar fan along the x-axis (T = x, N = z, B = T × N = −y), rulings ±100 long
    u = np.linspace(-200.0, 200.0, 201)
    th = np.where(np.abs(u) < 10, np.pi / 2 + 0.05 * u, np.pi / 2 + 0.5 * np.sign(u))
    T, B = np.array([1.0, 0, 0]), np.array([0, -1.0, 0])

    def fan(theta):
        r = np.cos(theta)[:, None] * T + np.sin(theta)[:, None] * B
        c = np.stack([u, 0 * u, 0 * u], 1)
        return Strip(c, c + 100 * r, c - 100 * r, np.tile([0, 0, 1.0], (len(u), 1)))

    assert fan(th).singular_rulings().any()  # turns 0.05 rad/mm; at most sin θ/100 allowed
    lim = SM._limit_turning(u, th, np.full_like(u, 100.0), np.full_like(u, -100.0), 0.9)
    assert not fan(lim).singular_rulings().any()
    bound = 0.9 * np.maximum(np.sin(lim[:-1]), np.sin(lim[1:])) / 100 * np.diff(u)
    assert np.all(np.abs(np.diff(lim)) <= bound + 1e-9)
    far = np.abs(u) > 150  # the constant stretches away from the turn stay untouched
    assert np.allclose(lim[far], th[far])


def _trim_plans(td, cs):
    """The joint trim's plans of tangent-developable panels ``td`` on curves ``cs``."""
    from fabkit.strips.trim_opt import TrimPlan
    plans = []
    for t in td:
        r = (t.left - t.right) / t.widths[:, None]
        q = t.right + np.einsum("ij,ij->i", t.center - t.right, r)[:, None] * r
        nb = {1.0: t.meta["neighbours"]["left"], -1.0: t.meta["neighbours"]["right"]}
        poly = {sd: None if j is None else np.asarray(cs[j].points) for sd, j in nb.items()}
        has = {sd: np.full(len(t), j is not None) for sd, j in nb.items()}
        v = {1.0: np.einsum("ij,ij->i", t.left - q, r), -1.0: np.einsum("ij,ij->i", t.right - q, r)}
        plans.append(TrimPlan(q, r, np.asarray(t.normals), v, has, nb, poly))
    return plans


def test_joint_trim_jacobian_matches_finite_differences(roof_setup):
    # the joint step 4 (trims of all panels, seams tied): analytic sparse Jacobian
    # against central differences of its residuals
    from fabkit.strips.trim_opt import _Joint
    s, cs = roof_setup
    td = S.tangent_developable(s, cs[:5], spacing=150.0, optimize=False)
    plans = _trim_plans(td, cs)
    prob = _Joint(plans, dict(S.DEFAULT_WEIGHTS))
    assert len(prob.pairs) == 2  # curves 1 and 3 are seams of two panels each
    rng = np.random.default_rng(5)
    x = prob.x0 + rng.normal(scale=1.0, size=prob.x0.shape)
    cols = rng.choice(len(x), size=40, replace=False)  # 40 of the unknowns, for time
    J = prob.jac(x).toarray()[:, cols]
    h = 1e-4
    Jfd = np.empty_like(J)
    for n, j in enumerate(cols):
        e = np.zeros_like(x)
        e[j] = h
        Jfd[:, n] = (prob.fun(x + e) - prob.fun(x - e)) / (2 * h)
    touched = np.max(np.abs(Jfd), axis=1) > 0
    row_err = (np.max(np.abs(J - Jfd), axis=1) / (np.max(np.abs(Jfd), axis=1) + 1e-12))[touched]
    # exact wherever a closest point stays inside its segment of the neighbour polyline
    # (measured: median 1e-10, every row below 1e-4)
    assert np.median(row_err) < 1e-6
    assert np.mean(row_err < 1e-4) > 0.95


def test_joint_seam_pairs_are_the_dense_scan_of_every_segment(roof_setup):
    """_Joint._seam_pairs ties each edge point to the closest crossing of the facing
    edge within a quarter of the width, found through k-d trees
    (evaluation._closest_crossings_many); the same as scanning every segment."""
    from fabkit.strips.trim_opt import _Joint
    s, cs = roof_setup
    td = S.tangent_developable(s, cs[:7], spacing=150.0, optimize=False)
    plans = _trim_plans(td, cs)
    prob = _Joint(plans, dict(S.DEFAULT_WEIGHTS))
    wref = float(np.median(np.abs(prob.x0)) * 2)
    assert len(prob.pairs) >= 3
    for ja, sa, jb, sb, ii, jj, sg, u in prob.pairs:
        Ea, Eb = prob.edge(prob.x0, ja, sa), prob.edge(prob.x0, jb, sb)
        t = np.gradient(Ea, axis=0)
        t /= np.linalg.norm(t, axis=1)[:, None]
        d0 = np.einsum("imj,ij->im", Eb[None, :-1] - Ea[:, None], t)
        d1 = np.einsum("imj,ij->im", Eb[None, 1:] - Ea[:, None], t)
        cross = (d0 * d1 <= 0) & (d0 != d1)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.where(cross, d0 / (d0 - d1), 0.0)
        Y = (1 - lam)[..., None] * Eb[None, :-1] + lam[..., None] * Eb[None, 1:]
        dist = np.where(cross, np.linalg.norm(Y - Ea[:, None], axis=2), np.inf)
        j_ref = np.argmin(dist, axis=1)
        i_ref = np.flatnonzero(dist[np.arange(len(Ea)), j_ref] < 0.25 * wref)
        assert ii.tolist() == i_ref.tolist()
        assert jj.tolist() == j_ref[i_ref].tolist()
        np.testing.assert_allclose(sg, lam[i_ref, j_ref[i_ref]], atol=1e-9)
        assert np.allclose(np.linalg.norm(u, axis=1), 1.0)


def test_bad_optimize_mode(cyl):
    with pytest.raises(InvalidInput, match="optimize must be True, False or one of trim, free"):
        S.tangent_developable(cyl, [helix(cyl, n=11)], width=10.0, optimize="joint")


def test_merging_a_near_twin_ruling_keeps_the_curve_so_mechanics_uses_the_surface(cyl):
    """A ruling dropped as the near twin of its predecessor (trim.merge_close_rulings)
    must not lose the guiding curve: without it κ and θ come from the polyline's
    turning angles, which spike at the merged ruling (the roof's S8 in the README
    check went from bending utilisation 0.17 to 3.6). On the cylinder helix the normal
    curvature is sin²ψ/R and the geodesic torsion sinψ·cosψ/R at every ruling."""
    from fabkit.strips.mechanics import strip_mechanics
    from fabkit.strips.trim import merge_close_rulings
    c = helix(cyl, n=61)
    p = c.points.copy()
    p[30] = p[29] + 1e-5 * (p[30] - p[29])      # a near twin of sample 29
    loc = cyl.locate(p)
    T = c.tangents.copy()
    T[30] = T[29]
    st = S.binormal(cyl, SurfaceCurve(loc.points, loc.faces, loc.barycentric, T, c.normals),
                    100.0)
    merged, n = merge_close_rulings(st, surface=cyl)
    assert n == 1 and len(merged) == 60 and len(merged.curve) == 60
    m = strip_mechanics(merged)
    assert m.source == "surface"
    # jitter-free grid, edge/R ~ 0.05: the shape tensor is good to a few per cent
    assert np.allclose(m.curvature, math.sin(PSI) ** 2 / R, rtol=0.05)
    assert np.allclose(m.torsion, TAU, rtol=0.05)


def _oblique_strip(x0, x1, yc, h, sid, seams, row, n=41, angle_deg=25.0):
    """A flat panel on the line y = yc, x ∈ [x0, x1], its rulings at ``angle_deg`` to
    the line (leaning back), reaching y = yc ± h: a tangent developable near the threshold."""
    angle = math.radians(angle_deg)
    x = np.linspace(x0, x1, n)
    c = np.stack([x, np.full_like(x, yc), 0 * x], 1)
    r = np.array([-math.cos(angle), math.sin(angle), 0.0])
    v = h / math.sin(angle)
    return Strip(c, c + v * r, c - v * r, np.tile([0, 0, 1.0], (n, 1)), id=sid,
                 meta={"curve_index": 2 * row, "row": 2 * row, "piece": 0,
                       "neighbours": {"left": seams[0], "right": seams[1], "ignored": None}})


def test_seam_of_oblique_panels_offset_along_the_curve():
    """Two panels on curves 2h apart meeting at the seam between them, the second much
    longer and mostly beyond the first's end, their rulings 25° off the curves: they meet
    exactly
    (no gap, no overlap). A vote of the second's centre points by the first's nearest
    ruling, beyond its end, is decided by the offset along the curve and picked the far
    edge (a full panel width of overlap); the seam curve both name decides it."""
    from fabkit.strips.evaluation import _facing_edges
    s = plane(width=9000.0, height=1500.0, resolution=31)
    h = 100.0
    a = _oblique_strip(0.0, 400.0, -h, h, "A", (1, None), 0)
    b = _oblique_strip(-300.0, 3700.0, h, h, "B", (3, 1), 1, n=161)
    (ea, _), = _facing_edges([(a, b)])
    assert ea is a.right                       # the vote alone: the far edge
    ev = S.evaluate([a, b], s)
    (se,) = ev.seams
    assert (se.a, se.b) == ("A", "B")
    assert se.max_gap < 1e-6 and se.max_overlap < 1e-6
    assert se.coverage > 0.0
