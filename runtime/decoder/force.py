"""Force scheduling: the desired force of each tick on the force axes.

- **the takeover** into force control right after an impact or a contact: F_d ramps
  from the force at which the new law gives what the previous one gave at that tick
  (``takeover_force``) to the set-point, over ``force_ramp_s`` — longer where the ramp
  unloads the contact spring towards a small force (``takeover_ramp_s``), and then
  with the force integral started afresh at its end;
- **a ramp cut short** by the previous instruction's end goes on in this one, to this
  one's set-point (a `wait until force` met on an impact's transient);
- **the impact transition's holding force** along the contact direction (ramped in,
  held, ramped down to ``impact_hold_end``);
- **the law's takeover** (``ForceLaw.take_over``: the compensator's installation).

docs/decoder.md, "Contact, impact and the force takeover".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from runtime.decoder.host import DecoderHost, xdot_now
from runtime.decoder.report import Ending
from runtime.decoder.settings import DecoderSettings
from runtime.gains import ResolvedGains
from runtime.instructions import AxisMode, Instruction, Phase, Spec
from runtime.laws import ForceEntry
from runtime.trajectory import ForceRamp


def force_axes(spec: Spec) -> list[np.ndarray]:
    """The task-frame axes that are force-controlled or free, as base-frame unit 6-vectors
    (rows of ``spec.task_rotation``), in the spec's order."""
    R6 = spec.task_rotation
    return [R6[i].copy() for i, m in enumerate(spec.modes) if m is not AxisMode.POSITION]


SET_POINT_ROUNDING_N = 1.0e-9
"""A force axis' set-point below this (N, N·m) is zero: the projection of F_d (base frame)
back on a rotated task frame's axes leaves 1e-16 N of rounding on an axis given none,
which would count as a force to hold (and to lose: ``contact_lost``)."""


def axis_set_points(spec: Spec, axes: list[np.ndarray], F_d: np.ndarray) -> list[float]:
    """The set-point (N, N·m) along each of ``force_axes(spec)``: none on a free axis (it
    holds no force: no contact to lose), the projection of F_d (6,), base frame, on a force
    axis, its rounding (``SET_POINT_ROUNDING_N``) zero."""
    modes = [m for m in spec.modes if m is not AxisMode.POSITION]
    out = []
    for u, m in zip(axes, modes, strict=True):
        fd = float(u @ F_d) if m is AxisMode.FORCE else 0.0
        out.append(fd if abs(fd) >= SET_POINT_ROUNDING_N else 0.0)
    return out


@dataclass(frozen=True)
class Previous:
    """What the instruction before left for this one: its spec, phase, ending and gains
    (at a run's start: what the servo was last told, no ending)."""

    spec: Spec | None
    phase: Phase | None
    ending: Ending | None
    gains: ResolvedGains | None


@dataclass(frozen=True)
class CutRamp:
    """A takeover ramp the previous instruction ended in the middle of."""

    F_d: np.ndarray
    """Its desired force when it ended (6,), base frame."""
    left_s: float
    """The time it had left (s)."""
    unloading: bool
    spec: Spec


@dataclass
class ForceState:
    """The running instruction's desired force and how it is scheduled."""

    axes: list[np.ndarray]
    """Its force and free axes (``force_axes``)."""
    axis_F_d: list[float]
    """The set-point along each of them (N or N·m)."""
    F_d: np.ndarray
    """This tick's desired force (6,), base frame."""
    ramp: ForceRamp | None = None
    ramp_from: tuple[float, ...] | None = None
    """The desired force the ramp started from (base frame)."""
    ramp_done_k: int = 0
    """The tick the ramp reaches the set-point on."""
    unloading: bool = False
    """The ramp unloads the contact (``ForceSchedule.takeover_ramp_s``)."""
    hold_F: np.ndarray | None = None
    """IMPACT: the full holding force (6,), base frame, that F_d ramps to."""
    hold_ramp_k: int = 0
    hold_end_k: int | None = None
    """IMPACT: the tick the transition ends on (its duration; None: none given)."""
    hold_scale: float = 0.0


class ForceSchedule:
    """The force side of the decoder (see the module docstring)."""

    def __init__(self, settings: DecoderSettings) -> None:
        self.settings = settings
        self.period_s = 0.0
        self.cut_ramp: CutRamp | None = None
        self.contact_dir: np.ndarray | None = None
        """The direction (3,) the last approach made contact along (None: none yet)."""
        self.last_F_d = np.zeros(6)
        """The desired force (6,), base frame, the previous instruction ended with."""

    def begin(self, host: DecoderHost) -> None:
        self.period_s = float(host.servo_period_s)
        self.cut_ramp = None
        self.last_F_d = np.array(host.servo.F_d, dtype=float)  # the REPL: what the servo holds

    # --- an instruction starts --------------------------------------------------------

    def start(self, host: DecoderHost, instr: Instruction, gains: ResolvedGains,
              prev: Previous, n_duration: int | None) -> ForceState:
        """The instruction's force axes and desired force, with the smooth takeover
        after an impact or contact, or the rest of a ramp cut short."""
        s = self.settings
        frc = force_axes(instr.spec)
        f = ForceState(axes=frc, axis_F_d=axis_set_points(instr.spec, frc, instr.F_d),
                       F_d=np.zeros(6))
        f.F_d[:] = instr.F_d
        cut = self.cut_ramp
        if s.smooth_takeover and self._takeover(instr, prev):
            F0 = self.takeover_force(host, instr, gains, prev)
            ramp_s = self.takeover_ramp_s(host, frc, f.axis_F_d, F0, prev)
            self._begin_ramp(f, instr, F0, ramp_s, unloading=ramp_s > s.force_ramp_s)
        elif (s.smooth_takeover and cut is not None and instr.phase is Phase.FORCE
              and (carried := self._carried_axes(frc, instr, cut))):
            # The previous instruction ended inside its takeover ramp (a `wait until force`
            # met on the impact's transient, 3 ms in): the ramp goes on from where it was to
            # this instruction's set-point, for at least what it had left. Cut short, the
            # drop from the transient to the preload comes at once and the tool springs off
            # the surface (contact lost).
            F0 = np.array(instr.F_d, dtype=float)
            for u in carried:
                F0 += (float(u @ cut.F_d) - float(u @ F0)) * u
            self._begin_ramp(f, instr, F0, max(s.force_ramp_s, cut.left_s),
                             unloading=cut.unloading)
        elif (s.smooth_takeover and instr.phase is Phase.FORCE and prev.phase is Phase.FORCE
              and (step := self.unloading_step(host, frc, f.axis_F_d)) is not None):
            # A step between two force statements that unloads the contact towards a small
            # force (−45 oz to −4 oz): stepped, the law's first command throws the tool off
            # the surface, where the joints' friction holds it (contact lost). It ramps as
            # an unloading takeover does, from the force the previous statement held.
            dF0, ramp_s = step
            self._begin_ramp(f, instr, instr.F_d + dF0, ramp_s, unloading=True)
        self.cut_ramp = None
        if instr.phase is Phase.IMPACT:
            self._start_hold(f, instr, gains, n_duration)
        return f

    def take_over(self, host: DecoderHost, instr: Instruction, f: ForceState,
                  gains: ResolvedGains, prev: Previous) -> None:
        """The force law's takeover on entering a force-controlled instruction
        (``ForceLaw.take_over``), after the servo has its posture, before its task."""
        if instr.phase is not Phase.FORCE or not f.axes:
            return
        gains.law.take_over(host, ForceEntry(
            spec=instr.spec, axes=f.axes, gains=gains, period_s=self.period_s,
            continues=prev.phase is Phase.FORCE and prev.spec == instr.spec,
            contact_model=self.settings.contact_model, F_s=host.F_s, xdot=xdot_now(host)))

    def _start_hold(self, f: ForceState, instr: Instruction, gains: ResolvedGains,
                    n_duration: int | None) -> None:
        """The impact transition's holding force: ``impact_hold_N`` × the gains'
        ``impact_hold`` along the contact direction, on the instruction's force axes,
        ramped in from 0 over ``impact_hold_ramp_s`` (none without a contact direction,
        or with ``gains impact hold 0``: the paper's pure eq. 24)."""
        scale = float(gains.impact_hold or 0.0)
        if self.contact_dir is None or scale <= 0.0 or self.settings.impact_hold_N <= 0.0:
            return
        F = np.zeros(6)
        F[:3] = (scale * self.settings.impact_hold_N) * self.contact_dir
        F = instr.spec.Omega_tilde @ F
        if not np.any(F):
            return
        f.hold_F = F
        f.hold_ramp_k = max(1, round(self.settings.impact_hold_ramp_s / self.period_s))
        f.hold_end_k = n_duration

    def _hold_scale(self, f: ForceState, k: int) -> float:
        """The held force's fraction at tick k: up from 0 over the ramp, 1 through the
        middle of the transition, down to ``impact_hold_end`` over the last ramp (the
        force law then starts from the preload-sized hold, not a stuck 2 N)."""
        n = f.hold_ramp_k
        up = min(1.0, k / n)
        if f.hold_end_k is None:
            return up
        left = f.hold_end_k - k
        end = self.settings.impact_hold_end
        down = end + (1.0 - end) * max(0.0, min(1.0, left / n))
        return min(up, down)

    def _begin_ramp(self, f: ForceState, instr: Instruction, F0: np.ndarray, ramp_s: float,
                    *, unloading: bool) -> None:
        """The instruction's F_d ramps from F0 (base frame) to its set-point over ramp_s."""
        f.unloading = unloading
        f.ramp = ForceRamp(tuple(F0), tuple(instr.F_d), ramp_s)
        f.ramp_from = tuple(float(x) for x in F0)
        f.ramp.sample(0.0, f.F_d)
        # Whole ticks covering the ramp: rounded, a ramp of 2.5 ticks (20 ms at 125 Hz)
        # would stop at its 2nd and leave F_d short of the set-point for good.
        f.ramp_done_k = max(1, math.ceil(ramp_s / self.period_s - 1e-9))

    def takeover_ramp_s(self, host: DecoderHost, axes: list[np.ndarray],
                        F_d_axes: list[float], F0: np.ndarray, prev: Previous) -> float:
        """The takeover ramp's length (s): ``force_ramp_s``, longer where the ramp
        unloads the contact spring towards a small force.

        Unloading by ΔF means the tool moving off by ΔF/k_e; a smoothstep over τ peaks
        at 1.5 ΔF/τ, so the tool leaves at v = 1.5 ΔF/(k_e τ). Arriving at the final
        force F_end with that speed it swings on the contact spring (mass m_eff) by
        v/ω₀ (ω₀ = √(k_e/m_eff)) past its rest compression |F_end|/k_e: it lifts off
        unless 1.5 ΔF/τ < ω₀ |F_end|. That swing is undamped; the force loop's own
        damping shortens it, so τ is ``unload_ramp_margin`` (0.5) × that bound, at most
        ``unload_ramp_max_s``. A force growing (pressing harder) keeps ``force_ramp_s``.
        Why: after a damping-only impact joint stiction holds the tool at several times
        the 1 N preload (−6.8 N, the finger at 200 Hz and 1 in/s); over 20 ms the PI
        law's upward command broke the friction and the tool sprang off (contact lost).
        """
        s = self.settings
        ramp_s = s.force_ramp_s
        # After an impact transition the tool is at rest (stuck); right after an
        # undamped contact the force is the impact's transient, which the slower ramp
        # prolongs (the finger at 125 Hz and 4 in/s: at its range 32 ms instead of 24)
        # but which the 20 ms ramp turned into a rebound: 144 undamped contacts (PUMA
        # and UR5, both sensors, 125–1000 Hz, 0.5–4 in/s) lost 25 with it, 10 with
        # ``unload_after_contact`` (2 others now fault on the clipped reading, all 12 at
        # 125 Hz).
        if s.unload_ramp_margin <= 0.0 or (
                prev.phase is not Phase.IMPACT and not s.unload_after_contact):
            return ramp_s
        return min(max(ramp_s, self._unloading_s(host, axes, F_d_axes, F0)),
                   s.unload_ramp_max_s)

    def _unloading_s(self, host: DecoderHost, axes: list[np.ndarray], F_d_axes: list[float],
                     F0: np.ndarray) -> float:
        """The ramp (s) that unloads the contact from F0 (6,), base frame, to the
        set-points along ``axes`` without the tool leaving the surface:
        ``unload_ramp_margin`` × 1.5 ΔF/(ω₀ |F_end|) on the worst translational axis whose
        force falls towards a smaller one of the same sign (``takeover_ramp_s``); 0 where
        none does."""
        s = self.settings
        k_e = host.contact.k_effective_N_m
        ramp_s = 0.0
        if k_e <= 0.0 or s.unload_ramp_margin <= 0.0:
            return ramp_s
        for u, fd in zip(axes, F_d_axes, strict=True):
            if fd == 0.0 or not np.any(u[:3]):
                continue
            f0 = float(u @ F0)
            drop = abs(f0) - abs(fd)
            if f0 * fd <= 0.0 or drop <= 0.0:
                continue
            m_eff = float(host.servo.m_eff(u)[0])
            if not m_eff > 0.0:
                continue
            omega0 = math.sqrt(k_e / m_eff)
            ramp_s = max(ramp_s, s.unload_ramp_margin * 1.5 * drop / (omega0 * abs(fd)))
        return ramp_s

    def unloading_step(self, host: DecoderHost, axes: list[np.ndarray],
                       F_d_axes: list[float]) -> tuple[np.ndarray, float] | None:
        """A force step from the previous statement's set-point (``last_F_d``) that unloads
        the contact by more than the force loop follows: (the desired force (6,), base
        frame, to ramp from, the ramp's length s), or None when the unloading bound
        (``_unloading_s``) is within ``unload_step_min_s`` (the loop takes that step:
        Figure 5's −40 → −20 oz needs 9 ms) and the step stays a step."""
        s = self.settings
        ramp_s = self._unloading_s(host, axes, F_d_axes, self.last_F_d)
        if not ramp_s > s.unload_step_min_s:
            return None
        F0 = np.zeros(6)
        for u, fd in zip(axes, F_d_axes, strict=True):
            f0 = float(u @ self.last_F_d)
            if f0 * fd > 0.0 and abs(f0) > abs(fd):  # an axis that unloads: from f0
                F0 += (f0 - fd) * u
        return F0, min(ramp_s, s.unload_ramp_max_s)

    @staticmethod
    def _carried_axes(frc: list[np.ndarray], instr: Instruction,
                      cut: CutRamp) -> list[np.ndarray]:
        """The new instruction's force axes with a set-point (F_d ≠ 0) that were force or
        free axes of the instruction whose takeover ramp was cut short."""
        before = force_axes(cut.spec)
        F_d = np.asarray(instr.F_d, dtype=float)
        return [u for u in frc if float(u @ F_d) != 0.0
                and any(abs(float(u @ v)) > 1.0 - 1e-9 for v in before)]

    @staticmethod
    def _takeover(instr: Instruction, prev: Previous) -> bool:
        """A force instruction right after an impact, or right after contact was made."""
        if instr.phase is not Phase.FORCE:
            return False
        return prev.phase is Phase.IMPACT or prev.ending is Ending.CONTACT

    def takeover_force(self, host: DecoderHost, instr: Instruction, gains: ResolvedGains,
                       prev: Previous) -> np.ndarray:
        """F_d0 (6,), base frame: on each force axis entering force control with F_d ≠ 0,
        the desired force at which the servo's force law (eq. 22/23)

            F*_a = Ω̃ ((1 + k_f) F_d − k_f F_s) − k_v,force Λ_D ẋ

        gives what the previous law gave at this tick:

        - after IMPACT (eq. 24 with the held force H, F*_a = H − k_v,impact Λ_D ẋ):
          F_d0 = (k_f F_s + H + (k_v,force − k_v,impact) Λ_D ẋ) / (1 + k_f);
        - after a FREE approach where the axis was free (F_d = 0): F_d0 = 0;
        - after a FREE approach where the axis was position-controlled: the
          position law was holding the contact quasi-statically, F ≈ F_s, so F_d0 = F_s.

        Λ_D ẋ is the damped velocity as the servo forms it (Ω̃ΛΩ̃ẋ "projected", Λẋ
        "full"). The integral term starts at zero (the servo resets it on a phase change).
        """
        F_s = np.asarray(host.F_s, dtype=float)
        xdot = xdot_now(host)
        kf = float(gains.kf)
        Omt = instr.spec.Omega_tilde
        if prev.phase is Phase.IMPACT:
            servo = host.servo
            prev_gains = prev.gains if prev.gains is not None else gains
            Lam = servo.coef.Lambda
            LD_xdot = (Omt @ Lam @ Omt @ xdot if servo.settings.damping == "projected"
                       else Lam @ xdot)
            dk = float(gains.kv_force) - float(prev_gains.kv_impact)
            held = np.asarray(servo.F_d, dtype=float)
            F0_axes = (kf * F_s + held + dk * LD_xdot) / (1.0 + kf)
        else:
            assert prev.spec is not None
            F0_axes = Omt @ prev.spec.Omega @ F_s  # position-held axes: F_s; free axes: 0
        F0 = np.array(instr.F_d, dtype=float)
        for u in force_axes(instr.spec):
            fd = float(u @ F0)
            if fd != 0.0:
                F0 += (float(u @ F0_axes) - fd) * u
        return F0

    # --- per tick -----------------------------------------------------------------------

    def tick(self, host: DecoderHost, instr: Instruction, f: ForceState, k: int,
             gains: ResolvedGains) -> None:
        """Tick k's desired force to the servo, while a ramp or a holding force moves it;
        at the end of an unloading ramp the force integral starts afresh."""
        if f.ramp is not None and k > 0 and k <= f.ramp_done_k:
            f.ramp.sample(k * self.period_s, f.F_d)
            host.servo.set_task(instr.spec, instr.phase, f.F_d.copy(), gains)
            if f.unloading and k == f.ramp_done_k and self.settings.unload_reset_integral:
                host.servo.reset_force_integral()
        elif f.hold_F is not None and k > 0:
            scale = self._hold_scale(f, k)
            if scale != f.hold_scale:
                f.hold_scale = scale
                np.multiply(f.hold_F, scale, out=f.F_d)
                host.servo.set_task(instr.spec, instr.phase, f.F_d.copy(), gains)

    # --- a frame that follows the task turns ------------------------------------------

    @staticmethod
    def turn(f: ForceState, Q: np.ndarray, spec: Spec) -> None:
        """The running instruction's frames turned by Q (6×6, base frame: old task axes →
        new): its force axes are ``spec``'s, and this tick's desired force, a takeover
        ramp's ends and the impact's holding force turn with them (their task
        components, hence ``axis_F_d``, stay)."""
        f.axes = force_axes(spec)
        f.F_d[:] = Q @ f.F_d
        if f.ramp is not None:
            r = f.ramp
            f.ramp = ForceRamp(tuple(float(x) for x in Q @ np.asarray(r.F0)),
                               tuple(float(x) for x in Q @ np.asarray(r.F1)), r.duration_s)
        if f.hold_F is not None:
            f.hold_F = Q @ f.hold_F

    # --- the instruction ends ----------------------------------------------------------

    def finish(self, instr: Instruction, f: ForceState, k: int, ending: Ending,
               contact_dir: np.ndarray | None) -> None:
        """What the next instruction continues from: a ramp cut short, the contact's
        direction (an approach ended on contact; a free move without a guard leaves it)."""
        self.cut_ramp = None
        self.last_F_d = f.F_d.copy() if instr.phase is Phase.FORCE else np.zeros(6)
        if f.ramp is not None and k < f.ramp_done_k and instr.phase is Phase.FORCE:
            self.cut_ramp = CutRamp(f.F_d.copy(), (f.ramp_done_k - k) * self.period_s,
                                    f.unloading, instr.spec)
        if ending is Ending.CONTACT:
            if contact_dir is not None:
                self.contact_dir = np.array(contact_dir[:3], dtype=float)
        elif instr.phase is Phase.FREE and instr.termination.contact is None:
            self.contact_dir = None  # a free move: the contact is gone
