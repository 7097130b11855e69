"""The constraint map of the freeform design, c(x) of Eq. 8, and its sparse Jacobian.

Rows: developability and flat-foldability per interior vertex (Eqs. 6–7, on the
sector angles), planarity per quad (the fold angle of one diagonal), then the hard
extras (vertices on planes, rigid bar lengths). Values and Jacobian entries come
from the compiled kernel (:mod:`fabkit.origami._design_kernels`) or the numpy path,
and are scattered into a CSR matrix of fixed structure (:class:`_Assembly`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import as_float_array, check_indices
from fabkit._util.arrays import norm as _norm
from fabkit.errors import InvalidInput
from fabkit.origami._design_kernels import values_kernel
from fabkit.origami.design_goals import OnPlane
from fabkit.origami.topology import DesignTopology, _dihedral_grad, _sector_grad, sector_angles

__all__ = ["DesignConstraints"]


class DesignConstraints:
    """The constraint map c(x) of Eq. 8 plus optional hard extras, with a sparse Jacobian.

    Rows, in order: ``dev`` (one per interior vertex), ``ff`` (one per interior
    vertex), ``planar`` (one per quad: fold angle of diagonal 0–2), then
    ``plane`` rows (signed distance / model size) and ``bar`` rows (relative
    length change). Angle rows are radians.

    Parameters
    ----------
    topo : DesignTopology
    planes : sequence of OnPlane
    bars : (b, 2) int, bar_lengths : (b,) float
    """

    def __init__(self, topo: DesignTopology, planes: Sequence[OnPlane] = (),
                 bars: NDArray[np.int64] | None = None,
                 bar_lengths: NDArray[np.float64] | None = None, scale: float = 1.0) -> None:
        self.topo = topo
        k = len(topo.interior)
        tp = topo.vertex_type
        # weights w (k, 4) and constants b for the dev and ff rows
        ones = np.ones((k, 4))
        w_dev = np.where((tp == 0)[:, None], -ones, topo.sigma_dev)
        w_ff = np.where((tp == 4)[:, None], -ones, topo.sigma_ff)
        b_dev = np.where(tp == 0, 2 * np.pi, 0.0)
        b_ff = np.where(tp == 4, 2 * np.pi, 0.0)
        self._w = np.concatenate([w_dev, w_ff])
        self._b = np.concatenate([b_dev, b_ff])
        self._corners = np.ascontiguousarray(
            np.concatenate([topo.star_corners, topo.star_corners]), dtype=np.int64)
        self._cv = np.ascontiguousarray(topo.corner_vertices, dtype=np.int64)
        f = topo.faces
        # diagonal p=f0 -> q=f2; left triangle (f0, f2, f3), right triangle (f2, f0, f1)
        self._diag = tuple(np.ascontiguousarray(f[:, i], dtype=np.int64) for i in (0, 2, 3, 1))
        pv, pp, pn = [], [], []
        for c in planes:
            vid = check_indices(np.atleast_1d(np.asarray(c.vertices)), topo.n_vertices,
                                "OnPlane.vertices")
            nrm = as_float_array(c.normal, (3,), "OnPlane.normal")
            ln = float(np.linalg.norm(nrm))
            if ln == 0:
                raise InvalidInput("OnPlane.normal must be a non-zero vector, got (0, 0, 0)")
            pt = as_float_array(c.point, (3,), "OnPlane.point")
            pv.append(vid)
            pn.append(np.tile(nrm / ln, (len(vid), 1)))
            pp.append(np.tile(pt, (len(vid), 1)))
        self._plane_v = np.concatenate(pv) if pv else np.zeros(0, np.int64)
        self._plane_n = np.concatenate(pn) if pn else np.zeros((0, 3))
        self._plane_p = np.concatenate(pp) if pp else np.zeros((0, 3))
        self._scale = float(scale)
        self._bars = np.zeros((0, 2), np.int64) if bars is None else bars
        self._bar_len = np.zeros(0) if bar_lengths is None else bar_lengths
        if len(self._bar_len) and np.any(self._bar_len <= 0):
            raise InvalidInput("RigidBars lengths must be > 0 model units")
        nv, nf = len(topo.interior), len(f)
        self.slices = {"dev": slice(0, nv), "ff": slice(nv, 2 * nv),
                       "planar": slice(2 * nv, 2 * nv + nf)}
        o = 2 * nv + nf
        self.slices["plane"] = slice(o, o + len(self._plane_v))
        o += len(self._plane_v)
        self.slices["bar"] = slice(o, o + len(self._bars))
        self.n_rows = o + len(self._bars)
        self.n_cols = 3 * topo.n_vertices
        self.active: NDArray[np.bool_] | None = None
        self._coo: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None
        self._assemblies: dict[tuple[bytes | None, bytes | None], _Assembly] = {}
        #: evaluate with the compiled kernel when numba is installed (False: numpy only)
        self.compiled = True
        self._work: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self._n_vals = (36 * len(self._w) + 12 * nf + 3 * len(self._plane_v)
                        + 6 * len(self._bars))

    def drop_redundant(self, X: ArrayLike, groups: Sequence[NDArray[np.int64]],
                       rtol: float = 1e-10) -> NDArray[np.int64]:
        """Deactivate rows that are linearly dependent on others, group by group.

        A rigid bar framework braces more pairs than it needs and also implies the
        planarity of the braced quads, so ``J`` is rank-deficient there. For each
        vertex group, the rows whose columns all lie in the group are reduced to
        an independent subset by a pivoted QR of their (small, dense) block.

        Returns
        -------
        (k,) int64 — the rows switched off.
        """
        import scipy.linalg as sla

        J = self._evaluate(np.asarray(X, dtype=np.float64), jac=True, full=True)[1]
        assert J is not None
        J = J.tocsr()
        owner = np.full(self.n_cols, -1, dtype=np.int64)
        for gi, g in enumerate(groups):
            owner[(3 * np.asarray(g)[:, None] + np.arange(3)).ravel()] = gi
        rows_of = np.repeat(np.arange(J.shape[0]), np.diff(J.indptr))
        col_owner = owner[J.indices]
        # a row is local to group g if every nonzero column belongs to g
        lo = np.full(J.shape[0], np.iinfo(np.int64).max)
        hi = np.full(J.shape[0], -2)
        np.minimum.at(lo, rows_of, col_owner)
        np.maximum.at(hi, rows_of, col_owner)
        dropped: list[int] = []
        for gi, g in enumerate(groups):
            rows = np.nonzero((lo == gi) & (hi == gi))[0]
            if rows.size == 0:
                continue
            cols = (3 * np.asarray(g)[:, None] + np.arange(3)).ravel()
            block = J[rows][:, cols].toarray()
            _, R, piv = sla.qr(block.T, mode="economic", pivoting=True)
            d = np.abs(np.diag(R))
            rank = int((d > rtol * max(d.max(), 1e-300)).sum()) if d.size else 0
            dropped.extend(rows[piv[rank:]].tolist())
        active = np.ones(self.n_rows, dtype=bool)
        active[dropped] = False
        self.active = active if dropped else None
        return np.asarray(sorted(dropped), dtype=np.int64)

    def residual(self, X: ArrayLike) -> NDArray[np.float64]:
        """(r,) constraint values c(X); zero on a valid design."""
        return self._evaluate(np.asarray(X, dtype=np.float64), jac=False)[0]

    def jacobian(self, X: ArrayLike) -> sp.csr_matrix:
        """(r, 3n) analytic sparse Jacobian ∂c/∂x (column ``3*v + axis``)."""
        J = self._evaluate(np.asarray(X, dtype=np.float64), jac=True)[1]
        assert J is not None
        return J

    def evaluate(self, X: ArrayLike) -> tuple[NDArray[np.float64], sp.csr_matrix]:
        """Residual and Jacobian in one pass."""
        c, J = self._evaluate(np.asarray(X, dtype=np.float64), jac=True)
        assert J is not None
        return c, J

    def _evaluate(self, x: NDArray[np.float64], jac: bool, full: bool = False
                  ) -> tuple[NDArray[np.float64], sp.csr_matrix | None]:
        c, v = self._values(x, jac)
        rows = None if full else self.active
        if rows is not None:
            c = c[rows]
        return c, (self.assembly(rows, None).matrix(v) if v is not None else None)

    def evaluate_free(self, X: ArrayLike, cols: NDArray[np.int64] | None
                      ) -> tuple[NDArray[np.float64], sp.csr_matrix, sp.csr_matrix]:
        """Residual (active rows), ``J[active][:, cols]`` and its transpose (CSR), in one pass.

        ``cols`` None keeps every column. The CSR structure of both matrices is
        cached, so each call only computes and scatters the values.
        """
        c, v = self._values(np.asarray(X, dtype=np.float64), True)
        assert v is not None
        if self.active is not None:
            c = c[self.active]
        return (c, *self.assembly(self.active, cols).pair(v))

    def _values(self, x: NDArray[np.float64], jac: bool
                ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
        """c(x) of every row and, with ``jac``, the Jacobian values in ``_coo_pattern`` order."""
        fast = self._kernel_values(x, jac)
        if fast is not None:
            return fast
        return self._values_numpy(x, jac)

    def _kernel_values(self, x: NDArray[np.float64], jac: bool
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None] | None:
        """:meth:`_values` by the compiled kernel; None without numba or at a degenerate
        state (the numpy path then names the corners / hinges)."""
        kern = values_kernel() if self.compiled else None
        if kern is None:
            return None
        p, q, a, b = self._diag
        nr, nf = len(self._w), len(p)
        c = np.empty(self.n_rows)
        v = np.empty(self._n_vals if jac else 0)
        work = self._work
        if work is None:
            nc = len(self._cv)
            work = self._work = (np.empty(nc), np.empty((nc, 3, 3)))
        xc = np.ascontiguousarray(x, dtype=np.float64)
        if kern(xc, self._cv, self._corners, self._w, self._b, p, q, a, b, jac, c, v, *work):
            return None
        o, ov = nr + nf, nr * 36 + nf * 12
        if len(self._plane_v):
            npl = len(self._plane_v)
            c[o:o + npl] = np.einsum("ij,ij->i", xc[self._plane_v] - self._plane_p,
                                     self._plane_n) / self._scale
            if jac:
                v[ov:ov + 3 * npl] = (self._plane_n / self._scale).ravel()
            o, ov = o + npl, ov + 3 * npl
        if len(self._bars):
            d = xc[self._bars[:, 0]] - xc[self._bars[:, 1]]
            ln = _norm(d)
            c[o:] = ln / self._bar_len - 1.0
            if jac:
                gdir = d / (ln * self._bar_len)[:, None]
                v[ov:] = np.concatenate([gdir, -gdir], axis=1).ravel()
        return c, (v if jac else None)

    def _values_numpy(self, x: NDArray[np.float64], jac: bool
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
        """:meth:`_values` with vectorised numpy (no numba, or to report a degenerate state)."""
        topo = self.topo
        cv = self._cv
        if jac:
            theta, g = _sector_grad(x, cv)
        else:
            theta = sector_angles(x, topo)
        th = theta[self._corners]  # (2k, 4)
        c_vert = np.einsum("ij,ij->i", self._w, th) + self._b
        p, q, a, b = self._diag
        rho, gd = _dihedral_grad(x, p, q, a, b, grad=jac)
        parts = [c_vert, rho]
        if len(self._plane_v):
            parts.append(np.einsum("ij,ij->i", x[self._plane_v] - self._plane_p,
                                   self._plane_n) / self._scale)
        if len(self._bars):
            d = x[self._bars[:, 0]] - x[self._bars[:, 1]]
            parts.append(_norm(d) / self._bar_len - 1.0)
        c = np.concatenate(parts)
        if not jac:
            return c, None
        assert gd is not None
        vals_l = [(self._w[:, :, None, None] * g[self._corners]).ravel(), gd.ravel()]
        if len(self._plane_v):
            vals_l.append(np.broadcast_to(self._plane_n / self._scale,
                                          self._plane_n.shape).ravel())
        if len(self._bars):
            d = x[self._bars[:, 0]] - x[self._bars[:, 1]]
            gdir = d / (_norm(d) * self._bar_len)[:, None]
            vals_l.append(np.concatenate([gdir, -gdir], axis=1).ravel())
        return c, np.concatenate(vals_l)

    def _coo_pattern(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Row and column of every Jacobian value in the order ``_values`` makes them.

        The sparsity structure depends only on the topology and the extra
        constraints, so it is built once.
        """
        if self._coo is not None:
            return self._coo
        cv = self._cv
        rows_l, cols_l = [], []
        # vertex rows: Σ_k w_k ∂θ_k/∂x over 4 corners × 3 vertices × 3 axes
        nr = len(self._w)
        rows_l.append(np.broadcast_to(np.arange(nr)[:, None, None, None], (nr, 4, 3, 3)).ravel())
        vid = cv[self._corners]  # (2k, 4, 3)
        cols_l.append((3 * vid[..., None] + np.arange(3)).ravel())
        p, q, a, b = self._diag
        nf = len(p)
        quad = np.stack([p, q, a, b], axis=1)
        rows_l.append(np.broadcast_to((nr + np.arange(nf))[:, None, None], (nf, 4, 3)).ravel())
        cols_l.append((3 * quad[..., None] + np.arange(3)).ravel())
        o = nr + nf
        if len(self._plane_v):
            npl = len(self._plane_v)
            rows_l.append(np.repeat(o + np.arange(npl), 3))
            cols_l.append((3 * self._plane_v[:, None] + np.arange(3)).ravel())
            o += npl
        if len(self._bars):
            nb = len(self._bars)
            rows_l.append(np.repeat(o + np.arange(nb), 6))
            cols_l.append(np.concatenate([3 * self._bars[:, :1] + np.arange(3),
                                          3 * self._bars[:, 1:] + np.arange(3)], axis=1).ravel())
        self._coo = (np.concatenate(rows_l).astype(np.int64),
                     np.concatenate(cols_l).astype(np.int64))
        return self._coo

    def assembly(self, rows: NDArray[np.bool_] | None,
                 cols: NDArray[np.int64] | None) -> _Assembly:
        """The cached scatter map from Jacobian values to the CSR matrix ``J[rows][:, cols]``.

        ``rows`` is a boolean mask of kept rows (None: all), ``cols`` the kept
        columns in order (None: all).
        """
        key = (None if rows is None else rows.tobytes(), None if cols is None else cols.tobytes())
        hit = self._assemblies.get(key)
        if hit is None:
            r, c = self._coo_pattern()
            hit = _Assembly(r, c, (self.n_rows, self.n_cols), rows, cols)
            self._assemblies[key] = hit
        return hit

    def violations(self, X: ArrayLike, tol: float) -> dict[str, NDArray[np.int64]]:
        """Ids violating each group by more than ``tol``: vertices for dev/ff, faces for planar."""
        c = self._evaluate(np.asarray(X, dtype=np.float64), jac=False, full=True)[0]
        out: dict[str, NDArray[np.int64]] = {}
        bad_v = np.abs(c[self.slices["dev"]]) > tol
        bad_v |= np.abs(c[self.slices["ff"]]) > tol
        out["vertices"] = self.topo.interior[bad_v]
        out["faces"] = np.nonzero(np.abs(c[self.slices["planar"]]) > tol)[0]
        out["plane"] = self._plane_v[np.abs(c[self.slices["plane"]]) > tol]
        out["bars"] = np.nonzero(np.abs(c[self.slices["bar"]]) > tol)[0]
        return out


class _Assembly:
    """Scatter map from Jacobian values (COO order, duplicates allowed) to a fixed CSR.

    Built once per (row mask, column subset): the kept entries, their CSR slot
    (duplicates summed by ``bincount``), and the permutation giving the
    transpose's CSR data, so no sort or format conversion runs per evaluation.
    """

    def __init__(self, rows: NDArray[np.int64], cols: NDArray[np.int64], shape: tuple[int, int],
                 keep_rows: NDArray[np.bool_] | None, keep_cols: NDArray[np.int64] | None
                 ) -> None:
        n_r, n_c = shape
        keep = np.ones(len(rows), dtype=bool)
        if keep_rows is not None:
            new_row = np.cumsum(keep_rows) - 1
            keep &= keep_rows[rows]
            rows = new_row[rows]
            n_r = int(keep_rows.sum())
        if keep_cols is not None:
            col_map = np.full(n_c, -1, dtype=np.int64)
            col_map[keep_cols] = np.arange(len(keep_cols))
            cols = col_map[cols]
            keep &= cols >= 0
            n_c = len(keep_cols)
        self.keep = np.nonzero(keep)[0]
        key = rows[self.keep] * n_c + cols[self.keep]
        uniq, self.slot = np.unique(key, return_inverse=True)
        self.nnz = len(uniq)
        r = uniq // n_c
        self.indices = (uniq % n_c).astype(np.int32)
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(r, minlength=n_r))]
                                     ).astype(np.int32)
        self.shape = (n_r, n_c)
        T = sp.csr_matrix((np.arange(self.nnz, dtype=np.float64), self.indices, self.indptr),
                          shape=self.shape).T.tocsr()
        T.sort_indices()
        self.t_perm = T.data.astype(np.int64)
        self.t_indices = T.indices.astype(np.int32)
        self.t_indptr = T.indptr.astype(np.int32)

    def _data(self, vals: NDArray[np.float64]) -> NDArray[np.float64]:
        d = np.bincount(self.slot, weights=vals[self.keep], minlength=self.nnz)
        return d.astype(np.float64, copy=False)

    def matrix(self, vals: NDArray[np.float64]) -> sp.csr_matrix:
        """(r, c) CSR matrix with these values."""
        return sp.csr_matrix((self._data(vals), self.indices, self.indptr), shape=self.shape)

    def pair(self, vals: NDArray[np.float64]) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """The matrix and its transpose (both CSR)."""
        d = self._data(vals)
        J = sp.csr_matrix((d, self.indices, self.indptr), shape=self.shape)
        JT = sp.csr_matrix((d[self.t_perm], self.t_indices, self.t_indptr),
                           shape=(self.shape[1], self.shape[0]))
        return J, JT
