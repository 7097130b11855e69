"""Secant placement of developable panels (issue 19: deviation from the surface).

Oracle: on a sphere of radius R every pair of orthogonal directions is conjugate, so the
tangent developable along a great circle is the circumscribed cylinder of radius R about
the circle's axis; its ruling at distance v from the circle lies √(R² + v²) − R ≈ v²/2R
off the sphere. Offset inwards by half of that (``placement="secant"``) it cuts the
sphere, and the largest deviation halves. Meshes are Delaunay triangulations of seeded
random points on the exact surface (``tests/_meshes.py``)."""

from __future__ import annotations

import json
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from _meshes import cylinder, jittered, paraboloid, sphere

from fabkit import patterns
from fabkit import strips as S
from fabkit.errors import InvalidInput
from fabkit.strips.placement import offset_vectors

R = 1000.0


@pytest.fixture(scope="module")
def cap():
    return jittered(sphere(R, 0.9), 33, seed=3)


def _great_circle(s):
    """The geodesic through the pole along x, both ways to the boundary."""
    from fabkit.patterns import join_rays
    loc = s.locate(np.array([[0.0, 0.0, R]]))
    p = np.asarray(loc.points)
    d = np.array([[1.0, 0.0, 0.0]])
    fw = s.trace_geodesics(p, d, np.array([5000.0]))[0]
    bw = s.trace_geodesics(p, -d, np.array([5000.0]))[0]
    return join_rays(s, bw, fw)


@pytest.mark.parametrize("optimize", [True, False])
def test_secant_panel_on_a_sphere_halves_the_circumscribed_cylinders_deviation(cap, optimize):
    c = _great_circle(cap)
    w = 300.0
    v = w / 2
    dev = math.sqrt(R * R + v * v) - R              # 11.2 mm at the trims, closed form
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        tan = S.tangent_developable(cap, [c], width=w, optimize=optimize)
        sec = S.tangent_developable(cap, [c], width=w, optimize=optimize, placement="secant")
    assert [t.meta["placement"]["kind"] for t in tan] == ["tangent"] * len(tan)
    assert all(t.meta["placement"]["offset"] == 0.0 for t in tan)
    dt = max(t.meta["deviation_max"] for t in tan)
    ds = max(t.meta["deviation_max"] for t in sec)
    assert dt == pytest.approx(dev, rel=0.1)
    assert ds == pytest.approx(dev / 2, rel=0.15)
    for t in sec:
        d = t.meta["placement"]["offset"]
        assert abs(d) == pytest.approx(dev / 2, rel=0.15)
        # inwards: the centre line moved to radius R − dev/2
        r = np.linalg.norm(t.center, axis=1)
        assert np.median(r) == pytest.approx(R - dev / 2, abs=0.15 * dev)
        # still developable as measured, and the same width
        assert np.abs(t.gaussian_curvature()).max() <= 1e-6 / R ** 2
        assert np.median(t.widths) == pytest.approx(w, rel=0.02)


def test_secant_panels_of_a_pattern_on_a_jittered_paraboloid():
    """A parallel-transport pattern on z = a x² + b y²: every secant panel's largest
    deviation is at most 0.6 of its tangent twin's (0.5 in the limit; measured
    0.51-0.52 here), |K| stays below 1e-6 of the surface's |K|max (the issue's goal),
    seams stay within 1 % of the width."""
    a, b = 2.5e-4, 1.0e-4
    s = jittered(paraboloid(2000.0, a, b), 25, seed=5)
    cs = patterns.parallel_transport(s, width=200.0).curves
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        tan = S.tangent_developable(s, cs, width=200.0)
        sec = S.tangent_developable(s, cs, width=200.0, placement="secant")
    assert [t.id for t in tan] == [t.id for t in sec]
    for t, u in zip(tan, sec):
        assert u.meta["deviation_max"] <= 0.6 * t.meta["deviation_max"]
    ev = S.evaluate(sec, s)
    kmax = 4 * a * b
    assert ev.abs_gaussian_max <= 1e-6 * kmax
    wd = float(np.median(np.concatenate([t.widths for t in sec])))
    assert ev.max_gap <= 0.01 * wd and ev.max_overlap <= 0.01 * wd


def test_face_offset_keeps_each_quad_in_its_offset_plane():
    """The offset of a strip of planar quads: both moved rulings of a quad lie in the
    plane of that quad moved by the distance (a cone's quads, exactly planar)."""
    t = np.linspace(0.0, 1.2, 9)
    apex = np.array([0.0, 0.0, 3.0])
    base = np.stack([np.cos(t), np.sin(t), 0 * t], 1) * 2.0
    center = base + 0.3 * (apex - base)
    rul = (apex - base) / np.linalg.norm(apex - base, axis=1)[:, None]
    like = np.stack([np.cos(t), np.sin(t), np.full_like(t, 0.5)], 1)
    d = 0.05
    w = offset_vectors(center, rul, like, d)
    for i in range(len(t) - 1):
        n = np.cross(center[i + 1] - center[i], rul[i])
        n /= np.linalg.norm(n)
        n = n if n @ like[i] > 0 else -n
        for j in (i, i + 1):
            for v in (-0.5, 0.0, 0.7):        # anywhere on the moved ruling
                q = center[j] + w[j] + v * rul[j]
                assert (q - center[i]) @ n == pytest.approx(d, abs=1e-9)


def test_bad_placement(cap):
    c = _great_circle(cap)
    with pytest.raises(InvalidInput, match="placement must be one of tangent, secant"):
        S.tangent_developable(cap, [c], width=300.0, placement="inside")


HYPAR = Path(__file__).parent / "data" / "meshes" / "hypar.obj"   # a Rhino export, metres


def test_secant_placement_through_the_cli_on_the_rhino_hypar(run, tmp_path):
    """``fabkit panels --placement secant`` on a real coarse export: the report's largest
    deviation is at most 0.6 of the tangent run's (measured 18.1 / 35.8 mm), the panels
    stay developable, end at the boundary (overhang sideways ≤ 1 mm) and are cut; the
    DXF sheets read back with ezdxf."""
    import ezdxf

    reps = {}
    for pl in ("tangent", "secant"):
        r = run(["panels", str(HYPAR), "--units", "m", "--width", "1m", "--thickness",
                 "4mm", "--method", "tangent-developable", "--placement", pl, "--formats", "dxf",
                 "--out", f"out_{pl}"], tmp_path)
        assert r.returncode == 0, r.stderr
        reps[pl] = json.loads((tmp_path / f"out_{pl}" / "report.json").read_text())
    t, s = (reps[k]["evaluation"] for k in ("tangent", "secant"))
    assert reps["secant"]["summary"]["panel_placement"] == "secant"
    assert reps["tangent"]["summary"]["panel_placement"] == "tangent"
    assert s["deviation_max"] <= 0.6 * t["deviation_max"]
    assert s["abs_gaussian_max"] <= 1e-6 * 0.0576e-6          # the hypar's |K|max, 1/mm²
    assert s["overhang_max"] <= 1.0
    wd = 1000.0
    assert s["max_gap"] <= 0.01 * wd and s["max_overlap"] <= 0.01 * wd
    # every seam is in the report (the seam note points there), its shares of the width
    # agree with its millimetres, and the largest are the evaluation's maxima
    seams = s["seams"]
    ids = {p["id"] for p in reps["secant"]["panels"]}
    assert len(seams) >= len(ids) - 1 and all(sm["a"] in ids and sm["b"] in ids for sm in seams)
    assert max(sm["max_gap"] for sm in seams) == pytest.approx(s["max_gap"])
    assert max(sm["max_overlap"] for sm in seams) == pytest.approx(s["max_overlap"])
    assert all(sm["gap_share"] == pytest.approx(sm["max_gap"] / wd) for sm in seams)
    html = (tmp_path / "out_secant" / "report.html").read_text()
    table = html.split("<h2>Seams")[1].split("</table>")[0]
    assert table.count("<tr>") == len(seams) + 1
    dxfs = sorted((tmp_path / "out_secant" / "sheets").glob("*.dxf"))
    assert len(dxfs) == reps["secant"]["summary"]["sheets"]
    n = sum(len(ezdxf.readfile(f).modelspace().query('LWPOLYLINE[layer=="CUT"]'))
            for f in dxfs)
    assert n >= reps["secant"]["summary"]["flat_parts"]


def test_secant_placement_of_binormal_panels_is_refused(run, tmp_path):
    r = run(["panels", str(HYPAR), "--units", "m", "--width", "500mm", "--placement",
             "secant", "--out", "o"], tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert "placement" in lines[0] and "tangent-developable" in lines[0]
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_tangent_developable_panels_come_out_as_wide_as_asked(run, tmp_path):
    """A tangent-developable panel spans two curve spacings (it lies on every other curve
    and reaches to the curves beside it, paper 1 Fig. 10), so ``--width`` is met by
    curves laid half of it apart: on the Rhino hypar at 1 m the panels' median width is
    1 m (with the curves 1 m apart they were 2 m wide and the run failed, no piece fitting
    the 2440 × 1220 sheet; on libigl's roof at 2.5 m 13 of 17 panels did not fit a
    12 m × 3 m plate: 4.7 % covered)."""
    r = run(["panels", str(HYPAR), "--units", "m", "--width", "1m", "--thickness", "4mm",
             "--method", "tangent-developable", "--placement", "tangent", "--formats", "dxf",
             "--out", "o"], tmp_path)
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    assert rep["pattern_metrics"]
    assert any("curves are 500 mm apart for panels 1000 mm wide" in n for n in rep["notes"])
    whole = [p for p in rep["panels"] if p["clipped_rulings"] < p["rulings"]]
    assert whole                                   # not every ruling cut at the boundary
    widths = np.array([p["width"] for p in rep["panels"]])
    assert 0.8 * 1000.0 <= np.median(widths) <= 1.2 * 1000.0
    assert not rep["dropped"]
    assert rep["coverage"]["panel_coverage"] >= 0.85
    # each panel's deviation in its row; straight rulings tangent to a hypar (κ_n up to
    # 0.24 /m) leave it by 2-4 % of a 1 m width (measured 2.1-3.6 %), so the report says
    # how narrow the panels would have to be for 1 %: 0.01·w²/deviation of the tightest
    # panel (measured 274 mm; a run at 273 mm: every panel within 1.16 %, median 0.80 %)
    share = [p["deviation_max"] / p["width"] for p in rep["panels"]]
    assert min(share) > 0.01
    (note,) = [n for n in rep["notes"] if "of its panel's width" in n]
    want = min(0.01 * p["width"] ** 2 / p["deviation_max"] for p in rep["panels"])
    assert f"about {want:.4g} mm wide" in note
    assert 0.1 * 1000.0 < want < 0.5 * 1000.0


def test_a_barrel_vault_is_panelled_across_its_span(run, tmp_path):
    """Tangent-developable panels on an evolution with no source given are also tried on
    curves grown along the direction the surface is most curved in, and the better kept.
    A jittered barrel vault (R 1 m, 144° of arc, 6 m long: the longest axis runs along
    its generators, straight curves whose conjugate rulings are undetermined) gave 50
    panels, most binormal fills, 19.6 mm (3.9 % of the width) off the surface; across
    the span the rulings are the generators: 14 panels 0.2 mm off."""
    import trimesh
    s = jittered(cylinder(1.0, 0.8 * math.pi, 6.0), 41, seed=5, units="m")
    mesh = tmp_path / "barrel.obj"
    trimesh.Trimesh(s.vertices, s.faces, process=False).export(mesh)
    r = run(["panels", str(mesh), "--units", "m", "--width", "500mm", "--thickness", "3mm",
             "--method", "tangent-developable", "--allow-inadmissible", "--formats", "dxf",
             "--out", "o"], tmp_path)
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    (note,) = [n for n in rep["notes"] if n.startswith("pattern direction:")]
    assert "90° from its longest axis" in note and "curvature direction is kept" in note
    assert "pattern (curvature direction)" in [s["stage"] for s in rep["run"]["stages"]]
    ev = rep["evaluation"]
    # the kept set's figures in the note are those of the panels the report gives (both
    # sets are compared as the user gets them: clipped at the boundary and screened)
    kept = re.search(r"grown along it: worst deviation ([\d.e+-]+) %, largest seam gap "
                     r"([\d.e+-]+) %, overlap ([\d.e+-]+) %", note)
    assert kept is not None, note
    worst = max(p["deviation_max"] / p["width"] for p in rep["panels"])
    got = [float(x) / 100.0 for x in kept.groups()]
    want = [worst, ev["max_gap"] / 500.0, ev["max_overlap"] / 500.0]
    assert got == pytest.approx(want, rel=5e-3, abs=1e-7), (got, want)
    assert ev["deviation_max"] <= 0.005 * 500.0
    assert ev["max_gap"] <= 0.01 * 500.0 and ev["max_overlap"] <= 0.01 * 500.0
    assert not [p for p in rep["panels"] if p.get("fill")]
    assert rep["coverage"]["panel_coverage"] >= 0.9
    # --direction longest: the default source alone, no second pattern
    r = run(["panels", str(mesh), "--units", "m", "--width", "500mm", "--thickness", "3mm",
             "--method", "tangent-developable", "--allow-inadmissible", "--formats", "dxf",
             "--direction", "longest", "--out", "o2"], tmp_path)
    assert r.returncode == 0, r.stderr
    rep2 = json.loads((tmp_path / "o2" / "report.json").read_text())
    assert not [n for n in rep2["notes"] if n.startswith("pattern direction:")]
    assert rep2["job"]["pattern"]["direction"] == "longest"
    assert rep2["evaluation"]["deviation_max"] >= 10.0 * ev["deviation_max"]


def test_direction_of_another_pattern_is_refused(run, tmp_path):
    r = run(["panels", str(HYPAR), "--units", "m", "--width", "500mm", "--pattern",
             "level-set", "--direction", "longest", "--out", "o"], tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "direction" in lines[0]
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
