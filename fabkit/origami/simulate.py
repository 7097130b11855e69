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

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit._util.caching import readonly
from fabkit.errors import GeometryError, InvalidInput, format_ids
from fabkit.origami.collider import _Collider
from fabkit.origami.fold_path import FoldPath, PathMotion, facet_edge_lengths, path_parameter
from fabkit.origami.loops import (
    RANK_MARGINAL_DECADES,
    LoopConstraints,
    _newton,
    _one_thread,
    _svd_full,
    rank_at_gap,
)
from fabkit.origami.positions import FacetTree
from fabkit.origami.rigidity import (
    RigidityReport,
    _flex_at,
    _signs_of,
    _variables,
    check_rigid_foldability,
)
from fabkit.origami.triangulate import triangulate

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.origami.crease import CreaseMesh

__all__ = ["STOP_REASONS", "FoldPath", "LoopConstraints", "PathMotion", "RigidityReport",
           "check_rigid_foldability", "facet_edge_lengths", "motion_for", "path_parameter",
           "simulate"]

#: Why a simulated path ended.
STOP_REASONS = ("target", "flat-folded", "bifurcation", "collision", "unreachable",
                "assignment", "stalled", "steps")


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
    # one BLAS thread for the whole walk: threaded reductions (LAPACK least squares,
    # matrix-vector products) round differently with the thread count, and a path
    # through singular states amplifies that (measured on the Moosers train: 0.025 rad
    # apart with OPENBLAS_NUM_THREADS=1 and 2 before); the matrices are small anyway
    with _one_thread():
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
            # minimum-norm least squares with the rank cut at the widest gap (as for the
            # Jacobian), not at a fixed rcond a singular value may sit next to
            U, sv, Vt = np.linalg.svd(Nd, full_matrices=False)
            r = rank_at_gap(sv, Nd.shape)[0]
            y = Vt[:r].T @ ((U[:, :r].T @ self.dvec[self.dvec != 0]) / sv[:r])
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
        full0 = _svd_full(J0)
        self.ranks = [full0[0]]
        self.margins = [full0[5]]
        self.clos = [err0]
        self.stop, self.message = "steps", ""
        self.stop_ids: tuple[int, ...] = ()
        self.om1: NDArray[np.float64] | None = None
        self.om2: NDArray[np.float64] | None = None   # set: leave a singular point
        self.rank_ref: int | None = None
        self.prev_dir: NDArray[np.float64] | None = None
        self.cur: Any = full0                         # SVD at the current state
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
        rk_n, margin_n = nxt_svd[0], nxt_svd[5]
        if self.collider is not None:
            hit = self.collider.first_collision(self.tree.positions(self.cons.full_delta(xn)))
            if hit is not None:
                return self._end("collision", f"facets {hit[0]} and {hit[1]} would intersect",
                                 hit)
        self.states.append(xn)
        self.ranks.append(rk_n)
        self.margins.append(margin_n)
        self.clos.append(err)
        if (self.om2 is None and self.rank_ref is not None and self.stop_at_bifurcation
                and rk_n < self.rank_ref):
            shaky = (f"; the rank decision is marginal (its gap in the singular values "
                     f"beats the next by {margin_n:.2g} decades)"
                     if margin_n < RANK_MARGINAL_DECADES else "")
            return self._end("bifurcation", f"the rank of the closure Jacobian drops from "
                             f"{self.rank_ref} to {rk_n} (a bifurcation point: several "
                             f"folding modes meet){shaky}")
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
                        self.stop, self.message, self.stop_ids,
                        readonly(np.asarray(self.margins, dtype=np.float64)))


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
