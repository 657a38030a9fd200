"""Run the GA on a resolved plan and record the best motion."""

from __future__ import annotations

import time
from collections.abc import Callable

from .config import Plan, check_stable
from .constraints import n_constraints
from .exceptions import NoFeasiblePlan
from .optimizer import Evaluator, GenerationRecord, search
from .result import PlanResult


def serial_evaluator(plan: Plan) -> Evaluator:
    """Evaluate candidates one after the other in this process (with caching)."""
    problem = plan.problem

    def evaluate(durations):
        return [(d, problem.evaluate(d).feasibility.g) for d in durations]

    return evaluate


def solve(
    plan: Plan,
    evaluator: Evaluator | None = None,
    progress: Callable[[GenerationRecord], None] | None = None,
) -> PlanResult:
    """Search the minimum feasible T_f of ``plan``.

    Raises:
        NoFeasiblePlan: no individual satisfied every constraint; the exception carries the
            least-violating individual's result.
    """
    start = time.perf_counter()
    problem = plan.problem
    check_stable(plan)
    ev = evaluator or serial_evaluator(plan)
    outcome = search(plan.search, n_constraints(problem.robot.nv), ev, progress)
    rollout = problem.rollout(outcome.best_duration, record=True)
    feasibility = problem.check(rollout)
    result = PlanResult(plan, outcome, rollout, feasibility, time.perf_counter() - start)
    if not outcome.feasible:
        raise NoFeasiblePlan(
            plan.search.t_min,
            plan.search.t_max,
            outcome.best_duration,
            feasibility.describe_violation(),
            result,
        )
    return result
