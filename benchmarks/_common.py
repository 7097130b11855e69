"""Helpers shared by the benchmark scripts (not a benchmark itself)."""

from __future__ import annotations

import sys


def bytecode_note() -> str:
    """A line saying that start-up figures include compiling from source, or "".

    Python writes no .pyc files where PYTHONDONTWRITEBYTECODE is set: every process
    then compiles every module it imports from source, which the figures include.
    """
    return ("note: PYTHONDONTWRITEBYTECODE is set, so each process compiles every module "
            "it imports from source (no .pyc); start-up figures include that"
            if sys.flags.dont_write_bytecode else "")


def run_at_revision(rev: str, code: str, timeout: float = 1800.0) -> dict:
    """Run ``code`` with the ``fabkit`` package of git revision ``rev`` (the previous
    code, measured in the same run as today's) in a fresh interpreter.

    The package tree of ``rev`` is exported to a temporary folder (``git archive``)
    that goes first on PYTHONPATH; ``code`` must print one JSON object as its last
    line, which is returned. Raises ``RuntimeError`` when git or the run fails.
    """
    import json
    import os
    import subprocess
    import tarfile
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as d:
        tar = Path(d) / "src.tar"
        got = subprocess.run(["git", "-C", str(root), "archive", "-o", str(tar), rev,
                              "fabkit"], capture_output=True, text=True)
        if got.returncode:
            raise RuntimeError(f"git archive {rev} failed: {got.stderr.strip()}")
        with tarfile.open(tar) as t:
            t.extractall(d, filter="data")
        env = dict(os.environ, PYTHONPATH=d)
        res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, timeout=timeout, cwd=d)
        if res.returncode:
            raise RuntimeError(f"the run at {rev} failed: "
                               f"{(res.stderr.strip().splitlines() or ['?'])[-1]}")
        return json.loads(res.stdout.strip().splitlines()[-1])
