"""Generators of rigid-foldable BDFFPQ meshes.

* :func:`miura_ori` — generalized Miura-ori (developed crease pattern, all FL);
* :func:`eggbox` — eggbox / discrete Voss surface (semi-folded, FL + CFL lines);
* :func:`hybrid` — the paper's starting grid for hybrid meshes (§3) with mountain,
  valley, complementary mountain and complementary valley lines; with ``zigzag``
  angles it is a non-degenerate translational hybrid of Miura and eggbox rows;
* :func:`cylinder` — the symmetric rigid-foldable cylinders of folds and elbows
  (Tachi 2009b) that §4 starts from.

Every generator returns a :class:`~fabkit.origami.CreaseMesh`; grid vertex ``(i, j)``
has index ``i * (cols + 1) + j`` (rows along ``i``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit.errors import InvalidInput
from fabkit.origami.crease import CreaseMesh

__all__ = ["cylinder", "eggbox", "grid_topology", "hybrid", "miura_ori"]


def _count(v: Any, name: str, lo: int = 1) -> int:
    try:
        iv = int(v)
    except (TypeError, ValueError, OverflowError):  # OverflowError: inf
        raise InvalidInput(f"{name} must be an integer >= {lo}, got {v!r}") from None
    if iv != v or iv < lo:
        raise InvalidInput(f"{name} must be an integer >= {lo}, got {v!r}")
    return iv


def _check_grid(rows: int, cols: int) -> None:
    """Refuse a grid of more facets than ``limits.max_panels`` before allocating it."""
    from fabkit.settings import check_count, limits
    check_count("panels", rows * cols, limits.max_panels)


def _lengths(v: ArrayLike, n: int, name: str, unit: str) -> NDArray[np.float64]:
    a = np.asarray(v, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise InvalidInput(f"{name} must be a number or {n} numbers (one per "
                           f"{'column' if 'col' in name or name == 'a' else 'row'}), "
                           f"got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise InvalidInput(f"{name} must be > 0 {unit}, got {a.tolist()}")
    return a


def _angle(v: Any, name: str, lo: float = 0.0, hi: float = np.pi,
           hi_open: bool = True) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be an angle in radians, got {v!r}") from None
    if not np.isfinite(x) or x <= lo or (x >= hi if hi_open else x > hi):
        raise InvalidInput(f"{name} must be in ({lo:.6g}, {hi:.6g}) radians, got {v!r}")
    return x


def grid_topology(rows: int, cols: int) -> tuple[NDArray[np.int64], NDArray[np.int64],
                                                 NDArray[np.bool_], NDArray[np.int64]]:
    """Faces and edges of a ``rows × cols`` quad grid.

    Returns
    -------
    faces : (rows*cols, 4) int64
        Counter-clockwise for ``x`` along ``j`` and ``y`` along ``i``.
    edges : (e, 2) int64
        Horizontal edges ``(i, j)-(i, j+1)`` first, then vertical ``(i, j)-(i+1, j)``.
    horizontal : (e,) bool
        True for edges along ``j``.
    line : (e,) int64
        Grid line index: ``i`` for horizontal edges, ``j`` for vertical ones.
    """
    vid = np.arange((rows + 1) * (cols + 1)).reshape(rows + 1, cols + 1)
    faces = np.stack([vid[:-1, :-1], vid[:-1, 1:], vid[1:, 1:], vid[1:, :-1]], -1).reshape(-1, 4)
    h = np.stack([vid[:, :-1], vid[:, 1:]], -1).reshape(-1, 2)
    v = np.stack([vid[:-1, :], vid[1:, :]], -1).reshape(-1, 2)
    hl = np.repeat(np.arange(rows + 1), cols)
    vl = np.tile(np.arange(cols + 1), rows)
    edges = np.vstack([h, v])
    horizontal = np.r_[np.ones(len(h), bool), np.zeros(len(v), bool)]
    return faces.astype(np.int64), edges.astype(np.int64), horizontal, np.r_[hl, vl]


def _boundary_mask(rows: int, cols: int, edges: NDArray[np.int64],
                   horizontal: NDArray[np.bool_], line: NDArray[np.int64]) -> NDArray[np.bool_]:
    return np.where(horizontal, (line == 0) | (line == rows), (line == 0) | (line == cols))


def miura_ori(rows: int, cols: int, a: ArrayLike = 1.0, b: ArrayLike = 1.0,
              alpha: float = np.deg2rad(60.0), *, units: str = "mm",
              first: str = "V") -> CreaseMesh:
    """Generalized Miura-ori crease pattern (developed state, all foldlines).

    Straight crease lines run along ``x`` (rows of vertices ``i``), zigzag lines along
    ``y`` (columns ``j``). Facet ``(i, j)`` is a parallelogram with the edge ``a[j]``
    along the straight lines, ``b[i]`` along the zigzag lines and the sector angle
    ``alpha`` between them, so every vertex has sectors ``(α, π−α, π−α, α)`` and is
    developable and flat-foldable (Eq. 1) and the mesh is rigid-foldable with
    ``tan(ρ_straight/2) = cos α · tan(ρ_zigzag/2)`` (Schenk & Guest 2013).

    Parameters
    ----------
    rows, cols : int
        Number of facets along the zigzag and along the straight lines (>= 1).
    a : float or (cols,) float
        Edge length along the straight lines, per column (model units).
    b : float or (rows,) float
        Edge length along the zigzag lines, per row (model units).
    alpha : float
        Sector angle between the two, in ``(0, π)`` radians, not ``π/2``.
    units : str
        Length unit.
    first : {"V", "M"}
        Assignment of zigzag line ``j = 0``; the lines alternate.

    Returns
    -------
    CreaseMesh
        2D reference = developed state; ``fold(t)`` folds the zigzag lines by exactly
        ``t``.

    Raises
    ------
    InvalidInput
        Non-positive counts or lengths, ``alpha`` outside ``(0, π)`` or equal to ``π/2``.

    Examples
    --------
    >>> m = miura_ori(2, 3, 1.0, 1.0, 1.0)
    >>> m.n_vertices, m.n_faces
    (12, 6)
    """
    rows = _count(rows, "rows")
    cols = _count(cols, "cols")
    _check_grid(rows, cols)
    av = _lengths(a, cols, "a", units)
    bv = _lengths(b, rows, "b", units)
    al = _angle(alpha, "alpha")
    if abs(al - np.pi / 2) < 1e-9:
        raise InvalidInput("alpha = pi/2 gives a square grid whose straight lines never fold "
                           "(cos alpha = 0); use alpha != pi/2")
    if first not in ("V", "M"):
        raise InvalidInput(f"first must be 'V' or 'M', got {first!r}")
    X = np.r_[0.0, np.cumsum(av)]
    dx = np.where(np.arange(rows) % 2 == 0, 1.0, -1.0) * bv * np.cos(al)
    C = np.r_[0.0, np.cumsum(dx)]
    Y = np.r_[0.0, np.cumsum(bv * np.sin(al))]
    P = np.stack([X[None, :] + C[:, None], np.broadcast_to(Y[:, None], (rows + 1, cols + 1))],
                 -1).reshape(-1, 2)
    faces, edges, horiz, line = grid_topology(rows, cols)
    bnd = _boundary_mask(rows, cols, edges, horiz, line)
    s0 = 1.0 if first == "V" else -1.0
    zig_sign = s0 * np.where(np.arange(cols + 1) % 2 == 0, 1.0, -1.0)
    sign = np.zeros(len(edges))
    sign[~horiz] = zig_sign[line[~horiz]]
    # straight segment (i, j)-(i, j+1): it is the lone crease of the vertex where it lies
    # between the two smaller sectors (the acute side), so it takes the opposite sign of
    # that vertex's zigzag line. Row i even: the zigzag opens towards +x at (i, j) (acute
    # sectors on the right when alpha < pi/2); odd rows open towards -x.
    hi = np.nonzero(horiz)[0]
    i_row = line[hi]
    j_col = (edges[hi, 0] % (cols + 1))
    acute = al < np.pi / 2
    right_is_lone = (i_row % 2 == 0) == acute
    owner_col = np.where(right_is_lone, j_col, j_col + 1)
    sign[hi] = -zig_sign[owner_col]
    asg = np.where(bnd, "B", np.where(sign > 0, "V", "M"))
    return CreaseMesh(P, edges, asg, faces, units=units,
                      fields={"file_creator": "fabkit.origami.miura_ori",
                              "frame_classes": ["creasePattern"]})



def _assign_from_state(P: NDArray[np.float64], faces: NDArray[np.int64],
                       edges: NDArray[np.int64], kinds: NDArray[np.str_],
                       boundary: NDArray[np.bool_], units: str, creator: str) -> CreaseMesh:
    """Crease mesh of a semi-folded state; M/V read from the dihedral angles."""
    pre = np.where(boundary, "B", "U")
    m = CreaseMesh(P, edges, pre, faces, edges_kind=np.where(boundary, "", kinds), units=units)
    rho = m.reference_fold_angles
    flat = (np.abs(rho) < 1e-9) & ~boundary
    if flat.any():
        raise InvalidInput(f"the reference state has unfolded fold edges {np.nonzero(flat)[0][:5]}"
                           "; choose a state strictly between the flat states")
    asg = np.where(boundary, "B", np.where(rho > 0, "V", "M"))
    return CreaseMesh(P, edges, asg, faces, edges_kind=np.where(boundary, "", kinds),
                      units=units, fields={"file_creator": creator,
                                           "frame_classes": ["foldedForm"]})


def hybrid(rows: int, cols: int, a: ArrayLike = 1.0, b: ArrayLike = 1.0, *,
           pattern: str | None = None, slope_x: float = 0.6, slope_z: float = 0.5,
           slope_b: float = 0.7, flat: bool = False, units: str = "mm") -> CreaseMesh:
    """Hybrid BDFFPQ mesh of Miura (4FL) and eggbox (2FL + 2CFL) rows, semi-folded.

    The mesh is the translational net ``P(i, j) = A_i + B_j`` whose facets are all
    parallelograms (planar). ``B`` is a zigzag in the xz-plane with edges
    ``b[j] · unit(1, 0, ±slope_b)``; ``A`` has edges ``a[i] · unit(±slope_x, 1, ±slope_z)``.
    Across an interior grid line ``i`` the ``A`` edge either flips its x sign (letter
    ``"M"``: every vertex on the line is a developable, flat-foldable origami vertex,
    Eq. 1) or its z sign (letter ``"E"``: a discrete Voss vertex, Eq. 4). The
    vertical lines are foldlines; horizontal lines are foldlines on ``"M"`` rows and
    complementary foldlines on ``"E"`` rows, so every vertex is 4FL or 2FL + 2CFL with
    opposite pairs of equal kind: a BDFFPQ mesh with one-DOF motion between two flat
    states (Theorem 1). With ``pattern=None`` rows alternate ``M``/``E``.

    The paper's §3 starting point, a flat square grid with M / V / complementary M /
    complementary V lines, is the limit ``slope_* → 0``; it is degenerate (every
    sector π/2) and needs the design solver before it folds.

    Parameters
    ----------
    rows, cols : int
        Facets along ``A`` (i) and along ``B`` (j).
    a : float or (rows,) float
        Lengths of the ``A`` edges per row (model units).
    b : float or (cols,) float
        Lengths of the ``B`` edges per column.
    pattern : str, optional
        ``rows - 1`` letters ``M`` / ``E``, one per interior horizontal line.
    slope_x, slope_z, slope_b : float
        Shape of the semi-folded reference state (dimensionless, > 0 except ``slope_x``
        or ``slope_z`` may be 0 for a pure eggbox or a pure Miura-ori).
    flat : bool
        Return the paper's flat square-grid start instead (same lines, kinds and M / V;
        2D coordinates; degenerate, to be deformed by the design solver, Eq. 9).
    units : str
        Length unit.

    Returns
    -------
    CreaseMesh
        3D semi-folded reference state, ``edges_kind`` FL / CFL, M / V from the state.
    """
    rows = _count(rows, "rows")
    cols = _count(cols, "cols")
    _check_grid(rows, cols)
    av = _lengths(a, rows, "a (per row)", units)
    bv = _lengths(b, cols, "b (per column)", units)
    if pattern is None:
        pattern = "".join("ME"[(i % 2)] for i in range(rows - 1))
    pattern = str(pattern).upper()
    if len(pattern) != rows - 1 or set(pattern) - {"M", "E"}:
        raise InvalidInput(f"pattern must have rows - 1 = {rows - 1} letters M or E, "
                           f"got {pattern!r}")
    for name, val, allow0 in (("slope_x", slope_x, True), ("slope_z", slope_z, True),
                              ("slope_b", slope_b, False)):
        if not np.isfinite(val) or val < 0 or (val == 0 and not allow0):
            raise InvalidInput(f"{name} must be {'>= 0' if allow0 else '> 0'}, got {val!r}")
    if "M" in pattern and slope_x == 0:
        raise InvalidInput("slope_x must be > 0 when the pattern has Miura rows ('M')")
    if "E" in pattern and slope_z == 0:
        raise InvalidInput("slope_z must be > 0 when the pattern has eggbox rows ('E')")
    sx = np.ones(rows)
    sz = np.ones(rows)
    for i in range(1, rows):
        sx[i] = -sx[i - 1] if pattern[i - 1] == "M" else sx[i - 1]
        sz[i] = -sz[i - 1] if pattern[i - 1] == "E" else sz[i - 1]
    A_dir = np.column_stack([sx * slope_x, np.ones(rows), sz * slope_z])
    A_dir /= np.linalg.norm(A_dir, axis=1)[:, None]
    dj = np.where(np.arange(cols) % 2 == 0, 1.0, -1.0)
    B_dir = np.column_stack([np.ones(cols), np.zeros(cols), dj * slope_b])
    B_dir /= np.linalg.norm(B_dir, axis=1)[:, None]
    A = np.vstack([np.zeros(3), np.cumsum(av[:, None] * A_dir, axis=0)])
    B = np.vstack([np.zeros(3), np.cumsum(bv[:, None] * B_dir, axis=0)])
    P = (A[:, None, :] + B[None, :, :]).reshape(-1, 3)
    faces, edges, horiz, line = grid_topology(rows, cols)
    bnd = _boundary_mask(rows, cols, edges, horiz, line)
    row_kind = np.asarray(["FL"] + ["FL" if c == "M" else "CFL" for c in pattern] + ["FL"])
    kinds = np.where(horiz, row_kind[np.minimum(line, rows)], "FL").astype("<U3")
    m = _assign_from_state(P, faces, edges, kinds, bnd, units, "fabkit.origami.hybrid")
    if not flat:
        return m
    Y = np.r_[0.0, np.cumsum(av)]
    X = np.r_[0.0, np.cumsum(bv)]
    grid = np.stack(np.meshgrid(X, Y), -1).reshape(-1, 2)
    return CreaseMesh(grid, m.edges_vertices, m.edges_assignment, faces,
                      edges_kind=m.edges_kind, units=units,
                      fields={"file_creator": "fabkit.origami.hybrid",
                              "frame_classes": ["creasePattern"]})


def eggbox(rows: int, cols: int, a: ArrayLike = 1.0, b: ArrayLike = 1.0,
           gamma: float = np.deg2rad(60.0), *, units: str = "mm") -> CreaseMesh:
    """Eggbox pattern / discrete Voss surface (Schief et al. 2007), semi-folded.

    The translational net of two zigzags with every sector angle ``γ`` or ``π − γ``
    (so ``θ_0 = θ_2``, ``θ_1 = θ_3``, Eq. 4). Vertical lines are foldlines, horizontal
    lines complementary foldlines: in the developed state (t = 0) the horizontal lines
    are folded flat, in the flat-folded state (t = π) the vertical ones. The reference
    state is the symmetric one (both zigzags at the same slope). In the motion
    ``tan(ρ_0/2) tan(ρ_1/2) = ±cos γ`` for adjacent edges.

    Parameters
    ----------
    rows, cols : int
        Facets along the two zigzags.
    a : float or (rows,) float
        Edge lengths along the vertical zigzag, per row.
    b : float or (cols,) float
        Edge lengths along the horizontal zigzag, per column.
    gamma : float
        Facet angle in ``(0, π/2)`` radians.
    units : str
        Length unit.
    """
    g = _angle(gamma, "gamma", 0.0, np.pi / 2)
    c = np.cos(g)
    k = float(np.sqrt(c / (1 - c)))
    return _relabel(hybrid(rows, cols, a, b, pattern="E" * (_count(rows, "rows") - 1),
                           slope_x=0.0, slope_z=k, slope_b=k, units=units),
                    "fabkit.origami.eggbox")


def _relabel(m: CreaseMesh, creator: str) -> CreaseMesh:
    fields = dict(m.fields)
    fields["file_creator"] = creator
    return CreaseMesh(m.vertices_coords, m.edges_vertices, m.edges_assignment,
                      [f.tolist() for f in m.faces_vertices], edges_kind=m.edges_kind,
                      units=m.units, fields=fields)


def cylinder_section(segments: ArrayLike, beta: float) -> NDArray[np.float64]:
    """(4m, 2) cross-section of :func:`cylinder`: two elbows and mirrored zigzag chains."""
    c = np.asarray(segments, dtype=np.float64)
    sgn = np.where(np.arange(len(c)) % 2 == 0, -1.0, 1.0)        # down, up, down, ...
    steps = np.column_stack([c * np.cos(beta), sgn * c * np.sin(beta)])
    bottom = np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])  # left elbow .. right elbow
    top = bottom[::-1][1:-1] * np.array([1.0, -1.0])             # back, mirrored
    sec = np.vstack([bottom, top])
    return sec - np.array([sec[:, 0].mean(), 0.0])


def cylinder(segments: ArrayLike = (1.0, 1.0), rings: int = 4, axial: float = 1.0,
             face_angle: float = np.deg2rad(60.0), beta: float | None = None, *,
             units: str = "mm") -> CreaseMesh:
    """Symmetric rigid-foldable cylinder of folds and elbows (Tachi 2009b), semi-folded.

    The cross-section is a closed polygon of two *elbows* (left and right, where the
    section is mirror-symmetric about the x axis) joined by two mirrored zigzag chains
    whose segments ``segments`` alternate down / up at slope ``β``; its other vertices
    are *folds*. Rings of this section are stacked along z at height ``h`` and every
    other ring is shifted by ``-δ`` along x, so every ring plane is a mirror plane, all
    facets are trapezoids of the same angles and every vertex is a symmetric Voss
    vertex (elbow: axial edges FL, ring edges CFL) or a symmetric 4CFL origami vertex
    (fold). Rigid facets keep ``δ cos β = axial · cos(face_angle)``; the motion runs
    from the axially collapsed flat state (``h = 0``, t = 0) to the laterally flattened
    one (``β = 0``, t = π), and the loop around the hole closes all along (Eq. 10).

    Parameters
    ----------
    segments : sequence of float
        Lengths of the bottom chain, an even number, alternating down / up, with the
        down lengths summing to the up lengths.
    rings : int
        Number of facet rows along the axis (>= 1).
    axial : float
        Length of the axial edges (model units).
    face_angle : float
        Facet angle between ring and axial edges, in ``(0, π/2)``.
    beta : float, optional
        Slope of the chains in the reference state, in ``(0, face_angle)`` (default
        ``face_angle / 2``).
    units : str
        Length unit.
    """
    seg = np.asarray(segments, dtype=np.float64).ravel()
    if seg.size < 2 or seg.size % 2 or not np.all(np.isfinite(seg)) or np.any(seg <= 0):
        raise InvalidInput(f"segments must be an even number (>= 2) of lengths > 0 {units}, "
                           f"got {seg.tolist()}")
    down, up = seg[0::2].sum(), seg[1::2].sum()
    if abs(down - up) > 1e-12 * seg.sum():
        raise InvalidInput(f"segments must close: the down lengths sum to {down:g} but the up "
                           f"lengths to {up:g}; make them equal")
    rings = _count(rings, "rings")
    ell = _lengths(axial, 1, "axial", units)[0]
    g = _angle(face_angle, "face_angle", 0.0, np.pi / 2)
    bt = g / 2 if beta is None else _angle(beta, "beta", 0.0, g)
    delta = ell * np.cos(g) / np.cos(bt)
    h = float(np.sqrt(ell ** 2 - delta ** 2))
    sec = cylinder_section(seg, bt)
    rise = np.cumsum(np.where(np.arange(len(seg)) % 2 == 0, -seg, seg))[:-1]
    if np.any(rise >= -1e-12 * seg.sum()):
        i = int(np.argmax(rise >= -1e-12 * seg.sum()))
        raise InvalidInput(
            f"segments {'/'.join(f'{x:g}' for x in seg)} give a cross-section that crosses "
            f"itself: after segment {i + 1} the bottom chain is {rise[i]:+g} {units} (times "
            "sin β) from the elbows, at or above them, so it meets the mirrored top chain; "
            "every partial sum of -s1 + s2 - s3 + ... before the last must stay below 0 "
            "(e.g. segments=100/60/80/80/60/100)")
    k = len(sec)
    P = np.zeros((rings + 1, k, 3))
    for r in range(rings + 1):
        P[r, :, 0] = sec[:, 0] - (delta if r % 2 else 0.0)
        P[r, :, 1] = sec[:, 1]
        P[r, :, 2] = r * h
    vid = np.arange((rings + 1) * k).reshape(rings + 1, k)
    nxt = np.roll(vid, -1, axis=1)
    faces = np.stack([vid[:-1], nxt[:-1], nxt[1:], vid[1:]], -1).reshape(-1, 4)
    ring_e = np.stack([vid, nxt], -1).reshape(-1, 2)
    ax_e = np.stack([vid[:-1], vid[1:]], -1).reshape(-1, 2)
    edges = np.vstack([ring_e, ax_e])
    n_ring = len(ring_e)
    ring_idx = np.r_[np.repeat(np.arange(rings + 1), k), np.zeros(len(ax_e), np.int64)]
    col = np.r_[np.zeros(n_ring, np.int64), np.tile(np.arange(k), rings)]
    elbow_cols = {0, k // 2}
    is_ring = np.arange(len(edges)) < n_ring
    bnd = is_ring & ((ring_idx == 0) | (ring_idx == rings))
    kinds = np.where(is_ring, "CFL", np.where(np.isin(col, list(elbow_cols)), "FL", "CFL"))
    return _assign_from_state(P.reshape(-1, 3), faces, edges, kinds.astype("<U3"), bnd, units,
                              "fabkit.origami.cylinder")
