"""The plant knobs: the settings of the simulated arm and its loop chosen outside the script.

One row per knob (``KNOBS``, by name): its field of ``runtime.plant.PlantConfig`` or
``runtime.simulation.SimConfig``, its kind and unit, the values it may take, its words,
its `cosmos run` option and its `cosmos sweep` axis. The command line's options, the
sweep's built-in axes and the session's configuration (``config_kwargs``) are all built
from this table, and cosmos_lang's ``SessionOptions`` carries each knob under its field's
name; so a new knob is a row here and its field in the config (``PlantConfig`` keeps the
last word on what it accepts: tests/runtime/test_knobs.py holds the two together).

Light on purpose (no mujoco, no pinocchio): the command line's parser is built from it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from runtime import robots, scenes
from runtime.instructions import Sensor
from runtime.sensors import TOOL_ENDS

Kind = Literal["float", "int", "choice", "param"]
"""``param``: ``KEY=VALUE`` pairs, the option repeatable (``--scene-param``); the sweep's
axes are ``PREFIX.KEY`` (``Knob.axis``)."""


class KnobValueError(ValueError):
    """A value a knob does not take (its words fit after the option's name)."""


@dataclass(frozen=True)
class Knob:
    """One setting of the plant or of its loop (see the module docstring)."""

    name: str
    """Its name: the sweep's axis (``--param NAME=...``) and the Python API's keyword."""
    field: str
    """Its field of ``PlantConfig`` or ``SimConfig`` (``config``), and of ``SessionOptions``."""
    config: Literal["plant", "sim"]
    kind: Kind
    what: str
    """What it is, with its unit (the axes table, the sweep's messages)."""
    help: str
    """The help of its `cosmos run` option (with its default)."""
    flag: str | None = None
    """Its `cosmos run` option; None: a sweep axis (and an API keyword) only."""
    metavar: str | None = None
    units: tuple[str, ...] = ()
    """Unit suffixes a value may carry (each means the knob's own, SI unit)."""
    choices: tuple[str, ...] = ()
    values: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    """A choice's value in the configuration (none given: the choice's text)."""
    positive: bool = False
    """Values must be > 0."""
    low: float | None = None
    """Smallest value allowed (inclusive)."""
    below: float | None = None
    """Values must be below this (exclusive)."""
    setup: bool = False
    """The script's setup may set it too (``sensor``, ``robot``, ``rates``); an option or an
    axis overrides the script's."""
    any_name: bool = False
    """The option takes any text, not only the choices (``--robot`` takes a descriptor's
    path; the sweep's axis keeps to the built-in arms)."""
    axis: str | None = None
    """Its sweep axis when not its name: a ``param`` knob's axes are this with ``.KEY``
    (``scene`` → ``scene.dx``)."""

    @property
    def axis_name(self) -> str:
        """How the sweep names its axis (``scene.KEY`` for the scene's parameters)."""
        return f"{self.axis}.KEY" if self.axis is not None else self.name

    def to_config(self, value: Any) -> Any:
        """A checked value as the configuration (and ``SessionOptions``) holds it (a
        ``param`` knob's: the (key, value text) pairs, as a tuple)."""
        if self.kind == "choice":
            return self.values.get(str(value), value)
        if self.kind == "param":
            return tuple((str(k), str(v)) for k, v in value)
        return value

    def pair(self, text: str) -> tuple[str, str]:
        """A ``param`` knob's ``KEY=VALUE`` (``KnobValueError`` if it is not one); the
        value is the language's (``2mm``), checked against the scene by the checker."""
        key, eq, value = text.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or not key or not value:
            raise KnobValueError(f"expected KEY=VALUE, e.g. {self.flag} dx=2mm, got {text!r}")
        return key, value

    def parse(self, text: str) -> float:
        """A number given on the command line, checked; ``KnobValueError`` (in the words
        of an option's error) if the knob does not take it. It may carry the knob's unit
        (``500Hz``, any case). A choice is the parser's (argparse's ``choices``)."""
        convert = int if self.kind == "int" else float
        number = text.strip()
        try:
            v: float = convert(number)
        except ValueError:
            unit = next((u for u in self.units if number.lower().endswith(u.lower())), "")
            try:
                v = convert(number[: len(number) - len(unit)].strip()) if unit else math.nan
            except ValueError:
                v = math.nan
            if unit == "" or math.isnan(v):
                word = "a whole number" if self.kind == "int" else "a number"
                raise KnobValueError(f"not {word}: {text!r}") from None
        problem = self.problem(v, text)
        if problem is not None:
            raise KnobValueError(problem)
        return v

    def problem(self, v: float, text: str | None = None) -> str | None:
        """What is wrong with a number for this knob (None: nothing); ``text``: as given."""
        if self.positive and not (math.isfinite(v) and v > 0):
            return f"must be a positive number, got {text if text is not None else v}"
        if self.below is not None and not (self.low or 0.0) <= v < self.below:
            return f"must be a fraction in [{self.low or 0.0:g}, {self.below:g}), got {v}"
        if self.low is not None and not (math.isfinite(v) and v >= self.low):
            return f"must be >= {self.low:g}, got {v}"
        if not math.isfinite(v):
            return f"must be a finite number, got {v}"
        return None


_SENSORS = tuple(s.value for s in Sensor)

KNOBS: dict[str, Knob] = {k.name: k for k in (
    Knob("servo_rate", "servo_rate_hz", "sim", "float", "servo rate, Hz",
         "servo (fast level) rate, Hz (default: the script's, else 500)",
         "--servo-rate", "HZ", units=("Hz",), positive=True, setup=True),
    Knob("dynamics_rate", "dynamics_rate_hz", "sim", "float", "dynamics rate, Hz",
         "dynamics (slow level) rate, Hz (default: the script's, else following the servo "
         "rate: 100 for 200/500/1000)",
         "--dynamics-rate", "HZ", units=("Hz",), positive=True, setup=True),
    Knob("sensor", "sensor", "plant", "choice", "force sensor",
         "force sensor (default: the script's, else finger)", "--sensor",
         choices=_SENSORS, values={s.value: s for s in Sensor}, setup=True),
    Knob("robot", "robot", "plant", "choice", "the arm",
         "the arm: a built-in name (`cosmos robots` lists them) or a TOML descriptor; "
         "overrides the script's `robot` (default puma560)", "--robot", "NAME|PATH",
         choices=robots.names(), setup=True, any_name=True),
    Knob("scene", "scene", "plant", "choice", "the scene (what the tool touches)",
         "what the tool touches: a built-in scene (`cosmos scenes` lists them) or a TOML "
         "scene file; overrides the script's `scene` statement, its parameters included "
         "(default table)", "--scene", "NAME|PATH", choices=scenes.names(), setup=True,
         any_name=True),
    Knob("scene_param", "scene_params", "plant", "param",
         "a parameter of the scene, with its unit (`cosmos scenes`)",
         "a parameter of the scene, with its unit (dx=2mm, angle=30deg; `cosmos scenes` "
         "lists them and their ranges); over the script's; repeatable", "--scene-param",
         "KEY=VALUE", setup=True, axis="scene"),
    Knob("tool", "tool", "plant", "choice", "the tool's end",
         "the tool's end: round (the default), peg or face; overrides the script's `tool`",
         "--tool", choices=tuple(TOOL_ENDS), setup=True),
    Knob("noslip", "friction_noslip", "plant", "choice",
         "static friction at the contact (MuJoCo's no-slip solver)",
         "static friction at the contact, MuJoCo's no-slip solver (default auto: on for "
         "every scene but the table; docs/scenes.md)", "--noslip",
         choices=("auto", "on", "off"), values={"auto": None, "on": True, "off": False}),
    Knob("friction", "friction", "plant", "choice", "joint friction",
         "joint friction in the plant (default on)", "--friction",
         choices=("on", "off"), values={"on": True, "off": False}),
    Knob("seed", "seed", "plant", "int", "seed of the sensor noise",
         "seed of the sensor noise (default 0)", "--seed", low=0),
    Knob("noise", "noise_N", "plant", "float", "sensor noise (standard deviation), N",
         "standard deviation of the sensor noise, N (default 0)", "--noise", "N",
         units=("N",), low=0.0),
    Knob("k_sensor", "k_sensor_N_m", "plant", "float", "sensor stiffness, N/m",
         "sensor stiffness (default: the sensor's)", "--k-sensor", "N/m",
         units=("N/m",), positive=True),
    Knob("k_env", "k_env_N_m", "plant", "float", "table stiffness, N/m",
         "table stiffness (default 1e6)", "--k-env", "N/m", units=("N/m",), positive=True),
    Knob("deadband", "deadband_fraction", "plant", "float",
         "mismatch: actuator dead band, fraction of the torque limit",
         "actuator torque dead band, a fraction of each joint's maximum torque (default 0; "
         "the paper's PUMA: up to 0.2)", "--deadband", "FRACTION", low=0.0, below=1.0),
    Knob("torque_loop_gain", "torque_loop_gain", "plant", "float",
         "joint torque loop gain (0 = none)",
         "joint torque sensing: each joint's torque loop gain K (leaves 1/(1+K) of the dead "
         "band; default 0, none)", "--torque-sensing", "GAIN", low=0.0),
    Knob("latency", "latency_periods", "sim", "int", "computation latency, whole servo periods",
         "computation latency in whole servo periods (default 0)", "--latency", "N", low=0),
    Knob("stiffness_factor", "stiffness_factor", "plant", "float",
         "mismatch: true / rated sensor stiffness",
         "the true sensor stiffness / the rated one (the gains are designed for the rated "
         "one; default 1)", positive=True),
    Knob("payload_error", "payload_error_kg", "plant", "float",
         "mismatch: unmodelled payload past the sensor, kg",
         "mass past the sensor the model does not know, kg (the sensor is tared with it on; "
         "default 0)", units=("kg",)),
    Knob("friction_factor", "friction_factor", "plant", "float",
         "mismatch: true / modelled joint friction",
         "the joint friction / the arm's (default 1)", low=0.0),
)}
"""Every knob by name, in the order of `cosmos run --help`."""


def friction_noslip(choice: bool | None, scene: str = scenes.DEFAULT_SCENE) -> bool:
    """Whether the contact has static friction (``PlantConfig.friction_noslip``): the
    ``noslip`` knob's on or off; for ``auto`` (None) on for every scene but the table.
    Measured (docs/scenes.md, "Static friction"): on a slope, a cylinder or a hole's
    mouth the tool creeps below μN without it (a peg into the hole by itself, a pressed
    tip down the slope until the sensor's watchdog faults); on the table it keeps today's
    plant (its figures stay as they were), and a flat tool's moments about the surface's
    axes reach their set-point there without it but lock with it (the tip held in x and y
    and the contact stuck leave the tilt no way to go). A twist about the contact's normal
    is carried by torsional friction only with it: ``--noslip on``."""
    if choice is not None:
        return bool(choice)
    return scene != scenes.DEFAULT_SCENE


def config_kwargs(values: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(``PlantConfig`` keywords, ``SimConfig`` keywords) from knob values by field name
    (``SessionOptions``' fields); a value None or absent leaves the config's default."""
    plant: dict[str, Any] = {}
    loop: dict[str, Any] = {}
    for k in KNOBS.values():
        v = values.get(k.field)
        if v is not None:
            (plant if k.config == "plant" else loop)[k.field] = v
    return plant, loop


__all__ = ["KNOBS", "Knob", "KnobValueError", "config_kwargs", "friction_noslip"]
