"""How well the simulated end effector follows its reference: arrival time and overshoot.

Arrival time: the first controller tick from which the end effector stays within the
arrival tolerances of the goal (position [m], orientation [rad] over the controlled
components) with the arm at rest (every joint, ``max |q_dot| <=`` the rest tolerance; under
``--arrival-band scaled`` the end effector's speed, :mod:`planner.evaluation.rest`) until
the end of the simulated horizon. None when the last tick is not arrived.
:func:`measure` computes it from the forward kinematics of every tick (the oracle);
:func:`arrival_time` from the error norms the rollout stored at every tick (cheap,
for every candidate of the search), with forward kinematics only for the ticks before
the reference ends that are arrived. :func:`track` is :func:`measure` on these stored
norms and the recorded coordinates, for a result.

Overshoot, two readings of the paper's "độ quá điều chỉnh" (it does not define it):

- per component: the largest excursion past the goal, ``max_t (z_i - zf_i) sign(zf_i -
  z0_i)``, over the travel ``|zf_i - z0_i|``; 0 when the component never passes its goal,
  undefined when it travels no farther than its arrival tolerance;
- along the path: the largest progress past the end of the straight line, ``max_t s(t)
  - 1`` with ``s = (p - p0)·(pf - p0) / |pf - p0|^2`` over the controlled position
  components.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.evaluation.rest import RestTest
from planner.sim.types import joint_speed

OVERSHOOT_DEFINITION = (
    "overshoot per component: its largest excursion past the goal, max_t (z_i - zf_i) "
    "sign(zf_i - z0_i), over its travel |zf_i - z0_i| (commanded goal, the reading of "
    "the paper's single figure is the largest of these); along the path: the largest "
    "progress past the end of the straight position path over its length; ISO 9283 "
    "7.5: the largest distance from the attained pose after first entering the band "
    "(0 if it never leaves it again)"
)

TRAVEL_EPS = 1e-9  # [m] or [rad]: a component that does not travel has no overshoot


def arrival_index(
    pos_err: np.ndarray, rot_err: np.ndarray | None, speed: np.ndarray, tol: Sequence[float],
    at_rest: np.ndarray | None = None,
) -> int | None:
    """First index from which every sample is arrived, or None if the last one is not.

    Args:
        pos_err: position error to the goal per sample in [m].
        rot_err: orientation error per sample in [rad], or None when no orientation is
            controlled.
        speed: largest joint speed per sample in [rad/s] or [m/s].
        tol: (position [m], orientation [rad], speed) tolerances.
        at_rest: per sample, at rest (:class:`~planner.evaluation.rest.RestTest`); it
            replaces the test of ``speed`` against ``tol[2]`` when given.
    """
    ok = (pos_err <= tol[0]) & (speed <= tol[2] if at_rest is None else at_rest)
    if rot_err is not None:
        ok &= rot_err <= tol[1]
    if ok.size == 0 or not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return 0 if bad.size == 0 else int(bad[-1]) + 1


def arrival_time(problem, rollout) -> float | None:
    """Arrival time in [s] of a rollout of ``problem`` from its stored error norms.

    From the tick the reference ends (:attr:`~planner.sim.simulator.Rollout.motion_end`)
    the reference holds the goal, so the stored task error norms (``e_pos``, ``e_rot``)
    are the errors to the goal. Ticks before it are judged with forward kinematics,
    walking back from the end of the motion only while they are arrived (usually one).
    The same tick as :func:`measure` (to rounding of the error norms).

    Returns:
        None when the run diverged, was stopped early, or is not arrived at its last
        tick (did not arrive within the horizon).
    """
    n = rollout.n_samples
    if rollout.diverged or rollout.extra.get("early_stop") or n == 0:
        return None
    if rollout.e_pos is None:
        return measure(problem, rollout).arrival_time
    tol = problem.arrival
    rest = RestTest.of(problem)
    m = min(max(rollout.motion_end, 0), n - 1)
    pose_ok = (rollout.e_pos[m:] <= tol.position) & (rollout.e_rot[m:] <= tol.orientation)
    k = rest.first_arrived(pose_ok, rollout.q[m:], rollout.v[m:])
    if k is None:
        return None
    if k > 0:
        return float(rollout.t[m + k])
    robot, task = problem.robot, problem.task
    has_rot = bool(np.any(~task.position_mask))
    k = m
    while k > 0 and rest.at(rollout.q[k - 1], rollout.v[k - 1]):
        e_p, e_r = task.split_error(robot.frame_pose(robot.q_from_dofs(rollout.q[k - 1])),
                                    problem.goal)
        if e_p > tol.position or (has_rot and e_r > tol.orientation):
            break
        k -= 1
    return float(rollout.t[k])


def component_overshoot(
    z: np.ndarray, z0: np.ndarray, zf: np.ndarray, min_travel: np.ndarray | float = TRAVEL_EPS
) -> np.ndarray:
    """Per component: excursion past the goal over the travel (NaN where no travel).

    Args:
        z: measured coordinates, (N, m).
        z0, zf: start and goal coordinates, (m,).
        min_travel: per component (or one value), the travel [m] or [rad] at or below
            which a component counts as not moving: a ratio to a travel inside the
            arrival tolerance would only measure rounding.
    """
    travel = zf - z0
    moves = np.abs(travel) > np.maximum(min_travel, TRAVEL_EPS)
    past = (z - zf) * np.sign(travel)
    out = np.full(z.shape[1], np.nan)
    out[moves] = np.maximum(past[:, moves].max(axis=0), 0.0) / np.abs(travel[moves])
    return out


def path_overshoot(p: np.ndarray, p0: np.ndarray, pf: np.ndarray) -> float:
    """Largest progress past the end of the straight line p0 -> pf (0 if never; NaN if
    p0 = pf). ``p`` is (N, k) over the controlled position components."""
    d = pf - p0
    length2 = float(d @ d)
    if length2 <= TRAVEL_EPS**2:
        return float("nan")
    s = (p - p0) @ d / length2
    return max(float(s.max()) - 1.0, 0.0)


@dataclass(frozen=True)
class Tracking:
    """Arrival and overshoot of one simulated motion.

    Attributes:
        arrival_time: [s] from the start, None if not arrived within the horizon.
        overshoot: per controlled component, fraction of its travel (NaN: no travel).
        path_overshoot: progress past the end of the straight position path, fraction.
    """

    arrival_time: float | None
    overshoot: dict[str, float]
    path_overshoot: float

    def to_dict(self) -> dict:
        """Plain data (None for NaN)."""

        def num(x):
            return None if x is None or not np.isfinite(x) else float(x)

        return {
            "arrival_time": num(self.arrival_time),
            "overshoot": {k: num(v) for k, v in self.overshoot.items()},
            "path_overshoot": num(self.path_overshoot),
        }


def track(problem, rollout) -> Tracking:
    """:func:`measure` from what the rollout stored: :func:`arrival_time` and the
    recorded coordinates ``z`` (falls back to :func:`measure` without them)."""
    if rollout.z is None or rollout.e_pos is None:
        return measure(problem, rollout)
    arrival = arrival_time(problem, rollout)
    return _overshoot(problem, rollout.z, arrival)


def _overshoot(problem, z: np.ndarray, arrival: float | None) -> Tracking:
    task = problem.task
    idx = task.indices
    z0 = task.coordinates(problem.start)[idx]
    zf = task.coordinates(problem.goal)[idx]
    floor = np.where(task.position_mask, problem.arrival.position, problem.arrival.orientation)
    over = component_overshoot(z, z0, zf, floor)
    pos = task.position_mask
    return Tracking(
        arrival,
        dict(zip(task.components, over.tolist(), strict=True)),
        path_overshoot(z[:, pos], z0[pos], zf[pos]) if pos.any() else float("nan"),
    )


def measure(problem, rollout) -> Tracking:
    """Arrival time and overshoot of a recorded rollout of ``problem``."""
    robot, task = problem.robot, problem.task
    qs = np.array([robot.q_from_dofs(q) for q in rollout.q])
    errors = np.array([task.split_error(robot.frame_pose(q), problem.goal) for q in qs])
    has_rot = bool(np.any(~task.position_mask))
    tol = (problem.arrival.position, problem.arrival.orientation, problem.arrival.velocity)
    rest = RestTest.of(problem)
    k = arrival_index(errors[:, 0], errors[:, 1] if has_rot else None,
                      joint_speed(rollout.v), tol,
                      rest.mask(rollout.q, rollout.v) if rest.scaled else None)
    idx = task.indices
    z = rollout.z if rollout.z is not None else np.array(
        [task.coordinates(robot.frame_pose(q))[idx] for q in qs]
    )
    return _overshoot(problem, z, None if k is None else float(rollout.t[k]))
