"""The output folder promise under attack (issue #27 items 1-5): safe job names, an
atomic commit that restores the previous run, user files and links left alone, a lock."""

from __future__ import annotations

import errno
import fcntl
import os
import subprocess
import sys
import textwrap

import pytest

from fabkit._util.fileio import OutputDir
from fabkit.errors import ExportError, InvalidInput
from fabkit.run.jobs import parse_job_text

ORIGAMI = ["origami", "--generate", "miura:rows=2,cols=2,a=80,b=60,alpha_deg=65",
           "--min-angle-deg", "30", "--quiet"]


def _fab(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "fabkit", *args], capture_output=True,
                          text=True, timeout=600, cwd=cwd)


def _visible(d):
    return sorted(p.relative_to(d).as_posix() for p in d.rglob("*")
                  if not any(x.startswith(".fabkit") for x in p.relative_to(d).parts))


# ------------------------------------------------------------------ 1. job names
@pytest.mark.parametrize("name", [".", "..", "../x", "a/b", "a\\b", ".hidden", "-rf",
                                  "batch.json", "BATCH.JSON", "con", "nul.txt", "x" * 101, ""])
def test_unsafe_job_names_are_refused(name):
    with pytest.raises(InvalidInput, match="name"):
        parse_job_text(f'name = {name!r}\nkind = "origami"\n'.replace("'", '"')
                       if "\\" not in name else f"name = '{name}'\nkind = \"origami\"\n")


def test_dotdot_job_in_a_batch_writes_and_deletes_nothing_outside(tmp_path):
    (tmp_path / "keep.txt").write_text("mine")
    jobs = tmp_path / "jobs.toml"
    jobs.write_text(textwrap.dedent('''
        [[jobs]]
        name = ".."
        kind = "origami"
        [[jobs]]
        name = "b"
        kind = "origami"
    '''))
    before = sorted(os.listdir(tmp_path))
    res = _fab("run", str(jobs), "--out", str(tmp_path / "out"), "--quiet")
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith("error: ") and "'..'" in res.stderr
    assert sorted(os.listdir(tmp_path)) == before  # no out, keep.txt untouched


# ------------------------------------------------------------------ 2. atomic commit
def _run(out, files):
    with OutputDir(out) as d:
        for rel, text in files.items():
            d.path(rel).write_text(text)


def test_failure_inside_commit_restores_previous_run(tmp_path, monkeypatch):
    out = tmp_path / "out"
    old = {f"sheets/s{i}.svg": f"old {i}" for i in range(10)}
    _run(out, old)
    (out / "notes.txt").write_text("mine")
    real = os.replace
    calls = {"n": 0}

    def flaky(src, dst):  # the 11th rename fails: 10 old files moved aside, 1 new placed
        calls["n"] += 1
        if calls["n"] == 12:
            raise OSError(errno.EXDEV, "Invalid cross-device link", str(dst))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(ExportError, match="previous run's files were restored"):
        _run(out, {f"sheets/s{i}.svg": f"new {i}" for i in range(4)} | {"report.json": "{}"})
    monkeypatch.setattr(os, "replace", real)
    assert _visible(out) == ["notes.txt", "sheets", *sorted(old)]
    assert all((out / r).read_text() == t for r, t in old.items())
    assert sorted(os.listdir(out)) == [".fabkit-files", "notes.txt", "sheets"]  # no staging


def test_killed_commit_is_undone_by_the_next_run(tmp_path):
    out = tmp_path / "out"
    _run(out, {"a.txt": "old a", "b.txt": "old b"})
    # what a SIGKILL half-way through a commit leaves: b moved aside, new a placed
    aside = out / ".fabkit-old-dead"
    aside.mkdir()
    (aside / ".pending").write_text("a.txt\nc.txt\n")
    os.replace(out / "b.txt", aside / "b.txt")
    os.replace(out / "a.txt", aside / "a.txt")
    (out / "a.txt").write_text("new a")
    (out / ".fabkit-stage-dead").mkdir()
    (out / ".fabkit-stage-dead" / "c.txt").write_text("new c")
    with OutputDir(out) as d:  # recovery happens under the lock, before any work
        assert (out / "a.txt").read_text() == "old a"
        assert (out / "b.txt").read_text() == "old b"
        assert not (out / ".fabkit-stage-dead").exists()
        d.path("z.txt").write_text("z")
    assert _visible(out) == ["z.txt"]


def test_read_only_out_leaves_nothing(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    out.chmod(0o555)
    if os.geteuid() == 0:  # root ignores the mode: make the staging folder fail as EROFS would
        def erofs(path, *a, **kw):
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        monkeypatch.setattr(os, "mkdir", erofs)
    try:
        with pytest.raises(ExportError, match="not writable"):
            OutputDir(out)
        assert os.listdir(out) == []
    finally:
        out.chmod(0o755)


def test_long_out_name_has_no_staging_prefix_problem(tmp_path):
    out = tmp_path / ("o" * 250)
    _run(out, {"a.txt": "1"})
    assert (out / "a.txt").read_text() == "1"
    with pytest.raises(ExportError, match="cannot create output folder"):
        OutputDir(tmp_path / ("o" * 300))


# ------------------------------------------------------------------ 3. user files, links, lock
def test_users_file_with_an_output_name_is_refused_before_work(tmp_path):
    out = tmp_path / "out"
    (out / "sheets").mkdir(parents=True)
    (out / "sheets" / "layers_01.svg").write_text("mine")
    res = _fab(*ORIGAMI, "--out", str(out))
    assert res.returncode == 2, res.stderr
    assert "layers_01.svg" in res.stderr and "not written by fabkit" in res.stderr
    assert (out / "sheets" / "layers_01.svg").read_text() == "mine"
    assert sorted(os.listdir(out)) == ["sheets"]


def test_clash_found_at_commit_keeps_everything(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.json").write_text("mine")
    with pytest.raises(ExportError, match="not written by fabkit"):
        _run(out, {"report.json": "{}"})
    assert (out / "report.json").read_text() == "mine"
    assert os.listdir(out) == ["report.json"]


def test_symlink_inside_out_is_not_followed(tmp_path):
    out = tmp_path / "out"
    target = tmp_path / "elsewhere"
    target.mkdir()
    out.mkdir()
    (out / "sheets").symlink_to(target)
    with pytest.raises(ExportError, match="symbolic link"):
        _run(out, {"sheets/a.svg": "x"})
    assert os.listdir(target) == []
    with pytest.raises(ExportError, match="symbolic link"):
        OutputDir(tmp_path / "link-out") if (tmp_path / "link-out").symlink_to(target) is None \
            else None


def test_second_run_into_a_locked_folder_exits_2(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    fd = os.open(out, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)  # as a live run (in any PID namespace) holds it
    try:
        res = _fab(*ORIGAMI, "--out", str(out))
        assert res.returncode == 2
        assert res.stderr.startswith("error: another fabkit run is writing into")
        assert os.listdir(out) == []
    finally:
        os.close(fd)
    res = _fab(*ORIGAMI, "--out", str(out), "--wait")
    assert res.returncode == 0, res.stderr
    assert (out / "report.json").exists()


def test_staging_of_a_live_run_is_not_deleted(tmp_path):
    out = tmp_path / "out"
    d1 = OutputDir(out)
    try:
        with pytest.raises(ExportError, match="another fabkit run"):
            OutputDir(out)
        assert d1.staging.exists()
    finally:
        d1.abort()
    assert not out.exists()  # a failed first run leaves nothing


# ------------------------------------------------------------------ 4. origami.file in a batch
def test_origami_file_job_round_trips_through_json(tmp_path):
    from fabkit.run.jobs import Job
    job = parse_job_text('name = "f"\nkind = "origami"\n[origami]\nfile = "x.fold"\n')
    again = Job.model_validate_json(job.model_dump_json())
    assert again.origami.file == "x.fold" and again.origami.generate is None
    gen = parse_job_text('name = "g"\nkind = "origami"\n')
    assert gen.origami.generate and gen.origami.file is None
    with pytest.raises(InvalidInput, match="not both"):
        parse_job_text('name = "f"\nkind = "origami"\n[origami]\nfile = "x.fold"\n'
                       'generate = "miura:rows=2,cols=2"\n')


def test_origami_file_jobs_run_in_a_batch(tmp_path):
    from fabkit.run.batch import run_batch
    from fabkit.run.jobs import parse_jobs
    from fabkit.run.pipeline import crease_from_spec
    crease_from_spec("miura:rows=2,cols=2,a=80,b=60,alpha_deg=65").save(tmp_path / "m.fold")
    jobs = parse_jobs({"jobs": [{"name": n, "kind": "origami",
                                 "origami": {"file": "m.fold", "min_angle_deg": 30.0},
                                 "outputs": {"formats": ["fold"]}} for n in ("a", "b")]},
                      base_dir=str(tmp_path))
    res = run_batch(jobs, tmp_path / "out", workers=2)
    assert res.ok, res.failed
    assert (tmp_path / "out" / "a" / "crease.fold").exists()


# ------------------------------------------------------------------ 8/9. bad input exits 2
def test_bad_inputs_exit_2_with_one_short_line(tmp_path):
    job = tmp_path / "j.toml"
    job.write_text('name = "a"\nkind = "origami"\n[sheet]\nkerf = true\n')
    res = _fab("run", str(job), "--out", str(tmp_path / "o"), "--quiet")
    assert res.returncode == 2 and "kerf" in res.stderr, res.stderr
    deep = tmp_path / "deep.toml"
    deep.write_text('name = "a"\nx = ' + "[" * 50000 + "]" * 50000 + "\n")
    res = _fab("run", str(deep), "--quiet", "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and len(res.stderr.splitlines()) == 1, res.stderr[:500]
    big = tmp_path / "big.toml"
    big.write_text('name = "' + "x" * 100000 + '"\n')
    res = _fab("run", str(big), "--quiet", "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and len(res.stderr) < 400, len(res.stderr)
    two = tmp_path / "two.toml"
    two.write_text('[[jobs]]\nname = "a"\nkind = "origami"\n[[jobs]]\nname = "b"\n'
                   'kind = "origami"\n')
    res = _fab("run", str(two), "--scheduler", "junk", "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "'junk'" in res.stderr, res.stderr
    assert not (tmp_path / "o").exists() or _visible(tmp_path / "o") == []


def test_job_file_with_a_bom_is_read(tmp_path):
    from fabkit.run.jobs import load_jobs
    f = tmp_path / "j.toml"
    f.write_bytes('name = "a"\nkind = "origami"\n'.encode("utf-8-sig"))
    assert load_jobs(f)[0].name == "a"


def test_fifo_named_toml_does_not_block(tmp_path):
    from fabkit.run.jobs import load_jobs
    os.mkfifo(tmp_path / "pipe.toml")
    with pytest.raises(InvalidInput, match="not a regular file"):
        load_jobs(tmp_path / "pipe.toml")
    (tmp_path / "a.toml").write_text('name = "a"\nkind = "origami"\n')
    assert [j.name for j in load_jobs(tmp_path)] == ["a"]  # the FIFO in the folder is skipped


def test_signal_while_the_staging_is_made_leaves_no_staging(tmp_path, monkeypatch):
    """SIGTERM between the lock and the staging folder is held back until both exist,
    then lands in the constructor, which removes the staging again."""
    import signal

    from fabkit._util import fileio
    out = tmp_path / "out"
    out.mkdir()
    (out / "previous.txt").write_text("from an earlier run")
    opened = fileio.OutputDir._open

    def open_then_signal(self, claims):
        opened(self, claims)
        assert self.staging.is_dir()
        os.kill(os.getpid(), signal.SIGTERM)      # held back: nothing happens here

    def handler(signum, frame):
        raise KeyboardInterrupt

    monkeypatch.setattr(fileio.OutputDir, "_open", open_then_signal)
    old = signal.signal(signal.SIGTERM, handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            fileio.OutputDir(out)
    finally:
        signal.signal(signal.SIGTERM, old)
    assert sorted(os.listdir(out)) == ["previous.txt"]


def test_out_as_a_link_into_another_filesystem_is_refused_untouched(tmp_path):
    """--out a symbolic link into /dev/shm (tmpfs): refused before anything is written;
    the target keeps its files."""
    import tempfile
    shm = "/dev/shm" if os.access("/dev/shm", os.W_OK) else str(tmp_path)
    target = tempfile.mkdtemp(prefix="fabkit-shm-", dir=shm)
    try:
        with open(os.path.join(target, "previous.txt"), "w") as fh:
            fh.write("keep")
        link = tmp_path / "out"
        link.symlink_to(target)
        with pytest.raises(ExportError, match="is a symbolic link"):
            OutputDir(link)
        assert sorted(os.listdir(target)) == ["previous.txt"]
    finally:
        import shutil
        shutil.rmtree(target, ignore_errors=True)


def test_input_inside_out_with_an_output_name_is_not_overwritten(tmp_path, capsys):
    """The crease pattern given is OUT/crease.fold, a name the origami run writes: refused
    before any work, the input byte for byte as it was (issue #27 item 3)."""
    import json

    from _hostile import FOLD

    from fabkit.run.cli import main
    out = tmp_path / "out"
    out.mkdir()
    src = out / "crease.fold"
    src.write_text(json.dumps(FOLD))
    before = src.read_bytes()
    capsys.readouterr()
    code = main(["origami", str(src), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "crease.fold" in err and "not written by fabkit" in err, err
    assert src.read_bytes() == before
    assert sorted(os.listdir(out)) == ["crease.fold"]
