"""The ``panels`` job: surface → geodesic pattern → strip panels → cut files.

surface (converted to mm once, on entry) → pattern and strips
(:func:`fabkit.run.design.design_panels`) → admissibility (paper 1, §4) → unfolded
outlines (strips too long for the sheet split at rulings, pieces that cannot be made
reported and left out) → neighbour marks → coverage → sheet layout → DXF + SVG per
sheet, STEP of the bent thick panels, meshes, previews, ``parts.csv`` → the report.
Every workshop length (width, thickness, sheet, margin, spacing, kerf) and every length
downstream is in mm; the report gives the key lengths in the model's unit too.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import numpy as np

from fabkit.errors import GeometryError, NotAdmissible

__all__ = ["run_panels", "unfold_all"]


def run_panels(job: Any, od: Any, stage: Any) -> tuple[dict[str, Any], list[Any]]:
    """Run a ``panels`` job into the staging folder ``od``; (report, images)."""
    from fabkit.fabrication.checks import check_sheets
    from fabkit.fabrication.layout import layout
    from fabkit.fabrication.marks import mark_strips
    from fabkit.run.design import design_panels
    from fabkit.strips.mechanics import get_material
    from fabkit.strips.strip import evaluate
    from fabkit.strips.trim import panel_coverage

    material = get_material(job.panels.material)
    design = design_panels(job, stage)
    surface, strips, width = design.surface, design.strips, design.width
    with stage("admissibility"):
        table, strips = _admissibility(strips, material, job, width, design.dropped)
    with stage("unfold"):
        flats, strips = _unfold(strips, material, job, design.dropped)
    with stage("evaluate"):
        # the panels delivered: a part left out at the unfolding (an outline that
        # crosses itself) had its |K| and seams in the report's evaluation
        ev = evaluate(strips, surface)
    with stage("marks"):
        # neighbour marks on the long edges, and where each part goes (parts.csv)
        flats, place = mark_strips(strips, flats, reach=0.5 * width)
    with stage("coverage"):
        pc = panel_coverage(surface, strips, reach=0.5 * width)
    with stage("layout"):
        sh = job.sheet
        sheets = layout(flats, sheet=sh.size, margin=sh.margin, spacing=sh.spacing, kerf=sh.kerf)
        check_sheets(sheets, spacing=sh.spacing)
    with stage("export"):
        images, part_rows = _export(job, od, design, strips, flats, place, sheets)
    report = _report(job, design, strips, flats, sheets, ev, table, pc, material, part_rows)
    if "3dm" in job.outputs.formats:
        from fabkit.exporters.rhino import write_3dm
        write_3dm({"strips": strips, "sheets": sheets, "evaluation": ev}, od.path("panels.3dm"),
                  report=report)
    return report, images


def _admissibility(strips: list[Any], material: Any, job: Any, width: float,
                   dropped: list[dict[str, Any]]) -> tuple[Any, list[Any]]:
    """Paper 1 §4 per panel; inadmissible panels stop the job unless allowed, but a
    binormal panel filling a bare stretch of tangent developables (``meta["fill"]``)
    that the material does not take is left out (added to ``dropped``, the job goes
    on); (the table, the strips kept)."""
    from fabkit.strips.mechanics import admissibility_table
    from fabkit.strips.trim import strip_area
    table = admissibility_table(strips, material, thickness=job.panels.thickness, units="mm")
    rows = table.to_dict()["rows"]
    fills = {s.id for s in strips if s.meta.get("fill")}
    out = [r for r in rows if not r.get("admissible", True)
           and str(r.get("id", r.get("panel"))) in fills]
    if out and not job.panels.allow_inadmissible:
        gone = {str(r.get("id", r.get("panel"))) for r in out}
        for s in strips:
            if s.id in gone:
                dropped.append({"id": s.id, "action": "left out", "into": None,
                                "reason": f"binormal fill panel not admissible in "
                                          f"{material.name} {job.panels.thickness:g} mm "
                                          "thick (paper 1 §4)", "area": strip_area(s)})
        strips = [s for s in strips if s.id not in gone]
        table = admissibility_table(strips, material, thickness=job.panels.thickness,
                                    units="mm")
    bad = [r for r in table.to_dict()["rows"] if not r.get("admissible", True)]
    if bad and not job.panels.allow_inadmissible:
        ids = [str(r.get("id", r.get("panel"))) for r in bad]
        raise NotAdmissible(
            f"{len(bad)} panel(s) are not admissible in {material.name} "
            f"{job.panels.thickness:g} mm thick at width {width:g} mm: "
            f"{', '.join(ids[:10])}; use a smaller pattern.width, thinner panels, set "
            "panels.width_from_material = true, or panels.allow_inadmissible = true "
            "to write them anyway", ids=ids, kind="panels")
    return table, strips


def _unfold(strips: list[Any], material: Any, job: Any, dropped: list[dict[str, Any]]
            ) -> tuple[list[Any], list[Any]]:
    """Flat parts of the strips; strips that cannot be made are added to ``dropped``
    and left out (the job goes on); (flat parts, the strips kept)."""
    from fabkit.strips.trim import strip_area
    flats, unfit = unfold_all(strips, material, job)
    for sid, why in unfit:
        st = next(x for x in strips if x.id == sid)
        dropped.append({"id": sid, "action": "left out", "into": None, "reason": why,
                        "area": strip_area(st)})
    if unfit:
        gone = {sid for sid, _ in unfit}
        strips = [x for x in strips if x.id not in gone]
    if not flats:
        raise GeometryError("no panel could be unfolded onto the sheet: "
                            f"{unfit[0][1] if unfit else 'none made'}; use a larger sheet "
                            "or a smaller width")
    return flats, strips


def unfold_all(strips: list[Any], material: Any, job: Any
               ) -> tuple[list[Any], list[tuple[str, str]]]:
    """Unfold every strip; one longer than the usable sheet is split at rulings (with
    splice joints) into pieces that fit. A strip that cannot be developed or split to
    the sheet is returned in the second list with the reason (the job goes on)."""
    from fabkit.fabrication.checks import check_flat_part
    from fabkit.fabrication.unfolding import split_strip, unfold
    usable = max(job.sheet.size) - 2 * job.sheet.margin - job.sheet.kerf - 1e-6
    short = min(job.sheet.size) - 2 * job.sheet.margin - job.sheet.kerf - 1e-6
    check = not job.panels.allow_inadmissible
    out: list[Any] = []
    unfit: list[tuple[str, str]] = []
    for s in strips:
        # fixing-line marks about every 250 mm, not at every sampled ruling
        spacing = float(np.mean(np.linalg.norm(np.diff(s.center, axis=0), axis=1)))
        step = max(1, round(250.0 / spacing)) if spacing > 0 else 1
        try:
            f = unfold(s, material=material, check=check, ruling_step=step)
            lo, hi = f.bounds
            pieces = [f] if max(hi - lo) <= usable else split_strip(
                s, usable, material=material, check=check, ruling_step=step)
            wide = [p for p in pieces if min(p.meta["min_rect_size"]) > short
                    or max(p.meta["min_rect_size"]) > usable]
            if wide:
                a, b = wide[0].meta["min_rect_size"]
                unfit.append((s.id, f"its flat piece {wide[0].id} is {a:.1f} × {b:.1f} mm and "
                                    f"does not fit the usable sheet {usable:.1f} × {short:.1f}"
                                    " mm; use a narrower strip or a larger sheet"))
                continue
            # a piece whose outline crosses itself is no cut contour: this piece is
            # reported and left out, the job goes on (check_sheets would stop it)
            for p in pieces:
                check_flat_part(p)
            out.extend(pieces)
        except NotAdmissible as exc:
            if "no split" not in str(exc):
                raise
            unfit.append((s.id, " ".join(str(exc).split())))
        except GeometryError as exc:
            unfit.append((s.id, " ".join(str(exc).split())))
    return out, unfit


def _export(job: Any, od: Any, design: Any, strips: list[Any], flats: list[Any],
            place: Any, sheets: list[Any]) -> tuple[list[Any], list[dict[str, Any]]]:
    """Cut sheets, STEP, meshes, previews, pattern files and parts.csv; (images, parts)."""
    from fabkit.exporters.meshes import write_mesh
    from fabkit.exporters.step import write_step
    from fabkit.fabrication.checks import check_solids
    from fabkit.run.deliverables import panels_parts, write_parts_csv
    from fabkit.run.sheets import write_sheets
    from fabkit.thickening import thicken_strip

    fmts = set(job.outputs.formats)
    images = write_sheets(sheets, od, fmts, profile=job.outputs.svg_profile)
    thick = [thicken_strip(s, job.panels.thickness) for s in strips]
    check_solids({t.id: t for t in thick})
    if "step" in fmts:
        write_step(thick, od.path("panels.step"), schema=job.outputs.step_schema,
                   surfaces=strips)  # + each design panel as an exact ruled B-spline face
    for ext in ("obj", "stl", "ply", "glb"):
        if ext in fmts:
            write_mesh(strips, od.path(f"panels.{ext}"))
    if "png" in fmts:
        images = _previews(job, od, design, strips, flats, place, sheets) + images
    design.pattern.save(od.path("pattern.json"))
    if design.segmentation is not None:
        design.segmentation.save(od.path("segmentation.json"))
    part_rows = panels_parts(sheets, place, job, fmts)
    write_parts_csv(part_rows, od.path("parts.csv"))
    return images, part_rows


def _previews(job: Any, od: Any, design: Any, strips: list[Any], flats: list[Any],
              place: Any, sheets: list[Any]) -> list[tuple[str, str]]:
    """The report's pictures before the sheet previews: assembly, patches, pattern,
    panels by |K|, the width histogram."""
    from fabkit.exporters.assembly import write_assembly
    from fabkit.exporters.pattern_preview import preview as pattern_png
    from fabkit.exporters.plots import plot_strips, segmentation_preview, width_histogram
    from fabkit.fabrication.marks import part_anchors
    pat, surface = design.pattern, design.surface
    images: list[tuple[str, str]] = []
    labels = {f.id: f.label for f in flats}
    write_assembly(strips, [(labels[k], p) for k, p in part_anchors(strips, place).items()],
                   od.path("assembly.png"), od.path("assembly.pdf"),
                   sheets=[(f"sheet_{s.index + 1:02d}", s) for s in sheets],
                   profile=job.outputs.svg_profile)
    images.append(("Assembly: part ids at their places (assembly.pdf to print)",
                   "assembly.png"))
    if design.segmentation is not None:
        segmentation_preview(design.segmentation, surface, od.path("patches.png"))
        images.append(("Patches (one geodesic family each) and seams", "patches.png"))
    pattern_png(pat, surface, od.path("pattern.png"))
    images.append(("Geodesic pattern, coloured by width deviation", "pattern.png"))
    plot_strips(strips, od.path("panels.png"))
    images.append(("Panels coloured by Gaussian curvature (Fig. 16)", "panels.png"))
    width_histogram(pat, design.width, od.path("widths.png"))
    images.append(("Distance to the neighbour curve (histogram)", "widths.png"))
    return images


def _panel_rows(strips: list[Any], flats: list[Any], table: Any, ev: Any
                ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """One report row per panel (size, |K|, deviation, clipping, strain, in-plane
    bending); the per-panel §4 checks by id."""
    dev = {p.id: p.deviation_max for p in ev.panels}
    strain: dict[str, float] = {}
    ids = {s.id for s in strips}
    for flat in flats:
        key = flat.id.rsplit("-", 1)[0] if flat.id not in ids else flat.id
        strain[key] = max(strain.get(key, 0.0), flat.max_strain)
    checks = {r.id: r.check for r in table.rows if r.check is not None}
    rows = []
    for strip in strips:
        row = {"id": strip.id, "method": strip.method, "rulings": len(strip),
               "width": float(np.median(strip.widths)),
               "length": float(np.sum(np.linalg.norm(np.diff(strip.center, axis=0), axis=1))),
               "abs_gaussian_max": strip.meta.get("abs_gaussian_max"),
               "deviation_max": dev.get(strip.id),
               "clipped_rulings": int(strip.meta.get("clipped_rulings", 0)),
               "max_strain": strain.get(strip.id)}
        if "snap_max" in strip.meta:
            row["snap_max"] = strip.meta["snap_max"]
        if strip.meta.get("fill"):
            row["fill"] = strip.meta["fill"]
        chk = checks.get(strip.id)
        if chk is not None:  # in-plane (strong-axis) bending of the centre line
            row["geodesic_curvature_max"] = chk.geodesic_curvature
            row["in_plane_stress"] = chk.in_plane
        rows.append(row)
    return rows, checks


def _deviation_note(panels: list[dict[str, Any]], share: float = 0.01) -> str | None:
    """Where a panel leaves the surface by more than ``share`` of its own width: how wide
    the panels could be for that. A straight ruling tangent to the surface leaves it by
    κ_n·v²/2 at distance v (paper 1 §3.1: every ruling of a tangent-developable or
    binormal panel touches Φ at its curve; a secant panel by about half that), so the
    deviation as a share of the width falls in proportion to the width; the facets of a
    coarse mesh add a floor this does not see (hence "about")."""
    rows = [r for r in panels if r.get("deviation_max") and r.get("width")]
    if not rows:
        return None
    worst = max(rows, key=lambda r: r["deviation_max"] / r["width"])
    if worst["deviation_max"] <= share * worst["width"]:
        return None
    fit = min(share * r["width"] ** 2 / r["deviation_max"] for r in rows)
    return (f"the largest deviation from the surface is "
            f"{100 * worst['deviation_max'] / worst['width']:.3g} % of its panel's width "
            f"({worst['id']}: {worst['deviation_max']:.4g} mm at {worst['width']:.4g} mm); "
            f"straight rulings leave a curved surface by κ_n·v²/2, so the share falls with "
            f"the width: {100 * share:.3g} % would need panels about "
            f"{fit:.4g} mm wide or narrower here")


def _seam_note(seams: list[Any], width: float, share: float = 0.01) -> str | None:
    """Where two neighbouring panels open or overlap along their seam by more than
    ``share`` of the panel width: the worst pair of each kind and how many seams are
    within it (the evaluation's seams list them all)."""
    if not seams:
        return None
    lim = share * width
    g = max(seams, key=lambda sm: sm.max_gap)
    o = max(seams, key=lambda sm: sm.max_overlap)
    if g.max_gap <= lim and o.max_overlap <= lim:
        return None
    ok = sum(1 for sm in seams if sm.max_gap <= lim and sm.max_overlap <= lim)
    parts = [f"{what} {v:.4g} mm ({100 * v / width:.3g} % of the width, {a} | {b})"
             for what, v, a, b in (("gap", g.max_gap, g.a, g.b),
                                   ("overlap", o.max_overlap, o.a, o.b)) if v > lim]
    return (f"the largest seam {' and '.join(parts)}; {ok} of {len(seams)} seams are within "
            f"{100 * share:.3g} % of the width (report: evaluation.seams)")


def _coverage(job: Any, design: Any, ev: Any, pc: dict[str, Any], notes: list[str]
              ) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The coverage section (mm² and model units²) and the uncovered regions; the note
    when the panels cover less than asked."""
    from fabkit.geometry.units import mm_per
    pat, dropped = design.pattern, design.dropped
    scale = mm_per(job.units)
    m2 = scale * scale
    area = float(design.surface.area)
    unc = [{**u, "area_mm2": u["area"], "area_model": u["area"] / m2,
            "centroid_model": (np.asarray(u["centroid"]) / scale).tolist()}
           for u in pat.metrics.get("uncovered", [])]
    for d in dropped:
        d["area_mm2"] = float(d.pop("area"))
        d["area_model"] = d["area_mm2"] / m2
    evolution = job.pattern.method == "evolution"
    coverage = {"panel_coverage": pc["coverage"], "uncovered_area_mm2": pc["uncovered_area"],
                "uncovered_area_model": pc["uncovered_area"] / m2,
                "surface_area_mm2": area, "surface_area_model": area / m2,
                "pattern_coverage": pat.metrics.get("coverage"),
                "target": job.pattern.coverage if evolution else None,
                "continuation_regions": len(pat.metrics.get("continuation", [])),
                "overhang_max_mm": ev.overhang_max, "overhang_max_model": ev.overhang_max / scale,
                "dropped_area_mm2": float(sum(d["area_mm2"] for d in dropped))}
    if evolution and pc["coverage"] < job.pattern.coverage:
        why = "; ".join(f"{u['area_model']:.3g} {job.units}² near "
                        f"{np.round(u['centroid_model'], 3).tolist()}: {u['reason']}"
                        for u in unc[:3]) or "gaps between neighbouring panels"
        notes.append(f"panels cover {100 * pc['coverage']:.1f} % of the surface, below the "
                     f"{100 * job.pattern.coverage:.0f} % asked; uncovered: {why}")
    if dropped:
        notes.append(f"{len(dropped)} piece(s) merged or left out (see report: dropped)")
    return coverage, unc


def _seam_rows(seams: list[Any], width: float) -> list[dict[str, Any]]:
    """report.json's ``evaluation.seams``: each pair of neighbouring panels with its
    largest gap, overlap and step (mm), their areas (mm²), the share of the edge that
    faces the other panel, and the gap and overlap as shares of the panel width."""
    rows = []
    for sm in seams:
        row = {k: (v if not isinstance(v, float) or math.isfinite(v) else None)
               for k, v in asdict(sm).items()}
        row["gap_share"] = sm.max_gap / width
        row["overlap_share"] = sm.max_overlap / width
        rows.append(row)
    return rows


def _report(job: Any, design: Any, strips: list[Any], flats: list[Any], sheets: list[Any],
            ev: Any, table: Any, pc: dict[str, Any], material: Any,
            part_rows: list[dict[str, Any]]) -> dict[str, Any]:
    """report.json of a panels run."""
    from fabkit.fabrication.layout import layout_summary
    from fabkit.geometry.units import mm_per
    from fabkit.run.report import scalars
    pat, surface, width, sg = design.pattern, design.surface, design.width, design.segmentation
    scale = mm_per(job.units)
    notes = list(design.notes)
    panels, checks = _panel_rows(strips, flats, table, ev)
    for note in (_deviation_note(panels), _seam_note(list(ev.seams), width)):
        if note:
            notes.append(note)
    if job.pattern.method == "level-set" and checks:
        kg_max = max(c.geodesic_curvature for c in checks.values())
        notes.append(f"level-set curves are not geodesics: centre-line geodesic curvature up "
                     f"to {kg_max * 1000:.3g} /m; the in-plane bending E·κ_g·d/2 (up to "
                     f"{max(c.in_plane for c in checks.values()):.3g} N/mm²) is in the "
                     "admissibility check, and the flat outlines are curved accordingly")
    coverage, unc = _coverage(job, design, ev, pc, notes)
    summary = {"surface": surface.name, "units": "mm", "model_units": job.units,
               "mm_per_model_unit": scale, "faces": surface.n_faces,
               "width": width, "width_model": width / scale,
               "thickness": job.panels.thickness,
               "pattern": job.pattern.method, "curves": len(pat.curves),
               "panel_method": job.panels.method, "panel_placement": job.panels.placement,
               "panels": len(strips),
               "flat_parts": len(flats), "material": material.name,
               "coverage": pc["coverage"], "uncovered_area_mm2": pc["uncovered_area"],
               "uncovered_area_model": coverage["uncovered_area_model"],
               "overhang_max": ev.overhang_max, "dropped_pieces": len(design.dropped),
               "refined": bool(design.refinement.rounds) and surface is not design.unrefined,
               "sheets": len(sheets), **{k: v for k, v in layout_summary(sheets).items()
                                         if k == "total_utilisation"}}
    if sg is not None:
        summary["patches"] = len(sg.patches)
        summary["patch_area_within"] = sg.metrics["area_within"]
    report = {"summary": summary, "pattern_metrics": scalars(pat.metrics),
              "coverage": coverage, "uncovered": unc, "dropped": design.dropped,
              "refinement": design.refinement.to_dict(), "notes": notes,
              "admissibility": table.to_dict()["rows"], "panels": panels,
              "evaluation": {**scalars(ev.to_dict()), "seams": _seam_rows(ev.seams, width)},
              "sheets": [{"sheet": s.index + 1, "parts": len(s.parts),
                          "utilisation": s.utilisation} for s in sheets],
              "parts": part_rows}
    if sg is not None:
        report["segmentation"] = {
            **scalars(sg.metrics), "patches": [scalars(p.metrics) for p in sg.patches],
            "seams": [{k: v for k, v in sm.items() if k != "polylines"} for sm in sg.seams]}
    return report
