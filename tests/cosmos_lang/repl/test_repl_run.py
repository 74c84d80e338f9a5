"""The REPL and `cosmos run` are one simulation: a script typed into the REPL statement by
statement (as a user types it: the prompt's reader, one input per statement or block)
gives the trace `cosmos run` gives for the file, tick for tick — the CSV text identical,
no tolerance. A run that faults stops there; the REPL goes on with the next input, so
its trace is compared up to the run's last tick."""

from __future__ import annotations

import argparse
import contextlib
import io
from pathlib import Path

import pytest

from cosmos_lang import cli
from cosmos_lang.repl import prompt
from cosmos_lang.repl.prompt import Output, Repl
from cosmos_lang.repl.session import SessionBackend

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = sorted((ROOT / "examples").glob("*.cos"))


def _run_trace(script: Path, options: list[str], out: Path) -> tuple[int, list[str]]:
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        rc = cli.main(["run", str(script), "--trace", str(out), "-q", *options])
    return rc, out.read_text().splitlines()


def _repl_trace(script: Path, options: list[str], out: Path) -> tuple[int, list[str], str]:
    """The script typed into `cosmos repl OPTIONS` (piped: the same reader splits it into
    inputs), then ``:trace``."""
    parser = argparse.ArgumentParser()
    prompt.add_arguments(parser)
    backend = SessionBackend.from_args(parser.parse_args(options))
    backend.start()
    shown = io.StringIO()
    repl = Repl(backend, Output(shown, color=False))
    rc = repl.run_piped(io.StringIO(script.read_text() + f"\n:trace {out}\n"))
    return rc, out.read_text().splitlines(), shown.getvalue()


def _same_simulation(script: Path, options: list[str], tmp_path: Path) -> None:
    rc_run, run = _run_trace(script, options, tmp_path / "run.csv")
    rc_repl, repl, shown = _repl_trace(script, options, tmp_path / "repl.csv")
    assert run[0] == repl[0]  # the same columns
    if rc_run == 0:
        assert rc_repl == 0, shown
        assert len(repl) == len(run)
    else:  # the run stopped at its fault; the REPL's session went on after it
        assert rc_repl == 1 and "fault" in shown
        assert len(repl) >= len(run)
    first = next((i for i, (a, b) in enumerate(zip(run, repl, strict=False)) if a != b), None)
    assert first is None, f"tick {first}:\n run  {run[first]}\n repl {repl[first]}"


@pytest.mark.slow
@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_typed_into_the_repl_gives_the_runs_trace(
        script: Path, tmp_path: Path) -> None:
    _same_simulation(script, [], tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("sensor", ["finger", "wrist"])
@pytest.mark.parametrize("lines", [
    # the preload after a contact without damping is ramped in, in both
    ("contact z at -4in/s", "free x for 0.5s"),
    # ... and after a guarded move that ends on contact
    ("move z -1in until contact", "force z -10oz for 0.3s"),
], ids=["contact-free", "until-contact-force"])
def test_a_contact_then_a_force_holds_in_the_repl_as_in_the_run(
        lines: tuple[str, ...], sensor: str, tmp_path: Path) -> None:
    script = tmp_path / "s.cos"
    script.write_text("\n".join(lines) + "\n")
    _same_simulation(script, ["--servo-rate", "200", "--sensor", sensor], tmp_path)
