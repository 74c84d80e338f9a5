"""runtime/plot.py: Figure 5-style force plots from trace columns."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from runtime.plot import Boundary, PlotError, _spans, force_figure, save_force_plot

OZ = ("oz", 0.27801385)


def synthetic() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Approach (free), impact, then a -20/-40 oz force square wave, sampled at 1 kHz."""
    t = np.arange(0.0, 1.0, 1e-3)
    phase = np.where(t < 0.2, 0, np.where(t < 0.3, 1, 2))
    f_d = np.where(phase < 2, 0.0, np.where((t >= 0.6) & (t < 0.8), -40, -20) * OZ[1])
    f = f_d + 0.02 * np.sin(t * 300.0)
    return t, f, f_d, phase


def test_spans_are_the_phase_runs() -> None:
    t, _, _, phase = synthetic()
    spans = _spans(t, phase)
    assert [code for _, _, code in spans] == [0, 1, 2]
    assert spans[1][0] == pytest.approx(0.2) and spans[1][1] == pytest.approx(0.3)
    assert spans[-1][1] == pytest.approx(1.0)  # the last span reaches past the last sample


def test_figure_draws_force_in_the_script_unit_with_phases_and_boundaries() -> None:
    t, f, f_d, phase = synthetic()
    fig = force_figure(
        t,
        f,
        f_d,
        phase,
        unit=OZ,
        boundaries=[Boundary(0.3, 5), Boundary(0.6, 6), Boundary(0.8, 7)],
        position_mm=np.linspace(0, -10, t.size),
    )
    try:
        ax, ax2 = fig.axes
        lines = {ln.get_label(): ln for ln in ax.get_lines() if not ln.get_label().startswith("_")}
        sensed = lines["sensed F_z"].get_ydata()
        desired = lines["desired F_z"].get_ydata()
        assert np.min(desired) == pytest.approx(-40.0)  # drawn in oz, not N
        assert np.allclose(np.asarray(sensed), f / OZ[1])
        assert ax.get_ylabel() == "force (oz)"
        # impact and force phases shaded: one legend entry each
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert "impact (eq. 24)" in labels and "force control (eq. 23)" in labels
        # three statement boundaries, on both panels, with their line numbers
        vlines = [ln for ln in ax.get_lines() if ln.get_linestyle() == ":"]
        assert len(vlines) == 3
        assert {a.get_text() for a in ax.texts} >= {"5", "6", "7"}
        assert ax2.get_ylabel() == "tool (mm)"
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_save_writes_a_png(tmp_path: Path) -> None:
    t, f, f_d, phase = synthetic()
    out = save_force_plot(
        tmp_path / "f.png", t, f, f_d, phase, unit=OZ, reference=("paper", 0.018, 2.4 * OZ[1])
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_errors_are_cosmos_errors(tmp_path: Path) -> None:
    t, f, f_d, phase = synthetic()
    with pytest.raises(PlotError):
        save_force_plot(tmp_path / "none.png", t[:0], f[:0], f_d[:0], phase[:0])
    with pytest.raises(PlotError):
        save_force_plot(tmp_path / "no" / "such" / "dir.png", t, f, f_d, phase)
    with pytest.raises(PlotError):
        force_figure(t, f, f_d, phase, t_window_s=(5.0, 6.0))


def test_an_impact_spike_far_beyond_the_setpoints_is_clipped_and_labelled() -> None:
    t, f, f_d, phase = synthetic()
    f = f.copy()
    f[250] = -250 * OZ[1]  # a wrist-like impact: six times the largest set-point
    fig = force_figure(t, f, f_d, phase, unit=OZ)
    try:
        ax = fig.axes[0]
        lo = ax.get_ylim()[0]
        assert -80 < lo < -40  # the steps stay legible
        assert any("off scale" in a.get_text() and "-250" in a.get_text() for a in ax.texts)
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_sensor_saturation_is_hatched_and_a_clipped_peak_is_a_lower_bound() -> None:
    t, f, f_d, phase = synthetic()
    f = f.copy()
    f[250:255] = -250 * OZ[1]  # clipped at the range for five ticks
    span = (float(t[250]), float(t[255]))
    fig = force_figure(t, f, f_d, phase, unit=OZ, saturation=[span])
    try:
        ax = fig.axes[0]
        texts = [a.get_text() for a in ax.texts]
        assert any("≥ -250" in x for x in texts)
        assert any("sensor saturated" in x for x in texts)
        labels = ax.get_legend_handles_labels()[1]
        assert "sensor at its full range (clipped)" in labels
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
