"""The REPL's adapter to the one live ``Session`` (cosmos_lang/session.py).

Everything the prompt layer needs from the compiler and the simulated arm goes
through here: execute one statement, the arm's state, the last listing, the
names for completion, plot/trace files, reset, and the header that makes a
``:save``d script replay under `cosmos run` as it ran here.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import shlex
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cosmos_lang.language.compiler import Compiler, State
from cosmos_lang.language.errors import LanguageError, render_all
from cosmos_lang.language.units import UNITS
from cosmos_lang.repl.backend import ArmState, Outcome, StatementResult
from cosmos_lang.repl.reader import SessionNames
from cosmos_lang.running.session import Session, SessionOptions
from cosmos_lang.running.session import StatementResult as SessionStatement
from cosmos_lang.running.summary import off_setpoint_words
from runtime.errors import CosmosError
from runtime.instructions import IDENTITY3, AxisMode, Instruction, Program


def rpy_of(R: Any) -> tuple[float, float, float]:
    """Roll, pitch, yaw (about base x, y, z; R = Rz(yaw) Ry(pitch) Rx(roll)), rad."""
    r = [[float(R[i][j]) for j in range(3)] for i in range(3)]
    pitch = math.asin(max(-1.0, min(1.0, -r[2][0])))
    if abs(r[2][0]) < 1.0 - 1e-9:
        roll = math.atan2(r[2][1], r[2][2])
        yaw = math.atan2(r[1][0], r[0][0])
    else:  # gimbal lock: yaw is free, put it all in roll
        roll = math.atan2(-r[1][2], r[1][1])
        yaw = 0.0
    return (roll, pitch, yaw)


class SessionBackend:
    """A ``repl.Backend`` over a ``Session``.

    A statement that faults (or is interrupted) leaves the compiler as it was
    before the statement, so the compile state always matches the statements
    that succeeded — what ``:save`` writes and `cosmos run` replays.
    """

    def __init__(self, options: SessionOptions | None = None, *, file: str = "<repl>") -> None:
        self.options = options or SessionOptions()
        self.file = file
        self.session = Session(self.options, file=file)
        self._last: tuple[Instruction, ...] | None = None
        self._status = "holding"

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> SessionBackend:
        """The session `cosmos repl` options ask for (the knobs as `cosmos run` takes them)."""
        from cosmos_lang.running.command import knob_options

        return cls(SessionOptions(**knob_options(args),
                                  realtime=bool(getattr(args, "realtime", False))))

    def start(self) -> None:
        """Build the live arm now: bad options fail at once (a ``CosmosError``)
        and the first statement is as quick as the others."""
        _ = self.session.simulation

    # -- running ------------------------------------------------------------------

    def _from_the_live_arm(self, compiler: Compiler) -> None:
        """The checker judges the next input's moves from where the live arm is, as the
        decoder will (``check.reach``): its joints and the pose last commanded, where
        every axis is position-controlled; where a force or a free axis holds it, the
        checker cannot tell. Before anything has moved, the checker's home is the arm's."""
        if not self.session.has_simulation or len(self.session.simulation.trace) == 0:
            return
        st = compiler.state.check
        st.pose_known = all(m is AxisMode.POSITION for m in compiler.state.modes)
        if st.pose_known:
            st.joints_rad, st.pose_cmd = _live_pose(self.session.simulation)

    def execute(
        self, text: str, *, file: str, first_line: int, report: Callable[[str], None]
    ) -> StatementResult:
        compiler = self.session.compiler
        self._from_the_live_arm(compiler)
        before = _snapshot(compiler)
        # Leading newlines make the compiler's line numbers (diagnostics, the
        # trace's 'line' column) those of the user's input.
        padded = "\n" * max(first_line - 1, 0) + text
        saved_file = compiler.file
        compiler.file = file
        try:
            # Compile first (through the session's compiler), so the warnings
            # show before the arm moves; then run exactly those instructions.
            instructions = self.session.compile(padded)
        except LanguageError as e:
            return StatementResult(Outcome.COMPILE_ERROR, render_all(e.diagnostics, color=True))
        finally:
            compiler.file = saved_file
        self._units()
        if compiler.diagnostics:
            report(render_all(compiler.diagnostics, color=False))
        fresh = len(self.session.simulation.trace) == 0 if self.session.has_simulation else True
        try:
            result = self.session.execute(
                instructions,
                on_statement=lambda s: report(self._statement_line(s)),
                handle_sigint=True,
            )
        except CosmosError as e:  # e.g. a setup the plant rejects: undo the statement
            _restore(compiler, before)
            return StatementResult(Outcome.FAULT, f"error: {e}")
        self._last = result.instructions
        # Before anything has moved, a setup statement (`sensor wrist`) rebuilding
        # the arm is no news.
        notes = [n for n in result.notes if not (fresh and n.startswith("setup changed"))]
        # A statement that ended off its set-point says so, as `cosmos run` does.
        notes += [off_setpoint_words(o, self.session.force_unit) for st in result.statements
                  if st.outcome is not None for o in st.outcome.off_setpoint]
        warnings = "\n".join(notes)
        if result.fault is None:
            self._status = "holding"
            return StatementResult(Outcome.OK, "", warnings)
        # The statement did not complete and the safe stop now holds the arm with
        # position control everywhere, backed off any surface. The compiler goes
        # back to before the statement and then takes the mode the arm really has
        # (all axes position-controlled, no contact), so what follows compiles
        # against the truth (e.g. a `force` now warns that there is no contact).
        _restore(compiler, before)
        _held_mode(compiler)
        self._units()
        fault = result.fault
        t_stop = fault.t_s if fault.t_s is not None else self.session.t_s
        first = text.strip().splitlines()[0] if text.strip() else ""
        saved = (
            f"# {fault.kind} at t = {t_stop:.3f} s, not replayed: {first}\n"
            "move  # the safe stop's mode: position control everywhere"
        )
        if fault.kind == "interrupted":
            self._status = f"held after an interrupt (stopped at t = {t_stop:.3f} s)"
            held = "the arm holds (position control, backed off any surface)"
            return StatementResult(
                Outcome.INTERRUPTED, f"at t = {t_stop:.3f} s; {held}", warnings, saved
            )
        self._status = f"held after a fault ({fault.kind})"
        stop = getattr(self.session.simulation, "safe_stop_report", None)
        if stop is not None and stop.uncontrolled_joints:  # "held" would not be true
            self._status = f"NOT held after a fault ({fault.kind}): {stop.words()}"
            return StatementResult(Outcome.FAULT, f"{fault}\n{stop.words()}", warnings, saved)
        return StatementResult(Outcome.FAULT, str(fault), warnings, saved)

    def _units(self) -> None:
        """The script's force and length units (the first it used) for display."""
        st = self.session.compiler.state
        fu = st.force_unit if st.force_unit in UNITS else "N"
        lu = st.length_unit if st.length_unit in UNITS else "m"
        self.session.force_unit = (fu, UNITS[fu].to_si)
        self.session.length_unit = (lu, UNITS[lu].to_si)

    def _statement_line(self, s: SessionStatement) -> str:
        """One line per finished instruction: line, kind, how it ended, figures."""
        unit, size = self.session.force_unit
        how = s.ended
        if s.ended == "contact":
            travel = f" after {s.travel_m * 1e3:.1f} mm" if s.travel_m is not None else ""
            how = f"contact{travel}, peak {s.peak_force_N / size:.3g} {unit}"
        elif s.ended in ("duration", "settled", "until", "timeout", "reached"):
            how = f"{s.ended} after {s.duration_s:.3f} s"
            if s.kind.value == "impact":
                how += f", peak {s.peak_force_N / size:.3g} {unit}"
        fz = s.force_end_N[2] / size
        kind = s.kind.value
        return f"  {s.source.line:>4} {kind:<11} {how:<36} t {s.end_s:7.3f} s  fz {fz:+.2f} {unit}"

    def request_interrupt(self) -> None:
        self.session.interrupt()

    # -- inspection -----------------------------------------------------------------

    def arm_state(self) -> ArmState:
        sim = self.session.simulation
        trace = sim.trace
        self._units()
        unit_f = self.session.force_unit[0]
        unit_l = self.session.length_unit[0]
        if len(trace) > 0:
            # The last tick's record: pose estimate and the sensor's reading
            # (reading the sensor again would draw sensor noise and change the run).
            joints = tuple(c for c in trace.names if c[0] == "q")  # q1 … qn: the arm's
            row = {c: float(trace[c][-1]) for c in (
                "t", "x", "y", "z", "rx", "ry", "rz", "fx", "fy", "fz", "tx", "ty", "tz",
                *joints)}  # fmt: skip
            t_s = float(sim.t_s)  # the clock (the row's t is its tick's start)
            pos = (row["x"], row["y"], row["z"])
            rpy = (row["rx"], row["ry"], row["rz"])
            q = tuple(row[c] for c in joints)
            force = tuple(row[c] for c in ("fx", "fy", "fz", "tx", "ty", "tz"))
        else:
            x, R = sim.plant.tool_pose()
            t_s = float(sim.t_s)
            pos = (float(x[0]), float(x[1]), float(x[2]))
            rpy = rpy_of(R)
            q = tuple(float(v) for v in sim.plant.q)
            force = tuple(float(v) for v in sim.plant.contact_force())
        spec_instr = self._instruction_in_force()
        modes: tuple[AxisMode, ...] = (AxisMode.POSITION,) * 6
        fd = (0.0,) * 6
        S_f, S_tau = IDENTITY3, IDENTITY3
        if spec_instr is not None and not self._status.startswith("held"):
            modes = spec_instr.spec.modes
            fd = spec_instr.force_desired
            S_f, S_tau = spec_instr.spec.S_f, spec_instr.spec.S_tau
        sensor = self.session.effective_setup().sensor.value
        return ArmState(
            t_s=t_s, position_m=pos, rpy_rad=rpy, q_rad=q, force_N=force,  # type: ignore[arg-type]
            modes=modes, force_desired_N=fd, S_f=S_f, S_tau=S_tau,
            force_unit=unit_f if unit_f in UNITS else "N",
            length_unit=unit_l if unit_l in UNITS else "m",
            sensor=sensor, status=self._status, robot=self.session.robot.name,
        )

    def _instruction_in_force(self) -> Instruction | None:
        """The last instruction that ran: its specification is the one the servo holds."""
        for res in reversed(self.session.history):
            if res.statements:
                idx = res.statements[-1].index
                if 0 <= idx < len(res.instructions):
                    return res.instructions[idx]
        return None

    def listing(self) -> str | None:
        if self._last is None:
            return None
        if not self._last:
            return "(the last statement compiled to no instructions)"
        from cosmos_lang.language import listing

        program = Program(
            setup=self.session.compiler.setup,
            instructions=self._last,
            force_unit=self.session.force_unit,
            length_unit=self.session.length_unit,
            file=self.file,
        )
        text: str = listing.render_text(program)
        return text

    def names(self) -> SessionNames:
        return names_of(self.session.compiler)

    def status_line(self) -> str:
        if not self.session.has_simulation or len(self.session.simulation.trace) == 0:
            return "arm at home"
        self._units()
        trace = self.session.simulation.trace
        fu, fsize = self.session.force_unit
        lu, lsize = self.session.length_unit
        spec = self._instruction_in_force()
        mode = "held" if self._status.startswith("held") or spec is None else (
            ", ".join(f"{m.value} {' '.join(spec.spec.axes_with(m))}"
                      for m in (AxisMode.FORCE, AxisMode.FREE) if spec.spec.axes_with(m))
            or "position")  # fmt: skip
        return (
            f"t {self.session.t_s:.3f} s · z {float(trace['z'][-1]) / lsize:.4g} {lu}"
            f" · fz {float(trace['fz'][-1]) / fsize:+.2f} {fu} · {mode}"
        )

    def write_plot(self, path: Path) -> None:
        """Sensed and desired F_z of the whole session, phases shaded, one mark
        per statement run (labelled with its input line)."""
        from runtime.plot import Boundary, save_force_plot

        trace = self.session.simulation.trace
        if len(trace) == 0:
            raise CosmosError("nothing has run yet: no force to plot")
        boundaries = [
            Boundary(res.start_s, res.statements[0].source.line)
            for res in self.session.history
            if res.statements
        ]
        self._units()
        save_force_plot(
            path, trace["t"], trace["fz"], trace["fz_d"], trace["phase"],
            unit=self.session.force_unit, boundaries=boundaries,
            title=f"COSMOS session: contact force, {self.session.robot.title}",
            position_mm=trace["z"] * 1e3,
        )  # fmt: skip

    def write_trace(self, path: Path) -> None:
        trace = self.session.simulation.trace
        trace.to_csv(path)

    def script_header(self) -> str:
        return ("# COSMOS session saved by `cosmos repl`.\n"
                f"# Replay: {self.replay_command('FILE')}")

    def replay_command(self, file: str) -> str:
        """`cosmos run FILE` with this session's options: the options override the
        script's setup in the REPL, and do the same in the replay."""
        return " ".join(["cosmos", "run", shlex.quote(file), *option_flags(self.options)])

    def connect(self, robot: str | None, ft: str | None = None) -> str:
        """Drive the real arm at ``robot`` (``franka://HOST``; its sensor ``ft``) from now
        on, or (None) the simulation again; the compiler's state is kept. A CosmosError
        (a bad address, no pylibfranka, an unreachable robot) leaves the session as it
        was. What happened, in words."""
        from dataclasses import replace

        options = replace(self.options, connect=robot, ft=ft if robot is not None else None)
        new = Session(options, file=self.file)
        if robot is not None:
            new.simulation  # noqa: B018 - connect now: a failure leaves the old session
        compiler = self.session.compiler
        units = self.session.force_unit, self.session.length_unit
        self.session.close()
        self.options, self.session = options, new
        new.compiler = compiler
        new.force_unit, new.length_unit = units
        self._last = None
        self._status = "holding"
        if robot is None:
            return "back to the simulated arm, at home"
        warn = "" if ft is not None else (" (no --ft: the force is the robot's own "
                                          "estimate)")
        return f"connected to {robot}; the arm is held where it stands{warn}"

    def reset(self) -> None:
        self.session.reset()
        self.session.compiler = self.session.new_compiler()
        self.session.force_unit = ("N", 1.0)
        self.session.length_unit = ("m", 1.0)
        self._last = None
        self._status = "holding"


def _live_pose(sim: Any) -> tuple[tuple[float, ...], tuple[tuple[float, ...], tuple[float, ...]]]:
    """The live arm's joints (rad) and the pose its servo was last commanded to (x m,
    R row-major): where the decoder starts the next move."""
    x, R = sim.setpoint.x_d, sim.setpoint.R_d
    return (tuple(float(v) for v in sim.boundary.q),
            (tuple(float(v) for v in x), tuple(float(v) for r in R for v in r)))


def option_flags(options: SessionOptions) -> list[str]:
    """The `cosmos run` options (``runtime.knobs``) that give ``options``' knobs, those
    not at their default, in the knobs' order: ``["--robot", "ur5", "--seed", "3"]``."""
    from runtime.knobs import KNOBS

    flags: list[str] = []
    for knob in KNOBS.values():
        value = getattr(options, knob.field)
        if knob.flag is None or value == _OPTION_DEFAULTS[knob.field]:
            continue
        if knob.kind == "param":  # KEY=VALUE pairs, the option once for each
            for key, text in value:
                flags += [knob.flag, shlex.quote(f"{key}={text}")]
            continue
        if knob.kind == "choice":  # the option's word for the configuration's value
            text = next((c for c in knob.choices if knob.to_config(c) == value), str(value))
        elif isinstance(value, float) and float(f"{value:g}") == value:
            text = f"{value:g}"
        else:
            text = repr(value)
        flags += [knob.flag, shlex.quote(text)]
    return flags


_OPTION_DEFAULTS = {f.name: f.default for f in dataclasses.fields(SessionOptions)}


# --- the compiler's state (cosmos_lang.language.compiler.State) ------------------------------


def names_of(compiler: Compiler) -> SessionNames:
    """The ``let`` names and procedures the compiler knows (for completion)."""
    st = compiler.state
    return SessionNames(tuple(sorted(st.bindings)), tuple(sorted(st.procs)))


def _snapshot(compiler: Compiler) -> tuple[State, int]:
    """What to restore after a fault: the compiler's state and instruction count."""
    return compiler.state.copy(), len(compiler.instructions)


def _held_mode(compiler: Compiler) -> None:
    """The compiler's mode after a safe stop: what a bare `move` leaves, and no contact."""
    st = compiler.state
    st.modes = (AxisMode.POSITION,) * 6
    st.f_task = (0.0,) * 6
    st.contact = {}
    st.check.pose_known = False  # where the safe stop left the arm: the run's to tell


def _restore(compiler: Compiler, snap: tuple[State, int]) -> None:
    state, n = snap
    compiler.state = state
    del compiler.instructions[n:]


