"""A Franka FR3 over libfranka's 1 kHz torque interface (pylibfranka), as a real-time plant.

Two layers:

- ``FrankaDriver``, the robot and its sensor: ``connect`` → ``start`` → (``receive``,
  ``write``)* → ``stop``. ``receive()`` waits for the robot's next state (the robot's
  clock sets the servo's 1 kHz: nothing here sleeps), checks it and returns the sensed
  wrench; ``write(tau, g)`` takes the servo's Γ (eq. 14, gravity included) and sends
  Γ − g: the robot adds its own gravity compensation (for the arm and the end effector
  set in Desk), so a driver that sent Γ whole would add gravity twice;
- ``FrankaPlant``, the driver behind the loop's plant boundary
  (``runtime.loop.boundary.PlantBoundary``): ``runtime.loop.core.ServoLoop(config,
  FrankaPlant(...))`` runs a script on the arm; the decoder, servo, monitors, watchdogs
  and trace do not know which plant they drive.

The wrench follows the plant's convention (``runtime.plant.Plant.sensed_force``): base
frame, the force the tool exerts on the environment (pressing down is F_z < 0), torques
about the tool tip, tared once, at the first ``start()`` after ``connect`` (the arm at
rest in the air; the weight of the mass past the sensor is removed at every
orientation). It comes from an ATI Net F/T (``runtime.drivers.netft``, its freshest
sample each tick) mounted as ``SensorMount`` says, or, without one, from the robot's own
estimate ``O_F_ext_hat_K`` (``wrench_is_estimate``: from the joint torque sensors and
the model, a few newtons off).

Every tick, whatever the servo asks: joint positions within the description's limits
less a margin, joint speeds under a fraction of its velocity limits, the sensed force
under ``force_limit_N``, the robot's period under ``max_period_s`` (a cycle missed), the
sensor's sample younger than ``sensor_max_age_s`` and healthy: else a
``runtime.errors.Fault`` (kinds ``joint_limit``, ``velocity_limit``, ``force_limit``,
``deadline_missed``, ``sensor_fault``, ``connection_lost``, ``robot_error``,
``diverged``) located at the running statement (``source_of``). Torques are clipped to
the limits and their rate to libfranka's 1000 N·m/s (the robot faults a faster change);
both are counted. ``stop()`` brings the arm to rest with a joint-space damper around
where it is, then ends the torque control so that the robot's own controller holds it
still; after a lost connection the robot stops itself (its communication reflex),
nothing is sent.

While it controls, the calling thread runs at SCHED_FIFO ``rt_priority`` when
permitted (root, or an RLIMIT_RTPRIO allowance): other work on the computer then cannot
make a tick late. pylibfranka is an optional dependency (``pip install -e
'.[franka]'``), imported by ``connect``.
"""

from __future__ import annotations

import contextlib
import gc
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from runtime.drivers.connect import INSTALL_HINT
from runtime.drivers.netft import NetFTClient, NetFTError
from runtime.errors import CosmosError, Fault
from runtime.instructions import Source
from runtime.robots import FR3, RobotDescription
from runtime.sensors import ToolSpec

if TYPE_CHECKING:
    from runtime.loop.boundary import ContactSprings
    from runtime.sensors import SensorSpec

__all__ = ["INSTALL_HINT", "DriverLimits", "FrankaDriver", "FrankaError", "FrankaPlant",
           "SensorMount"]

PERIOD_S = 1e-3
"""The FR3's control period: one state and one command per millisecond."""
SERVO_RATE_HZ = 1000.0
"""The servo rate over the driver: the robot's."""
MAX_TORQUE_RATE_NM_S = 1000.0 - 1e-3
"""libfranka's kMaxTorqueRate (rate_limiting.h: 1000 N·m/s less its kLimitEps): a
faster change of the commanded torque trips the robot's ``controller_torque_discontinuity``
reflex."""
HOLD_KP_NM_RAD = (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
HOLD_KD_NM_S_RAD = (50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0)
"""The joint impedance of libfranka's own examples (joint_impedance_control): what
``stop()`` holds the arm with until it is still."""
GRAVITY_M_S2 = np.array([0.0, 0.0, -9.81])
RT_PRIORITY = 80
"""SCHED_FIFO priority of the control thread (below the kernel's own at 99)."""
LIMIT_KINDS = frozenset({"joint_limit", "velocity_limit", "force_limit", "deadline_missed",
                         "sensor_fault"})
"""The driver's checks that leave the robot under control: after one of them faulted, a
run's safe stop goes on with them counted, not raised (``receive(strict=False)``)."""


class FrankaError(CosmosError):
    """The robot cannot be used: pylibfranka missing, a bad or unreachable host, a robot
    or end-effector setting that does not match the description (before anything moves)."""


@dataclass(frozen=True)
class DriverLimits:
    """What the driver enforces every tick (over and above the robot's own reflexes)."""

    joint_margin_rad: float = math.radians(3.0)
    """Fault when a joint comes this close to the description's limits."""
    speed_fraction: float = 0.5
    """Fault when a joint moves faster than this × the description's velocity limit."""
    torque_fraction: float = 1.0
    """Γ is clipped to this × the description's torque limits."""
    torque_rate_Nm_s: float = MAX_TORQUE_RATE_NM_S
    force_limit_N: float | None = None
    """Fault when the sensed force exceeds this (None: no ceiling here; the script's
    limits are the loop's)."""
    max_period_s: float = 1.5e-3
    """A robot period longer than this means a cycle without a command: a missed deadline."""
    missed_allowed: int = 0
    """Missed cycles tolerated before the fault (0: the first one faults)."""
    start_grace_cycles: int = 1
    """The first cycles of a control whose lateness is counted, not a fault: the run's
    first tick also sets up its first instruction (the robot holds the first command
    meanwhile, as it holds any command it is not sent a new one for)."""
    sensor_max_age_s: float = 5e-3
    """A force sample older than this is stale."""
    still_rad_s: float = 0.01
    """``stop()`` ends once every joint is slower than this (for 10 ticks)..."""
    stop_timeout_s: float = 2.0
    """... or after this long."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.joint_margin_rad) and self.joint_margin_rad >= 0):
            raise FrankaError(f"joint margin must be >= 0 rad, got {self.joint_margin_rad}")
        for name in ("torque_rate_Nm_s", "max_period_s", "sensor_max_age_s", "still_rad_s",
                     "stop_timeout_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise FrankaError(f"driver limit {name} must be a number > 0, got {v}")
        if not 0 < self.speed_fraction <= 1 or not 0 < self.torque_fraction <= 1:
            raise FrankaError("speed and torque fractions must be in (0, 1]")


@dataclass(frozen=True)
class SensorMount:
    """Where a force/torque sensor sits on the flange and what hangs past it.

    Lengths are along the flange's z axis (the tool axis) from the flange, like
    ``runtime.sensors.ToolSpec``'s; ``R_flange_sensor`` turns sensor-frame vectors
    into the flange frame (the sensor's rotation about the tool axis as mounted).
    The sensor reports the load on it: the force and torque the tool exerts on it,
    about its origin (ATI's convention, with no tool transform set on the box)."""

    sensor_z_m: float
    tip_z_m: float
    mass_past_kg: float
    com_past_z_m: float
    R_flange_sensor: tuple[tuple[float, float, float], ...] = (
        (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    @classmethod
    def from_tool(cls, tool: ToolSpec) -> SensorMount:
        return cls(sensor_z_m=tool.sensor_z_m, tip_z_m=tool.tip_z_m,
                   mass_past_kg=tool.past_sensor.mass_kg,
                   com_past_z_m=tool.past_sensor.com_z_m)


class Record:
    """The latest ``capacity`` values of one per-tick figure (a ring, its memory touched
    when made: appending never allocates nor page-faults)."""

    def __init__(self, capacity: int = 1 << 18) -> None:
        self._data = np.zeros(capacity)
        self._data.fill(0.0)
        self._n = 0

    def append(self, v: float) -> None:
        d = self._data
        d[self._n % d.shape[0]] = v
        self._n += 1

    def __len__(self) -> int:
        return min(self._n, self._data.shape[0])

    def values(self) -> np.ndarray:
        """The values recorded (the latest ``capacity``; oldest first)."""
        d, n = self._data, self._n
        if n <= d.shape[0]:
            return d[:n].copy()
        k = n % d.shape[0]
        return np.concatenate([d[k:], d[:k]])

    def clear(self) -> None:
        self._n = 0


@dataclass
class DriverStats:
    """What the driver measured and counted since ``start()`` (one run)."""

    ticks: int = 0
    missed_cycles: int = 0
    """Robot cycles that passed without a command of ours (period over 1 ms)."""
    missed_at_start: int = 0
    """Of ``missed_cycles``, those in the grace of a control's first cycles."""
    max_period_s: float = 0.0
    clipped_ticks: int = 0
    """Ticks whose Γ was clipped to the torque limits."""
    rate_limited_ticks: int = 0
    """Ticks whose torque change was cut to the rate limit."""
    compute_s: Record = field(default_factory=Record)
    """Per tick: state received (libfranka's readOnce returned) → torques sent (writeOnce
    returned), wall clock (s; the latest 2¹⁸ ticks)."""
    sensor_age_s: Record = field(default_factory=Record)
    """Per tick: the age of the force sample used (s; the Net F/T's only)."""
    faults_counted: int = 0
    """Checks that failed while a fault's safe stop ran (counted, not raised)."""
    start_to_first_command_s: float = math.nan
    """``connect`` called → the first torque command sent (the first ``start``)."""
    first_command_unix_s: float = math.nan
    """When the first torque command went (``time.time()``)."""
    realtime: bool = False
    """Whether the control thread ran at SCHED_FIFO."""


def _skew(v: Any) -> np.ndarray:
    """[v]×: ``_skew(a) @ b`` is a × b (np.cross costs 20 µs a call)."""
    x, y, z = (float(c) for c in v)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _mat4(col_major: Any) -> np.ndarray:
    return np.asarray(col_major, dtype=float).reshape(4, 4, order="F")


def _import_pylibfranka() -> Any:
    try:
        import pylibfranka
    except ImportError:
        raise FrankaError(f"driving a Franka arm needs pylibfranka, which is not installed "
                          f"(install it with: {INSTALL_HINT})") from None
    return pylibfranka


def realtime_kernel() -> bool:
    """Whether this Linux kernel is a real-time one (PREEMPT_RT), as libfranka's
    ``RealtimeConfig.kEnforce`` requires."""
    try:
        with open("/sys/kernel/realtime") as f:
            return f.read().strip() == "1"
    except OSError:
        return False


class FrankaDriver:
    """One FR3 over libfranka: ``connect`` → ``start`` → (``receive``, ``write``)* →
    ``stop``; ``close`` at the end.

    ``gravity(q)`` is g(q) (n,) of the controller's model (``RobotModel.gravity``): what
    ``write`` subtracts when it is not given the servo's own g. ``payload_kg``: the mass
    the robot must believe is on its flange (Desk's end effector plus any load; the tool
    and sensor of the run), checked at ``connect``; None skips the check. ``source_of``
    names the running statement for a fault's location. ``realtime``: libfranka's
    real-time check (``kEnforce``; None: on a real-time kernel only). ``rt_priority``:
    SCHED_FIFO while controlling (0: never).
    """

    def __init__(self, robot: RobotDescription = FR3, *,
                 gravity: Callable[[np.ndarray], np.ndarray] | None = None,
                 limits: DriverLimits | None = None,
                 ft: NetFTClient | None = None, mount: SensorMount | None = None,
                 payload_kg: float | None = None, payload_tolerance_kg: float = 0.05,
                 realtime: bool | None = None, rt_priority: int = RT_PRIORITY,
                 tare_samples: int = 50,
                 source_of: Callable[[], Source | None] = lambda: None) -> None:
        if robot.n_joints != 7:
            raise FrankaError(f"robot {robot.name} has {robot.n_joints} joints; a Franka "
                              "arm has 7")
        if ft is not None and mount is None:
            raise FrankaError("a force/torque sensor needs its mount (SensorMount)")
        self.robot = robot
        self.gravity = gravity
        self.limits = limits or DriverLimits()
        self.ft, self.mount = ft, mount
        self.payload_kg, self.payload_tolerance_kg = payload_kg, payload_tolerance_kg
        self.realtime = realtime_kernel() if realtime is None else realtime
        self.rt_priority = rt_priority
        self.tare_samples = tare_samples
        self.source_of = source_of
        self.host = ""
        self.stats = DriverStats()
        self.wrench_is_estimate = ft is None
        lim = self.limits
        self._lo = np.array(robot.lower_rad) + lim.joint_margin_rad
        self._hi = np.array(robot.upper_rad) - lim.joint_margin_rad
        self._v_max = lim.speed_fraction * np.array(robot.velocity_limit_rad_s)
        self.torque_limits_Nm = lim.torque_fraction * np.array(robot.torque_limit_Nm)
        """(7,) N·m: what Γ is clipped to."""
        self._tau_max = self.torque_limits_Nm
        self._neg_tau_max = -self._tau_max
        self._dtau_max = lim.torque_rate_Nm_s * PERIOD_S
        self._kp = np.array(HOLD_KP_NM_RAD)
        self._kd = np.array(HOLD_KD_NM_S_RAD)
        self._fr: Any = None  # the pylibfranka module
        self._robot: Any = None
        self._ctrl: Any = None
        self._state: Any = None
        self._tared = False
        self._t0_robot = 0.0
        self._t_robot = 0.0
        self._t_connect = math.nan
        self._t_read = 0.0
        self._sched: tuple[int, Any] | None = None
        self._gc_was = False
        # The per-tick checks run on Python floats: seven numbers are compared faster one
        # by one than through numpy.
        self._lo_l, self._hi_l = self._lo.tolist(), self._hi.tolist()
        self._v_max_l = self._v_max.tolist()
        self._max_period = lim.max_period_s
        self._max_age = lim.sensor_max_age_s
        self._force_limit = lim.force_limit_N
        self._sent = [0.0] * 7  # the torque sent last tick (beyond the robot's gravity)
        self._buf = np.zeros(7)
        self._q = np.zeros(7)
        self._qd = np.zeros(7)
        self._wrench = np.zeros(6)
        self._bias = np.zeros(6)
        self._K = np.eye(3)  # flange-to-EE⁻¹ · sensor mount: fixed while controlling
        self._R_fs = np.eye(3)
        self._S_tip = np.zeros((3, 3))
        self._S_tip_com = np.zeros((3, 3))
        self._S_com = np.zeros((3, 3))
        self._mg = np.zeros(3)
        if mount is not None:
            self._R_fs = np.array(mount.R_flange_sensor, dtype=float)
            # [r]×: the sensor origin → tip, and → the mass past it, sensor frame
            self._S_tip = _skew(self._R_fs.T @ [0.0, 0.0, mount.tip_z_m - mount.sensor_z_m])
            self._S_com = _skew(self._R_fs.T @ [0.0, 0.0, mount.com_past_z_m - mount.sensor_z_m])
            self._S_tip_com = self._S_com - self._S_tip
            self._mg = mount.mass_past_kg * GRAVITY_M_S2
        self._T_fe_inv = np.eye(4)
        self._T_ek = np.eye(4)
        self._tip_z = 0.0 if mount is None else mount.tip_z_m
        self._last_sample: Any = None
        # The sensor's wrench as a linear map (``_read_wrench``): v = A d + B Rᵀmg in the
        # sensor frame, then w = (R v_F, R v_τ).
        I3, Z3 = np.eye(3), np.zeros((3, 3))
        self._A_load = np.block([[-I3, Z3], [self._S_tip, -I3]])
        self._B_weight = np.vstack([I3, self._S_tip_com])
        self._v_load = np.zeros(6)
        self._v = np.zeros(6)
        self._v2 = self._v.reshape(2, 3)
        self._w2 = self._wrench.reshape(2, 3)
        self._T16 = np.zeros(16)
        self._R_oe = self._T16.reshape(4, 4)[:3, :3].T  # a view: O_T_EE's rotation
        self._R_bs = np.zeros((3, 3))
        self._R_bs_T = self._R_bs.T
        self._g_s = np.zeros(3)

    # -- what the loop's boundary reads ----------------------------------------------------

    @property
    def q(self) -> np.ndarray:
        """(7,) rad: the latest state's joint angles (a buffer updated in place)."""
        return self._q

    @property
    def qd(self) -> np.ndarray:
        """(7,) rad/s: the latest state's joint speeds (updated in place)."""
        return self._qd

    @property
    def time_s(self) -> float:
        """The robot's clock since the latest ``start`` (s)."""
        return self._t_robot - self._t0_robot

    @property
    def controlling(self) -> bool:
        return self._ctrl is not None

    # -- set-up -------------------------------------------------------------------------

    def connect(self, host: str) -> None:
        """Connect to the robot at ``host`` (and start the sensor's stream), check it
        against the description; nothing moves. FrankaError when it cannot be used."""
        self._t_connect = time.perf_counter()
        fr = self._fr = _import_pylibfranka()
        mode = fr.RealtimeConfig.kEnforce if self.realtime else fr.RealtimeConfig.kIgnore
        try:
            self._robot = fr.Robot(host, mode)
            state = self._robot.read_once()
        except fr.RealtimeException as e:
            raise FrankaError(f"franka://{host}: this computer cannot run the control loop "
                              f"in real time ({e}); use a real-time kernel, or realtime=False "
                              "for a simulator") from None
        except (fr.NetworkException, fr.FrankaException, RuntimeError) as e:
            raise FrankaError(f"franka://{host}: cannot connect to the robot ({e}); check "
                              "the address, the network and that FCI is enabled in "
                              "Desk") from None
        self.host = host
        q = np.asarray(state.q, dtype=float)
        if q.shape != (self.robot.n_joints,):
            raise FrankaError(f"franka://{host}: the robot reports {q.size} joints, the "
                              f"description {self.robot.name} {self.robot.n_joints}")
        lo, hi = np.array(self.robot.lower_rad), np.array(self.robot.upper_rad)
        out = np.flatnonzero((q < lo) | (q > hi))
        if out.size:
            j = int(out[0])
            raise FrankaError(
                f"franka://{host}: joint {j + 1} is at {math.degrees(q[j]):.1f}°, outside "
                f"{self.robot.name}'s range [{math.degrees(lo[j]):.1f}°, "
                f"{math.degrees(hi[j]):.1f}°]: is this the arm the description is of?")
        if self.payload_kg is not None:
            m = float(state.m_total)
            if abs(m - self.payload_kg) > self.payload_tolerance_kg:
                raise FrankaError(
                    f"franka://{host}: the robot compensates the gravity of {m:.3f} kg on "
                    f"its flange, the tool and sensor weigh {self.payload_kg:.3f} kg: set "
                    "the end effector in Desk (or the load) to the tool and sensor")
        self._take(state)
        if self.ft is not None:
            try:
                self.ft.start()
                self.ft.wait_first(1.0)
            except NetFTError as e:
                raise FrankaError(str(e)) from None

    def start(self) -> None:
        """Start torque control and hold still (the first time: tare the wrench first,
        the arm at rest)."""
        if self._robot is None:
            raise FrankaError("connect() first")
        if self._ctrl is not None:
            return
        state = self._robot.read_once()
        self._T_fe_inv = np.linalg.inv(_mat4(state.F_T_EE))
        self._T_ek = _mat4(state.EE_T_K)
        self._K = self._T_fe_inv[:3, :3] @ self._R_fs
        if not self._tared:
            self._tare()
            self._tared = True
        old = self.stats
        first = not math.isfinite(old.start_to_first_command_s)
        t_first, unix_first = old.start_to_first_command_s, old.first_command_unix_s
        old.compute_s.clear()
        old.sensor_age_s.clear()
        self.stats = DriverStats(compute_s=old.compute_s, sensor_age_s=old.sensor_age_s)
        self.stats.realtime = self._realtime_on()
        try:
            self._ctrl = self._robot.start_torque_control()
            state, _ = self._ctrl.readOnce()
        except (self._fr.ControlException, self._fr.CommandException,
                self._fr.NetworkException) as e:
            self._ctrl = None
            self._realtime_off()
            raise FrankaError(f"franka://{self.host}: torque control refused ({e})") from None
        self._t0_robot = float(state.time.to_sec())
        self._take(state)
        # The first command: what the robot holds now (zero beyond its own gravity).
        self._sent = [0.0] * 7
        self._send([0.0] * 7)
        self._t_read = time.perf_counter()
        if first:
            t_first = time.perf_counter() - self._t_connect
            unix_first = time.time()
        self.stats.start_to_first_command_s = t_first
        self.stats.first_command_unix_s = unix_first

    def _realtime_on(self) -> bool:
        """While controlling, nothing else of this process may make a tick late: the
        sensor's reader thread pauses (the tick polls), the cyclic garbage collector
        waits, and the thread runs at SCHED_FIFO ``rt_priority`` if permitted (whether it
        does is returned)."""
        if self.ft is not None:
            self.ft.pause()
        self._gc_was = gc.isenabled()
        gc.disable()
        if self.rt_priority <= 0 or not hasattr(os, "sched_setscheduler"):
            return False
        try:
            before = (os.sched_getscheduler(0), os.sched_getparam(0))
            if before[0] == os.SCHED_FIFO and before[1].sched_priority >= self.rt_priority:
                return True  # already (a caller's own choice)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.rt_priority))
        except OSError:
            return False
        self._sched = before
        return True

    def _realtime_off(self) -> None:
        if self.ft is not None:
            self.ft.resume()
        if self._gc_was:
            gc.enable()
            self._gc_was = False
        if self._sched is not None:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, self._sched[0], self._sched[1])
            self._sched = None

    def _tare(self) -> None:
        """The wrench's zero: the mean of ``tare_samples`` readings at rest, less the
        weight of the mass past the sensor at this orientation."""
        state = self._robot.read_once()
        if self.ft is None:
            self._bias = np.asarray(state.O_F_ext_hat_K, dtype=float).copy()
            return
        loads = []
        for _ in range(self.tare_samples):
            s = self.ft.poll()
            if s is not None:
                loads.append(s.wrench)
            time.sleep(PERIOD_S)
        if not loads:
            raise FrankaError(f"{self.ft.url}: no sample to tare with")
        R_bs = _mat4(state.O_T_EE)[:3, :3] @ self._K
        mg_s = R_bs.T @ self._mg  # the weight past the sensor, sensor frame
        self._bias = np.mean(loads, axis=0) - np.concatenate([mg_s, self._S_com @ mg_s])

    # -- the tick -----------------------------------------------------------------------

    def receive(self, strict: bool = True) -> np.ndarray:
        """Wait for the robot's next state; check it; the sensed wrench (6,) (a buffer
        the next call overwrites; ``q``, ``qd``, ``time_s`` are this state's).

        A lost connection or a control the robot ended is always a Fault. The other
        checks (``LIMIT_KINDS``) raise with ``strict``; without, they are counted
        (``DriverStats.faults_counted``) and the last good wrench is kept for a stale
        sensor (a safe stop after a fault goes on through them)."""
        ctrl = self._ctrl
        if ctrl is None:
            raise self._fault("connection_lost", f"not controlling the robot at {self.host}")
        try:
            state, period = ctrl.readOnce()
        except self._fr.NetworkException as e:
            self._lost()
            raise self._fault("connection_lost", f"no state from the robot at {self.host} "
                                                 f"({e})") from None
        except self._fr.ControlException as e:
            self._lost()
            raise self._fault("robot_error", f"the robot stopped the control ({e})") from None
        self._t_read = time.perf_counter()
        dt = period.to_sec()
        st = self.stats
        st.ticks += 1
        if dt > st.max_period_s:
            st.max_period_s = dt
        self._take(state)
        try:
            if dt > self._max_period and st.ticks > 1:
                n = round(dt / PERIOD_S) - 1
                st.missed_cycles += n
                if st.ticks <= 1 + self.limits.start_grace_cycles:
                    st.missed_at_start += n
                elif st.missed_cycles - st.missed_at_start > self.limits.missed_allowed:
                    raise self._fault("deadline_missed", f"the robot's period was "
                                      f"{dt * 1e3:.1f} ms: {n} cycle(s) without a command")
            self._check_state()
            return self._read_wrench(state)
        except Fault as f:
            if strict or f.kind not in LIMIT_KINDS:
                raise
            st.faults_counted += 1
            return self._wrench

    def read(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """``receive()`` with the state: (t_s since ``start``, q (7,) rad, q̇ (7,) rad/s,
        wrench (6,)); arrays reused (copy to keep). Raises Fault as ``receive``."""
        w = self.receive()
        return self.time_s, self._q, self._qd, w

    def write(self, tau: np.ndarray, g_Nm: np.ndarray | None = None) -> bool:
        """Send the servo's Γ (7,) N·m (gravity included) as Γ − g: ``g_Nm`` the g the
        servo added (its model's, at its dynamics rate), else ``gravity(q)`` now. Γ is
        clipped to the torque limits and its change to the rate limit first. True if Γ
        was clipped."""
        if self._ctrl is None:
            raise self._fault("connection_lost", "not controlling the robot")
        if not all(map(math.isfinite, tau.tolist())):
            raise self._fault("diverged", "the torque command is not finite")
        if g_Nm is None:
            if self.gravity is None:
                raise FrankaError("write() needs g_Nm without a gravity model")
            g_Nm = self.gravity(self._q)
        buf = self._buf
        np.minimum(tau, self._tau_max, out=buf)
        np.maximum(buf, self._neg_tau_max, out=buf)
        clipped = buf.tobytes() != tau.tobytes()  # any() without a reduction
        if clipped:
            self.stats.clipped_ticks += 1
        np.subtract(buf, g_Nm, out=buf)
        self._send(buf.tolist())
        self.stats.compute_s.append(time.perf_counter() - self._t_read)
        return clipped

    def _send(self, tau_cmd: list[float]) -> None:
        """Send ``tau_cmd`` (the torque beyond the robot's gravity), its change from the
        last command limited to the rate limit."""
        m, sent, limited = self._dtau_max, self._sent, False
        for i, c in enumerate(tau_cmd):
            d = c - sent[i]
            if d > m:
                c, limited = sent[i] + m, True
            elif d < -m:
                c, limited = sent[i] - m, True
            sent[i] = c
        if limited:
            self.stats.rate_limited_ticks += 1
        try:
            self._ctrl.writeOnce(self._fr.Torques(sent))
        except (self._fr.NetworkException, self._fr.ControlException) as e:
            self._lost()
            raise self._fault("connection_lost", f"the command did not reach the robot at "
                                                 f"{self.host} ({e})") from None

    # -- stopping -----------------------------------------------------------------------

    def stop(self) -> None:
        """Bring the arm to rest (a joint damper with a spring to where it is) and end
        the torque control: the robot then holds it still. A no-op once stopped, or
        after a lost connection (the robot has stopped itself)."""
        if self._ctrl is None:
            return
        q_hold = self._q.copy()
        end = time.perf_counter() + self.limits.stop_timeout_s
        still = 0
        try:
            while still < 10 and time.perf_counter() < end:
                state, _ = self._ctrl.readOnce()
                self._take(state)
                still = still + 1 if np.max(np.abs(self._qd)) < self.limits.still_rad_s else 0
                self._send(np.clip(self._kp * (q_hold - self._q) - self._kd * self._qd,
                                   -self._tau_max, self._tau_max).tolist())
            done = self._fr.Torques([0.0] * 7)
            done.motion_finished = True
            self._ctrl.writeOnce(done)
        except (self._fr.NetworkException, self._fr.ControlException):
            pass  # the robot stops itself when the connection goes
        finally:
            self._ctrl = None
            self._realtime_off()

    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) now, while not controlling (after ``stop``: is the arm held still?);
        the driver's ``q``, ``qd`` take them too."""
        if self._robot is None or self._ctrl is not None:
            raise FrankaError("observe() reads the robot between controls only")
        try:
            state = self._robot.read_once()
        except (self._fr.NetworkException, self._fr.FrankaException, RuntimeError) as e:
            raise FrankaError(f"franka://{self.host}: no state ({e})") from None
        self._take(state)
        return self._q.copy(), self._qd.copy()

    def close(self) -> None:
        """Stop, end the sensor's stream, drop the connection."""
        try:
            self.stop()
        finally:
            if self.ft is not None:
                self.ft.stop()
            self._robot = None

    # -- helpers ------------------------------------------------------------------------

    def _lost(self) -> None:
        self._ctrl = None
        self._realtime_off()

    def _take(self, state: Any) -> None:
        self._state = state
        self._ql, self._qdl = state.q, state.dq  # lists (pybind converts on each access)
        self._q[:] = self._ql
        self._qd[:] = self._qdl
        self._t_robot = state.time.to_sec()

    def _check_state(self) -> None:
        ql, qdl = self._ql, self._qdl
        if not all(lo <= v <= hi for v, lo, hi in zip(ql, self._lo_l, self._hi_l, strict=True)):
            j = next(i for i, v in enumerate(ql) if not self._lo_l[i] <= v <= self._hi_l[i])
            near = self._lo_l[j] if ql[j] < self._lo_l[j] else self._hi_l[j]
            raise self._fault("joint_limit", f"joint {j + 1} at {math.degrees(ql[j]):.1f}° "
                              f"passed {math.degrees(near):.1f}° (its limit less "
                              f"{math.degrees(self.limits.joint_margin_rad):.1f}°)")
        if not all(-m <= v <= m for v, m in zip(qdl, self._v_max_l, strict=True)):
            j = next(i for i, v in enumerate(qdl) if abs(v) > self._v_max_l[i])
            raise self._fault("velocity_limit", f"joint {j + 1} at {abs(qdl[j]):.2f} rad/s, "
                              f"over {self._v_max_l[j]:.2f} rad/s")

    def _read_wrench(self, state: Any) -> np.ndarray:
        w = self._wrench
        if self.ft is None:
            # The robot's estimate: the wrench ON the robot at the stiffness frame K, base
            # frame; ours is the tool's on the environment, about the tip.
            est = np.asarray(state.O_F_ext_hat_K, dtype=float) - self._bias
            T_oe = _mat4(state.O_T_EE)
            T_ok = T_oe @ self._T_ek
            T_of = T_oe @ self._T_fe_inv
            tip = T_of[:3, 3] + T_of[:3, 2] * self._tip_z
            w[:3] = -est[:3]
            w[3:] = -(est[3:] + _skew(T_ok[:3, 3] - tip) @ est[:3])
        else:
            ft = self.ft
            s = ft.poll()  # the reader thread is paused: the tick takes in what arrived
            if s is None:
                raise self._fault("sensor_fault", f"{ft.url}: no sample received")
            age = time.monotonic() - s.t_rx_s
            self.stats.sensor_age_s.append(age)
            if age > self._max_age:
                raise self._fault("sensor_fault", f"{ft.url}: stale, the newest sample is "
                                  f"{age * 1e3:.1f} ms old (limit {self._max_age * 1e3:.1f} ms)")
            if s is not self._last_sample:
                if s.status != 0:
                    raise self._fault("sensor_fault", f"{ft.url}: the sensor reports status "
                                      f"0x{s.status:08x} (saturation or a fault; see the "
                                      "box's web page)")
                np.dot(self._A_load, s.wrench - self._bias, out=self._v_load)
                self._last_sample = s
            # L = the load less its zero and the weight past the sensor ≈ the environment's
            # wrench on the tool, sensor frame, about the sensor's origin; the tool's on the
            # environment about the tip is its opposite, moved: −R L_F, R ([r]× L_F − L_τ),
            # with L_F = d_F − Rᵀmg, L_τ = d_τ − [c]× Rᵀmg (d the load less its zero):
            # R (Rᵀmg − d_F), R ([r]× d_F − d_τ + ([c]× − [r]×) Rᵀmg). The sample's part,
            # A d, once per sample; the orientation's each tick.
            self._T16[:] = state.O_T_EE  # column-major: _R_oe is its rotation's view
            R_bs = np.dot(self._R_oe, self._K, out=self._R_bs)
            v = np.dot(self._B_weight, np.dot(self._mg, R_bs, out=self._g_s), out=self._v)
            v += self._v_load
            np.dot(self._v2, self._R_bs_T, out=self._w2)
        lim = self._force_limit
        if lim is not None and (f := math.sqrt(float(w[:3] @ w[:3]))) > lim:
            raise self._fault("force_limit", f"sensed force {f:.1f} N over the driver's "
                                             f"{lim:.1f} N")
        return w

    def _fault(self, kind: str, message: str) -> Fault:
        """A fault at the running statement; its time is the loop's (set by the loop)."""
        return Fault(kind, message, self.source_of(), None)


class FrankaPlant:
    """A ``FrankaDriver`` as the loop's plant boundary (``PlantBoundary``).

    ``sensor``: the force sensor's data (the script's: its tool is on the flange and in
    the controller's model); ``contact``: the contact model the loop designs from
    (declared, ``ContactSprings.declared``, or identified); ``sensor_noise_N``: the
    reading's noise the watchdogs allow for. The loop's ``begin``/``end`` start and stop
    the torque control; ``read`` is ``FrankaDriver.receive`` (a fault once raised in a
    run, the driver's checks count rather than raise until its end: the safe stop goes
    on); ``write`` sends Γ less the servo's own g (``use_gravity``: its
    ``Coefficients.g``, which the slow level updates in place)."""

    servo_period_s = PERIOD_S
    reading_lag_s = 0.0

    def __init__(self, driver: FrankaDriver, sensor: SensorSpec, contact: ContactSprings,
                 *, sensor_noise_N: float = 0.0, latency_periods: int = 0) -> None:
        self.driver = driver
        self.latency_periods = int(latency_periods)
        """Cycles between a state and its command acting, beyond the hold (0: the command
        answering state k acts before state k + 1, as measured against the harness,
        tests/hardware; the design allows for more, a real arm's, if known)."""
        self.robot: RobotDescription = driver.robot
        self.sensor = sensor
        self.contact = contact
        self.sensor_noise_N = float(sensor_noise_N)
        self.torque_limits_Nm = driver.torque_limits_Nm
        r = driver.robot
        n = r.n_joints
        self.joint_friction = (
            np.array(r.coulomb_Nm, dtype=float) if r.coulomb_Nm else np.zeros(n),
            np.array(r.viscous_Nm_s_rad, dtype=float) if r.viscous_Nm_s_rad else np.zeros(n))
        """(Coulomb N·m, viscous N·m·s/rad): the description's (the torque watchdog's)."""
        self.q = driver.q
        self.qd = driver.qd
        self._g: np.ndarray | None = None
        self._strict = True
        self._start_pending = False
        self._receive = driver.receive
        self._write = driver.write

    def use_gravity(self, g_Nm: np.ndarray) -> None:
        """The servo's g (n,) (``Servo.coef.g``): what ``write`` takes off."""
        self._g = g_Nm

    @property
    def time_s(self) -> float:
        return self.driver.time_s

    def begin(self) -> bool:
        """Take the arm's state now (the loop then brings its slow level and gains to
        it); the torque control starts at the first ``read``, so that none of that work
        falls between the robot's first cycle and the second."""
        self._strict = True
        if not self.driver.controlling:
            self.driver.observe()
            self._start_pending = True
        return True

    def end(self) -> None:
        """Bring the arm to rest and end the control: the robot holds it."""
        self._start_pending = False
        self.driver.stop()

    def read(self) -> np.ndarray:
        if self._start_pending:
            self._start_pending = False
            self.driver.start()
        try:
            return self._receive(self._strict)
        except Fault:
            self._strict = False  # the safe stop follows: the checks count from here
            raise

    def write(self, tau_Nm: np.ndarray) -> bool:
        return self._write(tau_Nm, self._g)

    def advance(self) -> None:
        """Nothing: the robot's clock runs by itself."""

    def reset(self, q: np.ndarray | None = None) -> None:
        """A real arm cannot be put anywhere: only None, the present state (read)."""
        if q is not None:
            raise FrankaError("a real arm starts where it stands: it cannot be reset to a "
                              "pose")
        if not self.driver.controlling:
            self.driver.observe()
