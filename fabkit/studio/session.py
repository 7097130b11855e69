"""The state behind ``fabkit studio``: one design, its solver, constraints and history.

A :class:`StudioSession` is the design system of paper 2 (§3, Fig. 4) without the
pixels: the user drags vertices of a folded intermediate state ``X`` of a BDFFPQ
mesh and every move is a constrained-perturbation step (Eq. 9) followed by
Newton–Raphson back to ``c(x) = 0`` (Eq. 8) through
:class:`fabkit.origami.DesignSolver`. It holds the hard constraints (pins, planes,
rigid boundary loops), an optional target surface, undo / redo, and derives the
views the page shows: the state at any folding parameter ``t`` (Eq. 3), the
developed and the flat-folded states, residuals per group, the folding range of
thick panels and their collisions. The web layer (:mod:`fabkit.studio.app`) only
turns its methods into JSON.
"""

from __future__ import annotations

import math
import os
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fabkit.errors import FabkitError, GeometryError, InvalidInput, SolverError

__all__ = ["DragResult", "StudioSession", "load_design"]

#: Folding parameter at which a flat (developed) file is opened for design: the
#: solver needs a folded intermediate state (a flat state is singular for Eq. 9).
DESIGN_T = 1.0
#: Largest vertex move of one drag update, as a fraction of the model diagonal;
#: longer cursor moves are split into several solver steps.
MAX_STEP = 0.02
#: Normal error accepted in the Eq. 9 solve of a drag update (``project`` mode), as a
#: fraction of the cursor move. The tangent part of ``Δx0 − Jᵀ y`` is exact for any
#: ``y`` (tests/test_design_fast.py); the error ``Jᵀ δy`` lies in the normal space and
#: the Newton correction of the same update removes it. It reaches the end state
#: through the gain (the vertex advance ``Δx_k · d`` is off by at most this fraction of
#: ``|d|²``; the next update corrects it, the target being the absolute cursor
#: position): on the 9×9 test Miura the design after a drag differs from the one with
#: the solver's 1e-6 by ~1e-5 of the cursor move (tests/test_studio.py). With a
#: stale preconditioner on a 32×32 Miura it halves the CG iterations of an update.
DRAG_NORMAL_ATOL = 1e-3
#: Start each drag update's Newton correction from the previous update's correction
#: scaled to this step (:meth:`fabkit.origami.DesignSolver._advance`, ``predict``): the
#: same end state, about half a chord iteration less per update on a 32×32 Miura. Off
#: with ``DRAG_REFACTOR``: the correction must first be taken into the fresh factor's
#: normal space (a back-substitution, :meth:`DesignSolver._predicted_start`), which
#: costs what it saves (41.7 vs 39.7 ms CPU per update without, one interleaved run).
DRAG_PREDICT = False
#: Factorise ``J Jᵀ`` afresh at the start of every drag update (chord Newton per
#: update): the Eq. 9 projection is then a direct solve with that factor, refined to
#: ``PROJECT_RTOL`` (no CG on a stale factor; ``DRAG_NORMAL_ATOL`` then has nothing
#: to stop), and every Newton iteration of the update reuses it, one
#: back-substitution each (~4 per update on a 32×32 Miura). False: the factor of an
#: earlier update preconditions CG and is replaced when CG needs ``PCG_REFACTOR``
#: iterations. With the supernodal Cholesky (fabkit._util.supernodal) the
#: fresh factor is the cheaper: 32.8 vs 40.5 ms CPU per update on a 32×32 Miura,
#: interleaved in one run of benchmarks/bench_studio.py.
DRAG_REFACTOR = True
#: Newton target ``|c|∞`` of a drag update: the solver's own 1e-10, 100× below the
#: page's (and its test's) 1e-8, so a saved design reopens without a repair (which
#: would move it); 1e-9 measured ~2 ms less per update on a 32×32 Miura.
DRAG_TOL = 1e-10


def load_design(path: str | os.PathLike[str] | None = None, generate: str | None = None,
                units: str = "mm") -> Any:
    """The crease mesh to design: a FOLD / Origami Simulator SVG file or a generator spec.

    Raises
    ------
    InvalidInput
        Neither or both given, unreadable file, bad generator spec.
    """
    from fabkit import origami
    if (path is None) == (generate is None):
        raise InvalidInput("give a crease-pattern FILE (.fold or .svg) or --generate SPEC "
                           "(e.g. miura:rows=8,cols=8,a=20,b=20,alpha_deg=70), not both")
    if generate is not None:
        from fabkit.run import crease_from_spec
        return crease_from_spec(generate, units)
    p = Path(path)  # type: ignore[arg-type]
    if not p.is_file():
        raise InvalidInput(f"crease pattern {str(p)!r} does not exist or is not a file")
    return origami.load(p, units=units) if p.suffix.lower() == ".fold" else origami.load(p)


@dataclass
class DragResult:
    """One drag update: the new state, or why the solver refused the move."""

    moved: bool
    steps: int
    message: str = ""


@dataclass
class _Snapshot:
    X: NDArray[np.float64]
    pins: tuple[int, ...]
    planes: tuple[tuple[tuple[int, ...], tuple[float, ...], tuple[float, ...]], ...]
    rigid: bool


@dataclass
class _Analysis:
    version: int = -1
    busy: bool = False
    result: dict[str, Any] = field(default_factory=dict)


class StudioSession:
    """A design being edited: crease mesh + state ``X`` + constraints + history.

    Parameters
    ----------
    mesh : fabkit.origami.CreaseMesh
        A BDFFPQ quad mesh. A flat reference (developed crease pattern) is folded
        to ``t = DESIGN_T`` first; a folded reference is designed as it is.
    source : str, optional
        File it came from (the default target of :meth:`save_fold`).

    Raises
    ------
    InvalidInput, GeometryError, NotAdmissible
        Not a quad mesh, no rigid folding motion, a state that violates Eq. 8.
    """

    def __init__(self, mesh: Any, source: str | None = None) -> None:
        self.lock = threading.RLock()
        self.source = source
        self._open(mesh)

    # ------------------------------------------------------------------ set-up
    def _open(self, mesh: Any) -> None:
        from fabkit.origami.cylinders import _topology_of
        if not mesh.is_quad:
            raise InvalidInput(
                f"the studio designs BDFFPQ quad meshes; {mesh!r} has facets that are not "
                "quadrilaterals — open a quad crease pattern (Miura, eggbox, hybrid, cylinder)")
        X = mesh.fold(DESIGN_T) if mesh.is_flat else np.asarray(mesh.vertices_coords, float)
        self.mesh = mesh
        self.units = str(mesh.units)
        self.topo = _topology_of(mesh)[0]
        self.pins: set[int] = set()
        self.planes: list[tuple[tuple[int, ...], tuple[float, ...], tuple[float, ...]]] = []
        self.rigid = False
        self.target: Any = None
        self.target_name = ""
        self.version = 0
        self.undo_stack: list[_Snapshot] = []
        self.redo_stack: list[_Snapshot] = []
        self.t_view: float | None = None
        self._cm_cache: tuple[int, Any] | None = None
        self.analysis = _Analysis()
        self.message = ""
        self._build(np.asarray(X, dtype=np.float64), check=True)
        self.diagonal = float(np.linalg.norm(np.ptp(self.solver.X, axis=0))) or 1.0

    def _build(self, X: NDArray[np.float64], check: bool = False) -> None:
        """(Re)make the solver for the current constraints at state ``X``."""
        from fabkit.origami import DesignSolver, OnPlane, Pin, RigidBars
        from fabkit.origami.cylinders import boundary_strip, rigid_strip_bars
        cons: list[Any] = []
        if self.pins:
            cons.append(Pin(sorted(self.pins)))
        for vid, pt, nrm in self.planes:
            cons.append(OnPlane(list(vid), pt, nrm))
        if self.rigid:
            for w in (0, 1):
                strip = boundary_strip(self.topo, w)
                cons.append(RigidBars(rigid_strip_bars(self.topo, strip.tolist())))
        solver = DesignSolver(self.mesh, X, constraints=cons,
                              check_tol=1e-8 if check else None)
        if not check and np.abs(solver.residual()).max() > solver.tol:
            solver.repair()
        self.solver = solver

    # ------------------------------------------------------------------ history
    def _snapshot(self) -> _Snapshot:
        return _Snapshot(np.array(self.solver.X), tuple(sorted(self.pins)), tuple(self.planes),
                         self.rigid)

    def _restore(self, s: _Snapshot) -> None:
        self.pins = set(s.pins)
        self.planes = list(s.planes)
        self.rigid = s.rigid
        self._build(s.X)
        self._changed()

    def checkpoint(self) -> None:
        """Remember the current design for :meth:`undo` (call before an edit)."""
        with self.lock:
            self.undo_stack.append(self._snapshot())
            del self.undo_stack[:-200]
            self.redo_stack.clear()

    def undo(self) -> bool:
        """Go back one edit; False if there is nothing to undo."""
        with self.lock:
            if not self.undo_stack:
                return False
            self.redo_stack.append(self._snapshot())
            self._restore(self.undo_stack.pop())
            return True

    def redo(self) -> bool:
        """Re-apply the last undone edit; False if there is none."""
        with self.lock:
            if not self.redo_stack:
                return False
            self.undo_stack.append(self._snapshot())
            self._restore(self.redo_stack.pop())
            return True

    def _changed(self) -> None:
        self.version += 1
        self.t_view = None

    # ------------------------------------------------------------------ editing
    def drag(self, vertex: int, target: Any, mode: str = "project") -> DragResult:
        """Move ``vertex`` towards ``target`` (model units) by constrained steps.

        ``mode="project"``: the paper's Eq. 9 — the cursor displacement on the
        grabbed vertex is ``Δx0``, projected on the tangent space and scaled so the
        vertex advances by the cursor distance along its valid direction (one
        projection per step). ``mode="follow"``: the least-norm valid move that
        puts the vertex where the cursor is, as far as the mechanism allows
        (:meth:`DesignSolver.follow`). Either way Newton removes the residual
        after each step; moves longer than ``MAX_STEP`` of the model size are
        split. A refused step leaves the design where it was.
        """
        with self.lock:
            n = self.topo.n_vertices
            if not (isinstance(vertex, int | np.integer) and 0 <= int(vertex) < n):
                raise InvalidInput(f"vertex must be an integer in 0..{n - 1}, got {vertex!r}")
            k = int(vertex)
            if k in self.pins:
                raise InvalidInput(f"vertex {k} is pinned; unpin it (shift-click) to drag it")
            if mode not in ("project", "follow"):
                raise InvalidInput(f"drag mode must be 'project' or 'follow', got {mode!r}")
            tgt = np.asarray(target, dtype=np.float64).reshape(-1)
            if tgt.shape != (3,) or not np.all(np.isfinite(tgt)):
                raise InvalidInput(f"drag target must be 3 finite numbers, got {target!r}")
            from fabkit.origami.design import NORMAL_ATOL, PROJECT_RTOL
            s = self.solver
            delta = tgt - s.X[k]
            dist = float(np.linalg.norm(delta))
            if dist == 0.0:
                return DragResult(False, 0)
            nsteps = max(1, math.ceil(dist / (MAX_STEP * self.diagonal)))
            nsteps = min(nsteps, 8)
            done = 0
            tol, s.tol = s.tol, DRAG_TOL
            if DRAG_REFACTOR:
                s._refactor = True
            try:
                for i in range(nsteps):
                    d = (tgt - s.X[k]) / (nsteps - i)
                    if mode == "follow":
                        dx = s.follow([k], d[None, :])
                    else:
                        dx0 = np.zeros((n, 3))
                        dx0[k] = d
                        dx = s.project(dx0, rtol=PROJECT_RTOL,
                                       normal_atol=max(NORMAL_ATOL, DRAG_NORMAL_ATOL))
                        along = float(dx[k] @ d)
                        if along <= 1e-12 * float(d @ d):
                            raise SolverError(f"vertex {k} cannot move in that direction "
                                              "(no valid deformation of the mesh does it)")
                        gain = min(float(d @ d) / along,
                                   MAX_STEP * self.diagonal / max(float(np.abs(dx).max()),
                                                                  1e-300))
                        dx = dx * gain
                    s._advance(dx, predict=DRAG_PREDICT)
                    if DRAG_REFACTOR:
                        s._refactor = True  # the next update starts with a fresh factor
                    done += 1
            except (SolverError, GeometryError) as exc:
                self.message = (f"the drag is out of reach there: {exc}; the design stays at "
                                "the last valid state")
                if done:
                    self._changed()
                return DragResult(done > 0, done, self.message)
            finally:
                s.tol = tol
            self.message = ""
            self._changed()
            return DragResult(True, done)

    def toggle_pin(self, vertex: int) -> bool:
        """Pin / unpin ``vertex``; returns whether it is pinned now."""
        with self.lock:
            k = self._vertex(vertex)
            self.checkpoint()
            if k in self.pins:
                self.pins.discard(k)
            else:
                self.pins.add(k)
            try:
                self._build(np.array(self.solver.X))
            except FabkitError:
                self._restore(self.undo_stack.pop())
                raise
            self._changed()
            return k in self.pins

    def add_plane(self, vertices: Any) -> tuple[list[float], list[float]]:
        """Keep ``vertices`` (>= 3) on their best-fit plane from now on.

        The plane goes through their centroid with the normal of least variance;
        the state is Newton-projected onto it first.

        Raises
        ------
        InvalidInput
            Fewer than 3 vertices, bad ids. SolverError when they cannot be made
            coplanar (the design is left as it was).
        """
        with self.lock:
            vid = sorted({self._vertex(v) for v in vertices})
            if len(vid) < 3:
                raise InvalidInput(f"a plane needs at least 3 vertices, got {len(vid)}; "
                                   "alt-click vertices to select them")
            P = self.solver.X[vid]
            c = P.mean(axis=0)
            nrm = np.linalg.svd(P - c)[2][-1]
            self.checkpoint()
            self.planes.append((tuple(vid), tuple(c.tolist()), tuple(nrm.tolist())))
            try:
                self._build(np.array(self.solver.X))
            except FabkitError:
                self._restore(self.undo_stack.pop())
                raise
            self._changed()
            return c.tolist(), nrm.tolist()

    def clear_constraints(self) -> None:
        """Remove every pin, plane and rigid loop."""
        with self.lock:
            self.checkpoint()
            self.pins.clear()
            self.planes.clear()
            self.rigid = False
            self._build(np.array(self.solver.X))
            self._changed()

    def set_rigid(self, on: bool) -> None:
        """Keep the strips along both boundary loops rigid (cylinders, paper 2 §4, Fig. 8).

        Raises
        ------
        GeometryError
            The mesh has no two closed boundary loops (not a cylinder).
        """
        with self.lock:
            if bool(on) == self.rigid:
                return
            self.checkpoint()
            self.rigid = bool(on)
            try:
                self._build(np.array(self.solver.X))
            except FabkitError:
                self._restore(self.undo_stack.pop())
                raise
            self._changed()

    def set_target(self, path: str | os.PathLike[str], units: str | None = None) -> str:
        """Load a target surface (mesh file) for :meth:`pull`."""
        from fabkit.geometry.surface import Surface
        surf = Surface.load(path, units=units or self.units)
        with self.lock:
            self.target = surf
            self.target_name = Path(path).name
        return self.target_name

    def pull(self, steps: int = 10, weight: float = 1.0) -> float:
        """Move the design towards the target surface (Euler steps of TargetSurface).

        Returns the largest remaining distance to the surface (model units).
        """
        from fabkit.origami import TargetSurface
        with self.lock:
            if self.target is None:
                raise InvalidInput("no target surface: load one (a mesh file) first")
            if not 1 <= int(steps) <= 200:
                raise InvalidInput(f"steps must be in 1..200, got {steps}")
            free = np.setdiff1d(np.arange(self.topo.n_vertices), sorted(self.pins))
            self.checkpoint()
            try:
                self.solver.run([TargetSurface(self.target, free, weight)], steps=int(steps))
            except (SolverError, GeometryError) as exc:
                self._restore(self.undo_stack.pop())
                raise SolverError(f"pulling to the target surface failed: {exc}") from None
            self._changed()
            loc = self.target.locate(self.solver.X[free])
            return float(np.abs(loc.distance).max())

    def open(self, mesh: Any, source: str | None = None) -> None:
        """Replace the design by ``mesh`` (history is cleared)."""
        with self.lock:
            old = (self.mesh, self.source)
            try:
                self.source = source
                self._open(mesh)
            except FabkitError:
                self.mesh, self.source = old
                raise

    def _vertex(self, v: Any) -> int:
        n = self.topo.n_vertices
        try:
            k = int(v)
        except (TypeError, ValueError):
            raise InvalidInput(f"vertex must be an integer in 0..{n - 1}, got {v!r}") from None
        if not 0 <= k < n:
            raise InvalidInput(f"vertex must be in 0..{n - 1}, got {k}")
        return k

    # ------------------------------------------------------------------ views
    def crease_mesh(self) -> Any:
        """The current design as a CreaseMesh (reference = design state), cached per edit."""
        with self.lock:
            if self._cm_cache is None or self._cm_cache[0] != self.version:
                cm = self.solver.to_crease_mesh()
                self._cm_cache = (self.version, cm)
            return self._cm_cache[1]

    def t_design(self) -> float:
        """Folding parameter of the design state (Eq. 3)."""
        return float(self.crease_mesh().motion.t_reference)

    def fold(self, t: float) -> NDArray[np.float64]:
        """(n, 3) the design folded to ``t`` in [0, π] (the fold slider)."""
        from fabkit.origami.kinematics import check_t
        t = check_t(t)
        with self.lock:
            self.t_view = t
            return np.asarray(self.crease_mesh().fold(t))

    def residuals(self) -> dict[str, float]:
        """max |c| per group of Eq. 8 (radians) and of the extra constraints."""
        with self.lock:
            return self._residuals()[1]

    def _residuals(self) -> tuple[float, dict[str, float]]:
        """max |c| of the solver's rows and per group, from one evaluation of c."""
        con = self.solver.constraints
        c = con._evaluate(np.asarray(self.solver.X), jac=False, full=True)[0]
        out = {k: (float(np.abs(c[sl]).max()) if sl.stop > sl.start else 0.0)
               for k, sl in con.slices.items()}
        # the solver's residual leaves out the rows it dropped as redundant
        act = c if con.active is None else c[con.active]
        out["max"] = float(np.abs(act).max()) if act.size else 0.0
        return out["max"], out

    def flat_views(self) -> dict[str, Any]:
        """2D coordinates of the developed (t = 0) and flat-folded (t = π) states."""
        cm = self.crease_mesh()
        return {"developed": _plane_coords(cm.developed()),
                "flat_folded": _plane_coords(cm.flat_folded())}

    def edges(self) -> dict[str, Any]:
        """Edges with their letter (M/V/B/F/U) and kind (FL/CFL) at the design state."""
        cm = self.crease_mesh()
        return {"edges": np.asarray(cm.edges_vertices).tolist(),
                "assignment": [str(a) for a in cm.edges_assignment],
                "kind": [str(k) for k in cm.edges_kind]}

    def state(self, full: bool = True, encoding: str = "list") -> dict[str, Any]:
        """The JSON the page draws (``vertices`` = the design state, ``residual`` = max |c|).

        ``encoding="f32"`` (the light state of a drag update, ``full=False`` only):
        ``vertices_f32`` instead of ``vertices``, the (n, 3) state as base64 of
        little-endian float32, row-major — what the page draws (three.js keeps float32
        positions) at a tenth of the JSON time of the list of lists.
        """
        if encoding not in ("list", "f32"):
            raise InvalidInput(f"vertex encoding must be 'list' or 'f32', got {encoding!r}")
        with self.lock:
            X = np.asarray(self.solver.X)
            res, groups = self._residuals()
            verts: dict[str, Any] = (
                {"vertices_f32": _f32_base64(X)} if encoding == "f32" and not full
                else {"vertices": X.tolist()})
            out: dict[str, Any] = {
                "version": self.version, **verts,
                "residual": res, "residuals": groups, "pins": sorted(self.pins),
                "planes": [list(p[0]) for p in self.planes], "rigid": self.rigid,
                "can_undo": bool(self.undo_stack), "can_redo": bool(self.redo_stack),
                "message": self.message, "units": self.units,
                "target": self.target_name, "source": self.source or "",
            }
            if full:
                out["faces"] = np.asarray(self.topo.faces).tolist()
                out.update(self.edges())
                out.update(self.flat_views())
                out["t_design"] = self.t_design()
                out["n_vertices"] = self.topo.n_vertices
            return out

    # ------------------------------------------------------------------ analysis
    def thick_analysis(self, thickness: float, min_angle_deg: float,
                       collisions: bool = False, samples: int = 91) -> dict[str, Any]:
        """Folding range of thick panels (and optionally collisions) for this design.

        Parameters
        ----------
        thickness : float
            Panel thickness (model units), > 0.
        min_angle_deg : float
            δ: the smallest angle between folded panels, degrees in (0, 180).
        collisions : bool
            Also run :func:`fabkit.thickening.check_collisions` over the range.
        """
        from fabkit.thickening import check_collisions, thicken
        if not (isinstance(thickness, int | float) and math.isfinite(thickness)
                and thickness > 0):
            raise InvalidInput(f"thickness must be > 0 {self.units}, got {thickness!r}")
        if not (isinstance(min_angle_deg, int | float) and 0 < min_angle_deg < 180):
            raise InvalidInput(f"min angle must be in (0, 180) degrees, got {min_angle_deg!r}")
        cm = self.crease_mesh()
        th = thicken(cm, float(thickness), math.radians(min_angle_deg))
        lo, hi = th.folding_range(samples=samples)
        out: dict[str, Any] = {"thickness": float(thickness), "min_angle_deg": min_angle_deg,
                               "range_deg": [math.degrees(lo), math.degrees(hi)]}
        if collisions:
            rep = check_collisions(th, samples=8)
            out["collisions"] = {"clean": bool(rep.clean),
                                 "first_pair": list(rep.first_pair or ()),
                                 "first_t_deg": (math.degrees(rep.first_t)
                                                 if rep.first_t is not None else None)}
        return out

    # ------------------------------------------------------------------ files
    def save_fold(self, path: str | os.PathLike[str]) -> str:
        """Write the design (its state as reference, with motion frames) as FOLD."""
        p = Path(path)
        if p.suffix.lower() != ".fold":
            raise InvalidInput(f"save path must end in .fold, got {str(p)!r}")
        if not p.parent.is_dir():
            raise InvalidInput(f"folder {str(p.parent)!r} does not exist; create it first")
        cm = self.crease_mesh()
        cm.save(p, frames=list(np.linspace(0.0, math.pi, 9)))
        return str(p)

    def export(self, out: str | os.PathLike[str], thickness: float = 4.0,
               min_angle_deg: float = 20.0, fold_deg: float = 90.0,
               sheet: str = "1220x610", kerf: float = 0.0) -> dict[str, Any]:
        """Cut files, STEP, FOLD and report through the ``fabkit origami`` pipeline.

        The design is written as a FOLD file next to the output folder and run as
        an origami job (:func:`fabkit.run.run_job`), exactly as
        ``fabkit origami FILE --out OUT`` would.
        """
        import tempfile

        from fabkit.run import run_job
        from fabkit.run.jobs import parse_jobs
        outp = Path(out).resolve()
        try:
            w, h = (float(v) for v in str(sheet).lower().split("x"))
        except ValueError:
            raise InvalidInput(f"sheet must be WIDTHxHEIGHT (e.g. 1220x610), got {sheet!r}"
                               ) from None
        with tempfile.TemporaryDirectory(prefix="fabkit-studio-") as tmp:
            # the pipeline reads a crease pattern: the developed state (t = 0) of the
            # design on top, its folding motion (the design state among it) as frames
            fold_path = Path(tmp) / "design.fold"
            cm = self.crease_mesh()
            ts = sorted({*np.linspace(0.0, math.pi, 9).tolist(), self.t_design()})
            cm.save(fold_path, frames=ts, state=0.0)
            doc = {"name": outp.name or "design", "kind": "origami", "units": self.units,
                   "origami": {"file": str(fold_path), "generate": None,
                               "thickness": thickness, "min_angle_deg": min_angle_deg,
                               "fold_deg": fold_deg},
                   "sheet": {"size": [w, h], "kerf": kerf}}
            job = parse_jobs(doc, "studio")[0]
            report = run_job(job, outp)
        return {"out": str(outp), "summary": report.get("summary", {}),
                "files": [f["path"] for f in report.get("files", [])]}


def _f32_base64(X: NDArray[np.float64]) -> str:
    """(n, 3) coordinates as base64 of little-endian float32, row-major."""
    import base64
    return base64.b64encode(np.ascontiguousarray(X, dtype="<f4").tobytes()).decode("ascii")


def _plane_coords(P: Any) -> list[list[float]]:
    """(n, 2) coordinates of a flat state in its own plane (principal axes)."""
    P = np.asarray(P, dtype=np.float64)
    c = P.mean(axis=0)
    _, _, vt = np.linalg.svd(P - c, full_matrices=False)
    return ((P - c) @ vt[:2].T).tolist()
