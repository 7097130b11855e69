"""Supernodal Cholesky of a symmetric positive definite matrix whose sparsity pattern
stays fixed while its values change (compiled).

Two solvers refactor one pattern many times: the normal matrix ``J Jᵀ + εI`` of the
origami design solves (:mod:`fabkit.origami.design_linalg`) keeps its structure
through a drag, the damped normal equations of the developable fit
(:mod:`fabkit.strips.fit`) through a round of Levenberg–Marquardt steps. :class:`SupernodalPattern`
does the symbolic work once for the ordered pattern ``P A Pᵀ`` (the elimination
tree and the column structure of ``L`` by row subtrees, Liu 1990 / Davis, *Direct
Methods for Sparse Linear Systems* §4; the fundamental supernodes — runs of
columns with nested identical structure — and, per supernode, the list of
earlier supernodes that update it) — by default relaxed: the elimination tree
postordered (same fill) and a supernode merged into its parent when the explicit
zeros that adds stay small (:data:`RELAX_COLS`, :data:`RELAX_ZEROS`; on a 32×32
Miura's J Jᵀ 555 supernodes, 392 of them one column wide, become 199, 51 of
width one, for 5 % more stored entries); :meth:`SupernodalPattern.factor` is then a
numeric left-looking supernodal factorisation: each supernode's block (its rows
× its columns, dense, row-major) is assembled from ``A``, updated by the blocks
of its descendants (a dense product ``L_d[rows ≥ f] L_d[rows in s]ᵀ`` through
BLAS for wide ones, scattered by the row map), then factorised (dense Cholesky of
the diagonal block, triangular solve of the rows below in column blocks with a
BLAS product between them). Compared with SuperLU's
LU of the same ordered matrix it does half the arithmetic, no pivoting, keeps one
triangle, and most of its arithmetic is in a few dense blocks.

The kernels are numba-compiled (``fabkit._util.jit``); without numba
:func:`supernodal_kernels` returns None and the caller keeps SuperLU.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from fabkit._util.jit import njit_or_none

__all__ = ["SupernodalFactor", "SupernodalPattern", "ordered_pattern", "supernodal_kernels"]

#: Supernodes at least this wide go through BLAS (dense product, LAPACK Cholesky);
#: narrower ones through plain loops (a BLAS call costs more than their arithmetic).
_WIDE = 8
#: Column block of the triangular solve of a wide supernode's rows below its
#: diagonal block: within a block plain loops, between blocks a BLAS product.
_BLOCK = 16


def supernodal_kernels() -> tuple[Any, Any, Any] | None:
    """The jitted (symbolic, numeric, solve) kernels, or None without numba."""
    ks = (njit_or_none(_symbolic), _fast_kernel(_numeric), njit_or_none(_solve))
    return None if any(k is None for k in ks) else ks  # type: ignore[return-value]


@functools.cache
def _fast_kernel(fn: Any) -> Any:
    """``fn`` (:func:`_numeric`) jitted with reassociation allowed (the dot products of
    its loops vectorise: ~20 % less time on a 32×32 Miura's J Jᵀ) but NaN / inf kept
    meaningful (its pivot tests rely on them); None without numba. (The solve gains
    nothing from it: it is bound by reading ``L``.)"""
    try:
        import numba
    except ImportError:  # optional dependency
        return None
    return numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})(fn)


def _symbolic(ap: NDArray[np.int64], ai: NDArray[np.int64], n: int
              ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:  # pragma: no cover
    """Column structure of the Cholesky factor of the symmetric pattern ``(ap, ai)`` (CSC).

    Returns ``(lp, li)``: column ``j`` of ``L`` has rows ``li[lp[j]:lp[j+1]]``, ascending,
    the first being ``j``. Elimination tree by path compression, then row ``k``'s
    structure is the union of the tree paths from the entries of ``A[:k, k]`` to ``k``.
    """
    parent = np.full(n, -1, np.int64)
    anc = np.full(n, -1, np.int64)
    for k in range(n):
        for p in range(ap[k], ap[k + 1]):
            i = ai[p]
            while i != -1 and i < k:
                inext = anc[i]
                anc[i] = k
                if inext == -1:
                    parent[i] = k
                i = inext
    flag = np.full(n, -1, np.int64)
    cnt = np.ones(n, np.int64)
    for k in range(n):
        flag[k] = k
        for p in range(ap[k], ap[k + 1]):
            i = ai[p]
            while i < k and flag[i] != k:
                flag[i] = k
                cnt[i] += 1
                i = parent[i]
    lp = np.zeros(n + 1, np.int64)
    for j in range(n):
        lp[j + 1] = lp[j] + cnt[j]
    li = np.empty(lp[n], np.int64)
    nxt = lp[:-1].copy()
    for j in range(n):
        li[nxt[j]] = j
        nxt[j] += 1
    flag[:] = -1
    for k in range(n):  # rows in increasing k: each column's rows come out sorted
        flag[k] = k
        for p in range(ap[k], ap[k + 1]):
            i = ai[p]
            while i < k and flag[i] != k:
                flag[i] = k
                li[nxt[i]] = k
                nxt[i] += 1
                i = parent[i]
    return lp, li


def _numeric(ap: NDArray[np.int64], ai: NDArray[np.int64], ax: NDArray[np.float64],
             sf: NDArray[np.int64], rp: NDArray[np.int64], ri: NDArray[np.int64],
             off: NDArray[np.int64], up: NDArray[np.int64], U: NDArray[np.int64],
             lx: NDArray[np.float64], rel: NDArray[np.int64], wide: int,
             block: int) -> int:  # pragma: no cover
    """Left-looking supernodal Cholesky of ``(ap, ai, ax)`` (CSC, full symmetric) into ``lx``.

    Supernode ``s``: columns ``sf[s]:sf[s+1]`` (width ``w``), rows ``ri[rp[s]:rp[s+1]]``
    (``m`` of them, its own columns first), block ``lx[off[s]:off[s] + m·w]`` row-major.
    ``U[up[s]:up[s+1]]`` = ``(d, p1, p2)``: supernode ``d`` updates ``s``, its rows
    ``p1:p2`` fall in ``s``'s columns. ``rel`` (n,) is a work array. Returns −1, or the
    column whose pivot is not positive (the matrix is not numerically SPD).
    """
    ns = sf.shape[0] - 1
    for s in range(ns):
        f = sf[s]
        w = sf[s + 1] - f
        r0 = rp[s]
        m = rp[s + 1] - r0
        o = off[s]
        for i in range(m):
            rel[ri[r0 + i]] = i
        for t in range(o, o + m * w):
            lx[t] = 0.0
        for c in range(w):
            j = f + c
            for p in range(ap[j], ap[j + 1]):
                i = ai[p]
                if i >= j:
                    lx[o + rel[i] * w + c] = ax[p]
        for u in range(up[s], up[s + 1]):
            d, p1, p2 = U[u, 0], U[u, 1], U[u, 2]
            wd = sf[d + 1] - sf[d]
            rd = rp[d]
            md = rp[d + 1] - rd
            od = off[d]
            if wd >= wide and p2 - p1 >= 4:
                Ld = lx[od:od + md * wd].reshape(md, wd)
                C = np.dot(Ld[p1:md], Ld[p1:p2].T)
                for i in range(p1, md):
                    bi = o + rel[ri[rd + i]] * w - f
                    for jj in range(p1, min(i + 1, p2)):
                        lx[bi + ri[rd + jj]] -= C[i - p1, jj - p1]
                continue
            for i in range(p1, md):
                bi = o + rel[ri[rd + i]] * w - f
                a0 = od + i * wd
                for jj in range(p1, min(i + 1, p2)):
                    b0 = od + jj * wd
                    acc = 0.0
                    for k in range(wd):
                        acc += lx[a0 + k] * lx[b0 + k]
                    lx[bi + ri[rd + jj]] -= acc
        if w >= wide:
            B = lx[o:o + m * w].reshape(m, w)
            D = np.empty((w, w))
            for a in range(w):
                if not B[a, a] > 0.0:
                    return f + a
                for b in range(a + 1):
                    D[a, b] = B[a, b]
                    D[b, a] = B[a, b]
            L11 = np.linalg.cholesky(D)  # numba: LinAlgError when D is not SPD
            for a in range(w):
                if not L11[a, a] > 0.0:
                    return f + a
                for b in range(w):
                    B[a, b] = L11[a, b]
            # the rows below: B[w:] ← B[w:] L11⁻ᵀ by column blocks of _BLOCK, each
            # solved row by row, then taken out of the columns after it (BLAS)
            for k0 in range(0, w, block):
                k1 = min(k0 + block, w)
                for a in range(w, m):
                    for c in range(k0, k1):
                        acc = B[a, c]
                        for k in range(k0, c):
                            acc -= B[a, k] * L11[c, k]
                        B[a, c] = acc / L11[c, c]
                if k1 < w and m > w:
                    Xk = np.ascontiguousarray(B[w:, k0:k1])
                    Lk = np.ascontiguousarray(L11[k1:, k0:k1])
                    B[w:, k1:] -= np.dot(Xk, Lk.T)
            continue
        for c in range(w):
            cc = o + c * w
            acc = lx[cc + c]
            for k in range(c):
                acc -= lx[cc + k] * lx[cc + k]
            if not acc > 0.0:
                return f + c
            dcc = math.sqrt(acc)
            lx[cc + c] = dcc
            for i in range(c + 1, m):
                ii = o + i * w
                acc = lx[ii + c]
                for k in range(c):
                    acc -= lx[ii + k] * lx[cc + k]
                lx[ii + c] = acc / dcc
    return -1


def _solve(sf: NDArray[np.int64], rp: NDArray[np.int64], ri: NDArray[np.int64],
           off: NDArray[np.int64], lx: NDArray[np.float64], x: NDArray[np.float64],
           tmp: NDArray[np.float64]) -> None:  # pragma: no cover
    """``x ← (L Lᵀ)⁻¹ x`` in place: forward by supernode (diagonal block, then the rows
    below as dot products), backward (the rows below gathered into ``tmp``, then the
    diagonal block). ``tmp`` has at least the widest supernode's width."""
    ns = sf.shape[0] - 1
    for s in range(ns):
        f = sf[s]
        w = sf[s + 1] - f
        r0 = rp[s]
        m = rp[s + 1] - r0
        o = off[s]
        for c in range(w):
            acc = x[f + c]
            for k in range(c):
                acc -= lx[o + c * w + k] * x[f + k]
            x[f + c] = acc / lx[o + c * w + c]
        for i in range(w, m):
            acc = 0.0
            ii = o + i * w
            for k in range(w):
                acc += lx[ii + k] * x[f + k]
            x[ri[r0 + i]] -= acc
    for s in range(ns - 1, -1, -1):
        f = sf[s]
        w = sf[s + 1] - f
        r0 = rp[s]
        m = rp[s + 1] - r0
        o = off[s]
        for k in range(w):
            tmp[k] = 0.0
        for i in range(w, m):
            xi = x[ri[r0 + i]]
            ii = o + i * w
            for k in range(w):
                tmp[k] += lx[ii + k] * xi
        for c in range(w - 1, -1, -1):
            xc = (x[f + c] - tmp[c]) / lx[o + c * w + c]
            x[f + c] = xc
            for k in range(c):
                tmp[k] += lx[o + c * w + k] * xc


#: Relaxed amalgamation (CHOLMOD's defaults, Ashcraft & Grimes 1989): a supernode
#: merges into its parent (contiguous in the postorder) when the merged one has at
#: most ``RELAX_COLS[0]`` columns, or at most ``RELAX_COLS[k]`` columns and explicit
#: zeros under ``RELAX_ZEROS[k - 1]`` of its stored lower-trapezoid entries, or any
#: width with zeros under ``RELAX_ZEROS[-1]``.
RELAX_COLS = (4, 16, 48)
#: Whether patterns amalgamate by default (False: the fundamental supernodes, the
#: benchmark's reference in the same run).
RELAX = True
RELAX_ZEROS = (0.8, 0.1, 0.05)


def _postorder(parent: NDArray[np.int64]) -> NDArray[np.int64]:
    """A postorder of the forest ``parent`` (−1: a root): children in increasing order,
    each subtree contiguous and ending at its root."""
    n = len(parent)
    kids: list[list[int]] = [[] for _ in range(n)]
    roots: list[int] = []
    for j in range(n):
        (roots if parent[j] < 0 else kids[int(parent[j])]).append(j)
    out = np.empty(n, dtype=np.int64)
    k = 0
    for r in roots:
        stack = [(r, 0)]
        while stack:
            v, i = stack.pop()
            if i < len(kids[v]):
                stack.append((v, i + 1))
                stack.append((kids[v][i], 0))
            else:
                out[k] = v
                k += 1
    return out


def _amalgamate(sf: NDArray[np.int64], rows: list[NDArray[np.int64]]
                ) -> tuple[NDArray[np.int64], list[NDArray[np.int64]]]:
    """Relaxed supernodes from the fundamental ones (columns ``sf``, row lists ``rows``,
    in a postorder): supernode ``j`` joins the (merged) supernode that starts right
    after it when that one holds its parent and the explicit zeros stay within
    :data:`RELAX_COLS` / :data:`RELAX_ZEROS`; the merged rows are the union (``j``'s
    rows below its columns lie in its parent's structure)."""
    ns = len(sf) - 1
    w = np.diff(sf).astype(np.int64)
    m = np.array([len(r) for r in rows], dtype=np.int64)
    owner = np.repeat(np.arange(ns), w)
    par = np.array([owner[r[wj]] if len(r) > wj else -1 for r, wj in zip(rows, w)])
    zeros = np.zeros(ns, dtype=np.int64)
    rep = np.arange(ns)  # the merged supernode (its first member) of each
    head = np.ones(ns, dtype=bool)
    for j in range(ns - 2, -1, -1):
        p = par[j]
        if p < 0 or rep[p] != rep[j + 1]:
            continue
        r = rep[j + 1]
        wn, mn = w[j] + w[r], w[j] + m[r]
        z = zeros[j] + zeros[r] + w[j] * (w[j] + m[r] - m[j])
        frac = z / (wn * (wn + 1) // 2 + wn * (mn - wn))
        c0, c1, c2 = RELAX_COLS
        if not (wn <= c0 or (wn <= c1 and frac < RELAX_ZEROS[0])
                or (wn <= c2 and frac < RELAX_ZEROS[1]) or frac < RELAX_ZEROS[2]):
            continue
        # j becomes the merged supernode's first member
        w[j], m[j], zeros[j] = wn, mn, z
        head[r] = False
        rep[rep == r] = j
    keep = np.nonzero(head)[0]
    out_rows = []
    for a, s0 in enumerate(keep):
        s1 = keep[a + 1] if a + 1 < len(keep) else ns
        if s1 - s0 == 1:
            out_rows.append(rows[s0])
        else:  # the columns of all members and their rows below
            out_rows.append(np.unique(np.concatenate([np.arange(sf[s0], sf[s1]),
                                                      *rows[s0:s1]])))
    return np.concatenate([sf[keep], [sf[-1]]]).astype(np.int64), out_rows


def ordered_pattern(indptr: NDArray[Any], indices: NDArray[Any], q: NDArray[np.int64],
                    fmt: str = "csc") -> tuple[sp.csc_matrix, NDArray[np.int64]]:
    """The structure of ``P A Pᵀ`` for the order ``q`` (row / column ``q[i]`` of ``A``
    goes to ``i``) of an n × n pattern given in ``fmt`` ("csc" or "csr"), as a CSC
    matrix with sorted indices, and for each of its stored entries the index of that
    entry in ``A``'s data (exact: nnz ≪ 2⁵³)."""
    n = len(indptr) - 1
    make = sp.csc_matrix if fmt == "csc" else sp.csr_matrix
    idx = make((np.arange(1, len(indices) + 1, dtype=np.float64), indices, indptr),
               shape=(n, n))
    P = idx[q][:, q].tocsc()
    P.sort_indices()
    return P, P.data.astype(np.int64) - 1


class SupernodalPattern:
    """The symbolic supernodal Cholesky of one symmetric CSC pattern (``n × n``).

    Parameters
    ----------
    indptr, indices : CSC structure of the full (both triangles) symmetric matrix,
        diagonal included, in the elimination order (already permuted).
    kernels : the result of :func:`supernodal_kernels`.
    relax : postorder the elimination tree and amalgamate (:func:`_amalgamate`);
        False: the fundamental supernodes in the given order; None: :data:`RELAX`.
    """

    def __init__(self, indptr: NDArray[Any], indices: NDArray[Any],
                 kernels: tuple[Any, Any, Any], relax: bool | None = None) -> None:
        self.kernels = kernels
        relax = RELAX if relax is None else relax
        ap = np.ascontiguousarray(indptr, dtype=np.int64)
        ai = np.ascontiguousarray(indices, dtype=np.int64)
        n = self.n = len(ap) - 1
        lp, li = kernels[0](ap, ai, n)
        #: ``post[i]``: the column of the given order that is column ``i`` here (a
        #: postorder of the elimination tree: same fill, children just before their
        #: parents, which amalgamation needs); None when the given order is one
        self.post: NDArray[np.int64] | None = None
        self.dmap: NDArray[np.int64] | None = None  # data of the given CSC → here
        if relax:
            cnt = np.diff(lp)
            parent = np.where(cnt > 1, li[np.minimum(lp[:-1] + 1, len(li) - 1)], -1)
            post = _postorder(parent)
            if not np.array_equal(post, np.arange(n)):
                idx = sp.csc_matrix((np.arange(1, len(ai) + 1, dtype=np.float64), ai, ap),
                                    shape=(n, n))
                B = idx[post][:, post].tocsc()
                B.sort_indices()
                self.post, self.dmap = post.astype(np.int64), B.data.astype(np.int64) - 1
                ap = B.indptr.astype(np.int64)
                ai = B.indices.astype(np.int64)
                lp, li = kernels[0](ap, ai, n)
        self.ap, self.ai = ap, ai
        cnt = np.diff(lp)
        # fundamental supernodes: j joins j−1 when it is j−1's parent and their
        # structures nest (|L(:, j−1)| = |L(:, j)| + 1)
        first_below = li[np.minimum(lp[:-1] + 1, len(li) - 1)]
        join = np.zeros(n, dtype=bool)
        join[1:] = (cnt[:-1] > 1) & (first_below[:-1] == np.arange(1, n)) & (
            cnt[:-1] == cnt[1:] + 1)
        sf = np.concatenate([np.nonzero(~join)[0], [n]]).astype(np.int64)
        rows = [li[lp[f]:lp[f + 1]] for f in sf[:-1]]
        if relax:
            sf, rows = _amalgamate(sf, rows)
        sw = np.diff(sf)
        sm = np.array([len(r) for r in rows], dtype=np.int64)
        self.sf = sf
        self.rp = np.concatenate([[0], np.cumsum(sm)]).astype(np.int64)
        self.ri = np.concatenate(rows).astype(np.int64)
        self.off = np.concatenate([[0], np.cumsum(sm * sw)]).astype(np.int64)
        owner = np.repeat(np.arange(len(sw)), sw)
        # who updates whom: supernode d's rows below its columns, in runs per owner
        ups: list[tuple[int, int, int, int]] = []
        for d in range(len(sw)):
            rows_d = self.ri[self.rp[d]:self.rp[d + 1]]
            own = owner[rows_d[sw[d]:]]
            if own.size == 0:
                continue
            cut = np.nonzero(np.diff(own))[0] + 1
            starts = np.concatenate([[0], cut])
            ends = np.concatenate([cut, [own.size]])
            # rows of d in supernode s's columns: the first run of owner s
            ups.extend((int(own[a]), d, int(a + sw[d]), int(b + sw[d]))
                       for a, b in zip(starts, ends))
        ups.sort()
        U = np.array(ups, dtype=np.int64).reshape(-1, 4)
        self.up = np.searchsorted(U[:, 0], np.arange(len(sw) + 1)).astype(np.int64)
        self.U = np.ascontiguousarray(U[:, 1:])
        #: entries of L (the fill of the order), and its lower triangle as stored (with
        #: the explicit zeros of the amalgamated supernodes)
        self.nnz_l = int(lp[-1])
        self.nnz_stored = int(np.sum(sw * sm - sw * (sw - 1) // 2))
        self.rel = np.zeros(n, np.int64)
        self.width = int(sw.max()) if sw.size else 0

    def factor(self, data: NDArray[np.float64]) -> SupernodalFactor | None:
        """The numeric factor of the matrix with these ``data`` (CSC order), or None when
        a pivot is not positive (not numerically SPD: the caller falls back to LU)."""
        lx = np.empty(self.off[-1])
        ax = np.ascontiguousarray(data if self.dmap is None else data[self.dmap],
                                  dtype=np.float64)
        try:
            bad = self.kernels[1](self.ap, self.ai, ax,
                                  self.sf, self.rp, self.ri, self.off, self.up, self.U, lx,
                                  self.rel, _WIDE, _BLOCK)
        except np.linalg.LinAlgError:  # LAPACK's Cholesky of a wide block (numba raises)
            return None
        if bad >= 0:
            return None
        return SupernodalFactor(self, lx)


class SupernodalFactor:
    """``L Lᵀ`` of :class:`SupernodalPattern`; :meth:`solve` of ``(L Lᵀ) y = b``."""

    def __init__(self, pattern: SupernodalPattern, lx: NDArray[np.float64]) -> None:
        self.pattern, self.lx = pattern, lx
        self._tmp = np.zeros(max(pattern.width, 1))

    def solve(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        """``y`` (n,) or (n, k) for ``b`` of the same shape."""
        pat = self.pattern
        post = pat.post
        y = np.array(b if post is None else b[post], dtype=np.float64)
        if y.ndim == 1:
            pat.kernels[2](pat.sf, pat.rp, pat.ri, pat.off, self.lx, y, self._tmp)
        else:
            for i in range(y.shape[1]):  # contiguous columns: one compiled signature
                col = np.ascontiguousarray(y[:, i])
                pat.kernels[2](pat.sf, pat.rp, pat.ri, pat.off, self.lx, col, self._tmp)
                y[:, i] = col
        if post is None:
            return y
        out = np.empty_like(y)
        out[post] = y
        return out
