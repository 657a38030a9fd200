"""``--timing topp`` for a sequence whose every waypoint is a stop (#24).

Each segment is a rest-to-rest straight line in the sequence's chart (the line of
:class:`planner.reference.sequence.SequenceMotion`), timed like a single move's ``topp``
reference: the TOPP-RA profile of that segment's joint path (velocity and torque limits,
perfect tracking, :mod:`planner.reference.topp`), smoothed by the triangular moving
average of full width w T0_i and stretched to the segment's duration T_i
(:class:`~planner.reference.timing.SmoothedTopp`).
The joint path of segment i starts where segment i - 1's ended, so the branch is the one
a controller follows from the start.

The nominal share of segment i in the moving time is T0_i / Σ T0_j, its share in the
time-optimal (perfectly tracked) sequence; the GA searches one weight per segment but the
last on top of it, and one smoothing fraction w for every segment.

A pass-through waypoint has no such timing: TOPP-RA times a path from rest to rest, and a
line through a waypoint at speed would need the blend of the ``poly`` sequence, whose
path is not each segment's line. Such sequences are refused (:func:`check_all_stops`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from planner.core.exceptions import ConfigError, InputError, option
from planner.model.task_space import TaskSpace, line_ends
from planner.reference.sequence import SequenceMotion, Waypoint
from planner.reference.timing import (
    PATH_POINTS,
    SMOOTHING_BOUNDS,
    TOPP_GRID,
    SmoothedTopp,
    StraightLine,
    ToppProfile,
)


@dataclass(frozen=True)
class SegmentPath:
    """What :func:`planner.reference.topp.joint_path` needs of one segment (a
    :class:`~planner.reference.topp.PathProblem`): rest to rest from ``start`` at
    configuration ``q0`` to ``goal``."""

    robot: Any
    task: TaskSpace
    start: pin.SE3
    goal: pin.SE3
    q0: np.ndarray
    v0: Any = None
    vf: Any = None
    a0: Any = None
    af: Any = None


def check_all_stops(waypoints: Sequence[Waypoint]) -> None:
    """Raise ConfigError naming the first pass-through waypoint (module docstring)."""
    for k, w in enumerate(waypoints):
        if not w.stop:
            name = w.label or f"segment {k + 1}"
            raise ConfigError(
                f"{option('timing')} topp times each segment from rest to rest, but "
                f"'{name}' is passed through; set stop = true there, or use "
                f"{option('timing')} poly for a sequence with pass-through points")


def segment_profiles(robot, task: TaskSpace, start: pin.SE3, q0: np.ndarray,
                     waypoints: Sequence[Waypoint], n_grid: int = TOPP_GRID
                     ) -> tuple[ToppProfile, ...]:
    """The TOPP-RA profile of every segment's line, each joint path continuing from the
    previous one's end.

    Raises:
        ConfigError: a segment without an admissible timing (named, with the reason).
    """
    from planner.reference import topp

    out, pose, q = [], start, np.asarray(q0, dtype=float)
    for k, w in enumerate(waypoints):
        seg = SegmentPath(robot, task, pose, w.pose, q)
        try:
            path = topp.joint_path(seg, PATH_POINTS)
            grid, speed = topp.toppra_speeds(seg, path, n_grid)
        except InputError as exc:
            name = w.label or f"segment {k + 1}"
            raise ConfigError(f"{option('timing')} topp needs the TOPP-RA timing of "
                              f"segment '{name}': {exc}") from None
        out.append(ToppProfile.from_speeds(grid, speed))
        pose, q = w.pose, robot.q_from_dofs(path.q[-1])
    return tuple(out)


def topp_shares(profiles: Sequence[ToppProfile]) -> np.ndarray:
    """T0_i / Σ T0_j: each segment's share of the time-optimal sequence."""
    t0 = np.array([p.duration for p in profiles])
    return t0 / t0.sum()


def shape_bounds(n_segments: int) -> tuple[tuple[float, float], ...]:
    """GA intervals of the shape (weights of every segment but the last, then w)."""
    from planner.reference.sequence import WEIGHT_BOUNDS

    return (WEIGHT_BOUNDS,) * (n_segments - 1) + (SMOOTHING_BOUNDS,)


def topp_motion(task: TaskSpace, start: pin.SE3, waypoints: Sequence[Waypoint],
                times: Sequence[float], profiles: Sequence[ToppProfile], smoothing: float
                ) -> SequenceMotion:
    """The all-stop sequence with segment durations ``times`` [s], each line timed by its
    smoothed TOPP-RA profile with smoothing fraction ``smoothing`` [-]."""
    T = np.asarray(times, dtype=float)
    z = [line_ends(task, start, start)[0]]
    z += [line_ends(task, start, w.pose)[1] for w in waypoints]
    pieces = [StraightLine(z[i], z[i + 1], SmoothedTopp(profiles[i], float(smoothing),
                                                       float(T[i])))
              for i in range(len(waypoints))]
    return SequenceMotion.joined(pieces, T, waypoints)
