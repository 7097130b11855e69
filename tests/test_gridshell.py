"""Geodesic gridshells: two families of planks, their crossings, developed planks with
bolt holes, the cut files and the command (issue #20, second half).

Closed forms used: on a polyhedral cylinder (flat quad strips between rulings) a
straightest geodesic develops into a straight line and the rulings into parallel lines,
so every segment of it makes the same angle with the axis (Clairaut, exact up to
rounding) and two such planks cross at the difference of their angles; on a sphere a
straight segment inside a face projects radially onto a great-circle arc, so the
only geodesic curvature of a traced plank is the kink between the great-circle planes
of consecutive segments, bounded by the mesh's dihedral angles (derived below).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections import Counter

import ezdxf
import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from fabkit.errors import InvalidInput
from fabkit.geometry.builtin import cylinder, sphere_cap
from fabkit.patterns import geodesic_network

CYL = {"radius": 500.0, "height": 600.0, "angle": 1.6}


@pytest.fixture(scope="module")
def cyl():
    s = cylinder(**CYL, resolution=(17, 13))
    return s, geodesic_network(s, spacing=150.0)


@pytest.fixture(scope="module")
def sph():
    s = sphere_cap(radius=1000.0, angle=0.8, resolution=17)
    return s, geodesic_network(s, spacing=250.0)


def _segments(curve, diag):
    """Directions and faces of the segments of a traced curve (segment i lies in face
    ``faces[i]``); samples a vertex pass repeats carry no direction: segments under
    1e-6 of the size are skipped, so every kept direction is exact to ~1e-10 rad."""
    d = np.diff(curve.points, axis=0)
    keep = np.linalg.norm(d, axis=1) > 1e-6 * diag
    return d[keep], np.asarray(curve.faces[:-1])[keep]


def _axis_angles(surface, curve):
    """Signed angle of each segment to the cylinder axis z, in its face's plane (which
    holds z and the horizontal direction z × n of the face)."""
    d, f = _segments(curve, surface.diagonal)
    h = np.cross([0.0, 0.0, 1.0], surface.face_normals[f])
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    return np.arctan2(np.einsum("ij,ij->i", d, h), d[:, 2])


def test_both_families_are_geodesics_on_a_cylinder(cyl):
    s, net = cyl
    assert len(net.family("A")) >= 3 and len(net.family("B")) >= 3
    for p in net.planks:
        a = _axis_angles(s, p.curve)
        # exact in the development; rounding of ~1e-15 per face step over a few hundred
        # steps and the 1e-10 direction error of the shortest kept segment: 1e-8 leaves
        # a margin of 100x
        assert np.ptp(a) < 1e-8, p.id
    # the families cross at the asked angle at the centre: the central planks' angles
    # to the axis differ by pi/2 up to the projection of the launch directions (smooth
    # normal) into the face, well under 1e-2 on this mesh (normals differ by < 0.1 rad)
    a = [np.median(_axis_angles(s, p.curve)) for p in net.planks]
    mid_a = a[len(net.family("A")) // 2]
    mid_b = a[len(net.family("A")) + len(net.family("B")) // 2]
    assert abs(abs(mid_a - mid_b) - math.pi / 2) < 1e-2


def test_crossing_angles_are_the_difference_of_the_helix_angles(cyl):
    s, net = cyl
    ang = {p.id: float(np.median(_axis_angles(s, p.curve)))
           for p in net.planks}
    assert len(net.crossings) >= 10
    for c in net.crossings:
        want = abs(ang[c.a] - ang[c.b])
        want = min(want, 2 * math.pi - want)
        assert abs(c.angle - want) < 1e-7, (c.a, c.b)


def test_spacing_is_kept_on_a_cylinder(cyl):
    _, net = cyl
    # K = 0: neighbouring helices are parallel, so the fitted distance is the spacing
    # along the whole plank; the distance estimate is exact on a cylinder up to the
    # chord-to-arc error of the mesh (R·Δθ²/8 ≈ 0.3 mm for Δθ = 0.1 rad): 1 mm
    assert abs(net.metrics["neighbour_min"] - 150.0) < 1.0
    assert abs(net.metrics["neighbour_max"] - 150.0) < 1.0


def test_both_families_are_geodesics_on_a_sphere(sph):
    s, net = sph
    v, f, fn = s.vertices, s.faces, s.face_normals
    ef = s.edge_faces
    inner = ef[(ef[:, 0] >= 0) & (ef[:, 1] >= 0)]
    dih = float(np.arccos(np.clip(np.einsum("ij,ij->i", fn[inner[:, 0]], fn[inner[:, 1]]),
                                  -1, 1)).max())
    rad = v[f] / np.linalg.norm(v[f], axis=2, keepdims=True)
    eps = float(np.arccos(np.clip(np.einsum("ijk,ik->ij", rad, fn), -1, 1)).max())
    defect = float(np.abs(s.angle_defect[~s.is_boundary_vertex]).max())
    # Crossing an edge of dihedral angle δ, the unfolded direction u2 = R_e(δ) u1 leaves
    # the great-circle plane of u1 (normal m1 ⟂ x) by u2·m1 = sinβ[(cosδ−1) w·m1 +
    # sinδ n1·m1], and |n1·m1| ≤ sin ε (ε: largest angle between a face normal and the
    # radius through its points): |kink| ≤ (δ²/2 + δ ε)/cos(ε + δ). At a vertex the
    # θ/2 rule turns by at most half the angle defect.
    bound = (dih ** 2 / 2 + dih * eps + defect / 2) / math.cos(eps + dih)
    for p in net.planks:
        pts = p.curve.points
        keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1)
                               > 1e-6 * s.diagonal])
        P = pts[keep]
        m = np.cross(P[:-1], P[1:])
        m /= np.linalg.norm(m, axis=1, keepdims=True)
        kink = np.arccos(np.clip(np.einsum("ij,ij->i", m[:-1], m[1:]), -1, 1))
        assert kink.max() <= bound, p.id


@pytest.mark.parametrize("which", ["cyl", "sph"])
def test_crossing_stations_agree_on_both_planks(which, request):
    _, net = request.getfixturevalue(which)
    for c in net.crossings:
        pa = net.plank(c.a).curve
        pb = net.plank(c.b).curve
        xa = np.array([np.interp(c.station_a, pa.arc_length, pa.points[:, k])
                       for k in range(3)])
        xb = np.array([np.interp(c.station_b, pb.arc_length, pb.points[:, k])
                       for k in range(3)])
        assert np.linalg.norm(xa - xb) < 0.5
        assert np.linalg.norm(xa - c.point) < 0.5
    rows = net.crossing_rows()
    assert len(rows) == 2 * len(net.crossings)


@pytest.mark.parametrize("which", ["cyl", "sph"])
def test_developed_planks_are_straight_and_holes_sit_at_the_stations(which, request):
    from fabkit.fabrication.gridshell import plank_parts
    s, net = request.getfixturevalue(which)
    parts = plank_parts(s, net, width=40.0, thickness=4.0, material="plywood", hole=8.0)
    for part in parts:
        assert part.straightness <= 1e-3, part.id          # 1 mm per metre
        circles = np.array(part.flat.meta["circles"])
        st = np.array([h[0] for h in part.holes])
        assert len(circles) == len(st) == len(net.stations(part.id))
        # hole spacing on the flat plank = station spacing on the surface (the
        # development keeps the centre's length; straight to 1e-3 of the length)
        d2 = np.linalg.norm(np.diff(circles[:, :2], axis=0), axis=1)
        assert np.allclose(d2, np.diff(st), atol=0.5 + 1e-3 * part.strip.curve.length)
        assert np.allclose(circles[:, 2], 4.0)
        assert part.check.bending is not None and part.check.shear is not None


def test_bending_stress_on_a_cylinder_is_the_normal_curvature_one(cyl):
    """σ = E κ_n h / 2 with κ_n = cos²α / R for a helix at angle α to the rulings."""
    from fabkit.fabrication.gridshell import plank_parts
    from fabkit.strips.mechanics import get_material
    s, net = cyl
    parts = plank_parts(s, net, width=40.0, thickness=4.0, material="plywood")
    E = get_material("plywood").E
    for part in parts:
        alpha = float(np.median(_axis_angles(s, part.strip.curve)))
        kn = math.sin(alpha) ** 2 / CYL["radius"]  # α to the axis: cos²(π/2 − α) = sin²α
        # the shape tensor of the mesh estimates 1/R to a few per cent at this resolution
        assert part.check.bending == pytest.approx(E * kn * 4.0 / 2, rel=0.08), part.id


def test_boundary_points_make_planks_between_them():
    s = cylinder(**CYL, resolution=(17, 13))
    r, h = CYL["radius"], CYL["height"]
    th = np.array([-0.6, -0.3, 0.0])
    a_from = np.stack([r * np.cos(th), r * np.sin(th), np.full(3, -h / 2 + 1)], 1)
    a_to = np.stack([r * np.cos(th + 0.5), r * np.sin(th + 0.5), np.full(3, h / 2 - 1)], 1)
    b_from = np.stack([r * np.cos(th + 0.5), r * np.sin(th + 0.5), np.full(3, -h / 2 + 1)], 1)
    b_to = np.stack([r * np.cos(th), r * np.sin(th), np.full(3, h / 2 - 1)], 1)
    net = geodesic_network(s, spacing=150.0, boundary_points=((a_from, a_to), (b_from, b_to)))
    assert len(net.planks) == 6 and net.crossings
    for p, q in zip(net.planks, [*a_to, *b_to], strict=True):
        assert np.linalg.norm(p.curve.points[-1] - q) < 1e-2 * 150.0
        assert np.ptp(_axis_angles(s, p.curve)) < 1e-8


def test_bad_input_is_refused():
    s = cylinder(**CYL, resolution=(9, 7))
    with pytest.raises(InvalidInput, match="spacing"):
        geodesic_network(s, spacing=5000.0)
    with pytest.raises(InvalidInput, match="spacing"):
        geodesic_network(s, spacing=-1.0)
    with pytest.raises(InvalidInput, match="angle"):
        geodesic_network(s, spacing=150.0, angle=0.01)
    with pytest.raises(InvalidInput, match="not both"):
        geodesic_network(s, spacing=150.0, angle=1.0, boundary_points=(([], []), ([], [])))


@pytest.mark.parametrize("sheet", [[1220, 610], [600, 300]])
def test_cut_files_match_crossings_csv(tmp_path, sheet):
    """Read back with csv and ezdxf: one CIRCLE per crossing on each plank (pieces of a
    plank longer than the sheet together), TEXT tags naming the plank and, beside each
    hole, its partner."""
    from fabkit.run.jobs import parse_jobs
    from fabkit.run.pipeline import run_job
    doc = {"name": "cyl", "kind": "gridshell", "units": "mm",
           "input": {"builtin": "cylinder", "resolution": 13, "params": CYL},
           "gridshell": {"spacing": 150, "width": 40, "thickness": 4, "hole": 8},
           "sheet": {"size": sheet},
           "outputs": {"formats": ["dxf", "step"] if sheet[0] > 800 else ["dxf"]}}
    job = parse_jobs(doc)[0]
    out = tmp_path / "o"
    rep = run_job(job, out)
    rows = list(csv.DictReader(io.StringIO((out / "crossings.csv").read_text())))
    assert rows and list(rows[0]) == ["plank", "station", "partner", "partner_station",
                                      "x", "y", "z"]
    by_plank = Counter(r["plank"] for r in rows)
    # each crossing is listed once from each of its planks, with swapped stations
    pairs = {(r["plank"], r["partner"], r["station"]) for r in rows}
    for r in rows:
        assert (r["partner"], r["plank"], r["partner_station"]) in pairs
    sheets = sorted((out / "sheets").glob("*.dxf"))
    assert len(sheets) == rep["summary"]["sheets"] >= 1
    holes: Counter[str] = Counter()
    partners: dict[str, Counter[str]] = {}
    pieces = 0
    for path in sheets:
        msp = ezdxf.readfile(path).modelspace()
        outlines = [Polygon([tuple(q[:2]) for q in e.get_points()])
                    for e in msp.query("LWPOLYLINE") if e.closed]
        circles = [(e.dxf.center.x, e.dxf.center.y, e.dxf.radius) for e in msp.query("CIRCLE")]
        texts = [(e.dxf.text, e.get_placement()[1]) for e in msp.query("TEXT")]
        for poly in outlines:
            inside = [c for c in circles if poly.contains(Point(c[:2]))]
            words = Counter(t for t, at in texts if poly.contains(Point(at[0], at[1])))
            # the piece's own id: the one word that names a plank of the csv (itself or,
            # for a piece "A3-2", before the dash) whose partners hold all other words
            own = [w for w in words if w.split("-")[0] in by_plank
                   and not (words - Counter([w])) - Counter(
                       r["partner"] for r in rows if r["plank"] == w.split("-")[0])]
            assert len(own) == 1, words
            pid = own[0].split("-")[0]
            assert len(inside) == sum(words.values()) - 1      # one partner tag per hole
            assert all(abs(c[2] - 4.0) < 1e-9 for c in inside)
            holes[pid] += len(inside)
            partners.setdefault(pid, Counter()).update(words - Counter([own[0]]))
            pieces += 1
    left_out = {x["id"] for x in rep["left_out"]}
    assert set(holes) == set(by_plank) - left_out
    for pid, n in holes.items():
        assert n == by_plank[pid], pid                          # one bolt hole per crossing
        assert partners[pid] == Counter(r["partner"] for r in rows if r["plank"] == pid)
    spliced = rep["splices"]
    assert pieces == len(holes) + sum(len(s["pieces"]) - 1 for s in spliced)
    if sheet[0] > 800:
        from fabkit.exporters.step import read_step
        solids = {p.name: p for p in read_step(out / "planks.step")}
        assert set(solids) == set(holes)
        for p in rep["planks"]:
            # two layers, A on the surface and B under it: on R = 500 mm a 4 mm layer's
            # volume differs from L·w·h by h/2R = 0.4 %; 1 % margin; each 8 mm bolt hole
            # takes π·4²·4 mm³ out of it
            assert solids[p["id"]].valid
            assert solids[p["id"]].volume == pytest.approx(
                p["length"] * 40 * 4 - holes[p["id"]] * math.pi * 16 * 4, rel=0.01)
            # the holes read back from the STEP: one cylinder of radius 4 per DXF hole,
            # its axis through a crossing of crossings.csv (written to 1e-6 mm; the axis
            # is placed on the plank's polyline at the crossing's station)
            axes = _hole_axes(solids[p["id"]].shape)
            assert len(axes) == holes[p["id"]]
            pts = np.array([[float(r[k]) for k in "xyz"] for r in rows
                            if r["plank"] == p["id"]])
            for loc, d, rad in axes:
                assert rad == pytest.approx(4.0, abs=1e-9)
                off = np.linalg.norm(np.cross(pts - loc, d), axis=1)
                assert off.min() < 1e-3
    if sheet[0] < 800:  # the longest planks (~850 mm) do not fit a 580 mm usable length
        assert spliced and all(max(s["lengths"]) <= 580.0 for s in spliced)


def _hole_axes(shape):
    """(location, unit direction, radius) of every cylindrical face of a solid."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_Cylinder
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS
    out = []
    exp = TopExp_Explorer(shape, TopAbs_FACE)
    while exp.More():
        srf = BRepAdaptor_Surface(TopoDS.Face_s(exp.Current()))
        if srf.GetType() == GeomAbs_Cylinder:
            cyl = srf.Cylinder()
            a = cyl.Axis()
            p, d = a.Location(), a.Direction()
            out.append((np.array([p.X(), p.Y(), p.Z()]), np.array([d.X(), d.Y(), d.Z()]),
                        cyl.Radius()))
        exp.Next()
    return out


def test_cli_refuses_a_spacing_larger_than_the_surface(tmp_path, capsys):
    from fabkit.run.cli import main
    code = main(["gridshell", "builtin:cylinder:9", "--spacing", "50m", "--out",
                 str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error: ") and "spacing" in err[0]
    assert not (tmp_path / "o").exists()


def test_job_file_gridshell_table():
    from fabkit.run.jobs import parse_job_text
    job = parse_job_text('name = "g"\nkind = "gridshell"\n[input]\nbuiltin = "roof"\n'
                         '[gridshell]\nspacing = "0.3m"\nangle_deg = 60\n')
    assert job.gridshell.spacing == 300.0 and job.gridshell.angle_deg == 60.0
    with pytest.raises(InvalidInput, match="angle_deg"):
        parse_job_text('name = "g"\nkind = "gridshell"\n[input]\nbuiltin = "roof"\n'
                       '[gridshell]\nangle_deg = 200\n')
    with pytest.raises(InvalidInput, match="input"):
        parse_job_text('name = "g"\nkind = "gridshell"\n')


def _plane_points(tmp_path, a, b):
    """A points file of straight planks across the 1 m square: family A at x = a,
    family B at y = b, boundary to boundary."""
    rows = ["family,x0,y0,z0,x1,y1,z1", "# A: x = const"]
    rows += [f"A, {x:g}, -500, 0, {x:g}, 500, 0" for x in a]
    rows += [f"B {-500:g} {y:g} 0 {500:g} {y:g} 0" for y in b]  # spaces work too
    f = tmp_path / "points.csv"
    f.write_text("\n".join(rows) + "\n")
    return f


def test_cli_gridshell_between_boundary_points_and_corner_coverage(tmp_path, capsys):
    """On the flat 1 m square (20 × 20 quads, h = 50 mm) planks between chosen
    points are the straight lines through them. Lines 180 mm apart, 90 mm from the
    sides, leave no point farther than 90 mm < spacing/2 = 100 mm from a line of either
    family; without the A line at x = −450 the vertices with x < −370 (three columns)
    are bare and the quads between the third and fourth column half covered (one
    triangle has one covered corner of three, the other two): coverage 1 − 2.5·h/1000
    = 0.875, exactly; the two corners at x = −500 are bare."""
    from fabkit.run.cli import main
    xs = [-450, -270, -90, 90, 270, 450]
    pts = _plane_points(tmp_path, xs[1:], xs)
    out = tmp_path / "o"
    code = main(["gridshell", "builtin:plane:20", "--spacing", "200", "--points", str(pts),
                 "--width", "40", "--thickness", "4", "--hole", "8", "--formats", "dxf",
                 "--sheet", "1220x610", "--out", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err[-2000:]
    rep = json.loads((out / "report.json").read_text())
    sm = rep["summary"]
    assert (sm["planks_a"], sm["planks_b"], sm["crossings"]) == (5, 6, 30)
    assert sm["angle_deg"] is None and rep["network"]["params"]["method"] == "boundary_points"
    assert sm["faces"] == 2 * 20 * 20
    assert sm["grid_coverage"] == pytest.approx(1 - 2.5 * 50 / 1000, abs=1e-9)
    assert (sm["corners"], sm["corners_covered"]) == (4, 2)
    rows = list(csv.DictReader(io.StringIO((out / "crossings.csv").read_text())))
    for r in rows:  # plank Ai is the i-th A row: it crosses at x = xs[i]
        if r["plank"].startswith("A"):
            # the shooting hits its end point to 1e-4 × spacing = 0.02 mm
            assert float(r["x"]) == pytest.approx(xs[int(r["plank"][1:])], abs=0.02)
    # a crossing angle and points together are refused, with one line
    code = main(["gridshell", "builtin:plane:20", "--spacing", "200", "--points", str(pts),
                 "--angle-deg", "60", "--out", str(tmp_path / "o2"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "not both" in err[0]


def test_points_file_errors_and_job_file(tmp_path):
    from fabkit.patterns.network import read_boundary_points
    from fabkit.run.jobs import parse_job_text
    f = _plane_points(tmp_path, [0.0], [1.0, 2.0])
    (af, _), (_, bt) = read_boundary_points(f, scale=2.0)
    assert af.tolist() == [[0, -1000, 0]] and bt[:, 1].tolist() == [2.0, 4.0]
    bad = tmp_path / "bad.txt"
    bad.write_text("A 0 0 0 1 1 1\nC 0 0 0 1 1 1\n")
    with pytest.raises(InvalidInput, match="line 2"):
        read_boundary_points(bad)
    bad.write_text("A 0 0 0 1 1 1\n")
    with pytest.raises(InvalidInput, match="family B"):
        read_boundary_points(bad)
    with pytest.raises(InvalidInput, match="does not exist"):
        read_boundary_points(tmp_path / "none.txt")
    job = parse_job_text('name = "g"\nkind = "gridshell"\n[input]\nbuiltin = "plane"\n'
                         '[gridshell]\npoints = "points.csv"\n')
    assert job.gridshell.points == "points.csv"
    with pytest.raises(InvalidInput, match="not both"):
        parse_job_text('name = "g"\nkind = "gridshell"\n[input]\nbuiltin = "plane"\n'
                       '[gridshell]\npoints = "p.csv"\nangle_deg = 60\n')
