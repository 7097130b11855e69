"""What thick panels need from a design state (paper 2 §5; Tachi 2011), checked in the solver.

A design of rigid origami becomes two-layer thick panels of thickness ``t``: a fold line
may fold up to ``|ρ| ≤ π − δ`` (``δ`` the minimum angle), and on the valley side of
every fold line the layer is set back by ``t·cot(δ/2)``. So a design state must keep

* every fold angle within ``|ρ_e| ≤ π − δ`` (the fold-angle limit per crease),
* every facet large enough that the set-back layers keep area (the half-planes of
  the setbacks leave a non-empty polygon on both sides — the test the thickening
  applies, where it refuses "facet too small"),
* facets that do not cross each other locally (around the vertices and anywhere
  else: triangle-triangle tests of the posed facets).

:class:`ThickPanels` is given to :class:`fabkit.origami.DesignSolver` as a hard
constraint: a step that would leave this set is cut back (bisection on the step) to
the last state inside it, and :meth:`DesignSolver.run` stops there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Polygon

from fabkit.errors import InvalidInput

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.origami.crease import CreaseMesh

__all__ = ["ThickPanels", "thick_violations"]


@dataclass(frozen=True)
class ThickPanels:
    """Hard design constraint: the state must stay buildable as two-layer thick panels.

    Attributes
    ----------
    thickness : float
        Layer thickness ``t`` in model units (> 0).
    min_angle : float
        ``δ`` in radians, ``0 < δ < π``: folds up to ``π − δ``, setbacks ``t·cot(δ/2)``.
    collisions : bool
        Also refuse states whose facets cross.
    """

    thickness: float
    min_angle: float
    collisions: bool = True

    def __post_init__(self) -> None:
        if not (np.isfinite(self.thickness) and self.thickness > 0):
            raise InvalidInput(f"ThickPanels.thickness must be > 0 model units, got "
                               f"{self.thickness!r}")
        if not (np.isfinite(self.min_angle) and 0 < self.min_angle < np.pi):
            raise InvalidInput(f"ThickPanels.min_angle must be in (0, π) rad, got "
                               f"{self.min_angle!r}")

    @property
    def setback(self) -> float:
        """``t·cot(δ/2)``, model units."""
        return float(self.thickness / np.tan(0.5 * self.min_angle))


def _clip_area(p2: NDArray[np.float64], s: NDArray[np.float64]) -> float:
    """Area left of a CCW polygon after moving each side inwards by ``s[k]``."""
    shape = Polygon(p2)
    if not shape.is_valid or shape.area <= 0:
        return 0.0
    big = 10.0 * float(np.ptp(p2, axis=0).max() + 1.0)
    n = len(p2)
    for k in range(n):
        if s[k] <= 0:
            continue
        a, b = p2[k], p2[(k + 1) % n]
        d = (b - a) / np.linalg.norm(b - a)
        inward = np.array([-d[1], d[0]])
        o = a + inward * s[k]
        half = Polygon([o - d * big, o + d * big, o + d * big + inward * big,
                        o - d * big + inward * big])
        shape = shape.intersection(half)
        if shape.is_empty:
            return 0.0
    return float(shape.area)


def thick_violations(mesh: CreaseMesh, limits: ThickPanels) -> dict[str, list[int]]:
    """Ids breaking each thick-panel requirement in the reference state of ``mesh``.

    Returns
    -------
    dict
        ``"fold_angle"``: edges with ``|ρ| > π − δ``; ``"facet_size"``: facets whose
        set-back layer (either side) has no area left; ``"collision"``: a pair of
        crossing facets. Empty lists when the state is buildable.
    """
    from fabkit.origami.collider import _Collider
    rho = mesh.reference_fold_angles
    fold = mesh.fold_edges
    out: dict[str, list[int]] = {"fold_angle": [], "facet_size": [], "collision": []}
    lim = np.pi - limits.min_angle
    out["fold_angle"] = [int(e) for e in fold[np.abs(rho[fold]) > lim + 1e-12]]
    x = mesh.vertices_coords
    asg = mesh.edges_assignment
    s = limits.setback
    for fi, (f, fe) in enumerate(zip(mesh.faces_vertices, mesh.faces_edges)):
        p = x[f]
        nrm = np.sum(np.cross(p, np.roll(p, -1, axis=0)), axis=0)
        z = nrm / max(float(np.linalg.norm(nrm)), 1e-300)
        u = p[1] - p[0]
        u = u - z * (u @ z)
        u /= max(float(np.linalg.norm(u)), 1e-300)
        v = np.cross(z, u)
        p2 = np.column_stack([(p - p[0]) @ u, (p - p[0]) @ v])
        area = abs(float(Polygon(p2).area))
        letters = asg[fe]
        for closing in ("V", "M"):
            sb = np.where(letters == closing, s, 0.0)
            if not sb.any():
                continue
            if _clip_area(p2, sb) <= 1e-12 * area:
                out["facet_size"].append(fi)
                break
    if limits.collisions:
        hit = _Collider(mesh).first_collision(x)
        if hit is not None:
            out["collision"] = [int(hit[0]), int(hit[1])]
    return out
