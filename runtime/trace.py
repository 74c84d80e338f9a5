"""The per-servo-tick record of a run, in preallocated, chunk-grown numpy columns.

Columns (SI, base frame; forces are those the tool exerts on the environment):

    t                      s, simulated time of the tick
    x y z                  tool tip position estimate, m
    rx ry rz               tool orientation as roll, pitch, yaw about the base
                           x, y, z axes (R = Rz(yaw) Ry(pitch) Rx(roll)), rad
    vx vy vz               tool tip velocity, m/s
    fx fy fz tx ty tz      sensed force (N) and torque (N·m)
    fx_d … tz_d            desired force and torque (only the force-controlled part)
    phase                  0 free, 1 impact, 2 force
    line                   the script line that was running (0: none)
    saturated              1 if a torque hit its actuator limit on this tick
    q1 … qn                joint angles, rad (n: the arm's joint count; the PUMA's 6)

and, appended after q1 … qn when the run has a frame that follows the task
(``frame force normal``...; ``Trace.enable_frames``), the frames running on the tick as
unit vectors in the base frame:

    xf_x xf_y xf_z         the force frame's x axis (row 0 of S_f)
    zf_x zf_y zf_z         the force frame's z axis (row 2 of S_f)
    xt_x xt_y xt_z         the torque frame's x axis (row 0 of S_τ)
    zt_x zt_y zt_z         the torque frame's z axis (row 2 of S_τ)

(y = z × x). Rows recorded before the columns were enabled (an earlier statement of a
REPL session) hold NaN there.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from runtime.instructions import Phase

COLUMNS: tuple[str, ...] = (
    "t",
    "x", "y", "z",
    "rx", "ry", "rz",
    "vx", "vy", "vz",
    "fx", "fy", "fz", "tx", "ty", "tz",
    "fx_d", "fy_d", "fz_d", "tx_d", "ty_d", "tz_d",
    "phase", "line", "saturated",
    "q1", "q2", "q3", "q4", "q5", "q6",
)  # fmt: skip
INDEX: dict[str, int] = {name: i for i, name in enumerate(COLUMNS)}
FRAME_COLUMNS: tuple[str, ...] = (
    "xf_x", "xf_y", "xf_z", "zf_x", "zf_y", "zf_z",
    "xt_x", "xt_y", "xt_z", "zt_x", "zt_y", "zt_z",
)  # fmt: skip
"""The columns of the frames that follow the task (appended: ``Trace.enable_frames``)."""
PHASE_CODE: dict[Phase, int] = {Phase.FREE: 0, Phase.IMPACT: 1, Phase.FORCE: 2}
UNITS: dict[str, str] = {
    **{c: "s" for c in ("t",)},
    **{c: "m" for c in ("x", "y", "z")},
    **{c: "rad" for c in ("rx", "ry", "rz", "q1", "q2", "q3", "q4", "q5", "q6")},
    **{c: "m/s" for c in ("vx", "vy", "vz")},
    **{c: "N" for c in ("fx", "fy", "fz", "fx_d", "fy_d", "fz_d")},
    **{c: "N*m" for c in ("tx", "ty", "tz", "tx_d", "ty_d", "tz_d")},
    **{c: "" for c in ("phase", "line", "saturated")},
    **{c: "" for c in FRAME_COLUMNS},
}

_NCOL = len(COLUMNS)
_Q0 = INDEX["q1"]


def columns_for(n_joints: int) -> tuple[str, ...]:
    """The trace's columns for an n-joint arm (``COLUMNS`` is the 6-joint PUMA's)."""
    return COLUMNS[:_Q0] + tuple(f"q{i}" for i in range(1, n_joints + 1))


class Trace:
    """Rows appended by ``record`` (cheap: a handful of slice copies into a
    preallocated block that doubles when full). Columns by name: ``trace["fz"]``;
    ``n_joints`` columns q1 … qn."""

    def __init__(self, capacity: int = 16384, n_joints: int = 6, *,
                 robot: str = "puma560") -> None:  # fmt: skip
        self.robot = robot
        """The arm's name (``runtime.robots``) the rows were recorded on."""
        self.names: tuple[str, ...] = columns_for(n_joints)
        self.index: dict[str, int] = {name: i for i, name in enumerate(self.names)}
        self._ncol = len(self.names)
        self._q_end = _Q0 + n_joints
        self._f0 = self._q_end
        # The frames are recorded on every tick and shown from ``enable_frames`` on: a
        # session that meets its first following frame late (the REPL) then shows the
        # rows a run of the whole script shows.
        self._width = self._ncol + len(FRAME_COLUMNS)
        self._data = np.zeros((max(capacity, 16), self._width))
        self._n = 0
        self.frames = False
        """The frame columns (``FRAME_COLUMNS``) are shown (``enable_frames``)."""

    def __len__(self) -> int:
        return self._n

    def clear(self) -> None:
        self._n = 0

    def reserve(self, rows: int) -> None:
        """Room for ``rows`` more rows, its memory touched now: a real-time loop's
        ``record`` then neither grows the block nor meets a page fault (on a virtual
        machine, the first touch of a fresh huge page took 2.5 ms)."""
        need = self._n + int(rows)
        if need > self._data.shape[0]:
            new = np.empty((need, self._width))
            new[: self._n] = self._data[: self._n]
            self._data = new
        self._data[self._n:].fill(0.0)

    def _grow(self) -> None:
        new = np.zeros((2 * self._data.shape[0], self._width))
        new[: self._n] = self._data[: self._n]
        self._data = new

    def record(
        self,
        t_s: float,
        x_m: np.ndarray,
        rpy_rad: tuple[float, float, float],
        v_m_s: np.ndarray,
        F_s: np.ndarray,
        F_d: np.ndarray,
        phase_code: int,
        line: int,
        saturated: bool,
        q_rad: np.ndarray,
    ) -> None:
        """Append one tick (v_m_s: the first 3 entries are used; F_s, F_d: (6,))."""
        if self._n == self._data.shape[0]:
            self._grow()
        row = self._data[self._n]
        row[0] = t_s
        row[1:4] = x_m
        row[4:7] = rpy_rad
        row[7:10] = v_m_s[:3]
        row[10:16] = F_s
        row[16:22] = F_d
        row[22] = phase_code
        row[23] = line
        row[24] = saturated
        row[_Q0:self._q_end] = q_rad
        self._n += 1

    def enable_frames(self) -> None:
        """Show the frame columns (``FRAME_COLUMNS``), the rows so far included."""
        if self.frames:
            return
        self.names = self.names + FRAME_COLUMNS
        self.index = {name: i for i, name in enumerate(self.names)}
        self._ncol = len(self.names)
        self.frames = True

    def record_frames(self, task_rotation: np.ndarray) -> None:
        """The frames of the tick just recorded: ``Spec.task_rotation`` (6×6, rows the
        task axes in the base frame)."""
        row = self._data[self._n - 1]
        j = self._f0
        row[j:j + 3] = task_rotation[0, :3]
        row[j + 3:j + 6] = task_rotation[2, :3]
        row[j + 6:j + 9] = task_rotation[3, 3:]
        row[j + 9:j + 12] = task_rotation[5, 3:]

    def array(self, start: int = 0) -> np.ndarray:
        """The rows recorded so far from ``start`` (a view, rows × len(self.names))."""
        return self._data[start : self._n, : self._ncol]

    def column(self, name: str, start: int = 0) -> np.ndarray:
        """One column by name (a view)."""
        try:
            j = self.index[name]
        except KeyError:
            raise KeyError(f"no trace column {name!r}; columns: {', '.join(self.names)}") from None
        return self._data[start : self._n, j]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.column(name)

    def columns(self, *names: str, start: int = 0) -> dict[str, np.ndarray]:
        return {n: self.column(n, start) for n in names}

    def to_csv(self, path: str | Path, start: int = 0) -> None:
        """Write the trace as CSV: a header of bare column names (``t, x, y, z, …``; the
        units are SI, base frame, listed in ``UNITS`` and docs/run.md), one row a tick."""
        header = list(self.names)
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            ints = {INDEX["phase"], INDEX["line"], INDEX["saturated"]}
            for row in self.array(start):
                w.writerow(
                    [str(int(v)) if j in ints else repr(float(v)) for j, v in enumerate(row)]
                )

    @staticmethod
    def read_csv(path: str | Path) -> dict[str, np.ndarray]:
        """Columns of a CSV written by ``to_csv``, by bare name."""
        with open(path, newline="") as fh:
            r = csv.reader(fh)
            header = [h.split("[")[0] for h in next(r)]
            rows = np.array([[float(v) for v in row] for row in r]).reshape(-1, len(header))
        return {h: rows[:, j] for j, h in enumerate(header)}
