"""URDF files for both simulators, read with xml.etree (light: no pinocchio, no mujoco).

``urdf_joints`` lists a URDF's movable joints (names, limits) for descriptors that
default them from the file. ``prepared_urdf`` is the text both ``runtime.model``
(Pinocchio) and ``runtime.plant`` (MuJoCo) build from, so the two read the same arm:

- the description's ``removed_links`` go, with their subtrees (the gripper and its
  finger joints: the paper's tool and sensor mount at the flange);
- ``<visual>`` elements go (MuJoCo cannot read the ``.dae`` meshes; the collision
  ``.stl`` meshes stay, and are what the plant draws);
- mesh paths become absolute (``package://example-robot-data/...`` in the installed
  package, relative paths next to the URDF);
- a ``<mujoco><compiler fusestatic="false" strippath="false"/></mujoco>`` element keeps
  the massless frames (the flange) as bodies and the mesh paths whole;
- ``gazebo``, ``transmission`` and ``ros2_control`` elements go (simulator plumbing).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from runtime.robots.description import (
    ERD_PACKAGE,
    PACKAGE_PREFIX,
    RobotError,
    example_robot_data_share,
)

MOVABLE = ("revolute", "continuous", "prismatic")
_PLUMBING = ("gazebo", "transmission", "ros2_control")


@dataclass(frozen=True)
class UrdfJoint:
    """A movable URDF joint: limits as written (rad or m; N·m or N; rad/s or m/s), inf
    where the file gives none (a continuous joint)."""

    name: str
    type: str
    parent: str
    child: str
    lower: float
    upper: float
    effort: float
    velocity: float
    damping: float
    friction: float


def read_urdf(path: Path) -> ET.Element:
    """The parsed ``<robot>`` element. RobotError if missing or unreadable."""
    if not path.is_file():
        raise RobotError(f"{path}: no such model file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise RobotError(f"{path}: not a readable URDF ({e})") from None
    if root.tag != "robot":
        raise RobotError(f"{path}: not a URDF (the root element is <{root.tag}>, not <robot>)")
    return root


def _f(el: ET.Element | None, key: str, default: float) -> float:
    if el is None or el.get(key) is None:
        return default
    return float(el.get(key, default))


def _children(root: ET.Element) -> dict[str, list[ET.Element]]:
    out: dict[str, list[ET.Element]] = {}
    for j in root.findall("joint"):
        parent = j.find("parent")
        if parent is not None:
            out.setdefault(parent.get("link", ""), []).append(j)
    return out


def _root_link(root: ET.Element) -> str:
    links = [lk.get("name", "") for lk in root.findall("link")]
    childs = {c.get("link") for j in root.findall("joint") if (c := j.find("child")) is not None}
    roots = [lk for lk in links if lk not in childs]
    if len(roots) != 1:
        raise RobotError(f"a URDF needs one root link, found {roots}")
    return roots[0]


def _tree_joints(root: ET.Element) -> list[ET.Element]:
    """Every joint, depth first from the root link (the order both simulators number
    the joints in)."""
    kids = _children(root)
    out: list[ET.Element] = []

    def walk(link: str) -> None:
        for j in kids.get(link, []):
            out.append(j)
            child = j.find("child")
            if child is not None:
                walk(child.get("link", ""))

    walk(_root_link(root))
    return out


def urdf_joints(root: ET.Element) -> list[UrdfJoint]:
    """The movable joints in tree order."""
    out = []
    for j in _tree_joints(root):
        kind = j.get("type", "")
        if kind not in MOVABLE:
            continue
        lim, dyn = j.find("limit"), j.find("dynamics")
        lo, hi = (-math.inf, math.inf) if kind == "continuous" else (
            _f(lim, "lower", -math.inf), _f(lim, "upper", math.inf))
        parent, child = j.find("parent"), j.find("child")
        out.append(UrdfJoint(
            name=j.get("name", ""), type=kind,
            parent="" if parent is None else parent.get("link", ""),
            child="" if child is None else child.get("link", ""),
            lower=lo, upper=hi,
            effort=_f(lim, "effort", math.inf), velocity=_f(lim, "velocity", math.inf),
            damping=_f(dyn, "damping", 0.0), friction=_f(dyn, "friction", 0.0),
        ))
    return out


def link_names(root: ET.Element) -> list[str]:
    return [lk.get("name", "") for lk in root.findall("link")]


def remove_subtrees(root: ET.Element, links: tuple[str, ...]) -> None:
    """Remove each named link, everything below it, and the joints into them."""
    kids = _children(root)
    doomed: set[str] = set()
    stack = list(links)
    while stack:
        lk = stack.pop()
        if lk in doomed:
            continue
        doomed.add(lk)
        for j in kids.get(lk, []):
            c = j.find("child")
            if c is not None:
                stack.append(c.get("link", ""))
    for el in root.findall("link"):
        if el.get("name") in doomed:
            root.remove(el)
    for j in root.findall("joint"):
        c = j.find("child")
        if c is not None and c.get("link") in doomed:
            root.remove(j)


def _mesh_path(filename: str, urdf_dir: Path) -> str:
    if filename.startswith(PACKAGE_PREFIX):
        pkg, _, rest = filename[len(PACKAGE_PREFIX):].partition("/")
        if pkg == ERD_PACKAGE:
            return str(example_robot_data_share() / rest)
        # another ROS package: assume it sits beside the URDF's package folder
        return str(urdf_dir / rest)
    p = Path(filename)
    return str(p if p.is_absolute() else (urdf_dir / p).resolve())


@lru_cache(maxsize=16)
def prepared_urdf(path: str, removed_links: tuple[str, ...]) -> str:
    """The URDF text both simulators read (see the module docstring)."""
    file = Path(path)
    root = read_urdf(file)
    names = set(link_names(root))
    missing = [lk for lk in removed_links if lk not in names]
    if missing:
        raise RobotError(f"{file}: no link {missing[0]} to remove")
    remove_subtrees(root, removed_links)
    for tag in _PLUMBING:
        for el in root.findall(tag):
            root.remove(el)
    for lk in root.findall("link"):
        for v in lk.findall("visual"):
            lk.remove(v)
    for mesh in root.iter("mesh"):
        fn = mesh.get("filename")
        if fn:
            mesh.set("filename", _mesh_path(fn, file.parent))
    for el in root.findall("mujoco"):
        root.remove(el)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(mj, "compiler", fusestatic="false", strippath="false",
                  discardvisual="false", balanceinertia="false")
    return ET.tostring(root, encoding="unicode")
