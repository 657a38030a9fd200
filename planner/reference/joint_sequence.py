"""A sequence of joint-space segments (``path = "joint"`` in every ``[[segment]]``, #24).

Segment i goes from the configuration of waypoint i-1 to that of waypoint i in T_i [s]:
one quintic per joint value, from (x_i-1, x_dot_i-1, 0) to (x_i, x_dot_i, 0), with
x_i = x_i-1 + (q_i (-) q_i-1) (a continuous joint the shorter way round). Where the arm
stops x_dot = 0, so the segment is straight in joint space with the quintic's
rest-to-rest timing. Through a pass-through waypoint each joint moves at the mean of the
two segments' average rates, or 0 where they go opposite ways (the heuristic of the line
sequences, :mod:`planner.reference.sequence`): the joint velocity and acceleration are
continuous there, and near it the path blends the two straight segments.

The joint-space laws take x_d, x_dot_d, x_ddot_d from :meth:`JointSequence.joints`; the
task-space laws the end-effector image (:meth:`JointSequence.evaluate`): the chart of
FK(q_d(t)) and, as in :mod:`planner.reference.joint_line`, the frame's velocity J x_dot
and classical acceleration J x_ddot + J_dot x_dot in base-frame axes, computed at each
requested time.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.model.task_space import TaskSpace
from planner.reference.joint_line import unwrap
from planner.reference.polynomial import PolynomialTrajectory
from planner.reference.sequence import Timeline, Waypoint, through_quintics


@dataclass(frozen=True)
class JointSequence(Timeline):
    """The joint values along a sequence of joint segments (module docstring).

    Attributes:
        robot: the robot model.
        task: the task space (chart of the image).
        pieces: one quintic over the joint values per segment, in its own time from 0.
        starts: start time of each segment [s]; the last entry is the end.
        stops: whether the arm stops at the end of each segment.
        dwells: the hold after each segment [s] (its waypoint's ``dwell``; zeros without).
    """

    robot: object
    task: TaskSpace
    pieces: tuple[PolynomialTrajectory, ...]
    starts: np.ndarray
    stops: tuple[bool, ...]
    dwells: np.ndarray | None = None

    @classmethod
    def create(cls, robot, task: TaskSpace, q0: np.ndarray, waypoints: Sequence[Waypoint],
               times: Sequence[float]) -> JointSequence:
        """The motion from configuration ``q0`` (nq) through the waypoints' configurations
        (``Waypoint.q``, nq) with segment durations ``times`` [s]."""
        model = robot.model
        x = [robot.dofs_from_q(np.asarray(q0, dtype=float)[None, :])[0]]
        prev = np.asarray(q0, dtype=float)
        for w in waypoints:
            x.append(x[-1] + pin.difference(model, prev, w.q))
            prev = w.q
        T = np.asarray(times, dtype=float)
        pieces = through_quintics(np.array(x), T, waypoints)
        D = np.array([float(w.dwell) for w in waypoints])  # a dwell of 0 adds nothing
        return cls(robot, task, pieces, np.r_[0.0, np.cumsum(T + D)],
                   tuple(w.stop for w in waypoints), D)

    def joints(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        """Joint values [rad, m] (or their rates) at times ``t`` [s], (len(t), nv); held at
        the end after the last segment (rates zero)."""
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.searchsorted(self.starts, t_arr, side="right") - 1, 0,
                    len(self.pieces) - 1)
        out = np.empty((t_arr.size, self.robot.nv))
        for i, piece in enumerate(self.pieces):
            rows = k == i
            if rows.any():
                out[rows] = piece.evaluate(t_arr[rows] - self.starts[i], derivative)
        if derivative:
            out[t_arr >= self.duration] = 0.0
        return out

    def evaluate(self, t: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """The end-effector image at times ``t`` [s]: chart coordinates (derivative 0) or
        [linear; angular] velocity and acceleration in base-frame axes (1, 2); (6,) or
        (len(t), 6)."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        robot = self.robot
        model, data, fid = robot.model, robot.data, robot.frame_id
        base = robot.base_placement
        Rt = base.rotation.T
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        x, xd, xdd = self.joints(ts), self.joints(ts, 1), self.joints(ts, 2)
        out = np.empty((ts.size, 6))
        euclidean = robot.nq == robot.nv
        for k in range(ts.size):
            q = x[k] if euclidean else robot.q_from_dofs(x[k])
            if derivative == 0:
                pin.framesForwardKinematics(model, data, q)
                pose = base.actInv(data.oMf[fid])
                out[k, :3] = pose.translation
                out[k, 3:] = pin.log3(pose.rotation @ self.task.R0.T)
                continue
            pin.forwardKinematics(model, data, q, xd[k], xdd[k])
            m = (pin.getFrameVelocity(model, data, fid, lwa) if derivative == 1
                 else pin.getFrameClassicalAcceleration(model, data, fid, lwa))
            out[k] = np.r_[Rt @ m.linear, Rt @ m.angular]
        if derivative == 0:
            out[:, 3:] = self.task.rho0 + unwrap(out[:, 3:])
        return out[0] if np.ndim(t) == 0 else out

    def format(self, task: TaskSpace, digits: int = 4) -> list[str]:
        """One line per segment: its time span and end joint values."""
        lines = []
        for i, piece in enumerate(self.pieces):
            end = ", ".join(f"{v:.{digits}f}" for v in piece.evaluate(piece.duration))
            how = "stop" if self.stops[i] else "through"
            hold = ""
            if self.dwells is not None and self.dwells[i] > 0.0:
                hold = f"; holds {self.dwells[i]:.4f} s to {self.starts[i + 1]:.4f} s"
            lines.append(f"segment {i + 1} ({how}) {self.starts[i]:.4f} to "
                         f"{self.ends[i]:.4f} s: joint path to [{end}]{hold}")
        return lines
