"""The instruction set: what the servo understands and what the language compiles to.

Every instruction is a frozen value object. Matrices are stored as nested
tuples (so instructions compare, hash and serialise exactly) and exposed as
read-only numpy arrays through cached properties.

Conventions (shared by the compiler, the decoder, the servo and the trace):

- Operational coordinates are ordered ``x y z rx ry rz`` in the **base frame**;
  translations in m, rotations in rad, forces in N, torques in N·m.
- A *task frame* is the force frame (translations) and the torque frame
  (rotations). ``S_f`` maps base coordinates to force-frame coordinates:
  ``v_f = S_f @ v_base``; its rows are the force-frame axes written in the base
  frame. Same for ``S_tau``.
- Forces are the force the tool **exerts on its environment**: pressing down on
  the table is ``F_z < 0``. The desired force ``F_d`` and the sensed force
  ``F_s`` use this one convention.
- Σ entries are 1 on *position*-controlled task axes, 0 on force-controlled or
  free ones (eq. 12–17). A free axis is a force axis with zero desired force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property

import numpy as np

AXES: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")
"""Names of the six operational axes, in index order."""

Vec3 = tuple[float, float, float]
Vec6 = tuple[float, float, float, float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

IDENTITY3: Mat3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
ZERO6: Vec6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

class InstructionError(ValueError):
    """An instruction that violates its own invariants (a compiler bug, or a bad API call)."""


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def as_mat3(m: object) -> Mat3:
    """A 3×3 array-like as nested float tuples."""
    a = np.asarray(m, dtype=float)
    if a.shape != (3, 3):
        raise InstructionError(f"expected a 3x3 matrix, got shape {a.shape}")
    return tuple(tuple(float(v) for v in row) for row in a)  # type: ignore[return-value]


def axis_words(direction: object, *, minus: str = "−", zero_below: float = 0.0) -> str:
    """``z``, ``−rx`` or ``(0.00, 0.71, −0.71)`` for a unit direction (3 or 6, base or
    task frame): an axis by name, else the components. ``minus``: the sign's glyph (the
    run's messages use "−", the summary's ASCII table "-"); ``zero_below``: components
    smaller print as 0.00 (no "-0.00")."""
    d = np.asarray(direction, dtype=float)
    for i in range(d.size):
        if abs(abs(d[i]) - 1.0) < 1e-9:
            return ("" if d[i] > 0 else minus) + AXES[i]
    return "(" + ", ".join(f"{(0.0 if abs(v) < zero_below else v):.2f}" for v in d) + ")"


def weighted_projector(S: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Sᵀ diag(w) S (n × n): weights ``w`` (n,) on the rows of the frame ``S`` (n × n, its
    rows the axes in base coordinates), in base coordinates. With w a mode's 0/1 mask
    (``Spec.mask``) and S = ``Spec.task_rotation`` it projects onto that mode's axes."""
    return S.T @ (weights[:, None] * S)


def as_vec(v: object, n: int) -> tuple[float, ...]:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (n,):
        raise InstructionError(f"expected {n} numbers, got shape {a.shape}")
    return tuple(float(x) for x in a)


class Phase(str, Enum):
    """The control phase of an instruction (section 7 of the paper)."""

    FREE = "free"
    """Free motion: position control, force axes (if any) regulated to zero force."""
    IMPACT = "impact"
    """Impact transition, eq. 24: pure velocity damping on the force axes."""
    FORCE = "force"
    """Force control, eq. 22/23, on the force axes; position control on the others."""


class AxisMode(str, Enum):
    """How one task-frame axis is controlled."""

    POSITION = "position"
    FORCE = "force"
    FREE = "free"


def _check_rotation(S: Mat3, name: str) -> None:
    a = np.asarray(S)
    if not np.allclose(a @ a.T, np.eye(3), atol=1e-9) or np.linalg.det(a) < 0:
        raise InstructionError(f"{name} is not a proper rotation (orthonormal, det +1)")


@dataclass(frozen=True)
class Spec:
    """The generalized position and force specification (eq. 12–17).

    ``modes[i]`` is the mode of task-frame axis i (x_f, y_f, z_f, then the
    torque frame's rx, ry, rz). ``S_f`` and ``S_tau`` are 3×3 rotations,
    base → task frame.
    """

    modes: tuple[AxisMode, AxisMode, AxisMode, AxisMode, AxisMode, AxisMode] = (
        AxisMode.POSITION,
    ) * 6
    S_f: Mat3 = IDENTITY3
    S_tau: Mat3 = IDENTITY3

    def __post_init__(self) -> None:
        if len(self.modes) != 6 or not all(isinstance(m, AxisMode) for m in self.modes):
            raise InstructionError("Spec.modes needs six AxisMode values")
        _check_rotation(self.S_f, "S_f")
        _check_rotation(self.S_tau, "S_tau")
        Om = self.Omega
        if not np.allclose(Om + self.Omega_tilde, np.eye(6), atol=1e-12):
            raise InstructionError("Omega + Omega_tilde != I")

    @staticmethod
    def position_everywhere(S_f: Mat3 = IDENTITY3, S_tau: Mat3 = IDENTITY3) -> Spec:
        return Spec(modes=(AxisMode.POSITION,) * 6, S_f=S_f, S_tau=S_tau)

    def with_mode(self, axis: int, mode: AxisMode) -> Spec:
        modes = list(self.modes)
        modes[axis] = mode
        return Spec(modes=tuple(modes), S_f=self.S_f, S_tau=self.S_tau)  # type: ignore[arg-type]

    @cached_property
    def Sigma_f(self) -> np.ndarray:
        """Σ_f, 3×3 diagonal 0/1: 1 on position-controlled force-frame axes."""
        return _readonly(np.diag([1.0 if m is AxisMode.POSITION else 0.0 for m in self.modes[:3]]))

    @cached_property
    def Sigma_tau(self) -> np.ndarray:
        """Σ_τ, 3×3 diagonal 0/1: 1 on position(orientation)-controlled torque-frame axes."""
        return _readonly(np.diag([1.0 if m is AxisMode.POSITION else 0.0 for m in self.modes[3:]]))

    @cached_property
    def Omega(self) -> np.ndarray:
        """Ω, 6×6, base frame (eq. 16): projection onto the position-controlled subspace."""
        Sf, St = np.asarray(self.S_f), np.asarray(self.S_tau)
        Om = np.zeros((6, 6))
        Om[:3, :3] = Sf.T @ self.Sigma_f @ Sf
        Om[3:, 3:] = St.T @ self.Sigma_tau @ St
        return _readonly(Om)

    @cached_property
    def Omega_tilde(self) -> np.ndarray:
        """Ω̃, 6×6, base frame (eq. 17): projection onto the force-controlled subspace."""
        Sf, St = np.asarray(self.S_f), np.asarray(self.S_tau)
        Ot = np.zeros((6, 6))
        Ot[:3, :3] = Sf.T @ (np.eye(3) - self.Sigma_f) @ Sf
        Ot[3:, 3:] = St.T @ (np.eye(3) - self.Sigma_tau) @ St
        return _readonly(Ot)

    @cached_property
    def task_rotation(self) -> np.ndarray:
        """6×6 block-diagonal diag(S_f, S_tau): base → task coordinates."""
        T = np.zeros((6, 6))
        T[:3, :3] = self.S_f
        T[3:, 3:] = self.S_tau
        return _readonly(T)

    def axes_with(self, mode: AxisMode) -> tuple[str, ...]:
        """Task-frame axis names in the given mode."""
        return tuple(AXES[i] for i, m in enumerate(self.modes) if m is mode)

    def mask(self, mode: AxisMode) -> np.ndarray:
        """(6,) 1.0 on the task axes in ``mode``, 0.0 elsewhere (task order)."""
        return np.array([m is mode for m in self.modes], dtype=float)

    @property
    def has_force_axes(self) -> bool:
        return any(m is not AxisMode.POSITION for m in self.modes)


@dataclass(frozen=True)
class Gains:
    """Servo gains. ``None`` means: derive the default from the rates, contact
    stiffness and effective mass at run time (see ``runtime.gains``).

    Units: kp in 1/s², kv in 1/s (they act on the decoupled unit mass);
    kf dimensionless (eq. 22); kv_force in 1/s (the m_z k_v ż damping);
    ki_force in 1/s (integral on the force error, an extension: 0 = the paper's law).
    """

    kp_pos: float | None = None
    kv_pos: float | None = None
    kp_ori: float | None = None
    kv_ori: float | None = None
    kf: float | None = None
    kv_force: float | None = None
    ki_force: float | None = None
    kv_impact: float | None = None
    impact_hold: float | None = None
    """The impact transition's holding force along the approach, as a multiple of the
    decoder's ``impact_hold_N`` (``gains impact hold H``; 0 = the paper's pure eq. 24)."""
    force_law: str | None = None
    """The force law's name (``gains force law NAME``; ``runtime.gains.FORCE_LAWS``)."""


@dataclass(frozen=True)
class Limits:
    """Safety limits checked at run time; ``None`` = the sensor's range / no limit."""

    force_N: float | None = None
    """Largest allowed magnitude of the sensed force."""
    torque_Nm: float | None = None
    """Largest allowed magnitude of the sensed torque (``limit torque``)."""
    speed_m_s: float | None = None
    """Largest allowed tool speed (and the cap on commanded speeds)."""


# --- motion -----------------------------------------------------------------


@dataclass(frozen=True)
class Hold:
    """Hold the pose the arm was commanded to (or is at, on axes that were not
    position-controlled)."""


@dataclass(frozen=True)
class MoveRelative:
    """A straight-line move by ``delta`` (base frame; m and a rotation vector in rad)
    from the pose at the start of the instruction."""

    delta: Vec6
    speed_m_s: float | None = None
    duration_s: float | None = None


@dataclass(frozen=True)
class MoveAbsolute:
    """A straight-line move to a position (base frame, m) and, optionally, an
    orientation (roll, pitch, yaw about base x, y, z, rad; R = Rz(y) Ry(p) Rx(r))."""

    position_m: Vec3
    orientation_rpy_rad: Vec3 | None = None
    speed_m_s: float | None = None
    duration_s: float | None = None


@dataclass(frozen=True)
class MoveJoints:
    """A joint-space move to ``q_rad`` (the arm's joint angles, one per joint), smooth
    in time."""

    q_rad: tuple[float, ...]
    duration_s: float | None = None


@dataclass(frozen=True)
class Approach:
    """A guarded move at constant velocity (base frame, m/s) along one direction,
    used by ``contact``: it ends on the ``contact`` termination."""

    velocity_m_s: Vec3


@dataclass(frozen=True)
class Spiral:
    """An Archimedean spiral search (``search spiral``): from the pose at the start of the
    instruction, r = P θ/2π in the plane of the base-frame unit vectors ``u`` and ``v``
    (the two position-controlled task axes orthogonal to the force axis, rotated into the
    base frame), out to ``radius_m``, at ``speed_m_s`` along the path
    (``runtime.trajectory.SpiralPath``). It ends in a fault ``not_found`` when the spiral
    is complete and no ``until`` condition held."""

    radius_m: float
    pitch_m: float
    speed_m_s: float
    u: Vec3
    v: Vec3


Motion = Hold | MoveRelative | MoveAbsolute | MoveJoints | Approach | Spiral


# --- termination ------------------------------------------------------------


class Quantity(str, Enum):
    FORCE = "force"
    """Component of the sensed force/torque (N or N·m) along ``direction``."""
    POSITION = "position"
    """Component of the tool position (m, base frame) along ``direction``."""
    MOVED = "moved"
    """Component along ``direction`` of the displacement since the instruction began (m;
    for a rotation direction the rotation vector of R R₀ᵀ, rad): ``until moved z < -2mm``."""


@dataclass(frozen=True)
class Condition:
    """``direction · quantity  op  value`` — e.g. ``until force z < -30oz``.

    ``direction`` is a unit 6-vector in the base frame (a task axis rotated into
    the base frame); ``value`` is in SI.
    """

    quantity: Quantity
    direction: Vec6
    op: str
    value: float

    def __post_init__(self) -> None:
        if self.op not in ("<", "<=", ">", ">="):
            raise InstructionError(f"unknown comparison {self.op!r}")
        if not math.isclose(float(np.linalg.norm(self.direction)), 1.0, rel_tol=1e-9):
            raise InstructionError("Condition.direction must be a unit vector")

    def holds(self, value: float) -> bool:
        op = self.op
        if op == "<":
            return value < self.value
        if op == "<=":
            return value <= self.value
        if op == ">":
            return value > self.value
        return value >= self.value


@dataclass(frozen=True)
class ContactGuard:
    """Contact is made when the sensed force along ``direction`` (the approach
    direction, base frame) exceeds ``threshold_N``; a fault is raised if the tool
    travels ``travel_m`` without contact."""

    direction: Vec3
    threshold_N: float
    travel_m: float


@dataclass(frozen=True)
class Termination:
    """When an instruction ends. Conditions are alternatives: the first met ends it.

    - ``duration_s``: ends after this long (for a move: at least the move's time).
    - ``on_reached``: ends when the motion's trajectory is complete.
    - ``contact``: ends on contact (see ``ContactGuard``).
    - ``on_settled``: ends when the force (force axes) or the pose (position
      axes) has settled.
    - ``until``: ends when any condition holds.
    - ``timeout_s``: if none of the above ended it by then: a fault when
      ``timeout_is_fault`` (an ``until`` that never came true), otherwise the
      instruction just ends (e.g. a force that is still settling).
    """

    duration_s: float | None = None
    on_reached: bool = False
    contact: ContactGuard | None = None
    on_settled: bool = False
    until: tuple[Condition, ...] = ()
    timeout_s: float | None = None
    timeout_is_fault: bool = True


@dataclass(frozen=True)
class Source:
    """Where an instruction came from in the user's script (1-based line and column)."""

    line: int
    column: int = 1
    text: str = ""
    file: str = "<script>"
    via: str = ""
    """For an instruction compiled from a procedure body: the chain of calls down to the
    body statement, e.g. ``"proc step, line 4"`` (line/column/text are the call site)."""

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


class Kind(str, Enum):
    """What statement an instruction implements (for listings, traces and faults)."""

    MOVE = "move"
    MOVE_JOINTS = "move_joints"
    HOME = "home"
    APPROACH = "approach"
    IMPACT = "impact"
    FORCE = "force"
    FREE = "free"
    WAIT = "wait"
    SEARCH = "search"


# --- frames that follow the task --------------------------------------------------


class FrameRule(str, Enum):
    """What a task frame follows (``frame force tool|normal|motion``)."""

    TOOL = "tool"
    """The frame is the tool's: S = Rᵀ, R the tool's orientation (its rows the tool's
    axes in the base frame)."""
    NORMAL = "normal"
    """z along the contact normal estimated from the sensed force (outward: −F_s, with
    the friction along the sliding velocity removed); x, y turned with it by the least
    rotation."""
    MOTION = "motion"
    """x along the tool's direction of travel in the plane orthogonal to the frame's z
    (which stays where it was)."""


@dataclass(frozen=True)
class Following:
    """One task frame that follows the task: its ``rule`` and the bound on its rate of
    rotation (rad/s), applied at every update (the dynamics rate) after the first."""

    rule: FrameRule
    max_rate_rad_s: float

    def __post_init__(self) -> None:
        if not (self.max_rate_rad_s > 0.0 and math.isfinite(self.max_rate_rad_s)):
            raise InstructionError("Following.max_rate_rad_s must be positive and finite")


@dataclass(frozen=True)
class Follow:
    """The task frames that follow the task (None: that frame is fixed, ``Spec``'s own).

    The instruction's ``Spec.S_f``/``S_tau`` are then the frame it starts from (the
    compiler's reference): every base-frame quantity of the instruction (F_d, the
    conditions' directions, a move's delta, the contact direction) is written with them,
    and the decoder turns it into the frame that runs (``runtime.decoder.frames``)."""

    force: Following | None = None
    torque: Following | None = None


@dataclass(frozen=True)
class Instruction:
    """One step of a task: the full specification in force while it runs.

    The specification is complete in every instruction (the language's modes are
    resolved by the compiler), so the decoder needs no history but the pose.
    """

    kind: Kind
    phase: Phase
    spec: Spec
    force_desired: Vec6 = ZERO6
    """F_d, base frame, N and N·m. Only its Ω̃ part acts."""
    motion: Motion = field(default_factory=Hold)
    gains: Gains = field(default_factory=Gains)
    limits: Limits = field(default_factory=Limits)
    termination: Termination = field(default_factory=Termination)
    source: Source = field(default_factory=lambda: Source(line=0))
    posture_rad: tuple[float, ...] | None = None
    """The null-space posture of a redundant arm (one angle per joint, rad); None =
    the arm's home. Ignored by arms without redundancy."""
    follow: Follow | None = None
    """Task frames that follow the task (``frame force normal``...); None: both fixed."""

    def __post_init__(self) -> None:
        # Normalise to floats so equal instructions compare (and serialise) equal.
        object.__setattr__(self, "force_desired", as_vec(self.force_desired, 6))
        if self.phase is Phase.IMPACT and not self.spec.has_force_axes:
            raise InstructionError("an impact phase needs at least one force axis")

    @cached_property
    def F_d(self) -> np.ndarray:
        """F_d as a read-only (6,) array, base frame."""
        return _readonly(np.array(self.force_desired, dtype=float))


class Sensor(str, Enum):
    FINGER = "finger"
    WRIST = "wrist"


@dataclass(frozen=True)
class Setup:
    """Program-wide settings fixed before anything moves (they configure the plant)."""

    sensor: Sensor = Sensor.FINGER
    robot: str = "puma560"
    """A built-in arm's name or the path of a TOML descriptor (``runtime.robots.get``)."""
    servo_rate_hz: float | None = None
    """None: the run-time default."""
    dynamics_rate_hz: float | None = None
    scene: str = "table"
    """What the tool touches: a built-in scene's name or a TOML scene file's path
    (``runtime.scenes.get``); the run's, options over the script."""
    scene_params: tuple[tuple[str, float], ...] = ()
    """The scene's parameters given (name, SI value), in the order given; the rest
    take their defaults."""
    tool: str = "round"
    """The tool's end: round, peg or face (``runtime.sensors.TOOL_ENDS``)."""


@dataclass(frozen=True)
class Program:
    """A compiled task: its setup and its instructions, in order."""

    setup: Setup
    instructions: tuple[Instruction, ...]
    force_unit: tuple[str, float] = ("N", 1.0)
    """The unit the script wrote forces in, and its size in N (for listings and plots)."""
    length_unit: tuple[str, float] = ("m", 1.0)
    file: str = "<script>"
