"""The :class:`Pattern` value: the curves of a geodesic pattern with their metrics, a
frozen value that saves to and loads from JSON keeping face ids and barycentrics.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fabkit._util.arrays import check_indices, check_positive
from fabkit._util.arrays import frozen as _ro
from fabkit._util.fileio import write_json
from fabkit._util.jsonable import to_jsonable as _jsonable
from fabkit.errors import InvalidInput
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.surface import Surface

__all__ = ["Pattern"]

FORMAT = "fabkit.pattern/1"
# ============================================================================ the value


def check_width(surface: Any, width: Any, *, fits: bool = True) -> float:
    """The pattern methods' common arguments: ``surface`` a fabkit Surface, ``width`` > 0
    in its units and, with ``fits``, smaller than its bounding-box diagonal."""
    if not isinstance(surface, Surface):
        raise InvalidInput(f"surface must be a fabkit Surface, got {type(surface).__name__}")
    w = check_positive(width, "width", surface.units)
    if fits and w >= surface.diagonal:
        raise InvalidInput(f"width must be smaller than the surface (bounding-box diagonal "
                           f"{surface.diagonal:.6g} {surface.units}), got {width!r}")
    return w


def check_tolerance(tolerance: Any) -> float:
    """A width tolerance, relative to the width: in (0, 1)."""
    tau = check_positive(tolerance, "tolerance")
    if tau >= 1.0:
        raise InvalidInput(f"tolerance is relative to the width and must be in (0, 1), got "
                           f"{tolerance!r} (0.07 = ±7%)")
    return tau


def _fingerprint(surface: Surface) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(surface.vertices).tobytes())
    h.update(np.ascontiguousarray(surface.faces).tobytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True, eq=False)
class Pattern:
    """A pattern of (piecewise) geodesic curves on a surface, ordered across it.

    Attributes
    ----------
    curves : tuple of SurfaceCurve
        Ordered across the surface; all run the same way; each has ``breakpoints``.
    params : dict
        Method and parameters (``method``, ``width`` or ``spacing``, ``tolerance``, ...).
    metrics : dict
        See :func:`pattern_metrics` (JSON-ready).
    neighbour_widths : tuple of (k_i, 2) float64 arrays
        For every sample of curve ``i`` the geodesic distance to curve ``i - 1`` and to
        curve ``i + 1`` (NaN where there is no neighbour, or the nearest neighbour
        point is a free end of it).
    breakpoint_paths : tuple of (p, 3) float64 arrays
        Polylines joining corresponding breakpoints of successive curves.
    units : str
    surface_id : str
        Fingerprint of the surface the pattern was computed on.
    """

    curves: tuple[SurfaceCurve, ...]
    params: dict[str, Any]
    metrics: dict[str, Any]
    neighbour_widths: tuple[NDArray[np.float64], ...] = ()
    breakpoint_paths: tuple[NDArray[np.float64], ...] = ()
    units: str = "mm"
    surface_id: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "curves", tuple(self.curves))
        object.__setattr__(self, "neighbour_widths",
                           tuple(_ro(w).reshape(-1, 2) for w in self.neighbour_widths))
        object.__setattr__(self, "breakpoint_paths",
                           tuple(_ro(p).reshape(-1, 3) for p in self.breakpoint_paths))

    def __len__(self) -> int:
        return len(self.curves)

    def nearest_widths(self, i: int) -> NDArray[np.float64]:
        """(k_i,) distance from each sample of curve ``i`` to its nearest neighbour curve."""
        w = self.neighbour_widths[i]
        out = np.full(len(w), np.nan)
        ok = ~np.all(np.isnan(w), axis=1)
        out[ok] = np.nanmin(w[ok], axis=1)
        return out

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (face ids, barycentrics, xyz, frames, metrics)."""
        return {
            "format": FORMAT, "units": self.units, "surface_id": self.surface_id,
            "params": _jsonable(self.params), "metrics": _jsonable(self.metrics),
            "curves": [{
                "faces": c.faces.tolist(), "barycentric": c.barycentric.tolist(),
                "points": c.points.tolist(), "tangents": c.tangents.tolist(),
                "normals": c.normals.tolist(), "breakpoints": c.breakpoints.tolist(),
                "hit_boundary": bool(c.hit_boundary), "meta": _jsonable(c.meta),
            } for c in self.curves],
            "neighbour_widths": [_nan_to_none(w) for w in self.neighbour_widths],
            "breakpoint_paths": [p.tolist() for p in self.breakpoint_paths],
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the pattern as JSON (atomically); returns the path."""
        return write_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | os.PathLike[str], surface: Surface | None = None) -> Pattern:
        """Read a pattern saved by :meth:`save` and check it against ``surface``.

        Without a surface the face ids are only checked to be non-negative integers.

        Raises
        ------
        InvalidInput
            Missing or malformed file, face ids outside the surface, or points that do
            not sit where their face ids and barycentrics put them on ``surface``.
        """
        p = Path(path)
        if not p.is_file():
            raise InvalidInput(f"pattern file {str(p)!r} does not exist")
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InvalidInput(f"pattern file {str(p)!r} is not valid JSON: {exc}") from None
        return cls.from_dict(data, surface, source=f"pattern file {str(p)!r}")

    @classmethod
    def from_dict(cls, data: Any, surface: Surface | None = None, *,
                  source: str = "pattern data") -> Pattern:
        """Rebuild a pattern from :meth:`to_dict` output, with the same checks as
        :meth:`load` (``source`` names the data in error messages)."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise InvalidInput(f"{source} is not a {FORMAT} file")
        if surface is not None and data.get("units") != surface.units:
            raise InvalidInput(f"{source} is in {data.get('units')!r}, the "
                               f"surface in {surface.units!r}; load it with a surface in "
                               "the same units")
        try:
            return cls._from_dict(data, surface, source)
        except InvalidInput:
            raise
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise InvalidInput(f"{source} is malformed: "
                               f"{type(exc).__name__}: {exc}") from None

    @classmethod
    def _from_dict(cls, data: dict[str, Any], surface: Surface | None, source: str) -> Pattern:
        curves = []
        try:
            raw_curves = list(data["curves"])
        except (KeyError, TypeError):
            raise InvalidInput(f"{source} has no curves list") from None
        for i, c in enumerate(raw_curves):
            n_faces = surface.n_faces if surface is not None else np.iinfo(np.int64).max
            faces = check_indices(np.asarray(c["faces"], dtype=np.int64), n_faces,
                                  f"curve {i} faces", "faces of the surface")
            bary = np.asarray(c["barycentric"], dtype=np.float64).reshape(-1, 3)
            pts = np.asarray(c["points"], dtype=np.float64).reshape(-1, 3)
            if surface is None:
                dev = np.zeros(0)
            else:
                dev = np.linalg.norm(surface.point_at(faces, bary) - pts, axis=1)
            if len(dev) and surface is not None and dev.max() > 1e-6 * surface.diagonal:
                raise InvalidInput(
                    f"{source}: curve {i} does not lie on this surface "
                    f"(points up to {dev.max():.6g} {surface.units} from where their faces "
                    "put them); load it with the surface it was computed on", ids=[i])
            curves.append(SurfaceCurve(pts, faces, bary, c["tangents"], c["normals"],
                                       bool(c["hit_boundary"]), c["breakpoints"],
                                       dict(c["meta"])))
        nw = tuple(np.array([[np.nan if x is None else x for x in row] for row in w],
                            dtype=np.float64).reshape(-1, 2) for w in data["neighbour_widths"])
        return cls(tuple(curves), dict(data["params"]), dict(data["metrics"]), nw,
                   tuple(np.asarray(b, dtype=np.float64).reshape(-1, 3)
                         for b in data["breakpoint_paths"]),
                   data["units"], data.get("surface_id", ""))


def _nan_to_none(w: NDArray[np.float64]) -> list[list[float | None]]:
    return [[None if not np.isfinite(v) else float(v) for v in row] for row in w]


