"""A higher-order digital force compensator designed from the identified contact model
(the paper's section 9: "a higher order and a more robust force control compensator";
``gains force law compensator``). The argument for the design is in docs/servo.md.

Two degrees of freedom along the force axis u (one axis; the others keep eq. 22/23):

- a **reference model** — the identified contact m_eff ẍ + k_e x = f, sampled with a
  zero-order hold at the servo period — driven by a discrete state feedback that
  places both its poles at p = exp(−ω_r T): the model goes from the present force to
  F_d critically damped (no overshoot) as fast as ω_r allows. Its input f_ff is the
  feed-forward, its force r = k_e x_m and velocity v_m the trajectory the arm should
  follow. (With the paper's (1 + k_f) F_d the set-point's whole step reaches the loop
  at once and overshoots; here the step is shaped by a model of the plant itself.)
- the **feedback** acts on the error from that trajectory with the run-time's own
  force gains: k_f (r − F_s) + k_i ∫(r − F_s), and the servo's damping −k_v m_z ẋ
  becomes −k_v m_z (ẋ − v_m) (the compensator adds k_v m_z v_m). The loop's stability
  margins are therefore those of eq. 22/23's default design; only the reference path
  changes, plus
- a **friction feed-forward** of 40 % of the model's Coulomb friction along the axis
  in the direction the reference model moves (it fades as the model settles), so a
  step is not held back as long by the joints' stiction.

(A notch on F_s at the identified resonance was tried and dropped: at 500 Hz and
1 kHz its phase lag at the loop's crossover raised the wrist's overshoot, 12 → 17 %
and 16 → 23 %; docs/servo.md.)

The servo calls ``command`` once per tick (runtime/servo.py, one delimited hook) to
replace the u-component of its force command; nothing here allocates per tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

COMP_OMEGA_T = 3.0
"""The reference model's poles: p = exp(−COMP_OMEGA_T) per servo period (0.05: nearly
two-tick deadbeat), at most ``COMP_OMEGA_MAX`` rad/s."""
COMP_OMEGA_MAX = 2500.0
INTEGRAL_LIMIT_N = 30.0
COMP_FRICTION_FRACTION = 0.4
"""The part of the model's Coulomb friction fed forward (not all: it varies with pose)."""
FRICTION_V_M_S = 1e-3
"""The friction feed-forward's direction is tanh(v_m / this): smooth through v_m = 0."""


@dataclass(frozen=True)
class ContactModel:
    """The contact along the force axis: what ``runtime.identify`` fits, or the
    plant's own values (the run-time's defaults use the same source as the gains)."""

    k_e_N_m: float
    m_eff_kg: float
    resonance_hz: float | None = None
    friction_N: float = 0.0
    """Coulomb friction along the axis (N): the reference model's motion is pushed
    through it by ``COMP_FRICTION_FRACTION`` of it, in the model velocity's direction."""


def _two_mass_modes(m_arm: float, m_past: float, k_s: float, k_env: float
                    ) -> tuple[float, float]:
    """The two modes (rad/s) of arm mass — k_s — payload — k_env — ground."""
    M = np.diag([m_arm, m_past])
    K = np.array([[k_s, -k_s], [-k_s, k_s + k_env]])
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)
    return float(math.sqrt(w2[0])), float(math.sqrt(w2[1]))


def plant_contact_model(sim: Any, u: np.ndarray | None = None) -> ContactModel:
    """The simulated plant's own contact model along u (default base z): k_e (eq. 19),
    m_eff = 1/(uᵀΛ⁻¹u) at the current pose, the description's Coulomb friction at the
    tool (0 with friction off); for the wrist the payload's mode on the sensor and
    table springs, and m_eff = k_e/ω_lo², the mass the contact mode moves (the payload
    sits on the 5× stiffer table: only (k_s/(k_s + k_env))² of it moves with the arm).
    What ``runtime.identify`` fits; the tests hold the fit to 10 % of it."""
    if u is None:
        u = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    m_eff, _ = sim.effective_mass(u)
    plant = sim.plant
    k_e = float(plant.k_effective_N_m)
    res: float | None = None
    sensor = plant.sensor
    if getattr(sensor.kind, "value", "") == "wrist":
        m_p = float(sensor.mass_past_kg)
        w_lo, w_hi = _two_mass_modes(m_eff - m_p, m_p, float(sensor.k_sensor_N_m),
                                     float(plant.config.k_env_N_m))
        m_eff = k_e / w_lo**2
        res = w_hi / (2.0 * math.pi)
    desc = getattr(plant, "description", None)
    fric = float(getattr(desc, "friction_at_tool_N", 0.0)) if plant.config.friction else 0.0
    return ContactModel(k_e, float(m_eff), res, fric)


class ForceCompensator:
    """The compensator along the unit 6-vector ``u`` (base frame) for servo period T.

    ``m_z_kg`` = uᵀΛu (the servo's damping mass), kf, ki (1/s), kv (1/s): the run-time's
    force gains (``ResolvedGains``)."""

    def __init__(self, model: ContactModel, u: np.ndarray, servo_period_s: float,
                 m_z_kg: float, kf: float, ki: float, kv: float) -> None:
        self.model = model
        self.u = np.array(u, dtype=float)
        T = self.T = float(servo_period_s)
        k, m = model.k_e_N_m, model.m_eff_kg
        w = math.sqrt(k / m)
        C, S = math.cos(w * T), math.sin(w * T)
        # ZOH of m ẍ + k x = f: s⁺ = Ad s + Bd f, s = (x, ẋ).
        self.Ad = np.array([[C, S / w], [-w * S, C]])
        self.Bd = np.array([(1.0 - C) / k, S / (m * w)])
        wr = min(COMP_OMEGA_T / T, COMP_OMEGA_MAX)
        p = math.exp(-wr * T)
        self.pole = p
        # Ackermann: K = [0 1] [B, A B]⁻¹ (A − p I)².
        ctrb = np.column_stack([self.Bd, self.Ad @ self.Bd])
        phi = (self.Ad - p * np.eye(2)) @ (self.Ad - p * np.eye(2))
        self.K = np.array([0.0, 1.0]) @ np.linalg.solve(ctrb, phi)
        self.k_e = k
        self.friction_ff_N = COMP_FRICTION_FRACTION * float(model.friction_N)
        self.kf, self.ki_T, self.kv_mz = float(kf), float(ki) * T, float(kv) * float(m_z_kg)
        self.x_m = 0.0
        self.v_m = 0.0
        self.x_d = 0.0
        self.integral_N = 0.0

    @property
    def reference_N(self) -> float:
        """The reference model's force r = k_e x_m (along u)."""
        return self.k_e * self.x_m

    def start(self, F_s_u: float, v_u: float) -> None:
        """A new force phase: the model starts where the arm is (its force, its
        velocity); the integral starts at zero."""
        self.x_m = F_s_u / self.k_e
        self.v_m = v_u
        self.integral_N = 0.0

    def set_desired(self, F_d_u: float) -> None:
        self.x_d = F_d_u / self.k_e

    def command(self, F_s_u: float, v_u: float) -> float:
        """The force command along u for this tick (N), the model advanced one period.

        ``F_s_u``: the sensed force along u; ``v_u``: the tool's velocity along u (the
        servo's damping on it stays in the servo; this adds k_v m_z v_m)."""
        # feed-forward: the model's own state feedback towards x_d
        ex, ev = self.x_m - self.x_d, self.v_m
        f_ff = self.k_e * self.x_d - (self.K[0] * ex + self.K[1] * ev)
        r = self.k_e * self.x_m
        err = r - F_s_u
        self.integral_N = max(-INTEGRAL_LIMIT_N,
                              min(INTEGRAL_LIMIT_N, self.integral_N + self.ki_T * err))
        f = f_ff + self.kf * err + self.integral_N + self.kv_mz * self.v_m
        if self.friction_ff_N:
            f += self.friction_ff_N * math.tanh(self.v_m / FRICTION_V_M_S)
        # advance the model one period under f_ff
        Ad, Bd = self.Ad, self.Bd
        x, v = self.x_m, self.v_m
        self.x_m = Ad[0, 0] * x + Ad[0, 1] * v + Bd[0] * f_ff
        self.v_m = Ad[1, 0] * x + Ad[1, 1] * v + Bd[1] * f_ff
        return f
