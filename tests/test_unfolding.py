"""Tests of strip development (fabkit.fabrication.unfolding)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

import fabkit
from fabkit.errors import GeometryError, InvalidInput, NotAdmissible
from fabkit.fabrication.layout import flat_label, rectangle_measures
from fabkit.fabrication.unfolding import (
    allowed_strain,
    develop_crease_mesh,
    develop_crease_pattern,
    split_strip,
    unfold,
    unfold_many,
)
from fabkit.strips.strip import Strip

# --------------------------------------------------------------------------- fixtures


def helix_strips(R: float = 500.0, pitch: float = 80.0, w: float = 60.0, k: int = 61,
                 turn: float = 2.0) -> tuple[Strip, Strip, float]:
    """Tangent-developable (rulings along generators) and binormal strips on a helix.

    Returns the geodesic torsion tau_g of the helix (the binormal strip's Gauss
    curvature along the centre is -tau_g²).
    """
    t = np.linspace(0.0, turn, k)
    c = np.stack([R * np.cos(t), R * np.sin(t), pitch * t], 1)
    nrm = np.stack([np.cos(t), np.sin(t), 0 * t], 1)
    tan = np.stack([-R * np.sin(t), R * np.cos(t), pitch + 0 * t], 1)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    b = np.cross(tan, nrm)                    # +B = T x N
    # tangent developable of a helix on the cylinder: rulings conjugate to T = generators
    g = np.array([0.0, 0.0, 1.0]) * np.sign(b[0, 2])
    td = Strip(c, c + g * w / 2, c - g * w / 2, nrm, id="T1", method="tangent-developable")
    bn = Strip(c, c + b * w / 2, c - b * w / 2, nrm, id="B7", method="binormal")
    alpha = np.arctan2(pitch, R)
    tau = np.sin(alpha) * np.cos(alpha) / R
    return td, bn, float(tau)


def rot(axis: np.ndarray, ang: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(ang) * K + (1 - np.cos(ang)) * K @ K


def folded_strip(flat_l: np.ndarray, flat_r: np.ndarray, folds: np.ndarray,
                 motion: tuple[np.ndarray, np.ndarray]) -> Strip:
    """Fold a flat strip (in z = 0, seen from +z) along its rulings: a discrete developable."""
    k = len(flat_l)
    L = np.c_[flat_l, np.zeros(k)]
    Rr = np.c_[flat_r, np.zeros(k)]
    N = np.tile([0.0, 0.0, 1.0], (k, 1))
    for i in range(1, k - 1):
        M = rot(Rr[i] - L[i], folds[i])
        o = L[i]
        L[i + 1:] = (L[i + 1:] - o) @ M.T + o
        Rr[i + 1:] = (Rr[i + 1:] - o) @ M.T + o
        N[i + 1:] = N[i + 1:] @ M.T
    Q, t = motion
    L, Rr, N = L @ Q.T + t, Rr @ Q.T + t, N @ Q.T
    return Strip(0.5 * (L + Rr), L, Rr, N, id="F1", method="folded")


def rotation(seed: int) -> np.ndarray:
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q


def procrustes(a: np.ndarray, b: np.ndarray) -> float:
    """Largest residual after the best rotation+translation taking a onto b (2D, no mirror)."""
    ac, bc = a - a.mean(0), b - b.mean(0)
    u, _, vt = np.linalg.svd(ac.T @ bc)
    d = np.sign(np.linalg.det(u @ vt))
    R = u @ np.diag([1.0, d]) @ vt
    assert d > 0, "shapes are mirror images"
    return float(np.max(np.linalg.norm(ac @ R - bc, axis=1)))


flat_strips = st.integers(3, 12).flatmap(lambda k: st.tuples(
    st.lists(st.floats(20.0, 80.0), min_size=k - 1, max_size=k - 1),       # spacing
    st.lists(st.floats(-0.3, 0.3), min_size=k, max_size=k),                # ruling skew (left)
    st.lists(st.floats(-0.3, 0.3), min_size=k, max_size=k),                # ruling skew (right)
    st.lists(st.floats(10.0, 60.0), min_size=k, max_size=k),               # half widths
    st.lists(st.floats(-1.2, 1.2), min_size=k, max_size=k),                # fold angles
    st.integers(0, 2**31 - 1)))


def make_flat(data: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    sp, sl, sr, hw, fold, seed = data
    x = np.concatenate([[0.0], np.cumsum(sp)])
    gap = np.concatenate([sp[:1], np.minimum(sp[1:], sp[:-1]), sp[-1:]]) if len(sp) > 1 \
        else np.array([sp[0], sp[0]])
    fl = np.stack([x + np.array(sl) * gap, -np.array(hw)], 1)
    fr = np.stack([x + np.array(sr) * gap, np.array(hw)], 1)
    return fl, fr, np.array(fold), seed


# --------------------------------------------------------------------------- developable strips


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(flat_strips)
def test_developable_strip_keeps_lengths_area_and_shape(data: tuple) -> None:
    fl, fr, fold, seed = make_flat(data)
    rng = np.random.default_rng(seed)
    strip = folded_strip(fl, fr, fold, (rotation(seed), rng.normal(size=3) * 1000))
    p = unfold(strip)
    assert p.meta["method"] == "exact"
    rl, rr = p.meta["rails"]
    g3 = strip.grid_vertices
    g2 = np.stack([rl, rr], 1).reshape(-1, 2)
    k = len(strip)
    i = np.arange(k - 1)
    edges = np.concatenate([np.stack([2 * np.arange(k), 2 * np.arange(k) + 1], 1),
                            np.stack([2 * i, 2 * i + 2], 1), np.stack([2 * i + 1, 2 * i + 3], 1),
                            np.stack([2 * i, 2 * i + 3], 1), np.stack([2 * i + 1, 2 * i + 2], 1)])
    l3 = np.linalg.norm(g3[edges[:, 0]] - g3[edges[:, 1]], axis=1)
    l2 = np.linalg.norm(g2[edges[:, 0]] - g2[edges[:, 1]], axis=1)
    np.testing.assert_allclose(l2, l3, rtol=1e-9)
    assert p.max_strain < 1e-9
    # area of the flat outline = area of the 3D panel (planar quads, convex or not:
    # half the cross product of the diagonals) = area of the original
    L, R = strip.left, strip.right
    area3 = 0.5 * float(np.linalg.norm(np.cross(R[1:] - L[:-1], L[1:] - R[:-1]), axis=1).sum())
    assert p.area == pytest.approx(area3, rel=1e-9)
    assert p.area == pytest.approx(Polygon(np.r_[fl, fr[::-1]]).area, rel=1e-9)
    # the development is the original flat strip up to a rigid motion (no mirror)
    scale = np.ptp(fl, axis=0).max()
    assert procrustes(np.r_[rl, rr], np.r_[fl, fr]) < 1e-9 * scale
    # outline is counter-clockwise, closed without repetition
    o = p.outline
    assert 0.5 * np.sum(o[:, 0] * np.roll(o[:, 1], -1) - o[:, 1] * np.roll(o[:, 0], -1)) > 0


@settings(max_examples=25, deadline=None)
@given(flat_strips, st.integers(0, 2**31 - 1))
def test_rigid_motion_does_not_change_the_development(data: tuple, seed2: int) -> None:
    fl, fr, fold, seed = make_flat(data)
    s1 = folded_strip(fl, fr, fold, (rotation(seed), np.zeros(3)))
    s2 = folded_strip(fl, fr, fold, (rotation(seed2), np.random.default_rng(seed2).normal(
        size=3) * 5000))
    p1, p2 = unfold(s1), unfold(s2)
    scale = np.ptp(fl, axis=0).max()
    # canonical frame (centre line along +x from the origin): equal, not only congruent
    np.testing.assert_allclose(p1.outline, p2.outline, atol=1e-8 * scale)
    np.testing.assert_allclose(p1.center, p2.center, atol=1e-8 * scale)


def test_helix_tangent_developable_unfolds_straight() -> None:
    td, _, _ = helix_strips()
    p = fabkit.unfold(td)
    w = float(np.mean(td.widths))
    assert p.meta["method"] == "exact"
    assert p.max_strain < 1e-3
    assert p.meta["center_deviation"] < 1e-3 * w
    # centre line along +x from the origin, length = helix chord length
    assert np.all(np.diff(p.center[:, 0]) > 0)
    np.testing.assert_allclose(p.center[0], [0.0, 0.0], atol=1e-9)
    chord = np.sum(np.linalg.norm(np.diff(td.center, axis=0), axis=1))
    assert p.meta["length"] == pytest.approx(chord, rel=1e-12)
    # rulings: k-2 interior marks, each of the ruling length
    assert len(p.lines["RULING"]) == len(td) - 2
    np.testing.assert_allclose([np.linalg.norm(r[-1] - r[0]) for r in p.lines["RULING"]],
                               td.widths[1:-1], rtol=1e-9)
    assert "SCORE_MOUNTAIN" not in p.lines and "SCORE_VALLEY" not in p.lines


def test_tangent_developable_on_mesh_cylinder_through_least_squares() -> None:
    """Forcing least squares on an exact developable must find the zero-strain state."""
    td, _, _ = helix_strips(k=31)
    p = unfold(td, method="least-squares", n_across=3)
    assert p.meta["method"] == "least-squares"
    assert p.max_strain < 1e-8
    assert p.meta["center_deviation"] < 1e-6 * np.mean(td.widths)


def test_binormal_strip_strain_matches_paper_estimate() -> None:
    """Binormal strip on a helix: rails are longer than the centre by (d/2ρ)²/2, ρ = 1/τ_g."""
    _, bn, tau = helix_strips(w=80.0)
    p = unfold(bn)
    assert p.meta["method"] == "least-squares"
    rs = p.meta["row_strain"]
    mid = len(rs) // 2
    eps = 0.5 * (80.0 / 2 * tau) ** 2
    # development keeps the rows nearly equally long: the edge rows are shorter than in 3D
    # relative to the centre row by the paper's estimate (higher-order terms: a few %)
    assert rs[mid] - rs[0] == pytest.approx(eps, rel=0.1)
    assert rs[mid] - rs[-1] == pytest.approx(eps, rel=0.1)
    assert eps / 4 < p.max_strain < eps
    assert p.meta["center_deviation"] < 1e-3 * 80.0
    k, n = len(bn), 5
    assert p.meta["edge_strain"].shape == (k * (n - 1) + (k - 1) * n + 2 * (k - 1) * (n - 1),)


def test_lm_solver_matches_scipy_least_squares() -> None:
    _, bn, _ = helix_strips(k=41, w=80.0)
    a, b = unfold(bn), unfold(bn, solver="scipy")
    ca, cb = (float(np.sum(p.meta["edge_strain"] ** 2)) for p in (a, b))
    assert ca <= cb * (1 + 1e-9)                  # at least as good an optimum
    assert a.max_strain == pytest.approx(b.max_strain, rel=1e-3)
    np.testing.assert_allclose(a.outline, b.outline, atol=1e-6 * 80.0)
    with pytest.raises(InvalidInput, match="solver must be 'lm' or 'scipy'"):
        unfold(bn, solver="cg")


def test_binormal_strain_against_material_limit() -> None:
    _, bn, _ = helix_strips(w=80.0)
    p = unfold(bn, max_strain=1e-3)
    assert p.meta["admissible"] is True
    with pytest.raises(NotAdmissible, match=r"panel B7: development strain .* exceeds"):
        unfold(bn, max_strain=1e-6)
    err = None
    try:
        unfold(bn, max_strain=1e-6)
    except NotAdmissible as exc:
        err = exc
    assert err is not None and err.ids == ("B7",)
    # check=False reports instead of raising
    q = unfold(bn, max_strain=1e-6, check=False)
    assert q.meta["admissible"] is False

    class Steel:
        C = 0.05   # sqrt(2 * 250 / 200000), paper 1 table

    assert allowed_strain(Steel()) == pytest.approx(0.05 ** 2 / 2)
    # the mechanics module's materials: C = sqrt(2 * 250 / 200000) = 0.05 for steel
    from fabkit.strips.mechanics import get_material
    assert allowed_strain(get_material("steel")) == pytest.approx(0.05 ** 2 / 2)
    assert allowed_strain("wood") == pytest.approx(80 / 13000)
    with pytest.raises(InvalidInput, match="unknown material 'unobtainium'"):
        unfold(bn, material="unobtainium")
    assert unfold(bn, material=Steel()).meta["allowed_strain"] == pytest.approx(1.25e-3)


def test_fold_lines_are_scored_with_mountain_and_valley() -> None:
    fl = np.array([[0.0, -20], [50, -20], [100, -20]])
    fr = fl * [1, -1]
    # folding the last quad toward +z (the side the normals point to) makes a valley
    s = folded_strip(fl, fr, np.array([0.0, 0.5, 0.0]) * -1, (np.eye(3), np.zeros(3)))
    p = unfold(s)
    kinds = {k for k, v in p.lines.items() if v}
    up_side = float((s.left[2, 2] + s.right[2, 2]) / 2)
    want = "SCORE_VALLEY" if up_side > 0 else "SCORE_MOUNTAIN"
    assert kinds == {want}
    np.testing.assert_allclose(p.meta["kink_angles"], [0.5], atol=1e-12)
    sign = 1.0 if want == "SCORE_VALLEY" else -1.0
    np.testing.assert_allclose(p.meta["fold_angles"][want], [sign * 0.5], atol=1e-12)
    mirror = folded_strip(fl, fr, np.array([0.0, 0.5, 0.0]), (np.eye(3), np.zeros(3)))
    other = {"SCORE_VALLEY": "SCORE_MOUNTAIN", "SCORE_MOUNTAIN": "SCORE_VALLEY"}[want]
    assert {k for k, v in unfold(mirror).lines.items() if v} == {other}
    seg = p.lines[want][0]
    np.testing.assert_allclose(np.linalg.norm(seg[-1] - seg[0]), 40.0, rtol=1e-12)


# --------------------------------------------------------------------------- panel measures


def test_rectangle_and_banana_measures() -> None:
    k = 9
    x = np.linspace(0, 400, k)
    rect = Strip(np.c_[x, 0 * x, 0 * x], np.c_[x, -25 + 0 * x, 0 * x],
                 np.c_[x, 25 + 0 * x, 0 * x], np.tile([0, 0, 1.0], (k, 1)), id="R2")
    p = unfold(rect)
    assert p.meta["rect_fill"] == pytest.approx(1.0, abs=1e-12)
    assert p.meta["edge_deviation"] == pytest.approx(0.0, abs=1e-9)
    assert p.meta["min_rect_size"] == pytest.approx((400.0, 50.0))
    # banana: a flat annulus sector (not geodesic: geodesic curvature 1/R)
    R, th = 1000.0, 0.4
    a = np.linspace(-th / 2, th / 2, k)
    ring = lambda r: np.c_[r * np.sin(a), r * np.cos(a), 0 * a]  # noqa: E731
    ban = Strip(ring(R), ring(R + 25), ring(R - 25), np.tile([0, 0, 1.0], (k, 1)), id="A3")
    q = unfold(ban)
    assert q.meta["edge_deviation"] == pytest.approx((R + 25) * (1 - np.cos(th / 2)), rel=1e-9)
    assert 0 < q.meta["center_deviation"] < R * (1 - np.cos(th / 2))
    assert q.meta["rect_fill"] < 0.99
    m = rectangle_measures(q.outline)
    assert m["rect_fill"] == pytest.approx(q.meta["rect_fill"])


def test_label_inside_and_fits() -> None:
    td, _, _ = helix_strips(w=30.0)
    p = unfold(td, label_height=12.0)
    assert p.label == "T1"        # 'T' does not read as a character upside down
    h = p.label_height
    w = 0.6 * len(p.label) * h
    x, y = p.label_pos
    assert Polygon(p.outline).contains(box(x - w / 2, y - h / 2, x + w / 2, y + h / 2))
    assert h <= 30.0
    assert p.meta["label_fits"]


def test_label_rule() -> None:
    assert flat_label("6") == "6."
    assert flat_label("69") == "69."
    assert flat_label("16") == "16."
    assert flat_label("P6") == "P6"
    assert flat_label("27") == "27"
    assert flat_label("6.") == "6."


# --------------------------------------------------------------------------- bad input


def test_bad_inputs() -> None:
    td, _, _ = helix_strips(k=5)
    with pytest.raises(InvalidInput, match="method must be"):
        unfold(td, method="magic")
    with pytest.raises(InvalidInput, match="n_across must be"):
        unfold(td, n_across=1)
    with pytest.raises(InvalidInput, match="ruling_step must be"):
        unfold(td, ruling_step=0)
    with pytest.raises(InvalidInput, match="max_strain must be > 0"):
        unfold(td, max_strain=-1.0)
    with pytest.raises(InvalidInput, match="material must have a material constant C"):
        unfold(td, material=object())
    with pytest.raises(InvalidInput, match=r"expects a fabkit\.strips\.strip\.Strip"):
        unfold(np.zeros((3, 3)))  # type: ignore[arg-type]
    one = Strip(td.center[:1], td.left[:1], td.right[:1], td.normals[:1], id="S9")
    with pytest.raises(InvalidInput, match="strip S9 must have at least 2 rulings"):
        unfold(one)
    zero = Strip(td.center, td.right, td.right, td.normals, id="Z1")
    with pytest.raises(GeometryError, match=r"strip Z1: rulings \[0, 1, 2, 3, 4\] have zero"):
        unfold(zero)
    # a repeated ruling carries no shape: it is merged, and the panel is the same
    dup = Strip(np.r_[td.center[:1], td.center], np.r_[td.left[:1], td.left],
                np.r_[td.right[:1], td.right], np.r_[td.normals[:1], td.normals], id="D1")
    merged = unfold(dup)
    assert merged.area == pytest.approx(unfold(td).area, rel=1e-12)
    # rulings that pivot on a shared rail point (a fan) cannot be developed as a strip
    fan_left = td.left.copy()
    fan_left[1] = fan_left[0]
    fan = Strip(0.5 * (fan_left + td.right), fan_left, td.right, td.normals, id="D1")
    with pytest.raises(GeometryError, match="strip D1: rulings \\[0\\] and the next coincide"):
        unfold(fan)
    nan = Strip(td.center, td.left * np.nan, td.right, td.normals, id="N1")
    with pytest.raises(InvalidInput, match="NaN"):
        unfold(nan)


# --------------------------------------------------------------------------- long strips


def test_split_strip_into_pieces_with_joints() -> None:
    td, _, _ = helix_strips(k=121, turn=2.0, w=60.0)     # about 1006 mm long
    whole = unfold(td)
    pieces = split_strip(td, 400.0, joint=20.0)
    assert len(pieces) == 3
    assert [p.id for p in pieces] == ["T1-1", "T1-2", "T1-3"]
    for p in pieces:
        assert p.meta["min_rect_size"][0] <= 400.0
        assert Polygon(p.outline).is_valid
        assert p.max_strain < 1e-9
    # the pieces share their cut rulings: centre lengths add up
    assert sum(p.meta["length"] for p in pieces) == pytest.approx(whole.meta["length"], rel=1e-12)
    # matching joint labels on both sides of each cut
    for a, b in itertools.pairwise(pieces):
        end = [j["label"] for j in a.meta["joints"] if j["end"] == "end"]
        start = [j["label"] for j in b.meta["joints"] if j["end"] == "start"]
        assert end == start and len(end) == 1
    # a splice tab on all pieces but the last: area = panel + trapezoid (depth 20, sides 45°)
    w = 60.0
    tab_area = 20.0 * (w + (w - 40.0)) / 2
    assert pieces[0].area - Polygon(np.r_[pieces[0].meta["rails"][0],
                                          pieces[0].meta["rails"][1][::-1]]).area \
        == pytest.approx(tab_area, rel=1e-9)
    assert "HINGE" in pieces[0].lines and "HINGE" not in pieces[-1].lines
    assert split_strip(td, 2000.0)[0].meta["length"] == whole.meta["length"]
    with pytest.raises(NotAdmissible, match="strip T1: no split into pieces of at most 5"):
        split_strip(td, 5.0, joint=0.0)


# --------------------------------------------------------------------------- crease meshes


def quad_grid(n: int, size: float = 10.0) -> tuple[np.ndarray, list[list[int]], list[tuple]]:
    V = np.array([[i * size, j * size] for j in range(n) for i in range(n)], dtype=float)
    F = [[j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i]
         for j in range(n - 1) for i in range(n - 1)]
    E = sorted({(min(f[c], f[(c + 1) % 4]), max(f[c], f[(c + 1) % 4])) for f in F
                for c in range(4)})
    return V, F, E


def facet_lengths(coords: np.ndarray, f) -> np.ndarray:
    x = coords[np.asarray(f)]
    return np.linalg.norm(np.roll(x, -1, axis=0) - x, axis=1)


def check_islands(panels, coords, faces) -> None:
    """Facets keep their shape, no two facets of an island overlap, tabs stay clear."""
    seen = []
    for p in panels:
        polys = [Polygon(q) for q in p.meta["face_polygons"]]
        for fi, q in zip(p.meta["faces"], p.meta["face_polygons"]):
            np.testing.assert_allclose(np.linalg.norm(np.roll(q, -1, 0) - q, axis=1),
                                       facet_lengths(coords, faces[fi]), rtol=1e-9)
            seen.append(fi)
        tabs = [Polygon(t["polygon"]) for t in p.meta["tabs"]]
        allp = polys + tabs
        for i in range(len(allp)):
            for j in range(i + 1, len(allp)):
                assert allp[i].intersection(allp[j]).area < 1e-6
        outline = Polygon(p.outline, list(p.holes))
        assert outline.is_valid
        assert outline.area == pytest.approx(sum(q.area for q in allp), rel=1e-6)
    assert sorted(seen) == list(range(len(faces)))


def test_miura_crease_mesh_is_one_island() -> None:
    from fabkit.origami.generators import miura_ori
    m = miura_ori(3, 4, a=20.0, b=15.0)
    (p,) = develop_crease_mesh(m)
    faces = [list(f) for f in m.faces_vertices]
    check_islands([p], m.vertices_coords, faces)
    assert p.meta["cut_edges"] == [] and p.meta["tabs"] == []
    asg = np.asarray(m.edges_assignment)
    interior = (m.edges_faces >= 0).all(axis=1)
    assert len(p.lines.get("SCORE_MOUNTAIN", [])) == int(np.sum(interior & (asg == "M")))
    assert len(p.lines.get("SCORE_VALLEY", [])) == int(np.sum(interior & (asg == "V")))
    # the island is the crease pattern itself, up to a rigid motion
    assert p.area == pytest.approx(Polygon(m.vertices_coords[:, :2][
        np.asarray(faces[0])]).area * len(faces), rel=1e-8)


def test_complementary_foldlines_are_cut_with_tabs_and_labels() -> None:
    V, F, E = quad_grid(4)
    def asg(e):
        (xa, ya), (xb, yb) = V[e[0]], V[e[1]]
        if (xa == xb and xa in (0, 30)) or (ya == yb and ya in (0, 30)):
            return "B"
        return "M" if xa == xb else "V"
    A = [asg(e) for e in E]
    K = ["CFL" if V[a][0] == V[b][0] == 10 else "" for a, b in E]
    panels = develop_crease_pattern(V, F, E, A, K, tab=3.0)
    check_islands(panels, np.c_[V, np.zeros(len(V))], F)
    cfl = sorted(i for i, k in enumerate(K) if k == "CFL")
    # no island keeps a CFL as a hinge: every CFL is a cut edge of both its islands
    for i in cfl:
        holders = [p.id for p in panels if i in p.meta["cut_edges"]]
        assert len(holders) == 2
        texts = [lab["text"] for p in panels for lab in p.meta["edge_labels"] if lab["edge"] == i]
        assert len(texts) == 2 and texts[0] == texts[1]
        tabs = [t for p in panels for t in p.meta["tabs"] if t["edge"] == i]
        assert len(tabs) == 1
    # tab bases are scored with the CFL's assignment (mountain here)
    n_m = sum(len(p.lines.get("SCORE_MOUNTAIN", [])) for p in panels)
    interior_m = sum(1 for a, k in zip(A, K) if a == "M" and k != "CFL")
    assert n_m == interior_m + len(cfl)
    assert sum(p.area for p in panels) == pytest.approx(900 + len(cfl) * 3 * (10 + 4) / 2,
                                                        rel=1e-6)


def test_cylinder_band_has_no_global_developed_state() -> None:
    N, R, H = 8, 10.0, 10.0
    ang = np.arange(N) * 2 * np.pi / N
    V = np.r_[np.c_[R * np.cos(ang), R * np.sin(ang), 0 * ang],
              np.c_[R * np.cos(ang), R * np.sin(ang), H + 0 * ang]]
    F = [[i, (i + 1) % N, N + (i + 1) % N, N + i] for i in range(N)]
    E = sorted({(min(f[c], f[(c + 1) % 4]), max(f[c], f[(c + 1) % 4])) for f in F
                for c in range(4)})
    A = ["V" if b - a == N else "B" for a, b in E]
    (p,) = develop_crease_pattern(V, F, E, A, tab=3.0)
    check_islands([p], V, F)
    # the seam: one hinge of the loop is cut, both its sides on this island, one tab
    assert len(p.meta["cut_edges"]) == 1
    assert len(p.meta["edge_labels"]) == 2
    assert p.meta["edge_labels"][0]["text"] == p.meta["edge_labels"][1]["text"]
    assert len(p.meta["tabs"]) == 1
    chord = 2 * R * np.sin(np.pi / N)
    assert p.meta["min_rect_size"][0] == pytest.approx(N * chord + 3.0, rel=1e-9)
    assert len(p.lines["SCORE_VALLEY"]) == N     # 7 hinges + the tab base


def test_overlapping_development_is_split_into_islands() -> None:
    """A saddle vertex with 480° of sector angles cannot lie flat in one piece."""
    n, r = 8, 10.0
    h = r * np.sqrt((np.sqrt(2) - 1) / 3)          # apex angles of 60°
    phi = np.arange(n) * 2 * np.pi / n
    V = np.r_[[[0.0, 0.0, 0.0]], np.c_[r * np.cos(phi), r * np.sin(phi),
                                       h * (-1.0) ** np.arange(n)]]
    F = [[0, 1 + i, 1 + (i + 1) % n] for i in range(n)]
    E = sorted({(min(f[c], f[(c + 1) % 3]), max(f[c], f[(c + 1) % 3])) for f in F
                for c in range(3)})
    A = ["B" if a > 0 else ("M" if b % 2 else "V") for a, b in E]
    panels = develop_crease_pattern(V, F, E, A, tab=2.0)
    assert len(panels) >= 2
    check_islands(panels, V, F)
    cut = {e for p in panels for e in p.meta["cut_edges"]}
    assert cut
    for e in cut:
        texts = [lab["text"] for p in panels for lab in p.meta["edge_labels"] if lab["edge"] == e]
        assert len(texts) == 2 and texts[0] == texts[1]


def test_crease_pattern_bad_input() -> None:
    V, F, E = quad_grid(3)
    A = ["B"] * len(E)
    with pytest.raises(InvalidInput, match="assignment letters must be FOLD"):
        develop_crease_pattern(V, F, E, ["X"] * len(E))
    with pytest.raises(InvalidInput, match="one letter per edge"):
        develop_crease_pattern(V, F, E, A[:-1])
    with pytest.raises(InvalidInput, match="faces\\[0\\] refer to vertices outside"):
        develop_crease_pattern(V, [[0, 1, 99]], E, A)
    with pytest.raises(InvalidInput, match="coords must have shape"):
        develop_crease_pattern(V[:, :1], F, E, A)
    with pytest.raises(InvalidInput, match="develop_crease_mesh expects a CreaseMesh"):
        develop_crease_mesh(object())
    with pytest.raises(InvalidInput, match="tab must be >= 0"):
        develop_crease_pattern(V, F, E, A, tab=-1.0)
    fan = [[0, 1, 4], [1, 0, 3], [0, 1, 5]]
    V3 = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0.5, 1, 0], [0.5, 0, 1.0]])
    with pytest.raises(GeometryError, match="more than two facets"):
        develop_crease_pattern(V3, fan, [[0, 1]], ["V"])


DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "fold"
if not DATA.is_dir():   # pragma: no cover - the checkout lives elsewhere
    DATA = Path("/work/shared/data/fold")


@pytest.mark.parametrize("name", ["edemaine-fold_squaretwist.fold",
                                  "origamimagiro-flat-folder_074_miuraoripa_Miura-ori.fold"])
def test_real_fold_files_develop_into_one_island(name: str) -> None:
    """FOLD files from other tools (edemaine/fold, flat-folder; MIT): 3D folded and flat."""
    from fabkit import origami
    m = origami.load(DATA / name)
    panels = develop_crease_mesh(m)
    assert len(panels) == 1
    (p,) = panels
    assert sorted(p.meta["faces"]) == list(range(m.n_faces))
    assert p.meta["cut_edges"] == []
    faces = [np.asarray(f) for f in m.faces_vertices]
    for fi, q in zip(p.meta["faces"], p.meta["face_polygons"]):
        np.testing.assert_allclose(np.linalg.norm(np.roll(q, -1, 0) - q, axis=1),
                                   facet_lengths(m.vertices_coords, faces[fi]),
                                   rtol=1e-5, atol=1e-6 * m.diagonal)
    area3 = sum(0.5 * np.linalg.norm(np.cross(
        m.vertices_coords[f] - m.vertices_coords[f].mean(0),
        np.roll(m.vertices_coords[f], -1, 0) - m.vertices_coords[f].mean(0)).sum(0))
        for f in faces)
    assert p.area == pytest.approx(area3, rel=1e-5)
    asg = np.asarray(m.edges_assignment)
    inner = (np.asarray(m.edges_faces) >= 0).all(axis=1)
    assert len(p.lines.get("SCORE_MOUNTAIN", [])) == int(np.sum(inner & (asg == "M")))
    assert len(p.lines.get("SCORE_VALLEY", [])) == int(np.sum(inner & (asg == "V")))


def test_pipeline_mesh_cylinder_geodesic_strips() -> None:
    """Geodesic traced on the mesh cylinder, binormal panels, then unfolded."""
    from fabkit import strips
    from fabkit.geometry.builtin import cylinder
    R, a, w = 500.0, 0.3, 60.0
    S = cylinder(radius=R, height=1000, angle=np.pi, resolution=(61, 41))
    c = S.trace_geodesic([R, 0, -300], [0, np.cos(a), np.sin(a)], 700)
    (td,) = strips.tangent_developable(S, [c], width=w)
    p = unfold(td)
    assert p.meta["method"] == "exact"
    assert p.max_strain < 1e-3
    assert p.meta["center_deviation"] < 1e-3 * w
    # binormal panel on the same geodesic: twisted, strain spread as the paper's estimate
    q = unfold(strips.binormal(S, c, w))
    assert q.meta["method"] == "least-squares"
    rs = q.meta["row_strain"]
    eps = 0.5 * (w / 2 * np.sin(a) * np.cos(a) / R) ** 2
    assert rs[len(rs) // 2] - 0.5 * (rs[0] + rs[-1]) == pytest.approx(eps, rel=0.15)


def test_binormal_strip_on_a_sphere_is_developable() -> None:
    """Every curve on a sphere is a curvature line (geodesic torsion 0), so the surface
    ruled by B = T x N along it is developable: the strip unfolds exactly, unlike the
    binormal strip of a helix on a cylinder (tau_g != 0)."""
    R, w = 500.0, 80.0
    s = np.linspace(0, 1.2, 101)
    lat, lon = 0.4 * s, 1.5 * s + 0.3 * np.sin(3 * s)      # a generic spherical curve
    c = R * np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], 1)
    N = c / R
    T = np.gradient(c, axis=0)
    T -= N * np.sum(T * N, axis=1, keepdims=True)
    T /= np.linalg.norm(T, axis=1, keepdims=True)
    B = np.cross(T, N)
    p = unfold(Strip(c, c + B * w / 2, c - B * w / 2, N, id="SPH", method="binormal"))
    assert p.meta["method"] == "exact"
    assert p.max_strain < 1e-9
    q = unfold(Strip(c, c + B * w / 2, c - B * w / 2, N), method="least-squares")
    assert q.max_strain < 1e-9


def test_self_overlapping_development_is_refused_and_split() -> None:
    """A flat strip bent around by 1.8 turns: its development overlaps itself."""
    k, R = 181, 300.0
    a = np.linspace(0, 1.8 * 2 * np.pi, k)
    ring = np.stack([np.cos(a), np.sin(a), 0 * a], 1)
    up = np.tile([0.0, 0.0, 1.0], (k, 1))
    s = Strip(R * ring, (R - 30) * ring, (R + 30) * ring, up, id="C4")
    with pytest.raises(NotAdmissible, match="panel C4: the development overlaps itself"):
        unfold(s)
    p = unfold(s, check=False)
    assert p.meta["self_overlap"] is True
    pieces = split_strip(s, 5000.0, joint=0.0)
    assert len(pieces) >= 2
    assert all(Polygon(q.outline).is_valid for q in pieces)
    assert sum(q.area for q in pieces) == pytest.approx(
        unfold(s, check=False).meta["length"] * 60.0, rel=1e-3)


@settings(max_examples=15, deadline=None)
@given(st.integers(3, 6), st.integers(0, 2**31 - 1), st.floats(0.0, 0.3))
def test_islands_property(n: int, seed: int, jitter: float) -> None:
    """Random crease patterns with random CFLs: islands never overlap, facets keep their
    shape, every CFL is cut, every cut has one tab at most and a label pair."""
    rng = np.random.default_rng(seed)
    V, F, E = quad_grid(n)
    inner = (V > 0) & (V < 10 * (n - 1))
    V = V + np.where(inner.all(axis=1, keepdims=True), rng.uniform(-jitter, jitter, V.shape)
                     * 10, 0.0)
    boundary = {(min(f[c], f[(c + 1) % 4]), max(f[c], f[(c + 1) % 4])) for f in F
                for c in range(4)}
    count = {e: 0 for e in boundary}
    for f in F:
        for c in range(4):
            count[(min(f[c], f[(c + 1) % 4]), max(f[c], f[(c + 1) % 4]))] += 1
    A = ["B" if count[e] == 1 else str(rng.choice(["M", "V", "F"])) for e in E]
    K = ["CFL" if a != "B" and rng.uniform() < 0.3 else "" for a in A]
    panels = develop_crease_pattern(V, F, E, A, K, tab=2.0)
    check_islands(panels, np.c_[V, np.zeros(len(V))], F)
    cut = [e for p in panels for e in p.meta["cut_edges"]]
    for i, k in enumerate(K):
        if k == "CFL":
            assert i in cut
    for e in set(cut):
        texts = [lab["text"] for p in panels for lab in p.meta["edge_labels"] if lab["edge"] == e]
        assert len(texts) == 2 and texts[0] == texts[1]
        assert sum(t["edge"] == e for p in panels for t in p.meta["tabs"]) <= 1


def test_unfold_many_names_every_bad_panel() -> None:
    td, bn, _ = helix_strips(k=21, w=80.0)
    from dataclasses import replace
    b2 = replace(bn, id="B8")
    panels = unfold_many([td, bn, b2], max_strain=1e-3)
    assert [p.id for p in panels] == ["T1", "B7", "B8"]
    with pytest.raises(NotAdmissible, match="panels B7, B8 exceed the allowed strain") as exc:
        unfold_many([td, bn, b2], max_strain=1e-7)
    assert exc.value.ids == ("B7", "B8")
    assert len(unfold_many([td, bn], max_strain=1e-7, check=False)) == 2


@pytest.mark.parametrize(("name", "args"), [("hybrid", (4, 4)), ("eggbox", (3, 3)),
                                             ("cylinder", ())])
def test_bdffpq_generators_develop_into_pasted_islands(name: str, args: tuple) -> None:
    """Semi-folded BDFFPQ meshes (paper 2): CFLs cut with one tab each, islands clean."""
    from fabkit.origami import generators
    m = getattr(generators, name)(*args)
    panels = develop_crease_mesh(m, tab=0.1)
    check_islands(panels, m.vertices_coords, [list(f) for f in m.faces_vertices])
    kinds = np.asarray(m.edges_kind)
    inner = (np.asarray(m.edges_faces) >= 0).all(axis=1)
    cfl = set(np.nonzero((kinds == "CFL") & inner)[0].tolist())
    assert cfl, "these meshes have complementary foldlines"
    cut = {e for p in panels for e in p.meta["cut_edges"]}
    assert cfl <= cut
    tabs = [t["edge"] for p in panels for t in p.meta["tabs"]]
    assert sorted(tabs) == sorted(set(tabs))          # at most one tab per cut
    assert set(tabs) | {e for p in panels for e in p.meta["untabbed"]} == cut
