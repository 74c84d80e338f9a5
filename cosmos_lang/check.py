"""The checks a script must pass before anything moves, and their parameters.

The checks run inside the compiler's single pass (names, units and limits
depend on the mode a script has built up so far); ``check(script)`` runs that
pass and returns every diagnostic without raising.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

from cosmos_lang import syntax as S  # noqa: N812 - short, like the paper's symbols
from cosmos_lang.errors import Diagnostic
from runtime import robots
from runtime.instructions import Sensor
from runtime.rates import (  # noqa: F401 - the checks' rate rules, re-exported
    PHYSICS_RATE_HZ,
    divides,
    dynamics_rate_choices,
    servo_rate_choices,
)
from runtime.sensors import sensor_spec  # pure data (no simulator): light to import

SENSOR_RANGE_N: dict[Sensor, float] = {k: sensor_spec(k).range_N for k in Sensor}
"""Measuring range of each force sensor (puma560.md, section 8), as the plant defines it."""
SENSOR_TORQUE_RANGE_NM: dict[Sensor, float] = {k: sensor_spec(k).torque_range_Nm for k in Sensor}
"""Torque range of each sensor, as the plant defines it (force range × 0.05 m, not published)."""
JOINT_LIMITS: tuple[tuple[float, float], ...] = tuple(
    zip(robots.PUMA560.lower_deg, robots.PUMA560.upper_deg, strict=True))
"""(lower, upper) of the default arm's joints in degrees, for ``move joints``."""


def did_you_mean(word: str, choices: Iterable[str]) -> str | None:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"did you mean '{close[0]}'?" if close else None


def check(script: S.Script) -> list[Diagnostic]:
    """Every error and warning of a parsed script, in source order (never raises for them)."""
    from cosmos_lang.compiler import Compiler  # the checks live in the compiler's pass

    return Compiler(script.file).analyse(script)
