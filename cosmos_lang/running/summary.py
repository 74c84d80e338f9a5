"""The summary of a run: the paper's figures of merit, per force step, and a rich table.

``summarize(session, result)`` reads the run's rows of the session trace and the
statements' boundaries; every figure is computed by ``runtime.metrics`` (this
module only chooses the rows and the axis). Forces are projected on the
direction of each step's desired force (the force-frame axis), so a tilted
force frame is measured along its own axis.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from runtime import metrics
from runtime.decoder import OffSetpoint
from runtime.instructions import Approach, Hold, Kind, Phase
from runtime.instructions import axis_words as _axis_words
from runtime.robots import DEFAULT_ROBOT
from runtime.rules import CONTACT_THRESHOLD_N, contact_threshold_N
from runtime.sensors import full_range_reading

if TYPE_CHECKING:
    from rich.console import RenderableType

    from cosmos_lang.running.session import ExecResult, Session


@dataclass(frozen=True)
class StepSummary:
    """One force step (one force statement with a non-zero set-point), SI."""

    line: int
    text: str
    axis: str
    """The force direction in words: ``z`` or ``(0.00, 0.34, -0.94)`` (base frame)."""
    kind: str
    """The statement: ``force``, or ``move`` (a move while pressing)."""
    ended: str
    """How the statement ended (``duration``, ``settled``, ``until``, ...)."""
    setpoint_N: float
    """Desired force along the axis (signed; pressing down on z is negative)."""
    start_N: float
    final_N: float
    rise_time_s: float | None
    """10–90 % of the actual change; None when the set-point hardly changed (no step) or
    was ramped in from an impact (a takeover, not a step)."""
    overshoot_pct: float | None
    steady_state_error_N: float
    settling_time_s: float | None
    drift_m: float | None
    """Largest distance the position-controlled axes moved during a hold (None: a move)."""
    t_start_s: float
    t_end_s: float


@dataclass(frozen=True)
class RunSummary:
    """Everything ``cosmos run`` reports at the end (and ``--summary-json`` writes)."""

    file: str
    ok: bool
    fault_kind: str | None
    fault_message: str | None
    fault_line: int | None
    force_unit: tuple[str, float]
    statements: int
    steps: tuple[StepSummary, ...]
    contact: bool
    """Whether the tool ever touched (a sensed force above the contact threshold)."""
    impact_peak_N: float
    bounces: int
    sim_s: float
    wall_s: float
    real_time_factor: float
    ticks: int
    plant: dict[str, Any] = field(default_factory=dict)
    """Robot, sensor, stiffnesses, rates, friction, seed, latency: how the run was set up."""
    robot: str = DEFAULT_ROBOT
    """The arm's name (``runtime.robots``; a descriptor's path for a user's arm)."""
    impact_peak_is_lower_bound: bool = False
    """The sensor saturated during the impact: the true peak was at least
    ``impact_peak_N`` (the reading was clipped at the sensor's range)."""
    sensor_saturation: tuple[metrics.Interval, ...] = ()
    """When the force reading sat at the sensor's full range (start, end, duration, s)."""
    sensor_saturation_allowance_s: float | None = None
    """How long at a stretch the run allows it before a fault
    (``SimConfig.sensor_saturation_window_s``)."""
    fault_cause_line: int | None = None
    """The statement that caused the fault, when it is not the running one (the
    contact whose impact it followed)."""
    fault_cause_text: str | None = None
    warnings: tuple[str, ...] = ()
    """What the run handled without stopping (a rejected sensor reading), and every
    statement that ended off its set-point (``off_setpoint``), in words."""
    off_setpoint: tuple[OffSetpoint, ...] = ()
    """Each force/free/torque statement that ended (duration, settled, timeout) with a
    force-controlled axis off its set-point beyond the settle tolerance (the decoder's
    ``Outcome.off_setpoint``: line, text, axis, got, want, tolerance, unit, ended; SI)."""

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["force_unit"] = {"name": self.force_unit[0], "N": self.force_unit[1]}
        d["real_time_factor"] = _finite(self.real_time_factor)
        return d


STEP_MIN_FRACTION = 0.1
"""A set-point change smaller than this fraction is no step: no rise time, no overshoot."""
IMPACT_WINDOW_S = 0.15
"""The impact peak is the largest force along the approach within this long of the first
contact, when no impact transition (a contact `with damping`) follows it; after one, the
transition's own peak along the contact (``StatementResult.peak_force_N``, the number its
statement line prints)."""


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


def force_axis(F_d: np.ndarray) -> np.ndarray:
    """The unit direction a force is measured along: F_d's direction, signed so that
    its largest component is positive — a base axis (``force z -20oz`` reads -20 oz
    along z), or a tilted frame's own axis (``(0.00, -0.34, 0.94)``, -30 oz)."""
    f = np.asarray(F_d, dtype=float)[:3]
    n = float(np.linalg.norm(f))
    if n < 1e-12:
        return np.array([0.0, 0.0, 1.0])
    u = f / n
    u[np.abs(u) < 1e-12] = 0.0
    return u if u[int(np.argmax(np.abs(u)))] > 0 else -u


def axis_words(u: np.ndarray) -> str:
    """``z``, ``-x`` or ``(0.00, 0.34, -0.94)`` for a unit 3-vector (base frame), in the
    table's ASCII (``runtime.instructions.axis_words``)."""
    return _axis_words(u, minus="-", zero_below=5e-3)


def plant_parameters(session: Session) -> dict[str, Any]:
    """The run's set-up as plain numbers (for the JSON summary and the table's caption)."""
    sim = session.simulation
    cfg = getattr(sim, "config", None)
    pc = getattr(cfg, "plant", None)
    plant = getattr(sim, "plant", None)
    spec = sim.boundary.sensor
    report = getattr(sim, "report", None)  # a real arm's driver (runtime.hardware)
    arm = session.robot
    out: dict[str, Any] = {
        "robot": arm.name,
        "robot_title": arm.title,
        "joints": arm.n_joints,
        "sensor": getattr(getattr(pc, "sensor", None), "value", None),
        "k_sensor_N_m": getattr(spec, "k_sensor_N_m", None),
        "k_env_N_m": getattr(pc, "k_env_N_m", None),
        "k_effective_N_m": getattr(plant, "k_effective_N_m", None),
        "sensor_resolution_N": getattr(spec, "resolution_N", None),
        "sensor_range_N": getattr(spec, "range_N", None),
        "servo_rate_hz": getattr(cfg, "servo_rate_hz", None),
        "dynamics_rate_hz": getattr(cfg, "dynamics_rate_hz", None),
        "physics_timestep_s": getattr(pc, "timestep_s", None),
        "latency_periods": getattr(cfg, "latency_periods", None),
        "friction": getattr(pc, "friction", None),
        "noise_N": getattr(pc, "noise_N", None),
        "deadband_fraction": getattr(pc, "deadband_fraction", None),
        "torque_loop_gain": getattr(pc, "torque_loop_gain", None),
        "seed": getattr(pc, "seed", None),
    }
    if report is not None:  # no simulator: its knobs mean nothing; the contact declared
        for key in ("physics_timestep_s", "friction", "noise_N", "deadband_fraction",
                    "torque_loop_gain", "seed"):
            out[key] = None
        out["k_env_N_m"] = float(sim.contact.k_env_N_m)
        out["k_effective_N_m"] = float(sim.contact.k_effective_N_m)
        out["contact_model"] = sim.contact.source
        out["driver"] = report()
    if pc is not None and scene_words(pc):  # the default scene and tool are left out
        out.update(scene=pc.scene, scene_params=dict(pc.scene_params), tool=pc.tool,
                   friction_noslip=pc.friction_noslip)
    return {k: (float(v) if isinstance(v, np.floating) else v) for k, v in out.items()}


def scene_words(plant: Any) -> str:
    """``scene hole (dx 2 mm), tool peg, static friction``: what the tool touches and
    with what, for a ``PlantConfig`` (or the summary's plant parameters) other than the
    default (the table, the round tip, no static friction); empty for those."""
    get = plant.get if isinstance(plant, dict) else lambda k, d=None: getattr(plant, k, d)
    from runtime import scenes
    from runtime.sensors import DEFAULT_TOOL

    name, params = get("scene", scenes.DEFAULT_SCENE), dict(get("scene_params", ()) or {})
    tool, noslip = get("tool", DEFAULT_TOOL), bool(get("friction_noslip", False))
    parts = []
    if name != scenes.DEFAULT_SCENE or params:
        kind = scenes.BUILTIN.get(name)
        units = {q.name: q for q in kind.parameters} if kind else {}
        given = ", ".join(f"{k} {v / units[k].si_per_unit:g} {units[k].unit}" if k in units
                          else f"{k} {v:g}" for k, v in params.items())
        parts.append(f"scene {name}" + (f" ({given})" if given else ""))
    if tool != DEFAULT_TOOL:
        parts.append(f"tool {tool}")
    if noslip:
        parts.append("static friction")
    return ", ".join(parts)


def summarize(session: Session, result: ExecResult) -> RunSummary:
    """The figures of one ``execute`` (its rows of the session trace)."""
    trace = session.trace
    rows = trace.array(result.trace_start)[: result.trace_end - result.trace_start]
    col = {name: rows[:, j] for j, name in enumerate(trace.names)}
    t = col["t"]
    F = np.stack([col["fx"], col["fy"], col["fz"]], axis=1) if len(t) else np.zeros((0, 3))
    Fd = np.stack([col["fx_d"], col["fy_d"], col["fz_d"]], axis=1) if len(t) else np.zeros((0, 3))
    X = np.stack([col["x"], col["y"], col["z"]], axis=1) if len(t) else np.zeros((0, 3))
    phase = col["phase"]

    steps: list[StepSummary] = []
    for st in result.statements:
        if st.index >= len(result.instructions) or st.ended in ("fault", "interrupted"):
            continue
        instr = result.instructions[st.index]
        fd = np.asarray(instr.force_desired[:3])
        if instr.phase is not Phase.FORCE or float(np.linalg.norm(fd)) < 1e-9:
            continue
        sel = (t >= st.start_s - 1e-9) & (t < st.end_s - 1e-9)
        if int(sel.sum()) < 4:
            continue
        u = force_axis(fd)
        f_u = F[sel] @ u
        fd_u = Fd[sel] @ u
        # The takeover ramp after an impact changes F_d every tick: the step is the
        # part at the final set-point.
        setpoint = float(fd @ u)
        at = np.flatnonzero(np.abs(fd_u - setpoint) < 1e-9)
        if at.size < 4:
            continue
        k0 = int(at[0])
        ts, fs = t[sel][k0:], f_u[k0:]
        m = metrics.step_metrics(ts, fs, setpoint)
        # A takeover after an impact (k0 > 0: F_d was ramped) is no step from a set-point:
        # its rise and overshoot would be those of the ramp's small remainder.
        is_step = k0 == 0 and (
            abs(setpoint - m.start_N) >= max(STEP_MIN_FRACTION * abs(setpoint), 0.2))
        drift: float | None = None
        if isinstance(instr.motion, Hold):
            Om = instr.spec.Omega[:3, :3]
            dx = (X[sel][k0:] - X[sel][k0]) @ Om.T
            drift = float(np.max(np.linalg.norm(dx, axis=1))) if len(dx) else 0.0
        steps.append(StepSummary(
            line=st.source.line, text=st.source.text.strip(), axis=axis_words(u),
            setpoint_N=setpoint, start_N=m.start_N, final_N=m.final_N,
            kind=instr.kind.value, ended=st.ended,
            rise_time_s=m.rise_time_s if is_step else None,
            overshoot_pct=m.overshoot_pct if is_step else None,
            steady_state_error_N=m.steady_state_error_N,
            settling_time_s=m.settling_time_s if is_step else None, drift_m=drift,
            t_start_s=m.t_start_s, t_end_s=m.t_end_s,
        ))

    # Impact: from the first contact the decoder detected (else the first force above
    # the threshold), along that approach's direction.
    u_imp = np.array([0.0, 0.0, -1.0])
    t_contact: float | None = None
    impact_st: Any = None
    threshold_N = CONTACT_THRESHOLD_N
    # The first guarded statement (a contact's approach, or `… until contact`).
    for i_st, st in enumerate(result.statements):
        if st.index >= len(result.instructions):
            continue
        instr = result.instructions[st.index]
        guard = instr.termination.contact
        if guard is None and st.kind is not Kind.APPROACH:
            continue
        if isinstance(instr.motion, Approach):
            v = np.asarray(instr.motion.velocity_m_s, dtype=float)
            if np.linalg.norm(v) > 0:
                u_imp = v / np.linalg.norm(v)
        elif guard is not None:
            u_imp = np.asarray(guard.direction, dtype=float)
        if guard is not None:
            threshold_N = guard.threshold_N
        if st.ended == "contact":
            t_contact = st.end_s
            nxt = result.statements[i_st + 1] if i_st + 1 < len(result.statements) else None
            if nxt is not None and nxt.kind is Kind.IMPACT:
                impact_st = nxt
        break
    if t_contact is None:
        # An unguarded touch: the payload past the sensor reads m·a while the arm
        # accelerates (the wrist's 1.36 kg), which is no contact; the decoder's floor.
        threshold_N = contact_threshold_N(
            threshold_N, float(session.simulation.boundary.sensor.mass_past_kg))
    f_imp = F @ u_imp if len(t) else np.zeros(0)
    # the impact begins a tick or two before the decoder detects it
    after = t >= t_contact - 0.02 if t_contact is not None else np.ones(len(t), bool)
    touched = t_contact is not None or bool(
        len(t) and np.max(np.linalg.norm(F, axis=1)) > threshold_N)
    peak, n_bounce = 0.0, 0
    sim = session.simulation
    sensor = sim.boundary.sensor
    sat = metrics.saturation_intervals(
        t, F, metrics.saturation_level_N(sensor.range_N, sensor.resolution_N),
        period_s=float(sim.servo_period_s))
    lower_bound = False
    if len(t) and after.any():
        # The impact transition's own peak (the decoder's, along the contact: the number
        # its statement line prints), else (an undamped contact) the trace's.
        peak = (float(impact_st.peak_force_N) if impact_st is not None else
                metrics.impact_peak_N(t[after], f_imp[after], threshold_N=threshold_N,
                                      window_s=IMPACT_WINDOW_S))
        n_bounce = metrics.bounces(f_imp[after], phase[after], contact_N=threshold_N)
        i0 = metrics.first_contact_index(f_imp[after], threshold_N)
        if i0 is not None:  # clipped within the peak's window: the peak is a lower bound
            t0 = float(t[after][i0])
            lower_bound = any(iv.start_s <= t0 + IMPACT_WINDOW_S and iv.end_s > t0
                              for iv in sat)

    off = tuple(o for st in result.statements if st.outcome is not None
                for o in st.outcome.off_setpoint)
    f = result.fault
    return RunSummary(
        file=(result.program.file if result.program is not None else session.file),
        ok=result.ok,
        fault_kind=f.kind if f else None,
        fault_message=f.message if f else None,
        fault_line=(f.source.line if f and f.source is not None else None),
        force_unit=session.force_unit,
        statements=len(result.statements),
        steps=tuple(steps),
        contact=touched,
        impact_peak_N=float(peak),
        bounces=int(n_bounce),
        sim_s=result.sim_s,
        wall_s=result.wall_s,
        real_time_factor=result.real_time_factor,
        ticks=result.trace_end - result.trace_start,
        plant=plant_parameters(session),
        impact_peak_is_lower_bound=lower_bound,
        sensor_saturation=tuple(sat),
        sensor_saturation_allowance_s=getattr(
            getattr(sim, "config", None), "sensor_saturation_window_s", None),
        fault_cause_line=(f.cause.line if f is not None and f.cause_differs
                          and f.cause is not None else None),
        fault_cause_text=(f.cause.text.strip() if f is not None and f.cause_differs
                          and f.cause is not None else None),
        warnings=tuple(n for n in result.notes if "warning:" in n)
        + tuple(off_setpoint_words(o, session.force_unit) for o in off),
        off_setpoint=off,
        robot=session.robot.name,
    )


# --- rendering -------------------------------------------------------------------------


def _ms(v: float | None) -> str:
    return "—" if v is None else f"{v * 1e3:.1f}"


def force_text(v_N: float, unit: tuple[str, float], digits: int = 2) -> str:
    """``-20.00 oz (-5.560 N)``, or just N when the script's unit is N."""
    name, size = unit
    if name == "N" or size == 1.0:
        return f"{v_N:.{digits + 1}f} N"
    return f"{v_N / size:.{digits}f} {name} ({v_N:.{digits + 1}f} N)"


def off_setpoint_words(o: OffSetpoint, unit: tuple[str, float]) -> str:
    """``warning: line 5 (force z -3N for 0.3s) ended (duration) with z at -3.33 N,
    wanted -3.00 N (off by 0.33 N, tolerance 0.25 N)`` (forces in the script's unit)."""
    def f(v: float) -> str:
        return f"{v:.4g} {o.unit}" if o.unit != "N" else force_text(v, unit)

    return (f"warning: line {o.line} ({o.text}) ended ({o.ended}) with {o.axis} at "
            f"{f(o.got)}, wanted {f(o.want)} (off by {f(abs(o.got - o.want))}, tolerance "
            f"{f(o.tolerance)}): not at its set-point")


def render_table(s: RunSummary) -> RenderableType:
    """The summary as rich renderables: the per-step table and the run's figures."""
    from rich.console import Group
    from rich.table import Table
    from rich.text import Text

    unit = s.force_unit[0]
    table = Table(
        title="force steps", title_justify="left", show_edge=False, pad_edge=False,
        caption="rise: 10–90 % of the change; over: overshoot; error: steady-state "
                "mean |F − F_d|; drift: position axes during a hold; —: no step (the "
                "set-point hardly changed, or was ramped in after an impact)",
        caption_justify="left",
    )
    table.add_column("line", justify="right")
    table.add_column("statement", no_wrap=True, max_width=26, overflow="ellipsis")
    table.add_column("axis", no_wrap=True)
    table.add_column(f"set {unit}", justify="right")
    table.add_column("set N", justify="right")
    table.add_column("rise ms", justify="right")
    table.add_column("over %", justify="right")
    table.add_column(f"error {unit}", justify="right")
    table.add_column("error N", justify="right")
    table.add_column("drift mm", justify="right")
    size = s.force_unit[1]
    for st in s.steps:
        table.add_row(
            str(st.line), st.text, st.axis, f"{st.setpoint_N / size:.2f}",
            f"{st.setpoint_N:.3f}", _ms(st.rise_time_s),
            "—" if st.overshoot_pct is None else f"{st.overshoot_pct:.1f}",
            f"{st.steady_state_error_N / size:.3f}", f"{st.steady_state_error_N:.4f}",
            "—" if st.drift_m is None else f"{st.drift_m * 1e3:.3f}",
        )
    facts = Text()
    ge = "≥ " if s.impact_peak_is_lower_bound else ""
    facts.append(f"impact peak {ge}{force_text(s.impact_peak_N, s.force_unit)}"
                 + (" (clipped: the sensor saturated)" if ge else "") + ", ")
    facts.append(f"bounces {s.bounces}, ")
    facts.append(f"contact {'yes' if s.contact else 'no'}\n")
    if s.sensor_saturation:
        facts.append(saturation_words(s) + "\n", style="yellow")
    for o in s.off_setpoint:
        facts.append(off_setpoint_words(o, s.force_unit) + "\n", style="yellow")
    if s.fault_cause_line is not None:
        facts.append(f"fault at line {s.fault_line}, caused by the contact of line "
                     f"{s.fault_cause_line}: {s.fault_cause_text}\n", style="red")
    facts.append(
        f"{s.sim_s:.3f} s {'on the robot' if s.plant.get('driver') else 'simulated'} in "
        f"{s.wall_s:.2f} s wall "
        f"(real-time factor {s.real_time_factor:.1f}), {s.ticks} servo ticks\n"
    )
    if s.plant.get("robot") is not None:
        facts.append(_robot_words(s.plant) + "\n", style="dim")
    if s.plant.get("driver") is not None:
        facts.append(driver_words(s.plant) + "\n", style="dim")
    facts.append(_setup_line(s.plant), style="dim")
    parts: list[Any] = [table] if s.steps else [Text("no force steps", style="dim")]
    parts.append(facts)
    return Group(*parts)


def _robot_words(p: dict[str, Any]) -> str:
    """``robot puma560 (PUMA 560, 6 joints)``: the table's line above the set-up (not in
    the golden text)."""
    return f"robot {p['robot']} ({p.get('robot_title')}, {p.get('joints')} joints)"


def driver_words(p: dict[str, Any]) -> str:
    """A real arm's run: the robot's cycles, compute per tick, the force's source (the
    sensor's rate, age at use and datagrams dropped, or the robot's estimate)."""
    d = p["driver"]
    c = d.get("compute_us") or {}
    line = (f"driver {d['robot']}: {d['ticks']} cycles, {d['missed_cycles']} missed "
            f"({d.get('missed_at_start', 0)} at the start; max period "
            f"{d['max_period_ms']:.2f} ms), compute per tick p50 "
            f"{c.get('p50', math.nan):.0f} µs p99.9 {c.get('p99.9', math.nan):.0f} µs max "
            f"{c.get('max', math.nan):.0f} µs, torque clipped on {d['clipped_ticks']} ticks, "
            f"rate-limited on {d.get('rate_limited_ticks', 0)}, "
            f"real-time priority {'yes' if d['realtime_priority'] else 'no'}; contact "
            f"model {p.get('contact_model')}")
    sensor = d.get("sensor")
    if sensor is None:
        return line + "\nforce: the robot's own estimate (O_F_ext_hat_K), not a sensor's"
    age = sensor.get("age_ms") or {}
    return line + (
        f"\nforce: {d['force_source']} at {sensor['rate_hz']:.0f} Hz, sample age at use p50 "
        f"{age.get('p50', math.nan):.2f} ms max {age.get('max', math.nan):.2f} ms; "
        f"{sensor['dropped']} datagrams dropped ({sensor['foreign']} from another address, "
        f"{sensor['out_of_sequence']} out of sequence, {sensor['malformed']} malformed), "
        f"{sensor['lost']} lost")


def saturation_words(s: RunSummary, most: int = 3) -> str:
    """``sensor at its full range for 18.0 ms: t = 0.512–0.530 s (allowed 30 ms at a
    stretch)``."""
    ivs = s.sensor_saturation
    total = sum(iv.duration_s for iv in ivs)
    when = ", ".join(f"{iv.start_s:.3f}–{iv.end_s:.3f} s" for iv in ivs[:most])
    if len(ivs) > most:
        when += f" and {len(ivs) - most} more"
    rng, res = s.plant.get("sensor_range_N"), s.plant.get("sensor_resolution_N")
    if rng and res:  # what it reads there: the figure a clipped impact peak gives too
        rng = full_range_reading(rng, res)
    at = f", {force_text(rng, s.force_unit)}," if rng else ""
    allow = ("" if s.sensor_saturation_allowance_s is None else
             f" (allowed {s.sensor_saturation_allowance_s * 1e3:.0f} ms at a stretch)")
    return f"sensor at its full range{at} for {total * 1e3:.1f} ms: t = {when}{allow}"


def _setup_line(p: dict[str, Any]) -> str:
    def g(key: str, fmt: str = "{:g}") -> str:
        v = p.get(key)
        return "?" if v is None else fmt.format(v)

    if p.get("driver") is not None:  # a real arm: the contact's springs are declared
        return (f"sensor {p.get('sensor')}, k_s {g('k_sensor_N_m', '{:.3g}')} N/m, k_env "
                f"{g('k_env_N_m', '{:.3g}')} N/m (the contact model's), servo "
                f"{g('servo_rate_hz')} Hz, dynamics {g('dynamics_rate_hz')} Hz")
    scene = scene_words(p)
    return (
        (f"{scene}, " if scene else "") +
        f"sensor {p.get('sensor')}, k_s {g('k_sensor_N_m', '{:.3g}')} N/m, "
        f"k_env {g('k_env_N_m', '{:.3g}')} N/m, servo {g('servo_rate_hz')} Hz, "
        f"dynamics {g('dynamics_rate_hz')} Hz, latency {g('latency_periods')}, "
        f"friction {'on' if p.get('friction') else 'off'}, seed {g('seed')}"
    )


def golden_text(s: RunSummary) -> str:
    """A stable, rounded text form of the summary for golden tests (no wall times).

    Forces to 0.5 % of the set-point's unit, times to 1 ms: enough to catch a
    regression, coarse enough not to flip on the last bit of a float.
    """
    size = s.force_unit[1]
    unit = s.force_unit[0]
    out = [
        f"file {s.file}",
        f"ok {s.ok}" + (f" fault {s.fault_kind} line {s.fault_line}" if not s.ok else "")
        + (f" cause line {s.fault_cause_line}" if s.fault_cause_line is not None else ""),
        f"statements {s.statements}",
        f"contact {s.contact}",
        f"bounces {s.bounces}",
        f"impact_peak {'>= ' if s.impact_peak_is_lower_bound else ''}"
        f"{_round_to(s.impact_peak_N / size, 1.0)} {unit}",
        f"simulated {s.sim_s:.2f} s",
        _setup_line(s.plant),
    ]
    if s.sensor_saturation:
        out.append(f"sensor_saturated {len(s.sensor_saturation)} interval(s), "
                   f"{_round_to(sum(i.duration_s for i in s.sensor_saturation) * 1e3, 2.0)} ms")
    for o in s.off_setpoint:
        out.append(f"off_setpoint line {o.line} axis {o.axis} ended {o.ended}")
    for st in s.steps:
        rise = "none" if st.rise_time_s is None else f"{_round_to(st.rise_time_s * 1e3, 1.0)} ms"
        out.append(
            f"{st.kind} line {st.line} axis {st.axis} set {st.setpoint_N / size:.2f} {unit} "
            f"final {_round_to(st.final_N / size, 0.5)} {unit} rise {rise} "
            f"error<{_ceil_to(st.steady_state_error_N / size, 0.5)} {unit}"
        )
    return "\n".join(out) + "\n"


def _round_to(v: float, q: float) -> str:
    r = round(v / q) * q
    return f"{r:.1f}" if q < 1 else f"{r:.0f}"


def _ceil_to(v: float, q: float) -> str:
    return f"{math.ceil(v / q + 1e-12) * q:.1f}"
