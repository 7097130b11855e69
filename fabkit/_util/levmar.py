"""Levenberg–Marquardt on sparse least-squares problems whose Jacobian keeps its
structure between steps: the damped normal equations by the compiled supernodal Cholesky
of :mod:`fabkit._util.supernodal` (one symbolic analysis per structure), SuperLU where
numba is missing or a pivot fails. Used by the developable fit
(:mod:`fabkit.strips.fit`)."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import reverse_cuthill_mckee
from scipy.sparse.linalg import splu

from fabkit._util.supernodal import SupernodalPattern, ordered_pattern, supernodal_kernels

__all__ = ["Damped", "levenberg_marquardt"]


class Damped:
    """Solves ``(H + diag(λ·max(d, floor) + floor)) δ = b`` for the normal matrix ``H``
    (SPD up to the damping) of one Jacobian and any λ: the compiled supernodal
    Cholesky of :mod:`fabkit._util.supernodal` on a reverse Cuthill–McKee order (10-16 ms
    on a roof's 5,800 unknowns where SuperLU took 100-140 ms), SuperLU without numba
    or when a pivot fails."""

    def __init__(self, H: sp.csc_matrix, like: Damped | None = None) -> None:
        self.H = H.tocsc()
        self.H.sort_indices()
        n = self.H.shape[0]
        self.d = self.H.diagonal()
        self.floor = 1e-12 * max(float(self.d.max()), 1e-300)
        cols = np.repeat(np.arange(n), np.diff(self.H.indptr))
        self.dpos = np.flatnonzero(self.H.indices == cols)
        self.pat: SupernodalPattern | None = None
        self.q: NDArray[np.int64] = np.zeros(0, np.int64)
        self.perm: NDArray[np.int64] = np.zeros(0, np.int64)
        if (like is not None and like.pat is not None
                and np.array_equal(like.H.indptr, self.H.indptr)
                and np.array_equal(like.H.indices, self.H.indices)):   # the same pattern
            self.q, self.perm, self.pat = like.q, like.perm, like.pat
            return
        kern = supernodal_kernels()
        if kern is not None and len(self.dpos) == n:
            q = reverse_cuthill_mckee(self.H.tocsr(), symmetric_mode=True).astype(np.int64)
            P, self.perm = ordered_pattern(self.H.indptr, self.H.indices, q)
            self.q = q
            self.pat = SupernodalPattern(P.indptr, P.indices, kern)

    def solve(self, lam: float, b: NDArray[np.float64]) -> NDArray[np.float64]:
        data = self.H.data.copy()
        data[self.dpos] += lam * np.maximum(self.d, self.floor) + self.floor
        if self.pat is not None:
            fac = self.pat.factor(data[self.perm])
            if fac is not None:
                out = np.empty_like(b)
                out[self.q] = fac.solve(np.ascontiguousarray(b[self.q]))
                return out
        A = sp.csc_matrix((data, self.H.indices, self.H.indptr), shape=self.H.shape)
        return np.asarray(splu(A).solve(b))


def levenberg_marquardt(prob: Any, x: NDArray[np.float64], max_iter: int
                        ) -> tuple[NDArray[np.float64], int]:
    """Levenberg–Marquardt steps on ``prob`` (``fun(x)`` residuals, ``jac(x)`` their
    sparse Jacobian) from ``x`` (the damped normal equations by
    :class:`Damped`; lsmr in scipy's trf needed thousands of products per step on a
    roof, the trims' slide along the edges being held only by the small ``regularise``
    block); stops after ``max_iter`` Jacobians or at 1e-8 relative decrease. Returns x
    and the number of residual evaluations."""
    r = prob.fun(x)
    cost = float(r @ r)
    lam, nfev = 1e-4, 1
    normal: Damped | None = None
    full: sp.csc_matrix | None = None
    for _ in range(int(max_iter)):
        J = prob.jac(x)
        g = J.T @ r
        if full is None:       # every entry J's structure allows, kept where a sum is 0
            S = J.copy()
            S.data[:] = 1.0
            full = 1e-300 * (S.T @ S).tocsc()
        normal = Damped((J.T @ J + full).tocsc(), normal)
        while True:
            xn = x - normal.solve(lam, g)
            rn = prob.fun(xn)
            nfev += 1
            cn = float(rn @ rn)
            if cn < cost:
                break
            lam *= 4.0
            if lam > 1e8:
                return x, nfev
        done = cost - cn <= 1e-8 * cost
        x, r, cost = xn, rn, cn
        lam = max(lam / 3.0, 1e-9)
        if done:
            break
    return x, nfev
