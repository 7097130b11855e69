"""Fabrication runs: a validated job → an output folder with parts, files and a report.

Three kinds of job (see :mod:`fabkit.run.jobs`); ``gridshell`` (two families of geodesic
planks with bolt holes at their crossings) is in :mod:`fabkit.run.gridshell`:

``panels``
    surface → geodesic pattern → strip panels → admissibility (paper 1, §4) →
    unfolded outlines → sheet layout → DXF + SVG per sheet, STEP of the bent
    thick panels, a mesh of the panels, previews.
``origami``
    crease mesh (file or generator) → conditions and one-DOF motion → thick panels
    (t·cot(δ/2)) → collision check over the folding range → STEP (folded and
    flat), layer outlines on sheets (DXF + SVG), crease pattern (SVG), FOLD with
    the folding frames, previews.

Everything goes into a staging folder that replaces nothing until the whole run
succeeded (:class:`fabkit._util.fileio.OutputDir`): a failed or interrupted run leaves
the output folder as it was. Every run writes ``report.json`` and ``report.html``.
"""

from __future__ import annotations

import contextlib
import math
import resource
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from fabkit import settings as _limits
from fabkit._util.fileio import OutputDir
from fabkit.errors import GeometryError, InvalidInput, NotAdmissible
from fabkit.run.jobs import Job
from fabkit.run.report import file_entry, write_html, write_json
from fabkit.settings import check_count

__all__ = ["crease_from_spec", "run_job", "surface_of"]

Progress = Callable[[str], None]


class _Stages:
    """Wall time and peak memory per stage, for the ``run`` section of the report."""

    def __init__(self, progress: Progress | None) -> None:
        self.rows: list[dict[str, Any]] = []
        self.progress = progress
        self.t0 = time.perf_counter()

    @contextlib.contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        if self.progress:
            self.progress(name)
        t = time.perf_counter()
        yield
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # MiB on Linux
        self.rows.append({"stage": name, "seconds": round(time.perf_counter() - t, 4),
                          "peak_rss_mib": round(peak, 1)})

    def summary(self) -> dict[str, Any]:
        return {"stages": self.rows, "seconds": round(time.perf_counter() - self.t0, 3),
                "peak_rss_mib": max((r["peak_rss_mib"] for r in self.rows), default=0.0)}


# ----------------------------------------------------------------------------- inputs
def surface_in_mm(job: Job) -> tuple[Any, Any]:
    """The job's surface as read (model units) and in mm, its face count checked and a
    warning when its size is implausible for ``--units``. A model already in mm stays as
    it is (a CAD surface keeps its exact NURBS for snapping)."""
    import warnings

    from fabkit.geometry.surface import Surface
    from fabkit.geometry.units import mm_per, plausible_size
    scale = mm_per(job.units)
    model = surface_of(job)
    check_count("faces", model.n_faces, _limits.limits.max_faces)
    hint = plausible_size(model.diagonal * scale, job.units)
    if hint:
        warnings.warn(hint, stacklevel=2)
    surface = model if scale == 1.0 else Surface(np.asarray(model.vertices) * scale,
                                                 model.faces, units="mm", name=model.name)
    return model, surface


def surface_of(job: Job) -> Any:
    """The job's design surface."""
    from fabkit.geometry.builtin import from_spec
    spec = job.input
    assert spec is not None
    if spec.builtin is not None:
        return from_spec(f"builtin:{spec.builtin}", job.units, resolution=spec.resolution,
                         **spec.params)
    assert spec.mesh is not None
    # CAD files (STEP, IGES, BREP, 3dm) are tessellated for the pattern width
    from fabkit.geometry.surface import Surface
    # repair: faces listed in clashing orders are reoriented (a user of the command line
    # cannot pass repair=True, which the library's message asks for)
    return Surface.load(job.resolve(spec.mesh), units=job.units, width=job.pattern.width,
                        repair=True)


GENERATORS = ("miura", "eggbox", "hybrid", "cylinder")
#: Lengths every generator needs (model units); never defaulted silently.
GENERATOR_SIZES = {"miura": ("a", "b"), "eggbox": ("a", "b"), "hybrid": ("a", "b"),
                   "cylinder": ("segments", "axial")}
_COUNTS = ("rows", "cols", "n", "m", "rings")


def _spec_value(key: str, val: str, spec: str) -> Any:
    """One generator option: a number, or numbers separated by '/' (a list)."""
    parts = val.split("/")
    nums = []
    for part in parts:
        try:
            nums.append(float(part))
        except ValueError:
            raise InvalidInput(f"generator option {key}={val!r} in {spec!r} must be a number or "
                               "numbers separated by '/' (e.g. segments=100/60/80/80/60/100)"
                               ) from None
    if not all(math.isfinite(x) for x in nums):
        raise InvalidInput(f"generator option {key}={val!r} in {spec!r} must be finite")
    return nums if len(parts) > 1 else nums[0]


def crease_from_spec(spec: str, units: str = "mm", *, require_sizes: bool = True) -> Any:
    """A crease mesh from ``NAME:key=value,...`` (angles with ``_deg`` in degrees).

    Lists are written with ``/``: ``cylinder:segments=100/60/80/80/60/100,rings=4,axial=80``.
    Lengths are model units (``units``); the sizes of :data:`GENERATOR_SIZES` must be
    given unless ``require_sizes`` is false (a scale-free check).

    Examples: ``miura:rows=4,cols=6,a=120,b=100,alpha_deg=70``,
    ``hybrid:rows=6,cols=6,a=100,b=100``.
    """
    from fabkit import origami
    name, _, rest = spec.partition(":")
    funcs: dict[str, Callable[..., Any]] = {"miura": origami.miura_ori, "eggbox": origami.eggbox,
             "hybrid": origami.hybrid,
             "cylinder": origami.cylinder}
    if name not in funcs:
        raise InvalidInput(f"unknown crease-mesh generator {name!r} in {spec!r}; known: "
                           f"{', '.join(GENERATORS)}")
    kw: dict[str, Any] = {}
    for item in filter(None, (x.strip() for x in rest.split(","))):
        key, eq, val = item.partition("=")
        key = key.strip()
        if not eq:
            raise InvalidInput(f"generator option {item!r} in {spec!r} must be key=value")
        num = _spec_value(key, val.strip(), spec)
        if key.endswith("_deg"):
            key = key[:-4]
            num = [math.radians(x) for x in num] if isinstance(num, list) else math.radians(num)
        if key in _COUNTS:
            if isinstance(num, list) or not 1 <= num <= 1e6 or num != int(num):
                raise InvalidInput(f"generator option {key}={val} in {spec!r} must be an "
                                   "integer in 1..1000000")
            num = int(num)
        kw[key] = num
    missing = [k for k in GENERATOR_SIZES[name] if k not in kw]
    if missing and require_sizes:
        raise InvalidInput(
            f"generator {name!r} in {spec!r} needs its sizes {', '.join(missing)} (lengths in "
            f"{units}, the model unit); e.g. "
            + {"cylinder": "cylinder:segments=100/60/80/80/60/100,rings=4,axial=80"}.get(
                name, f"{name}:rows=4,cols=4,a=100,b=80"))
    counts = [v for k, v in kw.items() if k in _COUNTS]
    if counts:
        check_count("panels", int(np.prod(np.asarray(counts, dtype=np.float64))),
                    _limits.limits.max_panels)
    try:
        return funcs[name](**kw, units=units)
    except TypeError as exc:
        raise InvalidInput(f"bad options for generator {name!r}: {exc}") from None


# ----------------------------------------------------------------------------- runs
#: what a run may write (globs in the output folder): a user's file matching one of them
#: that the previous run did not write is refused before any work starts
OUTPUT_NAMES = ("report.*", "README.txt", "parts.csv", "sheets/*", "panels.*", "pattern.*",
                "widths.png", "folded.*", "flat.*", "crease.fold", "crease_pattern.*",
                "folding.png", "folding.gif", "frames/*", "origami.3dm", "membranes/*",
                "crossings.csv", "gridshell.png", "planks.*", "assembly.*", "patches.png",
                "segmentation.json")


def run_job(job: Job, out: str | Path, progress: Progress | None = None) -> dict[str, Any]:
    """Run one job into ``out`` (replaced only when the run succeeds); return its report."""
    import warnings

    from fabkit.settings import check_output_size
    stages = _Stages(progress)
    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with OutputDir(out, claims=OUTPUT_NAMES) as od:
                if job.kind == "panels":
                    report, images = _panels(job, od, stages)
                elif job.kind == "gridshell":
                    report, images = _gridshell(job, od, stages)
                else:
                    report, images = _origami(job, od, stages)
                report["job"] = job.model_dump(exclude={"base_dir"})
                report["run"] = stages.summary()
                report["warnings"] = _unique_messages(caught)
                from fabkit.run.deliverables import write_readme
                write_readme(od.path("README.txt"), [*od.written, "report.json", "report.html"],
                             job=job, sheets=len(report.get("sheets", [])),
                             membranes=[r["id"] for r in report.get("parts", [])
                                        if r["kind"] == "membrane"])
                check_output_size(od.staging)
                report["files"] = [file_entry(od.staging / rel, od.staging)
                                   for rel in sorted(od.written)]
                write_json(report, od.path("report.json"))
                write_html(report, od.path("report.html"), images)
    finally:
        # warnings of the libraries reach the caller once each, as plain messages
        for text in _unique_messages(caught):
            warnings.warn(text, RuntimeWarning, stacklevel=2)
    return report


def _unique_messages(caught: list[Any]) -> list[str]:
    out: list[str] = []
    for w in caught:
        text = " ".join(str(w.message).split())
        if text not in out:
            out.append(text)
    return out


def _panels(job: Job, od: OutputDir, stage: _Stages) -> tuple[dict[str, Any], list[Any]]:
    """The panels pipeline. The design is converted to millimetres once, on entry (its
    declared unit × :func:`fabkit.units.mm_per`), so every workshop length (width,
    thickness, sheet, margin, spacing, kerf: mm) and every length downstream is in mm;
    the report gives the key lengths in the model's unit too."""
    from fabkit.exporters.dxf import write_dxf
    from fabkit.exporters.meshes import write_mesh
    from fabkit.exporters.plots import plot_strips, width_histogram
    from fabkit.exporters.preview import write_preview
    from fabkit.exporters.step import write_step
    from fabkit.exporters.svg import write_svg
    from fabkit.fabrication.checks import check_sheets, check_solids
    from fabkit.fabrication.layout import layout, layout_summary
    from fabkit.geometry.units import mm_per
    from fabkit.run.design import design_panels
    from fabkit.strips.mechanics import admissibility_table, get_material
    from fabkit.strips.methods import evaluate
    from fabkit.strips.trim import panel_coverage, strip_area
    from fabkit.thickening import thicken_strip

    fmts = set(job.outputs.formats)
    images: list[tuple[str, str]] = []
    notes: list[str] = []
    material = get_material(job.panels.material)
    scale = mm_per(job.units)
    design = design_panels(job, stage)
    surface, unrefined = design.surface, design.unrefined
    refinement, pat, strips = design.refinement, design.pattern, design.strips
    dropped, width = design.dropped, design.width
    notes.extend(design.notes)
    segmented = [design.segmentation] if design.segmentation is not None else []
    with stage("evaluate"):
        ev = evaluate(strips, surface)
    with stage("admissibility"):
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
    with stage("unfold"):
        flats, unfit = _unfold_all(strips, material, job)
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
    with stage("marks"):
        # neighbour marks on the long edges, and where each part goes (parts.csv)
        from fabkit.fabrication.marks import mark_strips
        flats, place = mark_strips(strips, flats, reach=0.5 * width)
    with stage("coverage"):
        pc = panel_coverage(surface, strips, reach=0.5 * width)
    with stage("layout"):
        sh = job.sheet
        sheets = layout(flats, sheet=sh.size, margin=sh.margin, spacing=sh.spacing, kerf=sh.kerf)
        check_sheets(sheets, spacing=sh.spacing)
    with stage("export"):
        for s in sheets:
            if "dxf" in fmts:
                write_dxf(s, od.path(f"sheets/sheet_{s.index + 1:02d}.dxf"))
            if "svg" in fmts:
                write_svg(s, od.path(f"sheets/sheet_{s.index + 1:02d}.svg"),
                          profile=job.outputs.svg_profile)
            if "png" in fmts:
                name = f"sheets/sheet_{s.index + 1:02d}.png"
                write_preview(s, od.path(name), profile=job.outputs.svg_profile)
                images.append((f"sheet_{s.index + 1:02d}", name))
        thick = [thicken_strip(s, job.panels.thickness) for s in strips]
        check_solids({t.id: t for t in thick})
        if "step" in fmts:
            write_step(thick, od.path("panels.step"), schema=job.outputs.step_schema,
                       surfaces=strips)  # + each design panel as an exact ruled B-spline face
        for ext in ("obj", "stl", "ply", "glb"):
            if ext in fmts:
                write_mesh(strips, od.path(f"panels.{ext}"))
        if "png" in fmts:
            plot_strips(strips, od.path("panels.png"))
            images.insert(0, ("Panels coloured by Gaussian curvature (Fig. 16)", "panels.png"))
            from fabkit.exporters.pattern_preview import preview as pattern_png
            pattern_png(pat, surface, od.path("pattern.png"))
            width_histogram(pat, width, od.path("widths.png"))
            images.append(("Distance to the neighbour curve (histogram)", "widths.png"))
            images.insert(0, ("Geodesic pattern, coloured by width deviation", "pattern.png"))
            from fabkit.exporters.assembly import write_assembly
            from fabkit.fabrication.marks import part_anchors
            labels = {f.id: f.label for f in flats}
            write_assembly(strips, [(labels[k], p) for k, p in part_anchors(strips, place).items()],
                           od.path("assembly.png"), od.path("assembly.pdf"),
                           sheets=[(f"sheet_{s.index + 1:02d}", s) for s in sheets],
                           profile=job.outputs.svg_profile)
            images.insert(0, ("Assembly: part ids at their places (assembly.pdf to print)",
                              "assembly.png"))
            if segmented:
                from fabkit.exporters.plots import segmentation_preview
                segmentation_preview(segmented[-1], surface, od.path("patches.png"))
                images.insert(1, ("Patches (one geodesic family each) and seams",
                                  "patches.png"))
        pat.save(od.path("pattern.json"))
        if segmented:
            segmented[-1].save(od.path("segmentation.json"))
        from fabkit.run.deliverables import panels_parts, write_parts_csv
        part_rows = panels_parts(sheets, place, job, fmts)
        write_parts_csv(part_rows, od.path("parts.csv"))
    panels = []
    strain: dict[str, float] = {}
    for flat in flats:
        key = flat.id.rsplit("-", 1)[0] if flat.id not in {s.id for s in strips} else flat.id
        strain[key] = max(strain.get(key, 0.0), flat.max_strain)
    for strip in strips:
        panels.append({"id": strip.id, "rulings": len(strip),
                       "width": float(np.median(strip.widths)),
                       "length": float(np.sum(np.linalg.norm(np.diff(strip.center, axis=0),
                                                             axis=1))),
                       "abs_gaussian_max": strip.meta.get("abs_gaussian_max"),
                       "clipped_rulings": int(strip.meta.get("clipped_rulings", 0)),
                       "max_strain": strain.get(strip.id)})
        if "snap_max" in strip.meta:
            panels[-1]["snap_max"] = strip.meta["snap_max"]
    checks = {r.id: r.check for r in table.rows if r.check is not None}
    for row in panels:
        chk = checks.get(row["id"])
        if chk is not None:  # in-plane (strong-axis) bending of the centre line
            row["geodesic_curvature_max"] = chk.geodesic_curvature
            row["in_plane_stress"] = chk.in_plane
    kg_max = max((c.geodesic_curvature for c in checks.values()), default=0.0)
    if job.pattern.method == "level-set" and checks:
        notes.append(f"level-set curves are not geodesics: centre-line geodesic curvature up "
                     f"to {kg_max * 1000:.3g} /m; the in-plane bending E·κ_g·d/2 (up to "
                     f"{max(c.in_plane for c in checks.values()):.3g} N/mm²) is in the "
                     "admissibility check, and the flat outlines are curved accordingly")
    area = float(surface.area)
    m2 = scale * scale
    unc = [{**u, "area_mm2": u["area"], "area_model": u["area"] / m2,
            "centroid_model": (np.asarray(u["centroid"]) / scale).tolist()}
           for u in pat.metrics.get("uncovered", [])]
    for d in dropped:
        d["area_mm2"] = float(d.pop("area"))
        d["area_model"] = d["area_mm2"] / m2
    coverage = {"panel_coverage": pc["coverage"], "uncovered_area_mm2": pc["uncovered_area"],
                "uncovered_area_model": pc["uncovered_area"] / m2,
                "surface_area_mm2": area, "surface_area_model": area / m2,
                "pattern_coverage": pat.metrics.get("coverage"),
                "target": job.pattern.coverage if job.pattern.method == "evolution" else None,
                "continuation_regions": len(pat.metrics.get("continuation", [])),
                "overhang_max_mm": ev.overhang_max, "overhang_max_model": ev.overhang_max / scale,
                "dropped_area_mm2": float(sum(d["area_mm2"] for d in dropped))}
    if job.pattern.method == "evolution" and pc["coverage"] < job.pattern.coverage:
        why = "; ".join(f"{u['area_model']:.3g} {job.units}² near "
                        f"{np.round(u['centroid_model'], 3).tolist()}: {u['reason']}"
                        for u in unc[:3]) or "gaps between neighbouring panels"
        notes.append(f"panels cover {100 * pc['coverage']:.1f} % of the surface, below the "
                     f"{100 * job.pattern.coverage:.0f} % asked; uncovered: {why}")
    if dropped:
        notes.append(f"{len(dropped)} piece(s) merged or left out (see report: dropped)")
    summary = {"surface": surface.name, "units": "mm", "model_units": job.units,
               "mm_per_model_unit": scale, "faces": surface.n_faces,
               "width": width, "width_model": width / scale,
               "thickness": job.panels.thickness,
               "pattern": job.pattern.method, "curves": len(pat.curves),
               "panel_method": job.panels.method, "panels": len(strips),
               "flat_parts": len(flats), "material": material.name,
               "coverage": pc["coverage"], "uncovered_area_mm2": pc["uncovered_area"],
               "uncovered_area_model": pc["uncovered_area"] / m2,
               "overhang_max": ev.overhang_max, "dropped_pieces": len(dropped),
               "refined": bool(refinement.rounds) and surface is not unrefined,
               "sheets": len(sheets), **{k: v for k, v in layout_summary(sheets).items()
                                         if k == "total_utilisation"}}
    if segmented:
        sg = segmented[-1]
        summary["patches"] = len(sg.patches)
        summary["patch_area_within"] = sg.metrics["area_within"]
    report = {"summary": summary, "pattern_metrics": _scalars(pat.metrics),
              "coverage": coverage, "uncovered": unc, "dropped": dropped,
              "refinement": refinement.to_dict(), "notes": notes,
              "admissibility": table.to_dict()["rows"], "panels": panels,
              "evaluation": _scalars(ev.to_dict()),
              "sheets": [{"sheet": s.index + 1, "parts": len(s.parts),
                          "utilisation": s.utilisation} for s in sheets],
              "parts": part_rows}
    if segmented:
        report["segmentation"] = {
            **_scalars(segmented[-1].metrics),
            "patches": [_scalars(p.metrics) for p in segmented[-1].patches],
            "seams": [{k: v for k, v in sm.items() if k != "polylines"}
                      for sm in segmented[-1].seams]}
    if "3dm" in fmts:
        from fabkit.exporters.rhino import write_3dm
        write_3dm({"strips": strips, "sheets": sheets, "evaluation": ev}, od.path("panels.3dm"),
                  report=report)
    return report, images


def _gridshell(job: Job, od: OutputDir, stage: _Stages) -> tuple[dict[str, Any], list[Any]]:
    """The gridshell pipeline (:mod:`fabkit.run.gridshell`)."""
    from fabkit.run.gridshell import run_gridshell
    return run_gridshell(job, od, stage)


def _unfold_all(strips: list[Any], material: Any, job: Job
                ) -> tuple[list[Any], list[tuple[str, str]]]:
    """Unfold every strip; one longer than the usable sheet is split at rulings (with
    splice joints) into pieces that fit. A strip that cannot be developed or split to
    the sheet is returned in the second list with the reason (the job goes on)."""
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
            from fabkit.fabrication.checks import check_flat_part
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


def _scalars(d: Any) -> dict[str, Any]:
    if not isinstance(d, dict):
        return {}
    return {k: v for k, v in d.items() if isinstance(v, int | float | str | bool) or v is None}


def _origami(job: Job, od: OutputDir, stage: _Stages) -> tuple[dict[str, Any], list[Any]]:
    from fabkit import origami
    from fabkit.exporters.dxf import write_dxf
    from fabkit.exporters.plots import folding_strip
    from fabkit.exporters.preview import write_preview
    from fabkit.exporters.step import write_step
    from fabkit.exporters.svg import write_svg
    from fabkit.fabrication.checks import check_sheets, check_solids
    from fabkit.fabrication.layout import layout, layout_summary
    from fabkit.origami.simulate import PathMotion, motion_for, path_parameter
    from fabkit.thickening import check_collisions, thicken

    spec = job.origami
    fmts = set(job.outputs.formats)
    images: list[tuple[str, str]] = []
    with stage("crease mesh"):
        if spec.file is not None:
            # coordinates as read × scale; --units says what one unit is
            cm = origami.load(job.resolve(spec.file), units=job.units, scale=spec.scale)
        else:
            assert spec.generate is not None
            cm = crease_from_spec(spec.generate, job.units)
            if spec.scale != 1.0:
                cm = cm.with_coords(cm.vertices_coords * spec.scale)
        check_count("panels", cm.n_faces, _limits.limits.max_panels)
        cond = cm.conditions()
    with stage("motion"):
        # a BDFFPQ mesh folds by its closed form (Eq. 3), any other pattern along the
        # simulated path (Tachi 2009); a pattern that cannot fold rigidly is refused here
        kin = motion_for(cm)
        simulated = isinstance(kin, PathMotion)
        ts = np.linspace(0.0, np.pi, spec.frames)
        if simulated:
            last = kin.path.n_steps - 1
            closure = [float(kin.path.closure[min(round(t / np.pi * last), last)]) for t in ts]
        else:
            closure = [float(cm.closure(float(t)).max_residual) for t in ts]
    with stage("thicken"):
        delta = math.radians(spec.min_angle_deg)
        # workshop lengths are mm; the crease mesh is in the job's units
        from fabkit.geometry.units import mm_per
        scale = mm_per(job.units)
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
        posed = thick.panels(t_fold)
        names = [layer.name for layer in thick.layers]
        check_solids(dict(zip(names, posed)))
        check_solids(dict(zip(names, thick.panels(lo))))
        if "step" in fmts:
            write_step(dict(zip(names, posed)), od.path("folded.step"),
                                                            schema=job.outputs.step_schema)
            write_step(dict(zip(names, thick.panels(lo))), od.path("flat.step"),
                                                          schema=job.outputs.step_schema)
        if "fold" in fmts:
            cm.save(od.path("crease.fold"), frames=None if simulated else list(ts))
        if "3dm" in fmts:
            from fabkit.exporters.rhino import write_3dm
            write_3dm({"crease": cm, "sheets": sheets}, od.path("origami.3dm"),
                      frames=None if simulated else [float(t) for t in ts])
        for s in sheets:
            if "dxf" in fmts:
                write_dxf(s, od.path(f"sheets/layers_{s.index + 1:02d}.dxf"))
            if "svg" in fmts:
                write_svg(s, od.path(f"sheets/layers_{s.index + 1:02d}.svg"),
                          profile=job.outputs.svg_profile)
        from fabkit.fabrication.marks import facet_marks
        from fabkit.run.deliverables import guide_facets, origami_parts, write_parts_csv
        # each glue outline on a membrane carries its facet id (engraved)
        templates = [facet_marks(tpl, guide_facets(thick, tpl),
                                 height=8.0 / scale)
                     for tpl in thick.assembly_templates(units=cm.units)]
        part_rows = origami_parts(sheets, templates, thick, cm, job, fmts)
        write_parts_csv(part_rows, od.path("parts.csv"))
        for tpl in templates:
            for ext in ("dxf", "svg"):
                if ext in fmts:
                    if ext == "dxf":
                        write_dxf(tpl, od.path(f"sheets/{tpl.id}.dxf"))
                    else:
                        write_svg(tpl, od.path(f"sheets/{tpl.id}.svg"),
                                  profile=job.outputs.svg_profile)
        # the developed state (t = 0): the crease pattern, on several layers when the mesh
        # has complementary foldlines (paper 2, Fig. 9)
        from fabkit.origami.developed import developed_crease_pattern
        dev = developed_crease_pattern(cm)
        layered = bool(np.any(cm.edges_kind == "CFL"))
        cp_title = ("Developed crease pattern, lines on several layers (paper 2, Fig. 9)"
                    if layered else "Crease pattern (developed state)")
        if "svg" in fmts:
            write_svg(dev, od.path("crease_pattern.svg"), profile="origami-simulator",
                      margin=5.0)
        if "dxf" in fmts:
            write_dxf(dev, od.path("crease_pattern.dxf"))
        if "fold" in fmts and not cm.is_flat:
            dev.save(od.path("crease_pattern.fold"))
        if "png" in fmts:
            from fabkit.exporters.preview import preview_sheet
            png = preview_sheet(dev, profile="origami-simulator")   # before naming the file
            od.path("crease_pattern.png").write_bytes(png)
            images.insert(0, (cp_title, "crease_pattern.png"))
            write_preview(dict(zip(names, posed)), od.path("folded.png"))
            images.append((f"Thick panels at t = {spec.fold_deg:g}°", "folded.png"))
            folding_strip(thick, od.path("folding.png"))
            images.append(("Folding sequence of the thick panels", "folding.png"))
        if "png" in fmts or "fold" in fmts:
            from fabkit.exporters.animation import write_folding
            frame_ts = np.linspace(lo, hi, max(int(spec.frames), 2))
            write_folding(thick, kin, frame_ts, od.path("folding.gif"),
                          [od.path(f"frames/frame_{k:03d}.fold") for k in range(len(frame_ts))]
                          if "fold" in fmts else None)
            images.append(("Folding animation of the thick panels", "folding.gif"))
            for s in sheets:
                name = f"sheets/layers_{s.index + 1:02d}.png"
                write_preview(s, od.path(name), profile=job.outputs.svg_profile,
                              title=f"layers_{s.index + 1:02d}")
                images.append((f"layers_{s.index + 1:02d}", name))
            from fabkit.exporters.assembly import facet_labels, write_assembly
            folded = dict(zip(names, posed))
            write_assembly(folded, facet_labels(folded), od.path("assembly.png"),
                           od.path("assembly.pdf"),
                           sheets=[*((f"layers_{s.index + 1:02d}", s) for s in sheets),
                                   *((tpl.id, tpl) for tpl in templates)],
                           profile=job.outputs.svg_profile,
                           fold_states=[(f"t = {math.degrees(t):.0f}°",
                                         dict(zip(names, thick.panels(float(t)))))
                                        for t in np.linspace(lo, hi, 4)])
            images.insert(0, ("Assembly: facet ids on the folded panels (assembly.pdf to "
                              "print)", "assembly.png"))
            for tpl in templates:
                if "svg" in fmts or "dxf" in fmts:
                    name = f"sheets/{tpl.id}.png"
                    write_preview(tpl, od.path(name), profile=job.outputs.svg_profile,
                                  title=tpl.id)
                    images.append((f"Membrane template {tpl.id} (facet ids engraved)", name))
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
              **({"path": {"steps": kin.path.n_steps, "stop": kin.path.stop,
                           "message": kin.path.message,
                           "max_fold_deg": float(np.degrees(np.abs(kin.path.fold_angles).max()))}}
                 if simulated else {}),
              "sheets": [{"sheet": s.index + 1, "parts": len(s.parts),
                          "utilisation": s.utilisation} for s in sheets],
              "parts": part_rows}
    return report, images
