"""Whether a scene stands clear of an arm at home, as the plant judges it, without loading
a simulator here: the plant's verdict (``runtime.scene_build``, run in a process of its own)
cached under the hash of everything it follows from (the arm's description and model file,
the sensor, the tool, the resolved scene, the plant's and the hole's code, ``VERSION``), as
``runtime.robots.built`` caches a user's arm. A verdict seen before costs a file read
(milliseconds); a new one a process that loads MuJoCo once (about a second).

    refusal(desc, "puma560", "finger", scene, "slope", (("angle", 0.785),), "face")
    # → "scene slope: the face tool touches body 'slope' at home (...)" or None

``cosmos check`` asks it so that it refuses what ``cosmos run`` would (docs/scenes.md);
the default (the table, the round tip) is clear of every built-in arm (tested) and of a
user's arm (its build checks it: runtime/arm_build.py), so it is never asked about that.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from runtime.robots.cache import digest, read_json, write_json
from runtime.robots.description import RobotDescription
from runtime.scenes.description import Scene

VERSION = "1"
"""Part of the cache key: changed whenever what runtime.scene_build answers changes."""
MARK = "cosmos-scene: "
"""The build's answer line on its standard output."""
TIMEOUT_S = 120.0
"""A build that takes longer says nothing (the run will)."""

_ROOT = Path(__file__).resolve().parents[2]
_CODE = (_ROOT / "runtime" / "plant.py", _ROOT / "runtime" / "scenes" / "holeblock.py")
"""The code the verdict follows from beyond the data in the key (the placement and the
clearance test; the hole's pieces)."""
_FILES: dict[tuple[str, int, int], bytes] = {}
"""File contents already read in this process, by (path, mtime, size)."""
_ANSWERS: dict[str, dict[str, Any]] = {}
"""Verdicts already known in this process, by key (the REPL asks at every line)."""


def _bytes(path: Path) -> bytes:
    try:
        st = path.stat()
    except OSError:
        return b""
    k = (str(path), st.st_mtime_ns, st.st_size)
    if k not in _FILES:
        _FILES[k] = path.read_bytes()
    return _FILES[k]


def _key(desc: RobotDescription, sensor: str, scene: Scene, tool: str) -> str:
    return digest(VERSION, repr(desc), _bytes(desc.model_path), sensor, tool, repr(scene),
                  *(_bytes(p) for p in _CODE))


def _build(request: dict[str, Any]) -> dict[str, Any] | None:
    """The verdict of a build in a process of its own (this package's folder first on its
    path: the same code); None if it gave none."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(_ROOT), os.environ.get("PYTHONPATH", "")) if p)}
    try:
        p = subprocess.run([sys.executable, "-m", "runtime.scene_build", json.dumps(request)],
                           capture_output=True, text=True, env=env, check=False,
                           timeout=TIMEOUT_S)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return next((json.loads(line[len(MARK):]) for line in reversed(p.stdout.splitlines())
                 if line.startswith(MARK)), None)


def refusal(desc: RobotDescription, robot: str, sensor: str, scene: Scene, scene_arg: str,
            params: tuple[tuple[str, float], ...], tool: str) -> str | None:
    """The plant's refusal of ``scene`` (resolved from ``scene_arg`` with ``params``, SI)
    for the arm ``desc`` (``robot``: its name or descriptor path, as ``PlantConfig``
    takes it) with ``sensor`` and ``tool``: its ``SceneError``'s message, or None when
    the scene stands clear (or the plant could not say: the run will)."""
    key = _key(desc, sensor, scene, tool)
    answer = _ANSWERS.get(key) or read_json("scenes", key)
    if answer is None:
        answer = _build({"robot": robot, "sensor": sensor, "scene": scene_arg,
                         "params": [list(p) for p in params], "tool": tool})
        if answer is None:
            return None
        if "clear" in answer or "refused" in answer:  # follows from the key alone
            write_json("scenes", key, answer)
    _ANSWERS[key] = answer
    refused = answer.get("refused")
    return refused if isinstance(refused, str) else None


__all__ = ["MARK", "VERSION", "refusal"]
