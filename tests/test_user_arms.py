"""End-to-end: the single arms of example-robot-data as a user describes them (TOML
descriptors written here, and the worked examples in examples/robots/), through the CLI.

For each: ``cosmos robots PATH``, ``cosmos check examples/figure5.cos --robot PATH`` and
``cosmos run`` of the same agree — an arm that loads is listed with its mass at the tool,
checked ok and runs Figure 5 to the end (exit 0); one that cannot is refused by all three
with the same located message (exit 1); none reaches an internal error. Then Figure 5's
targets at the default rates on two user arms (docs/robots.md, "A user's arm").
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from cosmos_lang import cli

ROOT = Path(__file__).resolve().parents[1]
FIG5 = str(ROOT / "examples" / "figure5.cos")
ERD = "package://example-robot-data/robots"
UR_HOME = "home_deg = [0, -90, 90, -90, -90, 0]\n"


def _ur(urdf: str) -> str:
    return f'model = "{ERD}/ur_description/urdf/{urdf}.urdf"\nflange = "tool0"\n{UR_HOME}'


LOADS = {
    **{u: _ur(u) for u in ("ur3_robot", "ur5_robot", "ur10_robot", "ur3_joint_limited_robot",
                           "ur5_joint_limited_robot", "ur10_joint_limited_robot",
                           "ur3_gripper", "ur5_gripper")},
    "panda": f'model = "{ERD}/panda_description/urdf/panda.urdf"\nflange = "panda_link8"\n'
             'remove_links = ["panda_hand"]\nhome_deg = [0, -45, 0, -135, 0, 90, 45]\n',
    "kinova_capsules": (ROOT / "examples" / "robots" / "kinova.toml").read_text()
    + 'shapes = "capsules"\n',
}
EXAMPLES = ("xarm7", "ur10", "z1", "kinova")
REFUSED = {
    "so100": (f'model = "{ERD}/so_arm_description/urdf/so100.urdf"\nflange = "gripper"\n'
              'remove_links = ["jaw"]\nhome_deg = [0, 0, 0, 0, 0]\n', "model"),
    "so101": (f'model = "{ERD}/so_arm_description/urdf/so101.urdf"\nflange = "gripper_link"\n'
              'remove_links = ["moving_jaw_so101_v1_link"]\nhome_deg = [0, 0, 0, 0, 0]\n',
              "model"),
    "z1_sideways": ((ROOT / "examples" / "robots" / "z1.toml").read_text()
                    .replace("tool_rpy_deg = [0, 90, 0]\n", ""), "home_deg"),
}


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COSMOS_CACHE_DIR", str(tmp_path_factory.mktemp("cosmos-cache")))
        yield


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("arms")


def _path(folder: Path, name: str) -> str:
    if name in EXAMPLES:
        return str(ROOT / "examples" / "robots" / f"{name}.toml")
    text = LOADS[name] if name in LOADS else REFUSED[name][0]
    p = folder / f"{name}.toml"
    p.write_text(text)
    return str(p)


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


VARIANTS = ("_joint_limited_robot", "_gripper")
"""The UR variants (other limits, a fixed gripper) run at the script's rates only."""
RUNS = [pytest.param(name, rates, id=f"{name}-{rates}")
        for name in (*LOADS, *EXAMPLES) for rates in ("script", "default")
        if rates == "script" or not name.endswith(VARIANTS)]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "rates"), RUNS)
def test_an_arm_that_loads_is_listed_checked_and_runs_figure5_to_the_end(
        folder: Path, capsys: pytest.CaptureFixture[str], name: str, rates: str) -> None:
    """At the script's rates (200/100 Hz) and the run-time's defaults (500/100 Hz)."""
    path = _path(folder, name)
    code, out, err = _cli(capsys, "robots", "--json", path)
    assert code == 0, err
    (arm,) = json.loads(out)
    assert arm["effective_mass_home_kg"]["finger"] > 0  # the advisor's input, computed
    options = [] if rates == "script" else ["--servo-rate", "500", "--dynamics-rate", "100"]
    code, out, err = _cli(capsys, "check", FIG5, "--robot", path)
    assert code == 0, err
    assert "ok (6 instructions" in out
    code, out, err = _cli(capsys, "run", FIG5, "--robot", path, "-q", *options)
    assert "internal error" not in err
    assert code == 0, err
    assert "contact yes" in out


@pytest.mark.parametrize("name", REFUSED)
def test_an_arm_that_cannot_be_used_is_refused_alike_by_robots_check_and_run(
        folder: Path, capsys: pytest.CaptureFixture[str], name: str) -> None:
    path = _path(folder, name)
    messages = []
    for argv in (("robots", path), ("check", FIG5, "--robot", path),
                 ("run", FIG5, "--robot", path)):
        code, _, err = _cli(capsys, *argv)
        assert code == 1, err
        prefix = f"cosmos {argv[0]}: "
        assert err.startswith(prefix) and "Traceback" not in err
        messages.append(" ".join(err[len(prefix):].split()))  # the run's console wraps
    assert messages[0] == messages[1] == messages[2]
    assert messages[0].startswith(f"{path}: key '{REFUSED[name][1]}': ")


def _figure5(robot: str) -> dict[str, float]:
    """Figure 5 at the run-time's default rates, as bench/robots.py measures it."""
    from cosmos_lang.language.compiler import Compiler
    from cosmos_lang.language.units import OZ_N
    from cosmos_lang.running.session import Session, SessionOptions
    from cosmos_lang.running.summary import summarize
    from runtime.rates import DEFAULT_SERVO_RATE_HZ, default_dynamics_rate

    compiler = Compiler(FIG5, robot=robot)
    compiler.compile(Path(FIG5).read_text(encoding="utf-8"))
    session = Session(SessionOptions(robot=robot, servo_rate_hz=DEFAULT_SERVO_RATE_HZ,
                                     dynamics_rate_hz=default_dynamics_rate(
                                         DEFAULT_SERVO_RATE_HZ)), file=FIG5)
    session.compiler = compiler
    s = summarize(session, session.execute(compiler.program(), handle_sigint=False))
    assert s.ok
    steps = [st for st in s.steps if st.kind == "force"]
    real = steps[1:]  # the first hold follows the impact (a takeover, no step)
    return {
        "rise_ms": max(st.rise_time_s * 1e3 for st in real if st.rise_time_s is not None),
        "error_oz": max(st.steady_state_error_N / OZ_N for st in steps),
        "overshoot_pct": max(st.overshoot_pct for st in real if st.overshoot_pct is not None),
        "bounces": s.bounces,
    }


def _meets_the_targets(f: dict[str, float]) -> None:
    assert f["rise_ms"] <= 6.0 and f["error_oz"] <= 0.3 and f["bounces"] == 0, f
    assert f["overshoot_pct"] <= 25.0, f


@pytest.mark.slow
def test_figure5_meets_the_built_ins_targets_on_the_ur10() -> None:
    """The UR10 with MuJoCo Menagerie's armature and damping (examples/robots/ur10.toml)."""
    _meets_the_targets(_figure5(str(ROOT / "examples" / "robots" / "ur10.toml")))


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "overshoot 28 % on the −40 oz step: the derived integral is sized to the arm's friction "
    "seen at the tool, now computed (6.9 N: the full INTEGRAL_FRACTION), which overshoots "
    "this light arm past 25 %; docs/robots.md, \"A user's arm\""))
def test_figure5_meets_the_built_ins_targets_on_the_xarm7() -> None:
    _meets_the_targets(_figure5(str(ROOT / "examples" / "robots" / "xarm7.toml")))
