"""Identify the contact model along the force axis: k_e, m_eff and the wrist's first
resonance (the paper's section 9: "accurate modeling and identification of the
end-effector/sensor modes").

The experiment: approach the table along −z, the impact transition, then a staircase
of force set-points (steps excite every frequency) under the run-time's force law, at
a high servo rate (1 kHz by default: the wrist's payload mode is near 150 Hz, above a
200 Hz loop's Nyquist frequency). Every servo tick records the sensed force F_s,z, the
operational position z and velocity ż (from the joint encoders, through the
kinematics), and the force command f_a the servo applied along z (recomputed from its
public state: F_d, k_f, the integral, the damping k_v m_z ż).

Three fits, each with a one-sigma uncertainty:

- **k_e** (N/m), static: on the settled end of each step, the pressing force against
  the position, F = k_e (z_c − z), least squares; (the position is the arm's, so k_e is
  the series stiffness of sensor and table, eq. 19);
- **m_eff** (kg), dynamic: the decoupled end effector of eq. 19–22 along the force
  axis, m_eff z̈ = f_a − k_e (z − z_c) − b ż − f_c sign(ż) − f_0, least squares on the
  per-tick velocity changes (b, f_c, f_0 absorb the joints' viscous and Coulomb
  friction and any offset; the contact force is the rigid prediction k_e (z − z_c),
  so the wrist's payload counts in m_eff, as in the controller's model);
- **resonance** (Hz): the spectrum of the reading's residual from that rigid model,
  F_s,z − k_e (z − z_c), in the 64 ms after each step (averaged), past 5 × the
  contact's own frequency (``RESONANCE_ABOVE``); a mode is reported only if its peak stands
  ``RESONANCE_PROMINENCE`` × above the band's median and carries
  ``RESONANCE_MIN_FRACTION`` of the mean step (the finger has none: null).

Joint friction biases the mass fit upwards (stick–slip: only ticks with |ż| over
``SLIDING_M_S`` enter it; measured +7 % with friction on, +1–3 % off).

``true_values`` gives the plant's values to compare with (the tests hold the fits to
10 %). Runtime only: no cosmos_lang import; the CLI is cosmos_lang/identify.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from runtime.compensator import plant_contact_model
from runtime.errors import CosmosError
from runtime.instructions import (
    Approach,
    AxisMode,
    ContactGuard,
    Hold,
    Instruction,
    Kind,
    Limits,
    Phase,
    Sensor,
    Source,
    Spec,
    Termination,
)
from runtime.rules import CONTACT_THRESHOLD_N

IDENTIFY_SERVO_RATE_HZ = 1000.0
APPROACH_M_S = 0.02
STEP_S = 0.10
"""Each force level's duration (the loop settles in a fraction of it)."""
STEP_FRACTIONS = (0.1, 0.8, 0.15, 0.7, 0.1, 0.6, 0.2, 0.8, 0.3, 0.75, 0.1, 0.5)
"""Force levels as fractions of min(the sensor's range, ``MAX_PRESS_N``): 3.6 to 17 N
for both sensors (the finger's range is 5.5 lb, 24.5 N)."""
MAX_PRESS_N = 24.0
SETTLED_TAIL = 0.4
"""The last fraction of each step enters the static fit."""
SLIDING_M_S = 0.01
"""The mass fit uses the ticks with |ż| above this (the joints slide; near a stick the
Coulomb friction is anything up to its breakaway)."""
RESONANCE_PROMINENCE = 8.0
"""A spectral peak counts as a mode when it is this many times the band's median
(measured: the wrist's payload mode 13–15×, the finger's largest peak under 2×)."""
RESONANCE_MIN_FRACTION = 0.005
"""... and carries at least this fraction of the mean force step (measured at 1 kHz:
the wrist's mode 0.17–0.24 N on ~8 N steps, 2–3 %; the finger's largest 0.2–0.4 %)."""
RESONANCE_ABOVE = 5.0
"""... searched above this × the contact mode's frequency (a separate, higher mode)."""
RESONANCE_WINDOW_S = 0.064
"""The transient window after each step that the resonance search looks at."""


class IdentifyError(CosmosError):
    """The identification experiment could not run or fit (a fault, too few samples)."""


@dataclass(frozen=True)
class Estimate:
    """A fitted value and its one-sigma uncertainty (same unit)."""

    value: float
    sigma: float

    @property
    def relative(self) -> float:
        return abs(self.sigma / self.value) if self.value else math.inf


@dataclass(frozen=True)
class Identification:
    """The fitted contact model along z (base frame) and what it was fitted from."""

    sensor: str
    servo_rate_hz: float
    k_e_N_m: Estimate
    m_eff_kg: Estimate
    resonance_hz: Estimate | None
    friction_N: float
    """The fitted Coulomb friction along z (N), for information."""
    samples: int
    truth: dict[str, float | None] = field(default_factory=dict)
    """The plant's values (``true_values``) for comparison."""


def _source(line: int, text: str) -> Source:
    return Source(line=line, text=text, file="<identify>")


def _program(levels_N: list[float]) -> list[Instruction]:
    pos = Spec.position_everywhere()
    fz = pos.with_mode(2, AxisMode.FORCE)
    prog = [
        Instruction(kind=Kind.APPROACH, phase=Phase.FREE, spec=pos,
                    force_desired=(0.0,) * 6, motion=Approach((0.0, 0.0, -APPROACH_M_S)),
                    limits=Limits(),
                    termination=Termination(contact=ContactGuard((0.0, 0.0, -1.0),
                                                                CONTACT_THRESHOLD_N, 0.03)),
                    source=_source(1, "contact z")),
        Instruction(kind=Kind.IMPACT, phase=Phase.IMPACT, spec=fz, force_desired=(0.0,) * 6,
                    motion=Hold(), limits=Limits(), termination=Termination(duration_s=0.1),
                    source=_source(1, "contact z with damping")),
    ]
    for i, f in enumerate(levels_N):
        prog.append(Instruction(
            kind=Kind.FORCE, phase=Phase.FORCE, spec=fz,
            force_desired=(0.0, 0.0, -f, 0.0, 0.0, 0.0), motion=Hold(), limits=Limits(),
            termination=Termination(duration_s=STEP_S),
            source=_source(2 + i, f"force z {-f:.2f}N"),
        ))
    return prog


def true_values(sim: Any, u: np.ndarray | None = None) -> dict[str, float | None]:
    """The plant's k_e, m_eff and resonance along u (default base z), as a dict
    (``runtime.compensator.plant_contact_model``)."""
    m = plant_contact_model(sim, u)
    return {"k_e_N_m": m.k_e_N_m, "m_eff_kg": m.m_eff_kg, "resonance_hz": m.resonance_hz}


def _lstsq(A: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least squares: coefficients and their one-sigma standard errors."""
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = y - A @ coef
    dof = max(1, len(y) - A.shape[1])
    s2 = float(r @ r) / dof
    cov = s2 * np.linalg.pinv(A.T @ A)
    return coef, np.sqrt(np.maximum(np.diag(cov), 0.0))


def identify(
    sensor: Sensor = Sensor.FINGER,
    *,
    servo_rate_hz: float = IDENTIFY_SERVO_RATE_HZ,
    friction: bool = True,
    robot: str | None = None,
    plant_overrides: dict[str, Any] | None = None,
    loop: Any = None,
) -> Identification:
    """Run the excitation and fit k_e, m_eff, the resonance: on a fresh simulated arm,
    or on ``loop`` (a ``runtime.loop.core.ServoLoop`` over any plant boundary: a
    driver's robot, from where it stands, the table under the tool; its servo rate is
    the boundary's, the other arguments are the simulation's and ignored).

    ``robot``: a robot name or TOML path for ``PlantConfig.robot`` where the plant
    has one (else an IdentifyError). ``plant_overrides``: more PlantConfig fields
    (k_sensor_N_m, k_env_N_m, noise_N...). Only the simulation has true values to
    compare with (``Identification.truth``)."""
    if loop is not None:
        return _identify_on(loop, Sensor(loop.boundary.sensor.kind), truth=None)
    from runtime.plant import PlantConfig
    from runtime.simulation import SimConfig, Simulation

    kw: dict[str, Any] = {"sensor": sensor, "friction": friction, **(plant_overrides or {})}
    if robot is not None:
        if "robot" not in PlantConfig.__dataclass_fields__:
            raise IdentifyError("this run-time has one arm (no PlantConfig.robot yet)")
        kw["robot"] = robot
    sim = Simulation(SimConfig(servo_rate_hz=servo_rate_hz, plant=PlantConfig(**kw)))
    return _identify_on(sim, sensor, truth=true_values)


def _identify_on(sim: Any, sensor: Sensor, truth: Any) -> Identification:
    """The experiment and the fits on the loop ``sim``; ``truth(sim)``: the plant's
    values (None: none known)."""
    from runtime.decoder import Decoder

    range_N = float(sim.boundary.sensor.range_N)
    levels = [f * min(MAX_PRESS_N, range_N) for f in STEP_FRACTIONS]
    rows: list[tuple[float, ...]] = []
    u = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])

    def record(s: Any) -> None:
        servo = s.servo
        if servo.phase is not Phase.FORCE or servo.gains is None:
            rows.append((math.nan,) * 6)
            return
        g = servo.gains
        zdot = float(servo.xdot[2])
        Fs = float(s.F_s[2])
        m_z = float(u @ servo.coef.Lambda @ u)
        f_a = ((1.0 + g.kf) * float(servo.F_d[2]) - g.kf * Fs + float(servo.integral_N[2])
               - g.kv_force * m_z * zdot)
        rows.append((float(s.t_s), float(servo.x[2]), zdot, Fs, f_a,
                     float(bool(servo.saturated))))

    dec = Decoder(_program(levels))
    res = sim.run(dec, max_time_s=5.0, on_tick=record)
    if not res.ok:
        raise IdentifyError(f"the identification run stopped: {res.fault}")
    data = np.array(rows)
    known = {} if truth is None else truth(sim)
    T = float(sim.servo_period_s)

    # 1. k_e from the settled end of each step.
    zs, fs = [], []
    for out in dec.outcomes[2:]:
        sel = (data[:, 0] >= out.end_s - SETTLED_TAIL * out.duration_s) & (
            data[:, 0] <= out.end_s)
        if sel.sum() >= 3:
            zs.append(float(np.mean(data[sel, 1])))
            fs.append(float(np.mean(data[sel, 3])))
    if len(zs) < 3:
        raise IdentifyError("too few settled force steps to fit the contact stiffness")
    # F_s,z = k_e (z − z_c): pressing is negative force at z below z_c.
    A = np.column_stack([np.array(zs), np.ones(len(zs))])
    (k_e, b0), (sk, _) = _lstsq(A, np.array(fs))
    z_c = -b0 / k_e

    # 2. m_eff from the per-tick velocity changes.
    t, z, zd, Fs, fa, sat = data.T
    # Sliding samples only: while a joint sticks, Coulomb friction is any force up to
    # its breakaway, which no sign(ż) term models.
    moving = np.abs(zd[:-1]) > SLIDING_M_S
    ok = np.isfinite(t[:-1]) & np.isfinite(t[1:]) & (sat[:-1] == 0.0) & moving
    dv = (zd[1:] - zd[:-1]) / T
    Fc = k_e * (0.5 * (z[1:] + z[:-1]) - z_c)  # the rigid contact's F_s,z over the period
    y = fa[:-1] - Fc
    A = np.column_stack([dv, zd[:-1], np.sign(zd[:-1]), np.ones(len(dv))])
    A, y = A[ok], y[ok]
    if len(y) < 20:
        raise IdentifyError("too few samples to fit the effective mass")
    (m_eff, _, f_c, _), (sm, _, _, _) = _lstsq(A, y)

    # 3. the resonance: the reading's residual from the rigid contact.
    f0 = float(np.sqrt(k_e / m_eff) / (2 * math.pi))
    lag = float(sim.boundary.reading_lag_s)
    resonance = _resonance(Fs, z, zd, t, [o.start_s for o in dec.outcomes[2:]], k_e, z_c,
                           f0, T, lag, float(np.mean(np.abs(np.diff(levels)))))

    return Identification(
        sensor=sensor.value, servo_rate_hz=round(1.0 / T, 6),
        k_e_N_m=Estimate(float(k_e), float(sk)), m_eff_kg=Estimate(float(m_eff), float(sm)),
        resonance_hz=resonance, friction_N=float(abs(f_c)), samples=len(y), truth=known,
    )


def _resonance(Fs: np.ndarray, z: np.ndarray, zd: np.ndarray, t: np.ndarray,
               starts: list[float], k_e: float, z_c: float, f0_hz: float, T: float,
               lag_s: float, step_N: float) -> Estimate | None:
    """The strongest mode of the reading's residual from the rigid contact in the
    transient after each step: per-step windows (``RESONANCE_WINDOW_S``, detrended,
    Hann), their magnitude spectra averaged (the step train's own harmonics do not
    survive the short windows), searched past 5 f₀; None unless prominent."""
    # The reading refers to the state one physics step before the tick's z; the
    # contact's own damping c ż (fitted here) belongs to the rigid model too.
    r = Fs - k_e * (z - zd * lag_s - z_c)
    ok = np.isfinite(r) & np.isfinite(zd)
    if ok.sum() > 8:
        (c, c0), _ = _lstsq(np.column_stack([zd[ok], np.ones(int(ok.sum()))]), r[ok])
        r = r - c * zd - c0
    W = max(16, round(RESONANCE_WINDOW_S / T))
    nfft = 1 << (8 * W - 1).bit_length()
    acc = np.zeros(nfft // 2 + 1)
    n = 0
    ramp = np.arange(W)
    for t0 in starts:
        k0 = int(np.searchsorted(t, t0))
        w = r[k0:k0 + W]
        if len(w) < W or not np.all(np.isfinite(w)):
            continue
        w = w - np.polyval(np.polyfit(ramp, w, 1), ramp)
        acc += np.abs(np.fft.rfft(w * np.hanning(W), nfft))
        n += 1
    freq = np.fft.rfftfreq(nfft, T)
    band = (freq > RESONANCE_ABOVE * f0_hz) & (freq < 0.45 / T)
    if n == 0 or band.sum() < 8:
        return None
    sb, fb = acc[band] / (n * W / 4.0), freq[band]  # ≈ the amplitude (N) of a sinusoid
    i = int(np.argmax(sb))
    if sb[i] < RESONANCE_PROMINENCE * float(np.median(sb)) or sb[i] < (
            RESONANCE_MIN_FRACTION * step_N):
        return None
    # Uncertainty: the half-power half-width of the peak.
    half = sb[i] / math.sqrt(2.0)
    lo = i
    while lo > 0 and sb[lo] > half:
        lo -= 1
    hi = i
    while hi < len(sb) - 1 and sb[hi] > half:
        hi += 1
    return Estimate(float(fb[i]), float(0.5 * (fb[hi] - fb[lo])))
