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
