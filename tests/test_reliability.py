"""Nothing lost or half-written: runs killed mid-way leave the output folder as it was."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from types import SimpleNamespace

import numpy as np
import pytest

CMD = [sys.executable, "-m", "fabkit", "origami", "--generate",
       "miura:rows=3,cols=4,a=80,b=60,alpha_deg=65", "--min-angle-deg", "30", "--quiet"]


def _start(out):
    return subprocess.Popen([*CMD, "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("delay", [0.8, 2.0, 3.5])
def test_sigterm_mid_run_leaves_folder_as_it_was(tmp_path, delay):
    out = tmp_path / "out"
    out.mkdir()
    (out / "previous.txt").write_text("from an earlier run")
    proc = _start(out)
    time.sleep(delay)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:  # finished before the signal: then the run is complete
        assert (out / "report.json").exists()
        return
    # 130: stopped by fabkit's handler (staging removed); -15: stopped while Python was
    # still starting, before anything was written; -2: the interrupt surfaced while the
    # interpreter was shutting down after the handler had already reported it
    assert proc.returncode in (130, -signal.SIGTERM, -signal.SIGINT), err
    if proc.returncode == 130:
        assert err.strip().startswith("error: interrupted"), err
    assert "Traceback" not in err
    assert sorted(os.listdir(out)) == ["previous.txt"]
    assert sorted(os.listdir(tmp_path)) == ["out"]  # no staging folder left behind


def test_sigkill_leaves_folder_and_next_run_cleans_staging(tmp_path):
    out = tmp_path / "out"
    proc = _start(out)
    time.sleep(2.0)
    proc.kill()
    proc.communicate(timeout=60)
    # nothing visible: either no folder yet, or only the hidden staging inside it
    assert not out.exists() or all(n.startswith(".fabkit-stage-") for n in os.listdir(out))
    res = subprocess.run([*CMD, "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert (out / "report.json").exists()
    assert sorted(os.listdir(tmp_path)) == ["out"]
    assert not [n for n in os.listdir(out) if n.startswith(".fabkit-stage-")]  # cleaned


def test_limits_give_clear_errors_and_no_files(tmp_path, monkeypatch):
    from fabkit import settings as lim
    from fabkit.errors import LimitExceeded
    from fabkit.run.jobs import parse_jobs
    from fabkit.run.pipeline import run_job
    job = parse_jobs({"name": "m", "kind": "origami",
                      "origami": {"generate": "miura:rows=3,cols=3,a=80,b=60,alpha_deg=65"}},
                     "t")[0]
    monkeypatch.setattr(lim, "limits", lim.Limits(max_panels=4))
    with pytest.raises(LimitExceeded, match="panels: 9 is more than the limit of 4"):
        run_job(job, tmp_path / "out")
    assert os.listdir(tmp_path) == []
    monkeypatch.setattr(lim, "limits", lim.Limits(max_output_mb=0))
    with pytest.raises(LimitExceeded, match=r"output: .* MiB is more than the limit of 0 MiB"):
        run_job(job, tmp_path / "out")
    assert os.listdir(tmp_path) == []


def test_mesh_face_limit_through_cli(tmp_path):
    from fabkit.geometry.builtin import plane
    p = tmp_path / "p.ply"
    plane(resolution=30).trimesh.export(p)
    env = {**os.environ, "FABKIT_MAX_FACES": "100"}
    res = subprocess.run([sys.executable, "-m", "fabkit", "info", str(p)], capture_output=True,
                         text=True, env=env, timeout=120)
    assert res.returncode == 2
    assert "max_faces=100" in res.stderr
    assert "Traceback" not in res.stderr


# ------------------------------------------------------------------ 6. SIGTERM in every stage
def test_compiled_walk_polls_the_stop_flag():
    """The numba walk returns as soon as the stop flag is set (the flag a SIGTERM sets
    from the watchdog thread while the kernel holds the main thread)."""
    pytest.importorskip("numba")
    from fabkit._util.stop import STOP, clear_stop
    from fabkit.geometry.builtin import plane
    from fabkit.geometry.geodesics import trace_geodesics
    s = plane(100.0, 100.0, resolution=5)
    start, d = [[-30.3, 1.7, 0.0]], [[1.0, 0.0, 0.0]]   # 50 mm inside the 100 mm square
    ok = trace_geodesics(s, start, d, 50.0, engine="numba")  # without the flag: traced
    assert abs(ok[0].meta["length"] - 50.0) < 1e-9 * 50
    STOP[0] = 1
    try:
        with pytest.raises(KeyboardInterrupt):
            trace_geodesics(s, start, d, 50.0, engine="numba")
    finally:
        clear_stop()


_DEAF_STAGE = r"""
import sys, time
from fabkit.run import signals
signals.install(watchdog=True)
from fabkit._util.fileio import OutputDir
out = OutputDir(sys.argv[1])
(out.path("half.txt")).write_text("x")
t0 = time.monotonic()
told = False
while time.monotonic() - t0 < 120:      # a stage that swallows the interrupt
    try:
        if not told:                    # "ready" only once inside the deaf loop
            told = True
            print("ready", flush=True)
        time.sleep(0.01)
    except KeyboardInterrupt:
        pass
print("not stopped", flush=True)
"""


def test_watchdog_ends_a_stage_deaf_to_sigterm(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "previous.txt").write_text("from an earlier run")
    proc = subprocess.Popen([sys.executable, "-c", _DEAF_STAGE, str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    so, err = proc.communicate(timeout=60)
    took = time.monotonic() - t0
    assert proc.returncode == 130, (so, err)
    assert "not stopped" not in so
    assert err.strip().splitlines() == ["error: interrupted; the output folder was left as it was"]
    # the watchdog's grace is 0.8 s; 20 s of margin for a loaded machine, against the 120 s
    # the stage would otherwise run
    assert took < 20, took
    assert sorted(os.listdir(out)) == ["previous.txt"]   # staging removed, lock released


def test_memory_error_exits_2_at_once_without_unwinding(tmp_path):
    """A MemoryError: one error line, exit 2, and the process ends with os._exit (the
    atexit hook never runs), not after minutes of freeing what the frames hold."""
    script = r"""
import atexit, sys
atexit.register(lambda: print("atexit ran", flush=True))
import fabkit.run.commands as c
def boom(args):
    held = [object() for _ in range(100000)]   # what the frames keep alive
    raise MemoryError
c._cmd_origami = boom
from fabkit.run import cli
orig = cli.build_parser
def parser():
    p = orig()
    for a in p._subparsers._group_actions[0].choices.values():
        if a.prog.endswith("origami"):
            a.set_defaults(func=boom)
    return p
cli.build_parser = parser
sys.argv = ["fabkit", "origami", "--generate", "miura:rows=2,cols=2,a=10,b=10"]
sys.exit(cli.main())
"""
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert res.stderr.strip().startswith("error: out of memory"), res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert "atexit ran" not in res.stdout


# ---------------------------------------------------------- 6. work bounded before it starts
def _fab(*args, env=None):
    return subprocess.run([sys.executable, "-m", "fabkit", *args], capture_output=True,
                          text=True, timeout=300, env=env)


class _Res:
    def __init__(self, returncode, stderr, stdout=""):
        self.returncode, self.stderr, self.stdout = returncode, stderr, stdout


def _main(capsys, *args):
    """The command in this process (the imports are shared with the other tests)."""
    from fabkit.run.cli import main
    capsys.readouterr()
    code = main(list(args))
    got = capsys.readouterr()
    return _Res(code, got.err, got.out)


def _one_error_line(res, *needles):
    assert res.returncode == 2, res.stderr[-2000:]
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr[-2000:]
    assert len(lines[0]) <= 310, len(lines[0])     # cli.MAX_ERROR + "error: "
    for n in needles:
        assert n in lines[0], lines[0]


def _zigzag_svg(path, n=20000):
    """One red path of ``n`` segments zigzagging across a 1000 × 50 strip: every segment's
    box overlaps thousands of others."""
    pts = " ".join(f"L{0.05 * i:.2f},{50 * (i % 2)}" for i in range(1, n + 1))
    path.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="1000mm" height="50mm" '
                    f'viewBox="0 0 1000 50"><path d="M0,0 {pts}" stroke="#ff0000" '
                    'fill="none"/></svg>')


def _grid_svg(path, n=2000):
    """``n`` red horizontal and ``n`` blue vertical lines: n² crossings."""
    h = "".join(f'<line x1="0" y1="{0.05 * i:.2f}" x2="100" y2="{0.05 * i:.2f}" '
                'stroke="#ff0000"/>' for i in range(n))
    v = "".join(f'<line x1="{0.05 * i:.2f}" y1="0" x2="{0.05 * i:.2f}" y2="100" '
                'stroke="#0000ff"/>' for i in range(n))
    path.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="100mm" '
                    f'viewBox="0 0 100 100">{h}{v}</svg>')


def test_svg_with_one_20k_segment_path_is_refused_before_the_graph(tmp_path):
    from fabkit.errors import LimitExceeded
    from fabkit.origami import CreaseMesh
    f = tmp_path / "zig.svg"
    _zigzag_svg(f)
    with pytest.raises(LimitExceeded, match="draws 20000 line segments, more than the limit "
                       "max_segments=10000"):
        CreaseMesh.load(f)


def test_svg_grid_of_4000_lines_is_refused_by_its_pair_count(tmp_path):
    from fabkit.errors import LimitExceeded
    from fabkit.origami import CreaseMesh
    from fabkit.origami.svg_io import count_overlapping_pairs
    f = tmp_path / "grid.svg"
    _grid_svg(f)
    with pytest.raises(LimitExceeded, match="more than 1000000 pairs of its 4000 segments"):
        CreaseMesh.load(f)
    # the count itself: a 3 × 3 grid of lines has exactly 9 crossing pairs
    h = np.array([[[0.0, y], [10.0, y]] for y in (2.0, 5.0, 8.0)])
    v = np.array([[[x, 0.0], [x, 10.0]] for x in (2.0, 5.0, 8.0)])
    assert count_overlapping_pairs(np.concatenate([h, v]), 1e-3, 100) == 9


def test_crease_file_size_and_fold_element_limits(tmp_path, monkeypatch):
    import json

    from fabkit import settings as lim
    from fabkit.errors import LimitExceeded
    from fabkit.origami import CreaseMesh
    big = tmp_path / "big.fold"
    with open(big, "wb") as fh:                      # sparse: 40 MiB that take no disk
        fh.truncate(40 * 2**20)
    with pytest.raises(LimitExceeded, match=r"40\.0 MiB, more than the limit of 32 MiB"):
        CreaseMesh.load(big)
    n = 50
    fold = {"vertices_coords": [[float(i), 0.0] for i in range(n)],
            "edges_vertices": [[i, i + 1] for i in range(n - 1)]}
    f = tmp_path / "many.fold"
    f.write_text(json.dumps(fold))
    monkeypatch.setattr(lim, "limits", lim.Limits(max_elements=40))
    with pytest.raises(LimitExceeded, match="vertices_coords has 50 entries, more than the "
                       "limit max_elements=40"):
        CreaseMesh.load(f)


def test_2m_face_mesh_is_refused_from_its_header(tmp_path, capsys):
    """A real binary PLY of 1,996,002 faces (under the old 5M limit): refused from the
    header before trimesh reads a face."""
    k = 1000
    u, v = np.meshgrid(np.arange(k, dtype=np.float32), np.arange(k, dtype=np.float32))
    verts = np.stack([u.ravel(), v.ravel(), np.zeros(k * k, np.float32)], axis=1)
    i = np.arange(k - 1)
    a = (i[:, None] * k + i[None, :]).ravel()
    tri = np.concatenate([np.stack([a, a + 1, a + k], 1), np.stack([a + 1, a + k + 1, a + k], 1)])
    rec = np.zeros(len(tri), dtype=[("n", "u1"), ("f", "<i4", (3,))])
    rec["n"], rec["f"] = 3, tri
    p = tmp_path / "two_million.ply"
    with open(p, "wb") as fh:
        fh.write((f"ply\nformat binary_little_endian 1.0\nelement vertex {k * k}\n"
                  "property float x\nproperty float y\nproperty float z\n"
                  f"element face {len(tri)}\nproperty list uchar int vertex_indices\n"
                  "end_header\n").encode())
        fh.write(verts.astype("<f4").tobytes())
        fh.write(rec.tobytes())
    assert len(tri) == 2 * (k - 1) ** 2 == 1_996_002
    res = _main(capsys, "info", str(p))
    _one_error_line(res, "has 1996002 faces, more than the limit max_faces=1000000")


def test_1gb_garbage_obj_is_refused_by_its_size(tmp_path, capsys):
    p = tmp_path / "garbage.obj"
    with open(p, "wb") as fh:
        fh.write(b"v 0 0 0\nxx garbage\n")
        fh.truncate(2**30)                            # sparse: takes no disk
    res = _main(capsys, "info", str(p))
    _one_error_line(res, "1024.0 MiB, more than the limit of 256 MiB")


def test_tiny_width_is_refused_before_refinement(tmp_path, capsys):
    """Width 0.001 mm on a 1.5 m saddle: millions of curves; refused from the estimate
    area / (width · π · diagonal) before the mesh is refined or a curve traced (the check
    sits before every pattern method; parallel transport and level set took GBs here)."""
    res = _main(capsys, "panels", "builtin:saddle", "--units", "m", "--width", "0.001", "--pattern",
               "parallel-transport", "--out", str(tmp_path / "o"), "--quiet")
    _one_error_line(res, "pattern.width 0.001 mm", "pattern.max_curves=200")
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ 7. batches
def _jobs(*names):
    from fabkit.run.jobs import parse_jobs
    return [parse_jobs({"name": n, "kind": "origami",
                        "origami": {"generate": "miura:rows=2,cols=2,a=80,b=60"}}, "t")[0]
            for n in names]


def test_a_job_past_its_timeout_fails_alone(tmp_path, monkeypatch):
    from fabkit.run import batch, pipeline

    def fake_run(job, out, **kw):
        if job.name == "slow":
            t0 = time.monotonic()
            while time.monotonic() - t0 < 60:
                time.sleep(0.01)
        return {"files": []}

    monkeypatch.setattr(pipeline, "run_job", fake_run)
    res = batch.run_batch(_jobs("slow", "quick"), tmp_path / "out", workers=1, job_timeout=0.5)
    by = {r["name"]: r for r in res.results}
    assert by["slow"]["kind"] == "timeout" and "timed out after 0.5 s" in by["slow"]["error"]
    assert by["slow"]["seconds"] < 30           # stopped, not run out its 60 s
    assert by["quick"]["ok"], by["quick"]
    import signal as sig
    assert sig.getitimer(sig.ITIMER_REAL) == (0.0, 0.0)   # the alarm is disarmed again


def test_scheduler_that_never_answers_times_out(tmp_path):
    """A TCP server on loopback that accepts and never sends a byte."""
    pytest.importorskip("distributed")
    import socket
    import threading

    from fabkit.errors import InvalidInput
    from fabkit.run.batch import run_batch
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    port = srv.getsockname()[1]
    held = []
    stop = threading.Event()

    def accept():
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(srv.accept()[0])
            except OSError:
                pass

    t = threading.Thread(target=accept, daemon=True)
    t.start()
    try:
        t0 = time.monotonic()
        with pytest.raises(InvalidInput, match="did not answer within 1 s"):
            run_batch(_jobs("a", "b"), tmp_path / "out", scheduler=f"tcp://127.0.0.1:{port}",
                      connect_timeout=1.0)
        assert time.monotonic() - t0 < 60           # not the 420 s of Client(timeout=10)
    finally:
        stop.set()
        t.join(2)
        for c in held:
            c.close()
        srv.close()


_PARENT = r"""
import multiprocessing as mp, sys, time
def work(parent):
    from fabkit.run.batch import _worker_init
    _worker_init(parent)
    print("ready", flush=True)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 120:     # a long job that never reads the pool's queue
        time.sleep(0.05)
if __name__ == "__main__":
    import os
    p = mp.get_context("spawn").Process(target=work, args=(os.getpid(),))
    p.start()
    print(p.pid, flush=True)
    time.sleep(120)
"""


def _alive(pid):
    """Running (a zombie left to a reaper that does not reap counts as ended)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except FileNotFoundError:
        return False


def test_worker_dies_with_its_parent(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(_PARENT)
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
        assert parent.stdout.readline().strip() == "ready"   # the worker is in its job
        assert _alive(child)                      # alive while its parent lives
        parent.kill()
        parent.wait(30)
        deadline = time.monotonic() + 30          # PDEATHSIG: at once; the pid watch: 0.5 s
        while time.monotonic() < deadline and _alive(child):
            time.sleep(0.1)
        if _alive(child):
            os.kill(child, signal.SIGKILL)
            pytest.fail("the worker outlived its parent by 30 s")
    finally:
        if parent.poll() is None:
            parent.kill()


# ------------------------------------------------------------------ 8-9. bad input exits 2
import _hostile  # noqa: E402  (tests/ is on the path, as for _meshes)


@pytest.mark.parametrize("case", sorted(_hostile.NEEDLE))
def test_listed_input_exits_2_with_one_line(tmp_path, capsys, case):
    res = _main(capsys, *_hostile.argv(case, tmp_path), "--out", str(tmp_path / "o"),
                "--quiet")
    res.stderr = "\n".join(ln for ln in res.stderr.splitlines() if not ln.startswith("warning:"))
    _one_error_line(res, _hostile.NEEDLE[case])
    assert not (tmp_path / "o").exists()


def test_svg_viewbox_that_cannot_scale_is_refused(tmp_path):
    from fabkit.errors import InvalidInput
    from fabkit.origami.svg_io import load_svg
    for case in ("viewBox 0 0", "viewBox 0 0 0 0"):
        with pytest.raises(InvalidInput, match=r"viewBox=.* cannot scale the drawing"):
            load_svg(_hostile.argv(case, tmp_path)[1])
    m = load_svg(_hostile.argv("width emm", tmp_path)[1])  # no unit to read: user units
    assert m.units == "px"
    assert np.ptp(m.vertices_coords[:, 0]) == pytest.approx(100.0)


def test_long_error_values_are_cut(tmp_path, capsys):
    (tmp_path / "j.toml").write_text('name = "a"\nkind = "origami"\n[origami]\ngenerate = "'
                                     + "x" * 1_000_000 + '"\n')
    res = _main(capsys, "run", str(tmp_path / "j.toml"), "--out", str(tmp_path / "o"))
    _one_error_line(res)


# ------------------------------------------------------------------ 10. library API errors
def _api_cases():
    from fabkit.geometry.builtin import plane
    from fabkit.geometry.surface import Surface
    from fabkit.origami.generators import miura_ori
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    s = plane(100.0, 100.0, resolution=3)
    third = [[1 / 3, 1 / 3, 1 / 3]]

    def thicken_none():
        from fabkit.thickening.panels import thicken
        thicken(None, 3.0)

    def collisions():
        from fabkit.thickening.collide import check_collisions
        from fabkit.thickening.panels import thicken
        check_collisions(thicken(miura_ori(2, 2, 10, 10), 1.0), samples=-5)

    return {
        "ragged faces": (lambda: Surface(V, [[0, 1, 2], [1, 3]]), "ragged|faces must"),
        "complex coordinates": (lambda: Surface(V + 1j, [[0, 1, 2], [1, 3, 2]]), "complex"),
        "locate([])": (lambda: s.locate([]), "shape"),
        "point_at face 1e9": (lambda: s.point_at([10**9], third), "outside 0..7"),
        "point_at face -1": (lambda: s.point_at([-1], third), "outside 0..7"),
        "thicken(None)": (thicken_none, "CreaseMesh"),
        "check_collisions(samples=-5)": (collisions, "samples"),
        "miura_ori(10**7, 10**7)": (lambda: miura_ori(10**7, 10**7, 10, 10),
                                    "panels: 100000000000000 is more than"),
        "miura_ori(inf, 2)": (lambda: miura_ori(float("inf"), 2, 10, 10), "rows"),
    }


@pytest.mark.parametrize("case", ["ragged faces", "complex coordinates", "locate([])",
                                  "point_at face 1e9", "point_at face -1", "thicken(None)",
                                  "check_collisions(samples=-5)", "miura_ori(10**7, 10**7)",
                                  "miura_ori(inf, 2)"])
def test_api_raises_fabkit_errors(case):
    from fabkit.errors import FabkitError
    fn, pattern = _api_cases()[case]
    with pytest.raises(FabkitError, match=pattern):
        fn()


def test_point_at_still_answers_inside():
    from fabkit.geometry.builtin import plane
    s = plane(100.0, 100.0, resolution=3)
    p = s.point_at([0], [[1.0, 0.0, 0.0]])
    assert np.allclose(p[0], s.vertices[s.faces[0, 0]])


def test_interrupt_line_speaks_of_an_output_folder_only_where_there_is_one(tmp_path):
    from fabkit._util.fileio import InterruptedAfterCommit, OutputDir, forget_completed
    from fabkit.run.cli import _interrupted
    forget_completed()  # as main() does for each command
    assert _interrupted(["check", "builtin:plane"]) == "error: interrupted"
    assert _interrupted(["--quiet", "info", "x.obj"]) == "error: interrupted"
    assert _interrupted(["origami", "--generate", "miura"]).endswith(
        "the output folder was left as it was")
    with OutputDir(tmp_path / "o") as od:  # once the new run is in place, it says so
        od.path("a.txt").write_text("a")
    assert _interrupted(["origami", "--generate", "miura"]) == InterruptedAfterCommit.LINE
    OutputDir(tmp_path / "p").abort()  # a folder opened since: not in place again
    assert _interrupted(["origami", "--generate", "miura"]).endswith("left as it was")


def test_cli_reorients_a_mesh_instead_of_asking_for_repair_true(tmp_path, capsys):
    """Triangles listed in clashing orders: the library asks for repair=True, which a
    user of the command line cannot pass; the command reorients instead."""
    p = tmp_path / "flip.obj"
    p.write_text("v 0 0 0\nv 10 0 0\nv 10 10 0\nv 0 10 0\nv 5 5 1\n"   # a fan, one face
                 "f 1 2 5\nf 2 3 5\nf 4 3 5\nf 4 1 5\n")                # listed backwards
    from fabkit.errors import GeometryError
    from fabkit.geometry.surface import Surface
    with pytest.raises(GeometryError, match="repair=True"):
        Surface.load(p)
    res = _main(capsys, "info", str(p), "--json")
    assert res.returncode == 0, res.stderr
    import json
    assert json.loads(res.stdout)["faces"] == 4


# ------------------------------------------------------------------ 7. a scheduler lost mid-batch
class _Fut:
    """A Dask future's surface as the batch uses it."""

    def __init__(self, result=None, error=None, done=True):
        self._r, self._e, self._done, self.cancelled = result, error, done, False

    def done(self):
        return self._done

    def result(self):
        if self._e is not None:
            raise self._e
        return self._r

    def cancel(self):
        self.cancelled = True


def _payload(*names):
    return [(json.dumps({"name": n}), f"/nowhere/{n}") for n in names]


def test_scheduler_that_dies_mid_batch_fails_each_job_not_back():
    """The client cancels the futures when it loses the scheduler: the job already back
    keeps its result, every other one is reported with the reason and what to do."""
    pytest.importorskip("distributed")
    from distributed.client import FutureCancelledError

    from fabkit.run.batch import _collect
    ok = {"name": "a", "ok": True, "error": None, "out": "/nowhere/a", "seconds": 1.0}
    futs = [_Fut(ok), _Fut(error=FutureCancelledError("k", "scheduler-connection-lost")),
            _Fut(done=False)]
    seen = []
    res = _collect(None, futs, _payload("a", "b", "c"), "tcp://h:1", seen.append, None,
                   None, 1.0)
    assert res[0] == ok
    assert [r["kind"] for r in res[1:]] == ["scheduler", "scheduler"]
    assert all("scheduler-connection-lost" in r["error"] and "run the batch again"
               in r["error"] for r in res[1:])
    assert [r["name"] for r in res] == ["a", "b", "c"] and len(seen) == 3
    assert futs[2].cancelled


def test_scheduler_that_stops_answering_mid_batch_fails_the_jobs(monkeypatch):
    """No job back for PING s: the scheduler is asked; no answer fails the rest."""
    from fabkit.run import batch

    class Client:
        scheduler = SimpleNamespace(identity=None)

        def sync(self, fn, callback_timeout=None):
            raise TimeoutError

    monkeypatch.setattr(batch, "PING", 0.05)
    futs = [_Fut(done=False), _Fut(done=False)]
    t0 = time.monotonic()
    res = batch._collect(Client(), futs, _payload("a", "b"), "tcp://h:1", None, None, None,
                         2.0)
    assert time.monotonic() - t0 < 5  # not forever: PING plus one poll, with a margin
    assert [r["kind"] for r in res] == ["scheduler", "scheduler"]
    assert "no answer within 2 s" in res[0]["error"]
    assert all(f.cancelled for f in futs)
