"""The loop's settings (``SimConfig``), how a run ended (``RunResult``) and the rate rule
it holds a configuration to (``rates_problem``: ``runtime.rates``, the checker's)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

from runtime.errors import CosmosError, Fault
from runtime.faults import Injection
from runtime.loop.boundary import ContactSprings
from runtime.loop.watchdogs import Watchdogs
from runtime.rates import (
    DEFAULT_SERVO_RATE_HZ,
    default_dynamics_rate,
    dynamics_rate_problem,
    servo_rate_problem,
)
from runtime.rules import CONTACT_THRESHOLD_N
from runtime.servo import ServoSettings

if TYPE_CHECKING:
    from runtime.plant import PlantConfig

DEFAULT_DYNAMICS_RATE_HZ = default_dynamics_rate(DEFAULT_SERVO_RATE_HZ)


class SimConfigError(CosmosError):
    """Rates or settings the simulation cannot run with."""


def _default_plant_config() -> PlantConfig:
    from runtime.plant import PlantConfig  # the simulator loads on first use, not on import

    return PlantConfig()


@dataclass(frozen=True)
class SimConfig:
    """Settings of one simulated arm.

    Rates in Hz: the servo period must be a whole number of physics steps, the
    dynamics period a whole number of servo periods. ``latency_periods`` delays
    the applied torque by whole servo periods (computation latency).

    Monitors: ``joint_margin_rad`` from a joint limit; ``singularity_min_m`` on
    ``RobotModel.singularity`` (σ_min, m); ``max_joint_speed_rad_s`` (divergence, on
    the norm of q̇);
    ``saturation_window_s``: torque saturated on 80 % of the ticks of such a window;
    ``sensor_saturation_window_s``: the sensor reading at its range for longer
    than this (an impact peak may exceed the range briefly); an explicit
    ``Limits.force_N`` is checked on every tick.

    Safe stop: back off ``back_off_m`` from the surface when in contact
    (|F_s| > ``contact_N``), then settle ``safe_stop_settle_s``.

    ``contact``: the contact model the controller designs from (declared or identified,
    ``ContactSprings``); None: the boundary's own (the simulated plant's exact springs,
    a driver's declared ones). ``slow_level``: "inline" computes the slow level whole on
    its tick and the gains at each instruction's boundary; "spread", a driver's choice,
    keeps every tick short: the slow level spread over the ticks of its period
    (``Servo.begin_dynamics``: the coefficients come one period later) and the gains of
    a run's instructions designed before its first tick (``GainDesign.prepare``, at the
    pose the run begins in).
    """

    servo_rate_hz: float = DEFAULT_SERVO_RATE_HZ
    dynamics_rate_hz: float | None = None
    """None: follows the servo rate (``runtime.rates.default_dynamics_rate``)."""
    latency_periods: int = 0
    plant: PlantConfig = field(default_factory=_default_plant_config)
    servo: ServoSettings = field(default_factory=ServoSettings)
    trace: bool = True
    joint_margin_rad: float = math.radians(1.0)
    singularity_min_m: float = 0.02
    max_joint_speed_rad_s: float = 10.0
    saturation_window_s: float = 0.05
    sensor_saturation_window_s: float = 0.03
    safe_stop_settle_s: float = 0.3
    back_off_m: float = 0.002
    contact_N: float = CONTACT_THRESHOLD_N
    impact_cause_window_s: float = 0.1
    """A fault within this long of a contact's onset (the sensed force rising past the
    contact threshold) names the statement that made the contact as its cause."""
    inject: tuple[Injection, ...] = ()
    """Injected sensor and actuator faults (``runtime.faults``)."""
    watchdogs: bool = True
    """The sensor and actuator watchdogs (frozen or implausible readings, a joint that
    does not follow its torque); see ``Watchdogs``."""
    watch: Watchdogs = field(default_factory=Watchdogs)
    contact: ContactSprings | None = None
    slow_level: Literal["inline", "spread"] = "inline"

    def __post_init__(self) -> None:
        if self.dynamics_rate_hz is None:  # the documented rule (runtime.rates)
            object.__setattr__(self, "dynamics_rate_hz",
                               default_dynamics_rate(self.servo_rate_hz))


def rates_problem(config: SimConfig) -> str | None:
    """Why the configuration's rates cannot run, in words (None if they can): the rules
    of ``runtime.rates`` (the checker's), for the plant's physics step — the servo
    period a whole number of physics steps, the dynamics period of servo periods."""
    assert config.dynamics_rate_hz is not None  # resolved by SimConfig
    physics_hz = 1.0 / float(config.plant.timestep_s)
    return (servo_rate_problem(config.servo_rate_hz, physics_hz)
            or dynamics_rate_problem(config.dynamics_rate_hz, config.servo_rate_hz))


@dataclass(frozen=True)
class RunResult:
    """How a run ended: status "done" (the driver finished), "time_limit"
    (``max_time_s`` reached), "fault" or "interrupted" (then ``fault`` says why)."""

    status: Literal["done", "time_limit", "fault", "interrupted"]
    t_end_s: float
    ticks: int
    fault: Fault | None = None
    trace_start: int = 0
    """Index of this run's first row in ``Simulation.trace``."""
    warnings: tuple[str, ...] = ()
    """What the watchdogs handled without stopping (a lone rejected reading)."""

    @property
    def ok(self) -> bool:
        return self.status in ("done", "time_limit")
