"""The per-tick trace: recording, growth, columns, CSV."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from runtime.instructions import Phase
from runtime.trace import COLUMNS, PHASE_CODE, Trace


def fill(tr: Trace, n: int) -> None:
    for k in range(n):
        tr.record(
            k * 1e-3,
            np.array([k, 2.0 * k, 3.0 * k]),
            (0.1, 0.2, 0.3),
            np.array([1.0, 2.0, 3.0, 9.0, 9.0, 9.0]),
            np.arange(6.0) + k,
            -np.arange(6.0),
            PHASE_CODE[Phase.FORCE],
            7,
            k % 2 == 0,
            np.full(6, 0.5),
        )


def test_columns_are_the_documented_ones() -> None:
    assert COLUMNS[:7] == ("t", "x", "y", "z", "rx", "ry", "rz")
    assert {"fx", "fz_d", "tz_d", "phase", "line", "saturated", "q1", "q6"} <= set(COLUMNS)
    assert len(COLUMNS) == len(set(COLUMNS)) == 31


def test_record_grows_past_its_capacity_and_keeps_every_row() -> None:
    tr = Trace(capacity=16)
    fill(tr, 1000)
    assert len(tr) == 1000
    np.testing.assert_array_equal(tr["x"], np.arange(1000.0))
    np.testing.assert_array_equal(tr["z"], 3.0 * np.arange(1000.0))
    np.testing.assert_array_equal(tr["vz"], 3.0)  # only the linear velocity is kept
    np.testing.assert_array_equal(tr["fz"], np.arange(1000.0) + 2)
    np.testing.assert_array_equal(tr["tz_d"], -5.0)
    assert tr["saturated"].sum() == 500
    assert set(tr["phase"]) == {2.0} and set(tr["line"]) == {7.0}
    assert tr.column("t", start=990)[0] == pytest.approx(0.99)
    assert tr.array().shape == (1000, len(COLUMNS))


def test_unknown_column_names_the_choices() -> None:
    tr = Trace()
    with pytest.raises(KeyError, match="fz_d"):
        tr["force"]


def test_csv_round_trip(tmp_path: Path) -> None:
    tr = Trace()
    fill(tr, 25)
    path = tmp_path / "run.csv"
    tr.to_csv(path)
    header = path.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "x", "y", "z"] and "fz" in header and "tx" in header
    assert "phase" in header and "q1" in header
    back = Trace.read_csv(path)
    for name in COLUMNS:
        np.testing.assert_array_equal(back[name], tr[name])  # repr() keeps every bit


def test_clear_starts_over() -> None:
    tr = Trace()
    fill(tr, 10)
    tr.clear()
    assert len(tr) == 0
    fill(tr, 3)
    np.testing.assert_array_equal(tr["x"], [0.0, 1.0, 2.0])


def test_joint_columns_follow_the_arm(tmp_path: Path) -> None:
    tr = Trace(n_joints=7, robot="panda")
    assert tr.names[-7:] == tuple(f"q{i}" for i in range(1, 8)) and "q8" not in tr.names
    assert tr.names[: len(COLUMNS) - 6] == COLUMNS[:-6]
    z6 = np.zeros(6)
    tr.record(0.1, np.ones(3), (0.0, 0.0, 0.0), np.zeros(3), z6, z6, 0, 1, False,
              np.arange(7.0))
    assert list(tr["q7"]) == [6.0] and tr.robot == "panda"
    path = tmp_path / "t.csv"
    tr.to_csv(path)
    assert list(Trace.read_csv(path)["q7"]) == [6.0]
