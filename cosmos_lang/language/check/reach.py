"""Straight-line moves the run would refuse before the arm moves, refused first: out of
the arm's reach, past a joint limit, near a singularity (``runtime.rules.LineRule``, the
rule the decoder asks with the measured joints before each straight-line move).

The checker follows the arm where it knows where it is: at home when the script starts,
after a joint move (``move joints``, ``home``) at its target, after a straight-line move
at that line's end (its joints as the rule's inverse kinematics found them; the run's arm
tracks the line to within millimetres). A contact, a force, a free axis or a move ending
on a condition leaves the arm where the world stops it: from there until the next joint
move the run alone can tell (``CheckState.pose_known``).

The arm's kinematics (Pinocchio) load in a process of their own (``python -m
runtime.line_check``, started on the first line to check and kept for this process: the
REPL's checks), so a script without a line to judge checks as fast as before and the
checker imports no simulator.
"""

from __future__ import annotations

import atexit
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from cosmos_lang.language.check.state import Pass, fail
from cosmos_lang.language.errors import Span
from runtime.rules import LineRule

LINE_RULE = LineRule()
"""The decoder's rule with its default samples and margin (``DecoderSettings.line``)."""
MARK = "cosmos-line: "
"""``runtime.line_check``'s answer prefix."""


class _Kinematics:
    """The ``runtime.line_check`` process, asked one request at a time."""

    def __init__(self) -> None:
        self._proc: subprocess.Popen[str] | None = None
        self._answers: dict[str, dict[str, Any]] = {}

    def ask(self, req: dict[str, Any]) -> dict[str, Any]:
        key = json.dumps(req, sort_keys=True)
        if key in self._answers:
            return self._answers[key]
        try:
            out = self._ask(key)
        except (OSError, ValueError) as e:  # no answer: the run alone will tell
            self.close()
            return {"error": f"the line check failed ({e})"}
        self._answers[key] = out
        return out

    def _ask(self, line: str) -> dict[str, Any]:
        if self._proc is None or self._proc.poll() is not None:
            root = str(Path(__file__).resolve().parents[3])
            env = {**os.environ, "PYTHONPATH": os.pathsep.join(
                p for p in (root, os.environ.get("PYTHONPATH", "")) if p)}
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "runtime.line_check"], stdin=subprocess.PIPE,
                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env)
            atexit.register(self.close)
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._proc.stdin.write(line + "\n")
        self._proc.stdin.flush()
        for answer in self._proc.stdout:
            if answer.startswith(MARK):
                return dict(json.loads(answer[len(MARK):]))
        raise ValueError("the process ended without an answer")

    def close(self) -> None:
        if self._proc is not None:
            if self._proc.stdin is not None:
                self._proc.stdin.close()
            self._proc.wait(timeout=10)
            self._proc = None


KINEMATICS = _Kinematics()


class Lines:
    """The line rule over one pass: where the arm is, each straight-line move checked."""

    def __init__(self, p: Pass) -> None:
        self.p = p

    def _request(self) -> dict[str, Any] | None:
        """The arm and where a move starts (None: unknown): at home when nothing has
        moved (``joints_rad`` None), the pose commanded last."""
        p, s = self.p, self.p.state
        if not s.pose_known or any(p.failed(k) for k in ("robot", "sensor", "tool")):
            return None
        return {"robot": p.robot_override or s.setup.robot, "sensor": p.sensor.value,
                "tool": p.tool,
                "q0": list(p.arm.home_rad if s.joints_rad is None else s.joints_rad),
                "pose": None if s.pose_cmd is None else [list(s.pose_cmd[0]),
                                                         list(s.pose_cmd[1])],
                "samples": LINE_RULE.samples, "sigma_min_m": LINE_RULE.sigma_min_m}

    def relative(self, axis: int, distance: float, span: Span) -> None:
        """``move AXIS DISTANCE`` (axis 0–5: x y z rx ry rz; m or rad)."""
        req = self._request()
        if req is not None:
            delta = [0.0] * 6
            delta[axis] = distance
            self._line({**req, "delta": delta}, span)

    def absolute(self, position_m: tuple[float, float, float],
                 rpy_rad: tuple[float, float, float] | None, span: Span) -> None:
        """``move to (x, y, z) [orientation]``: the orientation kept if none is given."""
        req = self._request()
        if req is not None:
            self._line({**req, "position": list(position_m),
                        "rpy": None if rpy_rad is None else list(rpy_rad)}, span)

    def _line(self, req: dict[str, Any], span: Span) -> None:
        s = self.p.state
        out = KINEMATICS.ask(req)
        if "error" in out:  # the arm did not load: reported where it was set
            s.pose_known = False
            return
        why = out["why"]
        if why is not None:
            s.pose_known = False  # the run stops here: what follows starts elsewhere
            where = "from home" if s.joints_rad is None else "from where the moves before it end"
            raise fail(
                f"{why}, {where}: the run refuses it before the arm moves", span,
                "go around it in shorter moves, or move the joints ('move joints (…) deg') "
                "to a pose where the line stays clear")
        s.joints_rad = tuple(float(v) for v in out["q_end"])
        s.pose_cmd = (tuple(float(v) for v in out["pose"][0]),
                      tuple(float(v) for v in out["pose"][1]))

    def joints(self, q_rad: tuple[float, ...] | None) -> None:
        """A joint move (``move joints``; ``home``: None): the arm ends at ``q_rad``,
        known."""
        s = self.p.state
        s.pose_known = True
        s.joints_rad = None if q_rad is None else tuple(q_rad)
        s.pose_cmd = None

    def lost(self) -> None:
        """A contact, a force, a free axis, a move ending on a condition: where the arm
        stops depends on the world, and only the run can tell."""
        self.p.state.pose_known = False
