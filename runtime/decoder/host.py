"""What the decoder drives (``DecoderHost``): the loop's side of the seam, in full.

Every servo tick the decoder reads the loop's clock, measurements and estimates, writes
the set-point and tells the servo the task; at an instruction's start it also asks for
the gains, the kinematics and the controller's knowledge of the contact. That is all of
it: the loop (``runtime.loop.ServoLoop``, over any plant boundary; ``Simulation`` over
the simulated plant) implements it, and so does the tests' ``FakeSim``
(tests/runtime/test_decoder.py) over a kinematic stand-in. mypy holds each to the whole
protocol: no member is optional, so no feature switches itself off on a host that
lacks it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from runtime.compensator import ContactModel
    from runtime.gains import ResolvedGains
    from runtime.instructions import Gains, Phase, Spec
    from runtime.laws.base import AxisCommand
    from runtime.sensors import SensorSpec
    from runtime.servo import ServoSettings, Setpoint


class ArmState(Protocol):
    """The arm's measured joint state and its force sensor (``ServoLoop.boundary``, the
    plant boundary)."""

    @property
    def q(self) -> np.ndarray:
        """Joint angles (n,) rad."""
        ...

    @property
    def qd(self) -> np.ndarray:
        """Joint speeds (n,) rad/s."""
        ...

    @property
    def sensor(self) -> SensorSpec:
        """The force sensor (its payload raises the contact threshold)."""
        ...


class ArmLimits(Protocol):
    """The arm's own limits (``ServoLoop.robot``, a ``RobotDescription``)."""

    @property
    def velocity_limit_rad_s(self) -> tuple[float, ...]:
        """Each joint's speed limit (rad/s): a joint move too fast for them is lengthened."""
        ...


class Kinematics(Protocol):
    """The arm's kinematic model (``ServoLoop.model``, a ``RobotModel``); base frame."""

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The tool's x (3,) m and R (3, 3) at q."""
        ...

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J (6, n) at q."""
        ...

    def jdot_qdot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """J̇ q̇ (6,) at (q, q̇)."""
        ...

    def follow_line(self, q0: np.ndarray, p0: np.ndarray, R0: np.ndarray, dp: np.ndarray,
                    w: np.ndarray, *, samples: int = ..., sigma_min_m: float = ...,
                    q_end: np.ndarray | None = None) -> str | None:
        """Why the straight line p0 + f dp, exp(f [w]×) R0 cannot be followed from q0 (out
        of reach, a joint limit, σ_min under ``sigma_min_m``), or None (the joints at its
        end then in ``q_end``, if given): ``runtime.rules.LineRule``."""
        ...


class ContactKnowledge(Protocol):
    """What the controller assumes of the contact it presses on (``ServoLoop.contact``,
    the boundary's ``ContactSprings``: the simulator's own springs, a driver's declared
    ones)."""

    @property
    def k_effective_N_m(self) -> float:
        """k_e (N/m): sensor and environment in series (eq. 19), rated."""
        ...


class OperationalCoefficients(Protocol):
    """The servo's slow-level coefficients the decoder reads (``Coefficients``)."""

    @property
    def J(self) -> np.ndarray:
        """J (6, n) at the latest slow update."""
        ...

    @property
    def Lambda(self) -> np.ndarray:
        """Λ (6, 6) kg, at the latest slow update."""
        ...


class ServoPort(Protocol):
    """What the decoder reads from and tells the servo (``runtime.servo.Servo``)."""

    compensator: AxisCommand | None
    """The force law's axis command (``ForceLaw.take_over`` installs it)."""

    @property
    def x(self) -> np.ndarray:
        """The operational position estimate of the latest tick (3,) m."""
        ...

    @property
    def R(self) -> np.ndarray:
        """The orientation estimate of the latest tick (3, 3)."""
        ...

    @property
    def xdot(self) -> np.ndarray:
        """ẋ of the latest tick (6,) m/s and rad/s."""
        ...

    @property
    def coef(self) -> OperationalCoefficients: ...

    @property
    def settings(self) -> ServoSettings: ...

    @property
    def spec(self) -> Spec:
        """The specification it was last given."""
        ...

    @property
    def phase(self) -> Phase: ...

    @property
    def gains(self) -> ResolvedGains | None: ...

    @property
    def F_d(self) -> np.ndarray:
        """The desired force acting (6,), base frame (its Ω̃ part)."""
        ...

    def set_task(self, spec: Spec, phase: Phase, F_d: np.ndarray,
                 gains: ResolvedGains) -> None: ...

    @property
    def slow_updates(self) -> int:
        """Slow-level updates so far (a following frame is updated at each)."""
        ...

    def set_frames(self, spec: Spec, F_d: np.ndarray, gains: ResolvedGains) -> None:
        """The running task with its frames turned (same modes; F_d (6,) re-expressed,
        base frame; the gains for them): nothing restarts (``Servo.set_frames``)."""
        ...

    def set_posture(self, q_rad: np.ndarray | tuple[float, ...] | None) -> None:
        """The null-space posture (None: the arm's home); ValueError for a wrong size."""
        ...

    def reset_motion_integral(self) -> None: ...

    @property
    def settling_key(self) -> object:
        """The record of the settling move the servo holds (``set_settling``; None: none)."""
        ...

    def set_settling(self, on: bool, key: object = None) -> None:
        """A settling move (or a hold going on settling one) starts, with its record: the
        servo feeds the joints' friction forward; False: it is over."""
        ...

    def reset_force_integral(self) -> None: ...

    def m_eff(self, u: np.ndarray) -> tuple[float, float]:
        """(1/(uᵀΛ⁻¹u), uᵀΛu) kg along the unit 6-vector u."""
        ...


class DecoderHost(Protocol):
    """Everything the decoder reads, writes and calls on the loop that drives it."""

    @property
    def servo_period_s(self) -> float: ...

    @property
    def t_s(self) -> float:
        """Simulated time of the current tick (s)."""
        ...

    @property
    def F_s(self) -> np.ndarray:
        """The sensed force of this tick (6,), base frame, N and N·m."""
        ...

    @property
    def setpoint(self) -> Setpoint:
        """The motion set-point the decoder writes each tick (the servo reads it)."""
        ...

    @property
    def servo(self) -> ServoPort: ...

    @property
    def model(self) -> Kinematics: ...

    @property
    def boundary(self) -> ArmState: ...

    @property
    def robot(self) -> ArmLimits: ...

    @property
    def contact(self) -> ContactKnowledge: ...

    def contact_model(self, u: np.ndarray) -> ContactModel:
        """The contact along the unit 6-vector u at the current pose that a force law
        designs from (the compensator's; the simulator's own on a ``Simulation``)."""
        ...

    def resolve_gains(self, gains: Gains, spec: Spec, *, settling: bool = False
                      ) -> ResolvedGains:
        """The default gains for this loop and ``spec``, under the instruction's overrides;
        ``settling``: a settling move's (``runtime.gains.move_gains``)."""
        ...


def xdot_now(host: DecoderHost) -> np.ndarray:
    """ẋ = J q̇ of this tick (6,), as the servo's tick is about to form it (the estimate
    ``servo.xdot`` is one tick old)."""
    return host.servo.coef.J @ host.boundary.qd
