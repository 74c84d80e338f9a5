"""Straight-line moves the run would refuse before the arm moves, refused first: out of
the arm's reach, past a joint limit, near a singularity (``runtime.rules.LineRule``, the
rule the decoder asks with the measured joints before each straight-line move).

The checker follows the arm where it knows where it is: at home when the script starts,
after a joint move (``move joints``, ``home``) at its target, after a straight-line move
at that line's end (its joints as the rule's inverse kinematics found them; the run's arm
tracks the line to within millimetres). A contact, a force, a free axis or a move ending
on a condition leaves the arm where the world stops it: from there until the next joint
move the run alone can tell (``CheckState.pose_known``).

The arm's kinematics (Pinocchio, ``runtime.model``) load on the first line to check, so
a script without one, or whose lines all start from where the checker cannot tell,
checks as fast as before; the models stay loaded for the process (the REPL's checks).
No simulator is imported.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from cosmos_lang.language.check.state import Pass, fail
from cosmos_lang.language.errors import Span
from runtime import robots
from runtime.instructions import Sensor
from runtime.rules import LineRule
from runtime.sensors import DEFAULT_TOOL, tool_spec
from runtime.trajectory import rotvec_to_matrix, rpy_to_matrix

if TYPE_CHECKING:
    from runtime.model import RobotModel

LINE_RULE = LineRule()
"""The decoder's rule with its default samples and margin (``DecoderSettings.line``)."""

_MODELS: dict[tuple[str, str, Sensor, str], RobotModel] = {}
"""The arms' kinematics by (arm, its model file, sensor, tool end), loaded once."""


def kinematics(arm: robots.RobotDescription, sensor: Sensor, tool: str = DEFAULT_TOOL
               ) -> RobotModel:
    """The arm's model with the sensor's tool, as the loop builds it (``ServoLoop.model``)."""
    key = (arm.name, str(arm.model_path), sensor, tool)
    model = _MODELS.get(key)
    if model is None:
        from runtime.model import RobotModel

        model = _MODELS[key] = RobotModel(arm, tool=tool_spec(sensor, tool))
    return model


class Lines:
    """The line rule over one pass: where the arm is, each straight-line move checked."""

    def __init__(self, p: Pass) -> None:
        self.p = p

    def _model(self) -> RobotModel:
        return kinematics(self.p.arm, self.p.sensor, self.p.tool)

    def _start(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(q0, p0, R0): the joints a move starts at and the pose commanded last (None:
        unknown). At home when nothing has moved (``joints_rad`` None)."""
        s = self.p.state
        if not s.pose_known or any(self.p.failed(k) for k in ("robot", "sensor", "tool")):
            return None
        q0 = np.array(self.p.arm.home_rad if s.joints_rad is None else s.joints_rad)
        if s.pose_cmd is not None:
            p0, R0 = np.array(s.pose_cmd[0]), np.array(s.pose_cmd[1]).reshape(3, 3)
        else:
            p0, R0 = self._model().pose(q0)
        return q0, p0, R0

    def relative(self, axis: int, distance: float, span: Span) -> None:
        """``move AXIS DISTANCE`` (axis 0–5: x y z rx ry rz; m or rad)."""
        start = self._start()
        if start is None:
            return
        q0, p0, R0 = start
        delta = np.zeros(6)
        delta[axis] = distance
        self._line(q0, p0, R0, p0 + delta[:3], rotvec_to_matrix(delta[3:]) @ R0, span)

    def absolute(self, position_m: tuple[float, float, float],
                 rpy_rad: tuple[float, float, float] | None, span: Span) -> None:
        """``move to (x, y, z) [orientation]``: the orientation kept if none is given."""
        start = self._start()
        if start is None:
            return
        q0, p0, R0 = start
        R1 = R0 if rpy_rad is None else rpy_to_matrix(rpy_rad)
        self._line(q0, p0, R0, np.array(position_m, dtype=float), R1, span)

    def _line(self, q0: np.ndarray, p0: np.ndarray, R0: np.ndarray, p1: np.ndarray,
              R1: np.ndarray, span: Span) -> None:
        s = self.p.state
        q1 = np.array(q0, dtype=float)
        why = LINE_RULE.refusal(self._model(), q0, p0, R0, p1, R1, q_end=q1)
        if why is not None:
            s.pose_known = False  # the run stops here: what follows starts elsewhere
            where = "from home" if s.joints_rad is None else "from where the moves before it end"
            raise fail(
                f"{why}, {where}: the run refuses it before the arm moves", span,
                "go around it in shorter moves, or move the joints ('move joints (…) deg') "
                "to a pose where the line stays clear")
        s.joints_rad = tuple(float(v) for v in q1)
        s.pose_cmd = (tuple(float(v) for v in p1), tuple(float(v) for v in R1.reshape(-1)))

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
