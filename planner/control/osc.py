"""Operational-space control with feed-forward (``osc``, docs/modelling.md)::

    a_cmd = z_ddot_d + Kd (z_dot_d - J q_dot) + Kp e
    F     = Lambda (a_cmd - J_dot q_dot + J M^-1 c),   Lambda = (J M^-1 J^T)^-1
    tau   = J^T F + G(q)                                  (m = nv)
    tau   = M (J^+ (a_cmd - J_dot q_dot) - k_n (I - J^+ J) q_dot) + c + G   (m < nv)

with c = C(q, q_dot) q_dot the Coriolis and centrifugal torques; with an exact model the
task error then obeys e_ddot + Kd e_dot + Kp e = 0 (Kp in [1/s^2], Kd in [1/s]).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from planner.control.base import Controller, Gains, plain_frame
from planner.control.common import null_component, right_inverse, rotation_error_batch
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace


class OscController(Controller):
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
    units = ("1/s^2", "1/s")
    feeds = ("zd_d", "zdd_d")
    formula = (
        "tau = J^T Lambda (a - J_dot q_dot + J M^-1 C q_dot) + G(q), a = z_ddot_d + Kd "
        "(z_dot_d - J q_dot) + Kp (z_d - z); redundant: tau = M (J^+ (a - J_dot q_dot) - "
        "k_n (I - J^+ J) q_dot) + C q_dot + G(q)"
    )

    def __init__(self, robot: RobotModel, task: TaskSpace, gains: Gains, problem=None):
        super().__init__(robot, task, gains, problem)
        self._rows = task.indices
        self._pos = task.indices[task.position_mask]
        self._null = self.redundant and gains.null_damping > 0

    def feed(self, reference, dt: float, n: int) -> dict[str, np.ndarray]:
        """The reference rates of the controlled coordinates: ``zd_d`` (n, m) in [m/s,
        rad/s] and ``zdd_d`` (n, m) in [m/s^2, rad/s^2] (:meth:`PoseReference.rates`)."""
        vel, acc = reference.rates(dt, n)
        return {"zd_d": vel, "zdd_d": acc}

    def batch_torque(self, Q, V, P_d, R_d, error=None, feed=None):
        """The OSC torque for a batch of independent states, row by row.

        Args:
            Q, V, P_d, R_d, error: as :meth:`Controller.batch_torque`.
            feed: ``zd_d``, the reference rates of the controlled coordinates, (B, m)
                [m/s, rad/s], and ``zdd_d``, their derivatives, (B, m) [m/s^2, rad/s^2].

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
        VD, AD = feed["zd_d"], feed["zdd_d"]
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

    def kernel_parameters(self) -> dict:
        g = self.gains
        return {"kp": g.kp, "kd": g.kd,
                "null_damping": float(g.null_damping if self._null else 0.0)}

    def oracle_torque(self, model, data, q, v, p_d, R_d, feed):
        """The OSC law plainly (docs/modelling.md): a = zdd_d + Kd (zd_d - J v) + Kp e;
        square J: tau = J^T Lambda (a - Jdot v + J M^-1 C v) + G with Lambda = (J M^-1
        J^T)^-1 by explicit inverses; redundant: tau = M (J^+ (a - Jdot v) - k_n (I -
        J^+ J) v) + C v + G with numpy.linalg.pinv. Jdot v from finite differences of J
        along v would be a third route; here it is Pinocchio's classical acceleration at
        zero joint acceleration."""
        robot, rows, g = self.robot, self.task.indices, self.gains
        nv = robot.nv
        J6, p, R = plain_frame(robot, model, data, q)
        J = J6[rows]
        e = np.concatenate([p_d - p, pin.log3(R_d @ R.T)])[rows]
        pin.forwardKinematics(model, data, q, v, np.zeros(nv))
        a6 = pin.getFrameClassicalAcceleration(model, data, robot.frame_id,
                                               pin.LOCAL_WORLD_ALIGNED).vector
        Rt = robot.base_placement.rotation.T
        jdv = np.concatenate([Rt @ a6[:3], Rt @ a6[3:]])[rows]
        G = pin.computeGeneralizedGravity(model, data, q).copy()
        Cv = pin.nonLinearEffects(model, data, q, v).copy() - G
        M = pin.crba(model, data, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        a = feed["zdd_d"] + g.kd * (feed["zd_d"] - J @ v) + g.kp * e
        if nv > len(rows):
            Jp = np.linalg.pinv(J)
            qdd = Jp @ (a - jdv) - g.null_damping * ((np.eye(nv) - Jp @ J) @ v)
            return M @ qdd + Cv + G
        Minv = np.linalg.inv(M)
        Lam = np.linalg.inv(J @ Minv @ J.T)
        return J.T @ Lam @ (a - jdv + J @ Minv @ Cv) + G
