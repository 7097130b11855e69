"""Point location and seam crossings against brute force.

``Surface.locate`` (k-d tree of face centroids with an exact bound, geometry/locate.py)
must give the closest point over *all* faces: checked against a scan of every face
with Ericson's closest point written out here in numpy, for points near the surface,
far from it (the R-tree fallback) and on shared edges (ties: the lowest face id), by
the k-d tree search and by the compiled grid search. The
seams' closest plane crossings (strips/strip.py) against the all-pairs scan.
"""

from __future__ import annotations

import numpy as np
import pytest

from fabkit.geometry import locate as L
from fabkit.geometry.builtin import saddle, sphere_cap
from fabkit.strips import evaluation as ST


def _brute(surface, p):
    """(q, m) distance of each point to each face."""
    from trimesh.triangles import closest_point

    m = surface.n_faces
    tri = surface.vertices[surface.faces]
    q = np.repeat(p, m, axis=0)  # every point against every face, one vectorised call
    cp = closest_point(np.tile(tri, (len(p), 1, 1)), q)
    return np.linalg.norm(cp - q, axis=1).reshape(len(p), m)


@pytest.mark.parametrize("grid", [False, True], ids=["kdtree", "grid"])
@pytest.mark.parametrize("make", [lambda: saddle(resolution=13), lambda: sphere_cap(
    radius=1.0, resolution=11)], ids=["saddle", "sphere_cap"])
def test_locate_is_the_closest_point_over_all_faces(make, grid, monkeypatch):
    # both searches: the k-d tree of centroids, and the compiled grid (queries of many
    # points; here every query) that hands far points back to the k-d tree
    monkeypatch.setattr(L, "GRID_MIN_POINTS", 1 if grid else 10**12)
    s = make()
    rng = np.random.default_rng(7)
    fi = rng.integers(0, s.n_faces, 60)
    on = s.point_at(fi, rng.dirichlet([1, 1, 1], 60))
    near = on + rng.normal(0, 0.02 * s.mean_edge_length, on.shape)
    b = s.bounds
    far = rng.uniform(b[0] - s.diagonal, b[1] + s.diagonal, (20, 3))  # R-tree fallback
    p = np.concatenate([on, near, far])
    loc = s.locate(p)
    d = _brute(s, p)
    dmin = d.min(axis=1)
    # rounding of one closest-point evaluation: a few ulps of the coordinates
    eps = 1e-12 * s.diagonal
    assert np.all(np.abs(loc.distance - dmin) <= eps)
    assert np.all(d[np.arange(len(p)), loc.faces] <= dmin + eps)
    assert np.allclose(s.point_at(loc.faces, loc.barycentric), loc.points, atol=eps)
    assert np.all(loc.distance[:60] <= eps)


def test_locate_on_a_shared_vertex_takes_the_lowest_face():
    s = saddle(resolution=7)
    v = int(np.argmax(np.bincount(s.faces.ravel())))  # an interior vertex, six faces
    loc = s.locate(s.vertices[v][None])
    faces_at_v = np.nonzero((s.faces == v).any(axis=1))[0]
    assert loc.faces[0] == faces_at_v.min()
    assert loc.distance[0] <= 1e-12 * s.diagonal


def test_the_grid_search_gives_the_k_d_tree_search_bit_for_bit(monkeypatch):
    # points on the faces, on vertices and edges (ties between faces), near, and far
    # outside the grid (handed back) on a curved cap: face ids, closest points and
    # distances are the same arrays either way
    pytest.importorskip("numba")
    s = sphere_cap(radius=1.0, resolution=15)
    rng = np.random.default_rng(4)
    fi = rng.integers(0, s.n_faces, 3000)
    on = s.point_at(fi, rng.dirichlet([1, 1, 1], 3000))
    edge = 0.5 * (s.vertices[s.faces[fi[:500], 0]] + s.vertices[s.faces[fi[:500], 1]])
    b = s.bounds
    p = np.concatenate([on, on + rng.normal(0, 0.05, on.shape), edge, s.vertices,
                        rng.uniform(b[0] - 2 * s.diagonal, b[1] + 2 * s.diagonal, (200, 3))])
    fl = L.FaceLocator(s.vertices, s.faces)
    monkeypatch.setattr(L, "GRID_MIN_POINTS", 1)
    got = fl.query(p)
    assert fl._grid()[2].prod() > 8  # a grid of many cells, not one
    monkeypatch.setattr(L, "GRID_MIN_POINTS", 10**12)
    ref = fl.query(p)
    for x, y in zip(got, ref, strict=True):
        assert np.array_equal(x, y)


def test_locate_without_the_fallback_is_exact_too(monkeypatch):
    s = saddle(resolution=9)
    monkeypatch.setattr(L, "MAX_CANDIDATES", 8)  # every far point would need the R-tree
    fl = L.FaceLocator(s.vertices, s.faces, fallback=None)
    rng = np.random.default_rng(3)
    p = rng.uniform(-3, 3, (25, 3))
    _, dist, face = fl.query(p)
    d = _brute(s, p)
    assert np.allclose(dist, d.min(axis=1), rtol=0, atol=1e-12)
    assert np.all(d[np.arange(len(p)), face] <= d.min(axis=1) + 1e-12)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "kdtree"])
def test_closest_crossings_match_the_all_pairs_scan(compiled, monkeypatch):
    # the compiled window scan (numba) and the k-d tree pair (without it)
    if compiled:
        pytest.importorskip("numba")
    else:
        monkeypatch.setattr(ST, "numba_crossings_kernel", lambda: None)
    rng = np.random.default_rng(11)
    x = np.linspace(0, 10, 80)
    Ea = np.stack([x, 0.05 * np.sin(x), np.zeros_like(x)], 1)
    xb = np.sort(rng.uniform(-1, 11, 120))
    Eb = np.stack([xb, 0.4 + 0.1 * np.cos(xb), 0.02 * xb], 1)
    t = ST._unit(np.gradient(Ea, axis=0))
    j, dist, D = ST._closest_crossings(Ea, t, Eb, reach=0.6)
    sig = np.einsum("nmj,nj->nm", Eb[None] - Ea[:, None], t)
    s1, s2 = sig[:, :-1], sig[:, 1:]
    cross = (s1 * s2 <= 0) & (s1 != s2)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.where(cross, s1 / (s1 - s2), 0.0)
    Dall = Eb[None, :-1] + lam[..., None] * (Eb[None, 1:] - Eb[None, :-1]) - Ea[:, None]
    dall = np.where(cross, np.linalg.norm(Dall, axis=2), np.inf)
    jr = np.argmin(dall, axis=1)
    dr = dall[np.arange(len(jr)), jr]
    found = dr <= 0.6
    assert found.sum() > 40  # the case does exercise the crossings
    assert np.array_equal(j[found], jr[found])
    assert np.allclose(dist[found], dr[found], rtol=0, atol=1e-12)
    assert np.allclose(D[found], Dall[np.arange(len(jr)), jr][found], rtol=0, atol=1e-12)
    assert np.all(np.isinf(dist[~found]))


def test_many_seams_compiled_equal_the_k_d_tree_path(monkeypatch):
    # seams of different reaches side by side, one of them empty and one a single
    # point: the compiled scan and the k-d tree path choose the same segments, bit for bit
    pytest.importorskip("numba")
    rng = np.random.default_rng(2)
    Ea, Eb, seam_a, starts_b = [], [], [], [0]
    for s, (ka, kb) in enumerate([(60, 90), (40, 0), (50, 1), (70, 55)]):
        x = np.linspace(0, 10, ka) + 30.0 * (s % 2)
        Ea.append(np.stack([x, 0.05 * np.sin(x) + s, 0.0 * x], 1))
        xb = np.sort(rng.uniform(-1, 11, kb))
        Eb.append(np.stack([xb + 30.0 * (s % 2), s + 0.3 + 0.1 * np.cos(xb), 0.02 * xb], 1))
        seam_a += [s] * ka
        starts_b.append(starts_b[-1] + kb)
    Ea, Eb = np.concatenate(Ea), np.concatenate(Eb)
    t = ST._unit(np.gradient(Ea, axis=0))
    args = (Ea, t, Eb, np.array(seam_a), np.array(starts_b), np.array([0.6, 0.5, 0.4, 0.35]))
    got = ST._closest_crossings_many(*args)
    monkeypatch.setattr(ST, "numba_crossings_kernel", lambda: None)
    ref = ST._closest_crossings_many(*args)
    assert np.isfinite(ref[1][:60]).sum() > 20 and np.isfinite(ref[1][150:]).sum() > 20
    for x, y in zip(got, ref, strict=True):
        assert np.array_equal(x, y)
