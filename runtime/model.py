"""The controller's model of the PUMA 560: kinematics and dynamics by Pinocchio.

The only module importing pinocchio. It is built from the same MJCF file as the plant
(``models/puma560.xml``), then:

- the two inertias MuJoCo rejects are restored to their published values (link 1:
  m = 0, I = diag(0, 0.35, 0); link 3: I = diag(0.066, 0.086, 0.0125)), unless
  ``published_inertias=False`` (then the model equals the plant's arm exactly);
- the tool (``runtime.sensors.ToolSpec``) is added as ONE rigid payload on link 6
  (sensor body + part past the sensor; the controller does not model the sensor's
  compliance), with an operational frame at the tool tip.

Conventions: base frame on the floor, z up, SI. Operational velocity rows are
``x y z wx wy wz`` (linear velocity of the tool tip, then angular velocity), both in
the base frame (pinocchio's LOCAL_WORLD_ALIGNED). Joint-space quantities include the
motor armature (G² Jm).

Shapes: q, q̇ (6,); J (6, 6); A, Λ (6, 6); g, b, b̃ (6,); B (6, 15); C (6, 6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from runtime.instructions import HOME_Q_RAD, JOINT_LOWER_RAD, JOINT_UPPER_RAD
from runtime.sensors import ToolSpec

NV = 6
N_PAIRS = NV * (NV - 1) // 2  # 15 products q̇_k q̇_l, k < l

CHARACTERISTIC_LENGTH_M = 0.4318
"""a2 = d4 of the PUMA: scales rotational rows so that all six rows are in metres."""

LAMBDA_INV_FLOOR_PER_KG = 1.0e-4
"""s_min: floor on the eigenvalues of the length-scaled Λ⁻¹ (1/kg). It caps every
effective mass of the regularised Λ at 10⁴ kg (inertia at 10⁴·L² = 1864 kg m²), about
15× the largest effective mass seen over 3000 random poses with σ_min > 0.05 m
(633 kg), so it only acts at or next to a singularity."""

_MODEL_FILE = "puma560.xml"

# Published inertias (Armstrong-Khatib-Burdick 1986) of the two links the plant changes.
_PUBLISHED: dict[int, tuple[float, tuple[float, float, float], tuple[float, float, float]]] = {
    1: (0.0, (0.0, 0.0, 0.0), (0.0, 0.35, 0.0)),
    3: (4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.0125)),
}



def _wrap_into_limits(q: tuple[float, ...]) -> np.ndarray:
    """Each angle moved by a multiple of 2π into the joint range (same pose)."""
    out = np.array(q, dtype=float)
    for i in range(NV):
        while out[i] > JOINT_UPPER_RAD[i]:
            out[i] -= 2.0 * math.pi
        while out[i] < JOINT_LOWER_RAD[i]:
            out[i] += 2.0 * math.pi
    return out


Q_HOME_RAD: np.ndarray = _wrap_into_limits(HOME_Q_RAD)
"""The home pose inside the joint limits: (0, 45°, −180°, 0, −45°, 0). The nominal
(0, 45°, 180°, 0, −45°, 0) is the same pose, but +180° is outside joint 3's range
(−225°..45°). The flange (tool axis) points straight down."""
Q_HOME_RAD.setflags(write=False)


def model_path() -> Path:
    """Path of the bare-arm MJCF file shipped with the package."""
    return Path(str(resources.files("runtime") / "models" / _MODEL_FILE))


def pair_index() -> list[tuple[int, int]]:
    """The order of [q̇q̇] in eq. 10: (0,1), (0,2), …, (4,5)."""
    return [(k, l) for k in range(NV) for l in range(k + 1, NV)]


_PAIRS = pair_index()


@dataclass
class Coefficients:
    """Slow-level quantities at one configuration, preallocated and filled in place by
    ``RobotModel.update``. Arrays keep their identity across updates (safe to hold)."""

    q: np.ndarray = field(default_factory=lambda: np.zeros(NV))
    x: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Tool tip position, base frame (m)."""
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    """Tool frame orientation, base frame (columns: tool axes; column 2 = tool axis)."""
    J: np.ndarray = field(default_factory=lambda: np.zeros((6, NV)))
    J_T: np.ndarray = field(default_factory=lambda: np.zeros((NV, 6)))
    A: np.ndarray = field(default_factory=lambda: np.zeros((NV, NV)))
    Lambda: np.ndarray = field(default_factory=lambda: np.zeros((6, 6)))
    g: np.ndarray = field(default_factory=lambda: np.zeros(NV))
    B: np.ndarray = field(default_factory=lambda: np.zeros((NV, N_PAIRS)))
    C: np.ndarray = field(default_factory=lambda: np.zeros((NV, NV)))
    sigma_min: float = 0.0
    """``RobotModel.singularity`` at q (m)."""


class RobotModel:
    """Kinematics and dynamics of the PUMA 560 with its tool (Pinocchio).

    Not thread-safe: one pinocchio ``Data`` is reused by every call.
    """

    nv: int = NV

    def __init__(self, tool: ToolSpec | None = None, published_inertias: bool = True) -> None:
        model = pin.buildModelFromMJCF(str(model_path()))
        if model.nv != NV:
            raise RuntimeError(f"expected a 6-joint arm, the MJCF has nv = {model.nv}")
        self.tool = tool
        self.published_inertias = published_inertias
        if published_inertias:
            for joint, (m, r, I) in _PUBLISHED.items():
                body = model.frames[model.getFrameId(f"link{joint}", pin.BODY)]
                # Inertia given in DH frame i (the body frame); pinocchio's joint frame may
                # sit at the joint anchor, so express it there.
                model.inertias[joint] = body.placement.act(
                    pin.Inertia(m, np.array(r), np.diag(I))
                )
        flange = model.frames[model.getFrameId("flange")]
        if tool is None:
            tip_in_joint = flange.placement
        else:
            for part in (tool.sensor_body, tool.past_sensor):
                I_part = np.diag([part.Ixx_kg_m2, part.Ixx_kg_m2, part.Izz_kg_m2])
                com = np.array([0.0, 0.0, part.com_z_m])
                inertia_flange = pin.Inertia(part.mass_kg, com, I_part)
                model.appendBodyToJoint(
                    6, flange.placement.act(inertia_flange), pin.SE3.Identity()
                )
            tip = np.array([0.0, 0.0, tool.tip_z_m])
            tip_in_joint = flange.placement * pin.SE3(np.eye(3), tip)
        self.frame_id = model.addFrame(
            pin.Frame("tool_tip", flange.parentJoint, tip_in_joint, pin.OP_FRAME)
        )
        self.model = model
        self.data = model.createData()
        # Gravity-free copy for b(q, q̇) (rnea with zero gravity = C(q, q̇) q̇).
        self._model_ng = model.copy()
        self._model_ng.gravity = pin.Motion.Zero()
        self._data_ng = self._model_ng.createData()
        self._zeros = np.zeros(NV)
        self._eye = np.eye(NV)
        self._lower = np.tril_indices(NV, -1)
        self._D = np.array([1.0, 1.0, 1.0, *([CHARACTERISTIC_LENGTH_M] * 3)])
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        # Scratch for B_C.
        self._Cq = np.zeros((NV, NV, NV))  # C(q, e_k) for k = 0..5
        self._Jd = np.zeros((NV, 6, NV))  # J̇(q, e_k)

    # -- kinematics --------------------------------------------------------------------

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool tip position (3,) in m and tool orientation (3, 3), base frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        oMf = self.data.oMf[self.frame_id]
        return oMf.translation.copy(), oMf.rotation.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian (6, 6) at the tool tip, base frame; rows x y z wx wy wz."""
        return pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, self._lwa)

    def jdot_qdot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """h = J̇(q, q̇) q̇ (6,), the classical acceleration of the tool tip at q̈ = 0
        (linear: m/s², angular: rad/s²), base frame."""
        pin.forwardKinematics(self.model, self.data, q, qd, self._zeros)
        a = pin.getFrameClassicalAcceleration(self.model, self.data, self.frame_id, self._lwa)
        return a.vector.copy()

    def singularity(self, q: np.ndarray) -> float:
        """Closeness to a singularity: the smallest singular value σ_min (m) of J with its
        rotational rows scaled by L = 0.4318 m (so all rows are velocities in m/s per
        rad/s). About 0.18 m at home; 0 at a singularity: q5 = 0 (wrist), q3 = −87.3°
        (elbow stretched, q3 = atan2(a3, d4) − 90°), wrist centre at d3 = 0.15005 m from
        the joint-1 axis (shoulder)."""
        J = self.jacobian(q)
        return float(np.linalg.svd(J * self._D[:, None], compute_uv=False)[-1])

    # -- dynamics ----------------------------------------------------------------------

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """A(q) (6, 6), kg m², armature included."""
        M = pin.crba(self.model, self.data, q).copy()  # upper triangle filled
        M[self._lower] = M.T[self._lower]
        return M

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) (6,), N m: the joint torques that hold the arm still."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """b(q, q̇) (6,), N m: Coriolis and centrifugal torques, no gravity."""
        return pin.rnea(self._model_ng, self._data_ng, q, qd, self._zeros).copy()

    def Lambda(self, q: np.ndarray) -> np.ndarray:
        """Λ(q) = (J A⁻¹ Jᵀ)⁻¹ (6, 6) (eq. 3), regularised near singularities.

        With D = diag(1, 1, 1, L, L, L): D Λ⁻¹ D = V diag(s) Vᵀ (units 1/kg), s floored
        at ``LAMBDA_INV_FLOOR_PER_KG``, Λ = D V diag(1/s) Vᵀ D. Exact wherever every
        effective mass is below 10⁴ kg; bounded (symmetric, positive definite) at and
        near singularities.
        """
        J = self.jacobian(q)
        A = self.mass_matrix(q)
        return self._regularised_lambda(J, A)

    def _regularised_lambda(self, J: np.ndarray, A: np.ndarray) -> np.ndarray:
        Lambda_inv = J @ np.linalg.solve(A, J.T)  # eq. 3
        D = self._D
        s, V = np.linalg.eigh(Lambda_inv * D[:, None] * D[None, :])
        np.maximum(s, LAMBDA_INV_FLOOR_PER_KG, out=s)
        W = V * (1.0 / s)
        return (W @ V.T) * D[:, None] * D[None, :]  # Λ = D (D Λ⁻¹ D)⁻¹ D

    def b_tilde(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """b̃(q, q̇) = b − Jᵀ Λ J̇q̇ (6,), N m (eq. 8), with the regularised Λ."""
        Lam = self.Lambda(q)
        J = self.jacobian(q)
        return self.bias(q, qd) - J.T @ (Lam @ self.jdot_qdot(q, qd))

    def B_C(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """B (6, 15) and C (6, 6) of eq. 10, from q alone: b̃(q, q̇) = B [q̇q̇] + C [q̇²],
        [q̇q̇] = (q̇1q̇2, q̇1q̇3, …, q̇5q̇6) (see ``pair_index``), [q̇²] = (q̇1², …, q̇6²)."""
        J = self.jacobian(q)
        A = self.mass_matrix(q)
        Lam = self._regularised_lambda(J, A)
        B = np.empty((NV, N_PAIRS))
        C = np.empty((NV, NV))
        self._fill_B_C(q, J.T @ Lam, B, C)
        return B, C

    def _fill_B_C(self, q: np.ndarray, JT_Lambda: np.ndarray, B: np.ndarray, C: np.ndarray) -> None:
        """b̃ is a quadratic form in q̇: b̃ = Σ_kl q̇_k q̇_l N_k[:, l] with
        N_k = C(q, e_k) − JᵀΛ J̇(q, e_k) (pinocchio's Coriolis matrix and J̇ are linear in
        q̇). Six evaluations at unit vectors give every coefficient (eq. 10)."""
        model, data = self.model, self.data
        Cq, Jd = self._Cq, self._Jd
        for k in range(NV):
            e = self._eye[k]
            Cq[k] = pin.computeCoriolisMatrix(model, data, q, e)
            pin.computeJointJacobiansTimeVariation(model, data, q, e)
            Jd[k] = pin.getFrameJacobianTimeVariation(model, data, self.frame_id, self._lwa)
        # N[k] = C(e_k) − JᵀΛ J̇(e_k), (6, 6) each.
        N = Cq - np.einsum("ij,kjl->kil", JT_Lambda, Jd)
        for k in range(NV):
            C[:, k] = N[k, :, k]
        for p, (k, l) in enumerate(_PAIRS):
            B[:, p] = N[k, :, l] + N[l, :, k]

    def B_C_polarisation(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The same B, C by polarisation: 21 evaluations of b̃ (for tests and the bench)."""
        J = self.jacobian(q)
        A = self.mass_matrix(q)
        JT_Lambda = J.T @ self._regularised_lambda(J, A)

        def bt(v: np.ndarray) -> np.ndarray:
            b = pin.rnea(self._model_ng, self._data_ng, q, v, self._zeros)
            pin.forwardKinematics(self.model, self.data, q, v, self._zeros)
            h = pin.getFrameClassicalAcceleration(
                self.model, self.data, self.frame_id, self._lwa
            ).vector
            return b - JT_Lambda @ h

        C = np.empty((NV, NV))
        B = np.empty((NV, N_PAIRS))
        for k in range(NV):
            C[:, k] = bt(self._eye[k])
        for p, (k, l) in enumerate(_PAIRS):
            B[:, p] = bt(self._eye[k] + self._eye[l]) - C[:, k] - C[:, l]
        return B, C

    # -- the slow level ----------------------------------------------------------------

    def update(self, q: np.ndarray, out: Coefficients) -> None:
        """Fill ``out`` with every slow-level quantity at q, in one kinematic pass."""
        model, data = self.model, self.data
        out.q[:] = q
        # One pass: kinematics, joint Jacobians, A (crba, upper triangle), g (nle at v = 0).
        pin.computeAllTerms(model, data, q, self._zeros)
        pin.updateFramePlacement(model, data, self.frame_id)
        oMf = data.oMf[self.frame_id]
        out.x[:] = oMf.translation
        out.R[:] = oMf.rotation
        out.J[:] = pin.getFrameJacobian(model, data, self.frame_id, self._lwa)
        out.J_T[:] = out.J.T
        out.A[:] = data.M
        out.A[self._lower] = out.A.T[self._lower]
        out.g[:] = data.nle
        out.Lambda[:] = self._regularised_lambda(out.J, out.A)
        out.sigma_min = float(np.linalg.svd(out.J * self._D[:, None], compute_uv=False)[-1])
        self._fill_B_C(q, out.J_T @ out.Lambda, out.B, out.C)


def pair_products(qd: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """[q̇q̇] of eq. 10 (15,), in the order of ``pair_index``."""
    res = np.empty(N_PAIRS) if out is None else out
    for p, (k, l) in enumerate(_PAIRS):
        res[p] = qd[k] * qd[l]
    return res
