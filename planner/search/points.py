"""The decision space of the Pareto search and the simulation of its points: a point is
``[T_f, *shape, *gains]``; its plan, its closed-loop run and its criteria."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.evaluation import objectives as obj
from planner.evaluation.constraints import Margin
from planner.evaluation.evaluator import Evaluator
from planner.evaluation.objectives import Objectives
from planner.search.plan import Plan

if TYPE_CHECKING:
    from planner.evaluation.problem import PlanningProblem
    from planner.reference.pose import PoseReference



GAIN_RANGE = (0.5, 2.0)  # [-] bounds of the Kp and Kd scale factors


@dataclass(frozen=True)
class Variable:
    """One decision variable.

    Attributes:
        name: its name in the JSON and CSV.
        lower, upper: bounds.
        unit: unit of the value.
    """

    name: str
    lower: float
    upper: float
    unit: str


@dataclass(frozen=True)
class DecisionSpace:
    """The decision vector ``[T_f, *shape, *gain scales]``.

    Attributes:
        variables: the variables in order.
        n_shape: shape parameters of the timing family after T_f (0: plain polynomial).
        optimise_gains: the last two variables scale Kp and Kd.
        budget: largest h * l_max [-] a scaled damping may reach (the budget of the
            automatic gains, or the plan's own figure if that is higher).
    """

    variables: tuple[Variable, ...]
    n_shape: int = 0
    optimise_gains: bool = False
    budget: float = math.inf

    @classmethod
    def create(cls, plan: Plan, optimise_gains: bool = False) -> DecisionSpace:
        """The space of ``plan``: T_f in its search interval, the shape parameters of
        its timing family in their GA intervals, gain scales in :data:`GAIN_RANGE` under
        the stability budget."""
        s = plan.search
        problem = plan.problem
        variables = [Variable("t_f", s.t_min, s.t_max, "s")]
        variables += [Variable(name, lo, hi, "-") for name, (lo, hi) in
                      zip(problem.shape_names, problem.shape_bounds, strict=True)]
        n_shape = len(variables) - 1
        budget = math.inf
        if optimise_gains:
            from planner.control.gains import GainRule

            variables += [Variable("kp_scale", *GAIN_RANGE, "-"),
                          Variable("kd_scale", *GAIN_RANGE, "-")]
            budget = max(GainRule.budget, damping_figure(plan, 1.0))
        return cls(tuple(variables), n_shape, optimise_gains, budget)

    @property
    def names(self) -> list[str]:
        """Variable names."""
        return [v.name for v in self.variables]

    @property
    def xl(self) -> np.ndarray:
        """Lower bounds."""
        return np.array([v.lower for v in self.variables])

    @property
    def xu(self) -> np.ndarray:
        """Upper bounds."""
        return np.array([v.upper for v in self.variables])

    def duration(self, x: Sequence[float]) -> float:
        """T_f in [s]."""
        return float(x[0])

    def shape(self, x: Sequence[float]) -> tuple[float, ...]:
        """The timing family's shape parameters of ``x`` [-] (empty for ``poly``)."""
        return tuple(float(v) for v in x[1:1 + self.n_shape])

    def shape_dict(self, x: Sequence[float]) -> dict[str, float]:
        """The shape parameters of ``x`` by name."""
        names = self.names[1:1 + self.n_shape]
        return dict(zip(names, self.shape(x), strict=True))

    def reference(self, problem: PlanningProblem, x: Sequence[float]) -> PoseReference:
        """The reference of ``x`` on ``problem``: T_f [s] and the shape [-] of ``x``."""
        return problem.reference(self.duration(x), self.shape(x))

    def gain_scales(self, x: Sequence[float]) -> tuple[float, float]:
        """(Kp scale, Kd scale) [-]; (1, 1) when the gains are not optimised."""
        if not self.optimise_gains:
            return 1.0, 1.0
        return float(x[-2]), float(x[-1])


def damping_figure(plan: Plan, kd_scale: float) -> float:
    """h * l_max [-] of the plan's damping scaled by ``kd_scale`` along its joint line."""
    from planner.control.gains import damping_mode

    p = plan.problem
    return damping_mode(
        p.robot, p.task, plan.q0_dofs, plan.goal_q_dofs, p.settings.rate,
        p.gains.kd * kd_scale, p.gains.null_damping,
    ).hl


@dataclass(frozen=True)
class PointEvaluation:
    """The simulated verdict on one decision vector.

    Attributes:
        x: the decision vector.
        g: limit and arrival constraints (:func:`planner.evaluation.constraints.evaluate`).
        objectives: the criteria, None unless the limits hold and the motion arrives.
        active: the tightest limit or arrival constraint.
        early_stop: the run was cut at a certain limit violation.
    """

    x: tuple[float, ...]
    g: np.ndarray
    objectives: Objectives | None
    active: Margin | None
    early_stop: bool

    @property
    def limits_hold(self) -> bool:
        """Every limit and arrival constraint holds."""
        return bool(np.all(self.g <= 0.0))


def scaled_problem(problem: PlanningProblem, scales: tuple[float, float]) -> PlanningProblem:
    """``problem`` with its gains scaled by (Kp, Kd) ``scales`` (itself for (1, 1))."""
    if scales == (1.0, 1.0):
        return problem
    g = problem.gains
    return replace(problem, gains=replace(g, kp=g.kp * scales[0], kd=g.kd * scales[1]))


class PointSimulator:
    """Simulates decision vectors of one plan through an evaluator (one lockstep batch per
    gain setting, counted in the evaluator's simulations).

    Args:
        plan: the resolved plan.
        space: its decision space.
        evaluator: the :class:`~planner.evaluation.evaluator.Evaluator` of the plan's
            problem that simulates (default: a new one).
    """

    def __init__(self, plan: Plan, space: DecisionSpace, evaluator: Evaluator | None = None):
        self.plan = plan
        self.space = space
        self.evaluator = evaluator or Evaluator(plan.problem)
        self._problems: dict[tuple[float, float], Any] = {}

    def problem_for(self, scales: tuple[float, float]):
        """The planning problem with the plan's gains scaled by (Kp, Kd) ``scales``."""
        if scales == (1.0, 1.0):
            return self.plan.problem
        if scales not in self._problems:
            if len(self._problems) > 64:
                self._problems.clear()
            self._problems[scales] = scaled_problem(self.plan.problem, scales)
        return self._problems[scales]

    def run(self, X: Sequence[Sequence[float]]) -> list[PointEvaluation]:
        """Simulate every vector of ``X``; each result depends only on its vector."""
        xs = [tuple(float(v) for v in x) for x in X]
        groups: dict[tuple[float, float], list[int]] = {}
        for i, x in enumerate(xs):
            groups.setdefault(self.space.gain_scales(x), []).append(i)
        out: list[PointEvaluation | None] = [None] * len(xs)
        for scales, idx in groups.items():
            problem = self.problem_for(scales)
            refs = [self.space.reference(problem, xs[i]) for i in idx]
            rollouts = self.evaluator.simulate(refs, problem)
            for i, ro in zip(idx, rollouts, strict=True):
                f = problem.check(ro)
                criteria = obj.measure(problem, ro) if f.feasible else None
                active = f.active if f.margins else None
                out[i] = PointEvaluation(
                    xs[i], f.g, criteria, active, bool(ro.extra.get("early_stop"))
                )
        return out  # type: ignore[return-value]


PopulationEvaluator = Callable[[list[tuple[float, ...]]], list[PointEvaluation]]


# ---------------------------------------------------------------- where points run
MAX_SIMULATORS = 8  # point simulators kept per worker (one per plan and decision space)


def _cached_simulator(cache: dict, key: Any, make: Callable[[], PointSimulator]) -> PointSimulator:
    """The simulator under ``key`` in a worker's own ``cache`` (made at first use)."""
    sim = cache.get(key)
    if sim is None:
        if len(cache) >= MAX_SIMULATORS:
            cache.clear()
        sim = cache[key] = make()
    return sim


def _pool_job(state, payload: tuple[DecisionSpace, list[tuple[float, ...]]]):
    """Worker-process side: the worker's plan and evaluator (its
    :class:`~planner.search.parallel.WorkerState`), the simulator cached on that state."""
    space, xs = payload
    sim = _cached_simulator(state.caches, ("points", space),
                            lambda: PointSimulator(state.plan, space, state.evaluator))
    return sim.run(xs)


def _dask_job(payload: tuple[str, dict, DecisionSpace, list[tuple[float, ...]], Callable]):
    """dask-worker side: the plan rebuilt once per dask worker from its specification;
    the simulators are cached on the dask worker object (``distributed.get_worker()``)."""
    key, spec, space, xs, rebuild = payload
    try:
        from distributed import get_worker

        worker = get_worker()
        cache = worker.__dict__.setdefault("planner_point_simulators", {})
    except (ImportError, ValueError):  # not on a dask worker: nothing to keep
        cache = {}
    return _cached_simulator(cache, (key, space),
                             lambda: PointSimulator(rebuild(spec), space)).run(xs)


def _spec_key(spec: Mapping[str, Any]) -> str:
    return repr(sorted((k, repr(v)) for k, v in spec.items()))


class PointEvaluator:
    """Evaluates a population of decision vectors once per distinct vector, in this
    process, in worker processes or on a dask cluster (use as a context manager, or
    close()). Its :attr:`evaluator` (made per search) simulates here and counts every
    simulated point.

    Args:
        plan: the resolved plan (on a cluster, ``plan.spec`` must rebuild it).
        space: the decision space.
        workers: worker processes (None or 1: this process).
        scheduler: dask scheduler address or ``distributed.Client``; wins over workers.
        evaluator: the search's evaluator (default: a new one for ``plan.problem``).
    """

    def __init__(self, plan: Plan, space: DecisionSpace, workers: int | None = None,
                 scheduler: Any = None, evaluator: Evaluator | None = None):
        from planner.search import parallel

        self.space = space
        self.cache: dict[tuple[float, ...], PointEvaluation] = {}
        self.evaluator = evaluator or Evaluator(plan.problem)
        self._local = PointSimulator(plan, space, self.evaluator)
        self._pool = None
        self._mapper = None
        self.where = "this process"
        if scheduler is not None:
            self._mapper = parallel.dask_mapper(scheduler)
            self._owns_client = isinstance(scheduler, str)
            self._key = _spec_key(plan.spec)
            self._spec = dict(plan.spec)
            self.where = "dask cluster"
        elif workers is not None and parallel.check_workers(workers) > 1 and (
            parallel.can_fork_workers()
        ):
            self._pool = parallel.WorkerPool(plan, workers)
            self.where = f"{workers} processes"

    def __call__(self, X: Sequence[Sequence[float]]) -> list[PointEvaluation]:
        keys = [tuple(float(v) for v in x) for x in X]
        new = list(dict.fromkeys(k for k in keys if k not in self.cache))
        if new:
            for ev in self._run(new):
                self.cache[ev.x] = ev
        return [self.cache[k] for k in keys]

    def _run(self, xs: list[tuple[float, ...]]) -> list[PointEvaluation]:
        from planner.search.parallel import partition

        if self._mapper is not None:
            self.evaluator.count(len(xs))
            rebuild = self._local.plan.rebuild
            jobs = [(self._key, self._spec, self.space, [x], rebuild) for x in xs]
            return [ev for chunk in self._mapper(_dask_job, jobs) for ev in chunk]
        if self._pool is not None and len(xs) > 1:
            self.evaluator.count(len(xs))
            settle = self._local.plan.problem.settings.settle
            groups = partition([x[0] + settle for x in xs], self._pool.workers)
            chunks = [(self.space, [xs[i] for i in g]) for g in groups]
            out: list[PointEvaluation | None] = [None] * len(xs)
            for g, evs in zip(groups, self._pool.map(_pool_job, chunks), strict=True):
                for i, ev in zip(g, evs, strict=True):
                    out[i] = ev
            return out  # type: ignore[return-value]
        return self._local.run(xs)

    def close(self) -> None:
        """Stop the worker processes, if any."""
        from planner.search import parallel

        parallel.close_workers(self)

    def __enter__(self) -> PointEvaluator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def point_plan(plan: Plan, space: DecisionSpace, x: Sequence[float]) -> Plan:
    """``plan`` with the gains of decision vector ``x``."""
    kp_s, kd_s = space.gain_scales(x)
    if (kp_s, kd_s) == (1.0, 1.0):
        return plan
    problem = scaled_problem(plan.problem, (kp_s, kd_s))
    note = f"gains scaled by Kp x {kp_s:.4g}, Kd x {kd_s:.4g} (decision variables)"
    return replace(plan, problem=problem, notes=[*plan.notes, note])
