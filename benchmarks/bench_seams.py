"""Benchmark: seam evaluation (gaps, overlaps, steps, coverage) of 316 binormal panels.

316 straightest geodesics across the built-in roof at ``--resolution`` (317: 149,784
faces, so each panel edge has several hundred samples), panels as wide as the curve
spacing, evaluated with :func:`fabkit.strips.evaluate` (the public call) and its seam
part alone. The seam part is compared with a naive reference written here: every
sample of one edge against every segment of the other (the all-pairs scan fabkit
used before the k-d tree of segment midpoints), on the same pairs, whose results must
agree.

Baseline: ``evaluate`` of this case with the code of main before this change took
BASELINE_S seconds, measured on BASELINE_DATE on this machine (2 cores shared with
other work, load average about 8 then: wall times were several times an idle
machine's); it is printed beside today's figure, not re-run. CPU time of the process
is printed beside wall time, since it depends less on the load.

The code of the git revisions PREVIOUS_REVS (before this wave; before the batched seams;
main before the compiled seams: batched curvature, grid locate, compiled crossings and
nearest rulings) is re-run in a fresh interpreter in the same run and its ratio printed
(``--previous`` picks them); CPU time of each part of evaluate is printed too. The first
evaluate on a surface also builds the grid of its compiled point location (once per
surface); its time is printed beside the best of the repeats.

Run: ``PYTHONPATH=$PWD /work/venv/bin/python benchmarks/bench_seams.py [--repeat 3]``
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from fabkit import strips as S
from fabkit.geometry.builtin import roof
from fabkit.geometry.geodesics import trace_geodesics

try:
    from fabkit.strips import evaluation as ST
except ImportError:  # the code of a previous revision, re-run by this script (panels())
    from fabkit.strips import strip as ST  # type: ignore[no-redef]

BASELINE_S = 199.9
BASELINE_DATE = "2026-12-17"
#: previous code re-run in the same run: main before #26's second wave, and main before
#: the batched seams (one k-d tree pair for all seams)
PREVIOUS_REVS = "e761706,4350f09,1890024"

_PREVIOUS = """
import json, sys, time
sys.path.insert(0, {bench!r})
from bench_seams import panels
from fabkit import strips as S
surf, ss, gap = panels({res}, {n})
surf.locate(ss[0].center[:2])
best = (1e300, 1e300)
for _ in range({repeat}):
    for s in ss:
        s.__dict__.pop("_ruled_cache", None)
    t0, c0 = time.perf_counter(), time.process_time()
    S.evaluate(ss, surf)
    best = min(best, (time.perf_counter() - t0, time.process_time() - c0))
print(json.dumps({{"wall": best[0], "cpu": best[1]}}))
"""


def panels(resolution: int, n: int) -> tuple:
    surf = roof(resolution=resolution)
    b = surf.bounds
    span = 0.9 * float(b[1, 1] - b[0, 1])
    gap = span / n
    ys = gap * (np.arange(n) - (n - 1) / 2)
    starts = np.stack([np.full(n, b[0, 0] * 0.999), ys, np.zeros(n)], 1)
    loc = surf.locate(starts)
    cs = trace_geodesics(surf, loc.points, np.tile([1.0, 0, 0], (n, 1)),
                         2.0 * float(b[1, 0] - b[0, 0]))
    return surf, S.strips_from_pattern(surf, cs, width=gap), gap


def naive_seam(a, b, surf) -> tuple[float, float, float, float, float]:
    """The all-pairs scan: every sample of ``a``'s facing edge against every segment
    of ``b``'s; returns (max gap, gap area, max overlap, overlap area, coverage)."""
    Ea, _ = ST._facing_edge(a, b)
    Eb, _ = ST._facing_edge(b, a)
    t = ST._unit(np.gradient(Ea, axis=0))
    loc = surf.locate(Ea)
    N = ST._unit(surf.normal_at(loc.faces, loc.barycentric))
    N = ST._unit(N - ST._dot(N, t)[:, None] * t)
    u = ST._unit(np.cross(N, t))
    u = np.where((ST._dot(u, Ea - a.center) < 0)[:, None], -u, u)
    wref = float(np.median(np.concatenate([a.widths, b.widths])))
    sig = np.einsum("nmj,nj->nm", Eb[None] - Ea[:, None], t)
    s1, s2 = sig[:, :-1], sig[:, 1:]
    cross = (s1 * s2 <= 0) & (s1 != s2)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.where(cross, s1 / (s1 - s2), 0.0)
    D = Eb[None, :-1] + lam[..., None] * (Eb[None, 1:] - Eb[None, :-1]) - Ea[:, None]
    dist = np.where(cross, np.linalg.norm(D, axis=2), np.inf)
    j = np.argmin(dist, axis=1)
    n = np.arange(len(j))
    tb = ST._unit(Eb[j + 1] - Eb[j])
    sbs = np.abs(np.einsum("nj,nj->n", tb, t)) >= math.cos(math.radians(30))
    found = np.isfinite(dist[n, j]) & (dist[n, j] <= 0.5 * wref) & sbs
    gap = np.where(found, np.einsum("nj,nj->n", D[n, j], u), np.nan)
    ok = np.isfinite(gap)
    dl = np.linalg.norm(np.diff(Ea, axis=0), axis=1)
    g = np.where(ok, gap, 0.0)
    gp, ov = np.maximum(g, 0.0), np.maximum(-g, 0.0)
    frac = (ok[:-1] & ok[1:]).astype(float) + ST._facing_fraction(Ea, t, Eb, ok)
    return (float(gp.max()), float(np.sum(frac * 0.5 * (gp[:-1] + gp[1:]) * dl)),
            float(ov.max()), float(np.sum(frac * 0.5 * (ov[:-1] + ov[1:]) * dl)),
            float(np.sum(frac * dl) / dl.sum()))


def best_of(fn, repeat):
    """Best wall time, the CPU time of that run, and the result."""
    best, out = (math.inf, math.inf), None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, (time.perf_counter() - t0, time.process_time() - c0))
    return best[0], best[1], out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=317)
    ap.add_argument("--panels", type=int, default=316)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--naive-pairs", type=int, default=40,
                    help="seams timed with the naive scan (it is slow; ratio per seam)")
    ap.add_argument("--previous", default=PREVIOUS_REVS,
                    help="git revisions (comma-separated) of previous code to time beside "
                         "('' to skip)")
    args = ap.parse_args()
    surf, ss, gap = panels(args.resolution, args.panels)
    pairs = ST._neighbour_pairs(ss)
    k = [len(s) for s in ss]
    print(f"{len(ss)} panels of width {gap:.4g} {surf.units} on {surf.n_faces} faces, "
          f"{min(k)}-{max(k)} rulings each, {len(pairs)} neighbour pairs")
    surf.locate(ss[0].center[:2])
    def fresh_evaluate():  # panels keep their ruled-surface terms: drop them, as new panels
        for s in ss:
            s.__dict__.pop("_ruled_cache", None)
        return S.evaluate(ss, surf)

    t0, c0 = time.perf_counter(), time.process_time()
    fresh_evaluate()  # builds the grid of the surface's point location
    t_first, c_first = time.perf_counter() - t0, time.process_time() - c0
    t_eval, c_eval, ev = best_of(fresh_evaluate, args.repeat)
    t_seams, c_seams, seams = best_of(lambda: [ST._seam(a, b, surf) for a, b in pairs],
                                      args.repeat)  # one seam at a time
    m = min(args.naive_pairs, len(pairs))
    t0 = time.perf_counter()
    ref = [naive_seam(a, b, surf) for a, b in pairs[:m]]
    t_naive = (time.perf_counter() - t0) * len(pairs) / max(m, 1)
    err = max(max(abs(x - y) for x, y in zip(
        (se.max_gap, se.gap_area, se.max_overlap, se.overlap_area, se.coverage), r))
        for se, r in zip(seams[:m], ref))
    print(f"evaluate (public): best {t_eval:.3f} s wall, {c_eval:.3f} s CPU   [goal < 2 s]  "
          f"baseline (main, measured {BASELINE_DATE}) {BASELINE_S:.1f} s  ratio "
          f"{t_eval / BASELINE_S:.3f}x")
    print(f"  first evaluate on this surface (builds its locate grid): {t_first:.3f} s wall, "
          f"{c_first:.3f} s CPU")
    for rev in [r for r in args.previous.split(",") if r]:
        from pathlib import Path

        from _common import run_at_revision
        try:
            old = run_at_revision(rev, _PREVIOUS.format(
                bench=str(Path(__file__).resolve().parent), res=args.resolution,
                n=args.panels, repeat=args.repeat))
            print(f"  previous code ({rev}, fresh interpreter): best "
                  f"{old['wall']:.3f} s wall, {old['cpu']:.3f} s CPU; today / previous = "
                  f"{t_eval / old['wall']:.2f}x wall, {c_eval / old['cpu']:.2f}x CPU")
        except RuntimeError as exc:
            print(f"  previous code ({rev}): not measured ({exc})")
    print(f"  seams one at a time: {t_seams:.3f} s wall, {c_seams:.3f} s CPU; naive all-pairs scan "
          f"(timed on {m} seams, scaled to {len(pairs)}): {t_naive:.2f} s; ratio "
          f"fabkit/naive {t_seams / t_naive:.3f}x")
    # where evaluate's time goes (CPU of each part, as evaluate runs them)
    for s in ss:
        s.__dict__.pop("_ruled_cache", None)
    c0 = time.process_time()
    ST._curvature_maxima(ss)
    c1 = time.process_time()
    edges = ST._facing_edges(pairs)
    c2 = time.process_time()
    allE = np.concatenate([e[0] for e in edges])
    loc = surf.locate(allE)
    N = np.asarray(surf.normal_at(loc.faces, loc.barycentric))
    c3 = time.process_time()
    ST._seams(pairs, edges, N)
    c4 = time.process_time()
    print(f"  parts (CPU): panel curvature {c1 - c0:.2f} s, facing edges {c2 - c1:.2f} s, "
          f"surface normals at {len(allE)} edge points (locate) {c3 - c2:.2f} s, "
          f"crossings and integrals of all seams at once {c4 - c3:.2f} s")
    print(f"  {len(ev.seams)} seams with coverage > 0; max gap {ev.max_gap:.3g}, max overlap "
          f"{ev.max_overlap:.3g} {surf.units}; largest difference from the naive scan "
          f"{err:.2e}")


if __name__ == "__main__":
    main()
