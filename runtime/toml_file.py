"""Reading a user's TOML description file (an arm's, a scene's): one place for the
parse and its errors, raised as the caller's error class naming the file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from runtime.errors import CosmosError


def read_toml(path: Path, error: type[CosmosError]) -> dict[str, Any]:
    """The file's table; ``error(f"{path}: …")`` when it is not TOML or cannot be read."""
    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: not valid TOML ({e})") from None
    except OSError as e:
        raise error(f"{path}: cannot be read ({e.strerror})") from None
