"""Compiled evaluation of the design constraints (Eq. 8) and their Jacobian values.

:func:`values_kernel` returns the jitted version of :func:`_values_kernel` (cached
on disk), or None when numba is not installed; :class:`fabkit.origami.design.
DesignConstraints` then uses its vectorised numpy evaluation. Both compute the
same quantities in the same order (tested to agree to rounding):

- per corner ``c`` with vertices ``(o, a, b)`` the sector angle
  ``θ = atan2(|u × w|, u·w)``, ``u = x_a − x_o``, ``w = x_b − x_o``, and its gradient
  ``∂θ/∂x_a = −(n × u)/|u|²``, ``∂θ/∂x_b = (n × w)/|w|²``, ``∂θ/∂x_o = −(both)``
  with ``n = (u × w)/|u × w|``;
- per vertex row ``r`` (developability and flat-foldability, Eqs. 6–7)
  ``c_r = Σ_j w_rj θ_{corner(r, j)} + b_r`` and its values ``w_rj ∂θ/∂x``;
- per quad the fold angle ``ρ`` of the diagonal ``p→q`` between the triangles
  ``(p, q, a)`` and ``(q, p, b)`` and its gradient (planarity rows), as
  :func:`fabkit.origami.topology.hinge_dihedrals`.

One pass over the corners and quads without temporaries: about ten times the
speed of the numpy path, which matters because a drag update evaluates c(x)
three to four times (Newton) and the Jacobian once.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fabkit._util.jit import njit_or_none
from fabkit._util.stop import POLL, STOPPED, polling

__all__ = ["normal_kernel", "values_kernel"]


def values_kernel() -> Any:
    """The jitted :func:`_values_kernel`, or None when numba is not installed."""
    return polling(njit_or_none(_values_kernel))  # the stop flag bound: SIGTERM stops it


def _values_kernel(x: NDArray[np.float64], cv: NDArray[np.int64], corners: NDArray[np.int64],
                   w: NDArray[np.float64], bconst: NDArray[np.float64], p: NDArray[np.int64],
                   q: NDArray[np.int64], a: NDArray[np.int64], b: NDArray[np.int64],
                   grad: bool, c_out: NDArray[np.float64], v_out: NDArray[np.float64],
                   theta: NDArray[np.float64], g: NDArray[np.float64],
                   stop: NDArray[np.int64]) -> int:  # pragma: no cover
    """Fill ``c_out`` (vertex rows, then quads) and, with ``grad``, ``v_out``.

    ``theta`` (corners,) and ``g`` (corners, 3, 3) are work arrays. Returns the
    number of degenerate corners / triangles (then the caller reports them), or
    ``STOPPED`` when the stop flag ``stop[0]`` was set (polled every ``POLL`` items).
    """
    bad = 0
    nc = cv.shape[0]
    for c in range(nc):
        if (c % POLL) == 0 and stop[0] != 0:
            return STOPPED
        o, ia, ib = cv[c, 0], cv[c, 1], cv[c, 2]
        u0 = x[ia, 0] - x[o, 0]
        u1 = x[ia, 1] - x[o, 1]
        u2 = x[ia, 2] - x[o, 2]
        w0 = x[ib, 0] - x[o, 0]
        w1 = x[ib, 1] - x[o, 1]
        w2 = x[ib, 2] - x[o, 2]
        k0 = u1 * w2 - u2 * w1
        k1 = u2 * w0 - u0 * w2
        k2 = u0 * w1 - u1 * w0
        s = math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
        theta[c] = math.atan2(s, u0 * w0 + u1 * w1 + u2 * w2)
        if not grad:
            continue
        lu2 = u0 * u0 + u1 * u1 + u2 * u2
        lw2 = w0 * w0 + w1 * w1 + w2 * w2
        if s <= 1e-14 * math.sqrt(lu2 * lw2):
            bad += 1
            continue
        n0, n1, n2 = k0 / s, k1 / s, k2 / s
        # ga = -(n x u)/|u|^2, gb = (n x w)/|w|^2
        ga0 = -(n1 * u2 - n2 * u1) / lu2
        ga1 = -(n2 * u0 - n0 * u2) / lu2
        ga2 = -(n0 * u1 - n1 * u0) / lu2
        gb0 = (n1 * w2 - n2 * w1) / lw2
        gb1 = (n2 * w0 - n0 * w2) / lw2
        gb2 = (n0 * w1 - n1 * w0) / lw2
        g[c, 0, 0] = -(ga0 + gb0)
        g[c, 0, 1] = -(ga1 + gb1)
        g[c, 0, 2] = -(ga2 + gb2)
        g[c, 1, 0] = ga0
        g[c, 1, 1] = ga1
        g[c, 1, 2] = ga2
        g[c, 2, 0] = gb0
        g[c, 2, 1] = gb1
        g[c, 2, 2] = gb2
    nr = corners.shape[0]
    for r in range(nr):
        if (r % POLL) == 0 and stop[0] != 0:
            return STOPPED
        acc = bconst[r]
        for j in range(4):
            cc = corners[r, j]
            wj = w[r, j]
            acc += wj * theta[cc]
            if grad:
                base = (r * 4 + j) * 9
                for vv in range(3):
                    for ax in range(3):
                        v_out[base + vv * 3 + ax] = wj * g[cc, vv, ax]
        c_out[r] = acc
    nf = p.shape[0]
    off = nr * 36
    for f in range(nf):
        if (f % POLL) == 0 and stop[0] != 0:
            return STOPPED
        ip, iq, ia, ib = p[f], q[f], a[f], b[f]
        e0 = x[iq, 0] - x[ip, 0]
        e1 = x[iq, 1] - x[ip, 1]
        e2 = x[iq, 2] - x[ip, 2]
        le2 = e0 * e0 + e1 * e1 + e2 * e2
        le = math.sqrt(le2)
        # mL = e x (xa - xp); mR = (xp - xq) x (xb - xq)
        d0 = x[ia, 0] - x[ip, 0]
        d1 = x[ia, 1] - x[ip, 1]
        d2 = x[ia, 2] - x[ip, 2]
        mL0 = e1 * d2 - e2 * d1
        mL1 = e2 * d0 - e0 * d2
        mL2 = e0 * d1 - e1 * d0
        f0 = x[ib, 0] - x[iq, 0]
        f1 = x[ib, 1] - x[iq, 1]
        f2 = x[ib, 2] - x[iq, 2]
        mR0 = -e1 * f2 + e2 * f1
        mR1 = -e2 * f0 + e0 * f2
        mR2 = -e0 * f1 + e1 * f0
        sL = mL0 * mL0 + mL1 * mL1 + mL2 * mL2
        sR = mR0 * mR0 + mR1 * mR1 + mR2 * mR2
        if sL <= 0.0 or sR <= 0.0:
            bad += 1
            c_out[nr + f] = 0.0
            continue
        rl = math.sqrt(sL)
        rr = math.sqrt(sR)
        nL0, nL1, nL2 = mL0 / rl, mL1 / rl, mL2 / rl
        nR0, nR1, nR2 = mR0 / rr, mR1 / rr, mR2 / rr
        # rho = atan2(((nR x nL) . e) / |e|, nL . nR)
        x0 = nR1 * nL2 - nR2 * nL1
        x1 = nR2 * nL0 - nR0 * nL2
        x2 = nR0 * nL1 - nR1 * nL0
        c_out[nr + f] = math.atan2((x0 * e0 + x1 * e1 + x2 * e2) / le,
                                   nL0 * nR0 + nL1 * nR1 + nL2 * nR2)
        if not grad:
            continue
        ca = le / sL
        cb = le / sR
        la = (d0 * e0 + d1 * e1 + d2 * e2) / le2
        h0 = x[ib, 0] - x[ip, 0]
        h1 = x[ib, 1] - x[ip, 1]
        h2 = x[ib, 2] - x[ip, 2]
        lb = (h0 * e0 + h1 * e1 + h2 * e2) / le2
        ga = (ca * mL0, ca * mL1, ca * mL2)
        gb = (cb * mR0, cb * mR1, cb * mR2)
        base = off + f * 12
        for ax in range(3):
            v_out[base + ax] = -(1.0 - la) * ga[ax] - (1.0 - lb) * gb[ax]
            v_out[base + 3 + ax] = -la * ga[ax] - lb * gb[ax]
            v_out[base + 6 + ax] = ga[ax]
            v_out[base + 9 + ax] = gb[ax]
    return bad


def normal_kernel() -> Any:
    """The jitted :func:`_normal_values`, or None when numba is not installed."""
    return njit_or_none(_normal_values)


def _normal_values(jp: NDArray[np.int32], ji: NDArray[np.int32], jx: NDArray[np.float64],
                   tp: NDArray[np.int32], ti: NDArray[np.int32], tx: NDArray[np.float64],
                   ap: NDArray[np.int64], ai: NDArray[np.int64], work: NDArray[np.float64],
                   out: NDArray[np.float64]) -> None:  # pragma: no cover
    """Values of ``A = J Jᵀ`` into the fixed CSR structure ``(ap, ai)`` of ``A``.

    ``(jp, ji, jx)`` is ``J`` (CSR), ``(tp, ti, tx)`` is ``Jᵀ`` (CSR); row ``i`` of
    ``A`` is ``Σ_k J[i, k] Jᵀ[k, :]``, accumulated in the dense ``work`` (zero on entry
    and on exit) and gathered into ``out[ap[i]:ap[i + 1]]``.
    """
    n = ap.shape[0] - 1
    for i in range(n):
        for p in range(jp[i], jp[i + 1]):
            k = ji[p]
            v = jx[p]
            for q in range(tp[k], tp[k + 1]):
                work[ti[q]] += v * tx[q]
        for s in range(ap[i], ap[i + 1]):
            j = ai[s]
            out[s] = work[j]
            work[j] = 0.0
