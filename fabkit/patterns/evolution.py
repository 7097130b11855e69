"""Evolution of a geodesic pattern (paper 1, §2.2, Fig. 5): from a source curve each
next curve approximates the level set d = ±w of its predecessor's signed geodesic distance
(signed heat method), fitted by piecewise geodesics (:mod:`fabkit.patterns.fitting`);
breakpoint paths connect corresponding breakpoints of successive curves.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from fabkit._util.arrays import check_positive
from fabkit.errors import GeometryError, InvalidInput
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.distance import DistanceSolver
from fabkit.geometry.surface import Surface
from fabkit.patterns.curves import as_surface_curve, default_source
from fabkit.patterns.fitting import _fit_curve, _Fitter
from fabkit.patterns.metrics import breakpoint_paths, pattern_metrics
from fabkit.patterns.value import Pattern, _fingerprint, check_tolerance, check_width

__all__ = ["evolve"]

#: cost of one back-substitution of the whole surface's signed heat solve, as a share
#: of its factorisation (measured on the 34k-face roof: 0.048 s against 1.13 s of CPU)
_SOLVE_SHARE = 0.04
#: factorisation time grows as (faces)^_FACTOR_EXP (measured: a 8,154-face band 0.105 s,
#: the whole 34,126-face roof 1.13 s, exponent log(10.7)/log(4.19) = 1.66)
_FACTOR_EXP = 1.6


def _distance_domain(surface: Surface, source_length: float, width: float, band: float
                     ) -> float | None:
    """The band radius to solve each curve's distance on, or None for the whole surface.

    A band solve factorises its own sub-mesh for every curve; the whole surface is
    factorised once (the solver is cached with the surface) and every further curve
    costs a back-substitution. With n ≈ area / (width · source length) curves and a
    band holding a share a ≈ 2 · band · source length / area of the faces, the whole
    surface is cheaper when n · (a^e + s · a) > 1 + n · s (e = ``_FACTOR_EXP``,
    s = ``_SOLVE_SHARE``, in units of one whole factorisation). Both domains give the
    same distances below the band radius up to the heat method's boundary effect
    (tests/test_patterns.py checks it).
    """
    area = float(surface.area)
    n = area / max(width * source_length, 1e-300)
    a = min(1.0, 2.0 * band * source_length / max(area, 1e-300))
    s, e = _SOLVE_SHARE, _FACTOR_EXP
    return None if n * (a ** e + s * a) > 1.0 + n * s else band



class _Growth:
    """The rows of one side of an evolution: the level set at ±w of the previous row's
    distance field, fitted by piecewise geodesics (:func:`_fit_curve`), row after row
    until no level set is left, the budget of curves is spent or a solve fails."""

    def __init__(self, surface: Surface, solver: DistanceSolver, domain: float | None,
                 w: float, tau: float, budget: float, maxfev: int, min_len: float,
                 min_piece: float, max_pieces: int) -> None:
        self.surface, self.solver, self.domain = surface, solver, domain
        self.w, self.tau, self.budget, self.maxfev = w, tau, budget, maxfev
        self.min_len, self.min_piece, self.max_pieces = min_len, min_piece, max_pieces
        self.n_traces = 0

    def side(self, sgn: int, f_src: Any, rows: list[list[SurfaceCurve]],
             stopped: dict[int, str], n_curves: int, max_curves: int) -> int:
        """Grow the rows of side ``sgn`` into ``rows``; the curve count after it."""
        surface, w, min_len = self.surface, self.w, self.min_len
        prev_field = f_src
        gen = 0
        while n_curves < max_curves:
            levels = [c for c in prev_field.isolines(sgn * w) if c.length >= min_len]
            if not levels:
                break
            gen += 1
            row: list[SurfaceCurve] = []
            for part, level in enumerate(levels[:max(1, max_curves - n_curves)]):
                fitter = _Fitter(surface, prev_field, sgn * w, w, self.tau, self.budget,
                                 self.maxfev)
                try:
                    curve = _fit_curve(surface, fitter, level, self.min_piece,
                                       self.max_pieces,
                                       {"generation": sgn * gen, "component": part,
                                        "side": "left" if sgn > 0 else "right"})
                except GeometryError:
                    continue
                self.n_traces += fitter.n_traces
                if curve.length < max(min_len, 0.5 * level.length):
                    continue  # the geodesic pieces cannot follow this level set
                row.append(curve)
            if not row:
                break
            rows.append(row)
            n_curves += len(row)
            try:
                prev_field = self.solver.from_curves(row, band=self.domain)
            except (GeometryError, ValueError, RuntimeError) as exc:
                # the distance solve of this row failed (e.g. a factorisation on a sliver
                # band): this side ends here, the rest is bare (see evolve_covering)
                stopped[sgn] = " ".join(str(exc).split())
                break
        return n_curves


def evolve(surface: Surface, *, width: float, tolerance: float = 0.07,
           source: SurfaceCurve | ArrayLike | None = None, sides: str = "both",
           max_curves: int = 500, max_pieces: int = 200, maxfev: int = 40,
           min_level_length: float | None = None) -> Pattern:
    """Evolve a pattern of piecewise geodesics at distance ≈ ``width`` (§2.2, Fig. 5).

    From the source curve, repeatedly: compute the signed geodesic distance d of the
    last curve (signed heat method), take the level set d = ±w, and fit a geodesic to
    it — start point (its offset across the level set) and launch angle chosen by
    ``scipy.optimize`` (a vectorised grid, then Nelder–Mead) to minimise
    ∫ (r² − τ²) ds with r = (d − w)/w over the part of the geodesic inside the
    tolerance band |r| ≤ τ. That is the least-squares fit ∫ (d − w)² along the
    geodesic, plus a reward τ² per unit length that keeps the fitted piece long. Where
    the geodesic leaves the band a **breakpoint** is placed and a new geodesic piece
    starts there, launched tangent to the level set and turned by the best angle
    (bounded Brent). Both sides of the source are evolved until the level set is empty
    or shorter than ``min_level_length`` (the surface is exhausted).

    Parameters
    ----------
    surface : Surface
    source : SurfaceCurve or (k, 3) float, optional
        Source curve on the surface (default: :func:`default_source`).
    width : float
        Asked distance between neighbouring curves, model units, > 0.
    tolerance : float
        Relative band for |d − w| / w before a breakpoint, in (0, 1); default 0.07.
    sides : {"both", "left", "right"}
        Which sides of the source to evolve (left = positive signed distance).
    max_curves : int
        Stop after this many curves (a guard; raises nothing).
    max_pieces : int
        Geodesic pieces per curve at most.
    maxfev : int
        Function evaluations of each Nelder–Mead fit.
    min_level_length : float, optional
        Level sets shorter than this end the evolution (default ``width``).

    Returns
    -------
    Pattern
        Curves ordered right to left across the source, all running the source's way;
        ``params["source_index"]`` is the source's position; ``breakpoint_paths``;
        ``metrics`` from :func:`pattern_metrics`.

    Raises
    ------
    InvalidInput
        width ≤ 0 or larger than the surface, tolerance outside (0, 1), a source off
        the surface.
    """
    w = check_width(surface, width)
    tau = check_tolerance(tolerance)
    if sides not in ("both", "left", "right"):
        raise InvalidInput(f"sides must be 'both', 'left' or 'right', got {sides!r}")
    h = surface.mean_edge_length
    if w < 2.0 * h:
        warnings.warn(f"width {w:g} {surface.units} is only {w / h:.1f} mean edge lengths; "
                      "mesh distances are accurate to about an edge length, so widths will "
                      "scatter by more than the tolerance; refine the mesh (≥ 2 edges per "
                      "strip)", stacklevel=2)
    src = default_source(surface) if source is None else as_surface_curve(surface, source)
    min_len = w if min_level_length is None else check_positive(min_level_length,
                                                                "min_level_length")
    solver = DistanceSolver.for_surface(surface)
    # distances are needed up to ~w(1 + tolerance) from each curve: a band around it
    # holds them; solve there, or on the whole surface when one factorisation of it
    # reused for every curve is cheaper than one per band (_distance_domain)
    band = 1.6 * w + 6.0 * surface.mean_edge_length
    domain = _distance_domain(surface, src.length, w, band)
    f_src = solver.from_curve(src, band=domain)
    vmax, vmin = float(np.nanmax(f_src.values)), float(np.nanmin(f_src.values))
    if w >= max(vmax, -vmin):
        raise InvalidInput(
            f"width {w:g} {surface.units} is larger than the surface across the source "
            f"(farthest points are {vmax:.6g} left and {-vmin:.6g} right of it); give a "
            "smaller width")
    budget = 2.0 * surface.diagonal
    min_piece = max(0.05 * w, 3.0 * surface.mean_edge_length)
    # rows of curves per side; a row holds several curves where the level set split
    rows: dict[int, list[list[SurfaceCurve]]] = {1: [], -1: []}
    stopped: dict[int, str] = {}
    n_curves = 1
    todo = (1, -1) if sides == "both" else ((1,) if sides == "left" else (-1,))
    grow = _Growth(surface, solver, domain, w, tau, budget, maxfev, min_len, min_piece,
                   max_pieces)
    for sgn in todo:
        n_curves = grow.side(sgn, f_src, rows[sgn], stopped, n_curves, max_curves)
    n_traces = grow.n_traces
    order = rows[-1][::-1] + [[src]] + rows[1]
    curves = [c for r in order for c in r]
    groups, k = [], 0
    for r in order:
        groups.append(list(range(k, k + len(r))))
        k += len(r)
    if len(curves) == 1:
        raise InvalidInput(f"width {w:g} {surface.units} leaves no room for a second curve "
                           "next to the source; give a smaller width")
    split = any(len(g) > 1 for g in groups)
    metrics, nw = pattern_metrics(surface, curves, w, tau, groups=groups if split else None)
    metrics["n_traces"] = n_traces
    paths = breakpoint_paths(curves, w, groups)
    metrics["n_breakpoint_paths"] = len(paths)
    metrics["n_rows"] = len(groups)
    params = {"method": "evolution", "width": w, "tolerance": tau, "sides": sides,
              "band": band, "distance_domain": "band" if domain else "surface",
              "source_index": sum(len(r) for r in rows[-1]),
              "max_pieces": max_pieces, "maxfev": maxfev, "min_level_length": min_len,
              "rows": groups,
              "stopped": {("left" if k > 0 else "right"): v for k, v in stopped.items()}}
    return Pattern(tuple(curves), params, metrics, tuple(nw), tuple(paths), surface.units,
                   _fingerprint(surface))
