"""Text → typed syntax tree. The only module that imports lark.

``parse(text, file)`` returns a ``syntax.Script`` or raises ``CosmosSyntaxError``
with every syntax error found: when the whole script does not parse, each
statement is re-parsed on its own (split at newlines, ``;`` and braces) so that
several mistakes are reported together.
"""

from __future__ import annotations

import bisect
import difflib
import re
from dataclasses import dataclass, replace
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from cosmos_lang.language import syntax as S  # noqa: N812 - short, like the paper's symbols
from cosmos_lang.language import units as U  # noqa: N812
from cosmos_lang.language.errors import CosmosSyntaxError, Diagnostic, Span, error
from cosmos_lang.language.units import UNITS
from runtime.gains import FORCE_LAWS

STATEMENT_WORDS = S.STATEMENT_WORDS

_SPACED_UNIT = re.compile(
    r"(?<![A-Za-z_0-9.])([-+]?(?:\d+\.?\d*|\.\d+))\s+([A-Za-z][A-Za-z*/]*)(?=\s*$|\s)")
"""'2 in' (a number with its sign, a space, a unit): a common slip, reported as such."""
_UNIT_WORD = re.compile(r"[A-Za-z][A-Za-z*/]*")
"""A unit as written (``in/s``: the parser stops at ``in``, the line goes on)."""
_QUANTITY_RE = re.compile(r"^((?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)(.*)$")


def _grammar_text() -> str:
    # A source checkout's own grammar first (an editable install's package mapping may
    # point at another checkout), else the installed package's copy.
    path = Path(__file__).resolve().parents[2] / "grammar" / "cosmos.lark"
    if path.is_file():
        return path.read_text(encoding="utf-8")
    return (resources.files("cosmos_lang.grammar") / "cosmos.lark").read_text(encoding="utf-8")


_NAMED = frozenset(("QUANTITY", "NUMBER", "BAD_QUANTITY", "NAME", "AXIS", "UNIT", "RATE",
                    "COMPARE", "ROBOT_FILE"))
"""The grammar's named terminals: the tokens the builder reads. The parser keeps every
token (``keep_all_tokens``) so that a node's span can run from its first token to its
last, keywords and brackets included; ``_kids`` drops the others."""


def _kids(t: Tree) -> list[Any]:
    """A node's children as the builder reads them: subtrees, named tokens, and the
    ``None`` of an optional part left out (keywords, brackets, separators dropped)."""
    return [c for c in t.children if type(c) is not Token or c.type in _NAMED]


def _first_token(t: Tree) -> Token | None:
    children: list[Any] = t.children
    for c in children:
        tc = type(c)
        if tc is Token:
            return c
        if tc is Tree:
            tok = _first_token(c)
            if tok is not None:
                return tok
    return None


def _last_token(t: Tree) -> Token | None:
    children: list[Any] = t.children
    i = len(children)
    while i:
        i -= 1
        c = children[i]
        tc = type(c)
        if tc is Token:
            return c
        if tc is Tree:
            tok = _last_token(c)
            if tok is not None:
                return tok
    return None


@lru_cache(maxsize=1)
def _lark() -> Lark:
    # cache=True stores the LALR tables in the temp dir, keyed on the grammar and
    # the options: start-up of `cosmos check` stays well under 0.5 s.
    # Positions: lark's propagate_positions costs a third of the parse; every token
    # already has its position, so the parser keeps them all (keep_all_tokens) and a
    # node's span is taken from its first and last token when the builder asks.
    kw: dict[str, Any] = dict(
        parser="lalr",
        lexer="contextual",
        start=["script", "line"],
        keep_all_tokens=True,
        maybe_placeholders=True,
    )
    try:
        return Lark(_grammar_text(), cache=True, **kw)
    except OSError:  # unwritable temp dir
        return Lark(_grammar_text(), **kw)


# --- error messages -----------------------------------------------------------------

_WORDS = {
    "QUANTITY": "a quantity with its unit (e.g. 2in, -20oz, 0.5s)",
    "NUMBER": "a number",
    "BAD_QUANTITY": "a quantity",
    "NAME": "a name",
    "AXIS": "an axis (x, y, z, rx, ry, rz)",
    "UNIT": "a unit such as in, mm, m, deg",
    "RATE": "'servo' or 'dynamics'",
    "COMPARE": "a comparison (<, <=, >, >=)",
    "ROBOT_FILE": "a .toml descriptor's path",
    "_NL": "the end of the line",
    "$END": "the end of the script",
}
_EXPR_START = {"QUANTITY", "NUMBER", "NAME", "LPAR", "MINUS", "PLUS", "BAD_QUANTITY"}
_VALUE_START = {"QUANTITY", "NUMBER"}
"""In the expected set only where a value may start (not a name alone, not an operator)."""
_AFTER_VALUE = {"STAR", "SLASH"}
"""In the expected set only right after a complete value."""
_CONDITION = "a condition (contact, settled, force AXIS OP F, torque AXIS OP M, position AXIS OP D)"
# (``moved AXIS OP D`` is left out of the words to keep tests/golden/err_keyword.err; the
# did-you-mean below knows it)


def _describe_terminal(name: str) -> str:
    if name in _WORDS:
        return _WORDS[name]
    try:
        pattern = _lark().get_terminal(name).pattern.value
    except KeyError:
        return name.lower()
    return f"'{pattern}'"


def _expected_words(expected: set[str]) -> str:
    names = set(expected)
    parts: list[str] = []
    if {"MOVE", "CONTACT", "FORCE"} <= names:
        parts.append("a statement (" + ", ".join(STATEMENT_WORDS[:12]) + ", ...)")
        names -= {t for t in names if t.isupper() and t.lower() in STATEMENT_WORDS}
        names.discard("NAME")
    if names & {"QUANTITY", "NUMBER"} and "NAME" in names:
        parts.append("a value (a quantity such as 2in or -20oz, a number, or a name)")
        names -= _EXPR_START
    ends = names & {"_NL", "$END", "SEMICOLON", "RBRACE"}
    # operators after a complete value and block braces are noise to a user
    names -= {"_NL", "$END", "SEMICOLON", "RBRACE", "PLUS", "MINUS", "STAR", "SLASH"}
    order = ["AXIS", "UNIT", "RATE", "COMPARE", "NAME", "QUANTITY", "NUMBER"]
    rest = sorted(names, key=lambda n: (n not in order, order.index(n) if n in order else 0, n))
    parts += [_describe_terminal(n) for n in rest]
    if ends:
        parts.append("the end of the statement")
    if not parts and expected <= {"PLUS", "MINUS", "STAR", "SLASH"} | ends:
        parts = ["the end of the statement"]  # after a complete value
    if not parts:
        parts = [_describe_terminal(n) for n in sorted(expected)] or ["something else"]
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " or " + parts[-1]


def _got(token: Token | None, chunk: _Chunk | None = None) -> str:
    if token is None or token.type == "$END":
        return _got_after(chunk) if chunk is not None else "the end of the script"
    if token.type == "_NL":
        return "the end of the line"
    return f"'{token.value}'"


def _value(what: str, dim: U.Dim | None, example: str) -> str:
    if dim is None:
        return f"{what}{example}"
    ex, _, more = example.partition(", ")
    tail = f", {more}" if more else ""
    return f"{what}: a quantity with its unit ({', '.join(U.units_of(dim))}) such as {ex}{tail}"


# What a user must write next, from the statement written so far (the text before the
# error, one statement, one space between words): (pattern, words).
_VALUE_CONTEXT: tuple[tuple[re.Pattern[str], str], ...] = tuple(
    (re.compile(p), _value(w, d, x)) for p, w, d, x in (
        (r"^force\s+(x|y|z)$", "the force", U.FORCE, "-20oz, or a name"),
        (r"^torque\s+(rx|ry|rz)$", "the torque", U.TORQUE, "2oz*in, or a name"),
        (r"^move\s+(x|y|z)$", "the distance", U.LENGTH, "2in"),
        (r"^move\s+(rx|ry|rz)$", "the angle", U.ANGLE, "30deg"),
        (r"\b(for|in|timeout)$", "a time", U.TIME, "0.5s"),
        (r"\bat$", "a velocity", U.VELOCITY, "1in/s"),
        (r"\bwithin$", "a distance", U.LENGTH, "2in"),
        (r"^wait$", "a time", U.TIME, "250ms, or 'until'"),
        (r"\b(servo|dynamics)$", "a rate", U.FREQUENCY, "200Hz"),
        (r"^(speed|limit speed)$", "a speed", U.VELOCITY, "1in/s"),
        (r"^limit force$", "a force", U.FORCE, "5lb"),
        (r"^repeat$", "the repeat count, a whole number", None, ""),
        (r"\brotate \w+$", "an angle", U.ANGLE, "45deg"),
        (r"\bforce \w+ ?(<=|>=|<|>)$", "a force", U.FORCE, "-1N"),
        (r"\btorque \w+ ?(<=|>=|<|>)$", "a torque", U.TORQUE, "2oz*in"),
        (r"\bposition \w+ ?(<=|>=|<|>)$", "a position", U.LENGTH, "0.3m"),
        (r"\bmoved (x|y|z) ?(<=|>=|<|>)$", "a distance", U.LENGTH, "-2mm"),
        (r"\bmoved (rx|ry|rz) ?(<=|>=|<|>)$", "an angle", U.ANGLE, "5deg"),
        (r"^search \w+$", "the search's radius", U.LENGTH, "3mm"),
        (r"\bpitch$", "the spiral's pitch", U.LENGTH, "1mm"),
        (r"^frame \w+ \w+ at$", "a rate of rotation", U.ANGULAR_VELOCITY, "30deg/s"),
        (r"^gains\b.*\bk\w*$", "the gain's value, a bare number", None, ""),
        (r"^gains force\b.*\blaw$", "the force law's name: " + " or ".join(FORCE_LAWS), None,
         ""),
        (r"^scene\s+\S+(\s+.*)?\s+[A-Za-z_]\w*$", "the parameter's value: a quantity with its "
         "unit such as 2mm or 30deg", None, ""),
        (r"^let \w+ ?=$", "a value (a quantity such as 2in or -20oz, a number, or a name)",
         None, ""),
    )
)  # fmt: skip
_AXIS_CONTEXT: tuple[tuple[re.Pattern[str], str], ...] = tuple(
    (re.compile(p), w) for p, w in (
        (r"^contact$", "the approach axis: x, y or z"),
        (r"(^|\buntil|\bor)\s*force$|^force$", "an axis: x, y or z (use 'torque' for rx, ry, rz)"),
        (r"(^|\buntil|\bor)\s*torque$|^torque$", "an axis: rx, ry or rz"),
        (r"\bposition$", "an axis: x, y or z"),
        (r"\bmoved$", "an axis: x, y, z, rx, ry or rz"),
        (r"\brotate$", "the axis to rotate about: x, y or z"),
        (r"^free$", "one or more axes: x, y, z, rx, ry, rz"),
    )
)  # fmt: skip
_NAME_CONTEXT: tuple[tuple[re.Pattern[str], str], ...] = tuple(
    (re.compile(p), w) for p, w in (
        (r"^sensor$", "the sensor: finger or wrist"),
        (r"^robot$", "the robot: a built-in arm's name (cosmos robots) or a .toml descriptor"),
        (r"^scene$", "the scene: a built-in scene's name (cosmos scenes) or a .toml scene file"),
        (r"^scene\s+\S+", "a parameter's name (cosmos scenes lists them)"),
        (r"^tool$", "the tool: round, peg or face"),
        (r"^gains$", "the gains to set: motion, orient, force or impact"),
        (r"^gains\s+motion\b.*$", "a gain: kp or kv"),
        (r"^gains\s+orient\b.*$", "a gain: kp or kv"),
        (r"^gains\s+force\b.*$", "a gain: kf, kv or ki (or law NAME)"),
        (r"^gains\s+impact\b.*$", "a gain: kv"),
        (r"^frame$", "the frame: force or torque"),
        (r"^frame \w+$", "the frame: base, rotate AXIS ANGLE, matrix (...), tool, normal or "
                          "motion"),
        (r"^search$", "the search pattern: spiral"),
        (r"^limit$", "what to limit: force, torque or speed"),
        (r"^let$", "the name to bind"),
        (r"^proc$", "the procedure's name"),
    )
)  # fmt: skip
_UNIT_CONTEXT: tuple[tuple[re.Pattern[str], str], ...] = tuple(
    (re.compile(p), w) for p, w in (
        (r"\borient\s*\(.*\)$", "the orientation's unit after ')': deg or rad"),
        (r"^move\s+joints\s*\(.*\)$", "the joint angles' unit after ')': deg or rad"),
        (r"^posture\s+joints\s*\(.*\)$", "the joint angles' unit after ')': deg or rad"),
        (r"^move\s+to\s*\(.*\)$", "the position's unit after ')': m, cm, mm or in"),
    )
)  # fmt: skip
_KEYWORDS = frozenset(
    ("for", "until", "at", "in", "with", "within", "timeout", "or", "damping", "orient", "to",
     "joints", "settled", "contact", "pitch", "moved")
)  # fmt: skip
"""Words that are never a value: a value missing before one is reported as such."""


def _context(table: tuple[tuple[re.Pattern[str], str], ...], before: str) -> str | None:
    for pattern, words in table:
        if pattern.search(before):
            return words
    return None


def _statement_before(src: _Source, line: int, col: int, chunk: _Chunk | None) -> str:
    """The statement's text before (line, col), normalised (one space between words)."""
    text = src.line_text(line)[: max(col - 1, 0)]
    if chunk is not None and chunk.line == line:
        text = text[chunk.column - 1 :]
    else:
        text = re.split(r"[;{}]", _code(text))[-1]
    return " ".join(text.split())


class _Source:
    """Line texts and span construction for one script."""

    def __init__(self, text: str, file: str) -> None:
        self.file = file
        # split at "\n" only, as lark counts lines (splitlines() knows other breaks)
        self.lines = [ln.rstrip("\r") for ln in text.split("\n")]

    def last_line(self) -> int:
        """The last line with text (the end of the script, for 'got the end')."""
        for n in range(len(self.lines), 0, -1):
            if self.lines[n - 1].split("#", 1)[0].strip():
                return n
        return 1

    def line_text(self, line: int) -> str:
        return self.lines[line - 1] if 0 < line <= len(self.lines) else ""

    def span(self, line: int, column: int, end_line: int | None = None,
             end_column: int | None = None) -> Span:  # fmt: skip
        end_line = line if end_line is None else end_line
        end_column = column + 1 if end_column is None else end_column
        return Span(self.file, line, column, end_line, end_column, self.line_text(line))

    def tok(self, t: Token) -> Span:
        line = t.line
        if not line or t.end_line is None or t.end_column is None or line > len(self.lines):
            return self.span(line or 1, t.column or 1, t.end_line, t.end_column)
        # the common case without the checks of span(): the builder's hot path
        return Span(self.file, line, t.column or 1, t.end_line, t.end_column,
                    self.lines[line - 1])  # fmt: skip

    def node(self, tree: Tree) -> Span:
        """From the node's first token to its last (brackets and keywords included)."""
        a, b = _first_token(tree), _last_token(tree)
        if a is None or b is None:
            return self.span(1, 1)
        line = a.line or 1
        if 0 < line <= len(self.lines):
            return Span(self.file, line, a.column or 1, b.end_line or line, b.end_column or 1,
                        self.lines[line - 1])  # fmt: skip
        return self.span(line, a.column or 1, b.end_line, b.end_column)


def _accepted(e: UnexpectedToken) -> set[str]:
    """The terminals truly acceptable here (LALR's merged states list too many)."""
    ip = getattr(e, "interactive_parser", None)
    if ip is not None:
        try:
            acc = {t for t in ip.accepts() if t != "$END" or "$END" in e.expected}
            if acc:
                return acc
        except Exception:  # fall back to lark's own list
            pass
    return set(e.expected)


def _diagnostic(e: UnexpectedInput, src: _Source, chunk: _Chunk | None = None) -> Diagnostic:
    """``chunk``: the statement-sized piece re-parsed on its own (None: the whole script)."""
    if isinstance(e, UnexpectedToken):
        tok: Token = e.token
        expected = _accepted(e)
        line, col = tok.line or len(src.lines), tok.column or 1
        if tok.type == "$END":
            line = chunk.end_line if chunk else src.last_line()
            col = chunk.end if chunk else len(src.line_text(line).rstrip()) + 1
        if tok.type == "_NL":
            # point just past the end of the offending line, not at the next line
            col = len(src.line_text(line).rstrip()) + 1
            span = src.span(line, col)
        elif tok.type == "$END":
            span = src.span(line, col)
        else:
            span = src.tok(tok)
        before = src.line_text(line)[: max(col - 1, 0)]
        prev = re.search(r"([A-Za-z_][A-Za-z0-9_]*|[0-9.]+)\s*$", before)
        here = before + ("" if tok.type in ("$END", "_NL") else str(tok.value))
        spaced = _SPACED_UNIT.search(here)
        if spaced and spaced.group(2) in UNITS:
            n = spaced.group(1)
            # the whole unit as the line writes it (`4 in/s`: the token is `in`)
            whole = _UNIT_WORD.match(src.line_text(line), spaced.start(2))
            u = whole.group(0) if whole is not None and whole.group(0) in UNITS else spaced.group(2)
            return error(
                f"write the unit right after the number, without a space: {n}{u}",
                src.span(line, spaced.start(1) + 1, line, spaced.start(2) + len(u) + 1),
            )
        at_start = prev is not None and re.fullmatch(r"(.*[;{}])?\s*", before[: prev.start(1)])
        if expected <= {"LPAR"} and prev and prev.group(1)[0].isalpha() and at_start:
            word = prev.group(1)
            start = prev.start(1) + 1
            close = difflib.get_close_matches(word, STATEMENT_WORDS, n=1)
            hint = f"did you mean '{close[0]}'?" if close else None
            return error(
                f"unknown statement '{word}'", src.span(line, start, line, start + len(word)), hint
            )
        if tok.type == "$END" and "RBRACE" in expected and chunk is None:
            return error("a block is not closed: expected '}', got the end of the script", span)
        got = _got(tok, chunk)
        stmt = _statement_before(src, line, col, chunk)
        # a keyword where a value was due: 'force z for 1s' lexes 'for' as the value
        if prev and prev.group(1) in _KEYWORDS and expected & _AFTER_VALUE:
            head = " ".join(stmt.split()[:-1])
            words = _context(_VALUE_CONTEXT, head)
            if words:
                start = prev.start(1) + 1
                return error(f"expected {words}, got '{prev.group(1)}'",
                             src.span(line, start, line, start + len(prev.group(1))),
                             f"a value is missing before '{prev.group(1)}'")  # fmt: skip
        if expected == {"LPAR"} and stmt.startswith("proc "):
            return error(f"expected '(' and the parameters, got {got}", span,
                         "a procedure without parameters is written proc NAME() { ... }")
        if "LBRACE" in expected and not expected & {"LPAR", "COMMA", "RPAR"}:
            what = "proc" if stmt.startswith("proc") else "repeat"
            return error(f"expected '{{' to start the {what}'s block, got {got}", span,
                         f"e.g. {_BLOCK_EXAMPLE[what]}")  # fmt: skip
        words = None
        if {"SETTLED", "POSITION"} <= expected:
            words = _CONDITION
        elif expected & _VALUE_START:
            words = _context(_VALUE_CONTEXT, stmt)
        elif "AXIS" in expected:
            words = _context(_AXIS_CONTEXT, stmt)
        elif "UNIT" in expected:
            words = _context(_UNIT_CONTEXT, stmt)
        elif "NAME" in expected and len(expected - {"_NL", "$END", "SEMICOLON",
                                                    "ROBOT_FILE"}) == 1:
            words = _context(_NAME_CONTEXT, stmt)
        hint = None
        if tok.type in ("NAME", "UNIT", "AXIS"):
            choices = ["x", "y", "z", "rx", "ry", "rz"] if "AXIS" in expected else []
            for n in expected:
                d = _describe_terminal(n)
                if n not in _WORDS and d.startswith("'") and d[1:-1].isalpha():
                    choices.append(d[1:-1])
            if "RATE" in expected:
                choices += ["servo", "dynamics"]
            if words == _CONDITION:
                choices += ["contact", "settled", "force", "torque", "position", "moved"]
            elif words and ":" in words:
                choices += [w.strip(" ,") for w in re.split(r",|\bor\b", words.split(":")[1])]
            close = difflib.get_close_matches(str(tok.value), choices, n=1)
            hint = f"did you mean '{close[0]}'?" if close else None
        if words is None:
            words = _expected_words(expected)
        elif expected & {"_NL", "$END", "SEMICOLON"} and not expected & _EXPR_START:
            words += ", or the end of the statement"
        return error(f"expected {words}, got {got}", span, hint)
    if isinstance(e, UnexpectedCharacters):
        allowed = set(e.allowed or ())
        char = src.line_text(e.line)[e.column - 1 : e.column] if e.line > 0 else "?"
        return error(
            f"expected {_expected_words(allowed)}, got '{char}'", src.span(e.line, e.column)
        )
    if isinstance(e, UnexpectedEOF):
        line = src.last_line()
        return error(
            f"expected {_expected_words(set(e.expected))}, got the end of the script",
            src.span(line, len(src.line_text(line)) + 1),
        )
    return error(str(e), None)  # pragma: no cover - lark has no other kinds


# --- recovery: one statement at a time -----------------------------------------------


@dataclass(frozen=True)
class _Chunk:
    """A statement-sized piece of the text, split at ; { } and newlines."""

    line: int
    column: int
    text: str
    """Its text; it spans lines only where a line ends with a backslash."""
    after: str
    """The character that ends it: ';', '{', '}' or '' (the end of the line)."""
    end_line: int
    end: int
    """Line and column just past its last character."""


def _code(raw: str) -> str:
    """A line without its comment (same length: positions stay)."""
    k = raw.find("#")
    return raw if k < 0 else raw[:k] + " " * (len(raw) - k)


def _chunks(text: str) -> list[_Chunk]:
    code = "\n".join(_code(raw) for raw in text.split("\n"))
    starts = [0] + [m.end() for m in re.finditer("\n", code)]  # offset of each line

    def where(offset: int) -> tuple[int, int]:
        n = bisect.bisect_right(starts, offset)
        return n, offset - starts[n - 1] + 1

    out: list[_Chunk] = []
    start = 0
    for m in re.finditer(r"[;{}]|(?<!\\)\r?\n|\Z", code):
        piece = code[start : m.start()]
        stripped = piece.strip()
        if stripped:
            a = start + len(piece) - len(piece.lstrip())
            line, column = where(a)
            end_line, end = where(a + len(stripped))
            after = m.group(0) if m.group(0) in (";", "{", "}") else ""
            out.append(_Chunk(line, column, stripped, after, end_line, end))
        start = m.end()
    return out


def _braces(lines: list[str]) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """(line, column) of every '}' that closes nothing and of every '{' never closed."""
    opened: list[tuple[int, int]] = []
    stray: list[tuple[int, int]] = []
    for n, raw in enumerate(lines, start=1):
        for col, ch in enumerate(_code(raw), start=1):
            if ch == "{":
                opened.append((n, col))
            elif ch == "}":
                if opened:
                    opened.pop()
                else:
                    stray.append((n, col))
    return stray, opened


_DEFINES = re.compile(r"\b(?:let|proc)\s+([A-Za-z_][A-Za-z0-9_]*)")


def _blank(lines: list[str], line: int, col: int, end_line: int, end_col: int) -> None:
    """Replace [line:col, end_line:end_col) by spaces (positions elsewhere stay)."""
    for n in range(line, end_line + 1):
        text = lines[n - 1]
        a = col - 1 if n == line else 0
        b = end_col - 1 if n == end_line else len(text)
        lines[n - 1] = text[:a] + re.sub(r"[^\r]", " ", text[a:b]) + text[b:]


def _block_end(lines: list[str], line: int, col: int) -> tuple[int, int]:
    """Just past the '}' matching the '{' at (line, col), or the end of the text."""
    depth = 0
    for n in range(line, len(lines) + 1):
        code = _code(lines[n - 1])
        for c in range(col if n == line else 1, len(code) + 1):
            ch = code[c - 1]
            depth += ch == "{"
            depth -= ch == "}"
            if depth == 0:
                return n, c + 1
    return len(lines), len(lines[-1]) + 1


def _dedent_end(lines: list[str], line: int) -> int:
    """The last line of the block whose head is at ``line`` when its '}' is missing:
    the last line with code before the next one indented no deeper than the head."""
    def indent(raw: str) -> int:
        return len(raw.expandtabs(4)) - len(raw.expandtabs(4).lstrip())

    head = indent(lines[line - 1])
    last = line
    for n in range(line + 1, len(lines) + 1):
        code = _code(lines[n - 1])
        if not code.strip():
            continue
        if indent(code) <= head:
            break
        last = n
    return last


def _next_brace(lines: list[str], line: int, col: int) -> tuple[int, int] | None:
    """The '{' at or after (line, col) if it is the next thing in the text."""
    for n in range(line, len(lines) + 1):
        code = _code(lines[n - 1])
        rest = code[col - 1 :] if n == line else code
        stripped = rest.lstrip()
        if stripped:
            if stripped[0] != "{":
                return None
            return n, (col if n == line else 1) + len(rest) - len(stripped)
    return None


def _recover(text: str, src: _Source, first: UnexpectedInput
             ) -> tuple[S.Script | None, list[Diagnostic]]:  # fmt: skip
    """Every syntax error, and the script of the statements that did parse.

    Each statement-sized chunk is parsed on its own (start rule ``line``); the chunks
    that fail, and the blocks that hang off a failed head, are blanked out, stray and
    missing braces fixed, and what is left parsed again: the compiler checks it so that
    semantic errors are reported with the syntax errors. Names defined by a failed
    statement are returned as ``unresolved`` (their uses are not reported)."""
    diags: list[Diagnostic] = []
    lines = src.lines[:]
    unresolved: set[str] = set()
    heads: set[tuple[int, int]] = set()  # '{' positions that follow a head that parsed
    failed: list[_Chunk] = []
    for ch in _chunks(text):
        padded = "\n" * (ch.line - 1) + " " * (ch.column - 1) + ch.text
        try:
            tree = _lark().parse(padded, start="line")
        except UnexpectedInput as e:
            diags.append(_diagnostic(e, src, chunk=ch))
            failed.append(ch)
            continue
        node = _kids(tree)[0]
        brace = _next_brace(lines, ch.end_line, ch.end)
        if isinstance(node, Tree) and node.data in ("proc_head", "repeat_head"):
            if brace is not None and brace[0] == ch.end_line:
                heads.add(brace)
                continue
            what = "repeat" if node.data == "repeat_head" else "proc"
            diags.append(error(
                f"expected '{{' to start the {what}'s block on the same line, got "
                + ("a '{' on the next line" if brace else _got_after(ch)),
                src.span(ch.end_line, ch.end), f"e.g. {_BLOCK_EXAMPLE[what]}",
            ))  # fmt: skip
            failed.append(ch)
    for ch in failed:
        words = ch.text.split()
        unresolved.update(m.group(1) for m in _DEFINES.finditer(ch.text))
        if words:
            unresolved.add(words[0])
        _blank(lines, ch.line, ch.column, ch.end_line, ch.end)
    # a block whose head failed (or that has no head) is left out whole
    for n in range(1, len(lines) + 1):
        c = 1
        while True:
            k = _code(lines[n - 1]).find("{", c - 1)
            if k < 0:
                break
            if (n, k + 1) in heads:
                c = k + 2
                continue
            end_line, end_col = _block_end(lines, n, k + 1)
            body = "\n".join(lines[n - 1 : end_line])
            unresolved.update(m.group(1) for m in _DEFINES.finditer(body))
            _blank(lines, n, k + 1, end_line, end_col)
            c = k + 2
    stray, unclosed = _braces(src.lines)
    for line, col in stray:
        diags.append(error("'}' closes no block", src.span(line, col),
                           "remove it, or open the block with '{' after 'repeat N' or a "
                           "'proc' head"))  # fmt: skip
    for line, col in unclosed:
        end = _dedent_end(src.lines, line)
        diags.append(error(
            "this block is not closed: expected '}'", src.span(line, col),
            f"write '}}' after line {end}: the block is taken to end there (the next line "
            f"is indented no deeper than its head)",
        ))  # fmt: skip
    stray2, unclosed2 = _braces(lines)
    for line, col in stray2:
        _blank(lines, line, col, line, col + 1)
    # an unclosed block ends where the indentation says (not at the end of the script:
    # the statements after it would become its body, and report errors of their own)
    for line, _ in reversed(unclosed2):
        end = _dedent_end(lines, line)
        raw = lines[end - 1]
        k = _code(raw).rstrip().__len__()
        lines[end - 1] = raw[:k] + " }" + raw[k:]
    cleaned = "\n".join(lines)
    if not diags:
        diags.append(_diagnostic(first, src))
    diags = sorted(set(diags), key=_position)
    try:
        tree = _lark().parse(cleaned, start="script")
        script = _Builder(src).script(tree, text)
    except (UnexpectedInput, RecursionError):
        return None, diags
    return replace(script, partial=True, unresolved=frozenset(unresolved)), diags


_BLOCK_EXAMPLE = {"repeat": "repeat 3 { wait 1s }", "proc": "proc press(f) { force z f for 1s }"}


def _got_after(ch: _Chunk) -> str:
    return {";": "';'", "}": "'}'", "": "the end of the line"}.get(ch.after, f"'{ch.after}'")


def _position(d: Diagnostic) -> tuple[int, int, str]:
    return (d.span.line, d.span.column, d.message) if d.span else (0, 0, d.message)


# --- tree → syntax ----------------------------------------------------------------------


class _Builder:
    def __init__(self, src: _Source) -> None:
        self.src = src

    # expressions
    def expr(self, t: Tree | Token) -> S.Expr:
        src = self.src
        if isinstance(t, Token):
            kind = t.type
            if kind == "QUANTITY":
                m = _QUANTITY_RE.match(str(t))
                assert m is not None
                return S.QuantityLit(float(m.group(1)), m.group(2), src.tok(t))
            if kind == "NUMBER":
                return S.Number(float(t), src.tok(t))
            if kind == "BAD_QUANTITY":
                return S.BadQuantity(str(t), src.tok(t))
            return S.Name(str(t), src.tok(t))
        d = t.data
        if d == "atom":  # "(" expr ")": the expression keeps its own span
            return self.expr(_kids(t)[0])
        if d == "neg":
            return S.Neg(self.expr(_kids(t)[0]), src.node(t))
        if d == "pos":
            return self.expr(_kids(t)[0])
        ops = {"add": "+", "sub": "-", "mul": "*", "div": "/"}
        if d in ops:
            left, right = _kids(t)
            return S.BinOp(ops[str(d)], self.expr(left), self.expr(right), src.node(t))
        raise TypeError(f"unexpected expression node {d}")  # pragma: no cover

    def vector(self, t: Tree) -> S.Vector:
        return S.Vector(tuple(self.expr(c) for c in _kids(t)), self.src.node(t))

    def pace(self, t: Tree | None) -> S.Pace | None:
        if t is None:
            return None
        return S.Pace("at" if t.data == "pace_at" else "in", self.expr(_kids(t)[0]),
                      self.src.node(t))  # fmt: skip

    def until(self, t: Tree) -> S.Until:
        *conds, timeout = _kids(t)
        return S.Until(
            tuple(self.cond(c) for c in conds),
            self.expr(_kids(timeout)[0]) if timeout is not None else None,
            self.src.node(t),
        )

    def cond(self, t: Tree) -> S.Cond:
        span = self.src.node(t)
        if t.data == "cond_contact":
            return S.CondContact(span)
        if t.data == "cond_settled":
            return S.CondSettled(span)
        axis, op, value = _kids(t)
        assert isinstance(axis, Token)
        return S.CondCompare(str(t.data)[5:], str(axis), str(op), self.expr(value), span,
                             self.src.tok(axis))  # fmt: skip

    def ending(self, t: Tree | None) -> S.Ending | None:
        if t is None:
            return None
        if t.data == "ending_for":
            return S.For(self.expr(_kids(t)[0]), self.src.node(t))
        return self.until(_kids(t)[0])

    def script(self, tree: Tree, text: str) -> S.Script:
        return S.Script(tuple(self.stmt(c) for c in _kids(tree)), self.src.file, text)

    def block(self, t: Tree) -> tuple[S.Stmt, ...]:
        return tuple(self.stmt(c) for c in _kids(t))

    # statements
    def stmt(self, t: Tree) -> S.Stmt:
        src, d = self.src, t.data
        c: list[Any] = list(_kids(t))
        span = src.node(t)
        if d == "sensor":
            return S.SensorStmt(str(c[0]), src.tok(c[0]), span)
        if d == "robot":
            word = str(c[0])
            is_path = c[0].type == "ROBOT_FILE"
            return S.RobotStmt(word.strip('"') if is_path else word, is_path, src.tok(c[0]), span)
        if d == "scene":
            word = str(c[0])
            is_path = c[0].type == "ROBOT_FILE"
            given = tuple(S.SceneParam(str(_kids(i)[0]), src.tok(_kids(i)[0]),
                                       self.expr(_kids(i)[1])) for i in c[1:])
            return S.SceneStmt(word.strip('"') if is_path else word, is_path, src.tok(c[0]),
                               given, span)
        if d == "tool":
            return S.ToolStmt(str(c[0]), src.tok(c[0]), span)
        if d == "posture":
            vec, unit = c
            return S.PostureStmt(self.vector(vec), str(unit), src.tok(unit), span)
        if d == "rates":
            return S.RatesStmt(
                tuple((str(_kids(i)[0]), self.expr(_kids(i)[1])) for i in c), span
            )
        if d == "gains":
            items = tuple(
                (str(_kids(i)[0]), src.tok(_kids(i)[0]), self.expr(_kids(i)[1]))
                for i in c[1:]
            )
            return S.GainsStmt(str(c[0]), src.tok(c[0]), items, span)
        if d == "frame":
            spec = c[1]
            rotations: tuple[S.Rotation, ...] = ()
            matrix = None
            if spec.data == "frame_rotations":
                rotations = tuple(
                    S.Rotation(str(_kids(r)[0]), self.expr(_kids(r)[1]), src.node(r),
                               src.tok(_kids(r)[0]))
                    for r in _kids(spec)
                )
            elif spec.data == "frame_matrix":
                a, b, cc = (self.vector(v) for v in _kids(spec))
                matrix = (a, b, cc)
            elif spec.data == "frame_follow":
                word, *_, rate = _kids(spec)  # an absent '[at expr]' is two Nones
                return S.FrameStmt(str(c[0]), src.tok(c[0]), (), None, span, str(word),
                                   src.tok(word), None if rate is None else self.expr(rate))
            return S.FrameStmt(str(c[0]), src.tok(c[0]), rotations, matrix, span)
        if d == "limit":
            return S.LimitStmt(str(c[0]), src.tok(c[0]), self.expr(c[1]), span)
        if d == "speed":
            return S.SpeedStmt(self.expr(c[0]), span)
        if d == "move":
            axis, dist, pace, ending = c
            return S.MoveStmt(
                None if axis is None else str(axis),
                None if dist is None else self.expr(dist),
                self.pace(pace),
                self.ending(ending),
                span,
            )
        if d == "move_to":
            vec, unit, orient, pace = c
            return S.MoveToStmt(
                self.vector(vec), str(unit), src.tok(unit),
                None if orient is None else self.vector(_kids(orient)[0]),
                None if orient is None else str(_kids(orient)[1]),
                None if orient is None else src.tok(_kids(orient)[1]),
                self.pace(pace), span,
            )  # fmt: skip
        if d == "move_joints":
            vec, unit, pace = c
            return S.MoveJointsStmt(self.vector(vec), str(unit), src.tok(unit), self.pace(pace),
                                    span)  # fmt: skip
        if d == "home":
            return S.HomeStmt(self.pace(c[0]), span)
        if d == "contact":
            velocity = damping_time = within = None
            damping = False
            for o in c[1:]:
                if o.data == "contact_at":
                    velocity = self.expr(_kids(o)[0])
                elif o.data == "contact_damping":
                    damping = True
                    if _kids(o)[0] is not None:
                        damping_time = self.expr(_kids(o)[0])
                else:
                    within = self.expr(_kids(o)[0])
            return S.ContactStmt(str(c[0]), velocity, damping, damping_time, within, span,
                                 src.tok(c[0]))  # fmt: skip
        if d in ("force", "torque"):
            return S.ForceStmt(str(d), str(c[0]), src.tok(c[0]), self.expr(c[1]),
                               self.ending(c[2]), span)  # fmt: skip
        if d == "free":
            return S.FreeStmt(tuple(str(a) for a in c[:-1]), self.ending(c[-1]), span)
        if d == "wait_time":
            return S.WaitStmt(self.expr(c[0]), None, span)
        if d == "wait_until":
            return S.WaitStmt(None, self.until(c[0]), span)
        if d == "search":
            word, radius, pitch, *_, speed, until = c  # an absent '[at expr]': two Nones
            return S.SearchStmt(str(word), src.tok(word), self.expr(radius), self.expr(pitch),
                                None if speed is None else self.expr(speed), self.until(until),
                                span)
        if d == "let":
            return S.LetStmt(str(c[0]), src.tok(c[0]), self.expr(c[1]), span)
        if d == "repeat":
            head, body = c
            return S.RepeatStmt(self.expr(_kids(head)[0]), self.block(body), span)
        if d == "proc":
            head, body = c
            name, *params = _kids(head)
            return S.ProcStmt(str(name), src.tok(name),
                              tuple(str(p) for p in params if p is not None),
                              self.block(body), span)  # fmt: skip
        if d == "call":
            name, *args = c
            return S.CallStmt(str(name), src.tok(name),
                              tuple(self.expr(a) for a in args if a is not None), span)  # fmt: skip
        raise TypeError(f"unexpected statement node {d}")  # pragma: no cover


def parse_partial(text: str, file: str = "<script>"
                  ) -> tuple[S.Script | None, list[Diagnostic]]:  # fmt: skip
    """Parse a script, recovering from syntax errors: (script, syntax errors sorted by
    position). With errors, the script holds the statements that did parse
    (``partial=True``), or is None when recovery failed."""
    src = _Source(text, file)
    try:
        tree = _lark().parse(text, start="script")
    except UnexpectedInput as e:
        return _recover(text, src, e)
    try:
        return _Builder(src).script(tree, text), []
    except RecursionError:
        return None, [error("an expression is nested too deeply", None)]


def parse(text: str, file: str = "<script>") -> S.Script:
    """Parse a whole script. Raises ``CosmosSyntaxError`` listing every syntax error."""
    script, diags = parse_partial(text, file)
    if diags or script is None:
        raise CosmosSyntaxError(diags)
    return script
