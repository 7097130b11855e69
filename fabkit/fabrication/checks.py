"""Correctness guards on output: check every part before anything is written.

A run calls :func:`check_sheets` on the laid-out flat parts before the cut files
and :func:`check_solids` on the thick parts before STEP / mesh export. Each guard
raises naming the part (``ids`` on the exception) instead of letting a bad cut
file or an open solid reach the workshop.

Examples
--------
>>> import numpy as np
>>> from fabkit.fabrication.flat_parts import FlatPanel, Sheet
>>> p = FlatPanel(np.array([[10., 10.], [60., 10.], [60., 40.], [10., 40.]]), id="P1")
>>> check_sheets([Sheet(100.0, 100.0, [p], margin=5.0)])
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fabkit.errors import GeometryError, InvalidInput, NotAdmissible
from fabkit.fabrication.flat_parts import FlatPanel, Sheet

__all__ = ["check_flat_part", "check_mesh_solid", "check_sheets", "check_solids", "check_strain"]


def _ring_problem(ring: NDArray[np.float64], what: str, tol: float) -> str | None:
    """Why ``ring`` is not a usable closed cut contour (None when it is)."""
    import shapely
    from shapely.geometry import LinearRing, Polygon

    r = np.asarray(ring, dtype=np.float64)
    if r.ndim != 2 or r.shape[1] != 2:
        return f"{what} must be an (n, 2) array of points, got shape {r.shape}"
    if not np.isfinite(r).all():
        return f"{what} has non-finite coordinates"
    if len(r) >= 2 and np.allclose(r[0], r[-1], atol=tol, rtol=0.0):
        r = r[:-1]  # written closed: the contour is closed by the repeat
    if len(r) < 3:
        return f"{what} has {len(r)} distinct points; a closed contour needs at least 3"
    c = r - r.mean(axis=0)
    sv = np.linalg.svd(c, compute_uv=False)
    if sv[-1] <= tol * max(sv[0], tol):
        return f"{what} encloses no area (degenerate contour: all points on one line)"
    if not LinearRing(r).is_simple:
        reason = shapely.is_valid_reason(Polygon(r))
        return f"{what} intersects itself ({reason})"
    if abs(Polygon(r).area) <= tol * max(Polygon(r).length, tol):
        return f"{what} encloses no area (degenerate contour)"
    return None


def check_flat_part(panel: FlatPanel, tol: float = 1e-9) -> None:
    """Check one flat part: closed simple outline, simple holes inside it, valid polygon.

    Parameters
    ----------
    panel : FlatPanel
    tol : float
        Length tolerance (model units) for closing points and zero areas.

    Raises
    ------
    GeometryError
        Naming the part and what is wrong (open / degenerate / self-intersecting
        outline, a hole crossing the outline or another hole).
    """
    import shapely
    from shapely.geometry import Polygon

    pid = panel.id
    why = _ring_problem(panel.outline, f"outline of part {pid}", tol)
    if why:
        raise GeometryError(f"{why}; the cut file would not be a closed contour — fix or "
                            "drop the part", ids=[pid], kind="panels")
    for k, h in enumerate(panel.holes):
        why = _ring_problem(h, f"hole {k} of part {pid}", tol)
        if why:
            raise GeometryError(f"{why}; fix or drop the hole", ids=[pid], kind="panels")
    poly = Polygon(panel.outline, list(panel.holes))
    if not poly.is_valid:
        raise GeometryError(f"part {pid} is not a valid polygon ({shapely.is_valid_reason(poly)})"
                            "; holes must lie inside the outline and apart from each other",
                            ids=[pid], kind="panels")


def check_strain(panels: Iterable[FlatPanel], limit: float, *, override: bool = False) -> None:
    """Every part's development strain within ``limit`` unless the user overrides.

    Parameters
    ----------
    panels : iterable of FlatPanel
    limit : float
        Admissible strain (dimensionless, > 0), e.g. the material's yield strain.
    override : bool
        The user's explicit ``allow_inadmissible``: skip the check.

    Raises
    ------
    NotAdmissible
        Naming every part over the limit, worst first.
    """
    if not (np.isfinite(limit) and limit > 0):
        raise InvalidInput(f"strain limit must be a finite number > 0, got {limit!r}")
    if override:
        return
    over = sorted(((p.max_strain, p.id) for p in panels
                   if not (np.isfinite(p.max_strain) and p.max_strain <= limit)),
                  key=lambda t: -t[0] if np.isfinite(t[0]) else -np.inf)
    if over:
        parts = ", ".join(f"{pid} ({s:.3g})" for s, pid in over[:10])
        more = f" and {len(over) - 10} more" if len(over) > 10 else ""
        raise NotAdmissible(f"strain over the admissible {limit:.3g} in part(s) {parts}{more}; "
                            "use a narrower width or a more flexible material, or allow "
                            "inadmissible panels explicitly", ids=[pid for _, pid in over],
                            kind="panels")


def check_sheets(sheets: Sequence[Sheet], spacing: float = 0.0, tol: float = 1e-6) -> None:
    """Check laid-out sheets before the cut files are written.

    Every part is a valid closed polygon without self-intersection
    (:func:`check_flat_part`), ids are unique across the run, every part lies inside
    its sheet's margin and no two parts overlap or come closer than ``spacing``
    (:func:`fabkit.fabrication.layout.verify_layout`).

    Parameters
    ----------
    sheets : sequence of Sheet
    spacing : float
        Smallest gap between parts (model units, >= 0).
    tol : float
        Length tolerance (model units).

    Raises
    ------
    GeometryError
        Naming the part (``ids``) that is open, self-intersecting, degenerate, off
        its sheet or overlapping another.
    InvalidInput
        On a bad ``spacing`` / sheet size.
    """
    from fabkit.fabrication.layout import verify_layout

    if not (np.isfinite(spacing) and spacing >= 0):
        raise InvalidInput(f"spacing must be a finite number >= 0, got {spacing!r}")
    seen: dict[str, int] = {}
    for s in sheets:
        if not (np.isfinite(s.width) and np.isfinite(s.height) and s.width > 0
                and s.height > 0):
            raise InvalidInput(f"sheet {s.index} must have a finite size > 0, got "
                               f"{s.width!r} x {s.height!r}")
        for p in s.parts:
            check_flat_part(p, tol=min(tol, 1e-9 * max(s.width, s.height)))
            if p.id in seen:
                raise GeometryError(f"part id {p.id} is used twice (sheets {seen[p.id]} and "
                                    f"{s.index}); labels and reports would be ambiguous",
                                    ids=[p.id], kind="panels")
            seen[p.id] = s.index
    verify_layout(list(sheets), spacing=spacing, tol=tol)


def _as_mesh(m: Any) -> Any:
    import trimesh
    if isinstance(m, trimesh.Trimesh):
        return m
    if hasattr(m, "to_trimesh"):
        return m.to_trimesh()
    if isinstance(m, tuple) and len(m) == 2:
        return trimesh.Trimesh(np.asarray(m[0], float), np.asarray(m[1], np.int64),
                               process=False)
    raise InvalidInput(f"a solid must be a trimesh.Trimesh, an object with .to_trimesh() or "
                       f"(vertices, faces), got {type(m).__name__}")


def check_mesh_solid(mesh: Any, pid: str | int, tol: float = 1e-9) -> float:
    """Check one solid; return its volume (model units³).

    Closed (watertight: every edge shared by exactly two faces), consistently
    oriented (each shared edge traversed in opposite directions), finite, outward
    (positive signed volume) and not degenerate.

    Raises
    ------
    GeometryError
        Naming the part and the failed property.
    """
    m = _as_mesh(mesh)
    v = np.asarray(m.vertices, dtype=np.float64)
    f = np.asarray(m.faces, dtype=np.int64)
    if len(f) < 4 or not np.isfinite(v).all():
        raise GeometryError(f"solid {pid} has {len(f)} faces or non-finite vertices; not a "
                            "closed solid", ids=[pid], kind="solids")
    # weld coincident vertices (exporters write per-face copies) before the topology test
    import trimesh
    w = trimesh.Trimesh(v, f, process=False)
    w.merge_vertices(digits_vertex=max(0, int(-np.log10(max(tol * m.scale, 1e-300)))))
    if not w.is_watertight:
        e = w.edges_sorted
        _, cnt = np.unique(e, axis=0, return_counts=True)
        raise GeometryError(f"solid {pid} is not closed: {int((cnt != 2).sum())} edge(s) not "
                            "shared by exactly two faces, so it has no inside (a solid file "
                            "of it would be an open shell)",
                            ids=[pid], kind="solids")
    if not w.is_winding_consistent:
        raise GeometryError(f"solid {pid} has inconsistently oriented faces (some normals "
                            "point in, some out); fix the face winding", ids=[pid], kind="solids")
    vol = float(w.volume)
    scale = float(w.scale)
    if not np.isfinite(vol) or vol <= tol * scale ** 3:
        raise GeometryError(f"solid {pid} has volume {vol:.6g} (must be > 0 with outward "
                            "normals); its faces are inside out or it is flat",
                            ids=[pid], kind="solids")
    return vol


def check_solids(meshes: Mapping[str, Any] | Sequence[Any], tol: float = 1e-9
                 ) -> dict[str | int, float]:
    """Check every solid before STEP / mesh export; return volumes by part id.

    Parameters
    ----------
    meshes : mapping id -> mesh, or sequence of meshes
        Each a ``trimesh.Trimesh``, an object with ``.to_trimesh()`` (a thick
        strip) or ``(vertices, faces)``. A sequence names parts by their
        ``.id`` / ``metadata['name']`` when present, else by position.
    tol : float
        Relative tolerance for welding and zero volume.

    Raises
    ------
    GeometryError
        Naming the first part that is open, inconsistently oriented, inside out
        or degenerate (see :func:`check_mesh_solid`).
    """
    if isinstance(meshes, Mapping):
        items = list(meshes.items())
    else:
        items = []
        for i, m in enumerate(meshes):
            pid = getattr(m, "id", None)
            if pid is None:
                pid = (getattr(m, "metadata", None) or {}).get("name", i)
            items.append((pid, m))
    return {pid: check_mesh_solid(m, pid, tol=tol) for pid, m in items}
