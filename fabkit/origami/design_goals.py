"""Goals and hard constraints of the freeform design (paper 2, §3) and its result.

Soft goals (:class:`Drag`, :class:`TargetSurface`) drive the Euler steps of
:meth:`fabkit.origami.design.DesignSolver.run`; hard constraints (:class:`Pin`,
:class:`OnPlane`, :class:`RigidBars`, :class:`~fabkit.origami.thick_limits.ThickPanels`)
are kept through every step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fabkit.origami.thick_limits import ThickPanels

__all__ = ["Constraint", "DesignResult", "Drag", "Goal", "OnPlane", "Pin", "RigidBars",
           "TargetSurface"]


@dataclass(frozen=True)
class Pin:
    """Hard constraint: these vertices do not move (their columns leave the system)."""

    vertices: Sequence[int] | NDArray[np.int64]


@dataclass(frozen=True)
class OnPlane:
    """Hard constraint: these vertices stay on the plane through ``point`` with ``normal``."""

    vertices: Sequence[int] | NDArray[np.int64]
    point: Sequence[float] | NDArray[np.float64]
    normal: Sequence[float] | NDArray[np.float64]


@dataclass(frozen=True)
class RigidBars:
    """Hard constraint: bar lengths ``|x_i − x_j|`` kept at ``lengths`` (rigid bar model).

    ``lengths=None`` takes the lengths at the solver's start state.
    """

    pairs: Sequence[Sequence[int]] | NDArray[np.int64]
    lengths: Sequence[float] | NDArray[np.float64] | None = None


@dataclass(frozen=True)
class Drag:
    """Goal: move ``vertex`` by ``delta`` (model units) over the whole run.

    ``follow=True`` (default): each Euler step is the smallest valid tangent move
    (in the range of ``I − J⁺J``) that displaces the vertex by its share of
    ``delta`` — the vertex follows the cursor as far as the mechanism allows.
    ``follow=False``: ``delta`` only enters ``Δx0`` and is projected (Eq. 9), so
    the vertex moves by the projected part.
    """

    vertex: int
    delta: Sequence[float] | NDArray[np.float64]
    follow: bool = True


@dataclass(frozen=True)
class TargetSurface:
    """Soft goal: pull ``vertices`` (all if None) towards their closest points on ``surface``.

    ``surface`` is anything with ``locate(points) -> Location`` (a :class:`fabkit.Surface`).
    """

    surface: Any
    vertices: Sequence[int] | NDArray[np.int64] | None = None
    weight: float = 1.0


Goal = Drag | TargetSurface
Constraint = Pin | OnPlane | RigidBars | ThickPanels


@dataclass(frozen=True)
class DesignResult:
    """Outcome of :meth:`DesignSolver.run`.

    Attributes
    ----------
    X : (n, 3) float64
        Final designed state (read-only).
    residual : float
        ``|c(X)|∞`` at the end (radians / relative length).
    history : list of dict
        Per Euler step: ``residual``, ``newton`` iterations, ``step`` (max vertex move),
        ``goal`` (remaining goal distance, model units).
    factorizations : int
        Sparse factorisations of ``J Jᵀ`` done in the run.
    limit : str
        The thick-panel limit (:class:`ThickPanels`) that stopped the run early, or "".
    """

    X: NDArray[np.float64]
    residual: float
    history: list[dict[str, float]]
    factorizations: int
    limit: str = ""

