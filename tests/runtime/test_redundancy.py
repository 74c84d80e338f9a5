"""Redundancy (runtime/servo.py's null-space posture term, Khatib 1987): on the 7-joint
Panda the posture moves in the null space through N̄ᵀ = I − Jᵀ J̄ᵀ, J̄ = A⁻¹JᵀΛ, and
cannot disturb the task's forces; without the projection it does."""

from __future__ import annotations

import numpy as np
import pytest

from runtime import robots
from runtime.instructions import AxisMode, Phase, Spec
from runtime.model import RobotModel
from runtime.plant import PlantConfig
from runtime.sensors import FINGER_TOOL
from runtime.servo import Servo, ServoSettings, column_blocks
from runtime.simulation import ScriptedDriver, Segment, SimConfig, Simulation

OZ_N = 0.27801385
IN_M = 0.0254
FZ = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)
F20 = -20.0 * OZ_N


def _press(projection: bool, posture_at_s: float, posture: np.ndarray,
           friction: bool = False) -> tuple[Simulation, int]:
    """Contact, impact, −20 oz for 1.2 s; the posture moves ``posture_at_s`` into the
    press. Returns the simulation and the trace index of the posture change."""
    sim = Simulation(SimConfig(
        plant=PlantConfig(robot="panda", friction=friction),
        servo=ServoSettings(null_space_projection=projection)))
    segs = [
        Segment(0.5, velocity_m_s=(0.0, 0.0, -4.0 * IN_M), contact_N=0.5),
        Segment(0.1, FZ, Phase.IMPACT),
        Segment(1.2, FZ, Phase.FORCE, F_d=(0.0, 0.0, F20, 0.0, 0.0, 0.0)),
    ]
    mark: list[int] = []
    force_from: list[float] = []

    def on_tick(s: Simulation) -> None:
        if s.servo.phase is Phase.FORCE and not force_from:
            force_from.append(s.t_s)
        if not mark and force_from and s.t_s >= force_from[0] + posture_at_s:
            s.servo.set_posture(posture)
            mark.append(len(s.trace))

    res = sim.run(ScriptedDriver(segs), on_tick=on_tick)
    assert res.ok, res.fault
    assert mark, "the press never reached the posture change"
    return sim, mark[0]


@pytest.fixture(scope="module")
def moved_posture() -> np.ndarray:
    """Home moved 0.5 rad along the Panda's self-motion there (J's null vector: mostly
    joints 1, 3, 5 and 7)."""
    q = np.array(robots.PANDA.home_rad)
    J = RobotModel(robots.PANDA, FINGER_TOOL).jacobian(q)
    null = np.linalg.svd(J)[2][-1]
    return q + 0.5 * null


def _disturbance(sim: Simulation, k: int) -> tuple[float, float, float]:
    """After the posture change at trace row k, against the 0.1 s before it: the
    largest change of the sensed force (fraction of 20 oz), of the tool position (m),
    and how far joint 1 moved (rad)."""
    tr = sim.trace
    before, after = slice(k - 50, k), slice(k, len(tr))
    fz = tr["fz"]
    f_ref = float(np.mean(fz[before]))
    assert f_ref == pytest.approx(F20, rel=0.02)  # settled at −20 oz
    x = np.column_stack([tr["x"], tr["y"], tr["z"]])
    x_ref = np.mean(x[before], axis=0)
    tip, _ = sim.plant.tool_pose()  # the plant's own tool tip agrees with the servo's
    assert np.linalg.norm(tip - x[-1]) < 2e-5
    q1 = tr["q1"]
    return (float(np.max(np.abs(fz[after] - f_ref))) / abs(F20),
            float(np.max(np.linalg.norm(x[after] - x_ref, axis=1))),
            abs(float(q1[-1] - q1[k])))


def test_the_posture_moves_the_arm_without_disturbing_the_press(
    moved_posture: np.ndarray,
) -> None:
    """Issue 10's test: under 1 % of the force, under 0.1 mm of the tool (friction off:
    the projection's own property)."""
    sim, k = _press(True, posture_at_s=0.5, posture=moved_posture)
    df, dx, moved = _disturbance(sim, k)
    assert moved > 0.1  # the arm did move in its null space
    assert df < 0.01
    assert dx < 1e-4


def test_with_joint_friction_the_press_holds_and_the_tool_moves_a_little(
    moved_posture: np.ndarray,
) -> None:
    """Friction on: the moving joints' Coulomb friction is not in the model and reaches
    the task as J̄ᵀτ_f, which the position loop holds to about 0.2 mm (measured 0.19)."""
    sim, k = _press(True, posture_at_s=0.5, posture=moved_posture, friction=True)
    df, dx, moved = _disturbance(sim, k)
    assert moved > 0.05
    assert df < 0.01
    assert dx < 3e-4


def test_without_the_projection_the_posture_disturbs_the_press(
    moved_posture: np.ndarray,
) -> None:
    """The same posture torque added unprojected moves the tool several times the
    bound the projected one meets (measured 0.35 mm): J A⁻¹ Γ₀ ≠ 0."""
    sim, k = _press(False, posture_at_s=0.5, posture=moved_posture)
    _, dx, _ = _disturbance(sim, k)
    assert dx > 2e-4


def test_the_posture_term_is_in_W_and_only_for_a_redundant_arm() -> None:
    for name, extra in (("puma560", 0), ("panda", 7)):
        d = robots.get(name)
        model = RobotModel(d, FINGER_TOOL)
        servo = Servo(model, np.array(d.torque_limit_Nm))
        n = d.n_joints
        width = column_blocks(n)[-1]
        assert width == 6 + 6 + n + 6 + n * (n - 1) // 2 + n + 1 + extra
        assert servo.W.shape == (n, width)
        assert servo.redundant is (extra > 0)


def test_null_space_torque_produces_no_task_acceleration() -> None:
    """J A⁻¹ N̄ᵀ Γ₀ = 0 for the W the servo builds: the posture columns of W, applied
    to any q − q_slow, and the posture part of the constant column."""
    from runtime.gains import default_gains

    d = robots.PANDA
    model = RobotModel(d, FINGER_TOOL)
    servo = Servo(model, np.array(d.torque_limit_Nm))
    rng = np.random.default_rng(3)
    q = np.array(d.home_rad) + rng.uniform(-0.2, 0.2, 7)
    servo.update_dynamics(q)
    servo.set_task(FZ, Phase.FORCE, np.zeros(6), default_gains(2e-3, 5e4, 4.0, 0))
    W_base = servo.W.copy()
    servo.set_posture(np.array(d.home_rad) + rng.uniform(-0.3, 0.3, 7))
    c = servo.coef
    JAinv = c.J @ np.linalg.inv(c.A)
    DQ, ONE = column_blocks(7)[6:8]
    dW = servo.W - W_base  # only the constant column changes with the posture
    np.testing.assert_allclose(dW[:, :ONE], 0.0, atol=1e-12)
    assert np.abs(dW[:, ONE]).max() > 1e-3
    scale = np.abs(servo.W).max()
    np.testing.assert_allclose(JAinv @ dW[:, ONE], 0.0, atol=1e-9 * scale)
    np.testing.assert_allclose(JAinv @ servo.W[:, DQ:ONE], 0.0, atol=1e-9 * scale)


def test_a_posture_of_the_wrong_size_is_refused() -> None:
    model = RobotModel(robots.PANDA, FINGER_TOOL)
    servo = Servo(model, np.array(robots.PANDA.torque_limit_Nm))
    with pytest.raises(ValueError, match="7 finite joint angles"):
        servo.set_posture(np.zeros(6))


def test_the_decoder_hands_the_posture_over_and_refuses_a_wrong_one() -> None:
    """Each instruction's posture_rad reaches the servo (None: home); a posture of the
    wrong length is a located fault, not a traceback."""
    from runtime.decoder import Decoder
    from runtime.instructions import Hold, Instruction, Kind, Source, Termination

    sim = Simulation(SimConfig(plant=PlantConfig(robot="panda")))
    home = np.array(robots.PANDA.home_rad)
    other = tuple(home + 0.01)

    def hold(posture: tuple[float, ...] | None, line: int) -> Instruction:
        return Instruction(kind=Kind.WAIT, phase=Phase.FREE, spec=Spec.position_everywhere(),
                           motion=Hold(), termination=Termination(duration_s=0.02),
                           posture_rad=posture, source=Source(line=line))

    seen: list[np.ndarray] = []
    res = sim.run(Decoder([hold(other, 1), hold(None, 2)]),
                  on_tick=lambda s: seen.append(s.servo.q_posture.copy()))
    assert res.ok, res.fault
    np.testing.assert_allclose(seen[0], other)
    np.testing.assert_allclose(seen[-1], home)
    res = sim.run(Decoder([hold((0.0,) * 6, 3)]))
    assert res.fault is not None and res.fault.kind == "trajectory"
    assert res.fault.source is not None and res.fault.source.line == 3
    assert "7 finite joint angles" in res.fault.message
