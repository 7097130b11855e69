"""Geodesic patterns: parallel transport (§2.1) and evolution (§2.2) against oracles."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fabkit import surfaces
from fabkit.errors import InvalidInput
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.distance import isolines
from fabkit.patterns.pattern import (
    Pattern,
    curve_distance,
    default_source,
    evolve,
    join_rays,
    parallel_transport,
    reverse_curve,
)


@pytest.fixture(scope="module")
def cylinder():
    return surfaces.cylinder(radius=500.0, height=1000.0, angle=np.pi, resolution=(41, 31))


@pytest.fixture(scope="module")
def cyl_pattern(cylinder):
    src = default_source(cylinder, direction=[0.0, 0.0, 1.0])
    return evolve(cylinder, source=src, width=100.0)


@pytest.fixture(scope="module")
def roof():
    return surfaces.roof(resolution=41)


@pytest.fixture(scope="module")
def roof_pattern(roof):
    return evolve(roof, width=300.0, tolerance=0.10)


# ---------------------------------------------------------------- evolution
def test_cylinder_generators_are_exactly_w_apart(cyl_pattern):
    p = cyl_pattern
    th = [np.arctan2(c.points[:, 1], c.points[:, 0]) for c in p.curves]
    # every curve is a generator: constant angle, spanning the height
    for t, c in zip(th, p.curves):
        assert np.ptp(t) < 1e-6
        assert c.length == pytest.approx(1000.0, rel=1e-6)
    # neighbours are w apart along the (polygonal) arc: 40 chords of angle pi/40
    chord = 2 * 500.0 * np.sin(np.pi / 80)
    arc = np.diff(np.sort([t.mean() for t in th])) / (np.pi / 40) * chord
    assert np.abs(arc - 100.0).max() / 100.0 < 0.005
    assert p.metrics["width_deviation_max"] < 0.005
    assert all(len(c.breakpoints) == 0 for c in p.curves)
    # the half cylinder (arc length ~1571) holds 15 or 16 curves 100 apart
    assert len(p.curves) >= 15
    assert p.metrics["n_breakpoints"] == 0


def test_roof_widths_within_band_and_breakpoints(roof, roof_pattern):
    p = roof_pattern
    w = 300.0
    nn = np.concatenate([p.nearest_widths(i) for i in range(len(p.curves))])
    nn = nn[np.isfinite(nn)]
    assert nn.size > 500
    assert np.mean(np.abs(nn - w) / w <= 0.12) >= 0.95
    # the curves span the roof across (y from -1500 to 1500)
    ys = [c.points[:, 1].mean() for c in p.curves]
    assert min(ys) < -1500 + w and max(ys) > 1500 - w
    assert p.metrics["coverage"] > 0.9
    # a doubly curved roof forces breakpoints, and they are reported with paths
    assert p.metrics["n_breakpoints"] > 0
    assert len(p.breakpoint_paths) >= 1
    assert all(len(bp) >= 2 for bp in p.breakpoint_paths)
    for c in p.curves:
        assert np.all((c.breakpoints > 0) & (c.breakpoints < len(c) - 1))
    # consecutive curves keep their order across the surface
    assert np.all(np.diff(ys) > 0.5 * w)
    assert p.params["source_index"] == int(np.argmin(np.abs(ys)))


def test_roof_pieces_are_geodesic_and_turn_only_at_breakpoints(roof_pattern):
    c = roof_pattern.curves[0]
    d = np.diff(c.points, axis=0)
    ln = np.linalg.norm(d, axis=1)
    keep = ln > 1e-6
    d = d[keep] / ln[keep, None]
    turn = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", d[1:], d[:-1]), -1, 1)))
    # away from breakpoints the polyline bends only by the mesh (a few degrees at edges)
    assert np.median(turn) < 3.0


def test_roof_metrics_strips_are_consistent(roof_pattern):
    m = roof_pattern.metrics
    assert len(m["strips"]) == len(roof_pattern.curves) - 1
    for st in m["strips"]:
        assert st["width_min"] <= st["width_mean"] <= st["width_max"]
        assert st["deviation_max"] >= st["deviation_mean"] >= 0
    assert 0 < m["coverage"] <= 1
    assert m["gap_area"] >= 0
    assert json.dumps(m)  # JSON-ready


def test_tighter_tolerance_gives_more_breakpoints(roof, roof_pattern):
    tight = evolve(roof, width=300.0, tolerance=0.03, sides="left")
    left = [c for c in roof_pattern.curves[roof_pattern.params["source_index"] + 1:]]
    n_loose = sum(len(c.breakpoints) for c in left)
    n_tight = sum(len(c.breakpoints) for c in tight.curves)
    assert n_tight > n_loose
    assert tight.params["tolerance"] == 0.03


# ---------------------------------------------------------------- parallel transport
def test_sphere_widths_follow_jacobi_field():
    R = 1000.0
    s = surfaces.sphere_cap(R, 1.0, 101)
    (gc,) = isolines(s, s.vertices[:, 1], 0.0)  # a great circle ("equator" for the y axis)
    p = parallel_transport(s, curve=gc, width=100.0)
    assert len(p.curves) >= 10
    errs = []
    for i in range(len(p.curves) - 1):
        c = p.curves[i]
        w = p.neighbour_widths[i][:, 1]
        s_arc = c.arc_length - c.arc_length[c.meta["start_index"]]
        ok = np.isfinite(w)
        jacobi = 100.0 * np.cos(s_arc[ok] / R)
        errs.append(np.max(np.abs(w[ok] - jacobi) / jacobi))
        # K > 0: the maximum width sits on the chosen curve
        assert abs(p.metrics["strips"][i]["s_at_max"]) < 0.05 * R
    assert max(errs) < 0.02
    assert p.metrics["extremum_at_curve"] == "max"


def test_saddle_minimum_width_sits_on_the_curve():
    s = surfaces.saddle(size=2.0, a=0.5, resolution=61)
    (line,) = isolines(s, s.vertices[:, 0], 0.0)  # x = 0: the parabola z = -a y^2
    p = parallel_transport(s, curve=line, width=0.2)
    inner = p.metrics["strips"][2:-2]
    assert inner
    for st in inner:  # K < 0: neighbours spread away from the curve
        assert abs(st["s_at_min"]) < 0.1
        assert st["width_max"] > st["width_min"] * 1.05
    assert p.metrics["extremum_at_curve"] == "min"


def test_parallel_transport_angle_and_samples_on_plane():
    s = surfaces.plane(1000.0, 1000.0, 11)
    src = np.c_[np.linspace(-400, 400, 9), np.zeros(9), np.zeros(9)]
    p = parallel_transport(s, curve=src, width=100.0, angle=np.pi / 4)
    assert len(p.curves) == 9
    for c in p.curves:
        t = c.points[-1] - c.points[0]
        assert abs(abs(t[1] / t[0]) - 1.0) < 1e-6  # 45 degrees everywhere on a plane
        assert c.meta["ends_on_boundary"] == [True, True]
    # on a plane parallel lines at 45°: distance 100·sin 45°
    st = p.metrics["strips"][3]
    assert st["width_mean"] == pytest.approx(100 * np.sin(np.pi / 4), rel=1e-6)


# ---------------------------------------------------------------- helpers
def test_default_source_on_plane_runs_along_the_long_side():
    s = surfaces.plane(2000.0, 600.0, (21, 7))
    c = default_source(s)
    assert c.length == pytest.approx(2000.0, rel=1e-6)
    assert np.ptp(c.points[:, 1]) < 1e-6
    assert c.meta["ends_on_boundary"] == [True, True]
    c2 = default_source(s, direction="shortest")
    assert c2.length == pytest.approx(600.0, rel=1e-6)


def test_default_source_along_principal_curvature_on_a_cylinder(cylinder):
    # on a cylinder the minimum-curvature direction is the generator (straight, 1000 long)
    c = default_source(cylinder, direction="min_curvature")
    assert np.ptp(np.arctan2(c.points[:, 1], c.points[:, 0])) < 1e-3
    assert c.length == pytest.approx(1000.0, rel=1e-3)
    c2 = default_source(cylinder, direction="max_curvature")  # around: a half circle
    assert np.ptp(c2.points[:, 2]) < 1e-3 * 500


def test_dominant_curvature_on_jittered_meshes_of_known_curvature():
    """The main axis of the area integral of |shape operator| (Delaunay of random points
    on the exact surface): around a cylinder, along the more curved axis of an elliptic
    paraboloid turned by 0.5 rad (z = a x'² + b y'², a/b = 2.5), none preferred on a
    sphere."""
    from _meshes import cylinder, jittered, paraboloid, sphere

    from fabkit.patterns.curves import dominant_curvature
    d, an = dominant_curvature(jittered(cylinder(500.0, 2.0, 1500.0), 33, seed=3))
    assert abs(d[2]) < np.sin(np.radians(2.0)) and an > 100.0      # K = 0: κ2 = 0
    d, an = dominant_curvature(jittered(paraboloid(2000.0, 2.5e-4, 1e-4, turn=0.5), 33,
                                        seed=3))
    axis = np.array([np.cos(0.5), np.sin(0.5), 0.0])
    assert abs(d @ axis) > np.cos(np.radians(3.0))
    assert 1.5 < an < 2.5          # κx/κy = a/b at the apex, less on the slopes
    _, an = dominant_curvature(jittered(sphere(1000.0, 0.8), 33, seed=3))
    assert an < 1.01
    d, an = dominant_curvature(surfaces.plane(2000.0, 600.0, (21, 7)))   # flat: none
    assert an == 1.0 and abs(d[0]) == pytest.approx(1.0)                 # longest axis
    c = default_source(jittered(cylinder(500.0, 2.0, 1500.0), 33, seed=3),
                       direction="dominant_curvature")             # around: an arc
    assert np.ptp(c.points[:, 2]) < 0.01 * 500 and c.length > 900.0


def test_reverse_and_join_keep_points_on_the_mesh():
    s = surfaces.sphere_cap(1.0, 1.0, 21, units="m")
    a = s.trace_geodesic(s.locate([[0, 0, 1.0]]).points[0], [1, 0.2, 0], 0.6)
    r = reverse_curve(s, a)
    assert np.allclose(r.points, a.points[::-1], atol=1e-9)
    assert np.allclose(s.point_at(r.faces, r.barycentric), r.points, atol=1e-12)
    b = s.trace_geodesic(a.points[0], [-1, -0.2, 0], 0.4)
    j = join_rays(s, b, a)
    assert j.length == pytest.approx(1.0, rel=1e-9)
    assert j.meta["start_index"] == len(b) - 1


def test_curve_distance_is_exact_on_a_cylinder():
    s = surfaces.cylinder(radius=1.0, height=1.0, angle=2.0, resolution=(81, 5), units="m")
    th = np.arctan2(s.vertices[:, 1], s.vertices[:, 0])
    (g0,) = isolines(s, th, 0.0)
    (g1,) = isolines(s, th, 0.5)
    d, _ = curve_distance(g1.points, g1.normals, g0)
    # chord of the polygonal cylinder, turned into arc: 0.5 rad at radius ~1
    assert np.allclose(d, 0.5, rtol=1e-3)



def test_curve_distance_bound_keeps_the_values_it_must_give():
    # max_distance only drops points that are farther: the others get the unbounded
    # values exactly (same nearest sample, same arithmetic)
    s = surfaces.cylinder(radius=1.0, height=1.0, angle=2.0, resolution=(41, 9), units="m")
    th = np.arctan2(s.vertices[:, 1], s.vertices[:, 0])
    (g0,) = isolines(s, th, 0.0)
    d, foot = curve_distance(s.vertices, s.vertex_normals, g0)
    r = 0.3  # arc ~0.3 rad of the 2 rad: about a third of the vertices lie within it
    db, fb = curve_distance(s.vertices, s.vertex_normals, g0, max_distance=r)
    within = d <= r
    assert 0.1 < within.mean() < 0.6  # both cases occur
    assert np.array_equal(db[within], d[within]) and np.array_equal(fb[within], foot[within])
    assert np.all((db[~within] == np.inf) | (db[~within] == d[~within]))


# ---------------------------------------------------------------- value, files, preview
def test_pattern_is_frozen_and_round_trips(tmp_path, roof, roof_pattern):
    p = roof_pattern
    with pytest.raises(AttributeError):
        p.curves = ()  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        p.neighbour_widths[0][0, 0] = 1.0
    path = p.save(tmp_path / "roof.pattern.json")
    q = Pattern.load(path, roof)
    assert len(q.curves) == len(p.curves)
    for a, b in zip(p.curves, q.curves):
        assert np.array_equal(a.faces, b.faces)
        assert np.array_equal(a.barycentric, b.barycentric)
        assert np.array_equal(a.breakpoints, b.breakpoints)
    assert q.metrics["n_breakpoints"] == p.metrics["n_breakpoints"]
    assert q.params == json.loads(json.dumps(p.params))
    assert np.array_equal(np.isnan(q.neighbour_widths[1]), np.isnan(p.neighbour_widths[1]))
    assert path.read_bytes() == p.save(tmp_path / "again.json").read_bytes()


def test_load_checks_the_surface(tmp_path, roof_pattern):
    path = roof_pattern.save(tmp_path / "p.json")
    with pytest.raises(InvalidInput, match="outside"):
        Pattern.load(path, surfaces.roof(resolution=11))
    other = surfaces.roof(resolution=41, height=500.0)
    with pytest.raises(InvalidInput, match="does not lie on this surface"):
        Pattern.load(path, other)
    with pytest.raises(InvalidInput, match="units"):
        Pattern.load(path, surfaces.roof(resolution=41, units="m"))
    loose = Pattern.load(path)  # no surface: only the file's own consistency
    assert len(loose.curves) == len(roof_pattern.curves)
    (tmp_path / "partial.json").write_text(json.dumps({"format": "fabkit.pattern/1",
                                                       "units": "mm", "curves": [{}]}))
    with pytest.raises(InvalidInput, match="malformed"):
        Pattern.load(tmp_path / "partial.json", other)
    (tmp_path / "other.json").write_text(json.dumps({"format": "something"}))
    with pytest.raises(InvalidInput, match=r"not a fabkit\.pattern/1 file"):
        Pattern.load(tmp_path / "other.json", other)
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(InvalidInput, match="not valid JSON"):
        Pattern.load(tmp_path / "bad.json", other)
    with pytest.raises(InvalidInput, match="does not exist"):
        Pattern.load(tmp_path / "missing.json", other)


def test_preview_png(tmp_path, roof, roof_pattern):
    import matplotlib.image as mpimg

    from fabkit.exporters.pattern_preview import preview

    out = preview(roof_pattern, roof, tmp_path / "roof.png", dpi=50)
    img = mpimg.imread(out)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    assert img[..., :3].std() > 0.05  # not a blank canvas
    red = (img[..., 0] > 0.8) & (img[..., 1] < 0.2) & (img[..., 2] < 0.2)
    assert red.sum() > 10  # breakpoints and their paths are drawn
    with pytest.raises(InvalidInput, match=r"\.png"):
        preview(roof_pattern, roof, tmp_path / "roof.jpg")


# ---------------------------------------------------------------- bad input
def test_bad_evolution_input(cylinder):
    src = default_source(cylinder, direction=[0.0, 0.0, 1.0])
    with pytest.raises(InvalidInput, match="width must be > 0"):
        evolve(cylinder, source=src, width=0.0)
    with pytest.raises(InvalidInput, match="width must be > 0"):
        evolve(cylinder, source=src, width=-5.0)
    with pytest.raises(InvalidInput, match="smaller than the surface"):
        evolve(cylinder, source=src, width=1e6)
    with pytest.raises(InvalidInput, match="larger than the surface across the source"):
        evolve(cylinder, source=src, width=1200.0)
    with pytest.raises(InvalidInput, match="tolerance must be > 0"):
        evolve(cylinder, source=src, width=100.0, tolerance=0.0)
    with pytest.raises(InvalidInput, match=r"tolerance .* in \(0, 1\)"):
        evolve(cylinder, source=src, width=100.0, tolerance=1.5)
    with pytest.raises(InvalidInput, match="off the surface"):
        evolve(cylinder, source=[[0.0, 0.0, 0.0], [0.0, 0.0, 100.0]], width=100.0)
    with pytest.raises(InvalidInput, match="sides"):
        evolve(cylinder, source=src, width=100.0, sides="up")


def test_coarse_mesh_warns(cylinder):
    with pytest.warns(UserWarning, match="mean edge lengths"):
        evolve(cylinder, source=default_source(cylinder, direction=[0.0, 0.0, 1.0]), width=60.0,
               sides="left", max_curves=3)


def test_bad_transport_input(cylinder):
    src = default_source(cylinder, direction=[0.0, 0.0, 1.0])
    with pytest.raises(InvalidInput, match="width must be > 0"):
        parallel_transport(cylinder, curve=src, width=0.0)
    with pytest.raises(InvalidInput, match="smaller than the length of the chosen curve"):
        parallel_transport(cylinder, curve=src, width=5000.0)
    with pytest.raises(InvalidInput, match="parallel to the curve"):
        parallel_transport(cylinder, curve=src, width=100.0, angle=0.0)
    with pytest.raises(InvalidInput, match="off the surface"):
        parallel_transport(cylinder, curve=[[0, 0, 0], [0, 0, 300.0]], width=100.0)
    foreign = SurfaceCurve(src.points + 100.0, src.faces, src.barycentric, src.tangents,
                           src.normals)
    with pytest.raises(InvalidInput, match="another surface"):
        parallel_transport(cylinder, curve=foreign, width=100.0)
    with pytest.raises(InvalidInput, match="direction"):
        default_source(cylinder, direction="diagonal")


def test_closed_source_gives_closed_rings_at_width():
    s = surfaces.sphere_cap(1000.0, 1.2, 41)
    (circle,) = isolines(s, s.vertices[:, 2], 900.0)  # a closed circle around the pole
    p = evolve(s, source=circle, width=120.0, sides="right", max_curves=3)
    ring = p.curves[p.params["source_index"] - 1]
    assert ring.meta["closed"]
    assert np.allclose(ring.points[0], ring.points[-1])
    # a circle of latitude 120 mm (arc) further out; the closing joint is a breakpoint
    # (true sphere distance: the tolerance band is kept in the mesh's own distance field,
    # ~an edge length/10 off the sphere's at this resolution)
    polar = np.arccos(ring.points[:, 2] / np.linalg.norm(ring.points, axis=1))
    assert np.abs(polar * 1000.0 - (np.arccos(0.9) * 1000.0 + 120.0)).max() < 0.1 * 120
    assert ring.meta["closure"] in ring.breakpoints.tolist()
    w = p.nearest_widths(p.params["source_index"] - 1)
    assert np.mean(np.abs(w[np.isfinite(w)] - 120.0) / 120.0 <= 0.07) > 0.95


def test_coverage_and_gaps_on_a_plane_are_exact():
    from fabkit.patterns.metrics import pattern_metrics

    s = surfaces.plane(1000.0, 1000.0, 51)
    lines = [isolines(s, s.vertices[:, 1], y)[0] for y in (-300.0, -200.0, 300.0)]
    m, nw = pattern_metrics(s, lines, 100.0, tolerance=0.05)
    # panels of width 100 centred on y = -300, -200, 300 cover y in [-350, -150] and
    # [250, 350]: 30% of the square; gaps: below -350, between -150 and 250, above 350
    assert m["coverage"] == pytest.approx(0.30, abs=0.02)
    assert m["n_gaps"] == 3
    assert m["gaps"][0]["area"] == pytest.approx(400.0 * 1000.0, rel=0.06)
    assert m["gaps"][0]["centroid"][1] == pytest.approx(50.0, abs=15.0)
    assert m["strips"][0]["width_mean"] == pytest.approx(100.0, rel=1e-9)
    assert m["strips"][1]["width_mean"] == pytest.approx(500.0, rel=1e-9)
    assert m["strips"][0]["fraction_within"] == 1.0
    assert m["strips"][1]["fraction_within"] == 0.0
    assert np.isnan(nw[0][:, 0]).all() and np.isnan(nw[2][:, 1]).all()


def test_pattern_curves_keep_the_segment_face_convention(roof, roof_pattern):
    # faces[i] holds the segment from sample i to i + 1 (what unfolding and the signed
    # heat conversion rely on), across breakpoints and the joint of the two first rays
    for c in roof_pattern.curves:
        b = roof.barycentric(c.faces[:-1], c.points[1:])
        assert b.min() > -1e-6


def test_split_level_sets_are_all_followed():
    # rings around the pole of a square sphere cap break into four corner arcs once
    # they reach the sides: every arc becomes a curve of its row
    s = surfaces.sphere_cap(1000.0, 1.2, 41)
    (circle,) = isolines(s, s.vertices[:, 2], 900.0)
    p = evolve(s, source=circle, width=120.0)
    rows = p.params["rows"]
    assert max(len(r) for r in rows) == 4
    assert sorted(i for r in rows for i in r) == list(range(len(p.curves)))
    nn = np.concatenate([p.nearest_widths(i) for i in range(len(p.curves))])
    nn = nn[np.isfinite(nn)]
    assert np.mean(np.abs(nn - 120.0) / 120.0 <= 0.07) > 0.95
    assert p.metrics["coverage"] > 0.85
    for st in p.metrics["strips"]:  # strips only between curves that face each other
        assert st["width_mean"] == pytest.approx(120.0, rel=0.07)


def test_whole_surface_and_band_distances_agree_where_the_evolution_reads_them():
    """The evolution solves on the whole surface (one factorisation reused) where that
    is cheaper than a band per curve; below the band radius both domains must give the
    same signed distance, up to the heat method's boundary effect at the band's rim."""
    from fabkit.geometry.distance import DistanceSolver
    from fabkit.patterns.evolution import _distance_domain

    s = surfaces.roof(resolution=60)  # 5,192 faces, h ≈ 81 mm
    w, h = 100.0, s.mean_edge_length
    band = 1.6 * w + 6.0 * h
    src = default_source(s)
    solver = DistanceSolver(s)
    fb = solver.from_curve(src, band=band)
    assert fb.meta["band_faces"] < s.n_faces  # the band is a real sub-mesh here
    fw = solver.from_curve(src)
    read = np.isfinite(fb.values) & (np.abs(fb.values) <= 1.2 * w)  # |d| ≤ w(1 + τ) and more
    assert read.sum() > 100
    # measured 0.0013 h (0.11 mm); 0.02 h leaves 15x for other meshes and solvers
    assert np.abs(fb.values - fw.values)[read].max() < 0.02 * h
    # the cost model: one curve never pays a whole factorisation for a band's share;
    # many curves whose bands hold most of the surface do
    assert _distance_domain(s, src.length, 0.99 * float(s.area) / src.length, band) == band
    assert _distance_domain(s, src.length, 0.02 * float(s.area) / src.length,
                            0.4 * float(s.area) / src.length) is None


def test_bare_regions_start_one_width_beside_the_curves_already_laid():
    """The half tunnel (negatively curved, a hole): the first evolution leaves flanks
    bare. Each region's evolution starts from the row one width from the curves beside
    it, as the evolution's own next row would (before: from the region's middle, 2
    widths from curve 37 at 1.5 m panels, a 925 mm seam gap). With ``alternate`` the
    source row's parity is the other of its neighbour's (a seam beside a carrying row,
    a carrying row beside a seam) and an empty row keeps the groups apart."""
    from pathlib import Path

    from fabkit.geometry.surface import Surface
    from fabkit.patterns.coverage import evolve_covering
    from fabkit.patterns.metrics import curve_distance
    s = Surface.load(Path(__file__).parent / "data" / "meshes" / "halftunnel.off", units="m")
    w = 0.75
    pat = evolve_covering(s, w, alternate=True)
    cs, rows = pat.curves, pat.params["rows"]
    row_of = {i: r for r, row in enumerate(rows) for i in row}
    beside = [k for k, c in enumerate(cs) if "beside" in c.meta]
    assert len(beside) >= 3
    for k in beside:
        j = cs[k].meta["beside"]
        first = min(i for i in range(len(cs))
                    if cs[i].meta.get("continuation") == cs[k].meta["continuation"])
        assert j < first
        # distance to the curves laid before the region's (the nearest at each sample)
        d = np.min([curve_distance(cs[k].points, cs[k].normals, cs[i])[0]
                    for i in range(first)], axis=0)
        assert 0.85 * w < np.median(d) < 1.15 * w, (k, j, np.median(d) / w)
        assert (row_of[k] - row_of[j]) % 2 == 1
        assert rows[row_of[first] - 1] == []  # no neighbour of the group before it
