"""ROS 2 outputs of a plan, written with ``rosbags`` (no ROS installation needed).

``--trajectory motion.mcap`` (or ``motion.db3``): a rosbag2 storage file, MCAP or
SQLite 3, format version 9, with its metadata inside the file, holding

* ``/planned_trajectory`` (``trajectory_msgs/msg/JointTrajectory``): one message at
  t = 0, the same points as ``--trajectory x.json`` (one per controller tick over
  [0, T_f + settle]: positions, velocities, accelerations, effort, time_from_start);
* ``/joint_states`` (``sensor_msgs/msg/JointState``): one message per controller tick
  t_k = k / rate, with header.stamp and log time t_k (counted from 0), name, the
  simulated position, velocity and the controller's effort.

``ros2 bag play motion.mcap`` replays the motion the controller should produce (add
``--remap /joint_states:=/other`` to keep it off a live robot's topic).

``--trajectory goal.yaml``: a ``control_msgs/action/FollowJointTrajectory`` goal in the
YAML form ``ros2 action send_goal NAME control_msgs/action/FollowJointTrajectory
"$(cat goal.yaml)"`` takes:

* ``trajectory``: the simulated joint motion from t = 0 to the arrival time, at
  :data:`GOAL_RATE` (every k-th controller tick, the arrival tick always included), with
  positions, velocities and accelerations (no effort: ros2_control's joint trajectory
  controller refuses points with effort unless it commands effort);
* ``goal_tolerance``: per joint, ``velocity`` = the plan's rest tolerance (``--vel-tol``;
  under ``--arrival-band scaled`` the largest joint speed, the same for every joint, that
  keeps the end effector within its rest speeds at the arrival configuration,
  :func:`rest_tolerance`),
  ``position`` = the largest joint error that keeps the end effector within the arrival
  tolerances to first order however the joints combine: min over the controlled rows of
  tol / (n |J_col|), with J the controlled rows of the frame Jacobian at the arrival
  configuration and n the joints (0, the controller's default, for a joint that does not
  move the frame); ``acceleration`` 0 (the controller's default);
* ``goal_time_tolerance``: T_f + settle - arrival, the time the plan's arrival rule still
  allows after the trajectory's last point (arrival within the settle horizon).

The control_msgs definitions are not in rosbags' type stores; :data:`CONTROL_MSGS` holds
the fields of ``JointTolerance`` and of the goal part that every ROS 2 release from
Humble on shares, so that tests can check the goal against a registered type.

Writes are atomic (:mod:`planner.core.io`): a failed run leaves no file, and an earlier file
unchanged.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.core.exceptions import ConfigError

if TYPE_CHECKING:
    from collections.abc import Callable

    from planner.output.result import PlanResult
    from planner.output.trajectory import JointTrajectory

FORMATS = (".mcap", ".db3", ".yaml")
TRAJECTORY_TOPIC = "/planned_trajectory"
JOINT_STATE_TOPIC = "/joint_states"
GOAL_RATE = 100.0  # [Hz] points of the action goal (the controller interpolates between)
EXTRA = 'pip install "cl-planner[ros]"'

# The goal part of control_msgs/action/FollowJointTrajectory and control_msgs/msg/
# JointTolerance, as far as the goal YAML uses them (every field name and type as in
# control_msgs 4.x, ROS 2 Humble and later).
CONTROL_MSGS = {
    "control_msgs/msg/JointTolerance": (
        "string name\nfloat64 position\nfloat64 velocity\nfloat64 acceleration\n"
    ),
    "control_msgs/action/FollowJointTrajectory_Goal": (
        "trajectory_msgs/JointTrajectory trajectory\n"
        "control_msgs/JointTolerance[] path_tolerance\n"
        "control_msgs/JointTolerance[] goal_tolerance\n"
        "builtin_interfaces/Duration goal_time_tolerance\n"
    ),
}


def require_rosbags():
    """The ``rosbags`` modules used here, or the one-line error naming the extra.

    Raises:
        ConfigError: rosbags is not installed (exit 2).
    """
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise ConfigError(
            f"--trajectory .mcap/.db3 needs the rosbags package; {EXTRA}"
        ) from None
    return Writer, StoragePlugin, get_typestore(Stores.ROS2_HUMBLE)


def _duration(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def tick_ns(traj: JointTrajectory, k: int) -> int:
    """Time of tick ``k`` in [ns], from k and the rate, rounded to 1 ns."""
    return round(k * 1e9 / traj.rate)


# ------------------------------------------------------------------ rosbag2
def joint_trajectory_message(typestore, traj: JointTrajectory):
    """The ``trajectory_msgs/msg/JointTrajectory`` of every tick (the JSON's points)."""
    T = typestore.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Point, Duration = T["trajectory_msgs/msg/JointTrajectoryPoint"], \
        T["builtin_interfaces/msg/Duration"]
    points = []
    for k in range(len(traj.t)):
        sec, nanosec = traj.time_from_start(k)
        points.append(Point(
            positions=np.ascontiguousarray(traj.q[k]),
            velocities=np.ascontiguousarray(traj.v[k]),
            accelerations=np.ascontiguousarray(traj.a[k]),
            effort=np.ascontiguousarray(traj.tau[k]),
            time_from_start=Duration(sec=sec, nanosec=nanosec),
        ))
    return T["trajectory_msgs/msg/JointTrajectory"](
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""),
        joint_names=list(traj.joint_names),
        points=points,
    )


def write_bag(traj: JointTrajectory, path: str | os.PathLike) -> Path:
    """Write the rosbag2 storage file ``path`` (.mcap or .db3) atomically.

    rosbags writes a bag folder (storage file and metadata.yaml); it is written into a
    temporary folder next to ``path``, and its storage file, which carries the metadata
    too, is renamed onto ``path``.

    Raises:
        ConfigError: rosbags is missing, or the file cannot be written.
    """
    from planner.core.io import atomic_path

    Writer, StoragePlugin, typestore = require_rosbags()
    target = Path(path)
    plugin = StoragePlugin.MCAP if target.suffix.lower() == ".mcap" else StoragePlugin.SQLITE3
    T = typestore.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    JointState = T["sensor_msgs/msg/JointState"]
    names = list(traj.joint_names)
    with atomic_path(target) as tmp:
        folder = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=str(tmp.parent)))
        try:
            bag = folder / "bag"
            with Writer(bag, version=Writer.VERSION_LATEST, storage_plugin=plugin) as w:
                plan_conn = w.add_connection(TRAJECTORY_TOPIC,
                                             "trajectory_msgs/msg/JointTrajectory",
                                             typestore=typestore)
                state_conn = w.add_connection(JOINT_STATE_TOPIC, "sensor_msgs/msg/JointState",
                                              typestore=typestore)
                msg = joint_trajectory_message(typestore, traj)
                w.write(plan_conn, 0, typestore.serialize_cdr(msg, msg.__msgtype__))
                for k in range(len(traj.t)):
                    ns = tick_ns(traj, k)
                    sec, nanosec = divmod(ns, 1_000_000_000)
                    state = JointState(
                        header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=""),
                        name=names,
                        position=np.ascontiguousarray(traj.q[k]),
                        velocity=np.ascontiguousarray(traj.v[k]),
                        effort=np.ascontiguousarray(traj.tau[k]),
                    )
                    w.write(state_conn, ns, typestore.serialize_cdr(state, state.__msgtype__))
            storage = next(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))
            os.replace(storage, tmp)
        finally:
            shutil.rmtree(folder, ignore_errors=True)
    return target


# ------------------------------------------------------------------ action goal
def joint_tolerances(result: PlanResult, q_dofs: np.ndarray) -> np.ndarray:
    """Per joint position tolerance [rad or m] at configuration ``q_dofs`` that keeps
    the end effector within the arrival tolerances to first order (module docstring);
    0 where a joint does not move the frame."""
    import pinocchio as pin

    problem = result.plan.problem
    robot, task, tol = problem.robot, problem.task, problem.arrival
    q = robot.q_from_dofs(q_dofs)
    data = robot.model.createData()
    J = np.reshape(pin.computeFrameJacobian(robot.model, data, q, robot.frame_id,
                                            pin.LOCAL_WORLD_ALIGNED), (6, robot.nv))
    Rt = robot.base_placement.rotation.T
    J = np.vstack((Rt @ J[:3], Rt @ J[3:]))
    rows = task.indices
    n = robot.nv
    out = np.full(n, np.inf)
    for part, bound in ((rows[rows < 3], tol.position), (rows[rows >= 3], tol.orientation)):
        if part.size:
            col = np.linalg.norm(J[part], axis=0)
            with np.errstate(divide="ignore"):
                out = np.minimum(out, np.where(col > 1e-12, bound / (n * col), np.inf))
    return np.where(np.isfinite(out), out, 0.0)


MAX_VERTEX_DOF = 12  # beyond it the box's corners are bounded by the triangle inequality


def rest_tolerance(result: PlanResult, q_dofs: np.ndarray) -> float:
    """The joint-speed goal tolerance [rad/s or m/s] (the same for every joint): the rest
    tolerance when fixed; under ``--arrival-band scaled`` the largest c for which every
    joint speed within c keeps the end effector's speed |J qd| at the configuration
    ``q_dofs`` within its rest speeds (:mod:`planner.evaluation.rest`): c = speed /
    max_s |J s| over the corners s of the box [-1, 1]^n (a convex norm peaks at a
    corner), at least the arrival's joint-speed bound for any configuration."""
    import pinocchio as pin

    problem = result.plan.problem
    robot, tol = problem.robot, problem.arrival
    if tol.band != "scaled":
        return float(tol.velocity)
    q = robot.q_from_dofs(q_dofs)
    J = np.reshape(pin.computeFrameJacobian(robot.model, robot.model.createData(), q,
                                            robot.frame_id, pin.LOCAL_WORLD_ALIGNED),
                   (6, robot.nv))
    parts = [(J[:3], tol.speed)]
    if tol.angular_speed > 0.0:
        parts.append((J[3:], tol.angular_speed))
    n = robot.nv
    corners = None
    if n <= MAX_VERTEX_DOF:
        grid = np.array(np.meshgrid(*[[-1.0, 1.0]] * n, indexing="ij"))
        corners = grid.reshape(n, -1)
    best = float(tol.velocity)
    out = np.inf
    for rows, speed in parts:
        if corners is not None:
            peak = float(np.max(np.linalg.norm(rows @ corners, axis=0)))
        else:
            peak = float(np.sum(np.linalg.norm(rows, axis=0)))
        if peak > 0.0:
            out = min(out, speed / peak)
    return max(best, out) if np.isfinite(out) else best


def goal_ticks(result: PlanResult, rate: float) -> np.ndarray:
    """Tick indices of the goal's points: every k-th tick (k from :data:`GOAL_RATE`) up
    to the arrival tick, which is always the last (the last tick if never arrived)."""
    n = len(result.t)
    arrival = result.arrival_time
    last = n - 1 if arrival is None else min(int(round(arrival * rate)), n - 1)
    step = max(1, int(round(rate / GOAL_RATE)))
    ticks = np.arange(0, last + 1, step)
    return ticks if ticks[-1] == last else np.append(ticks, last)


def _finite_list(a: np.ndarray) -> list[float]:
    out = [float(x) for x in a]
    if not all(math.isfinite(x) for x in out):
        raise ConfigError("the motion is not finite; no action goal can be written")
    return out


def goal_dict(result: PlanResult, traj: JointTrajectory) -> dict[str, Any]:
    """The ``FollowJointTrajectory`` goal as plain data (module docstring); ``traj`` is
    ``result``'s joint trajectory (:func:`planner.output.trajectory.joint_trajectory`)."""
    ticks = goal_ticks(result, traj.rate)
    points = []
    for k in ticks:
        points.append({
            "positions": _finite_list(traj.q[k]),
            "velocities": _finite_list(traj.v[k]),
            "accelerations": _finite_list(traj.a[k]),
            "time_from_start": _duration(tick_ns(traj, int(k))),
        })
    last = int(ticks[-1])
    settings = result.plan.problem.settings
    horizon_ns = round((result.t_f + settings.settle) * 1e9)
    slack_ns = max(0, horizon_ns - tick_ns(traj, last))
    pos_tol = joint_tolerances(result, traj.q[last])
    vel_tol = rest_tolerance(result, traj.q[last])
    return {
        "trajectory": {
            "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
            "joint_names": list(traj.joint_names),
            "points": points,
        },
        "path_tolerance": [],
        "goal_tolerance": [
            {"name": j, "position": float(p), "velocity": vel_tol, "acceleration": 0.0}
            for j, p in zip(traj.joint_names, pos_tol, strict=True)
        ],
        "goal_time_tolerance": _duration(slack_ns),
    }


def goal_yaml(goal: dict[str, Any]) -> str:
    """YAML text of a goal: block style, each number list on one line; floats in
    Python's shortest round-trip form."""
    import yaml

    head = (
        "# control_msgs/action/FollowJointTrajectory goal written by cl-planner;\n"
        "# ros2 action send_goal /CONTROLLER/follow_joint_trajectory "
        "control_msgs/action/FollowJointTrajectory \"$(cat FILE)\"\n"
    )
    return head + yaml.safe_dump(goal, sort_keys=False, default_flow_style=None, width=4096)


def write_goal(result: PlanResult, path: str | os.PathLike, traj: JointTrajectory) -> Path:
    """Write the action goal YAML to ``path`` atomically."""
    from planner.core.io import atomic_write_text

    atomic_write_text(path, goal_yaml(goal_dict(result, traj)))
    return Path(path)


def export(result: PlanResult, path: str | os.PathLike,
           joint_trajectory: Callable[[PlanResult], JointTrajectory]) -> Path:
    """Write ``path`` by its suffix: .mcap/.db3 a rosbag2, .yaml an action goal.

    ``joint_trajectory`` is :func:`planner.output.trajectory.joint_trajectory`, passed in
    by that module (which dispatches here) so that this one does not import it back."""
    suffix = Path(path).suffix.lower()
    if suffix in (".mcap", ".db3"):
        require_rosbags()  # before the accelerations are computed
        return write_bag(joint_trajectory(result), path)
    return write_goal(result, path, joint_trajectory(result))
