"""Termination: whether the running instruction ends on this tick's measurements, and the
decoder's faults (no contact within the travel, contact lost, not reached, timeout).

Checked each tick in this order: contact, contact lost, until, settled, reached,
duration, the motion's end (nothing else asked for), timeout; counts in whole ticks, so
runs are deterministic. At the end, the force axes that ended off their set-point
(``off_setpoint``). docs/decoder.md, "Termination".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from runtime.decoder.force import ForceState
from runtime.decoder.host import DecoderHost
from runtime.decoder.motion import MotionState
from runtime.decoder.report import (
    OFF_RINGING,
    Ending,
    OffSetpoint,
    not_found_words,
    timeout_words,
)
from runtime.decoder.settings import DecoderSettings
from runtime.errors import Fault
from runtime.instructions import AXES, AxisMode, Condition, Instruction, Phase, Quantity, axis_words
from runtime.rules import Reach
from runtime.trajectory import matrix_to_rotvec


def moved_value(d: np.ndarray, x: np.ndarray, R: np.ndarray, t: TermState) -> float:
    """A ``moved`` condition's value: the displacement since the instruction started along
    the unit 6-vector d (base frame): d·(x − x₀) m, plus d·log(R R₀ᵀ) rad on rotations."""
    assert t.x_start is not None and t.R_start is not None  # mark_start
    v = float(d[:3] @ (x - t.x_start))
    if np.any(d[3:] != 0.0):
        v += float(d[3:] @ matrix_to_rotvec(R @ t.R_start.T))
    return v


def settle_ticks(period_s: float, settings: DecoderSettings | None = None) -> int:
    """The samples 'the last 50 ms' means at this servo period: the ticks within the
    window (⌈W/T⌉), at least ``settle_min_ticks`` (the classifier of tests/campaign uses
    the same window)."""
    s = settings or DecoderSettings()
    return max(s.settle_min_ticks, math.ceil(s.settle_window_s / period_s - 1e-9))


def settle_tolerance(F_d: float, rotational: bool,
                     settings: DecoderSettings | None = None) -> float:
    """How far the mean of the last 50 ms may be from F_d on one axis and still be
    settled: max(0.25 N, 5 % |F_d|), torque max(0.0125 N·m, 5 % |τ_d|)."""
    s = settings or DecoderSettings()
    floor = s.settle_error_Nm if rotational else s.settle_error_N
    return max(floor, s.settle_error_rel * abs(F_d))


@dataclass
class TermState:
    """What the running instruction's termination counts and remembers."""

    n_duration: int | None
    """Its duration in ticks (None: none given)."""
    n_timeout: int | None
    reach_allowance_s: float
    """How long its move may settle after the trajectory (``reach_allowance_s``)."""
    settling: bool
    """A settling move (or a hold going on settling one): the fine reach tolerance."""
    settle_buf: np.ndarray
    """The force axes' readings of the last ``settle_ticks`` ticks (a ring, per axis)."""
    lost_ticks: list[int]
    """Ticks in a row each force axis has been under its contact-lost threshold."""
    lost_below_N: list[float] = field(default_factory=list)
    contact_dir: np.ndarray | None = None
    """The contact guard's direction (3,) (set on the first tick)."""
    contact_threshold_N: float = 0.0
    reach_ok_ticks: int = 0
    peak_force_N: float = 0.0
    """The largest sensed force (N) so far: |F| (3 components), or along ``peak_dir``."""
    peak_dir: tuple[float, float, float] | None = None
    """An impact's peak is the force along the contact's direction (the approach's guard),
    the one number the run's summary gives as its impact peak (the tool's friction on the
    surface adds a sideways force that is no part of the impact)."""
    contact_time_s: float | None = None
    travel_m: float | None = None
    x_start: np.ndarray | None = None
    """The pose the instruction started at (the servo's estimate; ``moved`` conditions):
    x (3,) ..."""
    R_start: np.ndarray | None = None
    """... and R (3, 3)."""


class Termination:
    """The termination side of the decoder (see the module docstring)."""

    def __init__(self, settings: DecoderSettings) -> None:
        self.settings = settings
        self.period_s = 0.0
        self.contact_made = False
        """Contact was made and holds (an approach ended on it, an impact ran, or a force
        reached half its set-point): from then a force falling away is contact lost."""

    def begin(self, host: DecoderHost) -> None:
        self.period_s = float(host.servo_period_s)
        self.contact_made = host.servo.phase is not Phase.FREE

    def start(self, instr: Instruction, prev_ending: Ending | None, n_axes: int,
              reach_allowance_s: float, t0: float, *, settling: bool = False,
              contact_dir: np.ndarray | None = None,
              F_s: np.ndarray | None = None) -> TermState:
        """The instruction's counts, and whether contact holds as it starts; ``settling``:
        a settling move's reach tolerance; ``contact_dir`` (3,): the direction the last
        approach made contact along (an impact's peak is measured along it, from this
        tick's reading ``F_s`` (6,) on: the tick the approach met the contact on, which at
        200 Hz and 4 in/s can be the impact's largest)."""
        T = self.period_s
        term = instr.termination
        t = TermState(
            n_duration=None if term.duration_s is None else max(1, round(term.duration_s / T)),
            n_timeout=None if term.timeout_s is None else max(1, round(term.timeout_s / T)),
            reach_allowance_s=reach_allowance_s, settling=settling,
            settle_buf=np.zeros((settle_ticks(T, self.settings), max(1, n_axes))),
            lost_ticks=[0] * n_axes)
        if instr.phase is Phase.IMPACT and contact_dir is not None:
            d = [float(v) for v in contact_dir[:3]]
            t.peak_dir = (d[0], d[1], d[2])
            if F_s is not None:
                t.peak_force_N = abs(float(np.asarray(F_s[:3], dtype=float) @ contact_dir[:3]))
        if instr.phase is Phase.FREE:
            self.contact_made = False
        if instr.phase is Phase.IMPACT or (
            prev_ending is Ending.CONTACT and instr.phase is Phase.FORCE
        ):
            self.contact_made = True
        if instr.phase is Phase.IMPACT:
            t.contact_time_s = t0
        return t

    def finish(self, ending: Ending) -> None:
        if ending is Ending.CONTACT:
            self.contact_made = True

    @staticmethod
    def mark_start(host: DecoderHost, instr: Instruction, t: TermState) -> None:
        """The pose a ``moved`` condition counts from: the servo's estimate as the
        instruction starts."""
        if any(c.quantity is Quantity.MOVED for c in instr.termination.until):
            t.x_start = np.array(host.servo.x, dtype=float)
            t.R_start = np.array(host.servo.R, dtype=float)

    @staticmethod
    def turn(t: TermState, Q: np.ndarray) -> None:
        """A frame that follows the task turned by Q (6×6, base frame): the contact guard's
        direction turns with it (the conditions' are the live instruction's)."""
        if t.contact_dir is not None:
            t.contact_dir = Q[:3, :3] @ t.contact_dir

    # --- per tick -----------------------------------------------------------------------

    def check(self, host: DecoderHost, instr: Instruction, k: int, m: MotionState,
              f: ForceState, t: TermState) -> Ending | None:
        """Termination on this tick's measurements; the instruction has run k ticks."""
        s = self.settings
        term = instr.termination
        F_s = host.F_s
        # (Python floats: the same IEEE operations as on numpy scalars, cheaper per tick.)
        f0, f1, f2, _, _, _ = F_s.tolist()
        pd = t.peak_dir
        if pd is None:
            f_mag = math.sqrt(f0**2 + f1**2 + f2**2)
        else:
            f_mag = abs(f0 * pd[0] + f1 * pd[1] + f2 * pd[2])
        if f_mag > t.peak_force_N:  # = max(peak, f_mag)
            t.peak_force_N = f_mag
        servo = host.servo
        x, xdot = servo.x, servo.xdot
        axes = f.axes
        nf = len(axes)
        # Force-axis samples for 'settled' and 'contact lost'.
        buf = t.settle_buf
        if nf == 1:  # the usual case, without a comprehension
            f_axes = [float(axes[0] @ F_s)]
            buf[k % buf.shape[0], 0] = f_axes[0]
        else:
            f_axes = [float(u @ F_s) for u in axes]
            if nf:
                buf[k % buf.shape[0], :] = f_axes
        # contact
        if term.contact is not None:
            g = term.contact
            d = t.contact_dir
            if d is None:  # the guard's direction and threshold, once per instruction
                d = t.contact_dir = np.asarray(g.direction, dtype=float)
                # Only the run time knows the sensor (--sensor may override the script).
                t.contact_threshold_N = s.contact_threshold_N(
                    g.threshold_N, float(host.boundary.sensor.mass_past_kg))
            if float(F_s[:3] @ d) > t.contact_threshold_N:
                t.contact_time_s = float(host.t_s)
                t.travel_m = float(d @ (x - m.x0))
                return Ending.CONTACT
            t.travel_m = float(d @ (x - m.x0))
            if t.travel_m >= g.travel_m:
                raise Fault(
                    "no_contact",
                    f"no contact within {g.travel_m * 1e3:.1f} mm of travel along "
                    f"{axis_words(d)}",
                    instr.source, float(host.t_s),
                )
        # contact lost while force-controlled (once contact was made: an approach
        # ended on it, an impact ran, or the force reached half its set-point here)
        if instr.phase is Phase.FORCE:
            if not self.contact_made:
                self.contact_made = any(
                    fd != 0.0 and abs(fs) >= 0.5 * abs(fd)
                    for fd, fs in zip(f.axis_F_d, f_axes, strict=True)
                )
            if self.contact_made:
                self._watch_contact(host, instr, f, t, f_axes)
        # until
        for c in term.until:
            if c.holds(self._condition_value(host, c, F_s, x, t)):
                return Ending.UNTIL
        # a search's spiral complete, and none of its conditions held
        if m.spiral is not None and m.done:
            raise Fault("not_found", not_found_words(instr, m.spiral.radius_m),
                        instr.source, float(host.t_s))
        # settled
        if term.on_settled and self._settled(instr, k, m, f, t, xdot,
                                             float(host.boundary.sensor.resolution_N)):
            return Ending.SETTLED
        # reached
        if term.on_reached and m.done and self._reached(host, instr, k, m, t, x, xdot):
            return Ending.REACHED
        # duration (for a move: at least the move's time)
        if t.n_duration is not None and k >= t.n_duration and (
            m.done or m.approach is not None
        ):
            return Ending.DURATION
        # nothing else asked for: end when the motion is complete
        if (
            t.n_duration is None and not term.on_reached and not term.on_settled
            and not term.until and term.contact is None and term.timeout_s is None
            and m.done
        ):
            return Ending.REACHED
        # timeout
        if t.n_timeout is not None and k >= t.n_timeout:
            if term.timeout_is_fault:
                raise Fault("timeout", timeout_words(instr), instr.source, float(host.t_s))
            return Ending.TIMEOUT
        return None

    def _watch_contact(self, host: DecoderHost, instr: Instruction, f: ForceState,
                       t: TermState, f_axes: list[float]) -> None:
        """A Fault ``contact_lost`` when a force axis with a set-point has read under its
        threshold for ``contact_lost_window_s``."""
        s = self.settings
        lost_below = t.lost_below_N
        if not lost_below:  # once per instruction: the thresholds of its axes
            # Torque axes never count: a point contact carries no moment, so a
            # commanded torque is not a contact that can be lost.
            lost_below = t.lost_below_N = [
                max(s.contact_lost_min_N, s.contact_lost_rel * abs(fd))
                if bool(np.any(u[:3])) else -math.inf
                for fd, u in zip(f.axis_F_d, f.axes, strict=True)
            ]
        for i, fd in enumerate(f.axis_F_d):
            if fd == 0.0:
                continue
            fs = f_axes[i]
            if abs(fs) < lost_below[i]:
                if self._dropping(host, instr, f.axes[i], fd):
                    # The drop the instruction waits for (``until moved`` the way the
                    # force pushes): the tool falls into a hole, it has not lost it.
                    t.lost_ticks[i] = 0
                    continue
                t.lost_ticks[i] += 1
                if t.lost_ticks[i] * self.period_s >= s.contact_lost_window_s:
                    raise Fault(
                        "contact_lost",
                        f"contact lost: force along {axis_words(f.axes[i])} "
                        f"{fs:.2f} N for {s.contact_lost_window_s * 1e3:.0f} ms "
                        f"(desired {fd:.2f} N)",
                        instr.source, float(host.t_s),
                    )
            else:
                t.lost_ticks[i] = 0

    def _dropping(self, host: DecoderHost, instr: Instruction, u: np.ndarray, F_d: float) -> bool:
        """Whether the tool moves the way a force axis u (6,) pushes it (sign F_d, over
        ``contact_drop_speed_m_s``) towards an ``until moved`` condition along it (within
        ``contact_drop_deg``): a force falling away as the tool drops is what the condition waits
        for (a peg into its hole), not a lost contact."""
        push = math.copysign(1.0, F_d) * np.asarray(u[:3], dtype=float)
        s = self.settings
        if float(push @ host.servo.xdot[:3]) <= s.contact_drop_speed_m_s:
            return False
        for c in instr.termination.until:
            if c.quantity is not Quantity.MOVED:
                continue
            # ``moved d < v`` waits for motion along −d, ``moved d > v`` along +d.
            d = np.asarray(c.direction[:3], dtype=float)
            towards = -d if c.op in ("<", "<=") else d
            if float(push @ towards) >= math.cos(math.radians(s.contact_drop_deg)):
                return True
        return False

    @staticmethod
    def _condition_value(host: DecoderHost, c: Condition, F_s: np.ndarray,
                         x: np.ndarray, t: TermState) -> float:
        d = np.asarray(c.direction, dtype=float)
        if c.quantity is Quantity.FORCE:
            return float(d @ F_s)
        if c.quantity is Quantity.MOVED:
            return moved_value(d, x, host.servo.R, t)
        v = float(d[:3] @ x)
        if np.any(d[3:] != 0.0):
            v += float(d[3:] @ matrix_to_rotvec(host.servo.R))
        return v

    def _settled(self, instr: Instruction, k: int, m: MotionState, f: ForceState,
                 t: TermState, xdot: np.ndarray, resolution_N: float) -> bool:
        """Force axes flat over the window (within the sensor's quantisation too: a
        reading dithering by a count either side spans ``settle_spread_counts``), a force
        axis' mean near its set-point — a free axis has none: it yields until still, and
        one tilted into the contact's normal keeps reading that normal's share, which it
        cannot yield away — and the position axes still."""
        s = self.settings
        if not m.done:
            return False
        buf = t.settle_buf
        n = buf.shape[0]
        start = f.ramp_done_k if f.ramp is not None else 0
        if m.end_k is not None:
            start = max(start, m.end_k)
        if k + 1 - start < n:
            return False
        if f.axes:
            hi, lo, mean = buf.max(axis=0), buf.min(axis=0), buf.mean(axis=0)
            modes = [md for md in instr.spec.modes if md is not AxisMode.POSITION]
            counts_N = s.settle_spread_counts * resolution_N * (1.0 + 1e-9)
            for i, fd in enumerate(f.axis_F_d):
                rot = not np.any(f.axes[i][:3])
                spread = max(s.settle_error_Nm if rot else max(s.settle_spread_N, counts_N),
                             s.settle_spread_rel * abs(fd))
                if hi[i] - lo[i] > spread:
                    return False
                if (modes[i] is not AxisMode.FREE
                        and abs(mean[i] - fd) > settle_tolerance(fd, rot, s)):
                    return False
        Om = instr.spec.Omega
        v = Om @ xdot
        return bool(
            np.linalg.norm(v[:3]) < s.reach_speed_m_s
            and np.linalg.norm(v[3:]) < s.reach_angular_speed_rad_s
        )

    def _reached(self, host: DecoderHost, instr: Instruction, k: int, m: MotionState,
                 t: TermState, x: np.ndarray, xdot: np.ndarray) -> bool:
        """The reach verdict of this tick (``runtime.rules.ReachRule.verdict``)."""
        s = self.settings
        assert m.end_k is not None
        Om = instr.spec.Omega
        sp = host.setpoint
        e = np.zeros(6)
        e[:3] = sp.x_d - x
        e[3:] = matrix_to_rotvec(sp.R_d @ host.servo.R.T)
        e = Om @ e
        v = Om @ xdot
        e_m, e_rad = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
        verdict, t.reach_ok_ticks = s.reach.verdict(
            e_m, e_rad, float(np.linalg.norm(v[:3])), float(np.linalg.norm(v[3:])),
            ok_ticks=t.reach_ok_ticks, ticks_after=k - m.end_k,
            period_s=self.period_s, allowance_s=t.reach_allowance_s, settling=t.settling)
        if verdict is Reach.NOT_REACHED:
            raise Fault(
                "not_reached",
                f"the move did not reach its target: {e_m * 1e3:.1f} mm, "
                f"{math.degrees(e_rad):.1f}° off {t.reach_allowance_s:.3g} s after its "
                "trajectory ended",
                instr.source, float(host.t_s),
            )
        return verdict is Reach.REACHED

    # --- the instruction ends ----------------------------------------------------------

    def off_setpoint(self, instr: Instruction, k: int, f: ForceState, t: TermState,
                     ending: Ending) -> tuple[OffSetpoint, ...]:
        """The force-controlled axes of a force/free/torque instruction ending on its
        duration, settled or a (non-fault) timeout whose mean over the last 50 ms (the
        settle buffer, this tick included) is off F_d by more than the settle tolerance,
        or whose mean |F − F_d| there is over ``OFF_RINGING`` × it (a ringing force)."""
        if (instr.phase is not Phase.FORCE or instr.kind.value not in ("force", "free")
                or ending not in (Ending.DURATION, Ending.SETTLED, Ending.TIMEOUT)
                or not f.axes):
            return ()
        buf = t.settle_buf
        n = min(buf.shape[0], k + 1)  # the ticks this instruction has sampled
        rows = [(k - j) % buf.shape[0] for j in range(n)]
        window = buf[rows]
        mean = window.mean(axis=0)
        modes = [mo for mo in instr.spec.modes if mo is not AxisMode.POSITION]
        names = [AXES[i] for i, mo in enumerate(instr.spec.modes) if mo is not AxisMode.POSITION]
        tilted = bool(np.any(np.abs(np.asarray(instr.spec.S_f) - np.eye(3)) > 1e-12)) or \
            bool(np.any(np.abs(np.asarray(instr.spec.S_tau) - np.eye(3)) > 1e-12))
        out: list[OffSetpoint] = []
        for i, (u, fd) in enumerate(zip(f.axes, f.axis_F_d, strict=True)):
            if modes[i] is not AxisMode.FORCE:
                continue
            rot = not np.any(u[:3])
            tol = settle_tolerance(fd, rot, self.settings)
            got = float(mean[i])
            mae = float(np.mean(np.abs(window[:, i] - fd)))
            if abs(got - fd) <= tol and mae <= OFF_RINGING * tol:
                continue
            out.append(OffSetpoint(
                line=instr.source.line, text=instr.source.text.strip(),
                axis=axis_words(u) if tilted else names[i], got=got, want=fd,
                tolerance=tol, unit="N·m" if rot else "N", ended=ending.value,
                mean_abs_error=mae))
        return tuple(out)
