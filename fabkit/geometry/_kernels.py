"""Compiled kernels of the straightest-geodesic walk (optional numba engine), and the
closest point on a triangle for :mod:`fabkit.geometry.locate`.

The functions ``_walk_kernel`` and ``_frame_kernel`` are plain Python written in
the subset numba compiles; :func:`numba_walk_kernel` / :func:`numba_frame_kernel`
return their jitted versions (:func:`fabkit._util.jit.njit_or_none`: compiled once per
process, cached on disk), or None when numba is not installed, in which case
:mod:`fabkit.geometry.geodesic_walk` runs its vectorised numpy walk.
They follow exactly the rules and tie-breaking of that walk (tested to give the
same samples); see :mod:`fabkit.geometry.geodesics` for the method.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from fabkit._util.jit import njit_or_none
from fabkit._util.stop import POLL, STOP, STOPPED, with_stop

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.geodesic_frames import GeodesicFrames

__all__ = ["numba_closest_kernel", "numba_crossings_kernel", "numba_frame_kernel",
           "numba_grid_kernel", "numba_nearest_kernel", "numba_points_kernel",
           "numba_walk_kernel", "run_walk_kernel"]

def numba_walk_kernel() -> Any:
    """The jitted walk kernel, or None when numba is not installed."""
    return njit_or_none(_walk_kernel)


def run_walk_kernel(kernel: Any, fr: GeodesicFrames, face: NDArray[np.int64],
                   p2: NDArray[np.float64], d2: NDArray[np.float64], excl: NDArray[np.int64],
                   lens: NDArray[np.float64], vtol: float, max_steps: int
                   ) -> tuple[tuple[NDArray[Any], ...], NDArray[np.int64], NDArray[np.int64]]:
    """Run :func:`_walk_kernel`, growing the record buffer until the walk fits."""
    n = len(face)
    est = 8 + 3.0 * lens / max(fr.L_mean, 1e-300)
    cap = int(min(np.minimum(est, max_steps + 2).sum(), n * (max_steps + 2)))
    cap = max(cap, 2 * n)
    while True:
        ray = np.empty(cap, np.int64)
        fo = np.empty(cap, np.int64)
        fi = np.empty(cap, np.int64)
        w = np.empty((cap, 3))
        do = np.empty((cap, 2))
        di = np.empty((cap, 2))
        stopped = np.zeros(n, np.int64)
        vev = np.zeros(n, np.int64)
        cnt = kernel(fr.step, fr.P, fr.U, fr.L, fr.twin, fr.rot, fr.bary_coef, fr.corner_start,
                     fr.corner_angle, fr.fan_start, fr.fan_corner, fr.fan_ptr, fr.theta,
                     fr.corner_vertex, np.ascontiguousarray(face), np.ascontiguousarray(p2),
                     np.ascontiguousarray(d2), np.ascontiguousarray(excl), lens, vtol, max_steps,
                     ray, fo, w, do, fi, di, stopped, vev, STOP)
        if cnt == -2:  # a SIGTERM asked the run to stop (fabkit._util.stop)
            raise KeyboardInterrupt
        if cnt >= 0:
            return (ray[:cnt], fo[:cnt], w[:cnt], do[:cnt], fi[:cnt], di[:cnt]), stopped, vev
        cap *= 2


def _walk_kernel(S: Any, P: Any, U: Any, L: Any, twin: Any, rot: Any, bc: Any,
                 corner_start: Any, corner_angle: Any, fan_start: Any, fan_corner: Any,
                 fan_ptr: Any, theta: Any, corner_vertex: Any, face0: Any, p0: Any, d0: Any,
                 ex0: Any, lens: Any, vtol: float, max_steps: int, o_ray: Any, o_fo: Any,
                 o_w: Any, o_do: Any, o_fi: Any, o_di: Any, stopped: Any, vev: Any,
                 stop: Any) -> int:
    """The walk of :func:`_walk`, one ray after another (compiled by numba).

    Same rules, same tie-breaking; writes ray-major records and returns their
    count, or -1 when the buffers are too small, or -2 when ``stop[0]`` (the stop flag
    :data:`fabkit._util.stop.STOP`, polled at each ray and every 4096 steps) was set.
    """
    cap = o_ray.shape[0]
    cnt = 0
    for r in range(face0.shape[0]):
        f = face0[r]
        px, py = p0[r, 0], p0[r, 1]
        dx, dy = d0[r, 0], d0[r, 1]
        ex = ex0[r]
        rem = lens[r]
        # record: start sample
        if cnt >= cap:
            return -1
        w2 = py / bc[f, 2]
        w1 = (px - bc[f, 1] * w2) / bc[f, 0]
        o_ray[cnt] = r
        o_fo[cnt] = f
        o_fi[cnt] = f
        o_w[cnt, 0], o_w[cnt, 1], o_w[cnt, 2] = 1.0 - w1 - w2, w1, w2
        o_do[cnt, 0], o_do[cnt, 1] = dx, dy
        o_di[cnt, 0], o_di[cnt, 1] = dx, dy
        cnt += 1
        step = 0
        while True:
            if (step & 4095) == 0 and stop[0] != 0:
                return -2
            if cnt >= cap:
                return -1
            o_ray[cnt] = r
            o_fi[cnt] = f
            o_di[cnt, 0], o_di[cnt, 1] = dx, dy
            if step >= max_steps:
                stopped[r] = 2
                w2 = py / bc[f, 2]
                w1 = (px - bc[f, 1] * w2) / bc[f, 0]
                o_fo[cnt] = f
                o_w[cnt, 0], o_w[cnt, 1], o_w[cnt, 2] = 1.0 - w1 - w2, w1, w2
                o_do[cnt, 0], o_do[cnt, 1] = dx, dy
                cnt += 1
                break
            best = np.inf
            k = -1
            for e in range(3):
                if (ex >> e) & 1:
                    continue
                den = S[f, e] * dx + S[f, 3 + e] * dy
                if den > 0.0:
                    num = S[f, 6 + e] - (S[f, e] * px + S[f, 3 + e] * py)
                    t = (num if num > 0.0 else 0.0) / den
                    if t < best:
                        best = t
                        k = e
            if k < 0:  # no admissible exit by rounding: run to the corner farthest ahead
                amax = -np.inf
                for e in range(3):
                    a = (P[3 * f + e, 0] - px) * dx + (P[3 * f + e, 1] - py) * dy
                    if a > amax:
                        amax = a
                        k = e
                best = amax if amax > 0.0 else 0.0
            h = 3 * f + k
            if best >= rem:
                qx, qy = px + rem * dx, py + rem * dy
                w2 = qy / bc[f, 2]
                w1 = (qx - bc[f, 1] * w2) / bc[f, 0]
                o_fo[cnt] = f
                o_w[cnt, 0], o_w[cnt, 1], o_w[cnt, 2] = 1.0 - w1 - w2, w1, w2
                o_do[cnt, 0], o_do[cnt, 1] = dx, dy
                cnt += 1
                break
            qx, qy = px + best * dx, py + best * dy
            sp = ((qx - P[h, 0]) * U[h, 0] + (qy - P[h, 1]) * U[h, 1]) / L[h]
            sp = min(max(sp, 0.0), 1.0)
            rem -= best
            if sp <= vtol or sp >= 1.0 - vtol:
                c = h if sp <= vtol else 3 * f + (k + 1) % 3
                if np.isnan(corner_start[c]):  # boundary vertex: stop
                    stopped[r] = 1
                    o_fo[cnt] = f
                    o_w[cnt, 0], o_w[cnt, 1], o_w[cnt, 2] = 0.0, 0.0, 0.0
                    o_w[cnt, c % 3] = 1.0
                    o_do[cnt, 0], o_do[cnt, 1] = dx, dy
                    cnt += 1
                    break
                # Polthier-Schmies: half the total angle on each side
                ux, uy = U[c, 0], U[c, 1]
                phi = np.arctan2(-(ux * dy - uy * dx), -(ux * dx + uy * dy))
                phi = min(max(phi, 0.0), corner_angle[c])
                v = corner_vertex[c]
                th = theta[v]
                lo, hi = fan_ptr[v], fan_ptr[v + 1] - 1
                base = fan_start[lo]
                target = corner_start[c] + phi + 0.5 * th
                rel = (target - base) % th
                key = base + rel
                idx = lo
                while idx < hi and fan_start[idx + 1] <= key:
                    idx += 1
                cn = fan_corner[idx]
                beta = min(max(key - fan_start[idx], 0.0), corner_angle[cn])
                cb, sb = np.cos(beta), np.sin(beta)
                ux, uy = U[cn, 0], U[cn, 1]
                dx, dy = ux * cb - uy * sb, ux * sb + uy * cb
                f = cn // 3
                cc = cn % 3
                px, py = P[cn, 0], P[cn, 1]
                ex = (1 << cc) | (1 << ((cc + 2) % 3))
                vev[r] += 1
                o_fo[cnt] = f
                o_w[cnt, 0], o_w[cnt, 1], o_w[cnt, 2] = 0.0, 0.0, 0.0
                o_w[cnt, cc] = 1.0
                o_do[cnt, 0], o_do[cnt, 1] = dx, dy
                cnt += 1
            else:
                g = twin[h]
                if g < 0:  # boundary edge: stop on it
                    stopped[r] = 1
                    o_fo[cnt] = f
                    o_w[cnt, 0], o_w[cnt, 1], o_w[cnt, 2] = 0.0, 0.0, 0.0
                    o_w[cnt, k] = 1.0 - sp
                    o_w[cnt, (k + 1) % 3] = sp
                    o_do[cnt, 0], o_do[cnt, 1] = dx, dy
                    cnt += 1
                    break
                lg = (1.0 - sp) * L[g]
                px, py = P[g, 0] + lg * U[g, 0], P[g, 1] + lg * U[g, 1]
                cs, sn = rot[h, 0], rot[h, 1]
                dx, dy = cs * dx - sn * dy, sn * dx + cs * dy
                f = g // 3
                j = g % 3
                ex = 1 << j
                o_fo[cnt] = f
                o_w[cnt, 0], o_w[cnt, 1], o_w[cnt, 2] = 0.0, 0.0, 0.0
                o_w[cnt, j] = sp
                o_w[cnt, (j + 1) % 3] = 1.0 - sp
                o_do[cnt, 0], o_do[cnt, 1] = dx, dy
                cnt += 1
            step += 1
    return cnt


def numba_frame_kernel() -> Any:
    """The jitted Darboux-frame kernel, or None when numba is not installed."""
    return njit_or_none(_frame_kernel)


def _frame_kernel(fo: Any, w: Any, do: Any, fi: Any, di: Any, X: Any, Y: Any, V: Any, F: Any,
                  VN: Any, FN: Any, smooth: bool, pts: Any, tan: Any, nrm: Any,
                  stop: Any) -> int:
    """:func:`_darboux` as one compiled loop over samples (same formulas); returns the
    sample count, or ``STOPPED`` when the stop flag ``stop[0]`` was set (polled every
    ``POLL`` samples)."""
    for i in range(fo.shape[0]):
        if (i % POLL) == 0 and stop[0] != 0:
            return STOPPED
        f = fo[i]
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        for j in range(3):
            pts[i, j] = w[i, 0] * V[a, j] + w[i, 1] * V[b, j] + w[i, 2] * V[c, j]
        g = fi[i]
        if not smooth:
            for j in range(3):
                tan[i, j] = do[i, 0] * X[f, j] + do[i, 1] * Y[f, j]
                nrm[i, j] = FN[f, j]
            continue
        nn = 0.0
        for j in range(3):
            nrm[i, j] = w[i, 0] * VN[a, j] + w[i, 1] * VN[b, j] + w[i, 2] * VN[c, j]
            nn += nrm[i, j] * nrm[i, j]
        nn = np.sqrt(nn)
        dot = 0.0
        for j in range(3):
            nrm[i, j] /= nn
            tan[i, j] = (do[i, 0] * X[f, j] + do[i, 1] * Y[f, j]
                         + di[i, 0] * X[g, j] + di[i, 1] * Y[g, j])
            dot += tan[i, j] * nrm[i, j]
        ln = 0.0
        for j in range(3):
            tan[i, j] -= dot * nrm[i, j]
            ln += tan[i, j] * tan[i, j]
        ln = np.sqrt(ln)
        if ln < 1e-12:  # a reversal (cannot happen for geodesics); fall back
            ln = 0.0
            for j in range(3):
                tan[i, j] = do[i, 0] * X[f, j] + do[i, 1] * Y[f, j]
                ln += tan[i, j] * tan[i, j]
            ln = np.sqrt(ln)
        for j in range(3):
            tan[i, j] /= ln
    return fo.shape[0]


def _closest_on_triangle(tri: Any, f: int, px: float, py: float, pz: float,
                         ) -> tuple[float, float, float]:
    """Closest point on triangle ``tri[f]`` to ``(px, py, pz)`` (Ericson, *Real-Time
    Collision Detection*, 5.1.5: Voronoi regions of the corners, edges and face). Shared
    by the compiled kernels (:func:`numba_closest_kernel` binds its jitted version)."""
    ax, ay, az = tri[f, 0, 0], tri[f, 0, 1], tri[f, 0, 2]
    abx, aby, abz = tri[f, 1, 0] - ax, tri[f, 1, 1] - ay, tri[f, 1, 2] - az
    acx, acy, acz = tri[f, 2, 0] - ax, tri[f, 2, 1] - ay, tri[f, 2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    # the answer as a + v * ab + w * ac
    if d1 <= 0.0 and d2 <= 0.0:
        v, w = 0.0, 0.0
    else:
        bpx, bpy, bpz = apx - abx, apy - aby, apz - abz
        d3 = abx * bpx + aby * bpy + abz * bpz
        d4 = acx * bpx + acy * bpy + acz * bpz
        if d3 >= 0.0 and d4 <= d3:
            v, w = 1.0, 0.0
        else:
            vc = d1 * d4 - d3 * d2
            if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
                v, w = d1 / (d1 - d3), 0.0
            else:
                cpx, cpy, cpz = apx - acx, apy - acy, apz - acz
                d5 = abx * cpx + aby * cpy + abz * cpz
                d6 = acx * cpx + acy * cpy + acz * cpz
                if d6 >= 0.0 and d5 <= d6:
                    v, w = 0.0, 1.0
                else:
                    vb = d5 * d2 - d1 * d6
                    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
                        v, w = 0.0, d2 / (d2 - d6)
                    else:
                        va = d3 * d6 - d5 * d4
                        if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
                            w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
                            v = 1.0 - w  # on edge bc: b + w (c - b)
                        else:
                            den = 1.0 / (va + vb + vc)
                            v, w = vb * den, vc * den
    qx = ax + v * abx + w * acx
    qy = ay + v * aby + w * acy
    qz = az + v * abz + w * acz
    return qx, qy, qz


_CLOSEST_PY = _closest_on_triangle


def _bind_closest() -> bool:
    """Put the jitted :func:`_closest_on_triangle` under its name, where the kernels that
    call it look it up when numba compiles them; False without numba."""
    fn = njit_or_none(_CLOSEST_PY)
    if fn is None:
        return False
    globals()["_closest_on_triangle"] = fn
    return True


def numba_closest_kernel() -> Any:
    """The jitted closest-point-on-triangle kernel, or None when numba is not installed."""
    return njit_or_none(_closest_kernel) if _bind_closest() else None


def _closest_kernel(tri: Any, fid: Any, pts: Any, out: Any, dist: Any, stop: Any) -> int:
    """Closest point on triangle ``tri[fid[i]]`` to ``pts[i]`` (Ericson, *Real-Time
    Collision Detection*, 5.1.5: Voronoi regions of the corners, edges and face), and
    its distance; one compiled loop over the pairs. Returns the pair count, or
    ``STOPPED`` when the stop flag ``stop[0]`` was set (polled every ``POLL`` pairs)."""
    for i in range(fid.shape[0]):
        if (i % POLL) == 0 and stop[0] != 0:
            return STOPPED
        px, py, pz = pts[i, 0], pts[i, 1], pts[i, 2]
        qx, qy, qz = _closest_on_triangle(tri, fid[i], px, py, pz)
        out[i, 0], out[i, 1], out[i, 2] = qx, qy, qz
        dist[i] = np.sqrt((qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2)
    return fid.shape[0]


def numba_points_kernel() -> Any:
    """The jitted kernel for xyz of samples given as face + barycentrics, or None."""
    return njit_or_none(_points_kernel)


def _points_kernel(fo: Any, w: Any, V: Any, F: Any, pts: Any, stop: Any) -> int:
    """``pts[i] = sum_k w[i, k] V[F[fo[i], k]]`` (the formula of the frame kernel);
    returns the sample count, or ``STOPPED`` when ``stop[0]`` was set (polled every
    ``POLL`` samples)."""
    for i in range(fo.shape[0]):
        if (i % POLL) == 0 and stop[0] != 0:
            return STOPPED
        f = fo[i]
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        for j in range(3):
            pts[i, j] = w[i, 0] * V[a, j] + w[i, 1] * V[b, j] + w[i, 2] * V[c, j]
    return fo.shape[0]


def numba_grid_kernel() -> Any:
    """The jitted closest-face search over a uniform grid of face boxes, or None."""
    return njit_or_none(_grid_kernel) if _bind_closest() else None


def _grid_kernel(tri: Any, lo: Any, h: float, dims: Any, cstart: Any, cface: Any,
                 slack: float, max_ring: int, pts: Any, out: Any, dist: Any, face: Any,
                 stop: Any) -> int:
    """Closest point on the mesh of every point, exact, with a uniform grid of cells.

    Cell ``(ix, iy, iz)`` (side ``h`` from ``lo``, ``dims`` cells per axis) lists in
    ``cface[cstart[c]:cstart[c + 1]]`` the faces whose bounding boxes meet it. From the
    point's cell (clamped into the grid) the cells are visited ring by ring (Chebyshev
    distance ``r``); a cell farther from the point than the best distance so far is
    skipped, and the search ends when every cell beyond ring ``r`` is farther than it
    (or none is left). A point not settled within ``max_ring`` rings (far from the
    surface) gets face ``-1``, for the caller's search. Per face the closest point is
    :func:`_closest_kernel`'s, with the same arithmetic; of equal distances the lowest
    face id wins. ``slack`` absorbs
    the rounding of the cell bounds. Returns the point count, or ``STOPPED``.
    """
    nx, ny, nz = dims[0], dims[1], dims[2]
    for i in range(pts.shape[0]):
        if (i % POLL) == 0 and stop[0] != 0:
            return STOPPED
        px, py, pz = pts[i, 0], pts[i, 1], pts[i, 2]
        cx = min(max(int(np.floor((px - lo[0]) / h)), 0), nx - 1)
        cy = min(max(int(np.floor((py - lo[1]) / h)), 0), ny - 1)
        cz = min(max(int(np.floor((pz - lo[2]) / h)), 0), nz - 1)
        best = np.inf
        bf = -1
        bx, by, bz = 0.0, 0.0, 0.0
        r = 0
        while True:
            for iz in range(max(cz - r, 0), min(cz + r, nz - 1) + 1):
                for iy in range(max(cy - r, 0), min(cy + r, ny - 1) + 1):
                    for ix in range(max(cx - r, 0), min(cx + r, nx - 1) + 1):
                        if max(abs(ix - cx), abs(iy - cy), abs(iz - cz)) != r:
                            continue
                        x0, y0, z0 = lo[0] + ix * h, lo[1] + iy * h, lo[2] + iz * h
                        ex = max(x0 - px, 0.0, px - (x0 + h))
                        ey = max(y0 - py, 0.0, py - (y0 + h))
                        ez = max(z0 - pz, 0.0, pz - (z0 + h))
                        if np.sqrt(ex * ex + ey * ey + ez * ez) > best + slack:
                            continue
                        c = (iz * ny + iy) * nx + ix
                        for e in range(cstart[c], cstart[c + 1]):
                            f = cface[e]
                            qx, qy, qz = _closest_on_triangle(tri, f, px, py, pz)
                            d = np.sqrt((qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2)
                            if d < best or (d == best and f < bf):
                                best, bf, bx, by, bz = d, f, qx, qy, qz
            # every cell beyond ring r is at least this far from the point
            bound = np.inf
            if cx - r > 0:
                bound = min(bound, px - (lo[0] + (cx - r) * h))
            if cx + r + 1 < nx:
                bound = min(bound, lo[0] + (cx + r + 1) * h - px)
            if cy - r > 0:
                bound = min(bound, py - (lo[1] + (cy - r) * h))
            if cy + r + 1 < ny:
                bound = min(bound, lo[1] + (cy + r + 1) * h - py)
            if cz - r > 0:
                bound = min(bound, pz - (lo[2] + (cz - r) * h))
            if cz + r + 1 < nz:
                bound = min(bound, lo[2] + (cz + r + 1) * h - pz)
            if bound == np.inf or bound > best + slack:
                break
            if r >= max_ring:
                bf = -1
                break
            r += 1
        out[i, 0], out[i, 1], out[i, 2] = bx, by, bz
        dist[i] = best
        face[i] = bf
    return pts.shape[0]


def numba_crossings_kernel() -> Any:
    """The jitted search of closest plane crossings along polylines, or None."""
    return njit_or_none(_crossings_kernel)


def _crossings_kernel(Ea: Any, t: Any, Eb: Any, seam_a: Any, axis: Any, radius: Any,
                      gstart: Any, order: Any, key: Any, best_g: Any, stop: Any) -> int:
    """For each point ``Ea[i]`` of seam ``s = seam_a[i]``: the segment ``g`` (joining
    ``Eb[g]`` and ``Eb[g + 1]``) of that seam whose crossing with the plane through
    ``Ea[i]`` normal to ``t[i]`` is closest to it; ``best_g[i] = -1`` where none
    crosses within the window.

    The seam's segments are ``order[gstart[s]:gstart[s + 1]]``, sorted by ``key``, the
    coordinate ``axis[s]`` of their midpoints; only those whose key is within
    ``radius[s]`` (the reach plus the longest half segment, with a margin) of the
    point's can cross within the reach, and they are scanned. Distances with the
    arithmetic of ``evaluation._crossings`` (the plane's signed distances of the two
    ends, the crossing by linear interpolation); of equal distances the lowest ``g``
    wins. Returns the point count, or ``STOPPED``.
    """
    for i in range(Ea.shape[0]):
        if (i % POLL) == 0 and stop[0] != 0:
            return STOPPED
        s = seam_a[i]
        lo, hi = gstart[s], gstart[s + 1]
        best_g[i] = -1
        if lo == hi:
            continue
        px, py, pz = Ea[i, 0], Ea[i, 1], Ea[i, 2]
        tx, ty, tz = t[i, 0], t[i, 1], t[i, 2]
        c = Ea[i, axis[s]]
        r = radius[s]
        a, b = lo, hi
        while a < b:  # the first key >= c - r
            m = (a + b) // 2
            if key[m] < c - r:
                a = m + 1
            else:
                b = m
        best = np.inf
        bg = -1
        e = a
        while e < hi and key[e] <= c + r:
            g = order[e]
            bx, by, bz = Eb[g, 0] - px, Eb[g, 1] - py, Eb[g, 2] - pz
            ex, ey, ez = Eb[g + 1, 0] - px, Eb[g + 1, 1] - py, Eb[g + 1, 2] - pz
            s1 = bx * tx + by * ty + bz * tz
            s2 = ex * tx + ey * ty + ez * tz
            if s1 * s2 <= 0.0 and s1 != s2:
                lam = s1 / (s1 - s2)
                dx = bx + lam * (Eb[g + 1, 0] - Eb[g, 0])
                dy = by + lam * (Eb[g + 1, 1] - Eb[g, 1])
                dz = bz + lam * (Eb[g + 1, 2] - Eb[g, 2])
                d = np.sqrt(dx * dx + dy * dy + dz * dz)
                if d < best or (d == best and g < bg):
                    best, bg = d, g
            e += 1
        best_g[i] = bg
    return Ea.shape[0]


def numba_nearest_kernel() -> Any:
    """The jitted nearest-point search along sorted point sets, or None."""
    return njit_or_none(_nearest_kernel)


def _nearest_kernel(P: Any, axis: Any, pstart: Any, order: Any, key: Any, Q: Any,
                    owner: Any, near: Any, stop: Any) -> int:
    """For each query point ``Q[i]``: the nearest point of set ``s = owner[i]``.

    Set ``s`` is ``P[order[pstart[s]:pstart[s + 1]]]``, sorted by ``key``, its points'
    coordinate ``axis[s]``. From the query's place in that order the scan goes both
    ways and stops on each side where the key alone is farther than the best distance
    so far (a lower bound of the distance), so the answer is exact; of equidistant
    points the lowest index into ``P`` wins. ``near[i]`` is an index into ``P``.
    Returns the query count, or ``STOPPED``.
    """
    for i in range(Q.shape[0]):
        if (i % POLL) == 0 and stop[0] != 0:
            return STOPPED
        s = owner[i]
        lo, hi = pstart[s], pstart[s + 1]
        qx, qy, qz = Q[i, 0], Q[i, 1], Q[i, 2]
        c = Q[i, axis[s]]
        a, b = lo, hi
        while a < b:  # the first key >= c
            m = (a + b) // 2
            if key[m] < c:
                a = m + 1
            else:
                b = m
        best = np.inf
        bj = -1
        e = a
        while e < hi and key[e] - c <= best:
            g = order[e]
            dx, dy, dz = P[g, 0] - qx, P[g, 1] - qy, P[g, 2] - qz
            d = np.sqrt(dx * dx + dy * dy + dz * dz)
            if d < best or (d == best and g < bj):
                best, bj = d, g
            e += 1
        e = a - 1
        while e >= lo and c - key[e] <= best:
            g = order[e]
            dx, dy, dz = P[g, 0] - qx, P[g, 1] - qy, P[g, 2] - qz
            d = np.sqrt(dx * dx + dy * dy + dz * dz)
            if d < best or (d == best and g < bj):
                best, bj = d, g
            e -= 1
        near[i] = bj
    return Q.shape[0]


# The loaders hand the kernels out with the stop flag bound: a SIGTERM (or a batch
# job's timeout) makes a running loop return and the call raise KeyboardInterrupt.
numba_frame_kernel = with_stop(numba_frame_kernel)  # type: ignore[assignment]
numba_closest_kernel = with_stop(numba_closest_kernel)  # type: ignore[assignment]
numba_points_kernel = with_stop(numba_points_kernel)  # type: ignore[assignment]
numba_grid_kernel = with_stop(numba_grid_kernel)  # type: ignore[assignment]
numba_nearest_kernel = with_stop(numba_nearest_kernel)  # type: ignore[assignment]
numba_crossings_kernel = with_stop(numba_crossings_kernel)  # type: ignore[assignment]
