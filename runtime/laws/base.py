"""The force law's interface (``ForceLaw``): everything one law decides, in one object.

A law is chosen by name (``gains force law NAME``; ``ResolvedGains.force_law``, the
name the listing and JSON print) and looked up in the registry (``runtime.laws``). Its
object answers, at the boundaries only (never per tick):

- **gains** (``runtime.gains``): its own defaults on top of the common design
  (``designed_gains``) and what it fixes whatever the script sets (``fixed_gains``);
- **the servo's command along the force axes** (``runtime.servo.Servo.set_task``):
  the terms of eq. 22/23 the servo folds into its fast level — the desired force's
  pre-filter (``prefilter_s``), the Coulomb feed-forward at the joints
  (``feeds_friction_forward``), and whether an ``AxisCommand`` may replace the command
  along its axis (``keeps_axis_command``);
- **its loop model for the advisor** (``runtime.advisor``): the 1-D sampled loop's
  integral and the friction left for it to beat (``loop``), and a warning of its own
  (``loop_problem``);
- **its takeover** (the decoder, on entering force control): what it installs then
  (``take_over``).

The defaults here are eq. 22/23 with the integral on the force error (the law ``pi``):
a law overrides what differs. A new law is one new file in runtime/laws/ with one
subclass, and its instance named in the registry.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Protocol

import numpy as np

from runtime.instructions import Phase, Spec

if TYPE_CHECKING:
    from runtime.compensator import ContactModel


class LawGains(Protocol):
    """The gains a law reads (``runtime.gains.ResolvedGains``; the units there)."""

    @property
    def kf(self) -> float: ...

    @property
    def kv_force(self) -> float: ...

    @property
    def ki_force(self) -> float: ...

    @property
    def force_prefilter_s(self) -> float: ...


class AxisCommand(Protocol):
    """A force command along one axis that replaces the servo's own there, every tick
    (``Servo.compensator``; the law ``compensator``'s ``ForceCompensator``)."""

    integral_N: float
    """Its own force integral (N): the decoder restarts it with the servo's."""

    @property
    def u(self) -> np.ndarray:
        """The axis, a unit 6-vector, base frame."""
        ...

    def set_desired(self, F_d_u: float) -> None:
        """The desired force along u (N), at each ``set_task``."""
        ...

    def align(self, u: np.ndarray) -> None:
        """The axis turned to the unit 6-vector ``u`` (base frame): a frame that follows
        the task turns it (``Servo.set_frames``)."""
        ...

    def command(self, F_s_u: float, v_u: float) -> float:
        """The force command along u (N) for this tick, from the sensed force and the
        tool's velocity along u."""
        ...


class TakeoverServo(Protocol):
    """What a law's takeover may read and set on the servo (``runtime.servo.Servo``)."""

    compensator: AxisCommand | None

    def m_eff(self, u: np.ndarray) -> tuple[float, float]:
        """(1/(uᵀΛ⁻¹u), uᵀΛu) kg along the unit 6-vector u."""
        ...


class TakeoverHost(Protocol):
    """What a law's takeover may touch on the loop: a part of
    ``runtime.decoder.host.DecoderHost``, which the decoder hands it."""

    @property
    def servo(self) -> TakeoverServo: ...

    def contact_model(self, u: np.ndarray) -> ContactModel:
        """The contact along the unit 6-vector u at the current pose a law designs from."""
        ...


@dataclass(frozen=True)
class LoopModel:
    """The sampled force loop along one axis as the advisor analyses it for a law
    (``runtime.gains.closed_force_loop``)."""

    ki: float
    """The integral gain the loop carries (1/s; 0: no integral state)."""
    friction_N: float
    """The joints' Coulomb friction at the tool left for the law to beat (N)."""


@dataclass(frozen=True)
class ForceEntry:
    """A force-controlled instruction starting (phase FORCE, with force or free axes):
    what a law's takeover is told."""

    spec: Spec
    axes: Sequence[np.ndarray]
    """Its force and free axes, base-frame unit 6-vectors, in the spec's order."""
    gains: LawGains
    period_s: float
    continues: bool
    """The previous instruction was force-controlled under the same spec: what the law
    installed then runs on."""
    contact_model: ContactModel | None
    """The contact the decoder was told to assume (``DecoderSettings.contact_model``,
    e.g. ``cosmos identify``'s fit); None: the host's (``DecoderHost.contact_model``)."""
    F_s: np.ndarray
    """The sensed force of this tick (6,), base frame."""
    xdot: np.ndarray
    """ẋ = J q̇ of this tick (6,), as the servo's tick is about to form it."""


class ForceLaw:
    """One force law (see the module docstring). Stateless: one instance per law."""

    name: ClassVar[str]
    """The word ``gains force law NAME`` selects it by."""
    compensates_friction: ClassVar[bool] = False
    """It feeds the joints' friction forward (the advisor's remedy for a loop too slow
    for the friction names such laws)."""

    # --- gains (runtime.gains) -------------------------------------------------------

    def designed_gains(self, omega_f_rad_s: float) -> Mapping[str, float]:
        """This law's own defaults on top of the common design (``ResolvedGains`` field
        names); ``omega_f_rad_s`` is the force loop's designed natural frequency."""
        return {}

    def fixed_gains(self) -> Mapping[str, float]:
        """The gains this law fixes whatever the script sets (``ResolvedGains`` fields)."""
        return {}

    # --- the servo's command (runtime.servo) ------------------------------------------

    def prefilter_s(self, g: LawGains, phase: Phase) -> float:
        """The time constant (s) of the first-order pre-filter on the desired force in
        this phase (0: F_d as it is)."""
        return 0.0

    def feeds_friction_forward(self, phase: Phase) -> bool:
        """Whether the servo adds its Coulomb feed-forward at the joints in this phase
        (``ServoSettings.friction_fraction``)."""
        return False

    def keeps_axis_command(self, phase: Phase) -> bool:
        """Whether an ``AxisCommand`` installed by the takeover stays in this phase (the
        servo drops it otherwise)."""
        return False

    # --- the loop model for the advisor (runtime.advisor) ----------------------------

    def loop(self, g: LawGains, friction_at_tool_N: float) -> LoopModel:
        """The 1-D loop the advisor analyses with the gains ``g`` on an arm whose joints'
        Coulomb friction is ``friction_at_tool_N`` at the tool."""
        return LoopModel(ki=g.ki_force, friction_N=friction_at_tool_N)

    def loop_problem(self, friction_limited_error_N: float, *, where: str,
                     friction_N: float, figures: str) -> str | None:
        """A warning of this law's own once the loop serves otherwise (None: none)."""
        return None

    # --- the takeover (runtime.decoder) ---------------------------------------------

    def take_over(self, host: TakeoverHost, entry: ForceEntry) -> None:
        """On entering a force-controlled instruction, after the servo was given its
        posture and before its task: what the law installs in ``host.servo``."""
        return None
