"""Segmentation into patches, each covered by one geodesic family (paper 1, §2.2).

Neighbouring geodesics spread or converge as the Gaussian curvature says (Jacobi
fields, w'' + K·w = 0), so on a surface whose curvature changes a lot one family of
geodesics cannot keep the strip width everywhere. Paper 1 (§2.2, Figs. 4–6) answers
with the piecewise-geodesic vector fields of Pottmann et al. 2010: a family of curves
that are geodesic in pieces, whose tangent field jumps across *breakpoint paths*; the
surface is cut along those paths into patches in each of which one unbroken family of
geodesics holds the width, and every patch gets its own pattern (evolution, Fig. 6, or
parallel transport, Fig. 4). :func:`segment` does exactly that:

1. **Grow a piecewise-geodesic family** on the region: the evolution of
   :func:`fabkit.patterns.pattern.evolve` from a source geodesic; where a curve leaves
   the width band it gets a breakpoint and continues as a new geodesic piece, and
   corresponding breakpoints of successive curves form the breakpoint paths.
2. **Cut along the breakpoint paths.** Each path (a chain of breakpoints, or a lone
   breakpoint, which is a path across its own strips) is drawn on the mesh, its ends
   continued as geodesics by ``reach`` (default 1.5 widths: from the last curve to
   the boundary, or across the source curve, which never breaks) — and to the
   boundary if the short cuts separate nothing. The part of the region that no curve
   of the family reaches (no panel within half a width) is cut off too: one family
   does not hold there at all. The edge-connected pieces that remain are the patches
   (pieces below ``min_faces`` join the neighbour they share most edges with; the
   faces under a cut go to the side most of their neighbours are on).
3. **A pattern per patch**: evolution or parallel transport (or the level-set
   method) on the patch alone. For the evolution the best of several candidates is
   kept: the evolution from the cut family's direction, the same family moved across
   so that its panels reach both patch borders (where the first leaves more than τ of
   the patch bare), parallel transport with its samples centred on the patch, and,
   where none holds, the one geodesic whose panel covers most of the patch; a family
   that holds beats one that does not, then the larger coverage within tolerance
   wins. A patch *holds* when its pattern's width deviation
   (:func:`fabkit.patterns.pattern.pattern_metrics`, distance to the nearest
   neighbour curve) stays within ``tolerance`` and, for the evolution, no curve needs
   a breakpoint (every curve is one geodesic). A patch that does not hold is grown
   and cut again (its own evolution is the family of step 1), until every patch
   holds, nothing separates, or ``max_patches`` is reached.
4. **Coverage within tolerance** (:func:`coverage_within`, ``metrics
   ["coverage_within"]``): the share of the surface within w·(1 + τ)/2 of a curve
   whose strip width there holds ±τ (or whose panel edge is free, at a seam or the
   boundary).
5. **Seams**: where two patches meet, their panels meet at an angle; every seam is
   reported with its length and the angle between the two families' directions
   (``Segmentation.seams``).

With ``labels`` the patches are given (one number per face) and only step 3 runs.

Every patch keeps a sub-:class:`~fabkit.geometry.surface.Surface` (its faces, vertices
renumbered, face order and corner order kept, so barycentrics carry over unchanged) and
the map back to the parent's faces and vertices; :meth:`Segmentation.as_pattern` gives
all patches' curves as one :class:`~fabkit.patterns.pattern.Pattern` on the parent (what
the panels pipeline builds strips from).

Examples
--------
>>> from fabkit.geometry.builtin import two_lobes
>>> s = two_lobes(resolution=(21, 11))
>>> seg = segment(s, width=400.0, labels=(s.vertices[s.faces].mean(1)[:, 0] > 0))
>>> len(seg.patches), seg.patches[0].surface.n_faces + seg.patches[1].surface.n_faces
(2, 400)
"""

from __future__ import annotations

import itertools
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from fabkit._util.arrays import check_indices, check_positive
from fabkit._util.arrays import frozen as _ro
from fabkit._util.arrays import unit as _unit
from fabkit._util.fileio import atomic_write
from fabkit._util.jsonable import to_jsonable as _jsonable
from fabkit.errors import FabkitError, InvalidInput
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.surface import Surface
from fabkit.patterns.curves import default_source
from fabkit.patterns.evolution import evolve
from fabkit.patterns.metrics import _coverage, pattern_metrics
from fabkit.patterns.value import Pattern, _fingerprint

__all__ = ["FORMAT", "Patch", "Segmentation", "boundary_polylines", "coverage_within",
           "segment", "sub_surface"]

FORMAT = "fabkit.segmentation/1"
METHODS = ("evolution", "parallel-transport", "level-set")


# ============================================================================ sub-surfaces
def sub_surface(surface: Surface, faces: ArrayLike, name: str | None = None
                ) -> tuple[Surface, NDArray[np.int64]]:
    """The surface made of a subset of faces, and its vertex map.

    Face ``i`` of the result is parent face ``faces[i]`` with the same corner order, so
    a point with barycentrics ``b`` in sub-face ``i`` is the point with the same ``b``
    in parent face ``faces[i]``.

    Parameters
    ----------
    surface : Surface
    faces : (k,) int
        Parent face ids (k ≥ 1, no repeats).

    Returns
    -------
    sub : Surface
    vertex_map : (n_sub,) int64
        Parent vertex id of every sub-surface vertex.

    Raises
    ------
    InvalidInput
        No faces, ids out of range or repeated.
    """
    f = check_indices(np.asarray(faces).reshape(-1), surface.n_faces, "patch faces", "faces")
    if f.size == 0:
        raise InvalidInput("a patch needs at least one face, got none; drop the empty "
                           "patch or give it faces")
    if np.unique(f).size != f.size:
        raise InvalidInput("patch faces must not repeat a face id")
    vmap, inv = np.unique(surface.faces[f], return_inverse=True)
    sub = Surface(surface.vertices[vmap], inv.reshape(-1, 3).astype(np.int64),
                  units=surface.units, name=name or f"{surface.name}-patch")
    return sub, vmap.astype(np.int64)


def _face_graph(surface: Surface, faces: NDArray[np.int64]) -> sp.csr_matrix:
    pos = np.full(surface.n_faces, -1, dtype=np.int64)
    pos[faces] = np.arange(len(faces))
    adj = surface.face_adjacency[faces]
    ok = (adj >= 0) & (pos[np.maximum(adj, 0)] >= 0)
    rows = np.repeat(np.arange(len(faces)), 3)[ok.ravel()]
    cols = pos[adj[ok]]
    return sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(faces),) * 2)


def _components(surface: Surface, faces: NDArray[np.int64]) -> list[NDArray[np.int64]]:
    """Edge-connected components of a face set, largest first."""
    n, lab = connected_components(_face_graph(surface, faces), directed=False)
    comps = [faces[lab == i] for i in range(n)]
    comps.sort(key=lambda c: -len(c))
    return comps


# ============================================================================ boundaries
def _edge_chains(surface: Surface, cut: NDArray[np.bool_]) -> list[NDArray[np.float64]]:
    """Chains of the unique edges marked in ``cut`` (see :func:`boundary_polylines`)."""
    E = surface.edges_unique[cut]
    if len(E) == 0:
        return []
    nv = surface.n_vertices
    deg = np.bincount(E.ravel(), minlength=nv)
    inc: dict[int, list[int]] = {}
    for i, (a, b) in enumerate(E.tolist()):
        inc.setdefault(a, []).append(i)
        inc.setdefault(b, []).append(i)
    used = np.zeros(len(E), bool)
    V = surface.vertices
    out: list[NDArray[np.float64]] = []

    def walk(v0: int, e0: int) -> list[int]:
        chain = [v0]
        v, e = v0, e0
        while True:
            used[e] = True
            a, b = E[e]
            v = int(b if a == v else a)
            chain.append(v)
            if deg[v] != 2:
                break
            nxt = [k for k in inc[v] if not used[k]]
            if not nxt:
                break
            e = nxt[0]
        return chain

    ends = [v for v in inc if deg[v] != 2]
    for v in sorted(ends):
        for e in inc[v]:
            if not used[e]:
                out.append(V[walk(v, e)])
    for e in range(len(E)):  # closed loops
        if not used[e]:
            out.append(V[walk(int(E[e, 0]), e)])
    out.sort(key=lambda p: -float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()))
    return [_ro(p) for p in out]


def _between(surface: Surface, lab: NDArray[np.int64]) -> NDArray[np.bool_]:
    """(e,) unique edges whose two faces carry different labels."""
    ef = surface.edge_faces
    inner = (ef[:, 0] >= 0) & (ef[:, 1] >= 0)
    cut = np.zeros(len(ef), bool)
    cut[inner] = lab[ef[inner, 0]] != lab[ef[inner, 1]]
    return cut


def boundary_polylines(surface: Surface, labels: ArrayLike) -> list[NDArray[np.float64]]:
    """Polylines along the mesh edges between faces of different labels.

    Parameters
    ----------
    surface : Surface
    labels : (m,) int

    Returns
    -------
    list of (k, 3) float64
        Chains of edges; a chain ends where three or more labels meet or at the mesh
        boundary; closed chains repeat their first point. Sorted longest first.
    """
    return _edge_chains(surface, _between(surface, np.asarray(labels).reshape(-1)))


# ============================================================================ values
@dataclass(frozen=True, eq=False)
class Patch:
    """One patch of a :class:`Segmentation`.

    Attributes
    ----------
    faces : (k,) int64
        Parent face ids; sub-surface face ``i`` is parent face ``faces[i]``.
    vertex_map : (n_sub,) int64
        Parent vertex id of every sub-surface vertex.
    surface : Surface
        The sub-surface.
    pattern : Pattern or None
        The patch's pattern (on ``surface``); None where none could be made (the
        reason is in ``metrics["error"]``).
    metrics : dict
        ``area``, ``n_strips``, ``width_deviation_max``, ``fraction_within``,
        ``n_breakpoints``, ``coverage``, ``within_tolerance`` and, for the level-set
        method, ``kappa_rms``.
    label : int
    """

    faces: NDArray[np.int64]
    vertex_map: NDArray[np.int64]
    surface: Surface
    pattern: Pattern | None
    metrics: dict[str, Any]
    label: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "faces", _ro(self.faces, np.int64))
        object.__setattr__(self, "vertex_map", _ro(self.vertex_map, np.int64))

    def to_parent(self, curve: SurfaceCurve) -> SurfaceCurve:
        """A curve of this patch expressed on the parent surface (face ids mapped; the
        barycentrics, points and frames are unchanged)."""
        return SurfaceCurve(curve.points, self.faces[np.asarray(curve.faces)],
                            curve.barycentric, curve.tangents, curve.normals,
                            curve.hit_boundary, curve.breakpoints,
                            {**curve.meta, "patch": self.label})


@dataclass(frozen=True, eq=False)
class Segmentation:
    """Patches of a surface with one pattern each.

    Attributes
    ----------
    patches : tuple of Patch
    labels : (m,) int64
        Patch index of every parent face.
    boundaries : tuple of (k, 3) float64
        Polylines between patches (where strips end).
    params : dict
    metrics : dict
        ``n_patches``, ``coverage_within`` (:func:`coverage_within` over all patches),
        ``panel_coverage`` (within w·(1 + τ)/2 of a curve at all), ``all_within``,
        ``area_within`` (share of the area in patches
        that hold), ``whole`` (the single-family result on the whole surface,
        automatic mode), ``patches`` (per-patch metrics), ``n_splits``, ``cuts``
        (breakpoint paths cut along, per split), ``boundary_length``.
    units : str
    surface_id : str
    seams : tuple of dict
        One per pair of neighbouring patches: ``patches`` (a, b), ``length`` (model
        units), ``angle_mean`` / ``angle_max`` (radians, in [0, π/2]: the angle between
        the two families' curve directions along the seam, length-weighted mean and
        maximum; None where a patch has no pattern), ``polylines`` (list of (k, 3)).
    """

    patches: tuple[Patch, ...]
    labels: NDArray[np.int64]
    boundaries: tuple[NDArray[np.float64], ...]
    params: dict[str, Any]
    metrics: dict[str, Any]
    units: str = "mm"
    surface_id: str = ""
    seams: tuple[dict[str, Any], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "seams", tuple(self.seams))
        object.__setattr__(self, "patches", tuple(self.patches))
        object.__setattr__(self, "labels", _ro(self.labels, np.int64))
        object.__setattr__(self, "boundaries", tuple(_ro(b).reshape(-1, 3)
                                                     for b in self.boundaries))

    def __len__(self) -> int:
        return len(self.patches)

    def curves(self) -> list[SurfaceCurve]:
        """All patterns' curves on the parent surface, patch by patch."""
        return [p.to_parent(c) for p in self.patches if p.pattern is not None
                for c in p.pattern.curves]

    def coverage(self, surface: Surface) -> dict[str, float]:
        """Panel coverage of the parent ``surface`` within tolerance
        (:func:`coverage_within` over all patches' curves, each curve's widths measured
        inside its patch)."""
        curves: list[SurfaceCurve] = []
        widths: list[NDArray[np.float64]] = []
        held: list[bool] = []
        for p in self.patches:
            if p.pattern is None:
                continue
            one = bool(p.metrics.get("single_strip") and p.metrics["within_tolerance"])
            for i, c in enumerate(p.pattern.curves):
                curves.append(p.to_parent(c))
                widths.append(p.pattern.nearest_widths(i)
                              if i < len(p.pattern.neighbour_widths)
                              else np.full(len(c), np.nan))
                held.append(one)
        if not curves:
            return {"coverage_within": 0.0, "coverage": 0.0, "width_off_area": 0.0}
        return coverage_within(surface, curves, widths, held, float(self.params["width"]),
                               float(self.params["tolerance"]))

    def as_pattern(self, surface: Surface) -> Pattern:
        """All patches' curves as one :class:`Pattern` on the parent ``surface``.

        Widths stay those measured inside each patch (neighbours across a seam belong to
        different families and are no strip); ``params["rows"]`` are the patches' rows
        one after the other, ``params["patch_of_curve"]`` the patch of every curve;
        ``metrics`` pools the patches' samples (``width_deviation_max``,
        ``fraction_within``), and ``coverage`` / ``gaps`` are measured over all curves on
        the parent. ``params["method"] == "segmented"``.

        Raises
        ------
        InvalidInput
            ``surface`` is not the one segmented, or no patch has a pattern.
        """
        if _fingerprint(surface) != self.surface_id:
            raise InvalidInput("as_pattern needs the surface that was segmented "
                               "(fingerprint differs)")
        curves: list[SurfaceCurve] = []
        nws: list[NDArray[np.float64]] = []
        rows: list[list[int]] = []
        owner: list[int] = []
        paths: list[NDArray[np.float64]] = []
        strips: list[dict[str, Any]] = []
        for p in self.patches:
            if p.pattern is None:
                continue
            k0 = len(curves)
            curves.extend(p.to_parent(c) for c in p.pattern.curves)
            owner.extend([p.label] * len(p.pattern.curves))
            nws.extend(p.pattern.neighbour_widths)
            prow = p.pattern.params.get("rows") or [[i] for i in range(len(p.pattern.curves))]
            rows.extend([[k0 + i for i in r] for r in prow])
            paths.extend(p.pattern.breakpoint_paths)
            for st in p.pattern.metrics.get("strips", []):
                strips.append({**st, "curves": [k0 + i for i in st["curves"]],
                               "patch": p.label})
        if not curves:
            raise InvalidInput("no patch of the segmentation has a pattern; give a smaller "
                               "width or fewer patches")
        w = float(self.params["width"])
        tau = float(self.params["tolerance"])
        near = [np.min(np.where(np.isfinite(x), x, np.inf), axis=1) for x in nws if len(x)]
        d = np.concatenate(near) if near else np.zeros(0)
        d = d[np.isfinite(d)]
        dev = np.abs(d - w) / w
        cov, gaps = _coverage(surface, curves, w)
        metrics = {"width": w, "panel_width": w, "tolerance": tau, "n_curves": len(curves),
                   "n_breakpoints": int(sum(len(c.breakpoints) for c in curves)),
                   "strips": strips,
                   "width_deviation_max": float(dev.max()) if dev.size else None,
                   "fraction_within": float(np.mean(dev <= tau)) if dev.size else None,
                   "coverage": cov, "gap_area": float(sum(g["area"] for g in gaps)),
                   "n_gaps": len(gaps), "gaps": gaps[:20],
                   "curve_lengths": [float(c.length) for c in curves],
                   "n_patches": len(self.patches),
                   "area_within": self.metrics.get("area_within"),
                   "all_within": self.metrics.get("all_within"),
                   "seams": [{k: v for k, v in s.items() if k != "polylines"}
                             for s in self.seams]}
        params = {"method": "segmented", "width": w, "tolerance": tau,
                  "patch_method": self.params.get("method"), "rows": rows,
                  "patch_of_curve": owner}
        return Pattern(tuple(curves), params, metrics, tuple(nws), tuple(paths), self.units,
                       self.surface_id)


    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return {"format": FORMAT, "units": self.units, "surface_id": self.surface_id,
                "params": _jsonable(self.params), "metrics": _jsonable(self.metrics),
                "labels": self.labels.tolist(),
                "boundaries": [b.tolist() for b in self.boundaries],
                "seams": [{**_jsonable({k: x for k, x in s.items() if k != "polylines"}),
                           "polylines": [np.asarray(q).tolist() for q in s["polylines"]]}
                          for s in self.seams],
                "patches": [{"label": p.label, "faces": p.faces.tolist(),
                             "metrics": _jsonable(p.metrics),
                             "pattern": None if p.pattern is None else p.pattern.to_dict()}
                            for p in self.patches]}

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the segmentation as JSON (atomically); returns the path."""
        p = Path(path)
        text = json.dumps(self.to_dict(), sort_keys=True, allow_nan=False)
        with atomic_write(p, "w", encoding="utf-8") as f:
            f.write(text)
        return p

    @classmethod
    def load(cls, path: str | os.PathLike[str], surface: Surface) -> Segmentation:
        """Read a segmentation saved by :meth:`save`, rebuilding the sub-surfaces of
        ``surface``.

        Raises
        ------
        InvalidInput
            Missing or malformed file, another surface (fingerprint or units differ),
            curves that do not lie on their patch.
        """
        p = Path(path)
        if not p.is_file():
            raise InvalidInput(f"segmentation file {str(p)!r} does not exist")
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InvalidInput(f"segmentation file {str(p)!r} is not valid JSON: "
                               f"{exc}") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise InvalidInput(f"segmentation file {str(p)!r} is not a {FORMAT} file")
        if data.get("units") != surface.units:
            raise InvalidInput(f"segmentation file {str(p)!r} is in {data.get('units')!r}, "
                               f"the surface in {surface.units!r}; load it with a surface "
                               "in the same units")
        if data.get("surface_id") and data["surface_id"] != _fingerprint(surface):
            raise InvalidInput(f"segmentation file {str(p)!r} was computed on another "
                               "surface (fingerprint differs); load it with that surface")
        labels = np.asarray(data["labels"], dtype=np.int64)
        if len(labels) != surface.n_faces:
            raise InvalidInput(f"segmentation file {str(p)!r} has {len(labels)} labels for "
                               f"{surface.n_faces} faces")
        patches = []
        for rec in data["patches"]:
            sub, vmap = sub_surface(surface, rec["faces"])
            if np.any(labels[np.asarray(rec["faces"], dtype=np.int64)] != int(rec["label"])):
                raise InvalidInput(f"segmentation file {str(p)!r}: the faces of patch "
                                   f"{rec['label']} do not carry its label",
                                   ids=[int(rec["label"])], kind="patches")
            pat = (None if rec["pattern"] is None else
                   Pattern.from_dict(rec["pattern"], sub, source=f"segmentation file "
                                     f"{str(p)!r}, patch {rec['label']}"))
            patches.append(Patch(np.asarray(rec["faces"], dtype=np.int64), vmap, sub, pat,
                                 dict(rec["metrics"]), int(rec["label"])))
        return cls(tuple(patches), labels,
                   tuple(np.asarray(b, dtype=np.float64) for b in data["boundaries"]),
                   dict(data["params"]), dict(data["metrics"]), data["units"],
                   data.get("surface_id", ""),
                   tuple({**s, "polylines": [np.asarray(q, dtype=np.float64).reshape(-1, 3)
                                             for q in s["polylines"]]}
                         for s in data.get("seams", [])))


# ============================================================================ coverage
def coverage_within(surface: Surface, curves: list[SurfaceCurve],
                    widths: list[NDArray[np.float64]], held: list[bool], width: float,
                    tolerance: float) -> dict[str, float]:
    """Share of the surface covered by panels whose width holds the tolerance.

    A vertex is covered within tolerance when it lies within ``w·(1 + τ)/2`` of a
    curve (neighbours up to ``w·(1 + τ)`` apart leave no gap beyond the tolerance;
    beyond a free end of a curve its panel stops) and the strip there holds: the
    distance from the foot sample to the nearest neighbour curve is within
    ``w·(1 ± τ)`` (or no neighbour faces it: the panel's edge is free there, at a seam
    or the boundary, and the panel itself has width w), or the curve is the single
    geodesic of a patch whose one panel covers it (``held``). Faces count by the share
    of their covered corners, weighted by area.

    Parameters
    ----------
    surface : Surface
    curves : list of SurfaceCurve
        All curves, on ``surface``.
    widths : list of (k_i,) float64
        Distance from every sample of curve ``i`` to its nearest neighbour (NaN: no
        neighbour faces it).
    held : list of bool
        Per curve: a single-strip patch that holds (its width needs no neighbour).
    width, tolerance : float
        Asked width (model units) and relative tolerance.

    Returns
    -------
    dict
        ``coverage_within`` (share of the area covered within tolerance),
        ``coverage`` (covered by a panel of width ``w·(1 + τ)`` at all) and
        ``width_off_area`` (share covered only where the width leaves the tolerance).
    """
    from fabkit.patterns.metrics import curve_distance, end_on_boundary
    V = surface.vertices
    hw = 0.5 * width * (1.0 + tolerance)
    near = np.zeros(len(V), bool)
    good = np.zeros(len(V), bool)
    for c, nw, ok1 in zip(curves, widths, held):
        d, foot = curve_distance(V, surface.vertex_normals, c)
        a, b = c.meta.get("ends_on_boundary") or end_on_boundary(surface, c)
        end = ((foot <= 1e-9) & (not a)) | ((foot >= len(c) - 1 - 1e-9) & (not b))
        inside = (d <= hw) & ~end
        near |= inside
        if ok1:
            good |= inside
            continue
        if len(nw) != len(c) or not len(nw):
            continue
        j = np.clip(np.rint(foot).astype(np.int64), 0, len(c) - 1)
        wj = nw[j]
        # no neighbour faces the sample: the panel's free edge meets a seam or the
        # boundary, its own width is w by construction
        holds = ~np.isfinite(wj) | (np.abs(wj - width) <= tolerance * width)
        good |= inside & holds
    fa = surface.face_areas
    tot = float(fa.sum())
    share = lambda m: float((m[surface.faces].mean(1) * fa).sum() / tot)  # noqa: E731
    cw, cv = share(good), share(near)
    return {"coverage_within": cw, "coverage": cv, "width_off_area": cv - cw}


# ============================================================================ patterns
def _make_pattern(surface: Surface, width: float, tolerance: float, method: str,
                  kw: dict[str, Any], along: NDArray[np.float64] | None = None
                  ) -> tuple[Pattern | None, dict[str, Any]]:
    """The patch's pattern and its metrics; a patch that takes no pattern (too small for
    two curves, a solver failure) gets ``within_tolerance = False`` and the reason.

    ``along`` (3,): the direction of the family the patch was cut from at its centre;
    the evolution's source geodesic runs that way, so the patch's curves continue the
    cut family's direction (a narrow end piece keeps strips along it). For the
    evolution, candidates are tried and the best kept:

    * the evolution from that source, and, where its panels leave more than τ of the
      patch bare, the same family moved across so that it reaches both patch borders
      (:func:`_centred_source`);
    * parallel transport (paper 1, §2.1, Fig. 4: "applied ... to previously selected
      patches") with the locus across the family, its samples centred on it;
    * one geodesic (:func:`_one_strip`) where no candidate holds.

    A candidate that holds beats one that does not; among equals, the one whose panels
    cover most of the patch within tolerance (:func:`coverage_within`) wins."""
    pat, out = _attempt(surface, width, tolerance, method, kw, along)
    if method != "evolution":
        return pat, out
    cands: list[tuple[Pattern, dict[str, Any]]] = [] if pat is None else [(pat, out)]
    if pat is None or (out.get("coverage") or 0.0) < 1.0 - tolerance:
        src = (kw.get("source") if isinstance(kw.get("source"), SurfaceCurve)
               else pat.curves[int(pat.params["source_index"])] if pat is not None
               else None)
        if src is None:
            try:
                src = default_source(surface, direction="longest" if along is None
                                     else along)
            except (FabkitError, ValueError):
                src = None
        moved = None if src is None else _centred_source(surface, width, src)
        if moved is not None:
            cp, cout = _attempt(surface, width, tolerance, method,
                                {**kw, "source": moved}, along)
            if cp is not None:
                cout["centred_source"] = float(moved.meta["offset"])
                cands.append((cp, cout))
    alt, aout = _attempt(surface, width, tolerance, "parallel-transport", {}, along)
    if alt is not None:
        aout["instead_of_evolution"] = (out.get("error") or "the evolution did not hold"
                                        if not out["within_tolerance"]
                                        else "it covers more of the patch")
        cands.append((alt, aout))
    if not any(c[1]["within_tolerance"] for c in cands):
        one = _one_strip(surface, width, tolerance, method, along)
        if one is not None:
            cands.append(one)
    if not cands:
        return pat, out
    for cp, cout in cands:
        cout["coverage_within"] = _patch_coverage(surface, cp, width, tolerance)
    return max(cands, key=lambda c: (bool(c[1]["within_tolerance"]),
                                     round(float(c[1]["coverage_within"]), 9)))


def _patch_coverage(surface: Surface, pat: Pattern, width: float, tolerance: float
                    ) -> float:
    """:func:`coverage_within` of one patch's pattern on the patch."""
    widths = [pat.nearest_widths(i) if i < len(pat.neighbour_widths)
              else np.full(len(c), np.nan) for i, c in enumerate(pat.curves)]
    return coverage_within(surface, list(pat.curves), widths, [False] * len(pat.curves),
                           width, tolerance)["coverage_within"]


def _best_offset(values: NDArray[np.float64], areas: NDArray[np.float64], width: float,
                 n: int = 20) -> float:
    """Offset δ ∈ [−w/2, w/2) of the family of curves at signed distances δ + k·w from a
    source whose panels cover most area: a vertex at signed distance v is covered by
    the panel of curve k = round((v − δ)/w), which exists when its band (|v − δ − k·w|
    < w/2) holds at least w² of area, i.e. the curve is at least a width long (the
    evolution drops shorter level sets)."""
    best, score = 0.0, -1.0
    for d in (np.arange(n) / n - 0.5) * width:
        k = np.rint((values - d) / width).astype(np.int64)
        k -= k.min()
        band = np.bincount(k, weights=areas)
        sc = float(areas[band[k] >= width * width].sum())
        if sc > score + 1e-9 * float(areas.sum()) or (abs(sc - score) <= 1e-9 * float(
                areas.sum()) and abs(d) < abs(best)):
            best, score = float(d), sc
    return best


def _centred_source(surface: Surface, width: float, src: SurfaceCurve
                    ) -> SurfaceCurve | None:
    """The geodesic parallel to ``src`` that centres an evolution's family on the patch.

    The family of curves at signed distances δ + k·w from ``src`` whose panels cover
    most of the patch (:func:`_best_offset`) has its curve nearest ``src`` at offset δ;
    the new source starts δ across from the middle sample of ``src`` (along the
    geodesic normal to it) and runs in the direction ``src`` had there, turned by the
    parallel transport along the short geodesic across. None where no shift is needed
    (|δ| below a tenth of a width) or the trace fails."""
    from fabkit.geometry.curves import Location
    from fabkit.geometry.distance import DistanceSolver
    from fabkit.patterns.curves import _trace_both
    try:
        fld = DistanceSolver.for_surface(surface).from_curve(src)
    except (FabkitError, ValueError, RuntimeError, ArithmeticError):
        return None
    vals = np.asarray(fld.values, dtype=np.float64)
    wa = surface.vertex_areas
    ok = np.isfinite(vals)
    if not ok.any():
        return None
    vals, wa = vals[ok], wa[ok]
    delta = _best_offset(vals, wa, width)
    if abs(delta) < 0.1 * width:
        return None
    i = len(src) // 2
    f, b = np.asarray(src.faces)[i:i + 1], np.asarray(src.barycentric)[i:i + 1]
    loc: Any = Location(np.repeat(f, 2), np.repeat(b, 2, axis=0),
                   np.repeat(src.points[i:i + 1], 2, axis=0), np.zeros(2))
    across = _unit(np.cross(src.normals[i], src.tangents[i]))
    try:
        rays = surface.trace_geodesics(loc, np.stack([across, -across]), abs(delta))
    except (FabkitError, ValueError, RuntimeError):
        return None
    best: tuple[float, SurfaceCurve] | None = None
    for ray in rays:  # the side whose end has the signed distance δ
        if len(ray) < 2 or ray.length < 0.5 * abs(delta):
            continue
        got = float(fld.at(ray.faces[-1:], ray.barycentric[-1:])[0])
        if best is None or abs(got - delta) < best[0]:
            best = (abs(got - delta), ray)
    if best is None or best[0] > 0.5 * abs(delta):
        return None
    ray = best[1]
    t_end = _unit(ray.tangents[-1])
    n_end = _unit(ray.normals[-1])
    # src's tangent is normal to the ray at its start; transported along the geodesic
    # ray it stays normal to it: ± n × t, the sign of src's tangent
    d_end = _unit(np.cross(n_end, t_end))
    if float(np.dot(np.cross(src.normals[i], _unit(ray.tangents[0])), src.tangents[i])) < 0:
        d_end = -d_end
    start = Location(ray.faces[-1:], ray.barycentric[-1:], ray.points[-1:], np.zeros(1))
    try:
        (curve,) = _trace_both(surface, start, d_end[None], 2.0 * surface.diagonal)
    except (FabkitError, ValueError, RuntimeError):
        return None
    if len(curve) < 2 or curve.length < width:
        return None
    return SurfaceCurve(curve.points, curve.faces, curve.barycentric, curve.tangents,
                        curve.normals, curve.hit_boundary, curve.breakpoints,
                        {**curve.meta, "method": "centred_source", "offset": delta})


def _across(surface: Surface, along: NDArray[np.float64] | None) -> SurfaceCurve:
    """A geodesic through the patch centre across the family direction ``along``."""
    if along is None:
        return default_source(surface, direction="shortest")
    wv = surface.vertex_areas
    c = (wv[:, None] * surface.vertices).sum(0) / wv.sum()
    loc = surface.locate(c[None])
    n = surface.normal_at(loc.faces, loc.barycentric)[0]
    return default_source(surface, direction=np.cross(n, along))


def _attempt(surface: Surface, width: float, tolerance: float, method: str,
             kw: dict[str, Any], along: NDArray[np.float64] | None
             ) -> tuple[Pattern | None, dict[str, Any]]:
    area = float(surface.area)
    if along is not None and method == "evolution" and "source" not in kw:
        try:
            kw = {**kw, "source": default_source(surface, direction=along)}
        except (FabkitError, ValueError):
            pass
    try:
        if method == "level-set":
            from fabkit.patterns.levelset import level_set
            pat = level_set(surface, width=width, tolerance=tolerance, **kw)
        elif method == "parallel-transport":
            from fabkit.patterns.pattern import parallel_transport
            locus = _across(surface, along)
            L = float(locus.length)
            off = 0.5 * (L - math.floor(L / width) * width)  # samples centred on it
            pat = parallel_transport(surface, width=width, curve=locus,
                                     offset=min(off, 0.999 * width), **kw)
        else:
            pat = evolve(surface, width=width, tolerance=tolerance, **kw)
    except (FabkitError, ValueError, RuntimeError, ArithmeticError) as exc:
        why = " ".join(str(exc).split())
        return None, {"area": area, "n_strips": 0, "width_deviation_max": None,
                      "fraction_within": None, "n_breakpoints": 0, "coverage": 0.0,
                      "within_tolerance": False, "error": why}
    m = pat.metrics
    dev = m.get("width_deviation_max")
    n_strips = max(len(pat.curves) - 1, 0)
    ok = dev is not None and dev <= tolerance and n_strips >= 1
    if method == "evolution":
        ok = ok and m.get("n_breakpoints", 0) == 0
    out = {"area": area, "n_strips": n_strips, "method": method,
           "width_deviation_max": dev, "fraction_within": m.get("fraction_within"),
           "n_breakpoints": int(m.get("n_breakpoints", 0)), "coverage": m.get("coverage"),
           "within_tolerance": bool(ok)}
    if method == "level-set":
        out["kappa_rms"] = m["level_set"]["final"]["kappa_rms"]
    return pat, out


def _one_strip(surface: Surface, width: float, tolerance: float, method: str,
               along: NDArray[np.float64] | None) -> tuple[Pattern, dict[str, Any]] | None:
    """A patch narrower than two strips: the one geodesic whose panel covers most of it
    (:func:`_best_geodesic`). It holds when one panel of width w·(1 + τ) centred on it
    covers the whole patch (every vertex within w·(1 + τ)/2 of the curve)."""
    src = _best_geodesic(surface, width, tolerance, along)
    if src is None:
        return None
    full, _ = _coverage(surface, [src], width * (1.0 + tolerance))
    metrics, nw = pattern_metrics(surface, [src], width, tolerance)
    metrics["single_strip"] = True
    metrics["coverage_within"] = full
    params = {"method": method, "width": width, "tolerance": tolerance, "rows": [[0]],
              "source_index": 0, "single_strip": True}
    pat = Pattern((src,), params, metrics, tuple(nw), (), surface.units, _fingerprint(surface))
    out = {"area": float(surface.area), "n_strips": 0, "panels": 1,
           "width_deviation_max": None, "fraction_within": None, "n_breakpoints": 0,
           "coverage": metrics["coverage"], "single_strip": True,
           "within_tolerance": bool(full >= 1.0 - 1e-12)}
    return pat, out


def _best_geodesic(surface: Surface, width: float, tolerance: float,
                   along: NDArray[np.float64] | None, n_starts: int = 4,
                   n_dirs: int = 6) -> SurfaceCurve | None:
    """The geodesic (boundary to boundary, at least ``width`` long) whose panel of width
    w·(1 + τ) covers most of the patch.

    Candidates start at the patch centre and at the ``n_starts`` vertices farthest from
    the patch boundary (spread: each at least a width from the others), in ``along``
    (the cut family's direction) and ``n_dirs`` directions evenly around the normal: on
    a bent or L-shaped patch the geodesic through the centroid along the principal axis
    can leave the patch after a few centimetres."""
    from fabkit.patterns.curves import _trace_both
    V = surface.vertices
    bnd = np.nonzero(surface.is_boundary_vertex)[0]
    starts: list[int] = []
    if bnd.size and bnd.size < len(V):
        depth, _ = cKDTree(V[bnd]).query(V)
        for v in np.argsort(-depth, kind="stable").tolist():
            if depth[v] <= 0 or len(starts) >= n_starts:
                break
            if all(np.linalg.norm(V[v] - V[u]) >= width for u in starts):
                starts.append(v)
    cands: list[SurfaceCurve] = []
    try:
        d0 = "longest" if along is None else along
        cands.append(default_source(surface, direction=d0))
    except (FabkitError, ValueError):
        pass
    if starts:
        fs, bs = [], []
        for v in starts:  # a face at the vertex, the vertex's corner weight 1
            f, k = np.argwhere(surface.faces == v)[0]
            b = np.zeros(3)
            b[k] = 1.0
            fs.append(int(f))
            bs.append(b)
        fa = np.asarray(fs, dtype=np.int64)
        ba = np.asarray(bs)
        n = surface.normal_at(fa, ba)
        e1 = _unit(np.cross(n, np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])))
        e2 = np.cross(n, e1)
        dirs, sf, sb = [], [], []
        for i in range(len(starts)):
            ang = np.pi * np.arange(n_dirs) / n_dirs  # a geodesic runs both ways
            dd = np.cos(ang)[:, None] * e1[i] + np.sin(ang)[:, None] * e2[i]
            if along is not None:
                a = along - (along @ n[i]) * n[i]
                if np.linalg.norm(a) > 1e-12:
                    dd = np.vstack([dd, _unit(a)[None]])
            dirs.append(dd)
            sf.extend([fa[i]] * len(dd))
            sb.extend([ba[i]] * len(dd))
        from fabkit.geometry.curves import Location
        D = np.vstack(dirs)
        sfa = np.asarray(sf, dtype=np.int64)
        sba = np.asarray(sb)
        P = np.einsum("ij,ijk->ik", sba, V[surface.faces[sfa]])
        loc = Location(sfa, sba, P, np.zeros(len(sfa)))
        try:
            cands.extend(_trace_both(surface, loc, D, 2.0 * surface.diagonal))
        except (FabkitError, ValueError, RuntimeError):
            pass
    best, score = None, -1.0
    for c in cands:
        if len(c) < 2 or c.length < width:
            continue
        cov, _ = _coverage(surface, [c], width * (1.0 + tolerance))
        if cov > score + 1e-12:
            best, score = c, cov
    if best is None:
        return None
    return SurfaceCurve(best.points, best.faces, best.barycentric, best.tangents,
                        best.normals, best.hit_boundary, best.breakpoints,
                        {**best.meta, "method": "single_strip"})


# ============================================================================ cutting
def _path_faces(surface: Surface, pts: NDArray[np.float64], reach: float
                ) -> NDArray[np.int64]:
    """Faces under a breakpoint path: its chords between successive breakpoints (dense
    samples located on the surface) and geodesic continuations of both ends by
    ``reach`` (they stop at the boundary)."""
    h = 0.25 * surface.mean_edge_length
    out = []
    for a, b in itertools.pairwise(pts):
        n = max(2, math.ceil(np.linalg.norm(b - a) / h) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        out.append(surface.locate((1 - t) * a + t * b).faces)
    ends = surface.locate(np.stack([pts[0], pts[-1]]))
    out.append(ends.faces)
    nrm = surface.normal_at(ends.faces, ends.barycentric)
    d = np.stack([pts[0] - pts[1], pts[-1] - pts[-2]])
    d = d - np.einsum("ij,ij->i", d, nrm)[:, None] * nrm
    ok = np.linalg.norm(d, axis=1) > 1e-12 * max(surface.diagonal, 1.0)
    if ok.any() and reach > 0:
        from fabkit.geometry.curves import Location
        st: Any = Location(ends.faces[ok], ends.barycentric[ok], ends.points[ok],
                           np.zeros(int(ok.sum())))
        for ray in surface.trace_geodesics(st, _unit(d[ok]), np.full(int(ok.sum()), reach)):
            out.append(np.asarray(ray.faces))
    return np.unique(np.concatenate(out)).astype(np.int64)


def _lone_breakpoints(pat: Pattern) -> list[NDArray[np.float64]]:
    """Breakpoints on no breakpoint path, each as a two-point path across its strips
    (±width along the surface normal × curve tangent)."""
    on = (np.vstack(pat.breakpoint_paths) if pat.breakpoint_paths else np.zeros((0, 3)))
    tree = cKDTree(on) if len(on) else None
    w = float(pat.params["width"])
    tau = float(pat.params.get("tolerance", 0.07))
    out = []
    for i, c in enumerate(pat.curves):
        marks = np.asarray(c.breakpoints).tolist()
        if i < len(pat.neighbour_widths):
            # where the strip's width leaves the tolerance the family no longer holds
            # it: the field is cut there as at a breakpoint
            near = pat.nearest_widths(i)
            bad = np.abs(near - w) > tau * w
            bad[~np.isfinite(near)] = False
            marks += (np.nonzero(np.diff(bad.astype(np.int8)) != 0)[0] + 1).tolist()
        for b in marks:
            p = c.points[b]
            if tree is not None and tree.query(p)[0] <= 1e-9 * max(w, 1.0):
                continue
            across = _unit(np.cross(c.normals[b], c.tangents[b]))
            out.append(np.stack([p - 0.5 * w * across, p + 0.5 * w * across]))
    return out


def _cuts(surface: Surface, pat: Pattern, reach: float) -> tuple[NDArray[np.bool_], int]:
    """(m,) faces under the breakpoint paths of ``pat`` (see the module, step 2) and the
    number of paths."""
    cut = np.zeros(surface.n_faces, bool)
    paths = [np.asarray(p) for p in pat.breakpoint_paths] + _lone_breakpoints(pat)
    for p in paths:
        cut[_path_faces(surface, p, reach)] = True
    return cut, len(paths)


def _uncovered(surface: Surface, pat: Pattern) -> NDArray[np.bool_]:
    from fabkit.patterns.coverage import uncovered_regions
    bare = np.zeros(surface.n_faces, bool)
    for reg in uncovered_regions(surface, list(pat.curves), float(pat.params["width"])):
        bare[reg] = True
    return bare


def _pieces(surface: Surface, barrier: NDArray[np.bool_], kind: NDArray[np.int8]
            ) -> NDArray[np.int64]:
    """(m,) piece label of every face: edge-connected faces off the barrier of one kind;
    barrier faces join the piece most of their neighbours are in."""
    adj = surface.face_adjacency
    m = surface.n_faces
    keep = ~barrier
    rows = np.repeat(np.arange(m), 3)
    cols = adj.ravel()
    ok = (cols >= 0)
    ok &= keep[rows] & keep[np.maximum(cols, 0)]
    ok &= kind[rows] == kind[np.maximum(cols, 0)]
    g = sp.csr_matrix((np.ones(int(ok.sum())), (rows[ok], cols[ok])), shape=(m, m))
    _, lab = connected_components(g, directed=False)
    lab = lab.astype(np.int64)
    lab[barrier] = -1
    for _ in range(m):
        todo = np.nonzero(lab < 0)[0]
        if todo.size == 0:
            break
        nb = adj[todo]
        nl = np.where(nb >= 0, lab[np.maximum(nb, 0)], -1)
        changed = False
        for i, f in enumerate(todo.tolist()):
            vals = nl[i][nl[i] >= 0]
            if vals.size:
                u, c = np.unique(vals, return_counts=True)
                lab[f] = int(u[np.argmax(c)])
                changed = True
        if not changed:  # a barrier component with no labelled neighbour
            lab[todo] = lab.max() + 1
    _, lab = np.unique(lab, return_inverse=True)
    return lab.astype(np.int64)


def _shared_edges(surface: Surface, lab: NDArray[np.int64], a: int) -> dict[int, int]:
    """Neighbouring labels of label ``a`` and how many edges it shares with each."""
    ef = surface.edge_faces
    inner = (ef >= 0).all(axis=1)
    la, lb = lab[ef[inner, 0]], lab[ef[inner, 1]]
    other = np.concatenate([lb[la == a], la[lb == a]])
    other = other[other != a]
    u, c = np.unique(other, return_counts=True)
    return dict(zip(u.tolist(), c.tolist()))


def _merge_small(surface: Surface, lab: NDArray[np.int64], min_faces: int, max_count: int
                 ) -> NDArray[np.int64]:
    """Merge labels with fewer than ``min_faces`` faces (or the smallest, while there
    are more than ``max_count``) into the neighbour they share most edges with."""
    lab = lab.copy()
    while True:
        u, c = np.unique(lab, return_counts=True)
        if len(u) <= 1:
            break
        j = int(np.argmin(c))
        if c[j] >= min_faces and len(u) <= max_count:
            break
        nb = _shared_edges(surface, lab, int(u[j]))
        if not nb:  # an island: nothing to merge into
            if len(u) <= max_count:
                break
            nb = {int(u[np.argmax(c)]): 1}
        lab[lab == u[j]] = max(nb, key=lambda k: (nb[k], -k))
    _, lab = np.unique(lab, return_inverse=True)
    return lab.astype(np.int64)


def _unpinch_labels(surface: Surface, lab: NDArray[np.int64], rounds: int = 50
                    ) -> NDArray[np.int64]:
    """Make every label free of pinched vertices (geometry-central and the strip code
    need vertex-manifold patches): the faces around a pinched vertex all take the label
    most of them carry."""
    lab = lab.copy()
    F = surface.faces
    flat = F.ravel()
    order = np.argsort(flat, kind="stable")
    ptr = np.zeros(surface.n_vertices + 1, dtype=np.int64)
    np.add.at(ptr, flat + 1, 1)
    ptr = np.cumsum(ptr)
    star = order // 3
    for _ in range(rounds):
        bad = np.unique(np.concatenate([_pinched(surface, lab == k)
                                        for k in np.unique(lab)]))
        if bad.size == 0:
            break
        for v in bad.tolist():
            fs = star[ptr[v]:ptr[v + 1]]
            u, c = np.unique(lab[fs], return_counts=True)
            lab[fs] = int(u[np.argmax(c)])
    return lab


def _split_region(surface: Surface, faces: NDArray[np.int64], pat: Pattern, reach: float,
                  min_faces: int, max_count: int) -> tuple[list[NDArray[np.int64]],
                                                           dict[str, Any]]:
    """Cut a region (parent face ids ``faces``, ``pat`` its family on its sub-surface)
    along the family's breakpoint paths and off what the family leaves bare; the pieces
    as parent face ids, largest first, and what was cut."""
    sub, _ = sub_surface(surface, faces)
    bare = _uncovered(sub, pat).astype(np.int8)
    info: dict[str, Any] = {"n_breakpoints": int(pat.metrics.get("n_breakpoints", 0)),
                            "bare_area": float(sub.face_areas[bare > 0].sum())}
    lab = np.zeros(sub.n_faces, np.int64)
    for r in (reach, 2.0 * surface.diagonal):
        cut, n_paths = _cuts(sub, pat, r)
        lab = _pieces(sub, cut, bare)
        lab = _merge_small(sub, lab, min_faces, max_count)
        info.update(n_paths=n_paths, reach=r)
        if lab.max() > 0 or n_paths == 0:
            break
    lab = _unpinch_labels(sub, lab)
    out: list[NDArray[np.int64]] = []
    for k in np.unique(lab):
        for comp in _components(sub, np.nonzero(lab == k)[0].astype(np.int64)):
            out.append(faces[comp])
    out.sort(key=lambda f: -len(f))
    info["n_pieces"] = len(out)
    return out, info


# ============================================================================ seams
def _seams(surface: Surface, lab: NDArray[np.int64], patches: list[Patch]
           ) -> list[dict[str, Any]]:
    """Seams between neighbouring patches: length and the angle of the two families."""
    ef = surface.edge_faces
    inner = (ef >= 0).all(axis=1)
    cut = _between(surface, lab)
    if not cut.any():
        return []
    E = surface.edges_unique
    V = surface.vertices
    fields: dict[int, tuple[cKDTree, NDArray[np.float64]]] = {}
    for p in patches:
        cs = [p.to_parent(c) for c in p.pattern.curves] if p.pattern is not None else []
        if cs:
            fields[p.label] = (cKDTree(np.vstack([c.points for c in cs])),
                               np.vstack([c.tangents for c in cs]))
    idx = np.nonzero(cut & inner)[0]
    a = lab[ef[idx, 0]]
    b = lab[ef[idx, 1]]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    mid = 0.5 * (V[E[idx, 0]] + V[E[idx, 1]])
    nrm = _unit(surface.face_normals[ef[idx, 0]] + surface.face_normals[ef[idx, 1]])
    length = np.linalg.norm(V[E[idx, 0]] - V[E[idx, 1]], axis=1)
    out = []
    for pa, pb in sorted(set(zip(lo.tolist(), hi.tolist()))):
        sel = (lo == pa) & (hi == pb)
        L = float(length[sel].sum())
        rec: dict[str, Any] = {"patches": [pa, pb], "length": L, "angle_mean": None,
                               "angle_max": None}
        if pa in fields and pb in fields:
            dirs = []
            for k in (pa, pb):
                tree, tan = fields[k]
                _, j = tree.query(mid[sel])
                t = tan[j] - np.einsum("ij,ij->i", tan[j], nrm[sel])[:, None] * nrm[sel]
                dirs.append(_unit(t))
            ang = np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", *dirs)), 0.0, 1.0))
            rec["angle_mean"] = float((ang * length[sel]).sum() / max(L, 1e-300))
            rec["angle_max"] = float(ang.max())
        mask = np.zeros(len(E), bool)
        mask[idx[sel]] = True
        rec["polylines"] = _edge_chains(surface, mask)
        out.append(rec)
    return out


def _pinched(surface: Surface, mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Vertices where the faces of ``mask`` meet in two or more separate fans (more
    than one open half-edge leaves the vertex)."""
    he = surface.halfedges.reshape(-1, 3, 2)[mask].reshape(-1, 2)
    tw = surface.halfedge_twin.reshape(-1, 3)[mask].reshape(-1)
    tf = np.where(tw >= 0, tw // 3, -1)
    open_ = (tf < 0) | ~mask[np.maximum(tf, 0)]
    starts = np.bincount(he[open_, 0], minlength=surface.n_vertices)
    return np.nonzero(starts > 1)[0]


def _check_labels(labels: ArrayLike, surface: Surface) -> NDArray[np.int64]:
    raw = np.asarray(labels)
    if raw.ndim != 1 or len(raw) != surface.n_faces:
        raise InvalidInput(f"labels must hold one patch label per face "
                           f"({surface.n_faces}), got shape {raw.shape}")
    if raw.dtype == bool:
        raw = raw.astype(np.int64)
    if not np.issubdtype(raw.dtype, np.integer):
        if not np.all(np.isfinite(raw.astype(np.float64))) or \
                np.any(raw.astype(np.float64) % 1 != 0):
            raise InvalidInput("labels must be integers (patch numbers 0 … k−1)")
    lab = raw.astype(np.int64)
    if lab.min() < 0:
        bad = np.nonzero(lab < 0)[0]
        raise InvalidInput(f"labels must be ≥ 0 (patch numbers 0 … k−1), got "
                           f"{int(lab.min())}", ids=bad[:20].tolist(), kind="faces")
    counts = np.bincount(lab)
    empty = np.nonzero(counts == 0)[0]
    if empty.size:
        raise InvalidInput(f"patch {int(empty[0])} has no faces: labels must number the "
                           f"patches 0 … {len(counts) - 1} with every number used "
                           f"(missing: {empty[:10].tolist()}); renumber the labels",
                           ids=empty.tolist(), kind="patches")
    return lab


# ============================================================================ entry point
def segment(surface: Surface, *, width: float, tolerance: float = 0.07,
            labels: ArrayLike | None = None, method: str = "evolution",
            max_patches: int = 20, min_faces: int | None = None,
            reach: float | None = None, source: SurfaceCurve | ArrayLike | None = None,
            **pattern_kw: Any) -> Segmentation:
    """Split a surface into patches, each with its own family of geodesics ≈ ``width``
    apart (paper 1, §2.2; see the module notes for the steps).

    Parameters
    ----------
    surface : Surface
    width : float
        Asked strip width, model units, > 0.
    tolerance : float
        Relative width tolerance a patch's family must hold, in (0, 1).
    labels : (m,) int, optional
        One patch number per face (0 … k−1, each used). Without labels the surface is
        segmented along the breakpoint paths of a piecewise-geodesic family.
    method : {"evolution", "parallel-transport", "level-set"}
        Pattern of every patch: :func:`fabkit.patterns.pattern.evolve` (paper 1,
        Fig. 6), :func:`fabkit.patterns.pattern.parallel_transport` (Fig. 4; locus
        across the patch's short axis) or :func:`fabkit.patterns.levelset.level_set`.
        The family that is cut is always the evolution's.
    max_patches : int
        At most this many patches.
    min_faces : int, optional
        No patch has fewer faces (default: 2% of the faces, at least 20).
    reach : float, optional
        How far the ends of a breakpoint path are continued, model units (default
        1.5 × width); if that separates nothing they run to the boundary.
    source : SurfaceCurve or (k, 3) float, optional
        Source curve of the first evolution over the whole surface (default
        :func:`fabkit.patterns.pattern.default_source`).
    **pattern_kw
        Passed to the patches' pattern function (e.g. ``maxfev=`` for the evolution,
        ``nu=``, ``lam=`` for the level-set method).

    Returns
    -------
    Segmentation

    Raises
    ------
    InvalidInput
        Bad width / tolerance / method / max_patches / reach, labels of the wrong
        length or with an empty patch, a width too large for the whole surface.
    """
    if not isinstance(surface, Surface):
        raise InvalidInput(f"surface must be a fabkit Surface, got {type(surface).__name__}")
    w = check_positive(width, "width", surface.units)
    tau = check_positive(tolerance, "tolerance")
    if tau >= 1.0:
        raise InvalidInput(f"tolerance is relative to the width and must be in (0, 1), got "
                           f"{tolerance!r} (0.07 = ±7%)")
    if method not in METHODS:
        raise InvalidInput(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if isinstance(max_patches, bool) or int(max_patches) < 1:
        raise InvalidInput(f"max_patches must be ≥ 1, got {max_patches!r}")
    r = 1.5 * w if reach is None else check_positive(reach, "reach", surface.units)
    pattern_kw = dict(pattern_kw)
    if method == "level-set":  # bad weights are the caller's error, not the patch's
        # a family is judged at the asked ν: no raising ν to force the width
        pattern_kw.setdefault("adapt_nu", False)
        from fabkit.patterns.levelset import DEFAULT_LAMBDA, DEFAULT_NU, _weights
        _weights(pattern_kw.get("lam", DEFAULT_LAMBDA), pattern_kw.get("nu", DEFAULT_NU), w)
    mf = max(20, int(0.02 * surface.n_faces)) if min_faces is None else int(min_faces)
    params: dict[str, Any] = {"width": w, "tolerance": tau, "method": method,
                              "mode": "labels" if labels is not None else "automatic",
                              "max_patches": int(max_patches), "min_faces": mf, "reach": r,
                              "pattern": _jsonable(dict(pattern_kw))}
    cuts: list[dict[str, Any]] = []
    whole: dict[str, Any] | None = None
    if labels is not None:
        results, lab = _patches_of_labels(surface, labels, w, tau, method, pattern_kw)
    else:
        results, lab, whole = _recut(surface, w, tau, method, pattern_kw, source, r, mf,
                                     int(max_patches), cuts)
    return _assemble(surface, results, lab, params, whole, cuts)


_Result = tuple[NDArray[np.int64], "Pattern | None", dict[str, Any]]


def _patches_of_labels(surface: Surface, labels: ArrayLike, w: float, tau: float,
                       method: str, pattern_kw: dict[str, Any]
                       ) -> tuple[list[_Result], NDArray[np.int64]]:
    """The user's face labels as patches, each with its own pattern."""
    results: list[_Result] = []
    lab = _check_labels(labels, surface)
    for i in range(int(lab.max()) + 1):
        fi = np.nonzero(lab == i)[0]
        sub, _ = sub_surface(surface, fi)
        pat, m = _make_pattern(sub, w, tau, method, pattern_kw)
        m["n_components"] = len(_components(surface, fi))
        results.append((fi, pat, m))
    return results, lab


def _recut(surface: Surface, w: float, tau: float, method: str, pattern_kw: dict[str, Any],
           source: Any, r: float, mf: int, max_patches: int, cuts: list[dict[str, Any]]
           ) -> tuple[list[_Result], NDArray[np.int64], dict[str, Any]]:
    """Paper 1 §2.2: the piecewise-geodesic family on the whole surface, then patches cut
    along its breakpoint paths, largest first, until each holds the tolerance or the
    budget is spent; (patches, face labels, the whole-surface family's metrics)."""
    results: list[_Result] = []
    ev_kw = {k: v for k, v in pattern_kw.items() if method == "evolution"}
    fi0 = np.arange(surface.n_faces, dtype=np.int64)
    # step 1 on the whole surface: the piecewise-geodesic family (its errors, e.g. a
    # width too large for the surface, are the caller's)
    from fabkit.patterns.coverage import _solve
    fam0 = _solve(lambda: evolve(surface, width=w, tolerance=tau, source=source,
                                 **ev_kw), surface)
    m0 = _family_metrics(fam0, surface, tau)
    whole = dict(m0)
    pat0, pm0 = (fam0, m0) if method == "evolution" else _make_pattern(
        surface, w, tau, method, pattern_kw)
    # queue: (faces, patch pattern, its metrics, the family to cut along)
    todo: list[tuple[NDArray[np.int64], Pattern | None, dict[str, Any],
                     Pattern | None]] = [(fi0, pat0, pm0, fam0)]
    while todo:
        # the largest patch first: the patch budget goes where most area is
        big = max(range(len(todo)), key=lambda i: (len(todo[i][0]), -i))
        fi, pat, m, fam = todo.pop(big)
        room = int(max_patches) - len(results) - len(todo)
        if m["within_tolerance"] or room < 2 or len(fi) < 2 * mf or fam is None:
            results.append((fi, pat, m))
            continue
        pieces, info = _split_region(surface, fi, fam, r, mf, room)
        if len(pieces) < 2:
            m.setdefault("unsplit", "its breakpoint paths separate nothing"
                         if info.get("n_paths") else "its family has no breakpoint "
                         "and leaves nothing bare")
            results.append((fi, pat, m))
            continue
        info["area"] = float(surface.face_areas[fi].sum())
        cuts.append(info)
        fam_pts = np.vstack([c.points for c in fam.curves])
        fam_tan = np.vstack([c.tangents for c in fam.curves])
        tree = cKDTree(fam_pts)
        for piece in pieces:
            sub, _ = sub_surface(surface, piece)
            fa = surface.face_areas[piece]
            cen = (surface.vertices[surface.faces[piece]].mean(1) * fa[:, None]).sum(0)
            along = fam_tan[tree.query(cen / fa.sum())[1]]
            kp, km = _make_pattern(sub, w, tau, method, pattern_kw, along)
            if method == "evolution":
                kf = kp
            else:
                kf, _ = _make_pattern(sub, w, tau, "evolution", {})
            todo.append((piece, kp, km, kf))
    results.sort(key=lambda t: int(t[0].min()))
    lab = np.empty(surface.n_faces, dtype=np.int64)
    for i, (fi, _, _) in enumerate(results):
        lab[fi] = i
    return results, lab, whole


def _assemble(surface: Surface, results: list[_Result], lab: NDArray[np.int64],
              params: dict[str, Any], whole: dict[str, Any] | None,
              cuts: list[dict[str, Any]]) -> Segmentation:
    """Patches, patch boundaries, seams and the metrics of a segmentation."""
    patches = []
    for i, (fi, pat, m) in enumerate(results):
        sub, vmap = sub_surface(surface, fi)
        if pat is not None:  # same sub-surface arrays: the pattern stays valid
            pat = Pattern(pat.curves, pat.params, pat.metrics, pat.neighbour_widths,
                          pat.breakpoint_paths, pat.units, _fingerprint(sub))
        patches.append(Patch(fi, vmap, sub, pat, m, i))
    bounds = boundary_polylines(surface, lab)
    blen = float(sum(np.linalg.norm(np.diff(b, axis=0), axis=1).sum() for b in bounds))
    seams = _seams(surface, lab, patches)
    area = float(surface.area)
    metrics = {"n_patches": len(patches),
               "all_within": all(p.metrics["within_tolerance"] for p in patches),
               "area_within": float(sum(p.metrics["area"] for p in patches
                                        if p.metrics["within_tolerance"]) / area),
               "n_splits": len(cuts), "cuts": cuts, "whole": whole,
               "boundary_length": blen, "n_seams": len(seams),
               "patches": [p.metrics for p in patches]}
    out = Segmentation(tuple(patches), lab, tuple(bounds), params, metrics, surface.units,
                       _fingerprint(surface), tuple(seams))
    cov = out.coverage(surface)
    metrics.update(coverage_within=cov["coverage_within"], panel_coverage=cov["coverage"])
    return out


def _family_metrics(pat: Pattern, surface: Surface, tolerance: float) -> dict[str, Any]:
    m = pat.metrics
    dev = m.get("width_deviation_max")
    n_bp = int(m.get("n_breakpoints", 0))
    return {"area": float(surface.area), "n_strips": max(len(pat.curves) - 1, 0),
            "width_deviation_max": dev, "fraction_within": m.get("fraction_within"),
            "n_breakpoints": n_bp, "coverage": m.get("coverage"),
            "within_tolerance": bool(dev is not None and dev <= tolerance and n_bp == 0
                                     and len(pat.curves) >= 2)}
