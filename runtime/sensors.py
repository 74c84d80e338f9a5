"""The two force sensors of the paper and the tools they carry (pure data, no simulator).

Both ``runtime.model`` (the controller's rigid payload) and ``runtime.plant`` (the
simulated tool bodies) build the tool from these specs, so the two can never disagree
on the geometry or the masses.

Tool geometry is along the flange axis z (``flange`` site of ``models/puma560.xml``):
the sensor body sits on the flange, the sensing element at ``sensor_z_m``, the part
past the sensor beyond it, and the tool tip (the operational point) at ``tip_z_m``.
The tip is the lowest point of a contact sphere of radius ``tip_radius_m``.

The tool's end (``ToolEnd``, orthogonal to the sensor): ``round`` (the contact sphere of
each sensor's tool: the default), ``peg`` (a 9.8 mm cylinder, 30 mm long, flat end with a
0.5 mm edge radius) or ``face`` (a flat disc 30 mm across), past the sensor's part; its
mass is carried by the sensor and it moves the tip (the operational point) to its end.

Published sensor data (section 8 of the paper): finger resolution 2.0 g, range 5.5 lb,
negligible mass past the sensor; wrist resolution 15 g, range 40 lb, about 3.0 lb
(1.36 kg) past the sensor. No stiffness is published: the defaults below are chosen
(plausible for a compliant finger and a stiff wrist sensor) and changeable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from runtime.errors import CosmosError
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


ALUMINIUM_KG_M3 = 2700.0
"""The peg's and the face's material (chosen): their masses follow from their sizes."""


class ToolError(CosmosError):
    """An unknown tool name."""


@dataclass(frozen=True)
class ToolEnd:
    """What the tool touches with. ``round`` is each sensor's own contact sphere; a
    ``peg`` or a ``face`` is a solid cylinder past the sensor's part, on the tool axis.

    A flat end touches through a half-ellipsoid ``dome_m`` deep across the end's whole
    radius (its lowest point is the tip): one contact point on any surface, so the contact
    spring is exactly the designed one (MuJoCo makes 3 points for a flat cylinder end on
    a plane and 4 on a box, 8 across two boxes, each a full spring), and the point moves
    to the rim as the end tilts, so a pressed end carries moments about the tangent axes
    up to the normal force × the radius. Flat it rocks like a curve of radius r²/dome:
    tilted by θ ≈ M / (F r²/dome) under a moment M at a normal force F."""

    name: str
    title: str
    radius_m: float
    """Of the end (round: the sphere's radius is each sensor's ``tip_radius_m``)."""
    length_m: float
    """Along the tool axis, past the part past the sensor (0: round)."""
    dome_m: float
    """The contact half-ellipsoid's depth (0: round)."""
    torsion_lever_m: float
    """Torsional friction: the contact resists a twist about its normal up to
    friction × lever × the normal force (a flat disc of radius r under uniform pressure:
    2r/3); 0: none (round, MuJoCo's condim 3)."""

    @property
    def flat(self) -> bool:
        return self.length_m > 0

    @property
    def condim(self) -> int:
        """MuJoCo's contact dimension: 3 (sliding friction) or 4 (+ torsional)."""
        return 4 if self.torsion_lever_m > 0 else 3

    @property
    def mass_kg(self) -> float:
        return ALUMINIUM_KG_M3 * math.pi * self.radius_m**2 * self.length_m

    def record(self) -> dict[str, object]:
        return {"name": self.name, "title": self.title, "radius_mm": self.radius_m * 1e3,
                "length_mm": self.length_m * 1e3, "mass_g": self.mass_kg * 1e3,
                "carries_moments": self.flat, "torsional_friction": self.torsion_lever_m > 0}


ROUND = ToolEnd("round", "round tip (each sensor's contact sphere)", 0.0, 0.0, 0.0, 0.0)
PEG = ToolEnd("peg", "peg: a 9.8 mm cylinder, 30 mm long, flat end with a 0.5 mm edge radius",
              radius_m=0.0049, length_m=0.030, dome_m=0.0005,
              torsion_lever_m=2.0 / 3.0 * 0.0049)
FACE = ToolEnd("face", "face: a flat disc 30 mm across, 5 mm thick",
               radius_m=0.015, length_m=0.005, dome_m=0.0005,
               torsion_lever_m=2.0 / 3.0 * 0.015)
TOOL_ENDS: dict[str, ToolEnd] = {t.name: t for t in (ROUND, PEG, FACE)}
"""The tools by name, the default first."""
DEFAULT_TOOL = "round"


def tool_end(name: str) -> ToolEnd:
    """A tool end by name; ToolError (with did-you-mean) for an unknown one."""
    if name in TOOL_ENDS:
        return TOOL_ENDS[name]
    import difflib

    close = difflib.get_close_matches(name, list(TOOL_ENDS), n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    raise ToolError(f"unknown tool '{name}'{hint}; choose one of {', '.join(TOOL_ENDS)}")


@dataclass(frozen=True)
class ToolSpec:
    """A tool on the flange: the sensor body, the part past the sensor, the end, the tip."""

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
    """Radius of the contact sphere whose lowest point is the tip (the round end)."""
    end: ToolEnd = ROUND
    end_part: RigidPart | None = None
    """A flat end's solid cylinder (flange frame), past the part past the sensor."""

    @property
    def rigid_parts(self) -> tuple[RigidPart, ...]:
        """Every solid part on the flange (the controller's payload)."""
        parts = (self.sensor_body, self.past_sensor)
        return parts if self.end_part is None else (*parts, self.end_part)

    @property
    def mass_kg(self) -> float:
        return sum(p.mass_kg for p in self.rigid_parts)

    @property
    def mass_past_kg(self) -> float:
        """Everything the sensor carries."""
        if self.end_part is None:
            return self.past_sensor.mass_kg
        return self.past_sensor.mass_kg + self.end_part.mass_kg

    @property
    def com_past_z_m(self) -> float:
        """The centre of mass of everything the sensor carries, flange frame z."""
        if self.end_part is None:
            return self.past_sensor.com_z_m
        ps, e = self.past_sensor, self.end_part
        return (ps.mass_kg * ps.com_z_m + e.mass_kg * e.com_z_m) / (ps.mass_kg + e.mass_kg)


def full_range_reading(range_N: float, resolution_N: float) -> float:
    """The largest reading within ``range_N`` in whole counts of ``resolution_N`` (N)."""
    return math.floor(range_N / resolution_N) * resolution_N


GRAVITY_M_S2 = 9.81
"""The plant's gravity (MuJoCo's default), for the sensor's static stretch (``sag_m``)."""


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
    def full_range_reading_N(self) -> float:
        """The reading of a force channel at its full range: the largest whole count of
        the resolution within the range (where the plant clips; the finger's 5.5 lb,
        24.465 N, reads 24.458 N)."""
        return full_range_reading(self.range_N, self.resolution_N)

    @property
    def torque_resolution_Nm(self) -> float:
        return self.resolution_N * TORQUE_ARM_M

    @property
    def torque_range_Nm(self) -> float:
        return self.range_N * TORQUE_ARM_M

    @property
    def sag_m(self) -> float:
        """How far the payload's weight stretches the sensor along a vertical tool axis (m):
        m_past g / k_s, which the tared reading does not show (the wrist's 1.36 kg on
        200 kN/m: 0.067 mm; the finger's 10 g: 2 µm)."""
        return self.mass_past_kg * GRAVITY_M_S2 / self.k_sensor_N_m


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


def sensor_spec(kind: Sensor, k_sensor_N_m: float | None = None,
                tool: str = DEFAULT_TOOL) -> SensorSpec:
    """The spec of the finger or wrist sensor carrying the named tool (``tool_spec``);
    ``k_sensor_N_m=None`` takes the default."""
    k = DEFAULT_K_SENSOR_N_M[kind] if k_sensor_N_m is None else float(k_sensor_N_m)
    spec = tool_spec(kind, tool)
    if kind is Sensor.FINGER:
        return SensorSpec(
            kind=kind,
            resolution_N=2.0 * GRAM_FORCE_N,
            range_N=5.5 * POUND_FORCE_N,
            k_sensor_N_m=k,
            mass_past_kg=spec.mass_past_kg,
            tool=spec,
        )
    return SensorSpec(
        kind=kind,
        resolution_N=15.0 * GRAM_FORCE_N,
        range_N=40.0 * POUND_FORCE_N,
        k_sensor_N_m=k,
        mass_past_kg=spec.mass_past_kg,
        tool=spec,
    )


def tool_for(kind: Sensor) -> ToolSpec:
    """The tool carried by the given sensor (its round end)."""
    return FINGER_TOOL if kind is Sensor.FINGER else WRIST_TOOL


def tool_spec(kind: Sensor, tool: str = DEFAULT_TOOL) -> ToolSpec:
    """The given sensor's tool with the named end: ``round`` is the sensor's own tool; a
    peg or a face is a solid aluminium cylinder past the part past the sensor, and the tip
    (the operational point) the centre of its far end."""
    base = tool_for(kind)
    end = tool_end(tool)
    if not end.flat:
        return base
    z0 = base.past_sensor.z1_m
    part = RigidPart(mass_kg=end.mass_kg, radius_m=end.radius_m, z0_m=z0, z1_m=z0 + end.length_m)
    return replace(base, end=end, end_part=part, tip_z_m=part.z1_m)
