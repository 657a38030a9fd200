"""Optimality criteria of one simulated closed-loop motion: time, energy and smoothness.

Every criterion is measured on the controller ticks t_k = k h (h = 1 / rate) of a full
rollout over [0, t_K], t_K the arrival time (:mod:`planner.evaluation.tracking`), so that the
settle time simulated after arrival does not count (``docs/modelling.md``, "Objectives"):

- ``time``: the time criterion of the plan's ``--objective`` [s]: the arrival time t_K
  under ``arrival`` (the default), the motion time T_f of the reference under
  ``reference``;
- ``arrival``: the arrival time t_K [s], whatever the objective;
- ``energy``: ``sum_{k<K} sum_i tau_ki^2 h``, the exact integral of the squared torque,
  which the controller holds over each period [N^2 m^2 s];
- ``work``: ``sum_{k<K} sum_i |tau_ki| (|v_ki| + |v_k+1,i|) / 2 h``, the mechanical work
  integral of ``sum |tau_i q_dot_i|`` with the trapezoid rule in q_dot [J];
- ``jerk``: ``sum_{k<=K-3} |p_k+3 - 3 p_k+2 + 3 p_k+1 - p_k|^2 / h^6 h``, the integral of
  the squared end-effector jerk from third differences of the frame position p [m^2/s^5];
- ``joint_jerk``: ``max_{k<=K-2, i} |v_k+2,i - 2 v_k+1,i + v_ki| / h^2``, the peak joint
  jerk [rad/s^3 or m/s^3].

The functions take the samples of ticks 0..K; :func:`measure` finds K and returns all six.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from planner.core.exceptions import ConfigError
from planner.evaluation.rest import RestTest
from planner.evaluation.tracking import arrival_index
from planner.sim.types import joint_speed

NAMES = ("time", "arrival", "energy", "work", "jerk", "joint_jerk")
UNITS = {
    "time": "s",
    "arrival": "s",
    "energy": "N^2 m^2 s",
    "work": "J",
    "jerk": "m^2/s^5",
    "joint_jerk": "rad/s^3",
}
LABELS = {
    "time": "time (arrival time, or T_f under --objective reference)",
    "arrival": "arrival time",
    "energy": "energy, integral of sum tau^2",
    "work": "mechanical work, integral of sum |tau q_dot|",
    "jerk": "integral of squared end-effector jerk",
    "joint_jerk": "peak joint jerk",
}


def check_names(names: list[str] | tuple[str, ...], flag: str) -> tuple[str, ...]:
    """``names`` as a tuple of known, distinct criteria.

    Raises:
        ConfigError: an unknown or repeated name.
    """
    out = tuple(n.strip() for n in names if n.strip())
    for n in out:
        if n not in NAMES:
            raise ConfigError(f"{flag}: unknown objective '{n}'; choose from {', '.join(NAMES)}")
    if len(set(out)) != len(out):
        raise ConfigError(f"{flag}: an objective is named twice in {','.join(out)}")
    return out


def torque_energy(tau: np.ndarray, dt: float) -> float:
    """Integral of ``sum_i tau_i^2`` over the held torques ``tau`` (K, nv) [N^2 m^2 s]."""
    return float(np.sum(np.square(tau)) * dt)


def mechanical_work(tau: np.ndarray, v: np.ndarray, dt: float) -> float:
    """Integral of ``sum_i |tau_i v_i|`` [J]: torques of ticks 0..K-1 (K, nv), velocities
    of ticks 0..K (K+1, nv), trapezoid rule in |v| over each held-torque period."""
    speed = 0.5 * (np.abs(v[:-1]) + np.abs(v[1:]))
    return float(np.sum(np.abs(tau) * speed) * dt)


def squared_jerk_integral(p: np.ndarray, dt: float) -> float:
    """Integral of ``|d^3 p / dt^3|^2`` from third differences of positions p (K+1, 3)
    [m^2/s^5]; 0 with fewer than four samples."""
    if len(p) < 4:
        return 0.0
    jerk = np.diff(p, n=3, axis=0) / dt**3
    return float(np.sum(np.square(jerk)) * dt)


def peak_joint_jerk(v: np.ndarray, dt: float) -> float:
    """Largest ``|d^2 q_dot / dt^2|`` over joints and ticks from second differences of
    the velocities v (K+1, nv) [rad/s^3 or m/s^3]; 0 with fewer than three samples."""
    if len(v) < 3:
        return 0.0
    return float(np.max(np.abs(np.diff(v, n=2, axis=0))) / dt**2)


@dataclass(frozen=True)
class Objectives:
    """The criteria of one motion (units: :data:`UNITS`).

    Attributes:
        time: the time criterion [s]: ``arrival``, or T_f under the objective
            ``reference`` (:func:`time_criterion`).
        arrival: arrival time [s].
        energy: integral of the squared torques [N^2 m^2 s].
        work: mechanical work [J].
        jerk: integral of the squared end-effector jerk [m^2/s^5].
        joint_jerk: peak joint jerk [rad/s^3 or m/s^3].
    """

    time: float
    arrival: float
    energy: float
    work: float
    jerk: float
    joint_jerk: float

    def value(self, name: str) -> float:
        """One criterion by name."""
        return float(getattr(self, name))

    def to_dict(self) -> dict[str, float]:
        """Plain data."""
        return {k: float(v) for k, v in asdict(self).items()}


def time_criterion(objective: str, t_f: float, arrival: float) -> float:
    """The ``time`` criterion [s] under the plan's objective: T_f [s] for
    ``"reference"``, else the arrival time [s] (``"arrival"``, the default)."""
    return float(t_f) if objective == "reference" else float(arrival)


def configurations(robot, dofs: np.ndarray) -> np.ndarray:
    """Pinocchio configurations (N, nq) from joint values per DOF (N, nv), as
    :meth:`~planner.model.robot.RobotModel.q_from_dofs` row by row."""
    model = robot.model
    Q = np.empty((len(dofs), model.nq))
    ids = [j for j in range(1, model.njoints) if model.joints[j].nv == 1]
    for k, j in enumerate(ids):
        iq = model.idx_qs[j]
        if model.joints[j].nq == 2:
            Q[:, iq], Q[:, iq + 1] = np.cos(dofs[:, k]), np.sin(dofs[:, k])
        else:
            Q[:, iq] = dofs[:, k]
    return Q


def frame_poses(robot, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """End-effector positions (N, 3) [m] and rotations (N, 3, 3) in the base frame."""
    import pinocchio as pin

    model, data, fid = robot.model, robot.data, robot.frame_id
    P = np.empty((len(Q), 3))
    R = np.empty((len(Q), 3, 3))
    for k, q in enumerate(Q):
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[fid]
        P[k], R[k] = M.translation, M.rotation
    base = robot.base_placement
    Rb = np.asarray(base.rotation)
    P = (P - np.asarray(base.translation)) @ Rb
    R = np.einsum("ji,njk->nik", Rb, R)
    return P, R


def measure(problem, rollout) -> Objectives | None:
    """The criteria of a full rollout of ``problem`` (None when it never arrives).

    Args:
        problem: the :class:`~planner.evaluation.problem.PlanningProblem` it was simulated for
            (robot, task, goal and arrival tolerances).
        rollout: the rollout, simulated over [0, T_f + settle].
    """
    import pinocchio as pin

    if rollout.diverged or rollout.n_samples == 0:
        return None
    robot, task, goal = problem.robot, problem.task, problem.goal
    P, R = frame_poses(robot, configurations(robot, rollout.q))
    idx = task.indices
    pos_idx = idx[idx < 3]
    rot_idx = idx[idx >= 3] - 3
    pos_err = np.linalg.norm((np.asarray(goal.translation) - P)[:, pos_idx], axis=1)
    speed = joint_speed(rollout.v)
    tol = (problem.arrival.position, problem.arrival.orientation, problem.arrival.velocity)
    rest = RestTest.of(problem)
    at_rest = None
    if rest.scaled:  # the end effector's speed, from the last tick out of position on
        out = np.flatnonzero(pos_err > tol[0])
        at_rest = rest.mask(rollout.q, rollout.v, int(out[-1]) + 1 if out.size else 0)
    rot_err = None
    if rot_idx.size:
        # Only the final run at rest can be arrived: orientation errors before it do not
        # change the arrival index.
        moving = np.flatnonzero(speed > tol[2] if at_rest is None else ~at_rest)
        k0 = int(moving[-1]) + 1 if moving.size else 0
        rot_err = np.full(len(P), np.inf)
        Rg = np.asarray(goal.rotation)
        for k in range(k0, len(P)):
            rot_err[k] = np.linalg.norm(pin.log3(Rg @ R[k].T)[rot_idx])
    k = arrival_index(pos_err, rot_err, speed, tol, at_rest)
    if k is None:
        return None
    dt = problem.settings.dt
    v = rollout.v[: k + 1]
    tau = rollout.tau[:k]
    arrival = float(rollout.t[k])
    return Objectives(
        time=time_criterion(getattr(problem, "objective", "arrival"), rollout.duration,
                            arrival),
        arrival=arrival,
        energy=torque_energy(tau, dt),
        work=mechanical_work(tau, v, dt),
        jerk=squared_jerk_integral(P[: k + 1], dt),
        joint_jerk=peak_joint_jerk(v, dt),
    )
