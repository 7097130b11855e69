"""Sheet layout of flat parts: kerf compensation, holding tabs, nesting on stock sheets.

Pipeline of :func:`layout`, in this order:

1. **Kerf compensation** (:func:`compensate_kerf`): the outline grows and holes
   shrink by ``kerf / 2`` (shapely mitre buffer), so the cut path is the
   centre of the laser/saw kerf and the part comes out at its nominal size.
2. **Bridges** (:func:`add_bridges`): optional small gaps in the cut path that
   keep the part attached to the sheet. They are recorded, not cut out of the
   outline: ``meta['bridges']`` holds ``{"loop": -1 | hole index, "s": (s0, s1)}``
   arc-length intervals along the (compensated) loop, measured from its first
   vertex in its stored order; rigid motions keep them valid.
   :func:`cut_paths` returns the open polylines the writers should cut.
3. **Nesting** on sheets ``[0, W] × [0, H]`` with ``margin`` to the edges and
   ``spacing`` between cut paths, then (``fill``) **filling**: sheets are filled
   before a new one is opened — parts of the emptiest sheets move, true shape,
   into the free space of fuller sheets (shapely; lowest-then-leftmost free
   position of each part over a grid of candidates), and an emptied sheet goes:

   * ``"rect"``: every part is turned to its minimum-area bounding rectangle
     (a cheap true-shape improvement over the axis box; skipped with
     ``rotate=False``) and the rectangles are packed with ``rectpack``
     (MaxRects best-short-side-fit, best-fit over sheets, 90° turns allowed when
     ``rotate``).
   * ``"shape"``: true-shape nesting with ``spyrrow`` (sparrow / jagua-rs, MIT),
     sheet by sheet: the remaining parts are nested into a strip of the sheet's
     height, the parts that end within the sheet's width are kept, the rest
     go to the next sheet. Every result is checked with shapely; a sheet that
     fails the check is re-laid with rectangles.
   * ``"auto"``: ``"rect"``, then ``"shape"`` when the parts fill their
     rectangles poorly (< ``shape_below`` on average, e.g. curved strips) and
     there are at most ``shape_max_parts`` of them; the result with fewer sheets
     (then the shorter used length of the last sheet) wins.

Labels: :func:`place_label` puts a part's label at the pole of inaccessibility of
its outline (:func:`shapely.ops.polylabel`) with a height that fits. A label made
only of characters that still read as characters when turned by 180°
(``0 1 6 8 9`` and ``H I N O S X Z M W l o s x z n u b d p q``) gets a trailing
``'.'`` (:func:`flat_label`) so that ``6`` and ``9``, ``16`` and ``91`` cannot be
confused; the dot marks the lower right of the upright text, as on dice and
billiard balls. :func:`rectangle_measures` tells how well a part "can be cut from
a rectangle" (paper 1 §1).

Parts are :class:`~fabkit.fabrication.flat_parts.FlatPanel`; sheets are
:class:`~fabkit.fabrication.flat_parts.Sheet`
with the parts moved into sheet coordinates (``meta['sheet']``,
``meta['placement']`` (3, 3) holding where each went). The part's own fields
(outline, holes, centre, lines, label position) are moved; geometry kept in
``meta`` (rails, facet polygons, tabs, edge labels, the nominal outline before
kerf) stays in the frame the part was made in: ``meta['placement']`` maps it to
the sheet (:func:`edge_labels` does this for the labels).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon, box
from shapely.geometry.polygon import orient
from shapely.ops import polylabel

from fabkit._util.arrays import check_positive
from fabkit.errors import GeometryError, InvalidInput, NotAdmissible
from fabkit.fabrication.flat_parts import FlatPanel, Sheet

__all__ = [
    "add_bridges",
    "compensate_kerf",
    "cut_paths",
    "edge_labels",
    "flat_label",
    "layout",
    "layout_summary",
    "place_label",
    "rectangle_measures",
    "verify_layout",
]

_SCALE = 100.0          # rectpack works on integers: 1/100 model unit


# --------------------------------------------------------------------------- helpers

def _polygon(p: FlatPanel) -> Polygon:
    return Polygon(p.outline, [h for h in p.holes])


def _rot(angle: float, about: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    c, s = math.cos(angle), math.sin(angle)
    m = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    if about is not None:
        t = np.eye(3)
        t[:2, 2] = about
        ti = np.eye(3)
        ti[:2, 2] = -about
        m = t @ m @ ti
    return m


def _translate(v: NDArray[np.float64]) -> NDArray[np.float64]:
    m = np.eye(3)
    m[:2, 2] = v
    return m


def _ring(coords: Any) -> NDArray[np.float64]:
    a = np.asarray(coords, dtype=np.float64)[:, :2]
    return a[:-1] if len(a) > 1 and np.allclose(a[0], a[-1]) else a


def _loop_arclength(loop: NDArray[np.float64]) -> NDArray[np.float64]:
    seg = np.linalg.norm(np.roll(loop, -1, axis=0) - loop, axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


# --------------------------------------------------------------------------- labels and measures

# characters that read as a (possibly other) character when turned by 180 degrees
_ROT180 = dict(zip("01689HINOSXZMWlosxznubdpq", "01986HINOSXZWMlosxzunqpdb"))


def flat_label(text: str) -> str:
    """The label to engrave for ``text``, with the 6/9 rule applied.

    A label whose every character still reads as a character when turned by
    180° (e.g. ``"69"``, ``"S0"``, ``"81"``) is ambiguous on a part that can lie
    either way up: a trailing ``'.'`` is appended. Other labels are unchanged.

    Examples
    --------
    >>> flat_label("6"), flat_label("P6"), flat_label("S01")
    ('6.', 'P6', 'S01.')
    """
    if text and all(ch in _ROT180 for ch in text) and not text.endswith("."):
        return text + "."
    return text


def _chord_deviation(poly: NDArray[np.float64]) -> float:
    """Largest distance of a polyline from the straight line through its end points."""
    a, b = poly[0], poly[-1]
    d = b - a
    n = float(np.hypot(*d))
    if n == 0:
        return float(np.max(np.linalg.norm(poly - a, axis=1)))
    return float(np.max(np.abs((poly[:, 0] - a[0]) * d[1] - (poly[:, 1] - a[1]) * d[0])) / n)


def rectangle_measures(outline: NDArray[np.float64],
                       rails: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
                       ) -> dict[str, Any]:
    """How well a flat part "can be cut from a rectangle" (paper 1 §1).

    Parameters
    ----------
    outline : (n, 2) float
        Closed outline.
    rails : pair of (k, 2) float, optional
        The two long edges (left and right rail of a strip).

    Returns
    -------
    dict
        ``bbox`` (2, 2) axis-aligned box in the panel frame, ``bbox_fill``
        (area / box area), ``min_rect`` (4, 2) minimum-area rectangle corners,
        ``min_rect_size`` (long, short side), ``rect_fill`` (area / min-rect area),
        ``edge_deviation`` (largest distance of a long edge from the straight
        line through its ends; for a part without rails the largest distance of
        the outline from its minimum rectangle).
    """
    poly = Polygon(outline)
    area = float(poly.area)
    lo, hi = outline.min(0), outline.max(0)
    bbox_area = float(np.prod(hi - lo))
    mr = shapely.minimum_rotated_rectangle(poly)
    corners = np.asarray(mr.exterior.coords)[:4]
    sides = np.linalg.norm(np.roll(corners, -1, 0) - corners, axis=1)[:2]
    if rails is not None:
        dev = max(_chord_deviation(rails[0]), _chord_deviation(rails[1]))
    else:
        dev = float(mr.exterior.hausdorff_distance(poly.exterior))
    return {"bbox": np.stack([lo, hi]), "bbox_fill": area / bbox_area if bbox_area else 0.0,
            "min_rect": corners, "min_rect_size": (float(sides.max()), float(sides.min())),
            "rect_fill": area / float(mr.area) if mr.area else 0.0, "edge_deviation": dev}


def place_label(outline: NDArray[np.float64], text: str, max_height: float = 10.0,
                min_height: float = 1.0, aspect: float = 0.6, precision: float | None = None
                ) -> tuple[NDArray[np.float64], float, bool]:
    """Position and height for a horizontal label well inside an outline.

    The position is the pole of inaccessibility of the outline (the interior
    point farthest from the boundary); the height is the largest one up to
    ``max_height`` whose text box (``aspect * height`` per character wide,
    ``height`` tall, centred on the pole) lies inside the outline.

    ``precision`` is the pole search tolerance (default 2 % of the short side of
    the minimum rectangle; the cost of the search grows with size / precision).

    Returns
    -------
    pos : (2,) float
    height : float
    fits : bool
        False when even ``min_height`` does not fit (the label is then placed at
        ``min_height`` anyway and the writers may leave it out).
    """
    poly = Polygon(outline)
    if not poly.is_valid:       # a self-overlapping outline: label its largest piece
        poly = poly.buffer(0)
        if poly.geom_type != "Polygon":
            poly = max(poly.geoms, key=lambda g: g.area)
    if precision is None:
        precision = 0.02 * rectangle_measures(outline)["min_rect_size"][1]
    tol_ = max(float(precision), 1e-9)
    # the search runs on a copy simplified within a fifth of its precision (far fewer
    # vertices for long strips); the fit below is checked on the real outline
    coarse = poly.simplify(0.2 * tol_, preserve_topology=True)
    pole = polylabel(coarse if coarse.geom_type == "Polygon" and not coarse.is_empty else poly,
                     tolerance=tol_)
    pos = np.array([pole.x, pole.y])
    r = float(poly.exterior.distance(pole))
    n = max(len(text), 1)
    # the text box of height h and width aspect*n*h fits in the inscribed circle when
    # (h/2)^2 + (aspect*n*h/2)^2 <= r^2; start there, grow while the box still fits.
    h = min(max_height, 2.0 * r / float(np.hypot(1.0, aspect * n)))
    prepared = shapely.prepared.prep(poly)

    def fits(hh: float) -> bool:
        w = aspect * n * hh
        return bool(prepared.contains(box(pos[0] - w / 2, pos[1] - hh / 2,
                                          pos[0] + w / 2, pos[1] + hh / 2)))

    while h < max_height and fits(min(max_height, h * 1.1)):
        h = min(max_height, h * 1.1)
    while h > min_height and not fits(h):
        h *= 0.9
    ok = fits(max(h, min_height))
    return pos, float(max(h, min_height)), ok


# --------------------------------------------------------------------------- kerf and bridges

def compensate_kerf(panel: FlatPanel, kerf: float, mitre_limit: float = 5.0) -> FlatPanel:
    """The cut path for a part cut with a tool of width ``kerf``.

    The outline is grown and the holes are shrunk by ``kerf / 2`` in one shapely
    buffer with mitred joins (corners stay sharp). Marks, label and centre line
    are not moved.

    Parameters
    ----------
    panel : FlatPanel
    kerf : float
        Cut width in the panel's units, ≥ 0.
    mitre_limit : float
        Shapely mitre limit (ratio); sharper corners are bevelled outside the part.

    Returns
    -------
    FlatPanel
        With ``meta['kerf']`` set and ``meta['nominal_outline']`` keeping the
        uncompensated outline.

    Raises
    ------
    InvalidInput
        ``kerf < 0``.
    NotAdmissible
        A hole narrower than the kerf (it cannot be cut at its size).
    """
    k = check_positive(kerf, "kerf", panel.units, allow_zero=True)
    if k == 0.0:
        return panel
    if panel.meta.get("kerf"):
        raise InvalidInput(f"panel {panel.id} is already kerf-compensated "
                           f"(kerf {panel.meta['kerf']}); compensate the nominal part once",
                           ids=[panel.id], kind="panels")
    poly = _polygon(panel)
    grown = poly.buffer(k / 2.0, join_style="mitre", mitre_limit=mitre_limit)
    if grown.geom_type != "Polygon" or len(grown.interiors) != len(poly.interiors):
        lost = len(poly.interiors) - (len(grown.interiors) if grown.geom_type == "Polygon" else 0)
        raise NotAdmissible(
            f"panel {panel.id}: {lost} hole(s) are narrower than the kerf {k} {panel.units} and "
            "close up when compensated; enlarge the holes or use a finer tool",
            ids=[panel.id], kind="panels")
    grown = orient(grown, sign=1.0)
    return replace(panel, outline=_ring(grown.exterior.coords),
                   holes=[_ring(r.coords) for r in grown.interiors],
                   meta={**panel.meta, "kerf": k, "nominal_outline": panel.outline})


def add_bridges(panel: FlatPanel, width: float, spacing: float = 300.0, min_count: int = 2,
                holes: bool = False, corner_angle: float = math.radians(15.0)) -> FlatPanel:
    """Record holding tabs (gaps in the cut path) along the outline.

    Bridges are spread evenly by arc length, at least ``min_count`` per loop and
    at most ``spacing`` apart, and slid along the loop so that no gap spans a
    corner (a turn sharper than ``corner_angle``).

    Parameters
    ----------
    panel : FlatPanel
        Usually already kerf-compensated (bridges are gaps of the cut path).
    width : float
        Gap length along the loop, > 0.
    spacing : float
        Largest arc length between bridge centres.
    min_count : int
        Bridges per loop at least.
    holes : bool
        Also bridge the holes (default: hole scrap falls out).
    corner_angle : float
        Turning angle (radians) that counts as a corner.

    Returns
    -------
    FlatPanel
        With ``meta['bridges']`` (list of ``{"loop", "s"}``) and
        ``meta['bridge_width']``.
    """
    w = check_positive(width, "bridge width", panel.units)
    sp = check_positive(spacing, "bridge spacing", panel.units)
    if int(min_count) != min_count or min_count < 1:
        raise InvalidInput(f"min_count must be a positive integer, got {min_count!r}")
    loops: list[tuple[int, NDArray[np.float64]]] = [(-1, panel.outline)]
    if holes:
        loops += list(enumerate(panel.holes))
    out: list[dict[str, Any]] = []
    for idx, loop in loops:
        s = _loop_arclength(loop)
        total = float(s[-1])
        n = max(int(min_count), math.ceil(total / sp))
        if n * w > 0.5 * total:
            raise InvalidInput(f"panel {panel.id}: {n} bridges of {w} {panel.units} take more "
                               f"than half of a loop {total:.1f} {panel.units} long; use narrower "
                               "or fewer bridges", ids=[panel.id], kind="panels")
        d_in = loop - np.roll(loop, 1, axis=0)
        d_out = np.roll(loop, -1, axis=0) - loop
        turn = np.abs(np.arctan2(d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0],
                                 np.einsum("ij,ij->i", d_in, d_out)))
        corners = s[:-1][turn > corner_angle]
        for c in (np.arange(n) + 0.5) * total / n:
            best = _clear_of_corners(float(c), w, corners, total)
            out.append({"loop": idx, "s": ((best - w / 2) % total, (best + w / 2) % total)})
    return replace(panel, meta={**panel.meta, "bridges": out, "bridge_width": w})


def _clear_of_corners(c: float, w: float, corners: NDArray[np.float64], total: float) -> float:
    """Nearest centre to ``c`` whose gap [c - w/2, c + w/2] holds no corner (cyclic)."""
    if corners.size == 0:
        return c
    for step in np.concatenate([[0.0], np.repeat(np.arange(1, 200), 2)
                                * np.tile([1.0, -1.0], 199)]) * (w / 4):
        cc = (c + step) % total
        d = np.abs((corners - cc + total / 2) % total - total / 2)
        if np.all(d > w / 2 + 1e-9 * total):
            return float(cc)
    return c


def cut_paths(panel: FlatPanel) -> list[NDArray[np.float64]]:
    """The cut path of a part as polylines, broken at its bridges.

    Returns
    -------
    list of (m, 2) float
        Closed loops (first point repeated at the end) for loops without
        bridges, open polylines between bridges otherwise.
    """
    bridges = panel.meta.get("bridges", [])
    paths: list[NDArray[np.float64]] = []
    for idx, loop in [(-1, panel.outline), *enumerate(panel.holes)]:
        gaps = sorted(b["s"] for b in bridges if b["loop"] == idx)
        closed = np.vstack([loop, loop[:1]])
        if not gaps:
            paths.append(closed)
            continue
        s = _loop_arclength(loop)
        total = float(s[-1])

        def at(t: float, s: NDArray[np.float64] = s, closed: NDArray[np.float64] = closed
               ) -> NDArray[np.float64]:
            return np.array([np.interp(t, s, closed[:, 0]), np.interp(t, s, closed[:, 1])])

        # pieces run from the end of one gap to the start of the next
        for (_, e0), (s1, _) in zip(gaps, gaps[1:] + gaps[:1]):
            a, b = e0, s1 if s1 > e0 else s1 + total
            ts = s[(s > a) & (s < b)] if b <= total else np.concatenate(
                [s[s > a], s[(s > 0) & (s < b - total)] + total])
            pts = [at(a)] + [at(t % total) for t in ts] + [at(b % total)]
            paths.append(np.array(pts))
    return paths


def edge_labels(panel: FlatPanel, key: str = "edge_labels") -> list[dict[str, Any]]:
    """Edge and joint labels of a part in its current (e.g. sheet) coordinates.

    ``key="marks"`` gives the assembly marks of :mod:`fabkit.fabrication.marks`
    (neighbour ids on strip edges, facet ids on membranes) the same way.

    Crease-mesh islands and split strips keep their edge labels in
    ``meta['edge_labels']`` in the frame they were made in; :func:`layout`
    records the motion since then in ``meta['placement']``. This applies it.

    Returns
    -------
    list of dict
        ``text``, ``pos`` (2,), ``angle`` (radians, text baseline direction),
        ``height`` and ``edge`` (mesh edge id, if any).
    """
    m = np.asarray(panel.meta.get("placement", np.eye(3)), dtype=np.float64)
    turn = math.atan2(m[1, 0], m[0, 0])
    return [{**lab, "pos": np.asarray(lab["pos"], dtype=np.float64) @ m[:2, :2].T + m[:2, 2],
             "angle": float(lab["angle"]) + turn} for lab in panel.meta.get(key, [])]


# --------------------------------------------------------------------------- packing

def _min_rect_angle(outline: NDArray[np.float64]) -> float:
    """Turn that makes the minimum-area rectangle of ``outline`` axis-aligned, long side on x."""
    mr = shapely.minimum_rotated_rectangle(Polygon(outline))
    c = np.asarray(mr.exterior.coords)[:3]
    e1, e2 = c[1] - c[0], c[2] - c[1]
    e = e1 if np.hypot(*e1) >= np.hypot(*e2) else e2
    a = -math.atan2(e[1], e[0])
    # keep the nearest equivalent turn (parts already along x stay put)
    return (a + math.pi / 2) % math.pi - math.pi / 2


def _usable(sheet: tuple[float, float], margin: float) -> tuple[float, float]:
    return sheet[0] - 2 * margin, sheet[1] - 2 * margin


def _tf(a: NDArray[np.float64], m: NDArray[np.float64]) -> NDArray[np.float64]:
    return a @ m[:2, :2].T + m[:2, 2] if len(a) else a


def _moved(p: FlatPanel, m: NDArray[np.float64], sheet_index: int) -> FlatPanel:
    """``p`` moved by the rigid motion ``m`` (3, 3) in one copy, placement recorded."""
    lines: dict[str, list[NDArray[np.float64]]] = {}
    for kind, polys in p.lines.items():     # one transform per kind, not per polyline
        if polys:
            cuts = np.cumsum([len(q) for q in polys])[:-1]
            lines[kind] = np.split(_tf(np.concatenate(polys), m), cuts)
        else:
            lines[kind] = []
    return replace(
        p, outline=_tf(p.outline, m), holes=[_tf(h, m) for h in p.holes],
        center=_tf(p.center, m), lines=lines,
        label_pos=None if p.label_pos is None else _tf(p.label_pos[None], m)[0],
        meta={**p.meta, "angle": float(p.meta.get("angle", 0.0)) + math.atan2(m[1, 0], m[0, 0]),
              "sheet": sheet_index, "placement": m @ p.meta.get("placement", np.eye(3))})


def _prepared(panels: list[FlatPanel], rotate: bool, usable: tuple[float, float],
              sheet: tuple[float, float], margin: float
              ) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Turn of each part to its min-area rectangle (if ``rotate``), checked to fit a sheet.

    Returns (turn (3, 3), turned outline (n, 2)) per part.
    """
    out = []
    uw, uh = usable
    for p in panels:
        m = _rot(_min_rect_angle(p.outline)) if rotate else np.eye(3)
        o = _tf(p.outline, m)
        w, h = np.ptp(o, axis=0)
        fits = (w <= uw and h <= uh) or (rotate and h <= uw and w <= uh)
        if not fits:
            raise NotAdmissible(
                f"part {p.id} is {w:.1f} × {h:.1f} {p.units}, larger than the usable sheet "
                f"{uw:.1f} × {uh:.1f} (sheet {sheet[0]:g} × {sheet[1]:g} minus margin "
                f"{margin:g}); split it (fabkit.fabrication.unfolding.split_strip) or use a larger "
                "sheet", ids=[p.id], kind="panels")
        out.append((m, o))
    return out


Placement = list[list[tuple[int, NDArray[np.float64]]]]   # per sheet: (part index, motion)


def _rect_strategies(effort: int) -> list[tuple[Any, Any]]:
    import rectpack
    all_ = [(rectpack.MaxRectsBssf, rectpack.SORT_LSIDE),
            (rectpack.MaxRectsBaf, rectpack.SORT_AREA), (rectpack.MaxRectsBlsf, rectpack.SORT_PERI),
            (rectpack.GuillotineBssfSas, rectpack.SORT_AREA),
            (rectpack.SkylineMwfl, rectpack.SORT_SSIDE), (rectpack.MaxRectsBl, rectpack.SORT_RATIO)]
    return all_[:max(1, min(effort, len(all_)))]


def _pack_rect(outlines: list[NDArray[np.float64]], usable: tuple[float, float],
               margin: float, spacing: float, rotate: bool, effort: int = 1) -> Placement:
    """Best of ``effort`` rectpack strategies (fewest sheets, then shortest last sheet)."""
    best: Placement | None = None
    for algo, order in _rect_strategies(effort):
        got = _pack_rect_one(outlines, usable, margin, spacing, rotate, algo, order)
        if best is None or _score(got, outlines) < _score(best, outlines):
            best = got
    assert best is not None
    return best


def _pack_rect_one(outlines: list[NDArray[np.float64]], usable: tuple[float, float],
                   margin: float, spacing: float, rotate: bool, algo: Any,
                   order: Any) -> Placement:
    import rectpack

    bw = math.floor((usable[0] + spacing) * _SCALE)
    bh = math.floor((usable[1] + spacing) * _SCALE)
    packer = rectpack.newPacker(mode=rectpack.PackingMode.Offline,
                                bin_algo=rectpack.PackingBin.BFF, pack_algo=algo,
                                sort_algo=order, rotation=rotate)
    sizes = []
    for i, o in enumerate(outlines):
        w, h = np.ptp(o, axis=0)
        rw = min(math.ceil((w + spacing) * _SCALE), bw)
        rh = min(math.ceil((h + spacing) * _SCALE), bh)
        sizes.append((rw, rh))
        packer.add_rect(rw, rh, rid=i)
    packer.add_bin(bw, bh, count=len(outlines))
    packer.pack()
    placed: dict[int, list[tuple[int, NDArray[np.float64]]]] = {}
    for b, x, y, w, h, rid in packer.rect_list():
        turned = (w, h) != sizes[rid] and sizes[rid][0] != sizes[rid][1]
        r = _rot(math.pi / 2) if turned else np.eye(3)
        lo = _tf(outlines[rid], r).min(0)
        m = _translate(np.array([margin + x / _SCALE, margin + y / _SCALE]) - lo) @ r
        placed.setdefault(b, []).append((rid, m))
    if sum(len(v) for v in placed.values()) != len(outlines):
        raise GeometryError("rectangle packing lost parts; this is a bug, please report it")
    return [sorted(placed[b], key=lambda t: t[0]) for b in sorted(placed)]


def _holding_tol(outline: NDArray[np.float64], spacing: float) -> float:
    """The tolerance of :func:`_holding_shape`: 5 % of the spacing, at least 1e-3 of the
    part's short side."""
    return max(0.05 * spacing, 1e-3 * float(np.ptp(np.asarray(outline), axis=0).min()))


def _holding_shape(outline: NDArray[np.float64], spacing: float) -> NDArray[np.float64]:
    """A simple polygon that holds ``outline`` and lies within 3·tol of it, with fewer
    vertices: grown by 2·tol and simplified within tol (:func:`_holding_tol`); the
    outline itself where that fails."""
    o = np.asarray(outline, dtype=np.float64)
    tol = _holding_tol(o, spacing)
    test = Polygon(o).buffer(2 * tol, join_style="mitre").simplify(tol)
    if test.geom_type == "Polygon" and test.is_valid and not test.interiors:
        return np.asarray(test.exterior.coords)[:-1]
    return o


def _pack_shape(outlines: list[NDArray[np.float64]], usable: tuple[float, float],
                margin: float, spacing: float, rotate: bool, time_limit: float, seed: int
                ) -> Placement:
    import spyrrow

    remaining = list(range(len(outlines)))
    sheets: Placement = []
    eps = 1e-3 * max(usable)          # spyrrow works in single precision
    # sparrow nests shapes that hold the outlines with fewer vertices (a strip has one
    # per ruling): its time grows with them, past its time limit (4.3 s a sheet of long
    # strips for 2 s asked)
    shapes = [_holding_shape(o, spacing) for o in outlines]
    while remaining:
        items = [spyrrow.Item(str(i), [(float(x), float(y)) for x, y in shapes[i]],
                              demand=1, allowed_orientations=None if rotate else [0.0])
                 for i in remaining]
        inst = spyrrow.StripPackingInstance("fabkit", float(usable[1] - 2 * eps), items)
        cfg = spyrrow.StripPackingConfig(early_termination=True,
                                         total_computation_time=max(1, int(time_limit)),
                                         min_items_separation=float(spacing + eps),
                                         seed=seed, num_workers=1)
        sol = inst.solve(cfg)
        keep: list[tuple[int, NDArray[np.float64]]] = []
        for it in sol.placed_items:
            i = int(it.id)
            m = _translate(np.array(it.translation, dtype=np.float64) + margin + eps) \
                @ _rot(math.radians(it.rotation))
            if _tf(outlines[i], m)[:, 0].max() <= margin + usable[0] - eps:
                keep.append((i, m))
        if not keep:       # nothing ended within the sheet: put the largest part alone
            i = max(remaining, key=lambda j: Polygon(outlines[j]).area)
            keep = [(i, _pack_rect([outlines[i]], usable, margin, spacing, rotate)[0][0][1])]
        keep.sort(key=lambda t: t[0])
        # raises GeometryError if the nester's result is not clean; layout() then keeps
        # the rectangle packing
        verify_layout([Sheet(usable[0] + 2 * margin, usable[1] + 2 * margin,
                             [FlatPanel(_tf(outlines[i], m), id=str(i)) for i, m in keep],
                             margin=margin)], spacing=spacing * 0.999)
        done = {i for i, _ in keep}
        sheets.append(keep)
        remaining = [i for i in remaining if i not in done]
    return sheets


def layout(panels: list[FlatPanel], sheet: tuple[float, float] = (2440.0, 1220.0),
           margin: float = 10.0, spacing: float = 5.0, kerf: float = 0.0, rotate: bool = True,
           nesting: str = "rect", bridges: float | None = None, bridge_spacing: float = 300.0,
           time_limit: float = 5.0, seed: int = 0, shape_below: float = 0.8,
           shape_max_parts: int = 200, effort: int | None = None, fill: bool = True,
           fill_max_parts: int = 150, fill_max_sheets: int = 8) -> list[Sheet]:
    """Place flat parts on stock sheets.

    Parameters
    ----------
    panels : list of FlatPanel
        The parts (same units); ids should be unique.
    sheet : (width, height)
        Stock sheet size in the parts' units.
    margin : float
        Clear border along the sheet edges (≥ 0).
    spacing : float
        Smallest distance between the cut paths of two parts (≥ 0).
    kerf : float
        Cut width; outlines are compensated by ``kerf / 2`` before nesting (≥ 0).
    rotate : bool
        Allow turning parts (to their minimum rectangle, by 90° in rectangle
        packing, freely in shape nesting). False keeps the grain direction.
    nesting : {"rect", "shape", "auto"}
        See the module docstring.
    bridges : float, optional
        Width of holding tabs in the cut path (None: no bridges).
    bridge_spacing : float
        Largest distance between bridges along an outline.
    time_limit : float
        Seconds per sheet for shape nesting.
    seed : int
        Seed of shape nesting (repeatable results).
    shape_below, shape_max_parts
        When ``"auto"`` tries shape nesting.
    effort : int, optional
        Number of rectangle packing strategies tried (MaxRects with several fit
        rules and orders, Guillotine, Skyline; 1 to 6); the best is kept. Default
        4 up to 300 parts, else 1.
    fill : bool
        Fill sheets before opening a new one (:func:`_fill_sheets`): parts of the
        emptiest sheets move, true shape, into the free space of fuller sheets; a
        sheet left empty is dropped. When that still leaves more sheets than the
        parts need by area, the parts are nested again from scratch, true shape
        (``spyrrow``, at most 2 s a sheet, then filled the same way; without
        spyrrow a first fit, largest part first), up to ``fill_max_parts`` parts
        and ``fill_max_sheets`` sheets; the layout with fewer sheets is kept. (A
        time-limited nester can give another layout on a much slower machine.)

    Returns
    -------
    list of Sheet
        Sheets in use, parts in sheet coordinates; every part keeps its id.

    Raises
    ------
    InvalidInput
        Bad parameters (negative kerf, margin, spacing; unknown nesting).
    NotAdmissible
        A part does not fit the usable sheet (the message names it and its size).
    """
    if nesting not in ("rect", "shape", "auto"):
        raise InvalidInput(f"nesting must be 'rect', 'shape' or 'auto', got {nesting!r}")
    try:
        sw, sh = (float(v) for v in sheet)
    except (TypeError, ValueError):
        raise InvalidInput(f"sheet must be a (width, height) pair, got {sheet!r}") from None
    for p in panels:
        if not isinstance(p, FlatPanel):
            raise InvalidInput(f"layout expects FlatPanel parts, got {type(p).__name__}")
    units = panels[0].units if panels else "mm"
    sw, sh = check_positive(sw, "sheet width", units), check_positive(sh, "sheet height", units)
    margin = check_positive(margin, "margin", units, allow_zero=True)
    spacing = check_positive(spacing, "spacing", units, allow_zero=True)
    kerf = check_positive(kerf, "kerf", units, allow_zero=True)
    usable = _usable((sw, sh), margin)
    if usable[0] <= 0 or usable[1] <= 0:
        raise InvalidInput(f"margin {margin:g} leaves no room on a {sw:g} × {sh:g} sheet; "
                           "use a smaller margin")
    if not panels:
        return []
    for p in panels:
        if p.units != units:
            raise InvalidInput(f"part {p.id} is in {p.units}, the others in {units}; "
                               "convert them to one unit", ids=[p.id], kind="panels")
    parts = [compensate_kerf(p, kerf) for p in panels]
    if bridges is not None:
        parts = [add_bridges(p, bridges, bridge_spacing) for p in parts]
    turns = _prepared(parts, rotate, usable, (sw, sh), margin)
    outlines = [o for _, o in turns]

    if effort is None:
        effort = 4 if len(parts) <= 300 else 1
    if int(effort) != effort or effort < 1:
        raise InvalidInput(f"effort must be a positive integer, got {effort!r}")
    groups = _nest(outlines, usable, margin, spacing, rotate, int(effort), nesting,
                   shape_max_parts, shape_below, time_limit, seed)
    if fill and len(groups) > 1:
        groups = _fewer_sheets(groups, outlines, (sw, sh), usable, margin, spacing, rotate,
                               time_limit, seed, fill_max_parts, fill_max_sheets)
    # fullest sheets first, so that the left-over space is on the last sheet
    groups = sorted(groups, key=lambda g: -sum(Polygon(outlines[i]).area for i, _ in g))
    return [Sheet(sw, sh, [_moved(parts[i], m @ turns[i][0], b) for i, m in g], index=b,
                  units=units, margin=margin) for b, g in enumerate(groups)]

def _nest(outlines: list[Any], usable: tuple[float, float], margin: float, spacing: float,
          rotate: bool, effort: int, nesting: str, shape_max_parts: int, shape_below: float,
          time_limit: float, seed: int) -> Placement:
    """Rectangle packing, replaced by sparrow's true-shape nesting where asked (or, in
    ``auto``, where rectangles fill the sheets poorly) and it scores better."""
    groups = _pack_rect(outlines, usable, margin, spacing, rotate, effort)
    if nesting == "shape" or (nesting == "auto" and len(outlines) <= shape_max_parts and
                              _rect_fill(outlines) < shape_below):
        try:
            alt = _pack_shape(outlines, usable, margin, spacing, rotate, time_limit, seed)
        except ImportError:
            if nesting == "shape":
                raise InvalidInput("nesting='shape' needs the spyrrow package "
                                   "(pip install spyrrow); use nesting='rect'") from None
            alt = groups
        except (GeometryError, RuntimeError, ValueError):
            alt = groups      # the nester failed or returned an unclean layout
        if (nesting == "shape" and alt is not groups) or \
                _score(alt, outlines) < _score(groups, outlines):
            groups = alt
    return groups


def _fewer_sheets(groups: Placement, outlines: list[Any], sheet: tuple[float, float],
                  usable: tuple[float, float], margin: float, spacing: float, rotate: bool,
                  time_limit: float, seed: int, fill_max_parts: int, fill_max_sheets: int
                  ) -> Placement:
    """Fill the sheets before opening new ones; where more sheets are used than the
    area needs, nest again from scratch (true shape, bounded) and keep it if better."""
    groups = _fill_sheets(groups, outlines, usable, margin, spacing, rotate)
    need = math.ceil(sum(Polygon(o).area for o in outlines) / (usable[0] * usable[1]))
    # bounded before it starts: sparrow takes up to 2 s a sheet
    if not (len(groups) > need and len(outlines) <= fill_max_parts
            and len(groups) <= fill_max_sheets):
        return groups
    redo: Placement | None
    try:       # sparrow's true-shape nesting, sheet after sheet (checked inside)
        redo = _pack_shape(outlines, usable, margin, spacing, rotate, min(time_limit, 2.0), seed)
        redo = _fill_sheets(redo, outlines, usable, margin, spacing, rotate)
    except ImportError:
        redo = _first_fit(outlines, usable, margin, spacing, rotate)
    except (GeometryError, RuntimeError, ValueError):
        redo = None
    if redo is None or not _score(redo, outlines) < _score(groups, outlines):
        return groups
    sw, sh = sheet
    try:
        verify_layout([Sheet(sw, sh, [FlatPanel(_tf(outlines[i], m), id=str(i)) for i, m in g],
                             margin=margin) for g in redo], spacing=spacing * 0.999)
    except GeometryError:
        return groups
    return redo



def _turns(rotate: bool) -> list[float]:
    return [0.0, math.pi / 2, math.pi, 1.5 * math.pi] if rotate else [0.0, math.pi]


def _axis(lo: float, hi: float, step: float, extra: list[float]) -> NDArray[np.float64]:
    if hi < lo - 1e-9:
        return np.zeros(0)
    grid = np.arange(lo, hi + 1e-9, step) if hi > lo else np.array([lo])
    more = np.asarray([e for e in extra if lo - 1e-9 <= e <= hi + 1e-9], dtype=np.float64)
    return np.unique(np.round(np.concatenate([grid, [hi], more]), 9))


def _find_place(outline: NDArray[np.float64], placed: list[Polygon],
                usable: tuple[float, float], margin: float, spacing: float, rotate: bool,
                obstacle: _Obstacle | None = None) -> NDArray[np.float64] | None:
    """A rigid motion (3, 3) putting ``outline`` on a sheet beside the ``placed``
    polygons, ``spacing`` clear of them and inside the margin: the lowest, then
    leftmost, free position over a grid of candidates (a fifth of the part's short
    side, plus the edges of the placed parts), checked true shape with shapely.
    ``obstacle`` is the union of the placed polygons grown by the spacing (made here
    if not given)."""
    clear = _clearance(spacing)
    if obstacle is None:
        obstacle = _Obstacle(placed, spacing)
    # contact candidates: a vertex of the part's test shape (below) on a corner of the
    # placed parts grown by the spacing (mitred, so a contact there is at least the
    # spacing away); they find the tight spots a grid misses (parallelograms stacked
    # along their slanted sides). Both simplified within the test shape's tolerance,
    # the corners grown by two more: a strip's outline has a vertex per ruling along
    # its long edges, and every vertex against every corner made millions of candidates
    # per search (60 strips of 400 vertices on 12 m sheets: over 10 minutes)
    tol0 = _holding_tol(outline, spacing)
    corners = np.concatenate([shapely.get_coordinates(
        p.buffer(clear + 2 * tol0, join_style="mitre").simplify(tol0)) for p in placed]) \
        if placed else np.zeros((0, 2))
    # a corner inside the obstacle (in another part's spacing, as on a full sheet most
    # are) would put a vertex of the test shape there: no free place touches it
    if len(corners):
        corners = corners[~obstacle.inside(corners[:, 0], corners[:, 1])]
    edges_x = [margin] + [p.bounds[2] + clear for p in placed]
    edges_y = [margin] + [p.bounds[3] + clear for p in placed]
    best: tuple[float, float, NDArray[np.float64]] | None = None
    for ang in _turns(rotate):
        r = _rot(ang)
        o = _tf(outline, r)
        lo = o.min(0)
        o = o - lo
        w, h = np.ptp(o, axis=0)
        step = max(0.2 * float(min(w, h)), spacing, max(usable) / 60.0)
        xs = _axis(margin, margin + usable[0] - w, step, edges_x)
        ys = _axis(margin, margin + usable[1] - h, step, edges_y)
        if not xs.size or not ys.size:
            continue
        # the test shape holds the outline (fewer vertices, and a free test shape
        # means a free part)
        oc = _holding_shape(o, spacing)
        gx, gy = np.meshgrid(xs, ys)
        off = np.column_stack([gx.ravel(), gy.ravel()])
        if len(corners):
            touch = (corners[:, None, :] - oc[None, :, :]).reshape(-1, 2)
            ok = ((touch[:, 0] >= margin - 1e-9) & (touch[:, 0] <= margin + usable[0] - w + 1e-9)
                  & (touch[:, 1] >= margin - 1e-9) & (touch[:, 1] <= margin + usable[1] - h
                                                      + 1e-9))
            off = np.vstack([off, touch[ok]])
        order = np.lexsort((off[:, 0], off[:, 1]))       # bottom first, then left
        off = off[order]
        # cheap necessary test first: a few points of the part (its pole, then a few
        # outline points) must each lie outside the obstacle; point by point and chunk
        # by chunk, bottom first, so a search stops at the first free place and most
        # candidates of a full sheet are dropped by the pole alone (a 1,200-part
        # layout spent most of its time probing all five points of every candidate)
        probe = np.vstack([np.asarray(polylabel(Polygon(o), tolerance=0.05 * min(w, h))
                                      .coords)[:1],
                           o[np.linspace(0, len(o) - 1, min(len(o), 4)).astype(int)]]) \
            if placed else np.zeros((0, 2))
        for chunk in range(0, len(off), 2048):
            part = off[chunk:chunk + 2048]
            if best is not None and part[0, 1] > best[0]:
                break
            if placed:
                for px, py in probe.tolist():
                    part = part[~obstacle.inside(part[:, 0] + px, part[:, 1] + py)]
                    if not len(part):
                        break
                if not len(part):
                    continue
            polys = shapely.polygons(oc[None, :, :] + part[:, None, :])
            free = ~shapely.intersects(obstacle.geom, polys) if placed \
                else np.ones(len(part), bool)
            if free.any():
                x, y = part[int(np.argmax(free))]
                if best is None or (y, x) < (best[0], best[1]):
                    best = (float(y), float(x), _translate(np.array([x, y]) - lo) @ r)
                break
    return None if best is None else best[2]


def _clearance(spacing: float) -> float:
    return spacing * (1.0 + 1e-9) + 1e-9


class _Obstacle:
    """Where no part may reach: the placed parts grown by the spacing (``geom``,
    prepared), with a raster of the cells that lie wholly inside it for the point
    tests of :func:`_find_place` (:meth:`inside`).

    Each part is simplified within t = 5 % of the spacing and grown by t more, so the
    obstacle holds the exact one and lies within 2t of it: a strip's vertex per ruling
    made every point test against it slow."""

    def __init__(self, placed: list[Polygon], spacing: float) -> None:
        t = 0.05 * spacing
        self.geom = shapely.union_all([
            p.simplify(t).buffer(_clearance(spacing) + t, join_style="round", quad_segs=4)
            for p in placed]) if placed else Polygon()
        shapely.prepare(self.geom)
        self._cells: tuple[float, float, float, NDArray[np.bool_]] | None = None

    def _raster(self) -> tuple[float, float, float, NDArray[np.bool_]]:
        if self._cells is None:
            x0, y0, x1, y1 = self.geom.bounds if not self.geom.is_empty else (0, 0, 0, 0)
            g = max((x1 - x0) / 256.0, (y1 - y0) / 256.0, 1e-9)
            nx, ny = int(np.ceil((x1 - x0) / g)) + 1, int(np.ceil((y1 - y0) / g)) + 1
            gx, gy = np.meshgrid(x0 + g * np.arange(nx), y0 + g * np.arange(ny))
            boxes = shapely.box(gx, gy, gx + g, gy + g)
            full = shapely.contains_properly(self.geom, boxes) if not self.geom.is_empty \
                else np.zeros((ny, nx), bool)
            self._cells = (float(x0), float(y0), float(g), np.asarray(full, bool))
        return self._cells

    def inside(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.bool_]:
        """``shapely.contains_xy(geom, x, y)``: points in a cell wholly inside are
        inside; the others are asked of the polygon."""
        x0, y0, g, full = self._raster()
        i = np.floor((x - x0) / g).astype(np.int64)
        j = np.floor((y - y0) / g).astype(np.int64)
        ok = (i >= 0) & (j >= 0) & (i < full.shape[1]) & (j < full.shape[0])
        out = np.zeros(len(x), bool)
        out[ok] = full[j[ok], i[ok]]
        rest = np.flatnonzero(~out)
        if rest.size:
            out[rest] = shapely.contains_xy(self.geom, x[rest], y[rest])
        return out


def _fill_sheets(groups: Placement, outlines: list[NDArray[np.float64]],
                 usable: tuple[float, float], margin: float, spacing: float,
                 rotate: bool, passes: int = 3) -> Placement:
    """Move parts from emptier sheets into the free space of fuller ones (true shape).

    Sheets are visited from the emptiest (those the other sheets can take by area);
    each of its parts (largest first) goes to the fullest sheet that has room for it
    (:func:`_find_place`), at most two searches per part in all. A sheet left
    without parts is dropped. The result is checked with :func:`verify_layout`; if
    that fails, the packing given is returned unchanged.
    """
    area = [Polygon(o).area for o in outlines]
    sheets = [list(g) for g in groups]
    polys = [[Polygon(_tf(outlines[i], m)) for i, m in g] for g in sheets]
    obstacles: dict[int, _Obstacle] = {}
    room = usable[0] * usable[1]
    # a fixed amount of work (searches), not of time: same input, same layout
    budget = 2 * len(outlines)
    for _ in range(passes):
        moved = False
        order = sorted(range(len(sheets)), key=lambda b: -sum(area[i] for i, _ in sheets[b]))
        for src in reversed(order):
            free = sum(room - sum(area[j] for j, _ in sheets[b])
                       for b in range(len(sheets)) if b != src)
            if sum(area[j] for j, _ in sheets[src]) > free:
                continue        # the other sheets cannot take this one's parts by area
            for i, _ in sorted(sheets[src], key=lambda t: -area[t[0]]):
                for dst in order:
                    if dst == src or sum(area[j] for j, _ in sheets[dst]) < \
                            sum(area[j] for j, _ in sheets[src]):
                        continue
                    if area[i] > room - sum(area[j] for j, _ in sheets[dst]):
                        continue        # no room by area: skip the search
                    if budget <= 0:
                        break
                    budget -= 1
                    if dst not in obstacles:
                        obstacles[dst] = _Obstacle(polys[dst], spacing)
                    mm = _find_place(outlines[i], polys[dst], usable, margin, spacing, rotate,
                                     obstacles[dst])
                    if mm is None:
                        continue
                    k = next(n for n, (j, _) in enumerate(sheets[src]) if j == i)
                    sheets[src].pop(k)
                    polys[src].pop(k)
                    sheets[dst].append((i, mm))
                    polys[dst].append(Polygon(_tf(outlines[i], mm)))
                    obstacles.pop(src, None)
                    obstacles.pop(dst, None)
                    moved = True
                    break
        if not moved:
            break
    out = [sorted(g, key=lambda t: t[0]) for g in sheets if g]
    sheet_w, sheet_h = usable[0] + 2 * margin, usable[1] + 2 * margin
    try:
        verify_layout([Sheet(sheet_w, sheet_h, [FlatPanel(_tf(outlines[i], m), id=str(i))
                                                for i, m in g], margin=margin)
                       for g in out], spacing=spacing * 0.999)
    except GeometryError:
        return groups
    return out


def _first_fit(outlines: list[NDArray[np.float64]], usable: tuple[float, float],
               margin: float, spacing: float, rotate: bool) -> Placement | None:
    """True-shape first fit, largest part first: each part goes to the first sheet with
    room for it (:func:`_find_place`), a new sheet opens only when none has. None if a
    part finds no place even on an empty sheet."""
    area = [Polygon(o).area for o in outlines]
    room = usable[0] * usable[1]
    sheets: Placement = []
    polys: list[list[Polygon]] = []
    obst: list[Any] = []
    used: list[float] = []
    clear = _clearance(spacing)
    for i in sorted(range(len(outlines)), key=lambda j: -area[j]):
        for b in range(len(sheets) + 1):
            if b == len(sheets):
                sheets.append([])
                polys.append([])
                obst.append(Polygon())
                used.append(0.0)
            elif area[i] > room - used[b]:
                continue
            m = _find_place(outlines[i], polys[b], usable, margin, spacing, rotate, obst[b])
            if m is None:
                if not sheets[b]:
                    return None
                continue
            poly = Polygon(_tf(outlines[i], m))
            sheets[b].append((i, m))
            polys[b].append(poly)
            used[b] += area[i]
            obst[b] = shapely.union(obst[b], poly.buffer(clear, join_style="round",
                                                        quad_segs=4))
            shapely.prepare(obst[b])
            break
    return [sorted(g, key=lambda t: t[0]) for g in sheets]


def _rect_fill(outlines: list[NDArray[np.float64]]) -> float:
    area = sum(Polygon(o).area for o in outlines)
    boxes = sum(float(np.prod(np.ptp(o, axis=0))) for o in outlines)
    return area / boxes if boxes else 1.0


def _score(groups: Placement, outlines: list[NDArray[np.float64]]) -> tuple[int, float]:
    """(sheets, used length of the emptiest sheet): smaller is better."""
    if not groups:
        return 0, 0.0
    last = min(groups, key=lambda g: sum(Polygon(outlines[i]).area for i, _ in g))
    return len(groups), max((float(_tf(outlines[i], m)[:, 0].max()) for i, m in last),
                            default=0.0)


# --------------------------------------------------------------------------- checks and summary

def verify_layout(sheets: list[Sheet], spacing: float = 0.0, tol: float = 1e-6) -> None:
    """Check that parts lie inside their sheet's margin and keep ``spacing`` apart.

    Raises
    ------
    GeometryError
        Naming the parts that overlap, come too close or leave the sheet.
    """
    for s in sheets:
        polys = [_polygon(p) for p in s.parts]
        for p in s.parts:
            lo, hi = p.outline.min(0), p.outline.max(0)
            if (lo < s.margin - tol).any() or hi[0] > s.width - s.margin + tol \
                    or hi[1] > s.height - s.margin + tol:
                raise GeometryError(f"part {p.id} on sheet {s.index} leaves the sheet area "
                                    f"inside the margin {s.margin:g}", ids=[p.id], kind="panels")
        tree = shapely.STRtree(polys)
        a, b = tree.query(polys, predicate="dwithin", distance=max(spacing - tol, 0.0)) \
            if spacing > tol else tree.query(polys, predicate="intersects")
        for i, j in zip(a, b):
            if i >= j:
                continue
            if spacing <= tol and polys[i].intersection(polys[j]).area <= tol:
                continue
            raise GeometryError(f"parts {s.parts[i].id} and {s.parts[j].id} on sheet {s.index} "
                                f"overlap or are closer than {spacing:g}",
                                ids=[s.parts[i].id, s.parts[j].id], kind="panels")


def layout_summary(sheets: list[Sheet]) -> dict[str, Any]:
    """Sheets used, parts per sheet, utilisation per sheet and overall."""
    area = sum(s.width * s.height for s in sheets)
    parts = sum(p.area for s in sheets for p in s.parts)
    return {"sheets": len(sheets), "parts": [len(s.parts) for s in sheets],
            "utilisation": [s.utilisation for s in sheets],
            "total_utilisation": parts / area if area else 0.0}
