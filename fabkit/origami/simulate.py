"""General rigid-origami simulation (Tachi 2009, "Simulation of rigid origami").

The variables are the fold angles ρ of the hinges (every edge joining two facets that
may rotate: ``M``, ``V``, ``U``, and ``F`` facet diagonals when the facets may bend).
Around every interior vertex the rotations about the crease directions, composed
across the facet sectors, must give the identity (loop closure)::

    F_v(ρ) = χ_1 χ_2 ... χ_k = I,    χ_j = rotation about crease j by its change of ρ_j

Three rows per vertex (the skew part of ``F_v``); multiply connected meshes (cylinders)
add six rows (rotation and translation) per hole loop. The Jacobian is exact: the
derivative of ``F_v`` by ρ_j is ``[w_j]× F_v`` with ``w_j`` crease j's direction carried
by the rotations before it. A step projects the driving fold-angle velocity on the null
space of the Jacobian (SVD: rank and basis in one factorisation), moves along it and
returns to the constraint manifold by minimum-norm Newton steps; a step whose Newton
fails is halved. The flat state is a singular point (all crease directions in one
plane, rank drops): the path leaves it along a first-order flex that also satisfies the
second-order closure conditions (``J ω̈ + q(ω) = 0``), found by least squares on the
null space with the mountain/valley signs as constraints; when there is none the
pattern is refused as rigid (a single square twist, a hypar of rigid quads).

The path stops with a named reason: the target reached, a crease flat-folded (|ρ| = π),
a bifurcation (the rank of the Jacobian changes), facets that collide, a target that
cannot be reached (the projected drive vanishes), a crease folding against its
assignment, a stall (Newton fails at the smallest step) or the step limit.

:func:`simulate` returns a :class:`FoldPath` (immutable: fold angles and vertex
positions per step, the stop reason); :class:`PathMotion` gives it the ``fold(t)`` /
``fold_angles(t)`` interface of :class:`fabkit.origami.Motion` for thickening and
exporters.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from fabkit._util.caching import readonly
from fabkit.errors import GeometryError, InvalidInput, format_ids
from fabkit.origami.kinematics import boundary_strips, rotation_matrices
from fabkit.origami.positions import FacetTree, hinge_transforms
from fabkit.origami.triangulate import facet_triangles, triangulate

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.origami.crease import CreaseMesh

__all__ = ["STOP_REASONS", "FoldPath", "LoopConstraints", "PathMotion", "RigidityReport",
           "check_rigid_foldability", "facet_edge_lengths", "motion_for", "path_parameter",
           "simulate"]

#: Why a simulated path ended.
STOP_REASONS = ("target", "flat-folded", "bifurcation", "collision", "unreachable",
                "assignment", "stalled", "steps")
_RANK_RTOL = 1e-8      # singular values below this fraction of the largest count as zero
_SECOND_ORDER_TOL = 1e-8   # |q| of a second-order flex (unit first-order velocity)
_TRIAL_TOL = 1e-3          # candidates up to this second-order residual get a trial fold
_TRIAL_STEPS = (1e-2, 3e-3, 1e-3)   # trial fold steps (rad) that must all close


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


def _svd(J: NDArray[np.float64]) -> tuple[int, NDArray[np.float64], NDArray[np.float64],
                                          NDArray[np.float64]]:
    """Rank, null-space basis (k, d), left null basis (r, l) and singular values of ``J``."""
    return _svd_full(J)[:4]


def _svd_full(J: NDArray[np.float64]) -> tuple[int, NDArray[np.float64], NDArray[np.float64],
                                               NDArray[np.float64], tuple[Any, Any, Any]]:
    """:func:`_svd` plus the truncated factors ``(U_r, s_r, V_r)`` of the pseudo-inverse."""
    r, k = J.shape
    if r == 0:
        return 0, np.eye(k), np.zeros((0, 0)), np.zeros(0), (np.zeros((0, 0)), np.zeros(0),
                                                             np.zeros((k, 0)))
    with _one_thread():
        U, s, Vt = sla.svd(J, full_matrices=True, lapack_driver="gesdd")
    top = float(s[0]) if s.size else 0.0
    rank = int((s > _RANK_RTOL * max(top, 1e-300)).sum()) if top > 0 else 0
    return rank, Vt[rank:].T, U[:, rank:], s, (U[:, :rank], s[:rank], Vt[:rank].T)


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


@dataclass(frozen=True)
class RigidityReport:
    """First- and second-order rigidity of a crease mesh at its reference state.

    Attributes
    ----------
    first_order_dof : int
        Dimension of the null space of the closure Jacobian (infinitesimal flexes).
    rank : int
        Rank of the closure Jacobian.
    foldable : bool
        A first-order flex that respects the mountain/valley signs and extends to
        second order exists.
    omega : (k,) float64 or None
        That flex (unit ∞-norm) over :attr:`variables`.
    omega2 : (k,) float64 or None
        Its second-order velocity ``ω̈`` (minimum norm).
    residual : float
        Smallest ``max(|U⊥ᵀ q(ω)|, sign violation)`` found over unit flexes.
    variables : (k,) int64
        Hinge edges.
    reason : str
        Why the pattern is rigid (empty when foldable).
    """

    first_order_dof: int
    rank: int
    foldable: bool
    omega: NDArray[np.float64] | None
    omega2: NDArray[np.float64] | None
    residual: float
    variables: NDArray[np.int64]
    reason: str


def _signs_of(mesh: CreaseMesh, edges: NDArray[np.int64]) -> NDArray[np.float64]:
    a = mesh.edges_assignment[edges]
    return np.where(a == "V", 1.0, np.where(a == "M", -1.0, 0.0))


def _second_order_flex(cons: LoopConstraints, signs: NDArray[np.float64],
                       prefer: NDArray[np.float64] | None, starts: int, seed: int,
                       at: NDArray[np.float64] | None = None
                       ) -> tuple[int, int, list[tuple[float, NDArray[np.float64]]],
                                  NDArray[np.float64]]:
    """Search a unit first-order flex ``ω = N z`` with ``U⊥ᵀ q(ω) = 0`` and sign(ω) = signs."""
    x0 = np.zeros(len(cons.variables)) if at is None else at
    _, Jf = cons.evaluate(x0)
    assert Jf is not None
    rank, N, _, _ = _svd(Jf)
    Jv = Jf[:cons.n_vertex_rows]
    _, _, Ul, _ = _svd(Jv)
    d = N.shape[1]
    if d == 0:
        return 0, rank, [], N
    signed = np.nonzero(signs != 0)[0]
    sN = signs[signed, None] * N[signed]
    if Ul.shape[1] == 0 and not signed.size:
        # no second-order rows and no assignment to respect: every first-order flex
        # extends (the one closest to ``prefer`` when given)
        z = N.T @ prefer if prefer is not None and np.linalg.norm(N.T @ prefer) > 1e-12 \
            else np.eye(d)[0]
        return d, rank, [(0.0, N @ (z / np.linalg.norm(z)))], N

    def fun(z: NDArray[np.float64]) -> NDArray[np.float64]:
        n = float(np.linalg.norm(z)) or 1e-300
        om = N @ z
        q, _ = cons.second_order(om, jac=False, at=at)
        g = Ul.T @ q / n ** 2
        h = np.minimum(0.0, sN @ z) / n
        return np.concatenate([g, h])

    def jac(z: NDArray[np.float64]) -> NDArray[np.float64]:
        n = float(np.linalg.norm(z)) or 1e-300
        om = N @ z
        q, dq = cons.second_order(om, jac=True, at=at)
        assert dq is not None
        G = Ul.T @ q
        dg = (np.asarray((dq.T @ Ul).T) @ N) / n ** 2 - 2.0 * np.outer(G, z) / n ** 4
        s = sN @ z
        act = s < 0
        dh = np.zeros((len(s), d))
        dh[act] = sN[act] / n - np.outer(s[act], z) / n ** 3
        return np.vstack([dg, dh])

    rng = np.random.default_rng(seed)
    z0s: list[NDArray[np.float64]] = []
    if prefer is not None and np.linalg.norm(N.T @ prefer) > 1e-12:
        z0s.append(N.T @ prefer)
    if signed.size:  # the flex closest to folding every crease its assigned way
        z0s.append(N.T @ np.where(signs != 0, signs, 0.0))
    z0s += [np.asarray(rng.standard_normal(d), dtype=np.float64) for _ in range(starts)]
    cands: list[tuple[float, NDArray[np.float64]]] = []
    for z0 in z0s:
        if np.linalg.norm(z0) < 1e-12:
            continue
        z0 = z0 / np.linalg.norm(z0)
        meth = "lm" if len(Ul.T) + len(signed) >= d else "trf"
        with _one_thread():
            sol = least_squares(fun, z0, jac=jac, method=meth, xtol=1e-15, ftol=1e-15,
                                gtol=1e-15, max_nfev=100 if meth == "trf" else 300)
        res = float(np.abs(fun(sol.x)).max()) if sol.x.size else np.inf
        cands.append((res, N @ (sol.x / np.linalg.norm(sol.x))))
        if res <= _SECOND_ORDER_TOL:
            break
    cands.sort(key=lambda c: c[0])
    if prefer is not None:
        good = [c for c in cands if c[0] <= _SECOND_ORDER_TOL]
        if good:
            best = max(good, key=lambda c: float(c[1] @ prefer))
            cands = [best] + [c for c in cands if c is not best]
    return d, rank, cands, N


def check_rigid_foldability(mesh: CreaseMesh, *, facets: str = "rigid",
                            respect_assignment: bool = True, starts: int = 8,
                            seed: int = 0, prefer: ArrayLike | None = None) -> RigidityReport:
    """Is the reference state of ``mesh`` the start of a rigid folding motion?

    First order: the null space of the closure Jacobian. Second order: a flex ``ω`` of
    it for which ``q(ω)`` lies in the range of the Jacobian (the second-order closure
    equations have a solution ``ω̈``), with ``ω`` folding every ``M`` crease
    mountain-wise and every ``V`` crease valley-wise when ``respect_assignment``. The
    search is a seeded multi-start least-squares on the unit sphere of the null space;
    a flex is accepted when its residual is below 1e-8 (exact flexes converge to
    round-off, rigid patterns stay orders of magnitude above).

    Parameters
    ----------
    mesh : CreaseMesh
    facets : {"rigid", "flexible"}
        Whether ``F`` edges (facet diagonals) are held (rigid facets) or free hinges.
    respect_assignment : bool
    starts, seed : int
        Random starts of the search and their seed.
    prefer : (m,) float, optional
        A fold-angle velocity per edge; among the flexes found the one closest to it
        is returned.
    """
    var = _variables(mesh, facets)
    cons = LoopConstraints(mesh, var)
    pv = None if prefer is None else np.asarray(prefer, dtype=np.float64)[var]
    return _flex_at(cons, respect_assignment, pv, starts, seed, None)


def _flex_at(cons: LoopConstraints, respect_assignment: bool,
             pv: NDArray[np.float64] | None, starts: int, seed: int,
             at: NDArray[np.float64] | None) -> RigidityReport:
    """:func:`check_rigid_foldability` at the closed state ``at`` (variable changes)."""
    var = cons.variables
    mesh = cons.mesh
    x0 = np.zeros(len(var)) if at is None else np.asarray(at, dtype=np.float64)
    rho0 = mesh.reference_fold_angles[var] + x0
    signs = _signs_of(mesh, var) if respect_assignment else np.zeros(len(var))
    d, rank, cands, _ = _second_order_flex(cons, signs, pv, starts, seed, at)
    if d == 0:
        return RigidityReport(0, rank, False, None, None, np.inf, readonly(var),
                              "first-order rigid: the closure Jacobian has full column rank, "
                              "no crease can move")
    _, J = cons.evaluate(x0)
    assert J is not None
    best_res = cands[0][0] if cands else np.inf
    signed = signs != 0
    for res, om in cands[:3]:
        if res > _TRIAL_TOL:
            break
        for sgn in ((1.0,) if respect_assignment else (1.0, -1.0)):
            o = sgn * om / np.abs(om).max()
            q, _ = cons.second_order(o, jac=False, at=at)
            rhs = np.zeros(cons.n_rows)
            rhs[:cons.n_vertex_rows] = -q
            with _one_thread():
                o2 = sla.lstsq(J, rhs, cond=_RANK_RTOL)[0]
            # a trial fold: the flex must lead to closed folded states at shrinking steps
            ok = True
            for h in _TRIAL_STEPS:
                x, conv, _ = _newton(cons, x0 + h * o + 0.5 * h * h * o2, 1e-12, 30)
                moved = float(np.abs(x - x0).max())
                wrong = bool(np.any(signs[signed] * (rho0 + x - x0)[signed]
                                    < np.minimum(0.0, signs[signed] * rho0[signed]) - 1e-3 * h))
                if not conv or moved < 0.5 * h or wrong:
                    ok = False
                    break
            if ok:
                return RigidityReport(d, rank, True, readonly(o), readonly(o2), float(res),
                                      readonly(var), "")
    why = (f"second-order rigid: none of the {d} first-order flexes extends to a folding "
           f"motion{' with the mountain/valley assignment' if respect_assignment else ''} "
           f"(smallest second-order residual {best_res:.2e}; trial steps of "
           f"{', '.join(f'{h:g}' for h in _TRIAL_STEPS)} rad do not close)")
    return RigidityReport(d, rank, False, None, None, float(best_res), readonly(var), why)


def _variables(mesh: CreaseMesh, facets: str) -> NDArray[np.int64]:
    if facets not in ("rigid", "flexible"):
        raise InvalidInput(f"facets must be 'rigid' (F edges held) or 'flexible' (F edges "
                           f"bend), got {facets!r}")
    adj = mesh.face_adjacency
    asg = mesh.edges_assignment[adj[:, 2]]
    keep = np.isin(asg, ("M", "V", "U") + (("F",) if facets == "flexible" else ()))
    return np.unique(adj[keep, 2]).astype(np.int64)


# ---------------------------------------------------------------------- collisions
def _seg_tri(p0: NDArray[np.float64], p1: NDArray[np.float64], a: NDArray[np.float64],
             b: NDArray[np.float64], c: NDArray[np.float64], eps: float) -> NDArray[np.bool_]:
    """Segments p0→p1 crossing the interiors of triangles abc (Möller–Trumbore, vectorised)."""
    e1, e2, dv = b - a, c - a, p1 - p0
    h = np.cross(dv, e2)
    det = np.einsum("ij,ij->i", e1, h)
    scale = np.linalg.norm(dv, axis=1) * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    ok = np.abs(det) > 1e-9 * np.maximum(scale, 1e-300)
    f = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p0 - a
    u = f * np.einsum("ij,ij->i", s, h)
    q = np.cross(s, e1)
    v = f * np.einsum("ij,ij->i", dv, q)
    w = f * np.einsum("ij,ij->i", e2, q)
    return ok & (u > eps) & (v > eps) & (u + v < 1 - eps) & (w > eps) & (w < 1 - eps)


class _Collider:
    """Facet-facet intersection test of a posed crease mesh (triangles of every facet)."""

    def __init__(self, mesh: CreaseMesh) -> None:
        tris, owner = facet_triangles(mesh)
        self.tris, self.owner = tris, owner
        self.mesh = mesh
        # facet pairs sharing an edge never collide before |ρ| = π (excluded)
        adj = mesh.face_adjacency
        nf = mesh.n_faces
        self._adjacent = set((adj[:, 0] * nf + adj[:, 1]).tolist()) | set(
            (adj[:, 1] * nf + adj[:, 0]).tolist())

    def first_collision(self, x: NDArray[np.float64]) -> tuple[int, int] | None:
        """The first pair of facets (ids) whose interiors cross, or None."""
        from scipy.spatial import cKDTree
        T = x[self.tris]                                  # (t, 3, 3)
        cen = T.mean(1)
        T = cen[:, None] + (1 - 1e-7) * (T - cen[:, None])   # facets sharing a vertex
        rad = np.linalg.norm(T - cen[:, None], axis=2).max(1)
        pairs = cKDTree(cen).query_pairs(2.0 * float(rad.max()), output_type="ndarray")
        if len(pairs) == 0:
            return None
        i, j = pairs[:, 0], pairs[:, 1]
        fi, fj = self.owner[i], self.owner[j]
        nf = self.mesh.n_faces
        keep = (fi != fj) & ~np.isin(fi * nf + fj, np.fromiter(self._adjacent, np.int64))
        keep &= np.linalg.norm(cen[i] - cen[j], axis=1) <= rad[i] + rad[j]
        i, j = i[keep], j[keep]
        if i.size == 0:
            return None
        hit = np.zeros(len(i), dtype=bool)
        for A, B in ((i, j), (j, i)):
            for k in range(3):
                hit |= _seg_tri(T[A, k], T[A, (k + 1) % 3], T[B, 0], T[B, 1], T[B, 2], 1e-9)
        if not hit.any():
            return None
        h = int(np.nonzero(hit)[0][0])
        a, b = int(self.owner[i[h]]), int(self.owner[j[h]])
        return (min(a, b), max(a, b))


# ---------------------------------------------------------------------- the path
@dataclass(frozen=True)
class FoldPath:
    """A simulated rigid folding path (immutable).

    Attributes
    ----------
    mesh : CreaseMesh
        The mesh simulated (triangulated where its facets needed it).
    fold_angles : (s, m) float64
        Signed fold angle of every edge at every step (radians, valley positive).
    positions : (s, n, 3) float64
        Vertex positions at every step (model units).
    closure : (s,) float64
        Largest loop-closure residual at every step.
    rank : (s,) int64
        Rank of the closure Jacobian at every step.
    variables : (k,) int64
        The hinge edges (free fold angles).
    stop : str
        One of :data:`STOP_REASONS`.
    message : str
        The stop reason in words (which crease, which facets, ...).
    stop_ids : tuple of int
        Edges or facets the stop names.
    """

    mesh: CreaseMesh
    fold_angles: NDArray[np.float64]
    positions: NDArray[np.float64]
    closure: NDArray[np.float64]
    rank: NDArray[np.int64]
    variables: NDArray[np.int64]
    stop: str
    message: str
    stop_ids: tuple[int, ...] = ()

    @property
    def n_steps(self) -> int:
        """Number of states on the path (the start included)."""
        return len(self.fold_angles)

    def motion(self) -> PathMotion:
        """The path as a ``fold(t)`` / ``fold_angles(t)`` motion, ``t ∈ [0, π]``."""
        return PathMotion(self)


class PathMotion:
    """A :class:`FoldPath` with the interface of :class:`fabkit.origami.Motion`.

    The folding parameter ``t ∈ [0, π]`` runs along the path in proportion to its
    steps (0 the start, π the end). ``fold_angles(t)`` interpolates linearly between
    the two neighbouring states (exact at the states, within O(h²) between);
    ``fold(t)`` returns the interpolated state projected back on the constraint
    manifold (minimum-norm Newton), so its facets are rigid to round-off.

    Also carries ``vertices``, ``faces``, ``edges`` and ``assignment`` of the simulated
    mesh, so :func:`fabkit.thickening.thicken` takes it in place of a crease mesh.
    """

    def __init__(self, path: FoldPath) -> None:
        self.path = path
        self.mesh = path.mesh
        self._ref = path.mesh.reference_fold_angles
        self._cons = LoopConstraints(path.mesh, path.variables)
        self._tree = FacetTree(path.mesh)
        self.vertices = path.mesh.vertices
        self.faces = path.mesh.faces
        self.edges = path.mesh.edges
        self.assignment = path.mesh.assignment
        self.units = path.mesh.units

    def _where(self, t: float) -> tuple[int, float]:
        v = float(t)
        if not np.isfinite(v) or v < 0 or v > np.pi:
            raise InvalidInput(f"folding parameter t must be in [0, pi] along the path, got {t!r}")
        s = v / np.pi * (self.path.n_steps - 1)
        i = min(int(np.floor(s)), max(self.path.n_steps - 2, 0))
        return i, s - i

    def fold_angles(self, t: float) -> NDArray[np.float64]:
        """(m,) signed fold angles at ``t`` (linear between the path's states)."""
        i, f = self._where(t)
        A = self.path.fold_angles
        if self.path.n_steps == 1:
            return A[0].copy()
        return (1 - f) * A[i] + f * A[i + 1]

    def _delta(self, t: float) -> NDArray[np.float64]:
        f = self._where(t)[1]
        rho = self.fold_angles(t)
        dv = (rho - self._ref)[self.path.variables]
        if 0 < f < 1:
            dv = _newton(self._cons, dv, tol=1e-12, max_iter=20)[0]
        return self._cons.full_delta(dv)

    def facet_transforms(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Rigid motion ``x ↦ R[f] x + p[f]`` of every facet at ``t``."""
        return self._tree.transforms(self._delta(t))

    def fold(self, t: float) -> NDArray[np.float64]:
        """(n, 3) vertex positions at ``t`` (model units)."""
        i, f = self._where(t)
        if f == 0.0 or self.path.n_steps == 1:
            return self.path.positions[i].copy()
        if f == 1.0:
            return self.path.positions[i + 1].copy()
        return self._tree.positions(self._delta(t))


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


def _drive_vector(mesh: CreaseMesh, var: NDArray[np.int64], drive: Any
                  ) -> NDArray[np.float64]:
    """(k,) driving velocity over the variables from edge ids or an {edge: rate} map."""
    col = {int(e): i for i, e in enumerate(var)}
    out = np.zeros(len(var))
    items: list[tuple[int, float]]
    if isinstance(drive, Mapping):
        items = [(int(e), float(r)) for e, r in drive.items()]
    else:
        ids = np.atleast_1d(np.asarray(drive))
        if ids.dtype.kind not in "iu":
            raise InvalidInput(f"drive must be edge ids or a mapping edge -> rate, got {drive!r}")
        ok = (ids >= 0) & (ids < mesh.n_edges)
        sg = np.ones(len(ids))
        sg[ok] = _signs_of(mesh, ids[ok].astype(np.int64))
        items = [(int(e), float(s) if s != 0 else 1.0) for e, s in zip(ids, sg)]
    bad = [e for e, _ in items if e not in col]
    if bad:
        raise InvalidInput(f"drive edges {format_ids(bad)} are not hinges of the mesh (they "
                           "must join two facets and be M, V or U, or F with facets="
                           "'flexible')", ids=bad, kind="edges")
    for e, rate in items:
        out[col[e]] = rate
    if not np.any(out):
        raise InvalidInput("drive gives no non-zero fold rate; name driving creases")
    return out


def simulate(mesh: CreaseMesh, *, drive: Sequence[int] | Mapping[int, float] | None = None,
             target: ArrayLike | None = None, step: float = 0.05, max_steps: int = 200,
             facets: str = "rigid", triangulate_facets: str = "nonplanar",
             tol: float = 1e-12, min_step: float = 1e-4, collisions: bool = True,
             respect_assignment: bool = True, stop_at_bifurcation: bool = True,
             seed: int = 0) -> FoldPath:
    """Fold a crease mesh rigidly along a path from its reference state (Tachi 2009).

    Parameters
    ----------
    mesh : CreaseMesh
        Any crease mesh (vertices of any degree, polygonal facets). Non-planar facets
        (or all non-triangular ones with ``triangulate_facets="all"``) are split into
        triangles whose diagonals are ``F`` edges.
    drive : sequence of int or mapping int -> float, optional
        Driving creases (each folds the way of its assignment at rate 1) or an
        ``{edge: rate}`` map (rad per unit step). Each step is the least-norm motion of
        the mechanism that realises these rates (least squares when it cannot).
    target : (m,) float, optional
        Target fold angle per edge (radians, NaN = free); each step moves along the
        projection of ``target − ρ`` on the null space. Default when neither is given:
        the FOLD target angles (``edges_fold_angle``) where known, else ±π for ``V`` /
        ``M`` creases.
    step : float
        Largest fold-angle change per step (radians).
    max_steps : int
    facets : {"rigid", "flexible"}
        ``F`` edges held at their reference angle or free (bending facets).
    triangulate_facets : {"nonplanar", "all", "none"}
    tol : float
        Newton target for the closure residual ``|r|∞``.
    min_step : float
        Halving a failing step below this stops the path (``"stalled"``).
    collisions : bool
        Stop when two facets cross.
    respect_assignment : bool
        Stop when a crease folds against its mountain/valley letter (beyond 1e-4 rad).
    stop_at_bifurcation : bool
        Stop where the rank of the closure Jacobian drops (it rises while flat parts of a
        pattern start to fold, which is no bifurcation).
    seed : int
        Seed of the second-order search at a flat start.

    Returns
    -------
    FoldPath

    Raises
    ------
    InvalidInput
        Bad parameters, unknown drive edges, a target of the wrong length.
    GeometryError
        A pattern that cannot fold rigidly from its reference state (first- or
        second-order rigid; the message says which and what to try).
    """
    from fabkit.origami.crease import CreaseMesh as _CM
    if not isinstance(mesh, _CM):
        raise InvalidInput(f"simulate needs a CreaseMesh, got {type(mesh).__name__}")
    if not (np.isfinite(step) and 0 < step <= 0.5):
        raise InvalidInput(f"step must be in (0, 0.5] rad, got {step!r}")
    if int(max_steps) < 1:
        raise InvalidInput(f"max_steps must be >= 1, got {max_steps!r}")
    if triangulate_facets not in ("nonplanar", "all", "none"):
        raise InvalidInput("triangulate_facets must be 'nonplanar', 'all' or 'none', got "
                           f"{triangulate_facets!r}")
    m0 = mesh.n_edges
    if triangulate_facets != "none":
        mesh = triangulate(mesh, which=triangulate_facets)
    var = _variables(mesh, facets)
    if var.size == 0:
        raise GeometryError("the crease mesh has no hinge that can fold (no M, V or U edge "
                            "between two facets)")
    goal = _Goal(mesh, var, m0, drive, target)
    walk = _Walk(mesh, var, goal, step=float(step), tol=tol, min_step=min_step,
                 collisions=collisions, respect_assignment=respect_assignment,
                 stop_at_bifurcation=stop_at_bifurcation)
    walk.leave_flat_start(facets, seed)
    walk.run(int(max_steps), seed)
    return walk.path()


class _Goal:
    """Where a path goes: a driving velocity over the variables, or a target state.

    ``dvec`` (k,) the driving rates, or ``tgt`` (k,) the target fold angles (NaN = free);
    exactly one is set.
    """

    def __init__(self, mesh: CreaseMesh, var: NDArray[np.int64], m0: int, drive: Any,
                 target: ArrayLike | None) -> None:
        self.ref = mesh.reference_fold_angles[var]
        self.tgt: NDArray[np.float64] | None = None
        self.dvec: NDArray[np.float64] | None = None
        if drive is not None and target is not None:
            raise InvalidInput("give either drive (driving creases) or target (a state), "
                               "not both")
        if drive is not None:
            self.dvec = _drive_vector(mesh, var, drive)
            return
        full = np.full(mesh.n_edges, np.nan)
        if target is None:
            fa = mesh.edges_fold_angle
            full = np.where(np.isfinite(fa) & (np.abs(fa) > 0), fa, np.nan)
            asg = mesh.edges_assignment
            full = np.where(np.isnan(full) & (asg == "V"), np.pi, full)
            full = np.where(np.isnan(full) & (asg == "M"), -np.pi, full)
        else:
            t_in = np.asarray(target, dtype=np.float64).ravel()
            if t_in.shape[0] not in (m0, mesh.n_edges):
                raise InvalidInput(f"target must have one fold angle per edge ({m0}), got "
                                   f"{t_in.shape[0]}")
            full[:t_in.shape[0]] = t_in
        self.tgt = full[var]

    def preferred(self) -> NDArray[np.float64]:
        """(k,) the fold-angle change the goal asks for at the start (0 where free)."""
        if self.dvec is not None:
            return self.dvec
        assert self.tgt is not None
        return np.where(np.isnan(self.tgt), 0.0, self.tgt - self.ref)

    def direction(self, x: NDArray[np.float64], N: NDArray[np.float64]
                  ) -> tuple[NDArray[np.float64], float]:
        """The goal projected on the null space ``N`` at ``x``, and the goal's norm."""
        if self.dvec is not None:
            Nd = N[self.dvec != 0]
            y = np.linalg.lstsq(Nd, self.dvec[self.dvec != 0], rcond=1e-10)[0]
            return N @ y, float(np.linalg.norm(self.dvec))
        assert self.tgt is not None
        g = np.where(np.isnan(self.tgt), 0.0, self.tgt - (self.ref + x))
        return N @ (N.T @ g), float(np.linalg.norm(g))


class _Walk:
    """The stepping of :func:`simulate`: predictor along the projected goal, Newton back
    to the closure manifold, halving on failure, the stop tests after each step."""

    def __init__(self, mesh: CreaseMesh, var: NDArray[np.int64], goal: _Goal, *,
                 step: float, tol: float, min_step: float, collisions: bool,
                 respect_assignment: bool, stop_at_bifurcation: bool) -> None:
        self.mesh, self.var, self.goal = mesh, var, goal
        self.step, self.tol, self.min_step = step, tol, min_step
        self.respect_assignment = respect_assignment
        self.stop_at_bifurcation = stop_at_bifurcation
        self.cons = LoopConstraints(mesh, var)
        self.ref = mesh.reference_fold_angles[var]
        self.signs = _signs_of(mesh, var)
        self.tree = FacetTree(mesh)
        self.collider = _Collider(mesh) if collisions else None
        dv = np.zeros(len(var))
        r0, J0 = self.cons.evaluate(dv)
        assert J0 is not None
        err0 = float(np.abs(r0).max()) if r0.size else 0.0
        if err0 > 1e-8:
            raise GeometryError(f"the reference state does not close (residual {err0:.2e}); "
                                "its facets must have their true shape")
        self.states = [dv.copy()]
        self.ranks = [_svd(J0)[0]]
        self.clos = [err0]
        self.stop, self.message = "steps", ""
        self.stop_ids: tuple[int, ...] = ()
        self.om1: NDArray[np.float64] | None = None
        self.om2: NDArray[np.float64] | None = None   # set: leave a singular point
        self.rank_ref: int | None = None
        self.prev_dir: NDArray[np.float64] | None = None
        self.cur: Any = None                          # SVD at the current state
        self.h = step

    def leave_flat_start(self, facets: str, seed: int) -> None:
        """At a flat start (a singular point) find the second-order flex to leave along."""
        ref = self.ref
        flat = self.mesh.is_flat and not np.any((np.abs(ref) > 1e-9)
                                                & (np.abs(ref) < np.pi - 1e-9))
        if not flat:
            return
        pre = np.zeros(self.mesh.n_edges)
        pre[self.var] = self.goal.preferred()
        rep = check_rigid_foldability(self.mesh, facets=facets,
                                      respect_assignment=self.respect_assignment,
                                      seed=seed, prefer=pre)
        if not rep.foldable:
            raise GeometryError(
                f"the crease pattern cannot fold rigidly from its flat state: {rep.reason}; "
                "it needs facet bending (triangulate the facets and pass facets='flexible'), "
                "another mountain/valley assignment or more creases", ids=[], kind="edges")
        assert rep.omega is not None and rep.omega2 is not None
        self.om1, self.om2 = np.asarray(rep.omega), np.asarray(rep.omega2)

    def _end(self, stop: str, message: str, ids: Sequence[int] = ()) -> bool:
        self.stop, self.message = stop, message
        self.stop_ids = tuple(int(i) for i in ids)
        return False

    def _direction(self, x: NDArray[np.float64]
                   ) -> tuple[NDArray[np.float64], float] | None:
        """Unit (∞-norm) step direction and the remaining target gap; None at a stop."""
        if self.om2 is not None:          # leave the singular point to second order
            assert self.om1 is not None
            return self.om1, np.inf
        if self.cur is None:
            self.cur = _svd_full(self.cons.evaluate(x)[1])   # type: ignore[arg-type]
        base_dir, gnorm = self.goal.direction(x, self.cur[1])
        nd = float(np.abs(base_dir).max()) if base_dir.size else 0.0
        tgt = self.goal.tgt
        if tgt is not None:
            gap = np.where(np.isnan(tgt), 0.0, tgt - (self.ref + x))
            remaining = float(np.abs(gap).max())
            if remaining <= 1e-6:
                self._end("target", "the target state is reached")
                return None
            if nd <= 1e-9 * max(gnorm, 1e-300) or (
                    self.prev_dir is not None and float(base_dir @ self.prev_dir) < 0):
                self._end("unreachable",
                          f"the target cannot be reached: the mechanism's motion is "
                          f"orthogonal to it here (closest reachable state, largest "
                          f"remaining fold-angle gap {np.degrees(remaining):.3g}°)")
                return None
        else:
            remaining = np.inf
            if nd <= 1e-9 * max(gnorm, 1e-300):
                self._end("unreachable", "the driving creases cannot move any further (locked)")
                return None
        return base_dir / nd, remaining

    def _predict_correct(self, x: NDArray[np.float64], base_dir: NDArray[np.float64],
                         remaining: float) -> tuple[NDArray[np.float64], float] | None:
        """One step along ``base_dir`` (halved until Newton closes); None when it fails."""
        rho = self.ref + x
        om2 = self.om2
        while self.h >= self.min_step:
            h = self.h
            hs = min(h, remaining) if np.isfinite(remaining) else h
            dlt = hs * base_dir + (0.5 * hs * hs * om2 if om2 is not None else 0.0)
            # do not fold past ±π: shorten the step to land on it
            over = np.abs(rho + dlt) > np.pi
            if over.any():
                frac = np.min((np.pi * np.sign(dlt[over]) - rho[over]) / dlt[over])
                dlt = dlt * max(frac, 0.0)
            pinv = self.cur[4] if self.cur is not None and om2 is None else None
            xn, ok, err = _newton(self.cons, x + dlt, self.tol, 12, pinv)
            if ok:
                return xn, err
            self.h *= 0.5
        return None

    def _accept(self, xn: NDArray[np.float64], err: float,
                base_dir: NDArray[np.float64]) -> bool:
        """The stop tests of a closed step; records it. False when the path ends."""
        var = self.var
        rho_n = self.ref + xn
        if self.respect_assignment:
            wrong = np.nonzero(self.signs * rho_n < -1e-4)[0]
            if wrong.size:
                ids = var[wrong].tolist()
                return self._end("assignment", f"creases {format_ids(ids)} would fold against "
                                 "their mountain/valley assignment", ids)
        nxt_svd = _svd_full(self.cons.evaluate(xn)[1])   # type: ignore[arg-type]
        rk_n = nxt_svd[0]
        if self.collider is not None:
            hit = self.collider.first_collision(self.tree.positions(self.cons.full_delta(xn)))
            if hit is not None:
                return self._end("collision", f"facets {hit[0]} and {hit[1]} would intersect",
                                 hit)
        self.states.append(xn)
        self.ranks.append(rk_n)
        self.clos.append(err)
        if (self.om2 is None and self.rank_ref is not None and self.stop_at_bifurcation
                and rk_n < self.rank_ref):
            return self._end("bifurcation", f"the rank of the closure Jacobian drops from "
                             f"{self.rank_ref} to {rk_n} (a bifurcation point: several "
                             "folding modes meet)")
        if self.om2 is None:
            self.prev_dir = base_dir
        self.rank_ref = rk_n
        self.om2 = None
        self.cur = nxt_svd
        self.h = min(self.step, 1.5 * self.h)
        flat = np.abs(rho_n) >= np.pi - 1e-9
        if np.any(flat):
            e = var[flat].tolist()
            return self._end("flat-folded", f"creases {format_ids(e)} are folded flat "
                             "(|ρ| = 180°)", e)
        return True

    def run(self, max_steps: int, seed: int) -> None:
        """Step until a stop test ends the path or ``max_steps`` steps are made."""
        self.message = f"reached max_steps = {max_steps}"
        singular_retries = 0
        for _ in range(max_steps):
            x = self.states[-1]
            d = self._direction(x)
            if d is None:
                return
            base_dir, remaining = d
            res = self._predict_correct(x, base_dir, remaining)
            if res is None and self.om2 is None and singular_retries < 3:
                # a singular state on the way (parts of the pattern still flat, a branch
                # point): leave it to second order like the flat start
                singular_retries += 1
                rep = _flex_at(self.cons, self.respect_assignment, self.goal.preferred(), 4,
                               seed + singular_retries, x)
                if rep.foldable:
                    assert rep.omega is not None and rep.omega2 is not None
                    self.om1, self.om2 = np.asarray(rep.omega), np.asarray(rep.omega2)
                    self.h = self.step
                    continue
            if res is None:
                self._end("stalled", f"Newton does not return to the constraint manifold "
                          f"even for steps of {self.min_step:g} rad (a lock or a singular "
                          "state)")
                return
            if not self._accept(res[0], res[1], base_dir):
                return

    def path(self) -> FoldPath:
        """The recorded states as an immutable :class:`FoldPath`."""
        S = np.asarray(self.states)
        full = np.stack([self.cons.full_delta(s) for s in S])
        angles = self.mesh.reference_fold_angles[None, :] + full
        pos = np.stack([self.tree.positions(d) for d in full])
        return FoldPath(self.mesh, readonly(angles), readonly(pos),
                        readonly(np.asarray(self.clos)),
                        readonly(np.asarray(self.ranks, dtype=np.int64)), readonly(self.var),
                        self.stop, self.message, self.stop_ids)


def motion_for(mesh: CreaseMesh, **kw: Any) -> Any:
    """The motion that applies: the one-DOF closed form of a BDFFPQ mesh (Eq. 3), else
    the simulated path (:func:`simulate` with ``kw``) as a :class:`PathMotion`.

    Raises
    ------
    GeometryError
        A pattern that folds neither way (refused by :func:`simulate`).
    NotAdmissible
        The closed form is refused and the simulated path does not leave the start
        (both reasons named).
    """
    from fabkit.errors import NotAdmissible
    try:
        return mesh.motion
    except NotAdmissible as exc:
        path = simulate(mesh, **kw)
        if path.n_steps < 2:
            raise NotAdmissible(f"{exc}; nor does it fold along a simulated path: "
                                f"{path.message}") from None
        return path.motion()


def path_parameter(motion: PathMotion, angle: float, lo: float = 0.0,
                   hi: float = np.pi) -> float:
    """The ``t`` in ``[lo, hi]`` of a path where its largest |fold angle| equals ``angle``.

    Raises
    ------
    InvalidInput
        When the path never folds that far in ``[lo, hi]`` (names the largest angle
        reached and why the path stopped).
    """
    def top(t: float) -> float:
        a = np.abs(motion.fold_angles(t))
        return float(a.max()) if a.size else 0.0
    ts = np.linspace(lo, hi, 181)
    vals = np.asarray([top(float(t)) for t in ts])
    above = np.nonzero(vals >= angle)[0]
    if above.size == 0:
        p = motion.path
        raise InvalidInput(
            f"fold angle {np.degrees(angle):.4g}° is beyond the largest fold angle "
            f"{np.degrees(vals.max()):.4g}° of the simulated path within the panels' folding "
            f"range (the path stopped: {p.message}); lower fold_deg")
    k = int(above[0])
    if k == 0:
        return float(ts[0])
    a, b = float(ts[k - 1]), float(ts[k])
    for _ in range(50):
        m = 0.5 * (a + b)
        a, b = (m, b) if top(m) < angle else (a, m)
    return b


def facet_edge_lengths(mesh: CreaseMesh, x: ArrayLike) -> NDArray[np.float64]:
    """(h,) length of every facet side (aligned with :attr:`CreaseMesh.halfedges`) at ``x``."""
    X = np.asarray(x, dtype=np.float64)
    he = mesh.halfedges
    return np.linalg.norm(X[he[:, 3]] - X[he[:, 2]], axis=1)


