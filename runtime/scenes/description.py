"""What a scene is: bodies with a shape, a pose and contact properties, its parameters,
and its ground truth (pure data and geometry: no simulator).

Frames. A scene is written in its own frame: the origin is the point ``gap`` below the
arm's tool tip at the home pose (where the table's top is today), the axes are the
base's (z up). ``runtime.plant`` places it by a translation only. Lengths in m, angles
in rad, unless a name says otherwise.

Shapes (each in its body's frame):

- ``Box``: half sizes; a ``slab`` box is narrowed around its centre to keep
  ``BASE_CLEARANCE_M`` from the arm's base axis (the table's rule).
- ``Cylinder``: radius and half length, axis along the body's z.
- ``Plane``: infinite for contact (MuJoCo's plane), normal along the body's z; the half
  sizes only draw it.
- ``HoleBlock``: a box with a round blind (or through) hole along the body's z, opening
  in its top face (+z), with a 45° chamfer; ``hole_xy_m`` is the hole's axis in the top
  face from the block's centre. ``runtime.scenes.holeblock`` splits it into convex
  pieces (MuJoCo collides a mesh as its convex hull).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from runtime.errors import CosmosError

BASE_CLEARANCE_M = 0.15
"""A slab (the table) keeps this far from the arm's base axis: an arm whose home is close
in (the Panda's 0.31 m) gets a narrower slab, not one through its shoulder."""
DEFAULT_DAMPING_RATIO = 0.05
"""Light damping of a contact spring, relative to the mass it carries."""
DEFAULT_FRICTION = 0.5
"""Sliding friction coefficient, tool on a scene body (chosen)."""


class SceneError(CosmosError):
    """A scene that cannot be built: an unknown name, a bad parameter, a bad scene file
    (the message names the file and the key), or a body in the arm."""


Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class Pose:
    """A body's pose in the scene frame: its centre and a unit quaternion (w, x, y, z)."""

    position_m: Vec3 = (0.0, 0.0, 0.0)
    quat: Quat = (1.0, 0.0, 0.0, 0.0)

    def rotation(self) -> tuple[Vec3, Vec3, Vec3]:
        """The rotation matrix (rows), body axes in the scene frame as its columns."""
        w, x, y, z = self.quat
        return (
            (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
        )

    def to_scene(self, p_body: Vec3) -> Vec3:
        """A point of the body's frame in the scene frame."""
        R = self.rotation()
        return _add(self.position_m, _mat_vec(R, p_body))

    def to_body(self, p_scene: Vec3) -> Vec3:
        """A point of the scene frame in the body's frame."""
        R = self.rotation()
        return _mat_t_vec(R, _sub(p_scene, self.position_m))

    def axis_to_scene(self, v_body: Vec3) -> Vec3:
        return _mat_vec(self.rotation(), v_body)


def slab_half_size(half: Vec3, centre_xy: tuple[float, float]) -> Vec3:
    """A slab's half sizes for its centre at ``centre_xy`` (base frame): narrowed along
    the larger coordinate if the slab would reach within ``BASE_CLEARANCE_M`` of the base
    axis (the body's x and y half sizes; for a slab level or tilted about one of them)."""
    hx, hy, hz = half
    ax, ay = abs(centre_xy[0]), abs(centre_xy[1])
    if ax - hx < BASE_CLEARANCE_M and ay - hy < BASE_CLEARANCE_M:
        if ax >= ay:
            hx = max(0.05, ax - BASE_CLEARANCE_M)
        else:
            hy = max(0.05, ay - BASE_CLEARANCE_M)
    return hx, hy, hz


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> Quat:
    """The rotation about the base x by ``roll``, then y by ``pitch``, then z by ``yaw``
    (rad; R = Rz Ry Rx), as a unit quaternion (w, x, y, z)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


@dataclass(frozen=True)
class Box:
    half_size_m: Vec3
    slab: bool = False
    """Narrowed around its centre to keep ``BASE_CLEARANCE_M`` from the base axis."""


@dataclass(frozen=True)
class Cylinder:
    radius_m: float
    half_length_m: float


@dataclass(frozen=True)
class Plane:
    half_size_m: tuple[float, float] = (0.3, 0.3)
    """Drawing size only: MuJoCo's plane is infinite for contact."""


@dataclass(frozen=True)
class HoleBlock:
    half_size_m: Vec3
    hole_diameter_m: float
    hole_depth_m: float
    """From the top face; a depth of the block's height or more is a through hole."""
    chamfer_m: float = 0.0
    """A 45° chamfer at the hole's mouth: this much wider and this much deep."""
    hole_xy_m: tuple[float, float] = (0.0, 0.0)
    segments: int = 24
    """The hole is the regular polygon of this many sides circumscribing the circle
    (the round peg touches the flats; the corners are 1/cos(π/n) − 1 wider)."""


Shape = Box | Cylinder | Plane | HoleBlock


@dataclass(frozen=True)
class Body:
    """One rigid, fixed body of a scene."""

    name: str
    shape: Shape
    pose: Pose = Pose()
    stiffness_N_m: float | None = None
    """The surface's contact stiffness (k_env of eq. 19); None = the plant's
    ``PlantConfig.k_env_N_m``."""
    damping_ratio: float = DEFAULT_DAMPING_RATIO
    """Of the contact spring, on the mass the contact carries (the plant computes it)."""
    friction: float = DEFAULT_FRICTION
    """Sliding friction coefficient with the tool."""
    rgba: tuple[float, float, float, float] = (0.55, 0.45, 0.35, 1.0)


@dataclass(frozen=True)
class Parameter:
    """A scene parameter: values are SI (m, rad) in code, shown in ``unit``."""

    name: str
    unit: str
    """``mm``, ``m`` or ``deg`` (``UNITS``)."""
    default: float
    low: float
    high: float
    """The range, in ``unit``, inclusive."""
    doc: str

    @property
    def dimension(self) -> str:
        return UNITS[self.unit][0]

    @property
    def si_per_unit(self) -> float:
        return UNITS[self.unit][1]

    @property
    def default_si(self) -> float:
        return self.default * self.si_per_unit

    def outside(self, v_si: float) -> str | None:
        """Why an SI value is outside the range (None: it is within it, inclusive)."""
        shown = v_si / self.si_per_unit
        tol = 1e-9 * max(1.0, abs(self.low), abs(self.high))
        if self.low - tol <= shown <= self.high + tol:
            return None
        return (f"'{self.name}' = {shown:g} {self.unit} is outside its range "
                f"{self.low:g}..{self.high:g} {self.unit}")

    def record(self) -> dict[str, object]:
        return {"name": self.name, "unit": self.unit, "dimension": self.dimension,
                "default": self.default, "min": self.low, "max": self.high, "doc": self.doc}


UNITS: dict[str, tuple[str, float]] = {
    "mm": ("length", 1.0e-3), "m": ("length", 1.0), "deg": ("angle", math.pi / 180.0),
}
"""A parameter's unit: (dimension, SI value of one unit)."""


@dataclass(frozen=True)
class SceneKind:
    """A built-in scene: its parameters and how its bodies follow from their values."""

    name: str
    title: str
    purpose: str
    parameters: tuple[Parameter, ...]
    build: Callable[[Mapping[str, float]], tuple[Body, ...]]
    """Parameter values (SI, every parameter present) → the bodies, scene frame."""
    notes: tuple[str, ...] = ()

    def resolve(self, params: Mapping[str, float] | None = None) -> Scene:
        """The scene at these parameter values (SI; missing ones take their default).
        SceneError for an unknown name (did-you-mean), a value that is not a finite
        number or one outside the parameter's range."""
        given = dict(params or {})
        known = {p.name: p for p in self.parameters}
        for key in given:
            if key not in known:
                choices = ", ".join(known) if known else "none"
                raise SceneError(f"scene {self.name}: no parameter '{key}'"
                                 f"{did_you_mean(key, list(known))}; its parameters: {choices}")
        values: list[tuple[str, float]] = []
        for p in self.parameters:
            v = given.get(p.name, p.default_si)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise SceneError(f"scene {self.name}: parameter '{p.name}' must be a finite "
                                 f"number, got {v!r}")
            if (why := p.outside(float(v))) is not None:
                raise SceneError(f"scene {self.name}: parameter {why}")
            values.append((p.name, float(v)))
        return Scene(self.name, self.title, self.purpose, self.build(dict(values)),
                     self.parameters, tuple(values), notes=self.notes)


def did_you_mean(word: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(word, choices, n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


@dataclass(frozen=True)
class Hole:
    """A hole's ground truth, scene frame."""

    top_centre_m: Vec3
    """Where the axis crosses the top face (the chamfer's wide end)."""
    axis: Vec3
    """Unit vector out of the hole (into the free space above the top face)."""
    diameter_m: float
    depth_m: float
    chamfer_m: float


@dataclass(frozen=True)
class Scene:
    """A resolved scene: its bodies (scene frame) and parameter values, and ground truth
    (``surface_normal``, ``holes``) for tests."""

    name: str
    title: str
    purpose: str
    bodies: tuple[Body, ...]
    parameters: tuple[Parameter, ...] = ()
    values: tuple[tuple[str, float], ...] = ()
    """The parameters' values (SI), in the order of ``parameters``."""
    source: str = "built-in"
    notes: tuple[str, ...] = field(default=())

    def value(self, name: str) -> float:
        return dict(self.values)[name]

    @property
    def holes(self) -> tuple[Hole, ...]:
        """Every hole of the scene, scene frame."""
        out = []
        for b in self.bodies:
            s = b.shape
            if isinstance(s, HoleBlock):
                top = b.pose.to_scene((s.hole_xy_m[0], s.hole_xy_m[1], s.half_size_m[2]))
                out.append(Hole(top, b.pose.axis_to_scene((0.0, 0.0, 1.0)), s.hole_diameter_m,
                                min(s.hole_depth_m, 2.0 * s.half_size_m[2]), s.chamfer_m))
        return tuple(out)

    def surface_normal(self, point_m: Vec3) -> Vec3:
        """The outward unit normal (scene frame) of the body surface nearest to
        ``point_m`` (a point on or near a surface: a contact point)."""
        best: tuple[float, Vec3] | None = None
        for b in self.bodies:
            d, n_body = _distance_and_normal(b.shape, b.pose.to_body(point_m))
            if best is None or abs(d) < abs(best[0]):
                best = (d, b.pose.axis_to_scene(n_body))
        if best is None:
            raise SceneError(f"scene {self.name} has no bodies")
        return best[1]

    def surface_distance(self, point_m: Vec3) -> float:
        """Signed distance (m) from ``point_m`` to the nearest body surface (< 0 inside)."""
        ds = [_distance_and_normal(b.shape, b.pose.to_body(point_m))[0] for b in self.bodies]
        return min(ds, key=abs)

    def record(self) -> dict[str, object]:
        """What ``cosmos scenes --json`` shows."""
        return {"name": self.name, "title": self.title, "purpose": self.purpose,
                "source": self.source, "parameters": [p.record() for p in self.parameters],
                "bodies": [b.name for b in self.bodies], "notes": list(self.notes)}


# -- geometry (ground truth) --------------------------------------------------------------


def _distance_and_normal(shape: Shape, p: Vec3) -> tuple[float, Vec3]:
    """Signed distance of p (body frame) to the shape's surface and the outward normal of
    the nearest surface point (body frame)."""
    if isinstance(shape, Plane):
        return p[2], (0.0, 0.0, 1.0)
    if isinstance(shape, Box):
        return _box(shape.half_size_m, p)
    if isinstance(shape, Cylinder):
        return _cylinder(shape.radius_m, shape.half_length_m, p)
    return _hole_block(shape, p)


def _box(h: Vec3, p: Vec3) -> tuple[float, Vec3]:
    q = [abs(p[i]) - h[i] for i in range(3)]
    if max(q) <= 0.0:  # inside: the nearest face
        i = max(range(3), key=lambda k: q[k])
        n = [0.0, 0.0, 0.0]
        n[i] = math.copysign(1.0, p[i])
        return q[i], (n[0], n[1], n[2])
    out = [max(v, 0.0) for v in q]
    d = math.sqrt(sum(v * v for v in out))
    n3 = tuple(math.copysign(out[i], p[i]) / d for i in range(3))
    return d, (n3[0], n3[1], n3[2])


def _cylinder(r: float, hl: float, p: Vec3) -> tuple[float, Vec3]:
    rho = math.hypot(p[0], p[1])
    radial = (p[0] / rho, p[1] / rho, 0.0) if rho > 0 else (1.0, 0.0, 0.0)
    dr, dz = rho - r, abs(p[2]) - hl
    axial = (0.0, 0.0, math.copysign(1.0, p[2]))
    if dr <= 0 and dz <= 0:
        return (dr, radial) if dr >= dz else (dz, axial)
    if dz <= 0:
        return dr, radial
    if dr <= 0:
        return dz, axial
    d = math.hypot(dr, dz)
    return d, (radial[0] * dr / d, radial[1] * dr / d, axial[2] * dz / d)


def _hole_block(s: HoleBlock, p: Vec3) -> tuple[float, Vec3]:
    """The block as the box less the round hole (cylinder ∪ the chamfer's 45° cone; the
    true round hole, not the polygon the plant builds): d = max(d_box, −d_hole)."""
    d_box, n_box = _box(s.half_size_m, p)
    top = s.half_size_m[2]
    bottom = top - s.hole_depth_m if s.hole_depth_m < 2.0 * top else -math.inf
    x, y = p[0] - s.hole_xy_m[0], p[1] - s.hole_xy_m[1]
    rho = math.hypot(x, y)
    toward_axis = (-x / rho, -y / rho, 0.0) if rho > 0 else (-1.0, 0.0, 0.0)
    r, c = 0.5 * s.hole_diameter_m, s.chamfer_m
    # the hole's cylinder: wall or bottom (normals out of the material, into the hole)
    d_wall, d_bottom = rho - r, bottom - p[2]
    d_hole, n = (d_wall, toward_axis) if d_wall >= d_bottom else (d_bottom, (0.0, 0.0, 1.0))
    if c > 0:  # the chamfer's cone, apex on the axis r below the chamfer's start
        k = 1.0 / math.sqrt(2.0)
        d_cone = (rho - r - (p[2] - (top - c))) * k
        if d_cone < d_hole:
            d_hole, n = d_cone, (toward_axis[0] * k, toward_axis[1] * k, k)
    if d_box >= -d_hole:
        return d_box, n_box
    return -d_hole, n


def _add(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _mat_vec(R: tuple[Vec3, Vec3, Vec3], v: Vec3) -> Vec3:
    return (R[0][0] * v[0] + R[0][1] * v[1] + R[0][2] * v[2],
            R[1][0] * v[0] + R[1][1] * v[1] + R[1][2] * v[2],
            R[2][0] * v[0] + R[2][1] * v[1] + R[2][2] * v[2])


def _mat_t_vec(R: tuple[Vec3, Vec3, Vec3], v: Vec3) -> Vec3:
    return (R[0][0] * v[0] + R[1][0] * v[1] + R[2][0] * v[2],
            R[0][1] * v[0] + R[1][1] * v[1] + R[2][1] * v[2],
            R[0][2] * v[0] + R[1][2] * v[1] + R[2][2] * v[2])
