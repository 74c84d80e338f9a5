"""The loop's gain design: ``runtime.gains.default_gains`` fed with this arm's rates,
contact springs, effective masses at the current pose and latency, the damping capped
over the whole force/free subspace."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from runtime.gains import ResolvedGains, coupled_kv_free, default_gains, move_gains
from runtime.instructions import AxisMode, Gains, Spec, weighted_projector

if TYPE_CHECKING:
    from runtime.loop.boundary import ContactSprings
    from runtime.servo import Servo


class GainDesign:
    """Designs the default gains of a task (``resolve``) for servo period T (s),
    ``latency_periods`` and the contact ``ContactSprings``; the effective masses come
    from the servo's slow level at the current pose.

    ``prepare(requests)`` designs a run's tasks before its first tick, at the pose the
    run begins in, and ``resolve`` then answers them from that table (until the next
    ``prepare`` or ``forget``): a real arm's instruction boundary must not spend a
    servo period on the design (a driver's loop, ``SimConfig.slow_level = "spread"``)."""

    def __init__(self, servo: Servo, contact: ContactSprings, servo_period_s: float,
                 latency_periods: int, friction_at_tool_N: float) -> None:
        self._servo = servo
        self._contact = contact
        self._T = servo_period_s
        self._latency = latency_periods
        self._friction_at_tool_N = friction_at_tool_N
        self._prepared: dict[tuple[Gains | None, Spec | None], ResolvedGains] = {}

    def prepare(self, requests: Iterable[tuple[Gains | None, Spec | None]]) -> None:
        """Design each (gains, spec) of ``requests`` now (and the hold's, ``resolve()``),
        for ``resolve`` to answer from."""
        self._prepared = {}
        table = {}
        for key in ((None, None), *requests):
            if key not in table:
                table[key] = self.resolve(*key)
        self._prepared = table

    def forget(self) -> None:
        """Design at each ``resolve`` again."""
        self._prepared = {}

    def resolve(self, gains: Gains | None = None, spec: Spec | None = None, *,
                settling: bool = False) -> ResolvedGains:
        """The default gains for this arm's rates, contact stiffness, current effective
        mass and latency, with every non-None field of ``gains`` taking precedence;
        ``settling``: a settling move's motion gains over them (``move_gains``).

        The force loop is designed along the spec's first FORCE axis (else its first
        free translational axis, else base z). The damping gains are capped over the
        whole force/free subspace (torque axes included): one k_v multiplies Ω̃ΛΩ̃, and
        along a free ry, say, the sampled damper's factor (uᵀΛu)(uᵀΛ⁻¹u) is 3× z's.
        """
        if self._prepared:
            done = self._prepared.get((gains, spec))
            if done is not None:
                return done
        servo = self._servo
        u = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
        if spec is not None:
            modes = [m.value for m in spec.modes[:3]]
            i = modes.index("force") if "force" in modes else (
                modes.index("free") if "free" in modes else -1)
            if i >= 0:
                u[:3] = np.asarray(spec.S_f)[i]
        m_eff, m_z = servo.m_eff(u)
        damper = m_z / m_eff
        free_damper = None
        if spec is not None and spec.has_force_axes:
            # kv_force is capped over the force axes, kv_free over the free ones: each
            # subspace's damper factor bounds its own gain.
            R6 = np.asarray(spec.task_rotation)
            is_free = spec.mask(AxisMode.FREE)
            P_free = weighted_projector(R6, is_free)
            damper = max(damper, servo.damper_factor(np.asarray(spec.Omega_tilde) - P_free))
            if is_free.any():
                free_damper = servo.damper_factor(P_free)
        # A free axis meets the surface's tangential stick spring (forceloop: gains.py).
        m_free = m_eff
        if spec is not None and "free" in (modes := [m.value for m in spec.modes[:3]]):
            u_free = np.zeros(6)
            u_free[:3] = np.asarray(spec.S_f)[modes.index("free")]
            m_free = servo.m_eff(u_free)[0]
        contact = self._contact
        g = default_gains(
            self._T,
            float(contact.k_effective_N_m),
            m_eff,
            self._latency,
            m_z_kg=m_z,
            damper_factor=damper,
            k_tangential_N_m=float(contact.k_tangential_N_m),
            m_free_kg=m_free,
            free_damper_factor=free_damper,
            friction_at_tool_N=self._friction_at_tool_N,
            overrides=gains,
        )
        if free_damper is not None and spec is not None and g.kv_free is not None:
            # Force and free axes share one damper, coupled through Λ: its worst direction
            # mixes them, so its multiplier over both together bounds kv_free too, with
            # the free axes scaled by √(kv_free/kv). (R6, is_free: the force/free
            # subspace above, which set free_damper.)
            Omt = np.asarray(spec.Omega_tilde)

            def multiplier(r: float) -> float:
                S = weighted_projector(R6, np.where(is_free > 0.0, math.sqrt(r), 1.0))
                return servo.damper_factor(Omt, S)

            T_eff = self._T * (1 + self._latency)
            kv_free = coupled_kv_free(g.kv_force, g.kv_free, multiplier, T_eff)
            if kv_free != g.kv_free:
                g = replace(g, kv_free=kv_free)
        if settling:
            g = move_gains(g, self._T, self._latency, gains)
        return g
