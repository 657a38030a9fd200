"""The planning problem: everything needed to simulate one candidate motion time T_f.

A candidate is the motion time T_f in [s] (a float) for the ``poly`` timing, or the
tuple (T_f, *shape) for a timing law with shape parameters (:mod:`planner.reference.timing`).
Each candidate is simulated at most once per problem: :meth:`PlanningProblem.evaluate`
and :meth:`PlanningProblem.evaluate_many` cache the verdict per candidate, and the
rollout of the best feasible candidate seen so far is kept, so that recording the chosen
plan (:meth:`PlanningProblem.rollout` with ``record=True``) does not simulate it again.

Evaluations for the search stop a run early once a limit violation is certain (see
:class:`planner.sim.simulator.EarlyStop`): such a run is infeasible whatever follows, its
limit constraints are measured over the whole reference motion, and its arrival
constraints, which can only be judged at the end, are reported as 0 (not judged, no
violation counted). Feasible runs are always simulated in full, so early stopping never
changes which T_f are feasible; it only lowers the total violation of some infeasible
ones by what the skipped settle phase would have added.

Every evaluation also carries the run's arrival time (:func:`.tracking.arrival_time`,
from the error norms the rollout stores) and its objective value: the arrival time
(``objective = "arrival"``) or T_f itself (``"reference"``). "Best" means the feasible
evaluation with the smallest objective value (ties: the smaller T_f).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from planner.control.base import Gains
from planner.control.registry import make_controller
from planner.core.exceptions import ConfigError
from planner.evaluation.constraints import (
    ARRIVAL,
    ArrivalTolerance,
    ConstraintLayout,
    Feasibility,
    evaluate,
)
from planner.evaluation.tracking import arrival_time
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace
from planner.reference.pose import PoseReference
from planner.reference.timing import SmoothedTopp, check_timing, shape_bounds, topp_profile
from planner.sim.backends import Backend, resolve_backend
from planner.sim.rollout import task_coordinates
from planner.sim.simulator import simulate, simulate_batch
from planner.sim.types import EarlyStop, Rollout, SimulationSettings
from planner.spec.defaults import DEFAULTS

OBJECTIVES = ("arrival", "reference")  # what the search minimises: arrival time or T_f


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


@dataclass
class PlanningProblem:
    """A start configuration, a goal pose and a controller on one robot.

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
            :class:`~planner.sim.backends.Backend`; resolved at construction
            (:func:`~planner.sim.backends.resolve_backend`) into the backend object every
            rollout of this problem uses (``problem.backend.name``).
        objective: what a candidate T_f is worth: ``"arrival"``, its arrival time
            (the time the robot needs), or ``"reference"``, T_f itself (the paper's).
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
    controller_law: str = DEFAULTS["controller.law"]

    def __post_init__(self) -> None:
        check_timing(self.timing)
        if self.objective not in OBJECTIVES:
            raise ConfigError(
                f"objective {self.objective!r}: choose one of {', '.join(OBJECTIVES)}"
            )
        self.start = self.robot.frame_pose(self.q0)
        self.controller = make_controller(self.controller_law, self.robot, self.task,
                                          self.gains, self)
        self._profile = None
        self.backend = resolve_backend(self.backend, self.controller)
        self._has_orientation = bool(np.any(~self.task.position_mask))
        self._cache: dict[float, Evaluation] = {}
        self._stop = EarlyStop.from_robot(self.robot)
        self._best: tuple[float, Rollout] | None = None
        self._best_key: tuple[float, float] = (float("inf"), float("inf"))

    @property
    def shape_bounds(self) -> tuple[tuple[float, float], ...]:
        """GA interval of each shape parameter of the timing law (empty for ``poly``)."""
        return shape_bounds(self.timing)

    @property
    def profile(self):
        """The TOPP-RA profile behind the ``topp`` timing (computed once), else None."""
        if self.timing != "topp":
            return None
        if self._profile is None:
            self._profile = topp_profile(self)
        return self._profile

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
        or the straight line timed by the law with shape parameters ``shape``."""
        if self.timing == "topp":
            if len(shape) != 1:
                raise ValueError("the topp timing needs its smoothing fraction")
            law = SmoothedTopp(self.profile, float(shape[0]), float(duration))
            return PoseReference.along_line(self.task, self.start, self.goal, law)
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
        )

    def rollout(self, duration: float, record: bool = False) -> Rollout:
        """Simulate the closed loop for motion time ``duration`` in [s] (in full).

        The best feasible T_f evaluated so far is not simulated again: its stored
        rollout is returned, with the task coordinates added when ``record`` is set.
        """
        key = self.key(duration)
        if self._best is not None and self._best[0] == key:
            return self._with_record(self._best[1], key) if record else self._best[1]
        return simulate(
            self.controller, self.reference(*self.split(key)), self.q0, self.settings,
            record=record, backend=self.backend,
        )

    def _with_record(self, rollout: Rollout, key) -> Rollout:
        """The rollout with z (from its joint positions) and z_d (from its reference)."""
        if rollout.z is not None:
            return rollout
        if self.backend.name == "compiled":  # a rerun measures z in C++: faster than FK here
            return simulate(self.controller, self.reference(*self.split(key)), self.q0,
                            self.settings, record=True, backend=self.backend)
        n = rollout.n_samples
        _, _, z_d = self.reference(*self.split(key)).sample(self.settings.dt, n)
        qs = np.array([self.robot.q_from_dofs(q) for q in rollout.q])
        z = task_coordinates(self.robot, self.task, qs)
        return replace(rollout, z=z, z_d=z_d)

    def check(self, rollout: Rollout) -> Feasibility:
        """Limits and arrival of a rollout (arrival not judged after an early stop)."""
        f = evaluate(rollout, self.robot.limits, self.arrival, self._has_orientation)
        if not rollout.extra.get("early_stop") or f.diverged:
            return f
        g = f.g.copy()
        g[ConstraintLayout(self.robot.nv).arrival] = 0.0
        margins = tuple(m for m in f.margins if m.quantity not in ARRIVAL)
        return Feasibility(margins, g, False)

    def evaluate(self, duration: float) -> Evaluation:
        """Feasibility of motion time ``duration`` in [s]; each value is simulated once."""
        return self.evaluate_many([duration])[0]

    def evaluate_many(
        self, durations: Sequence[float], lockstep: bool | None = None
    ) -> list[Evaluation]:
        """Feasibility of several motion times in [s], simulating the new ones together.

        New values run as one batch (:func:`~planner.sim.simulator.simulate_batch`); a
        value's result depends only on that value, never on the rest of the batch.

        Args:
            durations: motion times in [s]; cached ones are not simulated again.
            lockstep: ignored (every batch runs in lockstep; kept for callers).
        """
        keys = [self.key(d) for d in durations]
        new = list(dict.fromkeys(k for k in keys if k not in self._cache))
        rollouts = simulate_batch(
            self.controller,
            [self.reference(*self.split(k)) for k in new],
            self.q0,
            self.settings,
            stop=self._stop,
            backend=self.backend,
        )
        for key, ro in zip(new, rollouts, strict=True):
            self.adopt(self.judge(key, ro), ro)
        return [self._cache[k] for k in keys]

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

    def adopt(self, evaluation: Evaluation, rollout: Rollout | None = None) -> bool:
        """Record an evaluation (for example one made in another process).

        Args:
            evaluation: the verdict for its duration.
            rollout: its rollout, kept if it is the best feasible one so far.

        Returns:
            True when ``rollout`` was kept.
        """
        self._cache.setdefault(evaluation.key, evaluation)
        if rollout is None or not evaluation.feasible:
            return False
        key = (evaluation.value, evaluation.duration, *evaluation.shape)
        if self._best is None or key < self._best_key:
            self._best = (evaluation.key, rollout)
            self._best_key = key
            return True
        return False

    def has_evaluated(self, duration) -> bool:
        """True when candidate ``duration`` is in the cache."""
        return self.key(duration) in self._cache

    @property
    def best_rollout(self) -> Rollout | None:
        """Rollout of the best feasible evaluation so far (None before any)."""
        return None if self._best is None else self._best[1]

    def is_best(self, duration) -> bool:
        """True when candidate ``duration`` is the best feasible one seen so far."""
        return self._best is not None and self._best[0] == self.key(duration)

    @property
    def n_simulations(self) -> int:
        """Distinct motion times simulated so far."""
        return len(self._cache)
