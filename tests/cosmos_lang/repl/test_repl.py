"""The REPL: the prompt layer against a fake session, then the real live arm
through a pipe and through a pseudo-terminal."""

from __future__ import annotations

import io
import json
import os
import re
import shlex
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from prompt_toolkit.completion import CompleteEvent
from prompt_toolkit.document import Document

from cosmos_lang.repl.prompt import (
    META_COMMANDS,
    ArmState,
    Outcome,
    Output,
    Repl,
    StatementResult,
    history_path,
    omega_words,
    state_rows,
)
from cosmos_lang.repl.reader import (
    CosmosCompleter,
    SessionNames,
    StatementReader,
    highlight_line,
    is_complete,
    open_depth,
)
from runtime.instructions import AxisMode

ROOT = Path(__file__).resolve().parents[3]

# --- input: completeness, highlighting, completion ------------------------------


def test_block_stays_open_until_its_brace_closes() -> None:
    assert not is_complete("repeat 3 {")
    assert not is_complete("proc press(f, t) {\n  force z f for t")
    assert is_complete("proc press(f, t) {\n  force z f for t\n}")
    assert is_complete("force z -20oz  # a { in a comment does not open a block")
    assert not is_complete("move to (0.1, 0.2,")
    assert not is_complete("contact z \\")
    assert is_complete(":save {weird name}.cos")  # meta-commands are single lines
    assert open_depth("repeat 2 { repeat 2 {\n}") == 1


def test_statement_reader_joins_lines_of_a_block_and_numbers_them() -> None:
    r = StatementReader()
    lines = ["sensor finger\n", "\n", "repeat 2 {\n", "  wait 0.1s\n", "}\n", "home\n"]
    out = [(r.feed(line), r.first_line) for line in lines]
    complete = [(t, n) for t, n in out if t is not None]
    assert complete == [
        ("sensor finger", 1),
        ("repeat 2 {\n  wait 0.1s\n}", 3),
        ("home", 6),
    ]
    assert r.pending == ""
    r.feed("proc p() {\n")
    assert r.pending == "proc p() {"


def test_highlighting_marks_keywords_quantities_axes_and_comments() -> None:
    line = "contact z at -2in/s with damping for 0.1s  # touch"
    frags = [(f[0], f[1]) for f in highlight_line(line)]
    styles = {text: style for style, text in frags if text.strip()}
    assert styles["contact"] == "class:kw"
    assert styles["z"] == "class:axis"
    assert styles["2in/s"] == "class:quantity"
    assert styles["0.1s"] == "class:quantity"
    assert styles["# touch"] == "class:comment"
    assert "".join(t for _, t in frags) == line
    bad = {f[1]: f[0] for f in highlight_line("force z 20ozz")}
    assert bad["20ozz"] == "class:bad"
    assert highlight_line(":state")[0] == ("class:meta", ":state")


def _complete(c: CosmosCompleter, text: str) -> list[str]:
    return [x.text for x in c.get_completions(Document(text, len(text)), CompleteEvent())]


def test_completion_reads_the_live_session_names() -> None:
    names = SessionNames()

    def provider() -> SessionNames:
        return names

    c = CosmosCompleter(provider)
    assert "sensor" in _complete(c, "sen")
    assert _complete(c, "sensor ") == ["finger", "wrist"]
    assert set(_complete(c, "move ")) >= {"x", "y", "z", "rx", "to", "joints"}
    assert _complete(c, "force z -20o") == ["-20oz", "-20oz*in"]
    assert "-2in/s" in _complete(c, "contact z at -2in")
    assert _complete(c, "gains force ") == ["kp", "kv", "kf", "ki", "law"]
    assert _complete(c, ":sta") == [":state"]
    assert _complete(c, "pre") == []
    names = SessionNames(bindings=("press",), procedures=("step",))  # a `let` and a `proc` ran
    assert _complete(c, "pre") == ["press"]
    assert _complete(c, "ste") == ["step("]
    assert _complete(c, "force z pr") == ["press"] or "press" in _complete(c, "force z pr")


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("forcezmvt {}()#:;,-.0123456789ozin/s\n\t\\")),
               max_size=60))  # fmt: skip
def test_input_layer_takes_any_text(text: str) -> None:
    """Highlighting keeps every character; completion and block detection never raise."""
    for line in text.split("\n"):
        assert "".join(f[1] for f in highlight_line(line)) == line
    c = CosmosCompleter(lambda: SessionNames(("press",), ("step",)))
    for i in range(len(text) + 1):
        list(c.get_completions(Document(text, i), CompleteEvent()))
    r = StatementReader()
    joined = [t for line in text.split("\n") if (t := r.feed(line)) is not None]
    assert "\n".join([*joined, r.pending]).split() == text.split()
    assert not r.pending or not is_complete(r.pending)  # only an open block is pending


def test_history_file_is_overridable(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COSMOS_HISTORY", str(tmp_path / "h"))
    assert history_path() == tmp_path / "h"
    monkeypatch.delenv("COSMOS_HISTORY")
    assert history_path() == Path.home() / ".cosmos_history"


# --- the REPL against a fake session ---------------------------------------------


class FakeBackend:
    """Compiles nothing: 'bad' fails to compile, 'fault' faults, the rest succeeds."""

    def __init__(self) -> None:
        self.executed: list[tuple[str, str, int]] = []
        self.resets = 0
        self.interrupts = 0
        self.names_seen = SessionNames()

    def execute(
        self, text: str, *, file: str, first_line: int, report: Callable[[str], None]
    ) -> StatementResult:
        self.executed.append((text, file, first_line))
        if "bad" in text:
            return StatementResult(Outcome.COMPILE_ERROR, f"{file}:{first_line}:1: error: bad")
        if "fault" in text:
            return StatementResult(Outcome.FAULT, "fault: no contact within 50.0 mm")
        report(f"  ran {text!r}")
        if text.startswith("let "):
            self.names_seen = SessionNames(bindings=(text.split()[1],))
        return StatementResult(Outcome.OK)

    def request_interrupt(self) -> None:
        self.interrupts += 1

    def arm_state(self) -> ArmState:
        return ArmState(
            t_s=1.5,
            position_m=(0.1, 0.2, 0.3),
            rpy_rad=(0.0, 0.0, 0.0),
            q_rad=(0.0,) * 6,
            force_N=(0.0, 0.0, -20 * 0.27801385, 0.0, 0.0, 0.0),
            modes=(AxisMode.POSITION, AxisMode.POSITION, AxisMode.FORCE) + (AxisMode.POSITION,) * 3,
            force_desired_N=(0.0, 0.0, -20 * 0.27801385, 0.0, 0.0, 0.0),
            force_unit="oz",
            length_unit="in",
        )

    def listing(self) -> str | None:
        return "LISTING" if self.executed else None

    def write_plot(self, path: Path) -> None:
        path.write_bytes(b"png")

    def write_trace(self, path: Path) -> None:
        path.write_text("t,fz\n")

    def script_header(self) -> str:
        return "# header\nsensor finger"

    def replay_command(self, file: str) -> str:
        return f"cosmos run {file}"

    def reset(self) -> None:
        self.resets += 1

    def names(self) -> SessionNames:
        return self.names_seen

    def status_line(self) -> str:
        return "t 1.500 s"


def _piped(backend: FakeBackend, text: str) -> tuple[int, str]:
    out = io.StringIO()
    repl = Repl(backend, Output(out, color=False))
    rc = repl.run_piped(io.StringIO(text))
    return rc, out.getvalue()


def test_piped_input_runs_blocks_whole_and_exits_nonzero_on_failure(tmp_path: Path) -> None:
    fake = FakeBackend()
    script = tmp_path / "s.cos"
    rc, out = _piped(
        fake,
        "wait 1s\n# a comment\nrepeat 2 {\n  wait 0.1s\n}\nbad statement\n"
        f"fault here\nlet press = -20oz\n:save {script}\n",
    )
    assert rc == 1
    texts = [t for t, _, _ in fake.executed]
    assert texts == ["wait 1s", "repeat 2 {\n  wait 0.1s\n}", "bad statement", "fault here",
                     "let press = -20oz"]  # fmt: skip
    assert [n for _, _, n in fake.executed] == [1, 3, 6, 7, 8]  # input line numbers
    assert "<stdin>:6:1: error: bad" in out
    assert "session is unchanged" in out
    assert "fault: no contact" in out and "arm is held" in out
    assert "\x1b[" not in out  # plain text: no colour codes
    # :save keeps only what succeeded, after the session's header.
    assert script.read_text() == (
        "# header\nsensor finger\nwait 1s\nrepeat 2 {\n  wait 0.1s\n}\nlet press = -20oz\n"
    )
    assert "failed: 2 of 6 inputs" in out


def test_piped_all_good_exits_zero_and_unclosed_block_fails() -> None:
    assert _piped(FakeBackend(), "wait 1s\nhome\n")[0] == 0
    rc, out = _piped(FakeBackend(), "repeat 2 {\n  wait 1s\n")
    assert rc == 1 and "open block" in out


def test_meta_commands(tmp_path: Path) -> None:
    fake = FakeBackend()
    plot, trace = tmp_path / "p.png", tmp_path / "t.csv"
    load = tmp_path / "l.cos"
    load.write_text("wait 0.2s\nhome\n")
    rc, out = _piped(
        fake,
        f":help\n:listing\nwait 1s\n:listing\n:state\n:plot {plot}\n:trace {trace}\n"
        f":units\n:robot\n:load {load}\n:reset\n:nonsense\n:quit\nwait 9s\n",
    )
    assert re.search(r"robot\s+puma560 \(PUMA 560\), 6 joints", out)
    assert re.search(r"q3\s+\+0\.00 deg\s+range -225\.\.45, home -180", out)
    for name in META_COMMANDS:
        assert name in out, name
    assert "no statement has been compiled yet" in out and "LISTING" in out
    assert re.search(r"fz -20\.000 oz", out)
    assert "position: x y rx ry rz; force: z (F_d z -20 oz)" in out
    assert plot.read_bytes() == b"png" and trace.read_text().startswith("t,")
    assert re.search(r"oz\s+a force\s+1 oz = 0\.27801385 N", out)
    assert ("wait 0.2s\nhome\n", str(load), 1) in fake.executed  # a file runs as one script
    assert fake.resets == 1
    assert "unknown command :nonsense" in out
    assert all(t != "wait 9s" for t, _, _ in fake.executed)  # :quit stops reading
    assert rc == 1  # the unknown command counts as a failure


def test_state_rows_and_omega_in_words() -> None:
    state = FakeBackend().arm_state()
    rows = dict(state_rows(state))
    assert rows["position"].startswith("x +0.1000 m (+3.937 in)")
    assert "fz -20.000 oz" in rows["force"]
    free = ArmState(
        t_s=0, position_m=(0, 0, 0), rpy_rad=(0, 0, 0), q_rad=(0,) * 6, force_N=(0,) * 6,
        modes=(AxisMode.FREE, AxisMode.FREE) + (AxisMode.POSITION,) * 4,
        S_f=((0.0, 1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    )
    assert omega_words(free) == "position: z rx ry rz; free: x y; task frame rotated from the base"


def test_prompt_session_multiline_block_completion_and_history(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from prompt_toolkit.input import create_pipe_input
    from prompt_toolkit.output import DummyOutput

    hist = tmp_path / "history"
    monkeypatch.setenv("COSMOS_HISTORY", str(hist))
    fake = FakeBackend()
    out = io.StringIO()
    repl = Repl(fake, Output(out, color=True))
    with create_pipe_input() as pipe:
        # Enter inside an open block continues it; Tab completes from the live names
        # (completion is asynchronous: give it a moment before typing on).
        chunks = ["let press = -20oz\r", "repeat 2 {\r  force z pre\t", " for 0.1s\r}\r",
                  "bad\r", ":quit\r"]  # fmt: skip

        def typist() -> None:
            for chunk in chunks:
                pipe.send_text(chunk)
                time.sleep(0.3)

        threading.Thread(target=typist, daemon=True).start()
        rc = repl.run_interactive(pt_input=pipe, pt_output=DummyOutput())
    assert rc == 0
    texts = [t for t, _, _ in fake.executed]
    assert texts == ["let press = -20oz", "repeat 2 {\n  force z press for 0.1s\n}", "bad"]
    assert "error: bad" in out.getvalue()
    saved = hist.read_text()
    assert "+repeat 2 {\n+  force z press for 0.1s\n+}" in saved  # a block is one history entry
    assert "+:quit" in saved


# --- the real live arm -------------------------------------------------------------

OZ_N = 0.27801385
PRESS = "contact z at -2in/s with damping for 0.1s\nforce z -20oz for 0.3s\n"


def _env(tmp_path: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["COSMOS_HISTORY"] = str(tmp_path / "history")
    env.pop("COSMOS_DEBUG", None)
    return env


def _repl_pipe(
    tmp_path: Path, stdin: str, timeout: float = 120
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cosmos_lang.cli", "repl"],
        input=stdin, capture_output=True, text=True, cwd=tmp_path, env=_env(tmp_path),
        timeout=timeout,
    )  # fmt: skip


_STATE_FZ = re.compile(r"fz ([-+]\d+\.\d+) oz")
_STATE_POS = re.compile(r"x ([-+]\d+\.\d+) m.*y ([-+]\d+\.\d+) m.*z ([-+]\d+\.\d+) m")
_STATE_T = re.compile(r"time\s+(\d+\.\d+) s")


def _states(out: str) -> list[tuple[float, float, tuple[float, ...]]]:
    """(t, fz in oz, position) of every :state table printed."""
    res = []
    for block in out.split("time ")[1:]:
        block = "time " + block
        t = _STATE_T.search(block)
        fz = _STATE_FZ.search(block)
        pos = _STATE_POS.search(block)
        assert t and fz and pos, block
        res.append((float(t.group(1)), float(fz.group(1)), tuple(float(v) for v in pos.groups())))
    return res


@pytest.fixture(scope="module")
def piped_session(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[Path, subprocess.CompletedProcess[str]]:
    """One piped session: press, :state, an error (compile) and a fault mid-session,
    :state again, :save, :trace."""
    tmp = tmp_path_factory.mktemp("repl_pipe")
    stdin = (
        PRESS
        + ":state\n"
        + "force z 3in for 0.1s\n"  # a unit error: nothing runs
        + "frobnicate z\n"  # an unknown statement
        + ":state\n"
        + "let press = -24oz\n"
        + "proc hold_at(f) {\n  force z f for 0.2s\n}\n"
        + "hold_at(press)\n"
        + ":state\n"
        + ":save session.cos\n"
        + ":trace session.csv\n"
        + ":plot\n"
        + ":listing\n"
    )
    return tmp, _repl_pipe(tmp, stdin)


def test_piped_session_presses_and_survives_errors(
    piped_session: tuple[Path, subprocess.CompletedProcess[str]],
) -> None:
    tmp, proc = piped_session
    out = proc.stdout
    assert proc.returncode == 1, out + proc.stderr  # two statements failed
    assert "Traceback" not in out + proc.stderr
    assert "\x1b[" not in out
    states = _states(out)
    assert len(states) == 3
    (t1, fz1, pos1), (t2, fz2, pos2), (t3, fz3, _) = states
    assert abs(fz1 - -20.0) < 1.5, out  # reached the set force
    # The failed statements changed nothing: same time, pose, force.
    assert (t2, fz2, pos2) == (t1, fz1, pos1)
    assert "expected a force" in out and "^" in out  # the language's diagnostic with caret
    assert abs(fz3 - -24.0) < 1.5  # the binding and the procedure persisted
    assert t3 > t2 + 0.19
    assert (tmp / "cosmos_session.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # :plot
    # :listing shows the last statement's instructions (the procedure's force step).
    listing = out.split("wrote session.csv")[1]
    assert "force z f for 0.2s" in listing and "force: z" in listing


def _same_end(live: dict[str, Any], replay: dict[str, Any]) -> None:
    """The replay ends where the live session ended: time, pose and force."""
    assert abs(live["t"][-1] - replay["t"][-1]) < 1e-9
    for col in ("x", "y", "z"):
        assert abs(live[col][-1] - replay[col][-1]) < 1e-6, col
    assert abs(live["fz"][-1] - replay["fz"][-1]) < 0.01 * OZ_N
    assert abs(live["fz"][-1] / OZ_N - -24.0) < 1.5


def test_save_replays_in_one_session(
    piped_session: tuple[Path, subprocess.CompletedProcess[str]],
) -> None:
    """The saved script, run whole on a fresh Session (what `cosmos run` drives),
    ends where the statement-by-statement REPL session ended."""
    from cosmos_lang.running.session import Session
    from runtime.trace import Trace

    tmp, proc = piped_session
    assert "wrote session.cos (5 statements)" in proc.stdout
    saved = (tmp / "session.cos").read_text()
    assert "force z 3in" not in saved and "frobnicate" not in saved
    assert "hold_at(press)" in saved
    session = Session()
    result = session.execute(saved)
    assert result.ok, result.fault
    trace = session.trace
    replay = {c: trace[c] for c in ("t", "x", "y", "z", "fz")}
    _same_end(Trace.read_csv(tmp / "session.csv"), replay)


def test_save_replays_under_cosmos_run(
    piped_session: tuple[Path, subprocess.CompletedProcess[str]],
) -> None:
    from runtime.trace import Trace

    tmp, _ = piped_session
    summary = tmp / "summary.json"
    run = subprocess.run(
        [sys.executable, "-m", "cosmos_lang.cli", "run", "session.cos", "--trace", "run.csv",
         "--summary-json", str(summary)],
        capture_output=True, text=True, cwd=tmp, env=_env(tmp), timeout=120,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    _same_end(Trace.read_csv(tmp / "session.csv"), Trace.read_csv(tmp / "run.csv"))
    assert json.loads(summary.read_text())  # the run wrote its summary


def test_a_fault_leaves_the_arm_held_and_the_session_goes_on(tmp_path: Path) -> None:
    proc = _repl_pipe(
        tmp_path,
        PRESS
        + "force z -30oz until position z < 0in timeout 0.2s\n"  # never true: a timeout fault
        + ":state\n"
        + "wait 0.1s\n"
        + ":state\n"
        + "force z -20oz for 0.1s\n"
        + ":save s.cos\n",
    )
    out = proc.stdout
    assert proc.returncode == 1, out + proc.stderr
    assert "Traceback" not in out + proc.stderr
    assert "<stdin>:3:1: fault:" in out and "the arm is held" in out
    (t1, _, pos1), (t2, _, pos2) = _states(out)
    assert "held after a fault (timeout)" in out
    assert "position: x y z rx ry rz" in out  # the safe stop: position control everywhere
    assert abs(t2 - t1 - 0.1) < 0.002  # the next statement ran
    assert max(abs(a - b) for a, b in zip(pos1, pos2, strict=True)) < 1e-4  # and held still
    # The compiler knows the arm was backed off: no contact any more.
    assert "<stdin>:7:1: warning: force along z where no contact was made" in out
    saved = (tmp_path / "s.cos").read_text()
    assert re.search(r"^# timeout at t = \d+\.\d+ s, not replayed: force z -30oz", saved, re.M)
    assert "\nmove  # the safe stop's mode" in saved and saved.endswith("force z -20oz for 0.1s\n")


def test_bare_cosmos_starts_the_repl(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "cosmos_lang.cli"], input="wait 0.05s\n:state\n",
        capture_output=True, text=True, cwd=tmp_path, env=_env(tmp_path), timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.search(r"^\s+1 wait\s+duration after 0\.050 s", proc.stdout, re.M)
    t = _STATE_T.search(proc.stdout)
    assert t and float(t.group(1)) == pytest.approx(0.05, abs=2e-3)


pexpect = pytest.importorskip("pexpect")


# prompt_toolkit switches bracketed paste off when it accepts a line and on when it
# shows a fresh prompt: the text between the two is what the statement printed.
_ACCEPTED, _PROMPT = "\x1b[?2004l", "\x1b[?2004h"


def _command(child: object, line: str, timeout: float = 90) -> str:
    """Type ``line`` at the prompt; what it printed, ANSI codes removed."""
    child.sendline(line)  # type: ignore[attr-defined]
    child.expect_exact(_ACCEPTED, timeout=timeout)  # type: ignore[attr-defined]
    child.expect_exact(_PROMPT, timeout=timeout)  # type: ignore[attr-defined]
    return _plain(child.before)  # type: ignore[attr-defined]


def test_pty_session_press_state_and_ctrl_c(tmp_path: Path) -> None:
    env = _env(tmp_path)
    env["TERM"] = "xterm"
    env["PROMPT_TOOLKIT_NO_CPR"] = "1"  # pexpect does not answer cursor-position requests
    child = pexpect.spawn(
        sys.executable, ["-m", "cosmos_lang.cli", "repl"], cwd=str(tmp_path), env=env,
        encoding="utf-8", timeout=90, dimensions=(50, 200),
    )  # fmt: skip
    try:
        child.expect_exact(_PROMPT)
        # Ctrl-C at the prompt drops the line being typed; the session stays.
        child.send("home now")
        child.sendintr()
        child.expect_exact(_PROMPT)
        for line in PRESS.splitlines():
            out = _command(child, line)
            assert "fault" not in out, out
        before = _command(child, ":state")
        fz = _STATE_FZ.search(before)
        assert fz and abs(float(fz.group(1)) + 20.0) < 1.5, before
        pos_before = _STATE_POS.search(before)
        assert pos_before
        # Ctrl-C during a long wait: the prompt is back at once, the arm held.
        child.sendline("wait 30s")
        child.expect_exact(_ACCEPTED)
        time.sleep(0.3)
        t0 = time.monotonic()
        child.sendintr()
        child.expect("interrupted")
        child.expect_exact(_PROMPT, timeout=10)
        assert time.monotonic() - t0 < 3.0
        state = _command(child, ":state")
        t = re.search(r"time\s+\S?\s*(\d+\.\d+) s", state)
        assert t and 0.66 < float(t.group(1)) < 29.0, state  # stopped part-way through
        assert "interrupt" in state
        pos = _STATE_POS.search(state)
        assert pos
        moved = [abs(float(a) - float(b)) for a, b in zip(pos.groups(), pos_before.groups(),
                                                          strict=True)]  # fmt: skip
        assert max(moved) < 3e-3, (pos_before.groups(), pos.groups())  # within the back-off
        # The session goes on after the interrupt.
        out = _command(child, "wait 0.1s")
        assert "duration" in out
        child.sendeof()
        child.expect(pexpect.EOF)
    finally:
        child.close(force=True)
    assert child.exitstatus == 0
    history = (tmp_path / "history").read_text()
    assert "+wait 30s" in history and "+:state" in history


def _plain(text: str) -> str:
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]|\r", "", text)


def test_state_and_robot_show_every_joint_of_a_seven_joint_arm() -> None:
    from cosmos_lang.repl.session import SessionBackend
    from cosmos_lang.running.session import SessionOptions

    backend = SessionBackend(SessionOptions(robot="panda"))
    r = backend.execute("move joints (0, 0, 0, -90, 0, 90, 30) deg in 1s", file="<t>",
                        first_line=1, report=lambda _line: None)
    assert r.ok, r.message
    state = backend.arm_state()
    assert state.robot == "panda" and len(state.q_rad) == 7
    rows = dict(state_rows(state))
    assert "q7 +" in rows["joints (deg)"] and rows["robot"] == "panda"
    from cosmos_lang.repl.prompt import robot_rows

    arm = dict(robot_rows(state))
    assert arm["robot"] == "panda (Franka Emika Panda), 7 joints"
    assert arm["q7"].startswith("  +30.0") and "home 45" in arm["q7"]


def test_saved_session_replays_on_the_same_arm() -> None:
    from cosmos_lang.repl.session import SessionBackend
    from cosmos_lang.running.session import SessionOptions

    header = SessionBackend(SessionOptions(robot="ur5")).script_header()
    assert "# Replay: cosmos run FILE --robot ur5" in header
    assert "--robot" not in SessionBackend(SessionOptions()).script_header()


def test_a_statement_ending_off_its_setpoint_warns_in_the_repl() -> None:
    """The REPL says what `cosmos run`'s summary says (issue 9.4): at 50 Hz the force
    loop overshoots −10 N by about 1 N and joint friction holds it there."""
    from cosmos_lang.repl.session import SessionBackend
    from cosmos_lang.running.session import SessionOptions

    backend = SessionBackend(SessionOptions())
    for i, text in enumerate(("rates servo 50Hz", "contact z with damping"), 1):
        assert backend.execute(text, file="<t>", first_line=i, report=lambda _l: None).ok
    r = backend.execute("force z -10N for 1s", file="<t>", first_line=3,
                        report=lambda _l: None)
    assert r.ok and "line 3 (force z -10N for 1s) ended (duration) with z at" in r.warnings
    assert "not at its set-point" in r.warnings


def test_save_prints_a_replay_command_with_every_option_of_the_session() -> None:
    """``:save``'s replay command carries the session's options (the arm, the sensor, the
    rates, the plant's knobs), spelt as `cosmos run` takes them: parsed back by the run's
    own parser they give the session's options again."""
    import argparse

    from cosmos_lang.repl.session import SessionBackend
    from cosmos_lang.running.command import add_arguments, knob_options
    from cosmos_lang.running.session import SessionOptions
    from runtime.instructions import Sensor

    options = SessionOptions(robot="ur5", sensor=Sensor.WRIST, servo_rate_hz=200.0,
                             dynamics_rate_hz=50.0, friction=False, seed=3,
                             latency_periods=1)
    command = SessionBackend(options).replay_command("my session.cos")
    assert command.startswith("cosmos run 'my session.cos' ")
    for flag in ("--robot ur5", "--sensor wrist", "--servo-rate 200", "--dynamics-rate 50",
                 "--friction off", "--seed 3", "--latency 1"):
        assert flag in command
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(shlex.split(command)[2:])
    assert SessionOptions(**knob_options(args)) == options
    assert SessionBackend(SessionOptions()).replay_command("s.cos") == "cosmos run s.cos"


def test_the_banner_names_the_arm_robot_chose() -> None:
    from cosmos_lang.repl.session import SessionBackend
    from cosmos_lang.running.session import SessionOptions

    out = Output(io.StringIO(), color=False)
    assert "a live simulated Franka Emika Panda." in Repl(
        SessionBackend(SessionOptions(robot="panda")), out).banner()
    assert "a live simulated PUMA 560." in Repl(SessionBackend(), out).banner()


def test_repl_and_run_refuse_a_bad_rate_in_the_same_words_and_exit_code(
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    from cosmos_lang import cli

    monkeypatch.setattr("sys.stdin", io.StringIO(""))
    codes, words = [], []
    for argv in (["run", str(ROOT / "examples" / "steps.cos")], ["repl", "--plain"]):
        codes.append(cli.main([*argv, "--servo-rate", "300"]))
        err = capsys.readouterr().err.strip().splitlines()
        words.append(err[-1].split(": ", 1))
    assert codes == [2, 2]
    assert [w[0] for w in words] == ["cosmos run", "cosmos repl"]
    assert words[0][1] == words[1][1]
    assert "divide the 2000 Hz physics rate, got 300 Hz" in words[0][1]


def test_the_repl_checks_a_move_from_where_the_live_arm_is() -> None:
    """After a contact and a move off the surface, the checker of a script cannot tell
    where the arm is; the REPL's can (the live arm's joints and commanded pose), so a
    move the run would refuse before moving is refused before it runs."""
    from cosmos_lang.repl.session import SessionBackend

    backend = SessionBackend()
    for i, text in enumerate(("contact z", "move z 1in"), 1):
        assert backend.execute(text, file="<t>", first_line=i, report=lambda _l: None).ok
    r = backend.execute("move x 12in", file="<t>", first_line=3, report=lambda _l: None)
    assert r.outcome is Outcome.COMPILE_ERROR
    assert "passes near a singularity" in _plain(r.message)
    assert backend.execute("move x 2in", file="<t>", first_line=4, report=lambda _l: None).ok
