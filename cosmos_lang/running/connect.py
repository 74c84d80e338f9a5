"""What ``--connect franka://HOST`` refuses of a script, located (``cosmos run`` and
``cosmos check``: the check refuses first what the run would).

Over a driver the arm is the driver's (``robot`` must name it) and the servo rate is the
robot's, 1000 Hz: a script's ``rates`` line with another servo rate, or a dynamics rate
that does not divide 1000 Hz, is an error at that line (``--servo-rate 1000`` or
``--dynamics-rate`` override the script's, as they do in simulation). The options'
own mismatches are usage errors (``usage_problems``).
"""

from __future__ import annotations

from collections.abc import Sequence

from cosmos_lang.language import syntax
from cosmos_lang.language.errors import Diagnostic, error
from cosmos_lang.language.parser import parse_partial
from runtime.drivers.connect import (
    SERVO_RATE_HZ,
    RobotAddress,
    dynamics_problem,
    robot_problem,
    servo_rate_problem,
)
from runtime.instructions import Setup
from runtime.rates import default_dynamics_rate

CONNECT_KNOBS = frozenset({"servo_rate", "dynamics_rate", "sensor", "robot", "k_sensor",
                           "k_env"})
"""The run's knobs (``runtime.knobs``) that mean something on a real arm (the declared
sensor and table, the rates, the arm); every other one is the simulator's."""
CONNECT_INJECTIONS = frozenset({"sensor-freeze", "sensor-spike", "sensor-bias", "stall"})
"""The injections that make sense on a real arm (between its readings and the servo, or
a late tick); a lost torque or a latency would be a real arm's real fault."""


def usage_problems(address: RobotAddress, *, robot: str | None,
                   servo_rate_hz: float | None, dynamics_rate_hz: float | None,
                   knobs: Sequence[str] = (), flags: Sequence[str] = (),
                   injections: Sequence[str] = ()) -> list[str]:
    """What the options themselves ask that cannot run over ``address`` (usage errors):
    ``knobs`` the knob names given, ``flags`` other options given (``--video``...),
    ``injections`` the ``--inject`` kinds."""
    out = []
    if robot is not None and (p := robot_problem(robot, address)):
        out.append(f"--robot {robot}: {p}")
    if servo_rate_hz is not None and (p := servo_rate_problem(servo_rate_hz, address)):
        out.append(f"--servo-rate {servo_rate_hz:g}: {p}")
    if dynamics_rate_hz is not None and (p := dynamics_problem(dynamics_rate_hz)):
        out.append(f"--dynamics-rate {dynamics_rate_hz:g}: {p}")
    for k in knobs:
        if k not in CONNECT_KNOBS:
            out.append(f"--{k.replace('_', '-')} is the simulator's: not with --connect")
    out.extend(f"{f} is the simulator's: not with --connect" for f in flags)
    out.extend(f"--inject {k}: not on a real arm (only "
               f"{', '.join(sorted(CONNECT_INJECTIONS))})"
               for k in injections if k not in CONNECT_INJECTIONS)
    return out


def script_problems(text: str, file: str, setup: Setup, address: RobotAddress, *,
                    servo_rate_hz: float | None = None,
                    dynamics_rate_hz: float | None = None) -> list[Diagnostic]:
    """The script's statements that cannot run over ``address``, located: its ``robot``
    line, its ``rates`` line (unless ``--servo-rate``/``--dynamics-rate`` override
    them). ``setup``: the compiled script's."""
    script, _ = parse_partial(text, file)
    stmts = () if script is None else script.statements
    robot_stmt = next((s for s in stmts if isinstance(s, syntax.RobotStmt)), None)
    rates_stmt = next((s for s in stmts if isinstance(s, syntax.RatesStmt)), None)
    out = []
    for st in stmts:  # the simulator's world: a real arm touches what is really there
        if isinstance(st, syntax.SceneStmt | syntax.ToolStmt) and (
                setup.scene != "table" or setup.tool != "round"):
            what = "scene" if isinstance(st, syntax.SceneStmt) else "tool"
            out.append(error(f"over {address} the {what} is the real one: a simulated "
                             f"{what} cannot be used", st.span,
                             hint="delete the line to run on the real arm"))
    if robot_stmt is not None and (p := robot_problem(setup.robot, address)):
        out.append(error(p, robot_stmt.name_span,
                         hint=f"delete the line to run on the {address.robot}"))
    if rates_stmt is not None:
        if servo_rate_hz is None and setup.servo_rate_hz is not None and (
                p := servo_rate_problem(setup.servo_rate_hz, address)):
            out.append(error(p, rates_stmt.span, hint=f"--servo-rate {SERVO_RATE_HZ:g} "
                             "overrides the script's rates"))
        if dynamics_rate_hz is None and setup.dynamics_rate_hz is not None and (
                p := dynamics_problem(setup.dynamics_rate_hz)):
            out.append(error(p, rates_stmt.span, hint="--dynamics-rate overrides it"))
    return out


def dynamics_rate(setup: Setup, option_hz: float | None) -> float:
    """The dynamics rate a run over a driver will have."""
    if option_hz is not None:
        return option_hz
    if setup.dynamics_rate_hz is not None:
        return setup.dynamics_rate_hz
    return default_dynamics_rate(SERVO_RATE_HZ)
