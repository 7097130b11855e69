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
  det(c′, r, r′) vanishes (:func:`fabkit.strips.conjugate.discrete_developable`);
* **secant** — the defaults with ``placement="secant"``: each panel offset along its
  normals by the midpoint of its signed distances to the surface, so that it cuts the
  surface (:mod:`fabkit.strips.placement`); printed with its deviation, gap and overlap
  as ratios to **now**;
* **fit** — ``placement="fit"``: the secant panels' trims then fitted to the surface
  all together (:mod:`fabkit.strips.fit`), taken only when no worse; printed as ratios
  to **secant**, with what the fit reached whether taken or not.

Printed per case: seconds per panel (and the ratios), and the figures of issue 19's
goals: panel |K|max relative to the surface's |K|max (for the cylinder, whose K is 0,
relative to 1/R²), deviation from the surface and the largest seam gap / overlap
relative to the median panel width; as an independent check of developability the
largest non-planarity of a quad ``A_i B_i B_{i+1} A_{i+1}`` of the triangle strip (the
distance of its fourth corner from the plane of the other three) relative to the width;
the number of panels with deleted (filled) rulings, and under ``gaps="cut"`` the share
of the even curves' length left without panel (near-asymptotic or folding stretches).

For **now** a ``where:`` line says where the deviation sits (:func:`_where`; every
panel with ``--where``): at the trims or the centre, next to a cut hole or not, and its
ratio to the geometric minimum κ_n(r)·v²/2 of a straight ruling tangent to Φ at the
curve — with the width at which the worst panel would meet 1 %.

Cases: a jittered cylinder and a jittered paraboloid (Delaunay of seeded random
points on the exact surface, as in the tests), and the real meshes
``tests/data/meshes/inspired_mesh.obj`` (libigl's roof, metres) and ``hypar.obj``
(a Rhino export, metres) with a parallel-transport pattern, each refined for the curve
spacing as ``fabkit panels`` refines it (:func:`fabkit.geometry.refine.refine_for_width`).

Run: ``python benchmarks/bench_tangent.py [--cases cyl para inspired hypar] [--no-paper]
[--where] [--scale F] [--anchor A or none]``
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
from fabkit.geometry.refine import refine_for_width  # noqa: E402
from fabkit.geometry.surface import Surface  # noqa: E402
from fabkit.patterns import join_rays  # noqa: E402
from fabkit.strips.strip import ACROSS, _distances  # noqa: E402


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
    # refined for the curve spacing as ``fabkit panels`` does (the hypar's 81 vertices:
    # its facets sag 21.6 mm under a smooth panel, 2 % of the width)
    s, _ = refine_for_width(s, width)
    cs = patterns.parallel_transport(s, width=width).curves
    kmax = float(np.abs(np.asarray(s.curvature().gaussian)).max())
    return s, cs, 2 * width, kmax


#: pattern width of the real meshes (times ``--scale``)
SCALE = [1.0]

CASES = {"cyl": case_cyl, "para": case_para,
         "inspired": lambda: _real("inspired_mesh.obj", 1.2 * SCALE[0]),
         "hypar": lambda: _real("hypar.obj", 0.5 * SCALE[0])}


def _warp(t):
    A, B = t.left, t.right
    a, b, c = A[1:] - A[:-1], B[:-1] - A[:-1], B[1:] - A[:-1]
    n = np.cross(a, b)
    h = np.abs(np.einsum("ij,ij->i", c, n)) / np.maximum(np.linalg.norm(n, axis=1), 1e-300)
    return float(h.max()) if len(h) else 0.0


def _where(td, s):
    """Where each panel's deviation sits, against the geometric minimum of a straight
    ruling: a ruling tangent to Φ at the curve leaves it by κ_n(r)·v²/2 at distance v
    (κ_n the normal curvature along the ruling, from the jet estimate at the curve).

    Per panel: its own median width ``w``; the largest deviation ``dev`` (points over
    Φ's boundary left out, as in :func:`fabkit.strips.evaluate`) and where it is —
    ``f`` = |v| / the ruling's half-length on that side (1: at the trim), ``hole`` = the
    ruling is within two of a cut end (``gaps="cut"``); ``ratio`` = the median over
    rulings of (largest deviation on the ruling) / (κ_n·v²/2 at its far end), ≈ 1 when
    the deviation is the geometric minimum (over the rulings whose bound is at least a
    tenth of the panel's deviation; NaN where none is: κ_n ≈ 0, as on a cylinder, and
    the deviation is the faceting of the mesh); ``centre`` = the largest distance of the
    centre line from Φ (the sag of the mesh's facets under the smoothed curve, e²κ/8 for
    edges e, and the drift of :func:`fabkit.strips.conjugate.smooth_conjugate`);
    ``w1`` = the width at which the panel would meet 1 % if the
    deviation stays that minimum (dev/w ∝ w); ``any`` = a lower bound for *any*
    developable panel with rulings this long, relative to ``w``: a straight segment of
    length L within δ of Φ, where every normal curvature is at least κ_min
    (min(|κ1|, |κ2|) where K > 0, else 0, least over the ruling's sample points),
    needs δ ≥ κ_min·L²/16 (half the sagitta of the normal section) — the largest over
    the panel's rulings.
    """
    cv = s.curvature(estimator="jet")
    rows = []
    for t in td:
        p, A, B = np.asarray(t.center), np.asarray(t.left), np.asarray(t.right)
        k = len(p)
        d, over, _, _ = _distances(s, t)
        d = np.where(over, 0.0, d).reshape(k, len(ACROSS))
        pts = A[:, None] * (1 - ACROSS[None, :, None]) + B[:, None] * ACROSS[None, :, None]
        v = np.linalg.norm(pts - p[:, None], axis=2)
        vl, vr = np.linalg.norm(A - p, axis=1), np.linalg.norm(B - p, axis=1)
        side = np.where(ACROSS[None, :] * (vl + vr)[:, None] < vl[:, None], vl[:, None],
                        vr[:, None])
        lc = s.locate(p)
        r = (A - B) / np.maximum(np.linalg.norm(A - B, axis=1), 1e-300)[:, None]
        kn = np.abs(cv.at(lc.faces, lc.barycentric).normal_curvature(r))
        bound = 0.5 * kn * np.maximum(vl, vr) ** 2
        j, q = np.unravel_index(int(np.argmax(d)), d.shape)
        wk = float(np.median(vl + vr))
        dev = float(d.max())
        cut = t.meta.get("cut", {})
        hole = cut.get("pieces", 1) > 1 and (
            (j < 2 and cut.get("index", 0) > 0)
            or (j >= k - 2 and cut.get("index", 0) < cut.get("pieces", 1) - 1)
            or (j < 2 and cut["spans"][cut["index"]][0] > 1e-9)
            or (j >= k - 2 and cut["spans"][cut["index"]][1] < cut["curve_length"] - 1e-9))
        lp = s.locate(pts.reshape(-1, 3))
        ca = cv.at(lp.faces, lp.barycentric)
        kmin = np.where(np.asarray(ca.k1) * np.asarray(ca.k2) > 0,
                        np.minimum(np.abs(ca.k1), np.abs(ca.k2)), 0.0).reshape(k, len(ACROSS))
        lower = float((np.nan_to_num(kmin).min(1) * (vl + vr) ** 2 / 16).max())
        big = bound > 0.1 * dev  # rulings whose bound is not lost in the faceting
        ratio = float(np.median(d.max(1)[big] / bound[big])) if big.any() else float("nan")
        rows.append({"id": t.id, "curve": t.meta.get("curve_index"), "k": k, "w": wk,
                     "wmax": float((vl + vr).max()), "dev": dev, "dev_w": dev / wk,
                     "f": float(v[j, q] / max(side[j, q], 1e-300)), "hole": bool(hole),
                     "ratio": ratio, "centre": float(np.asarray(lc.distance).max()),
                     "w1": wk * 0.01 / max(dev / wk, 1e-300), "any": lower / wk})
    return rows


def _print_where(rows, units, full, label="where"):
    if full:
        for r in rows:
            print(f"    {r['id']:>4s} c{r['curve']}: {r['k']} rulings, w {r['w']:.3g} (max "
                  f"{r['wmax']:.3g}) {units}; dev {r['dev']:.3g} = {100 * r['dev_w']:.2f} % of "
                  f"its w at f={r['f']:.2f}{' next to a hole' if r['hole'] else ''}; "
                  f"dev/(κ_n v²/2) {r['ratio']:.2f}; centre {r['centre']:.2g}; 1 % at "
                  f"w ≤ {r['w1']:.3g}")
    worst = max(rows, key=lambda r: r["dev_w"])
    at_end = sum(r["f"] > 0.9 for r in rows)
    ratios = np.array([r["ratio"] for r in rows if np.isfinite(r["ratio"])] or [np.nan])
    print(f"  {label}: max dev/own w {100 * worst['dev_w']:.2f} % ({worst['id']}, w "
          f"{worst['w']:.3g}, max {worst['wmax']:.3g} {units}); the max at the trim (f > 0.9) "
          f"on {at_end}/{len(rows)} panels, next to a hole on "
          f"{sum(r['hole'] for r in rows)}; dev/(κ_n v²/2) median "
          f"{np.median(ratios):.2f} (panels {ratios.min():.2f}–{ratios.max():.2f}); centre "
          f"off Φ ≤ {max(r['centre'] for r in rows):.2g} {units}; 1 % of own w needs w ≤ "
          f"{min(r['w1'] for r in rows):.3g} {units} (worst panel); any developable with "
          f"these rulings ≥ {100 * max(r['any'] for r in rows):.2f} % of own w "
          f"({max(rows, key=lambda r: r['any'])['id']}: κ_min·L²/16)")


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
    return {"td": td, "s": dt, "n": len(td), "K": ev.abs_gaussian_max / kscale,
            "n_filled": len(filled),
            "dev": ev.deviation_max / wd, "gap": ev.max_gap / wd, "ovl": ev.max_overlap / wd,
            "warp": max(_warp(t) for t in td) / wd, "unc": unc / tot if tot else 0.0}


def _x(a, b):
    """``a / b`` as a ratio, or both values where ``b`` is (almost) zero (below 1e-9 of
    the width: no gap or overlap to compare)."""
    return f"{a / b:.2f}x" if b > 1e-9 else f"({a:.2g}/{b:.2g})"


def _wd(td):
    return float(np.median(np.concatenate([t.widths for t in td])))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    ap.add_argument("--no-paper", action="store_true", help="skip the slow first-landed path")
    ap.add_argument("--where", action="store_true", help="print the deviation of every panel")
    ap.add_argument("--anchor", default=None,
                    help="'now', 'secant' and 'fit' with tangent_developable(anchor=...): the "
                         "centre line held to the surface over this many kernel widths "
                         "(default: the library's); 'none': the free zero-mean integral")
    ap.add_argument("--scale", type=float, default=1.0,
                    help="pattern width of the real meshes times this (the width scan of the "
                         "'1 %% at w <=' figure)")
    a = ap.parse_args()
    SCALE[0] = a.scale
    for name in a.cases:
        s, cs, w, kscale = CASES[name]()
        print(f"{name}: {s}, {len(cs)} curves, width {w:g} {s.units}, K scale {kscale:.3g}")
        runs = {}
        if not a.no_paper:
            runs["paper"] = _run(s, cs, w, kscale, conjugate="discrete", optimize="free",
                                 gaps="fill")
        runs["start"] = _run(s, cs, w, kscale, gaps="fill")
        ak = {} if a.anchor is None else {
            "anchor": None if a.anchor.lower() == "none" else float(a.anchor)}
        runs["now"] = _run(s, cs, w, kscale, **ak)
        runs["secant"] = _run(s, cs, w, kscale, placement="secant", **ak)
        runs["fit"] = _run(s, cs, w, kscale, placement="fit", **ak)
        for label, r in runs.items():
            print(f"  {label:6s} {r['s']:.3f} s/panel ({r['n']} panels, {r['n_filled']} on curves "
                  f"with deleted rulings); |K|max/scale {r['K']:.3g}; quad warp/w {r['warp']:.2g}; "
                  f"deviation/w {r['dev']:.4f}; gap/w {r['gap']:.4f}, overlap/w "
                  f"{r['ovl']:.4f}; uncovered {100 * r['unc']:.1f} % of the curves")
        _print_where(_where(runs["now"]["td"], s), s.units, a.where)
        _print_where(_where(runs["secant"]["td"], s), s.units, a.where, "where (secant)")
        sec, now = runs["secant"], runs["now"]
        print(f"  secant/now: deviation {_x(sec['dev'], now['dev'])}, gap "
              f"{_x(sec['gap'], now['gap'])}, overlap {_x(sec['ovl'], now['ovl'])}")
        rep = runs["fit"]["td"][0].meta["placement"]["fit"]
        fit = runs["fit"]
        print(f"  fit/secant: deviation {_x(fit['dev'], sec['dev'])}, gap "
              f"{_x(fit['gap'], sec['gap'])}, overlap {_x(fit['ovl'], sec['ovl'])} (the fit "
              f"{'taken' if rep['taken'] else 'not taken'}; fitted: deviation/w "
              f"{rep['figures']['fitted']['deviation_max'] / _wd(runs['fit']['td']):.4f}, gap/w "
              f"{rep['figures']['fitted']['max_gap'] / _wd(runs['fit']['td']):.4f}, overlap/w "
              f"{rep['figures']['fitted']['max_overlap'] / _wd(runs['fit']['td']):.4f})")
        ratios = ", ".join(f"{lab}/now {r['s'] / runs['now']['s']:.1f}x"
                           for lab, r in runs.items() if lab != "now")
        print(f"  time per panel: {ratios}")


if __name__ == "__main__":
    main()
