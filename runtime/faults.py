"""Injected sensor and actuator faults: what a real controller meets, on demand.

``cosmos run --inject KIND@TIME[=VALUE]`` (repeatable) makes the loop corrupt what
passes between the plant and the servo — never the physics inside MuJoCo:

=================  =========================================================
``sensor-freeze``  from TIME on the reading stops changing (the last value stays)
``sensor-spike=F`` one wild reading at TIME: F newtons added along base z
``sensor-bias=F``  F newtons added along base z from TIME on
``torque-loss=J``  joint J's motor (1-based) delivers no torque from TIME on
``latency=N``      N extra servo periods between the servo's torque and the plant
``stall=MS``       the tick at TIME takes MS milliseconds longer (a late computation:
                   over a driver a missed deadline; the simulation, on its own
                   clock, does not notice)
=================  =========================================================

TIME is simulated time in seconds (``0.8`` or ``0.8s``). The ``Injector`` is
applied by ``runtime.simulation``: ``sensor`` between the plant's reading and the
servo (and the watchdogs), ``torque`` between the servo's torque and the plant.
The watchdogs that should catch these are in ``runtime.simulation``; what each can
and cannot detect is in docs/run.md.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from enum import Enum

import numpy as np

from runtime.errors import CosmosError


class InjectionError(CosmosError):
    """A malformed ``--inject`` specification."""


class FaultKind(str, Enum):
    SENSOR_FREEZE = "sensor-freeze"
    SENSOR_SPIKE = "sensor-spike"
    SENSOR_BIAS = "sensor-bias"
    TORQUE_LOSS = "torque-loss"
    LATENCY = "latency"
    STALL = "stall"


VALUE_WORDS: dict[FaultKind, str] = {
    FaultKind.SENSOR_FREEZE: "",
    FaultKind.SENSOR_SPIKE: "=F (N)",
    FaultKind.SENSOR_BIAS: "=F (N)",
    FaultKind.TORQUE_LOSS: "=J (joint, 1-based)",
    FaultKind.LATENCY: "=N (servo periods)",
    FaultKind.STALL: "=MS (milliseconds)",
}
"""What each kind's value is (empty: the kind takes none)."""


def valid_kinds() -> str:
    """The kinds as the usage message lists them."""
    return ", ".join(f"{k.value}{VALUE_WORDS[k].split(' ')[0]}" for k in FaultKind)


@dataclass(frozen=True)
class Injection:
    """One injected fault: its kind, when (simulated s) and its value (N, joint
    number or servo periods; 0 for ``sensor-freeze``)."""

    kind: FaultKind
    t_s: float
    value: float = 0.0

    def __str__(self) -> str:
        v = "" if self.kind is FaultKind.SENSOR_FREEZE else f"={self.value:g}"
        return f"{self.kind.value}@{self.t_s:g}{v}"


def parse_injection(spec: str, n_joints: int | None = None) -> Injection:
    """``KIND@TIME[=VALUE]`` → Injection; raises InjectionError naming what is wrong.
    ``n_joints``: the arm's, when known (else the Injector checks the joint)."""
    text = spec.strip()
    head, _, value_text = text.partition("=")
    kind_text, at, time_text = head.partition("@")
    kinds = {k.value: k for k in FaultKind}
    if kind_text not in kinds:
        raise InjectionError(
            f"unknown fault kind {kind_text!r} in {spec!r}; valid kinds: {valid_kinds()}")
    kind = kinds[kind_text]
    if not at:
        raise InjectionError(f"{spec!r}: expected KIND@TIME[=VALUE], e.g. {kind.value}@0.5"
                             + ("" if kind is FaultKind.SENSOR_FREEZE else "=1"))
    tt = time_text.strip()
    tt = tt[:-1] if tt.endswith("s") else tt
    try:
        t_s = float(tt)
    except ValueError:
        raise InjectionError(f"{spec!r}: the time {time_text!r} is not a number of "
                             "seconds") from None
    if not (math.isfinite(t_s) and t_s >= 0):
        raise InjectionError(f"{spec!r}: the time must be >= 0 s")
    needs = kind is not FaultKind.SENSOR_FREEZE
    if needs and not value_text:
        raise InjectionError(f"{spec!r}: {kind.value} needs a value: "
                             f"{kind.value}@TIME{VALUE_WORDS[kind].split(' ')[0]} "
                             f"{VALUE_WORDS[kind].split(' ', 1)[1]}")
    if not needs and value_text:
        raise InjectionError(f"{spec!r}: sensor-freeze takes no value")
    value = 0.0
    if needs:
        vt = value_text.strip()
        vt = vt[:-1] if kind in (FaultKind.SENSOR_SPIKE, FaultKind.SENSOR_BIAS) and \
            vt.endswith("N") else vt
        try:
            value = float(vt)
        except ValueError:
            raise InjectionError(f"{spec!r}: the value {value_text!r} is not a number") from None
        if not math.isfinite(value):
            raise InjectionError(f"{spec!r}: the value must be finite")
        most = 99 if n_joints is None else n_joints
        if kind is FaultKind.TORQUE_LOSS and not (value == int(value) and 1 <= value <= most):
            raise InjectionError(f"{spec!r}: the joint must be a whole number 1.."
                                 f"{n_joints if n_joints is not None else 'n'}")
        if kind is FaultKind.LATENCY and not (value == int(value) and 1 <= value <= 100):
            raise InjectionError(f"{spec!r}: the latency must be a whole number of servo "
                                 "periods, 1..100")
        if kind is FaultKind.STALL and not 0 < value <= 10_000:
            raise InjectionError(f"{spec!r}: the stall must be in (0, 10000] ms")
    return Injection(kind, t_s, value)


class Injector:
    """Applies injections tick by tick (tick k is simulated time k·T since reset).

    ``sensor(k, F_s)`` corrupts the reading in place; ``torque(k, tau)`` returns the
    torque the motors deliver (a buffer of its own when anything is injected).
    """

    def __init__(self, injections: tuple[Injection, ...] | list[Injection],
                 servo_period_s: float, n_joints: int = 6) -> None:
        self.injections = tuple(injections)
        T = float(servo_period_s)
        for i in self.injections:
            if i.kind is FaultKind.TORQUE_LOSS and not 1 <= int(i.value) <= n_joints:
                raise InjectionError(f"--inject {i}: the arm has {n_joints} joints "
                                     f"(1..{n_joints})")

        def tick_of(i: Injection) -> int:
            return round(i.t_s / T)

        self._freeze_k = min((tick_of(i) for i in self.injections
                              if i.kind is FaultKind.SENSOR_FREEZE), default=None)
        self._spikes = {tick_of(i): i.value for i in self.injections
                        if i.kind is FaultKind.SENSOR_SPIKE}
        self._biases = sorted((tick_of(i), i.value) for i in self.injections
                              if i.kind is FaultKind.SENSOR_BIAS)
        self._losses = sorted((tick_of(i), int(i.value) - 1) for i in self.injections
                              if i.kind is FaultKind.TORQUE_LOSS)
        self._latencies = sorted((tick_of(i), int(i.value)) for i in self.injections
                                 if i.kind is FaultKind.LATENCY)
        self._stalls = {tick_of(i): i.value * 1e-3 for i in self.injections
                        if i.kind is FaultKind.STALL}
        self.has_sensor = bool(self._freeze_k is not None or self._spikes or self._biases)
        self.has_stall = bool(self._stalls)
        self.has_torque = bool(self._losses or self._latencies)
        depth = 1 + max((n for _, n in self._latencies), default=0)
        self._ring = np.zeros((depth, n_joints))
        self._out = np.zeros(n_joints)
        self._frozen: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the state (a frozen value, the delay line): the arm was reset."""
        self._frozen = None
        self._ring[:] = 0.0

    def sensor(self, k: int, F_s: np.ndarray) -> None:
        """The reading of tick k as the servo gets it (in place): biased, spiked, and
        frozen last (a frozen sensor keeps giving what it gave)."""
        bias = 0.0
        for k0, f in self._biases:
            if k >= k0:
                bias += f
        spike = self._spikes.get(k)
        if spike is not None:
            bias += spike
        if bias:
            F_s[2] += bias
        if self._freeze_k is not None and k >= self._freeze_k:
            if self._frozen is None:
                self._frozen = F_s.copy()
            F_s[:] = self._frozen

    def stall(self, k: int) -> None:
        """Tick k takes its stall's time longer (a sleep of the wall clock)."""
        s = self._stalls.get(k)
        if s is not None:
            time.sleep(s)

    def torque(self, k: int, tau: np.ndarray) -> np.ndarray:
        """What the motors deliver at tick k when the servo commands ``tau``."""
        ring = self._ring
        n = ring.shape[0]
        ring[k % n] = tau
        extra = 0
        for k0, m in self._latencies:
            if k >= k0:
                extra = max(extra, m)
        out = self._out
        if extra:
            # The delay line holds the commands since the injection (older: the first one).
            j = max(k - extra, self._latencies[0][0])
            out[:] = ring[j % n]
        else:
            out[:] = tau
        for k0, joint in self._losses:
            if k >= k0:
                out[joint] = 0.0
        return out
