"""Gridshell outputs: plank cut files with round bolt holes and text tags, and the picture.

* :func:`write_gridshell_dxf` writes a sheet of developed planks as the other cut files
  are written (:mod:`fabkit.exporters.dxf`: R2010, mm, closed ``LWPOLYLINE`` outlines on
  ``CUT``), and adds each bolt hole as a true ``CIRCLE`` on ``CUT`` (drills and lasers
  read circles as holes; a polygon would be faceted) and the tags as ``TEXT`` on
  ``ENGRAVE``: the plank id once, the partner plank's id beside every hole.
* :func:`gridshell_preview` draws the two families on the surface with the crossings.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from fabkit.exporters.drawing import Drawing
from fabkit.exporters.dxf import write_dxf
from fabkit.exporters.parts import unit_scale
from fabkit.exporters.profiles import MachineProfile
from fabkit.fabrication.flat_parts import Sheet
from fabkit.fabrication.gridshell import hole_circles, tag_texts

__all__ = ["gridshell_preview", "write_gridshell_dxf"]

#: layer of the tags (engraved or marked, not cut)
TAG_LAYER = "ENGRAVE"


def write_gridshell_dxf(sheet: Sheet, path: str | os.PathLike[str],
                        profile: str | MachineProfile = "default") -> Drawing:
    """Write one sheet of plank parts as DXF: outlines, CIRCLE holes, TEXT tags.

    Parameters
    ----------
    sheet : Sheet
        Parts from :func:`fabkit.fabrication.gridshell.plank_parts`, laid out.
    path : path-like
    profile : str or MachineProfile

    Returns
    -------
    Drawing
        The outline strokes drawn (mm); holes and tags are not strokes.

    Raises
    ------
    ExportError
        An audit error or an unwritable folder (nothing is written).
    """
    from ezdxf.enums import TextEntityAlignment
    s = unit_scale(sheet.units)
    bare = replace(sheet, parts=[replace(p, holes=[]) for p in sheet.parts])

    def holes_and_tags(doc: Any) -> None:
        if TAG_LAYER not in doc.layers:
            doc.layers.add(TAG_LAYER)
        msp = doc.modelspace()
        for part in sheet.parts:
            for x, y, r in hole_circles(part):
                msp.add_circle((x * s, y * s), r * s, dxfattribs={"layer": "CUT"})
            for t in tag_texts(part):
                ang = float(t["angle"]) % 360.0
                if 90.0 < ang <= 270.0:  # keep text readable (never upside down)
                    ang = (ang + 180.0) % 360.0
                e = msp.add_text(t["text"], height=float(t["height"]) * s,
                                 rotation=ang, dxfattribs={"layer": TAG_LAYER})
                e.set_placement((t["x"] * s, t["y"] * s),
                                align=TextEntityAlignment.MIDDLE_CENTER)

    return write_dxf(bare, path, profile, labels=False,
                     decorate=holes_and_tags)


def gridshell_preview(network: Any, surface: Any, path: str | os.PathLike[str], *,
                      dpi: int = 120, title: str | None = None) -> Path:
    """The gridshell on its surface: family A blue, family B red, crossings black.

    Parameters
    ----------
    network : GeodesicNetwork
    surface : Surface
    path : path-like
        Output ``.png``.
    dpi : int
    title : str, optional

    Returns
    -------
    Path
    """
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    from fabkit.exporters.plots import _save_png, figure
    fig = figure((7.0, 5.5), dpi)
    ax = fig.add_subplot(projection="3d")
    v, f = np.asarray(surface.vertices), np.asarray(surface.faces)
    ax.add_collection3d(Poly3DCollection(v[f], facecolor=(0.85, 0.85, 0.85, 0.35),
                                         edgecolor="none"))
    colours = {"A": "tab:blue", "B": "tab:red"}
    for fam, col in colours.items():
        segs = [np.asarray(p.curve.points) for p in network.family(fam)]
        ax.add_collection3d(Line3DCollection(segs, colors=col, linewidths=1.6,
                                             label=f"family {fam} ({len(segs)} planks)"))
    if network.crossings:
        x = np.array([c.point for c in network.crossings])
        ax.scatter(x[:, 0], x[:, 1], x[:, 2], s=6, c="k", depthshade=False,
                   label=f"{len(x)} crossings (bolts)")
    lo, hi = v.min(0), v.max(0)
    mid, half = (lo + hi) / 2, float((hi - lo).max()) / 2 or 1.0
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_axis_off()
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title or f"geodesic gridshell, spacing {network.spacing:g} {network.units}",
                 fontsize=10)
    p = Path(path)
    _save_png(fig, p, dpi)
    return p
