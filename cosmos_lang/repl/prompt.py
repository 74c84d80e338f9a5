"""`cosmos repl`: a live simulated arm at the prompt (the PUMA 560 unless ``--robot``).

Each statement typed is compiled and executed at once on one persistent
session (cosmos_lang.running.session.Session: the incremental Compiler + the live
Simulation + the trace), against the state the previous statements left. A
statement that fails to compile changes nothing; one that faults leaves the
arm held; Ctrl-C stops a running statement and holds the pose.

The prompt layer (this module and repl_input.py) talks to the session only
through the small ``Backend`` protocol below, so it can be tested without a
simulated arm; ``SessionBackend`` (repl_session.py) adapts the real Session.

With standard input not a terminal the REPL reads statements line by line
(``{`` blocks may span lines), prints plain text and exits 1 if any
statement failed.
"""

from __future__ import annotations

import argparse
import difflib
import math
import os
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import IO, Any, TextIO

from cosmos_lang.language.compiler import read_script
from cosmos_lang.language.errors import SourceFileError
from cosmos_lang.language.units import UNITS, from_si
from cosmos_lang.repl.backend import (  # noqa: F401 - the prompt layer's API, re-exported
    ArmState,
    Backend,
    Outcome,
    StatementResult,
)
from cosmos_lang.repl.reader import (
    META_COMMANDS,
    SessionNames,
    StatementReader,
    is_complete,
)
from runtime.errors import CosmosError
from runtime.instructions import AXES, IDENTITY3, AxisMode

HISTORY_ENV = "COSMOS_HISTORY"
"""Environment variable naming the history file (default ~/.cosmos_history)."""
DEFAULT_PLOT = "cosmos_session.png"
PROMPT = "cosmos> "
CONTINUATION = "   ...> "


def history_path() -> Path:
    """Where the prompt's history lives: $COSMOS_HISTORY, else ~/.cosmos_history."""
    env = os.environ.get(HISTORY_ENV)
    return Path(env).expanduser() if env else Path.home() / ".cosmos_history"


# --- the REPL -------------------------------------------------------------------


class Output:
    """Plain or rich output. Plain: no colour, no decoration (for pipes)."""

    def __init__(self, stream: TextIO | None = None, *, color: bool) -> None:
        self.color = color
        self._stream = stream
        self._console: Any = None
        if color:
            from rich.console import Console

            self._console = Console(file=stream, highlight=False)

    def line(self, text: str = "", style: str | None = None) -> None:
        if self._console is not None:
            from rich.text import Text

            self._console.print(Text(text, style=style or ""))
        else:
            stream = self._stream or sys.stdout
            stream.write(text + "\n")
            stream.flush()

    def ansi(self, plain: str, colored: str) -> None:
        """Text that comes pre-coloured (the language's diagnostics)."""
        if self._console is not None:
            from rich.text import Text

            self._console.print(Text.from_ansi(colored))
        else:
            self.line(plain)

    def table(self, title: str, rows: Sequence[tuple[str, str]]) -> None:
        if self._console is None:
            width = max((len(k) for k, _ in rows), default=0)
            for k, v in rows:
                self.line(f"{k:<{width}}  {v}")
            return
        from rich.table import Table

        t = Table(title=title, show_header=False, title_justify="left")
        t.add_column(style="bold cyan", no_wrap=True)
        t.add_column()
        for k, v in rows:
            t.add_row(k, v)
        self._console.print(t)


class Quit(Exception):  # noqa: N818 - a signal, not an error
    """Raised by ``:quit``."""


class Repl:
    """Reads statements and meta-commands and drives one Backend."""

    def __init__(self, backend: Backend, out: Output) -> None:
        self.backend = backend
        self.out = out
        self.saved: list[str] = []
        """What ``:save`` writes: the statements that succeeded, in order."""
        self.failures = 0
        self.inputs = 0
        """Statements and meta-commands handled (comments and blank lines aside)."""
        self._lines_seen = 0
        self._meta: dict[str, Callable[[str], bool]] = {
            ":help": self._help,
            ":state": self._state,
            ":listing": self._listing,
            ":plot": self._plot,
            ":trace": self._trace,
            ":save": self._save,
            ":load": self._load,
            ":reset": self._reset,
            ":units": self._units,
            ":robot": self._robot,
            ":connect": self._connect,
            ":quit": self._quit,
        }

    # -- one unit of input ------------------------------------------------------

    def handle(self, text: str, *, file: str = "<repl>", first_line: int | None = None) -> bool:
        """Run one statement (or block) or meta-command; True if it succeeded.
        Raises ``Quit`` on ``:quit``."""
        stripped = text.strip()
        if first_line is None:
            first_line = self._lines_seen + 1
        self._lines_seen = first_line + text.count("\n")
        if not stripped or all(ln.strip().startswith("#") for ln in stripped.splitlines()):
            return True
        self.inputs += 1
        if stripped.startswith(":"):
            ok = self._meta_command(stripped)
        else:
            ok = self._statement(text, file=file, first_line=first_line)
        if not ok:
            self.failures += 1
        return ok

    def _statement(
        self, text: str, *, file: str, first_line: int, record: str | None = None
    ) -> bool:
        """Execute ``text``; on success remember it (or ``record``) for ``:save``."""
        with _interrupts_to(self.backend.request_interrupt):
            result = self.backend.execute(
                text, file=file, first_line=first_line, report=self._report
            )
        if result.warnings:
            self.out.line(result.warnings, "yellow")
        if result.ok:
            self.saved.append(record if record is not None else text.strip("\n"))
            return True
        if result.saved:
            self.saved.append(result.saved)
        if result.outcome is Outcome.COMPILE_ERROR:
            self.out.ansi(_strip_ansi(result.message), result.message)
            self.out.line("(nothing was run; the session is unchanged)", "dim")
        elif result.outcome is Outcome.INTERRUPTED:
            self.out.line(f"interrupted: {result.message}".rstrip(": "), "bold yellow")
        else:
            self.out.line(result.message, "bold red")
            self.out.line("(the arm is held; the session goes on)", "dim")
        return False

    def _report(self, line: str) -> None:
        if not self.out.color:
            self.out.line(line)
        elif "warning:" in line.split("\n")[0]:
            self.out.line(line, "yellow")
        else:
            self.out.line(line, "dim")

    # -- meta-commands ----------------------------------------------------------

    def _meta_command(self, text: str) -> bool:
        name, _, arg = text.partition(" ")
        arg = arg.strip()
        aliases = {":q": ":quit", ":exit": ":quit", ":h": ":help", ":?": ":help"}
        name = aliases.get(name, name)
        fn = self._meta.get(name)
        if fn is None:
            close = difflib.get_close_matches(name, list(self._meta), n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            self.out.line(f"error: unknown command {name}{hint}; :help lists them", "red")
            return False
        try:
            return fn(arg)
        except (CosmosError, OSError) as e:
            self.out.line(f"error: {e}", "red")
            return False

    def _help(self, _arg: str) -> bool:
        rows = [(name, help_text) for name, help_text in META_COMMANDS.items()]
        rows.append(("Ctrl-C", "stop the running statement (the arm holds its pose)"))
        rows.append(("Ctrl-D", "leave"))
        self.out.table("meta-commands", rows)
        self.out.line(
            "Any other line is a COSMOS statement, run at once on the live arm; "
            "a block stays open until its }.",
            "dim",
        )
        return True

    def _robot(self, _arg: str) -> bool:
        self.out.table("arm", robot_rows(self.backend.arm_state()))
        return True

    def _state(self, _arg: str) -> bool:
        self.out.table("arm state", state_rows(self.backend.arm_state()))
        return True

    def _listing(self, _arg: str) -> bool:
        text = self.backend.listing()
        if text is None:
            self.out.line("no statement has been compiled yet")
            return True
        self.out.line(text.rstrip("\n"))
        return True

    def _plot(self, arg: str) -> bool:
        path = Path(arg or DEFAULT_PLOT)
        self.backend.write_plot(path)
        self.out.line(f"wrote {path}")
        return True

    def _trace(self, arg: str) -> bool:
        if not arg:
            self.out.line("error: :trace needs a file name, e.g. :trace session.csv", "red")
            return False
        self.backend.write_trace(Path(arg))
        self.out.line(f"wrote {arg}")
        return True

    def _save(self, arg: str) -> bool:
        if not arg:
            self.out.line("error: :save needs a file name, e.g. :save session.cos", "red")
            return False
        Path(arg).write_text(self.saved_script(), encoding="utf-8")
        n = len(self.saved)
        plural = "s" if n != 1 else ""
        self.out.line(f"wrote {arg} ({n} statement{plural}); "
                      f"replay: {self.backend.replay_command(arg)}")
        return True

    def saved_script(self) -> str:
        """The header and the statements that succeeded, as a script."""
        header = self.backend.script_header().rstrip("\n")
        body = "\n".join(self.saved)
        return f"{header}\n{body}\n" if header else f"{body}\n"

    def _load(self, arg: str) -> bool:
        if not arg:
            self.out.line("error: :load needs a file name", "red")
            return False
        path = Path(arg)
        try:
            text = read_script(path)
        except SourceFileError as e:
            self.out.line(f"error: {e.diagnostics[0].message}", "red")
            return False
        record = f"# :load {arg}\n{text.strip()}"
        if not self._statement(text, file=str(path), first_line=1, record=record):
            return False
        self.out.line(f"ran {arg}")
        return True

    def _reset(self, _arg: str) -> bool:
        self.backend.reset()
        self.saved = []
        self.out.line("fresh arm at home; compiler state cleared")
        return True

    def _connect(self, arg: str) -> bool:
        connect = getattr(self.backend, "connect", None)
        if connect is None:
            self.out.line("this session cannot drive a real arm", "bold red")
            return False
        words = arg.split()
        if not words or len(words) > 2:
            self.out.line("usage: :connect franka://HOST [netft://HOST[:PORT]] | :connect off",
                          "bold red")
            return False
        from runtime.errors import CosmosError

        try:
            message = connect(None if words[0] == "off" else words[0],
                              words[1] if len(words) == 2 else None)
        except CosmosError as e:
            self.out.line(str(e), "bold red")
            return False
        self.out.line(message)
        return True

    def _units(self, _arg: str) -> bool:
        from cosmos_lang.language.units import SI_NAMES, dim_name

        rows = [
            (u.name, f"{dim_name(u.dim):<22} 1 {u.name} = {u.to_si:.10g} {SI_NAMES.get(u.dim, '')}")
            for u in UNITS.values()
        ]
        self.out.table("units", rows)
        return True

    def _quit(self, _arg: str) -> bool:
        raise Quit

    # -- the two front ends -----------------------------------------------------

    def run_piped(self, stream: IO[str]) -> int:
        """Statements from a non-terminal stream; 0 if all succeeded, else 1."""
        reader = StatementReader()
        try:
            for raw in stream:
                text = reader.feed(raw)
                if text is not None:
                    self.handle(text, file="<stdin>", first_line=reader.first_line)
            if reader.pending.strip():
                self.out.line(
                    f"<stdin>:{reader.first_line}: error: input ended inside an open block "
                    "(a { without its })"
                )
                self.inputs += 1  # the unfinished block was an input too
                self.failures += 1
        except Quit:
            pass
        except KeyboardInterrupt:
            self.failures += 1
        if self.failures:
            self.out.line(f"failed: {self.failures} of {self.inputs} inputs")
        return 1 if self.failures else 0

    def banner(self) -> str:
        """The interactive session's first line: the arm it drives (``--robot``)."""
        from runtime import robots

        title = robots.get(self.backend.arm_state().robot).title
        return (f"COSMOS — a live simulated {title}. Type statements; :help for commands, "
                "Ctrl-D to leave.")

    def run_interactive(self, *, pt_input: Any = None, pt_output: Any = None) -> int:
        """The prompt_toolkit front end (history, completion, highlighting,
        multi-line blocks). Ctrl-C at the prompt clears the line; Ctrl-D leaves."""
        session = make_prompt_session(
            self.backend.names, self.backend.status_line, pt_input=pt_input, pt_output=pt_output
        )
        self.out.line(self.banner(), "bold")
        while True:
            try:
                text = session.prompt(PROMPT)
            except KeyboardInterrupt:
                continue
            except EOFError:
                break
            try:
                self.handle(text)
            except Quit:
                break
        return 0


def make_prompt_session(
    names: Callable[[], SessionNames],
    status: Callable[[], str] | None = None,
    *,
    pt_input: Any = None,
    pt_output: Any = None,
) -> Any:
    """A PromptSession for COSMOS: file history, completion, highlighting, and
    Enter that submits only when no ``{`` block is open."""
    from prompt_toolkit import PromptSession
    from prompt_toolkit.auto_suggest import AutoSuggestFromHistory
    from prompt_toolkit.history import FileHistory, InMemoryHistory
    from prompt_toolkit.key_binding import KeyBindings
    from prompt_toolkit.key_binding.key_processor import KeyPressEvent

    from cosmos_lang.repl.reader import STYLE, CosmosCompleter, CosmosLexer

    kb = KeyBindings()

    @kb.add("enter")
    def _enter(event: KeyPressEvent) -> None:
        buf = event.current_buffer
        state = buf.complete_state
        if state is not None and state.current_completion is not None:
            buf.apply_completion(state.current_completion)
            return
        if is_complete(buf.text):
            buf.validate_and_handle()
        else:
            buf.insert_text("\n")

    path = history_path()
    history: Any
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.touch(exist_ok=True)
        history = FileHistory(str(path))
    except OSError:
        history = InMemoryHistory()  # an unwritable home: the session still works

    def continuation(width: int, line_number: int, is_soft_wrap: int) -> Any:
        return [("class:continuation", CONTINUATION.rjust(width))]

    return PromptSession(
        history=history,
        lexer=CosmosLexer(),
        completer=CosmosCompleter(names),
        style=STYLE,
        multiline=True,
        key_bindings=kb,
        prompt_continuation=continuation,
        auto_suggest=AutoSuggestFromHistory(),
        complete_while_typing=False,
        bottom_toolbar=(lambda: f" {status()}  ·  :help  ·  Ctrl-D leaves") if status else None,
        input=pt_input,
        output=pt_output,
    )


# --- :state ---------------------------------------------------------------------


def _f(x: float, digits: int = 4) -> str:
    return f"{x:+.{digits}f}"


def omega_words(state: ArmState) -> str:
    """Ω in words: which task axes are position-, force- and free-controlled."""
    groups: dict[AxisMode, list[str]] = {m: [] for m in AxisMode}
    unit = state.force_unit if state.force_unit in UNITS else "N"
    for i, mode in enumerate(state.modes):
        groups[mode].append(AXES[i])
    parts = [f"position: {' '.join(groups[AxisMode.POSITION]) or '-'}"]
    if groups[AxisMode.FORCE]:
        parts.append(f"force: {' '.join(groups[AxisMode.FORCE])}")
    if groups[AxisMode.FREE]:
        parts.append(f"free: {' '.join(groups[AxisMode.FREE])}")
    text = "; ".join(parts)
    fd = _task_force(state)
    set_points = [
        f"{AXES[i]} {from_si(fd[i], unit if i < 3 else 'N*m'):.4g} {unit if i < 3 else 'N*m'}"
        for i, m in enumerate(state.modes)
        if m is AxisMode.FORCE
    ]
    if set_points:
        text += f" (F_d {', '.join(set_points)})"
    if state.S_f != IDENTITY3 or state.S_tau != IDENTITY3:
        text += "; task frame rotated from the base"
    return text


def _task_force(state: ArmState) -> list[float]:
    """F_d in task coordinates (v_task = S v_base)."""
    fd = state.force_desired_N
    out: list[float] = []
    for block, S in ((fd[:3], state.S_f), (fd[3:], state.S_tau)):
        out.extend(sum(S[r][c] * block[c] for c in range(3)) for r in range(3))
    return out


def state_rows(state: ArmState) -> list[tuple[str, str]]:
    """``:state`` as (label, value) rows, SI with the session's units beside."""
    lu = state.length_unit if state.length_unit in UNITS else "m"
    fu = state.force_unit if state.force_unit in UNITS else "N"
    pos = "  ".join(
        f"{a} {_f(v)} m" + (f" ({from_si(v, lu):+.3f} {lu})" if lu != "m" else "")
        for a, v in zip("xyz", state.position_m, strict=True)
    )
    rpy = "  ".join(
        f"{n} {math.degrees(v):+.2f} deg"
        for n, v in zip(("roll", "pitch", "yaw"), state.rpy_rad, strict=True)
    )
    joints = "  ".join(f"q{i + 1} {math.degrees(v):+.2f}" for i, v in enumerate(state.q_rad))
    force = "  ".join(
        f"{a} {from_si(v, fu):+.3f} {fu}"
        for a, v in zip(("fx", "fy", "fz"), state.force_N[:3], strict=True)
    )
    if fu != "N":
        force += "   (N: " + " ".join(f"{v:+.3f}" for v in state.force_N[:3]) + ")"
    torque = "  ".join(
        f"{a} {v:+.4f} N*m" for a, v in zip(("tx", "ty", "tz"), state.force_N[3:], strict=True)
    )
    return [
        ("time", f"{state.t_s:.3f} s (simulated)"),
        ("status", state.status),
        ("position", pos),
        ("orientation", rpy),
        ("joints (deg)", joints),
        ("force", force),
        ("torque", torque),
        ("mode (Ω)", omega_words(state)),
        ("sensor", state.sensor),
        ("robot", state.robot),
    ]


def robot_rows(state: ArmState) -> list[tuple[str, str]]:
    """``:robot``: the arm the session drives, its joints, limits and home (degrees)."""
    from runtime import robots

    r = robots.get(state.robot)
    rows = [("robot", f"{r.name} ({r.title}), {r.n_joints} joints"),
            ("source", r.source)]  # fmt: skip
    for i, (lo, hi, home, q) in enumerate(
        zip(r.lower_deg, r.upper_deg, r.home_deg, state.q_rad, strict=False), start=1
    ):
        rows.append((f"q{i}", f"{math.degrees(q):+8.2f} deg   range {lo:g}..{hi:g}, "
                              f"home {home:g}"))  # fmt: skip
    rows.extend(("note", n) for n in r.notes)
    return rows


# --- Ctrl-C while a statement runs ---------------------------------------------


@contextmanager
def _interrupts_to(request: Callable[[], None]) -> Iterator[None]:
    """While a statement runs, the first Ctrl-C asks it to stop and hold; a
    second one raises KeyboardInterrupt (the session then stops the arm)."""
    if not _main_thread():
        yield
        return
    pressed = [0]

    def handler(signum: int, frame: FrameType | None) -> None:
        pressed[0] += 1
        if pressed[0] > 1:
            raise KeyboardInterrupt
        request()

    old = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _strip_ansi(text: str) -> str:
    import re

    return re.sub(r"\x1b\[[0-9;]*m", "", text)


# --- command line ----------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `cosmos repl` (the session's set-up; see docs/repl.md): every plant
    knob `cosmos run` takes, spelt, checked and defaulted as there (``runtime.knobs``)."""
    from cosmos_lang.running.command import add_knob_argument
    from runtime.knobs import KNOBS

    for knob in KNOBS.values():
        if knob.flag is not None:
            add_knob_argument(parser, knob)
    parser.add_argument("--realtime", action="store_true",
                        help="pace the simulation to the wall clock")  # fmt: skip
    parser.add_argument("--plain", action="store_true",
                        help="plain line input even on a terminal (no prompt_toolkit)")  # fmt: skip


def main(args: argparse.Namespace) -> int:
    """Entry point of `cosmos repl` (and of bare `cosmos`). Options the run would refuse
    are refused as `cosmos run` refuses them: the same words and exit code."""
    from cosmos_lang.repl.session import SessionBackend
    from cosmos_lang.running.command import (
        EXIT_ERROR,
        EXIT_USAGE,
        build_error_exit,
        rates_conflict,
    )
    from runtime.instructions import Program, Setup

    try:
        backend = SessionBackend.from_args(args)
        conflict = rates_conflict(args, backend.session, Program(Setup(), ()), "")
        if conflict is not None:
            message, usage = conflict
            print(f"cosmos repl: {message}", file=sys.stderr)
            return EXIT_USAGE if usage else EXIT_ERROR
        backend.start()
    except CosmosError as e:
        print(f"cosmos repl: {e}", file=sys.stderr)
        return build_error_exit(args, e)
    interactive = sys.stdin.isatty() and sys.stdout.isatty() and not getattr(args, "plain", False)
    repl = Repl(backend, Output(color=interactive and "NO_COLOR" not in os.environ))
    if interactive:
        return repl.run_interactive()
    return repl.run_piped(sys.stdin)


def run_argv(argv: Sequence[str] | None = None) -> int:
    """`python3 -m cosmos_lang.repl.prompt [options]` without the cli module."""
    parser = argparse.ArgumentParser(prog="cosmos repl", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return main(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(run_argv())
