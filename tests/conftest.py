"""Shared test setup and helpers: offscreen rendering, golden files.

``pytest --update-golden`` rewrites every golden file a test compares against;
without it a mismatch fails with a unified diff. Use the ``golden`` fixture::

    def test_listing(golden):
        golden.check(text, Path("tests/golden/foo.expected"))
"""

from __future__ import annotations

import difflib
import os
from dataclasses import dataclass
from pathlib import Path

import pytest

# Offscreen rendering on a headless machine (EGL), before anything imports mujoco.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

ROOT = Path(__file__).resolve().parents[1]
GOLDEN_DIR = ROOT / "tests" / "golden"


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--update-golden",
        action="store_true",
        default=False,
        help="rewrite the golden files (tests/golden/...) with the current output",
    )


def assert_golden(actual: str, path: Path, update: bool = False) -> None:
    """Compare ``actual`` with the file at ``path``; rewrite it when ``update``."""
    path = Path(path)
    if update:
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.exists() or path.read_text(encoding="utf-8") != actual:
            path.write_text(actual, encoding="utf-8")
        return
    if not path.exists():
        pytest.fail(f"golden file {path} is missing; create it with: pytest --update-golden")
    expected = path.read_text(encoding="utf-8")
    if expected != actual:
        try:
            shown = path.relative_to(ROOT)
        except ValueError:
            shown = path
        diff = "".join(
            difflib.unified_diff(
                expected.splitlines(keepends=True),
                actual.splitlines(keepends=True),
                fromfile=f"{shown} (expected)",
                tofile=f"{shown} (actual)",
            )
        )
        pytest.fail(
            f"output differs from {shown} (pytest --update-golden accepts it):\n{diff}",
            pytrace=False,
        )


@dataclass(frozen=True)
class Golden:
    update: bool

    def check(self, actual: str, path: Path | str) -> None:
        assert_golden(actual, Path(path), self.update)


@pytest.fixture
def golden(request: pytest.FixtureRequest) -> Golden:
    return Golden(bool(request.config.getoption("--update-golden")))
