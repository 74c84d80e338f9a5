"""Golden listings: tests/golden/*.cos and examples/*.cos against .expected / .err files.

Scripts named err_*.cos must fail; their .err file holds the exact messages.
Regenerate with ``pytest --update-golden`` and review the diff.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from cosmos_lang.compiler import Compiler
from cosmos_lang.errors import LanguageError, render_all
from cosmos_lang.listing import render_text

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "tests" / "golden"
CASES = sorted(GOLDEN.glob("*.cos"))
EXAMPLES = sorted((ROOT / "examples").glob("*.cos"))


def _output(path: Path) -> tuple[bool, str]:
    name = path.relative_to(ROOT).as_posix()
    c = Compiler(name)
    try:
        c.compile(path.read_text(encoding="utf-8"))
    except LanguageError as e:
        return False, render_all(e.diagnostics) + "\n"
    warnings = render_all(c.diagnostics) + "\n\n" if c.diagnostics else ""
    return True, warnings + render_text(c.program())


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_golden_case(path: Path, golden) -> None:  # type: ignore[no-untyped-def]
    ok, out = _output(path)
    must_fail = path.stem.startswith("err_")
    assert ok != must_fail, out
    golden.check(out, path.with_suffix(".err" if must_fail else ".expected"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_golden_example(path: Path, golden) -> None:  # type: ignore[no-untyped-def]
    ok, out = _output(path)
    assert ok, out
    golden.check(out, GOLDEN / f"{path.stem}.expected")


def test_examples_are_the_four_scripts() -> None:
    assert {p.stem for p in EXAMPLES} >= {"figure5", "slide", "diagonal", "steps"}
