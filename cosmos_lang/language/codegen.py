"""The code generator: checked tree (cosmos_lang/language/checked.py) → instructions.

It may assume a checked tree: every value is in SI and within its limits, every
name resolved; it raises nothing for the user. What it owns is the *mode*: which
task axes are position, force or free controlled, the desired forces on them, and
the force and torque frames. Every instruction carries the complete specification
(``Spec``, F_d in the base frame, phase, termination), so the decoder needs no history.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from cosmos_lang.language import checked as C  # noqa: N812 - short, like syntax as S
from runtime.instructions import (
    IDENTITY3,
    ZERO6,
    Approach,
    AxisMode,
    Condition,
    ContactGuard,
    Follow,
    Following,
    FrameRule,
    Hold,
    Instruction,
    Kind,
    Mat3,
    Motion,
    MoveAbsolute,
    MoveJoints,
    MoveRelative,
    Phase,
    Quantity,
    Spec,
    Spiral,
    Termination,
    Vec6,
)
from runtime.rules import CONTACT_THRESHOLD_N, CONTACT_TRAVEL_M, SETTLE_TIMEOUT_S


@dataclass
class ModeState:
    """The mode that persists between statements (and between REPL inputs)."""

    modes: tuple[AxisMode, ...] = (AxisMode.POSITION,) * 6
    f_task: tuple[float, ...] = ZERO6
    """Desired force/torque on the task axes (N, N·m): the force frame for x y z."""
    S_f: Mat3 = IDENTITY3
    S_tau: Mat3 = IDENTITY3
    """For a frame that follows the task, the frame it starts from (the reference its
    instructions' base-frame quantities are written in)."""
    follow_f: Following | None = None
    """The force frame follows the task (``frame force normal``...); None: S_f, fixed."""
    follow_tau: Following | None = None

    def copy(self) -> ModeState:
        return replace(self)

    def spec(self) -> Spec:
        key = (self.modes, self.S_f, self.S_tau)
        spec = _SPECS.get(key)
        if spec is None:
            # Spec validates and projects with numpy: share one per distinct mode
            spec = Spec(modes=self.modes, S_f=self.S_f, S_tau=self.S_tau)  # type: ignore[arg-type]
            if len(_SPECS) < 4096:
                _SPECS[key] = spec
        return spec


_SPECS: dict[tuple[tuple[AxisMode, ...], Mat3, Mat3], Spec] = {}

_SETTLE = Termination(on_settled=True, timeout_s=SETTLE_TIMEOUT_S, timeout_is_fault=False)
"""A bare ``force``/``torque``/``free``: ends when settled, or after a while (not a fault)."""


def generate(nodes: list[C.Node], state: ModeState
             ) -> tuple[ModeState, list[Instruction]]:  # fmt: skip
    """The instructions of a checked tree, and the mode after it (``state`` unchanged)."""
    gen = _Generator(state.copy())
    for node in nodes:
        gen.node(node)
    return gen.m, gen.out


class _Generator:
    def __init__(self, m: ModeState) -> None:
        self.m = m
        self.out: list[Instruction] = []

    # --- the mode --------------------------------------------------------------------

    def _set_mode(self, axis: int, mode: AxisMode, f: float = 0.0) -> None:
        m = self.m
        modes, ft = list(m.modes), list(m.f_task)
        modes[axis], ft[axis] = mode, f
        m.modes, m.f_task = tuple(modes), tuple(ft)

    def _all_position(self) -> None:
        self.m.modes, self.m.f_task = (AxisMode.POSITION,) * 6, ZERO6

    def _direction(self, axis: int) -> np.ndarray:
        """Task axis ``axis`` written in the base frame (a row of S_f or S_τ), (3,)."""
        S = self.m.S_f if axis < 3 else self.m.S_tau
        return np.asarray(S, dtype=float)[axis % 3]

    def _dir6(self, axis: int) -> tuple[float, ...]:
        d = np.zeros(6)
        if axis < 3:
            d[:3] = self._direction(axis)
        else:
            d[3:] = self._direction(axis)
        return C.exact_zeros(d)

    def _phase(self, ctx: C.Context) -> Phase:
        if AxisMode.FORCE in self.m.modes:
            return Phase.FORCE
        if AxisMode.FREE in self.m.modes and ctx.in_contact:
            return Phase.FORCE
        return Phase.FREE

    def _force_base(self) -> Vec6:
        """F_d in the base frame: S_fᵀ f on the force axes, S_τᵀ τ on the torque axes."""
        m = self.m
        pairs = zip(m.f_task, m.modes, strict=True)
        f = np.array([v if mode is AxisMode.FORCE else 0.0 for v, mode in pairs])
        out = np.concatenate([np.asarray(m.S_f).T @ f[:3], np.asarray(m.S_tau).T @ f[3:]])
        return C.exact_zeros(out)  # type: ignore[return-value]

    def _emit(self, ctx: C.Context, kind: Kind, motion: Motion, term: Termination,
              phase: Phase | None = None, force: Vec6 | None = None) -> None:  # fmt: skip
        self.out.append(Instruction(
            kind=kind,
            phase=phase or self._phase(ctx),
            spec=self.m.spec(),
            force_desired=self._force_base() if force is None else force,
            motion=motion,
            gains=ctx.gains,
            limits=ctx.limits,
            termination=term,
            source=ctx.source,
            posture_rad=ctx.posture_rad,
            follow=self._follow(),
        ))  # fmt: skip

    def _follow(self) -> Follow | None:
        m = self.m
        if m.follow_f is None and m.follow_tau is None:
            return None
        return Follow(m.follow_f, m.follow_tau)

    # --- endings -----------------------------------------------------------------------

    def _termination(self, end: C.End | None, default: Termination,
                     contact_dir: np.ndarray | None, travel_m: float) -> Termination:  # fmt: skip
        if end is None:
            return default
        if isinstance(end, C.EndFor):
            return replace(default, duration_s=end.duration_s, on_settled=False,
                           timeout_s=None, timeout_is_fault=True)  # fmt: skip
        guard = None
        if end.contact:
            assert contact_dir is not None  # the checker refused a contact without one
            guard = ContactGuard(C.exact_zeros(contact_dir), CONTACT_THRESHOLD_N, travel_m)  # type: ignore[arg-type]
        quantity = {"position": Quantity.POSITION, "moved": Quantity.MOVED}
        conds = tuple(
            Condition(quantity.get(c.quantity, Quantity.FORCE), self._dir6(c.axis),  # type: ignore[arg-type]
                      c.op, c.value)
            for c in end.conds
        )  # fmt: skip
        return replace(default, on_settled=end.settled, until=conds, contact=guard,
                       timeout_s=end.timeout_s, timeout_is_fault=True, duration_s=None)  # fmt: skip

    # --- nodes -------------------------------------------------------------------------

    def node(self, n: C.Node) -> None:
        if isinstance(n, C.SetFrame):
            if n.which == "force":
                self.m.S_f, self.m.follow_f = n.S, None
            else:
                self.m.S_tau, self.m.follow_tau = n.S, None
        elif isinstance(n, C.FollowFrame):
            fol = Following(FrameRule(n.rule), n.max_rate_rad_s)
            if n.which == "force":
                self.m.follow_f = fol
            else:
                self.m.follow_tau = fol
        elif isinstance(n, C.Search):
            self._search(n)
        elif isinstance(n, C.Stop):
            self._all_position()
            self._emit(n.ctx, Kind.MOVE, Hold(), Termination(on_reached=True))
        elif isinstance(n, C.MoveAxis):
            self._move_axis(n)
        elif isinstance(n, C.MoveTo):
            for i in range(6 if n.rpy_rad is not None else 3):
                self._set_mode(i, AxisMode.POSITION)
            self._emit(n.ctx, Kind.MOVE,
                       MoveAbsolute(n.position_m, n.rpy_rad, n.speed_m_s, n.duration_s),
                       Termination(on_reached=True))  # fmt: skip
        elif isinstance(n, C.MoveJointsTo):
            self._all_position()
            self._emit(n.ctx, n.kind, MoveJoints(n.q_rad, n.duration_s),
                       Termination(on_reached=True))  # fmt: skip
        elif isinstance(n, C.MakeContact):
            self._contact(n)
        elif isinstance(n, C.SetForce):
            contact_dir = None
            if n.axis < 3 and n.value != 0:
                contact_dir = self._direction(n.axis) * math.copysign(1.0, n.value)
            term = self._termination(n.ending, _SETTLE, contact_dir, CONTACT_TRAVEL_M)
            self._set_mode(n.axis, AxisMode.FORCE, n.value)
            self._emit(n.ctx, Kind.FORCE, Hold(), term)
        elif isinstance(n, C.Free):
            term = self._termination(n.ending, _SETTLE, None, CONTACT_TRAVEL_M)
            for a in n.axes:
                self._set_mode(a, AxisMode.FREE)
            self._emit(n.ctx, Kind.FREE, Hold(), term)
        else:
            term = self._termination(n.ending, Termination(), None, CONTACT_TRAVEL_M)
            if isinstance(n.ending, C.EndFor):
                term = Termination(duration_s=n.ending.duration_s)
            self._emit(n.ctx, Kind.WAIT, Hold(), term)

    def _move_axis(self, n: C.MoveAxis) -> None:
        d, rot = n.distance, n.axis >= 3
        delta = C.exact_zeros(np.asarray(self._dir6(n.axis)) * d)
        move_dir = np.asarray(delta[:3]) / abs(d) if (d != 0 and not rot) else None
        # 'until contact' on a move: its guard lies beyond the move's end
        term = self._termination(n.ending, Termination(on_reached=True), move_dir,
                                 abs(d) + CONTACT_TRAVEL_M)  # fmt: skip
        self._set_mode(n.axis, AxisMode.POSITION)
        self._emit(n.ctx, Kind.MOVE, MoveRelative(delta, n.speed_m_s, n.duration_s), term)  # type: ignore[arg-type]

    def _search(self, n: C.Search) -> None:
        """The spiral in the plane of the task axes ``n.plane`` (rows of S_f), the force
        kept as it is; it ends on its conditions (a fault if none by the timeout)."""
        a, b = n.plane
        u = C.exact_zeros(self._direction(a))
        v = C.exact_zeros(self._direction(b))
        term = self._termination(n.ending, Termination(), None, CONTACT_TRAVEL_M)
        self._emit(n.ctx, Kind.SEARCH,
                   Spiral(n.radius_m, n.pitch_m, n.speed_m_s, u, v),  # type: ignore[arg-type]
                   term)

    def _contact(self, n: C.MakeContact) -> None:
        axis_base = self._direction(n.axis)
        sign = math.copysign(1.0, n.velocity_m_s)
        guard = ContactGuard(C.exact_zeros(axis_base * sign), CONTACT_THRESHOLD_N, n.travel_m)  # type: ignore[arg-type]
        self._all_position()
        self._emit(n.ctx, Kind.APPROACH, Approach(C.exact_zeros(axis_base * n.velocity_m_s)),  # type: ignore[arg-type]
                   Termination(contact=guard), phase=Phase.FREE)  # fmt: skip
        if n.damping_s is not None:
            self._set_mode(n.axis, AxisMode.FORCE, 0.0)
            self._emit(n.ctx, Kind.IMPACT, Hold(), Termination(duration_s=n.damping_s),
                       phase=Phase.IMPACT, force=ZERO6)  # fmt: skip
        self._set_mode(n.axis, AxisMode.FORCE, sign * n.preload_N)  # keep pressing lightly
