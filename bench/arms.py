"""Figure 5 on every built-in arm (issue 10's gains-per-arm targets): prints figures.

    python3 bench/arms.py [--arms panda,ur5] [--rates 500/100] [--sensor finger]

examples/figure5.cos unchanged (its own rates overridden by --rates: the defaults,
500/100 Hz), friction on, on each arm: rise (ms, the steps after the first), mean
steady-state error (oz), overshoot (%), bounces, impact peak (oz), real-time factor
(simulated s per wall s, Session.execute), and the effective mass at the tool. Targets:
rise < 6 ms, error < 0.3 oz, overshoot < 25 %, no bounce; RTF ≥ 20 on the Panda.

Runs a script on another arm through the Python API: a Session whose simulation config
carries ``PlantConfig.robot`` (until the CLI's --robot lands).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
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
    t0 = time.perf_counter()
    r = s.execute(prog, handle_sigint=False)
    wall = time.perf_counter() - t0
    return s, r, summarize(s, r), wall, sim


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", default=",".join(robots.names()))
    ap.add_argument("--rates", default="500/100")
    ap.add_argument("--sensor", choices=[s.value for s in Sensor], default="finger")
    ap.add_argument("--script", default="examples/figure5.cos")
    args = ap.parse_args()
    f5 = _bench_figure5()
    servo, dyn = (float(v) for v in args.rates.split("/"))
    path = ROOT / args.script
    text = path.read_text()
    print(f"{args.script} at {servo:g}/{dyn:g} Hz, friction on, {args.sensor} sensor")
    print(f"{'arm':8s} {'m_eff kg':>8s} {'rise ms':>16s} {'err oz':>7s} {'over %':>7s} "
          f"{'bounce':>6s} {'impact oz':>9s} {'RTF':>6s}  fault")
    for arm in args.arms.split(","):
        s, r, summ, wall, sim = run_on(arm, text, args.script, SessionOptions(
            servo_rate_hz=servo, dynamics_rate_hz=dyn, sensor=Sensor(args.sensor)))
        outcome = f5.Outcome(s, r, summ, wall)
        rises, err, _, over = f5.figures(outcome)
        m_eff, _ = sim.effective_mass()
        fault = "" if r.fault is None else f"{r.fault.kind}: {r.fault.message}"
        rise = ", ".join(f"{v:.1f}" for v in rises)
        print(f"{arm:8s} {m_eff:8.2f} {rise:>16s} {err:7.3f} {over:7.1f} {summ.bounces:6d} "
              f"{summ.impact_peak_N / OZ:9.1f} {summ.real_time_factor:6.1f}  {fault}",
              flush=True)


if __name__ == "__main__":
    main()
