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
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from fabkit._util.fileio import atomic_write
from fabkit.errors import ExportError
from fabkit.exporters.drawing import Drawing
from fabkit.exporters.dxf import write_dxf
from fabkit.exporters.parts import unit_scale
from fabkit.exporters.profiles import MachineProfile
from fabkit.fabrication.flat_parts import Sheet
from fabkit.fabrication.gridshell import hole_circles, tag_texts

__all__ = ["drill", "gridshell_preview", "write_gridshell_dxf", "write_planks_step"]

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


def drill(solid: Any, bolts: Sequence[Sequence[float]], depth: float, name: str) -> Any:
    """``solid`` with a round hole per bolt: a cylinder of radius r along the bolt's
    axis (x, y, z, nx, ny, nz, r; mm), ``depth`` to either side of (x, y, z), cut out
    in one boolean; the result is checked like every solid (``BRepCheck_Analyzer``)."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_ListOfShape

    from fabkit.exporters.brep import check_brep_solid
    if not bolts:
        return solid
    tools = TopTools_ListOfShape()
    for x, y, z, nx, ny, nz, r in bolts:
        base = np.array([x, y, z]) - depth * np.array([nx, ny, nz])
        ax = gp_Ax2(gp_Pnt(*map(float, base)), gp_Dir(float(nx), float(ny), float(nz)))
        tools.Append(BRepPrimAPI_MakeCylinder(ax, float(r), 2.0 * depth).Shape())
    args = TopTools_ListOfShape()
    args.Append(solid)
    cut = BRepAlgoAPI_Cut()
    cut.SetArguments(args)
    cut.SetTools(tools)
    cut.SetUseOBB(True)  # oriented boxes: fewer face pairs intersected (~10 % faster)
    cut.Build()
    if not cut.IsDone():
        raise ExportError(f"plank {name}: drilling its {len(bolts)} bolt holes failed")
    exp = TopExp_Explorer(cut.Shape(), TopAbs_SOLID)
    found = []
    while exp.More():
        found.append(TopoDS.Solid_s(exp.Current()))
        exp.Next()
    if len(found) != 1:
        raise ExportError(f"plank {name}: drilling its bolt holes left {len(found)} solids "
                          "instead of one; give a smaller hole")
    check_brep_solid(found[0], name)
    return found[0]


def write_planks_step(planks: Sequence[Any], bolts: dict[str, Sequence[Sequence[float]]],
                      path: str | os.PathLike[str], *, depth: float,
                      schema: str = "AP214", surfaces: Sequence[Any] | None = None) -> None:
    """The STEP of thick planks with their bolt holes drilled.

    Parameters
    ----------
    planks : sequence of ThickStrip
        In mm (what :func:`fabkit.thickening.thicken_strip` makes).
    bolts : dict
        Plank id → bolts (x, y, z, nx, ny, nz, r), mm: ``meta["bolts"]`` of the
        plank's developed part (:func:`fabkit.fabrication.gridshell.plank_parts`).
    path : path-like
    depth : float
        How far each hole's cylinder reaches to either side of the design surface, mm
        (more than the plank's distance from it plus its thickness).
    schema : str
    surfaces : sequence of Strip, optional
        Design surfaces of the planks, added as ruled faces.

    Raises
    ------
    ExportError
        An invalid solid, a failed boolean, an unwritable folder (nothing is written).
    """
    from fabkit.exporters.brep import to_solids
    from fabkit.exporters.parts import as_parts
    from fabkit.exporters.step import step_bytes
    parts = as_parts(list(planks))
    solids = [drill(sol, bolts.get(p.name, ()), depth, p.name)
              for p, sol in zip(parts, to_solids(parts, check=True), strict=True)]
    allp: list[Any] = list(parts)
    if surfaces:
        from fabkit.exporters.ruled import ruled_face, ruled_parts
        rparts = ruled_parts(list(surfaces))
        allp += rparts
        solids += [ruled_face(rp) for rp in rparts]
    data = step_bytes(allp, solids, schema=schema)
    with atomic_write(path, "wb") as f:
        f.write(data)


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
