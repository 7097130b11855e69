"""Benchmark: evolution method (paper 1, §2.2) on the built-in roof at 34k faces (#26).

The case of issue #26: ``fabkit.patterns.evolve`` on ``roof(resolution=152)`` (34,126
faces), width 100 mm, tolerance 0.07 (goal: under 8 s). Measured in the same run:

- today's code through the public API (best of ``--repeat``; numba compiled before);
- the previous code (the fabkit package of each git revision of ``--baseline``: before
  #26's second wave, a band sub-mesh factorised for every curve, per-sample loops; and
  main before the coverage metric's bounded distances) in a fresh interpreter, same
  case, its runs alternating with today's (best of each); the ratio today / previous;
- the peer, potpourri3d doing the distance work the evolution does: one
  ``MeshSignedHeatSolver`` of the whole mesh (its factorisation included) and one
  signed-heat solve per curve of the result; the ratio says what the fitting
  (tracing, optimisation, isolines, metrics) costs on top of the distance solves.

Wall time depends on the machine's load (2 shared cores); CPU time is printed beside
it. Also prints the pattern's quality, so that a faster run can be seen to give the
same pattern.

Usage::

    PYTHONPATH=$PWD python benchmarks/bench_evolution.py [--resolution 152] [--width 100]
        [--tolerance 0.07] [--repeat 2] [--baseline e761706] [--no-baseline]
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np
from _common import run_at_revision  # benchmarks/ is on sys.path when a script runs

#: previous code, re-run in the same run: main before this wave's evolution work, and main
#: before the coverage metric asked only for distances within the half width
BASELINE_REVS = "e761706,4350f09"

_OLD = """
import json, time, warnings
warnings.simplefilter("ignore")
from fabkit import surfaces
from fabkit.patterns.pattern import evolve
evolve(surfaces.roof(resolution=30), width=400.0)  # compile numba first, as today's run
s = surfaces.roof(resolution={res})
t0, c0 = time.perf_counter(), time.process_time()
p = evolve(s, width={w}, tolerance={tau})
print(json.dumps({{"wall": time.perf_counter() - t0, "cpu": time.process_time() - c0,
                  "curves": len(p.curves), "breakpoints": p.metrics["n_breakpoints"],
                  "dev": p.metrics["width_deviation_max"]}}))
"""


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=152)
    ap.add_argument("--width", type=float, default=100.0)
    ap.add_argument("--tolerance", type=float, default=0.07)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline", default=BASELINE_REVS,
                    help="git revisions (comma-separated) of the previous code")
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--png", default="", help="also write a preview PNG here")
    args = ap.parse_args()

    import potpourri3d as pp3d

    from fabkit import surfaces
    from fabkit.geometry.distance import DistanceSolver
    from fabkit.patterns import evolve

    evolve(surfaces.roof(resolution=30), width=400.0)  # compile numba outside the timing
    s = surfaces.roof(resolution=args.resolution)
    print(f"surface: roof(resolution={args.resolution}), {s.n_faces} faces, {s.n_vertices} "
          f"vertices; width {args.width:g} mm, tolerance {args.tolerance:g}")
    rss0 = _rss_mb()
    best = (np.inf, np.inf)
    p = None
    revs = [] if args.no_baseline else [r for r in args.baseline.split(",") if r]
    old: dict[str, dict] = {}
    old_error: dict[str, str] = {}
    # today's and the previous code's runs alternate, so that both meet the same load
    for _ in range(args.repeat):
        s = surfaces.roof(resolution=args.resolution)  # fresh: no cached solver
        t0, c0 = time.perf_counter(), time.process_time()
        p = evolve(s, width=args.width, tolerance=args.tolerance)
        best = min(best, (time.perf_counter() - t0, time.process_time() - c0))
        for rev in revs:
            if rev in old_error:
                continue
            try:
                got = run_at_revision(rev, _OLD.format(
                    res=args.resolution, w=args.width, tau=args.tolerance))
                if rev not in old or got["wall"] < old[rev]["wall"]:
                    old[rev] = got
            except RuntimeError as exc:
                old_error[rev] = str(exc)
    assert p is not None
    t_evolve, c_evolve = best
    rss1 = _rss_mb()
    m = p.metrics
    nn = np.concatenate([p.nearest_widths(i) for i in range(len(p.curves))])
    nn = nn[np.isfinite(nn)]
    within = float(np.mean(np.abs(nn - args.width) / args.width <= args.tolerance))
    print(f"evolve (today, best of {args.repeat}): {t_evolve:.2f} s wall, {c_evolve:.2f} s "
          f"CPU; {len(p.curves)} curves, {m['n_breakpoints']} breakpoints, "
          f"{m['n_breakpoint_paths']} breakpoint paths, {m['n_traces']} geodesic traces, "
          f"distances on the {p.params['distance_domain']}")
    print(f"quality: {100 * within:.1f}% of samples within ±{100 * args.tolerance:g}% of the "
          f"width (nearest neighbour), max deviation {100 * m['width_deviation_max']:.2f}%, "
          f"coverage {100 * m['coverage']:.1f}%, {m['n_gaps']} gaps")
    print(f"memory: peak RSS {rss1:.0f} MB (before evolve {rss0:.0f} MB)")

    for rev in revs:
        if rev in old:
            o = old[rev]
            print(f"previous code ({rev}, fresh interpreter, best of {args.repeat}, "
                  f"alternating with today's runs): {o['wall']:.2f} s wall, {o['cpu']:.2f} s "
                  f"CPU; {o['curves']} curves, {o['breakpoints']} breakpoints, max deviation "
                  f"{100 * o['dev']:.2f}%; today / previous = {t_evolve / o['wall']:.2f}x "
                  f"wall, {c_evolve / o['cpu']:.2f}x CPU")
        else:
            print(f"previous code ({rev}): not measured ({old_error.get(rev, '?')})")

    # peer: potpourri3d alone doing the signed-heat solves of the whole mesh (a fresh
    # solver: its factorisation included, as the evolution's first solve pays it)
    solver = DistanceSolver.for_surface(s)
    curves_pts = [solver.surface_points(c.faces, c.barycentric) for c in p.curves]
    V, F = np.array(s.vertices), np.array(s.faces)
    t0, c0 = time.perf_counter(), time.process_time()
    peer = pp3d.MeshSignedHeatSolver(V, F)
    for pts in curves_pts:
        peer.compute_distance([pts], level_set_constraint="None")
    t_peer, c_peer = time.perf_counter() - t0, time.process_time() - c0
    print(f"peer (potpourri3d signed heat on the whole mesh, {len(curves_pts)} solves): "
          f"{t_peer:.2f} s wall, {c_peer:.2f} s CPU; evolve / peer = {t_evolve / t_peer:.2f}x "
          f"wall, {c_evolve / c_peer:.2f}x CPU")
    print(f"goal < 8 s wall: {'met' if t_evolve < 8 else 'NOT met'} (CPU {c_evolve:.1f} s; "
          "wall time depends on the machine's load)")
    if args.png:
        from fabkit.exporters.pattern_preview import preview
        preview(p, s, args.png)
        print(f"preview: {args.png}")


if __name__ == "__main__":
    main()
