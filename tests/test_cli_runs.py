"""Bad input anywhere in the run commands: exit 2, one `error:` line, no traceback, no files."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from fabkit.geometry.builtin import roof


def assert_clean_failure(res, pattern, tmp_path, before):
    assert res.returncode == 2, res.stderr[-2000:]
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("error: ")
    assert re.search(pattern, lines[0]), lines[0]
    assert "Traceback" not in res.stderr
    assert sorted(os.listdir(tmp_path)) == before  # nothing written, no staging left


MESHES = {
    "empty.obj": (b"", "is empty"),
    "garbage.stl": (b"\x00\x01garbage" * 20, "could not read|no triangles|mesh file"),
    "nan.obj": (b"v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "NaN"),
    "index.obj": (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n", "outside|index|could not"),
}


@pytest.mark.parametrize("name", sorted(MESHES))
def test_panels_bad_mesh(run, tmp_path, name):
    data, pattern = MESHES[name]
    (tmp_path / name).write_bytes(data)
    before = sorted(os.listdir(tmp_path))
    res = run(["panels", name, "--width", "100", "--out", "out"], tmp_path)
    assert_clean_failure(res, pattern, tmp_path, before)


def test_panels_impossible_parameters(run, tmp_path):
    roof(resolution=15).trimesh.export(tmp_path / "roof.ply")
    before = sorted(os.listdir(tmp_path))
    for args, pattern in [
        (["--width", "-5"], r"--width must be > 0, got '-5'"),
        (["--width", "12 parsecs"], r"--width: unknown unit 'parsecs'"),
        (["--width", "100", "--material", "cheese"], r"unknown material 'cheese'.*steel"),
        (["--width", "100", "--sheet", "big"], r"--sheet must be WIDTHxHEIGHT"),
        (["--width", "100", "--kerf", "-1"], r"--kerf must be ≥ 0"),
        (["--width", "1e9"], r"width|larger"),
    ]:
        res = run(["panels", "roof.ply", *args, "--out", "out"], tmp_path)
        assert_clean_failure(res, pattern, tmp_path, before)


FOLDS = {
    "truncated.fold": (b'{"file_spec": 1.1, "vertices_coords": [[0,0],[1,0]',
                       "JSON|truncated|parse"),
    "letters.fold": (b'{"vertices_coords": [[0,0],[1,0],[1,1],[0,1]], "edges_vertices": '
                     b'[[0,1],[1,2],[2,3],[3,0],[0,2]], "edges_assignment": '
                     b'["B","B","B","B","Q"]}', "assignment|'Q'"),
    "missing.fold": (b'{"vertices_coords": [[0,0],[1,0],[1,1]], "edges_vertices": [[0,1],[1,2],'
                     b'[2,0]], "edges_assignment": ["B","B","B"], "faces_vertices": [[0,1,7]]}',
                     "faces|vertex|vertices"),
}


@pytest.mark.parametrize("name", sorted(FOLDS))
def test_origami_bad_fold(run, tmp_path, name):
    data, pattern = FOLDS[name]
    (tmp_path / name).write_bytes(data)
    before = sorted(os.listdir(tmp_path))
    res = run(["origami", name, "--out", "out"], tmp_path)
    assert_clean_failure(res, pattern, tmp_path, before)


def test_origami_impossible_parameters(run, tmp_path):
    before = sorted(os.listdir(tmp_path))
    gen = "miura:rows=3,cols=3,a=80,b=60,alpha_deg=65"
    for args, pattern in [
        (["--generate", gen, "--thickness", "0"], r"thickness"),
        (["--generate", gen, "--min-angle-deg", "200"], r"min_angle_deg"),
        (["--generate", gen, "--fold-deg", "179", "--min-angle-deg", "30"],
         r"outside the folding range"),
        (["--generate", gen, "--thickness", "60"], r"too small for its setbacks"),
        (["--generate", "kite:rows=2"], r"unknown crease-mesh generator"),
        ([], r"give a crease-pattern FILE"),
        (["nope.fold"], r"does not exist|no such|not found"),
    ]:
        res = run(["origami", *args, "--out", "out"], tmp_path)
        assert_clean_failure(res, pattern, tmp_path, before)


def test_run_broken_or_missing_job(run, tmp_path):
    (tmp_path / "broken.toml").write_text('name = "x"\n[input\n')
    (tmp_path / "bad.toml").write_text('name = "x"\nkind = "panels"\n[input]\nbuiltin = "roof"\n'
                                       '[pattern]\nwidth = "wide"\n')
    before = sorted(os.listdir(tmp_path))
    assert_clean_failure(run(["run", "broken.toml", "--out", "out"], tmp_path),
                         "not valid TOML", tmp_path, before)
    assert_clean_failure(run(["run", "bad.toml", "--out", "out"], tmp_path),
                         r"pattern\.width", tmp_path, before)
    assert_clean_failure(run(["run", "missing.toml", "--out", "out"], tmp_path),
                         "does not exist", tmp_path, before)


def test_one_real_process_end_to_end_error(tmp_path):
    """The same through a real process: exit status 2, one line, no traceback."""
    (tmp_path / "nan.obj").write_bytes(MESHES["nan.obj"][0])
    res = subprocess.run([sys.executable, "-m", "fabkit", "panels", "nan.obj", "--width", "100",
                          "--out", "out"], capture_output=True, text=True, cwd=tmp_path,
                         timeout=600)
    assert_clean_failure(res, "NaN", tmp_path, ["nan.obj"])


def test_check_reports_admissibility_and_conditions(run, tmp_path):
    import json
    # the panels `panels` would make, each judged by its own surface (sphere R = 1000 mm:
    # binormal panels of geodesics have K = −τ_g² = 0 ... −1/R², ρ ≥ 1000 mm)
    ok = run(["check", "builtin:sphere_cap:11", "--width", "150", "--material", "mdf",
              "--thickness", "4", "--json"], tmp_path)
    assert ok.returncode == 0
    data = json.loads(ok.stdout)
    assert data["admissible_width"] > 150 and data["panels"] == len(data["table"]) > 1
    wide = run(["check", "builtin:roof:31", "--width", "5000", "--json"], tmp_path)
    assert wide.returncode == 3
    assert json.loads(wide.stdout)["table"][0]["admissible"] is False
    miura = run(["check", "generate:miura:rows=3,cols=3", "--json"], tmp_path)
    assert miura.returncode == 0
    assert json.loads(miura.stdout)["kinds"] == {"4FL": 4}
    # a single vertex with unequal alternating angles is not flat-foldable (Kawasaki)
    (tmp_path / "bad.fold").write_text(json.dumps({
        "vertices_coords": [[0, 0], [1, 0], [0.3, 1], [-1, 0.2], [0.1, -1], [1, 1], [-1, 1],
                            [-1, -1], [1, -1]],
        "edges_vertices": [[0, 1], [0, 2], [0, 3], [0, 4], [1, 5], [5, 2], [2, 6], [6, 3],
                           [3, 7], [7, 4], [4, 8], [8, 1]],
        "edges_assignment": ["M", "V", "V", "V", "B", "B", "B", "B", "B", "B", "B", "B"]}))
    bad = run(["check", "bad.fold", "--json"], tmp_path)
    assert bad.returncode == 3
    report = json.loads(bad.stdout)
    assert report["ok"] is False
    assert any("vertex 0" in v for v in report["violations"])
