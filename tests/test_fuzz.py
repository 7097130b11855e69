"""Regression tests of the fuzz targets: the saved corpus and a short structured run.

The long runs (≥ 100k cases per reader) are ``fuzz/structured.py`` and
``fuzz/atheris_fuzz.py``; here every stored case and a few dozen fresh ones per
target must end in a result or a FabkitError with a message.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

FUZZ = Path(__file__).resolve().parents[1] / "fuzz"
sys.path.insert(0, str(FUZZ))

from make_seeds import CLI_SEEDS, JOB_SEEDS  # noqa: E402
from structured import STRATEGIES, fuzz  # noqa: E402
from targets import TARGETS, CliFailure, Hang, run_target  # noqa: E402

from fabkit.errors import FabkitError  # noqa: E402

CORPUS = sorted(p for p in (FUZZ / "corpus").glob("*/*")
                if p.is_file() and p.parent.name not in ("outdir", "supervised"))
OUTDIR_CORPUS = sorted(p for p in (FUZZ / "corpus" / "outdir").glob("*") if p.is_file())
SUPERVISED_CORPUS = sorted((FUZZ / "corpus" / "supervised").glob("*.json"))
SEEDS = sorted(p for p in (FUZZ / "seeds").glob("*/*") if p.is_file())
SHORT = {"cli": 40, "svg": 50}
#: corpus cases that run a whole pipeline: replayed with a longer deadline
SLOW = {"cli"}


@pytest.mark.parametrize("case", CORPUS, ids=[f"{p.parent.name}/{p.name}" for p in CORPUS])
def test_corpus_case(case):
    timeout = 120 if case.parent.name in SLOW else None
    assert run_target(case.parent.name, case.read_bytes(), timeout=timeout) in ("ok", "error")


@pytest.mark.parametrize("name", sorted(STRATEGIES))
def test_structured_fuzz_short(name):
    n = SHORT.get(name, 80)
    counts = fuzz(name, n, save=False, quick=True)
    assert counts["ok"] + counts["error"] >= n * 0.8
    # the strategies break one field of a valid file: both outcomes must occur
    assert counts["ok"] > 0, counts
    assert counts["error"] > 0, counts


def test_every_target_has_a_strategy_and_seeds():
    assert set(TARGETS) == set(STRATEGIES)
    assert {p.parent.name for p in SEEDS} == set(TARGETS)


@pytest.mark.parametrize("name", ["obj", "stl", "ply", "off", "glb", "fold", "svg"])
def test_seeds_are_accepted(name):
    # a seed that the reader rejects would waste the fuzzer's budget on the first line
    for p in (FUZZ / "seeds" / name).iterdir():
        assert run_target(name, p.read_bytes()) == "ok", p.name


def test_job_and_cli_seeds():
    assert run_target("toml", JOB_SEEDS["panels.toml"].encode()) == "ok"
    assert run_target("toml", JOB_SEEDS["origami.toml"].encode()) == "ok"
    assert run_target("cli", CLI_SEEDS["version"].encode()) == "ok"
    assert run_target("cli", CLI_SEEDS["info"].encode()) == "ok"
    # a bad option value exits 2 with one error line: the cli's FabkitError outcome
    assert run_target("cli", CLI_SEEDS["origami_bad"].encode()) == "error"
    assert run_target("cli", b"info\n--nope") == "error"


def test_targets_reject_non_fabkit_outcomes(monkeypatch):
    """The harness itself: an internal error, a traceback or a hang is not let through."""
    import fabkit.run.cli

    def boom(argv):
        raise RuntimeError("bug")
    with pytest.raises(CliFailure, match="exited 1"):
        monkeypatch.setattr(fabkit.run.cli, "build_parser", lambda: boom(None))
        run_target("cli", b"info\nfan.obj")
    monkeypatch.undo()
    import fabkit.run.jobs

    def slow(path):
        import time
        time.sleep(5)
    monkeypatch.setattr(fabkit.run.jobs, "load_jobs", slow)
    with pytest.raises(Hang, match=r"longer than 0\.2 s"):
        run_target("toml", b"", timeout=0.2)

    def silent(path):
        raise FabkitError("  ")
    monkeypatch.setattr(fabkit.run.jobs, "load_jobs", silent)
    with pytest.raises(AssertionError, match="without a message"):
        run_target("toml", b"")


# ------------------------------------------------------------ the output folder (outdir.py)
_BASES = [None, "/dev/shm"]  # the temporary folder, and tmpfs (another filesystem)


@pytest.mark.parametrize("base", _BASES, ids=["tmp", "devshm"])
def test_outdir_corpus_and_random_programs(tmp_path, base):
    """Every saved case (a commit interrupted by a SIGTERM that another thread took, a
    file where a run needs a folder, ...) and 4 seeded random programs of user files,
    links, faulted and signalled commits, concurrent and killed runs: the invariants of
    fuzz/outdir.py hold (nothing outside --out changes, the user's files stay, a commit is
    all or nothing, no staging left)."""
    import random

    from outdir import random_case, run_case
    root = tmp_path if base is None else Path(base)
    if not root.is_dir() or not os.access(root, os.W_OK):
        pytest.skip(f"{root} is not a writable folder here")
    for case in OUTDIR_CORPUS:
        run_case(case.read_bytes(), root)
    rng = random.Random(27)
    for _ in range(4):
        run_case(random_case(rng), root)


# ------------------------------------------------- signals to the fabkit program (supervised.py)
@pytest.mark.parametrize("case", SUPERVISED_CORPUS, ids=[p.stem for p in SUPERVISED_CORPUS])
def test_supervised_corpus(tmp_path, case):
    """Saved cases of fuzz/supervised.py (a SIGINT that Python's own handler raised inside
    the commit, leaving the old run's empty folder beside the new files): the program
    ends within its limit, exit 0 or 130, the folder is the old or the new run."""
    import json

    from supervised import run_case
    run_case(json.loads(case.read_text()), tmp_path)
