"""Run the searches on a resolved plan and record the best motion: :func:`solve` (the GA
of T_f and the timing shape), :func:`front` and :func:`minimise` (docs/pareto.md).

The population is evaluated in this process (lockstep batches) or, with ``workers`` > 1,
by a pool of worker processes (:mod:`planner.search.parallel`); both give the same result
for the same seed.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.core.exceptions import ConfigError, NoFeasiblePlan, PlaceholderLimits, option
from planner.evaluation.constraints import Feasibility
from planner.evaluation.evaluator import Evaluator
from planner.evaluation.horizon import MAX_GROWTH, Horizon, censored
from planner.output.result import SLACK, PlanResult, edge_warnings
from planner.search import parallel
from planner.search.ga import GenerationRecord, search
from planner.search.plan import Plan, check_stable
from planner.search.shaped import nested_search, uses_nested_search
from planner.spec.defaults import DEFAULTS

if TYPE_CHECKING:  # imported where used: plan() does not need the Pareto modules
    from planner.output.pareto import Optimum, ParetoResult


def solve(
    plan: Plan,
    evaluator: Evaluator | None = None,
    progress: Callable[[GenerationRecord], None] | None = None,
    workers: int | None = None,
) -> PlanResult:
    """Search the minimum feasible T_f of ``plan``.

    Every call evaluates through an :class:`~planner.evaluation.evaluator.Evaluator` of
    its own (its cache, counters and backend), so solving one plan twice simulates
    twice, reports each call's own simulations and wall time, and gives the same T_f.

    Args:
        plan: the resolved plan.
        evaluator: the evaluator of ``plan.problem`` to search with (default: a new one,
            simulating in this process or over ``workers`` processes).
        progress: called after every generation.
        workers: processes evaluating the population; None or 1 = this process only.
            Inside a daemonic process (a pool or cluster worker) it is always 1.

    Raises:
        NoFeasiblePlan: no individual satisfied every constraint; the exception carries the
            least-violating individual's result.
    """
    start = time.perf_counter()
    given = plan.problem.settings.settle
    default_interval = plan.spec.get("search.t_min") == DEFAULTS["search.t_min"]
    lowering = default_interval and evaluator is None
    if lowering and not plan.problem.shape_bounds and (
            plan.search.t_min > MIN_TICKS / plan.problem.settings.rate):
        check_limits_bind(plan, arrive_by=plan.search.t_min)  # before any search
    result, ev = _solve_once(plan, evaluator, progress, workers, start)
    sims = 0
    for _ in range(MAX_LOWERING if lowering else 0):
        lower = _lowered(result)
        if lower is None:
            break
        check_limits_bind(result.plan, tuple(result.search.best_shape))
        try:
            lowered, lowered_ev = _solve_once(lower, None, progress, workers, start)
        except NoFeasiblePlan:  # keep the answer of the wider interval
            break
        sims += result.simulations
        plan, result, ev = lower, lowered, lowered_ev
    horizon = _horizon(result, ev, given)
    grown = 0
    while horizon.binds and evaluator is None and grown < MAX_GROWTH:
        grown += 1
        wider = _with_settle(plan, 2.0**grown * given)
        sims += result.simulations
        result, ev = _solve_once(wider, None, progress, workers, start)
        before = horizon.censored
        horizon = _horizon(result, ev, given)
        if not horizon.binds:
            horizon = replace(horizon, censored=before)
    result.horizon = horizon
    result.simulations += sims
    if horizon.binds:
        result.raw_warnings.append(
            f"the horizon binds: T_f = {horizon.censored:.4f} s keeps every limit but does "
            f"not arrive within {option('settle')} = {horizon.settle:g} s after it, and "
            f"might arrive earlier than this answer; raise {option('settle')}")
    return result


MAX_LOWERING = 2  # default lower ends 0.2 -> 0.05 -> 0.0125 s (at least MIN_TICKS ticks)
MIN_TICKS = 20


def _lowered(result: PlanResult) -> Plan | None:
    """The plan searched again below the default ``--t-min`` when its best T_f sits at
    that lower end: every limit then has room at the fastest motion tried (placeholder
    limits, a light arm), so the default interval, not a limit, would decide T_f. The new
    interval is [t_min / 4, 1.25 t_min] (at least :data:`MIN_TICKS` controller ticks),
    with a note; a ``--t-min`` given by the user is kept (it is not the default)."""
    plan = result.plan
    s = plan.search
    if not result.feasible or not any("lower end" in w for w in edge_warnings(s, result.t_f)):
        return None
    floor = MIN_TICKS / plan.problem.settings.rate
    dwell = plan.problem.dwell  # the interval bounds the moving time, T_f - dwell
    moving = s.t_min - dwell
    if moving <= floor * (1 + 1e-9):
        return None
    t_min = dwell + max(moving / 4.0, floor)
    search = replace(s, t_min=t_min, t_max=dwell + 1.25 * moving)
    note = (f"T_f was at the lower end of the default search interval ({option('t_min')} "
            f"= {s.t_min:g} s) with every limit free; searched again in [{t_min:g}, "
            f"{search.t_max:g}] s (give {option('t_min')} to keep an interval)")
    spec = {**plan.spec, "search.t_min": t_min - dwell, "search.t_max": search.t_max - dwell}
    return replace(plan, search=search, spec=spec, notes=(*plan.notes, note))


def check_limits_bind(plan: Plan, shape: Sequence[float] = (),
                      arrive_by: float | None = None) -> None:
    """Raise :class:`PlaceholderLimits` when a run at the default interval's floor
    (:data:`MIN_TICKS` controller ticks, the fastest motion a lowering would try, with
    the timing ``shape``) keeps more than :data:`SLACK` of every joint limit free: no
    search below the default interval can then end on a limit. One rollout; a run that
    breaks or nears a limit there returns, and the lowering goes on.

    Args:
        plan: the plan (its problem and specification).
        shape: the timing law's shape parameters (empty for ``poly``).
        arrive_by: also require the run to meet every constraint and to arrive by this
            time [s] (``objective = "reference"``: T_f by it): the check before any
            search, when the fastest motion already beats the default interval's start.
    """
    problem = plan.problem
    ticks = MIN_TICKS
    floor = ticks / problem.settings.rate
    key = (floor, *shape) if shape else floor
    rollout = problem.rollout(key)
    if rollout.diverged:
        return
    if arrive_by is not None:
        judged = problem.judge(key, rollout)
        if not judged.feasible or judged.value > arrive_by:
            return
    joint = [m for m in problem.check(rollout, full=True).margins
             if m.quantity in ("position", "velocity", "effort")]
    if not joint or any(m.margin <= SLACK for m in joint):
        return
    robot = problem.robot
    kinds = [k for k, _ in robot.joint_axes(problem.q0)]
    given = {q for values in plan.spec.get("limits", {}).values() for q in values}
    used = []
    for quantity, units in (("velocity", ("rad/s", "m/s")), ("effort", ("N·m", "N"))):
        rows = [m for m in joint if m.quantity == quantity]
        worst = min(rows, key=lambda m: m.margin)
        k = robot.dof_names.index(worst.joint)
        values = getattr(robot.limits, quantity)
        used.append((quantity, worst.joint, 1.0 - worst.margin, float(values[k]),
                     units[kinds[k] == "prismatic"], values.size > 1 and np.ptp(values) == 0.0,
                     quantity in given))
    raise PlaceholderLimits(floor, ticks, used)


def _with_settle(plan: Plan, settle: float) -> Plan:
    """``plan`` with another settle time (the problem's derived TOPP-RA profile kept)."""
    problem = plan.problem
    wider = replace(problem, settings=replace(problem.settings, settle=settle))
    for derived in ("_profile", "_profiles", "_shares"):  # TOPP-RA profiles, computed once
        if derived in problem.__dict__:
            object.__setattr__(wider, derived, problem.__dict__[derived])
    return replace(plan, problem=wider, spec={**plan.spec, "simulation.settle": settle})


def _horizon(result: PlanResult, ev: Evaluator, given: float) -> Horizon:
    p = result.plan.problem
    settle = p.settings.settle
    found = censored(ev.evaluations(), p.robot.nv, p.objective, result.t_f,
                     result.arrival_time, settle) if result.feasible else None
    return Horizon(given, settle, found is not None, found)


def _solve_once(plan: Plan, evaluator: Evaluator | None, progress, workers, start: float
                ) -> tuple[PlanResult, Evaluator]:
    """One search of ``plan`` (:func:`solve` without the horizon check)."""
    problem = plan.problem
    shapes = problem.shape_bounds
    # the nested search reads only verdicts: its violating runs end at the violation
    graded = not uses_nested_search(shapes)
    pool = None
    if evaluator is None and workers is not None:
        workers = parallel.check_workers(workers)
        if workers > 1 and parallel.can_fork_workers():
            pool = parallel.WorkerPool(plan, workers, graded)
    try:
        ev = evaluator or Evaluator(problem, pool, graded)
        check_stable(plan, ev)
        if not graded:  # topp: the nested search (planner.search.shaped)
            outcome = nested_search(plan.search, ev, progress, shapes)
        else:
            outcome = search(plan.search, problem.n_constraints, ev, progress, shapes)
    except BaseException:
        if pool is not None:
            pool.terminate()  # at once: an interrupt must end the run within a second
        raise
    if pool is not None:
        pool.close()
        ev.pool = None
    rollout, feasibility, error = _record_best(ev, outcome)
    result = PlanResult.create(
        plan, outcome, rollout, feasibility, time.perf_counter() - start,
        simulations=ev.simulations, margin_error=error, backend=ev.backend.name,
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
    return result, ev


def _record_best(ev: Evaluator, outcome) -> tuple:
    """The recorded rollout of the search's best candidate, its checks and its margins'
    integration error; on the compiled backend the step-halved run of the error is
    simulated in a second thread beside the recorded one (both are single runs)."""
    problem = ev.problem
    if ev.backend.name != "compiled":
        rollout = ev.rollout(outcome.best, record=True)
        feasibility = problem.check(rollout, full=True)
        return rollout, feasibility, ev.margin_error(rollout, feasibility, outcome.best_shape)
    from concurrent.futures import ThreadPoolExecutor

    # the recorded rollout's duration, as margin_error reads it (a sequence's total can
    # differ from T_f in the last bit)
    duration = problem.reference(*problem.split(problem.key(outcome.best))).duration
    with ThreadPoolExecutor(1) as side:
        fine = side.submit(ev.fine_rollout, duration, outcome.best_shape)
        rollout = ev.rollout(outcome.best, record=True)
        feasibility = problem.check(rollout, full=True)
        error = ev.margin_error(rollout, feasibility, outcome.best_shape, fine=fine.result())
    return rollout, feasibility, error


def infeasible_advice(plan: Plan, feasibility: Feasibility) -> str | None:
    """What to change when no T_f is feasible, from the worst broken constraint: an
    arrival one means the controller does not settle (the automatic gains' weakness, if
    any, says why); None keeps the general advice."""
    bad = feasibility.violated
    if not feasibility.diverged and bad and bad[0].quantity == "clearance":
        return (f"the motion passes too close to an obstacle or another link at every T_f "
                f"tried: move the goal or the obstacle, go round it with "
                f"{option('via', 'X Y Z')}, or lower {option('clearance')}")
    if feasibility.diverged or not bad or not bad[0].quantity.startswith("arrival"):
        return None
    settle = plan.problem.settings.settle
    weak = plan.tuning.weakness(plan.problem.robot.frame_name) if plan.tuning else None
    head = f"the end effector does not settle within {option('settle')} = {settle:g} s"
    if weak:
        return f"{head}: {weak}"
    return f"{head}: raise {option('settle')} or {option('t_max')}, or give stiffer gains"



def front(
    plan: Plan,
    objectives: Sequence[str] = ("time", "energy"),
    *,
    bounds: Mapping[str, float] | None = None,
    optimise_gains: bool = False,
    workers: int | None = None,
    scheduler: Any = None,
    progress: Callable[[GenerationRecord], None] | None = None,
) -> ParetoResult:
    """The Pareto front of two or three criteria of ``plan``'s closed-loop motion.

    Args:
        plan: the resolved plan; its search settings (interval, population, generations,
            seed, polish resolution) apply.
        objectives: two or three names of :data:`.objectives.NAMES`.
        bounds: largest value per criterion, extra constraints.
        optimise_gains: Kp and Kd scale factors become decision variables.
        workers: processes simulating the population (None or 1: this process).
        scheduler: dask.distributed scheduler address or Client (wins over workers).
        progress: called after every generation.

    Raises:
        ConfigError: bad objectives or bounds.
        NoFeasibleFront: no feasible point.
    """
    from planner.output.pareto import ParetoResult
    from planner.search.pareto import Criteria, hypervolume, nondominated, run_search

    start = time.perf_counter()
    crit = Criteria.create(objectives, bounds)
    if len(crit.objectives) < 2:
        raise ConfigError("--pareto: give two or three objectives, e.g. time,energy")
    search, feasible, name, where, steps, history, _ = run_search(
        plan, crit, optimise_gains, workers, scheduler, progress
    )
    F = np.array([search.values(ev) for ev in feasible])
    keep = nondominated(F)
    points = sorted((search.point(feasible[i]) for i in keep),
                    key=lambda p: (p.objectives.value(crit.objectives[0]), p.t_f))
    Ff = np.array([[p.objectives.value(n) for n in crit.objectives] for p in points])
    top = Ff.max(axis=0)
    ref = np.where(top > 0, 1.1 * top, 1.0)
    return ParetoResult(
        plan, search.space, crit, points, hypervolume(Ff, ref), ref, search.evaluated(),
        history, name, steps, time.perf_counter() - start, where,
    )


def minimise(
    plan: Plan,
    objective: str = "time",
    *,
    bounds: Mapping[str, float] | None = None,
    optimise_gains: bool = False,
    workers: int | None = None,
    scheduler: Any = None,
    progress: Callable[[GenerationRecord], None] | None = None,
) -> Optimum:
    """Minimise one criterion of ``plan``'s closed-loop motion under bounds on others.

    Args: as :func:`front`, with one ``objective``.

    Raises:
        ConfigError: bad objective or bounds.
        NoFeasibleFront: no feasible point.
    """
    from planner.output.pareto import Optimum, point_result
    from planner.search.pareto import Criteria, run_search

    start = time.perf_counter()
    crit = Criteria.create([objective], bounds, "--minimise")
    search, feasible, _, _, steps, _, evaluator = run_search(
        plan, crit, optimise_gains, workers, scheduler, progress)
    best = min(feasible, key=lambda ev: (search.values(ev)[0], ev.x[0]))
    result = point_result(plan, search.space, best.x, time.perf_counter() - start, evaluator)
    return Optimum(search.point(best), result, crit, search.space,
                   len(search.evaluated()), steps)


def robust_requested(spec: Mapping[str, Any]) -> bool:
    """True when the specification states an uncertainty (any ``robust.*`` value beyond
    the defaults), so the plan is a robust one (docs/robustness.md)."""
    from planner.spec.defaults import DEFAULTS

    return any(k.startswith("robust.") and v is not None and v != DEFAULTS.get(k)
               for k, v in spec.items())


def uncertainty_of(plan: Plan):
    """The plan's stated uncertainty and its samples (validated)."""
    from planner.evaluation.uncertainty import Uncertainty

    unc = Uncertainty.from_spec(plan.spec, plan.search.seed)
    if plan.spec.get("robust.samples") is None and not robust_requested(plan.spec):
        unc = Uncertainty(samples=0, seed=plan.search.seed)
    return unc, unc.draw(plan.problem.robot)


def solve_robust(plan: Plan, progress: Callable[[GenerationRecord], None] | None = None,
                 workers: int | None = None, scheduler: Any = None):
    """The nominal plan (:func:`solve`), then the least T_f at or above it for which every
    sample of the plan's uncertainty holds every limit and arrives
    (:func:`planner.search.robust.robust_search`); with ``robust.fraction`` below 1, the
    least T_f at which that fraction of the samples does
    (:func:`planner.search.robust.fraction_search`).

    Args:
        plan: the resolved plan (on a cluster, ``plan.spec`` must rebuild it).
        progress: called after every generation of the nominal GA.
        workers: processes for the nominal GA and for the sample runs (None or 1: this
            process).
        scheduler: dask.distributed scheduler address or Client: the sample runs go to
            that cluster (the nominal GA stays here). The same seed gives the same
            robust T_f serial, on workers and on dask.

    Returns:
        a :class:`planner.output.robust.RobustResult`.

    Raises:
        NoFeasiblePlan: no nominal plan, or some sample infeasible up to ``t_max``.
    """
    from planner.output.robust import RobustResult
    from planner.search.ga import SearchResult
    from planner.search.robust import fraction_search, robust_search, worst_cases
    from planner.search.robust_runners import DistributedRunner

    start = time.perf_counter()
    unc, samples = uncertainty_of(plan)
    fraction = unc.fraction
    with DistributedRunner(plan, samples, (), workers, scheduler) as runner:
        nominal = solve(plan, progress=progress, workers=workers)
        problem = plan.problem
        shape = tuple(nominal.search.best_shape)
        runner.shape = shape
        resolution = plan.search.polish_resolution or 1e-4
        cache: dict = {}
        outcome = robust_search(problem, samples, nominal.t_f, resolution, plan.search.t_max,
                                runner=runner, shape=shape, cache=cache)
        if fraction < 1.0:
            full_outcome = outcome
            outcome = fraction_search(problem, samples, nominal.t_f, full_outcome.t_f,
                                      resolution, fraction, runner=runner, shape=shape,
                                      cache=cache)
            outcome.simulations += full_outcome.simulations
            outcome.steps += full_outcome.steps
            outcome.wall += full_outcome.wall
            outcome.trail = full_outcome.trail + outcome.trail
        where = runner.where
    ev = Evaluator(problem)
    key = (outcome.t_f, *shape) if shape else outcome.t_f
    rollout = ev.rollout(key, record=True)
    feasibility = problem.check(rollout, full=True)
    nominal_at_robust = problem.judge(key, rollout)
    search = SearchResult(
        best_duration=outcome.t_f, feasible=feasibility.feasible, history=nominal.search.history,
        ga_best_duration=nominal.search.ga_best_duration, polish_steps=outcome.steps,
        best_value=outcome.worst_arrival if outcome.worst_arrival is not None else float("nan"),
        objective=nominal.search.objective, best_shape=shape,
    )
    error = ev.margin_error(rollout, feasibility, shape)
    robust = PlanResult.create(plan, search, rollout, feasibility, time.perf_counter() - start,
                               simulations=nominal.simulations + outcome.simulations,
                               margin_error=error, backend=ev.backend.name)
    worst = worst_cases(outcome.evaluations, samples, nominal_at_robust)
    full = RobustResult(nominal, robust, unc, samples, outcome, worst,
                        time.perf_counter() - start, where=where)
    robust.robustness = full
    return full


def check_robust(plan: Plan, t_f: float | None = None, shape: Sequence[float] = (),
                 source: str = "plan", envelopes: bool = False, trajectory=None):
    """Re-simulate T_f (and the timing shape) of a given plan, or a given joint
    ``trajectory``, on every sample of the plan's uncertainty, in full, and tabulate the
    peaks per constraint.

    Args:
        plan: the resolved plan (with a ``trajectory``: built from its first and last
            samples, ``q0`` and ``goal_q``).
        t_f: the plan's T_f [s] (unused with a ``trajectory``).
        shape: its timing shape parameters.
        source: where the plan or trajectory came from (for the summary).
        envelopes: also the torque envelopes over the samples (for the figure).
        trajectory: a :class:`planner.output.trajectory_file.TrajectoryFile`: its spline
            is the reference the plan's controller follows
            (:mod:`planner.reference.tabulated`).

    Returns:
        a :class:`planner.output.robust.RobustCheck`.

    Raises:
        ConfigError: the trajectory does not start at the plan's start configuration.
    """
    from planner.output.robust import RobustCheck
    from planner.reference.pose import PoseReference
    from planner.search.robust import peak_distribution, simulate_sample_rollouts
    from planner.sim.backends import PythonBackend
    from planner.sim.simulator import simulate

    unc, samples = uncertainty_of(plan)
    problem = plan.problem
    shape = tuple(shape)
    reference = None
    if trajectory is not None:
        from planner.reference.tabulated import JointTrajectoryMotion

        robot = problem.robot
        if not np.allclose(robot.q_from_dofs(trajectory.q[0]), problem.q0, rtol=0.0,
                           atol=1e-9):
            raise ConfigError(f"--check-robust '{trajectory.source}': the plan starts "
                              "elsewhere than the trajectory's first sample")
        motion = JointTrajectoryMotion(robot, problem.task, trajectory.t, trajectory.q,
                                       trajectory.v)
        reference = PoseReference(problem.task, None, motion)
        t_f, shape = trajectory.duration, ()
    ros = simulate_sample_rollouts(problem, samples, t_f, range(len(samples)), shape,
                                   reference=reference)
    key = (t_f, *shape) if shape else t_f
    feasible = [problem.judge(key, ro).feasible for ro in ros]
    env = None
    if envelopes:
        n = min(ro.n_samples for ro in ros)
        taus = np.array([ro.tau[:n] for ro in ros])
        nominal = (problem.rollout(key) if reference is None else
                   simulate(problem.controller, reference, problem.q0, problem.settings,
                            backend=PythonBackend()))
        env = {"t": ros[0].t[:n], "lo": taus.min(axis=0), "hi": taus.max(axis=0),
               "nominal": nominal.tau[:n], "names": list(problem.robot.dof_names)}
    return RobustCheck(float(t_f), source, unc, samples, peak_distribution(ros, problem),
                       feasible, env, kind="plan" if trajectory is None else "trajectory")
