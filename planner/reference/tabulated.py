"""A given joint trajectory as the reference of the closed loop (``--check-robust`` of a
user's trajectory file, docs/robustness.md).

The samples (t_k, q_k[, q̇_k]) are joined by a cubic spline per joint: Hermite through
the velocities when the file has them (C¹), else the not-a-knot cubic spline (C²). After
the last sample the reference holds its last position at rest. What each law reads:

- the joint laws (jpd, ctc): q_d(t), q̇_d(t) and q̈_d(t) of the spline (:meth:`joints`);
- the task-space laws: the pose of the end-effector frame along it, as chart coordinates
  (:meth:`evaluate` with derivative 0), and as rates the frame's velocity and classical
  acceleration in the base frame, [linear; angular] (derivatives 1 and 2): J(q) q̇ and
  J(q) q̈ + J̇(q, q̇) q̇, the angular parts being the angular velocity and acceleration
  the feed-forward of ``osc`` expects.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


class JointTrajectoryMotion:
    """The motion of a joint trajectory (module docstring), what
    :class:`~planner.reference.pose.PoseReference` holds as its ``line``.

    Args:
        robot: the robot (:class:`~planner.model.robot.RobotModel`).
        task: its task space (the chart of the coordinates).
        t: sample times [s], from 0, strictly increasing, (N,).
        q: joint positions per DOF [rad or m], (N, nv).
        v: joint velocities [rad/s or m/s], (N, nv), or None.
    """

    def __init__(self, robot, task, t, q, v=None):
        from scipy.interpolate import CubicHermiteSpline, CubicSpline

        t = np.asarray(t, dtype=float)
        q = np.asarray(q, dtype=float)
        self.robot, self.task = robot, task
        self.spline = (CubicSpline(t, q, axis=0) if v is None
                       else CubicHermiteSpline(t, q, np.asarray(v, dtype=float), axis=0))
        self.duration = float(t[-1])
        self._data = robot.model.createData()
        self._memo: dict = {}

    def joints(self, t, derivative: int = 0) -> np.ndarray:
        """q_d [rad or m] (derivative 0), q̇_d or q̈_d per DOF at times ``t`` [s], (N, nv);
        held at rest after the last sample."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.asarray(self.spline(np.clip(t, 0.0, self.duration), derivative))
        if derivative:
            out = out.copy()
            out[t >= self.duration] = 0.0
        return out.reshape(len(t), -1)

    def evaluate(self, t, derivative: int = 0) -> np.ndarray:
        """The six chart coordinates of the frame's pose [m, rad] (derivative 0), or its
        velocity [m/s, rad/s] (1) or classical acceleration [m/s², rad/s²] (2) in the
        base frame, at times ``t`` [s], (N, 6)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        key = (derivative, t.size, float(t[0]) if t.size else 0.0, float(t[-1]) if t.size else 0.0)
        if key not in self._memo:
            self._memo[key] = self._evaluate(t, derivative)
        return self._memo[key].copy()

    def _evaluate(self, t: np.ndarray, derivative: int) -> np.ndarray:
        robot, task, data = self.robot, self.task, self._data
        model, fid = robot.model, robot.frame_id
        Q = self.joints(t, 0)
        V = self.joints(t, 1) if derivative else None
        A = self.joints(t, 2) if derivative == 2 else None
        turned = robot.base_frame != "world"
        Rt = robot.base_placement.rotation.T
        out = np.empty((len(t), 6))
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for k in range(len(t)):
            q = robot.q_from_dofs(Q[k])
            if derivative == 0:
                pin.framesForwardKinematics(model, data, q)
                out[k] = task.coordinates(robot.base_placement.actInv(data.oMf[fid]))
                continue
            if derivative == 1:
                J = pin.computeFrameJacobian(model, data, q, fid, lwa).reshape(6, -1)
                row = J @ V[k]
            else:
                pin.forwardKinematics(model, data, q, V[k], A[k])
                pin.updateFramePlacements(model, data)
                acc = pin.getFrameClassicalAcceleration(model, data, fid, lwa)
                row = np.concatenate([acc.linear, acc.angular])
            out[k] = np.concatenate([Rt @ row[:3], Rt @ row[3:]]) if turned else row
        return out
