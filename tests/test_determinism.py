"""Same input, same output: rank decisions that round-off cannot move, simulated paths
that do not depend on the input order, the global random state or earlier runs."""

from __future__ import annotations

import numpy as np
import pytest

from fabkit.origami.crease import CreaseMesh
from fabkit.origami.loops import RANK_MARGINAL_DECADES, _svd_full, rank_at_gap
from fabkit.origami.simulate import check_rigid_foldability, simulate


def _with_spectrum(s: np.ndarray, shape: tuple[int, int], seed: int) -> np.ndarray:
    """A (r, k) matrix with singular values ``s`` between seeded random orthogonal bases."""
    rng = np.random.default_rng(seed)
    r, k = shape
    U = np.linalg.qr(rng.standard_normal((r, r)))[0]
    V = np.linalg.qr(rng.standard_normal((k, k)))[0]
    S = np.zeros((r, k))
    S[np.arange(len(s)), np.arange(len(s))] = s
    return U @ S @ V.T


# The spectrum of the Moosers-train Jacobian one step after its flat start (measured):
# 679 values down to 4.4e-3 of the largest, then 140 from facets folded by the ~1e-6 rad
# noise of the second-order solve (2.8e-7 down to 1.07e-8, i.e. 7 % above the old fixed
# threshold 1e-8), then round-off (7e-13 and below). Reduced here to a few of each.
_BIG = np.geomspace(1.0, 4.4e-3, 12)
_NOISE = np.geomspace(2.8e-7, 1.0667e-8, 9)
_ROUNDOFF = np.array([7e-13, 9e-16, 5e-16])


@pytest.mark.parametrize("scale", [0.5, 0.9, 1.0, 1.1, 2.0])
def test_rank_stays_when_the_noise_cluster_moves(scale: float) -> None:
    # the noise of the solve that led to a state moves its small singular values by tens
    # of percent between machines; the rank is cut at the gap to round-off (4.2
    # decades here), which such a move (±0.3 decades) cannot displace. A fixed 1e-8
    # threshold drops a value at scale 0.9.
    s = np.r_[_BIG, _NOISE * scale, _ROUNDOFF]
    J = _with_spectrum(s, (30, 26), seed=3)
    rank, *_, margin = _svd_full(J)
    assert rank == len(_BIG) + len(_NOISE)
    # the chosen gap (1.07e-8·scale -> 7e-13: 3.9 to 4.5 decades) beats the runner-up
    # (7e-13 -> the round-off floor 6.7e-15: 2.0 decades; 1e-5 -> 2.8e-7·scale: at most
    # 1.9) by 1.8 decades or more (1.86 at scale 0.5): well clear of marginal (1)
    assert margin > RANK_MARGINAL_DECADES


def test_rank_unmoved_by_roundoff_perturbations() -> None:
    s = np.r_[_BIG, _NOISE, _ROUNDOFF]
    J = _with_spectrum(s, (30, 26), seed=5)
    rng = np.random.default_rng(11)
    ranks = set()
    for _ in range(20):   # relative perturbations of round-off size (1e-15 of |J|)
        E = rng.standard_normal(J.shape) * 1e-15 * np.abs(J).max()
        ranks.add(_svd_full(J + E)[0])
    assert ranks == {len(_BIG) + len(_NOISE)}


def test_rank_analytic_cases() -> None:
    rng = np.random.default_rng(0)
    A = rng.standard_normal((7, 3)) @ rng.standard_normal((3, 9))   # rank 3 exactly
    assert _svd_full(A)[0] == 3
    assert _svd_full(rng.standard_normal((5, 8)))[0] == 5            # full row rank
    assert _svd_full(np.zeros((4, 6)))[0] == 0
    assert rank_at_gap(np.zeros(0), (0, 3)) == (0, np.inf)
    # one clear cut only: nothing else to compare with
    assert rank_at_gap(np.array([1.0, 0.5, 1e-17]), (3, 3)) == (2, np.inf)


def test_marginal_rank_is_reported() -> None:
    # a spectrum falling evenly through the band has no gap to speak of: whatever rank
    # comes out, the margin says it is marginal
    s = np.geomspace(1.0, 1e-14, 29)
    rank, margin = rank_at_gap(s, (29, 29))
    assert 1 <= rank <= 29
    assert margin < RANK_MARGINAL_DECADES


def _vertex4() -> tuple[np.ndarray, list[list[int]], list[str]]:
    """A generic flat-foldable degree-4 vertex and its square-ish rim (one DOF)."""
    ang = np.radians([0, 80, 180, 260])
    xy = np.column_stack([np.cos(ang), np.sin(ang)])
    v = np.vstack([[0, 0], xy, xy + np.roll(xy, -1, 0)])
    edges = [[0, 1], [0, 2], [0, 3], [0, 4], [1, 5], [5, 2], [2, 6], [6, 3], [3, 7],
             [7, 4], [4, 8], [8, 1]]
    asg = ["V", "M", "V", "V"] + ["B"] * 8
    return v, edges, asg


def test_path_independent_of_edge_order_and_random_state() -> None:
    v, edges, asg = _vertex4()
    ref = simulate(CreaseMesh(v, edges, asg), drive=[0], step=0.1, max_steps=6)
    perm = np.random.default_rng(2).permutation(len(edges))
    # edge 0 is the driven crease: find where the permutation put it
    m_p = CreaseMesh(v, [edges[i] for i in perm], [asg[i] for i in perm])
    np.random.seed(12345)  # noqa: NPY002 - the global random state must play no part
    _ = np.random.random(100)  # noqa: NPY002
    got = simulate(m_p, drive=[int(np.nonzero(perm == 0)[0][0])], step=0.1, max_steps=6)
    assert got.n_steps == ref.n_steps and got.stop == ref.stop
    assert np.array_equal(got.rank, ref.rank)
    # the same fold angle on the same crease, whatever order the edges came in
    np.testing.assert_allclose(got.fold_angles[:, :len(edges)],
                               ref.fold_angles[:, perm], rtol=0, atol=1e-10)
    # a second run in the same process gives the same bits
    again = simulate(CreaseMesh(v, edges, asg), drive=[0], step=0.1, max_steps=6)
    assert np.array_equal(again.fold_angles, ref.fold_angles)
    assert ref.rank_margin is not None and ref.marginal_ranks.size == 0


def test_flat_start_flex_unmoved_by_roundoff_in_the_input() -> None:
    # the second-order search at the flat state draws its random starts over the hinges
    # (not in the coordinates of an SVD basis, which round-off rotates): coordinates
    # perturbed by 1e-14 of the size give the same flex to ~1e-9
    v, edges, asg = _vertex4()
    a = check_rigid_foldability(CreaseMesh(v, edges, asg), respect_assignment=False)
    vp = v + np.random.default_rng(4).standard_normal(v.shape) * 1e-14
    b = check_rigid_foldability(CreaseMesh(vp, edges, asg), respect_assignment=False)
    assert a.foldable and b.foldable and a.rank == b.rank
    assert a.omega is not None and b.omega is not None
    np.testing.assert_allclose(a.omega, b.omega, rtol=0, atol=1e-9)


def test_flex_search_independent_of_the_null_space_basis(monkeypatch: pytest.MonkeyPatch
                                                         ) -> None:
    # at the flat state the null space is degenerate (all its singular values are
    # round-off), so which orthonormal basis the SVD returns for it is decided by
    # round-off; rotating the basis (and that of the left null space) must not change
    # the flex the second-order search finds
    from fabkit import origami
    from fabkit.origami import rigidity
    from tests.test_origami_simulate import DATA
    m = origami.load(DATA / "OrigamiSimulator_waterbombBase.svg")
    ref = check_rigid_foldability(m)
    real = rigidity._svd_full
    rng = np.random.default_rng(8)

    def rotated(J: np.ndarray) -> tuple:
        rank, N, Ul, s, pinv, margin = real(J)
        Q = np.linalg.qr(rng.standard_normal((N.shape[1],) * 2))[0]
        P = np.linalg.qr(rng.standard_normal((Ul.shape[1],) * 2))[0]
        return rank, N @ Q, Ul @ P, s, pinv, margin

    monkeypatch.setattr(rigidity, "_svd_full", rotated)
    got = check_rigid_foldability(m)
    assert ref.foldable and got.foldable and ref.first_order_dof == got.first_order_dof >= 2
    assert ref.omega is not None and got.omega is not None
    # both converge to round-off (residual <= 1e-8 is accepted; measured ~1e-16): the
    # same flex to well within the 1e-6 at which fold angles are compared elsewhere
    np.testing.assert_allclose(got.omega, ref.omega, rtol=0, atol=1e-6)
