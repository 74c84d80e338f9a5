"""Check and run held together on every rule they share (runtime/rules.py, runtime/rates.py).

Each test puts the checker's verdict (``cosmos check``: the language's checker) next to
what the run-time does (the Simulation's acceptance, the decoder's behaviour on the
kinematic stand-in of tests/runtime/test_decoder.py, the advisor's probe), so a rule
changed on one side only fails here.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_decoder import X_HOME, FakeSim, T, ins  # the decoder's stand-in (same folder)

from cosmos_lang.language.check import check
from cosmos_lang.language.compiler import Compiler
from cosmos_lang.language.parser import parse
from runtime import rules
from runtime.decoder import Decoder, DecoderSettings, Ending
from runtime.instructions import (
    Approach,
    ContactGuard,
    Kind,
    Limits,
    MoveRelative,
    Sensor,
)
from runtime.rates import PHYSICS_RATE_HZ
from runtime.rules import CONTACT_THRESHOLD_N, PRELOAD_N, ReachRule, plan_straight_move
from runtime.sensors import sensor_spec


def _errors(text: str, **kw: Any) -> list[str]:
    return [d.message for d in check(parse(text, "t.cos"), **kw) if d.is_error]


# --- the rates ------------------------------------------------------------------------


class _PlantReachedError(Exception):
    """The Simulation got past its rate rules to building the plant: it accepted them."""


@pytest.fixture
def run_accepts(monkeypatch: pytest.MonkeyPatch) -> Any:
    """Whether the Simulation accepts rates (servo, dynamics or None): its constructor,
    stopped where it would build the plant."""
    import runtime.plant
    from runtime.simulation import SimConfig, SimConfigError, Simulation

    def no_plant(*args: Any, **kwargs: Any) -> None:
        raise _PlantReachedError

    monkeypatch.setattr(runtime.plant, "Plant", no_plant)

    def accepts(servo_hz: float, dynamics_hz: float | None = None) -> bool:
        try:
            Simulation(SimConfig(servo_rate_hz=servo_hz, dynamics_rate_hz=dynamics_hz))
        except SimConfigError:
            return False
        except _PlantReachedError:
            return True
        raise AssertionError("unreachable: the plant is not built")

    return accepts


def _check_accepts(servo_hz: float, dynamics_hz: float | None = None) -> bool:
    text = f"rates servo {servo_hz:.10g}Hz"
    if dynamics_hz is not None:
        text += f" dynamics {dynamics_hz:.10g}Hz"
    return not _errors(text + "\n")


def test_check_and_run_accept_the_same_servo_rates(run_accepts: Any) -> None:
    """Every servo rate 1..2000 Hz (and some between): ``cosmos check``'s verdict at the
    ``rates`` line is the Simulation's; every accepted rate steps the physics a whole
    number of times per servo period (what the rule is for)."""
    dt = 1.0 / PHYSICS_RATE_HZ
    rates = [*range(1, PHYSICS_RATE_HZ + 1), 2000 / 3, 2000 / 7, 333.3, 9.5, 10.5, 2000.5]
    accepted = []
    for r in rates:
        ok = _check_accepts(r)
        assert ok == run_accepts(r), f"{r:g} Hz: check {'accepts' if ok else 'refuses'} it"
        if ok:
            accepted.append(r)
            n_sub = round((1.0 / r) / dt)
            assert abs(n_sub * dt - 1.0 / r) < 1e-12, f"{r:g} Hz: {1 / r / dt} physics steps"
    from runtime.rates import DEFAULT_SERVO_RATE_HZ, PAPER_SERVO_RATE_HZ

    assert {DEFAULT_SERVO_RATE_HZ, PAPER_SERVO_RATE_HZ} <= set(accepted)


def test_check_and_run_accept_the_same_dynamics_rates(run_accepts: Any) -> None:
    """For each servo rate both accept, every dynamics rate 1 Hz up to it (and some
    between): the same verdict; an accepted one is a whole number of servo periods."""
    from runtime.rates import servo_rate_choices

    for servo in servo_rate_choices():
        for dyn in [*range(1, servo + 1), servo / 3, servo * 0.7, servo + 1]:
            ok = _check_accepts(servo, dyn)
            assert ok == run_accepts(servo, dyn), f"servo {servo} Hz, dynamics {dyn:g} Hz"
            if ok:
                assert abs(servo / dyn - round(servo / dyn)) < 1e-9


# --- the contact threshold ------------------------------------------------------------


def _decoder_contact_force_N(sensor: Sensor) -> float:
    """The force (N, along the approach) at which the decoder ends a contact's approach
    with this sensor: the stand-in's table spring, approached at 2 mm/s (0.1 N a tick)."""
    sim = FakeSim(table_z=X_HOME[2] - 0.001)
    sim.plant.sensor = sensor_spec(sensor)
    guard = ContactGuard((0.0, 0.0, -1.0), CONTACT_THRESHOLD_N, 0.05)
    dec = Decoder([ins(Approach((0.0, 0.0, -0.002)), kind=Kind.APPROACH, contact=guard)])
    dec.begin(sim)
    for _ in range(20000):
        sim.sense()
        if not dec.tick(sim):
            break
        sim.advance()
    (out,) = dec.outcomes
    assert out.ended is Ending.CONTACT
    return -out.force_end_N[2]


@pytest.mark.parametrize("sensor", list(Sensor))
def test_the_checker_holds_the_contact_threshold_the_decoder_detects(sensor: Sensor) -> None:
    """``limit force`` under the force at which the decoder detects this sensor's contact
    (the wrist's payload floor, 2.04 N) is an error at an ``until contact``; at it, none.
    The decoder detects a hair above it (one tick of the approach)."""
    threshold = rules.sensor_contact_threshold_N(sensor)
    detected = _decoder_contact_force_N(sensor)
    assert threshold < detected <= threshold + 0.11
    move = f"sensor {sensor.value}\nlimit force {{}}N\nmove z -1in until contact\n"
    below = _errors(move.format(threshold * (1 - 1e-3)))
    assert below and "contact threshold" in below[0]
    assert not _errors(move.format(threshold))
    # `contact`: its 1 N preload, or the threshold where that is higher
    contact = f"sensor {sensor.value}\nlimit force {{}}N\ncontact z\n"
    floor = max(threshold, PRELOAD_N)
    assert _errors(contact.format(floor * (1 - 1e-3)))
    assert not _errors(contact.format(floor))


def test_the_wrist_threshold_is_the_payload_floor() -> None:
    """The decoder's settings raise the language's 0.5 N by the rule (the wrist over it,
    the finger not), and the loop's contact onset uses the same rule."""
    ds = DecoderSettings()
    for sensor in Sensor:
        m = sensor_spec(sensor).mass_past_kg
        assert ds.contact_threshold_N(CONTACT_THRESHOLD_N, m) == \
            rules.sensor_contact_threshold_N(sensor)
    assert rules.sensor_contact_threshold_N(Sensor.FINGER) == CONTACT_THRESHOLD_N
    assert rules.sensor_contact_threshold_N(Sensor.WRIST) > 2 * CONTACT_THRESHOLD_N


# --- the straight-move plan -----------------------------------------------------------

MOVES = [  # (distance m, duration s, limit m/s): timed moves, with and without a limit
    (0.0254, 0.5, 0.0508),  # 1 in in 0.5 s under 2 in/s: the limit stretches it
    (0.0254, 1.0, 0.0508),  # ... in 1 s: within the limit
    (0.0508, 0.3, 0.254),  # 2 in in 0.3 s: the acceleration stretches it, limit or not
    (0.0508, 0.3, 0.127),  # ... under 5 in/s: the limit stretches it further
    (2.0, 1.0, 0.8),  # 2 m in 1 s: the 0.5 m/s cap binds first; the limit does not
    (0.6, 3.0, 0.1),  # a long cruise under the limit
]


def _decoder_trajectory_ticks(d_m: float, duration_s: float | None,
                              limit_m_s: float | None) -> tuple[int, bool]:
    """(the tick on which the decoder's set-point reaches the target, stretched) of a
    straight move along x run on the stand-in."""
    sim = FakeSim()
    target = X_HOME[0] + d_m
    instr = ins(MoveRelative((d_m, 0.0, 0.0, 0.0, 0.0, 0.0), duration_s=duration_s),
                limits=Limits(speed_m_s=limit_m_s), on_reached=True)
    dec = Decoder([instr])
    dec.begin(sim)
    k_end = None
    for k in range(100000):
        sim.sense()
        if not dec.tick(sim):
            break
        if k_end is None and sim.setpoint.x_d[0] == target:
            k_end = k
        sim.advance()
    assert k_end is not None
    return k_end, dec.outcomes[0].stretched


@pytest.mark.parametrize("d_m, t_s, limit", MOVES)
def test_the_decoder_runs_the_planned_trapezoid(d_m: float, t_s: float, limit: float) -> None:
    """``runtime.rules.plan_straight_move`` is the trajectory the decoder runs: it ends on
    the first tick at or past the plan's duration, stretched as the plan says."""
    for lim in (None, limit):
        plan = plan_straight_move(d_m, duration_s=t_s, limit_m_s=lim)
        k_end, stretched = _decoder_trajectory_ticks(d_m, t_s, lim)
        assert k_end == math.ceil(plan.duration_s / T - 1e-6), (lim, plan)
        assert stretched == plan.stretched


@pytest.mark.parametrize("d_m, t_s, limit", MOVES)
def test_the_checker_refuses_a_timed_move_the_limit_would_stretch(
        d_m: float, t_s: float, limit: float) -> None:
    """``limit speed`` under a timed move's peak is an error exactly when the limit makes
    the decoder's trajectory longer than it is without the limit."""
    longer = (_decoder_trajectory_ticks(d_m, t_s, limit)[0]
              > _decoder_trajectory_ticks(d_m, t_s, None)[0])
    errors = [e for e in _errors(f"limit speed {limit!r}m/s\nmove x {d_m!r}m in {t_s!r}s\n")
              if "the run refuses it before the arm moves" not in e]  # (the line rule's)
    assert bool(errors) == longer, errors


# --- the reach verdict ----------------------------------------------------------------


@pytest.fixture
def verdicts(monkeypatch: pytest.MonkeyPatch) -> list[ReachRule]:
    """Every ``ReachRule.verdict`` call's rule, from anywhere."""
    calls: list[ReachRule] = []
    verdict = ReachRule.verdict

    def spy(self: ReachRule, *args: Any, **kwargs: Any) -> Any:
        calls.append(self)
        return verdict(self, *args, **kwargs)

    monkeypatch.setattr(ReachRule, "verdict", spy)
    return calls


def test_decoder_and_advisor_judge_a_move_by_the_same_verdict(
        verdicts: list[ReachRule]) -> None:
    """The decoder's ``reached``/``not_reached`` and the advisor's probe both come from
    ``ReachRule.verdict``, with the same tolerances (the decoder's defaults)."""
    from runtime.advisor import motion_advice
    from runtime.robots import get

    sim = FakeSim()
    sim.stick_m = np.array([0.015, 0.0, 0.0])  # friction leaves it 15 mm off: not reached
    dec = Decoder([ins(MoveRelative((0.02, 0.0, 0.0, 0.0, 0.0, 0.0)), on_reached=True)])
    dec.begin(sim)
    from runtime.errors import Fault

    with pytest.raises(Fault, match="did not reach"):
        for _ in range(100000):
            sim.sense()
            if not dec.tick(sim):
                break
            sim.advance()
    assert verdicts and all(r == DecoderSettings().reach for r in verdicts)
    n_decoder = len(verdicts)
    motion_advice(200.0, Sensor.FINGER, get("puma560"))
    assert len(verdicts) > n_decoder
    assert all(r == ReachRule() for r in verdicts[n_decoder:])
    assert ReachRule() == DecoderSettings().reach


def test_reach_allowance_is_the_rule_s() -> None:
    ds = DecoderSettings()
    for kp in (0.0, 10.0, 576.0, 1e4):
        assert ds.reach_allowance_s(kp) == ReachRule().allowance_s(kp)


# --- the contact the advice assumes (--k-env) ------------------------------------------


def test_the_advice_takes_the_run_s_table_stiffness() -> None:
    """``contact_stiffness_N_m`` is the plant's own eq. 19 (the sensor in series with the
    table) at any ``k_env``, and a run with ``--k-env`` gets the warnings ``cosmos check
    --k-env`` gives (the impact bound depends on it)."""
    from cosmos_lang.running.session import Session, SessionOptions
    from runtime.plant import Plant, PlantConfig

    for sensor in Sensor:
        for k_env in (2.0e4, None):
            plant = Plant(PlantConfig(sensor=sensor, **({} if k_env is None else
                                                        {"k_env_N_m": k_env})))
            assert rules.contact_stiffness_N_m(sensor, k_env) == plant.k_effective_N_m
    text = "limit force 12N\ncontact z at -4in/s\nforce z -5N for 0.5s\n"
    by_k: dict[float | None, list[str]] = {}
    for k_env in (None, 2.0e4):
        c = Compiler("t.cos", k_env_N_m=k_env)
        c.compile(text)
        session = Session(SessionOptions(k_env_N_m=k_env), file="t.cos")
        session.compiler.compile(text)
        assert session.compiler.diagnostics == c.diagnostics
        by_k[k_env] = [d.message for d in c.diagnostics]
    assert by_k[None] != by_k[2.0e4]  # the table's stiffness changed the advice


def test_check_and_run_print_the_same_warnings_with_k_env(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``cosmos run --k-env`` and ``cosmos check --k-env``: the same warnings."""
    from cosmos_lang import cli

    path = tmp_path / "t.cos"
    path.write_text("limit force 12N\ncontact z at -4in/s\nforce z -5N for 0.05s\n")
    assert cli.main(["check", str(path)]) == 0
    default = capsys.readouterr().err
    assert cli.main(["check", "--k-env", "2e4", str(path)]) == 0
    checked = capsys.readouterr().err
    assert "warning" in checked and checked != default  # the impact bound moved with k_env
    cli.main(["run", str(path), "-q", "--k-env", "2e4"])
    assert checked.strip() in capsys.readouterr().err
