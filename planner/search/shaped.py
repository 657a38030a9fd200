"""Nested search of a timing law with one shape parameter (``--timing topp``: T_f and the
smoothing fraction w), the default search of a shaped plan (docs/modelling.md, Optimiser).

For a fixed shape, feasibility is close to monotone in T_f (a slower reference asks less
of every limit), and the best arrival lies at or just above the feasibility boundary. So
the search is nested:

- **inside**, for each shape w, a bracketed bisection of T_f finds the least feasible
  T_f: the bracket [lo, hi] is a guess (from [t_min, 2 t_min] for the first shapes, from
  the neighbouring shapes' boundaries +- :data:`BRACKET_PAD` afterwards), widened by
  doubling until lo fails and hi passes, then halved down to :data:`COARSE_RESOLUTION`
  in the first round, :data:`ROUND_RESOLUTION` (or the polish resolution if coarser)
  afterwards; the shape's value is the best objective (arrival time, or T_f) of the
  feasible T_f it simulated;
- **outside**, over w: :data:`COARSE_SHAPES` shapes spaced geometrically over the
  interval (the best smoothing is small on every tested task), then rounds that place
  a new shape halfway between the best shape and each of its neighbours, until both
  gaps are at most :data:`SHAPE_RESOLUTION` (or :data:`SHAPE_ROUNDS` rounds ran);
- **last**, the polish of the objective over T_f at the best shape (its simulated T_f
  as the log), as after the GA: :func:`planner.search.ga._refine` for the arrival
  time, :func:`planner.search.ga._bisect` of the boundary for ``reference``.

The inner searches of one round run side by side: each step simulates one T_f per
shape as one batch (lockstep, the kernel's threads or the worker pool). Only each run's
verdict is read, so :func:`planner.run.solve` gives this search an evaluator whose
violating runs end at the first violating tick (``graded=False``); the violations it
logs are those up to that tick. Nothing is random, so the answer does not depend on the
seed or on the number of workers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator
from typing import Any

import numpy as np

from planner.search.ga import (
    Fitness,
    GASettings,
    GenerationRecord,
    SearchResult,
    _bisect,
    _refine,
)

COARSE_SHAPES = 7  # shapes of the first round, geometrically spaced over the interval
SHAPE_ROUNDS = 8  # refinement rounds at most (each halves the gaps around the best)
SHAPE_RESOLUTION = 1e-3  # gap between the best shape and its neighbours that ends it
COARSE_RESOLUTION = 2e-3  # T_f resolution of the first round's bisections [s]
ROUND_RESOLUTION = 5e-4  # T_f resolution of the later rounds' bisections [s], at least
BRACKET_PAD = 0.01  # a later round's T_f bracket: its neighbours' boundaries +- 1 %
MAX_ROUNDS = 1 + SHAPE_ROUNDS  # rounds of the search at most (the progress's total)


def uses_nested_search(shape_bounds: tuple[tuple[float, float], ...]) -> bool:
    """Whether :func:`planner.run.solve` searches with :func:`nested_search` (one shape
    parameter: ``--timing topp``, or a sequence of two segments) rather than the GA."""
    return len(shape_bounds) == 1

# An inner search: yields the T_f to simulate, receives its total violation, returns the
# least feasible T_f found (None if t_max fails).
Inner = Generator[float, float, float | None]


def boundary(lo: float, hi: float, resolution: float, t_min: float, t_max: float) -> Inner:
    """The least feasible T_f in [t_min, t_max] by a bracketed bisection from the guess
    [lo, hi] (module docstring)."""
    lo, hi = max(lo, t_min), min(max(hi, lo), t_max)
    step = max(hi - lo, resolution)
    hi_passes = False
    while True:  # a lower end that fails
        if (yield lo) > 0.0:
            break
        if lo <= t_min:
            return lo
        hi, lo, step, hi_passes = lo, max(t_min, lo - step), 2.0 * step, True
    while not hi_passes:  # an upper end that passes
        hi = max(hi, min(t_max, lo + step))
        if (yield hi) <= 0.0:
            break
        if hi >= t_max:
            return None
        lo, step = hi, 2.0 * step
        hi = min(t_max, hi + step)
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:
            break
        if (yield mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return hi


def coarse_shapes(low: float, high: float, n: int = COARSE_SHAPES) -> list[float]:
    """``n`` shapes from ``low`` to ``high``, geometrically spaced (arithmetically if
    ``low`` is not positive)."""
    if low > 0.0:
        return [float(v) for v in np.geomspace(low, high, n)]
    return [float(v) for v in np.linspace(low, high, n)]


def nested_search(
    settings: GASettings,
    evaluator: Fitness,
    progress: Callable[[GenerationRecord], None] | None,
    shape_bounds: tuple[tuple[float, float], ...],
) -> SearchResult:
    """The nested search (module docstring) of T_f and one shape parameter."""
    (w_lo, w_hi), = shape_bounds
    t_min, t_max = settings.t_min, settings.t_max
    fine = max(settings.polish_resolution, ROUND_RESOLUTION)
    log: list[tuple[Any, float, float]] = []  # ((T_f, w), total violation, value)
    at: dict[float, list[tuple[float, float, float]]] = {}  # w -> (T_f, cv, value)
    found: dict[float, float | None] = {}  # w -> least feasible T_f
    records: list[GenerationRecord] = []

    def run_round(inners: dict[float, Inner]) -> None:
        start = len(log)
        pending = {w: next(g) for w, g in inners.items()}
        while pending:
            shapes = sorted(pending)
            batch = [(float(pending[w]), w) for w in shapes]
            results = evaluator(batch)
            for (t, w), (f, g) in zip(batch, results, strict=True):
                cv = float(np.sum(np.maximum(g, 0.0)))
                log.append(((t, w), cv, float(f)))
                at.setdefault(w, []).append((t, cv, float(f)))
                try:
                    pending[w] = inners[w].send(cv)
                except StopIteration as stop:
                    found[w] = stop.value
                    del pending[w]
        best = _best(at)
        new = log[start:]
        rec = GenerationRecord(
            len(records) + 1, len(log), best[1] if best else float("nan"),
            float(np.mean([cv <= 0.0 for _, cv, _ in new])) if new else 0.0,
            best[2] if best else float("nan"))
        records.append(rec)
        if progress is not None:
            progress(rec)

    run_round({w: boundary(t_min, 2.0 * t_min, COARSE_RESOLUTION, t_min, t_max)
               for w in coarse_shapes(w_lo, w_hi)})
    for _ in range(SHAPE_ROUNDS):
        best = _best(at)
        if best is None:
            break
        shapes = sorted(at)
        i = shapes.index(best[0])
        inners: dict[float, Inner] = {}
        for j in (i - 1, i + 1):
            if not 0 <= j < len(shapes) or abs(shapes[j] - shapes[i]) <= SHAPE_RESOLUTION:
                continue
            w = 0.5 * (shapes[i] + shapes[j])
            if w in at or not shapes[min(i, j)] < w < shapes[max(i, j)]:
                continue
            known = [found[s] for s in (shapes[i], shapes[j]) if found.get(s) is not None]
            lo, hi = min(known), max(known)
            pad = max(BRACKET_PAD * hi, 10.0 * fine)
            inners[w] = boundary(lo - pad, hi + pad, fine, t_min, t_max)
        if not inners:
            break
        run_round(inners)
    return _outcome(settings, evaluator, log, at, records)


def _best(at: dict[float, list[tuple[float, float, float]]]):
    """(w, T_f, value) of the best feasible evaluation so far (least value, then T_f,
    then w), None if none is feasible."""
    best = None
    for w, entries in at.items():
        for t, cv, f in entries:
            if cv <= 0.0 and (best is None or (f, t, w) < (best[2], best[1], best[0])):
                best = (w, t, f)
    return best


def _outcome(settings: GASettings, evaluator: Fitness, log, at, records) -> SearchResult:
    """The search's result: the best shape's best T_f, after the arrival polish."""
    best = _best(at)
    if best is None:
        worst = min(log, key=lambda e: (e[1], e[0][0]))[0]
        return SearchResult(
            worst[0], False, records, [(c, cv) for c, cv, _ in log], float("nan"), 0,
            [f for _, _, f in log], {c: f for c, _, f in log}[worst], float("nan"),
            settings.objective, tuple(worst[1:]))
    w, ga_best, ga_value = best
    steps = 0
    t_f = ga_best
    if settings.polish_resolution > 0:
        sub = list(at[w])
        seen = len(sub)

        def at_shape(durations):
            return evaluator([(float(d), w) for d in durations])

        polish = _refine if settings.objective == "arrival" else _bisect
        t_f, steps = polish(ga_best, sub, at_shape, settings)
        log.extend(((d, w), cv, f) for d, cv, f in sub[seen:])
    values = {c: f for c, _, f in log}
    assert math.isfinite(values[(t_f, w)])
    return SearchResult(
        t_f, True, records, [(c, cv) for c, cv, _ in log], ga_best, steps,
        [f for _, _, f in log], values[(t_f, w)], ga_value, settings.objective, (w,))
