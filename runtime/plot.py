"""Figure 5-style plots: sensed and desired force against time (matplotlib, Agg).

Plain arrays in (a trace's columns), a PNG out. Forces are drawn in the script's
unit (``unit = ("oz", 0.278...)``: name and size in N); the contact phases are
shaded (impact, force control) and statement boundaries marked with their line.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from runtime.errors import CosmosError
from runtime.instructions import Phase
from runtime.trace import PHASE_CODE

PHASE_COLOURS: dict[int, tuple[str, str]] = {
    PHASE_CODE[Phase.IMPACT]: ("#f4a261", "impact (eq. 24)"),
    PHASE_CODE[Phase.FORCE]: ("#a8dadc", "force control (eq. 23)"),
}


OFF_SCALE = 3.0
"""A sensed force beyond this many times the largest set-point is clipped ..."""
CLIP_SCALE = 1.6
"""... to this many times the largest set-point (the steps stay legible)."""


class PlotError(CosmosError):
    """The plot could not be written (a bad path, nothing to draw)."""


@dataclass(frozen=True)
class Boundary:
    """A statement boundary: where a statement began, and its script line."""

    t_s: float
    line: int
    label: str = ""


def _spans(t: np.ndarray, phase: np.ndarray) -> list[tuple[float, float, int]]:
    """Maximal runs of one phase code as (t_start, t_end, code)."""
    out: list[tuple[float, float, int]] = []
    if len(t) == 0:
        return out
    change = np.flatnonzero(np.diff(phase) != 0) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change, [len(t)]))
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        t_end = float(t[b]) if b < len(t) else float(t[-1]) + dt
        out.append((float(t[a]), t_end, int(phase[a])))
    return out


def force_figure(
    t_s: np.ndarray,
    f_N: np.ndarray,
    f_d_N: np.ndarray,
    phase: np.ndarray,
    *,
    unit: tuple[str, float] = ("N", 1.0),
    boundaries: Sequence[Boundary] = (),
    title: str = "Contact force time response",
    axis_label: str = "F_z",
    position_mm: np.ndarray | None = None,
    reference: tuple[str, float, float] | None = None,
    t_window_s: tuple[float, float] | None = None,
    saturation: Sequence[tuple[float, float]] = (),
) -> Any:
    """A matplotlib Figure: force (and, if given, the tool's displacement in mm below).

    ``reference = (text, rise_time_s, error_N)`` writes the paper's figures in a corner.
    ``t_window_s`` restricts the time axis. ``saturation``: (start, end) spans (s) when
    the sensor read its full range, hatched and said in a note; a peak inside one is
    written as a lower bound (≥).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(t_s, dtype=float)
    if t.size == 0:
        raise PlotError("nothing to plot: the run recorded no servo ticks")
    name, size = unit
    f = np.asarray(f_N, dtype=float) / size
    fd = np.asarray(f_d_N, dtype=float) / size
    ph = np.asarray(phase).astype(int)
    sel = np.ones(t.size, bool)
    if t_window_s is not None:
        sel = (t >= t_window_s[0]) & (t <= t_window_s[1])
        if not sel.any():
            raise PlotError("nothing to plot in the requested time window")
    t, f, fd, ph = t[sel], f[sel], fd[sel], ph[sel]

    nrows = 2 if position_mm is not None else 1
    fig, axes = plt.subplots(
        nrows, 1, sharex=True, figsize=(8.0, 4.5 if nrows == 1 else 6.0),
        gridspec_kw={"height_ratios": [3, 1]} if nrows == 2 else None, squeeze=False,
    )
    ax = axes[0][0]
    seen: set[int] = set()
    for a, b, code in _spans(t, ph):
        if code in PHASE_COLOURS:
            colour, label = PHASE_COLOURS[code]
            for i, row in enumerate(axes):
                first = i == 0 and code not in seen
                row[0].axvspan(a, b, color=colour, alpha=0.35, lw=0,
                               label=label if first else None)
            seen.add(code)
    sat_total = 0.0
    for i, (a, b) in enumerate(saturation):
        sat_total += b - a
        ax.axvspan(a, b, facecolor="none", edgecolor="#9d0208", hatch="////", lw=0,
                   label="sensor at its full range (clipped)" if i == 0 else None)
    if saturation:
        ax.text(0.99, 0.80, f"sensor saturated {sat_total * 1e3:.0f} ms "
                f"({len(saturation)} span{'s' if len(saturation) > 1 else ''})",
                transform=ax.transAxes, ha="right", va="top", fontsize=7, color="#9d0208",
                bbox={"facecolor": "white", "alpha": 0.85, "lw": 0})
    ax.plot(t, fd, color="#1d3557", lw=1.2, ls="--", label=f"desired {axis_label}")
    ax.plot(t, f, color="#e63946", lw=1.0, label=f"sensed {axis_label}")
    lo, hi = float(min(f.min(), fd.min())), float(max(f.max(), fd.max()))
    span_d = float(np.max(np.abs(fd))) if fd.size else 0.0
    if span_d > 0 and max(abs(lo), abs(hi)) > OFF_SCALE * span_d:
        # An impact spike many times the set-points would flatten the steps: clip it
        # and say how high it went.
        lim = CLIP_SCALE * span_d
        i_peak = int(np.argmax(np.abs(f)))
        lo, hi = max(lo, -lim), min(hi, lim)
        ge = "≥ " if any(a <= t[i_peak] < b for a, b in saturation) else ""
        ax.text(
            0.99, 0.90,
            f"peak {ge}{f[i_peak]:.0f} {name} at t = {t[i_peak]:.3f} s (off scale)",
            transform=ax.transAxes, ha="right", va="top", fontsize=7, color="#e63946",
            bbox={"facecolor": "white", "alpha": 0.85, "lw": 0},
        )
    pad = 0.08 * max(hi - lo, 1e-6)
    ax.set_ylim(lo - pad, hi + pad)
    t_lo, t_hi = float(t[0]), float(t[-1])
    for bd in boundaries:
        if t_lo <= bd.t_s <= t_hi:
            for row in axes:
                row[0].axvline(bd.t_s, color="0.4", lw=0.6, ls=":")
            ax.annotate(
                f"{bd.line}", (bd.t_s, 1.0), xycoords=("data", "axes fraction"),
                xytext=(2, -10), textcoords="offset points", fontsize=7, color="0.3",
            )
    ax.set_ylabel(f"force ({name})")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left", fontsize=7, framealpha=0.8)
    if reference is not None:
        text, rise_s, err_N = reference
        ax.text(
            0.99, 0.02, f"{text}: rise {rise_s * 1e3:.0f} ms, error {err_N / size:.1f} {name}",
            transform=ax.transAxes, ha="right", va="bottom", fontsize=7, color="0.2",
        )
    if position_mm is not None:
        ax2 = axes[1][0]
        ax2.plot(t, np.asarray(position_mm, dtype=float)[sel], color="#457b9d", lw=1.0)
        ax2.set_ylabel("tool (mm)")
        ax2.grid(True, alpha=0.3)
    axes[-1][0].set_xlabel("time (s)")
    axes[-1][0].set_xlim(t_lo, t_hi)
    fig.tight_layout()
    return fig


def save_force_plot(path: str | Path, *args: Any, **kwargs: Any) -> Path:
    """``force_figure(*args, **kwargs)`` written to ``path`` (PNG, or any matplotlib format)."""
    import matplotlib.pyplot as plt

    fig = force_figure(*args, **kwargs)
    p = Path(path)
    try:
        fig.savefig(p, dpi=120)
    except (OSError, ValueError) as exc:
        raise PlotError(f"cannot write the plot {p}: {exc}") from exc
    finally:
        plt.close(fig)
    return p
