"""The decoder's thresholds and defaults (``DecoderSettings``; docs/decoder.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

from runtime.rules import (
    FRAME_SLIDE_SPEED_M_S,
    MAX_TIMED_ANGULAR_SPEED_RAD_S,
    MAX_TIMED_SPEED_M_S,
    NORMAL_MIN_FORCE_N,
    PAYLOAD_INERTIA_MARGIN,
    LineRule,
    ReachRule,
    contact_threshold_N,
)
from runtime.trajectory import DEFAULT_ACCEL_M_S2, DEFAULT_ANGULAR_ACCEL_RAD_S2

if TYPE_CHECKING:
    from runtime.compensator import ContactModel


@dataclass(frozen=True)
class FrameSettings:
    """The thresholds of the frames that follow the task (``runtime.decoder.frames``;
    ``runtime.rules``' values by default)."""

    min_force_N: float = NORMAL_MIN_FORCE_N
    """No contact normal is estimated from a smaller mean force (out of contact)."""
    slide_speed_m_s: float = FRAME_SLIDE_SPEED_M_S
    """Below this tangential speed the tool sticks: the normal (and the motion frame's x)
    holds."""
    max_lean_rad: float = math.radians(10.0)
    """Sliding means a velocity within this of the estimated tangent plane: a faster
    normal speed is a transient (pressing in, a bounce), and the normal holds. The
    estimate lags the surface by one update (10 ms at 100 Hz: 0.1° around a 100 mm
    cylinder at 2 cm/s)."""
    normal_smoothing_s: float = 0.050
    """The estimates made while sliding are smoothed with this time constant (0: none).
    Unsmoothed, the estimate, the frame, the force's direction and the tool's normal
    speed closed a loop: on the 20° slope at 10 mm/s the normal swung ±1.6° at about
    8 Hz. The lag it adds: τ × the normal's rate of turn (0.6° along a 100 mm cylinder at
    2 cm/s)."""
    redesign_rad: float = math.radians(2.0)
    """The gains are designed again for the turned frames once they have turned this far
    since the last design (at most one design per update): the sampled damper's bound
    k_v T d ≤ 1 depends on the force axes' direction (the PUMA's d is 1.6 along z, 7.3
    along x at home), and with the start's gains a force axis turned 14° around a
    cylinder rang at half the servo rate into saturation."""
    max_friction: float = 1.0
    """A reading whose component along the sliding velocity is over this × the rest (a
    friction coefficient over 1) or against the motion is no Coulomb friction (a
    transient): the normal holds."""


@dataclass(frozen=True)
class DecoderSettings:
    """The decoder's thresholds and defaults (all SI; see docs/decoder.md). The rules the
    checker shares (the speed caps, the contact threshold's raise, the reach verdict)
    are ``runtime.rules``'; these fields default to its values."""

    max_speed_m_s: float = MAX_TIMED_SPEED_M_S
    """Speed cap for moves given by duration when the instruction sets no speed limit."""
    max_angular_speed_rad_s: float = MAX_TIMED_ANGULAR_SPEED_RAD_S
    accel_m_s2: float = DEFAULT_ACCEL_M_S2
    payload_inertia_margin: float = PAYLOAD_INERTIA_MARGIN
    """A contact threshold is at least this × the reading the sensor's own payload gives
    while the approach accelerates (``runtime.rules.contact_threshold_N``)."""
    angular_accel_rad_s2: float = DEFAULT_ANGULAR_ACCEL_RAD_S2
    # reached: after the trajectory ends, settle the pose error (bounded in time; the
    # rule and its meaning: runtime.rules.ReachRule, which ``reach`` builds from these)
    reach_tol_m: float = ReachRule.tol_m
    reach_tol_rad: float = ReachRule.tol_rad
    reach_speed_m_s: float = ReachRule.speed_m_s
    reach_angular_speed_rad_s: float = ReachRule.angular_speed_rad_s
    reach_move_tol_m: float = ReachRule.move_tol_m
    reach_move_tol_rad: float = ReachRule.move_tol_rad
    reach_move_speed_m_s: float = ReachRule.move_speed_m_s
    reach_move_angular_speed_rad_s: float = ReachRule.move_angular_speed_rad_s
    reach_settle_s: float = ReachRule.settle_s
    reach_move_settle_min_ticks: int = ReachRule.move_settle_min_ticks
    reach_settle_max_s: float = ReachRule.settle_max_s
    reach_settle_time_constants: float = ReachRule.settle_time_constants
    reach_move_settle_time_constants: float = ReachRule.move_settle_time_constants
    reach_check_samples: int = LineRule.samples
    """Points along a straight-line move checked before it starts (``LineRule``) ..."""
    reach_check_sigma_min_m: float = LineRule.sigma_min_m
    """... each must keep σ_min at least this (1.5 × the loop's 0.02 m fault threshold)."""
    reach_fault_m: float = ReachRule.fault_m
    reach_fault_rad: float = ReachRule.fault_rad
    # settled: force axes flat and near F_d over a window, position axes still
    settle_window_s: float = 0.050
    """The ticks within the last 50 ms, at least ``settle_min_ticks`` (``settle_ticks``)."""
    settle_min_ticks: int = 3
    """At 50 Hz round(50 ms / 20 ms) = 2 ticks, 20 ms apart, called a force still rising
    at 27 N/s settled 0.9 N off: 3 ticks at least, so the spread sees the trend."""
    settle_spread_N: float = 0.25
    settle_spread_rel: float = 0.05
    settle_spread_counts: float = 3.0
    """A force axis' spread may be this many of the sensor's counts (a reading dithering
    by a count either side of a value: the UR10's wrist free axes, 0.44 N)."""
    settle_error_N: float = 0.25
    settle_error_rel: float = 0.05
    settle_error_Nm: float = 0.0125
    """Torque axes: 0.25 N at the sensors' 0.05 m torque arm (spread and mean)."""
    # smooth takeover impact/approach → force control
    smooth_takeover: bool = True
    """False: F_d steps at the switch (for comparison)."""
    force_ramp_s: float = 0.020
    unload_ramp_margin: float = 0.5
    """A takeover that unloads the contact towards a small force ramps at least this ×
    1.5 ΔF/(ω₀ |F_end|) (``ForceSchedule.takeover_ramp_s``; 0: always ``force_ramp_s``). 0.5
    measured best: 128 contacts at the 1 N preload (200/250 Hz, both sensors, 0.5–4
    in/s) lost 70 at 0, 2 at 0.5, 5 at 1.0; Figure 5 at 200 Hz keeps its 20 ms."""
    unload_ramp_max_s: float = 0.25
    unload_step_min_s: float = 0.020
    """A force step between two force statements that unloads the contact ramps like an
    unloading takeover when its bound (``ForceSchedule.unloading_step``) is over this: the
    loop takes a shorter one as a step (the examples' 2:1 steps need 5–9 ms)."""
    unload_after_contact: bool = True
    """The unloading ramp also right after an undamped contact (not only after IMPACT)."""
    unload_reset_integral: bool = True
    """At the end of an unloading takeover the force integral starts afresh: it learnt
    the friction that resisted the tool lifting off the stuck contact (+15 N, the wrist
    at 250 Hz), which now points the wrong way; unwinding it took 0.2 s, and the 1 N
    preload ended 0.56 N short."""
    # the impact transition (eq. 24) and what keeps the contact during it
    impact_hold_N: float = 2.0
    """Holding force along the approach during the impact transition (× the gains'
    ``impact_hold``). Eq. 24's pure damping lets the contact spring push the tool back
    until the force is about zero. 2 N: with 1 N (the compiler's contact preload) the
    wrist at 200 Hz still lost the contact at 4 and 8 in/s, friction off (its payload
    mode rides ±1.5 N on the decaying force); with 2 N at no speed (docs/decoder.md)."""
    impact_hold_ramp_s: float = 0.030
    """The holding force ramps in from 0 over this time (nothing added at the impact)."""
    impact_hold_end: float = 0.25
    """... and down to this fraction of itself over the transition's last ramp (0.5 N):
    with friction a tool held at 2 N sticks there and the first force step creeps (the
    PUMA's wrist, Figure 6 at 200 Hz: 0.95 oz off at the end of its first step with a
    constant hold, 0.14 oz ramped down to 0.5 N); the rebound that loses the contact
    comes 50–70 ms in, before the ramp down (the ablation still counts no bounce)."""
    contact_model: ContactModel | None = None
    """The contact a force law's takeover designs from (``gains force law compensator``;
    e.g. ``cosmos identify``'s fit); None = the host's (``DecoderHost.contact_model``)."""
    # contact lost while force-controlled
    contact_lost_rel: float = 0.10
    contact_lost_min_N: float = 0.25
    contact_lost_window_s: float = 0.100
    contact_drop_speed_m_s: float = 1e-3
    contact_drop_deg: float = 30.0
    """A force falling away is no lost contact while the tool moves the way the force
    pushes (faster than ``contact_drop_speed_m_s``) within ``contact_drop_deg`` of an
    ``until moved`` condition's direction: the drop the instruction waits for."""
    # frames that follow the task
    frames: FrameSettings = FrameSettings()

    @cached_property
    def reach(self) -> ReachRule:
        """The reach verdict with these settings' tolerances (``runtime.rules.ReachRule``)."""
        return ReachRule(
            tol_m=self.reach_tol_m, tol_rad=self.reach_tol_rad,
            speed_m_s=self.reach_speed_m_s,
            angular_speed_rad_s=self.reach_angular_speed_rad_s,
            move_tol_m=self.reach_move_tol_m, move_tol_rad=self.reach_move_tol_rad,
            move_speed_m_s=self.reach_move_speed_m_s,
            move_angular_speed_rad_s=self.reach_move_angular_speed_rad_s,
            settle_s=self.reach_settle_s,
            move_settle_min_ticks=self.reach_move_settle_min_ticks,
            settle_max_s=self.reach_settle_max_s,
            settle_time_constants=self.reach_settle_time_constants,
            move_settle_time_constants=self.reach_move_settle_time_constants,
            fault_m=self.reach_fault_m, fault_rad=self.reach_fault_rad)

    def line(self) -> LineRule:
        """Whether a straight-line move may start, with these settings' samples and margin
        (``runtime.rules.LineRule``: `cosmos check` asks it with the defaults)."""
        return LineRule(samples=self.reach_check_samples,
                        sigma_min_m=self.reach_check_sigma_min_m)

    def reach_allowance_s(self, kp_pos: float, kp_ori: float | None = None, *,
                          settling: bool = False) -> float:
        """How long after its trajectory a move may take to settle before it is judged
        (s): ``runtime.rules.ReachRule.allowance_s``."""
        return self.reach.allowance_s(kp_pos, kp_ori, settling=settling)

    def contact_threshold_N(self, threshold_N: float, mass_past_kg: float) -> float:
        """A contact threshold raised, if need be, above the reading of the sensor's own
        payload while the approach accelerates (``runtime.rules.contact_threshold_N``)."""
        return contact_threshold_N(threshold_N, mass_past_kg, accel_m_s2=self.accel_m_s2,
                                   margin=self.payload_inertia_margin)
