"""The force-loop stability advisor: what a servo rate can do with a sensor, before anything moves.

Pure Python and numpy (no pinocchio, no mujoco), so ``cosmos check`` can warn at the
``rates`` line. From the sensor's published and chosen numbers (``runtime.sensors``:
its stiffness, in series with the table's), the arm's effective mass along the force
axis at home (``RobotDescription.effective_mass_home_kg``) and the joints' friction
seen at the tool (``RobotDescription.friction_at_tool_N``), it derives the default
gains (``runtime.gains.default_gains``, the ones the run will use) and analyses the
*sampled* force loop along one force axis:

    m z̈ + k_e z = u,   u = (1 + k_f) f_d − k_f f_s − m k_v ż + k_i Σ T (f_d − f_s)

with u held over each servo period T and applied ``latency_periods`` periods late;
f_s = k_e z. Its figures:

- ``bandwidth_hz``: the −3 dB frequency of the closed loop f_d → f_s (the sampled
  transfer function, evaluated on the unit circle);
- ``damping_ratio``: that of the least damped closed-loop pole (z = e^{sT});
- ``friction_limited_error_N``: F_fric / (1 + k_f), the force error the proportional
  law leaves where the joints' Coulomb friction holds the arm (the integral must
  remove it, slowly when k_f is small);
- ``kf``: the default force gain at this rate (0 when the bare contact is already at
  the sampled stability bound: then only the integral acts).

``problem`` says in words, with those figures, why the rate cannot serve force
control with this sensor (None when it can): an unstable sampled loop, no
force gain below ``MIN_KF``, a loop slower than ``MIN_BANDWIDTH_HZ``, or a
friction-limited error above ``MAX_FRICTION_ERROR_N``. docs/servo.md lists the
advice for every documented rate (``advice_table``; ``python -m runtime.advisor``
prints it; a test keeps the docs in step).

Two more pieces of advice for the checker: ``motion_advice`` (whether the position loop,
with the run's own motion gains, brings a small move to its target against the joints'
friction before the decoder faults it ``not_reached``; the table's motion columns) and
``impact_peak_bound_N`` (a contact's impact peak, against ``limit force``).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from runtime.gains import (
    FORCE_OMEGA_MAX,
    FORCE_OMEGA_T,
    closed_force_loop,
    default_gains,
    move_gains,
)
from runtime.instructions import Gains, Sensor
from runtime.laws import FORCE_LAWS, LAWS
from runtime.laws import force_law as law_named
from runtime.laws.pi_fc import FRICTION_FRACTION, FRICTION_SPEED_RAD_S, FRICTION_TORQUE_BAND
from runtime.robots import RobotDescription
from runtime.rules import (
    MOTION_INTEGRAL_LIMIT_M_S2,
    MOVE_END_TOL_M,
    TABLE_STIFFNESS_N_M,  # noqa: F401 - a documented name of the advisor's
    Reach,
    ReachRule,
    contact_stiffness_N_m,
    motion_acceleration,
    motion_integral_step,
    plan_straight_move,
)

MIN_BANDWIDTH_HZ = 10.0
"""Below this force bandwidth a force step takes longer than ~35 ms to rise."""
MAX_FRICTION_ERROR_N = 6.0
"""Above this friction-limited error (N) the proportional law cannot get a typical
force step (a few N) past the joints' stiction; the integral creeps for 100s of ms."""
MIN_KF = 1.0
"""Below this force gain the loop does not even double the contact's own stiffness:
steps overshoot past what it can catch, and a small preload loses contact."""
MIN_ZETA_USER = 0.1
"""User force gains whose sampled loop is damped less than this ring on every step
(overshoot past 70 %) and bounce off a small preload (``force_gains_advice``)."""
ZETA_SUGGESTED = 0.3
"""The damping ratio a suggested k_v aims for (the default's own is 0.25–0.45)."""
DAMPER_STEP_MAX = 1.5
"""User force gains whose damper alone takes k_v T_eff m_z/m over this per tick (its own
sampled pole 1 − k_v T_eff m_z/m under −0.5; 2 diverges) overcorrect the force axis'
speed every tick: the 1-D loop still reads damped, but the tool's rocking on the contact
(the arm's modes, not in that model) grows. Measured on the FR3's wrist at 500 Hz, a
54.5 N press after a contact: kv 600 (1.65) saturated the actuators with ki 1096, kv 470
(1.29) held with every integral up to 1500; the derived k_v keeps 0.8."""


@dataclass(frozen=True)
class Advice:
    """The force loop at one servo rate with one sensor (see the module docstring)."""

    servo_rate_hz: float
    dynamics_rate_hz: float
    sensor: str
    latency_periods: int
    bandwidth_hz: float
    damping_ratio: float
    friction_limited_error_N: float
    kf: float
    problem: str | None
    force_law: str = FORCE_LAWS[0]
    """The law the figures are for (by default the run-time's default, ``pi``)."""


def _bandwidth_hz(A: np.ndarray, B: np.ndarray, C: np.ndarray, T: float) -> float:
    """The lowest frequency at which |H(e^{jωT})| falls below 1/√2 of its DC value."""
    n = A.shape[0]
    eye = np.eye(n)

    def gain(f_hz: float) -> float:
        zz = cmath.exp(1j * 2.0 * math.pi * f_hz * T)
        return float(abs(C @ np.linalg.solve(zz * eye - A, B)))

    dc = gain(0.0)
    if not dc > 0.0:
        return 0.0
    nyquist = 0.5 / T
    f_prev = 0.0
    for f in np.geomspace(0.05, nyquist, 400):
        if gain(float(f)) < dc / math.sqrt(2.0):
            lo, hi = f_prev, float(f)
            for _ in range(40):  # bisect
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if gain(mid) >= dc / math.sqrt(2.0) else (lo, mid)
            return 0.5 * (lo + hi)
        f_prev = float(f)
    return nyquist


def force_loop_advice(
    servo_rate_hz: float,
    dynamics_rate_hz: float,
    sensor: Sensor,
    robot: RobotDescription,
    latency_periods: int = 0,
    *,
    force_law: str = FORCE_LAWS[0],
    k_env_N_m: float | None = None,
) -> Advice:
    """The force loop's figures at this rate with this sensor on this arm, and a
    warning in words when the rate cannot serve it (see the module docstring).

    ``dynamics_rate_hz`` does not enter the figures (the slow level only refreshes
    Λ and J, which hardly change in contact); it is part of the advice's identity.
    ``force_law``: the default is the run-time's default law (``pi``); the law's loop
    model (``ForceLaw.loop``) gives the integral and the friction left to beat (``pi_fc``:
    (1 − FRICTION_FRACTION) of the arm's; ``paper``: no integral) and may warn of its
    own (``ForceLaw.loop_problem``). ``k_env_N_m``: the environment's stiffness
    (``--k-env``; None = ``TABLE_STIFFNESS_N_M``), in series with the sensor's
    (``contact_stiffness_N_m``)."""
    if not servo_rate_hz > 0 or latency_periods < 0:
        raise ValueError("force_loop_advice needs a positive servo rate and latency >= 0")
    law = law_named(force_law)
    sensor = Sensor(sensor)
    k_e = contact_stiffness_N_m(sensor, k_env_N_m)
    T = 1.0 / servo_rate_hz
    name = sensor.value
    m = robot.effective_mass_home_kg.get(name)
    if m is None or not m > 0:
        nan = float("nan")
        return Advice(servo_rate_hz, dynamics_rate_hz, name, latency_periods, nan, nan, nan,
                      nan, None, force_law)
    g = default_gains(T, k_e, m, latency_periods, friction_at_tool_N=robot.friction_at_tool_N)
    loop = law.loop(g, robot.friction_at_tool_N)
    friction_N = loop.friction_N
    A, B, C = _force_loop(T, k_e, m, g.kf, g.kv_force, loop.ki, latency_periods)
    radius, zeta = _least_damping(A, T)
    fric = friction_N / (1.0 + g.kf)
    where = (f"{servo_rate_hz:g} Hz servo with the {name} sensor on the {robot.title}"
             + (f", {latency_periods} period(s) of latency" if latency_periods else ""))
    if radius >= 1.0 - 1e-6:
        return Advice(servo_rate_hz, dynamics_rate_hz, name, latency_periods, 0.0, zeta, fric,
                      g.kf, f"the force loop is unstable or undamped at {where} (a sampled pole at "
                      f"|z| = {radius:.2f}): force control cannot work; use a faster servo rate",
                      force_law)
    bw = _bandwidth_hz(A, B, C, T)
    figures = (f"force bandwidth {bw:.1f} Hz, damping {zeta:.2f}, friction-limited error "
               f"{fric:.1f} N (k_f {g.kf:.2f})")
    problem: str | None = None
    if g.kf < MIN_KF:
        problem = (f"at {where} the contact alone is near the sampled stability bound: "
                   f"little force gain is left and mostly the integral acts against the "
                   f"joints' {friction_N:.3g} N friction ({figures}); force steps will creep "
                   "and small preloads may lose contact; use a faster servo rate")
    elif bw < MIN_BANDWIDTH_HZ or fric > MAX_FRICTION_ERROR_N:
        remedy = "" if law.compensates_friction else next(
            (f" or the friction-compensating law ('gains force law {other.name}')"
             for other in LAWS if other.compensates_friction), "")
        problem = (f"at {where} the force loop is too slow to beat the joints' "
                   f"{friction_N:.3g} N friction ({figures}); force steps will stick "
                   f"and creep on the integral; use a faster servo rate{remedy}")
    else:
        problem = law.loop_problem(fric, where=where, friction_N=friction_N, figures=figures)
    return Advice(servo_rate_hz, dynamics_rate_hz, name, latency_periods, bw, zeta, fric,
                  g.kf, problem, force_law)


def _force_loop(T: float, k_e: float, m: float, kf: float, kv: float, ki: float,
                latency: int, m_z: float | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``runtime.gains.closed_force_loop`` without its integral's state when there is no
    integral (k_i = 0, the paper's law): that state is then a constant, a pole at z = 1
    exactly that says nothing about the loop (it read as 'undamped' at every rate)."""
    A, B, C = closed_force_loop(T, k_e, m, kf, kv, ki, latency, m_z)
    if ki == 0.0:
        keep = [i for i in range(A.shape[0]) if i != 2]
        A, B, C = A[np.ix_(keep, keep)], B[keep], C[keep]
    return A, B, C


def _least_damping(A: np.ndarray, T: float) -> tuple[float, float]:
    """(spectral radius, least damping ratio of the oscillatory poles; 1 if none) of a
    sampled loop's state matrix (poles z = e^{sT})."""
    poles = np.linalg.eigvals(A)
    zetas = []
    for p in poles:
        if abs(p) < 1e-12:
            continue
        sp = cmath.log(complex(p)) / T
        if abs(sp.imag) > 1e-9 and abs(sp) > 0:
            zetas.append(-sp.real / abs(sp))
    return float(np.max(np.abs(poles))), (min(zetas) if zetas else 1.0)


def force_gains_advice(
    servo_rate_hz: float,
    sensor: Sensor,
    robot: RobotDescription,
    gains: Gains,
    latency_periods: int = 0,
    *,
    preload_N: float | None = None,
    k_env_N_m: float | None = None,
) -> Advice | None:
    """The sampled force loop with the user's force gains (``gains force kf … kv … ki …``;
    what they leave out derived as the run derives it, ``default_gains(overrides=…)``),
    and a warning in words when it is not damped (a pole on or outside the unit circle,
    or a least damping ratio below ``MIN_ZETA_USER``; the damper acts through m_z =
    ``damper_mass_home_kg``), or when k_f takes the loop past the margin the gains rule
    keeps (ω_f T_eff over ``FORCE_OMEGA_T``, or ω_f over ``FORCE_OMEGA_MAX``: this 1-D
    model has no payload mode, and the prototype diverged near 1.3), or when k_v takes
    the damper alone past ``DAMPER_STEP_MAX`` per tick; or when a k_f under
    the derived one leaves the joints' friction more than ``preload_N`` (the contact's
    preload, the smallest force a script holds; None: ``MAX_FRICTION_ERROR_N``) through
    the proportional law. None when the script sets no force gain or the arm has no
    masses on record (a TOML arm). ``k_env_N_m`` as for ``force_loop_advice``."""
    if gains.kf is None and gains.kv_force is None and gains.ki_force is None:
        return None
    sensor = Sensor(sensor)
    k_e = contact_stiffness_N_m(sensor, k_env_N_m)
    T = 1.0 / servo_rate_hz
    T_eff = T * (1 + latency_periods)
    m = robot.effective_mass_home_kg.get(sensor.value)
    if m is None or not m > 0:
        return None
    m_z = max(m, robot.damper_mass_home_kg.get(sensor.value, m))
    g = default_gains(T, k_e, m, latency_periods, m_z_kg=m_z,
                      friction_at_tool_N=robot.friction_at_tool_N, overrides=gains)
    ki = g.law.loop(g, robot.friction_at_tool_N).ki
    A, B, C = _force_loop(T, k_e, m, g.kf, g.kv_force, ki, latency_periods, m_z)
    radius, zeta = _least_damping(A, T)
    fric = robot.friction_at_tool_N / (1.0 + g.kf)
    stable = radius < 1.0 - 1e-6
    bw = _bandwidth_hz(A, B, C, T) if stable else 0.0
    omega_0 = math.sqrt(k_e / m)
    omega_f = omega_0 * math.sqrt(1.0 + g.kf)
    omega_ok = min(FORCE_OMEGA_T / T_eff, FORCE_OMEGA_MAX)
    which = f"kf {g.kf:.3g}, kv {g.kv_force:.3g}, ki {ki:.3g}"
    where = f"{servo_rate_hz:g} Hz servo with the {sensor.value} sensor on the {robot.title}"
    problem: str | None = None
    if not stable or zeta < MIN_ZETA_USER:
        what = (f"is not damped (a sampled pole at |z| = {radius:.2f}: the force rings, "
                "bounces or diverges" if not stable else
                f"rings (damping ratio {zeta:.2f}: every step overshoots, a small preload "
                "bounces")
        what += "; the joints' friction, left out of this model, may hide it on small steps)"
        # The kv that damp it lie in a band: too little damps too little, too much makes
        # the sampled damper itself diverge (past ``cap``); the hint points into the band
        # from the user's kv, up or down.
        cap = DAMPER_STEP_MAX * m / (m_z * T_eff)  # past it the damper warning
        band = [float(kv) for kv in np.geomspace(1.0, cap, 200)
                if (r_z := _least_damping(_force_loop(
                    T, k_e, m, g.kf, float(kv), ki, latency_periods, m_z)[0], T))[0] < 1.0
                and r_z[1] >= ZETA_SUGGESTED]
        if not band:
            hint = "; lower kf or kv (docs/servo.md)"
        elif g.kv_force < band[0]:
            hint = f"; kv {math.ceil(band[0]):d} or more damps it (docs/servo.md)"
        else:
            hint = (f"; a lower kv damps it: {math.ceil(band[0]):d} to "
                    f"{math.floor(band[-1]):d} (docs/servo.md)")
        problem = f"the force loop with these gains ({which}) at {where} {what}{hint}"
    elif omega_f > omega_ok * 1.001:
        kf_max = max((omega_ok / omega_0) ** 2 - 1.0, 0.0)
        problem = (f"the force loop with these gains ({which}) at {where} is past the margin "
                   f"the gains rule keeps: ω_f T = {omega_f * T_eff:.2f} (ω_f "
                   f"{omega_f:.0f} rad/s) against {FORCE_OMEGA_T:g} and {FORCE_OMEGA_MAX:g} "
                   "rad/s (the prototype diverged near 1.3, and the contact's own modes are "
                   f"not in this model); kf {kf_max:.2g} or less keeps it (docs/servo.md)")
    elif (step := g.kv_force * T_eff * m_z / m) > DAMPER_STEP_MAX:
        kv_max = DAMPER_STEP_MAX * m / (m_z * T_eff)
        problem = (f"the force loop with these gains ({which}) at {where} has a damper near "
                   f"its sampled bound: k_v T m_z/m = {step:.2f} per tick against "
                   f"{DAMPER_STEP_MAX:g} (2 diverges): it overcorrects the tool's speed every "
                   "tick, which may rock the tool on the contact (the arm's own modes, not "
                   "in this model) until the actuators saturate, the sooner with a large ki; "
                   f"kv {math.floor(kv_max):d} or less keeps it (docs/servo.md)")
    elif fric > (MAX_FRICTION_ERROR_N if preload_N is None else preload_N) and \
            g.kf < (kf_d := kf_default(servo_rate_hz, k_e, m, latency_periods)):
        held = "" if preload_N is None else (
            f", more than the contact's {preload_N:g} N preload (a slide there may lose "
            "the contact)")
        problem = (f"the force gain of these gains ({which}) at {where} is too low for the "
                   f"joints' {robot.friction_at_tool_N:.3g} N friction: the proportional law "
                   f"leaves up to {fric:.2g} N (F_fric/(1 + k_f)){held}, and force steps "
                   f"stick and creep on the integral; a larger kf (the derived one is "
                   f"{kf_d:.3g}; docs/servo.md)")
    return Advice(servo_rate_hz, servo_rate_hz, sensor.value, latency_periods, bw, zeta, fric,
                  g.kf, problem, g.force_law)


def kf_default(servo_rate_hz: float, k_e: float, m: float, latency_periods: int = 0) -> float:
    """The derived force gain at this rate (``runtime.gains.default_gains``' k_f)."""
    return default_gains(1.0 / servo_rate_hz, k_e, m, latency_periods).kf


IMPACT_PEAK_MEASURED = (0.36, 0.68)
"""The measured impact peaks as fractions of ``impact_peak_bound_N`` (the PUMA, default
rates, ``contact z at -V with damping``, V = 0.5–4 in/s, both sensors; docs/language.md)."""


def impact_peak_bound_N(approach_speed_m_s: float, sensor: Sensor,
                        robot: RobotDescription, *, k_env_N_m: float | None = None) -> float:
    """The sensed impact peak of a contact at this approach speed, bounded by the
    undamped collision of the arm's effective mass at the tool m (along base z at home)
    with the contact's stiffness k_e (the sensor's in series with the table's):
    F_peak ≈ |v| √(k_e m), N. The servo's reaction within the first quarter period
    (π/2 √(m/k_e), 2–4 ms) and the joints' friction lower it: measured peaks are
    ``IMPACT_PEAK_MEASURED`` of it. NaN when the description has no mass for the tool.
    ``k_env_N_m`` as for ``force_loop_advice``."""
    k_e = contact_stiffness_N_m(sensor, k_env_N_m)
    m = robot.effective_mass_home_kg.get(Sensor(sensor).value)
    if m is None or not m > 0:
        return float("nan")
    return abs(approach_speed_m_s) * math.sqrt(k_e * m)


MOTION_FRICTION_MARGIN = 1.5
"""The friction the motion advice assumes, × the description's ``friction_at_tool_N``:
the measured stop error over the static estimate F_fric / (m k_p) (the docs' old ``gains
motion kp 400 kv 40`` and ``move joints (5, 45, -180, 0, -45, 0) deg``: 10.8 mm against
7.1 mm); the friction and the mass at the tool vary with the pose, the description gives
them at home along z."""
MOTION_PROBE_M = 0.0127
"""The move the motion advice simulates: ½ in, the campaign's small move (the hardest for
an integral, which has the least time to build) ..."""
MOTION_PROBES_M = (MOTION_PROBE_M, 0.0254, 0.0508)
"""... and 1 and 2 in: a longer move winds the integral up and overshoots, where friction
may then hold it (a 5 cm Panda move at 20 Hz ended 10.9 mm off where the ½ in probe
said 0.2 mm). The advice takes the worst."""
SLIDE_FRICTION_MARGIN = 2.0
"""A slide's surface friction (µ · the press) counts this many times: the 1-D probe at the
effective mass at home is no closer to a slide (the PUMA's wrist, kp 400 kv 43, a 25 mm
slide under an 82 N press: 4.2 mm predicted at 1×, 10.3 mm measured)."""
MOTION_SLOW_S = 1.0
"""A position loop whose reach allowance (a settling move's 20/√k_p,
``runtime.rules.ReachRule.allowance_s``) is over this is too slow for the 1-D probe to vouch
for: a few-cm move winds its integral up, overshoots and may stop off its target (the
Panda at 20 Hz: 10.9 mm off where the probe said 9 mm). The advice says so (servo rates
under 40 Hz)."""


@dataclass(frozen=True)
class MotionAdvice:
    """The position loop against the joints' friction at one servo rate (or gains)."""

    kp_pos: float
    """1/s² (decoupled unit mass)."""
    ki_pos: float
    """1/s³, the motion integral (0: none)."""
    friction_error_m: float
    """The worst probe move's error when the decoder judges it (m): at the end of its
    allowance after the trajectory, or when it settles within a settling move's
    tolerance."""
    reach_fault_m: float
    problem: str | None
    kp_reaching: float = float("nan")
    """The smallest k_p (1/s²) whose static friction error is half ``reach_fault_m``."""


def _probe_error_m(kp: float, kv: float, ki: float, T: float, m: float, F: float,
                   d: float, rule: ReachRule, allowance_s: float, *, ff_N: float = 0.0,
                   ff_speed_m_s: float = 1.0, ff_band_N: float = 1.0) -> float:
    """A 1-D unit-mass position loop (``runtime.rules.motion_acceleration``, eq. 7 with the
    motion integral, sampled and held every T) driving mass m against Coulomb friction F
    along the decoder's trapezoid for a move of length d (``plan_straight_move``): the
    error when the decoder's verdict for a settling move (``rule.verdict``) ends it, in the
    decoder's order: each tick judges the servo's estimate of the tick before, then samples
    the set-point (the trajectory ends on the first tick at or past its duration), then
    commands. ``ff_N``: the friction fed forward at the tool,
    ff_N · clip(v/ff_speed + u/ff_band, −1, 1) (the servo's ``_friction_feedforward``, u the
    law's own command)."""
    prof = plan_straight_move(d)
    n_sub = max(1, math.ceil(T / 2.0e-4))
    dt = T / n_sub
    x = v = integral = 0.0
    x_est = v_est = 0.0  # the servo's estimate of the previous tick (what the decoder reads)
    end_k: int | None = None
    ok_ticks = 0
    k = 0
    while True:
        if end_k is not None:
            verdict, ok_ticks = rule.verdict(
                abs(d - x_est), 0.0, abs(v_est), 0.0, ok_ticks=ok_ticks,
                ticks_after=k - end_k, period_s=T, allowance_s=allowance_s, settling=True)
            if verdict is not Reach.SETTLING:
                return abs(d - x_est)
        t = k * T
        xd, vd, ad = prof.sample(t)
        if end_k is None and t >= prof.duration_s:
            end_k = k
        x_est, v_est = x, v
        e = x - xd
        integral = motion_integral_step(integral, ki * T, e, MOTION_INTEGRAL_LIMIT_M_S2)
        u = m * motion_acceleration(ad, vd, e, v, integral, kp, kv)
        if ff_N > 0.0:
            u += ff_N * min(1.0, max(-1.0, v / ff_speed_m_s + u / ff_band_N))
        for _ in range(n_sub):
            if v == 0.0 and abs(u) <= F:
                continue  # stuck
            sgn = math.copysign(1.0, v if v != 0.0 else u)
            vn = v + (u - F * sgn) / m * dt
            if v != 0.0 and vn * v < 0.0:
                vn = 0.0  # friction stops the mass, it does not reverse it
            x += 0.5 * (v + vn) * dt
            v = vn
        k += 1


def motion_advice(servo_rate_hz: float, sensor: Sensor, robot: RobotDescription,
                  latency_periods: int = 0, *, kp_pos: float | None = None,
                  kv_pos: float | None = None, k_env_N_m: float | None = None,
                  surface_friction_N: float = 0.0, distance_m: float | None = None
                  ) -> MotionAdvice:
    """Whether a settling move (``MOTION_PROBES_M``) ends within ``MOVE_END_TOL_M`` of its
    target against the joints' friction (× ``MOTION_FRICTION_MARGIN``) at this rate: the
    move's gains of ``runtime.gains.move_gains`` (the run's own rule, its motion integral
    included), or explicit ``kp_pos``/``kv_pos``, with the servo's friction feed-forward
    (``FRICTION_FRACTION`` of the arm's friction at the tool), simulated in 1-D on the
    effective mass at the tool and judged by the decoder's verdict for a settling move
    (``runtime.rules.ReachRule``: its tolerance, settle time and allowance; a move still
    more than ``reach_fault_m`` off faults ``not_reached``). ``problem`` is None when it
    ends within the tolerance the decoder reaches a move within (half of
    ``MOVE_END_TOL_M``: the 1-D probe is no closer than that to the arm). ``k_env_N_m`` as
    for ``force_loop_advice``. ``surface_friction_N``: a slide while pressing also pushes
    against the surface's friction (µ · the pressing force; the feed-forward knows only the
    joints'); ``distance_m``: that move's own length instead of the probes."""
    sensor = Sensor(sensor)
    rule = ReachRule()
    fault_m = rule.fault_m
    k_e = contact_stiffness_N_m(sensor, k_env_N_m)
    m = robot.effective_mass_home_kg.get(sensor.value)
    if m is None or not m > 0:
        return MotionAdvice(float("nan"), 0.0, float("nan"), fault_m, None)
    T = 1.0 / servo_rate_hz
    user = Gains(kp_pos=kp_pos, kv_pos=kv_pos)
    g = move_gains(default_gains(T, k_e, m, latency_periods, overrides=user), T,
                   latency_periods, user)
    friction = (MOTION_FRICTION_MARGIN * robot.friction_at_tool_N
                + SLIDE_FRICTION_MARGIN * surface_friction_N)
    allowance_s = rule.allowance_s(g.kp_pos, settling=True)
    ff_N = FRICTION_FRACTION * robot.friction_at_tool_N
    ff_speed_m_s = FRICTION_SPEED_RAD_S * robot.characteristic_length_m
    ff_band_N = max(FRICTION_TORQUE_BAND * robot.friction_at_tool_N, 1e-9)
    err, probe_m = max(
        (_probe_error_m(g.kp_pos, g.kv_pos, g.ki_pos, T, m, friction, d, rule, allowance_s,
                        ff_N=ff_N, ff_speed_m_s=ff_speed_m_s, ff_band_N=ff_band_N), d)
        for d in (MOTION_PROBES_M if distance_m is None else (distance_m,)))
    what = (f"the motion gain kp {g.kp_pos:g}" if kp_pos is not None else
            f"at {servo_rate_hz:g} Hz a move's derived motion gains (kp {g.kp_pos:.4g}, "
            f"ki {g.ki_pos:.4g})")
    problem = None
    surface = (f" and the surface's {surface_friction_N:.3g} N under the press"
               if surface_friction_N > 0.0 else "")
    if err > fault_m:
        problem = (f"{what} cannot bring a move to its target against the joints' "
                   f"{robot.friction_at_tool_N:.3g} N friction at the tool of the "
                   f"{robot.title}{surface} in the decoder's {allowance_s:.3g} s: a "
                   f"{probe_m * 1000:.1f} mm move may end {err * 1000:.1f} mm off, "
                   f"over the {fault_m * 1000:g} mm at which a move faults as not reached")
    elif allowance_s > MOTION_SLOW_S:
        problem = (f"{what} make a slow position loop (ω_m {math.sqrt(g.kp_pos):.2g} rad/s): a "
                   f"move may take {allowance_s:.2g} s after its trajectory to settle, and "
                   f"may stop off its target against the {robot.title}'s joint friction; "
                   "use a faster servo rate")
    elif err > rule.move_tol_m and kp_pos is None:  # (a user's soft gains are the user's)
        problem = (f"{what} may leave a move {err * 1000:.2f} mm off its target against the "
                   f"joints' {robot.friction_at_tool_N:.3g} N friction at the tool of the "
                   f"{robot.title} after the decoder's {allowance_s:.3g} s (a "
                   f"{probe_m * 1000:.1f} mm move), over the {MOVE_END_TOL_M * 1000:g} mm a "
                   "move ends within at a faster rate")
    kp_reaching = 2.0 * friction / (m * fault_m)
    return MotionAdvice(g.kp_pos, g.ki_pos, err, fault_m, problem, kp_reaching)


def advice_table(robot: RobotDescription, latency_periods: int = 0) -> str:
    """The advice for every documented servo rate (its default dynamics rate) and both
    sensors, as a Markdown table (docs/servo.md)."""
    from runtime.rates import default_dynamics_rate, servo_rate_choices

    lines = ["| servo Hz | sensor | k_f | bandwidth Hz | damping | friction-limited error N "
             "(pi) | pi serves | pi_fc serves | motion kp 1/s² | motion friction error mm | "
             "moves reach |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for rate in servo_rate_choices():
        for sensor in (Sensor.FINGER, Sensor.WRIST):
            dyn = default_dynamics_rate(rate)
            a = force_loop_advice(rate, dyn, sensor, robot, latency_periods, force_law="pi")
            b = force_loop_advice(rate, dyn, sensor, robot, latency_periods, force_law="pi_fc")
            mo = motion_advice(rate, sensor, robot, latency_periods)
            lines.append(
                f"| {rate:g} | {a.sensor} | {a.kf:.2f} | {a.bandwidth_hz:.1f} | "
                f"{round(a.damping_ratio, 2) + 0.0:.2f} | {a.friction_limited_error_N:.1f} | "
                f"{'yes' if a.problem is None else 'no'} | "
                f"{'yes' if b.problem is None else 'no'} | {mo.kp_pos:.4g} | "
                f"{mo.friction_error_m * 1000:.3f} | {'yes' if mo.problem is None else 'no'} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover - prints the docs' table
    from runtime.robots import get

    print(advice_table(get()), end="")
