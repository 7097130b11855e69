"""Shared fixtures: strict tolerances in every test, restored after it."""

from __future__ import annotations

import dataclasses
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

# The suite starts hundreds of Python processes (the CLI as users run it, xdist workers).
# Where PYTHONDONTWRITEBYTECODE is set each would compile every module again (seconds
# each); the compiled modules go to a cache outside the checkout instead, so the tree
# stays clean and each process after the first loads them compiled.
if os.environ.pop("PYTHONDONTWRITEBYTECODE", None) is not None or sys.dont_write_bytecode:
    _prefix = Path(tempfile.gettempdir()) / f"fabkit-pycache-{os.getuid()}"
    os.environ.setdefault("PYTHONPYCACHEPREFIX", str(_prefix))
    sys.pycache_prefix = os.environ["PYTHONPYCACHEPREFIX"]
    sys.dont_write_bytecode = False

import pytest
from hypothesis import settings

from fabkit.settings import tol

# CI draws the same hypothesis examples on every run (a failure there is reproducible
# from the log); elsewhere hypothesis explores new ones.
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture(autouse=True)
def _strict() -> Iterator[None]:
    saved = dataclasses.replace(tol)
    tol.strict = True
    yield
    for f in dataclasses.fields(tol):  # a test that changed a tolerance leaves no trace
        setattr(tol, f.name, getattr(saved, f.name))


@pytest.fixture
def run(capsys, monkeypatch):
    """The CLI in-process in a given folder (fast): ``run(args, cwd)`` gives the exit
    code and the streams as ``returncode``, ``stdout``, ``stderr``."""
    from types import SimpleNamespace

    from fabkit.run.cli import main

    def go(args, cwd):
        monkeypatch.chdir(cwd)
        code = main([*args, "--quiet"])
        out = capsys.readouterr()
        return SimpleNamespace(returncode=code, stdout=out.out, stderr=out.err)

    return go
