"""Run reports: ``report.json`` (machine-readable) and ``report.html`` (for people).

The JSON report lists the inputs, counts, per-panel facts, the folding range and
collisions, sheets and utilisation, and every file written with its size and
SHA-256. Everything in it is deterministic except the ``run`` section (wall time
and peak memory per stage), which is kept apart for that reason.
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

from fabkit._util.fileio import sha256_file
from fabkit._util.jsonable import to_jsonable

__all__ = ["criteria_rows", "file_entry", "scalars", "to_jsonable", "write_html", "write_index",
           "write_json"]


def file_entry(path: Path, root: Path) -> dict[str, Any]:
    """Name (relative to ``root``), size and checksum of a written file."""
    return {"path": path.relative_to(root).as_posix(), "bytes": path.stat().st_size,
            "sha256": sha256_file(path)}


def scalars(d: Any) -> dict[str, Any]:
    """The scalar entries of a metrics dict (numbers, strings, booleans, None)."""
    if not isinstance(d, dict):
        return {}
    return {k: v for k, v in d.items() if isinstance(v, int | float | str | bool) or v is None}


def write_json(report: dict[str, Any], path: Path) -> None:
    """Write a report as sorted, indented JSON."""
    path.write_text(json.dumps(to_jsonable(report), indent=2, sort_keys=True) + "\n",
                    encoding="utf-8")


_CSS = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;"
        "padding:3px 8px;font-size:13px;text-align:left}.ok{color:#070}"
        ".bad{color:#b00;font-weight:bold}.warn{color:#a60}"
        "img{max-width:100%;border:1px solid #ddd;margin:.5em 0}")


def _fmt(v: Any) -> str:
    """A value as a person reads it: numbers to 4 significant digits, no ``None``, no
    Python containers."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "∞" if v == float("inf") else f"{v:.4g}"
    if isinstance(v, dict):
        return "; ".join(f"{k} {_fmt(x)}" for k, x in v.items()) or "—"
    if isinstance(v, list | tuple):
        return ", ".join(_fmt(x) for x in v) or "—"
    return str(v)


def _cell(v: Any) -> str:
    if v is True or v in ("yes", "ok", "pass"):
        return f'<td class="ok">{html.escape(_fmt(v))}</td>'
    if v is False or v in ("no", "FAIL", "fail"):
        return f'<td class="bad">{html.escape(_fmt(v))}</td>'
    if v == "almost":
        return '<td class="warn">almost</td>'
    return f"<td>{html.escape(_fmt(v))}</td>"


def _table(rows: list[dict[str, Any]], columns: list[str] | None = None) -> str:
    if not rows:
        return "<p>(none)</p>"
    cols = columns or list(rows[0])
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(_cell(r.get(c)) for c in cols) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _verdict(measured: float | None, limit: float | None, upper: bool = True) -> str:
    if measured is None or limit is None:
        return "—"
    return "pass" if (measured <= limit if upper else measured >= limit) else "FAIL"


def _row(criterion: str, measured: float | None, limit: float | None, unit: str,
         upper: bool = True, where: str = "") -> dict[str, Any]:
    return {"criterion": criterion, "where": where or "all",
            "measured": measured, "limit": (("≤ " if upper else "≥ ") + _fmt(limit)
                                            if limit is not None else "—"),
            "unit": unit, "verdict": _verdict(measured, limit, upper)}


_MECH = (("width", "width", "mm"), ("bending", "bending stress", "N/mm²"),
         ("shear", "shear stress", "N/mm²"), ("combined", "combined utilisation", "-"))


def criteria_rows(report: dict[str, Any]) -> list[dict[str, Any]]:
    """Every check of a run as (criterion, where, measured, limit, unit, verdict).

    Limits are the run's own: the material's admissible width and stresses (paper 1,
    §4; a stress limit is measured / utilisation), the pattern tolerance times the
    width for gaps, overlaps and overhang, the coverage target, the sheet, the folding
    range and the tolerance of the origami conditions.
    """
    rows: list[dict[str, Any]] = []
    summ = report.get("summary", {})
    job = report.get("job", {})
    for r in report.get("admissibility", []):
        chk = r.get("check") or {}
        util = chk.get("utilisation") or {}
        for key, name, unit in _MECH:
            u = util.get(key)
            if u is None:
                continue
            if key == "width":
                m, lim = r.get("width"), r.get("admissible_width")
            elif key == "combined":
                m, lim = float(u), 1.0
            else:
                m = chk.get(key)
                lim = float(m) / float(u) if m is not None and u else None
            rows.append(_row(name, m, lim, unit, where=str(r.get("id"))))
    ev = report.get("evaluation", {})
    pat = job.get("pattern") or {}
    if ev and pat.get("width") and pat.get("tolerance"):
        lim = float(summ.get("width", pat["width"])) * float(pat["tolerance"])
        rows.append(_row("gap between neighbours (max)", ev.get("max_gap"), lim, "mm"))
        rows.append(_row("overlap of neighbours (max)", ev.get("max_overlap"), lim, "mm"))
        rows.append(_row("overhang beyond the surface (max)", ev.get("overhang_max"), lim, "mm"))
        rows.append(_row("deviation from the surface (max)", ev.get("deviation_max"), None,
                         "mm"))
    cov = report.get("coverage", {})
    if cov.get("panel_coverage") is not None:
        rows.append(_row("panel coverage", cov["panel_coverage"], cov.get("target"), "-",
                         upper=False))
    cond = report.get("conditions")
    if cond:
        tol = cond.get("tolerance_rad")
        for key, name in (("developability_max_rad", "developability (Eq. 6)"),
                          ("flat_foldability_max_rad", "flat-foldability (Eq. 7)"),
                          ("planarity_max_rad", "planarity of the facets"),
                          ("kawasaki_max_rad", "Kawasaki")):
            if key in cond:
                rows.append(_row(name, cond[key], tol, "rad"))
    if "max_closure_residual" in summ:
        rows.append(_row("loop closure along the motion (max)", summ["max_closure_residual"],
                         1e-6, "model units"))
    if "fold_range_deg" in summ:
        fold = (job.get("origami") or {}).get("fold_deg")
        lo, hi = summ["fold_range_deg"]
        rows.append({"criterion": "fold angle inside the folding range of the thick panels",
                     "where": "all", "measured": fold, "limit": f"{lo:.4g} … {hi:.4g}",
                     "unit": "°", "verdict": "—" if fold is None else
                     ("pass" if lo - 1e-9 <= fold <= hi + 1e-9 else "FAIL")})
    if "collision_free" in summ:
        rows.append({"criterion": "no collision over the folding range", "where": "all",
                     "measured": "none" if summ["collision_free"] else "collision",
                     "limit": "none", "unit": "",
                     "verdict": "pass" if summ["collision_free"] else "FAIL"})
    for s in report.get("sheets", []):
        rows.append(_row("sheet utilisation", s.get("utilisation"), None, "-",
                         where=_sheet_name(report, s.get("sheet", 1))))
    return rows


def _sheet_name(report: dict[str, Any], number: int) -> str:
    stem = "layers" if "conditions" in report else "sheet"
    return f"{stem}_{int(number):02d}"


def _bytes(n: Any) -> str:
    if not isinstance(n, int):
        return "—"
    for unit, k in (("MB", 1 << 20), ("kB", 1 << 10)):
        if n >= k:
            return f"{n / k:.1f} {unit}"
    return f"{n} B"


def write_html(report: dict[str, Any], path: Path, images: list[tuple[str, str]]) -> None:
    """A self-contained page: summary, every check against its limit, the parts, the
    sheets and the pictures next to it.

    Parameters
    ----------
    report : dict
        The JSON report.
    images : list of (caption, relative path)
    """
    title = html.escape(str(report.get("job", {}).get("name", "fabkit run")))
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{title}</title>",
             f"<style>{_CSS}</style></head><body>", f"<h1>{title}</h1>"]
    summary = report.get("summary", {})
    if summary:
        parts.append("<h2>Summary</h2>" + _table([{"key": k, "value": v}
                                                  for k, v in summary.items()]))
    crit = criteria_rows(report)
    if crit:
        bad = sum(r["verdict"] == "FAIL" for r in crit)
        parts.append("<h2>Checks: measured against the limit</h2>"
                     f"<p>{len(crit)} checks, {bad} failed.</p>"
                     + _table(crit, ["criterion", "where", "measured", "limit", "unit",
                                     "verdict"]))
    notes = report.get("notes") or []
    if notes:
        parts.append("<h2>Notes</h2><ul>" + "".join(f"<li>{html.escape(str(n))}</li>"
                                                    for n in notes) + "</ul>")
    if report.get("parts"):
        parts.append("<h2>Parts (parts.csv)</h2>" + _table(report["parts"]))
    if report.get("sheets"):
        rows = [{"sheet": _sheet_name(report, s["sheet"]), "parts": s.get("parts"),
                 "utilisation": s.get("utilisation")} for s in report["sheets"]]
        parts.append("<h2>Sheets</h2>" + _table(rows))
    for key, heading in (("panels", "Panels"), ("dropped", "Pieces left out or merged"),
                         ("folding", "Folding motion")):
        val = report.get(key)
        if isinstance(val, list) and val:
            parts.append(f"<h2>{heading}</h2>" + _table(val))
    seams = (report.get("evaluation") or {}).get("seams")
    if isinstance(seams, list) and seams:
        worst = sorted(seams, key=lambda sm: -max(sm.get("gap_share") or 0.0,
                                                  sm.get("overlap_share") or 0.0))
        parts.append("<h2>Seams (widest opening or overlap first)</h2>"
                     + _table(worst, ["a", "b", "max_gap", "max_overlap", "gap_share",
                                      "overlap_share", "max_step", "coverage"]))
    for caption, rel in images:
        parts.append(f"<h3>{html.escape(caption)}</h3><img src='{html.escape(rel)}' "
                     f"alt='{html.escape(caption)}'>")
    files = [{"path": f.get("path"), "size": _bytes(f.get("bytes")), "sha256": f.get("sha256")}
             for f in report.get("files", [])]
    parts.append("<h2>Files</h2>" + _table(files, ["path", "size", "sha256"]))
    parts.append("</body></html>\n")
    path.write_text("".join(parts), encoding="utf-8")


def write_index(results: list[dict[str, Any]], path: Path) -> None:
    """The index page of a batch: one row per job with its outcome and a link to its
    report."""
    rows = []
    for r in results:
        name = html.escape(str(r.get("name")))
        link = (f"<a href='{name}/report.html'>{name}</a>" if r.get("ok") else name)
        rows.append(f"<tr><td>{link}</td>"
                    + _cell("ok" if r.get("ok") else "FAIL")
                    + f"<td>{html.escape(_fmt(r.get('files')))}</td>"
                    f"<td>{html.escape(_fmt(r.get('error')))}</td></tr>")
    ok = sum(bool(r.get("ok")) for r in results)
    text = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>fabkit batch</title>"
            f"<style>{_CSS}</style></head><body><h1>Batch: {ok} of {len(results)} jobs "
            "succeeded</h1><table><tr><th>job</th><th>outcome</th><th>files</th>"
            "<th>error</th></tr>" + "".join(rows) + "</table></body></html>\n")
    from fabkit._util.fileio import atomic_write
    with atomic_write(path, "w", encoding="utf-8") as f:
        f.write(text)
