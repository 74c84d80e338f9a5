from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cosmos_lang.language import units as U  # noqa: N812
from cosmos_lang.language.check import check
from cosmos_lang.language.compiler import (
    CONTACT_THRESHOLD_N,
    CONTACT_TRAVEL_M,
    DAMPING_TIME_S,
    DEFAULT_APPROACH_M_S,
    PRELOAD_N,
    SETTLE_TIMEOUT_S,
    Compiler,
    compile_file,
    compile_source,
)
from cosmos_lang.language.errors import CompileError, CosmosSyntaxError, LanguageError, Severity
from cosmos_lang.language.parser import parse
from runtime.errors import CosmosError
from runtime.instructions import (
    Approach,
    AxisMode,
    Hold,
    Kind,
    MoveAbsolute,
    MoveJoints,
    MoveRelative,
    Phase,
    Quantity,
    Sensor,
)
from runtime.robots import PUMA560

ROOT = Path(__file__).resolve().parents[3]
P, F, FR = AxisMode.POSITION, AxisMode.FORCE, AxisMode.FREE


def test_figure5_structure() -> None:
    prog = compile_file(ROOT / "examples" / "figure5.cos")
    kinds = [i.kind for i in prog.instructions]
    assert kinds == [Kind.APPROACH, Kind.IMPACT, Kind.FORCE, Kind.FORCE, Kind.FORCE, Kind.MOVE]
    assert prog.setup.sensor is Sensor.FINGER
    assert (prog.setup.servo_rate_hz, prog.setup.dynamics_rate_hz) == (200.0, 100.0)
    assert prog.force_unit == ("oz", U.OZ_N) and prog.length_unit == ("in", U.IN_M)
    approach, impact, f1, f2, f3, lift = prog.instructions
    assert approach.phase is Phase.FREE and approach.spec.modes == (P,) * 6
    assert isinstance(approach.motion, Approach)
    assert approach.motion.velocity_m_s == pytest.approx((0, 0, -4 * 0.0254))
    guard = approach.termination.contact
    assert guard is not None and guard.direction == (0.0, 0.0, -1.0)
    assert guard.threshold_N == CONTACT_THRESHOLD_N and guard.travel_m == CONTACT_TRAVEL_M
    assert impact.phase is Phase.IMPACT and impact.spec.modes[2] is F
    assert impact.force_desired == (0.0,) * 6
    assert impact.termination.duration_s == pytest.approx(0.10)
    for ins, oz in ((f1, -20), (f2, -40), (f3, -20)):
        assert ins.phase is Phase.FORCE
        assert ins.force_desired[2] == pytest.approx(oz * U.OZ_N)
        assert ins.termination.duration_s == pytest.approx(0.5)
        assert ins.source.line in (5, 6, 7)
    assert lift.spec.modes == (P,) * 6 and lift.phase is Phase.FREE
    assert isinstance(lift.motion, MoveRelative)
    assert lift.motion.delta == pytest.approx((0, 0, 0.0254, 0, 0, 0))
    assert lift.termination.on_reached


def test_force_is_a_mode_slide_presses_while_moving() -> None:
    prog = compile_file(ROOT / "examples" / "slide.cos")
    press, slide = prog.instructions[2], prog.instructions[3]
    assert press.termination.on_settled and not press.termination.timeout_is_fault
    assert press.termination.timeout_s == SETTLE_TIMEOUT_S
    assert slide.kind is Kind.MOVE and slide.spec.modes[2] is F and slide.spec.modes[0] is P
    assert slide.force_desired[2] == pytest.approx(-20 * U.OZ_N)
    assert isinstance(slide.motion, MoveRelative)
    assert slide.motion.speed_m_s == pytest.approx(0.0254)
    assert slide.phase is Phase.FORCE


def test_task_frame_rotates_moves_into_base() -> None:
    prog = compile_file(ROOT / "examples" / "diagonal.cos")
    move = prog.instructions[3]
    assert isinstance(move.motion, MoveRelative)
    d = 0.0254 / math.sqrt(2)
    assert move.motion.delta[:3] == pytest.approx((d, d, 0))
    Ot = move.spec.Omega_tilde
    assert np.allclose(Ot[:3, :3], np.diag([0, 0, 1]))
    last = prog.instructions[4]
    assert last.kind is Kind.MOVE and isinstance(last.motion, Hold)
    assert last.spec.modes == (P,) * 6


def test_force_desired_is_base_frame() -> None:
    prog = compile_source("frame force rotate x 90deg\ncontact y at 1in/s\nforce y 2N for 1s")
    # task y = base z after a +90° turn about x: F_d_base = S_fᵀ f
    assert prog.instructions[-1].force_desired[:3] == pytest.approx((0, 0, 2.0))
    assert prog.instructions[0].motion == Approach((0.0, 0.0, 0.0254))


def test_steps_expand_procedures_and_loops() -> None:
    prog = compile_file(ROOT / "examples" / "steps.cos")
    forces = [i.force_desired[2] / U.OZ_N for i in prog.instructions if i.kind is Kind.FORCE]
    assert forces == pytest.approx([-20, -40] * 3)
    # each force points at its call in the script; the body line is kept in ``via``
    calls = [(i.source.line, i.source.text, i.source.via) for i in prog.instructions
             if i.kind is Kind.FORCE]  # fmt: skip
    assert calls == [
        (8, "step(press, 0.2s)", "proc step, line 4: force z f for t"),
        (9, "step(2*press, 0.2s)", "proc step, line 4: force z f for t"),
    ] * 3
    assert prog.instructions[2].source.column == 3


def test_contact_defaults_and_preload_mode() -> None:
    c = Compiler()
    (approach,) = c.compile("contact z")
    assert isinstance(approach.motion, Approach)
    assert approach.motion.velocity_m_s[2] == pytest.approx(DEFAULT_APPROACH_M_S)
    (wait,) = c.compile("wait 1s")
    assert wait.kind is Kind.WAIT and wait.spec.modes[2] is F
    assert wait.force_desired[2] == pytest.approx(-PRELOAD_N)
    (_, impact) = c.compile("contact z with damping")
    assert impact.termination.duration_s == DAMPING_TIME_S


def test_moves_home_joints_free() -> None:
    home_deg = ", ".join(f"{math.degrees(q):.12g}" for q in PUMA560.home_rad)
    prog = compile_source(
        f"move to (0.5, 0, 0.3) m orient (180, 0, 0) deg\nmove joints ({home_deg}) deg"
        "\nhome\ncontact z\nfree x y for 1s\nmove"
    )
    to, joints, home, _, free, move = prog.instructions
    assert isinstance(to.motion, MoveAbsolute)
    assert to.motion.orientation_rpy_rad == pytest.approx((math.pi, 0, 0))
    assert isinstance(joints.motion, MoveJoints) and joints.kind is Kind.MOVE_JOINTS
    assert joints.motion.q_rad == pytest.approx(PUMA560.home_rad)
    assert home.kind is Kind.HOME and home.motion == MoveJoints(PUMA560.home_rad)
    assert free.spec.modes[:3] == (FR, FR, F) and free.termination.duration_s == 1.0
    assert move.spec.modes == (P,) * 6


def test_until_conditions() -> None:
    prog = compile_source("contact z\nforce z -1N until force z < -30oz or settled timeout 2s")
    t = prog.instructions[-1].termination
    assert t.on_settled and t.timeout_s == 2.0 and t.timeout_is_fault
    (cond,) = t.until
    assert cond.quantity is Quantity.FORCE and cond.op == "<"
    assert cond.direction == (0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    assert cond.value == pytest.approx(-30 * U.OZ_N)


def test_incremental_keeps_state_and_failure_changes_nothing() -> None:
    c = Compiler("<repl>")
    c.compile("let press = -20oz")
    c.compile("contact z with damping")
    before = (c.state.copy(), len(c.instructions))
    with pytest.raises(CompileError):
        c.compile("let press = 5N\nforce z 3in")
    assert c.state == before[0] and len(c.instructions) == before[1]
    with pytest.raises(CosmosSyntaxError):
        c.compile("force z")
    (ins,) = c.compile("force z press for 0.1s")
    assert ins.force_desired[2] == pytest.approx(-20 * U.OZ_N)
    (mv,) = c.compile("move x 1in")
    assert mv.spec.modes[2] is F  # the force mode persists across compile() calls
    c.compile("proc lift(d) { move z d }")
    (lift,) = c.compile("lift(2in)")
    assert isinstance(lift.motion, MoveRelative) and lift.motion.delta[2] == pytest.approx(0.0508)
    assert lift.source.text == "lift(2in)" and lift.source.via == "proc lift, line 1: move z d"
    assert len(c.program().instructions) == 5


def test_compile_is_deterministic() -> None:
    text = (ROOT / "examples" / "steps.cos").read_text()
    assert compile_source(text, "s.cos") == compile_source(text, "s.cos")


def test_warning_for_force_without_contact() -> None:
    c = Compiler()
    c.compile("force z -20oz for 0.1s")
    (w,) = c.diagnostics
    assert w.severity is Severity.WARNING and "no contact" in w.message
    diags = check(parse("contact z\nforce z -20oz for 0.1s\nmove z 1in\nforce z -1N"))
    assert [d.span.line for d in diags if d.span] == [4]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("force z 3in", "expected a force (N, oz, lb), got a length"),
        ("move x 2", "expected a length (m, cm, mm, in), got a bare number"),
        ("contact z\nforce z -6lb", "beyond the finger sensor's range"),
        ("limit force 1lb\ncontact z\nforce z -2lb", "over the limit"),
        ("limit speed 1in/s\nmove x 1in at 2in/s", "over the limit"),
        ("speed 2in/s\nlimit speed 1in/s", "default speed is over this limit"),
        ("frame force matrix ((1,0,0),(0,1,0),(0,0,-1))", "not a rotation"),
        ("proc p(a) { wait a }\np()", "'p' expects 1 argument (a), got 0"),
        ("proc p() { p() }", "recursion"),
        ("move x 1in\nrates servo 200Hz", "must come before any motion"),
        ("rates servo 300Hz", "divide the 2000 Hz physics rate"),
        ("rates servo 200Hz dynamics 30Hz", "must divide the 200 Hz servo rate"),
        ("let f = 2oz\nforce z g", "unknown name 'g'"),
        ("gains force kf 2N", "gains are bare numbers"),
        ("gains force kp 2", "'force' gains are kf, kv, ki"),
        ("repeat 2.5 { wait 1s }", "whole number"),
        ("torque z 1N*m", "a torque acts about rx, ry or rz"),
        ("contact rz", "contact is made along x, y or z"),
        ("wait until contact", "needs a direction"),
        ("move rz 1deg at 1in/s", "give a time with 'in'"),
    ],
)
def test_errors(text: str, message: str) -> None:
    with pytest.raises(CompileError) as info:
        compile_source(text, "e.cos")
    assert isinstance(info.value, CosmosError)
    assert any(message in d.message for d in info.value.errors), str(info.value)
    d = info.value.errors[0]
    assert d.span is not None and d.span.file == "e.cos" and d.span.text


def test_several_errors_in_one_file() -> None:
    with pytest.raises(CompileError) as info:
        compile_source("force z 3in\nwait 2oz\nmove x 1in at 1N\n")
    assert [d.span.line for d in info.value.errors if d.span] == [1, 2, 3]


def test_missing_file_is_a_user_error(tmp_path: Path) -> None:
    with pytest.raises(LanguageError, match="no such file"):
        compile_file(tmp_path / "nope.cos")


def test_first_line_and_analyse_leave_state() -> None:
    c = Compiler("<repl>")
    (ins,) = c.compile("wait 1s", first_line=7)
    assert ins.source.line == 7 and ins.source.text == "wait 1s"
    with pytest.raises(CompileError) as info:
        c.compile("force z 3in", first_line=8)
    assert info.value.errors[0].span is not None and info.value.errors[0].span.line == 8
    diags = c.analyse(parse("sensor wrist\nforce z 3in"))
    assert diags[0].message.startswith("'sensor' must come before any motion")
    assert "expected a force" in diags[1].message
    assert len(c.instructions) == 1 and c.setup.sensor is Sensor.FINGER


# --- call sites, joint limits, torque range, errors together (polish of issue 4) -------


def test_nested_calls_point_at_the_outermost_call() -> None:
    text = (
        "proc press(f) {\n  force z f for 0.1s\n}\n"
        "proc twice(f) {\n  press(f)\n  wait 10ms; press(2*f)\n}\n"
        "contact z\n  twice(-1N)\n"
    )
    prog = compile_source(text, "n.cos")
    body = [i.source for i in prog.instructions[1:]]
    assert [(s.line, s.column, s.text) for s in body] == [(9, 3, "twice(-1N)")] * 3
    assert [s.via for s in body] == [
        "proc twice, line 5 → proc press, line 2: force z f for 0.1s",
        "proc twice, line 6: wait 10ms",
        "proc twice, line 6 → proc press, line 2: force z f for 0.1s",
    ]
    assert prog.instructions[0].source.via == ""  # not from a procedure
    from cosmos_lang.language.listing import render_text, to_json

    assert "    via         proc twice, line 6: wait 10ms" in render_text(prog)
    assert to_json(prog)[2]["via"] == "proc twice, line 6: wait 10ms"


def test_a_setup_after_a_call_names_the_call_line() -> None:
    with pytest.raises(CompileError, match=r"first moves at line 3"):
        compile_source("proc w() {\n  wait 1s }\nw()\nsensor wrist\n")


def test_joint_limits_are_checked_at_compile_time() -> None:
    from runtime.robots import PUMA560

    JOINT_LIMITS_DEG = list(zip(PUMA560.lower_deg, PUMA560.upper_deg, strict=True))
    home = [math.degrees(q) for q in PUMA560.home_rad]
    for k, (lo, hi) in enumerate(JOINT_LIMITS_DEG):
        for q, ok in ((lo, True), (hi, True), (lo - 0.5, False), (hi + 0.5, False)):
            angles = list(home)
            angles[k] = q
            text = f"move joints ({', '.join(f'{a:g}' for a in angles)}) deg"
            if ok:
                assert compile_source(text).instructions[0].kind is Kind.MOVE_JOINTS
                continue
            with pytest.raises(CompileError) as info:
                compile_source(text)
            (d,) = info.value.errors
            assert d.message == (f"joint {k + 1} at {q:g} deg is outside its range "
                                 f"{lo:g}..{hi:g} deg")  # fmt: skip
            assert d.span is not None
            assert text[d.span.column - 1 : d.span.end_column - 1] == f"{q:g}"  # the caret
    with pytest.raises(CompileError, match=r"joint 3 at 1 rad .* -3.927..0.7854 rad") as info:
        compile_source("move joints (0, 0.5, 1, 0, 0, 0) rad")
    assert info.value.errors[0].hint == "that is -225..45 deg"


def test_model_takes_its_joint_limits_from_the_robot_description() -> None:
    model = pytest.importorskip("runtime.model")
    assert tuple(model.JOINT_LOWER_RAD) == PUMA560.lower_rad
    assert tuple(model.JOINT_UPPER_RAD) == PUMA560.upper_rad


def test_torque_range_is_the_sensors() -> None:
    from runtime.sensors import sensor_spec

    finger = sensor_spec(Sensor.FINGER).torque_range_Nm
    wrist = sensor_spec(Sensor.WRIST).torque_range_Nm
    ok = compile_source(f"contact z\ntorque rz {0.99 * finger}N*m for 0.1s")
    assert ok.instructions[-1].force_desired[5] == pytest.approx(0.99 * finger)
    with pytest.raises(CompileError, match=r"beyond the finger sensor's torque range") as info:
        compile_source(f"contact z\ntorque rx -{1.01 * finger}N*m for 0.1s")
    assert "sensor wrist" in (info.value.errors[0].hint or "")
    compile_source(f"sensor wrist\ncontact z\ntorque ry {0.99 * wrist}N*m")
    with pytest.raises(CompileError, match=r"wrist sensor's torque range"):
        compile_source(f"sensor wrist\ncontact z\ntorque ry {1.01 * wrist}N*m")


def test_syntax_and_semantic_errors_together_without_cascades() -> None:
    text = (
        "let press = -20 oz\n"        # 1 syntax (spaced unit): 'press' is unresolved
        "contact z with damping\n"
        "force z press for 0.2s\n"    # 3 not reported: only follows from line 1
        "force z 3in\n"               # 4 semantic
        "proc step(f, t {\n"          # 5 syntax: the block is left out
        "  force z f for t\n"
        "}\n"
        "step(press, 0.2s)\n"         # 8 not reported
        "move joints (0, 250, -90, 0, 0, 0) deg\n"  # 9 semantic (joint 2)
        "frce z 1N\n"                 # 10 syntax
        "force z -40lb\n"             # 11 semantic (finger range)
    )  # fmt: skip
    c = Compiler("t.cos")
    before = c.state.copy()
    with pytest.raises(CosmosSyntaxError) as info:
        c.compile(text)
    lines = [d.span.line for d in info.value.diagnostics if d.span]
    assert lines == [1, 4, 5, 9, 10, 11]
    assert all(d.is_error for d in info.value.diagnostics)
    assert "unknown" not in " ".join(d.message for d in info.value.diagnostics[1:4])
    assert c.state == before and c.instructions == []


def test_a_failed_sensor_statement_does_not_cascade_into_range_errors() -> None:
    with pytest.raises(CosmosSyntaxError) as info:
        compile_source("sensor wrist wrist\ncontact z\nforce z -30lb for 1s\n")
    assert [d.span.line for d in info.value.diagnostics if d.span] == [1]


def test_a_failed_let_does_not_cascade_into_unknown_names() -> None:
    with pytest.raises(CompileError) as info:
        compile_source("let f = 2kg\ncontact z\nforce z f for 1s\nwait f\nforce z g\n")
    assert [(d.span.line, d.message.split(" '")[0]) for d in info.value.errors if d.span] == [
        (1, "unknown unit"), (5, "unknown name"),
    ]  # fmt: skip


def test_rebinding_a_name_or_redefining_a_proc_warns() -> None:
    c = Compiler("t.cos")
    c.compile("let a = 1in\nlet a = 2in\nproc p() {\n  wait 1ms\n}\nproc p() {\n  wait 2ms\n}\n"
              "repeat 2 {\n  let b = 1s\n}")
    msgs = [d.message for d in c.diagnostics]
    assert any("'a' is bound again" in m and "(2 in)" in m for m in msgs)
    assert any("procedure 'p' is defined again (line 3 before)" in m for m in msgs)
    assert len(msgs) == 2  # a let inside a block is no rebinding


def test_a_torque_condition_is_listed_in_torque_units() -> None:
    """Issue 9.14: `until torque` is listed in N·m (the script's torque unit beside) and
    the JSON says quantity torque."""
    from cosmos_lang.language.listing import render_text, to_json

    prog = compile_source("contact z at -1in/s\nforce z -2oz for 1ms\n"
                          "torque rz 2oz*in until torque rz > 1oz*in\n")  # fmt: skip
    text = render_text(prog)
    assert "when torque · (0, 0, 0, 0, 0, 1) > 0.00706155 N*m [1 oz*in]" in text
    (cond,) = to_json(prog)[-1]["termination"]["until"]
    assert cond["quantity"] == "torque"


def test_the_listing_gives_the_duration_that_runs() -> None:
    """Issue 9.15: durations run in whole servo ticks; the listing says what runs, with
    the written value beside it (JSON: duration_run_s runs, duration_written_s, ticks), and
    each name has one meaning: every duration_s in the record (the termination's) is the
    written value (issue 18 item 4)."""
    from cosmos_lang.language.listing import render_text, to_json

    prog = compile_source("rates servo 200Hz\nwait 1ms\nwait 12ms\nwait 0.5s\n")
    text = render_text(prog)
    assert "after 0.005 s (1 tick at 200 Hz; written 0.001 s)" in text
    assert "after 0.01 s (2 ticks at 200 Hz; written 0.012 s)" in text
    assert "after 0.5 s (100 ticks at 200 Hz)" in text
    rows = to_json(prog)
    assert [(r["duration_run_s"], r["duration_written_s"], r["duration_ticks"])
            for r in rows] == [(0.005, 0.001, 1), (0.01, 0.012, 2), (0.5, 0.5, 100)]
    assert [r["termination"]["duration_s"] for r in rows] == [0.001, 0.012, 0.5]
    assert all("duration_s" not in r for r in rows)


def test_a_move_until_contact_puts_the_next_free_axes_in_the_force_phase() -> None:
    """D7: the codegen's contact bookkeeping agrees with the checker's: a free axis after a
    guarded move is a compliant one on the surface (the force phase), as after 'contact'."""
    for head in ("contact z\n", "move z -20mm at 0.5in/s until contact\n"):
        prog = compile_source(head + "free x y for 0.5s\n")
        assert prog.instructions[-1].phase is Phase.FORCE, head
    prog = compile_source("move z -20mm at 0.5in/s\nfree x y for 0.5s\n")
    assert prog.instructions[-1].phase is Phase.FREE
