"""Job files: a fabrication run described in TOML, validated before anything runs.

A job file holds one job (top-level tables) or several (``[[jobs]]``). Every key
is checked: unknown keys, wrong types and impossible values are reported with
the key path, the value given and what is allowed.

Example
-------
>>> job = parse_job_text('''
... name = "roof"
... kind = "panels"
... [input]
... builtin = "roof"
... [pattern]
... width = 300
... ''')
>>> job.pattern.width
300.0
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from fabkit.errors import InvalidInput
from fabkit.geometry.units import parse_length, parse_size
from fabkit.run.formats import DEFAULT_FORMATS, FORMATS

__all__ = ["Job", "load_jobs", "parse_job_text", "parse_jobs"]

# strict: ``width = true`` is refused instead of being read as 1.0 (ints still pass)
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False, strict=True)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False, strict=True)]


def _mm(v: Any) -> Any:
    return parse_length(v, "value", allow_zero=True) if isinstance(v, str) else v


def _size(v: Any) -> Any:
    return parse_size(v) if isinstance(v, str) or (isinstance(v, list | tuple) and any(
        isinstance(x, str) for x in v)) else v


#: A workshop length: millimetres, or a string with a unit (``"1.2m"``, ``"4 mm"``), from
#: 1 µm (below any kerf, sheet or panel width a workshop makes; 1e-300 broke the solids)
#: to 1 km (1e300 broke the nesting).
def _at_least_um(v: float) -> float:
    if v < 1e-3:
        raise ValueError(f"a workshop length must be at least 0.001 mm (1 µm), got {v:g}")
    return v


Length = Annotated[float, BeforeValidator(_mm),
                   Field(gt=0, le=1e6, allow_inf_nan=False, strict=True),
                   AfterValidator(_at_least_um)]
LengthNonNeg = Annotated[float, BeforeValidator(_mm),
                         Field(ge=0, le=1e6, allow_inf_nan=False, strict=True)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class InputSpec(_Strict):
    """Where the design comes from: a mesh file or a built-in surface."""

    mesh: str | None = None
    builtin: str | None = None
    resolution: Annotated[int, Field(ge=3, le=2000)] | None = None
    #: size parameters of the built-in surface (e.g. ``length``, ``width``, ``height``)
    params: dict[str, Annotated[float, Field(allow_inf_nan=False)]] = {}

    @model_validator(mode="after")
    def _one_source(self) -> InputSpec:
        if (self.mesh is None) == (self.builtin is None):
            raise ValueError("give exactly one of input.mesh (a file) or input.builtin (a name)")
        if self.builtin is not None:
            from fabkit.geometry.builtin import BUILTIN
            if self.builtin not in BUILTIN:
                raise ValueError(f"unknown built-in surface {self.builtin!r}; "
                                 f"known: {', '.join(BUILTIN)}")
            import inspect
            known = [k for k in inspect.signature(BUILTIN[self.builtin]).parameters
                     if k not in ("resolution", "units")]
            bad = sorted(set(self.params) - set(known))
            if bad:
                raise ValueError(f"unknown parameter(s) {bad} of built-in surface "
                                 f"{self.builtin!r}; known: {', '.join(known)}")
        elif self.params:
            raise ValueError("input.params only applies to a built-in surface")
        return self


class PatternSpec(_Strict):
    #: "segmented": patches cut along the breakpoint paths of the evolution, one
    #: geodesic family each (paper 1, §2.2; fabkit.patterns.segmentation)
    method: Literal["evolution", "parallel-transport", "level-set", "segmented"] = "evolution"
    #: strip width: mm, or with a unit ("1.2m"), whatever the model's unit
    width: Length = 300.0
    tolerance: Annotated[float, Field(gt=0, lt=1)] = 0.07
    max_curves: Annotated[int, Field(ge=1, le=10_000)] = 200
    #: source curve of evolution / locus of parallel transport (paper 1, §2.1-2.2):
    #: "longest" (longest boundary side), "boundary:N", or a polyline file (model units)
    source: str | None = None
    #: direction of the evolution's source geodesic through the centre when no source
    #: is given (fabkit.patterns.default_source): "auto" is the longest axis, and for
    #: tangent-developable panels also the direction the surface is most curved in,
    #: the better panels kept (fabkit.run.design); or one of them fixed
    direction: Literal["auto", "longest", "shortest", "dominant_curvature"] = "auto"
    #: evolution continues into bare regions until this share of the area is covered
    coverage: Annotated[float, Field(gt=0, le=1)] = 0.95

    @model_validator(mode="after")
    def _direction_of_the_default_source(self) -> PatternSpec:
        if self.direction != "auto" and self.method != "evolution":
            raise ValueError(f"pattern.direction = {self.direction!r} sets the evolution's "
                             "source; set pattern.method = 'evolution' or leave direction "
                             "out")
        if self.direction != "auto" and self.source is not None:
            raise ValueError("give pattern.source or pattern.direction, not both (the "
                             "direction is that of the default source through the centre)")
        return self


class PanelSpec(_Strict):
    method: Literal["binormal", "tangent-developable"] = "binormal"
    #: tangent-developable panels touching the surface along their curve, offset to
    #: cut it (about half the deviation, fabkit.strips.placement), or that offset and
    #: then all panels fitted to the surface together (fabkit.strips.fit); default
    #: "secant" for tangent-developable panels (``_default_placement``), else "tangent"
    placement: Literal["tangent", "secant", "fit"] = "tangent"
    #: tangent-developable panels: the stretches of their curves the method leaves bare
    #: (near-asymptotic rulings) get binormal panels (fabkit.strips.tangent, fill=), or not
    fill: Literal["binormal", "none"] = "binormal"
    material: str = "plywood"
    thickness: Length = 6.0
    width_from_material: bool = False
    allow_inadmissible: bool = False

    @model_validator(mode="before")
    @classmethod
    def _default_placement(cls, data: Any) -> Any:
        """Tangent-developable panels cut the surface unless told otherwise: on the
        eight corpus shells through the CLI the secant placement lowered the largest
        deviation on all eight (by 17–49 %) and the largest seam gap on seven (libigl's
        roof at 2.5 m: 217 → 117 mm and 51 → 28 mm; half tunnel 421 → 180 mm gap)."""
        if isinstance(data, dict) and data.get("placement") is None:
            data = {k: v for k, v in data.items() if k != "placement"}
            if data.get("method") == "tangent-developable":
                data["placement"] = "secant"
        return data

    @model_validator(mode="after")
    def _placement_of_developables(self) -> PanelSpec:
        if self.placement != "tangent" and self.method != "tangent-developable":
            raise ValueError(f"panels.placement = {self.placement!r} applies to "
                             "tangent-developable panels; set panels.method = "
                             "'tangent-developable' or leave placement out")
        return self


class SheetSpec(_Strict):
    """Stock sheets; every length in mm unless written with a unit."""

    size: Annotated[tuple[Length, Length], BeforeValidator(_size)] = (2440.0, 1220.0)
    margin: LengthNonNeg = 10.0
    spacing: LengthNonNeg = 5.0
    kerf: LengthNonNeg = 0.0

    @model_validator(mode="after")
    def _kerf_fits(self) -> SheetSpec:
        if self.kerf >= min(self.size) / 2:
            raise ValueError(f"sheet.kerf {self.kerf:g} mm must be less than half the smaller "
                             f"sheet side ({min(self.size):g} mm)")
        return self


class GridshellSpec(_Strict):
    """A gridshell of two families of geodesic planks; lengths in mm unless written with a
    unit (``"0.3m"``)."""

    #: distance between neighbouring planks of a family
    spacing: Length = 300.0
    #: crossing angle of the two families at the centre, degrees
    angle_deg: Annotated[float, Field(ge=10, le=170, allow_inf_nan=False)] = 90.0
    #: plank section: width × thickness
    width: Length = 60.0
    thickness: Length = 6.0
    material: str = "plywood"
    #: bolt-hole diameter
    hole: Length = 10.0
    #: fit each plank's start and launch angle to keep the spacing (paper 1 evolution)
    even: bool = True
    #: planks with fewer crossings are left out (default 2, with ``points`` 0)
    min_crossings: Annotated[int, Field(ge=0, le=1000)] = 2
    allow_inadmissible: bool = False
    #: planks between chosen points instead of a crossing angle: a text file, one plank
    #: a row ``family x0 y0 z0 x1 y1 z1`` (family A or B, model units, commas or
    #: spaces; see :func:`fabkit.patterns.network.read_boundary_points`)
    points: str | None = None

    @model_validator(mode="after")
    def _angle_or_points(self) -> GridshellSpec:
        if self.points is not None and "angle_deg" in self.model_fields_set:
            raise ValueError("give either angle_deg (crossing angle at the centre) or "
                             "points (where each plank starts and ends), not both")
        return self


DEFAULT_GENERATOR = "miura:rows=4,cols=6,a=120,b=100,alpha_deg=70"


class OrigamiSpec(_Strict):
    file: str | None = None
    #: without ``file``, the default generator below is used
    generate: str | None = None
    thickness: Length = 4.0
    min_angle_deg: Annotated[float, Field(gt=0, lt=180)] = 20.0
    fold_deg: Annotated[float, Field(ge=0, le=180)] = 90.0
    method: Literal["two-layer", "tapered"] = "two-layer"
    frames: Annotated[int, Field(ge=2, le=200)] = 9
    #: coordinates of the file (or generated mesh) as read × scale, in ``units``
    scale: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 1.0

    @model_validator(mode="before")
    @classmethod
    def _default_generator(cls, data: Any) -> Any:
        # the default generator only when no file is given, so that a dumped job
        # (file = ..., generate = None) validates again (batches send jobs as JSON)
        if isinstance(data, dict) and data.get("file") is None and "generate" not in data:
            return {**data, "generate": DEFAULT_GENERATOR}
        return data

    @model_validator(mode="before")
    @classmethod
    def _file_replaces_default(cls, data: Any) -> Any:
        # a file given without a generator: the default generator does not apply (and a
        # dumped-then-revalidated job, as a batch worker gets it, stays valid)
        if isinstance(data, dict) and data.get("file") is not None and "generate" not in data:
            return {**data, "generate": None}
        return data

    @model_validator(mode="after")
    def _source(self) -> OrigamiSpec:
        if self.file is not None and self.generate is not None:
            raise ValueError("give either origami.file or origami.generate, not both")
        if self.file is None and self.generate is None:
            raise ValueError("give origami.file (a .fold or .svg) or origami.generate")
        return self


#: names a batch writes beside the job folders, and names no file system should hold
RESERVED_NAMES = frozenset({"batch.json", "index.html", "con", "prn", "aux", "nul",
                            *(f"com{i}" for i in range(1, 10)),
                            *(f"lpt{i}" for i in range(1, 10))})
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]{0,99}")


def check_name(v: str) -> str:
    """A job name that is a safe single file name; raises ValueError otherwise.

    Letters, digits, ``_ . -``, at most 100 characters, not starting with ``.`` or
    ``-`` (so never ``.``, ``..``, hidden or option-like), no separators, and not a
    reserved name (``batch.json``, Windows device names such as ``con``).
    """
    if not isinstance(v, str) or not _NAME.fullmatch(v):
        shown = v if len(v) <= 40 else v[:37] + "..."
        raise ValueError(f"job name {shown!r} must be 1-100 letters, digits, '_', '.' or '-', "
                         "starting with a letter, digit or '_' (it names the job's folder)")
    if v.lower() in RESERVED_NAMES or v.lower().split(".")[0] in RESERVED_NAMES - {"batch.json"}:
        raise ValueError(f"job name {v!r} is reserved; choose another")
    return v




class OutputSpec(_Strict):
    formats: tuple[str, ...] = DEFAULT_FORMATS
    svg_profile: str = "lightburn"
    step_schema: Literal["AP214", "AP242"] = "AP214"

    @field_validator("formats")
    @classmethod
    def _known(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        bad = [f for f in v if f not in FORMATS]
        if bad:
            raise ValueError(f"unknown format(s) {', '.join(map(repr, bad))}; "
                             f"known: {', '.join(FORMATS)}")
        return v


class Job(_Strict):
    """One fabrication run."""

    #: the job's folder name inside a batch's --out: a plain file name (see :func:`check_name`)
    name: Annotated[str, Field(min_length=1, max_length=100)]
    kind: Literal["panels", "origami", "gridshell"] = "panels"
    units: Literal["mm", "cm", "m", "in"] = "mm"
    input: InputSpec | None = None
    pattern: PatternSpec = PatternSpec()
    panels: PanelSpec = PanelSpec()
    sheet: SheetSpec = SheetSpec()
    origami: OrigamiSpec = OrigamiSpec()
    gridshell: GridshellSpec = GridshellSpec()
    outputs: OutputSpec = OutputSpec()
    base_dir: str = "."

    @field_validator("name")
    @classmethod
    def _safe_name(cls, v: str) -> str:
        return check_name(v)

    @model_validator(mode="after")
    def _needs_input(self) -> Job:
        if self.kind in ("panels", "gridshell") and self.input is None:
            raise ValueError(f"a {self.kind} job needs an [input] table (mesh = FILE or "
                             "builtin = NAME)")
        return self

    def resolve(self, path: str) -> Path:
        """A path from the job file, relative to the file's folder."""
        p = Path(path)
        return p if p.is_absolute() else Path(self.base_dir) / p


def _explain(exc: ValidationError, where: str) -> InvalidInput:
    parts = []
    for err in exc.errors()[:5]:
        loc = ".".join(str(x) for x in err["loc"]) or "(top level)"
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        got = err.get("input")
        shown = ("" if err["type"] in ("missing",) or isinstance(got, dict)
                 else f" (got {_cut(repr(got))})")
        parts.append(f"{loc}: {msg}{shown}")
    more = f"; and {len(exc.errors()) - 5} more" if len(exc.errors()) > 5 else ""
    return InvalidInput(f"{where}: " + "; ".join(parts) + more)


def _cut(text: str, n: int = 80) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


def parse_jobs(data: dict[str, Any], where: str = "job", base_dir: str = ".") -> list[Job]:
    """Validate a parsed TOML document: one job, or several under ``[[jobs]]``."""
    if not isinstance(data, dict):
        raise InvalidInput(f"{where}: expected a table of keys")
    if "jobs" in data:
        items = data["jobs"]
        if not isinstance(items, list) or not items or not all(isinstance(i, dict) for i in items):
            raise InvalidInput(f"{where}: 'jobs' must be a non-empty array of tables ([[jobs]])")
        extra = set(data) - {"jobs", "defaults"}
        if extra:
            raise InvalidInput(f"{where}: unknown top-level key(s) {sorted(extra)} beside [[jobs]]")
        defaults = data.get("defaults", {})
        if not isinstance(defaults, dict):
            raise InvalidInput(f"{where}: 'defaults' must be a table")
        docs = [_merge(defaults, item) for item in items]
    else:
        docs = [data]
    jobs = []
    for i, doc in enumerate(docs):
        label = where if len(docs) == 1 else f"{where} [[jobs]] #{i + 1}"
        try:
            jobs.append(Job.model_validate({**doc, "base_dir": base_dir}))
        except ValidationError as exc:
            raise _explain(exc, label) from None
    names = [j.name for j in jobs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InvalidInput(f"{where}: job names must be unique, repeated: {', '.join(dup)}")
    return jobs


def _merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def parse_job_text(text: str, where: str = "job", base_dir: str = ".") -> Job:
    """Parse one job from TOML text."""
    jobs = parse_jobs(_toml(text, where), where, base_dir)
    if len(jobs) != 1:
        raise InvalidInput(f"{where}: expected one job, found {len(jobs)}")
    return jobs[0]


def _toml(text: str, where: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidInput(f"{where}: not valid TOML: {exc}") from None


def load_jobs(path: str | Path) -> list[Job]:
    """Jobs from a TOML file, or from every ``*.toml`` in a folder (a batch)."""
    p = Path(path)
    if not p.exists():
        raise InvalidInput(f"job file {str(p)!r} does not exist")
    # only regular files: a FIFO or device named *.toml would block the read
    if not p.is_dir() and not p.is_file():
        raise InvalidInput(f"job file {str(p)[:200]!r} is not a regular file")
    files = sorted(f for f in p.glob("*.toml") if f.is_file()) if p.is_dir() else [p]
    if not files:
        raise InvalidInput(f"job folder {str(p)!r} holds no *.toml files")
    jobs: list[Job] = []
    for f in files:
        try:
            text = f.read_text(encoding="utf-8-sig")  # a BOM (Windows editors) is fine
        except (OSError, UnicodeDecodeError) as exc:
            raise InvalidInput(f"could not read job file {str(f)!r}: {exc}") from None
        jobs.extend(parse_jobs(_toml(text, str(f)), str(f), str(f.parent)))
    names = [j.name for j in jobs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InvalidInput(f"job names must be unique across {str(p)!r}, repeated: "
                           f"{', '.join(dup)}")
    return jobs
