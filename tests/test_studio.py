"""fabkit studio without a browser: the design session, the HTTP API, the command line."""

from __future__ import annotations

import socket

import numpy as np
import pytest
from studio_server import MIURA, Studio

from fabkit import origami
from fabkit.errors import GeometryError, InvalidInput
from fabkit.run.cli import main
from fabkit.studio.session import StudioSession, load_design

K = 4 * 9 + 4  # an interior vertex of the 9×9-vertex Miura


@pytest.fixture
def session():
    return StudioSession(load_design(generate=MIURA))


def _dir() -> np.ndarray:
    d = np.array([1.0, -0.5, 0.6])
    return d / np.linalg.norm(d)


@pytest.mark.parametrize("mode", ["project", "follow"])
def test_drag_follows_the_cursor_and_keeps_eq8(session, mode):
    x0 = np.array(session.solver.X[K])
    for i in range(1, 6):
        r = session.drag(K, x0 + 2.0 * i * _dir(), mode)
        assert r.moved and r.message == ""
        assert np.abs(session.solver.residual()).max() < 1e-8
    # 10 model units of cursor travel: the vertex went most of the way (project scales the
    # Eq. 9 move to the cursor distance, follow is least-norm tracking; Newton then moves
    # it off the target by the second-order part only)
    got = float((session.solver.X[K] - x0) @ _dir())
    assert got > 0.9 * 10.0, got
    res = session.residuals()
    assert max(res["dev"], res["ff"], res["planar"]) < 1e-8


def test_loose_eq9_solve_of_a_drag_keeps_the_exact_path(monkeypatch):
    """The drag's Eq. 9 solve stops at a normal error of DRAG_NORMAL_ATOL·|d| (#23).

    Its tangent part is exact whatever the tolerance; the error enters the end state
    only through the gain (vertex advance / projected advance) and is otherwise removed
    by Newton. Per update the tangent move |Δx| = gain·|P Δx0| ≤ gain·|d| changes by at
    most gain² · DRAG_NORMAL_ATOL·|d| (the error of the projected advance relative to
    |d|² is DRAG_NORMAL_ATOL·|d|·|d| / |d|²); summed over the updates, 2× for the
    first-order estimate. The same drag with the solve to 1e-6 is the reference. The
    bound is the worst case (all the normal error at the grabbed vertex, along d); the
    gaps measured are about 1e-3 of it.
    """
    import fabkit.studio.session as ss
    from fabkit.origami.design import NORMAL_ATOL
    atol = ss.DRAG_NORMAL_ATOL
    assert atol > NORMAL_ATOL   # the studio's setting is the loose one
    # the CG path (a fresh factor per update makes the Eq. 9 solve direct: no CG to stop)
    monkeypatch.setattr(ss, "DRAG_REFACTOR", False)

    def run(a: float) -> tuple[list[np.ndarray], list[tuple[float, float]]]:
        monkeypatch.setattr(ss, "DRAG_NORMAL_ATOL", a)
        s = StudioSession(load_design(generate=MIURA))
        x0 = np.array(s.solver.X[K])
        states, gains = [], []
        for i in range(1, 4):
            d = x0 + 2.0 * i * _dir() - s.solver.X[K]
            # dense projected advance (the solver's own state stays untouched)
            J = s.solver.jacobian().toarray()[:, 3 * K:3 * K + 3]
            pk = d - np.linalg.pinv(s.solver.jacobian().toarray())[3 * K:3 * K + 3] @ (J @ d)
            gains.append((float(d @ d) / float(pk @ d), float(np.linalg.norm(d))))
            s.drag(K, x0 + 2.0 * i * _dir())
            states.append(np.array(s.solver.X))
        return states, gains

    fast, _ = run(atol)
    ref, gains = run(0.0)
    bound = 0.0
    for (a, b), (gain, dist) in zip(zip(fast, ref), gains):
        bound += gain**2 * atol * dist
        gap = float(np.linalg.norm(a - b))
        assert gap <= 2.0 * bound, (gap, bound)


def test_fresh_factor_per_update_is_one_factor_and_normal_corrections(session):
    """DRAG_REFACTOR (the default): each drag update factorises J Jᵀ once, at its start
    (#23); the Eq. 9 projection is a direct solve with it (no CG) and every Newton
    correction reuses it, so the update's correction X_new − (X + Δx) lies in the
    normal space range(J(X)ᵀ) of the update's start: its tangent part (dense
    projector from the SVD of J(X)) is rounding only — bounded by n·ulp·κ(J)·|corr|,
    10× margin — while the correction itself is not small.
    """
    import fabkit.studio.session as ss
    assert ss.DRAG_REFACTOR and not ss.DRAG_PREDICT
    s = session.solver
    x0 = np.array(s.X[K])
    for i in range(1, 4):
        X = np.array(session.solver.X)
        s = session.solver
        J = s.jacobian(X).toarray()
        f0, p0 = s.factorizations, s.pcg_iterations
        r = session.drag(K, x0 + 0.5 * i * _dir())
        assert r.moved and r.steps == 1
        assert s.factorizations - f0 == 1 and s.pcg_iterations == p0
        assert np.abs(s.residual()).max() <= s.tol
        dx, corr = s._last_move
        np.testing.assert_allclose(np.array(s.X), X + dx + corr, rtol=0, atol=1e-12)
        _u, sv, Vt = np.linalg.svd(J, full_matrices=False)
        V = Vt[sv > 1e-12 * sv[0]]
        c = corr.ravel()
        tangent = c - V.T @ (V @ c)
        kappa = sv[0] / sv[sv > 1e-12 * sv[0]].min()
        assert np.linalg.norm(c) > 1e-9
        assert np.linalg.norm(tangent) <= 10 * c.size * 2.2e-16 * kappa * np.linalg.norm(c)


def test_predicted_newton_start_keeps_the_design_and_saves_iterations(monkeypatch):
    """DRAG_PREDICT: Newton starts from the last correction scaled to the step (#23).

    The prediction is a normal vector, so the chord Newton ends on the same point of
    c = 0 as from X + Δx; two end states that both meet |c|∞ <= tol differ along the
    normal space by at most tol/σ_min(J) each (σ_min the smallest non-zero singular
    value, from a dense SVD here), 2·tol/σ_min per update, summed over the updates.
    """
    import fabkit.studio.session as ss

    def run(predict: bool) -> tuple[list[np.ndarray], int, StudioSession]:
        monkeypatch.setattr(ss, "DRAG_PREDICT", predict)
        s = StudioSession(load_design(generate=MIURA))
        x0 = np.array(s.solver.X[K])
        states, its = [], 0
        for i in range(1, 9):
            s.drag(K, x0 + 0.3 * i * _dir())
            its += s.solver.last_newton
            states.append(np.array(s.solver.X))
        return states, its, s

    fast, its_fast, s = run(True)
    ref, its_ref, _ = run(False)
    sv = np.linalg.svd(s.solver.jacobian().toarray(), compute_uv=False)
    spread = s.solver.tol / sv[sv > 1e-12 * sv[0]].min()
    for i, (a, b) in enumerate(zip(fast, ref)):
        assert np.linalg.norm(a - b) <= 2.0 * (i + 1) * spread
    assert its_fast < its_ref, (its_fast, its_ref)


def test_pins_stay_and_undo_redo_are_exact(session):
    X0 = np.array(session.solver.X)
    session.toggle_pin(K + 1)
    session.checkpoint()
    session.drag(K, X0[K] + 3.0 * _dir())
    X1 = np.array(session.solver.X)
    assert np.array_equal(X1[K + 1], X0[K + 1])  # pinned columns leave the system
    assert np.linalg.norm(X1[K] - X0[K]) > 1.0
    assert session.undo()
    np.testing.assert_array_equal(session.solver.X, X0)
    assert session.redo()
    np.testing.assert_array_equal(session.solver.X, X1)
    assert session.undo() and session.undo()  # back before the pin
    assert session.pins == set()
    assert not session.undo()


def test_plane_constraint_holds_through_a_drag(session):
    from fabkit.errors import SolverError
    X0 = np.array(session.solver.X)
    # two rows of zigzag vertices are far from coplanar: refused, design unchanged
    with pytest.raises(SolverError):
        session.add_plane([0, 1, 2, 9, 10, 11])
    np.testing.assert_array_equal(session.solver.X, X0)
    assert session.planes == []
    ids = [int(v) for v in session.topo.faces[0]]  # a facet: planar
    pt, nrm = session.add_plane(ids)
    session.drag(K, np.array(session.solver.X[K]) + 4.0 * _dir())
    X = np.asarray(session.solver.X)
    dist = np.abs((X[ids] - pt) @ np.asarray(nrm))
    assert dist.max() < 1e-8 * session.diagonal
    assert session.residuals()["plane"] < 1e-8


def test_unreachable_drag_is_refused_with_a_message():
    s = StudioSession(load_design(generate="miura:rows=2,cols=2,a=20,b=20,alpha_deg=70"))
    for v in range(9):
        if v != 4:
            s.toggle_pin(v)
    X0 = np.array(s.solver.X)
    r = s.drag(4, X0[4] + [0.0, 0.0, 5.0])
    # with its 8 neighbours pinned, the interior vertex of a 2×2 Miura cannot move
    # without breaking developability or planarity
    assert not r.moved
    assert "out of reach" in r.message
    np.testing.assert_array_equal(s.solver.X, X0)
    with pytest.raises(InvalidInput, match="pinned"):
        s.drag(0, X0[0] + 1.0)


def test_rigid_loops_need_a_cylinder_and_keep_bar_lengths(session):
    with pytest.raises(GeometryError, match="boundary loop"):
        session.set_rigid(True)
    assert not session.rigid and session.undo_stack == []  # the refused edit left no history
    cyl = StudioSession(load_design(generate="cylinder:segments=10/6/8/8/6/10,rings=4,axial=8"))
    cyl.set_rigid(True)
    k = int(np.setdiff1d(np.arange(cyl.topo.n_vertices), cyl.topo.boundary_vertices)[0])
    cyl.drag(k, np.array(cyl.solver.X[k]) + 0.05 * _dir())
    assert cyl.residuals()["bar"] < 1e-8
    assert cyl.residuals()["max"] < 1e-8


def test_saved_fold_reads_back(session, tmp_path):
    session.drag(K, np.array(session.solver.X[K]) + 2.0 * _dir())
    p = session.save_fold(tmp_path / "d.fold")
    cm = origami.load(p)
    np.testing.assert_allclose(cm.vertices_coords, session.solver.X, atol=1e-9)
    assert cm.conditions().ok
    again = StudioSession(cm, source=p)
    np.testing.assert_allclose(again.solver.X, session.solver.X, atol=1e-9)
    with pytest.raises(InvalidInput, match=r"\.fold"):
        session.save_fold(tmp_path / "d.json")


def test_fold_view_is_rigid(session):
    X = session.fold(2.0)
    e = np.asarray(session.edges()["edges"])
    L0 = np.linalg.norm(session.solver.X[e[:, 0]] - session.solver.X[e[:, 1]], axis=1)
    L = np.linalg.norm(X[e[:, 0]] - X[e[:, 1]], axis=1)
    np.testing.assert_allclose(L, L0, rtol=1e-9)
    dev = np.asarray(session.flat_views()["developed"])
    assert dev.shape == (session.topo.n_vertices, 2)


def test_thick_folding_range_matches_the_thickening_module(session):
    from fabkit.thickening import thicken
    got = session.thick_analysis(1.0, 30.0)
    lo, hi = thicken(session.crease_mesh(), 1.0, np.radians(30.0)).folding_range()
    np.testing.assert_allclose(got["range_deg"], np.degrees([lo, hi]), atol=1e-6)
    # a Miura's fold lines reach |ρ| = π − δ at the end of the range
    assert got["range_deg"][1] < 180.0 - 30.0 + 1e-6
    with pytest.raises(InvalidInput, match="thickness"):
        session.thick_analysis(-1.0, 30.0)


# ----------------------------------------------------------------------------- CLI
def test_cli_missing_and_unreadable_fold_exit_2(tmp_path, capsys):
    assert main(["studio", str(tmp_path / "nope.fold"), "--no-browser", "--port", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "nope.fold" in err[0]
    bad = tmp_path / "bad.fold"
    bad.write_text("not json at all", encoding="utf-8")
    assert main(["studio", str(bad), "--no-browser", "--port", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:")


def test_cli_port_in_use_exit_2(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        assert main(["studio", "--no-browser", "--port", str(port)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and str(port) in err[0]


# ----------------------------------------------------------------------------- HTTP API
@pytest.fixture(scope="module")
def server(tmp_path_factory):
    s = Studio(["--generate", MIURA], tmp_path_factory.mktemp("studio-api"))
    yield s
    s.stop()


def test_api_state_and_errors(server):
    st = server.get("/api/state")
    assert len(st["vertices"]) == 81 and st["residual"] < 1e-8
    code, r = server.post("/api/drag", b"{not json")
    assert code == 400 and "JSON" in r["error"]
    code, r = server.post("/api/drag", {"vertex": 999, "target": [0, 0, 0]})
    assert code == 400 and "0..80" in r["error"]
    code, r = server.post("/api/fold", {"t": 9.0})
    assert code == 400 and "error" in r
    code, r = server.post("/api/open", {"path": "/nonexistent/x.fold"})
    assert code == 400 and "x.fold" in r["error"]
    assert server.get("/api/state")["version"] == st["version"]  # nothing changed


def test_api_drag_f32_reply_is_the_state(server):
    # the page's light reply: base64 little-endian float32 (n, 3), read back with numpy
    import base64
    st = server.get("/api/state")
    k = 4 * 9 + 4
    target = np.asarray(st["vertices"][k]) + np.array([0.0, 0.0, 1.0])
    code, r = server.post("/api/drag", {"vertex": k, "target": target.tolist(),
                                        "begin": True, "encoding": "f32"})
    assert code == 200 and r["moved"] and "vertices" not in r, r
    X32 = np.frombuffer(base64.b64decode(r["vertices_f32"]), dtype="<f4").reshape(-1, 3)
    X = np.asarray(server.get("/api/state")["vertices"])
    assert X32.shape == X.shape and np.abs(X - st["vertices"]).max() > 0.1
    # float32 rounds to 2^-24 of each value (6e-8): 1e-7 of the largest coordinate
    np.testing.assert_allclose(X32, X, rtol=0, atol=1e-7 * np.abs(X).max())
    code, r = server.post("/api/drag", {"vertex": k, "target": target.tolist(),
                                        "encoding": "f16"})
    assert code == 400 and "'f16'" in r["error"] and "f32" in r["error"]
    server.post("/api/undo", {})


def test_api_export_runs_the_origami_pipeline(server, tmp_path):
    # the demo's Miura shade (the sizes `fabkit demo` cuts), dragged a little first
    code, st = server.post("/api/open", {"generate": "miura:rows=4,cols=6,a=120,b=100,"
                                                     "alpha_deg=70"})
    assert code == 200, st
    k = 2 * 7 + 3
    target = np.asarray(st["vertices"][k]) + np.array([0.0, 0.0, 8.0])
    code, r = server.post("/api/drag", {"vertex": k, "begin": True, "target": target.tolist()})
    assert code == 200 and r["moved"] and r["residual"] < 1e-8, r
    out = tmp_path / "export"
    code, r = server.post("/api/export", {"out": str(out), "thickness": 4.0,
                                          "min_angle_deg": 30.0, "fold_deg": 90.0})
    assert code == 200, r
    files = set(r["files"])
    assert {"folded.step", "flat.step", "crease.fold"} <= files
    assert (out / "report.json").is_file()
    assert (out / "folded.step").read_text(errors="replace").startswith("ISO-10303-21")
    assert any(f.startswith("sheets/") and f.endswith(".dxf") for f in files)
    # the exported FOLD holds the design the page shows, among its folding frames
    cm = origami.load(out / "crease.fold")
    design = np.asarray(server.get("/api/state")["vertices"])
    L = np.linalg.norm(design[cm.edges[:, 0]] - design[cm.edges[:, 1]], axis=1)
    L_dev = np.linalg.norm(cm.developed()[cm.edges[:, 0]] - cm.developed()[cm.edges[:, 1]],
                           axis=1)
    np.testing.assert_allclose(L_dev, L, rtol=1e-9)  # same panels, unfolded
    import ezdxf
    doc = ezdxf.readfile(out / sorted(f for f in files if f.endswith(".dxf"))[0])
    assert len(doc.modelspace().query("LWPOLYLINE")) > 0


def test_panels_view_data_comes_from_a_pipeline_run(tmp_path):
    from PIL import Image

    from fabkit.geometry.builtin import BUILTIN
    from fabkit.studio.panels import run_panels
    r = run_panels("builtin:roof", tmp_path / "p", width=400.0)
    assert len(r["strips"]) == r["summary"]["panels"] > 0
    assert len(r["curves"]) == r["summary"]["curves"]
    vals = np.array([s["value"] for s in r["strips"]])
    assert vals.min() == 0.0 and vals.max() == 1.0  # normalised |K| of the strips
    assert r["range"][0] < r["range"][1]
    # the geodesics the page draws lie on the surface
    surf = BUILTIN["roof"]()
    pts = np.concatenate([np.asarray(c) for c in r["curves"]])
    assert np.abs(surf.locate(pts).distance).max() < 1e-6 * surf.diagonal
    assert r["sheets"]
    for s in r["sheets"]:
        with Image.open(tmp_path / "p" / s) as im:
            assert im.size[0] > 100
