"""The loop's safety monitors: the slow ones at the dynamics rate (a non-finite command,
a joint near its limit, a singularity) and the fast ones every tick (a diverging or
non-finite state, the sensed force over its limit, the sensed torque over
``limit torque``, the sensor at its range too long, the torques saturated too long).

Each raises a ``Fault`` located at the running statement; the loop's safe stop follows.
They run on Python floats: six numbers are cheaper compared one by one than by numpy.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from runtime.errors import Fault
from runtime.instructions import Limits, Source
from runtime.loop.located import Located, located_fault
from runtime.metrics import saturation_level_N

if TYPE_CHECKING:
    from runtime.loop.config import SimConfig
    from runtime.loop.watchdogs import ContactOnset
    from runtime.robots import RobotDescription
    from runtime.sensors import SensorSpec
    from runtime.servo import Servo

SATURATION_FRACTION = 0.8
"""The torque-saturation monitor trips when this fraction of the last window's ticks
saturated (a saturated servo chatters in and out of the limit)."""


def _within(x: float, lo: float, hi: float) -> bool:
    """Not below lo and not above hi (NaN counts as within, like numpy's q < lo)."""
    return not (x < lo or x > hi)


class SlowMonitors:
    """At the dynamics rate, after the slow level: the command finite, every joint
    ``joint_margin_rad`` inside its limits (the arm's description), σ_min of the Jacobian
    over ``singularity_min_m``."""

    def __init__(self, config: SimConfig, robot: RobotDescription, servo: Servo,
                 servo_period_s: float) -> None:
        self._servo = servo
        self._T = servo_period_s
        self._margin_rad = config.joint_margin_rad
        self._s_min = config.singularity_min_m
        m = config.joint_margin_rad
        self.q_lo = np.array(robot.lower_rad) + m
        self.q_hi = np.array(robot.upper_rad) - m
        self._q_lo_list, self._q_hi_list = self.q_lo.tolist(), self.q_hi.tolist()

    def check(self, q: np.ndarray, k: int, source: Source | None) -> None:
        """Tick k's joint angles q (n,) rad; ``source`` the running statement."""
        if not all(map(math.isfinite, self._servo.tau.tolist())):
            raise Fault("diverged", "the command is not finite", source, k * self._T)
        if not all(map(_within, q.tolist(), self._q_lo_list, self._q_hi_list)):
            lo, hi = self.q_lo, self.q_hi
            j = int(np.argmax(np.maximum(lo - q, q - hi)))
            raise Fault(
                "joint_limit",
                f"joint {j + 1} at {math.degrees(float(q[j])):.1f}° is within "
                f"{math.degrees(self._margin_rad):.1f}° of its limit",
                source,
                k * self._T,
            )
        coef, s_min = self._servo.coef, self._s_min
        # The bound first: the SVD (10–25 µs) only when it might be under the threshold.
        if coef.sigma_min_bound < s_min and (s := float(coef.sigma_min)) < s_min:
            raise Fault(
                "singularity",
                f"too close to a singularity (σ_min = {s * 1e3:.1f} mm < "
                f"{s_min * 1e3:.1f} mm)",
                source,
                k * self._T,
            )


class FastMonitors:
    """Every tick, after the trace: the contact's onset (``ContactOnset``), then the
    joint speed and finiteness, the force limit (``force_limit_N`` and the driver's
    ``current_limits``), the torque limit, the sensor's range and the torque saturation
    windows of ``SimConfig``."""

    def __init__(self, config: SimConfig, F_s: np.ndarray, sensor: SensorSpec,
                 onset: ContactOnset, servo_period_s: float) -> None:
        T = self._T = servo_period_s
        self._F_s = F_s
        self._observe_onset = onset.observe
        self.force_limit_N: float | None = None
        """An explicit force limit (N) besides the driver's, or None."""
        self._max_speed = float(config.max_joint_speed_rad_s)
        self._max_speed_sq = self._max_speed**2
        self._sensor_range_N = float(sensor.range_N)
        self._sensor_sat_N = saturation_level_N(self._sensor_range_N,
                                                float(sensor.resolution_N))
        self._sensor_window_s = config.sensor_saturation_window_s
        self._sensor_window = max(1, round(config.sensor_saturation_window_s / T))
        self._sat_window_s = config.saturation_window_s
        self._sat_window = max(1, round(config.saturation_window_s / T))
        self._sat_ring = [False] * self._sat_window  # a list: cheaper per tick than numpy
        self._sat_ticks = 0
        self._sensor_sat_ticks = 0
        self._has_limits = False

    def begin(self, driver: object, *, continues: bool = False) -> None:
        """A run begins with ``driver``: the saturation windows start empty (``continues``:
        the run goes on from the previous one, and so do they)."""
        # (looked up once: getattr with a default is slow when the attribute is missing)
        self._has_limits = hasattr(driver, "current_limits")
        if continues:
            return
        self._sat_ticks = self._sensor_sat_ticks = 0
        self._sat_ring[:] = [False] * self._sat_window

    def check(self, driver: Located | None, qd: np.ndarray, saturated: bool, k: int,
              source: Source | None) -> None:
        """Tick k: the joint speeds qd (n,) rad/s, whether the torque saturated, the
        statement that ran over the last period (``source``, the contact onset's)."""
        fx, fy, fz, tx, ty, tz = self._F_s.tolist()
        f_mag = math.sqrt(fx * fx + fy * fy + fz * fz)
        # The contact's onset: its statement is the cause of a fault soon after. The
        # contact began during the last period, under the statement that ran then (the
        # driver may have moved on this tick: an approach ends on the contact).
        self._observe_onset(f_mag, k, source)
        w2 = float(np.dot(qd, qd))  # |q̇|²; a NaN fails the comparison below
        if not (w2 <= self._max_speed_sq and f_mag < math.inf):
            if not (math.isfinite(w2) and math.isfinite(f_mag)):
                raise located_fault("diverged", "the state or the sensed force is not finite",
                                    driver, k * self._T)
            raise located_fault(
                "diverged",
                f"joint speed {math.sqrt(w2):.1f} rad/s over {self._max_speed:.1f} rad/s "
                "(the control diverged)",
                driver, k * self._T,
            )
        lim = self.force_limit_N
        has = self._has_limits and driver is not None
        cur = getattr(driver, "current_limits") if has else None  # noqa: B009
        if not isinstance(cur, Limits):
            cur = None
        elif cur.force_N is not None:
            lim = cur.force_N if lim is None else min(lim, cur.force_N)
        if lim is not None and f_mag > lim:
            raise located_fault(
                "force_limit", f"sensed force {f_mag:.2f} N over the limit {lim:.2f} N",
                driver, k * self._T,
            )
        if cur is not None and cur.torque_Nm is not None:
            t_mag = math.sqrt(tx * tx + ty * ty + tz * tz)
            if t_mag > cur.torque_Nm:
                raise located_fault(
                    "torque_limit",
                    f"sensed torque {t_mag:.3f} N·m over the limit {cur.torque_Nm:.3f} N·m",
                    driver, k * self._T,
                )
        if max(abs(fx), abs(fy), abs(fz)) >= self._sensor_sat_N:
            self._sensor_sat_ticks += 1
            if self._sensor_sat_ticks > self._sensor_window:
                raise located_fault(
                    "force_limit",
                    f"the force sensor read its full range ({self._sensor_range_N:.1f} N) for "
                    f"over {self._sensor_window_s * 1e3:.0f} ms",
                    driver, k * self._T,
                )
        else:
            self._sensor_sat_ticks = 0
        # saturated on at least SATURATION_FRACTION of the ticks of the last window
        ring, i = self._sat_ring, k % self._sat_window
        self._sat_ticks += int(saturated) - int(ring[i])
        ring[i] = bool(saturated)
        if saturated and self._sat_ticks >= SATURATION_FRACTION * self._sat_window:
            raise located_fault(
                "saturation",
                f"actuator torques saturated on {SATURATION_FRACTION:.0%} of the last "
                f"{self._sat_window_s * 1e3:.0f} ms",
                driver, k * self._T,
            )
