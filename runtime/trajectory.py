"""Motion generation for the decoder: time profiles and the trajectories built on them.

Everything here is pure numpy and independent of the simulator, so it can be
unit-tested alone. Frames and units: base frame, SI (m, rad, s).

- ``TrapezoidProfile``: a scalar 0 → distance move with a trapezoidal (or, if too
  short to cruise, triangular) velocity profile under a speed and an acceleration
  limit, or stretched to a requested duration.
- ``CartesianTrajectory``: a straight line in position and a rotation-vector
  slerp in orientation, both driven by one normalised profile s(t) ∈ [0, 1] so
  they start and end together.
- ``JointTrajectory``: a quintic (minimum-jerk) joint-space move, zero velocity
  and acceleration at both ends.
- ``ApproachProfile``: constant-velocity travel with an acceleration-limited start.
- ``ForceRamp``: the smooth desired-force takeover after impact.

Rotation helpers (rpy, rotation vectors) live here too; they are used only by
the decoder and its tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# --- defaults (documented in docs/decoder.md) ---------------------------------

DEFAULT_SPEED_M_S = 0.10
"""Cruise speed of a straight-line move when the instruction gives neither speed nor duration."""
DEFAULT_ACCEL_M_S2 = 0.5
"""Acceleration limit of straight-line moves and of the approach start."""
DEFAULT_ANGULAR_SPEED_RAD_S = 0.5
DEFAULT_ANGULAR_ACCEL_RAD_S2 = 2.5
DEFAULT_JOINT_SPEED_RAD_S = 0.8
"""Peak joint speed of a joint move without a duration."""
DEFAULT_JOINT_ACCEL_RAD_S2 = 2.0
"""Peak joint acceleration of a joint move without a duration."""

# Quintic s(τ) = 10τ³ − 15τ⁴ + 6τ⁵: peak ṡ = 15/8, peak |s̈| = 10/√3 (per unit T, T²).
_QUINTIC_PEAK_VEL = 15.0 / 8.0
_QUINTIC_PEAK_ACC = 10.0 / math.sqrt(3.0)


class TrajectoryError(ValueError):
    """A trajectory request that cannot be planned (non-positive limits, NaNs)."""


# --- rotations ------------------------------------------------------------------


def skew(w: np.ndarray) -> np.ndarray:
    """[w]×, 3×3, so that skew(w) @ v == cross(w, v)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rotation_log(M: np.ndarray) -> tuple[float, float, float]:
    """log(M): the rotation vector (axis · angle, rad, angle in [0, π]) of a 3×3 rotation
    matrix, as three floats (the servo's every tick). Below 5e-4 rad the first order
    vee(M − Mᵀ)/2 (error θ²/6, where acos loses more); past 177.4° (cos θ ≤ −0.999, where
    sin θ no longer carries the axis) the axis from the symmetric part, exact at any angle:
    (M + Mᵀ)/2 = cos θ I + (1 − cos θ) a aᵀ; its sign from the skew part."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = M.tolist()
    c = 0.5 * (m00 + m11 + m22 - 1.0)
    vx, vy, vz = m21 - m12, m02 - m20, m10 - m01
    if c > 0.9999999:  # θ < 5e-4: log ≈ vee(M − Mᵀ)/2
        return 0.5 * vx, 0.5 * vy, 0.5 * vz
    if c > -0.999:
        th = math.acos(c)
        k = 0.5 * th / math.sin(th)
        return k * vx, k * vy, k * vz
    # θ near π: the axis from the symmetric part, its sign from the skew part.
    th = math.acos(max(c, -1.0))
    d = np.array([m00, m11, m22])
    i = int(np.argmax(d))
    a = np.empty(3)
    a[i] = math.sqrt(max((d[i] - c) / (1.0 - c), 0.0))
    S = 0.5 * (M + M.T)
    for j in range(3):
        if j != i:
            a[j] = S[i, j] / ((1.0 - c) * a[i])
    a /= np.linalg.norm(a)
    if a @ np.array([vx, vy, vz]) < 0:
        a = -a
    return th * float(a[0]), th * float(a[1]), th * float(a[2])


def rotation_exp(w: np.ndarray) -> np.ndarray:
    """exp([w]×) (3×3): rotation by |w| rad about w/|w| (Rodrigues)."""
    th = float(np.linalg.norm(w))
    K = skew(w)
    if th < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + (math.sin(th) / th) * K + ((1.0 - math.cos(th)) / th**2) * (K @ K)


def rotvec_to_matrix(w: np.ndarray) -> np.ndarray:
    """exp([w]×) of a rotation vector (3,), rad (``rotation_exp``)."""
    return rotation_exp(np.asarray(w, dtype=float))


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """log(R) as a rotation vector (3,), rad, angle in [0, π] (``rotation_log``)."""
    return np.array(rotation_log(np.asarray(R, dtype=float)))


def rpy_to_matrix(rpy: np.ndarray | tuple[float, float, float]) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), angles about the fixed base axes (rad)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def orientation_error(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Rotation vector (base frame) taking R_b to R_a: log(R_a R_bᵀ)."""
    return matrix_to_rotvec(R_a @ R_b.T)


# --- scalar profiles --------------------------------------------------------------


def _positive(name: str, v: float) -> float:
    if not (v > 0.0) or not math.isfinite(v):
        raise TrajectoryError(f"{name} must be a positive finite number, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class TrapezoidProfile:
    """s(t) from 0 to ``distance`` (≥ 0): accelerate at ``accel`` to ``v_peak``,
    cruise, decelerate; triangular when the distance is too short to cruise.

    ``stretched`` is True when a requested duration was shorter than the limits
    allow and the profile takes ``duration_s`` > requested instead.
    """

    distance: float
    v_peak: float
    accel: float
    t_acc_s: float
    duration_s: float
    stretched: bool = False

    @staticmethod
    def plan(
        distance: float, v_max: float, a_max: float, duration_s: float | None = None
    ) -> TrapezoidProfile:
        d = float(distance)
        if d < 0.0 or not math.isfinite(d):
            raise TrajectoryError(f"distance must be finite and ≥ 0, got {distance!r}")
        v_max = _positive("speed", v_max)
        a_max = _positive("acceleration", a_max)
        if duration_s is not None and (duration_s < 0.0 or not math.isfinite(duration_s)):
            raise TrajectoryError(f"duration must be finite and ≥ 0, got {duration_s!r}")
        if d == 0.0:
            return TrapezoidProfile(0.0, 0.0, a_max, 0.0, float(duration_s or 0.0))
        # Fastest profile within the limits.
        if d >= v_max * v_max / a_max:
            v, t_min = v_max, d / v_max + v_max / a_max
        else:
            v = math.sqrt(a_max * d)
            t_min = 2.0 * v / a_max
        if duration_s is None or duration_s <= t_min:
            stretched = duration_s is not None and duration_s < t_min * (1.0 - 1e-9)
            return TrapezoidProfile(d, v, a_max, v / a_max, t_min, stretched)
        # Slower cruise so that d = v (T − v/a) at the same acceleration.
        T = float(duration_s)
        disc = max(0.0, a_max * a_max * T * T - 4.0 * a_max * d)
        v = 0.5 * (a_max * T - math.sqrt(disc))
        return TrapezoidProfile(d, v, a_max, v / a_max, T)

    def sample(self, t_s: float) -> tuple[float, float, float]:
        """(s, ṡ, s̈) at time t (clamped to [0, duration]); exact endpoints."""
        if t_s <= 0.0 or self.distance == 0.0:
            return 0.0, 0.0, 0.0
        T, ta, a, v = self.duration_s, self.t_acc_s, self.accel, self.v_peak
        if t_s >= T:
            return self.distance, 0.0, 0.0
        if t_s < ta:
            return 0.5 * a * t_s * t_s, a * t_s, a
        if t_s <= T - ta:
            return 0.5 * a * ta * ta + v * (t_s - ta), v, 0.0
        r = T - t_s
        return self.distance - 0.5 * a * r * r, a * r, -a


@dataclass(frozen=True)
class ApproachProfile:
    """Distance travelled by a guarded move: speed ramps at ``accel`` up to ``speed``
    and then stays constant, with no end (the contact ends it)."""

    speed: float
    accel: float

    def sample(self, t_s: float) -> tuple[float, float, float]:
        if t_s <= 0.0 or self.speed == 0.0:
            return 0.0, 0.0, 0.0
        ta = self.speed / self.accel
        if t_s < ta:
            return 0.5 * self.accel * t_s * t_s, self.accel * t_s, self.accel
        return 0.5 * self.speed * ta + self.speed * (t_s - ta), self.speed, 0.0


@dataclass(frozen=True)
class ForceRamp:
    """Desired force from ``F0`` to ``F1`` (6,), base frame, over ``duration_s`` with
    a smoothstep 3τ² − 2τ³ (no step in F_d, none in its rate at the ends)."""

    F0: tuple[float, ...]
    F1: tuple[float, ...]
    duration_s: float

    def sample(self, t_s: float, out: np.ndarray) -> bool:
        """Writes F_d(t) into ``out``; returns True once the ramp is complete."""
        if self.duration_s <= 0.0 or t_s >= self.duration_s:
            out[:] = self.F1
            return True
        tau = max(0.0, t_s / self.duration_s)
        w = tau * tau * (3.0 - 2.0 * tau)
        for i in range(6):
            out[i] = self.F0[i] + w * (self.F1[i] - self.F0[i])
        return False


# --- trajectories -------------------------------------------------------------------


class CartesianTrajectory:
    """A straight-line operational-space move from (p0, R0) to (p1, R1).

    Position: p(s) = p0 + s (p1 − p0). Orientation: R(s) = exp(s [w]×) R0 with
    w = log(R1 R0ᵀ) (base frame), i.e. a slerp about one fixed axis. One
    normalised trapezoid s(t) drives both, planned so that neither the linear
    nor the angular speed/acceleration limit is exceeded.

    ``sample`` writes into caller-owned arrays (x (3,), R (3,3), v (6,), a (6,)),
    v and a ordered (linear; angular), base frame.
    """

    def __init__(
        self,
        p0: np.ndarray,
        R0: np.ndarray,
        p1: np.ndarray,
        R1: np.ndarray,
        *,
        speed_m_s: float = DEFAULT_SPEED_M_S,
        accel_m_s2: float = DEFAULT_ACCEL_M_S2,
        angular_speed_rad_s: float = DEFAULT_ANGULAR_SPEED_RAD_S,
        angular_accel_rad_s2: float = DEFAULT_ANGULAR_ACCEL_RAD_S2,
        duration_s: float | None = None,
    ) -> None:
        self.p0 = np.array(p0, dtype=float).reshape(3)
        self.p1 = np.array(p1, dtype=float).reshape(3)
        self.R0 = np.array(R0, dtype=float).reshape(3, 3)
        self.R1 = np.array(R1, dtype=float).reshape(3, 3)
        if not (np.all(np.isfinite(self.p1)) and np.all(np.isfinite(self.R1))):
            raise TrajectoryError("target pose is not finite")
        self.dp = self.p1 - self.p0
        self.w = orientation_error(self.R1, self.R0)
        self.length_m = float(np.linalg.norm(self.dp))
        self.angle_rad = float(np.linalg.norm(self.w))
        v, a = _positive("speed", speed_m_s), _positive("acceleration", accel_m_s2)
        wv = _positive("angular speed", angular_speed_rad_s)
        wa = _positive("angular acceleration", angular_accel_rad_s2)
        # Limits on the normalised parameter s: the tighter of translation and rotation.
        vs, as_ = math.inf, math.inf
        if self.length_m > 0.0:
            vs, as_ = v / self.length_m, a / self.length_m
        if self.angle_rad > 0.0:
            vs, as_ = min(vs, wv / self.angle_rad), min(as_, wa / self.angle_rad)
        if math.isinf(vs):
            self.profile = TrapezoidProfile(0.0, 0.0, 1.0, 0.0, float(duration_s or 0.0))
        else:
            self.profile = TrapezoidProfile.plan(1.0, vs, as_, duration_s)
        self.duration_s = self.profile.duration_s
        K = skew(self.w)
        self._KR0 = K @ self.R0  # exp(θ[n]×) R0 = R0 + sinθ/|w| K R0 + (1−cosθ)/|w|² K² R0
        self._KKR0 = K @ self._KR0

    @property
    def peak_speed_m_s(self) -> float:
        return self.profile.v_peak * self.length_m

    @property
    def peak_angular_speed_rad_s(self) -> float:
        return self.profile.v_peak * self.angle_rad

    def sample(
        self, t_s: float, x: np.ndarray, R: np.ndarray, v: np.ndarray, a: np.ndarray
    ) -> bool:
        """Fills the set-point at time t; returns True once the motion is complete."""
        s, sd, sdd = self.profile.sample(t_s)
        done = t_s >= self.duration_s
        if done:
            x[:] = self.p1
            R[:] = self.R1
            v[:] = 0.0
            a[:] = 0.0
            return True
        np.multiply(self.dp, s, out=x)
        x += self.p0
        th = s * self.angle_rad
        if self.angle_rad > 0.0:
            # exp(s[w]×) R0 by Rodrigues, with K R0 and K² R0 precomputed (K = [w]×).
            k1 = math.sin(th) / self.angle_rad
            k2 = (1.0 - math.cos(th)) / (self.angle_rad * self.angle_rad)
            np.multiply(self._KR0, k1, out=R)
            R += self.R0
            R += k2 * self._KKR0
        else:
            R[:] = self.R0
        # ω is constant in direction: d/dt exp(s[w]×)R0 = ṡ [w]× R(s).
        v[:3] = sd * self.dp
        v[3:] = sd * self.w
        a[:3] = sdd * self.dp
        a[3:] = sdd * self.w
        return False


class JointTrajectory:
    """q_d(t) = q0 + (q1 − q0) σ(t/T) with the quintic σ(τ) = 10τ³ − 15τ⁴ + 6τ⁵.

    Without a duration, T is the shortest time keeping every joint within the
    peak speed and acceleration limits. ``joint_speed_limits_rad_s`` (one per joint, the
    arm's own) lengthens any duration, given or not, until no joint's peak speed
    (15/8 |Δq| / T for the quintic) exceeds its limit.
    """

    def __init__(
        self,
        q0: np.ndarray,
        q1: np.ndarray,
        *,
        duration_s: float | None = None,
        joint_speed_rad_s: float = DEFAULT_JOINT_SPEED_RAD_S,
        joint_accel_rad_s2: float = DEFAULT_JOINT_ACCEL_RAD_S2,
        joint_speed_limits_rad_s: tuple[float, ...] | np.ndarray | None = None,
    ) -> None:
        self.q0 = np.array(q0, dtype=float).reshape(-1)
        self.q1 = np.array(q1, dtype=float).reshape(-1)
        if self.q0.shape != self.q1.shape or not np.all(np.isfinite(self.q1)):
            raise TrajectoryError("joint targets must be finite and match the arm")
        self.dq = self.q1 - self.q0
        span = float(np.max(np.abs(self.dq))) if self.dq.size else 0.0
        v = _positive("joint speed", joint_speed_rad_s)
        a = _positive("joint acceleration", joint_accel_rad_s2)
        t_min = max(_QUINTIC_PEAK_VEL * span / v, math.sqrt(_QUINTIC_PEAK_ACC * span / a))
        if duration_s is not None:
            if duration_s < 0.0 or not math.isfinite(duration_s):
                raise TrajectoryError(f"duration must be finite and ≥ 0, got {duration_s!r}")
            self.duration_s = float(duration_s)
        else:
            self.duration_s = t_min
        if joint_speed_limits_rad_s is not None:
            lim = np.asarray(joint_speed_limits_rad_s, dtype=float).reshape(-1)
            if lim.shape != self.dq.shape or not np.all(lim > 0.0):
                raise TrajectoryError("joint speed limits must be positive, one per joint")
            t_lim = float(np.max(_QUINTIC_PEAK_VEL * np.abs(self.dq) / lim)) if lim.size else 0.0
            self.duration_s = max(self.duration_s, t_lim)

    def sample(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """(q_d, q̇_d, q̈_d, done) at time t."""
        T = self.duration_s
        if t_s >= T or T <= 0.0:
            z = np.zeros_like(self.q1)
            return self.q1.copy(), z, z.copy(), True
        tau = max(0.0, t_s / T)
        t2, t3 = tau * tau, tau * tau * tau
        s = t3 * (10.0 - 15.0 * tau + 6.0 * t2)
        sd = t2 * (30.0 - 60.0 * tau + 30.0 * t2) / T
        sdd = tau * (60.0 - 180.0 * tau + 120.0 * t2) / (T * T)
        return self.q0 + s * self.dq, sd * self.dq, sdd * self.dq, False


# --- the search spiral ---------------------------------------------------------------


def spiral_arc_length(b_m: float, theta: float) -> float:
    """The arc length (m) of the Archimedean spiral r = b θ from its centre to angle θ:
    s(θ) = b/2 (θ √(1 + θ²) + asinh θ)."""
    return 0.5 * b_m * (theta * math.sqrt(1.0 + theta * theta) + math.asinh(theta))


class SpiralPath:
    """The Archimedean spiral of ``search spiral R pitch P at V``: r = b θ, b = P/2π (the
    radius grows by the pitch each turn), from the centre ``centre`` (3,) in the plane of
    the orthonormal base-frame vectors ``u``, ``v`` (3,), out to r = R (θ_max = 2π R/P),
    travelled at the path speed ṡ:

        ṡ_{k+1} = min(ṡ_k + a T, V, √(a / κ(θ_k)), √(2 a (L − s_k))), at least a T

    — rising at the acceleration a, at most V, with the centripetal acceleration ṡ² κ
    within a (κ = (θ² + 2)/(b (1 + θ²)^{3/2}), 2/b at the centre: the first turn is
    slower), and stopping at the spiral's end L = s(θ_max) at a. Stepped in whole servo
    periods T (``step``), so runs are deterministic; s advances by the trapezoid rule and
    θ(s) is found by Newton's method on ``spiral_arc_length``.

    ``sample`` writes the set-point x (3,), v (6,), a (6,) (base frame; no rotation) of
    the current step; the tangential acceleration is the step's (ṡ_{k+1} − ṡ_k)/T."""

    def __init__(self, centre: np.ndarray, u: np.ndarray, v: np.ndarray, radius_m: float,
                 pitch_m: float, speed_m_s: float, *, accel_m_s2: float = DEFAULT_ACCEL_M_S2,
                 period_s: float) -> None:
        self.centre = np.array(centre, dtype=float).reshape(3)
        self.u = np.array(u, dtype=float).reshape(3)
        self.v = np.array(v, dtype=float).reshape(3)
        self.radius_m = _positive("radius", radius_m)
        self.pitch_m = _positive("pitch", pitch_m)
        self.speed_m_s = _positive("speed", speed_m_s)
        self.accel_m_s2 = _positive("acceleration", accel_m_s2)
        self.period_s = _positive("period", period_s)
        self.b_m = self.pitch_m / (2.0 * math.pi)
        self.theta_max = self.radius_m / self.b_m
        self.length_m = spiral_arc_length(self.b_m, self.theta_max)
        self.s = 0.0
        """Path length travelled (m)."""
        self.sd = 0.0
        """Path speed ṡ of the current step (m/s)."""
        self.sdd = 0.0
        """Path acceleration of the current step (m/s²)."""
        self.theta = 0.0
        self.done = False
        self._advance_speed()

    @property
    def nominal_duration_s(self) -> float:
        """L/V + V/a: the time at V with the trapezoid's ends (the slower first turn
        adds a little)."""
        return self.length_m / self.speed_m_s + self.speed_m_s / self.accel_m_s2

    def curvature(self, theta: float) -> float:
        """κ(θ) (1/m) of the spiral r = b θ."""
        t2 = theta * theta
        return (t2 + 2.0) / (self.b_m * (1.0 + t2) ** 1.5)

    def theta_at(self, s_m: float, guess: float = 0.0) -> float:
        """θ with s(θ) = s_m (Newton's method from ``guess``; s is convex in θ, so from
        below it converges monotonically)."""
        if s_m <= 0.0:
            return 0.0
        b = self.b_m
        th = max(guess, 0.0)
        for _ in range(50):
            f = spiral_arc_length(b, th) - s_m
            step = f / (b * math.sqrt(1.0 + th * th))
            th -= step
            if th < 0.0:
                th = 0.0
            if abs(step) < 1e-13 * max(1.0, th):
                break
        return th

    def _advance_speed(self) -> None:
        """ṡ of the next step from this one's, and this step's acceleration."""
        a, T = self.accel_m_s2, self.period_s
        nxt = min(self.sd + a * T, self.speed_m_s,
                  math.sqrt(a / self.curvature(self.theta)),
                  math.sqrt(2.0 * a * max(self.length_m - self.s, 0.0)))
        nxt = max(nxt, a * T)
        self.sdd = (nxt - self.sd) / T
        self._sd_next = nxt

    def step(self) -> bool:
        """Advance one servo period; True once the spiral is complete (then at rest at
        its end)."""
        if self.done:
            return True
        s = self.s + 0.5 * (self.sd + self._sd_next) * self.period_s
        if s >= self.length_m:
            self.s, self.sd, self.sdd, self.done = self.length_m, 0.0, 0.0, True
            self.theta = self.theta_max
            return True
        self.s, self.sd = s, self._sd_next
        self.theta = self.theta_at(s, self.theta)
        self._advance_speed()
        return False

    def point(self, theta: float) -> np.ndarray:
        """The spiral's point (3,) at θ, base frame."""
        r = self.b_m * theta
        return self.centre + r * (math.cos(theta) * self.u + math.sin(theta) * self.v)

    def sample(self, x: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        """The current step's set-point: position x (3,), velocity v (6,) and
        acceleration a (6,), base frame (rotations zero)."""
        b, th = self.b_m, self.theta
        c, sn = math.cos(th), math.sin(th)
        u, w = self.u, self.v
        x[:] = self.centre + (b * th) * (c * u + sn * w)
        v[3:] = 0.0
        a[3:] = 0.0
        if self.done:
            v[:3] = 0.0
            a[:3] = 0.0
            return
        ds = b * math.sqrt(1.0 + th * th)  # s'(θ)
        dds = b * th / math.sqrt(1.0 + th * th)  # s''(θ)
        thd = self.sd / ds
        thdd = (self.sdd - dds * thd * thd) / ds
        dp = b * ((c - th * sn) * u + (sn + th * c) * w)  # dp/dθ
        ddp = b * ((-2.0 * sn - th * c) * u + (2.0 * c - th * sn) * w)  # d²p/dθ²
        v[:3] = thd * dp
        a[:3] = (thd * thd) * ddp + thdd * dp
