"""The force-loop advisor: its figures, its monotonicity, and that it tells in advance
which documented rates cannot serve a short force script."""

from __future__ import annotations

import dataclasses

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from runtime.advisor import MOVE_END_TOL_M, TABLE_STIFFNESS_N_M, Advice, force_loop_advice
from runtime.gains import default_gains, move_gains
from runtime.instructions import Sensor
from runtime.rates import default_dynamics_rate, servo_rate_choices
from runtime.robots import get

ROBOT = get()
RATES = servo_rate_choices()
SENSORS = (Sensor.FINGER, Sensor.WRIST)


def advice(rate: float, sensor: Sensor, latency: int = 0, law: str = "pi") -> Advice:
    return force_loop_advice(rate, default_dynamics_rate(rate), sensor, ROBOT, latency,
                             force_law=law)


def test_the_advice_takes_the_table_stiffness() -> None:
    """``k_env_N_m`` (``--k-env``) is the table's stiffness in the contact the advice
    designs its gains on: the sensor's spring in series with it (None: the plant's
    default)."""
    from runtime.advisor import contact_stiffness_N_m

    m = ROBOT.effective_mass_home_kg["finger"]
    kfs = []
    for k_env in (None, 2.0e4):
        a = force_loop_advice(200.0, 100.0, Sensor.FINGER, ROBOT, k_env_N_m=k_env)
        k_e = contact_stiffness_N_m(Sensor.FINGER, k_env)
        assert a.kf == pytest.approx(default_gains(1 / 200.0, k_e, m).kf)
        kfs.append(a.kf)
    assert kfs[0] != kfs[1]


def test_advice_uses_the_run_time_gains_and_is_frozen() -> None:
    a = advice(200.0, Sensor.FINGER)
    k_e = 1.0 / (1.0 / 5.0e4 + 1.0 / TABLE_STIFFNESS_N_M)
    g = default_gains(1 / 200.0, k_e, ROBOT.effective_mass_home_kg["finger"])
    assert a.kf == pytest.approx(g.kf)
    assert a.friction_limited_error_N == pytest.approx(ROBOT.friction_at_tool_N / (1 + g.kf))
    assert a.problem is None and 10.0 < a.bandwidth_hz < 100.0 and 0.0 < a.damping_ratio < 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.kf = 1.0  # type: ignore[misc]


def test_the_default_rates_serve_and_the_slowest_do_not() -> None:
    for s in SENSORS:
        assert advice(500.0, s).problem is None
        p = advice(10.0, s).problem
        assert p is not None and "10 Hz" in p
    words = advice(100.0, Sensor.WRIST).problem
    assert words is not None
    for figure in ("bandwidth", "damping", "friction-limited error", "100 Hz", "wrist"):
        assert figure in words


@pytest.mark.parametrize("sensor", SENSORS)
def test_a_rate_that_serves_serves_at_every_faster_rate(sensor: Sensor) -> None:
    served = [advice(r, sensor).problem is None for r in sorted(RATES)]
    first = served.index(True)
    assert all(served[first:])


@settings(max_examples=40, deadline=None)
@given(i=st.integers(0, len(RATES) - 2), sensor=st.sampled_from(SENSORS),
       latency=st.integers(0, 2))
def test_faster_is_never_worse(i: int, sensor: Sensor, latency: int) -> None:
    slow, fast = sorted(RATES)[i], sorted(RATES)[i + 1]
    a, b = advice(slow, sensor, latency), advice(fast, sensor, latency)
    assert b.kf >= a.kf - 1e-12
    assert b.friction_limited_error_N <= a.friction_limited_error_N + 1e-12
    assert not (a.problem is None and b.problem is not None)


@settings(max_examples=40, deadline=None)
@given(rate=st.sampled_from(RATES), sensor=st.sampled_from(SENSORS), latency=st.integers(0, 2))
def test_latency_is_never_better(rate: float, sensor: Sensor, latency: int) -> None:
    a, b = advice(rate, sensor, latency), advice(rate, sensor, latency + 1)
    assert b.kf <= a.kf + 1e-12
    assert b.friction_limited_error_N >= a.friction_limited_error_N - 1e-12
    assert not (a.problem is not None and b.problem is None)


@settings(max_examples=30, deadline=None)
@given(rate=st.sampled_from(RATES), scale=st.floats(1.0, 4.0))
def test_more_friction_is_never_better(rate: float, scale: float) -> None:
    heavy = dataclasses.replace(ROBOT, friction_at_tool_N=ROBOT.friction_at_tool_N * scale)
    for s in SENSORS:
        a = advice(rate, s)
        b = force_loop_advice(rate, default_dynamics_rate(rate), s, heavy, force_law="pi")
        assert b.friction_limited_error_N >= a.friction_limited_error_N - 1e-12
        assert not (a.problem is not None and b.problem is None)


SCRIPT = """move joints (0, 45, -180, 0, -45, 2) deg
move joints (0, 45, -180, 0, -45, 0) deg
contact z at -1in/s with damping for 0.1s
force z -8N for 0.4s
force z -3.6N for 0.4s
force z -8N for 0.4s
move x 0.5in at 1in/s
"""


def _scripted(rate: float, sensor: Sensor, law: str | None) -> tuple[bool, float]:
    """(ok, worst steady-state error of the force steps, N) of SCRIPT."""
    from cosmos_lang.running.session import Session, SessionOptions
    from runtime import metrics

    s = Session(SessionOptions(servo_rate_hz=rate, sensor=sensor))
    prog = s.compile(SCRIPT)
    if law is not None:
        prog = tuple(dataclasses.replace(i, gains=dataclasses.replace(i.gains, force_law=law))
                     for i in prog)
    r = s.execute(prog, handle_sigint=False)
    steps = metrics.trace_force_steps(s.simulation.trace)
    worst = max((st_.steady_state_error_N for st_ in steps), default=float("inf"))
    return r.ok, worst


FAST_RATES = [r for r in RATES if r >= 100]
SLOW_RATES = [r for r in RATES if r < 100]


def _meets_or_warned(rate: float, sensor: Sensor, law: str | None = None) -> None:
    ok, worst = _scripted(rate, sensor, law)
    met = ok and worst <= 0.5  # every step within 0.5 N of its set-point
    a = advice(rate, sensor, law=law or "pi")
    assert met or a.problem is not None, (rate, sensor, a.force_law, ok, worst)


@pytest.mark.parametrize("sensor", SENSORS)
@pytest.mark.parametrize("rate", FAST_RATES)
def test_each_rate_meets_its_targets_or_the_advisor_said_so(rate: float, sensor: Sensor) -> None:
    """Move, press, a step down and up, a slide; either every force step gets
    within 0.5 N and the script ends ok, or the advisor warned in advance (and where
    the warning names pi_fc as the remedy, the script meets its targets with it)."""
    _meets_or_warned(rate, sensor)
    fc = advice(rate, sensor, law="pi_fc")
    if advice(rate, sensor).problem is not None and fc.problem is None:
        _meets_or_warned(rate, sensor, "pi_fc")


@pytest.mark.slow
@pytest.mark.parametrize("sensor", SENSORS)
@pytest.mark.parametrize("rate", SLOW_RATES)
def test_each_slow_rate_meets_its_targets_or_the_advisor_said_so(
    rate: float, sensor: Sensor
) -> None:
    _meets_or_warned(rate, sensor)


@pytest.mark.parametrize("sensor", SENSORS)
@pytest.mark.parametrize("rate", [200.0, 125.0])
def test_the_paper_law_and_pi_stay_selectable_and_honest(rate: float, sensor: Sensor) -> None:
    for law in ("pi", "paper"):
        _meets_or_warned(rate, sensor, law)


def test_docs_list_the_advice() -> None:
    from pathlib import Path

    from runtime.advisor import advice_table

    doc = (Path(__file__).resolve().parents[2] / "docs" / "servo.md").read_text()
    assert advice_table(ROBOT) in doc, "regenerate the table: python -m runtime.advisor"


def test_motion_advice_follows_the_gain_rule_and_the_reach_fault() -> None:
    """The probe move against the friction, with the run's own motion gains."""
    from runtime.advisor import motion_advice
    from runtime.decoder import DecoderSettings
    from runtime.sensors import sensor_spec

    fault = DecoderSettings().reach_fault_m
    for rate in servo_rate_choices():
        for sensor in Sensor:
            m = ROBOT.effective_mass_home_kg[sensor.value]
            k_s = sensor_spec(sensor).k_sensor_N_m
            k_e = 1.0 / (1.0 / k_s + 1.0 / TABLE_STIFFNESS_N_M)
            g = move_gains(default_gains(1.0 / rate, k_e, m), 1.0 / rate)
            a = motion_advice(rate, sensor, ROBOT)
            assert a.kp_pos == pytest.approx(g.kp_pos)
            assert a.ki_pos == pytest.approx(g.ki_pos)
            if a.friction_error_m > fault:
                assert a.problem is not None
            if a.friction_error_m > MOVE_END_TOL_M:  # over the 0.1 mm a move ends within
                assert a.problem is not None, (rate, sensor)
    # from 80 Hz up a settling move reaches the 0.05 mm the decoder judges; at 50 Hz and
    # below the PUMA's does not (measured 0.137 mm at 50 Hz), which the advice says
    for rate in (500, 200, 80):
        assert motion_advice(rate, Sensor.FINGER, ROBOT).problem is None
    for rate in (50, 40, 25):
        assert motion_advice(rate, Sensor.FINGER, ROBOT).problem is not None
    # a user's soft gains: the integral designed on them reaches (kp 400 kv 40 ends
    # 0.27 mm off, the outcome says so); a slow loop (kp 100) is warned
    assert motion_advice(500, Sensor.FINGER, ROBOT, kp_pos=400, kv_pos=40).problem is None
    assert motion_advice(500, Sensor.FINGER, ROBOT, kp_pos=100, kv_pos=20).problem is not None



def test_the_impact_peak_bound_is_the_undamped_collision() -> None:
    """|v| √(k_e m) (k_e the sensor's in series with the table's)."""
    import math

    from runtime.advisor import impact_peak_bound_N
    from runtime.sensors import sensor_spec

    for sensor in Sensor:
        k_e = 1.0 / (1.0 / sensor_spec(sensor).k_sensor_N_m + 1.0 / TABLE_STIFFNESS_N_M)
        m = ROBOT.effective_mass_home_kg[sensor.value]
        assert impact_peak_bound_N(-0.0762, sensor, ROBOT) == pytest.approx(
            0.0762 * math.sqrt(k_e * m))
    # the finger at 3 in/s: measured 15.9 N (damped), 5.9 N (undamped) — under the bound
    assert impact_peak_bound_N(0.0762, Sensor.FINGER, ROBOT) == pytest.approx(44.1, abs=0.1)


def test_undamped_user_force_gains_are_named_with_a_damping_kv() -> None:
    """The docs' old `gains force kf 2 kv 30` makes a sampled
    loop with a pole outside the unit circle for every arm and sensor (the damper acts
    through m_z, ``damper_mass_home_kg``); the suggested kv damps it."""
    from runtime.advisor import MIN_ZETA_USER, force_gains_advice
    from runtime.instructions import Gains

    assert force_gains_advice(500, Sensor.FINGER, get("puma560"), Gains()) is None
    for arm in ("puma560", "panda", "ur5"):
        for sensor in Sensor:
            bad = force_gains_advice(500, sensor, get(arm), Gains(kf=3.0, kv_force=30.0))
            assert bad is not None and bad.problem is not None and "kv 30" in bad.problem
            assert bad.damping_ratio < MIN_ZETA_USER
            kv = int(bad.problem.split("; kv ")[1].split()[0])
            fixed = force_gains_advice(500, sensor, get(arm), Gains(kf=3.0, kv_force=kv))
            assert fixed is not None and fixed.damping_ratio >= MIN_ZETA_USER, (arm, sensor)
    for sensor in Sensor:  # the docs' example now, on the default arm at the default rate
        good = force_gains_advice(500, sensor, get("puma560"), Gains(kf=3.0, kv_force=150.0))
        assert good is not None and good.problem is None, good


def test_user_force_gains_past_the_margin_or_under_the_friction_are_named() -> None:
    """`gains force kf 2 kv 250` on the UR5 with the wrist at
    250 Hz puts ω_f T at 1.19 (the gains rule keeps 1.05; the prototype diverged near 1.3)
    and the slide rang 21 N off and saturated. A k_f under the derived one that leaves
    more than 6 N to the PUMA's 20 N friction makes steps creep."""
    from runtime.advisor import force_gains_advice
    from runtime.instructions import Gains

    past = force_gains_advice(250, Sensor.WRIST, get("ur5"), Gains(kf=2.0, kv_force=250.0))
    assert past is not None and past.problem is not None and "past the margin" in past.problem
    low = force_gains_advice(500, Sensor.FINGER, get("puma560"), Gains(kf=1.0, kv_force=150.0))
    assert low is not None and low.problem is not None and "too low" in low.problem


def test_the_paper_law_is_not_called_undamped_for_its_missing_integral() -> None:
    """With `gains force law paper` (k_i = 0) the integral's unused state is a pole at
    z = 1 exactly, which would read as 'the force loop is unstable or undamped … use a
    faster servo rate' at 1000 Hz: that state is dropped."""
    from runtime.advisor import force_gains_advice
    from runtime.instructions import Gains

    for sensor in Sensor:
        for hz in (500, 1000, 2000):
            a = force_loop_advice(hz, 100, sensor, ROBOT, force_law="paper")
            assert 0.2 < a.damping_ratio < 1.0, (sensor, hz, a)
            assert a.problem is None or "integral" in a.problem, (sensor, hz, a.problem)
    # what it says instead: the friction the missing integral leaves (finger, 200 Hz)
    paper = force_loop_advice(200, 100, Sensor.FINGER, ROBOT, force_law="paper").problem
    assert paper is not None and "no integral" in paper and "unstable" not in paper
    for sensor in Sensor:
        b = force_gains_advice(500, sensor, ROBOT, Gains(kf=3.0, kv_force=150.0, ki_force=0.0))
        assert b is not None and b.problem is None


def test_a_position_loop_too_slow_to_vouch_for_is_named_on_every_arm() -> None:
    """`robot panda; rates servo 20Hz; move to (266.9, 40,
    460.3) mm` ended 10.9 mm off (not_reached) and the ½ in probe said 0.2 mm. Under 25 Hz
    (a reach allowance over 1 s) the advice warns on every arm; longer probes are taken."""
    from runtime.advisor import MOTION_PROBES_M, motion_advice

    assert max(MOTION_PROBES_M) >= 0.05
    for arm in ("puma560", "panda", "ur5"):
        for sensor in Sensor:
            for hz in (10, 16, 20):
                assert motion_advice(hz, sensor, get(arm)).problem is not None, (arm, hz)
            assert motion_advice(100, sensor, get(arm)).problem is None, arm


def test_the_kv_hint_points_into_the_damping_band_from_the_users_kv() -> None:
    """A user's force loop that is not damped gets one direction for kv: too little kv
    ("kv N or more"), or too much, where the sampled damper itself diverges ("a lower kv
    damps it: A to B"); never "or more" for a kv already above the band."""
    import re

    from runtime.advisor import force_gains_advice
    from runtime.instructions import Gains

    puma = get("puma560")
    high = force_gains_advice(100, Sensor.FINGER, puma, Gains(kf=0.2, kv_force=300.0))
    assert high is not None and high.problem is not None
    band = re.search(r"a lower kv damps it: (\d+) to (\d+)", high.problem)
    assert band and int(band.group(1)) <= int(band.group(2)) < 300, high.problem
    low = force_gains_advice(100, Sensor.FINGER, puma, Gains(kf=0.2, kv_force=10.0))
    assert low is not None and low.problem is not None
    more = re.search(r"kv (\d+) or more damps it", low.problem)
    assert more and int(more.group(1)) > 10, low.problem


def test_user_force_gains_whose_damper_overcorrects_every_tick_are_named() -> None:
    """Issue 18 item 4.3: `gains force kv 600 ki 1096` on the FR3 with the wrist at 500 Hz
    (k_v T m_z/m = 1.65 per tick) saturated the actuators on a 54.5 N press after a
    contact, and `cosmos check` said nothing: the 1-D loop reads damped (ζ 0.17), the
    tool's rocking on the contact is not in it. Named at the gains line with the kv that
    keeps it; kv 470 (1.29, measured to hold) and every derived gain are not."""
    from runtime.advisor import DAMPER_STEP_MAX, contact_stiffness_N_m, force_gains_advice
    from runtime.gains import default_gains
    from runtime.instructions import Gains

    bad = force_gains_advice(500, Sensor.WRIST, get("fr3"), Gains(kv_force=600.0,
                                                                  ki_force=1096.0))
    assert bad is not None and bad.problem is not None and "sampled bound" in bad.problem
    kv = int(bad.problem.split("; kv ")[1].split()[0])
    assert 470 < kv < 600
    fixed = force_gains_advice(500, Sensor.WRIST, get("fr3"), Gains(kv_force=float(kv),
                                                                    ki_force=1096.0))
    assert fixed is not None and fixed.problem is None
    for arm in ("puma560", "panda", "ur5", "fr3"):
        d = get(arm)
        for sensor in Sensor:
            for hz in (200, 250, 400, 500, 1000, 2000):
                m = d.effective_mass_home_kg[sensor.value]
                m_z = max(m, d.damper_mass_home_kg.get(sensor.value, m))
                ok = force_gains_advice(hz, sensor, d, Gains(ki_force=1096.0))
                assert ok is None or "sampled bound" not in str(ok.problem), (arm, sensor, hz)
                g = default_gains(1.0 / hz, contact_stiffness_N_m(sensor, None), m,
                                  m_z_kg=m_z, friction_at_tool_N=d.friction_at_tool_N)
                assert g.kv_force * m_z / (m * hz) < DAMPER_STEP_MAX, (arm, sensor, hz)


def test_a_slide_counts_the_surface_friction_under_the_press() -> None:
    """The docs' kp 400 kv 43 on the PUMA's wrist: a 25 mm move reaches in free space, a
    25 mm slide under an 82 N press on the table (µ 0.5) does not (measured 10.3 mm off,
    the docs campaign's C8); the error grows with the press."""
    from runtime.advisor import motion_advice

    def err(surface_N: float) -> tuple[float, str | None]:
        a = motion_advice(500.0, Sensor.WRIST, get("puma560"), kp_pos=400.0, kv_pos=43.0,
                          surface_friction_N=surface_N, distance_m=0.025)
        return a.friction_error_m, a.problem

    free_m, free_problem = err(0.0)
    light_m, _ = err(0.5 * 20.0)
    firm_m, firm_problem = err(0.5 * 82.0)
    assert free_problem is None and free_m < light_m < firm_m
    assert firm_problem is not None and "surface's 41 N under the press" in firm_problem
