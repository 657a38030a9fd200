"""The task-space controllers: J^T-PD of the paper (``jtpd``) and operational-space
control with feed-forward (``osc``).

J^T-PD with gravity compensation (eq. 2 of the paper)::

    tau = J(q)^T ( Kp e - Kd z_dot ) + G(q),    e = z_d - z,   z_dot = J(q) q_dot

Operational-space control (:class:`OscController`, written out in docs/modelling.md)::

    a_cmd = z_ddot_d + Kd (z_dot_d - J q_dot) + Kp e
    F     = Lambda (a_cmd - J_dot q_dot + J M^-1 c),   Lambda = (J M^-1 J^T)^-1
    tau   = J^T F + G(q)                                  (m = nv)
    tau   = M (J^+ (a_cmd - J_dot q_dot) - k_n (I - J^+ J) q_dot) + c + G   (m < nv)

with c = C(q, q_dot) q_dot the Coriolis and centrifugal torques; with an exact model the
task error then obeys e_ddot + Kd e_dot + Kp e = 0 (Kp in [1/s^2], Kd in [1/s]).

e stacks the position error p_d - p in [m] and the orientation error log3(R_d R^T) in
[rad] over the controlled components. For a redundant arm (more DOF than controlled
components) the controller leaves the null space of J undamped, so an optional
null-space damping term ``- d_null (I - J^+ J) q_dot`` is added; it does no work in the
controlled directions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.core.exceptions import ConfigError
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace


@dataclass(frozen=True)
class Gains:
    """Diagonal gains, one value per controlled component.

    Attributes:
        kp: stiffness in [N/m] for position and [N·m/rad] for orientation components.
        kd: damping in [N·s/m] for position and [N·m·s/rad] for orientation components.
        null_damping: joint damping in the null space of J in [N·m·s/rad]; used only when
            the arm is redundant.
    """

    kp: np.ndarray
    kd: np.ndarray
    null_damping: float = 0.0

    @classmethod
    def create(
        cls,
        kp: float | Sequence[float],
        kd: float | Sequence[float],
        dim: int,
        null_damping: float = 0.0,
        labels: Sequence[str] | None = None,
    ) -> Gains:
        """Gains broadcast to ``dim`` components, checked to be positive and finite."""
        arrays = []
        for name, value in (("Kp", kp), ("Kd", kd)):
            try:
                a = np.asarray(value, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                raise ConfigError(
                    f"{name} = {value!r} is not a number or list of numbers"
                ) from None
            if a.size == 1:
                a = np.full(dim, a[0])
            if a.size != dim:
                comps = f" ({', '.join(labels)})" if labels else ""
                raise ConfigError(f"{name} needs 1 or {dim} values{comps}, got {a.size}")
            if not np.all(np.isfinite(a)) or np.any(a <= 0):
                raise ConfigError(f"{name} = {a.tolist()} must be positive, finite numbers")
            arrays.append(a)
        d = float(null_damping)
        if not np.isfinite(d) or d < 0:
            raise ConfigError(f"null-space damping = {null_damping!r} must be >= 0")
        return cls(arrays[0], arrays[1], d)

    def to_dict(self) -> dict:
        """Gains as plain lists."""
        return {"kp": self.kp.tolist(), "kd": self.kd.tolist(), "null_damping": self.null_damping}


def gravity_vanishes(robot: RobotModel, tol: float = 1e-12) -> bool:
    """True when G(q) is zero at every configuration, decided from the joint axes.

    If every revolute axis is parallel to gravity and every prismatic axis is
    perpendicular to it at one configuration, moving any joint turns or shifts the
    bodies after it about or along a vertical or horizontal direction, so the axes keep
    these directions at every configuration, no body's height ever changes, the
    potential energy is constant and G = dV/dq vanishes identically (a planar arm in a
    horizontal plane). Zero gravity also qualifies.

    Args:
        robot: the robot model.
        tol: largest sine (revolute) or cosine (prismatic) between axis and gravity.
    """
    g = np.asarray(robot.model.gravity.linear, dtype=float)
    norm = float(np.linalg.norm(g))
    if norm == 0.0:
        return True
    n = g / norm
    data = robot.model.createData()
    J = pin.computeJointJacobians(robot.model, data, pin.neutral(robot.model))
    J = np.reshape(J, (6, robot.nv))
    for k in range(robot.nv):
        lin, ang = J[:3, k], J[3:, k]
        if np.linalg.norm(ang) > 0.5:
            if np.linalg.norm(np.cross(ang / np.linalg.norm(ang), n)) > tol:
                return False
        elif abs(float(np.dot(lin / np.linalg.norm(lin), n))) > tol:
            return False
    return True


def rotation_error_batch(R_d: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``log3(R_d[b] R[b]^T)`` for a batch of rotations, shape (B, 3) in [rad].

    Uses theta = atan2(|w| / 2, (tr - 1) / 2) with w the skew part of R_d R^T, accurate
    for every angle up to pi - 1e-3; rows closer to a half turn fall back to
    ``pinocchio.log3``. Every operation acts row by row, so a row's result does not
    depend on the other rows of the batch (a test checks this bit for bit).

    Args:
        R_d: target rotations, (B, 3, 3).
        R: measured rotations, (B, 3, 3).
    """
    E = np.matmul(R_d, R.transpose(0, 2, 1))
    w = np.empty((E.shape[0], 3))
    np.subtract(E[:, 2, 1], E[:, 1, 2], out=w[:, 0])
    np.subtract(E[:, 0, 2], E[:, 2, 0], out=w[:, 1])
    np.subtract(E[:, 1, 0], E[:, 0, 1], out=w[:, 2])
    nw = np.sqrt((w * w).sum(axis=1))
    theta = np.arctan2(0.5 * nw, (E[:, 0, 0] + E[:, 1, 1] + E[:, 2, 2] - 1.0) * 0.5)
    # theta / |w| tends to 1/2 as theta -> 0; w = 0 exactly gives theta = 0 and e = 0.
    w *= (theta / np.maximum(nw, 1e-300))[:, None]
    if not (theta < np.pi - 1e-3).all():
        for b in np.flatnonzero(~(theta < np.pi - 1e-3)):
            w[b] = pin.log3(E[b])
    return w


def null_projector(J: np.ndarray) -> np.ndarray:
    """I - J^+ J for one Jacobian (m, n) or a stack (B, m, n).

    A non-finite Jacobian (a diverged run) gives a NaN projector, so the torque turns
    non-finite and the simulator flags the run as diverged, instead of the SVD failing.
    """
    n = J.shape[-1]
    finite = np.isfinite(J).all(axis=(-2, -1))
    if np.all(finite):
        return np.eye(n) - np.matmul(np.linalg.pinv(J), J)
    N = np.full(J.shape[:-2] + (n, n), np.nan)
    if J.ndim == 3 and finite.any():
        N[finite] = np.eye(n) - np.matmul(np.linalg.pinv(J[finite]), J[finite])
    return N


# A wide Jacobian whose QR factor of J^T has a diagonal ratio min / max above this is
# inverted with the QR factors; below it (near a singularity) with the SVD.
RIGHT_INVERSE_DIAG_RATIO = 1e-6


def right_inverse(J: np.ndarray, X: np.ndarray) -> np.ndarray:
    """J^+ x for a stack of wide Jacobians J (B, m, n), m <= n, and vectors X (B, m).

    With J^T = Q R (reduced QR: Q (n, m), R (m, m) upper triangular) the minimum-norm
    solution of J y = x is y = Q R^-T x. It equals numpy.linalg.pinv(J) x to rounding
    where |diag R| has a ratio min / max above :data:`RIGHT_INVERSE_DIAG_RATIO`, at a
    fraction of the cost of the SVD; elsewhere (near a singularity) pinv(J) x is used.
    A non-finite J gives NaN (a diverged run, then flagged). The compiled kernel
    (``RightInverse`` in rollout.cpp) makes the same choice.
    """
    B, n = J.shape[0], J.shape[-1]
    out = np.full((B, n), np.nan)
    finite = np.isfinite(J).all(axis=(-2, -1)) & np.isfinite(X).all(axis=-1)
    if not finite.any():
        return out
    rows = np.flatnonzero(finite)
    Q, R = np.linalg.qr(J[rows].transpose(0, 2, 1))
    d = np.abs(np.diagonal(R, axis1=-2, axis2=-1))
    fast = d.min(axis=-1) > RIGHT_INVERSE_DIAG_RATIO * d.max(axis=-1)
    if fast.any():
        z = np.linalg.solve(R[fast].transpose(0, 2, 1), X[rows[fast]][:, :, None])
        out[rows[fast]] = np.matmul(Q[fast], z)[:, :, 0]
    slow = rows[~fast]
    if slow.size:
        out[slow] = np.matmul(np.linalg.pinv(J[slow]), X[slow][:, :, None])[:, :, 0]
    return out


def null_component(J: np.ndarray, V: np.ndarray) -> np.ndarray:
    """(I - J^+ J) v for stacks J (B, m, n) and V (B, n): the part of the joint velocity
    that does not move the task (:func:`right_inverse`)."""
    return V - right_inverse(J, np.matmul(J, V[:, :, None])[:, :, 0])


CONTROLLERS = ("jtpd", "osc")


class JtPDController:
    """Computes eq. 2 at one controller tick for a batch of states (one state is a
    batch of one).

    At construction it decides, once, what the torque law can skip: the base-frame
    transform when the task is expressed in the world, and G(q) when it vanishes
    identically (:func:`gravity_vanishes`).

    Args:
        robot: the robot model (its Pinocchio data is used as workspace).
        task: the controlled components.
        gains: the diagonal gains.
    """

    def __init__(self, robot: RobotModel, task: TaskSpace, gains: Gains):
        self.robot = robot
        self.task = task
        self.gains = gains
        self.redundant = robot.nv > task.dim
        self._rows = task.indices
        self._rot = task.indices[~task.position_mask] - 3
        self._pos = task.indices[task.position_mask]
        self.world_base = robot.base_frame == "world"
        self.gravity_free = gravity_vanishes(robot)
        self._null = self.redundant and gains.null_damping > 0
        self._all_rows = task.dim == 6
        self._pool: pin.ModelPool | None = None
        self._ws: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    law = "jtpd"
    needs_rates = False  # the law uses z_d only, not its rates
    formula = "tau = J^T (Kp (z_d - z) - Kd z_dot) + G(q)"

    def compute_torque(
        self, q: np.ndarray, v: np.ndarray, p_d: np.ndarray, R_d: np.ndarray
    ) -> np.ndarray:
        """Joint torques for one state (q, v) and target pose (p_d, R_d):
        :meth:`batch_torque` on a batch of one.

        Args:
            q: configuration (Pinocchio, size nq).
            v: joint velocities in [rad/s] or [m/s].
            p_d: target position in the base frame in [m].
            R_d: target orientation in the base frame, 3 x 3.

        Returns:
            Torques in [N·m] or [N], size nv.
        """
        one = (np.asarray(x, dtype=float)[None] for x in (q, v, p_d, R_d))
        return self.batch_torque(*one)[0]

    def batch_torque(
        self,
        Q: np.ndarray,
        V: np.ndarray,
        P_d: np.ndarray,
        R_d: np.ndarray,
        error: np.ndarray | None = None,
        VD: np.ndarray | None = None,
        AD: np.ndarray | None = None,
    ) -> np.ndarray:
        """Eq. 2 for a batch of independent states (lockstep simulation).

        Pinocchio computes the frame Jacobian and placement of each row; the rest is
        vectorised over the batch with operations that act row by row, so each row's
        torque depends only on that row.

        Args:
            Q: configurations, (B, nq).
            V: joint velocities, (B, nv).
            P_d: target positions in the base frame, (B, 3) in [m].
            R_d: target orientations in the base frame, (B, 3, 3).
            error: if given, (B, m), filled with the task error z_d - z on the controlled
                rows (in task order) [m, rad].
            VD, AD: reference rates (unused by this law).

        Returns:
            Torques, (B, nv) in [N·m] or [N].
        """
        robot = self.robot
        model, data = robot.model, robot.data
        fid = robot.frame_id
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        jacobian = pin.computeFrameJacobian
        B = Q.shape[0]
        J6, P, R = self._workspace(B)
        frame = data.oMf[fid]
        p_w, R_w = frame.translation, frame.rotation
        J6v = J6[:, :, 0] if robot.nv == 1 else J6  # Pinocchio returns (6,) when nv = 1
        for b in range(B):
            J6v[b] = jacobian(model, data, Q[b], fid, lwa)
            P[b] = p_w
            R[b] = R_w
        if not self.world_base:
            base = robot.base_placement
            Rt = np.ascontiguousarray(base.rotation.T)
            J6 = np.concatenate((np.matmul(Rt, J6[:, :3]), np.matmul(Rt, J6[:, 3:])), axis=1)
            P = np.matmul(P - base.translation, Rt.T)
            R = np.matmul(Rt, R)
        dim, npos = self.task.dim, self._pos.size
        if self._all_rows:
            J = J6
            E = np.empty((B, 6))
            np.subtract(P_d, P, out=E[:, :3])
            E[:, 3:] = rotation_error_batch(R_d, R)
        else:
            J = J6[:, self._rows]
            E = np.empty((B, dim))
            E[:, :npos] = (P_d - P)[:, self._pos]
            if npos < dim:
                E[:, npos:] = rotation_error_batch(R_d, R)[:, self._rot]
        if error is not None:
            error[:] = E
        g = self.gains
        F = g.kp * E - g.kd * np.matmul(J, V[:, :, None])[:, :, 0]
        tau = np.matmul(J.transpose(0, 2, 1), F[:, :, None])[:, :, 0]
        if not self.gravity_free:
            zero = np.zeros((robot.nv, B), order="F")
            g_batch = pin.rneaInParallel(1, self._model_pool(), Q.T, zero, zero)
            tau += g_batch.reshape(robot.nv, -1).T
        if self._null:
            tau -= g.null_damping * null_component(J, V)
        return tau

    def _workspace(self, B: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ws = self._ws.get(B)
        if ws is None:
            nv = self.robot.nv
            ws = self._ws[B] = (np.empty((B, 6, nv)), np.empty((B, 3)), np.empty((B, 3, 3)))
        return ws

    def _model_pool(self) -> pin.ModelPool:
        if self._pool is None:
            self._pool = pin.ModelPool(self.robot.model, 1)
        return self._pool


class OscController(JtPDController):
    """Operational-space control with feed-forward (module docstring, docs/modelling.md).

    Gains are per component: Kp in [1/s^2], Kd in [1/s] (the error dynamics are
    e_ddot + Kd e_dot + Kp e = 0 with an exact model). On a redundant arm the joint
    acceleration is resolved with the Moore-Penrose inverse, ``q_ddot = J^+ (a - J_dot
    q_dot) - k_n (I - J^+ J) q_dot`` and ``tau = M q_ddot + C q_dot + G`` (k_n =
    ``gains.null_damping`` in [1/s]): the self-motion is damped towards the
    minimum-norm joint velocity J^+ z_dot, the joint path of the TOPP-RA bound. On a
    square J both forms are the same torque.
    """

    law = "osc"
    needs_rates = True
    formula = (
        "tau = J^T Lambda (a - J_dot q_dot + J M^-1 C q_dot) + G(q), a = z_ddot_d + Kd "
        "(z_dot_d - J q_dot) + Kp (z_d - z); redundant: tau = M (J^+ (a - J_dot q_dot) - "
        "k_n (I - J^+ J) q_dot) + C q_dot + G(q)"
    )

    def batch_torque(self, Q, V, P_d, R_d, error=None, VD=None, AD=None):
        """The OSC torque for a batch of independent states, row by row.

        Args:
            Q, V, P_d, R_d, error: as :meth:`JtPDController.batch_torque`.
            VD: reference rates of the controlled coordinates, (B, m) [m/s, rad/s].
            AD: their derivatives, (B, m) [m/s^2, rad/s^2].

        Returns:
            Torques, (B, nv) in [N·m] or [N].
        """
        robot = self.robot
        model, data = robot.model, robot.data
        fid, nv = robot.frame_id, robot.nv
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        rows, npos = self._rows, self._pos.size
        g = self.gains
        B = Q.shape[0]
        tau = np.empty((B, nv))
        Rt = None if self.world_base else np.ascontiguousarray(robot.base_placement.rotation.T)
        zero = np.zeros(nv)
        for b in range(B):
            q, v = Q[b], V[b]
            J6 = np.reshape(pin.computeFrameJacobian(model, data, q, fid, lwa), (6, nv))
            frame = data.oMf[fid]
            p, R = frame.translation.copy(), frame.rotation.copy()
            pin.forwardKinematics(model, data, q, v, zero)
            jdv = pin.getFrameClassicalAcceleration(model, data, fid, lwa).vector.copy()
            if Rt is not None:
                J6 = np.vstack((Rt @ J6[:3], Rt @ J6[3:]))
                jdv = np.concatenate((Rt @ jdv[:3], Rt @ jdv[3:]))
                p = Rt @ (p - robot.base_placement.translation)
                R = Rt @ R
            e6 = np.empty(6)
            e6[:3] = P_d[b] - p
            e6[3:] = rotation_error_batch(R_d[b][None], R[None])[0] if npos < rows.size else 0.0
            J = J6[rows]
            if error is not None:
                error[b] = e6[rows]
            c = np.reshape(pin.nonLinearEffects(model, data, q, v), nv).copy()
            G = None
            if not self.gravity_free:
                G = np.reshape(pin.computeGeneralizedGravity(model, data, q), nv).copy()
                c = c - G
            a_cmd = AD[b] + g.kd * (VD[b] - J @ v) + g.kp * e6[rows]
            if self.redundant:
                # resolved acceleration: q_ddot = J^+ (a - J_dot v) - k_n (I - J^+ J) v
                M = pin.crba(model, data, q)
                M = np.triu(M) + np.triu(M, 1).T
                if not np.isfinite(J).all():  # a diverged run: NaN torque, flagged
                    tau[b] = np.nan
                    continue
                qdd = right_inverse(J[None], (a_cmd - jdv[rows])[None])[0]
                if self._null:
                    qdd = qdd - g.null_damping * null_component(J[None], v[None])[0]
                t = M @ qdd + c
            else:
                Minv = pin.computeMinverse(model, data, q)
                JM = J @ (np.triu(Minv) + np.triu(Minv, 1).T)
                F = np.linalg.solve(JM @ J.T, a_cmd - jdv[rows] + JM @ c)
                t = J.T @ F
            if G is not None:
                t = t + G
            tau[b] = t
        return tau


def make_controller(law: str, robot: RobotModel, task: TaskSpace, gains: Gains):
    """The controller of ``law`` (one of :data:`CONTROLLERS`).

    Raises:
        ConfigError: an unknown law.
    """
    if law == "jtpd":
        return JtPDController(robot, task, gains)
    if law == "osc":
        return OscController(robot, task, gains)
    raise ConfigError(f"controller {law!r}: choose one of {', '.join(CONTROLLERS)}")
