"""The campaign's second generator, written from docs/language.md and docs/run.md alone.

``generate(seed, n)`` writes seeded, deterministic scripts a user following those two
documents would write: a setting block (`robot`, `sensor`, `rates` at every documented
servo rate, with explicit dynamics rates down to 10 Hz, `gains motion`/`orient`/`force`/
`impact`, force laws, limits, `speed`, `posture` on a redundant arm, force and torque
frames), then a task — free-space moves (`move AXIS`, `move to`, `move joints`, `home`,
`move rz`), contacts (`contact`, a guarded `move … until contact`), force steps
(large unloading steps among them), free axes (often right after a frame rotation),
slides while pressing, waits and `until` conditions, a rare `torque` — with `let`,
`proc` and `repeat`. Scripts pick every built-in arm (puma560, panda, ur5, fr3) and the
user arms of examples/robots (xarm7, ur10, z1, kinova, by descriptor path).

"Sensible" here means what the documents ask of a user: every quantity with its unit,
setup before motion, forces within the sensor's range with the 45 % a step may
overshoot, a contact before a force or a free axis is pressed, the tool kept above the
table in free space (its home tip 10 mm above it), conditions of `force`/`free`/`wait`
that the statement will meet, limits above what the script commands, small moves about
the home pose. The checker's warnings are allowed (the campaign counts them: a fault
``check`` warned about is not a finding).

It knows nothing of ``tests/campaign/generator.py``; ``classify.run_script`` and
``bench/campaign.py --generator docs`` run its scripts as they run the first one's.
"""

from __future__ import annotations

import functools
import math
import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

ROOT = Path(__file__).resolve().parents[2]

DOCUMENTED_SERVO_RATES_HZ: tuple[int, ...] = (
    2000, 1000, 500, 400, 250, 200, 125, 100, 80, 50, 40, 25, 20, 16, 10)
"""docs/language.md, `rates`: the servo rates that divide 2000 Hz."""
SERVO_CHOICES: tuple[int | None, ...] = (*DOCUMENTED_SERVO_RATES_HZ, None)
"""None: no `servo` in the script (the default 500 Hz)."""
SENSORS = ("finger", "wrist")
BUILT_IN_ARMS = ("puma560", "panda", "ur5", "fr3")
USER_ARMS = ("xarm7", "ur10", "z1", "kinova")
"""examples/robots/NAME.toml, a user's own arm described in TOML (docs/robots.md)."""
ARMS = BUILT_IN_ARMS + USER_ARMS
CYCLE = 32
"""Scripts per arm turn: 16 servo choices × 2 sensors."""
FORCE_LAWS = ("pi", "paper", "compensator", "pi_fc")
"""docs/language.md, `gains force law`."""

OZ_N = 0.27801385
LB_N = 4.4482216
IN_M = 0.0254
OZ_IN_NM = OZ_N * IN_M
RANGE_N = {"finger": 5.5 * LB_N, "wrist": 40.0 * LB_N}
"""docs/language.md, `sensor`: the finger's range 5.5 lb, the wrist's 40 lb."""
TORQUE_RANGE_NM = {"finger": 1.223, "wrist": 8.896}
OVERSHOOT = 1.45
"""A force step may overshoot 45 % (docs/language.md, `limit force`)."""
TABLE_GAP_M = 0.010
"""The tool tip starts 10 mm above the table (docs/language.md, `move to`)."""


@dataclass(frozen=True)
class Script:
    """One generated script and what it was generated for (``classify.run_script``'s
    input; ``robot`` is the `robot` line's arm as the run names it: a built-in's name or
    the descriptor's path)."""

    index: int
    seed: int
    text: str
    sensor: str
    servo_hz: int | None
    dynamics_hz: int | None
    robot: str
    features: tuple[str, ...] = ()

    @property
    def lines(self) -> int:
        """Statement lines (no blank or comment lines)."""
        return sum(1 for ln in self.text.splitlines()
                   if ln.strip() and not ln.lstrip().startswith("#"))


# --- the arms -------------------------------------------------------------------------


@dataclass(frozen=True)
class ArmInfo:
    """What a user reads off `cosmos robots` (joints, ranges, home) and off the arm at its
    home pose (where the tool tip is, per sensor, and its roll-pitch-yaw)."""

    key: str
    robot: str
    """The arm as the run names it: a built-in name, or the descriptor's absolute path."""
    n_joints: int
    home_deg: tuple[float, ...]
    lower_deg: tuple[float, ...]
    upper_deg: tuple[float, ...]
    tip_m: dict[str, tuple[float, float, float]]
    rpy_deg: tuple[float, float, float]
    reach_m: float
    """How far a script moves the tip about its home in x and y (small arms less)."""

    @property
    def is_user_arm(self) -> bool:
        return self.key in USER_ARMS


def descriptor(key: str) -> Path:
    return ROOT / "examples" / "robots" / f"{key}.toml"


@functools.cache
def arm_info(key: str) -> ArmInfo:
    from runtime import robots

    name = str(descriptor(key)) if key in USER_ARMS else key
    d = robots.get(name)
    tips = {s: _tip(name, s, d.home_rad) for s in SENSORS}
    R = _rotation(name, "finger", d.home_rad)
    small = key in ("z1", "kinova", "xarm7")
    return ArmInfo(
        key=key, robot=name, n_joints=len(d.home_rad),
        home_deg=tuple(math.degrees(q) for q in d.home_rad),
        lower_deg=tuple(math.degrees(q) for q in d.lower_rad),
        upper_deg=tuple(math.degrees(q) for q in d.upper_rad),
        tip_m={s: (float(p[0]), float(p[1]), float(p[2])) for s, p in tips.items()},
        rpy_deg=_rpy_deg(R), reach_m=0.035 if small else 0.06)


@functools.cache
def _model(name: str, sensor: str) -> Any:
    from runtime import robots
    from runtime.model import RobotModel
    from runtime.sensors import FINGER_TOOL, WRIST_TOOL

    return RobotModel(robots.get(name), FINGER_TOOL if sensor == "finger" else WRIST_TOOL)


def _tip(name: str, sensor: str, q: tuple[float, ...]) -> tuple[float, float, float]:
    import numpy as np

    p, _ = _model(name, sensor).pose(np.asarray(q, dtype=float))
    return float(p[0]), float(p[1]), float(p[2])


def _rotation(name: str, sensor: str, q: tuple[float, ...]) -> list[list[float]]:
    import numpy as np

    _, R = _model(name, sensor).pose(np.asarray(q, dtype=float))
    return [[float(v) for v in row] for row in R]


def _rpy_deg(R: list[list[float]]) -> tuple[float, float, float]:
    """Roll, pitch, yaw about base x, y, z (R = Rz(yaw) Ry(pitch) Rx(roll)), as `move to …
    orient` takes them."""
    pitch = -math.asin(max(-1.0, min(1.0, R[2][0])))
    roll = math.atan2(R[2][1], R[2][2])
    yaw = math.atan2(R[1][0], R[0][0])
    return tuple(round(math.degrees(a), 1) + 0.0 for a in (roll, pitch, yaw))  # type: ignore[return-value]


# --- writing quantities ---------------------------------------------------------------


def _num(v: float, digits: int = 3) -> str:
    """A number as a user writes it: a few significant digits, no trailing zeros."""
    if v == 0:
        return "0"
    mag = math.floor(math.log10(abs(v)))
    r = round(v, max(0, digits - 1 - mag))
    s = f"{r:.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


@dataclass
class Units:
    """The units one script writes its quantities in (a user sticks to a few), and the
    round steps a user writes them in."""

    force: str
    length: str
    time: str

    FORCE_K: ClassVar[dict[str, float]] = {"N": 1.0, "oz": OZ_N, "lb": LB_N}
    FORCE_STEP: ClassVar[dict[str, float]] = {"N": 0.5, "oz": 1.0, "lb": 0.5}
    LENGTH_K: ClassVar[dict[str, float]] = {"in": IN_M, "mm": 0.001, "cm": 0.01, "m": 1.0}
    LENGTH_STEP: ClassVar[dict[str, float]] = {"in": 0.25, "mm": 1.0, "cm": 0.5, "m": 0.005}
    SPEED_UNIT: ClassVar[dict[str, str]] = {"in": "in/s", "mm": "mm/s", "cm": "cm/s",
                                            "m": "m/s"}

    @staticmethod
    def _round(v: float, step: float) -> float:
        r = round(v / step) * step
        return r if r != 0 else math.copysign(step, v)

    def force_value(self, newtons: float) -> float:
        """The force a user writes for about ``newtons`` (round in the script's unit), N."""
        k = self.FORCE_K[self.force]
        return self._round(newtons / k, self.FORCE_STEP[self.force]) * k

    def force_q(self, newtons: float) -> str:
        k = self.FORCE_K[self.force]
        return f"{_num(self._round(newtons / k, self.FORCE_STEP[self.force]), 4)}{self.force}"

    def length_value(self, metres: float) -> float:
        k = self.LENGTH_K[self.length]
        return self._round(metres / k, self.LENGTH_STEP[self.length]) * k

    def length_q(self, metres: float) -> str:
        k = self.LENGTH_K[self.length]
        return f"{_num(self._round(metres / k, self.LENGTH_STEP[self.length]), 4)}{self.length}"

    def speed_value(self, m_s: float) -> float:
        k = self.LENGTH_K[self.length]
        return self._round(m_s / k, self.LENGTH_STEP[self.length]) * k

    def speed_q(self, m_s: float) -> str:
        k = self.LENGTH_K[self.length]
        v = self._round(m_s / k, self.LENGTH_STEP[self.length])
        return f"{_num(v, 4)}{self.SPEED_UNIT[self.length]}"

    def time_q(self, s: float) -> str:
        if self.time == "ms" or (s < 0.1 and self.time != "s"):
            return f"{_num(s * 1000, 3)}ms"
        return f"{_num(s, 3)}s"


# --- the task's state ------------------------------------------------------------------


@dataclass
class State:
    """What the user knows of the arm while writing the script."""

    h_m: float = TABLE_GAP_M
    """The tool tip's height over the table (0: touching it)."""
    dx_m: float = 0.0
    dy_m: float = 0.0
    """The tip's offset from its home position, base frame."""
    contact: bool = False
    """A contact was made and not ended (a `force`/`free` presses against it)."""
    press_N: float = 0.0
    """The current force set-point along the task z (negative: pressing), 0 when none."""
    z_force: bool = False
    free: set[str] = field(default_factory=set)
    frame_z_deg: float = 0.0
    frame_tilted: bool = False
    forces_N: list[float] = field(default_factory=list)
    speeds_m_s: list[float] = field(default_factory=list)
    torques_Nm: list[float] = field(default_factory=list)
    contacts: int = 0


class Writer:
    """Writes one script: ``write()`` returns its text and features."""

    def __init__(self, rng: random.Random, arm: ArmInfo, sensor: str, servo_hz: int | None,
                 index: int, seed: int) -> None:
        self.rng, self.arm, self.sensor, self.servo_hz = rng, arm, sensor, servo_hz
        self.index, self.seed = index, seed
        self.st = State()
        self.body: list[str] = []
        self.features: list[str] = []
        self.procs: dict[str, str] = {}
        self.lets: dict[str, float] = {}
        force_unit = rng.choice(("oz", "oz", "N") if sensor == "finger" else ("lb", "N", "N"))
        self.u = Units(force_unit, rng.choice(("in", "in", "mm", "cm")),
                       rng.choice(("s", "s", "ms")))
        self.dynamics_hz: int | None = None
        self.lo_rate = servo_hz is not None and servo_hz < 100

    # -- helpers --------------------------------------------------------------------

    def feat(self, name: str) -> None:
        if name not in self.features:
            self.features.append(name)

    def emit(self, line: str) -> None:
        self.body.append(line)

    def chance(self, p: float) -> bool:
        return self.rng.random() < p

    def force_range(self) -> tuple[float, float]:
        """Light and firm set-points a user picks for this sensor, N (firm × 1.45 within
        the range)."""
        return (1.5, 13.0) if self.sensor == "finger" else (5.0, 100.0)

    def a_force(self, lo_frac: float = 0.0, hi_frac: float = 1.0) -> float:
        lo, hi = self.force_range()
        a, b = lo + (hi - lo) * lo_frac, lo + (hi - lo) * hi_frac
        return -self.rng.uniform(a, b)

    def duration(self, lo: float = 0.2, hi: float = 1.0) -> str:
        t = self.rng.choice((0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.75, 0.8, 1.0, 1.2))
        return self.u.time_q(min(hi, max(lo, t)))

    def press_to(self, f_N: float) -> None:
        self.st.press_N, self.st.z_force = f_N, True
        self.st.forces_N.append(f_N)

    def speed_of_approach(self) -> float:
        """An approach speed, m/s (the docs' 0.5–4 in/s; mostly the slower ones)."""
        return self.rng.choice((0.25, 0.5, 0.5, 1.0, 1.0, 1.5, 2.0, 3.0)) * IN_M

    # -- setup ----------------------------------------------------------------------

    def setup(self) -> list[str]:
        rng, out = self.rng, []
        arm = self.arm
        if arm.key != "puma560" or self.chance(0.3):
            if arm.is_user_arm:
                path = arm.robot
                out.append(f'robot "{path}"' if self.chance(0.5) else f"robot {path}")
            else:
                out.append(f"robot {arm.key}")
            self.feat("user_arm" if arm.is_user_arm else "robot_line")
        if self.sensor == "wrist" or self.chance(0.4):
            out.append(f"sensor {self.sensor}")
        rates = self.rates()
        if rates:
            out.append(rates)
        rng.shuffle(out)  # setup statements in any order, all before motion
        return out

    def rates(self) -> str | None:
        servo = self.servo_hz
        rng = self.rng
        base = servo if servo is not None else 500
        divisors = [d for d in range(1, base + 1) if base % d == 0 and d >= 10]
        low = [d for d in divisors if d <= 50]
        dyn: int | None = None
        r = rng.random()
        if r < 0.35 and low:
            dyn = rng.choice(low)
            self.feat("dynamics_low")
        elif r < 0.55:
            dyn = rng.choice(divisors)
        self.dynamics_hz = dyn
        if servo is None and dyn is None:
            self.feat("rates_default")
            return None
        if servo is None:
            self.feat("dynamics_alone")
            return f"rates dynamics {dyn}Hz"
        return f"rates servo {servo}Hz" + (f" dynamics {dyn}Hz" if dyn is not None else "")

    def gains(self) -> list[str]:
        rng, out = self.rng, []
        if self.chance(0.25):
            kp = rng.choice((400, 600, 900, 900, 1200, 1600, 2500))
            kv = round(2 * math.sqrt(kp) * rng.uniform(0.8, 1.1))
            out.append(f"gains motion kp {kp} kv {kv}")
            self.feat("gains_motion")
        if self.chance(0.1):
            kp = rng.choice((150, 300, 300, 600))
            out.append(f"gains orient kp {kp} kv {round(2 * math.sqrt(kp))}")
            self.feat("gains_orient")
        if self.chance(0.4):
            out.append(self.force_gains())
        if self.chance(0.15):
            kv = rng.choice((20, 30, 50, 50, 80))
            hold = rng.choice((None, 0, 0.5, 1, 2))
            out.append(f"gains impact kv {kv}" + ("" if hold is None else f" hold {_num(hold)}"))
            self.feat("gains_impact")
        return out

    def force_gains(self) -> str:
        rng = self.rng
        self.feat("gains_force")
        kind = rng.random()
        law = ""
        if rng.random() < 0.35:
            law = f" law {rng.choice(FORCE_LAWS)}"
            self.feat("force_law")
        if kind < 0.15:
            return "gains force" + law + rng.choice((" kf 20 kv 300", " kf 2", " kf 2 kv 30"))
        if kind < 0.2 and law:
            return "gains force" + law
        kf = rng.choice((None, 1, 2, 3, 5, 8, 10, 15, 20, 30))
        kv = rng.choice((None, 60, 100, 150, 200, 300, 470, 600))
        ki = rng.choice((None, 0, 50, 200, 400, 800, 1096, 1500))
        if ki:
            self.feat("gains_force_integral")
        parts = [f"kf {kf}" if kf is not None else "", f"kv {kv}" if kv is not None else "",
                 f"ki {ki}" if ki is not None else ""]
        parts = [p for p in parts if p]
        if not parts:
            parts = [f"kv {rng.choice((200, 470))}", f"ki {rng.choice((400, 1096))}"]
            self.feat("gains_force_integral")
        return "gains force" + law + " " + " ".join(parts)

    def posture(self) -> str | None:
        arm = self.arm
        if arm.n_joints <= 6 or not self.chance(0.3):
            return None
        q = list(arm.home_deg)
        j = self.rng.choice((0, 2, 4, 6))
        q[j] = self._within(j, q[j] + self.rng.choice((-15, -10, 10, 15)))
        self.feat("posture")
        return "posture joints (" + ", ".join(_num(v, 4) for v in q) + ") deg"

    def _within(self, j: int, v: float) -> float:
        lo, hi = self.arm.lower_deg[j] + 2, self.arm.upper_deg[j] - 2
        return max(lo, min(hi, v))

    # -- free space -----------------------------------------------------------------

    def free_space(self, n: int) -> None:
        for _ in range(n):
            pick = self.rng.random()
            if pick < 0.35:
                self.move_axis()
            elif pick < 0.5:
                self.move_to()
            elif pick < 0.65:
                self.move_joints()
            elif pick < 0.75:
                self.emit("home" + (f" in {self.u.time_q(self.rng.choice((1.0, 1.5, 2.0)))}"
                                    if self.chance(0.4) else ""))
                self.feat("home")
                self._at_home()
            elif pick < 0.87:
                self.move_rz()
            else:
                self.emit(f"wait {self.duration(0.1, 0.5)}")

    def _at_home(self) -> None:
        st = self.st
        st.h_m, st.dx_m, st.dy_m = TABLE_GAP_M, 0.0, 0.0
        st.contact, st.z_force, st.press_N = False, False, 0.0
        st.free.clear()

    def _all_position(self) -> None:
        st = self.st
        st.contact, st.z_force, st.press_N = False, False, 0.0
        st.free.clear()

    def move_axis(self) -> None:
        """`move x|y|z D [at V | in T] [until position …]` in free space, the tip kept
        within the arm's reach about home and above the table."""
        rng, st, u = self.rng, self.st, self.u
        axis = rng.choice(("x", "y", "z", "z"))
        if axis == "z":
            if st.h_m > 0.03 and self.chance(0.5):
                d = -rng.uniform(0.3, 0.8) * (st.h_m - 0.005)
            else:
                d = rng.choice((0.5, 1.0, 1.0, 1.5)) * IN_M
        else:
            d = rng.choice((-1, 1)) * rng.choice((0.25, 0.5, 1.0)) * IN_M
            d = self._clip_lateral(axis, d)
            if d == 0:
                return
        d = u.length_value(d)
        text = f"move {axis} {u.length_q(d)}" + self._move_speed(abs(d))
        if axis != "z" and not st.frame_z_deg and self.chance(0.1):
            tip = self.arm.tip_m[self.sensor]
            now = (tip[0] + st.dx_m) if axis == "x" else (tip[1] + st.dy_m)
            stop = now + d / 2
            op = ">" if d > 0 else "<"
            text += f" until position {axis} {op} {_num(stop, 4)}m"
            self.feat("until_position")
            d = d / 2  # where it stops
        self.emit(text)
        self._moved(axis, d)
        # a move in x or y in the rotated frame goes along the rotated axis; here no frame
        # rotation is in force in free space (the writer resets it before)

    def _move_speed(self, dist_m: float) -> str:
        r = self.rng.random()
        if r < 0.3:
            v = self.u.speed_value(self.rng.choice((0.5, 1.0, 2.0)) * IN_M)
            self.st.speeds_m_s.append(v)
            return f" at {self.u.speed_q(v)}"
        if r < 0.5:
            # `in T` at most the speed of `at 2in/s`, the trapezoid's peak included
            t = max(1.0, round(dist_m / (0.5 * IN_M) * 2) / 2)
            self.st.speeds_m_s.append(2 * dist_m / t)
            return f" in {self.u.time_q(t)}"
        return ""

    def _clip_lateral(self, axis: str, d: float) -> float:
        st, reach = self.st, self.arm.reach_m
        now = st.dx_m if axis == "x" else st.dy_m
        if abs(now + d) > reach:
            d = -d if abs(now - d) <= reach else 0.0
        return d

    def _moved(self, axis: str, d: float) -> None:
        st = self.st
        th = math.radians(st.frame_z_deg)
        if axis == "x":
            st.dx_m += d * math.cos(th)
            st.dy_m += d * math.sin(th)
        elif axis == "y":
            st.dx_m -= d * math.sin(th)
            st.dy_m += d * math.cos(th)
        elif axis == "z":
            st.h_m = max(0.0, st.h_m + d)
            if d > 0 and st.contact:
                self._all_position_after_lift()

    def _all_position_after_lift(self) -> None:
        st = self.st
        st.contact, st.z_force, st.press_N = False, False, 0.0

    def move_to(self) -> None:
        rng, st, arm = self.rng, self.st, self.arm
        tip = arm.tip_m[self.sensor]
        dx = rng.uniform(-1, 1) * arm.reach_m * 0.7
        dy = rng.uniform(-1, 1) * arm.reach_m * 0.7
        h = rng.choice((TABLE_GAP_M, 0.015, 0.02, 0.03))
        z = tip[2] - TABLE_GAP_M + h
        text = f"move to ({_num(tip[0] + dx, 4)}, {_num(tip[1] + dy, 4)}, {_num(z, 4)}) m"
        if self.chance(0.5):
            r, p, y = arm.rpy_deg
            y = y + rng.choice((0, 0, 10, -10, 20))
            text += f" orient ({_num(r, 4)}, {_num(p, 4)}, {_num(y, 4)}) deg"
            self.feat("move_to_orient")
        text += self._move_speed(math.hypot(dx - st.dx_m, dy - st.dy_m))
        self.emit(text)
        self.feat("move_to")
        self._all_position()
        st.dx_m, st.dy_m, st.h_m = dx, dy, h

    def move_joints(self) -> None:
        """Home with a few joints turned a little (the base, the last one, small others):
        the tip stays over the table, the tool pointing down."""
        rng, arm = self.rng, self.arm
        for _ in range(6):
            q = list(arm.home_deg)
            for j in rng.sample(range(arm.n_joints), rng.choice((1, 1, 2))):
                q[j] = self._within(j, q[j] + rng.choice((-8, -5, -3, 3, 5, 8)))
            pos = self._pose_of(q)
            if pos is not None:
                break
        else:
            return
        unit = rng.choice(("deg", "deg", "rad"))
        vals = [_num(v, 4) if unit == "deg" else _num(math.radians(v), 4) for v in q]
        if unit == "rad":  # what the check reads back must be within range, as written
            q = [math.degrees(float(v)) for v in vals]
            if any(not (lo <= v <= hi) for v, lo, hi in zip(q, arm.lower_deg, arm.upper_deg,
                                                             strict=True)):
                return
            pos = self._pose_of(q)
            if pos is None:
                return
        text = f"move joints ({', '.join(vals)}) {unit}"
        if self.chance(0.4):
            text += f" in {self.u.time_q(rng.choice((1.0, 1.5, 2.0)))}"
        self.emit(text)
        self.feat("move_joints")
        self._all_position()
        self.st.dx_m, self.st.dy_m, self.st.h_m = pos

    def _pose_of(self, q_deg: list[float]) -> tuple[float, float, float] | None:
        """(dx, dy, h) of the tip at joint angles q, or None when the tool would not point
        down within 10° or the tip would not stay 5–60 mm over the table."""
        name, s = self.arm.robot, self.sensor
        q = tuple(math.radians(v) for v in q_deg)
        p = _tip(name, s, q)
        R = _rotation(name, s, q)
        home = self.arm.tip_m[s]
        h = TABLE_GAP_M + p[2] - home[2]
        down = -R[2][2]  # the tool's z along base −z
        if down < math.cos(math.radians(10)) or not 0.005 <= h <= 0.06:
            return None
        dx, dy = p[0] - home[0], p[1] - home[1]
        if math.hypot(dx, dy) > 1.5 * self.arm.reach_m:
            return None
        return dx, dy, h

    def move_rz(self) -> None:
        a = self.rng.choice((-30, -15, -10, 10, 15, 30, 45))
        text = f"move rz {a}deg"
        if self.chance(0.6):
            text += f" in {self.u.time_q(self.rng.choice((1.0, 1.5, 2.0)))}"
        self.emit(text)
        self.feat("move_rz")

    # -- contact and force ----------------------------------------------------------

    def approach(self) -> None:
        """`contact z …` (or a guarded `move z … until contact`) from where the tip is."""
        rng, st, u = self.rng, self.st, self.u
        if st.frame_tilted:
            self.frame_base()
        if st.h_m > 0.035:  # come down first: a contact travels 50 mm by default
            d = u.length_value(-(st.h_m - rng.choice((0.005, 0.01, 0.015))))
            self.emit(f"move z {u.length_q(d)}" + self._move_speed(abs(d)))
            st.h_m += d
        if self.chance(0.15) and st.h_m < 0.02:
            d = u.length_value(rng.choice((0.75, 1.0)) * IN_M)
            v = rng.choice((None, 0.25, 0.5))
            text = f"move z {u.length_q(-d)}"
            if v is not None:
                text += f" at {u.speed_q(v * IN_M)}"
                st.speeds_m_s.append(u.speed_value(v * IN_M))
            self.emit(text + " until contact")
            self.feat("guarded_move")
            st.contact, st.h_m, st.z_force, st.press_N = True, 0.0, False, 0.0
            st.free.clear()
            st.contacts += 1
            return
        v = u.speed_value(self.speed_of_approach())
        text = "contact z"
        if self.chance(0.75):
            text += f" at {u.speed_q(-v)}"
        else:
            v = 2 * IN_M
        st.speeds_m_s.append(v)
        if self.chance(0.65):
            text += " with damping"
            self.feat("damping")
            if self.chance(0.5):
                text += f" for {u.time_q(rng.choice((0.05, 0.1, 0.1, 0.2)))}"
        if self.chance(0.25) or st.h_m > 0.03:
            text += f" within {u.length_q(max(0.02, st.h_m + rng.choice((0.01, 0.02, 0.03))))}"
        self.emit(text)
        self.feat("contact")
        st.contact, st.h_m, st.z_force, st.press_N = True, 0.0, True, -1.0
        st.free.clear()
        st.contacts += 1

    def ending(self, f_new: float, f_old: float) -> str:
        """How a `force z` step ends: `for T`, nothing (settles or 1 s), `until settled`,
        or an `until force z …` it will meet on the way to its set-point."""
        rng, u = self.rng, self.u
        r = rng.random()
        if r < 0.5:
            return f" for {self.duration()}"
        if r < 0.65:
            return ""
        if r < 0.75:
            return " until settled" + (f" timeout {u.time_q(2.0)}" if self.chance(0.5) else "")
        self.feat("until_force")
        frac = rng.uniform(0.4, 0.7)
        mid = f_old + (f_new - f_old) * frac
        op = "<" if f_new < f_old else ">"
        text = f" until force z {op} {u.force_q(mid)}"
        if self.chance(0.3):
            text += " or settled"
        if self.chance(0.5):
            text += f" timeout {u.time_q(rng.choice((1.0, 2.0, 3.0)))}"
        return text

    def force_step(self, f: float, via_let: str | None = None) -> None:
        old = self.st.press_N if self.st.z_force else -1.0
        if abs(f - old) < 0.3:
            f = old - 1.0 if old > -self.force_range()[1] / 2 else old / 2
        q = via_let or self.u.force_q(f)
        self.emit(f"force z {q}{self.ending(f, old)}")
        self.press_to(self._written(f) if via_let is None else f)

    def _written(self, f: float) -> float:
        """The value a written force stands for (its rounding)."""
        return self.u.force_value(f)

    def press_steps(self) -> None:
        n = self.rng.choice((1, 2, 2, 3, 4))
        for _ in range(n):
            self.force_step(self.a_force())
        self.feat("force_steps")

    def unload(self) -> None:
        """A large unloading step: firm to light, e.g. −45 oz → −4 oz (the finger), −90 N →
        −5 N (the wrist); sometimes back up again."""
        lo, hi = self.force_range()
        firm = -self.rng.uniform(0.75 * hi, hi)
        light = -self.rng.uniform(lo * 0.8, lo * 1.5)
        self.force_step(firm)
        self.force_step(light)
        if self.chance(0.3):
            self.force_step(firm * self.rng.uniform(0.5, 1.0))
        self.feat("unload_step")

    def frame_rotate(self) -> None:
        """`frame force rotate z θ` (in the table's plane), rarely tilted about x or y, or
        the same as a matrix; sometimes the torque frame too."""
        rng, st = self.rng, self.st
        r = rng.random()
        if r < 0.7:
            th = rng.choice((-45, -30, -17, 15, 20, 30, 45, 60, 90))
            self.emit(f"frame force rotate z {th}deg")
            st.frame_z_deg, st.frame_tilted = float(th), False
            self.feat("frame_force_z")
        elif r < 0.85:
            th = rng.choice((30, 45, -60, 90))
            c, s = math.cos(math.radians(th)), math.sin(math.radians(th))
            self.emit(f"frame force matrix (({_num(c, 6)}, {_num(s, 6)}, 0), "
                      f"({_num(-s, 6)}, {_num(c, 6)}, 0), (0, 0, 1))")
            st.frame_z_deg, st.frame_tilted = float(th), False
            self.feat("frame_matrix")
        else:
            th = rng.choice((-20, 20, 30))
            tilt = rng.choice((5, 10, -10))
            self.emit(f"frame force rotate z {th}deg rotate {rng.choice('xy')} {tilt}deg")
            st.frame_z_deg, st.frame_tilted = float(th), True
            self.feat("frame_force_tilt")
        if self.chance(0.25):
            self.emit(f"frame torque rotate z {rng.choice((15, 30, 45))}deg")
            self.feat("frame_torque")

    def frame_base(self) -> None:
        self.emit("frame force base")
        self.st.frame_z_deg, self.st.frame_tilted = 0.0, False

    def free_axes(self) -> None:
        """`free x`, `free y` or `free x y` while pressing, often right after a rotation of
        the force frame."""
        rng, st = self.rng, self.st
        if self.chance(0.65):
            self.frame_rotate()
            self.feat("free_after_frame")
            if st.frame_tilted:
                self.feat("free_tilted")
        if not st.z_force or self.chance(0.4):
            self.force_step(self.a_force(0.0, 0.6))
        axes = rng.choice(("x", "y", "x y", "x y"))
        r = rng.random()
        end = (f" for {self.duration(0.2, 1.0)}" if r < 0.6 else "" if r < 0.8 else
               " until settled" + (f" timeout {self.u.time_q(2.0)}" if self.chance(0.6) else ""))
        self.emit(f"free {axes}{end}")
        st.free.update(axes.split())
        self.feat("free")
        if self.chance(0.5):
            self.force_step(self.a_force())
        if (st.frame_z_deg or st.frame_tilted) and self.chance(0.4):
            self.frame_base()

    def slide(self) -> None:
        """`move x|y D at V` while pressing (the frame's rotation about z carries it)."""
        rng, st = self.rng, self.st
        if st.frame_tilted:
            self.frame_base()
        if not st.z_force or self.chance(0.5):
            self.force_step(self.a_force(0.1, 0.6))
        axis = rng.choice(("x", "y"))
        d = rng.choice((-1, 1)) * rng.choice((0.25, 0.5, 1.0)) * IN_M
        d = self._clip_lateral(axis, d)
        if d == 0:
            return
        d = self.u.length_value(d)
        v = self.u.speed_value(rng.choice((0.25, 0.5, 1.0)) * IN_M)
        st.speeds_m_s.append(v)
        self.emit(f"move {axis} {self.u.length_q(d)} at {self.u.speed_q(v)}")
        st.free.discard(axis)
        self._moved(axis, d)
        self.feat("slide")

    def waits(self) -> None:
        rng, st, u = self.rng, self.st, self.u
        r = rng.random()
        if r < 0.5 or not st.z_force:
            self.emit(f"wait {self.duration(0.1, 0.6)}")
        elif r < 0.7:
            self.emit("wait until settled" + (f" timeout {u.time_q(2.0)}"
                                              if self.chance(0.5) else ""))
            self.feat("wait_until")
        else:
            # a condition the held force already meets (it is pressing harder than half)
            self.emit(f"wait until force z < {u.force_q(st.press_N * 0.5)} "
                      f"timeout {u.time_q(rng.choice((1.0, 2.0)))}")
            self.feat("wait_until")

    def torque(self) -> None:
        """A torque about the tool's axis while pressing (always a warning today)."""
        rng, st = self.rng, self.st
        if not st.z_force:
            self.force_step(self.a_force(0.1, 0.5))
        oz_in = rng.choice((1, 2, 3, 5)) * (1 if self.sensor == "finger" else 10)
        m = oz_in * OZ_IN_NM
        self.emit(f"torque rz {oz_in}oz*in for {self.duration(0.2, 0.5)}")
        st.torques_Nm.append(m)
        self.feat("torque")

    def structure(self) -> None:
        """A `repeat`, a `proc` call, or both, of force steps (with a `let`)."""
        rng, u = self.rng, self.u
        a, b = self.a_force(0.4, 1.0), self.a_force(0.0, 0.3)
        a, b = self._written(a), self._written(b)
        use_let = self.chance(0.6)
        if use_let:
            name = rng.choice(("press", "firm", "f_hi"))
            self.lets[name] = a
            first = name
            second = rng.choice((u.force_q(b), f"{name}/{_num(a / b, 2)}")) if b else u.force_q(b)
            if "/" in second:
                b = a / float(_num(a / b, 2))
            self.feat("let")
        else:
            first, second = u.force_q(a), u.force_q(b)
        n = rng.choice((2, 3, 4))
        t1, t2 = self.duration(0.2, 0.5), self.duration(0.2, 0.5)
        if self.chance(0.5):
            self.procs.setdefault("step", "proc step(f, t) { force z f for t }")
            body = f"step({first}, {t1}); step({second}, {t2})"
            self.feat("proc")
        else:
            body = f"force z {first} for {t1}; force z {second} for {t2}"
        if self.chance(0.5):
            self.emit(f"repeat {n} {{ {body} }}")
        else:
            self.emit(f"repeat {n} {{")
            for part in body.split("; "):
                self.emit(f"    {part}")
            self.emit("}")
        self.feat("repeat")
        self.st.forces_N += [a, b]
        self.press_to(b)

    def lift(self) -> None:
        rng, st, u = self.rng, self.st, self.u
        if st.frame_tilted or (st.frame_z_deg and self.chance(0.5)):
            self.frame_base()
        if self.chance(0.15):
            self.emit("move")
            self._all_position()
        d = u.length_value(rng.choice((0.5, 1.0, 1.0, 1.5, 2.0)) * IN_M)
        text = f"move z {u.length_q(d)}" + self._move_speed(d)
        if self.chance(0.1):
            tip = self.arm.tip_m[self.sensor]
            z_now = tip[2] - TABLE_GAP_M + st.h_m
            text += f" until position z > {_num(z_now + d / 2, 4)}m"
            d /= 2
            self.feat("until_position")
        self.emit(text)
        self._all_position()
        st.h_m += d
        st.free.clear()

    # -- the script -----------------------------------------------------------------

    def task(self) -> None:
        rng = self.rng
        if self.chance(0.1):  # free axes before any contact: compliant in the free phase
            self.emit(f"free x y for {self.duration(0.2, 0.5)}")
            self.emit("move")
            self.feat("free_before_contact")
        if self.chance(0.35):
            self.free_space(rng.choice((1, 1, 2, 3)))
        cycles = 2 if self.chance(0.25) else 1
        for c in range(cycles):
            if c:
                self.free_space(rng.choice((0, 1, 2)))
            self.approach()
            if not self.st.z_force and self.chance(0.7):
                self.force_step(self.a_force(0.0, 0.5))
            choices = [(self.press_steps, 3), (self.unload, 3), (self.free_axes, 4),
                       (self.slide, 2), (self.waits, 2), (self.structure, 2),
                       (self.torque, 0.4)]
            fns, weights = zip(*choices, strict=True)
            for fn in rng.choices(fns, weights=weights, k=rng.choice((1, 2, 2, 3))):
                fn()
            if c < cycles - 1 or self.chance(0.85):
                self.lift()
        if self.chance(0.2):
            self.emit("home")
            self.feat("home")

    def write(self) -> tuple[str, tuple[str, ...], int | None]:
        rng = self.rng
        setup = self.setup()
        gains = self.gains()
        posture = self.posture()
        if self.chance(0.15):
            v = self.u.speed_value(rng.choice((0.5, 1.0, 1.5)) * IN_M)
            gains.append(f"speed {self.u.speed_q(v)}")
            self.st.speeds_m_s.append(v)
            self.feat("speed")
        self.task()
        limits = self.limits()
        head = gains + limits + ([posture] if posture else [])
        rng.shuffle(head)
        lets = [f"let {k} = {self.u.force_q(v)}" for k, v in self.lets.items()]
        # the let's written value is what the steps use
        procs = list(self.procs.values())
        header = (f"# docs generator, seed {self.seed}, script {self.index}: {self.arm.key}, "
                  f"{self.sensor}, servo {self.servo_hz or 'default'} Hz")
        text = "\n".join([header, *setup, *head, *lets, *procs, *self.body]) + "\n"
        if self.arm.is_user_arm:
            self.feat(f"arm:{self.arm.key}")
        return text, tuple(self.features), self.dynamics_hz

    def limits(self) -> list[str]:
        """Limits a user sets above what the script commands (the overshoot included)."""
        rng, st, u = self.rng, self.st, self.u
        out = []
        rng_N = RANGE_N[self.sensor]
        if self.chance(0.25):
            need = max([abs(f) for f in st.forces_N] + [1.0]) * OVERSHOOT * 1.1
            lim = u.force_value(rng.uniform(max(need, 0.5 * rng_N), rng_N))
            if lim < need:
                lim += u.FORCE_STEP[u.force] * u.FORCE_K[u.force]
            if need < lim <= rng_N:
                out.append(f"limit force {u.force_q(lim)}")
                self.feat("limit_force")
        if self.chance(0.1):
            need = max([*st.torques_Nm, 0.0]) * 1.5
            lim = max(need, rng.uniform(0.2, 0.9) * TORQUE_RANGE_NM[self.sensor])
            out.append(f"limit torque {_num(lim / OZ_IN_NM, 3)}oz*in")
            self.feat("limit_torque")
        if self.chance(0.15):
            need = max([*st.speeds_m_s, 0.0])
            lim = u.speed_value(max(need * 1.5, rng.choice((4, 6, 10)) * IN_M))
            out.append(f"limit speed {u.speed_q(lim)}")
            self.feat("limit_speed")
        return out


# --- entry points ---------------------------------------------------------------------


def cycle_of(index: int) -> tuple[str, str, int | None]:
    """(arm, sensor, servo rate) of script ``index`` in the full cycle."""
    servo = SERVO_CHOICES[index % len(SERVO_CHOICES)]
    sensor = SENSORS[(index // len(SERVO_CHOICES)) % 2]
    arm = ARMS[(index // CYCLE) % len(ARMS)]
    return arm, sensor, servo


def generate_one(index: int, seed: int, arm: str | None = None) -> Script:
    """Script ``index`` of seed ``seed`` (deterministic); ``arm`` overrides the cycle's."""
    key, sensor, servo = cycle_of(index)
    key = arm or key
    rng = random.Random(f"cosmos-docs-generator:{seed}:{index}")
    info = arm_info(key)
    text, features, dyn = Writer(rng, info, sensor, servo, index, seed).write()
    return Script(index=index, seed=seed, text=text, sensor=sensor, servo_hz=servo,
                  dynamics_hz=dyn, robot=info.robot, features=features)


def generate(seed: int, n: int, arm: str | None = None, start: int = 0) -> list[Script]:
    return [generate_one(i, seed, arm) for i in range(start, start + n)]
