"""Crease patterns drawn in Origami Simulator's SVG convention.

Stroke colour gives the assignment: black border (``B``), red mountain (``M``),
blue valley (``V``), green cut (``C``), yellow facet / triangulation (``F``),
magenta undriven (``U``). Stroke opacity is the target fold angle over 180°.
``<line>``, ``<polyline>``, ``<polygon>``, ``<rect>`` and ``<path>`` (M, L, H, V, Z,
absolute and relative; curve commands are replaced by their chord) are read
through nested ``transform`` attributes; styles are inherited from groups and may
sit in ``style="stroke:…"``. The segments are welded within ``snap`` and split where
they cross into a planar graph (:mod:`fabkit.origami.planar`); dangling edges are
dropped and the bounded faces become the facets.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fabkit.errors import InvalidInput, LimitExceeded
from fabkit.origami.crease import CreaseMesh
from fabkit.origami.planar import node_segments

__all__ = ["SVG_COLOURS", "check_drawing", "count_overlapping_pairs", "load_svg"]

#: Origami Simulator's colours and the FOLD letters they stand for.
SVG_COLOURS = {(0, 0, 0): "B", (255, 0, 0): "M", (0, 0, 255): "V", (0, 255, 0): "C",
               (255, 255, 0): "F", (255, 0, 255): "U"}
_NAMED = {"black": (0, 0, 0), "red": (255, 0, 0), "blue": (0, 0, 255), "lime": (0, 255, 0),
          "green": (0, 255, 0), "yellow": (255, 255, 0), "magenta": (255, 0, 255),
          "fuchsia": (255, 0, 255)}
_NUM = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_LENGTH_UNITS = {"mm": ("mm", 1.0), "cm": ("cm", 1.0), "in": ("in", 1.0), "pt": ("pt", 1.0)}


def _colour(v: str | None) -> tuple[int, int, int] | None:
    if v is None:
        return None
    v = v.strip().lower()
    if v in ("none", "", "transparent"):
        return None
    if v.startswith("#"):
        h = v[1:]
        if len(h) == 3:
            h = "".join(c * 2 for c in h)
        if len(h) != 6:
            return None
        try:
            return int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16)
        except ValueError:
            return None
    if v.startswith("rgb"):
        nums = [float(x) for x in _NUM.findall(v)[:3]]
        if "%" in v:
            nums = [n * 2.55 for n in nums]
        return (round(nums[0]), round(nums[1]), round(nums[2])) \
            if len(nums) == 3 else None
    return _NAMED.get(v)


def _assignment(rgb: tuple[int, int, int] | None) -> str | None:
    if rgb is None:
        return None
    best, dist = None, 1e9
    for ref, letter in SVG_COLOURS.items():
        d = sum((a - b) ** 2 for a, b in zip(rgb, ref)) ** 0.5
        if d < dist:
            best, dist = letter, d
    return best if dist <= 60 else None


def _style(el: ET.Element, parent: dict[str, str]) -> dict[str, str]:
    out = dict(parent)
    out.pop("opacity", None)
    for k in ("stroke", "stroke-opacity", "opacity", "display"):
        if el.get(k) is not None:
            out[k] = str(el.get(k))
    st = el.get("style")
    if st:
        for part in st.split(";"):
            if ":" in part:
                k, v = part.split(":", 1)
                k = k.strip()
                if k in ("stroke", "stroke-opacity", "opacity", "display"):
                    out[k] = v.strip()
    # opacity multiplies down the tree
    if "opacity" in out:
        out["_op"] = str(float(parent.get("_op", "1")) * _float(out["opacity"], 1.0))
    else:
        out["_op"] = parent.get("_op", "1")
    return out


def _float(v: Any, default: float) -> float:
    try:
        return float(str(v).strip().rstrip("%"))
    except (TypeError, ValueError):
        return default


def _transform(s: str | None) -> NDArray[np.float64]:
    M = np.eye(3)
    if not s:
        return M
    for name, args in re.findall(r"(\w+)\s*\(([^)]*)\)", s):
        a = [float(x) for x in _NUM.findall(args)]
        T = np.eye(3)
        if name == "matrix" and len(a) == 6:
            T = np.array([[a[0], a[2], a[4]], [a[1], a[3], a[5]], [0, 0, 1]])
        elif name == "translate" and a:
            T[0, 2] = a[0]
            T[1, 2] = a[1] if len(a) > 1 else 0.0
        elif name == "scale" and a:
            T[0, 0] = a[0]
            T[1, 1] = a[1] if len(a) > 1 else a[0]
        elif name == "rotate" and a:
            c, s_ = math.cos(math.radians(a[0])), math.sin(math.radians(a[0]))
            R = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1]])
            if len(a) == 3:
                A = np.array([[1, 0, a[1]], [0, 1, a[2]], [0, 0, 1]])
                B = np.array([[1, 0, -a[1]], [0, 1, -a[2]], [0, 0, 1]])
                R = A @ R @ B
            T = R
        elif name == "skewX" and a:
            T[0, 1] = math.tan(math.radians(a[0]))
        elif name == "skewY" and a:
            T[1, 0] = math.tan(math.radians(a[0]))
        else:
            raise InvalidInput(f"SVG transform {name}({args}) is not understood")
        M = M @ T
    return M


def _path_polylines(d: str) -> list[list[tuple[float, float]]]:
    """Polylines of an SVG path (curves by their chords)."""
    tokens = re.findall(r"[MmLlHhVvZzCcSsQqTtAa]|" + _NUM.pattern, d)
    lines: list[list[tuple[float, float]]] = []
    cur: list[tuple[float, float]] = []
    x = y = 0.0
    sx = sy = 0.0
    cmd = ""
    i = 0
    nargs = {"M": 2, "L": 2, "H": 1, "V": 1, "C": 6, "S": 4, "Q": 4, "T": 2, "A": 7, "Z": 0}
    while i < len(tokens):
        tk = tokens[i]
        if tk.isalpha():
            cmd = tk
            i += 1
            if cmd in "Zz":
                if cur:
                    cur.append((sx, sy))
                    lines.append(cur)
                    cur = []
                x, y = sx, sy
                continue
        elif not cmd:
            raise InvalidInput(f"SVG path data must start with a command, got {d[:40]!r}")
        up = cmd.upper()
        if up == "Z":
            raise InvalidInput(f"SVG path data has numbers after a closepath (Z) in {d[:60]!r}")
        k = nargs[up]
        chunk = tokens[i:i + k]
        if len(chunk) < k or any(t.isalpha() for t in chunk):
            raise InvalidInput(f"SVG path command {cmd!r} is missing numbers in {d[:60]!r}")
        args = [float(t) for t in chunk]
        i += k
        rel = cmd.islower()
        if up == "M":
            nx, ny = (x + args[0], y + args[1]) if rel else (args[0], args[1])
            if len(cur) > 1:
                lines.append(cur)
            cur = [(nx, ny)]
            x, y = sx, sy = nx, ny
            cmd = "l" if rel else "L"         # implicit lineto after moveto
            continue
        if up == "H":
            nx, ny = (x + args[0] if rel else args[0]), y
        elif up == "V":
            nx, ny = x, (y + args[0] if rel else args[0])
        else:
            ex, ey = args[-2], args[-1]
            nx, ny = (x + ex, y + ey) if rel else (ex, ey)
        if not cur:
            cur = [(x, y)]
        cur.append((nx, ny))
        x, y = nx, ny
    if len(cur) > 1:
        lines.append(cur)
    return lines


def _points(s: str) -> list[tuple[float, float]]:
    nums = [float(v) for v in _NUM.findall(s or "")]
    return list(zip(nums[0::2], nums[1::2]))


def _collect(el: ET.Element, M: NDArray[np.float64], style: dict[str, str],
             out: list[tuple[NDArray[np.float64], str, float]]) -> None:
    tag = el.tag.rsplit("}", 1)[-1]
    if tag in ("defs", "clipPath", "mask", "symbol", "metadata", "title", "desc", "style"):
        return
    st = _style(el, style)
    if st.get("display") == "none":
        return
    Mi = M @ _transform(el.get("transform"))
    polys: list[list[tuple[float, float]]] = []
    if tag == "line":
        polys = [[(_float(el.get("x1"), 0), _float(el.get("y1"), 0)),
                  (_float(el.get("x2"), 0), _float(el.get("y2"), 0))]]
    elif tag in ("polyline", "polygon"):
        pts = _points(el.get("points", ""))
        if tag == "polygon" and pts:
            pts.append(pts[0])
        polys = [pts]
    elif tag == "rect":
        x0, y0 = _float(el.get("x"), 0), _float(el.get("y"), 0)
        w, h = _float(el.get("width"), 0), _float(el.get("height"), 0)
        polys = [[(x0, y0), (x0 + w, y0), (x0 + w, y0 + h), (x0, y0 + h), (x0, y0)]]
    elif tag == "path":
        polys = _path_polylines(el.get("d", ""))
    if polys:
        letter = _assignment(_colour(st.get("stroke")))
        if letter is not None:
            op = float(st.get("_op", "1")) * _float(st.get("stroke-opacity", 1.0), 1.0)
            for pl in polys:
                if len(pl) < 2:
                    continue
                P = np.asarray(pl, dtype=np.float64)
                P = (Mi[:2, :2] @ P.T).T + Mi[:2, 2]
                out.append((P, letter, op))
    for ch in el:
        _collect(ch, Mi, st, out)


def load_svg(path: str | os.PathLike[str], *, snap: float | None = None,
             units: str | None = None, scale: float = 1.0) -> CreaseMesh:
    """Read an Origami Simulator SVG crease pattern.

    Parameters
    ----------
    path : path-like
        The ``.svg`` file.
    snap : float, optional
        Weld distance in SVG user units (default 1e-4 of the drawing's diagonal).
    units : str, optional
        Unit of the result; default: the unit of the root ``width`` (mm, cm, in, pt)
        when it has one, else ``"px"``.
    scale : float
        Factor applied to the coordinates (e.g. 25.4 / 96 for px → mm).

    Returns
    -------
    CreaseMesh
        2D crease pattern, y axis pointing up (the SVG's y is flipped), fold angles from
        the stroke opacity (``edges_fold_angle``, valley positive).

    Raises
    ------
    InvalidInput
        Unreadable XML, no crease lines in the Origami Simulator colours, no closed facet.
    """
    p = Path(path)
    try:
        root = ET.parse(p).getroot()
    except (ET.ParseError, ValueError, LookupError, UnicodeError) as exc:
        # ValueError / LookupError: an XML declaration naming an encoding expat lacks
        raise InvalidInput(f"SVG file {str(p)!r} is not valid XML: {exc}") from None
    segs: list[tuple[NDArray[np.float64], str, float]] = []
    _collect(root, np.eye(3), {}, segs)
    if not segs:
        raise InvalidInput(f"SVG file {str(p)!r} holds no lines in Origami Simulator's colours "
                           "(black border, red mountain, blue valley, green cut, yellow facet, "
                           "magenta undriven)")
    n_seg = sum(len(P) - 1 for P, _, _ in segs)
    _check_count(n_seg, f"SVG file {str(p)[-100:]!r}")
    seg_list = []
    labels: list[tuple[str, float]] = []
    for P, letter, op in segs:
        for a, b in itertools.pairwise(P):
            seg_list.append((a, b))
            labels.append((letter, op))
    S = np.asarray(seg_list, dtype=np.float64)
    diag = float(np.linalg.norm(S.reshape(-1, 2).max(0) - S.reshape(-1, 2).min(0)))
    if not math.isfinite(diag):
        diag = 1.0                              # check_drawing names the bad coordinates
    tol_snap = 1e-4 * (diag or 1.0) if snap is None else float(snap)
    if not (math.isfinite(tol_snap) and tol_snap > 0):
        raise InvalidInput(f"snap must be > 0, got {snap!r}")
    check_drawing(S, tol_snap, f"SVG file {str(p)[-100:]!r}")
    # border and facet lines must not override creases where they overlap
    prio = {"M": 0, "V": 0, "U": 1, "C": 2, "F": 3, "B": 4}
    order = sorted(range(len(labels)), key=lambda i: prio[labels[i][0]])
    coords, edges, elab = node_segments(S[order], tol_snap, [labels[i] for i in order])
    coords, edges, elab = _prune(coords, edges, elab)
    coords, edges, elab = _merge_collinear(coords, edges, elab, tol_snap)
    coords = coords * np.array([1.0, -1.0]) * float(scale)     # SVG y points down
    asg = [lab[0] for lab in elab]
    angle = [math.pi * lab[1] if lab[0] == "V" else -math.pi * lab[1] if lab[0] == "M"
             else 0.0 for lab in elab]
    if units is None:
        w = root.get("width", "")
        m = re.fullmatch(r"\s*(" + _NUM.pattern + r")\s*([a-z]*)\s*", w)
        unit = m.group(2) if m and m.group(2) in _LENGTH_UNITS else "px"
        vb = root.get("viewBox")
        if unit != "px" and vb and m:
            width_num = float(m.group(1))
            box = [float(v) for v in _NUM.findall(vb)]
            if len(box) != 4 or not all(math.isfinite(v) for v in box) or box[2] <= 0 \
                    or box[3] <= 0 or not (math.isfinite(width_num) and width_num > 0):
                raise InvalidInput(f"SVG file {str(p)[-100:]!r}: viewBox={vb[:60]!r} with "
                                   f"width={w[:30]!r} cannot scale the drawing; give four "
                                   "numbers 'min-x min-y width height' with width, height > 0")
            coords = coords * (width_num / box[2])
        units = unit
    # boundary edges that are not drawn black (a crease on the rim) become "B"
    mesh = CreaseMesh(coords, edges, asg, None, edges_fold_angle=angle, units=units,
                      fields={"file_creator": "fabkit.origami.svg_io",
                              "fabkit:source": p.name})
    ef = mesh.edges_faces
    rim = (ef[:, 0] < 0) | (ef[:, 1] < 0)
    asg2 = np.where(rim & np.isin(mesh.edges_assignment, ("M", "V", "U", "F")), "B",
                    mesh.edges_assignment)
    if np.any(asg2 != mesh.edges_assignment):
        fa = np.where(rim, 0.0, mesh.edges_fold_angle)
        mesh = CreaseMesh(mesh.vertices_coords[:, :2], mesh.edges_vertices, asg2,
                          [f.tolist() for f in mesh.faces_vertices], edges_fold_angle=fa,
                          units=units, fields=dict(mesh.fields))
    return mesh


def _check_count(n_seg: int, source: str) -> None:
    from fabkit.settings import limits
    if n_seg > limits.max_segments:
        raise LimitExceeded(f"{source} draws {n_seg} line segments, more than the limit "
                            f"max_segments={limits.max_segments}; simplify the drawing (curves "
                            "are read as their chords) or raise the limit (FABKIT_MAX_SEGMENTS)")


def check_drawing(segments: NDArray[np.float64], snap: float, source: str) -> None:
    """Refuse a drawing before it is split into a planar graph: more segments than
    ``limits.max_segments``, coordinates that are not finite or beyond
    :data:`fabkit.origami.fold_io.MAX_COORD`, or more overlapping pairs of segments than
    ``limits.max_pairs`` (:func:`count_overlapping_pairs`).

    Parameters
    ----------
    segments : (s, 2, 2) float
        Segment end points.
    snap : float
        Weld distance (the boxes grow by it).
    source : str
        What to call the drawing in messages.
    """
    from fabkit.origami.fold_io import check_coords
    from fabkit.settings import limits
    S = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    _check_count(len(S), source)
    if not np.all(np.isfinite(S)):
        raise InvalidInput(f"{source} has coordinates that are not finite numbers (a "
                           "transform or a value out of range)")
    check_coords(S.reshape(-1, 2), source)
    pairs = count_overlapping_pairs(S, snap, limits.max_pairs)
    if pairs > limits.max_pairs:
        raise LimitExceeded(f"{source}: more than {limits.max_pairs} pairs of its {len(S)} "
                            "segments overlap or cross, each a possible vertex of the crease "
                            "graph (a dense grid or a zigzag path); simplify the drawing or "
                            "raise the limit (FABKIT_MAX_PAIRS)")


def count_overlapping_pairs(segments: NDArray[np.float64], pad: float, stop_after: int) -> int:
    """Pairs of segments whose bounding boxes (grown by ``pad``) overlap: the work the
    planar-graph split (:func:`fabkit.origami.planar.node_segments`) would allocate for.

    Counted with a shapely STRtree, in chunks of queries so that memory stays bounded;
    the count stops once it exceeds ``stop_after`` (then the returned number is only a
    lower bound).

    Parameters
    ----------
    segments : (s, 2, 2) float
        Segment end points.
    pad : float
        Added on every side of each box (the weld distance).
    stop_after : int
        Stop counting past this many pairs.
    """
    import shapely
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    lo = np.minimum(seg[:, 0], seg[:, 1]) - pad
    hi = np.maximum(seg[:, 0], seg[:, 1]) + pad
    boxes = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    tree = shapely.STRtree(boxes)
    n = len(boxes)
    total = 0
    # each query returns at most `chunk` × n pairs: keep that under ~4M (64 MB of indices)
    chunk = max(1, min(n, 4_000_000 // max(n, 1)))
    for i in range(0, n, chunk):
        got = tree.query(boxes[i:i + chunk])
        total += int(np.count_nonzero(got[0] + i != got[1]))  # ordered, without self-pairs
        if total // 2 > stop_after:  # each unordered pair is met at most twice
            break
    return total // 2


def _merge_collinear(coords: NDArray[np.float64], edges: NDArray[np.int64], labels: list[Any],
                     snap: float) -> tuple[NDArray[np.float64], NDArray[np.int64], list[Any]]:
    """Remove degree-2 vertices between two collinear edges of the same kind.

    A crease drawn as several pieces would otherwise leave interior vertices of
    degree 2, which are not vertices of the crease pattern (Origami Simulator drops
    them too).
    """
    e = [list(map(int, r)) for r in edges]
    lab = list(labels)
    alive = [True] * len(e)
    inc: dict[int, list[int]] = {}
    for k, (a, b) in enumerate(e):
        inc.setdefault(a, []).append(k)
        inc.setdefault(b, []).append(k)
    for v in range(len(coords)):
        ks = [k for k in inc.get(v, []) if alive[k]]
        if len(ks) != 2 or lab[ks[0]] != lab[ks[1]]:
            continue
        k1, k2 = ks
        u = e[k1][0] if e[k1][1] == v else e[k1][1]
        w = e[k2][0] if e[k2][1] == v else e[k2][1]
        if u == w:
            continue
        d = coords[w] - coords[u]
        ln = float(np.linalg.norm(d))
        r = coords[v] - coords[u]
        off = abs(float(d[0] * r[1] - d[1] * r[0])) / max(ln, 1e-300)
        if off > snap or (coords[v] - coords[u]) @ d <= 0 or (coords[w] - coords[v]) @ d <= 0:
            continue
        alive[k2] = False
        e[k1] = [u, w]
        inc[w] = [k1 if k == k2 else k for k in inc[w]]
    keep = np.asarray(alive)
    ee = np.asarray(e, dtype=np.int64)[keep]
    used = np.unique(ee)
    remap = np.full(len(coords), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return coords[used], remap[ee], [x for x, k in zip(lab, alive) if k]


def _prune(coords: NDArray[np.float64], edges: NDArray[np.int64], labels: list[Any]
           ) -> tuple[NDArray[np.float64], NDArray[np.int64], list[Any]]:
    """Drop dangling edges (repeatedly) and unused vertices."""
    keep = np.ones(len(edges), dtype=bool)
    while True:
        deg = np.bincount(edges[keep].ravel(), minlength=len(coords))
        dang = keep & ((deg[edges[:, 0]] < 2) | (deg[edges[:, 1]] < 2))
        if not dang.any():
            break
        keep &= ~dang
    if not keep.any():
        raise InvalidInput("the SVG drawing has no closed facet (every line dangles); "
                           "draw the border in black")
    e = edges[keep]
    used = np.unique(e)
    remap = np.full(len(coords), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return coords[used], remap[e], [lab for lab, k in zip(labels, keep) if k]
