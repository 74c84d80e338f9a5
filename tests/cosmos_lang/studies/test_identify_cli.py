"""`cosmos identify` (cosmos_lang/identify.py): the printed fit and its JSON."""

from __future__ import annotations

import json

import pytest

from cosmos_lang.cli import main as cosmos


def test_identify_json_has_the_keys(capsys: pytest.CaptureFixture[str]) -> None:
    assert cosmos(["identify", "--json", "--friction", "off"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["resonance_hz"] is None  # the finger: no mode
    assert data["k_e_N_m"] == pytest.approx(data["plant"]["k_e_N_m"], rel=0.1)
    assert data["m_eff_kg"] == pytest.approx(data["plant"]["m_eff_kg"], rel=0.1)
    assert data["sigma"]["k_e_N_m"] > 0


def test_identify_prints_each_figure_with_its_uncertainty(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert cosmos(["identify", "--sensor", "wrist"]) == 0
    out = capsys.readouterr().out
    for name in ("k_e", "m_eff", "resonance"):
        line = next(ln for ln in out.splitlines() if ln.startswith(name))
        assert "±" in line and "plant:" in line


@pytest.mark.parametrize("argv", [["--sensor", "toe"], ["--servo-rate", "333"]])
def test_identify_bad_usage_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert cosmos(["identify", *argv]) == 2
    assert capsys.readouterr().err.strip()


def test_identify_on_another_arm(capsys: pytest.CaptureFixture[str]) -> None:
    assert cosmos(["identify", "--robot", "panda", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["m_eff_kg"] == pytest.approx(data["plant"]["m_eff_kg"], rel=0.1)
    assert cosmos(["identify", "--robot", "nosuch"]) == 1
    assert "unknown robot" in capsys.readouterr().err


@pytest.mark.parametrize(("argv", "words"), [
    (["--scene", "slop"], "--scene slop: unknown scene 'slop'"),
    (["--scene", "hole", "--scene-param", "dx=9mm"],
     "--scene-param dx=9mm: scene hole: parameter 'dx' = 9 mm is outside its range"),
])
def test_identify_checks_the_scene_options_as_run_does(
        argv: list[str], words: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cosmos(["identify", *argv]) == 1
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
