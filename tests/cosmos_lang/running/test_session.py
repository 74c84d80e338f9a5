"""cosmos_lang/session.py: the one live arm both `cosmos run` and the REPL drive."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from cosmos_lang.language.errors import LanguageError
from cosmos_lang.running.session import ExecResult, Session, SessionOptions
from runtime.instructions import Kind, Sensor

OZ = 0.27801385


@pytest.fixture(scope="module")
def pressed() -> tuple[Session, ExecResult]:
    """One session: contact, then a force held (shared by the tests that only read it)."""
    s = Session(SessionOptions(servo_rate_hz=500))
    r = s.execute("contact z at -4in/s with damping for 0.05s\nforce z -20oz for 0.15s",
                  handle_sigint=False)
    return s, r


def test_execute_text_reports_each_statement(pressed: tuple[Session, ExecResult]) -> None:
    s, r = pressed
    assert r.ok and r.fault is None
    kinds = [st.kind for st in r.statements]
    assert kinds == [Kind.APPROACH, Kind.IMPACT, Kind.FORCE]
    assert r.statements[0].ended == "contact"
    assert r.statements[-1].force_end_N[2] == pytest.approx(-20 * OZ, abs=1.0 * OZ)
    # the result's rows of the trace are this run's ticks, at the servo rate
    n = r.trace_end - r.trace_start
    assert n == pytest.approx(r.sim_s * 500, abs=1)
    assert s.force_unit == ("oz", OZ)
    assert r.real_time_factor > 0


def test_state_persists_across_executes() -> None:
    s = Session(SessionOptions(servo_rate_hz=500))
    r1 = s.execute("let d = 5mm\nmove z d", handle_sigint=False)
    z1 = s.trace["z"][-1]
    r2 = s.execute("move z -d", handle_sigint=False)  # the binding is still there
    assert r1.ok and r2.ok
    assert r2.start_s == pytest.approx(r1.end_s)  # the clock carries on
    assert r2.trace_start == r1.trace_end  # one trace for the whole session
    assert s.trace["z"][-1] == pytest.approx(z1 - 5e-3, abs=1.5e-3)
    s.reset()
    assert s.t_s == 0.0 and len(s.trace) == 0 and s.history == []


def test_compile_error_raises_and_nothing_moves() -> None:
    s = Session(SessionOptions(servo_rate_hz=500))
    with pytest.raises(LanguageError):
        s.execute("move x 2", handle_sigint=False)  # a bare number
    assert s.t_s == 0.0


def test_fault_is_returned_and_the_session_goes_on() -> None:
    s = Session(SessionOptions(servo_rate_hz=500))
    r = s.execute("contact x at 1in/s within 5mm", handle_sigint=False)
    assert not r.ok and r.fault is not None and r.fault.kind == "no_contact"
    assert r.statements[-1].ended == "fault"
    assert r.statements[-1].source.line == 1
    # the safe stop held the arm; the next statement runs from where it stopped
    r2 = s.execute("move z 2mm", handle_sigint=False)
    assert r2.ok and r2.start_s == pytest.approx(r.end_s)


def test_interrupt_stops_at_a_tick() -> None:
    s = Session(SessionOptions(servo_rate_hz=500))
    timer = threading.Timer(0.05, s.interrupt)
    ticks = [0]

    def on_tick(sim: object) -> None:
        ticks[0] += 1
        if ticks[0] == 50:
            timer.start()

    r = s.execute("wait 30s", on_tick=on_tick, handle_sigint=False)
    timer.cancel()
    assert r.fault is not None and r.fault.kind == "interrupted"
    assert r.statements[-1].ended == "interrupted"
    assert r.sim_s < 29.0
    assert float(np.abs(np.asarray(s.simulation.plant.qd)).max()) < 0.05


def test_setup_change_rebuilds_the_simulation() -> None:
    s = Session(SessionOptions(servo_rate_hz=500))
    first = s.simulation  # built with the defaults (the REPL shows the arm at once)
    assert first.config.plant.sensor is Sensor.FINGER
    r = s.execute("sensor wrist\nmove z 1mm", handle_sigint=False)
    assert s.simulation is not first
    assert s.simulation.config.plant.sensor is Sensor.WRIST
    assert any("setup changed" in n for n in r.notes)


def test_options_override_the_script_setup() -> None:
    s = Session(SessionOptions(servo_rate_hz=250, dynamics_rate_hz=125, sensor=Sensor.WRIST,
                               friction=False, seed=7, latency_periods=1))
    s.execute("sensor finger\nrates servo 200Hz dynamics 100Hz\nwait 0.02s",
              handle_sigint=False)
    cfg = s.simulation.config
    assert cfg.servo_rate_hz == 250 and cfg.dynamics_rate_hz == 125
    assert cfg.latency_periods == 1
    assert cfg.plant.sensor is Sensor.WRIST and cfg.plant.friction is False
    assert cfg.plant.seed == 7


def test_limit_force_is_checked_at_run_time() -> None:
    # The impact at 4 in/s peaks near 80 oz, far over a 2 lb limit: the run must stop there.
    s = Session()
    res = s.execute("limit force 2lb\ncontact z at -4in/s with damping for 0.1s\nwait 0.2s")
    assert res.fault is not None and res.fault.kind == "force_limit"
    assert res.fault.source is not None and res.fault.source.line == 2


def test_wrist_payload_inertia_is_no_contact() -> None:
    # The wrist sensor's 1.36 kg payload reads ~0.7 N while the approach accelerates;
    # the decoder raises the guard's 0.5 N so the contact is the table's, 10 mm below.
    s = Session(SessionOptions(sensor=Sensor.WRIST, servo_rate_hz=500))
    res = s.execute("contact z at -2in/s", handle_sigint=False)
    assert res.ok
    approach = res.statements[0]
    assert approach.ended == "contact"
    assert approach.travel_m is not None and approach.travel_m > 8e-3


def test_a_torque_statement_is_no_lost_contact() -> None:
    # The tip is a point contact: it carries no moment, so the sensed torque stays ~0.
    s = Session(SessionOptions(servo_rate_hz=500))
    res = s.execute("contact z with damping\nforce z -20oz for 0.2s\ntorque rz 2oz*in for 0.3s",
                    handle_sigint=False)
    assert res.ok, res.fault
    assert res.statements[-1].ended == "duration"


def test_a_move_that_never_gets_there_is_a_fault_not_reached() -> None:
    s = Session(SessionOptions(servo_rate_hz=500))
    res = s.execute("gains motion kp 0 kv 0\nmove x 1in", handle_sigint=False)
    assert res.fault is not None and res.fault.kind == "not_reached"
    assert res.fault.source is not None and res.fault.source.line == 2


def test_a_move_out_of_reach_is_refused_by_the_check_and_faults_before_anything_moves(
) -> None:
    """From home the checker refuses it (the decoder's rule, ``LineRule``); where the
    checker cannot know where the arm is, the decoder refuses it before the arm moves."""
    s = Session(SessionOptions(servo_rate_hz=500))
    with pytest.raises(LanguageError, match="leaves the arm's reach"):
        s.execute("move x 1m", handle_sigint=False)
    blind = s.new_compiler()
    blind.state.check.pose_known = False
    res = s.execute(blind.compile("move x 1m"), handle_sigint=False)
    assert res.fault is not None and res.fault.kind == "trajectory"
    assert "reach" in res.fault.message and res.fault.t_s == 0.0


def test_sensor_option_sets_the_range_the_checks_use() -> None:
    press = "contact z with damping\nforce z -10lb for 0.3s"  # 10 lb: over the finger's 5.5
    with pytest.raises(LanguageError):
        Session(SessionOptions(servo_rate_hz=500)).compiler.compile(press)
    s = Session(SessionOptions(servo_rate_hz=500, sensor=Sensor.WRIST))
    assert s.execute(press, handle_sigint=False).ok
    finger = Session(SessionOptions(sensor=Sensor.FINGER))
    with pytest.raises(LanguageError, match="--sensor wrist"):
        finger.compiler.compile("sensor wrist\n" + press)


def test_robot_option_overrides_the_script_and_is_checked_at_once() -> None:
    from runtime import robots

    with pytest.raises(robots.RobotError, match="unknown robot 'nope'"):
        Session(SessionOptions(robot="nope"))
    s = Session(SessionOptions(robot=robots.DEFAULT_ROBOT))
    assert s.effective_setup().robot == robots.DEFAULT_ROBOT
    assert s.robot is robots.get(robots.DEFAULT_ROBOT)
    assert s.compiler.robot_override == robots.DEFAULT_ROBOT
    assert s.simulation.trace.robot == robots.DEFAULT_ROBOT


def test_the_script_names_the_arm_and_robot_option_overrides_it() -> None:
    text = "robot panda\nmove joints (0, 0, 0, -90, 0, 90, 45) deg in 0.5s\n"
    s = Session(SessionOptions())
    r = s.execute(text, handle_sigint=False)
    assert r.ok and s.robot.name == "panda" and len(s.simulation.plant.q) == 7
    o = Session(SessionOptions(robot="ur5"))
    assert o.execute("robot panda\nwait 0.01s\n", handle_sigint=False).ok
    assert o.robot.name == "ur5" and o.simulation.trace.robot == "ur5"
    with pytest.raises(LanguageError, match="6"):  # seven angles for the UR5's six joints
        o.execute("move joints (0, 0, 0, -90, 0, 90, 45) deg", handle_sigint=False)


def test_the_options_carry_every_plant_knob_at_its_configs_default() -> None:
    """Each knob of runtime.knobs is a field of its config field's name, whose default is
    None (not set: the script's, else the config's) or the config's own."""
    import dataclasses

    from runtime.knobs import KNOBS
    from runtime.plant import PlantConfig
    from runtime.simulation import SimConfig

    options = {f.name: f.default for f in dataclasses.fields(SessionOptions)}
    for k in KNOBS.values():
        config = {f.name: f.default for f in dataclasses.fields(
            PlantConfig if k.config == "plant" else SimConfig)}
        assert k.field in options, k.name
        assert options[k.field] is None or options[k.field] == config[k.field], k.name


def test_the_config_takes_each_knob_and_the_script_setup_under_the_options() -> None:
    s = Session(SessionOptions(k_env_N_m=2e5, deadband_fraction=0.1, latency_periods=2,
                               friction=False, robot="ur5"))
    cfg = s.sim_config()
    assert (cfg.plant.k_env_N_m, cfg.plant.deadband_fraction, cfg.latency_periods,
            cfg.plant.friction, cfg.plant.robot) == (2e5, 0.1, 2, False, "ur5")
    s.compiler.compile("sensor wrist\nrates servo 200Hz dynamics 100Hz\n")
    cfg = s.sim_config(s.effective_setup())
    assert cfg.plant.sensor is Sensor.WRIST and cfg.servo_rate_hz == 200
    assert Session(SessionOptions(servo_rate_hz=1000)).sim_config().servo_rate_hz == 1000
