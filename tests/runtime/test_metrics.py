"""Force-step metrics on signals whose answers are known analytically."""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime import metrics

T = 1e-4  # fine sampling, so interpolated crossings are close to the analytic ones


def first_order_step(f0: float, f1: float, tau: float, n: int = 5000) -> tuple[np.ndarray, ...]:
    t = np.arange(n) * T
    return t, f1 + (f0 - f1) * np.exp(-t / tau)


def second_order_step(
    f0: float, f1: float, zeta: float, wn: float, n: int = 5000
) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) * T
    wd = wn * math.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * t) * (
        np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)
    )
    return t, f0 + (f1 - f0) * y


def test_first_order_rise_time_is_tau_ln9() -> None:
    tau = 0.004
    t, f = first_order_step(-5.56, -11.12, tau)
    m = metrics.step_metrics(t, f, -11.12)
    assert m.rise_time_s == pytest.approx(tau * math.log(9.0), rel=2e-3)
    assert m.overshoot_pct == 0.0
    assert m.steady_state_error_N < 1e-6
    # settles into a 5 % band at τ ln 20
    assert m.settling_time_s == pytest.approx(tau * math.log(20.0), abs=2 * T)


def test_second_order_overshoot_is_the_textbook_one() -> None:
    zeta, wn = 0.4, 600.0
    t, f = second_order_step(-5.56, -11.12, zeta, wn)
    m = metrics.step_metrics(t, f, -11.12)
    assert m.overshoot_pct == pytest.approx(
        100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-3
    )
    assert m.rise_time_s is not None and 0 < m.rise_time_s < 2.5 / wn


def test_steady_state_error_and_rise_on_the_actual_change() -> None:
    """A step that ends 0.5 N short: the error is 0.5 N and the rise time is measured on
    the change that happened (like the paper's 'rise time' of a sticky arm)."""
    tau = 0.002
    t, f = first_order_step(0.0, -10.0, tau)
    m = metrics.step_metrics(t, f, -10.5)
    assert m.steady_state_error_N == pytest.approx(0.5, abs=1e-6)
    assert m.final_N == pytest.approx(-10.0, abs=1e-6)
    assert m.rise_time_s == pytest.approx(tau * math.log(9.0), rel=2e-3)
    assert m.settling_time_s is not None  # 0.5 N is inside the 5 % band of 10.5 N
    short = metrics.step_metrics(t, f, -11.0)  # 1 N short: outside its 0.55 N band
    assert short.settling_time_s is None


def test_force_steps_split_on_set_point_changes_within_the_force_phase() -> None:
    t = np.arange(300) * 1e-3
    f_d = np.r_[np.zeros(50), np.full(100, -5.0), np.full(100, -10.0), np.full(50, -5.0)]
    f = f_d.copy()
    phase = np.r_[np.full(50, 1), np.full(250, 2)]
    steps = metrics.force_steps(t, f, f_d, phase)
    assert [s.setpoint_N for s in steps] == [-5.0, -10.0, -5.0]
    assert [round(s.t_start_s, 3) for s in steps] == [0.05, 0.15, 0.25]


def test_impact_peak_and_bounces() -> None:
    t = np.arange(1000) * 1e-3
    f = np.zeros(1000)
    f[100:120] = -np.sin(np.linspace(0, np.pi, 20)) * 30.0  # impact, 30 N peak
    f[130:150] = -3.0  # touches again after a lift-off
    f[150:160] = 0.0  # and again
    f[160:] = -5.0
    assert metrics.impact_peak_N(t, f) == pytest.approx(30.0, rel=0.01)
    assert metrics.bounces(f) == 2
    phase = np.r_[np.zeros(140), np.full(860, 2)]  # the first lift-off before the contact phases
    assert metrics.bounces(f, phase) == 1
    assert metrics.impact_peak_N(t, np.zeros(10)) == 0.0


def test_real_time_factor() -> None:
    assert metrics.real_time_factor(2.0, 0.05) == pytest.approx(40.0)
    assert metrics.real_time_factor(1.0, 0.0) == math.inf


def test_saturation_intervals_are_the_runs_at_the_range() -> None:
    T = 0.002
    t = np.arange(20) * T
    F = np.zeros((20, 3))
    F[3:6, 2] = -24.458  # three ticks at the (negative) range
    F[10, 0] = 24.458  # one tick, another axis
    F[12, 1] = 24.0  # below the level
    level = metrics.saturation_level_N(24.465, 0.0196)
    ivs = metrics.saturation_intervals(t, F, level, period_s=T)
    assert [(round(i.start_s, 6), round(i.end_s, 6)) for i in ivs] == [(0.006, 0.012),
                                                                      (0.02, 0.022)]
    assert ivs[0].duration_s == pytest.approx(3 * T)
    assert metrics.saturation_intervals(t, np.zeros((20, 3)), level) == []
    assert metrics.saturation_intervals(t[:0], F[:0], level) == []
