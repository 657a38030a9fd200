"""The joint-space move (``path = "joint"``): its timing and its end-effector image.

The joint path is straight in joint space, q(s) = q0 (+) s (qf (-) q0), s in [0, 1]
(:func:`planner.reference.topp.straight_joint_path`); in the robot's joint values
x(s) = x0 + s d, so x'(s) = d and x''(s) = 0. The joint-space laws track
q_d(t) = q(s(t)) directly. The task-space laws track its image, the end-effector pose
along it, z(s) = chart(FK(q(s))) in the chart of :mod:`planner.model.task_space`, with
the rates the controllers take:

    velocity per unit s        V(s) = J(q(s)) d                      [m, rad]
    acceleration per unit s^2  A(s) = J_dot(q(s), d) d               [m, rad]
    z_dot = V s_dot,  z_ddot = V s_ddot + A s_dot^2

V and A are the frame's spatial velocity and classical acceleration (base-frame axes)
of the motion (q(s), q' = d, q'' = 0), from Pinocchio's forward kinematics; their
rotation rows are the angular velocity and acceleration of R_d (not the chart's
derivatives: along a joint path the rotation axis turns). z, V and A are tabulated on
:data:`IMAGE_POINTS` points of s once per problem and interpolated by not-a-knot cubic
splines (:class:`planner.reference.spline.CubicPath`, NumPy; ``scipy.interpolate`` is not
imported on a plan's path).
The orientation chart is unwrapped along s (a rotation vector of length above pi is
kept rather than folded), so R_d(s) = exp3(rho(s) - rho0) R0 is continuous.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from planner.model.task_space import TaskSpace
from planner.reference.polynomial import PolynomialTrajectory
from planner.reference.spline import CubicPath

if TYPE_CHECKING:  # toppra loads only when a joint path is built
    from planner.reference.topp import JointPath

IMAGE_POINTS = 1001  # grid points of s on which the image is tabulated


@dataclass(frozen=True)
class UnitPolynomial:
    """The ``poly`` timing of a joint move: s(t) the rest-to-rest cubic or quintic from 0
    to 1 in ``duration`` [s] (clamped to [0, T])."""

    order: int
    duration: float

    def evaluate(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        """s [-], s_dot [1/s] or s_ddot [1/s^2] at times ``t`` [s], (len(t),)."""
        unit = PolynomialTrajectory.from_boundary(self.order, self.duration, [0.0], [1.0])
        out = unit.evaluate(np.atleast_1d(np.asarray(t, dtype=float)), derivative)[:, 0]
        if derivative:
            out = np.where(np.atleast_1d(t) >= self.duration, 0.0, out)
        return out

    def parameters(self) -> dict:
        """No shape parameters."""
        return {}


def unwrap(w: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3) made continuous along the rows: each row is the rotation
    vector of the same rotation closest to the previous row."""
    out = w.copy()
    for k in range(1, len(out)):
        angle = np.linalg.norm(out[k])
        if angle < 1e-9:
            continue
        axis = out[k] / angle
        candidates = [out[k] + j * 2.0 * np.pi * axis for j in (-1, 0, 1)]
        out[k] = min(candidates, key=lambda c: float(np.linalg.norm(c - out[k - 1])))
    return out


@dataclass(frozen=True)
class JointImage:
    """The end-effector image of a joint path (module docstring), tabulated over s.

    Attributes:
        path: the joint path (joint values along s).
        s: grid of s [-], (N,).
        z: chart coordinates (N, 6) [m, rad].
        V: velocity per unit s (N, 6), [linear; angular] in base-frame axes [m, rad].
        A: acceleration per unit s^2 (N, 6) [m, rad].
    """

    path: JointPath
    s: np.ndarray
    z: np.ndarray
    V: np.ndarray
    A: np.ndarray

    @classmethod
    def create(cls, robot, task: TaskSpace, path: JointPath,
               n_points: int = IMAGE_POINTS) -> JointImage:
        """Tabulate the image of ``path`` on ``n_points`` uniform points of s."""
        model, data, fid = robot.model, robot.data, robot.frame_id
        base = robot.base_placement
        Rt = base.rotation.T
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        s = np.linspace(0.0, 1.0, n_points)
        x, dx, ddx = path(s, 0), path(s, 1), path(s, 2)
        P, W = np.empty((n_points, 3)), np.empty((n_points, 3))
        V, A = np.empty((n_points, 6)), np.empty((n_points, 6))
        for k in range(n_points):
            q = robot.q_from_dofs(x[k])
            pin.forwardKinematics(model, data, q, dx[k], ddx[k])
            pin.updateFramePlacements(model, data)
            pose = base.actInv(data.oMf[fid])
            P[k] = pose.translation
            W[k] = pin.log3(pose.rotation @ task.R0.T)
            vel = pin.getFrameVelocity(model, data, fid, lwa)
            acc = pin.getFrameClassicalAcceleration(model, data, fid, lwa)
            V[k] = np.r_[Rt @ vel.linear, Rt @ vel.angular]
            A[k] = np.r_[Rt @ acc.linear, Rt @ acc.angular]
        z = np.hstack([P, task.rho0 + unwrap(W)])
        return cls(path, s, z, V, A)

    def __post_init__(self) -> None:
        for name in ("z", "V", "A"):
            object.__setattr__(self, f"_{name}", CubicPath(self.s, getattr(self, name)))

    def at(self, s: np.ndarray, name: str) -> np.ndarray:
        """``z``, ``V`` or ``A`` at path parameters ``s`` (clamped to [0, 1]), (len(s), 6)."""
        return self.__dict__[f"_{name}"](np.clip(np.atleast_1d(s), 0.0, 1.0))


@dataclass(frozen=True)
class JointLine:
    """The six chart coordinates of a joint move in time, with the interface of
    :class:`planner.reference.polynomial.PolynomialTrajectory` that references use:
    derivative 0 is z(s(t)); derivatives 1 and 2 are the velocity V s_dot and the
    acceleration V s_ddot + A s_dot^2 (angular rows: angular velocity and acceleration).

    Attributes:
        image: the tabulated image of the joint path.
        timing: s(t): :class:`UnitPolynomial` or :class:`planner.reference.timing.SmoothedTopp`.
    """

    image: JointImage
    timing: object

    @property
    def duration(self) -> float:
        """T_f in [s]."""
        return float(self.timing.duration)

    def evaluate(self, t: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """Coordinates (or rates) at times ``t`` [s]: (6,) or (len(t), 6)."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        s = self.timing.evaluate(ts, 0)
        if derivative == 0:
            out = self.image.at(s, "z")
        else:
            sd = self.timing.evaluate(ts, 1)[:, None]
            V = self.image.at(s, "V")
            if derivative == 1:
                out = V * sd
            else:
                sdd = self.timing.evaluate(ts, 2)[:, None]
                out = V * sdd + self.image.at(s, "A") * sd * sd
        return out[0] if np.ndim(t) == 0 else out

    def format(self, task: TaskSpace, digits: int = 4) -> list[str]:
        """The joint path and the end values of the controlled components."""
        path = self.image.path
        q0 = ", ".join(f"{v:.{digits}f}" for v in path.q[0])
        d = ", ".join(f"{v:.{digits}f}" for v in path(0.0, 1))
        end = self.image.z[-1][task.indices]
        values = ", ".join(f"{c} {x:.{digits}f}" for c, x in
                           zip(task.components, end, strict=True))
        return [f"q = [{q0}] + s(t) [{d}] (straight in joint space)",
                f"end effector: the image of q(s), ending at {values}"]
