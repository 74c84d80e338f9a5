"""The compiler: text → typed syntax tree → checked tree → ``runtime.instructions.Program``.

Three passes, each its own module: the parser (parser.py), the checker (check/: every
diagnostic, and the settings a script builds up) and the code generator (codegen.py:
the mode, and the instructions), all in cosmos_lang/language/. The
``Compiler`` strings them together incrementally: its ``state`` (settings, bindings,
procedures, contact and mode) persists across ``compile`` calls (the REPL feeds it one
line at a time), and a call that fails changes nothing.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosmos_lang.language import syntax as S  # noqa: N812 - short, like the paper's symbols
from cosmos_lang.language import units as U  # noqa: N812
from cosmos_lang.language.check import (  # noqa: F401
    MAX_INSTRUCTIONS,
    Checker,
    CheckState,
    PlantChoices,
)
from cosmos_lang.language.codegen import ModeState, generate
from cosmos_lang.language.errors import (
    CompileError,
    CosmosSyntaxError,
    Diagnostic,
    SourceFileError,
    error,
)
from cosmos_lang.language.parser import parse_partial
from runtime.instructions import Instruction, Program, Sensor, Setup
from runtime.rules import (  # noqa: F401 - the documented defaults (runtime.rules'), re-exported
    CONTACT_THRESHOLD_N,
    CONTACT_TRAVEL_M,
    DAMPING_TIME_S,
    DEFAULT_APPROACH_M_S,
    PRELOAD_N,
    SETTLE_TIMEOUT_S,
    UNTIL_TIMEOUT_S,
)


def _part(part: str, name: str) -> Any:
    """A State attribute that lives in one of its two parts (check or mode)."""

    def get(self: State) -> Any:
        return getattr(getattr(self, part), name)

    def set_(self: State, value: Any) -> None:
        setattr(getattr(self, part), name, value)

    return property(get, set_, doc=f"``State.{part}.{name}``")


@dataclass
class State:
    """Everything that persists between statements (and between REPL inputs): the
    checker's settings (``check``) and the code generator's mode (``mode``)."""

    check: CheckState = field(default_factory=CheckState)
    mode: ModeState = field(default_factory=ModeState)

    def copy(self) -> State:
        return State(self.check.copy(), self.mode.copy())

    # the checker's part
    setup = _part("check", "setup")
    gains = _part("check", "gains")
    limits = _part("check", "limits")
    speed_m_s = _part("check", "speed_m_s")
    posture_rad = _part("check", "posture_rad")
    moved_at = _part("check", "moved_at")
    contact = _part("check", "contact")
    bindings = _part("check", "bindings")
    procs = _part("check", "procs")
    force_unit = _part("check", "force_unit")
    length_unit = _part("check", "length_unit")
    # the code generator's part
    modes = _part("mode", "modes")
    f_task = _part("mode", "f_task")
    S_f = _part("mode", "S_f")
    S_tau = _part("mode", "S_tau")


class Compiler:
    """Incremental compiler: ``compile(text)`` appends the instructions of ``text``.

    ``state`` and ``setup`` persist across calls; a call that raises changes nothing.
    ``diagnostics`` holds the warnings of the last successful call.
    """

    def __init__(self, file: str = "<script>", *, sensor: Sensor | None = None,
                 robot: str | None = None, k_env_N_m: float | None = None,
                 scene: str | None = None, scene_params: tuple[tuple[str, str], ...] = (),
                 tool: str | None = None, noslip: bool | None = None) -> None:  # fmt: skip
        self.file = file
        self.sensor_override = sensor
        """The sensor the run-time will use whatever the script says (``--sensor``):
        the range checks use it."""
        self.robot_override = robot
        """The arm the run-time will use whatever the script says (``--robot``): the
        joint checks and ``home`` use it."""
        self.k_env_N_m = k_env_N_m
        """The environment's stiffness the run will have (``--k-env``; None: the table's
        default): the force loop's advice assumes it."""
        self.plant = PlantChoices(scene, tuple(scene_params), tool, noslip)
        """The scene (``--scene``, replacing the script's statement), its parameters
        (``--scene-param``: name, the value as written), the tool (``--tool``) and the
        static friction (``--noslip``) the run will have: the setup holds the run's scene
        and tool (``Setup.scene``, ``scene_params``, ``tool``)."""
        self.state = State()
        self.instructions: list[Instruction] = []
        self.diagnostics: tuple[Diagnostic, ...] = ()

    @property
    def setup(self) -> Setup:
        return self.state.setup

    def _checker(self) -> Checker:
        return Checker(self.file, sensor=self.sensor_override, robot=self.robot_override,
                       k_env_N_m=self.k_env_N_m, plant=self.plant)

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
                found += [d for d in self.analyse(script) if d.is_error]
        key = lambda d: (d.span.line, d.span.column) if d.span else (0, 0)  # noqa: E731
        return sorted(dict.fromkeys(found), key=key)

    def compile_script(self, script: S.Script) -> tuple[Instruction, ...]:
        try:
            check_state, nodes, diags = self._checker().run(script, self.state.check)
        except RecursionError:
            raise CompileError([error("an expression is nested too deeply", None)]) from None
        if any(d.is_error for d in diags):
            raise CompileError(diags)
        mode, out = generate(nodes, self.state.mode)
        self.state = State(check_state, mode)
        self.instructions.extend(out)
        self.diagnostics = tuple(diags)
        return tuple(out)

    def analyse(self, script: S.Script) -> list[Diagnostic]:
        """All diagnostics of ``script`` against the current state; the state is untouched."""
        return self._checker().run(script, self.state.check)[2]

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
