"""The Franka driver (runtime/drivers/franka.py) against a stand-in pylibfranka: what it
sends (Γ − g, clipped, rate limited), what it checks every tick (limits, the period, the
connection), how it stops, and the wrench it returns. The driver against the protocol-level
simulator is tests/hardware."""

from __future__ import annotations

import math
import sys
import threading
import time
import types
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import pytest

from runtime.drivers import franka
from runtime.drivers.franka import DriverLimits, FrankaDriver, FrankaError, SensorMount
from runtime.drivers.netft import NetFTClient, RdtServer
from runtime.errors import Fault
from runtime.instructions import Source
from runtime.robots import FR3
from runtime.sensors import FINGER_TOOL

HOME = np.array(FR3.home_rad)
I4 = tuple(np.eye(4).flatten(order="F"))
TOOL_DOWN = np.diag([1.0, -1.0, -1.0])  # the flange's axes at home: z straight down


def pose(R: np.ndarray, p: tuple[float, float, float] = (0.3, 0.0, 0.5)) -> tuple:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return tuple(T.flatten(order="F"))


class NetworkError(RuntimeError):
    pass


class ControlError(RuntimeError):
    pass


@dataclass
class Duration:
    s: float

    def to_sec(self) -> float:
        return self.s


@dataclass
class State:
    q: list[float] = field(default_factory=lambda: list(FR3.home_rad))
    dq: list[float] = field(default_factory=lambda: [0.0] * 7)
    time: Duration = field(default_factory=lambda: Duration(10.0))
    O_T_EE: tuple = field(default_factory=lambda: pose(TOOL_DOWN))
    F_T_EE: tuple = I4
    EE_T_K: tuple = I4
    O_F_ext_hat_K: list[float] = field(default_factory=lambda: [0.0] * 6)
    m_total: float = 0.11


class Torques:
    def __init__(self, tau: list[float]) -> None:
        self.tau_J = list(tau)
        self.motion_finished = False


class Robot:
    """The stand-in robot: ``state`` is what it reports; ``periods`` the period of each
    readOnce (1 ms unless set); ``sent`` every Torques written; ``fail`` an exception
    readOnce raises."""

    last: Robot | None = None

    def __init__(self, host: str, mode: int) -> None:
        if host == "nowhere":
            raise NetworkError("libfranka: Connection to FCI refused.")
        self.state = State()
        self.periods: list[float] = []
        self.sent: list[Torques] = []
        self.fail: Exception | None = None
        self.moving: list[float] | None = None  # dq while not yet still (stop test)
        Robot.last = self

    def read_once(self) -> State:
        return self.state

    def start_torque_control(self) -> Robot:
        return self

    def readOnce(self) -> tuple[State, Duration]:
        if self.fail is not None:
            raise self.fail
        self.state.time = Duration(self.state.time.s + 1e-3)
        if self.moving is not None:  # slows down with every command
            self.moving = [0.5 * v for v in self.moving]
            self.state.dq = self.moving
        return self.state, Duration(self.periods.pop(0) if self.periods else 1e-3)

    def writeOnce(self, t: Torques) -> None:
        self.sent.append(t)


@pytest.fixture
def fake(monkeypatch: pytest.MonkeyPatch) -> types.SimpleNamespace:
    mod = types.SimpleNamespace(
        Robot=Robot, Torques=Torques, RealtimeConfig=types.SimpleNamespace(kEnforce=0, kIgnore=1),
        NetworkException=NetworkError, ControlException=ControlError,
        CommandException=RuntimeError, RealtimeException=type("RealtimeException",
                                                               (RuntimeError,), {}),
        FrankaException=type("FrankaException", (Exception,), {}))
    monkeypatch.setitem(sys.modules, "pylibfranka", mod)
    return mod


def g_model(q: np.ndarray) -> np.ndarray:
    return np.arange(1.0, 8.0)  # any g: what the driver must take off


def running(driver: FrankaDriver, host: str = "robot") -> Robot:
    driver.connect(host)
    driver.start()
    r = Robot.last
    assert r is not None
    return r


@pytest.fixture
def driver(fake: types.SimpleNamespace) -> Iterator[FrankaDriver]:
    d = FrankaDriver(gravity=g_model, realtime=False,
                     source_of=lambda: Source(7, 3, "force z -20oz for 0.5s", "press.cos"))
    yield d
    d.close()


def test_without_pylibfranka_the_error_names_the_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pylibfranka", None)
    with pytest.raises(FrankaError, match=r"pip install -e '\.\[franka\]'"):
        FrankaDriver(gravity=g_model).connect("192.168.1.2")


def test_a_bad_host_is_a_clear_error(driver: FrankaDriver) -> None:
    with pytest.raises(FrankaError, match=r"franka://nowhere: cannot connect to the robot "
                                          r"\(libfranka: Connection to FCI refused\.\)"):
        driver.connect("nowhere")


def test_the_robot_is_checked_against_the_description(fake: types.SimpleNamespace,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    state = State(q=[0.0] * 7)  # joint 4 at 0°: outside the FR3's [-174.3°, -8.7°]
    monkeypatch.setattr(Robot, "read_once", lambda self: state)
    with pytest.raises(FrankaError, match=r"joint 4 is at 0\.0°, outside fr3's range"):
        FrankaDriver(gravity=g_model, realtime=False).connect("robot")
    state.q = list(FR3.home_rad)[:6]
    with pytest.raises(FrankaError, match="reports 6 joints"):
        FrankaDriver(gravity=g_model, realtime=False).connect("robot")
    state.q, state.m_total = list(FR3.home_rad), 0.73  # Desk still set to the Franka Hand
    with pytest.raises(FrankaError, match=r"gravity of 0\.730 kg.*weigh 0\.110 kg.*Desk"):
        FrankaDriver(gravity=g_model, realtime=False, payload_kg=0.11).connect("robot")


def test_write_sends_gamma_less_g_within_the_limits(driver: FrankaDriver) -> None:
    r = running(driver)
    assert r.sent[-1].tau_J == [0.0] * 7  # start: the robot's own gravity only
    g = np.arange(1.0, 8.0)
    tau = g + np.array([0.5, -0.5, 0.25, 0.0, 0.1, -0.1, 0.0])
    driver.read()
    driver.write(tau, g_Nm=g)
    np.testing.assert_allclose(r.sent[-1].tau_J, tau - g)
    driver.read()
    driver.write(tau)  # without g: the model's, at this q
    np.testing.assert_allclose(r.sent[-1].tau_J, tau - g_model(HOME))
    assert driver.stats.clipped_ticks == 0 and driver.stats.rate_limited_ticks == 0
    # beyond the torque limits: clipped (Γ, before g comes off), and counted
    for _ in range(200):
        driver.read()
        driver.write(np.full(7, 500.0), g_Nm=np.zeros(7))
    np.testing.assert_allclose(r.sent[-1].tau_J, FR3.torque_limit_Nm)
    assert driver.stats.clipped_ticks == 200
    assert len(driver.stats.compute_s) == 202


def test_the_torque_rate_is_limited_to_libfrankas(driver: FrankaDriver) -> None:
    r = running(driver)
    driver.read()
    driver.write(np.full(7, 10.0), g_Nm=np.zeros(7))
    step = franka.MAX_TORQUE_RATE_NM_S * franka.PERIOD_S  # just under 1 N·m per 1 ms tick
    np.testing.assert_allclose(r.sent[-1].tau_J, [step] * 7)
    for _ in range(12):
        driver.read()
        driver.write(np.full(7, 10.0), g_Nm=np.zeros(7))
    np.testing.assert_allclose(r.sent[-1].tau_J, [10.0] * 7)
    assert driver.stats.rate_limited_ticks == 10


def test_a_joint_near_its_limit_is_a_located_fault(driver: FrankaDriver) -> None:
    r = running(driver)
    r.state.q = list(HOME)
    r.state.q[3] = FR3.upper_rad[3] - math.radians(1.0)
    with pytest.raises(Fault) as e:
        driver.read()
    f = e.value
    assert f.kind == "joint_limit" and "joint 4" in f.message
    assert f.source is not None and f.source.line == 7
    assert f.t_s is None  # the loop's clock (t = k T) sets it
    assert str(f).startswith("press.cos:7:3: fault: joint 4 at -9.7° passed -11.7°")


def test_a_fast_joint_is_a_fault(driver: FrankaDriver) -> None:
    r = running(driver)
    r.state.dq = [0.0] * 7
    r.state.dq[5] = 3.0  # joint 6: 4.18 rad/s × 0.5
    with pytest.raises(Fault, match=r"joint 6 at 3\.00 rad/s, over 2\.09 rad/s") as e:
        driver.read()
    assert e.value.kind == "velocity_limit"


def test_a_late_first_cycle_is_counted_not_a_fault(driver: FrankaDriver) -> None:
    r = running(driver)
    driver.read()
    r.periods = [3e-3]  # the run's first tick sets up its first instruction
    driver.read()
    assert driver.stats.missed_cycles == driver.stats.missed_at_start == 2


def test_a_missed_cycle_is_a_deadline_fault(driver: FrankaDriver) -> None:
    r = running(driver)
    driver.read()
    driver.read()
    r.periods = [3e-3]
    with pytest.raises(Fault, match=r"period was 3\.0 ms: 2 cycle\(s\) without a command") as e:
        driver.read()
    assert e.value.kind == "deadline_missed"
    assert driver.stats.missed_cycles == 2 and driver.stats.max_period_s == 3e-3


def test_a_lost_connection_is_a_fault_and_stop_sends_nothing(driver: FrankaDriver) -> None:
    r = running(driver)
    r.fail = NetworkError("libfranka: UDP receive: Timeout")
    with pytest.raises(Fault, match=r"no state from the robot at robot \(libfranka: UDP "
                                    r"receive: Timeout\)") as e:
        driver.read()
    assert e.value.kind == "connection_lost"
    n = len(r.sent)
    driver.stop()
    assert len(r.sent) == n


def test_stop_brings_the_arm_to_rest_then_ends_the_control(driver: FrankaDriver) -> None:
    r = running(driver)
    driver.read()
    r.moving = [0.4] * 7
    driver.stop()
    holds, last = r.sent[1:-1], r.sent[-1]
    assert last.motion_finished
    assert len(holds) >= 10
    assert all(t.tau_J[0] < 0 for t in holds[:3])  # a damper against the motion
    assert max(abs(v) for v in r.state.dq) < driver.limits.still_rad_s
    driver.stop()  # once stopped: nothing more
    assert r.sent[-1] is last


def test_the_robots_estimate_becomes_the_tools_wrench_on_the_table(
        driver: FrankaDriver) -> None:
    r = running(driver)
    # pressing down 5 N: the table pushes the robot up, K at the flange (no mount: tip = K)
    r.state.O_F_ext_hat_K = [0.0, 0.0, 5.0, 0.0, 0.0, 0.0]
    _, _, _, w = driver.read()
    assert w is not None
    np.testing.assert_allclose(w, [0.0, 0.0, -5.0, 0.0, 0.0, 0.0])
    assert driver.wrench_is_estimate


class Streaming:
    """A stand-in Net F/T sending ``load`` (settable) every millisecond, as a box does."""

    def __init__(self) -> None:
        self.box = RdtServer()
        self.load = np.zeros(6)
        self.on = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while self.on:
            self.box.publish(self.load)
            time.sleep(1e-3)

    def close(self) -> None:
        self.on = False
        self._thread.join()
        self.box.close()


def test_the_sensors_load_becomes_the_tools_wrench_about_the_tip(
        fake: types.SimpleNamespace) -> None:
    mount = SensorMount.from_tool(FINGER_TOOL)
    weight = np.array([0.0, 0.0, 9.81 * mount.mass_past_kg, 0.0, 0.0, 0.0])  # tool down:
    offset = np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0])  # along sensor +z; a 20 mN offset
    s = Streaming()
    try:
        s.load = weight + offset
        host, port = s.box.address
        d = FrankaDriver(gravity=g_model, realtime=False, ft=NetFTClient(host, port),
                         mount=mount, limits=DriverLimits(sensor_max_age_s=1.0))
        d.connect("robot")
        d.start()  # tared here
        # the table pushes the tip up by 5 N and sideways by 1 N (base x): in the sensor
        # frame (tool down) up is −z, x is x; their moment about the sensor origin
        F_s = np.array([1.0, 0.0, -5.0])
        r_tip = np.array([0.0, 0.0, mount.tip_z_m - mount.sensor_z_m])
        s.load = np.concatenate([F_s, np.cross(r_tip, F_s)]) + weight + offset
        time.sleep(0.02)
        _, _, _, w = d.read()
        d.close()
    finally:
        s.close()
    assert w is not None
    np.testing.assert_allclose(w, [-1.0, 0.0, -5.0, 0.0, 0.0, 0.0], atol=2e-6)
    assert not d.wrench_is_estimate


def test_a_stale_sensor_is_a_sensor_fault(fake: types.SimpleNamespace) -> None:
    s = Streaming()
    try:
        host, port = s.box.address
        d = FrankaDriver(gravity=g_model, realtime=False, ft=NetFTClient(host, port),
                         mount=SensorMount.from_tool(FINGER_TOOL))
        d.connect("robot")
        d.start()
        d.read()
        s.on = False  # the sensor goes quiet
        time.sleep(0.02)
        with pytest.raises(Fault, match=r"stale, the newest sample is \d+\.\d ms old") as e:
            d.read()
        d.close()
    finally:
        s.close()
    assert e.value.kind == "sensor_fault"


def test_limits_refuse_nonsense() -> None:
    with pytest.raises(FrankaError, match="fractions"):
        DriverLimits(speed_fraction=1.5)
    with pytest.raises(FrankaError, match="max_period_s"):
        DriverLimits(max_period_s=0.0)
    with pytest.raises(FrankaError, match="has 6 joints"):
        from runtime.robots import UR5

        FrankaDriver(UR5, gravity=g_model)
