"""The safe stop: how a run that faulted (or was interrupted) ends, and what it achieved.

Position control everywhere at the current pose (backed off the surface along the sensed
force if in contact), a settle of ``SimConfig.safe_stop_settle_s`` with the monitors and
watchdogs off, then a report measured at its end (``SafeStop``: the words ``cosmos run``
prints must be true). A state that is not finite cannot be held: the arm is reset to
rest first (the simulator's; a real arm's state is always finite).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from runtime.errors import Fault
from runtime.instructions import Phase, Spec
from runtime.rules import CONTACT_THRESHOLD_N

if TYPE_CHECKING:
    from runtime.gains import ResolvedGains
    from runtime.loop.boundary import PlantBoundary
    from runtime.loop.config import SimConfig
    from runtime.servo import Servo, Setpoint


@dataclass(frozen=True)
class SafeStop:
    """What the latest safe stop achieved (``Simulation.safe_stop_report``), measured at
    its end: the words ``cosmos run`` prints after a fault must be true."""

    uncontrolled_joints: tuple[int, ...] = ()
    """Joints (1-based) the torque watchdog found not following their torque: the stop
    cannot hold them (their motor delivers nothing; friction and the surface do)."""
    backed_off: bool = False
    """The stop began in contact and backed the tool off against the sensed force."""
    force_after_N: float = 0.0
    """|F_s| (translational) at the end of the stop."""
    contact_N: float = CONTACT_THRESHOLD_N
    """Above this the tool still touches something (``SimConfig.contact_N``)."""
    sensor_trusted: bool = True
    """False after a ``sensor_fault``: the reading (and so ``force_after_N``) says nothing."""
    unreachable: str = ""
    """Why the stop could not run at all (a driver's robot no longer answers: the lost
    connection; the robot's own reaction stops it); empty when it ran."""

    def words(self) -> str:
        """``the arm was stopped safely (…)``, or what it could not do."""
        if self.unreachable:
            return ("the arm was NOT stopped by the loop: it could not reach the robot "
                    f"({self.unreachable}); the robot's own safety reaction stops it when "
                    "its controller hears nothing (check it before going near)")
        touching = self.sensor_trusted and self.force_after_N > self.contact_N
        if not self.sensor_trusted and not self.uncontrolled_joints:
            return ("the arm was stopped safely (position control"
                    + (", backed off against the last reading" if self.backed_off else "")
                    + "; the force sensor is faulty: what it reads now means nothing)")
        if not self.uncontrolled_joints:
            return ("the arm was stopped safely (position control"
                    + (", backed off the surface" if self.backed_off and not touching else "")
                    + (f"; the tool still touches something, {self.force_after_N:.2f} N"
                       if touching else "") + ")")
        js = self.uncontrolled_joints
        names = (f"joint {js[0]} is" if len(js) == 1
                 else "joints " + ", ".join(map(str, js)) + " are")
        return (f"the arm was NOT fully stopped: {names} not under control (no torque "
                "reaches it: only its friction and what the tool rests on hold it); the "
                "other joints were told to hold the pose (position control)"
                + (f"; the tool still presses on something with {self.force_after_N:.2f} N"
                   if touching else ""))


class Stoppable(Protocol):
    """What the safe stop drives of the loop (``runtime.loop.core.ServoLoop``)."""

    boundary: PlantBoundary
    servo: Servo
    setpoint: Setpoint
    F_s: np.ndarray
    lost_joints: set[int]

    def resolve_gains(self) -> ResolvedGains: ...

    def restart_torque_queue(self) -> None: ...

    def settle(self, ticks: int) -> None: ...


class SafeStopper:
    """The safe stop's procedure for one loop's settings (``SimConfig``: ``back_off_m``,
    ``contact_N``, ``safe_stop_settle_s``) at servo period T (s)."""

    def __init__(self, config: SimConfig, servo_period_s: float) -> None:
        self._back_off_m = config.back_off_m
        self._contact_N = config.contact_N
        self._settle_ticks = round(config.safe_stop_settle_s / servo_period_s)

    def run(self, loop: Stoppable, fault: Fault | None) -> SafeStop:
        """Stop ``loop`` (its monitors and watchdogs already off) after ``fault``."""
        boundary, servo = loop.boundary, loop.servo
        if not (np.all(np.isfinite(np.asarray(boundary.q)))
                and np.all(np.isfinite(boundary.qd))):
            boundary.reset(None)
            loop.restart_torque_queue()
        servo.update_dynamics(np.asarray(boundary.q))
        x = servo.x_slow.copy()
        F = loop.F_s[:3]
        f_mag = float(np.linalg.norm(F))
        backed_off = math.isfinite(f_mag) and f_mag > self._contact_N
        if backed_off:
            x -= self._back_off_m * F / f_mag  # F is what the tool exerts: back off against it
        loop.setpoint.hold(x, servo.R_slow)
        servo.set_settling(False)
        servo.set_task(Spec.position_everywhere(), Phase.FREE, np.zeros(6), loop.resolve_gains())
        loop.restart_torque_queue()
        loop.settle(self._settle_ticks)
        f_after = float(np.linalg.norm(loop.F_s[:3]))
        return SafeStop(
            uncontrolled_joints=tuple(sorted(loop.lost_joints)), backed_off=backed_off,
            force_after_N=f_after if math.isfinite(f_after) else 0.0,
            contact_N=float(self._contact_N),
            sensor_trusted=fault is None or fault.kind != "sensor_fault")
