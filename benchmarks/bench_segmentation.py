"""Segmented pattern vs one evolution on the negatively curved shell with holes (issue #20).

Runs ``fabkit panels tests/data/meshes/halftunnel.off --pattern segmented`` and the same
with ``--pattern evolution`` through the CLI and prints, from each report.json, the panel
coverage, the pattern coverage, the segmented pattern's coverage within tolerance
(``segmentation.coverage_within``), the share of the surface in patches whose family
holds the tolerance, and the time; the ratios are segmented / evolution in the same run.
Minutes on two cores: kept out of the test suite.

Usage: python benchmarks/bench_segmentation.py [--width 2m] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MESH = Path(__file__).resolve().parents[1] / "tests" / "data" / "meshes" / "halftunnel.off"


def run(method: str, width: str, out: Path) -> dict[str, object]:
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "fabkit", "panels", str(MESH), "--units", "m",
                        "--width", width, "--pattern", method, "--thickness", "6mm",
                        "--material", "steel", "--sheet", "12m x 3m", "--allow-inadmissible",
                        "--formats", "dxf,png", "--out", str(out)],
                       capture_output=True, text=True)
    dt = time.perf_counter() - t
    rec: dict[str, object] = {"method": method, "rc": p.returncode, "seconds": round(dt, 1)}
    rep = out / "report.json"
    if p.returncode == 0 and rep.is_file():
        r = json.loads(rep.read_text())
        s = r.get("summary", {})
        sg = r.get("segmentation", {})
        rec.update(coverage=s.get("coverage"), patches=s.get("patches"),
                   patch_area_within=s.get("patch_area_within"),
                   coverage_within=sg.get("coverage_within"),
                   pattern_coverage=r.get("coverage", {}).get("pattern_coverage"),
                   fraction_within=r.get("pattern_metrics", {}).get("fraction_within"))
    else:
        rec["error"] = (p.stderr.strip().splitlines() or [""])[-1][:200]
    return rec


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--width", default="2m")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    base = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="bench-seg-"))
    res = [run(m, a.width, base / m) for m in ("segmented", "evolution")]
    for r in res:
        print(json.dumps(r))
    s, e = res
    if isinstance(s.get("coverage"), float) and isinstance(e.get("coverage"), float):
        print(f"coverage ratio segmented/evolution: {s['coverage'] / e['coverage']:.3f}")
    print(f"time ratio segmented/evolution: {float(s['seconds']) / float(e['seconds']):.2f}")


if __name__ == "__main__":
    main()
