"""Principal curvatures, directions and the shape operator of a triangle mesh.

Two estimators. The default is **jet fitting** (F. Cazals, M. Pouget, "Estimating
differential quantities using polynomial fitting of osculating jets", SGP 2003):
a degree-2 height function fitted by least squares to each vertex's 2-ring in the
frame of its normal, iterated once with the fitted normal. It converges on
irregular meshes — Delaunay triangulations of random points on a sphere, a
cylinder, a paraboloid, a saddle (``tests/test_trust.py``) — where the other
estimator stalls at an O(1) error (|K|max 1.2–1.9× too large, not improving under
refinement), so it is what admissibility (paper 1, §4) rests on.

The other is Rusinkiewicz's (S. Rusinkiewicz, "Estimating curvatures and
their derivatives on triangle meshes", 3DPVT 2004), ``estimator="rusinkiewicz"``;
exact on spheres, first order only on irregular meshes:

1. vertex normals with Max's weights (N. Max, "Weights for computing vertex
   normals from facet normals", JGT 1999), exact for vertices on a sphere;
2. per face, the second fundamental form ``II`` (a symmetric 2×2 tensor in a
   frame of the face) fitted by least squares to the normal differences along
   its three edges, ``II · (e·t, e·b) = (Δn·t, Δn·b)``;
3. every face tensor rotated into the tangent plane of each of its corners
   (the rotation taking the face normal to the vertex normal) and averaged
   with Voronoi corner weights (Meyer, Desbrun, Schröder, Barr 2003; in obtuse
   triangles clipped by the perpendicular bisectors, as in Rusinkiewicz's code);
4. the eigen-decomposition of the averaged tensor.

Sign convention: curvature is positive where the surface bends *away* from its
normal — a sphere with outward normals has κ1 = κ2 = 1/R, H = 1/R (the
convention of Rusinkiewicz and of trimesh). K does not depend on it.

Every tensor is also kept in the ambient (world) frame as a 3×3 matrix
``S = Σ κ_i d_i d_iᵀ`` that annihilates the normal. Values at an arbitrary
surface point are interpolated from these tensors after rotating each corner's
tensor into the tangent plane at the point — the tensor is interpolated, not the
eigenvectors (which flip sign and swap at umbilics).

Examples
--------
>>> from fabkit.geometry.builtin import sphere_cap
>>> c = sphere_cap(radius=2.0, angle=0.8, resolution=21).curvature()
>>> bool(abs(np.median(c.gaussian) - 0.25) < 0.01)  # jet, 21 × 21 grid: 1.1 % off
True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import as_float_array, check_indices
from fabkit._util.arrays import dot as _dot
from fabkit._util.arrays import readonly as _ro
from fabkit._util.arrays import unit as _unit
from fabkit.errors import InvalidInput, format_ids

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.surface import Surface

__all__ = [
    "ESTIMATORS",
    "NORMALS",
    "Asymptotic",
    "Conjugate",
    "Curvature",
    "CurvatureAt",
    "CurvatureSummary",
    "DirectionStatus",
    "adopt_jet_normals",
    "asymptotic_directions",
    "conjugate_direction",
    "corner_areas",
    "curvature",
    "jet_normal_spacing",
    "jet_normals",
    "max_vertex_normals",
    "normal_curvature",
]

ESTIMATORS = ("rusinkiewicz", "jet")
NORMALS = ("max", "jet")

#: Curvature below ``FLAT_REL / diagonal`` (radius > 10⁶ × the model size) counts as zero.
FLAT_REL = 1e-6


class DirectionStatus:
    """Status codes of :func:`conjugate_direction` and :func:`asymptotic_directions`.

    Attributes
    ----------
    OK : int
        Conjugate: a unique direction ``w ≠ ±v``. Asymptotic: two distinct directions
        (hyperbolic point, K < 0).
    ASYMPTOTIC : int
        Conjugate: ``v`` is itself asymptotic (normal curvature 0), so ``w = v``.
    PARABOLIC : int
        Asymptotic: one principal curvature is zero (K = 0, not flat); both returned
        directions are that principal direction.
    NONE : int
        Asymptotic: elliptic point (K > 0); no real asymptotic direction, NaN returned.
    FLAT : int
        Both principal curvatures are zero (planar point): every direction is
        asymptotic and conjugate to every other one; NaN returned.
    """

    OK = 0
    ASYMPTOTIC = 1
    PARABOLIC = 2
    NONE = 3
    FLAT = 4


class Conjugate(NamedTuple):
    """Result of :func:`conjugate_direction`.

    Attributes
    ----------
    directions : (k, 3) float64
        Unit tangents ``w`` with ``vᵀ II w = 0``; NaN where ``status == FLAT``.
    status : (k,) int8
        :class:`DirectionStatus` code per point.
    """

    directions: NDArray[np.float64]
    status: NDArray[np.int8]


class Asymptotic(NamedTuple):
    """Result of :func:`asymptotic_directions`.

    Attributes
    ----------
    first, second : (k, 3) float64
        Unit asymptotic tangents ``cos φ·d1 ± sin φ·d2`` with ``tan²φ = −κ1/κ2``;
        NaN where there are none (K > 0) or every direction is one (flat).
    status : (k,) int8
        :class:`DirectionStatus` code per point (OK, PARABOLIC, NONE or FLAT).
    """

    first: NDArray[np.float64]
    second: NDArray[np.float64]
    status: NDArray[np.int8]


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise cross product of (k, 3) arrays (faster than ``np.cross`` for this shape)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


# ---------------------------------------------------------------------- mesh weights
def max_vertex_normals(vertices: NDArray[np.float64],
                       faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """(n, 3) unit vertex normals with Max's weights ``(e1 × e2) / (|e1|²·|e2|²)``.

    Exact for a vertex whose one-ring lies on a sphere (Max 1999).
    """
    v = vertices
    n = np.zeros_like(v)
    for k in range(3):
        a = v[faces[:, (k + 1) % 3]] - v[faces[:, k]]
        b = v[faces[:, (k + 2) % 3]] - v[faces[:, k]]
        w = _cross(a, b) / (_dot(a, a) * _dot(b, b))[:, None]
        for j in range(3):
            n[:, j] += np.bincount(faces[:, k], weights=w[:, j], minlength=len(v))
    return _unit(n)


def corner_areas(vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """(m, 3) Voronoi area of each face corner (Meyer et al. 2003).

    In a non-obtuse triangle each corner gets the part of the face closer to it
    than to the other corners. In an obtuse one (where the circumcentre lies
    outside) each acute corner gets the right triangle cut off by the
    perpendicular bisector of its edge to the obtuse corner, and the obtuse
    corner the rest — the weights of Rusinkiewicz's implementation. They sum to
    the face area and are positive.
    """
    p = vertices[faces]
    e = np.stack([p[:, 2] - p[:, 1], p[:, 0] - p[:, 2], p[:, 1] - p[:, 0]], axis=1)
    area = 0.5 * np.linalg.norm(np.cross(e[:, 0], e[:, 1]), axis=1)
    l2 = _dot(e, e)
    ew = np.stack([l2[:, 0] * (l2[:, 1] + l2[:, 2] - l2[:, 0]),
                   l2[:, 1] * (l2[:, 2] + l2[:, 0] - l2[:, 1]),
                   l2[:, 2] * (l2[:, 0] + l2[:, 1] - l2[:, 2])], axis=1)
    # acute case: corner j gets the parts next to its two edges
    scale = 0.5 * area / ew.sum(axis=1)
    out = scale[:, None] * np.stack([ew[:, 1] + ew[:, 2], ew[:, 2] + ew[:, 0],
                                     ew[:, 0] + ew[:, 1]], axis=1)
    # obtuse at corner j (ew_j <= 0): the two other corners get the triangles cut by the
    # perpendicular bisectors of their edges, the obtuse corner the rest.
    for j in range(3):
        jp, jm = (j + 1) % 3, (j + 2) % 3
        obt = ew[:, j] <= 0
        if not obt.any():
            continue
        ar, ej, ejp, ejm = area[obt], e[obt, j], e[obt, jp], e[obt, jm]
        cp = -0.25 * l2[obt, jm] * ar / _dot(ej, ejm)
        cm = -0.25 * l2[obt, jp] * ar / _dot(ej, ejp)
        out[obt, jp] = cp
        out[obt, jm] = cm
        out[obt, j] = ar - cp - cm
    return out


# ---------------------------------------------------------------------- rotations
def _rotate_vectors(x: NDArray[np.float64], a: NDArray[np.float64],
                    b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotate vectors ``x`` (k, 3) by the rotations taking unit ``a`` to unit ``b`` (k, 3).

    The rotation is about ``a × b`` (Rodrigues: ``R x = c x + v × x + v (v·x)/(1 + c)``
    with ``v = a × b``, ``c = a·b``). For opposite vectors (no unique rotation) the
    point reflection −I is used, which maps the tangent plane onto itself, as
    Rusinkiewicz's ``rotate_coord_sys`` does.
    """
    v = _cross(a, b)
    c = _dot(a, b)
    opposite = c <= -1 + 1e-12
    f = 1.0 / np.where(opposite, 1.0, 1.0 + c)
    out = c[:, None] * x + _cross(v, x) + v * (f * _dot(v, x))[:, None]
    out[opposite] = -x[opposite]
    return out


def _rotate_tensor(s: NDArray[np.float64], n_from: NDArray[np.float64],
                   n_to: NDArray[np.float64]) -> NDArray[np.float64]:
    """``R S Rᵀ`` for tensors ``s`` (k, 3, 3), R taking ``n_from`` to ``n_to``."""
    cols = [_rotate_vectors(s[:, :, j], n_from, n_to) for j in range(3)]   # R S
    rs = np.stack(cols, axis=2)
    rows = [_rotate_vectors(rs[:, i, :], n_from, n_to) for i in range(3)]  # (R S) Rᵀ
    return np.stack(rows, axis=1)


def _tangent_frame(n: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Orthonormal ``(u, v)`` with ``u × v = n`` for unit normals ``n`` (k, 3)."""
    axis = np.zeros_like(n)
    axis[np.arange(len(n)), np.argmin(np.abs(n), axis=1)] = 1.0
    u = _unit(_cross(n, axis))
    return u, _cross(n, u)


def _eig2(s: NDArray[np.float64], n: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """Principal values and unit directions of tangent tensors ``s`` (k, 3, 3)."""
    u, v = _tangent_frame(n)
    a = np.einsum("ki,kij,kj->k", u, s, u)
    b = np.einsum("ki,kij,kj->k", u, s, v)
    c = np.einsum("ki,kij,kj->k", v, s, v)
    m = 0.5 * (a + c)
    r = np.hypot(0.5 * (a - c), b)
    phi = 0.5 * np.arctan2(2 * b, a - c)
    d1 = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v
    d2 = _cross(n, d1)
    shape2 = np.stack([np.stack([a, b], -1), np.stack([b, c], -1)], -2)
    return m + r, m - r, d1, d2, u, v, shape2


# ---------------------------------------------------------------------- jet fitting
def _rings(surface: Surface, idx: NDArray[np.int64], rings: int) -> tuple[NDArray[np.int64],
                                                                            NDArray[np.bool_]]:
    """Padded ``rings``-ring neighbourhoods (b, w) of vertices ``idx`` and their mask."""
    import scipy.sparse as sp

    e = surface.edges_unique
    n = surface.n_vertices
    a = sp.coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
                      shape=(n, n)).tocsr()
    reach = sp.csr_matrix((np.ones(len(idx)), (np.arange(len(idx)), idx)), shape=(len(idx), n))
    step = a + sp.identity(n, format="csr")
    for _ in range(rings):
        reach = reach @ step
    reach = reach.tocsr()
    reach.sort_indices()
    counts = np.diff(reach.indptr)
    width = int(counts.max()) if len(counts) else 0
    rows = np.repeat(np.arange(len(idx)), counts)
    cols = np.arange(reach.nnz) - np.repeat(reach.indptr[:-1], counts)
    nb = np.zeros((len(idx), width), dtype=np.int64)
    mask = np.zeros((len(idx), width), dtype=bool)
    nb[rows, cols] = reach.indices
    mask[rows, cols] = True
    return nb, mask


def _jet(surface: Surface, idx: NDArray[np.int64], guess: NDArray[np.float64], rings: int = 2,
         iterations: int = 2, chunk: int = 20_000, degree: int = 2,
         poly: list[NDArray[np.float64]] | None = None,
         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Osculating jets of degree ``degree`` at vertices ``idx``, in chunks (bounded memory).

    ``poly``, when given (an empty list), receives the fitted height functions: the
    (b, 3, 3) frames ``(u, w, n)`` of the last fit and the (b, m) coefficients of
    ``_monomials(degree)`` in model units."""
    g = np.asarray(guess, dtype=np.float64)
    if len(g) == surface.n_vertices and len(idx) != surface.n_vertices:
        g = g[idx]
    if degree != 2:
        chunk = min(chunk, 5_000)          # (b, ~40, 15) design matrices
    parts = [_jet_block(surface, idx[i:i + chunk], g[i:i + chunk], rings, iterations, degree)
             for i in range(0, len(idx), chunk)]
    if poly is not None:
        poly.append(np.concatenate([p[2] for p in parts]))
        poly.append(np.concatenate([p[3] for p in parts]))
    if len(parts) == 1:
        return parts[0][0], parts[0][1]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def _monomials(degree: int) -> list[tuple[int, int]]:
    """Exponents ``(i, j)`` of ``x^i y^j`` up to ``degree``: 1, x, y, x², xy, y², …"""
    return [(i, d - i) for d in range(degree + 1) for i in range(d, -1, -1)]


#: Least neighbours of a degree-4 jet (15 coefficients). The 3-ring of an interior
#: vertex holds ~37, of a boundary vertex ~20; corners take more rings until they have
#: this many. Not more: on coarse meshes of curved surfaces (edge/R = 0.2) a wider
#: neighbourhood costs more in the terms above degree 4 than it gains in conditioning
#: (boundary normals of jittered cylinders and spheres, n = 9-13: worst 0.2-0.8° with
#: 20, 0.6-3.8° with 28 or 36).
JET4_MIN_POINTS = 20

#: Turn of the normal across one edge at a vertex (mean incident edge length × its
#: largest |κ| of the degree-2 jet, radians) above which the vertex's degree-4 jet is
#: not used and its degree-2 normal stands in (:func:`jet_normals`): its 3-ring then
#: spans more than ~1 rad of the surface and the quartic fit swings. Binormal panels
#: to the boundary of jittered cylinders (seeds 1, 5, as given and refined twice),
#: worst ruling off −τ_g², degree 4 / degree 2: 0.06-0.10 / 0.09-0.13 at 0.22 rad,
#: 0.18-0.27 / 0.12-0.21 at 0.27-0.28, 0.28-0.78 / 0.07-0.19 at 0.33, 0.9-18 /
#: 0.15-0.56 at 0.40-0.56 (the real halftunnel shell, 0.48 rad: rulings crossing in
#: the development); paraboloids up to 0.23 rad: 0.01-0.19 / 0.08-0.53.
JET4_MAX_TURN = 0.25


def _jet_block(surface: Surface, idx: NDArray[np.int64], guess: NDArray[np.float64],
               rings: int, iterations: int, degree: int = 2,
               ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                          NDArray[np.float64]]:
    """Osculating jets (Cazals & Pouget, SGP 2003) at vertices ``idx``.

    Fits a height function ``z = Σ c_ij x^i y^j`` (``i + j ≤ degree``) by least squares
    to the ``rings``-ring of each vertex, in a frame whose z-axis is the current normal
    estimate (``guess`` first, then the fitted normal), and returns the fitted unit
    normals (b, 3) and ambient shape tensors (b, 3, 3) at the vertices, in this
    module's sign convention, and the last fit's frames (b, 3, 3) (rows u, w, n) and
    coefficients (b, m).

    ``degree=2`` (the curvature estimator): ``z = a x² + b xy + c y² + d x + e y + f``
    on the 2-ring. ``degree=4`` (the normals of strip frames, see
    :func:`jet_normals`): by Cazals & Pouget a jet of degree n has a normal error of
    order hⁿ; the degree-2 fit leaves the cubic terms of the height function
    (a surface whose curvature changes, a paraboloid away from its apex) and, at the
    boundary, where the neighbours lie on one side, the quartic ones in the normal:
    0.1-0.4° (median) on jittered paraboloids, hypars, and at the boundary of
    cylinders at edge/R = 0.1-0.2, against 0.001-0.05° for degree 4 (measured, seeds
    1, 5, 7, n = 9-13). Degree 4 takes ``rings`` (3) rings, more where fewer than
    :data:`JET4_MIN_POINTS` neighbours are in reach (boundary, corners).
    """
    v = surface.vertices
    if degree == 2:
        nb, mask = _rings(surface, idx, rings)
        few = mask.sum(1) < 6
        if few.any():
            nb, mask = _rings(surface, idx, rings + 1)
    else:
        nb, mask = _rings(surface, idx, rings)
        for extra in (1, 2):
            few = np.flatnonzero(mask.sum(1) < JET4_MIN_POINTS)
            if not few.size:
                break
            nb2, mask2 = _rings(surface, idx[few], rings + extra)
            width = max(nb.shape[1], nb2.shape[1])
            nb = np.pad(nb, ((0, 0), (0, width - nb.shape[1])))
            mask = np.pad(mask, ((0, 0), (0, width - mask.shape[1])))
            nb[few, :nb2.shape[1]] = nb2
            nb[few, nb2.shape[1]:] = 0
            mask[few, :mask2.shape[1]] = mask2
            mask[few, mask2.shape[1]:] = False
    mono = _monomials(degree)
    ix, iy = mono.index((1, 0)), mono.index((0, 1))
    ia, ib, ic = mono.index((2, 0)), mono.index((1, 1)), mono.index((0, 2))
    n = _unit(np.array(guess, dtype=np.float64))
    p0 = v[idx]
    q = v[nb] - p0[:, None, :]
    wts = mask.astype(np.float64)
    tens = np.zeros((len(idx), 3, 3))
    m = len(mono)
    frame = np.zeros((len(idx), 3, 3))
    coef: NDArray[np.float64] = np.zeros((len(idx), m))
    for _ in range(iterations):
        u, w = _tangent_frame(n)
        x, y, z = _dot(q, u[:, None]), _dot(q, w[:, None]), _dot(q, n[:, None])
        # scaled for conditioning: h = rms neighbour distance
        h = np.sqrt((wts * (x * x + y * y)).sum(1) / np.maximum(wts.sum(1), 1))
        h = np.where(h > 0, h, 1.0)
        if degree == 2:  # the arithmetic it always had, bit for bit (refinement lifts on it)
            a = np.stack([x * x, x * y, y * y, x, y, np.ones_like(x)], axis=-1) * wts[..., None]
            sc2 = np.stack([h * h, h * h, h * h, h, h, np.ones_like(h)], axis=1)
            a = a / sc2[:, None, :]
            ata = np.einsum("kni,knj->kij", a, a) + 1e-12 * np.eye(6)[None]
            atb = np.einsum("kni,kn->ki", a, z * wts)
            c2 = np.linalg.solve(ata, atb[..., None])[..., 0] / sc2
            coef = np.asarray(c2[:, [5, 3, 4, 0, 1, 2]], dtype=np.float64)  # 1 x y x² xy y²
        else:            # x^i y^j over h^(i+j); batched BLAS (6× einsum for (b, ~40, 15))
            xs, ys = x / h[:, None], y / h[:, None]
            xp, yp = [np.ones_like(xs)], [np.ones_like(ys)]
            for _ in range(degree):
                xp.append(xp[-1] * xs)
                yp.append(yp[-1] * ys)
            a = np.empty((*xs.shape, m))
            for col, (i, j) in enumerate(mono):
                np.multiply(xp[i], yp[j], out=a[..., col])
            a *= wts[..., None]
            at = np.swapaxes(a, 1, 2)
            ata = at @ a + 1e-12 * np.eye(m)[None]
            atb = at @ (z * wts)[..., None]
            sc = np.stack([h ** (i + j) for i, j in mono], axis=1)
            coef = np.asarray(np.linalg.solve(ata, atb)[..., 0] / sc, dtype=np.float64)
        frame = np.stack([u, w, n], axis=1)
        ca, cb, cc, cd, ce = coef[:, ia], coef[:, ib], coef[:, ic], coef[:, ix], coef[:, iy]
        big_w = np.sqrt(1 + cd * cd + ce * ce)
        tx = u + cd[:, None] * n
        ty = w + ce[:, None] * n
        n_new = _unit(-cd[:, None] * u - ce[:, None] * w + n)
        first = np.stack([np.stack([1 + cd * cd, cd * ce], -1),
                          np.stack([cd * ce, 1 + ce * ce], -1)], -2)
        second = np.stack([np.stack([2 * ca, cb], -1), np.stack([cb, 2 * cc], -1)], -2)
        second = second / big_w[:, None, None]
        fi = np.linalg.inv(first)
        t = np.stack([tx, ty], axis=2)                         # (b, 3, 2)
        # positive where the surface bends away from its normal: S = -T I⁻¹ II I⁻¹ Tᵀ
        tens = -t @ fi @ second @ fi @ np.swapaxes(t, 1, 2)
        n = n_new
    tens = 0.5 * (tens + np.swapaxes(tens, 1, 2))
    return n, tens, frame, coef


# ---------------------------------------------------------------------- estimator
def _rusinkiewicz(surface: Surface, normals: str = "max") -> tuple[NDArray[np.float64],
                                                                  NDArray[np.float64]]:
    """(n, 3, 3) ambient shape tensors and (n, 3) normals of all vertices (Rusinkiewicz)."""
    v, f = surface.vertices, surface.faces
    nv = max_vertex_normals(v, f)
    bnd = np.nonzero(surface.is_boundary_vertex)[0]
    if normals == "jet":
        nv = _jet(surface, np.arange(len(v)), nv)[0]
    elif bnd.size:
        # Max's normals lean inwards on a one-sided ring; a degree-2 jet fitted to the
        # 2-ring gives O(h²) normals there, which the per-face fits next to it need.
        nv[bnd] = _jet(surface, bnd, nv[bnd])[0]
    p, nrm = v[f], nv[f]
    # edge j is opposite corner j: e_j = p[j-1] - p[j+1], dn_j likewise
    e = np.stack([p[:, 2] - p[:, 1], p[:, 0] - p[:, 2], p[:, 1] - p[:, 0]], axis=1)
    dn = np.stack([nrm[:, 2] - nrm[:, 1], nrm[:, 0] - nrm[:, 2], nrm[:, 1] - nrm[:, 0]], axis=1)
    fn = _unit(_cross(e[:, 0], e[:, 1]))
    t = _unit(e[:, 0])
    b = _cross(fn, t)
    eu, ev = _dot(e, t[:, None]), _dot(e, b[:, None])        # (m, 3)
    du, dv = _dot(dn, t[:, None]), _dot(dn, b[:, None])
    # least squares for (ku, kuv, kv): [u v 0; 0 u v] x = [dn·t; dn·b] over three edges
    suu, suv, svv = (eu * eu).sum(1), (eu * ev).sum(1), (ev * ev).sum(1)
    w = np.zeros((len(f), 3, 3))
    w[:, 0, 0], w[:, 0, 1] = suu, suv
    w[:, 1, 0], w[:, 1, 1], w[:, 1, 2] = suv, suu + svv, suv
    w[:, 2, 1], w[:, 2, 2] = suv, svv
    rhs = np.stack([(du * eu).sum(1), (du * ev).sum(1) + (dv * eu).sum(1), (dv * ev).sum(1)], 1)
    ku, kuv, kv = np.linalg.solve(w, rhs[..., None])[..., 0].T
    # rotate each face frame into each corner's tangent plane (Rusinkiewicz's
    # proj_curv), rebuild the tensor there and take the Voronoi-weighted average
    ca = corner_areas(v, f).reshape(-1)
    corners = f.ravel()
    fn3, nc = np.repeat(fn, 3, axis=0), nv[corners]
    t3 = _rotate_vectors(np.repeat(t, 3, axis=0), fn3, nc)
    b3 = _cross(nc, t3)  # the rotation takes fn to nc and keeps b = fn × t
    ku3, kuv3, kv3 = (np.repeat(x, 3) * ca for x in (ku, kuv, kv))
    acc = np.zeros((len(v), 3, 3))
    for i in range(3):
        for j in range(i, 3):
            comp = (ku3 * t3[:, i] * t3[:, j] + kuv3 * (t3[:, i] * b3[:, j] + b3[:, i] * t3[:, j])
                    + kv3 * b3[:, i] * b3[:, j])
            acc[:, i, j] = acc[:, j, i] = np.bincount(corners, weights=comp, minlength=len(v))
    wsum = np.bincount(corners, weights=ca, minlength=len(v))
    return acc / np.where(wsum > 0, wsum, 1.0)[:, None, None], nv


# ---------------------------------------------------------------------- direction helpers
def normal_curvature(tensor: ArrayLike, tangents: ArrayLike) -> NDArray[np.float64]:
    """(k,) normal curvature ``vᵀ S v`` of unit tangents ``v`` (k, 3) for tensors (k, 3, 3)."""
    s = np.asarray(tensor, dtype=np.float64)
    t = _unit(np.asarray(tangents, dtype=np.float64))
    return np.einsum("ki,kij,kj->k", t, s, t)


def conjugate_direction(tensor: ArrayLike, normals: ArrayLike, tangents: ArrayLike,
                        flat_tol: float = 0.0, rtol: float = 1e-9) -> Conjugate:
    """Unit tangents ``w`` conjugate to ``v``: ``vᵀ II w = 0`` (paper 1, Fig. 8).

    In the principal frame this is ``vᵀ diag(κ1, κ2) w = 0``; ``w`` is the tangent
    perpendicular to ``S v``, i.e. ``w ∝ n × (S v)``, oriented so that
    ``(v × w)·n ≥ 0`` (turning from ``v`` to ``w`` counter-clockwise about ``n``).

    Parameters
    ----------
    tensor : (k, 3, 3) float
        Ambient shape tensors (1/length).
    normals : (k, 3) float
        Unit surface normals.
    tangents : (k, 3) float
        Directions ``v``; projected onto the tangent plane and normalised.
    flat_tol : float
        Curvature (1/length) at or below which a point counts as flat.
    rtol : float
        ``v`` counts as asymptotic when ``|vᵀ S v| ≤ rtol · max|κ|``.

    Raises
    ------
    InvalidInput
        A tangent that is zero or along the normal.

    Returns
    -------
    Conjugate
        ``directions`` (k, 3) and ``status`` (k,): ``OK``; ``ASYMPTOTIC`` where ``v``
        is asymptotic (then ``w = v``: an asymptotic direction is self-conjugate, and
        along a zero-curvature principal direction, ``S v = 0``, every ``w`` would do);
        ``FLAT`` where both curvatures vanish (every ``w`` is conjugate; NaN).
        At an umbilic (``S = κ I``, κ ≠ 0) the conjugate is the orthogonal tangent
        ``n × v``: well defined.
    """
    s = np.asarray(tensor, dtype=np.float64)
    n = _unit(np.asarray(normals, dtype=np.float64))
    v0 = np.asarray(tangents, dtype=np.float64)
    vt = v0 - _dot(v0, n)[:, None] * n
    bad = np.linalg.norm(vt, axis=1) <= 1e-9 * np.linalg.norm(v0, axis=1)
    if bad.any():
        rows = np.nonzero(bad)[0].tolist()
        raise InvalidInput(f"tangents must have a component in the tangent plane; rows "
                           f"{format_ids(rows)} are zero or along the normal", ids=rows)
    v = _unit(vt)
    sv = np.einsum("kij,kj->ki", s, v)
    scale = np.linalg.norm(s, ord=2, axis=(1, 2))
    w = _unit(np.cross(n, sv))
    kn = _dot(v, sv)
    status = np.zeros(len(v), dtype=np.int8)
    asym = np.abs(kn) <= rtol * scale
    w[asym] = v[asym]
    status[asym] = DirectionStatus.ASYMPTOTIC
    flat = scale <= flat_tol
    w[flat] = np.nan
    status[flat] = DirectionStatus.FLAT
    # orientation: (v × w)·n ≥ 0
    flip = _dot(np.cross(v, w), n) < 0
    w[flip] *= -1.0
    return Conjugate(_ro(w), _ro(status))


def asymptotic_directions(k1: ArrayLike, k2: ArrayLike, d1: ArrayLike, d2: ArrayLike,
                          flat_tol: float = 0.0) -> Asymptotic:
    """Asymptotic directions (normal curvature zero) from principal data.

    Where ``κ1 > 0 > κ2`` (K < 0) the two directions are ``cos φ·d1 ± sin φ·d2`` with
    ``cos²φ = −κ2/(κ1 − κ2)``, ``sin²φ = κ1/(κ1 − κ2)``. Where exactly one curvature
    is zero both are that principal direction (PARABOLIC); where K > 0 there are none
    (NONE, NaN); where both are zero (FLAT) every direction is asymptotic (NaN).
    ``flat_tol`` (1/length) is the curvature counted as zero.
    """
    a1, a2 = np.asarray(k1, dtype=np.float64), np.asarray(k2, dtype=np.float64)
    e1, e2 = np.asarray(d1, dtype=np.float64), np.asarray(d2, dtype=np.float64)
    z1, z2 = np.abs(a1) <= flat_tol, np.abs(a2) <= flat_tol
    hyper = (a1 > flat_tol) & (a2 < -flat_tol)
    span = np.where(hyper, a1 - a2, 1.0)
    c = np.sqrt(np.where(hyper, -a2 / span, 0.0))[:, None]
    sn = np.sqrt(np.where(hyper, a1 / span, 0.0))[:, None]
    first = c * e1 + sn * e2
    second = c * e1 - sn * e2
    status = np.full(len(a1), DirectionStatus.NONE, dtype=np.int8)
    status[hyper] = DirectionStatus.OK
    par = z1 ^ z2
    zero_dir = np.where(z1[:, None], e1, e2)
    first[par] = zero_dir[par]
    second[par] = zero_dir[par]
    status[par] = DirectionStatus.PARABOLIC
    status[z1 & z2] = DirectionStatus.FLAT
    none = (status == DirectionStatus.NONE) | (status == DirectionStatus.FLAT)
    first[none] = np.nan
    second[none] = np.nan
    return Asymptotic(_ro(first), _ro(second), _ro(status))


# ---------------------------------------------------------------------- value objects
@dataclass(frozen=True, eq=False)
class CurvatureAt:
    """Curvature at arbitrary surface points (interpolated shape tensors).

    Attributes
    ----------
    points : (k, 3) float64
        Where it was evaluated.
    normals : (k, 3) float64
        Unit normals (interpolated estimator normals).
    tensor : (k, 3, 3) float64
        Ambient shape tensors ``S`` (``S n = 0``), 1/length.
    k1, k2 : (k,) float64
        Principal curvatures, ``k1 ≥ k2``, 1/length.
    d1, d2 : (k, 3) float64
        Unit principal directions; ``(d1, d2, n)`` is right-handed.
    flat_tol : float
        Curvature (1/length) counted as zero.
    """

    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    tensor: NDArray[np.float64]
    k1: NDArray[np.float64]
    k2: NDArray[np.float64]
    d1: NDArray[np.float64]
    d2: NDArray[np.float64]
    flat_tol: float = 0.0

    def __len__(self) -> int:
        return len(self.k1)

    def __repr__(self) -> str:
        return f"CurvatureAt({len(self)} points)"

    @property
    def gaussian(self) -> NDArray[np.float64]:
        """(k,) Gaussian curvature κ1·κ2 (1/length²)."""
        return self.k1 * self.k2

    @property
    def mean(self) -> NDArray[np.float64]:
        """(k,) mean curvature (κ1 + κ2)/2 (1/length)."""
        return 0.5 * (self.k1 + self.k2)

    def normal_curvature(self, tangents: ArrayLike) -> NDArray[np.float64]:
        """(k,) normal curvature in the directions ``tangents`` (k, 3)."""
        t = as_float_array(tangents, (len(self), 3), "tangents")
        return normal_curvature(self.tensor, t)

    def conjugate(self, tangents: ArrayLike, rtol: float = 1e-9) -> Conjugate:
        """Conjugate directions of ``tangents`` (k, 3); see :func:`conjugate_direction`."""
        t = as_float_array(tangents, (len(self), 3), "tangents")
        return conjugate_direction(self.tensor, self.normals, t, self.flat_tol, rtol)

    def asymptotic(self) -> Asymptotic:
        """Asymptotic directions; see :func:`asymptotic_directions`."""
        return asymptotic_directions(self.k1, self.k2, self.d1, self.d2, self.flat_tol)


@dataclass(frozen=True)
class CurvatureSummary:
    """Ranges of the curvature of a surface, for ``fabkit info`` and reports.

    Attributes
    ----------
    k1, k2, gaussian, mean : tuple of float
        ``(min, max)`` over the vertices considered (1/length, 1/length²).
    abs_gaussian_max : float
        ``max |K|`` (1/length²).
    rho_min : float
        Smallest radius of Gaussian curvature ``1/√|K|max`` (length); ``inf`` when flat.
    units : str
        Length unit of the surface.
    n_vertices : int
        Vertices the ranges were taken over.
    """

    k1: tuple[float, float]
    k2: tuple[float, float]
    gaussian: tuple[float, float]
    mean: tuple[float, float]
    abs_gaussian_max: float
    rho_min: float
    units: str
    n_vertices: int

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (``rho_min`` is ``None`` when infinite)."""
        return {"k1": list(self.k1), "k2": list(self.k2), "gaussian": list(self.gaussian),
                "mean": list(self.mean), "abs_gaussian_max": self.abs_gaussian_max,
                "rho_min": None if np.isinf(self.rho_min) else self.rho_min,
                "units": self.units, "n_vertices": self.n_vertices}

    def to_text(self) -> str:
        """Short human-readable lines."""
        u = self.units
        rho = "inf (flat)" if np.isinf(self.rho_min) else f"{self.rho_min:.6g} {u}"
        return "\n".join([
            f"k1        {self.k1[0]:.6g} .. {self.k1[1]:.6g} 1/{u}",
            f"k2        {self.k2[0]:.6g} .. {self.k2[1]:.6g} 1/{u}",
            f"K         {self.gaussian[0]:.6g} .. {self.gaussian[1]:.6g} 1/{u}^2",
            f"H         {self.mean[0]:.6g} .. {self.mean[1]:.6g} 1/{u}",
            f"|K|max    {self.abs_gaussian_max:.6g} 1/{u}^2",
            f"rho_min   {rho}",
        ])


@dataclass(frozen=True, eq=False)
class Curvature:
    """Per-vertex curvature of a surface (read-only arrays).

    Attributes
    ----------
    surface : Surface
        The surface it belongs to.
    k1, k2 : (n,) float64
        Principal curvatures, ``k1 ≥ k2`` (1/length; positive where the surface bends
        away from its normal).
    d1, d2 : (n, 3) float64
        Unit principal directions; ``(d1, d2, normals)`` is right-handed. Arbitrary
        (but orthonormal) at umbilics (see :meth:`umbilic`). Every per-vertex array is
        NaN at vertices that no face refers to.
    normals : (n, 3) float64
        Unit vertex normals the estimate is relative to (Max's weights).
    frame : (n, 2, 3) float64
        Tangent frame ``(u, v)`` per vertex in which :attr:`shape_operator` is written.
    shape_operator : (n, 2, 2) float64
        The second fundamental form / shape operator in :attr:`frame` (symmetric).
    tensor : (n, 3, 3) float64
        The same tensor in world coordinates, ``S = κ1 d1 d1ᵀ + κ2 d2 d2ᵀ``.
    estimator : str
        Name of the estimator (``"rusinkiewicz"`` or ``"jet"``).
    flat_tol : float
        Curvature (1/length) counted as zero: ``1e-6 / diagonal``.
    """

    surface: Surface
    k1: NDArray[np.float64]
    k2: NDArray[np.float64]
    d1: NDArray[np.float64]
    d2: NDArray[np.float64]
    normals: NDArray[np.float64]
    frame: NDArray[np.float64]
    shape_operator: NDArray[np.float64]
    tensor: NDArray[np.float64]
    estimator: str
    flat_tol: float

    def __len__(self) -> int:
        return len(self.k1)

    def __repr__(self) -> str:
        return (f"Curvature(estimator={self.estimator!r}, vertices={len(self)}, "
                f"surface={self.surface.name!r})")

    @property
    def gaussian(self) -> NDArray[np.float64]:
        """(n,) Gaussian curvature K = κ1·κ2 (1/length²)."""
        return _ro(self.k1 * self.k2)

    @property
    def mean(self) -> NDArray[np.float64]:
        """(n,) mean curvature H = (κ1 + κ2)/2 (1/length)."""
        return _ro(0.5 * (self.k1 + self.k2))

    @property
    def rho(self) -> NDArray[np.float64]:
        """(n,) radius of Gaussian curvature 1/√|K| (length; inf where K = 0)."""
        with np.errstate(divide="ignore"):
            return _ro(1.0 / np.sqrt(np.abs(self.k1 * self.k2)))

    def umbilic(self, rtol: float = 1e-3) -> NDArray[np.bool_]:
        """(n,) True where ``κ1 − κ2 ≤ rtol · max(|κ1|, |κ2|)`` or the point is flat.

        There the principal directions are arbitrary (an orthonormal pair is
        returned); conjugate directions stay defined except at flat points.
        """
        scale = np.maximum(np.abs(self.k1), np.abs(self.k2))
        return _ro((self.k1 - self.k2 <= rtol * scale) | (scale <= self.flat_tol))

    # ------------------------------------------------------------------ interpolation
    def at(self, faces: ArrayLike, barycentric: ArrayLike) -> CurvatureAt:
        """Curvature at surface points given by face ids and barycentric coordinates.

        The three corner tensors are rotated into the tangent plane of the
        interpolated normal and blended with the barycentric weights; the blend is
        then eigen-decomposed.

        Parameters
        ----------
        faces : (k,) int
        barycentric : (k, 3) float

        Returns
        -------
        CurvatureAt
        """
        s = self.surface
        fid = check_indices(np.atleast_1d(np.asarray(faces)).ravel(), s.n_faces, "faces",
                            "faces")
        w = as_float_array(np.atleast_2d(barycentric), (len(fid), 3), "barycentric")
        corners = s.faces[fid]                                    # (k, 3)
        nc = self.normals[corners]                                # (k, 3, 3)
        n = _unit(np.einsum("kj,kji->ki", w, nc))
        bad = np.linalg.norm(np.einsum("kj,kji->ki", w, nc), axis=1) < 1e-12
        n[bad] = s.face_normals[fid[bad]]
        tens = np.zeros((len(fid), 3, 3))
        for j in range(3):
            tens += w[:, j, None, None] * _rotate_tensor(self.tensor[corners[:, j]],
                                                         nc[:, j], n)
        tens = 0.5 * (tens + np.swapaxes(tens, 1, 2))
        k1, k2, d1, d2, *_ = _eig2(tens, n)
        pts = s.point_at(fid, w)
        return CurvatureAt(_ro(pts), _ro(n), _ro(tens), _ro(k1), _ro(k2), _ro(d1), _ro(d2),
                           self.flat_tol)

    def at_points(self, points: ArrayLike, max_distance: float | None = None) -> CurvatureAt:
        """Curvature at the closest surface points of ``points`` (k, 3)."""
        loc = self.surface.locate(points, max_distance=max_distance)
        return self.at(loc.faces, loc.barycentric)

    def at_vertices(self, vertices: ArrayLike | None = None) -> CurvatureAt:
        """The per-vertex values as a :class:`CurvatureAt` (all vertices by default)."""
        idx = (np.arange(len(self)) if vertices is None
               else check_indices(np.atleast_1d(np.asarray(vertices)).ravel(), len(self),
                                  "vertices"))
        return CurvatureAt(_ro(self.surface.vertices[idx]), _ro(self.normals[idx]),
                           _ro(self.tensor[idx]), _ro(self.k1[idx]), _ro(self.k2[idx]),
                           _ro(self.d1[idx]), _ro(self.d2[idx]), self.flat_tol)

    # ------------------------------------------------------------------ directions
    def conjugate(self, faces: ArrayLike, barycentric: ArrayLike, tangents: ArrayLike,
                  rtol: float = 1e-9) -> Conjugate:
        """Conjugate directions of ``tangents`` at surface points (paper 1, Fig. 8)."""
        return self.at(faces, barycentric).conjugate(tangents, rtol)

    def asymptotic(self, faces: ArrayLike | None = None,
                   barycentric: ArrayLike | None = None) -> Asymptotic:
        """Asymptotic directions at surface points, or at every vertex if none given."""
        if faces is None:
            return self.at_vertices().asymptotic()
        if barycentric is None:
            raise InvalidInput("barycentric must be given together with faces")
        return self.at(faces, barycentric).asymptotic()

    # ------------------------------------------------------------------ report
    def summary(self, exclude_boundary: bool = False) -> CurvatureSummary:
        """Ranges of κ1, κ2, K, H, ``|K|max`` and ``ρmin = 1/√|K|max``.

        ``exclude_boundary=True`` takes the ranges over interior vertices only
        (boundary estimates rest on half a neighbourhood).
        """
        mask = np.isfinite(self.k1)
        if exclude_boundary:
            mask &= ~self.surface.is_boundary_vertex
            if not mask.any():
                raise InvalidInput("exclude_boundary=True but every vertex is on the boundary")
        k1, k2 = self.k1[mask], self.k2[mask]
        kg, km = k1 * k2, 0.5 * (k1 + k2)
        kmax = float(np.abs(kg).max())
        # |K| below flat_tol² is numerical zero
        rho = np.inf if kmax <= self.flat_tol ** 2 else 1.0 / np.sqrt(kmax)

        def rng(a: NDArray[np.float64]) -> tuple[float, float]:
            return float(a.min()), float(a.max())

        return CurvatureSummary(rng(k1), rng(k2), rng(kg), rng(km), kmax, float(rho),
                                self.surface.units, int(mask.sum()))


def curvature(surface: Surface, estimator: str = "jet",
              normals: str = "max") -> Curvature:
    """Per-vertex principal curvatures, directions and shape tensors of ``surface``.

    The result is cached on the (immutable) surface per estimator.

    Parameters
    ----------
    surface : Surface
    estimator : str
        ``"jet"`` (default: degree-2 osculating jets fitted to each vertex's 2-ring,
        Cazals & Pouget 2003; converges on irregular meshes) or ``"rusinkiewicz"``
        (Rusinkiewicz 2004; see the module notes).
    normals : str
        Vertex normals for ``"rusinkiewicz"``: ``"max"`` (Max's weights, as in the
        paper; exact on spheres; jet-fitted at boundary vertices) or ``"jet"``
        (degree-2 jets everywhere). On irregular meshes Max's normals are only first
        order, and the normal differences divided by edge lengths then leave an O(1)
        error: on a subdivided-icosahedron ellipsoid the error of H stalls near 2.5%,
        while ``normals="jet"`` and ``estimator="jet"`` keep converging (benchmark
        ``bench_curvature.py``). Use one of those on irregular meshes.

    Returns
    -------
    Curvature

    Raises
    ------
    InvalidInput
        Unknown estimator or normals.
    """
    if estimator not in ESTIMATORS:
        raise InvalidInput(f"estimator must be one of {', '.join(ESTIMATORS)}, "
                           f"got {estimator!r}")
    if normals not in NORMALS:
        raise InvalidInput(f"normals must be one of {', '.join(NORMALS)}, got {normals!r}")
    key = "_cache_curvature_" + estimator + ("_jetnormals" if (
        estimator == "rusinkiewicz" and normals == "jet") else "")
    store = surface.__dict__
    if key in store:
        return store[key]  # type: ignore[no-any-return]
    if estimator == "jet":
        nrm, tensor = _jet(surface, np.arange(surface.n_vertices), surface.vertex_normals)
    else:
        tensor, nrm = _rusinkiewicz(surface, normals)
    k1, k2, d1, d2, u, v, shape2 = _eig2(tensor, nrm)
    unused = np.bincount(surface.faces.ravel(), minlength=surface.n_vertices) == 0
    if unused.any():  # vertices no face refers to have no curvature
        for a in (k1, k2, d1, d2, u, v, shape2, tensor, nrm):
            a[unused] = np.nan
    result = Curvature(
        surface=surface, k1=_ro(k1), k2=_ro(k2), d1=_ro(d1), d2=_ro(d2), normals=_ro(nrm),
        frame=_ro(np.stack([u, v], axis=1)), shape_operator=_ro(shape2), tensor=_ro(tensor),
        estimator=estimator if (estimator == "jet" or normals == "max")
        else "rusinkiewicz/jet-normals", flat_tol=FLAT_REL / max(surface.diagonal, 1e-300))
    store[key] = result
    return result


def jet_normals(surface: Surface, degree: int = 4) -> NDArray[np.float64]:
    """(n, 3) unit vertex normals of osculating jets of ``degree`` (2 or 4).

    What the frames of strip panels rest on (:func:`fabkit.strips.binormal.smooth_frame`):
    a binormal panel's twist is the derivative of the normal along its centre line, so
    the normal must be right to a small fraction of its turn per edge, at the mesh
    boundary too. Degree 4 (3 rings, more at the boundary, see ``_jet_block``) has a
    normal error of order h⁴ where degree 2 leaves the cubic terms of the height
    function. Where the mesh is too coarse for a quartic fit (the normal turns more
    than :data:`JET4_MAX_TURN` across an edge at the vertex) the vertex keeps its
    degree-2 normal. Cached on the (immutable) surface.

    Parameters
    ----------
    surface : Surface
    degree : int
        2 (the normals of :func:`curvature`'s jets) or 4 (default).

    Returns
    -------
    (n, 3) float64, read-only
        NaN at vertices no face refers to.
    """
    if degree not in (2, 4):
        raise InvalidInput(f"degree must be 2 or 4, got {degree!r}")
    if degree == 2:
        return curvature(surface, "jet").normals
    key = "_cache_jet_normals_4"
    store = surface.__dict__
    if key not in store:
        guess = curvature(surface, "jet").normals
        guess = np.where(np.isfinite(guess), guess, surface.vertex_normals)
        # one fit in the frame of the degree-2 jet's normal: a second changes the normal
        # by < 0.02° (jittered cylinders, spheres, paraboloids, hypars, n = 9-13)
        poly: list[NDArray[np.float64]] = []
        nrm, _ = _jet(surface, np.arange(surface.n_vertices), guess, rings=3,
                      iterations=1, degree=4, poly=poly)
        frame, coef = poly
        bad = ~np.all(np.isfinite(nrm), axis=1) | ~np.all(np.isfinite(coef), axis=1)
        coarse = np.flatnonzero(_edge_turn(surface) > JET4_MAX_TURN)
        if coarse.size:     # too coarse here for a quartic: the degree-2 jet's field
            p2: list[NDArray[np.float64]] = []
            nrm[coarse], _ = _jet(surface, coarse, guess[coarse], rings=2, iterations=1,
                                  poly=p2)
            frame[coarse] = p2[0]
            coef[coarse] = 0.0
            coef[coarse, :6] = p2[1]            # 1 x y x² xy y²: the first six of degree 4
        nrm[bad] = guess[bad]
        frame[bad] = np.stack((*_tangent_frame(guess[bad]), guess[bad]), axis=1)
        coef[bad] = 0.0                   # a plane through the vertex
        store[key] = _ro(nrm)
        store["_cache_jet_poly_4"] = (_ro(frame), _ro(coef))
    return store[key]  # type: ignore[no-any-return]


def _edge_turn(surface: Surface) -> NDArray[np.float64]:
    """(n,) turn of the normal across one edge at each vertex (radians): the mean
    length of its edges times its largest |κ| (degree-2 jets); 0 where unknown."""
    e = surface.edges_unique
    ln = surface.edge_lengths
    n = surface.n_vertices
    cnt = np.bincount(e.ravel(), minlength=n)
    h = np.bincount(e.ravel(), weights=np.repeat(ln, 2), minlength=n) / np.maximum(cnt, 1)
    cv = curvature(surface, "jet")
    k = np.maximum(np.abs(cv.k1), np.abs(cv.k2))
    return np.where(np.isfinite(k), h * k, 0.0)


def jet_normals_at(surface: Surface, faces: ArrayLike, barycentric: ArrayLike,
                   ) -> NDArray[np.float64]:
    """(k, 3) unit normals at surface points from the degree-4 jets of the face corners.

    Each corner's jet (its degree-4 height function) gives its normal at the point's
    offset from the corner, and these are blended with the barycentric weights. Unlike
    the blend of the corner normals alone, whose derivative across a face is a
    difference quotient, the derivative of this field is the blend of the jets' own
    derivatives (their shape tensors and beyond), so the twist of a frame that follows
    it converges inside each face: binormal panels on jittered paraboloids n = 9-13
    (seeds 1, 5, refined 0-2 times) within 9.6 % of −τ_g² with the corner normals'
    blend, 3.5 % with this. On a refined mesh (:func:`adopt_jet_normals`) the adopted
    normals (this field at its vertices) are interpolated.

    Parameters
    ----------
    surface : Surface
    faces : (k,) int
    barycentric : (k, 3) float

    Returns
    -------
    (k, 3) float64
    """
    fid = check_indices(np.atleast_1d(np.asarray(faces)).ravel(), surface.n_faces, "faces",
                        "faces")
    w = as_float_array(np.atleast_2d(barycentric), (len(fid), 3), "barycentric")
    nv = jet_normals(surface, 4)
    corners = surface.faces[fid]
    poly = surface.__dict__.get("_cache_jet_poly_4")
    if poly is None:                           # adopted normals (a refined mesh)
        return _unit(np.einsum("kj,kji->ki", w, nv[corners]))
    frame, coef = poly[0][corners], poly[1][corners]                  # (k, 3, 3, 3), (k, 3, m)
    p = np.einsum("kj,kji->ki", w, surface.vertices[corners])
    d = p[:, None, :] - surface.vertices[corners]                     # (k, 3, 3)
    x = np.einsum("kmi,kmi->km", d, frame[:, :, 0])
    y = np.einsum("kmi,kmi->km", d, frame[:, :, 1])
    gx = np.zeros_like(x)
    gy = np.zeros_like(x)
    for col, (i, j) in enumerate(_monomials(4)):
        if i:
            gx += coef[..., col] * i * x ** (i - 1) * y ** j
        if j:
            gy += coef[..., col] * j * x ** i * y ** (j - 1)
    nq = _unit(frame[:, :, 2] - gx[..., None] * frame[:, :, 0] - gy[..., None] * frame[:, :, 1])
    return _unit(np.einsum("km,kmi->ki", w, nq))



def adopt_jet_normals(surface: Surface, normals: ArrayLike, spacing: float) -> None:
    """Give ``surface`` the degree-4 jet normals of the mesh it was refined from.

    A refined mesh (:func:`fabkit.geometry.refine.refine_for_width`) holds no more
    information about the design surface than its input: jets fitted to its own
    vertices (which lie on blended quadrics of the input) see the blend's errors, not
    the design surface. The input's normals interpolated at the refined vertices are
    what :func:`jet_normals` then returns.

    Parameters
    ----------
    surface : Surface
    normals : (n, 3) float
        Unit normals at the vertices of ``surface``.
    spacing : float
        Mean edge length of the input mesh (model units): the scale below which the
        normals carry no information (:func:`jet_normal_spacing`).
    """
    nrm = as_float_array(normals, (surface.n_vertices, 3), "normals")
    surface.__dict__["_cache_jet_normals_4"] = _ro(_unit(nrm))
    surface.__dict__["_cache_jet_normals_spacing"] = float(spacing)


def jet_normal_spacing(surface: Surface) -> float:
    """Spacing of the data behind :func:`jet_normals` (model units): the mean edge
    length of the mesh the normals were fitted on (the input of a refinement), at least
    the surface's own."""
    own = float(surface.mean_edge_length)
    return max(own, float(surface.__dict__.get("_cache_jet_normals_spacing", own)))
