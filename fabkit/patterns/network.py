"""Geodesic gridshells: two families of geodesic planks crossing each other.

A gridshell of straight planks (laths) bent onto a freeform surface is two
families of geodesics (paper 1, §1: a plank that only bends about its weak axis
follows a geodesic of the surface). Planks of one family should keep their
spacing, and every plank of one family is bolted to the planks of the other
where they cross.

:func:`geodesic_network` builds the families in one of two ways.

* **Crossing angle** (``angle``): both families start from the centre of the
  surface, their central geodesics crossing there at ``angle`` and symmetric
  about the seed direction (by default the longest axis). Each family then grows
  plank by plank to both sides, as the evolution method of paper 1 §2.2 does for
  one family: the next geodesic approximates the curve at distance ``spacing``
  from the last one. Its start point lies at the end of a geodesic step of about
  ``spacing`` perpendicular to the last plank, taken where that plank has most room
  on the surface (so families reach into corners past the ends of any single seed
  curve), its start direction is the last plank's tangent parallel-transported
  along the step (§2.1, Fig. 3); then the step length and the launch angle are
  adjusted by least squares so that the distance to the previous plank stays near
  ``spacing`` along the whole overlap (``even=True``). The chain of steps is the
  seed curve of the family: planks are started along it, at adjusted stations
  and directions. Neighbour distances then vary only as the Jacobi equation
  w'' + K·w = 0 makes them; the minimum and maximum are reported.
* **Boundary points** (``boundary_points``): plank i of a family is the
  straightest geodesic from a chosen point to another (shooting on the launch
  angle; both points on the surface, typically on its boundary).

The crossings of every pair (plank i of one family with plank j of the other)
are found exactly on the mesh: the traced polylines are straight inside faces,
so two segments in the same face meet where the two lines meet in that face's
plane. Each crossing keeps the arc-length station on both planks, the 3D point
and the crossing angle.

Examples
--------
>>> from fabkit.geometry.builtin import cylinder
>>> s = cylinder(radius=500.0, height=600.0, angle=1.6, resolution=(17, 13))
>>> net = geodesic_network(s, spacing=150.0)
>>> len(net.family("A")) >= 3 and len(net.crossings) > 0
True
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize

from fabkit._util.arrays import as_float_array, check_positive, longest_run
from fabkit._util.arrays import frozen as _ro
from fabkit._util.arrays import unit as _unit
from fabkit.errors import GeometryError, InvalidInput
from fabkit.geometry.curves import Location, SurfaceCurve
from fabkit.geometry.geodesics import trace_geodesics, transport_vectors
from fabkit.geometry.surface import Surface
from fabkit.patterns.metrics import curve_distance
from fabkit.patterns.pattern import default_source, join_rays, reverse_curve

__all__ = ["Crossing", "GeodesicNetwork", "Plank", "geodesic_network", "grid_coverage",
           "read_boundary_points"]

FAMILIES = ("A", "B")
#: Samples per new plank at which the distance to the previous one is fitted.
_FIT_SAMPLES = 41
#: Candidate anchor points per plank for the perpendicular step to the next one.
_ANCHORS = 31


@dataclass(frozen=True, eq=False)
class Plank:
    """One geodesic plank of a network.

    Attributes
    ----------
    id : str
        ``"A1"`` … for family A, ``"B1"`` … for family B, numbered across the family.
    family : str
        ``"A"`` or ``"B"``.
    curve : SurfaceCurve
        The central geodesic (face ids, barycentrics, Darboux frame), boundary to
        boundary or between the chosen points.
    meta : dict
        How it was made: ``step`` (perpendicular step length from the previous
        plank), ``turn`` (launch-angle adjustment, rad), ``fit_rms`` (relative RMS of
        distance − spacing), ``neighbour_min`` / ``neighbour_max`` (distance to the
        previous plank over the overlap, model units).
    """

    id: str
    family: str
    curve: SurfaceCurve
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def length(self) -> float:
        """Arc length (model units)."""
        return self.curve.length


@dataclass(frozen=True)
class Crossing:
    """Where plank ``a`` (family A) crosses plank ``b`` (family B).

    Attributes
    ----------
    a, b : str
        Plank ids.
    station_a, station_b : float
        Arc length of the crossing along each plank from its first point (model units).
    point : (3,) float64
        The crossing on the mesh.
    angle : float
        Angle from the tangent of ``a`` to that of ``b`` in the tangent plane, radians
        in (0, π).
    face : int
        Mesh face holding the crossing.
    """

    a: str
    b: str
    station_a: float
    station_b: float
    point: NDArray[np.float64]
    angle: float
    face: int


@dataclass(frozen=True, eq=False)
class GeodesicNetwork:
    """Two families of geodesic planks and their crossings.

    Attributes
    ----------
    planks : tuple of Plank
        Family A first, then family B, each in order across the family.
    crossings : tuple of Crossing
        Sorted by (a, station_a).
    spacing : float
        Target distance between neighbouring planks of a family (model units).
    angle : float or None
        Crossing angle asked at the centre (radians), None for boundary points.
    units : str
    params, metrics : dict
        Parameters of the construction; measured neighbour distances, crossing angles.
    """

    planks: tuple[Plank, ...]
    crossings: tuple[Crossing, ...]
    spacing: float
    angle: float | None
    units: str
    params: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)

    def family(self, name: str) -> list[Plank]:
        """The planks of family ``"A"`` or ``"B"``, in order."""
        if name not in FAMILIES:
            raise InvalidInput(f"family must be 'A' or 'B', got {name!r}")
        return [p for p in self.planks if p.family == name]

    def plank(self, pid: str) -> Plank:
        """The plank with id ``pid``."""
        for p in self.planks:
            if p.id == pid:
                return p
        raise InvalidInput(f"no plank {pid!r} in this network; planks are "
                           f"{', '.join(p.id for p in self.planks[:20])}")

    def stations(self, pid: str) -> list[tuple[float, str, float, NDArray[np.float64]]]:
        """(station, partner id, partner station, point) of every crossing of a plank,
        sorted by station."""
        out = []
        for c in self.crossings:
            if c.a == pid:
                out.append((c.station_a, c.b, c.station_b, c.point))
            elif c.b == pid:
                out.append((c.station_b, c.a, c.station_a, c.point))
        return sorted(out, key=lambda r: r[0])

    def crossing_rows(self) -> list[dict[str, Any]]:
        """One row per plank and crossing (each crossing twice, once from each plank):
        ``plank, station, partner, partner_station, x, y, z`` in model units."""
        rows = []
        for p in self.planks:
            for st, partner, pst, x in self.stations(p.id):
                rows.append({"plank": p.id, "station": float(st), "partner": partner,
                             "partner_station": float(pst), "x": float(x[0]),
                             "y": float(x[1]), "z": float(x[2])})
        return rows


# ============================================================================ helpers
def _point_at(curve: SurfaceCurve, s: ArrayLike) -> NDArray[np.float64]:
    """xyz at arc-length stations ``s`` of a polyline (linear between samples)."""
    arc = curve.arc_length
    st = np.asarray(s, dtype=np.float64)
    return np.stack([np.interp(st, arc, curve.points[:, k]) for k in range(3)], -1)


def _trace_line(surface: Surface, start: Location, direction: NDArray[np.float64],
                length: float) -> SurfaceCurve:
    """The geodesic through ``start`` in ±``direction``, joined into one curve."""
    n = len(start)
    st = Location(np.concatenate([start.faces] * 2), np.concatenate([start.barycentric] * 2),
                  np.concatenate([start.points] * 2), np.concatenate([start.distance] * 2))
    d = np.asarray(direction, dtype=np.float64).reshape(n, 3)
    rays = trace_geodesics(surface, st, np.concatenate([d, -d]), np.full(2 * n, length))
    return join_rays(surface, rays[1], rays[0])


def _rotate(t: NDArray[np.float64], n: NDArray[np.float64], theta: float
            ) -> NDArray[np.float64]:
    """``t`` turned by ``theta`` about the normal ``n`` (counter-clockwise seen from +n)."""
    return math.cos(theta) * t + math.sin(theta) * np.cross(n, t)


def _end_location(curve: SurfaceCurve) -> Location:
    p = curve.points[-1:]
    return Location(curve.faces[-1:], curve.barycentric[-1:], p, np.zeros(1))


def _distances_to(prev: SurfaceCurve, curve: SurfaceCurve, m: int = _FIT_SAMPLES
                  ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Distance from ``m`` samples (evenly by arc length) of ``curve`` to ``prev``, and
    which samples have their foot inside ``prev`` (not beyond its ends)."""
    arc = curve.arc_length
    st = np.linspace(0.0, arc[-1], m)
    pts = _point_at(curve, st)
    idx = np.clip(np.searchsorted(arc, st), 0, len(curve) - 1)
    d, foot = curve_distance(pts, curve.normals[idx], prev)
    inside = (foot > 0.5) & (foot < len(prev) - 1.5)
    return d, inside


# ============================================================================ one family
class _Family:
    """Grows one family plank by plank from its central geodesic."""

    def __init__(self, surface: Surface, spacing: float, even: bool, ray: float,
                 max_planks: int) -> None:
        self.s = surface
        self.w = spacing
        self.even = even
        self.ray = ray
        self.max = max_planks
        self.n_traces = 0

    def _anchor_steps(self, prev: SurfaceCurve, side: float
                      ) -> tuple[list[int], list[SurfaceCurve]]:
        """Perpendicular steps of length ``spacing`` from candidate points of ``prev``;
        the index of the anchor chosen (middle of the longest run of steps that stay on
        the surface) and its step, or empty lists when no step stays on it."""
        arc = prev.arc_length
        if arc[-1] <= 0:
            return [], []
        targets = np.linspace(0.0, arc[-1], _ANCHORS + 2)[1:-1]
        idx = np.unique(np.clip(np.searchsorted(arc, targets), 0, len(prev) - 1))
        T, N = prev.tangents[idx], prev.normals[idx]
        perp = side * np.cross(N, T)
        loc = Location(prev.faces[idx], prev.barycentric[idx], prev.points[idx],
                       np.zeros(len(idx)))
        steps = trace_geodesics(self.s, loc, perp, np.full(len(idx), 1.5 * self.w))
        self.n_traces += len(idx)
        ok = np.array([not g.hit_boundary for g in steps])
        if not ok.any():
            return [], []
        # the longest run of consecutive good anchors; its middle
        best_start, best = longest_run(ok)
        mid = best_start + best // 2
        return [int(idx[mid])], [steps[mid]]

    def _candidate(self, prev: SurfaceCurve, anchor: int, side: float, a: float,
                   theta: float) -> SurfaceCurve | None:
        """The geodesic started ``a·spacing`` across ``prev`` from ``anchor``, launched
        along the transported tangent turned by ``theta``."""
        loc = Location(prev.faces[anchor:anchor + 1], prev.barycentric[anchor:anchor + 1],
                       prev.points[anchor:anchor + 1], np.zeros(1))
        T, N = prev.tangents[anchor], prev.normals[anchor]
        step = trace_geodesics(self.s, loc, side * np.cross(N, T)[None], [a * self.w])[0]
        self.n_traces += 1
        if step.hit_boundary or len(step) < 2:
            return None
        V = np.asarray(transport_vectors(self.s, step, T))[-1]
        n1 = step.normals[-1]
        d = _rotate(V, n1, theta)
        line = _trace_line(self.s, _end_location(step), d[None], self.ray)
        self.n_traces += 2
        if line.length < 1e-6 * self.w:
            return None
        # orient like prev (planks of one family run the same way)
        if float(line.tangents[line.meta["start_index"]] @ V) < 0:
            line = reverse_curve(self.s, line)
        line.meta.update(step=a * self.w, turn=theta)
        return line

    def _residual(self, prev: SurfaceCurve, anchor: int, side: float,
                  x: NDArray[np.float64]) -> NDArray[np.float64]:
        c = self._candidate(prev, anchor, side, float(x[0]), float(x[1]))
        if c is None:
            return np.full(_FIT_SAMPLES, 1.0)
        d, inside = _distances_to(prev, c)
        return np.where(inside, (d - self.w) / self.w, 0.0)

    def next(self, prev: SurfaceCurve, side: float) -> SurfaceCurve | None:
        anchors, _ = self._anchor_steps(prev, side)
        if not anchors:
            return None
        anchor = anchors[0]
        x = np.array([1.0, 0.0])
        if self.even:
            res = optimize.least_squares(
                lambda v: self._residual(prev, anchor, side, v), x,
                bounds=([0.6, -0.35], [1.4, 0.35]), diff_step=1e-2, max_nfev=15,
                ftol=1e-3, xtol=1e-3,
                x_scale=[0.1, 0.05])
            if self._candidate(prev, anchor, side, *res.x) is not None:
                x = res.x
        c = self._candidate(prev, anchor, side, float(x[0]), float(x[1]))
        if c is None:
            return None
        d, inside = _distances_to(prev, c)
        if not inside.any():
            return None  # the new plank does not run beside the last one
        c.meta.update(fit_rms=float(np.sqrt(np.mean(((d[inside] - self.w) / self.w) ** 2))),
                      neighbour_min=float(d[inside].min()),
                      neighbour_max=float(d[inside].max()))
        return c

    def grow(self, central: SurfaceCurve, min_length: float) -> list[SurfaceCurve]:
        left: list[SurfaceCurve] = []
        right: list[SurfaceCurve] = []
        for side, out in ((1.0, left), (-1.0, right)):
            prev = central
            while len(left) + len(right) + 1 < self.max:
                nxt = self.next(prev, side)
                if nxt is None or nxt.length < min_length:
                    break
                out.append(nxt)
                prev = nxt
        return [*right[::-1], central, *left]


# ============================================================================ boundary points
def _shoot(surface: Surface, p: NDArray[np.float64], q: NDArray[np.float64],
           tol_miss: float) -> SurfaceCurve:
    """The straightest geodesic from ``p`` that passes ``q``, cut there."""
    loc = surface.locate(p[None])
    n = surface.normal_at(loc.faces, loc.barycentric)[0]
    d0 = q - loc.points[0]
    d0 = d0 - (d0 @ n) * n
    if np.linalg.norm(d0) <= tol_miss:
        raise InvalidInput(f"boundary points {p.tolist()} and {q.tolist()} coincide; give "
                           "two different points per plank")
    t0 = _unit(d0)
    length = 3.0 * float(np.linalg.norm(q - p)) + tol_miss

    def trace(phi: float) -> SurfaceCurve:
        return trace_geodesics(surface, loc, _rotate(t0, n, phi)[None], [length])[0]

    def miss(phi: float) -> float:
        c = trace(phi)
        d, _ = curve_distance(q[None], n[None], c)
        return float(d[0])

    res = optimize.minimize_scalar(miss, bounds=(-1.2, 1.2), method="bounded",
                                   options={"xatol": 1e-7})
    c = trace(float(res.x))
    d, foot = curve_distance(q[None], n[None], c)
    if d[0] > tol_miss:
        raise GeometryError(f"no straightest geodesic from {np.round(p, 3).tolist()} passes "
                            f"{np.round(q, 3).tolist()}: the closest one misses it by "
                            f"{d[0]:.4g} {surface.units}; choose points a geodesic can join "
                            "(both on the surface, not behind a hole)")
    k = math.floor(float(foot[0]))
    k = min(max(k, 0), len(c) - 2)
    keep = k + 2
    pts = np.array(c.points[:keep])
    pts[-1] = c.points[k] + (foot[0] - k) * (c.points[k + 1] - c.points[k])
    bary = np.array(c.barycentric[:keep])
    bary[-1] = surface.barycentric(c.faces[k:k + 1], pts[-1:])[0]
    faces = np.array(c.faces[:keep])
    faces[-1] = c.faces[k]
    return SurfaceCurve(pts, faces, bary, c.tangents[:keep], c.normals[:keep],
                        hit_boundary=False, meta={**c.meta, "method": "boundary_points"})


# ============================================================================ crossings
def _segments(curves: list[SurfaceCurve]) -> tuple[NDArray[Any], ...]:
    """All polyline segments: curve index, segment index, face, start, end, start arc."""
    ci, si, fi, p0, p1, s0 = [], [], [], [], [], []
    for k, c in enumerate(curves):
        m = len(c) - 1
        if m < 1:
            continue
        ci.append(np.full(m, k))
        si.append(np.arange(m))
        fi.append(np.asarray(c.faces[:-1]))
        p0.append(c.points[:-1])
        p1.append(c.points[1:])
        s0.append(c.arc_length[:-1])
    if not ci:
        z = np.zeros(0, np.int64)
        return z, z, z, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    return (np.concatenate(ci), np.concatenate(si), np.concatenate(fi), np.concatenate(p0),
            np.concatenate(p1), np.concatenate(s0))


def crossings(surface: Surface, fam_a: list[Plank], fam_b: list[Plank],
              eps: float = 1e-9) -> list[Crossing]:
    """Crossings of every plank of ``fam_a`` with every plank of ``fam_b`` (exact on the
    mesh: segments in one face meet where their lines meet in its plane).

    Parameters
    ----------
    surface : Surface
    fam_a, fam_b : list of Plank
    eps : float
        Slack on the segment parameters (a crossing on an edge is found from both faces
        and kept once).

    Returns
    -------
    list of Crossing
    """
    ca, _, fa, a0, a1, ra = _segments([p.curve for p in fam_a])
    cb, _, fb, b0, b1, rb = _segments([p.curve for p in fam_b])
    if not len(ca) or not len(cb):
        return []
    ob = np.argsort(fb, kind="stable")
    fb_sorted = fb[ob]
    lo = np.searchsorted(fb_sorted, fa, side="left")
    hi = np.searchsorted(fb_sorted, fa, side="right")
    cnt = hi - lo
    ia = np.repeat(np.arange(len(ca)), cnt)
    if not len(ia):
        return []
    offs = np.arange(len(ia)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    ib = ob[np.repeat(lo, cnt) + offs]
    n = surface.face_normals[fa[ia]]
    u = a1[ia] - a0[ia]
    v = b1[ib] - b0[ib]
    w = b0[ib] - a0[ia]
    den = np.einsum("ij,ij->i", np.cross(u, v), n)
    lu = np.linalg.norm(u, axis=1)
    lv = np.linalg.norm(v, axis=1)
    ok = np.abs(den) > 1e-12 * np.maximum(lu * lv, 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.einsum("ij,ij->i", np.cross(w, v), n) / den
        s = np.einsum("ij,ij->i", np.cross(w, u), n) / den
    hit = ok & (t >= -eps) & (t <= 1 + eps) & (s >= -eps) & (s <= 1 + eps)
    out: list[Crossing] = []
    seen: dict[tuple[int, int], list[float]] = {}
    merge = 1e-7 * surface.diagonal
    for k in np.nonzero(hit)[0].tolist():
        i, j = int(ia[k]), int(ib[k])
        tk, sk = float(np.clip(t[k], 0, 1)), float(np.clip(s[k], 0, 1))
        st_a = float(ra[i] + tk * lu[k])
        st_b = float(rb[j] + sk * lv[k])
        key = (int(ca[i]), int(cb[j]))
        if any(abs(st_a - x) <= merge for x in seen.get(key, [])):
            continue  # the same crossing seen from the face on the other side of an edge
        seen.setdefault(key, []).append(st_a)
        x = a0[i] + tk * u[k]
        nn = n[k]
        ang = math.atan2(float(np.cross(u[k], v[k]) @ nn), float(u[k] @ v[k]))
        out.append(Crossing(fam_a[key[0]].id, fam_b[key[1]].id, st_a, st_b, _ro(x),
                            abs(ang), int(fa[i])))
    out.sort(key=lambda c: (FAMILIES.index(c.a[0]), int(c.a[1:]), c.station_a))
    return out


# ============================================================================ the network
def _family_ids(name: str, curves: list[SurfaceCurve]) -> list[Plank]:
    return [Plank(f"{name}{i + 1}", name, c, dict(c.meta)) for i, c in enumerate(curves)]


def _drop_loose(planks: list[Plank], xs: list[Crossing], min_crossings: int
                ) -> tuple[list[Plank], list[Crossing], list[dict[str, Any]]]:
    """Leave out planks with fewer than ``min_crossings`` bolts (they hold nothing),
    repeatedly, since leaving one out takes bolts from its partners."""
    dropped: list[dict[str, Any]] = []
    while True:
        count = {p.id: 0 for p in planks}
        for c in xs:
            count[c.a] += 1
            count[c.b] += 1
        loose = {pid for pid, k in count.items() if k < min_crossings}
        if not loose:
            return planks, xs, dropped
        for p in planks:
            if p.id in loose:
                dropped.append({"id": p.id, "length": p.length, "crossings": count[p.id],
                                "reason": f"fewer than {min_crossings} crossings"})
        planks = [p for p in planks if p.id not in loose]
        xs = [c for c in xs if c.a not in loose and c.b not in loose]


def read_boundary_points(path: str | os.PathLike[str], scale: float = 1.0) -> tuple[
        tuple[NDArray[np.float64], NDArray[np.float64]],
        tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Boundary points of planks from a text file, for ``geodesic_network``.

    One plank a row: ``family x0 y0 z0 x1 y1 z1`` — family ``A`` or ``B``, the
    plank's start and end point; separated by commas or white space; blank lines,
    ``#`` comments and a header row starting with ``family`` are skipped. Rows of a
    family keep their order (plank i of the family is its i-th row).

    Parameters
    ----------
    path : path-like
    scale : float
        Multiplies the coordinates (model units → the surface's units).

    Returns
    -------
    ((a_from, a_to), (b_from, b_to)) : (n, 3) float64 arrays

    Raises
    ------
    InvalidInput
        A missing file, a row that is not a family and six numbers (its line number
        named), a family without rows.
    """
    p = Path(path)
    if not p.is_file():
        raise InvalidInput(f"points file {str(p)!r} does not exist; give a text file with "
                           "one plank a row: family x0 y0 z0 x1 y1 z1")
    rows: dict[str, list[list[float]]] = {f: [] for f in FAMILIES}
    for no, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
        text = line.split("#", 1)[0].replace(",", " ").split()
        if not text or (not rows["A"] and not rows["B"] and text[0].lower() == "family"):
            continue
        fam = text[0].upper()
        try:
            vals = [float(v) for v in text[1:]]
        except ValueError:
            vals = []
        if fam not in rows or len(vals) != 6 or not all(math.isfinite(v) for v in vals):
            raise InvalidInput(f"points file {str(p)!r}, line {no}: expected 'family x0 y0 "
                               f"z0 x1 y1 z1' (family A or B, six numbers), got "
                               f"{line.strip()[:80]!r}")
        rows[fam].append(vals)
    for f in FAMILIES:
        if not rows[f]:
            raise InvalidInput(f"points file {str(p)!r} has no plank of family {f}; give at "
                               f"least one row '{f} x0 y0 z0 x1 y1 z1'")
    arr = {f: np.asarray(rows[f], dtype=np.float64) * float(scale) for f in FAMILIES}
    return ((arr["A"][:, :3], arr["A"][:, 3:]), (arr["B"][:, :3], arr["B"][:, 3:]))


def geodesic_network(surface: Surface, *, spacing: float, angle: float | None = None,
                     boundary_points: Any = None, direction: str | ArrayLike = "longest",
                     even: bool = True, min_crossings: int | None = None,
                     max_planks: int = 500) -> GeodesicNetwork:
    """Two families of geodesic planks crossing at ``angle`` or between chosen points.

    Parameters
    ----------
    surface : Surface
    spacing : float
        Distance between neighbouring planks of a family, model units, > 0 and smaller
        than the surface.
    angle : float, optional
        Crossing angle of the two families at the centre, radians in [10°, 170°]
        (default π/2). Not with ``boundary_points``.
    boundary_points : pair of pairs of (n, 3) float, optional
        ``((a_from, a_to), (b_from, b_to))``: plank i of family A runs from
        ``a_from[i]`` to ``a_to[i]`` (likewise B). The planks are then the geodesics
        between those points; ``spacing`` is only the reference for the report.
    direction : str or (3,) float
        Seed direction at the centre, the bisector of the two families (see
        :func:`fabkit.patterns.default_source`).
    even : bool
        Adjust each plank's start (step length) and launch angle so its distance to
        the previous plank stays near ``spacing`` (least squares); False keeps step
        = spacing and the transported direction.
    min_crossings : int, optional
        Planks with fewer crossings are left out (reported in ``metrics["dropped"]``);
        default 2 with ``angle`` (a plank held by one bolt holds nothing), 0 with
        ``boundary_points`` (the planks asked for are kept).
    max_planks : int
        Limit of planks per family.

    Returns
    -------
    GeodesicNetwork

    Raises
    ------
    InvalidInput
        Bad spacing (≤ 0, or so large that a family has fewer than two planks),
        bad angle, both ``angle`` and ``boundary_points``, malformed point arrays.
    GeometryError
        Boundary points no geodesic joins.
    """
    w = check_positive(spacing, "spacing", surface.units)
    if min_crossings is None:
        min_crossings = 0 if boundary_points is not None else 2
    if int(min_crossings) != min_crossings or min_crossings < 0:
        raise InvalidInput(f"min_crossings must be an integer >= 0, got {min_crossings!r}")
    if angle is not None and boundary_points is not None:
        raise InvalidInput("give either angle (crossing angle at the centre) or "
                           "boundary_points (where each plank starts and ends), not both")
    diag = surface.diagonal
    if w >= diag:
        raise InvalidInput(f"spacing {w:g} {surface.units} is larger than the surface (its "
                           f"bounding-box diagonal is {diag:.6g} {surface.units}); give a "
                           "spacing of a fraction of the surface's size")
    params: dict[str, Any] = {"spacing": w, "even": bool(even), "min_crossings": min_crossings}
    fams: dict[str, list[SurfaceCurve]] = {}
    n_traces = 0
    if boundary_points is not None:
        try:
            pairs = [(as_float_array(f, (-1, 3), f"boundary_points {n} from"),
                      as_float_array(t, (-1, 3), f"boundary_points {n} to"))
                     for n, (f, t) in zip(FAMILIES, boundary_points, strict=True)]
        except (TypeError, ValueError) as exc:
            if isinstance(exc, InvalidInput):
                raise
            raise InvalidInput("boundary_points must be ((a_from, a_to), (b_from, b_to)), "
                               f"each an (n, 3) array of points: {exc}") from None
        for name, (f, t) in zip(FAMILIES, pairs, strict=True):
            if len(f) != len(t) or len(f) == 0:
                raise InvalidInput(f"boundary_points of family {name}: as many start as end "
                                   f"points (at least one) are needed, got {len(f)} and "
                                   f"{len(t)}")
            fams[name] = [_shoot(surface, p, q, 1e-4 * w) for p, q in zip(f, t, strict=True)]
        params.update(method="boundary_points")
        ang = None
    else:
        ang = math.pi / 2 if angle is None else float(angle)
        if not (math.radians(10) <= ang <= math.radians(170)):
            raise InvalidInput(f"angle must be between 10° and 170° (in radians "
                               f"{math.radians(10):.4f} … {math.radians(170):.4f}), got "
                               f"{angle!r}")
        src = default_source(surface, direction)
        c0 = src.meta["start_index"]
        t0, n0 = src.tangents[c0], src.normals[c0]
        # start both central planks inside a face (its centroid), never at a vertex: there
        # two rays leaving in ±d would not make one straightest geodesic (θ/2 rule)
        f0 = src.faces[c0:c0 + 1]
        b0 = np.full((1, 3), 1.0 / 3.0)
        loc0 = Location(f0, b0, surface.point_at(f0, b0), np.zeros(1))
        ray = 2.0 * diag
        grower = _Family(surface, w, even, ray, int(max_planks))
        for name, sign in zip(FAMILIES, (-1.0, 1.0), strict=True):
            d = _rotate(t0, n0, sign * ang / 2)
            central = _trace_line(surface, loc0, d[None], ray)
            central.meta.update(step=0.0, turn=0.0)
            fams[name] = grower.grow(central, min_length=0.5 * w)
        n_traces = grower.n_traces
        params.update(method="angle", angle=ang, direction=direction if isinstance(
            direction, str) else np.asarray(direction, float).tolist())
    for name in FAMILIES:
        if len(fams[name]) < 2 and boundary_points is None:
            raise InvalidInput(f"spacing {w:g} {surface.units} is larger than the surface "
                               f"across family {name}: no second plank fits beside the "
                               f"central one; give a smaller spacing")
    pa, pb = _family_ids("A", fams["A"]), _family_ids("B", fams["B"])
    xs = crossings(surface, pa, pb)
    planks, xs, dropped = _drop_loose(pa + pb, xs, int(min_crossings))
    if not xs:
        raise GeometryError("the two families of planks do not cross on this surface; give "
                            "another angle or other boundary points")
    metrics = _metrics(planks, xs, w)
    metrics.update(dropped=dropped, traces=n_traces)
    metrics.update(grid_coverage(surface, planks, max(w, metrics["neighbour_max"] or 0.0)))
    return GeodesicNetwork(tuple(planks), tuple(xs), w, ang, surface.units, params, metrics)


def grid_coverage(surface: Surface, planks: list[Plank] | tuple[Plank, ...],
                  spacing: float, corner_angle: float = math.radians(150.0)
                  ) -> dict[str, Any]:
    """How much of the surface, and of its corners, the grid of planks covers.

    Inside a cell of the grid every point is within half the local spacing of a plank
    of each family (the cell's two pairs of sides are planks of the two families).
    A vertex counts as covered when it lies within ``spacing / 2`` of a plank of family A
    and of one of family B (beyond a plank's free end its cells stop); faces count by
    the share of their covered corners, weighted by area. Corners are boundary
    vertices whose interior angle (sum of the face angles there) is below
    ``corner_angle``: where a single seed curve does not reach, the families must.

    Parameters
    ----------
    surface : Surface
    planks : sequence of Plank
    spacing : float
        The largest distance between neighbouring planks (model units).
    corner_angle : float
        Interior angle below which a boundary vertex is a corner, radians.

    Returns
    -------
    dict
        ``grid_coverage`` (share of the area covered), ``n_corners``,
        ``corners_covered`` (corners whose vertex is covered), ``corner_coverage``
        (share of the area within one spacing of a corner that is covered; None
        without corners).
    """
    from fabkit.patterns.metrics import end_on_boundary
    V = surface.vertices
    near = {f: np.zeros(len(V), bool) for f in FAMILIES}
    for p in planks:
        d, foot = curve_distance(V, surface.vertex_normals, p.curve)
        a, b = end_on_boundary(surface, p.curve)
        end = ((foot <= 1e-9) & (not a)) | ((foot >= len(p.curve) - 1 - 1e-9) & (not b))
        near[p.family] |= (d <= 0.5 * spacing) & ~end
    cov = near["A"] & near["B"]
    fa = surface.face_areas
    share = cov[surface.faces].mean(1)
    out: dict[str, Any] = {"grid_coverage": float((share * fa).sum() / fa.sum())}
    corners = np.nonzero(surface.is_boundary_vertex
                         & (surface.vertex_angle_sums < corner_angle))[0]
    out["n_corners"] = len(corners)
    out["corners_covered"] = int(cov[corners].sum())
    if len(corners):
        cen = V[surface.faces].mean(1)
        from scipy.spatial import cKDTree
        dist, _ = cKDTree(V[corners]).query(cen)
        sel = dist <= spacing
        out["corner_coverage"] = (float((share[sel] * fa[sel]).sum() / fa[sel].sum())
                                  if sel.any() else None)
    else:
        out["corner_coverage"] = None
    return out


def _metrics(planks: list[Plank], xs: list[Crossing], w: float) -> dict[str, Any]:
    lo = [p.meta["neighbour_min"] for p in planks if "neighbour_min" in p.meta]
    hi = [p.meta["neighbour_max"] for p in planks if "neighbour_max" in p.meta]
    angs = np.array([c.angle for c in xs])
    count: dict[str, int] = {p.id: 0 for p in planks}
    for c in xs:
        count[c.a] += 1
        count[c.b] += 1
    return {"planks": {f: sum(p.family == f for p in planks) for f in FAMILIES},
            "crossings": len(xs),
            "crossings_per_plank": count,
            "length_total": float(sum(p.length for p in planks)),
            "length_max": float(max(p.length for p in planks)),
            "neighbour_min": float(min(lo)) if lo else None,
            "neighbour_max": float(max(hi)) if hi else None,
            "neighbour_min_rel": float(min(lo)) / w if lo else None,
            "neighbour_max_rel": float(max(hi)) / w if hi else None,
            "angle_min": float(angs.min()), "angle_max": float(angs.max())}
