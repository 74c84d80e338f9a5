"""Checked syntax tree → ``runtime.instructions.Program`` (pure and deterministic).

The language's statements set a *mode* (which task axes are position, force or
free controlled, and the desired forces) that persists until a statement
changes it; every instruction carries the complete specification, so the
decoder needs no history. The ``Compiler`` keeps that mode, the frames, gains,
limits, bindings and procedures across ``compile`` calls (the REPL feeds it one
line at a time); a call that fails changes nothing.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from cosmos_lang import syntax as S  # noqa: N812 - short, like the paper's symbols
from cosmos_lang import units as U  # noqa: N812
from cosmos_lang.check import (
    PHYSICS_RATE_HZ,
    SENSOR_RANGE_N,
    SENSOR_TORQUE_RANGE_NM,
    did_you_mean,
    divides,
    dynamics_rate_choices,
    servo_rate_choices,
)
from cosmos_lang.errors import (
    CompileError,
    CosmosSyntaxError,
    Diagnostic,
    SourceFileError,
    Span,
    error,
    warning,
)
from cosmos_lang.parser import STATEMENT_WORDS, parse_partial
from runtime import robots
from runtime.instructions import (
    IDENTITY3,
    ZERO6,
    Approach,
    AxisMode,
    Condition,
    ContactGuard,
    Gains,
    Hold,
    Instruction,
    Kind,
    Limits,
    Mat3,
    Motion,
    MoveAbsolute,
    MoveJoints,
    MoveRelative,
    Phase,
    Program,
    Quantity,
    Sensor,
    Setup,
    Source,
    Spec,
    Termination,
    Vec6,
    as_mat3,
)

# --- documented defaults (docs/language.md) ----------------------------------------
DEFAULT_APPROACH_M_S = -2.0 * U.IN_M
"""``contact AXIS`` without ``at``: −2 in/s, i.e. along the axis' negative direction."""
CONTACT_THRESHOLD_N = 0.5
"""Contact is detected above 0.5 N along the approach (the finger resolves 0.0196 N)."""
CONTACT_TRAVEL_M = 0.050
"""``within`` default: a fault if no contact after 50 mm of travel."""
DAMPING_TIME_S = 0.10
"""``with damping`` default duration of the impact phase (eq. 24)."""
PRELOAD_N = 1.0
"""Force held along the approach direction after contact until a statement changes it."""
SETTLE_TIMEOUT_S = 1.0
"""A bare ``force``/``torque``/``free`` ends when settled, or after this long (not a fault)."""
UNTIL_TIMEOUT_S = 5.0
"""``until`` default timeout: a fault if no condition held by then."""
MAX_INSTRUCTIONS = 200_000
"""Guard against runaway ``repeat`` nests."""
MAX_REPEAT = 100_000

_TRANSLATION = ("x", "y", "z")
_ROTATION = ("rx", "ry", "rz")
_AXIS_INDEX = {a: i for i, a in enumerate(_TRANSLATION + _ROTATION)}

_GAINS: dict[str, dict[str, str]] = {
    "motion": {"kp": "kp_pos", "kv": "kv_pos"},
    "orient": {"kp": "kp_ori", "kv": "kv_ori"},
    "force": {"kf": "kf", "kv": "kv_force", "ki": "ki_force"},
    "impact": {"kv": "kv_impact"},
}


class _StatementError(Exception):
    """One statement's error: recorded, then the compiler moves on to the next statement.

    ``diagnostic`` None: the statement is skipped silently, because its error only
    follows from another statement that did not parse (no cascades)."""

    def __init__(self, diagnostic: Diagnostic | None) -> None:
        self.diagnostic = diagnostic


def _fail(message: str, span: Span | None, hint: str | None = None) -> _StatementError:
    return _StatementError(error(message, span, hint))


@dataclass
class State:
    """Everything that persists between statements (and between REPL inputs)."""

    modes: tuple[AxisMode, ...] = (AxisMode.POSITION,) * 6
    f_task: tuple[float, ...] = ZERO6
    """Desired force/torque on the task axes (N, N·m): the force frame for x y z."""
    S_f: Mat3 = IDENTITY3
    S_tau: Mat3 = IDENTITY3
    gains: Gains = field(default_factory=Gains)
    limits: Limits = field(default_factory=Limits)
    speed_m_s: float | None = None
    setup: Setup = field(default_factory=Setup)
    moved_at: int | None = None
    """Line of the first motion: sensor and rates must come before it."""
    contact: dict[int, float] = field(default_factory=dict)
    """Task axes where contact was made → sign of the approach (−1: toward −axis)."""
    bindings: dict[str, U.Quantity] = field(default_factory=dict)
    procs: dict[str, S.ProcStmt] = field(default_factory=dict)
    force_unit: str | None = None
    length_unit: str | None = None

    def copy(self) -> State:
        return replace(
            self,
            contact=dict(self.contact),
            bindings=dict(self.bindings),
            procs=dict(self.procs),
        )

    def spec(self) -> Spec:
        key = (self.modes, self.S_f, self.S_tau)
        spec = _SPECS.get(key)
        if spec is None:
            # Spec validates and projects with numpy: share one per distinct mode
            spec = Spec(modes=self.modes, S_f=self.S_f, S_tau=self.S_tau)  # type: ignore[arg-type]
            if len(_SPECS) < 4096:
                _SPECS[key] = spec
        return spec


_SPECS: dict[tuple[tuple[AxisMode, ...], Mat3, Mat3], Spec] = {}


class _Env:
    def __init__(self, vars: dict[str, U.Quantity], parent: _Env | None = None) -> None:
        self.vars = vars
        self.parent = parent

    def get(self, name: str) -> U.Quantity | None:
        env: _Env | None = self
        while env is not None:
            if name in env.vars:
                return env.vars[name]
            env = env.parent
        return None

    def names(self) -> list[str]:
        out: list[str] = []
        env: _Env | None = self
        while env is not None:
            out += list(env.vars)
            env = env.parent
        return out


@dataclass(frozen=True)
class _Frame:
    """Where the compiler is: inside which calls (for recursion and error hints)."""

    calls: tuple[tuple[str, int], ...] = ()
    in_block: bool = False
    site: Span | None = None
    """The outermost call in the script (what an instruction's Source points at)."""


def _base_direction(S: Mat3, i: int) -> np.ndarray:
    """Task axis i (0..2) of the frame S, written in the base frame: row i of S."""
    return np.asarray(S, dtype=float)[i]


def _clean(v: np.ndarray) -> tuple[float, ...]:
    # exact zeros instead of 1e-17 keep listings and equality stable
    return tuple(0.0 if abs(float(x)) < 1e-15 else float(x) for x in v)


def _axis_rotation(axis: str, angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


class Compiler:
    """Incremental compiler: ``compile(text)`` appends the instructions of ``text``.

    ``state`` (mode, frames, gains, limits, default speed, bindings, procedures,
    contact) and ``setup`` persist across calls; a call that raises changes
    nothing. ``diagnostics`` holds the warnings of the last successful call.
    """

    def __init__(self, file: str = "<script>", *, sensor: Sensor | None = None,
                 robot: str | None = None) -> None:  # fmt: skip
        self.file = file
        self.sensor_override = sensor
        """The sensor the run-time will use whatever the script says (``--sensor``):
        the range checks use it."""
        self.robot_override = robot
        """The arm the run-time will use whatever the script says (``--robot``, a name
        or a descriptor's path): the joint checks and ``home`` use it."""
        if robot is not None:
            robots.get(robot)  # a bad one raises RobotError now, before anything compiles
        self.state = State()
        self.instructions: list[Instruction] = []
        self.diagnostics: tuple[Diagnostic, ...] = ()
        # per-pass scratch
        self._s = self.state
        self._out: list[Instruction] = []
        self._diags: list[Diagnostic] = []
        self._frame = _Frame()
        self._unresolved: set[str] = set()
        self._partial = False
        self._want: U.Dim | None = None
        """The dimension the expression being evaluated must have (for unit hints)."""

    @property
    def setup(self) -> Setup:
        return self.state.setup

    @property
    def _how_wrist(self) -> str:
        if self.sensor_override is not None:
            return "--sensor wrist (the run's --sensor overrides the script)"
        return "'sensor wrist' before any motion"

    @property
    def robot(self) -> robots.RobotDescription:
        """The arm the joint checks and ``home`` are against: ``--robot``, else the
        script's ``robot`` statement, else the default."""
        if self.robot_override is not None:
            return robots.get(self.robot_override)
        return robots.get(self._s.setup.robot)

    @property
    def _sensor(self) -> Sensor:
        """The sensor the range checks are against."""
        if self.sensor_override is not None:
            return self.sensor_override
        if self._partial and "sensor" in self._unresolved:
            return Sensor.WRIST  # a `sensor` line failed: the wider range, no cascade
        return self._s.setup.sensor

    # --- public API --------------------------------------------------------------

    def compile(self, text: str, *, first_line: int = 1) -> tuple[Instruction, ...]:
        """Compile more text; returns its instructions. Raises ``CosmosSyntaxError`` or
        ``CompileError`` (with every diagnostic) and then leaves the state as it was."""
        pad = "\n" * max(first_line - 1, 0)
        script, syntax = parse_partial(pad + text, self.file)
        if syntax or script is None:
            raise CosmosSyntaxError(self._with_checks(script, syntax))
        return self.compile_script(script)

    def _with_checks(self, script: S.Script | None, syntax: list[Diagnostic]
                     ) -> list[Diagnostic]:  # fmt: skip
        """The syntax errors and the semantic errors of the statements that did parse, by
        position (warnings left out: they may only follow from a statement that failed)."""
        found = list(syntax)
        if script is not None:
            with contextlib.suppress(RecursionError):  # the syntax errors still stand
                found += [d for d in self._run(script)[2] if d.is_error]
        key = lambda d: (d.span.line, d.span.column) if d.span else (0, 0)  # noqa: E731
        return sorted(dict.fromkeys(found), key=key)

    def compile_script(self, script: S.Script) -> tuple[Instruction, ...]:
        try:
            state, out, diags = self._run(script)
        except RecursionError:
            raise CompileError([error("an expression is nested too deeply", None)]) from None
        if any(d.is_error for d in diags):
            raise CompileError(diags)
        self.state = state
        self.instructions.extend(out)
        self.diagnostics = tuple(diags)
        return tuple(out)

    def analyse(self, script: S.Script) -> list[Diagnostic]:
        """All diagnostics of ``script`` against the current state; the state is untouched."""
        return self._run(script)[2]

    def program(self) -> Program:
        """Everything compiled so far, as a Program."""
        s = self.state
        fu = s.force_unit or "N"
        lu = s.length_unit or "m"
        return Program(
            setup=s.setup,
            instructions=tuple(self.instructions),
            force_unit=(fu, U.UNITS[fu].to_si),
            length_unit=(lu, U.UNITS[lu].to_si),
            file=self.file,
        )

    # --- the pass -------------------------------------------------------------------

    def _run(
        self, script: S.Script
    ) -> tuple[State, list[Instruction], list[Diagnostic]]:
        self._s = self.state.copy()
        self._out = []
        self._diags = []
        self._frame = _Frame()
        self._unresolved = set(script.unresolved)
        self._partial = script.partial
        env = _Env(self._s.bindings)
        self._block(script.statements, env, _Frame())
        diags = sorted(
            self._diags,
            key=lambda d: (not d.is_error, d.span.line if d.span else 0,
                           d.span.column if d.span else 0),
        )  # fmt: skip
        # the same mistake inside a loop or procedure is reported once
        unique = list(dict.fromkeys(diags))
        return self._s, self._out, unique

    def _block(self, stmts: tuple[S.Stmt, ...], env: _Env, frame: _Frame) -> bool:
        """Compile statements; False if any failed."""
        ok = True
        for st in stmts:
            try:
                self._stmt(st, env, frame)
            except _StatementError as f:
                ok = False
                d = f.diagnostic
                if d is None:
                    continue
                if frame.calls and d.hint is None:
                    name, line = frame.calls[-1]
                    d = replace(d, hint=f"in the call to '{name}' at line {line}")
                self._diags.append(d)
                ok = False
        return ok

    def _stmt(self, st: S.Stmt, env: _Env, frame: _Frame) -> None:
        handler: Callable[..., None] = getattr(self, "_" + type(st).__name__)
        outer, self._frame = self._frame, frame
        try:
            handler(st, env, frame)
        finally:
            self._frame = outer

    # --- expressions -------------------------------------------------------------------

    def _eval(self, e: S.Expr, env: _Env) -> U.Quantity:
        if isinstance(e, S.Number):
            return U.Quantity(e.value, U.NONE)
        if isinstance(e, S.QuantityLit):
            q = U.quantity(e.value, e.unit)
            if q.dim == U.FORCE and self._s.force_unit is None:
                self._s.force_unit = e.unit
            if q.dim == U.LENGTH and self._s.length_unit is None:
                self._s.length_unit = e.unit
            return q
        if isinstance(e, S.BadQuantity):
            m = next(i for i, ch in enumerate(e.text) if ch.isalpha() or ch == "_")
            unit = e.text[m:]
            if e.text[m - 1] in "eE" and m > 1:
                unit = e.text[m - 1 :]
            # the units of the dimension due here, when the statement says which
            dim = self._want
            choices = U.units_of(dim) if dim is not None and U.units_of(dim) else tuple(U.UNITS)
            hint = did_you_mean(unit, choices) or did_you_mean(unit, U.UNITS)
            if hint is None:
                hint = (f"{U.dim_name(dim)} is written in " + ", ".join(choices)
                        if dim is not None and choices != tuple(U.UNITS)
                        else "units: " + ", ".join(U.UNITS))  # fmt: skip
            raise _fail(f"unknown unit '{unit}' in '{e.text}'", e.span, hint)
        if isinstance(e, S.Name):
            v = env.get(e.name)
            if v is None:
                if e.name in self._unresolved:
                    raise _StatementError(None)  # its definition did not parse
                raise _fail(f"unknown name '{e.name}'", e.span, did_you_mean(e.name, env.names()))
            return v
        if isinstance(e, S.Neg):
            return -self._eval(e.operand, env)
        a, b = self._eval(e.left, env), self._eval(e.right, env)
        if e.op in "+-":
            if a.dim != b.dim:
                raise _fail(
                    f"cannot {'add' if e.op == '+' else 'subtract'} {U.dim_name(b.dim)} "
                    f"{'to' if e.op == '+' else 'from'} {U.dim_name(a.dim)}",
                    e.span,
                )
            si = a.si + b.si if e.op == "+" else a.si - b.si
            return U.Quantity(si, a.dim, a.unit or b.unit)
        if e.op == "*":
            return a * b
        if b.si == 0:
            raise _fail("division by zero", e.right.span)
        return a / b

    def _need(self, e: S.Expr, dim: U.Dim, env: _Env, what: str = "") -> float:
        """Evaluate ``e`` and insist on dimension ``dim``; returns SI."""
        outer, self._want = self._want, dim
        try:
            q = self._eval(e, env)
        finally:
            self._want = outer
        if q.dim != dim:
            got = U.dim_name(q.dim)
            hint = None
            if q.dim == U.NONE and U.units_of(dim):
                hint = f"write the unit right after the number, e.g. {q.si:g}{U.units_of(dim)[0]}"
            label = f"{what}: " if what else ""
            raise _fail(f"{label}expected {U.describe(dim)}, got {got}", e.span, hint)
        if not math.isfinite(q.si):
            raise _fail("the value is not finite", e.span)
        return q.si

    def _positive(self, e: S.Expr, dim: U.Dim, env: _Env, what: str,
                  zero_ok: bool = False) -> float:  # fmt: skip
        v = self._need(e, dim, env, what)
        if v < 0 or (v == 0 and not zero_ok):
            raise _fail(f"{what} must be {'zero or ' if zero_ok else ''}positive", e.span)
        return v

    # --- instruction assembly ----------------------------------------------------------

    def _source(self, span: Span) -> Source:
        """Where an instruction came from: the statement, or inside a procedure the
        outermost call in the script, with the chain of calls down to the body in ``via``."""
        frame = self._frame
        if frame.site is None:
            return Source(line=span.line, column=span.column, text=_statement_text(span),
                          file=span.file)  # fmt: skip
        # calls[k] = (name, line of that call); the body line of proc k is where call k+1
        # sits, or the statement itself for the innermost proc
        inner_lines = [line for _, line in frame.calls[1:]] + [span.line]
        hops = zip(frame.calls, inner_lines, strict=True)
        via = " → ".join(f"proc {name}, line {line}" for (name, _), line in hops)
        via += f": {_statement_text(span)}"
        site = frame.site
        return Source(line=site.line, column=site.column, text=_statement_text(site),
                      file=site.file, via=via)  # fmt: skip

    def _phase(self) -> Phase:
        s = self._s
        if AxisMode.FORCE in s.modes:
            return Phase.FORCE
        if AxisMode.FREE in s.modes and s.contact:
            return Phase.FORCE
        return Phase.FREE

    def _force_base(self) -> Vec6:
        """F_d in the base frame: S_fᵀ f on the force axes, S_τᵀ τ on the torque axes."""
        s = self._s
        pairs = zip(s.f_task, s.modes, strict=True)
        f = np.array([v if m is AxisMode.FORCE else 0.0 for v, m in pairs])
        out = np.concatenate([np.asarray(s.S_f).T @ f[:3], np.asarray(s.S_tau).T @ f[3:]])
        return _clean(out)  # type: ignore[return-value]

    def _emit(self, kind: Kind, motion: Motion, term: Termination, span: Span,
              phase: Phase | None = None, spec: Spec | None = None,
              force: Vec6 | None = None) -> None:  # fmt: skip
        s = self._s
        if len(self._out) >= MAX_INSTRUCTIONS:
            raise _fail(f"the script makes more than {MAX_INSTRUCTIONS} instructions", span)
        instr = Instruction(
            kind=kind,
            phase=phase or self._phase(),
            spec=spec or s.spec(),
            force_desired=self._force_base() if force is None else force,
            motion=motion,
            gains=s.gains,
            limits=s.limits,
            termination=term,
            source=self._source(span),
        )
        self._out.append(instr)
        if s.moved_at is None:
            s.moved_at = instr.source.line

    def _set_mode(self, axis: int, mode: AxisMode, f: float = 0.0) -> None:
        s = self._s
        modes, ft = list(s.modes), list(s.f_task)
        modes[axis], ft[axis] = mode, f
        s.modes, s.f_task = tuple(modes), tuple(ft)

    def _all_position(self) -> None:
        self._s.modes, self._s.f_task = (AxisMode.POSITION,) * 6, ZERO6

    def _axis_dir6(self, axis: str) -> tuple[float, ...]:
        i = _AXIS_INDEX[axis]
        d = np.zeros(6)
        if i < 3:
            d[:3] = _base_direction(self._s.S_f, i)
        else:
            d[3:] = _base_direction(self._s.S_tau, i - 3)
        return _clean(d)

    def _speed(self, e: S.Expr, env: _Env) -> float:
        v = self._positive(e, U.VELOCITY, env, "the speed")
        self._check_speed(v, e.span)
        return v

    def _check_speed(self, v_m_s: float, span: Span) -> None:
        lim = self._s.limits.speed_m_s
        if lim is not None and abs(v_m_s) > lim * (1 + 1e-12):
            raise _fail(
                f"speed {U.fmt(abs(v_m_s), 'in/s')} is over the limit of {U.fmt(lim, 'in/s')}",
                span, "raise it with 'limit speed ...' or move slower",
            )  # fmt: skip

    def _check_force(self, f_N: float, span: Span) -> None:
        s = self._s
        sensor = self._sensor
        rng = SENSOR_RANGE_N[sensor]
        if abs(f_N) > rng * (1 + 1e-12):
            other = "the wrist sensor (40 lb)" if sensor is Sensor.FINGER else None
            raise _fail(
                f"a force of {U.fmt(abs(f_N), 'lb')} is beyond the {sensor.value} sensor's "
                f"range of {U.fmt(rng, 'lb')}",
                span, f"choose {other} with {self._how_wrist}" if other else None,
            )  # fmt: skip
        lim = s.limits.force_N
        if lim is not None and abs(f_N) > lim * (1 + 1e-12):
            raise _fail(
                f"a force of {U.fmt(abs(f_N), 'lb')} is over the limit of {U.fmt(lim, 'lb')}",
                span,
            )

    def _check_torque(self, tau_Nm: float, span: Span) -> None:
        """A torque within the sensor's torque range (runtime.sensors: force range × 0.05 m);
        the language has no torque limit statement."""
        sensor = self._sensor
        rng = SENSOR_TORQUE_RANGE_NM[sensor]
        if abs(tau_Nm) > rng * (1 + 1e-12):
            other = "the wrist sensor" if sensor is Sensor.FINGER else None
            wrist = U.fmt(SENSOR_TORQUE_RANGE_NM[Sensor.WRIST], "oz*in")
            raise _fail(
                f"a torque of {U.fmt(abs(tau_Nm), 'oz*in')} is beyond the {sensor.value} "
                f"sensor's torque range of {U.fmt(rng, 'oz*in')}",
                span, f"choose {other}, range {wrist}, with {self._how_wrist}"
                if other else None,
            )  # fmt: skip

    def _check_joints(self, st: S.MoveJointsStmt, q_rad: tuple[float, ...]) -> None:
        """Each angle of ``move joints`` inside the arm's joint range (its description)."""
        unit = U.UNITS[st.unit]
        arm = self.robot
        limits = tuple(zip(arm.lower_deg, arm.upper_deg, strict=True))
        for k, (q, item, (lo, hi)) in enumerate(
            zip(q_rad, st.angles.items, limits, strict=False), start=1
        ):
            lo_rad, hi_rad = math.radians(lo), math.radians(hi)
            if not lo_rad - 1e-9 <= q <= hi_rad + 1e-9:
                rng = f"{lo_rad / unit.to_si:.4g}..{hi_rad / unit.to_si:.4g} {st.unit}"
                hint = None if st.unit == "deg" else f"that is {lo:g}..{hi:g} deg"
                raise _fail(
                    f"joint {k} at {q / unit.to_si:.4g} {st.unit} is outside its range {rng}",
                    item.span, hint,
                )  # fmt: skip

    def _pace(self, p: S.Pace | None, env: _Env, rotation: bool = False,
              joints: bool = False) -> tuple[float | None, float | None]:  # fmt: skip
        """(speed, duration) of ``at``/``in``; the default speed applies to translations."""
        if p is None:
            return (None if rotation or joints else self._s.speed_m_s), None
        if p.kind == "in":
            return None, self._positive(p.value, U.TIME, env, "the duration")
        if rotation or joints:
            raise _fail(
                "'at SPEED' applies to straight moves; give a time with 'in' instead",
                p.span, "e.g. move rz 30deg in 2s",
            )  # fmt: skip
        return self._speed(p.value, env), None

    def _ending(self, ending: S.Ending | None, env: _Env, *, contact_dir: np.ndarray | None,
                travel_m: float, default: Termination,
                timeout: float | None = UNTIL_TIMEOUT_S) -> Termination:  # fmt: skip
        if ending is None:
            return default
        if isinstance(ending, S.For):
            t = self._positive(ending.time, U.TIME, env, "the duration", zero_ok=True)
            return replace(default, duration_s=t, on_settled=False, timeout_s=None,
                           timeout_is_fault=True)  # fmt: skip
        return self._until(ending, env, contact_dir, travel_m, default, timeout)

    def _until(self, u: S.Until, env: _Env, contact_dir: np.ndarray | None, travel_m: float,
               base: Termination,
               default_timeout: float | None = UNTIL_TIMEOUT_S) -> Termination:  # fmt: skip
        conds: list[Condition] = []
        settled = False
        guard: ContactGuard | None = None
        for c in u.conds:
            if isinstance(c, S.CondSettled):
                settled = True
            elif isinstance(c, S.CondContact):
                if contact_dir is None or not np.any(contact_dir):
                    raise _fail(
                        "'until contact' needs a direction: use it on a move or a force",
                        c.span, "e.g. move z -1in until contact",
                    )  # fmt: skip
                guard = ContactGuard(_clean(contact_dir), CONTACT_THRESHOLD_N, travel_m)  # type: ignore[arg-type]
            else:
                conds.append(self._condition(c, env))
        timeout = (
            self._positive(u.timeout, U.TIME, env, "the timeout")
            if u.timeout is not None else default_timeout
        )  # fmt: skip
        return replace(base, on_settled=settled, until=tuple(conds), contact=guard,
                       timeout_s=timeout, timeout_is_fault=True, duration_s=None)  # fmt: skip

    def _condition(self, c: S.CondCompare, env: _Env) -> Condition:
        rot = c.axis in _ROTATION
        if c.quantity == "force" and rot:
            raise _fail("a force acts along x, y or z; use 'torque' for rx, ry, rz", c.span)
        if c.quantity == "torque" and not rot:
            raise _fail("a torque acts about rx, ry or rz; use 'force' for x, y, z", c.span)
        if c.quantity == "position" and rot:
            raise _fail("'until position' takes x, y or z", c.span)
        dim = {"force": U.FORCE, "torque": U.TORQUE, "position": U.LENGTH}[c.quantity]
        v = self._need(c.value, dim, env)
        qty = Quantity.POSITION if c.quantity == "position" else Quantity.FORCE
        return Condition(qty, self._axis_dir6(c.axis), c.op, v)  # type: ignore[arg-type]

    # --- settings ------------------------------------------------------------------------

    def _setup_first(self, what: str, span: Span) -> None:
        if self._s.moved_at is not None:
            raise _fail(
                f"'{what}' must come before any motion (the arm first moves at line "
                f"{self._s.moved_at})",
                span, "move it to the top of the script",
            )  # fmt: skip

    def _SensorStmt(self, st: S.SensorStmt, env: _Env, frame: _Frame) -> None:
        names = [s.value for s in Sensor]
        if st.sensor not in names:
            raise _fail(f"unknown sensor '{st.sensor}' (choose {' or '.join(names)})",
                        st.name_span, did_you_mean(st.sensor, names))  # fmt: skip
        self._setup_first("sensor", st.span)
        self._s.setup = replace(self._s.setup, sensor=Sensor(st.sensor))

    def _RatesStmt(self, st: S.RatesStmt, env: _Env, frame: _Frame) -> None:
        self._setup_first("rates", st.span)
        seen: dict[str, float] = {}
        for kind, e in st.items:
            if kind in seen:
                raise _fail(f"the {kind} rate is given twice", e.span)
            seen[kind] = self._positive(e, U.FREQUENCY, env, f"the {kind} rate")
        setup = self._s.setup
        servo = seen.get("servo", setup.servo_rate_hz)
        if "servo" in seen and not (
            divides(seen["servo"], PHYSICS_RATE_HZ) and seen["servo"] >= min(servo_rate_choices())
        ):
            e = next(e for k, e in st.items if k == "servo")
            raise _fail(
                f"the servo rate must be 10 Hz or more and divide the {PHYSICS_RATE_HZ} Hz "
                f"physics rate, got {seen['servo']:g} Hz",
                e.span, "choose one of " + ", ".join(f"{r}Hz" for r in servo_rate_choices()),
            )  # fmt: skip
        if "dynamics" in seen:
            dyn = seen["dynamics"]
            base = servo if servo is not None else PHYSICS_RATE_HZ
            if not divides(dyn, base):
                e = next(e for k, e in st.items if k == "dynamics")
                what = f"the {base:g} Hz servo rate" if servo is not None else "the physics rate"
                raise _fail(
                    f"the dynamics rate must divide {what}, got {dyn:g} Hz",
                    e.span,
                    "choose one of "
                    + ", ".join(f"{r}Hz" for r in dynamics_rate_choices(base)[:12]),
                )
        elif (
            servo is not None
            and setup.dynamics_rate_hz is not None
            and not divides(setup.dynamics_rate_hz, servo)
        ):
            raise _fail(
                f"the dynamics rate {setup.dynamics_rate_hz:g} Hz does not divide "
                f"the servo rate {servo:g} Hz",
                st.span,
            )
        self._s.setup = replace(
            setup,
            servo_rate_hz=seen.get("servo", setup.servo_rate_hz),
            dynamics_rate_hz=seen.get("dynamics", setup.dynamics_rate_hz),
        )

    def _GainsStmt(self, st: S.GainsStmt, env: _Env, frame: _Frame) -> None:
        group = _GAINS.get(st.group)
        if group is None:
            raise _fail(f"unknown gains '{st.group}' (choose {', '.join(_GAINS)})",
                        st.group_span, did_you_mean(st.group, _GAINS))  # fmt: skip
        values: dict[str, float] = {}
        for name, span, e in st.items:
            if name not in group:
                raise _fail(
                    f"'{st.group}' gains are {', '.join(group)}; got '{name}'",
                    span, did_you_mean(name, group),
                )  # fmt: skip
            q = self._eval(e, env)
            if q.dim != U.NONE:
                raise _fail(
                    f"gains are bare numbers (kp in 1/s², kv and ki in 1/s, kf none), "
                    f"got {U.dim_name(q.dim)}",
                    e.span,
                )
            if not math.isfinite(q.si) or q.si < 0:
                raise _fail(f"the gain {name} must be zero or positive", e.span)
            values[group[name]] = q.si
        self._s.gains = replace(self._s.gains, **values)  # type: ignore[arg-type]

    def _FrameStmt(self, st: S.FrameStmt, env: _Env, frame: _Frame) -> None:
        if st.which not in ("force", "torque"):
            raise _fail(f"unknown frame '{st.which}' (choose force or torque)", st.which_span,
                        did_you_mean(st.which, ("force", "torque")))  # fmt: skip
        if st.matrix is not None:
            rows = []
            for v in st.matrix:
                if len(v.items) != 3:
                    raise _fail(f"a matrix row has 3 numbers, got {len(v.items)}", v.span)
                rows.append([self._need(x, U.NONE, env, "a matrix entry") for x in v.items])
            M = np.array(rows)
            det = float(np.linalg.det(M))
            if not np.allclose(M @ M.T, np.eye(3), atol=1e-6) or det < 0:
                raise _fail(
                    f"this matrix is not a rotation (rows must be orthonormal with "
                    f"determinant +1; determinant {det:.4g})",
                    st.span, "rows are the frame's x, y, z axes written in the base frame",
                )  # fmt: skip
            # re-orthonormalise what the user rounded (polar decomposition)
            u, _, vt = np.linalg.svd(M)
            S_new = u @ vt
        else:
            R = np.eye(3)
            for r in st.rotations:
                if r.axis not in _TRANSLATION:
                    raise _fail(f"rotate about x, y or z, got '{r.axis}'", r.span,
                                f"did you mean '{r.axis[1]}'?")  # fmt: skip
                angle = self._need(r.angle, U.ANGLE, env, "the rotation")
                R = R @ _axis_rotation(r.axis, angle)  # intrinsic: each about the new axes
            S_new = R.T  # rows of S are the frame's axes in the base frame
        S_mat = as_mat3(np.array(_clean(S_new.reshape(-1))).reshape(3, 3))
        if st.which == "force":
            self._s.S_f = S_mat
        else:
            self._s.S_tau = S_mat

    def _LimitStmt(self, st: S.LimitStmt, env: _Env, frame: _Frame) -> None:
        if st.what == "force":
            f = self._positive(st.value, U.FORCE, env, "the force limit")
            rng = SENSOR_RANGE_N[self._sensor]
            if f > rng:
                self._diags.append(warning(
                    f"the force limit {U.fmt(f, 'lb')} is above the "
                    f"{self._sensor.value} sensor's range {U.fmt(rng, 'lb')}",
                    st.value.span))  # fmt: skip
            self._s.limits = replace(self._s.limits, force_N=f)
        elif st.what == "speed":
            v = self._positive(st.value, U.VELOCITY, env, "the speed limit")
            if self._s.speed_m_s is not None and self._s.speed_m_s > v:
                raise _fail("the default speed is over this limit", st.value.span)
            self._s.limits = replace(self._s.limits, speed_m_s=v)
        else:
            raise _fail(f"unknown limit '{st.what}' (choose force or speed)", st.what_span,
                        did_you_mean(st.what, ("force", "speed")))  # fmt: skip

    def _SpeedStmt(self, st: S.SpeedStmt, env: _Env, frame: _Frame) -> None:
        self._s.speed_m_s = self._speed(st.value, env)

    # --- motion --------------------------------------------------------------------------

    def _MoveStmt(self, st: S.MoveStmt, env: _Env, frame: _Frame) -> None:
        s = self._s
        if st.axis is None or st.distance is None:
            self._all_position()
            self._emit(Kind.MOVE, Hold(), Termination(on_reached=True), st.span)
            return
        i = _AXIS_INDEX[st.axis]
        rot = i >= 3
        d = self._need(st.distance, U.ANGLE if rot else U.LENGTH, env, "the distance")
        speed, duration = self._pace(st.pace, env, rotation=rot)
        direction = self._axis_dir6(st.axis)
        delta = _clean(np.asarray(direction) * d)
        move_dir = np.asarray(delta[:3]) / abs(d) if (d != 0 and not rot) else None
        # 'until contact' on a move ends on contact or when the move completes: its guard
        # lies beyond the move's end, and no timeout races a slow move
        term = self._ending(st.ending, env, contact_dir=move_dir,
                            travel_m=abs(d) + CONTACT_TRAVEL_M,
                            default=Termination(on_reached=True), timeout=None)  # fmt: skip
        self._set_mode(i, AxisMode.POSITION)
        if i in s.contact and (d == 0 or math.copysign(1.0, d) != s.contact[i]):
            del s.contact[i]  # moving away from the surface (or holding): no longer pressing
        self._emit(Kind.MOVE, MoveRelative(delta, speed, duration), term, st.span)  # type: ignore[arg-type]

    def _vector(self, v: S.Vector, n: int, unit: str, unit_span: Span, dim: U.Dim, env: _Env,
                what: str) -> tuple[float, ...]:  # fmt: skip
        u = U.UNITS.get(unit)
        if u is None or u.dim != dim:
            hint = did_you_mean(unit, U.units_of(dim)) or "units: " + ", ".join(U.units_of(dim))
            raise _fail(f"expected a unit of {U.describe(dim)} for {what}, got '{unit}'",
                        unit_span, hint)  # fmt: skip
        if len(v.items) != n:
            shape = "(x, y, z)" if n == 3 else "(q1, q2, q3, q4, q5, q6)"
            raise _fail(f"expected {n} numbers for {what}, got {len(v.items)}", v.span,
                        f"write {what} as {shape} followed by the unit")  # fmt: skip
        vals = tuple(self._need(x, U.NONE, env, f"{what} (the unit follows the parentheses)")
                     for x in v.items)  # fmt: skip
        if dim == U.LENGTH and self._s.length_unit is None:
            self._s.length_unit = unit
        return tuple(x * u.to_si for x in vals)

    def _MoveToStmt(self, st: S.MoveToStmt, env: _Env, frame: _Frame) -> None:
        pos = self._vector(st.position, 3, st.unit, st.unit_span, U.LENGTH, env, "a position")
        rpy = None
        if st.orient is not None:
            assert st.orient_unit is not None and st.orient_unit_span is not None
            rpy = self._vector(st.orient, 3, st.orient_unit, st.orient_unit_span, U.ANGLE, env,
                               "an orientation")  # fmt: skip
        speed, duration = self._pace(st.pace, env)
        for i in range(6 if rpy is not None else 3):
            self._set_mode(i, AxisMode.POSITION)
        self._s.contact.clear()
        self._emit(Kind.MOVE, MoveAbsolute(pos, rpy, speed, duration),  # type: ignore[arg-type]
                   Termination(on_reached=True), st.span)  # fmt: skip

    def _MoveJointsStmt(self, st: S.MoveJointsStmt, env: _Env, frame: _Frame) -> None:
        n = self.robot.n_joints
        q = self._vector(st.angles, n, st.unit, st.unit_span, U.ANGLE, env, "the joint angles")
        self._check_joints(st, q)
        _, duration = self._pace(st.pace, env, joints=True)
        self._all_position()
        self._s.contact.clear()
        self._emit(Kind.MOVE_JOINTS, MoveJoints(q, duration),
                   Termination(on_reached=True), st.span)  # fmt: skip

    def _HomeStmt(self, st: S.HomeStmt, env: _Env, frame: _Frame) -> None:
        _, duration = self._pace(st.pace, env, joints=True)
        self._all_position()
        self._s.contact.clear()
        home = self.robot.home_rad
        self._emit(Kind.HOME, MoveJoints(home, duration), Termination(on_reached=True),
                   st.span)  # fmt: skip

    # --- contact and force ----------------------------------------------------------------

    def _ContactStmt(self, st: S.ContactStmt, env: _Env, frame: _Frame) -> None:
        if st.axis not in _TRANSLATION:
            raise _fail(f"contact is made along x, y or z, got '{st.axis}'",
                        st.axis_span or st.span)  # fmt: skip
        i = _AXIS_INDEX[st.axis]
        if st.velocity is None:
            v = DEFAULT_APPROACH_M_S
            self._check_speed(v, st.span)
        else:
            v = self._need(st.velocity, U.VELOCITY, env, "the approach velocity")
            if v == 0:
                raise _fail("the approach velocity must not be zero", st.velocity.span,
                            "its sign gives the direction, e.g. at -2in/s")  # fmt: skip
            self._check_speed(v, st.velocity.span)
        travel = CONTACT_TRAVEL_M
        if st.within is not None:
            travel = self._positive(st.within, U.LENGTH, env, "the travel")
        t_damp = DAMPING_TIME_S
        if st.damping_time is not None:
            t_damp = self._positive(st.damping_time, U.TIME, env, "the damping time")
        axis_base = _base_direction(self._s.S_f, i)
        sign = math.copysign(1.0, v)
        guard = ContactGuard(_clean(axis_base * sign), CONTACT_THRESHOLD_N, travel)  # type: ignore[arg-type]
        self._all_position()
        self._emit(Kind.APPROACH, Approach(_clean(axis_base * v)),  # type: ignore[arg-type]
                   Termination(contact=guard), st.span, phase=Phase.FREE)  # fmt: skip
        if st.damping:
            self._set_mode(i, AxisMode.FORCE, 0.0)
            self._emit(Kind.IMPACT, Hold(), Termination(duration_s=t_damp), st.span,
                       phase=Phase.IMPACT, force=ZERO6)  # fmt: skip
        self._s.contact[i] = sign
        self._set_mode(i, AxisMode.FORCE, sign * PRELOAD_N)  # keep pressing lightly

    def _ForceStmt(self, st: S.ForceStmt, env: _Env, frame: _Frame) -> None:
        rot = st.axis in _ROTATION
        if st.kind == "force" and rot:
            raise _fail("a force acts along x, y or z; use 'torque' for rx, ry, rz",
                        st.axis_span)  # fmt: skip
        if st.kind == "torque" and not rot:
            raise _fail("a torque acts about rx, ry or rz; use 'force' for x, y, z",
                        st.axis_span)  # fmt: skip
        i = _AXIS_INDEX[st.axis]
        v = self._need(st.value, U.TORQUE if rot else U.FORCE, env, f"the {st.kind}")
        if rot:
            self._check_torque(v, st.value.span)
        else:
            self._check_force(v, st.value.span)
            if v != 0 and i not in self._s.contact:
                self._diags.append(warning(
                    f"force along {st.axis} where no contact was made: it will accelerate "
                    f"the arm into free space",
                    st.span, f"make contact first, e.g. 'contact {st.axis} with damping'",
                ))  # fmt: skip
        contact_dir = None
        if not rot and v != 0:
            contact_dir = _base_direction(self._s.S_f, i) * math.copysign(1.0, v)
        term = self._ending(
            st.ending, env, contact_dir=contact_dir, travel_m=CONTACT_TRAVEL_M,
            default=Termination(on_settled=True, timeout_s=SETTLE_TIMEOUT_S,
                                timeout_is_fault=False),
        )  # fmt: skip
        self._set_mode(i, AxisMode.FORCE, v)
        self._emit(Kind.FORCE, Hold(), term, st.span)

    def _FreeStmt(self, st: S.FreeStmt, env: _Env, frame: _Frame) -> None:
        if len(set(st.axes)) != len(st.axes):
            raise _fail("an axis is named twice", st.span)
        term = self._ending(
            st.ending, env, contact_dir=None, travel_m=CONTACT_TRAVEL_M,
            default=Termination(on_settled=True, timeout_s=SETTLE_TIMEOUT_S,
                                timeout_is_fault=False),
        )  # fmt: skip
        for a in st.axes:
            self._set_mode(_AXIS_INDEX[a], AxisMode.FREE)
        self._emit(Kind.FREE, Hold(), term, st.span)

    def _WaitStmt(self, st: S.WaitStmt, env: _Env, frame: _Frame) -> None:
        if st.time is not None:
            t = self._positive(st.time, U.TIME, env, "the wait", zero_ok=True)
            self._emit(Kind.WAIT, Hold(), Termination(duration_s=t), st.span)
            return
        assert st.until is not None
        term = self._until(st.until, env, None, CONTACT_TRAVEL_M, Termination())
        self._emit(Kind.WAIT, Hold(), term, st.span)

    # --- structure ---------------------------------------------------------------------------

    def _LetStmt(self, st: S.LetStmt, env: _Env, frame: _Frame) -> None:
        if st.name in self._s.procs:
            raise _fail(f"'{st.name}' is already a procedure", st.name_span)
        old = env.vars.get(st.name) if not (frame.in_block or frame.calls) else None
        try:
            env.vars[st.name] = new = self._eval(st.value, env)
            if old is not None:
                self._diags.append(warning(
                    f"'{st.name}' is bound again: it was {U.fmt_si(old.si, old.dim, old.unit)}, "
                    f"now {U.fmt_si(new.si, new.dim, new.unit)}",
                    st.name_span, "statements after this line see the new value"))
        except _StatementError:
            if env.get(st.name) is None:
                self._unresolved.add(st.name)  # its uses would only repeat the error
            raise

    def _RepeatStmt(self, st: S.RepeatStmt, env: _Env, frame: _Frame) -> None:
        n = self._need(st.count, U.NONE, env, "the repeat count")
        if n != int(n) or n < 0:
            raise _fail(f"the repeat count must be a whole number, got {n:g}", st.count.span)
        if n > MAX_REPEAT:
            raise _fail(f"the repeat count is over {MAX_REPEAT}", st.count.span)
        inner = replace(frame, in_block=True)
        for _ in range(int(n)):
            if not self._block(st.body, env, inner):
                break  # the same mistakes would repeat

    def _ProcStmt(self, st: S.ProcStmt, env: _Env, frame: _Frame) -> None:
        if frame.in_block or frame.calls:
            raise _fail("procedures are defined at the top level, not inside a block", st.span)
        if st.name in STATEMENT_WORDS:
            raise _fail(f"'{st.name}' is a statement word", st.name_span)
        dup = {p for p in st.params if st.params.count(p) > 1}
        if dup:
            self._unresolved.add(st.name)  # its calls would only repeat the error
            raise _fail(f"parameter '{sorted(dup)[0]}' is named twice", st.span)
        known = set(st.params) | set(env.names())
        try:
            self._check_body(st, st.body, known)
        except _StatementError:
            self._unresolved.add(st.name)  # its calls would only repeat the error
            raise
        if st.name in self._s.procs:
            self._diags.append(warning(
                f"procedure '{st.name}' is defined again (line {self._s.procs[st.name].span.line}"
                " before)", st.name_span, "calls after this line run the new body"))
        self._s.procs[st.name] = st

    def _check_body(self, proc: S.ProcStmt, body: tuple[S.Stmt, ...], known: set[str]) -> None:
        """Names and calls of a body, at definition (units are checked at each call)."""
        for b in body:
            if isinstance(b, S.LetStmt):
                self._names_in(b.value, known)
                known.add(b.name)
            elif isinstance(b, S.CallStmt):
                if b.name == proc.name:
                    raise _fail(f"recursion: '{proc.name}' calls itself; procedures cannot "
                                f"recurse", b.name_span)  # fmt: skip
                if b.name not in self._s.procs:
                    if b.name in self._unresolved:
                        raise _StatementError(None)
                    raise _fail(f"unknown procedure '{b.name}'", b.name_span,
                                did_you_mean(b.name, self._s.procs))  # fmt: skip
                for a in b.args:
                    self._names_in(a, known)
            elif isinstance(b, S.RepeatStmt):
                self._names_in(b.count, known)
                self._check_body(proc, b.body, known)
            elif isinstance(b, S.ProcStmt):
                raise _fail("procedures are defined at the top level, not inside a block", b.span)
            else:
                for e in _exprs_of(b):
                    self._names_in(e, known)

    def _names_in(self, e: S.Expr, known: set[str]) -> None:
        if isinstance(e, S.Name) and e.name not in known:
            if e.name in self._unresolved:
                raise _StatementError(None)
            raise _fail(f"unknown name '{e.name}'", e.span, did_you_mean(e.name, known))
        if isinstance(e, S.Neg):
            self._names_in(e.operand, known)
        if isinstance(e, S.BinOp):
            self._names_in(e.left, known)
            self._names_in(e.right, known)

    def _CallStmt(self, st: S.CallStmt, env: _Env, frame: _Frame) -> None:
        proc = self._s.procs.get(st.name)
        if proc is None:
            if st.name in self._unresolved:
                raise _StatementError(None)  # its definition did not parse
            raise _fail(f"unknown procedure '{st.name}'", st.name_span,
                        did_you_mean(st.name, self._s.procs))  # fmt: skip
        if any(name == st.name for name, _ in frame.calls):
            raise _fail(f"recursion: '{st.name}' calls itself (through "
                        f"{' → '.join(n for n, _ in frame.calls)})", st.name_span)  # fmt: skip
        if len(st.args) != len(proc.params):
            raise _fail(
                f"'{proc.name}' expects {len(proc.params)} argument"
                f"{'' if len(proc.params) == 1 else 's'} ({', '.join(proc.params)}), "
                f"got {len(st.args)}",
                st.span, f"defined at line {proc.span.line}",
            )  # fmt: skip
        values = {p: self._eval(a, env) for p, a in zip(proc.params, st.args, strict=True)}
        global_env = env
        while global_env.parent is not None:
            global_env = global_env.parent
        local = _Env(values, global_env)
        inner = _Frame(calls=(*frame.calls, (st.name, st.span.line)), in_block=True,
                       site=frame.site or st.span)  # fmt: skip
        self._block(proc.body, local, inner)


def _statement_text(span: Span) -> str:
    """The text of one statement (not its whole line, which may hold several)."""
    if span.end_line == span.line and span.text:
        return span.text[span.column - 1 : span.end_column - 1].strip()
    return span.text.strip()


def _exprs_of(st: S.Stmt) -> list[S.Expr]:
    """Every expression of a simple statement (for name checks at definition)."""
    out: list[S.Expr] = []

    def add(x: object) -> None:
        if isinstance(x, S.Number | S.QuantityLit | S.BadQuantity | S.Name | S.Neg | S.BinOp):
            out.append(x)
        elif isinstance(x, S.Vector):
            out.extend(x.items)
        elif isinstance(x, S.Pace | S.For):
            add(x.value if isinstance(x, S.Pace) else x.time)
        elif isinstance(x, S.Until):
            for c in x.conds:
                if isinstance(c, S.CondCompare):
                    out.append(c.value)
            if x.timeout is not None:
                out.append(x.timeout)
        elif isinstance(x, S.Rotation):
            out.append(x.angle)
        elif isinstance(x, tuple):
            for y in x:
                add(y)

    for name in getattr(st, "__dataclass_fields__", {}):
        if name != "span":
            add(getattr(st, name))
    return out


def compile_source(text: str, file: str = "<script>") -> Program:
    """Compile a whole script. Raises ``CosmosSyntaxError`` or ``CompileError``."""
    c = Compiler(file)
    c.compile(text)
    return c.program()


def read_script(path: str | Path) -> str:
    """The text of a script file (UTF-8, a BOM allowed); a missing, unreadable or
    binary file is a ``SourceFileError`` that says which in words."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        why = "no such file"
    except IsADirectoryError:
        why = "it is a folder, not a script"
    except PermissionError:
        why = "permission denied"
    except UnicodeDecodeError as e:
        why = f"not a text file (byte {e.start} is not UTF-8)"
    except OSError as e:
        why = e.strerror or type(e).__name__
    raise SourceFileError([error(f"cannot read {p}: {why}", None)])


def compile_file(path: str | Path) -> Program:
    """Compile a script file; a missing or unreadable file is a ``SourceFileError``."""
    return compile_source(read_script(path), str(path))
