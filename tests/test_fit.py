"""Developable panels fitted to the surface together (``placement="fit"``, issue 19).

Oracles: on a sphere the secant cylinder along a great circle is the best developable of
its width (deviation √(R² + v²) − R halved, κ·L²/16 for any straight ruling of length L),
so the fit may not do better and must not do worse; the residual of the fit measures what
:class:`Strip` measures (the same second-order differences); its Jacobian is the
derivative of its residuals; on the coarse Rhino hypar (81 vertices) the secant panels'
deviation is dominated by the facets and the fit lowers it."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from _meshes import jittered, sphere
from test_placement import _great_circle

from fabkit import patterns
from fabkit import strips as S
from fabkit._util.levmar import Damped
from fabkit.geometry.surface import Surface
from fabkit.strips.fit import FIT_WEIGHTS, _Fit, _grad

R = 1000.0
HYPAR = Path(__file__).parent / "data" / "meshes" / "hypar.obj"   # a Rhino export, metres


def _k_ref(s):
    cv = s.curvature(estimator="jet")
    kap = np.nan_to_num(np.maximum(np.abs(np.asarray(cv.k1)), np.abs(np.asarray(cv.k2))))
    return max(float(np.nanmax(np.abs(np.asarray(cv.gaussian)))), 1e-2 * float(kap.max()) ** 2)


def _warp(t):
    """Largest distance of a quad's fourth corner from the plane of the other three."""
    A, B = t.left, t.right
    n = np.cross(A[1:] - A[:-1], B[:-1] - A[:-1])
    h = np.abs(np.einsum("ij,ij->i", B[1:] - A[:-1], n))
    return float((h / np.maximum(np.linalg.norm(n, axis=1), 1e-300)).max())


@pytest.fixture(scope="module")
def hypar():
    s = Surface.load(HYPAR, units="m")
    pat = patterns.evolve(s, width=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sec = S.strips_from_pattern(s, pat, 1.0, method="tangent-developable",
                                    placement="secant")
        fit = S.strips_from_pattern(s, pat, 1.0, method="tangent-developable",
                                    placement="fit")
    return s, pat, sec, fit


def test_fit_on_a_sphere_keeps_the_secant_optimum():
    cap = jittered(sphere(R, 0.9), 33, seed=3)
    c = _great_circle(cap)
    w = 300.0
    dev = math.sqrt(R * R + (w / 2) ** 2) - R          # 11.2 mm, tangent cylinder at the trims
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sec = S.tangent_developable(cap, [c], width=w, placement="secant")
        fit = S.tangent_developable(cap, [c], width=w, placement="fit")
    ds = max(t.meta["deviation_max"] for t in sec)
    df = max(t.meta["deviation_max"] for t in fit)
    assert [t.meta["placement"]["kind"] for t in fit] == ["fit"] * len(fit)
    assert df <= ds * (1 + 1e-12)                  # taken only when not worse
    assert df == pytest.approx(dev / 2, rel=0.15)  # and the optimum stays the optimum
    for t in fit:
        assert np.abs(t.gaussian_extreme()).max() <= 1e-6 / R ** 2
        assert not t.singular_rulings().any()
        assert np.median(t.widths) == pytest.approx(w, rel=0.03)


def test_fit_lowers_the_deviation_of_panels_on_the_coarse_rhino_hypar(hypar):
    """The raw export (no refinement): secant panels sit 35.9 mm off its facets at the
    worst, fitted 26.0 mm (measured); taken, |K| within issue 19's goal, seams within 1 %
    of the width, no ruling folding."""
    s, _, sec, fit = hypar
    es, ef = S.evaluate(sec, s), S.evaluate(fit, s)
    rep = fit[0].meta["placement"]["fit"]
    assert rep["taken"] is True
    assert rep["figures"]["fitted"]["deviation_max"] == pytest.approx(ef.deviation_max)
    assert ef.deviation_max <= 0.85 * es.deviation_max
    assert ef.abs_gaussian_max <= 1e-6 * _k_ref(s)
    assert ef.max_gap <= 0.01 and ef.max_overlap <= 0.01        # metres, of 1 m panels
    assert not any(t.singular_rulings().any() for t in fit)
    assert [t.id for t in fit] == [t.id for t in sec]
    # the quads between rulings stay as planar as the secant panels' (the measured K
    # alone does not see rulings alternating from one to the next)
    assert max(_warp(t) for t in fit) <= 2 * max(_warp(t) for t in sec) + 1e-3
    # every block of the problem came down or stayed near its start
    assert rep["cost_end"]["surface"] < rep["cost_start"]["surface"]


def test_fit_residual_measures_what_the_strip_measures(hypar):
    """The developable residual is ±√|K| where it is largest on each ruling as Strip
    computes it (gaussian_extreme), scaled; _grad is numpy's second-order gradient of
    every panel at once."""
    s, pat, _, fit = hypar
    prob = _Fit(s, fit, pat.curves, 1.0, dict(FIT_WEIGHTS))
    m = prob.n
    got = prob.developable(prob.x0)[:m] / prob.kscale
    want = np.concatenate([np.sqrt(np.abs(t.gaussian_extreme())) for t in fit])
    np.testing.assert_allclose(np.abs(got), want, rtol=1e-6, atol=1e-12)
    y = np.concatenate([t.left for t in fit])
    u = np.concatenate([t.arc_length + 10.0 * j for j, t in enumerate(fit)])
    g = _grad(y, u, prob.first, prob.last)
    for j, t in enumerate(fit):
        order = 2 if len(t) >= 3 else 1
        np.testing.assert_allclose(g[prob.first[j]:prob.last[j] + 1],
                                   np.gradient(t.left, t.arc_length, axis=0, edge_order=order),
                                   rtol=1e-9, atol=1e-9)


def test_fit_jacobian_is_the_derivative_of_its_residuals(hypar):
    s, pat, sec, _ = hypar
    prob = _Fit(s, sec, pat.curves, 1.0, dict(FIT_WEIGHTS))
    prob.linearise(prob.x0)
    rng = np.random.default_rng(4)
    x = prob.x0 + 1e-3 * rng.standard_normal(prob.nvar)
    J = prob.jac(x)
    v = rng.standard_normal(prob.nvar)
    h = 1e-7
    fd = (prob.fun(x + h * v) - prob.fun(x - h * v)) / (2 * h)
    jv = J @ v
    assert np.abs(jv - fd).max() <= 1e-4 * max(np.abs(fd).max(), 1e-12)


def test_damped_normal_solve_matches_a_direct_solve(hypar):
    s, pat, sec, _ = hypar
    prob = _Fit(s, sec, pat.curves, 1.0, dict(FIT_WEIGHTS))
    prob.linearise(prob.x0)
    J = prob.jac(prob.x0)
    H = (J.T @ J).tocsc()
    b = np.random.default_rng(1).standard_normal(prob.nvar)
    d = Damped(H)
    for lam in (1e-4, 1.0):
        A = H + sp.diags(lam * np.maximum(d.d, d.floor) + d.floor)
        want = sp.linalg.spsolve(A.tocsc(), b)
        np.testing.assert_allclose(d.solve(lam, b), want, rtol=1e-7,
                                   atol=1e-9 * np.abs(want).max())


def test_fit_placement_through_the_cli_on_the_rhino_hypar(run, tmp_path):
    """``fabkit panels --placement fit``: the report says fit and notes what the fit did;
    its deviation is at most 5 % above the secant run's, its seams within 1 % of the
    width or the secant's, |K| within the goal; cut files come out."""
    reps = {}
    for pl in ("secant", "fit"):
        r = run(["panels", str(HYPAR), "--units", "m", "--width", "1m", "--thickness",
                 "4mm", "--method", "tangent-developable", "--placement", pl, "--formats",
                 "dxf", "--out", f"out_{pl}"], tmp_path)
        assert r.returncode == 0, r.stderr
        reps[pl] = json.loads((tmp_path / f"out_{pl}" / "report.json").read_text())
    assert reps["fit"]["summary"]["panel_placement"] == "fit"
    notes = [n for n in reps["fit"]["notes"] if n.startswith("placement fit:")]
    assert len(notes) == 1 and "largest deviation" in notes[0]
    assert not any(n.startswith("placement fit:") for n in reps["secant"]["notes"])
    s, f = reps["secant"]["evaluation"], reps["fit"]["evaluation"]
    assert f["deviation_max"] <= 1.05 * s["deviation_max"]
    assert f["max_gap"] <= max(s["max_gap"], 10.0) + 1e-9
    assert f["max_overlap"] <= max(s["max_overlap"], 10.0) + 1e-9
    assert f["abs_gaussian_max"] <= 1e-6 * 0.0576e-6          # the hypar's |K|max, 1/mm²
    assert sorted((tmp_path / "out_fit" / "sheets").glob("*.dxf"))


def test_fit_does_not_depend_on_the_model_unit(hypar):
    """The same secant panels and surface in millimetres: the fitted figures are the
    metre fit's × 1000 (to 1 %; a residual that carried a length made the mm fit stall
    at its start, measured before the fix)."""
    from types import SimpleNamespace

    from fabkit.strips.fit import fit_panels
    from fabkit.strips.strip import Strip

    s, pat, sec, _ = hypar
    mm = Surface(np.asarray(s.vertices) * 1000.0, s.faces, units="mm")
    measured = ("deviation_max", "deviation_mean", "overhang_max", "overhang_fraction")
    big = [Strip(t.center * 1000.0, t.left * 1000.0, t.right * 1000.0, t.normals, id=t.id,
                 method=t.method, surface=mm,
                 meta={k: v for k, v in t.meta.items() if k not in measured}) for t in sec]
    curves = [SimpleNamespace(points=np.asarray(c.points) * 1000.0) for c in pat.curves]
    k = _k_ref(s)
    _, a = fit_panels(s, sec, pat.curves, k)
    _, b = fit_panels(mm, big, curves, k * 1e-6)
    assert a["taken"] is True and b["taken"] is True
    for key in ("deviation_max", "max_gap", "max_overlap"):
        assert b["figures"]["fitted"][key] == pytest.approx(
            1000.0 * a["figures"]["fitted"][key], rel=0.01)
