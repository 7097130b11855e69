"""Corpus benchmark (issue #18): public freeform meshes through ``fabkit run``, each in
its own process, printing wall time, CPU time, peak memory and the run's coverage.

The small meshes of tests/data/meshes run at production widths (the suite runs them
wide, for speed); the large originals (files over the 300 KB the repository keeps) are
read from a folder given with ``--large DIR`` holding the files named in ``LARGE``
(their origin is in tests/data/meshes/README.md); missing ones are listed and skipped.

Usage::

    python benchmarks/bench_corpus.py [--large DIR] [--only NAME ...]

The suite's CLI assertions (exit 0, pattern coverage ≥ 0.95, overhang ≤ 1 mm, closed DXF
outlines in mm) on the corpus meshes too slow for the ten-minute suite::

    python -m pytest -m corpus_large tests/test_corpus.py
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DATA = HERE.parent / "tests" / "data" / "meshes"
COIL = "6m x 1.25m"

#: name, file, units, width, thickness, material, sheet
SMALL = [
    ("hypar", "hypar.obj", "m", "400mm", "4mm", "plywood", "2440x1220"),
    ("tubemesh", "tubemesh.off", "m", "800mm", "2mm", "aluminium_5754", COIL),
    ("inspired", "inspired_mesh.obj", "m", "800mm", "2mm", "aluminium_5754", COIL),
    ("lilium", "lilium.obj", "m", "120mm", "3mm", "plywood", "2440x1220"),
    ("igloo", "igloo.obj", "m", "150mm", "3mm", "plywood", "2440x1220"),
    ("halftunnel", "halftunnel.off", "m", "600mm", "2mm", "aluminium_5754", COIL),
    ("minimal", "minimal_surface_part.obj", "m", "80mm", "2mm", "plywood", "2440x1220"),
    ("mountain_patch", "mountain_patch.obj", "cm", "10mm", "0.5mm", "polycarbonate",
     "600x400"),
]
#: the large originals: odedstein/meshes:objects/mountain/mountain.obj (CC BY 4.0),
#: compas-dev/compas_libigl:data/minimal_surface.obj and data/camelhead.off (MIT)
LARGE = [
    ("mountain", "mountain.obj", "m", "1.2m", "2mm", "aluminium_5754", COIL),
    ("minimal_full", "minimal_surface.obj", "m", "100mm", "2mm", "plywood", "2440x1220"),
    ("camelhead", "camelhead.off", "m", "40mm", "1mm", "polycarbonate", "2440x1220"),
]

CHILD = r"""
import json, resource, sys, time
from fabkit.run.cli import main
t, c = time.perf_counter(), time.process_time()
code = main(["run", sys.argv[1], "--out", sys.argv[2], "--quiet"])
print(json.dumps({"code": code, "wall": time.perf_counter() - t,
                  "cpu": time.process_time() - c,
                  "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def _job(folder: Path, row: tuple[str, ...], mesh: Path) -> Path:
    name, _, units, width, thick, material, sheet = row
    f = folder / f"{name}.toml"
    f.write_text(f'''name = "{name}"
kind = "panels"
units = "{units}"
[input]
mesh = "{mesh.as_posix()}"
[pattern]
width = "{width}"
[panels]
thickness = "{thick}"
material = "{material}"
allow_inadmissible = true
[sheet]
size = "{sheet}"
[outputs]
formats = ["dxf", "svg", "step"]
''')
    return f


def run(rows: list[tuple[tuple[str, ...], Path]]) -> None:
    print(f"{'mesh':16s} {'faces':>7s} {'exit':>4s} {'wall s':>8s} {'cpu s':>8s} "
          f"{'peak MiB':>9s} {'coverage':>9s} {'dropped':>7s} {'overhang mm':>11s}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        out.mkdir()
        for row, mesh in rows:
            job = _job(Path(tmp), row, mesh)
            res = subprocess.run([sys.executable, "-c", CHILD, str(job), str(out)],
                                 capture_output=True, text=True, check=False)
            try:
                m = json.loads(res.stdout.strip().splitlines()[-1])
            except (IndexError, json.JSONDecodeError):
                print(f"{row[0]:16s} crashed: {res.stderr.strip()[-300:]}")
                continue
            rep_f = out / row[0] / "report.json"
            cov = drop = over = faces = "-"
            if rep_f.exists():
                rep = json.loads(rep_f.read_text())
                cov = f"{rep['coverage']['panel_coverage']:.3f}"
                drop = str(len(rep["dropped"]))
                over = f"{rep['coverage']['overhang_max_mm']:.2f}"
                faces = str(rep["summary"]["faces"])
            err = "" if m["code"] == 0 else "  " + res.stderr.strip().splitlines()[-1][:120]
            print(f"{row[0]:16s} {faces:>7s} {m['code']:>4d} {m['wall']:8.1f} {m['cpu']:8.1f} "
                  f"{m['peak_mib']:9.0f} {cov:>9s} {drop:>7s} {over:>11s}{err}")
    own = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"largest child peak RSS {own:.0f} MiB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--large", type=Path, default=None, help="folder with the LARGE files")
    ap.add_argument("--only", nargs="*", default=None, help="names to run")
    a = ap.parse_args()
    rows = [(r, DATA / r[1]) for r in SMALL]
    for r in LARGE:
        f = (a.large / r[1]) if a.large else None
        if f is not None and f.exists():
            rows.append((r, f))
        else:
            print(f"skipped {r[0]}: {r[1]} not in --large {a.large}")
    if a.only:
        rows = [x for x in rows if x[0][0] in a.only]
    t = time.perf_counter()
    run(rows)
    print(f"total {time.perf_counter() - t:.1f} s")


if __name__ == "__main__":
    main()
