"""The linear solves of the freeform design: Eq. 9 and the Newton steps.

Both need ``J Jᵀ y = b`` (``J`` the Jacobian of Eq. 8 on the free columns):
the projection ``Δx = Δx0 − Jᵀ y`` with ``b = J Δx0`` (Eq. 9) and the minimum-norm
Newton step ``Δx = −Jᵀ y`` with ``b = c``. :class:`_NormalFactor` is a sparse LU
of ``J Jᵀ + εI`` (SuperLU, symmetric mode; the refactorisations of a known pattern
by the compiled supernodal Cholesky of :mod:`fabkit._util.supernodal` when
``CHOLESKY``) with iterative refinement and factor-preconditioned CG;
:class:`_NormalSolves` (a base of :class:`fabkit.origami.design.DesignSolver`)
keeps the factor of an earlier update of a drag and solves the next updates by CG
preconditioned with it (``linear="pcg"``), or factorises every Jacobian
(``linear="direct"``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import as_float_array
from fabkit._util.supernodal import SupernodalPattern, ordered_pattern, supernodal_kernels
from fabkit.errors import SolverError
from fabkit.origami._design_kernels import normal_kernel
from fabkit.origami.design_constraints import DesignConstraints
from fabkit.origami.topology import DesignTopology

__all__ = ["NORMAL_ATOL", "PCG_MAX", "PCG_REFACTOR", "PROJECT_RTOL"]

#: Relative residual of the Eq. 9 solve inside :meth:`DesignSolver.step` / ``follow``
#: (``linear="pcg"``). Its error ``Jᵀ δy`` is a normal vector (removed by the Newton
#: correction) of size up to ``rtol·κ(J)·|Δx0|``; with κ(J) ≈ 1e4 (a 32×32 Miura)
#: 1e-10 keeps it below 1e-6 of the move, so the Newton path is the exact one.
PROJECT_RTOL = 1e-10
#: ... or when its normal error ``|Jᵀ δy|`` (estimated from the CG decrements) is below
#: this fraction of the move: then the Newton correction starts from the exact tangent
#: move plus a normal vector of 1e-6 of its size.
NORMAL_ATOL = 1e-6
#: CG iterations on one solve before ``J Jᵀ`` is factorised afresh (``linear="pcg"``).
PCG_MAX = 30
#: CG iterations on one solve after which the next step refactorises.
PCG_REFACTOR = 6
#: Refactorisations of a known pattern by the compiled supernodal Cholesky
#: (:mod:`fabkit._util.supernodal`; about half SuperLU's time on a 32×32
#: Miura, benchmarks/bench_studio.py) instead of SuperLU's LU; False: SuperLU (the
#: benchmark's reference in the same run). Without numba SuperLU is used either way.
CHOLESKY = True


class _NormalPattern:
    """``J Jᵀ + εI`` for one sparsity structure of ``J``: the structure, the fill-reducing
    order and the numeric product, so a refactorisation is numeric only.

    The first factorisation orders the columns by minimum degree on ``A + Aᵀ``
    (SuperLU ``MMD_AT_PLUS_A``); later ones factorise ``P A Pᵀ`` in that order
    (``NATURAL``: the same fill, no new ordering), with the values of ``A`` computed
    by :func:`~fabkit.origami._design_kernels._normal_values` straight into the
    permuted CSC structure (``A`` is symmetric: its CSR is its CSC). On a 32×32 Miura
    this saves the ordering (~5 of ~45 ms) and the sparse product, format
    conversions and ``+ εI`` (~5 ms) of each factorisation.
    """

    def __init__(self, J: sp.csr_matrix, JT: sp.csr_matrix, kernel: Any) -> None:
        self.kernel = kernel
        self.shape = J.shape
        self.j_indptr, self.j_indices = J.indptr.copy(), J.indices.copy()
        # the structure of J Jᵀ from ones: scipy's product drops the entries that cancel
        # to 0.0 at this state (symmetric states have exact zeros), later states need them
        ones = sp.csr_matrix((np.ones(J.nnz), J.indices, J.indptr), shape=J.shape)
        A = (ones @ ones.T).tocsr()
        A = (A + sp.identity(A.shape[0], format="csr")).tocsr()  # the diagonal in the pattern
        A.sort_indices()
        self.a_indptr = A.indptr.astype(np.int64)
        self.a_indices = A.indices.astype(np.int64)
        self.work = np.zeros(A.shape[0])
        self.q: NDArray[np.int64] | None = None  # the order, after the first factorisation
        self.perm = np.zeros(0, dtype=np.int64)
        self.p_indptr = self.p_indices = np.zeros(0, dtype=np.int32)
        self.p_diag = np.zeros(0, dtype=np.int64)
        self.chol: SupernodalPattern | None = None

    def matches(self, J: sp.csr_matrix) -> bool:
        """Whether ``J`` has the structure this pattern was made for."""
        return bool(J.shape == self.shape and np.array_equal(J.indptr, self.j_indptr)
                    and np.array_equal(J.indices, self.j_indices))

    def values(self, J: sp.csr_matrix, JT: sp.csr_matrix) -> NDArray[np.float64]:
        """The data of ``A = J Jᵀ`` in the CSR structure ``(a_indptr, a_indices)``."""
        out = np.empty(len(self.a_indices))
        self.kernel(J.indptr, J.indices, J.data, JT.indptr, JT.indices, JT.data,
                    self.a_indptr, self.a_indices, self.work, out)
        return out

    def set_order(self, perm_c: NDArray[np.int32]) -> None:
        """Keep SuperLU's column order: ``P A Pᵀ`` takes row / column ``q[i]`` of ``A``
        to ``i`` (``q = argsort(perm_c)``); its structure and the data map are fixed."""
        n = len(self.a_indptr) - 1
        self.q = np.argsort(perm_c).astype(np.int64)
        P, self.perm = ordered_pattern(self.a_indptr, self.a_indices, self.q, "csr")
        self.p_indptr, self.p_indices = P.indptr, P.indices
        cols = np.repeat(np.arange(n), np.diff(P.indptr))
        self.p_diag = np.nonzero(P.indices == cols)[0]
        kern = supernodal_kernels() if CHOLESKY else None
        self.chol = None if kern is None else SupernodalPattern(P.indptr, P.indices, kern)


class _PermutedLU:
    """``solve(b)`` of ``A y = b`` from the LU (or Cholesky) of ``P A Pᵀ`` (``q`` the order)."""

    def __init__(self, lu: Any, q: NDArray[np.int64]) -> None:
        self.lu, self.q = lu, q

    def solve(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        y = np.empty_like(b)
        y[self.q] = self.lu.solve(np.ascontiguousarray(b[self.q]))
        return y


class _NormalFactor:
    """Sparse LU of ``J Jᵀ + εI`` used as an (iteratively refined) solver for ``J Jᵀ y = b``.

    ``pattern`` (a :class:`_NormalPattern` of this ``J``'s structure): the product
    and the order of its first factorisation are reused.
    """

    def __init__(self, J: sp.csr_matrix, regularization: float,
                 JT: sp.csr_matrix | None = None, pattern: _NormalPattern | None = None
                 ) -> None:
        self.J = J
        self.JT = J.T.tocsr() if JT is None else JT
        if pattern is not None and pattern.q is not None:
            self._factor_ordered(pattern, regularization)
            return
        A = (J @ J.T).tocsc()
        diag = A.diagonal()
        scale = float(diag.mean()) if diag.size else 1.0
        self.scale = max(scale, 1e-300)
        self.eps = regularization * self.scale
        A = A + self.eps * sp.identity(A.shape[0], format="csc")
        lu = self._splu(A, "MMD_AT_PLUS_A")
        self.lu: Any = lu
        if pattern is not None:
            pattern.set_order(lu.perm_c)

    @staticmethod
    def _splu(A: sp.csc_matrix, order: str) -> Any:
        try:
            return spla.splu(A, permc_spec=order, diag_pivot_thresh=0.0,
                             options={"SymmetricMode": True})
        except RuntimeError as exc:  # pragma: no cover - εI keeps A nonsingular
            raise SolverError(f"factorising J Jᵀ failed ({exc}); the constraints are "
                              "degenerate at this state") from None

    def _factor_ordered(self, pat: _NormalPattern, regularization: float) -> None:
        assert pat.q is not None
        data = pat.values(self.J, self.JT)[pat.perm]
        diag = data[pat.p_diag]
        scale = float(diag.mean()) if diag.size else 1.0
        self.scale = max(scale, 1e-300)
        self.eps = regularization * self.scale
        data[pat.p_diag] += self.eps
        if pat.chol is not None and CHOLESKY:
            chol = pat.chol.factor(data)
            if chol is not None:  # else not numerically SPD (a rank-deficient J): LU
                self.lu = _PermutedLU(chol, pat.q)
                return
        n = len(pat.p_indptr) - 1
        Ap = sp.csc_matrix((data, pat.p_indices, pat.p_indptr), shape=(n, n))
        self.lu = _PermutedLU(self._splu(Ap, "NATURAL"), pat.q)

    def solve_many(self, J: sp.csr_matrix, JT: sp.csr_matrix, B: NDArray[np.float64],
                   rtol: float = 1e-12) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """:meth:`solve` for the columns of ``B`` (r, k): one block back-substitution and
        block refinement first, then (factor of this ``J`` only) :meth:`solve` for the
        columns still short of ``rtol``.

        Returns ``Y`` (r, k) and, per column, whether it met ``rtol``.
        """
        k = B.shape[1]
        if k == 1:
            y, ok = self.solve(J, JT, B[:, 0], rtol=rtol)
            return y[:, None], np.array([ok])
        nb = np.linalg.norm(B, axis=0)
        goal = rtol * nb
        Y = np.asarray(self.lu.solve(B))
        R = B - J @ (JT @ Y)
        nr = np.linalg.norm(R, axis=0)
        for _ in range(2):  # block iterative refinement (the factor of this J: 1-2 steps)
            if np.all(nr <= goal):
                break
            Y2 = Y + self.lu.solve(R)
            R2 = B - J @ (JT @ Y2)
            nr2 = np.linalg.norm(R2, axis=0)
            better = nr2 < nr
            Y[:, better], R[:, better], nr[better] = Y2[:, better], R2[:, better], nr2[better]
            if not better.any():
                break
        ok = nr <= goal
        if J is not self.J:
            # a factor of a nearby state: k preconditioned CG runs cost more than one
            # fresh factorisation, so report the columns and let the caller refactorise
            return Y, ok
        for i in np.nonzero(~ok)[0]:
            Y[:, i], ok[i] = self.solve(J, JT, B[:, i], rtol=rtol)
        return Y, ok

    def solve(self, J: sp.csr_matrix, JT: sp.csr_matrix, b: NDArray[np.float64],
              rtol: float = 1e-12, maxiter: int = 40) -> tuple[NDArray[np.float64], bool]:
        """Solve ``J Jᵀ y = b`` with the stored factor, refined to relative residual ``rtol``.

        Iterative refinement first (one or two steps when the factor belongs to
        this ``J``; it also removes the effect of ε and is safe when ``J Jᵀ`` is
        singular), then conjugate gradients preconditioned with the factor when
        refinement contracts slowly (a factor from a nearby state: a previous step
        or Newton iterate). CG stops at a breakdown (a direction in the null space
        of a rank-deficient ``J Jᵀ``). Returns the best ``y`` and whether it met
        ``rtol``; for ``b`` outside the range of ``J`` the residual stagnates at
        the inconsistent part.
        """
        nb = float(np.linalg.norm(b))
        if nb == 0.0:
            return np.zeros_like(b), True
        goal = rtol * nb
        y = self.lu.solve(b)
        r = b - J @ (JT @ y)
        nr = float(np.linalg.norm(r))
        best_y, best_r = y, nr
        for _ in range(4):
            if nr <= goal:
                return y, True
            y2 = y + self.lu.solve(r)
            r2 = b - J @ (JT @ y2)
            nr2 = float(np.linalg.norm(r2))
            if nr2 >= nr:  # refinement diverges (stale factor, stiff modes): CG from y
                break
            best_y, best_r = y2, nr2
            slow = nr2 > 0.25 * nr
            y, r, nr = y2, r2, nr2
            if slow:
                break
        if nr <= goal:
            return y, True
        # PCG on the correction, started from the refined iterate
        z = self.lu.solve(r)
        pdir = z.copy()
        rz = float(r @ z)
        for _ in range(maxiter):
            Ap = J @ (JT @ pdir)
            pAp = float(pdir @ Ap)
            if not math.isfinite(pAp) or pAp <= 1e-13 * self.scale * float(pdir @ pdir):
                break
            alpha = rz / pAp
            y = y + alpha * pdir
            r = r - alpha * Ap
            nr = float(np.linalg.norm(r))
            if nr < best_r:
                best_y, best_r = y, nr
            if nr <= goal:
                break
            z = self.lu.solve(r)
            rz_new = float(r @ z)
            pdir = z + (rz_new / rz) * pdir
            rz = rz_new
        if best_r > goal:  # the recursive residual may drift: check the true one
            best_r = float(np.linalg.norm(b - J @ (JT @ best_y)))
        return best_y, best_r <= max(goal, 1e-13 * nb)



class _NormalSolves:
    """The normal-equation solves of :class:`~fabkit.origami.design.DesignSolver`.

    State (set by the solver's ``__init__``): the last factor and its Jacobian,
    the Jacobian of the current state, warm starts of the last projection.
    """

    topo: DesignTopology
    constraints: DesignConstraints
    free_cols: NDArray[np.int64]
    linear: str
    regularization: float
    factorizations: int
    pcg_iterations: int
    _X: NDArray[np.float64]
    _factor: _NormalFactor | None
    _jt: tuple[sp.csr_matrix, sp.csr_matrix] | None
    _skip_stale: int
    _state_jac: tuple[NDArray[np.float64], sp.csr_matrix, sp.csr_matrix] | None
    _refactor: bool
    _warm: dict[tuple[int, bytes], NDArray[np.float64]]
    _pattern: _NormalPattern | None = None

    def _new_factor(self, J: sp.csr_matrix, JT: sp.csr_matrix) -> _NormalFactor:
        """A fresh :class:`_NormalFactor` of ``J Jᵀ`` (numeric only after the first)."""
        return _NormalFactor(J, self.regularization, JT, self._normal_pattern(J, JT))

    def _normal_pattern(self, J: sp.csr_matrix, JT: sp.csr_matrix) -> _NormalPattern | None:
        """The :class:`_NormalPattern` of ``J``'s structure (made on first use; None
        without numba: every factorisation then orders and multiplies afresh)."""
        pat = self._pattern
        if pat is not None and pat.matches(J):
            return pat
        kern = normal_kernel()
        if kern is None:
            return None
        self._pattern = _NormalPattern(J, JT, kern)
        return self._pattern

    def _free_jac(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], sp.csr_matrix]:
        cols = None if len(self.free_cols) == self.constraints.n_cols else self.free_cols
        c, J, JT = self.constraints.evaluate_free(x, cols)
        self._jt = (J, JT)
        return c, J

    def _transpose(self, J: sp.csr_matrix) -> sp.csr_matrix:
        """``Jᵀ`` (CSR): the one assembled with ``J`` when it is the last free Jacobian."""
        if self._jt is not None and self._jt[0] is J:
            return self._jt[1]
        return J.T.tocsr()

    def _solve(self, J: sp.csr_matrix, b: NDArray[np.float64],
               rtol: float = 1e-12) -> NDArray[np.float64]:
        """``Jᵀ (J Jᵀ)⁻¹ b`` to relative residual ``rtol``, reusing the last factor if it helps.

        ``b`` may be (r,) or (r, k) (k right-hand sides solved together).
        """
        JT = self._transpose(J)
        B = b.reshape(len(b), -1)
        Y = np.zeros_like(B)
        todo = np.arange(B.shape[1])
        stale = self._factor is not None and self._factor.J is not J
        if stale and self._skip_stale > 0:
            # the factor of a nearby state failed as a preconditioner last time (an
            # ill-conditioned J Jᵀ: a small change of J spreads the preconditioned
            # spectrum); a fresh factorisation is cheaper than another failed PCG run
            self._skip_stale -= 1
        elif self._factor is not None:
            Y, ok = self._factor.solve_many(J, JT, B, rtol=rtol)
            todo = np.nonzero(~ok)[0]
            if stale:
                self._skip_stale = 8 if todo.size else 0
        if todo.size:
            self._factor = self._new_factor(J, JT)
            self.factorizations += 1
            Y[:, todo] = self._factor.solve_many(J, JT, B[:, todo], rtol=rtol)[0]
        return np.asarray(JT @ Y).reshape((J.shape[1], *b.shape[1:]))

    def project(self, dx0: ArrayLike, X: ArrayLike | None = None,
                rtol: float = 1e-12, normal_atol: float = 0.0) -> NDArray[np.float64]:
        """(n, 3) Δx = (I − J⁺J) Δx0 (Eq. 9): the valid first-order move closest to ``dx0``.

        Pinned vertices get zero; computed as ``Δx0 − Jᵀ y`` with ``J Jᵀ y = J Δx0``
        solved to relative residual ``rtol``. The error of an inexact ``y`` is
        ``Jᵀ δy``, a vector of the normal space ``range(Jᵀ)``: the tangent part of
        ``Δx`` (its part in the solution space of Eq. 9) is exact whatever ``rtol``,
        and ``|J Δx| <= rtol |J Δx0|`` is the only first-order constraint violation,
        which the Newton correction of a step removes; the normal error itself is
        up to ``rtol·κ(J)·|Δx0|``. ``normal_atol`` > 0 (``linear="pcg"``) also
        accepts a solution whose normal error is below ``normal_atol·|Δx0|``
        (estimated during CG). :meth:`step` and :meth:`follow` use
        ``rtol = PROJECT_RTOL`` (1e-10) and ``normal_atol = NORMAL_ATOL`` (1e-6).
        """
        d = as_float_array(dx0, (self.topo.n_vertices, 3), "dx0")
        x = self._X if X is None else as_float_array(X, (self.topo.n_vertices, 3), "X")
        return self._project_many(x, d.reshape(1, -1), rtol, normal_atol)[0].reshape(-1, 3)

    def _project_many(self, x: NDArray[np.float64], D: NDArray[np.float64],
                      rtol: float = 1e-12, normal_atol: float = 0.0) -> NDArray[np.float64]:
        """(k, 3n) Eq. 9 projections of the rows of ``D`` (k, 3n), one Jacobian for all.

        ``normal_atol`` > 0 (``linear="pcg"``): a solve may also stop when the
        normal error is below ``normal_atol × |row|`` (see :meth:`_pcg`).
        """
        if self.linear == "pcg":
            J, JT = self._jac_at(x)
            if self._refactor:  # the last factor has drifted too far: a fresh one
                self._factor = self._new_factor(J, JT)
                self.factorizations += 1
                self._refactor = False
        else:
            _, J = self._free_jac(x)
            rtol = 1e-12  # today's solver: every projection to 1e-12
        out = np.zeros_like(D)
        V = D[:, self.free_cols].T  # (f, k)
        nz = np.nonzero(np.any(V != 0, axis=0))[0]  # a zero row projects to zero
        if nz.size:
            V = V[:, nz]
            B = np.asarray(J @ V)
            if self.linear == "pcg":
                keys = [(int(nz[i]), V[:, i].nonzero()[0].tobytes()) for i in range(len(nz))]
                an = normal_atol * np.linalg.norm(V, axis=0)
                Y = np.stack([self._pcg(J, JT, B[:, i], rtol, self._warm.get(keys[i]), an[i])
                              for i in range(B.shape[1])], 1)
                # the next update (same grabbed vertex) starts from these solutions
                self._warm = {keys[i]: Y[:, i] for i in range(len(nz))}
                W = np.asarray(JT @ Y)
            else:
                W = self._solve(J, B, rtol=rtol)
            out[np.ix_(nz, self.free_cols)] = (V - W).T
        return out

    # -- preconditioned conjugate gradients (linear="pcg") ------------------------------
    def _jac_at(self, x: NDArray[np.float64]) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """``J`` and ``Jᵀ`` (free columns) at ``x``, kept while ``x`` is the current state."""
        st = self._state_jac
        if st is not None and st[0] is x:
            return st[1], st[2]
        _, J = self._free_jac(x)
        JT = self._transpose(J)
        if x is self._X:
            self._state_jac = (x, J, JT)
        return J, JT

    def _pcg(self, J: sp.csr_matrix, JT: sp.csr_matrix, b: NDArray[np.float64],
             rtol: float, y0: NDArray[np.float64] | None = None,
             atol_normal: float = 0.0) -> NDArray[np.float64]:
        """``y`` with ``|J Jᵀ y − b| <= rtol |b|``: CG preconditioned by the last factor.

        The factor is a sparse LU of ``J0 J0ᵀ`` at an earlier state of the drag;
        ``J`` moves little between updates, so a few iterations suffice. When they
        do not (``PCG_MAX`` iterations) ``J Jᵀ`` is factorised afresh (then one
        or two refinement steps meet ``rtol``) and that factor serves the next
        updates; after ``PCG_REFACTOR`` iterations on one solve the next step
        starts with a fresh factor.

        ``atol_normal`` > 0 also stops when the error of the normal vector
        ``Jᵀ y`` is below it: CG minimises ``|Jᵀ (y − y*)| = |y − y*|_A`` and
        each iteration lowers its square by ``α_j r_jᵀ z_j`` (Hestenes–Stiefel);
        the rest is extrapolated from the ratio ``q`` of the last two decrements
        as a geometric tail ``q/(1 − q)`` (trusted for ``q <= 1/2``), times 10 for
        safety.
        """
        nb = float(np.linalg.norm(b))
        if nb == 0.0:
            return np.zeros_like(b)
        f = self._factor
        if f is None or f.J.shape != J.shape:
            return self._fresh_solve(J, JT, b, rtol)
        if f.J is J:
            y, ok = f.solve(J, JT, b, rtol=rtol)
            if ok:
                return y
            return self._fresh_solve(J, JT, b, rtol)
        goal = rtol * nb
        if y0 is not None:  # warm start (the last update's solution, best scaled)
            Ay = J @ (JT @ y0)
            den = float(Ay @ Ay)
            a0 = float(b @ Ay) / den if den > 0 else 0.0
            y, r = a0 * y0, b - a0 * Ay
            if float(np.linalg.norm(r)) <= goal:
                return y
        else:
            y, r = np.zeros_like(b), b.copy()
        z = f.lu.solve(r)
        pdir = z.copy()
        rz = float(r @ z)
        last = math.inf
        for it in range(1, PCG_MAX + 1):
            Ap = J @ (JT @ pdir)
            pAp = float(pdir @ Ap)
            if not math.isfinite(pAp) or pAp <= 0.0:
                break
            alpha = rz / pAp
            y += alpha * pdir
            r -= alpha * Ap
            self.pcg_iterations += 1
            dec = alpha * rz  # |e_j|_A² − |e_{j+1}|_A²
            q = dec / last
            last = dec
            small = (atol_normal > 0 and it >= 2 and q <= 0.5
                     and 10.0 * dec * q / (1 - q) <= atol_normal**2)
            if small or float(np.linalg.norm(r)) <= goal:
                if it >= PCG_REFACTOR:
                    self._refactor = True
                return y
            z = f.lu.solve(r)
            rz_new = float(r @ z)
            pdir = z + (rz_new / rz) * pdir
            rz = rz_new
        return self._fresh_solve(J, JT, b, rtol)

    def _fresh_solve(self, J: sp.csr_matrix, JT: sp.csr_matrix, b: NDArray[np.float64],
                     rtol: float) -> NDArray[np.float64]:
        self._factor = self._new_factor(J, JT)
        self.factorizations += 1
        self._refactor = False
        return self._factor.solve(J, JT, b, rtol=max(rtol, 1e-13))[0]
