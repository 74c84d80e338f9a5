"""The Python API's scripted driver: a list of ``Segment`` run in order (tests and benches
drive the loop with it instead of the language)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from runtime.instructions import Gains, Phase, Source, Spec

if TYPE_CHECKING:
    from runtime.loop.core import ServoLoop


@dataclass(frozen=True)
class Segment:
    """One step of a scripted run (the Python API tests and benches use instead of
    the language).

    The set-point starts where the previous segment's ended (or at the measured
    pose if ``from_measured``), jumps by ``step_m`` (base frame) and moves at
    ``velocity_m_s``. It lasts ``duration_s``, or, if ``contact_N`` is set, ends early
    once F_s · u > contact_N with u the unit velocity direction (a guarded move).
    ``gains`` override the defaults; ``line`` is traced as the source line.
    """

    duration_s: float
    spec: Spec = field(default_factory=Spec.position_everywhere)
    phase: Phase = Phase.FREE
    F_d: tuple[float, ...] = (0.0,) * 6
    velocity_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    step_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gains: Gains = field(default_factory=Gains)
    contact_N: float | None = None
    from_measured: bool = False
    line: int = 0


class ScriptedDriver:
    """Runs a list of ``Segment`` in order (a Driver)."""

    def __init__(self, segments: list[Segment] | tuple[Segment, ...]) -> None:
        self.segments = tuple(segments)
        self.current_source: Source | None = None
        self.contact_t_s: float | None = None
        self.segment_start_s: list[float] = []
        self._i = -1
        self._end_tick = 0
        self._x0 = np.zeros(3)
        self._t0_tick = 0
        self._u = np.zeros(3)
        self._v_d = np.zeros(3)

    def begin(self, sim: ServoLoop) -> None:
        self._i = -1
        self.segment_start_s = []

    def _start(self, sim: ServoLoop, seg: Segment) -> None:
        if seg.from_measured:
            sim.setpoint.hold(sim.servo.x, sim.servo.R)
        self._x0 = sim.setpoint.x_d + np.asarray(seg.step_m, dtype=float)
        self._t0_tick = sim.tick_count
        self._end_tick = sim.tick_count + round(seg.duration_s / sim.servo_period_s)
        v = np.asarray(seg.velocity_m_s, dtype=float)
        n = float(np.linalg.norm(v))
        self._u = v / n if n > 0 else v
        sim.setpoint.v_d[:3] = v
        sim.setpoint.v_d[3:] = 0.0
        self._v_d = sim.setpoint.v_d[:3]  # a view: what tick() integrates
        sim.setpoint.a_d[:] = 0.0
        sim.servo.set_settling(False)
        sim.servo.set_task(
            seg.spec, seg.phase, np.asarray(seg.F_d), sim.resolve_gains(seg.gains, seg.spec)
        )
        self.current_source = Source(line=seg.line) if seg.line else None
        self.segment_start_s.append(sim.t_s)

    def tick(self, sim: ServoLoop) -> bool:
        if self._i < 0 or sim.tick_count >= self._end_tick or self._contact(sim):
            self._i += 1
            if self._i >= len(self.segments):
                return False
            self._start(sim, self.segments[self._i])
        dt = (sim.tick_count - self._t0_tick) * sim.servo_period_s
        x_d = sim.setpoint.x_d
        np.multiply(self._v_d, dt, out=x_d)
        x_d += self._x0
        return True

    def _contact(self, sim: ServoLoop) -> bool:
        seg = self.segments[self._i]
        if seg.contact_N is None:
            return False
        if float(sim.F_s[:3] @ self._u) > seg.contact_N:
            if self.contact_t_s is None:
                self.contact_t_s = sim.t_s
            return True
        return False
