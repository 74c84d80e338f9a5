"""Reproduce the paper's Figure 5 and 6 experiments in simulation; write docs/reproduction.md.

Runs examples/figure5.cos (finger sensor) and examples/figure6.cos (wrist sensor)
through the same Session `cosmos run` uses, at the paper's rates (servo 200 Hz,
dynamics 100 Hz) and at the run-time's defaults, friction on and off, with and
without a one-period computation latency; then two ablations:

- the impact transition (eq. 24) against bouncing at 4 in/s, over a grid of force
  gains, with and without ``with damping``;
- dynamic decoupling: Λ(q) in the command replaced by a constant (its value at
  home, or a scalar mass and inertia), on a task that moves away from home,
  presses and slides: how much the motion and force errors grow.

Everything in docs/reproduction.md and its plots is produced here (never by hand).
Not run in CI; a few minutes.

    python3 bench/figure5.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosmos_lang.compiler import Compiler  # noqa: E402
from cosmos_lang.run import write_plot  # noqa: E402
from cosmos_lang.session import ExecResult, Session, SessionOptions  # noqa: E402
from cosmos_lang.summary import RunSummary, summarize  # noqa: E402
from cosmos_lang.units import OZ_N  # noqa: E402
from runtime.instructions import AxisMode, Spec  # noqa: E402
from runtime.servo import Servo  # noqa: E402
from runtime.simulation import (  # noqa: E402
    DEFAULT_DYNAMICS_RATE_HZ,
    DEFAULT_SERVO_RATE_HZ,
    PAPER_DYNAMICS_RATE_HZ,
    PAPER_SERVO_RATE_HZ,
)

OZ = OZ_N
DOCS = ROOT / "docs"
PAPER = {
    "figure5": {"rise_s": 0.018, "error_oz": 2.4, "sensor": "finger"},
    "figure6": {"rise_s": 0.020, "error_oz": 3.2, "sensor": "wrist"},
}
RATES = {
    "paper": (PAPER_SERVO_RATE_HZ, PAPER_DYNAMICS_RATE_HZ),
    "default": (DEFAULT_SERVO_RATE_HZ, DEFAULT_DYNAMICS_RATE_HZ),
}


@dataclass
class Outcome:
    session: Session
    result: ExecResult
    summary: RunSummary
    wall_s: float


def run(text: str, file: str, options: SessionOptions, servo_class: Any = None,
        on_tick: Any = None, prepare: Any = None) -> Outcome:
    s = Session(options, file=file)
    s.compiler = Compiler(file)  # the program's own setup builds the simulation
    s.compiler.compile(text)
    prog = s.compiler.program()
    sim = s.simulation
    if prepare is not None:
        prepare(sim)
    if servo_class is not None:
        sim.servo.__class__ = servo_class
    t0 = time.perf_counter()
    r = s.execute(prog, on_tick=on_tick, handle_sigint=False)
    assert not r.notes, r.notes  # no rebuild: the swapped-in servo was the one that ran
    return Outcome(s, r, summarize(s, r), time.perf_counter() - t0)


# --- 1. the experiments ------------------------------------------------------------------


@dataclass
class Row:
    experiment: str
    law: str
    rates: str
    friction: bool
    latency: int
    rise_ms: list[float]
    error_oz: float
    error_max_oz: float
    overshoot_pct: float
    bounces: int
    impact_peak_oz: float
    rtf: float
    fault: str | None


def figures(o: Outcome) -> tuple[list[float], float, float, float]:
    steps = [st for st in o.summary.steps if st.kind == "force"]
    real = [st for st in steps[1:] if st.rise_time_s is not None]  # the steps after the first
    rises = [st.rise_time_s * 1e3 for st in real if st.rise_time_s is not None]
    errs = [st.steady_state_error_N / OZ for st in steps]
    over = max((st.overshoot_pct or 0.0 for st in real), default=float("nan"))
    return rises, (statistics.mean(errs) if errs else float("nan")), \
        (max(errs) if errs else float("nan")), over


def experiments(quick: bool) -> tuple[list[Row], dict[str, Outcome]]:
    rows: list[Row] = []
    keep: dict[str, Outcome] = {}
    for exp in ("figure5", "figure6"):
        path = ROOT / "examples" / f"{exp}.cos"
        text = path.read_text()
        for rates, (servo, dyn) in RATES.items():
            for friction, latency, law in [(f, lat, "default") for f in (True, False)
                                           for lat in (0, 1)] + [(True, 0, PAPER_LAW)]:
                if quick and (not friction or latency):
                    continue
                src = text if law == "default" else _paper_law(text)
                o = run(src, f"examples/{exp}.cos", SessionOptions(
                    servo_rate_hz=servo, dynamics_rate_hz=dyn, friction=friction,
                    latency_periods=latency))
                rises, err, err_max, over = figures(o)
                f = o.result.fault
                rows.append(Row(exp, law, rates, friction, latency, rises, err, err_max, over,
                                o.summary.bounces, o.summary.impact_peak_N / OZ,
                                o.summary.real_time_factor,
                                None if f is None else f"{f.kind} (line {f.source.line})"
                                if f.source else f.kind))
                if friction and latency == 0 and law == "default":
                    keep[f"{exp}_{rates}"] = o
                on_off = "on " if friction else "off"
                print(f"  {exp} {law[:9]:9s} {rates:7s} friction {on_off} "
                      f"latency {latency}: rise {_ms(rises)} ms, error {err:.2f} oz, "
                      f"overshoot {over:.0f} %, bounces {o.summary.bounces}, "
                      f"rtf {o.summary.real_time_factor:.1f}"
                      + (f", FAULT {rows[-1].fault}" if f else ""), flush=True)
    return rows, keep


PAPER_LAW = "paper's law (k_i = 0)"


def _paper_law(text: str) -> str:
    """The script with the integral term off: eq. 22 exactly (P + damping)."""
    lines = text.splitlines()
    at = max((i for i, ln in enumerate(lines) if ln.startswith(("sensor", "rates"))),
             default=-1)
    return "\n".join([*lines[: at + 1], "gains force ki 0", *lines[at + 1 :]]) + "\n"


def _ms(v: list[float]) -> str:
    return "—" if not v else "/".join(f"{x:.1f}" for x in v)


# --- 2. the impact transition ------------------------------------------------------------

IMPACT_SCRIPT = """\
sensor finger
gains force kf {kf:.4g} kv {kv:.4g}
contact z at -4in/s{damping}
force z -20oz for 0.4s
"""


def default_force_gains(servo_hz: float, dyn_hz: float) -> tuple[float, float]:
    s = Session(SessionOptions(servo_rate_hz=servo_hz, dynamics_rate_hz=dyn_hz))
    spec = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)
    g = s.simulation.resolve_gains(None, spec)
    return g.kf, g.kv_force


@dataclass
class ImpactCell:
    rates: str
    friction: bool
    damping: bool
    runs: int
    bounced: int
    bounced_force: int
    faulted: int
    peak_oz: float


def impact_ablation(quick: bool) -> tuple[list[ImpactCell], dict[str, tuple[float, float]],
                                          list[float]]:
    mults = [0.5, 1.0, 2.0] if quick else [0.25, 0.5, 1.0, 2.0]
    cells: list[ImpactCell] = []
    defaults: dict[str, tuple[float, float]] = {}
    for rates, (servo, dyn) in RATES.items():
        kf0, kv0 = default_force_gains(servo, dyn)
        defaults[rates] = (kf0, kv0)
        for friction in (True, False):
            for damping in (True, False):
                bounced = bounced_force = faulted = 0
                peaks: list[float] = []
                n = 0
                for mf in mults:
                    for mv in mults:
                        text = IMPACT_SCRIPT.format(
                            kf=kf0 * mf, kv=kv0 * mv,
                            damping=" with damping for 0.10s" if damping else "")
                        o = run(text, "impact.cos", SessionOptions(
                            servo_rate_hz=servo, dynamics_rate_hz=dyn, friction=friction))
                        n += 1
                        f = o.result.fault
                        lifted = o.summary.bounces > 0 or (f is not None
                                                           and f.kind == "contact_lost")
                        bounced += int(lifted)
                        bounced_force += int(_bounces_in_force_phase(o) > 0 or (
                            f is not None and f.kind == "contact_lost"))
                        faulted += int(f is not None and f.kind != "contact_lost")
                        peaks.append(o.summary.impact_peak_N / OZ)
                cells.append(ImpactCell(rates, friction, damping, n, bounced, bounced_force,
                                        faulted, max(peaks)))
                print(f"  impact {rates:7s} friction {'on ' if friction else 'off'} "
                      f"{'with' if damping else 'without'} damping: "
                      f"{bounced}/{n} bounced ({bounced_force} under force control), "
                      f"{faulted} other faults", flush=True)
    return cells, defaults, mults


def _bounces_in_force_phase(o: Outcome) -> int:
    """Releases counted on the force-control rows only (not during the transition)."""
    from runtime import metrics

    tr = o.session.trace
    a = o.result.trace_start
    ph = tr.column("phase", a)
    f = -tr.column("fz", a)
    sel = ph == 2
    return metrics.bounces(f[sel], None, contact_N=0.5) if sel.any() else 0


# --- 3. dynamic decoupling ---------------------------------------------------------------

DECOUPLING_SCRIPT = """\
sensor finger
move x 3in at 4in/s
move y -3in at 4in/s
contact z at -4in/s with damping for 0.10s
force z -20oz for 0.3s
force z -40oz for 0.3s
move x -3in at 2in/s
move y 3in at 2in/s
move z 1in
"""


CRUISE_FRACTION = 0.5
"""The error across the motion is taken where the commanded speed is at least half
of the free moves' 4 in/s (away from the ends, where the motion has no direction)."""


class ConstantLambdaServo(Servo):
    """The servo with Λ(q) in the command (eq. 18's JᵀΛΩ and the damping) replaced by
    a constant; the gains and b̃ still use the true Λ (only the decoupling changes)."""

    Lambda_const: np.ndarray

    def _rebuild(self) -> None:
        c = self.coef
        saved = c.Lambda.copy()
        c.Lambda[:] = type(self).Lambda_const
        try:
            super()._rebuild()
        finally:
            c.Lambda[:] = saved


@dataclass
class DecouplingRow:
    law: str
    friction: bool
    motion_error_mm: float
    cross_error_mm: float
    force_error_oz: float
    slide_force_error_oz: float
    drift_mm: float
    fault: str | None


def decoupling_ablation() -> tuple[list[DecouplingRow], np.ndarray]:
    home = Session(SessionOptions())
    L_home = np.array(home.simulation.servo.coef.Lambda, dtype=float)
    d = np.diag(L_home)
    L_scalar = np.diag([d[:3].mean()] * 3 + [d[3:].mean()] * 3)
    rows: list[DecouplingRow] = []
    laws = (("Λ(q) (the paper)", None), ("Λ(home), constant", L_home),
            ("scalar mass and inertia", L_scalar))
    for friction, (law, L) in [(f, x) for f in (False, True) for x in laws]:
        cls = None
        if L is not None:
            cls = type("ConstLambda", (ConstantLambdaServo,), {"Lambda_const": L})
        track: list[tuple[float, float, int, float]] = []

        def on_tick(sim: Any, track: list[tuple[float, float, int, float]] = track) -> None:
            e = np.asarray(sim.setpoint.x_d) - np.asarray(sim.servo.x)
            v = np.asarray(sim.setpoint.v_d[:3])
            speed = float(np.linalg.norm(v))
            # the coupling: the error across the commanded motion, not along it
            cross = (float(np.linalg.norm(e - (e @ v) * v / speed**2))
                     if speed > CRUISE_FRACTION * 0.1016 else np.nan)
            track.append((float(sim.t_s), float(np.linalg.norm(e)),
                          int(sim.servo.phase.value == "free"), cross))

        o = run(DECOUPLING_SCRIPT, "decoupling.cos", SessionOptions(friction=friction),
                servo_class=cls, on_tick=on_tick)
        arr = np.array(track)
        free = arr[arr[:, 2] == 1] if len(arr) else arr
        first_contact = next((st.end_s for st in o.result.statements if st.ended == "contact"),
                             np.inf)
        free = free[free[:, 0] < first_contact] if len(free) else free
        motion_err = float(free[:, 1].max()) * 1e3 if len(free) else float("nan")
        cruising = free[~np.isnan(free[:, 3])] if len(free) else free
        cross_err = float(cruising[:, 3].max()) * 1e3 if len(cruising) else float("nan")
        holds = [st for st in o.summary.steps if st.kind == "force"]
        slides = [st for st in o.summary.steps if st.kind == "move"]
        f = o.result.fault
        rows.append(DecouplingRow(
            law, friction, motion_err, cross_err,
            max((st.steady_state_error_N / OZ for st in holds), default=float("nan")),
            _max_force_error(o, slides),
            max((st.drift_m * 1e3 for st in holds if st.drift_m is not None),
                default=float("nan")),
            None if f is None else f"{f.kind} (line {f.source.line if f.source else '?'}, "
                                   f"t = {f.t_s:.2f} s)"))
        on_off = "on " if friction else "off"
        print(f"  decoupling friction {on_off} {law}: motion {motion_err:.2f} mm "
              f"(across {cross_err:.2f}), "
              f"slide force error {rows[-1].slide_force_error_oz:.2f} oz"
              + (f", FAULT {f}" if f else ""), flush=True)
    return rows, L_home


def _max_force_error(o: Outcome, slides: list[Any]) -> float:
    """Largest |F_z − F_d| during the moves while pressing, past their first 50 ms."""
    tr = o.session.trace
    t, fz, fzd = tr["t"], tr["fz"], tr["fz_d"]
    worst = 0.0
    for st in slides:
        sel = (t >= st.t_start_s + 0.05) & (t < st.t_end_s)
        if sel.any():
            worst = max(worst, float(np.max(np.abs(fz[sel] - fzd[sel]))))
    return worst / OZ if slides else float("nan")


# --- the report ----------------------------------------------------------------------------


def write_report(rows: list[Row], keep: dict[str, Outcome], cells: list[ImpactCell],
                 defaults: dict[str, tuple[float, float]], mults: list[float],
                 dec: list[DecouplingRow], L_home: np.ndarray, wall_s: float,
                 quick: bool) -> Path:
    plots = {}
    for key, o in keep.items():
        exp, rates = key.split("_")
        p = DOCS / f"reproduction_{key}.png"
        ref = PAPER[exp]
        servo, dyn = RATES[rates]
        write_plot(p, o.session, o.result,
                   title=f"{exp}.cos ({ref['sensor']} sensor), servo {servo:g} Hz / "
                         f"dynamics {dyn:g} Hz, friction on",
                   reference=("paper", float(ref["rise_s"]), float(ref["error_oz"]) * OZ))
        plots[key] = p.name

    L: list[str] = []
    w = L.append
    w("# Reproduction of the paper's force experiments (Figures 5 and 6)")
    w("")
    w("Produced by `python3 bench/figure5.py` — do not edit by hand. "
      f"This run took {wall_s:.0f} s{' (--quick)' if quick else ''}.")
    w("")
    w("The scripts are `examples/figure5.cos` (finger sensor: contact at 4 in/s, impact "
      "transition for 0.10 s, then the square wave −20, −40, −20 oz) and "
      "`examples/figure6.cos` (wrist sensor: the same contact, then a square wave "
      "−20/−40 oz). Each runs on the simulated PUMA 560 through the Session that "
      "`cosmos run` uses, with the rates and plant settings given by options. "
      "The paper's figures are quoted as numbers (its plots are not reproduced as "
      "images); each of our plots carries the paper's numbers in its corner.")
    w("")
    w("*default* is the run-time's force law: eq. 22/23 plus an integral on the force "
      "error (`runtime/gains.py`); *paper's law* adds `gains force ki 0` to the script: "
      "eq. 22 as published (proportional + damping).")
    w("")
    w("Figures: *rise* is 10–90 % of the actual change of each step after the first "
      "(the −20→−40 and −40→−20 transitions; the first step starts from the impact), "
      "*error* is the mean |F − F_d| over the last 30 % of each force step (mean over "
      "the steps; worst step in brackets), *overshoot* the largest of the real steps, "
      "*rtf* the real-time factor (simulated s per wall s, this machine, shared).")
    w("")
    w("## Side by side with the paper")
    w("")
    w("| experiment | source | servo / dynamics | rise (ms) | error (oz) |")
    w("|---|---|---|---|---|")
    for exp in ("figure5", "figure6"):
        ref = PAPER[exp]
        w(f"| {exp} ({ref['sensor']}) | paper | 200 / 100 Hz | {ref['rise_s'] * 1e3:.0f} | "
          f"{ref['error_oz']:.1f} |")
        for rates in RATES:
            for r in [x for x in rows if x.experiment == exp and x.rates == rates
                      and x.friction and x.latency == 0]:
                servo, dyn = RATES[rates]
                w(f"| {exp} ({ref['sensor']}) | simulation, friction on, {r.law} | "
                  f"{servo:g} / {dyn:g} Hz | {_ms(r.rise_ms)} | "
                  f"{r.error_oz:.2f} ({r.error_max_oz:.2f}) |"
                  + (f" fault: {r.fault}" if r.fault else ""))
    w("")
    for key, name in plots.items():
        w(f"![{key}]({name})")
        w("")
    w("## All runs")
    w("")
    w("| experiment | law | rates | friction | latency | rise (ms) | error (oz) "
      "| overshoot (%) | bounces | impact peak (oz) | rtf | fault |")
    w("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        servo, dyn = RATES[r.rates]
        w(f"| {r.experiment} | {r.law} | {r.rates} ({servo:g}/{dyn:g} Hz) | "
          f"{'on' if r.friction else 'off'} | {r.latency} | {_ms(r.rise_ms)} | "
          f"{r.error_oz:.2f} ({r.error_max_oz:.2f}) | {r.overshoot_pct:.0f} | {r.bounces} | "
          f"{r.impact_peak_oz:.0f} | {r.rtf:.1f} | {r.fault or ''} |")
    w("")
    w("### Targets")
    w("")
    f5p = next((x for x in rows if x.experiment == "figure5" and x.rates == "paper"
                and x.friction and x.latency == 0 and x.law == "default"), None)
    f5d = next((x for x in rows if x.experiment == "figure5" and x.rates == "default"
                and x.friction and x.latency == 0 and x.law == "default"), None)
    if f5p is not None:
        ok = bool(f5p.rise_ms) and max(f5p.rise_ms) <= 18.0 and f5p.error_max_oz <= 2.4
        w(f"- figure5 at the paper's rates, friction on: rise {_ms(f5p.rise_ms)} ms "
          f"(paper 18), error {f5p.error_oz:.2f} oz, worst {f5p.error_max_oz:.2f} "
          f"(paper 2.4): **{'met' if ok else 'not met'}**.")
    if f5d is not None:
        ok = (bool(f5d.rise_ms) and max(f5d.rise_ms) < 6.0 and f5d.error_max_oz < 0.3
              and f5d.overshoot_pct < 25.0 and f5d.bounces == 0)
        w(f"- figure5 at the default rates, friction on: rise {_ms(f5d.rise_ms)} ms "
          f"(target < 6), worst error {f5d.error_max_oz:.2f} oz (< 0.3), overshoot "
          f"{f5d.overshoot_pct:.0f} % (< 25), bounces {f5d.bounces} (0): "
          f"**{'met' if ok else 'not met'}**.")
        w(f"- real-time factor of the whole figure5 run at the default rates: "
          f"{f5d.rtf:.1f} (target > 25): **{'met' if f5d.rtf > 25 else 'not met'}**.")
    w("")
    w("## Ablation 1: the impact transition against bouncing")
    w("")
    w("`contact z at -4in/s` then `force z -20oz for 0.4s`, with and without "
      "`with damping for 0.10s` (eq. 24), over a grid of force gains: k_f and k_v each "
      "at " + ", ".join(f"{m:g}×" for m in mults) + " the run-time's default "
      + "; ".join(f"{k}: k_f = {v[0]:.3g}, k_v = {v[1]:.3g} 1/s" for k, v in defaults.items())
      + ". A run *bounced* if the sensed force returned to about zero after the first "
      "contact, or the decoder faulted with contact lost.")
    w("")
    w("| rates | friction | impact transition | bounced | of which under force control "
      "| other faults | worst impact peak (oz) |")
    w("|---|---|---|---|---|---|---|")
    for c in cells:
        servo, dyn = RATES[c.rates]
        w(f"| {servo:g}/{dyn:g} Hz | {'on' if c.friction else 'off'} | "
          f"{'with' if c.damping else 'without'} | {c.bounced}/{c.runs} | "
          f"{c.bounced_force}/{c.runs} | {c.faulted} | {c.peak_oz:.0f} |")
    w("")
    with_b = sum(c.bounced for c in cells if c.damping)
    without_b = sum(c.bounced for c in cells if not c.damping)
    n = sum(c.runs for c in cells if c.damping)
    verdict = ("confirms the paper: the transition reduces bouncing" if with_b < without_b
               else "does not confirm the paper here: the transition did not reduce bouncing"
               if with_b > without_b else "shows no difference")
    with_f = sum(c.bounced_force for c in cells if c.damping)
    without_f = sum(c.bounced_force for c in cells if not c.damping)
    w(f"As found: {with_b}/{n} runs bounced with the impact transition, {without_b}/{n} "
      f"without; counting only releases under force control (after the transition), "
      f"{with_f}/{n} and {without_f}/{n}. This {verdict}. A release *during* the "
      "transition is what pure damping does once the impact energy is gone: eq. 24 has "
      "no force term, so with little friction the contact spring pushes the tool back "
      "until the force is about zero, and the force law then presses again (the plots "
      "of such runs show the force decaying to ~0 N by the end of the 0.10 s).")
    w("")
    w("## Ablation 2: dynamic decoupling")
    w("")
    w("A task that moves 3 in away from home in x and y at 4 in/s, makes contact, holds "
      "−20 and −40 oz, then slides back 3 in in x and y at 2 in/s while pressing "
      "(servo default rates; friction off isolates the decoupling — with friction on, "
      "the joints' Coulomb friction alone pushes the tool off its path). "
      "The servo's Λ(q) in the command "
      "(Jᵀ Λ Ω F*_m and the force-axis damping) is replaced by a constant — its value at "
      "home, or a scalar mass and inertia (the mean of Λ(home)'s translational and "
      "rotational diagonals: "
      f"{np.diag(L_home)[:3].mean():.2f} kg, {np.diag(L_home)[3:].mean():.3f} kg m²) — "
      "while the gains and b̃ keep the true Λ. The bench swaps in a servo subclass "
      "(`ConstantLambdaServo` here); the servo itself has no such option.")
    w("")
    w("| friction | Λ in the command | motion error, free moves (mm) "
      "| across the motion (mm) | force error, holds (oz) | force error while sliding (oz) "
      "| drift while pressing (mm) | fault |")
    w("|---|---|---|---|---|---|---|---|")
    for r in dec:
        w(f"| {'on' if r.friction else 'off'} | {r.law} | {r.motion_error_mm:.2f} | "
          f"{r.cross_error_mm:.2f} | "
          f"{r.force_error_oz:.2f} | "
          f"{r.slide_force_error_oz:.2f} | {r.drift_mm:.3f} | {r.fault or ''} |")
    w("")
    for r in dec:
        base = next(b for b in dec if b.friction == r.friction)
        if r is base:
            continue
        if r.fault:
            w(f"- friction {'on' if r.friction else 'off'}, {r.law}: the run faulted "
              f"({r.fault}).")
        elif base.motion_error_mm > 0 and base.slide_force_error_oz > 0:
            w(f"- friction {'on' if r.friction else 'off'}, {r.law}: motion error "
              f"×{r.motion_error_mm / base.motion_error_mm:.2f} "
              f"(across the motion ×{r.cross_error_mm / base.cross_error_mm:.2f}), "
              f"sliding force error ×{r.slide_force_error_oz / base.slide_force_error_oz:.2f} "
              "against the full Λ(q).")
    w("")
    w("*Motion error*: the largest |x_d − x| during the free moves before contact; "
      "*across the motion*: its part orthogonal to the commanded velocity (what the "
      "coupling through an inexact Λ pushes off the path). "
      "*Force error while sliding*: the largest |F_z − F_d| during the two moves while "
      "pressing, past their first 50 ms.")
    out = DOCS / "reproduction.md"
    out.write_text("\n".join(L) + "\n", encoding="utf-8")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="friction on and no latency only, a smaller gain grid")
    args = ap.parse_args()
    t0 = time.perf_counter()
    print("experiments:", flush=True)
    rows, keep = experiments(args.quick)
    print("impact transition:", flush=True)
    cells, defaults, mults = impact_ablation(args.quick)
    print("dynamic decoupling:", flush=True)
    dec, L_home = decoupling_ablation()
    out = write_report(rows, keep, cells, defaults, mults, dec, L_home,
                       time.perf_counter() - t0, args.quick)
    print(f"wrote {out.relative_to(ROOT)} in {time.perf_counter() - t0:.0f} s")
    return 0



if __name__ == "__main__":
    sys.exit(main())
