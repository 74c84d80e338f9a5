"""The checker pass (cosmos_lang/language/check/): every diagnostic, before any code is
generated."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from cosmos_lang.language import checked as C  # noqa: N812
from cosmos_lang.language import units as U  # noqa: N812
from cosmos_lang.language.check import Checker, CheckState, check
from cosmos_lang.language.compiler import Compiler
from cosmos_lang.language.errors import CompileError
from cosmos_lang.language.parser import parse
from runtime.gains import FORCE_LAWS

ROOT = Path(__file__).resolve().parents[3]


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


def test_the_checker_s_parts_import_only_the_parts_before_them() -> None:
    """docs/architecture.md: state → evaluate → ranges → reach → advice → setup → scene →
    procedures → walk (and ``__init__`` re-exports): a part never reaches a later one, so
    each can be read, and tested, with only what comes before it."""
    order = ("state", "evaluate", "ranges", "reach", "advice", "setup", "scene", "procedures",
             "walk")
    folder = ROOT / "cosmos_lang" / "language" / "check"
    assert {p.stem for p in folder.glob("*.py")} == {*order, "__init__"}
    for k, part in enumerate(order):
        used = {m.rpartition(".")[2] for m in _imports(folder / f"{part}.py")
                if m.startswith("cosmos_lang.language.check.")}  # fmt: skip
        assert used <= set(order[:k]), f"{part} imports {sorted(used - set(order[:k]))}"


def test_the_checker_package_keeps_the_names_it_is_used_by() -> None:
    """The compiler, the tests and the docs import these from cosmos_lang.language.check
    (and the old flat name cosmos_lang.check); the language's defaults are runtime.rules'
    own objects, re-exported, not defined again."""
    import importlib

    import cosmos_lang.language.check as pkg
    from runtime import rules

    assert importlib.import_module("cosmos_lang.check") is pkg
    names = ("check", "Checker", "CheckState", "did_you_mean", "GAINS", "MAX_INSTRUCTIONS",
             "MAX_REPEAT", "STEP_OVERSHOOT", "SENSOR_RANGE_N", "SENSOR_TORQUE_RANGE_NM",
             "TRANSLATION", "ROTATION", "AXIS_INDEX", "PlantChoices")  # fmt: skip
    defaults = ("CONTACT_THRESHOLD_N", "CONTACT_TRAVEL_M", "DAMPING_TIME_S",
                "DEFAULT_APPROACH_M_S", "PRELOAD_N", "SETTLE_TIMEOUT_S", "UNTIL_TIMEOUT_S")
    assert set(pkg.__all__) == set(names) | set(defaults)
    assert all(getattr(pkg, name) is getattr(rules, name) for name in defaults)
    assert pkg.did_you_mean("sensr", ["sensor", "robot"]) == "did you mean 'sensor'?"


def test_a_call_sees_its_arguments_and_the_script_s_names_only() -> None:
    """A procedure's body is walked in a scope of its arguments on top of the script's
    bindings (not the caller's): a parameter shadows a script name of the same name, and
    the script's names after the call are as they were."""
    script = parse("let f = -1oz\nproc press(f) { force z f for 0.1s }\ncontact z\n"
                   "press(-3oz)\nforce z f for 0.1s\n", "t.cos")  # fmt: skip
    state, nodes, diags = Checker("t.cos").run(script, CheckState())
    assert diags == []
    oz = U.UNITS["oz"].to_si
    forces = [n for n in nodes if isinstance(n, C.SetForce)]
    assert [f.value for f in forces] == pytest.approx([-3 * oz, -1 * oz])
    inner = forces[0].ctx.source
    assert (inner.line, inner.via) == (4, "proc press, line 2: force z f for 0.1s")
    assert state.bindings["f"].si == pytest.approx(-oz)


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
    from cosmos_lang.language.errors import LanguageError

    with pytest.raises(LanguageError) as info:
        Compiler("t.cos").compile(text)
    diags = info.value.diagnostics
    assert len(diags) == 1 and diags[0].span is not None and diags[0].span.line in (1, 2), diags
    assert diags[0].span.line == 2 or not text.startswith("move")


def _errors(text: str) -> list:
    from cosmos_lang.language.errors import LanguageError

    try:
        Compiler("t.cos").compile(text)
    except LanguageError as e:
        return [d for d in e.diagnostics if d.is_error]
    return []


def test_a_timed_move_is_checked_against_the_speed_limit() -> None:
    """Issue 9.10: 1 in in 0.1 s under a 1 in/s limit peaks far over it (the run then
    quietly took 1.06 s); the profile's peak speed is checked, at the pace."""
    (d,) = _errors("limit speed 1in/s\nmove x 1in in 0.1s\n")
    assert "over the speed limit" in d.message and (d.span.line, d.span.column) == (2, 12)
    assert "in 1.06s" in (d.hint or "")
    assert _errors("limit speed 1in/s\nmove x 1in in 1.06s\n") == []
    assert _errors("limit speed 1in/s\nmove rz 90deg in 0.1s\n") == []  # no angular limit


def test_a_bad_argument_names_the_call() -> None:
    """Issue 9.11: an out-of-range force passed into a procedure names the call too
    (line and column), beside the sensor hint."""
    text = "proc press(f) {\n  force z f for 1s\n}\ncontact z\nwait 1s; press(-7lb)\n"
    (d,) = _errors(text)
    assert d.span.line == 2 and "finger sensor's range" in d.message
    assert "the call to 'press' at line 5, column 10" in (d.hint or "")
    assert "wrist" in (d.hint or "")


def test_nested_calls_are_named_innermost_first() -> None:
    text = ("proc inner(f) {\n  force z f for 1s\n}\nproc outer(f) {\n  inner(f)\n}\n"
            "contact z\nouter(-7lb)\n")  # fmt: skip
    (d,) = _errors(text)
    assert ("in the call to 'inner' at line 5, column 3, from the call to 'outer' at "
            "line 8, column 1") in (d.hint or "")


def test_a_force_limit_below_the_preload_is_an_error() -> None:
    """Issue 9.12: a `limit force` below the contact's 1 N preload faults at run time;
    the check catches it at the contact."""
    (d,) = _errors("limit force 0.5N\ncontact z\n")
    assert "preload" in d.message and d.span.line == 2
    (d,) = _errors("limit force 0.3N\nmove z -1in until contact\n")
    assert "contact threshold" in d.message
    assert _errors("limit force 1N\ncontact z\n") == []


@pytest.mark.parametrize("text, column", [
    ("frame force rotate rz 45deg\n", 20),
    ("wait until force rx < 1N\n", 18),
    ("wait until torque x < 1N*m\n", 19),
    ("wait until position rz < 1in\n", 21),
])  # fmt: skip
def test_a_rotation_axis_where_a_translation_is_due_points_at_the_axis(
        text: str, column: int) -> None:  # fmt: skip
    """Issue 9.13: the caret is under the axis, not the whole phrase."""
    (d,) = _errors(text)
    assert (d.span.column, d.span.end_column - d.span.column) == (column, len(text.split()[3]))


# --- setup: rates, robot, posture, force law, torque limit ---------------------------


def test_every_documented_servo_rate_checks_as_the_run_time_rules_say() -> None:
    """Issue 9.3: the checker applies runtime.rates' rules; a dynamics rate not given
    follows the servo rate (125 Hz runs at 125/125 Hz), so `rates servo 125Hz` passes."""
    from runtime.rates import default_dynamics_rate, dynamics_rate_problem, servo_rate_choices

    for rate in servo_rate_choices():
        c = Compiler("t.cos")
        c.compile(f"rates servo {rate}Hz\nwait 10ms\n")
        assert c.setup.servo_rate_hz == rate and c.setup.dynamics_rate_hz is None
        assert dynamics_rate_problem(default_dynamics_rate(rate), rate) is None
    (d,) = _errors("rates dynamics 400Hz\n")  # divides 2000 Hz, not the default 500 Hz servo
    assert "500 Hz servo rate" in d.message and d.span.column == 16


def test_a_checked_rate_runs() -> None:
    """What `cosmos check` passes at 125 Hz, the run-time runs (it refused before)."""
    from cosmos_lang.running.session import Session

    session = Session(file="t.cos")
    result = session.execute("rates servo 125Hz\nwait 16ms\n", handle_sigint=False)
    assert result.ok, result.fault
    assert session.simulation.config.dynamics_rate_hz == 125


def test_robot_statement_names_a_builtin_arm() -> None:
    c = Compiler("t.cos")
    c.compile("robot panda\nhome\nmove joints (0, -45, 0, -135, 0, 90, 45) deg\n")
    from runtime import robots

    assert c.setup.robot == "panda"
    assert c.instructions[0].motion.q_rad == robots.get("panda").home_rad
    (d,) = _errors("robot pandas\n")
    assert "unknown robot 'pandas'" in d.message and d.hint == "did you mean 'panda'?"
    assert (d.span.line, d.span.column) == (1, 7)
    (d,) = _errors("move x 1in\nrobot panda\n")
    assert "before any motion" in d.message and d.span.line == 2


def test_move_joints_takes_the_arms_joint_count_and_limits() -> None:
    (d,) = _errors("robot panda\nmove joints (0, 45, -180, 0, -45, 0) deg\n")
    assert "expected 7 numbers" in d.message and "panda has 7 joints" in d.message
    assert "(q1, q2, q3, q4, q5, q6, q7)" in (d.hint or "")
    (d,) = _errors("robot panda\nmove joints (0, 0, 0, 0, 0, 90, 0) deg\n")  # J4 < -4 deg
    assert d.message.startswith("joint 4 at 0 deg is outside its range") and d.span.column == 23
    # the --robot override decides, whatever the script says
    c = Compiler("t.cos", robot="panda")
    with pytest.raises(CompileError, match="expected 7 numbers"):
        c.compile("move joints (0, 45, -180, 0, -45, 0) deg\n")


def test_a_bad_robot_descriptor_is_a_located_error(tmp_path: Path) -> None:
    (tmp_path / "arm.toml").write_text("this is = not [a robot\n", encoding="utf-8")
    script = tmp_path / "t.cos"
    c = Compiler(str(script))
    with pytest.raises(CompileError) as info:
        c.compile("robot arm.toml\nmove joints (0, 1, 2) deg\n")
    (d,) = info.value.diagnostics  # the joint check against an unknown arm is left out
    assert str(tmp_path / "arm.toml") in d.message and (d.span.line, d.span.column) == (1, 7)


def test_posture_sets_the_null_space_posture_of_what_follows() -> None:
    import math

    c = Compiler("t.cos")
    c.compile("robot panda\nwait 1ms\nposture joints (0, -30, 0, -120, 0, 90, 45) deg\nwait 1ms\n")
    first, second = c.instructions
    assert first.posture_rad is None
    assert second.posture_rad == pytest.approx(
        tuple(math.radians(v) for v in (0, -30, 0, -120, 0, 90, 45)))
    assert c.diagnostics == ()
    c = Compiler("t.cos")
    c.compile("posture joints (0, 45, -180, 0, -45, 0) deg\n")  # the PUMA: 6 joints
    (w,) = c.diagnostics
    assert not w.is_error and "no effect" in w.message
    (d,) = _errors("robot panda\nposture joints (0, 1) deg\n")
    assert "expected 7 numbers for the posture" in d.message


def test_gains_force_law_names_a_law() -> None:
    c = Compiler("t.cos")
    c.compile("gains force law paper kf 2\nwait 1ms\n")
    assert c.instructions[0].gains.force_law == "paper" and c.instructions[0].gains.kf == 2
    (d,) = _errors("gains force law integral\n")
    assert f"unknown force law 'integral' (choose {', '.join(FORCE_LAWS)})" in d.message


def test_gains_impact_hold_and_the_compensator_law() -> None:
    c = Compiler("t.cos")
    c.compile("gains impact kv 50 hold 0\ngains force law compensator\nwait 1ms\n")
    g = c.instructions[0].gains
    assert g.impact_hold == 0 and g.kv_impact == 50 and g.force_law == "compensator"
    (d,) = _errors("gains impact hold -1\n")
    assert "zero or positive" in d.message


def test_limit_torque_is_checked_against_torques_and_the_sensor() -> None:
    """Issue 9.7 (compile side): `limit torque M` like `limit force`."""
    c = Compiler("t.cos")
    c.compile("limit torque 10oz*in\ncontact z\ntorque rz 5oz*in for 1s\n")
    assert c.instructions[-1].limits.torque_Nm == pytest.approx(10 * 0.27801385 * 0.0254)
    (d,) = _errors("limit torque 10oz*in\ncontact z\ntorque rz -20oz*in for 1s\n")
    assert "over the limit" in d.message and d.span.line == 3
    c = Compiler("t.cos")
    c.compile("limit torque 50N*m\n")
    (w,) = c.diagnostics
    assert "above the finger sensor's torque range" in w.message
    (d,) = _errors("limit torque 5N\n")
    assert "expected a torque" in d.message


@pytest.mark.parametrize("head", ["robot pandas", "robot panda 7", "move\nrobot panda"])
def test_a_failed_robot_statement_drops_the_joint_checks(head: str) -> None:
    """As for the sensor: no joint count or limit error against the default arm after
    a `robot` line that failed (unknown, not parsed, after motion)."""
    from cosmos_lang.language.errors import LanguageError

    with pytest.raises(LanguageError) as info:
        Compiler("t.cos").compile(head + "\nmove joints (0, -45, 0, -135, 0, 90, 45) deg\n")
    assert len(info.value.diagnostics) == 1, info.value.diagnostics
    assert "robot" in info.value.diagnostics[0].span.text


# --- the stability advisor at the rates line -----------------------------------------


def _warnings(text: str, **kw: object) -> list:
    c = Compiler("t.cos", **kw)  # type: ignore[arg-type]
    c.compile(text)
    return list(c.diagnostics)


def test_a_rate_too_slow_for_force_control_is_a_warning_at_the_rates_line() -> None:
    """Issue 9.2: the advisor's problem for the script's rates, sensor and arm."""
    from runtime import robots
    from runtime.advisor import force_loop_advice
    from runtime.instructions import Sensor

    (w,) = _warnings("sensor wrist\nrates servo 200Hz\ncontact z\nforce z -2N for 1s\n")
    advice = force_loop_advice(200, 100, Sensor.WRIST, robots.get("puma560"))
    assert advice.problem is not None and w.message == advice.problem
    assert not w.is_error and (w.span.line, w.span.column) == (2, 1)
    assert _warnings("sensor finger\nrates servo 200Hz\ncontact z\n") == []  # it serves
    # the --sensor of the run decides
    assert len(_warnings("rates servo 200Hz\ncontact z\n", sensor=Sensor.WRIST)) == 1


def test_the_advice_needs_force_control_and_is_given_once() -> None:
    assert _warnings("rates servo 100Hz\nmove x 1in\nhome\n") == []  # no force: no advice
    c = Compiler("<repl>")
    c.compile("rates servo 100Hz\n")
    c.compile("contact z\n")
    assert len(c.diagnostics) == 1 and c.diagnostics[0].span.line == 1  # at the rates line
    c.compile("force z -2N for 1s\n")
    assert c.diagnostics == ()  # said once


def test_the_advice_at_the_default_rates_points_at_the_first_force_statement() -> None:
    from runtime import robots
    from runtime.advisor import force_loop_advice
    from runtime.instructions import Sensor
    from runtime.rates import DEFAULT_SERVO_RATE_HZ, default_dynamics_rate

    servo = DEFAULT_SERVO_RATE_HZ
    for name in robots.names():
        for sensor in Sensor:
            advice = force_loop_advice(servo, default_dynamics_rate(servo), sensor,
                                       robots.get(name))  # fmt: skip
            got = _warnings(f"robot {name}\nsensor {sensor.value}\nmove x 1mm\ncontact z\n")
            if advice.problem is None:
                assert got == [], (name, sensor)
            else:
                (w,) = got
                assert w.span.line == 4 and w.message.startswith("at the default rates")


def test_a_move_until_contact_makes_contact_along_its_direction() -> None:
    """D7: the docs' guarded move, then a force along it: no "no contact" warning."""
    guarded = "move z -20mm at 0.5in/s until contact\n"
    assert _warnings(guarded + "force z -10N for 1s\n") == []
    # against its direction, or along another axis, it still warns
    (w,) = _warnings("move z 20mm at 0.5in/s until contact\nforce x -10N for 1s\n")
    assert "no contact was made" in w.message
    # moving off the surface ends the contact, as after 'contact'
    (w,) = _warnings(guarded + "move z 1in\nforce z -10N for 1s\n")
    assert "no contact was made" in w.message and w.span.line == 3


@pytest.mark.parametrize("head", ["", "contact z at -3in/s with damping\n"])
def test_a_torque_with_nothing_to_push_back_is_a_warning(head: str) -> None:
    """D4: a point contact carries no moment, and no contact carries nothing: the sensed
    torque stays 0, the statement only turns the tool. Warned at the torque line."""
    (w,) = _warnings(head + "torque rz 3oz*in for 0.2s\n")
    assert not w.is_error and w.span.line == head.count("\n") + 1
    assert "nothing to push back" in w.message
    assert ("point" in w.message) == bool(head)
    assert _warnings(head + "torque rz 0oz*in for 0.2s\n") == []  # zero torque: nothing asked


def test_an_impact_over_the_force_limit_is_a_warning_at_the_contact() -> None:
    """D5: 'limit force' bounds the sensed force, the impact included (the run faults at
    the contact with 'limit force 10N; contact z at -3in/s with damping')."""
    from runtime import robots
    from runtime.advisor import impact_peak_bound_N
    from runtime.instructions import Sensor

    (w,) = _warnings("limit force 10N\ncontact z at -3in/s with damping\nforce z -5N for 0.5s\n")
    assert not w.is_error and w.span.line == 2 and "impact" in w.message
    peak = impact_peak_bound_N(3 * 0.0254, Sensor.FINGER, robots.get("puma560"))
    assert f"{peak:.4g} N" in w.message
    assert _warnings("limit force 10N\ncontact z at -0.5in/s\n") == []  # slow enough
    assert _warnings("contact z at -3in/s with damping\n") == []  # no limit written


def test_soft_explicit_motion_gains_are_a_warning_at_the_gains_line() -> None:
    """D6: soft user gains make a slow position loop: a move may take seconds to settle.
    (The docs' old kp 400, which left the arm ~1 cm short, now reaches within 0.3 mm: a
    settling move's integral is designed on the user's gains, and the outcome says it.)"""
    (w,) = _warnings("gains motion kp 100 kv 20\nmove joints (5, 45, -180, 0, -45, 0) deg\n")
    assert not w.is_error and w.span.line == 1 and "slow position loop" in w.message
    assert _warnings("gains motion kp 400 kv 40\nmove x 1in\n") == []
    assert _warnings("gains motion kp 900 kv 60\nmove x 1in\n") == []  # the docs' example now


def test_a_slide_under_a_firm_press_with_soft_user_gains_is_a_warning_at_the_move() -> None:
    """The docs campaign's C8: with the docs' `gains motion kp 400 kv 43` a 25 mm slide
    under an 82 N press stops 10.3 mm short (not_reached) and the check said nothing: the
    motion advice counted the joints' friction only, not the table's µ · the press. The
    same slide at the 1 N contact preload, or with stiffer gains, gets none."""
    press = ("sensor wrist\ngains motion kp 400 kv 43\ncontact z at -1.5cm/s\n"
             "force z -18.5lb for 0.25s\nmove y -2.5cm at 1.5cm/s\n")
    (w,) = _warnings(press)
    assert not w.is_error and w.span.line == 5
    assert "82.3 N press" in w.message and "not reached" in w.message
    assert _warnings(press.replace("force z -18.5lb for 0.25s\n", "")) == []
    assert _warnings(press.replace("kp 400 kv 43", "kp 2400 kv 98")) == []


def test_undamped_force_gains_are_a_warning_at_the_gains_line() -> None:
    """Campaign seed 2, script 323: `gains force kf 2 kv 30` (the docs' old example) rang
    ±35 N on a press and the check said nothing. Only a script that controls a force."""
    text = "rates servo 500Hz\ngains force kf 2 kv 30\ncontact z\nforce z -20oz for 0.5s\n"
    (w,) = _warnings(text)
    assert not w.is_error and (w.span.line, w.span.column) == (2, 1)
    assert ("not damped" in w.message or "rings" in w.message) and "kv 30" in w.message
    assert _warnings(text.replace("kf 2 kv 30", "kf 20 kv 300")) == []  # the docs' example
    # a k_f that leaves the PUMA's friction more than the 1 N preload (campaign seed 1
    # #198: kf 3, a slide at the preload lost the contact)
    (w,) = _warnings(text.replace("kf 2 kv 30", "kf 3 kv 150"))
    assert "too low" in w.message and "1 N preload" in w.message
    assert _warnings("gains force kf 2 kv 30\nmove x 1in\n") == []  # no force: no word


def test_a_servo_rate_whose_motion_gains_cannot_reach_is_a_warning_at_the_rates_line() -> None:
    """D2: 'rates servo 40Hz; move y 0.5in' faulted not_reached without a warning. The
    warning is runtime.advisor.motion_advice's, derived from the run's own gain rule."""
    from runtime import robots
    from runtime.advisor import motion_advice
    from runtime.instructions import Sensor
    from runtime.rates import servo_rate_choices

    (w,) = _warnings("rates servo 25Hz\nmove y 0.5in\n")
    assert not w.is_error and (w.span.line, w.span.column) == (1, 1)
    assert w.message == motion_advice(25, Sensor.FINGER, robots.get("puma560")).problem
    for rate in servo_rate_choices():  # derived, so it follows the gains rule
        warned = motion_advice(rate, Sensor.FINGER, robots.get("puma560")).problem
        got = _warnings(f"rates servo {rate}Hz\nmove y 0.5in\n")
        assert len(got) == (warned is not None), rate
    # a settling move reaches its 0.05 mm from 80 Hz up; at 50 Hz the PUMA's may not
    assert _warnings("rates servo 80Hz\nmove y 0.5in\n") == []
    assert len(_warnings("rates servo 50Hz\nmove y 0.5in\n")) == 1


def test_a_guarded_move_s_impact_is_checked_against_the_force_limit_too() -> None:
    """D5: 'move … until contact' touches at its speed (the default 0.1 m/s when none)."""
    (w,) = _warnings("limit force 10N\nmove z -20mm at 3in/s until contact\n")
    assert w.span.line == 2 and "impact" in w.message
    assert _warnings("limit force 10N\nmove z -20mm at 0.5in/s until contact\n") == []


def test_a_force_step_that_may_overshoot_the_limit_or_range_is_a_warning() -> None:
    """Campaign seed 1, script 73: the UR5's wrist stepping to −30 lb under `limit force
    177N` read 179 N and faulted force_limit, and the check said nothing."""
    head = "robot ur5\nsensor wrist\nrates servo 250Hz\n"
    (w,) = _warnings(head + "limit force 177N\ncontact z\nforce z -30lb for 0.5s\n")
    assert not w.is_error and w.span.line == 6 and "overshoot past the limit" in w.message
    assert "limit force" in (w.hint or "")
    (r,) = _warnings(head + "contact z\nforce z -30lb for 0.5s\n")  # 40 lb range
    assert "sensor's range" in r.message
    assert _warnings(head + "limit force 177N\ncontact z\nforce z -20lb for 0.5s\n") == []


# --- straight-line moves the run refuses before moving (check/reach.py) -----------------


def test_a_move_through_a_singularity_is_refused_by_check_in_the_runs_words() -> None:
    """``move x 12in`` from the PUMA's home passes near the stretched-elbow singularity:
    the decoder refuses it before the arm moves (``LineRule``), and the checker, asking the
    same rule object from the same joints, refuses it first, in the same words."""
    import numpy as np

    from cosmos_lang.language.check.reach import LINE_RULE
    from runtime import robots
    from runtime.decoder.settings import DecoderSettings
    from runtime.model import RobotModel
    from runtime.sensors import FINGER_TOOL

    assert DecoderSettings().line() == LINE_RULE  # one rule: the decoder's defaults
    (e,) = _errors("move x 12in\n")
    assert (e.span.line, e.span.column) == (1, 1)
    arm = RobotModel(robots.get("puma560"), tool=FINGER_TOOL)  # as the loop builds it
    q0 = np.array(arm.q_home_rad)
    p0, R0 = arm.pose(q0)
    why = LINE_RULE.refusal(arm, q0, p0, R0, p0 + np.array([12 * 0.0254, 0, 0]), R0)
    assert why is not None and why.startswith("the move passes near a singularity")
    assert e.message.startswith(why + ", from home")
    assert _errors("move x 3in\n") == []


def test_the_checker_follows_the_arm_through_moves_and_loses_it_at_a_contact() -> None:
    """Two moves that are each fine from home, but not one after the other; a joint move
    puts the arm back where the checker knows it; a contact leaves it where the world
    stops it (the run alone can tell), so the checker says nothing after one."""
    (e,) = _errors("move x 6in\nmove x 6in\n")
    assert e.span.line == 2 and "from where the moves before it end" in e.message
    assert _errors("move x 6in\nhome\nmove x 6in\n") == []
    (e,) = _errors("move x 6in\nhome\nmove x 12in\n")
    assert e.span.line == 3 and "from home" in e.message
    assert _errors("contact z\nmove x 12in\n") == []
    (e,) = _errors("move to (0.9, 0, 0.4) m\n")
    assert "leaves the arm's reach" in e.message


def test_a_script_without_a_line_to_check_does_not_load_the_kinematics() -> None:
    """The checker's process never loads the arm's model (a process of its own judges the
    lines: runtime.line_check), and Figure 5 (its only move follows a contact) starts none."""
    import subprocess
    import sys

    code = ("import sys; from cosmos_lang.language.compiler import compile_file; "
            "from cosmos_lang.language.check import reach; "
            "compile_file('examples/figure5.cos'); "
            "print('pinocchio' in sys.modules, reach.KINEMATICS._proc is not None)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == "False False"


def test_user_force_gains_whose_damper_overcorrects_are_warned_at_the_gains_line() -> None:
    """Issue 18 item 4.3: this script saturated the actuators at line 5 (FR3, wrist, 500 Hz)
    with no warning from `check`; the warning is at the `gains` line."""
    script = ("robot fr3\nsensor wrist\ngains force kv 600 ki 1096\n"
              "contact z at -13mm/s with damping within 65mm\nforce z -54.5N for 300ms\n")
    diags = check(parse(script, "t.cos"))
    assert [d.span.line for d in diags if "sampled bound" in d.message] == [3]
    ok = check(parse(script.replace("kv 600", "kv 470"), "t.cos"))
    assert not [d for d in ok if "sampled bound" in d.message]
