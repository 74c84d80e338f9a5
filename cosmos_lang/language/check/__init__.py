"""The checker: typed syntax tree → checked tree + every diagnostic (errors and warnings).

A pass of its own over ``syntax.Script``: it resolves names, evaluates expressions
to SI, checks units, ranges, limits, the setup and the statements' order, and keeps
the *settings* a script builds up (setup, gains, limits, default speed, posture,
bindings, procedures, which axes touch a surface). What it hands on is the checked
tree (cosmos_lang/language/checked.py): one node per motion-making statement,
``repeat`` unrolled and calls expanded, values in SI. The code generator
(cosmos_lang/language/codegen.py) trusts that tree and checks nothing.

``check(script)`` returns every diagnostic of a script without raising for them.

Its parts, each a module (each imports only those above it):

- ``state``: the settings (``CheckState``), one pass's shared view (``Pass``: the run's
  sensor and arm, the diagnostics so far), how a statement fails;
- ``evaluate``: expressions and units to SI, in the scopes (``Env``), and ``let``;
- ``ranges``: the range rules (sensor ranges, joint limits, impact, preload, speeds,
  timed moves, force and torque values) and ``limit``;
- ``reach``: the straight-line moves the run would refuse before the arm moves (out of
  reach, a joint limit, near a singularity: ``runtime.rules.LineRule``), where the
  checker knows where the arm is;
- ``advice``: the advisor bridge (runtime.advisor's warnings at ``rates`` and ``gains``);
- ``setup``: the settings statements (``sensor``, ``robot``, ``scene``, ``tool``,
  ``rates``, ``posture``, ``gains``, ``speed``);
- ``scene``: the run's scene and tool at the end of a pass (the options over the
  script's, a tool that does not fit, the plant's placement verdict) and whether the
  contact holds a moment (the torque warning);
- ``procedures``: ``proc`` and calls, and where an instruction made in one came from
  (``Source.via``);
- ``walk``: ``Checker``, the dispatch (an exhaustive ``match`` on ``syntax.Stmt``) and
  the checked tree's nodes.

The defaults the language documents are runtime.rules' (the run-time applies the same);
they are re-exported here.
"""

from cosmos_lang.language.check.ranges import SENSOR_RANGE_N, SENSOR_TORQUE_RANGE_NM, STEP_OVERSHOOT
from cosmos_lang.language.check.setup import GAINS
from cosmos_lang.language.check.state import (
    AXIS_INDEX,
    ROTATION,
    TRANSLATION,
    CheckState,
    PlantChoices,
    did_you_mean,
)
from cosmos_lang.language.check.walk import MAX_INSTRUCTIONS, MAX_REPEAT, Checker, check
from runtime.rules import (
    CONTACT_THRESHOLD_N,
    CONTACT_TRAVEL_M,
    DAMPING_TIME_S,
    DEFAULT_APPROACH_M_S,
    PRELOAD_N,
    SETTLE_TIMEOUT_S,
    UNTIL_TIMEOUT_S,
)

__all__ = [
    "AXIS_INDEX",
    "CONTACT_THRESHOLD_N",
    "CONTACT_TRAVEL_M",
    "DAMPING_TIME_S",
    "DEFAULT_APPROACH_M_S",
    "GAINS",
    "MAX_INSTRUCTIONS",
    "MAX_REPEAT",
    "PRELOAD_N",
    "ROTATION",
    "SENSOR_RANGE_N",
    "SENSOR_TORQUE_RANGE_NM",
    "SETTLE_TIMEOUT_S",
    "STEP_OVERSHOOT",
    "TRANSLATION",
    "UNTIL_TIMEOUT_S",
    "CheckState",
    "Checker",
    "PlantChoices",
    "check",
    "did_you_mean",
]
