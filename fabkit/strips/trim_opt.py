"""Step 4 of the tangent developables, for all panels together, keeping them developable.

Paper 1 (§3.1) optimises the trim points ``A_i``, ``B_i`` of each panel freely and
"hopes not to lose too much developability"; on irregular meshes that free optimum
put |K| back up by 30-70× over the trimmed tangent developables (jittered cylinder
and paraboloid). Here the rulings of every panel stay the characteristic lines of
its tangent planes (:func:`fabkit.strips.conjugate.smooth_conjugate`), so a panel
``c(s) + v·r(s)`` stays developable whatever its trim ``v(s)``; what is optimised is
where each ruling ends: ``v_left``, ``v_right`` per ruling of every panel, in one
sparse least-squares problem (:func:`scipy.optimize.least_squares`, ``trf`` with
``lsmr``) with the residual blocks

* ``neighbour`` — each trim point on its neighbour geodesic (the odd curve the two
  panels share): ``(I − t tᵀ)(X − q)``, q the closest point of the polyline, t its
  direction (``X − X⁰`` on a side without neighbour: the width trim);
* ``seam`` — the facing edges of two panels on the same odd curve meet: the offset
  across the seam (in the tangent plane, normal to the edge) from each point of one
  edge to the other edge (correspondences fixed at the start);
* ``smooth`` — second differences of the trim curves;
* ``regularise`` — a small pull to the start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import least_squares

from fabkit._util.arrays import dot as _dot
from fabkit._util.arrays import unit as _unit
from fabkit.strips.evaluation import _closest_crossings_many
from fabkit.strips.polyline import PolylineIndex, PolylineSet, _point_polyline
from fabkit.strips.strip import ACROSS

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.surface import Surface

__all__ = ["TrimPlan", "optimise_trims"]


@dataclass
class TrimPlan:
    """One panel before step 4: rulings ``center + v·rulings`` and their start trims.

    Attributes
    ----------
    center, rulings, normals : (k, 3) float64
        Ruling points (on the smoothed guide curve), unit directions (+B side is
        ``v > 0``), surface normals.
    v : dict {1.0: (k,), -1.0: (k,)} float64
        Start trim parameters on the left (+1) and right (−1).
    has : dict {1.0: (k,) bool, -1.0: (k,) bool}
        Where the ruling reaches the neighbour geodesic on that side.
    neighbours : dict {1.0: int or None, -1.0: int or None}
        Index of the neighbour curve on each side.
    polylines : dict {1.0: (m, 3) or None, -1.0: (m, 3) or None}
        Its points.
    """

    center: NDArray[np.float64]
    rulings: NDArray[np.float64]
    normals: NDArray[np.float64]
    v: dict[float, NDArray[np.float64]]
    has: dict[float, NDArray[np.bool_]]
    neighbours: dict[float, int | None]
    polylines: dict[float, NDArray[np.float64] | None]


class SparseResiduals:
    """A least-squares problem whose residuals and sparse Jacobian are assembled together
    from COO blocks and kept for the last ``x``, so scipy's ``least_squares`` gets
    ``fun`` and ``jac`` from one evaluation (subclasses define ``evaluate`` and ``nvar``)."""

    nvar: int
    _key: bytes | None
    _val: tuple[NDArray[np.float64], sp.csr_matrix] | None

    def evaluate(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], sp.csr_matrix]:
        raise NotImplementedError

    def _store(self, key: bytes, res: list[NDArray[np.float64]], rows: list[NDArray[np.int64]],
               cols: list[NDArray[np.int64]], vals: list[NDArray[np.float64]], nrow: int
               ) -> tuple[NDArray[np.float64], sp.csr_matrix]:
        J = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(nrow, self.nvar))
        self._key, self._val = key, (np.concatenate(res), J)
        return self._val

    def fun(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.evaluate(x)[0]

    def jac(self, x: NDArray[np.float64]) -> sp.csr_matrix:
        return self.evaluate(x)[1]


def _index_of(P: NDArray[np.float64] | None) -> PolylineIndex | None:
    return None if P is None else PolylineIndex(P)


class _Joint(SparseResiduals):
    """The joint least-squares problem over the trims of all panels."""

    def __init__(self, plans: list[TrimPlan], weights: dict[str, float]) -> None:
        self.plans = plans
        self.w = weights
        self.off: list[dict[float, int]] = []
        n = 0
        for pl in plans:
            k = len(pl.center)
            self.off.append({1.0: n, -1.0: n + k})
            n += 2 * k
        self.nvar = n
        self.x0 = np.concatenate([np.concatenate([pl.v[1.0], pl.v[-1.0]]) for pl in plans])
        self.pairs = self._seam_pairs()
        self._layout()
        self._key: bytes | None = None
        self._val: tuple[NDArray[np.float64], sp.csr_matrix] | None = None

    def _layout(self) -> None:
        """The residual blocks as index arrays over all panels, for one vectorised
        evaluation (a Python loop over the panel sides, each with its own closest-point
        query, was most of the joint trim on a pattern of hundreds of panels).

        Unknown ``g`` is the trim of one ruling on one side; its edge point is
        ``C[g] + x[g]·R[g]``."""
        C: list[NDArray[np.float64]] = []
        R: list[NDArray[np.float64]] = []
        gn: list[NDArray[np.int64]] = []
        which: list[NDArray[np.int64]] = []
        gf: list[NDArray[np.int64]] = []
        gm: list[NDArray[np.int64]] = []
        polys: list[NDArray[np.float64]] = []
        seen: dict[int, int] = {}
        for j, pl in enumerate(self.plans):
            k = len(pl.center)
            idx = np.arange(k)
            for side in (1.0, -1.0):
                o = self.off[j][side]
                C.append(pl.center)
                R.append(pl.rulings)
                P = pl.polylines.get(side)
                has = pl.has[side]
                if has.any() and P is not None:
                    gn.append(o + idx[has])
                    # one copy of each seam curve (the panels on either side share it)
                    m = pl.neighbours.get(side)
                    at = seen.get(m, -1) if m is not None else -1
                    if at < 0 or not (polys[at] is P or np.array_equal(polys[at], P)):
                        at = len(polys)
                        polys.append(P)
                        if m is not None:
                            seen[m] = at
                    which.append(np.full(int(has.sum()), at, np.int64))
                gf.append(o + idx[~has if P is not None else np.ones(k, bool)])
                if k >= 3:
                    gm.append(o + np.arange(1, k - 1))
        empty = np.zeros(0, np.int64)
        self.C, self.R = np.concatenate(C), np.concatenate(R)
        self.g_nb = np.concatenate(gn) if gn else empty
        self.which = np.concatenate(which) if which else empty
        self.g_free = np.concatenate(gf) if gf else empty
        self.g_mid = np.concatenate(gm) if gm else empty
        self.curves = PolylineSet(polys) if polys else None
        if self.pairs:
            ja, sa, jb, sb, ii, jj, sg, u = zip(*self.pairs)
            self.s_a = np.concatenate([self.off[a][s] + i for a, s, i in zip(ja, sa, ii)])
            self.s_b = np.concatenate([self.off[b][s] + i for b, s, i in zip(jb, sb, jj)])
            self.s_sg, self.s_u = np.concatenate(sg), np.concatenate(u)
        else:
            self.s_a = self.s_b = empty
            self.s_sg, self.s_u = np.zeros(0), np.zeros((0, 3))

    def edge(self, x: NDArray[np.float64], j: int, side: float) -> NDArray[np.float64]:
        pl = self.plans[j]
        k = len(pl.center)
        o = self.off[j][side]
        return pl.center + x[o:o + k, None] * pl.rulings

    def _seam_pairs(self) -> list[tuple[Any, ...]]:
        """Fixed correspondences between facing edges on a shared neighbour curve.

        For each ordered pair of panels (a, b) with a side on the same curve, every
        point of a's edge that b's edge faces (it crosses the plane through the point
        normal to a's edge, within a quarter of the panel width) is tied to that
        crossing ``(1 − σ) Y_j + σ Y_{j+1}``, measured along the across direction u.
        """
        out: list[tuple[Any, ...]] = []
        x = self.x0
        # the panel width of reference (once: a median over every trim of the problem
        # per pair of panels was most of the setup on a pattern of many panels)
        wref = float(np.median(np.abs(self.x0)) * 2) + 1e-300
        by_curve: dict[int, list[tuple[int, float]]] = {}
        for j, pl in enumerate(self.plans):
            for side in (1.0, -1.0):
                m = pl.neighbours.get(side)
                if m is not None and pl.has[side].any():
                    by_curve.setdefault(m, []).append((j, side))
        # each edge, its direction and its across direction once per panel side (not
        # once per pair: a curve with many pieces on either side has many pairs)
        sides: dict[tuple[int, float], tuple[NDArray[np.float64], ...]] = {}
        for ends in by_curve.values():
            for j, side in ends:
                E = self.edge(x, j, side)
                t = _unit(np.gradient(E, axis=0)) if len(E) >= 2 else np.zeros_like(E)
                u = _unit(np.cross(self.plans[j].normals, t))
                u = np.where((_dot(u, E - self.plans[j].center) < 0)[:, None], -u, u)
                sides[j, side] = (E, t, u, E.min(axis=0), E.max(axis=0))
        # every ordered pair of panels facing each other across a shared curve whose
        # edges come within the reach (a point ties to a crossing on b's edge within
        # 0.25·wref of it, so a's box grown by that meets b's box: the other pairs tie
        # nothing — half the tunnel's curves at 500 mm carry 20-odd pieces a side, a
        # thousand pairs a curve, almost all far apart); the crossings of all of them
        # in one k-d tree search (as the evaluation measures its seams:
        # strips.evaluation._closest_crossings_many), not a dense matrix of every point
        # of a's edge against every segment of b's
        reach = 0.25 * wref

        def near(a: tuple[int, float], b: tuple[int, float]) -> bool:
            lo_a, hi_a, lo_b, hi_b = sides[a][3], sides[a][4], sides[b][3], sides[b][4]
            return bool(np.all(lo_a - reach <= hi_b) and np.all(lo_b <= hi_a + reach))

        pairs = [(ja, sa, jb, sb) for ends in by_curve.values()
                 for ja, sa in ends for jb, sb in ends
                 if ja < jb and near((ja, sa), (jb, sb))]
        EA, TA, UA, EB = [], [], [], []
        for ja, sa, jb, sb in pairs:
            Ea, t, u = sides[ja, sa][:3]
            Eb = sides[jb, sb][0]
            ok_len = len(Ea) >= 2 and len(Eb) >= 2
            EA.append(Ea if ok_len else Ea[:0])
            TA.append(t if ok_len else t[:0])
            UA.append(u)
            EB.append(Eb if ok_len else Eb[:0])
        if not pairs:
            return out
        na = np.array([len(e) for e in EA], np.int64)
        starts_b = np.concatenate([[0], np.cumsum([len(e) for e in EB])]).astype(np.int64)
        Eb_all = np.concatenate(EB)
        jbest, dist, _ = _closest_crossings_many(
            np.concatenate(EA), np.concatenate(TA), Eb_all,
            np.repeat(np.arange(len(pairs)), na), starts_b,
            np.full(len(pairs), reach))
        at = np.concatenate([[0], np.cumsum(na)])
        for q, (ja, sa, jb, sb) in enumerate(pairs):
            a0, a1 = int(at[q]), int(at[q + 1])
            ok = dist[a0:a1] < reach
            if not ok.any():
                continue
            ii = np.flatnonzero(ok)
            jj = jbest[a0:a1][ok]
            Ea, Eb, t = EA[q], EB[q], TA[q]
            d0 = _dot(Eb[jj] - Ea[ii], t[ii])
            d1 = _dot(Eb[jj + 1] - Ea[ii], t[ii])
            sg = d0 / (d0 - d1)
            out.append((ja, sa, jb, sb, ii, jj, sg, UA[q][ok]))
        return out

    def evaluate(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], sp.csr_matrix]:
        key = x.tobytes()
        if key == self._key and self._val is not None:
            return self._val
        w = self.w
        res: list[NDArray[np.float64]] = []
        rows: list[NDArray[np.int64]] = []
        cols: list[NDArray[np.int64]] = []
        vals: list[NDArray[np.float64]] = []
        nrow = 0

        def add(r: NDArray[np.float64], rr: NDArray[np.int64], cc: NDArray[np.int64],
                vv: NDArray[np.float64], n: int) -> None:
            nonlocal nrow
            res.append(r)
            rows.append(nrow + rr)
            cols.append(cc)
            vals.append(vv)
            nrow += n

        C, R = self.C, self.R
        E = C + x[:, None] * R                  # every trim point
        if w["neighbour"] > 0:
            wn = w["neighbour"]
            g = self.g_nb
            if g.size and self.curves is not None:
                q, t, inside = self.curves.closest(E[g], self.which)
                t = t * inside[:, None]         # (I − t tᵀ) inside a segment, I at a vertex
                d = E[g] - q
                r3 = d - t * _dot(t, d)[:, None]
                dr = R[g] - t * _dot(t, R[g])[:, None]
                add(wn * r3.ravel(), np.arange(3 * len(g)), np.repeat(g, 3), wn * dr.ravel(),
                    3 * len(g))
            g = self.g_free
            if g.size:
                add(wn * (x[g] - self.x0[g]), np.arange(len(g)), g, np.full(len(g), wn),
                    len(g))
        if w["smooth"] > 0 and self.g_mid.size:
            ws = w["smooth"]
            g = self.g_mid
            r3 = ws * (E[g - 1] - 2 * E[g] + E[g + 1])
            rr = np.arange(3 * len(g))
            add(r3.ravel(), np.concatenate([rr, rr, rr]),
                np.concatenate([np.repeat(g - 1, 3), np.repeat(g, 3), np.repeat(g + 1, 3)]),
                ws * np.concatenate([R[g - 1].ravel(), -2 * R[g].ravel(), R[g + 1].ravel()]),
                3 * len(g))
        if w["seam"] > 0 and self.s_a.size:
            wm = w["seam"]
            ia, ib, sg, u = self.s_a, self.s_b, self.s_sg, self.s_u
            Y = (1 - sg)[:, None] * E[ib] + sg[:, None] * E[ib + 1]
            rr = np.arange(len(ia))
            add(wm * _dot(E[ia] - Y, u), np.concatenate([rr, rr, rr]),
                np.concatenate([ia, ib, ib + 1]),
                wm * np.concatenate([_dot(R[ia], u), -(1 - sg) * _dot(R[ib], u),
                                     -sg * _dot(R[ib + 1], u)]), len(ia))
        if w["regularise"] > 0:
            wr = w["regularise"]
            add(wr * (x - self.x0), np.arange(self.nvar), np.arange(self.nvar),
                np.full(self.nvar, wr), self.nvar)
        return self._store(key, res, rows, cols, vals, nrow)


def optimise_trims(plans: list[TrimPlan], weights: dict[str, float], max_nfev: int = 50,
                   ) -> tuple[list[dict[float, NDArray[np.float64]]], dict[str, Any]]:
    """Step 4 for all panels together: the trims ``v`` that solve :class:`_Joint`.

    Parameters
    ----------
    plans : list of TrimPlan
        The panels after steps 1-3, in order.
    weights : dict
        ``neighbour``, ``seam``, ``smooth``, ``regularise`` (others are ignored).
    max_nfev : int
        Evaluation budget of the optimiser.

    Returns
    -------
    trims : list of dict {1.0: (k,), -1.0: (k,)}
        Optimised trim parameters per panel (a trim that would flip to the other side
        of the centre keeps its start value).
    report : dict
        ``success``, ``nfev``, ``cost_initial``, ``cost_final``, ``unknowns``, ``seams``
        (pairs of facing edges tied together).
    """
    prob = _Joint(plans, weights)
    r0 = prob.fun(prob.x0)
    sol = least_squares(prob.fun, prob.x0, jac=prob.jac, method="trf", tr_solver="lsmr",
                        x_scale=1.0, max_nfev=max_nfev, ftol=1e-8, xtol=1e-10, gtol=1e-10)
    out = []
    for j, pl in enumerate(plans):
        k = len(pl.center)
        d = {}
        for side in (1.0, -1.0):
            o = prob.off[j][side]
            v = sol.x[o:o + k].copy()
            bad = np.sign(v) != side
            v[bad] = pl.v[side][bad]
            d[side] = v
        out.append(d)
    report = {"success": bool(sol.success), "status": int(sol.status), "nfev": int(sol.nfev),
              "cost_initial": float(0.5 * r0 @ r0), "cost_final": float(sol.cost),
              "message": str(sol.message), "unknowns": prob.nvar, "seams": len(prob.pairs),
              "weights": {key: weights[key] for key in ("neighbour", "seam", "smooth",
                                                        "regularise")}}
    return out, report


class _TrimProblem(SparseResiduals):
    """Least-squares problem of step 4 for one panel: variables A_i, B_i (6k values).

    Residual blocks (all in model length units, multiplied by their weights):

    * ``neighbour`` — ``A_i − q(A_i)`` with q the closest point of the neighbour
      geodesic (its distance field; Jacobian ``I − t tᵀ`` inside a segment); where a
      side has no neighbour, ``A_i − A_i⁰`` (the width trim);
    * ``surface`` — signed distance of points sampled on the segment A_iB_i to Φ
      (Φ's distance field linearised at the closest point: ``n·(P − q)``);
    * ``geodesic`` — the guiding geodesic stays on its ruling at the same place,
      ``c_i − (1−λ_i)A_i − λ_i B_i`` (the panel stays tangent to Φ along s_i);
    * ``smooth`` — second differences of the trim curves;
    * ``developable`` — planarity of each quad A_i B_i B_{i+1} A_{i+1}, the discrete
      developability of the ruled strip (0 keeps the paper's formulation exactly,
      which only "hopes not to lose too much developability");
    * ``regularise`` — a small pull to the start positions.
    """

    def __init__(self, surface: Surface, center: NDArray[np.float64], lam: NDArray[np.float64],
                 nbr: tuple[NDArray[np.float64] | None, NDArray[np.float64] | None],
                 has_nbr: tuple[NDArray[np.bool_], NDArray[np.bool_]],
                 A0: NDArray[np.float64], B0: NDArray[np.float64],
                 weights: dict[str, float]) -> None:
        self.surface = surface
        self.c = center
        self.lam = lam
        self.nbr = nbr
        self.nbr_index = tuple(_index_of(P) for P in nbr)
        self.has_nbr = has_nbr
        self.k = k = len(center)
        self.x0 = np.concatenate([A0.ravel(), B0.ravel()])
        self.w = weights
        self.fr = ACROSS
        a = A0[1:] - A0[:-1]
        b = B0[:-1] - A0[:-1]
        n0 = np.linalg.norm(np.cross(a, b), axis=1) * np.maximum(np.linalg.norm(a, axis=1),
                                                                  1e-300)
        wref = float(np.median(np.linalg.norm(B0 - A0, axis=1)))
        self.dev_scale = np.where(n0 > 0, wref / np.where(n0 > 0, n0, 1.0), 0.0)
        self._key: bytes | None = None
        self._val: tuple[NDArray[np.float64], sp.csr_matrix] | None = None
        self.nvar = 6 * k

    # index helpers
    def _ia(self, i: NDArray[np.int64]) -> NDArray[np.int64]:
        return 3 * i

    def _ib(self, i: NDArray[np.int64]) -> NDArray[np.int64]:
        return 3 * self.k + 3 * i

    def evaluate(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], sp.csr_matrix]:
        key = x.tobytes()
        if key == self._key and self._val is not None:
            return self._val
        k = self.k
        A = x[:3 * k].reshape(k, 3)
        B = x[3 * k:].reshape(k, 3)
        idx = np.arange(k)
        res: list[NDArray[np.float64]] = []
        rows: list[NDArray[np.int64]] = []
        cols: list[NDArray[np.int64]] = []
        vals: list[NDArray[np.float64]] = []
        nrow = 0
        eye = np.eye(3)

        def block3(r3: NDArray[np.float64], col_bases: list[NDArray[np.int64]],
                   mats: list[NDArray[np.float64]]) -> None:
            """Add residual rows r3 (n, 3) with 3×3 Jacobian blocks at col_bases."""
            nonlocal nrow
            n = len(r3)
            rb = nrow + 3 * np.arange(n)
            for cb, M in zip(col_bases, mats):
                M = np.broadcast_to(M, (n, 3, 3))
                rows.append(np.broadcast_to(rb[:, None, None] + np.arange(3)[None, :, None],
                                            (n, 3, 3)).ravel())
                cols.append(np.broadcast_to(cb[:, None, None] + np.arange(3)[None, None, :],
                                            (n, 3, 3)).ravel())
                vals.append(M.ravel())
            res.append(r3.ravel())
            nrow += 3 * n

        def block1(r1: NDArray[np.float64], col_bases: list[NDArray[np.int64]],
                   grads: list[NDArray[np.float64]]) -> None:
            """Add scalar residual rows r1 (n,) with 1×3 gradients at col_bases."""
            nonlocal nrow
            n = len(r1)
            rb = nrow + np.arange(n)
            for cb, g in zip(col_bases, grads):
                rows.append(np.repeat(rb, 3))
                cols.append((cb[:, None] + np.arange(3)[None, :]).ravel())
                vals.append(np.asarray(g).reshape(n, 3).ravel())
            res.append(r1)
            nrow += n

        w = self.w
        # neighbour geodesics (distance fields of the single geodesics)
        x0A = self.x0[:3 * k].reshape(k, 3)
        x0B = self.x0[3 * k:].reshape(k, 3)
        for X, X0, P, ix, has, base in (
                (A, x0A, self.nbr[0], self.nbr_index[0], self.has_nbr[0], self._ia(idx)),
                (B, x0B, self.nbr[1], self.nbr_index[1], self.has_nbr[1], self._ib(idx))):
            if w["neighbour"] <= 0:
                break
            r3 = X - X0
            M = np.broadcast_to(eye, (k, 3, 3)).copy()
            if P is not None and has.any():
                q, t, inside = _point_polyline(X[has], P, ix)
                r3[has] = X[has] - q
                M[has] -= inside[:, None, None] * (t[:, :, None] * t[:, None, :])
            block3(w["neighbour"] * r3, [base], [w["neighbour"] * M])
        # design surface (distance field of Φ, point-to-tangent-plane)
        if w["surface"] > 0:
            f = self.fr
            P = (A[:, None, :] * (1 - f)[None, :, None] + B[:, None, :] * f[None, :, None])
            loc = self.surface.locate(P.reshape(-1, 3))
            nrm = np.asarray(self.surface.face_normals)[loc.faces]
            ws = w["surface"] / math.sqrt(len(f))
            r1 = ws * _dot(nrm, P.reshape(-1, 3) - np.asarray(loc.points))
            ii = np.repeat(idx, len(f))
            ff = np.tile(f, k)
            block1(r1, [self._ia(ii), self._ib(ii)],
                   [ws * (1 - ff)[:, None] * nrm, ws * ff[:, None] * nrm])
        # the guiding geodesic stays on its ruling
        if w["geodesic"] > 0:
            lam = self.lam
            r3 = w["geodesic"] * (self.c - (1 - lam)[:, None] * A - lam[:, None] * B)
            block3(r3, [self._ia(idx), self._ib(idx)],
                   [-w["geodesic"] * (1 - lam)[:, None, None] * eye,
                    -w["geodesic"] * lam[:, None, None] * eye])
        # smooth trim curves
        if w["smooth"] > 0 and k >= 3:
            i = np.arange(1, k - 1)
            for X, off in ((A, 0), (B, 3 * k)):
                r3 = w["smooth"] * (X[i - 1] - 2 * X[i] + X[i + 1])
                block3(r3, [off + 3 * (i - 1), off + 3 * i, off + 3 * (i + 1)],
                       [w["smooth"] * eye, -2 * w["smooth"] * eye, w["smooth"] * eye])
        # developability: planar quads A_i B_i B_{i+1} A_{i+1}
        if w["developable"] > 0 and k >= 2:
            i = np.arange(k - 1)
            a = A[i + 1] - A[i]
            b = B[i] - A[i]
            c = B[i + 1] - A[i]
            bxc, cxa, axb = np.cross(b, c), np.cross(c, a), np.cross(a, b)
            sc = (w["developable"] * self.dev_scale)[:, None]
            r1 = sc[:, 0] * _dot(a, bxc)
            block1(r1, [self._ia(i), self._ia(i + 1), self._ib(i), self._ib(i + 1)],
                   [-sc * (bxc + cxa + axb), sc * bxc, sc * cxa, sc * axb])
        if w["regularise"] > 0:
            r = w["regularise"] * (x - self.x0)
            rows.append(nrow + np.arange(self.nvar))
            cols.append(np.arange(self.nvar))
            vals.append(np.full(self.nvar, w["regularise"]))
            res.append(r)
            nrow += self.nvar
        return self._store(key, res, rows, cols, vals, nrow)
