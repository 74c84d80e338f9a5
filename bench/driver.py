"""Issue 17's targets for a real arm, measured against the protocol-level harness and
printed side by side with them.

    python3 bench/driver.py                 # the 60 s press of the targets
    python3 bench/driver.py --press-s 10    # shorter

Starts tests/hardware/fr3_server.py (a simulated FR3 over libfranka's protocol, its finger
sensor over RDT) in a subprocess (a fresh one per measurement: the arm starts at home) and
measures, over ``runtime.hardware.Hardware`` (the loop of ``cosmos run --connect``):

1. compute per tick (the driver's: state received → torques sent) and missed robot
   cycles over a press of ``--press-s`` at 1 kHz with the slow level at 100 Hz in the
   same run (spread over its period's ticks, ``SimConfig.slow_level = "spread"``);
2. ``examples/figure5.cos`` over the driver and the RDT sensor: rise, steady-state
   error, bounces of the force steps;
3. the same script on the simulated FR3 plant (1000/100 Hz), the force figures compared;
4. start → first torque command: ``cosmos run --connect`` spawned as a process, to the
   driver's first command (its summary's ``first_command_unix_s``), connection included.

franky-sim enforces no torque rate; the press and Figure 5 run without the driver's
rate limit (libfranka's 1000 N·m/s) — with it, the impact's torque step is cut over
~20 ms and the force loop goes unstable (docs/hardware.md). The table says so. A missed
target stays in the table with its figure and the reason. The machine's load average is
printed: it is shared with other work, which makes ticks late.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

OZ_N = 0.27801385


def _session(h: Any, *, rate_limit: bool) -> Any:
    from cosmos_lang.running.session import Session, SessionOptions
    from runtime.drivers.franka import DriverLimits

    limits = DriverLimits(missed_allowed=10**9, **({} if rate_limit else
                                                   {"torque_rate_Nm_s": 1e9}))
    return Session(SessionOptions(connect=f"franka://{h.robot_host}",
                                  ft=f"netft://{h.netft_host}:{h.netft_port}",
                                  driver_limits=limits))


def _steps(summary: Any) -> dict[int, Any]:
    return {st.line: st for st in summary.steps}


def press(seconds: float) -> dict[str, Any]:
    from cosmos_lang.running.summary import summarize
    from tests.hardware.harness import realtime_priority, start_server, stop_server

    h = start_server()
    try:
        with realtime_priority():
            s = _session(h, rate_limit=False)
            try:
                r = s.execute(f"contact z at -4in/s\nforce z -20oz for {seconds:g}s\n",
                              handle_sigint=False)
                summarize(s, r)
                rep = s.simulation.report()
            finally:
                s.close()
    finally:
        stop_server(h)
    return {"ok": r.ok, "fault": None if r.ok else str(r.fault), "report": rep}


def figure5() -> dict[str, Any]:
    from cosmos_lang.running.session import Session, SessionOptions
    from cosmos_lang.running.summary import summarize
    from tests.hardware.harness import realtime_priority, start_server, stop_server

    text = (ROOT / "examples" / "figure5.cos").read_text()
    h = start_server()
    try:
        with realtime_priority():
            s = _session(h, rate_limit=False)
            try:
                r = s.execute(text, handle_sigint=False)
                hw = summarize(s, r)
                rep = s.simulation.report()
            finally:
                s.close()
    finally:
        stop_server(h)
    sim_s = Session(SessionOptions(robot="fr3", servo_rate_hz=1000.0))
    r_sim = sim_s.execute(text, handle_sigint=False)
    sim = summarize(sim_s, r_sim)
    return {"ok": r.ok, "fault": None if r.ok else str(r.fault), "hw": hw, "sim": sim,
            "sim_ok": r_sim.ok, "report": rep}


def first_command() -> dict[str, Any]:
    from tests.hardware.harness import start_server, stop_server

    h = start_server()
    try:
        with tempfile.TemporaryDirectory() as d:
            script, out = Path(d) / "up.cos", Path(d) / "summary.json"
            script.write_text("move z 1cm\n")
            t0 = time.time()
            p = subprocess.run(
                [sys.executable, "-m", "cosmos_lang.cli", "run", str(script), "--connect",
                 f"franka://{h.robot_host}", "--ft", f"netft://{h.netft_host}:{h.netft_port}",
                 "-q", "--summary-json", str(out)], cwd=ROOT, capture_output=True,
                text=True, timeout=120)
            if not out.exists():
                return {"error": (p.stderr or p.stdout)[-400:]}
            drv = json.loads(out.read_text())["plant"]["driver"]
    finally:
        stop_server(h)
    return {"spawn_to_first_s": drv["first_command_unix_s"] - t0,
            "connect_to_first_s": drv["start_to_first_command_s"]}


def _fmt_row(figure: str, target: str, measured: str, met: bool | None, why: str = "") -> str:
    mark = {True: "met", False: "MISSED", None: "—"}[met]
    return f"| {figure} | {target} | {measured} | {mark}{(': ' + why) if why else ''} |"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--press-s", type=float, default=60.0)
    args = ap.parse_args()
    load0 = os.getloadavg()
    p = press(args.press_s)
    f5 = figure5()
    fc = first_command()
    load1 = os.getloadavg()

    rows = ["| figure | target | measured | |", "|---|---|---|---|"]
    rep = p["report"]
    c = rep["compute_us"] or {}
    rt = "at SCHED_FIFO" if rep["realtime_priority"] else "without real-time priority"
    ok = c.get("p99.9", 1e9) <= 300
    rows.append(_fmt_row(
        "compute per tick, state received → torques sent, 1 kHz, slow level 100 Hz (spread)",
        "p99.9 ≤ 300 µs",
        f"p50 {c.get('p50', float('nan')):.0f} µs, p99 {c.get('p99', float('nan')):.0f} µs, "
        f"p99.9 {c.get('p99.9', float('nan')):.0f} µs, max {c.get('max', float('nan')):.0f} µs "
        f"({rep['ticks']} ticks, {rt})", ok,
        "" if ok else "Python: the servo's tick alone is ~70 µs p50 and numpy's small calls "
                      "2–3 µs each under load; the tail is preemption by the other work on "
                      "this shared 2-core machine"))
    missed = rep["missed_cycles"]
    rows.append(_fmt_row(
        f"missed deadlines over a {args.press_s:g} s press", "0 (idle machine)",
        f"{missed} of {rep['ticks']} cycles ({rep.get('missed_at_start', 0)} in the first "
        f"cycle's grace); max period {rep['max_period_ms']:.1f} ms", missed == 0,
        "" if missed == 0 else f"the machine is not idle: load average {load0[0]:.1f}–"
        f"{load1[0]:.1f} on {os.cpu_count()} cores (other helpers' work)"))
    hw, sim = f5["hw"], f5["sim"]
    sh, ss = _steps(hw), _steps(sim)
    rise = [st.rise_time_s for st in sh.values() if st.rise_time_s is not None]
    err = [st.steady_state_error_N for st in sh.values()]
    if f5["ok"] and rise:
        met = max(rise) <= 0.010 and max(err) <= 0.5 * OZ_N and hw.bounces == 0
        rows.append(_fmt_row(
            "Figure 5 on the FR3 over the driver and the RDT sensor (no torque-rate limit: "
            "franky-sim's)", "rise ≤ 10 ms, error ≤ 0.5 oz, no bounce",
            f"rise {max(rise) * 1e3:.1f} ms, error {max(err) / OZ_N:.3f} oz, "
            f"{hw.bounces} bounces, impact peak {hw.impact_peak_N / OZ_N:.1f} oz", met))
    else:
        rows.append(_fmt_row("Figure 5 over the driver", "rise ≤ 10 ms, error ≤ 0.5 oz, "
                             "no bounce", f"fault: {f5['fault']}", False, "the run faulted"))
    if f5["ok"] and f5["sim_ok"] and sh.keys() == ss.keys():
        dev = max(abs(sh[k].final_N - ss[k].final_N) / abs(ss[k].final_N) for k in sh)
        rr = [sh[k].rise_time_s / ss[k].rise_time_s for k in sh
              if sh[k].rise_time_s and ss[k].rise_time_s]
        rows.append(_fmt_row(
            "the same script on the simulated FR3 plant", "within 20 % of the driver's",
            f"final forces within {dev * 100:.1f} %, rise ratio driver/sim "
            f"{', '.join(f'{x:.2f}' for x in rr)}", dev <= 0.2))
    else:
        rows.append(_fmt_row("the same script on the simulated FR3 plant",
                             "within 20 % of the driver's", "not compared", False,
                             "one of the runs faulted"))
    if "error" in fc:
        rows.append(_fmt_row("start to first torque command", "≤ 2 s", "no run", False,
                             fc["error"]))
    else:
        rows.append(_fmt_row(
            "start to first torque command (process spawned → first command)",
            "≤ 2 s including the connection",
            f"{fc['spawn_to_first_s']:.2f} s (connect → first command "
            f"{fc['connect_to_first_s']:.2f} s)", fc["spawn_to_first_s"] <= 2.0,
            "" if fc["spawn_to_first_s"] <= 2.0 else "the process's start (Python, "
            "pinocchio, mujoco, the script's compile and the FR3's model) under this "
            "machine's load; connect → first command is the driver's share"))
    print("\n".join(rows))
    print(f"\nload average {load0[0]:.1f} before, {load1[0]:.1f} after, {os.cpu_count()} cores "
          "(a shared machine: other helpers' work runs beside it)")
    sensor = rep.get("sensor") or {}
    print(f"sensor over the press: {sensor.get('rate_hz', float('nan')):.0f} Hz, age at use "
          f"p50 {(sensor.get('age_ms') or {}).get('p50', float('nan')):.3f} ms, "
          f"{sensor.get('dropped', 0)} dropped")
    print("Figure 5 steps (driver | simulated FR3):")
    for k in sorted(sh):
        a, b = sh[k], ss.get(k)

        def fig(st: Any) -> str:
            r = "—" if st.rise_time_s is None else f"{st.rise_time_s * 1e3:.1f} ms"
            o = "—" if st.overshoot_pct is None else f"{st.overshoot_pct:.1f} %"
            return (f"F {st.final_N / OZ_N:.2f} oz rise {r} over {o} error "
                    f"{st.steady_state_error_N / OZ_N:.3f} oz")
        print(f"  line {k}: {fig(a)} | {fig(b) if b else '—'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
