"""Point location and seam crossings against brute force.

``Surface.locate`` (k-d tree of face centroids with an exact bound, geometry/locate.py)
must give the closest point over *all* faces: checked against a scan of every face
with Ericson's closest point written out here in numpy, for points near the surface,
far from it (the R-tree fallback) and on shared edges (ties: the lowest face id). The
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


@pytest.mark.parametrize("make", [lambda: saddle(resolution=13), lambda: sphere_cap(
    radius=1.0, resolution=11)], ids=["saddle", "sphere_cap"])
def test_locate_is_the_closest_point_over_all_faces(make):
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


def test_closest_crossings_match_the_all_pairs_scan():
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
