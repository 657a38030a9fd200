"""Evaluating the GA population in parallel, and running suites on a dask cluster.

:class:`WorkerPool` is the ``pool`` of an :class:`~planner.evaluation.evaluator.Evaluator`:
worker processes, each with a pipe to the parent (no ``multiprocessing.Pool``: nothing restarts
a worker, and the workers ignore SIGINT and SIGTERM, which the parent handles for the
whole process group; see ``docs/errors.md``). Forked workers (Linux) receive the
parent's plan in their Process arguments (inherited, not pickled), so a plan built by
hand from a ``pinocchio.Model`` runs in parallel too; spawned workers (elsewhere) rebuild
it from (``plan.rebuild``, ``plan.spec``). The plan and the worker's own evaluator live
in the worker loop (:class:`WorkerState`), not in module globals. Each worker simulates
its share of every generation in lockstep
(:meth:`~planner.evaluation.evaluator.Evaluator.evaluate_many`). A
generation is split by expected cost (T_f + settle time) so that the workers finish
together.

The result is bit for bit the one of a serial run with the same seed:

- a motion time's verdict depends only on that motion time, never on which process
  simulated it or which other motion times shared its batch (a test checks this);
- the parent's evaluator keeps the cache, so no motion time is sent out twice, and it
  decides, as in a serial run, whether a call is a batch (several new motion times:
  lockstep in the workers) or a single one (the polish: simulated in the parent);
- the GA itself, with its random numbers, runs only in the parent.

Workers are forked on Linux (they inherit the imported modules, so they start in a
few milliseconds); elsewhere they are spawned.

:func:`dask_mapper` turns a ``dask.distributed`` scheduler address into the ``mapper``
that :func:`planner.suite.run_suite` takes, so a suite runs on a cluster with rows
identical to a local run (every job is seeded and independent).
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from planner.core import signals
from planner.core.exceptions import ConfigError, option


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


class WorkerState:
    """What one worker process holds for the searches of its pool: the plan (inherited
    from the parent through the fork's Process arguments, or rebuilt from its
    specification), its own :class:`~planner.evaluation.evaluator.Evaluator` (made at
    the first GA chunk) and the caches of other jobs (for example the Pareto point
    simulators, :attr:`caches`). It lives in the worker loop only."""

    def __init__(self, plan, graded: bool = True):
        self.plan = plan
        self.graded = graded
        self.caches: dict[Any, Any] = {}
        self._evaluator = None

    @property
    def evaluator(self):
        """This worker's evaluator of the plan's problem."""
        if self._evaluator is None:
            from planner.evaluation.evaluator import Evaluator

            self._evaluator = Evaluator(self.plan.problem, graded=self.graded)
        return self._evaluator


def _worker_plan(source, q0: np.ndarray, goal: np.ndarray):
    """Worker start: the parent's plan (forked workers receive the plan itself) or the
    plan rebuilt from (builder, specification) (spawned workers)."""
    if isinstance(source, tuple):
        rebuild, spec = source
        plan = rebuild(spec)
    else:
        plan = source
    problem = plan.problem
    if not (np.array_equal(problem.q0, q0) and np.array_equal(problem.goal.homogeneous, goal)):
        raise RuntimeError("a worker rebuilt a different problem from the plan specification")
    return plan


def _evaluate_chunk(state: WorkerState, durations: list):
    """Worker side: evaluate in lockstep; return each evaluation, plus the rollout of
    the chunk's candidate that became this worker's best feasible one."""
    evaluator = state.evaluator
    out = []
    for ev in evaluator.evaluate_many(durations):
        rollout = evaluator.best_rollout if evaluator.is_best(ev.key) else None
        out.append((ev, rollout))
    return out


def _worker_main(conn, source, q0, goal, parent: int, graded: bool = True) -> None:
    """A worker process: run the (function, chunk) tasks the parent sends, as
    ``function(state, chunk)`` on this worker's :class:`WorkerState`, until it sends
    None or its end of the pipe closes.

    SIGINT and SIGTERM are ignored (they were blocked from the fork on, so none slipped
    through): the parent receives them too, unwinds and stops the workers. The kernel
    kills the worker if the parent dies without doing so (SIGKILL).
    """
    import os

    signals.ignore_in_child()
    signals.die_with_parent()
    if os.getppid() != parent:  # the parent died before the line above
        return
    try:
        state = WorkerState(_worker_plan(source, q0, goal), graded)
    except Exception as exc:  # noqa: BLE001 - reported by the parent
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    del source
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        fn, chunk = task
        try:
            conn.send(("ok", fn(state, chunk)))
        except Exception as exc:  # noqa: BLE001 - reported by the parent
            conn.send(("error", f"{type(exc).__name__}: {exc}"))


class WorkerPool:
    """Worker processes simulating batches for an
    :class:`~planner.evaluation.evaluator.Evaluator` (its ``pool``) or running other
    jobs (:meth:`map`); use as a context manager, or close().

    Each worker is a process of its own with a pipe to the parent; a generation's
    chunks go out one per worker and come back in order. Nothing restarts a worker: a
    worker that dies is an error, never a silent replacement (multiprocessing.Pool
    re-forked workers from a helper thread, and after ``kill -TERM -PGID`` those could
    hang on a lock the fork had copied; #15).

    Args:
        plan: the resolved plan (where workers are spawned, ``plan.spec`` must rebuild it).
        workers: number of worker processes (>= 1).
        graded: the early stop of the workers' evaluators (as the parent's
            :class:`~planner.evaluation.evaluator.Evaluator`).
    """

    def __init__(self, plan, workers: int, graded: bool = True):
        import os

        self.plan = plan
        self.workers = check_workers(workers)
        import multiprocessing as mp  # here: a plan without workers does not load it

        method = "fork" if sys.platform.startswith("linux") else "spawn"
        ctx = mp.get_context(method)
        problem = plan.problem
        self.settle = problem.settings.settle
        self._split = problem.split
        # forked workers inherit the Process arguments unpickled, so a plan built by hand
        # runs too; spawned ones rebuild it from its specification
        source = plan if method == "fork" else (plan.rebuild, dict(plan.spec))
        self._procs: list = []
        self._conns: list = []
        try:
            for _ in range(self.workers):
                with signals.deferred():  # the child starts with both signals blocked
                    mine, theirs = ctx.Pipe(duplex=True)
                    proc = ctx.Process(
                        target=_worker_main,
                        args=(theirs, source, problem.q0, problem.goal.homogeneous,
                              os.getpid(), graded),
                        daemon=True,
                    )
                    proc.start()
                    self._procs.append(proc)
                    self._conns.append(mine)
                    theirs.close()
        except BaseException:
            self.terminate()
            raise

    def evaluate(self, keys: list) -> list:
        """(evaluation, rollout or None) of each candidate key, simulated in the workers
        in lockstep chunks of nearly equal expected cost (T_f + settle time)."""
        groups = partition([self._split(k)[0] + self.settle for k in keys], self.workers)
        out: list = [None] * len(keys)
        for g, result in zip(groups, self._map([[keys[i] for i in g] for g in groups]),
                             strict=True):
            for i, item in zip(g, result, strict=True):
                out[i] = item
        return out

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        """``fn(state, item)`` on each item in the workers, results in order (``fn`` is a
        top-level function; ``state`` is the worker's :class:`WorkerState`)."""
        items = list(items)
        out: list[Any] = []
        for start in range(0, len(items), self.workers):
            out += self._map(items[start : start + self.workers], fn)
        return out

    def _map(self, chunks: list, fn: Callable[[Any], Any] | None = None) -> list:
        """Send chunk i to worker i (``fn(chunk)`` there, :func:`_evaluate_chunk` by
        default); return the results in chunk order.

        Raises:
            RuntimeError: a worker failed or died.
        """
        from multiprocessing.connection import wait

        for conn, chunk in zip(self._conns, chunks, strict=False):
            conn.send((fn or _evaluate_chunk, chunk))
        results: list = [None] * len(chunks)
        pending = dict(zip(self._conns, range(len(chunks)), strict=False))
        while pending:
            sentinels = {self._procs[i].sentinel: i for i in pending.values()}
            ready = wait([*pending, *sentinels])
            for conn in [r for r in ready if r in pending]:
                i = pending.pop(conn)
                try:
                    status, payload = conn.recv()
                except (EOFError, OSError):
                    raise self._died(i) from None
                if status != "ok":
                    raise RuntimeError(f"worker process {self._procs[i].pid} failed: {payload}")
                results[i] = payload
            for sentinel, i in sentinels.items():
                if sentinel in ready and self._conns[i] in pending and not self._conns[i].poll():
                    raise self._died(i)
        return results

    def _died(self, i: int) -> RuntimeError:
        proc = self._procs[i]
        proc.join(1.0)
        code = proc.exitcode
        how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit {code}"
        return RuntimeError(
            f"worker process {proc.pid} ended unexpectedly ({how}; out of memory?)"
        )

    def close(self) -> None:
        """Stop the worker processes: ask them to end, then kill any that does not at
        once. Signals wait until this is done, so that no worker is left behind."""
        with signals.deferred():
            for conn in self._conns:
                with contextlib.suppress(OSError, ValueError):
                    conn.send(None)
            for proc in self._procs:
                proc.join(1.0)
            self._stop()

    def terminate(self) -> None:
        """Kill the worker processes now (SIGKILL: they ignore SIGINT and SIGTERM)."""
        with signals.deferred():
            self._stop()

    def _stop(self) -> None:
        for proc in self._procs:
            if proc.exitcode is None:
                with contextlib.suppress(OSError, ValueError, AttributeError):
                    proc.kill()
        for proc in self._procs:
            with contextlib.suppress(OSError, ValueError, AssertionError):
                proc.join(5.0)
        for conn in self._conns:
            with contextlib.suppress(OSError):
                conn.close()
        self._procs, self._conns = [], []

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is None:
            self.close()
        else:
            self.terminate()


def can_fork_workers() -> bool:
    """False inside a daemonic process (a pool worker), which may not have children."""
    import multiprocessing as mp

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
        MissingExtra: dask is not installed.
    """
    from planner.core.extras import require

    require("scheduler")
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


def close_workers(owner) -> None:
    """Stop ``owner``'s worker pool (``_pool``) and let go of the dask client behind its
    mapper (``_mapper``) if it opened it (``_owns_client``)."""
    if owner._pool is not None:
        owner._pool.close()
        owner._pool = None
    if owner._mapper is not None and owner._owns_client:
        owner._mapper.client.close()
    owner._mapper = None
