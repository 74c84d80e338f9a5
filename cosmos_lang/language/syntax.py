"""The typed syntax tree of the task language (frozen value objects).

Every node carries the ``Span`` of the text it came from. Expressions are not
evaluated here: units and names are resolved by the checker (cosmos_lang/language/check/).
"""

from __future__ import annotations

from dataclasses import dataclass

from cosmos_lang.language.errors import Span

STATEMENT_WORDS: tuple[str, ...] = (
    "sensor", "robot", "rates", "gains", "frame", "limit", "speed", "move", "home", "contact",
    "force", "torque", "free", "wait", "let", "repeat", "proc", "posture", "scene", "tool",
    "search",
)  # fmt: skip
"""The words a statement can start with (for 'did you mean'; no procedure takes one)."""

# --- expressions --------------------------------------------------------------


@dataclass(frozen=True)
class Number:
    value: float
    span: Span


@dataclass(frozen=True)
class QuantityLit:
    """A number written with its unit, e.g. ``-20oz`` (the sign is a ``Neg``)."""

    value: float
    unit: str
    span: Span


@dataclass(frozen=True)
class BadQuantity:
    """A number followed by letters that are no unit (``20kg``): reported by the checker."""

    text: str
    span: Span


@dataclass(frozen=True)
class Name:
    name: str
    span: Span


@dataclass(frozen=True)
class Neg:
    operand: Expr
    span: Span


@dataclass(frozen=True)
class BinOp:
    op: str
    """One of + - * /."""
    left: Expr
    right: Expr
    span: Span


Expr = Number | QuantityLit | BadQuantity | Name | Neg | BinOp


@dataclass(frozen=True)
class Vector:
    items: tuple[Expr, ...]
    span: Span


# --- clauses ------------------------------------------------------------------


@dataclass(frozen=True)
class Pace:
    """``at SPEED`` (kind "at") or ``in TIME`` (kind "in")."""

    kind: str
    value: Expr
    span: Span


@dataclass(frozen=True)
class CondContact:
    span: Span


@dataclass(frozen=True)
class CondSettled:
    span: Span


@dataclass(frozen=True)
class CondCompare:
    """``force z < -30oz``; quantity is "force", "torque", "position" or "moved" (the
    displacement since the statement began)."""

    quantity: str
    axis: str
    op: str
    value: Expr
    span: Span
    axis_span: Span | None = None


Cond = CondContact | CondSettled | CondCompare


@dataclass(frozen=True)
class Until:
    conds: tuple[Cond, ...]
    timeout: Expr | None
    span: Span


@dataclass(frozen=True)
class For:
    time: Expr
    span: Span


Ending = For | Until


@dataclass(frozen=True)
class Rotation:
    axis: str
    angle: Expr
    span: Span
    axis_span: Span | None = None


# --- statements -----------------------------------------------------------------


@dataclass(frozen=True)
class SensorStmt:
    sensor: str
    name_span: Span
    span: Span


@dataclass(frozen=True)
class RobotStmt:
    robot: str
    """A built-in arm's name, or a descriptor's path as written (quotes removed)."""
    is_path: bool
    name_span: Span
    span: Span


@dataclass(frozen=True)
class SceneParam:
    """``dx 2mm`` in a ``scene`` statement: a parameter's name and its value."""

    name: str
    name_span: Span
    value: Expr


@dataclass(frozen=True)
class SceneStmt:
    """``scene NAME [KEY VALUE ...]`` or ``scene FILE.toml``: what the tool touches."""

    scene: str
    """A built-in scene's name, or a scene file's path as written (quotes removed)."""
    is_path: bool
    name_span: Span
    params: tuple[SceneParam, ...]
    span: Span


@dataclass(frozen=True)
class ToolStmt:
    """``tool round | peg | face``: what the tool touches with."""

    tool: str
    name_span: Span
    span: Span


@dataclass(frozen=True)
class PostureStmt:
    """``posture joints (q1, ..., qn) UNIT``: the null-space posture of a redundant arm."""

    angles: Vector
    unit: str
    unit_span: Span
    span: Span


@dataclass(frozen=True)
class RatesStmt:
    items: tuple[tuple[str, Expr], ...]
    """("servo" | "dynamics", rate)."""
    span: Span


@dataclass(frozen=True)
class GainsStmt:
    group: str
    group_span: Span
    items: tuple[tuple[str, Span, Expr], ...]
    span: Span


@dataclass(frozen=True)
class FrameStmt:
    which: str
    """'force' or 'torque' (as written; checked by the checker)."""
    which_span: Span
    rotations: tuple[Rotation, ...]
    """Empty for ``base``."""
    matrix: tuple[Vector, Vector, Vector] | None
    span: Span
    follow: str | None = None
    """What the frame follows, as written (``frame force normal``: 'normal'; checked by
    the checker); None for a fixed frame."""
    follow_span: Span | None = None
    rate: Expr | None = None
    """``at RATE``: the bound on a following frame's rate of rotation."""


@dataclass(frozen=True)
class LimitStmt:
    what: str
    what_span: Span
    value: Expr
    span: Span


@dataclass(frozen=True)
class SpeedStmt:
    value: Expr
    span: Span


@dataclass(frozen=True)
class MoveStmt:
    """Bare ``move`` when ``axis`` is None; else ``move AXIS DISTANCE [pace] [ending]``."""

    axis: str | None
    distance: Expr | None
    pace: Pace | None
    ending: Ending | None
    span: Span


@dataclass(frozen=True)
class MoveToStmt:
    position: Vector
    unit: str
    unit_span: Span
    orient: Vector | None
    orient_unit: str | None
    orient_unit_span: Span | None
    pace: Pace | None
    span: Span


@dataclass(frozen=True)
class MoveJointsStmt:
    angles: Vector
    unit: str
    unit_span: Span
    pace: Pace | None
    span: Span


@dataclass(frozen=True)
class HomeStmt:
    pace: Pace | None
    span: Span


@dataclass(frozen=True)
class ContactStmt:
    axis: str
    velocity: Expr | None
    damping: bool
    damping_time: Expr | None
    within: Expr | None
    span: Span
    axis_span: Span | None = None


@dataclass(frozen=True)
class ForceStmt:
    """``force AXIS VALUE`` (kind "force") or ``torque AXIS VALUE`` (kind "torque")."""

    kind: str
    axis: str
    axis_span: Span
    value: Expr
    ending: Ending | None
    span: Span


@dataclass(frozen=True)
class FreeStmt:
    axes: tuple[str, ...]
    ending: Ending | None
    span: Span


@dataclass(frozen=True)
class WaitStmt:
    time: Expr | None
    until: Until | None
    span: Span


@dataclass(frozen=True)
class SearchStmt:
    """``search PATTERN R pitch P [at V] until ...`` (the pattern as written: 'spiral')."""

    pattern: str
    pattern_span: Span
    radius: Expr
    pitch: Expr
    speed: Expr | None
    until: Until
    span: Span


@dataclass(frozen=True)
class LetStmt:
    name: str
    name_span: Span
    value: Expr
    span: Span


@dataclass(frozen=True)
class RepeatStmt:
    count: Expr
    body: tuple[Stmt, ...]
    span: Span


@dataclass(frozen=True)
class ProcStmt:
    name: str
    name_span: Span
    params: tuple[str, ...]
    body: tuple[Stmt, ...]
    span: Span


@dataclass(frozen=True)
class CallStmt:
    name: str
    name_span: Span
    args: tuple[Expr, ...]
    span: Span


Stmt = (
    SensorStmt
    | RobotStmt
    | SceneStmt
    | ToolStmt
    | PostureStmt
    | RatesStmt
    | GainsStmt
    | FrameStmt
    | LimitStmt
    | SpeedStmt
    | MoveStmt
    | MoveToStmt
    | MoveJointsStmt
    | HomeStmt
    | ContactStmt
    | ForceStmt
    | FreeStmt
    | WaitStmt
    | SearchStmt
    | LetStmt
    | RepeatStmt
    | ProcStmt
    | CallStmt
)


@dataclass(frozen=True)
class Script:
    statements: tuple[Stmt, ...]
    file: str
    text: str
    partial: bool = False
    """True when some statements did not parse and were left out (``parser.parse_partial``):
    the checker then checks what is left, for the errors to be reported together."""
    unresolved: frozenset[str] = frozenset()
    """Names (bindings, procedures) and setting words (``sensor``) defined by statements
    that did not parse: the checker reports nothing that only follows from them."""
