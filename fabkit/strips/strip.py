"""The strip model: a ruled panel surface sampled per ruling.

A :class:`Strip` is what the strip methods (:mod:`fabkit.strips.binormal`,
:mod:`fabkit.strips.tangent`) produce and
what unfolding, thickening and export consume. It is a value: arrays are
read-only.

The panel is the ruled surface ``x(u, v) = l(u) + v·r(u)`` through the rulings
``left[i] → right[i]`` (``l`` the left edge, ``r`` the unit ruling direction,
``v ∈ [0, width]``). Its Gaussian curvature is the ruled-surface formula
(paper 1, §3–§4)

    K = −det(l′, r, r′)² / |x_u × x_v|⁴,

which vanishes exactly for developable panels; derivatives along the strip are
second-order differences over the arc length of the centre curve (K does not
depend on the parametrisation).

Measuring panelisations (paper 1, §4, Figs. 12 and 16) is
:mod:`fabkit.strips.evaluation`:
:func:`evaluate` (Gaussian curvature, deviation from and overhang beyond the design
surface, gaps and overlaps between neighbouring panels); the colour map of |K| is
:func:`fabkit.exporters.plots.plot_strips`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import trimesh
from numpy.typing import NDArray

from fabkit._util.arrays import frozen as _ro

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.curves import SurfaceCurve
    from fabkit.geometry.surface import Surface

__all__ = ["ACROSS", "PanelEvaluation", "SeamEvaluation", "Strip", "StripsEvaluation",
           "evaluate"]

#: Where panels are sampled across their rulings (0 = left, 1 = right) for deviations.
ACROSS = np.linspace(0.0, 1.0, 5)


def _gaussian_from_terms(det: NDArray[np.float64], a: NDArray[np.float64],
                         b: NDArray[np.float64], v: NDArray[np.float64]
                         ) -> NDArray[np.float64]:
    """K = −det² / |a + v·b|⁴ of a ruled surface from its terms (see
    :meth:`Strip._ruled_terms`) at offsets ``v`` (k, m) along the rulings; 0 where
    ``a + v·b`` vanishes."""
    q = np.einsum("ij,ij->i", a, a)[:, None] + 2 * v * np.einsum("ij,ij->i", a, b)[:, None] \
        + v * v * np.einsum("ij,ij->i", b, b)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(q > 0, -(det[:, None] ** 2) / (q * q), 0.0)


def _gaussian_extreme_from_terms(det: NDArray[np.float64], a: NDArray[np.float64],
                                 b: NDArray[np.float64], widths: NDArray[np.float64]
                                 ) -> NDArray[np.float64]:
    """(k,) most negative K on each ruling segment ``[0, widths]`` from the terms: |K| is
    largest where ``|a + v·b|²`` is smallest (the striction point, clamped)."""
    bb = np.einsum("ij,ij->i", b, b)
    ab = np.einsum("ij,ij->i", a, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(bb > 0, -ab / bb, 0.0)
    v = np.clip(v, 0.0, widths)
    x = a + v[:, None] * b
    q = np.einsum("ij,ij->i", x, x)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(q > 0, -(det ** 2) / (q * q), 0.0)


def _spaced(u: NDArray[np.float64], rel: float = 0.05) -> NDArray[np.bool_]:
    """Samples of the arc-length sequence ``u`` kept for differentiation: each at least
    ``rel`` × the median step past the previous kept one (the last sample replaces the
    previous kept one when that is closer to it)."""
    steps = np.diff(u)
    pos = steps[steps > 0]
    if len(u) < 3 or not pos.size:
        return np.ones(len(u), bool)
    h = rel * float(np.median(pos))
    if np.all(steps >= h):  # every sample is kept by the scan below
        return np.ones(len(u), bool)
    # the scan keeps a sample when it lies h past the last kept one; a step of h or
    # more from its predecessor always does (the last kept one is no later than the
    # predecessor, and rounded subtraction is monotone), so only the samples after a
    # shorter step are scanned
    keep = np.empty(len(u), bool)
    keep[0] = True
    keep[1:] = steps >= h
    last = u[0]
    for i in (np.flatnonzero(~keep[1:]) + 1).tolist():
        if keep[i - 1]:
            last = u[i - 1]
        if u[i] - last >= h:
            keep[i] = True
            last = u[i]
    if not keep[-1]:
        keep[np.nonzero(keep)[0][-1]] = False
        keep[-1] = True
    if keep.sum() < 2:
        keep[[0, -1]] = True
    return keep


@dataclass(frozen=True, eq=False)
class Strip:
    """A ruled panel: k rulings from ``left[i]`` to ``right[i]`` through ``center[i]``.

    Attributes
    ----------
    center : (k, 3) float64
        Point of the guiding curve on each ruling.
    left, right : (k, 3) float64
        Ruling end points. Left is on the side of +B = T × N of the guiding curve.
    normals : (k, 3) float64
        Unit normal of the design surface at ``center`` (orients the panel; thick
        strips offset along it).
    id : str
        Panel id used in reports, labels and file part names.
    method : str
        ``"binormal"``, ``"tangent-developable"`` or what built it.
    surface : Surface or None
        The design surface the strip was built on.
    curve : SurfaceCurve or None
        The guiding curve.
    meta : dict
        Method parameters and diagnostics.
    """

    center: NDArray[np.float64]
    left: NDArray[np.float64]
    right: NDArray[np.float64]
    normals: NDArray[np.float64]
    id: str = "S0"
    method: str = ""
    surface: Surface | None = None
    curve: SurfaceCurve | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("center", "left", "right", "normals"):
            object.__setattr__(self, name, _ro(getattr(self, name)).reshape(-1, 3))
        k = len(self.center)
        if not (len(self.left) == len(self.right) == len(self.normals) == k):
            from fabkit.errors import InvalidInput
            raise InvalidInput(f"strip {self.id}: center, left, right and normals must have the "
                               f"same length, got {k}, {len(self.left)}, {len(self.right)}, "
                               f"{len(self.normals)}")

    def __len__(self) -> int:
        return len(self.center)

    @property
    def rulings(self) -> NDArray[np.float64]:
        """(k, 3) unit ruling directions, left → right."""
        d = self.right - self.left
        n = np.linalg.norm(d, axis=1, keepdims=True)
        n[n == 0] = 1.0
        return d / n

    @property
    def widths(self) -> NDArray[np.float64]:
        """(k,) ruling lengths (panel width per ruling)."""
        return np.linalg.norm(self.right - self.left, axis=1)

    @property
    def grid_vertices(self) -> NDArray[np.float64]:
        """(2k, 3) vertices ``[left_0, right_0, left_1, right_1, ...]`` of the triangle strip."""
        return np.stack([self.left, self.right], axis=1).reshape(-1, 3)

    @property
    def grid_faces(self) -> NDArray[np.int64]:
        """(2(k-1), 3) triangles of the strip, oriented so their normals follow ``normals``."""
        k = len(self)
        i = np.arange(k - 1)
        l0, r0, l1, r1 = 2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3
        f = np.concatenate([np.stack([l0, r0, r1], 1), np.stack([l0, r1, l1], 1)])
        # orient along the surface normal
        v = self.grid_vertices
        if len(f):
            n = np.cross(v[f[0, 1]] - v[f[0, 0]], v[f[0, 2]] - v[f[0, 0]])
            if float(n @ self.normals[0]) < 0:
                f = f[:, ::-1]
        return np.ascontiguousarray(f, dtype=np.int64)

    def to_trimesh(self) -> trimesh.Trimesh:
        """The panel as a triangle mesh (two triangles per pair of rulings)."""
        return trimesh.Trimesh(self.grid_vertices, self.grid_faces, process=False)

    # ------------------------------------------------------------------ geometry
    @property
    def arc_length(self) -> NDArray[np.float64]:
        """(k,) cumulative arc length of the centre curve from the first ruling."""
        seg = np.linalg.norm(np.diff(self.center, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def center_offsets(self) -> NDArray[np.float64]:
        """(k,) where the centre point sits on its ruling: distance from ``left`` along it.

        ``0`` at the left end, ``widths[i]`` at the right end (the centre is projected
        onto the ruling line when it is not exactly on it).
        """
        return np.einsum("ij,ij->i", self.center - self.left, self.rulings)

    def _ruled_terms(self) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                    NDArray[np.float64]]:
        """``det(l′, r, r′)``, ``a = l′ × r``, ``b = r′ × r``; ``x_u × x_v = a + v·b``.

        Computed once per panel (its arrays are read-only) and kept: the curvature,
        its extreme and the singular rulings all read them."""
        got = self.__dict__.get("_ruled_cache")
        if got is None:
            got = tuple(_ro(x) for x in self._ruled_terms_uncached())
            object.__setattr__(self, "_ruled_cache", got)
        return got  # type: ignore[no-any-return]

    def _ruled_terms_uncached(self) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                             NDArray[np.float64]]:
        k = len(self)
        if k < 2:
            from fabkit.errors import InvalidInput
            raise InvalidInput(f"strip {self.id}: Gaussian curvature needs at least 2 rulings, "
                               f"got {k}")
        u = self.arc_length
        # Samples far closer together than the others (a traced geodesic crossing an edge
        # next to a vertex) would amplify noise in the differences: differentiate over
        # the well-spaced ones and give the others their nearest neighbour's values.
        use = _spaced(u)
        ui = u[use]
        if np.any(np.diff(ui) <= 0):  # repeated centre points: K is parametrisation-free
            ui = np.arange(len(ui), dtype=np.float64)
        r = self.rulings[use]
        # The directrix is the centre curve on each ruling (the guiding curve, projected
        # onto its ruling where it is off it), not the left edge: K does not depend on
        # the directrix, but the differences do, and a trim edge kinks where a ruling
        # stops reaching its neighbour (|K| 10⁴× the interior's at the first rulings of
        # a roof panel). With ``d = l + v_c r``: ``d′ × r = l′ × r + v_c b``.
        vc = np.einsum("ij,ij->i", self.center[use] - self.left[use], r)
        d = self.left[use] + vc[:, None] * r
        order: Literal[1, 2] = 2 if len(ui) >= 3 else 1
        dd = np.gradient(d, ui, axis=0, edge_order=order)
        dr = np.gradient(r, ui, axis=0, edge_order=order)
        det = np.einsum("ij,ij->i", dd, np.cross(r, dr))
        b = np.cross(dr, r)
        a = np.cross(dd, r) - vc[:, None] * b
        if not use.all():
            kept = np.nonzero(use)[0]
            pos = np.clip(np.searchsorted(u[kept], u), 1, len(kept) - 1)
            near = np.where(np.abs(u - u[kept[pos - 1]]) <= np.abs(u[kept[pos]] - u),
                            pos - 1, pos)
            det, a, b = det[near], a[near], b[near]
        return det, a, b

    def gaussian_curvature(self, fractions: Any = None) -> NDArray[np.float64]:
        """Gaussian curvature of the ruled panel surface (1 / length²).

        Parameters
        ----------
        fractions : None or (m,) float
            Where across each ruling to evaluate: 0 = ``left``, 1 = ``right``.
            ``None`` evaluates at the centre point of each ruling.

        Returns
        -------
        (k,) float64 for ``fractions=None``, else (k, m) float64
            K ≤ 0 everywhere (a ruled surface is never synclastic).
        """
        det, a, b = self._ruled_terms()
        if fractions is None:
            v = self.center_offsets[:, None]
        else:
            f = np.atleast_1d(np.asarray(fractions, dtype=np.float64))
            v = self.widths[:, None] * f[None, :]
        K = _gaussian_from_terms(det, a, b, v)
        return K[:, 0] if fractions is None else K

    def singular_rulings(self) -> NDArray[np.bool_]:
        """(k,) True where the panel folds over itself on the ruling segment.

        ``x_u × x_v = a + v·b`` is linear in ``v``; where its component along the
        normal at the centre changes sign between the centre and an end, neighbouring
        rulings cross inside the panel (an edge of regression runs through it) and the
        panel cannot be made from one sheet there.
        """
        _, a, b = self._ruled_terms()
        vc = self.center_offsets[:, None]
        nc = a + vc * b
        ends = [a, a + self.widths[:, None] * b]
        return np.any(np.stack([np.einsum("ij,ij->i", e, nc) <= 0 for e in ends]), axis=0) \
            & (np.einsum("ij,ij->i", nc, nc) > 0)

    def gaussian_extreme(self) -> NDArray[np.float64]:
        """(k,) most negative Gaussian curvature on each ruling segment.

        Along a ruling ``|x_u × x_v|² = |a + v b|²`` is a quadratic in ``v``; |K| is
        largest where it is smallest (the striction point, clamped to the segment).
        """
        det, a, b = self._ruled_terms()
        return _gaussian_extreme_from_terms(det, a, b, self.widths)


# the evaluation lives in fabkit.strips.evaluation; its names stay importable from here
from fabkit.strips.evaluation import (  # noqa: E402
    PanelEvaluation,
    SeamEvaluation,
    StripsEvaluation,
    evaluate,
)
from fabkit.strips.evaluation import _deviation as _deviation  # noqa: E402
from fabkit.strips.evaluation import _distances as _distances  # noqa: E402
