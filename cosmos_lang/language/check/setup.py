"""The settings statements: ``sensor``, ``robot``, ``scene``, ``tool`` and ``rates`` (the
setup: before any motion), ``posture``, ``gains`` and ``speed``. They make no node of the
checked tree; they change the settings (``CheckState``) the nodes after them are made with.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

from cosmos_lang.language import syntax as S  # noqa: N812 - short, like the paper's symbols
from cosmos_lang.language import units as U  # noqa: N812
from cosmos_lang.language.check.advice import Advice
from cosmos_lang.language.check.evaluate import Env, Evaluator
from cosmos_lang.language.check.ranges import Ranges
from cosmos_lang.language.check.state import Pass, StatementError, did_you_mean, fail
from cosmos_lang.language.errors import Span, warning
from runtime import robots, scenes
from runtime.gains import FORCE_LAWS
from runtime.instructions import Sensor
from runtime.rates import (
    DEFAULT_SERVO_RATE_HZ,
    dynamics_rate_choices,
    dynamics_rate_problem,
    servo_rate_choices,
    servo_rate_problem,
)
from runtime.sensors import TOOL_ENDS

GAINS: dict[str, dict[str, str]] = {
    "motion": {"kp": "kp_pos", "kv": "kv_pos"},
    "orient": {"kp": "kp_ori", "kv": "kv_ori"},
    "force": {"kf": "kf", "kv": "kv_force", "ki": "ki_force"},
    "impact": {"kv": "kv_impact", "hold": "impact_hold"},
}
"""``gains GROUP NAME VALUE``: the group's gain names → ``Gains`` fields."""


def _number(e: S.Expr) -> str:
    """The text of a bare number as written (for a hint), else a placeholder."""
    if isinstance(e, S.Number):
        return f"{e.value:g}"
    if isinstance(e, S.Neg) and isinstance(e.operand, S.Number):
        return f"-{e.operand.value:g}"
    return "2"


class Settings:
    """The settings statements, against the pass's settings."""

    def __init__(self, p: Pass, ev: Evaluator, ranges: Ranges, advice: Advice) -> None:
        self.p = p
        self.ev = ev
        self.ranges = ranges
        self.advice = advice

    def _first(self, what: str, span: Span) -> None:
        """A setup statement comes before any motion (the run-time sets up once)."""
        if self.p.state.moved_at is not None:
            raise fail(
                f"'{what}' must come before any motion (the arm first moves at line "
                f"{self.p.state.moved_at})",
                span, "move it to the top of the script",
            )  # fmt: skip

    @contextmanager
    def _setting(self, name: str) -> Iterator[None]:
        """The statement of a setting ("sensor", "robot"): when it fails, which one is meant
        is unknown, and the checks against it are left out (``Pass.failed``)."""
        try:
            yield
        except StatementError:
            self.p.unresolved.add(name)
            raise

    def sensor(self, st: S.SensorStmt) -> None:
        with self._setting("sensor"):
            names = [s.value for s in Sensor]
            if st.sensor not in names:
                raise fail(f"unknown sensor '{st.sensor}' (choose {' or '.join(names)})",
                           st.name_span, did_you_mean(st.sensor, names))  # fmt: skip
            self._first("sensor", st.span)
            self.p.state.setup = replace(self.p.state.setup, sensor=Sensor(st.sensor))

    def _beside_script(self, name: str) -> str:
        """A file a statement names: relative to the script's folder (a script read from
        standard input or the REPL, ``<…>``: to the working folder)."""
        path = Path(name).expanduser()
        if not path.is_absolute() and not self.p.file.startswith("<"):
            path = Path(self.p.file).parent / path
        return str(path)

    def robot(self, st: S.RobotStmt) -> None:
        """A built-in arm by name, or a descriptor file (relative to the script); the arm
        is read at once, so that a bad descriptor is an error at this line."""
        with self._setting("robot"):
            p = self.p
            name = st.robot
            if st.is_path:
                name = self._beside_script(name)
            elif name not in robots.names():
                raise fail(f"unknown robot '{name}' (choose {', '.join(robots.names())}, or a "
                           f".toml descriptor)", st.name_span,
                           did_you_mean(name, robots.names()))  # fmt: skip
            self._first("robot", st.span)
            try:
                arm = p.arms[name] = robots.get(name)
                if not arm.model_path.is_file():
                    raise robots.RobotError(f"robot {arm.name}: no model file {arm.model_path}")
            except robots.RobotError as e:
                raise fail(str(e), st.name_span) from None
            p.state.setup = replace(p.state.setup, robot=name)

    def scene(self, st: S.SceneStmt, env: Env) -> None:
        """A built-in scene by name with its parameters (each in its unit and range,
        ``runtime.scenes.Parameter``), or a scene file (relative to the script); the scene
        is resolved at once, so that a bad name, file, parameter or value is an error at
        this line."""
        with self._setting("scene"):
            p = self.p
            name = st.scene
            if st.is_path:
                name = self._beside_script(name)
                if st.params:
                    raise fail("a scene file takes no parameters (its bodies are the file's)",
                               st.params[0].name_span)  # fmt: skip
            elif name not in scenes.names():
                raise fail(f"unknown scene '{name}' (choose {', '.join(scenes.names())}, or a "
                           ".toml scene file)", st.name_span,
                           did_you_mean(name, scenes.names()))  # fmt: skip
            self._first("scene", st.span)
            values = self.scene_params(scenes.BUILTIN[name], st.params, env) if (
                not st.is_path) else ()
            try:
                scenes.get(name, dict(values))
            except scenes.SceneError as e:
                raise fail(str(e), st.name_span) from None
            p.state.setup = replace(p.state.setup, scene=name, scene_params=values)
            p.state.scene_span = st.span

    def scene_params(self, kind: scenes.SceneKind, given: tuple[S.SceneParam, ...],
                     env: Env) -> tuple[tuple[str, float], ...]:
        """A ``scene`` statement's parameters, (name, SI value): each a parameter of the
        scene, given once, in its dimension and within its range. They leave the script's
        length unit as it was (a parameter's millimetres do not set the listing's)."""
        known = {q.name: q for q in kind.parameters}
        out: dict[str, float] = {}
        length_unit = self.p.state.length_unit
        try:
            for g in given:
                q = known.get(g.name)
                if q is None:
                    words = ", ".join(known) if known else "none"
                    raise fail(f"scene {kind.name} has no parameter '{g.name}' (its "
                               f"parameters: {words})", g.name_span,
                               did_you_mean(g.name, known))  # fmt: skip
                if g.name in out:
                    raise fail(f"the parameter {g.name} is given twice", g.name_span)
                dim = U.LENGTH if q.dimension == "length" else U.ANGLE
                try:
                    v = self.ev.need(g.value, dim, env, f"the scene's {g.name}")
                except StatementError as f:  # a bare number: the hint in its own unit
                    d = f.diagnostic
                    if d is not None and d.message.endswith("got a bare number"):
                        raise fail(d.message, d.span, f"write its unit right after the "
                                   f"number, e.g. {g.name} {_number(g.value)}{q.unit}") from None
                    raise
                if (why := q.outside(v)) is not None:
                    raise fail(f"scene {kind.name}: parameter {why}", g.value.span,
                               f"{q.name}: {q.doc}")
                out[g.name] = v
        finally:
            self.p.state.length_unit = length_unit
        return tuple(out.items())

    def tool(self, st: S.ToolStmt) -> None:
        """The tool's end: one of ``runtime.sensors.TOOL_ENDS``."""
        with self._setting("tool"):
            if st.tool not in TOOL_ENDS:
                raise fail(f"unknown tool '{st.tool}' (choose {', '.join(TOOL_ENDS)})",
                           st.name_span, did_you_mean(st.tool, TOOL_ENDS))  # fmt: skip
            self._first("tool", st.span)
            self.p.state.setup = replace(self.p.state.setup, tool=st.tool)
            self.p.state.tool_span = st.span

    def posture(self, st: S.PostureStmt, env: Env) -> None:
        q = self.ranges.joints(st.angles, st.unit, st.unit_span, env, "the posture")
        arm = self.p.arm
        if arm.n_joints <= 6:
            self.p.of["robot"].append(warning(
                f"the posture has no effect on the {arm.name}: with {arm.n_joints} joints it "
                "has no redundancy (no null space) to shape", st.span,
                "a posture applies to an arm with more than 6 joints, e.g. 'robot panda'"))
        self.p.state.posture_rad = q

    def rates(self, st: S.RatesStmt, env: Env) -> None:
        """The rules are runtime.rates' (the loop applies the same); a dynamics rate not
        given follows the servo rate (``default_dynamics_rate``)."""
        self._first("rates", st.span)
        seen: dict[str, float] = {}
        spans: dict[str, Span] = {}
        for kind, e in st.items:
            if kind in seen:
                raise fail(f"the {kind} rate is given twice", e.span)
            seen[kind] = self.ev.positive(e, U.FREQUENCY, env, f"the {kind} rate")
            spans[kind] = e.span
        setup = self.p.state.setup
        servo_given = seen.get("servo", setup.servo_rate_hz)
        servo = servo_given if servo_given is not None else DEFAULT_SERVO_RATE_HZ
        if "servo" in seen and (why := servo_rate_problem(seen["servo"])):
            raise fail(why, spans["servo"], "choose one of "
                       + ", ".join(f"{r}Hz" for r in servo_rate_choices()))  # fmt: skip
        dyn = seen.get("dynamics", setup.dynamics_rate_hz)
        if dyn is not None and (why := dynamics_rate_problem(dyn, servo)):
            if servo_given is None:
                why += " (the run-time's default; give 'servo' too)"
            at = spans.get("dynamics", st.span)
            choices = ", ".join(f"{r}Hz" for r in dynamics_rate_choices(servo)[:12])
            raise fail(why, at, "choose one of " + choices)
        self.p.state.setup = replace(setup, servo_rate_hz=servo_given, dynamics_rate_hz=dyn)
        self.p.state.rates_span = st.span

    def gains(self, st: S.GainsStmt, env: Env) -> None:
        """``gains GROUP NAME VALUE …`` (``GAINS``): bare numbers, zero or positive; the
        force group's ``law NAME`` one of runtime.gains.FORCE_LAWS."""
        s = self.p.state
        group = GAINS.get(st.group)
        if group is None:
            raise fail(f"unknown gains '{st.group}' (choose {', '.join(GAINS)})",
                       st.group_span, did_you_mean(st.group, GAINS))  # fmt: skip
        values: dict[str, float | str] = {}
        for name, span, e in st.items:
            if st.group == "force" and name == "law":
                if not isinstance(e, S.Name) or e.name not in FORCE_LAWS:
                    word = e.name if isinstance(e, S.Name) else "this"
                    raise fail(f"unknown force law '{word}' (choose {', '.join(FORCE_LAWS)})",
                               e.span, did_you_mean(word, FORCE_LAWS))  # fmt: skip
                values["force_law"] = e.name
                continue
            if name not in group:
                more = " (or law NAME)" if st.group == "force" else ""
                raise fail(
                    f"'{st.group}' gains are {', '.join(group)}{more}; got '{name}'",
                    span, did_you_mean(name, group),
                )  # fmt: skip
            q = self.ev.value(e, env)
            if q.dim != U.NONE:
                raise fail(
                    f"gains are bare numbers (kp in 1/s², kv and ki in 1/s, kf none), "
                    f"got {U.dim_name(q.dim)}",
                    e.span,
                )
            if not math.isfinite(q.si) or q.si < 0:
                raise fail(f"the gain {name} must be zero or positive", e.span)
            values[group[name]] = q.si
        s.gains = replace(s.gains, **values)  # type: ignore[arg-type]
        if st.group == "force" and {"kf", "kv_force", "ki_force"} & values.keys():
            s.force_gains_span = st.span
        kp = values.get("kp_pos")
        if isinstance(kp, float):
            self.advice.motion_gains(kp, st.span)

    def speed(self, st: S.SpeedStmt, env: Env) -> None:
        self.p.state.speed_m_s = self.ranges.speed(st.value, env)
