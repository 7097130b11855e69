"""Crease patterns drawn in ORIPA (``.opx``, ``.cp``) and in CAD (``.dxf``).

ORIPA stores a crease pattern as a list of line segments, each with a type:
``0`` auxiliary, ``1`` cut (the paper's border), ``2`` mountain, ``3`` valley,
``4`` unassigned, ``9`` model cut. Two files carry them:

* ``.cp`` — plain text, one line per segment: ``type x1 y1 x2 y2`` (whitespace
  separated; ORIPA reads unknown types as auxiliary).
* ``.opx`` — ``java.beans.XMLEncoder`` XML of an ``oripa.DataSet`` whose ``lines``
  field is an array of ``oripa.OriLineProxy`` objects with the properties
  ``type, x0, y0, x1, y1``. The encoder leaves out properties equal to their
  default (``0`` / ``0.0``), so a missing coordinate is zero.

DXF crease patterns are read by :mod:`fabkit.exporters.dxf_in` (ezdxf lives under
exporters); they arrive here as the same segments and letters.

Segments become a :class:`~fabkit.origami.crease.CreaseMesh` the way
:mod:`fabkit.origami.svg_io` does it: end points are welded within ``snap``,
crossing segments split (:func:`fabkit.origami.planar.node_segments`), dangling
edges dropped, collinear pieces of one line merged, and the bounded faces become
the facets. Mountain and valley lines get the full target angle (∓π, valley
positive) because neither format stores fold angles. ORIPA's y axis points up, so
coordinates are kept as written.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from fabkit.errors import InvalidInput
from fabkit.origami.crease import CreaseMesh
from fabkit.origami.planar import node_segments

__all__ = ["ORIPA_TYPES", "crease_from_segments", "load_cp", "load_opx", "read_cp", "read_opx"]

#: ORIPA line type → FOLD assignment letter (``None``: the line is not part of the pattern).
ORIPA_TYPES: dict[int, str] = {0: "F", 1: "B", 2: "M", 3: "V", 4: "U", 9: "C"}

#: Which label wins where two lines overlap (lower first), as in the SVG reader.
_PRIORITY = {"M": 0, "V": 0, "U": 1, "C": 2, "F": 3, "B": 4}


def _check_file(path: str | os.PathLike[str], kind: str) -> Path:
    p = Path(path)
    if not p.exists():
        raise InvalidInput(f"{kind} file {str(p)!r} does not exist")
    if p.is_dir():
        raise InvalidInput(f"{kind} file {str(p)!r} is a folder, expected a file")
    if p.stat().st_size == 0:
        raise InvalidInput(f"{kind} file {str(p)!r} is empty")
    return p


def _letter(t: int, where: str, aux: bool) -> str | None:
    letter = ORIPA_TYPES.get(int(t), "F")  # ORIPA: unknown types are auxiliary
    if letter == "F" and not aux:
        return None
    return letter


def read_cp(path: str | os.PathLike[str], aux: bool = False
            ) -> tuple[np.ndarray, list[str]]:
    """Segments and letters of an ORIPA ``.cp`` file.

    Parameters
    ----------
    path : path-like
    aux : bool
        Keep auxiliary lines (type 0) as flat ``F`` edges; by default they are dropped,
        as ORIPA ignores them when folding.

    Returns
    -------
    segments : (s, 2, 2) float64
    letters : list of str
        FOLD letter of each segment.

    Raises
    ------
    InvalidInput
        Missing/empty file, a line that is not ``type x1 y1 x2 y2`` (naming its number).
    """
    p = _check_file(path, ".cp crease pattern")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InvalidInput(f".cp file {str(p)!r} is not text: byte {exc.start} is "
                           f"{exc.object[exc.start:exc.start + 1]!r}") from None
    segs: list[list[list[float]]] = []
    letters: list[str] = []
    for no, line in enumerate(text.splitlines(), 1):
        tok = line.split()
        if not tok:
            continue
        if len(tok) != 5:
            raise InvalidInput(f"{p.name} line {no}: expected 'type x1 y1 x2 y2' (5 numbers), "
                               f"got {len(tok)} fields: {line.strip()[:60]!r}")
        try:
            t = int(float(tok[0]))
            x1, y1, x2, y2 = (float(v) for v in tok[1:])
        except ValueError:
            raise InvalidInput(f"{p.name} line {no}: not numbers: {line.strip()[:60]!r}") from None
        if not all(math.isfinite(v) for v in (x1, y1, x2, y2)):
            raise InvalidInput(f"{p.name} line {no}: coordinates must be finite, got "
                               f"{line.strip()[:60]!r}")
        letter = _letter(t, f"{p.name} line {no}", aux)
        if letter is not None:
            segs.append([[x1, y1], [x2, y2]])
            letters.append(letter)
    if not segs:
        raise InvalidInput(f".cp file {str(p)!r} holds no crease or border lines")
    return np.asarray(segs, dtype=np.float64), letters


def read_opx(path: str | os.PathLike[str], aux: bool = False
             ) -> tuple[np.ndarray, list[str]]:
    """Segments and letters of an ORIPA ``.opx`` file (XMLEncoder XML).

    Every ``oripa.OriLineProxy`` object in the file is read; its properties missing
    from the XML are zero (the encoder omits default values).

    Raises
    ------
    InvalidInput
        Missing/empty file, XML that does not parse (with line and column), no lines.
    """
    p = _check_file(path, ".opx crease pattern")
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as exc:
        line, col = exc.position
        raise InvalidInput(f".opx file {str(p)!r} is not valid XML (truncated?): line {line} "
                           f"column {col}") from None
    segs: list[list[list[float]]] = []
    letters: list[str] = []
    for k, obj in enumerate(root.iter("object")):
        if obj.get("class") != "oripa.OriLineProxy":
            continue
        vals = {"type": 0.0, "x0": 0.0, "y0": 0.0, "x1": 0.0, "y1": 0.0}
        for prop in obj.findall("void"):
            name = prop.get("property")
            if name not in vals:
                continue
            child = next(iter(prop), None)
            try:
                vals[name] = float(child.text or "0") if child is not None else 0.0
            except ValueError:
                raise InvalidInput(f"{p.name}: line object {k} has a non-numeric {name}: "
                                   f"{getattr(child, 'text', None)!r}") from None
        if not all(math.isfinite(v) for v in vals.values()):
            raise InvalidInput(f"{p.name}: line object {k} has non-finite coordinates")
        letter = _letter(int(vals["type"]), f"{p.name} object {k}", aux)
        if letter is not None:
            segs.append([[vals["x0"], vals["y0"]], [vals["x1"], vals["y1"]]])
            letters.append(letter)
    if not segs:
        raise InvalidInput(f".opx file {str(p)!r} holds no oripa.OriLineProxy crease or "
                           "border lines")
    return np.asarray(segs, dtype=np.float64), letters


def crease_from_segments(segments: ArrayLike, letters: Sequence[str], *,
                         angles: ArrayLike | None = None, units: str = "mm",
                         snap: float | None = None, source: str = "",
                         creator: str = "fabkit.origami.oripa_io") -> CreaseMesh:
    """A crease mesh from drawn line segments with FOLD letters.

    Parameters
    ----------
    segments : (s, 2, 2) float
        Segment end points in model units.
    letters : sequence of str
        ``B M V F U C`` per segment.
    angles : (s,) float, optional
        Target fold angle per segment (radians, valley positive); default ∓π for M/V.
    units : str
    snap : float, optional
        Weld distance; default 1e-4 × the drawing's diagonal.
    source : str
        File name recorded in the mesh's fields.

    Raises
    ------
    InvalidInput
        No segment, unknown letters, a drawing without a closed facet.
    """
    from fabkit.origami.svg_io import _merge_collinear, _prune

    S = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    lab = [str(x).upper() for x in letters]
    if len(S) == 0 or len(lab) != len(S):
        raise InvalidInput(f"need one letter per segment, got {len(S)} segments and "
                           f"{len(lab)} letters")
    bad = sorted({x for x in lab if x not in _PRIORITY})
    if bad:
        raise InvalidInput(f"unknown crease letters {bad}; allowed: B, M, V, F, U, C")
    if angles is None:
        ang = np.array([math.pi if x == "V" else -math.pi if x == "M" else 0.0 for x in lab])
    else:
        ang = np.asarray(angles, dtype=np.float64).reshape(-1)
    length = np.linalg.norm(S[:, 1] - S[:, 0], axis=1)
    diag = float(np.linalg.norm(np.ptp(S.reshape(-1, 2), axis=0))) or 1.0
    tol_snap = 1e-4 * diag if snap is None else float(snap)
    if not (math.isfinite(tol_snap) and tol_snap > 0):
        raise InvalidInput(f"snap must be > 0, got {snap!r}")
    from fabkit.origami.svg_io import check_drawing
    check_drawing(S, tol_snap, source or "the drawing")
    keep = np.nonzero(length > tol_snap)[0]  # ORIPA drops zero-length lines too
    order = sorted(keep.tolist(), key=lambda i: _PRIORITY[lab[i]])
    coords, edges, elab = node_segments(S[order], tol_snap,
                                        [(lab[i], float(ang[i])) for i in order])
    coords, edges, elab = _prune(coords, edges, elab)
    coords, edges, elab = _merge_collinear(coords, edges, elab, tol_snap)
    asg = [e[0] for e in elab]
    fa = [e[1] for e in elab]
    fields = {"file_creator": creator, "fabkit:source": source}
    mesh = CreaseMesh(coords, edges, asg, None, edges_fold_angle=fa, units=units, fields=fields)
    # the rim is border whatever it was drawn as; a border line inside the paper is a cut
    ef = mesh.edges_faces
    rim = (ef[:, 0] < 0) | (ef[:, 1] < 0)
    cur = mesh.edges_assignment
    new = np.where(rim, "B", np.where(cur == "B", "C", cur))
    if np.any(new != cur):
        fa2 = np.where(rim, 0.0, mesh.edges_fold_angle)
        mesh = CreaseMesh(mesh.vertices_coords[:, :2], mesh.edges_vertices, new,
                          [f.tolist() for f in mesh.faces_vertices], edges_fold_angle=fa2,
                          units=units, fields=fields)
    return mesh


def load_cp(path: str | os.PathLike[str], units: str = "mm", snap: float | None = None,
            aux: bool = False, **kw: Any) -> CreaseMesh:
    """Read an ORIPA ``.cp`` file as a crease mesh (see the module docstring)."""
    _no_extra(kw, "load_cp")
    S, letters = read_cp(path, aux=aux)
    return crease_from_segments(S, letters, units=units, snap=snap, source=Path(path).name)


def load_opx(path: str | os.PathLike[str], units: str = "mm", snap: float | None = None,
             aux: bool = False, **kw: Any) -> CreaseMesh:
    """Read an ORIPA ``.opx`` file as a crease mesh (see the module docstring)."""
    _no_extra(kw, "load_opx")
    S, letters = read_opx(path, aux=aux)
    return crease_from_segments(S, letters, units=units, snap=snap, source=Path(path).name)


def load_dxf(path: str | os.PathLike[str], units: str | None = None,
             snap: float | None = None, style: str = "auto", **kw: Any) -> CreaseMesh:
    """Read a DXF crease pattern (layers or colours for M/V/B/F); see
    :func:`fabkit.exporters.dxf_in.read_crease_dxf` for the conventions recognised."""
    _no_extra(kw, "load_dxf")
    import importlib
    reader = importlib.import_module("fabkit.exporters.dxf_in")  # ezdxf lives under exporters
    S, letters, file_units = reader.read_crease_dxf(path, style=style)
    return crease_from_segments(S, letters, units=units or file_units or "mm", snap=snap,
                                source=Path(path).name, creator="fabkit.exporters.dxf_in")


def _no_extra(kw: dict[str, Any], fn: str) -> None:
    if kw:
        raise InvalidInput(f"unknown options {sorted(kw)} for {fn}; known: units, snap, aux"
                           if fn != "load_dxf" else
                           f"unknown options {sorted(kw)} for {fn}; known: units, snap, style")
