"""Issue 19, second stop: binormal twist on refined irregular meshes, and the in-plane
curvature of traced geodesics. Meshes are Delaunay triangulations of seeded random
points on the exact surface (``tests/_meshes.py``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _meshes import cylinder, jittered, paraboloid, sphere

from fabkit.geometry.refine import refine_for_width
from fabkit.patterns import join_rays
from fabkit.strips import methods as S

A, B = 2.5e-4, 1.0e-4  # the paraboloid z = A x² + B y² (|K|max = 4AB at the apex)


def _tau_exact(case, p, t):
    """Geodesic torsion II(T, N × T) of the exact surface at points ``p``, tangents ``t``."""
    if case == "cylinder":
        g, hess = p * [1.0, 1.0, 0.0], np.diag([1.0, 1.0, 0.0])
    elif case == "sphere":
        return np.zeros(len(p))
    else:
        g, hess = np.stack([2 * A * p[:, 0], 2 * B * p[:, 1], -np.ones(len(p))], 1), \
            np.diag([2 * A, 2 * B, 0.0])
    gn = np.linalg.norm(g, axis=1)
    n = g / gn[:, None]
    t = t - np.einsum("ij,ij->i", t, n)[:, None] * n
    t /= np.linalg.norm(t, axis=1)[:, None]
    b = np.cross(t, n)
    return np.einsum("ij,jk,ik->i", t, hess, b) / gn


CASES = {  # surface, start, direction, scale of its |K| (1/mm²)
    "cylinder": (cylinder(500.0, 1.6, 1000.0), [500.0, 0, 0], [0, 1.0, 1.0], 1 / 500 ** 2),
    "sphere": (sphere(1000.0, 0.9), [0, 0, 1000.0], [1.0, 0.3, 0], 1 / 1000 ** 2),
    "paraboloid": (paraboloid(2000.0, A, B), [0, 0, 0.0], [1.0, 0.6, 0], 4 * A * B),
}


def _across(s, start, d):
    """The geodesic through ``start`` along ``d``, both ways to the mesh boundary."""
    loc = s.locate(np.atleast_2d(start))
    p, d = np.asarray(loc.points), np.atleast_2d(np.asarray(d, float) / np.linalg.norm(d))
    fw = s.trace_geodesics(p, d, np.array([5000.0]))[0]
    bw = s.trace_geodesics(p, -d, np.array([5000.0]))[0]
    return join_rays(s, bw, fw)


@pytest.mark.parametrize("case", ["cylinder", "sphere", "paraboloid"])
def test_binormal_twist_on_refined_jittered_meshes(case):
    """Binormal panels two refined edges wide on a geodesic that runs to the mesh
    boundary at both ends, on a jittered mesh refined 2× and 4× (what ``panels`` does
    for narrow strips): every ruling's K within 10 % (the issue's goal) of the exact
    −τ_g² (relative to the panel's largest |K|, at least 2 % of the surface's |K|).

    Measured (n = 17, seed 5), refined 2× / 4×: cylinder 1.2 % / 1.0 %, sphere
    0.01 % / 0.00 %, paraboloid 2.6 % / 2.7 % (degree-4 jets of the input; with the
    refined mesh's own degree-2 jets 2.7 % / 3.6 %, 0.02 % / 2.9 %, 7.8 % / 5.5 %).
    Loop subdivision (the refinement before): 97 % / 150 %, 2540 % / 2900 % at the
    boundary, 64 % / 212 %."""
    fn, start, d, kscale = CASES[case]
    s0 = jittered(fn, 17, seed=5)
    e0 = s0.mean_edge_length
    for rounds in (1, 2):
        s, ref = refine_for_width(s0, 3 * e0 / 2 ** rounds * 1.01)
        assert ref.rounds == rounds
        c = _across(s, start, d)
        assert c.hit_boundary
        Ke = -_tau_exact(case, np.asarray(c.points), np.asarray(c.tangents)) ** 2
        K = S.binormal(s, c, 2 * s.mean_edge_length).gaussian_curvature()
        scale = max(float(np.abs(Ke).max()), 0.02 * kscale)
        assert np.abs(K - Ke).max() < 0.10 * scale


def test_refined_sphere_stays_on_the_sphere():
    """Refined vertices lie on the jets of the input, not on its chords: the distance
    from the sphere is far below the sagitta e²/8R that midpoint subdivision leaves
    (measured ≤ 0.11 of it on jittered meshes with n = 11-13; the margin is 2×)."""
    R = 1000.0
    s0 = jittered(sphere(R, 0.9), 13, seed=6)
    s, ref = refine_for_width(s0, 0.7 * s0.mean_edge_length)
    assert ref.rounds == 3
    sag = s0.mean_edge_length ** 2 / (8 * R)
    off = np.abs(np.linalg.norm(s.vertices, axis=1) - R)
    assert off.max() < 0.25 * sag
    # the input vertices stay where they were
    assert np.allclose(s.vertices[: len(s0.vertices)], s0.vertices, atol=1e-9 * R)
    # midpoint subdivision alone (the vertices on the input's chords) is a sagitta off
    mid = s0.locate(s.vertices).points
    assert np.abs(np.linalg.norm(np.asarray(mid), axis=1) - R).max() > 0.25 * sag


# ---------------------------------------------------------------------- in-plane κ_g
@pytest.mark.parametrize("n", [17, 33])
def test_traced_geodesics_have_no_in_plane_curvature(n):
    """κ_g of the centre line is the turning of the polyline in the developed faces,
    zero for a straightest geodesic whatever the mesh. The 3D estimator before (the
    smoothed polyline's c″ across the panel) measured max κ_g·R = 0.022 / 0.008 on the
    sphere, 0.030 / 0.015 on the cylinder, 0.015 / 0.004 on the paraboloid (R = 1/2A),
    n = 17 / 33."""
    from fabkit.strips.mechanics import strip_mechanics
    for case, R in (("sphere", 1000.0), ("cylinder", 500.0), ("paraboloid", 0.5 / A)):
        fn, start, d, _ = CASES[case]
        s = jittered(fn, n, seed=5)
        c = _across(s, start, d)
        kg = strip_mechanics(S.binormal(s, c, 3 * s.mean_edge_length)).geodesic_curvature
        assert len(kg) == len(c)
        assert np.abs(kg).max() * R < 1e-9  # measured ≤ 4e-13 (round-off)


def test_latitude_circle_kg_converges_at_every_sample():
    """A circle of latitude θ located on jittered spheres: κ_g = cot θ / R at every
    sample, ends included, within 2 % (measured ≤ 0.8 %, 0.7 %, 0.3 % at n = 17, 25,
    49; the 3D estimator before: 3.6 %, 1.6 %, 0.4 %)."""
    from fabkit.geometry.curves import SurfaceCurve
    from fabkit.strips.mechanics import strip_mechanics
    R, th = 1000.0, math.radians(30.0)
    ph = np.linspace(-1.2, 1.2, 120)
    p = R * np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph),
                      np.full_like(ph, np.cos(th))], 1)
    T = np.stack([-np.sin(ph), np.cos(ph), 0 * ph], 1)
    for n in (17, 25, 49):
        s = jittered(sphere(R, 0.9), n, seed=2)
        loc = s.locate(p)
        c = SurfaceCurve(np.asarray(loc.points), loc.faces, loc.barycentric, T, p / R)
        kg = strip_mechanics(S.binormal(s, c, 100.0)).geodesic_curvature
        assert np.abs(kg * R * math.tan(th) - 1).max() < 0.02


def test_wide_panel_on_a_great_circle_passes_in_plane_bending():
    """A 400 mm plywood panel (4 mm) along a great circle of a jittered sphere is not
    bent in its plane (a geodesic): the verdict used to fail it on estimator noise
    (κ_g 2.2e-5 /mm → E κ_g d/2 = 44 N/mm², utilisation 1.11 of 40 N/mm²)."""
    from fabkit.strips.mechanics import check_panel
    fn, start, d, _ = CASES["sphere"]
    s = jittered(fn, 17, seed=5)
    chk = check_panel(S.binormal(s, _across(s, start, d), 400.0), "plywood", thickness=4.0)
    assert chk.utilisation["in_plane"] < 1e-6
    assert "in_plane" not in chk.failed and "combined" not in chk.failed
    # the same panel along a latitude circle (κ_g = cot θ / R) is refused: the estimate
    # does not hide real in-plane curvature
    from fabkit.geometry.curves import SurfaceCurve
    R, th = 1000.0, math.radians(30.0)
    ph = np.linspace(-1.2, 1.2, 120)
    p = R * np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph),
                      np.full_like(ph, np.cos(th))], 1)
    loc = s.locate(p)
    T = np.stack([-np.sin(ph), np.cos(ph), 0 * ph], 1)
    lat = check_panel(S.binormal(s, SurfaceCurve(np.asarray(loc.points), loc.faces,
                                                 loc.barycentric, T, p / R), 400.0),
                      "plywood", thickness=4.0)
    # E κ_g d/2 = 10000 · cot 30°/1000 · 200 = 3464 N/mm² ≫ 40
    assert lat.geodesic_curvature == pytest.approx(1 / math.tan(th) / R, rel=0.05)
    assert "in_plane" in lat.failed


def test_binormal_twist_on_the_refined_rhino_hypar():
    """The Rhino hypar of the corpus (8 × 8 quads, vertices exactly on
    z = 3 − 0.6x − 0.6y + 0.24xy) refined for 0.9 m strips, as ``panels`` does: binormal
    panels across it against the exact −τ_g². Worst ruling per panel, relative to its
    |K|max: measured 4.7 % and 6.0 % through the centre, 10-16 % for the panels that
    pass near the corners; Loop subdivision (before) 49-59 %: it flattened the saddle.
    With the degree-4 jets of the input (``jet_normals_at``, adopted by the refined
    mesh) 1.9 % and 2.1 % through the centre, 5.0-5.6 % near the corners (the mesh
    turns its normal by 0.18 rad per edge)."""
    from pathlib import Path

    import trimesh

    from fabkit.geometry.surface import Surface
    m = trimesh.load(Path(__file__).parent / "data/meshes/hypar.obj", process=False)
    s0 = Surface(np.asarray(m.vertices), np.asarray(m.faces), units="m", name="hypar")
    s, ref = refine_for_width(s0, 0.9)
    assert ref.rounds == 2
    H = np.array([[0, 0.24, 0], [0.24, 0, 0], [0, 0, 0.0]])
    worst = []
    for a in (0.8, 2.5, 4.2):
        start = [a, 5 - a, 3 - 0.6 * 5 + 0.24 * a * (5 - a)]
        for d in ([1.0, 0.35, 0.0], [0.3, 1.0, 0.0]):
            c = _across(s, start, d)
            p, t = np.asarray(c.points), np.asarray(c.tangents)
            g = np.stack([-0.6 + 0.24 * p[:, 1], -0.6 + 0.24 * p[:, 0], -np.ones(len(p))], 1)
            n = g / np.linalg.norm(g, axis=1)[:, None]
            t = t - np.einsum("ij,ij->i", t, n)[:, None] * n
            t /= np.linalg.norm(t, axis=1)[:, None]
            tau = np.einsum("ij,jk,ik->i", t, H, np.cross(t, n)) / np.linalg.norm(g, axis=1)
            K = S.binormal(s, c, 0.9).gaussian_curvature()
            worst.append(float(np.abs(K + tau ** 2).max() / (tau ** 2).max()))
    assert max(worst[2:4]) < 0.05  # the two through the centre (a = 2.5): 2.4× margin
    assert max(worst) < 0.10       # the goal, 1.8× the measured


# ------------------------------------------------------------- coarse meshes, the ends
@pytest.mark.parametrize(("case", "n"), [("cylinder", 13), ("paraboloid", 11)])
def test_binormal_twist_at_the_ends_on_coarse_meshes(case, n):
    """Coarse jittered meshes (the normal turns 0.18 rad per edge on the cylinder at
    n = 13, 0.12 on the paraboloid at n = 11), as given and refined twice: every ruling,
    the two at the mesh boundary included, within 10 % (the issue's goal) of the exact
    −τ_g². Measured worst 4.9 % / 4.8 % (cylinder), 0.9 % / 0.8 % (paraboloid); the
    degree-2 jet normals before: 8.1 % / 11.0 %, 16.4 % / 16.0 %, at the ends."""
    import warnings as _w
    fn, start, d, kscale = CASES[case]
    s0 = jittered(fn, n, seed=5)
    for rounds in (0, 2):
        s = refine_for_width(s0, 3 * s0.mean_edge_length / 4 * 1.01)[0] if rounds else s0
        c = _across(s, start, d)
        assert c.hit_boundary
        Ke = -_tau_exact(case, np.asarray(c.points), np.asarray(c.tangents)) ** 2
        with _w.catch_warnings():
            _w.simplefilter("error")          # fine enough: no coarse-mesh warning
            K = S.binormal(s, c, 2 * s.mean_edge_length).gaussian_curvature()
        scale = max(float(np.abs(Ke).max()), 0.02 * kscale)
        err = np.abs(K - Ke) / scale
        assert err.max() < 0.10
        assert max(err[0], err[-1]) < 0.10


def test_too_coarse_a_mesh_says_so():
    """The cylinder at n = 9 turns its normal by 0.28 rad per edge: the twist at the
    panel ends is 12-30 % off (measured), and the panel says so with the numbers."""
    fn, start, d, _ = CASES["cylinder"]
    s = jittered(fn, 9, seed=5)
    c = _across(s, start, d)
    with pytest.warns(RuntimeWarning, match=r"too coarse .* turns 0\.2[5-9] rad") as rec:
        S.binormal(s, c, 2 * s.mean_edge_length)
    assert "edges of at most" in str(rec[0].message)


@pytest.mark.parametrize("seed", [1, 5])
def test_quartic_jets_give_way_where_the_mesh_is_too_coarse(seed):
    """At 0.40-0.45 rad of normal turn per edge (jittered cylinder, n = 7) a vertex's
    3-ring spans more than a radian and its quartic fit swings: degree-4 jets everywhere
    put the worst ruling 1.4-1.7× |−τ_g²| off (and on the real halftunnel shell, at
    0.48 rad, rulings crossed in the development: a strip no split could unfold). Such
    vertices keep their degree-2 jet (``curvature.JET4_MAX_TURN``): measured 0.21 /
    0.26 here, the panel still warns that the mesh is too coarse."""
    from fabkit.geometry import curvature as C
    fn, start, d, kscale = CASES["cylinder"]
    s = jittered(fn, 7, seed=seed)
    turn = C._edge_turn(s)
    assert turn.max() > C.JET4_MAX_TURN
    c = _across(s, start, d)
    Ke = -_tau_exact("cylinder", np.asarray(c.points), np.asarray(c.tangents)) ** 2
    with pytest.warns(RuntimeWarning, match="too coarse"):
        K = S.binormal(s, c, 2 * s.mean_edge_length).gaussian_curvature()
    scale = max(float(np.abs(Ke).max()), 0.02 * kscale)
    assert np.abs(K - Ke).max() < 0.4 * scale
