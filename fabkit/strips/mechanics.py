"""Strain and stress in bent and twisted strip panels (paper 1, §4).

A straight strip of width ``d`` forced onto a surface follows its central
geodesic, which is only bent; its edges, at ``d/2`` from it, are also stretched
because every ruled panel surface is a saddle. With the radius of Gaussian
curvature ``ρ = 1/√|K|`` of the *panel* surface the edge strain is

    ε = ½ (d / 2ρ)² + …

and the rough estimate ``σ = E ε ≤ σ_max`` gives ``d/2ρ ≤ C`` with the material
constant ``C = √(2 σ_max / E)``: the admissible width is ``d_max = 2 ρ_min C``.
For a panel of thickness ``h`` the bending stress of the central geodesic of
curvature ``κ`` is ``σ = E κ h / 2`` and the torsional shear ``τ = h G θ`` with
the rate of twist ``θ ≤ √|K|`` (equality when the geodesic is an asymptotic
direction of the panel; do Carmo 1976).

The twist is the geodesic torsion ``τ_g`` of the central curve, and by Euler's
formula ``τ_g² = −K + κ_n (2H − κ_n)``. For a binormal panel (rulings orthogonal to
the geodesic, hence asymptotic) this is exactly ``−K``, so the paper's bound is
reached; for a tangent-developable panel K = 0 but ``τ_g`` is that of the design
surface along the curve, in general not zero. Hence, when a Strip is given, θ is
measured (:func:`strip_mechanics`); the bound ``√|K|max`` stands in only when
nothing but numbers is known (``PanelCheck.torsion_bound``).

The paper leaves the combination of the three stresses as "a standard matter";
here the normal stresses add (the stretched edge is also the outer fibre of the
bend) and normal and shear stress interact quadratically,
``(σ/σ_max)² + (τ/τ_max)² ≤ 1`` — von Mises for isotropic metals and polymers
(``τ_max = σ_max/√3``) and the Norris-type criterion for wood with its own shear
strength.

Units: stresses and moduli in N/mm² (MPa); lengths in any one unit (the
quantities used are ratios: ``d/ρ``, ``κ h``, ``h θ``), ``K`` in 1/length².

Examples
--------
>>> round(get_material("steel").C, 3), round(get_material("wood").C, 3)
(0.05, 0.111)
>>> round(float(admissible_width(7.07, "steel")), 2)
0.71
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fabkit._util.arrays import frozen as _ro
from fabkit.errors import InvalidInput, format_ids

__all__ = [
    "MATERIALS",
    "AdmissibilityRow",
    "AdmissibilityTable",
    "Material",
    "PanelCheck",
    "StripMechanics",
    "admissibility_table",
    "admissible_width",
    "bending_stress",
    "check_panel",
    "get_material",
    "materials_text",
    "rho_from_gaussian",
    "shear_stress",
    "strain",
    "strip_mechanics",
    "width_for",
]


# ---------------------------------------------------------------------- materials
def _positive(value: Any, name: str, unit: str = "", allow_zero: bool = False,
              allow_inf: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be a number, got {value!r}") from None
    ok = (v >= 0 if allow_zero else v > 0) and (math.isfinite(v) or (allow_inf and v > 0))
    if not ok:
        rel = ">= 0" if allow_zero else "> 0"
        u = f" {unit}" if unit else ""
        raise InvalidInput(f"{name} must be {rel}{u}, got {value!r}")
    return v


@dataclass(frozen=True)
class Material:
    """A sheet material for bent panels.

    Parameters
    ----------
    name : str
    E : float
        Young's modulus (N/mm²); for wood and plywood along the face grain.
    sigma_max : float
        Maximum admissible normal stress (N/mm²) — a sample value as in the paper;
        what it stands for is in ``basis``. Apply a safety factor (``safety=`` of
        :func:`width_for`, or a reduced ``sigma_max``) for design.
    G : float
        Shear modulus (N/mm²) for torsion of the panel.
    tau_max : float, optional
        Maximum admissible shear stress (N/mm²); default ``sigma_max/√3`` (von Mises).
    basis : str
        What ``sigma_max`` is (yield strength, bending strength, long-term limit).
    source : str
        Where the numbers come from.
    """

    name: str
    E: float
    sigma_max: float
    G: float
    tau_max: float | None = None
    basis: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        for attr in ("E", "sigma_max", "G"):
            _positive(getattr(self, attr), f"material {self.name!r}: {attr}", "N/mm²")
        if self.tau_max is None:
            object.__setattr__(self, "tau_max", self.sigma_max / math.sqrt(3.0))
        else:
            _positive(self.tau_max, f"material {self.name!r}: tau_max", "N/mm²")

    @property
    def C(self) -> float:
        """Material constant ``C = √(2 σ_max / E)`` (dimensionless): ``d/2ρ ≤ C``."""
        return math.sqrt(2.0 * self.sigma_max / self.E)

    @property
    def shear_limit(self) -> float:
        """``tau_max`` as a float (N/mm²)."""
        return float(self.tau_max)  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "E": self.E, "sigma_max": self.sigma_max, "G": self.G,
                "tau_max": self.shear_limit, "C": self.C, "basis": self.basis,
                "source": self.source}


_PAPER = ("Pottmann et al., 'Tiling freeform shapes with straight panels', §4 table "
          "(sample values)")

#: The materials table: the paper's two sample materials plus common cut sheet stock.
MATERIALS: dict[str, Material] = {m.name: m for m in [
    Material("steel", 200_000, 250, 77_000, basis="yield strength (sample value)",
             source=_PAPER + "; G = E/2(1+ν) with ν = 0.3"),
    Material("wood", 13_000, 80, 810, tau_max=4.0,
             basis="bending strength along the grain (sample value)",
             source=_PAPER + "; G = E/16 and shear strength 4.0 N/mm² as for "
                             "EN 338 softwood C24"),
    Material("plywood_birch", 10_000, 40, 620, tau_max=9.5,
             basis="characteristic bending strength along the face grain, thin panels",
             source="Handbook of Finnish Plywood (Finnish Forest Industries Federation, "
                    "2002), birch plywood, §3.1"),
    Material("aluminium_5754", 70_000, 130, 27_000,
             basis="0.2% proof strength, temper H22 (minimum)",
             source="EN 485-2 (EN AW-5754 H22); E, G from EN 1999-1-1 §3.2.5"),
    Material("aluminium_6061", 70_000, 240, 27_000,
             basis="0.2% proof strength, temper T6 (minimum)",
             source="EN 485-2 (EN AW-6061 T6); E, G from EN 1999-1-1 §3.2.5"),
    Material("stainless_304", 200_000, 230, 76_900,
             basis="0.2% proof strength, cold-rolled strip 1.4301 (minimum)",
             source="EN 10088-2 (1.4301, C); E, G from EN 1993-1-4 §2.1"),
    Material("acrylic", 3_300, 5.0, 1_200,
             basis="long-term cold-bending limit: minimum radius 330·h gives ε = 1/660 "
                   "at the surface, σ = E/660 (higher stress crazes the sheet)",
             source="ACRYLITE cast/extruded sheet: minimum cold-bending radius 330 × "
                    "thickness; E from PLEXIGLAS GS data sheet; G = E/2(1+ν), ν = 0.37"),
    Material("mdf", 2_500, 22, 1_000,
             basis="bending strength, MDF for general dry use, 9–12 mm (minimum)",
             source="EN 622-5 (MDF); G = E/2(1+ν) with ν = 0.25 (estimate)"),
    Material("polycarbonate", 2_350, 11.5, 840,
             basis="long-term cold-bending limit: minimum radius 100·h gives ε = 1/200, "
                   "σ = E/200",
             source="Makrolon / Lexan solid sheet guidance: minimum cold-bending radius "
                    "100 × thickness; E from Makrolon GP data sheet; ν = 0.4"),
]}

_ALIASES = {
    "aluminum_5754": "aluminium_5754", "al5754": "aluminium_5754", "5754": "aluminium_5754",
    "aluminum_6061": "aluminium_6061", "al6061": "aluminium_6061", "6061": "aluminium_6061",
    "stainless": "stainless_304", "ss304": "stainless_304", "304": "stainless_304",
    "pmma": "acrylic", "plexiglas": "acrylic", "pc": "polycarbonate",
    "plywood": "plywood_birch", "birch_plywood": "plywood_birch",
}


def get_material(name: str | Material) -> Material:
    """The material of that name (case-insensitive; ``-`` and spaces read as ``_``).

    Raises
    ------
    InvalidInput
        Unknown name; the message lists the known ones.
    """
    if isinstance(name, Material):
        return name
    if not isinstance(name, str):
        raise InvalidInput(f"material must be a name or a Material, got {name!r}")
    key = name.strip().lower().replace("-", "_").replace(" ", "_")
    key = _ALIASES.get(key, key)
    if key not in MATERIALS:
        raise InvalidInput(f"unknown material {name!r}; known materials: "
                           f"{', '.join(MATERIALS)} (or pass a Material(...))")
    return MATERIALS[key]


def materials_text(width: int = 160) -> str:
    """The materials table (E, σ_max, G, τ_max, C, what σ_max is, source) as rich text."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    t = Table(title="Materials (stresses and moduli in N/mm²)")
    for col in ("material", "E", "σ_max", "G", "τ_max", "C", "σ_max is", "source"):
        t.add_column(col, justify="right" if col in ("E", "σ_max", "G", "τ_max", "C")
                     else "left")
    for m in MATERIALS.values():
        t.add_row(m.name, f"{m.E:g}", f"{m.sigma_max:g}", f"{m.G:g}", f"{m.shear_limit:.3g}",
                  f"{m.C:.3g}", escape(m.basis), escape(m.source))
    buf = io.StringIO()
    Console(file=buf, width=width, color_system=None, force_terminal=False).print(t)
    return buf.getvalue()


# ---------------------------------------------------------------------- checks
def _array(value: ArrayLike, name: str, allow_zero: bool,
           allow_inf: bool = False) -> NDArray[np.float64]:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be a number or an array of numbers, "
                           f"got {value!r}") from None
    ok = (a >= 0) if allow_zero else (a > 0)
    ok &= np.isfinite(a) | (allow_inf & (a > 0))
    if not np.all(ok):
        bad = np.nonzero(~np.atleast_1d(ok))[0]
        rel = ">= 0" if allow_zero else "> 0"
        where = f" (entries {format_ids(bad.tolist())})" if a.ndim else ""
        raise InvalidInput(f"{name} must be {rel}, got {float(np.atleast_1d(a)[bad[0]])!r}"
                           f"{where}", ids=bad.tolist())
    return a


def rho_from_gaussian(abs_gaussian: ArrayLike) -> NDArray[np.float64]:
    """Radius of Gaussian curvature ``ρ = 1/√|K|`` (length; ``inf`` where K = 0)."""
    k = np.abs(np.asarray(abs_gaussian, dtype=np.float64))
    if not np.all(np.isfinite(k)):
        raise InvalidInput("Gaussian curvature must be finite, got NaN or inf")
    with np.errstate(divide="ignore"):
        return 1.0 / np.sqrt(k)


def strain(width: ArrayLike, rho: ArrayLike) -> NDArray[np.float64]:
    """Edge strain ``ε = ½ (d / 2ρ)²`` of a strip of width ``d`` (paper 1, §4).

    Parameters
    ----------
    width : float or (k,) float
        Panel width ``d`` (> 0, length).
    rho : float or (k,) float
        Radius of Gaussian curvature of the panel surface (> 0, length; ``inf`` = flat).
    """
    d = _array(width, "width", allow_zero=False)
    r = _array(rho, "rho", allow_zero=False, allow_inf=True)
    return 0.5 * (d / (2.0 * r)) ** 2


def admissible_width(rho_min: ArrayLike, material: str | Material) -> NDArray[np.float64]:
    """Largest strip width ``d_max = 2 ρ_min C`` (length of ``rho_min``; inf when flat)."""
    m = get_material(material)
    r = _array(rho_min, "rho_min", allow_zero=False, allow_inf=True)
    return 2.0 * r * m.C


def width_for(rho_min: ArrayLike, material: str | Material,
              safety: float = 1.0) -> NDArray[np.float64]:
    """Strip width making every panel admissible: ``2 ρ_min C / safety``.

    ``safety`` ≥ 1 divides the width; the edge stress then stays below
    ``σ_max / safety²``.
    """
    s = _positive(safety, "safety")
    return admissible_width(rho_min, material) / s


def bending_stress(curvature: ArrayLike, thickness: ArrayLike,
                   material: str | Material) -> NDArray[np.float64]:
    """Bending stress ``σ = E κ h / 2`` (N/mm²) of a panel bent to curvature ``κ``."""
    m = get_material(material)
    k = np.abs(np.asarray(curvature, dtype=np.float64))
    if not np.all(np.isfinite(k)):
        raise InvalidInput("curvature must be finite, got NaN or inf")
    h = _array(thickness, "thickness", allow_zero=False)
    return m.E * k * h / 2.0


def shear_stress(torsion: ArrayLike, thickness: ArrayLike,
                 material: str | Material) -> NDArray[np.float64]:
    """Torsional shear stress ``τ = h G θ`` (N/mm²) for a rate of twist ``θ`` (rad/length)."""
    m = get_material(material)
    t = np.abs(np.asarray(torsion, dtype=np.float64))
    if not np.all(np.isfinite(t)):
        raise InvalidInput("torsion must be finite, got NaN or inf")
    h = _array(thickness, "thickness", allow_zero=False)
    return h * m.G * t


# ---------------------------------------------------------------------- strips
@dataclass(frozen=True, eq=False)
class StripMechanics:
    """Per-ruling geometry of a strip panel that the stresses depend on.

    Attributes
    ----------
    gaussian : (k,) float64
        Most negative Gaussian curvature of the panel surface across each ruling.
    curvature : (k,) float64
        Curvature ``κ`` of the central curve (1/length).
    torsion : (k,) float64
        Rate of twist ``θ`` of the panel along its central curve: the geodesic
        torsion ``|dn/ds · (n × T)|`` of the panel surface (rad/length).
    source : str
        ``"surface"`` when κ and θ came from the design surface's shape tensor,
        ``"polyline"`` otherwise.
    width : (k,) float64
        Ruling lengths.
    geodesic_curvature : (k,) float64
        Geodesic curvature ``κ_g`` of the central curve in the panel's tangent plane
        (1/length): zero for a geodesic; a straight strip forced along a curve with
        ``κ_g ≠ 0`` is bent about its strong axis (σ = E κ_g d/2 at its edges), and a
        panel cut to the developed shape is a banana.
    """

    gaussian: NDArray[np.float64]
    curvature: NDArray[np.float64]
    torsion: NDArray[np.float64]
    width: NDArray[np.float64]
    source: str = "polyline"
    geodesic_curvature: NDArray[np.float64] = field(
        default_factory=lambda: np.zeros(0))

    @property
    def abs_gaussian_max(self) -> float:
        return float(np.abs(self.gaussian).max())


def _is_strip(obj: Any) -> bool:
    return all(hasattr(obj, a) for a in ("center", "left", "right"))


def strip_mechanics(strip: Any) -> StripMechanics:
    """Gaussian curvature, bending curvature and twist of a Strip-like panel.

    ``strip`` needs ``center``, ``left``, ``right`` (k, 3) arrays.

    * Gaussian curvature of the panel surface: ``strip.meta['gaussian_extreme']``
      (the extreme across each ruling) or ``strip.meta['gaussian']`` (per ruling)
      when present, else the strip's own ``gaussian_extreme()``, else computed here
      from the ruled surface ``x(s, u) = c(s) + u g(s)``:
      ``K = −det(c′, g, g′)² / |x_s × g|⁴``, at its extreme on each ruling segment
      (where ``|x_s × g|²``, a quadratic in ``u``, is smallest).
    * Curvature ``κ`` and twist ``θ`` of the central geodesic. When the strip
      carries its guiding ``curve`` (face ids + barycentrics, one point per ruling)
      and design ``surface``, they come from the surface's shape tensor ``S``
      (:mod:`fabkit.geometry.curvature`): the panels of both methods are tangent to the
      surface along the curve, so ``κ = |Tᵀ S T|`` (a geodesic's curvature is its
      normal curvature) and ``θ = |Tᵀ S (n × T)|`` (its geodesic torsion). Otherwise
      from the polyline: ``κ`` = turning angle / Voronoi length at each point (robust
      to the uneven spacing of traced geodesics), ``θ`` = rate of turn of the panel
      normal about the tangent.

    Consecutive repeated centre points are skipped (they get their neighbour's values).
    """
    c = np.asarray(strip.center, dtype=np.float64).reshape(-1, 3)
    left = np.asarray(strip.left, dtype=np.float64).reshape(-1, 3)
    right = np.asarray(strip.right, dtype=np.float64).reshape(-1, 3)
    sid = getattr(strip, "id", "?")
    k = len(c)
    width = np.linalg.norm(right - left, axis=1)
    if k >= 1 and np.any(width <= 0):
        raise InvalidInput(f"strip {sid}: width must be > 0 on every ruling, got 0 at "
                           f"{format_ids(np.nonzero(width <= 0)[0].tolist())}",
                           ids=[sid], kind="panels")
    seg = np.linalg.norm(np.diff(c, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 0]) if k else np.zeros(0, bool)
    if int(keep.sum()) < 3:
        raise InvalidInput(f"strip {sid}: mechanics needs at least 3 rulings with distinct "
                           f"centre points, got {int(keep.sum())}", ids=[sid], kind="panels")
    back = np.cumsum(keep) - 1                     # ruling -> index among the kept ones
    gauss_k, kappa_k, theta_k = _ruled_panel(c[keep], left[keep], right[keep])
    kappa, theta = kappa_k[back], theta_k[back]
    tensor = _curve_from_surface(strip, c)
    source = "polyline"
    if tensor is not None:
        (kappa, theta), source = tensor, "surface"
    meta = getattr(strip, "meta", None) or {}
    if "gaussian_extreme" in meta:
        gauss = np.asarray(meta["gaussian_extreme"], dtype=np.float64).reshape(-1)
    elif "gaussian" in meta:
        gauss = np.asarray(meta["gaussian"], dtype=np.float64).reshape(-1)
    elif callable(getattr(strip, "gaussian_extreme", None)):
        gauss = np.asarray(strip.gaussian_extreme(), dtype=np.float64).reshape(-1)
    else:
        gauss = gauss_k[back]
    if not np.all(np.isfinite(gauss)):
        raise InvalidInput(f"strip {sid}: Gaussian curvature holds NaN or inf",
                           ids=[sid], kind="panels")
    kg = _geodesic_curvature(strip, c[keep], (right - left)[keep])[back]
    return StripMechanics(_ro(gauss), _ro(kappa), _ro(theta), _ro(width), source, _ro(kg))


def _geodesic_curvature(strip: Any, c: NDArray[np.float64],
                        across: NDArray[np.float64]) -> NDArray[np.float64]:
    """|κ_g| of the centre polyline ``c`` (k, 3), averaged over the panel's length scale.

    On the panel's design surface (``strip.surface``) this is the discrete geodesic
    curvature of Polthier & Schmies (1998): the signed turning angle ``ψ_i`` of the
    polyline at each sample *in the developed face strip* — the segment after the
    sample is unfolded into the plane of the face before it (the rotation taking the
    one face normal to the other, about their common edge) — which is zero at every
    edge crossing of a straightest geodesic by construction, and converges to the
    smooth κ_g for a curve sampled on the surface. The turning density is then
    averaged with a Gaussian kernel of standard deviation ``h`` =
    max(1.5 mean mesh edges, half the panel width): ``κ_g(s) = Σ w ψ / Σ w ℓ`` (``ℓ``
    the Voronoi lengths), the mean geodesic curvature over a piece of the strip as long
    as it is wide — what bends the panel about its strong axis; wiggles of the centre
    line shorter than that (an edge-scale zigzag of a located curve) are not.

    Without a surface, the centre line is smoothed by local-quadratic regression
    (:func:`fabkit.strips.smoothing.local_quadratic`, 2 median spacings) and
    ``κ_g = |c″ · b| / |c′|²`` with ``b`` the ruling direction made orthogonal to the
    tangent (within a kernel of the ends, the nearest interior value).
    """
    seg = np.linalg.norm(np.diff(c, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    surf = getattr(strip, "surface", None)
    edge = float(getattr(surf, "mean_edge_length", 0.0) or 0.0)
    width = float(np.median(np.linalg.norm(across, axis=1))) if len(across) else 0.0
    if surf is not None and edge > 0 and hasattr(surf, "locate") and len(c) >= 3:
        h = max(1.5 * edge, 0.5 * width, 0.5 * float(np.median(seg)))
        return _developed_turning(surf, c, across, s, h)
    from fabkit.strips.smoothing import local_quadratic
    h = max(2.0 * float(np.median(seg)), 1e-300)
    _, d1, d2 = local_quadratic(s, c, h)
    speed = np.linalg.norm(d1, axis=1)
    t = d1 / np.where(speed > 0, speed, 1.0)[:, None]
    b = across - np.einsum("ij,ij->i", across, t)[:, None] * t
    nb = np.linalg.norm(b, axis=1)
    b = b / np.where(nb > 0, nb, 1.0)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        kg = np.nan_to_num(np.abs(np.einsum("ij,ij->i", d2, b))
                           / np.where(speed > 0, speed ** 2, np.inf))
    # within one kernel width of an end the regression is one-sided and its second
    # derivative is extrapolation: those samples take the nearest interior value (a piece
    # shorter than two kernels, its median)
    inner = (s >= s[0] + h) & (s <= s[-1] - h)
    if inner.any():
        kg = np.interp(s, s[inner], kg[inner])
    elif kg.size:
        kg = np.full_like(kg, float(np.median(kg)))
    return kg


def _developed_turning(surf: Any, c: NDArray[np.float64], across: NDArray[np.float64],
                       s: NDArray[np.float64], h: float) -> NDArray[np.float64]:
    """Kernel-averaged |Σ w ψ| / Σ w ℓ of the polyline ``c`` developed along its faces.

    Each segment runs in the face its midpoint lies on; at a sample the segment after it
    is unfolded into the plane of the face before it by the rotation taking the one face
    normal to the other (for two faces with a common edge this is the unfolding about
    that edge, exact; a traced straightest geodesic turns by 0). A located curve whose
    samples are not at edge crossings turns between the planes of its segments' faces
    (within 1 % of cot θ / R for a latitude circle of a jittered sphere). This is not
    :func:`fabkit.geometry.curve_ops.turning_angles`, which takes the curve's own face
    per sample and, for such curves, falls back to the smooth tangent plane (measured
    0.3× the latitude circle's κ_g).
    """
    seg = c[1:] - c[:-1]
    ln = np.linalg.norm(seg, axis=1)
    e = seg / np.where(ln > 0, ln, 1.0)[:, None]
    fn = np.asarray(surf.face_normals)[np.asarray(surf.locate(0.5 * (c[1:] + c[:-1])).faces)]
    # the panel's side of the surface (rulings are T × N: N = across × T)
    up = np.cross(across[:-1], e)
    fn = np.where((np.einsum("ij,ij->i", fn, up) < 0)[:, None], -fn, fn)
    na, nb = fn[:-1], fn[1:]                     # faces before and after each inner sample
    ea, eb = e[:-1], e[1:]
    # unfold e_b into the plane of face a: the rotation taking n_b to n_a (Rodrigues)
    axis = np.cross(nb, na)
    sin = np.linalg.norm(axis, axis=1)
    cos = np.clip(np.einsum("ij,ij->i", nb, na), -1.0, 1.0)
    k = axis / np.where(sin > 0, sin, 1.0)[:, None]
    eb_a = (eb * cos[:, None] + np.cross(k, eb) * sin[:, None]
            + k * (np.einsum("ij,ij->i", k, eb) * (1.0 - cos))[:, None])
    eb_a -= np.einsum("ij,ij->i", eb_a, na)[:, None] * na   # in the plane of face a
    ea_a = ea - np.einsum("ij,ij->i", ea, na)[:, None] * na
    psi = np.arctan2(np.einsum("ij,ij->i", na, np.cross(ea_a, eb_a)),
                     np.einsum("ij,ij->i", ea_a, eb_a))
    turn = np.concatenate([[0.0], psi, [0.0]])                  # (k,): none at the ends
    # the half segments beyond the first and last inner samples carry no turning
    # (counting them would bias the ends low)
    vor = np.concatenate([[0.0], 0.5 * (ln[:-1] + ln[1:]), [0.0]])
    kg = np.empty(len(s))
    for i in range(0, len(s), 512):  # rows in blocks: (512, k) kernels, bounded memory
        w = np.exp(-0.5 * ((s[None, :] - s[i:i + 512, None]) / h) ** 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            kg[i:i + 512] = np.abs(w @ turn) / (w @ vor)
    return np.nan_to_num(kg)


def _ruled_panel(c: NDArray[np.float64], left: NDArray[np.float64],
                 right: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """Per ruling: extreme K of the ruled panel, polyline κ and twist θ of its centre."""
    seg = np.linalg.norm(np.diff(c, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    d = right - left
    width = np.linalg.norm(d, axis=1)
    g = d / width[:, None]
    dc = np.gradient(c, s, axis=0, edge_order=2)
    dg = np.gradient(g, s, axis=0, edge_order=2)
    tang = dc / np.linalg.norm(dc, axis=1, keepdims=True)
    # κ: turning angle at each polyline point over its Voronoi length (ends: neighbours)
    e = np.diff(c, axis=0) / seg[:, None]
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", e[:-1], e[1:]), -1.0, 1.0))
    kin = turn / (0.5 * (seg[:-1] + seg[1:]))
    kappa = np.concatenate([[kin[0]], kin, [kin[-1]]])
    # θ: geodesic torsion of the panel along the centre, −dn/ds · (n × T)
    n = np.cross(dc, g)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    dn = np.gradient(n, s, axis=0, edge_order=2)
    theta = np.abs(np.einsum("ij,ij->i", dn, np.cross(n, tang)))
    # K of the ruled surface, extreme across each ruling segment
    u_c = np.einsum("ij,ij->i", c - left, g)       # where c sits on its ruling, from left
    det = np.einsum("ij,ij->i", dc, np.cross(g, dg))
    a = np.cross(dc, g)                            # x_s × g at u = 0 (u measured from c)
    b = np.cross(dg, g)
    bb = np.einsum("ij,ij->i", b, b)
    ab = np.einsum("ij,ij->i", a, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(bb > 0, -ab / bb, 0.0)
    u = np.clip(u, -u_c, width - u_c)
    x = a + u[:, None] * b
    q = np.einsum("ij,ij->i", x, x)
    gauss = np.where(q > 0, -(det ** 2) / np.where(q > 0, q * q, 1.0), 0.0)
    return gauss, kappa, theta


def _curve_from_surface(strip: Any, c: NDArray[np.float64]) -> tuple[NDArray[np.float64],
                                                                   NDArray[np.float64]] | None:
    """κ and θ of the guiding curve from the design surface's shape tensor, if available."""
    surf, cu = getattr(strip, "surface", None), getattr(strip, "curve", None)
    if surf is None or cu is None or not hasattr(surf, "curvature"):
        return None
    try:
        pts = np.asarray(cu.points, dtype=np.float64)
        faces, bary = np.asarray(cu.faces), np.asarray(cu.barycentric, dtype=np.float64)
        tang = np.asarray(cu.tangents, dtype=np.float64)
    except AttributeError:
        return None
    if len(pts) != len(c) or len(faces) != len(c):
        return None
    scale = float(getattr(surf, "diagonal", 1.0)) or 1.0
    if np.abs(pts - c).max() > 1e-6 * scale:
        return None
    at = surf.curvature().at(faces, bary)
    t = tang - np.einsum("ij,ij->i", tang, at.normals)[:, None] * at.normals
    t /= np.where(np.linalg.norm(t, axis=1, keepdims=True) > 0,
                  np.linalg.norm(t, axis=1, keepdims=True), 1.0)
    u = np.cross(at.normals, t)
    st = np.einsum("kij,kj->ki", at.tensor, t)
    return np.abs(np.einsum("ij,ij->i", t, st)), np.abs(np.einsum("ij,ij->i", u, st))


# ---------------------------------------------------------------------- panel check
@dataclass(frozen=True)
class PanelCheck:
    """Result of :func:`check_panel`; stresses in N/mm², lengths in the input unit.

    Attributes
    ----------
    id : str
    material : str
    width, abs_gaussian_max, rho_min, admissible_width : float
        Actual width ``d``, ``|K|max``, ``ρ_min = 1/√|K|max``, ``2 ρ_min C``.
    strain : float
        Edge strain ``½ (d/2ρ_min)²``.
    tension : float
        ``E ε`` at the edge.
    thickness : float or None
    bending, shear : float or None
        ``E κ h / 2`` and ``h G θ`` (None without a thickness).
    curvature, torsion : float or None
        The ``κ`` and ``θ`` used; ``torsion_bound`` tells whether ``θ = √|K|max`` (the
        upper bound) stood in for a measured twist.
    geodesic_curvature : float
        ``κ_g`` of the centre line (1/length; 0 for a geodesic, or when not known).
    in_plane : float
        In-plane (strong-axis) bending stress at the panel's edges, ``E κ_g d / 2``
        (N/mm²; independent of the thickness).
    utilisation : dict
        ``width`` = d/d_max, ``in_plane`` = E κ_g d/2 / σ_max, ``bending`` = σ/σ_max,
        ``shear`` = τ/τ_max, ``combined`` = √((σ_t+σ_b+σ_ip)²/σ_max² + τ²/τ_max²) (the
        edge fibre is stretched, bent about the weak and about the strong axis at once).
        For a Strip the single stresses are their maxima over the rulings (and
        ``width`` uses the largest width against ``2 ρ_min C``, as the paper's table
        does), while ``combined`` is evaluated per ruling and its maximum taken (at
        ``worst_ruling``).
    failed : tuple of str
        Limits exceeded (beyond ``rtol``): among ``width``, ``bending``, ``shear``,
        ``combined``.
    admissible : bool
        No limit exceeded.
    verdict : str
        ``"yes"``, ``"almost"`` (the largest utilisation is within ``1 + almost``) or
        ``"no"``, as in the paper's table.
    """

    id: str
    material: str
    width: float
    abs_gaussian_max: float
    rho_min: float
    admissible_width: float
    strain: float
    tension: float
    thickness: float | None
    bending: float | None
    shear: float | None
    curvature: float | None
    torsion: float | None
    torsion_bound: bool
    utilisation: dict[str, float] = field(default_factory=dict)
    failed: tuple[str, ...] = ()
    admissible: bool = True
    verdict: str = "yes"
    units: str = ""
    worst_ruling: int | None = None
    geodesic_curvature: float = 0.0
    in_plane: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        def num(x: float | None) -> float | None:
            return None if x is None or math.isinf(x) else float(x)

        return {"id": self.id, "material": self.material, "width": self.width,
                "abs_gaussian_max": self.abs_gaussian_max, "rho_min": num(self.rho_min),
                "admissible_width": num(self.admissible_width), "strain": self.strain,
                "tension": self.tension, "thickness": self.thickness,
                "bending": self.bending, "shear": self.shear, "curvature": self.curvature,
                "torsion": self.torsion, "torsion_bound": self.torsion_bound,
                "utilisation": dict(self.utilisation), "failed": list(self.failed),
                "admissible": self.admissible, "verdict": self.verdict, "units": self.units,
                "worst_ruling": self.worst_ruling,
                "geodesic_curvature": self.geodesic_curvature, "in_plane": self.in_plane}


def _verdict(util: Mapping[str, float], rtol: float, almost: float) -> tuple[tuple[str, ...],
                                                                              str]:
    failed = tuple(k for k, u in util.items() if u > 1.0 + rtol)
    worst = max(util.values()) if util else 0.0
    verdict = "yes" if not failed else ("almost" if worst <= 1.0 + almost else "no")
    return failed, verdict


def check_panel(panel: Any = None, material: str | Material = "wood", *,
                width: float | None = None, abs_gaussian_max: float | None = None,
                thickness: float | None = None, curvature: float | None = None,
                torsion: float | None = None, geodesic_curvature: float | None = None,
                id: str | None = None, units: str = "",
                rtol: float = 0.0, almost: float = 0.15) -> PanelCheck:
    """Check one strip panel against tension (width), bending, shear and combined limits.

    Parameters
    ----------
    panel : Strip-like or mapping, optional
        A Strip (its geometry gives width, ``|K|max``, ``κ`` and ``θ``; see
        :func:`strip_mechanics`) or a mapping with any of the keyword names below.
        Explicit keywords win.
    material : str or Material
    width : float
        Panel width ``d`` (> 0).
    abs_gaussian_max : float
        ``|K|max`` of the panel surface (≥ 0, 1/length²).
    thickness : float, optional
        Panel thickness ``h`` (> 0); without it only the width (tension) is checked.
    curvature : float, optional
        Curvature ``κ`` of the central geodesic (1/length); default 0.
    torsion : float, optional
        Rate of twist ``θ`` (rad/length); default the bound ``√|K|max``.
    geodesic_curvature : float, optional
        ``κ_g`` of the centre line (1/length) for the in-plane bending ``E κ_g d/2``;
        default 0 (a geodesic), measured for a Strip.
    id : str, optional
    units : str
        Length unit for reports.
    rtol : float
        Relative slack before a limit counts as exceeded (0 = strict).
    almost : float
        Utilisation excess up to which the verdict is ``"almost"`` (paper's table).

    Returns
    -------
    PanelCheck

    Raises
    ------
    InvalidInput
        Width ≤ 0, negative thickness, negative ``|K|``, unknown material, missing data.
    """
    m = get_material(material)
    vals: dict[str, Any] = {}
    sm: StripMechanics | None = None
    if panel is not None:
        if _is_strip(panel):
            sm = strip_mechanics(panel)
            vals = {"width": float(sm.width.max()), "abs_gaussian_max": sm.abs_gaussian_max,
                    "curvature": float(sm.curvature.max()),
                    "torsion": float(sm.torsion.max()),
                    "geodesic_curvature": float(sm.geodesic_curvature.max())
                    if len(sm.geodesic_curvature) else 0.0,
                    "id": str(getattr(panel, "id", "P"))}
            surf = getattr(panel, "surface", None)
            if not units and surf is not None:
                units = getattr(surf, "units", "")
        elif isinstance(panel, Mapping):
            vals = dict(panel)
            if "rho_min" in vals and "abs_gaussian_max" not in vals:
                r = _positive(vals.pop("rho_min"), "rho_min", allow_inf=True)
                vals["abs_gaussian_max"] = 0.0 if math.isinf(r) else 1.0 / r ** 2
        else:
            raise InvalidInput(f"panel must be a Strip or a mapping, got {type(panel).__name__}")
    for key, val in (("width", width), ("abs_gaussian_max", abs_gaussian_max),
                     ("thickness", thickness), ("curvature", curvature),
                     ("torsion", torsion), ("geodesic_curvature", geodesic_curvature),
                     ("id", id)):
        if val is not None:
            vals[key] = val
            if key not in ("thickness", "id"):
                sm = None  # an explicit number replaces the strip's per-ruling data
    pid = str(vals.get("id", "P"))
    if "width" not in vals or "abs_gaussian_max" not in vals:
        raise InvalidInput(f"panel {pid}: width and abs_gaussian_max are needed (give a "
                           "Strip, or numbers)", ids=[pid], kind="panels")
    d = _positive(vals["width"], f"width (panel {pid})", units)
    kmax = _positive(vals["abs_gaussian_max"], f"abs_gaussian_max (panel {pid})",
                     f"1/{units}²" if units else "", allow_zero=True)
    _positive(rtol, "rtol", allow_zero=True)
    _positive(almost, "almost", allow_zero=True)
    rho = math.inf if kmax == 0 else 1.0 / math.sqrt(kmax)
    dmax = 2.0 * rho * m.C
    try:
        eps = 0.5 * (d / (2.0 * rho)) ** 2
    except OverflowError:  # a width of ~1e308: the strain is beyond any material
        eps = math.inf
    tension = m.E * eps
    kg = abs(float(vals.get("geodesic_curvature") or 0.0))
    if not math.isfinite(kg):
        raise InvalidInput(f"panel {pid}: geodesic_curvature must be finite, got {kg!r}",
                           ids=[pid], kind="panels")
    in_plane = m.E * kg * d / 2.0
    util = {"width": d / dmax, "in_plane": in_plane / m.sigma_max}
    h = vals.get("thickness")
    bend = shear = kap = theta = None
    bound = False
    worst: int | None = None
    if h is not None:
        h = _positive(h, f"thickness (panel {pid})", units)
        kap = abs(float(vals.get("curvature", 0.0)))
        if "torsion" in vals and vals["torsion"] is not None:
            theta = abs(float(vals["torsion"]))
        else:
            theta, bound = math.sqrt(kmax), True
        if not (math.isfinite(kap) and math.isfinite(theta)):
            raise InvalidInput(f"panel {pid}: curvature and torsion must be finite, got "
                               f"{kap!r}, {theta!r}", ids=[pid], kind="panels")
        bend = m.E * kap * h / 2.0
        shear = h * m.G * theta
        util["bending"] = bend / m.sigma_max
        util["shear"] = shear / m.shear_limit
        util["combined"] = math.hypot((tension + bend + in_plane) / m.sigma_max,
                                      shear / m.shear_limit)
        if sm is not None:
            # per ruling: the stresses combine where they occur, not at their separate maxima
            kr = np.abs(sm.gaussian)
            t_r = m.E * 0.5 * sm.width ** 2 * kr / 4.0          # E·½(d/2ρ)², ρ = 1/√|K|
            b_r = m.E * sm.curvature * h / 2.0
            s_r = h * m.G * sm.torsion
            ip_r = (m.E * sm.geodesic_curvature * sm.width / 2.0
                    if len(sm.geodesic_curvature) == len(sm.width) else 0.0)
            comb = np.hypot((t_r + b_r + ip_r) / m.sigma_max, s_r / m.shear_limit)
            worst = int(np.argmax(comb))
            util["combined"] = float(comb[worst])
    failed, verdict = _verdict(util, rtol, almost)
    return PanelCheck(id=pid, material=m.name, width=d, abs_gaussian_max=kmax, rho_min=rho,
                      admissible_width=dmax, strain=eps, tension=tension, thickness=h,
                      bending=bend, shear=shear, curvature=kap, torsion=theta,
                      torsion_bound=bound, utilisation=util, failed=failed,
                      admissible=not failed, verdict=verdict, units=units,
                      worst_ruling=worst, geodesic_curvature=kg, in_plane=in_plane)


# ---------------------------------------------------------------------- the table
@dataclass(frozen=True)
class AdmissibilityRow:
    """One row of the paper's admissibility table (lengths in the table's unit)."""

    id: str
    material: str
    width: float
    abs_gaussian_max: float
    rho_min: float
    admissible_width: float
    admissible: bool
    verdict: str
    size: float | None = None
    check: PanelCheck | None = None

    def to_dict(self) -> dict[str, Any]:
        inf = math.isinf(self.rho_min)
        return {"id": self.id, "material": self.material, "width": self.width,
                "abs_gaussian_max": self.abs_gaussian_max,
                "rho_min": None if inf else self.rho_min,
                "admissible_width": None if inf else self.admissible_width,
                "admissible": self.admissible, "verdict": self.verdict, "size": self.size,
                "check": self.check.to_dict() if self.check is not None else None}


@dataclass(frozen=True)
class AdmissibilityTable:
    """Strip widths and their admissibility (paper 1, table at the end of §4)."""

    rows: tuple[AdmissibilityRow, ...]
    units: str = ""

    def __len__(self) -> int:
        return len(self.rows)

    @property
    def all_admissible(self) -> bool:
        return all(r.admissible for r in self.rows)

    def to_dict(self) -> dict[str, Any]:
        return {"units": self.units, "all_admissible": self.all_admissible,
                "rows": [r.to_dict() for r in self.rows]}

    def to_text(self, width: int = 160) -> str:
        """The table rendered by rich as plain text."""
        from rich.console import Console
        from rich.markup import escape
        from rich.table import Table

        u = self.units or "length"
        sized = any(r.size is not None for r in self.rows)
        t = Table(title="Strip widths and their admissibility")
        cols = ["panel", "material", f"actual width [{u}]", f"|K|max [1/{u}²]", f"ρmin [{u}]"]
        cols += [f"size [{u}]"] if sized else []
        cols += [f"admissible width [{u}]", "admissible?"]
        for col in cols:
            t.add_column(escape(col), justify="left" if col in ("panel", "material") else "right")
        for r in self.rows:
            rho = "∞" if math.isinf(r.rho_min) else f"{r.rho_min:.3g}"
            dmax = "∞" if math.isinf(r.admissible_width) else f"{r.admissible_width:.2g}"
            cells = [escape(r.id), r.material, f"{r.width:.3g}", f"{r.abs_gaussian_max:.3g}", rho]
            cells += (["" if r.size is None else f"{r.size:.3g}"] if sized else [])
            t.add_row(*cells, dmax, r.verdict)
        buf = io.StringIO()
        Console(file=buf, width=width, color_system=None, force_terminal=False).print(t)
        return buf.getvalue()


def admissibility_table(panels: Iterable[Any] = (), material: str | Material | None = "wood",
                        *, widths: ArrayLike | None = None,
                        abs_gaussian_max: ArrayLike | None = None,
                        ids: Iterable[str] | None = None, thickness: float | None = None,
                        units: str = "", rtol: float = 0.0,
                        almost: float = 0.15) -> AdmissibilityTable:
    """The paper's admissibility table for any set of panels.

    Parameters
    ----------
    panels : iterable
        Strips, or mappings with ``width`` and ``abs_gaussian_max`` (or ``rho_min``)
        and optionally ``id``, ``material``, ``thickness``, ``curvature``,
        ``torsion`` and ``size`` (the model's bounding-box size, shown as a column).
    material : str or Material, optional
        Default material of panels that do not name one.
    widths, abs_gaussian_max : (k,) float, optional
        Plain per-panel arrays instead of (or after) ``panels``; ``ids`` names them.
    thickness : float, optional
        Default thickness; with one the bending, shear and combined limits count too.
    units, rtol, almost
        As in :func:`check_panel`.

    Returns
    -------
    AdmissibilityTable

    Examples
    --------
    >>> t = admissibility_table(material="steel", widths=[0.1], abs_gaussian_max=[5.0])
    >>> t.rows[0].verdict, round(t.rows[0].admissible_width, 3)
    ('no', 0.045)
    """
    items: list[Any] = list(panels)
    if (widths is None) != (abs_gaussian_max is None):
        raise InvalidInput("widths and abs_gaussian_max must be given together")
    if widths is not None:
        wa = np.atleast_1d(np.asarray(widths, dtype=np.float64))
        ka = np.atleast_1d(np.asarray(abs_gaussian_max, dtype=np.float64))
        if wa.shape != ka.shape or wa.ndim != 1:
            raise InvalidInput(f"widths and abs_gaussian_max must be 1-d arrays of the same "
                               f"length, got shapes {wa.shape} and {ka.shape}")
        names = [str(x) for x in ids] if ids is not None else [
            f"P{len(items) + i}" for i in range(len(wa))]
        if len(names) != len(wa):
            raise InvalidInput(f"ids must name every panel: {len(names)} ids for "
                               f"{len(wa)} widths")
        items += [{"id": n, "width": float(w), "abs_gaussian_max": float(k)}
                  for n, w, k in zip(names, wa, ka)]
    rows = []
    for i, p in enumerate(items):
        item = dict(p) if isinstance(p, Mapping) else p
        mat = material
        size = None
        kw: dict[str, Any] = {}
        if isinstance(item, dict):
            mat = item.pop("material", material)
            size = item.pop("size", None)
            item.setdefault("id", f"P{i}")
        if thickness is not None and not (isinstance(item, dict) and "thickness" in item):
            kw["thickness"] = thickness
        if mat is None:
            raise InvalidInput(f"panel {i}: no material given; pass material= or a "
                               "'material' entry")
        chk = check_panel(item, mat, units=units, rtol=rtol, almost=almost, **kw)
        rows.append(AdmissibilityRow(chk.id, chk.material, chk.width, chk.abs_gaussian_max,
                                     chk.rho_min, chk.admissible_width, chk.admissible,
                                     chk.verdict, None if size is None else float(size), chk))
    return AdmissibilityTable(tuple(rows), units)
