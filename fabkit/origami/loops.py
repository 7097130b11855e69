"""Loop closure of rigid origami (Tachi 2009): around every interior vertex the rotations
about the crease directions compose to the identity, ``F_v(ρ) = χ_1 … χ_k = I`` (three rows
per vertex, six per hole loop of a cylinder), with its exact Jacobian, and the linear algebra
the simulation steps with: rank-revealing SVD and minimum-norm Newton back onto ``F = I``."""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray

from fabkit._util.caching import readonly
from fabkit.origami.kinematics import boundary_strips, rotation_matrices
from fabkit.origami.positions import hinge_transforms

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.origami.crease import CreaseMesh


#: Singular values above this fraction of the largest always count: a vertex whose
#: creases fold by ρ gets a third-row singular value of order ρ, while the noise the
#: solves leave in flat parts stays orders below (≤ 3e-7 measured on the Moosers train).
#: Below it the rank is cut at the widest gap of the spectrum down to the round-off
#: floor ``eps · max(r, k)``.
_RANK_BAND_TOP = 1e-5

#: A rank decision whose widest gap beats the runner-up by less than this many decades
#: is marginal (round-off or the noise of an earlier solve could move it).
RANK_MARGINAL_DECADES = 1.0


def _vee_skew(M: NDArray[np.float64]) -> NDArray[np.float64]:
    """(..., 3) axial vector of the skew part of (..., 3, 3) matrices."""
    return 0.5 * np.stack([M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0],
                           M[..., 1, 0] - M[..., 0, 1]], -1)


def _cross_mat(w: NDArray[np.float64]) -> NDArray[np.float64]:
    z = np.zeros(w.shape[:-1])
    return np.stack([np.stack([z, -w[..., 2], w[..., 1]], -1),
                     np.stack([w[..., 2], z, -w[..., 0]], -1),
                     np.stack([-w[..., 1], w[..., 0], z], -1)], -2)


class LoopConstraints:
    """Loop-closure constraints of a crease mesh over a chosen set of hinge variables.

    Parameters
    ----------
    mesh : CreaseMesh
    variables : (k,) int
        Edges whose fold angle is free (hinges). Other edges keep their reference angle.

    Attributes
    ----------
    variables : (k,) int64
    n_rows : int
        ``3 * (interior vertices) + 6 * (hole loops)``.
    vertices : (v,) int64
        Interior vertices in row order (rows ``3 i .. 3 i + 2``).
    """

    def __init__(self, mesh: CreaseMesh, variables: ArrayLike) -> None:
        self.mesh = mesh
        var = np.asarray(variables, dtype=np.int64)
        self.variables = readonly(var)
        col = np.full(mesh.n_edges, -1, dtype=np.int64)
        col[var] = np.arange(len(var))
        self._col = col
        x = mesh.vertices_coords
        ev = mesh.edges_vertices
        ef = mesh.edges_faces
        stars = [s for s in mesh.vertex_stars if s.closed]
        self.vertices = readonly(np.asarray([s.vertex for s in stars], dtype=np.int64))
        self._groups: list[tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64],
                                 NDArray[np.float64]]] = []
        by_deg: dict[int, list[int]] = {}
        for i, s in enumerate(stars):
            by_deg.setdefault(s.degree, []).append(i)
        for deg, idx in sorted(by_deg.items()):
            E = np.asarray([stars[i].edges for i in idx], dtype=np.int64).reshape(-1, deg)
            F = np.asarray([stars[i].faces for i in idx], dtype=np.int64).reshape(-1, deg)
            frm = np.roll(F, 1, axis=1)          # facet before edge j is F[j-1]
            d = x[ev[E, 1]] - x[ev[E, 0]]
            d /= np.maximum(np.linalg.norm(d, axis=-1), 1e-300)[..., None]
            side = np.where(ef[E, 0] == frm, -1.0, 1.0)
            self._groups.append((np.asarray(idx, dtype=np.int64), E, d, side))
        self.n_vertex_rows = 3 * len(stars)
        strips = boundary_strips(mesh) if len(mesh.interior_vertices) < mesh.n_vertices else ()
        self._holes: list[tuple[NDArray[np.int64], NDArray[np.int64]]] = []
        if len(strips) >= 2:   # a disk's rim is implied by its vertex loops
            adj = mesh.face_adjacency
            pair = {(int(a), int(b)): int(e) for a, b, e in adj}
            pair.update({(int(b), int(a)): int(e) for a, b, e in adj})
            for st in strips:
                seq = np.r_[st, st[:1]]
                es = [pair.get((int(a), int(b)), -1) for a, b in itertools.pairwise(seq)]
                if min(es, default=-1) >= 0:
                    self._holes.append((np.asarray(st[:], np.int64), np.asarray(es, np.int64)))
        self.n_rows = self.n_vertex_rows + 6 * len(self._holes)
        self.scale = mesh.diagonal

    # ------------------------------------------------------------------ helpers
    def full_delta(self, dvar: ArrayLike) -> NDArray[np.float64]:
        """(m,) change of every edge's fold angle for variable changes ``dvar`` (k,)."""
        out = np.zeros(self.mesh.n_edges)
        out[self.variables] = np.asarray(dvar, dtype=np.float64)
        return out

    def evaluate(self, dvar: ArrayLike, jac: bool = True
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
        """Residual ``(r,)`` and dense Jacobian ``(r, k)`` at variable changes ``dvar``.

        Rows are the axial vectors of the skew parts of the loop products (radians; for
        hole loops also the translation over the model diagonal).
        """
        delta = self.full_delta(dvar)
        r = np.zeros(self.n_rows)
        J = np.zeros((self.n_rows, len(self.variables))) if jac else None
        for idx, E, d, side in self._groups:
            nv, deg = E.shape
            Rj = rotation_matrices(d.reshape(-1, 3), (side * delta[E]).ravel()).reshape(
                nv, deg, 3, 3)
            A = np.empty((nv, deg + 1, 3, 3))
            A[:, 0] = np.eye(3)
            for j in range(deg):
                A[:, j + 1] = A[:, j] @ Rj[:, j]
            P = A[:, deg]
            rows = 3 * idx
            r[(rows[:, None] + np.arange(3)).ravel()] = _vee_skew(P).ravel()
            if J is None:
                continue
            w = side[..., None] * np.einsum("vjab,vjb->vja", A[:, :deg], d)
            g = _vee_skew(_cross_mat(w) @ P[:, None])            # (nv, deg, 3)
            c = self._col[E]
            ok = c >= 0
            vi, jj = np.nonzero(ok)
            for a in range(3):
                np.add.at(J, (rows[vi] + a, c[vi, jj]), g[vi, jj, a])
        o = self.n_vertex_rows
        for faces, edges in self._holes:
            Rh, ph = hinge_transforms(self.mesh, faces, edges, delta[edges])
            x = self.mesh.vertices_coords
            ev = self.mesh.edges_vertices[edges]
            a0 = x[ev[:, 0]]
            dd = x[ev[:, 1]] - a0
            dd /= np.maximum(np.linalg.norm(dd, axis=1), 1e-300)[:, None]
            sd = np.where(self.mesh.edges_faces[edges, 0] == faces, -1.0, 1.0)
            R, p = np.eye(3), np.zeros(3)
            om, qq = [], []
            for k in range(len(edges)):
                om.append(sd[k] * (R @ dd[k]))
                qq.append(R @ a0[k] + p)
                p = R @ ph[k] + p
                R = R @ Rh[k]
            r[o:o + 3] = _vee_skew(R)
            r[o + 3:o + 6] = p / self.scale
            if J is not None:
                for k, e in enumerate(edges):
                    c = self._col[e]
                    if c < 0:
                        continue
                    w, q = om[k], qq[k]
                    J[o:o + 3, c] += _vee_skew(_cross_mat(w) @ R)
                    J[o + 3:o + 6, c] += (np.cross(w, p) + np.cross(q, w)) / self.scale
            o += 6
        return r, J

    def second_order(self, omega: ArrayLike, jac: bool = True, at: ArrayLike | None = None
                     ) -> tuple[NDArray[np.float64], sp.csr_matrix | None]:
        """Second-order closure term ``q(ω)`` (vertex rows) at the reference state.

        Along ``δ(ε) = δ₀ + ε ω + ε²/2 ω̈`` from a closed state ``δ₀`` (``at``, default the
        reference state) the loop products are
        ``exp(ε J ω + ε²/2 (J ω̈ + q(ω)) + O(ε³))`` (Baker–Campbell–Hausdorff) with
        ``q_v(ω) = Σ_{i<j} ω_i ω_j w_i × w_j`` over the creases of vertex ``v``.

        Returns
        -------
        q : (3 v,) float64
        dq : (3 v, k) sparse or None
            ``∂q/∂ω``.
        """
        om = self.full_delta(omega)
        delta = None if at is None else self.full_delta(at)
        q = np.zeros(self.n_vertex_rows)
        rr: list[NDArray[np.int64]] = []
        cc: list[NDArray[np.int64]] = []
        vv: list[NDArray[np.float64]] = []
        for idx, E, d, side in self._groups:
            w = side[..., None] * d                                  # (nv, deg, 3)
            if delta is not None:   # crease directions carried by the rotations before them
                nv, deg = E.shape
                Rj = rotation_matrices(d.reshape(-1, 3), (side * delta[E]).ravel()).reshape(
                    nv, deg, 3, 3)
                A = np.tile(np.eye(3), (nv, 1, 1))
                ws = np.empty_like(w)
                for j in range(deg):
                    ws[:, j] = np.einsum("vab,vb->va", A, w[:, j])
                    A = A @ Rj[:, j]
                w = ws
            W = om[E][..., None] * w
            S = np.cumsum(W, axis=1) - W                              # Σ_{i<j}
            rows = 3 * idx
            q[(rows[:, None] + np.arange(3)).ravel()] = np.cross(S, W).sum(1).ravel()
            if not jac:
                continue
            T = W.sum(1, keepdims=True) - S - W                       # Σ_{j>k}
            g = np.cross(S - T, w)
            c = self._col[E]
            vi, jj = np.nonzero(c >= 0)
            for a in range(3):
                rr.append(rows[vi] + a)
                cc.append(c[vi, jj])
                vv.append(g[vi, jj, a])
        if not jac:
            return q, None
        shape = (self.n_vertex_rows, len(self.variables))
        dq = sp.csr_matrix((np.concatenate(vv), (np.concatenate(rr), np.concatenate(cc))),
                           shape=shape) if rr else sp.csr_matrix(shape)
        return q, dq


def _one_thread() -> Any:
    """Single-threaded BLAS for the small dense factorisations here.

    The matrices are a few hundred rows; threaded LAPACK gains nothing at that size
    and is 20× slower when the cores are shared (measured on the 2-core build host:
    SVD of a 390 × 466 matrix 0.24 s on one thread, 5.8 s on two).
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        from contextlib import nullcontext
        return nullcontext()
    return threadpool_limits(1)


def rank_at_gap(s: ArrayLike, shape: tuple[int, int]) -> tuple[int, float]:
    """Numerical rank of a matrix from its singular values, cut at the widest gap.

    A fixed relative threshold flips the rank whenever a singular value sits next to it
    (at a singular state of a crease pattern a cluster of values from the noise of the
    solve that led there straddles any fixed threshold). Here the cut is placed where
    the spectrum drops most, measured in decades and clipped to the band
    ``[eps · max(r, k), _RANK_BAND_TOP]`` of the largest value: values above the band
    always count, values below its floor never do.

    Parameters
    ----------
    s : (p,) float
        Singular values, descending (``p = min(r, k)``).
    shape : (int, int)
        ``(r, k)`` of the matrix (sets the round-off floor).

    Returns
    -------
    rank : int
    margin : float
        Decades by which the chosen gap is wider than the next widest one (``inf`` when
        no other cut is possible); below :data:`RANK_MARGINAL_DECADES` the decision is
        marginal.
    """
    sv = np.asarray(s, dtype=np.float64)
    if sv.size == 0 or not sv[0] > 0:
        return 0, np.inf
    t = sv / sv[0]
    floor = np.finfo(np.float64).eps * max(shape)
    hi = max(_RANK_BAND_TOP, floor)
    upper = np.minimum(t, hi)                          # cut c keeps t[:c]; t[c-1] above
    lower = np.maximum(np.r_[t[1:], 0.0], floor)       # ... and t[c] below
    with np.errstate(divide="ignore"):
        gaps = np.where(upper > lower, np.log10(upper) - np.log10(lower), -np.inf)
    best = int(np.argmax(gaps))                        # first of equal gaps: lower rank
    if not np.isfinite(gaps[best]):                    # everything above the band
        return int(sv.size), np.inf
    rest = np.delete(gaps, best)
    margin = float(gaps[best] - rest.max()) if rest.size and np.isfinite(rest.max()) \
        else np.inf
    return best + 1, margin


def _svd_full(J: NDArray[np.float64]) -> tuple[int, NDArray[np.float64], NDArray[np.float64],
                                               NDArray[np.float64], tuple[Any, Any, Any],
                                               float]:
    """Rank, null-space basis (k, d), left null basis (r, l), singular values, the
    truncated factors ``(U_r, s_r, V_r)`` of the pseudo-inverse and the margin of the
    rank decision (decades, :func:`rank_at_gap`) of ``J`` (r, k)."""
    r, k = J.shape
    if r == 0:
        return 0, np.eye(k), np.zeros((0, 0)), np.zeros(0), (np.zeros((0, 0)), np.zeros(0),
                                                             np.zeros((k, 0))), np.inf
    with _one_thread():
        U, s, Vt = sla.svd(J, full_matrices=True, lapack_driver="gesdd")
    rank, margin = rank_at_gap(s, (r, k))
    return (rank, Vt[rank:].T, U[:, rank:], s, (U[:, :rank], s[:rank], Vt[:rank].T),
            margin)


def _newton(cons: LoopConstraints, dv: NDArray[np.float64], tol: float, max_iter: int,
            pinv: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None
            = None) -> tuple[NDArray[np.float64], bool, float]:
    """Minimum-norm Newton steps ``δ ← δ − J⁺ r`` onto the closure manifold.

    With ``pinv = (U_r, s_r, V_r)`` (the truncated SVD of a nearby Jacobian, e.g. at the
    start of the step) chord steps reuse it while they contract by at least 4×; then
    full Newton steps (a least-squares solve at each iterate) finish.
    """
    x = dv.copy()
    r, _ = cons.evaluate(x, jac=False)
    err = float(np.abs(r).max()) if r.size else 0.0
    if pinv is not None:
        U, s, V = pinv
        for _ in range(max_iter):
            if err <= tol:
                return x, True, err
            xt = x - V @ ((U.T @ r) / s)
            rt, _ = cons.evaluate(xt, jac=False)
            et = float(np.abs(rt).max())
            if not et < 0.25 * err:
                break
            x, r, err = xt, rt, et
    best = np.inf
    worse = 0
    for _ in range(max_iter + 1):
        if err <= tol:
            return x, True, err
        if not np.isfinite(err):
            break
        if err >= best:
            worse += 1
            if worse >= 2:
                break
        best = min(best, err)
        _, J = cons.evaluate(x)
        assert J is not None
        x = x - _min_norm_solve(J, r)
        r, _ = cons.evaluate(x, jac=False)
        err = float(np.abs(r).max()) if r.size else 0.0
    return x, err <= tol, err


def _min_norm_solve(J: NDArray[np.float64], r: NDArray[np.float64]) -> NDArray[np.float64]:
    """``Jᵀ (J Jᵀ + εI)⁻¹ r``: the (regularised) minimum-norm solution of ``J x = r``.

    ``J`` is very sparse (a crease enters the rows of its two end vertices only), so the
    normal matrix is factorised with SuperLU; ε = 1e-12 of its mean diagonal keeps it
    regular where constraints are redundant (its effect on the step is below the
    Newton tolerance, and Newton iterates it away).
    """
    Js = sp.csr_matrix(J)
    A = (Js @ Js.T).tocsc()
    dg = A.diagonal()
    eps = 1e-12 * max(float(dg.mean()) if dg.size else 1.0, 1e-300)
    A = A + eps * sp.identity(A.shape[0], format="csc")
    y = spla.splu(A).solve(r)
    return np.asarray(Js.T @ y)
