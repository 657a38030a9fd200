"""A sequence of segments through waypoints, planned as one motion (#24).

Each segment i goes from waypoint i-1 to waypoint i in T_i [s] (``path = "line"``): a
quintic per chart coordinate (the six coordinates of :func:`planner.model.task_space.line_ends`,
one chart around the start orientation for the whole sequence), from (z_i-1, ż_i-1, 0) to
(z_i, ż_i, 0). A waypoint where the arm stops has ż = 0, so the segment is the
straight line of a single move with the quintic's rest-to-rest timing. Through a
pass-through waypoint each position coordinate keeps moving at the mean of the two
segments' average rates, (Δ_i / T_i + Δ_i+1 / T_i+1) / 2, or 0 where the two segments go
opposite ways (the textbook heuristic, Craig, Introduction to Robotics, §7.3); the
orientation coordinates pass at rest. Positions, rates and accelerations are then
continuous at every waypoint; near a pass-through waypoint the path blends the two lines
rather than following each exactly.

The segment durations come from the total T and one weight per segment but the last
(:func:`durations`), so that the GA searches the total with the weights as the timing's
shape parameters (:meth:`planner.evaluation.problem.PlanningProblem.shape_bounds`).

A dwell D_i [s] at a stop holds its waypoint for that time before the next segment: the
reference stays at the waypoint (rates 0) over [end_i, end_i + D_i], and the next segment
starts at its end. Dwells are fixed, not searched; the total T counts them, and the
segments share T - Σ D_i.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.model.task_space import TaskSpace, line_ends
from planner.reference.polynomial import PolynomialTrajectory

WEIGHT_BOUNDS = (0.4, 2.5)  # GA interval of each segment's duration weight [-]
ROTATION_METRE = 0.3  # [m/rad] a turn of 1 rad counts as this much travel in the shares


@dataclass(frozen=True)
class Waypoint:
    """The end of one segment.

    Attributes:
        pose: the end-effector pose in the base frame.
        stop: the arm stops there (the last one always does).
        path: ``"line"`` or ``"joint"`` (:mod:`planner.reference.joint_sequence`).
        label: named in messages and the summary.
        q: the configuration there (Pinocchio, nq): given, or the IK of ``pose``.
        dwell: time the arm holds this waypoint before the next segment [s] (a stop only).
    """

    pose: pin.SE3
    stop: bool = True
    path: str = "line"
    label: str = ""
    q: np.ndarray | None = None
    dwell: float = 0.0


def total_dwell(waypoints: Sequence[Waypoint]) -> float:
    """Σ D_i [s]: the time the sequence holds its stops (0.0 without dwells)."""
    return float(sum(w.dwell for w in waypoints))


def shares(task: TaskSpace, start: pin.SE3, waypoints: Sequence[Waypoint]) -> np.ndarray:
    """Nominal share of each segment in the total time: ∝ sqrt(travel), the scaling of a
    rest-to-rest move's time with its length under an acceleration limit."""
    out, prev = [], start
    for w in waypoints:
        z0, zf = line_ends(task, prev, w.pose)
        d = zf - z0
        out.append(np.sqrt(np.linalg.norm(d[:3]) + ROTATION_METRE * np.linalg.norm(d[3:])
                           + 1e-3))
        prev = w.pose
    s = np.array(out)
    return s / s.sum()


def durations(total: float, nominal: np.ndarray, weights: Sequence[float]) -> np.ndarray:
    """T_i [s] of each segment: total × nominal_i w_i / Σ nominal_j w_j, the last weight 1."""
    w = np.r_[np.asarray(weights, dtype=float), 1.0]
    share = nominal * w
    return float(total) * share / share.sum()


def through_quintics(x: np.ndarray, times: np.ndarray, waypoints: Sequence[Waypoint],
                     moving: slice = slice(None)) -> tuple[PolynomialTrajectory, ...]:
    """One quintic per segment through the points ``x`` (start and one per waypoint,
    (n + 1, k)) in ``times`` [s], at rest at a stop; through a pass-through waypoint the
    coordinates ``moving`` keep the mean of the two segments' average rates, or 0 where
    they go opposite ways (module docstring), the others pass at rest."""
    v = np.zeros_like(x)
    for i in range(1, len(waypoints)):
        if waypoints[i - 1].stop:
            continue
        a = (x[i, moving] - x[i - 1, moving]) / times[i - 1]
        b = (x[i + 1, moving] - x[i, moving]) / times[i]
        v[i, moving] = np.where(a * b > 0.0, 0.5 * (a + b), 0.0)
    return tuple(PolynomialTrajectory.from_boundary(5, times[i], x[i], x[i + 1], v[i],
                                                    v[i + 1])
                 for i in range(len(waypoints)))


class Timeline:
    """Segment times of a motion made of ``pieces`` that start at ``starts`` [s] (the last
    entry is the end), each followed by its dwell (``dwells`` [s], or None: none)."""

    @property
    def duration(self) -> float:
        """Total motion time [s]."""
        return float(self.starts[-1])

    @property
    def ends(self) -> np.ndarray:
        """End time of each segment's motion [s] (its dwell follows)."""
        holds = np.zeros(len(self.pieces)) if self.dwells is None else self.dwells
        return self.starts[1:] - holds

    @property
    def segment_durations(self) -> np.ndarray:
        """T_i [s], dwells not included."""
        return self.ends - self.starts[:-1]


@dataclass(frozen=True)
class SequenceMotion(Timeline):
    """The six chart coordinates along the whole sequence (module docstring).

    Attributes:
        pieces: one quintic per segment, in its own time from 0 (each holds its end
            value past its duration).
        starts: start time of each segment [s]; the last entry is the end.
        stops: whether the arm stops at the end of each segment.
        dwells: the hold after each segment [s] (zeros without dwells).
    """

    pieces: tuple[PolynomialTrajectory, ...]
    starts: np.ndarray
    stops: tuple[bool, ...]
    dwells: np.ndarray | None = None

    @classmethod
    def create(cls, task: TaskSpace, start: pin.SE3, waypoints: Sequence[Waypoint],
               times: Sequence[float]) -> SequenceMotion:
        """The motion from ``start`` through ``waypoints`` with segment durations
        ``times`` [s]."""
        z = [line_ends(task, start, start)[0]]
        z += [line_ends(task, start, w.pose)[1] for w in waypoints]
        T = np.asarray(times, dtype=float)
        return cls.joined(through_quintics(np.array(z), T, waypoints, slice(0, 3)), T,
                          waypoints)

    @classmethod
    def joined(cls, pieces, times: np.ndarray, waypoints: Sequence[Waypoint]
               ) -> SequenceMotion:
        """The segments ``pieces`` of durations ``times`` [s] one after the other, each
        followed by its waypoint's dwell (a dwell of 0 adds exactly nothing)."""
        D = np.array([float(w.dwell) for w in waypoints])
        return cls(tuple(pieces), np.r_[0.0, np.cumsum(times + D)],
                   tuple(w.stop for w in waypoints), D)

    def evaluate(self, t: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """Value (or derivative) at times ``t`` [s], held at the end of a segment during
        its dwell and after the last segment (derivatives: their end values, zero)."""
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.searchsorted(self.starts, t_arr, side="right") - 1, 0,
                    len(self.pieces) - 1)
        out = np.empty((t_arr.size, 6))
        for i, piece in enumerate(self.pieces):
            rows = k == i
            if rows.any():
                out[rows] = piece.evaluate(t_arr[rows] - self.starts[i], derivative)
        return out[0] if np.ndim(t) == 0 else out

    def format(self, task: TaskSpace, digits: int = 4) -> list[str]:
        """One line per segment: its time span and end values of the controlled
        components."""
        lines = []
        for i, piece in enumerate(self.pieces):
            end = piece.evaluate(piece.duration)[task.indices]
            values = ", ".join(f"{c} {x:.{digits}f}" for c, x in
                               zip(task.components, end, strict=True))
            how = "stop" if self.stops[i] else "through"
            end_t = self.ends[i]
            hold = ""
            if self.dwells is not None and self.dwells[i] > 0.0:
                hold = f"; holds {self.dwells[i]:.4f} s to {self.starts[i + 1]:.4f} s"
            lines.append(f"segment {i + 1} ({how}) {self.starts[i]:.4f} to "
                         f"{end_t:.4f} s: line to {values}{hold}")
        return lines
