"""The vectorised numpy engine of the straightest-geodesic walk: one loop over steps
advances every active ray together (exit edge, unfolding into the neighbour, the θ/2 rule
at vertices). The compiled engine (:mod:`fabkit.geometry._kernels`) follows the same rules
and tie-breaking.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from fabkit.geometry.geodesic_frames import GeodesicFrames

__all__ = []


class _Walk:
    """Raw records of a batch walk (see :func:`_walk`)."""

    def __init__(self) -> None:
        # edge crossings: ray, step, half-edge crossed, edge parameter, outgoing dir (2D)
        self.cross: list[tuple[Any, ...]] = []
        # full records: ray, step, face_out, bary (3), dout (2), face_in, din (2)
        self.full: list[tuple[NDArray[Any], ...]] = []
        self.stopped: NDArray[np.int64] = np.zeros(0, np.int64)
        self.vertex_events: NDArray[np.int64] = np.zeros(0, np.int64)


def _walk(fr: GeodesicFrames, face: NDArray[np.int64], p2: NDArray[np.float64],
          d2: NDArray[np.float64], excl: NDArray[np.int64], lens: NDArray[np.float64],
          vtol: float, max_steps: int) -> _Walk:
    """Advance all rays together, one face step per iteration."""
    n = len(face)
    W = _Walk()
    W.stopped = np.zeros(n, np.int64)  # 0 length, 1 boundary, 2 max_steps
    W.vertex_events = np.zeros(n, np.int64)
    ids = np.arange(n)
    W.full.append((ids.copy(), np.full(n, -1), face.copy(), fr.bary(face, p2), d2.copy(),
                   face.copy(), d2.copy()))
    f = face.copy()
    px, py = p2[:, 0].copy(), p2[:, 1].copy()
    dx, dy = d2[:, 0].copy(), d2[:, 1].copy()
    rem = lens.copy()
    ex = excl.copy()
    act = ids.copy()
    S, twin, P, HE = fr.step, fr.twin, fr.P, fr.he
    EXM = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1 == 1  # excluded-edge masks
    ar = np.arange(n)
    step = 0
    inf = np.inf
    while act.size:
        if step >= max_steps:
            W.stopped[act] = 2
            q = np.stack([px, py], 1)
            d = np.stack([dx, dy], 1)
            W.full.append((act, np.full(act.size, step), f, fr.bary(f, q), d, f, d))
            break
        G = S[f]
        nx, ny = G[:, 0:3], G[:, 3:6]
        den = nx * dx[:, None]
        den += ny * dy[:, None]
        num = G[:, 6:9] - nx * px[:, None]
        num -= ny * py[:, None]
        bad = EXM[ex]
        bad |= den <= 0.0
        np.maximum(num, 0.0, out=num)
        den[bad] = 1.0
        num /= den
        num[bad] = inf
        k = num.argmin(axis=1)
        tk = num[ar, k]
        stuck = tk == inf
        if stuck.any():  # rounding left no exit: run to the nearest corner ahead
            k, tk = _unstick(fr, f, px, py, dx, dy, k, tk, stuck)
        h = 3 * f + k
        Hh = HE[h]
        # exit point, its parameter along the exit edge, and the state across it
        s = ((px + tk * dx - Hh[:, 0]) * Hh[:, 2] + (py + tk * dy - Hh[:, 1]) * Hh[:, 3]) \
            / Hh[:, 4]
        np.clip(s, 0.0, 1.0, out=s)
        g_h = twin[h]
        Hg = HE[g_h]  # -1 (boundary) reads the last row: those rays are handled below
        lg = (1.0 - s) * Hg[:, 4]
        npx = Hg[:, 0] + lg * Hg[:, 2]
        npy = Hg[:, 1] + lg * Hg[:, 3]
        ndx = Hh[:, 5] * dx - Hh[:, 6] * dy
        ndy = Hh[:, 6] * dx + Hh[:, 5] * dy
        done = tk >= rem
        atv = (s <= vtol) | (s >= 1.0 - vtol)
        bnd = g_h < 0
        special = done | atv | bnd
        rem = rem - tk
        if not special.any():  # the common step: every ray crosses an edge
            W.cross.append((act, step, h, s, ndx, ndy))
            f, px, py, dx, dy = g_h // 3, npx, npy, ndx, ndy
            ex = np.left_shift(1, g_h % 3)
            step += 1
            continue
        cross = ~special
        atv &= ~done
        bnd &= ~(done | atv)
        keep = cross.copy()
        if cross.any():
            W.cross.append((act[cross], step, h[cross], s[cross], ndx[cross], ndy[cross]))
        if done.any():
            r = np.nonzero(done)[0]
            rr = rem[r] + tk[r]
            q = np.stack([px[r] + rr * dx[r], py[r] + rr * dy[r]], 1)
            d = np.stack([dx[r], dy[r]], 1)
            W.full.append((act[r], np.full(r.size, step), f[r], fr.bary(f[r], q), d, f[r], d))
        if bnd.any():
            r = np.nonzero(bnd)[0]
            W.stopped[act[r]] = 1
            w = np.zeros((r.size, 3))
            kr = k[r]
            w[np.arange(r.size), kr] = 1.0 - s[r]
            w[np.arange(r.size), (kr + 1) % 3] = s[r]
            d = np.stack([dx[r], dy[r]], 1)
            W.full.append((act[r], np.full(r.size, step), f[r], w, d, f[r], d))
        nf = np.where(cross, g_h // 3, f)
        nex = np.where(cross, np.left_shift(1, g_h % 3), ex)
        npx = np.where(cross, npx, px)
        npy = np.where(cross, npy, py)
        ndx = np.where(cross, ndx, dx)
        ndy = np.where(cross, ndy, dy)
        if atv.any():
            r = np.nonzero(atv)[0]
            corner = np.where(s[r] <= vtol, h[r], 3 * f[r] + (k[r] + 1) % 3)
            dnew, fnew, ok_v = _vertex_rule(fr, corner, dx[r], dy[r])
            rb = r[~ok_v]
            if rb.size:  # boundary (or non-manifold) vertex: stop there
                W.stopped[act[rb]] = 1
                cb = corner[~ok_v]
                w = np.zeros((rb.size, 3))
                w[np.arange(rb.size), cb % 3] = 1.0
                d = np.stack([dx[rb], dy[rb]], 1)
                W.full.append((act[rb], np.full(rb.size, step), f[rb], w, d, f[rb], d))
            rg = r[ok_v]
            if rg.size:
                c_new = fnew[ok_v]
                fo = c_new // 3
                cc = c_new % 3
                w = np.zeros((rg.size, 3))
                w[np.arange(rg.size), cc] = 1.0
                dn = dnew[ok_v]
                W.full.append((act[rg], np.full(rg.size, step), fo, w, dn, f[rg],
                               np.stack([dx[rg], dy[rg]], 1)))
                W.vertex_events[act[rg]] += 1
                nf[rg] = fo
                Pc = P[c_new]
                npx[rg], npy[rg] = Pc[:, 0], Pc[:, 1]
                ndx[rg], ndy[rg] = dn[:, 0], dn[:, 1]
                nex[rg] = (1 << cc) | (1 << ((cc + 2) % 3))
                keep[rg] = True
        f, px, py, dx, dy, ex = nf, npx, npy, ndx, ndy, nex
        if not keep.all():
            act, f, px, py, dx, dy, rem, ex = (a[keep] for a in (act, f, px, py, dx, dy, rem, ex))
            ar = np.arange(act.size)
        step += 1
    return W


def _unstick(fr: GeodesicFrames, f: NDArray[np.int64], px: NDArray[np.float64],
             py: NDArray[np.float64], dx: NDArray[np.float64], dy: NDArray[np.float64],
             k: NDArray[np.int64], tk: NDArray[np.float64], stuck: NDArray[np.bool_]
             ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """For rays with no admissible exit (direction along an edge by rounding): run to
    the corner farthest ahead, as an exit at the start of the edge leaving it."""
    r = np.nonzero(stuck)[0]
    Pc = fr.P.reshape(-1, 3, 2)[f[r]]
    ahead = (Pc[:, :, 0] - px[r, None]) * dx[r, None] + (Pc[:, :, 1] - py[r, None]) * dy[r, None]
    c = np.argmax(ahead, axis=1)
    k = k.copy()
    tk = tk.copy()
    k[r] = c
    tk[r] = np.maximum(ahead[np.arange(r.size), c], 0.0)
    return k, tk


def _vertex_rule(fr: GeodesicFrames, corner: NDArray[np.int64], dx: NDArray[np.float64],
                 dy: NDArray[np.float64]
                 ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
    """Polthier–Schmies: leave vertex so that both sides get half the total angle.

    ``corner`` is the corner (half-edge id) of the current face where the ray
    arrives with direction (dx, dy). Returns the outgoing 2D direction, the
    outgoing corner id and a mask of rays at interior vertices (others stop).
    """
    ok = ~np.isnan(fr.corner_start[corner])
    dnew = np.zeros((corner.size, 2))
    cnew = corner.copy()
    if ok.any():
        c = corner[ok]
        back = -np.stack([dx[ok], dy[ok]], 1)
        a_in = fr.fan_angle(c, back)
        v = fr.corner_vertex[c]
        cc, d = fr.wedge_at(v, a_in + 0.5 * fr.theta[v])
        dnew[ok] = d
        cnew[ok] = cc
    return dnew, cnew, ok


Records = tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64],
                NDArray[np.int64], NDArray[np.float64]]


def _records(fr: GeodesicFrames, W: _Walk) -> Records:
    """Samples of all rays, ray-major in walk order: ray, face_out, bary, dout, face_in, din."""
    parts: list[list[NDArray[Any]]] = [[] for _ in range(8)]
    for rec in W.full:
        ray, st, fo, w, do, fi, di = rec
        for lst, a in zip(parts, (ray, st, fo, w, do, fi, di)):
            lst.append(a)
    if W.cross:
        ray = np.concatenate([c[0] for c in W.cross])
        st = np.repeat(np.array([c[1] for c in W.cross]), [len(c[0]) for c in W.cross])
        h = np.concatenate([c[2] for c in W.cross])
        s = np.concatenate([c[3] for c in W.cross])
        do = np.stack([np.concatenate([c[4] for c in W.cross]),
                       np.concatenate([c[5] for c in W.cross])], 1)
        g = fr.twin[h]
        fo = g // 3
        j = g % 3
        w = np.zeros((len(h), 3))
        ar = np.arange(len(h))
        w[ar, j] = s
        w[ar, (j + 1) % 3] = 1.0 - s
        cs = fr.rot[h]
        di = np.stack([cs[:, 0] * do[:, 0] + cs[:, 1] * do[:, 1],
                       -cs[:, 1] * do[:, 0] + cs[:, 0] * do[:, 1]], 1)
        for lst, a in zip(parts, (ray, st, fo, w, do, h // 3, di)):
            lst.append(a)
    ray, st, fo, w, do, fi, di = (np.concatenate(p) for p in parts[:7])
    order = np.argsort(ray * (int(st.max()) + 2) + st + 1)  # keys are unique
    return ray[order], fo[order], w[order], do[order], fi[order], di[order]

