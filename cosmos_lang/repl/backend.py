"""What the REPL's prompt layer (repl.py) needs from a session, and what it gets back.

Its own module so that the prompt layer and the session adapter (repl_session.py)
both import it and neither imports the other at module level.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Protocol

from cosmos_lang.repl.reader import SessionNames
from runtime.instructions import IDENTITY3, AxisMode, Mat3

# --- what the prompt layer needs from a session ---------------------------------


class Outcome(str, Enum):
    OK = "ok"
    COMPILE_ERROR = "compile_error"
    FAULT = "fault"
    INTERRUPTED = "interrupted"


@dataclass(frozen=True)
class StatementResult:
    """What one executed statement did. ``message`` is the rendered diagnostic
    (with caret) or the fault text; ``warnings`` the compiler's warnings."""

    outcome: Outcome
    message: str = ""
    warnings: str = ""
    saved: str | None = None
    """For a statement that did not succeed: what ``:save`` writes in its place
    (e.g. a comment and the statement that reproduces the safe stop's mode)."""

    @property
    def ok(self) -> bool:
        return self.outcome is Outcome.OK


Vec3 = tuple[float, float, float]
Vec6 = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class ArmState:
    """A snapshot of the live arm for ``:state`` (SI, base frame)."""

    t_s: float
    position_m: Vec3
    """Tool point, base frame."""
    rpy_rad: Vec3
    """Tool orientation: roll, pitch, yaw about base x, y, z (R = Rz Ry Rx)."""
    q_rad: tuple[float, ...]
    """Joint angles, one per joint of the arm (rad)."""
    force_N: Vec6
    """Sensed force and torque, base frame, exerted by the tool on the environment."""
    modes: tuple[AxisMode, ...] = (AxisMode.POSITION,) * 6
    """Task-frame axis modes of the specification in force (Σ of eq. 12–17)."""
    force_desired_N: Vec6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    """F_d, base frame."""
    S_f: Mat3 = IDENTITY3
    S_tau: Mat3 = IDENTITY3
    force_unit: str = "N"
    length_unit: str = "m"
    sensor: str = "finger"
    robot: str = "puma560"
    """The arm's name (or descriptor path), as ``runtime.robots.get`` takes it."""
    status: str = "holding"
    """In words: holding, or held after a fault/interrupt (and why)."""


class Backend(Protocol):
    """The session as the prompt layer drives it."""

    def execute(
        self, text: str, *, file: str, first_line: int, report: Callable[[str], None]
    ) -> StatementResult:
        """Compile ``text`` and run it on the live arm. ``first_line`` is the
        line number the text starts at (for diagnostics); ``report`` gets one
        line per completed instruction. Never raises for a user's mistake."""
        ...

    def request_interrupt(self) -> None:
        """Ask the running statement to stop and hold (called from a signal handler)."""
        ...

    def arm_state(self) -> ArmState: ...

    def listing(self) -> str | None:
        """The listing of the last statement's instructions (None before any)."""
        ...

    def write_plot(self, path: Path) -> None: ...

    def write_trace(self, path: Path) -> None: ...

    def script_header(self) -> str:
        """The comment lines a ``:save``d script starts with (what saved it, and the
        ``replay_command``)."""
        ...

    def replay_command(self, file: str) -> str:
        """The `cosmos run` command that replays ``file`` as this session ran: with the
        session's options (the arm, the sensor, the rates, the plant's knobs)."""
        ...

    def reset(self) -> None: ...

    def names(self) -> SessionNames: ...

    def status_line(self) -> str:
        """A one-line summary of the live arm for the prompt's bottom toolbar."""
        ...
