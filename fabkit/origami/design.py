"""Freeform design of rigid-foldable BDFFPQ meshes (paper 2, §3, Eqs. 8–9).

Design happens on a folded intermediate state ``X`` of a bidirectionally
flat-foldable planar quadrilateral (BDFFPQ) mesh. Developability (Eq. 6) and
flat-foldability (Eq. 7) are conditions on the *sector angles* of ``X`` (they
are intrinsic, so they hold in every state of the motion), planarity is the
fold angle of one triangulating diagonal per quad. Together they form

    c(x) = [c_dev; c_ff; c_planar] = 0                        (Eq. 8)

over the ``3n`` vertex coordinates. A user perturbation ``Δx0`` is projected on
the tangent space of the constraint manifold,

    Δx = (I − J⁺J) Δx0 = Δx0 − Jᵀ (J Jᵀ)⁻¹ J Δx0              (Eq. 9)

without forming a pseudo-inverse (``linear="pcg"``, the default: conjugate
gradients on ``J Jᵀ y = J Δx0`` preconditioned by the factor of an earlier update of
the drag, see :class:`DesignSolver`; ``linear="direct"``): ``J Jᵀ + εI`` is
factorised with a sparse LU (SuperLU, symmetric mode) and the solve is refined
(iterative refinement, then CG preconditioned by the factor), so a rank-deficient ``J`` is handled;
redundant local rows of rigid bar frameworks are dropped by a pivoted QR. The
residual left by the finite step is removed by minimum-norm Newton–Raphson
steps ``Δx = −Jᵀ (J Jᵀ)⁻¹ c``: chord steps with the factorised Jacobian while
they contract fast, then full steps whose solves use the last factor as a
preconditioner and refactorise only when it no longer helps. Large
deformations are Euler integrations of many small steps (:meth:`DesignSolver.run`)
driven by goals: :class:`Drag` (the least-norm valid move that carries the
vertex, or the plain projection), :class:`TargetSurface` (closest points on a
surface), and hard :class:`Pin`, :class:`OnPlane`, :class:`RigidBars`.

Vertex types and signs (Eqs. 6–7): around an interior vertex the four sectors
are ordered cyclically; crossing a CFL flips the facet orientation of the
developed state (σ_dev), crossing an FL flips it in the flat-folded state
(σ_ff). A 4FL vertex gets ``2π − Σθ`` and ``Σσ_ff θ``; a 4CFL vertex
``Σσ_dev θ`` and ``2π − Σθ``; a 2FL+2CFL vertex (opposite pairs) the two signed
sums, i.e. a discrete Voss vertex θ0 = θ2, θ1 = θ3.
"""


from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import as_float_array, check_indices, check_shape
from fabkit._util.arrays import norm as _norm
from fabkit._util.arrays import readonly as _readonly
from fabkit.errors import FabkitError, GeometryError, InvalidInput, SolverError, format_ids
from fabkit.origami.design_constraints import DesignConstraints
from fabkit.origami.design_goals import (
    Constraint,
    DesignResult,
    Drag,
    Goal,
    OnPlane,
    Pin,
    RigidBars,
    TargetSurface,
)
from fabkit.origami.design_linalg import (
    NORMAL_ATOL,
    PCG_MAX,
    PCG_REFACTOR,
    PROJECT_RTOL,
    _NormalFactor,
    _NormalSolves,
)
from fabkit.origami.thick_limits import ThickPanels, thick_violations
from fabkit.origami.topology import DesignTopology, _topology_of, hinge_dihedrals, sector_angles

__all__ = [
    "NORMAL_ATOL",
    "PCG_MAX",
    "PCG_REFACTOR",
    "PROJECT_RTOL",
    "Constraint",
    "DesignConstraints",
    "DesignResult",
    "DesignSolver",
    "DesignTopology",
    "Drag",
    "Goal",
    "OnPlane",
    "Pin",
    "RigidBars",
    "TargetSurface",
    "ThickPanels",
    "design",
    "hinge_dihedrals",
    "sector_angles",
]

# Modules: the goals and hard constraints (fabkit.origami.design_goals), the constraint
# map c(x) and its Jacobian (design_constraints), the normal-equation solves of Eq. 9
# and Newton (design_linalg), the solver (here). The quad-mesh topology and the sector /
# fold angle geometry live in fabkit.origami.topology (the lower layer). Every name is
# re-exported here.


# --------------------------------------------------------------------------- solver
class DesignSolver(_NormalSolves):
    """Interactive-style freeform design of a BDFFPQ mesh (Eqs. 8–9).

    Parameters
    ----------
    mesh : CreaseMesh or DesignTopology
        Connectivity and FL/CFL kinds.
    X : (n, 3) float, optional
        A valid folded intermediate state (default: the mesh's coordinates).
    constraints : sequence of Pin, OnPlane, RigidBars
        Hard constraints kept through every step.
    tol : float
        Newton target for ``|c|∞`` (radians / relative length), default 1e-10.
    check_tol : float or None
        ``X`` must satisfy ``|c|∞ <= check_tol`` on entry (default 1e-8); ``None``
        accepts any state (then call :meth:`repair` before designing).
    max_newton : int
        Newton iterations per step before the step is halved.
    regularization : float
        ε of ``J Jᵀ + εI`` relative to the mean diagonal (rank-deficient ``J``).
    linear : {"pcg", "direct"}
        ``"pcg"`` (default, for live dragging): the Eq. 9 solve by conjugate
        gradients preconditioned by the sparse LU of an earlier update, stopped on
        its normal error (``NORMAL_ATOL`` of the move) or ``PROJECT_RTOL``; Newton
        as chord iterations through that factor; a fresh factor when CG needs
        ``PCG_REFACTOR`` iterations. ``"direct"``: every solve from the factor of
        its own Jacobian refined to 1e-12 (the solver before; kept as the
        reference of ``benchmarks/bench_design.py`` and the tests).

    Raises
    ------
    InvalidInput
        Bad arrays, NaN, every vertex pinned.
    GeometryError
        ``X`` violates the BDFFPQ conditions (the message names the vertices / faces).

    Examples
    --------
    >>> import numpy as np
    >>> i, j = np.meshgrid(np.arange(4), np.arange(4), indexing="ij")
    >>> X = np.stack([i * 1.0 + (j % 2) * 0.3, j * 1.0, (i % 2) * 0.4], -1).reshape(-1, 3)
    >>> v = np.arange(16).reshape(4, 4)
    >>> F = np.stack([v[:-1, :-1], v[1:, :-1], v[1:, 1:], v[:-1, 1:]], -1).reshape(-1, 4)
    >>> s = DesignSolver(DesignTopology.from_faces(F, 16), X)
    >>> dx0 = np.zeros_like(X); dx0[5] = [0.0, 0.0, 0.05]
    >>> bool(np.abs(s.residual(s.step(dx0))).max() < 1e-10)
    True
    """

    def __init__(self, mesh: Any, X: ArrayLike | None = None, *,
                 constraints: Iterable[Constraint] = (), tol: float = 1e-10,
                 check_tol: float | None = 1e-8, max_newton: int = 30,
                 regularization: float = 1e-13, linear: str = "pcg") -> None:
        if linear not in ("pcg", "direct"):
            raise InvalidInput(f"linear must be 'pcg' or 'direct', got {linear!r}")
        #: how the normal equations ``J Jᵀ y = b`` are solved (see the class docstring)
        self.linear = linear
        topo, coords = _topology_of(mesh)
        if X is None:
            if coords is None:
                raise InvalidInput("X is required when mesh is a DesignTopology (no coordinates)")
            X = coords
        x = as_float_array(X, (topo.n_vertices, 3), "X")
        self.topo = topo
        self.mesh = mesh
        self.tol = float(tol)
        self.max_newton = int(max_newton)
        self.regularization = float(regularization)
        pinned = np.zeros(topo.n_vertices, dtype=bool)
        thick: ThickPanels | None = None
        planes: list[OnPlane] = []
        bars, lens = [], []
        for c in constraints:
            if isinstance(c, Pin):
                pinned[check_indices(np.atleast_1d(np.asarray(c.vertices)), topo.n_vertices,
                                     "Pin.vertices")] = True
            elif isinstance(c, OnPlane):
                planes.append(c)
            elif isinstance(c, ThickPanels):
                thick = c
            elif isinstance(c, RigidBars):
                pr = check_indices(check_shape(c.pairs, (-1, 2), "RigidBars.pairs", np.int64),
                                   topo.n_vertices, "RigidBars.pairs")
                ln = (_norm(x[pr[:, 0]] - x[pr[:, 1]]) if c.lengths is None
                      else as_float_array(c.lengths, (len(pr),), "RigidBars.lengths"))
                bars.append(pr)
                lens.append(ln)
            else:
                raise InvalidInput("constraints must be Pin, OnPlane or RigidBars (or "
                                   f"ThickPanels), got {type(c).__name__}; soft goals (Drag, "
                                   "TargetSurface) go to run()")
        if pinned.all():
            raise InvalidInput(
                f"Pin covers all {topo.n_vertices} vertices; nothing is left to design — "
                "pin fewer vertices (a few suffice to fix the rigid motion)",
                ids=np.arange(topo.n_vertices).tolist(), kind="vertices")
        self.pinned = _readonly(pinned)
        self.free_cols = _readonly(np.nonzero(np.repeat(~pinned, 3))[0])
        diag = float(np.linalg.norm(x.max(axis=0) - x.min(axis=0))) or 1.0
        self.scale = diag
        self.constraints = DesignConstraints(
            topo, planes, np.concatenate(bars) if bars else None,
            np.concatenate(lens) if lens else None, scale=diag)
        if bars:
            # the bar framework is redundant (and implies its quads' planarity)
            self.constraints.drop_redundant(x, [np.unique(b) for b in bars])
        if check_tol is not None:
            bad = self.constraints.violations(x, check_tol)
            if any(len(v) for v in bad.values()):
                c0 = self.constraints._evaluate(x, jac=False, full=True)[0]
                raise GeometryError(
                    f"X violates the BDFFPQ conditions before the first step "
                    f"(|c|∞ = {np.abs(c0).max():.3g} > {check_tol:g}): developability / "
                    f"flat-foldability at vertices [{format_ids(bad['vertices'].tolist())}], "
                    f"planarity at faces [{format_ids(bad['faces'].tolist())}]"
                    + (f", plane at vertices [{format_ids(bad['plane'].tolist())}]"
                       if len(bad["plane"]) else "")
                    + (f", bar lengths of bars [{format_ids(bad['bars'].tolist())}]"
                       if len(bad["bars"]) else "")
                    + "; start from a valid BDFFPQ state (a generator's output), or "
                    "pass check_tol=None and call repair() for a nearly valid one",
                    ids=bad["vertices"].tolist(), kind="vertices")
        self._X = _readonly(x)
        self.thick = thick
        self.limit = ""
        self.units = str(getattr(mesh, "units", "mm"))
        if thick is not None:
            why = self._thick_problems(x)
            if why:
                raise GeometryError(f"X is already outside the thick-panel limits of {thick}: "
                                    f"{why}; start from a buildable state or relax them")
        self._factor: _NormalFactor | None = None
        self._jt: tuple[sp.csr_matrix, sp.csr_matrix] | None = None
        self._skip_stale = 0
        self.units = str(getattr(mesh, "units", "mm"))
        self.factorizations = 0
        self.last_newton = 0
        #: preconditioned CG iterations done (``linear="pcg"``), for benchmarks
        self.pcg_iterations = 0
        self._state_jac: tuple[NDArray[np.float64], sp.csr_matrix, sp.csr_matrix] | None = None
        self._refactor = False
        self._warm: dict[tuple[int, bytes], NDArray[np.float64]] = {}
        #: the last step ``dx`` and the Newton correction that followed it (predict=True)
        self._last_move: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None

    # -- state -------------------------------------------------------------------------
    @property
    def X(self) -> NDArray[np.float64]:
        """(n, 3) current designed state (read-only)."""
        return self._X

    def residual(self, X: ArrayLike | None = None) -> NDArray[np.float64]:
        """(r,) c(X) of Eq. 8 (plus hard extras) at ``X`` (default: current state)."""
        x = self._X if X is None else as_float_array(X, (self.topo.n_vertices, 3), "X")
        return self.constraints.residual(x)

    def jacobian(self, X: ArrayLike | None = None) -> sp.csr_matrix:
        """(r, 3n) sparse Jacobian at ``X`` (all columns, pinned ones included)."""
        x = self._X if X is None else as_float_array(X, (self.topo.n_vertices, 3), "X")
        return self.constraints.jacobian(x)

    def _newton_chord(self, X: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """Chord Newton (``linear="pcg"``): minimum-norm corrections with one Jacobian.

        The corrections are ``−J0ᵀ y`` with ``J0 J0ᵀ y = c`` solved by the last
        factor (``J0`` is its Jacobian, of the current or an earlier state of the
        drag): one back-substitution per iteration, refined to ``η = 0.1·tol/|c|``
        (between 1e-10 and 1e-2). Every correction lies in the normal space
        ``range(J0ᵀ)``, so the result is the point of ``c = 0`` on that space
        through ``X + Δx``; it differs from the point on the normal space of the
        current state by ``|correction| × angle(range J0ᵀ, range Jᵀ)`` — second
        order in the (small) drag update, and below the spread ``tol/σ_min(J)`` that
        the Newton tolerance leaves anyway (tests/test_design_fast.py checks it).
        Without a factor, ``J0 = J(X)`` by :meth:`_pcg`. Returns None when the
        iteration contracts slower than 1/2 (then full Newton takes over).
        """
        J, JT = self._jac_at(self._X)
        f = self._factor
        use_f = f is not None and f.J.shape == J.shape
        x = X.ravel().copy()
        c = self.constraints.residual(x.reshape(-1, 3))
        err = float(np.abs(c).max()) if c.size else 0.0
        for it in range(self.max_newton):
            if err <= self.tol:
                self.last_newton = it
                return x.reshape(-1, 3)
            eta = min(1e-2, max(1e-10, 0.1 * self.tol / float(np.linalg.norm(c))))
            if use_f:
                assert f is not None
                x[self.free_cols] -= f.JT @ f.solve(f.J, f.JT, c, rtol=eta)[0]
            else:
                x[self.free_cols] -= JT @ self._pcg(J, JT, c, eta)
            c = self.constraints.residual(x.reshape(-1, 3))
            err_new = float(np.abs(c).max())
            if not err_new <= 0.5 * err:
                return None
            err = err_new
        return None

    def newton(self, X: ArrayLike) -> NDArray[np.float64]:
        """Remove the residual by minimum-norm Newton steps ``Δx = −Jᵀ (J Jᵀ)⁻¹ c``.

        With ``linear="pcg"`` the Jacobian of the current state is kept (a chord
        iteration, :meth:`_newton_chord`) while it contracts fast; then, as with
        ``linear="direct"``, Newton steps with the Jacobian of each iterate.

        Raises
        ------
        SolverError
            If ``|c|∞`` does not reach ``tol`` within ``max_newton`` iterations.
        """
        x0 = as_float_array(X, (self.topo.n_vertices, 3), "X")
        if self.linear == "pcg":
            xc = self._newton_chord(x0)
            if xc is not None:
                return xc
        x = x0.ravel().copy()
        best = math.inf
        done = 0
        f = self._factor
        if f is not None and f.J.shape[1] == len(self.free_cols):
            # chord iterations with the factorised Jacobian (exact min-norm steps for J0,
            # one or two back-substitutions each) while they contract fast
            c = self.constraints.residual(x.reshape(-1, 3))
            err = float(np.abs(c).max()) if c.size else 0.0
            while done < self.max_newton and err > self.tol and np.isfinite(err):
                eta = min(1e-3, max(1e-12, 0.1 * self.tol / float(np.linalg.norm(c))))
                y, _ = f.solve(f.J, f.JT, c, rtol=eta)
                x_try = x.copy()
                x_try[self.free_cols] -= f.JT @ y
                c_try = self.constraints.residual(x_try.reshape(-1, 3))
                err_try = float(np.abs(c_try).max())
                if not err_try < 0.2 * err:
                    break
                x, c, err = x_try, c_try, err_try
                done += 1
            if err <= self.tol:
                self.last_newton = done
                return x.reshape(-1, 3)
        for it in range(done, self.max_newton + 1):
            c, J = self._free_jac(x.reshape(-1, 3))
            err = float(np.abs(c).max()) if c.size else 0.0
            if err <= self.tol:
                self.last_newton = it
                return x.reshape(-1, 3)
            if not np.isfinite(err) or (it > 3 and err > best):
                break
            if err > 0.5 * best:  # slow progress: use a fresh factor next
                self._factor = None
            best = min(best, err)
            # inexact Newton: a linear residual of 0.1·tol is all the next iterate needs
            eta = min(1e-3, max(1e-12, 0.1 * self.tol / float(np.linalg.norm(c))))
            x[self.free_cols] -= self._solve(J, c, rtol=eta)
        self.last_newton = self.max_newton
        raise SolverError(
            f"Newton did not reach |c|∞ <= {self.tol:g} in {self.max_newton} iterations "
            f"(reached {best:.3g}); take smaller steps (more Euler steps in run())")

    def repair(self) -> NDArray[np.float64]:
        """Newton-project the current state onto ``c = 0`` (minimum-norm correction).

        For a nearly valid start (a measured or hand-made pattern); large
        violations may not converge (:class:`SolverError`).
        """
        self._X = _readonly(self.newton(self._X))
        self._last_move = None
        return self._X

    def step(self, dx0: ArrayLike, max_halvings: int = 6) -> NDArray[np.float64]:
        """One design step: project ``dx0`` (Eq. 9), move, Newton back to ``c = 0``.

        If Newton fails the step is halved (up to ``max_halvings`` times).

        Returns
        -------
        (n, 3) float64, the new state (also stored as :attr:`X`).
        """
        d = as_float_array(dx0, (self.topo.n_vertices, 3), "dx0")
        dx = self._project_many(self._X, d.reshape(1, -1), PROJECT_RTOL, NORMAL_ATOL)
        return self._advance(dx[0].reshape(-1, 3), max_halvings)

    def follow(self, vertices: Sequence[int], deltas: ArrayLike,
               dx0: ArrayLike | None = None) -> NDArray[np.float64]:
        """(n, 3) smallest valid tangent move giving ``vertices`` the displacements ``deltas``.

        With ``P = I − J⁺J`` and ``E`` selecting the vertices' coordinates,
        ``Δx = P Δx0 + P Eᵀ (E P Eᵀ)⁺ (δ − E P Δx0)``: the projected ``dx0`` plus
        the least-norm tangent correction that realises ``δ`` (least squares
        where the mechanism cannot move a vertex in some direction).
        """
        n = self.topo.n_vertices
        vid = check_indices(np.atleast_1d(np.asarray(vertices)), n, "vertices")
        dlt = as_float_array(np.reshape(np.asarray(deltas, dtype=np.float64), (-1, 3)),
                             (len(vid), 3), "deltas")
        if self.pinned[vid].any():
            bad = vid[self.pinned[vid]].tolist()
            raise InvalidInput(f"vertices {format_ids(bad)} are pinned and cannot follow a "
                               "drag; unpin them", ids=bad, kind="vertices")
        d0 = np.zeros((n, 3)) if dx0 is None else as_float_array(dx0, (n, 3), "dx0")
        cols = (3 * vid[:, None] + np.arange(3)).ravel()
        D = np.zeros((len(cols) + 1, 3 * n))
        D[0] = d0.ravel()
        D[np.arange(1, len(cols) + 1), cols] = 1.0
        PD = self._project_many(self._X, D, PROJECT_RTOL, NORMAL_ATOL)
        base, B = PD[0], PD[1:].T
        need = dlt.ravel() - base[cols]
        coef = np.linalg.lstsq(B[cols], need, rcond=1e-10)[0]
        return np.asarray((base + B @ coef).reshape(-1, 3))

    def _thick_problems(self, x: NDArray[np.float64]) -> str:
        """What makes ``x`` unbuildable as thick panels (empty when it is buildable)."""
        assert self.thick is not None
        try:
            cm = self.to_crease_mesh(x)
        except FabkitError as exc:
            return f"no crease mesh ({exc})"
        bad = thick_violations(cm, self.thick)
        parts = []
        if bad["fold_angle"]:
            parts.append(f"edges {format_ids(bad['fold_angle'])} fold beyond π − δ")
        if bad["facet_size"]:
            parts.append(f"facets {format_ids(bad['facet_size'])} are too small for the "
                         f"setbacks t·cot(δ/2) = {self.thick.setback:.4g}")
        if bad["collision"]:
            parts.append(f"facets {bad['collision'][0]} and {bad['collision'][1]} cross")
        return "; ".join(parts)

    def _limit_step(self, x_new: NDArray[np.float64], dx: NDArray[np.float64],
                    iters: int = 14) -> NDArray[np.float64]:
        """Cut the step back to the last buildable state (bisection on its length)."""
        why = self._thick_problems(x_new)
        if not why:
            return x_new
        lo, hi = 0.0, 1.0
        best = np.asarray(self._X)
        for _ in range(iters):
            mid = 0.5 * (lo + hi)
            try:
                xm = self.newton(self._X + mid * dx)
            except SolverError:
                hi = mid
                continue
            if self._thick_problems(xm):
                hi = mid
            else:
                lo, best = mid, xm
        self.limit = why
        return best

    def _advance(self, dx: NDArray[np.float64], max_halvings: int = 6,
                 predict: bool = False) -> NDArray[np.float64]:
        """Move by the (valid, first-order) ``dx`` and Newton back to ``c = 0``.

        With :class:`ThickPanels` the step is cut back to the last state the thick
        panels can be built from (:attr:`limit` then says which limit stopped it).

        ``predict=True`` (a drag, steps one after another along a smooth path):
        Newton starts from ``X + dx`` plus the correction of the previous step
        scaled by ``τ²`` (:meth:`_predicted_start`): the residual of a first-order
        step is second order, ``c(X + dx) ≈ ½ dxᵀ ∇²c dx``, so consecutive steps in
        about the same direction need about the same correction, times the square of
        their length ratio. It is a normal vector (a sum of ``J0ᵀ y`` of the chord
        iterations), so the chord Newton ends where it would from ``X + dx``; it only
        starts nearer. It is used only when it lowers ``|c|∞`` at the start.
        """
        for _ in range(max_halvings + 1):
            start = self._X + dx
            try:
                x = self.newton(self._predicted_start(dx, start) if predict else start)
            except SolverError:
                dx = 0.5 * dx
                self._factor = None
                continue
            if self.thick is not None:
                x = self._limit_step(x, dx)
            self._last_move = (dx, x - start)
            self._X = _readonly(x)
            return self._X
        raise SolverError(f"step failed even after halving it {max_halvings} times; the "
                          "state may be at a singular configuration (a flat state?)")

    def _predicted_start(self, dx: NDArray[np.float64], start: NDArray[np.float64]
                         ) -> NDArray[np.float64]:
        """``start`` + the last Newton correction scaled by ``τ² = (dx·dx_prev / |dx_prev|²)²``
        when the last step went in about the same direction (cosine > 0.9) and the
        prediction lowers ``|c|∞``; else ``start``."""
        last = self._last_move
        if last is None or last[0].shape != dx.shape:
            return start
        pdx, corr = last
        n0 = float(np.vdot(pdx, pdx))
        n1 = float(np.vdot(dx, dx))
        if n0 == 0.0 or n1 == 0.0:
            return start
        dot = float(np.vdot(dx, pdx))
        if dot <= 0.9 * math.sqrt(n0 * n1):
            return start
        f = self._factor
        st = self._state_jac
        if f is not None and st is not None and st[0] is self._X and f.J is st[1]:
            # a factor of this state's J (a fresh one per update, the studio's chord
            # mode): the last correction lies in the normal space of the last state;
            # its part in this state's normal space range(Jᵀ) keeps the chord Newton
            # on the same end point (one back-substitution)
            cf = corr.ravel()[self.free_cols]
            y, _ = f.solve(f.J, f.JT, np.asarray(f.J @ cf), rtol=1e-6)
            corr = np.zeros(corr.size)
            corr[self.free_cols] = f.JT @ y
            corr = corr.reshape(start.shape)
        guess = start + (dot / n0) ** 2 * corr
        e_guess = float(np.abs(self.constraints.residual(guess)).max())
        e_start = float(np.abs(self.constraints.residual(start)).max())
        return guess if e_guess < e_start else start

    def to_crease_mesh(self, X: ArrayLike | None = None) -> Any:
        """A new CreaseMesh with the current (or given) design state as reference.

        See :func:`fabkit.origami.cylinders.to_crease_mesh`.
        """
        from fabkit.origami.design_check import to_crease_mesh
        return to_crease_mesh(self.mesh, self._X if X is None else X, units=self.units)

    def check(self, t: ArrayLike | None = None) -> Any:
        """Fold the current state through ``t`` (see ``cylinder_design.check_design``)."""
        from fabkit.origami.design_check import check_design
        return check_design(self.mesh, self._X, t)

    def run(self, goals: Iterable[Goal], steps: int = 20) -> DesignResult:
        """Euler-integrate the soft ``goals`` over ``steps`` projected steps.

        Each step asks every goal for its remaining displacement divided by the
        steps left (drag targets are fixed at the start of the run).
        """
        goals = list(goals)
        if steps < 1:
            raise InvalidInput(f"steps must be >= 1, got {steps}")
        n = self.topo.n_vertices
        targets: list[tuple[Any, Any]] = []
        for g in goals:
            if isinstance(g, Drag):
                k = int(check_indices(np.array([g.vertex]), n, "Drag.vertex")[0])
                if self.pinned[k]:
                    raise InvalidInput(f"Drag.vertex {k} is pinned; unpin it or drag another "
                                       "vertex", ids=[k], kind="vertices")
                targets.append((k, self._X[k] + as_float_array(g.delta, (3,), "Drag.delta")))
            elif isinstance(g, TargetSurface):
                vid = (np.arange(n) if g.vertices is None else
                       check_indices(np.atleast_1d(np.asarray(g.vertices)), n,
                                     "TargetSurface.vertices"))
                if not hasattr(g.surface, "locate"):
                    raise InvalidInput("TargetSurface.surface must have locate(points) "
                                       f"(a fabkit.Surface), got {type(g.surface).__name__}")
                targets.append((vid, g))
            else:
                raise InvalidInput(f"goals must be Drag or TargetSurface, got "
                                   f"{type(g).__name__}; hard constraints go to the solver")
        follow = [(t[0], t[1]) for t, g in zip(targets, goals)
                  if isinstance(g, Drag) and g.follow]
        targets = [t for t, g in zip(targets, goals) if not (isinstance(g, Drag) and g.follow)]
        f0 = self.factorizations
        history: list[dict[str, float]] = []
        for s in range(steps):
            left = steps - s
            dx0 = np.zeros((n, 3))
            gap = 0.0
            for tgt in targets:
                if isinstance(tgt[1], TargetSurface):
                    vid, ts = tgt
                    loc = ts.surface.locate(self._X[vid])
                    dv = np.asarray(loc.points) - self._X[vid]
                    dx0[vid] += float(ts.weight) * dv / left
                    gap = max(gap, float(np.abs(loc.distance).max()))
                else:
                    k, p = tgt
                    dv = p - self._X[k]
                    dx0[k] += dv / left
                    gap = max(gap, float(np.linalg.norm(dv)))
            x_old = self._X
            if follow:
                ks = [t[0] for t in follow]
                dl = np.array([(p - self._X[k]) / left for k, p in follow])
                x_new = self._advance(self.follow(ks, dl, dx0))
            else:
                x_new = self.step(dx0)
            for k, p in follow:
                gap = max(gap, float(np.linalg.norm(p - x_old[k])))
            history.append({"residual": float(np.abs(self.residual()).max()),
                            "newton": float(self.last_newton),
                            "step": float(_norm(x_new - x_old).max()), "goal": gap})
            if self.limit:   # a thick-panel limit stopped the step: stay at the boundary
                break
        return DesignResult(self._X, float(np.abs(self.residual()).max()), history,
                            self.factorizations - f0, self.limit)


def design(mesh: Any, X: ArrayLike | None = None, goals: Iterable[Goal | Constraint] = (),
           steps: int = 20, **kw: Any) -> DesignResult:
    """One-shot design: hard constraints and soft goals in one list, Euler-integrated.

    Parameters
    ----------
    mesh : CreaseMesh or DesignTopology
    X : (n, 3) float, optional
    goals : Pin / OnPlane / RigidBars (hard) and Drag / TargetSurface (soft)
    steps : int
    **kw
        Passed to :class:`DesignSolver`.
    """
    goals = list(goals)
    hard = [g for g in goals if isinstance(g, Pin | OnPlane | RigidBars | ThickPanels)]
    soft = [g for g in goals if not isinstance(g, Pin | OnPlane | RigidBars | ThickPanels)]
    return DesignSolver(mesh, X, constraints=hard, **kw).run(soft, steps=steps)
