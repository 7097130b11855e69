"""Where a developable panel sits relative to the design surface: tangent along its
guiding curve (paper 1, Fig. 9), or offset along its own normals so that it cuts Φ
(secant), halving the largest distance between panel and surface.

A ruling tangent to Φ at the curve leaves Φ by κ_n(r)·v²/2 at distance v
(``benchmarks/bench_tangent.py`` ``where:``): on a band of given width no panel whose
rulings touch Φ does better, and that is the deviation a tangent developable keeps on
doubly curved surfaces. Offsetting a developable by a constant distance along its normals
gives a developable again (the normal is constant along each ruling, the offset rulings
are parallel to the old ones), so shifting the panel by the midpoint of its signed
distances to Φ spreads the deviation evenly to both sides: at most half the span of
those distances, with |K| unchanged."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from fabkit._util.arrays import dot as _dot
from fabkit._util.arrays import unit as _unit
from fabkit.strips.evaluation import _distances
from fabkit.strips.strip import ACROSS, Strip

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.geometry.surface import Surface

__all__ = ["PLACEMENTS", "developable_normals", "offset_vectors", "secant_offset"]

#: Placements of :func:`fabkit.strips.tangent_developable` (``placement=``).
PLACEMENTS = ("tangent", "secant", "fit")


def developable_normals(center: NDArray[np.float64], rulings: NDArray[np.float64],
                        like: NDArray[np.float64]) -> NDArray[np.float64]:
    """(k − 1, 3) unit normals of the quads between consecutive rulings of the ruled
    surface ``center + v·rulings`` (planar for a developable), on the side of ``like``
    (the surface normals at the rulings)."""
    c = np.asarray(center, dtype=np.float64)
    r = np.asarray(rulings, dtype=np.float64)
    m = _unit(np.cross(np.diff(c, axis=0), r[:-1] + r[1:]))
    ref = np.asarray(like, dtype=np.float64)
    return np.where((_dot(m, ref[:-1] + ref[1:]) < 0)[:, None], -m, m)


def offset_vectors(center: NDArray[np.float64], rulings: NDArray[np.float64],
                   like: NDArray[np.float64], distance: float) -> NDArray[np.float64]:
    """(k, 3) displacements of the rulings that offset every quad's plane by
    ``distance`` (the face offset of a strip of planar quads: ruling i moves to where the
    offset planes of its two quads meet, ``d·(n₋ + n₊)/(1 + n₋·n₊)``; the end rulings
    along their one quad's normal). The moved rulings are parallel to the old ones and
    each quad stays in its (offset) plane, so a developable stays developable."""
    k = len(center)
    if k < 2:
        return np.zeros((k, 3))
    n = developable_normals(center, rulings, like)
    w = np.empty((k, 3))
    w[0], w[-1] = n[0], n[-1]
    if k > 2:
        a, b = n[:-1], n[1:]
        w[1:-1] = (a + b) / np.maximum(1.0 + _dot(a, b), 1e-3)[:, None]
    return float(distance) * w


def secant_offset(surface: Surface, strip: Strip, normals: NDArray[np.float64]) -> float:
    """The distance along ``normals`` (per ruling: the surface normals at the curve) that
    centres the panel's signed distances to Φ: ``−(max + min)/2`` over the panel's
    sample points (rulings sampled across, as the deviation is measured), points
    overhanging Φ's boundary left out. 0 for a panel with no point over Φ."""
    d, over, _, off = _distances(surface, strip)
    m = np.repeat(np.asarray(normals, dtype=np.float64), len(ACROSS), axis=0)
    sd = _dot(off, m)
    sd = np.where(np.abs(sd) > 0, np.sign(sd), 1.0) * d       # signed, the distance's size
    inner = sd[~over]
    if not inner.size:
        return 0.0
    return float(-(inner.max() + inner.min()) / 2)
