"""Run the GA on a resolved plan and record the best motion.

The population is evaluated in this process (lockstep batches) or, with ``workers`` > 1,
by a pool of worker processes (:mod:`planner.search.parallel`); both give the same result
for the same seed.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from planner.build import Plan, check_stable
from planner.core.exceptions import NoFeasiblePlan, option
from planner.evaluation.constraints import Feasibility, n_constraints
from planner.output.result import PlanResult
from planner.search import parallel
from planner.search.ga import Evaluator, GenerationRecord, search


def serial_evaluator(plan: Plan) -> Evaluator:
    """Evaluate candidates in this process: a generation's new motion times in lockstep,
    each simulated once (cached); each gives its objective value and constraints."""
    problem = plan.problem

    def evaluate(durations):
        durations = list(durations)
        evaluations = problem.evaluate_many(durations)
        return [(ev.value, ev.feasibility.g) for ev in evaluations]

    return evaluate


def solve(
    plan: Plan,
    evaluator: Evaluator | None = None,
    progress: Callable[[GenerationRecord], None] | None = None,
    workers: int | None = None,
) -> PlanResult:
    """Search the minimum feasible T_f of ``plan``.

    Args:
        plan: the resolved plan.
        evaluator: how candidates are simulated; default: in this process, or over
            ``workers`` processes.
        progress: called after every generation.
        workers: processes evaluating the population; None or 1 = this process only.
            Inside a daemonic process (a pool or cluster worker) it is always 1.

    Raises:
        NoFeasiblePlan: no individual satisfied every constraint; the exception carries the
            least-violating individual's result.
    """
    start = time.perf_counter()
    problem = plan.problem
    pool = None
    if evaluator is None and workers is not None:
        workers = parallel.check_workers(workers)
        if workers > 1 and parallel.can_fork_workers():
            pool = parallel.ProcessEvaluator(plan, workers)
    try:
        check_stable(plan)
        ev = evaluator or pool or serial_evaluator(plan)
        outcome = search(plan.search, n_constraints(problem.robot.nv), ev, progress,
                         problem.shape_bounds)
    except BaseException:
        if pool is not None:
            pool.terminate()  # at once: an interrupt must end the run within a second
        raise
    if pool is not None:
        pool.close()
    rollout = problem.rollout(outcome.best, record=True)
    feasibility = problem.check(rollout)
    result = PlanResult.create(
        plan, outcome, rollout, feasibility, time.perf_counter() - start
    )
    if not outcome.feasible:
        raise NoFeasiblePlan(
            plan.search.t_min,
            plan.search.t_max,
            outcome.best_duration,
            feasibility.describe_violation(),
            result,
            infeasible_advice(plan, feasibility),
        )
    return result


def infeasible_advice(plan: Plan, feasibility: Feasibility) -> str | None:
    """What to change when no T_f is feasible, from the worst broken constraint: an
    arrival one means the controller does not settle (the automatic gains' weakness, if
    any, says why); None keeps the general advice."""
    bad = feasibility.violated
    if feasibility.diverged or not bad or not bad[0].quantity.startswith("arrival"):
        return None
    settle = plan.problem.settings.settle
    weak = plan.tuning.weakness(plan.problem.robot.frame_name) if plan.tuning else None
    head = f"the end effector does not settle within {option('settle')} = {settle:g} s"
    if weak:
        return f"{head}: {weak}"
    return f"{head}: raise {option('settle')} or {option('t_max')}, or give stiffer gains"
