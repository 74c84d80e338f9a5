from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosmos_lang import cli

ROOT = Path(__file__).resolve().parents[3]
FIG5 = str(ROOT / "examples" / "figure5.cos")


def test_compile_listing(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["compile", FIG5]) == 0
    out = capsys.readouterr().out
    assert "6 instructions" in out
    assert "[3] line 5: force, phase force" in out
    assert "(0, 0, -5.56028, 0, 0, 0) N, N*m [(0, 0, -20) oz]" in out


def test_compile_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["compile", "--json", FIG5]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [d["kind"] for d in data] == ["approach", "impact", "force", "force", "force", "move"]
    for d in data:
        Om, Ot = np.array(d["omega"]), np.array(d["omega_tilde"])
        assert Om.shape == (6, 6) and np.allclose(Om + Ot, np.eye(6))
        assert len(d["force_desired"]) == 6 and isinstance(d["line"], int)
    assert data[2]["duration_run_s"] == pytest.approx(0.5)
    assert data[2]["force_desired"][2] == pytest.approx(-20 * 0.27801385)
    assert data[2]["modes"]["z"] == "force" and data[2]["phase"] == "force"
    assert data[0]["termination"]["contact"]["threshold_N"] == 0.5


def test_check_ok_and_warnings(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["check", FIG5]) == 0
    assert "ok (6 instructions, 0 warnings)" in capsys.readouterr().out
    f = tmp_path / "w.cos"
    f.write_text("force z -1N\n")
    assert cli.main(["check", str(f)]) == 0
    assert "warning: force along z" in capsys.readouterr().err


def test_user_errors_exit_1_with_caret(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "bad.cos"
    f.write_text("contact z\nforce z 3in\n")
    assert cli.main(["check", str(f)]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err[0] == f"{f}:2:9: error: the force: expected a force (N, oz, lb), got a length"
    assert err[1:3] == ["    force z 3in", "            ^^^"]
    assert cli.main(["compile", str(tmp_path / "missing.cos")]) == 1
    assert "no such file" in capsys.readouterr().err


def test_usage_errors_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["compile"]) == 2
    assert cli.main(["frobnicate"]) == 2
    assert cli.main(["--help"]) == 0
    capsys.readouterr()


def test_bad_option_of_run_and_repl_shows_their_own_usage(
    capsys: pytest.CaptureFixture[str],
) -> None:
    for name, rest in (("run", ["examples/figure5.cos"]), ("repl", [])):
        assert cli.main([name, *rest, "--bogus"]) == 2
        err = capsys.readouterr().err
        assert f"usage: cosmos {name}" in err and "--bogus" in err


def test_internal_error_exit_3(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def boom(self: object, text: str, **kw: object) -> None:
        raise RuntimeError("bug")

    monkeypatch.setattr("cosmos_lang.language.compiler.Compiler.compile", boom)
    monkeypatch.delenv("COSMOS_DEBUG", raising=False)
    assert cli.main(["check", FIG5]) == 3
    err = capsys.readouterr().err
    assert "internal error" in err and "Traceback" not in err
    monkeypatch.setenv("COSMOS_DEBUG", "1")
    assert cli.main(["check", FIG5]) == 3
    assert "Traceback" in capsys.readouterr().err


def test_check_subprocess_does_not_import_the_simulator() -> None:
    code = (
        f"import sys; from cosmos_lang.cli import main; rc = main(['check', {FIG5!r}]); "
        "heavy = [m for m in ('mujoco', 'pinocchio', 'matplotlib') if m in sys.modules]; "
        "print(rc, heavy)"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=60
    )
    assert r.stdout.strip().splitlines()[-1] == "0 []", r.stdout + r.stderr


def test_run_and_repl_are_dispatched_lazily(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import argparse
    import types

    seen: list[argparse.Namespace] = []
    fake = types.ModuleType("fake")
    fake.add_arguments = lambda p: p.add_argument("--seed", type=int, default=0)  # type: ignore[attr-defined]
    fake.main = lambda args: seen.append(args) or 7  # type: ignore[attr-defined]
    monkeypatch.setattr(cli, "_optional", lambda name: fake)
    assert cli.main([]) == 7 and seen[-1].command == "repl"  # bare `cosmos` starts the repl
    assert cli.main(["run", "--seed", "3"]) == 7 and seen[-1].seed == 3
    monkeypatch.setattr(cli, "_optional", lambda name: None)
    assert cli.main(["run", "x.cos"]) == 2
    assert "cosmos run: not available yet" in capsys.readouterr().err


def test_unreadable_scripts_are_user_errors_in_words(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    binary = tmp_path / "x.cos"
    binary.write_bytes(b"\x9b\xff\x00garbage")
    bom = tmp_path / "bom.cos"
    bom.write_bytes(b"\xef\xbb\xbfmove z 1in\n")
    assert cli.main(["check", str(tmp_path)]) == 1
    assert "it is a folder, not a script" in capsys.readouterr().err
    assert cli.main(["check", str(binary)]) == 1
    assert "not a text file" in capsys.readouterr().err
    assert cli.main(["check", str(bom)]) == 0  # a UTF-8 byte-order mark is fine


def test_robots_lists_every_arm_as_a_table_and_as_json(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from runtime import robots

    assert cli.main(["robots"]) == 0
    out = capsys.readouterr().out
    for name in robots.names():
        assert name in out and robots.get(name).title in out
    assert cli.main(["robots", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [d["name"] for d in data] == list(robots.names())
    for d in data:
        r = robots.get(d["name"])
        assert d["joints"] == r.n_joints == len(d["home_deg"]) == len(d["lower_deg"])
        assert d["upper_deg"] == pytest.approx(r.upper_deg, abs=1e-4)
        assert d["home_deg"] == pytest.approx(r.home_deg, abs=1e-4)
        assert d["source"] == r.source and isinstance(d["notes"], list)
    assert [d["default"] for d in data].count(True) == 1
    xarm = str(ROOT / "examples" / "robots" / "xarm7.toml")  # a user's own arm
    assert cli.main(["robots", "--json", "ur5", xarm]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [d["joints"] for d in data] == [6, 7] and data[1]["name"] == robots.get(xarm).name
    assert cli.main(["robots", "nope"]) == 1
    assert capsys.readouterr().err.startswith("cosmos robots: unknown robot 'nope'")


@pytest.mark.parametrize("command", ["check", "compile"])
def test_robot_option_is_checked_like_run_does(
    command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from runtime import robots

    for name in robots.names():
        assert cli.main([command, "--robot", name, FIG5]) == 0
    capsys.readouterr()
    assert cli.main([command, "--robot", "puma56", FIG5]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"cosmos {command}: unknown robot 'puma56'")
    assert "did you mean 'puma560'" in err and "Traceback" not in err
    assert cli.main([command, "--robot", "/no/such/arm.toml", FIG5]) == 1
    assert "arm.toml" in capsys.readouterr().err
    xarm = str(ROOT / "examples" / "robots" / "xarm7.toml")  # a user's own arm
    assert cli.main([command, "--robot", xarm, FIG5]) == 0


def test_robot_option_checks_move_joints_against_that_arm(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from runtime import robots

    for name in robots.names():
        arm = robots.get(name)
        f = tmp_path / f"{name}.cos"
        too_far = [*arm.home_deg]
        too_far[0] = arm.upper_deg[0] + 5.0
        f.write_text("move joints (" + ", ".join(f"{v:g}" for v in too_far) + ") deg\n")
        assert cli.main(["check", "--robot", name, str(f)]) == 1
        assert "joint 1 at" in capsys.readouterr().err


def test_check_refuses_what_run_refuses_for_the_arm_of_robot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "seven.cos"
    f.write_text("robot panda\nmove joints (0, 0, 0, -90, 0, 90, 45) deg in 0.5s\n")
    assert cli.main(["check", str(f)]) == 0  # the script's own arm: seven joints
    capsys.readouterr()
    for command in ("check", "run"):
        assert cli.main([command, "--robot", "ur5", str(f), "-q"] if command == "run"
                        else [command, "--robot", "ur5", str(f)]) == 1
        err = capsys.readouterr().err
        assert f"{f}:2:" in err and "6" in err and "Traceback" not in err, err


def test_robot_and_set_together(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "lets.cos"
    f.write_text("let a = 0\nmove joints (a, 0, 0, -90, 0, 90, 45) deg in 0.5s\n")
    assert cli.main(["check", "--robot", "panda", "--set", "a=10", str(f)]) == 0
    assert cli.main(["check", "--robot", "ur5", "--set", "a=10", str(f)]) == 1
    assert f"{f}:2:" in capsys.readouterr().err
    assert cli.main(["check", "--robot", "panda", "--set", "a=200", str(f)]) == 1
    assert "joint 1 at 200 deg" in capsys.readouterr().err


def test_compile_for_another_arm_names_it_in_the_header(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["compile", FIG5, "--robot", "panda"]) == 0
    assert "; robot panda;" in capsys.readouterr().out.splitlines()[0]


def test_robots_json_has_every_key_its_docs_list(capsys: pytest.CaptureFixture[str]) -> None:
    """docs/robots.md's table of `cosmos robots --json` keys is the record's keys."""
    import re

    doc = (ROOT / "docs" / "robots.md").read_text(encoding="utf-8")
    table = doc.split("`cosmos robots --json` prints", 1)[1].split("\n\n", 2)[1]
    documented = {k for row in table.splitlines()[2:]
                  for k in re.findall(r"`([a-z_A-Z]+)`", row.split("|")[1])}
    assert cli.main(["robots", "--json"]) == 0
    records = json.loads(capsys.readouterr().out)
    assert "damper_mass_home_kg" in documented
    assert all(set(r) == documented for r in records)


def test_one_instruction_is_singular_in_the_run_s_header(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "one.cos"
    f.write_text("move z 1in\n")
    assert cli.main(["run", str(f)]) == 0
    assert f"{f}: 1 instruction, robot puma560" in capsys.readouterr().out


def test_a_spaced_unit_hint_keeps_the_sign_and_the_whole_unit(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "u.cos"
    for line, fix, carets in (("move z -2 in", "-2in", "^^^^^"),
                              ("contact z at -4 in/s", "-4in/s", "^^^^^^^"),
                              ("force z +10 oz", "+10oz", "^^^^^^")):
        f.write_text(line + "\n")
        assert cli.main(["check", str(f)]) == 1
        err = capsys.readouterr().err.splitlines()
        assert err[0].endswith(f"error: write the unit right after the number, without a "
                               f"space: {fix}")
        assert err[2].strip() == carets


def test_scenes_lists_every_scene_and_tool_as_a_table_and_as_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str],
) -> None:
    from runtime import scenes

    assert cli.main(["scenes"]) == 0
    out = capsys.readouterr().out
    for name in scenes.names():
        assert name in out and scenes.get(name).title in out
    assert "round (default)" in out and "peg" in out and "face" in out
    assert cli.main(["scenes", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [d["name"] for d in data] == list(scenes.names())
    assert [d["default"] for d in data].count(True) == 1
    f = tmp_path / "step.toml"
    f.write_text('[[body]]\nshape = "box"\nsize_mm = [200, 200, 40]\npos_mm = [0, 0, -20]\n')
    assert cli.main(["scenes", "--json", "hole", str(f)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data) == 2 and data[0]["name"] == "hole" and not data[1]["default"]
    assert cli.main(["scenes", "hol"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("cosmos scenes: unknown scene 'hol'") and "'hole'" in err


BAD_TOML = '[[body]]\nshape = "bx"\nsize_mm = [1, 1, 1]\n'


@pytest.mark.parametrize(("script", "options", "words"), [
    ("scene bad.toml\ncontact z\n", [], ":1:7: error: {dir}/bad.toml: body 1"),
    ("scene none.toml\ncontact z\n", [], ":1:7: error: {dir}/none.toml: no such scene file"),
    ("scene hole dx 7mm\ncontact z\n", [], ":1:15: error: scene hole: parameter 'dx' = 7 mm "
     "is outside its range -5..5 mm"),
    ("scene slope angle 20mm\ncontact z\n", [], ":1:19: error: the scene's angle: expected an "
     "angle"),
    ("scene slope angle 45deg\ntool face\ncontact z\n", [], ":2:1: error: scene slope: the face "
     "tool touches body 'slope' at home"),
    ("contact z\n", ["--scene", "slop"], "error: --scene slop: unknown scene 'slop'"),
    ("contact z\n", ["--scene", "{dir}/bad.toml"], "error: --scene {dir}/bad.toml: "
     "{dir}/bad.toml: body 1"),
    ("contact z\n", ["--scene", "hole", "--scene-param", "dx=9mm"],
     "error: --scene-param dx=9mm: scene hole: parameter 'dx' = 9 mm is outside its range"),
    ("contact z\n", ["--scene", "hole", "--scene-param", "dx=1"],
     "error: --scene-param dx=1: expected a length (m, cm, mm, in), got a bare number"),
    ("contact z\n", ["--scene", "slope", "--scene-param", "angle=1mm"],
     "error: --scene-param angle=1mm: expected an angle"),
    ("contact z\n", ["--scene", "slope", "--scene-param", "angle=45deg", "--tool", "face"],
     "error: --scene slope --scene-param angle=45deg --tool face: scene slope: the face tool "
     "touches body 'slope' at home"),
])
def test_a_scene_mistake_is_the_same_located_error_from_check_and_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], script: str, options: list[str],
    words: str,
) -> None:
    (tmp_path / "bad.toml").write_text(BAD_TOML)
    f = tmp_path / "t.cos"
    f.write_text(script)
    opts = [o.format(dir=tmp_path) for o in options]
    errs = []
    for command in ("check", "run"):
        extra = ["-q"] if command == "run" else []
        assert cli.main([command, str(f), *opts, *extra]) == 1
        err = capsys.readouterr().err
        assert words.format(dir=tmp_path) in err and "Traceback" not in err, err
        errs.append(err)
    assert errs[0] == errs[1]


def test_a_tool_the_option_does_not_know_is_a_usage_error(
    capsys: pytest.CaptureFixture[str],
) -> None:
    for command in ("check", "run"):
        assert cli.main([command, FIG5, "--tool", "fase"]) == 2
        assert "invalid choice: 'fase'" in capsys.readouterr().err
