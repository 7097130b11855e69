"""Developable panels fitted to the design surface together (issue 19; what EvoluteTools
offers as developable strips): the end points of every ruling of every panel move
freely in space, in one sparse least-squares problem.

The unknowns are the trims ``A_i``, ``B_i`` of each ruling (6 numbers, the rulings of a
panel and the panels one after the other), started from the secant panels after the
joint trim (:mod:`fabkit.strips.placement`, :mod:`fabkit.strips.trim_opt`), with the
residual blocks (lengths relative to the median panel width W):

* ``surface`` — the panel's points at :data:`~fabkit.strips.strip.ACROSS` along each
  ruling on Φ: ``n·(X − p)``, ``p`` the closest point of Φ and ``n`` its face normal
  from the start of the round (points over Φ's boundary on the tangent plane there),
  the points farthest off Φ in their panel weighted up (:data:`LEAD`);
* ``developable`` — the ruled panel's Gaussian curvature as :class:`Strip` measures it,
  ``det(d′, r, r′) / |x_u × x_v|²`` = ±√|K| at the point of each ruling where it is
  largest (``Strip.gaussian_extreme``; d the centre point of the ruling, its fraction
  of the ruling kept from the start; second-order differences over the arc length of
  d), scaled so that issue 19's goal (|K| = 1e-6 of Φ's |K|max) weighs
  as a deviation of 1 % of W; nonlinear, its banded Jacobian by grouped differences;
* ``planar`` — each quad between consecutive rulings planar (the distance of its fourth
  corner from the plane of the other three): the central differences of
  ``developable`` are blind to rulings that alternate from one to the next;
* ``regular`` — no ruling crosses its neighbours: the normal part of x_u × x_v stays
  positive out to both ends of each ruling (:data:`REGULAR`); nonlinear too;
* ``seam`` — facing edges of two panels on the same seam curve meet (panels of two
  curves: pieces of one curve, cut at a hole, lie on the same side): each point of
  one edge on the other (along the normal and across; closest segment from the start
  of the round);
* ``curve`` — each trim point over its seam curve (across, in Φ's tangent plane: the
  panel may leave Φ along the normal, not its band); a side without seam curve, or a
  ruling that did not reach it, keeps its trim across, and the panel's end rulings
  their place along it (so the panel is not made narrower or shorter to sit closer);
* ``smooth`` — the change of the edges' second differences; ``regularise`` — a small
  pull to the start.

:data:`ROUNDS` rounds renew the closest points, each with :data:`STEPS`
Levenberg–Marquardt steps (:func:`fabkit._util.levmar.levenberg_marquardt`: the
compiled supernodal Cholesky of the damped normal equations); the rulings are then
turned so the measured det vanishes (:func:`~fabkit.strips.conjugate.discrete_developable`),
and the fit is taken only when it is no worse (:func:`fit_panels`).

A panel whose own largest deviation the fit raised (on libigl's roof the two short,
4-7 m wide pieces beside a near-asymptotic hole) is put back and held while the others
fit again. What it does, measured (``benchmarks/bench_tangent.py``, the tests; fit /
secant): on the raw 81-vertex Rhino hypar with its evolution pattern at 1 m the largest
deviation 36 → 26 mm (the facets of a coarse mesh), overlaps 6.6 → 5.1 mm, gaps the
same; with a parallel-transport pattern deviation 1.01×, gaps 0.61×, overlaps 0.77×; a
jittered paraboloid deviation 0.88×, gaps 0.23×, overlaps 0.60×; libigl's roof at
2.4 m not taken (the fitted seams open to 2 %, overlap 3 % of the width); a sphere's
secant cylinder, the optimum of its width, not taken either. On smooth meshes the
secant panels, whose rulings are conjugate to the curve, are near the deviation a
panel of that width can reach while meeting its neighbours and covering its band;
narrower panels shrink it as w² (the fit does not make panels narrower or warp their
quads: an earlier weighting that let it lowered the deviation by shrinking the panels,
one without ``planar`` by alternating the rulings — measured and rejected).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from fabkit._util.arrays import dot as _dot
from fabkit._util.arrays import unit as _unit
from fabkit._util.levmar import levenberg_marquardt
from fabkit.errors import InvalidInput
from fabkit.strips.checks import _diagnose
from fabkit.strips.conjugate import discrete_developable
from fabkit.strips.evaluation import _deviation, _located, evaluate
from fabkit.strips.polyline import _segment_of
from fabkit.strips.strip import ACROSS, Strip

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.surface import Surface

__all__ = ["FIT_WEIGHTS", "fit_panels"]

#: Weights of the residual blocks of :func:`fit_panels`.
FIT_WEIGHTS = {"surface": 1.0, "developable": 1.0, "seam": 3.0, "curve": 3.0, "smooth": 0.1,
               "regularise": 1e-3, "regular": 10.0, "planar": 10.0}

#: Rows per ruling of the nonlinear blocks: developable, regular at both ends, planar.
NL_BLOCKS = 4

#: The ``regular`` block holds the normal part of x_u × x_v at both ends of every
#: ruling above this fraction of its value at the centre (0: neighbouring rulings
#: cross at the end, the panel folds there), or above half the start's where that
#: was less.
REGULAR = 0.3

#: The fit may leave the largest deviation this much (relative) above the start's
#: when it closes the seams (:func:`fit_panels`).
DEVIATION_SLACK = 0.05

#: Weight of the pull to the start of a panel held where it came in (one whose own
#: deviation the fit raised, :func:`fit_panels`).
PIN = 10.0

#: Weight of a point of the ``surface`` block: √(1 + LEAD·(d / d_max)²), d_max the
#: largest distance of its panel at the start of the round.
LEAD = 3.0

#: Rounds of closest points, and Levenberg–Marquardt steps in each (the cost falls
#: little after 6 × 3 on libigl's roof and the Rhino hypar; half as many rounds again
#: after holding panels whose deviation rose).
ROUNDS = 6
STEPS = 3

#: A trim point counts as on its seam curve (``curve`` block) and two edge points as
#: facing (``seam`` block) within this fraction of W across.
NEAR = 0.5


def _grad(y: NDArray[np.float64], u: NDArray[np.float64], first: NDArray[np.int64],
          last: NDArray[np.int64]) -> NDArray[np.float64]:
    """``np.gradient(y, u, edge_order=2)`` of every panel at once: ``y`` (n, 3) and ``u``
    (n,) are the panels' samples one after the other, ``first`` / ``last`` the index of
    each panel's first / last sample (each panel has at least 2; with 2, first-order
    differences)."""
    h = np.diff(u)
    g = np.empty_like(y)
    hm, hp = h[:-1, None], h[1:, None]                   # h_{i-1}, h_i at interior i
    g[1:-1] = (-hp / (hm * (hm + hp)) * y[:-2] + (hp - hm) / (hm * hp) * y[1:-1]
               + hm / (hp * (hm + hp)) * y[2:])
    three = last - first >= 2
    fi, la = first[three], last[three]
    a, b = h[fi, None], h[fi + 1, None]
    g[fi] = (-(2 * a + b) / (a * (a + b)) * y[fi] + (a + b) / (a * b) * y[fi + 1]
             - a / (b * (a + b)) * y[fi + 2])
    a, b = h[la - 2, None], h[la - 1, None]
    g[la] = (b / (a * (a + b)) * y[la - 2] - (a + b) / (a * b) * y[la - 1]
             + (2 * b + a) / (b * (a + b)) * y[la])
    two = first[last - first == 1]                  # first-order, as np.gradient there
    if len(two):
        g[two] = g[two + 1] = (y[two + 1] - y[two]) / h[two, None]
    return g


class _Fit:
    """The least-squares problem over the trim points of all panels (see the module)."""

    def __init__(self, surface: Surface, strips: list[Strip], curves: list[Any],
                 k_ref: float, weights: dict[str, float]) -> None:
        self.surface, self.strips, self.w = surface, strips, weights
        self.curves = [np.asarray(c.points, dtype=np.float64) for c in curves]
        ks = [len(st) for st in strips]
        self.first = np.cumsum([0, *ks[:-1]]).astype(np.int64)
        self.last = self.first + np.asarray(ks) - 1
        self.n = int(sum(ks))
        self.A0 = np.concatenate([st.left for st in strips])
        self.B0 = np.concatenate([st.right for st in strips])
        self.f = np.concatenate([np.clip(st.center_offsets / np.maximum(st.widths, 1e-300),
                                         0.0, 1.0) for st in strips])
        self.W = float(np.median(np.concatenate([st.widths for st in strips])))
        # the developable block is scaled so that √|K| = 1e-3 √k_ref weighs 0.01
        self.k_ref = k_ref
        self.kscale = weights["developable"] * 10.0 / math.sqrt(max(k_ref, 1e-300))
        self.nvar = 6 * self.n
        self.x0 = self.pack(self.A0, self.B0)
        if min(ks, default=2) < 2:
            raise InvalidInput("every panel needs at least 2 rulings to be fitted")
        self.panel = np.repeat(np.arange(len(ks)), ks)
        # where each ruling sits in its panel, and the rulings each row of the nonlinear
        # blocks depends on: i ± 1, the first / last three at the ends
        ar = np.arange(self.n)
        self.pos = ar - self.first[self.panel]
        lo = np.maximum(ar - 1, self.first[self.panel])
        hi = np.minimum(ar + 1, self.last[self.panel])
        self.lo = np.where(ar == self.last[self.panel],
                           np.maximum(ar - 2, self.first[self.panel]), lo)
        self.hi = np.where(ar == self.first[self.panel],
                           np.minimum(ar + 2, self.last[self.panel]), hi)
        self.frozen = np.zeros(self.n, bool)
        self.rho_min: NDArray[np.float64] | None = None
        self.developable(self.x0)
        self.lin: sp.csr_matrix | None = None
        self.rhs: NDArray[np.float64] = np.zeros(0)

    # -------------------------------------------------------------- variables
    # x holds A_i, B_i of each ruling together (6 numbers), the rulings of a panel and
    # the panels one after the other: the normal equations are banded but for the seams
    def pack(self, A: NDArray[np.float64], B: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.stack([A, B], axis=1).ravel()

    def unpack(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        X = x.reshape(-1, 2, 3)
        return X[:, 0], X[:, 1]

    def col(self, end: int, i: NDArray[np.int64]) -> NDArray[np.int64]:
        """(len(i), 3) columns of the A (end 0) or B (end 1) coordinates of samples i."""
        return (6 * np.asarray(i)[:, None] + 3 * end + np.arange(3)[None]).astype(np.int64)

    # -------------------------------------------------------------- developability
    def developable(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        A, B = self.unpack(x)
        R = B - A
        r = R / np.maximum(np.linalg.norm(R, axis=1), 1e-300)[:, None]
        d = A + self.f[:, None] * R
        seg = np.linalg.norm(np.diff(d, axis=0), axis=1)
        u = np.concatenate([[0.0], np.cumsum(seg)])
        with np.errstate(divide="ignore", invalid="ignore"):   # rows between panels
            dd = _grad(d, u, self.first, self.last)
            dr = _grad(r, u, self.first, self.last)
        nc = np.cross(dd, r)
        det = _dot(dd, np.cross(r, dr))
        q = _dot(nc, nc)
        qs = np.maximum(q, 1e-300)
        # x_u × x_v = (d′ + t r′) × r = nc + t·m at t along the ruling from d: |K| =
        # det² / |nc + t m|⁴ is largest where |nc + t m| is least on the ruling (the
        # striction point, clamped), which is what Strip.gaussian_extreme measures
        L = np.linalg.norm(R, axis=1)
        m = np.cross(dr, r)
        mm = _dot(m, m)
        ts = np.clip(np.where(mm > 0, -_dot(nc, m) / np.maximum(mm, 1e-300), 0.0),
                     -self.f * L, (1 - self.f) * L)
        xs = nc + ts[:, None] * m
        qx = _dot(xs, xs)
        out = np.where(qx > 0, det / np.maximum(qx, 1e-300), 0.0)
        # its part along the centre's normal, relative, is 1 + t·b; it must stay
        # positive out to both ends
        b = _dot(m, nc) / qs
        rho = np.stack([1 - self.f * L * b, 1 + (1 - self.f) * L * b])
        if self.rho_min is None:                         # the start: its own margin
            self.rho_min = np.minimum(REGULAR, 0.5 * rho)
        fold = self.w["regular"] * np.maximum(self.rho_min - rho, 0.0)
        # the quads between consecutive rulings planar too: the central differences
        # above do not see rulings alternating from one to the next (on libigl's roof
        # the fit without this left quads warped by 1.7 % of the width)
        e1, e2, e3 = np.diff(A, axis=0), R[:-1], B[1:] - A[:-1]
        nq = np.cross(e1, e2)
        warp = np.zeros(len(A))
        warp[:-1] = _dot(nq, e3) / np.maximum(np.linalg.norm(nq, axis=1), 1e-300)
        warp[self.last] = 0.0                          # no quad after a panel's last
        return np.concatenate([self.kscale * out, fold[0], fold[1],
                               self.w["planar"] / self.W * warp])

    def developable_jac(self, x: NDArray[np.float64]) -> sp.csr_matrix:
        """Forward differences in 30 groups: ruling i's det depends on rulings i ± 1 of its
        panel (the ends' one-sided differences reach two rulings in)."""
        n, pos = self.n, self.pos
        step = 1e-6 * max(self.W, 1e-300)
        rows, cols, vals = [], [], []
        base = self.developable(x)
        for g in range(5):
            sel = np.flatnonzero(pos % 5 == g)
            for end in (0, 1):
                for c in range(3):
                    cc = self.col(end, sel)[:, c]
                    xp = x.copy()
                    xp[cc] += step
                    diff = ((self.developable(xp) - base) / step).reshape(NL_BLOCKS, n)
                    # row i's change came from the one perturbed ruling of its panel
                    # within i ± 2: the ruling of the same residue mod 5
                    src = np.arange(n) - ((pos - g) % 5)
                    src = np.where((pos - g) % 5 > 2, src + 5, src)
                    valid = (src >= 0) & (src < n)
                    srcc = np.clip(src, 0, n - 1)
                    valid &= (srcc >= self.lo) & (srcc <= self.hi)
                    i = np.flatnonzero(valid)
                    for blk in range(NL_BLOCKS):
                        rows.append(i + blk * n)
                        cols.append(self.col(end, srcc[i])[:, c])
                        vals.append(diff[blk, i])
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                     np.concatenate(cols))),
                             shape=(NL_BLOCKS * n, self.nvar))

    # -------------------------------------------------------------- linear blocks
    def linearise(self, x: NDArray[np.float64]) -> None:
        """The linear blocks at ``x``: closest points on Φ, on the seam curves and on
        the facing edges (kept through the round's solve)."""
        A, B = self.unpack(x)
        W, w = self.W, self.w
        rows: list[NDArray[np.int64]] = []
        cols: list[NDArray[np.int64]] = []
        vals: list[NDArray[np.float64]] = []
        rhs: list[NDArray[np.float64]] = []
        nrow = 0
        self.blocks: dict[str, list[int]] = {}

        def add(coef: list[tuple[int, NDArray[np.int64], NDArray[np.float64]]],
                b: NDArray[np.float64], weight: float, block: str) -> None:
            """Rows ``weight/W · (Σ coef·X − b)``; coef = (end, samples, (m, 3) vectors)."""
            nonlocal nrow
            m = len(b)
            if not m or weight == 0:
                return
            ids = np.arange(nrow, nrow + m)
            for end, i, v in coef:
                rows.append(np.repeat(ids, 3))
                cols.append(self.col(end, i).ravel())
                vals.append((weight / W * v).ravel())
            rhs.append(weight / W * b)
            self.blocks.setdefault(block, []).extend(range(nrow, nrow + m))
            nrow += m

        # surface: the ACROSS points of every ruling on Φ
        nA = len(ACROSS)
        f = ACROSS[None, :, None]
        P = (A[:, None] * (1 - f) + B[:, None] * f).reshape(-1, 3)
        _, over, _, off, nf = _located(self.surface, P)
        foot = P - off
        idx = np.repeat(np.arange(self.n), nA)
        fr = np.tile(ACROSS, self.n)
        # points overhanging Φ's boundary too, on the tangent plane of their closest
        # point (Φ extended): left out, the end rulings of panels that run off Φ drift.
        # The points farthest off Φ in their panel weigh more (towards the largest
        # deviation, which is what is measured): 1 + LEAD·(d / panel's max d)²
        dist = np.where(over, 0.0, np.abs(_dot(nf, off)))
        pmax = np.maximum.reduceat(dist, self.first * nA)[np.repeat(self.panel, nA)]
        nk = nf * np.sqrt(1.0 + LEAD * (dist / np.maximum(pmax, 1e-300)) ** 2)[:, None]
        add([(0, idx, (1 - fr)[:, None] * nk), (1, idx, fr[:, None] * nk)],
            _dot(nk, foot), w["surface"], "surface")
        n_end = {0: nf.reshape(self.n, nA, 3)[:, 0], 1: nf.reshape(self.n, nA, 3)[:, -1]}

        # curve: trim points over their seam curves (across, in Φ's tangent plane)
        edges: dict[int, list[tuple[int, int]]] = {}     # seam curve -> (panel, end)
        for p, st in enumerate(self.strips):
            nb = st.meta.get("neighbours") or {}
            sl = np.arange(self.first[p], self.last[p] + 1)
            for end, key in ((0, "left"), (1, "right")):
                X, X0 = (A, B)[end][sl], (self.A0, self.B0)[end][sl]
                nn = n_end[end][sl]
                j = nb.get(key)
                on = np.zeros(len(sl), bool)
                if j is not None and 0 <= j < len(self.curves) and len(self.curves[j]) >= 2:
                    Pc = self.curves[j]
                    seg, s = _segment_of(X, Pc)
                    t = _unit(np.diff(Pc, axis=0)[seg])
                    q = Pc[seg] + s[:, None] * np.diff(Pc, axis=0)[seg]
                    m = _unit(np.cross(nn, t))
                    on = (s > 0) & (s < 1) & (np.abs(_dot(m, X - q)) < NEAR * W)
                    add([(end, sl[on], m[on])], _dot(m[on], q[on]), w["curve"], "curve")
                    edges.setdefault(int(j), []).append((p, end))
                rest = ~on
                t0 = _unit(np.gradient(X0, axis=0))
                if rest.any():                     # keep the trim across where it was
                    m0 = _unit(np.cross(nn, t0))
                    add([(end, sl[rest], m0[rest])], _dot(m0[rest], X0[rest]), w["curve"],
                        "curve")
                # and the panel's ends where they were along it (not shortened)
                e = np.array([0, len(sl) - 1])
                add([(end, sl[e], t0[e])], _dot(t0[e], X0[e]), w["curve"], "curve")

        # seam: facing edges on a shared seam curve meet
        for ends in edges.values():
            for pa, ea in ends:
                for pb, eb in ends:
                    ca = self.strips[pa].meta.get("curve_index")
                    if pa == pb or (ca is not None
                                    and ca == self.strips[pb].meta.get("curve_index")):
                        continue                # pieces of one curve lie side by side
                    sa = np.arange(self.first[pa], self.last[pa] + 1)
                    sb = np.arange(self.first[pb], self.last[pb] + 1)
                    Xa, Xb = (A, B)[ea][sa], (A, B)[eb][sb]
                    seg, s = _segment_of(Xa, Xb)
                    q = Xb[seg] + s[:, None] * (Xb[seg + 1] - Xb[seg])
                    nn = n_end[ea][sa]
                    t = _unit(Xb[seg + 1] - Xb[seg])
                    mm = _unit(np.cross(nn, t))
                    ok = (s > 0) & (s < 1) & (np.linalg.norm(Xa - q, axis=1) < NEAR * W)
                    if not ok.any():
                        continue
                    i, sg, ss = sa[ok], sb[seg[ok]], s[ok]
                    for e in (nn[ok], mm[ok]):
                        add([(ea, i, e), (eb, sg, -(1 - ss)[:, None] * e),
                             (eb, sg + 1, -ss[:, None] * e)], np.zeros(len(i)), w["seam"], "seam")

        # smooth: the edges' second differences change little; regularise: stay near
        inner = np.concatenate([np.arange(a + 1, b) for a, b in zip(self.first, self.last)]
                               or [np.zeros(0, np.int64)]).astype(np.int64)
        # panels held where they came in: the regularise pull PIN / regularise times
        pin = np.where(self.frozen, PIN / max(w["regularise"], 1e-300), 1.0)
        for end, X0 in ((0, self.A0), (1, self.B0)):
            b0 = X0[inner - 1] - 2 * X0[inner] + X0[inner + 1]
            for c in range(3):
                e = np.zeros((len(inner), 3))
                e[:, c] = 1.0
                add([(end, inner - 1, e), (end, inner, -2 * e), (end, inner + 1, e)],
                    b0[:, c], w["smooth"], "smooth")
                e1 = np.zeros((self.n, 3))
                e1[:, c] = pin
                add([(end, np.arange(self.n), e1)], pin * X0[:, c], w["regularise"],
                    "regularise")
        self.lin = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                         np.concatenate(cols))),
                                 shape=(nrow, self.nvar))
        self.rhs = np.concatenate(rhs)

    # -------------------------------------------------------------- scipy
    def fun(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        assert self.lin is not None
        return np.concatenate([self.lin @ x - self.rhs, self.developable(x)])

    def jac(self, x: NDArray[np.float64]) -> sp.csr_matrix:
        assert self.lin is not None
        return sp.vstack([self.lin, self.developable_jac(x)]).tocsr()

    def costs(self, x: NDArray[np.float64]) -> dict[str, float]:
        """Half the sum of squares of each block at ``x``."""
        assert self.lin is not None
        r = self.lin @ x - self.rhs
        out = {k: float(0.5 * np.sum(r[v] ** 2)) for k, v in self.blocks.items()}
        nl = self.developable(x).reshape(NL_BLOCKS, -1)
        out["developable"] = float(0.5 * np.sum(nl[0] ** 2))
        out["regular"] = float(0.5 * np.sum(nl[1:3] ** 2))
        out["planar"] = float(0.5 * np.sum(nl[3] ** 2))
        return out

    def strips_at(self, x: NDArray[np.float64]) -> tuple[list[Strip], dict[str, Any]]:
        """The panels at ``x``, each ruling then turned about the panel's normal so the
        measured det(d′, r, r′) vanishes (:func:`discrete_developable`: the penalty
        leaves |K| at 1e-10 – 1e-6 of Φ's |K|max; the turns are of that order). A panel
        that folds after the turn is taken unturned, one that folds or misses the |K|
        goal (1e-6 of Φ's |K|max) unturned as well is kept as it came in. Also returns
        the largest turn (radians) and the ids of the panels so kept."""
        A, B = self.unpack(x)
        out = []
        turn = 0.0
        kept: list[str] = []
        unturned: list[str] = []
        kgoal = 1e-6 * self.k_ref
        for p, st in enumerate(self.strips):
            sl = slice(int(self.first[p]), int(self.last[p]) + 1)
            a, b = A[sl], B[sl]
            c = a + self.f[sl, None] * (b - a)
            cands = [(a, b)]
            L = np.linalg.norm(b - a, axis=1)
            r = (b - a) / np.maximum(L, 1e-300)[:, None]
            if len(c) >= 3:
                n = _unit(np.cross(np.gradient(c, axis=0), r))
                n = np.where((_dot(n, st.normals) < 0)[:, None], -n, n)
                r, t = discrete_developable(c, r, n)
                cands.insert(0, (c - (self.f[sl] * L)[:, None] * r,
                                 c + ((1 - self.f[sl]) * L)[:, None] * r))
            got = None
            for j, (ea, eb) in enumerate(cands):
                cand = Strip(c, ea, eb, st.normals, id=st.id, method=st.method,
                             surface=self.surface, curve=st.curve, meta=dict(st.meta))
                if (not cand.singular_rulings().any()
                        and float(np.abs(cand.gaussian_extreme()).max()) <= kgoal):
                    got = cand
                    if j == 0 and len(cands) == 2:
                        turn = max(turn, t)
                    elif len(cands) == 2:
                        unturned.append(st.id)
                    break
            if got is None:
                kept.append(st.id)
                out.append(st)
            else:
                out.append(_diagnose(got, self.surface))
        return out, {"turn_max": turn, "kept": kept, "unturned": unturned}


def fit_panels(surface: Surface, strips: list[Strip], curves: list[Any], k_ref: float,
               weights: dict[str, float] | None = None, rounds: int = ROUNDS,
               steps: int = STEPS) -> tuple[list[Strip], dict[str, Any]]:
    """The panels' trim points fitted to Φ together (see the module); returns the
    panels (same ids, rulings, centre fractions; ``normals`` kept) and a report
    (rounds, the cost of each block before and after, the panels kept as they came).

    The fitted panels are taken when their largest deviation from Φ is at most
    :data:`DEVIATION_SLACK` above the panels' that came in, their largest seam gap and
    overlap no larger than theirs or 1 % of the median width (issue 19's goal), and the
    three together smaller; else the panels come back as they came,
    ``report["taken"]`` False, with the figures of both in ``report["figures"]``."""
    w = dict(FIT_WEIGHTS)
    w.update(weights or {})
    prob = _Fit(surface, strips, curves, k_ref, w)
    x = prob.x0
    report: dict[str, Any] = {"rounds": 0, "nfev": 0}
    for rnd in range(int(rounds)):
        prob.linearise(x)
        if rnd == 0:
            report["cost_start"] = prob.costs(x)
        x, nfev = levenberg_marquardt(prob, x, steps)
        report["nfev"] += nfev
        report["rounds"] = rnd + 1
    out, how = prob.strips_at(x)
    if how["kept"]:             # a panel missed the |K| goal: once more, developability 10×
        prob.kscale *= 10.0
        prob.linearise(x)
        x, nfev = levenberg_marquardt(prob, x, steps)
        report["nfev"] += nfev
        report["rounds"] += 1
        out, how = prob.strips_at(x)
    # a panel whose own largest deviation the fit raised (short pieces beside holes,
    # rulings of several widths near asymptotic directions) goes back to where it came
    # in and is held there while its neighbours fit again
    worse = [p for p, (a, b) in enumerate(zip(strips, out))
             if b.meta["deviation_max"] > (1 + DEVIATION_SLACK) * _deviation(surface, a)[0]]
    report["held"] = [strips[p].id for p in worse]
    if worse:
        hold = np.isin(prob.panel, worse)
        prob.frozen = hold
        X = x.reshape(-1, 6)
        X[hold] = prob.x0.reshape(-1, 6)[hold]
        x = X.ravel()
        for _ in range(max(1, int(rounds) // 2)):
            prob.linearise(x)
            x, nfev = levenberg_marquardt(prob, x, steps)
            report["nfev"] += nfev
            report["rounds"] += 1
        out, how = prob.strips_at(x)
        for p in worse:
            out[p] = strips[p]
    prob.linearise(x)
    report["cost_end"] = prob.costs(x)
    report.update(how)
    before, after = evaluate(strips, surface), evaluate(out, surface)
    figures = {}
    for key, ev in (("start", before), ("fitted", after)):
        figures[key] = {"deviation_max": ev.deviation_max, "max_gap": ev.max_gap,
                        "max_overlap": ev.max_overlap}
    report["figures"] = figures
    tol = 0.01 * prob.W
    report["taken"] = bool(
        after.deviation_max <= (1 + DEVIATION_SLACK) * before.deviation_max
        and after.max_gap <= max(before.max_gap, tol)
        and after.max_overlap <= max(before.max_overlap, tol)
        and (after.deviation_max + after.max_gap + after.max_overlap
             < before.deviation_max + before.max_gap + before.max_overlap))
    return (out if report["taken"] else list(strips)), report
