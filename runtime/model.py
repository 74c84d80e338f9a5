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

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from runtime.robots import PUMA560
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



def _readonly(values: tuple[float, ...]) -> np.ndarray:
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a


Q_HOME_RAD: np.ndarray = _readonly(PUMA560.home_rad)
"""The home pose (0, 45°, −180°, 0, −45°, 0) of the description (runtime.robots): the
flange (tool axis) points straight down."""
JOINT_LOWER_RAD: np.ndarray = _readonly(PUMA560.lower_rad)
JOINT_UPPER_RAD: np.ndarray = _readonly(PUMA560.upper_rad)


def _raise_linalg_error(err: str, flag: int) -> None:
    raise np.linalg.LinAlgError("singular matrix, or an eigen/singular value decomposition "
                                "did not converge (is the state finite?)")


def _linalg_errors() -> np.errstate:
    """The floating-point error policy numpy.linalg applies around its gufuncs: LAPACK's
    failures (flagged as 'invalid') raise LinAlgError."""
    return np.errstate(call=_raise_linalg_error, invalid="call", over="ignore",
                       divide="ignore", under="ignore")


def _linalg_kernels() -> tuple[Callable[..., Any], Callable[..., Any], Callable[..., Any]]:
    """solve(A, B), eigh(S) -> (w, V) and singular_values(M) for float64 matrices: numpy's
    own LAPACK gufuncs without numpy.linalg's Python wrappers (about 3 µs a call on 6×6;
    three per slow update). The same routines, so the same bits (tests check
    it). Use them inside ``_linalg_errors()``. Falls back to the public functions if
    numpy's private module is not there."""
    try:
        from numpy.linalg import _umath_linalg as ul

        kernels = (
            partial(ul.solve, signature="dd->d"),
            partial(ul.eigh_lo, signature="d->dd"),
            partial(ul.svd, signature="d->d"),
        )
        S = np.eye(NV) + 0.25
        with _linalg_errors():
            ok = (
                np.array_equal(kernels[0](S, S[:, :2]), np.linalg.solve(S, S[:, :2]))
                and all(np.array_equal(a, b) for a, b in zip(kernels[1](S), np.linalg.eigh(S),
                                                              strict=True))
                and np.array_equal(kernels[2](S), np.linalg.svd(S, compute_uv=False))
            )
        if ok:
            return kernels
    except (ImportError, AttributeError, TypeError, ValueError):  # pragma: no cover
        pass
    return (  # pragma: no cover - numpy without the private gufuncs
        np.linalg.solve,
        np.linalg.eigh,
        partial(np.linalg.svd, compute_uv=False),
    )


_solve, _eigh, _singular_values = _linalg_kernels()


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
        self._lower_mask = np.tril(np.ones((NV, NV), dtype=bool), -1)
        self._D = np.array([1.0, 1.0, 1.0, *([CHARACTERISTIC_LENGTH_M] * 3)])
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        # Views and scratch, preallocated: update() allocates as little as numpy lets it.
        self._D_col, self._D_row = self._D[:, None], self._D[None, :]
        self._unit_vectors = [self._eye[k].copy() for k in range(NV)]
        self._Cq = np.zeros((NV, NV, NV))  # C(q, e_k) for k = 0..5
        self._Jd = np.zeros((NV, 6, NV))  # J̇(q, e_k)
        self._Cq_rows = self._Cq.reshape(NV * NV, NV)
        self._Jd_rows = self._Jd.reshape(NV * 6, NV)
        self._N = np.zeros((NV, NV, NV))  # N[k] = C(e_k) − JᵀΛ J̇(e_k)
        self._N_flat = self._N.reshape(-1)
        self._B_tmp = np.zeros((NV, N_PAIRS))
        self._JT_Lambda = np.zeros((NV, 6))
        self._JD = np.zeros((6, NV))
        # Flat indices into N (k, i, l) of C[i, k] = N[k, i, k] and of the two halves of
        # B[i, p] = N[k, i, l] + N[l, i, k], (k, l) = pair p: one gather each.
        rows = np.arange(NV)[:, None]
        cols = np.arange(NV)[None, :]
        pk = np.array([k for k, _ in _PAIRS])[None, :]
        pl = np.array([l for _, l in _PAIRS])[None, :]
        self._C_index = (cols * NV * NV + rows * NV + cols).astype(np.intp)
        self._B_index_kl = (pk * NV * NV + rows * NV + pl).astype(np.intp)
        self._B_index_lk = (pl * NV * NV + rows * NV + pk).astype(np.intp)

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
    ) -> str | None:
        """Follow the straight line p0 + f·dp, exp(f[w]×) R0 of the tool tip, f = 1/samples
        … 1, by damped least-squares inverse kinematics from q0 (base frame; m, rad).
        None if every point is reached within the joint limits with ``singularity`` ≥
        ``sigma_min_m``; otherwise where and why not, in words."""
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
            if np.any(q < JOINT_LOWER_RAD) or np.any(q > JOINT_UPPER_RAD):
                j = int(np.argmax(np.maximum(JOINT_LOWER_RAD - q, q - JOINT_UPPER_RAD)))
                return f"takes joint {j + 1} past its limit {100 * f:.0f} % of the way"
            sv = self.singularity(q)
            if sv < sigma_min_m:
                return (f"passes near a singularity {100 * f:.0f} % of the way "
                        f"(σ_min {sv * 1e3:.1f} mm < {sigma_min_m * 1e3:.0f} mm)")
        return None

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
        with _linalg_errors():
            return self._regularised_lambda_kernel(J, A)

    def _regularised_lambda_kernel(
        self, J: np.ndarray, A: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """``_regularised_lambda`` without the error policy (the caller sets it); into
        ``out`` if given."""
        Lambda_inv = J @ _solve(A, J.T)  # eq. 3
        D_col, D_row = self._D_col, self._D_row
        Lambda_inv *= D_col
        Lambda_inv *= D_row
        s, V = _eigh(Lambda_inv)
        np.maximum(s, LAMBDA_INV_FLOOR_PER_KG, out=s)
        W = V * (1.0 / s)
        Lam = np.matmul(W, V.T, out=out)
        Lam *= D_col
        Lam *= D_row
        return Lam  # Λ = D (D Λ⁻¹ D)⁻¹ D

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
        model, data, fid, lwa = self.model, self.data, self.frame_id, self._lwa
        coriolis, jdot = pin.computeCoriolisMatrix, pin.getFrameJacobianTimeVariation
        Cs, Jds = [], []
        for e in self._unit_vectors:
            Cs.append(coriolis(model, data, q, e))  # a new array each call
            # computeCoriolisMatrix leaves the joint Jacobians' time variation at q̇ = e_k
            # in data (bit for bit what computeJointJacobiansTimeVariation gives).
            Jds.append(jdot(model, data, fid, lwa))
        Cq, Jd, N = self._Cq, self._Jd, self._N
        np.concatenate(Cs, out=self._Cq_rows)  # Cq[k] = C(q, e_k)
        np.concatenate(Jds, out=self._Jd_rows)  # Jd[k] = J̇(q, e_k)
        # N[k] = C(e_k) − JᵀΛ J̇(e_k), (6, 6) each.
        np.einsum("ij,kjl->kil", JT_Lambda, Jd, out=N)
        np.subtract(Cq, N, out=N)
        # C[:, k] = N[k, :, k]; B[:, p] = N[k, :, l] + N[l, :, k] (eq. 10's order).
        N_flat = self._N_flat
        N_flat.take(self._C_index, out=C)
        N_flat.take(self._B_index_kl, out=B)
        N_flat.take(self._B_index_lk, out=self._B_tmp)
        B += self._B_tmp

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
        model, data, fid = self.model, self.data, self.frame_id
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
        np.multiply(J, self._D_col, out=self._JD)
        with _linalg_errors():
            self._regularised_lambda_kernel(J, A, out=out.Lambda)
            out.sigma_min = float(_singular_values(self._JD)[-1])
        np.dot(out.J_T, out.Lambda, out=self._JT_Lambda)
        self._fill_B_C(q, self._JT_Lambda, out.B, out.C)


def pair_products(qd: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """[q̇q̇] of eq. 10 (15,), in the order of ``pair_index``."""
    res = np.empty(N_PAIRS) if out is None else out
    for p, (k, l) in enumerate(_PAIRS):
        res[p] = qd[k] * qd[l]
    return res
