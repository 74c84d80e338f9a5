"""The checked tree: what the checker (cosmos_lang/language/check/) hands the code generator.

One node per motion-making statement, in execution order: ``repeat`` unrolled,
procedure calls expanded, every expression evaluated to SI, every name, unit, range
and limit already checked. The code generator (cosmos_lang/language/codegen.py) turns
the nodes into instructions without checking anything again; it owns only the *mode*
(which axes are position, force or free controlled, the set-points and the frames).

Axes are indices 0..5 (``x y z rx ry rz``) of the task frame in force when the node
runs; lengths in m, angles in rad, forces in N, torques in N·m, times in s.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from runtime.instructions import Gains, Kind, Limits, Mat3, Source


def exact_zeros(v: Iterable[float]) -> tuple[float, ...]:
    """The components as floats, those under 1e-15 in magnitude exactly 0.0: a direction
    or frame computed with trigonometry leaves 1e-17s, which would make listings and
    instruction equality depend on rounding."""
    return tuple(0.0 if abs(float(x)) < 1e-15 else float(x) for x in v)


@dataclass(frozen=True)
class Context:
    """The settings in force at a statement (the checker owns them)."""

    source: Source
    gains: Gains
    limits: Limits
    posture_rad: tuple[float, ...] | None
    in_contact: bool
    """Some axis touches a surface once the statement's own contact change is made
    (a free axis then is a compliant one, in the force phase)."""


# --- endings ----------------------------------------------------------------------


@dataclass(frozen=True)
class Cond:
    """``QUANTITY AXIS OP VALUE``; quantity "force", "torque", "position" or "moved" (the
    displacement along the axis since the statement began: m, or rad about a rotation)."""

    quantity: str
    axis: int
    op: str
    value: float


@dataclass(frozen=True)
class EndFor:
    duration_s: float


@dataclass(frozen=True)
class EndUntil:
    conds: tuple[Cond, ...]
    settled: bool
    contact: bool
    """``until contact`` (the statement gives the direction)."""
    timeout_s: float | None
    """The written timeout or the statement's default (None: no timeout)."""


End = EndFor | EndUntil


# --- statements ---------------------------------------------------------------------


@dataclass(frozen=True)
class SetFrame:
    which: str
    """'force' or 'torque'."""
    S: Mat3
    """Rows: the frame's axes in the base frame."""


@dataclass(frozen=True)
class FollowFrame:
    """``frame force|torque tool|normal|motion [at RATE]``: the frame follows the task."""

    which: str
    """'force' or 'torque'."""
    rule: str
    """'tool', 'normal' or 'motion' (``runtime.instructions.FrameRule``)."""
    max_rate_rad_s: float
    """The bound on its rate of rotation."""


@dataclass(frozen=True)
class Stop:
    """Bare ``move``: every axis position-controlled, hold the pose."""

    ctx: Context


@dataclass(frozen=True)
class MoveAxis:
    ctx: Context
    axis: int
    distance: float
    """m, or rad for a rotation."""
    speed_m_s: float | None
    duration_s: float | None
    ending: End | None


@dataclass(frozen=True)
class MoveTo:
    ctx: Context
    position_m: tuple[float, float, float]
    rpy_rad: tuple[float, float, float] | None
    speed_m_s: float | None
    duration_s: float | None


@dataclass(frozen=True)
class MoveJointsTo:
    ctx: Context
    kind: Kind
    """``Kind.MOVE_JOINTS`` or ``Kind.HOME``."""
    q_rad: tuple[float, ...]
    duration_s: float | None


@dataclass(frozen=True)
class MakeContact:
    ctx: Context
    axis: int
    velocity_m_s: float
    """Signed: the sign gives the approach direction along the axis."""
    travel_m: float
    damping_s: float | None
    """The impact phase's duration (``with damping``), None without."""
    preload_N: float


@dataclass(frozen=True)
class SetForce:
    ctx: Context
    axis: int
    value: float
    """N along x y z, N·m about rx ry rz."""
    ending: End | None


@dataclass(frozen=True)
class Free:
    ctx: Context
    axes: tuple[int, ...]
    ending: End | None


@dataclass(frozen=True)
class Wait:
    ctx: Context
    ending: End


@dataclass(frozen=True)
class Search:
    """``search spiral R pitch P [at V] until ...``: a spiral in the plane of the two
    position-controlled task axes ``plane`` (translations) orthogonal to the force axis."""

    ctx: Context
    radius_m: float
    pitch_m: float
    speed_m_s: float
    plane: tuple[int, int]
    ending: EndUntil


Node = (SetFrame | FollowFrame | Stop | MoveAxis | MoveTo | MoveJointsTo | MakeContact | SetForce
        | Free | Wait | Search)
