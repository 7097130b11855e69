"""Tangent-developable panels (paper 1 §3.1, Figs. 9–10): the developable surface
circumscribed to the design surface along an even-indexed geodesic — rulings conjugate to
the tangent, near-tangent rulings replaced by interpolation, trimmed at the odd neighbours
and optimised (per panel, or all panels together in :mod:`fabkit.strips.trim_opt`)."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from fabkit._util.arrays import check_positive
from fabkit._util.arrays import dot as _dot
from fabkit._util.arrays import unit as _unit
from fabkit.errors import GeometryError, InvalidInput
from fabkit.strips.checks import _check_curve, _check_threshold, _check_width, _diagnose, _frame
from fabkit.strips.conjugate import (
    CONJUGATE,
    TANGENT_ANCHOR,
    conjugate_rulings,
    discrete_developable,
    smooth_conjugate,
)
from fabkit.strips.fit import fit_panels
from fabkit.strips.placement import PLACEMENTS, offset_vectors, secant_offset
from fabkit.strips.polyline import (
    _fill,
    _param,
    _point_polyline,
)
from fabkit.strips.sampling import MAX_AUTO_RULINGS, _curves_of, _pieces, resample_for_panels
from fabkit.strips.strip import (
    Strip,
    _deviation,
)
from fabkit.strips.tangent_trim import CLIP_UNREACHED as CLIP_UNREACHED
from fabkit.strips.tangent_trim import FILL_MIN as FILL_MIN
from fabkit.strips.tangent_trim import (
    _binormal_fills,
    _seam_curves,
    _sub_curve,
    _trim,
    refill,
    secant_fill,
)
from fabkit.strips.trim import trim_at_regression
from fabkit.strips.trim_opt import TrimPlan, _TrimProblem, optimise_trims

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.curves import SurfaceCurve
    from fabkit.geometry.surface import Surface


#: Default weights of the global optimisation of step 4 (see :func:`tangent_developable`).
#: ``seam`` (facing edges meeting across a seam curve) outweighs
#: ``neighbour`` (each edge on the seam curve) 3 : 1: straight rulings pass the seam curve
#: off Φ, each panel's at its own height, so the two pull apart; at 1 : 1 the worst gap
#: was 6.0 % of the width on the igloo (300 mm) and 1.03 % on libigl's roof (2.4 m), at
#: 3 : 1 3.3 % and 0.86 % (the median 1.05 → 0.25 %, 0.08 → 0.02 %), the deviation the
#: same on the roof and the Rhino hypar, up 16 % on the lilium (10 : 1 closes no more).
DEFAULT_WEIGHTS = {"neighbour": 1.0, "surface": 1.0, "geodesic": 1.0, "smooth": 1.0,
                   "developable": 1.0, "regularise": 0.01, "seam": 3.0}


#: Step-4 modes of :func:`tangent_developable` (``True`` is ``"trim"``).
OPTIMIZE = ("trim", "free")

#: What :func:`tangent_developable` does where rulings had to be deleted.
GAPS = ("cut", "fill")

#: What :func:`tangent_developable` puts where ``gaps="cut"`` leaves an even curve bare.
FILLS = (None, "binormal")

#: Fewest rulings of a panel cut out of a longer one (``gaps="cut"``; second-order
#: differences need three, and a piece of 3-4 rulings at a hole was all folding on a roof).
MIN_PIECE_RULINGS = 5

#: Under ``gaps="cut"`` with ``conjugate="smooth"``, rulings whose |K| at the centre stays
#: above this fraction of the surface's |K|max (for a nearly developable surface, of 1 % of
#: its largest κ²) after :func:`discrete_developable` are cut out too (a tenth of issue
#: 19's goal of 1e-6).
UNRESOLVED_K = 1e-7

#: With ``fill="binormal"``: a tangent ruling that passes its seam curve farther than
#: MISS_RATIO × the binormal ruling of its sample + MISS_FLOOR × the curves' spacing (or
#: misses it where the binormal reaches it) is deleted, and the fill takes the stretch.
MISS_RATIO = 2.0
MISS_FLOOR = 0.05

#: Under ``gaps="cut"``, a RuntimeWarning names the curves when more than this share
#: of the even curves' length (the goals' 1 % of issue 19) is left without panel.
UNCOVERED_WARN = 0.01


def _check_weights(weights: dict[str, float] | None) -> dict[str, float]:
    out = dict(DEFAULT_WEIGHTS)
    for key, val in (weights or {}).items():
        if key not in DEFAULT_WEIGHTS:
            raise InvalidInput(f"unknown optimisation weight {key!r}; known weights: "
                               f"{', '.join(DEFAULT_WEIGHTS)}")
        out[key] = check_positive(val, f"weights[{key!r}]", allow_zero=True)
    return out


def tangent_developable(surface: Surface, curves: Any, width: float | None = None,
                        threshold: float = math.radians(20.0), *, conjugate: str = "smooth",
                        optimize: bool | str = True, weights: dict[str, float] | None = None,
                        max_nfev: int = 50, spacing: float | str | None = "auto",
                        split_at_breakpoints: bool = True, gaps: str = "cut",
                        anchor: float | None = TANGENT_ANCHOR, placement: str = "tangent",
                        rows: Any = None, fill: str | None = None) -> list[Strip]:
    """Developable panels circumscribed to Φ along the even geodesics (paper 1, §3.1).

    The four steps of the paper, for each geodesic ``s_i`` with even ``i``:

    1. rulings ``U_i(x)`` conjugate to the tangent ``T_i(x)`` (see
       :func:`conjugate_rulings`) — the tangent developable Ψ_i, tangent to Φ along s_i;
    2. rulings enclosing less than ``threshold`` with ``T_i`` (or undefined, where Φ is
       flat along T) are deleted; the paper fills the holes by interpolating the ruling
       angle in the (T, B) plane over arc length (``gaps="fill"``); by default
       (``gaps="cut"``) the panel ends there and a new one starts after the hole;
    3. each ruling is trimmed at the points ``A_i(x)``, ``B_i(x)`` closest to the
       neighbour geodesics ``s_{i−1}``, ``s_{i+1}`` (line-to-polyline closest points);
       a side without a neighbour is trimmed at ``width/2`` from the curve, or, with
       ``width=None``, mirrors the other side;
    4. the trim points are optimised globally (:func:`scipy.optimize.least_squares`,
       sparse Jacobian) so that the trim curves are smooth, on the neighbour geodesics
       and meet their neighbours' (``optimize="trim"``, all panels in one problem,
       rulings kept); or ``A_i``, ``B_i`` per panel, also pulling the ruling segments
       onto Φ (``optimize="free"``, the paper's formulation, :class:`_TrimProblem`);
       developability is reported before and after.

    With ``conjugate="smooth"`` (default) step 1 takes the characteristic lines of the
    smoothed tangent planes along the smoothed curve (:func:`smooth_conjugate`): the
    panel is developable by construction wherever no ruling had to be deleted, on
    irregular meshes too.

    Why cut: interpolated rulings are not characteristic lines, so a filled panel is
    not developable (on libigl's roof the 7 of 18 panels with filled holes reached 19×
    the surface's |K|max, and the free step 4 that makes their quads planar took 1.5 s
    per panel). Within Φ's tangent plane the conjugate direction is the only ruling of
    a developable through the curve; near an asymptotic tangent it is the tangent
    itself, and a developable that keeps its rulings away from it must tilt off Φ. So
    each run of kept rulings (at least :data:`MIN_PIECE_RULINGS`) becomes its own panel,
    developable by construction (its rulings turned in the tangent plane so the
    measured det(c′, r, r′) vanishes, :func:`discrete_developable`, ≤ 3°; rulings where
    that is ill-posed, next to an asymptotic tangent, are cut out too:
    ``meta["deleted_unresolved"]``, :data:`UNRESOLVED_K`), and the holes are reported
    (``meta["cut"]``:
    ``pieces``, their ``spans`` in arc length, ``uncovered_length`` of the curve); a
    curve whose rulings are all near-tangent gets no panel; when more than
    :data:`UNCOVERED_WARN` of the even curves' length is bare a RuntimeWarning names
    the curves (on libigl's roof 14.6 % at 1.2 m spacing and still 13.0 % at 0.4 m;
    a 10° / 5° threshold leaves 11.9 % / 12.9 % and makes rulings fold and panels
    reach 10 m: the stretches run near-asymptotic).

    Beyond the paper: rulings that cross their neighbours inside the trimmed panel
    (``Strip.singular_rulings``) are deleted like the near-tangent ones (up to six
    rounds); with ``gaps="fill"``, where the filled fan still turns too fast its turning rate is
    limited so the edge of regression stays off the panel (``rate_limited_rulings``,
    those rulings are then only nearly conjugate); step 4 keeps the quads planar
    (weight ``developable``; 0 is the paper's formulation), and an optimum that would
    fold rulings over each other is retried with a stronger pull to the start, or not
    taken.

    Parameters
    ----------
    surface : Surface
        The design surface Φ.
    curves : sequence of SurfaceCurve, or a Pattern (its ``.curves``)
        The geodesics ``s_0, s_1, …`` in order across the pattern (neighbours adjacent).
    width : float, optional
        Panel width (model units) used where a curve has no neighbour on a side.
        Required for a single curve.
    threshold : float
        Radians in (0, π/2); the paper's 20° by default.
    conjugate : {"smooth", "discrete", "curvature"}
        How step 1 gets conjugate directions (see :func:`conjugate_rulings`).
    optimize : bool or {"trim", "free"}
        Step 4. ``True`` / ``"trim"`` (default): the trims of all panels together, their
        rulings kept (:func:`fabkit.strips.trim_opt.optimise_trims`: on the neighbour
        geodesics, facing edges meeting across shared seams, smooth), so the panels stay
        as developable as steps 1–3 made them; ``"free"``: the paper's per-panel
        optimisation of ``A_i``, ``B_i`` (:class:`_TrimProblem`, which also pulls the
        rulings onto Φ but puts |K| back up 30–70× on irregular meshes); ``False``: the
        trimmed tangent developables of step 3.
    weights : dict, optional
        Weights of step 4 (keys of :data:`DEFAULT_WEIGHTS`).
    max_nfev : int
        Evaluation budget of the optimiser (it stops earlier at 1e-6 relative change).
    spacing : float, "auto" or None
        Resample each panel's guiding curve at this arc-length step first
        (:func:`resample_for_panels`): traced geodesics have a sample at every edge crossing, and
        finite differences over very close samples make the panel's measured K noisy.
        ``"auto"`` is half the mean edge length of ``surface`` (at most
        :data:`MAX_AUTO_RULINGS` rulings per panel); ``None`` keeps the samples as given.
    split_at_breakpoints : bool
        A piecewise geodesic (``curve.breakpoints``, e.g. from the evolution method)
        gets one panel per geodesic piece: at a breakpoint the tangent, and with it the
        conjugate rulings, jump, and a panel across it would not unfold straight.
    gaps : {"cut", "fill"}
        Where rulings were deleted (step 2 and folding ones): ``"cut"`` (default) ends
        the panel and starts the next after the hole; ``"fill"`` is the paper's
        interpolation (with the turning-rate limit and, under ``optimize="trim"``, the
        free step 4 for those panels).
    anchor : float or None
        With ``conjugate="smooth"``: hold the panel's centre line to Φ over this many
        kernel widths (:func:`fabkit.strips.conjugate.smooth_conjugate`); default
        :data:`~fabkit.strips.conjugate.TANGENT_ANCHOR` (2). ``None``: the zero-mean
        integral of the polyline's slope, which drifts off Φ by centimetres on long
        curves (the deviation then does not fall with the width).
    placement : {"tangent", "secant", "fit"}
        ``"tangent"`` (default): the panel touches Φ along its curve (the paper's Ψ_i);
        ``"secant"``: each panel is offset along its own normals by the midpoint of its
        signed distances to Φ (before step 4's joint trim, which then trims the offset
        rulings), so it cuts Φ and its largest deviation is about halved; an offset
        developable is developable (:mod:`fabkit.strips.placement`); ``"fit"``: the
        secant panels' trim points then fitted to Φ all together, free in space
        (:mod:`fabkit.strips.fit`: on Φ, developable as measured, facing edges meeting,
        over their seam curves, not folding; taken only when no worse: on coarse meshes
        the deviation drops (raw Rhino hypar 36 → 26 mm), on smooth ones mostly the
        seams close; 0.2-0.5 s more per panel).
        ``meta["placement"]`` holds the offset (model units, along the panel normal)
        and, for ``"fit"``, the fit's report.
    rows : sequence of sequences of int, optional
        The curves' indices by row across the pattern, when a row holds several curves
        (a level set of the evolution in several components, regions filled after it:
        ``pattern.params["rows"]``, what :func:`strips_from_pattern` passes). Curves of
        even rows carry panels; each side is trimmed at the nearest curve of the rows
        beside it that runs alongside the curve on that side. Default: one curve per
        row, in the order given.
    fill : {None, "binormal"}
        With ``gaps="cut"``: ``"binormal"`` gives each stretch of an even curve left
        without panel (near-asymptotic or folding rulings, a whole curve where all are)
        a binormal panel (:func:`fabkit.strips.binormal`, paper 1 §3.2) whose rulings
        reach the seam curves as the tangent pieces' do (``width/2`` on a side without
        one), one sample into the tangent pieces on either side so they meet, and none
        on stretches shorter than :data:`FILL_MIN` × ``width``. The fills come after the
        other panels (``meta["fill"] = "binormal"``, ``meta["span"]`` in arc length of
        the guiding curve, ``meta["guide_length"]``). They are not developable (K =
        −τ_g², as large as Φ's |K| along an asymptotic direction): §4 decides whether
        the material takes them. The fill also takes the tangent rulings that pass
        their seam curve farther off than :data:`MISS_RATIO` (2) × the binormal ruling
        of the same sample + :data:`MISS_FLOOR` (5 %) of the spacing, or miss it where
        that ruling meets it (long oblique rulings near the threshold, κ_n·v²/2 off Φ;
        ``meta["deleted_missed"]``), where the stretch is long enough for a fill
        (libigl's roof at 2.5 m through the CLI: seam gap / overlap 565 / 642 → 75 / 8
        mm). Under ``optimize="trim"`` the fills' trims are in step 4's joint problem
        with the tangent panels' (their rulings kept), so facing edges meet across
        every seam curve alike (igloo at 300 mm, seam weight 1: worst gap beside a
        fill 10.6 → 5.8 % of the width, tangent | tangent 6.0 %; at the default 3:
        2.8 % and 3.3 %). Needs ``width``. None (default): the
        stretches stay bare (a RuntimeWarning names them).

    Returns
    -------
    list of Strip
        One panel per even-indexed curve ``s_0, s_2, s_4, …`` (per geodesic piece of
        it with ``split_at_breakpoints``, per run of kept rulings with ``gaps="cut"``)
        in that order (ids ``S0, S1, …``;
        ``meta["curve_index"]`` is the curve's index ``i``, ``meta["piece"]`` the
        piece, ``meta["cut"]["index"]`` the run). Each panel
        covers the band between its odd neighbours, so the odd curves carry no panel:
        they are the seams where neighbouring panels meet. ``meta`` also holds
        ``gaussian``/``abs_gaussian_max`` (after step 4), ``developability`` (before /
        after), ``deleted_rulings``, ``trim`` per side, ``fit`` (``neighbour_distance_max``
        and ``deviation_max`` before and after step 4), ``deviation_max``/``deviation_mean``
        of the final panel and the optimiser's report (``optimization``).

    Raises
    ------
    InvalidInput
        ``width`` ≤ 0, ``threshold`` outside (0°, 90°), a curve with < 2 points, no
        curves, a single curve without ``width``, unknown ``conjugate``, ``gaps`` or weights.
    GeometryError
        Both neighbours of a curve lie on the same side of it and ``width`` is None
        (with a width the farther one is ignored, ``meta["neighbours"]["ignored"]``, and
        a RuntimeWarning says so); with ``gaps="cut"``, no curve has a run of kept
        rulings (no panel at all).
    """
    cs = _curves_of(curves)
    if not cs:
        raise InvalidInput("curves must hold at least one curve, got none")
    for j, c in enumerate(cs):
        _check_curve(c, f"curves[{j}]")
    thr = _check_threshold(threshold)
    w = None if width is None else _check_width(width, surface.units)
    if conjugate not in CONJUGATE:
        raise InvalidInput(f"conjugate must be one of {', '.join(CONJUGATE)}, got {conjugate!r}")
    wts = _check_weights(weights)
    auto = isinstance(spacing, str)
    if auto:
        if spacing != "auto":
            raise InvalidInput(f"spacing must be a length > 0, 'auto' or None, got {spacing!r}")
        spacing = 0.5 * float(surface.mean_edge_length)
    h = None if spacing is None else check_positive(spacing, "spacing", surface.units)
    if len(cs) == 1 and w is None:
        raise InvalidInput("width is needed for a single curve (it has no neighbours to trim "
                           "at); pass width=... in model units")
    nfev = int(max_nfev)
    if nfev < 1:
        raise InvalidInput(f"max_nfev must be >= 1, got {max_nfev!r}")
    mode = _check_optimize(optimize)
    if anchor is not None:
        anchor = check_positive(anchor, "anchor")
    if gaps not in GAPS:
        raise InvalidInput(f"gaps must be one of {', '.join(GAPS)}, got {gaps!r}")
    if placement not in PLACEMENTS:
        raise InvalidInput(f"placement must be one of {', '.join(PLACEMENTS)}, got "
                           f"{placement!r}")
    if fill not in FILLS:
        raise InvalidInput(f"fill must be None or 'binormal', got {fill!r}")
    if fill is not None and (gaps != "cut" or w is None):
        raise InvalidInput("fill='binormal' fills the stretches gaps='cut' leaves bare, at "
                           "the panel width: pass gaps='cut' and width=...")
    # |K| scale of the cut (UNRESOLVED_K): the surface's |K|max, for a (nearly)
    # developable Φ 1 % of its largest κ² (1/R² for a cylinder of radius R)
    cv = surface.curvature(estimator="jet")
    kap = np.nan_to_num(np.maximum(np.abs(np.asarray(cv.k1)), np.abs(np.asarray(cv.k2))))
    k_ref = max(float(np.nanmax(np.abs(np.asarray(cv.gaussian)))), 1e-2 * float(kap.max()) ** 2,
                1e-300)
    by_row = _check_rows(rows, len(cs))
    out: list[Strip] = []
    plans: list[TrimPlan] = []
    fills: list[tuple[Strip, TrimPlan]] = []
    for ri, i, cand in _panel_curves(by_row):
        nbrs = cand if rows is not None else None     # rows: the curves beside it
        pieces = _pieces(cs[i]) if split_at_breakpoints else [cs[i]]
        for j, piece in enumerate(pieces):
            hp = max(h, piece.length / MAX_AUTO_RULINGS) if (h is not None and auto) else h
            guide = resample_for_panels(surface, piece, hp) if hp is not None else piece
            got = _tangent_developable_one(surface, cs, i, guide, w, thr, conjugate, mode, wts,
                                           nfev, len(out), gaps, k_ref, anchor, nbrs, fill)
            for st, plan in got:
                st.meta["row"] = ri
                st.meta["piece"] = j
                out.append(st)
                plans.append(plan)
            if fill == "binormal" and w is not None:
                fills.extend(_binormal_fills(surface, cs, nbrs, guide, [st for st, _ in got],
                                             w, {"curve_index": i, "row": ri, "piece": j}))
    secant = placement in ("secant", "fit")
    if secant and fills:            # the fills cut Φ as the panels beside them do
        assert w is not None        # a fill needs the width (checked on entry)
        fills = [secant_fill(surface, st, pl, w, placement) for st, pl in fills]
    if not out and fills:           # every even curve bare: binormal panels only
        return [replace(st, id=f"S{q}") for q, (st, _) in enumerate(fills)]
    if not out:
        raise GeometryError(
            f"no tangent-developable panel: along all {sum(len(r) for r in by_row[::2])} "
            f"even curves the rulings "
            f"conjugate to the tangent lie within {math.degrees(thr):.3g}° of it (near-asymptotic "
            "directions) or fold; use method 'binormal', a smaller threshold, or gaps='fill'",
            kind="curves")
    if gaps == "cut" and fill is None:
        _warn_uncovered(cs, [i for r in by_row[::2] for i in r], out, thr, surface.units)
    if mode == "trim":
        offsets = [0.0] * len(out)
        if secant:                  # offset the rulings first: the joint trim trims those
            for j, (st, pl) in enumerate(zip(out, plans)):
                offsets[j] = secant_offset(surface, st, pl.normals)
                c = pl.center + offset_vectors(pl.center, pl.rulings, pl.normals, offsets[j])
                r = pl.rulings
                if not st.meta["free_step"]:   # developable as measured on the new centre
                    r = discrete_developable(c, r, pl.normals)[0]
                plans[j] = replace(pl, center=c, rulings=r)
        # the fills' trims in the same problem: their facing edges meet the tangent
        # panels' across the seam curves too
        trims, report = optimise_trims(plans + [pl for _, pl in fills], wts, nfev)
        if fills:
            assert w is not None       # a fill needs the width (checked on entry)
            fills = [(refill(surface, st, pl, v, w), pl)
                     for (st, pl), v in zip(fills, trims[len(out):])]
        out = [_retrimmed(surface, st, pl, v, report) for st, pl, v in zip(out, plans, trims)]
        for st, d in zip(out, offsets):
            st.meta["placement"] = {"kind": placement, "offset": d}
        if placement == "fit":
            out = _fitted(surface, out, cs, k_ref)
    else:
        out = [_offset(surface, st, placement) if secant else st for st in out]
        for st in out:
            st.meta.setdefault("placement", {"kind": placement, "offset": 0.0})
        if placement == "fit":
            out = _fitted(surface, out, cs, k_ref)
    for st in out:
        st.meta.pop("_has", None)
        st.meta.pop("_nb", None)
    return out + [replace(st, id=f"S{len(out) + q}") for q, (st, _) in enumerate(fills)]


def _fitted(surface: Surface, out: list[Strip], cs: list[Any], k_ref: float) -> list[Strip]:
    """The secant panels fitted to Φ together (:func:`fabkit.strips.fit.fit_panels`), with
    the fit's report in ``meta["placement"]["fit"]`` and ``developability`` / ``fit``
    after it."""
    fitted, report = fit_panels(surface, out, cs, k_ref)
    for st in fitted:
        meta = st.meta
        meta["placement"] = {**meta["placement"], "fit": report}
        if isinstance(meta.get("developability"), dict):
            meta["developability"] = {**meta["developability"], "after": _k_figures(st)}
        if isinstance(meta.get("fit"), dict) and isinstance(meta["fit"].get("after"), dict):
            meta["fit"] = {**meta["fit"], "after": {**meta["fit"]["after"],
                                                    "deviation_max": meta["deviation_max"]}}
    return fitted


def _offset(surface: Surface, st: Strip, kind: str) -> Strip:
    """The panel moved along its own normals by :func:`secant_offset` (re-measured;
    ``meta["placement"]`` of that ``kind``)."""
    d = secant_offset(surface, st, st.normals)
    c = st.center + offset_vectors(st.center, st.rulings, st.normals, d)
    vl, vr = _dot(st.left - st.center, st.rulings), _dot(st.right - st.center, st.rulings)
    r = st.rulings
    if not st.meta.get("free_step"):           # developable as measured on the new centre
        r = discrete_developable(c, r, st.normals)[0]
    meta = {**st.meta, "placement": {"kind": kind, "offset": d}}
    out = Strip(c, c + vl[:, None] * r, c + vr[:, None] * r, st.normals, id=st.id,
                method=st.method, surface=surface, curve=st.curve, meta=meta)
    _diagnose(out, surface)
    if "developability" in meta:
        meta["developability"] = {**meta["developability"], "after": _k_figures(out)}
    return out


def _k_figures(st: Strip) -> dict[str, float]:
    """``meta["developability"]``'s figures of a panel: its largest and mean |K| (the
    extreme on each ruling)."""
    Ka = np.abs(st.gaussian_extreme())
    return {"abs_gaussian_max": float(Ka.max()), "abs_gaussian_mean": float(Ka.mean())}


def _check_rows(rows: Any, n: int) -> list[list[int]]:
    """``rows`` as lists of curve indices (each of ``0..n-1`` once); one per curve if None."""
    if rows is None:
        return [[i] for i in range(n)]
    try:
        out = [[int(i) for i in r] for r in rows]
    except (TypeError, ValueError):
        raise InvalidInput("rows must be a sequence of sequences of curve indices, got "
                           f"{rows!r:.80}") from None
    flat = sorted(i for r in out for i in r)
    if flat != list(range(n)):
        raise InvalidInput(f"rows must hold every curve index 0..{n - 1} once, got "
                           f"{len(flat)} indices ({sorted(set(flat) ^ set(range(n)))[:5]} "
                           "missing or extra)")
    return out


def _panel_curves(rows: list[list[int]]) -> list[tuple[int, int, list[int]]]:
    """(row, curve, neighbour candidates) of every curve in an even row."""
    return [(ri, i, [j for rr in (ri - 1, ri + 1) if 0 <= rr < len(rows) for j in rows[rr]])
            for ri in range(0, len(rows), 2) for i in rows[ri]]


def _warn_uncovered(cs: list[Any], even: list[int], out: list[Strip], thr: float,
                    units: str) -> None:
    """A RuntimeWarning when the cut holes leave more than :data:`UNCOVERED_WARN` of the
    even curves' length without panel (the band around them is bare)."""
    lengths = {i: float(cs[i].length) for i in even}
    covered = dict.fromkeys(lengths, 0.0)
    for st in out:
        cut = st.meta["cut"]
        a, b = cut["spans"][cut["index"]]
        covered[st.meta["curve_index"]] += b - a
    bare = {i: max(lengths[i] - covered[i], 0.0) for i in lengths}
    total = sum(lengths.values())
    miss = sum(bare.values())
    if total <= 0 or miss <= UNCOVERED_WARN * total:
        return
    worst = sorted((i for i in bare if bare[i] > UNCOVERED_WARN * lengths[i]),
                   key=lambda i: -bare[i])
    names = ", ".join(f"{i} ({bare[i]:.3g} of {lengths[i]:.3g})" for i in worst[:6])
    more = f" and {len(worst) - 6} more" if len(worst) > 6 else ""
    warnings.warn(
        f"tangent developable: {miss:.3g} {units} ({100 * miss / total:.1f} %) of the even "
        f"curves' length has no panel, so the band around it is bare: along curves {names}"
        f"{more} the conjugate rulings lie within {math.degrees(thr):.3g}° of the tangent "
        "(near-asymptotic) or fold (meta['cut']); neither narrower panels nor a smaller "
        "threshold close such stretches; fill='binormal' (CLI --fill binormal) gives them "
        "binormal panels; or use method 'binormal', a pattern running in another direction "
        "there, or gaps='fill' (not developable there)", RuntimeWarning,
        stacklevel=3)


def _check_optimize(optimize: Any) -> str | None:
    if optimize is True:
        return "trim"
    if optimize is False or optimize is None:
        return None
    if optimize in OPTIMIZE:
        return str(optimize)
    raise InvalidInput(f"optimize must be True, False or one of {', '.join(OPTIMIZE)}, got "
                       f"{optimize!r}")


def _tangent_developable_one(surface: Surface, cs: list[Any], i: int, curve: SurfaceCurve,
                             width: float | None, thr: float, conjugate: str,
                             optimize: str | None, weights: dict[str, float], max_nfev: int,
                             first_id: int, gaps: str, k_ref: float,
                             anchor: float | None = None, candidates: list[int] | None = None,
                             fill: str | None = None) -> list[tuple[Strip, TrimPlan]]:
    sid = f"S{first_id}"
    T, N, B = _frame(curve)
    p = np.asarray(curve.points, dtype=np.float64)
    k = len(p)
    s = _param(curve)
    # step 1: conjugate rulings
    if conjugate == "smooth" and k >= 3:
        # the panel is tangent to the smoothed planes along the smoothed curve, which
        # lies on each ruling: developable by construction (see smooth_conjugate)
        p, T, N, r, defined = smooth_conjugate(surface, curve, anchor=anchor)
        B = np.cross(T, N)
    else:
        r, defined = conjugate_rulings(surface, curve, conjugate)
    # step 2: delete near-tangent rulings, interpolate the angle in the (T, B) plane
    theta = np.arctan2(_dot(r, B), _dot(r, T))  # in [0, π] since r·B ≥ 0
    enclosed = np.minimum(theta, np.pi - theta)
    keep = defined & (enclosed >= thr)
    n_threshold = int((~keep).sum())
    # step 3: trim at the neighbours
    sides, spacing, dropped = _seam_curves(cs, i, p, B, candidates)
    if len(sides) == 1 and width is None and dropped is not None:
        raise GeometryError(
            f"curve {i}: both neighbours lie on the same side of it and no width was given "
            "for the other side; give the curves in order across the pattern, or width=...",
            ids=[i, dropped], kind="curves")
    nb = (np.asarray(cs[sides[1.0]].points) if 1.0 in sides else None,
          np.asarray(cs[sides[-1.0]].points) if -1.0 in sides else None)
    # Rulings that still cross their neighbours inside the trimmed panel (an edge of
    # regression through it, the "weird" rulings of §3.1) are deleted too: filled
    # (gaps="fill") or cut out (gaps="cut", each run of kept rulings its own panel).
    n_singular = 0
    n_missed = 0
    # With binormal fills: how far the binormal ruling of each sample passes from the
    # seam curves (step 3's measure); a tangent ruling that misses them by far more is
    # left to the fill (below)
    mb: dict[float, NDArray[np.float64]] | None = None
    if fill == "binormal":           # (checked: with gaps="cut" and a width)
        mb = {}
        _trim(p, B, s, cs, sides, spacing, width, math.pi / 2, i, True, miss=mb)
    runs = [(0, k)]
    turned = 0.0  # largest turn of a ruling by discrete_developable (radians)
    n_unresolved = 0
    for _ in range(6):
        theta_f = _fill(s, theta, keep) if keep.any() else np.full(k, np.pi / 2)
        r = np.cos(theta_f)[:, None] * T + np.sin(theta_f)[:, None] * B
        if gaps == "cut":
            runs = _runs(keep, MIN_PIECE_RULINGS)
            turned = 0.0
            unresolved = np.zeros(k, bool)
            for a, b in runs:
                r[a:b], t_ab = discrete_developable(p[a:b], r[a:b], N[a:b])
                turned = max(turned, t_ab)
                # where the turn could not make it developable (kept rulings close to
                # asymptotic: the condition is ill-posed there) the panel is cut too
                kc = Strip(p[a:b], p[a:b] - r[a:b], p[a:b] + r[a:b],
                           N[a:b]).gaussian_curvature()
                if conjugate == "smooth":  # (the others are noise-limited: cut all)
                    unresolved[a:b] = np.abs(kc) > UNRESOLVED_K * k_ref
        mr: dict[float, NDArray[np.float64]] = {}
        v, has, trim = _trim(p, r, s, cs, sides, spacing, width, thr, i, gaps == "cut", mr)
        sing = np.zeros(k, bool)
        for a, b in runs:
            sing[a:b] = Strip(p[a:b], p[a:b] + v[1.0][a:b, None] * r[a:b],
                              p[a:b] + v[-1.0][a:b, None] * r[a:b], N[a:b],
                              id=sid).singular_rulings()
        sing &= keep
        if gaps == "cut":
            n_unresolved += int((unresolved & keep & ~sing).sum())
            sing |= unresolved & keep
        if mb is not None:
            # A straight ruling leaves Φ by κ_n·v²/2: an oblique one (near the threshold,
            # long) passes its seam curve far off Φ where the binormal ruling of the same
            # sample meets it (libigl's roof at 2.5 m: 580 mm off, 642 mm overlap with the
            # fill beside it); such rulings go to the fill
            missed = np.zeros(k, bool)
            for sg, m in mb.items():
                if sg in mr:
                    missed |= np.isfinite(m) & (mr[sg] > MISS_RATIO * m
                                                + MISS_FLOOR * spacing[sg])
            missed &= keep & ~sing
            # only where the fill will stand: a hole it would be too short for
            # (FILL_MIN) stays tangent (bare, it lost 1-3 % of the coverage on the hypar
            # and the minimal surface)
            gone = ~keep | sing | missed
            for a, b in _runs(gone, 1):
                a0, b0 = max(a - 1, 0), min(b + 1, k)
                if missed[a:b].any() and s[b0 - 1] - s[a0] < FILL_MIN * (width or 0.0):
                    missed[a:b] = False
            n_missed += int(missed.sum())
            sing |= missed
        if not sing.any() or (gaps == "fill" and int((keep & ~sing).sum()) < 2):
            break
        keep &= ~sing
        n_singular += int(sing.sum())
    if gaps == "cut" and _runs(keep, MIN_PIECE_RULINGS) != runs:
        runs = []  # the sixth round still found folding rulings: no trusted piece left
    n_limited = 0
    if gaps == "fill":
        # Still folding (a fan of filled rulings turning too fast): limit the turning
        # rate so that the edge of regression stays outside the trimmed panel.
        for alpha in (0.9, 0.7, 0.5):
            sing = Strip(p, p + v[1.0][:, None] * r, p + v[-1.0][:, None] * r, N,
                         id=sid).singular_rulings()
            if not sing.any():
                break
            limited = _limit_turning(s, theta_f, v[1.0], v[-1.0], alpha)
            n_limited = int(np.sum(np.abs(limited - theta_f) > 1e-12))
            theta_f = limited
            r = np.cos(theta_f)[:, None] * T + np.sin(theta_f)[:, None] * B
            v, has, trim = _trim(p, r, s, cs, sides, spacing, width, thr, i, gaps == "cut")
    covered = sum(float(s[b - 1] - s[a]) for a, b in runs)
    base: dict[str, Any] = {
        "curve_index": i, "width": width, "threshold": thr, "conjugate": conjugate,
        "gaps": gaps, "neighbours": {"left": sides.get(1.0), "right": sides.get(-1.0),
                                     "ignored": dropped},
        "trim": {"left": trim[1.0], "right": trim[-1.0]},
        "deleted_rulings": int((~keep).sum()), "deleted_mask": ~keep,
        "deleted_by_threshold": n_threshold, "deleted_singular": n_singular,
        "rate_limited_rulings": n_limited, "discrete_turn_max": turned,
        "deleted_unresolved": n_unresolved, "deleted_missed": n_missed,
        "cut": {"pieces": len(runs), "rulings": [(int(a), int(b)) for a, b in runs],
                "spans": [(float(s[a]), float(s[b - 1])) for a, b in runs],
                "uncovered_length": float(s[-1] - s[0]) - covered,
                "curve_length": float(s[-1] - s[0])},
    }
    out = []
    for q, (a, b) in enumerate(runs):
        sl = slice(a, b)
        meta = dict(base)
        meta["cut"] = {**base["cut"], "index": q}
        if gaps == "cut":
            meta["deleted_mask"] = np.zeros(b - a, bool)
        sub = curve if (a, b) == (0, k) else _sub_curve(curve, a, b)
        out.append(_panel(surface, f"S{first_id + q}", sub,
                          p[sl], r[sl], N[sl], {1.0: v[1.0][sl], -1.0: v[-1.0][sl]},
                          {1.0: has[1.0][sl], -1.0: has[-1.0][sl]}, sides, nb, meta,
                          optimize, weights, max_nfev,
                          bool((~keep[sl]).any() or n_limited > 0)))
    return out


def _runs(keep: NDArray[np.bool_], shortest: int) -> list[tuple[int, int]]:
    """Index ranges ``[a, b)`` of the runs of True in ``keep`` with ≥ ``shortest`` samples
    (all of it when all is kept)."""
    if keep.all() and len(keep) >= 2:  # nothing cut: the whole curve, however short
        return [(0, len(keep))]
    d = np.diff(np.concatenate([[0], keep.astype(np.int8), [0]]))
    starts, stops = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]
    return [(int(a), int(b)) for a, b in zip(starts, stops) if b - a >= shortest]


def _panel(surface: Surface, sid: str, curve: SurfaceCurve, p: NDArray[np.float64],
           r: NDArray[np.float64], N: NDArray[np.float64], v: dict[float, NDArray[np.float64]],
           has: dict[float, NDArray[np.bool_]], sides: dict[float, int],
           nb: tuple[NDArray[np.float64] | None, NDArray[np.float64] | None],
           meta: dict[str, Any], optimize: str | None, weights: dict[str, float],
           max_nfev: int, filled: bool) -> tuple[Strip, TrimPlan]:
    """One panel from its rulings ``p + v·r`` (steps 3 and the per-panel step 4)."""
    k = len(p)
    A0 = p + v[1.0][:, None] * r
    B0 = p + v[-1.0][:, None] * r
    lam = v[1.0] / (v[1.0] - v[-1.0])
    before = Strip(p, A0, B0, N, id=sid)
    Kb = np.abs(before.gaussian_extreme())
    fit_before = {"neighbour_distance_max": _nbr_dist(A0, B0, nb, has),
                  "deviation_max": _deviation(surface, before)[0]}
    A, Bt = A0, B0
    # Where rulings were filled (near-tangent, undefined or folding) or rate-limited,
    # the filled fan is no longer developable: that panel gets the paper's free step 4
    # (its quads made planar) before the joint trim, which then keeps its new rulings.
    meta["free_step"] = optimize == "free" or (optimize == "trim" and filled)
    if meta["free_step"]:
        # If the optimum folds rulings over each other where the start did not, retry
        # with a stronger pull to the start; keep the start if that does not help.
        n0 = int(before.singular_rulings().sum())
        wts = dict(weights)
        for attempt in range(3):
            prob = _TrimProblem(surface, p, lam, nb, (has[1.0], has[-1.0]), A0, B0, wts)
            sol = least_squares(prob.fun, prob.x0, jac=prob.jac, method="trf",
                                tr_solver="lsmr", x_scale=1.0, max_nfev=max_nfev, ftol=1e-6,
                                xtol=1e-8, gtol=1e-8)
            A = sol.x[:3 * k].reshape(k, 3)
            Bt = sol.x[3 * k:].reshape(k, 3)
            r0 = prob.fun(prob.x0)
            meta["optimization"] = {
                "success": bool(sol.success), "status": int(sol.status),
                "nfev": int(sol.nfev), "cost_initial": float(0.5 * r0 @ r0),
                "cost_final": float(sol.cost), "message": str(sol.message), "weights": wts,
                "attempts": attempt + 1, "kept_start": False}
            if int(Strip(p, A, Bt, N).singular_rulings().sum()) <= n0:
                break
            wts = {**wts, "regularise": max(10 * wts["regularise"], 0.1)}
        else:
            A, Bt = A0, B0
            meta["optimization"]["kept_start"] = True
    if optimize == "trim" and meta["free_step"]:
        meta["optimization_free"] = meta.pop("optimization")
        rr = _unit(A - Bt)
        q = Bt + _dot(p - Bt, rr)[:, None] * rr       # the curve point on each new ruling
        plan = TrimPlan(q, rr, N, {1.0: _dot(A - q, rr), -1.0: _dot(Bt - q, rr)}, has,
                        {1.0: sides.get(1.0), -1.0: sides.get(-1.0)}, {1.0: nb[0], -1.0: nb[1]})
    else:
        plan = TrimPlan(p, r, N, v, has, {1.0: sides.get(1.0), -1.0: sides.get(-1.0)},
                        {1.0: nb[0], -1.0: nb[1]})
    strip = Strip(p, A, Bt, N, id=sid, method="tangent-developable", surface=surface,
                  curve=curve, meta=meta)
    # the joint step 4 measures the deviation of the final panel (_retrimmed)
    _diagnose(strip, None if (optimize == "trim" and not meta["free_step"]) else surface)
    meta["developability"] = {
        "before": {"abs_gaussian_max": float(Kb.max()), "abs_gaussian_mean": float(Kb.mean())},
        "after": _k_figures(strip)}
    meta["fit"] = {"before": fit_before,
                   "after": {"neighbour_distance_max": _nbr_dist(A, Bt, nb, has),
                             "deviation_max": strip.meta.get("deviation_max", math.nan)}}
    meta["_has"], meta["_nb"] = has, nb
    return strip, plan


def _retrimmed(surface: Surface, st: Strip, plan: TrimPlan, v: dict[float, Any],
               report: dict[str, Any]) -> Strip:
    """The panel with the trims of the joint step 4 (same rulings)."""
    meta = {key: val for key, val in st.meta.items() if not key.startswith("_")}
    has, nb = st.meta["_has"], st.meta["_nb"]
    p, r = plan.center, plan.rulings
    A, Bt = p + v[1.0][:, None] * r, p + v[-1.0][:, None] * r
    out = Strip(p, A, Bt, plan.normals, id=st.id, method=st.method, surface=surface,
                curve=st.curve, meta=meta)
    out = trim_at_regression(out)        # joint trims reaching past the edge of regression
    meta = out.meta
    _diagnose(out, surface)
    meta["developability"]["after"] = _k_figures(out)
    ends = (np.asarray(out.left), np.asarray(out.right))   # as trimmed at the fold
    meta["fit"]["after"] = {"neighbour_distance_max": _nbr_dist(*ends, nb, has),
                            "deviation_max": out.meta["deviation_max"]}
    meta["optimization"] = report
    return out


def _limit_turning(s: NDArray[np.float64], theta: NDArray[np.float64],
                   v_left: NDArray[np.float64], v_right: NDArray[np.float64],
                   alpha: float) -> NDArray[np.float64]:
    """Rate-limit the ruling angle θ(s) in the (T, B) frame so rulings do not cross.

    For rulings ``r = cos θ T + sin θ B`` along a geodesic, the normal component of
    ``x_s × x_v`` is ``v θ′ − sin θ``: the panel is regular over ``v ∈ [v_right,
    v_left]`` while ``−sin θ / |v_right| < θ′ < sin θ / v_left``. A forward and a
    backward pass clamp each step to ``alpha`` times those bounds.
    """
    th = np.array(theta, dtype=np.float64)
    ds = np.diff(s)
    up = alpha / np.maximum(np.abs(v_left), 1e-300)
    dn = alpha / np.maximum(np.abs(v_right), 1e-300)
    for i in range(len(th) - 1):  # forward: θ_{i+1} − θ_i within the bounds at i
        sn = max(math.sin(th[i]), 1e-6) * ds[i]
        th[i + 1] = min(max(th[i + 1], th[i] - dn[i] * sn), th[i] + up[i] * sn)
    for i in range(len(th) - 2, -1, -1):  # backward: the same bounds at i + 1
        sn = max(math.sin(th[i + 1]), 1e-6) * ds[i]
        th[i] = min(max(th[i], th[i + 1] - up[i + 1] * sn), th[i + 1] + dn[i + 1] * sn)
    return np.clip(th, 1e-3, np.pi - 1e-3)


def _nbr_dist(A: NDArray[np.float64], B: NDArray[np.float64],
              nb: tuple[NDArray[np.float64] | None, NDArray[np.float64] | None],
              has: dict[float, NDArray[np.bool_]]) -> float:
    out = 0.0
    for X, P, m in ((A, nb[0], has[1.0]), (B, nb[1], has[-1.0])):
        if P is not None and m.any():
            q, _, _ = _point_polyline(X[m], P)
            out = max(out, float(np.linalg.norm(X[m] - q, axis=1).max()))
    return out
