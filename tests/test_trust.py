"""Panel geometry and mechanics on irregular meshes (issue 19), against closed forms.

Every mesh here is a Delaunay triangulation of seeded random (jittered) points on
the exact surface (``tests/_meshes.py``), not a regular grid.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh
from _meshes import cylinder, jittered, paraboloid, paraboloid_gaussian, sphere

from fabkit.geometry.curvature import curvature
from fabkit.geometry.curves import SurfaceCurve
from fabkit.strips import methods as S
from fabkit.strips.mechanics import check_panel, strip_mechanics


# ---------------------------------------------------------------------- 3. curvature
def _interior(s):
    # vertices two rings away from the boundary (a boundary jet rests on half a ring)
    b = s.is_boundary_vertex.copy()
    for _ in range(2):
        e = s.edges_unique
        b[e[b[e[:, 0]], 1]] = True
        b[e[b[e[:, 1]], 0]] = True
    return ~b


@pytest.mark.parametrize("case", ["sphere", "paraboloid", "saddle"])
def test_default_curvature_converges_on_jittered_meshes(case):
    """|K| error (p99 and worst, relative to |K|max) decreases under refinement, and the
    default estimator's |K|max approaches the exact one."""
    if case == "sphere":
        R = 1000.0
        fn, exact = sphere(R, 0.9), (lambda p: np.full(len(p), 1 / R ** 2))
    else:
        b = 1.0e-3 if case == "paraboloid" else -1.0e-3
        fn = paraboloid(1000.0, 1.0e-3, b)
        def exact(p, b=b):
            return (paraboloid_gaussian(p, 1.0e-3, b))
    errs, ratios = [], []
    for n in (13, 25, 49):
        s = jittered(fn, n, seed=11)
        c = s.curvature()
        assert c.estimator == "jet"
        i = _interior(s)
        K, Ke = np.asarray(c.gaussian)[i], exact(s.vertices[i])
        scale = np.abs(Ke).max()
        errs.append(np.abs(K - Ke).max() / scale)
        ratios.append(np.abs(K).max() / scale)
    assert errs[2] < errs[1] < errs[0]
    # measured at n = 49: worst error 0.4 % (sphere), 3.1 % (paraboloid), 2.7 % (saddle);
    # |K|max within 0.4 %
    assert errs[2] < 0.05
    assert abs(ratios[2] - 1) < 0.02
    if case == "saddle":
        # Rusinkiewicz's estimator (the old default) does not converge here: worst error
        # 14.5 % → 17.3 % → 18.3 % over the same meshes (exact on spheres, though)
        rus = curvature(jittered(fn, 49, seed=11), "rusinkiewicz")
        assert np.abs(np.asarray(rus.gaussian)[i] - Ke).max() / scale > 0.1


def test_jittered_cylinder_is_flat_and_its_rulings_are_the_generators():
    R = 500.0
    s = jittered(cylinder(R, 1.6, 1000.0), 33, seed=4)
    c = s.curvature()
    i = _interior(s)
    # measured |K|·R² ≤ 0.0004 (Rusinkiewicz's estimator: 0.055 on this mesh)
    assert np.abs(np.asarray(c.gaussian)[i]).max() < 0.01 / R ** 2
    assert np.abs(np.asarray(c.k1)[i] * R - 1).max() < 0.05
    # the zero-curvature direction is the axis (conjugate to every tangent): measured
    # 0.03° at worst (Rusinkiewicz's estimator: 4.8°; the issue saw 7-11°)
    ang = np.degrees(np.arccos(np.clip(np.abs(np.asarray(c.d2)[i, 2]), 0, 1)))
    assert ang.max() < 0.5


# ---------------------------------------------------------------------- 4. binormal
def _helix_geodesic(s, R, psi, length):
    start = np.array([R, 0.0, 0.0])
    d = np.array([0.0, math.sin(psi), math.cos(psi)])
    return s.trace_geodesic(start, d, length)


@pytest.mark.parametrize("n", [17, 33])
def test_binormal_twist_on_a_jittered_cylinder(n):
    """K of a binormal panel along a helix geodesic of a cylinder: across the ruling
    ``K(u) = −τ²/(1 + u²τ²)²`` with ``τ = sin ψ cos ψ / R``; the worst ruling must be
    within 10 % (the issue's goal; measured 1.3 % at n = 17, 0.2 % at n = 33)."""
    R, psi, w = 500.0, math.radians(45.0), 300.0
    s = jittered(cylinder(R, 1.6, 1000.0), n, seed=5)
    c = _helix_geodesic(s, R, psi, 500.0)
    tau = math.sin(psi) * math.cos(psi) / R
    f = np.linspace(0.0, 1.0, 5)
    u = w * f - w / 2
    Kex = -tau ** 2 / (1 + u ** 2 * tau ** 2) ** 2
    st = S.binormal(s, c, w)
    err = np.abs(st.gaussian_curvature(f) / Kex[None, :] - 1)
    assert err.max() < 0.10
    assert st.meta["abs_gaussian_max"] == pytest.approx(tau ** 2, rel=0.10)
    # the frame of the samples as they are (first-order normals) is far off at its worst
    raw = S.binormal(s, c, w, smooth=False)
    assert np.abs(raw.gaussian_curvature(f) / Kex[None, :] - 1).max() > 0.3


# ---------------------------------------------------------------------- 2. in-plane bending
def test_circle_of_latitude_has_geodesic_curvature_cot_theta_over_r():
    R, th = 1000.0, math.radians(30.0)
    s = jittered(sphere(R, 0.9), 25, seed=2)
    ph = np.linspace(-1.2, 1.2, 120)
    p = R * np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph),
                      np.full_like(ph, np.cos(th))], 1)
    loc = s.locate(p)
    T = np.stack([-np.sin(ph), np.cos(ph), 0 * ph], 1)
    c = SurfaceCurve(np.asarray(loc.points), loc.faces, loc.barycentric, T, p / R)
    st = S.binormal(s, c, 100.0)
    m = strip_mechanics(st)
    kg = 1 / math.tan(th) / R
    # measured: every sample within 0.7 % (κ_g from the turning in the developed faces;
    # the smoothed-polyline estimate before: median 1.6 %, ends 7 %)
    assert np.median(m.geodesic_curvature) == pytest.approx(kg, rel=0.05)
    assert np.abs(m.geodesic_curvature / kg - 1).max() < 0.15
    # a traced geodesic through the same point is (nearly) straight in its plane
    g = s.trace_geodesic(np.asarray(loc.points)[60], T[60], 900.0)
    mg = strip_mechanics(S.binormal(s, g, 100.0))
    assert np.median(mg.geodesic_curvature) < 0.05 * kg
    # σ = E κ_g d / 2 enters the check: plywood, d = 100 mm → E κ_g d/2 = 10000·κ_g·50
    chk = check_panel(st, "plywood", thickness=4.0)
    assert chk.in_plane == pytest.approx(10_000 * chk.geodesic_curvature * 50.0)
    assert chk.utilisation["in_plane"] == pytest.approx(chk.in_plane / 40.0)
    assert chk.utilisation["in_plane"] > 0.2  # ≈ 0.43: a real share of the limit
    wide = check_panel(material="plywood", width=500.0, abs_gaussian_max=0.0,
                       geodesic_curvature=kg)
    assert "in_plane" in wide.failed  # 10000·1.73e-3·250 = 4330 N/mm² ≫ 40


# ---------------------------------------------------------------------- 1. §4 from the panels
@pytest.fixture(scope="module")
def para_obj(tmp_path_factory):
    """A near-cylindrical paraboloid (κ1 = 1/2000 mm, κ2 = 1/400 000 mm) on a jittered
    mesh, and a source curve at 45° to its principal directions: |K| ≤ 1.25e-9 /mm²
    (ρ ≥ 28 m), but geodesics at 45° twist with τ_g = (κ1 − κ2)/2, so their binormal
    panels have |K| up to τ_g² (ρ = 2/(κ1 − κ2) = 4.02 m)."""
    s = jittered(paraboloid(3000.0, 2.5e-4, 1.25e-6), 17, seed=3, name="para")
    folder = tmp_path_factory.mktemp("para")
    trimesh.Trimesh(s.vertices, s.faces, process=False).export(folder / "para.obj")
    t = np.linspace(-1400.0, 1400.0, 57)
    x, y = t / math.sqrt(2), -t / math.sqrt(2) + 300.0
    np.savetxt(folder / "source.txt", np.stack([x, y, 2.5e-4 * x * x + 1.25e-6 * y * y], 1))
    return folder


def test_check_judges_the_panels_and_agrees_with_panels(run, tmp_path, para_obj):
    args = [str(para_obj / "para.obj"), "--width", "1000", "--thickness", "4",
            "--source", str(para_obj / "source.txt")]
    chk = run(["check", *args, "--json"], tmp_path)
    data = json.loads(chk.stdout)
    # the design surface alone says yes (measured 2.6 m admissible) ...
    assert data["surface_admissible_width"] > 1000
    # ... the panels themselves do not: ρ_min of the panels is the exact 2/(κ1 − κ2)
    # (measured 4.035 m against 4.020 m)
    rho_exact = 2 / (1 / 2000 - 1 / 400_000)
    assert data["rho_min"] == pytest.approx(rho_exact, rel=0.05)
    assert chk.returncode == 3
    bad = sorted(r["id"] for r in data["table"] if not r["admissible"])
    assert any(r["util_width"] > 1 for r in data["table"])
    # `panels` refuses exactly these panels
    pan = run(["panels", *args, "--formats", "dxf", "--out", str(tmp_path / "out")],
              tmp_path)
    assert pan.returncode == 2
    assert "not admissible" in pan.stderr
    assert f"{len(bad)} panel(s) are not admissible" in pan.stderr
    assert all(i in pan.stderr for i in bad)


# ---------------------------------------------------------------------- 5. tangent developables
def _rays(s, starts, direction, length):
    """Geodesics through ``starts`` both ways along ``direction`` (one curve each)."""
    from fabkit.patterns import join_rays
    loc = s.locate(starts)
    d = np.tile(direction, (len(starts), 1))
    fw = s.trace_geodesics(loc.points, d, np.full(len(starts), length))
    bw = s.trace_geodesics(loc.points, -d, np.full(len(starts), length))
    return [join_rays(s, b, f) for f, b in zip(fw, bw)]


@pytest.fixture(scope="module")
def jittered_cylinder_panels():
    """Five circles of a jittered cylinder (R = 500 mm) 100 mm apart: panels on curves
    0, 2, 4 (200 mm wide), each the cylinder itself (exact answer: K = 0, rulings the
    generators, rails unfold straight)."""
    R = 500.0
    s = jittered(cylinder(R, 1.6, 1000.0), 25, seed=7)
    zs = np.arange(-2, 3) * 100.0
    cs = _rays(s, np.stack([np.full_like(zs, R), 0 * zs, zs], 1), [0.0, 1.0, 0.0], 300.0)
    return s, cs, R


def test_tangent_developables_on_a_jittered_cylinder(jittered_cylinder_panels):
    """Issue 19's goals: |K| ≤ 1e-6 of the surface's (here K = 0: of 1/R², the scale of
    its curvature), deviation and seams ≤ 1 % of the width."""
    s, cs, R = jittered_cylinder_panels
    w = 200.0
    td = S.tangent_developable(s, cs, width=w)
    ev = S.evaluate(td, s)
    # measured |K|max·R² 6e-11, deviation 0.24 % of w (the panel is tangent along the
    # smoothed curve, the mesh's chords dip ~edge²/8R), seams 7e-6 of w
    assert ev.abs_gaussian_max < 1e-6 / R ** 2
    assert ev.deviation_max < 0.01 * w
    assert len(ev.seams) == 2
    assert ev.max_gap < 0.01 * w and ev.max_overlap < 0.01 * w
    for t in td:
        assert t.meta["deleted_rulings"] == 0 and not t.meta["free_step"]
        # rulings along the generators: measured 0.01° at worst
        assert np.degrees(np.arccos(np.abs(t.rulings[:, 2]).min())) < 0.2
    assert td[0].meta["optimization"]["seams"] == 2
    # the discrete conjugate rulings of the first-order normals are far off (|K|·R² 3e-3)
    old = S.tangent_developable(s, cs, width=w, conjugate="discrete")
    assert max(t.meta["abs_gaussian_max"] for t in old) > 1e-6 / R ** 2


def _rail_straightness(panel):
    """Largest distance of each unfolded rail from its fitted line, mm per metre."""
    k = len(panel.outline) // 2
    out = []
    for rail in (panel.outline[:k], panel.outline[k:]):
        c = rail - rail.mean(0)
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        out.append(float(np.abs(c @ vt[1]).max() / (np.ptp(c @ vt[0]) / 1000.0)))
    return out


def test_unfolded_rails_of_a_jittered_cylinder_are_straight(jittered_cylinder_panels):
    """Rails of panels along circles of a cylinder unfold into straight lines (exact);
    the goal is 0.5 mm per metre."""
    from fabkit.fabrication.unfolding import unfold
    s, cs, _ = jittered_cylinder_panels
    for t in S.tangent_developable(s, cs, width=200.0):
        p = unfold(t)
        assert p.meta["method"] == "exact"  # developable to the unfolder's 1e-7
        # measured ≤ 0.10 mm/m (the discrete rulings: up to 0.73 mm/m)
        assert max(_rail_straightness(p)) < 0.5
    for c in cs[1:4]:  # binormal panels along the same circles (B is the axis): 0.11 mm/m
        assert max(_rail_straightness(unfold(S.binormal(s, c, 100.0)))) < 0.5


def test_tangent_developables_on_a_jittered_paraboloid():
    """z = a x² + b y² (|K|max = 4ab at the apex) with geodesics across the weaker
    curvature: |K| ≤ 1e-6 of |K|max, deviation and seams ≤ 1 % of the width."""
    a, b = 2.5e-4, 1.0e-4
    s = jittered(paraboloid(2000.0, a, b), 25, seed=3)
    ys = np.arange(-2, 3) * 120.0
    cs = _rays(s, np.stack([0 * ys, ys, b * ys ** 2], 1), [1.0, 0.0, 0.0], 900.0)
    w = 240.0
    td = S.tangent_developable(s, cs, width=w)
    ev = S.evaluate(td, s)
    kmax = 4 * a * b
    # measured: |K| 3.6e-7 of |K|max, deviation 0.78 % (a tangent developable leaves a
    # doubly curved surface as II(r, r)·v²/2), seams 1.4e-4 of the width
    assert ev.abs_gaussian_max < 1e-6 * kmax
    assert ev.deviation_max < 0.01 * w
    assert ev.max_gap < 0.01 * w and ev.max_overlap < 0.01 * w
    # the paper's free step 4 puts |K| back up (measured 86× on this mesh)
    free = S.tangent_developable(s, cs, width=w, optimize="free")
    assert max(t.meta["abs_gaussian_max"] for t in free) > 3 * ev.abs_gaussian_max
