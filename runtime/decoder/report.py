"""What the decoder reports: how an instruction ended (``Ending``, ``Outcome``), the force
axes that ended off their set-point (``OffSetpoint``), and the words of its faults."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

from runtime.instructions import Condition, Instruction, Quantity, axis_words


class Ending(str, Enum):
    """How an instruction ended."""

    REACHED = "reached"
    DURATION = "duration"
    CONTACT = "contact"
    SETTLED = "settled"
    UNTIL = "until"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class OffSetpoint:
    """One force-controlled axis that ended off its set-point: the mean of the last 50
    ms (``settle_ticks``) further from F_d than ``settle_tolerance``."""

    line: int
    text: str
    axis: str
    """The task axis in words: ``z``, ``rz``, or a tilted frame's ``(0.00, 0.34, -0.94)``."""
    got: float
    want: float
    tolerance: float
    unit: str
    """``N`` or ``N·m``."""
    ended: str
    mean_abs_error: float = 0.0
    """The mean |F − F_d| over the same window: over ``OFF_RINGING`` × the tolerance the
    force rings about its set-point (its mean may be on it)."""

    @property
    def ringing(self) -> bool:
        return self.mean_abs_error > OFF_RINGING * self.tolerance

    def words(self) -> str:
        rings = (f"; it rings: mean |F − F_d| {self.mean_abs_error:.3g} {self.unit}"
                 if self.ringing else "")
        return (f"line {self.line} ({self.text}) ended ({self.ended}) with {self.axis} at "
                f"{self.got:.3g} {self.unit}, wanted {self.want:.3g} {self.unit} "
                f"(tolerance {self.tolerance:.3g} {self.unit}{rings})")


OFF_RINGING = 2.0
"""A force whose mean |F − F_d| over the last 50 ms exceeds this × the settle tolerance is
off its set-point even when its mean is on it (a press ringing ±35 N about its −22 N
set-point has its mean on it)."""


@dataclass(frozen=True)
class Outcome:
    """What happened to one instruction (for the CLI's progress line and tests)."""

    index: int
    instruction: Instruction
    ended: Ending
    start_s: float
    end_s: float
    ticks: int
    force_end_N: tuple[float, ...]
    """Sensed force/torque at the end, base frame (N, N·m)."""
    peak_force_N: float
    """Largest |F_s| (translational, N) seen during the instruction."""
    pose_error_m: float
    """|Ω (x_d − x)| on the translations at the end (m)."""
    contact_time_s: float | None = None
    """Simulated time the contact was detected (approach) or the instruction began (impact)."""
    travel_m: float | None = None
    """Approach: measured travel along the approach direction (m)."""
    stretched: bool = False
    """A requested move duration was too short for the limits and was lengthened."""
    ramp_from_N: tuple[float, ...] | None = None
    """Smooth takeover: the desired force the ramp started from (base frame)."""
    off_setpoint: tuple[OffSetpoint, ...] = ()
    """A force/free/torque instruction that ended (duration, settled, timeout) with a
    force-controlled axis off its set-point beyond the settle tolerance."""
    pose_error_rad: float = 0.0
    """|log(R_d Rᵀ)| on the position-controlled rotations at the end (rad)."""
    settling: bool = False
    """A settling move, or a hold going on settling one (``runtime.rules.ReachRule``): judged
    to the fine reach tolerance; a ``pose_error_m`` over it means its allowance ran out
    first."""

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


OnInstruction = Callable[[Instruction, Outcome], None]


def condition_words(c: Condition) -> str:
    """An ``until`` condition in words: ``force z < -8.34 N``, ``position x > 460 mm``."""
    q = "force" if c.quantity is Quantity.FORCE else (
        "moved" if c.quantity is Quantity.MOVED else "position")
    d = np.asarray(c.direction)
    rot = bool(np.any(np.abs(d[3:]) > 0.0)) and not bool(np.any(np.abs(d[:3]) > 0.0))
    if c.quantity is Quantity.FORCE:
        unit = "N·m" if rot else "N"
        q = "torque" if rot else "force"
        value = f"{c.value:.3g} {unit}"
    else:
        value = f"{c.value:.4g} rad" if rot else f"{c.value * 1e3:.4g} mm"
    return f"{q} {axis_words(d)} {c.op} {value}"



def timeout_words(instr: Instruction) -> str:
    """What did not happen within an instruction's timeout, in words (its fault)."""
    term = instr.termination
    t = f"{term.timeout_s:.3g} s"
    if term.until:
        conds = " or ".join(condition_words(c) for c in term.until)
        return f"timeout: {conds} did not happen within {t}"
    if term.contact is not None:
        return f"timeout: no contact within {t}"
    if term.on_settled:
        return f"timeout: not settled within {t}"
    return f"timeout after {t}"


def not_found_words(instr: Instruction, radius_m: float) -> str:
    """A search that ended its spiral with none of its conditions met, in words."""
    conds = " or ".join(condition_words(c) for c in instr.termination.until)
    return (f"search: {conds or 'its condition'} did not happen within the spiral of "
            f"radius {radius_m * 1e3:.3g} mm")
