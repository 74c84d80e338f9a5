"""Scripts run over the driver (``cosmos run --connect``, ``runtime.hardware.Hardware``)
against the protocol-level harness (fr3_server.py in a subprocess, its force sensor over
RDT): Figure 5 over the driver compared with the same script on the simulated FR3 plant,
a motion-only script, Ctrl-C mid-press, a killed server, an injected missed deadline, a
bad host, and the error without pylibfranka.

Each test has a server of its own: the arm starts at home, as the simulation does.
franky-sim enforces no torque rate (its README): the Figure 5 comparison runs without
the driver's rate limit and says so (docs/hardware.md: what the limit does to the impact
on a real arm)."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from cosmos_lang.running.session import Session, SessionOptions
from cosmos_lang.running.summary import summarize
from runtime.drivers.franka import DriverLimits
from tests.hardware.harness import Harness, serving

ROOT = Path(__file__).resolve().parents[2]
FIGURE5 = (ROOT / "examples" / "figure5.cos").read_text()
UNLIMITED_RATE = DriverLimits(torque_rate_Nm_s=1e9, missed_allowed=10**9)
"""franky-sim's own: no torque-rate limit; a loaded shared machine may miss a cycle at an
instruction's start (counted in the summary, not a fault here)."""
LENIENT = DriverLimits(missed_allowed=10**9)


@pytest.fixture
def server() -> Iterator[Harness]:
    with serving() as h:
        yield h


def connected(h: Harness, limits: DriverLimits = LENIENT, ft: bool = True) -> Session:
    return Session(SessionOptions(
        connect=f"franka://{h.robot_host}",
        ft=f"netft://{h.netft_host}:{h.netft_port}" if ft else None,
        driver_limits=limits))


def step_figures(session: Session, text: str) -> tuple[object, object]:
    result = session.execute(text, handle_sigint=False)
    return result, summarize(session, result)


def test_figure5_over_the_driver_matches_the_simulated_fr3(server: Harness) -> None:
    hw = connected(server, UNLIMITED_RATE)
    try:
        r_hw, s_hw = step_figures(hw, FIGURE5)
        report = hw.simulation.report()
    finally:
        hw.close()
    sim = Session(SessionOptions(robot="fr3", servo_rate_hz=1000.0))
    r_sim, s_sim = step_figures(sim, FIGURE5)
    assert r_hw.ok, r_hw.fault  # type: ignore[attr-defined]
    assert r_sim.ok, r_sim.fault  # type: ignore[attr-defined]
    assert report["sensor"]["accepted"] > 0 and report["sensor"]["dropped"] == 0
    steps_hw = {st.line: st for st in s_hw.steps}  # type: ignore[attr-defined]
    steps_sim = {st.line: st for st in s_sim.steps}  # type: ignore[attr-defined]
    assert steps_hw.keys() == steps_sim.keys() == {5, 6, 7}
    for line, a in steps_hw.items():
        b = steps_sim[line]
        assert abs(a.final_N - b.final_N) <= 0.2 * abs(b.final_N), line
        assert abs(a.final_N - a.setpoint_N) <= 0.2 * abs(a.setpoint_N), line
        if b.rise_time_s is not None:
            assert a.rise_time_s is not None
            assert b.rise_time_s / 2 <= a.rise_time_s <= 2 * b.rise_time_s, line
    assert s_hw.bounces == 0  # type: ignore[attr-defined]


def test_a_motion_only_script_moves_and_ends_held(server: Harness) -> None:
    s = connected(server, ft=False)
    try:
        r, _ = step_figures(s, "move z 2cm\nmove x 1cm\n")
        assert r.ok, r.fault  # type: ignore[attr-defined]
        assert any("estimate" in n for n in r.notes)  # type: ignore[attr-defined]
        rows = slice(r.trace_start, r.trace_end)  # type: ignore[attr-defined]
        x, z = s.trace.column("x")[rows], s.trace.column("z")[rows]
        assert abs((z[-1] - z[0]) - 0.02) < 1e-3 and abs((x[-1] - x[0]) - 0.01) < 1e-3
        _, qd = s.simulation.driver.observe()
        assert np.max(np.abs(qd)) < 0.01  # held still by the robot after the run
    finally:
        s.close()


def test_ctrl_c_mid_press_stops_held_with_the_trace_kept(server: Harness) -> None:
    s = connected(server, UNLIMITED_RATE)
    try:
        s.simulation  # noqa: B018 - connect before the timer starts
        timer = threading.Timer(0.6, s.interrupt)
        timer.start()
        r, _ = step_figures(s, "contact z at -4in/s\nforce z -20oz for 3s\n")
        timer.join()
        assert r.fault is not None and r.fault.kind == "interrupted"  # type: ignore[attr-defined]
        assert r.trace_end - r.trace_start > 400  # type: ignore[attr-defined]
        _, qd = s.simulation.driver.observe()
        assert np.max(np.abs(qd)) < 0.01
    finally:
        s.close()


def test_a_killed_server_is_a_located_lost_connection(server: Harness) -> None:
    s = connected(server, UNLIMITED_RATE)
    try:
        s.simulation  # noqa: B018
        threading.Timer(0.5, server.proc.kill).start()
        r, _ = step_figures(s, "move z 1cm\nforce z -10oz for 5s\n")
        f = r.fault  # type: ignore[attr-defined]
        assert f is not None and f.kind == "connection_lost", f
        assert f.source is not None and f.source.line in (1, 2)
        assert r.trace_end - r.trace_start > 100  # type: ignore[attr-defined]
    finally:
        s.close()


def test_an_injected_missed_deadline_is_a_located_fault(server: Harness) -> None:
    from runtime.faults import parse_injection

    s = Session(SessionOptions(
        connect=f"franka://{server.robot_host}",
        ft=f"netft://{server.netft_host}:{server.netft_port}",
        inject=(parse_injection("stall@0.3=5"),)))
    try:
        r, _ = step_figures(s, "move z 4cm\nmove z -4cm\n")
        f = r.fault  # type: ignore[attr-defined]
        assert f is not None and f.kind == "deadline_missed", f
        assert f.source is not None and f.source.line == 1
        assert 0.28 <= f.t_s <= 0.32  # the loop's clock: a cycle missed at the start shifts it
        _, qd = s.simulation.driver.observe()
        assert np.max(np.abs(qd)) < 0.01
    finally:
        s.close()


def _cosmos(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "cosmos_lang.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def test_a_bad_host_is_a_clear_error_without_a_traceback() -> None:
    pytest.importorskip("pylibfranka")
    p = _cosmos("run", "examples/figure5.cos", "--connect", "franka://127.0.0.254",
                "--servo-rate", "1000")
    assert p.returncode != 0
    assert "cannot connect to the robot" in p.stderr and "Traceback" not in p.stderr
    p = _cosmos("run", "examples/figure5.cos", "--connect", "ur://127.0.0.1")
    assert p.returncode == 2 and "unknown robot kind" in p.stderr


def test_options_that_mean_nothing_on_a_real_arm_are_usage_errors() -> None:
    p = _cosmos("run", "examples/figure5.cos", "--ft", "netft://127.0.0.1")
    assert p.returncode == 2 and "give --connect too" in p.stderr
    p = _cosmos("run", "examples/figure5.cos", "--connect", "franka://127.0.0.254",
                "--servo-rate", "1000", "--friction", "off", "--inject", "torque-loss@1=2")
    assert p.returncode == 2 and "--friction is the simulator's" in p.stderr
    assert "--inject torque-loss: not on a real arm" in p.stderr


def test_the_script_checked_for_the_arm_before_connecting() -> None:
    p = _cosmos("run", "examples/figure5.cos", "--connect", "franka://127.0.0.254")
    assert p.returncode != 0 and "servo rate is the robot's" in p.stderr
    assert "figure5.cos:3:" in p.stderr and "Traceback" not in p.stderr


def test_what_check_rejects_is_refused_before_connecting(tmp_path: Path) -> None:
    bad = tmp_path / "bad.cos"
    bad.write_text("move z 1furlong\n")
    p = _cosmos("run", str(bad), "--connect", "franka://127.0.0.254")
    assert p.returncode != 0 and "bad.cos:1:" in p.stderr
    assert "cannot connect" not in p.stderr and "Traceback" not in p.stderr
    scene = tmp_path / "scene.cos"
    scene.write_text("scene hole\nmove z 1cm\n")
    p = _cosmos("run", str(scene), "--connect", "franka://127.0.0.254", "--servo-rate", "1000")
    assert p.returncode != 0 and "scene.cos:1:1: error: over franka://" in p.stderr


def test_without_pylibfranka_the_error_names_the_install(tmp_path: Path) -> None:
    blocker = tmp_path / "pylibfranka.py"
    blocker.write_text("raise ImportError('not installed (test)')\n")
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{ROOT}")
    p = subprocess.run([sys.executable, "-m", "cosmos_lang.cli", "run",
                        "examples/figure5.cos", "--connect", "franka://127.0.0.1",
                        "--servo-rate", "1000"], cwd=ROOT, capture_output=True, text=True,
                       timeout=120, env=env)
    assert p.returncode != 0
    assert "pip install -e '.[franka]'" in p.stderr and "Traceback" not in p.stderr


def test_the_repl_connects_runs_and_goes_back_to_the_simulation(server: Harness) -> None:
    import io

    from cosmos_lang.repl.prompt import Output, Repl
    from cosmos_lang.repl.session import SessionBackend

    stream = io.StringIO()
    backend = SessionBackend()
    repl = Repl(backend, Output(stream, color=False))
    try:
        assert not repl.handle(":connect franka://127.0.0.254")
        assert backend.session.options.connect is None  # the old session kept
        assert repl.handle(f":connect franka://{server.robot_host} "
                           f"netft://{server.netft_host}:{server.netft_port}")
        assert backend.session.connected
        assert repl.handle("move z 1cm")
        assert repl.handle(":connect off")
        assert not backend.session.connected
    finally:
        backend.session.close()
    assert "connected to franka://" in stream.getvalue()


def test_a_silent_sensor_is_a_located_stale_sensor_fault(server: Harness) -> None:
    import socket

    from runtime.drivers.netft import Command, encode_request

    s = connected(server, UNLIMITED_RATE)

    def silence() -> None:  # the box stops streaming (as a cable pulled would)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.sendto(encode_request(Command.STOP), server.netft)

    try:
        s.simulation  # noqa: B018
        threading.Timer(0.4, silence).start()
        r, _ = step_figures(s, "move z 3cm\nmove z -3cm\n")
        f = r.fault  # type: ignore[attr-defined]
        assert f is not None and f.kind == "sensor_fault" and "stale" in f.message, f
        assert f.source is not None and f.source.line in (1, 2)
        assert r.trace_end - r.trace_start > 300  # type: ignore[attr-defined]
        _, qd = s.simulation.driver.observe()
        assert np.max(np.abs(qd)) < 0.01
    finally:
        s.close()


def test_identify_runs_over_the_driver(server: Harness) -> None:
    from runtime.identify import identify

    s = connected(server, UNLIMITED_RATE)
    try:
        ident = identify(loop=s.simulation)
    finally:
        s.close()
    k_s, k_env = 5.0e4, 1.0e6  # the harness's finger sensor and table, in series
    k_e = 1.0 / (1.0 / k_s + 1.0 / k_env)
    assert ident.truth == {} or all(v is None for v in dict(ident.truth).values())
    assert abs(ident.k_e_N_m.value / k_e - 1.0) < 0.3, ident.k_e_N_m
