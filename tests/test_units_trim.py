"""Issue #18 building blocks: lengths with units, boundary clipping, pieces that cannot
be panels, designer's source curves, panel coverage, seams over facing portions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkit.errors import InvalidInput
from fabkit.geometry.builtin import plane
from fabkit.geometry.units import parse_length, parse_size, plausible_size
from fabkit.patterns.coverage import boundary_sides, source_curve
from fabkit.run.jobs import parse_job_text
from fabkit.strips.strip import Strip, evaluate
from fabkit.strips.trim import clip_to_boundary, panel_coverage, screen, strip_area


# ----------------------------------------------------------------------------- units
@pytest.mark.parametrize(("text", "mm"), [
    ("1.2m", 1200.0), ("4 mm", 4.0), (4, 4.0), ("2.5 cm", 25.0), ("1in", 25.4),
    ('2"', 50.8), ("0.5 ft", 152.4), (".5m", 500.0), ("1e3", 1000.0), ("3 metres", 3000.0),
])
def test_parse_length_in_mm(text, mm):
    assert parse_length(text) == pytest.approx(mm, rel=1e-12)


@pytest.mark.parametrize(("value", "pattern"), [
    ("wide", "number .*'wide'"), ("4 parsecs", "unknown unit 'parsecs'"), ("-3mm", "> 0"),
    ("0", "> 0"), (True, "length"), ("inf", "number|finite"), (None, "NoneType"),
])
def test_parse_length_rejects(value, pattern):
    with pytest.raises(InvalidInput, match=pattern):
        parse_length(value, "--width")


def test_parse_size_mixes_units():
    assert parse_size("2.44m x 1220") == pytest.approx((2440.0, 1220.0))
    assert parse_size(["4ft", "2ft"]) == pytest.approx((1219.2, 609.6))
    with pytest.raises(InvalidInput, match="WIDTHxHEIGHT"):
        parse_size("2440")


def test_job_workshop_lengths_are_mm_whatever_the_model_unit():
    job = parse_job_text('''
name = "shell"
units = "m"
[input]
builtin = "roof"
[pattern]
width = "1.2m"
source = "longest"
[panels]
thickness = "4 mm"
[sheet]
size = "2.44m x 1.22m"
margin = "1cm"
kerf = 0.15
''')
    assert job.pattern.width == pytest.approx(1200.0)
    assert job.panels.thickness == pytest.approx(4.0)
    assert job.sheet.size == pytest.approx((2440.0, 1220.0))
    assert job.sheet.margin == pytest.approx(10.0)
    assert job.sheet.kerf == pytest.approx(0.15)   # a bare number is mm, not model units
    assert job.pattern.source == "longest"


def test_plausible_size():
    assert plausible_size(30.0, "mm") is not None and "--units" in plausible_size(30.0, "mm")
    assert plausible_size(30_000.0, "m") is None
    assert plausible_size(5e6, "mm") is not None


# ----------------------------------------------------------------------------- clipping
def _square(a: float = 1000.0):
    return plane(width=a, height=a, resolution=21)


def _straight_strip(surface, p0, d, length, width, n=41, sid="S0"):
    d = np.asarray(d, float) / np.linalg.norm(d)
    c = np.asarray(p0, float)[None] + np.linspace(0, length, n)[:, None] * d
    b = np.cross([0.0, 0.0, 1.0], d)
    return Strip(c, c + 0.5 * width * b, c - 0.5 * width * b, np.tile([0.0, 0.0, 1.0], (n, 1)),
                 id=sid, method="binormal", surface=surface, meta={"width": width})


def test_clip_oblique_end_follows_the_boundary():
    s = _square()                       # [-500, 500]²
    lo, hi = s.vertices.min(0), s.vertices.max(0)
    # centre line at 45° from inside to the boundary x = +500; the far rail overhangs
    d = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    strip = _straight_strip(s, [0.0, -300.0, 0.0], d, 500.0 * math.sqrt(2) - 0.5, 200.0)
    # left = +z × d points up-left; the right rail reaches x = 500 + 100/√2 at the end
    assert np.max(strip.right[:, 0]) > hi[0] + 70.0
    out, info = clip_to_boundary(strip, s)
    assert out is not None and info["clipped_rulings"] > 0
    for e in (out.left, out.right):
        assert np.all(e[:, :2] <= hi[:2] + 1e-6 * 1000) and np.all(e[:, :2] >= lo[:2] - 1e-3)
    # the clipped ends lie on the boundary line x = 500 (bisection to 2^-12 of w/2)
    moved = np.linalg.norm(out.right - strip.right, axis=1) > 1e-9
    assert moved.sum() >= 3
    assert np.allclose(out.right[moved, 0], hi[0], atol=100.0 * 2.0 ** -12 + 1e-9)
    assert np.allclose(out.left, strip.left)        # the left rail stayed inside
    ev = evaluate([out], s)
    assert ev.overhang_max <= 1.0
    # a strip wholly inside is returned unchanged
    inner = _straight_strip(s, [-200.0, 0.0, 0.0], [1.0, 0.0, 0.0], 300.0, 100.0)
    same, info = clip_to_boundary(inner, s)
    assert same is inner and info["clipped_rulings"] == 0


def test_screen_merges_or_leaves_out_with_reason():
    s = _square()
    a = _straight_strip(s, [-400.0, 0.0, 0.0], [1, 0, 0], 400.0, 100.0, sid="S0")
    a.meta.update(curve_index=0, piece=0)
    tiny = _straight_strip(s, [0.0, 0.0, 0.0], [1, 0, 0], 5.0, 100.0, n=2, sid="S1")
    tiny.meta.update(curve_index=0, piece=1)
    alone = _straight_strip(s, [0.0, 300.0, 0.0], [1, 0, 0], 5.0, 100.0, n=2, sid="S2")
    alone.meta.update(curve_index=3, piece=0)
    kept, dropped = screen([a, tiny, alone], s, min_length=25.0)
    assert [k.id for k in kept] == ["S0"]
    by = {d["id"]: d for d in dropped}
    assert by["S2"]["action"] == "left out" and "distinct ruling" in by["S2"]["reason"]
    assert by["S2"]["area"] == pytest.approx(5.0 * 100.0, rel=1e-9)   # what it leaves bare
    # S1 has no guiding curve to continue (made by hand), so it is left out too; with one
    # (binormal strips of a pattern) the neighbour's geodesic takes over: see the corpus
    assert by["S1"]["action"] in ("merged", "left out")
    assert strip_area(a) == pytest.approx(400.0 * 100.0, rel=1e-9)


def test_panel_coverage_of_half_a_square():
    s = _square()
    # one panel over x in [-500, 0]: half the area
    strip = _straight_strip(s, [-250.0, -500.0, 0.0], [0, 1, 0], 1000.0, 500.0, n=81)
    pc = panel_coverage(s, [strip], reach=100.0)
    # face centroids on a 20 × 20 grid: the panel edge x = 0 is a grid line
    assert pc["coverage"] == pytest.approx(0.5, abs=0.02)
    assert pc["uncovered_area"] == pytest.approx(0.5 * 1000.0 ** 2, rel=0.05)


def test_panel_coverage_counts_panels_within_the_reach_only():
    # the same half-square panel lifted 30 mm off the plane: the line along the normal
    # meets it at t = 30, so it covers within a reach of 31 mm and not within 29 mm
    s = _square()
    strip = _straight_strip(s, [-250.0, -500.0, 30.0], [0, 1, 0], 1000.0, 500.0, n=81)
    assert panel_coverage(s, [strip], reach=31.0)["coverage"] == pytest.approx(0.5, abs=0.02)
    assert panel_coverage(s, [strip], reach=29.0)["coverage"] == 0.0


def test_lines_meet_finds_every_triangle_the_full_scan_finds():
    # the k-d tree culling (nearest centroids first, then a ball of reach + ρ) against
    # Möller-Trumbore over every triangle: a wavy sheet of thin triangles (long across
    # the strip, as panel triangles are), lines from points at heights up to ±2 reach
    # and in random directions; both answers must be the same set
    from fabkit.strips.trim import _lines_meet, _meets
    rng = np.random.default_rng(3)
    x, y = np.meshgrid(np.linspace(0, 100, 41), np.linspace(0, 100, 6), indexing="ij")
    z = 3.0 * np.sin(x / 9.0) * np.cos(y / 13.0)
    G = np.stack([x, y, z], -1)
    T = np.concatenate([np.stack([G[:-1, :-1], G[1:, :-1], G[:-1, 1:]], -2).reshape(-1, 3, 3),
                        np.stack([G[:-1, 1:], G[1:, :-1], G[1:, 1:]], -2).reshape(-1, 3, 3)])
    reach = 6.0
    n = 1500
    O = np.column_stack([rng.uniform(-10, 110, n), rng.uniform(-10, 110, n),
                         rng.uniform(-2 * reach, 2 * reach, n)])
    D = rng.normal(size=(n, 3)) + np.array([0.0, 0.0, 2.0])
    D /= np.linalg.norm(D, axis=1)[:, None]
    got = _lines_meet(O, D, T, reach)
    i = np.repeat(np.arange(n), len(T))
    f = np.tile(np.arange(len(T)), n)
    full = np.zeros(n, bool)
    full[i[_meets(O[i], D[i], T[f], reach)]] = True
    assert 0.2 < full.mean() < 0.8                  # both kinds of line are asked
    assert np.array_equal(got, full)


def test_seam_counts_only_facing_portions():
    s = _square()
    a = _straight_strip(s, [-400.0, 0.0, 0.0], [1, 0, 0], 400.0, 100.0, sid="A")
    # b continues beyond a's end, offset by a full width: barely faces a
    b = _straight_strip(s, [0.0, 150.0, 0.0], [1, 0, 0], 400.0, 100.0, sid="B")
    c = _straight_strip(s, [-400.0, 110.0, 0.0], [1, 0, 0], 400.0, 100.0, sid="C")
    ev = evaluate([a, b], s)
    assert ev.max_gap == 0.0          # no portion of the two edges faces the other
    ev = evaluate([a, c], s)
    assert ev.max_gap == pytest.approx(10.0, abs=1e-6)   # a real 10 mm gap


# ----------------------------------------------------------------------------- sources
def test_boundary_sides_of_a_square():
    s = _square()
    sides = boundary_sides(s)
    assert len(sides) == 4
    assert [round(x[2], 6) for x in sides] == [1000.0] * 4


def test_source_named_and_errors(tmp_path):
    s = _square()
    loc = source_curve(s, "longest", role="locus")
    assert loc.length == pytest.approx(1000.0, rel=1e-9)
    src = source_curve(s, "longest", width=200.0)
    # the evolution source lies half a width from that boundary side
    side = loc.points
    d = np.min(np.linalg.norm(src.points[:, None, :2] - side[None, :, :2], axis=2), axis=1)
    inner = d[5:-5]
    assert np.median(inner) == pytest.approx(100.0, rel=0.07)
    with pytest.raises(InvalidInput, match=r"1 boundary loop"):
        source_curve(s, "boundary:3")
    f = tmp_path / "curve.csv"
    f.write_text("# x, y, z in model units\n-0.4, 0, 0\n0.4, 0, 0\n")
    c = source_curve(s, str(f), scale=1000.0, role="locus")   # metres → mm surface
    assert c.length == pytest.approx(800.0, rel=1e-6)
    f.write_text("-0.4 0 5\n0.4 0 5\n")
    with pytest.raises(InvalidInput, match="off the surface"):
        source_curve(s, str(f), scale=1000.0)
    with pytest.raises(InvalidInput, match="does not exist"):
        source_curve(s, str(tmp_path / "nope.csv"))


# ----------------------------------------------------------------------------- corpus causes
def test_screen_merges_near_coincident_rulings_so_the_thick_panel_closes():
    """lilium S3 had two rulings 2 µm apart: its thick solid was not closed."""
    from fabkit.fabrication.checks import check_solids
    from fabkit.thickening import thicken_strip
    s = _square()
    a = _straight_strip(s, [-400.0, 0.0, 0.0], [1, 0, 0], 400.0, 100.0, sid="S0")
    twin = a.center[20] + [2e-6, 0.0, 0.0]

    def ins(x, y):
        return np.insert(np.asarray(x), 21, y, axis=0)

    dup = Strip(ins(a.center, twin), ins(a.left, a.left[20] + [2e-6, 0, 0]),
                ins(a.right, a.right[20] + [2e-6, 0, 0]), ins(a.normals, [0.0, 0.0, 1.0]),
                id="S0", method="binormal", surface=s, meta={"width": 100.0})
    (kept,), dropped = screen([dup], s, min_length=25.0)
    assert not dropped and len(kept) == len(a) == 41
    assert kept.meta["merged_rulings"] == 1
    assert len(kept.meta["gaussian"]) in (len(kept), len(kept) - 1)  # recomputed
    check_solids({"S0": thicken_strip(kept, 3.0)})     # raises when not closed


def test_unfold_falls_back_to_the_exact_development_where_least_squares_folds_over():
    """A binormal strip of the mountain_patch corpus mesh (tests/data/strips/README.md):
    rulings down to 0.09 mm apart on a 20 mm strip; the least-distortion grid folds
    thin quads over (its outline crosses itself), the exact development does not."""
    import json
    from pathlib import Path

    from shapely.geometry import Polygon

    from fabkit.fabrication.unfolding import unfold
    d = json.loads((Path(__file__).parent / "data/strips/mountain_S3.json").read_text())
    s = Strip(*(np.array(d[k]) for k in ("center", "left", "right", "normals")), id="S3")
    ls = unfold(s, method="least-squares", check=False)
    assert ls.meta["self_overlap"]
    p = unfold(s, check=False)
    assert p.meta["method"] == "exact" and "least-squares" in p.meta["fallback"]
    assert Polygon(p.outline).is_valid and not p.meta["self_overlap"]
    # the exact development keeps the rulings' lengths (triangle-strip edges)
    L, R = p.meta["rails"]
    assert np.allclose(np.linalg.norm(L - R, axis=1), s.widths, rtol=1e-9)


def test_coverage_counts_a_filler_curve_by_its_own_panel_width():
    """A straight curve at y = 10 across the 1000 mm square (50 mm grid): vertices
    within half a panel width are covered; a filler with meta panel_width = W/2 covers
    half the band."""
    from fabkit.geometry.curves import SurfaceCurve
    from fabkit.patterns.coverage import uncovered_regions
    from fabkit.patterns.metrics import _coverage
    from fabkit.patterns.pattern import as_surface_curve
    s = _square()
    x = np.linspace(-500.0, 500.0, 201)
    c = as_surface_curve(s, np.stack([x, np.full_like(x, 10.0), np.zeros_like(x)], 1))
    c = SurfaceCurve(c.points, c.faces, c.barycentric, c.tangents, c.normals, True,
                     c.breakpoints, {**c.meta, "ends_on_boundary": [True, True]})
    half = SurfaceCurve(c.points, c.faces, c.barycentric, c.tangents, c.normals, True,
                        c.breakpoints, {**c.meta, "panel_width": 200.0})

    def area(regs):
        return sum(float(s.face_areas[r].sum()) for r in regs)

    # W/2 = 200: vertex rows y = -150 … 200 covered, faces touching them span y in
    # [-200, 250]: 550 mm of the 1000 stay bare; W/2 = 100: rows -50 … 100, bare 750 mm
    assert area(uncovered_regions(s, [c], 400.0)) == pytest.approx(550_000.0, rel=1e-9)
    assert area(uncovered_regions(s, [half], 400.0)) == pytest.approx(750_000.0, rel=1e-9)
    # area share: full rows plus half of each row with one covered vertex line = W·L / A
    assert _coverage(s, [c], 400.0)[0] == pytest.approx(0.4, rel=1e-9)
    assert _coverage(s, [half], 400.0)[0] == pytest.approx(0.2, rel=1e-9)
