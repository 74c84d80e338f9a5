"""Where moves end: arm × servo rate × sensor × move → the error when the decoder calls the
move done, the error after a hold, and how long after its trajectory the move took.

Every move starts from the arm's home at rest (``Session.reset``), friction on, through the
Session ``cosmos run`` uses. The moves: issue 18's four (``move x 1in``, ``move y -1in``,
``move z 1in``, ``move to (0.55, -0.10, 0.50) m``), a ½ in move (the campaign's small one)
and two rotations (``move rz 10deg``, ``move rx 5deg``). Each is followed by ``wait 0.3s``
(a hold, a new instruction: what the error does once the move's own instruction has ended).

Columns (true pose: ``Plant.tool_pose``, the tip; the target: the decoder's set-point at the
move's end, which is exactly the trajectory's target):

- ``ended``: the decoder's ending (``reached``) or the fault's kind;
- ``settle ms``: from the trajectory's end to the move's end (ms);
- ``end mm`` / ``end deg``: the true position / rotation error when the move ends;
- ``hold mm`` / ``hold deg``: the same at the end of the 0.3 s hold;
- ``verdict mm``: the decoder's own ``pose_error_m`` (its estimator's) at the end.

Rates: every documented servo rate from 200 Hz up and, below it, those at which
``cosmos check`` does not warn about the position loop (``runtime.advisor.motion_advice``
for the arm, either sensor). ``--rates``, ``--arms``, ``--sensors``, ``--moves`` narrow it.

    python bench/moves.py [--workers 2] [--json out.json]
    python bench/moves.py --arms puma560 --rates 500,200 --sensors finger
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

BUILTIN_ARMS = ("puma560", "panda", "ur5", "fr3")
USER_ARMS = tuple(str(p) for p in sorted((ROOT / "examples" / "robots").glob("*.toml")))
ARMS = BUILTIN_ARMS + USER_ARMS
"""Every built-in arm and every user arm of examples/robots/."""
MOVES = {
    "x+1in": "move x 1in",
    "y-1in": "move y -1in",
    "z+1in": "move z 1in",
    "to": "move to (0.55, -0.10, 0.50) m",
    "y+0.5in": "move y 0.5in",
    "rz+10deg": "move rz 10deg",
    "rx+5deg": "move rx 5deg",
    "to-orient": "",  # an absolute move with orient, from the arm's home (``_to_orient``)
}
HOLD_S = 0.3
TOL_MM, TOL_DEG = 0.1, 0.1


@dataclass
class Case:
    arm: str
    rate: int
    sensor: str
    move: str
    ended: str
    settle_ms: float
    end_mm: float
    end_deg: float
    hold_mm: float
    hold_deg: float
    verdict_mm: float


def _arm_name(arm: str) -> str:
    return Path(arm).stem if arm.endswith(".toml") else arm


def _to_orient(sim: Any) -> str:
    """``move to (p) m orient (r, p, y) deg``: 3 cm from the tool's home, turned 5° about
    base z (the home orientation's yaw + 5°)."""
    import numpy as np

    x, R = sim.model.pose(np.asarray(sim.plant.q))
    x = x + np.array([0.02, -0.03, 0.02])
    R = np.array([[math.cos(0.0873), -math.sin(0.0873), 0.0],
                  [math.sin(0.0873), math.cos(0.0873), 0.0], [0.0, 0.0, 1.0]]) @ R
    # R = Rz(y) Ry(p) Rx(r)
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    roll, yaw = math.atan2(R[2, 1], R[2, 2]), math.atan2(R[1, 0], R[0, 0])
    return (f"move to ({x[0]:.4f}, {x[1]:.4f}, {x[2]:.4f}) m orient "
            f"({math.degrees(roll):.3f}, {math.degrees(pitch):.3f}, {math.degrees(yaw):.3f}) deg")


SLOWEST_UNADVISED_HZ = 40
"""An arm without the advisor's numbers (no ``effective_mass_home_kg``: the checker says
nothing about its rates): below 200 Hz, down to this rate."""


def rates_for(arm: str) -> list[int]:
    """The documented servo rates from 200 Hz up, and below it those the checker's motion
    advice does not warn about for this arm (with either sensor; an arm the advice cannot
    judge: down to ``SLOWEST_UNADVISED_HZ``)."""
    from runtime import robots
    from runtime.advisor import motion_advice
    from runtime.instructions import Sensor
    from runtime.rates import servo_rate_choices

    d = robots.get(arm)
    judged = bool(d.effective_mass_home_kg)
    out = []
    for r in servo_rate_choices():
        if r >= 200 or (judged and all(motion_advice(r, s, d).problem is None
                                       for s in (Sensor.FINGER, Sensor.WRIST))
                         and r >= SLOWEST_UNADVISED_HZ) or (
                not judged and r >= SLOWEST_UNADVISED_HZ):
            out.append(int(r))
    return out


def _errors(sim: Any) -> tuple[float, float]:
    """(mm, deg): the true tip pose against the set-point."""
    import numpy as np

    from runtime.trajectory import matrix_to_rotvec

    x, R = sim.plant.tool_pose()
    sp = sim.setpoint
    e_m = float(np.linalg.norm(np.asarray(sp.x_d) - x))
    e_rad = float(np.linalg.norm(matrix_to_rotvec(np.asarray(sp.R_d) @ R.T)))
    return e_m * 1e3, math.degrees(e_rad)


def run_cell(arm: str, rate: int, sensor: str, moves: list[str],
             friction_factor: float = 1.0) -> list[Case]:
    """Every move of ``moves`` on one arm, rate and sensor (one Session, reset between)."""
    import numpy as np

    from cosmos_lang.running.session import Session, SessionOptions
    from runtime import robots
    from runtime.instructions import Sensor

    s = Session(SessionOptions(robot=arm, servo_rate_hz=rate, sensor=Sensor(sensor),
                               friction_factor=friction_factor))
    out = []
    for name in moves:
        s.reset()
        sim = s.simulation
        traj_end = [0.0]
        at_end: dict[str, tuple[float, float]] = {}

        def on_tick(sim: Any, traj_end: list[float] = traj_end) -> None:
            if np.any(sim.setpoint.v_d):
                traj_end[0] = float(sim.t_s)

        def on_statement(rec: Any, at_end: dict[str, tuple[float, float]] = at_end) -> None:
            if rec.kind.value.startswith("move") and "move" not in at_end:
                at_end["move"] = _errors(s.simulation)

        text = MOVES[name] or _to_orient(sim)
        if name == "to" and arm not in robots.BUILTIN:
            continue  # issue 18's absolute target is the built-in arms' (out of the xArm's reach)
        r = s.execute(f"{text}\nwait {HOLD_S}s", on_statement=on_statement,
                      on_tick=on_tick, handle_sigint=False)
        st = r.statements[0]
        ended = st.ended if r.fault is None or len(r.statements) > 1 else r.fault.kind
        end_mm, end_deg = at_end.get("move", (math.nan, math.nan))
        hold_mm, hold_deg = _errors(sim) if r.fault is None else (math.nan, math.nan)
        out.append(Case(
            arm=_arm_name(arm), rate=rate, sensor=sensor, move=name, ended=ended,
            settle_ms=(st.end_s - traj_end[0]) * 1e3, end_mm=end_mm, end_deg=end_deg,
            hold_mm=hold_mm, hold_deg=hold_deg, verdict_mm=st.pose_error_m * 1e3))
    return out


HYBRID_EXAMPLES = ("square", "slide", "diagonal")
"""Examples whose moves slide while pressing (a force axis and position axes: hybrid)."""


@dataclass
class HybridCase:
    arm: str
    rate: int
    sensor: str
    example: str
    line: int
    ended: str
    end_mm: float
    """The true tip's error on the move's position axes when it ends (mm)."""
    swing_N: float
    """The largest |F − F_d| on the force axis during the move (N)."""
    mean_N: float
    """The mean F − F_d on the force axis during the move (N)."""


def hybrid_cell(arm: str, rate: int, sensor: str, example: str) -> list[HybridCase]:
    """Each hybrid move (position axes with a force axis) of ``examples/EXAMPLE.cos``: where
    it ends on its position axes, and how far the force swings from its set-point during it."""
    import numpy as np

    from cosmos_lang.running.session import Session, SessionOptions
    from runtime.instructions import AxisMode, Sensor

    s = Session(SessionOptions(robot=arm, servo_rate_hz=rate, sensor=Sensor(sensor)))
    sim = s.simulation
    ends: dict[int, tuple[int, float, str]] = {}
    swing: dict[int, list[float]] = {}

    def on_tick(sim: Any) -> None:
        src = sim.current_source
        spec = sim.servo.spec
        if src is None or not spec.has_force_axes or not spec.mask(AxisMode.POSITION)[:3].any():
            return
        u = spec.task_rotation[next(i for i, m in enumerate(spec.modes)
                                    if m.value == "force")]
        swing.setdefault(src.line, []).append(float(u @ sim.F_s - u @ sim.servo.F_d))

    def on_statement(rec: Any) -> None:
        out = rec.outcome
        if out is None or rec.kind.value != "move":
            return
        spec = out.instruction.spec
        if not spec.has_force_axes:
            return
        x, _ = sim.plant.tool_pose()
        e = spec.Omega[:3, :3] @ (np.asarray(sim.setpoint.x_d) - x)
        ends[rec.source.line] = (rec.source.line, float(np.linalg.norm(e)) * 1e3, rec.ended)

    text = (ROOT / "examples" / f"{example}.cos").read_text()
    s.execute(text, on_statement=on_statement, on_tick=on_tick, handle_sigint=False)
    out = []
    for line, (_, end_mm, ended) in sorted(ends.items()):
        f = swing.get(line, [0.0])
        out.append(HybridCase(arm=_arm_name(arm), rate=rate, sensor=sensor, example=example,
                              line=line, ended=ended, end_mm=end_mm,
                              swing_N=max(abs(v) for v in f), mean_N=sum(f) / len(f)))
    return out


def hybrid_table(cases: list[HybridCase]) -> str:
    lines = ["| arm | Hz | sensor | example | line | ended | end mm | swing N | mean N |",
             "|---|---:|---|---|---:|---|---:|---:|---:|"]
    for c in cases:
        lines.append(f"| {c.arm} | {c.rate} | {c.sensor} | {c.example} | {c.line} | {c.ended} "
                     f"| {c.end_mm:.3f} | {c.swing_N:.2f} | {c.mean_N:+.3f} |")
    return "\n".join(lines) + "\n"


def table(cases: list[Case]) -> str:
    lines = ["| arm | Hz | sensor | move | ended | settle ms | end mm | end deg | hold mm "
             "| hold deg | verdict mm |", "|---|---:|---|---|---|---:|---:|---:|---:|---:|---:|"]
    for c in cases:
        bad = (c.ended != "reached" or not c.end_mm <= TOL_MM or not c.end_deg <= TOL_DEG
               or not c.hold_mm <= TOL_MM or not c.hold_deg <= TOL_DEG)
        lines.append(
            f"| {c.arm} | {c.rate} | {c.sensor} | {c.move} | {c.ended} | {c.settle_ms:.0f} "
            f"| {c.end_mm:.3f} | {c.end_deg:.3f} | {c.hold_mm:.3f} | {c.hold_deg:.3f} "
            f"| {c.verdict_mm:.3f} |{' ✗' if bad else ''}")
    return "\n".join(lines) + "\n"


def summary(cases: list[Case]) -> str:
    """Per arm: the worst errors and settle time, and how many cases miss 0.1 mm / 0.1°."""
    out = ["| arm | cases | worst end mm | worst end deg | worst hold mm | worst hold deg "
           "| worst settle ms | median settle ms | over 0.1 mm/0.1° | not reached |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for arm in dict.fromkeys(c.arm for c in cases):
        cs = [c for c in cases if c.arm == arm]
        ok = [c for c in cs if c.ended == "reached"]
        over = sum(1 for c in ok if not (c.end_mm <= TOL_MM and c.end_deg <= TOL_DEG
                                          and c.hold_mm <= TOL_MM and c.hold_deg <= TOL_DEG))
        st = sorted(c.settle_ms for c in ok)

        def worst(f: str, ok: list[Case] = ok) -> float:
            return max((getattr(c, f) for c in ok), default=math.nan)

        out.append(
            f"| {arm} | {len(cs)} | {worst('end_mm'):.3f} | {worst('end_deg'):.3f} "
            f"| {worst('hold_mm'):.3f} | {worst('hold_deg'):.3f} | {worst('settle_ms'):.0f} "
            f"| {st[len(st) // 2] if st else math.nan:.0f} | {over} | {len(cs) - len(ok)} |")
    return "\n".join(out) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--arms", default=",".join(ARMS))
    ap.add_argument("--rates", default="", help="comma-separated Hz (default: rates_for)")
    ap.add_argument("--sensors", default="finger,wrist")
    ap.add_argument("--moves", default=",".join(MOVES))
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--friction-factor", type=float, default=1.0,
                    help="the plant's joint friction × the arm's (the controller is not told)")
    ap.add_argument("--json", default="")
    ap.add_argument("--quiet", action="store_true", help="the summary only")
    ap.add_argument("--hybrid", action="store_true",
                    help="the moves while pressing of " + ", ".join(HYBRID_EXAMPLES)
                    + " instead: where they end, how far the force swings")
    a = ap.parse_args()
    if a.hybrid:
        hjobs = [(arm, int(r), sensor, ex)
                 for arm in (a.arms.split(",") if a.arms != ",".join(ARMS) else BUILTIN_ARMS)
                 for r in (a.rates.split(",") if a.rates else ("500", "200"))
                 for sensor in a.sensors.split(",") for ex in HYBRID_EXAMPLES]
        hcases: list[HybridCase] = []
        with ProcessPoolExecutor(max(1, a.workers)) as ex:
            for res in ex.map(hybrid_cell, *zip(*hjobs, strict=True)):
                hcases += res
        print(hybrid_table(hcases))
        if a.json:
            Path(a.json).write_text(json.dumps([asdict(c) for c in hcases], indent=1))
        return
    arms = [x if x in BUILTIN_ARMS or x.endswith(".toml")
            else str(ROOT / "examples" / "robots" / f"{x}.toml") for x in a.arms.split(",")]
    moves = a.moves.split(",")
    jobs = []
    for arm in arms:
        rates = [int(r) for r in a.rates.split(",")] if a.rates else rates_for(arm)
        for rate in rates:
            for sensor in a.sensors.split(","):
                jobs.append((arm, rate, sensor, moves, a.friction_factor))
    cases: list[Case] = []
    if a.workers > 1:
        with ProcessPoolExecutor(a.workers) as ex:
            for res in ex.map(run_cell, *zip(*jobs, strict=True)):
                cases += res
    else:
        for j in jobs:
            cases += run_cell(*j)
    if not a.quiet:
        print(table(cases))
    print(summary(cases))
    if a.json:
        Path(a.json).write_text(json.dumps([asdict(c) for c in cases], indent=1))


if __name__ == "__main__":
    main()
