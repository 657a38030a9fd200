"""The plan a search runs: the problem, the GA settings, the specification it came from,
and the check that its slowest motion does not diverge before a search starts."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.core.exceptions import ConfigError, UnstableGains, option
from planner.evaluation.evaluator import Evaluator
from planner.evaluation.problem import PlanningProblem
from planner.search.ga import GASettings


@dataclass(frozen=True, eq=False)
class Plan:
    """Everything :func:`build` resolved from a specification; immutable (a variant is
    a new plan, ``dataclasses.replace``).

    Attributes:
        problem: the planning problem.
        search: GA settings.
        spec: the merged specification (dotted keys).
        q0_dofs: start joint values per DOF.
        goal_q_dofs: joint values reaching the goal (given, or found by IK).
        notes: human-readable remarks (defaults applied, IK used, ...).
        tuning: the :class:`~planner.control.gains.GainTuning` behind automatic gains, else None.
        task_file_gains: the gains are the robot's default task file's (tuned for that
            file's start and goal), not given by the user nor computed for this task.
        law_choice: why the controller law was chosen when no one gave it (the rule of
            :mod:`planner.control.choice`), else None.
        rebuild: the builder that made this plan from ``spec`` (a module-level function,
            so worker processes rebuild the plan from the specification without the
            search importing the layer that assembles plans).
    """

    problem: PlanningProblem
    search: GASettings
    spec: dict[str, Any]
    q0_dofs: np.ndarray
    goal_q_dofs: np.ndarray
    notes: tuple[str, ...] = ()
    tuning: Any = None
    task_file_gains: bool = False
    law_choice: str | None = None
    rebuild: Callable[[Mapping[str, Any]], Plan] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "notes", tuple(self.notes))


def _check_reference(problem: PlanningProblem, duration: float) -> None:
    """The reference of the slowest motion must be finite: with a motion time too short
    for the boundary values (or absurd boundary values) its polynomial overflows, every
    run diverges, and the gains are not to blame.

    Raises:
        ConfigError: the reference, or its first two derivatives, is not finite.
    """
    t = np.linspace(0.0, duration, 101)
    with np.errstate(all="ignore"):
        poly = problem.reference(duration).motion  # a polynomial or a joint move
        finite = all(np.all(np.isfinite(poly.evaluate(t, d))) for d in range(3))
    if not finite:
        raise ConfigError(
            f"the reference trajectory for the slowest motion, T_f = {duration:g} s "
            f"({option('t_max')}), is not finite: the motion time is too short for the "
            f"start, goal and boundary values; raise {option('t_min')} and "
            f"{option('t_max')}, or lower {option('v0')}/{option('vf')}/{option('a0')}/"
            f"{option('af')}"
        )


def check_stable(plan: Plan, evaluator: Evaluator | None = None) -> None:
    """Simulate the slowest motion of the search interval (T_f = t_max) once, before the
    GA, and fail fast if even that diverges: then no T_f can be feasible, and the cause
    is the gains being too high for the controller rate, not the search interval.

    An explicit step of :func:`planner.run.solve` and the Pareto search (no constructor
    runs it), on the search's ``evaluator`` (default: a new one; the run is not counted).

    Raises:
        UnstableGains: the closed loop diverged (exit code 2).
    """
    problem = plan.problem
    t_max = plan.search.t_max
    slowest = tuple(hi for _, hi in problem.shape_bounds)  # the smoothest shape
    if not slowest:
        _check_reference(problem, t_max)
    evaluator = evaluator or Evaluator(problem)
    rollout = evaluator.rollout((t_max, *slowest) if slowest else t_max)
    if rollout.diverged:
        gains = problem.gains
        raise UnstableGains(
            problem.settings.rate,
            t_max,
            float(rollout.t[-1]) if rollout.n_samples else 0.0,
            float(np.max(gains.kp)),
            float(np.max(gains.kd)),
            from_task_file=plan.task_file_gains,
        )
