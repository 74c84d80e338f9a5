"""Motion set-points: the commanded pose that persists across instructions, the hold pose
an instruction starts from, the plans (straight lines, joint moves, approaches, with the
reach check before a line starts), and each tick's set-point x_d, R_d, v_d, a_d.
docs/decoder.md, "Hold pose" and "Motions"."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.decoder.frames import FollowingSetpoint
from runtime.decoder.host import DecoderHost
from runtime.decoder.settings import DecoderSettings
from runtime.instructions import (
    Approach,
    Hold,
    Instruction,
    MoveAbsolute,
    MoveJoints,
    MoveRelative,
    Spec,
    Spiral,
)
from runtime.rules import move_speed_caps
from runtime.trajectory import (
    ApproachProfile,
    CartesianTrajectory,
    JointTrajectory,
    SpiralPath,
    TrajectoryError,
    matrix_to_rotvec,
    rotvec_to_matrix,
    rpy_to_matrix,
)


def _intersection(Om_a: np.ndarray, Om_b: np.ndarray) -> np.ndarray:
    """Orthogonal projection (6×6, block-diagonal) onto the intersection of the
    subspaces two Ω project onto: for projections, (P_a + P_b) u = 2u exactly when u
    lies in both, so it is the eigenvalue-2 eigenspace of each 3×3 block's sum."""
    P = np.zeros((6, 6))
    for b in (slice(0, 3), slice(3, 6)):
        w, V = np.linalg.eigh(Om_a[b, b] + Om_b[b, b])
        U = V[:, w > 2.0 - 1e-9]
        P[b, b] = U @ U.T
    return P


@dataclass
class MotionState:
    """The running instruction's motion: where it started and its plan."""

    x0: np.ndarray
    """The hold pose it started from: x (3,) m and R (3, 3), base frame."""
    R0: np.ndarray
    cart: CartesianTrajectory | None = None
    joints: JointTrajectory | None = None
    approach: ApproachProfile | None = None
    approach_dir: np.ndarray | None = None
    """The approach's unit direction (3,) (zeros for an approach at no speed)."""
    stretched: bool = False
    """A requested duration was too short for the limits and the plan lengthened it."""
    done: bool = False
    """The trajectory is complete (a hold: after its first tick)."""
    end_k: int | None = None
    """The tick the trajectory completed on."""
    spiral: SpiralPath | None = None
    """A search's spiral (``Spiral``)."""
    follow: FollowingSetpoint | None = None
    """In a frame that follows the task, a hold, a relative move or a search: the set-point
    advanced along the turning axes (``runtime.decoder.frames``)."""


class Motion:
    """The motion side of the decoder (see the module docstring)."""

    def __init__(self, settings: DecoderSettings) -> None:
        self.settings = settings
        self.period_s = 0.0
        self.x_cmd: np.ndarray | None = None
        """The pose the position-controlled axes were last commanded to: x (3,) ..."""
        self.R_cmd: np.ndarray | None = None
        """... and R (3, 3) (None: no run has begun)."""

    def begin(self, host: DecoderHost) -> None:
        """A run begins: the commanded pose is the set-point the servo was last given (the
        Simulation persists across runs: a hold continues exactly)."""
        self.period_s = float(host.servo_period_s)
        self.x_cmd = np.array(host.setpoint.x_d, dtype=float)
        self.R_cmd = np.array(host.setpoint.R_d, dtype=float)

    def hold_pose(self, spec_before: Spec | None, spec: Spec, x_meas: np.ndarray,
                  R_meas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The HOLD pose for an instruction with ``spec`` after one with ``spec_before``:
        on the subspace that was position-controlled before and is now, the commanded
        pose; elsewhere the measured one."""
        if self.x_cmd is None or self.R_cmd is None or spec_before is None:
            return x_meas.copy(), R_meas.copy()
        P = _intersection(spec_before.Omega, spec.Omega)
        x = x_meas + P[:3, :3] @ (self.x_cmd - x_meas)
        e = matrix_to_rotvec(self.R_cmd @ R_meas.T)  # base-frame rotation meas → cmd
        R = rotvec_to_matrix(P[3:, 3:] @ e) @ R_meas
        return x, R

    def start(self, host: DecoderHost, instr: Instruction,
              spec_before: Spec | None) -> MotionState:
        """The instruction's hold pose and plan. A TrajectoryError when it cannot be
        planned (out of reach, a joint move of the wrong size for the arm)."""
        s = self.settings
        q = np.asarray(host.boundary.q)
        x, R = host.model.pose(q)
        x0, R0 = self.hold_pose(spec_before, instr.spec, np.array(x, dtype=float),
                                np.array(R, dtype=float))
        m = MotionState(x0=x0, R0=R0)
        mo = instr.motion
        cap = instr.limits.speed_m_s
        if isinstance(mo, MoveRelative | MoveAbsolute):
            if isinstance(mo, MoveRelative):
                p1 = x0 + np.asarray(mo.delta[:3])
                R1 = rotvec_to_matrix(np.asarray(mo.delta[3:])) @ R0
            else:
                p1 = np.asarray(mo.position_m, dtype=float)
                R1 = R0 if mo.orientation_rpy_rad is None else rpy_to_matrix(
                    mo.orientation_rpy_rad)
            v_max, w_max = move_speed_caps(
                mo.speed_m_s, mo.duration_s, cap, max_speed_m_s=s.max_speed_m_s,
                max_angular_speed_rad_s=s.max_angular_speed_rad_s)
            m.cart = CartesianTrajectory(
                x0, R0, p1, R1, speed_m_s=v_max, accel_m_s2=s.accel_m_s2,
                angular_speed_rad_s=w_max, angular_accel_rad_s2=s.angular_accel_rad_s2,
                duration_s=mo.duration_s,
            )
            m.stretched = m.cart.profile.stretched
            self._check_reach(host, m.cart)
        elif isinstance(mo, MoveJoints):
            q_meas = np.array(host.boundary.q, dtype=float)
            if len(mo.q_rad) != q_meas.size:
                raise TrajectoryError(
                    f"a joint move needs {q_meas.size} angles for this arm, got "
                    f"{len(mo.q_rad)}")
            m.joints = self._plan_joints(host, q_meas, np.asarray(mo.q_rad), mo.duration_s, cap)
            if mo.duration_s is not None and m.joints.duration_s > mo.duration_s + 1e-12:
                m.stretched = True
        elif isinstance(mo, Approach):
            v = np.asarray(mo.velocity_m_s, dtype=float)
            speed = float(np.linalg.norm(v))
            if cap is not None:
                speed = min(speed, cap)
            m.approach_dir = v / np.linalg.norm(v) if speed > 0.0 else np.zeros(3)
            m.approach = ApproachProfile(speed, s.accel_m_s2)
        elif isinstance(mo, Spiral):
            speed = mo.speed_m_s if cap is None else min(mo.speed_m_s, cap)
            m.spiral = SpiralPath(x0, np.asarray(mo.u), np.asarray(mo.v), mo.radius_m,
                                  mo.pitch_m, speed, accel_m_s2=s.accel_m_s2,
                                  period_s=self.period_s)
        elif not isinstance(mo, Hold):  # pragma: no cover - exhaustive over Motion
            raise TrajectoryError(f"unknown motion {mo!r}")
        if instr.follow is not None and isinstance(mo, Hold | MoveRelative | Spiral):
            m.follow = FollowingSetpoint(x0, R0, instr.spec)
        return m

    def turn(self, host: DecoderHost, m: MotionState, spec: Spec) -> None:
        """The frames turned to ``spec``'s (a frame that follows the task): a following
        set-point turns its increments and is re-anchored to the measured pose."""
        if m.follow is not None:
            servo = host.servo
            m.follow.turn(spec, np.asarray(servo.x), np.asarray(servo.R))

    def _check_reach(self, host: DecoderHost, cart: CartesianTrajectory) -> None:
        """Before a straight-line move starts: the model follows its line by inverse
        kinematics from the measured joints; a TrajectoryError if a point is out of
        reach, past a joint limit, or near a singularity (``runtime.rules.LineRule``, the
        rule `cosmos check` asks too)."""
        why = self.settings.line().refusal(host.model, np.array(host.boundary.q, dtype=float),
                                           cart.p0, cart.R0, cart.p1, cart.R1)
        if why is not None:
            raise TrajectoryError(why)

    def _plan_joints(
        self, host: DecoderHost, q0: np.ndarray, q1: np.ndarray, duration_s: float | None,
        cap_m_s: float | None,
    ) -> JointTrajectory:
        # The arm's own joint speed limits lengthen a move given 'in T' too short for them.
        limits = host.robot.velocity_limit_rad_s
        traj = JointTrajectory(q0, q1, duration_s=duration_s, joint_speed_limits_rad_s=limits)
        if cap_m_s is None or traj.duration_s <= 0.0:
            return traj
        # Lengthen the move until the tool's speed, sampled along it, is within the cap.
        peak = 0.0
        for t in np.linspace(0.0, traj.duration_s, 21)[1:-1]:
            q, qd, _, _ = traj.sample(float(t))
            peak = max(peak, float(np.linalg.norm((host.model.jacobian(q) @ qd)[:3])))
        if peak > cap_m_s:
            traj = JointTrajectory(q0, q1, duration_s=traj.duration_s * peak / cap_m_s,
                                   joint_speed_limits_rad_s=limits)
        return traj

    def sample(self, host: DecoderHost, m: MotionState, k: int) -> None:
        """The set-point of tick k of the instruction into ``host.setpoint``; marks the
        trajectory done on the tick it completes. In a following frame the plan is sampled
        into its own set-point, which advances the running one (``FollowingSetpoint``)."""
        sp = host.setpoint if m.follow is None else m.follow.plan
        t = k * self.period_s
        if m.cart is not None:
            done = m.cart.sample(t, sp.x_d, sp.R_d, sp.v_d, sp.a_d)
        elif m.joints is not None:
            if m.done:  # the set-point already is FK(q1), at rest
                return
            q, qd, qdd, done = m.joints.sample(t)
            model = host.model
            x, R = model.pose(q)
            J = model.jacobian(q)
            sp.x_d[:] = x
            sp.R_d[:] = R
            sp.v_d[:] = J @ qd
            sp.a_d[:] = J @ qdd + model.jdot_qdot(q, qd)
        elif m.approach is not None and m.approach_dir is not None:
            d, v, acc = m.approach.sample(t)
            sp.x_d[:] = m.x0 + d * m.approach_dir
            sp.R_d[:] = m.R0
            sp.v_d[:3] = v * m.approach_dir
            sp.v_d[3:] = 0.0
            sp.a_d[:3] = acc * m.approach_dir
            sp.a_d[3:] = 0.0
            done = False
        elif m.spiral is not None:
            m.spiral.sample(sp.x_d, sp.v_d, sp.a_d)
            if k == 0:
                sp.R_d[:] = m.R0
            done = m.spiral.done
            m.spiral.step()
        else:
            if k == 0:
                sp.x_d[:] = m.x0
                sp.R_d[:] = m.R0
                sp.v_d[:] = 0.0
                sp.a_d[:] = 0.0
            done = True
        if done and not m.done:
            m.done = True
            m.end_k = k
        if m.follow is not None:
            m.follow.integrate(host.setpoint)

    def finish(self, host: DecoderHost, m: MotionState) -> None:
        """The commanded pose persists: the trajectory's end, or where it stopped."""
        sp = host.setpoint
        if m.cart is not None and m.done and m.follow is None:
            self.x_cmd, self.R_cmd = m.cart.p1.copy(), m.cart.R1.copy()
        else:
            self.x_cmd = np.array(sp.x_d, dtype=float)
            self.R_cmd = np.array(sp.R_d, dtype=float)
