"""Fabrication runs end to end: files read back by their own libraries, determinism,
all-or-nothing output, batches on processes and on a Dask cluster."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from fabkit.errors import FabkitError, InvalidInput
from fabkit.run.batch import run_batch
from fabkit.run.jobs import parse_jobs
from fabkit.run.pipeline import crease_from_spec, run_job


def origami_job(name="m", **over):
    o = {"generate": "miura:rows=3,cols=3,a=80,b=60,alpha_deg=65", "thickness": 3.0,
         "min_angle_deg": 30.0, "fold_deg": 80.0, "frames": 4}
    o.update(over)
    return parse_jobs({"name": name, "kind": "origami", "origami": o,
                       "sheet": {"size": [600.0, 400.0], "margin": 5.0, "spacing": 3.0}},
                      "test")[0]


@pytest.fixture(scope="module")
def origami_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "out"
    return out, run_job(origami_job(), out)


def test_origami_run_files_read_back(origami_run):
    out, rep = origami_run
    names = {f["path"] for f in rep["files"]}
    assert {"folded.step", "flat.step", "crease.fold", "sheets/membrane-front.dxf"} <= names
    assert (out / "report.html").read_text().count("<img") >= 2
    # STEP: 2 valid solids per facet with their names, volume = area·t minus setbacks
    from fabkit.exporters.step import read_step
    parts = read_step(out / "folded.step")
    assert len(parts) == 2 * 9
    assert all(p.valid for p in parts)
    assert {p.name for p in parts} == {f"F{i}{s}" for i in range(9) for s in "+-"}
    flat = {p.name: p.volume for p in read_step(out / "flat.step")}
    folded = {p.name: p.volume for p in parts}
    for k in flat:
        assert folded[k] == pytest.approx(flat[k], rel=1e-6)
    # FOLD loads back with the same facets
    from fabkit.origami import CreaseMesh
    cm = CreaseMesh.load(out / "crease.fold")
    assert cm.n_faces == 9
    # DXF: ezdxf recover finds no errors, mm units, closed CUT polylines
    import ezdxf
    from ezdxf import recover
    for f in names:
        if f.endswith(".dxf"):
            doc, auditor = recover.readfile(out / f)
            assert not auditor.has_errors
            assert doc.header["$INSUNITS"] == 4
            cuts = doc.modelspace().query('LWPOLYLINE[layer=="CUT"]')
            assert len(cuts) > 0
            assert all(e.closed for e in cuts)
    assert ezdxf.__version__
    # the report's checksums are the files' checksums
    from fabkit._util.fileio import sha256_file
    for f in rep["files"]:
        if f["path"] != "report.json":
            assert sha256_file(out / f["path"]) == f["sha256"]
    data = json.loads((out / "report.json").read_text())
    assert data["summary"]["collision_free"] is True
    assert data["summary"]["max_closure_residual"] < 1e-9
    assert data["run"]["stages"][0]["stage"] == "crease mesh"


def test_same_job_same_files(origami_run, tmp_path):
    out, rep = origami_run
    rep2 = run_job(origami_job(), tmp_path / "again")
    a = {f["path"]: f["sha256"] for f in rep["files"] if f["path"] != "report.json"}
    b = {f["path"]: f["sha256"] for f in rep2["files"] if f["path"] != "report.json"}
    assert a == b
    ja = json.loads((out / "report.json").read_text())
    jb = json.loads((tmp_path / "again" / "report.json").read_text())
    ja.pop("run")
    jb.pop("run")
    assert ja == jb


def test_failed_run_leaves_folder_as_it_was(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("old")
    with pytest.raises(InvalidInput, match=r"fold_deg = 179° is outside the folding range"):
        run_job(origami_job(fold_deg=179.0), out)
    assert sorted(os.listdir(out)) == ["keep.txt"]
    assert sorted(os.listdir(tmp_path)) == ["out"]


def test_failure_in_the_last_exporter_leaves_nothing(tmp_path, monkeypatch):
    import fabkit.thickening.panels as panels
    boom = RuntimeError("disk full while writing the last file")

    def fail(*a, **k):
        raise boom

    monkeypatch.setattr(panels.ThickOrigami, "assembly_templates", fail)
    with pytest.raises(RuntimeError, match="disk full"):
        run_job(origami_job(), tmp_path / "out")
    assert os.listdir(tmp_path) == []


def test_generator_spec_errors():
    with pytest.raises(InvalidInput, match="unknown crease-mesh generator 'kite'"):
        crease_from_spec("kite:rows=2")
    with pytest.raises(InvalidInput, match="must be a number"):
        crease_from_spec("miura:rows=two")
    with pytest.raises(FabkitError):
        crease_from_spec("miura:rows=2,cols=2,wobble=3")
    m = crease_from_spec("miura:rows=2,cols=3,a=10,b=10,alpha_deg=60")
    assert m.n_faces == 6
    # the job's units reach the generated mesh (never assumed to be mm)
    assert crease_from_spec("miura:rows=2,cols=3,a=0.1,b=0.1", "m").units == "m"
    assert np.isfinite(m.vertices).all()


def test_batch_one_failure_others_finish(tmp_path):
    jobs = [origami_job("good"), origami_job("bad", fold_deg=179.0)]
    res = run_batch(jobs, tmp_path / "batch", workers=2)
    by = {r["name"]: r for r in res.results}
    assert by["good"]["ok"]
    assert not by["bad"]["ok"]
    assert "outside the folding range" in by["bad"]["error"]
    assert (tmp_path / "batch" / "good" / "report.json").exists()
    assert not (tmp_path / "batch" / "bad").exists()
    summary = json.loads((tmp_path / "batch" / "batch.json").read_text())
    assert summary["succeeded"] == 1
    assert summary["failed"][0]["name"] == "bad"


def test_batch_on_local_dask_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        res = run_batch([origami_job("d1"), origami_job("d2", min_angle_deg=40.0)],
                        tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert res.ok
    assert res.scheduler.startswith("tcp://127.0.0.1")
    r1 = json.loads((tmp_path / "dask" / "d1" / "report.json").read_text())
    r2 = json.loads((tmp_path / "dask" / "d2" / "report.json").read_text())
    assert r1["summary"]["fold_range_deg"][1] == pytest.approx(150.0)
    assert r2["summary"]["fold_range_deg"][1] == pytest.approx(140.0)


def test_the_deviation_note_names_the_worst_share_and_the_width_for_it():
    """_deviation_note: the panel with the largest deviation / width is named; the width
    for 1 % is the least 0.01·w²/deviation over the panels (deviation ∝ w² for straight
    rulings tangent to the surface); no note when every panel is within 1 %."""
    from fabkit.run.panels import _deviation_note

    rows = [{"id": "S0", "width": 1000.0, "deviation_max": 20.0},   # 2 %, 500 mm
            {"id": "S1", "width": 500.0, "deviation_max": 8.0},     # 1.6 %, 312.5 mm
            {"id": "S2", "width": 800.0, "deviation_max": None}]
    note = _deviation_note(rows)
    assert note is not None and "2 % of its panel's width (S0" in note
    assert "about 312.5 mm wide" in note
    assert _deviation_note([{"id": "S0", "width": 1000.0, "deviation_max": 9.9}]) is None
    assert _deviation_note([]) is None


def test_the_report_keeps_python_s_developer_warnings_out(tmp_path, monkeypatch):
    """A SIGTERM during an import leaves an unclosed .pyc behind (ResourceWarning) — CI
    once saw it printed above ``error: interrupted``; the run's own warnings still come."""
    import warnings

    import fabkit.thickening.panels as panels
    real = panels.ThickOrigami.assembly_templates

    def noisy(self, *a, **k):
        warnings.warn("unclosed file <_io.BufferedReader name='x.pyc'>", ResourceWarning,
                      stacklevel=2)
        warnings.warn("old API", DeprecationWarning, stacklevel=2)
        warnings.warn("hinge offset clipped", UserWarning, stacklevel=2)
        return real(self, *a, **k)

    monkeypatch.setattr(panels.ThickOrigami, "assembly_templates", noisy)
    with warnings.catch_warnings(record=True) as after:
        warnings.simplefilter("always")
        rep = run_job(origami_job(), tmp_path / "out")
    assert "hinge offset clipped" in rep["warnings"]
    assert not [w for w in rep["warnings"] if "unclosed" in w or "old API" in w]
    assert [str(w.message) for w in after] == rep["warnings"]


def test_the_seam_note_names_the_worst_gap_and_overlap_over_1_percent():
    """_seam_note: the pair with the largest gap and the one with the largest overlap,
    each only where it exceeds 1 % of the width, and how many seams are within."""
    from types import SimpleNamespace as Seam

    from fabkit.run.panels import _seam_note

    seams = [Seam(a="S0", b="S1", max_gap=25.0, max_overlap=0.0),     # 2.5 % of 1 m
             Seam(a="S1", b="S2", max_gap=4.0, max_overlap=9.0),
             Seam(a="S2", b="S3", max_gap=1.0, max_overlap=12.0)]     # 1.2 %
    note = _seam_note(seams, 1000.0)
    assert note is not None
    assert "gap 25 mm (2.5 % of the width, S0 | S1)" in note
    assert "overlap 12 mm (1.2 % of the width, S2 | S3)" in note
    assert "1 of 3 seams are within 1 %" in note
    only_gap = _seam_note(seams[:1], 1000.0)
    assert only_gap is not None and "overlap" not in only_gap
    assert _seam_note(seams[1:2], 1000.0) is None      # 0.4 % / 0.9 %
    assert _seam_note([], 1000.0) is None


def test_a_part_left_out_at_the_unfolding_is_not_in_the_evaluation(run, tmp_path,
                                                                   monkeypatch):
    """A panel whose flat outline cannot be cut is reported and left out (the job goes
    on); the report's evaluation, seams and maxima are those of the panels delivered
    (the mountain patch's evaluation had |K| 0.45 /mm² and an overlap beside a part
    left out, where the delivered panels reached 0.15)."""
    from pathlib import Path

    import fabkit.fabrication.checks as checks
    from fabkit.errors import GeometryError

    real = checks.check_flat_part

    def refuse_s1(part, *a, **kw):
        if part.id.split("-")[0] == "S1":
            raise GeometryError(f"outline of part {part.id} intersects itself (test)")
        return real(part, *a, **kw)

    monkeypatch.setattr(checks, "check_flat_part", refuse_s1)
    hypar = Path(__file__).parent / "data" / "meshes" / "hypar.obj"
    r = run(["panels", str(hypar), "--units", "m", "--width", "900mm", "--thickness", "4mm",
             "--formats", "dxf", "--out", "o"], tmp_path)
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    assert [d["id"] for d in rep["dropped"] if d["action"] == "left out"] == ["S1"]
    ids = {p["id"] for p in rep["panels"]}
    assert "S1" not in ids and len(ids) >= 3
    ev = rep["evaluation"]
    assert ev["seams"] and all(sm["a"] in ids and sm["b"] in ids for sm in ev["seams"])
    assert ev["abs_gaussian_max"] == pytest.approx(
        max(p["abs_gaussian_max"] for p in rep["panels"]))
    assert ev["deviation_max"] == pytest.approx(max(p["deviation_max"] for p in rep["panels"]))
