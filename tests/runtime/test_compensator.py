"""The force compensator (runtime/compensator.py): its reference model's poles and
step, and a run under ``gains force law compensator`` through the servo's hook."""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime.compensator import COMP_OMEGA_T, ContactModel, ForceCompensator
from runtime.gains import FORCE_LAWS

U_Z = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


def _comp(T: float, friction_N: float = 0.0) -> ForceCompensator:
    return ForceCompensator(ContactModel(47619.0, 7.2, None, friction_N), U_Z, T,
                            m_z_kg=13.4, kf=5.5, ki=100.0, kv=99.0)


@pytest.mark.parametrize("T", [1 / 200, 1 / 500])
def test_reference_model_has_the_designed_double_pole(T: float) -> None:
    c = _comp(T)
    poles = np.linalg.eigvals(c.Ad - np.outer(c.Bd, c.K))
    np.testing.assert_allclose(poles, [math.exp(-COMP_OMEGA_T)] * 2, atol=1e-6)


def test_on_its_own_model_the_compensator_steps_without_overshoot() -> None:
    """The exact sampled contact driven by the command (plus the servo's damping on
    the true velocity): the force reaches F_d without overshoot and the feedback stays
    idle (the plant follows the reference)."""
    T = 1 / 200
    c = _comp(T)
    k, m, kv_mz = 47619.0, 7.2, 99.0 * 13.4
    # the plant m ẍ + k x = f − kv m_z ẋ, integrated finely over each held period
    x, v = -2.0 / k, 0.0
    c.start(k * x, v)
    c.set_desired(-10.0)
    F = []
    for _ in range(40):
        f = c.command(k * x, v) - kv_mz * v
        for _ in range(100):
            a = (f - k * x) / m
            v += a * T / 100
            x += v * T / 100
        F.append(k * x)
    F_arr = np.array(F)
    assert F_arr[-1] == pytest.approx(-10.0, abs=0.05)
    assert F_arr.min() > -10.0 * 1.02  # no overshoot past 2 %
    assert abs(c.integral_N) < 0.5


def test_compensator_is_a_force_law() -> None:
    assert "compensator" in FORCE_LAWS


def test_a_run_under_the_compensator_holds_the_force() -> None:
    from dataclasses import replace

    from runtime.decoder import Decoder
    from runtime.identify import _program
    from runtime.instructions import Gains
    from runtime.plant import PlantConfig
    from runtime.simulation import SimConfig, Simulation

    sim = Simulation(SimConfig(servo_rate_hz=500.0, plant=PlantConfig()))
    prog = [replace(i, gains=Gains(force_law="compensator")) for i in _program([5.0, 10.0])]
    dec = Decoder(prog)
    res = sim.run(dec, max_time_s=3.0)
    assert res.ok, res.fault
    assert sim.servo.compensator is not None
    assert dec.outcomes[-1].force_end_N[2] == pytest.approx(-10.0, abs=0.3)
