"""Geodesic patterns by the level-set method (paper 1, §2.2, Fig. 6; Pottmann et al. 2010).

A vertex function φ, linear in each face, is optimised so that its level sets
φ = i·h (h = 1 here) are geodesics and lie a width w apart. The geodesic curvature of
the level sets is the divergence of the unit gradient, κ_g = div(∇φ/|∇φ|), and the
spacing of neighbouring level sets is h/|∇φ|, so the objective is

    F(φ) = Σ_v A_v (div(∇φ/|∇φ|))²  +  λ·area·Σ_v A_v (Δφ)²  +  ν·Σ_f A_f (|∇φ| − 1/w)²

(curvature of the level sets, a Laplacian smoothing term, spacing). With h = 1 every
term is dimensionless, so λ and ν do not depend on the model's size or units.

Discretisation (all operators in ``scipy.sparse``, built once per surface by
:class:`LevelSetOperators`):

* G (3m × n): the gradient of the piecewise linear field in each face;
* Div (n × 3m): the finite-volume divergence of a piecewise constant face field over
  the mixed Voronoi vertex cells (Meyer et al. 2003), ``Div = A_v⁻¹ (−Gᵀ A_f + B)``:
  −Gᵀ A_f is the flux through the cell's interior sides (the cotan divergence), B the
  flux through the mesh boundary, so a linear field on a plane has Div G φ = 0 at every
  vertex, boundary included;
* Δ = Div G, the cotan Laplacian (exact for quadratics on Delaunay meshes).

The unit gradient is u_f = g_f / N_f with N = S·s, the gradient norm
s_f = √(|g_f|² + ε²) averaged face → vertex → face (ε = 10⁻²/w keeps the Jacobian
bounded at critical points). Dividing each face by its own norm would make div u
oscillate by O(κ) on meshes of mixed valence (it converges only in the mean); with the
averaged norm it converges pointwise. The curvature term is summed over interior
vertices (the finite-volume divergence is first-order inconsistent in boundary cells).

The residual vector r(φ) stacks √A_v·div u, √(λ·area·A_v)·Δφ and
√(ν·A_f)(s_f − √(1/w² + ε²)). Its Jacobian is assembled sparse and analytically
(du = dg/N − g·dN/N², dN = S·(g/s)ᵀ dg, dg = G dφ). The Levenberg–Marquardt step
solves (JᵀJ + μI) δ = −Jᵀr by conjugate gradients on the exact operator (matrix-free),
preconditioned by the SuperLU (``splu``) factor of the normal matrix of the block-
diagonal part of J — one ring narrower, so its factor has a fraction of the fill of the
exact normal matrix's (on the 50k-face roof: ~2.3× faster per step than ``splu`` of the
exact JᵀJ, same step to 10⁻³). μ follows Nielsen's gain-ratio rule. If the pattern's
width leaves the tolerance, ν is raised (×4, continuing from the current field) until it
holds (``adapt_nu``). The curves are the level sets, extracted by marching triangles
(:func:`fabkit.geometry.distance.isolines`), so they keep face ids and barycentrics; per level
the longest component is a curve, shorter ones are reported as dropped.

Examples
--------
>>> from fabkit.geometry.builtin import cylinder
>>> s = cylinder(radius=500.0, height=600.0, angle=1.2, resolution=(13, 9))
>>> p = level_set(s, width=150.0, max_iterations=5)
>>> p.params["method"], len(p.curves) >= 3
('level-set', True)
"""

from __future__ import annotations

import math
import time
import weakref
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.linalg import splu

from fabkit._util.arrays import check_positive
from fabkit.errors import GeometryError, InvalidInput, SolverError
from fabkit.geometry.curve_ops import geodesic_curvature, resample
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.distance import DistanceSolver, isolines
from fabkit.geometry.surface import Surface
from fabkit.patterns.curves import as_surface_curve, default_source
from fabkit.patterns.metrics import pattern_metrics
from fabkit.patterns.value import Pattern, _fingerprint, check_width

__all__ = [
    "DEFAULT_LAMBDA",
    "DEFAULT_NU",
    "LevelSetOperators",
    "LevelSetResult",
    "extract_levels",
    "initial_field",
    "level_set",
    "level_set_energy",
    "mixed_voronoi_areas",
    "optimize_level_set",
]

DEFAULT_LAMBDA = 1e-4
"""Default weight λ of the Laplacian smoothing term."""
DEFAULT_NU = 1.0
"""Default weight ν of the spacing term."""

_EPS_REL = 1e-2  # gradient regularisation ε = _EPS_REL / w


# ============================================================================ operators
class LevelSetOperators:
    """Sparse differential operators of a surface for the level-set objective.

    Parameters
    ----------
    surface : Surface

    Attributes
    ----------
    G : (3m, n) csr_matrix
        Face gradient: rows ``3f .. 3f+2`` give ∇φ in face ``f`` (xyz, 1/length).
    Div : (n, 3m) csr_matrix
        Pointwise finite-volume divergence of a face vector field (1/length).
    Lap : (n, n) csr_matrix
        ``Div @ G``, the pointwise cotan Laplacian with boundary flux (1/length²).
    face_areas : (m,) float
    vertex_areas : (n,) float
        Mixed Voronoi cell areas (:func:`mixed_voronoi_areas`); they weight the
        per-vertex terms and turn integrated divergence into pointwise values.
    vertex_weights : (n,) float
        √A_v on interior vertices, 0 on the boundary (weights of the curvature term).
    S : (m, m) csr_matrix
        Face → vertex (area-weighted) → face (⅓ each corner) averaging.
    """

    def __init__(self, surface: Surface) -> None:
        self.surface = surface
        V, F = surface.vertices, surface.faces
        n, m = surface.n_vertices, surface.n_faces
        A = surface.face_areas
        N = surface.face_normals
        # local gradient of the hat function of corner k: n × e_k / (2A), e_k opposite
        gl = np.empty((m, 3, 3))  # (face, xyz, corner)
        for k in range(3):
            e = V[F[:, (k + 2) % 3]] - V[F[:, (k + 1) % 3]]
            gl[:, :, k] = np.cross(N, e) / (2.0 * A[:, None])
        self.local_gradients = gl
        rows = np.repeat(3 * np.arange(m)[:, None] + np.arange(3)[None, :], 3, axis=1)
        cols = np.tile(F, (1, 3)).reshape(m, 3, 3)  # (face, xyz, corner) -> vertex
        self._g_rows = rows.reshape(m, 3, 3)
        self._g_cols = cols
        self.G = sp.csr_matrix((gl.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * m, n))
        # boundary flux: ½ (e × n_f) to both ends of every boundary half-edge
        twin = surface.halfedge_twin
        bh = np.nonzero(twin < 0)[0]
        bf, bk = bh // 3, bh % 3
        a, b = F[bf, bk], F[bf, (bk + 1) % 3]
        flux = 0.5 * np.cross(V[b] - V[a], N[bf])  # (nb, 3): outward normal × length / 2
        br = np.concatenate([np.repeat(a, 3), np.repeat(b, 3)])
        bc = np.tile((3 * bf[:, None] + np.arange(3)).ravel(), 2)
        B = sp.csr_matrix((np.tile(flux.ravel(), 2), (br, bc)), shape=(n, 3 * m))
        self.face_areas = A
        self.vertex_areas = mixed_voronoi_areas(surface)
        Af3 = sp.diags(np.repeat(A, 3))
        self.Div = (sp.diags(1.0 / self.vertex_areas) @ (B - self.G.T @ Af3)).tocsr()
        self.Lap = (self.Div @ self.G).tocsr()
        self.area = float(A.sum())
        # √A_v weights of the per-vertex terms; zero on the boundary, where the
        # finite-volume divergence is only first-order consistent (u is taken at face
        # centroids h/3 inside the boundary edge: an O(1/r) error in a cell of area h²/2)
        self.interior_area = float(self.vertex_areas[~surface.is_boundary_vertex].sum()) \
            or self.area
        self.vertex_weights = np.where(surface.is_boundary_vertex, 0.0,
                                       np.sqrt(self.vertex_areas))
        # face <- vertex <- face averaging of the gradient norm (see _residual)
        fid = np.repeat(np.arange(m), 3)
        VF = sp.csr_matrix((np.repeat(A, 3), (F.ravel(), fid)), shape=(n, m))
        VF = sp.diags(1.0 / np.asarray(VF.sum(axis=1)).ravel()) @ VF
        FV = sp.csr_matrix((np.full(3 * m, 1.0 / 3.0), (fid, F.ravel())), shape=(m, n))
        self.S = (FV @ VF).tocsr()
        self.S_diag = self.S.diagonal()

    @classmethod
    def for_surface(cls, surface: Surface) -> LevelSetOperators:
        """The cached operators of ``surface``."""
        ops = _OPS.get(surface)
        if ops is None:
            ops = cls(surface)
            _OPS[surface] = ops
        return ops

    def gradients(self, phi: NDArray[np.float64]) -> NDArray[np.float64]:
        """(m, 3) face gradients of the vertex field ``phi`` (n,)."""
        return np.asarray(self.G @ phi).reshape(-1, 3)

    def unit_gradient_divergence(self, phi: NDArray[np.float64],
                                 eps: float = 0.0) -> NDArray[np.float64]:
        """(n,) div(∇φ/|∇φ|) at the vertices (1/length): the geodesic curvature of the
        level set through each vertex (its sign follows the orientation; the objective
        uses the square).

        The face gradients are divided by the gradient norm averaged face → vertex →
        face (``S``), as in the objective: dividing each face by its own norm makes the
        divergence oscillate by O(1/r) on irregular valences (it converges only in the
        mean), the averaged norm converges pointwise.
        """
        g = self.gradients(np.asarray(phi, dtype=np.float64))
        s = np.sqrt(np.einsum("ij,ij->i", g, g) + eps * eps)
        N = np.asarray(self.S @ s)
        return np.asarray(self.Div @ (g / np.where(N > 0, N, 1.0)[:, None]).ravel())


def mixed_voronoi_areas(surface: Surface) -> NDArray[np.float64]:
    """(n,) mixed Voronoi cell areas (Meyer, Desbrun, Schröder, Barr 2003).

    In a non-obtuse triangle each corner gets its Voronoi part
    ⅛(|e_ij|² cot γ_k + |e_ik|² cot γ_j); in an obtuse one the obtuse corner gets A/2
    and the others A/4. The cells end at the edge midpoints, so the cotan divergence
    divided by them is the mean divergence over the cell: a quadratic has a constant
    Laplacian on any Delaunay mesh, which barycentric areas miss on irregular valences.
    """
    V, F = surface.vertices, surface.faces
    A = surface.face_areas
    ang = surface.corner_angles  # (m, 3)
    cot = 1.0 / np.tan(np.clip(ang, 1e-12, np.pi - 1e-12))
    l2 = np.stack([np.sum((V[F[:, (k + 1) % 3]] - V[F[:, (k + 2) % 3]]) ** 2, axis=1)
                   for k in range(3)], 1)  # squared length of the edge opposite corner k
    vor = np.empty_like(l2)
    for k in range(3):
        j, i = (k + 1) % 3, (k + 2) % 3
        vor[:, k] = (l2[:, j] * cot[:, j] + l2[:, i] * cot[:, i]) / 8.0
    obtuse = ang > 0.5 * np.pi + 1e-12
    any_obt = obtuse.any(axis=1)
    vor[any_obt] = np.where(obtuse[any_obt], 0.5, 0.25) * A[any_obt, None]
    return np.bincount(F.ravel(), weights=vor.ravel(),
                       minlength=surface.n_vertices).astype(np.float64)


_OPS: weakref.WeakKeyDictionary[Surface, LevelSetOperators] = weakref.WeakKeyDictionary()


# ============================================================================ objective
@dataclass(frozen=True)
class _Weights:
    lam: float
    nu: float
    inv_w: float
    eps: float


def _residual(ops: LevelSetOperators, phi: NDArray[np.float64], wt: _Weights
              ) -> tuple[NDArray[np.float64], dict[str, Any]]:
    g = ops.gradients(phi)
    gg = np.einsum("ij,ij->i", g, g)
    s = np.sqrt(gg + wt.eps ** 2)
    N = np.asarray(ops.S @ s)
    u = g / N[:, None]
    sa = ops.vertex_weights
    r1 = sa * np.asarray(ops.Div @ u.ravel())
    r2 = math.sqrt(wt.lam * ops.area) * np.sqrt(ops.vertex_areas) * np.asarray(ops.Lap @ phi)
    r3 = np.sqrt(wt.nu * ops.face_areas) * (s - math.hypot(wt.inv_w, wt.eps))
    return np.concatenate([r1, r2, r3]), {"g": g, "s": s, "N": N, "gg": gg,
                                          "terms": (float(r1 @ r1), float(r2 @ r2),
                                                    float(r3 @ r3))}


def _jacobian(ops: LevelSetOperators, aux: dict[str, Any], wt: _Weights,
              J2: sp.csr_matrix, M1: sp.csr_matrix) -> sp.csr_matrix:
    m = ops.surface.n_faces
    n = ops.surface.n_vertices
    F = ops.surface.faces
    g, s, N = aux["g"], aux["s"], aux["N"]
    gl = ops.local_gradients  # (m, 3, 3): d g_f / d φ_corner
    fid = np.repeat(np.arange(m), 3)
    # ds_f/dφ = (g_f / s_f)ᵀ G_f ;  dN/dφ = S · ds/dφ
    ds = np.einsum("fi,fik->fk", g / s[:, None], gl)
    Ds = sp.csr_matrix((ds.ravel(), (fid, F.ravel())), shape=(m, n))
    dN = (ops.S @ Ds).tocsr()
    # du_f = dg_f / N_f − g_f dN_f / N_f²
    Ju = sp.diags(np.repeat(1.0 / N, 3)) @ ops.G
    Gb = sp.csr_matrix(((g / (N ** 2)[:, None]).ravel(),
                        (np.arange(3 * m), np.repeat(np.arange(m), 3))), shape=(3 * m, m))
    J1 = M1 @ (Ju - Gb @ dN)
    J3 = sp.diags(np.sqrt(wt.nu * ops.face_areas)) @ Ds
    return sp.vstack([J1, J2, J3], format="csr")


def _jacobian_local(ops: LevelSetOperators, aux: dict[str, Any], wt: _Weights,
                    J2: sp.csr_matrix, M1: sp.csr_matrix) -> sp.csr_matrix:
    """The Jacobian with only the face's own share of the norm averaging,
    du_f = (I − S_ff (s_f/N_f) ĝĝᵀ) dg_f / N_f (the block diagonal of the exact
    derivative): one ring narrower, its normal matrix factors with a fraction of the
    fill. Used only to precondition the exact step (PCG)."""
    m = ops.surface.n_faces
    n = ops.surface.n_vertices
    F = ops.surface.faces
    g, s, N = aux["g"], aux["s"], aux["N"]
    gl = ops.local_gradients
    gh = g / s[:, None]
    c = ops.S_diag * s / N  # the face's own share of its averaged norm
    P = (np.eye(3)[None] - c[:, None, None] * np.einsum("fi,fj->fij", gh, gh)) \
        / N[:, None, None]
    PG = np.einsum("fij,fjk->fik", P, gl)
    PGm = sp.csr_matrix((PG.ravel(), (ops._g_rows.ravel(), ops._g_cols.ravel())),
                        shape=(3 * m, n))
    d3 = np.sqrt(wt.nu * ops.face_areas)[:, None] * np.einsum("fi,fik->fk", gh, gl)
    J3 = sp.csr_matrix((d3.ravel(), (np.repeat(np.arange(m), 3), F.ravel())), shape=(m, n))
    return sp.vstack([M1 @ PGm, J2, J3], format="csr")


def level_set_energy(surface: Surface, phi: ArrayLike, width: float, *,
                     lam: float = DEFAULT_LAMBDA, nu: float = DEFAULT_NU) -> dict[str, float]:
    """The three terms of the level-set objective for a vertex field.

    Parameters
    ----------
    surface : Surface
    phi : (n,) float
        Vertex values; the level sets φ = i are the curves (h = 1).
    width : float
        Asked distance between neighbouring level sets, model units.
    lam, nu : float
        Weights λ and ν.

    Returns
    -------
    dict
        ``curvature`` (Σ A_v κ_g²), ``smoothness`` (λ·area·Σ A_v (Δφ)²), ``spacing``
        (ν·Σ A_f (|∇φ| − 1/w)²) and ``total``; ``width_deviation_rms`` and
        ``width_deviation_max`` (relative deviation of the local spacing 1/|∇φ| from w,
        area-weighted RMS and max over the faces); ``kappa_rms`` (√(curvature/area)).
    """
    ops = LevelSetOperators.for_surface(surface)
    w = check_positive(width, "width", surface.units)
    p = _check_phi(surface, phi, "phi")
    wt = _weights(lam, nu, w)
    _, aux = _residual(ops, p, wt)
    return _report(ops, aux, wt)


def _report(ops: LevelSetOperators, aux: dict[str, Any], wt: _Weights) -> dict[str, float]:
    t1, t2, t3 = aux["terms"]
    spacing = 1.0 / np.maximum(np.sqrt(aux["gg"]) * (1.0 / wt.inv_w), 1e-300)  # w_local / w
    dev = np.abs(spacing - 1.0)
    A = ops.face_areas
    return {"curvature": t1, "smoothness": t2, "spacing": t3, "total": t1 + t2 + t3,
            "kappa_rms": math.sqrt(t1 / ops.interior_area),
            "width_deviation_rms": float(np.sqrt((A * dev ** 2).sum() / A.sum())),
            "width_deviation_max": float(dev.max())}


def _weights(lam: float, nu: float, w: float) -> _Weights:
    for name, val in (("lam", lam), ("nu", nu)):
        try:
            x = float(val)
        except (TypeError, ValueError):
            raise InvalidInput(f"{name} must be a number ≥ 0, got {val!r}") from None
        if not math.isfinite(x) or x < 0:
            raise InvalidInput(f"{name} (weight of the "
                               f"{'Laplacian' if name == 'lam' else 'spacing'} term) must be "
                               f"a finite number ≥ 0, got {val!r}; the default is "
                               f"{DEFAULT_LAMBDA if name == 'lam' else DEFAULT_NU:g}")
    return _Weights(float(lam), float(nu), 1.0 / w, _EPS_REL / w)


def _check_phi(surface: Surface, phi: ArrayLike, name: str) -> NDArray[np.float64]:
    p = np.asarray(phi, dtype=np.float64).reshape(-1)
    if len(p) != surface.n_vertices:
        raise InvalidInput(f"{name} must have one value per vertex ({surface.n_vertices}), "
                           f"got {len(p)}")
    if not np.all(np.isfinite(p)):
        bad = np.nonzero(~np.isfinite(p))[0]
        raise InvalidInput(f"{name} must be finite, got {len(bad)} non-finite values",
                           ids=bad[:20].tolist(), kind="vertices")
    return p


# ============================================================================ optimiser
@dataclass(frozen=True, eq=False)
class LevelSetResult:
    """Outcome of :func:`optimize_level_set`.

    Attributes
    ----------
    phi : (n,) float64
        Optimised vertex field (level sets φ = i are the curves).
    phi0 : (n,) float64
        The initial field.
    initial, final : dict
        :func:`level_set_energy` reports of ``phi0`` and ``phi``.
    history : tuple of float
        Objective after each accepted step (first entry: the initial value).
    iterations : int
        Levenberg–Marquardt iterations (Jacobian evaluations).
    converged : bool
    seconds : float
        Wall time of the optimisation.
    params : dict
        ``width``, ``lam``, ``nu``, ``eps`` and the stopping settings.
    """

    phi: NDArray[np.float64]
    phi0: NDArray[np.float64]
    initial: dict[str, float]
    final: dict[str, float]
    history: tuple[float, ...]
    iterations: int
    converged: bool
    seconds: float
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for k in ("phi", "phi0"):
            a = np.array(getattr(self, k), dtype=np.float64, copy=True)
            a.flags.writeable = False
            object.__setattr__(self, k, a)


def optimize_level_set(surface: Surface, phi0: ArrayLike, width: float, *,
                       lam: float = DEFAULT_LAMBDA, nu: float = DEFAULT_NU,
                       max_iterations: int = 30, ftol: float = 1e-4, gtol: float = 1e-10,
                       cg_rtol: float = 1e-3, fixed: ArrayLike | None = None
                       ) -> LevelSetResult:
    """Minimise the level-set objective by sparse Levenberg–Marquardt.

    Parameters
    ----------
    surface : Surface
    phi0 : (n,) float
        Initial vertex field, e.g. a signed geodesic distance divided by ``width``.
    width : float
        Asked spacing w of the level sets φ = i, model units, > 0.
    lam : float
        Weight λ ≥ 0 of the Laplacian term (multiplied by the surface area).
    nu : float
        Weight ν ≥ 0 of the spacing term.
    max_iterations : int
        Jacobian evaluations at most.
    ftol : float
        Stop when an accepted step lowers F by less than ``ftol``·F.
    gtol : float
        Stop when ‖Jᵀr‖∞ ≤ ``gtol``·(1 + F).
    cg_rtol : float
        Relative residual at which the preconditioned CG solve of each damped step
        stops.
    fixed : (k,) int, optional
        Vertices whose values are kept (not used by default; the objective is invariant
        under φ + c and the damped step never changes the mean).

    Returns
    -------
    LevelSetResult

    Raises
    ------
    InvalidInput
        ``lam`` or ``nu`` < 0, ``width`` ≤ 0, ``phi0`` of the wrong length or not finite.
    SolverError
        The linear solve fails (a singular system even with damping).
    """
    w = check_width(surface, width, fits=False)
    wt = _weights(lam, nu, w)
    p0 = _check_phi(surface, phi0, "phi0")
    if int(max_iterations) < 0:
        raise InvalidInput(f"max_iterations must be ≥ 0, got {max_iterations!r}")
    t0 = time.perf_counter()
    ops = LevelSetOperators.for_surface(surface)
    n = surface.n_vertices
    sa = sp.diags(ops.vertex_weights)
    M1 = (sa @ ops.Div).tocsr()
    J2 = (math.sqrt(wt.lam * ops.area) * (sp.diags(np.sqrt(ops.vertex_areas)) @ ops.Lap)
          ).tocsr()
    free = np.ones(n, bool)
    if fixed is not None:
        from fabkit._util.arrays import check_indices
        free[check_indices(np.asarray(fixed).reshape(-1), n, "fixed", "vertices")] = False
    fi = np.nonzero(free)[0]
    phi = p0.copy()
    r, aux = _residual(ops, phi, wt)
    F = 0.5 * float(r @ r)
    first = _report(ops, aux, wt)
    hist = [2.0 * F]
    mu = -1.0
    grow = 2.0
    it = 0
    converged = False
    eye = sp.identity(len(fi), format="csc")
    cg_iters = 0
    while it < max_iterations:
        it += 1
        J = _jacobian(ops, aux, wt, J2, M1)
        Jl = _jacobian_local(ops, aux, wt, J2, M1)
        if len(fi) < n:
            J, Jl = J[:, fi], Jl[:, fi]
        JT = J.T.tocsr()
        JtJl = (Jl.T @ Jl).tocsc()
        grad = np.asarray(JT @ r)
        if float(np.abs(grad).max()) <= gtol * (1.0 + F):
            converged = True
            break
        if mu < 0:
            mu = 1e-6 * float(JtJl.diagonal().max())
        accepted = False
        for _ in range(30):
            delta, k = _damped_step(J, JT, JtJl, eye, mu, grad, cg_rtol)
            cg_iters += k
            if delta is None:
                mu *= grow
                grow *= 2.0
                if mu > 1e30:
                    raise SolverError("level-set step: the damped normal equations stay "
                                      "singular; check the surface for near-degenerate "
                                      "faces")
                continue
            trial = phi.copy()
            trial[fi] += delta
            r_new, aux_new = _residual(ops, trial, wt)
            F_new = 0.5 * float(r_new @ r_new)
            Jd = J @ delta
            pred = -float(delta @ grad) - 0.5 * float(Jd @ Jd)
            rho = (F - F_new) / pred if pred > 0 else -1.0
            if rho > 0 and np.isfinite(F_new):
                dec = F - F_new
                phi, r, aux, F = trial, r_new, aux_new, F_new
                hist.append(2.0 * F)
                mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                grow = 2.0
                accepted = True
                break
            mu *= grow
            grow *= 2.0
        if not accepted:
            converged = True  # no descent step at any damping: a (local) minimum
            break
        if dec <= ftol * max(F, 1e-300):
            converged = True
            break
    last = _report(ops, aux, wt)
    params = {"width": w, "lam": wt.lam, "nu": wt.nu, "eps": wt.eps,
              "max_iterations": int(max_iterations), "ftol": ftol, "gtol": gtol,
              "cg_rtol": cg_rtol, "cg_iterations": cg_iters}
    return LevelSetResult(phi, p0, first, last, tuple(hist), it, converged,
                          time.perf_counter() - t0, params)


def _damped_step(J: sp.csr_matrix, JT: sp.csr_matrix, JtJl: sp.csc_matrix,
                 eye: sp.csc_matrix, mu: float, grad: NDArray[np.float64], rtol: float
                 ) -> tuple[NDArray[np.float64] | None, int]:
    """Solve (JᵀJ + μI) δ = −Jᵀr by conjugate gradients on the exact operator
    (matrix-free: Jᵀ(Jv) + μv), preconditioned by the SuperLU factor of the local
    normal matrix J_lᵀJ_l + μI. Returns (δ, CG iterations) or (None, 0) if the factor
    is singular."""
    from scipy.sparse.linalg import LinearOperator, cg

    try:
        lu = splu((JtJl + mu * eye).tocsc(), permc_spec="COLAMD",
                  options={"SymmetricMode": False})
    except RuntimeError:
        return None, 0
    nn = len(grad)
    A = LinearOperator((nn, nn), matvec=lambda v: JT @ (J @ v) + mu * v, dtype=np.float64)
    M = LinearOperator((nn, nn), matvec=lu.solve, dtype=np.float64)
    count = [0]

    def tick(_: Any) -> None:
        count[0] += 1

    x0 = -lu.solve(grad)
    x, _ = cg(A, -grad, x0=x0, M=M, rtol=rtol, maxiter=200, callback=tick)
    if not np.all(np.isfinite(x)):
        return None, count[0]
    return np.asarray(x), count[0]


# ============================================================================ pattern
def _curve_kappa(surface: Surface, curves: list[SurfaceCurve]) -> dict[str, float | None]:
    """Geodesic curvature of extracted curves (resampled at the mean edge length):
    ∫κ_g² ds, RMS and max |κ_g| (1/length)."""
    if not curves:
        return {"energy": None, "rms": None, "max": None}
    e, L, mx = 0.0, 0.0, 0.0
    h = surface.mean_edge_length
    for c0 in curves:
        # marching-triangles samples can be arbitrarily close (an isoline grazing a
        # vertex); turning angle / tiny segment is no curvature: resample at ~h first
        c = resample(surface, c0, spacing=min(h, 0.5 * c0.length))
        k = geodesic_curvature(surface, c)
        seg = np.linalg.norm(np.diff(c.points, axis=0), axis=1)
        ds = np.zeros(len(c))
        ds[:-1] += 0.5 * seg
        ds[1:] += 0.5 * seg
        inner = slice(1, len(c) - 1)
        e += float((k[inner] ** 2 * ds[inner]).sum())
        L += float(ds[inner].sum())
        if len(c) > 2:
            mx = max(mx, float(np.abs(k[inner]).max()))
    return {"energy": e, "rms": math.sqrt(e / L) if L > 0 else None, "max": mx}


def extract_levels(surface: Surface, phi: ArrayLike, min_length: float
                   ) -> tuple[list[SurfaceCurve], list[dict[str, Any]]]:
    """The longest component of every level set φ = i (i integer) at least
    ``min_length`` long, ordered by i; and a record of the dropped shorter pieces."""
    p = np.asarray(phi, dtype=np.float64)
    lo, hi = math.ceil(float(p.min())), math.floor(float(p.max()))
    curves: list[SurfaceCurve] = []
    dropped: list[dict[str, Any]] = []
    for i in range(lo, hi + 1):
        comps = isolines(surface, p, float(i))
        keep = [c for c in comps if c.length >= min_length]
        if not keep:
            continue
        c = keep[0]
        curves.append(SurfaceCurve(c.points, c.faces, c.barycentric, c.tangents, c.normals,
                                   c.hit_boundary, c.breakpoints,
                                   {**c.meta, "method": "level-set", "level": i}))
        for extra in keep[1:]:
            dropped.append({"level": i, "length": float(extra.length)})
    return curves, dropped


def initial_field(surface: Surface, width: float,
                  source: SurfaceCurve | ArrayLike | None = None) -> NDArray[np.float64]:
    """φ₀ = signed geodesic distance from the source curve / width (signed heat method);
    the source is :func:`fabkit.patterns.pattern.default_source` unless given."""
    src = default_source(surface) if source is None else as_surface_curve(surface, source)
    try:
        d = DistanceSolver.for_surface(surface).from_curve(src, signed=True).values
    except ValueError as exc:  # potpourri3d's factorisation failed
        if isinstance(exc, InvalidInput):
            raise
        raise GeometryError(f"the signed heat distance from the source failed ({exc}); "
                            "pass phi0 or another source curve") from None
    return np.asarray(d, dtype=np.float64) / width


def level_set(surface: Surface, *, width: float, tolerance: float = 0.07,
                      source: SurfaceCurve | ArrayLike | None = None,
                      phi0: ArrayLike | None = None, lam: float = DEFAULT_LAMBDA,
                      nu: float = DEFAULT_NU,
                      max_iterations: int = 30, min_length: float | None = None,
                      adapt_nu: bool = True, nu_max: float = 256.0) -> Pattern:
    """A pattern of geodesic level sets spaced ≈ ``width`` (level-set method, §2.2).

    φ₀ is the signed geodesic distance from ``source`` divided by ``width`` (or the
    given ``phi0``); :func:`optimize_level_set` lowers the geodesic curvature of its
    level sets while ν keeps the spacing; the curves are the level sets φ = i.

    Parameters
    ----------
    surface : Surface
    width : float
        Asked strip width w, model units, > 0 and smaller than the surface.
    source : SurfaceCurve or (k, 3) float, optional
        Curve the initial distance field is measured from (default
        :func:`~fabkit.patterns.pattern.default_source`).
    phi0 : (n,) float, optional
        Initial field instead of the distance (level sets at integers).
    lam, nu : float
        Weights λ (Laplacian) and ν (spacing), ≥ 0.
    tolerance : float
        Relative width band for the metrics' ``fraction_within``.
    max_iterations : int
    min_length : float, optional
        Level-set components shorter than this are dropped (default ``width``).
    adapt_nu : bool
        If the pattern's width deviation (distance to the nearest neighbour curve)
        exceeds ``tolerance``, multiply ν by 4 and continue from the current field, up to
        ``nu_max``: the width is held and as much straightness kept as that allows. The
        ν used is ``params["nu"]``; every round is in ``metrics["level_set"]["rounds"]``.
        With ``adapt_nu=False`` the result at the given ν is returned as it is.
    nu_max : float
        Largest ν the adaptation tries.

    Returns
    -------
    Pattern
        ``params["method"] == "level-set"``; ``metrics`` from
        :func:`~fabkit.patterns.pattern.pattern_metrics` plus ``metrics["level_set"]``: the
        objective terms, κ_g RMS and the field's width deviation before (``initial``) and
        after (``final``) optimisation, the geodesic curvature of the extracted curves
        (``curves_initial`` / ``curves_final``), iterations and wall time.

    Raises
    ------
    InvalidInput
        Bad width, weights < 0, a source off the surface, ``phi0`` of the wrong length.
    """
    w = check_width(surface, width)
    tau = check_positive(tolerance, "tolerance")
    _weights(lam, nu, w)
    p0 = initial_field(surface, w, source) if phi0 is None else _check_phi(surface, phi0,
                                                                           "phi0")
    if float(p0.max() - p0.min()) < 1.0:
        raise InvalidInput(f"width {w:g} {surface.units} leaves no room for two level sets "
                           "on this surface; give a smaller width")
    min_len = w if min_length is None else check_positive(min_length, "min_length")
    nu_cur = float(nu)
    start = p0
    rounds: list[dict[str, Any]] = []
    first: LevelSetResult | None = None
    iters, secs = 0, 0.0
    while True:
        res = optimize_level_set(surface, start, w, lam=lam, nu=nu_cur,
                                 max_iterations=max_iterations)
        first = first or res
        iters += res.iterations
        secs += res.seconds
        curves, dropped = extract_levels(surface, res.phi, min_len)
        if len(curves) < 2:
            raise InvalidInput(f"width {w:g} {surface.units} gives fewer than two level "
                               f"sets longer than {min_len:g}; give a smaller width")
        metrics, nw = pattern_metrics(surface, curves, w, tau)
        dev = metrics["width_deviation_max"]
        rounds.append({"nu": nu_cur, "width_deviation_max": dev,
                       "kappa_rms": res.final["kappa_rms"], "iterations": res.iterations})
        if not adapt_nu or dev is None or dev <= tau or 4.0 * max(nu_cur, 0.25) > nu_max:
            break
        nu_cur = 4.0 * max(nu_cur, 0.25)
        start = res.phi
    curves0, _ = extract_levels(surface, p0, min_len)
    metrics["level_set"] = {
        "initial": first.initial, "final": res.final, "iterations": iters,
        "converged": res.converged, "seconds": secs, "history": list(res.history),
        "rounds": rounds,
        "curves_initial": _curve_kappa(surface, curves0),
        "curves_final": _curve_kappa(surface, curves),
        "dropped_components": dropped,
    }
    params = {"method": "level-set", "width": w, "tolerance": tau, "lam": float(lam),
              "nu": nu_cur, "nu_asked": float(nu), "adapt_nu": bool(adapt_nu),
              "max_iterations": int(max_iterations), "min_length": min_len,
              "source": "phi0" if phi0 is not None else ("default_source" if source is None
                                                         else "curve"),
              "levels": [int(c.meta["level"]) for c in curves]}
    return Pattern(tuple(curves), params, metrics, tuple(nw), (), surface.units,
                   _fingerprint(surface))
