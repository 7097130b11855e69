"""Step 2 of the segmentation (paper 1, §2.2): cutting a region along the breakpoint paths
of its piecewise-geodesic family (continued as geodesics), cutting off what no curve reaches,
and merging the small pieces into their neighbours."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from fabkit._util.arrays import unit as _unit
from fabkit.geometry.surface import Surface
from fabkit.patterns.patches import _components, sub_surface
from fabkit.patterns.value import Pattern


def _path_faces(surface: Surface, pts: NDArray[np.float64], reach: float
                ) -> NDArray[np.int64]:
    """Faces under a breakpoint path: its chords between successive breakpoints (dense
    samples located on the surface) and geodesic continuations of both ends by
    ``reach`` (they stop at the boundary)."""
    h = 0.25 * surface.mean_edge_length
    out = []
    for a, b in itertools.pairwise(pts):
        n = max(2, math.ceil(np.linalg.norm(b - a) / h) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        out.append(surface.locate((1 - t) * a + t * b).faces)
    ends = surface.locate(np.stack([pts[0], pts[-1]]))
    out.append(ends.faces)
    nrm = surface.normal_at(ends.faces, ends.barycentric)
    d = np.stack([pts[0] - pts[1], pts[-1] - pts[-2]])
    d = d - np.einsum("ij,ij->i", d, nrm)[:, None] * nrm
    ok = np.linalg.norm(d, axis=1) > 1e-12 * max(surface.diagonal, 1.0)
    if ok.any() and reach > 0:
        from fabkit.geometry.curves import Location
        st: Any = Location(ends.faces[ok], ends.barycentric[ok], ends.points[ok],
                           np.zeros(int(ok.sum())))
        for ray in surface.trace_geodesics(st, _unit(d[ok]), np.full(int(ok.sum()), reach)):
            out.append(np.asarray(ray.faces))
    return np.unique(np.concatenate(out)).astype(np.int64)


def _lone_breakpoints(pat: Pattern) -> list[NDArray[np.float64]]:
    """Breakpoints on no breakpoint path, each as a two-point path across its strips
    (±width along the surface normal × curve tangent)."""
    on = (np.vstack(pat.breakpoint_paths) if pat.breakpoint_paths else np.zeros((0, 3)))
    tree = cKDTree(on) if len(on) else None
    w = float(pat.params["width"])
    tau = float(pat.params.get("tolerance", 0.07))
    out = []
    for i, c in enumerate(pat.curves):
        marks = np.asarray(c.breakpoints).tolist()
        if i < len(pat.neighbour_widths):
            # where the strip's width leaves the tolerance the family no longer holds
            # it: the field is cut there as at a breakpoint
            near = pat.nearest_widths(i)
            bad = np.abs(near - w) > tau * w
            bad[~np.isfinite(near)] = False
            marks += (np.nonzero(np.diff(bad.astype(np.int8)) != 0)[0] + 1).tolist()
        for b in marks:
            p = c.points[b]
            if tree is not None and tree.query(p)[0] <= 1e-9 * max(w, 1.0):
                continue
            across = _unit(np.cross(c.normals[b], c.tangents[b]))
            out.append(np.stack([p - 0.5 * w * across, p + 0.5 * w * across]))
    return out


def _cuts(surface: Surface, pat: Pattern, reach: float) -> tuple[NDArray[np.bool_], int]:
    """(m,) faces under the breakpoint paths of ``pat`` (see the module, step 2) and the
    number of paths."""
    cut = np.zeros(surface.n_faces, bool)
    paths = [np.asarray(p) for p in pat.breakpoint_paths] + _lone_breakpoints(pat)
    for p in paths:
        cut[_path_faces(surface, p, reach)] = True
    return cut, len(paths)


def _uncovered(surface: Surface, pat: Pattern) -> NDArray[np.bool_]:
    from fabkit.patterns.coverage import uncovered_regions
    bare = np.zeros(surface.n_faces, bool)
    for reg in uncovered_regions(surface, list(pat.curves), float(pat.params["width"])):
        bare[reg] = True
    return bare


def _pieces(surface: Surface, barrier: NDArray[np.bool_], kind: NDArray[np.int8]
            ) -> NDArray[np.int64]:
    """(m,) piece label of every face: edge-connected faces off the barrier of one kind;
    barrier faces join the piece most of their neighbours are in."""
    adj = surface.face_adjacency
    m = surface.n_faces
    keep = ~barrier
    rows = np.repeat(np.arange(m), 3)
    cols = adj.ravel()
    ok = (cols >= 0)
    ok &= keep[rows] & keep[np.maximum(cols, 0)]
    ok &= kind[rows] == kind[np.maximum(cols, 0)]
    g = sp.csr_matrix((np.ones(int(ok.sum())), (rows[ok], cols[ok])), shape=(m, m))
    _, lab = connected_components(g, directed=False)
    lab = lab.astype(np.int64)
    lab[barrier] = -1
    for _ in range(m):
        todo = np.nonzero(lab < 0)[0]
        if todo.size == 0:
            break
        nb = adj[todo]
        nl = np.where(nb >= 0, lab[np.maximum(nb, 0)], -1)
        changed = False
        for i, f in enumerate(todo.tolist()):
            vals = nl[i][nl[i] >= 0]
            if vals.size:
                u, c = np.unique(vals, return_counts=True)
                lab[f] = int(u[np.argmax(c)])
                changed = True
        if not changed:  # a barrier component with no labelled neighbour
            lab[todo] = lab.max() + 1
    _, lab = np.unique(lab, return_inverse=True)
    return lab.astype(np.int64)


def _shared_edges(surface: Surface, lab: NDArray[np.int64], a: int) -> dict[int, int]:
    """Neighbouring labels of label ``a`` and how many edges it shares with each."""
    ef = surface.edge_faces
    inner = (ef >= 0).all(axis=1)
    la, lb = lab[ef[inner, 0]], lab[ef[inner, 1]]
    other = np.concatenate([lb[la == a], la[lb == a]])
    other = other[other != a]
    u, c = np.unique(other, return_counts=True)
    return dict(zip(u.tolist(), c.tolist()))


def _merge_small(surface: Surface, lab: NDArray[np.int64], min_faces: int, max_count: int
                 ) -> NDArray[np.int64]:
    """Merge labels with fewer than ``min_faces`` faces (or the smallest, while there
    are more than ``max_count``) into the neighbour they share most edges with."""
    lab = lab.copy()
    while True:
        u, c = np.unique(lab, return_counts=True)
        if len(u) <= 1:
            break
        j = int(np.argmin(c))
        if c[j] >= min_faces and len(u) <= max_count:
            break
        nb = _shared_edges(surface, lab, int(u[j]))
        if not nb:  # an island: nothing to merge into
            if len(u) <= max_count:
                break
            nb = {int(u[np.argmax(c)]): 1}
        lab[lab == u[j]] = max(nb, key=lambda k: (nb[k], -k))
    _, lab = np.unique(lab, return_inverse=True)
    return lab.astype(np.int64)


def _pinched(surface: Surface, mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Vertices where the faces of ``mask`` meet in two or more separate fans (more
    than one open half-edge leaves the vertex)."""
    he = surface.halfedges.reshape(-1, 3, 2)[mask].reshape(-1, 2)
    tw = surface.halfedge_twin.reshape(-1, 3)[mask].reshape(-1)
    tf = np.where(tw >= 0, tw // 3, -1)
    open_ = (tf < 0) | ~mask[np.maximum(tf, 0)]
    starts = np.bincount(he[open_, 0], minlength=surface.n_vertices)
    return np.nonzero(starts > 1)[0]


def _unpinch_labels(surface: Surface, lab: NDArray[np.int64], rounds: int = 50
                    ) -> NDArray[np.int64]:
    """Make every label free of pinched vertices (geometry-central and the strip code
    need vertex-manifold patches): the faces around a pinched vertex all take the label
    most of them carry."""
    lab = lab.copy()
    F = surface.faces
    flat = F.ravel()
    order = np.argsort(flat, kind="stable")
    ptr = np.zeros(surface.n_vertices + 1, dtype=np.int64)
    np.add.at(ptr, flat + 1, 1)
    ptr = np.cumsum(ptr)
    star = order // 3
    for _ in range(rounds):
        bad = np.unique(np.concatenate([_pinched(surface, lab == k)
                                        for k in np.unique(lab)]))
        if bad.size == 0:
            break
        for v in bad.tolist():
            fs = star[ptr[v]:ptr[v + 1]]
            u, c = np.unique(lab[fs], return_counts=True)
            lab[fs] = int(u[np.argmax(c)])
    return lab


def _split_region(surface: Surface, faces: NDArray[np.int64], pat: Pattern, reach: float,
                  min_faces: int, max_count: int) -> tuple[list[NDArray[np.int64]],
                                                           dict[str, Any]]:
    """Cut a region (parent face ids ``faces``, ``pat`` its family on its sub-surface)
    along the family's breakpoint paths and off what the family leaves bare; the pieces
    as parent face ids, largest first, and what was cut."""
    sub, _ = sub_surface(surface, faces)
    bare = _uncovered(sub, pat).astype(np.int8)
    info: dict[str, Any] = {"n_breakpoints": int(pat.metrics.get("n_breakpoints", 0)),
                            "bare_area": float(sub.face_areas[bare > 0].sum())}
    lab = np.zeros(sub.n_faces, np.int64)
    for r in (reach, 2.0 * surface.diagonal):
        cut, n_paths = _cuts(sub, pat, r)
        lab = _pieces(sub, cut, bare)
        lab = _merge_small(sub, lab, min_faces, max_count)
        info.update(n_paths=n_paths, reach=r)
        if lab.max() > 0 or n_paths == 0:
            break
    lab = _unpinch_labels(sub, lab)
    out: list[NDArray[np.int64]] = []
    for k in np.unique(lab):
        for comp in _components(sub, np.nonzero(lab == k)[0].astype(np.int64)):
            out.append(faces[comp])
    out.sort(key=lambda f: -len(f))
    info["n_pieces"] = len(out)
    return out, info
