"""Refining coarse design meshes to the resolution a strip width needs.

Geodesic distances, level sets and strip frames on a mesh are accurate to about an
edge length, so a strip should span several edges. A coarse export (an 8 × 8-quad
Rhino hypar, a form-found shell of a few hundred faces) is refined here by splitting
every triangle into four per round (``trimesh.remesh.subdivide``: the new vertices
are edge midpoints of the input faces) and lifting the new vertices onto the **osculating
jets** of the input (Cazals & Pouget 2003, the default curvature estimator): a point
at barycentric ``b`` of input face ``(i, j, k)`` goes to ``Σ b_m q_m``, where ``q_m``
is its projection onto the osculating quadric at corner ``m`` (Phong tessellation,
Boubekeur & Alexa 2008, with the jet's quadric in place of the tangent plane). The
input vertices stay; new boundary vertices are lifted like the others (onto the
surface, off the chords of the input's boundary polyline: its corners are kept).

Why not Loop subdivision (what this module did first): the Loop limit surface of an
*irregular* control mesh does not have the curvature of the surface the mesh samples
(measured on Delaunay meshes of random points on a cylinder, sphere and paraboloid,
refined 2× and 4×: binormal panels' K = −τ_g² off by 7-44 % of the panel's |K|max in
the median and by 0.3-2.8× at the worst interior ruling), and keeping the boundary on
the input polyline while the interior moved left a kink one refined ring wide (|K|
25-29× the scale near the boundary of a refined sphere). The jets are second-order
accurate on irregular meshes, so the lifted mesh keeps the design surface's curvature
(worst ruling within 8 % on the same meshes, ``tests/test_trust_kg.py``).

The refined mesh holds no more information about the design surface than its input,
so it adopts the input's degree-4 jet normals at its vertices
(:func:`fabkit.geometry.curvature.adopt_jet_normals`) for the frames of strip panels:
jets fitted to the refined vertices see the blend of the input's quadrics, not the
design surface (binormal panels on jittered cylinders and paraboloids, n = 9-13,
refined twice: worst ruling 14-33 % off −τ_g² with the refined mesh's own
degree-4 jets, within 7.4 % at n = 11-13 with the adopted normals,
``tests/test_trust_kg.py``).

How far the refined mesh moved from the input is measured (vertex to input-mesh
distance) and reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from fabkit.errors import GeometryError
from fabkit.geometry.curvature import adopt_jet_normals, jet_normal_spacing, jet_normals_at
from fabkit.geometry.surface import Surface

__all__ = ["Refinement", "lift_onto_jets", "refine_for_width"]


@dataclass(frozen=True)
class Refinement:
    """What :func:`refine_for_width` did.

    Attributes
    ----------
    rounds : int
        Subdivision rounds, each splitting every triangle into four (0: the mesh was
        fine enough).
    faces_before, faces_after : int
    edge_before, edge_after : float
        Mean edge length before and after (model units).
    moved_max : float
        Largest distance of a refined vertex from the input mesh (model units).
    edges_per_width : float
        Width / mean edge length after refinement.
    capped : bool
        The face limit stopped refinement before the asked resolution.
    """

    rounds: int
    faces_before: int
    faces_after: int
    edge_before: float
    edge_after: float
    moved_max: float
    edges_per_width: float
    capped: bool

    def line(self, name: str, units: str) -> str:
        """One plain line for the user."""
        if self.rounds == 0:
            return (f"{name}: {self.faces_before} faces, {self.edges_per_width:.1f} edges per "
                    "strip width; no refinement needed")
        cap = " (stopped by the face limit)" if self.capped else ""
        return (f"refined {name} for the strip width: {self.faces_before} → "
                f"{self.faces_after} faces by {self.rounds} round(s) of subdivision onto "
                f"the osculating jets{cap}, mean edge {self.edge_before:.3g} → "
                f"{self.edge_after:.3g} {units} "
                f"({self.edges_per_width:.1f} per width); the surface moved by at most "
                f"{self.moved_max:.3g} {units}, corners kept")

    def to_dict(self) -> dict[str, float | int | bool]:
        return {"rounds": self.rounds, "faces_before": self.faces_before,
                "faces_after": self.faces_after, "edge_before": self.edge_before,
                "edge_after": self.edge_after, "moved_max": self.moved_max,
                "edges_per_width": self.edges_per_width, "capped": self.capped}


def refine_for_width(surface: Surface, width: float, *, edges_per_width: float = 3.0,
                     max_faces: int = 200_000) -> tuple[Surface, Refinement]:
    """Subdivide ``surface`` onto its osculating jets until ``width`` spans
    ``edges_per_width`` mean edges (see the module notes).

    Parameters
    ----------
    surface : Surface
    width : float
        Strip width, model units, > 0.
    edges_per_width : float
        Asked mesh edges across one strip width (default 3; evolution warns below 2).
    max_faces : int
        Never refine past this many faces (each round multiplies them by 4).

    Returns
    -------
    surface : Surface
        The refined surface (the input itself when fine enough), same units and name.
    refinement : Refinement

    Raises
    ------
    GeometryError
        the mesh could not be subdivided (the message says why).
    """
    h0 = float(surface.mean_edge_length)
    n0 = surface.n_faces
    need = h0 * edges_per_width / width
    rounds = max(0, math.ceil(math.log2(need))) if need > 1.0 else 0
    capped = False
    while rounds > 0 and n0 * 4 ** rounds > max_faces:
        rounds -= 1
        capped = True
    if rounds == 0:
        return surface, Refinement(0, n0, n0, h0, h0, 0.0, width / h0, capped)
    from trimesh.remesh import subdivide
    V = np.ascontiguousarray(surface.vertices, dtype=np.float64)
    F = np.ascontiguousarray(surface.faces, dtype=np.int64)
    try:
        Vu, Fu = V, F
        for _ in range(rounds):
            Vu, Fu = subdivide(Vu, Fu)
    except Exception as exc:  # a mesh trimesh cannot split
        raise GeometryError(f"could not refine {surface.name} by subdivision ({exc}); "
                            "refine or remesh it in the modeller, or give a wider strip"
                            ) from None
    Vu = np.asarray(Vu, dtype=np.float64)
    at = surface.locate(Vu)
    Vl = lift_onto_jets(surface, Vu, at)
    Fl = np.asarray(Fu)
    out = Surface(Vl, np.asarray(Fl), units=surface.units, name=surface.name)
    if out.n_vertices == len(Vl):  # no vertex dropped: the input's normals, interpolated
        adopt_jet_normals(out, jet_normals_at(surface, at.faces, at.barycentric),
                          jet_normal_spacing(surface))
    loc = surface.locate(out.vertices)
    moved = float(np.max(loc.distance)) if len(out.vertices) else 0.0
    h1 = float(out.mean_edge_length)
    return out, Refinement(rounds, n0, out.n_faces, h0, h1, moved, width / h1, capped)


def lift_onto_jets(surface: Surface, points: np.ndarray, at: Any = None) -> np.ndarray:
    """Points on the faces of ``surface`` lifted onto its osculating jets.

    A point at barycentric ``b`` of face ``(i, j, k)`` becomes ``Σ_m b_m q_m`` with
    ``q_m = p − ((p − v_m)·n_m) n_m − ½ (x_mᵀ S_m x_m) n_m``: its projection onto the
    tangent plane of corner ``m`` (``x_m`` the offset from ``v_m`` in that plane), lifted
    by the corner's osculating quadric (jet normal ``n_m``, shape tensor ``S_m``).
    Vertices of the mesh stay where they are; a point on an edge depends on that
    edge's two corners only, so the lifted mesh has no cracks. The lift of each
    quadric is capped at half the in-plane offset (a slope of 1/2), so a badly
    conditioned jet (a corner with few neighbours) cannot throw a point away.

    Parameters
    ----------
    surface : Surface
    points : (p, 3) float
        Points on the mesh (model units), e.g. the edge midpoints of an upsampled mesh.
    at : Location, optional
        ``surface.locate(points)`` when the caller has it.

    Returns
    -------
    (p, 3) float64
    """
    p = np.asarray(points, dtype=np.float64)
    loc = surface.locate(p) if at is None else at
    cv = surface.curvature(estimator="jet")
    corners = surface.faces[np.asarray(loc.faces)]                  # (p, 3)
    w = np.asarray(loc.barycentric, dtype=np.float64)               # (p, 3)
    q = np.asarray(loc.points, dtype=np.float64)
    vm = surface.vertices[corners]                                  # (p, 3, 3)
    nm = np.asarray(cv.normals)[corners]
    sm = np.asarray(cv.tensor)[corners]                             # (p, 3, 3, 3)
    d = q[:, None, :] - vm
    h = np.einsum("pmi,pmi->pm", d, nm)
    x = d - h[..., None] * nm
    lift = -0.5 * np.einsum("pmi,pmij,pmj->pm", x, sm, x)
    cap = 0.5 * np.linalg.norm(x, axis=2)
    lift = np.clip(np.nan_to_num(lift), -cap, cap)
    qm = q[:, None, :] - h[..., None] * nm + lift[..., None] * nm
    out = np.einsum("pm,pmi->pi", w, qm)
    good = np.all(np.isfinite(out), axis=1)
    return np.where(good[:, None], out, q)
