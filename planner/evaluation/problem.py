"""The planning problem: everything needed to simulate one candidate motion time T_f.

A candidate is the motion time T_f in [s] (a float) for the ``poly`` timing, or the
tuple (T_f, *shape) for a timing law with shape parameters (:mod:`planner.reference.timing`).
The problem is immutable and runs nothing by itself: the evaluations of a search (the
cache, the best rollout, the counters and the backend) belong to the
:class:`~planner.evaluation.evaluator.Evaluator` made for it. This module holds what an
evaluation is (:class:`Evaluation`) and how a rollout is judged (:meth:`PlanningProblem.check`,
:meth:`PlanningProblem.judge`).

Every evaluation also carries the run's arrival time (:func:`.tracking.arrival_time`,
from the error norms the rollout stores) and its objective value: the arrival time
(``objective = "arrival"``) or T_f itself (``"reference"``). "Best" means the feasible
evaluation with the smallest objective value (ties: the smaller T_f).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from planner.control.base import Gains
from planner.control.registry import make_controller
from planner.core.exceptions import ConfigError, option
from planner.evaluation.constraints import (
    ARRIVAL,
    CLEARANCE,
    ArrivalTolerance,
    ConstraintLayout,
    Feasibility,
    Margin,
    evaluate,
)
from planner.evaluation.tracking import arrival_time
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace, line_ends
from planner.reference.joint_line import JointImage, JointLine, UnitPolynomial
from planner.reference.joint_sequence import JointSequence
from planner.reference.pose import PoseReference
from planner.reference.sequence import (
    WEIGHT_BOUNDS,
    SequenceMotion,
    Waypoint,
    durations,
    shares,
    total_dwell,
)
from planner.reference.timing import SmoothedTopp, check_timing, shape_bounds, topp_profile
from planner.sim.backends import Backend, resolve_backend
from planner.sim.simulator import simulate
from planner.sim.types import Rollout, SimulationSettings
from planner.spec.defaults import DEFAULTS

if TYPE_CHECKING:  # a plan without a scene does not load the collision modules
    from planner.scene.collision import CollisionModel

OBJECTIVES = ("arrival", "reference")  # what the search minimises: arrival time or T_f
PATHS = ("line", "joint")  # the end-effector line, or straight in joint space


def check_path(problem) -> None:
    """Raise ConfigError for an unknown path, or a joint path without a goal
    configuration or with moving boundary rates."""
    if problem.path not in PATHS:
        raise ConfigError(f"path {problem.path!r}: choose one of {', '.join(PATHS)}")
    if problem.path != "joint":
        return
    if problem.waypoints:
        raise ConfigError(f"{option('path')} joint is a single move; for a sequence set "
                          "path = \"joint\" in its [[segment]] entries (no --via)")
    if problem.goal_q is None:
        raise ConfigError(f"{option('path')} joint needs the goal configuration; give "
                          f"{option('goal_q')} (or {option('goal')}, solved by IK)")
    moving = [k for k in ("v0", "vf", "a0", "af") if getattr(problem, k) is not None
              and np.any(np.asarray(getattr(problem, k), dtype=float) != 0.0)]
    if moving:
        raise ConfigError(f"{option('path')} joint is rest to rest; drop {option(moving[0])} "
                          f"or use {option('path')} line")


@dataclass
class Evaluation:
    """Outcome of one candidate T_f.

    Attributes:
        duration: T_f in [s].
        feasibility: limit and arrival checks of the simulated motion.
        early_stop: the run was stopped at a certain limit violation; arrival was not
            judged (its constraints read 0).
        arrival_time: [s] from the start, None if not arrived within the horizon (or
            not judged).
        value: the objective value in [s]: the arrival time or T_f (see
            :attr:`PlanningProblem.objective`); the end of the horizon when the run did
            not arrive (it is infeasible then).
        shape: the timing law's shape parameters (empty for ``poly``).
    """

    duration: float
    feasibility: Feasibility
    early_stop: bool = False
    arrival_time: float | None = None
    value: float = float("nan")
    shape: tuple[float, ...] = ()

    @property
    def key(self) -> float | tuple[float, ...]:
        """The candidate: T_f, or (T_f, *shape)."""
        return (self.duration, *self.shape) if self.shape else self.duration

    def __post_init__(self) -> None:
        if self.value != self.value:  # NaN: not given, the reference objective
            self.value = self.duration

    @property
    def feasible(self) -> bool:
        """True when every constraint holds."""
        return self.feasibility.feasible


@dataclass(frozen=True, eq=False)
class PlanningProblem:
    """A start configuration, a goal pose and a controller on one robot: immutable; it
    holds no run state (the cache, the counters and the backend of a search belong to the
    :class:`~planner.evaluation.evaluator.Evaluator` made per solve).

    Attributes:
        robot: the robot model.
        task: the controlled end-effector components.
        gains: controller gains.
        q0: start configuration (Pinocchio, nq).
        goal: goal pose in the base frame.
        order: 3 (cubic) or 5 (quintic).
        settings: controller rate, integrator substeps, settle time.
        arrival: arrival tolerances.
        v0, vf, a0, af: boundary rates of the reference per component (zero if None).
        backend: who simulates: ``"auto"``, ``"python"``, ``"compiled"`` or a
            :class:`~planner.sim.backends.Backend`; a name is checked and resolved at
            construction (:func:`~planner.sim.backends.resolve_backend`): ``"auto"``
            becomes ``"python"`` or ``"compiled"`` (:attr:`backend_name`). Each evaluator
            makes its own backend object (:meth:`new_backend`).
        objective: what a candidate T_f is worth: ``"arrival"``, its arrival time
            (the time the robot needs), or ``"reference"``, T_f itself (the paper's).
        collision: the work cell's collision model; with one, the constraint vector
            ends with the clearance row (:meth:`check`).
        waypoints: a sequence of segments (:mod:`planner.reference.sequence`), the last
            at ``goal``; empty for a single move. T_f is then the total time and the
            shape parameters are the duration weights of every segment but the last; the
            waypoints' dwells (:attr:`dwell`) count in T_f and are not searched.
        path: ``"line"`` (the straight end-effector line) or ``"joint"`` (straight in
            joint space from q0 to ``goal_q``, :mod:`planner.reference.joint_line`).
        goal_q: the goal configuration (Pinocchio, nq); needed by ``path = "joint"``.
        posture: goal joint values per DOF [rad or m] toward which the joint path of
            the line resolves the joints the task leaves free
            (:func:`planner.reference.topp.joint_path`; the joint-space laws given a goal
            configuration), or None: minimum-norm steps.
    """

    robot: RobotModel
    task: TaskSpace
    gains: Gains
    q0: np.ndarray
    goal: pin.SE3
    order: int = DEFAULTS["task.order"]
    settings: SimulationSettings = field(default_factory=SimulationSettings)
    arrival: ArrivalTolerance = field(default_factory=ArrivalTolerance)
    v0: Sequence[float] | None = None
    vf: Sequence[float] | None = None
    a0: Sequence[float] | None = None
    af: Sequence[float] | None = None
    backend: str | Backend = DEFAULTS["simulation.backend"]
    objective: str = DEFAULTS["search.objective"]
    timing: str = DEFAULTS["task.timing"]
    topp_grid: int = DEFAULTS["task.topp_grid"]
    controller_law: str = "jtpd"
    collision: CollisionModel | None = None
    waypoints: tuple[Waypoint, ...] = ()
    path: str = DEFAULTS["task.path"]
    goal_q: np.ndarray | None = None
    posture: np.ndarray | None = None

    def __post_init__(self) -> None:
        check_timing(self.timing, self.topp_grid)
        check_path(self)
        if self.objective not in OBJECTIVES:
            raise ConfigError(
                f"objective {self.objective!r}: choose one of {', '.join(OBJECTIVES)}"
            )
        object.__setattr__(self, "start", self.robot.frame_pose(self.q0))
        object.__setattr__(self, "controller", make_controller(
            self.controller_law, self.robot, self.task, self.gains, self))
        resolved = resolve_backend(self.backend, self.controller)  # fails early if unusable
        if not isinstance(self.backend, Backend):
            object.__setattr__(self, "backend", resolved.name)
        object.__setattr__(self, "_has_orientation", bool(np.any(~self.task.position_mask)))
        if self.waypoints:
            if self.timing == "topp":  # shares from the segments' TOPP-RA profiles, later
                from planner.reference.sequence_topp import check_all_stops

                if self.waypoints[0].path == "joint":
                    raise ConfigError(f"{option('timing')} topp times line segments; joint "
                                      f"segments are timed by their quintics: use "
                                      f"{option('timing')} poly")
                check_all_stops(self.waypoints)
            else:
                object.__setattr__(self, "_shares", shares(self.task, self.start,
                                                           self.waypoints))

    @property
    def backend_name(self) -> str:
        """``"python"`` or ``"compiled"`` (or the given backend object's name)."""
        return self.backend.name if isinstance(self.backend, Backend) else self.backend

    @property
    def shape_bounds(self) -> tuple[tuple[float, float], ...]:
        """GA interval of each shape parameter of the timing law (empty for ``poly``; a
        sequence: one duration weight per segment but the last)."""
        if self.waypoints and self.timing == "topp":
            from planner.reference import sequence_topp

            return sequence_topp.shape_bounds(len(self.waypoints))
        if len(self.waypoints) > 1:
            return (WEIGHT_BOUNDS,) * (len(self.waypoints) - 1)
        return shape_bounds(self.timing)

    @property
    def shape_names(self) -> tuple[str, ...]:
        """Names of the shape parameters, in :attr:`shape_bounds` order."""
        from planner.reference.timing import shape_names

        if not self.waypoints:
            return shape_names(self.timing)
        weights = tuple(f"weight_{k + 1}" for k in range(len(self.waypoints) - 1))
        return (*weights, "smoothing") if self.timing == "topp" else weights

    @property
    def dwell(self) -> float:
        """Σ of the sequence's dwells [s] (0.0 for one move or no dwell): the part of T_f
        the arm holds its stops."""
        return total_dwell(self.waypoints)

    def segment_durations(self, duration: float, shape: Sequence[float] = ()) -> np.ndarray:
        """T_i [s] of each segment for total ``duration`` [s] (dwells included) and the
        weights ``shape``: the segments share ``duration`` minus the dwells."""
        moving = duration - self.dwell
        if not moving > 0.0:
            raise ConfigError(f"T_f = {duration:g} s leaves no time to move after the "
                              f"dwells ({self.dwell:g} s); raise {option('t_min')}")
        if self.timing == "topp":  # the weights, then the smoothing
            from planner.reference.sequence_topp import topp_shares

            if "_shares" not in self.__dict__:
                object.__setattr__(self, "_shares", topp_shares(self.segment_profiles))
            shape = tuple(shape)[:-1]
        return durations(moving, self.__dict__["_shares"], shape)

    @property
    def segment_profiles(self):
        """The TOPP-RA profile of each segment of a ``topp`` sequence (computed once)."""
        if "_profiles" not in self.__dict__:
            from planner.reference.sequence_topp import segment_profiles

            object.__setattr__(self, "_profiles", segment_profiles(
                self.robot, self.task, self.start, self.q0, self.waypoints, self.topp_grid))
        return self.__dict__["_profiles"]

    @property
    def toppra_duration(self) -> float:
        """The TOPP-RA (perfect-tracking) time of the ``topp`` timing's path [s]: the
        single line's, or the sum over a sequence's segments (dwells not included)."""
        if self.waypoints:
            return float(sum(p.duration for p in self.segment_profiles))
        return self.profile.duration

    @property
    def profile(self):
        """The TOPP-RA profile behind the ``topp`` timing (computed once), else None."""
        if self.timing != "topp":
            return None
        if "_profile" not in self.__dict__:  # derived from the fields, computed once
            object.__setattr__(self, "_profile", topp_profile(self, self.topp_grid))
        return self.__dict__["_profile"]

    @property
    def joint_image(self) -> JointImage:
        """The end-effector image of the joint path (``path = "joint"``, computed once)."""
        if "_image" not in self.__dict__:
            from planner.reference.topp import PATH_POINTS, joint_path

            object.__setattr__(self, "_image", JointImage.create(
                self.robot, self.task, joint_path(self, PATH_POINTS)))
        return self.__dict__["_image"]

    def key(self, candidate) -> float | tuple[float, ...]:
        """The cache key of a candidate: float T_f (``poly``) or (T_f, *shape)."""
        if not self.shape_bounds:
            return float(candidate)
        return tuple(float(x) for x in candidate)

    @staticmethod
    def split(key) -> tuple[float, tuple[float, ...]]:
        """(T_f, shape) of a candidate key."""
        if isinstance(key, tuple):
            return key[0], key[1:]
        return float(key), ()

    def reference(self, duration: float, shape: Sequence[float] = ()) -> PoseReference:
        """The reference for motion time ``duration`` in [s]: the polynomial (``poly``),
        or the straight line timed by the law with shape parameters ``shape``; for a
        sequence the segments, ``duration`` the total and ``shape`` the weights."""
        if self.waypoints:
            times = self.segment_durations(duration, shape)
            if self.waypoints[0].path == "joint":
                motion = JointSequence.create(self.robot, self.task, self.q0, self.waypoints,
                                              times)
            elif self.timing == "topp":
                from planner.reference.sequence_topp import topp_motion

                motion = topp_motion(self.task, self.start, self.waypoints, times,
                                     self.segment_profiles, float(tuple(shape)[-1]))
            else:
                motion = SequenceMotion.create(self.task, self.start, self.waypoints, times)
            return PoseReference(self.task, None, motion)
        if self.timing == "topp":
            if len(shape) != 1:
                raise ValueError("the topp timing needs its smoothing fraction")
            law = SmoothedTopp(self.profile, float(shape[0]), float(duration))
            if self.path == "joint":
                return PoseReference(self.task, None, JointLine(self.joint_image, law))
            return PoseReference.along_line(self.task, self.start, self.goal, law,
                                            self.line_ends)
        if self.path == "joint":
            law = UnitPolynomial(self.order, float(duration))
            return PoseReference(self.task, None, JointLine(self.joint_image, law))
        return PoseReference.create(
            self.task,
            self.start,
            self.goal,
            self.order,
            duration,
            self.v0,
            self.vf,
            self.a0,
            self.af,
            self.line_ends,
        )

    @property
    def line_ends(self) -> tuple[np.ndarray, np.ndarray]:
        """The chart coordinates (6,) of the start and the goal pose, the ends of the
        straight path (:func:`planner.model.task_space.line_ends`, computed once)."""
        if "_ends" not in self.__dict__:
            ends = line_ends(self.task, self.start, self.goal)
            for z in ends:  # shared by every reference of the problem
                z.flags.writeable = False
            object.__setattr__(self, "_ends", ends)
        return self.__dict__["_ends"]

    def new_backend(self) -> Backend:
        """A backend of this problem's kind (a fresh one, so that its kernels belong to its
        caller: an :class:`~planner.evaluation.evaluator.Evaluator` per solve), or the
        backend object the problem was given."""
        if isinstance(self.backend, Backend):
            return self.backend
        return resolve_backend(self.backend, self.controller)

    def rollout(self, duration, record: bool = False, backend: Backend | None = None) -> Rollout:
        """Simulate the closed loop for candidate ``duration`` (T_f in [s], or
        (T_f, *shape)) once, in full, on ``backend`` (default: a new one,
        :meth:`new_backend`). Nothing is cached: a search evaluates through an
        :class:`~planner.evaluation.evaluator.Evaluator`."""
        key = self.key(duration)
        return simulate(
            self.controller, self.reference(*self.split(key)), self.q0, self.settings,
            record=record, backend=backend or self.new_backend(),
        )

    @property
    def layout(self) -> ConstraintLayout:
        """Where each constraint sits in g."""
        return ConstraintLayout(self.robot.nv, self.collision is not None)

    @property
    def n_constraints(self) -> int:
        """Length of the constraint vector g."""
        return self.layout.size

    def check(self, rollout: Rollout, full: bool = False) -> Feasibility:
        """Limits and arrival of a rollout (arrival not judged after an early stop), and
        the clearance with a scene.

        The clearance is judged (:meth:`clearance`) on a run that meets every other
        constraint, or on any run when ``full`` is set; otherwise its row reads 0 (not
        judged: the run is infeasible anyway), which spares the distance computations
        for most of the GA's infeasible individuals.
        """
        f = evaluate(rollout, self.robot.limits, self.arrival, self._has_orientation,
                     self.robot)
        layout = self.layout
        if f.diverged:
            if layout.clearance:
                g = np.full(layout.size, f.g[0])
                return Feasibility((), g, True)
            return f
        g, margins = f.g, f.margins
        if rollout.extra.get("early_stop"):
            g = g.copy()
            g[layout.arrival] = 0.0
            margins = tuple(m for m in margins if m.quantity not in ARRIVAL)
        if not layout.clearance:
            return f if g is f.g else Feasibility(margins, g, False)
        g = np.append(g, 0.0)
        if full or not np.any(g > 0.0):
            m = self.clearance(rollout, exact=full)
            if m is not None:
                g[-1] = m.g
                margins = (*margins, m)
        return Feasibility(margins, g, False)

    def clearance(self, rollout: Rollout, exact: bool = True) -> Margin | None:
        """The clearance margin of a run: the smallest distance between two bodies at the
        ticks, or the lower bound between two ticks when a contact there cannot be ruled
        out (:mod:`planner.scene.collision`); None without pairs to check. Whether the
        clearance holds is exact either way; how far above it the smallest distance is,
        to 2 mm + 20 % of that (``exact``) or + 90 % (the search's runs)."""
        from planner.scene.collision import SEARCH_TOLERANCE, TOLERANCE

        cm = self.collision
        if cm is None or not cm.pairs:
            return None
        r = cm.clearance_of(rollout.q, rollout.v, self.settings.dt,
                            TOLERANCE if exact else SEARCH_TOLERANCE)
        c = cm.clearance
        scale = c if c > 0 else 1e-3  # a clearance of 0: g in units of 1 mm
        peak, time, bodies = r.distance, r.time, r.bodies
        g = (c - peak) / scale
        if r.between <= 0.0 and r.between < peak:  # contact possible between two ticks
            peak, time, bodies = r.between, r.between_time, r.between_bodies
            g = max(g, (c - peak) / scale)
        detail = ""
        if r.contact is not None:
            t, a, b = r.contact
            obstacle = next((n for n in (b, a) if n in cm.obstacle_names), None)
            what = f"obstacle '{obstacle}'" if obstacle else f"'{b}'"
            other = a if obstacle != a else b
            detail = (f"'{other}' hits {what}, first contact at t = {t:.3f} s (closest "
                      f"{r.distance * 1e3:.1f} mm, clearance {c * 1e3:g} mm)")
        return Margin(f"{bodies[0]} ~ {bodies[1]}", CLEARANCE, peak, c, time, g,
                      tuple(bodies), detail)

    def judge(self, duration, rollout: Rollout) -> Evaluation:
        """The evaluation of a rollout for candidate ``duration`` (T_f in [s], or
        (T_f, *shape))."""
        duration, shape = self.split(self.key(duration))
        feasibility = self.check(rollout)
        arrived = arrival_time(self, rollout)
        if self.objective == "reference":
            value = float(duration)
        elif arrived is not None:
            value = arrived
        else:  # not arrived (infeasible): the end of the horizon
            value = float(duration) + self.settings.settle
        return Evaluation(float(duration), feasibility, bool(rollout.extra.get("early_stop")),
                          arrived, value, shape)
