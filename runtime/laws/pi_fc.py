"""The force law ``pi_fc``: ``pi`` plus a feed-forward of a fraction of the model's joint
Coulomb friction (the servo's ``ServoSettings.friction_fraction`` term, outside the
impact transition, which only damps) and a first-order pre-filter on the desired force
in the force phase (it shapes steps for the closed loop; the impact's holding force has
no loop to shape, and lagging its ramp let the UR5's wrist bounce). docs/servo.md,
"Force laws × rates × sensors".
"""

from __future__ import annotations

from collections.abc import Mapping

from runtime.instructions import Phase
from runtime.laws.base import ForceLaw, LawGains, LoopModel

FRICTION_FRACTION = 0.8
"""The fraction of the model's joint Coulomb friction fed forward
(``runtime.servo.ServoSettings.friction_fraction``; the advisor's loop model leaves the
rest for the force loop to beat)."""
FRICTION_SPEED_RAD_S = 0.02
"""The joint speed at which the feed-forward follows the joint's velocity sign in full
(``runtime.servo.ServoSettings.friction_speed_rad_s``; the advisor's motion probe too)."""
FRICTION_TORQUE_BAND = 0.1
"""At rest the feed-forward reaches c F_c when the law's own torque at the joint reaches
this fraction of F_c (``runtime.servo.ServoSettings.friction_torque_band``)."""
FORCE_PREFILTER = 1.1
"""The desired force's pre-filter time constant, in units of 1/ω_f (Figure 6 at 500 Hz:
1.0 overshot 26 %, 1.2 rose in 6.4 ms; docs/servo.md)."""


class PiFc(ForceLaw):
    """``pi`` with the joints' Coulomb friction fed forward and F_d pre-filtered."""

    name = "pi_fc"
    compensates_friction = True

    def designed_gains(self, omega_f_rad_s: float) -> Mapping[str, float]:
        return {"force_prefilter_s": FORCE_PREFILTER / omega_f_rad_s}

    def prefilter_s(self, g: LawGains, phase: Phase) -> float:
        return g.force_prefilter_s if phase is Phase.FORCE else 0.0

    def feeds_friction_forward(self, phase: Phase) -> bool:
        return phase is not Phase.IMPACT

    def loop(self, g: LawGains, friction_at_tool_N: float) -> LoopModel:
        return LoopModel(ki=g.ki_force, friction_N=friction_at_tool_N * (1.0 - FRICTION_FRACTION))


LAW = PiFc()
