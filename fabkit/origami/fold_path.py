"""A simulated folding path: :class:`FoldPath` (fold angles and vertex positions per step,
why it stopped) and :class:`PathMotion`, its ``fold(t)`` / ``fold_angles(t)`` interface
(the one :class:`fabkit.origami.Motion` has) for thickening and exporters."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit.errors import InvalidInput
from fabkit.origami.loops import RANK_MARGINAL_DECADES, LoopConstraints, _newton
from fabkit.origami.positions import FacetTree

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.origami.crease import CreaseMesh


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
        Rank of the closure Jacobian at every step (cut at the widest gap of its
        singular values, :func:`fabkit.origami.loops.rank_at_gap`).
    variables : (k,) int64
        The hinge edges (free fold angles).
    stop : str
        One of :data:`STOP_REASONS`.
    message : str
        The stop reason in words (which crease, which facets, ...).
    stop_ids : tuple of int
        Edges or facets the stop names.
    rank_margin : (s,) float64 or None
        Decades by which the gap the rank was cut at beats the next widest (``inf``: no
        other cut); the steps in :attr:`marginal_ranks` are below
        :data:`fabkit.origami.loops.RANK_MARGINAL_DECADES`.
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
    rank_margin: NDArray[np.float64] | None = None

    @property
    def marginal_ranks(self) -> NDArray[np.int64]:
        """Steps whose rank decision is marginal (a round-off-size change could move it)."""
        if self.rank_margin is None:
            return np.zeros(0, dtype=np.int64)
        return np.nonzero(self.rank_margin < RANK_MARGINAL_DECADES)[0].astype(np.int64)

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
