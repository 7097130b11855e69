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
from fabkit.errors import InvalidInput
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


#: warning categories Python shows only to developers (unclosed files of an import the
#: user's Ctrl-C interrupted, deprecations inside the libraries): not the user's to read
_HIDDEN = (ResourceWarning, DeprecationWarning, PendingDeprecationWarning, ImportWarning)


def run_job(job: Job, out: str | Path, progress: Progress | None = None) -> dict[str, Any]:
    """Run one job into ``out`` (replaced only when the run succeeds); return its report."""
    import warnings

    from fabkit.settings import check_output_size
    stages = _Stages(progress)
    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for quiet in _HIDDEN:  # what Python hides by default stays hidden
                warnings.simplefilter("ignore", quiet)
            with OutputDir(out, claims=OUTPUT_NAMES) as od:
                report, images = _kind_runner(job.kind)(job, od, stages)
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


_Runner = Callable[[Job, OutputDir, _Stages], tuple[dict[str, Any], list[Any]]]


def _kind_runner(kind: str) -> _Runner:
    """The pipeline of a job kind (each in its own module of :mod:`fabkit.run`)."""
    if kind == "panels":
        from fabkit.run.panels import run_panels
        return run_panels
    if kind == "gridshell":
        from fabkit.run.gridshell import run_gridshell
        return run_gridshell
    from fabkit.run.origami import run_origami
    return run_origami
