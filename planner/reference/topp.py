"""The joint path of the straight task-space line and its TOPP-RA speed profile (and the
straight joint-space path of ``path = "joint"``, :func:`straight_joint_path`).

The task path z(s) = z0 + s (zf - z0), s in [0, 1], is solved for the joints on a uniform
grid of s by a local Newton step (Gauss-Newton, minimum-norm for redundant arms) from the
previous grid point, starting at q0: the continuous branch a tracking controller follows
from rest. A problem with a ``posture`` (the goal configuration the user gave, on an arm
with more joints than controlled components) resolves the free joints toward the joint
line q0 + s (posture - q0) instead: each Newton step adds the null-space projection of
the way to that line, so the path ends at the posture and reaches its uncontrolled
components too. A not-a-knot cubic spline through the grid points
(:class:`planner.reference.spline.CubicPath`) supplies q(s), q'(s), q''(s).
TOPP-RA (the ``toppra`` package) gives the time-optimal path speed under the joint
velocity and RNEA torque limits. The ``topp`` timing law (:mod:`planner.reference.timing`)
and the perfect-tracking bounds (:mod:`planner.baselines.bounds`) both build on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from planner.core.exceptions import ConfigError, InputError
from planner.core.toppra_import import ta, tc
from planner.model.task_space import line_ends
from planner.reference.spline import CubicPath

PATH_POINTS = 1001
TOPPRA_GRID = 2001
NULL_TOLERANCE = 1e-9  # null-space step [rad or m] at which a posture-resolved solve stops
PATHS_KEPT = 4  # joint paths kept for the same robot, task, start, goal and posture


class PathProblem(Protocol):
    """What a joint path needs of a problem: the robot, its task space, the start and
    goal poses, the start configuration and the reference's boundary rates."""

    robot: Any
    task: Any
    start: Any
    goal: Any
    q0: np.ndarray
    v0: Any
    vf: Any
    a0: Any
    af: Any
    # optional: ``posture``, the goal DOF values the redundancy is resolved toward


class PathError(InputError):
    """The task path cannot be followed by a continuous joint path."""

@dataclass(frozen=True)
class JointPath:
    """Joint values along the straight task-space path, s in [0, 1].

    Attributes:
        s: path parameter of the IK grid points, (N,).
        q: joint values per DOF at those points in [rad] or [m], (N, nv).
        spline: cubic spline through them; ``spline(s, k)`` is the k-th derivative.
        residual: largest task error of the IK grid points ([m] and [rad] mixed).
    """

    s: np.ndarray
    q: np.ndarray
    spline: CubicPath
    residual: float

    def __call__(self, s: float | np.ndarray, order: int = 0) -> np.ndarray:
        """q(s), q'(s) or q''(s) for ``order`` 0, 1, 2."""
        return self.spline(s, order)


_PATHS: list[tuple[Any, Any, tuple, JointPath]] = []  # the last PATHS_KEPT, computed once


def _check_rest_to_rest(problem: PathProblem) -> None:
    for name in ("v0", "vf", "a0", "af"):
        value = getattr(problem, name)
        if value is not None and np.any(np.asarray(value, dtype=float) != 0.0):
            raise ConfigError(
                f"the perfect-tracking bounds need a rest-to-rest reference, but {name} is "
                f"{list(np.asarray(value, dtype=float))}; drop --{name.replace('_', '-')}"
            )


def path_posture(problem: PathProblem) -> np.ndarray | None:
    """The goal DOF values [rad or m] the path's free joints move toward, or None: the
    problem's ``posture`` when it has one and the arm has more joints than the task has
    components (otherwise there is no freedom to resolve)."""
    posture = getattr(problem, "posture", None)
    if posture is None or problem.robot.nv <= problem.task.dim:
        return None
    return np.asarray(posture, dtype=float)


def joint_path(
    problem: PathProblem,
    n_points: int = PATH_POINTS,
    tolerance: float = 1e-10,
    iterations: int = 50,
) -> JointPath:
    """IK of the straight task-space path, continuous from the start configuration.

    Args:
        problem: the planning problem (start, goal, task components).
        n_points: IK grid points over s in [0, 1].
        tolerance: task error at which a Newton solve stops ([m] / [rad]); with a
            posture the null-space step must also be below :data:`NULL_TOLERANCE`.
        iterations: Newton iterations per grid point.

    Raises:
        ConfigError: the reference has non-zero boundary rates (its path is not a line).
        PathError: Newton does not converge at some point (singular or unreachable path).
    """
    _check_rest_to_rest(problem)
    if getattr(problem, "path", "line") == "joint":
        return straight_joint_path(problem.robot, problem.q0, problem.goal_q, n_points)
    robot, task = problem.robot, problem.task
    posture = path_posture(problem)
    key = (np.asarray(problem.q0, dtype=float).tobytes(), problem.goal.homogeneous.tobytes(),
           None if posture is None else posture.tobytes(), n_points, tolerance, iterations)
    for entry in _PATHS:  # the law choice, the controller and a rebuilt problem share it
        if entry[0] is robot and entry[1] is task and entry[2] == key:
            return entry[3]
    z0, zf = line_ends(task, problem.start, problem.goal)
    s_grid = np.linspace(0.0, 1.0, n_points)
    x = robot.dofs_from_q(problem.q0[None, :])[0]
    x_start = x.copy()
    qs = np.empty((n_points, robot.nv))
    worst = 0.0
    for k, s in enumerate(s_grid):
        z = z0 + s * (zf - z0)
        target = pin.SE3(task.rotation_from_chart(z[3:]), z[:3])
        if posture is not None and k >= 2:  # start from the line through the last two
            x = 2.0 * qs[k - 1] - qs[k - 2]
        for _ in range(iterations):
            q = robot.q_from_dofs(x)
            J = np.reshape(robot.frame_jacobian(q), (6, robot.nv))[task.indices]
            pose = robot.base_placement.actInv(robot.data.oMf[robot.frame_id])
            e = task.error(pose, target)
            if posture is None:
                if np.linalg.norm(e) < tolerance:
                    break
                x = x + np.linalg.lstsq(J, e, rcond=None)[0]
                continue
            # the way to the joint line, less what would move the controlled components
            d = x_start + s * (posture - x_start) - x
            J_pinv = _pinv(J)
            null = d - J_pinv @ (J @ d)
            if np.linalg.norm(e) < tolerance and np.linalg.norm(null) < NULL_TOLERANCE:
                break
            x = x + J_pinv @ e + null
        else:
            if posture is None or np.linalg.norm(e) >= tolerance:  # null part: a preference
                raise PathError(
                    f"IK of the straight end-effector path did not converge at s = {s:.4f} "
                    f"(error {np.linalg.norm(e):.2e}); the path passes a singularity or "
                    "leaves the workspace"
                )
        worst = max(worst, float(np.linalg.norm(e)))
        qs[k] = x
    path = JointPath(s_grid, qs, CubicPath(s_grid, qs), worst)
    qs.setflags(write=False)  # shared through the cache
    _PATHS.append((robot, task, key, path))
    del _PATHS[:-PATHS_KEPT]
    return path

def _pinv(J: np.ndarray) -> np.ndarray:
    """Moore-Penrose inverse of J by its SVD, singular values below the cut-off of
    ``numpy.linalg.lstsq`` (``rcond=None``) treated as zero."""
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    cut = np.finfo(float).eps * max(J.shape) * (S[0] if S.size else 0.0)
    inv = np.divide(1.0, S, out=np.zeros_like(S), where=cut < S)
    return (Vt.T * inv) @ U.T


def straight_joint_path(robot, q0: np.ndarray, qf: np.ndarray,
                        n_points: int = PATH_POINTS) -> JointPath:
    """The straight joint-space path q(s) = q0 (+) s (qf (-) q0), s in [0, 1].

    In the robot's joint values (an angle for a continuous joint, so that ``pinocchio``
    ``difference`` takes the shorter way round) it is x(s) = x0 + s d with d = qf (-) q0:
    x'(s) = d and x''(s) = 0 exactly (the spline through its grid points is that line).

    Args:
        robot: the robot model.
        q0, qf: start and goal configurations (Pinocchio, nq).
        n_points: grid points over s in [0, 1].
    """
    if qf is None:
        raise PathError("a joint-space path needs the goal configuration")
    x0 = robot.dofs_from_q(np.asarray(q0, dtype=float)[None, :])[0]
    d = pin.difference(robot.model, np.asarray(q0, dtype=float), np.asarray(qf, dtype=float))
    s_grid = np.linspace(0.0, 1.0, n_points)
    qs = x0[None, :] + s_grid[:, None] * d[None, :]
    return JointPath(s_grid, qs, CubicPath(s_grid, qs), 0.0)


def toppra_instance(problem: PathProblem, path: JointPath, n_grid: int) -> ta.TOPPRA:
    """The TOPP-RA instance of the path: joint velocity and RNEA torque limits, the
    interpolation discretisation on ``n_grid`` uniform points of s."""
    robot = problem.robot
    lim = robot.limits
    model, data = robot.model, robot.data

    def inverse_dynamics(q, v, a):
        return pin.rnea(model, data, robot.q_from_dofs(q), v, a)

    velocity = tc.JointVelocityConstraint(np.column_stack([-lim.velocity, lim.velocity]))
    torque = tc.JointTorqueConstraint(
        inverse_dynamics,
        np.column_stack([-lim.effort, lim.effort]),
        np.zeros(robot.nv),
        discretization_scheme=tc.DiscretizationType.Interpolation,
    )
    grid = np.linspace(0.0, 1.0, n_grid)
    return ta.TOPPRA(
        [velocity, torque],
        path.spline,
        gridpoints=grid,
        solver_wrapper="seidel",
        parametrizer="ParametrizeConstAccel",
    )


NO_TIMING = (
    "TOPP-RA found no admissible timing of the path under the torque and velocity limits"
)


def toppra_speeds(
    problem: PathProblem, path: JointPath | None = None, n_grid: int = TOPPRA_GRID
) -> tuple[np.ndarray, np.ndarray]:
    """The time-optimal path speed s_dot [1/s] at ``n_grid`` uniform points of s
    (rest to rest), as (grid, s_dot).

    Raises:
        PathError: no admissible timing, or the joint path leaves the position limits.
    """
    path = path or joint_path(problem)
    lim = problem.robot.limits
    if np.any(path.q < lim.lower) or np.any(path.q > lim.upper):
        raise PathError("the joint path leaves the position limits")
    algo = toppra_instance(problem, path, n_grid)
    _, sd, _ = algo.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise PathError(NO_TIMING)
    return np.linspace(0.0, 1.0, n_grid), np.asarray(sd, dtype=float)
