"""The REPL's input layer: when a statement is complete, highlighting, completion.

Kept apart from ``repl.py`` so that it imports only prompt_toolkit (no run-time,
no lark): the tests exercise it without a simulated arm, and the completer
reads the live compiler state only through a callable it is given.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from prompt_toolkit.completion import CompleteEvent, Completer, Completion, PathCompleter
from prompt_toolkit.document import Document
from prompt_toolkit.formatted_text import StyleAndTextTuples
from prompt_toolkit.lexers import Lexer
from prompt_toolkit.styles import Style

from cosmos_lang.language.units import UNITS as LANGUAGE_UNITS
from runtime import robots
from runtime.gains import FORCE_LAWS

# --- the words of the language (grammar/cosmos.lark) --------------------------

KEYWORDS: tuple[str, ...] = (
    "sensor", "robot", "rates", "gains", "frame", "limit", "speed", "posture", "law",
    "move", "to", "orient", "joints", "home", "at", "in",
    "contact", "with", "damping", "for", "within",
    "force", "torque", "free", "wait", "until", "or", "timeout", "settled", "position",
    "let", "repeat", "proc", "rotate", "base", "matrix",
)  # fmt: skip
"""Statement and clause keywords, in the order a user meets them."""

AXES: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")
SENSORS: tuple[str, ...] = ("finger", "wrist")
GAIN_GROUPS: tuple[str, ...] = ("force", "motion", "orient", "impact")
GAIN_ITEMS: tuple[str, ...] = ("kp", "kv", "kf", "ki", "law")
LIMIT_NAMES: tuple[str, ...] = ("force", "torque", "speed")
RATE_NAMES: tuple[str, ...] = ("servo", "dynamics")

UNITS: tuple[str, ...] = tuple(LANGUAGE_UNITS)
"""The units the language accepts right after a number (no space: ``-20oz``)."""

META_COMMANDS: dict[str, str] = {
    ":help": "list these commands",
    ":state": "pose, joint angles, sensed force and the current Ω (which axes are position, "
    "force, free)",
    ":listing": "the instructions the last statement compiled to",
    ":plot": "[FILE]  the force plot of the session so far (default cosmos_session.png)",
    ":trace": "FILE  save the per-tick trace of the session as CSV",
    ":save": "FILE  the statements that succeeded, as a script `cosmos run` replays",
    ":load": "FILE  run a script into the session",
    ":reset": "a fresh arm at home and a fresh compiler state",
    ":units": "the units and their SI sizes",
    ":robot": "the arm: its name, joints (now, range, home) and model source",
    ":connect": "franka://HOST [netft://HOST[:PORT]]  drive a real arm from here on "
    "(docs/hardware.md); `:connect off`: back to the simulation",
    ":quit": "leave (Ctrl-D does too)",
}
"""Meta-commands (typed at the start of a line) with their one-line help."""

_FILE_COMMANDS = (":plot", ":trace", ":save", ":load")

# --- when is the input complete? ----------------------------------------------

_COMMENT = re.compile(r"#[^\n]*")


def open_depth(text: str) -> int:
    """How many ``{`` and ``(`` are still open in ``text``, comments ignored.

    Negative when there are more closers than openers (the compiler reports it).
    """
    depth = 0
    for line in text.split("\n"):
        code = _COMMENT.sub("", line)
        depth += code.count("{") + code.count("(") - code.count("}") - code.count(")")
    return depth


def is_complete(text: str) -> bool:
    """True when ``text`` can be sent to the compiler: no block or parenthesis is
    open and the last line does not end in a ``\\`` continuation. A meta-command
    (``:name ...``) is always complete."""
    if text.lstrip().startswith(":"):
        return True
    if open_depth(text) > 0:
        return False
    last = _COMMENT.sub("", text.rstrip("\n").split("\n")[-1]) if text else ""
    return not last.rstrip(" \t").endswith("\\")


class StatementReader:
    """Collects input lines into complete statements (for piped input).

    ``feed(line)`` returns the full text once complete, ``None`` while a block is
    open; ``pending`` is the incomplete text (an unclosed block at end of input).
    """

    def __init__(self) -> None:
        self._lines: list[str] = []
        self.first_line = 0
        """1-based number of the first input line of the pending statement."""
        self._count = 0

    def feed(self, line: str) -> str | None:
        self._count += 1
        line = line.rstrip("\r\n")
        if not self._lines:
            if not line.strip():
                return None
            self.first_line = self._count
        self._lines.append(line)
        text = "\n".join(self._lines)
        if is_complete(text):
            self._lines = []
            return text
        return None

    @property
    def pending(self) -> str:
        return "\n".join(self._lines)


# --- highlighting -------------------------------------------------------------

_UNIT_RE = "|".join(re.escape(u) for u in sorted(UNITS, key=len, reverse=True))
_TOKEN = re.compile(
    rf"""
    (?P<comment>\#.*)
  | (?P<quantity>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?(?:{_UNIT_RE})(?![A-Za-z0-9_]))
  | (?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?(?![\w.]))
  | (?P<badnumber>(?:\d+\.?\d*|\.\d+)[A-Za-z_][\w*/]*)
  | (?P<word>[A-Za-z_]\w*)
  | (?P<op>[{{}}()\[\],;=<>+\-*/]+)
  | (?P<space>\s+)
  | (?P<other>.)
    """,
    re.VERBOSE,
)

_KEYWORD_SET = frozenset(KEYWORDS)
_AXIS_SET = frozenset(AXES)
_NAMEWORD_SET = frozenset(SENSORS + GAIN_GROUPS + GAIN_ITEMS + RATE_NAMES)

STYLE = Style.from_dict(
    {
        "kw": "bold ansiblue",
        "axis": "ansimagenta",
        "quantity": "ansigreen",
        "number": "ansiyellow",
        "bad": "ansired underline",
        "comment": "italic ansibrightblack",
        "meta": "bold ansicyan",
        "name": "",
        "word": "ansicyan",
        "op": "",
        "prompt": "bold",
        "continuation": "ansibrightblack",
    }
)


def highlight_line(line: str) -> StyleAndTextTuples:
    """One line of COSMOS as (style, text) fragments for prompt_toolkit."""
    if line.lstrip().startswith(":"):
        head, sep, rest = line.partition(" ")
        return [("class:meta", head), ("", sep + rest)]
    out: StyleAndTextTuples = []
    for m in _TOKEN.finditer(line):
        kind = m.lastgroup or "other"
        text = m.group()
        if kind == "word":
            if text in _KEYWORD_SET:
                kind = "kw"
            elif text in _AXIS_SET:
                kind = "axis"
            elif text in _NAMEWORD_SET:
                kind = "word"
            else:
                kind = "name"
        elif kind == "badnumber":
            kind = "bad"
        elif kind in ("space", "other"):
            out.append(("", text))
            continue
        out.append((f"class:{kind}", text))
    return out


class CosmosLexer(Lexer):
    """Highlights keywords, axes, numbers with their units, comments and meta-commands."""

    def lex_document(self, document: Document) -> Callable[[int], StyleAndTextTuples]:
        lines = document.lines

        def get_line(lineno: int) -> StyleAndTextTuples:
            return highlight_line(lines[lineno]) if 0 <= lineno < len(lines) else []

        return get_line


# --- completion ---------------------------------------------------------------


@dataclass(frozen=True)
class SessionNames:
    """The names a session defines, as the completer sees them."""

    bindings: tuple[str, ...] = ()
    procedures: tuple[str, ...] = ()


NamesProvider = Callable[[], SessionNames]

_AFTER: dict[str, tuple[str, ...]] = {
    "sensor": SENSORS,
    "robot": robots.names(),
    "posture": ("joints",),
    "law": FORCE_LAWS,
    "gains": GAIN_GROUPS,
    "limit": LIMIT_NAMES,
    "rates": RATE_NAMES,
    "move": (*AXES, "to", "joints"),
    "force": AXES[:3],
    "torque": AXES[3:],
    "contact": AXES[:3],
    "free": AXES,
    "rotate": AXES[:3],
    "position": AXES[:3],
    "frame": ("force", "torque"),
    "with": ("damping",),
    "until": ("contact", "settled", "force", "torque", "position"),
    "wait": ("until",),
}
"""Words that are the only sensible continuation after a given word."""

_NUMBER_PREFIX = re.compile(r"^([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)([A-Za-z*/]*)$")


class CosmosCompleter(Completer):
    """Completes keywords, axes, units after a number, sensor and gain names, the
    session's own ``let`` names and procedures (read live through ``names``),
    meta-commands, and file names after ``:load``/``:save``/``:trace``/``:plot``."""

    def __init__(self, names: NamesProvider | None = None) -> None:
        self._names = names or SessionNames
        self._paths = PathCompleter(expanduser=True)

    def get_completions(
        self, document: Document, complete_event: CompleteEvent
    ) -> Iterable[Completion]:
        line = document.current_line_before_cursor
        stripped = line.lstrip()
        if stripped.startswith(":"):
            yield from self._meta(stripped, complete_event)
            return
        word = document.get_word_before_cursor(WORD=True)
        # WORD=True keeps "-20o" and "in/" together; strip a leading "(" or ",".
        word = re.split(r"[(),;=]", word)[-1]
        num = _NUMBER_PREFIX.match(word)
        if num:
            number, unit = num.groups()
            for u in UNITS:
                if u.startswith(unit):
                    yield Completion(number + u, start_position=-len(word), display=u)
            return
        before = line[: len(line) - len(word)]
        tokens = re.split(r"[\s(),;=]+", before.strip())
        prev_word = tokens[-1] if tokens and tokens[-1] and before[-1:].isspace() else None
        candidates: Sequence[str]
        if tokens[0] == "gains" and len(tokens) >= 2 and prev_word is not None:
            candidates = () if prev_word in GAIN_ITEMS else GAIN_ITEMS
        elif prev_word in _AFTER:
            candidates = _AFTER[prev_word]
        elif prev_word in GAIN_ITEMS:
            candidates = ()  # a bare number follows
        else:
            names = self._names()
            candidates = (
                *KEYWORDS,
                *names.bindings,
                *(f"{p}(" for p in names.procedures),
            )
        seen: set[str] = set()
        for c in candidates:
            if c.startswith(word) and c != word and c not in seen:
                seen.add(c)
                yield Completion(c, start_position=-len(word))

    def _meta(self, text: str, event: CompleteEvent) -> Iterable[Completion]:
        head, sep, rest = text.partition(" ")
        if not sep:
            for name, help_text in META_COMMANDS.items():
                if name.startswith(head):
                    yield Completion(
                        name, start_position=-len(head), display_meta=help_text.split("  ")[0]
                    )
            return
        if head in _FILE_COMMANDS:
            path = rest.lstrip()
            yield from self._paths.get_completions(Document(path, len(path)), event)
