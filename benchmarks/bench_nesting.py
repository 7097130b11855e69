"""Sheet utilisation before / after filling sheets (fabkit.fabrication.layout, ``fill``).

Runs the README's demo job (examples/job.toml: roof.obj in 140 mm plywood strips) and
two origami jobs (examples/jobs/miura-small.toml; the default Miura on small
sheets), reads the cut parts back from the
written DXF sheets (outlines by their FABKIT extended data, shrunk by half the kerf to
the nominal part), and lays them out again on the job's sheet with the rectangle
packer alone (``fill=False``, what runs did before) and with the true-shape filling
(``fill=True``). Prints sheets, utilisation per sheet and the time of each.

    PYTHONPATH=. python benchmarks/bench_nesting.py [--quick]

``--quick`` replaces the demo job by the small built-in roof job
(examples/jobs/roof-small.toml). Last, 60 long curved strips with a vertex per ruling
(0.8-6 m, 500 mm wide, 200 vertices a long edge) on 12 x 3 m plate, the parts of a
building-sized shell: the filling's search had tried every outline vertex against every
corner of the placed parts (over 10 minutes here before; now under a minute, most of
it sparrow's re-nesting).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import ezdxf
import numpy as np
from shapely.geometry import Polygon

from fabkit.exporters.dxf import stroke_tags
from fabkit.fabrication.flat_parts import FlatPanel
from fabkit.fabrication.layout import layout, layout_summary
from fabkit.run.jobs import load_jobs, parse_jobs
from fabkit.run.pipeline import run_job

ROOT = Path(__file__).resolve().parents[1]


def parts_from_dxf(folder: Path, kerf: float) -> list[FlatPanel]:
    parts = []
    for f in sorted((folder / "sheets").glob("*_[0-9][0-9].dxf")):
        for e in ezdxf.readfile(f).modelspace().query('LWPOLYLINE[layer=="CUT"]'):
            tags = stroke_tags(e)
            if tags.get("role") != "outline":
                continue
            poly = Polygon([tuple(p) for p in e.get_points("xy")])
            if kerf:
                poly = poly.buffer(-kerf / 2, join_style="mitre")
            parts.append(FlatPanel(np.asarray(poly.exterior.coords)[:-1], id=tags["part"]))
    return parts


def measure(name: str, job_file: Path | dict, sizes: tuple[tuple[float, float], ...] = ()
            ) -> None:
    job = load_jobs(job_file)[0] if isinstance(job_file, Path) else \
        parse_jobs(job_file, "bench")[0]
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        run_job(job, Path(tmp) / "out")
        print(f"{name}: run {time.perf_counter() - t:.1f} s")
        parts = parts_from_dxf(Path(tmp) / "out", job.sheet.kerf)
    sh = job.sheet
    for size in (tuple(sh.size), *sizes):
        relayout(parts, size, sh.margin, sh.spacing, sh.kerf)


def relayout(parts: list[FlatPanel], size: tuple[float, float], margin: float,
             spacing: float, kerf: float) -> None:
    area = sum(p.area for p in parts)
    print(f"  {len(parts)} parts, {area / 1e6:.3f} m² of parts; sheet {size[0]:g} x "
          f"{size[1]:g} mm = {size[0] * size[1] / 1e6:.3f} m² "
          f"(by area: {area / (size[0] * size[1]):.2f} sheets)")
    res = {}
    for fill in (False, True):
        t = time.perf_counter()
        sheets = layout(parts, sheet=size, margin=margin, spacing=spacing,
                        kerf=kerf, fill=fill)
        dt = time.perf_counter() - t
        s = layout_summary(sheets)
        res[fill] = s
        print(f"  fill={fill!s:5}: {s['sheets']} sheet(s), utilisation "
              f"{[round(u, 3) for u in s['utilisation']]}, total "
              f"{s['total_utilisation']:.3f}, {dt:.2f} s")
    print(f"  total utilisation after / before: "
          f"{res[True]['total_utilisation'] / res[False]['total_utilisation']:.2f}x, sheets "
          f"{res[False]['sheets']} -> {res[True]['sheets']}")


def long_strips(n: int = 60, per_edge: int = 200) -> None:
    rng = np.random.default_rng(1)
    parts = []
    for i in range(n):
        length, radius = rng.uniform(800, 6000), rng.uniform(3000, 30000) * rng.choice([-1, 1])
        t = np.linspace(-0.5, 0.5, per_edge) * length / radius
        c = np.column_stack([radius * np.sin(t), radius * (1 - np.cos(t))])
        nrm = np.column_stack([-np.sin(t), np.cos(t)])
        parts.append(FlatPanel(np.vstack([c + 250.0 * nrm, (c - 250.0 * nrm)[::-1]]),
                               id=f"S{i}"))
    print(f"long strips: {n} curved strips, {2 * per_edge} vertices each")
    relayout(parts, (12000.0, 3000.0), 10.0, 5.0, 0.0)


def main() -> None:
    quick = "--quick" in sys.argv
    demo = ROOT / "examples" / ("jobs/roof-small.toml" if quick else "job.toml")
    measure("panels (README demo)" if not quick else "panels (roof-small)", demo)
    measure("origami (miura-small)", ROOT / "examples" / "jobs" / "miura-small.toml")
    # the default Miura generator (4 x 6 facets, 48 layer parts) on smaller sheets
    measure("origami (default miura 4x6)",
            {"name": "m46", "kind": "origami", "origami": {"thickness": 4, "frames": 3},
             "sheet": {"size": [1000, 600], "kerf": 0.2},
             "outputs": {"formats": ["dxf"]}}, sizes=((700, 450), (800, 500), (600, 400)))
    long_strips()


if __name__ == "__main__":
    main()
