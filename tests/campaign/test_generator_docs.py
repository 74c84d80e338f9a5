"""The second generator (tests/campaign/generator_docs.py, written from docs/language.md
alone) at CI size: deterministic, covering every documented rate, both sensors and every
arm it picks (the built-in ones and the user arms of examples/robots); every script it
writes passes `check`; a few tens run in-process with no traceback, hang, NaN, unlocated
error, check/run disagreement, nor a run off its set-point that does not say so.

Faults are counted by ``bench/campaign.py --generator docs`` (the notes' findings), not
asserted here: the shrunk reproducers of those `check` did not warn about are
tests/campaign/repros.py's ``DOCS_REPROS`` (``bench/campaign.py --repros`` runs them).
"""

from __future__ import annotations

import collections

import pytest

from tests.campaign.classify import check, run_script
from tests.campaign.generator_docs import (
    ARMS,
    DOCUMENTED_SERVO_RATES_HZ,
    SERVO_CHOICES,
    generate,
    generate_one,
)

SEED = 20260418
FORBIDDEN = ("invalid", "traceback", "hang", "nan", "check_run_disagreement", "unlocated")
UNREPORTED = ("ok_force_off:unreported", "ok_torque_off:unreported")


def test_deterministic_and_covers_rates_sensors_and_arms() -> None:
    a, b = generate(SEED, 256), generate(SEED, 256)
    assert [s.text for s in a] == [s.text for s in b]
    assert {s.servo_hz for s in a} == set(SERVO_CHOICES) == {*DOCUMENTED_SERVO_RATES_HZ, None}
    assert {s.sensor for s in a} == {"finger", "wrist"}
    keys = {s.text.splitlines()[0].split(": ")[1].split(",")[0] for s in a}
    assert keys == set(ARMS)
    assert generate(SEED + 1, 1)[0].text != a[0].text


def test_every_script_passes_check() -> None:
    failed = []
    for s in generate(SEED, 160):
        ok, diags = check(s)
        if not ok:
            failed.append((s.text, [d.message for d in diags if d.is_error]))
    assert not failed, failed[:3]


def test_writes_the_documented_statements_and_the_issue_18_mix() -> None:
    scripts = generate(SEED, 400)
    text = "\n".join(s.text for s in scripts)
    for word in ("robot panda", "robot fr3", "robot ur5", ".toml", "sensor wrist",
                 "rates servo", "rates dynamics", " dynamics 10Hz", "gains motion kp",
                 "gains orient", "gains force kf", " ki ", "gains force law", "gains impact",
                 "frame force rotate z", "frame force matrix", "frame torque", "frame force base",
                 "limit force", "limit torque", "limit speed", "\nspeed ", "posture joints",
                 "contact z", "with damping", "within", "until contact", "force z", "free x",
                 "torque rz", "move x", "move to", "orient", "move joints", "home", "move rz",
                 "wait ", "wait until", "until force", "until position", "until settled",
                 "repeat", "proc step", "step(", "let ", "\nmove\n"):
        assert word in text, word
    features = collections.Counter(f for s in scripts for f in s.features)
    for f in ("free_after_frame", "unload_step", "gains_force", "gains_force_integral",
              "dynamics_low", "user_arm"):
        assert features[f] >= 10, (f, features[f])


def test_a_large_unloading_step_is_written_as_the_issue_says() -> None:
    """The issue's first kind: from about −45 oz to −4 oz with the finger."""
    steps = []
    for s in generate(SEED, 400):
        if "unload_step" in s.features and s.sensor == "finger" and "oz" in s.text:
            steps.append(s.text)
    assert steps
    assert any("force z -4" in t and ("force z -45" in t or "force z -46" in t) for t in steps)


def test_the_docs_reproducers_are_valid_scripts() -> None:
    from tests.campaign.repros import DOCS_REPROS, _script

    for name, text in DOCS_REPROS.items():
        ok, diags = check(_script(text))
        assert ok, (name, [d.message for d in diags])


# a spread over the cycle: every arm, most rates, both sensors
CI_INDICES = tuple(range(0, 256, 11))


@pytest.mark.slow
def test_campaign_docs_ci_size() -> None:
    results = []
    for i in CI_INDICES:
        s = generate_one(i, SEED)
        results.append((s, run_script(s, wall_cap_s=30.0)))
    bad = [(r.cls, r.line, r.detail, s.text) for s, r in results
           if r.family in FORBIDDEN or r.cls in UNREPORTED]
    counts = collections.Counter(r.cls for _, r in results)
    assert not bad, (dict(counts), bad[:3])
