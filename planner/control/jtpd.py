"""J^T-PD with gravity compensation, eq. 2 of the paper (``jtpd``)::

    tau = J(q)^T ( Kp e - Kd z_dot ) + G(q),    e = z_d - z,   z_dot = J(q) q_dot

e stacks the position error p_d - p in [m] and the orientation error log3(R_d R^T) in
[rad] over the controlled components; Kp in [N/m] and [N·m/rad], Kd in [N·s/m] and
[N·m·s/rad]. For a redundant arm (more DOF than controlled components) the controller
leaves the null space of J undamped, so an optional null-space damping term
``- d_null (I - J^+ J) q_dot`` is added; it does no work in the controlled directions.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from planner.control.base import Controller, Gains, plain_frame
from planner.control.common import null_component, rotation_error_batch
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace


class JtPDController(Controller):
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

    def __init__(self, robot: RobotModel, task: TaskSpace, gains: Gains, problem=None):
        super().__init__(robot, task, gains, problem)
        self._rows = task.indices
        self._rot = task.indices[~task.position_mask] - 3
        self._pos = task.indices[task.position_mask]
        self._null = self.redundant and gains.null_damping > 0
        self._all_rows = task.dim == 6
        self._ws: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    law = "jtpd"
    units = ("N/m, N·m/rad", "N·s/m, N·m·s/rad")
    formula = "tau = J^T (Kp (z_d - z) - Kd z_dot) + G(q)"

    def batch_torque(
        self,
        Q: np.ndarray,
        V: np.ndarray,
        P_d: np.ndarray,
        R_d: np.ndarray,
        error: np.ndarray | None = None,
        feed=None,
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
            feed: unused (the law needs the target pose only).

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

    def kernel_parameters(self) -> dict:
        g = self.gains
        return {"kp": g.kp, "kd": g.kd,
                "null_damping": float(g.null_damping if self._null else 0.0)}

    def oracle_torque(self, model, data, q, v, p_d, R_d, feed):
        """Eq. 2 plainly: J^T (Kp e - Kd J v) + G(q) [- d (I - J^+ J) v] with
        ``pinocchio.log3`` and ``numpy.linalg.pinv``."""
        rows, g = self.task.indices, self.gains
        J, p, R = plain_frame(self.robot, model, data, q)
        J = J[rows]
        e = np.concatenate([p_d - p, pin.log3(R_d @ R.T)])[rows]
        tau = J.T @ (g.kp * e - g.kd * (J @ v)) + pin.computeGeneralizedGravity(model, data, q)
        if self.robot.nv > len(rows) and g.null_damping > 0:
            tau = tau - g.null_damping * ((np.eye(self.robot.nv) - np.linalg.pinv(J) @ J) @ v)
        return tau
