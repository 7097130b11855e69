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

Examples
--------
>>> from fabkit.geometry.builtin import cylinder
>>> s = cylinder(radius=500.0, height=600.0, angle=1.2, resolution=(13, 9))
>>> p = evolve(s, width=150.0)
>>> len(p.curves) >= 3
True
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize
from scipy.spatial import cKDTree

from fabkit._util.arrays import as_float_array, check_indices, check_positive
from fabkit._util.arrays import frozen as _ro
from fabkit._util.arrays import unit as _unit
from fabkit._util.fileio import atomic_write
from fabkit._util.jsonable import to_jsonable as _jsonable
from fabkit.errors import GeometryError, InvalidInput
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.distance import DistanceField, DistanceSolver, curve_from_locations
from fabkit.geometry.surface import Surface
from fabkit.patterns.metrics import breakpoint_paths, curve_distance, pattern_metrics
from fabkit.settings import tol

__all__ = [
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

FORMAT = "fabkit.pattern/1"
SOURCE_DIRECTIONS = ("longest", "shortest", "max_curvature", "min_curvature")


# ============================================================================ curve helpers


def reverse_curve(surface: Surface, curve: SurfaceCurve) -> SurfaceCurve:
    """The same curve run backwards, keeping the tracer's convention that ``faces[i]``
    is the face of the segment from sample ``i`` to ``i + 1``."""
    k = len(curve)
    faces = np.asarray(curve.faces)[::-1].copy()
    pts = np.asarray(curve.points)[::-1]
    if k >= 2:
        faces[:-1] = np.asarray(curve.faces)[:-1][::-1]
    bary = surface.barycentric(faces, pts)
    bary = np.clip(bary, 0.0, None)
    bary /= bary.sum(1, keepdims=True)
    n = len(curve) - 1
    bp = np.sort(n - np.asarray(curve.breakpoints, dtype=np.int64))
    return SurfaceCurve(surface.point_at(faces, bary), faces, bary,
                        -np.asarray(curve.tangents)[::-1], np.asarray(curve.normals)[::-1],
                        hit_boundary=curve.hit_boundary, breakpoints=bp, meta=dict(curve.meta))


def _concat(surface: Surface, parts: list[SurfaceCurve], meta: dict[str, Any],
            joints_are_breakpoints: bool = True) -> SurfaceCurve:
    """Concatenate curves whose last/first points coincide; joints become breakpoints."""
    pts: list[NDArray[np.float64]] = []
    fac: list[NDArray[np.int64]] = []
    bar: list[NDArray[np.float64]] = []
    tan: list[NDArray[np.float64]] = []
    nrm: list[NDArray[np.float64]] = []
    bps: list[int] = []
    off = 0
    for i, c in enumerate(parts):
        sl = slice(0 if i == 0 else 1, None)
        if i > 0:
            # the joint keeps the outgoing part's face: faces[j] is the face of the
            # segment j -> j + 1 (the tracer's convention)
            fac[-1] = np.concatenate([fac[-1][:-1], c.faces[:1]])
            bar[-1] = np.concatenate([bar[-1][:-1], c.barycentric[:1]])
            if joints_are_breakpoints:
                bps.append(off - 1)
        bps.extend((np.asarray(c.breakpoints) + off - (0 if i == 0 else 1)).tolist())
        pts.append(c.points[sl])
        fac.append(c.faces[sl])
        bar.append(c.barycentric[sl])
        t = np.array(c.tangents[sl])
        tan.append(t)
        nrm.append(c.normals[sl])
        off += len(c) - (0 if i == 0 else 1)
    P = np.concatenate(pts)
    T = np.concatenate(tan)
    B = np.unique(np.array([b for b in bps if 0 < b < len(P) - 1], dtype=np.int64))
    return SurfaceCurve(P, np.concatenate(fac), np.concatenate(bar), T, np.concatenate(nrm),
                        hit_boundary=any(c.hit_boundary for c in parts), breakpoints=B,
                        meta=meta)


def join_rays(surface: Surface, backward: SurfaceCurve, forward: SurfaceCurve,
              meta: dict[str, Any] | None = None) -> SurfaceCurve:
    """One geodesic from two rays shot from the same point in opposite directions.

    The result runs along ``forward``; ``meta["start_index"]`` is the index of the
    common start point and ``meta["ends_on_boundary"]`` says which ends stopped at the
    mesh boundary.
    """
    back = reverse_curve(surface, backward)
    c = _concat(surface, [back, forward], {}, joints_are_breakpoints=False)
    m = dict(meta or {})
    m.update(start_index=len(back) - 1,
             ends_on_boundary=[bool(backward.hit_boundary), bool(forward.hit_boundary)])
    return SurfaceCurve(c.points, c.faces, c.barycentric, c.tangents, c.normals,
                        hit_boundary=c.hit_boundary, breakpoints=c.breakpoints, meta=m)


def as_surface_curve(surface: Surface, curve: SurfaceCurve | ArrayLike,
                     name: str = "source curve") -> SurfaceCurve:
    """Check a curve against ``surface`` or locate an xyz polyline (k, 3) on it.

    Raises
    ------
    InvalidInput
        Face ids outside the surface, points farther than ``tol.on_surface`` ×
        diagonal from it, fewer than two points.
    """
    far = tol.on_surface * surface.diagonal
    if isinstance(curve, SurfaceCurve):
        if len(curve) < 2:
            raise InvalidInput(f"{name} needs at least 2 points, got {len(curve)}")
        check_indices(curve.faces, surface.n_faces, f"{name} faces", "faces")
        dev = np.linalg.norm(surface.point_at(curve.faces, curve.barycentric) - curve.points,
                             axis=1)
        if dev.max() > far:
            raise InvalidInput(f"{name} points are up to {dev.max():.6g} {surface.units} from "
                               f"where their face ids and barycentrics put them on this "
                               f"surface; the curve belongs to another surface")
        return curve
    pts = as_float_array(curve, (-1, 3), name)
    if len(pts) < 2:
        raise InvalidInput(f"{name} needs at least 2 points, got {len(pts)}")
    loc = surface.locate(pts)
    off = np.nonzero(loc.distance > far)[0]
    if off.size:
        raise InvalidInput(
            f"{name} is off the surface: points {off[:10].tolist()} are up to "
            f"{float(loc.distance[off].max()):.6g} {surface.units} away (more than "
            f"{far:.6g} = tol.on_surface × diagonal); give points on the surface",
            ids=off.tolist())
    return curve_from_locations(surface, loc.faces, loc.barycentric,
                                meta={"method": "polyline"})


def _trace_both(surface: Surface, starts: Any, dirs: NDArray[np.float64],
                length: float | NDArray[np.float64]) -> list[SurfaceCurve]:
    """Geodesics through ``starts`` in ±dirs, each joined into one curve."""
    n = len(dirs)
    lens = np.broadcast_to(np.asarray(length, dtype=np.float64), (n,))
    st: Any
    if hasattr(starts, "faces"):
        from fabkit.geometry.curves import Location
        st = Location(np.concatenate([starts.faces] * 2),
                      np.concatenate([starts.barycentric] * 2),
                      np.concatenate([starts.points] * 2),
                      np.concatenate([starts.distance] * 2))
    else:
        st = np.concatenate([starts, starts])
    rays = surface.trace_geodesics(st, np.concatenate([dirs, -dirs]),
                                   np.concatenate([lens, lens]))
    return [join_rays(surface, rays[n + i], rays[i]) for i in range(n)]


# ============================================================================ default source
def default_source(surface: Surface, direction: str | ArrayLike = "longest") -> SurfaceCurve:
    """A source geodesic for patterns: through the centre of the surface, boundary to
    boundary.

    Parameters
    ----------
    surface : Surface
    direction : {"longest", "shortest", "max_curvature", "min_curvature"} or (3,) float
        ``"longest"``: the principal axis of the area-weighted vertex cloud (the
        direction of greatest extent); ``"shortest"``: the second axis;
        ``"max_curvature"`` / ``"min_curvature"``: the principal curvature direction
        at the centre (:mod:`fabkit.geometry.curvature`); or an explicit vector, projected onto
        the tangent plane at the centre.

    Returns
    -------
    SurfaceCurve
        ``meta["method"] == "default_source"``, ``meta["start_index"]`` the centre.
    """
    w = surface.vertex_areas
    c = (w[:, None] * surface.vertices).sum(0) / w.sum()
    loc = surface.locate(c[None])
    if isinstance(direction, str):
        if direction not in SOURCE_DIRECTIONS:
            raise InvalidInput(f"direction must be one of {', '.join(SOURCE_DIRECTIONS)} or "
                               f"a vector, got {direction!r}")
        if direction in ("longest", "shortest"):
            x = (surface.vertices - c) * np.sqrt(w)[:, None]
            _, _, vt = np.linalg.svd(x, full_matrices=False)
            d = vt[0] if direction == "longest" else vt[1]
        else:
            k = surface.curvature().at(loc.faces, loc.barycentric)
            d = np.asarray(k.d1 if direction == "max_curvature" else k.d2)[0]
    else:
        d = as_float_array(direction, (3,), "direction")
    n = surface.normal_at(loc.faces, loc.barycentric)[0]
    d = d - (d @ n) * n
    if np.linalg.norm(d) < 1e-9 * max(1.0, float(np.linalg.norm(direction if not
                                                                  isinstance(direction, str)
                                                                  else [1.0]))):
        raise InvalidInput("direction is normal to the surface at its centre; give a "
                           "tangent direction")
    (curve,) = _trace_both(surface, loc, _unit(d)[None], 2.0 * surface.diagonal)
    return SurfaceCurve(curve.points, curve.faces, curve.barycentric, curve.tangents,
                        curve.normals, curve.hit_boundary, curve.breakpoints,
                        {**curve.meta, "method": "default_source",
                         "direction": direction if isinstance(direction, str) else "vector"})


# ============================================================================ the value


def _fingerprint(surface: Surface) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(surface.vertices).tobytes())
    h.update(np.ascontiguousarray(surface.faces).tobytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True, eq=False)
class Pattern:
    """A pattern of (piecewise) geodesic curves on a surface, ordered across it.

    Attributes
    ----------
    curves : tuple of SurfaceCurve
        Ordered across the surface; all run the same way; each has ``breakpoints``.
    params : dict
        Method and parameters (``method``, ``width`` or ``spacing``, ``tolerance``, ...).
    metrics : dict
        See :func:`pattern_metrics` (JSON-ready).
    neighbour_widths : tuple of (k_i, 2) float64 arrays
        For every sample of curve ``i`` the geodesic distance to curve ``i - 1`` and to
        curve ``i + 1`` (NaN where there is no neighbour, or the nearest neighbour
        point is a free end of it).
    breakpoint_paths : tuple of (p, 3) float64 arrays
        Polylines joining corresponding breakpoints of successive curves.
    units : str
    surface_id : str
        Fingerprint of the surface the pattern was computed on.
    """

    curves: tuple[SurfaceCurve, ...]
    params: dict[str, Any]
    metrics: dict[str, Any]
    neighbour_widths: tuple[NDArray[np.float64], ...] = ()
    breakpoint_paths: tuple[NDArray[np.float64], ...] = ()
    units: str = "mm"
    surface_id: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "curves", tuple(self.curves))
        object.__setattr__(self, "neighbour_widths",
                           tuple(_ro(w).reshape(-1, 2) for w in self.neighbour_widths))
        object.__setattr__(self, "breakpoint_paths",
                           tuple(_ro(p).reshape(-1, 3) for p in self.breakpoint_paths))

    def __len__(self) -> int:
        return len(self.curves)

    def nearest_widths(self, i: int) -> NDArray[np.float64]:
        """(k_i,) distance from each sample of curve ``i`` to its nearest neighbour curve."""
        w = self.neighbour_widths[i]
        out = np.full(len(w), np.nan)
        ok = ~np.all(np.isnan(w), axis=1)
        out[ok] = np.nanmin(w[ok], axis=1)
        return out

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (face ids, barycentrics, xyz, frames, metrics)."""
        return {
            "format": FORMAT, "units": self.units, "surface_id": self.surface_id,
            "params": _jsonable(self.params), "metrics": _jsonable(self.metrics),
            "curves": [{
                "faces": c.faces.tolist(), "barycentric": c.barycentric.tolist(),
                "points": c.points.tolist(), "tangents": c.tangents.tolist(),
                "normals": c.normals.tolist(), "breakpoints": c.breakpoints.tolist(),
                "hit_boundary": bool(c.hit_boundary), "meta": _jsonable(c.meta),
            } for c in self.curves],
            "neighbour_widths": [_nan_to_none(w) for w in self.neighbour_widths],
            "breakpoint_paths": [p.tolist() for p in self.breakpoint_paths],
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the pattern as JSON (atomically); returns the path."""
        p = Path(path)
        text = json.dumps(self.to_dict(), sort_keys=True, allow_nan=False)
        with atomic_write(p, "w", encoding="utf-8") as f:
            f.write(text)
        return p

    @classmethod
    def load(cls, path: str | os.PathLike[str], surface: Surface | None = None) -> Pattern:
        """Read a pattern saved by :meth:`save` and check it against ``surface``.

        Without a surface the face ids are only checked to be non-negative integers.

        Raises
        ------
        InvalidInput
            Missing or malformed file, face ids outside the surface, or points that do
            not sit where their face ids and barycentrics put them on ``surface``.
        """
        p = Path(path)
        if not p.is_file():
            raise InvalidInput(f"pattern file {str(p)!r} does not exist")
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InvalidInput(f"pattern file {str(p)!r} is not valid JSON: {exc}") from None
        return cls.from_dict(data, surface, source=f"pattern file {str(p)!r}")

    @classmethod
    def from_dict(cls, data: Any, surface: Surface | None = None, *,
                  source: str = "pattern data") -> Pattern:
        """Rebuild a pattern from :meth:`to_dict` output, with the same checks as
        :meth:`load` (``source`` names the data in error messages)."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise InvalidInput(f"{source} is not a {FORMAT} file")
        if surface is not None and data.get("units") != surface.units:
            raise InvalidInput(f"{source} is in {data.get('units')!r}, the "
                               f"surface in {surface.units!r}; load it with a surface in "
                               "the same units")
        try:
            return cls._from_dict(data, surface, source)
        except InvalidInput:
            raise
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise InvalidInput(f"{source} is malformed: "
                               f"{type(exc).__name__}: {exc}") from None

    @classmethod
    def _from_dict(cls, data: dict[str, Any], surface: Surface | None, source: str) -> Pattern:
        curves = []
        try:
            raw_curves = list(data["curves"])
        except (KeyError, TypeError):
            raise InvalidInput(f"{source} has no curves list") from None
        for i, c in enumerate(raw_curves):
            n_faces = surface.n_faces if surface is not None else np.iinfo(np.int64).max
            faces = check_indices(np.asarray(c["faces"], dtype=np.int64), n_faces,
                                  f"curve {i} faces", "faces of the surface")
            bary = np.asarray(c["barycentric"], dtype=np.float64).reshape(-1, 3)
            pts = np.asarray(c["points"], dtype=np.float64).reshape(-1, 3)
            if surface is None:
                dev = np.zeros(0)
            else:
                dev = np.linalg.norm(surface.point_at(faces, bary) - pts, axis=1)
            if len(dev) and surface is not None and dev.max() > 1e-6 * surface.diagonal:
                raise InvalidInput(
                    f"{source}: curve {i} does not lie on this surface "
                    f"(points up to {dev.max():.6g} {surface.units} from where their faces "
                    "put them); load it with the surface it was computed on", ids=[i])
            curves.append(SurfaceCurve(pts, faces, bary, c["tangents"], c["normals"],
                                       bool(c["hit_boundary"]), c["breakpoints"],
                                       dict(c["meta"])))
        nw = tuple(np.array([[np.nan if x is None else x for x in row] for row in w],
                            dtype=np.float64).reshape(-1, 2) for w in data["neighbour_widths"])
        return cls(tuple(curves), dict(data["params"]), dict(data["metrics"]), nw,
                   tuple(np.asarray(b, dtype=np.float64).reshape(-1, 3)
                         for b in data["breakpoint_paths"]),
                   data["units"], data.get("surface_id", ""))


def _nan_to_none(w: NDArray[np.float64]) -> list[list[float | None]]:
    return [[None if not np.isfinite(v) else float(v) for v in row] for row in w]


# ============================================================================ §2.1 transport
def _resample(surface: Surface, curve: SurfaceCurve, spacing: float
              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Points at arc-length multiples of ``spacing`` from the curve's start, and the
    dense polyline (curve points with the samples inserted) to transport along."""
    s = curve.arc_length
    n = math.floor(s[-1] / spacing + 1e-9)
    st = np.arange(n + 1) * spacing
    st = st[st <= s[-1] + 1e-9 * max(1.0, s[-1])]
    P = curve.points
    x = np.stack([np.interp(st, s, P[:, k]) for k in range(3)], 1)
    return st, x


def parallel_transport(surface: Surface, *, width: float,
                       curve: SurfaceCurve | ArrayLike | None = None,
                       angle: float = math.pi / 2, length: float | None = None,
                       offset: float = 0.0) -> Pattern:
    """Geodesics through samples of a curve, directed by parallel transport (§2.1).

    The curve is sampled at ``width`` (the spacing of the geodesics along it); the vector
    V_0 at the first sample makes ``angle`` with the curve tangent (measured in the tangent
    plane, counter-clockwise seen from the front) and is transported along the curve by Fig.
    3 (project onto the next tangent plane, renormalise); the geodesic through each sample
    P_i runs in ±V_i (two rays joined into one curve). The extremal neighbour distance then
    lies near the chosen curve: maximal where K > 0, minimal where K < 0 (Jacobi fields);
    the location of the extremes along every strip is reported in ``metrics["strips"]`` as
    ``s_at_min`` / ``s_at_max``, the arc length from the chosen curve.

    Parameters
    ----------
    surface : Surface
    width : float
        Arc length between samples of the chosen curve, model units, > 0.
    curve : SurfaceCurve or (k, 3) float, optional
        The chosen curve (locus of the extremal distances), on the surface; by default
        :func:`default_source` (the geodesic through the centre along the longest axis).
    angle : float
        Angle of V_0 to the curve tangent, radians (π/2: across the curve).
    length : float, optional
        Length of each ray (default: twice the bounding-box diagonal, i.e. to the
        boundary).
    offset : float
        Arc length of the first sample from the curve's start, in ``[0, width)``.

    Returns
    -------
    Pattern
        ``params["method"] == "parallel_transport"``; every curve's
        ``meta["start_index"]`` is the index of its sample on the chosen curve.
    """
    src = default_source(surface) if curve is None else as_surface_curve(surface, curve)
    spacing = width
    sp = check_positive(width, "width", surface.units)
    if sp >= src.length:
        raise InvalidInput(f"width must be smaller than the length of the chosen curve "
                           f"{src.length:.6g} {surface.units}, got {spacing!r}")
    a = float(angle)
    if not math.isfinite(a):
        raise InvalidInput(f"angle must be a finite number of radians, got {angle!r}")
    if abs(math.sin(a)) < 1e-3:
        raise InvalidInput(f"angle must not be parallel to the curve (sin(angle) ≈ 0), got "
                           f"{angle!r} rad; the geodesics would run along the curve")
    off = check_positive(offset, "offset", surface.units, allow_zero=True)
    if off >= sp:
        raise InvalidInput(f"offset must be in [0, width), got {offset!r}")
    ray_len = 2.0 * surface.diagonal if length is None else check_positive(length, "length")
    st, x = _resample(surface, src, sp)
    s = src.arc_length
    if off:
        st = st + off
        st = st[st <= s[-1]]
        x = np.stack([np.interp(st, s, src.points[:, k]) for k in range(3)], 1)
    # transport along the dense polyline: curve points with the samples merged in
    order = np.argsort(np.concatenate([s, st]), kind="stable")
    dense = np.concatenate([src.points, x])[order]
    is_sample = np.concatenate([np.zeros(len(s), bool), np.ones(len(st), bool)])[order]
    loc0 = surface.locate(x[:1])
    n0 = surface.normal_at(loc0.faces, loc0.barycentric)[0]
    seg = int(np.clip(np.searchsorted(s, st[0], side="right") - 1, 0, len(s) - 2))
    t0 = src.points[seg + 1] - src.points[seg]
    t0 = _unit(t0 - (t0 @ n0) * n0)
    v0 = math.cos(a) * t0 + math.sin(a) * np.cross(n0, t0)
    V = np.asarray(surface.transport_vectors(dense, v0))[is_sample]
    loc = surface.locate(x)
    geos = _trace_both(surface, loc, V, ray_len)
    curves = []
    for i, g in enumerate(geos):
        curves.append(SurfaceCurve(g.points, g.faces, g.barycentric, g.tangents, g.normals,
                                   g.hit_boundary, g.breakpoints,
                                   {**g.meta, "method": "parallel_transport", "sample": i,
                                    "sample_arc_length": float(st[i])}))
    metrics, nw = pattern_metrics(surface, curves, sp)
    # where along each strip are the extremes?
    for k, strip in enumerate(metrics["strips"]):
        c = curves[k]
        w = nw[k][:, 1]
        ok = np.isfinite(w)
        if not ok.any():
            continue
        sarc = c.arc_length - c.arc_length[c.meta["start_index"]]
        strip["s_at_min"] = float(sarc[ok][np.argmin(w[ok])])
        strip["s_at_max"] = float(sarc[ok][np.argmax(w[ok])])
        strip["width_at_curve"] = float(w[c.meta["start_index"]]) \
            if np.isfinite(w[c.meta["start_index"]]) else None
    s_max = [st["s_at_max"] for st in metrics["strips"] if "s_at_max" in st]
    s_min = [st["s_at_min"] for st in metrics["strips"] if "s_at_min" in st]
    if s_max:
        # Jacobi fields: the extreme that sits on the chosen curve is a maximum where the
        # neighbours converge away from it (K > 0) and a minimum where they diverge (K < 0)
        med_max = float(np.median(np.abs(s_max)))
        med_min = float(np.median(np.abs(s_min)))
        metrics["extremum_at_curve"] = "max" if med_max <= med_min else "min"
        metrics["s_at_max_median"] = med_max
        metrics["s_at_min_median"] = med_min
    params = {"method": "parallel_transport", "width": sp, "spacing": sp, "angle": a, "offset": off,
              "ray_length": ray_len, "n_samples": len(curves)}
    return Pattern(tuple(curves), params, metrics, tuple(nw), (), surface.units,
                   _fingerprint(surface))


# ============================================================================ §2.2 evolution
def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise cross product of (k, 3) arrays: np.cross's arithmetic (same values)
    without its axis handling, which dominates for the few rows of one fit step."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


class _Fitter:
    """Fits (piecewise) geodesics to the level set d = c of a signed distance field."""

    def __init__(self, surface: Surface, field: DistanceField, target: float, width: float,
                 tolerance: float, budget: float, maxfev: int) -> None:
        self.s = surface
        self.f = field
        self.c = target
        self.w = width
        self.tau = tolerance
        self.budget = budget
        self.maxfev = maxfev
        self.n_traces = 0
        #: the field's values at each face's corners, (m, 3): a sample's value is their
        #: barycentric mean (DistanceField.at without its index checks: the tracer's
        #: faces are valid)
        self._fv = np.ascontiguousarray(field.values[surface.faces])
        #: weight of the least-squares term against the reward τ² per unit in-band
        #: length; below 1 the fit favours reach (the in-band length) over closeness
        self.eps = 1.0

    # ---------------------------------------------------------------- objective pieces
    def _in_band(self, curve: SurfaceCurve) -> tuple[int, float, float]:
        """Index of the last sample before |d - c| first exceeds tau·w, the objective
        ∫ (r² − τ²) ds over that prefix (r = (d − c)/w), and its length."""
        r = (np.einsum("ij,ij->i", curve.barycentric, self._fv[curve.faces]) - self.c) \
            / self.w
        out = ~(np.abs(r) <= self.tau)  # NaN (outside the solved band) is out
        out[0] = False
        last = int(out.argmax()) - 1 if out.any() else len(r) - 1
        dp = np.diff(curve.points[:last + 1], axis=0)
        ds = np.sqrt(np.einsum("ij,ij->i", dp, dp))
        rr = self.eps * r[:last + 1] ** 2 - self.tau ** 2
        val = float(np.sum(0.5 * (rr[1:] + rr[:-1]) * ds)) if last > 0 else 0.0
        return last, val, float(ds.sum())

    def _direction(self, faces: NDArray[np.int64], bary: NDArray[np.float64],
                   sign: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Unit tangent of the level set (larger d on the left) and unit normal (towards
        larger d) at surface points."""
        n = self.s.normal_at(faces, bary)
        g = self.f.gradient_at(faces)
        g = g - np.einsum("ij,ij->i", g, n)[:, None] * n
        g = _unit(g)
        t = _cross(g, n)  # left of t is n × t = g: larger values on the left
        return sign * _unit(t), g

    def _rotate(self, t: NDArray[np.float64], n: NDArray[np.float64],
                theta: NDArray[np.float64]) -> NDArray[np.float64]:
        b = _cross(n, t)
        return np.cos(theta)[:, None] * t + np.sin(theta)[:, None] * b

    def _trace(self, starts: Any, dirs: NDArray[np.float64], length: float
               ) -> list[SurfaceCurve]:
        self.n_traces += len(dirs)
        return self.s.trace_geodesics(starts, dirs, length)

    # ---------------------------------------------------------------- first piece
    def first_piece(self, level: SurfaceCurve, at: float | None = None,
                    max_angle: float | None = None
                    ) -> tuple[SurfaceCurve, SurfaceCurve, dict[str, Any]]:
        """Fit the geodesic through the level set's point at arc length ``at`` (default:
        its middle): parameters (δ, θ), δ the offset of the start point across the level
        set (in units of w), θ the launch angle to its tangent (searched in
        ±``max_angle``, default from the band and the level set's length). Returns the
        backward and forward in-band rays."""
        s = self.s
        s_at = 0.5 * level.length if at is None else float(at)
        mid = int(np.argmin(np.abs(level.arc_length - s_at)))
        f0 = level.faces[mid:mid + 1]
        b0 = level.barycentric[mid:mid + 1]
        p0 = level.points[mid]
        t0, g0 = self._direction(f0, b0, 1.0)
        far = max(float(level.arc_length[mid]), level.length - float(level.arc_length[mid]))
        half = min(self.budget, 1.2 * far + 2 * self.w)
        from fabkit.geometry.curves import Location
        # start points move along the geodesic normal to the level set at its middle
        anchor = Location(f0, b0, p0[None], np.zeros(1))
        (normal,) = _trace_both(s, anchor, g0, 0.9 * self.w)
        if len(normal) < 2:  # boxed in by the boundary: start on the level set itself
            normal = SurfaceCurve(np.repeat(p0[None], 2, 0), np.repeat(f0, 2),
                                  np.repeat(b0, 2, 0), np.repeat(t0, 2, 0),
                                  np.repeat(s.normal_at(f0, b0), 2, 0),
                                  meta={"start_index": 0})
        n_arc = normal.arc_length - normal.arc_length[normal.meta["start_index"]]
        if n_arc[-1] <= n_arc[0]:
            n_arc = n_arc + np.linspace(0.0, 1e-12, len(n_arc))
        # both ends of every segment of the normal in the segment's face, once: each
        # objective evaluation only interpolates them
        ends = _segment_barycentrics(s, normal)

        def rays(params: NDArray[np.float64]) -> tuple[list[SurfaceCurve], Any]:
            delta = np.clip(params[:, 0] * self.w, n_arc[0], n_arc[-1])
            theta = params[:, 1]
            loc = _points_along(s, normal, n_arc, delta, ends)
            nn = s.normal_at(loc.faces, loc.barycentric)
            tt = t0 - np.einsum("ij,ij->i", np.broadcast_to(t0, nn.shape), nn)[:, None] * nn
            d = self._rotate(_unit(tt), nn, theta)
            k = len(params)
            st = Location(np.concatenate([loc.faces] * 2),
                          np.concatenate([loc.barycentric] * 2),
                          np.concatenate([loc.points] * 2), np.concatenate([loc.distance] * 2))
            rr = self._trace(st, np.concatenate([d, -d]), half)
            return [rr[i] for i in range(k)] + [rr[k + i] for i in range(k)], k

        def score(params: NDArray[np.float64]) -> NDArray[np.float64]:
            rr, k = rays(np.atleast_2d(params))
            out = np.empty(k)
            for i in range(k):
                out[i] = self._in_band(rr[i])[1] + self._in_band(rr[k + i])[1]
            return out

        # coarse batch grid (one vectorised trace), then Nelder–Mead from the best
        span = max(self.tau, 1e-3)
        amax = (min(0.5, 4.0 * span * self.w / max(level.length, self.w))
                if max_angle is None else float(max_angle))
        # an end anchor (max_angle given) starts anywhere across the band: a wider,
        # finer grid (its optimum sits near the band's edge, δ ≈ ∓τ)
        wide = max_angle is not None
        dg, ag = np.meshgrid(np.linspace(-(1.5 if wide else 0.8) * span,
                                         (1.5 if wide else 0.8) * span, 7 if wide else 5),
                             np.linspace(-amax, amax, 15 if wide else 7), indexing="ij")
        grid = np.stack([dg.ravel(), ag.ravel()], 1)
        grid = np.vstack([[0.0, 0.0], grid])
        vals = score(grid)
        x0 = grid[int(np.argmin(vals))]
        res = optimize.minimize(lambda x: float(score(x)[0]), x0, method="Nelder-Mead",
                                options={"maxfev": self.maxfev * (2 if wide else 1),
                                         "xatol": 1e-4 * span,
                                         "fatol": 1e-9 * self.tau ** 2 * level.length,
                                         "initial_simplex": np.array(
                                             [x0, x0 + np.array([0.25 * span, 0.0]),
                                              x0 + np.array([0.0, 0.25 * amax])])})
        x = res.x if res.fun <= vals.min() else x0
        rr, _ = rays(np.atleast_2d(x))
        fwd, bwd = rr[0], rr[1]
        info = {"delta": float(x[0] * self.w), "theta": float(x[1]),
                "objective": float(min(res.fun, vals.min())), "nfev": int(res.nfev)}
        return self._cut(bwd), self._cut(fwd), info

    def _cut(self, ray: SurfaceCurve) -> SurfaceCurve:
        """The in-band prefix of a ray; ``hit_boundary`` only if it is the whole ray."""
        last, _, _ = self._in_band(ray)
        whole = last == len(ray) - 1
        last = max(last, 1)
        return SurfaceCurve(ray.points[:last + 1], ray.faces[:last + 1],
                            ray.barycentric[:last + 1], ray.tangents[:last + 1],
                            ray.normals[:last + 1], hit_boundary=bool(ray.hit_boundary
                                                                      and whole),
                            meta={**ray.meta, "complete": whole})

    # ---------------------------------------------------------------- continuation
    def continue_from(self, prev: SurfaceCurve) -> SurfaceCurve:
        """A new geodesic piece from the end of ``prev``, launched tangent to the level
        set through that point (forward along ``prev``) and turned by the angle θ that
        minimises the objective (bounded Brent)."""
        s = self.s
        fe = prev.faces[-1:]
        be = prev.barycentric[-1:]
        te, _ = self._direction(fe, be, 1.0)
        if not np.isfinite(te).all():
            # no level-set direction at this end (the distance field is NaN there: the
            # end lies outside the solved band): launch along the piece's own end tangent
            te = _unit(np.asarray(prev.tangents[-1:], dtype=np.float64))
        if te[0] @ prev.tangents[-1] < 0:
            te = -te
        ne = s.normal_at(fe, be)
        from fabkit.geometry.curves import Location
        st = Location(fe, be, prev.points[-1:], np.zeros(1))
        span = max(self.tau, 1e-3)
        amax = min(0.6, 6.0 * span)

        def ray(theta: float) -> SurfaceCurve:
            d = self._rotate(te, ne, np.array([theta]))
            return self._trace(st, d, self.budget)[0]

        # batch scan (one vectorised trace) then bounded Brent around the best
        thetas = np.linspace(-amax, amax, 13)
        d = self._rotate(np.repeat(te, len(thetas), 0), np.repeat(ne, len(thetas), 0), thetas)
        stb = Location(np.repeat(fe, len(thetas)), np.repeat(be, len(thetas), 0),
                       np.repeat(prev.points[-1:], len(thetas), 0), np.zeros(len(thetas)))
        rr = self._trace(stb, d, self.budget)
        vals = np.array([self._in_band(r)[1] for r in rr])
        j = int(np.argmin(vals))
        lo, hi = thetas[max(j - 1, 0)], thetas[min(j + 1, len(thetas) - 1)]
        res = optimize.minimize_scalar(lambda th: self._in_band(ray(th))[1], bounds=(lo, hi),
                                       method="bounded",
                                       options={"xatol": 1e-4 * amax,
                                                "maxiter": max(4, self.maxfev // 3)})
        best = ray(float(res.x)) if res.fun <= vals[j] else rr[j]
        return self._cut(best)


def _segment_barycentrics(surface: Surface, curve: SurfaceCurve
                          ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Barycentrics of both ends of each segment ``i, i + 1`` of ``curve`` in the
    segment's face ``faces[i]``: two (k − 1, 3) arrays."""
    f = curve.faces[:-1]
    return (surface.barycentric(f, curve.points[:-1]),
            surface.barycentric(f, curve.points[1:]))


def _points_along(surface: Surface, curve: SurfaceCurve, arc: NDArray[np.float64],
                  at: NDArray[np.float64],
                  ends: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
                  ) -> Any:
    """Surface points at arc-length positions ``at`` along ``curve`` (``arc`` its arc
    length per sample), as a Location; exact on the mesh: a point between samples i and
    i + 1 lies in ``faces[i]`` (the tracer's convention). ``ends`` are the segments'
    end barycentrics (:func:`_segment_barycentrics`) when known."""
    from fabkit.geometry.curves import Location
    i = np.clip(np.searchsorted(arc, at, side="right") - 1, 0, len(arc) - 2)
    seg = np.maximum(arc[i + 1] - arc[i], 1e-300)
    t = np.clip((at - arc[i]) / seg, 0.0, 1.0)
    f = curve.faces[i]
    if ends is None:
        b0 = surface.barycentric(f, curve.points[i])
        b1 = surface.barycentric(f, curve.points[i + 1])
    else:
        b0, b1 = ends[0][i], ends[1][i]
    b = np.clip((1 - t)[:, None] * b0 + t[:, None] * b1, 0.0, None)
    b /= b.sum(1, keepdims=True)
    return Location(f, b, surface.point_at(f, b), np.zeros(len(f)))


def _chain(surface: Surface, fitter: _Fitter, level: SurfaceCurve, at: float,
           min_piece: float, max_pieces: int, max_angle: float | None = None
           ) -> dict[str, Any]:
    """The first piece anchored at arc length ``at`` of the level set, continued piece by
    piece both ways; the chains and how they ended."""
    if max_angle is not None:  # an end anchor: the piece is placed for its reach
        fitter.eps = 0.1
    try:
        bwd, fwd, info = fitter.first_piece(level, at, max_angle)
    finally:
        fitter.eps = 1.0
    chains: list[list[SurfaceCurve]] = [[fwd], [bwd]]
    stalled = [False, False]
    # each side follows its share of the level set (forward: from the anchor to the
    # end, backward: to the start); the cap ends closed level sets where the two sides
    # meet instead of running round again
    share = [level.length - at, at]
    capped = [False, False]
    stub = [False, False]
    for side in (0, 1):
        chain = chains[side]
        cap = share[side] * (1.0 + fitter.tau) + 2.0 * fitter.w
        while not chain[-1].hit_boundary and len(chains[0]) + len(chains[1]) < max_pieces:
            if sum(c.length for c in chain) > cap:
                capped[side] = True
                break
            nxt = fitter.continue_from(chain[-1])
            ln = nxt.length
            if ln < min_piece and not nxt.hit_boundary:
                # no stall where the level set ends anyway (an end anchor's outer side)
                stalled[side] = share[side] > min_piece
                stub[side] = not stalled[side]
                break
            if ln < surface.mean_edge_length:
                # a stub below the mesh resolution to the boundary: no piece of its own,
                # the curve ends within an edge of the boundary
                stub[side] = True
                break
            chain.append(nxt)
            if ln < min_piece:
                break
    n = len(chains[0]) + len(chains[1]) - 1  # the two first rays are one piece
    length = sum(c.length for ch in chains for c in ch)
    return {"chains": chains, "stalled": stalled, "capped": capped, "info": info,
            "stub": stub,
            "anchor": float(at), "n_pieces": n, "length": length,
            "first_length": float(bwd.length + fwd.length)}


def _band_share(surface: Surface, fitter: _Fitter, cand: dict[str, Any]) -> float:
    """Share of a candidate's samples within the band |d − c| ≤ τ·w."""
    vals = []
    for ch in cand["chains"]:
        for c in ch:
            r = (fitter.f.at_curve(c) - fitter.c) / fitter.w
            vals.append(np.abs(r) <= fitter.tau * (1.0 + 1e-9))
    v = np.concatenate(vals) if vals else np.zeros(0, bool)
    return float(v.mean()) if v.size else 0.0


def _fit_curve(surface: Surface, fitter: _Fitter, level: SurfaceCurve, min_piece: float,
               max_pieces: int, meta: dict[str, Any]) -> SurfaceCurve:
    """A piecewise geodesic fitted to an (open or closed) level set.

    The pieces are placed to need as few breakpoints as possible: the first piece
    through the middle of the level set is tried first; where it does not hold the band
    over the whole level set (a breakpoint is needed) and the level set is open, the
    first piece is also anchored at either end of the level set — it then runs in the
    band from that end, its start point and launch angle fitted as before, the angle
    searched wide enough to climb across the whole band over half the in-band length
    ℓ of the middle piece (±12·τ·w/ℓ) and the objective weighted for reach,
    ∫ (0.1·r² − τ²) ds, since its in-band length is what decides the number of pieces
    — and the placement with the fewest pieces wins
    (ties: the longer curve, then the middle). On a curve whose length is between one
    and two in-band lengths that is two pieces where the middle start needs three.
    """
    L = float(level.length)
    closed = bool(level.meta.get("closed", False))
    best = _chain(surface, fitter, level, 0.5 * L, min_piece, max_pieces)
    tried = [best["anchor"]]
    ell = best["first_length"]
    # an end anchor can save a piece only if the level set is shorter than one piece
    # fewer at the reach-weighted in-band length (≤ 1.25 × the middle piece's, the
    # ratio of the two objectives' optima for a parabolic profile is 1.19)
    if (not closed and best["n_pieces"] > 1 and ell < L
            and L <= 1.25 * (best["n_pieces"] - 1) * ell):
        amax = min(0.5, 12.0 * fitter.tau * fitter.w / max(ell, fitter.w))
        for at in (0.0, L):
            cand = _chain(surface, fitter, level, at, min_piece, max_pieces, amax)
            tried.append(cand["anchor"])

            def key(c: dict[str, Any]) -> tuple[int, int, float]:
                return (int(any(c["stalled"])), c["n_pieces"], -round(c["length"], 6))
            # the candidate must follow the same level set: as long within the band
            if key(cand) < key(best) and _band_share(surface, fitter, cand) >= \
                    _band_share(surface, fitter, best) - 1e-9 and \
                    cand["length"] <= L * (1.0 + fitter.tau) + 2.0 * fitter.w:
                best = cand
    chains, stalled, capped, info = (best["chains"], best["stalled"], best["capped"],
                                     best["info"])
    # a ray of (almost) no length (an end anchor's outer side) is no part: its samples
    # would sit on top of each other at the curve's end (coinciding rulings)
    tiny = 0.05 * surface.mean_edge_length
    chains = [[c for c in ch if c.length >= tiny] or ch[:1] for ch in chains]
    if chains[1] and chains[1][0].length < tiny and chains[0][0].length >= tiny:
        chains[1] = []
    elif chains[0] and chains[0][0].length < tiny and chains[1] and \
            chains[1][0].length >= tiny:
        chains[0] = []
    back = [reverse_curve(surface, c) for c in chains[1][::-1]]
    parts = back + chains[0]
    c = _concat(surface, parts, {})
    # the two rays of the first piece are one geodesic: their joint is no breakpoint
    centre = sum(len(p) - 1 for p in back)
    c = SurfaceCurve(c.points, c.faces, c.barycentric, c.tangents, c.normals, c.hit_boundary,
                     c.breakpoints[c.breakpoints != centre], {})
    lens = [float(p.length) for p in parts]
    m = {**meta, "method": "evolution", "pieces": len(parts), "piece_lengths": lens,
         "n_pieces": best["n_pieces"], "anchor": best["anchor"], "anchors_tried": tried,
         "first_piece": info, "stalled": stalled, "capped": capped,
         "level_closed": closed,
         "ends_on_boundary": [bool(parts[0].hit_boundary or best["stub"][1]),
                              bool(parts[-1].hit_boundary or best["stub"][0])]}
    out = SurfaceCurve(c.points, c.faces, c.barycentric, c.tangents, c.normals,
                       c.hit_boundary, c.breakpoints, m)
    if m["level_closed"]:
        out = _close(out, fitter.w)
    return out


def _close(c: SurfaceCurve, width: float) -> SurfaceCurve:
    """Close a curve fitted to a closed level set: cut the overlap where its two ends
    pass each other (closest approach between its first and last thirds) and join the
    ends with one short segment; the joint is a breakpoint (``meta["closure"]``)."""
    s = c.arc_length
    L = s[-1]
    head = np.nonzero(s < 0.35 * L)[0]
    tail = np.nonzero(s > 0.65 * L)[0]
    if head.size == 0 or tail.size == 0:
        return c
    d, k = cKDTree(c.points[head]).query(c.points[tail])
    j = int(np.argmin(d))
    if d[j] > 0.5 * width:
        return c  # the ends do not meet: leave it open
    i0, i1 = int(head[k[j]]), int(tail[j])
    P, T = c.points, c.tangents
    # the closing segment must run forwards at both ends: a backward hook makes the
    # signed heat method's normal field inconsistent (the whole field shrinks)
    for _ in range(len(c)):
        gap = P[i0] - P[i1]
        if np.linalg.norm(gap) <= 1e-12 * max(L, 1.0):
            break
        if gap @ T[i1] < 0 and i1 - 1 > i0 + 2:
            i1 -= 1
        elif gap @ T[i0] < 0 and i0 + 1 < i1 - 2:
            i0 += 1
        else:
            break
    keep = np.r_[np.arange(i0, i1 + 1), i0]
    bp = np.asarray(c.breakpoints)
    bp = bp[(bp > i0) & (bp < i1)] - i0
    m = {**c.meta, "closed": True, "closure": int(i1 - i0), "ends_on_boundary": [True, True]}
    return SurfaceCurve(c.points[keep], c.faces[keep], c.barycentric[keep], c.tangents[keep],
                        c.normals[keep], False, np.append(bp, i1 - i0), m)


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
    if not isinstance(surface, Surface):
        raise InvalidInput(f"surface must be a fabkit Surface, got {type(surface).__name__}")
    w = check_positive(width, "width", surface.units)
    if w >= surface.diagonal:
        raise InvalidInput(f"width must be smaller than the surface (bounding-box diagonal "
                           f"{surface.diagonal:.6g} {surface.units}), got {width!r}")
    tau = check_positive(tolerance, "tolerance")
    if tau >= 1.0:
        raise InvalidInput(f"tolerance is relative to the width and must be in (0, 1), got "
                           f"{tolerance!r} (0.07 = ±7%)")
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
