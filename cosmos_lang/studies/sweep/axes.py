"""A sweep's axes: the built-in ones and the grammar of an axis's values.

    press=-10oz,-20oz,-40oz      a list (a script's ``let``: any value of the language)
    kf=1..10:5                   5 values evenly from 1 to 10 (both included)
    kf=1..100:5:log              5 values geometrically from 1 to 100
    seed=0..9                    whole numbers 0 to 9

The built-in axes are the plant knobs of ``runtime.knobs`` (rates, sensor, arm, scene,
tool, static friction, friction, latency, noise, stiffnesses, the plant mismatches, the
dead band, the torque loop), the scene's parameters (``scene.KEY``: ``scene.dx=-2mm..2mm:5``,
each value with its unit, as ``--scene-param`` takes it) and the servo gains of every
instruction; any other name is a script's top-level let (``let.NAME`` if the name is
also a built-in axis).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

from cosmos_lang.language.params import suggest
from runtime.errors import CosmosError

Value = float | int | str


class SweepError(CosmosError):
    """A bad sweep: an unknown axis, a bad value, a folder holding another sweep."""


@dataclass(frozen=True)
class AxisInfo:
    """A built-in axis: where its value goes and what it may be."""

    target: Literal["option", "gains", "scene"]
    """``option``: a ``SessionOptions`` field (a plant knob, ``runtime.knobs``); ``gains``:
    every instruction's ``Gains`` field; ``scene``: a parameter of the scene (``field``
    its name), its values the language's texts (``2mm``), as ``--scene-param`` takes
    them."""
    field: str
    kind: Literal["float", "int", "choice"]
    help: str
    units: tuple[str, ...] = ()
    """Unit suffixes a value may carry (all mean the axis's own unit)."""
    choices: tuple[str, ...] = ()
    low: float | None = None
    """Smallest value allowed (inclusive)."""
    positive: bool = False
    below: float | None = None
    """Values must be below this (exclusive)."""


def _gains_axes() -> dict[str, AxisInfo]:
    from runtime.gains import FORCE_LAWS

    words = {"kp_pos": "position stiffness gain, 1/s²", "kv_pos": "position damping, 1/s",
             "kp_ori": "orientation stiffness gain, 1/s²", "kv_ori": "orientation damping, 1/s",
             "kf": "force gain k_f (eq. 22), dimensionless",
             "kv_force": "force-loop damping, 1/s", "ki_force": "force integral gain, 1/s",
             "kv_impact": "impact damping (eq. 24), 1/s"}
    out = {k: AxisInfo("gains", k, "float", v, low=0.0) for k, v in words.items()}
    out["force_law"] = AxisInfo("gains", "force_law", "choice", "the force law",
                                choices=tuple(FORCE_LAWS))
    return out


def _axes() -> dict[str, AxisInfo]:
    from runtime.knobs import KNOBS

    a = {k.name: AxisInfo("option", k.field, k.kind, k.what, k.units, k.choices, k.low,
                          k.positive, k.below) for k in KNOBS.values() if k.kind != "param"}
    a.update(_gains_axes())
    return a


SCENE_PREFIX = "scene."
"""``scene.KEY``: the scene's parameter KEY (the ``scene_param`` knob's axes)."""
_SCENE_UNITS = ("mm", "cm", "m", "in", "deg", "rad")
"""The units a scene parameter is written in (its dimension is the scene's to say)."""


def scene_axis(name: str) -> AxisInfo | None:
    """The axis of the scene's parameter ``scene.KEY`` (None for another name); whether
    KEY is a parameter of the scenes the sweep runs is the validation's to say."""
    if not name.startswith(SCENE_PREFIX) or len(name) == len(SCENE_PREFIX):
        return None
    from runtime.knobs import KNOBS

    return AxisInfo("scene", name[len(SCENE_PREFIX):], "float", KNOBS["scene_param"].what,
                    _SCENE_UNITS)


_AXES: dict[str, AxisInfo] | None = None


def builtin_axes() -> dict[str, AxisInfo]:
    """The built-in axes by name (computed once)."""
    global _AXES
    if _AXES is None:
        _AXES = _axes()
    return _AXES


@dataclass(frozen=True)
class Axis:
    """One axis of a sweep: its name, its values and how to sample it."""

    name: str
    values: tuple[Value, ...]
    text: str
    """As the user wrote it (``1..10:5``)."""
    info: AxisInfo | None = None
    """None: a script's let."""
    interval: tuple[float, float, str, bool] | None = None
    """For random sampling: (low, high, unit, log) of a range."""

    @property
    def is_let(self) -> bool:
        return self.info is None

    @property
    def is_text(self) -> bool:
        """Its values are the language's texts (``-20oz``, ``2mm``): a let's, a scene
        parameter's."""
        return self.info is None or self.info.target == "scene"

    @property
    def let_name(self) -> str:
        return self.name[4:] if self.name.startswith("let.") else self.name


_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_QTY = re.compile(rf"^\s*({_NUM})\s*([A-Za-z][A-Za-z/*]*)?\s*$")
_RANGE = re.compile(r"^(?P<a>[^:]+?)\.\.(?P<b>[^:]+?)(?::(?P<n>[^:]+))?(?::(?P<log>log))?$")


def quantity(text: str, where: str) -> tuple[float, str]:
    """(number, unit suffix) of ``text`` (``SweepError`` if it is not one)."""
    m = _QTY.match(text)
    if not m:
        raise SweepError(f"{where}: {text.strip()!r} is not a number (with an optional unit)")
    return float(m.group(1)), m.group(2) or ""


def format_value(v: float, unit: str) -> str:
    """A number and its unit as a let's value (``-20oz``)."""
    return f"{v:.10g}{unit}"


def _expand(text: str, where: str, integer: bool, random: bool = False
            ) -> tuple[list[tuple[float, str]] | None, tuple[float, float, str, bool] | None]:
    """A range's values (number, unit) and its interval; (None, None) if not a range."""
    m = _RANGE.match(text.strip())
    if not m or "," in text:
        return None, None
    a, ua = quantity(m["a"], where)
    b, ub = quantity(m["b"], where)
    if ua and ub and ua != ub:
        raise SweepError(f"{where}: the ends of {text!r} are in different units ({ua}, {ub})")
    unit = ua or ub
    log = m["log"] is not None
    if log and (a <= 0 or b <= 0):
        raise SweepError(f"{where}: a log range needs both ends > 0, got {text!r}")
    if m["n"] is None and random:  # an interval to draw from: its ends stand for it
        return [(a, unit), (b, unit)], (min(a, b), max(a, b), unit, log)
    if m["n"] is None:
        if log or a != int(a) or b != int(b) or b < a:
            raise SweepError(f"{where}: {text!r}: a range without a count is whole numbers "
                             "up from the first (e.g. 0..9); else give the count, a..b:n")
        if b - a >= 100_000:
            raise SweepError(f"{where}: {text!r} has too many values")
        return [(float(v), unit) for v in range(int(a), int(b) + 1)], (a, b, unit, False)
    try:
        n = int(m["n"])
    except ValueError:
        raise SweepError(f"{where}: the count in {text!r} must be a whole number") from None
    if n < 1 or n > 100_000:
        raise SweepError(f"{where}: the count in {text!r} must be 1 to 100000")
    if n == 1:
        vals = [a]
    elif log:
        vals = [a * (b / a) ** (i / (n - 1)) for i in range(n)]
    else:
        vals = [a + (b - a) * i / (n - 1) for i in range(n)]
    if integer:
        vals = [float(round(v)) for v in vals]
    return [(v, unit) for v in vals], (a, b, unit, log)


def parse_axis(name: str, spec: str | Sequence[Value], lets: Sequence[str],
               random: bool = False) -> Axis:
    """One axis from its name and its values (``"1..10:5"``, ``"a,b,c"`` or a list)."""
    builtin = builtin_axes()
    where = f"--param {name}"
    info: AxisInfo | None = None
    if name.startswith("let."):
        if name[4:] not in lets:
            raise SweepError(f"{where}: the script has no top-level 'let {name[4:]}'"
                             f"{suggest(name[4:], list(lets))}")
    elif name in builtin:
        info = builtin[name]
    elif (info := scene_axis(name)) is not None:
        pass
    elif name not in lets:
        known = sorted(builtin) + [n for n in lets if n not in builtin]
        lets_words = ", ".join(lets) if lets else "none"
        raise SweepError(f"{where}: no such axis{suggest(name, known)}; the script's lets: "
                         f"{lets_words}; built-in: {', '.join(sorted(builtin))}, "
                         f"{SCENE_PREFIX}KEY (the scene's parameters)")
    text = spec if isinstance(spec, str) else ",".join(str(v) for v in spec)
    integer = info is not None and info.kind == "int"
    pieces: list[tuple[float, str]] | None = None
    interval = None
    if isinstance(spec, str) and (info is None or info.kind != "choice"):
        pieces, interval = _expand(spec, where, integer, random)
    raw: list[Any]
    text_values = info is None or info.target == "scene"
    if pieces is not None:
        raw = ([format_value(v, u) for v, u in pieces] if text_values
               else [(v, u) for v, u in pieces])
    elif isinstance(spec, str):
        raw = [p.strip() for p in spec.split(",")]
    else:
        raw = list(spec)
    if not raw or any(isinstance(r, str) and not r for r in raw):
        raise SweepError(f"{where}: empty value in {text!r}")
    if info is not None and info.target == "scene":
        values: tuple[Value, ...] = tuple(_scene_value(info, r, where) for r in raw)
    elif info is not None:
        values = tuple(_value(info, r, where) for r in raw)
    else:
        values = tuple(str(r) for r in raw)
    if len(set(values)) != len(values):
        raise SweepError(f"{where}: {text!r} repeats a value")
    return Axis(name, values, text, info, interval)


def _scene_value(info: AxisInfo, raw: Any, where: str) -> str:
    """A scene parameter's value: a number with its unit, as the language writes it (its
    dimension and range are checked against the scene by the compiler)."""
    text = str(raw).strip()
    v, unit = quantity(text, where)
    if not unit:
        raise SweepError(f"{where}: {text!r}: give its unit, e.g. {where.split()[-1]}="
                         f"{format_value(v, 'mm')} (the parameters' units: `cosmos scenes`)")
    if unit not in info.units:
        raise SweepError(f"{where}: {text!r}: a scene parameter is a length or an angle "
                         f"({', '.join(info.units)})")
    if not math.isfinite(v):
        raise SweepError(f"{where}: {v} is not finite")
    return format_value(v, unit)


def _value(info: AxisInfo, raw: Any, where: str) -> Value:
    if info.kind == "choice":
        s = str(raw).strip()
        if isinstance(raw, bool):
            s = "on" if raw else "off"
        if s not in info.choices:
            raise SweepError(f"{where}: {s!r} is not one of {', '.join(info.choices)}"
                             f"{suggest(s, info.choices)}")
        return s
    if isinstance(raw, tuple):
        v, unit = raw
    elif isinstance(raw, int | float) and not isinstance(raw, bool):
        v, unit = float(raw), ""
    else:
        v, unit = quantity(str(raw), where)
    if unit and unit not in info.units:
        want = f"in {', '.join(info.units)}" if info.units else "a bare number"
        shown = raw if not isinstance(raw, tuple) else format_value(*raw)
        raise SweepError(f"{where}: {shown!r}: the {info.help} is {want}")
    if not math.isfinite(v):
        raise SweepError(f"{where}: {v} is not finite")
    if info.kind == "int":
        if v != int(v):
            raise SweepError(f"{where}: {v:g} is not a whole number ({info.help})")
        v = int(v)
    if info.positive and not v > 0:
        raise SweepError(f"{where}: {v:g}: the {info.help} must be > 0")
    if info.low is not None and v < info.low:
        raise SweepError(f"{where}: {v:g}: the {info.help} must be >= {info.low:g}")
    if info.below is not None and not v < info.below:
        raise SweepError(f"{where}: {v:g}: the {info.help} must be < {info.below:g}")
    return v
