"""runtime/simulation.py: the watchdogs on injected faults (runtime/faults.py), a fault's
cause after an impact, and `limit torque` in the loop.

Detection times are printed by bench/watchdogs.py; here: that each watchdog fires on its
fault, names the sensor or the joint, ends in the safe stop with the trace kept — and
does not fire on a clean contact run at any documented rate, with either sensor."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.faults import parse_injection
from runtime.instructions import AxisMode, Limits, Phase, Sensor, Source, Spec
from runtime.plant import PlantConfig
from runtime.simulation import RunResult, ScriptedDriver, Segment, SimConfig, Simulation

OZ = 0.27801385  # N
IN_S = 0.0254  # m/s
FZ = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)


def press(steps_oz: tuple[float, ...] = (-20.0, -40.0, -20.0), step_s: float = 0.3,
          impact_s: float | None = 0.1) -> list[Segment]:
    """Approach at 4 in/s until contact (line 1), the impact phase (2), force steps (3...)."""
    segs = [Segment(0.5, velocity_m_s=(0.0, 0.0, -4.0 * IN_S), contact_N=0.5, line=1)]
    if impact_s:
        segs.append(Segment(impact_s, FZ, Phase.IMPACT, line=2))
    for i, f in enumerate(steps_oz):
        segs.append(Segment(step_s, FZ, Phase.FORCE, F_d=(0.0, 0.0, f * OZ, 0.0, 0.0, 0.0),
                            line=3 + i))
    return segs


def run(inject: tuple[str, ...] = (), sensor: Sensor = Sensor.FINGER, rate: float = 500.0,
        segments: list[Segment] | None = None) -> tuple[Simulation, RunResult]:
    sim = Simulation(SimConfig(servo_rate_hz=rate, plant=PlantConfig(sensor=sensor),
                               inject=tuple(parse_injection(i) for i in inject)))
    res = sim.run(ScriptedDriver(segments if segments is not None else press()))
    return sim, res


def assert_safe_stop(sim: Simulation, res: RunResult) -> None:
    assert res.fault is not None and res.fault.t_s is not None
    t = sim.trace["t"]
    assert t[-1] - res.fault.t_s == pytest.approx(0.3, abs=3e-3)  # the settle is traced


@pytest.mark.parametrize("sensor", [Sensor.FINGER, Sensor.WRIST])
@pytest.mark.parametrize("rate", [200.0, 500.0, 1000.0])
def test_no_watchdog_fires_on_a_clean_contact_run(sensor: Sensor, rate: float) -> None:
    sim, res = run(sensor=sensor, rate=rate)
    assert res.ok, res.fault
    assert res.warnings == ()
    # margins left (1 trips). Measured: reading 0.61 (the wrist payload rings after this
    # driver's abrupt 4 in/s start; 0.08 on the examples' smooth profiles), torque 0.69.
    assert sim.watch_peak["reading"] < 0.8 and sim.watch_peak["torque"] < 0.85


def test_a_lone_spike_is_rejected_with_a_warning() -> None:
    sim, res = run(("sensor-spike@0.5=20",))
    assert res.ok
    assert len(res.warnings) == 1 and "rejected" in res.warnings[0]
    assert "t = 0.500 s" in res.warnings[0] and res.warnings[0].startswith("<script>:3:1")
    # the servo never saw it: the traced reading stays near the set-point
    t, fz = sim.trace["t"], sim.trace["fz"]
    assert abs(fz[np.argmin(np.abs(t - 0.5))]) < 8.0


def test_a_frozen_reading_in_contact_faults_once_the_tool_moves() -> None:
    """Frozen during the −20 oz hold: nothing moves until the step to −40 oz at 0.61 s."""
    sim, res = run(("sensor-freeze@0.45",))
    f = res.fault
    assert f is not None and f.kind == "sensor_fault" and "finger force sensor" in f.message
    assert "frozen" in f.message and f.source is not None and f.source.line == 4
    assert f.t_s is not None and f.t_s < 0.7
    assert_safe_stop(sim, res)


def test_a_sudden_bias_is_an_implausible_jump() -> None:
    sim, res = run(("sensor-bias@0.45=3",))  # during a hold: the tool at rest
    f = res.fault
    assert f is not None and f.kind == "sensor_fault" and "jumped" in f.message
    assert f.t_s is not None and f.t_s - 0.45 < 0.02
    assert_safe_stop(sim, res)


def test_a_small_bias_cannot_be_detected() -> None:
    """What the watchdog cannot see (docs/run.md): an offset below its floor."""
    _, res = run(("sensor-bias@0.5=0.5",))
    assert res.ok and res.warnings == ()


@pytest.mark.parametrize("joint", [2, 3])
def test_a_lost_motor_is_named_by_its_joint(joint: int) -> None:
    sim, res = run((f"torque-loss@0.5={joint}",), sensor=Sensor.WRIST)
    f = res.fault
    assert f is not None
    assert f.kind in ("actuator_fault", "saturation")
    if f.kind == "actuator_fault":
        assert f"joint {joint} does not follow its torque" in f.message
    assert f.t_s is not None and f.t_s - 0.5 < 0.1
    assert_safe_stop(sim, res)


def test_shoulder_motor_loss_is_caught_by_the_torque_watchdog() -> None:
    sim, res = run(("torque-loss@0.5=2",))
    f = res.fault
    assert f is not None and f.kind == "actuator_fault" and "joint 2" in f.message
    assert f.t_s is not None and 0.5 < f.t_s < 0.58
    # The safe stop cannot hold joint 2: its report says so, not "stopped safely" (the
    # arm sags onto the table, the finger reading its full range).
    rep = sim.safe_stop_report
    assert rep is not None and rep.uncontrolled_joints == (2,)
    words = rep.words()
    assert "stopped safely" not in words and "joint 2 is not under control" in words
    assert "other joints were told to hold the pose" in words
    assert rep.force_after_N > 20.0 and "still presses on something" in words


def test_the_safe_stop_report_after_an_ordinary_fault_and_a_sensor_fault() -> None:
    sim, _ = run(("sensor-bias@0.45=3",))
    rep = sim.safe_stop_report
    assert rep is not None and rep.uncontrolled_joints == () and not rep.sensor_trusted
    assert rep.words().startswith("the arm was stopped safely") and "faulty" in rep.words()
    sim.reset()
    assert sim.lost_joints == set()


def test_watchdogs_off_let_the_fault_through() -> None:
    sim = Simulation(SimConfig(watchdogs=False, inject=(parse_injection("sensor-spike@0.5=20"),)))
    res = sim.run(ScriptedDriver(press()))
    assert res.warnings == ()
    t, fz = sim.trace["t"], sim.trace["fz"]
    assert fz[np.argmin(np.abs(t - 0.5))] > 10.0  # the servo got the wild reading


def test_an_impact_fault_names_the_contact_as_its_cause() -> None:
    """Over the limit right after an undamped contact: at the force line (3), caused by
    the approach (1)."""
    sim = Simulation()
    sim.force_limit_N = 5.0  # the undamped impact peaks at about 9 N
    res = sim.run(ScriptedDriver(press(steps_oz=(-10.0,), impact_s=None)))
    f = res.fault
    assert f is not None and f.kind == "force_limit"
    assert f.source is not None and f.source.line == 3
    assert f.cause is not None and f.cause.line == 1 and f.cause_differs
    text = str(f)
    assert text.startswith("<script>:1:1: fault:") and "impact of this contact" in text
    assert "while running line 3" in text


def test_a_fault_long_after_the_impact_has_no_cause() -> None:
    sim = Simulation()
    sim.force_limit_N = 15.0
    res = sim.run(ScriptedDriver(press(steps_oz=(-20.0, -70.0), impact_s=None)))
    f = res.fault
    assert f is not None and f.kind == "force_limit" and f.source is not None
    assert f.source.line == 4 and f.cause is None


class _LimitedDriver(ScriptedDriver):
    """A scripted driver whose instructions carry limits (like the decoder's)."""

    def __init__(self, segments: list[Segment], limits: Limits) -> None:
        super().__init__(segments)
        self.current_limits = limits


def test_limit_torque_is_checked_every_tick() -> None:
    """A force off the tool axis presses a moment about the tip: over `limit torque`."""
    sim = Simulation()
    res = sim.run(_LimitedDriver(press(steps_oz=(-20.0,)), Limits(torque_Nm=1e-4)))
    f = res.fault
    assert f is not None and f.kind == "torque_limit" and "over the limit" in f.message
    sim2 = Simulation()
    res2 = sim2.run(_LimitedDriver(press(steps_oz=(-20.0,)), Limits(torque_Nm=10.0)))
    assert res2.ok


def test_fault_text_without_a_cause_is_unchanged() -> None:
    from runtime.errors import Fault

    f = Fault("force_limit", "over", Source(line=3, text="force z -1N"), 0.5)
    assert str(f) == "<script>:3:1: fault: over (t = 0.500 s)\n    force z -1N"
    f.cause = Source(line=3, text="force z -1N")
    assert not f.cause_differs and str(f).startswith("<script>:3:1: fault: over")


def test_a_fast_legitimate_move_is_not_a_lost_motor() -> None:
    """The received torque includes the Coriolis and centrifugal torques b(q, q̇): on the
    Panda, a joint move in 0.3 s has 15 N·m of them on joint 2 at 4.8 rad/s, which
    without them reads "joint 2 does not follow its torque"."""
    from cosmos_lang.running.session import Session, SessionOptions

    s = Session(SessionOptions(robot="panda"))
    r = s.execute("move joints (0, 0, 0, -90, 0, 90, 30) deg in 0.3s", handle_sigint=False)
    assert r.fault is None or r.fault.kind != "actuator_fault", r.fault
    assert s.simulation.watch_peak["torque"] < 0.7


@pytest.mark.parametrize("rate, sensor, ramp_s", [(500.0, "wrist", 0.1), (1000.0, "wrist", 0.8),
                                                   (500.0, "finger", 0.3)])
def test_a_steady_push_along_a_free_axis_is_not_a_frozen_sensor(
        rate: float, sensor: str, ramp_s: float) -> None:
    """The frozen-sensor rule watches the reading without its free-axis part: a push
    along a free axis larger than the normal force (15 N against 5.6 N) makes x the
    reading's largest axis, and the tool slides along x under a constant reading (which
    would read "stays at 15.58 N while the tool moved 0.02 mm along it")."""
    from cosmos_lang.running.session import Session, SessionOptions

    s = Session(SessionOptions(servo_rate_hz=rate, sensor=Sensor(sensor)))
    r = s.execute("contact z at -1in/s with damping for 0.1s\nforce z -20oz for 0.2s",
                  handle_sigint=False)
    assert r.ok, r.fault
    sim = s.simulation
    t0, x0 = sim.t_s, float(sim.servo.x[0])

    def hand(sim_: Simulation) -> None:
        sim_.plant.push((15.0 * min(1.0, (sim_.t_s - t0) / ramp_s), 0.0, 0.0))

    r = s.execute("free x y for 1s", on_tick=hand, handle_sigint=False)
    assert r.ok, r.fault
    assert float(sim.servo.x[0]) - x0 > 1e-3  # it did slide


# The Panda's wrist at 80 Hz (a script of the campaign): the contact force rises and falls
# within a 50 ms window while both its ends read under 1 N.
PANDA_STEP_80HZ = """sensor wrist
rates servo 80Hz
frame force rotate z 30deg
move z 0.5in in 3s
contact z with damping for 0.15s
force z -15lb
force z -20N for 0.3s
move z 0.5in
"""


def test_a_force_step_at_a_low_rate_is_not_a_lost_motor() -> None:
    """The received torque takes the reading's mean over the window as the trapezoid over
    every reading of it: the mean of its two ends alone reads "joint 2 does not follow
    its torque: commanded -0.3 N·m, received -9.6 N·m" after the -15 lb → -20 N step."""
    from cosmos_lang.running.session import Session, SessionOptions

    s = Session(SessionOptions(robot="panda"))
    r = s.execute(PANDA_STEP_80HZ, handle_sigint=False)
    assert r.ok, r.fault
    assert s.simulation.servo_period_s == pytest.approx(1 / 80)
    assert s.simulation.watch_peak["torque"] < 0.8  # measured 0.60


def test_a_lost_motor_is_still_detected_on_the_panda_at_a_low_rate() -> None:
    """The same run with joint 4's motor lost in the -15 lb hold still stops on it."""
    from cosmos_lang.running.session import Session, SessionOptions

    s = Session(SessionOptions(robot="panda", inject=(parse_injection("torque-loss@4.5=4"),)))
    r = s.execute(PANDA_STEP_80HZ, handle_sigint=False)
    assert r.fault is not None and r.fault.kind == "actuator_fault", r.fault
    assert "joint 4" in str(r.fault)


# The UR5's wrist at 2000 Hz (a script of the campaign): after the lift-off the payload
# swings on the sensor spring; at a peak of its swing the reading stays within a bit for two
# ticks while the tool rises 0.03 mm.
UR5_SWING_2000HZ = """robot ur5
sensor wrist
rates servo 2000Hz
gains motion kp 400 kv 40
limit force 101N
move rz 15deg in 1.5s
move z 1in at 3.81cm/s
home
contact z at -50mm/s with damping
force z -10lb
move z 1.27cm
move x 6.35mm
"""


def test_the_wrist_payload_swinging_in_the_air_is_not_a_frozen_sensor() -> None:
    """A frozen reading must outlast 2/ω of the payload's swing: a peak of the swing alone
    reads "the wrist force sensor's reading stays at 2.21 N while the tool moved 0.03 mm
    along it"."""
    from cosmos_lang.running.session import Session

    s = Session()
    r = s.execute(UR5_SWING_2000HZ, handle_sigint=False)
    assert r.ok, r.fault
    assert s.simulation.robot.name == "ur5" and s.simulation.servo_period_s == 1 / 2000


# The UR5's wrist at 20 Hz (a script of the campaign): the contact force changes between
# the few samples of a 200 ms window.
UR5_CONTACT_20HZ = """robot ur5
sensor wrist
rates servo 20Hz
limit speed 3.622in/s
let light = -15lb
move rz -10deg in 1.5s
home
contact z at -7.62cm/s with damping for 0.15s within 50mm
force z light for 1s
force z -20oz for 500ms
force z -10lb
move x -0.5in at 0.5in/s
"""


def test_a_contact_sampled_at_20_hz_is_not_a_lost_motor() -> None:
    """The allowance includes half the spread of the window's readings (through |Jᵀ|):
    without it the run reads "joint 2 does not follow its torque: commanded -5.7 N·m,
    received 8.3 N·m"."""
    from cosmos_lang.running.session import Session

    s = Session()
    r = s.execute(UR5_CONTACT_20HZ, handle_sigint=False)
    assert r.ok, r.fault
    assert s.simulation.servo_period_s == pytest.approx(0.05)


@pytest.mark.parametrize("scene", ["scene slope angle 5deg\n", ""])
def test_a_stuck_contact_pushed_sideways_is_not_a_faulty_sensor(scene: str) -> None:
    """With static friction (a scene; the table with ``noslip on``) a stuck contact's
    tangential force is the constraint's: it follows the arm's sideways push at once. A
    press along a force frame tilted 20° pushes sideways; at 2000 Hz the reading's x swings
    ±2 N a tick, which read "jumped 4.75 N in 3 ticks, more than any contact allows":
    a faulty sensor (the docs campaign's S2)."""
    from cosmos_lang.running.session import Session, SessionOptions

    s = Session(SessionOptions(friction_noslip=True))
    r = s.execute(f"rates servo 2000Hz\n{scene}contact z at -25.4mm/s with damping for 100ms\n"
                  "frame force rotate y 20deg\nforce z -5N for 0.4s", handle_sigint=False)
    assert r.ok, r.fault
    assert s.simulation.plant.config.friction_noslip


def test_a_sudden_bias_on_a_stuck_contact_is_still_an_implausible_jump() -> None:
    """Static friction widens the bound across the reading only: a bias along the
    pressed normal (base z) is caught as without it (an 8 N one: 3 N is under this
    press's bound on the slope with or without)."""
    from cosmos_lang.running.session import Session, SessionOptions

    s = Session(SessionOptions(inject=(parse_injection("sensor-bias@0.8=8"),)))
    r = s.execute("scene slope angle 5deg\ncontact z at -25.4mm/s with damping for 100ms\n"
                  "force z -5N for 0.6s", handle_sigint=False)
    f = r.fault
    assert f is not None and f.kind == "sensor_fault" and "jumped" in f.message, f
    assert f.t_s is not None and f.t_s - 0.8 < 0.02
