"""runtime/faults.py: the --inject grammar and what the Injector does to a reading and a torque."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.faults import FaultKind, Injection, InjectionError, Injector, parse_injection


@pytest.mark.parametrize("spec, kind, t, value", [
    ("sensor-freeze@0.5", FaultKind.SENSOR_FREEZE, 0.5, 0.0),
    ("sensor-spike@1s=20", FaultKind.SENSOR_SPIKE, 1.0, 20.0),
    ("sensor-bias@0.25=-3N", FaultKind.SENSOR_BIAS, 0.25, -3.0),
    ("torque-loss@0=2", FaultKind.TORQUE_LOSS, 0.0, 2.0),
    ("latency@0.1=3", FaultKind.LATENCY, 0.1, 3.0),
])
def test_parse(spec: str, kind: FaultKind, t: float, value: float) -> None:
    inj = parse_injection(spec)
    assert (inj.kind, inj.t_s, inj.value) == (kind, t, value)
    assert parse_injection(str(inj)) == inj


@pytest.mark.parametrize("spec, words", [
    ("bogus@1", "valid kinds: sensor-freeze, sensor-spike=F, sensor-bias=F, torque-loss=J, "
                "latency=N"),
    ("sensor-spike=3", "expected KIND@TIME[=VALUE]"),
    ("sensor-spike@x=3", "not a number of seconds"),
    ("sensor-spike@-1=3", ">= 0 s"),
    ("sensor-spike@1", "needs a value"),
    ("sensor-freeze@1=2", "takes no value"),
    ("torque-loss@1=0", "1..n"),
    ("torque-loss@1=1.5", "1..n"),
    ("latency@1=0", "1..100"),
    ("sensor-bias@1=inf", "finite"),
])
def test_bad_specs_say_why(spec: str, words: str) -> None:
    with pytest.raises(InjectionError, match=None) as e:
        parse_injection(spec)
    assert words in str(e.value)


def test_a_joint_the_arm_lacks_is_refused() -> None:
    with pytest.raises(InjectionError, match=r"1\.\.6"):
        parse_injection("torque-loss@1=7", 6)
    with pytest.raises(InjectionError, match="the arm has 6 joints"):
        Injector([parse_injection("torque-loss@1=7")], 0.002, 6)


def test_sensor_freeze_spike_bias() -> None:
    T = 0.002
    inj = Injector([Injection(FaultKind.SENSOR_SPIKE, 0.01, 20.0),
                    Injection(FaultKind.SENSOR_BIAS, 0.02, 1.5),
                    Injection(FaultKind.SENSOR_FREEZE, 0.04, 0.0)], T)
    seen = []
    for k in range(30):
        F = np.array([0.0, 0.0, -float(k), 0.0, 0.0, 0.0])
        inj.sensor(k, F)
        seen.append(F[2])
    assert seen[4] == -4.0 and seen[5] == -5.0 + 20.0 and seen[6] == -6.0  # one tick
    assert seen[10] == -10.0 + 1.5 and seen[19] == -19.0 + 1.5  # from 0.02 s on
    assert seen[20:] == [-20.0 + 1.5] * 10  # frozen at the value of 0.04 s
    assert not inj.has_torque and inj.has_sensor


def test_torque_loss_and_latency() -> None:
    T = 0.002
    inj = Injector([Injection(FaultKind.TORQUE_LOSS, 0.004, 3.0),
                    Injection(FaultKind.LATENCY, 0.01, 2.0)], T)
    out = []
    for k in range(10):
        tau = np.full(6, float(k))
        out.append(inj.torque(k, tau).copy())
    assert out[1][2] == 1.0 and out[2][2] == 0.0 and out[9][2] == 0.0  # joint 3, from tick 2
    assert [o[0] for o in out] == [0, 1, 2, 3, 4, 5, 5, 5, 6, 7]  # 2 periods late from tick 5
    assert inj.has_torque and not inj.has_sensor
