"""One-DOF rigid folding of BDFFPQ meshes (Tachi, Eqs. 2, 3, 5 and 10).

Every fold edge carries a *measured* fold angle ρ̃: the fold angle itself for a
foldline (FL), the complementary angle ``s·π − ρ`` for a complementary foldline
(CFL, ``s`` its mountain/valley sign). Around a degree-4 vertex the measured angles
obey ``tan(ρ̃_i/2) = A'_ij tan(ρ̃_j/2)`` with ``A'`` fixed by the sector angles
(Eq. 2 for 4FL vertices, ``1/A`` for 4CFL vertices, Eq. 5 for discrete Voss
vertices). Hence the whole motion is Eq. 3::

    tan(ρ̃_e(t)/2) = k_e · tan(t/2),      t ∈ [0, π]

with one constant ``k_e`` per edge, scaled so that the largest ``|k_e|`` of each
connected set of edges is 1 (that edge folds exactly by ``t``). ``k`` comes from a
valid semi-folded reference state when the crease mesh has one, otherwise from the
developed (or flat-folded) crease pattern by propagating Eq. 2 across the vertices;
when the propagation contradicts itself there is no intermediate state (Theorem 1)
and :class:`NotAdmissible` names the vertex where it fails.

Positions come from composing rigid facet transforms over a breadth-first spanning
tree of facets; the loop closure of Eq. 10 is measured around every interior vertex,
along every non-tree hinge and along the facet strip of every boundary loop (the
holes of a cylinder).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from fabkit.errors import GeometryError, NotAdmissible, format_ids
from fabkit.origami.crease import _signs, check_t
from fabkit.settings import tol

if TYPE_CHECKING:  # pragma: no cover
    from fabkit.origami.crease import CreaseMesh

__all__ = ["ClosureReport", "Motion", "check_t", "dihedral_angles", "rotation_matrices"]

# Two facets count as coplanar when their fold angle is below this (radians) or within it
# of ±π. The angle comes from atan2 of the normals' cross and dot products, accurate to a
# few ulps of the coordinates' relative precision, so 1e-10 rad is round-off only: fold
# angles of 1e-9 rad (near-flat states, a Miura at α = 89.9° early in its motion) stay.
_FLAT = 1e-10
# Overlapping facets (|ρ| near π): there the sign of atan2 is decided by round-off of the
# file's coordinates (1e-6 of the size in 6-digit files), so within this the assignment's
# sign is taken. A state 1e-6 rad from flat-folded is flat-folded for any workshop.
_FLAT_BACK = 1e-6
_REL = 1e-7           # relative tolerance of the Eq. 2 propagation and the reference check


def _newell(coords: NDArray[np.float64], mesh: CreaseMesh) -> NDArray[np.float64]:
    out = mesh.newell_of(coords)
    return out / np.maximum(np.linalg.norm(out, axis=1), 1e-300)[:, None]


def dihedral_angles(mesh: CreaseMesh, coords: NDArray[np.float64]) -> NDArray[np.float64]:
    """(m,) signed fold angle of every edge for vertex positions ``coords`` (valley > 0).

    With ``f`` the facet holding the edge as ``u → v`` and ``g`` the other, a valley fold
    by ρ turns ``g`` about ``u → v`` by ``-ρ``. Coplanar overlapping facets give ±π with
    the sign of the assignment (``+π`` when unassigned). Unjoined edges give 0.
    """
    x = np.asarray(coords, dtype=np.float64)
    ef = mesh.edges_faces
    ev = mesh.edges_vertices
    out = np.zeros(mesh.n_edges)
    ok = (ef[:, 0] >= 0) & (ef[:, 1] >= 0)
    idx = np.nonzero(ok)[0]
    if idx.size == 0:
        return out
    n = _newell(x, mesh)
    nf, ng = n[ef[idx, 0]], n[ef[idx, 1]]
    d = x[ev[idx, 1]] - x[ev[idx, 0]]
    d /= np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    c = np.einsum("ij,ij->i", nf, ng)
    s = np.einsum("ij,ij->i", np.cross(nf, ng), d)
    rho = -np.arctan2(s, c)
    flat_back = np.abs(rho) > np.pi - _FLAT_BACK
    if flat_back.any():
        sg = _signs(mesh.edges_assignment[idx])
        rho = np.where(flat_back, np.pi * np.where(sg == 0, 1.0, sg), rho)
    rho = np.where(np.abs(rho) < _FLAT, 0.0, rho)
    out[idx] = rho
    return out


def rotation_matrices(axis: NDArray[np.float64], angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """(k, 3, 3) right-handed rotations by ``angle`` about unit ``axis`` (Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    th = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(th), np.sin(th)
    x, y, z = a[:, 0], a[:, 1], a[:, 2]
    C = 1 - c
    return np.stack([
        np.stack([c + x * x * C, x * y * C - z * s, x * z * C + y * s], -1),
        np.stack([y * x * C + z * s, c + y * y * C, y * z * C - x * s], -1),
        np.stack([z * x * C - y * s, z * y * C + x * s, c + z * z * C], -1)], -2)


@dataclass(frozen=True)
class ClosureReport:
    """Loop-closure residuals (Eq. 10) of one folded state.

    Residuals are ``‖R − I‖_F + ‖p‖ / L`` of the composed transform ``x ↦ R x + p``
    around a loop (``L`` the reference diagonal), i.e. dimensionless.

    Attributes
    ----------
    t : float
        Folding parameter.
    vertices : (k,) int64
        Interior vertices.
    vertex_residuals : (k,) float64
        Residual of the facet fan around each interior vertex.
    hinges : (h,) int64
        Edges joining facets outside the spanning tree.
    hinge_residuals : (h,) float64
        Mismatch of the two facet transforms meeting at each of those hinges.
    loops : tuple of (j,) int64
        Facet strips along each boundary loop (for a cylinder: around the holes).
    loop_residuals : (l,) float64
        Residual around each strip.
    """

    t: float
    vertices: NDArray[np.int64]
    vertex_residuals: NDArray[np.float64]
    hinges: NDArray[np.int64]
    hinge_residuals: NDArray[np.float64]
    loops: tuple[NDArray[np.int64], ...]
    loop_residuals: NDArray[np.float64]

    @property
    def max_residual(self) -> float:
        """Largest residual of all loops."""
        vals = [0.0]
        for a in (self.vertex_residuals, self.hinge_residuals, self.loop_residuals):
            if a.size:
                vals.append(float(a.max()))
        return max(vals)

    @property
    def hole_residuals(self) -> NDArray[np.float64]:
        """Residuals around the holes: every boundary loop of a cylinder (or of a disk with
        holes); empty for a disk, whose one rim is implied by the vertex loops (Eq. 11)."""
        return self.loop_residuals if len(self.loops) >= 2 else np.zeros(0)

    def worst(self, n: int = 5) -> list[tuple[int, float]]:
        """The ``n`` interior vertices with the largest residual, as ``(vertex, residual)``."""
        o = np.argsort(-self.vertex_residuals, kind="stable")[:n]
        return [(int(self.vertices[i]), float(self.vertex_residuals[i])) for i in o]


class Motion:
    """The one-DOF folding motion of a crease mesh (Eq. 3).

    Parameters
    ----------
    mesh : CreaseMesh
        A BDFFPQ mesh: every interior vertex of degree 4 and of kind 4FL, 4CFL or
        2FL + 2CFL, with a reference state that is either semi-folded (3D) or the
        developed / flat-folded crease pattern (flat).
    root : int, optional
        Facet that keeps its reference position (default: the facet nearest to the
        centroid).

    Attributes
    ----------
    rates : (m,) float64
        ``k_e`` of Eq. 3 per edge (0 for edges that do not fold).
    t_reference : float
        Folding parameter of the reference state.

    Raises
    ------
    NotAdmissible
        Interior vertices of degree other than 4, of invalid FL/CFL kind, that are not
        developable / flat-foldable, an assignment without a rigid folding mode, a
        contradiction of Eq. 2 between vertices (no intermediate state, Theorem 1), or a
        3D reference state that is not on a one-DOF motion. The error carries the ids.
    """

    def __init__(self, mesh: CreaseMesh, root: int | None = None,
                 angle_tol: float = 1e-4) -> None:
        from fabkit.origami.conditions import vertex_ratios
        self.mesh = mesh
        m = mesh.n_edges
        self._fold = mesh.fold_edges
        ref = mesh.reference_fold_angles
        self.reference_angles = ref
        kind = mesh.edges_kind
        asg_sign = _signs(mesh.edges_assignment)
        cfl = np.zeros(m, dtype=bool)
        cfl[self._fold] = kind[self._fold] == "CFL"
        self._cfl = cfl
        # measured reference angles
        sg = np.where(np.abs(ref) > 1e-12, np.sign(ref), asg_sign)
        meas = np.where(cfl, sg * (np.pi - np.abs(ref)), ref)
        is_fold = np.zeros(m, dtype=bool)
        is_fold[self._fold] = True
        meas[~is_fold] = 0.0
        self.reference_measured = meas
        vs, es, _ = mesh.stars4
        kinds = self._admissible_vertices(vs, is_fold, angle_tol)
        meas_signed = meas
        if mesh.is_flat and np.any(asg_sign[self._fold] == 0) and len(vs):
            asg_sign = self._resolve_unassigned(vs, es, kinds, meas, asg_sign)
            meas_signed = np.where(np.abs(meas) > 1e-12, meas, asg_sign * 1e-9)
            open_e = np.intersect1d(es.ravel(), self._fold[asg_sign[self._fold] == 0])
            if open_e.size:
                raise NotAdmissible(
                    f"fold edges {format_ids(open_e.tolist())} are unassigned ('U') and their "
                    "vertices leave more than one rigid folding mode open; assign mountain (M) "
                    "or valley (V) to some of them", ids=open_e.tolist(), kind="edges")
        # per-vertex intrinsic ratios |tan(rho~_i/2)| relative (Eq. 2 / Eq. 5)
        ratios = vertex_ratios(mesh, kinds, meas_signed)
        tan_ref = np.tan(np.clip(np.abs(meas), 0, np.pi) / 2)
        flat_ref = mesh.is_flat and not np.any(
            (np.abs(meas[self._fold]) > 1e-9) & (np.abs(meas[self._fold]) < np.pi - 1e-9))
        signs = np.where(np.abs(meas) > 1e-12, np.sign(meas), asg_sign)
        signs[~is_fold] = 0.0
        comp = _edge_components(m, es, self._fold)
        if flat_ref:
            k, t_ref = self._flat_reference_rates(vs, es, ratios, comp, signs, meas)
        else:
            k, t_ref = self._from_state(tan_ref, signs, comp)
            self._check_reference(vs, es, ratios, k)
        self.rates = k
        self.components = comp
        self.t_reference = float(t_ref)
        self._root = root
        self._tree()
        self._check_fans(flat_ref)
        self._check_holes()

    def _admissible_vertices(self, vs: NDArray[np.int64], is_fold: NDArray[np.bool_],
                             angle_tol: float) -> Any:
        """Refuse vertices Eq. 3 cannot drive (degree ≠ 4, invalid kinds, not developable
        and flat-foldable); set the relative tolerance; the vertex kinds."""
        from fabkit.origami.conditions import check_conditions
        mesh = self.mesh
        # flat ('F') edges are not foldlines: the degree counts fold edges only
        bad_deg = [s.vertex for s in mesh.fold_stars if s.degree != 4
                   and bool(is_fold[s.edges].any())]
        if bad_deg:
            raise NotAdmissible(
                f"interior vertices {format_ids(bad_deg)} have degree other than 4; the "
                "one-DOF motion of Eq. 3 needs a 4-valent (BDFFPQ) mesh", ids=bad_deg,
                kind="vertices")
        cond = check_conditions(mesh, tol=angle_tol)
        kinds = cond.kinds
        bad = [int(v) for v, k in zip(vs, kinds) if k == "invalid"]
        if bad:
            raise NotAdmissible(
                f"vertices {format_ids(bad)} are neither 4FL, 4CFL nor 2FL+2CFL with opposite "
                "pairs of equal kind; fix edges_kind", ids=bad, kind="vertices")
        res = np.maximum(cond.developability, cond.flat_foldability) if len(vs) else np.zeros(0)
        bad_v = vs[res > angle_tol]
        if bad_v.size:
            i = int(np.argmax(res))
            raise NotAdmissible(
                f"vertices {format_ids(bad_v.tolist())} are not developable and flat-foldable "
                f"(Eqs. 6-7; worst residual {res[i]:.3e} rad at vertex {int(vs[i])}, "
                f"tolerance {angle_tol:g} rad), so Eq. 2 does not hold there; correct the "
                "sector angles or project the pattern with the design solver",
                ids=bad_v.tolist(), kind="vertices")
        # the relations can only be as exact as the pattern obeys its own conditions
        self.rtol = max(_REL, 100.0 * float(res.max())) if res.size else _REL
        return kinds

    def _flat_reference_rates(self, vs: NDArray[np.int64], es: NDArray[np.int64],
                              ratios: Any, comp: NDArray[np.int64], signs: NDArray[np.float64],
                              meas: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
        """Rates and reference parameter of a flat reference state (developed or
        flat-folded, per edge component)."""
        mag = self._propagate(vs, es, ratios, comp)
        unknown = self._fold[(signs[self._fold] == 0) & (mag[self._fold] > 0)]
        if unknown.size:
            raise NotAdmissible(
                f"fold edges {format_ids(unknown.tolist())} are unassigned ('U') in a flat "
                "crease pattern; assign mountain (M) or valley (V)", ids=unknown.tolist(),
                kind="edges")
        # which flat state: developed (all measured 0) or flat-folded (all pi)
        dev = np.abs(meas[self._fold]) < 1e-6
        self._ref_t_per_comp = {}
        for c in np.unique(comp[self._fold]):
            sel = comp[self._fold] == c
            if dev[sel].all():
                self._ref_t_per_comp[int(c)] = 0.0
            elif (~dev[sel]).all():
                self._ref_t_per_comp[int(c)] = np.pi
            else:
                e_bad = self._fold[sel][dev[sel] != dev[sel][0]].tolist()
                raise NotAdmissible(
                    "a flat reference state must be the developed state (FL at 0, CFL at "
                    "±π) or the flat-folded state (FL at ±π, CFL at 0); edges "
                    f"{format_ids(e_bad)} are not", ids=e_bad, kind="edges")
        k = signs * mag
        t_ref = min(self._ref_t_per_comp.values()) if self._ref_t_per_comp else 0.0
        return k, t_ref

    def _check_fans(self, flat_ref: bool) -> None:
        """Every vertex fan must close along the motion with its assignment (Eq. 10)."""
        rep = self.closure(0.5 * np.pi if not flat_ref else 0.37 * np.pi, vertices_only=True)
        tol_c = max(1e-7, self.rtol)
        rr = getattr(self, "reference_relation_residuals", None)
        if rr is not None and rr.size:
            tol_c = max(tol_c, 100 * float(rr.max()))
        badv = rep.vertices[rep.vertex_residuals > tol_c]
        if badv.size:
            worst = rep.worst(1)[0]
            raise NotAdmissible(
                f"vertices {format_ids(badv.tolist())} cannot fold rigidly with their "
                f"mountain/valley assignment (loop closure residual {worst[1]:.2e} at vertex "
                f"{worst[0]}); for a flat-foldable vertex the lone crease of the other sign "
                "must lie between the two smaller sectors", ids=badv.tolist(), kind="vertices")

    #: Largest loop residual (Eq. 10, dimensionless) accepted around a hole; a symmetric
    #: cylinder closes to ~1e-12 and a design with a rigid strip to the solver's Newton
    #: tolerance (~1e-9), while a cylinder designed without its strip opens by ~1e-3.
    HOLE_TOL = 1e-6

    def _check_holes(self) -> None:
        """Refuse a mesh whose loops around holes open during the motion (Eq. 10-11).

        The vertex conditions (Eqs. 6-7) are local: around the hole of a cylinder they do
        not imply closure, so a cylinder designed without its rigid strip (§4) tears.
        """
        loops = boundary_strips(self.mesh)
        if len(loops) < 2:
            return
        worst, t_worst, which = 0.0, 0.0, 0
        for t in np.linspace(0.0, np.pi, 9)[1:-1]:
            delta = self.fold_angles(float(t)) - self.reference_angles
            for i, lp in enumerate(loops):
                r = self._loop_residual(lp, delta)
                if not np.isfinite(r) or r > worst:
                    worst, t_worst, which = (np.inf if not np.isfinite(r) else r), float(t), i
        if worst > self.HOLE_TOL:
            gap = worst * self.mesh.diagonal
            raise NotAdmissible(
                f"the facet loop around hole {which} does not close during the motion: loop "
                f"residual {worst:.3g} (Eq. 10; a tear of about {gap:.3g} {self.mesh.units}) at "
                f"t = {np.degrees(t_worst):.1f}°, tolerance {self.HOLE_TOL:g}; the vertex "
                "conditions hold but the loop condition does not — design cylinders with a "
                "rigid boundary strip (design_cylinder, paper 2 §4)",
                ids=[int(f) for f in loops[which]], kind="faces")

    # ------------------------------------------------------------------ rates
    def _star_residual(self, v_row: int, delta: NDArray[np.float64]) -> float:
        """Eq. 10 residual of one degree-4 star (row of ``stars4``) for edge increments."""
        mesh = self.mesh
        _, es, fs = mesh.stars4
        x = mesh.vertices_coords
        ef = mesh.edges_faces
        R = np.eye(3)
        for j in range(4):
            e = int(es[v_row, j])
            after = int(fs[v_row, j])     # the facet after edge j (flat edges may follow)
            a, b = mesh.edges_vertices[e]
            d = x[b] - x[a]
            d = d / max(float(np.linalg.norm(d)), 1e-300)
            side = 1.0 if ef[e, 0] == after else -1.0
            R = R @ rotation_matrices(d[None], np.asarray([side * delta[j]]))[0]
        return float(np.linalg.norm(R - np.eye(3)))

    def _resolve_unassigned(self, vs: NDArray[np.int64], es: NDArray[np.int64],
                            kinds: list[str], meas: NDArray[np.float64],
                            asg_sign: NDArray[np.float64]) -> NDArray[np.float64]:
        """Mountain/valley (+1 / -1, 0 unknown) of 'U' folds of a flat pattern.

        Found from the rigid mode of each vertex.

        At a degree-4 vertex the known signs leave a few sign patterns; each is turned
        into fold rates (Eq. 2 / 5) and kept only if the fan closes (Eq. 10). A sign is
        fixed where every surviving pattern agrees; fixed signs feed the neighbours until
        nothing changes. Signs that stay open remain unassigned (and are reported).
        """
        from itertools import product

        from fabkit.origami.conditions import vertex_ratios
        mesh = self.mesh
        sign = np.where(np.abs(meas) > 1e-12, np.sign(meas), asg_sign)
        ref = self.reference_angles
        cfl = self._cfl
        th_t = np.tan(0.3)
        changed = True
        while changed:
            changed = False
            for row in range(len(vs)):
                quad = es[row]
                s0 = sign[quad]
                unk = np.nonzero(s0 == 0)[0]
                if unk.size == 0 or unk.size == 4:
                    continue
                ok_patterns = []
                for combo in product((-1.0, 1.0), repeat=unk.size):
                    s = s0.copy()
                    s[unk] = combo
                    fake = np.zeros(mesh.n_edges)
                    fake[quad] = s * 1e-6
                    try:
                        r = vertex_ratios(_OneStar(mesh, row),  # type: ignore[arg-type]
                                          [kinds[row]], fake)[0]
                    except NotAdmissible:
                        continue
                    k = s * r / r.max()
                    mt = 2 * np.arctan(k * th_t)
                    real = np.where(cfl[quad], s * np.pi - mt, mt)
                    if self._star_residual(row, real - ref[quad]) < 1e-9:
                        ok_patterns.append(s)
                if not ok_patterns:
                    continue
                pats = np.asarray(ok_patterns)
                agree = np.all(pats == pats[0], axis=0)
                for j in unk:
                    if agree[j]:
                        sign[quad[j]] = pats[0][j]
                        changed = True
        return sign

    def _propagate(self, vs: NDArray[np.int64], es: NDArray[np.int64],
                   ratios: NDArray[np.float64], comp: NDArray[np.int64]) -> NDArray[np.float64]:
        """|k_e| from Eq. 2 / Eq. 5: log-ratios summed along a spanning tree of the edges.

        Every degree-4 vertex links its edges by ``log|k_f| − log|k_e| = log r_f − log r_e``.
        The values are fixed along a breadth-first tree of these links; every other link
        must then agree (within ``rtol``), else no intermediate state exists (Theorem 1).
        """
        m = self.mesh.n_edges
        fold = self._fold
        mag = np.full(m, np.nan)
        if len(vs):
            # edges that never fold (ratio 0 at a degenerate vertex) are 0 at every vertex
            zero = np.zeros(m, dtype=bool)
            zero[es[ratios <= 0]] = True
            while True:
                hit = (zero[es] & (ratios > 0)).any(1) & ~zero[es].all(1)
                if not hit.any():
                    break
                zero[es[hit]] = True
            pos = ratios > 0
            pos &= ~zero[es]
            base_col = np.argmax(pos, axis=1)
            rows = np.arange(len(vs))
            la, lb, lw, lv = [], [], [], []
            lr = np.log(np.where(pos, ratios, 1.0))
            for c in range(4):
                sel = pos[:, c] & (base_col != c) & pos[rows, base_col]
                la.append(es[sel, base_col[sel]])
                lb.append(es[sel, c])
                lw.append(lr[sel, c] - lr[sel, base_col[sel]])
                lv.append(vs[sel])
            a = np.concatenate(la)
            b = np.concatenate(lb)
            w = np.concatenate(lw)
            lvert = np.concatenate(lv)
            off = 1e3                                   # keeps zero weights explicit
            W = coo_matrix((np.r_[w + off, -w + off], (np.r_[a, b], np.r_[b, a])),
                           shape=(m, m)).tocsr()
            G = coo_matrix((np.ones(2 * len(a)), (np.r_[a, b], np.r_[b, a])),
                           shape=(m, m)).tocsr()
            _, lab = connected_components(G, directed=False)
            val = np.full(m, np.nan)
            nodes = np.unique(np.r_[a, b])
            for c in np.unique(lab[nodes]):
                root = int(nodes[lab[nodes] == c][0])
                order, pred = breadth_first_order(G, root, directed=False,
                                                  return_predecessors=True)
                wp = np.asarray(W[pred[order[1:]], order[1:]]).ravel() - off
                vals = [0.0] * len(order)
                idx = {int(root): 0}
                for k in range(1, len(order)):
                    idx[int(order[k])] = k
                    vals[k] = vals[idx[int(pred[order[k]])]] + float(wp[k - 1])
                val[order] = vals
            res = np.abs(val[b] - val[a] - w)
            bad = res > np.log1p(self.rtol)
            if bad.any():
                i = int(np.argmax(res))
                v = int(lvert[i])
                row = int(np.nonzero(vs == v)[0][0])
                got = np.exp(val[es[row]] - np.nanmax(val[es[row]]))
                self._theorem1(v, es[row], np.where(zero[es[row]], 0.0, got), ratios[row])
            mag = np.where(np.isnan(val), np.nan, np.exp(val))
            mag[zero] = 0.0
        lone = fold[np.isnan(mag[fold])]
        mag[lone] = 1.0                      # folds without interior vertices: rho = t
        mag[np.isnan(mag)] = 0.0
        for c in np.unique(comp[fold]):
            sel = fold[comp[fold] == c]
            top = mag[sel].max()
            if top > 0:
                mag[sel] /= top
        return mag

    def _theorem1(self, v: int, edges: NDArray[np.int64], mag: NDArray[np.float64],
                  ratio: NDArray[np.float64]) -> None:
        got = mag / max(float(np.nanmax(mag)), 1e-300)
        want = ratio / max(float(ratio.max()), 1e-300)
        raise NotAdmissible(
            f"no intermediate folded state exists (Theorem 1): Eq. 2 propagated from the "
            f"other vertices gives fold-rate ratios {np.round(got, 6).tolist()} on edges "
            f"{edges.tolist()} but vertex {int(v)} needs {np.round(want, 6).tolist()}; "
            "perturb the pattern with the design solver to restore rigid-foldability",
            ids=[int(v)], kind="vertices")

    def _from_state(self, tan_ref: NDArray[np.float64], signs: NDArray[np.float64],
                    comp: NDArray[np.int64]) -> tuple[NDArray[np.float64], float]:
        """k_e from a semi-folded reference (Eq. 3 read backwards)."""
        fold = self._fold
        k = np.zeros(self.mesh.n_edges)
        t_ref = 0.0
        infinite = fold[~np.isfinite(tan_ref[fold]) | (tan_ref[fold] > 1e12)]
        if infinite.size:
            raise NotAdmissible(
                f"edges {format_ids(infinite.tolist())} are flat-folded in a semi-folded "
                "reference state; the state is not an intermediate state of Eq. 3",
                ids=infinite.tolist(), kind="edges")
        for c in np.unique(comp[fold]):
            sel = fold[comp[fold] == c]
            top = tan_ref[sel].max()
            if top <= 0:
                k[sel] = signs[sel] * 1.0
                continue
            k[sel] = signs[sel] * tan_ref[sel] / top
            t_ref = max(t_ref, 2 * np.arctan(top))
        return k, t_ref

    def _check_reference(self, vs: NDArray[np.int64], es: NDArray[np.int64],
                         ratios: NDArray[np.float64], k: NDArray[np.float64]) -> None:
        """The measured angles of a 3D reference must obey Eq. 2 / Eq. 5 at every vertex."""
        if len(vs) == 0:
            return
        got = np.abs(k[es])
        gmax = got.max(1, keepdims=True)
        rmax = ratios.max(1, keepdims=True)
        res = np.abs(got * rmax - ratios * gmax).max(1) / np.maximum(gmax[:, 0] * rmax[:, 0],
                                                                     1e-300)
        self.reference_relation_residuals = res
        bad = vs[res > max(1e-4, self.rtol)]
        if bad.size:
            i = int(np.argmax(res))
            raise NotAdmissible(
                f"the reference state is not a valid intermediate state: the fold angles at "
                f"vertices {format_ids(bad.tolist())} break the vertex relation of Eq. 2/5 "
                f"(worst {res[i]:.2e} at vertex {int(vs[i])}); project it with the design "
                "solver first", ids=bad.tolist(), kind="vertices")

    # ------------------------------------------------------------------ angles
    def measured_angles(self, t: float) -> NDArray[np.float64]:
        """(m,) measured angles ρ̃ (complementary for CFLs) at ``t`` (Eq. 3)."""
        t = check_t(t)
        return 2.0 * np.arctan2(self.rates * np.sin(t / 2), np.cos(t / 2))

    def fold_angles(self, t: float) -> NDArray[np.float64]:
        """(m,) signed fold angles at ``t`` (valley positive, radians).

        FL edges fold from 0 (t = 0) to ±π (t = π); CFL edges from ±π to 0. Edges that do
        not fold keep their reference angle; unjoined edges are 0.
        """
        mt = self.measured_angles(t)
        sg = np.sign(self.rates)
        sg = np.where(sg == 0, np.where(self.reference_measured >= 0, 1.0, -1.0), sg)
        rho = np.where(self._cfl, sg * np.pi - mt, mt)
        fixed = np.ones(self.mesh.n_edges, dtype=bool)
        fixed[self._fold] = False
        return np.where(fixed, self.reference_angles, rho)

    # ------------------------------------------------------------------ transforms
    def _tree(self) -> None:
        from fabkit.origami.positions import FacetTree  # (positions imports this module)
        tree = FacetTree(self.mesh, self._root)
        self._facets = tree
        self._parent, self._via, self._owner = tree.parent, tree.via, tree.owner
        adj = self.mesh.face_adjacency
        in_tree = np.zeros(self.mesh.n_edges, dtype=bool)
        in_tree[tree.via[tree.via >= 0]] = True
        self._nontree = adj[~in_tree[adj[:, 2]], 2].astype(np.int64)

    def _hinge(self, frm: NDArray[np.int64], edges: NDArray[np.int64],
               delta: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Relative transforms (R, p) taking facet ``frm`` to its neighbour across ``edges``."""
        from fabkit.origami.positions import hinge_transforms
        return hinge_transforms(self.mesh, frm, edges, delta)

    def facet_transforms(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Rigid transform of every facet at ``t``: ``x ↦ R[f] x + p[f]`` on reference coords.

        Returns
        -------
        R : (f, 3, 3) float64
        p : (f, 3) float64
        """
        return self._facets.transforms(self.fold_angles(t) - self.reference_angles)

    def fold(self, t: float) -> NDArray[np.float64]:
        """(n, 3) vertex positions at ``t`` (model units).

        ``t = 0`` is the developed state, ``t = π`` the flat-folded one. Each vertex is
        placed by the first facet that holds it in breadth-first order from the root.
        """
        R, p = self.facet_transforms(t)
        x = self.mesh.vertices_coords
        o = self._owner
        out = np.einsum("kij,kj->ki", R[o], x) + p[o]
        out[o < 0] = x[o < 0]
        if tol.strict:
            # invariant of Eq. 3: every vertex fan closes all along the motion (a hole
            # loop that opens is the data's business and is only reported by closure())
            rep = self.closure(t, vertices_only=True)
            lim = max(1e-7, getattr(self, "rtol", 1e-7))
            bad = rep.vertices[rep.vertex_residuals > lim]
            if bad.size:
                raise GeometryError(
                    f"strict check: at t={t} the facet fans around vertices "
                    f"{format_ids(bad.tolist())} do not close (Eq. 10)",
                    ids=bad.tolist(), kind="vertices")
        out.flags.writeable = False
        return out

    def facets(self, t: float) -> list[NDArray[np.float64]]:
        """Corner positions of every facet at ``t`` (each facet moved by its own transform)."""
        R, p = self.facet_transforms(t)
        x = self.mesh.vertices_coords
        return [x[f] @ R[i].T + p[i] for i, f in enumerate(self.mesh.faces_vertices)]

    # ------------------------------------------------------------------ closure
    def _pair_edges(self, a: NDArray[np.int64], b: NDArray[np.int64]) -> NDArray[np.int64]:
        """Hinge edge between facets ``a[i]`` and ``b[i]`` (-1 if they do not share one)."""
        if not hasattr(self, "_pair_matrix"):
            adj = self.mesh.face_adjacency
            nf = self.mesh.n_faces
            self._pair_matrix = coo_matrix(
                (np.r_[adj[:, 2], adj[:, 2]] + 1, (np.r_[adj[:, 0], adj[:, 1]],
                                                   np.r_[adj[:, 1], adj[:, 0]])),
                shape=(nf, nf)).tocsr()
        return np.asarray(self._pair_matrix[a, b]).ravel().astype(np.int64) - 1

    def _loop_residual(self, faces: NDArray[np.int64], delta: NDArray[np.float64]) -> float:
        seq = np.r_[faces, faces[:1]]
        e = self._pair_edges(seq[:-1], seq[1:])
        if np.any(e < 0):
            return float("nan")
        Rh, ph = self._hinge(seq[:-1], e, delta[e])
        R = np.eye(3)
        p = np.zeros(3)
        for k in range(len(e)):
            p = R @ ph[k] + p
            R = R @ Rh[k]
        return float(np.linalg.norm(R - np.eye(3)) + np.linalg.norm(p) / self.mesh.diagonal)

    def closure(self, t: float, vertices_only: bool = False) -> ClosureReport:
        """Residuals of Eq. 10 around every interior vertex, non-tree hinge and boundary loop.

        ``vertices_only`` skips the hinges and the boundary loops (faster).
        """
        rho = self.fold_angles(t)
        delta = rho - self.reference_angles
        mesh = self.mesh
        x = mesh.vertices_coords
        stars = [s for s in mesh.vertex_stars if s.closed]
        vids = np.asarray([s.vertex for s in stars], dtype=np.int64)
        vres = np.zeros(len(stars))
        # vectorised over stars of equal degree: rotations about axes through the vertex
        by_deg: dict[int, list[int]] = {}
        for i, s in enumerate(stars):
            by_deg.setdefault(s.degree, []).append(i)
        ef = mesh.edges_faces
        for deg, idx in by_deg.items():
            E = np.asarray([stars[i].edges for i in idx])          # (k, deg)
            F = np.asarray([stars[i].faces for i in idx])
            V = vids[idx]
            Rt = np.tile(np.eye(3), (len(idx), 1, 1))
            for j in range(deg):
                # from face F[:, j-1] to F[:, j] across edge E[:, j]
                frm = F[:, (j - 1) % deg]
                e = E[:, j]
                ev = mesh.edges_vertices[e]
                d = x[ev[:, 1]] - x[ev[:, 0]]
                d /= np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
                side = np.where(ef[e, 0] == frm, -1.0, 1.0)
                Rt = np.matmul(Rt, rotation_matrices(d, side * delta[e]))
            vres[idx] = np.linalg.norm(Rt - np.eye(3), axis=(1, 2))
            del V
        if vertices_only:
            return ClosureReport(check_t(t), vids, vres, np.zeros(0, np.int64), np.zeros(0), (),
                                 np.zeros(0))
        # non-tree hinges: the facet transform through the tree vs. through the hinge
        R, p = self.facet_transforms(t)
        nt = self._nontree
        if nt.size:
            f0, f1 = ef[nt, 0], ef[nt, 1]
            Rh, ph = self._hinge(f0, nt, delta[nt])
            R1 = np.matmul(R[f0], Rh)
            p1 = np.einsum("kij,kj->ki", R[f0], ph) + p[f0]
            # compare the two transforms on the facet's own vertices
            hres = np.linalg.norm(R1 - R[f1], axis=(1, 2)) + np.linalg.norm(
                (p1 - p[f1]) + np.einsum("kij,kj->ki", R1 - R[f1], x[mesh.edges_vertices[nt, 0]]),
                axis=1) / mesh.diagonal
        else:
            hres = np.zeros(0)
        loops = boundary_strips(mesh)
        lres = np.asarray([self._loop_residual(lp, delta) for lp in loops]).reshape(-1)
        return ClosureReport(check_t(t), vids, vres, nt, hres, loops, lres)


class _OneStar:
    """A view of one degree-4 star of a mesh, for :func:`vertex_ratios`."""

    def __init__(self, mesh: CreaseMesh, row: int) -> None:
        vs, es, fs = mesh.stars4
        self.stars4 = (vs[row:row + 1], es[row:row + 1], fs[row:row + 1])
        self.sectors4 = mesh.sectors4[row:row + 1]
        self.edges_assignment = np.full(mesh.n_edges, "U")
        self.edges_kind = mesh.edges_kind


def _edge_components(m: int, es: NDArray[np.int64], fold: NDArray[np.int64]) -> NDArray[np.int64]:
    """Connected sets of fold edges linked through degree-4 vertices."""
    es = np.asarray(es, dtype=np.int64).reshape(-1, 4)
    rows = np.repeat(es[:, 0], 3)
    cols = es[:, 1:].ravel()
    g = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(m, m))
    _, lab = connected_components(g, directed=False)
    out = np.full(m, -1, dtype=np.int64)
    out[fold] = lab[fold]
    return out


def boundary_strips(mesh: CreaseMesh) -> tuple[NDArray[np.int64], ...]:
    """Closed facet strips along every boundary loop (the loops around holes of a cylinder).

    Walking a boundary loop with the facets on the left, the strip collects the facet
    fan of each boundary vertex; consecutive facets share an edge.
    """
    stars = mesh.vertex_stars
    ev = mesh.edges_vertices
    nxt: dict[int, int] = {}
    for s in stars:
        if s.closed or s.degree == 0 or s.faces.size == 0:
            continue
        e0 = int(s.edges[0])
        a, b = int(ev[e0, 0]), int(ev[e0, 1])
        nxt[s.vertex] = b if a == s.vertex else a
    seen: set[int] = set()
    out: list[NDArray[np.int64]] = []
    for v0 in sorted(nxt):
        if v0 in seen:
            continue
        loop = []
        v = v0
        while v not in seen and v in nxt:
            seen.add(v)
            loop.append(v)
            v = nxt[v]
        if v != v0 or len(loop) < 3:
            continue
        strip: list[int] = []
        for v in loop:
            fan = [int(f) for f in stars[v].faces if f >= 0][::-1]
            for f in fan:
                if not strip or strip[-1] != f:
                    strip.append(f)
        while len(strip) > 1 and strip[-1] == strip[0]:
            strip.pop()
        out.append(np.asarray(strip, dtype=np.int64))
    return tuple(out)
