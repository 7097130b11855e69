"""The compiled loops poll the stop flag a SIGTERM sets (issue 27, item 2): each
returns early and its loader's function raises KeyboardInterrupt, so the run unwinds
and its staging is removed."""

from __future__ import annotations

import numpy as np
import pytest

from fabkit._util.stop import STOP, STOPPED, clear_stop, polling, request_stop
from fabkit.geometry import _kernels
from fabkit.origami import _design_kernels


@pytest.fixture
def stop_flag():
    clear_stop()
    yield
    clear_stop()


def _one_triangle() -> tuple[np.ndarray, ...]:
    tri = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    pts = np.array([[0.25, 0.25, 2.0], [2.0, 2.0, 0.0], [-1.0, -1.0, 0.0]])
    return tri, np.zeros(3, np.int64), pts


def test_compiled_closest_point_kernel_stops_on_the_flag(stop_flag):
    kernel = _kernels.numba_closest_kernel()
    if kernel is None:
        pytest.skip("numba is not installed: the vectorised trimesh path runs instead")
    tri, fid, pts = _one_triangle()
    out, dist = np.empty((3, 3)), np.empty(3)
    assert kernel(tri, fid, pts, out, dist) == 3
    # analytic: straight below; the hypotenuse's midpoint; the corner at the origin
    assert np.allclose(out, [[0.25, 0.25, 0.0], [0.5, 0.5, 0.0], [0.0, 0.0, 0.0]])
    assert np.allclose(dist, [2.0, np.sqrt(4.5), np.sqrt(2.0)])
    request_stop()
    out[:] = -7.0
    with pytest.raises(KeyboardInterrupt):
        kernel(tri, fid, pts, out, dist)
    assert (out == -7.0).all()  # it returned before the first pair


def test_every_kernel_polls_the_flag_before_its_loop(stop_flag):
    """The plain-Python bodies (what numba compiles) through the same wrapper."""
    tri, fid, pts = _one_triangle()
    fo, w = np.zeros(3, np.int64), np.full((3, 3), 1 / 3)
    d2 = np.array([[1.0, 0.0]] * 3)
    V, F = tri[0], np.array([[0, 1, 2]])
    X, Y, N = np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]]), np.array([[0.0, 0, 1]])
    frame = (fo, w, d2, fo, d2, X, Y, V, F, np.tile(N, (3, 1)), N, True,
             np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)))
    cv = np.array([[0, 1, 2]])
    design = (V.copy(), cv, np.zeros((0, 4), np.int64), np.zeros((0, 4)), np.zeros(0),
              *(np.zeros(0, np.int64),) * 4, False, np.empty(0), np.empty(0),
              np.empty(1), np.empty((1, 3, 3)))
    calls = [(_kernels._closest_kernel, (tri, fid, pts, np.empty((3, 3)), np.empty(3)), 3),
             (_kernels._points_kernel, (fo, w, V, F, np.empty((3, 3))), 3),
             (_kernels._frame_kernel, frame, 3),
             (_design_kernels._values_kernel, design, 0)]
    for fn, args, done in calls:
        run = polling(fn)
        assert run is not None
        clear_stop()
        assert run(*args) == done, fn.__name__
        request_stop()
        assert fn(*args, STOP) == STOPPED, fn.__name__
        with pytest.raises(KeyboardInterrupt):
            run(*args)
