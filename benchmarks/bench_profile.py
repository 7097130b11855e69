"""Profile of ``fabkit demo`` and ``fabkit panels`` on the largest corpus mesh.

Runs each command once through the CLI under :mod:`cProfile` in a fresh interpreter,
then prints, per command:

- the wall time, and the wall time of each pipeline stage (also of a stage that
  fails);
- the fabkit functions with the largest cumulative time (where a stage's time goes);
- the functions with the largest own time, any library (what to make faster).

The largest corpus mesh is the one of tests/data/meshes with the most faces
(mountain_patch.obj, 7,200 faces), run as tests/test_corpus.py runs it (cm, 20 mm
panels of 0.5 mm polycarbonate on 600 × 400 sheets), with --allow-inadmissible so that
the strain check does not stop it.

Run: ``PYTHONPATH=$PWD /work/venv/bin/python benchmarks/bench_profile.py [--top 12]``
"""

from __future__ import annotations

import argparse
import json
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import bytecode_note  # benchmarks/ is on sys.path when a script runs

ROOT = Path(__file__).resolve().parent.parent
MESHES = ROOT / "tests" / "data" / "meshes"

_RUN = """
import cProfile, contextlib, json, sys, time
from fabkit.run import pipeline
from fabkit.run.cli import main
rows = []
inner = pipeline._Stages.__call__

@contextlib.contextmanager
def timed(self, name):  # every stage, also the one that fails
    t = time.perf_counter()
    ok = False
    try:
        with inner(self, name):
            yield
        ok = True
    finally:
        rows.append({"stage": name, "seconds": time.perf_counter() - t, "ok": ok})

pipeline._Stages.__call__ = timed
argv = sys.argv[2:]
prof = cProfile.Profile()
code = prof.runcall(main, argv)
prof.dump_stats(sys.argv[1])
open(sys.argv[1] + ".json", "w").write(json.dumps(rows))
sys.exit(code)
"""


def largest_mesh() -> Path:
    def faces(p: Path) -> int:
        if p.suffix == ".obj":
            return sum(1 for line in p.open() if line.startswith("f "))
        with p.open() as fh:  # OFF: counts on the first line that has three numbers
            for line in fh:
                parts = line.split()
                if len(parts) == 3 and all(x.isdigit() for x in parts):
                    return int(parts[1])
        return 0
    return max((p for p in MESHES.iterdir() if p.suffix in (".obj", ".off")), key=faces)


def run(name: str, argv: list[str], out: Path, top: int) -> None:
    stats = out / f"{name}.prof"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    t = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", _RUN, str(stats), *argv], env=env,
                         capture_output=True, text=True)
    wall = time.perf_counter() - t
    print(f"\n== fabkit {' '.join(argv[:2])} ...: exit {res.returncode}, {wall:.1f} s wall "
          "(under the profiler)")
    if res.returncode:
        err = res.stderr.strip().splitlines()
        print(f"  ({err[-1] if err else 'no message'})")
    if not stats.exists():
        return
    print("  stages (wall time under the profiler, in run order; jobs of a batch in turn):")
    for st in json.loads(Path(str(stats) + ".json").read_text()):
        print(f"    {st['stage']:14s} {st['seconds']:8.2f} s{'' if st['ok'] else '  (failed)'}")
    ps = pstats.Stats(str(stats))
    rows = ps.stats  # type: ignore[attr-defined]
    total = max(v[3] for v in rows.values())

    def label(k: tuple) -> str:
        f, line, fn = k
        short = f.split("/site-packages/")[-1] if "/site-packages/" in f else \
            os.path.relpath(f, ROOT) if f.startswith(str(ROOT)) else f
        return f"{short}:{line}({fn})"

    ours = [(v[3], k) for k, v in rows.items() if k[0].startswith(str(ROOT))
            and "/benchmarks/" not in k[0]]
    ours.sort(reverse=True)
    print(f"  fabkit functions by cumulative time (of {total:.1f} s):")
    for cum, k in ours[1:top + 1]:
        print(f"    {cum:8.2f} s {100 * cum / total:5.1f}%  {label(k)}")
    own = sorted(((v[2], k) for k, v in rows.items()), reverse=True)
    print("  functions by own time (any library):")
    for tt, k in own[:top]:
        print(f"    {tt:8.2f} s {100 * tt / total:5.1f}%  {label(k)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--top", type=int, default=12)
    ap.add_argument("--skip-demo", action="store_true")
    args = ap.parse_args()
    if bytecode_note():
        print(bytecode_note())
    mesh = largest_mesh()
    with tempfile.TemporaryDirectory() as d:
        out = Path(d)
        if not args.skip_demo:
            run("demo", ["demo", "--out", str(out / "demo"), "--quiet"], out, args.top)
        run("panels", ["panels", str(mesh), "--units", "cm", "--width", "20mm",
                       "--thickness", "0.5mm", "--material", "polycarbonate", "--sheet",
                       "600x400", "--allow-inadmissible", "--out", str(out / "panels"),
                       "--quiet"], out, args.top)


if __name__ == "__main__":
    main()
