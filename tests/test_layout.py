"""Tests of sheet layout, kerf compensation and bridges (fabkit.fabrication.layout)."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon

from fabkit.errors import GeometryError, InvalidInput, NotAdmissible
from fabkit.fabrication.flat_parts import FlatPanel, Sheet
from fabkit.fabrication.layout import (
    add_bridges,
    compensate_kerf,
    cut_paths,
    edge_labels,
    layout,
    layout_summary,
    verify_layout,
)


def rect(w: float, h: float, pid: str, hole: tuple[float, float] | None = None,
         angle: float = 0.0) -> FlatPanel:
    o = np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=float)
    holes = []
    if hole is not None:
        cx, cy = w / 2, h / 2
        hw, hh = hole[0] / 2, hole[1] / 2
        holes = [np.array([[cx - hw, cy - hh], [cx - hw, cy + hh], [cx + hw, cy + hh],
                           [cx + hw, cy - hh]])]
    p = FlatPanel(o, id=pid, holes=holes)
    if angle:
        c, s = math.cos(angle), math.sin(angle)
        p = p.transformed(np.array([[c, -s, 50], [s, c, -20], [0, 0, 1]]))
    return p


def ell(a: float, b: float, t: float, pid: str) -> FlatPanel:
    o = np.array([[0, 0], [a, 0], [a, t], [t, t], [t, b], [0, b]], dtype=float)
    return FlatPanel(o, id=pid)


def check_sheets(sheets: list[Sheet], panels: list[FlatPanel], sheet: tuple[float, float],
                 margin: float, spacing: float) -> None:
    """Independent check: parts preserved, inside the margin, apart by the spacing."""
    placed = [p for s in sheets for p in s.parts]
    assert Counter(p.id for p in placed) == Counter(p.id for p in panels)
    by_id = {p.id: p for p in panels}
    for s in sheets:
        assert (s.width, s.height) == sheet
        polys = [Polygon(p.outline, list(p.holes)) for p in s.parts]
        for p, poly in zip(s.parts, polys):
            assert poly.is_valid
            # a rigid motion: area and perimeter kept
            ref = Polygon(by_id[p.id].outline, list(by_id[p.id].holes))
            assert poly.area == pytest.approx(ref.area, rel=1e-9)
            assert poly.length == pytest.approx(ref.length, rel=1e-9)
            lo, hi = p.outline.min(0), p.outline.max(0)
            assert lo.min() >= margin - 1e-6
            assert hi[0] <= s.width - margin + 1e-6 and hi[1] <= s.height - margin + 1e-6
            assert p.meta["sheet"] == s.index
        for i in range(len(polys)):
            for j in range(i + 1, len(polys)):
                # touching parts (spacing 0) may share a boundary up to rounding
                assert polys[i].intersection(polys[j]).area <= 1e-9 * min(polys[i].area,
                                                                          polys[j].area)
                assert polys[i].distance(polys[j]) >= spacing * 0.999 - 1e-6


def test_rect_layout_many_sheets() -> None:
    rng = np.random.default_rng(3)
    dims = rng.uniform([100, 40, 0], [900, 300, 3], size=(60, 3))
    panels = [rect(w, h, f"P{i}", angle=a) for i, (w, h, a) in enumerate(dims)]
    sheet = (2440.0, 1220.0)
    # rectangle packing and filling only: the true-shape re-nest (sparrow, ~2 s a sheet)
    # is tested in test_deliverables
    sheets = layout(panels, sheet=sheet, margin=10, spacing=5, fill_max_sheets=0)
    assert len(sheets) >= 2
    check_sheets(sheets, panels, sheet, 10, 5)
    verify_layout(sheets, spacing=5)
    summary = layout_summary(sheets)
    assert summary["sheets"] == len(sheets)
    assert sum(summary["parts"]) == 60
    area = sum(p.area for p in panels)
    assert summary["total_utilisation"] == pytest.approx(area / (len(sheets) * 2440 * 1220))
    # turned parts are packed along their minimum rectangle: no waste from the turn, the
    # same parts given axis-aligned need as many sheets
    straight = [rect(w, h, f"P{i}") for i, (w, h, _) in enumerate(dims)]
    assert len(layout(straight, sheet=sheet, fill_max_sheets=0)) == len(sheets)
    box_area = sum(float(np.prod(np.ptp(p.outline, axis=0))) for p in panels)
    assert area / box_area < 0.8       # the axis boxes of the turned input would waste a lot
    # the placement matrix maps the input part onto the placed one
    src = {p.id: p for p in panels}
    for q in sheets[0].parts:
        m = q.meta["placement"]
        moved = src[q.id].outline @ m[:2, :2].T + m[:2, 2]
        np.testing.assert_allclose(moved, q.outline, atol=1e-9)


@settings(max_examples=20, deadline=None)
@given(st.lists(st.tuples(st.floats(5, 600), st.floats(5, 400)), min_size=1, max_size=25),
       st.floats(0, 30), st.floats(0, 20), st.booleans())
def test_layout_property(sizes: list[tuple[float, float]], margin: float, spacing: float,
                         rotate: bool) -> None:
    panels = [rect(w, h, f"R{i}") for i, (w, h) in enumerate(sizes)]
    sheet = (1000.0, 700.0)
    sheets = layout(panels, sheet=sheet, margin=margin, spacing=spacing, rotate=rotate)
    check_sheets(sheets, panels, sheet, margin, spacing)
    if not rotate:
        for s in sheets:
            for p in s.parts:
                np.testing.assert_allclose(p.meta["placement"][:2, :2], np.eye(2), atol=1e-12)


def test_shape_nesting_interlocks_l_shapes() -> None:
    panels = [ell(300, 300, 60, f"L{i}") for i in range(8)]
    sheet = (1000.0, 700.0)
    shape = layout(panels, sheet=sheet, nesting="shape", time_limit=1, spacing=4)
    check_sheets(shape, panels, sheet, 10, 4)
    rect_ = layout(panels, sheet=sheet, nesting="rect", spacing=4, fill=False)
    # L-shapes nest into each other: true shapes need fewer sheets than their boxes
    assert len(shape) < len(rect_)
    # and filling the rectangle packing's sheets true shape closes the gap
    filled = layout(panels, sheet=sheet, nesting="rect", spacing=4)
    check_sheets(filled, panels, sheet, 10, 4)
    assert len(filled) <= len(shape)
    auto = layout(panels, sheet=sheet, nesting="auto", time_limit=1, spacing=4)
    assert len(auto) == min(len(shape), len(rect_))


def test_kerf_grows_outline_and_shrinks_holes() -> None:
    p = rect(200, 100, "K1", hole=(50, 30))
    q = compensate_kerf(p, 0.4)
    # mitred offset of a rectangle is a rectangle: (a + k)(b + k) minus (c - k)(d - k)
    assert Polygon(q.outline).area == pytest.approx(200.4 * 100.4, rel=1e-12)
    assert Polygon(q.holes[0]).area == pytest.approx(49.6 * 29.6, rel=1e-12)
    np.testing.assert_allclose(q.outline.min(0), [-0.2, -0.2], atol=1e-12)
    assert q.meta["kerf"] == 0.4
    np.testing.assert_allclose(q.meta["nominal_outline"], p.outline)
    o = q.outline   # counter-clockwise exterior, clockwise hole
    assert np.sum(o[:, 0] * np.roll(o[:, 1], -1) - o[:, 1] * np.roll(o[:, 0], -1)) > 0
    h = q.holes[0]
    assert np.sum(h[:, 0] * np.roll(h[:, 1], -1) - h[:, 1] * np.roll(h[:, 0], -1)) < 0
    # through layout: the part on the sheet is the compensated one
    s = layout([p], kerf=0.4)
    assert s[0].parts[0].area == pytest.approx(200.4 * 100.4 - 49.6 * 29.6, rel=1e-9)
    assert compensate_kerf(p, 0.0) is p


def test_kerf_errors() -> None:
    p = rect(200, 100, "K2", hole=(50, 0.3))
    with pytest.raises(InvalidInput, match=r"kerf must be >= 0 mm, got -0\.1"):
        compensate_kerf(p, -0.1)
    with pytest.raises(InvalidInput, match=r"kerf must be >= 0 mm, got -1"):
        layout([p], kerf=-1)
    with pytest.raises(NotAdmissible, match=r"panel K2: 1 hole\(s\) are narrower than the kerf"):
        compensate_kerf(p, 0.5)
    with pytest.raises(InvalidInput, match="already kerf-compensated"):
        compensate_kerf(compensate_kerf(rect(10, 10, "K3"), 0.2), 0.2)


def test_bridges_break_the_cut_path() -> None:
    p = compensate_kerf(rect(400, 100, "B1"), 0.2)
    q = add_bridges(p, 3.0, spacing=300.0)
    per = Polygon(q.outline).length
    n = math.ceil(per / 300.0)
    assert len(q.meta["bridges"]) == n
    paths = cut_paths(q)
    assert len(paths) == n
    cut = sum(float(np.sum(np.linalg.norm(np.diff(c, axis=0), axis=1))) for c in paths)
    assert cut == pytest.approx(per - n * 3.0, rel=1e-9)
    # no gap spans a corner: every gap lies on one side of the rectangle
    corners = {tuple(np.round(c, 9)) for c in q.outline}
    for c in paths:
        assert tuple(np.round(c[0], 9)) not in corners
    # bridges survive the layout (arc lengths are invariant under rigid motions)
    s = layout([rect(400, 100, "B1")], kerf=0.2, bridges=3.0, bridge_spacing=300.0)
    placed = s[0].parts[0]
    cut2 = sum(float(np.sum(np.linalg.norm(np.diff(c, axis=0), axis=1)))
               for c in cut_paths(placed))
    assert cut2 == pytest.approx(cut, rel=1e-9)
    # without bridges a cut path is the closed loop
    (loop,) = cut_paths(p)
    np.testing.assert_allclose(loop[0], loop[-1])
    with pytest.raises(InvalidInput, match="bridge width must be > 0"):
        add_bridges(p, 0.0)
    with pytest.raises(InvalidInput, match="take more than half of a loop"):
        add_bridges(p, 200.0, spacing=50)


def test_sheet_too_small_names_the_part() -> None:
    panels = [rect(100, 50, "P0"), rect(3000, 100, "P1")]
    with pytest.raises(NotAdmissible, match=r"part P1 is 3000\.0 × 100\.0 mm, larger than the "
                                            r"usable sheet 2420\.0 × 1200\.0") as exc:
        layout(panels)
    assert exc.value.ids == ("P1",)
    # without rotation a part that would fit turned does not
    with pytest.raises(NotAdmissible, match=r"part P2 is 100\.0 × 900\.0"):
        layout([rect(100, 900, "P2")], sheet=(1000, 500), margin=0, rotate=False)
    assert len(layout([rect(100, 900, "P2")], sheet=(1000, 500), margin=0)) == 1


def test_layout_bad_inputs() -> None:
    p = rect(10, 10, "X")
    with pytest.raises(InvalidInput, match="nesting must be"):
        layout([p], nesting="best")
    with pytest.raises(InvalidInput, match="margin 600 leaves no room"):
        layout([p], sheet=(1000, 1000), margin=600)
    with pytest.raises(InvalidInput, match="spacing must be >= 0"):
        layout([p], spacing=-1)
    with pytest.raises(InvalidInput, match="sheet must be a"):
        layout([p], sheet=1000)  # type: ignore[arg-type]
    with pytest.raises(InvalidInput, match="sheet width must be > 0"):
        layout([p], sheet=(0, 100))
    with pytest.raises(InvalidInput, match="layout expects FlatPanel"):
        layout([np.zeros((4, 2))])  # type: ignore[list-item]
    with pytest.raises(InvalidInput, match="part Y is in m, the others in mm"):
        layout([p, FlatPanel(p.outline, id="Y", units="m")])
    assert layout([]) == []


def test_verify_layout_catches_overlap() -> None:
    a, b = rect(100, 100, "A"), rect(100, 100, "B").transformed(
        np.array([[1, 0, 50], [0, 1, 0], [0, 0, 1.0]]))
    a = a.transformed(np.array([[1, 0, 20], [0, 1, 20], [0, 0, 1.0]]))
    b = b.transformed(np.array([[1, 0, 20], [0, 1, 20], [0, 0, 1.0]]))
    with pytest.raises(GeometryError, match="parts A and B on sheet 0 overlap"):
        verify_layout([Sheet(500, 500, [a, b], margin=10)])
    far = b.transformed(np.array([[1, 0, 52], [0, 1, 0], [0, 0, 1.0]]))
    verify_layout([Sheet(500, 500, [a, far], margin=10)], spacing=2.0)
    with pytest.raises(GeometryError, match="closer than 3"):
        verify_layout([Sheet(500, 500, [a, far], margin=10)], spacing=3.0)
    with pytest.raises(GeometryError, match="part A on sheet 0 leaves the sheet"):
        verify_layout([Sheet(500, 500, [a], margin=30)])


def test_edge_labels_follow_the_part_onto_the_sheet() -> None:
    from fabkit.fabrication.unfolding import develop_crease_pattern
    V = np.array([[0, 0], [10, 0], [20, 0], [0, 10], [10, 10], [20, 10]], dtype=float)
    F = [[0, 1, 4, 3], [1, 2, 5, 4]]
    E = [(0, 1), (1, 2), (3, 4), (4, 5), (0, 3), (1, 4), (2, 5)]
    A = ["B", "B", "B", "B", "B", "M", "B"]
    K = ["", "", "", "", "", "CFL", ""]
    islands = develop_crease_pattern(V, F, E, A, K, tab=2.0)
    assert len(islands) == 2
    side = {0: 1, 1: 3}          # the side of each facet on the CFL edge (1, 4)
    sheets = layout(islands, sheet=(100, 50), margin=5, spacing=3)
    texts = []
    for p in (q for s in sheets for q in s.parts):
        (lab,) = edge_labels(p)
        texts.append(lab["text"])
        (f,) = p.meta["faces"]
        poly = p.meta["face_polygons"][0]
        m = p.meta["placement"]
        a, b = (poly[[side[f], (side[f] + 1) % 4]]) @ m[:2, :2].T + m[:2, 2]
        # 0.8 label heights inside the facet from the middle of the cut edge, along it
        assert np.linalg.norm(lab["pos"] - 0.5 * (a + b)) == pytest.approx(0.8 * lab["height"])
        assert Polygon(p.outline).contains(shapely.geometry.Point(lab["pos"]))
        d = b - a
        assert math.cos(lab["angle"]) * d[1] - math.sin(lab["angle"]) * d[0] == \
            pytest.approx(0.0, abs=1e-9)
    assert texts[0] == texts[1]
    assert edge_labels(rect(10, 10, "Q")) == []


def test_more_effort_never_needs_more_sheets() -> None:
    rng = np.random.default_rng(11)
    dims = rng.uniform([50, 30], [700, 400], size=(40, 2))
    panels = [rect(w, h, f"E{i}") for i, (w, h) in enumerate(dims)]
    sheet = (1500.0, 1000.0)
    counts = [len(layout(panels, sheet=sheet, effort=e)) for e in (1, 3, 6)]
    assert counts[0] >= counts[1] >= counts[2]
    check_sheets(layout(panels, sheet=sheet, effort=6), panels, sheet, 10, 5)
    with pytest.raises(InvalidInput, match="effort must be a positive integer"):
        layout(panels, effort=0)


def _arc_strip(length: float, radius: float, width: float, n: int) -> np.ndarray:
    """The flat outline of a curved strip with a vertex per ruling (n per long edge)."""
    t = np.linspace(-0.5, 0.5, n) * length / radius
    c = np.column_stack([radius * np.sin(t), radius * (1 - np.cos(t))])
    nrm = np.column_stack([-np.sin(t), np.cos(t)])
    return np.vstack([c + 0.5 * width * nrm, (c - 0.5 * width * nrm)[::-1]])


def test_obstacle_holds_the_grown_parts_and_stays_close_to_them() -> None:
    """_Obstacle simplifies the placed parts (a strip has a vertex per ruling): it must
    still hold every part grown by the spacing, and lie within 2 × 5 % of the spacing
    (plus the round joins' chord error) of it, so parts are not pushed apart. Its point
    test (a raster of the cells wholly inside, the polygon for the others) answers as
    the polygon does, on points all over it, near its boundary and outside."""
    from fabkit.fabrication.layout import _Obstacle

    spacing = 5.0
    parts = [Polygon(_arc_strip(4000.0, 9000.0, 500.0, 400)),
             shapely.affinity.translate(Polygon(_arc_strip(2500.0, -3000.0, 300.0, 300)),
                                        0.0, 700.0)]
    obs = _Obstacle(parts, spacing)
    ob = obs.geom
    exact = shapely.union_all([p.buffer(spacing, quad_segs=16) for p in parts])
    assert ob.contains(exact.buffer(-1e-6))
    assert ob.difference(exact).buffer(-(0.1 * spacing + 0.05 * spacing)).is_empty
    assert shapely.get_num_coordinates(ob) < 0.5 * sum(shapely.get_num_coordinates(p)
                                                       for p in parts)
    rng = np.random.default_rng(2)
    x0, y0, x1, y1 = ob.bounds
    xy = np.vstack([np.column_stack([rng.uniform(x0 - 50, x1 + 50, 20000),
                                     rng.uniform(y0 - 50, y1 + 50, 20000)]),
                    shapely.get_coordinates(ob.boundary)[::3]
                    + rng.normal(scale=0.01, size=(len(shapely.get_coordinates(ob.boundary)
                                                       [::3]), 2))])
    want = shapely.contains_xy(ob, xy[:, 0], xy[:, 1])
    assert 0.05 < want.mean() < 0.95
    assert np.array_equal(obs.inside(xy[:, 0], xy[:, 1]), want)
    assert obs._raster()[3].sum() > 100          # the raster answers many of them


def test_long_curved_strips_are_laid_out_clean() -> None:
    """Fifteen curved strips with a vertex per ruling on a 12 m sheet (the filling
    search had tried every outline vertex against every corner: minutes for such
    parts): every part placed once, the layout clean at the spacing."""
    rng = np.random.default_rng(3)
    parts = [FlatPanel(_arc_strip(float(rng.uniform(800, 6000)),
                                  float(rng.uniform(3000, 30000) * rng.choice([-1, 1])),
                                  500.0, 200), id=f"S{i}") for i in range(15)]
    sheets = layout(parts, sheet=(12000.0, 3000.0), margin=10.0, spacing=5.0)
    got = Counter(p.id for s in sheets for p in s.parts)
    assert got == Counter(p.id for p in parts)
    verify_layout(sheets, spacing=5.0 * 0.999)
    need = math.ceil(sum(Polygon(p.outline).area for p in parts) / (11980.0 * 2980.0))
    assert len(sheets) <= need + 1
