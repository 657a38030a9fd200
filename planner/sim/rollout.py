"""A :class:`~planner.sim.types.Rollout` assembled from a backend's samples: what every
backend returns, and the measured task coordinates of a run."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from planner.model.robot import RobotModel
from planner.reference.pose import PoseReference
from planner.sim.types import Rollout, SimulationSettings, motion_ticks


def assemble(
    robot: RobotModel,
    reference: PoseReference,
    settings: SimulationSettings,
    qs: np.ndarray,
    vs: np.ndarray,
    taus: np.ndarray,
    diverged: bool,
    stopped: bool,
    goal: pin.SE3,
    z_d: np.ndarray | None,
    errors: tuple[np.ndarray, np.ndarray] | None = None,
    z: np.ndarray | None = None,
) -> Rollout:
    """The :class:`Rollout` of one run from its samples (what every backend returns).

    Args:
        robot: the robot model.
        reference: the run's reference.
        settings: its simulation settings.
        qs: Pinocchio configurations at the simulated ticks, (N, nq).
        vs: joint velocities, (N, nv).
        taus: torques, (N, nv).
        diverged: the run diverged at its last tick.
        stopped: the run was stopped early (:class:`EarlyStop`).
        goal: the last reference pose (the arrival target).
        z_d: the reference task coordinates at every tick when recording, else None.
        errors: the task error norms (position [m], orientation [rad]) per simulated
            tick, (N,) each, or None.
        z: the measured task coordinates per simulated tick when recording, (N, m), if
            the backend has them; else they are computed here from ``qs``.
    """
    last = len(qs)
    dofs = robot.dofs_from_q(qs)
    if robot.continuous.any():
        dofs[:, robot.continuous] = np.unwrap(dofs[:, robot.continuous], axis=0)
    if diverged or not np.all(np.isfinite(qs[-1])):
        e_pos = e_rot = float("inf")
        diverged = True
    else:
        e_pos, e_rot = reference.task.split_error(robot.frame_pose(qs[-1]), goal)
    record = z_d is not None
    return Rollout(
        t=np.arange(last) * settings.dt,
        q=dofs,
        v=vs,
        tau=taus,
        duration=reference.duration,
        diverged=diverged,
        final_position_error=e_pos,
        final_orientation_error=e_rot,
        z=measured_coordinates(robot, reference.task, qs, z) if record else None,
        z_d=z_d[:last] if record else None,
        extra={"early_stop": True} if stopped else {},
        e_pos=None if errors is None else errors[0][:last],
        e_rot=None if errors is None else errors[1][:last],
        motion_end=motion_ticks(reference.duration, settings.rate),
    )


def measured_coordinates(robot: RobotModel, task, qs: np.ndarray, z: np.ndarray | None):
    """The measured task coordinates a backend stored (NaN where q is not finite), or
    :func:`task_coordinates` of ``qs`` when it stored none."""
    if z is None:
        return task_coordinates(robot, task, qs)
    z = np.array(z, dtype=float)
    z[~np.isfinite(qs).all(axis=1)] = np.nan
    return z


def task_coordinates(robot: RobotModel, task, qs: np.ndarray) -> np.ndarray:
    """Measured controlled coordinates at every sampled configuration, (N, m).

    Args:
        robot: the robot model.
        task: the task space.
        qs: Pinocchio configurations, (N, nq).
    """
    z = np.empty((len(qs), task.dim))
    idx = task.indices
    for k, q in enumerate(qs):
        if np.all(np.isfinite(q)):
            z[k] = task.coordinates(robot.frame_pose(q))[idx]
        else:
            z[k] = np.nan
    return z
