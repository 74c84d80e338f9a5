"""Robot descriptions: the one place that knows an arm's numbers.

A ``RobotDescription`` is pure data (no pinocchio, no mujoco): the compiler's checks
read the joint count, limits and home pose from it without loading a simulator, and
``runtime.model`` (Pinocchio) and ``runtime.plant`` (MuJoCo) build the controller's
model and the simulated arm from its model file.

Built-in arms are registered in ``BUILTIN`` (the PUMA 560 of the paper is the
default). ``get(name_or_path)`` returns one by name, or loads a user's TOML
descriptor (``--robot path/to/arm.toml``).

Conventions: joint angles in rad (``*_rad``), torques in N·m, the base frame on the
floor with z up; the home pose points the tool straight down over the table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from runtime.errors import CosmosError

DEFAULT_ROBOT = "puma560"


class RobotError(CosmosError):
    """A robot that cannot be used: unknown name, or a bad descriptor (names the file
    and the key)."""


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
    """Path of the model file (MJCF ``.xml`` or URDF ``.urdf``); a relative path is
    relative to the ``runtime.models`` package."""
    flange_frame: str
    """The frame (MJCF site or URDF link) where the tool and sensor mount; its z axis
    is the tool axis."""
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
    friction_at_tool_N: float = 0.0
    """The Coulomb friction band seen at the tool along base z at home (N): what the
    force loop must beat. Derived; a test checks it."""
    notes: tuple[str, ...] = ()
    """What the description dropped or assumed (meshes, gripper, friction sources)."""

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
        p = Path(self.model_file)
        if p.is_absolute():
            return p
        return Path(str(resources.files("runtime") / "models" / self.model_file))


def _deg(*v: float) -> tuple[float, ...]:
    return tuple(math.radians(x) for x in v)


PUMA560 = RobotDescription(
    name="puma560",
    title="PUMA 560",
    source=("runtime/models/puma560.xml: Corke's standard DH kinematics with the "
            "Armstrong-Khatib-Burdick 1986 dynamics (puma560.md)"),
    model_file="puma560.xml",
    flange_frame="flange",
    joint_names=("j1", "j2", "j3", "j4", "j5", "j6"),
    # the MATLAB model's limits (puma560.md; also in the MJCF)
    lower_rad=_deg(-160.0, -45.0, -225.0, -110.0, -100.0, -266.0),
    upper_rad=_deg(160.0, 225.0, 45.0, 170.0, 100.0, 266.0),
    velocity_limit_rad_s=(10.0,) * 6,
    torque_limit_Nm=(97.6, 186.4, 89.4, 24.2, 20.1, 21.3),
    # q3 = 180° in the brief is outside joint 3's range (−225°..45°); −180° is the same pose
    home_rad=_deg(0.0, 45.0, -180.0, 0.0, -45.0, 0.0),
    table_gap_m=0.010,
    characteristic_length_m=0.4318,
    effective_mass_home_kg={"finger": 7.0295, "wrist": 9.6713},
    friction_at_tool_N=20.0,
    notes=(
        "MuJoCo rejects two published inertias; the plant changes link 3 to "
        "(0.0685, 0.0835, 0.0150) and link 1 to m = 1e-3 kg, Ixx = Izz = 0.18; the "
        "controller's model keeps the published values (docs/model.md)",
        "Coulomb friction is symmetric: the mean of |Tc+| and |Tc-|",
    ),
)

BUILTIN: dict[str, RobotDescription] = {PUMA560.name: PUMA560}
"""The built-in arms by name."""


def names() -> tuple[str, ...]:
    """The built-in arms' names, the default first."""
    return tuple(BUILTIN)


def get(name_or_path: str | None = None) -> RobotDescription:
    """A built-in arm by name (None: the default), or a user's TOML descriptor by path.
    Raises ``RobotError`` for an unknown name or a bad descriptor."""
    if name_or_path is None:
        return BUILTIN[DEFAULT_ROBOT]
    if name_or_path in BUILTIN:
        return BUILTIN[name_or_path]
    if name_or_path.endswith(".toml") or "/" in name_or_path:
        raise RobotError(f"{name_or_path}: robot descriptor files are not supported yet")
    import difflib

    close = difflib.get_close_matches(name_or_path, list(BUILTIN), n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    raise RobotError(f"unknown robot '{name_or_path}'{hint}; choose one of "
                     f"{', '.join(BUILTIN)} or give a .toml descriptor")
