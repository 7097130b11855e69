"""Cut sheets of a run written the same way by every job kind: per sheet a DXF, a laser
SVG in the job's profile and a PNG preview, under ``sheets/`` of the output folder."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

__all__ = ["write_sheets"]


def write_sheets(sheets: Iterable[Any], od: Any, fmts: set[str], *, profile: str,
                 stem: str = "sheet", dxf: Callable[[Any, Any], Any] | None = None,
                 titled: bool = False) -> list[tuple[str, str]]:
    """Write ``sheets/<stem>_NN.{dxf,svg,png}`` for the formats asked; the PNG entries.

    Parameters
    ----------
    sheets : iterable of Sheet
        Laid-out sheets (mm), numbered from their ``index`` (``_01`` first).
    od : OutputDir
        The staging folder; names are claimed through ``od.path``.
    fmts : set of str
        The job's output formats (``dxf``, ``svg``, ``png`` are looked at).
    profile : str
        SVG colour profile (also the preview's colours).
    stem : str
        File name stem (``sheet`` for panels and planks, ``layers`` for origami).
    dxf : callable, optional
        DXF writer ``(sheet, path)``; :func:`fabkit.exporters.dxf.write_dxf` by default.
    titled : bool
        Give each preview its sheet name as a title.

    Returns
    -------
    list of (str, str)
        (caption, relative file name) per PNG written, for the report.
    """
    from fabkit.exporters.dxf import write_dxf
    from fabkit.exporters.preview import write_preview
    from fabkit.exporters.svg import write_svg
    write = dxf or write_dxf
    images: list[tuple[str, str]] = []
    for s in sheets:
        base = f"{stem}_{s.index + 1:02d}"
        if "dxf" in fmts:
            write(s, od.path(f"sheets/{base}.dxf"))
        if "svg" in fmts:
            write_svg(s, od.path(f"sheets/{base}.svg"), profile=profile)
        if "png" in fmts:
            name = f"sheets/{base}.png"
            write_preview(s, od.path(name), profile=profile, **({"title": base} if titled else {}))
            images.append((base, name))
    return images
