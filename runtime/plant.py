"""The simulated arm: MuJoCo arm + tool + force sensor + scene (the table by default).

The only module importing mujoco. The scene is composed at load time around the arm's
bare model file (its ``runtime.robots`` description: ``models/puma560.xml`` for the
PUMA, which stays checkable alone, or a URDF prepared by ``runtime.robots.urdf``, to
which torque motors at the effort limits are added) with ``mujoco.MjSpec``: the
description's friction and armature are set on the joints, the tool of the chosen
sensor with the chosen end (``runtime.sensors``: round, peg, face) is attached at the
flange frame (an MJCF site or a URDF link), and the scene (``runtime.scenes``) is placed
from the point ``table_gap_m`` below the tool tip at the home pose and refused where it
touches the arm there (docs/scenes.md).

Sensor compliance is physical (eq. 19: the arm sees k_e = (1/k_s + 1/k_env)⁻¹):

- finger: a rigid tool; the massless sensor is in series with the table, so the
  table contact's spring IS k_e and the reading is the contact force (the 10 g probe
  past the sensor adds its inertia, negligible);
- wrist: the 1.36 kg tool part rides on a slide joint along the tool axis with
  stiffness k_s (the sensor), the table contact has k_env; the reading is the force
  transmitted through the sensor, inertia of the mass past the sensor included.

Contact springs use MuJoCo's direct solref form, solref = (−k (1 − d) A, −c (1 − d) A)
with solimp d = 0.01 flat on both geoms and A = efc_diagA of the contact (the tip body's
``body_invweight0``, frozen at qpos0): then the static contact force is k·penetration and
the damping c N·s/m. See docs/model.md.

Readings (``sensed_force``) and ground truth (``contact_force``) are the wrench the tool
exerts ON the environment, base frame: (F_x, F_y, F_z, τ_x, τ_y, τ_z), torques about the
tool tip; pressing down is F_z < 0. MuJoCo computes sensors inside ``mj_step`` before it
integrates, so a reading refers to the state one physics step (0.5 ms) before ``data``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass

# Headless machines: offscreen rendering through EGL unless the user chose a backend.
# (Must precede the first import of mujoco.)
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

import mujoco
import numpy as np

from runtime import scenes
from runtime.errors import CosmosError
from runtime.instructions import Sensor
from runtime.loop.boundary import ContactSprings
from runtime.robots import DEFAULT_ROBOT, RobotDescription, RobotError, get
from runtime.robots.urdf import prepared_urdf_for
from runtime.rules import TABLE_STIFFNESS_N_M, series_stiffness_N_m
from runtime.scenes import holeblock
from runtime.scenes.description import DEFAULT_FRICTION, slab_half_size
from runtime.scenes.table import HALF_SIZE_M as TABLE_HALF_SIZE_M
from runtime.sensors import DEFAULT_TOOL, SensorSpec, ToolSpec, sensor_spec, tool_end

SOLIMP_D = 0.01
"""Contact impedance, flat (d0 = dwidth): the contact is a spring, not a rigid stop."""
CONTACT_DAMPING_RATIO = scenes.description.DEFAULT_DAMPING_RATIO
"""Light damping of the contact spring, relative to the mass it carries (finger: the
arm's effective mass along z at home; wrist: the mass past the sensor); a scene body
can set its own (``Body.damping_ratio``)."""
SENSOR_DAMPING_RATIO = 0.05
"""Light damping of the wrist sensor's spring (mass past the sensor on k_s)."""
TABLE_BASE_CLEARANCE_M = scenes.BASE_CLEARANCE_M
"""The table (centred under the tool at home) keeps this far from the arm's base axis:
an arm whose home is close in (the Panda's 0.31 m) gets a narrower table, not one
through its shoulder (``runtime.scenes``: every slab does)."""


def table_half_size(tip_xy: tuple[float, float]) -> tuple[float, float, float]:
    """The table's half sizes (m) for a tool tip at ``tip_xy`` (base frame) at home: the
    default, narrowed along the tip's larger coordinate if the box would reach within
    ``TABLE_BASE_CLEARANCE_M`` of the base axis."""
    return slab_half_size(TABLE_HALF_SIZE_M, tip_xy)


TABLE_FRICTION = DEFAULT_FRICTION
"""Sliding friction coefficient, tool tip on the table (chosen)."""
ROUND_TORSION = 0.005
ROLLING_FRICTION = 0.0001
"""MuJoCo's default torsional and rolling coefficients: unused by a condim-3 contact (the
round tip); a flat end's torsional one is friction × its lever (``ToolEnd``)."""
END_BIT, SIDE_BIT = 1, 2
BOTH_BITS = END_BIT | SIDE_BIT
"""Collision bits (MuJoCo's contype = conaffinity): a tool's end (the round tip, a flat
end's half-ellipsoid) and a peg's side. A scene body collides with both; a hole's wall
only with the side and its mouth (chamfer, top) and floor only with the end, so a peg
touches a hole at one point (not with its end and its side, 0.07 mm apart at the rim,
within the finger contact's 0.2 mm penetration). The round tip is both (a sphere)."""
HOLE_PIECE_BITS = {"frame": END_BIT, "floor": END_BIT, "mouth": END_BIT, "wall": SIDE_BIT,
                   "sector": BOTH_BITS}
NOSLIP_ITERATIONS = 5
"""Of MuJoCo's no-slip solver (``PlantConfig.friction_noslip``): a face's twist and a
pushed tip stop creeping at 5 (creep < 0.01 mm/s; 20 change nothing measurable)."""
FRICTIONLOSS_SOLREF = (0.001, 1.0)
FRICTIONLOSS_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
"""Stiff friction-loss constraints on a URDF arm's joints, as in the PUMA's MJCF: time
constant 2 physics steps, high impedance, so frictionloss sticks instead of creeping."""


class PlantError(CosmosError):
    """A bad plant configuration (a user can cause it)."""


@dataclass(frozen=True)
class PlantConfig:
    """What the simulated arm is: the arm, sensor, stiffnesses, friction, time step,
    noise, table."""

    robot: str | RobotDescription = DEFAULT_ROBOT
    """A built-in arm's name or the path of a TOML descriptor (``runtime.robots.get``), or
    a description itself."""
    sensor: Sensor = Sensor.FINGER
    k_sensor_N_m: float | None = None
    """Sensor stiffness k_s; None = the sensor's default (finger 5e4, wrist 2e5 N/m)."""
    k_env_N_m: float = TABLE_STIFFNESS_N_M
    """The table's stiffness (rigid surface; ``runtime.rules``, which the advice assumes)."""
    friction: bool = True
    """Joint friction (viscous damping + Coulomb frictionloss) on or off."""
    timestep_s: float = 0.5e-3
    noise_N: float = 0.0
    """Standard deviation of Gaussian noise on the force reading (torques: ×0.05 m)."""
    seed: int = 0
    table_gap_m: float | None = None
    """Distance from the tool tip at the home pose down to the table top; None = the
    arm's description's."""
    # Mismatches between the plant and what the controller believes (sweeps study them):
    stiffness_factor: float = 1.0
    """The true sensor stiffness is this × the rated k_s (the gains are designed for
    the rated one: ``Plant.k_effective_N_m`` stays nominal)."""
    payload_error_kg: float = 0.0
    """Mass added past the sensor that the model does not know (the reading is tared
    with it: the sensor is zeroed with the payload on)."""
    friction_factor: float = 1.0
    """Joint damping and Coulomb friction are this × the arm's (with ``friction`` on)."""
    deadband_fraction: float = 0.0
    """The actuators' torque dead band (the paper's section 9: up to 20 % on the PUMA),
    as a fraction of each joint's maximum torque: a joint delivers
    sign(Γ) max(|Γ| − d, 0), d = fraction × limit (a continuous dead zone). 0 = none."""
    torque_loop_gain: float = 0.0
    """Joint torque sensing (the paper's remedy): an analog loop per joint, gain K, on the
    delivered torque; statically it leaves d / (1 + K) of the dead band. 0 = no loop."""
    # What the tool touches and what it touches with (runtime.scenes, runtime.sensors):
    scene: str = scenes.DEFAULT_SCENE
    """A built-in scene's name or the path of a TOML scene file (``runtime.scenes.get``)."""
    scene_params: tuple[tuple[str, float], ...] = ()
    """A built-in scene's parameter values, (name, SI value) pairs; the rest default."""
    tool: str = DEFAULT_TOOL
    """The tool's end: round (the default), peg or face (``runtime.sensors.TOOL_ENDS``)."""
    friction_noslip: bool = False
    """MuJoCo's no-slip solver after the main one: contacts stick within their friction
    cone (static friction; a flat end's torsional friction). Off (today's plant): with the
    soft contact (solimp d = 0.01) friction below μN is a viscous drag (the finger slides
    at about F/58 N·s/m) and a condim-4 torsional row is 10⁴ times softer still (MuJoCo
    scales a friction row's softness by (μ_slide/μ_i)²)."""

    def __post_init__(self) -> None:
        if self.k_sensor_N_m is not None and not self.k_sensor_N_m > 0:
            raise PlantError(f"sensor stiffness must be > 0 N/m, got {self.k_sensor_N_m}")
        if not self.k_env_N_m > 0:
            raise PlantError(f"environment stiffness must be > 0 N/m, got {self.k_env_N_m}")
        if not 0 < self.timestep_s <= 0.01:
            raise PlantError(f"physics time step must be in (0, 10 ms], got {self.timestep_s}")
        if self.noise_N < 0:
            raise PlantError(f"noise must be >= 0 N, got {self.noise_N}")
        if self.table_gap_m is not None and not math.isfinite(self.table_gap_m):
            raise PlantError("table gap must be finite")
        for name in ("stiffness_factor", "friction_factor"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0 and (v > 0 or name == "friction_factor")):
                raise PlantError(f"{name.replace('_', ' ')} must be a finite number > 0"
                                 f"{' (or 0)' if name == 'friction_factor' else ''}, got {v}")
        if not math.isfinite(self.payload_error_kg):
            raise PlantError(f"payload error must be finite, got {self.payload_error_kg}")
        if not 0.0 <= self.deadband_fraction < 1.0:
            raise PlantError(
                f"dead band must be a fraction in [0, 1) of the maximum torque, "
                f"got {self.deadband_fraction}"
            )
        if not (math.isfinite(self.torque_loop_gain) and self.torque_loop_gain >= 0.0):
            raise PlantError(f"torque loop gain must be >= 0, got {self.torque_loop_gain}")
        tool_end(self.tool)  # ToolError: an unknown tool
        scenes.get(self.scene, dict(self.scene_params))  # SceneError: a bad scene or value


def _arm_spec(desc: RobotDescription) -> mujoco.MjSpec:
    """The bare arm: the MJCF as is, or the prepared URDF with a torque motor per joint
    (at the effort limit), the description's friction and armature, and collisions off
    (only the tool's tip touches the table)."""
    path = desc.model_path
    if not path.is_file():
        raise RobotError(f"robot {desc.name}: no model file {path}")
    if not desc.is_urdf:
        spec = mujoco.MjSpec.from_file(str(path))
    else:
        spec = mujoco.MjSpec.from_string(prepared_urdf_for(desc))
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 720
        for name, limit in zip(desc.joint_names, desc.torque_limit_Nm, strict=True):
            j = spec.joint(name)
            j.solref_friction = list(FRICTIONLOSS_SOLREF)
            j.solimp_friction = list(FRICTIONLOSS_SOLIMP)
            spec.add_actuator(
                name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE, ctrlrange=[-limit, limit],
            )
        for g in spec.geoms:
            g.contype, g.conaffinity = 0, 0
            g.rgba = [0.85, 0.85, 0.82, 1.0]
    for field_name, values in (("damping", desc.viscous_Nm_s_rad),
                               ("frictionloss", desc.coulomb_Nm),
                               ("armature", desc.armature_kg_m2)):
        for name, v in zip(desc.joint_names, values, strict=False):
            j = spec.joint(name)
            if field_name == "damping":  # MuJoCo 4: (linear, higher-order terms)
                j.damping = [float(v), *list(j.damping)[1:]]
            else:
                setattr(j, field_name, float(v))
    return spec


def _flange(spec: mujoco.MjSpec, frame: str) -> tuple[mujoco.MjsBody, list[float], list[float]]:
    """The body carrying the flange frame and the frame's pose in it (an MJCF site, or a
    URDF link kept as a body by fusestatic="false")."""
    site = spec.site(frame)
    if site is not None:
        return site.parent, list(site.pos), list(site.quat)
    body = spec.body(frame)
    if body is None:
        raise RobotError(f"the arm has no site or body '{frame}' for the flange")
    return body, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]


def _past_inertia(tool: ToolSpec, payload_kg: float) -> tuple[float, float, float, float]:
    """Mass (kg), COM (flange z, m) and principal inertia (Ixx = Iyy, Izz; kg m², about
    the COM) of everything past the sensor: its part, a flat end, an unknown payload (a
    point mass at the part's COM, as the tare assumes)."""
    ps, e = tool.past_sensor, tool.end_part
    if e is None:
        return ps.mass_kg + payload_kg, ps.com_z_m, ps.Ixx_kg_m2, ps.Izz_kg_m2
    mass = ps.mass_kg + e.mass_kg + payload_kg
    com = ((ps.mass_kg + payload_kg) * ps.com_z_m + e.mass_kg * e.com_z_m) / mass
    Ixx = (ps.Ixx_kg_m2 + (ps.mass_kg + payload_kg) * (ps.com_z_m - com) ** 2
           + e.Ixx_kg_m2 + e.mass_kg * (e.com_z_m - com) ** 2)
    return mass, com, Ixx, ps.Izz_kg_m2 + e.Izz_kg_m2


def _add_tool(spec: mujoco.MjSpec, tool: ToolSpec, wrist: bool, flange_frame: str,
              payload_kg: float = 0.0) -> None:
    """Sensor body on the flange, the part past the sensor, the tip site and sphere."""
    parent, pos, quat = _flange(spec, flange_frame)
    sb = tool.sensor_body
    sensor_body = parent.add_body(
        name="sensor_body",
        pos=pos,
        quat=quat,
        mass=sb.mass_kg,
        ipos=[0.0, 0.0, sb.com_z_m],
        inertia=[sb.Ixx_kg_m2, sb.Ixx_kg_m2, sb.Izz_kg_m2],
        explicitinertial=True,
    )
    sensor_body.add_geom(
        name="sensor_geom",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        fromto=[0.0, 0.0, sb.z0_m, 0.0, 0.0, sb.z1_m],
        size=[sb.radius_m, 0.0, 0.0],
        contype=0,
        conaffinity=0,
        density=0.0,
        rgba=[0.2, 0.4, 0.8, 1.0],
    )
    ps = tool.past_sensor
    z_s = tool.sensor_z_m
    mass, com_z, Ixx, Izz = _past_inertia(tool, payload_kg)
    past = sensor_body.add_body(
        name="tool",
        pos=[0.0, 0.0, z_s],
        mass=mass,
        ipos=[0.0, 0.0, com_z - z_s],
        inertia=[Ixx, Ixx, Izz],
        explicitinertial=True,
    )
    if wrist:
        # The sensor's spring: stiffness and damping are set by Plant (they depend on config).
        past.add_joint(
            name="sensor_slide",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0.0, 0.0, 1.0],
            limited=mujoco.mjtLimited.mjLIMITED_FALSE,
        )
    past.add_geom(
        name="tool_geom",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        fromto=[0.0, 0.0, ps.z0_m - z_s, 0.0, 0.0, ps.z1_m - z_s],
        size=[ps.radius_m, 0.0, 0.0],
        contype=0,
        conaffinity=0,
        density=0.0,
        rgba=[0.8, 0.6, 0.2, 1.0],
    )
    end = tool.end
    if not end.flat:  # the round tip: the sphere whose lowest point is the tip
        r = tool.tip_radius_m
        past.add_geom(
            name="tip",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            pos=[0.0, 0.0, tool.tip_z_m - z_s - r],
            size=[r, 0.0, 0.0],
            contype=BOTH_BITS,
            conaffinity=BOTH_BITS,
            condim=3,
            friction=[TABLE_FRICTION, ROUND_TORSION, ROLLING_FRICTION],
            density=0.0,
            solimp=[SOLIMP_D, SOLIMP_D, 0.001, 0.5, 2.0],
            rgba=[0.9, 0.2, 0.2, 1.0],
        )
    else:
        _add_flat_end(past, tool, z_s)
    past.add_site(name="tool_tip", pos=[0.0, 0.0, tool.tip_z_m - z_s], size=[0.004, 0.0, 0.0])
    for kind, name in ((mujoco.mjtSensor.mjSENS_FORCE, "sensor_force"),
                       (mujoco.mjtSensor.mjSENS_TORQUE, "sensor_torque")):
        spec.add_sensor(
            name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="tool_tip"
        )


def _add_flat_end(past: mujoco.MjsBody, tool: ToolSpec, z_s: float) -> None:
    """A peg's or a face's end on the part past the sensor (its frame is ``z_s`` along the
    flange axis): the solid cylinder (a peg's side collides, a face's disc is drawn) and
    the contact half-ellipsoid across its end, the lowest point at the tip
    (``runtime.sensors.ToolEnd``: one contact point on a flat surface)."""
    end, part = tool.end, tool.end_part
    assert part is not None
    c = end.dome_m
    side = end.name == "peg"  # a peg touches with its side in a hole; a face only by its end
    contact = {"condim": end.condim,
               "friction": [TABLE_FRICTION, TABLE_FRICTION * end.torsion_lever_m,
                            ROLLING_FRICTION],
               "solimp": [SOLIMP_D, SOLIMP_D, 0.001, 0.5, 2.0]}
    past.add_geom(
        name=f"{end.name}_side" if side else f"{end.name}_disc",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        fromto=[0.0, 0.0, part.z0_m - z_s, 0.0, 0.0, part.z1_m - c - z_s],
        size=[end.radius_m, 0.0, 0.0],
        density=0.0,
        rgba=[0.75, 0.75, 0.78, 1.0],
        **({"contype": SIDE_BIT, "conaffinity": SIDE_BIT, **contact} if side
           else {"contype": 0, "conaffinity": 0}),
    )
    past.add_geom(
        name="tip",
        type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
        pos=[0.0, 0.0, tool.tip_z_m - c - z_s],
        size=[end.radius_m, end.radius_m, c],
        density=0.0,
        rgba=[0.9, 0.2, 0.2, 1.0],
        contype=END_BIT,
        conaffinity=END_BIT,
        **contact,
    )


def _add_scene(spec: mujoco.MjSpec, scene: scenes.Scene, origin_m: np.ndarray,
               condim: int, torsion_lever_m: float) -> list[tuple[str, int]]:
    """The scene's bodies as world geoms, placed by ``origin_m`` (the scene frame's origin,
    base frame), then the floor and a leg under each body (drawn only), and a light.
    Returns the colliding geoms' names with the index of their body.

    Every scene geom has priority over the tool's, so a contact takes the body's friction
    and (set by ``Plant``) spring; its condim and torsional lever are the tool's."""
    out: list[tuple[str, int]] = []
    legs: list[tuple[str, float, float, float]] = []
    for i, body in enumerate(scene.bodies):
        torsion = ROUND_TORSION if torsion_lever_m == 0 else body.friction * torsion_lever_m
        contact = {
            "contype": BOTH_BITS, "conaffinity": BOTH_BITS, "condim": condim, "priority": 1,
            "friction": [body.friction, torsion, ROLLING_FRICTION],
            "solimp": [SOLIMP_D, SOLIMP_D, 0.001, 0.5, 2.0], "rgba": list(body.rgba),
        }
        pose, shape = body.pose, body.shape
        centre = [origin_m[0] + pose.position_m[0], origin_m[1] + pose.position_m[1],
                  origin_m[2] + pose.position_m[2]]
        quat = list(pose.quat)
        up = pose.axis_to_scene((0.0, 0.0, 1.0))
        if isinstance(shape, scenes.Box):
            half = shape.half_size_m
            if shape.slab:
                half = slab_half_size(half, (centre[0], centre[1]))
            spec.worldbody.add_geom(name=body.name, type=mujoco.mjtGeom.mjGEOM_BOX,
                                    size=list(half), pos=centre, quat=quat, **contact)
            out.append((body.name, i))
            if up[2] > 0.5:
                legs.append((body.name, centre[0], centre[1], centre[2] - half[2] / up[2]))
        elif isinstance(shape, scenes.Cylinder):
            spec.worldbody.add_geom(name=body.name, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                    size=[shape.radius_m, shape.half_length_m, 0.0],
                                    pos=centre, quat=quat, **contact)
            out.append((body.name, i))
            legs.append((body.name, centre[0], centre[1],
                         centre[2] - shape.radius_m * math.sqrt(max(0.0, 1.0 - up[2] ** 2))))
        elif isinstance(shape, scenes.Plane):
            spec.worldbody.add_geom(name=body.name, type=mujoco.mjtGeom.mjGEOM_PLANE,
                                    size=[*shape.half_size_m, 0.1], pos=centre, quat=quat,
                                    **contact)
            out.append((body.name, i))
        else:
            for k, piece in enumerate(holeblock.pieces(shape)):
                name = f"{body.name}_{k}"
                bits = HOLE_PIECE_BITS[piece.role]
                contact["contype"] = contact["conaffinity"] = bits
                if isinstance(piece, holeblock.BoxPiece):
                    c = pose.to_scene(piece.centre_m)
                    spec.worldbody.add_geom(
                        name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(piece.half_size_m),
                        pos=[origin_m[0] + c[0], origin_m[1] + c[1], origin_m[2] + c[2]],
                        quat=quat, **contact)
                else:  # vertices in the block's frame: the mesh geom sits at the block's pose
                    spec.add_mesh(name=name, uservert=[v for p in piece.vertices_m for v in p])
                    spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH,
                                            meshname=name, pos=centre, quat=quat, **contact)
                out.append((name, i))
            if up[2] > 0.5:
                legs.append((body.name, centre[0], centre[1],
                             centre[2] - shape.half_size_m[2] / up[2]))
    # Visual only: the floor and the legs (the arm cannot reach them with the tool).
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.1],
        contype=0, conaffinity=0, rgba=[0.25, 0.27, 0.3, 1.0],
    )
    for name, x, y, bottom in legs:
        if bottom > 0.01:
            spec.worldbody.add_geom(
                name=f"{name}_leg", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                fromto=[x, y, 0.0, x, y, bottom], size=[0.04, 0.0, 0.0],
                contype=0, conaffinity=0, rgba=[0.4, 0.33, 0.26, 1.0],
            )
    spec.worldbody.add_light(pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0], diffuse=[0.8, 0.8, 0.8])
    return out


def _body_stiffness(body: scenes.Body, config: PlantConfig) -> float:
    """A scene body's k_env (N/m): its own, else the plant's ``k_env_N_m``."""
    return config.k_env_N_m if body.stiffness_N_m is None else body.stiffness_N_m


def _geom_label(m: mujoco.MjModel, g: int) -> str:
    """A geom's name, or its place in its body (a URDF's collision geoms have none)."""
    name = m.geom(g).name
    if name:
        return f"geom '{name}'"
    b = int(m.geom_bodyid[g])
    k = g - int(m.body_geomadr[b])
    return f"geom {k} of link '{m.body(b).name}'"


class Plant:
    """The simulated arm. ``q``, ``qd`` are live views of the n arm joints."""

    def __init__(self, config: PlantConfig | None = None) -> None:
        self.config = config = PlantConfig() if config is None else config
        self.description: RobotDescription = get(config.robot)
        desc = self.description
        self.nv = NV = desc.n_joints
        self._q_home = np.array(desc.home_rad, dtype=float)
        self._no_flags = bytes(NV)  # NV False flags, as bytes
        gap = desc.table_gap_m if config.table_gap_m is None else config.table_gap_m
        self.table_gap_m: float = gap
        self.sensor: SensorSpec = sensor_spec(config.sensor, config.k_sensor_N_m, config.tool)
        wrist = config.sensor is Sensor.WRIST
        self.scene: scenes.Scene = scenes.get(config.scene, dict(config.scene_params))
        """What the tool can touch (scene frame: ``scene_origin_m`` + base axes)."""
        # The surface under the tool at home is the scene's first body: its stiffness is
        # the k_env the gains are designed for.
        k_env = _body_stiffness(self.scene.bodies[0], config)
        self.k_env_N_m: float = k_env
        k_s = self.sensor.k_sensor_N_m
        self.k_effective_N_m: float = series_stiffness_N_m(k_s, k_env)  # eq. 19
        """Rated: what the gains are designed for (``stiffness_factor`` changes the true one)."""
        k_s *= config.stiffness_factor
        self.k_true_N_m: float = series_stiffness_N_m(k_s, k_env)
        if self.sensor.tool.mass_past_kg + config.payload_error_kg <= 0:
            raise PlantError(f"payload error {config.payload_error_kg:g} kg leaves no mass "
                             "past the sensor")

        spec = _arm_spec(desc)
        spec.option.timestep = config.timestep_s
        # Elliptic friction cones: the normal force has its own constraint row, so the
        # direct-form solref maps exactly onto a normal stiffness (a pyramid spreads it
        # over 2(dim-1) edges with R scaled by 2 mu^2).
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        if config.friction_noslip:
            spec.option.noslip_iterations = NOSLIP_ITERATIONS
        _add_tool(spec, self.sensor.tool, wrist, desc.flange_frame, config.payload_error_kg)
        # The tip at home (sensor spring at rest) places the scene: compile once without it.
        # (Moving a world geom after compiling is not seen by the collision detector.)
        m0 = spec.compile()
        d0 = mujoco.MjData(m0)
        d0.qpos[:NV] = self._q_home
        mujoco.mj_kinematics(m0, d0)
        tip_home = d0.site_xpos[m0.site("tool_tip").id].copy()
        self.table_height_m: float = float(tip_home[2] - gap)
        """The scene frame's origin height: the surface under the tool at home (m)."""
        self.scene_origin_m: np.ndarray = np.array([tip_home[0], tip_home[1], tip_home[2] - gap])
        """The scene frame's origin, base frame (m): ``gap`` below the tool tip at home."""
        self.scene_origin_m.setflags(write=False)
        end = self.sensor.tool.end
        scene_geoms = _add_scene(spec, self.scene, self.scene_origin_m, end.condim,
                                 end.torsion_lever_m)
        self.model: mujoco.MjModel = spec.compile()
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        m, d = self.model, self.data

        if m.nu != NV or m.njnt < NV or any(
                m.joint(i).name != n for i, n in enumerate(desc.joint_names)):
            raise RobotError(f"robot {desc.name}: the model file's joints are not "
                             f"{desc.joint_names} (with one motor each)")
        if not config.friction:
            m.dof_damping[:NV] = 0.0
            m.dof_frictionloss[:NV] = 0.0
        elif config.friction_factor != 1.0:
            m.dof_damping[:NV] *= config.friction_factor
            m.dof_frictionloss[:NV] *= config.friction_factor

        self._tool_body = m.body("tool").id
        self._tip_site = m.site("tool_tip").id
        self._tip_geom = m.geom("tip").id
        self._tool_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == self._tool_body
                            and m.geom_contype[g]]
        self._scene_geoms = [m.geom(name).id for name, _ in scene_geoms]
        self._is_tool_geom = np.zeros(m.ngeom, dtype=bool)
        self._is_tool_geom[self._tool_geoms] = True
        self._is_scene_geom = np.zeros(m.ngeom, dtype=bool)
        self._is_scene_geom[self._scene_geoms] = True
        self.torque_limits_Nm: np.ndarray = m.actuator_ctrlrange[:, 1].copy()
        self.torque_limits_Nm.setflags(write=False)
        self._neg_limits = -self.torque_limits_Nm
        # Dead band: the half-width each joint does not deliver, after the torque loop.
        self._deadband = config.deadband_fraction > 0.0
        self.deadband_Nm: np.ndarray = (
            config.deadband_fraction / (1.0 + config.torque_loop_gain)
        ) * self.torque_limits_Nm
        self.deadband_Nm.setflags(write=False)
        self._db_abs = np.zeros(NV)
        self._db_sign = np.zeros(NV)

        # Contact spring (direct solref, see module docstring).
        A = float(m.body_invweight0[self._tool_body, 0])
        if wrist:
            m_contact = self.sensor.mass_past_kg
            slide = m.joint("sensor_slide").id
            m.jnt_stiffness[slide] = k_s
            m.dof_damping[m.jnt_dofadr[slide]] = (
                2.0 * SENSOR_DAMPING_RATIO * math.sqrt(k_s * self.sensor.mass_past_kg)
            )
        else:
            m_contact = self._effective_mass_home_kg()
        # Each scene body's spring: finger, its k_env in series with the sensor (the
        # massless sensor is in the contact); wrist, its k_env (the sensor is the slide).
        solrefs = []
        for body in self.scene.bodies:
            k_b = _body_stiffness(body, config)
            k_c = k_b if wrist else 1.0 / (1.0 / k_s + 1.0 / k_b)
            c_c = 2.0 * body.damping_ratio * math.sqrt(k_c * m_contact)
            solrefs.append(([-k_c * (1.0 - SOLIMP_D) * A, -c_c * (1.0 - SOLIMP_D) * A], k_c, c_c))
        for g, (_, i) in zip(self._scene_geoms, scene_geoms, strict=True):
            m.geom_solref[g] = solrefs[i][0]
        for g in self._tool_geoms:  # (the scene geoms' priority makes theirs the pair's)
            m.geom_solref[g] = solrefs[0][0]
        _, self.contact_stiffness_N_m, self.contact_damping_N_s_m = solrefs[0]
        """The first body's contact spring (N/m) and damping (N s/m)."""
        self._check_clear_of_the_arm()

        # Readings: views into MuJoCo's buffers (they live as long as data) and
        # preallocated arrays, so sensed_force() allocates nothing.
        fs, ts = m.sensor("sensor_force"), m.sensor("sensor_torque")
        assert ts.adr[0] == fs.adr[0] + 3, "force and torque readings must be adjacent"
        self._ft = d.sensordata[fs.adr[0]:fs.adr[0] + 6].reshape(2, 3)
        self._R_tip = d.site_xmat[self._tip_site].reshape(3, 3)
        self._R_tip_T = self._R_tip.T
        self._ctrl = d.ctrl
        self._q = d.qpos[:NV]
        self._qd = d.qvel[:NV]
        self._clipped = np.zeros(NV, dtype=bool)
        self._reading = np.zeros(6)
        self._reading23 = self._reading.reshape(2, 3)
        # Tare: the weight of the mass past the sensor, m g (gravity is along base z), and
        # its moment about the tip, (c_z R e_z) × m g with c_z the COM's offset from the tip.
        self._m_past, com_past_z, _, _ = _past_inertia(self.sensor.tool, config.payload_error_kg)
        if np.any(m.opt.gravity[:2]):
            raise PlantError("the plant assumes gravity along the base z axis")
        self._w_z = self._m_past * float(m.opt.gravity[2])
        self._w_c = self._w_z * (com_past_z - self.sensor.tool.tip_z_m)
        sen = self.sensor
        self._res = np.array([sen.resolution_N] * 3 + [sen.torque_resolution_Nm] * 3)
        self._inv_res = 1.0 / self._res
        # Saturation at the largest count within the range (readings stay multiples of
        # the resolution).
        self._range = np.floor(
            np.array([sen.range_N] * 3 + [sen.torque_range_Nm] * 3) / self._res
        ) * self._res
        self._neg_range = -self._range
        self._noise_sd = np.array([config.noise_N] * 3 + [config.noise_N * 0.05] * 3)
        self._noise = np.zeros(6)
        self._noisy = config.noise_N > 0.0
        self._rng = np.random.default_rng(config.seed)
        self._cf = np.zeros(6)
        self.reset()

    def _check_clear_of_the_arm(self) -> None:
        """SceneError if a geom of the arm, or one the tool touches with, touches a scene
        geom (drawn legs included, the floor not) at the home pose: the scene must stand in
        front of the arm, not in it, and the tool start in the air. (The tool's other
        geoms are drawn only: a wide tool over a steep slope may overlap it, as it does
        whenever it moves along a surface.) Distances by MuJoCo (meshes: convex hulls)."""
        m, d = self.model, self.data
        d.qpos[:] = m.qpos0
        d.qpos[:self.nv] = self._q_home
        mujoco.mj_kinematics(m, d)
        floor = m.geom("floor").id
        names = [b.name for b in self.scene.bodies]

        def of_scene(g: int) -> bool:  # a scene body's geom, or its drawn leg
            return m.geom_bodyid[g] == 0 and any(
                m.geom(g).name == n or m.geom(g).name.startswith(f"{n}_") for n in names)

        world = [g for g in range(m.ngeom) if g != floor and of_scene(g)]
        tool_bodies = (m.body("sensor_body").id, self._tool_body)
        # The arm's geoms: its root link's are fused into the world body when it is fixed
        # there (a URDF's base_link), so "not the scene's" rather than "not the world's".
        arm = [g for g in range(m.ngeom) if g != floor and not of_scene(g) and (
            m.geom_bodyid[g] not in tool_bodies or m.geom_contype[g])]
        fromto = np.zeros(6)
        for a in arm:
            for w in world:
                plane = m.geom_type[w] == mujoco.mjtGeom.mjGEOM_PLANE
                gap = float(np.linalg.norm(d.geom_xpos[a] - d.geom_xpos[w]))
                if not plane and gap > m.geom_rbound[a] + m.geom_rbound[w]:
                    continue  # the bounding spheres are apart
                dist = mujoco.mj_geomDistance(m, d, a, w, 0.01, fromto)
                if dist <= 0.0:
                    body = m.geom(w).name
                    for b in self.scene.bodies:  # the scene body the geom belongs to
                        if body == b.name or body.startswith(f"{b.name}_"):
                            body = b.name
                            break
                    depth = f"{-dist * 1e3:.1f} mm"
                    if m.geom_bodyid[a] in tool_bodies:
                        raise scenes.SceneError(
                            f"scene {self.scene.name}: the {self.sensor.tool.end.name} tool "
                            f"touches body '{body}' at home (its {_geom_label(m, a)} is "
                            f"{depth} into it): the tool must start in the air (a larger gap, "
                            "another parameter value or another tool)")
                    raise scenes.SceneError(
                        f"scene {self.scene.name}: body '{body}' is in the arm at home: robot "
                        f"{self.description.name}'s {_geom_label(m, a)} is {depth} into it; a "
                        "scene must stand clear of the arm (move the body, or choose another "
                        "home or gap)")

    def _effective_mass_home_kg(self) -> float:
        """1 / (uᵀ J A⁻¹ Jᵀ u) along base z at the tip, home pose (MuJoCo's own model)."""
        m, d = self.model, self.data
        d.qpos[:self.nv] = self._q_home
        mujoco.mj_forward(m, d)
        jp = np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, None, self._tip_site)
        x = np.zeros(m.nv)
        mujoco.mj_solveM(m, d, x.reshape(1, -1), jp[2].reshape(1, -1).copy())
        return float(1.0 / (jp[2] @ x))

    # -- state -------------------------------------------------------------------------

    @property
    def q(self) -> np.ndarray:
        return self._q  # a live view of data.qpos (made once: MjData never reallocates)

    @property
    def qd(self) -> np.ndarray:
        return self._qd

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def reset(self, q: np.ndarray | None = None) -> None:
        """At rest at q (home by default), zero torque, time 0; the wrist sensor's spring
        starts at its static deflection (no ringing)."""
        m, d = self.model, self.data
        # A copy first: q may be a view of data.qpos (plant.q), which mj_resetData zeroes.
        n = self.nv
        q0 = np.array(self._q_home if q is None else q, dtype=float)
        if q0.shape != (n,) or not np.all(np.isfinite(q0)):
            raise PlantError(f"reset needs {n} finite joint angles, got {q0!r}")
        mujoco.mj_resetData(m, d)
        d.qpos[:n] = q0
        if self.config.sensor is Sensor.WRIST:
            mujoco.mj_kinematics(m, d)
            slide = m.joint("sensor_slide")
            axis = d.xmat[self._tool_body].reshape(3, 3)[:, 2]
            d.qpos[slide.qposadr[0]] = self._m_past * float(m.opt.gravity @ axis) / float(
                m.jnt_stiffness[slide.id]
            )
        mujoco.mj_forward(m, d)
        self._rng = np.random.default_rng(self.config.seed)

    # -- the hot path ------------------------------------------------------------------

    def apply_torque(self, tau: np.ndarray) -> bool:
        """Set the joint torques (N m), clipped to the limits; True if any was clipped.
        With a dead band (``PlantConfig.deadband_fraction``) each joint delivers
        sign(Γ) max(|Γ| − d, 0) of the clipped torque (``data.ctrl`` holds that)."""
        ctrl = self._ctrl
        np.maximum(tau, self._neg_limits, out=ctrl)  # (faster than np.clip on 6 numbers)
        np.minimum(ctrl, self.torque_limits_Nm, out=ctrl)
        np.not_equal(ctrl, tau, out=self._clipped)
        if self._deadband:  # delivered: sign(Γ) max(|Γ| − d, 0)
            np.sign(ctrl, out=self._db_sign)
            np.abs(ctrl, out=self._db_abs)
            self._db_abs -= self.deadband_Nm
            np.maximum(self._db_abs, 0.0, out=self._db_abs)
            np.multiply(self._db_sign, self._db_abs, out=ctrl)
        return self._clipped.tobytes() != self._no_flags  # any(), without a reduction

    def step(self, n: int = 1) -> None:
        """Advance n physics steps."""
        mujoco.mj_step(self.model, self.data, nstep=n)

    def sensed_force(self) -> np.ndarray:
        """The sensor's reading (6,), base frame, force by the tool on the environment,
        torques about the tool tip; tared (the weight of the mass past the sensor is
        removed, its inertial force is not); seeded noise, saturation, quantisation.
        Returns a buffer that the next call overwrites (copy it to keep it)."""
        R = self._R_tip
        out = self._reading
        # MuJoCo gives F_p, the force the sensor exerts on the part past it (site frame;
        # torque about the site = the tip). Newton on that part: F_p + F_env + m g = m a.
        # The tared reading F_p + m g is then -F_env + m a: the force the tool exerts on
        # the environment plus the inertia of the mass past the sensor; 0 at rest in air.
        # rows: (R F_p)ᵀ, (R τ_p)ᵀ (np.dot: the same BLAS product as matmul, less overhead)
        np.dot(self._ft, self._R_tip_T, out=self._reading23)
        out[2] += self._w_z
        out[3] += self._w_c * R[1, 2]
        out[4] -= self._w_c * R[0, 2]
        if self._noisy:
            self._rng.standard_normal(out=self._noise)
            self._noise *= self._noise_sd
            out += self._noise
        np.maximum(out, self._neg_range, out=out)
        np.minimum(out, self._range, out=out)
        out *= self._inv_res
        np.rint(out, out=out)
        out *= self._res
        return out

    def push(self, force_N: np.ndarray | tuple[float, float, float]) -> None:
        """An external force (3,) N, base frame, on the tool past the sensor (at its COM),
        held until changed (zeros remove it): a hand pushing the tool, for tests. The
        sensor reads it (as the force the tool exerts on the hand, −force)."""
        self.data.xfrc_applied[self._tool_body, :3] = np.asarray(force_N, dtype=float)

    # -- ground truth ------------------------------------------------------------------

    def contact_force(self) -> np.ndarray:
        """The contact wrench the tool exerts on the scene (6,), base frame, torques about
        the tool tip; zeros out of contact. Exact (no tare, noise or quantisation)."""
        m, d = self.model, self.data
        out = np.zeros(6)
        f6 = self._cf
        tip = d.site_xpos[self._tip_site]
        tool, scene = self._is_tool_geom, self._is_scene_geom
        for i in range(d.ncon):
            c = d.contact[i]
            if tool[c.geom1] and scene[c.geom2]:
                sign = 1.0  # force of geom1 (tool) on geom2 (the scene) along frame
            elif tool[c.geom2] and scene[c.geom1]:
                sign = -1.0
            else:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            frame = c.frame.reshape(3, 3)
            F = sign * (frame.T @ f6[:3])
            out[:3] += F
            out[3:] += np.cross(c.pos - tip, F) + sign * (frame.T @ f6[3:])
        return out

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The tool tip's true position (3,) and orientation (3, 3), base frame."""
        d = self.data
        return (
            d.site_xpos[self._tip_site].copy(),
            d.site_xmat[self._tip_site].reshape(3, 3).copy(),
        )

    # -- video -------------------------------------------------------------------------

    def camera(self) -> mujoco.MjvCamera:
        """A free camera framed on the tool and the surface, from the front-left and a
        little above, near enough that the tool fills the picture's middle and the arm's
        last links show (the video's and the viewer's opening view)."""
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        tip = self.data.site_xpos[self._tip_site]
        cam.lookat[:] = [tip[0], tip[1], self.table_height_m + 0.12]
        cam.distance = 1.0
        cam.azimuth = 135.0
        cam.elevation = -22.0
        return cam

    def renderer(self, width: int = 640, height: int = 480) -> mujoco.Renderer:
        """An offscreen renderer for this plant (needs an OpenGL backend: MUJOCO_GL=egl
        or osmesa on a headless machine)."""
        return mujoco.Renderer(self.model, height=height, width=width)

    def render(
        self, renderer: mujoco.Renderer, camera: mujoco.MjvCamera | None = None
    ) -> np.ndarray:
        """One RGB frame (height, width, 3) of the current state."""
        renderer.update_scene(self.data, camera=self.camera() if camera is None else camera)
        return renderer.render()


class SimulatedPlant:
    """The simulated arm as the loop drives it: the plant boundary's first implementation
    (``runtime.loop.boundary.PlantBoundary``) at the servo rate ``servo_rate_hz``.

    ``read`` is the sensor's reading (``Plant.sensed_force``), ``write`` sets the motors'
    torques (``Plant.apply_torque``), ``advance`` steps the physics ``n_sub`` times, one
    servo period (a whole number of physics steps: ``runtime.rates``' rule). What the
    controller may know of the arm comes from here too, as MuJoCo has it: the joints'
    friction, the contact's springs (the exact ones: the gains and watchdogs designed on
    the simulator's truth, which a driver replaces with declared models)."""

    read: Callable[[], np.ndarray]
    write: Callable[[np.ndarray], bool]

    def __init__(self, plant: Plant, servo_rate_hz: float) -> None:
        self.plant = plant
        m = plant.model
        self.servo_period_s = 1.0 / servo_rate_hz
        self.n_sub = round(self.servo_period_s / float(m.opt.timestep))
        """Physics steps per servo period (whole: ``runtime.rates``)."""
        # The plant's own methods: no call between the loop and MuJoCo's buffers.
        self.read = plant.sensed_force
        self.write = plant.apply_torque
        self.q = plant.q
        self.qd = plant.qd
        self.robot: RobotDescription = plant.description
        self.sensor: SensorSpec = plant.sensor
        self.sensor_noise_N = float(plant.config.noise_N)
        self.torque_limits_Nm = plant.torque_limits_Nm
        self.contact = ContactSprings(
            k_sensor_N_m=float(plant.sensor.k_sensor_N_m),
            k_env_N_m=float(plant.k_env_N_m),
            k_effective_N_m=float(plant.k_effective_N_m),
            k_tangential_N_m=float(plant.contact_stiffness_N_m),
        )
        n = plant.nv
        self.joint_friction = (np.array(m.dof_frictionloss[:n], dtype=float),
                               np.array(m.dof_damping[:n], dtype=float))
        """(Coulomb N·m, viscous N·m·s/rad) per joint: MuJoCo's, after the plant's
        ``friction`` and ``friction_factor``."""
        self._model, self._data = m, plant.data

    @property
    def time_s(self) -> float:
        return self.plant.time_s

    latency_periods = 0
    """The torque acts over the period that follows the reading."""

    @property
    def reading_lag_s(self) -> float:
        """The reading refers to the state one physics step before (``Plant.sensed_force``)."""
        return float(self._model.opt.timestep)

    def begin(self) -> bool:
        """Nothing to start: the simulated arm stands still between runs."""
        return False

    def end(self) -> None:
        """Nothing to end."""

    def advance(self) -> None:
        """One servo period of physics with the written torque held."""
        mujoco.mj_step(self._model, self._data, nstep=self.n_sub)

    def reset(self, q: np.ndarray | None = None) -> None:
        self.plant.reset(q)
