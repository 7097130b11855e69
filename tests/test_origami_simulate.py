"""General rigid-origami simulation (Tachi 2009): closure, rigid facets, Miura oracle,
refusal of rigid patterns."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fabkit import origami
from fabkit.errors import GeometryError, InvalidInput
from fabkit.origami.crease import CreaseMesh
from fabkit.origami.simulate import (
    LoopConstraints,
    check_rigid_foldability,
    facet_edge_lengths,
    simulate,
)

DATA = Path(__file__).parent / "data" / "origami"


def _diagonals(mesh: CreaseMesh, x: np.ndarray) -> np.ndarray:
    """Distances between every pair of corners of every facet (all facet distances)."""
    out = []
    for f in mesh.faces_vertices:
        i, j = np.triu_indices(len(f), 1)
        out.append(np.linalg.norm(x[f[i]] - x[f[j]], axis=1))
    return np.concatenate(out)


def _check_path(path, closure_tol: float = 1e-9, dist_tol: float = 1e-8) -> None:
    mesh = path.mesh
    d0 = _diagonals(mesh, mesh.vertices)
    cons = LoopConstraints(mesh, path.variables)
    ref = mesh.reference_fold_angles
    for k in range(path.n_steps):
        x = path.positions[k]
        # every facet keeps its shape: all distances between its corners (incl. the
        # diagonals of triangulated facets), relative to the model size
        err = np.abs(_diagonals(mesh, x) - d0).max() / mesh.diagonal
        assert err <= dist_tol, (k, err)
        # loop closure re-evaluated from the recorded fold angles
        r, _ = cons.evaluate((path.fold_angles[k] - ref)[path.variables], jac=False)
        assert np.abs(r).max() <= closure_tol, (k, np.abs(r).max())


def test_waterbomb_folds_with_rigid_facets() -> None:
    m = origami.load(DATA / "OrigamiSimulator_waterbomb.svg")
    assert {s.degree for s in m.vertex_stars if s.closed} == {6}   # not a BDFFPQ mesh
    path = simulate(m, step=0.08, max_steps=8)
    assert path.n_steps >= 4
    _check_path(path)
    # it really folds: the largest fold angle grows step by step
    top = np.abs(path.fold_angles).max(1)
    assert top[-1] > 0.2 and np.all(np.diff(top) > 0)
    # every crease keeps its mountain/valley sign
    s = np.where(m.edges_assignment == "V", 1, np.where(m.edges_assignment == "M", -1, 0))
    assert np.all(s[None] * path.fold_angles[:, :m.n_edges] >= -1e-4)


def test_waterbomb_base_single_vertex_of_degree_8() -> None:
    m = origami.load(DATA / "OrigamiSimulator_waterbombBase.svg")
    path = simulate(m, step=0.1, max_steps=40)
    _check_path(path)
    assert path.stop in ("flat-folded", "collision", "steps", "target")
    assert np.abs(path.fold_angles[-1]).max() > 1.5


def test_moosers_train_folds() -> None:
    m = origami.load(DATA / "OrigamiSimulator_MoosersTrainRigid-Gardner.svg")
    degrees = {s.degree for s in m.vertex_stars if s.closed}
    assert degrees - {4}          # vertices of degree 2, 5, 6, 7
    assert max(len(f) for f in m.faces_vertices) > 4    # pentagons, heptagons
    # flat start (second-order flex of 144 first-order ones), then a singular state
    # (flat parts start to fold) left the same way: 2 or 3 accepted steps of 0.1 rad
    path = simulate(m, step=0.1, max_steps=4, min_step=1e-3)
    assert path.n_steps >= 3
    _check_path(path)
    top = np.abs(path.fold_angles).max(1)
    assert np.all(np.diff(top) > 0) and top[-1] > 0.15
    # every rank decision on the way is clear (a 1e-8 threshold once cut a cluster of
    # singular values 7 % above it, and the path changed from one run to the next);
    # measured margins 2.0 and 3.9 decades
    assert path.marginal_ranks.size == 0, path.rank_margin


def test_simulator_reproduces_closed_form_miura() -> None:
    m = origami.miura_ori(3, 4, a=20.0, b=15.0, alpha=1.1)
    e = int(m.fold_edges[0])
    path = simulate(m, drive=[e], step=0.05, max_steps=30, collisions=False)
    assert path.n_steps == 31
    mo = m.motion
    k = mo.rates[e]
    for s in range(1, path.n_steps):
        rho = path.fold_angles[s]
        t = 2 * np.arctan(np.tan(rho[e] / 2) / k)          # Eq. 3 solved for t
        np.testing.assert_allclose(rho, m.fold_angles(t), rtol=0, atol=1e-9)
        x_cf = m.fold(t)
        # same root facet (nearest the centroid) in both: positions agree directly
        assert np.abs(path.positions[s] - x_cf).max() <= 1e-9 * m.diagonal


def test_square_twist_is_refused() -> None:
    m = origami.load(DATA / "OrigamiSimulator_singlesquaretwist.svg")
    rep = check_rigid_foldability(m)
    assert not rep.foldable and rep.first_order_dof > 0
    assert "second-order rigid" in rep.reason
    with pytest.raises(GeometryError, match="cannot fold rigidly"):
        simulate(m)


def test_hypar_without_bending_is_refused() -> None:
    m = origami.load(DATA / "OrigamiSimulator_hypar.svg")
    # hold the triangulating diagonals (U in the drawing) flat: rigid quad facets
    asg = np.where(m.edges_assignment == "U", "F", m.edges_assignment)
    rigid = CreaseMesh(m.vertices[:, :2], m.edges, asg, [f.tolist() for f in m.faces_vertices])
    with pytest.raises(GeometryError, match="cannot fold rigidly"):
        simulate(rigid)


def test_single_vertex_degree4_matches_first_order_and_closes() -> None:
    # a generic flat-foldable degree-4 vertex: one DOF after the flat state
    ang = np.radians([0, 80, 180, 260])
    xy = np.column_stack([np.cos(ang), np.sin(ang)])
    v = np.vstack([[0, 0], xy, xy * 0 + xy + np.roll(xy, -1, 0)])
    edges = [[0, 1], [0, 2], [0, 3], [0, 4], [1, 5], [5, 2], [2, 6], [6, 3], [3, 7],
             [7, 4], [4, 8], [8, 1]]
    asg = ["V", "M", "V", "V", "B", "B", "B", "B", "B", "B", "B", "B"]
    m = CreaseMesh(v, edges, asg)
    path = simulate(m, drive=[0], step=0.05, max_steps=20)
    _check_path(path)
    rk = path.rank[1:]
    # Jacobian of one vertex: 3 rows of rank 3 once folded, 4 creases: one DOF
    assert np.all(rk == 3)


def test_bad_parameters() -> None:
    m = origami.miura_ori(2, 2, a=1.0, b=1.0, alpha=1.0)
    with pytest.raises(InvalidInput, match="step"):
        simulate(m, step=0.0)
    with pytest.raises(InvalidInput, match="not hinges"):
        simulate(m, drive=[10 ** 6])
    with pytest.raises(InvalidInput, match="either drive"):
        simulate(m, drive=[0], target=np.zeros(m.n_edges))
    with pytest.raises(InvalidInput, match="facets"):
        simulate(m, facets="soft")
    mesh = origami.load(DATA / "OrigamiSimulator_waterbombBase.svg")
    with pytest.raises(InvalidInput, match="one fold angle per edge"):
        simulate(mesh, target=np.zeros(3))


def test_target_state_reached() -> None:
    m = origami.miura_ori(2, 3, a=20.0, b=15.0, alpha=1.1)
    goal = m.fold_angles(1.0)
    path = simulate(m, target=goal, step=0.1, max_steps=200, collisions=False)
    assert path.stop == "target"
    assert np.abs(path.fold_angles[-1] - goal).max() <= 1e-6


def test_facet_edge_lengths_helper() -> None:
    m = origami.miura_ori(2, 2, a=3.0, b=4.0, alpha=1.0)
    L0 = facet_edge_lengths(m, m.vertices)
    assert L0.shape == (len(m.halfedges),) and L0.min() > 0
    np.testing.assert_allclose(facet_edge_lengths(m, m.fold(1.0)), L0, rtol=1e-12)
    assert not np.allclose(facet_edge_lengths(m, 2 * m.vertices), L0)
