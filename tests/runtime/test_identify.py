"""The contact-model identification (runtime/identify.py): k_e, m_eff and the wrist's
payload mode fitted from a force staircase, against the plant's own values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime.identify import Identification, _two_mass_modes, identify
from runtime.instructions import Sensor


@pytest.fixture(scope="module", params=[Sensor.FINGER, Sensor.WRIST])
def fitted(request: pytest.FixtureRequest) -> Identification:
    return identify(request.param)  # friction on: the plant's default


def test_k_e_and_m_eff_within_10_percent_of_the_plant(fitted: Identification) -> None:
    t = fitted.truth
    assert fitted.k_e_N_m.value == pytest.approx(t["k_e_N_m"], rel=0.10)
    assert fitted.m_eff_kg.value == pytest.approx(t["m_eff_kg"], rel=0.10)
    # the stated uncertainties are honest about k_e (the fit is very good) and finite
    assert 0 < fitted.k_e_N_m.sigma < 0.01 * fitted.k_e_N_m.value
    assert 0 < fitted.m_eff_kg.sigma < 0.1 * fitted.m_eff_kg.value


def test_resonance_only_for_the_wrist(fitted: Identification) -> None:
    true = fitted.truth["resonance_hz"]
    if fitted.sensor == "finger":
        assert true is None and fitted.resonance_hz is None
    else:
        assert fitted.resonance_hz is not None and true is not None
        assert fitted.resonance_hz.value == pytest.approx(true, rel=0.10)


def test_two_mass_modes_limits() -> None:
    """A payload on a sensor spring against a stiff table: the upper mode tends to
    sqrt((k_s + k_env)/m_p) as the arm's mass grows, the lower to sqrt(k_e/m_arm)."""
    lo, hi = _two_mass_modes(1e6, 1.36, 2e5, 1e6)
    assert hi == pytest.approx(math.sqrt(1.2e6 / 1.36), rel=1e-4)
    assert lo * math.sqrt(1e6) == pytest.approx(math.sqrt(1 / (1 / 2e5 + 1 / 1e6)), rel=1e-3)
    w = np.sqrt(np.sort(np.linalg.eigvals(np.array([[2e5 / 8.0, -2e5 / 8.0],
                                                    [-2e5 / 1.36, 1.2e6 / 1.36]])).real))
    assert _two_mass_modes(8.0, 1.36, 2e5, 1e6) == pytest.approx(tuple(w))
