"""Perfect-tracking bounds on the motion time of the planned end-effector path.

Both bounds ignore the controller: they assume the joints follow the reference exactly
and take the torque from inverse dynamics (Pinocchio RNEA). They answer two questions
about the same geometric path, the straight line in task coordinates from the start
pose to the goal pose that every rest-to-rest polynomial reference of
:class:`planner.evaluation.problem.PlanningProblem` follows:

- :func:`open_loop_bound` -- the smallest T_f for which the *polynomial* timing
  z(t) = z0 + (zf - z0) sigma(t / T_f) of the problem's order (cubic or quintic) keeps
  the inverse-dynamics torques, the joint velocities and the joint positions within
  the limits. This is what earlier work did, without a controller in the loop.
- :func:`toppra_bound` -- the time-optimal duration of the same path under the joint
  torque and velocity limits (TOPP-RA, the ``toppra`` package): no timing of this
  path can be faster with perfect tracking.

Joint path. The task path z(s) = z0 + s (zf - z0), s in [0, 1], is solved for the
joints on a uniform grid of s by a local Newton (Gauss-Newton, minimum-norm for
redundant arms) step from the previous grid point, starting at q0, so the joint path
is the continuous branch through q0 (the one a tracking controller follows from rest).
A not-a-knot cubic spline through the grid points
(:class:`planner.reference.spline.CubicPath`) supplies q(s), q'(s), q''(s).

Search of the open-loop T_f. With s = sigma(t / T), q_dot = q' sigma' / T and
q_ddot = (q'' sigma'^2 + q' sigma'') / T^2, and RNEA is linear in q_ddot and
quadratic in q_dot, so at every sample

    tau(T) = A / T^2 + G(q),   A = RNEA(q, q' sigma', q'' sigma'^2 + q' sigma'') - G(q).

With u = 1 / T^2 each torque bound |A u + G| <= tau_max is an interval of u that
contains u = 0 whenever the static torque |G| is within the limit, the velocity
bound is |q' sigma'| <= T q_dot_max, and the position bound does not depend on T.
Feasibility is therefore exactly monotone in T (infeasible below one T*, feasible
above it), and T* follows in closed form from the smallest admissible u and the
largest velocity ratio; :func:`open_loop_check` re-checks any T directly.

TOPP-RA grid. The duration converges from above as the grid of s is refined (on the
planar3 case 0.976 s with 201 points, 0.958 s with 2001, the default of
:func:`toppra_bound`, 0.9556 s with 8001); :func:`converged_toppra_bound` doubles the
grid until the bound changes by less than 0.1 % (what ``plan-compare`` reports); the re-sampled
profile keeps the torque limits to about 1e-5 relative.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.evaluation.problem import PlanningProblem
from planner.evaluation.rest import RestTest
from planner.model.robot import RobotModel
from planner.reference.polynomial import PolynomialTrajectory
from planner.reference.topp import (
    NO_TIMING,
    TOPPRA_GRID,
    JointPath,
    PathError,
    joint_path,
    toppra_instance,
)

TIME_SAMPLES = 4001


@dataclass(frozen=True)
class Peaks:
    """Worst values of a perfect-tracking joint trajectory against the limits.

    Attributes:
        q_min: lowest joint values per DOF.
        q_max: highest joint values per DOF.
        velocity: largest |q_dot| per DOF.
        effort: largest |tau| per DOF.
        velocity_ratio: largest |q_dot| / q_dot_max over all DOF.
        effort_ratio: largest |tau| / tau_max over all DOF.
        within_position: every joint stays inside its position limits.
    """

    q_min: np.ndarray
    q_max: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    velocity_ratio: float
    effort_ratio: float
    within_position: bool

    def feasible(self, tolerance: float = 0.0) -> bool:
        """Every limit holds, with ``tolerance`` as a relative slack on velocity and effort."""
        return (
            self.within_position
            and self.velocity_ratio <= 1.0 + tolerance
            and self.effort_ratio <= 1.0 + tolerance
        )

    def active(self, names: tuple[str, ...], limits) -> str:
        """The tightest limit, as "joint quantity"."""
        v = self.velocity / limits.velocity
        e = self.effort / limits.effort
        if e.max() >= v.max():
            return f"{names[int(np.argmax(e))]} effort"
        return f"{names[int(np.argmax(v))]} velocity"


@dataclass(frozen=True)
class TimedProfile:
    """A perfect-tracking joint trajectory sampled in time.

    Attributes:
        duration: motion time in [s].
        t: sample times in [s], (K,).
        q, v, a: joint positions, velocities, accelerations per DOF, (K, nv).
        tau: inverse-dynamics torques (RNEA), (K, nv).
        peaks: their worst values against the limits.
    """

    duration: float
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    peaks: Peaks


# ------------------------------------------------------------------ joint path


def _peaks(robot: RobotModel, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> Peaks:
    lim = robot.limits
    q_min, q_max = q.min(axis=0), q.max(axis=0)
    inside = bool(np.all(q_min >= lim.lower - 1e-12) and np.all(q_max <= lim.upper + 1e-12))
    vel = np.abs(v).max(axis=0)
    eff = np.abs(tau).max(axis=0)
    return Peaks(
        q_min,
        q_max,
        vel,
        eff,
        float(np.max(vel / lim.velocity)),
        float(np.max(eff / lim.effort)),
        inside,
    )


def _rnea(robot: RobotModel, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    model, data = robot.model, robot.data
    rows = zip(q, v, a, strict=True)
    return np.array([pin.rnea(model, data, robot.q_from_dofs(qk), vk, ak) for qk, vk, ak in rows])


# ------------------------------------------------------------------ open loop


def _unit_timing(order: int) -> PolynomialTrajectory:
    """sigma(tau) on [0, 1]: the problem's polynomial from 0 to 1 at rest."""
    return PolynomialTrajectory.from_boundary(order, 1.0, [0.0], [1.0])


def open_loop_profile(
    problem: PlanningProblem,
    duration: float,
    path: JointPath | None = None,
    n_samples: int = TIME_SAMPLES,
) -> TimedProfile:
    """The polynomial reference of ``duration`` [s], perfectly tracked, with RNEA torques.

    The samples are uniform in the normalised time t / T_f, so the same path points
    are checked for every duration.
    """
    path = path or joint_path(problem)
    sigma = _unit_timing(problem.order)
    r = np.linspace(0.0, 1.0, n_samples)
    s = sigma.evaluate(r)[:, 0]
    sd = sigma.evaluate(r, 1)[:, 0] / duration
    sdd = sigma.evaluate(r, 2)[:, 0] / duration**2
    q = path(s)
    dq, ddq = path(s, 1), path(s, 2)
    v = dq * sd[:, None]
    a = ddq * sd[:, None] ** 2 + dq * sdd[:, None]
    tau = _rnea(problem.robot, q, v, a)
    return TimedProfile(duration, r * duration, q, v, a, tau, _peaks(problem.robot, q, v, tau))


def open_loop_check(
    problem: PlanningProblem, duration: float, path: JointPath | None = None
) -> bool:
    """True if the perfectly tracked polynomial of ``duration`` [s] keeps every limit."""
    return open_loop_profile(problem, duration, path).peaks.feasible()


def open_loop_bound(
    problem: PlanningProblem,
    path: JointPath | None = None,
    n_samples: int = TIME_SAMPLES,
) -> float:
    """Smallest polynomial T_f in [s] whose perfect-tracking inverse dynamics, joint
    velocities and joint positions stay within the limits (closed form, see the module
    docstring); ``inf`` if the path leaves the position limits or the static torque
    alone exceeds a limit."""
    path = path or joint_path(problem)
    robot = problem.robot
    lim = robot.limits
    unit = open_loop_profile(problem, 1.0, path, n_samples)
    if not unit.peaks.within_position:
        return math.inf
    zeros = np.zeros_like(unit.v)
    G = _rnea(robot, unit.q, zeros, zeros)
    A = unit.tau - G
    L = lim.effort[None, :]
    if np.any(np.abs(G) > L):
        return math.inf
    with np.errstate(divide="ignore"):
        u_max = np.where(np.abs(A) > 0, (L - np.sign(A) * G) / np.abs(A), np.inf)
    u = float(np.min(u_max))
    t_torque = 0.0 if math.isinf(u) else 1.0 / math.sqrt(u)
    t_velocity = unit.peaks.velocity_ratio
    return max(t_torque, t_velocity)


# ------------------------------------------------------------------ TOPP-RA


def toppra_profile(
    problem: PlanningProblem,
    path: JointPath | None = None,
    n_grid: int = TOPPRA_GRID,
    dt: float = 1e-4,
) -> TimedProfile:
    """Time-optimal rest-to-rest timing of the path under joint torque and velocity limits.

    TOPP-RA with the interpolation discretisation on ``n_grid`` uniform points of s, the
    torque constraint built from RNEA, and a constant path acceleration between grid
    points. The returned profile is re-sampled every ``dt`` [s] and its torques are
    recomputed with RNEA, so its peaks show how well the discretised limits hold.

    Raises:
        PathError: TOPP-RA found no admissible parameterisation (for example the static
            torque already exceeds a limit).
    """
    path = path or joint_path(problem)
    robot = problem.robot
    traj = toppra_instance(problem, path, n_grid).compute_trajectory(0.0, 0.0)
    if traj is None:
        raise PathError(NO_TIMING)
    duration = float(traj.duration)
    t = np.linspace(0.0, duration, max(int(math.ceil(duration / dt)), 2) + 1)
    q, v, a = traj(t), traj(t, 1), traj(t, 2)
    tau = _rnea(robot, q, v, a)
    return TimedProfile(duration, t, q, v, a, tau, _peaks(robot, q, v, tau))


def toppra_bound(
    problem: PlanningProblem,
    path: JointPath | None = None,
    n_grid: int = TOPPRA_GRID,
) -> float:
    """Time-optimal duration in [s] of the problem's straight task-space path under the
    joint torque and velocity limits with perfect tracking (TOPP-RA); ``inf`` if the
    joint path leaves the position limits or no timing meets the torque limits (the
    static torque alone exceeds one)."""
    path = path or joint_path(problem)
    lim = problem.robot.limits
    if np.any(path.q < lim.lower) or np.any(path.q > lim.upper):
        return math.inf
    try:
        return toppra_profile(problem, path, n_grid).duration
    except PathError:
        return math.inf


BOUND_TOLERANCE = 1e-3  # relative change of the bound on doubling the grid
MAX_GRID = 16001


def converged_toppra_bound(
    problem: PlanningProblem,
    path: JointPath | None = None,
    tolerance: float = BOUND_TOLERANCE,
    n_grid: int = 1001,
    max_grid: int = MAX_GRID,
) -> tuple[float, int]:
    """The TOPP-RA bound on a grid where doubling the intervals changes it by less than
    ``tolerance`` (relative): (bound [s] on the finer grid, its grid points).

    The grid starts at ``n_grid`` points and doubles its intervals (2 n - 1 points) until
    two successive bounds agree; at ``max_grid`` the finest value is returned with its
    grid. ``inf`` (with the first grid) when no timing meets the limits.
    """
    path = path or joint_path(problem)
    prev = toppra_bound(problem, path, n_grid)
    while math.isfinite(prev) and n_grid < max_grid:
        n_grid = 2 * n_grid - 1
        value = toppra_bound(problem, path, n_grid)
        if abs(prev - value) <= tolerance * value:
            return value, n_grid
        prev = value
    return prev, n_grid


EXTRAPOLATION_TOLERANCE = 2e-4  # relative error estimate of the extrapolated bound


@dataclass(frozen=True)
class ExtrapolatedBound:
    """The TOPP-RA bound at the grid limit, by Richardson extrapolation on its 1/N
    convergence.

    Attributes:
        value: the extrapolated bound [s], B = 2 B(2n) - B(n) on the two finest grids.
        error: its error estimate [s]: the change from the extrapolation one grid coarser.
        finest: the bound on the finest grid [s] (what the old report gave).
        grids: the grid points used, coarse to fine.
        arrival: [s] the bound's motion judged by the planner's arrival rule (the first
            instant from which the perfectly tracked motion is within the arrival
            tolerances with every joint at rest), shifted by value - finest; None if not
            computed.
    """

    value: float
    error: float
    finest: float
    grids: tuple[int, ...]
    arrival: float | None = None


def extrapolated_toppra_bound(
    problem: PlanningProblem,
    path: JointPath | None = None,
    tolerance: float = EXTRAPOLATION_TOLERANCE,
    n_grid: int = 2001,
    max_grid: int = MAX_GRID,
) -> ExtrapolatedBound:
    """The TOPP-RA bound extrapolated to the grid limit (:class:`ExtrapolatedBound`).

    The bound converges like c / N on N grid points (planar3: 0.960230, 0.957710,
    0.956346, 0.955622, 0.955245 s at 1001 ... 16001 points), so on grids of n and 2n
    intervals R = 2 B(2n) - B(n). The grid doubles (from ``n_grid`` points) until two
    successive extrapolations agree within ``tolerance`` (relative), at most to
    ``max_grid`` points. ``inf`` values when no timing meets the limits.
    """
    path = path or joint_path(problem)
    grids = [n_grid, 2 * n_grid - 1]
    values = [toppra_bound(problem, path, g) for g in grids]
    if not all(math.isfinite(v) for v in values):
        return ExtrapolatedBound(math.inf, math.inf, math.inf, tuple(grids))
    extrap = [2 * values[1] - values[0]]
    while True:
        grids.append(2 * grids[-1] - 1)
        values.append(toppra_bound(problem, path, grids[-1]))
        extrap.append(2 * values[-1] - values[-2])
        error = abs(extrap[-1] - extrap[-2])
        if error <= tolerance * extrap[-1] or grids[-1] >= max_grid:
            break
    profile = toppra_profile(problem, path, grids[-1])
    shift = extrap[-1] - values[-1]
    arrived = profile_arrival(problem, profile)
    return ExtrapolatedBound(extrap[-1], error, values[-1], tuple(grids),
                             None if arrived is None else arrived + shift)


def profile_arrival(problem: PlanningProblem, profile: TimedProfile) -> float | None:
    """The first instant [s] from which the perfectly tracked ``profile`` stays within
    the problem's arrival tolerances (position, orientation, rest: every joint speed, or
    the end effector's speed under ``--arrival-band scaled``): the planner's arrival
    rule on the bound's motion (it ends at exact rest at its duration, where the closed
    loop counts arrival on entering the band)."""
    robot, task, tol = problem.robot, problem.task, problem.arrival
    has_rot = bool(np.any(~task.position_mask))
    rest = RestTest.of(problem)
    k = len(profile.t)
    while k > 0:
        q = robot.q_from_dofs(profile.q[k - 1])
        e_p, e_r = task.split_error(robot.frame_pose(q), problem.goal)
        if (e_p > tol.position or (has_rot and e_r > tol.orientation)
                or not rest.at(profile.q[k - 1], profile.v[k - 1])):
            break
        k -= 1
    if k == len(profile.t):
        return None
    return float(profile.t[k])
