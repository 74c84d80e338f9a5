"""A user's own arm: a short TOML descriptor (``--robot path/to/arm.toml``).

    model = "arm.urdf"                 # the URDF, relative to this file (or absolute, or
                                       # package://example-robot-data/robots/...)
    flange = "tool0"                   # the link where the tool and sensor mount
    home_deg = [0, -30, 0, 60, 0, 60]  # the tool straight down over the table
    # optional (one value per joint; defaults from the URDF where it has them):
    title = "My arm"
    lower_deg = [...]                  # joint limits
    upper_deg = [...]
    torque_Nm = [...]                  # actuator limits (the URDF's effort)
    velocity_rad_s = [...]
    viscous = [...]                    # N·m·s/rad   (default: the URDF's damping)
    coulomb = [...]                    # N·m         (default: the URDF's friction)
    armature = [...]                   # kg m²       (default: none)
    table_gap = 0.010                  # m, tool tip to the table at home
    characteristic_length = 0.4        # m, scales the rotational rows of J
    remove_links = ["hand"]            # links removed with their subtrees (a gripper)
    tool_xyz_m = [0, 0, 0]             # where the tool mounts in the flange link's frame
    tool_rpy_deg = [0, 90, 0]          # and how it is turned (URDF roll-pitch-yaw): the
                                       # flange's x is the tool axis here
    shapes = "meshes"                  # or "capsules": what the plant draws (below)
    capsule_radius = 0.035             # m, with shapes = "capsules"
    notes = ["what was assumed"]

Read with ``tomllib`` and ``xml.etree`` (every key, the URDF, its collision meshes);
then the arm is built once in both simulators, in a process of its own
(``runtime.robots.built``, ``runtime.arm_build``): what the run would refuse about
it is refused here, and its mass at the tool, its damper mass and
its friction at the tool are computed, the advisor's and the gains' inputs as for a
built-in arm. That result is cached under the hash of the descriptor, the URDF and its
meshes (``runtime.robots.cache``), so a descriptor seen before loads without a
simulator. Every mistake is a ``RobotError`` that names the file and the key.
"""

from __future__ import annotations

import difflib
import math
from pathlib import Path

from runtime.robots.built import Bad
from runtime.robots.description import (
    CAPSULE_RADIUS_M,
    PACKAGE_PREFIX,
    SHAPES,
    RobotDescription,
    RobotError,
    ToolMount,
)
from runtime.robots.urdf import (
    CONTINUOUS_LIMIT_RAD,
    CONVERTIBLE_MESH_SUFFIXES,
    collision_meshes,
    link_names,
    read_urdf,
    remove_subtrees,
    urdf_joints,
)
from runtime.toml_file import read_toml

MIN_JOINTS = 6
"""The operational point has 6 coordinates: fewer joints cannot hold a 6-D task."""
DEFAULT_VELOCITY_RAD_S = 10.0
"""A joint's velocity limit when neither the URDF nor the descriptor gives one (the
PUMA's)."""

_REQUIRED = ("model", "flange", "home_deg")
_PER_JOINT = ("lower_deg", "upper_deg", "torque_Nm", "velocity_rad_s", "viscous", "coulomb",
              "armature")
_OPTIONAL = (*_PER_JOINT, "title", "table_gap", "characteristic_length", "remove_links",
             "tool_xyz_m", "tool_rpy_deg", "shapes", "capsule_radius", "notes")
KEYS = (*_REQUIRED, *_OPTIONAL)


def _hint(word: str, choices: list[str] | tuple[str, ...]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def load(path_text: str) -> RobotDescription:
    """The ``RobotDescription`` of a TOML descriptor, built and with its numbers
    (``runtime.robots.built``). RobotError names the file and the key of any mistake."""
    from runtime.robots.built import completed

    return completed(*read(path_text))


def read(path_text: str) -> tuple[RobotDescription, Path, list[Path], Bad]:
    """What the descriptor says, checked without a simulator: (the description without
    its derived numbers, the descriptor file, the collision mesh files, the descriptor's
    located error ``bad(key, why)``)."""
    path = Path(path_text).expanduser()
    if not path.is_file():
        raise RobotError(f"{path_text}: no such robot descriptor file")
    data = read_toml(path, RobotError)
    where = str(path_text)

    def bad(key: str, why: str) -> RobotError:
        return RobotError(f"{where}: key '{key}': {why}")

    for key in data:
        if key not in KEYS:
            raise RobotError(f"{where}: unknown key '{key}'{_hint(key, KEYS)}; the keys are "
                             f"{', '.join(KEYS)}")
    for key in _REQUIRED:
        if key not in data:
            raise RobotError(f"{where}: missing key '{key}' (required: {', '.join(_REQUIRED)})")

    model = data["model"]
    if not isinstance(model, str) or not model:
        raise bad("model", "a path to the arm's URDF file is needed")
    if model.startswith(PACKAGE_PREFIX):
        model_file = model
        from runtime.robots.description import resolve_model_file

        model_path = resolve_model_file(model)
    else:
        model_path = Path(model).expanduser()
        if not model_path.is_absolute():
            model_path = (path.parent / model_path).resolve()
        model_file = str(model_path)
    if not model_path.is_file():
        raise bad("model", f"no such file {model_path}")
    if model_path.suffix.lower() != ".urdf":
        raise bad("model", f"{model_path.name}: a descriptor takes a URDF (.urdf) model")
    try:
        root = read_urdf(model_path)
        urdf_joints(root)  # one root link, a tree
    except RobotError as e:
        raise bad("model", str(e)) from None

    remove = data.get("remove_links", [])
    if not isinstance(remove, list) or not all(isinstance(x, str) for x in remove):
        raise bad("remove_links", "a list of link names is needed")
    links = link_names(root)
    for lk in remove:
        if lk not in links:
            raise bad("remove_links", f"no link '{lk}' in {model_path.name}{_hint(lk, links)}")
    remove_subtrees(root, tuple(remove))
    links = link_names(root)

    flange = data["flange"]
    if not isinstance(flange, str) or flange not in links:
        raise bad("flange", f"no link '{flange}' in {model_path.name}{_hint(str(flange), links)}"
                  f"; its links: {', '.join(links)}")

    def triple(key: str, unit: str) -> tuple[float, float, float]:
        v = data.get(key, [0, 0, 0])
        if (not isinstance(v, list) or len(v) != 3
                or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
                or not all(math.isfinite(x) for x in v)):
            raise bad(key, f"3 finite numbers ({unit}) are needed, got {v!r}")
        return (float(v[0]), float(v[1]), float(v[2]))

    tool_xyz = triple("tool_xyz_m", "m: x y z in the flange link's frame")
    tool_rpy = triple("tool_rpy_deg", "deg: roll pitch yaw about the flange link's x y z")
    mount = None
    flange_frame = flange
    # A flange link named like a joint is ambiguous to Pinocchio's frame lookup: mount
    # the tool on a link of its own then too.
    shares_a_name = flange in {j.get("name") for j in root.findall("joint")}
    if any(tool_xyz) or any(tool_rpy) or shares_a_name:
        flange_frame = f"{flange}_tool"
        while flange_frame in links:
            flange_frame += "_"
        mount = ToolMount(flange_frame, flange, tool_xyz,
                          (math.radians(tool_rpy[0]), math.radians(tool_rpy[1]),
                           math.radians(tool_rpy[2])))

    shapes = data.get("shapes", "meshes")
    if shapes not in SHAPES:
        raise bad("shapes", f"one of {', '.join(repr(x) for x in SHAPES)} is needed, got "
                            f"{shapes!r}{_hint(str(shapes), SHAPES)}")
    meshes = collision_meshes(root, model_path.parent) if shapes == "meshes" else []
    converted = []
    for m in meshes:
        if not m.path.is_file():
            raise bad("model", f"the collision mesh of link '{m.link}' ({m.filename}) is "
                               f"not there: {m.path}")
        if not m.mujoco_reads:
            if m.path.suffix.lower() not in CONVERTIBLE_MESH_SUFFIXES:
                raise bad("shapes", f"link '{m.link}': MuJoCo cannot read {m.path.name} "
                                    "and no converter is known for it; give "
                                    'shapes = "capsules" (drawn between the joint frames)')
            converted.append(m)

    joints = urdf_joints(root)
    n = len(joints)
    for k, j in enumerate(joints):
        if j.type == "prismatic":
            raise bad("remove_links", f"joint {k + 1} ({j.name}) is prismatic: a descriptor "
                                      "takes revolute joints (angles in degrees); if it is a "
                                      f"gripper's, remove its link '{j.child}'")
    if n < MIN_JOINTS:
        raise bad("model", f"the arm has {n} movable joints; a 6-D task needs at least "
                           f"{MIN_JOINTS} (its joints: {', '.join(j.name for j in joints)})")

    def per_joint(key: str, default: list[float] | None, unit: str) -> list[float] | None:
        if key not in data:
            return default
        v = data[key]
        if (not isinstance(v, list) or len(v) != n
                or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)):
            raise bad(key, f"{n} numbers ({unit}) are needed, one per joint "
                           f"({', '.join(j.name for j in joints)})")
        if not all(math.isfinite(x) for x in v):
            raise bad(key, "the values must be finite")
        return [float(x) for x in v]

    def limit(value: float, fallback: float) -> float:
        return value if math.isfinite(value) else fallback

    lower = per_joint("lower_deg", [math.degrees(limit(j.lower, -CONTINUOUS_LIMIT_RAD))
                                    for j in joints], "deg")
    upper = per_joint("upper_deg", [math.degrees(limit(j.upper, CONTINUOUS_LIMIT_RAD))
                                    for j in joints], "deg")
    torque = per_joint("torque_Nm", [j.effort for j in joints], "N·m")
    velocity = per_joint("velocity_rad_s", [j.velocity for j in joints], "rad/s")
    home = per_joint("home_deg", None, "deg")
    assert lower is not None and upper is not None and torque is not None
    assert velocity is not None and home is not None
    for k, j in enumerate(joints):
        if not math.isfinite(torque[k]) or torque[k] <= 0:
            raise bad("torque_Nm", f"joint {k + 1} ({j.name}) has no effort limit in the URDF: "
                                   "give the actuator limits")
        if not lower[k] < upper[k]:
            raise bad("lower_deg", f"joint {k + 1} ({j.name}): lower {lower[k]:g}° is not "
                                   f"below upper {upper[k]:g}°")
        if not lower[k] <= home[k] <= upper[k]:
            raise bad("home_deg", f"joint {k + 1} ({j.name}) at {home[k]:g}° is outside its "
                                  f"limits {lower[k]:g}°..{upper[k]:g}°")
        if not math.isfinite(velocity[k]):
            velocity[k] = DEFAULT_VELOCITY_RAD_S
    viscous = per_joint("viscous", None, "N·m·s/rad")
    coulomb = per_joint("coulomb", None, "N·m")
    armature = per_joint("armature", None, "kg m²")
    for key, vals in (("viscous", viscous), ("coulomb", coulomb), ("armature", armature),
                      ("torque_Nm", torque)):
        if vals is not None and any(x < 0 for x in vals):
            raise bad(key, "the values must be >= 0")

    def positive(key: str, default: float) -> float:
        v = data.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not (
                math.isfinite(v) and v > 0):
            raise bad(key, f"a positive number (m) is needed, got {v!r}")
        return float(v)

    title = data.get("title", path.stem)
    notes = data.get("notes", [])
    if not isinstance(title, str):
        raise bad("title", "a string is needed")
    if not isinstance(notes, list) or not all(isinstance(x, str) for x in notes):
        raise bad("notes", "a list of strings is needed")
    own_friction = viscous is None and any(j.damping for j in joints)
    auto_notes = [f"joint names and unset limits from {model_path.name}"]
    if own_friction or (coulomb is None and any(j.friction for j in joints)):
        auto_notes.append("friction the URDF's own <dynamics> (MuJoCo reads it)")
    if any(j.type == "continuous" for j in joints):
        auto_notes.append("continuous joints ("
                          + ", ".join(j.name for j in joints if j.type == "continuous")
                          + f") simulated as revolute ones within ±{CONTINUOUS_LIMIT_RAD:.4g} rad")
    if mount is not None and (any(tool_xyz) or any(tool_rpy)):
        auto_notes.append(f"the tool mounts at {flange} turned by roll-pitch-yaw "
                          f"({', '.join(f'{v:g}' for v in tool_rpy)})° and moved by "
                          f"({', '.join(f'{v:g}' for v in tool_xyz)}) m (link {flange_frame})")
    capsule_radius = positive("capsule_radius", CAPSULE_RADIUS_M)
    if shapes == "capsules":
        auto_notes.append(f"drawn as capsules of radius {capsule_radius * 1e3:g} mm between "
                          "the joint frames (the URDF's collision geometry is not used)")
    elif converted:
        kinds = sorted({m.path.suffix.lower() for m in converted})
        auto_notes.append(f"{len(converted)} collision mesh{'es' if len(converted) > 1 else ''} "
                          f"({', '.join(kinds)}) converted to STL by trimesh for MuJoCo, which "
                          "cannot read them; the collision meshes are what the plant draws")
    base = RobotDescription(
        name=str(path_text),
        title=title,
        source=f"{where}: {model_path}",
        model_file=model_file,
        flange_frame=flange_frame,
        joint_names=tuple(j.name for j in joints),
        lower_rad=tuple(math.radians(v) for v in lower),
        upper_rad=tuple(math.radians(v) for v in upper),
        velocity_limit_rad_s=tuple(velocity),
        torque_limit_Nm=tuple(torque),
        home_rad=tuple(math.radians(v) for v in home),
        viscous_Nm_s_rad=tuple(viscous or ()),
        coulomb_Nm=tuple(coulomb or ()),
        armature_kg_m2=tuple(armature or ()),
        table_gap_m=positive("table_gap", 0.010),
        characteristic_length_m=positive("characteristic_length", 0.4),
        removed_links=tuple(remove),
        notes=(*notes, *auto_notes),
        tool_mount=mount,
        shapes=shapes,
        capsule_radius_m=capsule_radius,
    )
    return base, path, [m.path for m in meshes], bad
