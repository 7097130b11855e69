"""Smoothing along a curve: local-quadratic kernel regression in arc length.

Curves traced on irregular meshes turn a little at every edge and carry normals that
are accurate to first order only; quantities made of their derivatives (the twist of a
binormal panel, the geodesic curvature of a centre line) need a smoothed version
whose derivatives converge. A local polynomial of degree 2 with Gaussian weights
(Fan & Gijbels, *Local Polynomial Modelling and Its Applications*, 1996) gives the
value, first and second derivative at every sample, without flattening a rotating
frame (``y″ = −ω² y``) or pulling the ends inwards as a plain kernel average does.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["local_polynomial", "local_quadratic"]


def local_quadratic(s: NDArray[np.float64], y: NDArray[np.float64], h: float,
                    weights: NDArray[np.float64] | None = None,
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Local-quadratic Gaussian-kernel fit of ``y`` over ``s``, evaluated at ``s``.

    Parameters
    ----------
    s : (k,) float
        Arc length of the samples (increasing).
    y : (k, m) float
        Values at the samples.
    h : float
        Kernel standard deviation (length of ``s``), > 0.
    weights : (k,) float, optional
        Trust in each sample (default 1): a sample of weight ≪ 1 is followed by the
        fit only as far as its neighbours agree.

    Returns
    -------
    value, first, second : (k, m) float64
        The fitted ``y``, ``dy/ds`` and ``d²y/ds²`` at each sample. With fewer than
        three distinct samples the kernel average and zero derivatives.
    """
    return local_polynomial(s, y, h, weights, degree=2)


def local_polynomial(s: NDArray[np.float64], y: NDArray[np.float64], h: float,
                     weights: NDArray[np.float64] | None = None, degree: int = 2,
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Local-polynomial Gaussian-kernel fit of ``y`` over ``s`` (see :func:`local_quadratic`).

    A fit of degree p has a bias of order ``h^(p+1) y^(p+1)``; at the ends of the
    curve, where the kernel sees one side only, degree 3 keeps the value of a rotating
    frame ten times closer than degree 2 (0.13° → 0.01° for the normal along a helix of
    a cylinder at h = 65 mm, R = 500 mm) at the price of more noise there.

    Parameters
    ----------
    s, y, h, weights
        As for :func:`local_quadratic`.
    degree : int
        2 or 3.

    Returns
    -------
    value, first, second : (k, m) float64
    """
    s = np.asarray(s, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    d = s[None, :] - s[:, None]                          # (k, k): s_j − s_i
    w = np.exp(-0.5 * (d / h) ** 2)
    if weights is not None:
        w = w * np.asarray(weights, dtype=np.float64)[None, :]
    p = int(degree)
    basis = np.stack([(d / h) ** j for j in range(p + 1)], axis=-1)   # (k, k, p + 1)
    wb = w[..., None] * basis
    ata = np.einsum("ijp,ijq->ipq", wb, basis) + 1e-12 * np.eye(p + 1)[None]
    aty = np.einsum("ijp,jm->ipm", wb, y)
    try:
        coef = np.linalg.solve(ata, aty)                 # (k, p + 1, m)
    except np.linalg.LinAlgError:                        # too few distinct samples
        avg = (w @ y) / w.sum(1, keepdims=True)
        return avg, np.zeros_like(avg), np.zeros_like(avg)
    return coef[:, 0, :], coef[:, 1, :] / h, 2.0 * coef[:, 2, :] / (h * h)
