"""FOLD files (spec 1.2): lenient reading, deterministic writing, folding motions.

Reading accepts FOLD 1.0/1.1 names (``edges_foldAngles``), lower-case assignment
letters, ``null`` fold angles, missing ``faces_vertices`` (facets are found in the
planar crease pattern) or missing ``edges_vertices`` (derived from the facets), and
keeps every other key (file metadata, ``faceOrders``, custom ``ns:key`` entries,
``file_frames``) so that a load / save round trip loses nothing.

Writing produces what Origami Simulator reads (``vertices_coords``,
``edges_vertices``, ``edges_assignment``, ``faces_vertices``) plus
``edges_foldAngle`` in degrees (valley positive) and ``frame_unit``; the FL/CFL kind
of each edge goes into the custom key ``fabkit:edges_kind`` when a mesh has CFLs.
A folding motion is written as ``file_frames`` (one ``foldedForm`` frame per ``t``
that inherits from the crease pattern). Output is atomic
(:func:`fabkit._util.fileio.atomic_write`) and byte-for-byte deterministic.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fabkit._util.fileio import atomic_write
from fabkit.errors import InvalidInput
from fabkit.origami.crease import CreaseMesh

__all__ = ["FOLD_UNITS", "from_fold", "load", "save", "to_fold"]

#: ``frame_unit`` values of the FOLD spec.
FOLD_UNITS = ("unit", "in", "pt", "m", "cm", "mm", "um", "nm")
_CORE = ("vertices_coords", "edges_vertices", "edges_assignment", "edges_foldAngle",
         "faces_vertices", "frame_unit")
_OLD_NAMES = {"edges_foldAngles": "edges_foldAngle", "edges_lengths": "edges_length",
              "faces_vertex": "faces_vertices"}
_KIND_KEY = "fabkit:edges_kind"


def load(path: str | os.PathLike[str], **kw: Any) -> CreaseMesh:
    """Read a crease mesh from ``.fold`` (FOLD JSON), ``.svg`` (Origami Simulator),
    ``.cp`` / ``.opx`` (ORIPA) or ``.dxf`` (CAD layers or colours).

    Parameters
    ----------
    path : path-like
        The file.
    **kw
        ``units`` (used when the file has no ``frame_unit``), ``scale`` (coordinates as
        read are multiplied by it, every format), and for SVG the options of
        :func:`fabkit.origami.svg_io.load_svg`.

    Raises
    ------
    InvalidInput
        Missing or empty file, truncated / invalid JSON (with line and column), wrong
        types, unknown assignment letters, indices out of range (naming the rows).
    """
    p = Path(path)
    if not p.exists():
        raise InvalidInput(f"crease pattern file {str(p)!r} does not exist")
    if p.is_dir():
        raise InvalidInput(f"crease pattern file {str(p)!r} is a folder, expected a file")
    from fabkit import settings
    settings.check_file_size(p, "crease pattern file", settings.limits.max_crease_mb,
                             "FABKIT_MAX_CREASE_MB")
    ext = p.suffix.lower()
    if ext == ".svg":
        from fabkit.origami.svg_io import load_svg
        return load_svg(p, **kw)
    if ext in (".cp", ".opx", ".dxf"):
        from fabkit.origami import oripa_io
        readers: dict[str, Any] = {".cp": oripa_io.load_cp, ".opx": oripa_io.load_opx,
                                   ".dxf": oripa_io.load_dxf}
        scale = kw.pop("scale", 1.0)
        if not isinstance(scale, (int, float)) or not np.isfinite(scale) or scale <= 0:
            raise InvalidInput(f"scale must be a positive number, got {scale!r}")
        cm: CreaseMesh = readers[ext](p, **kw)
        return cm if scale == 1.0 else cm.with_coords(cm.vertices_coords * float(scale))
    if ext not in (".fold", ".json"):
        raise InvalidInput(f"crease pattern file {str(p)!r} has unknown format {ext!r}; "
                           "known formats: .fold, .svg, .cp, .opx, .dxf")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InvalidInput(f"FOLD file {str(p)!r} is not UTF-8 text (FOLD is JSON): byte "
                           f"{exc.start} is {exc.object[exc.start:exc.start + 1]!r}") from None
    if not text.strip():
        raise InvalidInput(f"FOLD file {str(p)!r} is empty")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidInput(f"FOLD file {str(p)!r} is not valid JSON (truncated?): {exc.msg} "
                           f"at line {exc.lineno} column {exc.colno}") from None
    except ValueError:  # an integer of more than 4300 digits (Python's int limit)
        raise InvalidInput(f"FOLD file {str(p)!r} holds a number of more than 4300 digits; "
                           "write coordinates as ordinary decimals") from None
    return from_fold(data, source=str(p), **kw)


#: largest coordinate magnitude read (model units): 1e9 mm is 1000 km; squares of
#: larger values overflow the distance computations of the planar graph
MAX_COORD = 1e9


def _check_sizes(data: dict[str, Any], source: str) -> None:
    """Refuse element counts over ``limits.max_elements`` before anything is built."""
    from fabkit.errors import LimitExceeded
    from fabkit.settings import limits
    for key in ("vertices_coords", "edges_vertices", "faces_vertices"):
        v = data.get(key)
        if isinstance(v, list) and len(v) > limits.max_elements:
            raise LimitExceeded(f"{source}: {key} has {len(v)} entries, more than the limit "
                                f"max_elements={limits.max_elements}; raise it "
                                "(FABKIT_MAX_ELEMENTS or fabkit.settings.set_limits)")


def check_coords(coords: Any, source: str) -> None:
    """Refuse coordinates that are not real numbers or whose magnitude exceeds
    :data:`MAX_COORD` (the name of the file and the first bad vertex in the message)."""
    try:
        a = np.asarray(coords, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        return                                # CreaseMesh reports the shape / type
    if a.size and np.all(np.isfinite(a)):
        big = np.nonzero(np.abs(a.reshape(len(a), -1)).max(axis=1) > MAX_COORD)[0]
        if big.size:
            raise InvalidInput(f"{source}: vertex {int(big[0])} has a coordinate of magnitude "
                               f"{float(np.abs(a[big[0]]).max()):.3g}, more than {MAX_COORD:g}; "
                               "the drawing's units are off (scale it down)", ids=big.tolist(),
                               kind="vertices")


def _key(data: dict[str, Any], name: str) -> Any:
    if name in data:
        return data[name]
    for old, new in _OLD_NAMES.items():
        if new == name and old in data:
            return data[old]
    return None


def _frame(data: dict[str, Any], k: int, source: str) -> dict[str, Any]:
    """Frame ``k`` of a FOLD object, with ``frame_inherit`` resolved through its parents."""
    frames = data.get("file_frames") or []
    if not isinstance(frames, list) or not 0 <= k <= len(frames):
        top = len(frames) if isinstance(frames, list) else 0
        raise InvalidInput(f"{source}: frame must be in 0..{top}, got {k}")
    if k == 0:
        return data
    fr = frames[k - 1]
    if not isinstance(fr, dict):
        raise InvalidInput(f"{source}: file_frames[{k - 1}] must be a JSON object")
    seen = {k}
    merged = dict(fr)
    while merged.get("frame_inherit") and "frame_parent" in fr:
        parent = int(fr["frame_parent"])
        if parent in seen or not 0 <= parent <= len(frames):
            raise InvalidInput(f"{source}: frame {k} has an invalid frame_parent chain")
        seen.add(parent)
        fr = data if parent == 0 else frames[parent - 1]
        base = {kk: v for kk, v in fr.items() if kk != "file_frames"}
        base.update(merged)
        merged = base
        if parent == 0 or not fr.get("frame_inherit"):
            break
    merged.pop("file_frames", None)
    return merged


def from_fold(data: Any, *, source: str = "FOLD data", units: str | None = None,
              frame: int = 0, scale: float = 1.0) -> CreaseMesh:
    """Build a :class:`CreaseMesh` from a parsed FOLD object (a dict).

    Parameters
    ----------
    data : dict
        Parsed JSON.
    source : str
        Name used in error messages.
    units : str, optional
        What one unit of the coordinates (after ``scale``) is when the data has no
        ``frame_unit`` or FOLD's unit-less ``"unit"`` (default: ``"unit"``).
    scale : float
        Factor applied to the coordinates as read (e.g. 500 for a unit-square sheet meant
        as 500 mm with ``units="mm"``).
    frame : int
        Which frame to read: 0 the top level, ``k`` the entry ``file_frames[k-1]`` (with
        ``frame_inherit`` resolved through ``frame_parent``).
    """
    if not isinstance(data, dict):
        raise InvalidInput(f"{source}: a FOLD file must hold a JSON object at the top level, "
                           f"got {type(data).__name__}")
    if frame:
        data = _frame(data, int(frame), source)
    _check_sizes(data, source)
    coords = _key(data, "vertices_coords")
    if not isinstance(coords, list) or not coords:
        raise InvalidInput(f"{source}: vertices_coords is missing or empty; a crease pattern "
                           "needs vertex coordinates")
    check_coords(coords, source)
    faces = _key(data, "faces_vertices")
    edges = _key(data, "edges_vertices")
    asg = _key(data, "edges_assignment")
    if faces is not None and not isinstance(faces, list):
        raise InvalidInput(f"{source}: faces_vertices must be a list of vertex lists")
    if edges is None:
        if faces is None:
            raise InvalidInput(f"{source}: neither edges_vertices nor faces_vertices is given; "
                               "a crease pattern needs one of them")
        edges, derived = _edges_from_faces(faces)
        if asg is None:
            asg = derived
    if not isinstance(edges, list):
        raise InvalidInput(f"{source}: edges_vertices must be a list of vertex pairs")
    if asg is None:
        asg = ["U"] * len(edges)
    if not isinstance(asg, list):
        raise InvalidInput(f"{source}: edges_assignment must be a list of letters")
    fa = _key(data, "edges_foldAngle")
    fold_angle = None
    if fa is not None:
        if not isinstance(fa, list) or len(fa) != len(edges):
            raise InvalidInput(f"{source}: edges_foldAngle must have one entry per edge "
                               f"({len(edges)}), got {len(fa) if isinstance(fa, list) else fa!r}")
        try:
            fold_angle = [math.nan if x is None else math.radians(float(x)) for x in fa]
        except (TypeError, ValueError):
            raise InvalidInput(f"{source}: edges_foldAngle must hold numbers or null") from None
    kinds = data.get(_KIND_KEY)
    unit = data.get("fabkit:unit", data.get("frame_unit"))
    if unit is None or unit == "unit":
        unit = units or "unit"
    try:
        k_scale = float(scale)
    except (TypeError, ValueError):
        raise InvalidInput(f"scale must be a number > 0, got {scale!r}") from None
    if not (math.isfinite(k_scale) and k_scale > 0):
        raise InvalidInput(f"scale must be a finite number > 0, got {scale!r}")
    if k_scale != 1.0:
        try:
            coords = (np.asarray(coords, dtype=np.float64) * k_scale).tolist()
        except (TypeError, ValueError):
            pass                              # CreaseMesh reports the bad coordinates
    fields = {k: v for k, v in data.items() if k not in _CORE and k not in _OLD_NAMES
              and k not in (_KIND_KEY, "fabkit:unit")}
    frames = fields.pop("file_frames", None)
    try:
        return CreaseMesh(coords, edges, asg, faces, edges_kind=kinds,
                          edges_fold_angle=fold_angle, units=str(unit), fields=fields,
                          frames=frames if isinstance(frames, list) else None)
    except InvalidInput as exc:
        raise type(exc)(f"{source}: {exc.message}", ids=exc.ids, kind=exc.kind) from None


def _edges_from_faces(faces: list[Any]) -> tuple[list[list[int]], list[str]]:
    count: dict[tuple[int, int], int] = {}
    order: list[tuple[int, int]] = []
    for f in faces:
        if not isinstance(f, list):
            raise InvalidInput("faces_vertices must be a list of vertex lists")
        for a, b in zip(f, f[1:] + f[:1]):
            if not isinstance(a, int) or not isinstance(b, int):
                raise InvalidInput(f"faces_vertices must hold integer vertex indices, got {f!r}")
            k = (min(a, b), max(a, b))
            if k not in count:
                order.append(k)
            count[k] = count.get(k, 0) + 1
    return [list(k) for k in order], ["B" if count[k] == 1 else "U" for k in order]


def _num(x: float) -> Any:
    """A JSON number: integers without '.0', floats with the shortest round-trip repr."""
    if not math.isfinite(x):
        return None
    if x == int(x) and abs(x) < 2 ** 53:
        return int(x)
    return float(x)


def _fold_angles_deg(mesh: CreaseMesh, rho: np.ndarray | None = None) -> list[Any]:
    """FOLD ``edges_foldAngle``: ``rho`` (radians) when given, else the targets of a flat
    pattern (as given, or ±180 from the letters)."""
    if rho is None:
        given = mesh.edges_fold_angle
        default = np.where(mesh.edges_assignment == "V", np.pi,
                           np.where(mesh.edges_assignment == "M", -np.pi, 0.0))
        rho = np.where(np.isfinite(given), given, default)
    return [_num(round(math.degrees(float(r)), 12)) for r in rho]


def to_fold(mesh: CreaseMesh, *, frames: Sequence[float] | None = None,
            creator: str = "fabkit", state: float | None = None) -> dict[str, Any]:
    """The FOLD 1.2 object of a crease mesh (and, optionally, frames of its motion).

    Parameters
    ----------
    mesh : CreaseMesh
    frames : sequence of float, optional
        Folding parameters ``t`` in ``[0, π]``; each becomes a ``file_frames`` entry with
        the folded ``vertices_coords`` and ``edges_foldAngle`` of that state.
    creator : str
        ``file_creator`` when the mesh does not carry one.
    state : float, optional
        Write the vertices of the state at this ``t`` as the top-level frame instead of the
        reference state (``state=0`` gives the developed crease pattern of a mesh whose
        reference is semi-folded; flat states are written in 2D).
    """
    out: dict[str, Any] = {"file_spec": 1.2,
                           "file_creator": mesh.fields.get("file_creator", creator)}
    dim = mesh.dim
    coords = mesh.vertices_coords[:, :dim]
    if state is not None:
        from fabkit.origami.crease import check_t
        x = np.asarray(mesh.fold(check_t(state)))
        c = x - x.mean(0)
        sv = np.linalg.svd(c, compute_uv=False)
        if sv[-1] <= 1e-9 * max(sv[0], 1e-300):
            # a flat state: in-plane coordinates, right-handed about the largest facet's
            # normal so that the facets stay counter-clockwise (front up)
            _, _, vt = np.linalg.svd(c, full_matrices=False)
            nw = mesh.newell_of(x)
            ref = nw[int(np.argmax(np.linalg.norm(nw, axis=1)))]
            u, v = vt[0], vt[1]
            if np.cross(u, v) @ ref < 0:
                v = -v
            coords = np.column_stack([c @ u, c @ v])
        else:
            coords = x
    body: dict[str, Any] = {
        "frame_unit": mesh.units if mesh.units in FOLD_UNITS else "unit",
        "vertices_coords": [[_num(float(c)) for c in row] for row in coords],
        "edges_vertices": mesh.edges_vertices.tolist(),
        "edges_assignment": mesh.edges_assignment.tolist(),
        # a 3D state's fold angles are its geometry's (valley positive), not targets
        "edges_foldAngle": _fold_angles_deg(
            mesh, None if coords.shape[1] == 2 or (mesh.is_flat and state is None) else
            np.asarray(mesh.reference_fold_angles if state is None else mesh.fold_angles(state))),
        "faces_vertices": [f.tolist() for f in mesh.faces_vertices],
    }
    if mesh.units not in FOLD_UNITS:
        body["fabkit:unit"] = mesh.units
    if np.any(mesh.edges_kind == "CFL"):
        body[_KIND_KEY] = mesh.edges_kind.tolist()
    # the class must fit the geometry written: a 3D state is never a crease pattern (a
    # designed state of a mesh generated as one); a flat state keeps what the file said
    # (a flat-folded form is flat too); other classes are kept
    flat = mesh.is_flat if state is None else coords.shape[1] == 2
    given = list(mesh.fields.get("frame_classes") or []) if state is None else []
    kept = [c for c in given if c not in ("creasePattern", "foldedForm")]
    if flat and "foldedForm" in given:
        body["frame_classes"] = ["foldedForm", *kept]
    else:
        body["frame_classes"] = (["creasePattern"] if flat else ["foldedForm"]) + kept
    for k, v in mesh.fields.items():
        if k not in out and k != "fabkit:unit":
            body.setdefault(k, v)
    out.update(body)
    all_frames = list(mesh.frames)
    if frames is not None:
        from fabkit.origami.crease import check_t
        for t in frames:
            tt = check_t(t)
            x = mesh.fold(tt)
            all_frames.append({
                "frame_title": f"t={tt:.6f}",
                "frame_classes": ["foldedForm"],
                "frame_attributes": ["3D"],
                "frame_inherit": True,
                "frame_parent": 0,
                "fabkit:t": _num(tt),
                "vertices_coords": [[_num(float(c)) for c in row] for row in x],
                "edges_foldAngle": _fold_angles_deg(mesh, mesh.fold_angles(tt)),
            })
    if all_frames:
        out["file_frames"] = all_frames
    return out


def _dump(obj: Any, indent: int = 0) -> str:
    """JSON with one line per array row: readable, diff-friendly, deterministic."""
    pad = " " * indent
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        items = [f'{pad}  {json.dumps(k)}: {_dump(v, indent + 2)}' for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, list) and obj and all(isinstance(r, list | dict) for r in obj):
        rows = [pad + "  " + (_dump(r, indent + 2) if isinstance(r, dict)
                              else json.dumps(r, separators=(",", ":"))) for r in obj]
        return "[\n" + ",\n".join(rows) + "\n" + pad + "]"
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


def save(mesh: CreaseMesh, path: str | os.PathLike[str], *,
         frames: Sequence[float] | None = None, state: float | None = None) -> None:
    """Write ``mesh`` as FOLD 1.2 (atomically); ``frames`` adds motion frames at those ``t``.

    ``state`` writes the state at that ``t`` as the top level (see :func:`to_fold`).

    Raises
    ------
    ExportError
        Missing or unwritable output folder.
    InvalidInput
        A frame parameter outside ``[0, π]``.
    """
    text = _dump(to_fold(mesh, frames=frames, state=state)) + "\n"
    with atomic_write(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)
