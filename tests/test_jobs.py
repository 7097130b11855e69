"""Job files: validation names the key, the value and what is allowed."""

from __future__ import annotations

import pytest

from fabkit.errors import InvalidInput
from fabkit.run.jobs import load_jobs, parse_job_text

GOOD = """
name = "roof-ply"
kind = "panels"
[input]
builtin = "roof"
resolution = 41
[pattern]
method = "evolution"
width = 250
[panels]
method = "tangent-developable"
material = "plywood"
thickness = 6
[sheet]
size = [2440, 1220]
kerf = 0.2
"""


def test_good_job_parses_with_defaults():
    job = parse_job_text(GOOD)
    assert job.name == "roof-ply"
    assert job.pattern.width == 250.0
    assert job.panels.method == "tangent-developable"
    assert job.sheet.size == (2440.0, 1220.0)
    assert job.sheet.margin == 10.0  # default
    assert job.outputs.formats[0] == "dxf"
    assert job.panels.placement == "secant"         # tangent-developable: cut the surface
    assert job.pattern.direction == "auto"


@pytest.mark.parametrize(("method", "given", "placement"), [
    ("tangent-developable", None, "secant"), ("tangent-developable", "tangent", "tangent"),
    ("tangent-developable", "fit", "fit"), ("binormal", None, "tangent")])
def test_placement_defaults_to_secant_for_developables_only(method, given, placement):
    text = GOOD.replace('method = "tangent-developable"', f'method = "{method}"' + (
        f'\nplacement = "{given}"' if given else ""))
    assert parse_job_text(text).panels.placement == placement


@pytest.mark.parametrize(("text", "pattern"), [
    (GOOD.replace("width = 250", "width = -250"), r"pattern\.width: .*greater than 0.*-250"),
    (GOOD.replace("width = 250", 'width = "wide"'), r"pattern\.width: .*number.*'wide'"),
    (GOOD.replace('method = "evolution"', 'method = "magic"'), r"pattern\.method: .*'magic'"),
    (GOOD.replace("kerf = 0.2", "kerf = -1"), r"sheet\.kerf: .*greater than or equal to 0"),
    (GOOD.replace("kerf = 0.2", "curf = 1"), r"sheet\.curf: unknown key"),
    (GOOD.replace('builtin = "roof"', 'builtin = "blob"'), r"unknown built-in surface 'blob'"),
    (GOOD.replace('builtin = "roof"', 'mesh = "a.obj"\nbuiltin = "roof"'), "exactly one of"),
    (GOOD.replace('name = "roof-ply"', 'name = "roof ply!"'), r"name: .*must be 1-100 letters"),
    (GOOD + "\n[outputs]\nformats = ['dwg']\n", r"unknown format\(s\) 'dwg'; known: dxf"),
    (GOOD.replace("[input]", "[input"), "not valid TOML"),
    ('name = "x"\nkind = "panels"\n', r"needs an \[input\] table"),
    (GOOD.replace("width = 250", 'width = 250\ndirection = "sideways"'),
     r"pattern\.direction: .*'sideways'"),
    (GOOD.replace('method = "evolution"', 'method = "level-set"\ndirection = "longest"'),
     r"pattern\.direction = 'longest' sets the evolution's source"),
    (GOOD.replace("width = 250", 'width = 250\ndirection = "shortest"\nsource = "longest"'),
     "pattern.source or pattern.direction, not both"),
])
def test_bad_jobs_are_explained(text, pattern):
    with pytest.raises(InvalidInput, match=pattern):
        parse_job_text(text)


def test_batch_file_and_folder(tmp_path):
    (tmp_path / "a.toml").write_text("""
[defaults]
kind = "panels"
[defaults.input]
builtin = "roof"
[[jobs]]
name = "w200"
pattern.width = 200
[[jobs]]
name = "w300"
pattern.width = 300
""")
    jobs = load_jobs(tmp_path / "a.toml")
    assert [j.name for j in jobs] == ["w200", "w300"]
    assert [j.pattern.width for j in jobs] == [200.0, 300.0]
    assert all(j.input.builtin == "roof" for j in jobs)
    (tmp_path / "b.toml").write_text('name = "w200"\n[input]\nbuiltin = "roof"\n')
    with pytest.raises(InvalidInput, match=r"unique.*w200"):
        load_jobs(tmp_path)
    with pytest.raises(InvalidInput, match="does not exist"):
        load_jobs(tmp_path / "nope.toml")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InvalidInput, match=r"no \*\.toml"):
        load_jobs(tmp_path / "empty")


def test_paths_resolve_relative_to_job_file(tmp_path):
    (tmp_path / "j.toml").write_text('name = "m"\n[input]\nmesh = "roof.obj"\n')
    (job,) = load_jobs(tmp_path / "j.toml")
    assert job.resolve(job.input.mesh) == tmp_path / "roof.obj"
