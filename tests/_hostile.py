"""Hostile command-line inputs of issue #27 items 8-9, made by scripts (nothing is checked
in): each exits 2 with one ``error:`` line."""

from __future__ import annotations

import json
from pathlib import Path

SQ = ('<rect x="0" y="0" width="100" height="100" stroke="#000000" fill="none"/>'
      '<line x1="0" y1="0" x2="100" y2="100" stroke="#ff0000"/>')
FOLD = {"file_spec": 1.2, "frame_unit": "mm",
        "vertices_coords": [[0, 0], [80, 0], [80, 60], [0, 60]],
        "edges_vertices": [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]],
        "edges_assignment": ["B", "B", "B", "B", "V"],
        "faces_vertices": [[0, 1, 2], [0, 2, 3]]}
GEN = "miura:rows=2,cols=2,a=80,b=60"


def _svg(d: Path, name: str, body: str,
         attrs: str = 'width="100mm" height="100mm" viewBox="0 0 100 100"') -> str:
    p = d / name
    p.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" {attrs}>{body}</svg>')
    return str(p)


def _text(d: Path, name: str, text: str) -> str:
    p = d / name
    p.write_text(text)
    return str(p)


#: case name -> substring the error line must hold
NEEDLE = {
    "rows=nan": "rows", "rows=inf": "rows", "kerf 1e300": "kerf",
    "thickness 1e-300": "thickness", "deep svg g": "nested too deeply",
    "deep fold": "nested too deeply", "fold 5000 digits": "more than 4300 digits",
    "fold 1e308": "magnitude 1e+308", "fold frame_unit 5": "units",
    "job named batch.json": "'batch.json' is reserved", "width = true": "pattern.width",
}
#: read without an error where the CLI gives the units (the drawing is taken as drawn);
#: load_svg without units refuses the two viewBox cases (tests/test_reliability.py)
READ_AS_DRAWN = ("viewBox 0 0", "viewBox 0 0 0 0", "width emm")


def argv(name: str, d: Path) -> list[str]:
    """The command line of case ``name`` with its files written into ``d``."""
    f = json.dumps(FOLD)
    if name == "rows=nan":
        return ["origami", "--generate", "miura:rows=nan,cols=3,a=80,b=60"]
    if name == "rows=inf":
        return ["origami", "--generate", "miura:rows=inf,cols=3,a=80,b=60"]
    if name == "kerf 1e300":
        return ["origami", "--generate", GEN, "--kerf", "1e300"]
    if name == "thickness 1e-300":
        return ["origami", "--generate", GEN, "--thickness", "1e-300"]
    if name == "deep svg g":
        return ["origami", _svg(d, "deep.svg", "<g>" * 5000 + SQ + "</g>" * 5000)]
    if name == "deep fold":
        return ["origami", _text(d, "deep.fold",
                                 '{"vertices_coords": ' + "[" * 100000 + "]" * 100000 + "}")]
    if name == "viewBox 0 0":
        return ["origami", _svg(d, "vb2.svg", SQ, 'width="100mm" viewBox="0 0"')]
    if name == "viewBox 0 0 0 0":
        return ["origami", _svg(d, "vb4.svg", SQ, 'width="100mm" viewBox="0 0 0 0"')]
    if name == "width emm":
        return ["origami", _svg(d, "emm.svg", SQ, 'width="emm" viewBox="0 0 100 100"')]
    if name == "fold 5000 digits":
        return ["origami", _text(d, "digits.fold",
                                 f.replace("[80, 0]", "[" + "8" * 5000 + ", 0]", 1))]
    if name == "fold 1e308":
        big = json.loads(f)
        big["vertices_coords"][1] = [1e308, 0]
        return ["origami", _text(d, "e308.fold", json.dumps(big))]
    if name == "fold frame_unit 5":
        fu = json.loads(f)
        fu["frame_unit"] = 5
        return ["origami", _text(d, "fu5.fold", json.dumps(fu))]
    if name == "evolution one triangle":
        return ["panels", _text(d, "tri.obj", "v 0 0 0\nv 100 0 0\nv 0 100 0\nf 1 2 3\n"),
                "--width", "10"]
    if name == "job named batch.json":
        return ["run", _text(d, "bj.toml", f'name = "batch.json"\nkind = "origami"\n'
                                          f'[origami]\ngenerate = "{GEN}"\n')]
    if name == "width = true":
        return ["run", _text(d, "wt.toml", 'name = "w"\nkind = "panels"\nbuiltin = "saddle"\n'
                                          '[pattern]\nwidth = true\n')]
    raise KeyError(name)
