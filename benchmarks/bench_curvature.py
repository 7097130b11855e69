"""Curvature estimation: speed and accuracy against the peers installed here.

Peers, measured in the same run on the same meshes:

* trimesh ``discrete_gaussian_curvature_measure`` / ``discrete_mean_curvature_measure``
  (ball-neighbourhood integral measures; divided by the ball's area πr² to give K, H)
  with r = 2 mean edge lengths;
* errors are taken over vertices farther than 2r from the boundary (trimesh's ball sums
  the boundary vertices' π − θ "defects", which is not curvature);
* the angle defect ``2π − Σθ`` over the barycentric vertex area (K only).

Run: ``python benchmarks/bench_curvature.py [resolution]``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import trimesh

from fabkit.geometry.builtin import roof, sphere_cap, torus_patch
from fabkit.geometry.curvature import curvature, jet_normals
from fabkit.geometry.surface import Surface


def _timed(fn: Callable[[], Any], repeat: int = 3) -> tuple[float, Any]:
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def _fresh(s: Surface) -> Surface:
    return Surface(np.array(s.vertices), np.array(s.faces), units=s.units)


def main(res: int = 201) -> None:
    R = 1000.0
    Rm, rm = 3000.0, 1000.0
    cases = {
        "sphere": (sphere_cap(radius=R, angle=1.0, resolution=res),
                   lambda v: np.full(len(v), 1 / R**2), lambda v: np.full(len(v), 1 / R)),
        "torus": (torus_patch(major=Rm, minor=rm, resolution=res),
                  lambda v: (c := (np.hypot(v[:, 0], v[:, 1]) - Rm) / rm) / (rm * (Rm + rm * c)),
                  lambda v: (Rm + 2 * rm * ((np.hypot(v[:, 0], v[:, 1]) - Rm) / rm))
                  / (2 * rm * (Rm + rm * ((np.hypot(v[:, 0], v[:, 1]) - Rm) / rm)))),
    }
    print(f"resolution {res}×{res}")
    print(f"{'mesh':8s} {'method':14s} {'time [s]':>9s} {'max|ΔK|/|K|max':>15s} "
          f"{'max|ΔH|/|H|max':>15s}")
    for name, (s, k_true, h_true) in cases.items():
        v = s.vertices
        r = 2 * s.mean_edge_length
        # compare away from the boundary: trimesh's ball sums boundary "defects" (π − θ)
        from scipy.spatial import cKDTree
        dist_b = cKDTree(v[s.is_boundary_vertex]).query(v)[0]
        inner = dist_b > 2 * r
        kt, ht = k_true(v), h_true(v)

        def err(k: Any, h: Any, kt: Any = kt, ht: Any = ht, inner: Any = inner) -> tuple[
                float, float]:
            ek = float(np.abs(k - kt)[inner].max() / np.abs(kt).max())
            eh = (float(np.abs(h - ht)[inner].max() / np.abs(ht).max()) if h is not None
                  else float("nan"))
            return ek, eh

        t_r, c = _timed(lambda s=s: curvature(_fresh(s), "rusinkiewicz"))
        t_j, cj = _timed(lambda s=s: curvature(_fresh(s), "jet"))
        tm = trimesh.Trimesh(np.array(v), np.array(s.faces), process=False)
        t_t, (kg, km) = _timed(lambda tm=tm, r=r: (
            trimesh.curvature.discrete_gaussian_curvature_measure(tm, tm.vertices, r),
            trimesh.curvature.discrete_mean_curvature_measure(tm, tm.vertices, r)), repeat=1)
        t_a, ka = _timed(lambda s=s: _fresh(s).angle_defect / _fresh(s).vertex_areas)
        ball = np.pi * r * r
        rows = [("rusinkiewicz", t_r, *err(c.gaussian, c.mean)),
                ("jet", t_j, *err(cj.gaussian, cj.mean)),
                ("trimesh ball", t_t, *err(kg / ball, km / ball)),
                ("angle defect", t_a, *err(ka, None))]
        for meth, t, ek, eh in rows:
            print(f"{name:8s} {meth:14s} {t:9.3f} {ek:15.2e} {eh:15.2e}")
        print(f"{name:8s} speed ratio trimesh-ball / rusinkiewicz = {t_t / t_r:.1f}×, "
              f"accuracy ratio (K) = {rows[2][2] / rows[0][2]:.0f}×")
    # irregular mesh: a subdivided icosahedron squashed to an ellipsoid (closed)
    a, b, cc = 3.0, 2.0, 1.5
    print("ellipsoid (irregular icosphere), max relative error of K and H:")
    for sub in (3, 4, 5):
        m = trimesh.creation.icosphere(subdivisions=sub)
        v = np.asarray(m.vertices) * [a, b, cc]
        x, y, z = v.T
        q = x * x / a**4 + y * y / b**4 + z * z / cc**4
        kt = 1 / (a * a * b * b * cc * cc * q * q)
        ht = np.abs(x * x + y * y + z * z - a * a - b * b - cc * cc) / (2 * (a * b * cc) ** 2
                                                                        * q**1.5)
        es = Surface(v, np.asarray(m.faces))
        line = [f"  {es.n_vertices:6d} vertices"]
        for est, nrm in (("rusinkiewicz", "max"), ("rusinkiewicz", "jet"), ("jet", "max")):
            c = curvature(es, est, normals=nrm)
            line.append(f"{est}/{nrm}: K {np.abs(c.gaussian - kt).max() / kt.max():.2e} "
                        f"H {np.abs(c.mean - ht).max() / ht.max():.2e}")
        print("; ".join(line))
    # vertex normals for strip frames: degree-2 / degree-4 jets against trimesh's
    # (area-weighted face normals), on the same irregular ellipsoids
    print("ellipsoid normals, max angle error [deg] and time [s] (jet-4 includes the "
          "degree-2 fit it starts from):")
    for sub in (3, 4, 5):
        m = trimesh.creation.icosphere(subdivisions=sub)
        v = np.asarray(m.vertices) * [a, b, cc]
        ex = v / np.array([a * a, b * b, cc * cc])
        ex /= np.linalg.norm(ex, axis=1)[:, None]
        es = Surface(v, np.asarray(m.faces))

        def ang(n: Any, ex: Any = ex) -> float:
            return float(np.degrees(np.arccos(np.clip(np.abs((n * ex).sum(1)), 0, 1))).max())

        t2, n2 = _timed(lambda es=es: jet_normals(_fresh(es), 2))
        t4, n4 = _timed(lambda es=es: jet_normals(_fresh(es), 4))
        tt, nt = _timed(lambda v=v, m=m: trimesh.Trimesh(v, np.asarray(m.faces),
                                                         process=False).vertex_normals)
        print(f"  {es.n_vertices:6d} vertices: jet-2 {ang(n2):.2e} ({t2:.3f}); jet-4 "
              f"{ang(n4):.2e} ({t4:.3f}); trimesh {ang(nt):.2e} ({tt:.3f}); jet-4 is "
              f"{ang(nt) / ang(n4):.0f}× more accurate than trimesh, {t4 / tt:.0f}× slower")
    s = roof(resolution=2 * res)
    t_r, c = _timed(lambda: curvature(_fresh(s)))
    f = np.random.default_rng(0).integers(0, s.n_faces, 100_000)
    w = np.random.default_rng(1).dirichlet([1, 1, 1], 100_000)
    t_at, at = _timed(lambda: c.at(f, w))
    t_cj, _ = _timed(lambda: at.conjugate(np.tile([1.0, 0.3, 0.0], (100_000, 1))))
    print(f"roof {s.n_vertices} vertices: curvature {t_r:.3f} s; interpolation at 100k "
          f"points {t_at:.3f} s; conjugate directions at 100k points {t_cj:.3f} s")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 201)
