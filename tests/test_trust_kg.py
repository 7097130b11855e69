"""Issue 19, second stop: binormal twist on refined irregular meshes, and the in-plane
curvature of traced geodesics. Meshes are Delaunay triangulations of seeded random
points on the exact surface (``tests/_meshes.py``)."""

from __future__ import annotations

import numpy as np
import pytest
from _meshes import cylinder, jittered, paraboloid, sphere

from fabkit.geometry.refine import refine_for_width
from fabkit.patterns import join_rays
from fabkit.strips import methods as S

A, B = 2.5e-4, 1.0e-4  # the paraboloid z = A x² + B y² (|K|max = 4AB at the apex)


def _tau_exact(case, p, t):
    """Geodesic torsion II(T, N × T) of the exact surface at points ``p``, tangents ``t``."""
    if case == "cylinder":
        g, hess = p * [1.0, 1.0, 0.0], np.diag([1.0, 1.0, 0.0])
    elif case == "sphere":
        return np.zeros(len(p))
    else:
        g, hess = np.stack([2 * A * p[:, 0], 2 * B * p[:, 1], -np.ones(len(p))], 1), \
            np.diag([2 * A, 2 * B, 0.0])
    gn = np.linalg.norm(g, axis=1)
    n = g / gn[:, None]
    t = t - np.einsum("ij,ij->i", t, n)[:, None] * n
    t /= np.linalg.norm(t, axis=1)[:, None]
    b = np.cross(t, n)
    return np.einsum("ij,jk,ik->i", t, hess, b) / gn


CASES = {  # surface, start, direction, scale of its |K| (1/mm²)
    "cylinder": (cylinder(500.0, 1.6, 1000.0), [500.0, 0, 0], [0, 1.0, 1.0], 1 / 500 ** 2),
    "sphere": (sphere(1000.0, 0.9), [0, 0, 1000.0], [1.0, 0.3, 0], 1 / 1000 ** 2),
    "paraboloid": (paraboloid(2000.0, A, B), [0, 0, 0.0], [1.0, 0.6, 0], 4 * A * B),
}


def _across(s, start, d):
    """The geodesic through ``start`` along ``d``, both ways to the mesh boundary."""
    loc = s.locate(np.atleast_2d(start))
    p, d = np.asarray(loc.points), np.atleast_2d(np.asarray(d, float) / np.linalg.norm(d))
    fw = s.trace_geodesics(p, d, np.array([5000.0]))[0]
    bw = s.trace_geodesics(p, -d, np.array([5000.0]))[0]
    return join_rays(s, bw, fw)


@pytest.mark.parametrize("case", ["cylinder", "sphere", "paraboloid"])
def test_binormal_twist_on_refined_jittered_meshes(case):
    """Binormal panels two refined edges wide on a geodesic that runs to the mesh
    boundary at both ends, on a jittered mesh refined 2× and 4× (what ``panels`` does
    for narrow strips): every ruling's K within 10 % (the issue's goal) of the exact
    −τ_g² (relative to the panel's largest |K|, at least 2 % of the surface's |K|).

    Measured (n = 17, seed 5), refined 2× / 4×: cylinder 2.7 % / 3.6 %, sphere
    0.02 % / 2.9 %, paraboloid 7.8 % / 5.5 %. Loop subdivision (the refinement
    before): 97 % / 150 %, 2540 % / 2900 % at the boundary, 64 % / 212 %."""
    fn, start, d, kscale = CASES[case]
    s0 = jittered(fn, 17, seed=5)
    e0 = s0.mean_edge_length
    for rounds in (1, 2):
        s, ref = refine_for_width(s0, 3 * e0 / 2 ** rounds * 1.01)
        assert ref.rounds == rounds
        c = _across(s, start, d)
        assert c.hit_boundary
        Ke = -_tau_exact(case, np.asarray(c.points), np.asarray(c.tangents)) ** 2
        K = S.binormal(s, c, 2 * s.mean_edge_length).gaussian_curvature()
        scale = max(float(np.abs(Ke).max()), 0.02 * kscale)
        assert np.abs(K - Ke).max() < 0.10 * scale


def test_refined_sphere_stays_on_the_sphere():
    """Refined vertices lie on the jets of the input, not on its chords: the distance
    from the sphere is far below the sagitta e²/8R that midpoint subdivision leaves
    (measured ≤ 0.11 of it on jittered meshes with n = 11-13; the margin is 2×)."""
    R = 1000.0
    s0 = jittered(sphere(R, 0.9), 13, seed=6)
    s, ref = refine_for_width(s0, 0.7 * s0.mean_edge_length)
    assert ref.rounds == 3
    sag = s0.mean_edge_length ** 2 / (8 * R)
    off = np.abs(np.linalg.norm(s.vertices, axis=1) - R)
    assert off.max() < 0.25 * sag
    # the input vertices stay where they were
    assert np.allclose(s.vertices[: len(s0.vertices)], s0.vertices, atol=1e-9 * R)
    # midpoint subdivision alone (the vertices on the input's chords) is a sagitta off
    mid = s0.locate(s.vertices).points
    assert np.abs(np.linalg.norm(np.asarray(mid), axis=1) - R).max() > 0.25 * sag
