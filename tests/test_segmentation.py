"""Segmentation as paper 1 §2.2 does it (issue #20): a piecewise-geodesic family cut
along its breakpoint paths into patches with one geodesic family each; seams; the
placement of evolution pieces (issue #19)."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from fabkit import surfaces
from fabkit.errors import InvalidInput
from fabkit.geometry.builtin import grid
from fabkit.patterns.pattern import default_source, evolve
from fabkit.patterns.segmentation import Segmentation, boundary_polylines, segment, sub_surface

W, TOL = 450.0, 0.05


@pytest.fixture(scope="module")
def lobes():
    return surfaces.two_lobes(height=1200.0, resolution=(25, 13))


@pytest.fixture(scope="module")
def auto(lobes):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # coarse mesh: fewer than 3 edges per strip
        return segment(lobes, width=W, tolerance=TOL,
                       source=default_source(lobes, "shortest"))


def test_family_cut_along_breakpoint_paths(lobes, auto):
    whole = auto.metrics["whole"]
    # one piecewise-geodesic family over the whole surface needs breakpoints ...
    assert whole["n_breakpoints"] > 0 and not whole["within_tolerance"]
    (cut, *_) = auto.metrics["cuts"]
    assert cut["n_paths"] >= 1 and cut["n_pieces"] >= 2
    assert len(auto.patches) >= 2
    # ... and the patches cut along its breakpoint paths each hold one family: every
    # curve is one geodesic, the width within the tolerance
    held = [p for p in auto.patches if p.metrics["within_tolerance"]]
    assert len(held) >= 2
    for p in held:
        assert p.metrics["n_breakpoints"] == 0
        assert all(len(c.breakpoints) == 0 for c in p.pattern.curves)
        assert p.metrics["width_deviation_max"] <= TOL
    assert auto.metrics["area_within"] == pytest.approx(
        sum(p.metrics["area"] for p in held) / lobes.area, rel=1e-12)


def test_patches_partition_the_surface_and_map_back(lobes, auto):
    faces = np.concatenate([p.faces for p in auto.patches])
    assert np.array_equal(np.sort(faces), np.arange(lobes.n_faces))
    for p in auto.patches:
        np.testing.assert_array_equal(p.vertex_map[p.surface.faces], lobes.faces[p.faces])
        if p.pattern is not None:
            c = p.pattern.curves[0]
            q = p.to_parent(c)
            np.testing.assert_allclose(lobes.point_at(q.faces, q.barycentric), c.points,
                                       atol=1e-9)


def test_seams_between_patches(lobes, auto):
    assert auto.seams and auto.metrics["n_seams"] == len(auto.seams)
    ef = lobes.edge_faces
    inner = (ef >= 0).all(axis=1)
    total = 0.0
    for s in auto.seams:
        a, b = s["patches"]
        la, lb = auto.labels[ef[inner, 0]], auto.labels[ef[inner, 1]]
        pair = ((la == a) & (lb == b)) | ((la == b) & (lb == a))
        assert s["length"] == pytest.approx(float(lobes.edge_lengths[inner][pair].sum()),
                                            rel=1e-12)
        total += s["length"]
        if s["angle_mean"] is not None:  # undirected families: an angle in [0, π/2]
            assert 0.0 <= s["angle_mean"] <= s["angle_max"] <= math.pi / 2
        poly = sum(float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())
                   for q in s["polylines"])
        assert poly == pytest.approx(s["length"], rel=1e-12)
    assert total == pytest.approx(auto.metrics["boundary_length"], rel=1e-12)


def test_as_pattern_on_the_parent(lobes, auto):
    pat = auto.as_pattern(lobes)
    assert pat.params["method"] == "segmented"
    assert len(pat.curves) == sum(len(p.pattern.curves) for p in auto.patches
                                  if p.pattern is not None)
    assert set(pat.params["patch_of_curve"]) <= {p.label for p in auto.patches}
    for c in pat.curves:  # every curve lies on the parent surface
        np.testing.assert_allclose(lobes.point_at(c.faces, c.barycentric), c.points,
                                   atol=1e-6)
    other = surfaces.two_lobes(height=1000.0, resolution=(25, 13))
    with pytest.raises(InvalidInput, match="surface that was segmented"):
        auto.as_pattern(other)


def test_save_load_round_trip(lobes, auto, tmp_path):
    path = auto.save(tmp_path / "seg.json")
    assert json.loads(path.read_text())["format"] == "fabkit.segmentation/1"
    back = Segmentation.load(path, lobes)
    np.testing.assert_array_equal(back.labels, auto.labels)
    assert [s["length"] for s in back.seams] == [s["length"] for s in auto.seams]
    for a, b in zip(back.patches, auto.patches):
        np.testing.assert_array_equal(a.faces, b.faces)
    with pytest.raises(InvalidInput, match="another surface"):
        Segmentation.load(path, surfaces.two_lobes(height=1000.0, resolution=(25, 13)))


def test_patch_preview(lobes, auto, tmp_path):
    from matplotlib.image import imread

    from fabkit.exporters.plots import segmentation_preview
    png = segmentation_preview(auto, lobes, tmp_path / "seg.png", dpi=50, size=6.0)
    assert imread(png).shape[1] == 300  # 6 in × 50 dpi


def test_labels_give_one_patch_each(lobes):
    cen = lobes.vertices[lobes.faces].mean(axis=1)
    lab = (cen[:, 0] > 0).astype(np.int64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        seg = segment(lobes, width=600.0, tolerance=0.1, labels=lab)
    assert len(seg.patches) == 2 and seg.params["mode"] == "labels"
    np.testing.assert_array_equal(seg.labels, lab)
    for i, p in enumerate(seg.patches):
        np.testing.assert_array_equal(p.faces, np.nonzero(lab == i)[0])
        assert p.pattern is not None and p.pattern.params["method"] == "evolution"
    (s,) = seg.seams
    assert s["patches"] == [0, 1]
    # the seam is the grid line x = 0: z = −H (y / W)² there (the lobes blend halfway)
    y = np.unique(np.round(lobes.vertices[:, 1], 9))
    z = -1200.0 * (y / 2000.0) ** 2
    assert s["length"] == pytest.approx(float(np.hypot(np.diff(y), np.diff(z)).sum()),
                                        rel=1e-9)


#: the sphere band of issue #19: radius, width, tolerance (mm); level set 1.8 m long
R_S, W_S, TAU_S = 1000.0, 300.0, 0.07
SPAN_S = 1800.0 / (R_S * math.cos(W_S / R_S))
#: the longest geodesic within ±τ of the level set d = w of a great circle
ELL_S = 2 * R_S * math.acos(math.sin(W_S * (1 - TAU_S) / R_S) / math.sin(W_S * (1 + TAU_S) / R_S))


def _sphere(u, v):
    return np.stack([R_S * np.cos(v) * np.cos(u), R_S * np.cos(v) * np.sin(u),
                     R_S * np.sin(v)], -1)


def _second_curve(s):
    src = _sphere(np.linspace(-SPAN_S / 2, SPAN_S / 2, 200), np.zeros(200))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = evolve(s, width=W_S, tolerance=TAU_S, source=src, sides="left", max_curves=2)
    c = p.curves[1]
    assert c.meta["n_pieces"] == math.ceil(c.length / ELL_S) == 2
    assert len(c.breakpoints) == 1
    return c


def test_sphere_first_piece_from_the_end():
    """Issue #19: on a sphere of radius R a geodesic stays within ±τ of the level set
    d = w of a great circle over at most ℓ = 2R·acos(sin(w(1−τ)/R) / sin(w(1+τ)/R))
    (R = 1 m, w = 300 mm, τ = 0.07: ℓ = 1020 mm). The level set of 1.8 m needs
    ⌈1800 / ℓ⌉ = 2 pieces; a first piece in its middle leaves two ends: 3."""
    s = grid(_sphere, (-SPAN_S / 2, SPAN_S / 2), (-0.2, 0.45), (49, 19), "mm", "sphere_band")
    c = _second_curve(s)
    assert c.length == pytest.approx(1800.0, rel=0.02)
    assert c.meta["anchor"] in (0.0, pytest.approx(c.meta["anchors_tried"][2]))


@pytest.mark.parametrize(("n", "seed"), [(25, 3), (33, 1), (41, 2)])
def test_sphere_two_pieces_on_a_jittered_mesh(n: int, seed: int):
    """The case above on irregular meshes (Delaunay of jittered points on the exact
    sphere): still ⌈1800 / ℓ⌉ = 2 pieces. The start sample of a piece anchored at the
    level set's end sits where the distance field is known to the mesh's resolution
    (here up to 8 % of τ outside the band over half a segment); that must not make
    the three-piece middle start win (it did for n = 41, seed 2)."""
    from _meshes import jittered
    s = jittered(lambda u, v: _sphere(0.5 * SPAN_S * u, -0.2 + 0.325 * (v + 1.0)), n, seed,
                 name="sphere_band")
    c = _second_curve(s)
    assert c.length == pytest.approx(1800.0, rel=0.03)


def test_boundary_polylines_of_a_straight_cut():
    s = surfaces.plane(1000.0, 1000.0, resolution=11)
    cen = s.vertices[s.faces].mean(axis=1)
    (line,) = boundary_polylines(s, (cen[:, 0] > 0).astype(int))
    assert len(line) == 11
    np.testing.assert_allclose(line[:, 0], 0.0, atol=1e-12)
    assert np.ptp(line[:, 1]) == pytest.approx(1000.0)
    assert boundary_polylines(s, np.zeros(s.n_faces, int)) == []


def test_empty_patch_sub_surface(lobes):
    with pytest.raises(InvalidInput, match="a patch needs at least one face, got none"):
        sub_surface(lobes, np.zeros(0, dtype=np.int64))
    with pytest.raises(InvalidInput, match="must not repeat"):
        sub_surface(lobes, [0, 0, 1])


def test_bad_parameters(lobes):
    with pytest.raises(InvalidInput,
                       match="method must be one of evolution, parallel-transport, level-set"):
        segment(lobes, width=W, method="voronoi")
    with pytest.raises(InvalidInput, match=r"tolerance .* in \(0, 1\)"):
        segment(lobes, width=W, tolerance=1.5)
    with pytest.raises(InvalidInput, match="width"):
        segment(lobes, width=0.0)
    with pytest.raises(InvalidInput, match="max_patches must be ≥ 1"):
        segment(lobes, width=W, max_patches=0)
    with pytest.raises(InvalidInput, match="reach"):
        segment(lobes, width=W, reach=-1.0)
    with pytest.raises(InvalidInput, match=r"nu .* ≥ 0"):
        segment(lobes, width=W, labels=np.zeros(lobes.n_faces, int), method="level-set",
                nu=-1.0)


def test_bad_labels(lobes):
    with pytest.raises(InvalidInput, match=rf"one patch label per face \({lobes.n_faces}\), "
                                           "got shape"):
        segment(lobes, width=W, labels=np.zeros(5, int))
    lab = np.zeros(lobes.n_faces, int)
    lab[:10] = 2  # label 1 unused
    with pytest.raises(InvalidInput, match="patch 1 has no faces"):
        segment(lobes, width=W, labels=lab)
    with pytest.raises(InvalidInput, match="labels must be integers"):
        segment(lobes, width=W, labels=np.full(lobes.n_faces, 0.5))


def test_coverage_within_tolerance_on_a_plane():
    """Straight lines x = −400 … 400 mm, 200 mm apart, on the 1 m square (h = 50 mm):
    every vertex lies within w(1 + τ)/2 = 107 mm of a line whose width is exactly w, so
    all of it is covered within tolerance. Say the line at x = −400 had neighbours
    260 mm away (+30 %): the vertices nearer than 107 mm to it and to no other line
    (x ≤ −350, four columns) no longer count, the quads between x = −350 and −300 count
    half (their triangles have one and two good corners of three): 1 − 3.5·50/1000 =
    0.825, exactly; the coverage itself stays 1. A sample no neighbour faces (NaN: a
    free panel edge at a seam or the boundary) holds."""
    from fabkit.patterns.pattern import parallel_transport
    from fabkit.patterns.segmentation import coverage_within
    s = surfaces.plane(1000.0, 1000.0, resolution=21)
    pat = parallel_transport(s, width=200.0, curve=default_source(s, [1.0, 0.0, 0.0]),
                             offset=100.0)
    xs = [float(c.points[:, 0].mean()) for c in pat.curves]
    assert np.allclose(sorted(xs), [-400, -200, 0, 200, 400], atol=1e-9)
    ws = [pat.nearest_widths(i) for i in range(len(pat.curves))]
    held = [False] * len(ws)
    assert coverage_within(s, list(pat.curves), ws, held, 200.0, 0.07)["coverage_within"] \
        == pytest.approx(1.0, abs=1e-12)
    i = int(np.argmin(xs))
    ws[i] = np.full(len(ws[i]), 260.0)
    got = coverage_within(s, list(pat.curves), ws, held, 200.0, 0.07)
    assert got["coverage_within"] == pytest.approx(0.825, abs=1e-12)
    assert got["coverage"] == pytest.approx(1.0, abs=1e-12)
    ws[i] = np.full(len(ws[i]), np.nan)
    assert coverage_within(s, list(pat.curves), ws, held, 200.0, 0.07)["coverage_within"] \
        == pytest.approx(1.0, abs=1e-12)


def test_segmented_is_a_pattern_method_of_jobs_and_cli(capsys):
    from pydantic import ValidationError

    from fabkit.run.cli import main
    from fabkit.run.jobs import PatternSpec
    assert PatternSpec(method="segmented").method == "segmented"
    with pytest.raises(ValidationError, match="segmented"):  # the error lists it
        PatternSpec(method="segmentation")
    with pytest.raises(SystemExit):
        main(["panels", "--help"])
    assert "segmented" in capsys.readouterr().out


def test_cli_segmented_pattern_covers_the_negatively_curved_shell_with_holes(tmp_path,
                                                                             capsys):
    """Issue #20's done criterion through the CLI: the half tunnel (K mostly < 0, two
    holes, metres) gets a segmented pattern whose panels cover ≥ 95 % of it within
    ±7 % (the criterion itself, not a measured value); the report and
    segmentation.json agree, and the coverage recomputed from segmentation.json on
    the surface matches the report's."""
    from pathlib import Path

    from fabkit.geometry.surface import Surface
    from fabkit.run.cli import main
    mesh = Path(__file__).parent / "data" / "meshes" / "halftunnel.off"
    out = tmp_path / "o"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main(["panels", str(mesh), "--units", "m", "--width", "2m", "--pattern",
                     "segmented", "--thickness", "6mm", "--material", "steel", "--sheet",
                     "12m x 3m", "--allow-inadmissible", "--formats", "dxf", "--out",
                     str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err[-2000:]
    rep = json.loads((out / "report.json").read_text())
    assert rep["summary"]["pattern"] == "segmented"
    seg = rep["segmentation"]
    assert rep["summary"]["patches"] == seg["n_patches"] == len(seg["patches"]) >= 2
    assert rep["summary"]["patch_area_within"] == seg["area_within"]
    assert seg["coverage_within"] >= 0.95
    # (no png: the pictures cost ~9 s of CPU here; the patch picture is drawn in
    # test_patch_preview)
    data = json.loads((out / "segmentation.json").read_text())
    assert data["format"] == "fabkit.segmentation/1" and data["units"] == "mm"
    assert len(data["labels"]) == rep["summary"]["faces"]  # one patch label per face
    assert sorted(f for p in data["patches"] for f in p["faces"]) == list(
        range(rep["summary"]["faces"]))
    m = Surface.load(mesh, units="m")
    s = Surface(np.asarray(m.vertices) * 1000.0, m.faces, units="mm", name=m.name)
    again = Segmentation.load(out / "segmentation.json", s).coverage(s)
    assert again["coverage_within"] == pytest.approx(seg["coverage_within"], abs=1e-12)
