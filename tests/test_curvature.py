"""Curvature estimation against analytic oracles (sphere, cylinder, saddle, torus, plane).

Most tests here are Rusinkiewicz's estimator on regular grids (exact on spheres), named
explicitly since the default became jet fitting; jet fitting on irregular meshes is
tested in ``test_trust.py``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fabkit.errors import InvalidInput
from fabkit.geometry.builtin import cylinder, plane, roof, saddle, sphere_cap, torus_patch
from fabkit.geometry.curvature import (
    DirectionStatus,
    asymptotic_directions,
    conjugate_direction,
    corner_areas,
    curvature,
    max_vertex_normals,
)
from fabkit.geometry.surface import Surface

R = 2.0
RES = (17, 33)


def _interior(s: Surface) -> np.ndarray:
    return ~s.is_boundary_vertex


def _random_points(s: Surface, k: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.integers(0, s.n_faces, k), rng.dirichlet([1.0, 1.0, 1.0], k)


# ---------------------------------------------------------------------- oracles
@pytest.mark.parametrize("estimator", ["rusinkiewicz", "jet"])
def test_sphere_gaussian_and_mean_converge(estimator: str) -> None:
    errs = []
    for res in RES:
        s = sphere_cap(radius=R, angle=1.0, resolution=res, units="m")
        c = curvature(s, estimator)
        errs.append(max(np.abs(c.gaussian - 1 / R**2).max() * R**2,
                        np.abs(c.mean - 1 / R).max() * R,
                        np.abs(c.k1 - 1 / R).max() * R, np.abs(c.k2 - 1 / R).max() * R))
    assert errs[0] < 0.05
    assert errs[1] < errs[0] / 3  # second order: halving h quarters the error
    assert c.k1.min() >= c.k2.max() - 1e-2  # ordering k1 >= k2 holds per vertex anyway
    assert np.all(c.k1 >= c.k2)


def test_cylinder_principal_values_and_axis() -> None:
    errs = []
    for res in RES:
        s = cylinder(radius=R, height=3.0, angle=2.0, resolution=res)
        c = s.curvature(estimator="rusinkiewicz")
        i = _interior(s)
        errs.append(max(np.abs(c.k1 - 1 / R).max() * R, np.abs(c.k2).max() * R))
        # the zero-curvature direction is the axis; the other one is horizontal
        assert np.abs(np.abs(c.d2[i, 2]) - 1).max() < 1e-6
        assert np.abs(c.d1[i, 2]).max() < 1e-3
        assert np.abs(c.gaussian[i]).max() < 1e-3 / R**2
    assert errs[0] < 0.02
    assert errs[1] < errs[0] / 3


@pytest.mark.parametrize("estimator", ["rusinkiewicz", "jet"])
def test_saddle_gaussian_at_origin(estimator: str) -> None:
    errs = []
    for res in RES:
        s = saddle(size=1.0, a=1.0, resolution=res)
        c = curvature(s, estimator)
        j = int(np.argmin(np.linalg.norm(s.vertices, axis=1)))
        assert np.linalg.norm(s.vertices[j]) < 1e-12
        errs.append(abs(c.gaussian[j] + 4.0))
        assert abs(c.mean[j]) < 1e-9  # symmetric: H(0) = 0
        assert abs(c.k1[j] - 2.0) < 0.1
    assert errs[0] < 0.15
    if estimator == "jet":  # a quadric is reproduced exactly by a degree-2 jet
        assert errs[1] < 1e-9
    else:
        assert errs[1] < errs[0] / 3


def test_torus_sign_pattern_and_error() -> None:
    Rm, rm = 3.0, 1.0
    errs = []
    for res in (25, 49):
        s = torus_patch(major=Rm, minor=rm, resolution=res)
        c = s.curvature(estimator="rusinkiewicz")
        v = s.vertices
        cosv = (np.hypot(v[:, 0], v[:, 1]) - Rm) / rm
        k_true = cosv / (rm * (Rm + rm * cosv))
        assert np.all(c.gaussian[cosv > 0.2] > 0)   # outside: elliptic
        assert np.all(c.gaussian[cosv < -0.2] < 0)  # inside: hyperbolic
        errs.append(np.abs(c.gaussian - k_true).max())
    assert errs[1] < errs[0] / 3


def test_plane_is_flat() -> None:
    s = plane(width=2.0, height=1.0, resolution=9)
    c = s.curvature(estimator="rusinkiewicz")
    assert np.abs(c.k1).max() < 1e-12 and np.abs(c.k2).max() < 1e-12
    summ = c.summary()
    assert summ.rho_min == np.inf
    assert summ.to_dict()["rho_min"] is None
    f, w = _random_points(s, 5)
    conj = c.conjugate(f, w, np.tile([1.0, 0.0, 0.0], (5, 1)))
    assert np.all(conj.status == DirectionStatus.FLAT)
    assert np.all(np.isnan(conj.directions))
    asym = c.asymptotic(f, w)
    assert np.all(asym.status == DirectionStatus.FLAT)


def test_boundary_vertices_are_reasonable() -> None:
    errs = []
    for res in RES:
        s = sphere_cap(radius=R, angle=1.0, resolution=res)
        c = s.curvature(estimator="rusinkiewicz")
        b = s.is_boundary_vertex
        errs.append(np.abs(c.gaussian[b] * R**2 - 1).max())
    assert errs[0] < 0.1
    assert errs[1] < errs[0] / 2


# ---------------------------------------------------------------------- mesh weights
def test_max_normals_exact_on_sphere() -> None:
    s = sphere_cap(radius=R, angle=1.0, resolution=13)
    n = max_vertex_normals(s.vertices, s.faces)
    i = _interior(s)
    assert np.abs(n[i] - s.vertices[i] / R).max() < 1e-12


def test_corner_areas_sum_and_obtuse_rule() -> None:
    s = roof(resolution=15)
    ca = corner_areas(s.vertices, s.faces)
    assert np.allclose(ca.sum(1), s.face_areas, rtol=1e-12)
    assert np.all(ca > 0)
    # obtuse at corner 0: each acute corner gets the right triangle cut off by the
    # perpendicular bisector of its edge to the obtuse corner, area (l/2)²·tan(angle)/2
    v = np.array([[0.0, 0, 0], [2, 0, 0], [-1.5, 0.5, 0]])
    ob = corner_areas(v, np.array([[0, 1, 2]]))
    ang = Surface(v, [[0, 1, 2]]).corner_angles[0]
    l01, l02 = 2.0, np.hypot(1.5, 0.5)
    assert ob[0, 1] == pytest.approx(0.5 * (l01 / 2) ** 2 * np.tan(ang[1]))
    assert ob[0, 2] == pytest.approx(0.5 * (l02 / 2) ** 2 * np.tan(ang[2]))
    assert ob.sum() == pytest.approx(0.5 * 2 * 0.5)
    # right-isosceles (not obtuse): Voronoi split 1/4, 1/4... of area to the acute ones
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    ra = corner_areas(v, np.array([[0, 1, 2]]))
    assert ra[0].tolist() == pytest.approx([0.25, 0.125, 0.125])


# ---------------------------------------------------------------------- value object
def test_value_object_is_cached_read_only_and_consistent() -> None:
    s = saddle(resolution=11)
    c = s.curvature(estimator="rusinkiewicz")
    assert s.curvature(estimator="rusinkiewicz") is c
    assert curvature(s, "jet") is not c and curvature(s, "jet") is s.curvature()
    with pytest.raises(ValueError, match="read-only"):
        c.k1[0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        c.tensor[0, 0, 0] = 1.0
    # (d1, d2, n) right-handed and orthonormal; tensor = k1 d1d1ᵀ + k2 d2d2ᵀ, S n = 0
    assert np.allclose(np.cross(c.d1, c.d2), c.normals, atol=1e-12)
    rebuilt = (c.k1[:, None, None] * np.einsum("ki,kj->kij", c.d1, c.d1)
               + c.k2[:, None, None] * np.einsum("ki,kj->kij", c.d2, c.d2))
    assert np.allclose(rebuilt, c.tensor, atol=1e-12)
    assert np.abs(np.einsum("kij,kj->ki", c.tensor, c.normals)).max() < 1e-12
    # the 2×2 shape operator in the frame is the same tensor
    u, v = c.frame[:, 0], c.frame[:, 1]
    assert np.allclose(c.shape_operator[:, 0, 1], np.einsum("ki,kij,kj->k", u, c.tensor, v))
    assert np.allclose(np.trace(c.shape_operator, axis1=1, axis2=2), 2 * c.mean)
    assert np.allclose(np.linalg.det(c.shape_operator), c.gaussian)


def test_interpolation_reproduces_vertices_and_sphere() -> None:
    s = sphere_cap(radius=R, angle=1.0, resolution=17)
    c = s.curvature(estimator="rusinkiewicz")
    # at a corner the interpolant is the vertex value
    f = np.arange(0, s.n_faces, 7)
    at = c.at(f, np.tile([0.0, 1.0, 0.0], (len(f), 1)))
    vid = s.faces[f, 1]
    assert np.allclose(at.k1, c.k1[vid], atol=1e-12)
    assert np.allclose(at.tensor, c.tensor[vid], atol=1e-12)
    # anywhere on the sphere: umbilic with 1/R
    f, w = _random_points(s, 200)
    at = c.at(f, w)
    assert np.abs(at.k1 - 1 / R).max() * R < 0.02
    assert np.abs(at.k2 - 1 / R).max() * R < 0.02
    assert np.abs(np.einsum("kij,kj->ki", at.tensor, at.normals)).max() < 1e-12
    p = c.at_points(s.point_at(f, w) * 1.001)
    assert np.allclose(p.k1, at.k1, atol=1e-6)


def test_interpolated_cylinder_keeps_axis_direction() -> None:
    s = cylinder(radius=R, height=3.0, angle=2.0, resolution=17)
    at = s.curvature(estimator="rusinkiewicz").at(*_random_points(s, 300, seed=3))
    assert np.abs(np.abs(at.d2[:, 2]) - 1).max() < 1e-6
    assert np.abs(at.k1 * R - 1).max() < 0.02


# ---------------------------------------------------------------------- conjugate directions
def test_conjugate_on_cylinder_is_the_axis() -> None:
    s = cylinder(radius=R, height=3.0, angle=2.0, resolution=17)
    c = s.curvature(estimator="rusinkiewicz")
    f, w = _random_points(s, 100, seed=1)
    at = c.at(f, w)
    rng = np.random.default_rng(2)
    ang = rng.uniform(-1.4, 1.4, 100)  # away from the axis (|angle to d1| < 80°)
    v = np.cos(ang)[:, None] * at.d1 + np.sin(ang)[:, None] * at.d2
    conj = at.conjugate(v)
    assert np.all(conj.status == DirectionStatus.OK)
    assert np.abs(np.abs(conj.directions[:, 2]) - 1).max() < 1e-6
    # the axis itself is asymptotic: self-conjugate
    axis = c.conjugate(f, w, np.tile([0.0, 0.0, 1.0], (100, 1)), rtol=1e-3)
    assert np.all(axis.status == DirectionStatus.ASYMPTOTIC)
    assert np.abs(axis.directions[:, 2] - 1).max() < 1e-6


def test_conjugate_on_sphere_is_orthogonal() -> None:
    s = sphere_cap(radius=R, angle=1.0, resolution=17)
    at = s.curvature(estimator="rusinkiewicz").at(*_random_points(s, 100))
    rng = np.random.default_rng(4)
    v = rng.normal(size=(100, 3))
    conj = at.conjugate(v)
    vt = v - np.einsum("ki,ki->k", v, at.normals)[:, None] * at.normals
    vt /= np.linalg.norm(vt, axis=1, keepdims=True)
    assert np.abs(np.einsum("ki,ki->k", conj.directions, vt)).max() < 0.02
    # any orthogonal pair is (nearly) conjugate: vᵀ S (n × v) ≈ 0 relative to 1/R
    w = np.cross(at.normals, vt)
    assert np.abs(np.einsum("ki,kij,kj->k", vt, at.tensor, w)).max() * R < 0.02


def test_conjugate_identity_on_freeform() -> None:
    s = roof(resolution=21)
    at = s.curvature(estimator="rusinkiewicz").at(*_random_points(s, 300, seed=5))
    v = np.random.default_rng(6).normal(size=(300, 3))
    conj = at.conjugate(v)
    ok = conj.status == DirectionStatus.OK
    assert ok.sum() > 250
    w = conj.directions
    scale = np.maximum(np.abs(at.k1), np.abs(at.k2))
    vt = v - np.einsum("ki,ki->k", v, at.normals)[:, None] * at.normals
    resid = np.einsum("ki,kij,kj->k", vt / np.linalg.norm(vt, axis=1, keepdims=True),
                      at.tensor, w)
    assert np.abs(resid[ok] / scale[ok]).max() < 1e-10
    assert np.allclose(np.linalg.norm(w, axis=1), 1.0)
    assert np.abs(np.einsum("ki,ki->k", w, at.normals)).max() < 1e-12
    # orientation: (v × w)·n >= 0
    assert np.all(np.einsum("ki,ki->k", np.cross(vt, w), at.normals)[ok] > 0)


def test_conjugate_of_asymptotic_direction_is_itself() -> None:
    s = saddle(size=1.0, a=1.0, resolution=17)
    at = s.curvature(estimator="rusinkiewicz").at(*_random_points(s, 50, seed=7))
    asym = at.asymptotic()
    assert np.all(asym.status == DirectionStatus.OK)
    conj = at.conjugate(asym.first, rtol=1e-8)
    assert np.all(conj.status == DirectionStatus.ASYMPTOTIC)
    assert np.allclose(conj.directions, asym.first, atol=1e-12)


# ---------------------------------------------------------------------- asymptotic directions
def test_asymptotic_directions_saddle_sphere_cylinder() -> None:
    s = saddle(size=1.0, a=1.0, resolution=17)
    c = s.curvature(estimator="rusinkiewicz")
    j = int(np.argmin(np.linalg.norm(s.vertices, axis=1)))
    a = c.asymptotic()
    assert a.status[j] == DirectionStatus.OK
    # at the origin of z = x² − y² they are the diagonals (1, ±1, 0)/√2
    assert abs(abs(a.first[j][0]) - np.sqrt(0.5)) < 1e-6
    assert abs(abs(a.first[j][1]) - np.sqrt(0.5)) < 1e-6
    assert abs(float(a.first[j] @ a.second[j])) < 1e-6
    # normal curvature vanishes along both wherever K < 0
    hyper = a.status == DirectionStatus.OK
    kn1 = np.einsum("ki,kij,kj->k", a.first, c.tensor, a.first)
    kn2 = np.einsum("ki,kij,kj->k", a.second, c.tensor, a.second)
    assert np.abs(kn1[hyper]).max() < 1e-12 and np.abs(kn2[hyper]).max() < 1e-12
    # sphere: none
    sph = sphere_cap(radius=R, angle=1.0, resolution=9).curvature(
        estimator="rusinkiewicz").asymptotic()
    assert np.all(sph.status == DirectionStatus.NONE) and np.all(np.isnan(sph.first))
    # exact parabolic data: the zero direction, twice
    pa = asymptotic_directions([1.0], [0.0], [[1.0, 0, 0]], [[0, 1.0, 0]], flat_tol=1e-9)
    assert pa.status[0] == DirectionStatus.PARABOLIC
    assert pa.first[0].tolist() == [0, 1.0, 0] and pa.second[0].tolist() == [0, 1.0, 0]


def test_conjugate_direction_function_exact_principal_frame() -> None:
    # diag(k1, k2) in the xy-plane: w ⟂ S v analytic
    s = np.array([[[2.0, 0, 0], [0, -1.0, 0], [0, 0, 0]]])
    v = np.array([[1.0, 1.0, 0.0]]) / np.sqrt(2)
    r = conjugate_direction(s, [[0, 0, 1.0]], v)
    expect = np.array([1.0, 2.0, 0.0]) / np.sqrt(5)  # (2, -1)·(1, 1) … w ⟂ (2, -1)
    assert np.allclose(r.directions[0], expect)
    assert float(v[0] @ s[0] @ r.directions[0]) == pytest.approx(0.0, abs=1e-15)


# ---------------------------------------------------------------------- summary
def test_summary_on_sphere() -> None:
    s = sphere_cap(radius=R, angle=1.0, resolution=33, units="m")
    summ = s.curvature(estimator="rusinkiewicz").summary(exclude_boundary=True)
    assert summ.rho_min == pytest.approx(R, rel=1e-3)
    assert summ.abs_gaussian_max == pytest.approx(1 / R**2, rel=2e-3)
    assert summ.k1[0] <= summ.k1[1] and summ.gaussian[0] > 0
    d = summ.to_dict()
    assert d["units"] == "m" and d["rho_min"] == pytest.approx(R, rel=1e-3)
    assert "rho_min" in summ.to_text() and "1/m" in summ.to_text()
    assert summ.n_vertices == int((~s.is_boundary_vertex).sum())


# ---------------------------------------------------------------------- bad input
def test_bad_inputs() -> None:
    s = saddle(resolution=7)
    c = s.curvature(estimator="rusinkiewicz")
    with pytest.raises(InvalidInput, match="estimator must be one of rusinkiewicz, jet"):
        curvature(s, "magic")
    with pytest.raises(InvalidInput, match="faces refer to faces outside"):
        c.at([s.n_faces], [[1.0, 0, 0]])
    with pytest.raises(InvalidInput, match="barycentric must have shape"):
        c.at([0, 1], [[1.0, 0, 0]])
    with pytest.raises(InvalidInput, match="barycentric holds NaN"):
        c.at([0], [[np.nan, 0, 0]])
    with pytest.raises(InvalidInput, match="tangents must have shape"):
        c.at([0], [[1.0, 0, 0]]).conjugate([[1.0, 0]])
    at2 = c.at([0, 1], [[1.0, 0, 0], [0, 1.0, 0]])
    with pytest.raises(InvalidInput, match=r"rows 1 are zero or along the normal"):
        c.conjugate([0, 1], [[1.0, 0, 0], [0, 1.0, 0]],
                    [[1.0, 0, 0], at2.normals[1] * 3.0])
    with pytest.raises(InvalidInput, match="barycentric must be given"):
        c.asymptotic([0])
    with pytest.raises(InvalidInput, match="vertices refer to vertices outside"):
        c.at_vertices([-1])
    tri = Surface([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    with pytest.raises(InvalidInput, match="every vertex is on the boundary"):
        tri.curvature(estimator="rusinkiewicz").summary(exclude_boundary=True)


# ---------------------------------------------------------------------- invariants
@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), scale=st.floats(0.01, 100.0),
       estimator=st.sampled_from(["rusinkiewicz", "jet"]))
def test_equivariant_under_rigid_motion_and_scaling(seed: int, scale: float,
                                                    estimator: str) -> None:
    base = roof(length=4.0, width=3.0, height=0.9, resolution=11)
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))  # a rotation keeps the orientation
    moved = Surface(scale * base.vertices @ q.T + rng.normal(size=3), base.faces)
    c0, c1 = curvature(base, estimator), curvature(moved, estimator)
    kmax = np.abs(c0.k1).max() + np.abs(c0.k2).max()
    assert np.abs(c1.k1 * scale - c0.k1).max() < 1e-8 * kmax
    assert np.abs(c1.k2 * scale - c0.k2).max() < 1e-8 * kmax
    assert np.abs(c1.tensor * scale - q @ c0.tensor @ q.T).max() < 1e-8 * kmax
    assert np.allclose(c1.normals, c0.normals @ q.T, atol=1e-9)


def test_umbilic_mask_and_unreferenced_vertices() -> None:
    sph = sphere_cap(radius=R, angle=1.0, resolution=17).curvature(estimator="rusinkiewicz")
    assert sph.umbilic(rtol=0.05)[~sph.surface.is_boundary_vertex].all()
    cyl = cylinder(radius=R, height=3.0, angle=2.0, resolution=9).curvature(
        estimator="rusinkiewicz")
    assert not cyl.umbilic().any()
    s = saddle(resolution=7)
    # a vertex no face uses is dropped by Surface (solvers fail on it), with a warning
    with pytest.warns(UserWarning, match="dropped 1 vertices that no face uses"):
        extra = Surface(np.vstack([s.vertices, [[9.0, 9.0, 9.0]]]), s.faces)
    assert extra.n_vertices == s.n_vertices
    c = extra.curvature(estimator="rusinkiewicz")
    assert np.isfinite(c.k1).all()
    assert c.summary().n_vertices == s.n_vertices
    assert c.summary().abs_gaussian_max == pytest.approx(
        s.curvature(estimator="rusinkiewicz").summary().abs_gaussian_max)


def _ellipsoid(sub: int, a: float = 3.0, b: float = 2.0, c: float = 1.5) -> tuple[
        Surface, np.ndarray, np.ndarray]:
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=sub)
    v = np.asarray(m.vertices) * [a, b, c]
    x, y, z = v.T
    q = x * x / a**4 + y * y / b**4 + z * z / c**4
    k = 1 / (a * a * b * b * c * c * q * q)
    h = np.abs(x * x + y * y + z * z - a * a - b * b - c * c) / (2 * (a * b * c) ** 2 * q**1.5)
    return Surface(v, np.asarray(m.faces)), k, h


@pytest.mark.parametrize(("estimator", "normals"), [("rusinkiewicz", "max"),
                                                    ("rusinkiewicz", "jet"), ("jet", "max")])
def test_irregular_closed_ellipsoid(estimator: str, normals: str) -> None:
    # a subdivided icosahedron squashed to an ellipsoid: irregular, closed, K > 0 varying
    errs = []
    for sub in (3, 4):
        s, k, h = _ellipsoid(sub)
        c = curvature(s, estimator, normals=normals)
        errs.append((np.abs(c.gaussian - k).max() / k.max(), np.abs(c.mean - h).max() / h.max()))
        assert np.all(c.gaussian > 0)
    assert errs[1][0] < 0.05 and errs[1][1] < 0.03
    assert errs[1][0] < errs[0][0] / 2.5
    if (estimator, normals) != ("rusinkiewicz", "max"):  # Max's normals: first order only
        assert errs[1][1] < errs[0][1] / 2.5


def test_bad_normals_option() -> None:
    with pytest.raises(InvalidInput, match="normals must be one of max, jet, got 'pca'"):
        curvature(saddle(resolution=5), normals="pca")


def test_jet_in_chunks_matches_one_block() -> None:
    from fabkit.geometry.curvature import _jet

    s = roof(resolution=21)
    idx = np.arange(s.n_vertices)
    n1, t1 = _jet(s, idx, s.vertex_normals)
    n2, t2 = _jet(s, idx, s.vertex_normals, chunk=97)
    assert np.array_equal(n1, n2) and np.array_equal(t1, t2)
    assert "Curvature(estimator='jet'" in repr(s.curvature())  # the default
    assert "Curvature(estimator='rusinkiewicz'" in repr(s.curvature(estimator="rusinkiewicz"))


# ---------------------------------------------------------------------- degree-4 jet normals
def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", a, b)), 0.0, 1.0)))


def test_degree4_jet_normals_on_jittered_meshes() -> None:
    """Vertex normals against the closed form on Delaunay meshes of random points: a
    paraboloid z = a x² + b y² (its curvature changes: the degree-2 fit keeps the cubic
    terms) and the boundary of a cylinder (one-sided fits). Measured at n = 13, seed 5:
    degree 2 0.23° / 0.20°, degree 4 0.007° / 0.10° (the boundary of a cylinder at
    edge/R = 0.17); the thresholds are 2× the measured."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parent))
    from _meshes import cylinder as jcyl
    from _meshes import jittered, paraboloid

    from fabkit.geometry.curvature import jet_normals, jet_normals_at
    a, b = 2.5e-4, 1.0e-4
    s = jittered(paraboloid(2000.0, a, b), 13, seed=5)
    v = s.vertices
    exact = np.stack([-2 * a * v[:, 0], -2 * b * v[:, 1], np.ones(len(v))], 1)
    exact /= np.linalg.norm(exact, axis=1)[:, None]
    assert _angle_deg(jet_normals(s, 2), exact).max() > 0.1
    assert _angle_deg(jet_normals(s, 4), exact).max() < 0.015
    c = jittered(jcyl(500.0, 1.6, 1000.0), 13, seed=5)
    ex = c.vertices * [1.0, 1.0, 0.0]
    ex /= np.linalg.norm(ex, axis=1)[:, None]
    bd = c.is_boundary_vertex
    a2, a4 = (_angle_deg(jet_normals(c, d)[bd], ex[bd]) for d in (2, 4))
    # measured: medians 0.094° / 0.017°, worst 0.20° / 0.10°
    assert np.median(a4) < 0.4 * np.median(a2)
    assert a4.max() < 0.2
    # at the face corners the blended jet normals are the vertex normals; inside a face
    # they follow the paraboloid: measured 0.039° at the centroids (the reference is
    # the normal above the centroid, ~0.05° from the points the corners' jets see)
    f = np.arange(s.n_faces)
    eye = np.tile(np.eye(3)[0], (s.n_faces, 1))
    assert np.allclose(jet_normals_at(s, f, eye), jet_normals(s, 4)[s.faces[:, 0]], atol=1e-12)
    p = v[s.faces].mean(axis=1)
    ep = np.stack([-2 * a * p[:, 0], -2 * b * p[:, 1], np.ones(len(p))], 1)
    ep /= np.linalg.norm(ep, axis=1)[:, None]
    assert _angle_deg(jet_normals_at(s, f, np.full((s.n_faces, 3), 1 / 3)), ep).max() < 0.08
    with pytest.raises(InvalidInput, match="degree"):
        jet_normals(s, 3)
