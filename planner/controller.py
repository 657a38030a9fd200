"""Task-space J^T-PD controller with gravity compensation (eq. 2 of the paper)::

    tau = J(q)^T ( Kp e - Kd z_dot ) + G(q),    e = z_d - z,   z_dot = J(q) q_dot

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

from .exceptions import ConfigError
from .robot import RobotModel
from .task_space import TaskSpace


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


class JtPDController:
    """Computes eq. 2 at one controller tick.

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

    def compute_torque(
        self, q: np.ndarray, v: np.ndarray, p_d: np.ndarray, R_d: np.ndarray
    ) -> np.ndarray:
        """Joint torques for the state (q, v) and the target pose (p_d, R_d).

        Args:
            q: configuration (Pinocchio, size nq).
            v: joint velocities in [rad/s] or [m/s].
            p_d: target position in the base frame in [m].
            R_d: target orientation in the base frame, 3 x 3.

        Returns:
            Torques in [N·m] or [N], size nv.
        """
        robot = self.robot
        model, data = robot.model, robot.data
        J = robot.frame_jacobian(q)[self._rows]
        M = robot.base_placement.actInv(data.oMf[robot.frame_id])
        e = np.empty(self.task.dim)
        npos = self._pos.size
        e[:npos] = (p_d - M.translation)[self._pos]
        if self._rot.size:
            e[npos:] = pin.log3(R_d @ M.rotation.T)[self._rot]
        g = self.gains
        tau = J.T @ (g.kp * e - g.kd * (J @ v))
        tau += pin.computeGeneralizedGravity(model, data, q)
        if self.redundant and g.null_damping > 0:
            N = np.eye(robot.nv) - np.linalg.pinv(J) @ J
            tau -= g.null_damping * (N @ v)
        return tau
