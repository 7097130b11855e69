"""The fast design step (``linear="pcg"``) lands where the exact Eq. 9 step does.

The exact step here is computed densely, independently of the solver's linear
algebra: ``Δx = (I − J⁺J) Δx0`` with ``numpy.linalg.pinv`` at the state ``X0``,
then Newton corrections ``−J0⁺ c`` with the Jacobian ``J0`` of ``X0`` (every
correction in the normal space ``range(J0ᵀ)``) until ``|c|∞ <= 1e-13``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabkit import origami
from fabkit.errors import InvalidInput
from fabkit.origami import DesignSolver, OnPlane, RigidBars
from fabkit.origami.cylinders import _topology_of
from fabkit.origami.design import DesignConstraints


def _miura(n: int = 6):
    m = origami.miura_ori(n, n, a=10.0, b=10.0, alpha=math.radians(70))
    return m, np.asarray(m.fold(1.0))


def _exact_step(s: DesignSolver, X0: np.ndarray, dx0: np.ndarray
                ) -> tuple[np.ndarray, float]:
    """Dense exact step and the size of its Newton correction."""
    J0 = s.jacobian(X0).toarray()
    P0 = np.linalg.pinv(J0)
    x = X0.ravel() + dx0.ravel() - P0 @ (J0 @ dx0.ravel())
    start = x.copy()
    for _ in range(20):
        c = s.residual(x.reshape(-1, 3))
        if np.abs(c).max() <= 1e-13:
            break
        x = x - P0 @ c
    assert np.abs(s.residual(x.reshape(-1, 3))).max() <= 1e-13
    return x.reshape(-1, 3), float(np.linalg.norm(x - start))


def test_pcg_drag_steps_land_on_the_exact_step() -> None:
    m, X = _miura(6)
    s = DesignSolver(m, X)                  # linear="pcg" is the default
    assert s.linear == "pcg"
    k = 3 * 7 + 3                           # centre vertex of the 7×7 grid
    dx0 = np.zeros_like(X)
    dx0[k] = 0.003 * float(np.linalg.norm(np.ptp(X, axis=0))) * np.array([0.6, -0.3, 0.75])
    s.step(dx0)                             # the first step factorises J Jᵀ
    f0 = s.factorizations
    for _ in range(6):
        X0 = np.array(s.X)
        Jf = s._factor.J.toarray()          # the factor the next step reuses (a past state)
        Xe, corr = _exact_step(s, X0, dx0)
        Xf = s.step(dx0)
        assert np.abs(s.residual()).max() <= 1e-10     # Newton tolerance (< 1e-8 asked)
        # Both states satisfy c = 0 to 1e-10; they differ (a) along the normal space by
        # at most sqrt(m)·(1e-10 + 1e-13)/σ_min(J0), (b) by the oblique chord through the
        # factor's normal space, |correction| · |J0 − Jf|₂ / σ_min(J0), and (c) by the
        # normal error of the projection (1e-6 |Δx0|) turned by the same angle.
        J0 = s.jacobian(X0).toarray()
        sv = np.linalg.svd(J0, compute_uv=False)
        smin = sv[sv > 1e-10 * sv[0]].min()
        angle = np.linalg.norm(J0 - Jf, 2) / smin
        bound = (math.sqrt(len(J0)) * 1.001e-10 / smin
                 + (corr + 1e-6 * np.linalg.norm(dx0)) * angle)
        gap = float(np.linalg.norm(Xf - Xe))
        assert gap <= 2.0 * bound, (gap, bound)        # 2×: first-order estimates
    assert s.pcg_iterations > 0 and s.factorizations - f0 < 6   # the reuse did happen


def test_projection_tangent_part_is_exact_at_any_tolerance() -> None:
    m, X = _miura(5)
    s = DesignSolver(m, X)
    k = 2 * 6 + 2
    dx0 = np.zeros_like(X)
    dx0[k] = [0.2, -0.1, 0.3]
    for _ in range(3):                      # move away from the factorised state
        s.step(dx0)
    J = s.jacobian().toarray()
    P = np.eye(J.shape[1]) - np.linalg.pinv(J) @ J
    exact = P @ dx0.ravel()
    for rtol in (1e-3, 1e-12):
        d = s.project(dx0, rtol=rtol).ravel()
        # the solve error is J^T δy, which P annihilates: P d = P Δx0 up to rounding
        assert np.linalg.norm(P @ d - exact) <= 1e-9 * np.linalg.norm(dx0)
        # the first-order violation is the linear residual: |J d| <= rtol |J Δx0|
        assert np.linalg.norm(J @ d) <= rtol * np.linalg.norm(J @ dx0.ravel()) * 1.01


def test_direct_reference_and_pcg_agree_over_a_drag() -> None:
    m, X = _miura(5)
    k = 2 * 6 + 2
    dx0 = np.zeros_like(X)
    dx0[k] = [0.05, -0.02, 0.08]
    out = []
    for lin in ("pcg", "direct"):
        s = DesignSolver(m, X, linear=lin)
        for _ in range(8):
            s.step(dx0)
        assert np.abs(s.residual()).max() <= 1e-10
        out.append(np.array(s.X))
    # both follow Eq. 9 with Newton to 1e-10; their states may differ by the spread
    # the tolerance leaves, sqrt(m)·2e-10/σ_min per step, plus chord terms of order
    # |step|²; the drag itself moved the vertex by 8·|Δx0| ≈ 0.8
    moved = np.linalg.norm(out[0][k] - X[k])
    assert moved > 0.1
    assert np.abs(out[0] - out[1]).max() <= 1e-5 * moved


def test_linear_option_is_checked() -> None:
    m, X = _miura(2)
    with pytest.raises(InvalidInput, match="linear must be 'pcg' or 'direct'"):
        DesignSolver(m, X, linear="lu")


def test_compiled_constraints_equal_the_numpy_ones() -> None:
    m, X = _miura(4)
    topo = _topology_of(m)[0]
    bars = np.array([[0, 6], [1, 7], [2, 8]])
    Y = X + 0.01 * np.random.default_rng(7).standard_normal(X.shape)
    dc = DesignConstraints(topo, [OnPlane([0, 1, 2], X[0], [0.1, 0.2, 1.0])], bars,
                           np.full(3, 9.0), scale=50.0)
    fast = dc._kernel_values(Y, True)
    if fast is None:
        pytest.skip("numba is not installed: only the numpy path exists")
    ref = dc._values_numpy(Y, True)
    assert ref[1] is not None and fast[1] is not None
    assert fast[0].shape == ref[0].shape and fast[1].shape == ref[1].shape
    # same formulas, different operation order: rounding of a few ulps of O(1) values
    assert np.abs(fast[0] - ref[0]).max() <= 1e-13 * max(1.0, np.abs(ref[0]).max())
    assert np.abs(fast[1] - ref[1]).max() <= 1e-13 * max(1.0, np.abs(ref[1]).max())
    c_only = dc._kernel_values(Y, False)
    assert c_only is not None and np.abs(c_only[0] - ref[0]).max() <= 1e-13
    _ = RigidBars  # the bar rows above are the RigidBars constraint's rows


def test_refactorisation_in_the_first_order_is_the_same_factor() -> None:
    """A fresh factor after the first reuses its order and J Jᵀ structure (#23).

    The pattern is made at the generator's (symmetric) state, the refactorisation is
    at a dragged one, where entries of J Jᵀ that cancel to 0.0 at the first are not
    zero. Same fill (the order is kept) and both back-substitutions solve their
    J Jᵀ y = b to the accuracy of a factor of J Jᵀ + εI. A Jacobian
    of another structure (a pinned vertex drops columns) gets its own pattern.
    """
    pytest.importorskip("numba")
    m, X = _miura(6)
    s = DesignSolver(m, X)
    _, J = s._free_jac(s.X)
    first = s._new_factor(J, s._transpose(J))
    dx0 = np.zeros_like(X)
    dx0[3 * 7 + 3] = [0.3, -0.2, 0.5]
    for _ in range(3):
        s.step(dx0)
    _, J2 = s._free_jac(s.X)
    assert s._pattern is not None and s._pattern.matches(J2)
    again = s._new_factor(J2, s._transpose(J2))    # numeric only, in the first order
    assert type(first.lu).__name__ == "SuperLU" and type(again.lu).__name__ == "_PermutedLU"
    # the refactorisation is the supernodal Cholesky (design_linalg.CHOLESKY) of the
    # same order: its L has the structure of the first LU's L (no pivoting, the
    # pattern is symmetric)
    assert type(again.lu.lu).__name__ == "SupernodalFactor"
    assert again.lu.lu.pattern.nnz_l == first.lu.L.nnz
    b = np.random.default_rng(3).standard_normal(J.shape[0])
    for Jk, f in ((J, first), (J2, again)):
        A = (Jk @ Jk.T).toarray()
        y = f.lu.solve(b)
        # the factor is of A + εI (ε y exactly) and LU / Cholesky are backward
        # stable (n·ulp·|A|·|y|, n the order); 2× margin
        ny = np.linalg.norm(y)
        bound = 2.0 * (f.eps + len(b) * 2.2e-16 * np.linalg.norm(A, 2)) * ny
        assert np.linalg.norm(A @ y - b) <= bound
    Jp = DesignSolver(m, X, constraints=[origami.Pin([0])])
    _, J3 = Jp._free_jac(Jp.X)
    assert not s._pattern.matches(J3)


def test_normal_pattern_is_the_structure_not_the_values() -> None:
    """J Jᵀ values in the fixed pattern are exact for any values of J's structure.

    The pattern is made from a Jacobian whose row 0 is all zeros (its products vanish,
    as entries that cancel at a symmetric state do); the values of another J of the
    same structure must still land in it, and equal the dense product.
    """
    pytest.importorskip("numba")
    import scipy.sparse as sp

    from fabkit.origami._design_kernels import normal_kernel
    from fabkit.origami.design_linalg import _NormalPattern
    m, X = _miura(6)
    s = DesignSolver(m, X)
    _, J = s._free_jac(s.X)
    rng = np.random.default_rng(5)
    zero = J.copy()
    zero.data[zero.indptr[0]:zero.indptr[1]] = 0.0
    pat = _NormalPattern(zero, zero.T.tocsr(), normal_kernel())
    Jr = sp.csr_matrix((rng.standard_normal(J.nnz), J.indices, J.indptr), shape=J.shape)
    vals = pat.values(Jr, Jr.T.tocsr())
    got = sp.csr_matrix((vals, pat.a_indices, pat.a_indptr), shape=(J.shape[0],) * 2)
    want = (Jr @ Jr.T).toarray()
    np.testing.assert_allclose(got.toarray(), want, rtol=0, atol=1e-13 * np.abs(want).max())


def test_supernodal_cholesky_solves_and_refuses_an_indefinite_matrix() -> None:
    """The compiled supernodal Cholesky of a fixed pattern (#23) against dense solves.

    A 2-D grid Laplacian with 3 unknowns per node coupled to the 8 neighbours (the
    fill of J Jᵀ: wide supernodes through BLAS, narrow ones through loops) plus a
    random SPD perturbation of its values, in RCM order; the solve must meet the
    backward-stable bound of a Cholesky (n·ulp·|A|·|y|, 2× margin), two right-hand
    sides at once as well. Flipping the sign of one diagonal entry makes the matrix
    indefinite: ``factor`` returns None (the caller then uses LU).
    """
    pytest.importorskip("numba")
    import scipy.sparse as sp
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    from fabkit._util.supernodal import SupernodalPattern, supernodal_kernels
    kern = supernodal_kernels()
    assert kern is not None
    g = 12
    i, j = np.meshgrid(np.arange(g), np.arange(g), indexing="ij")
    node = (i * g + j).ravel()
    pairs = []
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            ok = ((i + di >= 0) & (i + di < g) & (j + dj >= 0) & (j + dj < g)).ravel()
            pairs.append(np.stack([node[ok], ((i + di) * g + (j + dj)).ravel()[ok]], 1))
    P = np.concatenate(pairs)
    rows = (3 * P[:, 0, None] + np.arange(3)).repeat(3, 1).ravel()
    cols = np.tile(3 * P[:, 1, None] + np.arange(3), (1, 3)).ravel()
    rng = np.random.default_rng(11)
    n = 3 * g * g
    B = sp.csr_matrix((rng.standard_normal(len(rows)), (rows, cols)), shape=(n, n))
    A = (B @ B.T + sp.identity(n) * 1e-3).tocsr()  # SPD, the pattern of B Bᵀ
    q = reverse_cuthill_mckee(A, symmetric_mode=True)
    Ap = A[q][:, q].tocsc()
    Ap.sort_indices()
    pat = SupernodalPattern(Ap.indptr, Ap.indices, kern)
    assert pat.width >= 8  # the BLAS path is exercised
    f = pat.factor(Ap.data)
    assert f is not None
    Ad = Ap.toarray()
    lam = np.linalg.eigvalsh(Ad)  # ascending; |A|₂ = λ_max (SPD)
    b = rng.standard_normal((n, 2))
    y = f.solve(b)
    for k in range(2):
        bound = 2.0 * n * 2.2e-16 * lam[-1] * np.linalg.norm(y[:, k])
        assert np.linalg.norm(Ad @ y[:, k] - b[:, k]) <= bound
    np.testing.assert_allclose(f.solve(b[:, 0]), y[:, 0], rtol=0, atol=0)
    d = np.nonzero(Ap.indices == np.repeat(np.arange(n), np.diff(Ap.indptr)))[0]
    # a negative diagonal entry, and A − μI with μ between the extreme eigenvalues
    # (indefinite; the elimination meets a non-positive pivot wherever it lies)
    bad = Ap.data.copy()
    bad[d[0]] *= -1.0
    assert pat.factor(bad) is None
    bad = Ap.data.copy()
    bad[d] -= 0.5 * (lam[0] + lam[-1])
    assert pat.factor(bad) is None


def test_relaxed_supernodes_solve_as_the_fundamental_ones() -> None:
    """Relaxed amalgamation (#23) keeps the solve: a random SPD matrix with the pattern
    of a 10×10 Miura's J Jᵀ, in SuperLU's minimum-degree order (not a postorder of
    the elimination tree: the pattern postorders it itself), solved by the relaxed and
    the fundamental supernodes and by scipy's ``spsolve``; each meets the
    backward-stable bound of a Cholesky (n·ulp·|A|·|y|, 2× margin) and they agree to
    the forward bound (that times the condition number). The relaxed pattern has fewer
    supernodes, the same fill ``nnz_l`` and stores its explicit zeros on top.
    """
    pytest.importorskip("numba")
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from fabkit._util.supernodal import SupernodalPattern, supernodal_kernels
    kern = supernodal_kernels()
    assert kern is not None
    m, X = _miura(10)
    s = DesignSolver(m, X)
    _, J = s._free_jac(s.X)
    s._new_factor(J, s._transpose(J))  # the order (SuperLU's MMD on A + Aᵀ)
    pat = s._pattern
    assert pat is not None and pat.q is not None
    rng = np.random.default_rng(23)
    Jr = sp.csr_matrix((rng.standard_normal(J.nnz), J.indices, J.indptr), shape=J.shape)
    data = pat.values(Jr, Jr.T.tocsr())[pat.perm]
    data[pat.p_diag] += 1e-3 * data[pat.p_diag].mean()
    n = len(pat.p_indptr) - 1
    A = sp.csc_matrix((data, pat.p_indices, pat.p_indptr), shape=(n, n))
    plain = SupernodalPattern(pat.p_indptr, pat.p_indices, kern, relax=False)
    relaxed = SupernodalPattern(pat.p_indptr, pat.p_indices, kern)
    assert plain.post is None  # kept in the given order
    assert relaxed.post is not None  # the MMD order was not a postorder
    assert len(relaxed.sf) < len(plain.sf) and relaxed.width >= 8
    assert relaxed.nnz_l == plain.nnz_l == plain.nnz_stored
    assert relaxed.nnz_stored > relaxed.nnz_l
    Ad = A.toarray()
    lam = np.linalg.eigvalsh(Ad)
    b = rng.standard_normal((n, 2))
    ys = []
    for f in (plain.factor(data), relaxed.factor(data)):
        assert f is not None
        y = f.solve(b)
        np.testing.assert_array_equal(f.solve(b[:, 1]), y[:, 1])
        ys.append(y)
    ys.append(np.column_stack([spla.spsolve(A, b[:, k]) for k in range(2)]))
    for y in ys:
        for k in range(2):
            bound = 2.0 * n * 2.2e-16 * lam[-1] * np.linalg.norm(y[:, k])
            assert np.linalg.norm(Ad @ y[:, k] - b[:, k]) <= bound
    cond = lam[-1] / lam[0]
    for y in ys[1:]:
        for k in range(2):
            tol = 4.0 * n * 2.2e-16 * cond * np.linalg.norm(ys[0][:, k])
            assert np.linalg.norm(y[:, k] - ys[0][:, k]) <= tol
    # not SPD: refused with the relaxed supernodes as well
    bad = data.copy()
    bad[pat.p_diag] -= 0.5 * (lam[0] + lam[-1])
    assert relaxed.factor(bad) is None
