"""Frames that follow the task (``frame force|torque tool|normal|motion``): the force and
torque frames S_f, S_τ the running instruction actually has, updated at the dynamics rate
with a bounded rate of rotation, and everything of the instruction written in its
compiled frames turned into them.

- **The frames** (``FrameTracker``). An instruction whose ``follow`` names a rule for a
  frame has that frame turned, at every slow-level update (``Servo.slow_updates``), toward
  the rule's target, by at most ``max_rate_rad_s`` × the time since the last update:

  - ``tool``: the tool's orientation, S = Rᵀ (R: the servo's estimate);
  - ``normal``: z along the contact normal estimated from the sensed force (below), x
    and y turned with it by the least rotation;
  - ``motion``: x along the direction of travel (the tool's velocity J q̇ in the plane
    orthogonal to the frame's z), z where it is.

  When an instruction starts with a rule the previous one did not have (a new ``frame``
  statement), the frame goes to the rule's target at once, as a fixed frame does between
  instructions (a tool frame is half a turn from the base's at home). The frame of an
  instruction without ``follow`` is its compiled one.

- **The contact normal** (``measure_normal``). The sensed force F (the tool on the
  environment) is the contact's: the normal reaction N n plus the friction, which is
  anywhere in the friction cone while the tool sticks and −µN along the sliding velocity
  while it slides. So the estimate takes the mean F and mean ẋ = J q̇ over the ticks since
  the last update (the dynamics period: a period-2 ripple of a stick-slip contact mostly
  cancels), and

  - with |F| under ``NORMAL_MIN_FORCE_N`` (out of contact) it holds;
  - with a tangential speed |v_t| = |ẋ − (ẋ·n̂) n̂| of at least ``FRAME_SLIDE_SPEED_M_S``
    (n̂ the estimate so far) it removes F's component along v_t: n = −F′/|F′|,
    F′ = F − (F·t̂) t̂, t̂ = v_t/|v_t| — exact for Coulomb friction, whatever µ;
  - sticking, it holds the last estimate (the reading then tells friction from a tilted
    surface apart only up to atan µ, 27° at µ = 0.5) — unless it has none yet: the first
    estimate is −F/|F|.

- **Re-expression** (``reexpress``). The compiler writes an instruction's base-frame
  quantities (F_d, the conditions' directions, the contact guard's direction, a relative
  move's delta, an approach's velocity, a spiral's plane) with its ``Spec.S_f``/``S_tau``
  (the frame it starts from): their task-frame components are what the script wrote. The
  running ("live") instruction has them turned by Q = S_nowᵀ S_compiled, so they stay
  attached to the task axes as the frame turns.

- **Set-points while the frame turns** (``FollowingSetpoint``, for a hold, a relative
  move and a search in a following frame): the plan (planned at the start in the start's
  frame) advances the set-point by its own increments turned by the frame's rotation since
  the start (a move along x travels along the x that turns: 90° around a cylinder), and at
  every update the set-point is re-anchored on the new force axes to the measured pose,
  x_d ← x + Ω (x_d − x) (rotations likewise): a stale offset along a force axis, which the
  servo ignores there, would otherwise become a position error on the axes it turns into.
  The force integral stays in task coordinates (``Servo.set_frames``).

docs/decoder.md, "Frames that follow the task".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from runtime.decoder.host import DecoderHost
from runtime.decoder.settings import FrameSettings
from runtime.instructions import (
    Approach,
    Following,
    FrameRule,
    Instruction,
    MoveRelative,
    Spec,
    Spiral,
    as_mat3,
)
from runtime.servo import Setpoint
from runtime.trajectory import matrix_to_rotvec, rotation_exp, rotvec_to_matrix

_EYE3 = np.eye(3)
FIRST_SLIDE_FACTOR = 3.0
"""A first estimate while sliding (no reference yet) needs this multiple of the sliding
speed (``FrameSettings.slide_speed_m_s``)."""
CANDIDATE_UPDATES = 3
"""A first sliding estimate waits this many updates at most for one that agrees."""


# --- rotations ------------------------------------------------------------------------


def least_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation (3×3, base frame) of least angle taking the unit vector a to the unit
    vector b (about a × b; half a turn about an axis ⟂ a when b = −a)."""
    c = float(a @ b)
    w = np.cross(a, b)
    s = float(np.linalg.norm(w))
    if s < 1e-12:
        if c > 0.0:
            return _EYE3.copy()
        k = np.cross(a, (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0))
        return rotation_exp(math.pi * k / np.linalg.norm(k))
    return rotation_exp(w * (math.atan2(s, c) / s))


def bounded(G: np.ndarray, max_angle_rad: float | None) -> np.ndarray:
    """The rotation G (3×3) with its angle cut to ``max_angle_rad`` (None: G itself)."""
    if max_angle_rad is None:
        return G
    w = matrix_to_rotvec(G)
    th = float(np.linalg.norm(w))
    if th <= max_angle_rad:
        return G
    return rotation_exp(w * (max_angle_rad / th))


def orthonormal(S: np.ndarray) -> np.ndarray:
    """The nearest rotation to S (polar decomposition): turned step after step, a frame
    would drift from orthonormal by rounding."""
    u, _, vt = np.linalg.svd(S)
    R = u @ vt
    if np.linalg.det(R) < 0.0:  # pragma: no cover - S is a rotation up to rounding
        u[:, -1] = -u[:, -1]
        R = u @ vt
    return R


def turned(S: np.ndarray, G: np.ndarray) -> np.ndarray:
    """The frame S (rows: its axes in the base frame) with its axes turned by the base-frame
    rotation G: S Gᵀ."""
    return orthonormal(S @ G.T)


# --- the estimate -----------------------------------------------------------------------


def measure_normal(F: np.ndarray, v: np.ndarray, n_ref: np.ndarray | None,
                   settings: FrameSettings) -> tuple[np.ndarray | None, bool]:
    """The outward contact normal (3,) from a sensed force F (3,, the tool on the
    environment) and the tool's velocity v (3,): (n, sliding), or (None, False) when the
    force is too small. Sliding (tangential speed to ``n_ref``, else to −F, at least the
    settings'), F's component along the tangential velocity is removed; sticking, n = −F/|F|
    (the caller holds its last estimate instead)."""
    f = float(np.linalg.norm(F))
    if not f >= settings.min_force_N:
        return None, False
    raw = -F / f
    ref = raw if n_ref is None else n_ref
    v_n = float(v @ ref)
    speed = float(np.linalg.norm(v - v_n * ref))
    # Sliding: along the surface, to within ``max_lean`` of ref's tangent plane (pressing
    # in or bouncing off, the reading carries the contact's dynamics). The velocity itself,
    # not its part in ref's plane, is the friction's direction: with ref's, ref confirmed
    # itself (a tilt of ref left in F′), and the estimate stuck on a curved surface.
    # Without an estimate, ref is the raw reading, which friction leans by up to
    # atan(max_friction) toward the velocity: the gate allows that lean besides, and
    # takes a faster slide (starting to slide, the velocity still carries the contact's
    # settling along the normal, and a first estimate that leans would stay: every later
    # one is gated against it).
    lean = settings.max_lean_rad
    min_speed = settings.slide_speed_m_s
    if n_ref is None:
        lean += math.atan(settings.max_friction)
        min_speed *= FIRST_SLIDE_FACTOR
    if (speed >= min_speed
            and abs(v_n) <= math.tan(min(lean, 0.5 * math.pi - 1e-6)) * speed):
        t = v / math.hypot(speed, v_n)
        friction = float(F @ t)  # the tool drags the surface along its motion
        Fp = F - friction * t
        fp = float(np.linalg.norm(Fp))
        # (against the motion beyond rounding: no friction; none at all: µ = 0, exact)
        if fp >= settings.min_force_N and -1e-9 * fp <= friction <= settings.max_friction * fp:
            return -Fp / fp, True
    return raw, False


def motion_axis(v: np.ndarray, z: np.ndarray, settings: FrameSettings) -> np.ndarray | None:
    """The direction of travel (3,) in the plane orthogonal to z, or None below the
    settings' speed."""
    t = v - float(v @ z) * z
    speed = float(np.linalg.norm(t))
    if speed < settings.slide_speed_m_s:
        return None
    return t / speed


def smoothed(n: np.ndarray, n_new: np.ndarray, alpha: float) -> np.ndarray:
    """The unit vector n moved the fraction ``alpha`` toward n_new (renormalised)."""
    m = n + alpha * (n_new - n)
    return m / float(np.linalg.norm(m))


# --- re-expression --------------------------------------------------------------------


def turn6(S_f: np.ndarray, S_tau: np.ndarray, S_f0: np.ndarray, S_tau0: np.ndarray
          ) -> np.ndarray:
    """Q (6×6, base frame, block-diagonal): base coordinates written with the frames
    (S_f0, S_τ0) → the same task coordinates with (S_f, S_τ): diag(S_fᵀ S_f0, S_τᵀ S_τ0)."""
    Q = np.zeros((6, 6))
    Q[:3, :3] = S_f.T @ S_f0
    Q[3:, 3:] = S_tau.T @ S_tau0
    return Q


def _vec(Q: np.ndarray, v: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(float(x) for x in Q @ np.asarray(v, dtype=float))


def reexpress(instr: Instruction, S_f: np.ndarray, S_tau: np.ndarray) -> Instruction:
    """``instr`` (compiled) with the frames (S_f, S_τ) instead of its ``Spec``'s, and every
    base-frame quantity written with those turned with them (module docstring)."""
    spec0 = instr.spec
    Q = turn6(S_f, S_tau, np.asarray(spec0.S_f), np.asarray(spec0.S_tau))
    Qf = Q[:3, :3]
    spec = Spec(modes=spec0.modes, S_f=as_mat3(S_f), S_tau=as_mat3(S_tau))
    term = instr.termination
    until = tuple(replace(c, direction=_vec(Q, c.direction)) for c in term.until)  # type: ignore[arg-type]
    guard = term.contact
    if guard is not None:
        guard = replace(guard, direction=_vec(Qf, guard.direction))  # type: ignore[arg-type]
    mo = instr.motion
    if isinstance(mo, MoveRelative):
        mo = replace(mo, delta=_vec(Q, mo.delta))  # type: ignore[arg-type]
    elif isinstance(mo, Approach):
        mo = replace(mo, velocity_m_s=_vec(Qf, mo.velocity_m_s))  # type: ignore[arg-type]
    elif isinstance(mo, Spiral):
        mo = replace(mo, u=_vec(Qf, mo.u), v=_vec(Qf, mo.v))  # type: ignore[arg-type]
    return replace(instr, spec=spec, force_desired=_vec(Q, instr.force_desired),  # type: ignore[arg-type]
                   termination=replace(term, until=until, contact=guard), motion=mo)


# --- the set-point while the frame turns ----------------------------------------------


class FollowingSetpoint:
    """The motion set-point of an instruction in a following frame (module docstring):
    ``plan`` is the plan's own sample (base frame, the frames at the start), ``x_d``,
    ``R_d`` the set-point, advanced by the plan's increments turned by ``Q_f``, ``Q_tau``
    (the frames' rotation since the start) and re-anchored at every update (``turn``)."""

    def __init__(self, x0: np.ndarray, R0: np.ndarray, spec: Spec) -> None:
        self.S_f0 = np.array(spec.S_f, dtype=float)
        """The frames at the start (the plan's)."""
        self.S_tau0 = np.array(spec.S_tau, dtype=float)
        self.plan = Setpoint(x0, R0)
        self.x_d = np.array(x0, dtype=float)
        self.R_d = np.array(R0, dtype=float)
        self._x_prev = self.x_d.copy()
        self._R_prev = self.R_d.copy()
        self.Q_f = _EYE3.copy()
        self.Q_tau = _EYE3.copy()

    def integrate(self, sp: Setpoint) -> None:
        """The plan's latest sample → this tick's set-point ``sp``."""
        plan = self.plan
        self.x_d += self.Q_f @ (plan.x_d - self._x_prev)
        w = matrix_to_rotvec(plan.R_d @ self._R_prev.T)
        if np.any(w):
            self.R_d = orthonormal(rotvec_to_matrix(self.Q_tau @ w) @ self.R_d)
        self._x_prev[:] = plan.x_d
        self._R_prev[:] = plan.R_d
        sp.x_d[:] = self.x_d
        sp.R_d[:] = self.R_d
        sp.v_d[:3] = self.Q_f @ plan.v_d[:3]
        sp.v_d[3:] = self.Q_tau @ plan.v_d[3:]
        sp.a_d[:3] = self.Q_f @ plan.a_d[:3]
        sp.a_d[3:] = self.Q_tau @ plan.a_d[3:]

    def turn(self, spec: Spec, x: np.ndarray, R: np.ndarray) -> None:
        """The frames turned to ``spec``'s; the set-point re-anchored on the force axes of
        its Ω to the measured pose x (3,), R (3, 3)."""
        self.Q_f = np.asarray(spec.S_f).T @ self.S_f0
        self.Q_tau = np.asarray(spec.S_tau).T @ self.S_tau0
        Omega = spec.Omega
        P = Omega[:3, :3]
        if not np.allclose(P, _EYE3, rtol=0.0, atol=1e-12):
            self.x_d = x + P @ (self.x_d - x)
        Pr = Omega[3:, 3:]
        if not np.allclose(Pr, _EYE3, rtol=0.0, atol=1e-12):
            e = matrix_to_rotvec(self.R_d @ R.T)
            self.R_d = orthonormal(rotvec_to_matrix(Pr @ e) @ R)


# --- the tracker ------------------------------------------------------------------------


@dataclass
class _Averages:
    """The sensed force and the tool's velocity summed since the last update."""

    F: np.ndarray
    v: np.ndarray
    n: int = 0

    def clear(self) -> None:
        self.F[:] = 0.0
        self.v[:] = 0.0
        self.n = 0


class FrameTracker:
    """The frames the running instructions have (module docstring): ``start`` gives an
    instruction's live form, ``update`` turns the frames at a slow-level update."""

    def __init__(self, settings: FrameSettings | None = None) -> None:
        self.settings = settings or FrameSettings()
        self.S_f = _EYE3.copy()
        """The force frame running now (3×3, rows: its axes in the base frame)."""
        self.S_tau = _EYE3.copy()
        self.rules: tuple[Following | None, Following | None] = (None, None)
        """The force and torque frames' rules of the instruction running."""
        self.normal: np.ndarray | None = None
        """The latest estimate of the contact normal (3,) (None: none yet)."""
        self.sliding = False
        """The latest estimate was made while sliding."""
        self._candidate: np.ndarray | None = None
        """A first sliding estimate waiting for the next update to agree."""
        self._candidate_age = 0
        self._avg = _Averages(np.zeros(3), np.zeros(3))
        self._slow = 0
        self._t_update = 0.0
        self._dt = 0.0
        self._designed = (_EYE3.copy(), _EYE3.copy())

    # --- a run, an instruction --------------------------------------------------------

    def begin(self, host: DecoderHost) -> None:
        """A run begins: the frames are the servo's (the loop persists across runs)."""
        spec = host.servo.spec
        self.S_f = np.array(spec.S_f, dtype=float)
        self.S_tau = np.array(spec.S_tau, dtype=float)
        self.rules = (None, None)
        self.normal = None
        self.sliding = False
        self._candidate = None
        self._avg.clear()
        self._slow = int(host.servo.slow_updates)
        self._t_update = float(host.t_s)

    def start(self, host: DecoderHost, instr: Instruction) -> Instruction:
        """The instruction as it runs: its compiled frames, or a following frame where it
        is (its rule continues) or at the rule's target (a new rule)."""
        fol = instr.follow
        if fol is None:
            self.rules = (None, None)
            self.S_f = np.array(instr.spec.S_f, dtype=float)
            self.S_tau = np.array(instr.spec.S_tau, dtype=float)
            return instr
        rules = (fol.force, fol.torque)
        frames = []
        for rule, before, S, S0 in zip(rules, self.rules, (self.S_f, self.S_tau),
                                       (instr.spec.S_f, instr.spec.S_tau), strict=True):
            if rule is None:
                frames.append(np.array(S0, dtype=float))
            elif rule != before:
                frames.append(self._target(host, rule.rule, S, None, host.F_s[:3],
                                           host.servo.xdot[:3], first=True))
            else:
                frames.append(S)
        self.S_f, self.S_tau = frames
        self.rules = rules
        self._designed = (self.S_f, self.S_tau)  # the instruction's gains are for them
        self._avg.clear()
        self._t_update = float(host.t_s)
        return reexpress(instr, self.S_f, self.S_tau)

    def redesign_due(self) -> bool:
        """The frames have turned ``redesign_rad`` or more since the gains were designed
        for them: design again (then ``designed``)."""
        lim = self.settings.redesign_rad
        return any(float(np.linalg.norm(matrix_to_rotvec(S.T @ D))) >= lim
                   for S, D in zip((self.S_f, self.S_tau), self._designed, strict=True))

    def designed(self) -> None:
        """The gains are now designed for the frames running."""
        self._designed = (self.S_f, self.S_tau)

    # --- each tick ----------------------------------------------------------------------

    def due(self, host: DecoderHost) -> bool:
        """Sample this tick (for the normal and the travel); True at a slow-level update
        (the frames are then to be turned: ``update``)."""
        avg = self._avg
        avg.F += host.F_s[:3]
        avg.v += host.servo.xdot[:3]
        avg.n += 1
        slow = int(host.servo.slow_updates)
        if slow == self._slow:
            return False
        self._slow = slow
        return True

    def update(self, host: DecoderHost, instr: Instruction) -> Instruction | None:
        """Turn the following frames toward their targets (bounded rate) from the means
        since the last update; the compiled ``instr`` re-expressed in them, or None when
        nothing turned."""
        avg = self._avg
        if avg.n == 0:  # pragma: no cover - due() samples first
            return None
        F, v = avg.F / avg.n, avg.v / avg.n
        t = float(host.t_s)
        dt = self._dt = max(t - self._t_update, float(host.servo_period_s))
        self._t_update = t
        avg.clear()
        frames = []
        for rule, S in zip(self.rules, (self.S_f, self.S_tau), strict=True):
            if rule is None:
                frames.append(S)
            else:
                frames.append(self._target(host, rule.rule, S, rule.max_rate_rad_s * dt, F,
                                           v, first=False))
        if all(np.array_equal(a, b) for a, b in zip(frames, (self.S_f, self.S_tau),
                                                     strict=True)):
            return None
        self.S_f, self.S_tau = frames
        return reexpress(instr, self.S_f, self.S_tau)

    def _alpha(self, host: DecoderHost) -> float:
        """The estimate's smoothing per update: 1 − exp(−Δt/τ), Δt the time since the
        last update."""
        tau = self.settings.normal_smoothing_s
        return 1.0 if tau <= 0.0 else 1.0 - math.exp(-self._dt / tau)

    def _target(self, host: DecoderHost, rule: FrameRule, S: np.ndarray,
                max_angle_rad: float | None, F: np.ndarray, v: np.ndarray, *,
                first: bool) -> np.ndarray:
        """The frame S turned toward the rule's target, by at most ``max_angle_rad``
        (None: all the way). ``first``: a new rule (a sticking contact then gives its raw
        direction, the best there is)."""
        if rule is FrameRule.TOOL:
            target = np.asarray(host.servo.R, dtype=float).T
            G = target.T @ S  # S Gᵀ = target
            return turned(S, bounded(G, max_angle_rad))
        if rule is FrameRule.NORMAL:
            # an estimate made while sticking carries the friction's lean: no reference
            n, sliding = measure_normal(F, v, None if first or not self.sliding
                                        else self.normal, self.settings)
            # the first sliding estimate (without a reference) counts once the next
            # update's agrees with it within max_lean: starting to slide, the contact
            # still settles along the normal, which one sample cannot tell from sliding
            # (a stick-slip contact slides every other update: the candidate waits for
            # the next sliding one, a few updates at most)
            confirmed = sliding and (self.sliding or (
                self._candidate is not None
                and float(n @ self._candidate) >= math.cos(self.settings.max_lean_rad)))
            if sliding and not self.sliding:
                self._candidate, self._candidate_age = n, 0
            elif self._candidate is not None:
                self._candidate_age += 1
                if self._candidate_age > CANDIDATE_UPDATES:
                    self._candidate = None
            if n is not None and (first or self.normal is None):
                # unconfirmed, the raw reading (sticking, the best there is)
                self.normal = n if confirmed or not sliding else -F / float(np.linalg.norm(F))
                self.sliding = confirmed
            elif n is not None and confirmed and self.normal is not None:
                # the first sliding estimate replaces a sticking one (the frame's rate
                # bound still turns it gradually)
                self.normal = (smoothed(self.normal, n, self._alpha(host)) if self.sliding
                               else n)
                self.sliding = True
            if self.normal is None:
                return S
            return turned(S, bounded(least_rotation(S[2], self.normal), max_angle_rad))
        x_t = motion_axis(v, S[2], self.settings)
        if x_t is None:
            return S
        z = S[2]
        phi = math.atan2(float(np.cross(S[0], x_t) @ z), float(S[0] @ x_t))
        if max_angle_rad is not None:
            phi = max(-max_angle_rad, min(max_angle_rad, phi))
        return turned(S, rotation_exp(z * phi))

