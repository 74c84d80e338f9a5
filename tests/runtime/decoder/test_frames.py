"""runtime/decoder/frames.py: the frames that follow the task (the tracker's bounded rate
of rotation, the contact normal estimate under Coulomb friction, the motion frame's x,
re-expression), on a stand-in host; then end-to-end runs on the simulated arm (the
cylinder scene's ground truth for the normal, the travel for the motion frame)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from runtime.decoder.frames import (
    FrameTracker,
    bounded,
    least_rotation,
    measure_normal,
    motion_axis,
    reexpress,
)
from runtime.decoder.settings import FrameSettings
from runtime.instructions import (
    AxisMode,
    Condition,
    Follow,
    Following,
    FrameRule,
    Hold,
    Instruction,
    Kind,
    MoveRelative,
    Phase,
    Quantity,
    Source,
    Spec,
    Termination,
    as_mat3,
)
from runtime.trajectory import matrix_to_rotvec, rotation_exp

if TYPE_CHECKING:
    from runtime.decoder import Decoder
    from runtime.simulation import Simulation

SETTINGS = FrameSettings()
DYN_T = 0.01  # one slow-level update every 10 ms (100 Hz)


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    a, b = unit(a), unit(b)
    return math.degrees(math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b)))


def frame_angle(S: np.ndarray, S0: np.ndarray) -> float:
    """The rotation (rad) between two frames (3×3, rows their axes)."""
    return float(np.linalg.norm(matrix_to_rotvec(S.T @ S0)))


vectors = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array).filter(
    lambda v: float(np.linalg.norm(v)) > 0.1)


# --- rotations ---------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(vectors, vectors)
def test_least_rotation_takes_a_to_b_by_the_angle_between(a: np.ndarray, b: np.ndarray) -> None:
    a, b = unit(a), unit(b)
    G = least_rotation(a, b)
    np.testing.assert_allclose(G @ a, b, atol=1e-9)
    np.testing.assert_allclose(G @ G.T, np.eye(3), atol=1e-12)
    assert math.degrees(np.linalg.norm(matrix_to_rotvec(G))) == pytest.approx(
        angle_deg(a, b), abs=1e-6)


def test_least_rotation_of_opposite_vectors_is_half_a_turn() -> None:
    a = np.array([0.0, 0.0, 1.0])
    G = least_rotation(a, -a)
    np.testing.assert_allclose(G @ a, -a, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(vectors, st.floats(0.0, 3.0))
def test_bounded_cuts_the_angle_and_keeps_the_axis(w: np.ndarray, lim: float) -> None:
    w = unit(w) * 3.0  # 3 rad, under half a turn: the axis is w's
    G = bounded(rotation_exp(w), lim)
    g = matrix_to_rotvec(G)
    assert float(np.linalg.norm(g)) == pytest.approx(min(lim, 3.0), abs=1e-9)
    if lim > 1e-6:
        np.testing.assert_allclose(unit(g), unit(w), atol=1e-9)
    assert bounded(rotation_exp(w), None) is not None


# --- the contact normal ------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(vectors, vectors, st.floats(0.0, 0.95), st.floats(5.0, 50.0), st.floats(0.003, 0.1))
def test_the_normal_removes_coulomb_friction_whatever_mu(
        n: np.ndarray, t: np.ndarray, mu: float, N: float, speed: float) -> None:
    """Sliding: F = −N n + µN t̂ (the tool drags the surface along its velocity): the
    estimate is n exactly, from any reference within the sliding gate."""
    n = unit(n)
    t = t - float(t @ n) * n
    if float(np.linalg.norm(t)) < 1e-3:
        return
    t = unit(t)
    F = -N * n + mu * N * t
    est, sliding = measure_normal(F, speed * t, n, SETTINGS)
    assert sliding and est is not None
    assert angle_deg(est, n) < 1e-6


def test_sticking_gives_the_raw_reading_and_a_small_force_none() -> None:
    n = np.array([0.0, -math.sin(0.35), math.cos(0.35)])
    F = -10.0 * n + np.array([3.0, 0.0, 0.0])  # static friction, anywhere in the cone
    est, sliding = measure_normal(F, np.zeros(3), n, SETTINGS)
    assert not sliding and est is not None
    np.testing.assert_allclose(est, -F / np.linalg.norm(F))
    assert measure_normal(0.5 * SETTINGS.min_force_N * n, np.zeros(3), None, SETTINGS) == (
        None, False)


def test_a_reading_against_the_motion_is_not_friction() -> None:
    """Friction never pushes the surface against the tool's motion: a transient, held."""
    n = np.array([0.0, 0.0, 1.0])
    F = np.array([-4.0, 0.0, -10.0])
    est, sliding = measure_normal(F, np.array([0.02, 0.0, 0.0]), n, SETTINGS)
    assert not sliding
    np.testing.assert_allclose(est, -F / np.linalg.norm(F))


def test_the_motion_axis_is_the_travel_in_the_plane_orthogonal_to_z() -> None:
    z = np.array([0.0, 0.0, 1.0])
    x = motion_axis(np.array([0.01, 0.01, 0.05]), z, SETTINGS)
    assert x is not None
    np.testing.assert_allclose(x, unit(np.array([1.0, 1.0, 0.0])), atol=1e-12)
    assert motion_axis(np.array([0.0, 0.0, 0.05]), z, SETTINGS) is None  # no travel in it


# --- the tracker, on a stand-in host ------------------------------------------------------


@dataclass
class _Servo:
    spec: Spec = field(default_factory=Spec.position_everywhere)
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    xdot: np.ndarray = field(default_factory=lambda: np.zeros(6))
    slow_updates: int = 0


@dataclass
class _Host:
    """What the tracker reads: the servo's pose, velocity and slow-level count, the
    sensed force and the clock."""

    servo: _Servo = field(default_factory=_Servo)
    F_s: np.ndarray = field(default_factory=lambda: np.zeros(6))
    t_s: float = 0.0
    servo_period_s: float = 1e-3

    def advance(self, tracker: FrameTracker, instr: Instruction, ticks: int = 10
                ) -> Instruction | None:
        """One slow-level period of ``ticks`` servo ticks; the tracker's update."""
        live = None
        for k in range(ticks):
            self.t_s += self.servo_period_s
            if k == ticks - 1:
                self.servo.slow_updates += 1
            if tracker.due(self):  # type: ignore[arg-type]
                live = tracker.update(self, instr)  # type: ignore[arg-type]
        return live


FORCE_Z = Spec.position_everywhere().with_mode(2, AxisMode.FORCE)


def _instr(rule: FrameRule, rate_rad_s: float, *, motion: object = None,
           which: str = "force") -> Instruction:
    fol = Following(rule, rate_rad_s)
    follow = Follow(force=fol) if which == "force" else Follow(torque=fol)
    return Instruction(
        kind=Kind.FORCE, spec=FORCE_Z, phase=Phase.FORCE,
        force_desired=(0.0, 0.0, -10.0, 0.0, 0.0, 0.0),
        motion=motion if motion is not None else Hold(),  # type: ignore[arg-type]
        termination=Termination(
            until=(Condition(Quantity.FORCE, (0.0, 0.0, 1.0, 0.0, 0.0, 0.0), "<", -20.0),),
            timeout_s=5.0),
        source=Source(1, 1, "force z -10N"), follow=follow)


@settings(max_examples=60, deadline=None)
@given(vectors, vectors, st.floats(0.05, 6.0))
def test_the_normal_frame_turns_at_most_its_rate_and_reaches_the_normal(
        n0: np.ndarray, n1: np.ndarray, rate: float) -> None:
    """The contact normal jumps from n0 to n1 (a sticking reading): the frame's z goes to
    n0 at the start (a new rule), then turns toward n1 by at most rate × Δt per update,
    and arrives."""
    n0, n1 = unit(n0), unit(n1)
    host = _Host()
    tr = FrameTracker()
    tr.begin(host)  # type: ignore[arg-type]
    host.F_s[:3] = -12.0 * n0
    instr = _instr(FrameRule.NORMAL, rate)
    live = tr.start(host, instr)  # type: ignore[arg-type]
    np.testing.assert_allclose(np.asarray(live.spec.S_f)[2], n0, atol=1e-9)
    host.F_s[:3] = -12.0 * n1
    # a new reading is taken only while sliding (sticking, the estimate holds): slide
    # along a tangent of n1 fast enough
    # (along both surfaces: a tangential speed whichever the reference)
    t = np.cross(n0, n1)
    if float(np.linalg.norm(t)) < 1e-6:
        t = np.cross(n1, [1.0, 0.0, 0.0] if abs(n1[0]) < 0.9 else [0.0, 1.0, 0.0])
    t = unit(t)
    host.servo.xdot[:3] = 0.02 * t
    tr.settings = FrameSettings(normal_smoothing_s=0.0, max_lean_rad=math.pi / 2)
    S_prev = tr.S_f.copy()
    need = angle_deg(n0, n1)
    for _ in range(int(math.radians(need) / (rate * DYN_T)) + 5):
        host.advance(tr, instr)
        step = frame_angle(tr.S_f, S_prev)
        assert step <= rate * DYN_T * (1 + 1e-9) + 1e-12
        np.testing.assert_allclose(tr.S_f @ tr.S_f.T, np.eye(3), atol=1e-12)
        S_prev = tr.S_f.copy()
    assert angle_deg(tr.S_f[2], n1) < 1e-6


def test_the_tool_frame_follows_the_tool_at_its_rate() -> None:
    host = _Host()
    tr = FrameTracker()
    tr.begin(host)  # type: ignore[arg-type]
    instr = _instr(FrameRule.TOOL, math.radians(30.0), which="torque")
    live = tr.start(host, instr)  # type: ignore[arg-type]
    np.testing.assert_allclose(live.spec.S_tau, np.eye(3))  # R = I: the tool's is the base's
    np.testing.assert_allclose(live.spec.S_f, np.eye(3))  # the force frame stays fixed
    host.servo.R = rotation_exp(np.array([0.0, 0.0, math.radians(45.0)]))  # the tool turns
    angles = []
    for _ in range(200):
        host.advance(tr, instr)
        angles.append(math.degrees(frame_angle(tr.S_tau, np.eye(3))))
    np.testing.assert_allclose(np.diff(angles)[:100], 0.3, atol=1e-9)  # 30°/s × 10 ms
    assert angles[-1] == pytest.approx(45.0, abs=1e-9)
    np.testing.assert_allclose(tr.S_tau, host.servo.R.T, atol=1e-12)
    np.testing.assert_allclose(tr.S_f, np.eye(3))


def test_the_motion_frame_turns_x_to_the_travel_and_keeps_z() -> None:
    host = _Host()
    tr = FrameTracker()
    tr.begin(host)  # type: ignore[arg-type]
    instr = _instr(FrameRule.MOTION, math.radians(90.0))
    tr.start(host, instr)  # type: ignore[arg-type]
    np.testing.assert_allclose(tr.S_f, np.eye(3))  # at rest: no travel, it holds
    travel = unit(np.array([-1.0, 1.0, 0.3]))
    host.servo.xdot[:3] = 0.01 * travel
    steps = [host.advance(tr, instr) for _ in range(200)]
    assert any(s is not None for s in steps)
    np.testing.assert_allclose(tr.S_f[2], [0.0, 0.0, 1.0], atol=1e-12)
    assert angle_deg(tr.S_f[0], np.array([-1.0, 1.0, 0.0])) < 1e-6
    host.servo.xdot[:] = 0.0  # stopping: x holds where it was
    S = tr.S_f.copy()
    assert host.advance(tr, instr) is None
    np.testing.assert_allclose(tr.S_f, S)


def test_reexpress_keeps_what_the_script_wrote_on_the_task_axes() -> None:
    """The live instruction's F_d, conditions and move, turned with the frame: their task
    components stay."""
    G = rotation_exp(np.array([0.3, -0.2, 0.1]))
    S_new = np.asarray(G)  # a frame (rows its axes)
    instr = _instr(FrameRule.NORMAL, 1.0, motion=MoveRelative((0.01, 0.0, 0.0, 0.0, 0.0, 0.0)))
    live = reexpress(instr, S_new, np.eye(3))
    assert live.spec.S_f == as_mat3(S_new)
    F = np.asarray(live.force_desired)
    np.testing.assert_allclose(S_new @ F[:3], [0.0, 0.0, -10.0], atol=1e-12)
    d = np.asarray(live.termination.until[0].direction)
    np.testing.assert_allclose(d[:3], S_new[2], atol=1e-12)
    assert isinstance(live.motion, MoveRelative)
    np.testing.assert_allclose(np.asarray(live.motion.delta)[:3], 0.01 * S_new[0], atol=1e-12)


# --- end to end: the simulated arm ----------------------------------------------------------


def _run(script: str, **plant: object) -> tuple[Simulation, Decoder]:
    from cosmos_lang.language.compiler import Compiler
    from runtime.decoder import Decoder
    from runtime.plant import PlantConfig
    from runtime.simulation import SimConfig, Simulation

    c = Compiler("frames.cos")
    c.compile(script)
    sim = Simulation(SimConfig(plant=PlantConfig(**plant)))  # type: ignore[arg-type]
    dec = Decoder(c.program().instructions)
    res = sim.run(dec, max_time_s=20.0)
    assert res.ok, res.fault
    return sim, dec


def _rows(sim: Simulation, line: int, after_s: float = 0.0) -> np.ndarray:
    a = sim.trace.array()
    rows = a[a[:, sim.trace.index["line"]] == line]
    return rows[rows[:, 0] >= rows[0, 0] + after_s]


def test_the_normal_frame_follows_the_cylinder_within_3_degrees() -> None:
    """90 mm (52°) around the 100 mm cylinder at 2 cm/s, −10 N along the estimated normal,
    friction on and sticking (no-slip): the force frame's z (the trace's columns) against
    the scene's true normal under the tool, every tick of the slide."""
    sim, dec = _run("contact z with damping for 0.1s\nframe force normal\n"
                    "force z -10N for 0.3s\nmove x 90mm at 20mm/s\n",
                    scene="cylinder", friction_noslip=True)
    p, ix = sim.plant, sim.trace.index
    rows = _rows(sim, 4, after_s=0.2)
    errs = []
    for row in rows:
        pos = row[ix["x"]:ix["x"] + 3] - p.scene_origin_m
        truth = np.array(p.scene.surface_normal(tuple(pos)))
        errs.append(angle_deg(row[ix["zf_x"]:ix["zf_x"] + 3], truth))
    turned = angle_deg(np.array(p.scene.surface_normal(tuple(
        rows[-1, ix["x"]:ix["x"] + 3] - p.scene_origin_m))), np.array([0.0, 0.0, 1.0]))
    assert turned > 45.0  # the normal really turned
    assert float(np.median(errs)) < 3.0 and max(errs) < 5.0, (np.median(errs), max(errs))
    assert dec.frames.sliding  # the last estimate was made sliding (friction removed)
    # the force along the estimated normal held: −10 N within 10 % (RMS)
    f = np.einsum("ij,ij->i", rows[:, ix["fx"]:ix["fx"] + 3], rows[:, ix["zf_x"]:ix["zf_x"] + 3])
    assert float(np.sqrt(np.mean((f + 10.0) ** 2))) < 1.0


def test_the_motion_frame_x_is_the_direction_of_travel_turning_at_its_rate() -> None:
    """A straight move in the base 60° from x, the force frame following the motion at
    90°/s: its x turns onto the travel within the rate bound, z stays up."""
    from runtime.plant import Plant, PlantConfig

    x0 = Plant(PlantConfig()).tool_pose()[0] * 1e3
    target = x0 + 40.0 * np.array([math.cos(math.radians(60)), math.sin(math.radians(60)), 0])
    sim, _ = _run("frame force motion at 90deg/s\n"
                  f"move to ({target[0]:.4f}, {target[1]:.4f}, {target[2]:.4f}) mm at 20mm/s\n")
    ix = sim.trace.index
    rows = _rows(sim, 2)
    xf = rows[:, ix["xf_x"]:ix["xf_x"] + 3]
    np.testing.assert_allclose(rows[:, ix["zf_x"]:ix["zf_x"] + 3], [[0.0, 0.0, 1.0]] * len(rows),
                               atol=1e-12)
    steps = [angle_deg(a, b) for a, b in itertools.pairwise(xf)]
    dyn_T = 1.0 / 100.0  # the default dynamics rate
    assert max(steps) <= 90.0 * dyn_T * (1 + 1e-6)
    # against the measured travel over the last 10 ms (once turned: 60° at 90°/s, 0.67 s)
    pos = rows[:, ix["x"]:ix["x"] + 3]
    k = 10
    # while it cruises (not the stop, nor the settling after it: over 10 ticks at 20 mm/s
    # the tool moves 0.4 mm)
    errs = [angle_deg(xf[i], pos[i] - pos[i - k]) for i in range(k, len(rows))
            if rows[0, 0] + 1.0 < rows[i, 0]
            and float(np.linalg.norm(pos[i] - pos[i - k])) > 0.3e-3]
    assert len(errs) > 200 and max(errs) < 0.5, max(errs)
