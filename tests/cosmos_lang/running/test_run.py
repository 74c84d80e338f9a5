"""`cosmos run`: output, options, files written only when asked, exit codes, golden summaries."""

from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cosmos_lang.cli import main as cosmos
from cosmos_lang.language.compiler import Compiler
from cosmos_lang.running.session import Session, SessionOptions
from cosmos_lang.running.summary import golden_text, summarize
from runtime.instructions import Sensor

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples"
GOLDEN = ROOT / "tests" / "golden" / "run"
SHORT = "contact z at -4in/s with damping for 0.05s\nforce z -20oz for 0.1s\n"


@pytest.fixture
def short(tmp_path: Path) -> Path:
    p = tmp_path / "short.cos"
    p.write_text(SHORT)
    return p


def files_in(d: Path) -> set[str]:
    return {str(p.relative_to(d)) for p in d.rglob("*")}


def test_figure5_prints_statements_and_summary_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    before = files_in(tmp_path)
    code = cosmos(["run", str(EXAMPLES / "figure5.cos")])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert files_in(tmp_path) == before
    lines = out.splitlines()
    # one line per statement as it ends: line number, text, how it ended
    assert any(line.split()[:2] == ["5", "force"] and "duration" in line for line in lines)
    assert any("contact" in line and "travel" in line for line in lines)
    assert "force steps" in out and "rise ms" in out and "error oz" in out
    assert "error N" in out and "set N" in out and "-11.121" in out  # -40 oz in N too
    assert "impact peak" in out and "bounces 0" in out and "real-time factor" in out
    assert "servo 200 Hz" in out
    assert "not at its set-point" not in out  # every step of Figure 5 gets there


OFF_SETPOINT = "rates servo 50Hz\ncontact z with damping\nforce z -10N for 1s\n"
"""Ends 0.5–1 N off its set-point (at 50 Hz joint friction holds the force loop off it;
the checker warns at the rates line): before, a silent "ok" (issue 9.4)."""


def test_a_statement_ending_off_its_setpoint_is_reported(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    p, js = tmp_path / "off.cos", tmp_path / "off.json"
    p.write_text(OFF_SETPOINT)
    assert cosmos(["run", str(p), "-q", "--summary-json", str(js)]) == 0  # it completed
    out = " ".join(capsys.readouterr().out.split())
    assert "warning: line 3 (force z -10N for 1s) ended (duration) with z at -" in out
    assert "wanted -10.000 N" in out and "not at its set-point" in out
    data = json.loads(js.read_text())
    (off,) = data["off_setpoint"]
    assert off["line"] == 3 and off["axis"] == "z" and off["unit"] == "N"
    assert abs(off["got"] - off["want"]) > off["tolerance"] and off["want"] == -10.0
    assert off["tolerance"] == 0.5 and off["ended"] == "duration"
    assert any("not at its set-point" in w for w in data["warnings"])
    js5 = tmp_path / "f5.json"
    assert cosmos(["run", str(EXAMPLES / "figure5.cos"), "-q", "--summary-json", str(js5)]) == 0
    data5 = json.loads(js5.read_text())
    assert data5["off_setpoint"] == [] and data5["warnings"] == []


def test_outputs_when_asked(tmp_path: Path, short: Path,
                            capsys: pytest.CaptureFixture[str]) -> None:
    trace, js, png = tmp_path / "t.csv", tmp_path / "s.json", tmp_path / "p.png"
    code = cosmos(["run", str(short), "--trace", str(trace), "--summary-json", str(js),
                   "--plot", str(png)])
    assert code == 0, capsys.readouterr().err
    with open(trace, newline="") as fh:
        rows = list(csv.reader(fh))
    header = [h.split("[")[0] for h in rows[0]]
    for col in ("t", "x", "y", "z", "fx", "fy", "fz", "fx_d", "fy_d", "fz_d", "phase", "line"):
        assert col in header
    assert {"t", "x", "y", "z", "fx", "fy", "fz", "fx_d", "fy_d", "fz_d", "phase", "line"} <= set(
        rows[0])
    ticks = len(rows) - 1
    data = json.loads(js.read_text())
    assert data["ticks"] == ticks
    assert data["ok"] is True and data["contact"] is True
    plant = data["plant"]
    for key in ("sensor", "k_sensor_N_m", "k_env_N_m", "servo_rate_hz", "dynamics_rate_hz",
                "friction", "seed", "latency_periods"):
        assert key in plant
    assert data["steps"][0]["setpoint_N"] == pytest.approx(-20 * 0.27801385)
    assert data["force_unit"] == {"name": "oz", "N": 0.27801385}
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_options_override_the_script(tmp_path: Path, short: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    js = tmp_path / "s.json"
    code = cosmos(["run", str(short), "--sensor", "wrist", "--friction", "off", "--seed", "3",
                   "--latency", "1", "--servo-rate", "250", "--dynamics-rate", "125Hz",
                   "--k-env", "5e5", "--deadband", "0.05", "--summary-json", str(js), "-q"])
    capsys.readouterr()
    plant = json.loads(js.read_text())["plant"]
    assert code in (0, 1)  # the wrist at these settings may fault; the set-up is what counts
    assert plant["sensor"] == "wrist" and plant["friction"] is False and plant["seed"] == 3
    assert plant["latency_periods"] == 1
    assert plant["servo_rate_hz"] == 250 and plant["dynamics_rate_hz"] == 125
    assert plant["k_env_N_m"] == 5e5
    assert plant["deadband_fraction"] == 0.05


def test_every_plant_knob_with_a_flag_is_an_option_of_cosmos_run() -> None:
    """`cosmos run`'s simulation options are runtime.knobs' (flag, values, destination)."""
    import argparse

    from cosmos_lang.running.command import add_arguments, knob_options
    from runtime.instructions import Sensor
    from runtime.knobs import KNOBS

    p = argparse.ArgumentParser()
    add_arguments(p)
    given = {"servo_rate": "250Hz", "dynamics_rate": "125", "sensor": "wrist", "robot": "ur5",
             "friction": "off", "seed": "3", "noise": "0.1N", "k_sensor": "1e5",
             "k_env": "5e5", "deadband": "0.05", "torque_loop_gain": "10", "latency": "1",
             "scene": "hole", "scene_param": "dx=2mm", "tool": "peg", "noslip": "on"}
    assert set(given) == {k.name for k in KNOBS.values() if k.flag is not None}
    argv = ["x.cos", *(w for n, v in given.items() for w in (KNOBS[n].flag or "", v))]
    o = SessionOptions(**knob_options(p.parse_args(argv)))
    assert (o.servo_rate_hz, o.dynamics_rate_hz, o.sensor, o.robot, o.friction, o.seed) == (
        250.0, 125.0, Sensor.WRIST, "ur5", False, 3)
    assert (o.noise_N, o.k_sensor_N_m, o.k_env_N_m, o.deadband_fraction, o.torque_loop_gain,
            o.latency_periods) == (0.1, 1e5, 5e5, 0.05, 10.0, 1)
    assert (o.scene, o.scene_params, o.tool, o.friction_noslip) == (
        "hole", (("dx", "2mm"),), "peg", True)
    assert knob_options(p.parse_args(["x.cos"])) == {}  # not given: the session's defaults


def test_compile_error_exit_1_with_caret(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.cos"
    bad.write_text("contact z at -4in/s\nforce z -20 for 0.5s\n")
    trace = tmp_path / "t.csv"
    code = cosmos(["run", str(bad), "--trace", str(trace)])
    out, err = capsys.readouterr()
    assert code == 1
    assert f"{bad}:2:" in err and "^" in err
    assert not trace.exists()  # nothing ran
    assert "force steps" not in out


def test_fault_exit_1_after_safe_stop_and_trace_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    trace = tmp_path / "t.csv"
    code = cosmos(["run", str(EXAMPLES / "nocontact.cos"), "--trace", str(trace)])
    out, err = capsys.readouterr()
    assert code == 1
    text = (EXAMPLES / "nocontact.cos").read_text().splitlines()
    line = next(i for i, t in enumerate(text, 1) if t.startswith("contact x"))
    assert f"nocontact.cos:{line}:1: fault: no contact within 20.0 mm" in err
    assert "contact x at 1in/s within 20mm" in err  # the script line
    assert "stopped safely" in err
    assert trace.exists() and len(trace.read_text().splitlines()) > 100
    assert "fault" in out  # the statement line says how it ended


@pytest.mark.parametrize(
    "argv",
    [
        ["--servo-rate", "abc"],
        ["--servo-rate", "-5"],
        ["--latency", "-1"],
        ["--friction", "maybe"],
        ["--deadband", "1.5"],
        ["--deadband", "x"],
        ["--sensor", "toe"],
        ["--servo-rate", "333"],  # not a whole number of physics steps
        ["--trace", "/no/such/folder/t.csv"],
    ],
)
def test_bad_usage_exit_2(argv: list[str], short: Path,
                          capsys: pytest.CaptureFixture[str]) -> None:
    assert cosmos(["run", str(short), *argv]) == 2
    assert capsys.readouterr().err.strip()


def test_missing_file_exit_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cosmos(["run", str(tmp_path / "nope.cos")]) == 1
    assert "no such file" in capsys.readouterr().err


def test_view_without_display_says_why_and_runs(
    short: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code = cosmos(["run", str(short), "--view", "-q"])
    err = capsys.readouterr().err
    assert code == 0
    assert "viewer" in err and "DISPLAY" in err


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_video_headless(tmp_path: Path, short: Path) -> None:
    video = tmp_path / "v.mp4"
    p = subprocess.run(
        [sys.executable, "-m", "cosmos_lang.cli", "run", str(short), "--video", str(video)],
        capture_output=True, text=True, env=_env(), cwd=tmp_path, timeout=120,
    )
    if p.returncode == 1 and "cannot render offscreen" in p.stderr:
        pytest.skip(p.stderr.strip())  # no EGL/OSMesa here: the message is the feature
    assert p.returncode == 0, p.stderr
    assert video.stat().st_size > 1000
    assert "frames" in p.stdout


def test_progress_on_a_terminal(short: Path) -> None:
    pexpect = pytest.importorskip("pexpect")
    child = pexpect.spawn(
        sys.executable, ["-m", "cosmos_lang.cli", "run", str(short)],
        env=_env(), cwd=str(ROOT), timeout=60, dimensions=(40, 140), encoding="utf-8",
    )
    child.expect(pexpect.EOF)
    child.close()
    out = child.before
    assert child.exitstatus == 0, out
    assert "force steps" in out
    assert "\x1b[" in out  # rich drew on the terminal (the transient bar, colours)


def test_realtime_is_paced_to_the_wall_clock(short: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    js = tmp_path / "s.json"
    assert cosmos(["run", str(short), "--realtime", "-q", "--summary-json", str(js)]) == 0
    capsys.readouterr()
    data = json.loads(js.read_text())
    assert data["wall_s"] >= 0.95 * data["sim_s"]
    assert data["real_time_factor"] <= 1.05


def test_max_time_stops_and_says_so(short: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cosmos(["run", str(short), "--max-time", "0.05", "-q"]) == 0
    assert "time limit" in capsys.readouterr().err


def test_ctrl_c_stops_cleanly(tmp_path: Path) -> None:
    pexpect = pytest.importorskip("pexpect")
    long = tmp_path / "long.cos"
    long.write_text("contact z at -2in/s\nforce z -20oz for 30s\n")
    child = pexpect.spawn(
        sys.executable, ["-m", "cosmos_lang.cli", "run", str(long), "--realtime"],
        env=_env(), cwd=str(ROOT), timeout=60, dimensions=(40, 140), encoding="utf-8",
    )
    child.expect("force")  # the contact line has printed: the arm is pressing
    child.sendintr()
    child.expect(pexpect.EOF)
    child.close()
    out = child.before
    assert child.exitstatus == 130, out
    assert "interrupted by the user" in out and "stopped safely" in out
    plain = re.sub(r"\x1b\[[0-9;]*m", "", out)  # (the colours split the words)
    assert re.search(r"\binterrupted at t = ", plain), plain  # the word, then its figures
    assert "Traceback" not in out


# --- golden summaries ---------------------------------------------------------------

GOLDEN_EXAMPLES = ["figure5.cos", "slide.cos", "tilted.cos", "nocontact.cos"]


@pytest.mark.parametrize("name", GOLDEN_EXAMPLES)
def test_golden_summary(name: str, golden: object) -> None:
    path = EXAMPLES / name
    compiler = Compiler(f"examples/{name}")
    compiler.compile(path.read_text())
    session = Session(SessionOptions(), file=f"examples/{name}")
    result = session.execute(compiler.program(), handle_sigint=False)
    text = golden_text(summarize(session, result))
    golden.check(text, GOLDEN / (Path(name).stem + ".summary"))  # type: ignore[attr-defined]


def test_impact_peak_of_an_unguarded_touch_ignores_the_payload_inertia() -> None:
    # The wrist's 1.36 kg reads ~1 N while the arm accelerates: that is no contact, so
    # the peak is the collision's (the sensor's full range), not an early m·a reading.
    session = Session(SessionOptions(servo_rate_hz=500))
    result = session.execute("sensor wrist\nmove z -2in", handle_sigint=False)
    assert result.fault is not None
    s = summarize(session, result)
    assert s.impact_peak_N > 100.0


def test_robot_option_names_the_arm_everywhere(tmp_path: Path, short: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    from runtime import robots

    js, trace = tmp_path / "s.json", tmp_path / "t.csv"
    for name in robots.names():
        arm = robots.get(name)
        code = cosmos(["run", str(short), "--robot", name, "-q", "--summary-json", str(js),
                       "--trace", str(trace)])
        out = capsys.readouterr().out
        assert code == 0
        assert f"robot {name}" in out and arm.title in out  # the header and the summary
        data = json.loads(js.read_text())
        assert data["robot"] == name and data["plant"]["robot"] == name
        assert data["plant"]["joints"] == arm.n_joints
        header = trace.read_text().splitlines()[0].split(",")
        assert [h for h in header if h.startswith("q")] == [
            f"q{i}" for i in range(1, arm.n_joints + 1)]


def test_bad_robot_is_a_user_error_before_anything_runs(
    short: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for bad in ("pumma", "/no/such/arm.toml"):
        assert cosmos(["run", str(short), "--robot", bad]) == 1
        cap = capsys.readouterr()
        assert "cosmos run:" in cap.err and bad in cap.err and "Traceback" not in cap.err
        assert "instructions" not in cap.out  # refused before the run's header


def test_a_saturated_sensor_has_one_full_range_figure(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """An impact the finger clips: the clipped peak and the full-range line give the one
    reading the sensor has there (5.5 lb in whole 2 g counts, 24.458 N)."""
    import re

    from runtime.sensors import sensor_spec

    f = tmp_path / "hit.cos"
    f.write_text("contact z at -4in/s\nfree x for 0.2s\n")
    assert cosmos(["run", str(f), "--servo-rate", "200"]) == 0
    out = capsys.readouterr().out
    peak = re.search(r"impact peak ≥ ([0-9.]+) N \(clipped", out)
    full = re.search(r"sensor at its full range, ([0-9.]+) N,", out)
    assert peak and full, out
    reading = sensor_spec(Sensor.FINGER).full_range_reading_N
    assert peak.group(1) == full.group(1) == f"{reading:.3f}"


def test_the_impact_peak_is_one_number_on_its_line_and_in_the_summary() -> None:
    """Issue 18 item 4: Figure 5's impact line said "peak 83.46 oz" (‖F‖, with the 18 oz
    the tool's friction on the surface adds sideways), the summary "impact peak 81.48 oz"
    (along the approach). Both are now the force along the contact during the impact."""
    import numpy as np

    from cosmos_lang.language.units import OZ_N
    from runtime.instructions import Kind

    compiler = Compiler("examples/figure5.cos")
    compiler.compile((EXAMPLES / "figure5.cos").read_text())
    session = Session(SessionOptions(), file="examples/figure5.cos")
    result = session.execute(compiler.program(), handle_sigint=False)
    (impact,) = [st for st in result.statements if st.kind is Kind.IMPACT]
    s = summarize(session, result)
    assert s.impact_peak_N == impact.peak_force_N
    # along the contact (−z): the norm's sideways part is not in it
    tr = session.trace.columns("t", "fx", "fy", "fz", "line", start=result.trace_start)
    during = tr["line"] == impact.source.line
    fz = np.abs(tr["fz"][during])
    norm = np.hypot(np.hypot(tr["fx"][during], tr["fy"][during]), tr["fz"][during])
    assert impact.peak_force_N == pytest.approx(float(np.max(fz)))
    assert float(np.max(norm)) > impact.peak_force_N + OZ_N
