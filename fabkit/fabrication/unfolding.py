"""Development of panel strips into flat cutting outlines.

A strip (:class:`fabkit.strips.strip.Strip`) is a ruled panel sampled per ruling. Its
flat state is found in two ways:

* **Exact development** (developable panels: tangent developables, generator
  strips of cylinders and cones, any strip whose consecutive rulings are
  coplanar). The triangle strip ``[l_i, r_i, r_{i+1}]``, ``[l_i, r_{i+1}, l_{i+1}]``
  is laid flat triangle by triangle from its edge lengths. Each triangle is
  first placed in its own intrinsic frame (law of cosines); the rigid motions
  that glue consecutive triangles along their shared edge are unit complex
  numbers and translations, composed by a cumulative product / sum — one
  vectorised pass instead of a Python loop. Every edge length of the triangle
  strip is kept to rounding; for a planar-quad strip the second diagonal of each
  quad is kept too, which is the test for exactness.
* **Least-distortion flattening** (non-developable panels, e.g. the binormal
  strips of paper 1 §3.2). The ruled surface is sampled on a grid of
  ``n_across`` points per ruling; the flat positions minimise the relative
  length error of all grid edges — rulings, rails and *both* diagonals of every
  quad (a triangle strip alone is always developable, so the second diagonal is
  what carries the twist) — by Levenberg–Marquardt on the banded normal
  equations of the analytic sparse Jacobian (or :func:`scipy.optimize.least_squares`
  with the same Jacobian), seeded by the exact development. The per-edge strain
  ``(flat - 3D) / 3D`` is reported and compared with the material's allowed
  strain ``C² / 2`` (paper 1 §4, ``C = sqrt(2 σ_max / E)``).

The flat panel is seen from the side the strip normals point to (the outer face
of the panel); its outline is counter-clockwise. It is placed with its centre
line along +x, starting at the origin. A geodesic centre line develops into a
straight line; the deviation is reported in ``meta``.

The panel carries its rectangle measures ("can be cut from a rectangle",
:func:`fabkit.fabrication.layout.rectangle_measures`) and its label, placed by
:func:`~fabkit.fabrication.layout.place_label` with the 6/9 rule of
:func:`~fabkit.fabrication.layout.flat_label`.

Beyond single strips:

* :func:`split_strip` cuts a strip too long for the sheet at rulings into pieces
  with splice tabs and matching joint labels.
* :func:`fabkit.fabrication.islands.develop_crease_pattern` (plain FOLD-style arrays) and
  :func:`~fabkit.fabrication.islands.develop_crease_mesh` (a :class:`fabkit.origami.CreaseMesh`)
   lay the
  developed state of a crease mesh flat as non-overlapping islands with glue tabs
  and matching edge labels on both sides of every cut (paper 2 §5: perforated,
  "pasted together", folded).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.optimize import least_squares
from shapely.geometry import Polygon

from fabkit._util.arrays import check_finite, check_positive
from fabkit.errors import GeometryError, InvalidInput, NotAdmissible, SolverError
from fabkit.fabrication.flat_parts import FlatPanel
from fabkit.fabrication.layout import flat_label, place_label, rectangle_measures
from fabkit.strips.strip import Strip
from fabkit.strips.trim import merge_close_rulings

__all__ = [
    "allowed_strain",
    "develop_crease_mesh",
    "develop_crease_pattern",
    "develop_triangle_chain",
    "split_strip",
    "unfold",
    "unfold_many",
]

def allowed_strain(material: Any = None, max_strain: float | None = None) -> float | None:
    """Allowed edge strain from a material (``C² / 2``) or an explicit value.

    Parameters
    ----------
    material : str or object, optional
        A material name of :data:`fabkit.strips.mechanics.MATERIALS` (``"steel"``,
        ``"wood"``, ...), or anything with a material constant
        ``C = sqrt(2 σ_max / E)`` as attribute ``C`` (paper 1 §4, e.g.
        :class:`fabkit.strips.mechanics.Material`), or with ``max_strain`` / ``allowed_strain``.
    max_strain : float, optional
        Explicit allowed strain (dimensionless); wins over ``material``.

    Returns
    -------
    float or None
        None when neither is given.
    """
    if max_strain is not None:
        return check_positive(max_strain, "max_strain")
    if material is None:
        return None
    if isinstance(material, str):
        from fabkit.strips.mechanics import get_material
        material = get_material(material)
    for name in ("max_strain", "allowed_strain"):
        v = getattr(material, name, None)
        if v is not None and not callable(v):
            return check_positive(v, f"material.{name}")
    c = getattr(material, "C", None)
    if c is None:
        raise InvalidInput(f"material must have a material constant C = sqrt(2 sigma_max / E) "
                           f"or max_strain, got {material!r}; pass max_strain=... instead")
    c = check_positive(c, "material.C")
    return 0.5 * c * c


# --------------------------------------------------------------------------- exact development

def develop_triangle_chain(p0: NDArray[np.float64], p1: NDArray[np.float64],
                           p2: NDArray[np.float64], shared: NDArray[np.int64],
                           sign: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Lay a chain of triangles flat, each glued to the previous one along an edge.

    Parameters
    ----------
    p0, p1, p2 : (m, 3) float
        Corners of the m triangles (any dimension ≥ 2 works; only edge lengths
        are used). Each triangle is laid counter-clockwise ``p0 → p1 → p2``.
    shared : (m - 1, 2, 2) int
        ``shared[j] = [[a, b], [a', b']]``: corner ``a`` (0, 1 or 2) of triangle
        ``j`` is corner ``a'`` of triangle ``j + 1``, same for ``b``.
    sign : (m,) float, optional
        +1 to lay a triangle counter-clockwise, -1 clockwise (a triangle whose 3D
        orientation is opposite to the panel's, e.g. in a non-convex quad).
        Default all +1.

    Returns
    -------
    (m, 3, 2) float
        Flat corners of every triangle; triangle 0 has ``p0`` at the origin and
        ``p1`` on +x. Corners shared by consecutive triangles coincide to rounding.
    """
    a = np.linalg.norm(p1 - p0, axis=1)
    b = np.linalg.norm(p2 - p0, axis=1)
    c = np.linalg.norm(p2 - p1, axis=1)
    x = (a * a + b * b - c * c) / (2.0 * a)
    y = np.sqrt(np.maximum(b * b - x * x, 0.0))
    if sign is not None:
        y = y * np.where(sign < 0, -1.0, 1.0)
    loc = np.stack([np.zeros_like(a, dtype=complex), a.astype(complex), x + 1j * y], axis=1)
    m = len(a)
    if m == 1:
        return np.stack([loc.real, loc.imag], -1)
    j = np.arange(m - 1)
    pa, pb = loc[j, shared[:, 0, 0]], loc[j, shared[:, 0, 1]]
    qa, qb = loc[j + 1, shared[:, 1, 0]], loc[j + 1, shared[:, 1, 1]]
    rot = (pb - pa) / (qb - qa)
    rot /= np.abs(rot)
    shift = pa - rot * qa
    # T_{j+1} = T_j o R_j with R_j(z) = rot_j z + shift_j
    rot_acc = np.concatenate([[1.0 + 0j], np.cumprod(rot)])
    shift_acc = np.concatenate([[0j], np.cumsum(rot_acc[:-1] * shift)])
    flat = rot_acc[:, None] * loc + shift_acc[:, None]
    return np.stack([flat.real, flat.imag], -1)


def _develop_rails(left: NDArray[np.float64], right: NDArray[np.float64],
                   normals: NDArray[np.float64] | None = None
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact development of the triangle strip between two rails; (k, 2) each.

    With ``normals`` (k, 3) the flat strip is seen from the side they point to and
    triangles whose 3D orientation opposes them are laid mirrored (non-convex
    quads); without, it is seen from the side of ``(r_0 - l_0) × (r_1 - l_0)``.
    """
    k = len(left)
    # triangles A_i = (l_i, r_i, r_{i+1}), B_i = (l_i, r_{i+1}, l_{i+1}), chain A0 B0 A1 B1 ...
    p0 = np.repeat(left[:-1], 2, axis=0)
    p1 = np.empty((2 * (k - 1), 3))
    p1[0::2], p1[1::2] = right[:-1], right[1:]
    p2 = np.empty((2 * (k - 1), 3))
    p2[0::2], p2[1::2] = right[1:], left[1:]
    shared = np.empty((2 * k - 3, 2, 2), dtype=np.int64)
    shared[0::2] = [[0, 2], [0, 1]]   # A_i -> B_i share l_i, r_{i+1}
    shared[1::2] = [[2, 1], [0, 1]]   # B_i -> A_{i+1} share l_{i+1}, r_{i+1}
    sign = None
    if normals is not None:
        nref = np.repeat(normals[:-1] + normals[1:], 2, axis=0)
        sign = np.einsum("ij,ij->i", np.cross(p1 - p0, p2 - p0), nref)
    flat = develop_triangle_chain(p0, p1, p2, shared, sign)
    fl = np.concatenate([flat[0::2, 0], flat[-1:, 2]])
    fr = np.concatenate([flat[0:1, 1], flat[0::2, 2]])
    return fl, fr


# --------------------------------------------------------------------------- least distortion

def _grid_edges(k: int, n: int) -> NDArray[np.int64]:
    """Edges of a k × n grid (rulings, rows, both diagonals); vertex id = i * n + j."""
    idx = np.arange(k * n).reshape(k, n)
    e = [np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1),      # along rulings
         np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], 1),      # rows
         np.stack([idx[:-1, :-1].ravel(), idx[1:, 1:].ravel()], 1),   # diagonals
         np.stack([idx[:-1, 1:].ravel(), idx[1:, :-1].ravel()], 1)]
    return np.concatenate(e).astype(np.int64)


def _least_distortion(p3: NDArray[np.float64], seed: NDArray[np.float64],
                      edges: NDArray[np.int64], panel: str, max_nfev: int,
                      solver: str = "lm") -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Flat positions minimising the sum of squared relative edge-length errors.

    ``solver="lm"``: Levenberg–Marquardt on the sparse normal equations (the
    grid's JᵀJ is banded; one sparse LU per step; Marquardt's diagonal scaling
    also fixes the three rigid-motion directions). ``"scipy"``:
    :func:`scipy.optimize.least_squares` (trust region, LSMR) with the same sparse
    Jacobian — slower, kept as the reference.
    """
    from scipy.linalg import solveh_banded
    from scipy.sparse.linalg import splu

    i, j = edges[:, 0], edges[:, 1]
    bw = int(2 * np.max(np.abs(i - j)) + 1)      # half bandwidth of JᵀJ
    length = np.linalg.norm(p3[i] - p3[j], axis=1)
    nv, ne = len(p3), len(edges)
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    swap = i > j
    cols = np.stack([2 * lo, 2 * lo + 1, 2 * hi, 2 * hi + 1], 1).ravel()   # sorted per row
    indptr = np.arange(0, 4 * ne + 1, 4)

    def fun(x: NDArray[np.float64]) -> NDArray[np.float64]:
        q = x.reshape(nv, 2)
        return np.linalg.norm(q[i] - q[j], axis=1) / length - 1.0

    def jac(x: NDArray[np.float64]) -> sparse.csr_matrix:
        q = x.reshape(nv, 2)
        d = q[i] - q[j]
        dn = np.linalg.norm(d, axis=1)
        g = d / (np.maximum(dn, 1e-300) * length)[:, None]
        g[swap] *= -1.0                    # entries of the lower-numbered vertex first
        vals = np.concatenate([g, -g], 1).ravel()
        return sparse.csr_matrix((vals, cols, indptr), shape=(ne, 2 * nv))

    x = seed.ravel().copy()
    if solver == "scipy":
        res = least_squares(fun, x, jac=jac, method="trf", tr_solver="lsmr", x_scale="jac",
                            xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=max_nfev)
        x = res.x
    else:
        r = fun(x)
        cost = float(r @ r)
        mu = 1e-6
        for _ in range(max_nfev):
            J = jac(x)
            A = (J.T @ J).tocsc()
            g = J.T @ r
            d = A.diagonal()
            floor = 1e-12 * float(d.max())
            improved = False
            # JᵀJ is banded in the grid's natural numbering: Cholesky on the band
            band = np.zeros((bw + 1, 2 * nv))
            for k in range(bw + 1):
                band[bw - k, k:] = A.diagonal(k)
            while mu < 1e12:
                lm_band = band.copy()
                lm_band[bw] += mu * (d + floor)
                try:
                    dx = solveh_banded(lm_band, -g, check_finite=False)
                except np.linalg.LinAlgError:
                    M = A + sparse.diags(mu * (d + floor)).tocsc()
                    dx = splu(M, permc_spec="MMD_AT_PLUS_A").solve(-g)
                r_new = fun(x + dx)
                c_new = float(r_new @ r_new)
                if c_new < cost:
                    improved = True
                    break
                mu *= 8.0
            if not improved:
                break
            x += dx
            r, drop, cost = r_new, cost - c_new, c_new
            mu = max(mu / 8.0, 1e-12)
            if drop <= 1e-14 * max(cost, 1e-300) or \
                    float(np.abs(dx).max()) <= 1e-13 * float(np.abs(x).max()):
                break
    if not np.all(np.isfinite(x)):
        raise SolverError(f"least-distortion flattening of panel {panel} diverged; "
                          "check the strip for degenerate rulings", ids=[panel], kind="panels")
    q = x.reshape(nv, 2)
    return q, np.linalg.norm(q[i] - q[j], axis=1) / length - 1.0


# --------------------------------------------------------------------------- panel measures

def _frame_along(center: NDArray[np.float64]) -> NDArray[np.float64]:
    """(3, 3) rigid transform putting the centre line's best-fit line on +x from the origin."""
    mean = center.mean(0)
    _, _, vt = np.linalg.svd(center - mean, full_matrices=False)
    d = vt[0]
    if float((center[-1] - center[0]) @ d) < 0:
        d = -d
    rot = np.array([[d[0], d[1]], [-d[1], d[0]]])
    origin = mean + d * float((center[0] - mean) @ d)
    m = np.eye(3)
    m[:2, :2] = rot
    m[:2, 2] = -rot @ origin
    return m


# --------------------------------------------------------------------------- unfold

def _fold_lines(grid: NDArray[np.float64], normals: NDArray[np.float64], threshold: float
                ) -> tuple[list[int], list[int], NDArray[np.float64]]:
    """Rulings at which the panel kinks by more than ``threshold`` (mountain, valley).

    Seen from the side the strip normals point to, a kink whose next quad rises
    towards the viewer is a valley (FOLD: valley positive), else a mountain.
    """
    left, right = grid[:, 0], grid[:, -1]
    k = len(left)
    if k < 3:
        return [], [], np.zeros(0)
    # quad normals (diagonal cross product) and centroids
    n = np.cross(right[1:] - left[:-1], left[1:] - right[:-1])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    n *= np.where(np.einsum("ij,ij->i", n, normals[:-1] + normals[1:]) < 0, -1.0, 1.0)[:, None]
    cen = 0.25 * (left[1:] + left[:-1] + right[1:] + right[:-1])
    ang = np.arccos(np.clip(np.einsum("ij,ij->i", n[:-1], n[1:]), -1.0, 1.0))
    side = np.einsum("ij,ij->i", cen[1:] - 0.5 * (left[1:-1] + right[1:-1]), n[:-1])
    idx = np.nonzero(ang > threshold)[0]
    mountain = [int(i) + 1 for i in idx if side[i] < 0]
    valley = [int(i) + 1 for i in idx if side[i] >= 0]
    return mountain, valley, ang


def _check_strip(strip: Strip) -> None:
    if not isinstance(strip, Strip):
        raise InvalidInput(f"unfold expects a fabkit.strips.strip.Strip, "
                           f"got {type(strip).__name__}")
    if len(strip) < 2:
        raise InvalidInput(f"strip {strip.id} must have at least 2 rulings, got {len(strip)}",
                           ids=[strip.id], kind="panels")
    for name in ("left", "right", "center"):
        check_finite(getattr(strip, name), f"strip {strip.id} {name}")
    scale = max(float(np.ptp(strip.grid_vertices, axis=0).max()), 1e-300)
    w = strip.widths
    rail = np.minimum(np.linalg.norm(np.diff(strip.left, axis=0), axis=1),
                      np.linalg.norm(np.diff(strip.right, axis=0), axis=1))
    bad = np.nonzero(w <= 1e-12 * scale)[0]
    if bad.size:
        raise GeometryError(f"strip {strip.id}: rulings {bad[:10].tolist()} have zero length; "
                            "remove them or widen the strip", ids=[strip.id], kind="panels")
    bad = np.nonzero(rail <= 1e-12 * scale)[0]
    if bad.size:
        raise GeometryError(f"strip {strip.id}: rulings {bad[:10].tolist()} and the next coincide "
                            "at a rail; resample the guiding curve", ids=[strip.id], kind="panels")


def unfold(strip: Strip, *, method: str = "auto", material: Any = None,
           max_strain: float | None = None, check: bool = True, n_across: int = 5,
           developable_tol: float = 1e-7, ruling_step: int | None = 1,
           fold_threshold: float = np.radians(3.0), label: str | None = None,
           label_height: float = 10.0, units: str | None = None,
           max_nfev: int = 50, solver: str = "lm") -> FlatPanel:
    """Develop a strip into a flat panel.

    Parameters
    ----------
    strip : Strip
        k ≥ 2 rulings.
    method : {"auto", "exact", "least-squares"}
        ``"exact"``: sequential development of the triangle strip (every
        triangle-strip edge kept; the strain reported is that of the second quad
        diagonals). ``"least-squares"``: least-distortion flattening of an
        ``n_across``-point grid per ruling. ``"auto"``: exact when every quad is
        planar to ``developable_tol`` (strain of its second diagonal), else
        least squares; where the least-squares outline would cross itself and the exact
        one does not, exact (``meta["fallback"]`` says so).
    material : object, optional
        Material with constant ``C``; allowed strain ``C² / 2``.
    max_strain : float, optional
        Allowed strain, instead of ``material``.
    check : bool
        Raise :class:`NotAdmissible` when the strain exceeds the allowed one.
    n_across : int
        Grid points per ruling for least squares (≥ 2).
    developable_tol : float
        Strain under which a strip counts as exactly developable.
    ruling_step : int or None
        Mark every ``ruling_step``-th ruling in ``lines['RULING']`` (None: none).
    fold_threshold : float
        Kink angle (radians) between consecutive quads above which the ruling
        is a fold line, marked ``SCORE_MOUNTAIN`` / ``SCORE_VALLEY``.
    label : str, optional
        Label text (default: the strip id, 6/9 rule applied).
    label_height : float
        Largest label height (model units).
    units : str, optional
        Units of the strip (default: its surface's, else ``"mm"``).
    max_nfev : int
        Iteration limit of the least-squares solver.
    solver : {"lm", "scipy"}
        Least squares by Levenberg–Marquardt on the banded normal equations
        (default, ~10× faster) or by :func:`scipy.optimize.least_squares`.

    Returns
    -------
    FlatPanel
        ``outline`` (2k, 2) or (2k, 2) for the grid, ``center`` (k, 2),
        ``max_strain``; ``meta`` holds ``method``, ``edge_strain`` (per edge),
        ``row_strain`` and ``row_params`` (mean strain along each grid row),
        ``center_deviation`` (and ``_rel`` to the mean width), ``rails``,
        ``allowed_strain``, ``admissible``, ``kink_angles`` (per inner ruling),
        ``fold_angles`` (``{kind: [signed radians per scored line]}``), the rectangle
        measures of :func:`rectangle_measures` and ``label_fits``.

    Raises
    ------
    InvalidInput
        Bad parameters.
    GeometryError
        Degenerate rulings.
    NotAdmissible
        ``check`` and the strain exceeds the allowed strain.

    Examples
    --------
    >>> import numpy as np
    >>> from fabkit.strips.strip import Strip
    >>> t = np.linspace(0, 1, 11)
    >>> c = np.stack([np.cos(t), np.sin(t), 0.5 * t], 1) * 100
    >>> up = np.array([0.0, 0.0, 10.0])
    >>> s = Strip(c, c - up, c + up, c * [1, 1, 0] / 100, id="H1")
    >>> p = unfold(s)
    >>> p.meta["method"], bool(p.meta["center_deviation"] < 1e-9)
    ('exact', True)
    """
    strip, _ = merge_close_rulings(strip)
    _check_strip(strip)
    n_across = _check_unfold_args(method, solver, n_across, ruling_step)
    limit = allowed_strain(material, max_strain)
    if units is None:
        units = getattr(strip.surface, "units", None) or "mm"
    dev = _develop(strip, method, n_across, developable_tol, max_nfev, solver)
    flat = _place_flat(strip, dev["grid2"], dev["s_param"])
    if method == "auto" and dev["used"] == "least-squares" and \
            not Polygon(flat["outline"]).is_valid:
        # the least-distortion grid can fold its thin quads over (rulings a fraction of a
        # millimetre apart on a rough mesh) where the exact development of the triangle
        # strip, which keeps every triangle's orientation, gives a simple outline
        ex = _develop(strip, "exact", n_across, developable_tol, max_nfev, solver)
        fx = _place_flat(strip, ex["grid2"], ex["s_param"])
        if Polygon(fx["outline"]).is_valid:
            dev, flat = {**ex, "fallback": "exact: the least-squares outline crossed itself"}, fx
    lines, mountain, valley, fold_ang = _mark_lines(dev["grid3"], flat["grid2"],
                                                    strip.normals, ruling_step,
                                                    fold_threshold)
    return _finish_panel(strip, dev, flat, lines, mountain, valley, fold_ang, limit=limit,
                         check=check, label=label, label_height=label_height, units=units)


def _check_unfold_args(method: str, solver: str, n_across: Any, ruling_step: Any) -> int:
    """Validate :func:`unfold`'s options; return ``n_across`` as an int."""
    if method not in ("auto", "exact", "least-squares"):
        raise InvalidInput(f"method must be 'auto', 'exact' or 'least-squares', got {method!r}")
    if solver not in ("lm", "scipy"):
        raise InvalidInput(f"solver must be 'lm' or 'scipy', got {solver!r}")
    if int(n_across) != n_across or n_across < 2:
        raise InvalidInput(f"n_across must be an integer >= 2, got {n_across!r}")
    if ruling_step is not None and (int(ruling_step) != ruling_step or ruling_step < 1):
        raise InvalidInput(f"ruling_step must be a positive integer or None, got {ruling_step!r}")
    return int(n_across)


def _develop(strip: Strip, method: str, n_across: int, developable_tol: float,
             max_nfev: int, solver: str) -> dict[str, Any]:
    """Phase 1 of :func:`unfold`: the flat grid (exact development or least squares).

    Returns ``grid3`` (k, n, 3), ``grid2`` (k, n, 2) in the development's own frame,
    ``s_param`` (n,), ``edge_strain``, ``diag_strain``, ``row_strain`` and ``used``.
    """
    pid = strip.id
    left, right = strip.left, strip.right
    k = len(left)
    # exact development, seen from the side the strip normals point to
    fl, fr = _develop_rails(left, right, strip.normals)
    diag3 = np.linalg.norm(right[:-1] - left[1:], axis=1)
    diag2 = np.linalg.norm(fr[:-1] - fl[1:], axis=1)
    diag_strain = diag2 / diag3 - 1.0
    exact = method == "exact" or (method == "auto"
                                  and float(np.max(np.abs(diag_strain))) <= developable_tol)

    s_param = np.linspace(0.0, 1.0, 2 if exact else n_across)
    grid3 = left[:, None, :] + s_param[None, :, None] * (right - left)[:, None, :]
    if exact:
        grid2 = np.stack([fl, fr], 1)
        edges = np.concatenate([np.stack([2 * np.arange(k), 2 * np.arange(k) + 1], 1),
                                np.stack([2 * np.arange(k - 1), 2 * np.arange(1, k)], 1),
                                np.stack([2 * np.arange(k - 1) + 1, 2 * np.arange(1, k) + 1], 1),
                                np.stack([2 * np.arange(k - 1), 2 * np.arange(1, k) + 1], 1),
                                np.stack([2 * np.arange(k - 1) + 1, 2 * np.arange(1, k)], 1)])
        g3, g2 = grid3.reshape(-1, 3), grid2.reshape(-1, 2)
        edge_strain = (np.linalg.norm(g2[edges[:, 0]] - g2[edges[:, 1]], axis=1)
                       / np.linalg.norm(g3[edges[:, 0]] - g3[edges[:, 1]], axis=1) - 1.0)
        used = "exact"
    else:
        seed = (fl[:, None, :] + s_param[None, :, None] * (fr - fl)[:, None, :]).reshape(-1, 2)
        edges = _grid_edges(k, n_across)
        q, edge_strain = _least_distortion(grid3.reshape(-1, 3), seed, edges, pid, max_nfev,
                                           solver)
        grid2 = q.reshape(k, n_across, 2)
        used = "least-squares"
    rows3 = np.linalg.norm(np.diff(grid3, axis=0), axis=2).sum(0)
    rows2 = np.linalg.norm(np.diff(grid2, axis=0), axis=2).sum(0)
    return {"grid3": grid3, "grid2": grid2, "s_param": s_param, "edge_strain": edge_strain,
            "diag_strain": diag_strain, "row_strain": rows2 / rows3 - 1.0, "used": used}


def _place_flat(strip: Strip, grid2: NDArray[np.float64], s_param: NDArray[np.float64]
                ) -> dict[str, Any]:
    """Phase 2 of :func:`unfold`: the centre line on the flat grid, and the grid moved
    so that the centre line runs along +x (``grid2``, ``center2``, ``outline``
    counter-clockwise, ``rails``, ``dev`` its largest |y|)."""
    left, right = strip.left, strip.right
    k, n = len(left), len(s_param)
    # centre line: each centre point at its parameter on the ruling
    w3 = strip.widths
    sc = np.einsum("ij,ij->i", strip.center - left, right - left) / (w3 * w3)
    jj = np.clip(np.searchsorted(s_param, sc, side="right") - 1, 0, n - 2)
    frac = ((sc - s_param[jj]) / (s_param[jj + 1] - s_param[jj]))[:, None]
    ii = np.arange(k)
    center2 = grid2[ii, jj] * (1 - frac) + grid2[ii, jj + 1] * frac

    m = _frame_along(center2)
    grid2 = grid2 @ m[:2, :2].T + m[:2, 2]
    center2 = center2 @ m[:2, :2].T + m[:2, 2]
    rail_l, rail_r = grid2[:, 0], grid2[:, -1]
    outline = np.concatenate([rail_l, rail_r[::-1]])
    x, y = outline[:, 0], outline[:, 1]
    if float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) < 0:
        outline = outline[::-1]
    return {"grid2": grid2, "center2": center2, "outline": outline, "rails": (rail_l, rail_r),
            "dev": float(np.max(np.abs(center2[:, 1])))}


def _mark_lines(grid3: NDArray[np.float64], grid2: NDArray[np.float64],
                normals: NDArray[np.float64], ruling_step: int | None, fold_threshold: float
                ) -> tuple[dict[str, list[NDArray[np.float64]]], list[int], list[int],
                           NDArray[np.float64]]:
    """Phase 3 of :func:`unfold`: rulings to mark and fold lines to score."""
    k = len(grid2)
    lines: dict[str, list[NDArray[np.float64]]] = {}
    sel: list[int] = []
    if ruling_step is not None:
        sel = sorted(set(range(0, k, int(ruling_step))) | {k - 1})
        lines["RULING"] = [grid2[i] for i in sel[1:-1]] if k > 2 else []
    mountain, valley, fold_ang = _fold_lines(grid3, normals, fold_threshold)
    if mountain:
        lines["SCORE_MOUNTAIN"] = [grid2[i] for i in mountain]
    if valley:
        lines["SCORE_VALLEY"] = [grid2[i] for i in valley]
    if "RULING" in lines and (mountain or valley):
        folds = set(mountain) | set(valley)
        lines["RULING"] = [grid2[i] for i in sel[1:-1] if i not in folds]
    return lines, mountain, valley, fold_ang


def _finish_panel(strip: Strip, dev: dict[str, Any], flat: dict[str, Any],
                  lines: dict[str, list[NDArray[np.float64]]], mountain: list[int],
                  valley: list[int], fold_ang: NDArray[np.float64], *, limit: float | None,
                  check: bool, label: str | None, label_height: float, units: str
                  ) -> FlatPanel:
    """Phase 4 of :func:`unfold`: label, measures, meta, the panel, and its checks."""
    pid = strip.id
    edge_strain = dev["edge_strain"]
    outline, center2 = flat["outline"], flat["center2"]
    rail_l, rail_r = flat["rails"]
    w3 = strip.widths
    mean_w = float(np.mean(w3))
    max_s = float(np.max(np.abs(edge_strain)))
    admissible = None if limit is None else bool(max_s <= limit)
    text = flat_label(label if label is not None else pid)
    measures = rectangle_measures(outline, (rail_l, rail_r))
    pos, height, fits = place_label(outline, text, max_height=check_positive(
        label_height, "label_height"), precision=0.05 * measures["min_rect_size"][1])
    meta: dict[str, Any] = {
        "method": dev["used"], "strip_method": strip.method, "edge_strain": edge_strain,
        "diagonal_strain": dev["diag_strain"], "row_strain": dev["row_strain"],
        "row_params": dev["s_param"],
        "center_deviation": flat["dev"],
        "center_deviation_rel": flat["dev"] / mean_w if mean_w else 0.0,
        "rails": (rail_l, rail_r), "allowed_strain": limit, "admissible": admissible,
        "kink_angles": fold_ang,
        "fold_angles": {"SCORE_MOUNTAIN": [-float(fold_ang[i - 1]) for i in mountain],
                        "SCORE_VALLEY": [float(fold_ang[i - 1]) for i in valley]},
        "width_min": float(w3.min()), "width_max": float(w3.max()),
        "length": float(np.sum(np.linalg.norm(np.diff(center2, axis=0), axis=1))),
        "label_fits": fits, "n_rulings": len(strip),
        "self_overlap": not Polygon(outline).is_valid,
    }
    meta.update(measures)
    if "fallback" in dev:
        meta["fallback"] = dev["fallback"]
    panel = FlatPanel(outline=outline, id=pid, center=center2, lines=lines, label=text,
                      label_pos=pos, label_height=height, max_strain=max_s, units=units,
                      meta=meta)
    if check and meta["self_overlap"]:
        raise NotAdmissible(
            f"panel {pid}: the development overlaps itself (a strip curving by more than "
            "it can in the plane) and cannot be cut in one piece; cut it with "
            "fabkit.fabrication.unfolding.split_strip or pass check=False",
            ids=[pid], kind="panels")
    if check and admissible is False:
        worst = int(np.argmax(np.abs(edge_strain)))
        raise NotAdmissible(
            f"panel {pid}: development strain {max_s:.3g} exceeds the allowed strain "
            f"{limit:.3g} (edge {worst}); use a narrower panel, a more flexible material, "
            "or the tangent-developable method", ids=[pid], kind="panels")
    return panel


def unfold_many(strips: list[Strip], **kw: Any) -> list[FlatPanel]:
    """:func:`unfold` for each strip (same keyword arguments), checked as a batch.

    With ``check`` (default) every strip is developed first and one
    :class:`NotAdmissible` names *all* panels that exceed the allowed strain or
    overlap themselves (``ids``), instead of stopping at the first.
    """
    check = kw.pop("check", True)
    panels = [unfold(s, check=False, **kw) for s in strips]
    if check:
        strain = [p.id for p in panels if p.meta["admissible"] is False]
        overlap = [p.id for p in panels if p.meta["self_overlap"]]
        if strain or overlap:
            from fabkit.errors import format_ids
            parts = []
            if strain:
                parts.append(f"panels {format_ids(strain)} exceed the allowed strain "
                             f"{panels[0].meta['allowed_strain']:.3g}")
            if overlap:
                parts.append(f"panels {format_ids(overlap)} overlap themselves when developed")
            raise NotAdmissible("; ".join(parts) + "; narrow them, choose a more flexible "
                                "material or split them (split_strip)",
                                ids=sorted(set(strain) | set(overlap)), kind="panels")
    return panels


# --------------------------------------------------------------------------- long strips

def split_strip(strip: Strip, max_length: float, *, joint: float = 30.0,
                **kw: Any) -> list[FlatPanel]:
    """Unfold a strip too long for the sheet as several pieces joined at rulings.

    The strip is cut at the rulings nearest to equal arc lengths of its centre
    line, into as few pieces as keep every piece's flat minimum rectangle, with
    its joint tab, within ``max_length``. Every piece but the last carries a
    glue/splice tab of depth ``joint`` beyond its end ruling (its base is scored
    as ``HINGE``); both sides of each joint get the same edge label.

    Parameters
    ----------
    strip : Strip
    max_length : float
        Longest piece allowed (e.g. the usable sheet length), model units.
    joint : float
        Tab depth beyond the cut ruling (0: butt joint, labels only).
    **kw
        Passed to :func:`unfold` for each piece (``label`` is ignored).

    Returns
    -------
    list of FlatPanel
        Pieces with ids ``"<id>-1"``, ``"<id>-2"``, ...; ``meta['joints']`` lists
        ``{"label", "end": "start"|"end", "ruling"}``, ``meta['edge_labels']``
        the label texts and their positions (piece frame).

    Raises
    ------
    NotAdmissible
        If even pieces of one quad are longer than ``max_length``, or (``check``)
        a piece exceeds the allowed strain. A development that overlaps itself
        is split until every piece is a simple outline.
    """
    _check_strip(strip)
    lim = check_positive(max_length, "max_length", "")
    depth = check_positive(joint, "joint", "", allow_zero=True)
    kw.pop("label", None)
    kw_nocheck = {**kw, "check": False}
    whole = unfold(strip, **kw_nocheck)
    if whole.meta["min_rect_size"][0] <= lim and not whole.meta["self_overlap"]:
        return [unfold(strip, **kw)]
    k = len(strip)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(strip.center, axis=0), axis=1))])
    n = max(2, math.ceil(s[-1] / max(lim - depth, 1e-300)))
    while n < k:
        cuts = np.unique(np.clip(np.searchsorted(s, s[-1] * np.arange(1, n) / n), 1, k - 2))
        bounds = [0, *cuts.tolist(), k - 1]
        pieces = []
        ok = True
        for j in range(len(bounds) - 1):
            a, b = bounds[j], bounds[j + 1]
            sub = Strip(strip.center[a:b + 1], strip.left[a:b + 1], strip.right[a:b + 1],
                        strip.normals[a:b + 1], id=f"{strip.id}-{j + 1}", method=strip.method,
                        surface=strip.surface, meta={**strip.meta, "parent": strip.id,
                                                     "rulings": (a, b)})
            p = _with_joints(unfold(sub, **kw_nocheck), depth, first=j == 0,
                             last=j == len(bounds) - 2, names=(j, j + 1), parent=strip.id)
            if p.meta["min_rect_size"][0] > lim or not Polygon(p.outline).is_valid:
                ok = False
                break
            pieces.append(p)
        if ok:
            bad = [q for q in pieces if q.meta["admissible"] is False]
            if kw.get("check", True) and bad:      # the caller's strain check, per piece
                q = bad[0]
                raise NotAdmissible(
                    f"panel {q.id}: development strain {q.max_strain:.3g} exceeds the allowed "
                    f"strain {q.meta['allowed_strain']:.3g}; use a narrower panel or a more "
                    "flexible material", ids=[q.id for q in bad], kind="panels")
            return pieces
        n += 1
    raise NotAdmissible(f"strip {strip.id}: no split into pieces of at most {lim:g} fits; "
                        "use a longer sheet or a smaller joint", ids=[strip.id], kind="panels")


def _with_joints(p: FlatPanel, depth: float, first: bool, last: bool, names: tuple[int, int],
                 parent: str) -> FlatPanel:
    """Add the splice tab at the end ruling and joint labels at both cut rulings."""
    from dataclasses import replace

    rail_l, rail_r = p.meta["rails"]
    outline = np.concatenate([rail_l, rail_r[::-1]])
    lines = {k: list(v) for k, v in p.lines.items()}
    labels = []
    joints = []
    for end, idx, name in (("start", 0, names[0]), ("end", -1, names[1])):
        if (end == "start" and first) or (end == "end" and last):
            continue
        a, b = rail_l[idx], rail_r[idx]
        text = flat_label(f"{parent}/{name}")
        t = (b - a) / max(float(np.hypot(*(b - a))), 1e-300)
        inward = np.array([t[1], -t[0]])
        mid = 0.5 * (a + b)
        # inward points into the piece: towards its other end
        if float((p.center[-1 if end == "start" else 0] - mid) @ inward) < 0:
            inward = -inward
        h = min(p.label_height, 0.25 * float(np.hypot(*(b - a))))
        labels.append({"text": text, "pos": mid + inward * 0.8 * h,
                       "angle": float(np.arctan2(t[1], t[0])), "height": h})
        joints.append({"label": text, "end": end, "ruling": idx})
        if end == "end" and depth > 0:
            c = min(depth, 0.4 * float(np.hypot(*(b - a))))   # 45° sides while they fit
            tab = [b - inward * depth - t * c, a - inward * depth + t * c]
            lines.setdefault("HINGE", []).append(np.stack([a, b]))
            # insert the tab between the end of the left rail and the end of the right rail
            k = len(rail_l)
            outline = np.concatenate([rail_l, tab[::-1], rail_r[::-1]]) if k else outline
    x, y = outline[:, 0], outline[:, 1]
    if float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) < 0:
        outline = outline[::-1]
    meta = {**p.meta, "joints": joints, "edge_labels": labels, "parent": parent}
    meta.update(rectangle_measures(outline))
    return replace(p, outline=outline, lines=lines, meta=meta)


# crease-mesh developments live in fabkit.fabrication.islands; kept importable from here
from fabkit.fabrication.islands import develop_crease_mesh, develop_crease_pattern  # noqa: E402
