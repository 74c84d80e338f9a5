"""The two-level operational-space servo (the paper's Figure 1).

Slow level (``update_dynamics``, the dynamics rate): the model's coefficients
J, Λ, B, C, g and the pose at q_slow, and from them everything the fast level
needs for the current task, folded into one n × (6+6+n+6+P+n+1) matrix ``W`` for an
n-joint arm, P = n(n−1)/2 (the PUMA: 6×46).

Fast level (``tick``, the servo rate): one product Γ = W z with

    z = [ a_d + k_v∘v_d | e | q̇ | F_cmd | [q̇q̇] | [q̇²] | 1 ]          (6+6+n+6+P+n+1)
    W = [ JᵀΛΩ | −JᵀΛΩ K_p | −(JᵀΛΩ K_v J + JᵀΩ̃ D J) | JᵀΩ̃ | B | C | g ]

which is eq. 18, Γ = Jᵀ[Λ Ω F*_m + Ω̃ F*_a] + b̃ + g, with
F*_m = a_d − K_p e − K_v (ẋ − v_d) (eq. 7, position and orientation),
F*_a = Ω̃(F_d + k_f (F_d − F_s) + k_i ∫(F_d − F_s)) − D ẋ (eq. 22/23) or, in the
impact phase, F*_a = Ω̃ F_d − D ẋ with F_d the decoder's holding force (0: eq. 24's
pure damping; see docs/decoder.md), and b̃ = B[q̇q̇] + C[q̇²] (eq. 10). D is the
damping on the force axes: k_v Ω̃ Λ Ω̃ ("projected", eq. 22's −m_z k_v ż) or the
literal vector form k_v Λ ("full"; eq. 18's Ω̃ then projects Ω̃ Λ ẋ).

Redundancy (n > 6, Khatib 1987): z gains a block q − q_slow (n) before the 1, and

    Γ += N̄ᵀ Γ₀,  N̄ᵀ = I − Jᵀ J̄ᵀ,  J̄ = A⁻¹ Jᵀ Λ,  Γ₀ = A (−k_p,0 (q − q_p) − k_v,0 q̇)

with N̄ᵀ A = A − JᵀΛJ (symmetric): W's q̇ block gains −k_v,0 (A − JᵀΛJ), the new block
−k_p,0 (A − JᵀΛJ), the constant column −k_p,0 (A − JᵀΛJ)(q_slow − q_p), where q_p is the
posture with q_slow − q_p clipped to ±``POSTURE_STEP_RAD`` per joint. J A⁻¹ N̄ᵀ
= 0: the posture produces no acceleration of the operational point, so it cannot
disturb the task's motion or forces. The posture is ``set_posture`` (None: the arm's
home).

Between slow updates the operational position is estimated from the latest
Jacobian: x ≈ x_slow + J_v (q − q_slow), and the rotation error
log(R R_dᵀ) ≈ log(R_slow R_dᵀ) + J_ω (q − q_slow).

The fast level allocates nothing and calls no pinocchio.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from runtime.gains import ResolvedGains
from runtime.instructions import AxisMode, Phase, Spec, weighted_projector
from runtime.laws import AxisCommand
from runtime.laws.pi_fc import FRICTION_FRACTION, FRICTION_SPEED_RAD_S, FRICTION_TORQUE_BAND
from runtime.model import Coefficients, RobotModel, StagedUpdate
from runtime.rules import MOTION_INTEGRAL_LIMIT_M_S2, MOTION_INTEGRAL_LIMIT_RAD_S2
from runtime.trajectory import rotation_exp, rotation_log

Damping = Literal["projected", "full"]


def _velocity_index(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) of [q̇q̇] (i < j, lexicographic, eq. 11) then of [q̇²] (i = j)."""
    vi = [i for i in range(n) for _ in range(i + 1, n)] + list(range(n))
    vj = [j for i in range(n) for j in range(i + 1, n)] + list(range(n))
    return np.array(vi, dtype=np.intp), np.array(vj, dtype=np.intp)


# The ufuncs of the fast level, bound once (no module attribute look-ups per tick).
_add, _subtract, _multiply, _dot = np.add, np.subtract, np.multiply, np.dot
_abs, _greater, _maximum, _minimum = np.abs, np.greater, np.maximum, np.minimum


TASK_DIM = 6
"""Operational coordinates: an arm with more joints is redundant (a null space)."""
POSTURE_OMEGA_RAD_S = 10.0
"""Null-space posture PD: Γ₀ = A(−ω² (q − q_posture) − 2ζω q̇), ω = 10 rad/s, ζ = 1
(slow next to the task's loops; critically damped)."""
POSTURE_ZETA = 1.0
POSTURE_STEP_RAD = 0.05
"""The posture PD's error is clipped to this per joint, at the slow level: a far posture
is approached at about POSTURE_STEP_RAD·ω/(2ζ) = 0.25 rad/s, so the null-space motion
stays slow next to the dynamics rate (N̄ᵀ is exact at q_slow only)."""


def column_blocks(n: int) -> tuple[int, int, int, int, int, int, int, int, int]:
    """Starts of W's and z's column blocks for n joints, and the width:
    (a_d, e, q̇, F_cmd, [q̇q̇], [q̇²], q − q_slow, 1, width); the q − q_slow block is
    empty unless n > 6. The PUMA: 0, 6, 12, 18, 24, 39, 45, 45, 46."""
    AD, E, QD = 0, 6, 12
    FA = QD + n
    B = FA + 6
    C = B + n * (n - 1) // 2
    DQ = C + n
    ONE = DQ + (n if n > TASK_DIM else 0)
    return AD, E, QD, FA, B, C, DQ, ONE, ONE + 1


@dataclass(frozen=True)
class ServoSettings:
    """Options of the servo law.

    damping: "projected" (default, the meaning of eq. 22) or "full" (the literal
    −K_v Λ ẋ of eq. 23/24). integral_limit_N / _Nm: anti-windup clamp on the integral
    term per TASK axis (force frame N, torque frame N·m: a rotated frame does not
    widen it); the integral also stops while the torque
    saturates and is reset at every phase change.
    """

    damping: Damping = "projected"
    integral_limit_N: float = 30.0
    integral_limit_Nm: float = 1.0
    motion_integral_limit_m_s2: float = MOTION_INTEGRAL_LIMIT_M_S2
    """The floor of the clamp on the motion integral k_i,pos ∫e (``runtime.rules``: the law
    along one axis, ``motion_integral_step``, is the advisor's too); the clamp itself is
    ``Servo.motion_integral_limit``: at least the joints' friction at the tool."""
    motion_integral_limit_rad_s2: float = MOTION_INTEGRAL_LIMIT_RAD_S2
    """The floor of the clamp on the orientation axes' motion integral (rad/s²)."""
    motion_integral_friction_margin: float = 1.0
    """κ of the motion integral's clamp (``Servo.motion_integral_limit``): the clamp is κ
    times the joints' friction the feed-forward leaves, seen at the tool."""
    friction_fraction: float = FRICTION_FRACTION
    """The Coulomb feed-forward (the force law ``pi_fc``'s, ``runtime.laws.pi_fc``): the
    fraction of the model's Coulomb friction fed forward at the joints, in [0, 1). Below
    1, the compensation alone can never break the joints' stiction (no limit cycle of its
    own)."""
    friction_speed_rad_s: float = FRICTION_SPEED_RAD_S
    """The Coulomb feed-forward: the joint speed at which a joint's compensation follows
    its velocity's sign in full."""
    friction_torque_band: float = FRICTION_TORQUE_BAND
    """The Coulomb feed-forward: at rest, it reaches c F_c when the law's own torque at the
    joint reaches this fraction of F_c (linear below: no switch at zero)."""
    null_space_projection: bool = True
    """Redundant arms: project the posture torque through N̄ᵀ (Khatib 1987). False adds
    it unprojected (for the test that shows why not)."""


class Setpoint:
    """The motion set-point, base frame: x_d (3,) m, R_d (3, 3), v_d (6,) m/s and
    rad/s, a_d (6,) m/s² and rad/s². Mutated in place by the decoder each tick."""

    __slots__ = ("R_d", "a_d", "v_d", "x_d")

    def __init__(self, x_d: np.ndarray | None = None, R_d: np.ndarray | None = None) -> None:
        self.x_d = np.zeros(3) if x_d is None else np.array(x_d, dtype=float)
        self.R_d = np.eye(3) if R_d is None else np.array(R_d, dtype=float)
        self.v_d = np.zeros(6)
        self.a_d = np.zeros(6)

    def hold(self, x: np.ndarray, R: np.ndarray) -> None:
        """Set-point at rest at pose (x, R)."""
        self.x_d[:] = x
        self.R_d[:] = R
        self.v_d[:] = 0.0
        self.a_d[:] = 0.0


class Servo:
    """The servo: ``update_dynamics`` (slow), ``set_task`` (boundaries), ``tick`` (fast).

    ``model`` is a ``runtime.model.RobotModel``; its ``update(q, out)`` fills the
    servo's ``Coefficients`` (J, Λ, g, B, C, x, R, σ_min) at the slow rate.
    """

    def __init__(
        self,
        model: RobotModel,
        torque_limits_Nm: np.ndarray,
        settings: ServoSettings | None = None,
        *,
        servo_period_s: float = 1e-3,
        coefficients: Coefficients | None = None,
    ) -> None:
        self.model = model
        self.settings = settings or ServoSettings()
        self.period_s = float(servo_period_s)
        self.torque_limits_Nm = np.array(torque_limits_Nm, dtype=float)
        self.n = n = int(model.nv)
        if self.torque_limits_Nm.shape != (n,):
            raise ValueError(f"{n} torque limits needed, got {self.torque_limits_Nm.shape}")
        self.coef = Coefficients(n) if coefficients is None else coefficients
        self._no_flags = bytes(n)  # n False flags, as bytes
        _AD, _E, _QD, _FA, _B, _C, _DQ, _ONE, _NZ = column_blocks(n)
        self.redundant = n > TASK_DIM
        self._vel_index_i, self._vel_index_j = _velocity_index(n)
        self.q_slow = np.zeros(n)
        self.x_slow = np.zeros(3)
        self.R_slow = np.eye(3)
        self._R_slow_rows: list[list[float]] = self.R_slow.tolist()
        self.have_dynamics = False
        self.slow_updates = 0
        """Slow-level updates so far: a following frame is updated at each
        (``runtime.decoder.frames``, at the dynamics rate)."""
        # The task (set_task).
        self.spec = Spec.position_everywhere()
        self.spec_mi = self.spec  # the spec the motion integral was accumulated under
        self.phase = Phase.FREE
        self.gains: ResolvedGains | None = None
        self.F_d = np.zeros(6)
        self._Fd_term = np.zeros(6)  # (1 + k_f) Ω̃ F_d (pre-filtered if the law filters)
        self._Fd_f = np.zeros(6)  # the pre-filtered Ω̃ F_d (= F_d without a pre-filter)
        self._kf1 = 1.0
        self._alpha = 0.0
        self._Kf = np.zeros((6, 6))  # the force gain, base frame: R6ᵀ diag(k_f | k_f,free) R6
        self._kf = 0.0  # k_f of the current phase (0 in IMPACT)
        self._Omt_ki_T = np.zeros((6, 6))  # k_i T diag(S_f, S_τ) Ω̃: the error, task frame
        self._task_T = np.eye(6)  # diag(S_f, S_τ)ᵀ: task → base
        self._kv6 = np.zeros(6)
        self._Sd = np.eye(6)  # R6ᵀ diag(√(k_v,free / k_v)) R6 on free axes, 1 elsewhere
        self._kp6 = np.zeros(6)
        self._neg_kp6 = np.zeros(6)
        self._has_force_axes = False
        # Scratch of _rebuild: two 6×6, four n×6, one n×n.
        self._s66 = (np.zeros((6, 6)), np.zeros((6, 6)))
        self._tn6 = tuple(np.zeros((n, 6)) for _ in range(4))
        self._tnn = np.zeros((n, n))
        self._integrate = False
        # Fast-level state, preallocated.
        self.W = np.zeros((n, _NZ))
        W = self.W
        self._W_blocks = (  # views of W's column blocks (made once)
            W[:, _AD:_E], W[:, _E:_QD], W[:, _QD:_FA], W[:, _FA:_B], W[:, _B:_C],
            W[:, _C:_DQ], W[:, _ONE],
        )
        self._W_dq = W[:, _DQ:_ONE]
        self.z = np.zeros(_NZ)
        self.z[_ONE] = 1.0
        # Jᵀ[ΛΩF*_m + Ω̃F*_a], what the Coulomb feed-forward reads
        self._W_task, self._z_task = W[:, :_B], self.z[:_B]
        self._z_ad = self.z[_AD:_E]
        self._z_epos = self.z[_E : _E + 3]
        self._z_e = self.z[_E : _E + 6]
        self._z_qd = self.z[_QD:_FA]
        self._z_fa = self.z[_FA:_B]
        self._z_vel = self.z[_B:_DQ]
        self._vel_i = np.zeros(self._vel_index_i.size)
        self._vel_j = np.zeros(self._vel_index_j.size)
        # q − q_slow: z's own block on a redundant arm (the posture term reads it)
        self._dq = self.z[_DQ:_ONE] if self.redundant else np.zeros(n)
        self.q_posture = np.array(model.q_home_rad, dtype=float)
        """The null-space posture (n,) rad (``set_posture``; the arm's home by default)."""
        w = POSTURE_OMEGA_RAD_S
        self.kp_posture, self.kv_posture = w * w, 2.0 * POSTURE_ZETA * w
        self._An = np.zeros((n, n))
        self._dq_post = np.zeros(n)
        self._dx = np.zeros(6)
        self._dx_pos, self._dx_ang = self._dx[:3], self._dx[3:]
        self._M = np.zeros((3, 3))
        self._ferr = np.zeros(6)
        self.integral_N = np.zeros(6)
        """∫k_i(F_d − F_s) on the force axes, task frame (N, then N·m)."""
        st = self.settings
        self._int_hi = np.array([st.integral_limit_N] * 3 + [st.integral_limit_Nm] * 3)
        self.motion_integral = np.zeros(6)
        """k_i ∫e on the position-controlled axes (m/s², rad/s²; base frame; the slow-rate
        extension, docs/servo.md): reset at every instruction (``reset_motion_integral``)."""
        self._ki_m6 = np.zeros(6)  # T · (k_i,pos, k_i,ori)
        self._mi_floor = np.array([st.motion_integral_limit_m_s2] * 3
                                  + [st.motion_integral_limit_rad_s2] * 3)
        self._mi_hi = self._mi_floor.copy()
        self._mi_lo = -self._mi_hi
        self._fc_own_Nm = np.zeros(n)  # the arm's own joint Coulomb friction (N·m)
        self._fc_left_Nm = np.zeros(n)  # what of it the feed-forward leaves
        self._abs_JAinv_T = np.zeros((n, 6))  # |A⁻¹ Jᵀ| at the slow pose
        self._mi_on = False
        self._tmp6m = np.zeros(6)
        self._int_lo = -self._int_hi
        self._tmp6 = np.zeros(6)
        self._tmp_n = np.zeros(n)
        # The Coulomb feed-forward (a force law's, ForceLaw.feeds_friction_forward): the
        # model's joint Coulomb friction.
        coulomb = np.zeros(n)
        fr = np.asarray(model.model.friction, dtype=float)
        coulomb[: min(n, fr.size)] = fr.reshape(-1)[:n]
        self._fc_law_Nm = st.friction_fraction * coulomb  # c F_c per joint (N·m)
        band = st.friction_torque_band * coulomb
        self._inv_fc_law = np.divide(1.0, band, out=np.zeros(n), where=band > 0)
        # A settling move's (``set_settling``): the arm's own Coulomb friction, its
        # description's (what the plant applies to a URDF arm), else the model file's.
        own = np.asarray(model.description.coulomb_Nm, dtype=float)
        self._fc_move_Nm = np.zeros(n)
        self._inv_fc_move = np.zeros(n)
        self.set_joint_friction(own if own.shape == (n,) else coulomb)
        self._fc_Nm, self._inv_fc = self._fc_law_Nm, self._inv_fc_law
        self._inv_vs = 1.0 / st.friction_speed_rad_s
        self._settling = False
        self.settling_key: object = None
        """The decoder's record of the settling move the position axes hold
        (``set_settling``; None: none): kept here, so the next decoder on this servo (the
        REPL's next statement) goes on settling it as a script's next line does."""
        self._compensate = False
        self._tau_task = np.zeros(n)
        self._fc_s = np.zeros(n)
        self._sat = np.zeros(n, dtype=bool)
        self.x = np.zeros(3)
        self.xdot = np.zeros(6)
        self.rot_err = np.zeros(3)
        self.tau = np.zeros(n)
        self.saturated = False
        self.compensator: AxisCommand | None = None
        """A command along one force axis that replaces eq. 22/23's there (the force law
        ``compensator``'s ``ForceCompensator``), installed by the law's takeover before
        ``set_task``; None = eq. 22/23."""
        self._tick_no = 0
        self._R_tick = -1
        self._R_est = np.eye(3)
        self._staged: StagedUpdate | None = None  # begin_dynamics'
        self._next_stage: int | None = None  # its next stage (n_stages: the install)

    # --- slow level -------------------------------------------------------------

    def update_dynamics(self, q: np.ndarray) -> None:
        """Slow level: the model's coefficients at q, then the fast level's matrices.
        (A spread slow level in progress, ``begin_dynamics``, is abandoned: it is older.)"""
        c = self.coef
        self._next_stage = None
        self.model.update(q, c)
        self._install_slow(q)

    def begin_dynamics(self, q: np.ndarray) -> None:
        """The slow level at q spread over calls of ``step_dynamics``: each runs one stage
        of ``RobotModel.update`` into coefficients of its own, the last one installs
        them as ``update_dynamics`` would. No single call carries it all."""
        if self._staged is None:
            self._staged = StagedUpdate(self.model, Coefficients(self.n))
        self._staged.q[:] = q
        self._next_stage = 0

    @property
    def dynamics_stages(self) -> int:
        """How many ``step_dynamics`` calls a ``begin_dynamics`` takes: the model's
        stages, then the install."""
        return self.model.n_update_stages + 1

    def step_dynamics(self) -> bool:
        """The next stage of the slow level begun by ``begin_dynamics``; True when this
        call installed it (the fast level then runs on the coefficients at its q). A
        no-op returning False when none is in progress."""
        i, st = self._next_stage, self._staged
        if i is None or st is None:
            return False
        if i < st.n_stages:
            st.run(i)
            self._next_stage = i + 1
            return False
        self._next_stage = None
        self.coef.copy_from(st.out)
        self._install_slow(st.q)
        return True

    def _install_slow(self, q: np.ndarray) -> None:
        """The fast level takes the coefficients in ``coef``, computed at q."""
        c = self.coef
        self.q_slow[:] = q
        self.x_slow[:] = c.x
        self.R_slow[:] = c.R
        self._R_slow_rows = self.R_slow.tolist()
        self._dx[:] = 0.0  # the estimate restarts from the new slow pose
        self._tick_no += 1
        self.slow_updates += 1
        self.have_dynamics = True
        np.abs(np.linalg.solve(c.A, c.J_T), out=self._abs_JAinv_T)
        self._size_motion_integral()
        self._rebuild()

    def _size_motion_integral(self) -> None:
        """The motion integral's clamp (``motion_integral_limit``) at the slow pose: per
        task axis, κ Σ_j |(J A⁻¹)_ij| F_j, the acceleration the joints' Coulomb friction
        that the feed-forward leaves (F = F_c − c F_c while it feeds forward, else F_c)
        can give the tool with its signs at their worst, κ =
        ``ServoSettings.motion_integral_friction_margin``; at least the settings' floor.
        A clamp fixed in m/s² and rad/s² is a force through Λ: on a light wrist (the
        Unitree Z1's last joint: 1 N·m against 2e-4 kg m² about the tool axis) 20 rad/s²
        made 0.004 N·m, and the move stopped where friction held it. Sized by the
        friction, the integral can take out what the feed-forward leaves, and not much
        more (a larger clamp lets it wind up further while a joint sticks, and overshoot)."""
        if not self.have_dynamics:
            return
        left = self._fc_left_Nm
        np.subtract(self._fc_own_Nm, self._fc_Nm if self._compensate else 0.0, out=left)
        np.maximum(left, 0.0, out=left)
        if not left.any():
            self._mi_hi[:] = self._mi_floor
        else:
            np.dot(left, self._abs_JAinv_T, out=self._mi_hi)
            self._mi_hi *= self.settings.motion_integral_friction_margin
            np.maximum(self._mi_hi, self._mi_floor, out=self._mi_hi)
        np.negative(self._mi_hi, out=self._mi_lo)

    @property
    def motion_integral_limit(self) -> np.ndarray:
        """The clamp on the motion integral (6,), m/s² then rad/s², base frame axes: the
        joints' Coulomb friction seen at the tool as an acceleration, at least
        ``ServoSettings.motion_integral_limit_*`` (``_size_motion_integral``). Do not
        modify."""
        return self._mi_hi

    def _rebuild(self) -> None:
        """W from the latest coefficients and the current task (slow rate, boundaries)."""
        if not self.have_dynamics or self.gains is None:
            return
        c = self.coef
        J, JT, Lam = c.J, c.J_T, c.Lambda
        Om, Omt = self.spec.Omega, self.spec.Omega_tilde
        s1, s2 = self._s66
        t1, t2, M1, M2 = self._tn6
        np.dot(Lam, Om, out=s1)
        np.dot(JT, s1, out=M1)  # JᵀΛΩ: eq. 18, motion part
        np.dot(JT, Omt, out=M2)  # JᵀΩ̃: eq. 18, force part (F*_a is a force: no Λ)
        np.multiply(M1, self._kv6, out=t1)  # JᵀΛΩ K_v
        if self._has_force_axes:
            g = self.gains
            kv_a = g.kv_impact if self.phase is Phase.IMPACT else g.kv_force
            # D: eq. 22's −m_z k_v ż, m_z = uᵀΛu ("projected"), or eq. 23/24's −K_v Λ ẋ.
            if self.settings.damping == "projected":
                # Free axes take their own k_v,free (S Ω̃ΛΩ̃ S, S = diag(√(k_v,free/k_v)) on
                # them): the force axes' damping is then not capped by a free axis' factor.
                Sd = self._Sd
                np.dot(Sd, Omt, out=s2)
                np.dot(s2, Lam, out=s1)
                np.dot(s1, Omt, out=s2)
                np.dot(s2, Sd, out=s1)
                np.dot(M2, s1, out=t2)
            else:
                np.dot(M2, Lam, out=t2)
            t2 *= kv_a  # JᵀΩ̃ D
            t1 += t2
        tnn = self._tnn
        np.dot(t1, J, out=tnn)
        W_ad, W_e, W_qd, W_fa, W_b, W_c, W_one = self._W_blocks
        np.negative(tnn, out=W_qd)  # −(JᵀΛΩ K_v J + JᵀΩ̃ D J)
        W_ad[:] = M1
        np.multiply(M1, self._neg_kp6, out=W_e)  # −JᵀΛΩ K_p
        W_fa[:] = M2  # in IMPACT z carries only the held force (0: eq. 24, damping only)
        W_b[:] = c.B
        W_c[:] = c.C
        W_one[:] = c.g
        if self.redundant:
            self._add_posture(W_qd, W_one)

    def _add_posture(self, W_qd: np.ndarray, W_one: np.ndarray) -> None:
        """N̄ᵀ Γ₀ folded into W: N̄ᵀ A = A − JᵀΛJ (or A unprojected)."""
        c = self.coef
        An = self._An
        if self.settings.null_space_projection:
            t1 = self._tn6[0]
            np.dot(c.J_T, c.Lambda, out=t1)
            np.dot(t1, c.J, out=An)
            np.subtract(c.A, An, out=An)
        else:
            An[:] = c.A
        W_qd -= self.kv_posture * An
        np.multiply(An, -self.kp_posture, out=self._W_dq)
        d = self._dq_post
        np.subtract(self.q_slow, self.q_posture, out=d)
        np.clip(d, -POSTURE_STEP_RAD, POSTURE_STEP_RAD, out=d)
        W_one += self._W_dq @ d

    def set_posture(self, q_rad: np.ndarray | tuple[float, ...] | None) -> None:
        """The null-space posture (n angles, rad; None: the arm's home). A no-op on a
        non-redundant arm; W is rebuilt when it changes."""
        q = np.array(self.model.q_home_rad if q_rad is None else q_rad, dtype=float)
        if q.shape != (self.n,) or not np.all(np.isfinite(q)):
            raise ValueError(f"a posture needs {self.n} finite joint angles, got {q!r}")
        if not self.redundant or np.array_equal(q, self.q_posture):
            return
        self.q_posture[:] = q
        self._rebuild()

    # --- task boundaries ----------------------------------------------------------

    def set_task(self, spec: Spec, phase: Phase, F_d: np.ndarray, gains: ResolvedGains) -> None:
        """A new specification, phase, desired force (6,) base frame, and gains.

        Cheap when only F_d changes (a force ramp may call it every tick): W does not
        depend on F_d, so it is rebuilt only when the spec, phase or gains change."""
        new_phase = phase is not self.phase or spec != self.spec
        same_W = not new_phase and gains == self.gains
        self.spec, self.phase, self.gains = spec, phase, gains
        law = gains.law  # what the force law adds to eq. 22/23 (runtime.laws)
        Omt = spec.Omega_tilde
        # FREE: force axes regulated to zero force.
        self.F_d[:] = 0.0 if phase is Phase.FREE else Omt @ np.asarray(F_d, dtype=float)
        # IMPACT: no force feedback, F*_a = Ω̃ F_d − D ẋ, F_d the decoder's holding force
        # along the approach (0 = the paper's pure damping, eq. 24).
        self._kf = 0.0 if phase is Phase.IMPACT else gains.kf
        # The law's pre-filter on the desired force (restarted at F_d on a new phase or
        # spec, so the decoder's takeover stays continuous).
        self._kf1 = 1.0 + self._kf
        tau_p = law.prefilter_s(gains, phase)
        self._alpha = 1.0 - math.exp(-self.period_s / tau_p) if tau_p > 0.0 else 0.0
        if new_phase or self._alpha == 0.0:
            self._Fd_f[:] = self.F_d
        self._Fd_term[:] = self._kf1 * self._Fd_f
        R6 = spec.task_rotation
        # Force axes close the loop with k_f (designed on the normal contact); free axes
        # with k_f,free (designed on what a free axis touches: the tangential stick spring
        # and the table's friction, see runtime.gains) and no integral.
        is_force, is_free = spec.mask(AxisMode.FORCE), spec.mask(AxisMode.FREE)
        kf6 = self._kf * is_force + (0.0 if phase is Phase.IMPACT else gains.kf_free) * is_free
        self._Kf[:] = weighted_projector(R6, kf6)
        self._Omt_ki_T[:] = (gains.ki_force * self.period_s) * (is_force[:, None] * R6)
        self._task_T[:] = R6.T
        self._integrate = phase is Phase.FORCE and gains.ki_force > 0.0
        # The Coulomb feed-forward: the force law's, or a settling move's (free space only:
        # the force axes of a hybrid task keep their law).
        move_fc = self._settling and not spec.has_force_axes
        self._compensate = law.feeds_friction_forward(phase) or move_fc
        if move_fc:
            self._fc_Nm, self._inv_fc = self._fc_move_Nm, self._inv_fc_move
        else:
            self._fc_Nm, self._inv_fc = self._fc_law_Nm, self._inv_fc_law
        self._kp6[:3], self._kp6[3:] = gains.kp_pos, gains.kp_ori
        np.negative(self._kp6, out=self._neg_kp6)
        self._has_force_axes = spec.has_force_axes
        self._kv6[:3], self._kv6[3:] = gains.kv_pos, gains.kv_ori
        self._ki_m6[:3] = gains.ki_pos * self.period_s
        self._ki_m6[3:] = gains.ki_ori * self.period_s
        self._mi_on = gains.ki_pos > 0.0 or gains.ki_ori > 0.0
        if self._mi_on:
            self._size_motion_integral()
        if not self._mi_on or spec != self.spec_mi:
            self.motion_integral[:] = 0.0
        self.spec_mi = spec
        kv_a = gains.kv_impact if phase is Phase.IMPACT else gains.kv_force
        kv_free = kv_a if gains.kv_free is None else min(gains.kv_free, kv_a)
        ratio = math.sqrt(kv_free / kv_a) if kv_a > 0.0 else 1.0
        sd6 = np.where(is_free > 0.0, ratio, 1.0)
        self._Sd[:] = weighted_projector(R6, sd6)
        if new_phase or not self._integrate:
            self.integral_N[:] = 0.0  # anti-windup: no integral carried across phases
        # An axis command (installed by the law's takeover) runs while the law keeps it.
        comp = self.compensator
        if comp is not None:
            if not law.keeps_axis_command(phase):
                self.compensator = None
            else:
                comp.set_desired(float(comp.u @ self.F_d))
        if not same_W:
            self._rebuild()

    def set_frames(self, spec: Spec, F_d: np.ndarray, gains: ResolvedGains) -> None:
        """The running task with its force and torque frames turned (a frame that follows
        the task, at the dynamics rate): ``spec`` has the running spec's modes and the new
        S_f, S_τ; ``F_d`` (6,) is the desired force re-expressed in them by the decoder
        (base frame); ``gains`` the gains for them (the decoder redesigns them as the
        frame turns: the sampled damper's bound depends on the force axes' direction).

        ``set_task`` with the new spec, but nothing restarts: what belongs to the task axes
        stays with them as they turn. The force integral is kept in task coordinates as it
        is (an error integrated along the normal stays along the normal); the desired
        force's pre-filter and the motion integral (base frame) are turned with the
        frames; an axis command (the compensator) is turned onto its axis' new
        direction."""
        if spec.modes != self.spec.modes:
            raise ValueError("set_frames turns the frames of the running task; its modes "
                             "change with set_task")
        turn = spec.task_rotation.T @ self.spec.task_rotation  # old task axes → new, base
        integral = self.integral_N.copy()
        prefiltered = turn @ self._Fd_f
        motion_integral = turn @ self.motion_integral
        comp = self.compensator
        if comp is not None:
            comp.align(turn @ comp.u)
        self.set_task(spec, self.phase, F_d, gains)
        if self._integrate:
            self.integral_N[:] = integral
        if self._mi_on:
            self.motion_integral[:] = motion_integral
        if self._alpha != 0.0:
            self._Fd_f[:] = prefiltered
            self._Fd_term[:] = self._kf1 * self._Fd_f

    def reset_motion_integral(self) -> None:
        """Zero the motion integral (the decoder calls it at every instruction but a hold
        that goes on settling a move: ``set_settling``)."""
        self.motion_integral[:] = 0.0

    def set_joint_friction(self, coulomb_Nm: np.ndarray) -> None:
        """The joints' Coulomb friction (n,) N·m a settling move feeds forward and the
        motion integral's clamp is sized by (``motion_integral_limit``; the arm's own by
        default; the loop passes zeros for an arm simulated without friction)."""
        st = self.settings
        F_c = np.asarray(coulomb_Nm, dtype=float)
        self._fc_own_Nm[:] = F_c
        self._fc_move_Nm[:] = st.friction_fraction * F_c
        band = st.friction_torque_band * F_c
        self._inv_fc_move[:] = 0.0
        np.divide(1.0, band, out=self._inv_fc_move, where=band > 0)
        self._size_motion_integral()

    def set_settling(self, on: bool, key: object = None) -> None:
        """A settling move (a free-space move to a target, and the holds that go on
        settling it), the decoder's call before ``set_task``: the joints' Coulomb friction
        is fed forward as ``pi_fc`` does (``_friction_feedforward``, the arm's own
        friction, ``set_joint_friction``), so the motion integral only removes what it
        leaves. ``key``: the decoder's record of the move (``settling_key``)."""
        self._settling = on
        self.settling_key = key if on else None

    def reset_force_integral(self) -> None:
        """Zero the force integral, the servo's and its axis command's (the decoder, at
        the end of a takeover ramp that unloads the contact)."""
        self.integral_N[:] = 0.0
        if self.compensator is not None:
            self.compensator.integral_N = 0.0

    # --- fast level ---------------------------------------------------------------

    def tick(self, q: np.ndarray, qd: np.ndarray, F_s: np.ndarray, sp: Setpoint) -> np.ndarray:
        """Fast level: Γ (n,) N·m for joint state (q, q̇) (n,) and sensed force F_s (6,).

        Returns the servo's own array (clipped to the torque limits); copy it to keep it.
        """
        # Hot path (every servo tick): locals instead of attribute look-ups, ufuncs and
        # array methods instead of numpy's Python-level wrappers; nothing is allocated.
        z = self.z
        J = self.coef.J
        dx = self._dx
        self._tick_no += 1
        # Operational position estimator between slow updates.
        _subtract(q, self.q_slow, out=self._dq)
        _dot(J, self._dq, out=dx)
        x = self.x
        _add(self.x_slow, self._dx_pos, out=x)
        _dot(J, qd, out=self.xdot)
        # e: position error and the rotation error log(R R_dᵀ) (base frame).
        _subtract(x, sp.x_d, out=self._z_epos)
        M = self._M
        _dot(self.R_slow, sp.R_d.T, out=M)
        ex, ey, ez = rotation_log(M)
        wx, wy, wz = self._dx_ang.tolist()
        z[9] = ex + wx
        z[10] = ey + wy
        z[11] = ez + wz
        # a_d + K_v v_d (feed-forward of eq. 7).
        z_ad = self._z_ad
        _multiply(self._kv6, sp.v_d, out=z_ad)
        z_ad += sp.a_d
        if self._mi_on:  # the motion integral: −k_i ∫e, held while saturated (anti-windup)
            mi = self.motion_integral
            if not self.saturated:
                _multiply(self._ki_m6, self._z_e, out=self._tmp6m)
                mi += self._tmp6m
                _maximum(mi, self._mi_lo, out=mi)
                _minimum(mi, self._mi_hi, out=mi)
            z_ad -= mi
        self._z_qd[:] = qd
        # F_cmd = (1 + k_f) F_d − K_f F_s + k_i ∫(F_d − F_s)  (eq. 22/23; Ω̃ is in W).
        z_fa = self._z_fa
        if self._alpha:  # the law's pre-filter: Fd_f += α (F_d − Fd_f)
            Fd_f = self._Fd_f
            _subtract(self.F_d, Fd_f, out=self._tmp6)
            self._tmp6 *= self._alpha
            Fd_f += self._tmp6
            _multiply(Fd_f, self._kf1, out=self._Fd_term)
        _dot(self._Kf, F_s, out=z_fa)
        _subtract(self._Fd_term, z_fa, out=z_fa)
        if self._integrate:
            integral = self.integral_N
            if not self.saturated:  # anti-windup: hold the integral while saturated
                _subtract(self._Fd_f, F_s, out=self._tmp6)
                _dot(self._Omt_ki_T, self._tmp6, out=self._ferr)
                integral += self._ferr
                _maximum(integral, self._int_lo, out=integral)
                _minimum(integral, self._int_hi, out=integral)
            _dot(self._task_T, integral, out=self._tmp6)
            z_fa += self._tmp6
        # An axis command replaces the force command along its axis.
        comp = self.compensator
        if comp is not None:
            cu = comp.u
            f_u = comp.command(float(cu @ F_s), float(cu @ self.xdot))
            z_fa += (f_u - float(cu @ z_fa)) * cu
        # Velocity products of eq. 10: [q̇q̇] then [q̇²], q̇_i q̇_j for the index pairs.
        qd.take(self._vel_index_i, out=self._vel_i)
        qd.take(self._vel_index_j, out=self._vel_j)
        _multiply(self._vel_i, self._vel_j, out=self._z_vel)
        # eq. 18 (everything folded into W at the slow rate).
        tau = self.tau
        _dot(self.W, z, out=tau)
        if self._compensate:
            self._friction_feedforward(qd, F_s, tau)
        tmp = self._tmp_n
        _abs(tau, out=tmp)
        _greater(tmp, self.torque_limits_Nm, out=self._sat)
        # any(): comparing the n flag bytes with zeros is cheaper than a reduction
        self.saturated = saturated = self._sat.tobytes() != self._no_flags
        if saturated:
            lim6 = self.torque_limits_Nm
            _maximum(tau, np.negative(lim6, out=tmp), out=tau)
            _minimum(tau, lim6, out=tau)
        return tau

    def _friction_feedforward(self, qd: np.ndarray, F_s: np.ndarray, tau: np.ndarray) -> None:
        """The Coulomb feed-forward (``ForceLaw.feeds_friction_forward``): τ += c F_c ∘ s,
        s = clip(q̇/v_s + τ_push/(b F_c), −1, 1), with τ_push = Jᵀ[ΛΩF*_m + Ω̃(F*_a − F_s)]
        the law's own torque (no gravity, no b̃) less what holds the sensed force: a moving
        joint is helped along its velocity, a joint at rest in the direction the law pushes
        it past the contact it already holds, fully once that push reaches b F_c (b =
        friction_torque_band). With F*_a whole, a hold at rest would be pushed on by c F_c
        into the surface and creep past its set-point (Figure 6 at 200 Hz: −40 → −43.4 oz
        in 0.3 s)."""
        tt = self._tau_task
        z_fa, keep = self._z_fa, self._tmp6
        keep[:] = z_fa
        z_fa -= F_s
        _dot(self._W_task, self._z_task, out=tt)
        z_fa[:] = keep
        s = self._fc_s
        _multiply(tt, self._inv_fc, out=s)
        _multiply(qd, self._inv_vs, out=tt)
        s += tt
        _maximum(s, -1.0, out=s)
        _minimum(s, 1.0, out=s)
        s *= self._fc_Nm
        tau += s

    # --- estimates for the decoder and the trace --------------------------------

    @property
    def R(self) -> np.ndarray:
        """The orientation estimate of this tick: exp(J_ω (q − q_slow)) R_slow (computed on
        first use in a tick, then cached; do not modify)."""
        if self._R_tick != self._tick_no:
            self._R_est = rotation_exp(self._dx[3:]) @ self.R_slow
            self._R_tick = self._tick_no
        return self._R_est

    def rpy(self) -> tuple[float, float, float]:
        """Roll, pitch, yaw (rad; R = Rz(yaw) Ry(pitch) Rx(roll)) of this tick's orientation
        estimate, to first order in J_ω (q − q_slow) (cheap: for the trace)."""
        a, b, c = self._dx_ang.tolist()
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._R_slow_rows
        # R ≈ (I + [w]×) R_slow, only the five entries the angles need.
        R00 = r00 - c * r10 + b * r20
        R10 = r10 + c * r00 - a * r20
        R20 = r20 - b * r00 + a * r10
        R21 = r21 - b * r01 + a * r11
        R22 = r22 - b * r02 + a * r12
        pitch = math.asin(max(-1.0, min(1.0, -R20)))
        return math.atan2(R21, R22), pitch, math.atan2(R10, R00)

    def m_eff(self, u: np.ndarray) -> tuple[float, float]:
        """(1/(uᵀΛ⁻¹u), uᵀΛu) in kg along unit 6-vector u, from the latest Λ."""
        Lam: np.ndarray = self.coef.Lambda
        u = np.asarray(u, dtype=float)
        return float(1.0 / (u @ np.linalg.solve(Lam, u))), float(u @ Lam @ u)

    def damper_factor(self, Omega_tilde: np.ndarray, S: np.ndarray | None = None) -> float:
        """The largest eigenvalue of (UᵀΛ⁻¹U)(UᵀSΛSU) over the range U of Ω̃: the k_v·T
        multiplier of the sampled force-axis damper (k_v SΩ̃ΛΩ̃S on the true dynamics)
        along its worst direction; for one axis u it is (uᵀΛu)(uᵀΛ⁻¹u) = m_z/m_eff.
        ``S`` (6, 6), base frame: the free axes' damping scale (the servo's
        R6ᵀ diag(√(k_v,free/k_v) on free axes, 1 elsewhere) R6); None = the identity."""
        w, V = np.linalg.eigh(np.asarray(Omega_tilde, dtype=float))
        U = V[:, w > 0.5]
        if U.shape[1] == 0:
            return 0.0
        Lam: np.ndarray = self.coef.Lambda
        SLS = Lam if S is None else S @ Lam @ S
        M = (U.T @ np.linalg.solve(Lam, U)) @ (U.T @ SLS @ U)
        return float(np.max(np.linalg.eigvals(M).real))
