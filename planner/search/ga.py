"""Genetic-algorithm search of the best feasible motion time (eq. 5-6).

One decision variable, T_f in [t_min, t_max]; one normalised inequality constraint
g <= 0 per limit (see :mod:`planner.evaluation.constraints`); the fitness is the objective value
the evaluator returns for each T_f (:data:`OBJECTIVES`): the arrival time of the
simulated motion (``arrival``, the default) or T_f itself (``reference``, the paper's
eq. 5). pymoo ranks feasible individuals by fitness and infeasible ones by their total
violation, so the search is guided even while no individual is feasible.

The polish after the GA depends on the objective:

- ``reference``: bisection of the bracket between the GA's best feasible T_f and the
  largest infeasible T_f below it (the fitness is T_f, so the answer is the feasibility
  boundary);
- ``arrival``: grid refinement of the bracket around the best feasible T_f (its nearest
  evaluated neighbours): :data:`REFINE_POINTS` equally spaced T_f inside it are
  simulated as one batch, the best of all becomes the centre of the next, narrower
  bracket, until the bracket is ``2 * polish_resolution`` wide. The arrival time need
  not be monotone in T_f, nor is it smallest at the feasibility boundary (a slower
  reference can arrive earlier), and it moves in whole controller ticks, so a bisection
  of the feasibility boundary would answer the wrong question. The refinement is
  local: the GA chooses the basin; it can only lower the arrival time.

The defaults (:mod:`planner.spec.options`) are the paper's MATLAB settings: population
20, 20 generations, 5 elites carried over unchanged, function tolerance 1e-8. The stall
window differs: a search of
T_f alone ends after :data:`STALL_T_F` generations without an improvement of the best
fitness (on planar3 the GA's best stops moving after 3 generations, and the polish
narrows its bracket afterwards; a 3-generation window ended 2 of 33 tested tasks in a
worse basin, 5 none), while a search with shape parameters runs all its generations (a
short window stopped it 3-4 % above its optimum on the UR5 and the Panda).
``configs/planar3-paper.toml`` sets MATLAB's default window of 50 generations, which 20
generations never reach. With one variable, MATLAB's scattered crossover can only copy a
parent; here pymoo's simulated binary crossover and polynomial mutation do the
exploring.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.core.deferred import deferred_functions
from planner.core.exceptions import ConfigError, SearchSettingError, option
from planner.evaluation.problem import OBJECTIVES
from planner.spec.defaults import DEFAULTS

# pymoo's indicators import moocore, its progress display alive_progress (about 10 ms of
# start-up); the GA calls neither
with deferred_functions("moocore"), deferred_functions("alive_progress"):
    from pymoo.algorithms.soo.nonconvex.ga import GA
    from pymoo.core.callback import Callback
    from pymoo.core.duplicate import DefaultDuplicateElimination
    from pymoo.core.population import Population
    from pymoo.core.problem import Problem
    from pymoo.core.survival import Survival
    from pymoo.optimize import minimize
    from pymoo.termination.collection import TerminationCollection
    from pymoo.termination.cv import ConstraintViolationTermination
    from pymoo.termination.ftol import SingleObjectiveSpaceTermination
    from pymoo.termination.max_gen import MaximumGenerationTermination
    from pymoo.termination.robust import RobustTermination

SEED_MAX = 2**32 - 1  # NumPy's legacy seeding, which pymoo uses, takes 32 bits

# What the GA and the polish call: candidates to (objective value [s], constraint vector g);
# a candidate is T_f [s] (a float) when there is no shape parameter, else the tuple
# (T_f, *shape) (planner.reference.timing). A planner.evaluation.evaluator.Evaluator is one.
Fitness = Callable[[Iterable[Any]], list[tuple[float, np.ndarray]]]

REFINE_POINTS = 6  # T_f simulated per round of the arrival polish
REFINE_ROUNDS = 30  # at most (a bracket shrinks by 2 / 7 per round)
STALL_T_F = 5  # automatic stall window of a search of T_f alone [generations]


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
        stall_generations: generations over which the tolerance is measured; 0 chooses
            it: :data:`STALL_T_F` for a search of T_f alone, none (all generations)
            with shape parameters.
        seed: random seed; the same seed gives the same result.
        polish_resolution: after the GA, narrow the bracket of the best T_f (see the
            module docstring) to this resolution, in [s]; 0 turns the polish off.
        objective: ``"arrival"`` (the fitness is the arrival time) or ``"reference"``
            (the fitness is T_f); it chooses the polish.
    """

    t_min: float = DEFAULTS["search.t_min"]
    t_max: float = DEFAULTS["search.t_max"]
    population: int = DEFAULTS["search.population"]
    generations: int = DEFAULTS["search.generations"]
    elites: int = DEFAULTS["search.elites"]
    tolerance: float = DEFAULTS["search.tolerance"]
    stall_generations: int = DEFAULTS["search.stall_generations"]
    seed: int = DEFAULTS["search.seed"]
    polish_resolution: float = DEFAULTS["search.polish_resolution"]
    objective: str = DEFAULTS["search.objective"]

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ConfigError(
                f"{option('objective')} {self.objective!r}: choose one of "
                f"{', '.join(OBJECTIVES)}"
            )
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
            raise SearchSettingError(f"population {self.population} must be at least 2")
        if self.generations < 1:
            raise SearchSettingError(f"generations {self.generations} must be at least 1")
        if not 0 <= self.elites < self.population:
            raise SearchSettingError(f"elites {self.elites} must be in [0, population)")
        if isinstance(self.stall_generations, bool) or self.stall_generations < 0:
            raise ConfigError(
                f"{option('stall_generations')} = {self.stall_generations!r} must be 0 "
                "(automatic) or a number of generations"
            )
        if not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise ConfigError(f"tolerance {self.tolerance!r} must be positive")
        if isinstance(self.seed, bool) or not 0 <= self.seed <= SEED_MAX:
            raise ConfigError(
                f"{option('seed')} = {self.seed!r} must be an integer from 0 to {SEED_MAX}"
            )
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
        best_value: its objective value in [s] (arrival time or T_f), NaN if none yet.
    """

    generation: int
    evaluations: int
    best_duration: float
    feasible_share: float
    best_value: float = float("nan")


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
        polish_steps: simulations of the polish.
        values: the objective value in [s] of each entry of ``evaluated``.
        best_value: objective value of ``best_duration`` in [s].
        ga_best_value: objective value of ``ga_best_duration`` in [s].
        objective: what was minimised (:data:`OBJECTIVES`).
    """

    best_duration: float
    feasible: bool
    history: list[GenerationRecord] = field(default_factory=list)
    evaluated: list[tuple[float, float]] = field(default_factory=list)
    ga_best_duration: float = float("nan")
    polish_steps: int = 0
    values: list[float] = field(default_factory=list)
    best_value: float = float("nan")
    ga_best_value: float = float("nan")
    objective: str = "reference"
    best_shape: tuple[float, ...] = ()

    @property
    def best(self) -> float | tuple[float, ...]:
        """The best candidate: T_f, or (T_f, *shape) with shape parameters."""
        return (self.best_duration, *self.best_shape) if self.best_shape else self.best_duration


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
    """pymoo's default duplicate test (Euclidean distance <= 1e-16) without its
    population-by-population distance matrix.

    With one decision variable the test is decided on the sorted values: the same
    decisions as pymoo's (``sqrt(d**2) == abs(d)`` in binary floating point, and floating
    subtraction is monotone), in O(N log N) time and O(N) memory. pymoo's matrix would
    need 75 GiB for a population of 100 000, and its ``scipy.spatial`` import takes a third
    of a second (a fifth of a planar3 plan with the compiled kernel).
    """

    def calc_dist(self, pop, other=None):
        X = self.func(pop)
        Y = X if other is None else self.func(other)
        D = np.sqrt(np.sum((X[:, None, :] - Y[None, :, :]) ** 2, axis=-1))
        if other is None:
            D[np.triu_indices(len(X))] = np.inf
        return D

    def _do(self, pop, other, is_duplicate):
        X = np.asarray(self.func(pop), dtype=float)
        if X.ndim != 2 or X.shape[1] != 1:  # several variables: pymoo's matrix
            return super()._do(pop, other, is_duplicate)
        x = X[:, 0]
        if other is None:
            is_duplicate |= has_earlier_twin(x, self.epsilon)
        else:
            y = np.asarray(self.func(other), dtype=float).reshape(-1)
            is_duplicate |= has_twin(x, y, self.epsilon)
        return is_duplicate


def has_twin(x: np.ndarray, y: np.ndarray, eps: float) -> np.ndarray:
    """For each x[i]: is some y[j] within ``eps`` (``abs(x[i] - y[j]) <= eps``; NaN never
    is)? Only the neighbours of x[i] in the sorted y can be the nearest."""
    y = np.sort(y[~np.isnan(y)])
    if y.size == 0:
        return np.zeros(x.shape, dtype=bool)
    q = np.searchsorted(y, x)
    below = y[np.clip(q - 1, 0, y.size - 1)]
    above = y[np.clip(q, 0, y.size - 1)]
    with np.errstate(invalid="ignore"):
        return (np.abs(x - below) <= eps) | (np.abs(above - x) <= eps)


def has_earlier_twin(x: np.ndarray, eps: float) -> np.ndarray:
    """For each x[i]: is some x[j] with j < i within ``eps``? (pymoo's test of a
    population against itself: the lower triangle of the distance matrix.)

    Values closer than ``eps`` to their sorted neighbour form clusters; only inside a
    cluster can two values be within ``eps``, and a sliding window over the cluster
    finds, for each value, the smallest index within ``eps`` of it.
    """
    out = np.zeros(x.shape, dtype=bool)
    order = np.argsort(x, kind="stable")
    s = x[order]
    with np.errstate(invalid="ignore"):
        near = np.diff(s) <= eps  # NaN (and inf - inf) never near
    if not near.any():
        return out
    edges = np.diff(np.concatenate(([0], near.astype(np.int8), [0])))
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        _mark_cluster(s[a : b + 1].tolist(), order[a : b + 1].tolist(), eps, out)
    return out


def _mark_cluster(vals: list[float], idx: list[int], eps: float, out: np.ndarray) -> None:
    window: deque[int] = deque()  # positions in [lo, hi], increasing idx
    lo, hi = 0, -1
    for p, v in enumerate(vals):
        while v - vals[lo] > eps:
            lo += 1
        while hi + 1 < len(vals) and vals[hi + 1] - v <= eps:
            hi += 1
            while window and idx[window[-1]] >= idx[hi]:
                window.pop()
            window.append(hi)
        while window[0] < lo:
            window.popleft()
        out[idx[p]] = idx[window[0]] < idx[p]


class _MotionTimeProblem(Problem):
    def __init__(self, settings: GASettings, n_constr: int, evaluator: Fitness, log: list,
                 shape_bounds: tuple[tuple[float, float], ...] = ()):
        if shape_bounds:
            xl = np.array([settings.t_min] + [lo for lo, _ in shape_bounds])
            xu = np.array([settings.t_max] + [hi for _, hi in shape_bounds])
            super().__init__(n_var=xl.size, n_obj=1, n_ieq_constr=n_constr, xl=xl, xu=xu)
        else:
            super().__init__(
                n_var=1, n_obj=1, n_ieq_constr=n_constr, xl=settings.t_min, xu=settings.t_max
            )
        self._shaped = bool(shape_bounds)
        self._evaluator = evaluator
        self._log = log

    def _evaluate(self, X, out, *args, **kwargs):
        if self._shaped:
            candidates = [tuple(float(v) for v in x) for x in X]
        else:
            candidates = [float(x) for x in X[:, 0]]
        out["F"], out["G"] = _run(self._evaluator, candidates, self._log)


def _run(evaluator: Fitness, durations: list[float], log: list) -> tuple[np.ndarray, np.ndarray]:
    """Evaluate ``durations``; log (T_f, total violation, value) of each; return the
    fitness column and the constraint rows."""
    results = evaluator(durations)
    F = np.array([float(f) for f, _ in results])
    G = np.array([g for _, g in results])
    for d, f, g in zip(durations, F, G, strict=True):
        log.append((d, float(np.sum(np.maximum(g, 0.0))), float(f)))
    return F[:, None], G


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
        best = value = float("nan")
        if opt is not None and len(opt) and opt.get("CV")[0, 0] <= 0.0:
            best = float(opt.get("X")[0, 0])
            value = float(opt.get("F")[0, 0])
        rec = GenerationRecord(algorithm.n_gen, len(self._log), best, float(np.mean(feas)),
                               value)
        self.records.append(rec)
        if self._progress is not None:
            self._progress(rec)


def stall_window(settings: GASettings, shaped: bool) -> int:
    """Generations without improvement that end the GA (:attr:`GASettings.stall_generations`;
    a window longer than the run never ends it)."""
    if settings.stall_generations:
        return settings.stall_generations
    return settings.generations + 1 if shaped else STALL_T_F


def search(
    settings: GASettings,
    n_constr: int,
    evaluator: Fitness,
    progress: Callable[[GenerationRecord], None] | None = None,
    shape_bounds: tuple[tuple[float, float], ...] = (),
) -> SearchResult:
    """Run the GA.

    Args:
        settings: interval and GA parameters.
        n_constr: length of the constraint vector.
        evaluator: maps a list of candidates to a list of (objective value, g) with g the
            constraint vector; a candidate is T_f, or (T_f, *shape) with ``shape_bounds``.
        progress: called after every generation.
        shape_bounds: (low, high) of each shape parameter of the timing law, the decision
            variables after T_f; empty: T_f alone (the paper's search).
    """
    log: list[tuple[Any, float, float]] = []
    problem = _MotionTimeProblem(settings, n_constr, evaluator, log, tuple(shape_bounds))
    algorithm = GA(
        pop_size=settings.population,
        n_offsprings=settings.population - settings.elites if settings.elites else None,
        survival=EliteSurvival(settings.elites),
        eliminate_duplicates=NumpyDuplicateElimination(),
    )
    termination = _termination(settings, bool(shape_bounds))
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
    def outcome(best: float, feasible: bool, ga_best: float = float("nan"), steps: int = 0):
        values = {d: f for d, _, f in log}
        return SearchResult(
            best, feasible, history.records, [(d, cv) for d, cv, _ in log], ga_best, steps,
            [f for _, _, f in log], values[best], values.get(ga_best, float("nan")),
            settings.objective,
        )

    if shape_bounds:
        return _shaped_outcome(res, log, evaluator, settings, history.records)
    if res.X is None:
        return outcome(min(log, key=lambda e: (e[1], e[0]))[0], False)
    ga_best = float(np.atleast_1d(res.X)[0])
    polish = _bisect if settings.objective == "reference" else _refine
    best, steps = polish(ga_best, log, evaluator, settings)
    return outcome(best, True, ga_best, steps)


def _termination(settings: GASettings, shaped: bool) -> TerminationCollection:
    """pymoo's default single-objective termination without its design-space test: the
    stall window on the best feasible fitness (``tolerance``), the same window on the
    least constraint violation (tolerance 0), and the generation limit. The design-space
    test (the IGD between successive populations, computed by moocore every generation)
    could never end this GA: only the elites of a generation are in the next one, so
    the IGD is never 0, the tolerance this search would set for it."""
    period = stall_window(settings, shaped)
    return TerminationCollection(
        RobustTermination(
            ConstraintViolationTermination(0.0, terminate_when_feasible=False), period=period
        ),
        RobustTermination(
            SingleObjectiveSpaceTermination(settings.tolerance, only_feas=True), period=period
        ),
        MaximumGenerationTermination(settings.generations),
    )


def _shaped_outcome(res, log, evaluator: Fitness, settings: GASettings,
                    records) -> SearchResult:
    """The outcome with shape parameters: the GA's best candidate, then the polish of the
    objective (:func:`_bisect` or :func:`_refine`) over T_f alone at that shape, with the
    T_f simulated at that shape as its log and t_min as the lower bracket if none failed."""

    def result(best: tuple, feasible: bool, ga_best: float = float("nan"), steps: int = 0):
        values = {c: f for c, _, f in log}
        ga = values.get((ga_best, *best[1:]), float("nan"))
        return SearchResult(
            best[0], feasible, records, [(c, cv) for c, cv, _ in log], ga_best, steps,
            [f for _, _, f in log], values[best], ga, settings.objective, tuple(best[1:]),
        )

    if res.X is None:
        return result(min(log, key=lambda e: (e[1], e[0][0]))[0], False)
    x = tuple(float(v) for v in np.atleast_1d(res.X))
    ga_best, shape = x[0], x[1:]
    sub = [(c[0], cv, f) for c, cv, f in log if c[1:] == shape]
    if settings.objective == "reference" and not any(cv > 0.0 for _, cv, _ in sub):
        (f, g), = evaluator([(settings.t_min, *shape)])
        entry = (settings.t_min, float(np.sum(np.maximum(g, 0.0))), float(f))
        sub.append(entry)
        log.append(((entry[0], *shape), entry[1], entry[2]))
    seen = len(sub)

    def at_shape(durations):
        return evaluator([(float(d), *shape) for d in durations])

    polish = _bisect if settings.objective == "reference" else _refine
    best, steps = polish(ga_best, sub, at_shape, settings)
    log.extend(((d, *shape), cv, f) for d, cv, f in sub[seen:])
    return result((best, *shape), True, ga_best, steps)


def _bisect(
    best: float, log: list[tuple[float, float, float]], evaluator: Fitness,
    settings: GASettings,
) -> tuple[float, int]:
    """Bisect the bracket between ``best`` (feasible) and the largest infeasible T_f below
    it. The answer is always a simulated, feasible T_f no larger than ``best``."""
    resolution = settings.polish_resolution
    below = [d for d, cv, _ in log if cv > 0.0 and d < best]
    if resolution <= 0 or not below:
        return best, 0
    lo, hi, steps = max(below), best, 0
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:  # neighbouring floats: the bracket cannot shrink further
            break
        _run(evaluator, [mid], log)
        if log[-1][1] > 0.0:
            lo = mid
        else:
            hi = mid
        steps += 1
    return hi, steps


def _refine(
    best: float, log: list[tuple[float, float, float]], evaluator: Fitness,
    settings: GASettings,
) -> tuple[float, int]:
    """Grid refinement of the bracket around the best feasible T_f (module docstring).
    The answer is a simulated, feasible T_f whose objective value is no larger than that
    of ``best``."""
    resolution = settings.polish_resolution
    if resolution <= 0:
        return best, 0
    steps = 0
    for _ in range(REFINE_ROUNDS):
        feasible = {d: f for d, cv, f in log if cv <= 0.0}
        best = min(feasible, key=lambda d: (feasible[d], d))
        xs = sorted({d for d, _, _ in log} | {settings.t_min, settings.t_max})
        i = xs.index(best)
        lo, hi = xs[max(i - 1, 0)], xs[min(i + 1, len(xs) - 1)]
        if hi - lo <= 2.0 * resolution:
            break
        grid = lo + (hi - lo) * np.arange(1, REFINE_POINTS + 1) / (REFINE_POINTS + 1)
        seen = {d for d, _, _ in log}
        new = [float(t) for t in grid if float(t) not in seen]
        if not new:
            break
        _run(evaluator, new, log)
        steps += len(new)
    feasible = {d: f for d, cv, f in log if cv <= 0.0}
    return min(feasible, key=lambda d: (feasible[d], d)), steps
