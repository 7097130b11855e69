"""Benchmark of tangent-developable panels on irregular and real meshes (issue 19).

For each case, in one run on this machine, the same curves go through
:func:`fabkit.strips.tangent_developable` three times through the public API:

* **paper** — the method as first landed (``conjugate="discrete"``: rulings from the
  interpolated vertex normals; ``optimize="free"``: the paper's per-panel step 4;
  ``gaps="fill"``: holes filled by interpolation);
* **start** — the defaults at the start of this stop (issue 19, second round): smoothed
  conjugate rulings, joint trim, holes filled by interpolation and those panels given
  the free step (``gaps="fill"`` is that path unchanged);
* **now** — the defaults: holes cut (``gaps="cut"``), rulings turned so the measured
  det(c′, r, r′) vanishes (:func:`fabkit.strips.conjugate.discrete_developable`).

Printed per case: seconds per panel (and the ratios), and the figures of issue 19's
goals: panel |K|max relative to the surface's |K|max (for the cylinder, whose K is 0,
relative to 1/R²), deviation from the surface and the largest seam gap / overlap
relative to the median panel width; as an independent check of developability the
largest non-planarity of a quad ``A_i B_i B_{i+1} A_{i+1}`` of the triangle strip (the
distance of its fourth corner from the plane of the other three) relative to the width;
the number of panels with deleted (filled) rulings, and under ``gaps="cut"`` the share
of the even curves' length left without panel (near-asymptotic or folding stretches).

Cases: a jittered cylinder and a jittered paraboloid (Delaunay of seeded random
points on the exact surface, as in the tests), and the real meshes
``tests/data/meshes/inspired_mesh.obj`` (libigl's roof, metres) and ``hypar.obj``
(a Rhino export, metres) with a parallel-transport pattern.

Run: ``python benchmarks/bench_tangent.py [--cases cyl para inspired hypar]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(HERE / "tests"))

from _meshes import cylinder, jittered, paraboloid  # noqa: E402

from fabkit import patterns  # noqa: E402
from fabkit import strips as S  # noqa: E402
from fabkit.geometry.surface import Surface  # noqa: E402
from fabkit.patterns import join_rays  # noqa: E402


def _rays(s, starts, direction, length):
    loc = s.locate(starts)
    d = np.tile(direction, (len(starts), 1))
    fw = s.trace_geodesics(loc.points, d, np.full(len(starts), length))
    bw = s.trace_geodesics(loc.points, -d, np.full(len(starts), length))
    return [join_rays(s, b, f) for f, b in zip(fw, bw)]


def case_cyl():
    R = 500.0
    s = jittered(cylinder(R, 1.6, 1000.0), 33, seed=7)
    zs = np.arange(-4, 5) * 100.0
    cs = _rays(s, np.stack([np.full_like(zs, R), 0 * zs, zs], 1), [0.0, 1.0, 0.0], 380.0)
    return s, cs, 200.0, 1.0 / R ** 2


def case_para():
    a, b = 2.5e-4, 1.0e-4
    s = jittered(paraboloid(2000.0, a, b), 33, seed=3)
    ys = np.arange(-4, 5) * 100.0
    cs = _rays(s, np.stack([0 * ys, ys, b * ys ** 2], 1), [1.0, 0.0, 0.0], 900.0)
    return s, cs, 200.0, 4 * a * b


def _real(name, width):
    s = Surface.load(HERE / "tests" / "data" / "meshes" / name, units="m")
    cs = patterns.parallel_transport(s, width=width).curves
    kmax = float(np.abs(np.asarray(s.curvature().gaussian)).max())
    return s, cs, 2 * width, kmax


CASES = {"cyl": case_cyl, "para": case_para,
         "inspired": lambda: _real("inspired_mesh.obj", 1.2),
         "hypar": lambda: _real("hypar.obj", 0.5)}


def _warp(t):
    A, B = t.left, t.right
    a, b, c = A[1:] - A[:-1], B[:-1] - A[:-1], B[1:] - A[:-1]
    n = np.cross(a, b)
    h = np.abs(np.einsum("ij,ij->i", c, n)) / np.maximum(np.linalg.norm(n, axis=1), 1e-300)
    return float(h.max()) if len(h) else 0.0


def _run(s, cs, w, kscale, **kw):
    t0 = time.perf_counter()
    td = S.tangent_developable(s, cs, width=w, **kw)
    dt = (time.perf_counter() - t0) / len(td)
    ev = S.evaluate(td, s)
    wd = float(np.median(np.concatenate([t.widths for t in td])))
    filled = [t for t in td if t.meta["deleted_rulings"] > 0]
    # length of the even curves without panel (cut holes, curves with no panel at all)
    total = sum(float(c.length) for c in cs[::2])
    covered = sum(t.meta["cut"]["spans"][t.meta["cut"]["index"]][1]
                  - t.meta["cut"]["spans"][t.meta["cut"]["index"]][0] for t in td)
    unc, tot = total - covered, total
    return {"s": dt, "n": len(td), "K": ev.abs_gaussian_max / kscale, "n_filled": len(filled),
            "dev": ev.deviation_max / wd, "gap": ev.max_gap / wd, "ovl": ev.max_overlap / wd,
            "warp": max(_warp(t) for t in td) / wd, "unc": unc / tot if tot else 0.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    ap.add_argument("--no-paper", action="store_true", help="skip the slow first-landed path")
    a = ap.parse_args()
    for name in a.cases:
        s, cs, w, kscale = CASES[name]()
        print(f"{name}: {s}, {len(cs)} curves, width {w:g} {s.units}, K scale {kscale:.3g}")
        runs = {}
        if not a.no_paper:
            runs["paper"] = _run(s, cs, w, kscale, conjugate="discrete", optimize="free",
                                 gaps="fill")
        runs["start"] = _run(s, cs, w, kscale, gaps="fill")
        runs["now"] = _run(s, cs, w, kscale)
        for label, r in runs.items():
            print(f"  {label:6s} {r['s']:.3f} s/panel ({r['n']} panels, {r['n_filled']} on curves "
                  f"with deleted rulings); |K|max/scale {r['K']:.3g}; quad warp/w {r['warp']:.2g}; "
                  f"deviation/w {r['dev']:.4f}; gap/w {r['gap']:.4f}, overlap/w "
                  f"{r['ovl']:.4f}; uncovered {100 * r['unc']:.1f} % of the curves")
        ratios = ", ".join(f"{lab}/now {r['s'] / runs['now']['s']:.1f}x"
                           for lab, r in runs.items() if lab != "now")
        print(f"  time per panel: {ratios}")


if __name__ == "__main__":
    main()
