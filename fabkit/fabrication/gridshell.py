"""Gridshell planks for the workshop: developed outlines with bolt holes and tags, and the
stresses of paper 1, §4 per plank.

Each plank of a :class:`~fabkit.patterns.network.GeodesicNetwork` is the binormal
panel of its central geodesic (paper 1, §3.2: rulings along B = T × N, the plank
lying flat on the surface), developed by :func:`fabkit.fabrication.unfolding.unfold`.
A geodesic has no geodesic curvature, so its development is a straight line: the
deviation of the developed centre line from its chord is measured and reported per
plank (``straightness``, length per length). Bolt holes sit on the developed centre
line at the crossing stations (the arc length along the geodesic, carried to the
development in proportion to the developed length), one per crossing, the same
crossing on both planks; each carries the id of its partner as a tag beside it.

Stresses (:func:`fabkit.strips.mechanics.check_panel`): bending about the weak axis
``σ = E κ_n h / 2`` with the normal curvature κ_n of the surface along the plank
(a geodesic's curvature is its normal curvature), torsion ``τ = h G τ_g`` with the
geodesic torsion τ_g, and the edge strain ``½ (d / 2ρ)²`` of the twisted plank of
width d (ρ = 1/√|K| of the binormal panel, K = −τ_g²).

All lengths are in the surface's unit (the pipeline works in mm).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Polygon

from fabkit._util.arrays import check_positive
from fabkit.errors import InvalidInput
from fabkit.fabrication.flat_parts import FlatPanel
from fabkit.fabrication.unfolding import unfold
from fabkit.geometry.curves import SurfaceCurve
from fabkit.strips.binormal import binormal
from fabkit.strips.mechanics import PanelCheck, check_panel, get_material
from fabkit.strips.strip import Strip

__all__ = ["PlankPart", "crossings_csv", "hole_circles", "plank_parts", "split_plank",
           "tag_texts"]

#: Segments of the polygon that stands for a round hole (layout, SVG, area); the DXF
#: writes the hole as a true CIRCLE.
HOLE_SEGMENTS = 32
CSV_COLUMNS = ("plank", "station", "partner", "partner_station", "x", "y", "z")


@dataclass(frozen=True, eq=False)
class PlankPart:
    """One plank ready to cut.

    Attributes
    ----------
    id : str
    strip : Strip
        The binormal plank surface on the design surface.
    check : PanelCheck
        Paper 1 §4 stresses (bending, shear, edge strain, combined) for the material.
    flat : FlatPanel
        Developed outline with the bolt holes (``holes``; ``meta["circles"]`` holds
        ``(x, y, r)`` per hole, ``meta["tags"]`` the texts) in the panel's own frame.
    holes : list of (float, str, float)
        (station, partner id, partner station) per crossing that got a hole; two
        partners crossing within a hole's width share one (``flat.meta["shared_holes"]``).
    skipped : list of dict
        Crossings too close to a plank end to drill (with the reason).
    straightness : float
        Largest distance of the developed centre line from the chord through its ends,
        divided by its length: the cut outline, developed from the polyhedral surface
        (edge normals), where a straightest geodesic has no geodesic curvature.
    smooth_bow : float
        The same for the plank surface on the smooth surface (interpolated normals):
        how far the mesh's straightest geodesic is from a geodesic of the smooth
        surface, a discretisation error that shrinks with the edge length.
    """

    id: str
    strip: Strip
    check: PanelCheck
    flat: FlatPanel
    holes: list[tuple[float, str, float]] = field(default_factory=list)
    skipped: list[dict[str, Any]] = field(default_factory=list)
    straightness: float = 0.0
    smooth_bow: float = 0.0


def _at(poly: NDArray[np.float64], s: NDArray[np.float64]
        ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Points and unit directions of a 2D polyline at arc-length stations ``s``."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    p = np.stack([np.interp(s, arc, poly[:, k]) for k in range(2)], -1)
    i = np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(poly) - 2)
    d = poly[i + 1] - poly[i]
    n = np.linalg.norm(d, axis=1, keepdims=True)
    return p, d / np.where(n > 0, n, 1.0)


def _edge_frame(surface: Any, curve: SurfaceCurve) -> SurfaceCurve:
    """The traced geodesic with the Darboux frame of the polyhedral surface: at an edge
    crossing the normal is the edge's (the mean of the normals of the faces before and
    after) and the tangent the bisector of the two segment directions; at a vertex
    pass the normal is the polyline's principal normal (the direction of its kink).

    Unfolding across an edge rotates the segment direction about the edge, so the kink
    ``T_out − T_in`` lies along the edge normal: in this frame the polyline has no
    geodesic curvature at all, and its binormal plank develops into a straight line
    (up to the vertex passes, where the θ/2 rule turns within the vertex)."""
    p = np.asarray(curve.points)
    tol = 1e-9 * float(surface.diagonal)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1) > tol])
    idx = np.nonzero(keep)[0]
    seg_face = np.asarray(curve.faces)[np.maximum(idx[1:] - 1, 0)]  # face of each segment
    q = p[idx]
    d = np.diff(q, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    fn = np.asarray(surface.face_normals)[seg_face]
    n = np.concatenate([fn[:1], fn[:-1] + fn[1:], fn[-1:]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = np.concatenate([d[:1], d[:-1] + d[1:], d[-1:]])
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    # the polyline's own principal normal (the kink direction, ⟂ the bisector t): the
    # edge normal at an edge crossing, and what the θ/2 rule gives at a vertex pass;
    # kept where it is within 0.2 rad of the face normals (else the mean of those)
    k = np.zeros_like(n)
    k[1:-1] = d[1:] - d[:-1]
    k -= np.einsum("ij,ij->i", k, t)[:, None] * t
    kn = np.linalg.norm(k, axis=1)
    sign = np.sign(np.einsum("ij,ij->i", k, n))
    with np.errstate(invalid="ignore", divide="ignore"):
        kk = k * (sign / kn)[:, None]
    use = (kn > 1e-9) & (np.einsum("ij,ij->i", np.nan_to_num(kk), n) > math.cos(0.2))
    n[use] = kk[use]
    t -= np.einsum("ij,ij->i", t, n)[:, None] * n
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return SurfaceCurve(q, np.asarray(curve.faces)[idx], np.asarray(curve.barycentric)[idx],
                        t, n, hit_boundary=curve.hit_boundary,
                        meta={**curve.meta, "normals": "edge"})


def _developed_bow(surface: Any, curve: SurfaceCurve, w: float, pid: str, normals: str,
                   mat: Any) -> tuple[float, float, str]:
    """(bow / length, largest strain, problem) of the binormal plank of ``curve`` developed
    by :func:`unfold`; NaN and the reason when it cannot be developed."""
    from fabkit.errors import FabkitError
    try:
        # the frame as asked (edge normals: the polyhedral development), not smoothed
        dev = unfold(binormal(surface, curve, w, id=pid, normals=normals, smooth=False),
                     material=mat, check=False, ruling_step=None)
    except (FabkitError, ValueError) as exc:
        return math.nan, math.nan, " ".join(str(exc).split())[:200]
    c = np.asarray(dev.center)
    n = float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum())
    why = "the development overlaps itself" if dev.meta.get("self_overlap") else ""
    return (_bow(c) / n if n > 0 else 0.0), float(dev.max_strain), why


def _bow(poly: NDArray[np.float64]) -> float:
    """Largest distance of a 2D polyline from the chord through its ends."""
    u = poly[-1] - poly[0]
    n = float(np.hypot(*u))
    if n == 0:
        return 0.0
    rel = poly - poly[0]
    return float(np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0]).max() / n)


def _circle(c: NDArray[np.float64], r: float) -> NDArray[np.float64]:
    t = -np.linspace(0.0, 2 * math.pi, HOLE_SEGMENTS, endpoint=False)  # clockwise (a hole)
    return c + r * np.stack([np.cos(t), np.sin(t)], 1)


def plank_parts(surface: Any, network: Any, *, width: float, thickness: float,
                material: Any = "plywood", hole: float = 10.0,
                tag_height: float | None = None) -> list[PlankPart]:
    """Plank surfaces, developed outlines with bolt holes and tags, and §4 stresses.

    Parameters
    ----------
    surface : Surface
        The design surface the network lies on.
    network : GeodesicNetwork
    width : float
        Plank width d (surface units), > 0 and smaller than the network's spacing.
    thickness : float
        Plank thickness h (surface units), > 0.
    material : str or Material
        See ``fabkit list materials``.
    hole : float
        Bolt-hole diameter (surface units), > 0 and smaller than ``width``.
    tag_height : float, optional
        Text height of the tags (default: min(0.3 · width, 12 mm in surface units)).

    Returns
    -------
    list of PlankPart
        In the network's plank order.

    Raises
    ------
    InvalidInput
        Width not below the spacing, hole not below the width, non-positive sizes,
        unknown material.
    """
    w = check_positive(width, "width", surface.units)
    h = check_positive(thickness, "thickness", surface.units)
    dh = check_positive(hole, "hole", surface.units)
    mat = get_material(material)
    if w >= network.spacing:
        raise InvalidInput(f"plank width {w:g} {surface.units} must be smaller than the "
                           f"spacing {network.spacing:g} {surface.units}, or neighbouring "
                           "planks overlap; give a narrower plank or a larger spacing")
    if dh >= 0.8 * w:
        raise InvalidInput(f"hole diameter {dh:g} {surface.units} must be below 0.8 × the "
                           f"plank width ({0.8 * w:g} {surface.units}); give a smaller hole")
    from fabkit.geometry.units import mm_per
    th = (min(0.3 * w, 12.0 / mm_per(surface.units)) if tag_height is None
          else check_positive(tag_height, "tag_height", surface.units))
    r = dh / 2.0
    out = []
    for plank in network.planks:
        strip = binormal(surface, plank.curve, w, id=plank.id)
        chk = check_panel(strip, mat, thickness=h, units=surface.units)
        # the cut outline: a geodesic plank of constant width unrolls into a rectangle
        # (arc length × width); the development of the plank on the polyhedral surface
        # (edge normals) and on the smooth one check how straight it really is
        straight, flat_strain, why = _developed_bow(
            surface, _edge_frame(surface, plank.curve), w, plank.id, "curve", mat)
        bow, _, why_s = _developed_bow(surface, plank.curve, w, plank.id, "auto", None)
        length = float(plank.length)
        arc = plank.curve.arc_length
        center = np.stack([arc, np.zeros_like(arc)], 1)
        rect = np.array([[0.0, -w / 2], [length, -w / 2], [length, w / 2], [0.0, w / 2]])
        flat = FlatPanel(outline=rect, id=plank.id, center=center, label=plank.id,
                         label_height=th, max_strain=flat_strain, units=surface.units,
                         meta={"method": "unrolled", "length": length,
                               "min_rect_size": (max(length, w), min(length, w)),
                               "development_problem": why or why_s})
        dev_len = length
        ratio = 1.0
        rows = network.stations(plank.id)
        st = np.array([r_[0] for r_ in rows]) * ratio
        pos, axis = _at(center, st) if len(rows) else (np.zeros((0, 2)), np.zeros((0, 2)))
        holes: list[NDArray[np.float64]] = []
        circles: list[tuple[float, float, float]] = []
        tags: list[dict[str, Any]] = []
        kept: list[tuple[float, str, float]] = []
        skipped: list[dict[str, Any]] = []
        shared: list[dict[str, Any]] = []
        bolts: list[tuple[float, ...]] = []
        for (station, partner, pst, _x), c, ax in zip(rows, pos, axis, strict=True):
            if not r <= station <= length - r:  # the hole would cut the plank's end
                skipped.append({"plank": plank.id, "station": station, "partner": partner,
                                "reason": "crossing too close to the plank end to drill"})
                continue
            if circles and station - kept[-1][0] < 2 * r + 1.0:
                # two partners cross here within a hole's width: one bolt through all
                # three planks (one hole, both partner ids on its tag)
                shared.append({"plank": plank.id, "station": station, "partner": partner,
                               "with": tags[-1]["text"]})
                tags[-1]["text"] += "/" + partner
                kept.append((float(station), partner, float(pst)))
                continue
            holes.append(_circle(c, r))
            circles.append((float(c[0]), float(c[1]), r))
            bolts.append(_bolt(plank.curve, arc, float(station), r))
            ang = math.degrees(math.atan2(ax[1], ax[0]))
            ht = 0.8 * th  # centred on the axis just past the hole (≈ 0.7·h per glyph)
            tp = c + ax * (r + 0.3 * th + 0.35 * ht * len(partner))
            tags.append({"text": partner, "x": float(tp[0]), "y": float(tp[1]),
                         "angle": ang, "height": ht, "kind": "partner"})
            kept.append((float(station), partner, float(pst)))
        # the plank's own id: in the middle of the longest stretch free of holes
        marks = np.concatenate([[0.0], np.sort(st), [dev_len]])
        k = int(np.argmax(np.diff(marks)))
        sid = 0.5 * (marks[k] + marks[k + 1])
        p_id, a_id = _at(center, np.array([sid]))
        tp = p_id[0]
        tags.append({"text": plank.id, "x": float(tp[0]), "y": float(tp[1]),
                     "angle": math.degrees(math.atan2(a_id[0][1], a_id[0][0])),
                     "height": th, "kind": "plank"})
        meta = {**flat.meta, "circles": circles, "tags": tags, "family": plank.family,
                "crossings": len(rows), "shared_holes": shared, "bolts": bolts}
        flat = replace(flat, holes=holes, meta=meta)
        out.append(PlankPart(plank.id, strip, chk, flat, kept, skipped, straight, bow))
    return out


def split_plank(flat: FlatPanel, max_length: float) -> list[FlatPanel]:
    """Cut a developed plank longer than ``max_length`` into pieces, square to its axis,
    each cut midway between two bolt holes (so every hole stays whole with its tag).

    Cuts are chosen greedily, each as far along as the piece length allows, which gives
    the fewest pieces; where two neighbouring holes are farther apart than
    ``max_length`` the cut falls at ``max_length``. Pieces get ids ``<id>-1``, ``<id>-2``
    …, an id tag each, and ``meta["splice"]`` (the plank id and the piece number) so
    that the splices can be planned.

    Parameters
    ----------
    flat : FlatPanel
        A plank from :func:`plank_parts` (not yet laid out).
    max_length : float
        Longest piece along the plank axis (panel units), > 0.

    Returns
    -------
    list of FlatPanel
        ``[flat]`` when it is short enough.
    """
    from shapely.affinity import rotate
    from shapely.geometry import box
    lim = check_positive(max_length, "max_length", flat.units)
    c = np.asarray(flat.center)
    u = c[-1] - c[0]
    u = u / np.linalg.norm(u)

    def x_of(p: Any) -> Any:
        return (np.asarray(p) - c[0]) @ u

    xo = x_of(flat.outline)
    lo, hi = float(xo.min()), float(xo.max())
    if hi - lo <= lim:
        return [flat]
    xs = sorted(float(x_of(np.array(ci[:2]))) for ci in flat.meta.get("circles", []))
    mids = [0.5 * (a + b) for a, b in itertools.pairwise(xs)]
    r_max = max((float(ci[2]) for ci in flat.meta.get("circles", [])), default=0.0)
    cuts, start = [], lo
    while hi - start > lim:
        ok = [m for m in mids if start < m <= start + lim]
        cut = max(ok) if ok else start + lim
        near = [x for x in xs if abs(x - cut) < r_max + 1.0]
        if near:  # never through a hole: end the piece before it
            cut = min(near) - r_max - 1.0
        if cut <= start:
            raise InvalidInput(f"plank {flat.id}: holes leave no cut within {lim:g} "
                               f"{flat.units}; give a longer max_length")
        cuts.append(cut)
        start = cut
    edges = [lo, *cuts, hi]
    ang = math.degrees(math.atan2(u[1], u[0]))
    poly = rotate(Polygon(flat.outline), -ang, origin=tuple(c[0]), use_radians=False)
    th = float(flat.label_height)
    pieces = []
    for k, (a, b) in enumerate(itertools.pairwise(edges)):
        y0, y1 = poly.bounds[1] - 1.0, poly.bounds[3] + 1.0
        part = poly.intersection(box(c[0][0] + a, y0, c[0][0] + b, y1))
        part = rotate(part, ang, origin=tuple(c[0]), use_radians=False)
        ring = np.asarray(part.exterior.coords)[:-1]
        keep = [i for i, ci in enumerate(flat.meta.get("circles", []))
                if a <= x_of(np.array(ci[:2])) < b]
        circles = [flat.meta["circles"][i] for i in keep]
        holes = [flat.holes[i] for i in keep]
        pid = f"{flat.id}-{k + 1}"
        tags = [t for t in flat.meta.get("tags", []) if t["kind"] == "partner"
                and a <= x_of(np.array([t["x"], t["y"]])) < b]
        marks = [a, *sorted(x_of(np.array(ci[:2])) for ci in circles), b]
        j = int(np.argmax(np.diff(marks)))
        xm = 0.5 * (marks[j] + marks[j + 1])
        tp = c[0] + u * xm
        tags.append({"text": pid, "x": float(tp[0]), "y": float(tp[1]), "angle": ang,
                     "height": th, "kind": "plank"})
        cx = c[(x_of(c) >= a) & (x_of(c) <= b)]
        pieces.append(FlatPanel(outline=ring, id=pid, holes=holes, center=cx, label=pid,
                                label_height=th, max_strain=flat.max_strain, units=flat.units,
                                meta={**flat.meta, "circles": circles, "tags": tags,
                                      "splice": {"plank": flat.id, "piece": k + 1,
                                                 "of": len(edges) - 1},
                                      "min_rect_size": (b - a, float(np.ptp(
                                          ring @ np.array([-u[1], u[0]]))))}))
    return pieces


def _placed(flat: FlatPanel) -> NDArray[np.float64]:
    return np.asarray(flat.meta.get("placement", np.eye(3)), dtype=np.float64)


def _bolt(curve: Any, arc: NDArray[np.float64], station: float, r: float
          ) -> tuple[float, ...]:
    """(x, y, z, nx, ny, nz, r): the bolt's axis through the plank's centre line at arc
    length ``station``, along the surface normal there (surface units)."""
    i = int(np.clip(np.searchsorted(arc, station, side="right") - 1, 0, len(arc) - 2))
    t = float(np.clip((station - arc[i]) / max(arc[i + 1] - arc[i], 1e-300), 0.0, 1.0))
    x = (1 - t) * curve.points[i] + t * curve.points[i + 1]
    n = (1 - t) * curve.normals[i] + t * curve.normals[i + 1]
    n = n / max(float(np.linalg.norm(n)), 1e-300)
    return (*(float(v) for v in x), *(float(v) for v in n), float(r))


def hole_circles(flat: FlatPanel) -> list[tuple[float, float, float]]:
    """The round holes of a plank part where it lies now (after layout: placed on its
    sheet, radius reduced by half the kerf), ``(x, y, r)`` each."""
    m = _placed(flat)
    k = float(flat.meta.get("kerf", 0.0) or 0.0)
    out = []
    for x, y, r in flat.meta.get("circles", []):
        p = m[:2, :2] @ np.array([x, y]) + m[:2, 2]
        out.append((float(p[0]), float(p[1]), float(r - k / 2.0)))
    return out


def tag_texts(flat: FlatPanel) -> list[dict[str, Any]]:
    """The tags of a plank part where it lies now: ``text, x, y, angle (deg), height``."""
    m = _placed(flat)
    turn = math.degrees(math.atan2(m[1, 0], m[0, 0]))
    out = []
    for t in flat.meta.get("tags", []):
        p = m[:2, :2] @ np.array([t["x"], t["y"]]) + m[:2, 2]
        out.append({**t, "x": float(p[0]), "y": float(p[1]), "angle": t["angle"] + turn})
    return out


def crossings_csv(network: Any, scale: float = 1.0) -> str:
    """``crossings.csv``: one row per plank and crossing, columns :data:`CSV_COLUMNS`;
    lengths × ``scale`` (model unit → mm), six decimals."""
    import csv
    import io
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(CSV_COLUMNS)
    for row in network.crossing_rows():
        wr.writerow([row["plank"], f"{row['station'] * scale:.6f}", row["partner"],
                     f"{row['partner_station'] * scale:.6f}",
                     *(f"{row[k] * scale:.6f}" for k in ("x", "y", "z"))])
    return buf.getvalue()
