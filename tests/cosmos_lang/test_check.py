"""The checker pass (cosmos_lang/check.py): every diagnostic, before any code is generated."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from cosmos_lang import checked as C  # noqa: N812
from cosmos_lang.check import Checker, CheckState, check
from cosmos_lang.compiler import Compiler
from cosmos_lang.errors import CompileError
from cosmos_lang.parser import parse

ROOT = Path(__file__).resolve().parents[2]


def _imports(path: Path) -> set[str]:
    """The cosmos_lang / runtime modules a file imports, at any depth (lazy ones too)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            if node.module in ("cosmos_lang", "runtime"):
                out |= {f"{node.module}.{a.name}" for a in node.names}
            else:
                out.add(node.module)
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
    return {m for m in out if m.startswith(("cosmos_lang.", "runtime."))}


def test_no_import_circles() -> None:
    """No module reaches itself through imports, lazy imports inside functions included."""
    graph: dict[str, set[str]] = {}
    for pkg in ("cosmos_lang", "runtime"):
        for p in (ROOT / pkg).rglob("*.py"):
            rel = p.relative_to(ROOT).with_suffix("")
            name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
            graph[name] = _imports(p)
    for name in graph:
        graph[name] = {m for m in graph[name] if m in graph and m != name}

    def reach(start: str) -> set[str]:
        seen: set[str] = set()
        todo = list(graph[start])
        while todo:
            m = todo.pop()
            if m not in seen:
                seen.add(m)
                todo += graph[m]
        return seen

    circles = sorted(m for m in graph if m in reach(m))
    assert circles == [], f"modules in an import circle: {circles}"


def test_checker_is_its_own_pass() -> None:
    """The checker produces the checked tree without the code generator."""
    script = parse("let f = -2oz\ncontact z\nforce z f for 1s\nrepeat 2 { move x 1mm }\n", "t.cos")
    state, nodes, diags = Checker("t.cos").run(script, CheckState())
    assert diags == []
    kinds = [type(n) for n in nodes]
    assert kinds == [C.MakeContact, C.SetForce, C.MoveAxis, C.MoveAxis]
    force = nodes[1]
    assert isinstance(force, C.SetForce) and force.value == pytest.approx(-2 * 0.27801385)
    assert state.moved_at == 2 and "f" in state.bindings


def test_check_returns_warnings_and_errors_without_raising() -> None:
    diags = check(parse("force z -1oz\nmove x 1kg\n", "t.cos"))
    assert [d.severity.value for d in diags] == ["error", "warning"]


def test_compile_failure_changes_nothing() -> None:
    c = Compiler("t.cos")
    c.compile("contact z\nlet a = 1in\n")
    before = c.state.copy()
    with pytest.raises(CompileError):
        c.compile("let b = 2in\nforce z 1kg\n")
    assert c.state == before and "b" not in c.state.bindings


@pytest.mark.parametrize("text", [
    "sensor fingr\ncontact z\nforce z -10lb for 1s\n",
    "move x 1in\nsensor wrist\nlimit force 30lb\ncontact z\nforce z -10lb for 1s\n",
    "sensor wrist x\ncontact z\nforce z -10lb for 1s\n",  # a sensor line that does not parse
])  # fmt: skip
def test_a_failed_sensor_statement_is_the_only_error(text: str) -> None:
    """Issue 9.9: after a `sensor` statement that fails (unknown name, after motion, or
    a syntax error), no range check or warning against the default sensor."""
    from cosmos_lang.errors import LanguageError

    with pytest.raises(LanguageError) as info:
        Compiler("t.cos").compile(text)
    diags = info.value.diagnostics
    assert len(diags) == 1 and diags[0].span is not None and diags[0].span.line in (1, 2), diags
    assert diags[0].span.line == 2 or not text.startswith("move")
