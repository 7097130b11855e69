"""Thick panels for rigid origami (paper 2, §5; Tachi 2011).

Two methods:

``"two-layer"`` (paper 2, §5, Fig. 11)
    Every facet becomes two layers of constant thickness ``t`` whose contact plane
    is the ideal surface. For a folding range 0 ≤ |ρ| ≤ π − δ of a fold line, the
    layer on the *valley side* of that fold line has its boundary moved back from
    the fold line by ``t·cot(δ/2)``; the mountain-side layer stays on the fold
    line. Hinge axes lie on the fold lines in the contact plane (membrane / cloth
    hinge). Two valley-side layers first touch exactly when |ρ| = π − δ.

``"tapered"`` (Tachi 2011, "Rigid-foldable thick origami")
    One panel of thickness ``t`` per facet centred on the ideal surface, hinges on
    the original fold lines; on the closing side of each fold line the panel is
    trimmed by the plane through the fold line that bisects the dihedral at the
    largest fold angle ``π − δ``. Panels touch along those planes at |ρ| = π − δ.

Geometry stays numpy / trimesh here; B-rep conversion belongs to
:mod:`fabkit.exporters`.

The crease mesh is used through a small interface: ``vertices`` (n, 3) developed
coordinates, ``faces`` (polygons as vertex index lists), ``edges`` (e, 2),
``assignment`` (e,) FOLD letters, ``fold_angles(t)`` (e,) signed radians (valley
positive) and ``fold(t)`` (n, 3).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
import trimesh
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import Polygon

from fabkit._util.arrays import check_positive, longest_run
from fabkit.errors import GeometryError, InvalidInput
from fabkit.fabrication.flat_parts import FlatPanel

__all__ = ["Layer", "ThickOrigami", "thicken"]

METHODS = ("two-layer", "tapered")
FOLD_LETTERS = ("M", "V")


@dataclass(frozen=True, eq=False)
class Layer:
    """One solid panel of a thick origami: a facet's layer in its facet frame.

    Attributes
    ----------
    facet : int
        Facet (face) index of the crease mesh.
    side : int
        +1 for the layer on the front (+normal) side, −1 for the back; 0 for a
        centred tapered panel.
    name : str
        Part name, e.g. ``F3+`` / ``F3-`` / ``F3``.
    outline : (p, 2) float64
        The layer's footprint in the facet frame on the contact plane (for
        two-layer panels: the cut outline; for tapered ones: the contact-plane
        section).
    local_mesh : trimesh.Trimesh
        Closed solid in the facet frame (x, y in the facet plane, z along its normal).
    setbacks : (k,) float64
        Setback of the layer boundary from each edge of the facet polygon.
    """

    facet: int
    side: int
    name: str
    outline: NDArray[np.float64]
    local_mesh: trimesh.Trimesh
    setbacks: NDArray[np.float64]
    hinges: list[NDArray[np.float64]] = field(default_factory=list)

    @property
    def volume(self) -> float:
        return float(self.local_mesh.volume)


def _facet_frames(v: NDArray[np.float64], faces: list[NDArray[np.int64]]
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Origin (f, 3) and rotation (f, 3, 3) (columns x, y, z=normal) per facet."""
    origins = np.empty((len(faces), 3))
    rots = np.empty((len(faces), 3, 3))
    for i, f in enumerate(faces):
        p = v[f]
        n = np.zeros(3)
        for a, b in zip(p, np.roll(p, -1, axis=0)):  # Newell's normal
            n += np.cross(a, b)
        nn = np.linalg.norm(n)
        if nn == 0:
            raise GeometryError(f"facet {i} has zero area in the developed state", ids=[i],
                                kind="faces")
        z = n / nn
        x = p[1] - p[0]
        x -= z * (x @ z)
        x /= np.linalg.norm(x)
        origins[i] = p[0]
        rots[i] = np.stack([x, np.cross(z, x), z], axis=1)
    return origins, rots


def _kabsch(a: NDArray[np.float64], b: NDArray[np.float64]
            ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rotation R and translation c with R·a + c ≈ b (rigid, det R = +1)."""
    ca, cb = a.mean(0), b.mean(0)
    h = (a - ca).T @ (b - cb)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return r, cb - r @ ca


def _clip(poly2d: NDArray[np.float64], setbacks: NDArray[np.float64]) -> Polygon:
    """Move each edge of a CCW polygon inwards by its setback (half-plane clipping)."""
    shape = Polygon(poly2d)
    if not shape.is_valid or shape.area <= 0:
        return Polygon()
    big = 10.0 * float(np.ptp(poly2d, axis=0).max() + 1.0)
    n = len(poly2d)
    for k in range(n):
        s = setbacks[k]
        if s <= 0:
            continue
        a, b = poly2d[k], poly2d[(k + 1) % n]
        d = (b - a) / np.linalg.norm(b - a)
        inward = np.array([-d[1], d[0]])  # left of a CCW edge is inside
        o = a + inward * s
        half = Polygon([o - d * big, o + d * big, o + d * big + inward * big,
                        o - d * big + inward * big])
        shape = shape.intersection(half)
        if shape.is_empty:
            return Polygon()
    if not isinstance(shape, Polygon):
        return Polygon()
    return shape


def _convex_tapered(p2: NDArray[np.float64], letters: list[str], k: NDArray[np.float64],
                    t: float) -> trimesh.Trimesh:
    """Tapered panel of a convex facet as the intersection of its half-spaces (float64).

    Half-spaces: the slab ``|z| ≤ t/2``, the facet's sides, and for each fold edge the
    bevel plane through the edge line (at z = 0) that bisects the closing dihedral
    (``inward·(x − a) − zs·k·z ≥ 0``). Each face of the hull lies exactly on one plane.
    """
    from scipy.spatial import ConvexHull, HalfspaceIntersection
    rows = [[0.0, 0.0, -1.0, -0.5 * t], [0.0, 0.0, 1.0, -0.5 * t]]
    n = len(p2)
    for j in range(n):
        a, b = p2[j], p2[(j + 1) % n]
        d = (b - a) / np.linalg.norm(b - a)
        inward = np.array([-d[1], d[0]])
        rows.append([-inward[0], -inward[1], 0.0, float(inward @ a)])
        if letters[j] in FOLD_LETTERS:
            zs = 1.0 if letters[j] == "V" else -1.0
            rows.append([-inward[0], -inward[1], zs * float(k[j]), float(inward @ a)])
    hs = np.asarray(rows)
    hs[:, :4] /= np.linalg.norm(hs[:, :3], axis=1)[:, None]
    inside = np.r_[Polygon(p2).centroid.coords[0], 0.0]
    pts = HalfspaceIntersection(hs, inside).intersections
    # several planes through one corner give repeated points: weld them
    scale = float(np.ptp(pts, axis=0).max())
    key = np.round(pts / (1e-9 * scale)).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    pts = pts[np.sort(first)]
    hull = ConvexHull(pts)
    mesh = trimesh.Trimesh(pts, hull.simplices, process=True)
    mesh.fix_normals()
    return mesh


class ThickOrigami:
    """Thick panels of a crease mesh; see :func:`thicken`.

    Attributes
    ----------
    layers : list of Layer
        Two per facet (two-layer method) or one per facet (tapered).
    thickness : float
    delta : (e,) float64
        Per-edge δ: the folding range of edge e is |ρ_e| ≤ π − δ_e.
    """

    def __init__(self, crease: Any, thickness: float, delta: NDArray[np.float64],
                 method: str) -> None:
        self.crease = crease
        self.thickness = thickness
        self.delta = delta
        self.method = method
        self._v0 = np.asarray(crease.vertices, dtype=np.float64)
        if self._v0.shape[1] == 2:
            self._v0 = np.column_stack([self._v0, np.zeros(len(self._v0))])
        self._faces = [np.asarray(f, dtype=np.int64) for f in crease.faces]
        self._faces = [f[f >= 0] for f in self._faces]  # padded arrays use -1
        edges = np.asarray(crease.edges, dtype=np.int64)
        assign = [str(a).upper() for a in crease.assignment]
        self._edge_index = {(int(min(a, b)), int(max(a, b))): i for i, (a, b) in enumerate(edges)}
        self._assign = assign
        self.origins, self.rotations = _facet_frames(self._v0, self._faces)
        self.layers = self._build()

    # -------------------------------------------------------------- construction
    def _edge_of(self, a: int, b: int) -> int:
        return self._edge_index.get((min(a, b), max(a, b)), -1)

    def _local2d(self, fi: int) -> NDArray[np.float64]:
        p = (self._v0[self._faces[fi]] - self.origins[fi]) @ self.rotations[fi]
        return np.ascontiguousarray(p[:, :2])

    def _build(self) -> list[Layer]:
        t = self.thickness
        layers: list[Layer] = []
        for fi, f in enumerate(self._faces):
            p2 = self._local2d(fi)
            ring = np.roll(f, -1)
            eids = np.array([self._edge_of(int(a), int(b)) for a, b in zip(f, ring)])
            letters = [self._assign[e] if e >= 0 else "B" for e in eids]
            dl = np.array([self.delta[e] if e >= 0 else np.pi for e in eids])
            if self.method == "two-layer":
                for side in (+1, -1):
                    closing = "V" if side > 0 else "M"
                    s = np.where([c == closing for c in letters], t / np.tan(dl / 2), 0.0)
                    layers.append(self._prism(fi, p2, s, side, letters))
            else:
                layers.append(self._tapered(fi, p2, letters, dl))
        return layers

    def _hinges(self, p2: NDArray[np.float64], letters: list[str]) -> list[NDArray[np.float64]]:
        n = len(p2)
        return [np.array([p2[k], p2[(k + 1) % n]]) for k in range(n) if letters[k] in FOLD_LETTERS]

    def _too_small(self, fi: int, p2: NDArray[np.float64], per_t: NDArray[np.float64]) -> None:
        # setbacks scale linearly with t: find the largest t whose clipped polygon is non-empty
        lo, hi = 0.0, self.thickness
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            if _clip(p2, per_t * mid).area > 1e-12 * Polygon(p2).area:
                lo = mid
            else:
                hi = mid
        raise GeometryError(
            f"facet {fi} is too small for its setbacks at thickness {self.thickness:g}: "
            f"the largest thickness that fits is {lo:.6g} (with these δ); use a thinner "
            "panel, a larger min_angle, or a coarser pattern", ids=[fi], kind="faces")

    def _prism(self, fi: int, p2: NDArray[np.float64], s: NDArray[np.float64], side: int,
               letters: list[str]) -> Layer:
        t = self.thickness
        shape = _clip(p2, s)
        if shape.is_empty or shape.area <= 1e-12 * Polygon(p2).area:
            self._too_small(fi, p2, s / t)
        mesh = trimesh.creation.extrude_polygon(shape, t)
        if side < 0:
            mesh.apply_translation([0.0, 0.0, -t])
        outline = np.asarray(shapely.geometry.polygon.orient(shape, 1.0).exterior.coords)[:-1]
        return Layer(fi, side, f"F{fi}{'+' if side > 0 else '-'}", outline, mesh, s,
                     self._hinges(p2, letters))

    def _tapered(self, fi: int, p2: NDArray[np.float64], letters: list[str],
                 dl: NDArray[np.float64]) -> Layer:
        t = self.thickness
        shape = Polygon(p2)
        # the bevel on the closing half (depth t/2) sets the largest setback
        k = np.tan((np.pi - dl) / 2)  # tan(ρmax/2) with ρmax = π − δ
        s_top = np.where([c in FOLD_LETTERS for c in letters], 0.5 * t * k, 0.0)
        if _clip(p2, s_top).area <= 1e-12 * shape.area:
            self._too_small(fi, p2, s_top / t)
        # A non-convex facet: plane cuts in float64 with trimesh (capped slices);
        # manifold3d stores vertices as
        # float32, whose ~1e-7 relative round-off left the bevel faces of ordinary-size
        # panels non-planar by 1e-7..1e-6 mm and the B-rep invalid (BRepCheck).
        if shape.convex_hull.area <= shape.area * (1 + 1e-12):
            mesh = _convex_tapered(p2, letters, k, t)
            return Layer(fi, 0, f"F{fi}", p2.copy(), mesh, s_top, self._hinges(p2, letters))
        mesh = trimesh.creation.extrude_polygon(shape, t)
        mesh.apply_translation([0.0, 0.0, -0.5 * t])
        n = len(p2)
        for j in range(n):
            c = letters[j]
            if c not in FOLD_LETTERS:
                continue
            a, b = p2[j], p2[(j + 1) % n]
            d = (b - a) / np.linalg.norm(b - a)
            inward = np.array([-d[1], d[0]])
            zs = 1.0 if c == "V" else -1.0  # closing side: front for valley, back for mountain
            # keep points with (inward distance) − k·zs·z ≥ 0
            normal = np.array([inward[0], inward[1], -zs * k[j]])
            mesh = trimesh.intersections.slice_mesh_plane(
                mesh, normal / np.linalg.norm(normal), np.array([a[0], a[1], 0.0]), cap=True)
        mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
        mesh.merge_vertices()
        if not mesh.is_watertight or mesh.volume <= 0:
            raise GeometryError(f"the tapered panel of facet {fi} is not a closed solid after "
                                "its bevel cuts; use a thinner panel or a larger min_angle",
                                ids=[fi], kind="faces")
        return Layer(fi, 0, f"F{fi}", p2.copy(), mesh, s_top, self._hinges(p2, letters))

    # -------------------------------------------------------------- posing
    def transforms(self, t: float) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """Per facet (R, c) mapping facet-frame coordinates to the folded state at ``t``."""
        vt = np.asarray(self.crease.fold(t), dtype=np.float64)
        out = []
        for fi, f in enumerate(self._faces):
            local = (self._v0[f] - self.origins[fi]) @ self.rotations[fi]
            r, c = _kabsch(local, vt[f])
            out.append((r, c))
        return out

    def panels(self, t: float) -> list[trimesh.Trimesh]:
        """One closed, consistently oriented mesh per layer, posed at fold parameter ``t``."""
        tf = self.transforms(t)
        out = []
        for layer in self.layers:
            r, c = tf[layer.facet]
            m = layer.local_mesh.copy()
            m.vertices = m.vertices @ r.T + c
            m.metadata["name"] = layer.name
            out.append(m)
        return out

    def folding_range(self, samples: int = 721) -> tuple[float, float]:
        """Largest interval of t (from the sampled motion) where every |ρ_e| ≤ π − δ_e.

        For meshes of plain fold lines it starts at t = 0; complementary fold lines
        start folded (|ρ| = π) so their range starts later.
        """
        ts = np.linspace(0.0, np.pi, samples)
        ok = np.array([np.all(np.abs(self.crease.fold_angles(x)) <= np.pi - self.delta + 1e-12)
                       for x in ts])
        if not ok.any():
            raise GeometryError("no fold state keeps every fold line within its range "
                                "|ρ| ≤ π − δ; lower min_angle")
        best_start, best = longest_run(ok)
        lo, hi = ts[best_start], ts[best_start + best - 1]
        # refine the ends by bisection on the fold-angle margin
        def margin(x: float) -> float:
            return float(np.max(np.abs(self.crease.fold_angles(x)) - (np.pi - self.delta)))
        if best_start + best < samples:
            a, b = hi, ts[best_start + best]
            for _ in range(60):
                m = 0.5 * (a + b)
                a, b = (m, b) if margin(m) <= 0 else (a, m)
            hi = a
        if best_start > 0:
            a, b = ts[best_start - 1], lo
            for _ in range(60):
                m = 0.5 * (a + b)
                a, b = (a, m) if margin(m) <= 0 else (m, b)
            lo = b
        return float(lo), float(hi)

    # -------------------------------------------------------------- cut outlines
    def flat_parts(self, units: str = "mm") -> list[FlatPanel]:
        """The layers' cut outlines, one part per layer, in the facet frame.

        ``meta['setbacks']`` lists the setback of each facet edge (t·cot(δ/2) on the
        valley side, 0 elsewhere) and ``meta['hinge_offsets']`` pairs each fold
        line of the facet with it; the hinge axes themselves lie outside a set-back
        layer, so they are drawn on the assembly templates
        (:meth:`assembly_templates`), not on the part.
        """
        parts = []
        for layer in self.layers:
            outline = layer.outline
            if self.method == "tapered":  # cut the larger (contact-plane) face
                outline = self._local2d(layer.facet)
            offsets = [float(s) for s, c in zip(layer.setbacks, self._letters(layer.facet))
                       if c in FOLD_LETTERS]
            parts.append(FlatPanel(outline=outline, id=layer.name, units=units,
                                   meta={"facet": layer.facet, "side": layer.side,
                                         "setbacks": layer.setbacks.tolist(),
                                         "hinge_offsets": offsets,
                                         "thickness": self.thickness}))
        return parts

    def _letters(self, fi: int) -> list[str]:
        f = self._faces[fi]
        eids = [self._edge_of(int(a), int(b)) for a, b in zip(f, np.roll(f, -1))]
        return [self._assign[e] if e >= 0 else "B" for e in eids]

    def _layer_templates(self, units: str) -> list[FlatPanel]:
        """Membrane templates of a developed state with several layers (paper 2, Fig. 9).

        The developed state (t = 0) of a mesh with complementary foldlines is folded flat
        along them: it falls into layers, each a flat, non-overlapping set of facets
        joined by unfolded edges (:func:`fabkit.origami.developed.developed_layers`).
        Each layer gets a template per panel side: its outline (the membrane piece),
        ``HINGE`` lines for its fold lines and for the rim edges where it folds onto
        the next layer (the hinge strips joining two pieces), ``ENGRAVE`` the glue
        outlines of the panels, all as they lie in the developed state.
        """
        from shapely.ops import unary_union

        from fabkit.origami.developed import developed_layers, plane_frame
        try:
            x0 = np.asarray(self.crease.fold(0.0), dtype=np.float64)
            layers = developed_layers(self.crease)
            c, u, v = plane_frame(x0, self.crease.newell_of(x0))
        except (AttributeError, GeometryError) as exc:
            raise GeometryError(f"no assembly template: {exc}") from None
        basis = np.column_stack([u, v])
        xy = (x0 - c) @ basis
        tf = self.transforms(0.0)
        edges = np.asarray(self.crease.edges)
        out: list[FlatPanel] = []
        sides = (+1, -1) if self.method == "two-layer" else (0,)
        for ly in layers:
            fset = set(ly.faces.tolist())
            polys = [Polygon(xy[self._faces[f]]).buffer(0) for f in ly.faces]
            union = unary_union(polys)
            total = sum(p.area for p in polys)
            if not isinstance(union, Polygon) or abs(union.area - total) > 1e-9 * total:
                raise GeometryError(f"layer {ly.index} of the developed state overlaps "
                                    "itself: no flat membrane template for it",
                                    ids=ly.faces.tolist(), kind="faces")
            ef = self.crease.edges_faces
            inner = [e for e, a in enumerate(self._assign) if a in FOLD_LETTERS
                     and ef[e, 0] in fset and ef[e, 1] in fset]
            hinges = [xy[edges[e]] for e in [*inner, *ly.rim_hinges.tolist()]]
            ext = np.asarray(shapely.geometry.polygon.orient(union, 1.0).exterior.coords)[:-1]
            holes = [np.asarray(r.coords)[:-1] for r in
                     shapely.geometry.polygon.orient(union, 1.0).interiors]
            for side in sides:
                guides = []
                for layer in self.layers:
                    if layer.facet not in fset or layer.side != side:
                        continue
                    r, cc = tf[layer.facet]
                    ring = np.column_stack([layer.outline, np.zeros(len(layer.outline))])
                    p2 = (ring @ r.T + cc - c) @ basis
                    guides.append(np.vstack([p2, p2[:1]]))
                # which way up the panels of this layer lie: +1 layers on the front face up
                face = {1: "front", -1: "back", 0: "panels"}[side * ly.sigma if side else 0]
                out.append(FlatPanel(outline=ext, id=f"membrane-L{ly.index}-{face}",
                                     holes=holes, units=units,
                                     lines={"HINGE": hinges, "ENGRAVE": guides},
                                     meta={"side": side, "layer": ly.index,
                                           "sigma": ly.sigma, "faces": ly.faces.tolist(),
                                           "thickness": self.thickness}))
        return out

    def assembly_templates(self, units: str = "mm") -> list[FlatPanel]:
        """Placement templates for the membrane (cloth) hinge, one per layer side.

        Each template is the developed crease pattern: its outline is the pattern's
        boundary (the membrane to cut), ``lines['HINGE']`` are the fold lines (hinge
        axes) and ``lines['ENGRAVE']`` the layer outlines where the panels are glued,
        so the hinge offset t·cot(δ/2) is visible between them. A developed state on
        several layers (complementary foldlines, or a semi-folded reference) gets one
        template per layer and side (see :meth:`_layer_templates`).

        Raises
        ------
        GeometryError
            When a layer of the developed state overlaps itself.
        """
        from shapely.ops import unary_union
        xy = self._v0[:, :2]
        polys = [Polygon(xy[f]) for f in self._faces]
        union = unary_union(polys)
        if not isinstance(union, Polygon) or abs(union.area - sum(p.area for p in polys)) > \
                1e-9 * max(union.area, 1e-300) or np.ptp(self._v0[:, 2]) > 1e-9:
            # a semi-folded reference, or a developed state on several layers (CFLs folded
            # flat in it): one template per layer of the developed state
            return self._layer_templates(units)
        hinge_edges = [(int(a), int(b)) for (a, b), c in
                       zip(np.asarray(self.crease.edges), self._assign) if c in FOLD_LETTERS]
        hinges = [xy[[a, b]] for a, b in hinge_edges]
        sides = (+1, -1) if self.method == "two-layer" else (0,)
        out = []
        for side in sides:
            guides = []
            for layer in self.layers:
                if layer.side != side:
                    continue
                o, r = self.origins[layer.facet], self.rotations[layer.facet]
                ring = np.column_stack([layer.outline, np.zeros(len(layer.outline))]) @ r.T + o
                guides.append(np.vstack([ring[:, :2], ring[:1, :2]]))
            name = {1: "front", -1: "back", 0: "panels"}[side]
            ext = np.asarray(shapely.geometry.polygon.orient(union, 1.0).exterior.coords)[:-1]
            out.append(FlatPanel(outline=ext, id=f"membrane-{name}", units=units,
                                 lines={"HINGE": hinges, "ENGRAVE": guides},
                                 meta={"side": side, "thickness": self.thickness}))
        return out


def _with_motion(crease_mesh: Any) -> Any:
    """A crease mesh that is not BDFFPQ folds along its simulated path (Tachi 2009)."""
    from fabkit.origami.crease import CreaseMesh
    if not isinstance(crease_mesh, CreaseMesh):
        return crease_mesh
    from fabkit.origami.simulate import PathMotion, motion_for
    kin = motion_for(crease_mesh)
    return kin if isinstance(kin, PathMotion) else crease_mesh


def thicken(crease_mesh: Any, thickness: float, min_angle: float | ArrayLike | None = None,
            *, max_fold: float | None = None, method: str = "two-layer") -> ThickOrigami:
    """Thick panels for a crease mesh.

    Parameters
    ----------
    crease_mesh : fabkit.origami.CreaseMesh or fabkit.origami.PathMotion
        A BDFFPQ mesh folds by its closed form (``fold(t)``); any other crease mesh
        along the path of :func:`fabkit.origami.simulate` (default drive), or pass the
        ``PathMotion`` of a path simulated with other options.
    thickness : float
        Panel (layer) thickness ``t`` in model units, > 0.
    min_angle : float or (e,) array, optional
        δ in radians, 0 < δ < π: each fold line may fold up to |ρ| = π − δ. Global or
        per edge. Default: taken from ``max_fold`` (δ = π − max_fold).
    max_fold : float, optional
        The largest fold angle (radians) the user wants to reach; default 0.9π when
        neither is given.
    method : {"two-layer", "tapered"}

    Returns
    -------
    ThickOrigami

    Raises
    ------
    InvalidInput
        thickness ≤ 0, δ ∉ (0, π), unknown method.
    GeometryError
        A facet too small for its setbacks (names the facet and the largest
        thickness that fits).
    """
    if not all(hasattr(crease_mesh, a) for a in ("edges", "fold_angles")):
        raise InvalidInput(f"crease_mesh must be a fabkit.origami.CreaseMesh (or its motion), "
                           f"got {type(crease_mesh).__name__}")
    t = check_positive(thickness, "thickness")
    crease_mesh = _with_motion(crease_mesh)
    if method not in METHODS:
        raise InvalidInput(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    n_edges = len(np.asarray(crease_mesh.edges))
    if min_angle is None:
        mf = 0.9 * np.pi if max_fold is None else float(max_fold)
        if not (0 < mf < np.pi):
            raise InvalidInput(f"max_fold must be in (0, π) rad, got {max_fold!r}")
        delta = np.full(n_edges, np.pi - mf)
    else:
        delta = np.broadcast_to(np.asarray(min_angle, dtype=np.float64), (n_edges,)).copy()
        if not np.all(np.isfinite(delta)) or np.any((delta <= 0) | (delta >= np.pi)):
            bad = np.nonzero(~((delta > 0) & (delta < np.pi)))[0]
            raise InvalidInput(f"min_angle δ must be in (0, π) rad, got {min_angle!r} "
                               f"(edges {bad[:10].tolist()})", ids=bad.tolist(), kind="edges")
    return ThickOrigami(crease_mesh, t, delta, method)
