"""Time, energy and smoothness: one criterion under bounds, or their Pareto front.

The decision vector is ``[T_f, *shape, *gains]``: the motion time [s]; the shape
parameters of the reference's timing family (:func:`planner.reference.timing.shape_names` within
:func:`planner.reference.timing.shape_bounds`: none for ``poly``, the smoothing fraction for
``topp``); with ``optimise_gains``, the scale factors of Kp and Kd [-] applied to the
plan's gains. Every vector is a closed-loop simulation;
its criteria (:mod:`planner.evaluation.objectives`) are measured on the simulated motion.

Constraints (``g <= 0``): the limit and arrival constraints of
:mod:`planner.evaluation.constraints`; "arrived" (the motion settles, so the criteria exist); each
bound ``value / bound - 1``; with ``optimise_gains`` the stability budget ``h l_max /
budget - 1`` of the scaled damping (:func:`planner.control.gains.damping_mode`). A point on the
front is therefore a feasible closed-loop motion.

Search: pymoo's GA for one criterion (:func:`minimise`), NSGA-II for two and NSGA-III
for three (:func:`front`), seeded with the plan's seed. ``time`` is the plan's objective
(:func:`planner.evaluation.objectives.time_criterion`: the arrival time, or T_f under
``reference``). When it is a criterion, the minimum-time end is then polished in T_f
alone, its shape and gains held, with the single-objective search's polish of that
objective (:mod:`planner.search.ga`: bisection for ``reference``, grid refinement for
``arrival``) to the plan's polish resolution.

Every vector's result depends only on the vector (:func:`~planner.sim.simulator.
simulate_batch` gives each run the same steps in any batch), whether it is simulated in
this process, in worker processes or on a dask cluster, so the three give the same front
bit for bit.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.build import Plan, check_stable
from planner.core.exceptions import EXIT_INFEASIBLE, ConfigError, PlannerError, option
from planner.evaluation import objectives as obj
from planner.evaluation.constraints import Margin, n_constraints
from planner.evaluation.objectives import Objectives
from planner.search.ga import EliteSurvival, GenerationRecord, NumpyDuplicateElimination
from planner.sim.simulator import EarlyStop, simulate_batch

if TYPE_CHECKING:
    from planner.evaluation.problem import PlanningProblem
    from planner.reference.pose import PoseReference

GAIN_RANGE = (0.5, 2.0)  # [-] bounds of the Kp and Kd scale factors
POLISH_SHAPES = 3  # shapes whose fastest point the minimum-time polish starts from
PLACEHOLDER = 1e30  # criterion value of an infeasible point (pymoo ranks those by CV only)


class NoFeasibleFront(PlannerError):
    """No decision vector satisfied every constraint (exit code 3)."""

    exit_code = EXIT_INFEASIBLE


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
        from planner.reference.timing import shape_bounds, shape_names

        s = plan.search
        timing = plan.problem.timing
        variables = [Variable("t_f", s.t_min, s.t_max, "s")]
        variables += [Variable(name, lo, hi, "-") for name, (lo, hi) in
                      zip(shape_names(timing), shape_bounds(timing), strict=True)]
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


class PointSimulator:
    """Simulates decision vectors of one plan (one lockstep batch per gain setting).

    Args:
        plan: the resolved plan.
        space: its decision space.
    """

    def __init__(self, plan: Plan, space: DecisionSpace):
        self.plan = plan
        self.space = space
        self._stop = EarlyStop.from_robot(plan.problem.robot)
        self._problems: dict[tuple[float, float], Any] = {}

    def problem_for(self, scales: tuple[float, float]):
        """The planning problem with the plan's gains scaled by (Kp, Kd) ``scales``."""
        base = self.plan.problem
        if scales == (1.0, 1.0):
            return base
        if scales not in self._problems:
            if len(self._problems) > 64:
                self._problems.clear()
            g = base.gains
            gains = replace(g, kp=g.kp * scales[0], kd=g.kd * scales[1])
            self._problems[scales] = replace(base, gains=gains)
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
            rollouts = simulate_batch(
                problem.controller, refs, problem.q0, problem.settings, stop=self._stop,
                backend=problem.backend,
            )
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
_SIMULATORS: dict[Any, PointSimulator] = {}


def _cached_simulator(key: Any, make: Callable[[], Plan], space: DecisionSpace) -> PointSimulator:
    sim = _SIMULATORS.get((key, space))
    if sim is None:
        if len(_SIMULATORS) > 8:
            _SIMULATORS.clear()
        sim = _SIMULATORS[(key, space)] = PointSimulator(make(), space)
    return sim


def _pool_job(payload: tuple[DecisionSpace, list[tuple[float, ...]]]) -> list[PointEvaluation]:
    """Worker-process side: the plan inherited or rebuilt by :mod:`planner.search.parallel`."""
    from planner.search import parallel

    space, xs = payload
    plan = parallel.worker_plan()
    return _cached_simulator(id(plan), lambda: plan, space).run(xs)


def _dask_job(payload: tuple[str, dict, DecisionSpace, list[tuple[float, ...]]]):
    """dask-worker side: the plan rebuilt once per worker from its specification."""
    from planner import build as config

    key, spec, space, xs = payload
    return _cached_simulator(key, lambda: config.build(spec), space).run(xs)


def _spec_key(spec: Mapping[str, Any]) -> str:
    return repr(sorted((k, repr(v)) for k, v in spec.items()))


class Evaluator:
    """Evaluates a population once per distinct vector, in this process, in worker
    processes or on a dask cluster (use as a context manager, or close()).

    Args:
        plan: the resolved plan (on a cluster, ``plan.spec`` must rebuild it).
        space: the decision space.
        workers: worker processes (None or 1: this process).
        scheduler: dask scheduler address or ``distributed.Client``; wins over workers.
    """

    def __init__(self, plan: Plan, space: DecisionSpace, workers: int | None = None,
                 scheduler: Any = None):
        from planner.search import parallel

        self.space = space
        self.cache: dict[tuple[float, ...], PointEvaluation] = {}
        self._local = PointSimulator(plan, space)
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
            self._pool = parallel.ProcessEvaluator(plan, workers)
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
            jobs = [(self._key, self._spec, self.space, [x]) for x in xs]
            return [ev for chunk in self._mapper(_dask_job, jobs) for ev in chunk]
        if self._pool is not None and len(xs) > 1:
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
        if self._pool is not None:
            self._pool.close()
            self._pool = None
        if self._mapper is not None and self._owns_client:
            self._mapper.client.close()
        self._mapper = None

    def __enter__(self) -> Evaluator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ---------------------------------------------------------------- constraints
@dataclass(frozen=True)
class Criteria:
    """What is optimised and bounded.

    Attributes:
        objectives: criteria minimised (1 to 3 names of :data:`planner.evaluation.objectives.NAMES`).
        bounds: largest allowed value per criterion (units :data:`~planner.evaluation.objectives.UNITS`).
    """

    objectives: tuple[str, ...]
    bounds: tuple[tuple[str, float], ...] = ()

    @classmethod
    def create(cls, objectives: Sequence[str], bounds: Mapping[str, float] | None = None,
               flag: str = "--pareto") -> Criteria:
        """Checked criteria.

        Raises:
            ConfigError: an unknown or repeated name, more than three objectives, or a
                bound that is not a positive number.
        """
        names = obj.check_names(list(objectives), flag)
        if not 1 <= len(names) <= 3:
            raise ConfigError(f"{flag}: give one to three objectives, got {len(names)}")
        checked = []
        for name, value in (bounds or {}).items():
            if value is None:
                continue
            obj.check_names([name], "bound")
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                flag_b = "--max-" + name.replace("_", "-")
                raise ConfigError(f"{flag_b} {value!r}: give a positive number")
            checked.append((name, float(value)))
        return cls(names, tuple(checked))

    def n_extra(self, space: DecisionSpace) -> int:
        """Constraints beyond the limit and arrival ones."""
        return 1 + len(self.bounds) + (1 if space.optimise_gains else 0)


def _extra_constraints(ev: PointEvaluation, crit: Criteria, space: DecisionSpace,
                       hl: float | None) -> np.ndarray:
    """[arrived, bounds..., budget]: 0 where not judged (limits already broken)."""
    g = []
    judged = ev.limits_hold
    g.append(0.0 if (not judged or ev.objectives is not None) else 1.0)
    for name, bound in crit.bounds:
        if ev.objectives is None:
            g.append(0.0)
        else:
            g.append(ev.objectives.value(name) / bound - 1.0)
    if space.optimise_gains:
        g.append(float(hl) / space.budget - 1.0)
    return np.array(g)


# ---------------------------------------------------------------- results
@dataclass(frozen=True)
class FrontPoint:
    """One feasible closed-loop motion of the front (or the optimum of :func:`minimise`).

    Attributes:
        x: decision vector.
        objectives: its criteria.
        active: the tightest limit or arrival constraint.
        bound_margins: per bound, the fraction of it still free.
    """

    x: tuple[float, ...]
    objectives: Objectives
    active: Margin
    bound_margins: tuple[tuple[str, float], ...] = ()

    @property
    def t_f(self) -> float:
        """Motion time [s]."""
        return float(self.x[0])

    @property
    def arrival_time(self) -> float:
        """Arrival time [s]."""
        return self.objectives.arrival

    def to_dict(self, space: DecisionSpace) -> dict[str, Any]:
        """Plain data: decision variables, shape parameters, criteria, active
        constraint, arrival time."""
        return {
            "decision": dict(zip(space.names, map(float, self.x), strict=True)),
            "shape": space.shape_dict(self.x),
            "objectives": self.objectives.to_dict(),
            "active": self.active.to_dict(),
            "bound_margins": dict(self.bound_margins),
            "arrival_time": self.arrival_time,
        }


@dataclass
class ParetoResult:
    """A Pareto front of closed-loop motions.

    Attributes:
        plan: the resolved plan.
        space: the decision space.
        criteria: the objectives and bounds.
        points: the front, nondominated and feasible, by increasing first objective.
        hypervolume: of the front against ``hv_reference`` (pymoo.indicators.hv).
        hv_reference: reference point: 1.1 x the largest value on the front per
            objective (give your own to :func:`hypervolume` to compare runs).
        evaluated: every distinct evaluation, in order.
        history: per generation: evaluations, front size, feasible share.
        algorithm: "NSGA-II", "NSGA-III" or "GA".
        polish_steps: bisection steps of the minimum-time end.
        wall_time_s: [s].
        where: where the population was simulated.
    """

    plan: Plan
    space: DecisionSpace
    criteria: Criteria
    points: list[FrontPoint]
    hypervolume: float
    hv_reference: np.ndarray
    evaluated: list[PointEvaluation] = field(repr=False)
    history: list[dict[str, Any]] = field(default_factory=list, repr=False)
    algorithm: str = "NSGA-II"
    polish_steps: int = 0
    wall_time_s: float = 0.0
    where: str = "this process"

    @property
    def values(self) -> np.ndarray:
        """Objective values of the front, (points, objectives)."""
        return np.array([[p.objectives.value(n) for n in self.criteria.objectives]
                         for p in self.points])

    @property
    def min_time_index(self) -> int:
        """Index of the point with the smallest ``time`` criterion (the arrival time,
        or T_f under ``--objective reference``; ties: the shorter T_f)."""
        return min(range(len(self.points)),
                   key=lambda i: (self.points[i].objectives.time, self.points[i].t_f))

    def extremes(self) -> dict[str, int]:
        """Per objective, the index of the point minimising it (ties: shortest T_f)."""
        out = {}
        for j, name in enumerate(self.criteria.objectives):
            out[name] = int(np.lexsort(([p.t_f for p in self.points], self.values[:, j]))[0])
        return out

    def point_plan(self, index: int) -> Plan:
        """The plan of one point (its gains applied)."""
        return point_plan(self.plan, self.space, self.points[index].x)

    def point_result(self, index: int):
        """The :class:`~planner.output.result.PlanResult` of one point (re-simulated, recorded)."""
        return point_result(self.plan, self.space, self.points[index].x)

    def summary(self) -> str:
        """Human-readable report."""
        p = self.plan.problem
        names = self.criteria.objectives
        lines = [
            f"robot {p.robot.name} ({p.robot.nv} DOF), {self.algorithm} over "
            f"{', '.join(self.space.names)}; objectives {', '.join(names)}",
            f"front: {len(self.points)} feasible closed-loop motions from "
            f"{len(self.evaluated)} simulations ({self.where}), {self.wall_time_s:.2f} s wall",
            f"hypervolume {self.hypervolume:.6g} (reference "
            f"{', '.join(f'{v:.4g}' for v in self.hv_reference)})",
        ]
        if self.criteria.bounds:
            lines.append("bounds: " + ", ".join(
                f"{n} <= {b:g} {obj.UNITS[n]}" for n, b in self.criteria.bounds))
        m = self.points[self.min_time_index]
        lines.append(f"minimum-time point: T_f = {m.t_f:.6f} s ({self.polish_steps} polish "
                     f"steps), arrival {m.arrival_time:.3f} s")
        head = "  ".join(f"{n:>12}" for n in self.space.names + [*names, "arrival"])
        lines.append(f"  {head}  active")
        for pt in self.points:
            vals = [*pt.x, *(pt.objectives.value(n) for n in names), pt.arrival_time]
            row = "  ".join(f"{v:12.6g}" for v in vals)
            lines.append(f"  {row}  {pt.active.joint} {pt.active.quantity}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """The front and how it was found (``docs/pareto.md``)."""
        spec = self.plan.spec
        p = self.plan.problem
        return {
            "schema": "cl-planner/pareto-front",
            "version": 1,
            "inputs": {
                "robot": p.robot.name,
                "urdf": str(p.robot.urdf_path),
                "components": list(p.task.components),
                "order": p.order,
                "q0": self.plan.q0_dofs.tolist(),
                "goal_q": self.plan.goal_q_dofs.tolist(),
                "controller": p.gains.to_dict(),
                "timing": p.timing,
                "objective": p.objective,
                "search": {k.split(".", 1)[1]: spec[k] for k in spec if k.startswith("search.")},
            },
            "pareto": {
                "algorithm": self.algorithm,
                "objectives": list(self.criteria.objectives),
                "units": {n: obj.UNITS[n] for n in obj.NAMES},
                "bounds": dict(self.criteria.bounds),
                "decision_variables": [
                    {"name": v.name, "lower": v.lower, "upper": v.upper, "unit": v.unit}
                    for v in self.space.variables
                ],
                "stability_budget": None if math.isinf(self.space.budget) else self.space.budget,
                "hypervolume": self.hypervolume,
                "hv_reference": self.hv_reference.tolist(),
                "simulations": len(self.evaluated),
                "polish_steps": self.polish_steps,
                "min_time_index": self.min_time_index,
                "extremes": self.extremes(),
                "wall_time_s": self.wall_time_s,
                "evaluated_on": self.where,
            },
            "front": [pt.to_dict(self.space) for pt in self.points],
            "history": self.history,
        }

    def write_json(self, path) -> None:
        """Write :meth:`to_dict` atomically."""
        import json

        from planner.core.io import atomic_write_text

        atomic_write_text(path, json.dumps(self.to_dict(), indent=1, allow_nan=False))


def point_plan(plan: Plan, space: DecisionSpace, x: Sequence[float]) -> Plan:
    """``plan`` with the gains of decision vector ``x``."""
    kp_s, kd_s = space.gain_scales(x)
    if (kp_s, kd_s) == (1.0, 1.0):
        return plan
    problem = PointSimulator(plan, space).problem_for((kp_s, kd_s))
    note = f"gains scaled by Kp x {kp_s:.4g}, Kd x {kd_s:.4g} (decision variables)"
    return replace(plan, problem=problem, notes=[*plan.notes, note])


def point_result(plan: Plan, space: DecisionSpace, x: Sequence[float], wall: float = 0.0):
    """The recorded :class:`~planner.output.result.PlanResult` of decision vector ``x`` (the
    same lockstep steps as the search, so the same numbers)."""
    from planner.output.result import PlanResult
    from planner.search.ga import SearchResult

    sub = point_plan(plan, space, x)
    problem = sub.problem
    t_f = space.duration(x)
    (rollout,) = simulate_batch(problem.controller, [space.reference(problem, x)],
                                problem.q0, problem.settings, record=True,
                                backend=problem.backend)
    feasibility = problem.check(rollout)
    search = SearchResult(t_f, feasibility.feasible, [], [], t_f, 0,
                          objective=problem.objective, best_shape=space.shape(x))
    return PlanResult.create(sub, search, rollout, feasibility, wall)


def hypervolume(F: np.ndarray, reference: Sequence[float]) -> float:
    """Hypervolume of objective values ``F`` (points, objectives) dominated up to
    ``reference`` (pymoo.indicators.hv.HV)."""
    from pymoo.indicators.hv import HV

    F = np.atleast_2d(np.asarray(F, dtype=float))
    return float(HV(ref_point=np.asarray(reference, dtype=float))(F))


def nondominated(F: np.ndarray) -> np.ndarray:
    """Indices of the nondominated rows of ``F`` (first of equal rows kept), in order."""
    keep = []
    for i in range(len(F)):
        dominated = np.any(np.all(F[i] >= F, axis=1) & np.any(F[i] > F, axis=1))
        duplicate = any(np.array_equal(F[i], F[j]) for j in keep)
        if not dominated and not duplicate:
            keep.append(i)
    return np.array(keep, dtype=int)


# ---------------------------------------------------------------- the search
class _Search:
    """One run: pymoo problem, evaluator and bookkeeping."""

    def __init__(self, plan: Plan, space: DecisionSpace, crit: Criteria,
                 evaluate: PopulationEvaluator):
        self.plan, self.space, self.crit, self.evaluate = plan, space, crit, evaluate
        self.n_limits = n_constraints(plan.problem.robot.nv)
        self._hl: dict[float, float] = {}

    def hl(self, x: Sequence[float]) -> float | None:
        if not self.space.optimise_gains:
            return None
        kd = self.space.gain_scales(x)[1]
        if kd not in self._hl:
            self._hl[kd] = damping_figure(self.plan, kd)
        return self._hl[kd]

    def constraints(self, ev: PointEvaluation) -> np.ndarray:
        """Every constraint of one evaluation."""
        return np.concatenate([ev.g, _extra_constraints(ev, self.crit, self.space,
                                                        self.hl(ev.x))])

    def values(self, ev: PointEvaluation) -> np.ndarray:
        if ev.objectives is None:
            return np.full(len(self.crit.objectives), PLACEHOLDER)
        return np.array([ev.objectives.value(n) for n in self.crit.objectives])

    def feasible(self, ev: PointEvaluation) -> bool:
        return ev.objectives is not None and bool(np.all(self.constraints(ev) <= 0.0))

    def point(self, ev: PointEvaluation) -> FrontPoint:
        margins = tuple((n, 1.0 - ev.objectives.value(n) / b) for n, b in self.crit.bounds)
        return FrontPoint(ev.x, ev.objectives, ev.active, margins)

    def pymoo_problem(self):
        from pymoo.core.problem import Problem

        search = self
        n_constr = self.n_limits + self.crit.n_extra(self.space)

        class _Front(Problem):
            def __init__(self):
                super().__init__(n_var=len(search.space.variables),
                                 n_obj=len(search.crit.objectives), n_ieq_constr=n_constr,
                                 xl=search.space.xl, xu=search.space.xu)

            def _evaluate(self, X, out, *args, **kwargs):
                evs = search.evaluate([tuple(x) for x in X])
                out["F"] = np.array([search.values(ev) for ev in evs])
                out["G"] = np.array([search.constraints(ev) for ev in evs])

        return _Front()

    def polish(self, starts: Sequence[PointEvaluation], resolution: float
               ) -> tuple[PointEvaluation, int]:
        """Polish the ``time`` criterion over T_f alone to ``resolution`` [s], as the
        single-objective search does, from each feasible start (each with its own shape
        and gains, held fixed), and keep the best: under ``--objective reference`` the
        bisection of T_f from every start; under ``arrival``, the feasibility boundary
        of every start (often the earliest arrival) is bisected, then the grid
        refinement of the arrival time runs at the shape and gains of the earliest
        arrival simulated. Returns the best feasible evaluation and the simulations it
        took."""
        if resolution <= 0:
            return min(starts, key=_speed), 0
        steps = 0
        if self.plan.problem.objective == "reference":
            polished = []
            for ev in starts:
                out, n = self._bisect(ev, resolution)
                polished.append(out)
                steps += n
            return min(polished, key=lambda ev: (ev.x[0], ev.x[1:])), steps
        # The arrival time is not monotone in T_f and the refinement is local.
        rests = [ev.x[1:] for ev in starts]
        for rest in rests:
            shortest = min((ev for ev in self.evaluated() if ev.x[1:] == rest
                            and self.feasible(ev)), key=lambda ev: ev.x[0])
            steps += self._bisect(shortest, resolution)[1]
        best = min((ev for ev in self.evaluated() if ev.x[1:] in rests and self.feasible(ev)),
                   key=lambda ev: (*_speed(ev), ev.x[1:]))
        ev, refined = self._refine(best)
        return ev, steps + refined

    def _bisect(self, best: PointEvaluation, resolution: float
                ) -> tuple[PointEvaluation, int]:
        """Bisect T_f below the feasible ``best`` (other variables held) to
        ``resolution`` [s]; returns the shortest feasible evaluation and the steps."""
        rest = best.x[1:]
        below = [ev.x[0] for ev in self.evaluated() if ev.x[1:] == rest
                 and ev.x[0] < best.x[0] and not self.feasible(ev)]
        t_min = self.space.variables[0].lower
        steps = 0
        if not below:
            (ev,) = self.evaluate([(t_min, *rest)])
            steps += 1
            if self.feasible(ev):
                return ev, steps
            below = [t_min]
        lo, hi = max(below), best
        while hi.x[0] - lo > resolution:
            (ev,) = self.evaluate([(0.5 * (lo + hi.x[0]), *rest)])
            steps += 1
            if self.feasible(ev):
                hi = ev
            else:
                lo = ev.x[0]
        return hi, steps

    def _refine(self, best: PointEvaluation) -> tuple[PointEvaluation, int]:
        """The arrival polish of :func:`planner.search.ga._refine` at the shape and gains
        of ``best``: log and evaluator over T_f alone."""
        from planner.search.ga import _refine

        rest = best.x[1:]

        def entry(ev: PointEvaluation) -> tuple[float, float, float]:
            ok = self.feasible(ev)
            cv = float(np.sum(np.maximum(self.constraints(ev), 0.0)))
            value = ev.objectives.time if ok else PLACEHOLDER
            return ev.x[0], 0.0 if ok else max(cv, 1.0e-12), value

        log = [entry(ev) for ev in self.evaluated() if ev.x[1:] == rest]

        def at_rest(durations):
            evs = self.evaluate([(float(d), *rest) for d in durations])
            # (value, g) with g > 0 exactly when the point is infeasible
            return [(e[2], np.array([e[1]])) for e in map(entry, evs)]

        t_f, steps = _refine(best.x[0], log, at_rest, self.plan.search)
        (ev,) = self.evaluate([(t_f, *rest)])
        return ev, steps

    def evaluated(self) -> list[PointEvaluation]:
        return list(getattr(self.evaluate, "cache", {}).values())


def _algorithm(plan: Plan, n_obj: int):
    s = plan.search
    if n_obj == 1:
        from pymoo.algorithms.soo.nonconvex.ga import GA

        return "GA", GA(pop_size=s.population,
                        n_offsprings=s.population - s.elites if s.elites else None,
                        survival=EliteSurvival(s.elites),
                        eliminate_duplicates=NumpyDuplicateElimination())
    if n_obj == 2:
        from pymoo.algorithms.moo.nsga2 import NSGA2

        return "NSGA-II", NSGA2(pop_size=s.population,
                                eliminate_duplicates=NumpyDuplicateElimination())
    from pymoo.algorithms.moo.nsga3 import NSGA3
    from pymoo.util.ref_dirs import get_reference_directions

    p = 1
    while (p + 2) * (p + 3) // 2 <= s.population:
        p += 1
    ref_dirs = get_reference_directions("das-dennis", 3, n_partitions=p)
    return "NSGA-III", NSGA3(ref_dirs=ref_dirs, pop_size=s.population,
                             eliminate_duplicates=NumpyDuplicateElimination())


def _run(plan: Plan, crit: Criteria, optimise_gains: bool, workers: int | None,
         scheduler: Any, progress: Callable[[GenerationRecord], None] | None):
    """The GA / NSGA run: (search, pymoo result, algorithm name, evaluator place)."""
    from pymoo.core.callback import Callback
    from pymoo.optimize import minimize

    space = DecisionSpace.create(plan, optimise_gains)
    check_stable(plan)
    name, algorithm = _algorithm(plan, len(crit.objectives))
    history: list[dict[str, Any]] = []
    with Evaluator(plan, space, workers, scheduler) as evaluate:
        search = _Search(plan, space, crit, evaluate)

        class _Progress(Callback):
            def notify(self, algorithm):
                pop = algorithm.pop
                feas = pop.get("CV")[:, 0] <= 0.0
                X = pop.get("X")[feas]
                best = float(X[:, 0].min()) if len(X) else float("nan")
                history.append({"generation": algorithm.n_gen,
                                "evaluations": len(evaluate.cache),
                                "feasible_share": float(np.mean(feas)),
                                "front_size": int(len(algorithm.opt)) if feas.any() else 0,
                                "min_t_f": None if math.isnan(best) else best})
                if progress is not None:
                    progress(GenerationRecord(algorithm.n_gen, len(evaluate.cache), best,
                                              float(np.mean(feas))))

        res = minimize(search.pymoo_problem(), algorithm, ("n_gen", plan.search.generations),
                       seed=plan.search.seed, callback=_Progress(), verbose=False,
                       save_history=False)
        feasible = [ev for ev in evaluate([tuple(x) for x in res.pop.get("X")])
                    if search.feasible(ev)]
        if not feasible:
            # Closest: within the limits if any motion is (then a bound or the budget
            # failed), else the least total violation.
            evs = [ev for ev in search.evaluated() if ev.limits_hold] or search.evaluated()
            cv = [float(np.sum(np.maximum(search.constraints(ev), 0.0))) for ev in evs]
            closest = evs[int(np.argmin(cv))]
            raise NoFeasibleFront(
                f"no feasible closed-loop motion in [{plan.search.t_min:g}, "
                f"{plan.search.t_max:g}] s under the bounds; the closest, T_f = "
                f"{closest.x[0]:.6g} s, broke "
                f"{_broken(search, closest)}; widen {option('t_max')} or relax the bounds"
            )
        polish_steps = 0
        if "time" in crit.objectives:
            starts = [min(feasible, key=_speed)]
            if space.n_shape:
                starts = _fastest_shapes(search, POLISH_SHAPES)
            polished, polish_steps = search.polish(starts, plan.search.polish_resolution)
            feasible.append(polished)
    return search, feasible, name, evaluate.where, polish_steps, history


def _speed(ev: PointEvaluation) -> tuple[float, float]:
    """Sort key of the fastest point: the ``time`` criterion, then T_f [s]."""
    return ev.objectives.time, ev.x[0]


def _fastest_shapes(search: _Search, n: int) -> list[PointEvaluation]:
    """The fastest feasible evaluation of each of the ``n`` shapes (and gains) whose
    fastest is fastest (:func:`_speed`), in that order."""
    best: dict[tuple[float, ...], PointEvaluation] = {}
    for ev in search.evaluated():
        if search.feasible(ev):
            rest = ev.x[1:]
            if rest not in best or _speed(ev) < _speed(best[rest]):
                best[rest] = ev
    return sorted(best.values(), key=lambda ev: (*_speed(ev), ev.x[1:]))[:n]


def _broken(search: _Search, ev: PointEvaluation) -> str:
    extra = _extra_constraints(ev, search.crit, search.space, search.hl(ev.x))
    if not ev.limits_hold and ev.active is not None:
        return f"{ev.active.joint} {ev.active.quantity}"
    names = ["arrival"] + [f"the {n} bound" for n, _ in search.crit.bounds]
    if search.space.optimise_gains:
        names.append("the stability budget")
    return names[int(np.argmax(extra))]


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
        objectives: two or three names of :data:`planner.evaluation.objectives.NAMES`.
        bounds: largest value per criterion, extra constraints.
        optimise_gains: Kp and Kd scale factors become decision variables.
        workers: processes simulating the population (None or 1: this process).
        scheduler: dask.distributed scheduler address or Client (wins over workers).
        progress: called after every generation.

    Raises:
        ConfigError: bad objectives or bounds.
        NoFeasibleFront: no feasible point.
    """
    start = _time.perf_counter()
    crit = Criteria.create(objectives, bounds)
    if len(crit.objectives) < 2:
        raise ConfigError("--pareto: give two or three objectives, e.g. time,energy")
    search, feasible, name, where, steps, history = _run(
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
        history, name, steps, _time.perf_counter() - start, where,
    )


@dataclass
class Optimum:
    """The result of :func:`minimise`: the best point and its recorded motion.

    Attributes:
        point: the optimum.
        result: its :class:`~planner.output.result.PlanResult`.
        criteria: objective and bounds.
        space: the decision space.
        simulations: distinct evaluations.
        polish_steps: bisection steps in T_f (time only).
    """

    point: FrontPoint
    result: Any
    criteria: Criteria
    space: DecisionSpace
    simulations: int
    polish_steps: int

    def to_dict(self) -> dict[str, Any]:
        """The plan-result JSON with ``result.objectives`` and ``result.minimise`` added."""
        d = self.result.to_dict()
        d["result"]["objectives"] = self.point.objectives.to_dict()
        d["result"]["minimise"] = {
            "objective": self.criteria.objectives[0],
            "bounds": dict(self.criteria.bounds),
            "bound_margins": dict(self.point.bound_margins),
            "decision": dict(zip(self.space.names, map(float, self.point.x), strict=True)),
            "simulations": self.simulations,
            "polish_steps": self.polish_steps,
        }
        return d

    def summary(self, cli: bool = False) -> str:
        """The plan summary and a line of criteria."""
        o = self.point.objectives
        name = self.criteria.objectives[0]
        crit = ", ".join(f"{n} {o.value(n):.6g} {obj.UNITS[n]}" for n in obj.NAMES)
        n = self.result.plan.problem.n_simulations
        search = f"minimised {name}; {self.polish_steps} polish simulations"
        text = self.result.summary(cli, search=search).replace(
            f"; {n} simulations,", f"; {self.simulations} simulations,")
        lines = [text, f"minimised {name}: {crit}"]
        if self.criteria.bounds:
            lines.append("bounds: " + ", ".join(
                f"{n} <= {b:g} ({100 * m:.2f} % free)"
                for (n, b), (_, m) in zip(self.criteria.bounds, self.point.bound_margins,
                                          strict=True)))
        if self.space.optimise_gains:
            kp, kd = self.space.gain_scales(self.point.x)
            lines.append(f"gain scales: Kp x {kp:.4g}, Kd x {kd:.4g}")
        return "\n".join(lines)

    def write_json(self, path) -> None:
        """Write :meth:`to_dict` atomically."""
        import json

        from planner.core.io import atomic_write_text

        atomic_write_text(path, json.dumps(self.to_dict(), indent=1, allow_nan=False))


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
    start = _time.perf_counter()
    crit = Criteria.create([objective], bounds, "--minimise")
    search, feasible, _, _, steps, _ = _run(plan, crit, optimise_gains, workers, scheduler,
                                           progress)
    best = min(feasible, key=lambda ev: (search.values(ev)[0], ev.x[0]))
    result = point_result(plan, search.space, best.x, _time.perf_counter() - start)
    return Optimum(search.point(best), result, crit, search.space,
                   len(search.evaluated()), steps)
