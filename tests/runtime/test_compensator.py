"""The force compensator (runtime/compensator.py): its sampled contact model's deadbeat
and stop, eq. 22/23 at rest, a run through the servo's hook, and the issue's target on
Figures 5 and 6 (friction on): not worse than the default law ``pi`` at 200 and 500 Hz
for either sensor."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from runtime.compensator import ContactModel, ForceCompensator, plant_contact_model
from runtime.gains import FORCE_LAWS

U_Z = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
K, M, C = 47619.0, 7.2, 57.0
ROOT = Path(__file__).resolve().parents[2]


def _comp(T: float, friction_N: float = 0.0) -> ForceCompensator:
    return ForceCompensator(ContactModel(K, M, None, friction_N, C), U_Z, T,
                            m_z_kg=13.4, kf=5.5, ki=100.0, kv=99.0)


def _period(F: float, v: float, w: float, T: float, n: int = 200) -> tuple[float, float]:
    """The contact m ẍ + c ẋ + k x = w over one period, finely integrated; returns the
    reading k x + c ẋ and the velocity at its end."""
    x = (F - C * v) / K
    h = T / n
    for _ in range(n):  # semi-implicit Euler, fine enough for 1e-3 relative
        v += h * (w - K * x - C * v) / M
        x += h * v
    return K * x + C * v, v


@pytest.mark.parametrize("T", [1 / 200, 1 / 500])
def test_the_model_deadbeat_rests_at_the_setpoint_in_two_periods(T: float) -> None:
    c = _comp(T)
    F, v = -9.0, -0.02  # moving towards −11 N
    w1 = c.deadbeat(F, v, -11.0)
    F, v = _period(F, v, w1, T)
    w2 = c.deadbeat(F, v, -11.0)
    F, v = _period(F, v, w2, T)
    assert abs(F + 11.0) < 0.05
    assert abs(v) < 2e-4


@pytest.mark.parametrize("T", [1 / 200, 1 / 500])
def test_stop_at_period_end_brings_the_contact_to_rest_where_it_says(T: float) -> None:
    c = _comp(T)
    w, F_rest = c.stop_at_period_end(-9.0, -0.03)
    F, v = _period(-9.0, -0.03, w, T)
    assert abs(v) < 2e-4
    assert abs(F - F_rest) < 0.02
    assert F_rest < -9.0 - C * -0.03  # further along the motion than the spring is now


def test_at_rest_the_compensator_is_eq23_with_the_integral() -> None:
    c = _comp(1 / 500, friction_N=20.0)
    c.set_desired(-10.0)
    I = 0.0
    for F in (-10.0, -9.5, -9.7, -9.9):  # no set-point step, no motion
        I += c.ki_T * (-10.0 - F)
        assert c.command(F, 0.0) == pytest.approx((1 + c.kf) * -10.0 - c.kf * F + I)
        assert not c.braking


def test_a_steps_first_tick_adds_the_breakaway_and_motion_is_braked() -> None:
    c = _comp(1 / 200, friction_N=20.0)
    c.set_desired(-5.0)
    c.command(-5.0, 0.0)
    c.command(-5.0, 0.0)  # steady
    c.set_desired(-10.0)
    f_pi = (1 + c.kf) * -10.0 + c.kf * 5.0 + c.integral_N + c.ki_T * -5.0
    assert c.command(-5.0, 0.0) == pytest.approx(f_pi - c.kick_N)
    # the next tick, fast towards −10 N: the command brakes (pushes less than eq. 23)
    f = c.command(-9.0, -0.03)
    assert c.braking
    f_eq23 = (1 + c.kf) * -10.0 + c.kf * 9.0 + c.integral_N
    assert f > f_eq23


def test_compensator_is_a_force_law() -> None:
    assert "compensator" in FORCE_LAWS


def test_the_plant_contact_model_carries_the_contact_damping() -> None:
    from runtime.plant import PlantConfig
    from runtime.simulation import SimConfig, Simulation

    sim = Simulation(SimConfig(servo_rate_hz=500.0, plant=PlantConfig()))
    m = plant_contact_model(sim)
    assert m.damping_N_s_m == pytest.approx(sim.plant.contact_damping_N_s_m)
    assert m.damping_N_s_m > 0.0 and m.friction_N > 0.0


def test_a_run_under_the_compensator_holds_the_force() -> None:
    from runtime.decoder import Decoder
    from runtime.identify import _program
    from runtime.instructions import Gains
    from runtime.plant import PlantConfig
    from runtime.simulation import SimConfig, Simulation

    sim = Simulation(SimConfig(servo_rate_hz=500.0, plant=PlantConfig()))
    prog = [replace(i, gains=Gains(force_law="compensator")) for i in _program([5.0, 10.0])]
    dec = Decoder(prog)
    res = sim.run(dec, max_time_s=3.0)
    assert res.ok, res.fault
    assert sim.servo.compensator is not None
    assert dec.outcomes[-1].force_end_N[2] == pytest.approx(-10.0, abs=0.3)


def _figures(script: str, servo_hz: float, law: str) -> tuple[float, float, float]:
    """(slowest rise ms of the steps after the first, worst steady-state error oz, largest
    overshoot %) of an example script run with every instruction's force law replaced,
    friction on, dynamics 100 Hz (as bench/reproduction.py's compensator table)."""
    from cosmos_lang.language.compiler import Compiler
    from cosmos_lang.language.units import OZ_N
    from cosmos_lang.running.session import Session, SessionOptions
    from cosmos_lang.running.summary import summarize

    s = Session(SessionOptions(servo_rate_hz=servo_hz, dynamics_rate_hz=100.0),
                file=script)
    s.compiler = Compiler(script)
    s.compiler.compile((ROOT / script).read_text())
    prog = s.compiler.program()
    prog = replace(prog, instructions=tuple(
        replace(i, gains=replace(i.gains, force_law=law)) for i in prog.instructions))
    r = s.execute(prog, handle_sigint=False)
    assert r.fault is None, r.fault
    steps = [st for st in summarize(s, r).steps if st.kind == "force"]
    real = [st for st in steps[1:] if st.rise_time_s is not None]
    assert real
    return (max(st.rise_time_s or 0.0 for st in real) * 1e3,
            max(st.steady_state_error_N for st in steps) / OZ_N,
            max(st.overshoot_pct or 0.0 for st in real))


@pytest.mark.parametrize("script", ["examples/figure5.cos", "examples/figure6.cos"])
@pytest.mark.parametrize("servo_hz", [200.0, 500.0])
def test_not_worse_than_the_default_law_on_figures_5_and_6(script: str,
                                                           servo_hz: float) -> None:
    """The issue's target, cell by cell as the reproduction table compares them
    (within 3 %): rise, steady-state error and overshoot no worse than ``pi``'s, and
    better in at least one."""
    pi = _figures(script, servo_hz, "pi")
    comp = _figures(script, servo_hz, "compensator")
    for name, a, b in zip(("rise", "error", "overshoot"), comp, pi, strict=True):
        assert a <= 1.03 * b, f"{name}: compensator {a:.3f} against pi {b:.3f}"
    assert any(a < 0.97 * b for a, b in zip(comp, pi, strict=True)), (comp, pi)


def test_a_tool_lighter_than_its_wrist_payload_gets_a_one_mass_contact_model(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The Kinova's light wrist shows less mass at the tool than the wrist sensor's payload
    (the payload's centre off the tool point): the two-mass split had a negative arm mass
    and the run ended in an internal error (the docs campaign's T1). Now a located fault
    the checker warned about (the gains line)."""
    from cosmos_lang.cli import main
    from tests.campaign.repros import DOCS_REPROS

    f = tmp_path / "t1.cos"
    f.write_text(DOCS_REPROS["T1 kinova compensator internal error"])
    assert main(["run", "-q", str(f)]) == 1
    err = capsys.readouterr().err
    assert "internal error" not in err
    assert f"{f}:6:1: fault:" in err
