"""Benchmark: batch straightest-geodesic tracing against potpourri3d's tracer.

400 geodesics of length 3 on a 317 × 317-vertex roof (199,712 faces) scaled to
7 × 7 model units, so that a length of 3 is ~200 face steps. Random start faces,
barycentrics and directions with a fixed seed. fabkit's batch tracer
(``trace_geodesics``, each engine, starts given as face + barycentrics, and the
default engine with starts given as xyz points that it locates) and the numba walk
kernel alone, against ``potpourri3d.GeodesicTracer.
trace_geodesic_from_face`` looped over the same starts, in the same process.
Each timing is the best of ``--repeat`` rounds, each round running every variant
once (interleaved). Prints both times, the ratio, points per second and peak
memory; end points of rays that meet no vertex and no boundary are compared
(potpourri3d is a valid oracle there).

Also: the cylinder helix check at 400 × 400 (deviation of the unrolled trace
from a straight line, relative to its length).

Run: ``/work/venv/bin/python benchmarks/bench_trace.py [--repeat 7]``
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc

import numpy as np
import potpourri3d as pp3d

from fabkit.geometry._kernels import numba_walk_kernel, run_walk_kernel
from fabkit.geometry.builtin import cylinder, roof
from fabkit.geometry.curves import Location
from fabkit.geometry.geodesic_starts import _start_state
from fabkit.geometry.geodesics import frames, trace_geodesic, trace_geodesics


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--rays", type=int, default=400)
    ap.add_argument("--length", type=float, default=3.0)
    args = ap.parse_args()

    s = roof(length=7.0, width=7.0, height=2.1, resolution=317)
    t = time.perf_counter()
    frames(s)
    t_pre = time.perf_counter() - t
    print(f"mesh: {s.n_faces} faces, {s.n_vertices} vertices, mean edge {s.mean_edge_length:.4g}")
    rng = np.random.default_rng(20261212)
    n, L = args.rays, args.length
    fi = rng.integers(0, s.n_faces, n)
    w = rng.dirichlet([1.0, 1.0, 1.0], n)
    ang = rng.uniform(0, 2 * np.pi, n)
    d = np.stack([np.cos(ang), np.sin(ang), np.zeros(n)], 1)
    nf = s.face_normals[fi]
    d -= np.einsum("ij,ij->i", d, nf)[:, None] * nf  # potpourri3d: |direction| = length
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    loc = Location(fi, w, s.point_at(fi, w), np.zeros(n))

    V, F = np.array(s.vertices), np.array(s.faces)
    t = time.perf_counter()
    tracer = pp3d.GeodesicTracer(V, F)
    t_pre_pp = time.perf_counter() - t
    print(f"precompute: fabkit frames {t_pre * 1e3:.1f} ms, potpourri3d tracer "
          f"{t_pre_pp * 1e3:.1f} ms (once per surface, not in the timings below)")

    def run_pp():
        return [tracer.trace_geodesic_from_face(int(fi[i]), w[i], d[i] * L) for i in range(n)]

    engines = ["numpy", "numba"]
    xyz = s.point_at(fi, w)
    trace_geodesics(s, loc, d, L, engine="numba")  # JIT compile / load cache
    s.locate(xyz[:2])  # the surface's locator is built once, like the frames
    fr = frames(s)
    st = _start_state(s, fr, loc, d, 1e-9)
    kernel = numba_walk_kernel()

    def run_kernel():
        return run_walk_kernel(kernel, fr, st[0], st[1], st[2], st[3], np.full(n, L), 1e-9,
                               10**7)

    def with_frames():  # what a caller that reads every frame pays
        cs = trace_geodesics(s, xyz, d, L)
        return [(c.tangents, c.normals) for c in cs]

    # interleaved: each repeat runs every variant once, so a change of machine load
    # hits all of them alike (this machine is shared)
    cases = {"pp3d": run_pp, "kernel": run_kernel, "xyz": lambda: trace_geodesics(s, xyz, d, L),
             "frames": with_frames, "locate": lambda: s.locate(xyz)}
    for eng in engines:
        cases[eng] = lambda e=eng: trace_geodesics(s, loc, d, L, engine=e)
    times: dict[str, list[float]] = {k: [] for k in cases}
    outs: dict[str, object] = {}
    for _ in range(args.repeat):
        for name, fn in cases.items():
            t0 = time.perf_counter()
            outs[name] = fn()
            times[name].append(time.perf_counter() - t0)

    def bm(name):
        return min(times[name]), float(np.median(times[name]))

    ref = outs["pp3d"]
    t_pp, med_pp = bm("pp3d")
    results = {eng: (*bm(eng), outs[eng]) for eng in engines}
    t_xyz, med_xyz = bm("xyz")
    t_k, _ = bm("kernel")
    t_fr, med_fr = bm("frames")
    t_loc, _ = bm("locate")

    npts_pp = sum(len(r) for r in ref)
    print(f"potpourri3d loop : best {t_pp * 1e3:8.1f} ms  median {med_pp * 1e3:8.1f} ms  "
          f"{npts_pp / t_pp:,.0f} points/s")
    for eng in engines:
        tb, tm, curves = results[eng]
        npts = sum(len(c) for c in curves)
        print(f"fabkit {eng:5s}     : best {tb * 1e3:8.1f} ms  median {tm * 1e3:8.1f} ms  "
              f"{npts / tb:,.0f} points/s  ratio fabkit/pp3d {tb / t_pp:5.2f}x (best) "
              f"{tm / med_pp:5.2f}x (median)")
    print(f"public API, starts as xyz points (located): best {t_xyz * 1e3:8.1f} ms  median "
          f"{med_xyz * 1e3:8.1f} ms  ratio fabkit/pp3d {t_xyz / t_pp:5.2f}x (best) "
          f"{med_xyz / med_pp:5.2f}x (median)  [goal <= 0.5x, stretch 0.3x]")
    print(f"public API, xyz starts, then every curve's tangents and normals read: best "
          f"{t_fr * 1e3:8.1f} ms  median {med_fr * 1e3:8.1f} ms  ratio fabkit/pp3d "
          f"{t_fr / t_pp:5.2f}x (best) {med_fr / med_pp:5.2f}x (median) (potpourri3d gives "
          "points only)")
    print(f"  of which Surface.locate of the {n} starts: best {t_loc * 1e3:.1f} ms; numba walk "
          f"kernel alone: best {t_k * 1e3:.1f} ms ({t_k / t_pp:.2f}x pp3d); the rest is "
          "the start state, xyz of the samples and the curve objects (frames are read lazily)")
    curves = results["numba"][2]
    steps = np.array([len(c) - 1 for c in curves])
    print(f"face steps per ray: mean {steps.mean():.0f}, min {steps.min()}, max {steps.max()}; "
          f"hit boundary {sum(c.hit_boundary for c in curves)}, "
          f"vertex events {sum(c.meta['vertex_events'] for c in curves)}")
    errs = [np.linalg.norm(c.points[-1] - r[-1]) for c, r in zip(curves, ref)
            if not c.hit_boundary and c.meta["vertex_events"] == 0]
    print(f"end points vs potpourri3d ({len(errs)} rays without vertex/boundary): max "
          f"{max(errs):.2e}, relative to length {max(errs) / L:.2e}")
    same = all(np.allclose(a.points, b.points, atol=1e-12, rtol=0)
               for a, b in zip(results["numpy"][2], curves))
    print(f"numpy and numba engines give the same samples: {same}")

    tracemalloc.start()
    trace_geodesics(s, loc, d, L, engine="numba")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.reset_peak()
    trace_geodesics(s, loc, d, L, engine="numpy")
    _, peak_np = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak traced memory of one batch: numba {peak / 2**20:.1f} MiB, numpy "
          f"{peak_np / 2**20:.1f} MiB; process max RSS {rss:.0f} MiB")

    # cylinder helix at 400 x 400: unrolled (R·phi, z) must be a straight line
    cyl = cylinder(radius=1.0, height=2.0, angle=3.0, resolution=400)
    t0 = -1.2
    c = trace_geodesic(cyl, [np.cos(t0), np.sin(t0), -0.9], [-np.sin(t0), np.cos(t0), 0.6], 3.0)
    u = np.arctan2(c.points[:, 1], c.points[:, 0])
    A = np.stack([u, np.ones_like(u)], 1)
    coef, *_ = np.linalg.lstsq(A, c.points[:, 2], rcond=None)
    dev = float(np.abs(A @ coef - c.points[:, 2]).max() / np.sqrt(1 + coef[0] ** 2))
    print(f"cylinder 400x400 helix: deviation from straight line {dev / c.length:.2e} of "
          f"length ({len(c)} samples)")


if __name__ == "__main__":
    main()
