"""Straightest geodesics, parallel transport and field transport against analytic oracles."""

from __future__ import annotations

import numpy as np
import potpourri3d as pp3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

from fabkit.errors import InvalidInput
from fabkit.geometry.builtin import cone, cylinder, plane, roof, saddle, sphere_cap
from fabkit.geometry.curve_ops import turning_angles
from fabkit.geometry.curves import Location
from fabkit.geometry.geodesics import (
    frames,
    trace_geodesic,
    trace_geodesics,
    transport_field,
    transport_vectors,
)
from fabkit.geometry.surface import Surface


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _plane_normal_dev(curve):
    """Largest distance of the curve's points from the plane through the origin
    spanned by its first point and first tangent (a great circle's plane)."""
    n = _unit(np.cross(curve.points[0], curve.tangents[0]))
    return float(np.abs(curve.points @ n).max())


# ------------------------------------------------------------------ plane
def test_plane_straight_segment_exact():
    s = plane(2.0, 2.0, resolution=11)
    start = np.array([-0.53, -0.21, 0.0])
    d = _unit([1.0, 0.37, 0.0])
    c = trace_geodesic(s, start, d, 1.3)
    assert not c.hit_boundary
    assert c.meta["stopped"] == "length"
    np.testing.assert_allclose(c.points[-1], start + 1.3 * d, atol=1e-12)
    # every sample on the line, tangents equal the direction
    off = np.cross(c.points - start, d)[:, 2]
    assert np.abs(off).max() < 1e-12
    np.testing.assert_allclose(c.tangents, np.tile(d, (len(c), 1)), atol=1e-12)
    assert c.length == pytest.approx(1.3, abs=1e-12)
    assert len(c) > 5  # it crossed edges, it did not jump


def test_plane_through_grid_vertices_stays_straight():
    # along a grid line every crossing is a vertex: the θ/2 rule (θ = 2π) goes straight on
    s = plane(2.0, 2.0, resolution=11)
    c = trace_geodesic(s, [-0.6, 0.0, 0.0], [1.0, 0.0, 0.0], 1.2)
    assert c.meta["vertex_events"] >= 5
    assert np.abs(c.points[:, 1]).max() < 1e-12
    np.testing.assert_allclose(c.points[-1], [0.6, 0.0, 0.0], atol=1e-12)
    # diagonal through vertices, starting exactly on one
    c = trace_geodesic(s, [0.0, 0.0, 0.0], [1.0, 1.0, 0.0], 0.9)
    np.testing.assert_allclose(c.points[:, 0], c.points[:, 1], atol=1e-12)
    assert c.length == pytest.approx(0.9, abs=1e-12)


def test_samples_are_on_mesh_and_segments_in_their_face():
    s = saddle(2.0, 0.4, resolution=15)
    rng = np.random.default_rng(1)
    fi = rng.integers(0, s.n_faces, 20)
    w = rng.dirichlet([1, 1, 1], 20)
    ang = rng.uniform(0, 2 * np.pi, 20)
    d = np.stack([np.cos(ang), np.sin(ang), np.zeros(20)], 1)
    for c in trace_geodesics(s, s.point_at(fi, w), d, 1.5, normals="face"):
        np.testing.assert_allclose(s.point_at(c.faces, c.barycentric), c.points, atol=1e-12)
        assert np.all(c.barycentric > -1e-12)
        np.testing.assert_allclose(c.barycentric.sum(1), 1.0, atol=1e-12)
        # the next sample lies in the face of the current one (segment inside the face)
        wn = s.barycentric(c.faces[:-1], c.points[1:])
        assert wn.min() > -1e-9
        np.testing.assert_allclose(s.point_at(c.faces[:-1], wn), c.points[1:], atol=1e-12)
        # Darboux frame: unit, orthogonal; face normals with face mode
        np.testing.assert_allclose(np.linalg.norm(c.tangents, axis=1), 1.0, atol=1e-12)
        assert np.abs(np.einsum("ij,ij->i", c.tangents, c.normals)).max() < 1e-12
        np.testing.assert_allclose(c.normals, s.face_normals[c.faces], atol=1e-12)
        assert c.length == pytest.approx(c.meta["length"])


def test_smooth_normals_frame():
    s = sphere_cap(1.0, 1.0, resolution=21)
    c = trace_geodesic(s, [0.05, 0.02, 1.0], [1.0, 0.4, 0.0], 0.8, normals="smooth")
    np.testing.assert_allclose(c.normals, s.normal_at(c.faces, c.barycentric), atol=1e-12)
    assert np.abs(np.einsum("ij,ij->i", c.tangents, c.normals)).max() < 1e-12
    np.testing.assert_allclose(np.linalg.norm(c.tangents, axis=1), 1.0, atol=1e-12)
    # on a sphere the smooth normal is close to the radial direction
    assert np.abs(np.einsum("ij,ij->i", c.normals, _unit(c.points)) - 1).max() < 1e-3


# ------------------------------------------------------------------ cylinder
def test_cylinder_helix_is_straight_in_mesh_development():
    # each triangle of the grid cylinder is isometric to the flat grid with chord spacing,
    # so mapping samples through their barycentrics gives an exact straight line
    nu, nz, r, ang, h = 61, 31, 1.0, 3.0, 2.0
    s = cylinder(radius=r, height=h, angle=ang, resolution=(nu, nz))
    chord = 2 * r * np.sin(ang / (nu - 1) / 2)
    iu, iz = np.meshgrid(np.arange(nu), np.arange(nz), indexing="ij")
    flat = np.stack([iu.ravel() * chord, iz.ravel() * h / (nz - 1)], 1)
    t0 = -1.2
    p0 = [np.cos(t0), np.sin(t0), -0.9]
    c = trace_geodesic(s, p0, [-np.sin(t0), np.cos(t0), 0.6], 3.0)
    assert c.meta["stopped"] == "length"
    q = np.einsum("ij,ijk->ik", c.barycentric, flat[s.faces[c.faces]])
    d = _unit(q[-1] - q[0])
    off = (q - q[0]) @ np.array([-d[1], d[0]])
    assert np.abs(off).max() < 1e-10
    assert np.linalg.norm(q[-1] - q[0]) == pytest.approx(3.0, abs=1e-10)


def test_cylinder_helix_unrolls_to_a_line():
    # smooth oracle: (R·φ, z) is a line. Deviation is the chord-vs-arc error of the mesh,
    # O(Δφ²): Δφ = 3/120 gives ~1e-7 of R; we allow 1e-6 of the length.
    s = cylinder(radius=1.0, height=2.0, angle=3.0, resolution=(121, 41))
    t0 = -1.2
    c = trace_geodesic(s, [np.cos(t0), np.sin(t0), -0.9], [-np.sin(t0), np.cos(t0), 0.6], 3.0)
    u = np.arctan2(c.points[:, 1], c.points[:, 0])
    A = np.stack([u, np.ones_like(u)], 1)
    coef, *_ = np.linalg.lstsq(A, c.points[:, 2], rcond=None)
    dev = np.abs(A @ coef - c.points[:, 2]).max()
    assert dev < 1e-6 * 3.0
    assert coef[0] == pytest.approx(0.6, rel=1e-4)  # slope dz/dφ of the helix


# ------------------------------------------------------------------ sphere
@pytest.mark.parametrize("at_vertex", [False, True])
def test_sphere_great_circle_stays_in_plane_and_converges(at_vertex):
    devs = []
    for res in (21, 41, 81):
        s = sphere_cap(1.0, 1.2, resolution=res)
        start = s.vertices[s.n_vertices // 2] if at_vertex else np.array([0.05, 0.03, 1.0])
        c = trace_geodesic(s, start, [1.0, 0.37, 0.0], 2.0)
        assert c.hit_boundary  # the cap ends before 2.0
        devs.append(_plane_normal_dev(c))
    # the polyhedral geodesic converges to the great circle (about second order)
    assert devs[2] < 1e-4
    assert devs[2] < devs[0] / 8


def test_sphere_start_on_vertex_uses_given_direction():
    s = sphere_cap(1.0, 1.0, resolution=21)
    v = s.n_vertices // 2 + 3
    for d in ([1.0, 0.2, 0.0], [-0.3, -1.0, 0.1], [0.0, 1.0, 0.0]):
        c = trace_geodesic(s, s.vertices[v], d, 0.3)
        nv = s.vertex_normals[v]
        dp = _unit(np.asarray(d) - (np.asarray(d) @ nv) * nv)
        t = _unit(c.points[1] - c.points[0])
        assert t @ dp > 0.999  # leaves along the projected direction (up to the fan map)


# ------------------------------------------------------------------ vertices
def _pyramid(height, k=7):
    ang = np.linspace(0, 2 * np.pi, k, endpoint=False)
    ring = np.stack([np.cos(ang), np.sin(ang), np.zeros(k)], 1)
    outer = 3.0 * np.stack([np.cos(ang + np.pi / k), np.sin(ang + np.pi / k), np.zeros(k)], 1)
    v = np.concatenate([[[0.0, 0.0, height]], ring, outer])
    f = [[0, 1 + i, 1 + (i + 1) % k] for i in range(k)]
    for i in range(k):  # an outer ring so the apex star is interior with room to leave
        a, b = 1 + i, 1 + (i + 1) % k
        o = 1 + k + i
        f += [[a, o, b], [b, o, 1 + k + (i + 1) % k]]
    return Surface(v, f)


def _corner(u, w):
    return float(np.arccos(np.clip(_unit(u) @ _unit(w), -1, 1)))


@pytest.mark.parametrize("height", [0.0, 0.35, 0.8, -0.5])
def test_vertex_star_left_right_angles_equal(height):
    k = 7
    s = _pyramid(height, k)
    theta = float(s.vertex_angle_sums[0])
    if height:
        assert abs(2 * np.pi - theta) > 0.05  # a real defect
    apex = s.vertices[0]
    # start in face 2, aim at the apex
    start = s.point_at([2], [[0.1, 0.5, 0.4]])[0]
    c = trace_geodesic(s, start, apex - start, 1.6)
    at = np.nonzero(np.linalg.norm(c.points - apex, axis=1) < 1e-12)[0]
    assert at.size == 1 and c.meta["vertex_events"] == 1
    i = int(at[0])
    back, out = c.points[i - 1] - apex, c.points[i + 1] - apex
    f_in, f_out = int(c.faces[i - 1]), int(c.faces[i])
    j_in, j_out = f_in, f_out  # star face j = (apex, ring j, ring j+1)
    ring = s.vertices[1:k + 1]
    assert j_in < k and j_out < k

    def ccw(j_from, d_from, j_to, d_to):
        # angle counter-clockwise around the apex from d_from (in face j_from) to d_to
        if j_from == j_to and _corner(ring[j_from] - apex, d_from) <= _corner(
                ring[j_from] - apex, d_to):
            return _corner(d_from, d_to)
        tot = _corner(d_from, ring[(j_from + 1) % k] - apex)
        j = (j_from + 1) % k
        while j != j_to:
            tot += _corner(ring[j] - apex, ring[(j + 1) % k] - apex)
            j = (j + 1) % k
        return tot + _corner(ring[j_to] - apex, d_to)

    left = ccw(j_out, out, j_in, back)
    right = ccw(j_in, back, j_out, out)
    assert left + right == pytest.approx(theta, abs=1e-12)
    assert abs(left - right) < 1e-9


def test_cone_apex_continues_on_opposite_generator():
    s = cone(apex_angle=0.5, height=1.0, angle=2 * np.pi, resolution=(25, 12), apex=True)
    apex = int(np.argmin(s.vertices[:, 2]))
    assert not s.is_boundary_vertex[apex]
    t0, z0 = 0.3, 0.8
    p = np.array([z0 * np.tan(0.5) * np.cos(t0), z0 * np.tan(0.5) * np.sin(t0), z0])
    c = trace_geodesic(s, p, -p, 1.5)
    assert c.meta["vertex_events"] == 1
    i = int(np.argmin(np.linalg.norm(c.points, axis=1)))
    assert np.linalg.norm(c.points[i]) < 1e-12
    az = np.arctan2(c.points[:, 1], c.points[:, 0])
    # before: the incoming generator (as a mesh chord, near t0); after: θ/2 on each side, which
    # on a cone of revolution is the opposite generator (azimuth t0 + π)
    before = np.angle(np.exp(1j * (az[:i] - az[0])))
    after = np.angle(np.exp(1j * (az[i + 1:] - az[0] - np.pi)))
    assert np.abs(before).max() < 1e-12
    assert np.abs(after).max() < 1e-10
    assert c.length == pytest.approx(1.5, abs=1e-12)


# ------------------------------------------------------------------ boundary
def test_boundary_stop_reports_true_length():
    s = plane(2.0, 2.0, resolution=9)
    start = np.array([0.1, -0.2, 0.0])
    d = _unit([1.0, 0.45, 0.0])
    c = trace_geodesic(s, start, d, 10.0)
    assert c.hit_boundary and c.meta["stopped"] == "boundary"
    true_len = (1.0 - start[0]) / d[0]  # leaves through x = 1 (y stays < 1)
    assert c.length == pytest.approx(true_len, abs=1e-12)
    assert c.meta["length"] == pytest.approx(true_len, abs=1e-12)
    assert c.points[-1, 0] == pytest.approx(1.0, abs=1e-12)
    # through a boundary corner vertex: also reported
    c = trace_geodesic(s, [0.0, 0.0, 0.0], [1.0, 1.0, 0.0], 10.0)
    assert c.hit_boundary
    np.testing.assert_allclose(c.points[-1], [1.0, 1.0, 0.0], atol=1e-12)


# ------------------------------------------------------------------ oracle: potpourri3d
def test_end_points_agree_with_potpourri3d_away_from_vertices():
    s = roof(length=1.0, width=1.0, height=0.3, resolution=41)
    rng = np.random.default_rng(7)
    n = 60
    fi = rng.integers(0, s.n_faces, n)
    w = rng.dirichlet([2, 2, 2], n)
    ang = rng.uniform(0, 2 * np.pi, n)
    d = np.stack([np.cos(ang), np.sin(ang), np.zeros(n)], 1)
    nf = s.face_normals[fi]
    d = _unit(d - np.einsum("ij,ij->i", d, nf)[:, None] * nf)  # pp3d does not renormalise
    L = 0.35
    curves = trace_geodesics(s, Location(fi, w, s.point_at(fi, w), np.zeros(n)), d, L)
    tr = pp3d.GeodesicTracer(np.array(s.vertices), np.array(s.faces))
    compared = 0
    for i, c in enumerate(curves):
        if c.hit_boundary or c.meta["vertex_events"]:
            continue
        ref = tr.trace_geodesic_from_face(int(fi[i]), w[i], d[i] * L)
        assert np.linalg.norm(c.points[-1] - ref[-1]) < 1e-9
        compared += 1
    assert compared > 30


def test_batch_equals_single_traces():
    s = saddle(2.0, 0.5, resolution=13)
    starts = np.array([[0.1, 0.2, 0.0], [-0.3, 0.05, 0.0], [0.4, -0.4, 0.0]])
    starts[:, 2] = 0.5 * (starts[:, 0] ** 2 - starts[:, 1] ** 2)
    dirs = np.array([[1.0, 0.1, 0.0], [0.2, 1.0, 0.3], [-1.0, -0.5, 0.0]])
    lens = [0.7, 0.4, 1.1]
    batch = trace_geodesics(s, starts, dirs, lens)
    for i, b in enumerate(batch):
        one = s.trace_geodesic(starts[i], dirs[i], lens[i])
        np.testing.assert_array_equal(one.faces, b.faces)
        np.testing.assert_allclose(one.points, b.points, atol=1e-14)


# ------------------------------------------------------------------ transport
def test_holonomy_around_latitude_gauss_bonnet():
    s = sphere_cap(1.0, 1.0, resolution=61)
    th0 = 0.5
    ph = np.linspace(0, 2 * np.pi, 1501)
    P = np.stack([np.sin(th0) * np.cos(ph), np.sin(th0) * np.sin(ph),
                  np.full_like(ph, np.cos(th0))], 1)
    V = s.transport_vectors(P, [np.cos(th0), 0.0, -np.sin(th0)])
    np.testing.assert_allclose(np.linalg.norm(V, axis=1), 1.0, atol=1e-12)
    rot = np.arctan2(P[0] @ np.cross(V[0], V[-1]), V[0] @ V[-1])
    expect = 2 * np.pi * (1 - np.cos(th0))
    assert rot == pytest.approx(expect, rel=0.01)


def test_parallel_transport_is_projection_scheme():
    s = sphere_cap(1.0, 1.0, resolution=21)
    c = trace_geodesic(s, [0.02, 0.01, 1.0], [1.0, 0.0, 0.0], 0.6)
    V = transport_vectors(s, c, [0.0, 1.0, 0.0])
    # V_i = normalise(V_{i-1} - (V_{i-1}·N_i) N_i)
    for i in range(1, len(c)):
        p = V[i - 1] - (V[i - 1] @ c.normals[i]) * c.normals[i]
        np.testing.assert_allclose(V[i], p / np.linalg.norm(p), atol=1e-14)
    # along a geodesic the transported vector keeps its angle to the tangent (~90° here)
    ang = np.einsum("ij,ij->i", V, c.tangents)
    assert np.abs(ang).max() < 2e-2
    assert not V.flags.writeable


def test_transport_field_plane_is_constant():
    # on a plane parallel transport is the identity; the vector heat method reproduces it
    # to its diffusion accuracy at interior vertices (2.5e-3 measured on this grid)
    s = plane(2.0, 2.0, resolution=15)
    src = s.n_vertices // 2
    out = transport_field(s, [src], [1.0, 2.0, 0.5])
    assert out.shape == (s.n_vertices, 3)
    inner = ~s.is_boundary_vertex
    err = np.abs(out - _unit([1.0, 2.0, 0.0])).max(axis=1)
    assert err[src] < 1e-9
    assert err[inner].max() < 1e-2


def test_transport_field_sphere_matches_great_circle_transport():
    # oracle: transport from the pole along the great circle to p is the rotation taking
    # the pole to p about the axis pole × p (the vector heat method follows shortest paths)
    s = sphere_cap(1.0, 0.8, resolution=31)
    src = s.n_vertices // 2
    pole = s.vertices[src]
    u = _unit(np.cross(pole, [0.3, 1.0, 0.0]))  # tangent at the pole
    out = transport_field(s, [src], u)
    assert np.abs(np.einsum("ij,ij->i", out, s.vertex_normals)).max() < 1e-12
    np.testing.assert_allclose(out[src], u, atol=1e-9)
    p = _unit(s.vertices)
    near = (np.arccos(np.clip(p @ pole, -1, 1)) < 0.6) & ~s.is_boundary_vertex
    near[src] = False
    axis = _unit(np.cross(pole, p[near]))
    ang = np.arccos(np.clip(p[near] @ pole, -1, 1))
    # Rodrigues rotation of u about each axis by each angle
    ref = (u * np.cos(ang)[:, None] + np.cross(axis, u) * np.sin(ang)[:, None]
           + axis * (axis @ u)[:, None] * (1 - np.cos(ang))[:, None])
    err = np.linalg.norm(out[near] - ref, axis=1)
    assert err.max() < 2e-2
    assert np.median(err) < 5e-3


# ------------------------------------------------------------------ frames
def test_frames_unfolding_preserves_edge_geometry():
    s = saddle(1.0, 1.0, resolution=7)
    fr = frames(s)
    assert frames(s) is fr
    h = np.nonzero(fr.twin >= 0)[0]
    # rotating U[h] into the twin's face gives -U[twin] (same 3D edge, opposite half-edge)
    cs = fr.rot[h]
    u = fr.U[h]
    ru = np.stack([cs[:, 0] * u[:, 0] - cs[:, 1] * u[:, 1],
                   cs[:, 1] * u[:, 0] + cs[:, 0] * u[:, 1]], 1)
    np.testing.assert_allclose(ru, -fr.U[fr.twin[h]], atol=1e-12)
    # the fan of each interior vertex covers its total angle
    inner = np.nonzero(~s.is_boundary_vertex)[0]
    lo, hi = fr.fan_ptr[inner], fr.fan_ptr[inner + 1]
    last = fr.fan_start[hi - 1] + fr.corner_angle[fr.fan_corner[hi - 1]]
    np.testing.assert_allclose(last - fr.fan_start[lo], s.vertex_angle_sums[inner], atol=1e-12)


# ------------------------------------------------------------------ bad input
def test_bad_inputs():
    s = plane(2.0, 2.0, resolution=5)
    with pytest.raises(InvalidInput, match="from the surface"):
        trace_geodesic(s, [0.0, 0.0, 5.0], [1.0, 0.0, 0.0], 1.0)
    with pytest.raises(InvalidInput, match="zero vectors"):
        trace_geodesic(s, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 1.0)
    with pytest.raises(InvalidInput, match="normal to the surface"):
        trace_geodesic(s, [0.1, 0.1, 0.0], [0.0, 0.0, 1.0], 1.0)
    with pytest.raises(InvalidInput, match="lengths must be > 0"):
        trace_geodesic(s, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0)
    with pytest.raises(InvalidInput, match="lengths must be > 0"):
        trace_geodesic(s, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], -2.0)
    with pytest.raises(InvalidInput, match="lengths must be > 0"):
        trace_geodesic(s, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], float("nan"))
    with pytest.raises(InvalidInput, match="NaN"):
        trace_geodesic(s, [0.0, np.nan, 0.0], [1.0, 0.0, 0.0], 1.0)
    with pytest.raises(InvalidInput, match="normals must be one of"):
        trace_geodesic(s, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0, normals="vertex")
    with pytest.raises(InvalidInput, match="one row per start"):
        trace_geodesics(s, [[0.0, 0.0, 0.0]] * 3, [[1.0, 0.0, 0.0]] * 2, 1.0)
    with pytest.raises(InvalidInput, match="one per start"):
        trace_geodesics(s, [[0.0, 0.0, 0.0]] * 3, [1.0, 0.0, 0.0], [1.0, 2.0])
    with pytest.raises(InvalidInput, match=r"shape \(3,\)"):
        trace_geodesic(s, [[0.0, 0.0, 0.0]], [1.0, 0.0, 0.0], 1.0)
    with pytest.raises(InvalidInput, match="normal to the surface"):
        transport_vectors(s, [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]], [0.0, 0.0, 1.0])
    with pytest.raises(InvalidInput, match="at least one point"):
        transport_vectors(s, np.zeros((0, 3)), [1.0, 0.0, 0.0])
    with pytest.raises(InvalidInput, match="outside"):
        transport_field(s, [s.n_vertices], [1.0, 0.0, 0.0])
    with pytest.raises(InvalidInput, match="one row per source"):
        transport_field(s, [0, 1], [[1.0, 0.0, 0.0]] * 3)
    with pytest.raises(InvalidInput, match="zero or normal"):
        transport_field(s, [0], [0.0, 0.0, 1.0])


@pytest.mark.parametrize("engine", ["numpy", "auto"])
def test_max_steps_cap_warns(engine):
    s = plane(2.0, 2.0, resolution=21)
    with pytest.warns(UserWarning, match="max_steps"):
        c = trace_geodesic(s, [-0.5, 0.013, 0.0], [1.0, 0.21, 0.0], 1.0, max_steps=3,
                           engine=engine)
    assert len(c) == 5  # start + 3 crossings + the capped end
    assert c.meta["stopped"] == "max_steps"
    assert not c.hit_boundary
    assert c.length < 1.0


def test_numba_and_numpy_engines_agree():
    import numba  # noqa: F401  (a core dependency: the compiled tracer kernel)
    cases = [
        (plane(2.0, 2.0, resolution=11), [[-0.6, 0.0, 0.0], [0.1, -0.2, 0.0], [0.0, 0.0, 0.0]],
         [[1.0, 0.0, 0.0], [1.0, 0.45, 0.0], [1.0, 1.0, 0.0]], [1.2, 10.0, 0.9]),
        (cone(apex_angle=0.5, height=1.0, angle=2 * np.pi, resolution=(25, 12), apex=True),
         [[0.8 * np.tan(0.5) * np.cos(0.3), 0.8 * np.tan(0.5) * np.sin(0.3), 0.8]],
         [[-np.cos(0.3) * np.tan(0.5), -np.sin(0.3) * np.tan(0.5), -1.0]], [1.5]),
        (saddle(2.0, 0.5, resolution=13), [[0.1, 0.2, -0.015], [-0.3, 0.05, 0.04375]],
         [[1.0, 0.1, 0.0], [0.2, 1.0, 0.3]], [3.0, 0.4]),
    ]
    for s, st, dr, ln in cases:
        for normals in ("smooth", "face"):
            a = trace_geodesics(s, st, dr, ln, engine="numpy", normals=normals)
            b = trace_geodesics(s, st, dr, ln, engine="numba", normals=normals)
            for x, y in zip(a, b):
                assert x.meta["engine"] == "numpy" and y.meta["engine"] == "numba"
                np.testing.assert_array_equal(x.faces, y.faces)
                np.testing.assert_allclose(x.points, y.points, atol=1e-13)
                np.testing.assert_allclose(x.barycentric, y.barycentric, atol=1e-13)
                np.testing.assert_allclose(x.tangents, y.tangents, atol=1e-12)
                np.testing.assert_allclose(x.normals, y.normals, atol=1e-12)
                assert x.hit_boundary == y.hit_boundary
                assert x.meta["vertex_events"] == y.meta["vertex_events"]
    with pytest.raises(InvalidInput, match="engine must be one of"):
        trace_geodesics(s, st, dr, ln, engine="cuda")


@pytest.mark.parametrize("engine", ["numpy", "auto"])
def test_start_on_edge_heading_out_starts_in_neighbour(engine):
    s = plane(2.0, 2.0, resolution=5)  # grid lines at x = -1, -0.5, 0, 0.5, 1
    for d in ([1.0, 0.2, 0.0], [-1.0, 0.2, 0.0]):
        c = trace_geodesic(s, [0.0, 0.1, 0.0], d, 0.4, engine=engine)
        seg = np.linalg.norm(np.diff(c.points, axis=0), axis=1)
        assert seg.min() > 1e-6  # no zero-length first step
        wn = s.barycentric(c.faces[:1], c.points[1:2])
        assert wn.min() > -1e-12  # the first segment lies in the first face
        np.testing.assert_allclose(c.points[-1], [0.0, 0.1, 0.0] + 0.4 * _unit(d), atol=1e-12)


_SADDLE = saddle(2.0, 0.6, resolution=11)


@settings(max_examples=40, deadline=None)
@given(face=hst.integers(0, _SADDLE.n_faces - 1),
       w=hst.tuples(*[hst.floats(0.01, 1.0)] * 3),
       angle=hst.floats(0.0, 2 * np.pi),
       length=hst.floats(0.01, 3.0))
def test_property_trace_invariants(face, w, angle, length):
    s = _SADDLE
    bary = np.array(w) / sum(w)
    start = s.point_at([face], [bary])[0]
    d = [np.cos(angle), np.sin(angle), 0.3 * np.cos(3 * angle)]
    c = trace_geodesic(s, start, d, length, normals="face")
    # on the mesh, each segment in its face, length honest, never longer than asked
    np.testing.assert_allclose(s.point_at(c.faces, c.barycentric), c.points, atol=1e-12)
    assert s.barycentric(c.faces[:-1], c.points[1:]).min() > -1e-9
    assert c.length <= length + 1e-12
    if not c.hit_boundary:
        assert c.length == pytest.approx(length, abs=1e-12)
    else:  # stopped on a boundary edge
        loc = c.barycentric[-1]
        f = s.faces[c.faces[-1]]
        zero = np.nonzero(loc <= 1e-9)[0]
        edges = [frozenset(f[[(z + 1) % 3, (z + 2) % 3]].tolist()) for z in zero]
        bnd = {frozenset(e.tolist()) for e in s.boundary_edges}
        assert any(e in bnd for e in edges) or s.is_boundary_vertex[f[np.argmax(loc)]]
    assert np.abs(turning_angles(s, c)).max() < 1e-9


def test_empty_batch_is_empty():
    s = plane(2.0, 2.0, resolution=5)
    assert trace_geodesics(s, np.zeros((0, 3)), np.zeros((0, 3)), []) == []


def test_without_numba_falls_back_to_numpy(monkeypatch):
    import fabkit.geometry._kernels as gk

    monkeypatch.setattr(gk, "njit_or_none", lambda fn: None)  # as if numba were not installed
    s = plane(2.0, 2.0, resolution=5)
    c = trace_geodesic(s, [0.1, 0.05, 0.0], [1.0, 0.3, 0.0], 0.5)
    assert c.meta["engine"] == "numpy"
    assert c.length == pytest.approx(0.5, abs=1e-12)
    with pytest.raises(InvalidInput, match="needs the numba package"):
        trace_geodesic(s, [0.1, 0.05, 0.0], [1.0, 0.3, 0.0], 0.5, engine="numba")


def test_start_on_boundary_vertex():
    s = plane(2.0, 2.0, resolution=5)
    # corner vertex, heading inward: a straight diagonal
    c = trace_geodesic(s, [-1.0, -1.0, 0.0], [1.0, 0.5, 0.0], 1.0)
    assert not c.hit_boundary
    np.testing.assert_allclose(c.points[-1], np.array([-1.0, -1.0, 0.0]) + _unit([1.0, 0.5, 0]),
                               atol=1e-12)
    # a vertex on the boundary edge y = -1, in directions through different faces
    for d in ([1.0, 0.2, 0.0], [-1.0, 0.7, 0.0], [0.0, 1.0, 0.0]):
        c = trace_geodesic(s, [0.0, -1.0, 0.0], d, 0.6)
        assert c.length == pytest.approx(0.6, abs=1e-12)
        np.testing.assert_allclose(c.points[-1], [0.0, -1.0, 0.0] + 0.6 * _unit(d), atol=1e-12)
    # heading off the surface: stops at once, at the boundary
    c = trace_geodesic(s, [0.0, -1.0, 0.0], [0.3, -1.0, 0.0], 0.6)
    assert c.hit_boundary and c.length == pytest.approx(0.0, abs=1e-12)
