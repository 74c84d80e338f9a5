"""The run-time decoder: hold pose, motions, terminations, takeover, faults.

Two layers:

- logic tests against ``FakeSim``, a kinematic stand-in for the Simulation (the
  tool follows the set-point on position axes and a first-order force response
  on force axes; a table below the tool is a spring), so each rule is checked
  exactly and quickly;
- short end-to-end runs through the real Simulation (MuJoCo plant, servo), see
  the bottom of the file.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from runtime.compensator import ContactModel, ForceCompensator
from runtime.decoder import Decoder, DecoderHost, DecoderSettings, Ending, Outcome
from runtime.decoder.force import Previous
from runtime.errors import CosmosError, Fault
from runtime.gains import MOTION_HZ_MAX, ResolvedGains, move_gains
from runtime.instructions import (
    ZERO6,
    Approach,
    AxisMode,
    Condition,
    ContactGuard,
    Hold,
    Instruction,
    Kind,
    Limits,
    MoveAbsolute,
    MoveRelative,
    Phase,
    Quantity,
    Sensor,
    Source,
    Spec,
    Termination,
    Vec6,
)
from runtime.instructions import Gains as GainsOverride
from runtime.laws import AxisCommand
from runtime.sensors import sensor_spec
from runtime.servo import ServoSettings, Setpoint
from runtime.trajectory import orientation_error, rotvec_to_matrix

if TYPE_CHECKING:
    from runtime.loop.core import ServoLoop

T = 1e-3
DOWN = rotvec_to_matrix(np.array([math.pi, 0.0, 0.0]))
X_HOME = np.array([0.45, 0.15, 0.30])
GAINS = ResolvedGains(
    kp_pos=400.0,
    kv_pos=40.0,
    kp_ori=400.0,
    kv_ori=40.0,
    kf=4.0,
    kv_force=60.0,
    ki_force=0.0,
    kv_impact=80.0,
)
POS = Spec.position_everywhere()
FORCE_Z = POS.with_mode(2, AxisMode.FORCE)
FREE_Z = POS.with_mode(2, AxisMode.FREE)


class _Model:
    """The stand-in's kinematics: the joints are the operational coordinates (J = I)."""

    def __init__(self, sim: FakeSim) -> None:
        self.sim = sim

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.sim.x_true.copy(), self.sim.R_true.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return np.eye(6)

    def jdot_qdot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.zeros(6)

    def follow_line(self, q0: np.ndarray, p0: np.ndarray, R0: np.ndarray, dp: np.ndarray,
                    w: np.ndarray, *, samples: int = 24, sigma_min_m: float = 0.03,
                    q_end: np.ndarray | None = None) -> str | None:
        return None  # the kinematic stand-in reaches everywhere


class _Plant:
    def __init__(self, sim: FakeSim) -> None:
        self.sim = sim
        self.q = np.zeros(6)
        self.sensor = sensor_spec(Sensor.FINGER)

    @property
    def qd(self) -> np.ndarray:
        return self.sim.servo.xdot  # J = I: the joint speeds are ẋ


class _Robot:
    velocity_limit_rad_s = (10.0,) * 6


class _Contact:
    """The stand-in's contact: the table spring."""

    def __init__(self, sim: FakeSim) -> None:
        self.sim = sim

    @property
    def k_effective_N_m(self) -> float:
        return self.sim.k_table


class _Coef:
    J = np.eye(6)
    Lambda = np.diag([10.0, 10.0, 13.0, 1.0, 1.0, 1.0])


class _Servo:
    """Records what the decoder tells it; keeps an axis command while the law keeps it
    (as the servo does)."""

    def __init__(self) -> None:
        self.x = np.zeros(3)
        self.R = np.eye(3)
        self.xdot = np.zeros(6)
        self.coef = _Coef()
        self.settings = ServoSettings()
        self.tasks: list[tuple[Spec, Phase, np.ndarray]] = []
        self.spec, self.phase, self.F_d = POS, Phase.FREE, np.zeros(6)
        self.gains: ResolvedGains | None = GAINS
        self.compensator: AxisCommand | None = None
        self.postures: list[tuple[float, ...] | None] = []
        self.motion_resets = 0
        self.force_resets: list[int] = []
        """The task count at each reset of the force integral."""
        self.settlings = []
        """Each instruction's ``set_settling``."""
        self.slow_updates = 0
        """The stand-in has no slow level (its frames never turn by themselves)."""
        self.frames: list[tuple[Spec, np.ndarray]] = []

    def set_task(self, spec: Spec, phase: Phase, F_d: np.ndarray, gains: ResolvedGains) -> None:
        self.spec, self.phase, self.F_d, self.gains = spec, phase, np.array(F_d), gains
        self.tasks.append((spec, phase, np.array(F_d)))
        if self.compensator is not None and not gains.law.keeps_axis_command(phase):
            self.compensator = None

    def set_frames(self, spec: Spec, F_d: np.ndarray, gains: ResolvedGains) -> None:
        self.spec, self.F_d, self.gains = spec, np.array(F_d), gains
        self.frames.append((spec, np.array(F_d)))

    def set_posture(self, q_rad: np.ndarray | tuple[float, ...] | None) -> None:
        if q_rad is not None and len(q_rad) != 6:
            raise ValueError(f"a posture needs 6 finite joint angles, got {q_rad!r}")
        self.postures.append(None if q_rad is None else tuple(q_rad))

    def reset_motion_integral(self) -> None:
        self.motion_resets += 1

    settling_key: object = None
    settlings: list[bool]

    def set_settling(self, on: bool, key: object = None) -> None:
        self.settling_key = key if on else None
        self.settlings.append(on)

    def reset_force_integral(self) -> None:
        self.force_resets.append(len(self.tasks))
        if self.compensator is not None:
            self.compensator.integral_N = 0.0

    def m_eff(self, u: np.ndarray) -> tuple[float, float]:
        Lam = self.coef.Lambda
        return float(1.0 / (u @ np.linalg.solve(Lam, u))), float(u @ Lam @ u)


class FakeSim:
    """Kinematic stand-in: position axes follow x_d after ``lag`` ticks (plus an
    offset ``stick_m``, like friction); force axes move so that the force
    approaches F_d with time constant ``tau_f``; a table of stiffness ``k_table``
    at height ``table_z`` pushes back (F_z < 0 when pressed, the tool-on-environment
    convention). The joints are the operational coordinates (J = I), and the contact
    the controller assumes is the table moving the servo's Λ (``DecoderHost.contact``,
    ``contact_model``)."""

    def __init__(self, table_z: float = -1.0, k_table: float = 5.0e4) -> None:
        self.servo_period_s = T
        self.t_s = 0.0
        self.x_true = X_HOME.copy()
        self.R_true = DOWN.copy()
        self.model = _Model(self)
        self.boundary = self.plant = _Plant(self)  # the arm's joints and sensor
        self.robot = _Robot()
        self.contact = _Contact(self)
        self.servo = _Servo()
        self.setpoint = Setpoint(X_HOME, DOWN)
        self.F_s = np.zeros(6)
        self.table_z, self.k_table = table_z, k_table
        self.tau_f = 0.01
        self.stick_m = np.zeros(3)
        self.force_offset = 0.0

    def resolve_gains(self, gains: GainsOverride, spec: Spec, *, settling: bool = False
                      ) -> ResolvedGains:
        g = GAINS.merged(gains)
        return move_gains(g, T, 0, gains) if settling else g

    def contact_model(self, u: np.ndarray) -> ContactModel:
        return ContactModel(self.k_table, self.servo.m_eff(u)[0])

    def sense(self) -> None:
        pen = self.table_z - self.x_true[2]
        self.F_s[:] = 0.0
        self.F_s[2] = -self.k_table * pen if pen > 0 else 0.0
        self.F_s[2] += self.force_offset

    def advance(self) -> None:
        sp, sv = self.setpoint, self.servo
        Om = sv.spec.Omega[:3, :3]
        x_prev = self.x_true.copy()
        target = sp.x_d + self.stick_m
        new = Om @ target + (np.eye(3) - Om) @ self.x_true
        if sv.spec.modes[2] is not AxisMode.POSITION and sv.phase is Phase.FORCE:
            # Move z so that the table force relaxes toward F_d (first order).
            f = self.F_s[2]
            df = (sv.F_d[2] - f) * T / self.tau_f
            new[2] -= df / self.k_table * -1.0
        self.x_true = new
        self.R_true = sp.R_d.copy()
        sv.xdot[:3] = (self.x_true - x_prev) / T
        sv.x = self.x_true.copy()
        sv.R = self.R_true.copy()
        self.t_s += T


_HOST: DecoderHost = FakeSim()  # mypy: the stand-in implements the protocol in full


def _the_loop_is_a_host(loop: ServoLoop) -> DecoderHost:
    return loop  # mypy: so does the loop, over any plant boundary


def run(sim: FakeSim, dec: Decoder, max_ticks: int = 20000) -> int:
    dec.begin(sim)
    for n in range(max_ticks):
        sim.sense()
        if not dec.tick(sim):
            return n
        sim.advance()
    raise AssertionError("decoder did not finish")


def ins(
    motion: Any = None,
    *,
    spec: Spec = POS,
    phase: Phase = Phase.FREE,
    F_d: Vec6 = ZERO6,
    kind: Kind = Kind.MOVE,
    line: int = 1,
    limits: Limits | None = None,
    gains: Any = None,
    **term: Any,
) -> Instruction:
    extra = {} if gains is None else {"gains": gains}
    return Instruction(
        **extra,
        kind=kind,
        phase=phase,
        spec=spec,
        force_desired=F_d,
        motion=motion if motion is not None else Hold(),
        limits=limits or Limits(),
        termination=Termination(**term),
        source=Source(line=line, text=f"line {line}"),
    )


# --- hold pose ---------------------------------------------------------------------


def test_hold_keeps_commanded_pose_on_position_axes() -> None:
    """Position axes that stay position-controlled continue from the commanded pose
    (no drift from re-latching an offset measurement); axes that were force-
    controlled take the measured pose."""
    sim = FakeSim()
    sim.stick_m = np.array([0.002, -0.001, 0.003])  # the arm lags its set-point
    prog = [
        ins(MoveRelative((0.0, 0.05, 0.0, 0.0, 0.0, 0.0)), on_reached=True, line=1),
        ins(Hold(), duration_s=0.05, line=2),
        ins(Hold(), duration_s=0.05, line=3),
    ]
    dec = Decoder(prog)
    run(sim, dec)
    x_cmd, _ = dec.commanded_pose  # type: ignore[misc]
    assert np.allclose(x_cmd, X_HOME + np.array([0.0, 0.05, 0.0]), atol=1e-15)
    assert np.allclose(sim.setpoint.x_d, X_HOME + np.array([0.0, 0.05, 0.0]), atol=1e-15)
    # Re-latching would have walked by stick_m per instruction.
    dec2 = Decoder([ins(Hold(), duration_s=0.01) for _ in range(5)])
    sim2 = FakeSim()
    sim2.stick_m = np.array([0.002, 0.0, 0.0])
    run(sim2, dec2)
    assert sim2.setpoint.x_d[0] == pytest.approx(X_HOME[0], abs=1e-15)


def test_hold_relatches_axes_that_were_force_controlled() -> None:
    sim = FakeSim()
    dec = Decoder([])
    dec.begin(sim)
    motion = dec.motion
    motion.x_cmd, motion.R_cmd = X_HOME.copy(), DOWN.copy()
    x_meas = X_HOME + np.array([0.001, 0.002, -0.01])
    R_meas = rotvec_to_matrix(np.array([0.0, 0.0, 0.05])) @ DOWN
    x, R = motion.hold_pose(FORCE_Z, POS, x_meas, R_meas)
    # x, y, orientation were position-controlled: commanded; z was force: measured.
    assert np.allclose(x, [X_HOME[0], X_HOME[1], x_meas[2]], atol=1e-15)
    assert np.allclose(R, DOWN, atol=1e-12)
    # Orientation force-controlled before (free rz): rz from the measurement.
    _, R2 = motion.hold_pose(POS.with_mode(5, AxisMode.FREE), POS, x_meas, R_meas)
    assert np.allclose(orientation_error(R2, DOWN), [0, 0, 0.05], atol=1e-9)
    # A fresh decoder continues what the Simulation's servo was holding.
    sim.setpoint.x_d[:] = X_HOME + 0.001
    sim.servo.spec = FREE_Z
    dec3 = Decoder([])
    dec3.begin(sim)
    x3, _ = dec3.hold_pose(POS, x_meas, R_meas)
    assert np.allclose(x3, [X_HOME[0] + 0.001, X_HOME[1] + 0.001, x_meas[2]], atol=1e-15)


def test_relative_and_absolute_targets() -> None:
    sim = FakeSim()
    prog = [
        ins(MoveRelative((0.01, 0.0, -0.02, 0.0, 0.0, 0.2)), on_reached=True),
        ins(MoveAbsolute((0.40, 0.10, 0.25), (math.pi, 0.0, 0.0)), on_reached=True),
    ]
    seen: list[tuple[np.ndarray, np.ndarray]] = []
    dec = Decoder(
        prog,
        on_instruction=lambda i, o: seen.append((sim.setpoint.x_d.copy(), sim.setpoint.R_d.copy())),
    )
    run(sim, dec)
    (x1, R1), (x2, R2) = seen
    assert np.allclose(x1, X_HOME + np.array([0.01, 0.0, -0.02]), atol=1e-15)
    assert np.allclose(orientation_error(R1, DOWN), [0, 0, 0.2], atol=1e-12)
    assert np.allclose(x2, [0.40, 0.10, 0.25])
    assert np.allclose(R2, np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    assert [o.ended for o in dec.outcomes] == [Ending.REACHED, Ending.REACHED]


def test_speed_is_capped_by_limits() -> None:
    sim = FakeSim()
    speeds: list[float] = []
    prog = [
        ins(
            MoveRelative((0.1, 0.0, 0.0, 0.0, 0.0, 0.0), speed_m_s=0.3),
            limits=Limits(speed_m_s=0.05),
            on_reached=True,
        )
    ]
    dec = Decoder(prog)
    dec.begin(sim)
    for _ in range(5000):
        sim.sense()
        if not dec.tick(sim):
            break
        speeds.append(float(np.linalg.norm(sim.setpoint.v_d[:3])))
        sim.advance()
    assert max(speeds) == pytest.approx(0.05)
    settle = DecoderSettings().reach_settle_s
    assert dec.outcomes[0].duration_s == pytest.approx(0.1 / 0.05 + 0.05 / 0.5 + settle, abs=2 * T)


# --- terminations ------------------------------------------------------------------


def test_duration_counts_ticks_from_first_tick() -> None:
    sim = FakeSim()
    out: list[Outcome] = []
    dec = Decoder(
        [ins(duration_s=0.0305), ins(duration_s=0.01)], on_instruction=lambda i, o: out.append(o)
    )
    run(sim, dec)
    assert [o.ticks for o in out] == [30, 10] or [o.ticks for o in out] == [31, 10]
    assert out[0].ended is Ending.DURATION
    assert out[1].start_s == out[0].end_s
    assert out[1].end_s == pytest.approx(out[0].end_s + 0.01)


def test_duration_for_a_move_is_at_least_the_move() -> None:
    sim = FakeSim()
    dec = Decoder([ins(MoveRelative((0.0, 0.0, 0.02, 0.0, 0.0, 0.0)), duration_s=0.05)])
    run(sim, dec)
    o = dec.outcomes[0]
    assert o.ended is Ending.DURATION
    assert o.duration_s >= 2 * math.sqrt(0.02 / 0.5) - T
    assert np.allclose(sim.setpoint.x_d, X_HOME + np.array([0, 0, 0.02]))


def test_reached_waits_for_settle_but_is_bounded() -> None:
    sim = FakeSim()
    dec = Decoder([ins(MoveRelative((0.02, 0.0, 0.0, 0.0, 0.0, 0.0)), on_reached=True)])
    run(sim, dec)
    move_time = 2 * math.sqrt(0.02 / 0.5)
    # The fake follows with one tick of lag: settles after reach_settle_s.
    s = DecoderSettings()
    assert dec.outcomes[0].duration_s == pytest.approx(move_time + s.reach_settle_s, abs=3 * T)
    # A tool that cannot reach (stuck 5 mm off) ends at the bound, with the error recorded.
    sim2 = FakeSim()
    sim2.stick_m = np.array([0.005, 0.0, 0.0])
    dec2 = Decoder([ins(MoveRelative((0.02, 0.0, 0.0, 0.0, 0.0, 0.0)), on_reached=True)])
    run(sim2, dec2)
    o = dec2.outcomes[0]
    # (the bound: a settling move's, 20 time constants of its own loop: the move gains'
    # k_p = (2π 10 Hz)² over the fake's 400, 0.32 s)
    kp = sim2.resolve_gains(GainsOverride(), POS, settling=True).kp_pos
    assert kp == pytest.approx((2 * math.pi * MOTION_HZ_MAX) ** 2)
    bound = s.reach_allowance_s(kp, kp, settling=True)
    assert bound == pytest.approx(max(s.reach_settle_max_s, 20.0 / math.sqrt(kp)))
    assert o.duration_s == pytest.approx(move_time + bound, abs=3 * T)
    assert o.pose_error_m == pytest.approx(0.005, rel=1e-6)


def approach_program(travel_m: float = 0.05) -> list[Instruction]:
    return [
        ins(
            Approach((0.0, 0.0, -0.1)),
            kind=Kind.APPROACH,
            line=1,
            contact=ContactGuard((0.0, 0.0, -1.0), threshold_N=2.0, travel_m=travel_m),
        ),
        ins(spec=FORCE_Z, phase=Phase.IMPACT, kind=Kind.IMPACT, line=1, duration_s=0.1),
        ins(
            spec=FORCE_Z,
            phase=Phase.FORCE,
            kind=Kind.FORCE,
            line=2,
            F_d=(0, 0, -5.56, 0, 0, 0),
            duration_s=0.2,
        ),
    ]


def test_contact_ends_the_approach_and_takeover_ramps() -> None:
    sim = FakeSim(table_z=X_HOME[2] - 0.01)
    dec = Decoder(approach_program())
    run(sim, dec)
    a, imp, frc = dec.outcomes
    assert a.ended is Ending.CONTACT
    assert a.travel_m == pytest.approx(0.01, abs=2e-4)
    assert a.contact_time_s == imp.start_s
    # Approach: 0.1 m/s after a 0.2 s ramp at 0.5 m/s²: 0.01 m = 0.01 + 0.1 (t − 0.2).
    assert a.end_s == pytest.approx(0.2, abs=3e-3)
    assert imp.ended is Ending.DURATION and imp.duration_s == pytest.approx(0.1)
    # Takeover: the first F_d equals the impact law's output at the switch.
    assert frc.ramp_from_N is not None
    specs = sim.servo.tasks
    k_force = next(i for i, t in enumerate(specs) if t[1] is Phase.FORCE)
    Fd0 = specs[k_force][2][2]
    assert Fd0 == pytest.approx(frc.ramp_from_N[2])
    assert Fd0 != pytest.approx(-5.56)
    # ... and reaches F_d after the ramp, monotonically.
    ramp = [t[2][2] for t in specs[k_force:]]
    assert ramp[-1] == pytest.approx(-5.56)
    assert len(ramp) == round(DecoderSettings().force_ramp_s / T) + 1


def test_takeover_force_matches_the_servo_law() -> None:
    """After impact, F_d0 makes eq. 23's output equal eq. 24's at the switch."""
    sim = FakeSim()
    dec = Decoder([])
    sim.F_s[:] = [0.3, 0.0, -7.0, 0.0, 0.0, 0.0]
    sim.servo.xdot[:] = [0.01, 0.0, 0.02, 0.0, 0.0, 0.0]
    instr = ins(spec=FORCE_Z, phase=Phase.FORCE, F_d=(0, 0, -5.0, 0, 0, 0))
    after_impact = Previous(spec=FORCE_Z, phase=Phase.IMPACT, ending=Ending.DURATION,
                            gains=GAINS)
    F0 = dec.force.takeover_force(sim, instr, GAINS, after_impact)
    Omt, Lam = FORCE_Z.Omega_tilde, _Coef.Lambda
    D_xd = Omt @ Lam @ Omt @ sim.servo.xdot
    out_impact = -GAINS.kv_impact * D_xd
    out_force = Omt @ ((1 + GAINS.kf) * F0 - GAINS.kf * sim.F_s) - GAINS.kv_force * D_xd
    assert np.allclose(Omt @ out_force, Omt @ out_impact, atol=1e-12)


def _press_program(F_d_N: float, *, threshold_N: float = 2.0, gains: Any = None,
                   more: tuple[Instruction, ...] = ()) -> list[Instruction]:
    """Approach the stand-in's table, the impact transition, then press with F_d_N."""
    appr, imp, _ = approach_program()
    appr = replace(appr, termination=Termination(
        contact=ContactGuard((0.0, 0.0, -1.0), threshold_N=threshold_N, travel_m=0.05)))
    return [appr, imp,
            ins(spec=FORCE_Z, phase=Phase.FORCE, kind=Kind.FORCE, line=2,
                F_d=(0, 0, F_d_N, 0, 0, 0), duration_s=0.3, gains=gains), *more]


def test_a_takeover_that_unloads_the_contact_ramps_longer_and_restarts_the_integral() -> None:
    """An impact that leaves the tool pressing harder than the set-point (the guard's
    10 N against a 1 N press): the takeover ramp unloads the contact spring, so it lasts
    ``unload_ramp_margin`` × 1.5 ΔF/(ω₀ |F_d|) — ω₀ = √(k_e/m_eff) from the host's contact
    (the table) and the servo's Λ — instead of ``force_ramp_s``, and the force integral
    restarts on its last tick. With the margin 0 it is the plain 20 ms, no restart."""
    s = DecoderSettings()
    sim = FakeSim(table_z=X_HOME[2] - 0.01)
    dec = Decoder(_press_program(-1.0, threshold_N=10.0))
    run(sim, dec)
    frc = dec.outcomes[-1]
    assert frc.ramp_from_N is not None
    drop = abs(frc.ramp_from_N[2]) - 1.0
    omega0 = math.sqrt(sim.k_table / sim.servo.m_eff(np.array([0, 0, 1.0, 0, 0, 0]))[0])
    ramp_s = min(s.unload_ramp_margin * 1.5 * drop / omega0, s.unload_ramp_max_s)
    assert ramp_s > 2 * s.force_ramp_s
    tasks = sim.servo.tasks
    k_force = next(i for i, t in enumerate(tasks) if t[1] is Phase.FORCE)
    n = math.ceil(ramp_s / T - 1e-9)
    ramp = [t[2][2] for t in tasks[k_force:]]
    assert len(ramp) == n + 1 and ramp[-1] == -1.0
    assert sim.servo.force_resets == [k_force + n + 1]  # once, on the ramp's last tick
    sim = FakeSim(table_z=X_HOME[2] - 0.01)
    run(sim, Decoder(_press_program(-1.0, threshold_N=10.0),
                     settings=DecoderSettings(unload_ramp_margin=0.0)))
    k_force = next(i for i, t in enumerate(sim.servo.tasks) if t[1] is Phase.FORCE)
    assert len(sim.servo.tasks) - k_force == round(s.force_ramp_s / T) + 1
    assert sim.servo.force_resets == []


def test_the_compensator_law_installs_its_compensator_at_the_takeover() -> None:
    """``gains force law compensator``: entering force control installs a ForceCompensator
    along the first force axis, designed from the host's contact (or the settings'
    ``contact_model``); it runs on across force instructions of the same spec and the
    servo drops it outside the force phase."""
    law = GainsOverride(force_law="compensator")
    again = ins(spec=FORCE_Z, phase=Phase.FORCE, kind=Kind.FORCE, line=3,
                F_d=(0, 0, -8.0, 0, 0, 0), duration_s=0.1, gains=law)
    lift = ins(MoveRelative((0.0, 0.0, 0.01, 0.0, 0.0, 0.0)), on_reached=True, line=4)
    sim = FakeSim(table_z=X_HOME[2] - 0.01)
    seen: list[AxisCommand | None] = []
    dec = Decoder(_press_program(-5.56, gains=law, more=(again, lift)),
                  on_instruction=lambda i, o: seen.append(sim.servo.compensator))
    run(sim, dec)
    assert seen[:2] == [None, None]
    first, second, after = seen[2:]
    assert isinstance(first, ForceCompensator) and second is first
    np.testing.assert_array_equal(first.u, [0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    assert first.model.k_e_N_m == sim.k_table
    assert first.model.m_eff_kg == pytest.approx(13.0)  # the stand-in's Λ along z
    assert after is None
    declared = ContactModel(1.0e5, 5.0)
    sim = FakeSim(table_z=X_HOME[2] - 0.01)
    run(sim, Decoder(_press_program(-5.56, gains=law),
                     settings=DecoderSettings(contact_model=declared)))
    assert isinstance(sim.servo.compensator, ForceCompensator)
    assert sim.servo.compensator.model is declared


def test_each_instruction_hands_its_posture_to_the_servo() -> None:
    """Every instruction's ``posture_rad`` reaches the servo (None: the arm's home) and the
    motion integral restarts; a posture of the wrong size is a located fault."""
    sim = FakeSim()
    posture = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
    prog = [replace(ins(duration_s=0.01, line=1), posture_rad=posture),
            ins(duration_s=0.01, line=2)]
    run(sim, Decoder(prog))
    assert sim.servo.postures == [posture, None]
    assert sim.servo.motion_resets == 2
    wrong = replace(ins(duration_s=0.01, line=3), posture_rad=(0.0,) * 7)
    with pytest.raises(Fault) as e:
        run(FakeSim(), Decoder([wrong]))
    assert e.value.kind == "trajectory" and "6 finite joint angles" in e.value.message
    assert e.value.source is not None and e.value.source.line == 3


def test_no_contact_within_travel_is_a_fault() -> None:
    sim = FakeSim()  # table far below
    dec = Decoder(approach_program(travel_m=0.05))
    with pytest.raises(Fault) as e:
        run(sim, dec)
    f = e.value
    assert isinstance(f, CosmosError)
    assert f.kind == "no_contact"
    assert "no contact within 50.0 mm of travel along −z" in f.message
    assert f.source is not None and f.source.line == 1
    # It fired when the measured travel reached 50 mm: 0.01 m ramp + 0.04 m at 0.1 m/s.
    assert f.t_s == pytest.approx(0.2 + 0.4, abs=3e-3)


def test_settled_force_and_position() -> None:
    sim = FakeSim(table_z=X_HOME[2] - 0.01)
    prog = [
        *approach_program()[:2],
        ins(
            spec=FORCE_Z,
            phase=Phase.FORCE,
            kind=Kind.FORCE,
            F_d=(0, 0, -5.56, 0, 0, 0),
            on_settled=True,
            timeout_s=2.0,
            timeout_is_fault=False,
        ),
    ]
    dec = Decoder(prog)
    run(sim, dec)
    o = dec.outcomes[-1]
    assert o.ended is Ending.SETTLED
    # First-order response (τ = 10 ms) after a 20 ms ramp, then a 50 ms flat window.
    assert 0.05 < o.duration_s < 0.2
    assert o.force_end_N[2] == pytest.approx(-5.56, abs=0.5)


def test_settled_times_out_without_fault_when_asked() -> None:
    sim = FakeSim(table_z=X_HOME[2] - 0.01)
    sim.tau_f = 1e9  # the force never reaches F_d
    prog = [
        *approach_program()[:2],
        ins(
            spec=FORCE_Z,
            phase=Phase.FORCE,
            F_d=(0, 0, -20.0, 0, 0, 0),
            on_settled=True,
            timeout_s=0.3,
            timeout_is_fault=False,
        ),
    ]
    dec = Decoder(prog)
    run(sim, dec)
    assert dec.outcomes[-1].ended is Ending.TIMEOUT
    assert dec.outcomes[-1].duration_s == pytest.approx(0.3)


def test_until_force_and_position() -> None:
    sim = FakeSim(table_z=X_HOME[2] - 0.01)
    until_f = Condition(Quantity.FORCE, (0, 0, 1, 0, 0, 0), "<", -3.0)
    prog = [
        *approach_program()[:2],
        ins(
            spec=FORCE_Z,
            phase=Phase.FORCE,
            F_d=(0, 0, -5.56, 0, 0, 0),
            until=(until_f,),
            timeout_s=1.0,
        ),
    ]
    dec = Decoder(prog)
    run(sim, dec)
    o = dec.outcomes[-1]
    assert o.ended is Ending.UNTIL and o.force_end_N[2] < -3.0
    # Position condition: x > X_HOME.x + 10 mm during a 20 mm move.
    sim2 = FakeSim()
    until_x = Condition(Quantity.POSITION, (1, 0, 0, 0, 0, 0), ">", float(X_HOME[0]) + 0.01)
    dec2 = Decoder([ins(MoveRelative((0.02, 0, 0, 0, 0, 0)), until=(until_x,), timeout_s=5.0)])
    run(sim2, dec2)
    assert dec2.outcomes[0].ended is Ending.UNTIL
    assert sim2.x_true[0] == pytest.approx(X_HOME[0] + 0.01, abs=2e-4)


def test_until_timeout_is_a_fault_with_the_condition_in_words() -> None:
    sim = FakeSim()
    c = Condition(Quantity.FORCE, (0, 0, 1, 0, 0, 0), "<", -8.34)
    dec = Decoder([ins(until=(c,), timeout_s=0.25, line=7)])
    with pytest.raises(Fault) as e:
        run(sim, dec)
    assert e.value.kind == "timeout"
    assert "force z < -8.34 N" in e.value.message and "0.25 s" in e.value.message
    assert e.value.t_s == pytest.approx(0.25)
    assert e.value.source is not None and e.value.source.line == 7


def test_contact_lost_is_a_fault() -> None:
    sim = FakeSim(table_z=X_HOME[2] - 0.01)
    prog = [
        *approach_program()[:2],
        ins(spec=FORCE_Z, phase=Phase.FORCE, F_d=(0, 0, -5.56, 0, 0, 0), duration_s=2.0, line=3),
    ]
    dec = Decoder(prog)
    dec.begin(sim)
    lifted_at = None
    with pytest.raises(Fault) as e:
        for _ in range(5000):
            sim.sense()
            dec.tick(sim)
            sim.advance()
            in_force = len(dec.outcomes) == 2 and sim.t_s > dec.outcomes[1].end_s + 0.3
            if lifted_at is None and in_force:
                sim.table_z = -1.0  # the surface disappears
                lifted_at = sim.t_s
    assert e.value.kind == "contact_lost"
    assert lifted_at is not None
    assert e.value.t_s == pytest.approx(
        lifted_at + DecoderSettings().contact_lost_window_s, abs=3 * T
    )


def _lift_under(until: Condition) -> Decoder:
    """Press, then take the surface away while the force holds (a peg over its hole)."""
    sim = FakeSim(table_z=X_HOME[2] - 0.01)
    prog = [
        *approach_program()[:2],
        ins(spec=FORCE_Z, phase=Phase.FORCE, F_d=(0, 0, -5.56, 0, 0, 0), until=(until,),
            timeout_s=2.0, line=3),
    ]
    dec = Decoder(prog)
    dec.begin(sim)
    for _ in range(5000):
        sim.sense()
        if not dec.tick(sim):
            break
        sim.advance()
        if len(dec.outcomes) == 2 and sim.t_s > dec.outcomes[1].end_s + 0.3:
            sim.table_z = -1.0
    return dec


def test_a_drop_the_instruction_waits_for_is_not_a_lost_contact() -> None:
    down = Condition(Quantity.MOVED, (0, 0, 1, 0, 0, 0), "<", -0.01)
    dec = _lift_under(down)
    assert dec.outcomes[-1].ended is Ending.UNTIL


def test_a_drop_away_from_the_condition_is_a_lost_contact() -> None:
    up = Condition(Quantity.MOVED, (0, 0, 1, 0, 0, 0), ">", 0.01)
    with pytest.raises(Fault) as e:
        _lift_under(up)
    assert e.value.kind == "contact_lost"


def test_callback_and_current_source() -> None:
    sim = FakeSim()
    seen: list[tuple[int, Ending]] = []
    prog = [ins(duration_s=0.01, line=3), ins(duration_s=0.01, line=4)]
    dec = Decoder(prog, on_instruction=lambda i, o: seen.append((i.source.line, o.ended)))
    dec.begin(sim)
    assert dec.current_source is not None and dec.current_source.line == 3
    run(sim, dec)
    assert seen == [(3, Ending.DURATION), (4, Ending.DURATION)]
    assert dec.current_source is not None and dec.current_source.line == 4


# --- end to end through the real Simulation ---------------------------------------------

OZ_N = 0.27801385


def _sim(gap_m: float, rate_hz: float = 1000.0) -> Any:
    from runtime.plant import PlantConfig
    from runtime.simulation import SimConfig, Simulation

    return Simulation(SimConfig(servo_rate_hz=rate_hz, plant=PlantConfig(table_gap_m=gap_m)))


def _contact_program(speed_m_s: float = 0.02) -> list[Instruction]:
    return [
        ins(
            Approach((0.0, 0.0, -speed_m_s)),
            kind=Kind.APPROACH,
            line=1,
            contact=ContactGuard((0.0, 0.0, -1.0), threshold_N=1.0, travel_m=0.02),
        ),
        ins(spec=FORCE_Z, phase=Phase.IMPACT, kind=Kind.IMPACT, line=1, duration_s=0.1),
        ins(
            spec=FORCE_Z,
            phase=Phase.FORCE,
            kind=Kind.FORCE,
            line=2,
            F_d=(0, 0, -20 * OZ_N, 0, 0, 0),
            duration_s=0.25,
        ),
        ins(
            spec=FORCE_Z,
            phase=Phase.FORCE,
            kind=Kind.FORCE,
            line=3,
            F_d=(0, 0, -40 * OZ_N, 0, 0, 0),
            on_settled=True,
            timeout_s=0.5,
            timeout_is_fault=False,
        ),
    ]


def _run_contact(smooth: bool, rate_hz: float) -> tuple[Any, Decoder, np.ndarray]:
    sim = _sim(gap_m=0.003, rate_hz=rate_hz)
    taus: list[np.ndarray] = []
    dec = Decoder(_contact_program(), settings=DecoderSettings(smooth_takeover=smooth))
    res = sim.run(dec, max_time_s=3.0, on_tick=lambda s: taus.append(s.servo.tau.copy()))
    assert res.ok, res.fault
    return sim, dec, np.array(taus)


@pytest.mark.parametrize("rate_hz", [1000.0, 200.0])
def test_sim_contact_impact_then_force(rate_hz: float) -> None:
    sim = _sim(gap_m=0.003, rate_hz=rate_hz)
    dec = Decoder(_contact_program())
    res = sim.run(dec, max_time_s=3.0)
    assert res.status == "done", res.fault
    appr, imp, f20, f40 = dec.outcomes
    assert appr.ended is Ending.CONTACT
    assert appr.force_end_N[2] < -1.0  # the tool pushes down on the table
    assert appr.travel_m == pytest.approx(0.003, abs=1.5e-3)
    assert imp.ended is Ending.DURATION and imp.duration_s == pytest.approx(0.1)
    assert f20.ramp_from_N is not None and f40.ramp_from_N is None  # steps stay steps
    assert f20.force_end_N[2] == pytest.approx(-20 * OZ_N, abs=1.5)
    assert f40.ended in (Ending.SETTLED, Ending.TIMEOUT)
    assert f40.force_end_N[2] == pytest.approx(-40 * OZ_N, abs=2.0)


@pytest.mark.parametrize("rate_hz", [1000.0, 200.0])
def test_sim_force_takeover_has_no_torque_jump(rate_hz: float) -> None:
    """The torque step at impact → force control, with and without the takeover."""
    jumps = {}
    for smooth in (True, False):
        sim, dec, taus = _run_contact(smooth, rate_hz)
        k = round(dec.outcomes[2].start_s / sim.servo_period_s)
        d = np.abs(np.diff(taus, axis=0)).max(axis=1)
        jumps[smooth] = float(d[k - 1])  # τ(k) − τ(k − 1): the switch tick
        if smooth:
            # Smooth: the switch is no bigger than the torque changes around it.
            assert jumps[True] <= 3.0 * float(np.max(d[k + 1 : k + 30])) + 0.5
    assert jumps[True] < 0.05 * jumps[False]
    assert jumps[True] < 1.0  # N·m


def test_sim_no_contact_within_travel_is_a_fault_and_the_arm_stops() -> None:
    sim = _sim(gap_m=0.2)
    dec = Decoder(_contact_program(speed_m_s=0.05))
    res = sim.run(dec, max_time_s=3.0)
    assert res.status == "fault" and res.fault is not None
    assert res.fault.kind == "no_contact"
    assert "no contact within 20.0 mm of travel along −z" in str(res.fault)
    assert float(np.abs(sim.plant.qd).max()) < 0.05  # safe stop: at rest
    assert len(dec.outcomes) == 0


def test_sim_holds_and_moves_do_not_drift() -> None:
    sim = _sim(gap_m=0.2)
    x_start, R_start = sim.model.pose(np.asarray(sim.plant.q))
    dx, dy, dz = 0.02, -0.01, 0.03
    prog = [ins(MoveRelative((dx, dy, dz, 0.0, 0.0, 0.15)), on_reached=True)]
    prog += [ins(Hold(), duration_s=0.05, line=2 + i) for i in range(4)]
    prog += [ins(MoveRelative((-dx, -dy, -dz, 0.0, 0.0, -0.15)), on_reached=True, line=9)]
    dec = Decoder(prog)
    res = sim.run(dec, max_time_s=5.0)
    assert res.status == "done", res.fault
    # The commanded pose went exactly there and back, whatever the tracking error.
    assert np.allclose(sim.setpoint.x_d, x_start, atol=1e-12)
    assert np.allclose(sim.setpoint.R_d, R_start, atol=1e-12)
    x, R = sim.plant.tool_pose()
    assert np.linalg.norm(x - x_start) < 3e-3
    assert np.linalg.norm(orientation_error(R, R_start)) < 0.02


def test_sim_move_joints_and_rotation() -> None:
    from runtime.instructions import MoveJoints

    sim = _sim(gap_m=0.2)
    q0 = np.array(sim.plant.q)
    q1 = q0 + np.array([0.15, -0.1, 0.1, 0.1, 0.1, -0.2])
    prog = [
        ins(MoveJoints(tuple(q1)), kind=Kind.MOVE_JOINTS, on_reached=True),
        ins(MoveAbsolute((0.55, -0.05, 0.40), (math.pi, 0.0, math.pi - 0.2)), on_reached=True),
    ]
    dec = Decoder(prog)
    seen: list[np.ndarray] = []
    dec.on_instruction = lambda i, o: seen.append(np.array(sim.plant.q))
    res = sim.run(dec, max_time_s=6.0)
    assert res.status == "done", res.fault
    assert np.degrees(np.abs(seen[0] - q1)).max() < 0.5
    from runtime.trajectory import rpy_to_matrix

    x, R = sim.plant.tool_pose()
    assert np.linalg.norm(x - np.array([0.55, -0.05, 0.40])) < 3e-3
    assert np.linalg.norm(orientation_error(R, rpy_to_matrix((math.pi, 0.0, math.pi - 0.2)))) < 0.02


def test_sim_until_timeout_is_a_fault() -> None:
    sim = _sim(gap_m=0.2)
    c = Condition(Quantity.FORCE, (0, 0, 1, 0, 0, 0), "<", -5.0)
    res = sim.run(Decoder([ins(until=(c,), timeout_s=0.1, line=4)]), max_time_s=2.0)
    assert res.status == "fault" and res.fault is not None
    assert res.fault.kind == "timeout"
    assert res.fault.source is not None and res.fault.source.line == 4
    assert "force z < -5 N" in res.fault.message


def test_sim_contact_lost_when_force_pulls_away() -> None:
    """A desired force the table cannot provide (pulling up) lifts the tool off."""
    sim = _sim(gap_m=0.003)
    prog = [
        *_contact_program()[:2],
        ins(
            spec=FORCE_Z,
            phase=Phase.FORCE,
            kind=Kind.FORCE,
            line=5,
            F_d=(0, 0, +3.0, 0, 0, 0),
            duration_s=1.0,
        ),
    ]
    dec = Decoder(prog)
    res = sim.run(dec, max_time_s=3.0)
    assert res.status == "fault" and res.fault is not None, res
    assert res.fault.kind == "contact_lost"
    assert res.fault.source is not None and res.fault.source.line == 5
    start = dec.outcomes[-1].end_s  # the force instruction began when the impact ended
    assert res.fault.t_s is not None
    assert start + 0.1 <= res.fault.t_s < start + 0.5


def test_sim_decoders_in_sequence_continue_like_one() -> None:
    """The REPL runs one decoder per statement on one Simulation: the hold continues
    exactly and the impact → force takeover still happens across runs."""
    sim = _sim(gap_m=0.003)
    taus: list[np.ndarray] = []
    rec = lambda s: taus.append(s.servo.tau.copy())  # noqa: E731
    first = Decoder(_contact_program()[:2])
    assert sim.run(first, max_time_s=2.0, on_tick=rec).status == "done"
    x_held = sim.setpoint.x_d.copy()
    k_switch = len(taus)
    second = Decoder(_contact_program()[2:3])
    assert sim.run(second, max_time_s=2.0, on_tick=rec).status == "done"
    assert second.outcomes[0].ramp_from_N is not None
    d = np.abs(np.diff(np.array(taus), axis=0)).max(axis=1)
    assert d[k_switch - 1] < 1.0  # N·m at the switch between the two runs
    # x, y stayed position-controlled throughout: exactly the same commanded values.
    assert np.array_equal(sim.setpoint.x_d[:2], x_held[:2])


def test_hold_pose_in_a_tilted_task_frame() -> None:
    """Force along a tilted z_f, then position everywhere in the base frame: the
    commanded pose is kept on span(x_f, y_f) (position-controlled before and now),
    the measured one along z_f."""
    tilt = rotvec_to_matrix(np.array([0.5, 0.0, 0.0]))  # base → task: rows are task axes
    spec_f = Spec(modes=FORCE_Z.modes, S_f=tuple(map(tuple, tilt.T)))  # type: ignore[arg-type]
    z_f = np.asarray(spec_f.S_f)[2]
    sim = FakeSim()
    dec = Decoder([])
    dec.begin(sim)
    dec.motion.x_cmd, dec.motion.R_cmd = X_HOME.copy(), DOWN.copy()
    offset = np.array([0.003, -0.002, 0.004])
    x, _ = dec.motion.hold_pose(spec_f, POS, X_HOME + offset, DOWN)
    # Along z_f: the measurement; orthogonal to it: the commanded pose.
    assert float(z_f @ (x - X_HOME)) == pytest.approx(float(z_f @ offset), abs=1e-15)
    resid = (x - X_HOME) - (z_f @ (x - X_HOME)) * z_f
    assert np.linalg.norm(resid) < 1e-15


# --- the impact transition: eq. 24's damping and the holding force --------------------


def test_sampled_critical_kv_gives_a_double_real_pole() -> None:
    """At the designed k_v the zero-order-hold loop of a damper on the contact has a
    double real pole (the discriminant vanishes); 10 % less rings, 10 % more does not."""
    from runtime.gains import sampled_critical_kv

    def poles(kv: float, T: float, k: float, m: float, mz: float) -> np.ndarray:
        w = math.sqrt(k / m)
        C, S = math.cos(w * T), math.sin(w * T)
        Ad = np.array([[C, S / w], [-w * S, C]])
        Bd = np.array([[(1 - C) / (m * w * w)], [S / (m * w)]])
        return np.linalg.eigvals(Ad - Bd @ np.array([[0.0, kv * mz]]))

    for T, k, m, mz in ((1 / 200, 47619.0, 7.03, 13.44), (1 / 500, 166667.0, 9.67, 14.99),
                        (1 / 200, 166667.0, 9.67, 14.99)):
        kv = sampled_critical_kv(T, k, m, mz)
        assert kv < 2 * math.sqrt(k / m) * m / mz  # below the continuous critical value
        p = poles(kv, T, k, m, mz)
        assert abs(p[0].imag) < 1e-6 and abs(p[0] - p[1]) < 1e-3
        assert np.all(np.abs(poles(0.9 * kv, T, k, m, mz).imag) > 1e-3)
        assert np.all(np.abs(poles(1.1 * kv, T, k, m, mz).imag) < 1e-12)
    assert sampled_critical_kv(1.0, 1e6, 1.0, 1.0) == math.inf


def _impact_run(hold: float, *, friction: bool, sensor: Sensor, speed_m_s: float = 0.1016,
                rate_hz: float = 200.0) -> tuple[Any, Decoder, np.ndarray]:
    from runtime.plant import PlantConfig
    from runtime.simulation import SimConfig, Simulation

    sim = Simulation(SimConfig(servo_rate_hz=rate_hz, dynamics_rate_hz=100.0,
                               plant=PlantConfig(sensor=sensor, friction=friction)))
    g = GainsOverride(impact_hold=hold)
    prog = [
        ins(Approach((0.0, 0.0, -speed_m_s)), kind=Kind.APPROACH, line=1,
            contact=ContactGuard((0.0, 0.0, -1.0), threshold_N=0.5, travel_m=0.03)),
        ins(spec=FORCE_Z, phase=Phase.IMPACT, kind=Kind.IMPACT, line=1, duration_s=0.1,
            gains=g),
    ]
    fz: list[float] = []
    dec = Decoder(prog)
    res = sim.run(dec, max_time_s=2.0, on_tick=lambda s: fz.append(float(s.F_s[2])))
    assert res.ok, res.fault
    return sim, dec, -np.array(fz)


@pytest.mark.parametrize("sensor", [Sensor.FINGER, Sensor.WRIST])
def test_impact_hold_keeps_the_contact_that_pure_damping_loses(sensor: Sensor) -> None:
    """Friction off, 4 in/s, 200 Hz: eq. 24's pure damping lets the contact spring push
    the tool back, the force decaying to about nothing by the end of the 0.10 s (the
    force law then starts from there: the bounce the ablation counts); the held force
    keeps it above one sensor resolution at every tick and ends near the hold's 25 %
    (0.5 N, ramped down from 2 N over the last 30 ms)."""
    res_N = sensor_spec(sensor).resolution_N
    for hold in (0.0, 1.0):
        sim, dec, f = _impact_run(hold, friction=False, sensor=sensor)
        _, imp = dec.outcomes
        k0 = round(imp.start_s / sim.servo_period_s)
        during = f[k0: k0 + round(imp.duration_s / sim.servo_period_s)]
        if hold == 0.0:  # decayed to about nothing by the end
            assert np.abs(during[-1]) < 0.3 and np.abs(during[-3:]).max() < 0.5
        else:
            assert during.min() > res_N
            assert 0.3 < during[-1] < 2.0  # on its way down to 25 % of 2 N (it lags)


def test_a_joint_move_too_fast_for_the_arm_is_lengthened_to_its_speed_limits() -> None:
    """A Panda joint move 'in 0.3s' needs 4.9 rad/s on joints 2 and 4 (the limit is
    2.175 rad/s): it saturated the torques. The planner lengthens it to the arm's joint
    speed limits (the outcome says it was stretched) and it reaches its target."""
    from cosmos_lang.running.session import Session, SessionOptions

    s = Session(SessionOptions(robot="panda"))
    r = s.execute("move joints (0, 0, 0, -90, 0, 90, 30) deg in 0.3s", handle_sigint=False)
    assert r.ok, r.fault
    out = r.statements[0].outcome
    assert out is not None and out.ended.value == "reached" and out.stretched
    qd = s.trace.array(r.trace_start)[:, [s.trace.names.index(f"q{i}") for i in range(1, 8)]]
    speed = np.abs(np.diff(qd, axis=0)) / s.simulation.servo_period_s
    assert np.all(speed.max(axis=0) < 1.15 * np.array(s.simulation.robot.velocity_limit_rad_s))


def _impact_then_free_xy(speed_m_s: float, impact_s: float, free_s: float,
                         line: int = 1) -> list[Instruction]:
    """`contact z at -V with damping for T; free x y for D`, as the compiler emits it: the
    approach, eq. 24's impact phase, then the 1 N preload with x and y free."""
    free_xy = FORCE_Z.with_mode(0, AxisMode.FREE).with_mode(1, AxisMode.FREE)
    return [
        ins(Approach((0.0, 0.0, -speed_m_s)), kind=Kind.APPROACH, line=line,
            contact=ContactGuard((0.0, 0.0, -1.0), threshold_N=0.5, travel_m=0.05)),
        ins(spec=FORCE_Z, phase=Phase.IMPACT, kind=Kind.IMPACT, line=line,
            duration_s=impact_s),
        ins(spec=free_xy, phase=Phase.FORCE, kind=Kind.FREE, line=line + 1,
            F_d=(0, 0, -1.0, 0, 0, 0), duration_s=free_s),
    ]


@pytest.mark.parametrize("sensor", [Sensor.FINGER, Sensor.WRIST])
def test_takeover_to_the_preload_after_a_stuck_impact_keeps_the_contact(sensor: Sensor) -> None:
    """`rates servo 200Hz; contact z at -1in/s with damping for 0.2s; free x y`: the
    damping-only impact leaves the tool stuck by joint stiction far above the 1 N preload
    (the finger at −6.8 N); a 20 ms ramp down to −1 N made the PI command break the
    friction and the tool sprang off (contact_lost 100 ms later). The takeover ramp now
    lasts as long as unloading the contact spring needs (docs/decoder.md)."""
    from runtime.plant import PlantConfig
    from runtime.simulation import SimConfig, Simulation

    sim = Simulation(SimConfig(servo_rate_hz=200.0, plant=PlantConfig(sensor=sensor)))
    prog = _impact_then_free_xy(0.0254, 0.2, 0.5)
    dec = Decoder(prog)
    res = sim.run(dec, max_time_s=3.0)
    assert res.ok, res.fault
    _, _, free = dec.outcomes
    assert free.ramp_from_N is not None and free.ramp_from_N[2] < -3.0  # stuck well above 1 N
    assert free.force_end_N[2] < -0.5
    # Off: the old 20 ms ramp loses the contact (what the test guards against).
    sim = Simulation(SimConfig(servo_rate_hz=200.0, plant=PlantConfig(sensor=sensor)))
    res = sim.run(Decoder(prog, settings=DecoderSettings(unload_ramp_margin=0.0)),
                  max_time_s=3.0)
    assert res.fault is not None and res.fault.kind == "contact_lost"


def _run_forces(forces: list[float], period_s: float, instr: Instruction) -> Decoder:
    """Drive one instruction with a prescribed sensed F_z per tick (the last repeats)."""
    sim = FakeSim()
    sim.servo_period_s = period_s
    dec = Decoder([instr])
    dec.begin(sim)
    for k in range(2000):
        sim.F_s[:] = 0.0
        sim.F_s[2] = forces[min(k, len(forces) - 1)]
        if not dec.tick(sim):
            return dec
        sim.advance()
        sim.t_s = (k + 1) * period_s
    raise AssertionError("did not finish")


def test_settled_at_50hz_needs_three_ticks_not_a_rising_pair() -> None:
    """`rates servo 50Hz; contact z with damping; force z -10N`: the force still rising
    (−8.81, −9.36, −9.75 N a tick apart, then on to −11 N, stuck) was called settled on
    the last two samples (round(50 ms / 20 ms) = 2: spread 0.39, mean 0.45 N off, both
    under the 0.5 N tolerance) although the classifier measured 0.9 N off. The window is
    the ticks within the last 50 ms, at least 3: the trend shows in the spread."""
    from runtime.decoder import settle_ticks

    assert settle_ticks(0.02) == 3 and settle_ticks(0.1) == 3
    assert settle_ticks(0.001) == 50 and settle_ticks(0.004) == 13  # ⌈12.5⌉
    forces = [-3.2] * 5 + [-3.8, -5.1, -6.4, -7.3, -8.1, -8.806, -9.356, -9.75, -10.2,
                           -10.6, -11.0]
    instr = ins(spec=FORCE_Z, phase=Phase.FORCE, kind=Kind.FORCE,
                F_d=(0, 0, -10.0, 0, 0, 0), on_settled=True, timeout_s=1.0,
                timeout_is_fault=False)
    dec = _run_forces(forces, 0.02, instr)
    (o,) = dec.outcomes
    assert o.ended is Ending.TIMEOUT  # never within 0.5 N and flat
    # ... and the outcome says it ended off its set-point (the summary's warning)
    (off,) = o.off_setpoint
    assert (off.axis, off.unit, off.ended) == ("z", "N", "timeout")
    assert off.got == pytest.approx(-11.0) and off.want == -10.0 and off.tolerance == 0.5


def test_off_setpoint_only_beyond_the_settle_tolerance() -> None:
    """A force step ending within max(0.25 N, 5 %) of F_d is not reported; one ending
    further off is, with the mean of the last 50 ms; a move while pressing is not a
    force statement and is never reported (the classifier's rule)."""
    instr = ins(spec=FORCE_Z, phase=Phase.FORCE, kind=Kind.FORCE, line=4,
                F_d=(0, 0, -3.0, 0, 0, 0), duration_s=0.3)
    assert _run_forces([-3.2], 0.005, instr).outcomes[0].off_setpoint == ()
    (off,) = _run_forces([-3.33], 0.005, instr).outcomes[0].off_setpoint
    assert off.line == 4 and off.got == pytest.approx(-3.33) and off.tolerance == 0.25
    assert "line 4" in off.words() and "wanted -3 N" in off.words()
    rot = ins(spec=POS.with_mode(5, AxisMode.FORCE), phase=Phase.FORCE, kind=Kind.FORCE,
              F_d=(0, 0, 0, 0, 0, 0.021), duration_s=0.2)
    (off,) = _run_forces([0.0], 0.005, rot).outcomes[0].off_setpoint
    assert (off.axis, off.unit, off.tolerance) == ("rz", "N·m", 0.0125)
    move = ins(spec=FORCE_Z, phase=Phase.FORCE, kind=Kind.MOVE, F_d=(0, 0, -3.0, 0, 0, 0),
               duration_s=0.1)
    assert _run_forces([-5.0], 0.005, move).outcomes[0].off_setpoint == ()


def test_the_takeover_ramp_ends_at_the_set_point_at_every_rate() -> None:
    """At 125 Hz the 20 ms ramp is 2.5 ticks: with round() it stopped at its 2nd tick
    (16 ms, smoothstep 0.90) and F_d stayed there for the whole statement — −5.539 N for
    −5.56 N (`rates servo 125Hz; contact z at -1in/s with damping; force z -20oz`)."""
    sim = FakeSim(table_z=X_HOME[2] - 0.01)
    sim.servo_period_s = 0.008
    dec = Decoder(approach_program())
    dec.begin(sim)
    for k in range(2000):
        sim.sense()
        if not dec.tick(sim):
            break
        sim.advance()
        sim.t_s = (k + 1) * 0.008
    *_, frc = dec.outcomes
    assert frc.ramp_from_N is not None
    assert sim.servo.tasks[-1][2][2] == -5.56  # exactly the set-point, not 97 % of the way


def test_an_unloading_takeover_starts_the_integral_afresh() -> None:
    """`sensor wrist; rates servo 250Hz; contact z with damping; free x y for 400ms`: the
    impact leaves the tool stuck at −20 N; over the unloading ramp the force integral
    learnt +15 N of the friction that resisted the lift (pointing the wrong way once the
    tool stops), took 0.2 s to unwind, and the 1 N preload ended at −0.44 N. Reset at the
    ramp's end, it ends within the settle tolerance."""
    from runtime.plant import PlantConfig
    from runtime.simulation import SimConfig, Simulation

    prog = _impact_then_free_xy(0.0508, 0.1, 0.4, line=3)
    ends = {}
    for reset in (True, False):
        sim = Simulation(SimConfig(servo_rate_hz=250.0,
                                   plant=PlantConfig(sensor=Sensor.WRIST)))
        dec = Decoder(prog, settings=DecoderSettings(unload_reset_integral=reset))
        assert sim.run(dec, max_time_s=3.0).ok
        ends[reset] = dec.outcomes[-1]
    assert ends[True].off_setpoint == ()
    assert ends[False].off_setpoint and ends[False].off_setpoint[0].got > -0.75


def test_the_unloading_ramp_right_after_an_undamped_contact_keeps_it() -> None:
    """`rates servo 250Hz; contact z at -4in/s; free x for 500ms` (finger): the takeover
    comes on the contact tick, from the impact's transient down to the 1 N preload; in
    20 ms it rebounded off the surface (contact_lost). The unloading ramp keeps it."""
    from runtime.plant import PlantConfig
    from runtime.simulation import SimConfig, Simulation

    prog = [
        ins(Approach((0.0, 0.0, -0.1016)), kind=Kind.APPROACH, line=1,
            contact=ContactGuard((0.0, 0.0, -1.0), threshold_N=0.5, travel_m=0.05)),
        ins(spec=FORCE_Z.with_mode(0, AxisMode.FREE), phase=Phase.FORCE, kind=Kind.FREE,
            line=2, F_d=(0, 0, -1.0, 0, 0, 0), duration_s=0.5),
    ]
    for after_contact in (True, False):
        sim = Simulation(SimConfig(servo_rate_hz=250.0, plant=PlantConfig()))
        dec = Decoder(prog, settings=DecoderSettings(unload_after_contact=after_contact))
        res = sim.run(dec, max_time_s=3.0)
        if after_contact:
            assert res.ok, res.fault
        else:
            assert res.fault is not None and res.fault.kind == "contact_lost"


def test_a_force_ringing_about_its_set_point_is_off_it() -> None:
    """A press ringing ±35 N about its −22 N set-point has its 50 ms mean on it, and
    the run must not end "ok". A mean |F − F_d| over OFF_RINGING × the
    tolerance is off the set-point too; sensor-level noise is not."""
    from runtime.decoder import OFF_RINGING

    instr = ins(spec=FORCE_Z, phase=Phase.FORCE, kind=Kind.FORCE, line=5,
                F_d=(0, 0, -3.0, 0, 0, 0), duration_s=0.3)
    ring = [-3.0 + (2.0 if k % 2 else -2.0) for k in range(200)]  # mean −3 N, ±2 N
    (off,) = _run_forces(ring, 0.005, instr).outcomes[0].off_setpoint
    assert off.got == pytest.approx(-3.0, abs=0.2) and off.ringing
    assert off.mean_abs_error == pytest.approx(2.0) and "it rings" in off.words()
    assert off.mean_abs_error > OFF_RINGING * off.tolerance
    noise = [-3.0 + (0.1 if k % 2 else -0.1) for k in range(200)]
    assert _run_forces(noise, 0.005, instr).outcomes[0].off_setpoint == ()


def test_a_free_axis_holds_no_force_so_it_cannot_lose_a_contact() -> None:
    """Issue 18 item 4.2: F_d (base frame) projected back on a rotated frame's free axis
    leaves 1e-16 N of rounding, which counted as a force to hold: the run faulted "contact
    lost: force along (0.50, 0.87, 0.00 …) 0.00 N (desired 0.00 N)" at the `free` line. A free
    axis has no set-point, and a force axis' rounding is none."""
    from cosmos_lang.running.session import Session, SessionOptions
    from runtime.decoder.force import axis_set_points, force_axes

    script = ("contact z at -1in/s with damping\nforce z -10oz for 0.3s\n"
              "frame force rotate z 60deg rotate x 10deg\nfree x for 0.5s\n")
    s = Session(SessionOptions(servo_rate_hz=500))
    free = s.compile(script)[-1]
    axes = force_axes(free.spec)
    assert any(float(u @ free.F_d) != 0.0 for u, m in zip(
        axes, [m for m in free.spec.modes if m is not AxisMode.POSITION], strict=True)
        if m is AxisMode.FREE)  # the rounding is there
    assert [fd for fd, m in zip(axis_set_points(free.spec, axes, free.F_d),
                                [m for m in free.spec.modes if m is not AxisMode.POSITION],
                                strict=True) if m is AxisMode.FREE] == [0.0]
    r = s.execute(script, handle_sigint=False)
    assert r.ok, r.fault
    # a force axis' rounding is no set-point either
    tilt = rotvec_to_matrix(np.array([0.3, 0.2, 0.1]))
    tilted = replace(FORCE_Z, S_f=tuple(map(tuple, tilt.T)))  # type: ignore[arg-type]
    F_d = tilted.task_rotation.T @ np.array([0.0, 0.0, -2.0, 0.0, 0.0, 0.0])
    spec = tilted.with_mode(0, AxisMode.FORCE)
    fds = axis_set_points(spec, force_axes(spec), F_d)
    assert fds[0] == 0.0 and fds[1] == pytest.approx(-2.0)


@pytest.mark.parametrize("damping", [" with damping", ""])
def test_a_large_unloading_step_between_force_statements_ramps_and_keeps_the_contact(
        damping: str) -> None:
    """Issue 18 item 4.1: `force z -45oz` then `force z -4oz` at 200 Hz (finger) stepped
    the set-point: the law's first command threw the tool off the surface and the run
    faulted "contact lost" at the second line. The step ramps as an unloading takeover
    does, from the force the previous statement held; a 2:1 step (Figure 5's −40 → −20 oz)
    stays a step."""
    from cosmos_lang.running.session import Session, SessionOptions

    s = Session(SessionOptions(servo_rate_hz=200, sensor=Sensor.FINGER))
    r = s.execute(f"contact z at -1in/s{damping}\nforce z -45oz for 0.5s\n"
                  "force z -4oz for 0.5s\n", handle_sigint=False)
    assert r.ok, r.fault
    small = r.statements[-1].outcome
    assert small is not None and small.ramp_from_N is not None
    assert small.ramp_from_N[2] == pytest.approx(-45 * 0.278013851, rel=1e-6)
    r = Session(SessionOptions(servo_rate_hz=200, sensor=Sensor.FINGER)).execute(
        "contact z at -1in/s with damping\nforce z -40oz for 0.5s\nforce z -20oz for 0.5s\n",
        handle_sigint=False)
    assert r.ok, r.fault
    half = r.statements[-1].outcome
    assert half is not None and half.ramp_from_N is None
