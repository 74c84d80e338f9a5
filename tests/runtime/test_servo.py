"""The servo's control law (eq. 18/22/23/24) against a direct evaluation of the
equations from the model, and the gain rule. No simulation here."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from runtime.gains import DAMPING_KVT, FORCE_OMEGA_T, ResolvedGains, default_gains
from runtime.instructions import AxisMode, Gains, Phase, Spec
from runtime.model import Q_HOME_RAD, RobotModel
from runtime.rules import motion_acceleration, motion_integral_step
from runtime.servo import Servo, ServoSettings, Setpoint, rotation_exp, rotation_log

LIMITS = np.array([97.6, 186.4, 89.4, 24.2, 20.1, 21.3])
BIG = np.full(6, 1e9)  # no clipping, to compare the law itself


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel()


def gains(**kw: float) -> ResolvedGains:
    base = dict(
        kp_pos=400.0, kv_pos=40.0, kp_ori=300.0, kv_ori=35.0,
        kf=3.0, kv_force=50.0, ki_force=0.0, kv_impact=80.0, kf_free=0.7,
    )  # fmt: skip
    base.update(kw)
    return ResolvedGains(**base)


def tilted_force_spec(angle_rad: float = 0.2) -> Spec:
    """Force along a force frame tilted about base y; free rotation about rz."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    S_f = ((c, 0.0, -s), (0.0, 1.0, 0.0), (s, 0.0, c))  # rows: force-frame axes in base
    spec = Spec.position_everywhere(S_f=S_f).with_mode(2, AxisMode.FORCE)
    return spec.with_mode(5, AxisMode.FREE)


def direct_eq18(
    model: RobotModel,
    q: np.ndarray,
    qd: np.ndarray,
    F_s: np.ndarray,
    sp: Setpoint,
    spec: Spec,
    phase: Phase,
    F_d: np.ndarray,
    g: ResolvedGains,
    damping: str,
    integral: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Γ = Jᵀ[Λ Ω F*_m + Ω̃ F*_a] + b̃ + g, straight from the paper, at the true pose; F*_m
    per axis by ``runtime.rules.motion_acceleration`` (eq. 7, the motion integral
    ``integral`` included)."""
    J = model.jacobian(q)
    Lam = model.Lambda(q)
    x, R = model.pose(q)
    xdot = J @ qd
    e = np.r_[x - sp.x_d, rotation_log(R @ sp.R_d.T)]
    kp = np.r_[[g.kp_pos] * 3, [g.kp_ori] * 3]
    kv = np.r_[[g.kv_pos] * 3, [g.kv_ori] * 3]
    Fm = motion_acceleration(sp.a_d, sp.v_d, e, xdot, integral, kp, kv)
    Om, Ot = spec.Omega, spec.Omega_tilde
    kv_a = g.kv_impact if phase is Phase.IMPACT else g.kv_force
    damp = kv_a * (Ot @ Lam @ Ot @ xdot if damping == "projected" else Lam @ xdot)
    if phase is Phase.IMPACT:  # eq. 24 plus the decoder's held force (no force feedback)
        Fa = Ot @ F_d - damp
    else:
        Fd = np.zeros(6) if phase is Phase.FREE else Ot @ F_d
        # k_f on the force axes, k_f,free on the free ones (task frame)
        R6 = spec.task_rotation
        kf6 = [g.kf if m is AxisMode.FORCE else g.kf_free if m is AxisMode.FREE else 0.0
               for m in spec.modes]
        Kf = R6.T @ np.diag(kf6) @ R6
        Fa = Ot @ (Fd + g.kf * Fd - Kf @ F_s) - damp
    return J.T @ (Lam @ Om @ Fm + Ot @ Fa) + model.b_tilde(q, qd) + model.gravity(q)


@pytest.mark.parametrize("damping", ["projected", "full"])
@pytest.mark.parametrize("phase", [Phase.FREE, Phase.IMPACT, Phase.FORCE])
def test_tick_is_eq18_at_the_slow_update(model: RobotModel, damping: str, phase: Phase) -> None:
    rng = np.random.default_rng(1)
    q = Q_HOME_RAD + rng.normal(scale=0.1, size=6)
    qd = rng.normal(scale=0.3, size=6)
    F_s = rng.normal(scale=3.0, size=6)
    F_d = np.array([0.0, 0.0, -5.0, 0.0, 0.0, 0.0])
    spec = tilted_force_spec()
    g = gains()
    servo = Servo(model, BIG, ServoSettings(damping=damping))  # type: ignore[arg-type]
    servo.update_dynamics(q)
    servo.set_task(spec, phase, F_d, g)
    x, R = model.pose(q)
    sp = Setpoint(
        x + np.array([0.01, -0.02, 0.005]), rotation_exp(np.array([0.05, -0.03, 0.1])) @ R
    )
    sp.v_d[:] = rng.normal(scale=0.1, size=6)
    sp.a_d[:] = rng.normal(scale=0.5, size=6)
    tau = servo.tick(q, qd, F_s, sp)
    expected = direct_eq18(model, q, qd, F_s, sp, spec, phase, F_d, g, damping)
    np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-8)
    assert not servo.saturated


def test_the_motion_law_is_the_rules_law(model: RobotModel) -> None:
    """The servo's position loop, folded into W z, is ``runtime.rules``' law along each
    axis (the one the advisor's probe simulates): the motion integral steps and clamps as
    ``motion_integral_step`` and enters F*_m as ``motion_acceleration``."""
    rng = np.random.default_rng(3)
    q = Q_HOME_RAD + rng.normal(scale=0.1, size=6)
    qd = rng.normal(scale=0.3, size=6)
    g = gains(ki_pos=4000.0, ki_ori=3000.0)
    st = ServoSettings()
    servo = Servo(model, BIG, st, servo_period_s=2e-3)
    servo.update_dynamics(q)
    spec = Spec.position_everywhere()
    servo.set_task(spec, Phase.FREE, np.zeros(6), g)
    x, R = model.pose(q)
    sp = Setpoint(x + np.array([0.02, -0.01, 0.004]),
                  rotation_exp(np.array([0.04, -0.02, 0.03])) @ R)
    sp.v_d[:] = rng.normal(scale=0.1, size=6)
    e = np.r_[x - sp.x_d, rotation_log(R @ sp.R_d.T)]
    ki_T = np.r_[[g.ki_pos] * 3, [g.ki_ori] * 3] * 2e-3
    limit = servo.motion_integral_limit.copy()
    integral = np.zeros(6)
    for _ in range(60):  # long enough for the position axes' clamp
        tau = servo.tick(q, qd, np.zeros(6), sp)
        integral = np.array([motion_integral_step(i, k, ei, lim) for i, k, ei, lim
                             in zip(integral, ki_T, e, limit, strict=True)])
        np.testing.assert_allclose(servo.motion_integral, integral, rtol=1e-12, atol=1e-15)
        expected = direct_eq18(model, q, qd, np.zeros(6), sp, spec, Phase.FREE, np.zeros(6),
                               g, "projected", integral)
        np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-8)
    assert np.any(np.abs(integral[:3]) == limit[:3])  # clamped


def test_projected_damping_ignores_position_axis_velocity(model: RobotModel) -> None:
    """A velocity of the position-controlled axes makes no force-axis damping when
    projected (eq. 22), but does through Λ's off-diagonal terms with the full form."""
    q = Q_HOME_RAD.copy()
    spec = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)
    J = model.jacobian(q)
    xdot = np.array([0.08, 0.0, 0.0, 0.0, 0.28, 0.0])  # x and pitch, as seen at impact
    qd = np.linalg.solve(J, xdot)
    out = {}
    for damping in ("projected", "full"):
        s = Servo(model, BIG, ServoSettings(damping=damping))
        s.update_dynamics(q)
        s.set_task(spec, Phase.IMPACT, np.zeros(6), gains(kp_pos=0, kv_pos=0, kp_ori=0, kv_ori=0))
        x, R = model.pose(q)
        out[damping] = s.tick(q, qd, np.zeros(6), Setpoint(x, R)).copy() - s.W[:, -1]
    # Operational force the damping commands along z (Jᵀ is invertible here).
    Fz = {k: float(np.linalg.solve(J.T, v - (model.b_tilde(q, qd)))[2]) for k, v in out.items()}
    assert abs(Fz["projected"]) < 1e-9
    Lam = model.Lambda(q)
    assert Fz["full"] == pytest.approx(-80.0 * float(Lam[2] @ xdot), rel=1e-9)
    assert abs(Fz["full"]) > 1.0  # newtons: enough to matter at 20 oz (5.6 N)


def test_impact_phase_has_no_force_feedback(model: RobotModel) -> None:
    q = Q_HOME_RAD.copy()
    s = Servo(model, BIG)
    s.update_dynamics(q)
    spec = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)
    s.set_task(spec, Phase.IMPACT, np.array([0, 0, -5.0, 0, 0, 0]), gains())
    x, R = model.pose(q)
    sp = Setpoint(x, R)
    a = s.tick(q, np.zeros(6), np.zeros(6), sp).copy()
    b = s.tick(q, np.zeros(6), np.array([1.0, 2.0, -20.0, 0.1, 0.2, 0.3]), sp).copy()
    np.testing.assert_array_equal(a, b)
    # and in the force phase the same reading changes the command by Jᵀ Ω̃ (−k_f F_s)
    s.set_task(spec, Phase.FORCE, np.array([0, 0, -5.0, 0, 0, 0]), gains())
    a = s.tick(q, np.zeros(6), np.zeros(6), sp).copy()
    F_s = np.array([1.0, 2.0, -20.0, 0.1, 0.2, 0.3])
    b = s.tick(q, np.zeros(6), F_s, sp).copy()
    expected = model.jacobian(q).T @ (spec.Omega_tilde @ (-3.0 * F_s))
    np.testing.assert_allclose(b - a, expected, rtol=1e-9, atol=1e-9)


def test_integral_accumulates_clamps_and_resets(model: RobotModel) -> None:
    q = Q_HOME_RAD.copy()
    s = Servo(model, BIG, ServoSettings(integral_limit_N=2.0), servo_period_s=1e-3)
    s.update_dynamics(q)
    spec = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)
    F_d = np.array([0, 0, -5.0, 0, 0, 0])
    s.set_task(spec, Phase.FORCE, F_d, gains(ki_force=100.0))
    x, R = model.pose(q)
    sp = Setpoint(x, R)
    F_s = np.array([3.0, 0.0, -4.0, 0.0, 0.0, 0.0])  # error −1 N on z; x is not a force axis
    s.tick(q, np.zeros(6), F_s, sp)
    np.testing.assert_allclose(s.integral_N, [0, 0, 100.0 * 1e-3 * -1.0, 0, 0, 0])
    for _ in range(100):
        s.tick(q, np.zeros(6), F_s, sp)
    np.testing.assert_allclose(s.integral_N, [0, 0, -2.0, 0, 0, 0])  # anti-windup clamp
    s.set_task(spec, Phase.IMPACT, F_d, gains(ki_force=100.0))
    assert not s.integral_N.any()  # reset at a phase change
    s.set_task(spec, Phase.FORCE, F_d, gains(ki_force=0.0))
    s.tick(q, np.zeros(6), F_s, sp)
    assert not s.integral_N.any()  # off: exactly the paper's law


def test_saturation_clips_to_the_limits(model: RobotModel) -> None:
    q = Q_HOME_RAD.copy()
    s = Servo(model, LIMITS)
    s.update_dynamics(q)
    s.set_task(Spec.position_everywhere(), Phase.FREE, np.zeros(6), gains(kp_pos=1e6))
    x, R = model.pose(q)
    tau = s.tick(q, np.zeros(6), np.zeros(6), Setpoint(x + np.array([0.1, 0.0, 0.1]), R))
    assert s.saturated
    assert np.all(np.abs(tau) <= LIMITS + 1e-12)
    assert np.any(np.isclose(np.abs(tau), LIMITS))
    tau = s.tick(q, np.zeros(6), np.zeros(6), Setpoint(x, R))
    assert not s.saturated


def test_estimator_tracks_the_pose_between_slow_updates(model: RobotModel) -> None:
    q0 = Q_HOME_RAD.copy()
    s = Servo(model, BIG)
    s.update_dynamics(q0)
    s.set_task(Spec.position_everywhere(), Phase.FREE, np.zeros(6), gains())
    x0, R0 = model.pose(q0)
    dq = np.array([0.002, -0.003, 0.004, 0.01, -0.01, 0.02])  # ~10 ms of motion
    x1, R1 = model.pose(q0 + dq)
    s.tick(q0 + dq, np.zeros(6), np.zeros(6), Setpoint(x0, R0))
    assert np.linalg.norm(s.x - x1) < 0.05 * np.linalg.norm(x1 - x0)
    assert np.linalg.norm(s.x - x1) < 2e-5
    moved = np.linalg.norm(rotation_log(R1 @ R0.T))
    assert np.linalg.norm(rotation_log(s.R @ R1.T)) < 0.01 * moved  # second-order error
    # rpy of the estimate agrees with the exact orientation's
    roll, pitch, yaw = s.rpy()
    Rr = rotation_exp(np.array([0, 0, yaw])) @ rotation_exp(np.array([0, pitch, 0]))
    Rr = Rr @ rotation_exp(np.array([roll, 0, 0]))
    assert np.linalg.norm(rotation_log(Rr @ R1.T)) < 1e-3


def test_tick_reuses_its_arrays(model: RobotModel) -> None:
    q = Q_HOME_RAD.copy()
    s = Servo(model, LIMITS)
    s.update_dynamics(q)
    s.set_task(Spec.position_everywhere(), Phase.FREE, np.zeros(6), gains())
    x, R = model.pose(q)
    sp = Setpoint(x, R)
    a = s.tick(q, np.zeros(6), np.zeros(6), sp)
    b = s.tick(q, np.ones(6) * 0.1, np.zeros(6), sp)
    assert a is b is s.tau


@pytest.mark.parametrize("angle", [0.0, 1e-6, 0.3, 2.0, math.pi - 1e-3, math.pi])
def test_rotation_log_exp_round_trip(angle: float) -> None:
    rng = np.random.default_rng(int(angle * 1000))
    for _ in range(5):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = rotation_exp(axis * angle)
        w = np.array(rotation_log(R))
        np.testing.assert_allclose(rotation_exp(w), R, atol=1e-7)
        assert np.linalg.norm(w) == pytest.approx(angle, abs=1e-6)


# --- the gain rule ---------------------------------------------------------------

K_E, M_EFF, M_Z = 47_619.0, 6.86, 13.35


@pytest.mark.parametrize("rate", [200.0, 500.0, 1000.0, 2000.0])
@pytest.mark.parametrize("latency", [0, 1, 2])
def test_default_gains_respect_their_margins(rate: float, latency: int) -> None:
    T = 1.0 / rate
    g = default_gains(T, K_E, M_EFF, latency, m_z_kg=M_Z)
    T_eff = T * (1 + latency)
    omega_f = math.sqrt((1 + g.kf) * K_E / M_EFF)
    assert g.kf >= 0.0
    assert omega_f * T_eff <= FORCE_OMEGA_T + 1e-9 or g.kf == 0.0
    assert g.kv_force * T_eff * M_Z / M_EFF <= DAMPING_KVT + 1e-9
    assert g.kv_impact * T_eff * M_Z / M_EFF <= DAMPING_KVT + 1e-9
    assert g.kp_pos == pytest.approx((g.kv_pos / 2) ** 2)  # critically damped unit mass
    assert g.kv_pos * T_eff < 0.5
    assert g.ki_force >= 0.0


def test_default_gains_slow_down_with_period_and_latency() -> None:
    fast = default_gains(1e-3, K_E, M_EFF, 0, m_z_kg=M_Z)
    slow = default_gains(5e-3, K_E, M_EFF, 0, m_z_kg=M_Z)
    late = default_gains(5e-3, K_E, M_EFF, 1, m_z_kg=M_Z)
    assert fast.kf > slow.kf >= late.kf
    assert fast.kp_pos > slow.kp_pos > late.kp_pos


def test_default_gains_overrides_take_precedence() -> None:
    g = default_gains(1e-3, K_E, M_EFF, 0, overrides=Gains(kf=2.5, ki_force=0.0))
    assert g.kf == 2.5 and g.ki_force == 0.0
    assert g.kp_pos == default_gains(1e-3, K_E, M_EFF, 0).kp_pos
    assert all(isinstance(v, float) for k, v in vars(g).items() if k != "force_law")
    assert g.force_law == "pi"
    paper = default_gains(1e-3, K_E, M_EFF, 0, overrides=Gains(force_law="paper"))
    assert paper.ki_force == 0.0 and paper.force_law == "paper"


def test_default_gains_reject_nonsense() -> None:
    with pytest.raises(ValueError):
        default_gains(0.0, K_E, M_EFF, 0)
    with pytest.raises(ValueError):
        default_gains(1e-3, K_E, -1.0, 0)


def test_changing_only_the_desired_force_keeps_W_and_the_integral(model: RobotModel) -> None:
    q = Q_HOME_RAD.copy()
    s = Servo(model, BIG)
    s.update_dynamics(q)
    spec = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)
    g = gains(ki_force=50.0)
    s.set_task(spec, Phase.FORCE, np.array([0, 0, -5.0, 0, 0, 0]), g)
    x, R = model.pose(q)
    s.tick(q, np.zeros(6), np.zeros(6), Setpoint(x, R))
    W, integral = s.W.copy(), s.integral_N.copy()
    s.set_task(spec, Phase.FORCE, np.array([0, 0, -10.0, 0, 0, 0]), g)  # a ramp step
    np.testing.assert_array_equal(s.W, W)
    np.testing.assert_array_equal(s.integral_N, integral)
    np.testing.assert_allclose(s.F_d, [0, 0, -10.0, 0, 0, 0])
    # a different gain does rebuild W
    s.set_task(spec, Phase.FORCE, np.array([0, 0, -10.0, 0, 0, 0]), gains(kv_force=99.0))
    assert not np.array_equal(s.W, W)


def test_integral_clamps_per_task_axis_in_a_rotated_frame(model: RobotModel) -> None:
    # A force frame tilted 20° about x: the clamp bounds the integral along z_f itself,
    # not each base component (which would let it reach up to √3× the limit).
    q = Q_HOME_RAD.copy()
    s = Servo(model, BIG, ServoSettings(integral_limit_N=2.0), servo_period_s=1e-3)
    s.update_dynamics(q)
    c, sn = math.cos(math.radians(20)), math.sin(math.radians(20))
    S_f = ((1.0, 0.0, 0.0), (0.0, c, -sn), (0.0, sn, c))
    spec = Spec(modes=Spec().with_mode(2, AxisMode.FORCE).modes, S_f=S_f)
    z_f = np.array(S_f[2])
    F_d = np.concatenate([-10.0 * z_f, np.zeros(3)])
    s.set_task(spec, Phase.FORCE, F_d, gains(ki_force=100.0))
    x, R = model.pose(q)
    sp = Setpoint(x, R)
    for _ in range(500):
        s.tick(q, np.zeros(6), np.zeros(6), sp)
    np.testing.assert_allclose(s.integral_N, [0, 0, -2.0, 0, 0, 0], atol=1e-12)


def test_free_axes_use_their_own_force_gain_and_no_integral(model: RobotModel) -> None:
    """A free axis closes the loop with k_f,free (not the normal contact's k_f) and
    integrates nothing: the table's friction read on it is not amplified k_f-fold."""
    q = Q_HOME_RAD.copy()
    s = Servo(model, BIG, servo_period_s=1e-3)
    s.update_dynamics(q)
    spec = Spec.position_everywhere().with_mode(2, AxisMode.FORCE).with_mode(0, AxisMode.FREE)
    g = gains(kf=20.0, kf_free=0.5, ki_force=100.0)
    s.set_task(spec, Phase.FORCE, np.array([0, 0, -5.0, 0, 0, 0]), g)
    x, R = model.pose(q)
    sp = Setpoint(x, R)
    F0 = np.array([0.0, 0.0, -5.0, 0.0, 0.0, 0.0])  # on the set-point: no error on z
    a = s.tick(q, np.zeros(6), F0, sp).copy()
    F1 = F0 + np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # friction read along free x
    b = s.tick(q, np.zeros(6), F1, sp).copy()
    expected = model.jacobian(q).T @ (spec.Omega_tilde @ np.array([-0.5 * 2.0, 0, 0, 0, 0, 0]))
    np.testing.assert_allclose(b - a, expected, rtol=1e-9, atol=1e-9)
    assert s.integral_N[0] == 0.0  # no integral on the free axis


@pytest.mark.parametrize("rate", [200.0, 500.0, 1000.0])
@pytest.mark.parametrize("k_t", [4.8e4, 1.0e6])
def test_free_axis_gain_keeps_its_margins(rate: float, k_t: float) -> None:
    g = default_gains(1.0 / rate, 4.8e4, 7.0, k_tangential_N_m=k_t, m_free_kg=10.0)
    assert 0.0 <= g.kf_free <= 1.0
    omega = math.sqrt((1.0 + g.kf_free) * k_t / 10.0)
    assert g.kf_free == 0.0 or omega / rate <= FORCE_OMEGA_T + 1e-9


def _free_in_contact(rate: float, sensor: str, push_N: float) -> dict[str, float]:
    """contact z, force z, then free x y with a push along x growing to push_N (the
    plant's helper), then without it, then force z: the figures of the free phases."""
    from cosmos_lang.running.session import Session, SessionOptions
    from runtime.instructions import Sensor

    s = Session(SessionOptions(servo_rate_hz=rate, sensor=Sensor(sensor)))
    r = s.execute("contact z at -1in/s with damping for 0.1s\nforce z -20oz for 0.2s",
                  handle_sigint=False)
    assert r.ok, r.fault
    sim = s.simulation
    x0 = float(sim.servo.x[0])
    i0, t0 = len(sim.trace), sim.t_s

    def hand(sim_: Any) -> None:  # a hand's push, growing over the statement
        sim_.plant.push((push_N * min(1.0, (sim_.t_s - t0) / 0.4), 0.0, 0.0))

    r = s.execute("free x y for 0.4s", on_tick=hand, handle_sigint=False)
    assert r.ok, r.fault
    x1 = float(sim.servo.x[0])
    sim.plant.push((0.0, 0.0, 0.0))
    i1 = len(sim.trace)
    r = s.execute("free x y for 0.3s\nforce z -20oz for 0.2s", handle_sigint=False)
    assert r.ok, r.fault
    tr = sim.trace
    vx, fz, fz_d = tr.column("vx", i1), tr.column("fz", i0), tr.column("fz_d", i0)
    moving = vx[np.abs(vx) > 1e-4]
    return {
        "moved_mm": (x1 - x0) * 1e3,
        "sign_changes": float(np.sum(np.diff(np.sign(moving)) != 0)),
        "fz_err_N": float(np.mean(np.abs(fz - fz_d)[len(fz) // 2:])),
    }


@pytest.mark.parametrize("sensor", ["finger", "wrist"])
@pytest.mark.parametrize("rate", [100.0, 200.0, 500.0, 1000.0])
def test_a_free_axis_in_contact_is_compliant_and_calm(rate: float, sensor: str) -> None:
    """Pushing along a free axis on a surface with friction moves the tool,
    nothing chatters once the push is gone, and the normal force stays at its set-point."""
    f = _free_in_contact(rate, sensor, push_N=10.0)
    assert f["moved_mm"] > 0.1  # the wrist: 0.16–0.4 mm (the joints' friction resists)
    assert f["sign_changes"] <= 4
    # The normal force at its set-point, where the advisor says the force loop serves;
    # where it warns (the wrist below 250 Hz: k_f ≤ 1.6, at 100 Hz none) only the free
    # axis is held to its promise (the normal force's error there: 1.6–3.3 N).
    from runtime.advisor import force_loop_advice
    from runtime.instructions import Sensor
    from runtime.robots import get

    if force_loop_advice(rate, 100.0, Sensor(sensor), get()).problem is None:
        assert f["fz_err_N"] < 0.5


@pytest.mark.parametrize("sensor", ["finger", "wrist"])
def test_free_right_after_contact_does_not_chatter(sensor: str) -> None:
    """'free x y' right after the contact (1 N preload), then a force. One k_v and k_f
    for force and free axes made the finger's x velocity flip sign 230 times in 0.5 s
    and the force fault on saturation; the wrist faulted in the free statement."""
    from cosmos_lang.running.session import Session, SessionOptions
    from runtime.instructions import Sensor

    s = Session(SessionOptions(servo_rate_hz=500.0, sensor=Sensor(sensor)))
    r = s.execute("contact z at -1in/s with damping for 0.1s\nfree x y for 0.5s\n"
                  "force z -20oz for 0.3s", handle_sigint=False)
    assert r.ok, r.fault
    tr = s.simulation.trace
    free = tr.column("line") == 2
    vx = tr.column("vx")[free]
    moving = vx[np.abs(vx) > 1e-4]
    assert np.sum(np.diff(np.sign(moving)) != 0) <= 6
    assert not tr.column("saturated").any()


def test_friction_feedforward_follows_the_law_and_stays_below_the_friction(
    model: RobotModel,
) -> None:
    """pi_fc adds c F_c ∘ clip(q̇/v_s + τ_push/(b F_c), −1, 1), τ_push the law's torque less
    Jᵀ Ω̃ F_s: at rest in the direction the law pushes past the sensed contact, never more
    than c F_c (< F_c) per joint; off in the impact phase."""
    q = Q_HOME_RAD.copy()
    st = ServoSettings()
    s = Servo(model, BIG, st, servo_period_s=1e-3)
    s.update_dynamics(q)
    spec = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)
    F_d = np.array([0, 0, -5.0, 0, 0, 0])
    x, R = model.pose(q)
    sp = Setpoint(x, R)
    F_s = np.array([0, 0, -1.0, 0, 0, 0])
    s.set_task(spec, Phase.FORCE, F_d, gains())
    plain = s.tick(q, np.zeros(6), F_s, sp).copy()
    s.set_task(spec, Phase.FORCE, F_d, gains(force_law="pi_fc"))
    fc = s.tick(q, np.zeros(6), F_s, sp).copy()
    coulomb = np.asarray(model.model.friction, dtype=float)
    J = model.jacobian(q)
    task = plain - model.gravity(q) - J.T @ F_s  # at rest b̃ = 0; F_s is along z only
    expected = st.friction_fraction * coulomb * np.clip(
        task / (st.friction_torque_band * coulomb), -1.0, 1.0)
    np.testing.assert_allclose(fc - plain, expected, atol=1e-9)
    assert np.all(np.abs(fc - plain) < coulomb)
    s.set_task(spec, Phase.IMPACT, F_d, gains(force_law="pi_fc"))
    a = s.tick(q, np.zeros(6), F_s, sp).copy()
    s.set_task(spec, Phase.IMPACT, F_d, gains())
    np.testing.assert_allclose(a, s.tick(q, np.zeros(6), F_s, sp), atol=1e-12)


def test_friction_feedforward_leaves_a_hold_on_its_setpoint_alone(model: RobotModel) -> None:
    """At rest with the sensed force on the set-point the stuck joints already hold the
    contact: pi_fc must not push on (it used to add c F_c per joint along Jᵀ F_d, and a
    Figure 6 hold crept from −40 to −43.4 oz in 0.3 s at 200 Hz)."""
    q = Q_HOME_RAD.copy()
    s = Servo(model, BIG, ServoSettings(), servo_period_s=1e-3)
    s.update_dynamics(q)
    spec = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)
    F_d = np.array([0, 0, -11.0, 0, 0, 0])
    x, R = model.pose(q)
    sp = Setpoint(x, R)
    s.set_task(spec, Phase.FORCE, F_d, gains())
    plain = s.tick(q, np.zeros(6), F_d, sp).copy()
    s.set_task(spec, Phase.FORCE, F_d, gains(force_law="pi_fc"))
    fc = s.tick(q, np.zeros(6), F_d, sp).copy()
    coulomb = np.asarray(model.model.friction, dtype=float)
    assert np.all(np.abs(fc - plain) < 1e-3 * coulomb)


def _figure(name: str, rate: float, law: str) -> list[Any]:
    import dataclasses
    from pathlib import Path

    from cosmos_lang.running.session import Session, SessionOptions
    from runtime import metrics

    path = Path(__file__).resolve().parents[2] / "examples" / f"{name}.cos"
    s = Session(SessionOptions(servo_rate_hz=rate), file=str(path))
    prog = [dataclasses.replace(i, gains=dataclasses.replace(i.gains, force_law=law))
            for i in s.compile(path.read_text())]
    r = s.execute(prog, handle_sigint=False)
    assert r.ok, r.fault
    tr = s.simulation.trace
    assert metrics.bounces(tr.column("fz"), tr.column("phase")) == 0
    return metrics.trace_force_steps(tr)


def test_figure6_at_the_paper_rates_with_friction_compensation() -> None:
    """The wrist at 200/100 Hz, friction on. With pi: rise 84 ms (the
    force waited in the joints' stiction, then crept). With pi_fc: rise ≤ 20 ms and
    error ≤ 3.2 oz, no bounce."""
    from cosmos_lang.language.units import OZ_N

    steps = _figure("figure6", 200.0, "pi_fc")
    assert max(st.rise_time_s for st in steps[1:] if st.rise_time_s) <= 0.020
    assert max(st.steady_state_error_N for st in steps) <= 3.2 * OZ_N


def test_figure6_at_the_default_rates_with_friction_compensation() -> None:
    """Figure 6 at 500/100 Hz with pi_fc: rise ≤ 6 ms, error ≤ 0.5 oz, overshoot ≤ 25 % (pi: 0.85
    oz and 31 %)."""
    from cosmos_lang.language.units import OZ_N

    steps = _figure("figure6", 500.0, "pi_fc")
    assert max(st.rise_time_s for st in steps[1:] if st.rise_time_s) <= 0.006
    assert max(st.steady_state_error_N for st in steps) <= 0.5 * OZ_N
    assert max(st.overshoot_pct for st in steps[1:]) <= 25.0


@pytest.mark.parametrize("script", [
    "sensor wrist\ncontact z at -1.969in/s\nfree x y",
    "sensor wrist\ncontact z with damping\nfree x y",
    "sensor wrist\ncontact z at -1.969in/s\nfree x for 0.4s\nforce z -20oz for 0.3s",
])
def test_free_axes_at_the_preload_do_not_cap_the_force_axis_damping(script: str) -> None:
    """With the wrist at the default rates, 'free x' at the 1 N preload
    right after the contact faulted on saturation: one k_v served force and free axes,
    capped by the free x axis' sampled-damper factor uᵀΛu·uᵀΛ⁻¹u ≈ 7, which cut z's
    damping 3× and let the force loop ring. Free axes now have their own k_v,free."""
    from cosmos_lang.running.session import Session, SessionOptions

    s = Session(SessionOptions())
    r = s.execute(script, handle_sigint=False)
    assert r.ok, r.fault
    assert s.simulation.trace.column("saturated").sum() <= 2


def test_free_axes_damping_is_capped_on_their_own_factor() -> None:
    """kv_free: at most kv_force, within the sampled damper's bound over the free axes."""
    T = 1.0 / 500.0
    g = default_gains(T, 1.7e5, 9.8, m_z_kg=15.3, damper_factor=1.6, free_damper_factor=7.3)
    assert g.kv_free is not None
    assert g.kv_free <= g.kv_force
    assert g.kv_free * T * 7.3 <= DAMPING_KVT + 1e-9
    assert g.kv_force * T * 1.6 <= DAMPING_KVT + 1e-9
    g0 = default_gains(T, 1.7e5, 9.8)
    assert g0.kv_free == g0.kv_force


@pytest.mark.parametrize("script, rate", [
    ("move y 0.5in", 40.0),
    ("move z 1in", 50.0),
    ("move joints (5, 45, -180, 0, -45, 0) deg", 40.0),
])
def test_small_moves_reach_their_target_at_slow_rates(script: str, rate: float) -> None:
    """At 40 Hz 'move y 0.5in' would not move at all and J1+5° stopped
    short — the soft P gain a slow loop affords cannot beat the joints' ~20 N of friction
    at the tool. The bounded motion integral (below 200 Hz) gets there."""
    from cosmos_lang.running.session import Session, SessionOptions

    s = Session(SessionOptions(servo_rate_hz=rate))
    r = s.execute(script, handle_sigint=False)
    assert r.ok, r.fault


def test_motion_integral_only_at_slow_rates_clamped_and_reset(model: RobotModel) -> None:
    assert default_gains(1 / 500, K_E, M_EFF).ki_pos == 0.0  # the figures unchanged
    g = default_gains(1 / 100, K_E, M_EFF)
    assert g.ki_pos > 0.0 and g.ki_ori == g.ki_pos
    servo = Servo(model, BIG, servo_period_s=1 / 100)
    servo.update_dynamics(Q_HOME_RAD)
    servo.set_task(Spec.position_everywhere(), Phase.FREE, np.zeros(6), g)
    sp = Setpoint()
    sp.hold(servo.x_slow + np.array([0.0, 0.5, 0.0]), servo.R_slow)  # far: winds up
    for _ in range(2000):
        servo.tick(Q_HOME_RAD, np.zeros(6), np.zeros(6), sp)
    lim = servo.motion_integral_limit[1]
    assert abs(servo.motion_integral[1]) == pytest.approx(lim)
    servo.reset_motion_integral()
    assert not servo.motion_integral.any()



class _Fixed:
    """An axis command that commands a fixed force along base z (an AxisCommand)."""

    def __init__(self, f_N: float) -> None:
        self.u = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
        self.f_N, self.F_d, self.integral_N = f_N, math.nan, 5.0

    def set_desired(self, F_d_u: float) -> None:
        self.F_d = F_d_u

    def align(self, u: np.ndarray) -> None:
        self.u[:] = u

    def command(self, F_s_u: float, v_u: float) -> float:
        return self.f_N


def test_the_laws_axis_command_replaces_the_command_along_its_axis(model: RobotModel) -> None:
    """An axis command (the compensator law's) replaces the force command along its axis
    while the law keeps it (the force phase), is dropped outside it, and restarts its
    integral with the servo's (``reset_force_integral``)."""
    q, qd = Q_HOME_RAD, np.zeros(6)
    F_s = np.array([0.0, 0.0, -3.0, 0.0, 0.0, 0.0])
    F_d = np.array([0.0, 0.0, -5.0, 0.0, 0.0, 0.0])
    force_z = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)
    g = replace(gains(ki_force=20.0), force_law="compensator")
    taus = []
    for f_N in (None, -4.0):
        s = Servo(model, BIG, servo_period_s=1e-3)
        s.update_dynamics(q)
        cmd = None if f_N is None else _Fixed(f_N)
        s.compensator = cmd
        s.set_task(force_z, Phase.FORCE, F_d, g)
        sp = Setpoint(*model.pose(q))
        taus.append(s.tick(q, qd, F_s, sp).copy())
    assert cmd is not None and cmd.F_d == -5.0 and s.compensator is cmd
    # Along z the command is −4 N instead of eq. 23's (1 + k_f) F_d − k_f F_s + k_i T e.
    f23 = (1 + g.kf) * -5.0 - g.kf * -3.0 + g.ki_force * 1e-3 * (-5.0 + 3.0)
    J = model.jacobian(q)
    np.testing.assert_allclose(taus[1] - taus[0], J.T @ ((-4.0 - f23) * cmd.u), atol=1e-9)
    s.reset_force_integral()
    assert not np.any(s.integral_N) and cmd.integral_N == 0.0
    s.set_task(force_z, Phase.IMPACT, F_d, g)
    assert s.compensator is None


def test_the_motion_integral_clamp_is_the_friction_at_the_tool(model: RobotModel) -> None:
    """The motion integral's clamp per task axis is Σ_j |(J A⁻¹)_ij| F_j, the acceleration
    the joints' Coulomb friction left by the feed-forward can give the tool, at least the
    settings' floor; with no friction, the floor."""
    st = ServoSettings()
    servo = Servo(model, BIG, st, servo_period_s=1 / 100)
    servo.update_dynamics(Q_HOME_RAD)
    servo.set_task(Spec.position_everywhere(), Phase.FREE, np.zeros(6),
                   default_gains(1 / 100, K_E, M_EFF))
    F_c = np.array([20.0, 10.0, 10.0, 5.0, 5.0, 30.0])
    servo.set_joint_friction(F_c)
    c = servo.coef
    a_fric = np.abs(np.linalg.solve(c.A, c.J_T)).T @ F_c
    floor = np.array([st.motion_integral_limit_m_s2] * 3 + [st.motion_integral_limit_rad_s2] * 3)
    np.testing.assert_allclose(servo.motion_integral_limit, np.maximum(a_fric, floor))
    assert np.any(a_fric > floor)  # the friction sizes it somewhere
    servo.set_joint_friction(np.zeros(6))
    np.testing.assert_array_equal(servo.motion_integral_limit, floor)
