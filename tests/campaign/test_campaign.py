"""The generated campaign at CI size (issue 9): 40 valid scripts across every documented
servo rate and both sensors, run in-process, two through the CLI.

Asserted: every generated script passes `check`; no traceback, no hang, no NaN, no
unlocated error, no check/run disagreement. Faults and forces off their set-point are
counted by bench/campaign.py (FINDINGS.md) — not asserted here while they are open.
"""

from __future__ import annotations

import collections

import pytest

from runtime import robots
from tests.campaign.classify import (
    Result,
    check,
    language_arms,
    run_cli,
    run_script,
    shortest,
)
from tests.campaign.generator import DOCUMENTED_SERVO_RATES_HZ, Arm, Script, generate

SEED = 20261215
N = 40
FORBIDDEN = ("invalid", "traceback", "hang", "nan", "check_run_disagreement", "unlocated",
             "ok_force_off:unreported", "ok_torque_off:unreported")
"""``:unreported``: a run ending off its set-point must say so in its summary (issue 9.4)."""


def test_generator_is_deterministic_and_covers_rates_and_sensors() -> None:
    a, b = generate(SEED, 32), generate(SEED, 32)
    assert [s.text for s in a] == [s.text for s in b]
    assert {s.servo_hz for s in a} == {*DOCUMENTED_SERVO_RATES_HZ, None}
    assert {s.sensor for s in a} == {"finger", "wrist"}
    assert generate(SEED + 1, 4)[0].text != a[0].text


@pytest.mark.parametrize("name", robots.names())
def test_generated_scripts_always_pass_check(name: str) -> None:
    if name not in language_arms():
        pytest.skip(f"the checker and the Session cannot select {name} yet")
    arm = Arm.of(name)
    failed = []
    for s in generate(SEED, 300, arm):
        ok, diags = check(s)
        if not ok:
            failed.append((s.text, [d.message for d in diags]))
    assert not failed, failed[:3]


def test_generator_writes_the_documented_statements() -> None:
    text = "\n".join(s.text for s in generate(SEED, 300))
    for word in ("sensor wrist", "rates servo", "dynamics", "gains ", "frame force",
                 "limit force", "limit speed", "\nspeed ", "contact z", "with damping",
                 "within", "force z", "free x", "torque rz", "move x", "move to",
                 "move joints", "home", "wait ", "wait until", "until contact",
                 "until force", "repeat", "proc step", "step(", "let "):
        assert word in text, word


def test_generator_picks_the_scenes_and_tools_the_checker_knows() -> None:
    """Issue 16: `scene` and `tool` settings (tests/campaign/generator.py, SCENES/TOOLS)
    once the checker accepts them; every such script passes `check`."""
    from tests.campaign.generator import SCENES, TOOLS, supported

    known = {tag for stmt, tag in SCENES + TOOLS if supported(stmt)}
    if not known:
        pytest.skip("the checker has no `scene`/`tool` statements yet")
    scripts = generate(SEED, 200)
    features = collections.Counter(f for s in scripts for f in s.features)
    assert all(features[tag] > 0 for tag in known), (known, features)
    failed = [s.text for s in scripts if known & set(s.features) and not check(s)[0]]
    assert not failed, failed[:3]


def test_classifier_names_a_clean_fault_with_its_line() -> None:
    text = "move z -2mm\ncontact x at 1in/s within 20mm\nmove z 1in\n"
    r = run_script(Script(0, 0, text, "finger", None, None, "puma560"))
    assert (r.cls, r.line) == ("fault:no_contact", 2)


def test_classifier_names_an_invalid_script() -> None:
    r = run_script(Script(0, 0, "force z 3in\n", "finger", None, None, "puma560"))
    assert (r.cls, r.line) == ("invalid", 1)


def test_classifier_ok_for_a_pressing_script() -> None:
    text = "contact z at -2in/s with damping\nforce z -20oz for 1s\nmove z 1in\n"
    r = run_script(Script(0, 0, text, "finger", 500, None, "puma560"))
    assert r.cls == "ok", r.detail


def test_shortest_picks_the_fewest_lines() -> None:
    s1 = Script(1, 0, "a\nb\nc\n", "finger", None, None, "puma560")
    s2 = Script(2, 0, "a\nb\n", "finger", None, None, "puma560")
    res = [Result(1, "fault:x"), Result(2, "fault:x")]
    assert shortest(res, {1: s1, 2: s2})["fault:x"].index == 2


@pytest.mark.slow
def test_campaign_ci_size() -> None:
    scripts = generate(SEED, N)
    results = [run_script(s, wall_cap_s=30.0) for s in scripts]
    counts = collections.Counter(r.cls for r in results)
    bad = [(r.cls, r.line, r.detail, scripts[r.index].text) for r in results
           if r.family in FORBIDDEN]
    assert not bad, (dict(counts), bad[:3])


@pytest.mark.slow
def test_campaign_through_the_cli() -> None:
    for s in generate(SEED, 2):
        cli = run_cli(s, timeout_s=60.0)
        assert cli.get("check") == 0, cli
        assert cli.get("cls") in ("ok", "fault"), cli


def _session_honours_robot(name: str) -> bool:
    """Whether a script's `robot NAME` line reaches the simulated arm (FINDINGS D9)."""
    from cosmos_lang.language.compiler import Compiler
    from cosmos_lang.running.session import Session

    c = Compiler("probe.cos")
    c.compile(f"robot {name}\n")
    session = Session()
    session.compiler = c
    return getattr(getattr(session.simulation, "robot", None), "name", None) == name


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in robots.names() if n != robots.DEFAULT_ROBOT])
def test_campaign_other_arms(name: str) -> None:
    if name not in language_arms():
        pytest.skip(f"a script cannot pick {name} yet (no `robot {name}` in the checker)")
    if not _session_honours_robot(name):
        pytest.xfail(f"`robot {name}` passes check but the run uses another arm (FINDINGS D9)")
    scripts = generate(SEED, 6, Arm.of(name))
    results = [run_script(s, wall_cap_s=30.0) for s in scripts]
    bad = [(r.cls, r.line, r.detail, scripts[k].text) for k, r in enumerate(results)
           if r.family in FORBIDDEN]
    assert not bad, bad[:3]


@pytest.mark.parametrize("name", robots.names())
def test_home_tips_match_the_model(name: str) -> None:
    import numpy as np

    from runtime.instructions import Sensor
    from runtime.plant import PlantConfig
    from runtime.simulation import SimConfig, Simulation
    from tests.campaign.generator import HOME_TIP_M

    for sensor in Sensor:
        tip = HOME_TIP_M.get((name, sensor.value))
        if tip is None:
            continue
        sim = Simulation(SimConfig(plant=PlantConfig(robot=name, sensor=sensor)))
        p, _ = sim.model.pose(sim.plant.q)
        assert np.allclose(p, tip, atol=1e-3), (name, sensor, p)


def test_findings_reproducers_are_valid_scripts() -> None:
    from tests.campaign.repros import PRESS, PROBES, REPROS, _script

    texts = list(REPROS.values()) + [
        f"sensor {s}\nrates servo 200Hz\n" + body.format(f=PRESS[s][0], f2=PRESS[s][1])
        for body in PROBES.values() for s in PRESS]
    for text in texts:
        ok, diags = check(_script(text))
        assert ok, (text, [d.message for d in diags])


def test_force_off_is_reported_by_the_summary_and_split_by_the_classifier() -> None:
    """A run ending off its set-point is ``ok_force_off:reported`` when the summary lists it
    (``RunSummary.off_setpoint``), ``:unreported`` when it does not (before issue 9.4 every
    one was: nothing in the run said so); the campaign's last 50 ms include the run's last
    tick, which no trace row holds (its reading is the statement's ``force_end_N``)."""
    from tests.campaign import classify
    from tests.campaign.repros import _script

    text = "rates servo 50Hz\ncontact z with damping\nforce z -10N for 1s\n"
    r = run_script(_script(text))
    assert r.cls == "ok_force_off:reported" and r.line == 3, (r.cls, r.detail)
    told = classify._force_checks
    try:  # a summary that says nothing: the same run is unreported
        classify._force_checks = lambda res, result, session, summary=None: told(
            res, result, session, None)
        assert run_script(_script(text)).cls == "ok_force_off:unreported"
    finally:
        classify._force_checks = told


def test_a_slow_position_loop_is_given_its_own_time_to_settle() -> None:
    """Campaign seed 2, script 438: a Panda joint move at 25 Hz (ω_m = 6.3 rad/s) was
    judged 0.25 s after its trajectory, 9.1° off, and faulted not_reached with no
    warning. The allowance is now 6 of the loop's time constants where that is longer
    (runtime.decoder.DecoderSettings.reach_allowance_s); the advisor judges by the same."""
    from runtime.decoder import DecoderSettings
    from tests.campaign.repros import REPROS, _script

    ds = DecoderSettings()
    assert ds.reach_allowance_s(900.0) == ds.reach_settle_max_s  # fast rates unchanged
    assert ds.reach_allowance_s(39.48) == pytest.approx(6.0 / 39.48**0.5)
    assert ds.reach_allowance_s(900.0, 39.48) == ds.reach_allowance_s(39.48)
    r = run_script(_script(REPROS["D12 panda 25Hz joint move"]))
    assert r.cls == "ok", r.detail


@pytest.mark.parametrize("name", ["D16 ramp cut by a wait", "D16 panda wrist ramp cut"])
def test_a_takeover_ramp_cut_short_goes_on_in_the_next_statement(name: str) -> None:
    """Campaign seed 1, scripts 807 and 1832: `wait until force z < …` right after an
    undamped contact ended on the impact's transient 3–4 ms in, inside the takeover ramp;
    the next statement dropped at once to the 1 N preload and the tool sprang off (contact
    lost). The ramp now goes on from where it was (runtime/decoder/force.py, ``cut_ramp``)."""
    from tests.campaign.repros import REPROS, _script

    r = run_script(_script(REPROS[name]))
    assert r.cls == "ok", r.detail


def test_panda_force_steps_after_free_x_y_reach_their_set_point() -> None:
    """Campaign seed 1, scripts 134 and 1478 (FINDINGS D18): on the Panda with the finger
    sensor at 400 Hz, after `free x y` (its modes persist) the next force steps ended
    1.2–1.7 N off their set-point and the free x axis slid; without the free axes 0.01 N."""
    from tests.campaign.repros import REPROS, _script

    r = run_script(_script(REPROS["D18 panda free then press"]))
    assert r.cls == "ok", r.detail
