"""Distance fields, shortest paths and isolines against analytic distances."""

from __future__ import annotations

import numpy as np
import pytest

from fabkit import surfaces
from fabkit.errors import FabkitError, InvalidInput
from fabkit.geometry.distance import (
    DistanceField,
    DistanceSolver,
    curve_from_locations,
    distance_from_curve,
    distance_from_points,
    isolines,
    shortest_path,
)


def _centre_vertex(s):
    return int(np.argmin(np.linalg.norm(s.vertices - s.vertices.mean(0) * [1, 1, 0], axis=1)))


# ---------------------------------------------------------------- heat method from points
def test_plane_point_distance_is_euclidean_and_converges():
    errs = []
    for res in (11, 21, 41):
        s = surfaces.plane(2.0, 2.0, res, units="m")
        c = _centre_vertex(s)
        d = distance_from_points(s, [c]).values
        exact = np.linalg.norm(s.vertices - s.vertices[c], axis=1)
        errs.append(float(np.abs(d - exact).max() / exact.max()))
    # the heat method's short-time smoothing: ~3% at h = 0.05, shrinking with h
    assert errs[2] < 0.035
    assert errs[0] > errs[1] > errs[2]


def test_sphere_point_distance_is_great_circle_and_converges():
    errs = []
    for res in (15, 31):
        s = surfaces.sphere_cap(1.0, 1.2, res, units="m")
        pole = int(np.argmax(s.vertices[:, 2]))
        d = distance_from_points(s, pole).values
        p = s.vertices / np.linalg.norm(s.vertices, axis=1, keepdims=True)
        exact = np.arccos(np.clip(p @ p[pole], -1, 1))
        errs.append(float(np.abs(d - exact).max() / exact.max()))
    assert errs[1] < 0.04
    assert errs[1] < errs[0]


def test_cylinder_point_distance_is_unrolled():
    r = 1.0
    errs = []
    for res in (21, 41):
        s = surfaces.cylinder(radius=r, height=2.0, angle=np.pi, resolution=res, units="m")
        th = np.arctan2(s.vertices[:, 1], s.vertices[:, 0])
        c = int(np.argmin(np.abs(th) + np.abs(s.vertices[:, 2])))
        d = distance_from_points(s, [c]).values
        exact = np.hypot(r * (th - th[c]), s.vertices[:, 2] - s.vertices[c, 2])
        errs.append(float(np.abs(d - exact).max() / exact.max()))
    assert errs[1] < 0.03
    assert errs[1] < errs[0]


def test_xyz_source_is_snapped_to_a_vertex_and_reported():
    s = surfaces.plane(2.0, 2.0, 11, units="m")
    f = distance_from_points(s, [[0.03, 0.02, 0.0]])
    assert f.meta["snap_distance"] == pytest.approx(np.hypot(0.03, 0.02), rel=1e-9)
    assert f.kind == "points"
    assert not f.signed


def test_multisource_is_distance_to_nearest_source():
    errs = []
    for res in (21, 41):
        s = surfaces.plane(2.0, 2.0, res, units="m")
        a, b = 0, s.n_vertices - 1
        both = distance_from_points(s, [a, b]).values
        exact = np.minimum(np.linalg.norm(s.vertices - s.vertices[a], axis=1),
                           np.linalg.norm(s.vertices - s.vertices[b], axis=1))
        errs.append(float(np.abs(both - exact).max() / exact.max()))
    assert errs[1] < 0.02
    assert errs[1] < errs[0]


# ---------------------------------------------------------------- signed heat from curves
def test_plane_signed_distance_from_line_is_exact_and_left_positive():
    s = surfaces.plane(2.0, 2.0, 21, units="m")
    u = s.vertices[:, 1] - 0.1 * s.vertices[:, 0]
    (line,) = isolines(s, u, 0.0137)
    # the isoline runs with larger u on its left, i.e. towards +x here
    assert line.points[-1, 0] > line.points[0, 0]
    d = distance_from_curve(s, line)
    exact = (u - 0.0137) / np.sqrt(1.01)
    assert np.abs(d.values - exact).max() < 1e-9
    assert d.signed and d.kind == "curve"
    ud = distance_from_curve(s, line, signed=False)
    assert np.abs(ud.values - np.abs(exact)).max() < 1e-9


def test_sparse_curve_points_are_joined_across_faces():
    s = surfaces.plane(2.0, 2.0, 21, units="m")
    xy = np.c_[np.linspace(-0.9, 0.9, 5), np.linspace(-0.5, 0.6, 5)]
    loc = s.locate(np.c_[xy, np.zeros(5)])
    d = distance_from_curve(s, (loc.faces, loc.barycentric))
    t = (xy[-1] - xy[0]) / np.linalg.norm(xy[-1] - xy[0])
    exact = (s.vertices[:, :2] - xy[0]) @ np.array([-t[1], t[0]])
    inside = np.abs(s.vertices[:, 0]) < 0.8
    assert np.abs(d.values - exact)[inside].max() < 1e-9


def test_cylinder_signed_distance_from_generator_is_arc_length():
    r = 1.0
    s = surfaces.cylinder(radius=r, height=2.0, angle=np.pi, resolution=41, units="m")
    th = np.arctan2(s.vertices[:, 1], s.vertices[:, 0])
    # the generator at theta = 0.3 as a level set of theta
    (gen,) = isolines(s, th, 0.3)
    d = distance_from_curve(s, gen).values
    # polygonal arc length between grid columns (the mesh is intrinsically flat)
    step = np.pi / 40
    chord = 2 * r * np.sin(step / 2) / step
    exact = -chord * r * (th - 0.3)  # theta grows to the right of a generator run upwards
    sign = np.sign(np.dot(d, exact))
    assert np.abs(sign * d - exact).max() < 1e-3 * np.pi * r


def test_sphere_signed_distance_from_great_circle():
    errs = []
    for res in (21, 41):
        s = surfaces.sphere_cap(1.0, 1.0, res, units="m")
        p = s.vertices / np.linalg.norm(s.vertices, axis=1, keepdims=True)
        (gc,) = isolines(s, s.vertices[:, 1], 0.0)  # the great circle y = 0
        d = distance_from_curve(s, gc).values
        exact = np.arcsin(np.clip(p[:, 1], -1, 1))
        errs.append(float(np.abs(np.abs(d) - np.abs(exact)).max()))
    assert errs[1] < 0.01
    assert errs[1] < errs[0]


def test_field_interpolation_at_points_and_curves():
    s = surfaces.plane(2.0, 2.0, 11, units="m")
    u = 2.0 * s.vertices[:, 0] + 0.5 * s.vertices[:, 1]
    f = DistanceField(s, u)
    q = np.array([[0.123, -0.456, 0.0], [0.7, 0.31, 0.0]])
    assert np.allclose(f.at_points(q), 2 * q[:, 0] + 0.5 * q[:, 1], atol=1e-12)
    assert np.allclose(f.face_gradients, [2.0, 0.5, 0.0], atol=1e-9)
    with pytest.raises(ValueError, match="read-only"):
        f.values[0] = 1.0


def test_solver_is_cached_per_surface():
    s = surfaces.plane(1.0, 1.0, 5)
    assert DistanceSolver.for_surface(s) is DistanceSolver.for_surface(s)
    assert DistanceSolver.for_surface(s) is not DistanceSolver.for_surface(surfaces.plane())


# ---------------------------------------------------------------- shortest paths
def test_shortest_path_on_plane_is_straight():
    s = surfaces.plane(2.0, 2.0, 21, units="m")
    c = shortest_path(s, 0, s.n_vertices - 1)
    assert c.length == pytest.approx(2 * np.sqrt(2), rel=1e-9)
    assert c.meta["vertices"] == [0, s.n_vertices - 1]
    assert np.allclose(c.points, s.point_at(c.faces, c.barycentric), atol=1e-9)


def test_shortest_path_on_sphere_is_great_circle_arc():
    s = surfaces.sphere_cap(1.0, 1.0, 41, units="m")
    a = s.vertices[0] / np.linalg.norm(s.vertices[0])
    b = s.vertices[-1] / np.linalg.norm(s.vertices[-1])
    exact = float(np.arccos(a @ b))
    c = shortest_path(s, s.vertices[0], s.vertices[-1])
    assert c.length == pytest.approx(exact, rel=5e-3)
    assert c.length <= exact * 1.0001  # an inscribed polyhedron is shorter


# ---------------------------------------------------------------- isolines
def test_isolines_of_radial_field_are_closed_circles():
    s = surfaces.plane(2.0, 2.0, 41, units="m")
    r = np.linalg.norm(s.vertices, axis=1)
    (c,) = isolines(s, r, 0.5)
    assert c.meta["closed"]
    assert np.allclose(c.points[0], c.points[-1])
    assert np.abs(np.linalg.norm(c.points, axis=1) - 0.5).max() < 0.01
    assert c.length == pytest.approx(np.pi, rel=0.01)
    # counter-clockwise seen from +z: larger r (outside) on the left? no: left is inside
    area = 0.5 * np.sum(c.points[:-1, 0] * c.points[1:, 1] - c.points[1:, 0] * c.points[:-1, 1])
    assert area < 0  # clockwise: the larger values (outside) are on the left


def test_isovalue_on_vertex_values_does_not_fragment():
    s = surfaces.plane(2.0, 2.0, 21, units="m")
    x = s.vertices[:, 0]
    cs = isolines(s, x, 0.0)  # a whole column of vertices sits exactly on the value
    assert len(cs) == 1
    assert cs[0].length == pytest.approx(2.0, rel=1e-6)
    assert abs(cs[0].meta["isovalue"]) > 0
    assert np.all(cs[0].barycentric.min(1) > -1e-12)


def test_isolines_empty_when_value_out_of_range():
    s = surfaces.plane(2.0, 2.0, 5)
    assert isolines(s, s.vertices[:, 0], 10.0) == []


def test_curve_from_locations_frame_is_orthonormal():
    s = surfaces.sphere_cap(1.0, 1.0, 21, units="m")
    (c,) = isolines(s, s.vertices[:, 0], 0.1)
    c2 = curve_from_locations(s, c.faces, c.barycentric)
    assert np.allclose(np.linalg.norm(c2.tangents, axis=1), 1)
    assert np.abs(np.einsum("ij,ij->i", c2.tangents, c2.normals)).max() < 1e-12


# ---------------------------------------------------------------- bad input
def test_bad_vertex_index_is_caught_before_potpourri3d():
    s = surfaces.plane(1.0, 1.0, 5)
    with pytest.raises(InvalidInput, match=r"outside 0\.\.24"):
        distance_from_points(s, [25])
    with pytest.raises(InvalidInput, match="outside"):
        distance_from_points(s, [-1])
    with pytest.raises(InvalidInput, match="at least one"):
        distance_from_points(s, np.zeros(0, dtype=np.int64))


def test_bad_curve_input():
    s = surfaces.plane(1.0, 1.0, 5)
    with pytest.raises(InvalidInput, match="outside"):
        distance_from_curve(s, ([0, 10_000], [[1, 0, 0], [0, 1, 0]]))
    with pytest.raises(InvalidInput, match="at least 2 points"):
        distance_from_curve(s, ([0], [[1, 0, 0]]))
    with pytest.raises(InvalidInput, match="zero length"):
        distance_from_curve(s, ([0, 0], [[1, 0, 0], [1, 0, 0]]))
    with pytest.raises(InvalidInput, match="SurfaceCurve"):
        distance_from_curve(s, 3)  # type: ignore[arg-type]


def test_bad_path_and_isoline_input():
    s = surfaces.plane(1.0, 1.0, 5)
    with pytest.raises(InvalidInput, match="two different"):
        shortest_path(s, 3, 3)
    with pytest.raises(InvalidInput, match="from the surface"):
        shortest_path(s, 0, [0.0, 0.0, 5.0])
    with pytest.raises(InvalidInput, match="one entry per vertex"):
        isolines(s, np.zeros(3), 0.0)
    with pytest.raises(InvalidInput, match="finite"):
        isolines(s, np.zeros(25), float("nan"))
    with pytest.raises(FabkitError, match="Surface"):
        DistanceSolver("mesh")  # type: ignore[arg-type]


def test_banded_signed_distance_matches_full_solve_inside_the_band():
    s = surfaces.sphere_cap(1000.0, 1.0, 41)
    (gc,) = isolines(s, s.vertices[:, 1], 0.0)
    solver = DistanceSolver(s)
    full = solver.from_curve(gc)
    band = solver.from_curve(gc, band=250.0)
    inside = np.isfinite(band.values)
    assert band.meta["band_faces"] < 0.6 * s.n_faces
    assert np.all(np.abs(full.values[~inside]) > 200.0)  # NaN only beyond the band
    near = inside & (np.abs(full.values) < 150.0)
    assert near.sum() > 100
    assert np.abs(band.values[near] - full.values[near]).max() < 2.0  # 0.2% of the cap
    # isolines skip the faces without values, and match the full field's
    (a,) = band.isolines(100.0)
    (b,) = full.isolines(100.0)
    assert a.length == pytest.approx(b.length, rel=0.01)
    assert np.allclose(band.gradient_at(a.faces), full.face_gradients[a.faces], atol=0.02)
    with pytest.raises(InvalidInput, match="band must be > 0"):
        solver.from_curve(gc, band=-1.0)


def test_what_geometry_central_prints_goes_into_the_error_not_the_terminal(capfd):
    """geometry-central writes its solver diagnostics to the process's file descriptors
    (``Solver internals->factorization error: 1`` on a bad sub-mesh); the user gets them
    inside the one error, not as a stray line."""
    import os

    from fabkit.errors import GeometryError
    from fabkit.geometry.distance import DistanceSolver

    solver = DistanceSolver(surfaces.plane(10.0, 10.0, resolution=4))

    def native_failure() -> None:
        os.write(2, b"Solver internals->factorization error: 1\n")
        os.write(1, b"more native noise\n")
        raise RuntimeError("factorization failed")

    with pytest.raises(GeometryError, match=r"factorization failed \(Solver internals"):
        solver._gc_call(native_failure)
    out, err = capfd.readouterr()
    assert "Solver internals" not in err and "native noise" not in out
    # a call that succeeds returns its value; the descriptors are restored afterwards
    assert solver._gc_call(lambda: 42) == 42
    os.write(2, b"after\n")
    assert "after" in capfd.readouterr().err
