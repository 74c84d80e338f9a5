"""Run a generated script and name what happened (one class per run).

Classes, worst first (``CLASSES``):

- ``invalid``: the generated script does not pass ``cosmos check`` (the generator's
  bug, or the checker refusing what the docs allow);
- ``traceback``: an internal error (a Python exception that is not a ``CosmosError``;
  exit 3 through the CLI);
- ``hang``: the run did not finish within the wall-clock cap;
- ``nan``: a non-finite number in the run's trace;
- ``check_run_disagreement``: ``check`` passed, the run refused before the first tick
  (a ``CosmosError`` building the simulation, or a compile error at run time);
- ``unlocated``: an error or fault without a script line;
- ``fault:KIND``: a clean, located run-time fault (``kind`` of ``runtime.errors.Fault``);
- ``ok_force_off``: ran to its end, but at the end of a ``force``/``free``/``torque``
  statement a force-controlled axis was off its set-point by more than the settle
  tolerance of docs/decoder.md: max(0.25 N, 5 % |F_d|), on the mean of the last 50 ms;
- ``ok_torque_off``: the same for a torque axis (max(0.0125 N·m, 5 %));
- ``ok``.

Secondary flags (``Result.flags``) say more: ``free_off`` (a free axis carrying a
force beyond the tolerance), ``free_chatter`` (a free axis whose velocity flips sign
more than 10 times a second), ``rates_warned`` (the checker warned at the `rates`
line), ``before_first_tick`` (the fault came before anything moved).
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from tests.campaign.generator import Script

CLASSES: tuple[str, ...] = (
    "invalid", "traceback", "hang", "nan", "check_run_disagreement", "unlocated",
    "fault", "ok_force_off", "ok_torque_off", "ok",
)
"""Class families, worst first (``fault`` stands for every ``fault:KIND``)."""

SETTLE_ABS_N = 0.25
SETTLE_REL = 0.05
"""docs/decoder.md, `settled`: within max(0.25 N, 5 % |F_d|) of the set-point."""
TORQUE_ABS_NM = 0.0125
"""The torque counterpart (0.25 N at the 0.05 m torque arm of runtime.sensors)."""
SETTLE_WINDOW_S = 0.050
CHATTER_FLIPS_PER_S = 10.0
CHATTER_MIN_SPEED_M_S = 5e-4
FORCE_KINDS = ("force", "free")

ROOT = Path(__file__).resolve().parents[2]


@dataclass
class Result:
    """What one run did."""

    index: int
    cls: str
    detail: str = ""
    line: int | None = None
    """The script line the class is about (the fault's, the off statement's)."""
    flags: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    wall_s: float = 0.0
    sim_s: float = 0.0
    sensor: str = ""
    servo_hz: int | None = None
    robot: str = ""
    cli: dict[str, Any] | None = None
    """The CLI's verdict on the same script, when sampled (``run_cli``)."""

    @property
    def family(self) -> str:
        return self.cls.split(":", 1)[0]

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_json(d: dict[str, Any]) -> Result:
        names = {f.name for f in fields(Result)}
        return Result(**{k: v for k, v in d.items() if k in names})


# --- checking ---------------------------------------------------------------------------


def check(script: Script, file: str = "campaign.cos") -> tuple[bool, list[Any]]:
    """``cosmos check`` in-process: (passes, diagnostics)."""
    from cosmos_lang.compiler import Compiler
    from cosmos_lang.errors import LanguageError

    c = Compiler(file, robot=script.robot or None)  # the arm the run uses (like --robot)
    try:
        c.compile(script.text)
    except LanguageError as e:
        return False, list(e.diagnostics)
    return True, list(c.diagnostics)


def _rates_lines(text: str) -> set[int]:
    return {i for i, ln in enumerate(text.splitlines(), 1) if re.search(r"\brates\b", ln)}


# --- running ----------------------------------------------------------------------------


class _WallCapError(Exception):
    """The SIGALRM backstop: a run stuck inside one tick."""


@contextlib.contextmanager
def _alarm(seconds: float) -> Iterator[None]:
    usable = hasattr(signal, "SIGALRM") and _main_thread()
    if not usable:
        yield
        return

    def on_alarm(signum: int, frame: Any) -> None:
        raise _WallCapError()

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def session_options(script: Script) -> Any:
    """The Session's options for a script: its arm, when the session knows arms."""
    from cosmos_lang.session import SessionOptions

    kw: dict[str, Any] = {}
    names = {f.name for f in fields(SessionOptions)}
    if "robot" in names and script.robot:
        kw["robot"] = script.robot
    return SessionOptions(**kw)


def run_script(script: Script, wall_cap_s: float = 60.0) -> Result:
    """Check and run one script in-process through ``Session``; classify the outcome."""
    from cosmos_lang.errors import LanguageError
    from cosmos_lang.session import Session
    from runtime.errors import CosmosError, Fault

    res = Result(index=script.index, cls="ok", sensor=script.sensor,
                 servo_hz=script.servo_hz, robot=script.robot)
    try:
        ok, diags = check(script)
    except Exception as e:  # the checker itself crashed
        res.cls, res.detail = "traceback", f"check: {_exc(e)}"
        return res
    res.warnings = [_diag_words(d) for d in diags if not getattr(d, "is_error", True)]
    if not ok:
        errs = [d for d in diags if getattr(d, "is_error", True)]
        res.cls = "invalid"
        res.detail = _diag_words(errs[0]) if errs else "rejected"
        res.line = errs[0].span.line if errs and errs[0].span is not None else None
        return res
    rates_lines = _rates_lines(script.text)
    if any(d.span is not None and d.span.line in rates_lines for d in diags
           if not getattr(d, "is_error", True)):
        res.flags.append("rates_warned")

    wall0 = time.perf_counter()
    session: Any = None
    try:
        session = Session(session_options(script), file="campaign.cos")
        cap_hit = [False]

        def on_tick(sim: Any) -> None:
            if not cap_hit[0] and time.perf_counter() - wall0 > wall_cap_s:
                cap_hit[0] = True
                session.interrupt()

        with _alarm(wall_cap_s * 2 + 10):
            try:
                session.simulation  # noqa: B018 - what `cosmos run` builds before the first tick
            except CosmosError as e:
                if isinstance(e, Fault):
                    raise
                res.cls, res.detail = "check_run_disagreement", f"building the simulation: {e}"
                return res
            result = session.execute(script.text, on_tick=on_tick, handle_sigint=False)
    except _WallCapError:
        res.cls, res.detail = "hang", f"stuck inside a tick past {wall_cap_s * 2 + 10:g} s"
        return res
    except LanguageError as e:
        res.cls, res.detail = "check_run_disagreement", f"compile at run time: {e}"
        return res
    except CosmosError as e:
        where = getattr(e, "source", None)
        line = getattr(where, "line", 0) if where is not None else 0
        res.cls = "unlocated" if not line else f"fault:{getattr(e, 'kind', type(e).__name__)}"
        res.detail, res.line = f"raised, not returned: {e}", line or None
        return res
    except Exception as e:
        res.cls, res.detail = "traceback", _exc(e)
        return res
    finally:
        res.wall_s = time.perf_counter() - wall0
    res.sim_s = float(result.sim_s)
    if cap_hit[0]:
        res.cls, res.detail = "hang", f"still running after {wall_cap_s:g} s wall clock"
        return res
    rows = session.trace.array(result.trace_start)[: result.trace_end - result.trace_start]
    if rows.size and not np.all(np.isfinite(rows)):
        bad = ~np.all(np.isfinite(rows), axis=1)
        t_bad = float(rows[np.argmax(bad), 0])
        res.cls, res.detail = "nan", f"non-finite trace values from t = {t_bad:.3f} s"
        return res
    fault = result.fault
    if fault is not None:
        src = fault.source
        line = src.line if src is not None else 0
        if not line:
            res.cls, res.detail = "unlocated", f"{fault.kind}: {fault.message}"
            return res
        res.cls, res.line = f"fault:{fault.kind}", line
        res.detail = fault.message
        if not any(s.ended not in ("fault", "interrupted") for s in result.statements) and \
                result.sim_s <= 1.5 / max(float(script.servo_hz or 500), 1.0):
            res.flags.append("before_first_tick")
        return res
    _force_checks(res, result, session)
    return res


def _force_checks(res: Result, result: Any, session: Any) -> None:
    """ok → ok_force_off / ok_torque_off (first offending statement), plus flags."""
    from runtime.trace import INDEX

    data = session.trace.array(result.trace_start)
    t = data[:, INDEX["t"]]
    F = data[:, INDEX["fx"]:INDEX["fx"] + 3]
    M = data[:, INDEX["tx"]:INDEX["tx"] + 3]
    V = data[:, INDEX["vx"]:INDEX["vx"] + 3]
    period = 1.0 / float(session.simulation.config.servo_rate_hz)
    worst: dict[str, tuple[int, str]] = {}
    for rec in result.statements:
        if rec.kind.value not in FORCE_KINDS or rec.ended not in ("duration", "settled", "timeout"):
            continue
        instr = result.instructions[rec.index]
        spec = instr.spec
        Sf, St = np.asarray(spec.S_f), np.asarray(spec.S_tau)
        Fd = np.asarray(instr.force_desired, dtype=float)
        window = max(SETTLE_WINDOW_S, period) - 1e-9
        sel = (t > rec.end_s - window - 1e-9) & (t <= rec.end_s + 1e-9)
        if not np.any(sel):
            continue
        f_mean, m_mean = F[sel].mean(axis=0), M[sel].mean(axis=0)
        for i, mode in enumerate(spec.modes):
            m = mode.value
            if m not in ("force", "free"):
                continue
            if i < 3:
                u = Sf[i]
                want, got = float(u @ Fd[:3]), float(u @ f_mean)
                tol = max(SETTLE_ABS_N, SETTLE_REL * abs(want))
                unit = "N"
            else:
                u = St[i - 3]
                want, got = float(u @ Fd[3:]), float(u @ m_mean)
                tol = max(TORQUE_ABS_NM, SETTLE_REL * abs(want))
                unit = "N·m"
            axis = ("x", "y", "z", "rx", "ry", "rz")[i]
            if abs(got - want) <= tol:
                continue
            words = (f"line {rec.source.line} ({rec.source.text.strip()}): {axis} "
                     f"{got:.3g} {unit} against {want:.3g} {unit} at its end "
                     f"(tolerance {tol:.3g}; ended {rec.ended})")
            key = ("free_off" if m == "free" else "ok_force_off" if i < 3 else "ok_torque_off")
            worst.setdefault(key, (rec.source.line, words))
        # chatter: a free translational axis whose velocity keeps flipping sign
        span = (t > rec.start_s + SETTLE_WINDOW_S) & (t <= rec.end_s + 1e-9)
        dur = rec.end_s - rec.start_s - SETTLE_WINDOW_S
        for i, mode in enumerate(spec.modes[:3]):
            if mode.value != "free" or dur <= 0.1 or not np.any(span):
                continue
            v = V[span] @ Sf[i]
            s = np.sign(v[np.abs(v) > CHATTER_MIN_SPEED_M_S])
            flips = int(np.count_nonzero(s[1:] != s[:-1])) if s.size > 1 else 0
            if flips >= 10 and flips / dur > CHATTER_FLIPS_PER_S:
                axis = "xyz"[i]
                worst.setdefault("free_chatter", (
                    rec.source.line, f"line {rec.source.line} ({rec.source.text.strip()}): "
                    f"free {axis} velocity flips sign {flips} times in {dur:.2f} s"))
    for key in ("ok_force_off", "ok_torque_off"):
        if key in worst and res.cls == "ok":
            res.cls, (res.line, res.detail) = key, worst[key]
    for key in ("free_off", "free_chatter"):
        if key in worst:
            res.flags.append(key)
            if not res.detail:
                res.line, res.detail = worst[key]
            else:
                res.detail += f"; {worst[key][1]}"


def _diag_words(d: Any) -> str:
    span = getattr(d, "span", None)
    where = f"{span.line}:{span.column}: " if span is not None else ""
    return f"{where}{getattr(d, 'message', d)}"


def _exc(e: BaseException) -> str:
    tb = traceback.extract_tb(e.__traceback__)
    last = tb[-1] if tb else None
    at = f" at {Path(last.filename).name}:{last.lineno}" if last else ""
    return f"{type(e).__name__}: {e}{at}"


# --- through the CLI ------------------------------------------------------------------

_LOCATED = re.compile(r"campaign_\d+\.cos:\d+:\d+:")


def run_cli(script: Script, timeout_s: float = 120.0, workdir: str | None = None) -> dict[str, Any]:
    """`python -m cosmos_lang.cli check` then `run -q` on the script, as a user would.

    Returns ``{"check": code, "run": code, "cls": ..., "stderr": tail}`` where ``cls``
    is ``ok``, ``fault``, ``invalid``, ``traceback``, ``unlocated``,
    ``check_run_disagreement`` or ``hang``.
    """
    d = workdir or tempfile.mkdtemp(prefix="campaign_")
    path = Path(d) / f"campaign_{script.index}.cos"
    path.write_text(script.text, encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NO_COLOR": "1"}
    env.pop("COSMOS_DEBUG", None)
    out: dict[str, Any] = {}
    for cmd in ("check", "run"):
        argv = [sys.executable, "-m", "cosmos_lang.cli", cmd, str(path)]
        if cmd == "run":
            argv.append("-q")
        if cmd == "run" and _robot_option() and script.robot:
            argv += ["--robot", script.robot]
        try:
            p = subprocess.run(argv, cwd=str(ROOT), env=env, capture_output=True, text=True,
                               timeout=timeout_s)
        except subprocess.TimeoutExpired:
            out.update({cmd: None, "cls": "hang", "stderr": f"{cmd}: over {timeout_s:g} s"})
            return out
        out[cmd] = p.returncode
        err = p.stderr.strip()
        if p.returncode == 3 or "Traceback" in p.stderr or "internal error" in p.stderr:
            out.update({"cls": "traceback", "stderr": err[-800:]})
            return out
        if cmd == "check" and p.returncode != 0:
            out.update({"cls": "invalid", "stderr": err[-800:]})
            return out
        if cmd == "run":
            out["stderr"] = err[-800:]
            if p.returncode == 0:
                out["cls"] = "ok"
            elif p.returncode == 1 and "fault:" in p.stderr:
                out["cls"] = "fault" if _LOCATED.search(p.stderr) else "unlocated"
            elif p.returncode in (1, 2) and "fault:" not in p.stderr:
                # check passed, run refused before the first tick
                out["cls"] = "check_run_disagreement"
            else:
                out["cls"] = "unlocated"
    return out


def _robot_option() -> bool:
    try:
        from cosmos_lang import run as run_mod
    except ImportError:
        return False
    return "--robot" in Path(run_mod.__file__).read_text(encoding="utf-8")


def shortest(results: list[Result], scripts: dict[int, Script]) -> dict[str, Result]:
    """One shortest reproducer per class (fewest statement lines, then characters)."""
    best: dict[str, Result] = {}
    for r in results:
        s = scripts.get(r.index)
        if s is None:
            continue
        key = (s.lines, len(s.text))
        b = best.get(r.cls)
        if b is None or key < (scripts[b.index].lines, len(scripts[b.index].text)):
            best[r.cls] = r
    return best
