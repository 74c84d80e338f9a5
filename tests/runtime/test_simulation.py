"""The servo in the loop, on the simulated PUMA: physics through the scripted-driver API.

Bounds are measured values with margin (see docs/servo.md for the measurements)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from runtime import metrics
from runtime.errors import Fault
from runtime.instructions import AxisMode, Gains, Phase, Source, Spec
from runtime.plant import PlantConfig
from runtime.servo import ServoSettings
from runtime.simulation import (
    HoldDriver,
    RunResult,
    ScriptedDriver,
    Segment,
    SimConfig,
    SimConfigError,
    Simulation,
)

OZ = 0.27801385  # N
IN_S = 0.0254  # m/s
FZ = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)


def contact_segments(
    spec: Spec = FZ,
    impact_s: float | None = 0.1,
    steps_oz: tuple[float, ...] = (-20.0, -40.0, -20.0),
    step_s: float = 0.25,
    gains: Gains | None = None,
) -> list[Segment]:
    """Approach at 4 in/s until contact, the impact transition, then force steps."""
    g = gains or Gains()
    segs = [Segment(0.5, velocity_m_s=(0.0, 0.0, -4.0 * IN_S), contact_N=0.5, line=1)]
    if impact_s:
        segs.append(Segment(impact_s, spec, Phase.IMPACT, gains=g, line=2))
    u = np.asarray(spec.S_f)[2]  # the force axis (row z_f of S_f), base frame
    for i, f in enumerate(steps_oz):
        F_d = (*(f * OZ * u), 0.0, 0.0, 0.0)
        segs.append(Segment(step_s, spec, Phase.FORCE, F_d=F_d, gains=g, line=3 + i))
    return segs


def run_scripted(
    segments: list[Segment], on_tick: Callable[[Simulation], None] | None = None, **cfg: object
) -> tuple[Simulation, ScriptedDriver, RunResult]:
    sim = Simulation(SimConfig(**cfg))  # type: ignore[arg-type]
    driver = ScriptedDriver(segments)
    res = sim.run(driver, on_tick=on_tick)
    return sim, driver, res


@pytest.fixture(scope="module")
def figure5() -> tuple[Simulation, ScriptedDriver, RunResult]:
    """The paper's experiment at the default rates (500 Hz / 100 Hz), friction on."""
    return run_scripted(contact_segments(step_s=0.5))


# --- motion ------------------------------------------------------------------------


def test_hold_under_gravity_does_not_drift() -> None:
    sim = Simulation()
    x0 = sim.servo.x_slow.copy()
    res = sim.hold(0.5)
    assert res.status == "done" and res.ticks == round(0.5 / sim.servo_period_s)
    assert np.max(np.abs(sim.trace.array()[:, 1:4] - x0)) < 1e-6
    assert np.max(np.abs(sim.trace["vz"])) < 1e-5


def test_position_step_is_a_decoupled_unit_mass() -> None:
    """A 5 mm step in x: x follows the critically damped unit mass of the chosen
    gains (x = d(1 − (1 + ωt)e^(−ωt))), y and z and the orientation hardly move."""
    d = 0.005
    sim = Simulation(SimConfig(plant=PlantConfig(friction=False)))
    g = sim.resolve_gains()
    omega = math.sqrt(g.kp_pos)
    assert g.kv_pos == pytest.approx(2 * omega)
    x0 = sim.servo.x_slow.copy()
    rpy0 = np.array(sim.servo.rpy())
    sim.run(ScriptedDriver([Segment(0.25, step_m=(d, 0.0, 0.0))]))
    t = sim.trace["t"] - sim.trace["t"][0]
    analytic = d * (1.0 - (1.0 + omega * t) * np.exp(-omega * t))
    dx = sim.trace["x"] - x0[0]
    assert np.max(np.abs(dx - analytic)) < 0.04 * d
    assert dx[-1] == pytest.approx(d, abs=0.01 * d)
    assert np.max(np.abs(sim.trace["y"] - x0[1])) < 0.02 * d
    assert np.max(np.abs(sim.trace["z"] - x0[2])) < 0.02 * d
    rpy = sim.trace.array()[:, 4:7]
    assert np.max(np.abs(np.unwrap(rpy - rpy0, axis=0))) < 2e-3


# --- force ---------------------------------------------------------------------------


def test_figure5_force_steps_at_default_rates(
    figure5: tuple[Simulation, ScriptedDriver, RunResult],
) -> None:
    sim, driver, res = figure5
    assert res.status == "done"
    assert driver.contact_t_s is not None
    steps = metrics.trace_force_steps(sim.trace)
    assert [round(s.setpoint_N / OZ) for s in steps] == [-20, -40, -20]
    for s in steps[1:]:  # the two steps between set-points (measured 4.4 ms, 0.14 oz, 12 %)
        assert s.rise_time_s is not None and s.rise_time_s < 7e-3
        assert s.overshoot_pct < 25.0
    for s in steps:
        assert s.steady_state_error_N < 0.3 * OZ
    assert metrics.bounces(sim.trace["fz"], sim.trace["phase"]) == 0


def test_position_axes_stay_put_while_z_is_force_controlled(
    figure5: tuple[Simulation, ScriptedDriver, RunResult],
) -> None:
    sim, _, _ = figure5
    a = sim.trace.array()
    x0 = a[0, 1:4]  # the approach's x, y set-point is where it started
    force = a[:, 22] == 2
    # measured: x within 0.2 mm (the steps kick it through the table friction), y 0.2 µm
    assert np.max(np.abs(a[force, 1] - x0[0])) < 4e-4
    assert abs(a[-1, 1] - x0[0]) < 1e-4
    assert np.max(np.abs(a[force, 2] - x0[1])) < 1e-5
    rpy = np.unwrap(a[force, 4:7], axis=0)
    assert np.max(np.ptp(rpy, axis=0)) < 2e-3


def test_rotated_force_frame_presses_along_its_axis() -> None:
    tilt = 0.15  # rad about base y
    c, s = math.cos(tilt), math.sin(tilt)
    spec = Spec.position_everywhere(S_f=((c, 0.0, -s), (0.0, 1.0, 0.0), (s, 0.0, c)))
    spec = spec.with_mode(2, AxisMode.FORCE)
    sim, _, res = run_scripted(contact_segments(spec, steps_oz=(-30.0,), step_s=0.3))
    assert res.status == "done"
    u = np.asarray(spec.S_f)[2]
    a = sim.trace.array()
    tail = a[-100:]
    along = tail[:, 10:13] @ u
    assert np.mean(np.abs(along - (-30.0 * OZ))) < 0.6 * OZ  # measured 0.31 oz, creeping
    # the desired force was along the tilted axis, and the servo regulated that component
    np.testing.assert_allclose(tail[-1, 16:19], -30.0 * OZ * u, atol=1e-12)
    # the position-controlled x_f axis carries a force component it does not regulate
    x_f = np.asarray(spec.S_f)[0]
    assert abs(np.mean(tail[:, 10:13] @ x_f)) > 0.5


def test_impact_transition_changes_the_impact() -> None:
    """Eq. 24 (pure damping) lets the impact peak go higher than the force law does
    (measured at 500 Hz: sensor-clipped 24.5 N with it, 13.6 N without); no bounce."""
    peaks, bounces = {}, {}
    for impact in (True, False):
        segs = contact_segments(impact_s=0.1 if impact else None, steps_oz=(-20.0,), step_s=0.15)
        sim, _, res = run_scripted(segs)
        assert res.status == "done"
        peaks[impact] = metrics.impact_peak_N(sim.trace["t"], sim.trace["fz"])
        bounces[impact] = metrics.bounces(sim.trace["fz"], sim.trace["phase"])
    assert peaks[True] > 1.3 * peaks[False]
    assert bounces == {True: 0, False: 0}


def test_projected_and_full_damping_differ_at_impact() -> None:
    """Friction off, impact phase only: with the projected damping (eq. 22's meaning)
    nothing but damping acts on z, so the contact force decays towards zero; the
    full −K_v Λ ẋ also turns the sideways velocity at impact into z force (measured
    −0.08 N vs −2.2 N at the end of 0.1 s)."""
    end_force = {}
    for damping in ("projected", "full"):
        sim, _, _ = run_scripted(
            contact_segments(steps_oz=()),
            plant=PlantConfig(friction=False),
            servo=ServoSettings(damping=damping),
        )
        end_force[damping] = float(sim.trace["fz"][-1])
    assert abs(end_force["projected"]) < 0.5
    assert abs(end_force["full"] - end_force["projected"]) > 1.0


def test_paper_rates_meet_the_paper_figures() -> None:
    """200 Hz servo / 100 Hz dynamics, defaults (with the integral): rise within the
    paper's 18 ms and steady-state error within its 2.4 oz (measured 5.9 ms, 0.45 oz)."""
    sim, _, res = run_scripted(
        contact_segments(step_s=0.4), servo_rate_hz=200.0, dynamics_rate_hz=100.0
    )
    assert res.status == "done"
    steps = metrics.trace_force_steps(sim.trace)
    for s in steps[1:]:
        assert s.rise_time_s is not None and s.rise_time_s < 18e-3
    for s in steps:
        assert s.steady_state_error_N < 2.4 * OZ
    assert metrics.bounces(sim.trace["fz"], sim.trace["phase"]) == 0


# --- the loop ------------------------------------------------------------------------


def test_runs_are_reproducible_bit_for_bit() -> None:
    segs = contact_segments(steps_oz=(-20.0,), step_s=0.1)
    cfg = PlantConfig(noise_N=0.05, seed=3)
    a, _, _ = run_scripted(segs, plant=cfg)
    b, _, _ = run_scripted(segs, plant=cfg)
    assert np.array_equal(a.trace.array(), b.trace.array())
    c, _, _ = run_scripted(segs, plant=PlantConfig(noise_N=0.05, seed=4))
    assert not np.array_equal(a.trace["fz"], c.trace["fz"][: len(a.trace)])


@pytest.mark.parametrize("latency", [0, 2])
def test_latency_delays_the_applied_torque(latency: int) -> None:
    computed: list[np.ndarray] = []
    applied: list[np.ndarray] = []

    def on_tick(sim: Simulation) -> None:
        computed.append(sim.servo.tau.copy())
        applied.append(np.array(sim.plant.data.ctrl[:6]))

    run_scripted([Segment(0.05, step_m=(0.001, 0.0, 0.0))], on_tick, latency_periods=latency)
    C, A = np.array(computed), np.array(applied)
    np.testing.assert_array_equal(A[latency:], C[: len(C) - latency])
    if latency:
        assert not np.array_equal(A[latency:], C[latency:])


def test_persistent_simulation_continues_time() -> None:
    sim = Simulation()
    r1 = sim.hold(0.1)
    r2 = sim.hold(0.1)
    assert r1.t_end_s == pytest.approx(0.1) and r2.t_end_s == pytest.approx(0.2)
    n = round(0.1 / sim.servo_period_s)
    assert r2.trace_start == n and len(sim.trace) == 2 * n
    assert np.all(np.diff(sim.trace["t"]) > 0)
    r3 = sim.run(ScriptedDriver([Segment(1.0)]), max_time_s=0.05)
    assert r3.status == "time_limit" and r3.ticks == n // 2


def test_rates_must_fit_the_physics_step() -> None:
    with pytest.raises(SimConfigError):
        Simulation(SimConfig(servo_rate_hz=300.0))
    with pytest.raises(SimConfigError):
        Simulation(SimConfig(servo_rate_hz=1000.0, dynamics_rate_hz=300.0))


# --- monitors and the safe stop -------------------------------------------------------


def test_force_limit_faults_and_backs_off() -> None:
    sim = Simulation()
    sim.force_limit_N = 15.0  # without the impact phase the impact peaks at 9.3 N
    res = sim.run(ScriptedDriver(contact_segments(impact_s=None, steps_oz=(-70.0,), step_s=0.3)))
    assert res.status == "fault" and res.fault is not None
    assert res.fault.kind == "force_limit"
    assert res.fault.source is not None and res.fault.source.line == 3
    t = sim.trace["t"]
    assert t[-1] - res.fault.t_s == pytest.approx(0.3, abs=2e-3)  # the settle is traced
    assert abs(sim.trace["fz"][-1]) < 0.5  # backed off the surface
    assert np.max(np.abs(sim.plant.qd)) < 0.01  # at rest
    assert "over the limit" in str(res.fault)


def test_sensor_saturation_lasting_faults() -> None:
    """Pressing past the finger sensor's 24.5 N range: a fault after 30 ms of saturation
    (the impact's brief saturation is not one)."""
    _, _, res = run_scripted(contact_segments(steps_oz=(-100.0,), step_s=0.3))
    assert res.fault is not None and res.fault.kind == "force_limit"
    assert "range" in res.fault.message


def test_saturation_faults() -> None:
    # a stiff, heavily damped servo asked to jump 2 cm: saturated all the way
    g = Gains(kp_pos=1e5, kv_pos=3000.0)
    _, _, res = run_scripted([Segment(0.3, step_m=(0.0, 0.0, 0.02), gains=g)])
    assert res.fault is not None and res.fault.kind == "saturation"
    assert res.fault.t_s is not None and 0.035 <= res.fault.t_s < 0.1


def test_singularity_and_joint_limit_fault_on_the_first_slow_update() -> None:
    sim = Simulation()
    sim.reset(np.array([0.0, math.pi / 4, -math.pi, 0.0, 0.0, 0.0]))  # q5 = 0: wrist
    res = sim.hold(0.1)
    assert res.fault is not None and res.fault.kind == "singularity"
    sim.reset(np.array([0.0, math.pi / 4, -math.pi, 0.0, math.radians(-99.5), 0.0]))
    res = sim.hold(0.1)
    assert res.fault is not None and res.fault.kind == "joint_limit"
    assert "joint 5" in res.fault.message


class _Raising:
    current_source: Source | None = None

    def __init__(self, exc: BaseException, at_tick: int) -> None:
        self.exc, self.at = exc, at_tick
        self.k = 0

    def begin(self, sim: Simulation) -> None:
        sim.hold_here()

    def tick(self, sim: Simulation) -> bool:
        self.k += 1
        if self.k == self.at:
            raise self.exc
        return True


def test_interrupt_ends_in_a_safe_stop() -> None:
    sim = Simulation()
    res = sim.run(_Raising(KeyboardInterrupt(), 50))
    assert res.status == "interrupted" and res.fault is not None
    assert res.fault.kind == "interrupted"
    assert len(sim.trace) == 49 + round(0.3 / sim.servo_period_s)  # and the settle


def test_interrupt_event_stops_the_loop_at_the_next_tick() -> None:
    """``run(interrupt=event)``: the loop itself checks the event before the driver's
    tick (the Session passes its own; no wrapper driver), clears it, and safe-stops."""
    import threading

    stop = threading.Event()
    sim = Simulation()
    driver = HoldDriver(10.0)
    driver.current_source = Source(line=3)
    seen = []

    def on_tick(s: Simulation) -> None:
        seen.append(s.tick_count)
        if s.tick_count == 20:
            stop.set()

    res = sim.run(driver, on_tick=on_tick, interrupt=stop)
    assert res.status == "fault" and res.fault is not None
    assert res.fault.kind == "interrupted" and res.fault.source == Source(line=3)
    assert res.fault.t_s == pytest.approx(20 * sim.servo_period_s)
    assert seen[-1] == 20 and not stop.is_set()
    # the next run is not interrupted by the old request
    assert sim.run(HoldDriver(0.01), interrupt=stop).status == "done"


def test_driver_fault_is_returned_not_raised() -> None:
    sim = Simulation()
    res = sim.run(_Raising(Fault("no_contact", "no contact within 20 mm"), 10))
    assert res.status == "fault" and res.fault is not None and res.fault.kind == "no_contact"
    assert res.fault.t_s == pytest.approx(9 * sim.servo_period_s)
    assert sim.hold(0.05).ok  # the arm is still alive


def test_resolve_gains_uses_this_sim_and_overrides() -> None:
    fast = Simulation()
    slow = Simulation(SimConfig(servo_rate_hz=200.0, latency_periods=1))
    assert fast.resolve_gains().kf > slow.resolve_gains().kf
    g = fast.resolve_gains(Gains(kf=3.0))
    d = fast.resolve_gains()
    # what the user leaves out is designed around the user's k_f (a softer loop: less
    # damping gain for the same ζ, an integral whose zero sits as far below ω_f)
    assert g.kf == 3.0 and g.kv_force < d.kv_force and g.ki_force < d.ki_force
    assert fast.resolve_gains(Gains(kf=3.0, kv_force=d.kv_force)).kv_force == d.kv_force
    m_eff, m_z = fast.effective_mass()
    assert 6.0 < m_eff < 8.0 and m_z > m_eff  # 6.86 kg and 13.35 kg at home


@pytest.mark.parametrize(
    ("rate", "latency", "sse_oz"),
    # measured on 0.3 s steps: 0.08, 15.6 (stuck by friction), 0.29, 0.29 oz at 200 Hz
    # and 1 kHz; the default 500 Hz below
    [
        (200.0, 0, 2.4),
        (200.0, 1, None),
        (500.0, 0, 0.45),
        (500.0, 1, 0.45),
        (1000.0, 0, 0.45),
        (1000.0, 1, 0.45),
    ],
)
def test_default_gains_are_stable_across_rates_and_latency(
    rate: float, latency: int, sse_oz: float | None
) -> None:
    """The gain rule's defaults: no fault, no bounce, no oscillation, at 200 Hz or 1 kHz,
    with or without a period of computation delay. With the delay at 200 Hz the stable
    k_f (0.67) cannot beat the joint friction: the force sticks (see docs/servo.md)."""
    sim, _, res = run_scripted(
        contact_segments(step_s=0.3), servo_rate_hz=rate, latency_periods=latency
    )
    assert res.status == "done", res.fault
    assert metrics.bounces(sim.trace["fz"], sim.trace["phase"]) == 0
    steps = metrics.trace_force_steps(sim.trace)
    assert len(steps) == 3
    if sse_oz is not None:
        assert max(s.steady_state_error_N for s in steps) < sse_oz * OZ
    t, vz = sim.trace["t"], sim.trace["vz"]
    assert np.max(np.abs(vz[t > t[-1] - 0.1])) < 1e-3  # at rest: no limit cycle


def test_divergence_faults() -> None:
    """A destabilising (negative) stiffness throws the arm: the joint-speed monitor stops it."""
    g = Gains(kp_pos=-2000.0, kp_ori=-2000.0)
    sim, _, res = run_scripted(
        [Segment(1.0, step_m=(0.001, 0.0, 0.0), gains=g)], plant=PlantConfig(friction=False)
    )
    assert res.fault is not None and res.fault.kind == "diverged"
    assert np.linalg.norm(sim.plant.qd) < 1.0  # the safe stop caught it


def test_gains_are_designed_on_the_force_axis_not_a_free_one() -> None:
    sim = Simulation(SimConfig(servo_rate_hz=500.0))
    P, F, FR = AxisMode.POSITION, AxisMode.FORCE, AxisMode.FREE
    z_only = sim.resolve_gains(spec=Spec(modes=(P, P, F, P, P, P)))
    x_free = sim.resolve_gains(spec=Spec(modes=(FR, P, F, P, P, P)))
    assert x_free.kf == pytest.approx(z_only.kf)


def test_a_free_rotation_axis_is_damped_stably_at_500hz() -> None:
    # Along a free ry the sampled damper's factor (uᵀΛu)(uᵀΛ⁻¹u) is about 3× z's: the
    # free axes' own k_v,free is capped over them (kv_force's cap would not hold there).
    P, FR = AxisMode.POSITION, AxisMode.FREE
    spec = Spec(modes=(P, P, P, P, FR, P))
    sim = Simulation(SimConfig(servo_rate_hz=500.0, plant=PlantConfig(friction=False)))
    sim.servo.update_dynamics(np.asarray(sim.plant.q))
    g = sim.resolve_gains(spec=spec)
    assert g.kv_free is not None
    assert g.kv_free * sim.servo_period_s * sim.servo.damper_factor(spec.Omega_tilde) <= 1.0 + 1e-9
    sim.plant.data.qvel[4] = 0.05  # a kick about the wrist
    res = sim.run(ScriptedDriver([Segment(0.5, spec, Phase.FREE)]))
    assert res.status == "done", res.fault
    assert float(np.max(np.abs(sim.plant.qd))) < 0.05


@pytest.mark.parametrize("servo, dyn", [(1e-7, 1e-7), (5.0, 5.0), (math.inf, 100.0), (500.0, 0.5)])
def test_rates_out_of_range_are_a_config_error(servo: float, dyn: float) -> None:
    with pytest.raises(SimConfigError):
        Simulation(SimConfig(servo_rate_hz=servo, dynamics_rate_hz=dyn))


@pytest.mark.parametrize("arm", ["puma560", "panda", "ur5"])
def test_force_and_free_axes_together_keep_the_sampled_damper_bound(arm: str) -> None:
    # One damper D = S Ω̃ΛΩ̃ S acts over force and free axes together; through Λ's
    # off-diagonal terms its multiplier over both exceeds each one's own (the Panda at its
    # home with z force, x y free: 0.95 and ≤ 1 alone, 1.64 together at 400 Hz, where it
    # drives a free x–z limit cycle at the Nyquist rate). kv_free is lowered until the whole
    # keeps k_v T d ≤ 1.
    P, F, FR = AxisMode.POSITION, AxisMode.FORCE, AxisMode.FREE
    spec = Spec(modes=(FR, FR, F, P, P, P))
    sim = Simulation(SimConfig(servo_rate_hz=400.0, plant=PlantConfig(robot=arm)))
    sim.servo.update_dynamics(np.asarray(sim.plant.q))
    g = sim.resolve_gains(spec=spec)
    z_only = sim.resolve_gains(spec=Spec(modes=(P, P, F, P, P, P)))
    assert g.kv_free is not None and g.kv_free > 0.0
    assert (g.kf, g.kv_force, g.ki_force) == (z_only.kf, z_only.kv_force, z_only.ki_force)
    r = math.sqrt(min(g.kv_free, g.kv_force) / g.kv_force)
    S = np.diag([r, r, 1.0, 1.0, 1.0, 1.0])
    d = sim.servo.damper_factor(spec.Omega_tilde, S)
    assert g.kv_force * sim.servo_period_s * d <= 1.0 + 1e-6
