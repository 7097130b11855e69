"""Patches of a segmentation (paper 1, §2.2): the sub-surface of a set of faces (vertices
renumbered, face and corner order kept, so barycentrics carry over), connected pieces,
boundary polylines, and the seams where two patches meet."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from fabkit._util.arrays import check_indices
from fabkit._util.arrays import frozen as _ro
from fabkit._util.arrays import unit as _unit
from fabkit.errors import InvalidInput
from fabkit.geometry.curves import SurfaceCurve
from fabkit.geometry.surface import Surface
from fabkit.patterns.value import Pattern


def sub_surface(surface: Surface, faces: ArrayLike, name: str | None = None
                ) -> tuple[Surface, NDArray[np.int64]]:
    """The surface made of a subset of faces, and its vertex map.

    Face ``i`` of the result is parent face ``faces[i]`` with the same corner order, so
    a point with barycentrics ``b`` in sub-face ``i`` is the point with the same ``b``
    in parent face ``faces[i]``.

    Parameters
    ----------
    surface : Surface
    faces : (k,) int
        Parent face ids (k ≥ 1, no repeats).

    Returns
    -------
    sub : Surface
    vertex_map : (n_sub,) int64
        Parent vertex id of every sub-surface vertex.

    Raises
    ------
    InvalidInput
        No faces, ids out of range or repeated.
    """
    f = check_indices(np.asarray(faces).reshape(-1), surface.n_faces, "patch faces", "faces")
    if f.size == 0:
        raise InvalidInput("a patch needs at least one face, got none; drop the empty "
                           "patch or give it faces")
    if np.unique(f).size != f.size:
        raise InvalidInput("patch faces must not repeat a face id")
    vmap, inv = np.unique(surface.faces[f], return_inverse=True)
    sub = Surface(surface.vertices[vmap], inv.reshape(-1, 3).astype(np.int64),
                  units=surface.units, name=name or f"{surface.name}-patch")
    return sub, vmap.astype(np.int64)


def _face_graph(surface: Surface, faces: NDArray[np.int64]) -> sp.csr_matrix:
    pos = np.full(surface.n_faces, -1, dtype=np.int64)
    pos[faces] = np.arange(len(faces))
    adj = surface.face_adjacency[faces]
    ok = (adj >= 0) & (pos[np.maximum(adj, 0)] >= 0)
    rows = np.repeat(np.arange(len(faces)), 3)[ok.ravel()]
    cols = pos[adj[ok]]
    return sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(faces),) * 2)


def _components(surface: Surface, faces: NDArray[np.int64]) -> list[NDArray[np.int64]]:
    """Edge-connected components of a face set, largest first."""
    n, lab = connected_components(_face_graph(surface, faces), directed=False)
    comps = [faces[lab == i] for i in range(n)]
    comps.sort(key=lambda c: -len(c))
    return comps


def _edge_chains(surface: Surface, cut: NDArray[np.bool_]) -> list[NDArray[np.float64]]:
    """Chains of the unique edges marked in ``cut`` (see :func:`boundary_polylines`)."""
    E = surface.edges_unique[cut]
    if len(E) == 0:
        return []
    nv = surface.n_vertices
    deg = np.bincount(E.ravel(), minlength=nv)
    inc: dict[int, list[int]] = {}
    for i, (a, b) in enumerate(E.tolist()):
        inc.setdefault(a, []).append(i)
        inc.setdefault(b, []).append(i)
    used = np.zeros(len(E), bool)
    V = surface.vertices
    out: list[NDArray[np.float64]] = []

    def walk(v0: int, e0: int) -> list[int]:
        chain = [v0]
        v, e = v0, e0
        while True:
            used[e] = True
            a, b = E[e]
            v = int(b if a == v else a)
            chain.append(v)
            if deg[v] != 2:
                break
            nxt = [k for k in inc[v] if not used[k]]
            if not nxt:
                break
            e = nxt[0]
        return chain

    ends = [v for v in inc if deg[v] != 2]
    for v in sorted(ends):
        for e in inc[v]:
            if not used[e]:
                out.append(V[walk(v, e)])
    for e in range(len(E)):  # closed loops
        if not used[e]:
            out.append(V[walk(int(E[e, 0]), e)])
    out.sort(key=lambda p: -float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()))
    return [_ro(p) for p in out]


def _between(surface: Surface, lab: NDArray[np.int64]) -> NDArray[np.bool_]:
    """(e,) unique edges whose two faces carry different labels."""
    ef = surface.edge_faces
    inner = (ef[:, 0] >= 0) & (ef[:, 1] >= 0)
    cut = np.zeros(len(ef), bool)
    cut[inner] = lab[ef[inner, 0]] != lab[ef[inner, 1]]
    return cut


def boundary_polylines(surface: Surface, labels: ArrayLike) -> list[NDArray[np.float64]]:
    """Polylines along the mesh edges between faces of different labels.

    Parameters
    ----------
    surface : Surface
    labels : (m,) int

    Returns
    -------
    list of (k, 3) float64
        Chains of edges; a chain ends where three or more labels meet or at the mesh
        boundary; closed chains repeat their first point. Sorted longest first.
    """
    return _edge_chains(surface, _between(surface, np.asarray(labels).reshape(-1)))


@dataclass(frozen=True, eq=False)
class Patch:
    """One patch of a :class:`Segmentation`.

    Attributes
    ----------
    faces : (k,) int64
        Parent face ids; sub-surface face ``i`` is parent face ``faces[i]``.
    vertex_map : (n_sub,) int64
        Parent vertex id of every sub-surface vertex.
    surface : Surface
        The sub-surface.
    pattern : Pattern or None
        The patch's pattern (on ``surface``); None where none could be made (the
        reason is in ``metrics["error"]``).
    metrics : dict
        ``area``, ``n_strips``, ``width_deviation_max``, ``fraction_within``,
        ``n_breakpoints``, ``coverage``, ``within_tolerance`` and, for the level-set
        method, ``kappa_rms``.
    label : int
    """

    faces: NDArray[np.int64]
    vertex_map: NDArray[np.int64]
    surface: Surface
    pattern: Pattern | None
    metrics: dict[str, Any]
    label: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "faces", _ro(self.faces, np.int64))
        object.__setattr__(self, "vertex_map", _ro(self.vertex_map, np.int64))

    def to_parent(self, curve: SurfaceCurve) -> SurfaceCurve:
        """A curve of this patch expressed on the parent surface (face ids mapped; the
        barycentrics, points and frames are unchanged)."""
        return SurfaceCurve(curve.points, self.faces[np.asarray(curve.faces)],
                            curve.barycentric, curve.tangents, curve.normals,
                            curve.hit_boundary, curve.breakpoints,
                            {**curve.meta, "patch": self.label})


def _seams(surface: Surface, lab: NDArray[np.int64], patches: list[Patch]
           ) -> list[dict[str, Any]]:
    """Seams between neighbouring patches: length and the angle of the two families."""
    ef = surface.edge_faces
    inner = (ef >= 0).all(axis=1)
    cut = _between(surface, lab)
    if not cut.any():
        return []
    E = surface.edges_unique
    V = surface.vertices
    fields: dict[int, tuple[cKDTree, NDArray[np.float64]]] = {}
    for p in patches:
        cs = [p.to_parent(c) for c in p.pattern.curves] if p.pattern is not None else []
        if cs:
            fields[p.label] = (cKDTree(np.vstack([c.points for c in cs])),
                               np.vstack([c.tangents for c in cs]))
    idx = np.nonzero(cut & inner)[0]
    a = lab[ef[idx, 0]]
    b = lab[ef[idx, 1]]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    mid = 0.5 * (V[E[idx, 0]] + V[E[idx, 1]])
    nrm = _unit(surface.face_normals[ef[idx, 0]] + surface.face_normals[ef[idx, 1]])
    length = np.linalg.norm(V[E[idx, 0]] - V[E[idx, 1]], axis=1)
    out = []
    for pa, pb in sorted(set(zip(lo.tolist(), hi.tolist()))):
        sel = (lo == pa) & (hi == pb)
        L = float(length[sel].sum())
        rec: dict[str, Any] = {"patches": [pa, pb], "length": L, "angle_mean": None,
                               "angle_max": None}
        if pa in fields and pb in fields:
            dirs = []
            for k in (pa, pb):
                tree, tan = fields[k]
                _, j = tree.query(mid[sel])
                t = tan[j] - np.einsum("ij,ij->i", tan[j], nrm[sel])[:, None] * nrm[sel]
                dirs.append(_unit(t))
            ang = np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", *dirs)), 0.0, 1.0))
            rec["angle_mean"] = float((ang * length[sel]).sum() / max(L, 1e-300))
            rec["angle_max"] = float(ang.max())
        mask = np.zeros(len(E), bool)
        mask[idx[sel]] = True
        rec["polylines"] = _edge_chains(surface, mask)
        out.append(rec)
    return out
