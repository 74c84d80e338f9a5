"""Tasks beyond the flat table (issue 16): the Targets, measured against the scenes' ground
truth on every built-in arm, printed as one table; the full run regenerates docs/tasks.md
(the table, one plot per task, what each scene and tool models and leaves out).

    python bench/tasks.py             # 40 insertions per arm, 2 workers under nice; docs
    python bench/tasks.py --quick     # a smoke test: 3 insertions per arm, no docs
    python bench/tasks.py --quick --docs --arms puma560

Each run goes through ``Session`` as ``cosmos run`` does (the example's own text, its
scene's parameters given as ``--scene-param`` would give them). Ground truth comes from
the plant at every servo tick (``Plant.tool_pose``, ``Plant.contact_force``: exact, no
sensor) and the scene (``Scene.surface_normal``, ``Scene.holes``), never from the trace
the controller wrote. The runs of one task go to a pool of worker processes (each under
``nice``); each returns its figures and a thinned series for the plot.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # this checkout's runtime, not an installed one
os.environ.setdefault("MPLBACKEND", "Agg")

EXAMPLES = ROOT / "examples"
DOC = ROOT / "docs" / "tasks.md"
OZ_N = 0.27801385

# --- the targets (issue 16) ------------------------------------------------------------
INSERT_RUNS = 40
INSERT_DISC_M = 0.003
INSERT_SEED = 16
INSERT_DEPTH_M = 0.015
INSERT_SUCCESS = 0.95
INSERT_PEAK_RATIO = 2.0
INSERT_MEDIAN_S = 3.0
CONTOUR_SETPOINT_N = 10.0
CONTOUR_RMS_FRACTION = 0.10
CONTOUR_NORMAL_DEG = 3.0
CONTOUR_ARC_DEG = 90.0
SLOPE_SETPOINT_N = 10.0
SLOPE_BOUND_N = max(0.05 * SLOPE_SETPOINT_N, 1.0 * OZ_N)
"""The table's bound: tests/test_examples.py's for a force step, max(5 %, 1 oz)."""
ALIGN_FLAT_DEG = 0.5
ALIGN_TIME_S = 1.0
ALIGN_MOMENT_NM = 0.01
COST_RATIO = 1.2

Job = tuple[str, str, str, tuple[tuple[str, str], ...], dict[str, Any]]
"""(what, example file name, arm, scene parameters as the language writes them, options)."""


# --- one run, in a worker ---------------------------------------------------------------


def _nice() -> None:
    os.nice(10)


@dataclass
class Run:
    """One run's record: the statements and the plant's truth at every servo tick."""

    fault: str | None
    statements: list[tuple[str, str, float, float]]
    """(statement text, kind, start s, end s)."""
    t: np.ndarray
    tip: np.ndarray
    """True tool tip (n, 3), base frame."""
    axis: np.ndarray
    """The tool's z axis (n, 3): out of the tool, toward the tip."""
    wrench: np.ndarray
    """True contact wrench (n, 6) the tool exerts, torques about the tip."""
    zf: np.ndarray | None
    """The force frame's z the controller ran (n, 3), when it followed the task."""
    origin: np.ndarray
    tip_radius_m: float
    cpu_s: float
    sim_s: float
    search_force_N: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def simulate(example: str, robot: str, params: tuple[tuple[str, str], ...],
             options: dict[str, Any]) -> tuple[Run, Any]:
    """Run an example (or a text given as ``options['text']``) as ``cosmos run`` would;
    the record and the plant's scene."""
    from cosmos_lang.language.compiler import Compiler
    from cosmos_lang.running.session import Session, SessionOptions
    from runtime.instructions import Kind

    path = str(EXAMPLES / example)
    text = options.get("text") or Path(path).read_text(encoding="utf-8")
    scene = options.get("scene")
    compiler = Compiler(path, robot=robot, scene=scene, scene_params=params)
    compiler.compile(text)
    program = compiler.program()
    session = Session(SessionOptions(max_time_s=60.0, robot=robot, scene=scene,
                                     scene_params=params), file=path)
    t, tip, axis, wrench = [], [], [], []

    def on_tick(sim: Any) -> None:
        x, R = sim.plant.tool_pose()
        t.append(sim.t_s)
        tip.append(x)
        axis.append(R[:, 2])
        wrench.append(sim.plant.contact_force())

    c0 = time.process_time()
    result = session.execute(program, handle_sigint=False, on_tick=on_tick)
    cpu = time.process_time() - c0
    plant = session.simulation.plant
    tr = session.trace
    zf = None
    if "zf_x" in tr.names:
        zf = np.column_stack([tr["zf_x"], tr["zf_y"], tr["zf_z"]])[-len(t):]
    search = [abs(i.force_desired[2]) for i in program.instructions if i.kind is Kind.SEARCH]
    run = Run(
        fault=None if result.fault is None else result.fault.kind,
        statements=[(s.source.text.strip(), s.kind.name, s.start_s, s.end_s)
                    for s in result.statements],
        t=np.asarray(t), tip=np.asarray(tip), axis=np.asarray(axis),
        wrench=np.asarray(wrench), zf=zf, origin=np.asarray(plant.scene_origin_m),
        tip_radius_m=float(plant.sensor.tool.tip_radius_m), cpu_s=cpu,
        sim_s=result.sim_s, search_force_N=search[0] if search else None)
    return run, plant.scene


def _statement(run: Run, starts: str, nth: int = 0) -> tuple[float, float]:
    hits = [(a, b) for text, _, a, b in run.statements if text.startswith(starts)]
    if len(hits) <= nth:
        raise LookupError(starts)
    return hits[nth]


def _thin(*cols: np.ndarray, n: int = 400) -> list[list[float]]:
    k = max(1, len(cols[0]) // n)
    return [np.asarray(c)[::k].tolist() for c in cols]


def insertion(job: Job) -> dict[str, Any]:
    """One insertion at one offset: reached 15 mm deep, fault, peak force after contact,
    time from first contact to depth (the hole's ground truth)."""
    _, example, robot, params, _ = job
    run, scene = simulate(example, robot, params, {})
    hole = scene.holes[0]
    top = run.origin + np.asarray(hole.top_centre_m)
    depth = top[2] - run.tip[:, 2]
    t_contact = next(b for _, kind, _, b in run.statements if kind == "APPROACH")
    deep = np.nonzero(depth >= INSERT_DEPTH_M)[0]
    end = int(deep[0]) if len(deep) else len(run.t)
    after = run.t >= t_contact
    sel = after.copy()
    sel[end:] = False
    force = np.linalg.norm(run.wrench[:, :3], axis=1)
    peak = float(force[sel].max()) if sel.any() else 0.0
    axial = float(np.max(-run.wrench[sel, 2])) if sel.any() else 0.0
    dx, dy = (float(v.removesuffix("mm")) for _, v in params)
    return {"robot": robot, "offset_mm": math.hypot(dx, dy), "fault": run.fault,
            "reached": bool(len(deep)), "max_depth_mm": float(depth.max()) * 1e3,
            "to_depth_s": float(run.t[deep[0]] - t_contact) if len(deep) else None,
            "peak_N": peak, "peak_axial_N": axial, "search_N": run.search_force_N,
            "series": _thin(run.t - t_contact, depth * 1e3)}


def contour(job: Job) -> dict[str, Any]:
    """90° around the cylinder: the normal force's RMS error, contact kept, the estimated
    normal against the true one at the contact (the tip sphere's centre's nearest surface
    point, whose normal a round tip's contact has), the arc travelled."""
    _, example, robot, params, _ = job
    run, scene = simulate(example, robot, params, {})
    t0, t1 = _statement(run, "move x")
    sel = (run.t >= t0) & (run.t < t1)
    centre = run.tip - run.tip_radius_m * run.axis
    rel = centre[sel] - run.origin
    n_true = np.array([scene.surface_normal(tuple(p)) for p in rel])
    fn = -np.einsum("ij,ij->i", run.wrench[sel, :3], n_true)
    radius = scene.value("radius")
    arc = np.degrees(np.arctan2(rel[:, 0], rel[:, 2] + radius))
    err = fn - CONTOUR_SETPOINT_N
    out: dict[str, Any] = {
        "robot": robot, "fault": run.fault,
        "rms_fraction": float(np.sqrt(np.mean(err**2))) / CONTOUR_SETPOINT_N,
        "lost_ticks": int(np.sum(fn <= 0.0)), "arc_deg": float(arc[-1] - arc[0]),
        "speed_m_s": float(np.sum(np.linalg.norm(np.diff(centre[sel], axis=0), axis=1)))
        / max(t1 - t0, 1e-9)}
    if run.zf is not None:
        ang = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", run.zf[sel], n_true),
                                           -1.0, 1.0)))
        out["normal_median_deg"] = float(np.median(ang))
        out["normal_max_deg"] = float(np.max(ang))
        out["series"] = _thin(arc, fn, ang)
    return out


def slope(job: Job) -> dict[str, Any]:
    """Press and slide on the slope: the steady normal-force error of the last hold (its
    last 0.25 s) and the RMS while sliding, against the slope's true normal."""
    _, example, robot, params, options = job
    run, scene = simulate(example, robot, params, options)
    n = np.asarray(scene.surface_normal((0.0, 0.0, 0.0)))
    fn = -run.wrench[:, :3] @ n
    _, h1 = _statement(run, "force z", 1)
    hold = (run.t >= h1 - 0.25) & (run.t < h1)
    m0, m1 = _statement(run, "move x")
    slide = (run.t >= m0 + 0.2) & (run.t < m1)
    return {"robot": robot, "frame": options.get("frame", "normal"),
            "scene": options.get("scene") or "slope", "fault": run.fault,
            "steady_N": abs(float(np.mean(fn[hold])) - SLOPE_SETPOINT_N),
            "slide_rms_N": float(np.sqrt(np.mean((fn[slide] - SLOPE_SETPOINT_N) ** 2))),
            "series": _thin(run.t - m0, fn)}


def align(job: Job) -> dict[str, Any]:
    """The face on the 5° slope: from the first torque statement, the time until the
    face lies within 0.5° of the surface for good; the final tilt and the contact's
    moments about the tangent axes (the last 0.1 s of the hold)."""
    _, example, robot, params, _ = job
    run, scene = simulate(example, robot, params, {})
    n = np.asarray(scene.surface_normal((0.0, 0.0, 0.0)))
    tilt = np.degrees(np.arccos(np.clip(-run.axis @ n, -1.0, 1.0)))
    t0, _ = _statement(run, "torque")
    _, h1 = _statement(run, "force z", 1)
    sel = (run.t >= t0) & (run.t < h1)
    over = np.nonzero(sel & (tilt > ALIGN_FLAT_DEG))[0]
    last_over = int(over[-1]) if len(over) else int(np.argmax(sel)) - 1
    flat_s = (float(run.t[last_over + 1] - t0)
              if last_over + 1 < len(run.t) and run.t[last_over + 1] < h1 else None)
    end = (run.t >= h1 - 0.1) & (run.t < h1)
    M = run.wrench[end, 3:].mean(axis=0)
    M_t = M - (M @ n) * n
    return {"robot": robot, "fault": run.fault, "flat_s": flat_s,
            "final_tilt_deg": float(tilt[end].mean()),
            "moment_Nm": float(np.linalg.norm(M_t)),
            "series": _thin(run.t - t0, tilt)}


def cost(job: Job) -> dict[str, Any]:
    """The CPU time per simulated second of one run (its scene, or the table)."""
    _, example, robot, params, options = job
    run, _ = simulate(example, robot, params, options)
    return {"robot": robot, "example": example, "scene": options.get("scene") or "own",
            "cpu_per_sim": run.cpu_s / max(run.sim_s, 1e-9)}


# --- the table ------------------------------------------------------------------------


@dataclass
class Row:
    task: str
    arm: str
    measured: str
    target: str
    met: bool
    why: str = ""


def _pool_map(fn: Callable[[Job], dict[str, Any]], jobs: Sequence[Job],
              workers: int) -> list[dict[str, Any]]:
    if workers <= 1:
        return [fn(j) for j in jobs]
    with ProcessPoolExecutor(workers, initializer=_nice) as pool:
        return list(pool.map(fn, jobs))


def offsets(n: int, seed: int = INSERT_SEED) -> list[tuple[float, float]]:
    """n hole offsets (m) drawn uniformly in the 3 mm disc (seeded)."""
    rng = np.random.default_rng(seed)
    r = INSERT_DISC_M * np.sqrt(rng.uniform(size=n))
    a = rng.uniform(0.0, 2.0 * math.pi, size=n)
    return [(float(ri * math.cos(ai)), float(ri * math.sin(ai)))
            for ri, ai in zip(r, a, strict=True)]


def insertion_rows(res: list[dict[str, Any]], arms: Sequence[str]) -> list[Row]:
    rows = []
    for arm in arms:
        rs = [r for r in res if r["robot"] == arm]
        ok = [r for r in rs if r["reached"] and r["fault"] is None]
        frac = len(ok) / len(rs)
        faults: dict[str, int] = {}
        for r in rs:
            if r["fault"] is not None:
                faults[r["fault"]] = faults.get(r["fault"], 0) + 1
        search = rs[0]["search_N"] or 1.0
        ratios = [r["peak_N"] / search for r in ok]
        within = sum(1 for q in ratios if q <= INSERT_PEAK_RATIO)
        times = [r["to_depth_s"] for r in ok]
        med = statistics.median(times) if times else math.nan
        peak_med = statistics.median(ratios) if ratios else math.nan
        fault_words = ", ".join(f"{k} {v}" for k, v in sorted(faults.items())) or "none"
        why = []
        if frac < INSERT_SUCCESS:
            why.append(f"{len(rs) - len(ok)} of {len(rs)} missed (faults: {fault_words})")
        if within < len(ok):
            why.append(f"peak/search force median {peak_med:.1f}, max {max(ratios):.1f}: the "
                       "peg's rim strikes the bore's walls (0.1 mm clearance, 5-8 contacts "
                       "of 1e6 N/m each) while x, y hold their position")
        if not med <= INSERT_MEDIAN_S:
            why.append(f"median {med:.2f} s")
        rows.append(Row(
            "insertion", arm,
            f"{100 * frac:.0f} % of {len(rs)} to 15 mm (faults: {fault_words}); peak ≤ "
            f"{INSERT_PEAK_RATIO:g}× the {search:g} N search force in {within} of {len(ok)} "
            f"(median {peak_med:.1f}×); median contact→depth {med:.2f} s",
            f"≥ {100 * INSERT_SUCCESS:.0f} %, no fault, peak ≤ 2×, median ≤ 3 s",
            frac >= INSERT_SUCCESS and within == len(ok) and med <= INSERT_MEDIAN_S,
            "; ".join(why)))
    return rows


def contour_rows(res: list[dict[str, Any]]) -> list[Row]:
    rows = []
    for r in res:
        med = r.get("normal_median_deg", math.nan)
        met = (r["fault"] is None and r["rms_fraction"] <= CONTOUR_RMS_FRACTION
               and r["lost_ticks"] == 0 and med <= CONTOUR_NORMAL_DEG
               and r["arc_deg"] >= CONTOUR_ARC_DEG - 1.0)
        why = [] if r["fault"] is None else [f"fault {r['fault']}"]
        if r["arc_deg"] < CONTOUR_ARC_DEG - 1.0:
            why.append(f"{r['arc_deg']:.0f}° of the arc")
        if not med <= CONTOUR_NORMAL_DEG:
            why.append(f"normal {med:.1f}° off (median)")
        rows.append(Row(
            "contour", r["robot"],
            f"{r['arc_deg']:.1f}° at {100 * r['speed_m_s']:.1f} cm/s: RMS normal-force error "
            f"{100 * r['rms_fraction']:.1f} %, {r['lost_ticks']} ticks without contact, "
            f"normal {med:.2f}° off (median; max {r.get('normal_max_deg', math.nan):.2f}°)",
            "90°, RMS ≤ 10 % of 10 N, never lost, normal ≤ 3° (median)", met,
            "; ".join(why)))
    return rows


def slope_rows(res: list[dict[str, Any]], arms: Sequence[str]) -> list[Row]:
    rows = []
    for arm in arms:
        by = {(r["scene"], r["frame"]): r for r in res if r["robot"] == arm}
        nrm, base, table = by[("slope", "normal")], by[("slope", "base")], by[("table", "normal")]
        met = nrm["fault"] is None and nrm["steady_N"] <= SLOPE_BOUND_N
        why = [] if nrm["fault"] is None else [f"fault {nrm['fault']}"]
        if nrm["steady_N"] > SLOPE_BOUND_N:
            why.append(f"{nrm['steady_N']:.2f} N over the bound")
        rows.append(Row(
            "slope 20°", arm,
            f"steady normal-force error: frame normal {nrm['steady_N']:.3f} N (sliding RMS "
            f"{nrm['slide_rms_N']:.2f} N); frame base {base['steady_N']:.3f} N (sliding "
            f"{base['slide_rms_N']:.2f} N); the table {table['steady_N']:.3f} N",
            f"frame normal ≤ {SLOPE_BOUND_N:.2f} N (the table's bound); base beside it", met,
            "; ".join(why)))
    return rows


def align_rows(res: list[dict[str, Any]]) -> list[Row]:
    rows = []
    for r in res:
        flat = r["flat_s"]
        met = (r["fault"] is None and flat is not None and flat <= ALIGN_TIME_S
               and r["moment_Nm"] <= ALIGN_MOMENT_NM)
        why = [] if r["fault"] is None else [f"fault {r['fault']}"]
        if flat is None or flat > ALIGN_TIME_S:
            why.append("not flat within 0.5° in 1 s" if flat is None
                       else f"flat after {flat:.2f} s")
        if r["moment_Nm"] > ALIGN_MOMENT_NM:
            why.append(f"the face stops {r['final_tilt_deg']:.2f}° off: its 0.5 mm dome "
                       "rocks on a 0.45 m radius, so 10 N carries "
                       f"{r['moment_Nm']:.3f} N·m there, which the joints' friction holds "
                       "against the zero-moment loop")
        rows.append(Row(
            "alignment 5°", r["robot"],
            "flat within 0.5° after " + ("never" if flat is None else f"{flat:.2f} s")
            + f"; final tilt {r['final_tilt_deg']:.2f}°, moment about the tangent axes "
            f"{r['moment_Nm']:.4f} N·m",
            "≤ 0.5° in ≤ 1 s, moments ≤ 0.01 N·m", met, "; ".join(why)))
    return rows


def cost_rows(res: list[dict[str, Any]], arms: Sequence[str],
              examples: Sequence[str]) -> list[Row]:
    rows = []
    for arm in arms:
        parts, worst = [], 0.0
        for ex in examples:
            own = [r["cpu_per_sim"] for r in res if r["robot"] == arm and r["example"] == ex
                   and r["scene"] == "own"]
            tab = [r["cpu_per_sim"] for r in res if r["robot"] == arm and r["example"] == ex
                   and r["scene"] == "table"]
            q = statistics.median(own) / statistics.median(tab)
            worst = max(worst, q)
            parts.append(f"{ex.removesuffix('.cos')} {q:.2f}×")
        why = "" if worst <= COST_RATIO else (
            "the hole's 24 wall and 24 mouth pieces: MuJoCo's narrow phase against each"
            if "insert" in " ".join(p for p in parts if float(p.split()[-1][:-1]) > COST_RATIO)
            else "")
        rows.append(Row("cost", arm, "CPU per simulated second vs the same script on the "
                        "table: " + ", ".join(parts), "≤ 1.2×", worst <= COST_RATIO, why))
    return rows


def unchanged_rows(quick: bool) -> list[Row]:
    if quick:
        return [Row("unchanged", "all", "not run (--quick)", "Figures 5, 6 and every golden "
                    "as before", True, "")]
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:randomly",
           "tests/cosmos_lang/language/test_golden.py", "tests/test_examples.py", "-k",
           "golden or figure5 or figure6"]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                       env={**os.environ, "MPLBACKEND": "Agg"})
    progress = "".join(ln.split("[")[0].strip() for ln in p.stdout.splitlines()
                       if ln.strip().endswith("%]"))
    counts = ", ".join(f"{progress.count(c)} {word}" for c, word in (
        (".", "passed"), ("x", "xfailed"), ("F", "failed"), ("E", "errors"))
        if progress.count(c))
    return [Row("unchanged", "all", f"goldens, Figure 5 on every arm, Figure 6: {counts}",
                "Figures 5, 6 and every golden as before", p.returncode == 0,
                "" if p.returncode == 0 else "see pytest")]


def table(rows: Sequence[Row]) -> str:
    lines = ["| task | arm | measured | target | met |", "|---|---|---|---|---|"]
    for r in rows:
        met = "yes" if r.met else f"**no**: {r.why}"
        lines.append(f"| {r.task} | {r.arm} | {r.measured} | {r.target} | {met} |")
    return "\n".join(lines)


# --- the plots --------------------------------------------------------------------------


def plots(ins: list[dict[str, Any]], con: list[dict[str, Any]], slo: list[dict[str, Any]],
          ali: list[dict[str, Any]], arms: Sequence[str]) -> dict[str, str]:
    import matplotlib.pyplot as plt

    out = {}

    def save(fig: Any, name: str) -> None:
        path = ROOT / "docs" / f"tasks_{name}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=90)
        plt.close(fig)
        out[name] = path.name

    fig, axes = plt.subplots(1, len(arms), figsize=(3.6 * len(arms), 3.2), squeeze=False)
    for ax, arm in zip(axes[0], arms, strict=True):
        for r in (r for r in ins if r["robot"] == arm):
            t, d = r["series"]
            ok = r["reached"] and r["fault"] is None
            ax.plot(t, d, lw=0.7, color="tab:blue" if ok else "tab:red", alpha=0.7)
        ax.axhline(INSERT_DEPTH_M * 1e3, color="k", lw=0.6, ls="--")
        ax.set(title=arm, xlabel="s after first contact", ylabel="depth mm", xlim=(-0.2, 5))
    save(fig, "insert")

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.2))
    for r in con:
        if "series" in r:
            arc, fn, ang = r["series"]
            a1.plot(arc, fn, lw=0.8, label=r["robot"])
            a2.plot(arc, ang, lw=0.8, label=r["robot"])
    a1.axhline(CONTOUR_SETPOINT_N, color="k", lw=0.6, ls="--")
    a1.set(xlabel="angle around the cylinder, deg", ylabel="true normal force N")
    a2.axhline(CONTOUR_NORMAL_DEG, color="k", lw=0.6, ls="--")
    a2.set(xlabel="angle around the cylinder, deg", ylabel="estimated normal's error, deg")
    a1.legend(fontsize=7)
    save(fig, "contour")

    fig, axes = plt.subplots(1, len(arms), figsize=(3.6 * len(arms), 3.2), squeeze=False)
    for ax, arm in zip(axes[0], arms, strict=True):
        for r in (r for r in slo if r["robot"] == arm and r["scene"] == "slope"):
            t, fn = r["series"]
            ax.plot(t, fn, lw=0.8, label=f"frame force {r['frame']}")
        ax.axhline(SLOPE_SETPOINT_N, color="k", lw=0.6, ls="--")
        ax.set(title=arm, xlabel="s from the slide", ylabel="true normal force N",
               xlim=(-0.5, None))
        ax.legend(fontsize=7)
    save(fig, "slope")

    fig, ax = plt.subplots(figsize=(5, 3.2))
    for r in ali:
        t, tilt = r["series"]
        ax.plot(t, tilt, lw=0.8, label=r["robot"])
    ax.axhline(ALIGN_FLAT_DEG, color="k", lw=0.6, ls="--")
    ax.axvline(ALIGN_TIME_S, color="k", lw=0.6, ls=":")
    ax.set(xlabel="s from the zero-moment statements", ylabel="face to surface, deg",
           xlim=(-0.2, 1.8))
    ax.legend(fontsize=7)
    save(fig, "align")
    return out


# --- docs/tasks.md ----------------------------------------------------------------------


def scene_notes() -> str:
    from runtime import scenes
    from runtime.sensors import TOOL_ENDS, tool_end

    lines = ["| scene | what it models | what it leaves out |", "|---|---|---|"]
    leaves = {
        "table": "any shape; the slab is rigid but for its contact spring",
        "slope": "a surface that deforms or curves; the incline is about base x only",
        "hole": "a round hole (a 24-gon, its corners 0.1 mm out); part tolerances, burrs, "
                "a peg that tilts in its gripper; the wall's compliance is its contact "
                "springs (each of the 5-8 pieces the peg touches: 1e6 N/m)",
        "cylinder": "the ends of the cylinder (0.3 m long); surfaces curved in two "
                    "directions",
    }
    for name in scenes.names():
        s = scenes.get(name, {})
        lines.append(f"| `{name}` | {s.title}: {s.purpose} | {leaves.get(name, '—')} |")
    lines += ["", "| tool | what it is |", "|---|---|"]
    for name in TOOL_ENDS:
        lines.append(f"| `{name}` | {tool_end(name).title} |")
    return "\n".join(lines)


FINDINGS = """## What the examples do, and what they ran into

- **insert.cos** searches with the peg pressed 15 N on the top face (spiral 3.5 mm, pitch
  1.2 mm, 12 mm/s) until it drops 0.4 mm onto the chamfer, centres on the chamfer with x, y
  under force control at 0 N (their integral beats the joints' friction: `free x y` does
  not — its gain k_f,free ≤ 1 has no integral, and a peg on the chamfer stays put with
  7 N sideways), then holds x, y by position where the bore put the peg and presses
  along the hole. With x, y `free` in the bore (the issue's wording) the peg drifts onto
  the walls and the wrist sensor saturates (178 N) in every run; under position control
  the walls' hits stay at 2-8× the search force. A peg falling free down the bore is
  the drop its `until moved z` waits for, which the decoder's contact watchdog does not
  count as a lost contact. The faults left: `saturation` while centring on the chamfer
  (x, y at zero force against 5-8 mouth pieces, each 1e6 N/m: the peg enters the bore
  still moving sideways and the zero-force loop rings against the walls), `timeout` when
  the peg is caught on the bore's edge. Centring shallower (`until moved z < -0.65mm`)
  clears the ur5's saturation but leaves the puma560's peg on the far edge (timeouts);
  a slower search (6-8 mm/s) helps the puma560, not the ur5.
- **contour.cos** and **slope.cos** need the contact normal's friction removed from a
  start without an estimate; `runtime/decoder/frames.py` takes a first sliding estimate
  against the raw reading's friction lean (up to atan of the largest friction), from a
  slide 3× the sliding speed, confirmed by a later update within 10° (a stick-slip
  contact slides every other update), and an estimate made while sticking is no
  reference for the gate. Before that, the first (sticking) estimate, leaned by friction
  up to 27°, held for good: the cylinder was lost at 60°. The ur5 on the slope still
  holds its estimate 16° off (its first slide is confirmed off the normal).
- **align.cos** turns the face with `torque rx 0N*m`, `torque ry 0N*m` and the force
  axes' damping lowered to kv 10 (`cosmos check` warns that the z force loop's sampled
  model is then undamped; the run holds): pivoting on its rim the face meets no
  stiffness, so the damping alone sets the turn (2°/s at the default). `free rx ry` does
  not turn it at all (the joints' friction).
"""
"""What the examples do and met (docs/tasks.md; measured while writing them)."""


def write_docs(rows: Sequence[Row], figs: dict[str, str], command: str, n_ins: int) -> None:
    text = f"""# Tasks beyond the flat table: the benchmark

Generated by `{command}` (do not edit: rerun it). Issue 16's Targets, measured on every
built-in arm at the default rates against the scenes' ground truth: the plant's true tool
pose and contact wrench at every servo tick (`Plant.tool_pose`, `Plant.contact_force`)
and the scene's geometry (`Scene.surface_normal`, `Scene.holes`), never the controller's
own trace. A missed target stays in the table, with why.

Examples: `examples/insert.cos`, `examples/contour.cos`, `examples/slope.cos`,
`examples/align.cos` (each also runs in `tests/test_examples.py` on every arm at its
scene's defaults).

{table(rows)}

How each is measured:

- **insertion**: {n_ins} runs per arm, hole offsets (dx, dy) drawn uniformly in a 3 mm
  disc (seed {INSERT_SEED}), given as `--scene-param`. Reached: the tip 15 mm below the
  hole's top face; peak: the largest true contact force from the end of the approach to
  depth; time: from the end of the approach (first contact) to depth.
- **contour**: over `move x`, the true normal force is the contact force along the
  cylinder's normal at the round tip's centre (a sphere touches a convex surface along
  that normal); the estimated normal is the force frame's z the controller ran (trace
  columns `zf_*`). Arc: the tip centre's angle about the cylinder's axis.
- **slope**: the true normal force (along the slope's normal) over the last 0.25 s of the
  hold after the slide, and its RMS while sliding; the same script with `frame force base`
  instead, and on the table (`--scene table`), beside it.
- **alignment**: the angle between the face's axis and the slope's normal, from the
  first `torque` statement; the contact's true moments about the tangent axes over the
  last 0.1 s of the hold.
- **cost**: CPU time of a run per simulated second (runs interleaved, under the same
  load), each example on its scene against the same script with `--scene table`.

## Insertion

![insertion]({figs.get('insert', '')})

Depth of the tip below the hole's top face after the first contact, every run (red: a
run that missed or faulted).

## Contour following

![contour]({figs.get('contour', '')})

## Slope

![slope]({figs.get('slope', '')})

## Alignment

![alignment]({figs.get('align', '')})

{FINDINGS}
## What the scenes and tools model, and leave out

{scene_notes()}

Every contact is MuJoCo's soft contact: a spring (the body's stiffness, 1e6 N/m unless
given) with light damping, Coulomb friction 0.5 and, off the table, MuJoCo's no-slip
solver for static friction. Left out everywhere: wear, heat, a surface's own
compliance beyond its contact spring, and contact geometry finer than the pieces a body
is built of.
"""
    DOC.write_text(text, encoding="utf-8")


# --- main -------------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few runs: a smoke test")
    ap.add_argument("--docs", action="store_true",
                    help="write docs/tasks.md even with --quick")
    ap.add_argument("--arms", nargs="*", default=None, help="built-in arms (default: all)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    from runtime import robots

    arms = tuple(args.arms or robots.names())
    n_ins = 3 if args.quick else INSERT_RUNS
    w = args.workers
    t0 = time.perf_counter()
    ins_jobs: list[Job] = [("insert", "insert.cos", arm, (("dx", f"{dx * 1e3:.4f}mm"),
                                                          ("dy", f"{dy * 1e3:.4f}mm")), {})
                           for arm in arms for dx, dy in offsets(n_ins)]
    ins = _pool_map(insertion, ins_jobs, w)
    con = _pool_map(contour, [("contour", "contour.cos", a, (), {}) for a in arms], w)
    slope_text = (EXAMPLES / "slope.cos").read_text(encoding="utf-8")
    base_text = slope_text.replace("frame force normal", "frame force base")
    slo = _pool_map(slope, [j for a in arms for j in (
        ("slope", "slope.cos", a, (), {"frame": "normal"}),
        ("slope", "slope.cos", a, (), {"frame": "base", "text": base_text}),
        ("slope", "slope.cos", a, (), {"frame": "normal", "scene": "table"}))], w)
    ali = _pool_map(align, [("align", "align.cos", a, (), {}) for a in arms], w)
    examples = ("insert.cos", "contour.cos", "slope.cos", "align.cos")
    reps = 1 if args.quick else 2
    cost_jobs: list[Job] = [("cost", ex, a, (), opt) for _ in range(reps) for a in arms
                            for ex in examples for opt in ({}, {"scene": "table"})]
    cst = _pool_map(cost, cost_jobs, w)
    rows = (insertion_rows(ins, arms) + contour_rows(con) + slope_rows(slo, arms)
            + align_rows(ali) + cost_rows(cst, arms, examples) + unchanged_rows(args.quick))
    command = "python bench/tasks.py" + (" --quick" if args.quick else "") + (
        f" --arms {' '.join(args.arms)}" if args.arms else "")
    print(table(rows))
    print(f"\n{command}: {time.perf_counter() - t0:.0f} s wall, {w} workers")
    if not args.quick or args.docs:
        figs = plots(ins, con, slo, ali, arms)
        write_docs(rows, figs, command, n_ins)
        print(f"wrote {DOC.relative_to(ROOT)} and {len(figs)} plots")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
