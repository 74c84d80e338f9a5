"""The checks a script must pass before anything moves, and their parameters.

The checks run inside the compiler's single pass (names, units and limits
depend on the mode a script has built up so far); ``check(script)`` runs that
pass and returns every diagnostic without raising.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable

from cosmos_lang import syntax as S  # noqa: N812 - short, like the paper's symbols
from cosmos_lang.errors import Diagnostic
from runtime.instructions import JOINT_LIMITS_DEG, Sensor
from runtime.sensors import sensor_spec  # pure data (no simulator): light to import

PHYSICS_RATE_HZ = 2000
"""The plant's physics rate; the servo rate must divide it."""

SENSOR_RANGE_N: dict[Sensor, float] = {k: sensor_spec(k).range_N for k in Sensor}
"""Measuring range of each force sensor (puma560.md, section 8), as the plant defines it."""
SENSOR_TORQUE_RANGE_NM: dict[Sensor, float] = {k: sensor_spec(k).torque_range_Nm for k in Sensor}
"""Torque range of each sensor, as the plant defines it (force range × 0.05 m, not published)."""
JOINT_LIMITS = JOINT_LIMITS_DEG
"""(lower, upper) of joints 1..6 in degrees (the MATLAB model's), for ``move joints``."""


def servo_rate_choices() -> tuple[int, ...]:
    """Servo rates that divide the physics rate (10 Hz and up)."""
    return tuple(r for r in range(PHYSICS_RATE_HZ, 9, -1) if PHYSICS_RATE_HZ % r == 0)


def dynamics_rate_choices(servo_hz: float) -> tuple[int, ...]:
    """Dynamics rates that divide the servo rate (1 Hz and up)."""
    s = round(servo_hz)
    return tuple(r for r in range(s, 0, -1) if s % r == 0)


def divides(rate_hz: float, base_hz: float) -> bool:
    """Whether ``rate_hz`` (1 Hz and up) divides ``base_hz`` a whole number of times."""
    if not (math.isfinite(rate_hz) and 1.0 <= rate_hz <= base_hz):
        return False
    n = base_hz / rate_hz
    return abs(n - round(n)) < 1e-9 and round(n) >= 1


def did_you_mean(word: str, choices: Iterable[str]) -> str | None:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"did you mean '{close[0]}'?" if close else None


def check(script: S.Script) -> list[Diagnostic]:
    """Every error and warning of a parsed script, in source order (never raises for them)."""
    from cosmos_lang.compiler import Compiler  # the checks live in the compiler's pass

    return Compiler(script.file).analyse(script)
