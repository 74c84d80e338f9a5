"""A seeded generator of valid, sensible COSMOS scripts (docs/language.md is the contract).

Each script is what a user following the language's documentation would write:
settings (sensor, rates at every documented servo rate, gains, frames, limits,
speed), a contact with or without damping at various speeds, forces within the
sensor's range after it, free axes, slides while pressing, lifts, free-space moves
within reach (``move``, ``move to``, ``move joints``, ``home``), ``wait``, ``until``,
``repeat``, ``proc`` and ``let``. The generator keeps track of what the script has
done (the tool's height above the table, contact, the force set-point, free axes)
so that every statement makes sense where it stands; a generated script must always
pass ``cosmos check`` (a failure there is a finding too: see ``classify``).

    scripts = generate(seed=1, n=40)              # a list of Script
    scripts[0].text, scripts[0].sensor, scripts[0].servo_hz, scripts[0].features

Pure Python: no simulator imports (the arm's numbers come from ``runtime.robots``).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

from runtime import robots
from runtime.instructions import Sensor
from runtime.sensors import sensor_spec

IN_M = 0.0254
OZ_N = 0.27801385
LB_N = 4.4482216

DOCUMENTED_SERVO_RATES_HZ: tuple[int, ...] = (
    2000, 1000, 500, 400, 250, 200, 125, 100, 80, 50, 40, 25, 20, 16, 10)
"""docs/language.md, `rates`: the servo rate must divide the 2000 Hz physics rate."""

HOME_TIP_M: dict[tuple[str, str], tuple[float, float, float]] = {
    ("puma560", "finger"): (0.5963, -0.1501, 0.4725),
    ("puma560", "wrist"): (0.5963, -0.1501, 0.4265),
    ("panda", "finger"): (0.3069, 0.0, 0.4603),
    ("panda", "wrist"): (0.3069, 0.0, 0.4143),
    ("ur5", "finger"): (0.4869, 0.1092, 0.3019),
    ("ur5", "wrist"): (0.4869, 0.1092, 0.2559),
}
"""The tool tip at home (base frame, m), measured on the model (test_campaign checks
them against it); `move to` is left out for an arm not listed here."""
HOME_RPY_DEG: dict[str, tuple[int, int, int]] = {"puma560": (180, 0, 180)}
"""The home orientation as `orient (r, p, y) deg`, where it is known."""

TABLE_GAP_M = 0.010
"""docs/language.md: the tool tip starts 10 mm above the table."""


@dataclass(frozen=True)
class Arm:
    """What the generator needs to know of an arm (from its ``RobotDescription``)."""

    name: str
    home_deg: tuple[float, ...]
    lower_deg: tuple[float, ...]
    upper_deg: tuple[float, ...]
    table_gap_m: float = TABLE_GAP_M

    @staticmethod
    def of(name: str | None = None) -> Arm:
        d = robots.get(name)
        return Arm(d.name, d.home_deg, d.lower_deg, d.upper_deg, d.table_gap_m)


@dataclass(frozen=True)
class Script:
    """One generated script and what it was generated with."""

    index: int
    seed: int
    text: str
    sensor: str
    servo_hz: int | None
    """The script's `rates servo` (None: no `rates` line, the run-time's default)."""
    dynamics_hz: int | None
    robot: str
    features: tuple[str, ...] = ()
    """Tags of what the script contains (``contact``, ``damping``, ``free``, ``slide``, …)."""

    @property
    def lines(self) -> int:
        return len([ln for ln in self.text.splitlines() if ln.strip()])


# --- formatting ----------------------------------------------------------------------


def _num(v: float) -> str:
    s = f"{v:.4g}"
    return "0" if s in ("-0", "0") else s


def _length(d_m: float, rng: random.Random) -> str:
    unit = rng.choice(("in", "mm", "cm"))
    scale = {"in": IN_M, "mm": 1e-3, "cm": 1e-2}[unit]
    return f"{_num(d_m / scale)}{unit}"


def _speed(v_m_s: float, rng: random.Random) -> str:
    unit = rng.choice(("in/s", "in/s", "mm/s", "cm/s"))
    scale = {"in/s": IN_M, "mm/s": 1e-3, "cm/s": 1e-2}[unit]
    return f"{_num(v_m_s / scale)}{unit}"


def _time(t_s: float, rng: random.Random) -> str:
    if t_s < 1.0 and rng.random() < 0.3:
        return f"{_num(t_s * 1000)}ms"
    return f"{_num(t_s)}s"


# --- the script's state while generating ----------------------------------------------


@dataclass
class _State:
    sensor: str
    range_N: float
    height_m: float
    """Tool tip above the table (m)."""
    xy_m: list[float] = field(default_factory=lambda: [0.0, 0.0])
    """Offset from the home tip in the table plane (m)."""
    in_contact: bool = False
    pressing: bool = False
    """z is force-controlled (after a contact)."""
    f_z_N: float = 0.0
    """The z set-point while pressing (N, negative = pressing down)."""
    free: set[str] = field(default_factory=set)
    max_force_N: float = 0.0
    max_speed_m_s: float = 0.0
    """The largest commanded (or implied) linear speed."""
    tilted: bool = False
    features: set[str] = field(default_factory=set)
    lets: dict[str, float] = field(default_factory=dict)
    procs: set[str] = field(default_factory=set)


# Forces a user would press with (magnitudes, as written), per sensor: inside the range.
_PRESS = {
    "finger": ("2N", "3N", "5N", "8N", "10N", "12N", "15N", "10oz", "20oz", "24oz", "30oz",
               "40oz", "60oz", "1lb", "2lb", "3lb"),
    "wrist": ("3N", "5N", "10N", "20N", "30N", "50N", "20oz", "40oz", "80oz", "1lb", "2lb",
              "5lb", "10lb", "15lb"),
}
_UNIT_N = {"N": 1.0, "oz": OZ_N, "lb": LB_N}


def _parse_force(text: str) -> float:
    for u in ("oz", "lb", "N"):
        if text.endswith(u):
            return float(text[: -len(u)]) * _UNIT_N[u]
    raise ValueError(text)


_APPROACH_M_S = (0.5 * IN_M, 1 * IN_M, 2 * IN_M, 3 * IN_M, 4 * IN_M, 0.025, 0.05)


class _Gen:
    def __init__(self, rng: random.Random, arm: Arm, sensor: str) -> None:
        self.rng = rng
        self.arm = arm
        spec = sensor_spec(Sensor(sensor))
        self.st = _State(sensor=sensor, range_N=spec.range_N, height_m=arm.table_gap_m)
        self.torque_range_Nm = spec.torque_range_Nm
        self.lines: list[str] = []
        self.after_rotation = False
        """A `move rz` turned the tool: `home` before the next contact."""

    # -- helpers
    def emit(self, line: str) -> None:
        self.lines.append(line)

    def feature(self, *names: str) -> None:
        self.st.features.update(names)

    def press(self, most: float = 1.0) -> tuple[float, str]:
        """A pressing force (N, negative) different from the current set-point, and
        its text; at most ``most`` × the sensor's range."""
        choices = [t for t in _PRESS[self.st.sensor]
                   if abs(-_parse_force(t) - self.st.f_z_N) > 0.5
                   and _parse_force(t) <= most * self.st.range_N]
        t = self.rng.choice(choices)
        f = -_parse_force(t)
        self.st.max_force_N = max(self.st.max_force_N, abs(f))
        return f, f"-{t}"

    def duration(self) -> float:
        return self.rng.choice((0.3, 0.4, 0.5, 0.5, 0.8, 1.0, 1.5, 2.0))

    def speed(self, lo: float = 0.25, hi: float = 2.0) -> float:
        v = self.rng.choice([x * IN_M for x in (0.25, 0.5, 1.0, 1.5, 2.0) if lo <= x <= hi])
        self.st.max_speed_m_s = max(self.st.max_speed_m_s, v)
        return v

    def room(self, axis: int, d: float) -> float:
        """Clamp a table-plane move so the tool stays within 3 in of home."""
        lim = 3 * IN_M
        x = self.st.xy_m[axis]
        return max(-lim - x, min(lim - x, d))

    # -- free space ----------------------------------------------------------------
    def free_move(self) -> None:
        r = self.rng.random()
        st = self.st
        if r < 0.25:  # up
            d = self.rng.choice((0.2, 0.5, 1.0)) * IN_M
            self.emit(f"move z {_length(d, self.rng)}" + self.pace(d))
            st.height_m += d
            self.feature("move")
        elif r < 0.45:  # sideways, above the table
            axis = self.rng.randrange(2)
            d = self.room(axis, self.rng.choice((-1, 1)) * self.rng.choice((0.25, 0.5, 1.0)) * IN_M)
            if abs(d) < 1e-3:
                return
            self.emit(f"move {'xy'[axis]} {_length(d, self.rng)}" + self.pace(abs(d)))
            st.xy_m[axis] += d
            self.feature("move")
        elif r < 0.55:  # a rotation about the tool's vertical axis
            ang = self.rng.choice((-20, -10, 10, 15, 30))
            self.emit(f"move rz {ang}deg in {_num(self.rng.choice((1.0, 1.5, 2.0)))}s")
            self.feature("rotate")
            self.after_rotation = True
        elif r < 0.7:  # absolute, above the table, home orientation
            home = HOME_TIP_M.get((self.arm.name, st.sensor))
            if home is None:
                return
            dx, dy = (self.rng.choice((-0.04, -0.02, 0.0, 0.02, 0.04)) for _ in range(2))
            up = self.rng.choice((0.0, 0.01, 0.02, 0.04))
            p = (home[0] + dx, home[1] + dy, home[2] + up)
            unit = self.rng.choice(("m", "mm"))
            k = 1.0 if unit == "m" else 1000.0
            xyz = ", ".join(_num(round(c * k, 4 if unit == "m" else 1)) for c in p)
            rpy = HOME_RPY_DEG.get(self.arm.name)
            orient = (f" orient ({rpy[0]}, {rpy[1]}, {rpy[2]}) deg"
                      if self.rng.random() < 0.6 and rpy else "")
            pace = ""
            if self.rng.random() < 0.4:
                v = self.speed(0.5, 2.0)
                pace = f" at {_speed(v, self.rng)}"
            self.emit(f"move to ({xyz}) {unit}{orient}{pace}")
            st.xy_m = [dx, dy]
            st.height_m = self.arm.table_gap_m + up
            self.feature("move_to")
        elif r < 0.85:  # joint space: the base joint and the tool roll, from home
            q = list(self.arm.home_deg)
            q[0] += self.rng.choice((-10, -5, 5, 10))
            if self.rng.random() < 0.5:
                q[-1] += self.rng.choice((-45, -20, 20, 45))
            q = [max(lo + 1, min(hi - 1, v)) for v, lo, hi in
                 zip(q, self.arm.lower_deg, self.arm.upper_deg, strict=True)]
            qs = ", ".join(_num(round(v, 1)) for v in q)
            t = self.rng.choice((1.0, 2.0, 3.0))
            pace = f" in {_num(t)}s" if self.rng.random() < 0.5 else ""
            self.emit(f"move joints ({qs}) deg{pace}")
            st.height_m = self.arm.table_gap_m
            st.xy_m = [0.0, 0.0]  # the base joint swings the tool around: near home
            self.feature("move_joints")
        elif r < 0.93:
            self.emit("home" + (f" in {_num(self.rng.choice((1.0, 2.0)))}s"
                                if self.rng.random() < 0.3 else ""))
            st.height_m = self.arm.table_gap_m
            st.xy_m = [0.0, 0.0]
            self.feature("home")
        else:
            self.emit(f"wait {_time(self.rng.choice((0.1, 0.2, 0.5)), self.rng)}")
            self.feature("wait")

    def pace(self, d_m: float) -> str:
        r = self.rng.random()
        if r < 0.45:
            return f" at {_speed(self.speed(), self.rng)}"
        if r < 0.65:
            t = self.rng.choice((1.0, 2.0, 3.0))
            # the trapezoid's peak is below 2 d / T: what `limit speed` must allow
            self.st.max_speed_m_s = max(self.st.max_speed_m_s, 2 * d_m / t)
            return f" in {_num(t)}s"
        self.st.max_speed_m_s = max(self.st.max_speed_m_s, 0.10)  # DEFAULT_SPEED_M_S
        return ""

    # -- contact ---------------------------------------------------------------------
    def contact(self) -> None:
        st = self.st
        rng = self.rng
        if rng.random() < 0.12:  # a guarded move down, docs' `move z -1in until contact`
            d = st.height_m + rng.choice((0.005, 0.01, 0.02))
            v = self.speed(0.25, 1.0)
            self.emit(f"move z {_length(-d, rng)} at {_speed(v, rng)} until contact")
            st.in_contact, st.pressing, st.f_z_N = True, False, 0.0
            st.height_m = 0.0
            self.feature("guarded_move")
            return
        v = rng.choice(_APPROACH_M_S)
        st.max_speed_m_s = max(st.max_speed_m_s, v)
        parts = ["contact z"]
        if rng.random() < 0.8:
            parts.append(f"at {_speed(-v, rng)}")
        else:
            st.max_speed_m_s = max(st.max_speed_m_s, 2 * IN_M)
        if rng.random() < 0.6:
            parts.append("with damping")
            self.feature("damping")
            if rng.random() < 0.6:
                parts.append(f"for {_time(rng.choice((0.05, 0.1, 0.15, 0.2)), rng)}")
        if st.height_m > 0.040 or rng.random() < 0.25:
            within = max(0.05, st.height_m + 0.02)
            parts.append(f"within {_length(math.ceil(within * 1000) / 1000, rng)}")
        self.emit(" ".join(parts))
        self.feature("contact", f"approach_{_num(v / IN_M)}in_s")
        st.in_contact, st.pressing, st.f_z_N = True, True, -1.0
        st.height_m = 0.0
        st.free.clear()
        st.max_force_N = max(st.max_force_N, 1.0)

    # -- in contact ------------------------------------------------------------------
    def force_stmt(self) -> None:
        st, rng = self.st, self.rng
        f, ftxt = self.press()
        if st.lets and rng.random() < 0.5:
            fn, tn = self.force_by_name()
            if abs(fn - st.f_z_N) > 0.5:
                f, ftxt = fn, tn
        r = rng.random()
        if r < 0.55:
            ending = f" for {_time(self.duration(), rng)}"
        elif r < 0.75:
            ending = ""  # until settled, or 1 s
        else:
            thr = st.f_z_N + 0.6 * (f - st.f_z_N)
            op = "<" if f < st.f_z_N else ">"
            timeout = rng.choice((2, 3))
            ending = f" until force z {op} {self.threshold(thr)} timeout {timeout}s"
            self.feature("until")
        self.emit(f"force z {ftxt}{ending}")
        st.pressing, st.f_z_N = True, f
        self.feature("force")

    def force_by_name(self) -> tuple[float, str]:
        """A force written with the script's `let` (``press`` or ``2*press``)."""
        st, rng = self.st, self.rng
        name, val = rng.choice(sorted(st.lets.items()))
        if abs(2 * val) <= 0.8 * st.range_N and rng.random() < 0.5:
            st.max_force_N = max(st.max_force_N, abs(2 * val))
            return 2 * val, f"2*{name}"
        return val, name

    def threshold(self, f_N: float) -> str:
        """A threshold as a user writes it: one decimal in oz or N."""
        unit = self.rng.choice(("oz", "N"))
        return f"{_num(round(f_N / _UNIT_N[unit], 1))}{unit}"

    def free_stmt(self) -> None:
        st, rng = self.st, self.rng
        axes = rng.choice((("x", "y"), ("x",), ("y",), ("x", "y")))
        end = f" for {_time(self.duration(), rng)}" if rng.random() < 0.6 else ""
        self.emit(f"free {' '.join(axes)}{end}")
        st.free.update(axes)
        self.feature("free")

    def slide(self) -> None:
        st, rng = self.st, self.rng
        axis = rng.randrange(2)
        d = self.room(axis, rng.choice((-1, 1)) * rng.choice((0.2, 0.5, 1.0)) * IN_M)
        if abs(d) < 1e-3:
            return
        v = self.speed(0.25, 1.0)
        self.emit(f"move {'xy'[axis]} {_length(d, rng)} at {_speed(v, rng)}")
        st.xy_m[axis] += d
        st.free.discard("xy"[axis])
        self.feature("slide")

    def torque_stmt(self) -> None:
        rng = self.rng
        m_ozin = rng.choice((1.0, 2.0, -2.0, 3.0)) * (1 if self.st.sensor == "finger" else 3)
        self.emit(f"torque rz {_num(m_ozin)}oz*in for {_time(rng.choice((0.2, 0.5)), rng)}")
        self.feature("torque")

    def wait_stmt(self) -> None:
        st, rng = self.st, self.rng
        if st.pressing and st.f_z_N <= -1.0 and rng.random() < 0.5:
            thr = 0.5 * st.f_z_N
            timeout = rng.choice((1, 2))
            self.emit(f"wait until force z < {self.threshold(thr)} timeout {timeout}s")
            self.feature("wait_until")
        else:
            self.emit(f"wait {_time(rng.choice((0.1, 0.25, 0.5, 1.0)), rng)}")
            self.feature("wait")

    def repeat_block(self) -> None:
        st, rng = self.st, self.rng
        n = rng.choice((2, 3))
        a, at = self.press()
        st.f_z_N = a
        b, bt = self.press()
        t = rng.choice((0.3, 0.4, 0.5))
        one_line = rng.random() < 0.3
        body = [f"force z {at} for {_time(t, rng)}", f"force z {bt} for {_time(t, rng)}"]
        if one_line:
            self.emit(f"repeat {n} {{ {'; '.join(body)} }}")
        else:
            self.emit(f"repeat {n} {{")
            for ln in body:
                self.emit(f"  {ln}")
            self.emit("}")
        st.f_z_N = b
        self.feature("repeat")

    def proc_call(self) -> None:
        st, rng = self.st, self.rng
        if "step" not in st.procs:
            return
        f, ft = self.press()
        self.emit(f"step({ft}, {_time(rng.choice((0.3, 0.5)), rng)})")
        st.f_z_N = f
        self.feature("proc")

    def tilt(self) -> None:
        st, rng = self.st, self.rng
        ang = rng.choice((10, 15, 20))
        f, ft = self.press(0.5)
        self.emit(f"frame force rotate {rng.choice(('x', 'y'))} {ang}deg")
        self.emit(f"force z {ft} for {_time(rng.choice((0.4, 0.5)), rng)}")
        self.emit("frame force base")
        st.f_z_N = f
        self.feature("tilted_frame")

    def lift(self) -> None:
        st, rng = self.st, self.rng
        if st.free and rng.random() < 0.5:
            self.emit("move")
            st.free.clear()
        if st.free:
            self.feature("lift_with_free")
        d = rng.choice((0.5, 1.0)) * IN_M
        self.emit(f"move z {_length(d, rng)}" + self.pace(d))
        st.height_m = d
        st.pressing = st.in_contact = False
        st.f_z_N = 0.0
        self.feature("lift")

    def in_contact_ops(self) -> None:
        rng = self.rng
        for _ in range(rng.randint(1, 5)):
            if not self.st.pressing:  # after a guarded move: press first
                self.force_stmt()
                continue
            r = rng.random()
            if r < 0.35:
                self.force_stmt()
            elif r < 0.5:
                self.free_stmt()
            elif r < 0.62:
                self.slide()
            elif r < 0.7:
                self.wait_stmt()
            elif r < 0.77:
                self.repeat_block()
            elif r < 0.84:
                self.proc_call()
            elif r < 0.89:
                self.tilt()
            elif r < 0.93:
                self.torque_stmt()
            elif r < 0.97:
                self.emit("move")
                self.st.free.clear()
                self.st.pressing = False
                self.feature("hold")
            else:
                self.emit(f"# pressing at {_num(self.st.f_z_N)} N")


def _dynamics_for(servo: int, rng: random.Random) -> int | None:
    """None (the default) or a dynamics rate that divides the servo rate, near 100 Hz."""
    if rng.random() < 0.6:
        return None
    divisors = [d for d in range(1, servo + 1) if servo % d == 0 and 10 <= d <= 250]
    return rng.choice(divisors) if divisors else servo


def generate_one(index: int, seed: int, arm: Arm | None = None,
                 sensor: str | None = None, servo_hz: int | str | None = "cycle") -> Script:
    """Script number ``index`` of the campaign with ``seed`` (deterministic).

    ``sensor`` None alternates finger and wrist; ``servo_hz="cycle"`` walks through
    every documented servo rate (and the default, no `rates` line) by index.
    """
    arm = arm or Arm.of()
    rng = random.Random(f"{seed}:{index}:{arm.name}")
    sensor = sensor or ("finger", "wrist")[index % 2]
    if servo_hz == "cycle":
        choices: tuple[int | None, ...] = (*DOCUMENTED_SERVO_RATES_HZ, None)
        servo: int | None = choices[(index // 2) % len(choices)]
    else:
        servo = servo_hz  # type: ignore[assignment]
    g = _Gen(rng, arm, sensor)
    st = g.st

    # structure first (let / proc), then the body, then the settings it needs
    head_defs: list[str] = []
    if rng.random() < 0.25:
        f, ft = g.press(0.4)
        name = rng.choice(("press", "f0", "light"))
        head_defs.append(f"let {name} = {ft}")
        st.lets[name] = f
        st.max_force_N = max(st.max_force_N, abs(f))
        g.feature("let")
    if rng.random() < 0.2:
        if rng.random() < 0.5:
            head_defs += ["proc step(f, t) {", "  force z f for t", "}"]
        else:
            head_defs.append("proc step(f, t) { force z f for t }")
        st.procs.add("step")
        g.feature("proc_def")

    shape = rng.random()
    if shape < 0.1:  # free space only
        for _ in range(rng.randint(1, 5)):
            g.free_move()
        g.feature("free_space_only")
    else:
        for _ in range(rng.choice((0, 0, 1, 1, 2))):
            g.free_move()
        rounds = 2 if rng.random() < 0.15 else 1
        for k in range(rounds):
            if st.height_m > 0.045 and rng.random() < 0.5:
                g.emit("home")
                st.height_m, st.xy_m = g.arm.table_gap_m, [0.0, 0.0]
            if g.after_rotation:
                g.emit("home")  # a user puts the tool back upright before touching
                st.height_m, st.xy_m = g.arm.table_gap_m, [0.0, 0.0]
                g.after_rotation = False
            g.contact()
            g.in_contact_ops()
            if k < rounds - 1 or rng.random() < 0.8:
                g.lift()
                if k < rounds - 1 and rng.random() < 0.5:
                    g.free_move()

    settings: list[str] = []
    if arm.name != robots.DEFAULT_ROBOT:  # how a script picks its arm (docs/robots.md)
        settings.append(f"robot {arm.name}")
    if sensor != "finger" or rng.random() < 0.7:
        settings.append(f"sensor {sensor}")
    if servo is not None:
        dyn = _dynamics_for(servo, rng)
        settings.append(f"rates servo {servo}Hz" + (f" dynamics {dyn}Hz" if dyn else ""))
    else:
        dyn = None
    if servo is None or servo >= 200:
        for gains in ("gains motion kp 400 kv 40", "gains force kf 20 kv 300",
                      "gains impact kv 50", "gains orient kp 300 kv 35"):
            if rng.random() < 0.04:
                settings.append(gains)
                g.feature("gains")
    if rng.random() < 0.12:
        settings.append(f"frame force rotate z {rng.choice((30, 45, 90))}deg")
        g.feature("frame_force")
    if rng.random() < 0.05:
        settings.append(f"frame torque rotate z {rng.choice((30, 45))}deg")
        g.feature("frame_torque")
    if rng.random() < 0.2 and st.max_force_N > 0:
        floor = 0.4 * st.range_N  # above an impact's peak at the documented speeds
        lim = min(st.range_N, max(st.max_force_N * rng.choice((1.5, 2.0)), floor))
        unit = rng.choice(("N", "lb"))
        whole = math.ceil(lim / _UNIT_N[unit])
        if whole * _UNIT_N[unit] > st.range_N:
            whole -= 1
        settings.append(f"limit force {whole}{unit}")
        g.feature("limit_force")
    if rng.random() < 0.15:
        vmax = max(st.max_speed_m_s, 2 * IN_M) * rng.choice((1.2, 1.5, 2.0))
        settings.append(f"limit speed {_speed(math.ceil(vmax / 0.001) * 0.001, rng)}")
        g.feature("limit_speed")
    if rng.random() < 0.15:
        settings.append(f"speed {_speed(rng.choice((0.5, 1.0, 2.0)) * IN_M, rng)}")
        g.feature("speed")
        # a default speed applies to moves without `at`/`in`: keep `limit speed` above it
        if any(s.startswith("limit speed") for s in settings):
            settings = [s for s in settings if not s.startswith("limit speed")]

    # statements that land during the session (feature-detected, their own random
    # stream: the scripts above stay the same whether or not the checker knows them)
    extra = random.Random(f"{seed}:{index}:extras")
    for statement, tag, p in _extras(sensor, random.Random(f"{seed}:{index}:scene")):
        if extra.random() < p:
            settings.append(statement)
            g.feature(tag)

    lines = [f"# campaign seed {seed} script {index}", *settings, *head_defs, *g.lines]
    if rng.random() < 0.1 and len(lines) > 3:  # two settings on one line
        lines[1:3] = [f"{lines[1]}; {lines[2]}"] if not lines[2].endswith("{") and \
            not lines[1].endswith("{") and "}" not in lines[1] + lines[2] else lines[1:3]
    return Script(index=index, seed=seed, text="\n".join(lines) + "\n", sensor=sensor,
                  servo_hz=servo, dynamics_hz=dyn, robot=arm.name,
                  features=tuple(sorted(st.features)))


_SUPPORTED: dict[str, bool] = {}


def supported(statement: str) -> bool:
    """Whether the checker accepts a setting (statements that land during the session)."""
    if statement not in _SUPPORTED:
        from cosmos_lang.language.compiler import Compiler
        from cosmos_lang.language.errors import LanguageError

        try:
            Compiler("probe.cos").compile(statement + "\n")
            _SUPPORTED[statement] = True
        except LanguageError:
            _SUPPORTED[statement] = False
    return _SUPPORTED[statement]


SCENES: tuple[tuple[str, str], ...] = (
    ("scene slope angle 5deg", "scene_slope"), ("scene slope angle 10deg", "scene_slope"),
    ("scene cylinder radius 200mm", "scene_cylinder"),
    ("scene cylinder radius 150mm", "scene_cylinder"))
"""docs/language.md, Scenes and tools: the scenes whose surface is where these scripts
press and slide (a gentle slope, a wide cylinder's top line, each under the tool at
home); a hole under the tool is an insertion task, not these scripts' pressing."""
TOOLS: tuple[tuple[str, str], ...] = (("tool peg", "tool_peg"), ("tool face", "tool_face"))


def _extras(sensor: str, rng: random.Random | None = None) -> list[tuple[str, str, float]]:
    """(statement, feature tag, probability) of the settings the checker knows today:
    `limit torque` (issue 9.7) within the sensor's torque range and well above the
    torques the scripts command, `gains force law paper` (the paper's law, ki = 0), and
    (issue 16) a `scene` and a `tool` of ``SCENES``/``TOOLS``, picked by ``rng``."""
    out = []
    limit = "limit torque 100oz*in" if sensor == "finger" else "limit torque 5N*m"
    candidates = [(limit, "limit_torque", 0.1), ("gains force law paper", "force_law_paper", 0.05)]
    if rng is not None:
        scene, scene_tag = rng.choice(SCENES)
        tool, tool_tag = rng.choice(TOOLS)
        candidates += [(scene, scene_tag, 0.15), (tool, tool_tag, 0.15)]
    for stmt, tag, p in candidates:
        if supported(stmt):
            out.append((stmt, tag, p))
    return out


def generate(seed: int, n: int, arm: Arm | None = None, start: int = 0) -> list[Script]:
    """Scripts ``start`` … ``start + n − 1`` of the campaign with ``seed``."""
    arm = arm or Arm.of()
    return [generate_one(i, seed, arm) for i in range(start, start + n)]
