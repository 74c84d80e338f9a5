"""A user's scene: a TOML file of primitive bodies (``--scene path/to/scene.toml``).

    title = "Two steps"                  # optional (default: the file's name)
    purpose = "pressing across an edge"  # optional
    notes = ["what was assumed"]         # optional

    [[body]]                             # one table per body, at least one
    name = "low"                         # optional (default: body1, body2, ...)
    shape = "box"                        # box | cylinder | plane | hole_block
    size_mm = [300, 300, 40]             # box, hole_block: full sizes x, y, z;
                                         # cylinder: [diameter, length]; plane: [x, y],
                                         # the drawing only (optional)
    pos_mm = [0, 0, -20]                 # its centre, scene frame (below)
    rpy_deg = [0, 0, 0]                  # optional: about the base x, then y, then z
    stiffness_N_m = 1e6                  # optional (default: the plant's k_env)
    damping_ratio = 0.05                 # optional
    friction = 0.5                       # optional
    # hole_block only: the hole along the body's z, opening in its top face
    hole_diameter_mm = 10
    hole_depth_mm = 25
    chamfer_mm = 1                       # optional (default 0)
    hole_xy_mm = [0, 0]                  # optional: the hole's axis from the top's centre

The scene frame: the origin is the point the arm's description's table gap below the
tool tip at the home pose (where the table's top is), the axes are the base's. A
cylinder's axis and a plane's normal are the body's z. Read with ``tomllib`` only;
every mistake is a ``SceneError`` that names the file and the key.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from runtime.scenes.description import (
    DEFAULT_DAMPING_RATIO,
    DEFAULT_FRICTION,
    Body,
    Box,
    Cylinder,
    HoleBlock,
    Plane,
    Pose,
    Scene,
    SceneError,
    Shape,
    did_you_mean,
    quat_from_rpy,
)
from runtime.toml_file import read_toml

SHAPES = ("box", "cylinder", "plane", "hole_block")
TOP_KEYS = ("title", "purpose", "notes", "body")
BODY_KEYS = ("name", "shape", "size_mm", "pos_mm", "rpy_deg", "stiffness_N_m", "damping_ratio",
             "friction", "hole_diameter_mm", "hole_depth_mm", "chamfer_mm", "hole_xy_mm")
HOLE_KEYS = ("hole_diameter_mm", "hole_depth_mm", "chamfer_mm", "hole_xy_mm")
MM = 1.0e-3


def _number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def load(path_text: str) -> Scene:
    """The ``Scene`` of a TOML scene file."""
    path = Path(path_text).expanduser()
    if not path.is_file():
        raise SceneError(f"{path_text}: no such scene file")
    data = read_toml(path, SceneError)
    where = str(path_text)
    for key in data:
        if key not in TOP_KEYS:
            raise SceneError(f"{where}: unknown key '{key}'{did_you_mean(key, list(TOP_KEYS))}; "
                             f"the keys are {', '.join(TOP_KEYS)}")
    title = data.get("title", path.stem)
    purpose = data.get("purpose", "a user's scene")
    notes = data.get("notes", [])
    for key, v in (("title", title), ("purpose", purpose)):
        if not isinstance(v, str):
            raise SceneError(f"{where}: key '{key}': a string is needed")
    if not isinstance(notes, list) or not all(isinstance(x, str) for x in notes):
        raise SceneError(f"{where}: key 'notes': a list of strings is needed")
    raw = data.get("body")
    if not isinstance(raw, list) or not raw or not all(isinstance(b, dict) for b in raw):
        raise SceneError(f"{where}: key 'body': at least one [[body]] table is needed")
    bodies = tuple(_body(where, i + 1, b) for i, b in enumerate(raw))
    names = [b.name for b in bodies]
    for n in names:
        if names.count(n) > 1:
            raise SceneError(f"{where}: key 'name': two bodies are called '{n}'")
    return Scene(name=str(path_text), title=title, purpose=purpose, bodies=bodies,
                 source=str(path), notes=tuple(notes))


def _body(where: str, index: int, b: dict[str, Any]) -> Body:
    name = b.get("name", f"body{index}")
    label = f"{where}: body {index}" + (f" ('{name}')" if isinstance(name, str) else "")

    def bad(key: str, why: str) -> SceneError:
        return SceneError(f"{label}: key '{key}': {why}")

    for key in b:
        if key not in BODY_KEYS:
            raise SceneError(f"{label}: unknown key '{key}'{did_you_mean(key, list(BODY_KEYS))}"
                             f"; a body's keys are {', '.join(BODY_KEYS)}")
    if not isinstance(name, str) or not name or not name.replace("_", "").isalnum():
        raise bad("name", "a name of letters, digits and _ is needed")
    shape_name = b.get("shape")
    if shape_name not in SHAPES:
        hint = did_you_mean(str(shape_name), list(SHAPES)) if isinstance(shape_name, str) else ""
        raise bad("shape", f"{'missing' if shape_name is None else repr(shape_name)}{hint}; "
                           f"one of {', '.join(SHAPES)}")
    if shape_name != "hole_block":
        for key in HOLE_KEYS:
            if key in b:
                raise bad(key, "only a hole_block has a hole")

    def vector(key: str, n: int, default: list[float] | None, positive: bool = False,
               unit: str = "mm") -> list[float]:
        if key not in b:
            if default is None:
                raise bad(key, f"missing: {n} numbers ({unit}) are needed")
            return default
        v = b[key]
        if not isinstance(v, list) or len(v) != n or not all(_number(x) for x in v):
            raise bad(key, f"{n} finite numbers ({unit}) are needed, got {v!r}")
        if positive and not all(x > 0 for x in v):
            raise bad(key, f"every size must be > 0 {unit}, got {v!r}")
        return [float(x) for x in v]

    def scalar(key: str, default: float | None, low: float = 0.0, strict: bool = True,
               unit: str = "") -> float | None:
        if key not in b:
            return default
        v = b[key]
        if not _number(v) or (v <= low if strict else v < low):
            raise bad(key, f"a finite number {'>' if strict else '>='} {low:g}{unit} is needed, "
                           f"got {v!r}")
        return float(v)

    pos = vector("pos_mm", 3, None)
    rpy = vector("rpy_deg", 3, [0.0, 0.0, 0.0], unit="deg")
    pose = Pose((pos[0] * MM, pos[1] * MM, pos[2] * MM),
                quat_from_rpy(*(math.radians(a) for a in rpy)))
    shape: Shape
    if shape_name == "plane":
        size = vector("size_mm", 2, [600.0, 600.0], positive=True)
        shape = Plane((0.5 * size[0] * MM, 0.5 * size[1] * MM))
    elif shape_name == "cylinder":
        size = vector("size_mm", 2, None, positive=True)
        shape = Cylinder(0.5 * size[0] * MM, 0.5 * size[1] * MM)
    else:
        size = vector("size_mm", 3, None, positive=True)
        half = (0.5 * size[0] * MM, 0.5 * size[1] * MM, 0.5 * size[2] * MM)
        if shape_name == "box":
            shape = Box(half)
        else:
            dia = scalar("hole_diameter_mm", None, unit=" mm")
            depth = scalar("hole_depth_mm", None, unit=" mm")
            for key, v in (("hole_diameter_mm", dia), ("hole_depth_mm", depth)):
                if v is None:
                    raise bad(key, "missing: a hole_block needs it")
            chamfer = scalar("chamfer_mm", 0.0, strict=False, unit=" mm")
            xy = vector("hole_xy_mm", 2, [0.0, 0.0])
            assert dia is not None and depth is not None and chamfer is not None
            shape = HoleBlock(half, dia * MM, depth * MM, chamfer * MM, (xy[0] * MM, xy[1] * MM))
            from runtime.scenes.holeblock import column_half_side_m

            try:
                column_half_side_m(shape)
            except SceneError as e:
                raise bad("hole_diameter_mm", str(e)) from None
    k = scalar("stiffness_N_m", None, unit=" N/m")
    zeta = scalar("damping_ratio", DEFAULT_DAMPING_RATIO, strict=False)
    mu = scalar("friction", DEFAULT_FRICTION, strict=False)
    assert zeta is not None and mu is not None
    return Body(name, shape, pose, stiffness_N_m=k, damping_ratio=zeta, friction=mu)
