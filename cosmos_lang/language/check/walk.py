"""The walk: the statements in order, each to its part of the checker, and the checked
tree (cosmos_lang/language/checked.py) assembled from the statements that make motion.

``Checker.run`` makes one ``Walk`` per script. ``Walk.statement`` dispatches with an
exhaustive ``match`` on ``syntax.Stmt``: a statement class added to that union without
a case here is a mypy error (``assert_never``).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from cosmos_lang.language import checked as C  # noqa: N812 - short, like syntax as S
from cosmos_lang.language import syntax as S  # noqa: N812 - short, like the paper's symbols
from cosmos_lang.language import units as U  # noqa: N812
from cosmos_lang.language.check.advice import Advice
from cosmos_lang.language.check.evaluate import Env, Evaluator
from cosmos_lang.language.check.procedures import Procedures, source
from cosmos_lang.language.check.ranges import Ranges
from cosmos_lang.language.check.reach import Lines
from cosmos_lang.language.check.scene import SceneChecks
from cosmos_lang.language.check.setup import Settings
from cosmos_lang.language.check.state import (
    AXIS_INDEX,
    ROTATION,
    TRANSLATION,
    CheckState,
    Frame,
    Pass,
    PlantChoices,
    StatementError,
    assert_never,
    did_you_mean,
    fail,
)
from cosmos_lang.language.errors import Diagnostic, Span, error, warning
from runtime import robots
from runtime.instructions import Kind, Sensor, as_mat3
from runtime.rules import (
    CONTACT_TRAVEL_M,
    DAMPING_TIME_S,
    DEFAULT_APPROACH_M_S,
    FRAME_RATE_MAX_RAD_S,
    FRAME_RATE_RAD_S,
    PRELOAD_N,
    SEARCH_SPEED_M_S,
    UNTIL_TIMEOUT_S,
)
from runtime.trajectory import DEFAULT_SPEED_M_S

MAX_INSTRUCTIONS = 200_000
"""Guard against runaway ``repeat`` nests."""
MAX_REPEAT = 100_000


class Checker:
    """One pass over a script against the settings so far: ``run(script, state)``.

    ``sensor``, ``robot``: the sensor and the arm the run-time will use whatever the
    script says (``--sensor``, ``--robot``): the range and joint checks use them.
    ``k_env_N_m``: the environment's stiffness the run has (``--k-env``; None: the
    table's default, ``runtime.rules.TABLE_STIFFNESS_N_M``), in the contact the advice
    assumes. ``plant``: the run's scene, scene parameters, tool and static friction
    (``--scene``, ``--scene-param``, ``--tool``, ``--noslip``) over the script's.
    """

    def __init__(self, file: str = "<script>", *, sensor: Sensor | None = None,
                 robot: str | None = None, k_env_N_m: float | None = None,
                 plant: PlantChoices | None = None) -> None:  # fmt: skip
        self.file = file
        self.sensor_override = sensor
        self.robot_override = robot
        """The arm the run will use whatever the script says (``--robot``)."""
        self.k_env_N_m = k_env_N_m
        self.plant = plant or PlantChoices()
        self._arms: dict[str, robots.RobotDescription] = {}

    def run(self, script: S.Script, state: CheckState
            ) -> tuple[CheckState, list[C.Node], list[Diagnostic]]:  # fmt: skip
        """(the settings after ``script``, its checked tree, its diagnostics: errors
        first, then warnings, each in source order). ``state`` is not changed. The tree
        is only meaningful when no diagnostic is an error. May raise RecursionError."""
        p = Pass(self.file, self.sensor_override, self.robot_override, self.k_env_N_m,
                 self._arms, state.copy(), set(script.unresolved), plant=self.plant)  # fmt: skip
        walk = Walk(p)
        walk.block(script.statements, Env(p.state.bindings), Frame())
        walk.scene.finish()
        walk.advice.give()
        return p.state, walk.nodes, p.settled()


class Walk:
    """One script's statements, in order: the settings they change, the nodes they make."""

    def __init__(self, p: Pass) -> None:
        self.p = p
        self.ev = Evaluator(p)
        self.ranges = Ranges(p, self.ev)
        self.advice = Advice(p)
        self.settings = Settings(p, self.ev, self.ranges, self.advice)
        self.scene = SceneChecks(p, self.ev)
        self.procedures = Procedures(p, self.ev, self.block)
        self.lines = Lines(p)
        self.nodes: list[C.Node] = []
        """The checked tree so far."""
        self._count = 0
        """Instructions the nodes make (``MAX_INSTRUCTIONS``)."""

    def block(self, stmts: tuple[S.Stmt, ...], env: Env, frame: Frame) -> bool:
        """Check statements; False if any failed. A failed statement's error is recorded
        (inside a call with where the bad value came from) and the walk goes on."""
        ok = True
        for st in stmts:
            try:
                self.statement(st, env, frame)
            except StatementError as f:
                ok = False
                d = f.diagnostic
                if d is None:
                    continue
                if frame.calls:  # where the bad value came from, beside any other hint
                    where = ", from ".join(
                        f"the call to '{name}' at line {sp.line}, column {sp.column}"
                        for name, sp in reversed(frame.calls))
                    d = replace(d, hint=f"{d.hint}; in {where}" if d.hint else f"in {where}")
                (self.p.of[f.of] if f.of else self.p.diags).append(d)
        return ok

    def statement(self, st: S.Stmt, env: Env, frame: Frame) -> None:
        outer, self.p.frame = self.p.frame, frame
        try:
            self._dispatch(st, env, frame)
        finally:
            self.p.frame = outer

    def _dispatch(self, st: S.Stmt, env: Env, frame: Frame) -> None:
        match st:
            case S.SensorStmt():
                self.settings.sensor(st)
            case S.RobotStmt():
                self.settings.robot(st)
            case S.SceneStmt():
                self.settings.scene(st, env)
            case S.ToolStmt():
                self.settings.tool(st)
            case S.PostureStmt():
                self.settings.posture(st, env)
            case S.RatesStmt():
                self.settings.rates(st, env)
            case S.GainsStmt():
                self.settings.gains(st, env)
            case S.LimitStmt():
                self.ranges.limit(st, env)
            case S.SpeedStmt():
                self.settings.speed(st, env)
            case S.FrameStmt():
                self._frame(st, env)
            case S.MoveStmt():
                self._move(st, env)
            case S.MoveToStmt():
                self._move_to(st, env)
            case S.MoveJointsStmt():
                self._move_joints(st, env)
            case S.HomeStmt():
                self._home(st, env)
            case S.ContactStmt():
                self._contact(st, env)
            case S.ForceStmt():
                self._force(st, env)
            case S.FreeStmt():
                self._free(st, env)
            case S.WaitStmt():
                self._wait(st, env)
            case S.SearchStmt():
                self._search(st, env)
            case S.LetStmt():
                self.ev.bind(st, env, frame)
            case S.RepeatStmt():
                self._repeat(st, env, frame)
            case S.ProcStmt():
                self.procedures.define(st, env, frame)
            case S.CallStmt():
                self.procedures.call(st, env, frame)
            case _:
                assert_never(st)

    # --- the checked tree -----------------------------------------------------------

    def _ctx(self, span: Span, instructions: int = 1) -> C.Context:
        """The settings in force for a node made at ``span`` (counts its instructions);
        the first node's line is where the arm first moves (``CheckState.moved_at``)."""
        s = self.p.state
        if self._count + instructions > MAX_INSTRUCTIONS:
            raise fail(f"the script makes more than {MAX_INSTRUCTIONS} instructions", span)
        self._count += instructions
        src = source(span, self.p.frame)
        if s.moved_at is None:
            s.moved_at = src.line
        return C.Context(src, s.gains, s.limits, s.posture_rad, bool(s.contact))

    # --- clauses --------------------------------------------------------------------

    def _pace(self, p: S.Pace | None, env: Env, rotation: bool = False,
              joints: bool = False) -> tuple[float | None, float | None]:  # fmt: skip
        """(speed, duration) of ``at``/``in``; the default speed applies to translations."""
        if p is None:
            return (None if rotation or joints else self.p.state.speed_m_s), None
        if p.kind == "in":
            return None, self.ev.positive(p.value, U.TIME, env, "the duration")
        if rotation or joints:
            raise fail(
                "'at SPEED' applies to straight moves; give a time with 'in' instead",
                p.span, "e.g. move rz 30deg in 2s",
            )  # fmt: skip
        return self.ranges.speed(p.value, env), None

    def _ending(self, ending: S.Ending | None, env: Env, *, directed: bool,
                timeout: float | None = UNTIL_TIMEOUT_S) -> C.End | None:  # fmt: skip
        """``directed``: the statement gives ``until contact`` a direction."""
        if ending is None:
            return None
        if isinstance(ending, S.For):
            return C.EndFor(self.ev.positive(ending.time, U.TIME, env, "the duration",
                                             zero_ok=True))  # fmt: skip
        return self._until(ending, env, directed, timeout)

    def _until(self, u: S.Until, env: Env, directed: bool,
               default_timeout: float | None = UNTIL_TIMEOUT_S) -> C.EndUntil:  # fmt: skip
        conds: list[C.Cond] = []
        settled = contact = False
        for c in u.conds:
            if isinstance(c, S.CondSettled):
                settled = True
            elif isinstance(c, S.CondContact):
                if not directed:
                    raise fail(
                        "'until contact' needs a direction: use it on a move or a force",
                        c.span, "e.g. move z -1in until contact",
                    )  # fmt: skip
                self.ranges.contact_threshold(c.span)
                contact = True
            else:
                conds.append(self._condition(c, env))
        timeout = (
            self.ev.positive(u.timeout, U.TIME, env, "the timeout")
            if u.timeout is not None else default_timeout
        )  # fmt: skip
        return C.EndUntil(tuple(conds), settled, contact, timeout)

    def _condition(self, c: S.CondCompare, env: Env) -> C.Cond:
        rot = c.axis in ROTATION
        at = c.axis_span or c.span
        if c.quantity == "force" and rot:
            raise fail("a force acts along x, y or z; use 'torque' for rx, ry, rz", at)
        if c.quantity == "torque" and not rot:
            raise fail("a torque acts about rx, ry or rz; use 'force' for x, y, z", at)
        if c.quantity == "position" and rot:
            raise fail("'until position' takes x, y or z", at)
        if c.quantity == "moved":
            dim = U.ANGLE if rot else U.LENGTH
        else:
            dim = {"force": U.FORCE, "torque": U.TORQUE, "position": U.LENGTH}[c.quantity]
        v = self.ev.need(c.value, dim, env)
        return C.Cond(c.quantity, AXIS_INDEX[c.axis], c.op, v)

    # --- frames ---------------------------------------------------------------------

    def _moved(self, until: S.Until | None, moving: set[int], ends_otherwise: bool) -> None:
        """``until moved AXIS`` on a task axis the statement does not move (a
        position-controlled axis it holds) would never come true: an error when the
        statement has no other way to end (its other conditions are such too, and it has
        no motion of its own to complete: a timeout fault), else a warning at the
        condition. ``moving``: the task axes the statement moves (its motion's, and every
        force or free axis); ``ends_otherwise``: it also ends when its motion completes."""
        if until is None:
            return
        held = [c for c in until.conds if isinstance(c, S.CondCompare)
                and c.quantity == "moved" and AXIS_INDEX[c.axis] not in moving]
        if not held:
            return
        other = ends_otherwise or len(held) < len(until.conds)
        for c in held:
            text = (f"'moved {c.axis}': this statement holds {c.axis} under position "
                    f"control, so it does not move along it")
            hint = ("the displacement counts along an axis the statement moves: its own "
                    "motion's, or a force or free axis (e.g. 'force z -5N' first)")
            if not other:
                raise fail(f"{text}: the condition can never come true (a timeout fault)",
                           c.axis_span or c.span, hint)
            self.p.diags.append(warning(f"{text}: the condition will not come true",
                                        c.axis_span or c.span, hint))

    def _frame(self, st: S.FrameStmt, env: Env) -> None:
        if st.which not in ("force", "torque"):
            raise fail(f"unknown frame '{st.which}' (choose force or torque)", st.which_span,
                       did_you_mean(st.which, ("force", "torque")))  # fmt: skip
        if st.follow is not None:
            self._follow_frame(st, env)
            return
        if st.matrix is not None:
            rows = []
            for v in st.matrix:
                if len(v.items) != 3:
                    raise fail(f"a matrix row has 3 numbers, got {len(v.items)}", v.span)
                rows.append([self.ev.need(x, U.NONE, env, "a matrix entry") for x in v.items])
            M = np.array(rows)
            det = float(np.linalg.det(M))
            if not np.allclose(M @ M.T, np.eye(3), atol=1e-6) or det < 0:
                raise fail(
                    f"this matrix is not a rotation (rows must be orthonormal with "
                    f"determinant +1; determinant {det:.4g})",
                    st.span, "rows are the frame's x, y, z axes written in the base frame",
                )  # fmt: skip
            # re-orthonormalise what the user rounded (polar decomposition)
            u, _, vt = np.linalg.svd(M)
            S_new = u @ vt
        else:
            R = np.eye(3)
            for r in st.rotations:
                if r.axis not in TRANSLATION:
                    raise fail(f"rotate about x, y or z, got '{r.axis}'", r.axis_span or r.span,
                               f"did you mean '{r.axis[1]}'?")  # fmt: skip
                angle = self.ev.need(r.angle, U.ANGLE, env, "the rotation")
                R = R @ _axis_rotation(r.axis, angle)  # intrinsic: each about the new axes
            S_new = R.T  # rows of S are the frame's axes in the base frame
        S_mat = as_mat3(np.array(C.exact_zeros(S_new.reshape(-1))).reshape(3, 3))
        self.nodes.append(C.SetFrame(st.which, S_mat))

    def _follow_frame(self, st: S.FrameStmt, env: Env) -> None:
        """``frame force|torque tool|normal|motion [at RATE]``: a frame that follows the
        task; the normal needs a contact to be estimated from."""
        assert st.follow is not None
        at = st.follow_span or st.span
        rules = ("tool", "normal", "motion")
        if st.follow not in rules:
            raise fail(f"unknown frame '{st.follow}' (choose base, rotate AXIS ANGLE, matrix "
                       "(...), or a frame that follows the task: tool, normal or motion)", at,
                       did_you_mean(st.follow, ("base", "rotate", "matrix", *rules)))
        rate = FRAME_RATE_RAD_S
        if st.rate is not None:
            rate = self.ev.positive(st.rate, U.ANGULAR_VELOCITY, env, "the rate of rotation")
            if rate > FRAME_RATE_MAX_RAD_S * (1 + 1e-12):
                raise fail(f"a frame turns at most {U.fmt(FRAME_RATE_MAX_RAD_S, 'deg/s')}, "
                           f"got {U.fmt(rate, 'deg/s')}", st.rate.span,
                           "it is turned at every slow-level update: faster, Ω and Ω̃ would "
                           "jump")
        if st.follow == "normal" and not self.p.state.contact:
            raise fail(f"'frame {st.which} normal' where no contact holds: the normal is "
                       "estimated from the sensed force", at,
                       "make contact first, e.g. 'contact z with damping', then "
                       f"'frame {st.which} normal'")
        self.nodes.append(C.FollowFrame(st.which, st.follow, rate))

    # --- motion ---------------------------------------------------------------------

    def _move(self, st: S.MoveStmt, env: Env) -> None:
        s = self.p.state
        if st.axis is None or st.distance is None:
            s.force_axes.clear()
            self.nodes.append(C.Stop(self._ctx(st.span)))
            return
        i = AXIS_INDEX[st.axis]
        rot = i >= 3
        d = self.ev.need(st.distance, U.ANGLE if rot else U.LENGTH, env, "the distance")
        speed, duration = self._pace(st.pace, env, rotation=rot)
        if duration is not None and not rot and d != 0:
            self.ranges.timed_move(abs(d), duration, st.pace)
        # 'until contact' on a move ends on contact or when the move completes: no
        # timeout races a slow move
        end = self._ending(st.ending, env, directed=d != 0 and not rot, timeout=None)
        s.force_axes.discard(i)
        if isinstance(st.ending, S.Until):
            self._moved(st.ending, s.force_axes | ({i} if d != 0 else set()),
                        ends_otherwise=True)
        if i in s.contact and (d == 0 or math.copysign(1.0, d) != s.contact[i]):
            del s.contact[i]  # moving away from the surface (or holding): no longer pressing
        if not rot and d != 0:
            pressed_N = max((s.press_N.get(a, 0.0) for a in s.force_axes if a < 3),
                            default=0.0)
            if pressed_N > 0.0:
                self.advice.slide(abs(d), pressed_N, st.span)
        self.advice.uses_motion(st.span)
        self.lines.relative(i, d, st.span)
        if end is not None:
            self.lines.lost()  # it may end anywhere along the line
        self.nodes.append(C.MoveAxis(self._ctx(st.span), i, d, speed, duration, end))
        if isinstance(end, C.EndUntil) and end.contact:
            if duration is None:  # the speed it touches at (a timed move's is its profile's)
                self.ranges.impact(speed or DEFAULT_SPEED_M_S, st.span)
            # a guarded move that ends on contact makes contact along its direction, as
            # 'contact' does (if it completes instead, a force after it is the user's risk)
            s.contact[i] = math.copysign(1.0, d)

    def _move_to(self, st: S.MoveToStmt, env: Env) -> None:
        pos = self.ev.vector(st.position, 3, st.unit, st.unit_span, U.LENGTH, env, "a position")
        rpy = None
        if st.orient is not None:
            assert st.orient_unit is not None and st.orient_unit_span is not None
            rpy = self.ev.vector(st.orient, 3, st.orient_unit, st.orient_unit_span, U.ANGLE,
                                 env, "an orientation")  # fmt: skip
        speed, duration = self._pace(st.pace, env)
        self.p.state.contact.clear()
        self.p.state.force_axes -= set(range(6 if rpy is not None else 3))
        self.advice.uses_motion(st.span)
        self.lines.absolute(pos, rpy, st.span)  # type: ignore[arg-type]
        self.nodes.append(C.MoveTo(self._ctx(st.span), pos, rpy, speed, duration))  # type: ignore[arg-type]

    def _move_joints(self, st: S.MoveJointsStmt, env: Env) -> None:
        q = self.ranges.joints(st.angles, st.unit, st.unit_span, env, "the joint angles")
        _, duration = self._pace(st.pace, env, joints=True)
        self._joint_move(st.span, Kind.MOVE_JOINTS, q, duration)

    def _home(self, st: S.HomeStmt, env: Env) -> None:
        _, duration = self._pace(st.pace, env, joints=True)
        self._joint_move(st.span, Kind.HOME, None, duration)

    def _joint_move(self, span: Span, kind: Kind, q_rad: tuple[float, ...] | None,
                    duration_s: float | None) -> None:  # fmt: skip
        """A move in joint space (to ``q_rad``; None: the arm's home) leaves every contact."""
        self.p.state.contact.clear()
        self.p.state.force_axes.clear()
        self.advice.uses_motion(span)
        target = self.p.arm.home_rad if q_rad is None else q_rad
        self.lines.joints(q_rad)
        self.nodes.append(C.MoveJointsTo(self._ctx(span), kind, target, duration_s))

    # --- contact and force ----------------------------------------------------------

    def _contact(self, st: S.ContactStmt, env: Env) -> None:
        if st.axis not in TRANSLATION:
            raise fail(f"contact is made along x, y or z, got '{st.axis}'",
                       st.axis_span or st.span)  # fmt: skip
        i = AXIS_INDEX[st.axis]
        if st.velocity is None:
            v = DEFAULT_APPROACH_M_S
            self.ranges.check_speed(v, st.span)
        else:
            v = self.ev.need(st.velocity, U.VELOCITY, env, "the approach velocity")
            if v == 0:
                raise fail("the approach velocity must not be zero", st.velocity.span,
                           "its sign gives the direction, e.g. at -2in/s")  # fmt: skip
            self.ranges.check_speed(v, st.velocity.span)
        travel = CONTACT_TRAVEL_M
        if st.within is not None:
            travel = self.ev.positive(st.within, U.LENGTH, env, "the travel")
        t_damp = None
        if st.damping:
            t_damp = DAMPING_TIME_S
            if st.damping_time is not None:
                t_damp = self.ev.positive(st.damping_time, U.TIME, env, "the damping time")
        self.ranges.preload(PRELOAD_N, "the contact's preload", st.span)
        self.ranges.contact_threshold(st.span, over_N=PRELOAD_N)
        self.ranges.impact(abs(v), st.span)
        self.advice.uses_force(st.span)
        ctx = self._ctx(st.span, 2 if st.damping else 1)
        self.lines.lost()
        self.p.state.contact[i] = math.copysign(1.0, v)
        self.p.state.force_axes = {i}  # the approach holds every axis, then presses on i
        self.p.state.press_N = {i: PRELOAD_N}
        self.nodes.append(C.MakeContact(ctx, i, v, travel, t_damp, PRELOAD_N))

    def _force(self, st: S.ForceStmt, env: Env) -> None:
        rot = st.axis in ROTATION
        if st.kind == "force" and rot:
            raise fail("a force acts along x, y or z; use 'torque' for rx, ry, rz",
                       st.axis_span)  # fmt: skip
        if st.kind == "torque" and not rot:
            raise fail("a torque acts about rx, ry or rz; use 'force' for x, y, z",
                       st.axis_span)  # fmt: skip
        i = AXIS_INDEX[st.axis]
        v = self.ev.need(st.value, U.TORQUE if rot else U.FORCE, env, f"the {st.kind}")
        if rot:
            self.ranges.torque(v, st.value.span)
            if v != 0 and (w := self._torque_warning(st)) is not None:
                self.p.diags.append(w)
        else:
            self.ranges.force(v, st.value.span)
            if v != 0 and i not in self.p.state.contact:
                self.p.diags.append(warning(
                    f"force along {st.axis} where no contact was made: it will accelerate "
                    f"the arm into free space",
                    st.span, f"make contact first, e.g. 'contact {st.axis} with damping'",
                ))  # fmt: skip
        end = self._ending(st.ending, env, directed=not rot and v != 0)
        self.p.state.force_axes.add(i)
        self.p.state.press_N[i] = abs(v)
        if isinstance(st.ending, S.Until):
            self._moved(st.ending, self.p.state.force_axes, ends_otherwise=False)
        self.advice.uses_force(st.span)
        self.lines.lost()
        self.nodes.append(C.SetForce(self._ctx(st.span), i, v, end))

    def _torque_warning(self, st: S.ForceStmt) -> Diagnostic | None:
        """A commanded torque with nothing to push back (None: the contact carries it,
        ``SceneChecks.carries``): a round tip touches at a point, which carries no
        moment; a flat end carries none about the contact's normal without static
        friction; without a contact nothing touches at all. The sensed torque stays 0 and
        the statement only turns the tool about the axis for its duration."""
        carried, why = self.scene.carries(AXIS_INDEX[st.axis])
        if carried:
            return None
        return warning(
            f"torque about {st.axis} with nothing to push back: {why}; the sensed torque "
            f"stays 0 and the statement only turns the tool about {st.axis}",
            st.span, f"to turn the tool, use 'move {st.axis} ANGLE'; a torque needs a contact "
            "that resists a moment (docs/language.md, Force)")

    def _free(self, st: S.FreeStmt, env: Env) -> None:
        if len(set(st.axes)) != len(st.axes):
            raise fail("an axis is named twice", st.span)
        end = self._ending(st.ending, env, directed=False)
        self.p.state.force_axes |= {AXIS_INDEX[a] for a in st.axes}
        for a in st.axes:
            self.p.state.press_N[AXIS_INDEX[a]] = 0.0  # a free axis holds no force
        if isinstance(st.ending, S.Until):
            self._moved(st.ending, self.p.state.force_axes, ends_otherwise=False)
        self.advice.uses_force(st.span)
        self.lines.lost()
        self.nodes.append(C.Free(self._ctx(st.span), tuple(AXIS_INDEX[a] for a in st.axes), end))

    def _wait(self, st: S.WaitStmt, env: Env) -> None:
        end: C.End
        if st.time is not None:
            end = C.EndFor(self.ev.positive(st.time, U.TIME, env, "the wait", zero_ok=True))
        else:
            assert st.until is not None
            end = self._until(st.until, env, False)
            self._moved(st.until, self.p.state.force_axes, ends_otherwise=False)
        self.nodes.append(C.Wait(self._ctx(st.span), end))

    def _search(self, st: S.SearchStmt, env: Env) -> None:
        """``search spiral R pitch P [at V] until ...``: the spiral is in the plane of the
        two position-controlled translations orthogonal to the one translational force (or
        free) axis; it ends on its conditions, or faults (``not_found``) when the spiral is
        complete without them (a timeout only if written)."""
        if st.pattern != "spiral":
            raise fail(f"unknown search pattern '{st.pattern}' (choose spiral)",
                       st.pattern_span, did_you_mean(st.pattern, ("spiral",)))
        s = self.p.state
        radius = self.ev.positive(st.radius, U.LENGTH, env, "the radius")
        pitch = self.ev.positive(st.pitch, U.LENGTH, env, "the pitch")
        if st.speed is None:
            speed = SEARCH_SPEED_M_S
            self.ranges.check_speed(speed, st.span)
        else:
            speed = self.ranges.speed(st.speed, env)
        pressed = sorted(a for a in s.force_axes if a < 3)
        if not pressed:
            raise fail(
                "search with no force axis: the spiral runs on the position-controlled axes "
                "orthogonal to the force axis, while the force holds the tool on the surface",
                st.span, "press first, e.g. 'contact z with damping' then 'force z -5N'")
        if len(pressed) > 1:
            both = " and ".join(TRANSLATION[a] for a in pressed)
            raise fail(
                f"search spirals in the plane orthogonal to one force axis; {both} are all "
                "force-controlled or free", st.span,
                f"hold all but one by position, e.g. 'move {TRANSLATION[pressed[-1]]} 0mm'")
        if pitch > radius:
            self.p.diags.append(warning(
                f"a spiral of radius {U.fmt(radius, 'mm')} with a pitch of "
                f"{U.fmt(pitch, 'mm')} makes less than one turn", st.pitch.span,
                "the pitch is the growth of the radius per turn: choose it at most the "
                "radius (about the clearance you search for)"))
        plane = tuple(a for a in range(3) if a != pressed[0])
        for c in st.until.conds:
            if isinstance(c, S.CondSettled):
                raise fail("a search does not end 'settled': it moves until a condition "
                           "holds", c.span, "e.g. until moved z < -2mm")
        end = self._until(st.until, env, False, None)
        self._moved(st.until, s.force_axes | set(plane), ends_otherwise=False)
        self.advice.uses_motion(st.span)
        self.nodes.append(C.Search(self._ctx(st.span), radius, pitch, speed,
                                   (plane[0], plane[1]), end))

    # --- structure ------------------------------------------------------------------

    def _repeat(self, st: S.RepeatStmt, env: Env, frame: Frame) -> None:
        n = self.ev.need(st.count, U.NONE, env, "the repeat count")
        if n != int(n) or n < 0:
            raise fail(f"the repeat count must be a whole number, got {n:g}", st.count.span)
        if n > MAX_REPEAT:
            raise fail(f"the repeat count is over {MAX_REPEAT}", st.count.span)
        inner = replace(frame, in_block=True)
        for _ in range(int(n)):
            if not self.block(st.body, env, inner):
                break  # the same mistakes would repeat


def _axis_rotation(axis: str, angle_rad: float) -> np.ndarray:
    """The elementary rotation (3×3) by ``angle_rad`` about the axis x, y or z."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def check(script: S.Script, *, sensor: Sensor | None = None, robot: str | None = None,
          k_env_N_m: float | None = None) -> list[Diagnostic]:  # fmt: skip
    """Every error and warning of a parsed script, in source order (never raises for them)."""
    try:
        return Checker(script.file, sensor=sensor, robot=robot,
                       k_env_N_m=k_env_N_m).run(script, CheckState())[2]
    except RecursionError:
        return [error("an expression is nested too deeply", None)]
