"""The studio's HTTP routes, by concern, over one :class:`StudioContext`.

Every ``POST /api/...`` handler is a plain function ``(body, request) -> JSON data``
wrapped by :func:`api`, which parses the body (JSON or a multipart upload), runs
the handler in a worker thread and turns errors into ``{"error": message}``: status
400 for bad input or a refused solver step (:class:`fabkit.errors.FabkitError`),
500 for an internal failure — the page shows the message and stays usable.

- :func:`state_routes`: the design state and its edits (fold slider, pins, planes,
  rigid loops, undo / redo, target surface, thick-panel analysis);
- :func:`drag_routes`: one drag update (Eq. 9 + Newton) and the light state the
  page redraws from;
- :func:`file_routes`: the page, FOLD save / download / open, the ``fabkit origami``
  export and the files of the last run;
- :func:`panel_routes`: a panels (geodesic strips) pipeline run.
"""

from __future__ import annotations

import json
import math
import tempfile
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import BaseRoute, Route

from fabkit.errors import FabkitError, InvalidInput
from fabkit.studio.session import StudioSession

__all__ = ["StudioContext", "api", "drag_routes", "file_routes", "num", "panel_routes",
           "state_routes"]

Handler = Callable[[dict[str, Any], Request], Any]


@dataclass
class StudioContext:
    """What the routes share: the session, the output root, the folder ``/files`` serves."""

    session: StudioSession
    root: Path
    files_dir: Path
    static: Path


async def _body(request: Request) -> dict[str, Any]:
    """The POST body: a JSON object, or form fields plus ``_upload`` {name: (filename, bytes)}."""
    if request.method != "POST":
        return {}
    if request.headers.get("content-type", "").startswith("multipart/form-data"):
        form = await request.form()
        body: dict[str, Any] = {"_upload": {}}
        for k, v in form.multi_items():
            if isinstance(v, str):
                body[k] = v
            else:
                body["_upload"][k] = (v.filename, await v.read())
        return body
    raw = await request.body()
    body = json.loads(raw) if raw.strip() else {}
    if not isinstance(body, dict):
        raise InvalidInput("the request body must be a JSON object")
    return body


def api(fn: Handler) -> Callable[[Request], Any]:
    """The endpoint running ``fn(body, request)`` in a worker thread, errors as JSON."""
    async def endpoint(request: Request) -> Response:
        try:
            body = await _body(request)
            return JSONResponse(await run_in_threadpool(fn, body, request))
        except json.JSONDecodeError as exc:
            return JSONResponse({"error": f"the request body is not JSON: {exc}"}, 400)
        except FabkitError as exc:
            return JSONResponse({"error": " ".join(str(exc).split())}, 400)
        except Exception as exc:  # keep the page alive; the terminal gets the trace
            traceback.print_exc()
            return JSONResponse({"error": f"internal error: {type(exc).__name__}: {exc}"}, 500)
    return endpoint


def num(body: dict[str, Any], key: str, default: float | None = None) -> float:
    """``body[key]`` as a finite float (``default`` when absent).

    Raises
    ------
    InvalidInput
        Not a number, or not finite.
    """
    v = body.get(key, default)
    try:
        f = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidInput(f"{key} must be a number, got {v!r}") from None
    if not math.isfinite(f):
        raise InvalidInput(f"{key} must be finite, got {v!r}")
    return f


def _post(path: str, fn: Handler) -> Route:
    return Route(path, api(fn), methods=["POST"])


def state_routes(ctx: StudioContext) -> list[BaseRoute]:
    """``GET /api/state`` and the edits that are not drags (each returns the new state)."""
    session = ctx.session

    def light(_body: dict[str, Any], _request: Request) -> Any:
        return session.state(full=False)

    def state(body: dict[str, Any], request: Request) -> Any:
        return session.state(full=request.query_params.get("light") != "1")

    def fold(body: dict[str, Any], request: Request) -> Any:
        X = session.fold(num(body, "t"))
        return {"t": session.t_view, "vertices": X.tolist()}

    def pin(body: dict[str, Any], request: Request) -> Any:
        session.toggle_pin(body.get("vertex"))  # type: ignore[arg-type]
        return light(body, request)

    def plane(body: dict[str, Any], request: Request) -> Any:
        vs = body.get("vertices")
        if not isinstance(vs, list):
            raise InvalidInput("vertices must be a list of vertex ids")
        session.add_plane(vs)
        return light(body, request)

    def rigid(body: dict[str, Any], request: Request) -> Any:
        session.set_rigid(bool(body.get("on")))
        return light(body, request)

    def clear(body: dict[str, Any], request: Request) -> Any:
        session.clear_constraints()
        return light(body, request)

    def undo(body: dict[str, Any], request: Request) -> Any:
        done = session.undo()
        return {**session.state(full=True), "done": done}

    def redo(body: dict[str, Any], request: Request) -> Any:
        done = session.redo()
        return {**session.state(full=True), "done": done}

    def target(body: dict[str, Any], request: Request) -> Any:
        up = body.get("_upload", {}).get("file")
        if up:
            name, data = up
            suffix = Path(name or "target.obj").suffix or ".obj"
            tmp = ctx.root / f"target{suffix}"
            tmp.write_bytes(data)
            session.set_target(tmp)
            session.target_name = name
        elif body.get("path"):
            session.set_target(str(body["path"]))
        else:
            raise InvalidInput("give a target surface: a mesh file path or an uploaded file")
        return light(body, request)

    def pull(body: dict[str, Any], request: Request) -> Any:
        gap = session.pull(int(num(body, "steps", 10)))
        return {**session.state(full=True), "gap": gap}

    def analysis(body: dict[str, Any], request: Request) -> Any:
        return session.thick_analysis(num(body, "thickness", 4.0),
                                      num(body, "min_angle_deg", 20.0),
                                      collisions=bool(body.get("collisions")))

    return [Route("/api/state", api(state), methods=["GET"]),
            *(_post(f"/api/{fn.__name__}", fn) for fn in
              (fold, pin, plane, rigid, clear, undo, redo, target, pull, analysis))]


def drag_routes(ctx: StudioContext) -> list[BaseRoute]:
    """``POST /api/drag`` ``{vertex, target, mode, begin, encoding}``: one drag update and
    the light state (vertices, residuals) with ``moved``, ``steps`` and the solver's
    ``message``; ``encoding="f32"`` sends ``vertices_f32`` (base64 float32, see
    :meth:`StudioSession.state`) instead of ``vertices``."""
    session = ctx.session

    def drag(body: dict[str, Any], request: Request) -> Any:
        enc = str(body.get("encoding", "list"))
        if enc not in ("list", "f32"):  # before the move: a refused request changes nothing
            raise InvalidInput(f"vertex encoding must be 'list' or 'f32', got {enc!r}")
        if body.get("begin"):
            session.checkpoint()
        r = session.drag(body.get("vertex"), body.get("target"),  # type: ignore[arg-type]
                         str(body.get("mode", "project")))
        out = session.state(full=False, encoding=enc)
        out.update({"moved": r.moved, "steps": r.steps, "message": r.message})
        return out

    return [_post("/api/drag", drag)]


def file_routes(ctx: StudioContext) -> list[BaseRoute]:
    """The page, FOLD save / download / open, the origami export and ``GET /files/...``."""
    session = ctx.session

    def save(body: dict[str, Any], request: Request) -> Any:
        path = body.get("path") or session.source
        if not path:
            raise InvalidInput("give a path ending in .fold to save to")
        return {"saved": session.save_fold(str(path))}

    def download(request: Request) -> Response:
        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / "design.fold"
            try:
                session.save_fold(p)
            except FabkitError as exc:
                return JSONResponse({"error": str(exc)}, 400)
            data = p.read_bytes()
        return Response(data, media_type="application/json", headers={
            "Content-Disposition": 'attachment; filename="design.fold"'})

    def open_(body: dict[str, Any], request: Request) -> Any:
        from fabkit.studio.session import load_design
        up = body.get("_upload", {}).get("file")
        if up:
            name, data = up
            p = ctx.root / (Path(name or "upload.fold").name or "upload.fold")
            p.write_bytes(data)
            session.open(load_design(p, units=session.units), source=None)
        elif body.get("path"):
            session.open(load_design(str(body["path"]), units=session.units),
                         source=str(body["path"]))
        elif body.get("generate"):
            session.open(load_design(generate=str(body["generate"]), units=session.units))
        else:
            raise InvalidInput("give a FOLD path, an uploaded file or a generator spec")
        return session.state(full=True)

    def export(body: dict[str, Any], request: Request) -> Any:
        out = body.get("out") or str(ctx.root / f"export-{session.version}")
        res = session.export(out, thickness=num(body, "thickness", 4.0),
                             min_angle_deg=num(body, "min_angle_deg", 20.0),
                             fold_deg=num(body, "fold_deg", 90.0),
                             sheet=str(body.get("sheet", "1220x610")),
                             kerf=num(body, "kerf", 0.0))
        ctx.files_dir = Path(res["out"])
        res["sheets"] = [f for f in res["files"] if f.startswith("sheets/") and f.endswith(".png")]
        return res

    def files(request: Request) -> Response:
        rel = request.path_params["path"]
        base = ctx.files_dir.resolve()
        p = (base / rel).resolve()
        if base not in p.parents or not p.is_file():
            return JSONResponse({"error": f"no file {rel!r} in the last run"}, 404)
        return FileResponse(p)

    def index(request: Request) -> Response:
        return FileResponse(ctx.static / "index.html", headers={"Cache-Control": "no-store"})

    return [Route("/", index), _post("/api/save", save),
            Route("/api/download", download, methods=["GET"]), _post("/api/open", open_),
            _post("/api/export", export), Route("/files/{path:path}", files, methods=["GET"])]


def panel_routes(ctx: StudioContext) -> list[BaseRoute]:
    """``POST /api/panels`` ``{surface, width, color_by, units}``: a panels pipeline run
    for the panels view (its sheets are then served under ``/files``)."""

    def panels(body: dict[str, Any], request: Request) -> Any:
        from fabkit.studio.panels import run_panels
        out = ctx.root / f"panels-{len(list(ctx.root.glob('panels-*')))}"
        res = run_panels(str(body.get("surface") or "builtin:roof"), out,
                         width=num(body, "width", 140.0),
                         color_by=str(body.get("color_by", "gaussian")),
                         units=str(body.get("units") or "mm"))
        ctx.files_dir = out
        return res

    return [_post("/api/panels", panels)]
