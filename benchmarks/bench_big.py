"""The stages a big pattern spends its time in, today against an earlier revision
(issue 19: "big patterns are slow").

In one run on this machine, through the public API, with the ``fabkit`` package of
today and of ``--base`` (default ``3cfa05a``, before the joint trim was evaluated for
all panels at once; :func:`_common.run_at_revision` exports it to a temporary folder):

* **panels** — :func:`fabkit.strips.strips_from_pattern`, tangent developables with
  binormal fills and the secant placement, on a corpus mesh refined for the width as
  the CLI refines it (the joint trim of all panels is in it);
* **coverage** — :func:`fabkit.strips.trim.panel_coverage` of those panels (the share
  of the surface under them must be the same);
* **layout** — :func:`fabkit.fabrication.layout.layout` of ``--parts`` short curved
  strips (200-1,500 mm by 500 mm, 20 vertices a long edge: the parts of a shell cut in
  many pieces) on 12 x 3 m sheets (the placements must be the same).

Prints seconds per stage for both and the ratio base / today.

    PYTHONPATH=. python benchmarks/bench_big.py [--base REV] [--parts N]
        [--case MESH UNITS WIDTH_MODEL ...]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import run_at_revision

ROOT = Path(__file__).resolve().parents[1]

PANELS = """
import json, time, warnings
import numpy as np
from fabkit import patterns, strips as S
from fabkit.geometry.refine import refine_for_width
from fabkit.geometry.surface import Surface
from fabkit.strips.trim import panel_coverage
warnings.simplefilter("ignore")
s = Surface.load({mesh!r}, units={units!r})
s, _ = refine_for_width(s, {width} / 2)
pat = patterns.evolve(s, width={width} / 2)
t = time.perf_counter()
td = S.strips_from_pattern(s, pat, {width}, method="tangent-developable", fill="binormal",
                           placement="secant")
t1 = time.perf_counter()
pc = panel_coverage(s, td, reach=0.5 * {width})
t2 = time.perf_counter()
print(json.dumps({{"panels": len(td), "panels_s": t1 - t, "coverage": pc["coverage"],
                  "coverage_s": t2 - t1}}))
"""

LAYOUT = """
import hashlib, json, time
import numpy as np
from fabkit.fabrication.flat_parts import FlatPanel
from fabkit.fabrication.layout import layout
rng = np.random.default_rng(1)
parts = []
for i in range({n}):
    L = rng.uniform(200, 1500); R = rng.uniform(3000, 30000) * rng.choice([-1, 1])
    t = np.linspace(-L / 2, L / 2, 20) / abs(R)
    a = np.column_stack([R * np.sin(t), R * (1 - np.cos(t))]) * np.array([1, np.sign(R)])
    nrm = np.column_stack([-np.sin(t), np.cos(t)])
    parts.append(FlatPanel(np.vstack([a + 250 * nrm, (a - 250 * nrm)[::-1]]), id=f"S{{i}}"))
t = time.perf_counter()
sheets = layout(parts, sheet=(12000.0, 3000.0), margin=10.0, spacing=5.0)
dt = time.perf_counter() - t
h = hashlib.sha1()
for sh in sheets:
    for p in sh.parts:
        h.update(p.id.encode()); h.update(np.round(np.asarray(p.outline), 6).tobytes())
print(json.dumps({{"sheets": len(sheets), "layout_s": dt, "digest": h.hexdigest()}}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="3cfa05a")
    ap.add_argument("--parts", type=int, default=500)
    ap.add_argument("--case", nargs=3, action="append", metavar=("MESH", "UNITS", "WIDTH"),
                    help="a mesh of tests/data/meshes, its units and the panel width in "
                         "model units (default: the roof at 1.2 m and the mountain patch "
                         "at 2 cm)")
    a = ap.parse_args()
    cases = a.case or [["inspired_mesh.obj", "m", "1.2"], ["mountain_patch.obj", "cm", "2.0"]]
    for mesh, units, width in cases:
        code = PANELS.format(mesh=str(ROOT / "tests/data/meshes" / mesh), units=units,
                             width=float(width))
        now = run_at_revision("HEAD", code)
        base = run_at_revision(a.base, code)
        print(f"{mesh} at {width} {units}: {now['panels']} panels (base {base['panels']})")
        for stage in ("panels", "coverage"):
            print(f"  {stage:9s} base {base[stage + '_s']:8.2f} s  today {now[stage + '_s']:8.2f} s"
                  f"  ratio {base[stage + '_s'] / now[stage + '_s']:6.1f}x")
        print(f"  coverage  base {base['coverage']:.5f}  today {now['coverage']:.5f}")
    code = LAYOUT.format(n=a.parts)
    now = run_at_revision("HEAD", code)
    base = run_at_revision(a.base, code)
    print(f"layout of {a.parts} strips: base {base['layout_s']:.1f} s, today "
          f"{now['layout_s']:.1f} s, ratio {base['layout_s'] / now['layout_s']:.1f}x; sheets "
          f"{base['sheets']} / {now['sheets']}; same placements: "
          f"{base['digest'] == now['digest']}")
    print(json.dumps({"base": a.base}))


if __name__ == "__main__":
    main()
