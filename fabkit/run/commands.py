"""Sub-commands of ``fabkit`` beyond ``info``: demo, panels, gridshell, origami, run, check.

Each registers itself on the argparse sub-parser and returns an exit code.
Long steps show a rich progress display unless ``--quiet``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from fabkit.errors import FabkitError, InvalidInput

#: Suffixes ``fabkit check`` reads as crease patterns (anything else is a surface).
CREASE_SUFFIXES = (".fold", ".svg", ".cp", ".opx", ".dxf")
#: ``--direction`` (pattern.direction of a job)
DIRECTIONS = ("auto", "longest", "shortest", "dominant_curvature")

__all__ = ["DEMO_JOBS", "register"]

#: The built-in main job: a freeform roof in bent plywood strips, and a Miura-ori
#: shade of thick panels. Sizes chosen so every strip fits a 2440 × 1220 sheet.
DEMO_JOBS: list[dict[str, Any]] = [
    {"name": "roof-panels", "kind": "panels",
     "input": {"builtin": "roof", "resolution": 61,
               "params": {"length": 2200.0, "width": 1500.0, "height": 400.0}},
     "pattern": {"method": "evolution", "width": 140.0, "tolerance": 0.07},
     "panels": {"method": "binormal", "material": "plywood", "thickness": 4.0},
     "sheet": {"size": [2440.0, 1220.0], "margin": 10.0, "spacing": 5.0, "kerf": 0.2}},
    {"name": "miura-shade", "kind": "origami",
     "origami": {"generate": "miura:rows=4,cols=6,a=120,b=100,alpha_deg=70", "thickness": 4.0,
                 "min_angle_deg": 30.0, "fold_deg": 90.0, "frames": 9},
     "sheet": {"size": [1220.0, 610.0], "margin": 10.0, "spacing": 4.0, "kerf": 0.2}},
]


def _jobs_from_dicts(items: list[dict[str, Any]]) -> list[Any]:
    from fabkit.run.jobs import parse_jobs
    return parse_jobs({"jobs": items}, "demo")


@contextlib.contextmanager
def _progress(quiet: bool, total: int | None = None) -> Iterator[Callable[[str], None]]:
    if quiet:
        yield lambda _msg: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
    with Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                  TimeElapsedColumn(), transient=True, console=Console(stderr=True)) as prog:
        task = prog.add_task("starting", total=total)

        def step(msg: str) -> None:
            prog.update(task, description=msg, advance=1)

        yield step


def _out(args: argparse.Namespace, default: str) -> Path:
    """The output folder; its parent folders are created (as ``--help`` says)."""
    out = Path(args.out if args.out is not None else default)
    _make_parents(out)
    return out


def _make_parents(out: Path) -> None:
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInput(f"cannot create the parent folders of {str(out)!r}: "
                           f"{exc.strerror or exc}; choose another --out") from None


def _say(args: argparse.Namespace, text: str) -> None:
    if not args.quiet:
        print(text)  # noqa: T201


def _summarise(args: argparse.Namespace, name: str, out: Path, report: dict[str, Any]) -> None:
    if args.quiet:
        return
    from rich.console import Console
    from rich.table import Table
    t = Table(title=f"{name} → {out}", show_header=False)
    for k, v in report.get("summary", {}).items():
        t.add_row(str(k), f"{v:.4g}" if isinstance(v, float) else str(v))
    t.add_row("files", str(len(report.get("files", []))))
    t.add_row("seconds", f"{report.get('run', {}).get('seconds', 0.0):.1f}")
    Console().print(t)


def _prefixed(step: Callable[[str], None], prefix: str) -> Callable[[str], None]:
    def inner(msg: str) -> None:
        step(f"{prefix}: {msg}")
    return inner


def _cmd_demo(args: argparse.Namespace) -> int:
    from fabkit._util.fileio import OutputDir
    from fabkit.run.pipeline import run_job
    from fabkit.run.report import write_json
    jobs = _jobs_from_dicts(DEMO_JOBS)
    out = _out(args, "demo-out")
    reports = {}
    with OutputDir(out) as od, _progress(args.quiet) as step:
        for job in jobs:
            rep = run_job(job, od.staging / job.name, progress=_prefixed(step, job.name))
            reports[job.name] = rep
        write_json({"jobs": {n: {"summary": r["summary"], "run": r["run"]}
                             for n, r in reports.items()}}, od.path("report.json"))
    for name, rep in reports.items():
        _summarise(args, name, out / name, rep)
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from fabkit.run.batch import run_batch
    from fabkit.run.jobs import load_jobs
    jobs = load_jobs(args.job)
    out = _out(args, "fabkit-out")
    if len(jobs) == 1 and args.scheduler is None:
        return _run_single(args, jobs[0], out / jobs[0].name)
    res = run_batch(jobs, out, workers=args.workers, scheduler=args.scheduler,
                    job_timeout=args.job_timeout,
                    progress=lambda r: _say(args, f"{'ok ' if r['ok'] else 'FAILED'} "
                                                  f"{r['name']}" + ("" if r["ok"] else
                                                                    f": {r['error']}")))
    _say(args, f"{len(res.results) - len(res.failed)} of {len(res.results)} jobs succeeded "
               f"in {res.seconds:.1f} s; see {out / 'batch.json'}")
    if res.failed:
        first = res.failed[0]
        raise InvalidInput(f"{len(res.failed)} job(s) failed; first: {first['name']}: "
                           f"{first['error']}")
    return 0


def _source_args(args: argparse.Namespace) -> dict[str, Any]:
    """``pattern.source`` (a file made absolute) and ``pattern.direction`` from
    ``--source`` / ``--direction``, where given (panels and check)."""
    out: dict[str, Any] = {}
    if args.source is not None:
        spec = args.source
        if spec != "longest" and not spec.startswith("boundary:"):
            spec = str(Path(spec).resolve())
        out["source"] = spec
    if args.direction is not None:
        out["direction"] = args.direction
    return out


def _panels_job(args: argparse.Namespace) -> Any:
    from fabkit.geometry.units import parse_length
    from fabkit.run.jobs import parse_jobs
    src: dict[str, Any] = ({"builtin": args.mesh[8:].split(":")[0]}
                           if args.mesh.startswith("builtin:") else
                           {"mesh": str(Path(args.mesh).resolve())})
    pattern: dict[str, Any] = {"method": args.pattern,
                               "width": parse_length(args.width, "--width"),
                               **_source_args(args)}
    sheet: dict[str, Any] = {"size": list(_sheet(args.sheet)),
                             "kerf": parse_length(args.kerf, "--kerf", allow_zero=True)}
    for key in ("margin", "spacing"):
        if getattr(args, key) is not None:
            sheet[key] = parse_length(getattr(args, key), f"--{key}", allow_zero=True)
    doc = {"name": _safe_name(Path(args.mesh).stem, "panels"), "kind": "panels",
           "units": args.units, "input": src, "pattern": pattern,
           "panels": {"method": args.method, "placement": args.placement,
                      "fill": args.fill, "material": args.material,
                      "thickness": parse_length(args.thickness, "--thickness"),
                      "allow_inadmissible": args.allow_inadmissible},
           "sheet": sheet, "outputs": _outputs(args)}
    return parse_jobs(doc, "command line")[0]


def _safe_name(stem: str, default: str) -> str:
    """A job name made from a file name (the folder is --out here, the name is a label)."""
    import re
    name = re.sub(r"[^A-Za-z0-9_.\-]", "-", stem).lstrip(".-")[:100]
    from fabkit.run.jobs import check_name
    try:
        return check_name(name)
    except ValueError:
        return default


def _sheet(text: str) -> tuple[float, float]:
    from fabkit.geometry.units import parse_size
    return parse_size(text, "--sheet")


def _run_single(args: argparse.Namespace, job: Any, out: Path) -> int:
    """Run one job into ``out`` with a progress display and print its summary."""
    from fabkit.run.pipeline import run_job
    _make_parents(out)
    with _progress(args.quiet) as step:
        rep = run_job(job, out, progress=step)
    _summarise(args, job.name, out, rep)
    for note in rep.get("notes", []):
        _say(args, note)
    return 0


def _cmd_panels(args: argparse.Namespace) -> int:
    job = _panels_job(args)
    return _run_single(args, job, _out(args, f"{job.name}-panels"))


def _gridshell_job(args: argparse.Namespace) -> Any:
    from fabkit.geometry.units import parse_length
    from fabkit.run.jobs import parse_jobs
    src: dict[str, Any] = ({"builtin": args.mesh[8:].split(":")[0]}
                           if args.mesh.startswith("builtin:") else
                           {"mesh": str(Path(args.mesh).resolve())})
    g: dict[str, Any] = {"spacing": parse_length(args.spacing, "--spacing"),
                         "width": parse_length(args.width, "--width"),
                         "thickness": parse_length(args.thickness, "--thickness"),
                         "hole": parse_length(args.hole, "--hole"),
                         "material": args.material, "even": not args.no_even,
                         "allow_inadmissible": args.allow_inadmissible}
    if args.angle_deg is not None:
        g["angle_deg"] = args.angle_deg
    if args.points is not None:
        g["points"] = str(Path(args.points).resolve())
    sheet: dict[str, Any] = {"size": list(_sheet(args.sheet)),
                             "kerf": parse_length(args.kerf, "--kerf", allow_zero=True)}
    doc = {"name": _safe_name(Path(args.mesh).stem, "gridshell"), "kind": "gridshell",
           "units": args.units, "input": src, "gridshell": g, "sheet": sheet,
           "outputs": _outputs(args)}
    return parse_jobs(doc, "command line")[0]


def _cmd_gridshell(args: argparse.Namespace) -> int:
    job = _gridshell_job(args)
    return _run_single(args, job, _out(args, f"{job.name}-gridshell"))


def _origami_job(args: argparse.Namespace) -> Any:
    from fabkit.run.jobs import parse_jobs
    o: dict[str, Any] = {"thickness": args.thickness, "min_angle_deg": args.min_angle_deg,
                         "fold_deg": args.fold_deg, "method": args.thick_method,
                         "scale": args.scale}
    if args.generate:
        o["generate"] = args.generate
        name = args.generate.split(":")[0]
    elif args.file:
        o["file"] = str(Path(args.file).resolve())
        o["generate"] = None
        name = Path(args.file).stem
    else:
        raise InvalidInput("give a crease-pattern FILE (.fold, .svg, .cp, .opx or .dxf) or "
                           "--generate NAME:...")
    from fabkit.geometry.units import parse_length
    doc: dict[str, Any] = {"name": _safe_name(name, "origami"), "kind": "origami",
                           "units": args.units, "origami": o,
                           "sheet": {"size": list(_sheet(args.sheet)),
                                     "kerf": parse_length(args.kerf, "--kerf", allow_zero=True)},
                           "outputs": _outputs(args)}
    return parse_jobs(doc, "command line")[0]


def _cmd_origami(args: argparse.Namespace) -> int:
    job = _origami_job(args)
    return _run_single(args, job, _out(args, f"{job.name}-origami"))


def _cmd_check(args: argparse.Namespace) -> int:
    """Admissibility and validity only: no files."""
    target = args.target
    data: dict[str, Any]
    if target.lower().endswith(CREASE_SUFFIXES) or target.startswith("generate:"):
        from fabkit import origami
        from fabkit.run.origami import conditions_dict
        from fabkit.run.pipeline import crease_from_spec
        cm = (crease_from_spec(target[9:], require_sizes=False)
              if target.startswith("generate:")
              else origami.load(target))
        rep = cm.conditions()
        data = {"crease_mesh": repr(cm), **conditions_dict(rep)}
        ok = bool(rep.ok)
    else:
        data, ok = _check_surface(args)
    from fabkit._util.jsonable import to_jsonable
    if args.json:
        print(json.dumps(to_jsonable(data), indent=2, default=str))  # noqa: T201
    elif not args.quiet:
        _check_table(data, ok)
    return 0 if ok else 3


def _check_surface(args: argparse.Namespace) -> tuple[dict[str, Any], bool]:
    """The verdict ``fabkit panels`` would give: the same pattern and panels (no files),
    each panel judged by its own surface (paper 1, §4) and, with ``--thickness``, by
    bending, in-plane bending, shear and their combination."""
    from fabkit.geometry.units import mm_per, parse_length
    from fabkit.run.design import design_panels, panels_rho_min
    from fabkit.run.jobs import parse_jobs
    from fabkit.strips.mechanics import admissibility_table, width_for
    if args.width is None:
        raise InvalidInput("check of a surface needs --width (the panel width: model units, "
                           "or with a unit such as 1.2m), e.g. --width 140")
    scale = mm_per(args.units)
    try:  # a bare number is in model units (as before); '1.2m', '30 cm' as written
        width_mm = float(args.width) * scale
    except ValueError:
        width_mm = parse_length(args.width, "--width")
    src: dict[str, Any] = ({"builtin": args.target[8:].split(":")[0]}
                           if args.target.startswith("builtin:") else
                           {"mesh": str(Path(args.target).resolve())})
    res = args.target.split(":")[2] if args.target.count(":") >= 2 and \
        args.target.startswith("builtin:") else None
    if res is not None:
        try:
            src["resolution"] = int(res)
        except ValueError:
            raise InvalidInput(f"builtin resolution must be an integer, got {res!r} in "
                               f"{args.target!r}") from None
    pattern: dict[str, Any] = {"method": args.pattern, "width": width_mm,
                               **_source_args(args)}
    thickness = parse_length(args.thickness, "--thickness")
    doc = {"name": _safe_name(Path(args.target).stem, "check"), "kind": "panels",
           "units": args.units, "input": src, "pattern": pattern,
           "panels": {"method": args.method, "material": args.material,
                      "thickness": thickness}, "outputs": {"formats": ["dxf"]}}
    job = parse_jobs(doc, "command line")[0]
    from fabkit.run.pipeline import surface_of
    model = surface_of(job)
    summ = model.curvature().summary(exclude_boundary=True)
    data: dict[str, Any] = {
        "surface": model.name, "units": model.units, "width": width_mm / scale,
        "thickness_mm": thickness, "material": args.material, "method": args.method,
        "pattern": args.pattern,
        "surface_rho_min": summ.to_dict()["rho_min"],
        "surface_admissible_width": float(width_for(summ.rho_min, args.material))}
    try:
        design = design_panels(job)
    except FabkitError as exc:
        # no panels at this width: the design surface alone can still say "no"
        surf = admissibility_table([{"id": model.name, "width": width_mm / scale,
                                     "abs_gaussian_max": summ.abs_gaussian_max}],
                                   args.material, units=model.units)
        if surf.all_admissible:
            raise
        data.update(rho_min=data["surface_rho_min"],
                    admissible_width=data["surface_admissible_width"],
                    table=surf.to_dict()["rows"],
                    note=f"no panels could be made ({' '.join(str(exc).split())[:160]}); "
                         "the design surface alone is not admissible")
        data["rho_min"] = data["surface_rho_min"]
        return data, False
    table = admissibility_table(design.strips, args.material, thickness=thickness,
                                units="mm")
    rho_p = panels_rho_min(design.strips)
    data.update(panels=len(design.strips),
                rho_min=None if math.isinf(rho_p) else rho_p / scale,
                admissible_width=None if math.isinf(rho_p)
                else float(width_for(rho_p, args.material)) / scale,
                table=[_row(r, scale) for r in table.to_dict()["rows"]])
    if args.pattern == "level-set":
        data["note"] = ("level-set curves are not geodesics: their in-plane (strong-axis) "
                        "bending is part of the check")
    return data, table.all_admissible


def _row(row: dict[str, Any], scale: float) -> dict[str, Any]:
    """One admissibility row for ``check``: lengths in model units, stresses in N/mm²."""
    chk = row.get("check") or {}
    util = chk.get("utilisation") or {}

    def len_(v: Any) -> Any:
        return None if v is None else float(v) / scale

    return {"id": row["id"], "width": len_(row["width"]),
            "rho_min": len_(row["rho_min"]), "admissible_width": len_(row["admissible_width"]),
            **{f"util_{k}": float(v) for k, v in util.items()},
            "admissible": row["admissible"], "verdict": row["verdict"]}


def _check_table(data: dict[str, Any], ok: bool) -> None:
    from rich.console import Console
    from rich.table import Table
    con = Console()
    t = Table(title=f"{data.get('surface', data.get('crease_mesh', ''))}: "
                    f"{'admissible' if ok else 'NOT admissible'}", show_header=False)
    for k, v in data.items():
        if k == "table" or isinstance(v, list | dict):
            continue
        t.add_row(k, f"{v:.6g}" if isinstance(v, float) else str(v))
    for k in ("kinds",):
        if isinstance(data.get(k), dict):
            t.add_row(k, ", ".join(f"{a}: {b}" for a, b in data[k].items()))
    con.print(t)
    rows = data.get("table") or []
    if rows:
        tt = Table(title="per panel")
        for c in rows[0]:
            tt.add_column(str(c))
        for r in rows:
            tt.add_row(*(f"{v:.4g}" if isinstance(v, float) else str(v) for v in r.values()))
        con.print(tt)
    for v in data.get("violations") or []:
        con.print(f"violation: {v}")


def register(sub: Any, common: Callable[..., None]) -> None:
    """Add the sub-commands to ``sub`` (an argparse sub-parsers action)."""
    d = sub.add_parser("demo", help="the main job on built-in examples (no arguments needed)")
    common(d, out_default="demo-out")
    d.set_defaults(func=_cmd_demo)

    r = sub.add_parser("run", help="run a job file (TOML), or a batch (several jobs / a folder)")
    r.add_argument("job", help="job file or folder of job files")
    r.add_argument("--workers", type=int, default=2,
                   help="local worker processes of a batch (default: %(default)s)")
    r.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the batch on a Dask distributed scheduler (tcp://host:port) "
                        "instead of local processes (default: none)")
    r.add_argument("--job-timeout", type=float, default=None, metavar="SECONDS",
                   dest="job_timeout",
                   help="a batch job running longer fails (the others go on; default: none)")
    common(r, out_default="fabkit-out, one sub-folder per job")
    r.set_defaults(func=_cmd_run)

    p = sub.add_parser("panels", help="strip panels along geodesics of a mesh, with cut files")
    p.add_argument("mesh", help="mesh (OBJ, STL, PLY, OFF, GLB), CAD surface (STEP, IGES, "
                                "BREP, 3dm) or builtin:NAME (see fabkit list surfaces)")
    p.add_argument("--width", required=True,
                   help="panel width: mm, or with a unit (1.2m, 30cm), whatever --units is; "
                        "required")
    p.add_argument("--method", choices=["binormal", "tangent-developable"], default="binormal",
                   help="panel surface (paper 1, §3) (default: %(default)s)")
    p.add_argument("--placement", choices=["tangent", "secant", "fit"], default=None,
                   help="tangent-developable panels: touching the surface along their "
                        "curve, offset to cut it (about half the deviation), or fit: "
                        "secant, then all panels fitted to the surface together "
                        "(default: secant)")
    p.add_argument("--fill", choices=["binormal", "none"], default="binormal",
                   help="tangent-developable panels: stretches of their curves where the "
                        "conjugate rulings run near-asymptotic get binormal panels (checked "
                        "by §4; ones the material does not take are left out), or stay bare "
                        "(default: %(default)s)")
    p.add_argument("--pattern", choices=["evolution", "parallel-transport", "level-set",
                                         "segmented"],
                   default="evolution", help="geodesic pattern; segmented: patches cut along "
                                             "the evolution's breakpoint paths, one family "
                                             "each (default: %(default)s)")
    p.add_argument("--material", default="plywood",
                   help="panel material, for the strain check (default: %(default)s; "
                        "see fabkit list materials)")
    p.add_argument("--thickness", default="6",
                   help="panel thickness: mm unless a unit is given (4, '4 mm', 0.25in) "
                        "(default: %(default)s mm)")
    p.add_argument("--margin", default=None,
                   help="sheet margin: mm unless a unit is given (default: 10 mm)")
    p.add_argument("--spacing", default=None,
                   help="gap between parts on a sheet: mm unless a unit is given "
                        "(default: 5 mm)")
    p.add_argument("--source", default=None, metavar="CURVE",
                   help="source curve of evolution / locus of parallel transport: a polyline "
                        "file (x y z rows, model units), boundary:N (boundary loop N, longest "
                        "first) or longest (the longest side of the boundary) (default: the "
                        "geodesic through the centre)")
    p.add_argument("--direction", default=None, choices=DIRECTIONS,
                   help="evolution without --source: the direction of its source geodesic "
                        "through the centre; auto: the longest axis, and for "
                        "tangent-developable panels also the direction the surface is most "
                        "curved in, the better panels kept (default: auto)")
    p.add_argument("--allow-inadmissible", action="store_true",
                   help="write panels that exceed the material's strain limit (default: off)")
    _workshop(p, "2440x1220")
    common(p, out_default="NAME-panels, NAME the mesh file's stem")
    p.set_defaults(func=_cmd_panels)

    g = sub.add_parser("gridshell", help="two families of geodesic planks with bolt holes at "
                                         "their crossings, as cut files")
    g.add_argument("mesh", help="mesh (OBJ, STL, PLY, OFF, GLB), CAD surface (STEP, IGES, "
                                "BREP, 3dm) or builtin:NAME (see fabkit list surfaces)")
    g.add_argument("--spacing", required=True,
                   help="distance between neighbouring planks of a family: mm, or with a "
                        "unit (0.3m), whatever --units is; required")
    g.add_argument("--angle-deg", type=float, default=None, dest="angle_deg",
                   help="crossing angle of the two families at the centre, degrees, 10..170 "
                        "(default: 90°; not with --points)")
    g.add_argument("--points", default=None, metavar="FILE",
                   help="planks between chosen points instead of a crossing angle: a text "
                        "file, one plank a row 'family x0 y0 z0 x1 y1 z1' (family A or B, "
                        "model units, commas or spaces, # comments) (default: none, planks "
                        "cross at --angle-deg)")
    g.add_argument("--width", default="60",
                   help="plank width: mm unless a unit is given (default: %(default)s mm)")
    g.add_argument("--thickness", default="6",
                   help="plank thickness: mm unless a unit is given (default: %(default)s mm)")
    g.add_argument("--hole", default="10",
                   help="bolt-hole diameter: mm unless a unit is given (default: %(default)s mm)")
    g.add_argument("--material", default="plywood",
                   help="plank material, for the bending, torsion and strain check (default: "
                        "%(default)s; see fabkit list materials)")
    g.add_argument("--no-even", action="store_true", dest="no_even",
                   help="start every plank one spacing from the last along the transported "
                        "direction, without fitting it to the spacing (default: fitted)")
    g.add_argument("--allow-inadmissible", action="store_true",
                   help="write planks that exceed the material's limits (default: off)")
    _workshop(g, "2440x1220")
    common(g, out_default="NAME-gridshell, NAME the mesh file's stem")
    g.set_defaults(func=_cmd_gridshell)

    o = sub.add_parser("origami", help="thick rigid-origami panels from a crease pattern")
    o.add_argument("file", nargs="?", help="crease pattern (.fold, Origami Simulator .svg, "
                   "ORIPA .cp/.opx, or .dxf by layer or colour)")
    o.add_argument("--generate", default=None, metavar="NAME:KEY=VAL,...",
                   help="generate the crease pattern instead of reading FILE, e.g. "
                        "miura:rows=4,cols=6,a=120,b=100,alpha_deg=70 (lengths in --units, "
                        "*_deg in degrees, lists as 100/60/80; see fabkit list generators) "
                        "(default: none)")
    o.add_argument("--thickness", type=float, default=4.0,
                   help="panel thickness in mm (default: %(default)s mm)")
    o.add_argument("--min-angle-deg", type=float, default=20.0, dest="min_angle_deg",
                   help="smallest dihedral angle δ the thick panels must reach, in degrees; "
                        "sets the offset t·cot(δ/2) (default: %(default)s°)")
    o.add_argument("--fold-deg", type=float, default=90.0, dest="fold_deg",
                   help="fold state t of folded.step, in degrees, 0 developed .. 180 "
                        "flat-folded (default: %(default)s°)")
    o.add_argument("--method", dest="thick_method", choices=["two-layer", "tapered"],
                   default="two-layer", help="thickening (paper 2, §6) (default: %(default)s)")
    o.add_argument("--scale", type=float, default=1.0,
                   help="multiply the coordinates as read by this, then --units says what a "
                        "unit is (e.g. 500 for a unit-square FOLD meant as a 500 mm sheet) "
                        "(default: %(default)s)")
    _workshop(o, "1220x610")
    common(o, out_default="NAME-origami, NAME the file's stem or the generator")
    o.set_defaults(func=_cmd_origami)

    c = sub.add_parser("check", help="admissibility / validity report only (no files)")
    c.add_argument("target", help="mesh file, builtin:NAME, crease pattern, or generate:SPEC")
    c.add_argument("--width", default=None,
                   help="panel width: a number in model units (--units), or with a unit "
                        "(1.2m, 30cm); required for a surface (no default)")
    c.add_argument("--material", default="plywood",
                   help="panel material (default: %(default)s; see fabkit list materials)")
    c.add_argument("--thickness", default="6",
                   help="panel thickness: mm unless a unit is given, as for panels "
                        "(default: %(default)s mm)")
    c.add_argument("--method", choices=["binormal", "tangent-developable"], default="binormal",
                   help="panel surface, as for panels (default: %(default)s)")
    c.add_argument("--pattern", choices=["evolution", "parallel-transport", "level-set"],
                   default="evolution", help="geodesic pattern, as for panels "
                                             "(default: %(default)s)")
    c.add_argument("--source", default=None, metavar="CURVE",
                   help="source curve of the pattern, as for panels (default: the geodesic "
                        "through the centre)")
    c.add_argument("--direction", default=None, choices=DIRECTIONS,
                   help="direction of the evolution's source, as for panels (default: auto)")
    c.add_argument("--units", default="mm", choices=["mm", "cm", "m", "in"],
                   help="length unit of the model (default: %(default)s)")
    c.add_argument("--json", action="store_true", help="print JSON instead of a table")
    common(c, out=False)
    c.set_defaults(func=_cmd_check)

    from fabkit.run.listing import TOPICS, cmd_list
    lst = sub.add_parser("list", help="materials, built-in surfaces, generators, SVG profiles "
                                      "or output formats, with their parameters")
    lst.add_argument("topic", choices=list(TOPICS), help="what to list")
    lst.add_argument("--json", action="store_true", help="print JSON instead of a table")
    common(lst, out=False)
    lst.set_defaults(func=cmd_list)


def _workshop(p: argparse.ArgumentParser, sheet: str) -> None:
    """The options every cut-file command shares."""
    from fabkit.run.formats import DEFAULT_FORMATS, FORMATS
    p.add_argument("--sheet", default=sheet, metavar="WxH",
                   help="stock sheet WIDTHxHEIGHT, mm unless a unit is given (2.44mx1.22m) "
                        "(default: %(default)s mm)")
    p.add_argument("--kerf", default="0",
                   help="laser kerf, mm unless a unit is given; outlines are offset by half "
                        "of it, so do not compensate again in the laser software "
                        "(default: %(default)s mm)")
    p.add_argument("--units", default="mm", choices=["mm", "cm", "m", "in"],
                   help="what one unit of the model (mesh, crease pattern after --scale, "
                        "generator lengths) is; workshop lengths are mm unless written with "
                        "a unit, and cut files are always mm (default: %(default)s)")
    p.add_argument("--svg-profile", default="lightburn", dest="svg_profile",
                   help="SVG colours and strokes for a laser (default: %(default)s; see "
                        "fabkit list profiles)")
    p.add_argument("--formats", default=",".join(DEFAULT_FORMATS),
                   help=f"comma-separated outputs among {', '.join(FORMATS)} "
                        "(default: %(default)s)")


def _outputs(args: argparse.Namespace) -> dict[str, Any]:
    from fabkit.exporters.profiles import PROFILES
    if args.svg_profile not in PROFILES:
        raise InvalidInput(f"--svg-profile {args.svg_profile!r} is unknown; known: "
                           f"{', '.join(PROFILES)}")
    return {"formats": [f.strip() for f in args.formats.split(",") if f.strip()],
            "svg_profile": args.svg_profile}

if __name__ == "__main__":  # pragma: no cover
    sys.exit(0)
