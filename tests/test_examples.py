"""End-to-end: every script in examples/ runs on every built-in arm with the outcome it should
have.

Each (example, arm) pair runs once (module-scoped fixture) at the script's own rates through
the same Session ``cosmos run --robot NAME`` uses. A script that must fail says so in a
comment, ``# expect: fault KIND``; one that cannot run on an arm says why, ``# not on
NAME: the reason`` (the pair is then skipped with that reason). A known shortfall of one
check on one arm is written ``# xfail on NAME (CHECK): the reason`` with CHECK one of
``end``, ``bounce``, ``settle``, ``drift``: that check is then a strict xfail for the pair
(it fails the suite once fixed, so the line gets removed). The checks specific to one
example (the paper's Figure 5 figures, the slide, the square) run on the default arm;
Figure 5's run on every arm.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from cosmos_lang.language.compiler import Compiler
from cosmos_lang.running.session import ExecResult, Session, SessionOptions
from cosmos_lang.running.summary import RunSummary, summarize
from runtime import robots
from runtime.instructions import Kind, Phase, Program

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.cos"))
OZ_N = 0.27801385
INCH_M = 0.0254
EXPECT = re.compile(r"^\s*#\s*expect:\s*fault\s+(\w+)", re.MULTILINE)
NOT_ON = re.compile(r"^\s*#\s*not on\s+([\w.-]+)\s*:\s*(.+)$", re.MULTILINE)
XFAIL_ON = re.compile(r"^\s*#\s*xfail on\s+([\w.-]+)\s*\((\w+)\)\s*:\s*(.+)$", re.MULTILINE)
CHECKS = ("end", "bounce", "settle", "drift")
ARMS = robots.names()
PAIRS = [(p, arm) for arm in ARMS for p in EXAMPLES]


def not_on(text: str) -> dict[str, str]:
    """The arms a script says it cannot run on (``# not on NAME: why``), with the reason."""
    return {m.group(1): m.group(2).strip() for m in NOT_ON.finditer(text)}


def xfail_on(text: str) -> dict[tuple[str, str], str]:
    """(arm, check) → why, from ``# xfail on NAME (CHECK): why`` lines."""
    return {(m.group(1), m.group(2)): m.group(3).strip() for m in XFAIL_ON.finditer(text)}


def known_shortfall(request: pytest.FixtureRequest, run: Run, check: str) -> None:
    """A strict xfail when the example documents this check failing on this arm."""
    why = xfail_on(run.path.read_text(encoding="utf-8")).get((run.robot, check))
    if why is not None:
        request.applymarker(pytest.mark.xfail(reason=f"{run.robot}: {why}", strict=True))


@dataclass
class Run:
    path: Path
    robot: str
    program: Program
    session: Session
    result: ExecResult
    summary: RunSummary
    expect_fault: str | None

    def rows(self, start_s: float, end_s: float) -> dict[str, np.ndarray]:
        tr = self.session.trace
        t = tr["t"]
        sel = (t >= start_s - 1e-9) & (t < end_s - 1e-9)
        return {c: tr[c][sel] for c in ("t", "x", "y", "z", "fx", "fy", "fz", "phase")}


_RUNS: dict[tuple[str, str], Run] = {}


def run_example(path: Path, robot: str = robots.DEFAULT_ROBOT) -> Run:
    """Compile and run one example on one arm (once per session: cached)."""
    key = (path.name, robot)
    if key not in _RUNS:
        text = path.read_text(encoding="utf-8")
        why = not_on(text).get(robot)
        if why is not None:
            pytest.skip(f"{path.name} on {robot}: {why}")
        compiler = Compiler(str(path), robot=robot)
        compiler.compile(text)
        program = compiler.program()
        session = Session(SessionOptions(max_time_s=30.0, robot=robot), file=str(path))
        result = session.execute(program, handle_sigint=False)
        m = EXPECT.search(text)
        _RUNS[key] = Run(path, robot, program, session, result, summarize(session, result),
                         m.group(1) if m else None)
    return _RUNS[key]


@pytest.fixture(scope="module", params=PAIRS, ids=[f"{p.name}-{a}" for p, a in PAIRS])
def run(request: pytest.FixtureRequest) -> Run:
    path, robot = request.param
    return run_example(path, robot)


def by_name(name: str, robot: str = robots.DEFAULT_ROBOT) -> Run:
    path = ROOT / "examples" / name
    if not path.exists():
        pytest.skip(f"{name} is not in examples/")
    return run_example(path, robot)


def test_there_are_examples() -> None:
    names = {p.name for p in EXAMPLES}
    assert {"figure5.cos", "figure6.cos"} <= names
    assert len(names) >= 8


def test_not_on_names_a_real_arm_and_says_why() -> None:
    for p in EXAMPLES:
        for arm, why in not_on(p.read_text(encoding="utf-8")).items():
            assert arm in ARMS, f"{p.name}: '# not on {arm}' names no built-in arm"
            assert len(why.split()) >= 3, f"{p.name}: say why it cannot run on {arm}"
        for (arm, check), why in xfail_on(p.read_text(encoding="utf-8")).items():
            assert arm in ARMS and check in CHECKS, f"{p.name}: xfail on {arm} ({check})"
            assert len(why.split()) >= 3, f"{p.name}: say why {check} fails on {arm}"
    assert not_on("# not on ur5: the table is out of reach\n") == {
        "ur5": "the table is out of reach"}
    assert xfail_on("# xfail on panda (bounce): one bounce at impact\n") == {
        ("panda", "bounce"): "one bounce at impact"}


def test_runs_on_the_arm_it_was_given(run: Run) -> None:
    assert run.session.robot.name == run.robot
    assert run.session.simulation.trace.robot == run.robot


def test_ends_as_expected(request: pytest.FixtureRequest, run: Run) -> None:
    known_shortfall(request, run, "end")
    if run.expect_fault is None:
        assert run.result.fault is None, str(run.result.fault)
        # every instruction ran to its end
        assert len(run.result.statements) == len(run.program.instructions)
    else:
        f = run.result.fault
        assert f is not None, "the script should have failed"
        assert f.kind == run.expect_fault
        assert f.source is not None and f.source.line > 0
        # the fault names the statement that failed, and the arm is at rest afterwards
        assert f.source.text.strip() in run.path.read_text()
        qd = np.asarray(run.session.simulation.plant.qd)
        assert float(np.abs(qd).max()) < 0.05


def test_contact_made_and_no_bounce(request: pytest.FixtureRequest, run: Run) -> None:
    known_shortfall(request, run, "bounce")
    has_contact = any(i.kind is Kind.APPROACH for i in run.program.instructions)
    if run.expect_fault == "no_contact":
        assert not run.summary.contact
        return
    if has_contact:
        assert run.summary.contact
        assert run.summary.bounces == 0
        approach = next(s for s in run.result.statements if s.kind is Kind.APPROACH)
        assert approach.ended == "contact"


def test_force_settles_near_each_setpoint(request: pytest.FixtureRequest, run: Run) -> None:
    known_shortfall(request, run, "settle")
    for st in run.summary.steps:
        if st.kind == "search" or "until moved" in st.text:
            continue  # it ends when the contact gives way (a drop, a depth): off its force
        # 'settled' (a force without a duration) ends within the decoder's 10 % band
        frac = 0.1 if st.ended == "settled" else 0.05
        tol = max(frac * abs(st.setpoint_N), 1.0 * OZ_N)
        assert abs(st.final_N - st.setpoint_N) < tol, (st.line, st.final_N, st.setpoint_N)
        assert st.steady_state_error_N < tol


def test_position_axes_stay_put_while_pressing(request: pytest.FixtureRequest,
                                               run: Run) -> None:
    known_shortfall(request, run, "drift")
    for st in run.summary.steps:
        if st.drift_m is not None:  # a hold: the position-controlled axes must not move
            assert st.drift_m < 0.5e-3, (st.line, st.drift_m)


@pytest.mark.parametrize("robot", ARMS)
def test_figure5_meets_the_paper(robot: str) -> None:
    r = by_name("figure5.cos", robot)
    steps = [s for s in r.summary.steps if s.kind == "force"]
    assert [round(s.setpoint_N / OZ_N) for s in steps] == [-20, -40, -20]
    for s in steps[1:]:  # the two real steps (-20 → -40 → -20): the paper's 18 ms, 2.4 oz
        assert s.rise_time_s is not None and s.rise_time_s < 0.018
        assert s.steady_state_error_N < 2.4 * OZ_N
    assert r.session.simulation.config.servo_rate_hz == 200.0


def test_figure6_uses_the_wrist_sensor() -> None:
    r = by_name("figure6.cos")
    assert r.session.simulation.config.plant.sensor.value == "wrist"
    setpoints = [round(s.setpoint_N / OZ_N) for s in r.summary.steps if s.kind == "force"]
    assert setpoints[:4] == [-20, -40, -20, -40]  # a square wave


def test_slide_moves_two_inches_while_pressing() -> None:
    r = by_name("slide.cos")
    move = next(s for s in r.result.statements
                if s.kind is Kind.MOVE and "x" in s.source.text and s.ended == "reached")
    rows = r.rows(move.start_s, move.end_s)
    assert np.all(rows["phase"] == 2)  # force control the whole way
    dx = rows["x"][-1] - rows["x"][0]
    assert abs(dx - 2 * INCH_M) < 1.5e-3
    assert float(np.max(rows["fz"])) < -10 * OZ_N  # never lost the table
    assert float(np.ptp(rows["y"])) < 1e-3


def test_square_traces_a_square_in_contact() -> None:
    r = by_name("square.cos")
    moves = [s for s in r.result.statements if s.kind is Kind.MOVE
             and s.phase is Phase.FORCE]
    assert len(moves) == 4
    start = r.rows(moves[0].start_s, moves[0].start_s + 0.01)
    end = r.rows(moves[-1].end_s - 0.01, moves[-1].end_s)
    # back where it started, within the moves' 1 mm reach tolerance (plus friction)
    assert abs(end["x"][-1] - start["x"][0]) < 2e-3
    assert abs(end["y"][-1] - start["y"][0]) < 2e-3
    all_rows = r.rows(moves[0].start_s, moves[-1].end_s)
    assert float(np.max(all_rows["fz"])) < -12 * OZ_N


def test_tilted_force_frame_presses_along_its_axis() -> None:
    r = by_name("tilted.cos")
    tilted = next(s for s in r.summary.steps if s.axis.startswith("("))
    u = np.array([float(v) for v in tilted.axis.strip("()").split(",")])
    assert float(np.degrees(np.arccos(u[2]))) == pytest.approx(20.0, abs=1.0)
    assert tilted.setpoint_N == pytest.approx(-30 * OZ_N)  # as the script wrote it
    assert abs(tilted.final_N - tilted.setpoint_N) < 0.05 * abs(tilted.setpoint_N)


def test_nocontact_fails_cleanly() -> None:
    r = by_name("nocontact.cos")
    assert r.result.fault is not None and r.result.fault.kind == "no_contact"
    assert "20.0 mm" in r.result.fault.message


def _scene_truth(r: Run) -> tuple[object, np.ndarray]:
    """The run's scene (ground truth, scene frame) and where the plant placed it."""
    plant = r.session.simulation.plant
    return plant.scene, np.asarray(plant.scene_origin_m)


def test_insert_reaches_depth_in_the_hole() -> None:
    r = by_name("insert.cos")
    scene, origin = _scene_truth(r)
    hole = scene.holes[0]  # type: ignore[attr-defined]
    top = origin + np.asarray(hole.top_centre_m)
    tr = r.session.trace
    deepest = int(np.argmin(tr["z"]))
    assert top[2] - tr["z"][deepest] > 0.015  # 15 mm into the hole ...
    xy = np.array([tr["x"][deepest], tr["y"][deepest]])
    assert float(np.linalg.norm(xy - top[:2])) < 0.5 * hole.diameter_m  # ... inside it
    assert tr["z"][-1] > top[2]  # and out again
    search = next(s for s in r.result.statements if s.kind is Kind.SEARCH)
    assert search.ended == "until"


def test_contour_follows_the_cylinder_with_its_normal() -> None:
    r = by_name("contour.cos")
    scene, origin = _scene_truth(r)
    move = next(s for s in r.result.statements if s.source.text.startswith("move x"))
    tr = r.session.trace
    t = tr["t"]
    sel = (t >= move.start_s) & (t < move.end_s)
    radius = scene.value("radius")  # type: ignore[attr-defined]
    tip = np.column_stack([tr["x"], tr["y"], tr["z"]])[sel] - origin
    centre = tip + np.array([0.0, 0.0, 0.005])  # the finger's round tip: 5 mm sphere
    angle = np.degrees(np.arctan2(centre[:, 0], centre[:, 2] + radius))
    assert angle[-1] - angle[0] > 85.0
    zf = np.column_stack([tr["zf_x"], tr["zf_y"], tr["zf_z"]])[sel]
    truth = np.array([scene.surface_normal(tuple(p)) for p in centre])  # type: ignore[attr-defined]
    off = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", zf, truth), -1.0, 1.0)))
    assert float(np.median(off)) < 5.0
    f = np.column_stack([tr["fx"], tr["fy"], tr["fz"]])[sel]
    normal_N = -np.einsum("ij,ij->i", f, zf)
    assert float(np.min(normal_N)) > 5.0  # never lost the surface


def test_slope_presses_along_its_normal() -> None:
    r = by_name("slope.cos")
    scene, _ = _scene_truth(r)
    n = np.asarray(scene.surface_normal((0.0, 0.0, 0.0)))  # type: ignore[attr-defined]
    hold = [s for s in r.result.statements if s.source.text.startswith("force z")][-1]
    tr = r.session.trace
    t = tr["t"]
    sel = (t >= hold.end_s - 0.2) & (t < hold.end_s)
    f = np.column_stack([tr["fx"], tr["fy"], tr["fz"]])[sel].mean(axis=0)
    assert float(-f @ n) == pytest.approx(10.0, abs=0.5)
    zf = np.array([tr["zf_x"][sel][-1], tr["zf_y"][sel][-1], tr["zf_z"][sel][-1]])
    assert float(np.degrees(np.arccos(min(1.0, float(zf @ n))))) < 1.0


def test_align_lies_the_face_flat() -> None:
    r = by_name("align.cos")
    scene, _ = _scene_truth(r)
    n = np.asarray(scene.surface_normal((0.0, 0.0, 0.0)))  # type: ignore[attr-defined]
    from runtime.model import RobotModel

    plant = r.session.simulation.plant
    model = RobotModel(plant.description, tool=plant.sensor.tool)
    hold = [s for s in r.result.statements if s.source.text.startswith("force z")][-1]
    tr = r.session.trace
    k = int(np.searchsorted(tr["t"], hold.end_s)) - 1
    q = np.array([tr[f"q{i + 1}"][k] for i in range(len(plant.q))])
    _, R = model.pose(q)  # the face's axis at the end of the press
    tilt = float(np.degrees(np.arccos(min(1.0, float(-np.asarray(R)[:, 2] @ n)))))
    assert tilt < 1.0  # from 5 degrees
