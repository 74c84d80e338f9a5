"""The advisor bridge: runtime.advisor's word on the script's loops, as warnings.

- the force loop at the rates, sensor, arm and force law (``force_loop_advice``): at the
  ``rates`` line, or at the first force statement when the script runs at the defaults;
- the user's force gains (``force_gains_advice``): at the ``gains force`` line;
- the position loop at the servo rate (``motion_advice``): at the ``rates`` line when the
  derived motion gain leaves the arm short of where a move may end, and at a ``gains
  motion kp`` too soft to reach.

The advice after the walk (``give``) is given once per script or session
(``CheckState.advised`` …), only for a script that uses that loop, and never after a
failed ``sensor``, ``robot`` or ``rates`` statement (it would be about a setup the script
did not mean); the warning at ``gains motion kp`` is given at once, and dropped after a
failed ``robot``. The contact the advice assumes takes ``--k-env`` (``Pass.k_env_N_m``).
"""

from __future__ import annotations

import math

from cosmos_lang.language.check.state import Pass
from cosmos_lang.language.errors import Span, warning
from runtime.advisor import MotionAdvice, force_gains_advice, force_loop_advice, motion_advice
from runtime.gains import FORCE_LAWS
from runtime.rates import (
    DEFAULT_SERVO_RATE_HZ,
    default_dynamics_rate,
    dynamics_rate_problem,
    servo_rate_problem,
)
from runtime.rules import PRELOAD_N
from runtime.scenes.description import DEFAULT_FRICTION as SURFACE_FRICTION


class Advice:
    """Notes which loops a script uses while the walk goes; ``give()`` at its end."""

    def __init__(self, p: Pass) -> None:
        self.p = p
        self.force_at: tuple[Span, str] | None = None
        """The first statement that controls a force, and the force law in force there."""
        self.motion_at: Span | None = None
        """The first move with the derived motion gains."""

    def uses_force(self, span: Span) -> None:
        """A statement that controls a force: the rates will be advised on (once)."""
        if self.force_at is None:
            law = self.p.state.gains.force_law or FORCE_LAWS[0]
            self.force_at = (self.p.frame.site or span, law)

    def uses_motion(self, span: Span) -> None:
        """A move with the derived motion gains: the rates will be advised on (once)."""
        if self.motion_at is None and self.p.state.gains.kp_pos is None:
            self.motion_at = self.p.frame.site or span

    def give(self) -> None:
        """The advice on the loops the script used (after the walk)."""
        self._force_loop()
        self._force_gains()
        self._motion()

    def motion_gains(self, kp_pos: float, span: Span) -> None:
        """``gains motion kp``: a warning when the position loop it makes at the script's
        servo rate stops short of where a move may end (runtime.advisor.motion_advice)."""
        p = self.p
        s = p.state
        advice = motion_advice(s.setup.servo_rate_hz or DEFAULT_SERVO_RATE_HZ, p.sensor, p.arm,
                               kp_pos=kp_pos, kv_pos=s.gains.kv_pos,
                               k_env_N_m=p.k_env_N_m)  # fmt: skip
        if advice.problem is not None:
            p.of["robot"].append(warning(
                advice.problem, span, f"a kp of {_stiff_kp(advice):g} or more reaches "
                "(docs/language.md, Gains)"))

    def slide(self, distance_m: float, pressed_N: float, span: Span) -> None:
        """A move while pressing with the user's ``gains motion kp``: a warning when the
        position loop stops short against the joints' friction and the surface's
        (µ · the press, ``runtime.advisor.motion_advice``). The derived gains carry a
        motion integral that wins it."""
        p = self.p
        s = p.state
        if s.gains.kp_pos is None or p.failed("robot") or p.failed("sensor"):
            return
        servo = self._servo_rate()
        if servo is None:
            return
        advice = motion_advice(servo, p.sensor, p.arm, kp_pos=s.gains.kp_pos,
                               kv_pos=s.gains.kv_pos, k_env_N_m=p.k_env_N_m,
                               surface_friction_N=SURFACE_FRICTION * pressed_N,
                               distance_m=distance_m)  # fmt: skip
        if advice.problem is not None:
            p.diags.append(warning(
                f"this slide under a {pressed_N:.3g} N press: {advice.problem}", span,
                f"a kp of {_stiff_kp(advice):g} or more reaches, or the derived motion "
                "gains (docs/language.md, Gains)"))

    def _servo_rate(self) -> float | None:
        """The script's servo rate when the advice can speak for its setup: None after a
        failed ``sensor``/``robot``/``rates`` statement or at a servo rate that is itself
        an error."""
        p = self.p
        if p.failed("sensor") or p.failed("robot") or "rates" in p.unresolved:
            return None
        servo = p.state.setup.servo_rate_hz or DEFAULT_SERVO_RATE_HZ
        return None if servo_rate_problem(servo) else servo

    def _force_loop(self) -> None:
        """The force loop at the rates, sensor, arm and force law the script runs with: a
        warning at the ``rates`` line when the loop cannot serve force control (at the
        first force statement when the script runs at the default rates)."""
        p = self.p
        s = p.state
        if self.force_at is None or s.advised:
            return
        servo = self._servo_rate()
        if servo is None:
            return
        dyn = s.setup.dynamics_rate_hz or default_dynamics_rate(servo)
        if dynamics_rate_problem(dyn, servo):
            return  # already an error at the rates line
        s.advised = True
        where, law = self.force_at
        advice = force_loop_advice(servo, dyn, p.sensor, p.arm, force_law=law,
                                   k_env_N_m=p.k_env_N_m)  # fmt: skip
        if advice.problem is None:
            return
        self._at_rates(advice.problem, where,
                       f"at the default rates (servo {servo:g} Hz, dynamics {dyn:g} Hz)",
                       "docs/servo.md lists the advice for every rate and sensor")  # fmt: skip

    def _force_gains(self) -> None:
        """The user's force gains: a warning at the ``gains force`` line when, at the
        script's rates and sensor, the sampled force loop they make diverges or rings.
        Once per such statement."""
        p = self.p
        s = p.state
        span = s.force_gains_span
        if span is None or self.force_at is None or s.force_gains_advised is span:
            return
        servo = self._servo_rate()
        if servo is None:
            return
        s.force_gains_advised = span
        advice = force_gains_advice(servo, p.sensor, p.arm, s.gains,
                                    preload_N=PRELOAD_N, k_env_N_m=p.k_env_N_m)  # fmt: skip
        if advice is not None and advice.problem is not None:
            p.diags.append(warning(
                advice.problem, span, "docs/language.md, Gains: what kf, kv and ki do"))

    def _motion(self) -> None:
        """The position loop at the script's servo rate: a warning at the ``rates`` line
        when the derived motion gain leaves the arm stopped by its joints' friction
        further off than a move may end (``not_reached``)."""
        p = self.p
        s = p.state
        if self.motion_at is None or s.motion_advised:
            return
        servo = self._servo_rate()
        if servo is None:
            return
        s.motion_advised = True
        advice = motion_advice(servo, p.sensor, p.arm, k_env_N_m=p.k_env_N_m)
        if advice.problem is None:
            return
        self._at_rates(advice.problem, self.motion_at, "at the default rates",
                       "use a faster servo rate (docs/servo.md lists the advice for every "
                       "rate), or give stiffer 'gains motion kp N kv N'")  # fmt: skip

    def _at_rates(self, message: str, first_use: Span, defaults: str, hint: str) -> None:
        """A warning about the rates: at the ``rates`` line, or, for a script that runs at
        the default rates, at the statement that first used the loop, saying so."""
        rates = self.p.state.rates_span
        if rates is None:
            message = f"{defaults}: {message}"
        self.p.diags.append(warning(message, first_use if rates is None else rates, hint))


def _stiff_kp(advice: MotionAdvice) -> float:
    """The smallest round kp (1/s²) whose friction error is within the reach fault."""
    return float(math.ceil(advice.kp_reaching / 100.0) * 100.0)
