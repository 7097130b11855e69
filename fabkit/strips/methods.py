"""Panel surfaces along geodesics (paper 1, "Tiling Freeform Shapes With Straight Panels", §3–§4).

Two ways to turn the curves of a geodesic pattern into ruled panel surfaces
(:class:`fabkit.strips.strip.Strip`):

* :func:`binormal` (§3.2, Fig. 15, :mod:`fabkit.strips.binormal`) — the ruling
  through ``P(t)`` runs along the binormal ``B = T × N`` of the Darboux frame, half
  the panel width each side. Simple and exactly defined; the panel twists with the geodesic torsion
  (K = −τ_g² on the centre line).
* :func:`tangent_developable` (§3.1, Figs. 9–10, :mod:`fabkit.strips.tangent`, its
  rulings from :mod:`fabkit.strips.conjugate`) — the panel is the developable
  surface circumscribed to the design surface Φ along an even-indexed geodesic:
  rulings conjugate to the tangent; where they come near the tangent (near-asymptotic)
  the panel ends and a new one starts after the hole (``gaps="cut"``, the paper's
  interpolation is ``gaps="fill"``); trimmed at the odd neighbours and optimised.

:func:`evaluate` measures what §4 and Figs. 12 and 16 look at: Gaussian curvature
of each panel, deviation from Φ, and gaps / overlaps between neighbouring panels;
it lives in :mod:`fabkit.strips.strip` next to the model and is importable from here
(the Fig. 16 colour map is :func:`fabkit.exporters.plots.plot_strips`).

This module is the front door: :func:`strips_from_pattern` turns a pattern's curves
into panels by either method, and the methods' public names are importable from here.

Examples
--------
>>> import numpy as np
>>> from fabkit.geometry.builtin import cylinder
>>> from fabkit.geometry.curves import SurfaceCurve
>>> s = cylinder(radius=500.0, height=600.0, angle=1.0, resolution=21)
>>> t = np.linspace(-0.3, 0.3, 31)
>>> p = np.stack([500 * np.cos(t), 500 * np.sin(t), 0 * t], 1)
>>> loc = s.locate(p)
>>> c = SurfaceCurve(p, loc.faces, loc.barycentric,
...                  np.stack([-np.sin(t), np.cos(t), 0 * t], 1),
...                  np.stack([np.cos(t), np.sin(t), 0 * t], 1))
>>> strip = binormal(s, c, width=100.0)
>>> bool(np.allclose(strip.widths, 100.0))
True
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from fabkit.errors import InvalidInput
from fabkit.strips.binormal import binormal, smooth_frame
from fabkit.strips.checks import _check_curve
from fabkit.strips.conjugate import CONJUGATE, conjugate_rulings, smooth_conjugate
from fabkit.strips.sampling import MAX_AUTO_RULINGS, _curves_of, _pieces, resample_for_panels
from fabkit.strips.strip import (
    PanelEvaluation,
    SeamEvaluation,
    Strip,
    StripsEvaluation,
    evaluate,
)
from fabkit.strips.tangent import DEFAULT_WEIGHTS, OPTIMIZE, tangent_developable

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.surface import Surface

__all__ = [
    "CONJUGATE",
    "DEFAULT_WEIGHTS",
    "MAX_AUTO_RULINGS",
    "METHODS",
    "OPTIMIZE",
    "PanelEvaluation",
    "SeamEvaluation",
    "StripsEvaluation",
    "binormal",
    "conjugate_rulings",
    "evaluate",
    "resample_for_panels",
    "smooth_conjugate",
    "smooth_frame",
    "strips_from_pattern",
    "tangent_developable",
]


#: Panel-surface methods known to :func:`strips_from_pattern`.
METHODS = ("binormal", "tangent-developable")


def strips_from_pattern(surface: Surface, curves: Any, width: float | None = None,
                        method: str = "binormal", **kw: Any) -> list[Strip]:
    """Panel surfaces for the curves of a pattern (what the CLI calls).

    Parameters
    ----------
    surface : Surface
    curves : sequence of SurfaceCurve or a Pattern (its ``.curves``)
        In order across the pattern.
    width : float, optional
        Panel width (model units); by default the width the Pattern was made for
        (``pattern.params["width"]``). Required for ``"binormal"``; for
        ``"tangent-developable"`` it trims sides without a neighbour.
    method : {"binormal", "tangent-developable"}
    **kw
        Passed on to :func:`tangent_developable` (``threshold``, ``conjugate``,
        ``spacing``, …); for ``"binormal"`` only ``spacing`` (resample the curves first
        with :func:`resample_for_panels`, default: as given).

    Returns
    -------
    list of Strip
        Ids ``S0, S1, …`` in order: one per curve for ``"binormal"``, one per
        even-indexed curve for ``"tangent-developable"`` (see there); a piecewise
        geodesic gives one panel per piece unless ``split_at_breakpoints=False``.
        ``meta["curve_index"]`` and ``meta["piece"]`` say where each panel came from.
    """
    if method not in METHODS:
        raise InvalidInput(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    params = getattr(curves, "params", None)
    params = params if isinstance(params, dict) else {}
    if width is None and params.get("width") is not None:
        width = float(params["width"])
    cs = _curves_of(curves)
    if not cs:
        raise InvalidInput("curves must hold at least one curve, got none")
    for j, c in enumerate(cs):
        _check_curve(c, f"curves[{j}]")
    if method == "binormal":
        spacing = kw.pop("spacing", None)
        split_bp = bool(kw.pop("split_at_breakpoints", True))
        if kw:
            raise InvalidInput(f"method 'binormal' takes no options {sorted(kw)}; only "
                               "spacing and split_at_breakpoints")
        if width is None:
            raise InvalidInput("width is needed for method 'binormal'; pass width=... in "
                               "model units")
        out: list[Strip] = []
        for i, c in enumerate(cs):
            for j, piece in enumerate(_pieces(c) if split_bp else [c]):
                guide = (resample_for_panels(surface, piece, spacing) if spacing is not None
                         else piece)
                st = binormal(surface, guide, width, id=f"S{len(out)}")
                st.meta.update(curve_index=i, piece=j)
                out.append(st)
        return out
    rows = params.get("rows")
    if rows is not None and "rows" not in kw and (
            any(len(r) != 1 for r in rows) or [r[0] for r in rows] != list(range(len(cs)))):
        kw["rows"] = rows          # a row of several curves: neighbours by row, not index
    return tangent_developable(surface, cs, width, **kw)
