"""Patterns of geodesics on freeform surfaces (paper 1, §2.1–2.2; Pottmann et al. 2010).

Neighbouring geodesics drift apart or together as the Jacobi equation w'' + K·w = 0
says, so a pattern of constant width exists only where the Gaussian curvature K is
zero. Two ways of controlling the compromise are implemented:

* :func:`parallel_transport` (§2.1, Figs. 3–4): sample a user curve at a spacing,
  parallel-transport a vector along it, and shoot the geodesic through every sample
  in ±V_i. The extremal distance between neighbours then sits near the chosen curve
  (a maximum where K > 0, a minimum where K < 0); it is measured and reported.
* :func:`evolve` (§2.2, Fig. 5): from a source curve, each next curve approximates the
  level set d = ±w of its predecessor's signed geodesic distance (signed heat
  method). A geodesic is fitted to that level set (start point and launch angle, by
  ``scipy.optimize``); where |d − w| leaves the tolerance band the curve gets a
  **breakpoint** and continues as a new geodesic piece started tangent to the level
  set, so curves are piecewise geodesic. Breakpoint paths connect corresponding
  breakpoints of successive curves (Fig. 5, red). Where a level set splits (the surface
  narrows, a corner), every component long enough is followed: the curves of one step
  form a *row* (``params["rows"]``); a closed level set gives a closed curve.

Every pattern carries its metrics (:func:`pattern_metrics`): width min / mean / max per
strip, deviation from the asked width, the covered share of the surface and the
uncovered gaps. A :class:`Pattern` is a frozen value that saves to and loads from
JSON, keeping face ids and barycentrics.

The code lives in modules by concept; this module gathers their public names:
:mod:`~fabkit.patterns.value` (the :class:`Pattern` value), :mod:`~fabkit.patterns.curves`
(joining, reversing, the default source), :mod:`~fabkit.patterns.transport` (§2.1),
:mod:`~fabkit.patterns.fitting` and :mod:`~fabkit.patterns.evolution` (§2.2) and
:mod:`~fabkit.patterns.metrics`.

Examples
--------
>>> from fabkit.geometry.builtin import cylinder
>>> s = cylinder(radius=500.0, height=600.0, angle=1.2, resolution=(13, 9))
>>> p = evolve(s, width=150.0)
>>> len(p.curves) >= 3
True
"""

from fabkit.patterns.curves import (
    SOURCE_DIRECTIONS,
    as_surface_curve,
    default_source,
    join_rays,
    reverse_curve,
)
from fabkit.patterns.evolution import evolve
from fabkit.patterns.metrics import curve_distance, pattern_metrics
from fabkit.patterns.transport import parallel_transport
from fabkit.patterns.value import FORMAT, Pattern

__all__ = [
    "FORMAT",
    "SOURCE_DIRECTIONS",
    "Pattern",
    "as_surface_curve",
    "curve_distance",
    "default_source",
    "evolve",
    "join_rays",
    "parallel_transport",
    "pattern_metrics",
    "reverse_curve",
]
