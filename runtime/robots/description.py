"""``RobotDescription``: one arm's numbers, pure data (no pinocchio, no mujoco).

Conventions: joint angles in rad (``*_rad``), torques in N·m, the base frame on the
floor with z up; the home pose points the tool straight down over the table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path

from runtime.errors import CosmosError

PACKAGE_PREFIX = "package://"
ERD_PACKAGE = "example-robot-data"


class RobotError(CosmosError):
    """A robot that cannot be used: unknown name, or a bad descriptor (names the file
    and the key)."""


@dataclass(frozen=True)
class LinkInertia:
    """A link's inertia in its body frame: mass (kg), COM (m), principal moments about
    the COM along the body axes (kg m²)."""

    body: str
    mass_kg: float
    com_m: tuple[float, float, float]
    diag_inertia_kg_m2: tuple[float, float, float]


@dataclass(frozen=True)
class ToolMount:
    """How the tool sits on a URDF arm's flange link when the link's z is not the tool
    axis: ``runtime.robots.urdf`` adds a massless link ``name`` on ``flange_link`` at
    this pose (a fixed joint's origin: translation ``xyz_m`` in the flange link's frame,
    then the fixed-axis roll-pitch-yaw ``rpy_rad``, R = Rz(y) Ry(p) Rx(r)); its z axis is
    the tool axis. Both simulators read it."""

    name: str
    flange_link: str
    xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)


SHAPES = ("meshes", "capsules")
"""What a URDF arm's plant draws (and could collide): ``meshes``, the URDF's collision
geometry (a mesh MuJoCo cannot read converted to STL by a mesh library,
``runtime.robots.urdf``); ``capsules``, a capsule between each link's frame and each of
its child joints' frames instead."""
CAPSULE_RADIUS_M = 0.035
"""The capsules' radius (``shapes = "capsules"``) unless the descriptor gives one."""


@dataclass(frozen=True)
class RobotDescription:
    """One arm: its model file and every number the rest of the system needs.

    Tuples have one entry per actuated joint (``n_joints``), in the model's order.
    """

    name: str
    title: str
    """A human name (``PUMA 560``)."""
    source: str
    """Where the model and its numbers come from (for ``cosmos robots`` and the docs)."""
    model_file: str
    """Path of the model file (MJCF ``.xml`` or URDF ``.urdf``): absolute, or
    ``package://example-robot-data/robots/...`` (the installed example-robot-data), or
    relative to the ``runtime.models`` package."""
    flange_frame: str
    """The frame (MJCF site or URDF link) where the tool and sensor mount; its z axis
    is the tool axis (with a ``tool_mount``, the link that mount adds)."""
    joint_names: tuple[str, ...]
    lower_rad: tuple[float, ...]
    upper_rad: tuple[float, ...]
    velocity_limit_rad_s: tuple[float, ...]
    torque_limit_Nm: tuple[float, ...]
    home_rad: tuple[float, ...]
    """The home pose: the tool points straight down over the table."""
    viscous_Nm_s_rad: tuple[float, ...] = ()
    """Joint-side viscous friction; () = the model file's own."""
    coulomb_Nm: tuple[float, ...] = ()
    """Joint-side Coulomb friction (symmetric); () = the model file's own."""
    armature_kg_m2: tuple[float, ...] = ()
    """Joint-side rotor inertia (G² Jm); () = the model file's own."""
    table_gap_m: float = 0.010
    """Tool tip to the table top at the home pose."""
    characteristic_length_m: float = 0.4318
    """Scales rotational rows so Λ's regularisation and σ_min are in metres."""
    effective_mass_home_kg: dict[str, float] = field(default_factory=dict)
    """1/(uᵀΛ⁻¹u) along base z at the tool tip at home, per sensor tool (``finger``,
    ``wrist``): the mass the force loop sees (kg), for the checker's stability advice.
    Derived from the model; a test checks them against it."""
    damper_mass_home_kg: dict[str, float] = field(default_factory=dict)
    """uᵀΛu along base z at the tool tip at home, per sensor tool: the mass eq. 22
    multiplies k_v by (m_z ≥ m_eff; the sampled damper's factor is m_z/m_eff), for the
    checker's advice on user force gains. Derived from the model; a test checks them."""
    friction_at_tool_N: float = 0.0
    """The Coulomb friction band seen at the tool along base z at home (N): what the
    force loop must beat, Σ_i |(J̄ᵀ)_zi| τc_i with J̄ᵀ = Λ J A⁻¹ (= J⁻ᵀ for six joints),
    finger tool. Derived; a test checks it."""
    notes: tuple[str, ...] = ()
    """What the description dropped or assumed (meshes, gripper, friction sources)."""
    removed_links: tuple[str, ...] = ()
    """URDF links removed with their subtrees before either simulator reads the file
    (the gripper: the paper's tool and sensor mount at the flange)."""
    model_inertias: tuple[LinkInertia, ...] = ()
    """The model error the plant carries: inertias the controller's model uses
    instead of the model file's (the plant keeps the file's)."""
    tool_mount: ToolMount | None = None
    """A URDF arm whose flange link's z is not the tool axis: the link the URDF
    preparation adds (``flange_frame`` is its name)."""
    shapes: str = "meshes"
    """What a URDF arm's plant draws: one of ``SHAPES``."""
    capsule_radius_m: float = CAPSULE_RADIUS_M
    """The capsules' radius with ``shapes = "capsules"``."""

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        for name in ("lower_rad", "upper_rad", "velocity_limit_rad_s", "torque_limit_Nm",
                     "home_rad"):
            if len(getattr(self, name)) != n:
                raise RobotError(f"robot {self.name}: {name} needs {n} values")
        for name in ("viscous_Nm_s_rad", "coulomb_Nm", "armature_kg_m2"):
            v = getattr(self, name)
            if v and len(v) != n:
                raise RobotError(f"robot {self.name}: {name} needs {n} values (or none)")
        if self.shapes not in SHAPES:
            raise RobotError(f"robot {self.name}: shapes must be one of {', '.join(SHAPES)}")
        if self.tool_mount is not None and self.tool_mount.name != self.flange_frame:
            raise RobotError(f"robot {self.name}: the tool mount's link is the flange frame")

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def lower_deg(self) -> tuple[float, ...]:
        return tuple(math.degrees(v) for v in self.lower_rad)

    @property
    def upper_deg(self) -> tuple[float, ...]:
        return tuple(math.degrees(v) for v in self.upper_rad)

    @property
    def home_deg(self) -> tuple[float, ...]:
        return tuple(math.degrees(v) for v in self.home_rad)

    @property
    def model_path(self) -> Path:
        """The model file on this machine (``package://`` resolved)."""
        return resolve_model_file(self.model_file)

    @property
    def is_urdf(self) -> bool:
        return self.model_file.lower().endswith(".urdf")


@cache
def example_robot_data_share() -> Path:
    """The installed example-robot-data's share folder (``.../share/example-robot-data``,
    which holds ``robots/``), found through the package's metadata, else site-packages."""
    import importlib.metadata
    import sysconfig

    rel = "cmeel.prefix/share/example-robot-data"
    try:
        p = Path(str(importlib.metadata.distribution(ERD_PACKAGE).locate_file(rel)))
        if p.is_dir():
            return p
    except importlib.metadata.PackageNotFoundError:
        pass
    for key in ("purelib", "platlib"):
        p = Path(sysconfig.get_paths()[key]) / rel
        if p.is_dir():
            return p
    raise RobotError(f"the {ERD_PACKAGE} package is not installed (pip install {ERD_PACKAGE})")


def resolve_model_file(model_file: str) -> Path:
    """A model file's path: ``package://example-robot-data/...`` in the installed
    package, an absolute path as is, else relative to ``runtime.models``."""
    if model_file.startswith(PACKAGE_PREFIX):
        pkg, _, rest = model_file[len(PACKAGE_PREFIX):].partition("/")
        if pkg != ERD_PACKAGE:
            raise RobotError(f"{model_file}: only package://{ERD_PACKAGE}/ is known")
        return example_robot_data_share() / rest
    p = Path(model_file)
    if p.is_absolute():
        return p
    return Path(str(resources.files("runtime") / "models" / model_file))


def deg(*v: float) -> tuple[float, ...]:
    """Degrees to a tuple of radians."""
    return tuple(math.radians(x) for x in v)


