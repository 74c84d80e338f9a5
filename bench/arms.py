"""Figure 5 on every built-in arm (issue 10's gains-per-arm targets): prints figures.

    python3 bench/arms.py [--arms panda,ur5] [--rates 500/100] [--sensor finger]
    python3 bench/arms.py --costs      # + µs per servo tick / slow update / plant step
    python3 bench/arms.py --reps 5     # real-time factor: median of 5, arms interleaved

examples/figure5.cos unchanged (its own rates overridden by --rates: the defaults,
500/100 Hz), friction on, on each arm: rise (ms, the steps after the first), mean
steady-state error (oz), overshoot (%), bounces, impact peak (oz), real-time factor
(simulated s per wall s, Session.execute; and per CPU s of this process, which a loaded
shared machine inflates less), and the effective mass at the tool. Targets:
rise < 6 ms, error < 0.3 oz, overshoot < 25 %, no bounce; RTF ≥ 20 on the Panda.

Runs a script on another arm through the Python API: a Session whose simulation config
carries ``PlantConfig.robot`` (until the CLI's --robot lands).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosmos_lang.compiler import Compiler  # noqa: E402
from cosmos_lang.session import Session, SessionOptions  # noqa: E402
from cosmos_lang.summary import summarize  # noqa: E402
from runtime import robots  # noqa: E402
from runtime.instructions import Sensor  # noqa: E402

OZ = 0.27801385


def _bench_figure5() -> Any:
    spec = importlib.util.spec_from_file_location("bench_figure5", ROOT / "bench" / "figure5.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_figure5"] = mod
    spec.loader.exec_module(mod)
    return mod


class ArmSession(Session):
    """A Session on another arm: its simulation's plant is ``robot``."""

    robot = robots.DEFAULT_ROBOT

    def sim_config(self, setup: Any = None) -> Any:
        cfg = super().sim_config(setup)
        return dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, robot=self.robot))


def run_on(robot: str, text: str, file: str, options: SessionOptions) -> Any:
    s = ArmSession(options, file=file)
    s.robot = robot
    s.compiler = Compiler(file)
    s.compiler.compile(text)
    prog = s.compiler.program()
    sim = s.simulation
    t0, c0 = time.perf_counter(), time.process_time()
    r = s.execute(prog, handle_sigint=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    sim.cpu_rtf = sim.tick_count * sim.servo_period_s / cpu  # type: ignore[attr-defined]
    return s, r, summarize(s, r), wall, sim


def costs(arm: str, servo_hz: float, dyn_hz: float) -> tuple[float, float, float]:
    """µs per servo tick (fast level), per slow update and per servo period of physics,
    medians in a contact state (pressing −20 oz)."""
    import statistics

    import numpy as np

    from runtime.instructions import AxisMode, Phase, Spec
    from runtime.plant import PlantConfig
    from runtime.simulation import ScriptedDriver, Segment, SimConfig, Simulation

    fz = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)
    sim = Simulation(SimConfig(servo_rate_hz=servo_hz, dynamics_rate_hz=dyn_hz,
                               plant=PlantConfig(robot=arm)))
    sim.run(ScriptedDriver([
        Segment(0.5, velocity_m_s=(0.0, 0.0, -0.1), contact_N=0.5),
        Segment(0.1, fz, Phase.IMPACT),
        Segment(0.2, fz, Phase.FORCE, F_d=(0.0, 0.0, -20.0 * OZ, 0.0, 0.0, 0.0))]))
    s, q, qd = sim.servo, np.array(sim.plant.q), np.array(sim.plant.qd)
    F_s, sp = sim.F_s.copy(), sim.setpoint

    def med(fn: Any, n: int) -> float:
        for _ in range(min(n, 200)):
            fn()
        ts = []
        for _ in range(n):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        return 1e6 * statistics.median(ts)

    return (med(lambda: s.tick(q, qd, F_s, sp), 5000), med(lambda: s.update_dynamics(q), 500),
            med(lambda: sim.plant.step(sim.n_sub), 500))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", default=",".join(robots.names()))
    ap.add_argument("--rates", default="500/100")
    ap.add_argument("--sensor", choices=[s.value for s in Sensor], default="finger")
    ap.add_argument("--script", default="examples/figure5.cos")
    ap.add_argument("--costs", action="store_true")
    ap.add_argument("--reps", type=int, default=1, help="RTF: median of this many runs")
    args = ap.parse_args()
    f5 = _bench_figure5()
    servo, dyn = (float(v) for v in args.rates.split("/"))
    path = ROOT / args.script
    text = path.read_text()
    print(f"{args.script} at {servo:g}/{dyn:g} Hz, friction on, {args.sensor} sensor")
    print(f"{'arm':8s} {'m_eff kg':>8s} {'rise ms':>16s} {'err oz':>7s} {'over %':>7s} "
          f"{'bounce':>6s} {'impact oz':>9s} {'RTF':>6s} {'CPU RTF':>7s}  fault")
    arms = args.arms.split(",")
    rtfs: dict[str, list[float]] = {a: [] for a in arms}
    cpu_rtfs: dict[str, list[float]] = {a: [] for a in arms}
    opts = SessionOptions(servo_rate_hz=servo, dynamics_rate_hz=dyn, sensor=Sensor(args.sensor))
    for _ in range(args.reps - 1):  # interleaved, so the machine's load hits all arms alike
        for arm in arms:
            out = run_on(arm, text, args.script, opts)
            rtfs[arm].append(out[2].real_time_factor)
            cpu_rtfs[arm].append(out[4].cpu_rtf)
    for arm in arms:
        s, r, summ, wall, sim = run_on(arm, text, args.script, opts)
        rtfs[arm].append(summ.real_time_factor)
        cpu_rtfs[arm].append(sim.cpu_rtf)
        outcome = f5.Outcome(s, r, summ, wall)
        rises, err, _, over = f5.figures(outcome)
        m_eff, _ = sim.effective_mass()
        fault = "" if r.fault is None else f"{r.fault.kind}: {r.fault.message}"
        rise = ", ".join(f"{v:.1f}" for v in rises)
        print(f"{arm:8s} {m_eff:8.2f} {rise:>16s} {err:7.3f} {over:7.1f} {summ.bounces:6d} "
              f"{summ.impact_peak_N / OZ:9.1f} {statistics.median(rtfs[arm]):6.1f} "
              f"{statistics.median(cpu_rtfs[arm]):7.1f}  {fault}",
              flush=True)
    if args.costs:
        print(f"\n{'arm':8s} {'tick µs':>8s} {'slow µs':>8s} {'physics µs/period':>18s}")
        for arm in arms:
            tick, slow, phys = costs(arm, servo, dyn)
            print(f"{arm:8s} {tick:8.1f} {slow:8.1f} {phys:18.1f}", flush=True)


if __name__ == "__main__":
    main()
