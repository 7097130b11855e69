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

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from fabkit._util.arrays import check_positive
from fabkit._util.arrays import frozen as _ro
from fabkit._util.fileio import write_json
from fabkit._util.jsonable import to_jsonable as _jsonable
from fabkit.errors import InvalidInput
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.surface import Surface
from fabkit.patterns.cuts import _split_region
from fabkit.patterns.evolution import evolve
from fabkit.patterns.metrics import _coverage
from fabkit.patterns.patch_patterns import _make_pattern, coverage_within
from fabkit.patterns.patches import Patch, _components, _seams, boundary_polylines, sub_surface
from fabkit.patterns.value import Pattern, _fingerprint, check_tolerance, check_width

__all__ = ["FORMAT", "Patch", "Segmentation", "boundary_polylines", "coverage_within",
           "segment", "sub_surface"]

FORMAT = "fabkit.segmentation/1"
METHODS = ("evolution", "parallel-transport", "level-set")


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
        return write_json(path, self.to_dict())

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
    w = check_width(surface, width, fits=False)
    tau = check_tolerance(tolerance)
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
