"""Joint-space laws on the IK joint reference: joint PD with gravity compensation (``jpd``)
and computed torque (``ctc``), written out in docs/modelling.md::

    jpd:  tau = Kp (q_d - q) + Kd (qd_d - qd) + g(q)
    ctc:  tau = M(q) (qdd_d + Kd (qd_d - qd) + Kp (q_d - q)) + c(q, qd) + g(q)

The joint reference follows the Cartesian line of the task: q_d(t) = q(s(t)) with q(s)
the continuous IK branch from q0 (:func:`planner.reference.topp.joint_path`, a cubic
spline through 1001 IK points), or with ``path = "joint"`` the straight joint path
q0 (+) s (goal_q (-) q0) (:func:`planner.reference.topp.straight_joint_path`, no IK), and
s(t) the reference's timing (poly or topp,
:meth:`planner.reference.pose.PoseReference.path_parameter`); by the chain rule
qd_d = q'(s) s_dot and qdd_d = q''(s) s_dot^2 + q'(s) s_ddot. jpd gains are per joint in
[N·m/rad] and [N·m·s/rad] ([N/m], [N·s/m] for a prismatic joint); ctc gains in [1/s^2]
and [1/s] (the joint error obeys e_ddot + Kd e_dot + Kp e = 0 with an exact model). The
task error z_d - z is measured as for every law (the arrival test).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from planner.control.base import Controller, Gains
from planner.control.common import rotation_error_batch
from planner.core.exceptions import ConfigError, InputError, option
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace

PATH_POINTS = 1001  # IK points of the joint reference (cubic spline between)


class JointSpaceController(Controller):
    """What jpd and ctc share: the joint path, the joint reference feed, the task error.

    Raises:
        ConfigError: no problem to take the path from, or a reference with non-zero
            boundary rates (the joint reference follows the straight line only), or the
            IK of the line does not converge.
    """

    space = "joint"
    units: tuple[str, str]

    def __init__(self, robot: RobotModel, task: TaskSpace, gains: Gains, problem=None):
        super().__init__(robot, task, gains, problem)
        if gains.kp.size != robot.nv:
            raise ConfigError(f"{option('controller')} {self.law} needs {robot.nv} joint gains, "
                              f"got {gains.kp.size}")
        if problem is None:
            raise ConfigError(f"{option('controller')} {self.law} needs the planning problem "
                              "for its joint reference")
        from planner.reference.topp import joint_path

        waypoints = getattr(problem, "waypoints", ())
        if waypoints and waypoints[0].path != "joint":
            raise ConfigError(f"{option('controller')} {self.law} follows joint segments of "
                              "a sequence only; set path = \"joint\" in every [[segment]] "
                              f"(no --via), or use {option('controller')} jtpd or osc")
        try:  # a joint sequence brings its own joint reference (JointSequence.joints)
            self.path = None if waypoints else joint_path(problem, PATH_POINTS)
        except ConfigError as exc:
            raise ConfigError(f"{option('controller')} {self.law} follows the straight "
                              f"line with a rest-to-rest timing: {exc}") from None
        except InputError as exc:
            raise ConfigError(f"{option('controller')} {self.law} needs the joint path of "
                              f"the line: {exc}") from None
        self._rows = task.indices
        self._pos = task.indices[task.position_mask]
        self._euclidean = robot.nq == robot.nv

    def feed(self, reference, dt: float, n: int) -> dict[str, np.ndarray]:
        """``q_d`` (n, nq) as Pinocchio configurations, ``qd_d`` (n, nv) [rad/s, m/s] and,
        for ctc, ``qdd_d`` (n, nv) [rad/s^2, m/s^2] at t = 0, dt, ..., (n - 1) dt."""
        t = np.arange(n) * dt
        motion = reference.line
        if hasattr(motion, "joints"):  # a sequence of joint segments
            x, x1 = motion.joints(t), motion.joints(t, 1)
            s = sd = None
        else:
            s = np.clip(reference.path_parameter(t, 0), 0.0, 1.0)
            sd = reference.path_parameter(t, 1)
            x, x1 = self.path(s, 0), self.path(s, 1)
        if self._euclidean:
            q_d = np.ascontiguousarray(x)
        else:
            q_d = np.array([self.robot.q_from_dofs(row) for row in x])
        end = min(int(np.searchsorted(t, reference.duration)), n)  # first tick at/after T
        out = {"q_d": q_d, "qd_d": x1 if s is None else x1 * sd[:, None]}
        if "qdd_d" in self.feeds and s is None:
            out["qdd_d"] = motion.joints(t, 2)
        elif "qdd_d" in self.feeds:
            sdd = reference.path_parameter(t, 2)
            out["qdd_d"] = self.path(s, 2) * (sd * sd)[:, None] + x1 * sdd[:, None]
        for name in ("qd_d", "qdd_d"):  # at rest from T on, as PoseReference.rates
            if name in out:
                out[name][end:] = 0.0
        return out

    def joint_error(self, Q: np.ndarray, Q_d: np.ndarray) -> np.ndarray:
        """q_d - q per row, (B, nv) (``pinocchio.difference`` for continuous joints)."""
        if self._euclidean:
            return Q_d - Q
        model = self.robot.model
        return np.array([pin.difference(model, q, qd) for q, qd in zip(Q, Q_d, strict=True)])

    def task_error(self, Q, P_d, R_d, error) -> None:
        """Fill ``error`` (B, m) with z_d - z on the controlled rows, if given."""
        if error is None:
            return
        robot = self.robot
        model, data, fid = robot.model, robot.data, robot.frame_id
        B = Q.shape[0]
        P, R = np.empty((B, 3)), np.empty((B, 3, 3))
        for b in range(B):
            pin.framesForwardKinematics(model, data, Q[b])
            P[b] = data.oMf[fid].translation
            R[b] = data.oMf[fid].rotation
        if not self.world_base:
            base = robot.base_placement
            Rt = np.ascontiguousarray(base.rotation.T)
            P = np.matmul(P - base.translation, Rt.T)
            R = np.matmul(Rt, R)
        E = np.empty((B, 6))
        np.subtract(P_d, P, out=E[:, :3])
        E[:, 3:] = rotation_error_batch(R_d, R) if self._pos.size < self._rows.size else 0.0
        error[:] = E[:, self._rows]

    def kernel_parameters(self) -> dict:
        return {"kp": self.gains.kp, "kd": self.gains.kd, "null_damping": 0.0}

    def _plain_errors(self, model, data, q, v, feed):
        """(e, e_dot) plainly, for the oracle."""
        e = pin.difference(model, q, feed["q_d"])
        return e, feed["qd_d"] - v


class JointPDController(JointSpaceController):
    """Joint PD with gravity compensation (``jpd``, module docstring)."""

    law = "jpd"
    units = ("N·m/rad, N/m", "N·m·s/rad, N·s/m")
    feeds = ("q_d", "qd_d")
    formula = "tau = Kp (q_d - q) + Kd (qd_d - q_dot) + G(q)"

    def batch_torque(self, Q, V, P_d, R_d, error=None, feed=None):
        self.task_error(Q, P_d, R_d, error)
        g = self.gains
        tau = g.kp * self.joint_error(Q, feed["q_d"]) + g.kd * (feed["qd_d"] - V)
        if not self.gravity_free:
            zero = np.zeros((self.robot.nv, Q.shape[0]), order="F")
            G = pin.rneaInParallel(1, self._model_pool(), Q.T, zero, zero)
            tau += G.reshape(self.robot.nv, -1).T
        return tau

    def oracle_torque(self, model, data, q, v, p_d, R_d, feed):
        """Kp (q_d - q) + Kd (qd_d - v) + G(q), G by ``computeGeneralizedGravity``."""
        e, ed = self._plain_errors(model, data, q, v, feed)
        g = self.gains
        return g.kp * e + g.kd * ed + pin.computeGeneralizedGravity(model, data, q)


class ComputedTorqueController(JointSpaceController):
    """Computed torque (``ctc``, module docstring): the inverse dynamics (RNEA) of the
    commanded joint acceleration qdd_d + Kd e_dot + Kp e."""

    law = "ctc"
    units = ("1/s^2", "1/s")
    feeds = ("q_d", "qd_d", "qdd_d")
    formula = "tau = M(q) (qdd_d + Kd (qd_d - q_dot) + Kp (q_d - q)) + C(q, q_dot) q_dot + G(q)"

    def batch_torque(self, Q, V, P_d, R_d, error=None, feed=None):
        self.task_error(Q, P_d, R_d, error)
        g = self.gains
        A = feed["qdd_d"] + g.kd * (feed["qd_d"] - V) + g.kp * self.joint_error(Q, feed["q_d"])
        tau = pin.rneaInParallel(1, self._model_pool(), Q.T, V.T, A.T)
        return np.ascontiguousarray(tau.reshape(self.robot.nv, -1).T)

    def oracle_torque(self, model, data, q, v, p_d, R_d, feed):
        """M a + nonLinearEffects(q, v), M by CRBA (symmetrised), a the commanded
        acceleration."""
        e, ed = self._plain_errors(model, data, q, v, feed)
        g = self.gains
        a = feed["qdd_d"] + g.kd * ed + g.kp * e
        M = pin.crba(model, data, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        return M @ a + pin.nonLinearEffects(model, data, q, v)

