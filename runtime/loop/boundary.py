"""The plant boundary: what the loop reads from the arm each servo tick and writes to it.

Each tick the loop calls, in this order,

1. ``read()``: this tick's sensed wrench; after it ``q`` and ``qd`` hold this tick's
   joint state;
2. ``write(tau)``: the joint torques for the coming period;
3. ``advance()``: the period ends.

Around each run (``ServoLoop.run``, its safe stop included) it calls ``begin()`` and
``end()``: the simulator has nothing to do; a driver starts the robot's torque control
and, at the end, brings the arm to rest and hands it to the robot's own controller,
which holds it still until the next run.

Two implementations fit it:

- the simulated plant (``runtime.plant.SimulatedPlant``, the first): ``read`` reads the
  simulated sensor, ``write`` sets the motors' torques, ``advance`` steps the physics over
  the servo period with the torque held (zero-order hold). Its servo period is the
  configured rate's (``SimConfig.servo_rate_hz``), a whole number of physics steps.
  Nothing moves between ``advance`` calls: a tick that ends in a fault, before its
  ``advance``, leaves the state as it was read.
- a real-time driver (``runtime/drivers/``): ``read`` waits for the robot's next state
  (its 1 kHz tick) and the sensor's latest sample, ``write`` sends the torque at once,
  ``advance`` has nothing to do (the robot's clock runs by itself). Its servo period is
  the robot's (1 ms); the loop's dynamics period must be a whole number of it.

The loop, the servo, the decoder, the monitors, the watchdogs and the trace see only this
interface (and the description, sensor and contact it names), never which one they
drive. The loop keeps its own clock, the tick count k (t = k T): a driver that finds
the robot's clock (``time_s``) a period ahead of it has missed a deadline, a fault it
raises from ``read``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Protocol

from runtime.errors import CosmosError
from runtime.rules import TABLE_STIFFNESS_N_M, series_stiffness_N_m

if TYPE_CHECKING:
    import numpy as np

    from runtime.robots import RobotDescription
    from runtime.sensors import SensorSpec


class ContactModelError(CosmosError):
    """A contact model that cannot be used (a bad file, a value out of range)."""


@dataclass(frozen=True)
class ContactSprings:
    """The contact model: what the loop knows of the contact it presses on. The gain
    design, the decoder's takeover, the force laws' designs (the compensator's
    ``ContactModel``) and the watchdogs read it here and nowhere else.

    Three sources: the simulated plant's own exact springs (``SimulatedPlant.contact``,
    the simulation's default); a declaration (``declared``: the sensor's rated
    stiffness in series with ``--k-env``, what a driver uses unless told more); a
    measurement (``identified``: ``cosmos identify``'s fit, ``cosmos run --contact``).
    The optional fields are None where the source does not say: the controller then
    takes m_eff from its own Λ at the pose and the friction from the arm's description."""

    k_sensor_N_m: float
    """The force sensor's rated stiffness k_s."""
    k_env_N_m: float
    """The environment's (the table's) stiffness."""
    k_effective_N_m: float
    """k_e = (1/k_s + 1/k_env)⁻¹ (eq. 19), rated: what the force gains are designed for."""
    k_tangential_N_m: float
    """The contact spring a free axis meets while the tip sticks to the surface (the
    force loop's tangential design, ``runtime.gains``)."""
    m_eff_kg: float | None = None
    """The mass the contact mode moves along base z (kg; identified); None: 1/(uᵀΛ⁻¹u)
    of the controller's model at the pose, along any axis."""
    resonance_hz: float | None = None
    """A mode above the contact's (the wrist payload's on its sensor spring), Hz."""
    friction_N: float | None = None
    """Coulomb friction seen at the tool (N); None: the description's
    ``friction_at_tool_N``."""
    damping_N_s_m: float = 0.0
    """The contact spring's damping (N·s/m): part of the reading (0: none known)."""
    source: str = "plant"
    """Where it came from, in words: ``plant`` (the simulator's truth), ``declared``
    (the sensor's data and the table's stiffness), ``identified …``."""

    @classmethod
    def declared(cls, k_sensor_N_m: float, k_env_N_m: float | None = None) -> ContactSprings:
        """The sensor's rated stiffness in series with the environment's (``--k-env``;
        None: ``runtime.rules.TABLE_STIFFNESS_N_M``), eq. 19; the tangential spring the
        same (nothing else is known of the surface)."""
        k_env = TABLE_STIFFNESS_N_M if k_env_N_m is None else float(k_env_N_m)
        for name, v in (("sensor stiffness", k_sensor_N_m), ("table stiffness", k_env)):
            if not (math.isfinite(v) and v > 0):
                raise ContactModelError(f"the {name} must be a number > 0 N/m, got {v}")
        k_e = series_stiffness_N_m(float(k_sensor_N_m), k_env)
        return cls(float(k_sensor_N_m), k_env, k_e, k_e, source="declared")

    @classmethod
    def identified(cls, fit: dict[str, Any], k_sensor_N_m: float,
                   where: str = "") -> ContactSprings:
        """From ``cosmos identify --json``'s fit (``k_e_N_m``, ``m_eff_kg``,
        ``resonance_hz``, ``friction_N``; the series stiffness measured whole, so the
        environment's is what is left of it beside the sensor's rated k_s)."""
        def number(key: str, required: bool) -> float | None:
            v = fit.get(key)
            if v is None and not required:
                return None
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v > 0):
                raise ContactModelError(f"{where or 'the contact model'}: {key} must be a "
                                        f"number > 0, got {v!r}")
            return float(v)

        k_e = number("k_e_N_m", True)
        assert k_e is not None
        k_s = float(k_sensor_N_m)
        k_env = 1.0 / (1.0 / k_e - 1.0 / k_s) if k_e < k_s else math.inf
        friction = fit.get("friction_N")
        return cls(k_s, k_env, k_e, k_e, m_eff_kg=number("m_eff_kg", False),
                   resonance_hz=number("resonance_hz", False),
                   friction_N=None if friction is None else float(friction),
                   source="identified" + (f" ({where})" if where else ""))

    def scaled(self, k_e: float = 1.0, m_eff: float = 1.0, friction: float = 1.0,
               damping: float = 1.0, *, m_eff_kg: float | None = None,
               friction_N: float | None = None) -> ContactSprings:
        """The model off by these factors (k_e: the series and tangential springs the
        design uses), for the study of a wrong model (docs/servo.md);
        ``m_eff_kg``/``friction_N``: the values to scale where this model leaves them to
        the controller."""
        m = self.m_eff_kg if self.m_eff_kg is not None else m_eff_kg
        f = self.friction_N if self.friction_N is not None else friction_N
        return replace(self, k_effective_N_m=self.k_effective_N_m * k_e,
                       k_tangential_N_m=self.k_tangential_N_m * k_e,
                       m_eff_kg=None if m is None else m * m_eff,
                       friction_N=None if f is None else f * friction,
                       damping_N_s_m=self.damping_N_s_m * damping,
                       source=f"{self.source} × (k_e {k_e:g}, m_eff {m_eff:g}, "
                              f"friction {friction:g}, damping {damping:g})")


class PlantBoundary(Protocol):
    """The arm as the loop drives it (see the module docstring for the tick's order)."""

    @property
    def robot(self) -> RobotDescription:
        """The arm's description: what the controller's model is built from, and what a
        driver checks the robot against (joint count, limits)."""
        ...

    @property
    def sensor(self) -> SensorSpec:
        """The force sensor's data (resolution, range, stiffness, the tool it carries)."""
        ...

    @property
    def sensor_noise_N(self) -> float:
        """The standard deviation of the sensor's force noise (N)."""
        ...

    @property
    def contact(self) -> ContactSprings:
        """The contact the controller designs for (see ``ContactSprings``)."""
        ...

    @property
    def torque_limits_Nm(self) -> np.ndarray:
        """(n,) N·m: the joints' torque limits (``write`` clips to them)."""
        ...

    @property
    def joint_friction(self) -> tuple[np.ndarray, np.ndarray]:
        """(Coulomb (n,) N·m, viscous (n,) N·m·s/rad): what the joints lose to friction
        (the torque watchdog allows for it)."""
        ...

    @property
    def servo_period_s(self) -> float:
        """T, s: the period of ``read`` → ``write`` → ``advance``."""
        ...

    @property
    def q(self) -> np.ndarray:
        """(n,) rad: the joint angles of the latest ``read`` (a buffer updated in place)."""
        ...

    @property
    def qd(self) -> np.ndarray:
        """(n,) rad/s: the joint speeds of the latest ``read`` (updated in place)."""
        ...

    @property
    def time_s(self) -> float:
        """The boundary's own clock, s: the simulator's physics time, a driver's robot
        time."""
        ...

    @property
    def latency_periods(self) -> int:
        """Whole servo periods between a reading and the torque written for it taking
        effect, beyond the zero-order hold: the simulator's 0 (the torque acts over the
        period that follows the reading), a robot's 1 (it applies a command in the cycle
        after the state it answers). The gain design allows for it."""
        ...

    @property
    def reading_lag_s(self) -> float:
        """How much older the sensed wrench is than ``q`` (s): the simulated sensor's
        reading refers to the state one physics step before; a driver's, taken with the
        state, 0 (its sample's age is the driver's to watch)."""
        ...

    def begin(self) -> bool:
        """A run begins (before its first ``read``): a driver starts the robot's torque
        control. True if the state moved on since the latest ``read`` (a driver's arm:
        the loop then updates its slow level), False for the simulator."""
        ...

    def end(self) -> None:
        """The run ended (its safe stop included): a driver brings the arm to rest and
        ends the torque control, the robot's own controller then holds it still; the
        simulator has nothing to do."""
        ...

    def read(self) -> np.ndarray:
        """This tick's sensed wrench (6,): base frame, what the tool exerts on the
        environment (N, N·m about the tool tip); a buffer the next call overwrites."""
        ...

    def write(self, tau_Nm: np.ndarray) -> bool:
        """The joint torques (n,) N·m for this period, clipped to the limits; True if any
        joint was clipped."""
        ...

    def advance(self) -> None:
        """The period ends: the simulator steps its physics over it with the torque held;
        a driver has nothing to do."""
        ...

    def reset(self, q: np.ndarray | None = None) -> None:
        """Begin anew: the simulator puts the arm at rest at ``q`` (its home if None) with
        its clock at 0; a driver, which cannot move the arm so, accepts only None and
        starts from the robot's present state."""
        ...
