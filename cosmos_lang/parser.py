"""Text → typed syntax tree. The only module that imports lark.

``parse(text, file)`` returns a ``syntax.Script`` or raises ``CosmosSyntaxError``
with every syntax error found: when the whole script does not parse, each
statement is re-parsed on its own (split at newlines, ``;`` and braces) so that
several mistakes are reported together.
"""

from __future__ import annotations

import difflib
import re
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from cosmos_lang import syntax as S  # noqa: N812 - short, like the paper's symbols
from cosmos_lang.errors import CosmosSyntaxError, Diagnostic, Span, error
from cosmos_lang.units import UNITS

STATEMENT_WORDS: tuple[str, ...] = (
    "sensor", "rates", "gains", "frame", "limit", "speed", "move", "home", "contact",
    "force", "torque", "free", "wait", "let", "repeat", "proc",
)  # fmt: skip
"""The words a statement can start with (for 'did you mean')."""

_SPACED_UNIT = re.compile(r"(?<![A-Za-z_0-9.])(\d+\.?\d*|\.\d+)\s+([A-Za-z][A-Za-z*/]*)(?=\s*$|\s)")
"""'2 in' (a number, a space, a unit): a common slip, reported as such."""
_QUANTITY_RE = re.compile(r"^((?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)(.*)$")


def _grammar_text() -> str:
    try:
        return (resources.files("cosmos_lang.grammar") / "cosmos.lark").read_text(encoding="utf-8")
    except (ModuleNotFoundError, FileNotFoundError, OSError):
        path = Path(__file__).resolve().parents[1] / "grammar" / "cosmos.lark"
        return path.read_text(encoding="utf-8")


@lru_cache(maxsize=1)
def _lark() -> Lark:
    # cache=True stores the LALR tables in the temp dir, keyed on the grammar and
    # the options: start-up of `cosmos check` stays well under 0.5 s.
    kw: dict[str, Any] = dict(
        parser="lalr",
        lexer="contextual",
        start=["script", "line"],
        propagate_positions=True,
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
    "_NL": "the end of the line",
    "$END": "the end of the script",
}
_EXPR_START = {"QUANTITY", "NUMBER", "NAME", "LPAR", "MINUS", "PLUS", "BAD_QUANTITY"}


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


def _got(token: Token | None, chunk: bool = False) -> str:
    if token is None or token.type == "$END":
        return "the end of the statement" if chunk else "the end of the script"
    if token.type == "_NL":
        return "the end of the line"
    return f"'{token.value}'"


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
        return self.span(t.line or 1, t.column or 1, t.end_line, t.end_column)

    def node(self, tree: Tree) -> Span:
        m = tree.meta
        if getattr(m, "empty", True):
            return self.span(1, 1)
        return self.span(m.line, m.column, m.end_line, m.end_column)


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


def _diagnostic(e: UnexpectedInput, src: _Source, chunk: tuple[int, int] | None = None
                ) -> Diagnostic:  # fmt: skip
    """``chunk``: (line, column) just past the statement re-parsed on its own."""
    if isinstance(e, UnexpectedToken):
        tok: Token = e.token
        expected = _accepted(e)
        line, col = tok.line or len(src.lines), tok.column or 1
        if tok.type == "$END":
            line = chunk[0] if chunk else src.last_line()
            col = chunk[1] if chunk else len(src.line_text(line).rstrip()) + 1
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
            n, u = spaced.group(1), spaced.group(2)
            return error(
                f"write the unit right after the number, without a space: {n}{u}",
                src.span(line, spaced.start(1) + 1, line, spaced.end(2) + 1),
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
        hint = None
        if tok.type in ("NAME", "UNIT", "AXIS"):
            words = ["x", "y", "z", "rx", "ry", "rz"] if "AXIS" in expected else []
            for n in expected:
                d = _describe_terminal(n)
                if n not in _WORDS and d.startswith("'") and d[1:-1].isalpha():
                    words.append(d[1:-1])
            if "RATE" in expected:
                words += ["servo", "dynamics"]
            close = difflib.get_close_matches(str(tok.value), words, n=1)
            hint = f"did you mean '{close[0]}'?" if close else None
        got = _got(tok, chunk is not None)
        return error(f"expected {_expected_words(expected)}, got {got}", span, hint)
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


def _chunks(text: str) -> list[tuple[int, int, str]]:
    """(line, column, text) of each statement-sized piece, split at ; { } and newlines."""
    out: list[tuple[int, int, str]] = []
    for n, raw in enumerate(text.split("\n"), start=1):
        line = raw.split("#", 1)[0]
        start = 0
        for m in re.finditer(r"[;{}]|$", line):
            piece = line[start : m.start()]
            if piece.strip():
                lead = len(piece) - len(piece.lstrip())
                out.append((n, start + lead + 1, piece.strip()))
            start = m.end()
    return out


def _collect_errors(text: str, src: _Source) -> list[Diagnostic]:
    diags: list[Diagnostic] = []
    for line, column, piece in _chunks(text):
        padded = "\n" * (line - 1) + " " * (column - 1) + piece
        try:
            _lark().parse(padded, start="line")
        except UnexpectedInput as e:
            diags.append(_diagnostic(e, src, chunk=(line, column + len(piece))))
    return diags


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
        if d == "neg":
            return S.Neg(self.expr(t.children[0]), src.node(t))
        if d == "pos":
            return self.expr(t.children[0])
        ops = {"add": "+", "sub": "-", "mul": "*", "div": "/"}
        if d in ops:
            left, right = t.children
            return S.BinOp(ops[str(d)], self.expr(left), self.expr(right), src.node(t))
        raise TypeError(f"unexpected expression node {d}")  # pragma: no cover

    def vector(self, t: Tree) -> S.Vector:
        return S.Vector(tuple(self.expr(c) for c in t.children), self.src.node(t))

    def pace(self, t: Tree | None) -> S.Pace | None:
        if t is None:
            return None
        return S.Pace("at" if t.data == "pace_at" else "in", self.expr(t.children[0]),
                      self.src.node(t))  # fmt: skip

    def until(self, t: Tree) -> S.Until:
        *conds, timeout = t.children
        return S.Until(
            tuple(self.cond(c) for c in conds),
            self.expr(timeout.children[0]) if timeout is not None else None,
            self.src.node(t),
        )

    def cond(self, t: Tree) -> S.Cond:
        span = self.src.node(t)
        if t.data == "cond_contact":
            return S.CondContact(span)
        if t.data == "cond_settled":
            return S.CondSettled(span)
        axis, op, value = t.children
        return S.CondCompare(str(t.data)[5:], str(axis), str(op), self.expr(value), span)

    def ending(self, t: Tree | None) -> S.Ending | None:
        if t is None:
            return None
        if t.data == "ending_for":
            return S.For(self.expr(t.children[0]), self.src.node(t))
        return self.until(t.children[0])

    def block(self, t: Tree) -> tuple[S.Stmt, ...]:
        return tuple(self.stmt(c) for c in t.children)

    # statements
    def stmt(self, t: Tree) -> S.Stmt:
        src, d = self.src, t.data
        c: list[Any] = list(t.children)
        span = src.node(t)
        if d == "sensor":
            return S.SensorStmt(str(c[0]), src.tok(c[0]), span)
        if d == "rates":
            return S.RatesStmt(
                tuple((str(i.children[0]), self.expr(i.children[1])) for i in c), span
            )
        if d == "gains":
            items = tuple(
                (str(i.children[0]), src.tok(i.children[0]), self.expr(i.children[1]))
                for i in c[1:]
            )
            return S.GainsStmt(str(c[0]), src.tok(c[0]), items, span)
        if d == "frame":
            spec = c[1]
            rotations: tuple[S.Rotation, ...] = ()
            matrix = None
            if spec.data == "frame_rotations":
                rotations = tuple(
                    S.Rotation(str(r.children[0]), self.expr(r.children[1]), src.node(r))
                    for r in spec.children
                )
            elif spec.data == "frame_matrix":
                a, b, cc = (self.vector(v) for v in spec.children)
                matrix = (a, b, cc)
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
                None if orient is None else self.vector(orient.children[0]),
                None if orient is None else str(orient.children[1]),
                None if orient is None else src.tok(orient.children[1]),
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
                    velocity = self.expr(o.children[0])
                elif o.data == "contact_damping":
                    damping = True
                    if o.children[0] is not None:
                        damping_time = self.expr(o.children[0])
                else:
                    within = self.expr(o.children[0])
            return S.ContactStmt(str(c[0]), velocity, damping, damping_time, within, span)
        if d in ("force", "torque"):
            return S.ForceStmt(str(d), str(c[0]), src.tok(c[0]), self.expr(c[1]),
                               self.ending(c[2]), span)  # fmt: skip
        if d == "free":
            return S.FreeStmt(tuple(str(a) for a in c[:-1]), self.ending(c[-1]), span)
        if d == "wait_time":
            return S.WaitStmt(self.expr(c[0]), None, span)
        if d == "wait_until":
            return S.WaitStmt(None, self.until(c[0]), span)
        if d == "let":
            return S.LetStmt(str(c[0]), src.tok(c[0]), self.expr(c[1]), span)
        if d == "repeat":
            head, body = c
            return S.RepeatStmt(self.expr(head.children[0]), self.block(body), span)
        if d == "proc":
            head, body = c
            name, *params = head.children
            return S.ProcStmt(str(name), src.tok(name),
                              tuple(str(p) for p in params if p is not None),
                              self.block(body), span)  # fmt: skip
        if d == "call":
            name, *args = c
            return S.CallStmt(str(name), src.tok(name),
                              tuple(self.expr(a) for a in args if a is not None), span)  # fmt: skip
        raise TypeError(f"unexpected statement node {d}")  # pragma: no cover


def parse(text: str, file: str = "<script>") -> S.Script:
    """Parse a whole script. Raises ``CosmosSyntaxError`` listing every syntax error."""
    src = _Source(text, file)
    try:
        tree = _lark().parse(text, start="script")
    except UnexpectedInput as e:
        diags = _collect_errors(text, src) or [_diagnostic(e, src)]
        raise CosmosSyntaxError(diags) from None
    builder = _Builder(src)
    stmts: list[Any] = list(tree.children)
    try:
        return S.Script(tuple(builder.stmt(c) for c in stmts), file, text)
    except RecursionError:
        raise CosmosSyntaxError([error("an expression is nested too deeply", None)]) from None
