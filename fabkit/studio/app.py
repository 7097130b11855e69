"""The studio's web layer: a small Starlette (ASGI) app over one :class:`StudioSession`.

Routes (JSON in, JSON out; an error is ``{"error": message}`` with status 400 for
bad input or a refused solver step, 500 for an internal failure — the page shows
the message and stays usable):

- ``GET /`` the page, ``GET /static/...`` its script, style and vendored three.js
- ``GET /api/state`` design state: ``vertices``, ``faces``, ``edges`` (+ M/V letters,
  FL/CFL kinds), ``residual`` (max |c|, Eq. 8), ``residuals`` per group,
  ``developed`` / ``flat_folded`` 2D coordinates, pins, planes, undo/redo flags
- ``POST /api/drag`` ``{vertex, target, mode, begin}`` one drag update (Eq. 9 + Newton)
- ``POST /api/fold`` ``{t}`` vertices at folding parameter ``t`` (radians)
- ``POST /api/pin``, ``/api/plane``, ``/api/rigid``, ``/api/clear``, ``/api/undo``,
  ``/api/redo``, ``/api/target`` (path or uploaded mesh), ``/api/pull``
- ``POST /api/analysis`` folding range of thick panels (+ collisions)
- ``POST /api/save`` / ``GET /api/download`` FOLD; ``POST /api/open`` (path or upload)
- ``POST /api/export`` the ``fabkit origami`` pipeline into a folder;
  ``GET /files/...`` its files (sheet SVGs shown in the page)
- ``POST /api/panels`` a panels (geodesic strips) pipeline run, for the panels view

The handlers live in :mod:`fabkit.studio.routes`, one function per concern.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from fabkit.errors import InvalidInput
from fabkit.studio.session import StudioSession

__all__ = ["STATIC", "create_app"]

STATIC = Path(__file__).parent / "static"


def create_app(session: StudioSession, export_root: str | Path | None = None) -> Any:
    """The ASGI app serving ``session``.

    Parameters
    ----------
    session : StudioSession
    export_root : path, optional
        Default parent folder of export and panels runs (a temporary folder if None).

    Raises
    ------
    InvalidInput
        ``export_root`` cannot be created.
    """
    from starlette.applications import Starlette
    from starlette.routing import Mount
    from starlette.staticfiles import StaticFiles

    from fabkit.studio import routes as r

    root = Path(export_root) if export_root else Path(tempfile.mkdtemp(prefix="fabkit-studio-"))
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInput(f"cannot create the studio's output folder {str(root)!r}: "
                           f"{exc.strerror}; pass another --out") from None
    ctx = r.StudioContext(session, root, root, STATIC)
    return Starlette(routes=[*r.file_routes(ctx), *r.state_routes(ctx), *r.drag_routes(ctx),
                             *r.panel_routes(ctx),
                             Mount("/static", app=StaticFiles(directory=STATIC), name="static")])
