"""Evaluating the GA population in parallel, and running suites on a dask cluster.

:class:`ProcessEvaluator` is an :data:`~planner.optimizer.Evaluator` backed by a pool
of worker processes. Forked workers (Linux) inherit the parent's plan, so a plan built
by hand from a ``pinocchio.Model`` runs in parallel too; spawned workers (elsewhere)
rebuild it from its specification (:func:`planner.config.build` on ``plan.spec``). Each
then simulates its share of every generation in lockstep
(:meth:`~planner.problem.PlanningProblem.evaluate_many`). A generation is split by
expected cost (T_f + settle time) so that the workers finish together.

The result is bit for bit the one of a serial run with the same seed:

- a motion time's verdict depends only on that motion time, never on which process
  simulated it or which other motion times shared its batch (a test checks this);
- the parent keeps the cache, so no motion time is sent out twice, and it decides,
  as the serial evaluator does, whether a call is a batch (several new motion times:
  lockstep in the workers) or a single one (the polish: simulated in the parent);
- the GA itself, with its random numbers, runs only in the parent.

Workers are forked on Linux (they inherit the imported modules, so they start in a
few milliseconds); elsewhere they are spawned.

:func:`dask_mapper` turns a ``dask.distributed`` scheduler address into the ``mapper``
that :func:`planner.suite.run_suite` takes, so a suite runs on a cluster with rows
identical to a local run (every job is seeded and independent).
"""

from __future__ import annotations

import multiprocessing as mp
import signal
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from .exceptions import ConfigError, option

_PLAN = None  # the worker's own plan, built by _init_worker


def check_workers(workers: int) -> int:
    """``workers`` as a positive int.

    Raises:
        ConfigError: not a positive integer.
    """
    integral = isinstance(workers, (int, np.integer)) or (
        isinstance(workers, float) and workers.is_integer()
    )
    if isinstance(workers, bool) or not integral or workers < 1:
        raise ConfigError(f"{option('workers')} {workers!r}: give a positive number of processes")
    return int(workers)


def partition(costs: Sequence[float], n: int) -> list[list[int]]:
    """Split item indices into at most ``n`` groups of nearly equal total cost.

    Longest-processing-time rule: items by decreasing cost (ties by index) go to the
    currently cheapest group (ties to the lowest group). Deterministic; empty groups
    are dropped; each group lists its indices in increasing order.
    """
    order = sorted(range(len(costs)), key=lambda i: (-costs[i], i))
    groups: list[list[int]] = [[] for _ in range(max(1, n))]
    load = [0.0] * len(groups)
    for i in order:
        g = min(range(len(groups)), key=lambda j: (load[j], j))
        groups[g].append(i)
        load[g] += costs[i]
    return [sorted(g) for g in groups if g]


def _init_worker(spec: dict[str, Any] | None, q0: np.ndarray, goal: np.ndarray) -> None:
    """Worker start: forked workers already hold the parent's plan (``_PLAN``, set before
    the fork); spawned ones rebuild it from its specification."""
    global _PLAN
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's; it ends the pool
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the pool's terminate() must kill
    if spec is not None:
        from . import config

        _PLAN = config.build(spec)
    problem = _PLAN.problem
    if not (np.array_equal(problem.q0, q0) and np.array_equal(problem.goal.homogeneous, goal)):
        raise RuntimeError("a worker rebuilt a different problem from the plan specification")


def _evaluate_chunk(durations: list[float]):
    """Worker side: evaluate in lockstep; return each evaluation, plus the rollout of
    the chunk's motion time that became this worker's shortest feasible one."""
    problem = _PLAN.problem
    evaluations = problem.evaluate_many(durations, lockstep=True)
    out = []
    for ev in evaluations:
        rollout = problem.best_rollout if problem.is_best(ev.duration) else None
        out.append((ev, rollout))
    return out


class ProcessEvaluator:
    """GA evaluator over ``workers`` processes (use as a context manager, or close()).

    Args:
        plan: the resolved plan (where workers are spawned, ``plan.spec`` must rebuild it).
        workers: number of worker processes (>= 1).
    """

    def __init__(self, plan, workers: int):
        self.plan = plan
        self.workers = check_workers(workers)
        method = "fork" if sys.platform.startswith("linux") else "spawn"
        ctx = mp.get_context(method)
        problem = plan.problem
        global _PLAN
        _PLAN = plan  # inherited by forked workers, so a plan built by hand runs too
        self._pool = ctx.Pool(
            self.workers,
            initializer=_init_worker,
            initargs=(
                None if method == "fork" else dict(plan.spec),
                problem.q0,
                problem.goal.homogeneous,
            ),
        )

    def __call__(self, durations: Iterable[float]) -> list[tuple[float, np.ndarray]]:
        problem = self.plan.problem
        keys = [float(d) for d in durations]
        new = list(dict.fromkeys(k for k in keys if not problem.has_evaluated(k)))
        if len(new) == 1:
            problem.evaluate_many(new)
        elif new:
            settle = problem.settings.settle
            groups = partition([k + settle for k in new], self.workers)
            chunks = [[new[i] for i in g] for g in groups]
            for result in self._pool.map(_evaluate_chunk, chunks, chunksize=1):
                for ev, rollout in result:
                    problem.adopt(ev, rollout)
        evaluations = problem.evaluate_many(keys)
        return [(k, ev.feasibility.g) for k, ev in zip(keys, evaluations, strict=True)]

    def close(self) -> None:
        """Stop the worker processes."""
        global _PLAN
        self._pool.terminate()
        self._pool.join()
        _PLAN = None

    def __enter__(self) -> ProcessEvaluator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def can_fork_workers() -> bool:
    """False inside a daemonic process (a pool worker), which may not have children."""
    return not mp.current_process().daemon


CONNECT_TIMEOUT = "10s"  # how long dask_mapper waits for the scheduler
Mapper = Callable[[Callable[[Any], Any], Iterable[Any]], Iterable[Any]]


def dask_mapper(address: str | Any) -> Mapper:
    """A ``mapper(fn, items)`` that runs ``fn`` on a dask.distributed cluster.

    Args:
        address: scheduler address such as ``tcp://10.0.0.5:8786``, or a
            ``distributed.Client`` already connected.

    Returns:
        A function returning the results in the order of ``items``.

    Raises:
        ConfigError: the scheduler cannot be reached.
    """
    from distributed import Client

    if isinstance(address, Client):
        client = address
    else:
        try:
            client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(
                f"{option('scheduler')} {address}: cannot reach the dask scheduler ({exc}); start "
                "one with 'dask scheduler' and give its tcp://HOST:PORT address"
            ) from None

    def mapper(fn: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        items = list(items)
        futures = client.map(fn, items, pure=False)
        return client.gather(futures)

    mapper.client = client  # type: ignore[attr-defined]
    return mapper
