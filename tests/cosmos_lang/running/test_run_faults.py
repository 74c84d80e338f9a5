"""`cosmos run`: honest summaries (sensor saturation, a clipped peak as a lower bound), a
fault's cause, `--inject`, and what the run refuses before the first tick (issue 9.3–9.6)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from cosmos_lang.cli import main as cosmos

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples"
# The finger at 4 in/s, no impact phase, at 125 Hz: clipped at 24.46 N for about 24 ms.
CLIP = "sensor finger\nrates servo 125Hz\ncontact z at -4in/s\nforce z -20oz for 0.2s\n"
# An impact over `limit force` right after an undamped contact (issue 9.5).
CAUSE = "sensor finger\nrates servo 200Hz\nlimit force 3lb\ncontact z at -4in/s\n" \
        "force z -20oz for 0.3s\n"


def flat(text: str) -> str:
    """The text with rich's line wrapping undone."""
    return " ".join(text.split())


def script(tmp_path: Path, text: str, name: str = "s.cos") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_a_clipped_impact_peak_reads_as_a_lower_bound(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    js, png = tmp_path / "s.json", tmp_path / "p.png"
    code = cosmos(["run", str(script(tmp_path, CLIP)), "-q", "--summary-json", str(js),
                   "--plot", str(png)])
    out, err = capsys.readouterr()
    out = flat(out)
    assert code == 0, err
    assert "impact peak ≥ 87.97 oz" in out and "clipped" in out
    assert "sensor at its full range" in out and "allowed 30 ms at a stretch" in out
    d = json.loads(js.read_text())
    assert d["impact_peak_is_lower_bound"] is True
    assert d["sensor_saturation_allowance_s"] == pytest.approx(0.03)
    (iv,) = d["sensor_saturation"]
    # within the allowance, which the loop counts in whole ticks: round(30 ms / 8 ms) = 4
    # at 125 Hz, 32 ms (the takeover's unloading ramp holds the press 32 ms, 24 before)
    assert 0.010 < iv["duration_s"] <= round(0.030 / 0.008) * 0.008 + 1e-9
    assert iv["end_s"] - iv["start_s"] == pytest.approx(iv["duration_s"])
    assert png.stat().st_size > 0


def test_an_unclipped_peak_is_no_lower_bound(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    js = tmp_path / "s.json"
    assert cosmos(["run", str(EXAMPLES / "figure5.cos"), "-q", "--summary-json", str(js)]) == 0
    out = capsys.readouterr().out
    d = json.loads(js.read_text())
    assert d["impact_peak_is_lower_bound"] is False and d["sensor_saturation"] == []
    assert "≥" not in out and "full range" not in out


def test_an_impact_fault_is_located_at_the_contact(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    js = tmp_path / "s.json"
    p = script(tmp_path, CAUSE)
    assert cosmos(["run", str(p), "-q", "--summary-json", str(js)]) == 1
    out, err = capsys.readouterr()
    out, err = flat(out), flat(err)
    assert f"{p}:4:1: fault: sensed force" in err and "impact of this contact" in err
    assert "while running line 5: force z -20oz for 0.3s" in err
    assert "caused by the contact of line 4" in out
    d = json.loads(js.read_text())
    assert (d["fault_line"], d["fault_cause_line"]) == (5, 4)
    assert d["fault_cause_text"] == "contact z at -4in/s"


@pytest.mark.parametrize("spec, words", [
    ("bogus@1", "valid kinds: sensor-freeze, sensor-spike=F"),
    ("torque-loss@1=0", "1..n"),
    ("torque-loss@1=9", "the arm has 6 joints"),
    ("sensor-spike@0.5", "needs a value"),
])
def test_bad_inject_is_a_usage_error(spec: str, words: str, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert cosmos(["run", str(EXAMPLES / "figure5.cos"), "--inject", spec]) == 2
    err = capsys.readouterr().err
    assert "--inject" in err and words in err


def test_inject_ends_in_a_located_fault_naming_the_joint(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trace = tmp_path / "t.csv"
    code = cosmos(["run", str(EXAMPLES / "figure5.cos"), "-q", "--inject",
                   "torque-loss@0.6=2", "--inject", "sensor-spike@0.5=20",
                   "--trace", str(trace)])
    err = capsys.readouterr().err
    err = flat(err)
    assert code == 1
    assert "figure5.cos:5:1: fault: joint 2 does not follow its torque" in err
    # the 20 N spike less the reading's own change in that tick (the impact transition's
    # holding force moves it by a few hundredths)
    assert re.search(r"warning: a force reading (19\.9\d|20\.0\d) N off the last one at "
                     r"t = 0\.500 s", err), err
    # The stop cannot hold joint 2 (issue 9.6): the message says so, not "stopped safely".
    assert "the arm was NOT fully stopped: joint 2 is not under control" in err
    assert "the other joints were told to hold the pose" in err
    assert "stopped safely" not in err and trace.exists()


def test_the_header_shows_the_dynamics_rate_used(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    js = tmp_path / "s.json"
    p = script(tmp_path, "rates servo 125Hz\nmove z 1mm\n")
    assert cosmos(["run", str(p), "--summary-json", str(js)]) == 0
    out = capsys.readouterr().out
    header, setup = flat(out.split("\n\n")[0]), flat(out.splitlines()[-1])
    assert "1 instruction, robot puma560, sensor finger, servo 125 Hz, dynamics 125 Hz" in header
    assert "servo 125 Hz, dynamics 125 Hz" in setup  # the summary's set-up
    d = json.loads(js.read_text())
    assert (d["plant"]["servo_rate_hz"], d["plant"]["dynamics_rate_hz"]) == (125.0, 125.0)


def test_an_option_clashing_with_the_scripts_rates_is_refused_before_anything_runs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trace = tmp_path / "t.csv"
    p = script(tmp_path, "rates servo 200Hz dynamics 100Hz\nmove z 1mm\n")
    assert cosmos(["run", str(p), "--servo-rate", "125", "--trace", str(trace)]) == 2
    err = flat(capsys.readouterr().err)
    assert "--servo-rate 125 with the script's `rates servo 200Hz dynamics 100Hz`" in err
    assert f"({p}:1)" in err and "must divide the 125 Hz servo rate" in err
    assert not trace.exists()


def test_the_impact_statement_line_marks_a_clipped_peak(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = script(tmp_path, "sensor finger\nrates servo 125Hz\n"
                         "contact z at -4in/s with damping for 0.1s\nforce z -20oz for 0.2s\n")
    assert cosmos(["run", str(p)]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if " impact " in ln)
    assert "peak ≥ " in line
