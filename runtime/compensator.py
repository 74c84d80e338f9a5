"""A higher-order digital force compensator designed from the identified contact model
(the paper's section 9: "a higher order and a more robust force control compensator";
``gains force law compensator``). The argument for the design is in docs/servo.md.

Along the force axis u (one axis; the others keep eq. 22/23) the command is eq. 22/23
with its integral — (1 + k_f) F_d − k_f F_s + k_i ∫(F_d − F_s), so the set-point's first
tick gives the default's one-tick kick (1 + k_f) ΔF_d — plus two model-based terms:

- **breakaway**: on the first tick of a set-point step, with the tool at rest, half the
  model's Coulomb friction (seen at the tool) in the direction the law pushes: the
  joints' stiction takes that much of the kick before the contact moves;
- **braking**: while the contact moves, the sampled contact model
  m_eff ẍ + c ẋ + k_e x = f − F_c sgn ẋ (zero-order hold over T, exact; c the contact's
  damping, x = (F_s − c ẋ)/k_e the spring's part of the reading) predicts where the
  contact comes to rest. The braking command is the model's deadbeat to F_d: two
  periods to (F_d, 0) while that is reachable without reversing, else zero velocity
  at the end of this period (the nearest stop that does not reverse), or a stop at F_d
  inside the period when the stiction then holds it. It replaces the law's command
  only where it brakes harder: eq. 22/23's damping −k_v m_z ẋ stays in the servo, and
  the compensator adds k_v m_z ẋ back when it brakes (the model's net force is what
  it commands).

At rest between steps it is eq. 22/23 with the integral exactly. The law
(``runtime.laws.compensator``) installs it as the servo's axis command
(``Servo.compensator``); the servo calls ``command`` once per tick to replace the
u-component of its force command; nothing here allocates per tick.

``plant_contact_model`` is the simulated plant's own contact model (what a
``Simulation`` gives the law as ``DecoderHost.contact_model``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from runtime.instructions import Sensor

if TYPE_CHECKING:
    from runtime.robots import RobotDescription
    from runtime.sensors import SensorSpec


class PlantSettings(Protocol):
    """The simulated plant's configuration, the part read here (``PlantConfig``)."""

    @property
    def k_env_N_m(self) -> float: ...

    @property
    def friction(self) -> bool: ...


class ContactPlant(Protocol):
    """What the plant's contact model reads of the simulated plant (``runtime.plant.Plant``;
    a protocol, so the language, which reaches this module, reaches no simulator)."""

    @property
    def k_effective_N_m(self) -> float: ...

    @property
    def k_env_N_m(self) -> float: ...

    @property
    def contact_damping_N_s_m(self) -> float: ...

    @property
    def sensor(self) -> SensorSpec: ...

    @property
    def config(self) -> PlantSettings: ...

    @property
    def description(self) -> RobotDescription: ...


class SimulatedArm(Protocol):
    """The simulated arm the plant's contact model is read from (``Simulation``)."""

    @property
    def plant(self) -> ContactPlant: ...

    def effective_mass(self, u: np.ndarray | None = None) -> tuple[float, float]:
        """(1/(uᵀΛ⁻¹u), uᵀΛu) kg along the unit 6-vector u at the current pose."""
        ...

INTEGRAL_LIMIT_N = 30.0
"""The integral's clamp (N), the servo's ``integral_limit_N``."""
KICK_FRICTION_FRACTION = 0.5
"""The breakaway feed-forward: this × the model's Coulomb friction at the tool, on a
step's first tick (0.5–0.8 are all within the default on Figures 5 and 6; the finger's
200 Hz overshoot grows with it, past the default's at 1.0: docs/servo.md)."""
KICK_BAND = 0.1
"""The breakaway's direction: clip(push / (this × F_c), −1, 1), smooth through zero."""
BRAKE_FRICTION_FRACTION = 0.5
"""The kinetic friction the braking model assumes, × the model's Coulomb friction (the
friction along u depends on which joints move; 1.0 ran the unloading finger off the
table)."""
BRAKE_HOLD_FRACTION = 0.8
"""A stop inside the period is held if the command is within this × F_c of F_d."""
BRAKE_MIN_SPEED_M_S = 1e-3
"""Below this speed along u the contact is at rest (the law's own creep is left alone)."""


@dataclass(frozen=True)
class ContactModel:
    """The contact along the force axis: what ``runtime.identify`` fits, or the
    plant's own values (the run-time's defaults use the same source as the gains)."""

    k_e_N_m: float
    m_eff_kg: float
    resonance_hz: float | None = None
    friction_N: float = 0.0
    """Coulomb friction along the axis (N): the breakaway and braking use fractions."""
    damping_N_s_m: float = 0.0
    """The contact spring's damping (N·s/m): part of the reading, F_s = k_e x + c ẋ
    (the identification does not fit it; 0 = none)."""


def _expm(A: np.ndarray) -> np.ndarray:
    """exp(A) for a small matrix: scaling and squaring of a Taylor series."""
    n = max(0, math.ceil(math.log2(max(float(np.abs(A).sum(axis=1).max()), 1e-300))) + 1)
    As = A / 2.0**n
    E = np.eye(A.shape[0])
    term = np.eye(A.shape[0])
    for i in range(1, 16):
        term = term @ As / i
        E = E + term
    for _ in range(n):
        E = E @ E
    return E


def _two_mass_modes(m_arm: float, m_past: float, k_s: float, k_env: float
                    ) -> tuple[float, float]:
    """The two modes (rad/s) of arm mass — k_s — payload — k_env — ground."""
    M = np.diag([m_arm, m_past])
    K = np.array([[k_s, -k_s], [-k_s, k_s + k_env]])
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)
    return float(math.sqrt(w2[0])), float(math.sqrt(w2[1]))


def plant_contact_model(sim: SimulatedArm, u: np.ndarray | None = None) -> ContactModel:
    """The simulated plant's own contact model along u (default base z): k_e (eq. 19),
    m_eff = 1/(uᵀΛ⁻¹u) at the current pose, the description's Coulomb friction at the
    tool (0 with friction off); for the wrist the payload's mode on the sensor and
    table springs, and m_eff = k_e/ω_lo², the mass the contact mode moves (the payload
    sits on the 5× stiffer table: only (k_s/(k_s + k_env))² of it moves with the arm);
    the contact spring's damping (``Plant.contact_damping_N_s_m``).
    What ``runtime.identify`` fits; the tests hold the fit to 10 % of it."""
    if u is None:
        u = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    m_eff, _ = sim.effective_mass(u)
    plant = sim.plant
    k_e = float(plant.k_effective_N_m)
    res: float | None = None
    sensor = plant.sensor
    m_p = float(sensor.mass_past_kg) if sensor.kind is Sensor.WRIST else 0.0
    # A light wrist with the payload's centre off the tool point can show less mass at the
    # tool than the payload's own (1/m_eff = 1/m + r²/I): no arm mass is left to split
    # off, and the contact moves the one mass m_eff on its spring.
    if sensor.kind is Sensor.WRIST and m_eff > m_p:
        w_lo, w_hi = _two_mass_modes(m_eff - m_p, m_p, float(sensor.k_sensor_N_m),
                                     float(plant.k_env_N_m))
        m_eff = k_e / w_lo**2
        res = w_hi / (2.0 * math.pi)
    fric = float(plant.description.friction_at_tool_N) if plant.config.friction else 0.0
    c = float(plant.contact_damping_N_s_m)
    return ContactModel(k_e, float(m_eff), res, fric, c)


class ForceCompensator:
    """The compensator along the unit 6-vector ``u`` (base frame) for servo period T.

    ``m_z_kg`` = uᵀΛu (the servo's damping mass), kf, ki (1/s), kv (1/s): the run-time's
    force gains (``ResolvedGains``)."""

    def __init__(self, model: ContactModel, u: np.ndarray, servo_period_s: float,
                 m_z_kg: float, kf: float, ki: float, kv: float) -> None:
        self.model = model
        self.u = np.array(u, dtype=float)
        T = self.T = float(servo_period_s)
        k, m, c = model.k_e_N_m, model.m_eff_kg, float(model.damping_N_s_m)
        # ZOH of m ẍ + c ẋ + k x = w over one period: s⁺ = Ad s + Bd w, s = (x, ẋ)
        M = np.zeros((3, 3))
        M[0, 1], M[1, 0], M[1, 1], M[1, 2] = 1.0, -k / m, -c / m, 1.0 / m
        E = _expm(M * T)
        self.Ad, self.Bd = E[:2, :2].copy(), E[:2, 2].copy()
        # two-period deadbeat: s₂ = Ad² s + Ad Bd w₁ + Bd w₂ = (x_d, 0); G = first row
        # of [Ad Bd, Bd]⁻¹, so w₁ = G (s₂ − Ad² s)
        self._G = np.linalg.inv(np.column_stack([self.Ad @ self.Bd, self.Bd]))[0]
        self._A2 = self.Ad @ self.Ad
        self.k_e, self.c_e = k, c
        self.k_over_w = math.sqrt(k * m)  # a velocity in force units: k ẋ / ω₀
        self.friction_N = float(model.friction_N)
        self.kick_N = KICK_FRICTION_FRACTION * self.friction_N
        self.d_N = BRAKE_FRICTION_FRACTION * self.friction_N
        self.hold_N = BRAKE_HOLD_FRACTION * self.friction_N
        self.kf, self.ki_T, self.kv_mz = float(kf), float(ki) * T, float(kv) * float(m_z_kg)
        self.F_d = 0.0
        self.integral_N = 0.0
        self.braking = False
        """Whether the last command was the model's braking (for tests and traces)."""
        self._F_d_prev = math.nan
        self._steady_prev = False

    def start(self, F_s_u: float, v_u: float) -> None:
        """A new force phase: the integral starts at zero (the servo's does too)."""
        self.integral_N = 0.0

    def set_desired(self, F_d_u: float) -> None:
        self.F_d = float(F_d_u)

    def align(self, u: np.ndarray) -> None:
        """The axis turned to ``u`` (a frame that follows the task): the contact model
        and the damping mass stay those designed at the takeover (the axis turns slowly,
        at the frame's bounded rate)."""
        self.u[:] = u

    def stop_at_period_end(self, F_s_u: float, v_u: float) -> tuple[float, float]:
        """(w, F): the model's net force (N, friction excluded) that brings the contact
        to rest exactly at the end of this period, and the spring force it rests at."""
        x = (F_s_u - self.c_e * v_u) / self.k_e
        Ad, Bd = self.Ad, self.Bd
        w = -(Ad[1, 0] * x + Ad[1, 1] * v_u) / Bd[1]
        return w, self.k_e * (Ad[0, 0] * x + Ad[0, 1] * v_u + Bd[0] * w)

    def deadbeat(self, F_s_u: float, v_u: float, F_d_u: float) -> float:
        """The model's net force (N, friction excluded) for this period of the
        two-period deadbeat to rest at F_d_u."""
        x = (F_s_u - self.c_e * v_u) / self.k_e
        G, A2 = self._G, self._A2
        return float(G[0] * (F_d_u / self.k_e - A2[0, 0] * x - A2[0, 1] * v_u)
                     - G[1] * (A2[1, 0] * x + A2[1, 1] * v_u))

    def command(self, F_s_u: float, v_u: float) -> float:
        """The force command along u for this tick (N).

        ``F_s_u``: the sensed force along u; ``v_u``: the tool's velocity along u (the
        servo damps it by k_v m_z v_u outside this command)."""
        F_d, F = self.F_d, F_s_u
        e = F_d - F
        step = F_d != self._F_d_prev
        kick = step and self._steady_prev  # a set-point step, not a ramp's next tick
        self._steady_prev = not step
        self._F_d_prev = F_d
        self.integral_N = max(-INTEGRAL_LIMIT_N,
                              min(INTEGRAL_LIMIT_N, self.integral_N + self.ki_T * e))
        push = (1.0 + self.kf) * e + self.integral_N
        f = F + push  # eq. 22/23 with the integral: (1 + k_f) F_d − k_f F_s + I
        moving = abs(v_u) > BRAKE_MIN_SPEED_M_S
        self.braking = False
        if kick and not moving and self.kick_N > 0.0:
            f += self.kick_N * max(-1.0, min(1.0, push / (KICK_BAND * self.friction_N)))
        if step or not moving:
            return f
        s = 1.0 if v_u > 0.0 else -1.0
        w, F_rest = self.stop_at_period_end(F, v_u)
        if (F_rest - F_d) * s < 0.0:
            w = self.deadbeat(F, v_u, F_d)  # F_d still ahead: two periods to rest there
        elif (F_d - (Fx := F - self.c_e * v_u)) * s > 0.0 and self.hold_N > 0.0:
            # or rest at F_d inside this period, if the stiction holds it there: under a
            # constant net force the contact swings about F_eq, (F_d − F_eq)² =
            # (Fx − F_eq)² + (k ẋ/ω₀)²
            Fv = self.k_over_w * v_u
            F_eq = (F_d * F_d - Fx * Fx - Fv * Fv) / (2.0 * (F_d - Fx))
            if abs(F_eq + s * self.d_N - F_d) <= self.hold_N:
                w = F_eq
        f_b = w + s * self.d_N + self.kv_mz * v_u
        if (f_b - f) * s > 0.0:
            return f  # the law brakes harder already
        self.braking = True
        return f_b
