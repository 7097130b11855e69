"""Measuring a panelisation (paper 1, §4, Figs. 12 and 16).

:func:`evaluate` gives, per panel, its Gaussian curvature (the ruled-surface formula of
:mod:`fabkit.strips.strip`), its deviation from and overhang beyond the design surface,
and per pair of neighbouring panels the gaps and overlaps along their seam; the colour
map of |K| is :func:`fabkit.exporters.plots.plot_strips`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from fabkit._util.arrays import dot as _dot
from fabkit._util.arrays import unit as _unit
from fabkit.errors import InvalidInput
from fabkit.geometry._kernels import numba_crossings_kernel, numba_nearest_kernel
from fabkit.strips.strip import (
    ACROSS,
    Strip,
    _gaussian_extreme_from_terms,
    _gaussian_from_terms,
    _spaced,
)

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.surface import Surface

__all__ = ["PanelEvaluation", "SeamEvaluation", "StripsEvaluation", "evaluate"]


def _deviation(surface: Surface, strip: Strip) -> tuple[float, float, float, float]:
    """Max and mean distance from the surface of panel points over it (rulings sampled
    across), and the overhang beyond its boundary: how far a point there reaches past
    it sideways (the distance to the closest boundary point, its component along the
    surface normal left out: a panel that cuts or floats above Φ at the boundary is
    not hanging over it) and the fraction of points that are (see :func:`_distances`)."""
    d, over, side, _ = _distances(surface, strip)
    inner = d[~over]
    dmax, dmean = (float(inner.max()), float(inner.mean())) if inner.size else (0.0, 0.0)
    return dmax, dmean, (float(side[over].max()) if over.any() else 0.0), float(over.mean())


def _distances(surface: Surface, strip: Strip) -> tuple[NDArray[np.float64],
                                                         NDArray[np.bool_],
                                                         NDArray[np.float64],
                                                         NDArray[np.float64]]:
    """Distance of panel sample points from Φ, whether each one overhangs Φ's
    boundary (its closest point is on a boundary edge and it lies off to the side,
    not above or below the surface), that sideways part of its distance, and the
    (p, 3) offsets from the closest points."""
    f = ACROSS[None, :, None]
    pts = (strip.left[:, None, :] * (1 - f) + strip.right[:, None, :] * f).reshape(-1, 3)
    d, over, side, off, _ = _located(surface, pts)
    return d, over, side, off


def _located(surface: Surface, pts: NDArray[np.float64]
             ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64],
                        NDArray[np.float64], NDArray[np.float64]]:
    """What :func:`_distances` gives for any points, and the unit normals of the faces
    their closest points lie on."""
    loc = surface.locate(pts)
    d = np.asarray(loc.distance)
    off = pts - np.asarray(loc.points)
    n = np.asarray(surface.face_normals)[loc.faces]
    side = np.linalg.norm(off - _dot(off, n)[:, None] * n, axis=1)
    w = np.asarray(loc.barycentric)
    fb = np.asarray(surface.is_boundary_vertex)[np.asarray(surface.faces)[loc.faces]]
    # on a boundary edge: the barycentric weight opposite it vanishes, both ends on it
    tiny = 1e-9
    on_edge = np.zeros(len(pts), bool)
    for k in range(3):
        a, b = (k + 1) % 3, (k + 2) % 3
        on_edge |= (w[:, k] <= tiny) & fb[:, a] & fb[:, b]
        on_edge |= (w[:, k] >= 1 - tiny) & fb[:, k]  # at a boundary vertex
    over = on_edge & (side > 1e-6 * float(surface.diagonal))
    return d, over, side, off, n


@dataclass(frozen=True)
class PanelEvaluation:
    """Shape quality of one panel (paper 1, §3.1 Fig. 16 and §4).

    Attributes
    ----------
    id : str
    abs_gaussian_max, abs_gaussian_mean : float
        ``max``/``mean`` |K| of the ruled panel surface (1/length²); 0 = developable.
    rho_min : float
        Smallest radius of Gaussian curvature ``1/√|K|max`` (length; inf if developable).
    deviation_max, deviation_mean : float
        Distance of panel points (rulings sampled across) from the design surface,
        over the points that lie over it.
    overhang_max, overhang_fraction : float
        How far panel points reach beyond the surface's boundary (length) and the
        fraction of sampled points that do (end rulings of curves that run into the
        boundary; trim the panels there when fabricating).
    width_min, width_max : float
        Ruling lengths.
    """

    id: str
    abs_gaussian_max: float
    abs_gaussian_mean: float
    rho_min: float
    deviation_max: float
    deviation_mean: float
    overhang_max: float
    overhang_fraction: float
    width_min: float
    width_max: float


@dataclass(frozen=True)
class SeamEvaluation:
    """Gaps and overlaps between two neighbouring panels (paper 1, Fig. 12).

    Measured along the facing edge of panel ``a``, over the portion that faces ``b``: at
    each of its points ``p`` the facing edge of ``b`` is cut with the plane through ``p``
    normal to the edge; the point counts where the two edges run side by side there
    (within 30°) and are less than half a panel width apart (a wider opening is bare
    surface, counted in the coverage, not a seam gap); the
    signed distance from ``p`` to that point across the edge, in the tangent plane and
    pointing from ``a`` towards ``b``, is a gap when positive and an overlap when
    negative; its part along the surface normal is the step between the panels.

    Attributes
    ----------
    a, b : str
        Panel ids.
    max_gap, gap_area : float
        Largest gap width (length) and gap area (length²) along the seam.
    max_overlap, overlap_area : float
        The same for overlaps.
    max_step : float
        Largest separation of the two edges along the surface normal.
    coverage : float
        Fraction of the edge of ``a`` that faces an edge of ``b`` (0..1).
    """

    a: str
    b: str
    max_gap: float
    gap_area: float
    max_overlap: float
    overlap_area: float
    max_step: float
    coverage: float


@dataclass(frozen=True)
class StripsEvaluation:
    """Evaluation of a panelisation: per panel and per seam, plus totals.

    Attributes
    ----------
    panels : list of PanelEvaluation
    seams : list of SeamEvaluation
        One per pair of neighbouring panels that face each other (see
        :func:`evaluate`).
    units : str
    """

    panels: list[PanelEvaluation] = field(default_factory=list)
    seams: list[SeamEvaluation] = field(default_factory=list)
    units: str = "mm"

    @property
    def abs_gaussian_max(self) -> float:
        """Largest |K| over all panels (1/length²)."""
        return max((p.abs_gaussian_max for p in self.panels), default=0.0)

    @property
    def max_gap(self) -> float:
        """Largest gap width over all seams (length)."""
        return max((s.max_gap for s in self.seams), default=0.0)

    @property
    def max_overlap(self) -> float:
        """Largest overlap width over all seams (length)."""
        return max((s.max_overlap for s in self.seams), default=0.0)

    @property
    def deviation_max(self) -> float:
        """Largest distance of a panel point from the design surface (length)."""
        return max((p.deviation_max for p in self.panels), default=0.0)

    @property
    def overhang_max(self) -> float:
        """Largest reach of a panel beyond the surface's boundary (length)."""
        return max((p.overhang_max for p in self.panels), default=0.0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (infinite or undefined values, e.g. ``rho_min`` of a
        developable panel, become ``None``)."""
        panels = []
        for p in self.panels:
            d = asdict(p)
            for key, val in d.items():
                if isinstance(val, float) and not math.isfinite(val):
                    d[key] = None
            panels.append(d)
        return {"units": self.units, "abs_gaussian_max": self.abs_gaussian_max,
                "max_gap": self.max_gap, "max_overlap": self.max_overlap,
                "deviation_max": self.deviation_max, "overhang_max": self.overhang_max,
                "panels": panels,
                "seams": [asdict(s) for s in self.seams]}


def _gradients(f: NDArray[np.float64], x: NDArray[np.float64], starts: NDArray[np.int64]
               ) -> NDArray[np.float64]:
    """``np.gradient(f[g], x[g], axis=0, edge_order=2)`` of every group ``g`` (rows
    ``starts[g]:starts[g + 1]``, each at least 3 long, with spacing not all equal) at
    once, with numpy's formulas written out term by term in its order, so each group's
    rows are bit for bit what ``np.gradient`` gives it alone. ``f`` (n, 3), ``x`` (n,)."""
    n = len(x)
    out = np.empty_like(f)
    if n == 0:
        return out
    first, last = starts[:-1], starts[1:] - 1
    inner = np.ones(n, bool)
    inner[first] = False
    inner[last] = False
    i = np.flatnonzero(inner)
    dx1 = (x[i] - x[i - 1])[:, None]
    dx2 = (x[i + 1] - x[i])[:, None]
    a = -(dx2) / (dx1 * (dx1 + dx2))
    b = (dx2 - dx1) / (dx1 * dx2)
    c = dx1 / (dx2 * (dx1 + dx2))
    out[i] = a * f[i - 1] + b * f[i] + c * f[i + 1]
    dx1 = (x[first + 1] - x[first])[:, None]
    dx2 = (x[first + 2] - x[first + 1])[:, None]
    a = -(2. * dx1 + dx2) / (dx1 * (dx1 + dx2))
    b = (dx1 + dx2) / (dx1 * dx2)
    c = - dx1 / (dx2 * (dx1 + dx2))
    out[first] = a * f[first] + b * f[first + 1] + c * f[first + 2]
    dx1 = (x[last - 1] - x[last - 2])[:, None]
    dx2 = (x[last] - x[last - 1])[:, None]
    a = (dx2) / (dx1 * (dx1 + dx2))
    b = - (dx2 + dx1) / (dx1 * dx2)
    c = (2. * dx2 + dx1) / (dx2 * (dx1 + dx2))
    out[last] = a * f[last - 2] + b * f[last - 1] + c * f[last]
    return out


def _curvature_maxima(ss: list[Strip]) -> tuple[list[float], list[float]]:
    """``max |gaussian_extreme()|`` and ``mean |gaussian_curvature()|`` of every panel,
    in one vectorised pass over all panels' rulings.

    The ruled-surface terms of :meth:`Strip._ruled_terms` are computed for all panels
    at once, row-wise with the same arithmetic (the differences along each panel by
    :func:`_gradients`), so every panel gets the values its own methods give. Panels
    that take another branch there (fewer than 3 well-spaced samples, evenly spaced
    ones, terms already kept) are measured by their own methods.
    """
    kmax: list[float] = [math.nan] * len(ss)
    kmean: list[float] = [math.nan] * len(ss)
    batch, rows, xs, fill = [], [], [], []
    for p, s in enumerate(ss):
        if "_ruled_cache" not in s.__dict__:
            u = s.arc_length
            use = _spaced(u)
            ui = u[use]
            if len(ui) >= 3:
                dx = np.diff(ui)
                if not (dx <= 0).any() and not (dx == dx[0]).all():
                    batch.append(p)
                    rows.append(np.flatnonzero(use))
                    xs.append(ui)
                    fill.append(None if use.all() else (u, rows[-1]))
                    continue
        Kx = np.abs(s.gaussian_extreme())
        kmax[p], kmean[p] = float(Kx.max()), float(np.abs(s.gaussian_curvature()).mean())
    if not batch:
        return kmax, kmean
    k = np.array([len(ss[p]) for p in batch], np.int64)
    off = np.concatenate([[0], np.cumsum(k)])
    C = np.concatenate([ss[p].center for p in batch])
    L = np.concatenate([ss[p].left for p in batch])
    R = np.concatenate([ss[p].right for p in batch])
    width = np.linalg.norm(R - L, axis=1)
    nrm = width[:, None].copy()
    nrm[nrm == 0] = 1.0
    rul = (R - L) / nrm  # Strip.rulings
    kept = np.concatenate([r + off[g] for g, r in enumerate(rows)])
    starts = np.concatenate([[0], np.cumsum([len(r) for r in rows])])
    r = rul[kept]
    vc = np.einsum("ij,ij->i", C[kept] - L[kept], r)
    d = L[kept] + vc[:, None] * r
    x = np.concatenate(xs)
    dd = _gradients(d, x, starts)
    dr = _gradients(r, x, starts)
    det = np.einsum("ij,ij->i", dd, np.cross(r, dr))
    b = np.cross(dr, r)
    a = np.cross(dd, r) - vc[:, None] * b
    # rulings left out of the differences take their nearest kept neighbour's terms
    take = np.arange(len(kept))
    full = np.empty(int(off[-1]), np.int64)
    for g, f in enumerate(fill):
        lo, hi = int(off[g]), int(off[g + 1])
        if f is None:
            full[lo:hi] = take[starts[g]:starts[g + 1]]
            continue
        u, kp = f
        pos = np.clip(np.searchsorted(u[kp], u), 1, len(kp) - 1)
        near = np.where(np.abs(u - u[kp[pos - 1]]) <= np.abs(u[kp[pos]] - u), pos - 1, pos)
        full[lo:hi] = starts[g] + near
    det, a, b = det[full], a[full], b[full]
    Kx = np.abs(_gaussian_extreme_from_terms(det, a, b, width))  # Strip.gaussian_extreme
    # Strip.gaussian_curvature at the centre point of each ruling
    vcen = np.einsum("ij,ij->i", C - L, rul)[:, None]
    K = np.abs(_gaussian_from_terms(det, a, b, vcen)[:, 0])
    for g, p in enumerate(batch):
        lo, hi = int(off[g]), int(off[g + 1])
        kmax[p], kmean[p] = float(Kx[lo:hi].max()), float(K[lo:hi].mean())
    return kmax, kmean

def _seam_edges(pairs: list[tuple[Strip, Strip]]
                ) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """The facing edges of every pair: from the seam curve the two panels share where
    both name their seam curves (tangent developables, ``meta["neighbours"]``: the edge
    on that side), else by :func:`_facing_edges`' vote. The vote takes the side of each
    of ``b``'s centre points from ``a``'s nearest ruling, which for rulings far from
    perpendicular to the curve (tangent developables near the 20° threshold) is decided
    by the offset along the curve beyond ``a``'s end: on libigl's roof it picked the far
    edge of three pairs of partly side-by-side pieces, a 2.5 m "overlap" each."""
    known: list[tuple[NDArray[np.float64], NDArray[np.float64]] | None] = []
    for a, b in pairs:
        na, nb = a.meta.get("neighbours") or {}, b.meta.get("neighbours") or {}
        shared = ({na.get("left"), na.get("right")} & {nb.get("left"), nb.get("right")}
                  - {None})
        if len(shared) == 1:
            (j,) = shared
            known.append((a.left if na.get("left") == j else a.right,
                          b.left if nb.get("left") == j else b.right))
        else:
            known.append(None)
    rest = [p for p, k in zip(pairs, known) if k is None]
    voted = iter(_facing_edges(rest)) if rest else iter(())
    return [k if k is not None else next(voted) for k in known]


def _facing_edges(pairs: list[tuple[Strip, Strip]]
                  ) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """The facing edges ``(_facing_edge(a, b), _facing_edge(b, a))`` of every pair.

    The same vote as :func:`_facing_edge` (one k-d tree per panel, kept across pairs),
    counted in two halves: every other centre point of ``b`` first, the rest only where
    the first half leaves the outcome open (the sum of the ``m`` votes is decided once
    it is farther from the threshold than the votes left, which for side-by-side
    panels, all voting alike, it is after half of them). A sum of ±1 and 0 is exact in
    any order, so the sides are the ones of the full vote.
    """
    kernel = numba_nearest_kernel()
    if kernel is not None and pairs:
        return _facing_edges_compiled(kernel, pairs)
    from scipy.spatial import cKDTree

    trees: dict[int, Any] = {}

    def side(a: Strip, b: Strip) -> NDArray[np.float64]:
        tree = trees.get(id(a))
        if tree is None:
            tree = trees[id(a)] = cKDTree(a.center)
        first = b.center[::2]
        _, j = tree.query(first)
        vote = float(np.sum(np.sign(_dot(first - a.center[j], a.left[j] - a.right[j]))))
        rest = len(b.center) - len(first)
        if not (vote - rest >= 0 or vote + rest < 0):  # open: count the other half
            second = b.center[1::2]
            _, j = tree.query(second)
            vote += float(np.sum(np.sign(_dot(second - a.center[j],
                                              a.left[j] - a.right[j]))))
        return a.left if vote >= 0 else a.right

    return [(side(a, b), side(b, a)) for a, b in pairs]


def _facing_edges_compiled(kernel: Any, pairs: list[tuple[Strip, Strip]]
                           ) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """:func:`_facing_edges` with the nearest rulings from one compiled call
    (:func:`fabkit.geometry._kernels._nearest_kernel`: each panel's centre points sorted
    along its longest extent, an exact scan outward from the query's place) and every
    vote counted in full. Of two rulings exactly as near the lowest is taken, where the
    k-d tree's pick is unspecified; the votes are those of :func:`_facing_edge`."""
    slot: dict[int, int] = {}
    panels: list[Strip] = []
    for a, b in pairs:
        for s in (a, b):
            if id(s) not in slot:
                slot[id(s)] = len(panels)
                panels.append(s)
    n = np.array([len(s) for s in panels], np.int64)
    off = np.concatenate([[0], np.cumsum(n)])
    C = np.concatenate([s.center for s in panels])
    axis = np.array([int(np.argmax(s.center.max(axis=0) - s.center.min(axis=0)))
                     for s in panels], np.int64)
    grp = np.repeat(np.arange(len(panels)), n)
    key = C[np.arange(len(C)), axis[grp]]
    order = np.lexsort((key, grp))
    # query q: the centre points of panel "of" against the panel "into" (whose edge)
    into = np.array([slot[id(x)] for a, b in pairs for x in (a, b)], np.int64)
    of = np.array([slot[id(x)] for a, b in pairs for x in (b, a)], np.int64)
    src = np.concatenate([np.arange(off[o], off[o + 1]) for o in of])
    owner = np.repeat(into, n[of])
    near = np.empty(len(src), np.int64)
    Q = C[src]
    kernel(C, axis, off, np.ascontiguousarray(order, dtype=np.int64),
           np.ascontiguousarray(key[order]), Q, owner, near)
    across = np.concatenate([s.left - s.right for s in panels])
    side = _dot(Q - C[near], across[near])
    votes = np.add.reduceat(np.sign(side), np.concatenate([[0], np.cumsum(n[of])[:-1]]))
    edge = [panels[t].left if v >= 0 else panels[t].right
            for t, v in zip(into.tolist(), votes.tolist(), strict=True)]
    return [(edge[2 * q], edge[2 * q + 1]) for q in range(len(pairs))]


def _facing_edge(a: Strip, b: Strip, trees: dict[int, Any] | None = None
                 ) -> tuple[NDArray[np.float64], float]:
    """The edge of ``a`` (left or right) on the side where ``b`` lies, and that side.

    Decided by a vote of ``b``'s centre points: the side of ``a``'s nearest ruling each
    one is on (robust for panels that overlap only along part of their length).
    ``trees`` keeps the k-d tree of each panel's centre line across calls (by ``id``).
    """
    from scipy.spatial import cKDTree
    tree = trees.get(id(a)) if trees is not None else None
    if tree is None:
        tree = cKDTree(a.center)
        if trees is not None:
            trees[id(a)] = tree
    _, j = tree.query(b.center)
    side = _dot(b.center - a.center[j], a.left[j] - a.right[j])
    return (a.left, 1.0) if float(np.sum(np.sign(side))) >= 0 else (a.right, -1.0)


def _facing_fraction(Ea: NDArray[np.float64], t: NDArray[np.float64],
                     Eb: NDArray[np.float64], ok: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Share of each segment of ``Ea`` with one facing end that still faces ``Eb``.

    Where only one end of a segment ``i, i+1`` of ``Ea`` faces ``Eb``, an end point of
    ``Eb`` lies between the two cross-section planes (through ``Ea[i]`` and ``Ea[i+1]``,
    normal to the tangents ``t``); its signed distances to them are interpolated
    linearly to the plane through it. Counting such a segment as wholly unfaced (or
    wholly faced) would make the coverage jump by one segment when two edges that end
    at the same point end a fraction of a micrometre apart one way or the other. Where
    no end of ``Eb`` lies between the planes (the edges part by more than the width
    there), the segment does not count. Shape ``(len(Ea) - 1,)``; 0 elsewhere.
    """
    out = np.zeros(max(len(Ea) - 1, 0))
    for i in np.flatnonzero(ok[:-1] != ok[1:]):
        o, f = (i, i + 1) if ok[i] else (i + 1, i)
        for e in (Eb[0], Eb[-1]):
            so, sf = float(np.dot(e - Ea[o], t[o])), float(np.dot(e - Ea[f], t[f]))
            if so * sf <= 0 and so != sf:
                out[i] = max(out[i], abs(so) / (abs(so) + abs(sf)))
    return out


def _crossings(Ea: NDArray[np.float64], t: NDArray[np.float64], Eb: NDArray[np.float64],
               i: NDArray[np.int64], j: NDArray[np.int64]
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Where segment ``j`` of ``Eb`` crosses the plane through ``Ea[i]`` normal to
    ``t[i]``, for candidate pairs ``(i, j)``: offsets ``X - Ea[i]`` (c, 3) and their
    lengths (c,), ``inf`` where the segment does not cross."""
    base = Eb[j] - Ea[i]
    seg = Eb[j + 1] - Eb[j]
    s1 = np.einsum("nj,nj->n", base, t[i])
    s2 = np.einsum("nj,nj->n", Eb[j + 1] - Ea[i], t[i])
    cross = (s1 * s2 <= 0) & (s1 != s2)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.where(cross, s1 / (s1 - s2), 0.0)
    D = base + lam[:, None] * seg
    return D, np.where(cross, np.linalg.norm(D, axis=1), np.inf)


def _closest_crossings(Ea: NDArray[np.float64], t: NDArray[np.float64],
                       Eb: NDArray[np.float64], reach: float
                       ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """For each point of ``Ea``: the segment of ``Eb`` whose crossing with the
    cross-section plane (through ``Ea[i]``, normal to ``t[i]``) is closest, with its
    offset and distance, wherever that distance is at most ``reach``.

    Returns ``(j (k,), dist (k,), D (k, 3))``; ``dist`` is ``inf`` (and ``j`` 0) where no
    crossing lies within ``reach``. Of equal distances the lowest ``j`` wins, as a scan
    over all segments would pick. One seam of :func:`_closest_crossings_many`.
    """
    return _closest_crossings_many(Ea, t, Eb, np.zeros(len(Ea), np.int64),
                                   np.array([0, len(Eb)], np.int64),
                                   np.array([float(reach)]))


def _closest_crossings_many(Ea: NDArray[np.float64], t: NDArray[np.float64],
                            Eb: NDArray[np.float64], seam_a: NDArray[np.int64],
                            starts_b: NDArray[np.int64], reach: NDArray[np.float64]
                            ) -> tuple[NDArray[np.int64], NDArray[np.float64],
                                       NDArray[np.float64]]:
    """:func:`_closest_crossings` of many seams at once, with one k-d tree of all facing
    edge points and one of all segment midpoints.

    ``Ea`` (K, 3) holds the points of every seam's edge (``seam_a`` (K,) says whose),
    ``Eb`` (M, 3) the other edges one after another, seam ``s``'s being rows
    ``starts_b[s]:starts_b[s + 1]``; ``reach`` (S,) per seam. ``j`` is the segment index
    within the seam's ``Eb``.

    A crossing of segment ``j`` lies within its half length ``h_j`` of the segment's
    midpoint, so only segments with midpoints within ``reach + h_max`` can matter (h_max
    per seam); the k-d trees give them, pairs of different seams are dropped. Asked
    first within ``r0 = 8 h_max`` (two edges side by side cross there), points whose
    best crossing is farther than ``r0 - h_max`` (which a segment outside could beat)
    are asked again up to the full reach.
    """
    from scipy.spatial import cKDTree

    k = len(Ea)
    j_best = np.zeros(k, np.int64)
    d_best = np.full(k, np.inf)
    D_best = np.zeros((k, 3))
    n_seams = len(reach)
    seam_b = np.repeat(np.arange(n_seams), np.diff(starts_b))
    # segment g joins Eb[g] and Eb[g + 1] of the same seam
    gseg = np.flatnonzero(seam_b[:-1] == seam_b[1:]) if len(Eb) > 1 else np.zeros(0, np.int64)
    if k == 0 or gseg.size == 0:
        return j_best, d_best, D_best
    seam_g = seam_b[gseg]
    mid = 0.5 * (Eb[gseg] + Eb[gseg + 1])
    half = 0.5 * np.linalg.norm(Eb[gseg + 1] - Eb[gseg], axis=1)
    hmax = np.zeros(n_seams)
    np.maximum.at(hmax, seam_g, half)
    has = np.zeros(n_seams, bool)
    has[seam_g] = True
    full = reach + hmax * (1 + 1e-9) + 1e-12 * np.maximum(reach, 1.0)
    radius = np.minimum(8.0 * hmax, full)
    # the seams side by side along x, far enough apart that no pair of two seams is
    # within any radius; the shifted coordinates only choose candidates (with a margin
    # for their rounding), the crossings are computed from the given ones
    lo = np.minimum(Ea.min(axis=0), Eb.min(axis=0))
    span = float(np.max(np.maximum(Ea.max(axis=0), Eb.max(axis=0)) - lo))
    pitch = 2.0 * span + 4.0 * float(full.max()) + 1.0
    shift = np.zeros((n_seams, 3))
    shift[:, 0] = pitch * np.arange(n_seams)
    margin = 1e-12 * (pitch * n_seams + span)
    kernel = numba_crossings_kernel()
    if kernel is not None:  # one compiled scan, each point's window of segments
        return _closest_crossings_compiled(kernel, Ea, t, Eb, seam_a, starts_b, reach,
                                           gseg, seam_g, mid, full)
    tree_b = cKDTree(mid - lo + shift[seam_g])
    todo = np.flatnonzero(has[seam_a])
    for last in (False, True):
        if not todo.size:
            break
        sa = seam_a[todo]
        pairs = cKDTree(Ea[todo] - lo + shift[sa]).sparse_distance_matrix(
            tree_b, float(radius[sa].max()) + margin, output_type="ndarray")
        ii = np.asarray(pairs["i"], dtype=np.int64)
        jj = np.asarray(pairs["j"], dtype=np.int64)
        i, jg = todo[ii], gseg[jj]
        D, d = _crossings(Ea, t, Eb, i, jg)
        j = jg - starts_b[seam_a[i]]
        if d.size:
            order = np.lexsort((j, d, i))
            first = np.ones(order.size, bool)
            first[1:] = i[order[1:]] != i[order[:-1]]
            b = order[first & np.isfinite(d[order])]
            j_best[i[b]], d_best[i[b]], D_best[i[b]] = j[b], d[b], D[b]
        if last:
            break
        # a segment beyond the radius crosses at least radius - h_max away
        sa = seam_a[todo]
        todo = todo[(radius[sa] < full[sa]) & ~(d_best[todo] < radius[sa] - hmax[sa])]
        radius = full
    far = d_best > reach[seam_a]  # treated as no crossing, like a scan would decide
    j_best[far], d_best[far], D_best[far] = 0, np.inf, 0.0
    return j_best, d_best, D_best


def _closest_crossings_compiled(kernel: Any, Ea: NDArray[np.float64], t: NDArray[np.float64],
                                Eb: NDArray[np.float64], seam_a: NDArray[np.int64],
                                starts_b: NDArray[np.int64], reach: NDArray[np.float64],
                                gseg: NDArray[np.int64], seam_g: NDArray[np.int64],
                                mid: NDArray[np.float64], full: NDArray[np.float64]
                                ) -> tuple[NDArray[np.int64], NDArray[np.float64],
                                           NDArray[np.float64]]:
    """:func:`_closest_crossings_many` by the compiled scan
    (:func:`fabkit.geometry._kernels._crossings_kernel`): per seam its segments sorted
    by the midpoint coordinate along the seam's longest extent, each point scanning
    those within ``full`` (reach + longest half segment) of its own coordinate, the
    only ones whose crossings can lie within the reach. The offsets and distances of
    the chosen segments are then computed by :func:`_crossings`, as the k-d tree path
    computes them."""
    n_seams = len(reach)
    axis = np.zeros(n_seams, np.int64)
    for s in np.unique(seam_g).tolist():
        e = Eb[starts_b[s]:starts_b[s + 1]]
        axis[s] = int(np.argmax(e.max(axis=0) - e.min(axis=0)))
    key = mid[np.arange(len(gseg)), axis[seam_g]]
    order = np.lexsort((key, seam_g))
    gstart = np.searchsorted(seam_g[order], np.arange(n_seams + 1))
    best_g = np.empty(len(Ea), np.int64)
    kernel(np.ascontiguousarray(Ea), np.ascontiguousarray(t), np.ascontiguousarray(Eb),
           np.ascontiguousarray(seam_a, dtype=np.int64), axis,
           np.ascontiguousarray(full, dtype=np.float64), gstart.astype(np.int64),
           np.ascontiguousarray(gseg[order], dtype=np.int64),
           np.ascontiguousarray(key[order]), best_g)
    k = len(Ea)
    j_best = np.zeros(k, np.int64)
    d_best = np.full(k, np.inf)
    D_best = np.zeros((k, 3))
    i = np.flatnonzero(best_g >= 0)
    D, d = _crossings(Ea, t, Eb, i, best_g[i])
    ok = d <= reach[seam_a[i]]  # farther counts as no crossing, as in the k-d tree path
    i = i[ok]
    j_best[i] = best_g[i] - starts_b[seam_a[i]]
    d_best[i], D_best[i] = d[ok], D[ok]
    return j_best, d_best, D_best


def _seam(a: Strip, b: Strip, surface: Surface | None, trees: dict[int, Any] | None = None,
          edges: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
          normals: NDArray[np.float64] | None = None) -> SeamEvaluation:
    """One seam; ``edges`` (the facing edges of ``a`` and ``b``) and ``normals`` (the
    surface normals at ``a``'s edge) when :func:`evaluate` found them for all seams
    at once. One seam of :func:`_seams`."""
    Ea, Eb = edges if edges is not None else (_facing_edge(a, b, trees)[0],
                                              _facing_edge(b, a, trees)[0])
    if normals is None:
        if surface is not None:
            loc = surface.locate(Ea)
            normals = np.asarray(surface.normal_at(loc.faces, loc.barycentric))
        else:
            normals = np.asarray(a.normals)
    return _seams([(a, b)], [(Ea, Eb)], normals)[0]


def _group_medians(values: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """``np.median`` of each array (non-empty) of ``values``: the middle value, or the
    mean of the two middle ones, of each sorted."""
    srt = [np.sort(v) for v in values]
    n = np.array([len(v) for v in values], np.int64)
    m1 = np.array([v[(len(v) - 1) // 2] for v in srt], np.float64)
    m2 = np.array([v[len(v) // 2] for v in srt], np.float64)
    return np.where(n % 2 == 1, m1, (m1 + m2) / 2.0)


def _seams(pairs: list[tuple[Strip, Strip]],
           edges: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
           normals: NDArray[np.float64]) -> list[SeamEvaluation]:
    """Every seam of ``pairs`` at once: ``edges`` are the facing edges of each pair (a's,
    b's), ``normals`` the surface normals at all of a's edge points, seam after seam.

    The arithmetic per point is that of one seam on its own (row-wise), the crossings
    come from one k-d tree pair (:func:`_closest_crossings_many`), and the sums and
    maxima are taken seam by seam, so each seam gets the values it would alone.
    """
    n_s = len(pairs)
    ka = np.array([len(e[0]) for e in edges], np.int64)
    kb = np.array([len(e[1]) for e in edges], np.int64)
    starts_a = np.concatenate([[0], np.cumsum(ka)])
    starts_b = np.concatenate([[0], np.cumsum(kb)])
    seam_a = np.repeat(np.arange(n_s), ka)
    Ea = np.concatenate([e[0] for e in edges])
    Eb = np.concatenate([e[1] for e in edges])
    # np.gradient of each edge: central differences inside, one-sided at its two ends
    g = np.empty_like(Ea)
    g[1:-1] = (Ea[2:] - Ea[:-2]) / 2.0
    s0, s1 = starts_a[:-1], starts_a[1:] - 1
    g[s0] = Ea[s0 + 1] - Ea[s0]
    g[s1] = Ea[s1] - Ea[s1 - 1]
    t = _unit(g)
    N = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    N = _unit(N - _dot(N, t)[:, None] * t)
    u = _unit(np.cross(N, t))
    centre = np.concatenate([a.center for a, _ in pairs])
    u = np.where((_dot(u, Ea - centre) < 0)[:, None], -u, u)  # from a towards b
    widths: dict[int, NDArray[np.float64]] = {}
    for a, b in pairs:
        for panel in (a, b):
            if id(panel) not in widths:
                widths[id(panel)] = panel.widths
    width_ref = _group_medians([np.concatenate([widths[id(a)], widths[id(b)]])
                                for a, b in pairs])
    j, dist, D = _closest_crossings_many(Ea, t, Eb, seam_a, starts_b, 0.5 * width_ref)
    # facing: the two edges run side by side there (within 30°) and less than half a
    # panel apart; a wider opening is bare surface (coverage), not a seam
    jb = np.minimum(starts_b[seam_a] + j, max(len(Eb) - 2, 0))
    one = kb[seam_a] <= 1
    tb = _unit(Eb[jb + 1] - Eb[jb]) if len(Eb) > 1 else np.zeros_like(Ea)
    tb[one] = 0.0
    side_by_side = np.abs(np.einsum("nj,nj->n", tb, t)) >= math.cos(math.radians(30))
    found = np.isfinite(dist) & (dist <= 0.5 * width_ref[seam_a]) & side_by_side
    gap = np.where(found, np.einsum("nj,nj->n", D, u), np.nan)
    step = np.where(found, np.abs(np.einsum("nj,nj->n", D, N)), 0.0)
    ok = np.isfinite(gap)
    dl_all = np.linalg.norm(np.diff(Ea, axis=0), axis=1)
    g0 = np.where(ok, gap, 0.0)
    gp_all, ov_all = np.maximum(g0, 0.0), np.maximum(-g0, 0.0)
    out = []
    for s, (a, b) in enumerate(pairs):
        lo, hi = int(starts_a[s]), int(starts_a[s + 1])
        k = hi - lo
        gp, ov, oks = gp_all[lo:hi], ov_all[lo:hi], ok[lo:hi]
        dl = dl_all[lo:hi - 1]
        both = oks[:-1] & oks[1:]
        frac = both.astype(np.float64) + _facing_fraction(Ea[lo:hi], t[lo:hi],
                                                          Eb[starts_b[s]:starts_b[s + 1]], oks)
        area_g = float(np.sum(frac * 0.5 * (gp[:-1] + gp[1:]) * dl))
        area_o = float(np.sum(frac * 0.5 * (ov[:-1] + ov[1:]) * dl))
        cov = float(np.sum(frac * dl) / max(float(dl.sum()), 1e-300))
        out.append(SeamEvaluation(a.id, b.id, float(gp.max()) if k else 0.0, area_g,
                                  float(ov.max()) if k else 0.0, area_o,
                                  float(step[lo:hi].max()), cov))
    return out


def _neighbour_pairs(ss: list[Strip]) -> list[tuple[Strip, Strip]]:
    """Pairs of panels across a seam: by ``meta["curve_index"]`` when every panel has one
    (binormal panels on neighbouring curves, tangent developables two curves apart;
    pieces of broken curves pair with every piece of the neighbour curve), else
    consecutive panels of the list. Tangent developables laid by rows
    (``meta["row"]``, :func:`fabkit.strips.tangent_developable` with ``rows``) pair
    where one's seam curve (``meta["neighbours"]``) is the other's."""
    if all("row" in s.meta and isinstance(s.meta.get("neighbours"), dict) for s in ss):
        seams = [{s.meta["neighbours"].get(k) for k in ("left", "right")} - {None} for s in ss]
        return [(a, b) for ia, a in enumerate(ss) for ib, b in enumerate(ss)
                if ib > ia and a.meta["row"] != b.meta["row"] and seams[ia] & seams[ib]]
    idx = [s.meta.get("curve_index") for s in ss]
    if not all(isinstance(i, int | np.integer) for i in idx) or len(set(idx)) < 2:
        return list(itertools.pairwise(ss))
    u = sorted({int(i) for i in idx})  # type: ignore[arg-type]
    step = min(b - a for a, b in itertools.pairwise(u))
    by_index: dict[int, list[Strip]] = {}
    for s in ss:  # in list order, so pairs come out as a scan of (a, b) would give them
        by_index.setdefault(int(s.meta["curve_index"]), []).append(s)
    return [(a, b) for a in ss for b in by_index.get(int(a.meta["curve_index"]) + step, [])]


def evaluate(strips: list[Strip], surface: Surface | None = None) -> StripsEvaluation:
    """Evaluate panels: Gaussian curvature, deviation from Φ, gaps and overlaps.

    Parameters
    ----------
    strips : list of Strip
        Panels in order across the pattern (what :func:`strips_from_pattern` or
        :func:`tangent_developable` return). Neighbours are found from
        ``meta["curve_index"]`` (panels on curves ``i`` and ``i + step``, step the
        smallest index difference: 1 for binormal panels, 2 for tangent developables);
        without it, consecutive panels of the list are neighbours. Pairs whose edges do
        not face each other anywhere are left out.
    surface : Surface, optional
        The design surface; defaults to ``strips[0].surface``.

    Returns
    -------
    StripsEvaluation
    """
    ss = list(strips)
    if not ss:
        raise InvalidInput("strips must hold at least one Strip, got none")
    for j, s in enumerate(ss):
        if not isinstance(s, Strip):
            raise InvalidInput(f"strips[{j}] must be a Strip, got {type(s).__name__}")
        if len(s) < 2:
            raise InvalidInput(f"strip {s.id} has {len(s)} ruling; at least 2 are needed",
                               ids=[s.id], kind="panels")
    surf = surface if surface is not None else ss[0].surface
    panels = []
    kmaxs, kmeans = _curvature_maxima(ss)
    for s, kmax, kmean in zip(ss, kmaxs, kmeans, strict=True):
        keys = ("deviation_max", "deviation_mean", "overhang_max", "overhang_fraction")
        if surf is None:
            dmax, dmean, omax, ofrac = (math.nan,) * 4
        elif s.surface is surf and all(key in s.meta for key in keys):  # measured already
            dmax, dmean, omax, ofrac = (float(s.meta[key]) for key in keys)
        else:
            dmax, dmean, omax, ofrac = _deviation(surf, s)
        panels.append(PanelEvaluation(s.id, kmax, kmean,
                                      1.0 / math.sqrt(kmax) if kmax > 0 else math.inf,
                                      dmax, dmean, omax, ofrac, float(s.widths.min()),
                                      float(s.widths.max())))
    pairs = _neighbour_pairs(ss)
    edges = _seam_edges(pairs)
    normals: list[Any] = [None] * len(pairs)
    if surf is not None and pairs:  # the surface normals at every seam, one query
        allE = np.concatenate([e[0] for e in edges])
        loc = surf.locate(allE)
        N = np.asarray(surf.normal_at(loc.faces, loc.barycentric))
        normals = np.split(N, np.cumsum([len(e[0]) for e in edges])[:-1])
    if surf is None:
        normals = [np.asarray(a.normals) for a, _ in pairs]
    seams = [se for se in (_seams(pairs, edges, np.concatenate(normals)) if pairs else [])
             if se.coverage > 0]
    return StripsEvaluation(panels, seams, surf.units if surf is not None else "mm")


