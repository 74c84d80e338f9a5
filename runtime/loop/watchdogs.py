"""The loop's watchdogs: the sensor-reading watchdog, the torque watchdog and the
contact-onset record (what each can detect: docs/run.md).

The loop calls each with bound methods it fetched once; they keep their own state and
share the loop's buffers (the reading ``F_s``, the boundary's ``q`` and ``qd``), so a
tick allocates nothing here. A watchdog raises a ``Fault`` located at the driver's
statement; the loop's safe stop follows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from runtime.instructions import AxisMode, Source, weighted_projector
from runtime.loop.located import Located, located_fault
from runtime.metrics import saturation_level_N

if TYPE_CHECKING:
    from runtime.loop.boundary import ContactSprings, PlantBoundary
    from runtime.model import RobotModel
    from runtime.servo import Servo


@dataclass(frozen=True)
class Watchdogs:
    """Margins of the loop's watchdogs (docs/run.md says what each can detect).

    Reading: from one tick to the next a contact reading cannot change by more than
    ``k_factor`` · max(k_sensor, k_env) · |ẋ| · T (the tool's recent speed) plus
    ``quant_counts`` resolutions, ``ma_factor`` · m_past · |Δẋ|/T (the wrist payload's
    m·a), its ringing (``ring_factor``), the force loop's drive towards F_d
    (``drive_factor``) and ``noise_sigmas`` σ of the sensor noise (and at least
    ``min_jump_N`` and ``range_fraction`` of the range); on a contact with static
    friction the jump's part across the last reading F may be 2 ``stick_mu`` · |F| more
    (a stuck contact's tangential force is a constraint force: it follows the arm's
    sideways push at once, anywhere in its friction cone), its part along F not. A
    reading past that bound is rejected (the last good one is held) and a warning given; more than
    ``max_rejected`` in a row end in a fault. The first two readings of a run are
    taken as they come.

    Frozen: in contact (|F| over the contact threshold and the payload's possible m·a,
    below the range), a reading that does not change by a single bit while the tool
    moves ``freeze_counts`` resolutions' worth (k_eff · the displacement along the
    reading without its free-axis part, the surface normal, less the displacement across
    it: sliding on a surface, within 45° of across it for a friction coefficient up to 1,
    compresses nothing) since it last changed, and (a payload on the sensor's spring, the
    wrist's) for at least 2/ω.

    Torque: over ``torque_window_s`` (at least ``torque_window_min_ticks``), the torque
    each joint received (A q̈ + g + b(q, q̇) + Jᵀ F_s, the model's; F_s the trapezoid mean of
    the window's readings) against the mean commanded one; a difference over the joint's
    friction (Coulomb + viscous · |q̇|) plus
    ``torque_margin_Nm``, ``torque_rel`` · |τ| and ``torque_spread`` · |Jᵀ| · (the range
    of the window's readings) on ``torque_windows`` windows in a
    row is a joint that does not follow its torque.
    """

    k_factor: float = 3.0
    quant_counts: float = 4.0
    ma_factor: float = 4.0
    noise_sigmas: float = 10.0
    min_jump_N: float = 1.0
    range_fraction: float = 0.025
    """Jumps below max(``min_jump_N``, this fraction of the sensor's range, the
    quantisation and noise margins) are never questioned (the wrist payload rings)."""
    ring_factor: float = 1.5
    """A payload on the sensor's spring (the wrist's 1.36 kg; the finger's tip is rigid)
    rings at ω = √(k_s/m_past): its reading may change by ``ring_factor`` · ωT · (the
    recent peak reading) per tick."""
    drive_factor: float = 2.0
    """... plus this many times the distance from the last good reading to the desired
    force F_d (the force loop drives it there; overshoot included)."""
    stick_mu: float = 1.0
    """The largest friction coefficient of a contact with static friction (its tangential
    force may swing across the cone, ±µ|F|, within a tick)."""
    max_rejected: int = 2
    freeze_counts: float = 20.0
    torque_window_s: float = 0.015
    torque_window_min_ticks: int = 4
    """At least this many ticks a window (q̈ from fewer is too noisy: 20 ms at 200 Hz)."""
    torque_margin_Nm: float = 5.0
    torque_rel: float = 0.3
    torque_windows: int = 2
    torque_spread: float = 0.5
    """... plus this fraction of |Jᵀ| · (the range of the window's readings): the
    uncertainty of a mean of a few samples of a changing contact force."""
    torque_saturated_fraction: float = 0.9
    """A window in which the torque saturated counts only for joints whose mean command
    stayed within this fraction of their limit (held there, not chattering)."""


class ContactOnset:
    """When the current contact began and under which statement: a fault soon after
    (``window_ticks``) is that contact's impact, and names its statement as the cause.

    The contact begins when |F_s| rises past ``touch_N`` and ends when it falls under
    half of it (hysteresis: a bouncing reading is one contact)."""

    def __init__(self, touch_N: float, window_ticks: int) -> None:
        self.touch_N = touch_N
        self.window_ticks = window_ticks
        self.touching = False
        self.onset_k = 0
        self.onset_source: Source | None = None

    def observe(self, f_mag: float, k: int, source: Source | None) -> None:
        """Tick k's reading |F_s| (N, translational); ``source`` the statement that ran
        over the last period (the contact began during it, under it)."""
        if f_mag > self.touch_N:
            if not self.touching:
                self.touching = True
                self.onset_k = k
                self.onset_source = source
        elif self.touching and f_mag < 0.5 * self.touch_N:
            self.touching = False

    def cause(self, k: int) -> Source | None:
        """The statement that made the current contact, if it began within the window
        before tick k (a fault now is the impact's doing)."""
        if self.onset_source is None or k - self.onset_k > self.window_ticks:
            return None
        return self.onset_source

    def restart(self) -> None:
        self.touching = False
        self.onset_source = None


class ReadingWatchdog:
    """A reading no contact could produce is rejected (the last good one held, a
    warning), several in a row are a fault; a reading frozen in contact is a fault.
    The bounds are ``Watchdogs``'."""

    def __init__(self, margins: Watchdogs, boundary: PlantBoundary, servo: Servo,
                 touch_N: float, peak: dict[str, float], warnings: list[str],
                 contact: ContactSprings | None = None, static_friction: bool = False) -> None:
        w = margins
        self._margins = w
        self._boundary = boundary
        self._servo = servo
        self._touch_N = touch_N
        self._peak = peak
        self.warnings = warnings
        T = self._T = boundary.servo_period_s
        sensor = boundary.sensor
        self._sensor_name = str(sensor.kind.value)
        range_N, res_N = float(sensor.range_N), float(sensor.resolution_N)
        self._sensor_sat_N = saturation_level_N(range_N, res_N)
        m_past = float(sensor.mass_past_kg)
        k_s = float(sensor.k_sensor_N_m)
        springs = boundary.contact if contact is None else contact  # the loop's model
        k_e = float(springs.k_env_N_m)
        noise = float(boundary.sensor_noise_N)
        # the per-tick bound's constants
        self._jump_kT = w.k_factor * max(k_s, k_e) * T
        self._jump_ma = w.ma_factor * m_past / T
        self._jump_stick = 2.0 * w.stick_mu if static_friction else 0.0
        self._jump_floor = max(w.min_jump_N, w.range_fraction * range_N,
                               w.quant_counts * res_N + w.noise_sigmas * noise * math.sqrt(2.0))
        # The wrist's payload rings on the sensor spring (no contact needed).
        self._ring_wT = 0.0
        self._ring_decay = 0.0
        if m_past >= 0.1:
            omega = math.sqrt(k_s / m_past)
            self._ring_wT = w.ring_factor * min(omega * T, 2.0)
            self._ring_decay = math.exp(-T * omega / (2.0 * math.pi))  # e-fold per period
        self._k_eff = float(springs.k_effective_N_m)
        self._freeze_N = w.freeze_counts * res_N + w.noise_sigmas * noise
        # The wrist's payload swinging on the sensor spring reads still (within a bit) for
        # a moment at each peak of its swing, in the air: under 2/ω for any swing over
        # two resolutions. A frozen reading must outlast that.
        self._freeze_min_ticks = (math.ceil(2.0 / (math.sqrt(k_s / m_past) * T))
                                  if m_past >= 0.1 else 0)
        self._env = 0.0
        self._good_l = [0.0] * 6
        self._n_rejected = 0
        self._fresh = 0
        self._freeze_ref: tuple[np.ndarray | None, np.ndarray | None, float, int] | None = None
        """While a reading repeats: (the normal watched (3,) or None: nothing to watch, the
        tool's position then, the force, the tick)."""

    def restart(self, F_s: np.ndarray) -> None:
        """Start afresh from the reading ``F_s``."""
        self._good_l = F_s.tolist()
        self._n_rejected = 0
        self._fresh = 2
        self._env = 0.0
        self._freeze_ref = None

    def check(self, F_s: np.ndarray, driver: Located | None, k: int) -> None:
        """Tick k's reading (replaced in place by the last good one when rejected)."""
        fx, fy, fz, _, _, _ = F = F_s.tolist()
        gx, gy, gz = self._good_l[:3]
        jump = max(abs(fx - gx), abs(fy - gy), abs(fz - gz))
        if self._ring_wT:
            m = max(abs(gx), abs(gy), abs(gz))
            self._env = max(m, self._env * self._ring_decay)
        if self._fresh:
            # The first two readings of a run are taken as they are: nothing to compare
            # the first with, and the plant's reading right after a reset is not yet
            # the physics' (the wrist reads a stray 1.9 N on x at t = 0).
            self._fresh -= 1
            jump = 0.0
        if jump > self._jump_floor:  # rare: only then the tool's speed is looked at
            servo, w = self._servo, self._margins
            # ẋ now (J q̇; the servo's estimate is a tick old, and a force step moves the
            # tool within the tick) and the servo's estimate: the speed over the period.
            vx, vy, vz, _, _, _ = servo.xdot.tolist()
            wx, wy, wz = (servo.coef.J[:3] @ self._boundary.qd).tolist()
            dv = math.sqrt((wx - vx) ** 2 + (wy - vy) ** 2 + (wz - vz) ** 2)
            v_max = max(math.sqrt(vx * vx + vy * vy + vz * vz),
                        math.sqrt(wx * wx + wy * wy + wz * wz))
            # The force loop drives the reading towards F_d: at a slow servo rate the tool
            # moves and stops within one period, so a step may arrive in one tick.
            dx, dy, dz, _, _, _ = servo.F_d.tolist()
            drive = w.drive_factor * max(abs(dx - gx), abs(dy - gy), abs(dz - gz))
            n = self._n_rejected + 1  # ticks since the last good reading
            bound = n * (self._jump_kT * v_max + self._jump_ma * dv
                         + self._ring_wT * self._env) + drive + self._jump_floor
            ratio = jump / bound
            g = math.sqrt(gx * gx + gy * gy + gz * gz)
            if ratio > 1.0 and self._jump_stick and g > self._touch_N:
                # Static friction: the part across the last reading may swing within the
                # cone (±µ|F|); the part along it (the normal's) keeps the bound.
                ux, uy, uz = gx / g, gy / g, gz / g
                along = (fx - gx) * ux + (fy - gy) * uy + (fz - gz) * uz
                ax, ay, az = fx - gx - along * ux, fy - gy - along * uy, fz - gz - along * uz
                across = math.sqrt(ax * ax + ay * ay + az * az)
                ratio = max(abs(along) / bound, across / (bound + self._jump_stick * g))
            if ratio > self._peak["reading"]:
                self._peak["reading"] = ratio
            if ratio > 1.0:
                self._n_rejected = n
                if n > w.max_rejected:
                    raise located_fault(
                        "sensor_fault",
                        f"the {self._sensor_name} force sensor's reading jumped {jump:.2f} N "
                        f"in {n} ticks, more than any contact allows ({bound:.2f} N at "
                        f"{v_max * 1e3:.0f} mm/s): a faulty sensor", driver, k * self._T)
                if n == 1:
                    where = "" if driver is None or driver.current_source is None else \
                        f"{driver.current_source}: "
                    self.warnings.append(
                        f"{where}warning: a force reading {jump:.2f} N off the last one at "
                        f"t = {k * self._T:.3f} s was rejected (no contact changes that fast; "
                        "the last good reading was used)")
                F_s[:] = self._good_l
                return
        self._n_rejected = 0
        if jump == 0.0 and fx == gx and fy == gy and fz == gz:
            ref = self._freeze_ref
            if ref is None:  # the first repeat: in contact? then watch the normal axis
                f = math.sqrt(fx * fx + fy * fy + fz * fz)
                if (f > self._touch_N and max(abs(fx), abs(fy), abs(fz)) < self._sensor_sat_N
                        and f > self._payload_inertia_N()):
                    # Along the reading with its free-axis part removed (the surface's
                    # normal, friction leaning it by atan µ): a tool pushed along a free
                    # axis reads a constant force there, and a steady push may be larger
                    # than the normal force.
                    normal = self._free_projector() @ np.array(F[:3])
                    size = float(np.linalg.norm(normal))
                    if size > self._touch_N:
                        self._freeze_ref = (normal / size, self._servo.x.copy(), f, k)
                    else:
                        self._freeze_ref = None, None, 0.0, 0
                else:
                    self._freeze_ref = None, None, 0.0, 0  # no contact: nothing to watch
            elif (u := ref[0]) is not None and (x0 := ref[1]) is not None:
                _, _, f, k0 = ref
                dx = self._servo.x - x0
                along = float(u @ dx)
                # A tool sliding along the surface (a slope, a cylinder: its base
                # coordinates change) moves across the reading, within 45° of its normal
                # for any friction coefficient up to 1: only the motion along the reading
                # beyond that compresses the contact.
                across = float(np.linalg.norm(dx - along * u))
                d = abs(along) - across
                if d * self._k_eff > self._freeze_N and k - k0 >= self._freeze_min_ticks:
                    raise located_fault(
                        "sensor_fault",
                        f"the {self._sensor_name} force sensor's reading stays at "
                        f"{f:.2f} N while the tool moved {abs(along) * 1e3:.2f} mm along it "
                        "(a contact's force would change): a frozen or offset sensor",
                        driver, k * self._T)
        else:
            self._freeze_ref = None
            self._good_l = F

    def _free_projector(self) -> np.ndarray:
        """(3, 3) base frame: I minus the projection onto the current spec's free
        translational axes (their force is whatever pushes the tool; no spring sets it)."""
        spec = self._servo.spec
        S_f = np.asarray(spec.S_f, dtype=float)
        return np.eye(3) - weighted_projector(S_f, spec.mask(AxisMode.FREE)[:3])

    def _payload_inertia_N(self) -> float:
        """What the payload past the sensor may read from the tool's acceleration alone
        (``ma_factor`` · m_past · |Δẋ|/T, ẋ now against the servo's last estimate): a
        steady acceleration reads a steady force, contact or not."""
        if not self._jump_ma:
            return 0.0
        servo = self._servo
        vx, vy, vz, _, _, _ = servo.xdot.tolist()
        wx, wy, wz = (servo.coef.J[:3] @ self._boundary.qd).tolist()
        return self._jump_ma * math.sqrt((wx - vx) ** 2 + (wy - vy) ** 2 + (wz - vz) ** 2)


class TorqueWatchdog:
    """Over each window of ``every`` ticks: the torque each joint received (the model's
    A q̈ + g + b + Jᵀ F_s) against the mean torque commanded; a joint off by more than its
    friction and the margins on several windows in a row does not follow its torque.

    Per tick the loop adds the reading (``add_reading``, which says whether the window is
    full) and, after the slow level, evaluates a full window (``check``) and adds the
    applied torque (``add_torque``)."""

    def __init__(self, margins: Watchdogs, boundary: PlantBoundary, servo: Servo,
                 model: RobotModel, F_s: np.ndarray, peak: dict[str, float],
                 lost_joints: set[int]) -> None:
        w = self._margins = margins
        self._boundary = boundary
        self._servo = servo
        self._bias = model.bias
        self._F_s = F_s
        self._peak = peak
        self._lost_joints = lost_joints
        T = self._T = boundary.servo_period_s
        n = int(boundary.q.shape[0])
        # the friction allowance per joint (the boundary's joint friction)
        coulomb, viscous = boundary.joint_friction
        self._allow_list = (np.asarray(coulomb, dtype=float) + w.torque_margin_Nm).tolist()
        self._viscous_list = np.asarray(viscous, dtype=float).tolist()
        self._tq_limits = np.asarray(boundary.torque_limits_Nm, dtype=float).tolist()
        self.every = max(w.torque_window_min_ticks, round(w.torque_window_s / T))
        self._sat = False
        self._tau_sum = np.zeros(n)  # the window's commanded torques, summed
        self._F_sum = np.zeros(6)  # the reading at the window's start
        self._F_acc = np.zeros(6)  # the window's readings after its start, summed
        self._F_hi = np.zeros(6)  # the window's readings' largest and least values
        self._F_lo = np.zeros(6)
        self._n = 0
        self._qd0 = np.zeros(n)
        self._bad = [0] * n
        self._ratios: list[list[float]] = [[] for _ in range(n)]

    def restart(self, F_s: np.ndarray, qd: np.ndarray) -> None:
        """Start afresh from the reading ``F_s`` and the joint speeds ``qd``."""
        self._n = 0
        self._qd0[:] = qd
        self._tau_sum[:] = 0.0
        self._F_sum[:] = self._F_hi[:] = self._F_lo[:] = F_s
        self._F_acc[:] = 0.0
        self._sat = False
        self._bad[:] = [0] * len(self._bad)
        for r in self._ratios:
            r.clear()

    def add_reading(self, F_s: np.ndarray) -> bool:
        """The tick's reading into the window; True if the window is full (``check`` it
        after the slow level)."""
        if self._n:  # the window's readings after its start, summed
            np.add(self._F_acc, F_s, out=self._F_acc)
            np.maximum(self._F_hi, F_s, out=self._F_hi)
            np.minimum(self._F_lo, F_s, out=self._F_lo)
        else:  # its first tick (after a restart): the reading at its start
            self._F_sum[:] = self._F_hi[:] = self._F_lo[:] = F_s
        return self._n >= self.every

    def add_torque(self, applied: np.ndarray, saturated: bool) -> None:
        """The torque the servo applied this tick (and whether it saturated)."""
        np.add(self._tau_sum, applied, out=self._tau_sum)
        self._n += 1
        if saturated:
            self._sat = True

    def check(self, qd: np.ndarray, driver: Located | None, k: int) -> None:
        """Evaluate the full window at tick k, then start the next one."""
        # Few numpy calls (each costs about a microsecond here), the rest on floats.
        w, coef = self._margins, self._servo.coef
        n = self._n
        inv_n = 1.0 / n
        dqd = qd - self._qd0
        dqd *= inv_n / self._T  # q̈ over the window
        received = coef.A @ dqd
        received += coef.g
        # b(q, q̇), the joints' Coriolis and centrifugal torques (the mean of the window's
        # ends; the full b, not eq. 10's b̃ = b − JᵀΛJ̇q̇): a fast move's (15 N·m on the
        # Panda's joint 2 in 0.3 s) is torque the joint received too.
        q_now = self._boundary.q
        received += 0.5 * (self._bias(q_now, self._qd0) + self._bias(q_now, qd))
        # the reading's mean over the window: the trapezoid rule over all its readings
        # (its ends alone miss a contact force that rose and fell within the window: at
        # 80 Hz the Panda's wrist read 0.7 N at both ends of a window averaging 17 N).
        F0 = self._F_sum  # the reading at the window's start
        F0 -= self._F_s
        F0 *= 0.5
        F0 += self._F_acc  # the readings after the start, the window's end included
        F0 *= inv_n
        received += coef.J_T @ F0
        # How far the readings spread within the window: a mean of a few samples of a
        # contact force that changes between them is uncertain by that much (at 20 Hz
        # the UR5's wrist read -1 N at the samples of a window that was pressing 60 N).
        spread = np.abs(coef.J_T) @ (self._F_hi - self._F_lo)
        spread *= w.torque_spread
        rel, need, bad_n = w.torque_rel, w.torque_windows, self._bad
        peak, worst, j = self._peak["torque"], -math.inf, -1
        sat = self._sat
        for i, (c, r, v, a0, vis, lim, sp) in enumerate(zip(
                self._tau_sum.tolist(), received.tolist(), qd.tolist(),
                self._allow_list, self._viscous_list, self._tq_limits, spread.tolist(),
                strict=True)):
            c *= inv_n
            if sat and abs(c) < w.torque_saturated_fraction * lim:
                # Saturated within the window and not held at the limit: a torque
                # chattering between its limits has a meaningless mean (the saturation
                # monitor owns that case).
                bad_n[i] = 0
                self._ratios[i].clear()
                continue
            miss = abs(c - r)
            allow = a0 + vis * abs(v) + rel * abs(c) + sp
            # the margin of the rule itself: the least ratio of the last `need` windows
            recent = self._ratios[i]
            recent.append(miss / allow)
            del recent[:-need]
            if len(recent) == need and min(recent) > peak:
                peak = min(recent)
            if miss > allow:
                bad_n[i] += 1
                if bad_n[i] >= need and miss - allow > worst:
                    worst, j, cj, rj = miss - allow, i, c, r
            else:
                bad_n[i] = 0
        self._peak["torque"] = peak
        self._qd0[:] = qd
        self._tau_sum[:] = 0.0
        self._F_sum[:] = self._F_hi[:] = self._F_lo[:] = self._F_s
        self._F_acc[:] = 0.0
        self._n = 0
        self._sat = False
        if j >= 0:
            self._lost_joints.add(j + 1)  # the safe stop cannot hold it (its report says so)
            raise located_fault(
                "actuator_fault",
                f"joint {j + 1} does not follow its torque: commanded {cj:.1f} N·m, "
                f"received {rj:.1f} N·m over the last "
                f"{w.torque_windows * self.every * self._T * 1e3:.0f} ms "
                "(motor or drive lost)",
                driver, k * self._T)
