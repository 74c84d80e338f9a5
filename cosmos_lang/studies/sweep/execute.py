"""One run of a sweep: its ``Task`` (everything a worker needs, picklable), the session
and program it makes (``prepare``: lets, knobs and gains applied), and ``execute``: the
run in this process to its row of figures. A run is a pure function of its task (the
simulated clock is an integer tick count, the noise seeded), so any engine gives the
same figures; its own failure (a fault, the wall-clock time-out, an error the checks
could not see) is its row's status, never an exception."""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from cosmos_lang.studies.sweep.axes import Value, builtin_axes, scene_axis
from runtime.errors import CosmosError


def package_root() -> str:
    """The source tree of the ``cosmos_lang`` in use (a Ray task's ``PYTHONPATH``)."""
    return str(Path(__file__).resolve().parents[3])


@dataclass(frozen=True)
class Task:
    """One run for a worker: everything it needs (picklable)."""

    index: int
    run_id: str
    script: str
    text: str
    point: tuple[tuple[str, Value], ...]
    fixed: tuple[tuple[str, Value], ...] = ()
    timeout_s: float | None = None
    max_time_s: float | None = None
    n_steps: int = 0


STATUS_OK = "ok"
FIGURES: tuple[str, ...] = (
    "rise_s", "overshoot_pct", "error_N", "steps", "impact_peak_N", "bounces", "contact",
    "sim_s", "ticks", "off_setpoint",
)
"""The figures of a row (per-step ones follow: step{i}_rise_s, ...)."""
STEP_FIGURES = ("rise_s", "overshoot_pct", "error_N")


def options_for(params: Mapping[str, Value]) -> tuple[dict[str, str], Any, dict[str, Value]]:
    """(let overrides, SessionOptions, gains overrides) for a run's parameters."""
    from cosmos_lang.running.session import SessionOptions
    from runtime.knobs import KNOBS

    builtin = builtin_axes()
    lets: dict[str, str] = {}
    opts: dict[str, Any] = {}
    gains: dict[str, Value] = {}
    scene_params: list[tuple[str, str]] = []
    for name, v in params.items():
        info = (builtin.get(name) or scene_axis(name)) if not name.startswith("let.") else None
        if info is None:
            lets[name[4:] if name.startswith("let.") else name] = str(v)
        elif info.target == "gains":
            gains[info.field] = v
        elif info.target == "scene":
            scene_params.append((info.field, str(v)))
        else:
            opts[info.field] = KNOBS[name].to_config(v)
    if scene_params:
        opts["scene_params"] = tuple(scene_params)
    return lets, SessionOptions(**opts), gains


def with_gains(program: Any, gains: Mapping[str, Value]) -> Any:
    """The program with the given gains fields set in every instruction."""
    if not gains:
        return program
    ins = tuple(replace(i, gains=replace(i.gains, **gains)) for i in program.instructions)
    return replace(program, instructions=ins)


def prepare(script: str, text: str, params: Mapping[str, Value],
            max_time_s: float | None = None) -> tuple[Any, Any]:
    """(session, program) ready to ``execute``: lets, options and gains applied."""
    from cosmos_lang.language.params import compile_with
    from cosmos_lang.running.session import Session

    lets, options, gains = options_for(params)
    if max_time_s is not None:
        options = replace(options, max_time_s=max_time_s)
    session = Session(options, file=script)
    compiler = compile_with(text, script, lets, sensor=options.sensor, option="--param",
                            robot=options.robot, k_env_N_m=options.k_env_N_m,
                            **session.scene_keywords())
    program = with_gains(compiler.program(), gains)
    session.compiler = compiler
    return session, program


def figures(summary: Any, n_steps: int) -> dict[str, Any]:
    """A row's figures from a ``RunSummary`` (SI; worst over the force steps)."""
    steps = summary.steps
    rises = [s.rise_time_s for s in steps if s.rise_time_s is not None]
    overs = [s.overshoot_pct for s in steps if s.overshoot_pct is not None]
    errs = [s.steady_state_error_N for s in steps]
    row: dict[str, Any] = {
        "rise_s": max(rises) if rises else None,
        "overshoot_pct": max(overs) if overs else None,
        "error_N": max(errs) if errs else None,
        "steps": len(steps), "impact_peak_N": summary.impact_peak_N,
        "bounces": summary.bounces, "contact": int(bool(summary.contact)),
        "sim_s": summary.sim_s, "ticks": summary.ticks,
        # statements that ended off their set-point (the summary's warnings)
        "off_setpoint": len(getattr(summary, "off_setpoint", ())),
    }
    for i, s in enumerate(steps[:n_steps], start=1):
        row[f"step{i}_rise_s"] = s.rise_time_s
        row[f"step{i}_overshoot_pct"] = s.overshoot_pct
        row[f"step{i}_error_N"] = s.steady_state_error_N
    return row


def execute(task: Task) -> dict[str, Any]:
    """Run one task in this process: its row (never raises for the run's own failure)."""
    from cosmos_lang.running.summary import summarize

    wall0 = time.perf_counter()
    row: dict[str, Any] = {"run": task.index, "run_id": task.run_id, **dict(task.point)}
    params = {**dict(task.fixed), **dict(task.point)}
    timers: list[threading.Timer] = []
    fired = threading.Event()
    done = threading.Event()
    try:
        session, program = prepare(task.script, task.text, params, task.max_time_s)

        def arm(delay_s: float) -> None:
            t = threading.Timer(delay_s, stop)
            t.daemon = True
            timers.append(t)
            t.start()

        def stop() -> None:  # again every 50 ms: execute clears a request made before it
            if not done.is_set():
                fired.set()
                session.interrupt()
                arm(0.05)

        if task.timeout_s is not None:
            arm(task.timeout_s)
        result = session.execute(program, handle_sigint=False)
        done.set()
        summary = summarize(session, result)
        row.update(figures(summary, task.n_steps))
        f = result.fault
        if f is None:
            row["status"] = STATUS_OK
        elif f.kind == "interrupted" and fired.is_set():
            row["status"] = "timeout"
            row["message"] = f"over the {task.timeout_s:g} s time-out (wall clock)"
        else:
            row["status"] = f.kind
            row["message"] = f.message
        if f is not None:
            row["fault_line"] = f.source.line if f.source is not None else None
    except CosmosError as e:  # a value the checks could not see (e.g. a rate a let sets)
        row.update(status="error", message=str(e).splitlines()[0] if str(e) else type(e).__name__)
    finally:
        done.set()
        for t in timers:
            t.cancel()
    row["wall_s"] = time.perf_counter() - wall0
    return row


def failed_row(task: Task, status: str, message: str, wall_s: float) -> dict[str, Any]:
    return {"run": task.index, "run_id": task.run_id, **dict(task.point), "status": status,
            "message": message, "wall_s": wall_s}
