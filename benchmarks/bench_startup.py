"""Benchmark: start-up of the command line against a Python that imports numpy and
scipy.sparse (the floor every fabkit command pays).

Times, in fresh interpreters, interleaved and best of ``--repeat``:

- ``python -c "import numpy, scipy.sparse"`` (the peer),
- ``python -m fabkit --help``,
- ``python -m fabkit info builtin:plane --json``,
- ``python -c "import fabkit"``,

and prints each time with its ratio to the peer (goal: ≤ 2×), plus the heavy libraries
each command loaded (there should be none; tests/test_startup.py checks it).

Run: ``PYTHONPATH=$PWD /work/venv/bin/python benchmarks/bench_startup.py [--repeat 7]``
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from _common import bytecode_note  # benchmarks/ is on sys.path when a script runs

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("OCP", "build123d", "cadquery", "matplotlib", "numba", "trimesh", "pydantic", "rich")

CASES = {
    "numpy + scipy.sparse (peer)": ["-c", "import numpy, scipy.sparse"],
    "import fabkit": ["-c", "import fabkit"],
    "fabkit --help": ["-m", "fabkit", "--help"],
    "fabkit info builtin:plane": ["-m", "fabkit", "info", "builtin:plane", "--json"],
}


def run_once(args: list[str], env: dict[str, str]) -> float:
    t = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def loaded(args: list[str], env: dict[str, str]) -> list[str]:
    """Heavy top-level packages a command leaves in sys.modules."""
    code = ("import runpy, sys, io, contextlib\n"
            f"a = {args!r}\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n"
            "        if a[0] == '-c': exec(a[1])\n"
            "        else: sys.argv = [a[1], *a[2:]]; runpy.run_module(a[1], run_name='__main__')\n"
            "    except SystemExit: pass\n"
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    return [m for m in out.stdout.strip().split(",") if m]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    if bytecode_note():
        print(bytecode_note())
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    times: dict[str, list[float]] = {k: [] for k in CASES}
    for a in CASES.values():  # warm the file cache and the bytecode once
        run_once(a, env)
    for _ in range(args.repeat):
        for name, a in CASES.items():
            times[name].append(run_once(a, env))
    peer = min(times["numpy + scipy.sparse (peer)"])
    print(f"start-up, best of {args.repeat} (median in brackets), fresh interpreters")
    for name, ts in times.items():
        ts.sort()
        extra = ""
        if not name.endswith("(peer)"):
            extra = f"  heavy loaded: {loaded(CASES[name], env) or 'none'}"
        print(f"  {name:30s} {ts[0] * 1e3:7.0f} ms ({ts[len(ts) // 2] * 1e3:5.0f})"
              f"  {ts[0] / peer:4.2f}x peer{extra}")


if __name__ == "__main__":
    main()
