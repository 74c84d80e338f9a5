"""runtime/loop/boundary.py: the loop drives any plant boundary without knowing which.

A boundary that behaves like a real-time driver — the torque goes out at once,
``advance`` does nothing, ``read`` waits for the robot's next state, the arm cannot be
put at a pose — runs the same script to the same trace, bit for bit, as the simulated
plant; a fault over it ends in the same safe stop."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from runtime.errors import CosmosError
from runtime.instructions import AxisMode, Phase, Spec
from runtime.loop.boundary import ContactSprings
from runtime.loop.core import ServoLoop
from runtime.plant import Plant, SimulatedPlant
from runtime.robots import RobotDescription
from runtime.sensors import SensorSpec
from runtime.simulation import ScriptedDriver, Segment, SimConfig, Simulation

ROOT = Path(__file__).resolve().parents[3]
FZ = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)
IN_S = 0.0254


class RobotLike:
    """A driver's behaviour over a simulated arm: ``read`` waits for the robot's next
    state (the robot's period of physics runs once a torque was sent and the next state
    is asked for), the state comes in buffers of the boundary's own, ``write`` sends at
    once, ``advance`` has nothing to do, ``reset`` only starts from where the arm is."""

    def __init__(self, plant: Plant, servo_rate_hz: float) -> None:
        self._plant = plant
        self._sim = SimulatedPlant(plant, servo_rate_hz)  # its data: description, springs
        self.servo_period_s = 1.0 / servo_rate_hz
        self.q = np.array(plant.q)
        self.qd = np.array(plant.qd)
        self._sent = False
        self.reads = 0

    @property
    def robot(self) -> RobotDescription:
        return self._sim.robot

    @property
    def sensor(self) -> SensorSpec:
        return self._sim.sensor

    @property
    def sensor_noise_N(self) -> float:
        return self._sim.sensor_noise_N

    @property
    def contact(self) -> ContactSprings:
        return self._sim.contact

    @property
    def torque_limits_Nm(self) -> np.ndarray:
        return self._sim.torque_limits_Nm

    @property
    def joint_friction(self) -> tuple[np.ndarray, np.ndarray]:
        return self._sim.joint_friction

    @property
    def time_s(self) -> float:
        return self._plant.time_s

    latency_periods = 0
    """As the simulator: the torque acts over the period after the state it answers."""

    @property
    def reading_lag_s(self) -> float:
        return self._sim.reading_lag_s

    def begin(self) -> bool:
        """The arm stood still since its latest reading (a robot held by its controller)."""
        return False

    def end(self) -> None:
        pass

    def read(self) -> np.ndarray:
        if self._sent:  # the robot's tick: its state one period on
            self._plant.step(self._sim.n_sub)
            self._sent = False
        self.q[:] = self._plant.q
        self.qd[:] = self._plant.qd
        self.reads += 1
        return self._plant.sensed_force()

    def write(self, tau_Nm: np.ndarray) -> bool:
        self._sent = True
        return self._plant.apply_torque(tau_Nm)

    def advance(self) -> None:
        pass

    def reset(self, q: np.ndarray | None = None) -> None:
        if q is not None:
            raise CosmosError("a robot cannot be put at a pose")
        self.q[:] = self._plant.q
        self.qd[:] = self._plant.qd


def press(steps_N: tuple[float, ...], impact: bool = True) -> list[Segment]:
    """Approach at 4 in/s until contact (line 1), the impact phase (2), force steps (3...)."""
    segs = [Segment(0.4, velocity_m_s=(0.0, 0.0, -4.0 * IN_S), contact_N=0.5, line=1)]
    if impact:
        segs.append(Segment(0.1, FZ, Phase.IMPACT, line=2))
    segs += [Segment(0.2, FZ, Phase.FORCE, F_d=(0.0, 0.0, f, 0.0, 0.0, 0.0), line=3 + i)
             for i, f in enumerate(steps_N)]
    return segs


@pytest.mark.parametrize("rate", [200.0, 1000.0])
def test_a_driver_like_boundary_runs_the_simulated_trace_bit_for_bit(rate: float) -> None:
    cfg = SimConfig(servo_rate_hz=rate)
    sim = Simulation(cfg)
    ref = sim.run(ScriptedDriver(press((-5.0, -10.0))))
    robot = RobotLike(Plant(cfg.plant), rate)
    loop = ServoLoop(cfg, robot)
    res = loop.run(ScriptedDriver(press((-5.0, -10.0))))
    assert ref.ok and res.ok and res.ticks == ref.ticks
    assert robot.reads == res.ticks + 1  # the last read's tick was the driver's end
    assert np.min(loop.trace["fz"]) < -8.0  # it pressed
    assert np.array_equal(loop.trace.array(), sim.trace.array())


def test_a_fault_over_a_driver_like_boundary_ends_in_the_safe_stop() -> None:
    cfg = SimConfig()
    loop = ServoLoop(cfg, RobotLike(Plant(cfg.plant), cfg.servo_rate_hz))
    loop.force_limit_N = 15.0  # without the impact phase the impact peaks at 9.3 N
    res = loop.run(ScriptedDriver(press((-5.0, -20.0), impact=False)))
    assert res.fault is not None and res.fault.kind == "force_limit"
    assert res.fault.source is not None and res.fault.source.line == 4
    assert loop.safe_stop_report is not None and loop.safe_stop_report.backed_off
    t = loop.trace["t"]
    assert res.fault.t_s is not None
    assert t[-1] - res.fault.t_s == pytest.approx(cfg.safe_stop_settle_s, abs=3e-3)


def test_the_boundary_module_loads_without_the_simulators() -> None:
    """A driver imports the boundary alone: neither MuJoCo nor Pinocchio comes with it."""
    code = ("import sys, runtime.loop.boundary; "
            "print([m for m in ('mujoco', 'pinocchio') if m in sys.modules])")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=60)
    assert r.stdout.strip() == "[]", r.stdout + r.stderr
