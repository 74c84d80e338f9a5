"""`cosmos run FILE`: run a task script on the simulated arm (or, ``--connect``, on a
real one) and show what happened.

Output: a transient progress bar in simulated time (only on a terminal), one line
per statement as it ends (line, text, how it ended, key figures), then the
summary table. Nothing is written unless asked (``--trace``, ``--summary-json``,
``--plot``, ``--video``). Exit codes: 0 fine; 1 the user's error (the script does
not compile, a run-time fault — after the safe stop — or an output that cannot
be written); 2 bad usage; 130 interrupted (Ctrl-C: a clean stop at the next servo
tick, then the safe stop). See docs/run.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from runtime import robots
from runtime.drivers.connect import INSTALL_HINT
from runtime.errors import CosmosError
from runtime.instructions import Instruction, Kind, Sensor
from runtime.knobs import KNOBS, Knob, KnobValueError
from runtime.robots import RobotError

if TYPE_CHECKING:
    from rich.console import Console

    from cosmos_lang.running.session import ExecResult, Session, StatementResult
    from cosmos_lang.running.summary import RunSummary

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130

PROGRESS_EVERY_S = 0.005
"""Simulated time between progress-bar updates (the bar itself redraws at 10 Hz)."""
VIEWER_EVERY_S = 1.0 / 60.0
PLAIN_WIDTH = 120


class UsageError(CosmosError):
    """Options that make no sense together or out of range (exit 2)."""


def _positive_seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return v


def _knob_type(knob: Knob) -> Callable[[str], float]:
    """An argparse ``type`` that checks a number as ``knob`` takes it (its unit optional)."""

    def parse(text: str) -> float:
        try:
            return knob.parse(text)
        except KnobValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    parse.__name__ = knob.name  # argparse names the type in its message
    return parse


def _pair_type(knob: Knob) -> Callable[[str], tuple[str, str]]:
    """An argparse ``type`` for a ``param`` knob's ``KEY=VALUE`` (the value is checked
    against the scene by the checker, where the scene is known)."""

    def parse(text: str) -> tuple[str, str]:
        try:
            return knob.pair(text)
        except KnobValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    parse.__name__ = knob.name
    return parse


def add_knob_argument(p: Any, knob: Knob) -> None:
    """``knob``'s option (``runtime.knobs``: its flag, values, help); not given, it is
    None (the script's setting, else the run-time default)."""
    assert knob.flag is not None
    kw: dict[str, Any] = {"dest": knob.name, "default": None, "help": knob.help}
    if knob.kind == "param":
        kw.update(type=_pair_type(knob), action="append")
    elif knob.kind != "choice":
        kw["type"] = _knob_type(knob)
    elif not knob.any_name:
        kw["choices"] = list(knob.choices)
    if knob.metavar is not None:
        kw["metavar"] = knob.metavar
    p.add_argument(knob.flag, **kw)


def add_robot_argument(p: Any) -> None:
    """``--robot NAME|PATH`` (check, compile, run, repl: one spelling, one help)."""
    add_knob_argument(p, KNOBS["robot"])


SCENE_KNOBS = ("scene", "scene_param", "tool", "noslip")
"""The knobs of what the tool touches and with what (check, compile, run, repl, identify)."""


def add_scene_arguments(p: Any) -> None:
    """``--scene``, ``--scene-param``, ``--tool``, ``--noslip`` (one spelling, one help)."""
    for name in SCENE_KNOBS:
        add_knob_argument(p, KNOBS[name])


def scene_keywords(args: argparse.Namespace) -> dict[str, Any]:
    """The scene options given, as ``Compiler`` (and ``compile_with``) takes them."""
    o = {k: KNOBS[n].to_config(v) for n in SCENE_KNOBS
         for k in (KNOBS[n].field,) if (v := getattr(args, n, None)) is not None}
    return {"scene": o.get("scene"), "scene_params": o.get("scene_params", ()),
            "tool": o.get("tool"), "noslip": o.get("friction_noslip")}


def add_k_env_argument(p: Any) -> None:
    """``--k-env N/m`` of ``cosmos check`` and ``compile``: the table's stiffness the run
    will have (``cosmos run --k-env``), which the force loop's advice assumes."""
    add_knob_argument(p, KNOBS["k_env"])


def knob_options(args: argparse.Namespace) -> dict[str, Any]:
    """The knobs given on the command line, as ``SessionOptions`` fields and values."""
    out: dict[str, Any] = {}
    for k in KNOBS.values():
        v = getattr(args, k.name, None)
        if k.flag is not None and v is not None:
            out[k.field] = k.to_config(v)
    return out


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of `cosmos run` (docs/run.md)."""
    p.add_argument("file", help="the task script (.cos)")
    out = p.add_argument_group("outputs (nothing is written unless asked)")
    out.add_argument("--trace", metavar="OUT.csv",
                     help="every servo tick as CSV (SI, base frame)")
    out.add_argument("--summary-json", metavar="OUT.json",
                     help="the summary's figures and the plant's parameters as JSON")
    out.add_argument("--plot", metavar="OUT.png",
                     help="a Figure 5-style plot of sensed and desired force")
    out.add_argument("--video", metavar="OUT.mp4",
                     help="render the run offscreen to an mp4 (headless: MUJOCO_GL=egl)")
    out.add_argument("--view", action="store_true",
                     help="watch in the MuJoCo viewer (needs a display; implies --realtime)")
    out.add_argument("-q", "--quiet", action="store_true",
                     help="no per-statement lines (the summary still prints)")
    sim = p.add_argument_group("simulation (override the script's settings)")
    for knob in KNOBS.values():
        if knob.flag is not None:
            add_knob_argument(sim, knob)
    sim.add_argument("--realtime", action="store_true",
                     help="pace the simulation to the wall clock")
    sim.add_argument("--max-time", type=_positive_seconds, default=None, metavar="S",
                     help="stop after this much simulated time (a safety net)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="override a top-level 'let' of the script (e.g. --set press=-30oz; "
                        "checked like the script's own value); repeatable")
    sim.add_argument("--inject", action="append", default=[], metavar="KIND@TIME[=VALUE]",
                     help="inject a sensor or actuator fault at TIME s of simulated time "
                          "(repeatable): sensor-freeze, sensor-spike=F, sensor-bias=F "
                          "(N, along base z), torque-loss=J (joint), latency=N (periods), "
                          "stall=MS (a late tick)")
    add_connect_arguments(p)


def add_connect_arguments(p: Any) -> None:
    """``--connect``, ``--ft``, ``--contact`` (run and identify; docs/hardware.md)."""
    hw = p.add_argument_group("a real arm (docs/hardware.md)")
    hw.add_argument("--connect", metavar="franka://HOST", default=None,
                    help="run on a real Franka FR3 over libfranka's torque control instead "
                         f"of the simulator (needs pylibfranka: {INSTALL_HINT}); the servo "
                         "rate is the robot's 1000 Hz")
    hw.add_argument("--ft", metavar="netft://HOST[:PORT]", default=None,
                    help="with --connect: the ATI Net F/T force sensor (RDT); without it the "
                         "force is the robot's own estimate (a warning says so)")
    hw.add_argument("--contact", metavar="FIT.json", default=None,
                    help="the contact model to design the force loop from: `cosmos "
                         "identify --json`'s fit (default: the simulated plant's own; over "
                         "--connect the sensor's rated stiffness in series with --k-env)")


def _options(args: argparse.Namespace) -> Any:
    from cosmos_lang.running.session import SessionOptions

    return SessionOptions(
        **knob_options(args),
        realtime=bool(args.realtime or args.view),
        max_time_s=args.max_time,
        inject=_injections(args.inject),
        connect=args.connect,
        ft=args.ft,
        contact=read_contact(args.contact),
    )


def read_contact(path: str | None) -> dict[str, Any] | None:
    """``--contact FIT.json``: ``cosmos identify --json``'s fit (a usage error if it is not
    one); the session makes it the contact model for the run's sensor."""
    if path is None:
        return None
    try:
        fit = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise UsageError(f"--contact {path}: cannot read a contact model ({e})") from None
    if not isinstance(fit, dict) or "k_e_N_m" not in fit:
        raise UsageError(f"--contact {path}: not a contact model (expected `cosmos "
                         "identify --json`'s output, with k_e_N_m)")
    fit["where"] = path
    return fit


def _connect_usage(args: argparse.Namespace) -> None:
    """What the options ask that cannot run over ``--connect`` (usage errors), and
    ``--ft`` without it."""
    if args.connect is None:
        if args.ft is not None:
            raise UsageError("--ft names the force sensor of a real arm: give --connect too")
        return
    from cosmos_lang.running.connect import usage_problems
    from runtime.drivers.connect import ConnectError, robot_address, sensor_address

    try:
        address = robot_address(args.connect)
        if args.ft is not None:
            sensor_address(args.ft)
    except ConnectError as e:
        raise UsageError(str(e)) from None
    knobs = [k.name for k in KNOBS.values() if k.flag is not None
             and getattr(args, k.name, None) is not None]
    flags = [f"--{f}" for f in ("video", "view", "realtime") if getattr(args, f, None)]
    kinds = [spec.partition("@")[0].strip() for spec in args.inject]
    problems = usage_problems(address, robot=args.robot, servo_rate_hz=args.servo_rate,
                              dynamics_rate_hz=args.dynamics_rate, knobs=knobs, flags=flags,
                              injections=kinds)
    if problems:
        raise UsageError("; ".join(problems))


def _injections(specs: list[str]) -> tuple[Any, ...]:
    """``--inject`` values → ``runtime.faults.Injection`` (a bad one is a usage error)."""
    from runtime.faults import InjectionError, parse_injection

    out = []
    for spec in specs:
        try:
            out.append(parse_injection(spec))
        except InjectionError as e:
            raise UsageError(f"--inject {e}") from None
    return tuple(out)


def _check_outputs(args: argparse.Namespace) -> None:
    """Every output's folder must exist before anything runs (a typo should not cost a run)."""
    for opt in ("trace", "summary_json", "plot", "video"):
        path = getattr(args, opt)
        if path is None:
            continue
        flag = f"--{opt.replace('_', '-')}"
        if Path(path).is_dir():
            raise UsageError(f"{flag} {path}: is a folder; give a file name")
        folder = Path(path).resolve().parent
        if not folder.is_dir():
            raise UsageError(f"{flag} {path}: no such folder {folder}")


def _console(stream: Any) -> Console:
    from rich.console import Console

    c = Console(file=stream, highlight=False, no_color="NO_COLOR" in os.environ)
    if not c.is_terminal:
        c.width = max(c.width, PLAIN_WIDTH)  # logs and pipes: room for the whole table
    return c


# --- statement lines ------------------------------------------------------------------


def _fmt_force(v_N: float, unit: tuple[str, float]) -> str:
    name, size = unit
    return f"{v_N / size:.2f} {name}" if name != "N" else f"{v_N:.2f} N"


def statement_figures(st: StatementResult, instr: Instruction | None,
                      force_unit: tuple[str, float], length_unit: tuple[str, float],
                      clipped: bool = False) -> str:
    """The key figures of one finished statement, in the script's units (``clipped``:
    the sensor saturated during it, so its peak is a lower bound)."""
    import numpy as np

    from cosmos_lang.running.summary import force_axis

    if st.ended in ("fault", "interrupted"):
        return f"at t = {st.end_s:.3f} s"
    parts = [f"{st.duration_s * 1e3:.0f} ms" if st.duration_s < 1 else f"{st.duration_s:.2f} s"]
    F = np.asarray(st.force_end_N[:3])
    lname, lsize = length_unit
    if instr is not None and instr.kind is Kind.APPROACH and st.travel_m is not None:
        parts.append(f"travel {st.travel_m / lsize:.3g} {lname}")
        parts.append(f"contact at t = {st.end_s:.3f} s")
    elif instr is not None and float(np.linalg.norm(instr.force_desired[:3])) > 0:
        u = force_axis(np.asarray(instr.force_desired))
        f_d = float(np.asarray(instr.force_desired[:3]) @ u)
        parts.append(f"F = {_fmt_force(float(F @ u), force_unit)} "
                     f"(desired {_fmt_force(f_d, force_unit)})")
    elif instr is not None and instr.kind is Kind.IMPACT:
        parts.append(f"peak {'≥ ' if clipped else ''}{_fmt_force(st.peak_force_N, force_unit)}")
    if instr is not None and instr.kind in (Kind.MOVE, Kind.HOME, Kind.MOVE_JOINTS):
        # in the script's length unit (and mm), the rotation too where it was judged
        err = f"error {st.pose_error_m / lsize:.3g} {lname}"
        if lname != "mm":
            err += f" ({st.pose_error_m * 1e3:.3f} mm)"
        rad = st.outcome.pose_error_rad if st.outcome is not None else 0.0
        if rad > 1e-5:  # (a rotation judged and not nil)
            err += f", {math.degrees(rad):.3f}°"
        parts.append(err)
    return ", ".join(parts)


class _Display:
    """The progress bar (terminal only) and the statement lines."""

    def __init__(self, console: Console, program: Any, quiet: bool, live: bool = True) -> None:
        self.console = console
        self.program = program
        self.quiet = quiet
        # (over a real arm no progress bar: its refresh thread would compete with the
        # servo loop for the interpreter)
        self.live = live and console.is_terminal and not console.is_dumb_terminal
        self._progress: Any = None
        self._task: Any = None
        self._next_update_s = 0.0
        self._lines = {i.source.line: i.source.text.strip() for i in program.instructions}
        self.total_s = estimate_duration_s(program.instructions)

    def __enter__(self) -> _Display:
        if self.live:
            from rich.progress import BarColumn, Progress, TextColumn

            self._progress = Progress(
                TextColumn("[bold]t = {task.completed:6.3f} s"),
                BarColumn(),
                TextColumn("{task.description}"),
                console=self.console, transient=True,
            )
            self._progress.start()
            self._task = self._progress.add_task("", total=max(self.total_s, 1e-3))
        return self

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.stop()

    def tick(self, sim: Any) -> None:
        t = float(sim.t_s)
        if self._progress is None or t < self._next_update_s:
            return
        self._next_update_s = t + PROGRESS_EVERY_S
        src = sim.current_source
        line = 0 if src is None else src.line
        text = self._lines.get(line, "")
        self._progress.update(self._task, completed=t,
                              total=max(self.total_s, t),
                              description=f"line {line}: {text}" if line else "")

    def statement(self, st: StatementResult, session: Session) -> None:
        if self.quiet:
            return
        from rich.text import Text

        instr = (self.program.instructions[st.index]
                 if 0 <= st.index < len(self.program.instructions) else None)
        style = {"fault": "bold red", "interrupted": "bold yellow"}.get(st.ended, "green")
        row = Text()
        row.append(f"{st.source.line:4d}  ", style="dim")
        row.append(f"{st.source.text.strip()[:40]:<40}  ")
        row.append(f"{st.kind.value:<11} ", style="dim")
        row.append(f"{st.ended:<8} ", style=style)  # (a space after `interrupted` too)
        clipped = instr is not None and instr.kind is Kind.IMPACT and _saturated_during(
            session, st.start_s, st.end_s)
        row.append(statement_figures(st, instr, session.force_unit, session.length_unit,
                                     clipped))
        self.console.print(row, overflow="ellipsis", no_wrap=True, crop=True)


def _saturated_during(session: Session, t0_s: float, t1_s: float) -> bool:
    """Whether the force reading sat at the sensor's range between t0 and t1."""
    import numpy as np

    from runtime import metrics

    sim = session.simulation
    tr = sim.trace
    t = tr.column("t")
    sel = (t >= t0_s - 1e-9) & (t <= t1_s + 1e-9)
    if not sel.any():
        return False
    F = np.stack([tr.column(c)[sel] for c in ("fx", "fy", "fz")], axis=1)
    sensor = sim.boundary.sensor
    return bool(metrics.saturation_intervals(
        t[sel], F, metrics.saturation_level_N(sensor.range_N, sensor.resolution_N)))


def estimate_duration_s(instructions: tuple[Instruction, ...] | list[Instruction]) -> float:
    """A rough simulated duration for the progress bar's length."""
    from runtime.instructions import Approach, MoveAbsolute, MoveJoints, MoveRelative

    total = 0.0
    for ins in instructions:
        term, m = ins.termination, ins.motion
        t = 0.0
        if isinstance(m, MoveRelative):
            dist = math.dist((0.0, 0.0, 0.0), m.delta[:3])
            t = m.duration_s or (dist / m.speed_m_s if m.speed_m_s else dist / 0.05) + 0.2
        elif isinstance(m, MoveAbsolute | MoveJoints):
            t = (m.duration_s or 1.0) + 0.2
        elif isinstance(m, Approach):
            t = 0.25
        if term.duration_s is not None:
            t = max(t, term.duration_s)
        elif term.timeout_s is not None and t == 0.0:
            t = min(term.timeout_s, 0.5)
        total += t if t > 0 else 0.1
    return total


# --- outputs ---------------------------------------------------------------------------


def write_plot(path: str | Path, session: Session, result: ExecResult, title: str,
               reference: tuple[str, float, float] | None = None) -> None:
    """The Figure 5-style plot of a run (force along the main force axis);
    ``reference = (text, rise_s, error_N)`` prints the paper's figures on it."""
    import numpy as np

    from cosmos_lang.running.summary import axis_words, force_axis
    from runtime.plot import Boundary, save_force_plot

    tr = session.trace
    a, b = result.trace_start, result.trace_end
    t = tr.column("t", a)[: b - a]
    F = np.stack([tr.column(c, a)[: b - a] for c in ("fx", "fy", "fz")], axis=1)
    Fd = np.stack([tr.column(c, a)[: b - a] for c in ("fx_d", "fy_d", "fz_d")], axis=1)
    X = np.stack([tr.column(c, a)[: b - a] for c in ("x", "y", "z")], axis=1)
    u = np.array([0.0, 0.0, 1.0])
    for ins in result.instructions:
        if float(np.linalg.norm(ins.force_desired[:3])) > 0:
            u = force_axis(np.asarray(ins.force_desired))
            break
    name = axis_words(u)
    label = f"F_{name}" if len(name) == 1 else "F along " + name
    seen: set[float] = set()
    bounds = []
    for st in result.statements:
        if st.start_s not in seen:
            seen.add(st.start_s)
            bounds.append(Boundary(st.start_s, st.source.line))
    from runtime import metrics

    sensor = session.simulation.boundary.sensor
    sat = metrics.saturation_intervals(
        t, F, metrics.saturation_level_N(sensor.range_N, sensor.resolution_N),
        period_s=float(session.simulation.servo_period_s))
    save_force_plot(
        path, t, F @ u, Fd @ u, tr.column("phase", a)[: b - a],
        unit=session.force_unit, boundaries=bounds, title=title, axis_label=label,
        position_mm=(X - X[0]) @ u * 1e3 if len(X) else None, reference=reference,
        saturation=[(iv.start_s, iv.end_s) for iv in sat],
    )


def _write_outputs(args: argparse.Namespace, session: Session, result: ExecResult,
                   summary: RunSummary, err: Console) -> bool:
    ok = True
    if args.trace:
        try:
            session.trace.to_csv(args.trace, result.trace_start)
        except OSError as e:
            err.print(f"cannot write the trace {args.trace}: {e}", style="red", markup=False)
            ok = False
    if args.summary_json:
        try:
            Path(args.summary_json).write_text(
                json.dumps(summary.to_dict(), indent=2) + "\n", encoding="utf-8")
        except OSError as e:
            err.print(f"cannot write {args.summary_json}: {e}", style="red", markup=False)
            ok = False
    if args.plot:
        try:
            write_plot(args.plot, session, result,
                       title=f"{Path(args.file).name}: contact force, {session.robot.title}")
        except CosmosError as e:
            err.print(str(e), style="red", markup=False)
            ok = False
    return ok


# --- main ------------------------------------------------------------------------------


def main(args: argparse.Namespace) -> int:
    """`cosmos run` with parsed ``args`` (see ``add_arguments``); returns the exit code."""
    out, err = _console(sys.stdout), _console(sys.stderr)
    try:
        _check_outputs(args)
        _connect_usage(args)
        options = _options(args)
    except UsageError as e:
        err.print(f"cosmos run: {e}", markup=False)
        return EXIT_USAGE
    if args.video:
        from runtime.video import VideoError, choose_gl_backend

        try:
            choose_gl_backend()  # before anything imports mujoco
        except VideoError as e:
            err.print(f"cosmos run: {e}", style="red", markup=False)
            return EXIT_ERROR

    from cosmos_lang.language.compiler import read_script
    from cosmos_lang.language.errors import LanguageError, render_all
    from cosmos_lang.language.params import ParamError, compile_with, parse_assignment

    color = err.is_terminal and "NO_COLOR" not in os.environ
    try:
        if args.robot is not None:
            robots.get(args.robot)  # a bad --robot: refused before anything compiles
        overrides = dict(parse_assignment(a) for a in getattr(args, "set", None) or ())
        text = read_script(args.file)
        robot = args.robot
        if args.connect is not None and robot is None:  # checked as the arm it runs on
            from runtime.drivers.connect import robot_address

            robot = robot_address(args.connect).robot
        compiler = compile_with(text, args.file, overrides,
                                sensor=Sensor(args.sensor) if args.sensor else None,
                                robot=robot, k_env_N_m=args.k_env,
                                **scene_keywords(args))
        program = compiler.program()
    except LanguageError as e:
        print(render_all(e.diagnostics, color), file=sys.stderr)
        return EXIT_ERROR
    except RobotError as e:  # --robot: an unknown name or a bad descriptor
        err.print(f"cosmos run: {e}", style="red", markup=False)
        return EXIT_ERROR
    except ParamError as e:
        err.print(f"cosmos run: {e}", style="red", markup=False)
        return EXIT_USAGE
    if compiler.diagnostics:
        print(render_all(compiler.diagnostics, color), file=sys.stderr)
    if args.connect is not None:
        from cosmos_lang.running.connect import script_problems
        from runtime.drivers.connect import robot_address

        problems = script_problems(text, args.file, program.setup,
                                   robot_address(args.connect),
                                   servo_rate_hz=args.servo_rate,
                                   dynamics_rate_hz=args.dynamics_rate)
        if problems:
            print(render_all(problems, color), file=sys.stderr)
            return EXIT_ERROR

    from cosmos_lang.running.session import Session

    session = Session(options, file=args.file)
    session.compiler = compiler  # the program's own state (units, modes) stays with it
    conflict = rates_conflict(args, session, program, text)
    if conflict is not None:
        message, usage = conflict
        if usage:
            err.print(f"cosmos run: {message}", style="red", markup=False)
            return EXIT_USAGE
        print(message, file=sys.stderr)
        return EXIT_ERROR
    try:
        session.simulation  # noqa: B018 - build it now: bad rates fail before anything runs
    except CosmosError as e:
        err.print(f"cosmos run: {e}", style="red", markup=False)
        if args.connect is not None:  # the arm cannot be reached or used
            return EXIT_ERROR
        return build_error_exit(args, e)
    try:
        return _run(args, session, program, out, err)
    finally:
        session.close()


def build_error_exit(args: argparse.Namespace, e: CosmosError) -> int:
    """The exit code when the arm cannot be built (``cosmos run``, ``cosmos repl``): bad
    usage when a simulation option is in it, else the user's error (a bad arm)."""
    options = ("servo_rate", "dynamics_rate", "k_sensor", "k_env")
    usage = not isinstance(e, RobotError) and (
        any(getattr(args, o, None) is not None for o in options)
        or bool(getattr(args, "inject", None)))
    return EXIT_USAGE if usage else EXIT_ERROR


def rates_conflict(args: argparse.Namespace, session: Session, program: Any,
                   text: str) -> tuple[str, bool] | None:
    """Rates that cannot run (the options' with the script's): (the message, whether an
    option is involved — a usage error — else the script's ``rates`` line, located).
    ``cosmos repl`` asks it too, of its options alone (an empty ``program``)."""
    from cosmos_lang.language.errors import Span, error, render
    from runtime.rates import (
        DEFAULT_SERVO_RATE_HZ,
        default_dynamics_rate,
        dynamics_rate_problem,
        servo_rate_problem,
    )

    es = session.effective_setup(program.setup)
    servo = es.servo_rate_hz if es.servo_rate_hz is not None else DEFAULT_SERVO_RATE_HZ
    problem = servo_rate_problem(servo)
    setup = program.setup
    involved = [args.servo_rate is not None]  # options in the problem
    scripted = [args.servo_rate is None and setup.servo_rate_hz is not None]  # the script's
    if problem is None:
        dyn = (es.dynamics_rate_hz if es.dynamics_rate_hz is not None
               else default_dynamics_rate(servo))
        problem = dynamics_rate_problem(dyn, servo)
        involved.append(args.dynamics_rate is not None)
        scripted.append(args.dynamics_rate is None and setup.dynamics_rate_hz is not None)
    if problem is None:
        return None
    line_no, line = next(((i + 1, ln) for i, ln in enumerate(text.splitlines())
                          if ln.split("#")[0].split()[:1] == ["rates"]), (0, ""))
    if any(involved):
        opts = " and ".join(f"--{o.replace('_', '-')} {getattr(args, o):g}"
                            for o in ("servo_rate", "dynamics_rate")
                            if getattr(args, o) is not None)
        where = (f" with the script's `{line.strip()}` ({args.file}:{line_no})"
                 if line_no and any(scripted) else "")
        return f"{opts}{where}: {problem}", True
    if not line_no:
        return f"cosmos run: {problem}", False
    col = len(line) - len(line.lstrip()) + 1
    span = Span(args.file, line_no, col, line_no, len(line.rstrip()) + 1, text=line)
    return render(error(problem, span)), False


def _run(args: argparse.Namespace, session: Session, program: Any, out: Console,
         err: Console) -> int:
    from cosmos_lang.running.summary import render_table, summarize

    sim = session.simulation
    display = _Display(out, program, args.quiet, live=not session.connected)
    recorder: Any = None
    viewer: Any = None
    if args.video:
        from runtime.video import VideoError, VideoRecorder

        try:
            recorder = VideoRecorder(args.video, sim.plant, robot=session.robot.title,
                                     force_unit=program.force_unit)
        except VideoError as e:
            err.print(f"cosmos run: {e}", style="red", markup=False)
            return EXIT_ERROR
    if args.view:
        from runtime.video import VideoError, Viewer

        try:
            viewer = Viewer(sim.plant, robot=session.robot.title, force_unit=program.force_unit)
        except VideoError as e:
            err.print(f"cosmos run: cannot show the viewer: {e}", style="yellow", markup=False)

    next_view = [0.0]

    def on_tick(s: Any) -> None:
        display.tick(s)
        if recorder is not None:
            recorder.capture(float(s.t_s), s.F_s)
        if viewer is not None and float(s.t_s) >= next_view[0]:
            next_view[0] = float(s.t_s) + VIEWER_EVERY_S
            viewer.sync(float(s.t_s), s.F_s)

    if not args.quiet:
        n = len(program.instructions)
        out.print(f"[bold]{args.file}[/bold]: {n} instruction{'' if n == 1 else 's'}, "
                  f"{_setup_words(session)}", highlight=False)
    try:
        with display:
            # No per-tick call at all when nothing watches: the loop stays lean.
            needed = display.live or recorder is not None or viewer is not None
            result = session.execute(
                program, on_statement=lambda st: display.statement(st, session),
                on_tick=on_tick if needed else None,
            )
    finally:
        if recorder is not None:
            recorder.close()
        if viewer is not None:
            viewer.close()
    for note in result.notes:
        err.print(note, style="yellow", markup=False)
    summary = summarize(session, result)
    out.print(render_table(summary))
    code = EXIT_OK
    if result.fault is not None:
        err.print(str(result.fault), style="bold red", markup=False, highlight=False)
        report = getattr(session.simulation, "safe_stop_report", None)
        words = (report.words() if report is not None else
                 "the arm was stopped safely (position control, backed off any surface)")
        err.print(words, style="dim" if "NOT" not in words else "bold red", markup=False)
        code = EXIT_INTERRUPTED if result.fault.kind == "interrupted" else EXIT_ERROR
    if not _write_outputs(args, session, result, summary, err):
        code = EXIT_ERROR
    if recorder is not None and not args.quiet:
        out.print(f"video: {args.video} ({recorder.frames} frames)", style="dim", markup=False)
    return code


def _setup_words(session: Session) -> str:
    cfg = session.simulation.config
    pc = cfg.plant
    if session.connected:
        o = session.options
        return (f"robot {session.robot.name} at {o.connect}, sensor {pc.sensor.value} "
                f"({o.ft if o.ft is not None else 'the robot estimates the force'}), "
                f"servo {cfg.servo_rate_hz:g} Hz, dynamics {cfg.dynamics_rate_hz:g} Hz")
    from cosmos_lang.running.summary import scene_words

    scene = scene_words(pc)
    return (f"robot {session.robot.name}, sensor {pc.sensor.value}, "
            + (f"{scene}, " if scene else "") + f"servo "
            f"{cfg.servo_rate_hz:g} Hz, dynamics {cfg.dynamics_rate_hz:g} Hz, "
            f"friction {'on' if pc.friction else 'off'}"
            + (f", latency {cfg.latency_periods}" if cfg.latency_periods else ""))


# python3 -m cosmos_lang.running.command FILE ... (the same as `cosmos run`)
if __name__ == "__main__":
    _p = argparse.ArgumentParser(prog="cosmos run")
    add_arguments(_p)
    sys.exit(main(_p.parse_args()))
