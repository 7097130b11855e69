"""The panel design of a job: surface → pattern → strip panels, without any files.

``fabkit panels`` (:mod:`fabkit.run.pipeline`) and ``fabkit check`` both call
:func:`design_panels`, so ``check`` judges the very panels ``panels`` would cut
(paper 1, §4 asks for the Gaussian curvature of the *panel* surfaces, not of the
design surface: a binormal panel has K = −τ_g² along its curve, which on a
near-cylindrical surface is far larger than the surface's own |K|).

``panels.width_from_material`` takes its width from the panels as well:
``d = 2 ρ_min C`` with ``ρ_min`` the smallest ``1/√|K|max`` over the panels built at
the current width, repeated until the panels built at ``d`` are admissible by width
(at most :data:`WIDTH_ROUNDS` rounds; the design surface's ρ_min only gives the
first guess).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fabkit import settings as _limits
from fabkit.errors import GeometryError, InvalidInput, LimitExceeded
from fabkit.run.jobs import Job
from fabkit.settings import check_count

__all__ = ["WIDTH_ROUNDS", "PanelDesign", "design_panels", "panels_rho_min"]

#: Most rounds of ``width_from_material`` (pattern + panels rebuilt at each new width).
WIDTH_ROUNDS = 4

#: Tangent-developable panels on an evolution with no source given are also tried on a
#: pattern grown along the direction the surface is most curved in
#: (:func:`fabkit.patterns.curves.dominant_curvature`) when it lies at least this many
#: degrees from the longest axis (the default source); the panels that leave the
#: surface and open or overlap their seams least are kept (:func:`_panel_score`), so
#: the try costs time, never quality. On libigl's roof at 2.5 m (90° from the longest
#: axis) the largest deviation fell 117 → 78 mm, the largest seam gap 28 → 9.0 mm.
DIRECTION_MIN_ANGLE = 20.0


@dataclass
class PanelDesign:
    """What :func:`design_panels` made (lengths in mm).

    Attributes
    ----------
    model : Surface
        The design surface as read, in the model's unit.
    surface : Surface
        The surface the panels lie on, in mm (refined when the width needed it).
    unrefined : Surface
        The surface in mm before refinement.
    refinement : Refinement
    pattern : Pattern
    strips : list of Strip
        Panels after clipping and screening.
    dropped : list of dict
        Pieces left out, with the reason and area (mm²).
    notes : list of str
    width : float
        Panel width used (mm).
    widths_tried : list of float
        The widths of the ``width_from_material`` rounds (mm), first to last.
    segmentation : Segmentation or None
        The patches of pattern method ``segmented`` (paper 1 §2.2).
    """

    model: Any
    surface: Any
    unrefined: Any
    refinement: Any
    pattern: Any
    strips: list[Any]
    dropped: list[dict[str, Any]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    width: float = 0.0
    widths_tried: list[float] = field(default_factory=list)
    segmentation: Any = None


def panels_rho_min(strips: list[Any]) -> float:
    """Smallest radius of Gaussian curvature ``1/√|K|max`` over the panels' own surfaces
    (per panel from :func:`fabkit.strips.mechanics.strip_mechanics`; ``inf`` if all are
    flat)."""
    from fabkit.strips.mechanics import strip_mechanics
    kmax = max((strip_mechanics(s).abs_gaussian_max for s in strips), default=0.0)
    return math.inf if kmax <= 0 else 1.0 / math.sqrt(kmax)


@contextlib.contextmanager
def _no_stage(name: str) -> Iterator[None]:
    yield


def design_panels(job: Job, stage: Callable[[str], Any] | None = None) -> PanelDesign:
    """Surface, pattern and strip panels of a panels ``job`` (no files written).

    Parameters
    ----------
    job : Job
        A ``kind = "panels"`` job.
    stage : callable, optional
        ``stage(name)`` returning a context manager (the pipeline's timing of stages).

    Returns
    -------
    PanelDesign

    Raises
    ------
    GeometryError
        No panel could be made at the width.
    InvalidInput
        Too many curves, faces or panels.
    """
    from fabkit.run.pipeline import surface_in_mm
    from fabkit.strips.mechanics import get_material, width_for

    st: Callable[[str], Any] = stage if stage is not None else _no_stage
    material = get_material(job.panels.material)
    with st("surface"):
        model, surface = surface_in_mm(job)
    width = float(job.pattern.width)
    if not job.panels.width_from_material:
        return _design_at(job, model, surface, width, st)
    # first guess from the design surface, then from the panels themselves
    rho = surface.curvature().summary(exclude_boundary=True).rho_min
    if math.isfinite(rho):
        width = float(width_for(rho, material))
    tried: list[float] = []
    design = None
    for _ in range(WIDTH_ROUNDS):
        tried.append(width)
        design = _design_at(job, model, surface, width, st)
        rho_p = panels_rho_min(design.strips)
        if not math.isfinite(rho_p):
            break
        w_panels = float(width_for(rho_p, material))
        widest = max(float(np.max(s.widths)) for s in design.strips)
        if widest <= w_panels * (1.0 + 1e-9):
            break
        # the panels' |K| grows towards their edges: ask for the width the worst panel
        # allows, scaled by how much wider its widest ruling is than the nominal width
        width = w_panels * width / widest
    assert design is not None
    design.widths_tried = tried
    if len(tried) > 1 or math.isfinite(rho):
        design.notes.append(
            "width from the material: " + " → ".join(f"{w:.4g}" for w in tried)
            + " mm (2 ρ_min C with ρ_min of the panels themselves)")
    return design


def _check_curve_estimate(surface: Any, width: float, max_curves: int) -> None:
    """Refuse a width that surely makes more than ``max_curves`` curves, before the mesh
    is refined for it or any curve is traced.

    Curves ``width`` apart cover the area A; none is longer than about π times the
    diagonal D (half way round a cylinder of diameter D), so at least A / (w·π·D) curves
    are needed: a lower bound, so nothing the pattern could do in fewer is refused.
    """
    est = float(surface.area) / (width * math.pi * max(float(surface.diagonal), 1e-300))
    if est > max_curves:
        raise LimitExceeded(f"pattern.width {width:g} mm on a surface {surface.diagonal:.4g} mm "
                            f"across needs at least {est:.3g} curves, more than "
                            f"pattern.max_curves={max_curves}; give a larger width (check "
                            "the units)")


def _design_at(job: Job, model: Any, surface: Any, width: float,
               st: Callable[[str], Any]) -> PanelDesign:
    """Refine, pattern and panels at one width (mm)."""
    from fabkit import patterns
    from fabkit.geometry.refine import refine_for_width
    from fabkit.geometry.units import mm_per
    from fabkit.patterns.coverage import _solve, evolve_covering, source_curve
    from fabkit.strips.methods import strips_from_pattern
    from fabkit.strips.snap import snap_strips
    from fabkit.strips.trim import clip_to_boundary, screen, strip_area
    scale = mm_per(job.units)
    notes: list[str] = []
    unrefined = surface
    # A tangent-developable panel lies on every other curve and reaches to the curves
    # on either side (paper 1, Fig. 10): it spans two curve spacings, so for panels of
    # the width asked the curves are laid half of it apart.
    tdev = job.panels.method == "tangent-developable"
    spacing = width / 2 if tdev else width
    if tdev:
        notes.append(f"tangent-developable panels span two curve spacings: the curves are "
                     f"{spacing:.4g} mm apart for panels {width:.4g} mm wide")
    _check_curve_estimate(surface, spacing, job.pattern.max_curves)
    with st("refine"):
        surface, refinement = refine_for_width(surface, spacing,
                                               max_faces=_limits.limits.max_faces)
    tau = job.pattern.tolerance
    segmented: list[Any] = []  # the Segmentation of method "segmented"

    def make_pattern(surface: Any, direction: str | None = None) -> Any:
        src = None
        if job.pattern.source:
            role = "locus" if job.pattern.method == "parallel-transport" else "evolution"
            src = source_curve(surface, job.pattern.source, width=spacing, tolerance=tau,
                               scale=scale, base=Path(job.base_dir), role=role)
        elif direction is not None:
            src = patterns.default_source(surface, direction=direction)
        if job.pattern.method == "evolution":
            return evolve_covering(surface, spacing, tolerance=tau, source=src,
                                   target=job.pattern.coverage,
                                   max_curves=job.pattern.max_curves, alternate=tdev)
        if job.pattern.method == "segmented":
            from fabkit.patterns.segmentation import segment
            seg = _solve(lambda: segment(surface, width=spacing, tolerance=tau, source=src),
                         surface)
            segmented.append(seg)
            return seg.as_pattern(surface)
        if job.pattern.method == "parallel-transport":
            locus = src if src is not None else patterns.default_source(surface,
                                                                         direction="shortest")
            return _solve(lambda: patterns.parallel_transport(surface, curve=locus,
                                                              width=spacing), surface)
        from fabkit.patterns.levelset import level_set
        return _solve(lambda: level_set(surface, width=spacing, tolerance=tau), surface)

    fixed = None if job.pattern.direction == "auto" else job.pattern.direction
    with st("pattern"):
        try:
            pat = make_pattern(surface, fixed)
            if refinement.rounds:
                notes.append(refinement.line(surface.name, "mm"))
        except GeometryError as exc:
            if not refinement.rounds:
                raise
            # the distance solver can fail on the subdivided mesh where it holds on the
            # input (signed heat on a regular refined grid): keep the input mesh, say so
            surface = unrefined
            pat = make_pattern(surface, fixed)
            notes.append(f"the refined mesh was not used ({str(exc)[:120]}); the pattern is "
                         f"on the input mesh of {surface.n_faces} faces")
        if len(pat.curves) > job.pattern.max_curves:
            raise InvalidInput(f"pattern.max_curves: the pattern has {len(pat.curves)} curves, "
                               f"more than {job.pattern.max_curves}; use a larger width")
    alt, lead = None, None
    if tdev and job.pattern.method == "evolution" and not job.pattern.source and not fixed:
        lead = _curvature_lead(surface)
        if lead is not None:
            with st("pattern (curvature direction)"):
                try:
                    alt = make_pattern(surface, "dominant_curvature")
                except (GeometryError, InvalidInput):
                    alt = None      # the default pattern stands
            if alt is not None and len(alt.curves) > job.pattern.max_curves:
                alt = None

    def finish(raw: list[Any]) -> tuple[list[Any], list[dict[str, Any]]]:
        """The panels as the user gets them: onto the exact NURBS of a CAD surface,
        clipped at the boundary, pieces too short to be panels merged or left out."""
        raw = snap_strips(raw, surface)
        gone: list[dict[str, Any]] = []
        clipped = []
        for piece in raw:
            c, _ = clip_to_boundary(piece, surface)
            if c is None:
                gone.append({"id": piece.id, "action": "left out", "into": None,
                             "reason": "lies beyond the surface boundary",
                             "area": strip_area(piece)})
                continue
            clipped.append(c)
        kept, more = screen(clipped, surface, min_length=0.25 * width)
        # extend_ends (flat continuations to the boundary curve) is off: on the corpus
        # it produced self-intersecting outlines (S1 / S15); see the issue note
        return kept, gone + more

    with st("strips"):
        kw = ({"placement": job.panels.placement,
               "fill": None if job.panels.fill == "none" else job.panels.fill}
              if job.panels.method == "tangent-developable" else {})
        raw = strips_from_pattern(surface, pat, width, method=job.panels.method, **kw)
        if job.panels.method == "binormal":
            # filler curves of the coverage continuation carry their own (narrower) width
            from fabkit.strips import binormal
            for i, piece in enumerate(raw):
                ci = piece.meta.get("curve_index")
                pw = pat.curves[ci].meta.get("panel_width") if isinstance(ci, int) else None
                if pw and piece.curve is not None:
                    nb = binormal(surface, piece.curve, float(pw), id=piece.id)
                    nb.meta.update(curve_index=ci, piece=piece.meta.get("piece"), filler=True)
                    raw[i] = nb
        strips, dropped = finish(raw)
        if alt is not None and lead is not None:
            try:
                raw_alt = strips_from_pattern(surface, alt, width, method=job.panels.method,
                                              **kw)
            except GeometryError:
                raw_alt = []
            strips_alt, dropped_alt = finish(raw_alt) if raw_alt else ([], [])
            if strips_alt:
                # compared as the user gets them: a piece beyond the boundary or too
                # short, left out by finish(), made a seam gap of 14 % of the width in
                # the comparison where the kept panels had 1.07 % (igloo at 100 mm)
                inf = (math.inf,) * 3
                a = _panel_score(strips, surface, width) if strips else inf
                b = _panel_score(strips_alt, surface, width)
                keep = max(b) < max(a)
                if keep:
                    pat, raw, strips, dropped = alt, raw_alt, strips_alt, dropped_alt
                notes.append(_direction_note(lead, a, b, keep))
        fit = raw[0].meta.get("placement", {}).get("fit") if raw else None
        if fit:
            notes.append(_fit_note(fit))
        filled = [p for p in raw if p.meta.get("fill")]
        if filled:
            length = sum(float(p.arc_length[-1]) for p in filled)
            notes.append(f"{len(filled)} binormal panel(s) ({length / 1000:.3g} m of curve) "
                         "fill the stretches where the conjugate rulings of the "
                         "tangent-developable panels run near-asymptotic or fold "
                         f"({', '.join(p.id for p in filled[:8])}"
                         f"{' …' if len(filled) > 8 else ''}); panels.fill = 'none' "
                         "leaves them bare")
        if not strips:
            raise GeometryError(f"no strip of width {width:g} mm could be made on "
                                f"{surface.name!r}; every piece is shorter than its minimum. "
                                "Give a smaller width or another source (--source)")
        check_count("panels", len(strips), _limits.limits.max_panels)
    return PanelDesign(model=model, surface=surface, unrefined=unrefined,
                       refinement=refinement, pattern=pat, strips=strips, dropped=dropped,
                       notes=notes, width=width, widths_tried=[width],
                       segmentation=segmented[-1] if segmented else None)


def _curvature_lead(surface: Any) -> tuple[float, float] | None:
    """The surface's dominant curvature direction as (degrees from the longest axis,
    anisotropy) when it is far enough from that axis to give another pattern
    (``DIRECTION_MIN_ANGLE``), else None."""
    from fabkit.patterns.curves import _dominant
    d, aniso, axis = _dominant(surface)
    angle = math.degrees(math.acos(min(1.0, abs(float(d @ axis)))))
    return (angle, aniso) if angle >= DIRECTION_MIN_ANGLE else None


def _panel_score(strips: list[Any], surface: Any, width: float) -> tuple[float, float, float]:
    """The worst panel's largest deviation from the surface as a share of its own
    (median) width, and the largest seam gap and overlap as shares of ``width``."""
    from fabkit.strips.strip import evaluate
    ev = evaluate(strips, surface)
    dev = max((p.deviation_max / max(float(np.median(t.widths)), 1e-300)
               for p, t in zip(ev.panels, strips)), default=0.0)
    return dev, ev.max_gap / width, ev.max_overlap / width


def _direction_note(lead: tuple[float, float], a: tuple[float, float, float],
                    b: tuple[float, float, float], keep: bool) -> str:
    """What the try of the dominant curvature direction gave (shares in %)."""
    def figs(x: tuple[float, float, float]) -> str:
        return (f"worst deviation {100 * x[0]:.3g} %, largest seam gap {100 * x[1]:.3g} %, "
                f"overlap {100 * x[2]:.3g} %")
    return (f"pattern direction: the surface is most curved {lead[0]:.0f}° from its longest "
            f"axis (anisotropy {lead[1]:.3g}); panels on curves grown along it: {figs(b)}; "
            f"from the longest axis: {figs(a)}; the "
            f"{'curvature direction' if keep else 'longest axis'} is kept (the lower worst "
            "share; --direction or --source fixes it)")


def _fit_note(fit: dict[str, Any]) -> str:
    """What ``placement = "fit"`` did (fabkit.strips.fit), in mm."""
    from fabkit.strips.fit import DEVIATION_SLACK
    a, b = fit["figures"]["start"], fit["figures"]["fitted"]
    figs = ", ".join(f"{name} {a[k]:.3g} → {b[k]:.3g} mm" for name, k in (
        ("largest deviation", "deviation_max"), ("gap", "max_gap"),
        ("overlap", "max_overlap")))
    if fit["taken"]:
        return f"placement fit: the panels fitted to the surface together ({figs})"
    return (f"placement fit: not taken, the secant panels are kept (fitted: {figs}; the fit "
            f"is taken when it lowers these together and the deviation rises by at most "
            f"{100 * DEVIATION_SLACK:.3g} %)")
