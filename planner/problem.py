"""The planning problem: everything needed to simulate one candidate motion time T_f."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .constraints import ArrivalTolerance, Feasibility, evaluate
from .controller import Gains, JtPDController
from .reference import PoseReference
from .robot import RobotModel
from .simulator import Rollout, SimulationSettings, simulate
from .task_space import TaskSpace


@dataclass
class Evaluation:
    """Outcome of one candidate T_f.

    Attributes:
        duration: T_f in [s].
        feasibility: limit and arrival checks of the simulated motion.
    """

    duration: float
    feasibility: Feasibility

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
    """

    robot: RobotModel
    task: TaskSpace
    gains: Gains
    q0: np.ndarray
    goal: pin.SE3
    order: int = 5
    settings: SimulationSettings = field(default_factory=SimulationSettings)
    arrival: ArrivalTolerance = field(default_factory=ArrivalTolerance)
    v0: Sequence[float] | None = None
    vf: Sequence[float] | None = None
    a0: Sequence[float] | None = None
    af: Sequence[float] | None = None

    def __post_init__(self) -> None:
        self.start = self.robot.frame_pose(self.q0)
        self.controller = JtPDController(self.robot, self.task, self.gains)
        self._has_orientation = bool(np.any(~self.task.position_mask))
        self._cache: dict[float, Evaluation] = {}

    def reference(self, duration: float) -> PoseReference:
        """The polynomial reference for motion time ``duration`` in [s]."""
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
        """Simulate the closed loop for motion time ``duration`` in [s]."""
        return simulate(
            self.controller, self.reference(duration), self.q0, self.settings, record=record
        )

    def check(self, rollout: Rollout) -> Feasibility:
        """Limits and arrival of a rollout."""
        return evaluate(rollout, self.robot.limits, self.arrival, self._has_orientation)

    def evaluate(self, duration: float) -> Evaluation:
        """Feasibility of motion time ``duration`` in [s]; each value is simulated once."""
        key = float(duration)
        hit = self._cache.get(key)
        if hit is None:
            hit = Evaluation(key, self.check(self.rollout(key)))
            self._cache[key] = hit
        return hit

    @property
    def n_simulations(self) -> int:
        """Distinct motion times simulated so far."""
        return len(self._cache)
