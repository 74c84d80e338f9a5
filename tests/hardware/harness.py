"""The protocol-level harness: ``fr3_server.py`` (a simulated FR3 over libfranka's protocol
and its force sensor over RDT) in a subprocess, started and
stopped by the fixtures of test_fr3_driver.py.

Needs the test extra's franky-sim and pylibfranka (``pip install -e '.[test]'``); without
them the hardware tests skip, saying so. A machine that cannot hold the robot's 1 kHz
skips them too, with what it measured: before the tests, a 0.5 s hold over the protocol
counts the robot cycles that passed without a command (over 1 %: skip) and the server's
wall-clock period (over 2 ms, half real time: skip). ``COSMOS_HARDWARE=run`` runs them
anyway. The server and the client's control thread run at SCHED_FIFO priority when
permitted (``SERVER_RT_PRIORITY``): on a shared machine other work then does not slow
the robot's clock.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SERVER = Path(__file__).resolve().parent / "fr3_server.py"
SERVER_RT_PRIORITY = 10
CLIENT_RT_PRIORITY = 9
"""SCHED_FIFO priorities of the server and of the client's control thread (libfranka's
own kEnforce uses 80 on a real-time kernel): on a shared machine other work then cannot
slow the robot's clock or make the client late. Used when permitted (root, or an
RLIMIT_RTPRIO allowance); the skip reason says when not."""
PROBE_TICKS = 500
MAX_MISSED_FRACTION = 0.01
"""More robot cycles than this without a command of ours: the client cannot keep up."""
MAX_MEAN_PERIOD_S = 2.0e-3
"""The server paces its 1 ms steps to the wall clock; on a loaded machine it falls behind
(its clock is its step count, so the client still owes a command every step). Slower than
half real time, the timing tests (deadlines, rates) stop meaning what they say: skip."""


@dataclass
class Harness:
    robot_host: str
    netft_host: str
    netft_port: int
    proc: subprocess.Popen[str]

    @property
    def netft(self) -> tuple[str, int]:
        return self.netft_host, self.netft_port


@contextmanager
def realtime_priority(priority: int = CLIENT_RT_PRIORITY) -> Iterator[bool]:
    """The calling thread (and threads it starts, e.g. the Net F/T reader) at SCHED_FIFO
    ``priority`` inside the block, if permitted; yields whether it is."""
    try:
        before = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, AttributeError, OSError):
        yield False
        return
    try:
        yield True
    finally:
        os.sched_setscheduler(0, before[0], before[1])


def _die_with_parent() -> None:
    """In the child: SIGTERM when the test process dies (Linux), so that a killed pytest
    leaves no server behind."""
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def start_server(timeout_s: float = 60.0, rt_priority: int = SERVER_RT_PRIORITY) -> Harness:
    """Start the server (at SCHED_FIFO ``rt_priority`` if permitted; 0: not); wait for its
    ``ready`` line (RuntimeError with its output if it dies or is not ready in time)."""
    proc = subprocess.Popen([sys.executable, str(SERVER), "--rt-priority", str(rt_priority)],
                            stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True,
                            preexec_fn=_die_with_parent)
    assert proc.stdout is not None
    end = time.monotonic() + timeout_s
    seen: list[str] = []
    while time.monotonic() < end:
        ready, _, _ = select.select([proc.stdout], [], [], 0.5)
        if ready:
            line = proc.stdout.readline()
            if not line:
                break
            seen.append(line)
            if line.startswith("ready "):
                fields = dict(kv.split("=", 1) for kv in line.split()[1:])
                host, port = fields["netft"].rsplit(":", 1)
                return Harness(fields["robot"], host, int(port), proc)
        elif proc.poll() is not None:
            break
    proc.kill()
    proc.wait()
    raise RuntimeError("the FR3 harness server did not start:\n" + "".join(seen))


def stop_server(h: Harness, timeout_s: float = 10.0) -> tuple[int | None, str]:
    """SIGTERM, wait; (exit code, the rest of its output). Killed if it does not stop."""
    if h.proc.poll() is None:
        h.proc.send_signal(signal.SIGTERM)
    try:
        out, _ = h.proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        h.proc.kill()
        out, _ = h.proc.communicate()
        return None, out
    return h.proc.returncode, out


@contextmanager
def serving(*, require_realtime: bool = True) -> Iterator[Harness]:
    """A server for the duration of the block: the harness's packages or a skip naming
    them; with ``require_realtime``, a skip with the measured reason where this machine
    cannot hold 1 kHz (``COSMOS_HARDWARE=run`` runs anyway); stopped after the block."""
    import pytest

    for name in ("franky_sim", "pylibfranka"):
        pytest.importorskip(name, reason=f"the hardware harness needs {name} "
                                         "(pip install -e '.[test]')")
    h = start_server()
    try:
        if require_realtime:
            why = probe_realtime(h.robot_host)
            if why is not None and os.environ.get("COSMOS_HARDWARE") != "run":
                pytest.skip(why)
        yield h
    finally:
        stop_server(h)


def probe_realtime(host: str) -> str | None:
    """Hold still over the protocol for ``PROBE_TICKS`` cycles (at the client's real-time
    priority when permitted); None if this machine kept the robot's 1 kHz, else the
    reason to skip (with the measured figures)."""
    with realtime_priority() as rt:
        why = _probe(host)
    if why is not None and not rt:
        why += " (no real-time priority: not permitted here)"
    return why


def _probe(host: str) -> str | None:
    import pylibfranka as fr

    robot = fr.Robot(host, fr.RealtimeConfig.kIgnore)
    q0 = np.array(robot.read_once().q)
    ctrl = robot.start_torque_control()
    kp = np.array([600.0] * 4 + [250.0, 150.0, 50.0])
    kd = np.array([50.0] * 4 + [30.0, 25.0, 15.0])
    missed, t = 0, []
    for _ in range(PROBE_TICKS):
        state, period = ctrl.readOnce()
        t.append(time.perf_counter())
        missed += max(0, round(period.to_sec() * 1e3) - 1)
        tau = kp * (q0 - np.array(state.q)) - kd * np.array(state.dq)
        ctrl.writeOnce(fr.Torques(tau.tolist()))
    done = fr.Torques([0.0] * 7)
    done.motion_finished = True
    ctrl.writeOnce(done)
    w = np.diff(t)
    if missed <= MAX_MISSED_FRACTION * PROBE_TICKS and w.mean() <= MAX_MEAN_PERIOD_S:
        return None
    load = os.getloadavg()[0]
    return (f"this machine does not hold the robot's 1 kHz now: {missed} of {PROBE_TICKS} "
            f"cycles missed, wall-clock period mean {w.mean() * 1e3:.2f} ms (p99 "
            f"{np.percentile(w, 99) * 1e3:.2f} ms), load average {load:.1f} on "
            f"{os.cpu_count()} cores")
