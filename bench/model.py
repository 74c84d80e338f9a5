"""Speed of the controller's model and of the plant: µs per call, median over many calls.

    cd /work/main && python3 bench/model.py [--sensor finger|wrist] [--calls N] [--robot NAME]

Prints one line per quantity. Nothing here is asserted: the figures go in the report
and in docs/model.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from runtime import robots
from runtime.instructions import Sensor
from runtime.model import RobotModel
from runtime.plant import Plant, PlantConfig


def median_us(f: Callable[[], object], calls: int, repeat: int = 1) -> float:
    """Median wall time of one call of f, µs (each sample times `repeat` calls)."""
    for _ in range(min(calls, 200)):  # warm-up
        f()
    samples = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter()
        for _ in range(repeat):
            f()
        samples[i] = (time.perf_counter() - t0) / repeat
    return float(np.median(samples) * 1e6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sensor", choices=[s.value for s in Sensor], default="finger")
    ap.add_argument("--calls", type=int, default=5000)
    ap.add_argument("--robot", default=robots.DEFAULT_ROBOT, help="a built-in arm or a .toml")
    args = ap.parse_args()
    sensor = Sensor(args.sensor)
    plant = Plant(PlantConfig(robot=args.robot, sensor=sensor))
    model = RobotModel(plant.description, tool=plant.sensor.tool)
    nv = model.nv
    rng = np.random.default_rng(0)
    q = model.q_home_rad + rng.uniform(-0.2, 0.2, nv)
    qd = rng.uniform(-1.0, 1.0, nv)
    out = model.coefficients()
    n = args.calls
    rows: list[tuple[str, float]] = [
        ("pose", median_us(lambda: model.pose(q), n)),
        ("jacobian", median_us(lambda: model.jacobian(q), n)),
        ("jdot_qdot", median_us(lambda: model.jdot_qdot(q, qd), n)),
        ("mass_matrix", median_us(lambda: model.mass_matrix(q), n)),
        ("gravity", median_us(lambda: model.gravity(q), n)),
        ("bias", median_us(lambda: model.bias(q, qd), n)),
        ("Lambda", median_us(lambda: model.Lambda(q), n)),
        ("singularity", median_us(lambda: model.singularity(q), n)),
        ("b_tilde", median_us(lambda: model.b_tilde(q, qd), n)),
        (f"B_C ({nv} unit vectors, used)", median_us(lambda: model.B_C(q), n // 5)),
        (f"B_C ({nv * (nv + 1) // 2}-term polarisation)",
         median_us(lambda: model.B_C_polarisation(q), n // 5)),
        ("update (all slow-level terms)", median_us(lambda: model.update(q, out), n // 5)),
    ]
    # The plant, holding still in the air (friction on, torque = g at home).
    plant.reset()
    plant.apply_torque(plant.data.qfrc_bias[:nv].copy())
    tau = plant.data.ctrl.copy()
    rows += [
        ("plant.step(1), in the air", median_us(lambda: plant.step(1), n)),
        ("plant.step(10) per physics step, in the air",
         median_us(lambda: plant.step(10), n // 10) / 10),
        ("plant.apply_torque", median_us(lambda: plant.apply_torque(tau), n)),
        ("plant.sensed_force", median_us(plant.sensed_force, n)),
    ]
    step_air_us = rows[-4][1]
    # Pressing on the table (friction off so that a constant torque gets there).
    press = Plant(PlantConfig(robot=args.robot, sensor=sensor, friction=False))
    push = np.array([0.0, 0.0, -10.0, 0.0, 0.0, 0.0])
    for _ in range(3000):  # g + Jᵀ F with joint damping: settles on the table
        q_now = press.q.copy()
        press.apply_torque(
            model.gravity(q_now) + model.jacobian(q_now).T @ push - 20.0 * press.qd
        )
        press.step(1)
    assert press.contact_force()[2] < 0, "the bench press did not reach the table"
    rows += [
        ("plant.step(1), in contact", median_us(lambda: press.step(1), n // 5)),
        ("plant.sensed_force, in contact", median_us(press.sensed_force, n)),
        ("plant.contact_force, in contact", median_us(press.contact_force, n)),
    ]
    print(f"COSMOS model/plant bench, {plant.description.name}, sensor={sensor.value}, "
          f"median of {n} calls (µs/call)")
    for name, us in rows:
        print(f"  {name:42s} {us:9.2f}")
    dt = plant.config.timestep_s
    print(f"  mj_step real-time factor in the air (dt = {dt * 1e3:.2f} ms)"
          f" {dt * 1e6 / step_air_us:9.1f}")


if __name__ == "__main__":
    main()
