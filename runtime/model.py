"""The controller's model of an arm: kinematics and dynamics by Pinocchio.

The only module importing pinocchio. It is built from the same model file as the plant
(the arm's ``runtime.robots`` description: an MJCF, or a URDF prepared by
``runtime.robots.urdf`` exactly as the plant reads it), then:

- the description's ``model_inertias`` replace the file's (the PUMA 560: the two
  inertias MuJoCo rejects are restored to their published values, link 1: m = 0,
  I = diag(0, 0.35, 0); link 3: I = diag(0.066, 0.086, 0.0125)), unless
  ``published_inertias=False`` (then the model equals the plant's arm exactly);
- the description's armature (when it gives one) is the joint-side rotor inertia;
- the tool (``runtime.sensors.ToolSpec``) is added as ONE rigid payload on the flange's
  joint (sensor body + part past the sensor + a peg's or face's solid end; the
  controller does not model the sensor's compliance), with an operational frame at the
  tool tip.

Conventions: base frame on the floor, z up, SI. Operational velocity rows are
``x y z wx wy wz`` (linear velocity of the tool tip, then angular velocity), both in
the base frame (pinocchio's LOCAL_WORLD_ALIGNED). Joint-space quantities include the
motor armature.

Shapes, n joints (``RobotModel.nv``), P = n(n−1)/2 velocity pairs: q, q̇ (n,);
J (6, n); A (n, n); Λ (6, 6); g, b, b̃ (n,); B (n, P); C (n, n).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from runtime.robots import PUMA560, RobotDescription, RobotError
from runtime.robots.urdf import prepared_urdf_for
from runtime.sensors import ToolSpec

NV = PUMA560.n_joints
"""The default arm's joint count (6); an arm's own is ``RobotModel.nv``."""
N_PAIRS = NV * (NV - 1) // 2  # 15 products q̇_k q̇_l, k < l (the default arm)

CHARACTERISTIC_LENGTH_M = PUMA560.characteristic_length_m
"""The default arm's (a2 = d4 of the PUMA); each arm's is in its description."""

LAMBDA_INV_FLOOR_PER_KG = 1.0e-4
"""s_min: floor on the eigenvalues of the length-scaled Λ⁻¹ (1/kg). It caps every
effective mass of the regularised Λ at 10⁴ kg (inertia at 10⁴·L²; the PUMA: 1864 kg m²),
about 15× the largest effective mass seen over 3000 random PUMA poses with σ_min >
0.05 m (633 kg), so it only acts at or next to a singularity."""


def _readonly(values: tuple[float, ...]) -> np.ndarray:
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a


Q_HOME_RAD: np.ndarray = _readonly(PUMA560.home_rad)
"""The default arm's home pose (the PUMA's (0, 45°, −180°, 0, −45°, 0): the flange points
straight down). Each arm's is ``RobotModel.q_home_rad``."""
JOINT_LOWER_RAD: np.ndarray = _readonly(PUMA560.lower_rad)
JOINT_UPPER_RAD: np.ndarray = _readonly(PUMA560.upper_rad)


def model_path() -> Path:
    """Path of the default arm's (the PUMA's) bare-arm MJCF file."""
    return PUMA560.model_path


def pair_index(n: int = NV) -> list[tuple[int, int]]:
    """The order of [q̇q̇] in eq. 10 for n joints: (0,1), (0,2), …, (n−2,n−1)."""
    return [(k, l) for k in range(n) for l in range(k + 1, n)]


class Coefficients:
    """Slow-level quantities at one configuration of an n-joint arm, preallocated and
    filled in place by ``RobotModel.update``. Arrays keep their identity across updates
    (safe to hold)."""

    def __init__(self, n: int = NV) -> None:
        self.n = n
        self.q = np.zeros(n)
        self.x = np.zeros(3)
        """Tool tip position, base frame (m)."""
        self.R = np.eye(3)
        """Tool frame orientation, base frame (columns: tool axes; column 2 = tool axis)."""
        self.J = np.zeros((6, n))
        self.J_T = np.zeros((n, 6))
        self.A = np.zeros((n, n))
        self.Lambda = np.zeros((6, 6))
        self.g = np.zeros(n)
        self.B = np.zeros((n, n * (n - 1) // 2))
        self.C = np.zeros((n, n))
        self.JD = np.zeros((6, n))
        """J with its angular rows times the arm's length L (m): ``sigma_min``'s matrix."""
        self._sigma_min: float | None = 0.0
        self.sigma_min_bound = 0.0
        """A lower bound of ``sigma_min`` (m) that costs no SVD (0 where none is known):
        with X = D J, σ_min(X)² ≥ λ_min(X A⁻¹ Xᵀ) / λ_max(A⁻¹) ≥ 1 / (tr (X A⁻¹ Xᵀ)⁻¹ ·
        tr A⁻¹), both traces at hand in ``RobotModel.update``. The singularity monitor
        asks for ``sigma_min`` only when the bound is under its threshold."""

    @property
    def sigma_min(self) -> float:
        """``RobotModel.singularity`` at q (m): the least singular value of ``JD``,
        computed on first use after an update (an SVD: 10–25 µs)."""
        if self._sigma_min is None:
            self._sigma_min = float(np.linalg.svd(self.JD, compute_uv=False)[5])
        return self._sigma_min

    @sigma_min.setter
    def sigma_min(self, value: float) -> None:
        self._sigma_min = value

    def copy_from(self, other: Coefficients) -> None:
        """Take every quantity of ``other`` (same n), keeping this one's arrays."""
        for name in ("q", "x", "R", "J", "J_T", "A", "Lambda", "g", "B", "C", "JD"):
            np.copyto(getattr(self, name), getattr(other, name))
        self.sigma_min_bound = other.sigma_min_bound
        self._sigma_min = other._sigma_min


def _load(description: RobotDescription) -> pin.Model:
    """The arm's Pinocchio model from its model file (a URDF prepared as the plant
    reads it). RobotError if its joints are not the description's."""
    path = description.model_path
    if not path.is_file():
        raise RobotError(f"robot {description.name}: no model file {path}")
    if description.is_urdf:
        model = pin.buildModelFromXML(prepared_urdf_for(description))
    else:
        model = pin.buildModelFromMJCF(str(path))
    names = tuple(model.names[i] for i in range(1, model.njoints))
    if names != description.joint_names or model.nv != description.n_joints:
        raise RobotError(f"robot {description.name}: the model file's joints {names} are "
                         f"not the description's {description.joint_names}")
    return model


class RobotModel:
    """Kinematics and dynamics of one arm with its tool (Pinocchio).

    Not thread-safe: one pinocchio ``Data`` is reused by every call.
    """

    def __init__(
        self,
        description: RobotDescription | None = None,
        tool: ToolSpec | None = None,
        published_inertias: bool = True,
        tool_sag_m: float = 0.0,
    ) -> None:
        self.description = desc = PUMA560 if description is None else description
        model = _load(desc)
        self.nv = NVa = model.nv
        self.n_pairs = NVa * (NVa - 1) // 2
        self.q_home_rad = _readonly(desc.home_rad)
        self.lower_rad = _readonly(desc.lower_rad)
        self.upper_rad = _readonly(desc.upper_rad)
        if desc.armature_kg_m2:
            model.armature = np.array(desc.armature_kg_m2, dtype=float)
        self.tool = tool
        self.published_inertias = published_inertias
        if published_inertias:
            for li in desc.model_inertias:
                body = model.frames[model.getFrameId(li.body, pin.BODY)]
                # Inertia given in the body frame; pinocchio's joint frame may sit at the
                # joint anchor, so express it there.
                model.inertias[body.parentJoint] = body.placement.act(
                    pin.Inertia(li.mass_kg, np.array(li.com_m), np.diag(li.diag_inertia_kg_m2))
                )
        if not model.existFrame(desc.flange_frame):
            raise RobotError(f"robot {desc.name}: no frame {desc.flange_frame} in the model")
        flange = model.frames[model.getFrameId(desc.flange_frame)]
        if tool is None:
            tip_in_joint = flange.placement
        else:
            for part in tool.rigid_parts:  # sensor body, part past it, a flat end
                I_part = np.diag([part.Ixx_kg_m2, part.Ixx_kg_m2, part.Izz_kg_m2])
                com = np.array([0.0, 0.0, part.com_z_m])
                inertia_flange = pin.Inertia(part.mass_kg, com, I_part)
                model.appendBodyToJoint(
                    flange.parentJoint, flange.placement.act(inertia_flange), pin.SE3.Identity()
                )
            # The tool point is where the tip hangs: past a compliant sensor the payload's
            # weight stretches it by tool_sag_m along the tool axis (pointing down), which
            # the tared sensor does not read (``SensorSpec.sag_m``).
            tip = np.array([0.0, 0.0, tool.tip_z_m + tool_sag_m])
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
        n, P = NVa, self.n_pairs
        self._pairs = pair_index(n)
        self._zeros = np.zeros(n)
        self._eye = np.eye(n)
        self._lower = np.tril_indices(n, -1)
        self._lower_mask = np.tril(np.ones((n, n), dtype=bool), -1)
        L = desc.characteristic_length_m
        self.characteristic_length_m = L
        self._D = np.array([1.0, 1.0, 1.0, L, L, L])
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        # Views and scratch, preallocated: update() allocates as little as numpy lets it.
        self._D_col, self._D_row = self._D[:, None], self._D[None, :]
        self._unit_vectors = [self._eye[k].copy() for k in range(n)]
        self._trace_Lam_inv = math.inf
        self._scratch = _UpdateScratch(n, P)  # update()'s own; each StagedUpdate has one
        # Flat indices into N (k, i, l) of C[i, k] = N[k, i, k] and of the two halves of
        # B[i, p] = N[k, i, l] + N[l, i, k], (k, l) = pair p: one gather each.
        rows = np.arange(n)[:, None]
        cols = np.arange(n)[None, :]
        pk = np.array([k for k, _ in self._pairs], dtype=np.intp)[None, :]
        pl = np.array([l for _, l in self._pairs], dtype=np.intp)[None, :]
        self._C_index = (cols * n * n + rows * n + cols).astype(np.intp)
        self._B_index_kl = (pk * n * n + rows * n + pl).astype(np.intp)
        self._B_index_lk = (pl * n * n + rows * n + pk).astype(np.intp)

    def coefficients(self) -> Coefficients:
        """A new ``Coefficients`` sized for this arm."""
        return Coefficients(self.nv)

    # -- kinematics --------------------------------------------------------------------

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool tip position (3,) in m and tool orientation (3, 3), base frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        oMf = self.data.oMf[self.frame_id]
        return oMf.translation.copy(), oMf.rotation.copy()

    def follow_line(
        self,
        q0: np.ndarray,
        p0: np.ndarray,
        R0: np.ndarray,
        dp: np.ndarray,
        w: np.ndarray,
        *,
        samples: int = 24,
        sigma_min_m: float = 0.03,
        q_end: np.ndarray | None = None,
    ) -> str | None:
        """Follow the straight line p0 + f·dp, exp(f[w]×) R0 of the tool tip, f = 1/samples
        … 1, by damped least-squares inverse kinematics from q0 (base frame; m, rad).
        None if every point is reached within the joint limits with ``singularity`` ≥
        ``sigma_min_m`` (and then the joints at the line's end in ``q_end`` (n,), if
        given); otherwise where and why not, in words. The rule that asks it, with its
        samples and margin: ``runtime.rules.LineRule``."""
        q = np.array(q0, dtype=float)
        lam2 = 1e-4 * np.eye(6)
        for i in range(1, samples + 1):
            f = i / samples
            p_t = p0 + f * dp
            R_t = pin.exp3(f * np.asarray(w, dtype=float)) @ R0
            for _ in range(30):
                x, R = self.pose(q)
                e = np.concatenate([p_t - x, pin.log3(R_t @ R.T)])
                if np.linalg.norm(e[:3]) < 1e-4 and np.linalg.norm(e[3:]) < 1e-3:
                    break
                J = self.jacobian(q)
                q += J.T @ np.linalg.solve(J @ J.T + lam2, e)
            else:
                return (f"leaves the arm's reach {100 * f:.0f} % of the way, at "
                        f"({p_t[0]:.3f}, {p_t[1]:.3f}, {p_t[2]:.3f}) m")
            lo, hi = self.lower_rad, self.upper_rad
            if np.any(q < lo) or np.any(q > hi):
                j = int(np.argmax(np.maximum(lo - q, q - hi)))
                return f"takes joint {j + 1} past its limit {100 * f:.0f} % of the way"
            sv = self.singularity(q)
            if sv < sigma_min_m:
                return (f"passes near a singularity {100 * f:.0f} % of the way "
                        f"(σ_min {sv * 1e3:.1f} mm < {sigma_min_m * 1e3:.0f} mm)")
        if q_end is not None:
            q_end[:] = q
        return None

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian (6, n) at the tool tip, base frame; rows x y z wx wy wz."""
        return pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, self._lwa)

    def jdot_qdot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """h = J̇(q, q̇) q̇ (6,), the classical acceleration of the tool tip at q̈ = 0
        (linear: m/s², angular: rad/s²), base frame."""
        pin.forwardKinematics(self.model, self.data, q, qd, self._zeros)
        a = pin.getFrameClassicalAcceleration(self.model, self.data, self.frame_id, self._lwa)
        return a.vector.copy()

    def singularity(self, q: np.ndarray) -> float:
        """Closeness to a singularity: the smallest singular value σ_min (m) of the 6×n J
        with its rotational rows scaled by the arm's characteristic length L (so all rows
        are velocities in m/s per rad/s); for n > 6, the sixth (the task's rank). The
        PUMA (L = 0.4318 m): about 0.18 m at home; 0 at a singularity: q5 = 0 (wrist),
        q3 = −87.3° (elbow stretched, q3 = atan2(a3, d4) − 90°), wrist centre at
        d3 = 0.15005 m from the joint-1 axis (shoulder)."""
        J = self.jacobian(q)
        return float(np.linalg.svd(J * self._D[:, None], compute_uv=False)[-1])

    # -- dynamics ----------------------------------------------------------------------

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """A(q) (n, n), kg m², armature included."""
        M = pin.crba(self.model, self.data, q).copy()  # upper triangle filled
        M[self._lower] = M.T[self._lower]
        return M

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) (n,), N m: the joint torques that hold the arm still."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """b(q, q̇) (n,), N m: Coriolis and centrifugal torques, no gravity."""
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
        return self._regularised_lambda_kernel(J, A)

    def _regularised_lambda_kernel(
        self, J: np.ndarray, A: np.ndarray, out: np.ndarray | None = None,
        A_inv: np.ndarray | None = None,
    ) -> np.ndarray:
        """``_regularised_lambda`` into ``out`` if given; ``A_inv``: A⁻¹ if known."""
        A_inv_JT = np.linalg.solve(A, J.T) if A_inv is None else A_inv @ J.T
        Lambda_inv = J @ A_inv_JT  # eq. 3
        D_col, D_row = self._D_col, self._D_row
        Lambda_inv *= D_col
        Lambda_inv *= D_row
        Lam: np.ndarray | None = None
        try:  # half an eigh's cost; a singular Λ⁻¹ raises or floods to inf/NaN below
            Lam_inv = np.linalg.inv(Lambda_inv)
        except np.linalg.LinAlgError:
            pass
        else:
            # The floor is inactive when every eigenvalue of (DΛ⁻¹D)⁻¹ is below 1/s_min;
            # their sum, the trace, bounds the largest. Then the plain inverse is Λ.
            tr = float(np.trace(Lam_inv))
            self._trace_Lam_inv = tr  # tr (DΛ⁻¹D)⁻¹: Coefficients.sigma_min_bound
            if tr * LAMBDA_INV_FLOOR_PER_KG < 1.0:
                Lam = Lam_inv if out is None else out
                if out is not None:
                    out[:] = Lam_inv
        if Lam is None:
            s, V = np.linalg.eigh(Lambda_inv)
            np.maximum(s, LAMBDA_INV_FLOOR_PER_KG, out=s)
            W = V * (1.0 / s)
            Lam = np.matmul(W, V.T, out=out)
        Lam *= D_col
        Lam *= D_row
        return Lam  # Λ = D (D Λ⁻¹ D)⁻¹ D

    def b_tilde(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """b̃(q, q̇) = b − Jᵀ Λ J̇q̇ (n,), N m (eq. 8), with the regularised Λ."""
        Lam = self.Lambda(q)
        J = self.jacobian(q)
        return self.bias(q, qd) - J.T @ (Lam @ self.jdot_qdot(q, qd))

    def B_C(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """B (n, P) and C (n, n) of eq. 10, from q alone: b̃(q, q̇) = B [q̇q̇] + C [q̇²],
        [q̇q̇] = (q̇1q̇2, q̇1q̇3, …, q̇ₙ₋₁q̇ₙ) (see ``pair_index``), [q̇²] = (q̇1², …, q̇ₙ²)."""
        J = self.jacobian(q)
        A = self.mass_matrix(q)
        Lam = self._regularised_lambda(J, A)
        B = np.empty((self.nv, self.n_pairs))
        C = np.empty((self.nv, self.nv))
        self._fill_B_C(q, J.T @ Lam, B, C)
        return B, C

    def _fill_B_C(self, q: np.ndarray, JT_Lambda: np.ndarray, B: np.ndarray, C: np.ndarray) -> None:
        """b̃ is a quadratic form in q̇: b̃ = Σ_kl q̇_k q̇_l N_k[:, l] with
        N_k = C(q, e_k) − JᵀΛ J̇(q, e_k) (pinocchio's Coriolis matrix and J̇ are linear in
        q̇). n evaluations at unit vectors give every coefficient (eq. 10)."""
        model, data, fid, lwa = self.model, self.data, self.frame_id, self._lwa
        scratch = self._scratch
        scratch.JT_Lambda[:] = JT_Lambda
        for k, e in enumerate(self._unit_vectors):
            scratch.Cq[k] = pin.computeCoriolisMatrix(model, data, q, e)
            scratch.Jd[k] = pin.getFrameJacobianTimeVariation(model, data, fid, lwa)
        self._assemble_B_C(scratch, B, C)

    def _assemble_B_C(self, scratch: _UpdateScratch, B: np.ndarray, C: np.ndarray) -> None:
        """B and C of eq. 10 from the n evaluations at unit vectors in ``scratch``."""
        N = scratch.N
        # N[k] = C(e_k) − JᵀΛ J̇(e_k), (n, n) each (a stacked matmul: BLAS, 4× einsum).
        np.matmul(scratch.JT_Lambda, scratch.Jd, out=N)
        np.subtract(scratch.Cq, N, out=N)
        # C[:, k] = N[k, :, k]; B[:, p] = N[k, :, l] + N[l, :, k] (eq. 10's order).
        N_flat = scratch.N_flat
        N_flat.take(self._C_index, out=C)
        N_flat.take(self._B_index_kl, out=B)
        N_flat.take(self._B_index_lk, out=scratch.B_tmp)
        B += scratch.B_tmp

    def B_C_polarisation(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The same B, C by polarisation: n(n+1)/2 evaluations of b̃ (tests and the bench)."""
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

        n = self.nv
        C = np.empty((n, n))
        B = np.empty((n, self.n_pairs))
        for k in range(n):
            C[:, k] = bt(self._eye[k])
        for p, (k, l) in enumerate(self._pairs):
            B[:, p] = bt(self._eye[k] + self._eye[l]) - C[:, k] - C[:, l]
        return B, C

    # -- the slow level ----------------------------------------------------------------

    def update(self, q: np.ndarray, out: Coefficients) -> None:
        """Fill ``out`` with every slow-level quantity at q, in one kinematic pass."""
        scratch = self._scratch
        for i in range(self.n_update_stages):
            self.update_stage(i, q, out, scratch)

    @property
    def n_update_stages(self) -> int:
        """How many stages ``update`` is made of (``update_stage``): n + 3."""
        return self.nv + 3

    def update_stage(self, i: int, q: np.ndarray, out: Coefficients,
                     scratch: _UpdateScratch) -> None:
        """Stage i of ``update(q, out)``, the stages in order 0 … n + 2: 0 the kinematic
        pass (x, R, J, A, g), 1 A⁻¹ and Λ, 2 … n + 1 the Coriolis terms at q̇ = e_k
        (one joint each), n + 2 B and C (eq. 10). Each stage leaves nothing in
        pinocchio's data that a later one needs: other calls may come in between (the
        slow level spread over the servo ticks of its period, ``StagedUpdate``)."""
        model, data, fid = self.model, self.data, self.frame_id
        n = self.nv
        if i == 0:
            out.q[:] = q
            # One pass: kinematics, joint Jacobians, A (crba, upper triangle), g (nle at v = 0).
            pin.computeAllTerms(model, data, q, self._zeros)
            J = out.J
            J[:] = pin.getFrameJacobian(model, data, fid, self._lwa)  # also sets data.oMf[fid]
            oMf = data.oMf[fid]
            out.x[:] = oMf.translation
            out.R[:] = oMf.rotation
            out.J_T[:] = J.T
            A, M = out.A, data.M  # crba fills the upper triangle: mirror it
            np.copyto(A, M)
            np.copyto(A, M.T, where=self._lower_mask)
            out.g[:] = data.nle
            np.multiply(J, self._D_col, out=out.JD)
        elif i == 1:
            # A⁻¹ by pinocchio (ABA-based, upper triangle; a fifth of numpy's solve here).
            A_inv, Minv = scratch.A_inv, pin.computeMinverse(model, data, q)
            np.copyto(A_inv, Minv)
            np.copyto(A_inv, Minv.T, where=self._lower_mask)
            self._trace_Lam_inv = math.inf
            self._regularised_lambda_kernel(out.J, out.A, out=out.Lambda, A_inv=A_inv)
            out._sigma_min = None  # an SVD on demand (Coefficients.sigma_min)
            tr = self._trace_Lam_inv * float(A_inv.trace())
            # (0.999 and 1 µm: room for rounding, which at an exact singularity leaves the
            # inverse's trace finite, the bound 1e-9 m above σ_min ≈ 1e-17 m; it is loose
            # anyway)
            out.sigma_min_bound = (max(0.0, 0.999 / math.sqrt(tr) - 1e-6)
                                   if 0.0 < tr < math.inf else 0.0)
            np.dot(out.J_T, out.Lambda, out=scratch.JT_Lambda)
        elif i < n + 2:
            k = i - 2
            e = self._unit_vectors[k]
            scratch.Cq[k] = pin.computeCoriolisMatrix(model, data, q, e)
            # computeCoriolisMatrix leaves the joint Jacobians' time variation at q̇ = e_k
            # in data (bit for bit what computeJointJacobiansTimeVariation gives).
            scratch.Jd[k] = pin.getFrameJacobianTimeVariation(model, data, fid, self._lwa)
        else:
            self._assemble_B_C(scratch, out.B, out.C)

class _UpdateScratch:
    """The scratch arrays of one run of ``RobotModel.update``'s stages (n joints, P
    pairs)."""

    def __init__(self, n: int, P: int) -> None:
        self.Cq = np.zeros((n, n, n))  # C(q, e_k) for k = 0..n−1
        self.Jd = np.zeros((n, 6, n))  # J̇(q, e_k)
        self.N = np.zeros((n, n, n))  # N[k] = C(e_k) − JᵀΛ J̇(e_k)
        self.N_flat = self.N.reshape(-1)
        self.B_tmp = np.zeros((n, P))
        self.JT_Lambda = np.zeros((n, 6))
        self.A_inv = np.zeros((n, n))


class StagedUpdate:
    """``RobotModel.update`` spread over calls: ``run(i)`` for i = 0 … n_stages − 1 in
    order fills ``out`` with the coefficients at ``q`` (set it first). Between the
    stages ``out`` is partly new, partly old: it is a Coefficients of its own, copied
    whole once complete (``Servo.begin_dynamics``). Its own scratch, so an ``update``
    in between (a reset, a safe stop) spoils nothing of it."""

    def __init__(self, model: RobotModel, out: Coefficients) -> None:
        self.model = model
        self.out = out
        self.q = np.zeros(model.nv)
        self.n_stages = model.n_update_stages
        self._scratch = _UpdateScratch(model.nv, model.n_pairs)

    def run(self, i: int) -> None:
        """Stage i (``RobotModel.update_stage``) at ``q`` into ``out``."""
        self.model.update_stage(i, self.q, self.out, self._scratch)


def pair_products(qd: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """[q̇q̇] of eq. 10 (n(n−1)/2,), in the order of ``pair_index(n)``."""
    n = len(qd)
    res = np.empty(n * (n - 1) // 2) if out is None else out
    for p, (k, l) in enumerate(pair_index(n)):
        res[p] = qd[k] * qd[l]
    return res
