"""The line rule (``runtime.rules.LineRule``) in a process of its own, for ``cosmos check``:
``python -m runtime.line_check`` reads one JSON request a line on its standard input and
answers each with a line ``cosmos-line: {…}`` on its standard output. Pinocchio loads
here, never in the checker's process (the language loads no simulator).

A request: ``robot`` (a name or a descriptor's path), ``sensor``, ``tool``, the joints the
move starts at ``q0`` (rad), the pose commanded last ``pose`` ([x (3,), R (9,)] or null:
the pose of ``q0``), and the move: ``delta`` (6,: m, rad; relative) or ``position`` (3,)
with ``rpy`` (3, or null: the orientation kept). The answer: ``why`` (the refusal in the
decoder's words, or null), ``q_end`` and ``pose`` at the line's end; or ``error`` (the
arm cannot be loaded: the checker reports that elsewhere).
"""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np

from runtime import robots
from runtime.errors import CosmosError
from runtime.instructions import Sensor
from runtime.model import RobotModel
from runtime.rules import LineRule
from runtime.sensors import tool_spec
from runtime.trajectory import rotvec_to_matrix, rpy_to_matrix

MARK = "cosmos-line: "
"""The answer line's prefix on the standard output."""


def answer(models: dict[tuple[str, str, str], RobotModel], req: dict[str, Any]
           ) -> dict[str, Any]:
    """One request's answer (``models``: the arms loaded so far, kept between requests)."""
    key = (str(req["robot"]), str(req["sensor"]), str(req["tool"]))
    try:
        model = models.get(key)
        if model is None:
            sensor = Sensor(key[1])
            model = models[key] = RobotModel(robots.get(key[0]), tool=tool_spec(sensor, key[2]))
    except (CosmosError, ValueError) as e:
        return {"error": str(e)}
    q0 = np.array(req["q0"], dtype=float)
    if req.get("pose") is None:
        p0, R0 = model.pose(q0)
    else:
        p0, R0 = np.array(req["pose"][0]), np.array(req["pose"][1]).reshape(3, 3)
    if req.get("delta") is not None:
        d = np.array(req["delta"], dtype=float)
        p1, R1 = p0 + d[:3], rotvec_to_matrix(d[3:]) @ R0
    else:
        p1 = np.array(req["position"], dtype=float)
        R1 = R0 if req.get("rpy") is None else rpy_to_matrix(req["rpy"])
    q1 = q0.copy()
    rule = LineRule(samples=int(req["samples"]), sigma_min_m=float(req["sigma_min_m"]))
    why = rule.refusal(model, q0, p0, R0, p1, R1, q_end=q1)
    return {"why": why, "q_end": q1.tolist(),
            "pose": [np.asarray(p1).tolist(), np.asarray(R1).reshape(-1).tolist()]}


def main() -> int:
    models: dict[tuple[str, str, str], RobotModel] = {}
    for line in sys.stdin:
        if line.strip():
            print(MARK + json.dumps(answer(models, json.loads(line))), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
