"""Fitting piecewise geodesics to a level set of a signed distance field (paper 1, §2.2):
a geodesic's start point and launch angle are optimised (``scipy.optimize``) so that
|d − c| stays within the tolerance band; where it leaves the band the curve gets a
breakpoint and continues as a new geodesic piece started tangent to the level set.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import optimize
from scipy.spatial import cKDTree

from fabkit._util.arrays import unit as _unit
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.distance import DistanceField
from fabkit.geometry.surface import Surface
from fabkit.patterns.curves import _concat, _trace_both, reverse_curve

__all__ = []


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


def _out_of_band_length(surface: Surface, fitter: _Fitter, cand: dict[str, Any]) -> float:
    """Length of a candidate outside the band |d − c| ≤ τ·w (each segment counted by
    the share of its two ends outside), over the pieces the curve keeps: a ray of
    (almost) no length at an end anchor's outer side is dropped from the curve, so
    it is left out here too."""
    tiny = 0.05 * surface.mean_edge_length
    out = 0.0
    for ch in cand["chains"]:
        for c in ch:
            if c.length < tiny:
                continue
            r = (fitter.f.at_curve(c) - fitter.c) / fitter.w
            o = (np.abs(r) > fitter.tau * (1.0 + 1e-9)).astype(np.float64)
            seg = np.diff(c.arc_length)
            out += float(seg @ (0.5 * (o[:-1] + o[1:])))
    return out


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
            # the candidate must follow the same level set: as long within the band,
            # up to one mean edge (the start sample at the level set's end sits where
            # the distance field is known to about the mesh's resolution)
            if key(cand) < key(best) and _out_of_band_length(surface, fitter, cand) <= \
                    _out_of_band_length(surface, fitter, best) + surface.mean_edge_length and \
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
