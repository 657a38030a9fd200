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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.core.exceptions import EXIT_INFEASIBLE, ConfigError, PlannerError, option
from planner.evaluation import objectives as obj
from planner.evaluation.constraints import Margin
from planner.evaluation.evaluator import Evaluator
from planner.evaluation.objectives import Objectives
from planner.search.ga import EliteSurvival, GenerationRecord, NumpyDuplicateElimination
from planner.search.plan import Plan, check_stable
from planner.search.points import (
    DecisionSpace,
    PointEvaluation,
    PointEvaluator,
    PopulationEvaluator,
    damping_figure,
)

if TYPE_CHECKING:
    pass

POLISH_SHAPES = 3  # shapes whose fastest point the minimum-time polish starts from
PLACEHOLDER = 1e30  # criterion value of an infeasible point (pymoo ranks those by CV only)


class NoFeasibleFront(PlannerError):
    """No decision vector satisfied every constraint (exit code 3)."""

    exit_code = EXIT_INFEASIBLE


# ---------------------------------------------------------------- constraints
@dataclass(frozen=True)
class Criteria:
    """What is optimised and bounded.

    Attributes:
        objectives: criteria minimised (1 to 3 names of :data:`.objectives.NAMES`).
        bounds: largest allowed value per criterion (units :data:`.objectives.UNITS`).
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
        self.n_limits = plan.problem.n_constraints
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


def run_search(plan: Plan, crit: Criteria, optimise_gains: bool, workers: int | None,
         scheduler: Any, progress: Callable[[GenerationRecord], None] | None):
    """The GA / NSGA run through one :class:`~planner.evaluation.evaluator.Evaluator` made
    for it: (search, feasible evaluations, algorithm name, evaluator place, polish steps,
    history, evaluator)."""
    from pymoo.core.callback import Callback
    from pymoo.optimize import minimize

    space = DecisionSpace.create(plan, optimise_gains)
    evaluator = Evaluator(plan.problem)
    check_stable(plan, evaluator)
    name, algorithm = _algorithm(plan, len(crit.objectives))
    history: list[dict[str, Any]] = []
    with PointEvaluator(plan, space, workers, scheduler, evaluator) as evaluate:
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
                anchor = _nested_anchor(plan, space, search, evaluate, evaluator)
                feasible += anchor
                starts = _fastest_shapes(search, POLISH_SHAPES)
            polished, polish_steps = search.polish(starts, plan.search.polish_resolution)
            feasible.append(polished)
    return search, feasible, name, evaluate.where, polish_steps, history, evaluator


def _nested_anchor(plan: Plan, space: DecisionSpace, search: _Search, evaluate,
                   evaluator: Evaluator) -> list[PointEvaluation]:
    """The single-objective minimum of the ``time`` criterion, found by the nested search
    of :func:`planner.run.solve` (tested within 0.5 % of a dense scan), evaluated as a
    point of the front: ``[it]`` if it meets the front's bounds, else ``[]``. It anchors
    the front's fastest end where the GA's sample of the shape missed that basin; only
    for one timing shape parameter without gain factors (the decision space the nested
    search covers)."""
    from planner.search.shaped import nested_search, uses_nested_search

    shapes = plan.problem.shape_bounds
    if space.n_shape != 1 or space.optimise_gains or not uses_nested_search(shapes):
        return []
    outcome = nested_search(plan.search, evaluator, None, shapes)
    if not outcome.feasible:
        return []
    ev, = evaluate([(outcome.best_duration, *outcome.best_shape)])
    return [ev] if search.feasible(ev) else []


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


