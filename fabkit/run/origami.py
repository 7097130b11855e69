"""The ``origami`` job: crease mesh → thick rigid panels → cut files.

crease mesh (a file or a generator) → conditions (paper 2, Eqs. 6–7) → the motion (the
one-DOF closed form of a BDFFPQ mesh, Eq. 3, or the simulated path of Tachi 2009) →
thick panels (offsets t·cot(δ/2)) and their folding range → collision check over the
range → layer outlines and membrane templates on sheets (DXF + SVG), STEP folded and
flat, FOLD with the folding frames, the developed crease pattern, previews and the
animation, ``parts.csv`` → the report. Workshop lengths are mm; the crease mesh stays
in the job's unit and the sheet lengths are converted to it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fabkit import settings as _limits
from fabkit.errors import InvalidInput, NotAdmissible
from fabkit.settings import check_count

__all__ = ["conditions_dict", "run_origami"]


def run_origami(job: Any, od: Any, stage: Any) -> tuple[dict[str, Any], list[Any]]:
    """Run an ``origami`` job into the staging folder ``od``; (report, images)."""
    from fabkit.fabrication.checks import check_sheets
    from fabkit.fabrication.layout import layout
    from fabkit.geometry.units import mm_per
    from fabkit.thickening import check_collisions

    spec = job.origami
    scale = mm_per(job.units)
    with stage("crease mesh"):
        cm = _crease_mesh(job)
        cond = cm.conditions()
    with stage("motion"):
        kin, ts, closure = _motion(cm, spec.frames)
    with stage("thicken"):
        thick, (lo, hi), t_fold = _thicken(cm, kin, spec, scale)
    with stage("collisions"):
        coll = check_collisions(thick, samples=8)
        if not coll.clean:
            raise NotAdmissible(f"thick panels {coll.first_pair} collide at t = "
                                f"{coll.first_t:.4g} inside the folding range; use thinner "
                                "panels or a larger min_angle_deg", ids=list(coll.first_pair or ()),
                                kind="panels")
    with stage("layout"):
        parts = thick.flat_parts(units=cm.units)
        sh = job.sheet
        sheets = layout(parts, sheet=(sh.size[0] / scale, sh.size[1] / scale),
                        margin=sh.margin / scale, spacing=sh.spacing / scale,
                        kerf=sh.kerf / scale)
        check_sheets(sheets, spacing=sh.spacing / scale)
    with stage("export"):
        out = _Export(job, od, cm, kin, thick, (lo, hi), t_fold, sheets, ts, scale)
        out.solids_and_files()
        templates, part_rows = out.membranes_and_parts()
        out.crease_pattern()
        if "png" in out.fmts:
            out.pictures()
        if "png" in out.fmts or "fold" in out.fmts:
            out.animation(templates)
    return _report(cm, cond, kin, thick, (lo, hi), coll, sheets, ts, closure, templates,
                   part_rows, spec), out.images


def _crease_mesh(job: Any) -> Any:
    """The job's crease mesh: a file read in the job's unit × scale, or a generator."""
    from fabkit import origami
    from fabkit.run.pipeline import crease_from_spec
    spec = job.origami
    if spec.file is not None:
        # coordinates as read × scale; --units says what one unit is
        cm = origami.load(job.resolve(spec.file), units=job.units, scale=spec.scale)
    else:
        assert spec.generate is not None
        cm = crease_from_spec(spec.generate, job.units)
        if spec.scale != 1.0:
            cm = cm.with_coords(cm.vertices_coords * spec.scale)
    check_count("panels", cm.n_faces, _limits.limits.max_panels)
    return cm


def _motion(cm: Any, frames: int) -> tuple[Any, Any, list[float]]:
    """The motion, the report's sample parameters and the closure residual at each.

    A BDFFPQ mesh folds by its closed form (Eq. 3), any other pattern along the
    simulated path (Tachi 2009); a pattern that cannot fold rigidly is refused here.
    """
    from fabkit.origami.simulate import PathMotion, motion_for
    kin = motion_for(cm)
    ts = np.linspace(0.0, np.pi, frames)
    if isinstance(kin, PathMotion):
        last = kin.path.n_steps - 1
        closure = [float(kin.path.closure[min(round(t / np.pi * last), last)]) for t in ts]
    else:
        closure = [float(cm.closure(float(t)).max_residual) for t in ts]
    return kin, ts, closure


def _thicken(cm: Any, kin: Any, spec: Any, scale: float
             ) -> tuple[Any, tuple[float, float], float]:
    """Thick panels (thickness in mm → model units), their folding range and the
    parameter of the folded state asked (``fold_deg``)."""
    from fabkit.origami.simulate import PathMotion, path_parameter
    from fabkit.thickening import thicken
    simulated = isinstance(kin, PathMotion)
    delta = math.radians(spec.min_angle_deg)
    thick = thicken(kin if simulated else cm, spec.thickness / scale, delta, method=spec.method)
    lo, hi = thick.folding_range()
    t_fold = math.radians(spec.fold_deg)
    if simulated:  # fold_deg is the largest fold angle along the path
        t_fold = path_parameter(kin, t_fold, lo, hi)
    if not (lo - 1e-12 <= t_fold <= hi + 1e-12):
        raise InvalidInput(
            f"origami.fold_deg = {spec.fold_deg:g}° is outside the folding range of the thick "
            f"panels, t ∈ [{math.degrees(lo):.3g}°, {math.degrees(hi):.3g}°] for "
            f"min_angle_deg = {spec.min_angle_deg:g}; lower fold_deg or min_angle_deg")
    return thick, (lo, hi), t_fold


class _Export:
    """The files of an origami run, written into the staging folder in steps."""

    def __init__(self, job: Any, od: Any, cm: Any, kin: Any, thick: Any,
                 rng: tuple[float, float], t_fold: float, sheets: list[Any], ts: Any,
                 scale: float) -> None:
        from fabkit.origami.simulate import PathMotion
        self.job, self.od, self.cm, self.kin, self.thick = job, od, cm, kin, thick
        self.lo, self.hi = rng
        self.sheets, self.ts, self.scale = sheets, ts, scale
        self.fmts = set(job.outputs.formats)
        self.profile = job.outputs.svg_profile
        self.simulated = isinstance(kin, PathMotion)
        self.names = [layer.name for layer in thick.layers]
        self.posed = thick.panels(t_fold)
        self.images: list[tuple[str, str]] = []

    def solids_and_files(self) -> None:
        """STEP folded and flat (solids checked first), FOLD, 3DM, the layer sheets."""
        from fabkit.exporters.step import write_step
        from fabkit.fabrication.checks import check_solids
        from fabkit.run.sheets import write_sheets
        od, fmts, names = self.od, self.fmts, self.names
        flat = self.thick.panels(self.lo)
        check_solids(dict(zip(names, self.posed)))
        check_solids(dict(zip(names, flat)))
        if "step" in fmts:
            schema = self.job.outputs.step_schema
            write_step(dict(zip(names, self.posed)), od.path("folded.step"), schema=schema)
            write_step(dict(zip(names, flat)), od.path("flat.step"), schema=schema)
        frames = None if self.simulated else [float(t) for t in self.ts]
        if "fold" in fmts:
            self.cm.save(od.path("crease.fold"), frames=frames)
        if "3dm" in fmts:
            from fabkit.exporters.rhino import write_3dm
            write_3dm({"crease": self.cm, "sheets": self.sheets}, od.path("origami.3dm"),
                      frames=frames)
        # the sheet previews come with the animation (below), titled
        write_sheets(self.sheets, od, fmts - {"png"}, profile=self.profile, stem="layers")

    def membranes_and_parts(self) -> tuple[list[Any], list[dict[str, Any]]]:
        """Membrane templates (each glue outline engraved with its facet id) and parts.csv."""
        from fabkit.exporters.dxf import write_dxf
        from fabkit.exporters.svg import write_svg
        from fabkit.fabrication.marks import facet_marks
        from fabkit.run.deliverables import guide_facets, origami_parts, write_parts_csv
        od, fmts, thick = self.od, self.fmts, self.thick
        templates = [facet_marks(tpl, guide_facets(thick, tpl), height=8.0 / self.scale)
                     for tpl in thick.assembly_templates(units=self.cm.units)]
        part_rows = origami_parts(self.sheets, templates, thick, self.cm, self.job, fmts)
        write_parts_csv(part_rows, od.path("parts.csv"))
        for tpl in templates:
            if "dxf" in fmts:
                write_dxf(tpl, od.path(f"sheets/{tpl.id}.dxf"))
            if "svg" in fmts:
                write_svg(tpl, od.path(f"sheets/{tpl.id}.svg"), profile=self.profile)
        return templates, part_rows

    def crease_pattern(self) -> None:
        """The developed state (t = 0): the crease pattern, on several layers when the
        mesh has complementary foldlines (paper 2, Fig. 9)."""
        from fabkit.exporters.dxf import write_dxf
        from fabkit.exporters.svg import write_svg
        from fabkit.origami.developed import developed_crease_pattern
        od, fmts, cm = self.od, self.fmts, self.cm
        dev = developed_crease_pattern(cm)
        if "svg" in fmts:
            write_svg(dev, od.path("crease_pattern.svg"), profile="origami-simulator",
                      margin=5.0)
        if "dxf" in fmts:
            write_dxf(dev, od.path("crease_pattern.dxf"))
        if "fold" in fmts and not cm.is_flat:
            dev.save(od.path("crease_pattern.fold"))
        if "png" in fmts:
            from fabkit.exporters.preview import preview_sheet
            layered = bool(np.any(cm.edges_kind == "CFL"))
            title = ("Developed crease pattern, lines on several layers (paper 2, Fig. 9)"
                     if layered else "Crease pattern (developed state)")
            png = preview_sheet(dev, profile="origami-simulator")   # before naming the file
            od.path("crease_pattern.png").write_bytes(png)
            self.images.insert(0, (title, "crease_pattern.png"))

    def pictures(self) -> None:
        """The folded panels and the folding strip (PNG)."""
        from fabkit.exporters.plots import folding_strip
        from fabkit.exporters.preview import write_preview
        write_preview(dict(zip(self.names, self.posed)), self.od.path("folded.png"))
        self.images.append((f"Thick panels at t = {self.job.origami.fold_deg:g}°", "folded.png"))
        folding_strip(self.thick, self.od.path("folding.png"))
        self.images.append(("Folding sequence of the thick panels", "folding.png"))

    def animation(self, templates: list[Any]) -> None:
        """The folding animation (GIF, FOLD frames), the sheet and membrane previews and
        the assembly sheets."""
        from fabkit.exporters.animation import write_folding
        from fabkit.exporters.assembly import facet_labels, write_assembly
        from fabkit.exporters.preview import write_preview
        od, fmts, names, thick = self.od, self.fmts, self.names, self.thick
        lo, hi = self.lo, self.hi
        frame_ts = np.linspace(lo, hi, max(int(self.job.origami.frames), 2))
        write_folding(thick, self.kin, frame_ts, od.path("folding.gif"),
                      [od.path(f"frames/frame_{k:03d}.fold") for k in range(len(frame_ts))]
                      if "fold" in fmts else None)
        self.images.append(("Folding animation of the thick panels", "folding.gif"))
        for s in self.sheets:
            name = f"sheets/layers_{s.index + 1:02d}.png"
            write_preview(s, od.path(name), profile=self.profile,
                          title=f"layers_{s.index + 1:02d}")
            self.images.append((f"layers_{s.index + 1:02d}", name))
        folded = dict(zip(names, self.posed))
        write_assembly(folded, facet_labels(folded), od.path("assembly.png"),
                       od.path("assembly.pdf"),
                       sheets=[*((f"layers_{s.index + 1:02d}", s) for s in self.sheets),
                               *((tpl.id, tpl) for tpl in templates)],
                       profile=self.profile,
                       fold_states=[(f"t = {math.degrees(t):.0f}°",
                                     dict(zip(names, thick.panels(float(t)))))
                                    for t in np.linspace(lo, hi, 4)])
        self.images.insert(0, ("Assembly: facet ids on the folded panels (assembly.pdf to "
                               "print)", "assembly.png"))
        if "svg" in fmts or "dxf" in fmts:
            for tpl in templates:
                name = f"sheets/{tpl.id}.png"
                write_preview(tpl, od.path(name), profile=self.profile, title=tpl.id)
                self.images.append((f"Membrane template {tpl.id} (facet ids engraved)", name))


def _report(cm: Any, cond: Any, kin: Any, thick: Any, rng: tuple[float, float], coll: Any,
            sheets: list[Any], ts: Any, closure: list[float], templates: list[Any],
            part_rows: list[dict[str, Any]], spec: Any) -> dict[str, Any]:
    """report.json of an origami run."""
    from fabkit.fabrication.layout import layout_summary
    from fabkit.origami.simulate import PathMotion
    simulated = isinstance(kin, PathMotion)
    lo, hi = rng
    summary = {"kinematics": "simulated path (Tachi 2009)" if simulated else
               "closed form (Eq. 3)", "membrane_templates": len(templates), "facets": cm.n_faces,
               "vertices": cm.n_vertices, "edges": cm.n_edges,
               "layers": len(thick.layers), "thickness": spec.thickness,
               "min_angle_deg": spec.min_angle_deg, "fold_range_deg":
               [math.degrees(lo), math.degrees(hi)], "max_closure_residual": max(closure),
               "collision_free": coll.clean, "sheets": len(sheets),
               **{k: v for k, v in layout_summary(sheets).items() if k == "total_utilisation"}}
    report = {"summary": summary,
              "conditions": conditions_dict(cond),
              "folding": [{"t_deg": math.degrees(t), "closure_residual": c}
                          for t, c in zip(ts, closure)],
              "collisions": coll.to_dict(),
              "sheets": [{"sheet": s.index + 1, "parts": len(s.parts),
                          "utilisation": s.utilisation} for s in sheets],
              "parts": part_rows}
    if simulated:
        report["path"] = {"steps": kin.path.n_steps, "stop": kin.path.stop,
                          "message": kin.path.message,
                          "max_fold_deg": float(np.degrees(np.abs(kin.path.fold_angles).max()))}
    return report


def conditions_dict(rep: Any) -> dict[str, Any]:
    """The JSON view of an origami ConditionReport (Eqs. 6-7, planarity, Kawasaki/Maekawa)."""
    def mx(a: Any) -> float:
        return float(np.max(a)) if np.size(a) else 0.0
    kinds = list(rep.kinds)
    return {"ok": bool(rep.ok), "degree4_interior_vertices": len(rep.vertices),
            "kinds": {k: kinds.count(k) for k in sorted(set(kinds))},
            "developability_max_rad": mx(rep.developability),
            "flat_foldability_max_rad": mx(rep.flat_foldability),
            "planarity_max_rad": mx(rep.planarity),
            "kawasaki_max_rad": max((abs(v) for v in rep.kawasaki.values()), default=0.0),
            "violations": [str(v) for v in rep.violations[:50]],
            "tolerance_rad": float(rep.tol)}
