"""Is a crease pattern rigid-foldable from its flat state? (Tachi 2009): the flat state is a
singular point of the loop closure; a path leaves it along a first-order flex that also meets
the second-order conditions ``J ω̈ + q(ω) = 0`` with the mountain/valley signs, found by
least squares on the null space; when there is none the pattern is rigid."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from fabkit._util.caching import readonly
from fabkit.errors import InvalidInput
from fabkit.origami.loops import LoopConstraints, _newton, _one_thread, _svd_full

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.origami.crease import CreaseMesh


_SECOND_ORDER_TOL = 1e-8   # |q| of a second-order flex (unit first-order velocity)


_TRIAL_TOL = 1e-3          # candidates up to this second-order residual get a trial fold


_TRIAL_STEPS = (1e-2, 3e-3, 1e-3)   # trial fold steps (rad) that must all close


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
                                  tuple[NDArray[np.float64], ...]]:
    """Search a unit first-order flex ``ω = N z`` with ``U⊥ᵀ q(ω) = 0`` and sign(ω) = signs.

    Returns the null-space dimension, the rank, the candidates ``(residual, ω)`` (best
    first) and the truncated SVD ``(U_r, s_r, V_r)`` of the Jacobian (its pseudo-inverse).
    """
    x0 = np.zeros(len(cons.variables)) if at is None else at
    _, Jf = cons.evaluate(x0)
    assert Jf is not None
    rank, N, Ufl, _, pinv, _ = _svd_full(Jf)
    # left null space of the vertex rows (all rows unless there are hole loops)
    Ul = Ufl if cons.n_vertex_rows == cons.n_rows else _svd_full(Jf[:cons.n_vertex_rows])[2]
    d = N.shape[1]
    if d == 0:
        return 0, rank, [], pinv
    signed = np.nonzero(signs != 0)[0]
    sN = signs[signed, None] * N[signed]
    if Ul.shape[1] == 0 and not signed.size:
        # no second-order rows and no assignment to respect: every first-order flex
        # extends (the one closest to ``prefer`` when given)
        z = N.T @ prefer if prefer is not None and np.linalg.norm(N.T @ prefer) > 1e-12 \
            else np.eye(d)[0]
        return d, rank, [(0.0, N @ (z / np.linalg.norm(z)))], pinv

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
    # random starts drawn over the hinges and projected: the same starts whatever basis
    # the SVD picked for the (degenerate) null space, so round-off in the SVD does not
    # change which flex the search finds
    z0s += [N.T @ rng.standard_normal(N.shape[0]) for _ in range(starts)]
    cands: list[tuple[float, NDArray[np.float64]]] = []
    for z0 in z0s:
        if np.linalg.norm(z0) < 1e-12:
            continue
        z0 = z0 / np.linalg.norm(z0)
        with _one_thread():
            # trust-region reflective with its exact (SVD) subproblem and unit scaling:
            # its steps are minimum-norm, covariant under rotations of z, so the flex
            # found does not depend on the basis the SVD picked for the degenerate null
            # space (round-off decides it). MINPACK's "lm" is not: on the rank-deficient
            # Jacobians here its pivoted-QR Gauss-Newton step is a basic solution, and
            # SciPy >= 1.16 scales its variables by the Jacobian's columns.
            sol = least_squares(fun, z0, jac=jac, method="trf", tr_solver="exact",
                                x_scale=1.0, xtol=1e-15, ftol=1e-15, gtol=1e-15,
                                max_nfev=300)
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
    return d, rank, cands, pinv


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
    with _one_thread():   # results independent of the BLAS thread count (see simulate)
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
    d, rank, cands, (Ur, sr, Vr) = _second_order_flex(cons, signs, pv, starts, seed, at)
    if d == 0:
        return RigidityReport(0, rank, False, None, None, np.inf, readonly(var),
                              "first-order rigid: the closure Jacobian has full column rank, "
                              "no crease can move")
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
            o2 = Vr @ ((Ur.T @ rhs) / sr)    # minimum norm, same rank as the flex space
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
