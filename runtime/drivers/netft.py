"""An ATI Net F/T force/torque sensor over RDT (Raw Data Transfer), and a stand-in server.

The protocol (ATI's RDT, as its own NetFTSensor sample implements it; network byte
order throughout):

- the client sends an 8-byte **request** to UDP port 49152: uint16 header 0x1234,
  uint16 command (0 stop, 2 start real-time high-speed streaming, 0x42 set the software
  bias), uint32 sample count (0 = stream until stopped);
- the sensor answers with 36-byte **records**: uint32 rdt_sequence (+1 per datagram),
  uint32 ft_sequence (the box's internal sample number), uint32 status (0 = healthy;
  bits name saturation and other faults), then six int32 counts Fx Fy Fz Tx Ty Tz.

Counts become newtons and newton-metres divided by counts-per-force and
counts-per-torque. These are per configuration on the box (``cfgcpf``, ``cfgcpt`` in
``http://HOST/netftapi2.xml``, with the units ``scfgfu``, ``scfgtu``): 1,000,000 is the
common value with N and N·m units and the default here, not a universal one — read
yours from the box.

``NetFTClient`` reads the stream in its own thread and keeps the latest sample with
its arrival time, so a servo tick takes ``poll()`` (what has arrived, without waiting)
and ``fresh(max_age_s)`` refuses a stale one. A datagram is accepted only if it comes from
the sensor's address and port, is 36 bytes long, and advances ``rdt_sequence``
(modulo 2³², by at most ``max_sequence_jump``): strays, replays, reordered and
implausibly far-ahead records are dropped and counted (``NetFTStats``). UDP carries
no authentication: a forger on the sensor's own address who guesses the next number
can still inject one record; one far ahead is dropped, and one that stops the real
stream being accepted leaves the sensor stale, which ``fresh`` reports.

``RdtServer`` is the other end (a fake sensor for tests; the test harness streams a
simulated sensor through it): it answers requests and sends a record per
``publish(wrench)``.
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from runtime.errors import CosmosError

RDT_PORT = 49152
RDT_HEADER = 0x1234
REQUEST = struct.Struct(">HHI")
"""The 8-byte request: header, command, sample count."""
RECORD = struct.Struct(">III6i")
"""The 36-byte record: rdt_sequence, ft_sequence, status, Fx Fy Fz Tx Ty Tz counts."""
DEFAULT_COUNTS_PER_UNIT = 1_000_000.0
"""Counts per N and per N·m: the common setting (check ``cfgcpf``/``cfgcpt``)."""
_SEQ_MOD = 1 << 32


class Command(IntEnum):
    """RDT request commands."""

    STOP = 0x0000
    START_REALTIME = 0x0002
    """Real-time high-speed streaming: one record per datagram, at the box's RDT rate."""
    START_BUFFERED = 0x0003
    START_MULTI_UNIT = 0x0004
    RESET_THRESHOLD_LATCH = 0x0041
    SET_SOFTWARE_BIAS = 0x0042


class NetFTError(CosmosError):
    """The sensor cannot be used: a bad address, no data, a stale or faulted sample."""


def encode_request(command: int, count: int = 0) -> bytes:
    """The 8-byte request datagram."""
    return REQUEST.pack(RDT_HEADER, int(command), int(count))


def decode_request(data: bytes) -> tuple[int, int]:
    """(command, count) of a request datagram; NetFTError if it is not one."""
    if len(data) != REQUEST.size:
        raise NetFTError(f"an RDT request is {REQUEST.size} bytes, got {len(data)}")
    header, command, count = REQUEST.unpack(data)
    if header != RDT_HEADER:
        raise NetFTError(f"an RDT request starts with 0x{RDT_HEADER:04x}, got 0x{header:04x}")
    return command, count


def encode_record(rdt_sequence: int, ft_sequence: int, status: int,
                  counts: tuple[int, int, int, int, int, int]) -> bytes:
    """The 36-byte record datagram (sequence numbers taken modulo 2³²)."""
    return RECORD.pack(rdt_sequence % _SEQ_MOD, ft_sequence % _SEQ_MOD, status, *counts)


def to_counts(wrench: np.ndarray, counts_per_force: float = DEFAULT_COUNTS_PER_UNIT,
              counts_per_torque: float = DEFAULT_COUNTS_PER_UNIT
              ) -> tuple[int, int, int, int, int, int]:
    """(6,) N and N·m → the six int32 counts (rounded, clipped to int32)."""
    scale = (counts_per_force,) * 3 + (counts_per_torque,) * 3
    lim = (1 << 31) - 1
    c = [max(-lim - 1, min(lim, round(float(v) * s))) for v, s in zip(wrench, scale,
                                                                       strict=True)]
    return (c[0], c[1], c[2], c[3], c[4], c[5])


class Sample:
    """One accepted record: the wrench as the box sends it (sensor frame; N, N·m; the
    load on the sensor, torques about its origin, after the box's own bias and tool
    transform), its numbers, and when it arrived (``time.monotonic()``, s). Immutable
    once made (safe to hand between threads); the wrench is scaled from the counts on
    first use (a servo tick takes the newest of several)."""

    __slots__ = ("_scale", "_wrench", "counts", "ft_sequence", "rdt_sequence", "status",
                 "t_rx_s")

    def __init__(self, counts: tuple[int, ...], scale: np.ndarray, rdt_sequence: int,
                 ft_sequence: int, status: int, t_rx_s: float) -> None:
        self.counts = counts
        self._scale = scale
        self._wrench: np.ndarray | None = None
        self.rdt_sequence = rdt_sequence
        self.ft_sequence = ft_sequence
        self.status = status
        self.t_rx_s = t_rx_s

    @property
    def wrench(self) -> np.ndarray:
        """(6,) N, N·m (a read-only array)."""
        w = self._wrench
        if w is None:
            w = np.array(self.counts, dtype=float)
            w *= self._scale
            w.flags.writeable = False
            self._wrench = w
        return w

    def __repr__(self) -> str:
        return (f"Sample(rdt_sequence={self.rdt_sequence}, ft_sequence={self.ft_sequence}, "
                f"status={self.status}, wrench={self.wrench.tolist()})")


@dataclass
class NetFTStats:
    """What the reader thread saw. Every datagram is counted once: accepted, or
    dropped for one reason (``lost`` counts records skipped in the sequence)."""

    accepted: int = 0
    foreign: int = 0
    """From another address or port than the sensor's (strays, forgeries)."""
    out_of_sequence: int = 0
    """From the sensor's address but not after the last accepted record: replays,
    reordering, or implausibly far ahead."""
    malformed: int = 0
    """Not 36 bytes."""
    lost: int = 0
    """Records never seen: gaps in rdt_sequence between accepted ones."""
    status_errors: int = 0
    """Accepted records whose status word was not 0."""
    rate_hz: float = 0.0
    """Accepted records per second over the latest measuring window."""

    @property
    def dropped(self) -> int:
        return self.foreign + self.out_of_sequence + self.malformed


class NetFTClient:
    """A Net F/T streaming over RDT, read in a thread of its own.

    ``start()`` resolves ``host``, sends the start request from a socket of its own and
    starts the reader; ``stop()`` sends the stop request and joins it (also the context
    manager's exit). ``latest()`` is the newest accepted sample (or None), ``poll()`` the
    same after taking in what has just arrived (what a servo tick calls), ``fresh()``
    refuses a sample older than ``max_age_s``; ``stats`` counts every datagram.
    ``max_sequence_jump``: a record further ahead than this many (1.4 s at the box's
    top rate, 7 kHz, by default) is dropped as implausible.
    """

    def __init__(self, host: str, port: int = RDT_PORT, *,
                 counts_per_force: float = DEFAULT_COUNTS_PER_UNIT,
                 counts_per_torque: float = DEFAULT_COUNTS_PER_UNIT,
                 max_sequence_jump: int = 10_000, rate_window_s: float = 0.5) -> None:
        for name, v in (("counts per force", counts_per_force),
                        ("counts per torque", counts_per_torque)):
            if not (math.isfinite(v) and v > 0):
                raise NetFTError(f"{name} must be a number > 0, got {v}")
        if not 0 < port < 65536:
            raise NetFTError(f"port must be in 1..65535, got {port}")
        self.host, self.port = host, port
        self.counts_per_force, self.counts_per_torque = counts_per_force, counts_per_torque
        self.max_sequence_jump = max_sequence_jump
        self.rate_window_s = rate_window_s
        self.stats = NetFTStats()
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._running = False
        self._latest: Sample | None = None
        self._peer: tuple[str, int] = ("", 0)
        self._first = threading.Event()
        self._lock = threading.Lock()
        self._last_seq: int | None = None
        self._scale = np.ones(6)
        self._rate_t0, self._rate_n0 = 0.0, 0
        self._reading = threading.Event()
        self._reading.set()
        self._rx = bytearray(64)  # a datagram longer than a record is malformed anyway

    # -- life cycle ---------------------------------------------------------------------

    def start(self) -> None:
        """Resolve the sensor, send the start request and start the reader thread."""
        if self._running:
            return
        try:
            infos = socket.getaddrinfo(self.host, self.port, socket.AF_INET, socket.SOCK_DGRAM)
        except (socket.gaierror, UnicodeError) as e:
            raise NetFTError(f"netft://{self.host}: cannot resolve the sensor's address "
                             f"({e})") from None
        ip = str(infos[0][4][0])
        self._peer = (ip, self.port)
        # Not connect()ed: the kernel would then drop strays silently; we count them.
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("0.0.0.0", 0))
        sock.setblocking(False)  # every receive drains what has arrived, under the lock
        self._sock = sock
        self._last_seq = None
        self._scale = np.array([1.0 / self.counts_per_force] * 3
                               + [1.0 / self.counts_per_torque] * 3)
        self._rate_t0, self._rate_n0 = time.monotonic(), 0
        self._running = True
        self._thread = threading.Thread(target=self._read, name=f"netft-{self.host}",
                                        daemon=True)
        self._thread.start()
        self._send(Command.START_REALTIME, 0)

    def stop(self) -> None:
        """Send the stop request, end the reader, close the socket."""
        if not self._running:
            return
        with contextlib.suppress(OSError):  # the sensor may be gone: stopping must not fail
            self._send(Command.STOP, 0)
        self._running = False
        self._reading.set()  # a paused reader wakes to end
        if self._thread is not None:
            self._thread.join()
        with self._lock:
            if self._sock is not None:
                self._sock.close()
            self._sock = None

    def pause(self) -> None:
        """The reader thread waits (holding neither the lock nor the interpreter) until
        ``resume``: a real-time loop that calls ``poll()`` every tick takes in what arrives
        itself, and no other thread competes with it for the interpreter."""
        self._reading.clear()

    def resume(self) -> None:
        self._reading.set()

    def __enter__(self) -> NetFTClient:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def bias(self) -> None:
        """Ask the box to zero its reading at the present load (RDT command 0x42)."""
        self._send(Command.SET_SOFTWARE_BIAS, 0)

    def _send(self, command: Command, count: int) -> None:
        if self._sock is None:
            raise NetFTError(f"netft://{self.host}: not started")
        self._sock.sendto(encode_request(command, count), self._peer)

    @property
    def local_address(self) -> tuple[str, int]:
        """The (host, port) records must be sent to (the socket's own)."""
        if self._sock is None:
            raise NetFTError(f"netft://{self.host}: not started")
        host, port = self._sock.getsockname()[:2]
        return str(host), int(port)

    @property
    def url(self) -> str:
        return f"netft://{self.host}" + ("" if self.port == RDT_PORT else f":{self.port}")

    # -- what a tick reads --------------------------------------------------------------

    def latest(self) -> Sample | None:
        """The newest accepted sample (an immutable object: safe from any thread)."""
        return self._latest

    def poll(self) -> Sample | None:
        """Take in, in the caller's thread, what has arrived but the reader thread has
        not yet handled; then ``latest()``. A servo tick calls it so that its sample
        does not depend on when the scheduler last ran the reader (on a loaded machine,
        milliseconds)."""
        with self._lock:
            if self._sock is not None:
                self._drain()
        return self._latest

    def age_s(self, now_s: float | None = None) -> float:
        """Seconds since the newest accepted sample arrived (inf before the first)."""
        s = self._latest
        if s is None:
            return math.inf
        return (time.monotonic() if now_s is None else now_s) - s.t_rx_s

    def fresh(self, max_age_s: float, now_s: float | None = None) -> Sample:
        """The newest sample (after ``poll()``) if it arrived within ``max_age_s`` and
        its status is 0; NetFTError (naming the age, or the status word) otherwise."""
        s = self.poll()
        if s is None:
            raise NetFTError(f"{self.url}: no sample received")
        age = (time.monotonic() if now_s is None else now_s) - s.t_rx_s
        if age > max_age_s:
            raise NetFTError(f"{self.url}: stale, the newest sample is {age * 1e3:.1f} ms "
                             f"old (limit {max_age_s * 1e3:.1f} ms)")
        if s.status != 0:
            raise NetFTError(f"{self.url}: the sensor reports status 0x{s.status:08x} "
                             "(saturation or a fault; see the box's web page)")
        return s

    def wait_first(self, timeout_s: float) -> Sample:
        """Block until the first sample is accepted; NetFTError after ``timeout_s``."""
        if not self._first.wait(timeout_s):
            raise NetFTError(f"{self.url}: no data within {timeout_s:g} s (is the sensor "
                             f"on, at this address, and its RDT port {self.port} open?)")
        s = self._latest
        assert s is not None
        return s

    # -- the reader thread --------------------------------------------------------------

    def _read(self) -> None:
        sock = self._sock
        assert sock is not None
        while self._running:
            if not self._reading.is_set():
                self._reading.wait()  # paused: no timeout, no wake-up (stop() sets it)
                continue
            try:
                ready, _, _ = select.select([sock], [], [], 0.05)  # 50 ms: stop() is seen
            except (OSError, ValueError):
                break  # the socket was closed under us
            if ready:
                with self._lock:
                    self._drain()

    def _drain(self) -> None:
        """Handle every datagram waiting on the socket (the caller holds the lock: the
        reader thread and ``poll`` never interleave, so arrival order is kept)."""
        sock, st, peer = self._sock, self.stats, self._peer
        assert sock is not None
        recv, buf, unpack, size = sock.recvfrom_into, self._rx, RECORD.unpack_from, RECORD.size
        while True:
            try:
                n, addr = recv(buf)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # closed
            now = time.monotonic()
            if addr[0] != peer[0] or addr[1] != peer[1]:
                st.foreign += 1
                continue
            if n != size:
                st.malformed += 1
                continue
            rdt, ft, status, *counts = unpack(buf)
            if self._last_seq is not None:
                step = (rdt - self._last_seq) % _SEQ_MOD
                if step == 0 or step > self.max_sequence_jump:
                    st.out_of_sequence += 1
                    continue
                st.lost += step - 1
            self._last_seq = rdt
            if status != 0:
                st.status_errors += 1
            self._latest = Sample(tuple(counts), self._scale, rdt, ft, status, now)
            st.accepted += 1
            if st.accepted == 1:
                self._first.set()
            if now - self._rate_t0 >= self.rate_window_s:
                st.rate_hz = (st.accepted - self._rate_n0) / (now - self._rate_t0)
                self._rate_t0, self._rate_n0 = now, st.accepted


class RdtServer:
    """A stand-in Net F/T: answers RDT requests on ``(host, port)`` (port 0: any free
    one; ``address`` says which) and, while a client streams, sends it one record per
    ``publish(wrench)``. ``send_raw`` sends any datagram from the sensor's socket (tests
    use it for replays and malformed records)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *,
                 counts_per_force: float = DEFAULT_COUNTS_PER_UNIT,
                 counts_per_torque: float = DEFAULT_COUNTS_PER_UNIT) -> None:
        self.counts_per_force = counts_per_force
        self.counts_per_torque = counts_per_torque
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, port))
        self._sock.settimeout(0.05)
        self._client: tuple[str, int] | None = None
        self._rdt_seq = 0
        self._ft_seq = 0
        self._bias = np.zeros(6)
        self._wrench = np.zeros(6)
        self._lock = threading.Lock()
        self._running = True
        self.requests: list[tuple[int, int]] = []
        """Every (command, count) received, in order."""
        self._thread = threading.Thread(target=self._serve, name="rdt-server", daemon=True)
        self._thread.start()

    @property
    def address(self) -> tuple[str, int]:
        host, port = self._sock.getsockname()[:2]
        return str(host), int(port)

    @property
    def streaming(self) -> bool:
        return self._client is not None

    def publish(self, wrench: np.ndarray, status: int = 0) -> bool:
        """Send one record of ``wrench`` (6,) (N, N·m, less the bias) to the streaming
        client; False (nothing sent) when no client streams."""
        with self._lock:
            self._wrench = np.asarray(wrench, dtype=float).copy()
            client = self._client
            if client is None:
                return False
            self._rdt_seq += 1
            self._ft_seq += 1
            data = encode_record(self._rdt_seq, self._ft_seq, status, to_counts(
                self._wrench - self._bias, self.counts_per_force, self.counts_per_torque))
        try:
            self._sock.sendto(data, client)
        except OSError:
            return False
        return True

    def send_raw(self, data: bytes, to: tuple[str, int] | None = None) -> None:
        """Send ``data`` from the sensor's socket (to the streaming client by default)."""
        dest = to if to is not None else self._client
        if dest is None:
            raise NetFTError("no client is streaming")
        self._sock.sendto(data, dest)

    @property
    def sequence(self) -> int:
        """The rdt_sequence of the latest record sent."""
        return self._rdt_seq

    def close(self) -> None:
        self._running = False
        self._thread.join()
        self._sock.close()

    def __enter__(self) -> RdtServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _serve(self) -> None:
        while self._running:
            try:
                data, addr = self._sock.recvfrom(64)
            except TimeoutError:
                continue
            except OSError:
                break
            try:
                command, count = decode_request(data)
            except NetFTError:
                continue
            self.requests.append((command, count))
            with self._lock:
                if command == Command.STOP:
                    self._client = None
                elif command == Command.SET_SOFTWARE_BIAS:
                    self._bias = self._wrench.copy()
                elif command in (Command.START_REALTIME, Command.START_BUFFERED):
                    # A new stream numbers its records from 1 again.
                    self._client = (str(addr[0]), int(addr[1]))
                    self._rdt_seq = 0
