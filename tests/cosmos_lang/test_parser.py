from __future__ import annotations

import pytest

from cosmos_lang import syntax as S  # noqa: N812
from cosmos_lang.errors import CosmosSyntaxError
from cosmos_lang.parser import parse


def test_statements_and_spans() -> None:
    text = "sensor finger; rates servo 200Hz dynamics 100Hz\ncontact z at -4in/s with damping\n"
    script = parse(text, "a.cos")
    assert [type(s) for s in script.statements] == [S.SensorStmt, S.RatesStmt, S.ContactStmt]
    rates = script.statements[1]
    assert rates.span.line == 1 and rates.span.column == 16
    contact = script.statements[2]
    assert isinstance(contact, S.ContactStmt)
    assert contact.damping and contact.damping_time is None
    assert isinstance(contact.velocity, S.Neg)
    assert contact.velocity.operand == S.QuantityLit(4.0, "in/s", contact.velocity.operand.span)


def test_comments_blank_lines_and_blocks() -> None:
    text = "# c\n\nproc p(a, b) {\n  force z a for b  # trailing\n}\nrepeat 2 { p(1N, 1s) }\n"
    script = parse(text)
    proc, rep = script.statements
    assert isinstance(proc, S.ProcStmt) and proc.params == ("a", "b")
    assert isinstance(rep, S.RepeatStmt) and isinstance(rep.body[0], S.CallStmt)


def test_expression_precedence() -> None:
    (st,) = parse("force z -2*f + 1oz").statements
    assert isinstance(st, S.ForceStmt)
    e = st.value
    assert isinstance(e, S.BinOp) and e.op == "+"
    assert isinstance(e.left, S.BinOp) and e.left.op == "*"


def test_unit_after_vector_can_be_in() -> None:
    (st,) = parse("move to (1, 2, 3) in in 2s").statements
    assert isinstance(st, S.MoveToStmt) and st.unit == "in"
    assert st.pace is not None and st.pace.kind == "in"


def test_several_syntax_errors_reported_together() -> None:
    with pytest.raises(CosmosSyntaxError) as info:
        parse("move x 1in\nfrce z 1N\nwait\ncontact z wth damping\n", "e.cos")
    diags = info.value.diagnostics
    assert [d.span.line for d in diags if d.span] == [2, 3, 4]
    assert "unknown statement 'frce'" in diags[0].message
    assert diags[0].hint == "did you mean 'force'?"
    assert diags[2].hint == "did you mean 'with'?"


def test_error_words_are_for_users() -> None:
    with pytest.raises(CosmosSyntaxError) as info:
        parse("move to (1, 2, 3)")
    msg = info.value.diagnostics[0].message
    assert "a unit such as in, mm, m" in msg
    assert "UNIT" not in msg and "Expected one of" not in msg


def test_caret_under_the_span() -> None:
    with pytest.raises(CosmosSyntaxError) as info:
        parse("force w 2oz", "f.cos")
    text = str(info.value)
    assert text.splitlines()[0].startswith("f.cos:1:7: error: expected an axis")
    assert text.splitlines()[1:3] == ["    force w 2oz", "          ^"]
