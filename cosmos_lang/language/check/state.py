"""What the checker's parts share: the settings a script builds up (``CheckState``), the
pass over one script (``Pass``: the run's sensor and arm, the diagnostics so far), where
the walk is (``Frame``), and how a statement fails (``StatementError``).
"""

from __future__ import annotations

import difflib
import sys
from collections.abc import Iterable
from dataclasses import dataclass, field, replace

from cosmos_lang.language import syntax as S  # noqa: N812 - short, like the paper's symbols
from cosmos_lang.language import units as U  # noqa: N812
from cosmos_lang.language.errors import Diagnostic, Span, error
from runtime import robots
from runtime.instructions import Gains, Limits, Sensor, Setup

# the walk's and the evaluator's exhaustive matches end in it (mypy: a case left out is an error)
if sys.version_info >= (3, 11):
    from typing import assert_never as assert_never
else:  # pragma: no cover - Python 3.10 (typing_extensions: a dependency there)
    from typing_extensions import assert_never as assert_never

TRANSLATION = ("x", "y", "z")
ROTATION = ("rx", "ry", "rz")
AXIS_INDEX = {a: i for i, a in enumerate(TRANSLATION + ROTATION)}


def did_you_mean(word: str, choices: Iterable[str]) -> str | None:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"did you mean '{close[0]}'?" if close else None


class StatementError(Exception):
    """One statement's error: recorded, then the checker moves on to the next statement.

    ``diagnostic`` None: the statement is skipped silently, because its error only
    follows from another statement that did not parse (no cascades)."""

    def __init__(self, diagnostic: Diagnostic | None, *, of: str | None = None) -> None:
        self.diagnostic = diagnostic
        self.of = of
        """The setting it is about ("sensor": a range; "robot": a joint count or limit):
        left out when the script's statement for that setting failed."""


def fail(message: str, span: Span | None, hint: str | None = None, *,
         of: str | None = None) -> StatementError:  # fmt: skip
    return StatementError(error(message, span, hint), of=of)


@dataclass(frozen=True)
class PlantChoices:
    """What the run's options choose about the scene and the tool, over the script's
    ``scene`` and ``tool`` (``--scene``, ``--scene-param``, ``--tool``, ``--noslip``)."""

    scene: str | None = None
    """A built-in scene's name or a scene file's path; it replaces the script's ``scene``
    statement, its parameters included."""
    scene_params: tuple[tuple[str, str], ...] = ()
    """(name, value as the language writes it: ``2mm``), over the scene's in effect."""
    tool: str | None = None
    noslip: bool | None = None
    """Static friction at the contact; None: ``runtime.knobs.friction_noslip``'s auto."""


@dataclass
class CheckState:
    """The settings that persist between statements (and between REPL inputs)."""

    setup: Setup = field(default_factory=Setup)
    gains: Gains = field(default_factory=Gains)
    limits: Limits = field(default_factory=Limits)
    speed_m_s: float | None = None
    posture_rad: tuple[float, ...] | None = None
    """``posture joints``: the null-space posture (None: the arm's home)."""
    moved_at: int | None = None
    """Line of the first motion: sensor and rates must come before it."""
    contact: dict[int, float] = field(default_factory=dict)
    """Task axes where contact was made → sign of the approach (−1: toward −axis)."""
    force_axes: set[int] = field(default_factory=set)
    """Task axes that are force-controlled or free (not position-controlled): what a
    statement can move besides its own motion (``until moved``, ``search``)."""
    press_N: dict[int, float] = field(default_factory=dict)
    """The last ``force`` set-point's size on a translational axis (N): of the axes in
    ``force_axes``, what a slide presses with (the surface's friction it pushes against)."""
    bindings: dict[str, U.Quantity] = field(default_factory=dict)
    procs: dict[str, S.ProcStmt] = field(default_factory=dict)
    force_unit: str | None = None
    length_unit: str | None = None
    rates_span: Span | None = None
    """The ``rates`` statement (where the rate advice is given)."""
    advised: bool = False
    """The force loop's advice was given (once per script or session)."""
    motion_advised: bool = False
    """The position loop's advice at the rates was given (once per script or session)."""
    force_gains_span: Span | None = None
    """The last ``gains force`` statement that set kf, kv or ki (advised on once)."""
    force_gains_advised: Span | None = None
    pose_known: bool = True
    """The checker knows where the arm is (``check.reach``): from the start, and again
    after a joint move; not after a contact, a force, a free axis, a conditional ending."""
    joints_rad: tuple[float, ...] | None = None
    """Where it is known, the joints the next move starts at (None: the arm's home)."""
    pose_cmd: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    """... and the tool pose commanded last: (x (3,) m, R (9,) row-major), base frame
    (None: the pose of those joints)."""
    scene_span: Span | None = None
    """The ``scene`` statement in effect (where a refusal of the scene is reported)."""
    tool_span: Span | None = None
    """The ``tool`` statement in effect."""
    placed: tuple[object, ...] | None = None
    """The (arm, sensor, scene, tool) whose placement was last checked (once per change)."""

    def copy(self) -> CheckState:
        return replace(self, contact=dict(self.contact), bindings=dict(self.bindings),
                       procs=dict(self.procs), force_axes=set(self.force_axes),
                       press_N=dict(self.press_N))  # fmt: skip


@dataclass(frozen=True)
class Frame:
    """Where the checker is: inside which calls (for recursion and error hints)."""

    calls: tuple[tuple[str, Span], ...] = ()
    """(name, the call's span) from the outermost call in."""
    in_block: bool = False
    site: Span | None = None
    """The outermost call in the script (what an instruction's Source points at)."""


@dataclass
class Pass:
    """One pass over a script, as every part of the checker sees it.

    ``sensor_override``, ``robot_override``: the sensor and the arm the run-time will use
    whatever the script says (``--sensor``, ``--robot``). ``k_env_N_m``: the environment's
    stiffness the run has (``--k-env``; None: the table's default). ``arms``: the arms
    read so far, by name (the checker's: a descriptor file is read once).
    """

    file: str
    sensor_override: Sensor | None
    robot_override: str | None
    k_env_N_m: float | None
    arms: dict[str, robots.RobotDescription]
    state: CheckState
    """The settings, as the statements so far leave them."""
    unresolved: set[str]
    """Names and settings whose statement failed: what only follows from them is not
    reported."""
    diags: list[Diagnostic] = field(default_factory=list)
    of: dict[str, list[Diagnostic]] = field(
        default_factory=lambda: {"sensor": [], "robot": [], "scene": [], "tool": []})
    """Diagnostics about a setting (dropped if that setting's statement failed)."""
    frame: Frame = field(default_factory=Frame)
    """Where the statement being checked is."""
    plant: PlantChoices = field(default_factory=PlantChoices)
    """The options' scene, scene parameters, tool and static friction."""

    @property
    def sensor(self) -> Sensor:
        """The sensor the range checks are against."""
        if self.sensor_override is not None:
            return self.sensor_override
        return self.state.setup.sensor

    @property
    def how_wrist(self) -> str:
        if self.sensor_override is not None:
            return "--sensor wrist (the run's --sensor overrides the script)"
        return "'sensor wrist' before any motion"

    @property
    def arm(self) -> robots.RobotDescription:
        """The arm the joint checks are against (``--robot`` overrides the script)."""
        name = self.robot_override or self.state.setup.robot
        arm = self.arms.get(name)
        if arm is None:
            try:
                arm = robots.get(name)  # a descriptor file is read once
            except robots.RobotError:  # reported where it was set; check against the default
                arm = robots.get(None)
            self.arms[name] = arm
        return arm

    @property
    def tool(self) -> str:
        """The tool's end the run will have (``--tool`` overrides the script)."""
        return self.plant.tool or self.state.setup.tool

    def failed(self, setting: str) -> bool:
        """The script's statement for a setting ("sensor", "robot", "scene", "tool")
        failed (to parse or to check): the checks against it are left out (they would
        only follow from it)."""
        override = {"sensor": self.sensor_override, "robot": self.robot_override,
                    "scene": self.plant.scene, "tool": self.plant.tool}[setting]
        return override is None and setting in self.unresolved

    def settled(self) -> list[Diagnostic]:
        """Every diagnostic of the pass: errors first, then warnings, each in source order,
        those about a failed setting left out, a repeat (the same mistake inside a loop or
        procedure) reported once."""
        found = list(self.diags)
        for setting, about in self.of.items():
            if not self.failed(setting):
                found += about
        diags = sorted(
            found,
            key=lambda d: (not d.is_error, d.span.line if d.span else 0,
                           d.span.column if d.span else 0),
        )  # fmt: skip
        return list(dict.fromkeys(diags))
