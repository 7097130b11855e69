"""DXF cut files through ezdxf: R2010, millimetres, one layer per kind of line.

* ``$INSUNITS = 4`` (mm) and ``$MEASUREMENT = 1`` (metric): ezdxf's own default
  is metres, a part 1000× off on a laser.
* Layers ``CUT`` (closed ``LWPOLYLINE``s: outlines and holes; the only open
  ones are slits, the open chains of a crease pattern's cut edges),
  ``SCORE_MOUNTAIN``, ``SCORE_VALLEY`` (dashed), ``HINGE``, ``ENGRAVE``,
  ``RULING`` (dotted) and ``LABEL`` (part ids as closed glyph outlines, no fonts);
  assembly marks (neighbour and facet ids) are glyph outlines on ``ENGRAVE``.
* Outlines, label glyphs and marks carry extended data (application ``FABKIT``:
  part id, role, text; :func:`stroke_tags`) so a file tells which part is which.
  Colours and linetypes come from the profile (:mod:`fabkit.exporters.profiles`).
* Polylines only, never splines; ``doc.audit()`` must come out clean.
* Same input → same bytes (ezdxf's fixed meta data: no time stamps, constant GUIDs).
"""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Callable, Iterator
from typing import Any

import ezdxf
import numpy as np
from ezdxf import units as dxf_units

from fabkit._util.fileio import atomic_write
from fabkit.errors import ExportError
from fabkit.exporters.drawing import Drawing, to_drawing
from fabkit.exporters.profiles import KINDS, MachineProfile, get_profile

__all__ = ["APPID", "dxf_document", "stroke_tags", "write_dxf"]


_Points: Any
try:  # ezdxf's packed vertex store: filling it from one array is 3x faster than per point
    from ezdxf.entities.lwpolyline import LWPolylinePoints as _Points
except ImportError:  # pragma: no cover - other ezdxf layouts
    _Points = None


#: DXF application id of the extended data naming what an entity is
APPID = "FABKIT"


def _add_polyline(msp: Any, pts: Any, closed: bool, layer: str) -> Any:
    if _Points is None:  # pragma: no cover
        return msp.add_lwpolyline(pts.tolist(), format="xy", close=closed,
                                  dxfattribs={"layer": layer})
    e = msp.add_lwpolyline([], close=closed, dxfattribs={"layer": layer})
    rows = np.zeros((len(pts), 5))  # x, y, start width, end width, bulge
    rows[:, :2] = pts
    e.lwpoints = _Points(rows.tolist())
    return e


def stroke_tags(entity: Any) -> dict[str, str]:
    """What a fabkit DXF entity is, from its extended data: ``part`` (the part id),
    ``role`` (``outline``, ``hole``, ``glyph``, ``mark``, …) and, for label glyphs and
    engraved marks, ``text``. Empty for entities without fabkit data."""
    if not entity.has_xdata(APPID):
        return {}
    vals = [str(v) for code, v in entity.get_xdata(APPID) if code == 1000]
    return dict(zip(vals[0::2], vals[1::2]))


def dxf_document(drawing: Drawing, profile: MachineProfile) -> Any:
    """An ezdxf document of ``drawing`` (model coordinates in mm, y up)."""
    doc = ezdxf.new("R2010", setup=True)
    doc.units = dxf_units.MM
    doc.header["$INSUNITS"] = 4
    doc.header["$MEASUREMENT"] = 1
    doc.header["$LUNITS"] = 2
    used = [k for k in KINDS if profile.style(k) is not None]
    for k in used:
        st = profile.style(k)
        assert st is not None
        lt = st.dxf_linetype if st.dxf_linetype in doc.linetypes else "CONTINUOUS"
        doc.layers.add(k, color=st.dxf_color, linetype=lt)
    doc.appids.add(APPID)
    msp = doc.modelspace()
    for s in drawing.strokes:
        if s.kind not in used:
            continue
        e = _add_polyline(msp, s.points, s.closed, s.kind)
        if s.role in ("outline", "glyph", "mark") and s.part != "CP":
            tags = [(1000, "part"), (1000, s.part), (1000, "role"), (1000, s.role)]
            if s.text:
                tags += [(1000, "text"), (1000, s.text)]
            e.set_xdata(APPID, tags)
    return doc


@contextlib.contextmanager
def _fixed_meta() -> Iterator[None]:
    """ezdxf's fixed meta data (no dates, constant GUIDs) while a document is made and written."""
    old = ezdxf.options.write_fixed_meta_data_for_testing
    ezdxf.options.write_fixed_meta_data_for_testing = True
    try:
        yield
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = old


def _dxf_bytes(doc: Any) -> bytes:
    buf = io.StringIO()
    doc.write(buf)
    return buf.getvalue().encode("utf-8")


def write_dxf(obj: Any, path: str | os.PathLike[str], profile: str | MachineProfile = "default",
              labels: bool = True, decorate: Callable[[Any], None] | None = None) -> Drawing:
    """Write a DXF cut file.

    Parameters
    ----------
    obj : Sheet, FlatPanel, list of FlatPanel or flat crease pattern
    path : path-like
    profile : str or MachineProfile
        Layer colours and linetypes (see :data:`fabkit.exporters.profiles.PROFILES`).
    labels : bool
        Write part ids as outlines on ``LABEL``.
    decorate : callable, optional
        Called with the ezdxf document after the strokes are added and before the audit,
        to add entities of its own (e.g. the gridshell's CIRCLE holes and TEXT tags).

    Returns
    -------
    Drawing
        What was drawn (strokes in mm).

    Raises
    ------
    ExportError
        Unknown profile, an audit error, an unwritable folder (nothing is written).
    """
    prof = get_profile(profile)
    drawing = to_drawing(obj, labels=labels)
    with _fixed_meta():
        doc = dxf_document(drawing, prof)
        if decorate is not None:
            decorate(doc)
        auditor = doc.audit()
        if auditor.has_errors:
            msgs = "; ".join(str(e.message) for e in auditor.errors[:5])
            raise ExportError(f"DXF audit found {len(auditor.errors)} errors: {msgs}")
        data = _dxf_bytes(doc)
    with atomic_write(path, "wb") as f:
        f.write(data)
    return drawing
