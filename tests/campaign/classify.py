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
  each split by whether the run's summary said so (``RunSummary.off_setpoint``, a
  warning): ``ok_force_off:reported`` / ``ok_force_off:unreported`` (the target: none
  unreported);
- ``ok``.

Secondary flags (``Result.flags``) say more: ``free_off`` (a free axis carrying a
force beyond the tolerance), ``free_chatter`` (a free axis whose velocity flips sign
more than 10 times a second), ``sensor_clipped`` (the sensor read its full range on
some tick), ``summary_hides_clip`` (… and the run's summary does not say so),
``check_warned`` (the checker gave any warning), ``rates_warned`` (it warned at the `rates`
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
from typing import Any, Protocol

import numpy as np


class CampaignScript(Protocol):
    """A generated script as the classifier reads it (either generator's ``Script``)."""

    @property
    def index(self) -> int: ...
    @property
    def text(self) -> str: ...
    @property
    def sensor(self) -> str: ...
    @property
    def servo_hz(self) -> int | None: ...
    @property
    def robot(self) -> str: ...
    @property
    def features(self) -> tuple[str, ...]: ...
    @property
    def lines(self) -> int: ...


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


def check(script: CampaignScript, file: str = "campaign.cos") -> tuple[bool, list[Any]]:
    """``cosmos check`` in-process: (passes, diagnostics)."""
    from cosmos_lang.language.errors import LanguageError

    c = _compiler(script, file)
    try:
        c.compile(script.text)
    except LanguageError as e:
        return False, list(e.diagnostics)
    return True, list(c.diagnostics)


def _compiler(script: CampaignScript, file: str = "campaign.cos") -> Any:
    """A fresh Compiler (the script picks its arm with a `robot` line)."""
    from cosmos_lang.language.compiler import Compiler

    return Compiler(file)


def language_arms() -> tuple[str, ...]:
    """The arms a script can pick today: the default, and every arm of
    ``runtime.robots.names()`` whose `robot NAME` line the checker accepts."""
    from runtime import robots
    from tests.campaign.generator import supported

    return tuple(n for n in robots.names()
                 if n == robots.DEFAULT_ROBOT or supported(f"robot {n}"))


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


def session_options(script: CampaignScript) -> Any:
    """The Session's options for a script: none (the script says it all, as a user's
    `cosmos run FILE` without options)."""
    from cosmos_lang.running.session import SessionOptions

    return SessionOptions()


def run_script(script: CampaignScript, wall_cap_s: float = 60.0) -> Result:
    """Check and run one script in-process through ``Session``; classify the outcome."""
    from cosmos_lang.language.errors import LanguageError
    from cosmos_lang.running.session import Session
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
    if res.warnings:
        res.flags.append("check_warned")
    rates_lines = _rates_lines(script.text)
    if any(d.span is not None and d.span.line in rates_lines for d in diags
           if not getattr(d, "is_error", True)):
        res.flags.append("rates_warned")

    wall0 = time.perf_counter()
    session: Any = None
    try:
        # as `cosmos run` does: compile, hand the compiler to the session, build the
        # simulation from the script's setup (bad rates refuse here), then execute
        compiler = _compiler(script)
        compiler.compile(script.text)
        program = compiler.program()
        session = Session(session_options(script), file="campaign.cos")
        session.compiler = compiler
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
            result = session.execute(program, on_tick=on_tick, handle_sigint=False)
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
    used = getattr(getattr(session.simulation, "robot", None), "name", script.robot)
    if script.robot and used != script.robot:
        res.cls = "check_run_disagreement"
        res.detail = f"the script says robot {script.robot}, the run used {used}"
        return res
    if cap_hit[0]:
        res.cls, res.detail = "hang", f"still running after {wall_cap_s:g} s wall clock"
        return res
    rows = session.trace.array(result.trace_start)[: result.trace_end - result.trace_start]
    if rows.size and not np.all(np.isfinite(rows)):
        bad = ~np.all(np.isfinite(rows), axis=1)
        t_bad = float(rows[np.argmax(bad), 0])
        res.cls, res.detail = "nan", f"non-finite trace values from t = {t_bad:.3f} s"
        return res
    _clipped(res, rows, session)
    try:  # the summary `cosmos run` prints: part of the run, and honest (issue 9.4)
        from cosmos_lang.running.summary import summarize

        summary = summarize(session, result)
    except Exception as e:
        res.cls, res.detail = "traceback", f"summary: {_exc(e)}"
        return res
    if "sensor_clipped" in res.flags and not getattr(summary, "sensor_saturation", ()):
        res.flags.append("summary_hides_clip")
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
    _force_checks(res, result, session, summary)
    return res


def _clipped(res: Result, rows: np.ndarray, session: Any) -> None:
    """Flag ``sensor_clipped`` when the sensor read its full range on some tick (issue
    9.4: the summary must then say so, and a clipped peak is a lower bound)."""
    from runtime.trace import INDEX

    range_N = getattr(getattr(session.simulation.plant, "sensor", None), "range_N", None)
    if not rows.size or range_N is None:
        return
    full = 0.999 * float(range_N)
    hit = np.abs(rows[:, INDEX["fx"]:INDEX["fx"] + 3]) >= full
    if np.any(hit):
        n = int(np.count_nonzero(np.any(hit, axis=1)))
        res.flags.append("sensor_clipped")
        res.detail = (res.detail + "; " if res.detail else "") + \
            f"the sensor read its full range ({float(range_N):.1f} N) on {n} ticks"


def _force_checks(res: Result, result: Any, session: Any, summary: Any = None) -> None:
    """ok → ok_force_off / ok_torque_off (first offending statement; ``:reported`` when
    the run's summary listed it in ``off_setpoint``, else ``:unreported``), plus flags."""
    from runtime.decoder import OFF_RINGING, settle_ticks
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
        # the last 50 ms in whole ticks, ending at the statement's last tick
        end = int(np.searchsorted(t, rec.end_s + 0.5 * period))
        n = settle_ticks(period)  # the decoder's 'last 50 ms' (at least 3 ticks)
        sel = slice(max(0, end - n), end)
        if end <= 0:
            continue
        Fw, Mw = F[sel], M[sel]
        if end >= len(t) and t[-1] < rec.end_s - 0.5 * period:
            # The run's last tick (its last statement's end) is in no trace row: the loop
            # stops when the decoder is done. Its reading is the statement's force_end_N.
            f_end = np.asarray(rec.force_end_N, dtype=float)
            Fw = np.vstack([F[max(0, end - n + 1):end], f_end[None, :3]])
            Mw = np.vstack([M[max(0, end - n + 1):end], f_end[None, 3:]])
        f_mean, m_mean = Fw.mean(axis=0), Mw.mean(axis=0)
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
            mae = float(np.mean(np.abs((Fw if i < 3 else Mw) @ u - want)))
            if abs(got - want) <= tol and mae <= OFF_RINGING * tol:
                continue
            words = (f"line {rec.source.line} ({rec.source.text.strip()}): {axis} "
                     f"{got:.3g} {unit} against {want:.3g} {unit} at its end "
                     f"(tolerance {tol:.3g}; mean |F − F_d| {mae:.3g}; ended {rec.ended})")
            key = ("free_off" if m == "free" else "ok_force_off" if i < 3 else "ok_torque_off")
            if key != "free_off":
                told = summary is not None and any(
                    o.unit == unit and o in summary.off_setpoint
                    for o in getattr(rec.outcome, "off_setpoint", ()) or ())
                key += ":reported" if told else ":unreported"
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
    for key in ("ok_force_off:unreported", "ok_torque_off:unreported",
                "ok_force_off:reported", "ok_torque_off:reported"):
        if key in worst and res.cls == "ok":
            res.cls, (res.line, res.detail) = key, worst[key]
    for key in ("free_off", "free_chatter"):
        if key in worst:
            res.flags.append(key)
            if not res.detail:
                res.line, res.detail = worst[key]
            else:
                res.detail += f"; {worst[key][1]}"


TARGET_FAMILIES = ("invalid", "traceback", "hang", "nan", "check_run_disagreement", "unlocated")
"""Never allowed (the campaign's own rules)."""


def against_targets(r: Result) -> bool:
    """Against issue 18's targets: a fault without any warning from `check`, a run off its
    set-point that did not say so, or a family that must never happen."""
    if r.family in TARGET_FAMILIES or r.cls.endswith(":unreported"):
        return True
    return r.family == "fault" and "check_warned" not in r.flags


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


def run_cli(script: CampaignScript, timeout_s: float = 120.0,
            workdir: str | None = None) -> dict[str, Any]:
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


def shortest(results: list[Result], scripts: dict[int, CampaignScript]) -> dict[str, Result]:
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
