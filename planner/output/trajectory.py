"""The simulated joint trajectory of a plan, for robot software: CSV or ROS JSON.

Both forms hold one point per controller tick t_k = k / rate over [0, T_f + settle]
(the whole recorded rollout, settle phase included), with per joint

* q: position in [rad] or [m] (continuous joints unwrapped),
* q̇: velocity in [rad/s] or [m/s],
* q̈: acceleration in [rad/s²] or [m/s²],
* τ: the controller's torque in [N·m] or [N], held on [t_k, t_k+1).

q̈ is the plant's forward dynamics at the sample, ``ABA(q_k, q̇_k, τ_k)`` (Pinocchio's
articulated-body algorithm on the planning model, gravity included): the plant's
acceleration just after tick k, where the torque τ_k takes over (the first stage of the
simulator's Heun or RK4 step). With ``integrator = "euler"`` and one substep per tick it is the
acceleration the step applies, so it equals the forward difference
(q̇_{k+1} - q̇_k) * rate to rounding; with Heun or RK4 that difference is the period's mean
acceleration, within O(1 / rate) of it.

``.csv``: a header row of column names with units, then one row per tick:
``t [s]``, ``q_J [rad]`` for every joint J, then ``qd_J``, ``qdd_J``, ``tau_J``.
Numbers are written with full double precision (shortest round-trip form).

``.json``: the layout of a ROS 2 ``trajectory_msgs/msg/JointTrajectory``: ``header``
(zero stamp, empty frame_id), ``joint_names`` and ``points``, each with ``positions``,
``velocities``, ``accelerations``, ``effort`` and ``time_from_start`` as
``{sec, nanosec}`` (from the tick index and the rate, rounded to the nanosecond).
Non-finite numbers (only after a divergence) are written as ``null``.

See ``docs/result-json.md`` ("Joint trajectory").
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from planner.core.exceptions import ConfigError

if TYPE_CHECKING:
    from planner.output.result import PlanResult

FORMATS = (".csv", ".json")  # written here; .mcap, .db3 and .yaml by ros2.py
ROS_FORMATS = (".mcap", ".db3", ".yaml")


@dataclass(frozen=True)
class JointTrajectory:
    """Joint samples of a plan at every controller tick.

    Attributes:
        joint_names: joint of each column.
        units: "rad" or "m" per joint (positions; derivatives add "/s", "/s^2").
        rate: controller rate in [Hz].
        t: tick times in [s], (N,).
        q: positions in [rad] or [m], (N, n).
        v: velocities in [rad/s] or [m/s], (N, n).
        a: accelerations ABA(q, v, tau) in [rad/s²] or [m/s²], (N, n).
        tau: controller torques in [N·m] or [N], (N, n).
    """

    joint_names: tuple[str, ...]
    units: tuple[str, ...]
    rate: float
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray

    def time_from_start(self, k: int) -> tuple[int, int]:
        """(sec, nanosec) of tick ``k``, from k and the rate, rounded to 1 ns."""
        ns = round(k * 1e9 / self.rate)
        return ns // 1_000_000_000, ns % 1_000_000_000


def joint_units(result: PlanResult) -> tuple[str, ...]:
    """'rad' or 'm' for each degree of freedom of ``result``."""
    robot = result.plan.problem.robot
    kinds = robot.joint_axes(robot.q_from_dofs(result.plan.q0_dofs))
    return tuple("m" if kind == "prismatic" else "rad" for kind, _ in kinds)


def accelerations(result: PlanResult) -> np.ndarray:
    """Joint accelerations ABA(q_k, q̇_k, τ_k) at every tick in [rad/s²] or [m/s²], (N, n).

    Rows whose state or torque is not finite (after a divergence) are NaN.
    """
    robot = result.plan.problem.robot
    model = robot.model
    data = model.createData()
    out = np.full(result.v.shape, np.nan)
    for k in range(len(result.t)):
        q, v, tau = result.q[k], result.v[k], result.tau[k]
        if np.isfinite(q).all() and np.isfinite(v).all() and np.isfinite(tau).all():
            out[k] = pin.aba(model, data, robot.q_from_dofs(q), v, tau)
    return out


def joint_trajectory(result: PlanResult) -> JointTrajectory:
    """The samples of ``result`` with their accelerations, joint names and units."""
    return JointTrajectory(
        joint_names=tuple(result.joint_names),
        units=joint_units(result),
        rate=float(result.plan.problem.settings.rate),
        t=np.asarray(result.t, dtype=float),
        q=np.asarray(result.q, dtype=float),
        v=np.asarray(result.v, dtype=float),
        a=accelerations(result),
        tau=np.asarray(result.tau, dtype=float),
    )


def csv_header(traj: JointTrajectory) -> list[str]:
    """Column names with units: t, then q, qd, qdd and tau of every joint."""
    effort = {"rad": "N*m", "m": "N"}
    cols = ["t [s]"]
    cols += [f"q_{j} [{u}]" for j, u in zip(traj.joint_names, traj.units, strict=True)]
    cols += [f"qd_{j} [{u}/s]" for j, u in zip(traj.joint_names, traj.units, strict=True)]
    cols += [f"qdd_{j} [{u}/s^2]" for j, u in zip(traj.joint_names, traj.units, strict=True)]
    cols += [f"tau_{j} [{effort[u]}]" for j, u in zip(traj.joint_names, traj.units, strict=True)]
    return cols


def to_csv(traj: JointTrajectory) -> str:
    """CSV text: the header row, then one row per tick."""
    lines = [",".join(csv_header(traj))]
    table = np.column_stack((traj.t, traj.q, traj.v, traj.a, traj.tau))
    for row in table:
        lines.append(",".join(repr(float(x)) for x in row))
    return "\n".join(lines) + "\n"


def _list(a: np.ndarray) -> list[float | None]:
    return [float(x) if math.isfinite(x) else None for x in a]


def to_ros_dict(traj: JointTrajectory) -> dict[str, Any]:
    """Plain data in the layout of a ROS 2 ``trajectory_msgs/msg/JointTrajectory``."""
    points = []
    for k in range(len(traj.t)):
        sec, nanosec = traj.time_from_start(k)
        points.append({
            "positions": _list(traj.q[k]),
            "velocities": _list(traj.v[k]),
            "accelerations": _list(traj.a[k]),
            "effort": _list(traj.tau[k]),
            "time_from_start": {"sec": sec, "nanosec": nanosec},
        })
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "joint_names": list(traj.joint_names),
        "points": points,
    }


def to_ros_json(traj: JointTrajectory) -> str:
    """JSON text of :func:`to_ros_dict`, one point per line."""
    msg = to_ros_dict(traj)
    head = {k: v for k, v in msg.items() if k != "points"}
    body = ",\n  ".join(json.dumps(p, allow_nan=False) for p in msg["points"])
    text = json.dumps(head, allow_nan=False)[:-1]
    return f'{text}, "points": [\n  {body}\n]}}\n'


def trajectory_format(path: str | os.PathLike, what: str = "trajectory") -> str:
    """The format (".csv", ".json", ".mcap", ".db3" or ".yaml") named by the suffix of
    ``path``; for a rosbag2 (.mcap, .db3) the rosbags package is checked for too.

    Raises:
        ConfigError: another suffix, or rosbags missing for a rosbag2.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS + ROS_FORMATS:
        raise ConfigError(
            f"{what} file '{path}' must end in .csv, .json, .mcap, .db3 or .yaml (the "
            "format is taken from the suffix)"
        )
    if suffix in (".mcap", ".db3"):
        from planner.output.ros2 import require_rosbags

        require_rosbags()
    return suffix


def export_trajectory(result: PlanResult, path: str | os.PathLike) -> Path:
    """Write the joint trajectory of ``result`` to ``path`` atomically: CSV for a
    ``.csv`` name, ROS JointTrajectory JSON for ``.json``; a rosbag2 for ``.mcap`` or
    ``.db3`` and a FollowJointTrajectory goal for ``.yaml`` (:mod:`.ros2`).

    Raises:
        ConfigError: another suffix, or the file cannot be written (any earlier
            file is left unchanged).
    """
    from planner.core.io import atomic_write_text

    fmt = trajectory_format(path)
    if fmt in ROS_FORMATS:
        from planner.output.ros2 import export

        return export(result, path, joint_trajectory)
    traj = joint_trajectory(result)
    atomic_write_text(path, to_csv(traj) if fmt == ".csv" else to_ros_json(traj))
    return Path(path)
