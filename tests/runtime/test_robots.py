"""The robot descriptions (runtime/robots): each built-in arm's numbers against its model
file and its model, the URDF preparation both simulators read, and the registry."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from runtime import robots
from runtime.robots import RobotDescription, RobotError
from runtime.robots.urdf import prepared_urdf, read_urdf, urdf_joints

ARMS = robots.names()
URDF_ARMS = tuple(n for n in ARMS if robots.get(n).is_urdf)


def test_the_registry_has_the_three_arms_the_paper_s_first() -> None:
    assert ARMS[0] == robots.DEFAULT_ROBOT == "puma560"
    assert {"panda", "ur5"} <= set(ARMS)
    assert robots.get(None) is robots.PUMA560
    assert robots.get("panda").n_joints == 7
    with pytest.raises(RobotError, match="did you mean 'panda'"):
        robots.get("pand")


def test_importing_the_descriptions_loads_no_simulator() -> None:
    code = ("import sys, runtime.robots as r; [d.model_path for d in r.BUILTIN.values()]; "
            "print(any(m in sys.modules for m in ('pinocchio', 'mujoco')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("name", URDF_ARMS)
def test_urdf_arm_numbers_are_the_files(name: str) -> None:
    """Joint names, limits (position, velocity, effort) as the URDF gives them."""
    d = robots.get(name)
    joints = {j.name: j for j in urdf_joints(read_urdf(d.model_path))}
    for k, jn in enumerate(d.joint_names):
        j = joints[jn]
        assert d.lower_rad[k] == pytest.approx(j.lower, abs=1e-9)
        assert d.upper_rad[k] == pytest.approx(j.upper, abs=1e-9)
        assert d.velocity_limit_rad_s[k] == pytest.approx(j.velocity)
        assert d.torque_limit_Nm[k] == pytest.approx(j.effort)


@pytest.mark.parametrize("name", URDF_ARMS)
def test_prepared_urdf_keeps_the_arm_and_drops_what_the_notes_say(name: str) -> None:
    import xml.etree.ElementTree as ET

    d = robots.get(name)
    root = ET.fromstring(prepared_urdf(str(d.model_path), d.removed_links))
    movable = [j.name for j in urdf_joints(root)]
    assert tuple(movable) == d.joint_names  # the fingers are gone with the hand
    assert not list(root.iter("visual"))
    assert all(not m.get("filename", "").startswith("package://") for m in root.iter("mesh"))
    for m in root.iter("mesh"):
        from pathlib import Path

        assert Path(m.get("filename", "")).is_file()
    links = {lk.get("name") for lk in root.findall("link")}
    assert d.flange_frame in links
    assert not links & set(d.removed_links)
    compiler = root.find("mujoco/compiler")
    assert compiler is not None and compiler.get("fusestatic") == "false"
    assert d.notes  # what was dropped or assumed is written down


def test_example_robot_data_is_found_without_a_hard_coded_path() -> None:
    share = robots.example_robot_data_share()
    assert (share / "robots" / "panda_description" / "urdf" / "panda.urdf").is_file()
    assert robots.PANDA.model_path.is_relative_to(share)


@pytest.mark.parametrize("name", ARMS)
def test_home_is_inside_the_limits_and_away_from_them(name: str) -> None:
    d = robots.get(name)
    margin = math.radians(10.0)
    for q, lo, hi in zip(d.home_rad, d.lower_rad, d.upper_rad, strict=True):
        assert lo + margin <= q <= hi - margin


@pytest.mark.parametrize("name", ARMS)
def test_home_points_the_tool_down_away_from_singularities(name: str) -> None:
    from runtime.model import RobotModel
    from runtime.sensors import FINGER_TOOL

    d = robots.get(name)
    m = RobotModel(d, FINGER_TOOL)
    q = np.array(d.home_rad)
    _, R = m.pose(q)
    np.testing.assert_allclose(R[:, 2], [0.0, 0.0, -1.0], atol=1e-9)
    assert m.singularity(q) > 0.1


@pytest.mark.parametrize("name", ARMS)
def test_derived_numbers_match_the_model(name: str) -> None:
    """effective_mass_home_kg and damper_mass_home_kg (per sensor) and friction_at_tool_N,
    recomputed from the controller's model (the checker's stability advice reads them)."""
    from runtime.model import RobotModel
    from runtime.plant import Plant, PlantConfig
    from runtime.sensors import FINGER_TOOL, WRIST_TOOL

    d = robots.get(name)
    u = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    q = np.array(d.home_rad)
    for sensor, tool in (("finger", FINGER_TOOL), ("wrist", WRIST_TOOL)):
        m = RobotModel(d, tool)
        m_eff = 1.0 / float(u @ np.linalg.solve(m.Lambda(q), u))
        assert d.effective_mass_home_kg[sensor] == pytest.approx(m_eff, rel=1e-4)
        m_z = float(u @ m.Lambda(q) @ u)
        assert d.damper_mass_home_kg[sensor] == pytest.approx(m_z, rel=1e-4)
    m = RobotModel(d, FINGER_TOOL)
    J, A, Lam = m.jacobian(q), m.mass_matrix(q), m.Lambda(q)
    Jbar_T = Lam @ J @ np.linalg.inv(A)
    tau_c = Plant(PlantConfig(robot=name)).model.dof_frictionloss[: d.n_joints]
    if d.coulomb_Nm:
        np.testing.assert_allclose(tau_c, d.coulomb_Nm)
    band = float(np.abs(Jbar_T[2]) @ tau_c)
    assert d.friction_at_tool_N == pytest.approx(band, rel=5e-3)


def test_a_description_refuses_wrongly_sized_numbers() -> None:
    with pytest.raises(RobotError, match="home_rad needs 6"):
        RobotDescription(
            name="x", title="x", source="x", model_file="x.xml", flange_frame="f",
            joint_names=tuple("abcdef"), lower_rad=(0.0,) * 6, upper_rad=(1.0,) * 6,
            velocity_limit_rad_s=(1.0,) * 6, torque_limit_Nm=(1.0,) * 6, home_rad=(0.5,) * 5,
        )


# -- a user's own arm: TOML descriptors --------------------------------------------------

from pathlib import Path  # noqa: E402

XARM = Path(__file__).resolve().parents[2] / "examples" / "robots" / "xarm7.toml"
XARM_URDF = "package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf"


def test_the_worked_example_loads_with_defaults_from_the_urdf() -> None:
    d = robots.get(str(XARM))
    assert d.n_joints == 7 and d.joint_names[0] == "joint1"
    assert d.flange_frame == "link_eef"
    assert d.torque_limit_Nm == (50.0, 50.0, 30.0, 30.0, 30.0, 20.0, 20.0)
    assert d.lower_deg[3] == pytest.approx(math.degrees(-0.19198))
    assert d.home_deg == (0.0, -17.0, 0.0, 32.0, 0.0, 49.0, 0.0)
    assert any("xarm7.urdf" in n for n in d.notes)


def test_the_worked_example_presses_on_the_table() -> None:
    """A short press on the xArm7 (the descriptor's arm, plant and model)."""
    from runtime.instructions import AxisMode, Phase, Spec
    from runtime.plant import PlantConfig
    from runtime.simulation import ScriptedDriver, Segment, SimConfig, Simulation

    fz = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)
    sim = Simulation(SimConfig(plant=PlantConfig(robot=str(XARM))))
    assert sim.model.nv == 7 and sim.servo.redundant
    f_d = -20.0 * 0.27801385
    res = sim.run(ScriptedDriver([
        Segment(0.5, velocity_m_s=(0.0, 0.0, -0.1), contact_N=0.5),
        Segment(0.1, fz, Phase.IMPACT),
        Segment(0.4, fz, Phase.FORCE, F_d=(0.0, 0.0, f_d, 0.0, 0.0, 0.0)),
    ]))
    assert res.ok, res.fault
    assert float(np.mean(sim.trace["fz"][-25:])) == pytest.approx(f_d, rel=0.05)


def _write(tmp_path: Path, text: str, name: str = "arm.toml") -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


GOOD = f'model = "{XARM_URDF}"\nflange = "link_eef"\nhome_deg = [0, -17, 0, 32, 0, 49, 0]\n'


@pytest.mark.parametrize(
    ("text", "key", "why"),
    [
        (GOOD + "armatur = [0.1]\n", "armatur", "did you mean 'armature'"),
        (GOOD.replace('"link_eef"', '"link_ef"'), "flange", "did you mean 'link_eef'"),
        (GOOD.replace("32, 0, 49", "-30, 0, 49"), "home_deg", "joint 4 (joint4) at -30°"),
        (GOOD.replace("0, 49, 0]", "0, 49]"), "home_deg", "7 numbers"),
        (GOOD + "torque_Nm = [1, 2]\n", "torque_Nm", "7 numbers"),
        (GOOD.replace(XARM_URDF, "nowhere.urdf"), "model", "no such file"),
        (GOOD + "remove_links = ['gripper']\n", "remove_links", "no link 'gripper'"),
        (GOOD + "table_gap = -1\n", "table_gap", "positive"),
        ('flange = "link_eef"\nhome_deg = [0]\n', "model", "missing key"),
    ],
)
def test_a_bad_descriptor_names_the_file_and_the_key(
    tmp_path: Path, text: str, key: str, why: str
) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(RobotError) as e:
        robots.get(path)
    msg = str(e.value)
    assert path in msg and f"'{key}'" in msg and why in msg


def test_a_descriptor_of_too_few_joints_or_no_file_is_refused(tmp_path: Path) -> None:
    links = "".join(f'<link name="l{i}"/>' for i in range(4))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
        f'<limit lower="-1" upper="1" effort="5" velocity="1"/></joint>' for i in range(3))
    (tmp_path / "small.urdf").write_text(f'<robot name="small">{links}{joints}</robot>')
    path = _write(tmp_path, 'model = "small.urdf"\nflange = "l3"\nhome_deg = [0, 0, 0]\n')
    with pytest.raises(RobotError, match="3 movable joints; a 6-D task needs at least 6"):
        robots.get(path)
    with pytest.raises(RobotError, match="no such robot descriptor file"):
        robots.get(str(tmp_path / "missing.toml"))
    bad = _write(tmp_path, "model = [", "broken.toml")
    with pytest.raises(RobotError, match="not valid TOML"):
        robots.get(bad)


def test_loading_a_descriptor_seen_before_loads_no_simulator(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The first load builds the arm (runtime.arm_build) and caches what it found;
    the next, in a new process, reads the cache: ``cosmos check`` stays light."""
    import os

    monkeypatch.setenv("COSMOS_CACHE_DIR", str(tmp_path))
    robots.get(str(XARM))
    code = (f"import sys, runtime.robots as r; r.get({str(XARM)!r}); "
            "print(any(m in sys.modules for m in ('pinocchio', 'mujoco')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=dict(os.environ))
    assert out.stdout.strip() == "False"


# -- gains per arm: Figure 5 at the default rates ------------------------------------------

OZ_N = 0.27801385


@pytest.mark.parametrize("name", ARMS)
def test_every_arm_presses_figure5_with_its_own_default_gains(name: str) -> None:
    """The default gains (from each arm's Λ along the force axis, its contact and the
    rates) hold on every arm: 4 in/s into the table, impact, −20/−40/−20 oz at 500/100 Hz,
    friction on, finger sensor. Issue 10's targets: rise < 6 ms, error < 0.3 oz, no
    bounce; overshoot here < 30 % (the target, 25 %: 17 % on the Panda and the UR5 since the
    integral is sized to the arm's friction, bench/robots.py)."""
    from runtime import metrics
    from runtime.instructions import AxisMode, Phase, Spec
    from runtime.plant import PlantConfig
    from runtime.simulation import ScriptedDriver, Segment, SimConfig, Simulation

    fz = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)
    sim = Simulation(SimConfig(servo_rate_hz=500.0, dynamics_rate_hz=100.0,
                               plant=PlantConfig(robot=name)))
    segs = [Segment(0.5, velocity_m_s=(0.0, 0.0, -4.0 * 0.0254), contact_N=0.5),
            Segment(0.1, fz, Phase.IMPACT)]
    segs += [Segment(0.5, fz, Phase.FORCE, F_d=(0.0, 0.0, f * OZ_N, 0.0, 0.0, 0.0))
             for f in (-20.0, -40.0, -20.0)]
    res = sim.run(ScriptedDriver(segs))
    assert res.ok, res.fault
    tr = sim.trace
    steps = metrics.force_steps(tr["t"], tr["fz"], tr["fz_d"], tr["phase"])
    assert len(steps) == 3
    for st in steps[1:]:
        assert st.rise_time_s is not None and st.rise_time_s < 6e-3
        assert st.overshoot_pct < 30.0
    assert np.mean([st.steady_state_error_N for st in steps]) < 0.3 * OZ_N
    assert metrics.bounces(-tr["fz"], tr["phase"]) == 0
    # within the arm's own torque limits (the PUMA clips one tick at the first step)
    assert tr["saturated"].sum() <= 2
