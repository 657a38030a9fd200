"""Inverse kinematics on the controlled components, within the joint limits.

Damped least squares on the task error of :class:`planner.model.task_space.TaskSpace`, with
every iterate clipped into the position limits, restarted from a few seeds.
"""

from __future__ import annotations

import numpy as np

from planner.core.exceptions import UnreachablePose
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace


def starting_points(robot: RobotModel, seeds: list[np.ndarray], n_random: int,
                    seed: int) -> list[np.ndarray]:
    """The IK's starts: the given seeds clipped into the position limits, then
    ``n_random`` points drawn uniformly within them (in [-pi, pi] for a joint without
    position limits) from random seed ``seed``."""
    lim = robot.limits
    lo = np.where(lim.has_position_limit, lim.lower, -np.pi)
    hi = np.where(lim.has_position_limit, lim.upper, np.pi)
    rng = np.random.default_rng(seed)
    starts = [np.clip(np.asarray(s, dtype=float), lim.lower, lim.upper) for s in seeds]
    return starts + [rng.uniform(lo, hi) for _ in range(n_random)]


def solve_ik(
    robot: RobotModel,
    task: TaskSpace,
    target,
    seeds: list[np.ndarray],
    *,
    what: str = "the pose",
    position_tolerance: float = 1e-6,
    orientation_tolerance: float = 1e-6,
    iterations: int = 300,
    damping: float = 1e-4,
    n_random: int = 20,
    seed: int = 0,
) -> np.ndarray:
    """Joint values (one per DOF) whose end-effector pose matches ``target``.

    Args:
        robot: the robot model.
        task: the controlled components (only these are matched).
        target: goal pose (``pinocchio.SE3``) in the base frame.
        seeds: initial joint values (per DOF) tried first.
        what: name of the pose in error messages.
        position_tolerance: [m].
        orientation_tolerance: [rad].
        iterations: per seed.
        damping: Levenberg-Marquardt damping.
        n_random: extra seeds drawn uniformly within the limits (seeded).
        seed: random seed of those extra seeds.

    Raises:
        UnreachablePose: no seed converged within the limits.
    """
    lim = robot.limits
    best_err = np.inf
    mask = task.position_mask
    for x in starting_points(robot, seeds, n_random, seed):
        # The iteration is a fixed map of x: once it reaches a fixed point or a 2-cycle
        # off the target (held by a limit), it stays there, so the seed is given up at
        # once, with the error its last iteration would have had.
        x_prev = err_prev = None
        for i in range(iterations):
            q = robot.q_from_dofs(x)
            J = robot.frame_jacobian(q)[task.indices]
            pose = robot.base_placement.actInv(robot.data.oMf[robot.frame_id])
            e = task.error(pose, target)
            ep, er = np.linalg.norm(e[mask]), np.linalg.norm(e[~mask])
            if ep < position_tolerance and er < orientation_tolerance:
                return x
            err = ep + er
            step = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(task.dim), e)
            x_next = np.clip(x + step, lim.lower, lim.upper)
            if np.array_equal(x_next, x):
                break
            if x_prev is not None and np.array_equal(x_next, x_prev):
                if (iterations - 1 - i) % 2:  # the last iteration would be at x_prev
                    err = err_prev
                break
            x_prev, err_prev, x = x, err, x_next
        if err < best_err:
            best_err = err
    raise UnreachablePose(what, best_err, "position [m] + orientation [rad] error")
