"""Benchmark of tangent-developable panels on irregular and real meshes (issue 19).

For each case, in one run on this machine, the same curves go through
:func:`fabkit.strips.tangent_developable` twice through the public API:

* **before** — the method as it was (``conjugate="discrete"``: rulings from the
  interpolated vertex normals; ``optimize="free"``: the paper's per-panel step 4);
* **now** — the defaults (rulings from the smoothed tangent-plane field, joint trim
  optimisation; panels with deleted rulings also get the free step).

Printed per case: seconds per panel (and the ratio before/now), and the figures of
issue 19's goals: panel |K|max relative to the surface's |K|max (for the cylinder,
whose K is 0, relative to 1/R²), deviation from the surface and the largest seam
gap / overlap relative to the panel width, and the number of panels with deleted
rulings (where the tangent developable is not defined: near-asymptotic directions).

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


def _run(s, cs, w, kscale, **kw):
    t0 = time.perf_counter()
    td = S.tangent_developable(s, cs, width=w, **kw)
    dt = (time.perf_counter() - t0) / len(td)
    ev = S.evaluate(td, s)
    wd = float(np.median(np.concatenate([t.widths for t in td])))
    ok = [p for t, p in zip(td, ev.panels) if t.meta["deleted_rulings"] == 0]
    k_ok = max((p.abs_gaussian_max for p in ok), default=0.0) / kscale
    return {"s": dt, "n": len(td), "K": ev.abs_gaussian_max / kscale, "K_ok": k_ok,
            "n_ok": len(ok), "dev": ev.deviation_max / wd, "gap": ev.max_gap / wd,
            "ovl": ev.max_overlap / wd}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    a = ap.parse_args()
    for name in a.cases:
        s, cs, w, kscale = CASES[name]()
        print(f"{name}: {s}, {len(cs)} curves, width {w:g} {s.units}, K scale {kscale:.3g}")
        before = _run(s, cs, w, kscale, conjugate="discrete", optimize="free")
        now = _run(s, cs, w, kscale)
        for label, r in (("before", before), ("now", now)):
            print(f"  {label:6s} {r['s']:.3f} s/panel ({r['n']} panels); |K|max/scale "
                  f"{r['K']:.3g} (on the {r['n_ok']} panels without deleted rulings "
                  f"{r['K_ok']:.3g}); deviation/w {r['dev']:.4f}; gap/w {r['gap']:.4f}, "
                  f"overlap/w {r['ovl']:.4f}")
        print(f"  time per panel before/now: {before['s'] / now['s']:.1f}x")


if __name__ == "__main__":
    main()
