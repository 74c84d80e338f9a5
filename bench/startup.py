"""Time from a cold start of `cosmos run` to its first servo tick (target < 2 s).

Each sample starts a fresh interpreter running `cosmos run examples/figure5.cos`
exactly as the command does, with one probe: the first ``Simulation._tick``
prints the wall-clock time and exits. The figure is that time minus the time
just before the process was spawned (interpreter start, imports, compiling the
script, building the model and the plant: everything). Prints the figures.

    python3 bench/startup.py [--samples N] [--script FILE]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 2.0

PROBE = """
import os, sys, time
import runtime.simulation as _sim
def _first_tick(self, driver):
    print(f"FIRST_TICK {time.time():.6f}", flush=True)
    os._exit(0)
_sim.Simulation._tick = _first_tick
from cosmos_lang.cli import main
sys.exit(main(["run", sys.argv[1]]))
"""


def sample(script: str) -> float:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    t0 = time.time()
    p = subprocess.run([sys.executable, "-c", PROBE, script], capture_output=True, text=True,
                       cwd=ROOT, env=env, timeout=120)
    for line in p.stdout.splitlines():
        if line.startswith("FIRST_TICK "):
            return float(line.split()[1]) - t0
    raise RuntimeError(f"no first tick (exit {p.returncode}): {p.stderr.strip()}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=5)
    ap.add_argument("--script", default="examples/figure5.cos")
    args = ap.parse_args()
    times = [sample(args.script) for _ in range(args.samples)]
    med = statistics.median(times)
    print(f"cosmos run {args.script}: time to the first servo tick from a cold start")
    print("  samples (s): " + ", ".join(f"{t:.3f}" for t in times))
    print(f"  median {med:.3f} s, min {min(times):.3f} s, max {max(times):.3f} s "
          f"(target < {TARGET_S:.1f} s: {'met' if med < TARGET_S else 'NOT met'})")
    return 0 if med < TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
