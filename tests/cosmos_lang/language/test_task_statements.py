"""The statements of frames that follow the task, ``search`` and ``until moved``: what they
compile to, and their bad input — located errors (warnings where it can still run), the
same from ``cosmos check`` and ``cosmos run``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cosmos_lang.cli import main as cosmos
from cosmos_lang.language.compiler import Compiler
from cosmos_lang.language.errors import CompileError
from runtime.instructions import FrameRule, Kind, Quantity, Spiral
from runtime.rules import FRAME_RATE_RAD_S, SEARCH_SPEED_M_S

PRESS = "contact z with damping\nforce z -5N\n"


def _compile(src: str) -> Compiler:
    c = Compiler("t.cos")
    c.compile(src)
    return c


def _error(src: str) -> CompileError:
    with pytest.raises(CompileError) as e:
        _compile(src)
    return e.value


# --- what they compile to ---------------------------------------------------------------


def test_following_frames_compile_to_rules_with_rates() -> None:
    prog = _compile(PRESS + "frame force normal\nframe torque tool at 30deg/s\n"
                    "force z -8N for 1s\nframe force base\nforce z -5N for 1s\n").program()
    held, base = prog.instructions[-2], prog.instructions[-1]
    assert held.follow is not None and held.follow.force is not None
    assert held.follow.force.rule is FrameRule.NORMAL
    assert held.follow.force.max_rate_rad_s == pytest.approx(FRAME_RATE_RAD_S)
    assert held.follow.torque is not None and held.follow.torque.rule is FrameRule.TOOL
    assert held.follow.torque.max_rate_rad_s == pytest.approx(math.radians(30.0))
    # 'frame force base' makes the force frame fixed again; the torque frame still follows
    assert base.follow is not None and base.follow.force is None
    assert base.follow.torque is not None
    # the instructions before the frame statements have none
    assert all(i.follow is None for i in prog.instructions[:-2])


def test_search_compiles_to_a_spiral_in_the_plane_orthogonal_to_the_force() -> None:
    prog = _compile(PRESS + "search spiral 3mm pitch 0.5mm until moved z < -2mm "
                    "timeout 20s\n").program()
    s = prog.instructions[-1]
    assert s.kind is Kind.SEARCH and isinstance(s.motion, Spiral)
    assert s.motion.radius_m == pytest.approx(3e-3) and s.motion.pitch_m == pytest.approx(5e-4)
    assert s.motion.speed_m_s == pytest.approx(SEARCH_SPEED_M_S)
    np.testing.assert_allclose([s.motion.u, s.motion.v], [[1, 0, 0], [0, 1, 0]])
    assert s.force_desired[2] == pytest.approx(-5.0)  # the force holds
    (c,) = s.termination.until
    assert c.quantity is Quantity.MOVED and c.op == "<" and c.value == pytest.approx(-2e-3)
    assert s.termination.timeout_s == pytest.approx(20.0)


def test_a_search_in_a_rotated_frame_spirals_in_its_plane() -> None:
    prog = _compile("frame force rotate x 90deg\ncontact z with damping\nforce z -5N\n"
                    "search spiral 3mm pitch 1mm at 5mm/s until moved z < -1mm\n").program()
    s = prog.instructions[-1]
    assert isinstance(s.motion, Spiral) and s.motion.speed_m_s == pytest.approx(5e-3)
    n = np.cross(s.motion.u, s.motion.v)  # the force axis: the frame's z in the base
    S_f = np.asarray(s.spec.S_f)
    assert abs(float(n @ S_f[2])) == pytest.approx(1.0)


# --- bad input: located, the same from check and run -------------------------------------


BAD = [
    ("normal_before_contact", "frame force normal\ncontact z with damping\n", 1, 13,
     "'frame force normal' where no contact holds"),
    ("search_no_force", "move z 0mm\nsearch spiral 3mm pitch 1mm until moved z < -2mm\n",
     2, 1, "search with no force axis"),
    ("search_two_forces", PRESS + "force x 2N\nsearch spiral 3mm pitch 1mm until "
     "moved z < -2mm\n", 4, 1, "x and z are all force-controlled"),
    ("moved_held_axis", PRESS + "force z -6N until moved x > 1mm\n", 3, 25,
     "'moved x': this statement holds x under position control"),
    ("search_pattern", PRESS + "search circle 3mm pitch 1mm until moved z < -1mm\n", 3, 8,
     "unknown search pattern 'circle'"),
    ("frame_rule", PRESS + "frame force normel\n", 3, 13, "unknown frame 'normel'"),
    ("frame_rate", PRESS + "frame force normal at 400deg/s\n", 3, 23,
     "(360 deg/s), got 6.981 rad/s (400 deg/s)"),
    ("search_settled", PRESS + "search spiral 3mm pitch 1mm until settled\n", 3, 35,
     "a search does not end 'settled'"),
]


@pytest.mark.parametrize(("name", "src", "line", "col", "text"), BAD,
                         ids=[b[0] for b in BAD])
def test_bad_input_is_a_located_error_from_check_and_run(
        name: str, src: str, line: int, col: int, text: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    e = _error(src)
    d = e.diagnostics[0]
    assert (d.span.line, d.span.column) == (line, col), d
    assert text in d.message
    p = tmp_path / f"{name}.cos"
    p.write_text(src)
    outs = []
    for cmd in ("check", "run"):
        code = cosmos([cmd, str(p)])
        out, err = capsys.readouterr()
        assert code != 0 and "Traceback" not in out + err
        outs.append(err)
    assert f"{p}:{line}:{col}: error: " in outs[0] and text in outs[0]
    assert outs[0] == outs[1]  # run refuses exactly what check refuses


WARN = [
    ("moved_held_by_a_move", PRESS + "move x 10mm until moved y > 1mm\n", 3, 25,
     "'moved y': this statement holds y under position control"),
    ("search_moved_rotation", PRESS + "search spiral 3mm pitch 1mm until moved z < -2mm "
     "or moved rz > 3deg\n", 3, 59, "'moved rz'"),
    ("search_pitch", PRESS + "search spiral 1mm pitch 2mm until moved z < -1mm\n", 3, 25,
     "makes less than one turn"),
]


@pytest.mark.parametrize(("name", "src", "line", "col", "text"), WARN,
                         ids=[w[0] for w in WARN])
def test_what_can_still_run_is_a_located_warning(
        name: str, src: str, line: int, col: int, text: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    c = _compile(src)
    (d,) = c.diagnostics
    assert (d.span.line, d.span.column) == (line, col) and text in d.message
    p = tmp_path / f"{name}.cos"
    p.write_text(src)
    assert cosmos(["check", str(p)]) == 0
    out, err = capsys.readouterr()
    assert f"{p}:{line}:{col}: warning: " in out + err
