"""Genetic-algorithm search of the minimum feasible motion time (eq. 5-6).

One decision variable, T_f in [t_min, t_max]; fitness T_f; one normalised inequality
constraint g <= 0 per limit (see :mod:`planner.constraints`). pymoo ranks feasible
individuals by T_f and infeasible ones by their total violation, so the search is
guided even while no individual is feasible.

The defaults are the paper's MATLAB settings: population 20, 20 generations, 5 elites
carried over unchanged, function tolerance 1e-8 over MATLAB's default stall window of 50
generations (so with 20 generations the tolerance never ends a run early). With one
variable, MATLAB's scattered crossover can only copy a parent; here pymoo's simulated
binary crossover and polynomial mutation do the exploring.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
from pymoo.algorithms.soo.nonconvex.ga import GA
from pymoo.core.callback import Callback
from pymoo.core.duplicate import DefaultDuplicateElimination
from pymoo.core.population import Population
from pymoo.core.problem import Problem
from pymoo.core.survival import Survival
from pymoo.optimize import minimize
from pymoo.termination.default import DefaultSingleObjectiveTermination

from .exceptions import ConfigError, option

Evaluator = Callable[[Iterable[float]], list[tuple[float, np.ndarray]]]


@dataclass(frozen=True)
class GASettings:
    """Search interval and GA parameters.

    Attributes:
        t_min: lower bound of T_f in [s].
        t_max: upper bound of T_f in [s].
        population: individuals per generation.
        generations: maximum number of generations.
        elites: best individuals carried unchanged into the next generation.
        tolerance: change of the best fitness, in [s], below which the run has stalled.
        stall_generations: generations over which the tolerance is measured.
        seed: random seed; the same seed gives the same result.
        polish_resolution: after the GA, bisect between the best feasible T_f and the
            largest infeasible T_f below it until they are this close, in [s]; 0 turns
            the polish off.
    """

    t_min: float = 0.2
    t_max: float = 5.0
    population: int = 20
    generations: int = 20
    elites: int = 5
    tolerance: float = 1e-8
    stall_generations: int = 50
    seed: int = 1
    polish_resolution: float = 1e-4

    def __post_init__(self) -> None:
        for name in ("t_min", "t_max"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(
                    f"{option(name)} = {value!r} s must be a positive number"
                )
        if self.t_min >= self.t_max:
            raise ConfigError(
                f"search interval [{self.t_min:g}, {self.t_max:g}] s is empty or inverted; "
                f"give {option('t_min')} below {option('t_max')}"
            )
        if self.population < 2:
            raise ConfigError(f"population {self.population} must be at least 2")
        if self.generations < 1:
            raise ConfigError(f"generations {self.generations} must be at least 1")
        if not 0 <= self.elites < self.population:
            raise ConfigError(f"elites {self.elites} must be in [0, population)")
        if not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise ConfigError(f"tolerance {self.tolerance!r} must be positive")
        if not (math.isfinite(self.polish_resolution) and self.polish_resolution >= 0):
            raise ConfigError(f"polish resolution {self.polish_resolution!r} must be >= 0")


@dataclass
class GenerationRecord:
    """Summary of one generation.

    Attributes:
        generation: 1-based index.
        evaluations: simulations run so far.
        best_duration: best feasible T_f so far in [s], NaN if none yet.
        feasible_share: fraction of this generation's population that is feasible.
    """

    generation: int
    evaluations: int
    best_duration: float
    feasible_share: float


@dataclass
class SearchResult:
    """Outcome of the GA.

    Attributes:
        best_duration: best T_f found in [s]; for an infeasible run the individual with the
            least total violation.
        feasible: whether ``best_duration`` satisfies every constraint.
        history: one record per generation.
        evaluated: every (T_f, total violation) simulated, in order.
        ga_best_duration: best feasible T_f of the GA alone, before the polish.
        polish_steps: bisection steps of the polish.
    """

    best_duration: float
    feasible: bool
    history: list[GenerationRecord] = field(default_factory=list)
    evaluated: list[tuple[float, float]] = field(default_factory=list)
    ga_best_duration: float = float("nan")
    polish_steps: int = 0


class EliteSurvival(Survival):
    """MATLAB-style elitism: the best ``n_elites`` parents plus all offspring survive.

    Ranking is by constraint violation, then by fitness. If duplicate elimination left
    fewer offspring than needed, the next-best parents fill the population.
    """

    def __init__(self, n_elites: int):
        super().__init__(filter_infeasible=False)
        self.n_elites = n_elites

    @staticmethod
    def _rank(pop: Population) -> np.ndarray:
        cv = pop.get("CV")[:, 0]
        f = pop.get("F")[:, 0]
        return np.lexsort((f, cv))

    def _do(self, problem, pop, n_survive=None, algorithm=None, **kwargs):
        parents = getattr(algorithm, "pop", None)
        n_par = len(parents) if parents is not None else 0
        if n_survive is None or n_par == 0 or len(pop) <= n_survive or n_par >= len(pop):
            order = self._rank(pop)
            return pop[order[:n_survive]]
        par, off = pop[:n_par], pop[n_par:]
        ranked_par = par[self._rank(par)]
        n_off = min(len(off), n_survive - self.n_elites)
        off_ranked = off[self._rank(off)][:n_off]
        n_fill = n_survive - n_off
        merged = Population.merge(ranked_par[:n_fill], off_ranked)
        return merged[self._rank(merged)]


class NumpyDuplicateElimination(DefaultDuplicateElimination):
    """pymoo's default duplicate test (Euclidean distance <= 1e-16) computed with NumPy.

    The same decisions as pymoo's, without its import of ``scipy.spatial`` (a third of a
    second, a fifth of a planar3 plan with the compiled kernel).
    """

    def calc_dist(self, pop, other=None):
        X = self.func(pop)
        Y = X if other is None else self.func(other)
        D = np.sqrt(np.sum((X[:, None, :] - Y[None, :, :]) ** 2, axis=-1))
        if other is None:
            D[np.triu_indices(len(X))] = np.inf
        return D


class _MotionTimeProblem(Problem):
    def __init__(self, settings: GASettings, n_constr: int, evaluator: Evaluator, log: list):
        super().__init__(
            n_var=1, n_obj=1, n_ieq_constr=n_constr, xl=settings.t_min, xu=settings.t_max
        )
        self._evaluator = evaluator
        self._log = log

    def _evaluate(self, X, out, *args, **kwargs):
        durations = [float(x) for x in X[:, 0]]
        results = self._evaluator(durations)
        G = np.array([g for _, g in results])
        out["F"] = np.array(durations)[:, None]
        out["G"] = G
        for d, g in zip(durations, G, strict=True):
            self._log.append((d, float(np.sum(np.maximum(g, 0.0)))))


class _History(Callback):
    def __init__(self, log: list, progress: Callable[[GenerationRecord], None] | None):
        super().__init__()
        self.records: list[GenerationRecord] = []
        self._log = log
        self._progress = progress

    def notify(self, algorithm):
        pop = algorithm.pop
        feas = pop.get("CV")[:, 0] <= 0.0
        opt = algorithm.opt
        best = float("nan")
        if opt is not None and len(opt) and opt.get("CV")[0, 0] <= 0.0:
            best = float(opt.get("X")[0, 0])
        rec = GenerationRecord(algorithm.n_gen, len(self._log), best, float(np.mean(feas)))
        self.records.append(rec)
        if self._progress is not None:
            self._progress(rec)


def search(
    settings: GASettings,
    n_constr: int,
    evaluator: Evaluator,
    progress: Callable[[GenerationRecord], None] | None = None,
) -> SearchResult:
    """Run the GA.

    Args:
        settings: interval and GA parameters.
        n_constr: length of the constraint vector.
        evaluator: maps a list of T_f to a list of (T_f, g) with g the constraint vector.
        progress: called after every generation.
    """
    log: list[tuple[float, float]] = []
    problem = _MotionTimeProblem(settings, n_constr, evaluator, log)
    algorithm = GA(
        pop_size=settings.population,
        n_offsprings=settings.population - settings.elites if settings.elites else None,
        survival=EliteSurvival(settings.elites),
        eliminate_duplicates=NumpyDuplicateElimination(),
    )
    termination = DefaultSingleObjectiveTermination(
        xtol=0.0,
        cvtol=0.0,
        ftol=settings.tolerance,
        period=settings.stall_generations,
        n_max_gen=settings.generations,
        n_max_evals=10**9,
    )
    history = _History(log, progress)
    res = minimize(
        problem,
        algorithm,
        termination,
        seed=settings.seed,
        callback=history,
        verbose=False,
        save_history=False,
    )
    if res.X is None:
        best = min(log, key=lambda e: (e[1], e[0]))[0]
        return SearchResult(best, False, history.records, log, float("nan"))
    ga_best = float(np.atleast_1d(res.X)[0])
    best, steps = _polish(ga_best, log, evaluator, settings.polish_resolution)
    return SearchResult(best, True, history.records, log, ga_best, steps)


def _polish(
    best: float, log: list[tuple[float, float]], evaluator: Evaluator, resolution: float
) -> tuple[float, int]:
    """Bisect the bracket between ``best`` (feasible) and the largest infeasible T_f below
    it. The answer is always a simulated, feasible T_f no larger than ``best``."""
    below = [d for d, cv in log if cv > 0.0 and d < best]
    if resolution <= 0 or not below:
        return best, 0
    lo, hi, steps = max(below), best, 0
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        ((_, g),) = evaluator([mid])
        cv = float(np.sum(np.maximum(g, 0.0)))
        log.append((mid, cv))
        if cv > 0.0:
            lo = mid
        else:
            hi = mid
        steps += 1
    return hi, steps
