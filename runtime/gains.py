"""Default servo gains from the servo period, the contact and the arm.

The force loop along one force axis is the sampled mass–spring of eq. 19–22:

    m_eff z̈ + k_e z = f,    f = (1 + k_f) f_d − k_f f_s − m_z k_v ż  (+ k_i ∫(f_d − f_s))

sampled every T and held (plus ``latency_periods`` whole periods of computation
delay). Its closed-loop natural frequency is ω_f = sqrt((1 + k_f) k_e / m_eff)
and its damping ratio ζ_f = m_z k_v / (2 ω_f m_eff). Two margins bound it:

- the loop gain: ω_f · T_eff ≤ ``FORCE_OMEGA_T`` with T_eff = T (1 + latency)
  (the prototype diverged near ω_f T_eff ≈ 1.3 at 200 Hz with and without a
  one-period delay; the default keeps 20 % in ω_f, 50 % in 1 + k_f), and
  ω_f ≤ ``FORCE_OMEGA_MAX`` (a rate-independent ceiling: at 1 kHz the loop
  diverged near ω_f ≈ 580 rad/s, k_f ≈ 48, well before ω_f T ≈ 1.3);
- the sampled velocity feedback: k_v T m_z / m_eff ≤ ``DAMPING_KVT`` (a
  discrete damper on a mass diverges at 2).

The motion gains act on the decoupled unit mass: k_p = ω_m², k_v = 2 ζ_m ω_m with
ω_m = 2π · min(``MOTION_HZ_MAX``, servo rate / ``MOTION_RATE_RATIO``) / (1 + latency)
(``MOTION_RATE_RATIO_SLOW`` below 200 Hz).

See docs/servo.md for the derivation and the simulations that checked it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields, replace

import numpy as np

from runtime.instructions import Gains
from runtime.laws import FORCE_LAWS, ForceLaw, force_law  # FORCE_LAWS: the language's names

FORCE_OMEGA_T = 1.05
"""Default ω_f · T_eff of the force loop (the prototype diverged near 1.3; friction on
the real arm needs the gain: (1 + k_f) ΔF_d must beat the ±20 N joint friction)."""
FORCE_OMEGA_MAX = 450.0
"""Ceiling on the force loop's natural frequency, rad/s (1 kHz diverged near 580)."""
FORCE_ZETA = 0.45
"""Target damping ratio of the force loop."""
DAMPING_KVT = 1.0
"""Bound on k_v · T · m_z / m_eff (the sampled damper diverges at 2)."""
KF_MAX = 30.0
KF_FREE_MAX = 1.0
"""Ceiling on the free axes' force gain: the sampled part, k_f times the surface's friction,
must stay below the friction itself (the physical part, which sticks the tool)."""
INTEGRAL_FRACTION = 0.12
"""The integral's zero sits at this fraction of ω_f: k_i = (1 + k_f) · fraction · ω_f, on an
arm whose joint friction leaves the proportional law at least ``INTEGRAL_FRICTION_ERROR_N``
off (see ``integral_fraction``)."""
INTEGRAL_FRICTION_ERROR_N = 0.5
"""The friction-limited error F_fric/(1 + k_f) (N) at and above which the integral takes its
full ``INTEGRAL_FRACTION`` (the PUMA: 0.67 N with the finger at 500 Hz, 3.1 N at 200 Hz);
below it the integral's zero moves down in proportion (docs/servo.md, "The integral's
size")."""
INTEGRAL_FRACTION_MIN = 0.04
"""The floor of the integral's zero (a fraction of ω_f): with no friction at all the integral
still removes a model-error offset, within about 1/(0.04 ω_f) ≈ 55 ms at 450 rad/s."""
MOTION_HZ_MAX = 10.0
MOTION_RATE_RATIO = 40.0
MOTION_RATE_RATIO_SLOW = 25.0
"""Below ``MOTION_SLOW_BELOW_HZ`` the 40× margin leaves the position loop too soft for the
joints' friction (11 mm off at 100 Hz, over the decoder's 10 mm reach tolerance): there
ω_m T = 2π/25 ≈ 0.25 (k_v T = 0.5, still well inside the sampled damper's bound)."""
MOTION_SLOW_BELOW_HZ = 200.0
MOTION_INTEGRAL_ALPHA = 0.8
"""Below ``MOTION_SLOW_BELOW_HZ``: the motion integral k_i = α ω_m³ (the continuous PID
s³ + 2ω s² + ω² s + αω³ is stable for α < 2, but its complex pair's damping falls with α:
ζ 0.06 at 1.5, 0.23 at 0.8, 0.38 at 0.5). 1.5 overshot a 1 in move by 11.5 mm on the UR5
at 20 Hz, where friction then held it; 0.5 leaves the PUMA's ½ in
move at 40 Hz short against its friction; 0.8 serves both. 0 above (the figures
unchanged)."""
MOTION_ZETA = 1.0
MOTION_RATE_RATIO_MOVE = 12.0
"""A settling move's position loop (``move_gains``): ω_m = 2π min(``MOTION_HZ_MAX``, f/12) /
(1 + latency) — 10 Hz from 125 Hz up, where the 40× margin of holds and force tasks leaves
5 Hz at 200 Hz (a move's friction error 5 mm there, and its integral too slow to take it
out in the allowance). ω_m T ≤ 0.52: the sampled PID on the unit mass keeps a spectral
radius ≤ 0.88 (it is unstable near f/7). f/20 (ω_m T 0.31) left 22 of 248 moves at 80–500 Hz
over 0.1 mm (bench/moves.py); f/12 none."""


@dataclass(frozen=True)
class ResolvedGains:
    """Every servo gain as a float (see ``runtime.instructions.Gains`` for the units).

    kp_* in 1/s², kv_* in 1/s (decoupled unit mass); kf dimensionless (eq. 22);
    kv_force, kv_impact in 1/s (multiplied by Λ, eq. 22–24); ki_force in 1/s
    (0 = the paper's law).
    """

    kp_pos: float
    kv_pos: float
    kp_ori: float
    kv_ori: float
    kf: float
    kv_force: float
    ki_force: float
    kv_impact: float
    force_law: str = FORCE_LAWS[0]
    """The force law's name (``runtime.laws``; the object: ``law``)."""
    kf_free: float = 0.0
    """The force gain on free axes (dimensionless): a free axis is regulated to zero
    force through it, against the tangential stick spring and the surface's friction."""
    ki_pos: float = 0.0
    """The motion integral's gain on position axes (1/s³, decoupled unit mass; 0 = none,
    the paper's PD): below ``MOTION_SLOW_BELOW_HZ`` only (docs/servo.md)."""
    ki_ori: float = 0.0
    kv_free: float | None = None
    """The damping on free axes (1/s, like kv_force; None = kv_force): designed on the free
    subspace's own sampled-damper factor, so a free axis with an anisotropic Λ (the PUMA's
    x at home: uᵀΛu/m_eff ≈ 7) does not cap the force axes' damping."""
    force_prefilter_s: float = 0.0
    """``pi_fc``: the time constant of the desired force's first-order pre-filter (s);
    its default is ``runtime.laws.pi_fc.FORCE_PREFILTER``/ω_f, about the force loop's own
    time scale (0 under the other laws, which have none)."""
    impact_hold: float = 1.0
    """The impact transition's holding force, a multiple of the decoder's
    ``impact_hold_N`` (0 = eq. 24's pure damping; docs/decoder.md)."""

    @property
    def law(self) -> ForceLaw:
        """The force law these gains select (``runtime.laws.force_law``)."""
        return force_law(self.force_law)

    def merged(self, overrides: Gains) -> ResolvedGains:
        """These gains with every non-None field of ``overrides`` taking precedence, then
        what the force law fixes (``ForceLaw.fixed_gains``: ``paper`` has no integral)."""
        changes: dict[str, float | str] = {}
        for f in fields(overrides):
            v = getattr(overrides, f.name)
            if v is not None:
                changes[f.name] = v if isinstance(v, str) else float(v)
        merged = replace(self, **changes)  # type: ignore[arg-type]
        fixed = merged.law.fixed_gains()
        return replace(merged, **fixed) if fixed else merged  # type: ignore[arg-type]


def integral_fraction(friction_limited_error_N: float | None) -> float:
    """Where the integral's zero sits, as a fraction of ω_f, for an arm whose joint friction
    (seen at the tool) leaves the proportional law ``friction_limited_error_N`` = F_fric/(1+k_f)
    off: the integral is there to remove that error, and its phase lag costs overshoot that
    only the friction absorbs. ``INTEGRAL_FRACTION`` at or above
    ``INTEGRAL_FRICTION_ERROR_N``; below, in proportion, down to ``INTEGRAL_FRACTION_MIN``.
    None (friction unknown): ``INTEGRAL_FRACTION``."""
    if friction_limited_error_N is None:
        return INTEGRAL_FRACTION
    share = max(friction_limited_error_N, 0.0) / INTEGRAL_FRICTION_ERROR_N
    return min(INTEGRAL_FRACTION, max(INTEGRAL_FRACTION_MIN, INTEGRAL_FRACTION * share))


def closed_force_loop(T: float, k_e: float, m: float, kf: float, kv: float, ki: float,
                      latency: int, m_z: float | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of the sampled loop, state [z, ż, I, u_{k−1} … u_{k−L}], input f_d,
    output f_s = k_e z: the contact m z̈ + k_e z = u exactly over one period, u held
    (ZOH), u = (1 + k_f) f_d − k_f f_s − m_z k_v ż + I, I += T k_i (f_d − f_s), applied
    ``latency`` periods late. m_z defaults to m."""
    mz = m if m_z is None else m_z
    w0 = math.sqrt(k_e / m)
    c, s = math.cos(w0 * T), math.sin(w0 * T)
    Phi = np.array([[c, s / w0], [-w0 * s, c]])  # the undamped contact over one period
    Gam = np.array([(1.0 - c) / k_e, s / (m * w0)])  # ZOH input
    n = 3 + latency
    A = np.zeros((n, n))
    B = np.zeros(n)
    # u_k = −k_f k_e z − m k_v ż + I + (1 + k_f) f_d
    u_row = np.zeros(n)
    u_row[0], u_row[1], u_row[2] = -kf * k_e, -mz * kv, 1.0
    u_fd = 1.0 + kf
    # the applied input: u_k (no latency) or the oldest buffered one
    if latency == 0:
        A[:2, :] += np.outer(Gam, u_row)
        B[:2] += Gam * u_fd
    else:
        A[:2, 3 + latency - 1] += Gam
    A[:2, :2] += Phi
    A[2, 0], A[2, 2], B[2] = -T * ki * k_e, 1.0, T * ki  # I += T k_i (f_d − k_e z)
    if latency > 0:
        A[3, :] = u_row
        B[3] = u_fd
        for j in range(1, latency):
            A[3 + j, 3 + j - 1] = 1.0
    C = np.zeros(n)
    C[0] = k_e
    return A, B, C


def _radius(T: float, k_e: float, m: float, kf: float, kv: float, ki: float, latency: int,
            m_z: float) -> float:
    """The spectral radius of the sampled force loop (< 1: stable)."""
    A, _, _ = closed_force_loop(T, k_e, m, kf, kv, ki, latency, m_z)
    return float(np.max(np.abs(np.linalg.eigvals(A))))


# --- the impact transition's damping (eq. 24) ---------------------------------------------
IMPACT_SAMPLED_MARGIN = 1.1
"""kv_impact is at least this × the sampled critical damping (model error in k_e, m_eff)."""


def sampled_critical_kv(T: float, k_e_N_m: float, m_eff_kg: float, m_z_kg: float) -> float:
    """The smallest k_v (1/s) at which the sampled damper F = −m_z k_v ż(kT), held over T,
    on the contact m_eff z̈ + k_e z = F has real poles (no ringing, so no bounce). With
    x = ω₀T, ω₀ = sqrt(k_e/m_eff), the zero-order-hold loop's trace and determinant give
    c = 2 m_eff ω₀ (1 − sin(x/2)) / cos(x/2) — below the continuous 2 m_eff ω₀, and
    stable while c sin(x)/(m_eff ω₀) < 1 + cos(x). inf where x ≥ π (no damper helps)."""
    w0 = math.sqrt(k_e_N_m / m_eff_kg)
    x = w0 * T
    if x >= math.pi:
        return math.inf
    c = 2.0 * m_eff_kg * w0 * (1.0 - math.sin(0.5 * x)) / math.cos(0.5 * x)
    return c / m_z_kg


def impact_kv(T: float, k_e_N_m: float, m_eff_kg: float, m_z_kg: float, kv_cap: float) -> float:
    """eq. 24's damping: critically damped or more — the continuous critical value
    2 ω₀ m_eff / m_z, at least ``IMPACT_SAMPLED_MARGIN`` × the sampled one — within the
    sampled-damping bound ``kv_cap`` (where the bound wins the loop rings: see
    docs/decoder.md, the holding force keeps the contact then)."""
    w0 = math.sqrt(k_e_N_m / m_eff_kg)
    kv = max(2.0 * w0 * m_eff_kg / m_z_kg,
             IMPACT_SAMPLED_MARGIN * sampled_critical_kv(T, k_e_N_m, m_eff_kg, m_z_kg))
    return min(kv, kv_cap)


def coupled_kv_free(
    kv_force: float, kv_free: float, multiplier: Callable[[float], float], T_eff: float
) -> float:
    """kv_free (1/s), lowered until the sampled damper over the whole force/free subspace
    keeps the force axes' bound k_v T_eff d ≤ ``DAMPING_KVT`` (or their own k_v T_eff d
    if that is already above it). The servo applies one damper D = S Ω̃ΛΩ̃ S over both
    (S = √(k_v,free/k_v) on the free axes): through Λ's off-diagonal terms its worst
    direction mixes force and free axes, and its multiplier exceeds both subspaces' own
    (the Panda at x = 0.31 m: z alone 0.95, x y alone ≤ 1, together 1.64: a free x–z
    limit cycle at the Nyquist rate). ``multiplier(r)``: the largest eigenvalue of
    (UᵀΛ⁻¹U)(UᵀSΛSU) with S = √r on the free axes (``Servo.damper_factor``)."""
    if kv_force <= 0.0 or kv_free <= 0.0 or T_eff <= 0.0:
        return kv_free
    r_hi = min(kv_free, kv_force) / kv_force
    cap = max(DAMPING_KVT / T_eff, kv_force * multiplier(0.0))
    if kv_force * multiplier(r_hi) <= cap:
        return kv_free
    lo, hi = 0.0, r_hi  # the multiplier grows with r: bisect for the largest r within the cap
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if kv_force * multiplier(mid) <= cap:
            lo = mid
        else:
            hi = mid
    return lo * kv_force


def motion_integral_gain(kp: float, kv: float, alpha: float = MOTION_INTEGRAL_ALPHA) -> float:
    """k_i (1/s³) of the motion integral on the unit mass with k_p (1/s²) and k_v (1/s):
    α min(k_p^1.5, k_v k_p / 2) — α ω³ on the critically damped loop, and for a user's gains
    within Routh's bound of s³ + k_v s² + k_p s + k_i (stable for k_i < k_v k_p) by 2/α."""
    if not (kp > 0 and kv > 0 and alpha > 0):
        return 0.0
    return alpha * min(kp ** 1.5, 0.5 * kv * kp)


def move_gains(g: ResolvedGains, servo_period_s: float, latency_periods: int = 0,
               overrides: Gains | None = None) -> ResolvedGains:
    """The gains of a settling move (a free-space move to a target; docs/servo.md,
    "Settling moves"): the motion loop at ω_m = 2π min(``MOTION_HZ_MAX``,
    f/``MOTION_RATE_RATIO_MOVE``) / (1 + latency), never softer than ``g``'s, and the motion
    integral k_i = ``motion_integral_gain`` on position and orientation. A user's ``gains
    motion kp``/``kv`` (``overrides``, merged into ``g`` already) are kept, and the
    integral is designed on them. The force gains are ``g``'s."""
    w = 2.0 * math.pi * min(MOTION_HZ_MAX, 1.0 / (servo_period_s * MOTION_RATE_RATIO_MOVE))
    w /= 1 + latency_periods
    o = overrides or Gains()

    def pair(kp: float, kv: float, kp_user: float | None, kv_user: float | None
             ) -> tuple[float, float]:
        if kp_user is not None or kv_user is not None:
            return kp, kv  # the user's
        return max(kp, w * w), max(kv, 2.0 * MOTION_ZETA * w)

    kp_pos, kv_pos = pair(g.kp_pos, g.kv_pos, o.kp_pos, o.kv_pos)
    kp_ori, kv_ori = pair(g.kp_ori, g.kv_ori, o.kp_ori, o.kv_ori)
    return replace(g, kp_pos=kp_pos, kv_pos=kv_pos, kp_ori=kp_ori, kv_ori=kv_ori,
                   ki_pos=motion_integral_gain(kp_pos, kv_pos),
                   ki_ori=motion_integral_gain(kp_ori, kv_ori))


def default_gains(
    servo_period_s: float,
    k_e_N_m: float,
    m_eff_kg: float,
    latency_periods: int = 0,
    *,
    m_z_kg: float | None = None,
    damper_factor: float | None = None,
    k_tangential_N_m: float | None = None,
    m_free_kg: float | None = None,
    free_damper_factor: float | None = None,
    friction_at_tool_N: float | None = None,
    overrides: Gains | None = None,
) -> ResolvedGains:
    """The default gains for servo period T, contact stiffness k_e (N/m), effective
    mass m_eff = 1/(uᵀΛ⁻¹u) (kg) along the force axis, and a computation delay of
    ``latency_periods`` whole periods. ``m_z_kg`` = uᵀΛu (the mass eq. 22 multiplies
    k_v by; defaults to m_eff). ``damper_factor``: the largest k_v·T multiplier of the
    sampled damper over the force/free subspace (defaults to m_z/m_eff, the force
    axis' own; see Simulation.resolve_gains). ``k_tangential_N_m``: the stiffness a
    free axis meets on the surface, sticking (defaults to k_e); ``m_free_kg``: the
    effective mass along the free axis (defaults to m_eff). ``free_damper_factor``: the
    sampled damper's factor over the free axes (None: the free axes share kv_force, capped
    by ``damper_factor``). ``friction_at_tool_N``: the
    arm's joint Coulomb friction seen at the tool (``RobotDescription.friction_at_tool_N``),
    which sizes the integral (``integral_fraction``; None: the full ``INTEGRAL_FRACTION``).
    ``overrides``: user gains that take precedence.
    """
    if servo_period_s <= 0 or k_e_N_m <= 0 or m_eff_kg <= 0 or latency_periods < 0:
        raise ValueError("default_gains needs T > 0, k_e > 0, m_eff > 0, latency >= 0")
    T = servo_period_s
    m_z = m_eff_kg if m_z_kg is None else m_z_kg
    T_eff = T * (1 + latency_periods)

    # Force loop: the largest ω_f within both margins, then k_f from it — or the user's
    # k_f, around which the damping and the integral the user left out are designed (a
    # k_i sized for the default's larger k_f would destabilise a softer loop).
    omega_0 = math.sqrt(k_e_N_m / m_eff_kg)  # the bare contact (k_f = 0)
    omega_f = min(FORCE_OMEGA_T / T_eff, FORCE_OMEGA_MAX)
    kf = min(max(omega_f**2 / omega_0**2 - 1.0, 0.0), KF_MAX)
    if overrides is not None and overrides.kf is not None:
        kf = float(overrides.kf)
    omega_f = omega_0 * math.sqrt(1.0 + kf)
    factor = m_z / m_eff_kg if damper_factor is None else max(damper_factor, m_z / m_eff_kg)
    kv_cap = DAMPING_KVT / (factor * T_eff)
    kv_force = min(2.0 * FORCE_ZETA * omega_f * m_eff_kg / m_z, kv_cap)
    fric_err = None if friction_at_tool_N is None else friction_at_tool_N / (1.0 + kf)
    ki_force = (1.0 + kf) * integral_fraction(fric_err) * omega_f
    # Free axes: what they touch is the surface's tangential stick spring (k_t, the
    # table's own for the wrist, whose sensor complies along its axis only) and, once
    # sliding, its friction, a relay on the velocity's sign that a sampled gain k_f
    # turns into a (1 + k_f)-fold friction switching every tick. k_f,free ≤ 1 keeps the
    # amplified part below the physical friction (which sticks the tool, implicitly);
    # the stick spring's sampled loop takes the same ω T bound as the force axes.
    k_t = k_e_N_m if k_tangential_N_m is None else k_tangential_N_m
    m_t = m_eff_kg if m_free_kg is None else m_free_kg
    omega_t = math.sqrt(k_t / m_t)
    kf_free = min(KF_FREE_MAX, max((FORCE_OMEGA_T / (T_eff * omega_t)) ** 2 - 1.0, 0.0))
    # Slow rates (ω₀ T near or above 1): the sampled damper and integral may destabilise
    # the bare contact itself. Keep the largest fraction of them that minimises the
    # sampled model's spectral radius (closed_force_loop; none at all if that is best).
    best, best_r = 1.0, math.inf
    for frac in (1.0, 0.7, 0.5, 0.35, 0.25, 0.15, 0.1, 0.05, 0.0):
        r = _radius(T, k_e_N_m, m_eff_kg, kf, frac * kv_force, frac * ki_force,
                    latency_periods, m_z)
        if r < best_r - 1e-9:
            best, best_r = frac, r
        if r < 1.0 - 1e-6 and frac == 1.0:
            break  # stable as designed (every rate from 100 Hz up without latency)
    kv_force, ki_force = best * kv_force, best * ki_force
    kv_free = kv_force if free_damper_factor is None else min(
        kv_force, DAMPING_KVT / (max(free_damper_factor, 1e-9) * T_eff))
    kv_impact = impact_kv(T_eff, k_e_N_m, m_eff_kg, m_z, kv_cap)

    ratio = MOTION_RATE_RATIO_SLOW if 1.0 / T < MOTION_SLOW_BELOW_HZ - 1e-9 else MOTION_RATE_RATIO
    omega_m = 2.0 * math.pi * min(MOTION_HZ_MAX, 1.0 / (T * ratio))
    omega_m /= 1 + latency_periods
    kp = omega_m**2
    kv = 2.0 * MOTION_ZETA * omega_m
    # Slow rates: a bounded integral on the position error, so a small move beats the
    # joints' friction the soft P gain cannot (s³ + 2ω s² + ω² s + α ω³: stable for α < 2).
    ki_m = MOTION_INTEGRAL_ALPHA * omega_m**3 if ratio == MOTION_RATE_RATIO_SLOW else 0.0
    g = ResolvedGains(
        kp_pos=kp,
        kv_pos=kv,
        kp_ori=kp,
        kv_ori=kv,
        kf=kf,
        kv_force=kv_force,
        ki_force=ki_force,
        kv_impact=kv_impact,
        kf_free=kf_free,
        kv_free=kv_free,
        ki_pos=ki_m,
        ki_ori=ki_m,
    )
    law = force_law(FORCE_LAWS[0] if overrides is None or overrides.force_law is None
                    else overrides.force_law)
    if designed := law.designed_gains(omega_f):
        g = replace(g, **designed)  # type: ignore[arg-type]
    return g if overrides is None else g.merged(overrides)
