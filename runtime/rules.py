"""The rules the checker and the run-time must agree on: one definition each.

Pure Python and numpy (no pinocchio, no mujoco): ``cosmos check`` imports this module
and so does the loop, so what the checker promises is what the run does. The rate
rules have their own home, ``runtime.rates`` (which servo and dynamics rates can run);
everything else both sides need is here:

- the language's defaults the compiler writes into instructions and the run-time
  relies on (docs/language.md): the contact threshold, travel, damping time, preload,
  the time-outs;
- the contact threshold a sensor can detect (``contact_threshold_N``): the language's
  0.5 N, raised above the reading the sensor's own payload gives while the approach
  accelerates (the wrist's 1.36 kg: 2.04 N);
- the contact the advice assumes (``contact_stiffness_N_m``): the sensor's stiffness in
  series with the environment's (eq. 19), for the sensor and ``--k-env`` of the run;
- the plan of a straight-line move (``move_speed_caps``, ``plan_straight_move``): the
  speed caps the decoder plans with, and the trapezoid it runs;
- the reach verdict (``ReachRule``): when a move has reached its target, and when it
  faults ``not_reached``, judged as the decoder judges it;
- the line rule (``LineRule``): whether a straight-line move may start at all (out of
  reach, past a joint limit, near a singularity), judged by the decoder before the arm
  moves and by ``cosmos check`` before the run, with the same samples and margin;
- the position loop's law along one axis (``motion_acceleration``,
  ``motion_integral_step``): eq. 7 with the motion integral, as the servo applies it
  (folded into its W z) and as the advisor simulates it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Protocol

import numpy as np

from runtime.instructions import Sensor
from runtime.sensors import sensor_spec
from runtime.trajectory import (
    DEFAULT_ACCEL_M_S2,
    DEFAULT_ANGULAR_SPEED_RAD_S,
    DEFAULT_SPEED_M_S,
    TrapezoidProfile,
    orientation_error,
)

# --- the language's defaults (docs/language.md) ---------------------------------------

DEFAULT_APPROACH_M_S = -2.0 * 0.0254
"""``contact AXIS`` without ``at``: −2 in/s, i.e. along the axis' negative direction."""
CONTACT_THRESHOLD_N = 0.5
"""Contact is detected above 0.5 N along the approach (the finger resolves 0.0196 N);
a sensor whose payload reads more while the approach accelerates detects it higher
(``contact_threshold_N``). Also where the loop, its safe stop and the summary count the
tool as touching."""
CONTACT_TRAVEL_M = 0.050
"""``within`` default: a fault if no contact after 50 mm of travel."""
DAMPING_TIME_S = 0.10
"""``with damping`` default duration of the impact phase (eq. 24)."""
PRELOAD_N = 1.0
"""Force held along the approach direction after contact until a statement changes it."""
SETTLE_TIMEOUT_S = 1.0
"""A bare ``force``/``torque``/``free`` ends when settled, or after this long (not a fault)."""
UNTIL_TIMEOUT_S = 5.0
"""``until`` default timeout: a fault if no condition held by then."""

# --- the contact threshold a sensor detects -------------------------------------------

PAYLOAD_INERTIA_MARGIN = 3.0
"""A contact threshold is at least this × the reading the sensor's own payload gives
while the approach accelerates (m_past · accel): the wrist sensor carries 1.36 kg, whose
inertia alone reads 0.7 N at 0.5 m/s², over the language's 0.5 N."""


def contact_threshold_N(threshold_N: float, mass_past_kg: float, *,
                        accel_m_s2: float = DEFAULT_ACCEL_M_S2,
                        margin: float = PAYLOAD_INERTIA_MARGIN) -> float:
    """A contact threshold (N) raised, if need be, above the reading of the sensor's own
    payload (``mass_past_kg``, past the sensor) while the approach accelerates at
    ``accel_m_s2``: max(threshold, margin · m · a)."""
    return max(threshold_N, margin * mass_past_kg * accel_m_s2)


def sensor_contact_threshold_N(sensor: Sensor, threshold_N: float = CONTACT_THRESHOLD_N
                               ) -> float:
    """The threshold (N) at which the decoder detects a contact with this sensor: the
    finger 0.5 N, the wrist 2.04 N (its payload's floor)."""
    return contact_threshold_N(threshold_N, sensor_spec(Sensor(sensor)).mass_past_kg)


# --- the contact the advice assumes ---------------------------------------------------

TABLE_STIFFNESS_N_M = 1.0e6
"""The environment's (the table's) stiffness when the run is given none (``--k-env``;
``runtime.plant.PlantConfig.k_env_N_m``)."""


def series_stiffness_N_m(k_sensor_N_m: float, k_env_N_m: float) -> float:
    """k_e = (1/k_s + 1/k_env)⁻¹ (N/m): the sensor's spring in series with the
    environment's (eq. 19), what the arm sees in contact."""
    return 1.0 / (1.0 / k_sensor_N_m + 1.0 / k_env_N_m)


def contact_stiffness_N_m(sensor: Sensor, k_env_N_m: float | None = None,
                          k_sensor_N_m: float | None = None) -> float:
    """k_e (N/m) the advice assumes: the sensor's stiffness (``k_sensor_N_m``, None = the
    sensor's own) in series with the environment's (``k_env_N_m``, None =
    ``TABLE_STIFFNESS_N_M``)."""
    k_s = sensor_spec(Sensor(sensor), k_sensor_N_m).k_sensor_N_m
    return series_stiffness_N_m(k_s, TABLE_STIFFNESS_N_M if k_env_N_m is None else k_env_N_m)


# --- the plan of a straight-line move -------------------------------------------------

MAX_TIMED_SPEED_M_S = 0.5
"""The speed cap of a move given by its duration (``in T``) and no speed: within it the
trapezoid takes the duration; a duration too short for it is stretched."""
MAX_TIMED_ANGULAR_SPEED_RAD_S = 1.5


def move_speed_caps(speed_m_s: float | None, duration_s: float | None,
                    limit_m_s: float | None, *,
                    max_speed_m_s: float = MAX_TIMED_SPEED_M_S,
                    max_angular_speed_rad_s: float = MAX_TIMED_ANGULAR_SPEED_RAD_S
                    ) -> tuple[float, float]:
    """(linear m/s, angular rad/s) speed caps a straight move is planned with: a move given
    by its duration alone cruises at most at ``max_speed_m_s``; else at its speed (the
    default ``DEFAULT_SPEED_M_S``); ``limit speed`` (``limit_m_s``) caps either."""
    if duration_s is not None and speed_m_s is None:
        v_max, w_max = max_speed_m_s, max_angular_speed_rad_s
    else:
        v_max = speed_m_s if speed_m_s is not None else DEFAULT_SPEED_M_S
        w_max = DEFAULT_ANGULAR_SPEED_RAD_S
    if limit_m_s is not None:
        v_max = min(v_max, limit_m_s)
    return v_max, w_max


def plan_straight_move(distance_m: float, *, speed_m_s: float | None = None,
                       duration_s: float | None = None, limit_m_s: float | None = None,
                       accel_m_s2: float = DEFAULT_ACCEL_M_S2) -> TrapezoidProfile:
    """The trapezoid the decoder runs for a straight translation of ``distance_m`` (m):
    the speed caps of ``move_speed_caps``, the acceleration limit, stretched past a
    duration too short for them (``TrapezoidProfile.stretched``)."""
    v_max, _ = move_speed_caps(speed_m_s, duration_s, limit_m_s)
    return TrapezoidProfile.plan(distance_m, v_max, accel_m_s2, duration_s)


# --- the reach verdict ----------------------------------------------------------------


class Reach(str, Enum):
    """A move's state once its trajectory has ended."""

    SETTLING = "settling"
    REACHED = "reached"
    NOT_REACHED = "not_reached"


MOVE_END_TOL_M = 1.0e-4
"""A settling move (a free-space move to a target: ``ReachRule``) ends within 0.1 mm of its
target, the true tool tip once it has settled (docs/decoder.md, "Reach tolerances")."""
MOVE_END_TOL_RAD = math.radians(0.1)
"""... and within 0.1° of its orientation."""


@dataclass(frozen=True)
class ReachRule:
    """When a move has reached its target (SI; docs/decoder.md, "Reach tolerances"). After
    its trajectory the pose error and the speed on the position-controlled axes must stay
    within tolerance for ``settle_s``; the move is judged ``allowance_s`` after its
    trajectory at the latest, and faults ``not_reached`` if still ``fault_m``/``fault_rad``
    off.

    Two tolerances: a **settling move** — a free-space move to a target (``move``, ``move
    to``, ``move joints``, ``home``: no force or free axis, no contact guard, no ``until``)
    and the holds that go on settling it — is reached within the ``move_*`` tolerance (half
    of the ``MOVE_END_TOL_M``/``MOVE_END_TOL_RAD`` it must end within: the verdict reads
    the servo's estimate of the model's tool point, one tick old); every other move (one
    with force or free axes, a guarded one) within ``tol_m``/``tol_rad``."""

    tol_m: float = 2.0e-3
    tol_rad: float = 0.02
    speed_m_s: float = 5.0e-3
    angular_speed_rad_s: float = 0.05
    """A move with force or free axes or a guard: within 2 mm and 0.02 rad, below 5 mm/s
    and 0.05 rad/s (its position axes keep the proportional loop: friction may leave mm)."""
    move_tol_m: float = 0.5 * MOVE_END_TOL_M
    move_tol_rad: float = 8.7e-4
    move_speed_m_s: float = 1.0e-3
    move_angular_speed_rad_s: float = 0.01
    """A settling move: within 0.05 mm and 0.05°, below 1 mm/s and 0.01 rad/s."""
    settle_s: float = 0.010
    """The pose must stay within tolerance this long ..."""
    move_settle_min_ticks: int = 3
    """... and a settling move at least this many ticks (at 50 Hz one tick within 0.05 mm
    was a Panda passing through its target under 1 mm/s: 0.10 mm off once it stopped) ..."""
    settle_max_s: float = 0.25
    """... but the instruction ends this long after the trajectory at the latest ..."""
    settle_time_constants: float = 6.0
    """... or, for a position loop too slow to settle in that (servo rates under 100 Hz, or
    soft user gains: k_p under 576 1/s²), this many of its time constants 1/√k_p
    (``allowance_s``): 0.96 s at 25 Hz, 2.4 s at 10 Hz (the motion integral's slow pole,
    ``runtime.gains.MOTION_INTEGRAL_ALPHA``, needs about that) ..."""
    move_settle_time_constants: float = 20.0
    """... a settling move this many of its own loop's (``runtime.gains.move_gains``): its
    integral creeps the last tenths of a mm in against the joints' stiction (0.32 s from
    125 Hz up, 0.48 s at 80 Hz, 0.96 s at 40 Hz) ..."""
    fault_m: float = 0.010
    fault_rad: float = 0.10
    """... and faults (``not_reached``) if the pose is still this far off then."""

    def allowance_s(self, kp_pos: float, kp_ori: float | None = None, *,
                    settling: bool = False) -> float:
        """How long after its trajectory a move may take to settle before it is judged
        (s): ``settle_max_s``, or ``settle_time_constants`` (a settling move:
        ``move_settle_time_constants``) of the slower of the position and orientation
        loops (k_p in 1/s², decoupled unit mass)."""
        kp = min(kp_pos, kp_pos if kp_ori is None else kp_ori)
        if not kp > 0:
            return self.settle_max_s
        n = self.move_settle_time_constants if settling else self.settle_time_constants
        return max(self.settle_max_s, n / math.sqrt(kp))

    def tolerance(self, settling: bool) -> tuple[float, float, float, float]:
        """(m, rad, m/s, rad/s): the pose error and the speed a move is reached within."""
        if settling:
            return (self.move_tol_m, self.move_tol_rad, self.move_speed_m_s,
                    self.move_angular_speed_rad_s)
        return self.tol_m, self.tol_rad, self.speed_m_s, self.angular_speed_rad_s

    def verdict(self, error_m: float, error_rad: float, speed_m_s: float,
                speed_rad_s: float, *, ok_ticks: int, ticks_after: int, period_s: float,
                allowance_s: float, settling: bool = False) -> tuple[Reach, int]:
        """One tick's verdict on a move whose trajectory ended ``ticks_after`` ticks ago
        (period ``period_s``), from the norms of its pose error (m, rad) and speed (m/s,
        rad/s) on the position-controlled axes and the ticks in a row it has been within
        tolerance (``ok_ticks``): (the verdict, the new ``ok_ticks``). ``settling``: a
        settling move's tolerance (``tolerance``). Past the allowance the move is reached
        with its error (friction may leave a few mm on a move while pressing); much more
        means the arm did not get there."""
        if ticks_after * period_s >= allowance_s:
            far = error_m > self.fault_m or error_rad > self.fault_rad
            return (Reach.NOT_REACHED if far else Reach.REACHED), ok_ticks
        tol_m, tol_rad, v_m_s, w_rad_s = self.tolerance(settling)
        ok = (error_m < tol_m and error_rad < tol_rad
              and speed_m_s < v_m_s and speed_rad_s < w_rad_s)
        ok_ticks = ok_ticks + 1 if ok else 0
        done = ok_ticks * period_s >= self.settle_s - 1e-12 and (
            not settling or ok_ticks >= self.move_settle_min_ticks)
        return (Reach.REACHED if done else Reach.SETTLING), ok_ticks


# --- whether a straight-line move may start -----------------------------------------


class LineFollower(Protocol):
    """The arm's kinematics as the line rule asks them (``runtime.model.RobotModel``)."""

    def follow_line(self, q0: np.ndarray, p0: np.ndarray, R0: np.ndarray, dp: np.ndarray,
                    w: np.ndarray, *, samples: int = ..., sigma_min_m: float = ...,
                    q_end: np.ndarray | None = None) -> str | None:
        """Why the line p0 + f dp, exp(f [w]×) R0 cannot be followed from q0, or None
        (then the joints at its end in ``q_end``, if given)."""
        ...


@dataclass(frozen=True)
class LineRule:
    """Whether a straight-line move may start (SI, base frame): the arm's kinematics follow
    its line from the joints it starts at, by inverse kinematics at ``samples`` points;
    it is refused if a point is out of reach, past a joint limit, or where σ_min (the
    arm's closeness to a singularity) is under ``sigma_min_m``. The decoder asks it before
    the arm moves (found while moving, the loop's monitors would stop an arm already
    moving fast: the joint speeds blow up near a singularity), ``cosmos check`` before the
    run wherever it knows the joints the move starts at."""

    samples: int = 24
    """Points along the line checked ..."""
    sigma_min_m: float = 0.03
    """... each must keep σ_min at least this (1.5 × the loop's 0.02 m fault threshold)."""

    def refusal(self, arm: LineFollower, q0: np.ndarray, p0: np.ndarray, R0: np.ndarray,
                p1: np.ndarray, R1: np.ndarray, *, q_end: np.ndarray | None = None
                ) -> str | None:
        """Why the move from (p0, R0) to (p1, R1) (m; rotation matrices), starting at the
        joints ``q0`` (rad), may not start — "the move passes near a singularity …" — or
        None (then the joints at its end in ``q_end``, if given)."""
        p0, R0 = np.asarray(p0, dtype=float), np.asarray(R0, dtype=float)
        dp = np.asarray(p1, dtype=float) - p0
        w = orientation_error(np.asarray(R1, dtype=float), R0)
        if not (np.any(dp) or np.any(w)):  # no line: nothing to follow
            if q_end is not None:
                q_end[:] = q0
            return None
        why = arm.follow_line(np.asarray(q0, dtype=float), p0, R0, dp, w,
                              samples=self.samples, sigma_min_m=self.sigma_min_m,
                              q_end=q_end)
        return None if why is None else f"the move {why}"


# --- the position loop's law along one axis -------------------------------------------

MOTION_INTEGRAL_LIMIT_M_S2 = 4.0
"""The clamp on the motion integral k_i,pos ∫e (an acceleration of the decoupled unit
mass, m/s²; × Λ ≈ 10 kg: about twice the PUMA's 20 N of joint friction at the tool)."""
MOTION_INTEGRAL_LIMIT_RAD_S2 = 20.0
"""The clamp on the orientation axes' motion integral (rad/s²)."""


def motion_integral_step(integral: float, ki_T: float, error: float, limit: float) -> float:
    """The motion integral after one servo period: ∫ += (k_i T) e, clamped to ±``limit``
    (e = x − x_d; the servo holds it instead while the torque saturates)."""
    return min(max(integral + ki_T * error, -limit), limit)


def motion_acceleration(a_d: float, v_d: float, error: float, v: float, integral: float,
                        kp: float, kv: float) -> float:
    """F*_m along one axis (eq. 7 with the motion integral; an acceleration of the
    decoupled unit mass): a_d + k_v v_d − ∫ − k_p e − k_v ẋ, e = x − x_d."""
    return a_d + kv * v_d - integral - kp * error - kv * v


# --- frames that follow the task, and the search --------------------------------------

FRAME_RATE_RAD_S = math.radians(90.0)
"""A frame that follows the task (``frame force tool|normal|motion``) turns at most this
fast (90 deg/s; ``at RATE`` sets another): the contact normal turns 11.5 deg/s along a
100 mm cylinder at 2 cm/s, the tool at most 86 deg/s in a timed move (1.5 rad/s), so
both are followed; a reading that jumps (a bounce, a reversal of travel) turns the frame,
Ω and Ω̃ by at most 0.9° per update at 100 Hz."""
FRAME_RATE_MAX_RAD_S = math.radians(360.0)
"""The largest ``at RATE`` a following frame takes (3.6° per update at 100 Hz)."""
NORMAL_MIN_FORCE_N = CONTACT_THRESHOLD_N
"""The contact normal is estimated only from a sensed force above this (the contact
threshold): below it the frame holds (out of contact, nothing to estimate from)."""
FRAME_SLIDE_SPEED_M_S = 0.002
"""Below this tangential speed the tool is taken to stick: the sensed force may lean
anywhere within the friction cone (up to atan µ, 27° at µ = 0.5), so the normal holds its
last estimate; above it the friction lies along the sliding velocity and is removed. The
motion frame's x holds below it too (no direction of travel to follow)."""
SEARCH_SPEED_M_S = 0.010
"""``search spiral`` without ``at``: 10 mm/s along the spiral (a 3 mm spiral of pitch
1 mm, 28 mm of path, in about 3 s)."""
