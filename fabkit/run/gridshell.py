"""The ``gridshell`` job: surface → two families of geodesic planks → cut files.

surface (converted to mm once, on entry) → :func:`fabkit.patterns.geodesic_network`
→ plank surfaces, developed outlines with bolt holes and tags, paper 1 §4 stresses
(:func:`fabkit.fabrication.gridshell.plank_parts`) → sheet layout → per sheet a DXF
(outlines, CIRCLE holes, TEXT tags) and SVG; ``planks.step`` of the thick planks in two
layers (family A on the surface, family B under it, touching at the bolts);
``crossings.csv``; ``gridshell.png``; the report.

A plank longer than the usable sheet is cut into pieces between its bolt holes (ids
``A3-1``, ``A3-2``; splices listed in the report); one wider than the sheet is reported
and left out of the cut files (its crossings stay in ``crossings.csv``, its partners keep
their holes); the job goes on.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from fabkit import settings as _limits
from fabkit.errors import GeometryError, NotAdmissible
from fabkit.settings import check_count

__all__ = ["run_gridshell"]


def run_gridshell(job: Any, od: Any, stage: Any) -> tuple[dict[str, Any], list[Any]]:
    """Run a ``gridshell`` job into the staging folder ``od``; (report, images)."""
    from fabkit._util.fileio import atomic_write
    from fabkit.exporters.gridshell import gridshell_preview, write_gridshell_dxf, write_planks_step
    from fabkit.fabrication.checks import check_sheets
    from fabkit.fabrication.gridshell import crossings_csv, plank_parts, split_plank
    from fabkit.fabrication.layout import layout, layout_summary
    from fabkit.geometry.units import mm_per
    from fabkit.patterns.network import geodesic_network
    from fabkit.run.pipeline import surface_in_mm
    from fabkit.run.sheets import write_sheets
    from fabkit.strips.mechanics import get_material

    gs = job.gridshell
    fmts = set(job.outputs.formats)
    images: list[tuple[str, str]] = []
    notes: list[str] = []
    material = get_material(gs.material)
    scale = mm_per(job.units)
    with stage("surface"):
        _, surface = surface_in_mm(job)
        # a model too large for the spacing would make thousands of planks: refuse early
        est = int(4.0 * math.sqrt(surface.area) / gs.spacing)  # two families across
        if est > _limits.limits.max_panels:
            from fabkit.errors import LimitExceeded
            raise LimitExceeded(
                f"about {est} planks at spacing {gs.spacing:g} mm on a model "
                f"{surface.diagonal / 1000:.4g} m across, more than the limit of "
                f"{_limits.limits.max_panels} (FABKIT_MAX_PANELS); check --units "
                f"(now {job.units}) or give a larger spacing")
    with stage("network"):
        if gs.points is not None:
            from fabkit.patterns.network import read_boundary_points
            bp = read_boundary_points(job.resolve(gs.points), scale=scale)
            net = geodesic_network(surface, spacing=gs.spacing, boundary_points=bp,
                                   even=gs.even, min_crossings=gs.min_crossings
                                   if "min_crossings" in gs.model_fields_set else None)
        else:
            net = geodesic_network(surface, spacing=gs.spacing,
                                   angle=math.radians(gs.angle_deg), even=gs.even,
                                   min_crossings=gs.min_crossings)
        check_count("panels", len(net.planks), _limits.limits.max_panels)
    with stage("planks"):
        parts = plank_parts(surface, net, width=gs.width, thickness=gs.thickness,
                            material=material, hole=gs.hole)
        bad = [p.id for p in parts if not p.check.admissible]
        if bad and not gs.allow_inadmissible:
            raise NotAdmissible(
                f"{len(bad)} plank(s) are not admissible in {material.name} {gs.width:g} × "
                f"{gs.thickness:g} mm: {', '.join(bad[:10])}; use thinner or narrower planks, "
                "a larger spacing, another material, or gridshell.allow_inadmissible = true "
                "(--allow-inadmissible) to write them anyway", ids=bad, kind="panels")
    sh = job.sheet
    usable = max(sh.size) - 2 * sh.margin - sh.kerf - 1e-6
    short = min(sh.size) - 2 * sh.margin - sh.kerf - 1e-6
    left_out: list[dict[str, Any]] = []
    fit = []
    flats = []
    splices = []
    for p in parts:
        pieces = split_plank(p.flat, usable - 0.5)  # 0.5 mm for rounding in the layout
        wide = [q for q in pieces if min(q.meta["min_rect_size"]) > short]
        if wide:
            a, b = sorted(wide[0].meta["min_rect_size"], reverse=True)
            left_out.append({"id": p.id, "reason": f"its developed plank is {a:.1f} × {b:.1f} "
                             f"mm, wider than the usable sheet {usable:.1f} × {short:.1f} mm; "
                             "use a larger --sheet or a narrower --width"})
            continue
        fit.append(p)
        flats.extend(pieces)
        if len(pieces) > 1:
            splices.append({"plank": p.id, "pieces": [q.id for q in pieces],
                            "lengths": [float(q.meta["min_rect_size"][0]) for q in pieces]})
    if not fit:
        raise GeometryError(f"no plank fits the sheet: {left_out[0]['reason']}")
    with stage("layout"):
        sheets = layout(flats, sheet=sh.size, margin=sh.margin, spacing=sh.spacing,
                        kerf=sh.kerf)
        check_sheets(sheets, spacing=sh.spacing)
    with stage("export"):
        with atomic_write(od.path("crossings.csv"), "w") as f:
            f.write(crossings_csv(net))
        images += write_sheets(sheets, od, fmts, profile=job.outputs.svg_profile,
                               dxf=write_gridshell_dxf)
        strips = [p.strip for p in fit]
        if "step" in fmts:
            from fabkit.fabrication.checks import check_solids
            from fabkit.thickening import thicken_strip
            # two layers, as built: family A on the surface, family B under it, so the
            # planks touch at the bolts instead of passing through each other
            thick = [thicken_strip(st, gs.thickness, offset="one-sided")
                     if st.id.startswith("A") else
                     thicken_strip(replace(st, normals=-st.normals, left=st.right,
                                           right=st.left), gs.thickness, offset="one-sided")
                     for st in strips]
            check_solids({t.id: t for t in thick})
            # bolt holes through both layers, at the crossings the DXF drills
            write_planks_step(thick, {p.id: p.flat.meta["bolts"] for p in fit},
                              od.path("planks.step"), depth=2.0 * gs.thickness + 1.0,
                              schema=job.outputs.step_schema, surfaces=strips)
        for ext in ("obj", "stl", "ply", "glb"):
            if ext in fmts:
                from fabkit.exporters.meshes import write_mesh
                write_mesh(strips, od.path(f"planks.{ext}"))
        if "png" in fmts:
            gridshell_preview(net, surface, od.path("gridshell.png"))
            images.insert(0, ("Geodesic gridshell: family A blue, family B red, bolts black",
                              "gridshell.png"))
    skipped = [s for p in parts for s in p.skipped]
    if skipped:
        notes.append(f"{len(skipped)} crossing(s) lie too close to a plank end to drill "
                     "(see report: skipped_holes)")
    shared = [h for p in fit for h in p.flat.meta["shared_holes"]]
    if shared:
        notes.append(f"{len(shared)} crossing(s) lie within a hole's width of another on the "
                     "same plank and share its bolt (see report: shared_holes)")
    if splices:
        notes.append(f"{len(splices)} plank(s) are longer than the sheet and cut into pieces "
                     "between bolt holes, to be spliced (see report: splices)")
    if left_out:
        notes.append(f"{len(left_out)} plank(s) do not fit the sheet and are not in the cut "
                     "files (see report: left_out)")
    planks = []
    for p in parts:
        c = p.check
        planks.append({
            "id": p.id, "family": p.flat.meta["family"], "length": float(p.flat.meta["length"]),
            "holes": len(p.flat.meta["circles"]), "crossings": p.flat.meta["crossings"],
            "straightness_mm_per_m": 1000.0 * p.straightness,
            "smooth_bow_mm_per_m": 1000.0 * p.smooth_bow,
            "development_problem": p.flat.meta.get("development_problem") or None,
            "bending": c.bending, "shear": c.shear, "tension": c.tension,
            "curvature_max": c.curvature, "torsion_max": c.torsion,
            "utilisation": dict(c.utilisation), "verdict": c.verdict,
            "in_cut_files": any(q.id == p.id for q in fit)})
    m = dict(net.metrics)
    m.pop("crossings_per_plank", None)
    summary = {"surface": surface.name, "units": "mm", "model_units": job.units,
               "mm_per_model_unit": scale, "faces": surface.n_faces,
               "spacing": gs.spacing, "spacing_model": gs.spacing / scale,
               "angle_deg": None if gs.points is not None else gs.angle_deg,
               "width": gs.width, "thickness": gs.thickness,
               "material": material.name, "planks": len(parts),
               "planks_a": m["planks"]["A"], "planks_b": m["planks"]["B"],
               "crossings": len(net.crossings),
               "holes": sum(len(p.flat.meta["circles"]) for p in fit),
               "shared_holes": sum(len(p.flat.meta["shared_holes"]) for p in fit),
               "neighbour_min_rel": m["neighbour_min_rel"],
               "neighbour_max_rel": m["neighbour_max_rel"],
               "grid_coverage": m["grid_coverage"], "corner_coverage": m["corner_coverage"],
               "corners": m["n_corners"], "corners_covered": m["corners_covered"],
               "straightness_max_mm_per_m": 1000.0 * max(p.straightness for p in parts),
               "utilisation_max": max(max(p.check.utilisation.values()) for p in parts),
               "left_out": len(left_out), "spliced": len(splices), "sheets": len(sheets),
               **{k: v for k, v in layout_summary(sheets).items() if k == "total_utilisation"}}
    report = {"summary": summary, "network": {**m, "params": net.params}, "planks": planks,
              "left_out": left_out, "splices": splices, "skipped_holes": skipped,
              "shared_holes": shared, "notes": notes,
              "sheets": [{"sheet": s.index + 1, "parts": len(s.parts),
                          "utilisation": s.utilisation} for s in sheets]}
    return report, images
