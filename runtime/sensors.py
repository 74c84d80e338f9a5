"""The two force sensors of the paper and the tools they carry (pure data, no simulator).

Both ``runtime.model`` (the controller's rigid payload) and ``runtime.plant`` (the
simulated tool bodies) build the tool from these specs, so the two can never disagree
on the geometry or the masses.

Tool geometry is along the flange axis z (``flange`` site of ``models/puma560.xml``):
the sensor body sits on the flange, the sensing element at ``sensor_z_m``, the part
past the sensor beyond it, and the tool tip (the operational point) at ``tip_z_m``.
The tip is the lowest point of a contact sphere of radius ``tip_radius_m``.

Published sensor data (section 8 of the paper): finger resolution 2.0 g, range 5.5 lb,
negligible mass past the sensor; wrist resolution 15 g, range 40 lb, about 3.0 lb
(1.36 kg) past the sensor. No stiffness is published: the defaults below are chosen
(plausible for a compliant finger and a stiff wrist sensor) and changeable.
"""

from __future__ import annotations

from dataclasses import dataclass

from runtime.instructions import Sensor

GRAM_FORCE_N = 0.00980665
"""1 g (as a sensor resolution) in N."""
POUND_FORCE_N = 4.4482216
"""1 lb(force) in N."""
TORQUE_ARM_M = 0.05
"""Torque channels: resolution and range are the force channels' times this length
(not published; a chosen, documented stand-in)."""


@dataclass(frozen=True)
class RigidPart:
    """A solid cylinder on the flange axis, from ``z0_m`` to ``z1_m`` (flange frame).

    ``com_z_m`` and the principal inertia (about the COM, flange axes) follow from the
    uniform cylinder; ``Ixx_kg_m2 = Iyy``.
    """

    mass_kg: float
    radius_m: float
    z0_m: float
    z1_m: float

    @property
    def length_m(self) -> float:
        return self.z1_m - self.z0_m

    @property
    def com_z_m(self) -> float:
        return 0.5 * (self.z0_m + self.z1_m)

    @property
    def Ixx_kg_m2(self) -> float:
        """m (3 r² + h²) / 12, about the COM."""
        return self.mass_kg * (3.0 * self.radius_m**2 + self.length_m**2) / 12.0

    @property
    def Izz_kg_m2(self) -> float:
        """m r² / 2, about the tool axis."""
        return 0.5 * self.mass_kg * self.radius_m**2


@dataclass(frozen=True)
class ToolSpec:
    """A tool on the flange: the sensor body, the part past the sensor, the tip."""

    name: str
    sensor_body: RigidPart
    """Rigidly on the flange, between it and the sensing element."""
    past_sensor: RigidPart
    """Everything the sensor carries (the wrist sensor feels its inertia)."""
    sensor_z_m: float
    """The sensing element (force/torque reference point), flange frame z."""
    tip_z_m: float
    """The tool tip (operational point), flange frame z."""
    tip_radius_m: float
    """Radius of the contact sphere whose lowest point is the tip."""

    @property
    def mass_kg(self) -> float:
        return self.sensor_body.mass_kg + self.past_sensor.mass_kg


@dataclass(frozen=True)
class SensorSpec:
    """One force sensor: its resolution, range, stiffness and the tool it carries."""

    kind: Sensor
    resolution_N: float
    range_N: float
    k_sensor_N_m: float
    mass_past_kg: float
    tool: ToolSpec

    @property
    def torque_resolution_Nm(self) -> float:
        return self.resolution_N * TORQUE_ARM_M

    @property
    def torque_range_Nm(self) -> float:
        return self.range_N * TORQUE_ARM_M


FINGER_TOOL = ToolSpec(
    name="finger",
    # A small strain-gauge finger sensor, 0.10 kg (chosen).
    sensor_body=RigidPart(mass_kg=0.10, radius_m=0.025, z0_m=0.0, z1_m=0.03),
    # "Negligible" past the sensor: a 10 g probe (it keeps MuJoCo's body well posed).
    past_sensor=RigidPart(mass_kg=0.01, radius_m=0.006, z0_m=0.03, z1_m=0.125),
    sensor_z_m=0.03,
    tip_z_m=0.13,
    tip_radius_m=0.005,
)

WRIST_TOOL = ToolSpec(
    name="wrist",
    # A wrist force/torque sensor, 0.30 kg (chosen).
    sensor_body=RigidPart(mass_kg=0.30, radius_m=0.04, z0_m=0.0, z1_m=0.04),
    # The published 3.0 lb (1.36 kg) past the sensor: the tool.
    past_sensor=RigidPart(mass_kg=1.36, radius_m=0.035, z0_m=0.04, z1_m=0.16),
    sensor_z_m=0.04,
    tip_z_m=0.176,
    tip_radius_m=0.008,
)

DEFAULT_K_SENSOR_N_M: dict[Sensor, float] = {Sensor.FINGER: 5.0e4, Sensor.WRIST: 2.0e5}
"""Chosen sensor stiffnesses (no public figure): finger 5e4 N/m, wrist 2e5 N/m."""


def sensor_spec(kind: Sensor, k_sensor_N_m: float | None = None) -> SensorSpec:
    """The spec of the finger or wrist sensor; ``k_sensor_N_m=None`` takes the default."""
    k = DEFAULT_K_SENSOR_N_M[kind] if k_sensor_N_m is None else float(k_sensor_N_m)
    if kind is Sensor.FINGER:
        return SensorSpec(
            kind=kind,
            resolution_N=2.0 * GRAM_FORCE_N,
            range_N=5.5 * POUND_FORCE_N,
            k_sensor_N_m=k,
            mass_past_kg=FINGER_TOOL.past_sensor.mass_kg,
            tool=FINGER_TOOL,
        )
    return SensorSpec(
        kind=kind,
        resolution_N=15.0 * GRAM_FORCE_N,
        range_N=40.0 * POUND_FORCE_N,
        k_sensor_N_m=k,
        mass_past_kg=WRIST_TOOL.past_sensor.mass_kg,
        tool=WRIST_TOOL,
    )


def tool_for(kind: Sensor) -> ToolSpec:
    """The tool carried by the given sensor."""
    return FINGER_TOOL if kind is Sensor.FINGER else WRIST_TOOL
