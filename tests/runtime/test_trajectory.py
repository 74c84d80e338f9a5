"""Trajectory profiles: limits, exact endpoints, continuity, rotation slerp."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from runtime.trajectory import (
    ApproachProfile,
    CartesianTrajectory,
    ForceRamp,
    JointTrajectory,
    SpiralPath,
    TrajectoryError,
    TrapezoidProfile,
    matrix_to_rotvec,
    orientation_error,
    rotvec_to_matrix,
    rpy_to_matrix,
    spiral_arc_length,
)

DT = 1e-4


def _samples(profile: TrapezoidProfile, dt: float = DT) -> np.ndarray:
    ts = np.arange(0.0, profile.duration_s + 10 * dt, dt)
    return np.array([profile.sample(float(t)) for t in ts])


@given(
    d=st.floats(1e-4, 2.0),
    v=st.floats(0.01, 1.0),
    a=st.floats(0.05, 5.0),
)
@settings(max_examples=60, deadline=None)
def test_trapezoid_respects_limits_and_ends_exactly(d: float, v: float, a: float) -> None:
    p = TrapezoidProfile.plan(d, v, a)
    s = _samples(p, dt=p.duration_s / 2000)
    assert np.all(np.abs(s[:, 1]) <= v * (1 + 1e-9))
    assert np.all(np.abs(s[:, 2]) <= a * (1 + 1e-9))
    assert p.sample(p.duration_s) == (d, 0.0, 0.0)
    assert p.sample(p.duration_s + 1.0) == (d, 0.0, 0.0)
    assert p.sample(0.0) == (0.0, 0.0, 0.0)
    # Monotone, and ṡ integrates to s.
    assert np.all(np.diff(s[:, 0]) >= -1e-12)
    h = p.duration_s / 2000
    integral = np.sum(0.5 * (s[1:, 1] + s[:-1, 1])) * h
    assert integral == pytest.approx(d, rel=2e-3, abs=1e-9)


def test_trapezoid_is_time_optimal_within_limits() -> None:
    # Long move: cruise at v; time = d/v + v/a.
    p = TrapezoidProfile.plan(0.3, 0.1, 0.5)
    assert p.v_peak == pytest.approx(0.1)
    assert p.duration_s == pytest.approx(0.3 / 0.1 + 0.1 / 0.5)
    # Short move: triangle, peak speed sqrt(a d) < v.
    q = TrapezoidProfile.plan(0.005, 0.1, 0.5)
    assert q.v_peak == pytest.approx(math.sqrt(0.5 * 0.005))
    assert q.duration_s == pytest.approx(2 * math.sqrt(0.005 / 0.5))


def test_trapezoid_continuity() -> None:
    p = TrapezoidProfile.plan(0.2, 0.1, 0.5)
    s = _samples(p)
    # Position and velocity continuous: increments bounded by the limits.
    assert np.max(np.abs(np.diff(s[:, 0]))) <= 0.1 * DT * 1.0001
    assert np.max(np.abs(np.diff(s[:, 1]))) <= 0.5 * DT * 1.0001


def test_trapezoid_duration_is_honoured_or_stretched() -> None:
    p = TrapezoidProfile.plan(0.1, 0.5, 0.5, duration_s=2.0)
    assert p.duration_s == pytest.approx(2.0)
    assert not p.stretched
    assert p.sample(2.0)[0] == 0.1
    s = _samples(p)
    assert np.max(s[:, 2]) <= 0.5 + 1e-12
    # Too short for the acceleration limit: lengthened to the fastest profile.
    q = TrapezoidProfile.plan(0.1, 0.5, 0.5, duration_s=0.1)
    assert q.stretched
    assert q.duration_s == pytest.approx(2 * math.sqrt(0.1 / 0.5))


def test_trapezoid_rejects_bad_limits() -> None:
    with pytest.raises(TrajectoryError):
        TrapezoidProfile.plan(0.1, 0.0, 1.0)
    with pytest.raises(TrajectoryError):
        TrapezoidProfile.plan(-0.1, 1.0, 1.0)
    with pytest.raises(TrajectoryError):
        TrapezoidProfile.plan(0.1, 1.0, float("nan"))


@given(w=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3))
@settings(max_examples=80, deadline=None)
def test_rotvec_roundtrip(w: list[float]) -> None:
    w_arr = np.array(w)
    if np.linalg.norm(w_arr) > math.pi - 1e-3:
        w_arr *= (math.pi - 1e-3) / np.linalg.norm(w_arr)
    R = rotvec_to_matrix(w_arr)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.allclose(matrix_to_rotvec(R), w_arr, atol=1e-7)


def test_rotvec_near_pi() -> None:
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    R = rotvec_to_matrix(math.pi * axis)
    w = matrix_to_rotvec(R)
    assert abs(np.linalg.norm(w) - math.pi) < 1e-9
    assert np.allclose(rotvec_to_matrix(w), R, atol=1e-9)


def test_rpy_convention() -> None:
    r, p, y = 0.3, -0.2, 1.1

    def rx(a: float) -> np.ndarray:
        return rotvec_to_matrix(np.array([a, 0, 0]))

    def ry(a: float) -> np.ndarray:
        return rotvec_to_matrix(np.array([0, a, 0]))

    def rz(a: float) -> np.ndarray:
        return rotvec_to_matrix(np.array([0, 0, a]))

    assert np.allclose(rpy_to_matrix((r, p, y)), rz(y) @ ry(p) @ rx(r), atol=1e-12)


def _down() -> np.ndarray:
    return rotvec_to_matrix(np.array([math.pi, 0.0, 0.0]))  # tool pointing down


def test_cartesian_line_and_slerp() -> None:
    p0, p1 = np.array([0.4, 0.1, 0.3]), np.array([0.5, -0.05, 0.25])
    R0 = _down()
    R1 = rotvec_to_matrix(np.array([0.0, 0.0, 0.6])) @ R0
    tr = CartesianTrajectory(
        p0,
        R0,
        p1,
        R1,
        speed_m_s=0.1,
        accel_m_s2=0.5,
        angular_speed_rad_s=0.5,
        angular_accel_rad_s2=2.0,
    )
    x, R, v, a = np.zeros(3), np.zeros((3, 3)), np.zeros(6), np.zeros(6)
    ts = np.arange(0.0, tr.duration_s + 0.01, 1e-3)
    xs, Rs, vs, as_ = [], [], [], []
    for t in ts:
        tr.sample(float(t), x, R, v, a)
        xs.append(x.copy())
        Rs.append(R.copy())
        vs.append(v.copy())
        as_.append(a.copy())
    xs_a, vs_a, as_a = np.array(xs), np.array(vs), np.array(as_)
    # On the straight line, never past the ends.
    d = p1 - p0
    for xi in xs_a:
        s = float((xi - p0) @ d / (d @ d))
        assert -1e-12 <= s <= 1 + 1e-12
        assert np.linalg.norm(xi - (p0 + s * d)) < 1e-12
    # Exact endpoints.
    assert np.array_equal(xs_a[0], p0) and np.array_equal(xs_a[-1], p1)
    assert np.array_equal(Rs[-1], R1)
    assert np.allclose(Rs[0], R0, atol=1e-15)
    # Limits: linear and angular speed and acceleration.
    assert np.max(np.linalg.norm(vs_a[:, :3], axis=1)) <= 0.1 * (1 + 1e-9)
    assert np.max(np.linalg.norm(vs_a[:, 3:], axis=1)) <= 0.5 * (1 + 1e-9)
    assert np.max(np.linalg.norm(as_a[:, :3], axis=1)) <= 0.5 * (1 + 1e-9)
    assert np.max(np.linalg.norm(as_a[:, 3:], axis=1)) <= 2.0 * (1 + 1e-9)
    # Slerp: one fixed axis; the rotation angle from R0 grows monotonically.
    angles = [np.linalg.norm(orientation_error(Ri, R0)) for Ri in Rs]
    assert np.all(np.diff(angles) >= -1e-12)
    assert angles[-1] == pytest.approx(0.6)
    for Ri in Rs[1:-1:50]:
        w = orientation_error(Ri, R0)
        if np.linalg.norm(w) > 1e-6:
            assert np.allclose(w / np.linalg.norm(w), [0, 0, 1], atol=1e-9)
    # v_d is the derivative of the pose (finite differences).
    h = 1e-3
    fd = np.diff(xs_a, axis=0) / h
    assert np.max(np.abs(fd - 0.5 * (vs_a[1:, :3] + vs_a[:-1, :3]))) < 1e-3
    ws = [matrix_to_rotvec(Rs[i + 1] @ Rs[i].T) / h for i in range(len(Rs) - 1)]
    assert np.max(np.abs(np.array(ws) - 0.5 * (vs_a[1:, 3:] + vs_a[:-1, 3:]))) < 2e-3


def test_cartesian_rotation_only_and_zero_move() -> None:
    R0 = _down()
    R1 = rotvec_to_matrix(np.array([0.2, 0.0, 0.0])) @ R0
    p = np.array([0.4, 0.0, 0.3])
    tr = CartesianTrajectory(p, R0, p, R1)
    assert tr.length_m == 0.0 and tr.angle_rad == pytest.approx(0.2)
    assert tr.duration_s > 0.0
    z = CartesianTrajectory(p, R0, p, R0)
    assert z.duration_s == 0.0
    x, R, v, a = np.zeros(3), np.zeros((3, 3)), np.zeros(6), np.zeros(6)
    assert z.sample(0.0, x, R, v, a)
    assert np.array_equal(x, p) and not v.any()


def test_cartesian_duration_sets_speed() -> None:
    p0, p1 = np.zeros(3), np.array([0.0, 0.0, -0.05])
    tr = CartesianTrajectory(p0, np.eye(3), p1, np.eye(3), speed_m_s=1.0, duration_s=1.0)
    assert tr.duration_s == pytest.approx(1.0)
    assert tr.peak_speed_m_s < 0.06


def test_joint_trajectory_smooth_and_limited() -> None:
    q0 = np.array([0.0, 0.7, 3.1, 0.0, -0.7, 0.0])
    q1 = q0 + np.array([0.5, -0.2, 0.1, 0.3, 0.0, -1.0])
    tr = JointTrajectory(q0, q1, joint_speed_rad_s=0.8, joint_accel_rad_s2=2.0)
    ts = np.linspace(0.0, tr.duration_s, 2001)
    S = [tr.sample(float(t)) for t in ts]
    q = np.array([s[0] for s in S])
    qd = np.array([s[1] for s in S])
    qdd = np.array([s[2] for s in S])
    assert np.array_equal(q[-1], q1) and np.allclose(q[0], q0)
    assert np.max(np.abs(qd)) <= 0.8 * (1 + 1e-6)
    assert np.max(np.abs(qdd)) <= 2.0 * (1 + 1e-3)
    assert np.allclose(qd[0], 0) and np.allclose(qd[-1], 0)
    assert np.allclose(qdd[0], 0) and np.allclose(qdd[-1], 0, atol=1e-9)
    h = ts[1] - ts[0]
    assert np.max(np.abs(np.diff(q, axis=0) / h - 0.5 * (qd[1:] + qd[:-1]))) < 1e-4


def test_approach_profile_ramps_then_constant() -> None:
    ap = ApproachProfile(speed=0.1, accel=0.5)
    assert ap.sample(0.0) == (0.0, 0.0, 0.0)
    _, v, a = ap.sample(0.1)
    assert (v, a) == pytest.approx((0.05, 0.5))
    d1, v1, a1 = ap.sample(1.0)
    assert (v1, a1) == (0.1, 0.0)
    assert d1 == pytest.approx(0.5 * 0.1 * 0.2 + 0.1 * 0.8)


def test_force_ramp() -> None:
    F0 = (0.0, 0.0, -2.0, 0.0, 0.0, 0.0)
    F1 = (0.0, 0.0, -5.0, 0.0, 0.0, 0.0)
    r = ForceRamp(F0, F1, 0.02)
    out = np.zeros(6)
    assert not r.sample(0.0, out) and out[2] == -2.0
    r.sample(0.01, out)
    assert out[2] == pytest.approx(-3.5)
    vals = []
    for t in np.linspace(0, 0.02, 21):
        r.sample(float(t), out)
        vals.append(out[2])
    assert np.all(np.diff(vals) <= 1e-12)
    assert r.sample(0.02, out) and out[2] == -5.0


def test_joint_trajectory_respects_the_arms_joint_speed_limits() -> None:
    q0 = np.zeros(7)
    q1 = np.radians([0, 45, 0, -45, 0, 0, 30])
    limits = (2.175,) * 4 + (2.61,) * 3  # the Panda's (runtime.robots.PANDA)
    free = JointTrajectory(q0, q1, duration_s=0.3)
    assert free.duration_s == 0.3  # without limits the given time stands
    traj = JointTrajectory(q0, q1, duration_s=0.3, joint_speed_limits_rad_s=limits)
    assert traj.duration_s > 0.3
    peak = np.max(np.abs([traj.sample(t)[1] for t in np.linspace(0, traj.duration_s, 401)]),
                  axis=0)
    assert np.all(peak <= np.asarray(limits) * (1 + 1e-6))
    assert np.max(peak / np.asarray(limits)) > 0.99  # lengthened just enough
    slow = JointTrajectory(q0, q1, duration_s=5.0, joint_speed_limits_rad_s=limits)
    assert slow.duration_s == 5.0  # a move slow enough is not touched
    with pytest.raises(TrajectoryError):
        JointTrajectory(q0, q1, joint_speed_limits_rad_s=(1.0,) * 6)


# --- the search spiral ------------------------------------------------------------------


def _run_spiral(sp: SpiralPath) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every step's (x (3,), v (3,), a (3,)) until the spiral is complete (its last row at
    rest at the end)."""
    xs, vs, accs = [], [], []
    x, v, a = np.zeros(3), np.zeros(6), np.zeros(6)
    while True:
        sp.sample(x, v, a)
        xs.append(x.copy())
        vs.append(v[:3].copy())
        accs.append(a[:3].copy())
        if sp.done:
            break
        sp.step()
    return np.array(xs), np.array(vs), np.array(accs)


U, V = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])


@settings(max_examples=25, deadline=None)
@given(radius=st.floats(0.5e-3, 6e-3), pitch=st.floats(0.3e-3, 2e-3),
       speed=st.floats(0.002, 0.03))
def test_the_spiral_is_archimedean_within_its_speed(radius: float, pitch: float,
                                                    speed: float) -> None:
    """r = P θ/2π in the plane of u, v about the centre (the radius grows by the pitch each
    turn), out to R; the path speed at most V, the centripetal acceleration within a;
    the velocity is the positions' derivative; it ends at rest at r = R."""
    T, acc = 1e-3, 0.5
    c = np.array([0.4, -0.1, 0.3])
    sp = SpiralPath(c, U, V, radius, pitch, speed, accel_m_s2=acc, period_s=T)
    xs, vs, accs = _run_spiral(sp)
    d = xs - c
    np.testing.assert_allclose(d[:, 2], 0.0, atol=1e-15)  # in the plane
    r = np.hypot(d[:, 0], d[:, 1])
    theta = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    inside = r > 1e-9  # the angle of the centre itself is none
    np.testing.assert_allclose(r[inside], pitch * theta[inside] / (2 * math.pi), rtol=1e-9,
                               atol=1e-12)
    assert r[-1] == pytest.approx(radius, rel=1e-9)
    assert np.all(np.diff(r) >= -1e-15)  # outward only
    sd = np.linalg.norm(vs, axis=1)
    assert sd.max() <= speed * (1 + 1e-9)
    np.testing.assert_allclose(vs[-1], 0.0)
    # the velocity is the derivative of the positions (trapezoid steps)
    np.testing.assert_allclose(np.diff(xs[:-1], axis=0), 0.5 * (vs[:-2] + vs[1:-1]) * T,
                               atol=speed * T * 0.05)
    # centripetal: the acceleration across the path within a (and the tangential too)
    t_hat = vs[1:-1] / sd[1:-1, None]
    a_t = np.einsum("ij,ij->i", accs[1:-1], t_hat)
    a_n = np.linalg.norm(accs[1:-1] - a_t[:, None] * t_hat, axis=1)
    assert a_n.max() <= acc * 1.01
    # (the stop √(2a(L − s)) is stepped in whole periods: its deceleration is a few % over
    # a, and up to 1.6 a over the final 10 ms)
    assert np.abs(a_t[:-10]).max() <= acc * 1.1 and np.abs(a_t).max() <= 2.0 * acc


def test_the_spiral_reaches_its_speed_and_its_length_in_about_its_time() -> None:
    """A 3 mm spiral of pitch 1 mm at 10 mm/s: its length is the arc length of r = bθ, it
    travels at V after the slower first turn, in about L/V + V/a."""
    sp = SpiralPath(np.zeros(3), U, V, 3e-3, 1e-3, 0.01, accel_m_s2=0.5, period_s=1e-3)
    b = 1e-3 / (2 * math.pi)
    assert sp.length_m == pytest.approx(spiral_arc_length(b, 6 * math.pi))
    # the arc length against a fine polyline of the curve
    th = np.linspace(0.0, 6 * math.pi, 200001)
    pts = np.c_[b * th * np.cos(th), b * th * np.sin(th)]
    assert sp.length_m == pytest.approx(float(np.sum(np.linalg.norm(np.diff(pts, axis=0),
                                                                    axis=1))), rel=1e-6)
    xs, vs, _ = _run_spiral(sp)
    sd = np.linalg.norm(vs, axis=1)
    assert sd.max() == pytest.approx(0.01, rel=1e-9)
    duration = (len(xs) - 1) * 1e-3
    assert sp.nominal_duration_s <= duration <= 1.25 * sp.nominal_duration_s
    # the path travelled is the spiral's length
    assert float(np.sum(np.linalg.norm(np.diff(xs, axis=0), axis=1))) == pytest.approx(
        sp.length_m, rel=1e-3)


def test_the_spiral_refuses_a_bad_size() -> None:
    with pytest.raises(TrajectoryError):
        SpiralPath(np.zeros(3), U, V, 0.0, 1e-3, 0.01, period_s=1e-3)
    with pytest.raises(TrajectoryError):
        SpiralPath(np.zeros(3), U, V, 3e-3, -1e-3, 0.01, period_s=1e-3)
