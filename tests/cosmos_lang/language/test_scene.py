"""The scene and the tool in the language (cosmos_lang/language/check/scene.py, the
``scene``/``tool`` statements of check/setup.py): what a script and the options choose,
what the checker refuses, and the torque warning's moment rule."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from cosmos_lang.language import syntax as S  # noqa: N812 - the compiler's own short names
from cosmos_lang.language.compiler import Compiler
from cosmos_lang.language.errors import Diagnostic, LanguageError
from cosmos_lang.language.listing import render_text, to_json
from cosmos_lang.language.parser import parse, parse_partial

MM, DEG = 1e-3, math.pi / 180


def _compile(text: str, **kw: object) -> Compiler:
    c = Compiler("t.cos", **kw)  # type: ignore[arg-type]
    c.compile(text)
    return c


def _errors(text: str, **kw: object) -> list[Diagnostic]:
    with pytest.raises(LanguageError) as info:
        _compile(text, **kw)
    return [d for d in info.value.diagnostics if d.is_error]


def _warnings(text: str, **kw: object) -> list[str]:
    return [d.message for d in _compile(text, **kw).diagnostics]


def test_the_statements_parse_to_their_nodes() -> None:
    (sc, tool, sc_file, sc_quoted) = parse(
        "scene hole dx 2mm dy -1mm\ntool face\nscene parts/step.toml\nscene \"my scene.toml\"\n"
    ).statements
    assert isinstance(sc, S.SceneStmt) and sc.scene == "hole" and not sc.is_path
    assert [(p.name, p.name_span.column) for p in sc.params] == [("dx", 12), ("dy", 19)]
    assert isinstance(sc.params[1].value, S.Neg)
    assert isinstance(tool, S.ToolStmt) and tool.tool == "face"
    assert isinstance(sc_file, S.SceneStmt) and sc_file.is_path
    assert sc_file.scene == "parts/step.toml"
    assert isinstance(sc_quoted, S.SceneStmt) and sc_quoted.scene == "my scene.toml"
    # a parameter's value is an expression (a name, a difference), and 'scene' a let's name
    (_, sc2) = parse("let d = 1mm\nscene hole dx d - 0.5mm dy d\n").statements
    assert isinstance(sc2, S.SceneStmt) and [p.name for p in sc2.params] == ["dx", "dy"]
    assert isinstance(parse("let scene = 2mm\n").statements[0], S.LetStmt)


@pytest.mark.parametrize(("text", "words"), [
    ("scene", "expected the scene: a built-in scene's name (cosmos scenes) or a .toml scene file"),
    ("scene hole dx", "expected the parameter's value: a quantity with its unit such as 2mm"),
    ("scene hole 2mm", "expected a parameter's name (cosmos scenes lists them), got '2mm'"),
    ("tool", "expected the tool: round, peg or face, got the end of the line"),
])
def test_a_statement_cut_short_says_what_is_due(text: str, words: str) -> None:
    _, diags = parse_partial(text)
    assert len(diags) == 1 and diags[0].message.startswith(words), diags


def test_the_setup_holds_the_scene_its_values_in_si_and_the_tool() -> None:
    c = _compile("scene hole dx 2mm dy -0.1cm\ntool peg\ncontact z\n")
    s = c.setup
    assert (s.scene, s.tool) == ("hole", "peg")
    assert dict(s.scene_params) == pytest.approx({"dx": 2 * MM, "dy": -1 * MM})
    assert c.state.length_unit is None  # a parameter's unit is not the script's
    assert dict(_compile("scene slope angle 0.5rad\n").setup.scene_params) == {"angle": 0.5}
    default = _compile("contact z\n").setup
    assert (default.scene, default.scene_params, default.tool) == ("table", (), "round")


@pytest.mark.parametrize(("text", "column", "words", "hint"), [
    ("scene hol\n", 7, "unknown scene 'hol' (choose table, slope, hole, cylinder", "'hole'"),
    ("scene hole depht 20mm\n", 12, "scene hole has no parameter 'depht' (its parameters: "
     "diameter, depth, chamfer, dx, dy)", "'depth'"),
    ("scene hole dx 5.5mm\n", 15, "scene hole: parameter 'dx' = 5.5 mm is outside its range "
     "-5..5 mm", "offset"),
    ("scene slope angle 46deg\n", 19, "parameter 'angle' = 46 deg is outside its range 0..45 deg",
     "inclination"),
    ("scene slope angle 20mm\n", 19, "the scene's angle: expected an angle (deg, rad), got a "
     "length", None),
    ("scene cylinder radius 100\n", 23, "got a bare number", "e.g. radius 100mm"),
    ("scene hole dx 1mm dx 2mm\n", 19, "the parameter dx is given twice", None),
    ("scene table dx 1mm\n", 13, "scene table has no parameter 'dx' (its parameters: none)",
     None),
    ("scene step.toml dx 1mm\n", 17, "a scene file takes no parameters", None),
    ("tool fac\n", 6, "unknown tool 'fac' (choose round, peg, face)", "'face'"),
    ("move z 1mm\nscene hole\n", 1, "'scene' must come before any motion", "top"),
    ("move z 1mm\ntool face\n", 1, "'tool' must come before any motion", "top"),
])
def test_each_mistake_is_an_error_at_its_place(text: str, column: int, words: str,
                                               hint: str | None) -> None:
    (d,) = _errors(text)
    assert words in d.message and d.span is not None and d.span.column == column, d
    assert hint is None or (d.hint is not None and hint in d.hint), d.hint


def test_a_scene_file_is_read_relative_to_the_script_and_its_error_names_the_key(
        tmp_path: Path) -> None:
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "step.toml").write_text(
        '[[body]]\nshape = "box"\nsize_mm = [200, 200, 40]\npos_mm = [0, 0, -20]\n')
    (tmp_path / "parts" / "bad.toml").write_text('[[body]]\nshape = "bx"\nsize_mm = [1, 1, 1]\n')
    script = tmp_path / "t.cos"
    c = Compiler(str(script))
    c.compile("scene parts/step.toml\n")
    assert c.setup.scene == str(tmp_path / "parts" / "step.toml")
    with pytest.raises(LanguageError) as info:
        Compiler(str(script)).compile("scene parts/bad.toml\n")
    (d,) = info.value.diagnostics
    assert "bad.toml" in d.message and "shape" in d.message and "'box'" in d.message
    assert d.span is not None and d.span.column == 7


def test_a_failed_scene_statement_leaves_out_what_would_follow_from_it() -> None:
    # the round finger tip does not fit the default hole: but the statement failed
    (d,) = _compile_diags("scene hole dx 9mm\ncontact z\n")
    assert "outside its range" in d.message


def _compile_diags(text: str, **kw: object) -> list[Diagnostic]:
    try:
        return list(_compile(text, **kw).diagnostics)
    except LanguageError as e:
        return list(e.diagnostics)


def test_the_options_replace_the_statement_and_set_parameters_over_it() -> None:
    c = _compile("scene hole dx 2mm\ntool peg\n", scene_params=(("dy", "-1mm"),))
    assert dict(c.setup.scene_params) == pytest.approx({"dx": 2 * MM, "dy": -1 * MM})
    c = _compile("scene hole dx 2mm\n", scene_params=(("dx", "0.5mm"),))
    assert dict(c.setup.scene_params) == pytest.approx({"dx": 0.5 * MM})
    # --scene replaces the statement, its parameters included
    c = _compile("scene hole dx 2mm\n", scene="slope", tool="face")
    assert (c.setup.scene, c.setup.scene_params, c.setup.tool) == ("slope", (), "face")
    c = _compile("contact z\n", scene="hole", scene_params=(("dx", "-3mm"),), tool="peg")
    assert dict(c.setup.scene_params) == pytest.approx({"dx": -3 * MM})
    # the listing shows the run's scene and tool
    header = render_text(c.program()).splitlines()[0]
    assert "scene hole (dx -3 mm); tool peg;" in header
    assert to_json(c.program())[0]["scene"] == {"name": "hole", "parameters": {"dx": -0.003},
                                               "tool": "peg"}
    assert "scene" not in to_json(_compile("contact z\n").program())[0]


@pytest.mark.parametrize(("kw", "words", "hint"), [
    ({"scene_params": (("dz", "1mm"),)},
     "--scene-param dz=1mm: scene hole has no parameter 'dz'", None),
    ({"scene_params": (("dx", "1"),)},
     "--scene-param dx=1: expected a length (m, cm, mm, in), got a bare number",
     "--scene-param dx=1mm"),
    ({"scene_params": (("dx", "1deg"),)}, "--scene-param dx=1deg: expected a length", None),
    ({"scene_params": (("dx", "9mm"),)},
     "--scene-param dx=9mm: scene hole: parameter 'dx' = 9 mm is outside its range", "offset"),
    ({"scene_params": (("dx", "1mm +"),)}, "--scene-param dx=1mm +: '1mm +' is not a value",
     "--scene-param dx=2mm"),
    ({"scene_params": (("dx", "d"),)}, "--scene-param dx=d: unknown name 'd'", None),
])
def test_a_bad_scene_param_option_is_located_at_the_scene_statement(
        kw: dict[str, object], words: str, hint: str | None) -> None:
    (d,) = _errors("scene hole\ncontact z\n", **kw)
    assert d.message.startswith(words), d.message
    assert d.span is not None and (d.span.line, d.span.column) == (1, 1)
    assert hint is None or (d.hint is not None and hint in d.hint), d.hint


def test_a_bad_scene_or_tool_option_names_the_option() -> None:
    (d,) = _errors("contact z\n", scene="slop")
    assert d.span is None and d.message.startswith("--scene slop: unknown scene 'slop'")
    assert "did you mean 'slope'?" in d.message
    (d,) = _errors("contact z\n", scene="slope", scene_params=(("angel", "30deg"),))
    assert d.span is None and "did you mean 'angle'?" in d.message
    (d,) = _errors("contact z\n", tool="fase")
    assert d.message.startswith("--tool fase: unknown tool") and "'face'" in d.message
    (d,) = _errors("contact z\n", scene="none.toml")
    assert d.message.startswith("--scene none.toml: none.toml: no such scene file")


def test_a_tool_no_narrower_than_the_hole_is_a_warning() -> None:
    (w,) = _warnings("scene hole\ncontact z\n")  # the finger's 10 mm round tip, the 10 mm hole
    assert "the round tip (finger) is 10 mm across, no narrower than the hole (10 mm)" in w
    (w,) = _warnings("scene hole diameter 20mm\ntool face\ncontact z\n")
    assert "the face tool is 30 mm across" in w
    assert _warnings("scene hole\ntool peg\ncontact z\n") == []
    assert _warnings("scene hole diameter 12mm\nsensor finger\ncontact z\n") == []


TORQUE = "contact z\ntorque {axis} 2oz*in for 0.1s\n"


@pytest.mark.parametrize(("head", "kw", "axis", "warns"), [
    ("", {}, "rx", "the tool touches the surface at a point"),        # the round tip
    ("", {}, "rz", "the tool touches the surface at a point"),
    ("tool face\n", {}, "rx", None),                                   # a face: tangent axes
    ("tool face\n", {}, "ry", None),
    ("tool peg\n", {}, "ry", None),
    ("tool face\n", {}, "rz", "torsional friction, which needs static friction (--noslip on)"),
    ("tool face\n", {"noslip": True}, "rz", None),                     # torsion: with no-slip
    ("tool face\nscene slope\n", {}, "rz", None),                      # a scene's auto: on
    ("tool face\nscene slope\n", {"noslip": False}, "rz", "torsional friction"),
    ("", {"tool": "face"}, "rx", None),                                # --tool
    ("tool face\n", {"tool": "round"}, "rx", "the tool touches the surface at a point"),
])
def test_the_torque_warning_stays_exactly_where_the_contact_carries_no_moment(
        head: str, kw: dict[str, object], axis: str, warns: str | None) -> None:
    found = [w for w in _warnings(head + TORQUE.format(axis=axis), **kw) if "torque about" in w]
    if warns is None:
        assert found == []
    else:
        assert len(found) == 1 and warns in found[0], found


def test_a_torque_without_contact_warns_whatever_the_tool() -> None:
    (w,) = _warnings("tool face\ntorque rx 2oz*in for 0.1s\n")
    assert "no contact was made, so nothing touches the tool" in w


def test_a_scene_in_the_arm_at_home_is_refused_by_check_as_the_plant_refuses_it() -> None:
    """The plant's own verdict (runtime.scenes.clearance: a cached build elsewhere)."""
    (d,) = _errors("scene slope angle 45deg\ntool face\ncontact z\n")
    assert d.message.startswith("scene slope: the face tool touches body 'slope' at home")
    assert d.span is not None and d.span.line == 2  # the later of the two statements
    (d,) = _errors("contact z\n", scene="slope", scene_params=(("angle", "45deg"),),
                   tool="face")
    assert d.span is None and d.message.startswith(
        "--scene slope --scene-param angle=45deg --tool face: scene slope: the face tool")
    assert _compile("scene slope angle 30deg\ntool face\ncontact z\n").diagnostics == ()
    # the REPL: one statement at a time, the refusal at the statement that completes it
    c = Compiler("<repl>")
    c.compile("scene slope angle 45deg\n")
    with pytest.raises(LanguageError) as info:
        c.compile("tool face\n", first_line=2)
    assert info.value.diagnostics[0].span is not None
    assert info.value.diagnostics[0].span.line == 2
    assert c.setup.tool == "round"  # a failed compile changes nothing
