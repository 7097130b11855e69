"""Collision check of thick panels over their folding range (manifold3d booleans).

Two panels collide when the volume of their intersection exceeds a small
fraction of the panel volume; panels that only touch (hinge lines, the contact
plane between the two layers of one facet) have zero intersection volume.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray

__all__ = ["CollisionReport", "check_collisions", "intersection_volume", "min_gap"]


def _manifold(mesh: trimesh.Trimesh) -> Any:
    # Mesh64: manifold3d's plain Mesh stores float32 vertices, whose round-off (1e-5 mm on
    # panels of a few hundred mm) made panels that only touch overlap by a sliver
    import manifold3d as m3d
    return m3d.Manifold(m3d.Mesh64(vert_properties=np.asarray(mesh.vertices, np.float64),
                                   tri_verts=np.asarray(mesh.faces, np.uint64)))


def intersection_volume(a: trimesh.Trimesh, b: trimesh.Trimesh) -> float:
    """Volume of ``a ∩ b`` (robust boolean by manifold3d)."""
    return float((_manifold(a) ^ _manifold(b)).volume())


def min_gap(a: trimesh.Trimesh, b: trimesh.Trimesh) -> float:
    """Smallest distance between the vertices of one mesh and the surface of the other."""
    _, d1, _ = trimesh.proximity.closest_point(b, a.vertices)
    _, d2, _ = trimesh.proximity.closest_point(a, b.vertices)
    return float(min(d1.min(), d2.min()))


@dataclass(frozen=True)
class CollisionReport:
    """Result of :func:`check_collisions`.

    Attributes
    ----------
    ts : (s,) float64
        Fold parameters sampled.
    clean : bool
        No intersection at any sample.
    first_t : float or None
        First sampled t with an intersection.
    first_pair : tuple of str or None
        Names of the colliding panels at ``first_t``.
    first_volume : float
        Their intersection volume.
    max_volume : (s,) float64
        Largest pairwise intersection volume per sample.
    """

    ts: NDArray[np.float64]
    clean: bool
    first_t: float | None
    first_pair: tuple[str, str] | None
    first_volume: float
    max_volume: NDArray[np.float64] = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {"samples": len(self.ts), "t_min": float(self.ts.min()),
                "t_max": float(self.ts.max()), "clean": self.clean,
                "first_collision_t": self.first_t,
                "first_collision_pair": list(self.first_pair) if self.first_pair else None,
                "first_collision_volume": self.first_volume}


def _candidate_pairs(panels: list[trimesh.Trimesh], facets: list[int], pad: float
                     ) -> list[tuple[int, int]]:
    lo = np.array([p.bounds[0] for p in panels]) - pad
    hi = np.array([p.bounds[1] for p in panels]) + pad
    overlap = np.all((lo[:, None, :] <= hi[None, :, :]) & (lo[None, :, :] <= hi[:, None, :]),
                     axis=2)
    i, j = np.nonzero(np.triu(overlap, 1))
    return [(int(a), int(b)) for a, b in zip(i, j) if facets[a] != facets[b]]


def _position_accuracy(thick: Any, t: float) -> float:
    """How exactly the panels are placed at ``t`` (model units).

    Facet positions are composed along a spanning tree; where the crease mesh does not
    close exactly (a file's fold angles rounded to a few digits, a design solved to a
    tolerance) facets meeting at a hinge are displaced by up to its loop-closure residual
    (Eq. 10) times its size. Panels that touch (at a hinge, or where a fold reaches its
    limit π − δ) then overlap by a sliver that thin, which is contact, not collision.
    """
    crease = thick.crease
    size = float(getattr(crease, "diagonal", 0.0)) or float(np.ptp(thick._v0, axis=0).max())
    res = 0.0
    if hasattr(crease, "closure"):
        res = float(crease.closure(t).max_residual)
    return 4.0 * max(res, 1e-9) * size


def check_collisions(thick: Any, ts: NDArray[np.float64] | None = None, samples: int = 16,
                     rel_tol: float = 1e-7, stop_at_first: bool = False) -> CollisionReport:
    """Test every pair of panel solids for intersection at sampled fold states.

    Parameters
    ----------
    thick : ThickOrigami
    ts : (s,) float, optional
        Fold parameters; default ``samples`` values over ``thick.folding_range()``.
    rel_tol : float
        An intersection counts when its volume exceeds ``rel_tol`` × the smallest
        panel volume.
    """
    if ts is None:
        if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) \
                or not 1 <= samples <= 100_000:
            from fabkit.errors import InvalidInput
            raise InvalidInput(f"samples must be an integer from 1 to 100000, got {samples!r}")
        lo, hi = thick.folding_range()
        ts = np.linspace(lo, hi, samples)
    ts = np.asarray(ts, dtype=np.float64)
    facets = [layer.facet for layer in thick.layers]
    names = [layer.name for layer in thick.layers]
    vmin = min(layer.volume for layer in thick.layers)
    first_t, first_pair, first_vol = None, None, 0.0
    maxv = np.zeros(len(ts))
    for k, t in enumerate(ts):
        panels = thick.panels(float(t))
        mans = [_manifold(p) for p in panels]
        eps = _position_accuracy(thick, float(t))
        for a, b in _candidate_pairs(panels, facets, 1e-9 * thick.thickness):
            inter = mans[a] ^ mans[b]
            v = float(inter.volume())
            if v > rel_tol * vmin and 2.0 * v <= eps * float(inter.surface_area()):
                v = 0.0     # a contact: the overlap is thinner than the positions are exact
            maxv[k] = max(maxv[k], v)
            if v > rel_tol * vmin and first_t is None:
                first_t, first_pair, first_vol = float(t), (names[a], names[b]), v
        if stop_at_first and first_t is not None:
            ts, maxv = ts[:k + 1], maxv[:k + 1]
            break
    return CollisionReport(ts, first_t is None, first_t, first_pair, first_vol, maxv)
