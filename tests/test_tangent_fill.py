"""Binormal panels over the stretches tangent developables leave bare (issue 19).

Where the rulings conjugate to a curve's tangent run near-asymptotic (within the
threshold of the tangent) or fold, ``gaps="cut"`` ends the panel and leaves the band
bare; ``fill="binormal"`` gives each such stretch a binormal panel (paper 1 §3.2). On
the igloo (a real shell of mostly positive K, metres) at 300 mm 17.7 % of the even
curves' length was bare (measured)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from fabkit import patterns
from fabkit import strips as S
from fabkit.errors import InvalidInput
from fabkit.geometry.surface import Surface

IGLOO = Path(__file__).parent / "data" / "meshes" / "igloo.obj"
W = 0.3


@pytest.fixture(scope="module")
def igloo():
    s = Surface.load(IGLOO, units="m")
    pat = patterns.evolve(s, width=W / 2)
    runs = {}
    for fill in (None, "binormal"):
        with warnings.catch_warnings(record=True) as got:
            warnings.simplefilter("always")
            td = S.strips_from_pattern(s, pat, W, method="tangent-developable", fill=fill)
        runs[fill] = (td, [str(x.message) for x in got])
    runs["secant"] = (S.strips_from_pattern(s, pat, W, method="tangent-developable",
                                            fill="binormal", placement="secant"), [])
    return s, pat, runs


def test_fill_covers_every_bare_stretch_of_the_even_curves(igloo):
    _, _, runs = igloo
    bare, msgs = runs[None]
    td, msgs_fill = runs["binormal"]
    assert any("has no panel" in m for m in msgs)           # bare without the fill
    assert not any("has no panel" in m for m in msgs_fill)
    fills = [t for t in td if t.meta.get("fill")]
    tan = [t for t in td if not t.meta.get("fill")]
    assert fills and [t.id for t in td] == [f"S{i}" for i in range(len(td))]
    # the tangent panels are those of the run without fills, less the rulings left to
    # the fills (passing their seam curves far off where a binormal ruling meets them)
    def spans(ts):
        out: dict[tuple[int, int], list[tuple[float, float]]] = {}
        for t in ts:
            cut = t.meta["cut"]
            out.setdefault((t.meta["curve_index"], t.meta["piece"]), []).append(
                cut["spans"][cut["index"]])
        return out
    before, after = spans(bare), spans(tan)
    for key, sp in after.items():
        for a, b in sp:
            assert any(a0 - 1e-9 <= a and b <= b0 + 1e-9 for a0, b0 in before[key]), key
    assert len(tan) >= len(bare) - 3
    assert td.index(fills[0]) == len(tan)                   # fills come after them
    wt = float(np.median(np.concatenate([t.widths for t in tan])))
    at_seam = [t.meta["trim"][side] == "neighbour" for t in fills
               for side in ("left", "right") if t.meta["neighbours"][side] is not None]
    assert sum(at_seam) >= 0.75 * len(at_seam)          # 12 of 13 measured
    for t in fills:
        assert t.method == "binormal" and t.meta["fill"] == "binormal"
        # trimmed at the seam curves as the tangent pieces are: about as wide
        assert np.median(t.widths) == pytest.approx(wt, rel=0.15)
        # a binormal panel twists as the curve's geodesic torsion says: K ≤ 0, not 0
        assert float(np.max(t.gaussian_curvature())) <= 0.0
    # per guiding curve, the tangent pieces and the fills together span it end to end
    spans: dict[tuple[int, int], list[tuple[float, float]]] = {}
    length: dict[tuple[int, int], float] = {}
    for t in td:
        key = (t.meta["curve_index"], t.meta["piece"])
        if t.meta.get("fill"):
            spans.setdefault(key, []).append(t.meta["span"])
            length[key] = t.meta["guide_length"]
        else:
            cut = t.meta["cut"]
            spans.setdefault(key, []).append(cut["spans"][cut["index"]])
            length[key] = cut["curve_length"]
    for key, sp in spans.items():
        if not any(t.meta.get("fill") and (t.meta["curve_index"], t.meta["piece"]) == key
                   for t in fills):
            continue
        sp.sort()
        reach, holes = 0.0, 0.0
        for a, b in sp:
            holes += max(a - reach, 0.0)
            reach = max(reach, b)
        holes += max(length[key] - reach, 0.0)
        # what is left is shorter than a quarter width (FILL_MIN) or one sample
        assert holes <= 0.25 * W + 0.05 * W, key


def test_fills_meet_their_neighbours_as_closely_as_the_tangent_panels_do(igloo):
    """The fills' trims are in the joint trim (step 4) with the tangent panels': their
    facing edges are tied across the seam curves like two tangent panels' are. On the
    igloo at 300 mm the worst seam gap beside a fill was 10.6 % of the width against
    6.7 % between tangent panels (trimmed at the seam curve alone); with the seam ties
    at weight 1 5.8 / 6.0 %, at the default 3 (facing edges meeting outweigh each edge
    lying on the seam curve) 2.8 / 3.3 %, and the seams' largest gaps are then below
    1 % of the width at most seams (median 0.3 %; 1.1 % at weight 1)."""
    from fabkit.strips.strip import evaluate
    s, _, runs = igloo
    td, _ = runs["binormal"]
    ev = evaluate(td, s)
    fill = {t.id for t in td if t.meta.get("fill")}
    with_fill = [sm.max_gap for sm in ev.seams if sm.a in fill or sm.b in fill]
    tangent = [sm.max_gap for sm in ev.seams if sm.a not in fill and sm.b not in fill]
    assert len(with_fill) >= 8 and len(tangent) >= 20
    assert max(with_fill) <= 1.2 * max(tangent), (max(with_fill) / W, max(tangent) / W)
    assert max(sm.max_overlap for sm in ev.seams) <= 0.02 * W
    assert np.median([sm.max_gap for sm in ev.seams]) <= 0.006 * W


def test_secant_fills_cut_the_surface_as_the_panels_beside_them(igloo):
    """Under ``placement="secant"`` the fills are moved along the surface normals at
    their curves by the midpoint of their signed distances to Φ, as the tangent panels
    beside them are moved along theirs. Unmoved, the fills kept the tangent placement's
    deviation (13.9 % of the width at worst on the igloo) and overlapped the moved
    panels beside them by up to 2.2 % of the width; moved 8.0 % and 0.3 %."""
    from fabkit.strips.strip import evaluate
    s, _, runs = igloo
    tan, _ = runs["binormal"]
    sec, _ = runs["secant"]

    def fills(td):
        return {t.id for t in td if t.meta.get("fill")}

    assert fills(sec) and all(t.meta["placement"]["kind"] == "secant" for t in sec)
    assert all(abs(t.meta["placement"]["offset"]) > 0 for t in sec if t.id in fills(sec))
    ev_t, ev_s = evaluate(tan, s), evaluate(sec, s)
    worst_t = max(p.deviation_max for p in ev_t.panels if p.id in fills(tan))
    worst_s = max(p.deviation_max for p in ev_s.panels if p.id in fills(sec))
    assert worst_s <= 0.7 * worst_t, (worst_s / W, worst_t / W)
    beside = [sm.max_overlap for sm in ev_s.seams if sm.a in fills(sec) or sm.b in fills(sec)]
    assert len(beside) >= 8 and max(beside) <= 0.01 * W, max(beside) / W


def test_fill_needs_cut_gaps_and_a_width(igloo):
    s, pat, _ = igloo
    cs = pat.curves[:3]
    with pytest.raises(InvalidInput, match="fill must be None or 'binormal'"):
        S.tangent_developable(s, cs, width=W, fill="tangent")
    with pytest.raises(InvalidInput, match="gaps='cut' and width"):
        S.tangent_developable(s, cs, width=W, fill="binormal", gaps="fill")
    with pytest.raises(InvalidInput, match="gaps='cut' and width"):
        S.tangent_developable(s, cs, fill="binormal")


def _panel(twist: float, fill: bool, sid: str):
    """A 1 m long, 100 mm wide panel along x (mm): flat, or a helicoid whose rulings
    turn ``twist`` rad/mm (K = −twist² at the centre line)."""
    from fabkit.strips.strip import Strip

    x = np.linspace(0.0, 1000.0, 41)
    c = np.stack([x, 0 * x, 0 * x], 1)
    r = np.stack([0 * x, np.cos(twist * x), np.sin(twist * x)], 1)
    n = np.cross([1.0, 0.0, 0.0], r)
    st = Strip(c, c + 50.0 * r, c - 50.0 * r, n, id=sid,
               method="binormal" if fill else "tangent-developable",
               meta={"fill": "binormal"} if fill else {})
    return st


def test_a_fill_the_material_does_not_take_is_left_out_not_fatal():
    """§4 in a run: a binormal fill whose twist the plywood does not take is left out
    (listed in dropped with the reason), the job goes on; the same twist on a panel of
    the method itself stops the job with the admissibility error."""
    from types import SimpleNamespace

    from fabkit.errors import NotAdmissible
    from fabkit.run.panels import _admissibility
    from fabkit.strips.mechanics import get_material

    mat = get_material("plywood")
    job = SimpleNamespace(panels=SimpleNamespace(thickness=6.0, allow_inadmissible=False))
    flat, twisted = _panel(0.0, False, "S0"), _panel(1 / 150.0, True, "S1")
    dropped: list = []
    table, kept = _admissibility([flat, twisted], mat, job, 100.0, dropped)
    assert [s.id for s in kept] == ["S0"]
    assert [d["id"] for d in dropped] == ["S1"]
    assert "binormal fill panel not admissible" in dropped[0]["reason"]
    assert [r["id"] for r in table.to_dict()["rows"]] == ["S0"]
    with pytest.raises(NotAdmissible, match="not admissible"):
        _admissibility([flat, _panel(1 / 150.0, False, "S1")], mat, job, 100.0, [])


def test_fills_take_the_rulings_that_pass_their_seam_far_off_the_roof():
    """libigl's roof (metres) at 2.5 m, evolution pattern: the tangent rulings near the
    threshold are long (half the width / sin θ) and pass their seam curve far off Φ
    (κ_n·v²/2); where the binormal ruling of the same sample meets it they are left to
    the fill. Measured: the largest gap at a seam between a tangent piece and a fill
    126 → 48 mm, overlap 24 mm, the largest deviation 307 → 143 mm (12 → 5.7 % of the
    width); through the CLI on the refined roof the overlap 642 → 8 mm."""
    s = Surface.load(Path(__file__).parent / "data" / "meshes" / "inspired_mesh.obj",
                     units="m")
    pat = patterns.evolve(s, width=1.25)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        td = S.strips_from_pattern(s, pat, 2.5, method="tangent-developable", fill="binormal")
    assert sum(t.meta.get("deleted_missed", 0) for t in td if not t.meta.get("fill")) > 0
    ev = S.evaluate(td, s)
    by = {t.id: t for t in td}
    mixed = [sm for sm in ev.seams
             if bool(by[sm.a].meta.get("fill")) != bool(by[sm.b].meta.get("fill"))]
    assert mixed
    assert max(sm.max_gap for sm in mixed) < 0.04 * 2.5
    assert max(sm.max_overlap for sm in mixed) < 0.04 * 2.5
    assert ev.deviation_max < 0.08 * 2.5
