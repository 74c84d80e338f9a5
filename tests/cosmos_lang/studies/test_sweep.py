"""cosmos sweep: axes, sampling, the engines (bit-identical figures), resume, failed rows."""

from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from cosmos_lang import cli
from cosmos_lang.studies import sweep as sw

SCRIPT = """let press = -20oz
contact z at -2in/s with damping for 0.05s
force z press for 0.1s
"""


@pytest.fixture()
def script(tmp_path: Path) -> Path:
    f = tmp_path / "press.cos"
    f.write_text(SCRIPT)
    return f


def _spec(script: Path, **params: Any) -> sw.SweepSpec:
    return sw.make_spec(str(script), params or {"press": "-10oz,-30oz", "kf": "2..8:2"})


def test_axis_values(script: Path) -> None:
    lets = ["press"]
    assert sw.parse_axis("kf", "1..10:4", lets).values == (1.0, 4.0, 7.0, 10.0)
    assert sw.parse_axis("seed", "0..3", lets).values == (0, 1, 2, 3)
    assert sw.parse_axis("kf", "1..100:3:log", lets).values == pytest.approx((1.0, 10.0, 100.0))
    assert sw.parse_axis("press", "-10oz..-30oz:3", lets).values == ("-10oz", "-20oz", "-30oz")
    assert sw.parse_axis("servo_rate", "200Hz,500", lets).values == (200.0, 500.0)
    assert sw.parse_axis("sensor", "wrist,finger", lets).values == ("wrist", "finger")
    assert sw.parse_axis("let.press", ["-1N"], lets).is_let


@pytest.mark.parametrize(("name", "value", "words"), [
    ("kff", "1,2", "no such axis (did you mean 'kf'?)"),
    ("pres", "1N", "did you mean 'press'?"),
    ("seed", "0.5,1", "not a whole number"),
    ("servo_rate", "-5", "must be > 0"),
    ("servo_rate", "500N", "servo rate, Hz is in Hz"),
    ("sensor", "wirst", "did you mean 'wrist'?"),
    ("kf", "1..x", "not a number"),
    ("kf", "1..5:0", "the count"),
    ("kf", "1,1", "repeats a value"),
    ("press", "-30", "bare number"),
    ("press", "3in", "a length"),
])
def test_bad_axes_are_user_errors_before_anything_runs(script: Path, name: str, value: str,
                                                       words: str) -> None:
    with pytest.raises(sw.SweepError) as e:
        sw.make_spec(str(script), {name: value})
    assert words in str(e.value)


def test_grid_and_random_sampling(script: Path) -> None:
    g = _spec(script)
    assert [p["press"] for p in g.points()] == ["-10oz", "-10oz", "-30oz", "-30oz"]
    r1 = sw.make_spec(str(script), {"kf": "1..10", "press": "-10oz..-30oz"}, sample="random",
                      runs=5, sample_seed=3)
    r2 = sw.make_spec(str(script), {"kf": "1..10", "press": "-10oz..-30oz"}, sample="random",
                      runs=5, sample_seed=3)
    assert r1.points() == r2.points() and len(r1.points()) == 5
    for p in r1.points():
        assert 1 <= float(p["kf"]) <= 10 and str(p["press"]).endswith("oz")
    with pytest.raises(sw.SweepError, match="number of runs"):
        sw.make_spec(str(script), {"kf": "1..2"}, sample="random")


def _rows(out: Path) -> list[dict[str, str]]:
    rows = sorted(sw.read_csv(out / "results.csv"), key=lambda r: int(r["run"]))
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


@pytest.mark.slow
def test_pool_and_serial_give_bit_identical_figures_and_resume(script: Path,
                                                               tmp_path: Path) -> None:
    spec = _spec(script)
    a = sw.run_sweep(spec, tmp_path / "a", workers=2)
    b = sw.run_sweep(spec, tmp_path / "b", workers=0)
    assert a.ran == b.ran == 4 and a.statuses["ok"] == 4
    assert _rows(tmp_path / "a") == _rows(tmp_path / "b")
    assert float(_rows(tmp_path / "a")[0]["error_N"]) > 0
    for f in ("sweep.json", "script.cos", "versions.json"):
        assert (tmp_path / "a" / f).exists()
    assert (tmp_path / "a" / "script.cos").read_text() == SCRIPT
    again = sw.run_sweep(spec, tmp_path / "a", workers=2)
    assert again.ran == 0 and again.skipped == 4
    history = json.loads((tmp_path / "a" / "versions.json").read_text())
    assert len(history) == 2 and "mujoco" in history[0] and "started_utc" in history[1]
    # an interrupted sweep: drop the last two rows, the same command does only those
    lines = (tmp_path / "a" / "results.csv").read_text().splitlines(keepends=True)
    (tmp_path / "a" / "results.csv").write_text("".join(lines[:3]))
    resumed = sw.run_sweep(spec, tmp_path / "a", workers=0)
    assert resumed.ran == 2 and resumed.skipped == 2
    assert _rows(tmp_path / "a") == _rows(tmp_path / "b")


def test_another_sweep_in_the_folder_is_refused(script: Path, tmp_path: Path) -> None:
    sw.run_sweep(sw.make_spec(str(script), {"press": ["-10oz"]}), tmp_path / "o", workers=0)
    with pytest.raises(sw.SweepError, match="holds another sweep"):
        sw.run_sweep(sw.make_spec(str(script), {"press": ["-20oz"]}), tmp_path / "o")


def test_soft_timeout_is_a_failed_row(script: Path) -> None:
    script.write_text(SCRIPT + "force z press for 20s\n")
    spec = sw.make_spec(str(script), {"press": ["-10oz"]}, timeout_s=0.05)
    (task,) = sw.tasks_of(spec)
    row = sw.execute(task)
    assert row["status"] == "timeout" and "time-out" in row["message"]


def crash_on_odd(task: sw.Task) -> dict[str, Any]:
    """A runner whose worker dies on odd runs and hangs on run 2 (module level: picklable)."""
    if task.index % 2 == 1:
        os._exit(7)
    if task.index == 2:
        time.sleep(60)
    return sw.execute(task)


@pytest.mark.slow
def test_a_crash_or_a_hang_is_a_failed_row_not_a_lost_sweep(script: Path) -> None:
    spec = sw.make_spec(str(script), {"seed": "0..4"}, timeout_s=1.0)
    rows: list[dict[str, Any]] = []
    sw.run_local(sw.tasks_of(spec), rows.append, workers=2, runner=crash_on_odd,
                 hard_kill_grace_s=0.5)
    status = {r["run"]: r["status"] for r in rows}
    assert status == {0: "ok", 1: "crashed", 2: "timeout", 3: "crashed", 4: "ok"}
    assert "exit code 7" in next(r for r in rows if r["run"] == 1)["message"]


def _unreadable() -> None:
    raise TypeError("this row cannot be read")


class _Unreadable:
    """Pickles in the worker, fails to unpickle here: pebble gives up on the whole pool."""

    def __reduce__(self) -> tuple[Any, tuple[()]]:
        return (_unreadable, ())


def unreadable_on_1(task: sw.Task) -> dict[str, Any]:
    """A runner whose run 1 hands back a row that cannot be read (module level: picklable)."""
    if task.index == 1:
        return {"row": _Unreadable()}
    return {"run": task.index, "run_id": task.run_id, "status": "ok", "wall_s": 0.0}


@pytest.mark.slow
def test_a_pool_that_breaks_is_replaced_and_only_its_culprit_fails(script: Path) -> None:
    spec = sw.make_spec(str(script), {"seed": "0..5"})
    rows: list[dict[str, Any]] = []
    sw.LocalPool(workers=2, runner=unreadable_on_1).run(sw.tasks_of(spec), rows.append)
    status = {r["run"]: r["status"] for r in rows}
    assert status == {0: "ok", 1: "crashed", 2: "ok", 3: "ok", 4: "ok", 5: "ok"}
    assert "pool broke" in next(r for r in rows if r["run"] == 1)["message"]


def test_engines_by_name() -> None:
    assert isinstance(sw.engine("serial"), sw.Serial)
    assert sw.engine("pool", workers=3) == sw.LocalPool(workers=3)
    assert isinstance(sw.engine_for(workers=0), sw.Serial)
    assert sw.engine_for(ray="auto", batch=4) == sw.Ray("auto", 4)
    with pytest.raises(sw.SweepError, match="did you mean 'pool'"):
        sw.engine("pol")


def test_the_fork_servers_preload_names_modules() -> None:
    import importlib.util

    for name in sw.PRELOAD:
        assert importlib.util.find_spec(name) is not None, name


def test_cli_sweep_writes_results_summary_and_plot(script: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    code = cli.main(["sweep", str(script), "--param", "press=-10oz,-30oz", "--param",
                     "kf=2,8", "--workers", "0", "--out", str(out), "--plot", "rise_s",
                     "--set", "noise=0.01", "--rank", "error_N"])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "4 runs: ok 4" in text and "best" in text and "worst" in text
    assert (out / "rise_s.png").stat().st_size > 1000
    assert json.loads((out / "sweep.json").read_text())["fixed"] == {"noise": 0.01}
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["run", "run_id", "press", "kf", "status", "fault_line"]
    assert "step1_error_N" in header


def test_cli_sweep_file_and_errors(script: Path, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    toml = tmp_path / "s.toml"
    toml.write_text('script = "press.cos"\n[sweep]\nsample = "random"\nruns = 2\n'
                    '[params]\nkf = "1..10"\n')
    assert cli.main(["sweep", str(toml), "--workers", "0", "-q",
                     "--out", str(tmp_path / "t")]) == 0
    assert len(sw.read_csv(tmp_path / "t" / "results.csv")) == 2
    assert cli.main(["sweep", str(script), "--param", "kff=1"]) == 2
    assert "did you mean 'kf'" in capsys.readouterr().err
    assert cli.main(["sweep", str(script), "--param", "kf=1", "--plot", "rise"]) == 2
    assert "did you mean 'rise_s'" in capsys.readouterr().err
    assert cli.main(["sweep", str(script), "--axes"]) == 0
    assert "stiffness_factor" in capsys.readouterr().out


def test_mismatch_axes_change_the_plant(script: Path) -> None:
    _, opts, gains = sw.options_for({"stiffness_factor": 2.0, "payload_error": 0.2,
                                     "friction_factor": 0.5, "kf": 3.0, "sensor": "wrist"})
    cfg = __import__("cosmos_lang.running.session", fromlist=["Session"]).Session(opts).sim_config()
    assert (cfg.plant.stiffness_factor, cfg.plant.payload_error_kg,
            cfg.plant.friction_factor) == (2.0, 0.2, 0.5)
    assert gains == {"kf": 3.0}


@pytest.mark.slow
def test_ray_engine_gives_the_same_figures(script: Path, tmp_path: Path) -> None:
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": sw.package_root()}})
    try:
        spec = _spec(script)
        r = sw.run_sweep(spec, tmp_path / "ray", ray="auto", batch=2)
        sw.run_sweep(spec, tmp_path / "serial", workers=0)
    finally:
        ray.shutdown()
    assert r.ran == 4
    assert _rows(tmp_path / "ray") == _rows(tmp_path / "serial")


def test_ctrl_c_stops_cleanly_and_keeps_what_finished(script: Path, tmp_path: Path) -> None:
    spec = sw.make_spec(str(script), {"seed": "0..5"})
    seen: list[int] = []

    def on_row(row: dict[str, Any]) -> None:
        seen.append(row["run"])
        if len(seen) == 2:
            raise KeyboardInterrupt

    o = sw.run_sweep(spec, tmp_path / "o", workers=2, on_row=on_row)
    assert o.interrupted and len(sw.read_csv(tmp_path / "o" / "results.csv")) == 2
    rest = sw.run_sweep(spec, tmp_path / "o", workers=0)
    assert (rest.skipped, rest.ran) == (2, 4)


def test_a_fixed_let_is_checked_too(script: Path) -> None:
    with pytest.raises(sw.SweepError, match="--set press=-3: a bare number"):
        sw.make_spec(str(script), {"kf": "1,2"}, fixed={"press": "-3"})
    spec = sw.make_spec(str(script), {"kf": "1,2"}, fixed={"press": "-3oz"})
    assert dict(spec.fixed) == {"press": "-3oz"}


def test_predicted_boundaries(monkeypatch: pytest.MonkeyPatch) -> None:
    import numpy as np

    from cosmos_lang.studies.sweep import plot as sweep_plot
    from runtime import gains

    # the ω_f T rule: ω_f = sqrt((1 + k_f) k_e / m) reaching FORCE_OMEGA_T / (T · 0.8)
    kf = sweep_plot.predicted_kf_limit(200.0, 5e4, 7.0)
    omega = np.sqrt((1 + kf) * 5e4 / 7.0)
    assert omega / 200.0 == pytest.approx(gains.FORCE_OMEGA_T / sweep_plot.MARGIN)
    # the sampled loop's spectral radius reaching 1 (a stand-in model: radius k_f / 10)
    monkeypatch.setattr(gains, "closed_force_loop",
                        lambda T, k_e, m, kf, kv, ki, lat, mz: (np.array([[kf / 10]]), 0, 0),
                        raising=False)
    assert sweep_plot.sampled_kf_limit(500.0, 5e4, 7.0, 7.0, 1.0, 1.0, kf_from=2.0) == (
        pytest.approx(10.0))
    assert sweep_plot.sampled_kf_limit(500.0, 5e4, 7.0, 7.0, 1.0, 1.0, kf_from=12.0) is None
    monkeypatch.delattr(gains, "closed_force_loop")
    assert sweep_plot.sampled_kf_limit(500.0, 5e4, 7.0, 7.0, 1.0, 1.0) is None


def test_a_row_counts_the_statements_that_ended_off_their_setpoint() -> None:
    """The sweep's row says what the run's summary warns of (issue 9.4)."""
    from cosmos_lang.running.summary import RunSummary
    from cosmos_lang.studies.sweep import FIGURES, figures

    assert "off_setpoint" in FIGURES

    class _S:
        steps = ()
        impact_peak_N, bounces, contact, sim_s, ticks = 1.0, 0, True, 1.0, 10
        off_setpoint = ("a", "b")

    assert figures(_S(), 0)["off_setpoint"] == 2
    assert "off_setpoint" in RunSummary.__dataclass_fields__


def test_typed_columns_for_parquet() -> None:
    rows = [{"run": "0", "press": "-10oz", "rise_s": "0.012", "status": "ok", "fault_line": ""},
            {"run": "1", "press": "-30oz", "rise_s": "", "status": "diverged",
             "fault_line": "3"},
            {"run": "2", "press": "-50oz", "rise_s": "nan", "status": "ok", "fault_line": ""}]
    cols = sw.typed_columns(rows, ["run", "press", "rise_s", "status", "fault_line", "bounces"])
    assert cols["run"] == [0, 1, 2] and cols["fault_line"] == [None, 3, None]
    assert cols["press"] == ["-10oz", "-30oz", "-50oz"] and cols["status"][1] == "diverged"
    assert cols["rise_s"][0] == 0.012 and cols["rise_s"][1] is None
    assert math.isnan(cols["rise_s"][2])
    assert cols["bounces"] == [None, None, None]  # a column no row has: all empty


def test_no_pyarrow_no_parquet_and_a_note(script: Path, tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow raises ImportError
    o = sw.run_sweep(sw.make_spec(str(script), {"press": ["-10oz"]}), tmp_path / "o",
                     workers=0)
    assert o.ran == 1 and (tmp_path / "o" / "results.csv").exists()
    assert not (tmp_path / "o" / "results.parquet").exists()
    assert o.results.parquet_path is None and "pyarrow" in (o.results.note or "")


def test_parquet_beside_results_csv(tmp_path: Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    rows = [{"run": "0", "press": "-10oz", "rise_s": "0.012"},
            {"run": "1", "press": "-30oz", "rise_s": ""}]
    path = sw.write_parquet(tmp_path / "results.parquet", rows, ["run", "press", "rise_s"])
    assert path is not None
    table = pq.read_table(str(path)).to_pydict()
    assert table == {"run": [0, 1], "press": ["-10oz", "-30oz"], "rise_s": [0.012, None]}


def test_the_run_counts_read_as_english() -> None:
    from cosmos_lang.studies.sweep.cli import run_counts

    assert run_counts(6, 0) == "6 runs made now, 0 skipped as done"
    assert run_counts(1, 2) == "1 run made now, 2 skipped as done"


HOLE = "scene hole\ntool peg\nsensor wrist\ncontact z\nforce z -5N for 0.1s\n"


def test_scene_axes_are_the_scene_options_checked_against_the_script(tmp_path: Path) -> None:
    f = tmp_path / "hole.cos"
    f.write_text(HOLE)
    spec = sw.make_spec(str(f), {"scene.dx": "-2mm..2mm:3", "tool": "peg,face"})
    assert [(a.name, a.values) for a in spec.axes] == [
        ("scene.dx", ("-2mm", "0mm", "2mm")), ("tool", ("peg", "face"))]
    _, opts, _ = sw.options_for({"scene": "hole", "scene.dx": "2mm", "scene.dy": "-1mm",
                                 "tool": "peg", "noslip": "on"})
    assert (opts.scene, opts.scene_params, opts.tool, opts.friction_noslip) == (
        "hole", (("dx", "2mm"), ("dy", "-1mm")), "peg", True)


@pytest.mark.parametrize(("params", "words"), [
    ({"scene.dz": "1mm,2mm"}, "scene hole has no parameter 'dz'"),
    ({"scene.dx": "1mm,9mm"}, "parameter 'dx' = 9 mm is outside its range -5..5 mm"),
    ({"scene.dx": "1,2"}, "give its unit, e.g. scene.dx=1mm"),
    ({"scene": "hole,slop"}, "did you mean 'slope'?"),
    ({"tool": "peg,fase"}, "did you mean 'face'?"),
])
def test_a_bad_scene_axis_is_refused_before_anything_runs(tmp_path: Path,
                                                          params: dict[str, str],
                                                          words: str) -> None:
    f = tmp_path / "hole.cos"
    f.write_text(HOLE)
    with pytest.raises(sw.SweepError) as e:
        sw.make_spec(str(f), params)
    assert words in str(e.value)
