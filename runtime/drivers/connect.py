"""What ``--connect`` and ``--ft`` mean, before anything connects: the addresses, and the
rules a script must meet to run over a driver (the checker's and the run's: ``cosmos
check --connect`` refuses first what ``cosmos run --connect`` would).

    franka://HOST            a Franka FR3 (FCI) at HOST (name or IPv4 address)
    netft://HOST[:PORT]      an ATI Net F/T at HOST, RDT on PORT (default 49152)

Over a driver the servo rate is the robot's (``SERVO_RATE_HZ``, 1000 Hz) and the
dynamics rate must divide it; the arm is the one the driver drives (``ROBOTS``).
Pure: no socket, no pylibfranka.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from runtime.drivers.netft import RDT_PORT
from runtime.errors import CosmosError
from runtime.rates import dynamics_rate_problem

INSTALL_HINT = "pip install -e '.[franka]'"
"""How to install the optional dependency a real arm needs (pylibfranka)."""
ROBOT_SCHEMES = {"franka": "fr3"}
"""URL scheme → the built-in arm it drives."""
SERVO_RATE_HZ = 1000.0
"""The servo rate over a driver: the robot's."""
_HOST = r"(?P<host>[A-Za-z0-9](?:[A-Za-z0-9.\-]*[A-Za-z0-9])?)"
_URL = re.compile(rf"^(?P<scheme>[a-z]+)://{_HOST}(?::(?P<port>\d+))?/?$")


class ConnectError(CosmosError):
    """A ``--connect`` or ``--ft`` address that is not one (a usage error)."""


@dataclass(frozen=True)
class RobotAddress:
    scheme: str
    host: str

    @property
    def robot(self) -> str:
        """The built-in arm's name (``runtime.robots``)."""
        return ROBOT_SCHEMES[self.scheme]

    def __str__(self) -> str:
        return f"{self.scheme}://{self.host}"


@dataclass(frozen=True)
class SensorAddress:
    host: str
    port: int = RDT_PORT

    def __str__(self) -> str:
        return f"netft://{self.host}" + ("" if self.port == RDT_PORT else f":{self.port}")


def robot_address(url: str) -> RobotAddress:
    """``franka://HOST`` → RobotAddress; ConnectError naming what is wrong."""
    m = _URL.match(url.strip())
    if m is None or m["port"] is not None:
        raise ConnectError(f"--connect {url}: not a robot address (expected "
                           f"{' or '.join(f'{s}://HOST' for s in ROBOT_SCHEMES)})")
    if m["scheme"] not in ROBOT_SCHEMES:
        raise ConnectError(f"--connect {url}: unknown robot kind {m['scheme']!r} (choices: "
                           f"{', '.join(f'{s}://' for s in ROBOT_SCHEMES)})")
    return RobotAddress(m["scheme"], m["host"])


def sensor_address(url: str) -> SensorAddress:
    """``netft://HOST[:PORT]`` → SensorAddress; ConnectError naming what is wrong."""
    m = _URL.match(url.strip())
    if m is None or m["scheme"] != "netft":
        raise ConnectError(f"--ft {url}: not a force sensor address (expected "
                           "netft://HOST or netft://HOST:PORT)")
    port = RDT_PORT if m["port"] is None else int(m["port"])
    if not 0 < port < 65536:
        raise ConnectError(f"--ft {url}: port must be in 1..65535, got {port}")
    return SensorAddress(m["host"], port)


def servo_rate_problem(servo_rate_hz: float, address: RobotAddress) -> str | None:
    """Why a servo rate cannot run over the driver (None: it can)."""
    if abs(servo_rate_hz - SERVO_RATE_HZ) > 1e-9:
        return (f"over {address} the servo rate is the robot's, {SERVO_RATE_HZ:g} Hz: "
                f"{servo_rate_hz:g} Hz cannot run")
    return None


def dynamics_problem(dynamics_rate_hz: float) -> str | None:
    """Why a dynamics rate cannot run over a driver (it must divide the robot's rate)."""
    return dynamics_rate_problem(dynamics_rate_hz, SERVO_RATE_HZ)


def robot_problem(robot: str, address: RobotAddress) -> str | None:
    """Why a script's (or ``--robot``'s) arm cannot run over the driver."""
    if robot != address.robot:
        return (f"over {address} the arm is the {address.robot}: a script for "
                f"{robot} cannot run on it")
    return None
