"""The Franka driver (runtime/drivers/franka.py) and the Net F/T client against the
protocol-level harness (fr3_server.py: a simulated FR3 over libfranka's protocol, its
sensor over RDT, in a subprocess): holding still, a press read through the sensor, a
stop that leaves the arm held and still, forged sensor datagrams, a missed deadline, a
killed server, a bad host, a clean stop of the server."""

from __future__ import annotations

import math
import signal
import socket
import time
from collections.abc import Iterator

import numpy as np
import pytest

from runtime.drivers import netft
from runtime.drivers.franka import DriverLimits, FrankaDriver, FrankaError, SensorMount
from runtime.drivers.netft import NetFTClient
from runtime.errors import Fault
from runtime.model import RobotModel
from runtime.robots import FR3
from runtime.sensors import FINGER_TOOL
from tests.hardware.harness import (
    Harness,
    realtime_priority,
    serving,
    stop_server,
)

HOME = np.array(FR3.home_rad)
LENIENT = DriverLimits(missed_allowed=10**9)
"""For the tests that are not about deadlines: a loaded machine may miss a cycle."""


@pytest.fixture(scope="module")
def harness() -> Iterator[Harness]:
    """One server for the module's tests (they leave the arm held at rest)."""
    with serving() as h:
        yield h


@pytest.fixture
def own_harness() -> Iterator[Harness]:
    """A server of the test's own (for tests that kill or stop it)."""
    with serving(require_realtime=False) as h:
        yield h


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel(FR3, FINGER_TOOL)


def make_driver(h: Harness, model: RobotModel, limits: DriverLimits = LENIENT,
                ft: bool = True) -> FrankaDriver:
    return FrankaDriver(
        gravity=model.gravity, limits=limits, realtime=False,
        ft=NetFTClient(*h.netft) if ft else None,
        mount=SensorMount.from_tool(FINGER_TOOL) if ft else None,
        payload_kg=None)


@pytest.fixture(autouse=True)
def realtime() -> Iterator[None]:
    """Each test's control loop (and the sensor's reader thread it starts) at the
    client's real-time priority when permitted, as the probe that decided not to skip."""
    with realtime_priority():
        yield


@pytest.fixture
def driver(harness: Harness, model: RobotModel) -> Iterator[FrankaDriver]:
    d = make_driver(harness, model)
    d.connect(harness.robot_host)
    yield d
    d.close()


def hold_torque(model: RobotModel, q: np.ndarray, qd: np.ndarray, q_ref: np.ndarray
                ) -> np.ndarray:
    """A joint PD around q_ref plus gravity: a Γ as the servo's (gravity included)."""
    kp = np.array([600.0] * 4 + [250.0, 150.0, 50.0])
    kd = np.array([50.0] * 4 + [30.0, 25.0, 15.0])
    return kp * (q_ref - q) - kd * qd + model.gravity(q)


def test_the_harness_serves_the_fr3_at_home_with_its_tool(harness: Harness,
                                                          model: RobotModel) -> None:
    import pylibfranka as fr

    robot = fr.Robot(harness.robot_host, fr.RealtimeConfig.kIgnore)
    s = robot.read_once()
    np.testing.assert_allclose(s.q, HOME, atol=2e-3)
    tip, R = model.pose(np.array(s.q))
    T = np.array(s.O_T_EE).reshape(4, 4, order="F")  # the harness's EE is the tool tip
    np.testing.assert_allclose(T[:3, 3], tip, atol=1e-5)
    np.testing.assert_allclose(T[:3, :3], R, atol=1e-5)
    assert s.m_total == pytest.approx(FINGER_TOOL.mass_kg + 0.031, abs=1e-3)  # + hand remnant
    del robot
    with NetFTClient(*harness.netft) as c:
        load = c.wait_first(2.0).wrench
    # at rest in the air: the weight of the 10 g probe past the sensor, along the tool axis
    w = FINGER_TOOL.past_sensor.mass_kg * 9.81
    np.testing.assert_allclose(load, [0.0, 0.0, w, 0.0, 0.0, 0.0], atol=0.02)


def test_the_driver_holds_still_with_gravity_left_to_the_robot(driver: FrankaDriver,
                                                               model: RobotModel) -> None:
    driver.start()
    q_ref = HOME.copy()
    peak = 0.0
    for _ in range(500):
        _, q, qd, w = driver.read()
        driver.write(hold_torque(model, q, qd, q_ref))
        assert w is not None
        peak = max(peak, float(np.abs(w[:3]).max()))
    # Γ − g sent, g added by the robot: a drift would show double or missing gravity
    assert float(np.abs(q - q_ref).max()) < 2e-3
    assert peak < 0.05  # tared: nothing touches the tool
    assert driver.stats.clipped_ticks == 0


def test_a_press_reads_through_the_sensor_and_the_stop_holds_still(
        driver: FrankaDriver, model: RobotModel, harness: Harness) -> None:
    """A Cartesian spring pulls the tip 20 mm below home, 10 mm into the table: the sensed
    force equals the spring's (10 N) less what joint friction holds."""
    driver.start()
    x0, R0 = model.pose(HOME)
    target = x0 - np.array([0.0, 0.0, 0.020])
    k = np.array([2000.0, 2000.0, 1000.0])
    f_cmd, fz = 0.0, []
    for i in range(1500):
        _, q, qd, w = driver.read()
        assert w is not None
        x, R = model.pose(q)
        J = model.jacobian(q)
        F = np.zeros(6)
        F[:3] = k * (target - x)
        F[3:] = 50.0 * 0.5 * sum(np.cross(R[:, i], R0[:, i]) for i in range(3))
        f_cmd = float(F[2])
        tau = J.T @ F - np.array([20.0] * 4 + [5.0] * 3) * qd + model.gravity(q)
        tau += 50.0 * (HOME - q) * np.array([0, 0, 1.0, 0, 0, 0, 1.0])  # the null space
        driver.write(tau)
        if i >= 1300:
            fz.append(float(w[2]))
    z = model.pose(driver.read()[1])[0][2]
    sensed = float(np.mean(fz))
    assert sensed < -2.0, "no contact"  # the tool presses down: F_z < 0
    assert z == pytest.approx(x0[2] - 0.010, abs=2e-3)  # on the table (10 mm below home)
    assert abs(sensed - f_cmd) < FR3.friction_at_tool_N + 1.0
    # forged and stray datagrams during the press: dropped and counted, nothing changes
    ft = driver.ft
    assert ft is not None
    before = ft.stats.dropped
    last = ft.latest()
    assert last is not None
    forged = netft.encode_record(last.rdt_sequence + 1000, 0, 0, (0, 0, 10**9, 0, 0, 0))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((harness.netft_host, 0))  # the sensor's address, another port
        for _ in range(5):
            s.sendto(forged, ft.local_address)
    for _ in range(50):
        _, q, qd, w = driver.read()
        driver.write(hold_torque(model, q, qd, q))
        assert w is not None and abs(float(w[2])) < 50.0
    assert ft.stats.dropped == before + 5 and ft.stats.foreign >= 5
    # the stop: to rest, then the robot's own controller holds
    q_stop = q.copy()
    driver.stop()
    time.sleep(0.3)
    q_now, qd_now = driver.observe()
    assert float(np.abs(qd_now).max()) < 0.01
    assert float(np.abs(q_now - q_stop).max()) < 5e-3


def test_a_missed_deadline_is_a_located_fault(harness: Harness, model: RobotModel) -> None:
    d = make_driver(harness, model, DriverLimits(), ft=False)
    d.connect(harness.robot_host)
    try:
        d.start()
        for _ in range(2):  # past the first cycle's grace (DriverLimits.start_grace_cycles)
            _, q, qd, _ = d.read()
            d.write(hold_torque(model, q, qd, q))
        _, q, qd, _ = d.read()
        time.sleep(0.030)  # the tick overruns: the robot's cycles pass without a command
        d.write(hold_torque(model, q, qd, q))
        with pytest.raises(Fault) as e:
            for _ in range(5):
                _, q, qd, _ = d.read()
                d.write(hold_torque(model, q, qd, q))
        assert e.value.kind == "deadline_missed"
        assert "cycle(s) without a command" in e.value.message
    finally:
        d.close()


def test_a_killed_server_is_a_lost_connection(own_harness: Harness, model: RobotModel) -> None:
    d = make_driver(own_harness, model)
    d.connect(own_harness.robot_host)
    d.start()
    own_harness.proc.send_signal(signal.SIGKILL)
    t0 = time.monotonic()
    with pytest.raises(Fault) as e:
        for _ in range(5000):
            _, q, qd, _ = d.read()
            d.write(hold_torque(model, q, qd, q))
    assert e.value.kind in ("connection_lost", "sensor_fault")
    assert time.monotonic() - t0 < 3.0
    d.close()  # nothing to send: returns


def test_a_bad_host_is_a_clear_error(harness: Harness, model: RobotModel) -> None:
    for host in ("127.255.255.254", "no-such-robot.invalid"):
        d = make_driver(harness, model, ft=False)
        with pytest.raises(FrankaError, match=rf"franka://{host}: cannot connect to the robot"):
            d.connect(host)


def test_the_server_stops_cleanly(own_harness: Harness) -> None:
    t0 = time.monotonic()
    code, out = stop_server(own_harness)
    assert code == 0, out
    assert time.monotonic() - t0 < 5.0
    assert out.startswith("stopped ticks=")
    ticks = int(out.split()[1].split("=")[1])
    assert ticks > 0 and math.isfinite(ticks)
