"""The real arm: the servo loop (``runtime.loop``) over a driver (``runtime/drivers/``),
the twin of ``runtime.simulation``.

``Hardware(config, address, ...)`` connects to the robot (and its force sensor), checks
it against the description, and builds the loop over ``FrankaPlant``: the same decoder,
servo, monitors, watchdogs and trace as the simulation's. What differs is said once:

- the servo rate is the robot's, 1000 Hz (``runtime.drivers.connect``); the dynamics
  rate divides it; the slow level is spread over the ticks of its period
  (``SimConfig.slow_level = "spread"``), so that no tick carries it all;
- the contact model is declared (the sensor's rated stiffness in series with
  ``--k-env``) or identified (``cosmos identify --connect``, ``cosmos run --contact``),
  never a simulator's truth;
- the wrench is the Net F/T's (``--ft``) or the robot's own estimate, with a warning.

``report()`` is what the summary shows of the driver: the robot's periods, compute per
tick, the sensor's rate, age and dropped datagrams.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from runtime.drivers.connect import RobotAddress, SensorAddress
from runtime.drivers.franka import (
    DriverLimits,
    FrankaDriver,
    FrankaPlant,
    SensorMount,
)
from runtime.drivers.netft import NetFTClient
from runtime.loop.boundary import ContactSprings
from runtime.loop.config import SimConfig
from runtime.loop.core import ServoLoop
from runtime.robots import get as get_robot
from runtime.sensors import SensorSpec

TRACE_RESERVE_ROWS = 1 << 16
"""Trace rows made ready (touched) before each run: 65 s at 1 kHz grow no block."""
ESTIMATE_NOISE_N = 0.5
"""The noise the watchdogs allow for in the robot's own wrench estimate (N)."""
FORCE_CEILING = 2.0
"""The driver faults on a sensed force over this × the sensor's range (no reading of a
sane contact is that far past its calibration)."""
ESTIMATE_WARNING = ("warning: no force sensor (--ft): the force is the robot's own "
                    "estimate from its joint torques (O_F_ext_hat_K), a few newtons off")


class Hardware(ServoLoop):
    """One live real arm: the driver and the loop over it (``ServoLoop``)."""

    def __init__(self, config: SimConfig, address: RobotAddress, *, sensor: SensorSpec,
                 ft: SensorAddress | None = None, contact: ContactSprings | None = None,
                 limits: DriverLimits | None = None, realtime: bool | None = None) -> None:
        robot = get_robot(address.robot)
        if limits is None:
            limits = DriverLimits(force_limit_N=FORCE_CEILING * float(sensor.range_N))
        mount = SensorMount.from_tool(sensor.tool)
        client = None if ft is None else NetFTClient(ft.host, ft.port)
        self.driver = FrankaDriver(robot, limits=limits, ft=client, mount=mount,
                                   payload_kg=float(sensor.tool.mass_kg), realtime=realtime,
                                   source_of=lambda: self.current_source)
        """The robot (``runtime.drivers.franka.FrankaDriver``)."""
        self.address, self.ft_address = address, ft
        self.driver.connect(address.host)
        springs = contact if contact is not None else ContactSprings.declared(
            float(sensor.k_sensor_N_m), float(config.plant.k_env_N_m))
        plant = FrankaPlant(self.driver, sensor, springs,
                            sensor_noise_N=ESTIMATE_NOISE_N if ft is None else 0.0)
        try:
            super().__init__(replace(config, slow_level="spread", contact=springs), plant)
        except BaseException:
            self.driver.close()
            raise
        plant.use_gravity(self.servo.coef.g)
        self.trace.reserve(TRACE_RESERVE_ROWS)
        self.warnings_always: tuple[str, ...] = (ESTIMATE_WARNING,) if ft is None else ()
        """What every run over this arm must say (the force's source)."""

    def run(self, driver: Any, **kw: Any) -> Any:
        """``ServoLoop.run`` with the trace's room made ready first (no tick allocates)."""
        self.trace.reserve(TRACE_RESERVE_ROWS)
        return super().run(driver, **kw)

    def close(self) -> None:
        """Stop the control if it runs, end the sensor's stream, disconnect."""
        self.driver.close()

    def report(self) -> dict[str, Any]:
        """The driver's figures of the latest run, plain numbers (the summary's)."""
        d = self.driver
        st = d.stats
        c = st.compute_s.values() * 1e6
        out: dict[str, Any] = {
            "robot": str(self.address),
            "ticks": st.ticks,
            "missed_cycles": st.missed_cycles,
            "missed_at_start": st.missed_at_start,
            "max_period_ms": st.max_period_s * 1e3,
            "clipped_ticks": st.clipped_ticks,
            "rate_limited_ticks": st.rate_limited_ticks,
            "faults_counted": st.faults_counted,
            "realtime_priority": st.realtime,
            "start_to_first_command_s": _finite(st.start_to_first_command_s),
            "first_command_unix_s": _finite(st.first_command_unix_s),
            "compute_us": _percentiles(c),
            "force_source": "estimate" if d.ft is None else str(self.ft_address),
        }
        if d.ft is not None:
            fs = d.ft.stats
            age = st.sensor_age_s.values() * 1e3
            out["sensor"] = {
                "rate_hz": fs.rate_hz, "age_ms": _percentiles(age),
                "accepted": fs.accepted, "dropped": fs.dropped, "foreign": fs.foreign,
                "out_of_sequence": fs.out_of_sequence, "malformed": fs.malformed,
                "lost": fs.lost, "status_errors": fs.status_errors,
            }
        return out


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


def _percentiles(a: np.ndarray) -> dict[str, float] | None:
    if a.size == 0:
        return None
    p50, p99, p999 = np.percentile(a, [50, 99, 99.9])
    return {"p50": float(p50), "p99": float(p99), "p99.9": float(p999), "max": float(a.max())}
