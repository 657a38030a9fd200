"""Where the sample runs of a robust search are simulated: this process, worker processes
(:class:`~planner.search.parallel.WorkerPool`) or a dask cluster (docs/robustness.md).

A runner maps [(T_f, sample index), ...] to their evaluations, in order
(:data:`planner.search.robust.BatchRunner`). A run's numbers depend only on its T_f and
its plant, never on the batch or the process that simulated it, so every runner gives
the robust search the same evaluations, and the search the same T_f, bit for bit.

The pairs of one call are split by expected cost (T_f + settle time) into one batch per
worker process, or per thread of the dask cluster, each on the backend chosen once for
all the samples (:func:`~planner.search.robust.sample_backend`; a backend pickles as
its kind). The plants travel with
their pairs (a :class:`~planner.sim.plant.Plant` pickles with its Pinocchio model, whose
numbers survive the round trip exactly); the planning problem is the worker's own: the
forked worker's plan, or the plan a dask worker rebuilt once from its specification.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from planner.evaluation.problem import Evaluation
from planner.evaluation.uncertainty import Sample
from planner.search import parallel
from planner.search.robust import BatchRunner, plant_runner, sample_backend, sample_runner

Pairs = Sequence[tuple[float, int]]


def _run_pairs(problem, plants: dict[int, Any], shape, pairs: Pairs,
               backend) -> list[Evaluation]:
    """``pairs`` simulated here on ``problem`` as one batch on ``backend`` (the kind the
    parent chose for all the samples), the plants by index."""
    return plant_runner(problem, plants.__getitem__, shape, backend)(list(pairs))


def _pool_job(state, payload) -> list[Evaluation]:
    """Worker-process side: the pairs on the worker's plan (its
    :class:`~planner.search.parallel.WorkerState`)."""
    plants, shape, pairs, backend = payload
    return _run_pairs(state.plan.problem, plants, shape, pairs, backend)


MAX_PLANS = 16  # plans kept per dask worker (one per specification and thread)


def _dask_job(payload) -> list[Evaluation]:
    """dask-worker side: the plan rebuilt once per dask worker thread from its
    specification (kept on the worker object; a plan's controller holds Pinocchio data
    that two threads must not share), then the pairs."""
    import threading

    key, spec, rebuild, plants, shape, pairs, backend = payload
    key = (key, threading.get_ident())
    try:
        from distributed import get_worker

        cache = get_worker().__dict__.setdefault("planner_robust_plans", {})
    except (ImportError, ValueError):  # not on a dask worker: nothing to keep
        cache = {}
    plan = cache.get(key)
    if plan is None:
        if len(cache) >= MAX_PLANS:
            cache.clear()
        plan = cache[key] = rebuild(spec)
    return _run_pairs(plan.problem, plants, shape, pairs, backend)


def _split(pairs: list[tuple[float, int]], n: int, settle: float) -> list[list[int]]:
    return parallel.partition([float(t) + settle for t, _ in pairs], n)


class DistributedRunner:
    """A :data:`~planner.search.robust.BatchRunner` over worker processes or a dask
    cluster (use as a context manager, or close()).

    Args:
        plan: the resolved plan (on a cluster, ``plan.spec`` must rebuild it).
        samples: the samples whose plants the pairs index.
        shape: the timing law's shape parameters.
        workers: worker processes (None or 1: this process, unless ``scheduler``).
        scheduler: dask scheduler address or ``distributed.Client``; wins over workers.
            It is reached at once (a bad address fails before any work); the worker
            processes start at the first batch.

    Attributes:
        where: ``this process``, ``N processes`` or ``dask cluster``.
        backend, backend_note: the backend every sample runs on, and why it is not the
            compiled one (:func:`~planner.search.robust.sample_backend`).
        calls: batches sent out.
    """

    def __init__(self, plan, samples: Sequence[Sample], shape=(), workers: int | None = None,
                 scheduler: Any = None):
        self.plan, self.samples = plan, samples
        self.settle = plan.problem.settings.settle
        # one backend kind for every run, wherever it runs (a backend pickles as its kind)
        self._backend, self.backend_note = sample_backend(plan.problem, samples)
        self.backend = self._backend.name
        self.shape = shape
        self._pool = None
        self._mapper: Callable | None = None
        self._owns_client = False
        self._workers = 1
        self.where = "this process"
        self.calls = 0
        if scheduler is not None:
            self._mapper = parallel.dask_mapper(scheduler)
            self._owns_client = isinstance(scheduler, str)
            self._key = repr(sorted((k, repr(v)) for k, v in plan.spec.items()))
            self._spec = dict(plan.spec)
            self.where = "dask cluster"
        elif workers is not None and parallel.check_workers(workers) > 1 and (
            parallel.can_fork_workers()
        ):
            self._workers = int(workers)  # the pool starts at the first batch
            self.where = f"{self._workers} processes"

    @property
    def shape(self) -> tuple[float, ...]:
        """The timing law's shape parameters of every run (settable: the nominal plan's,
        once it is known)."""
        return self._shape

    @shape.setter
    def shape(self, value) -> None:
        self._shape = tuple(float(x) for x in value)
        self._local: BatchRunner = sample_runner(self.plan.problem, self.samples, self._shape,
                                                 self._backend)

    def _threads(self) -> int:
        """Threads of the dask cluster (at least 1)."""
        try:
            return max(1, sum(self._mapper.client.nthreads().values()))  # type: ignore[union-attr]
        except Exception:  # noqa: BLE001 - a cluster without the call: one batch
            return 1

    def __call__(self, pairs: Pairs) -> list[Evaluation]:
        pairs = [(float(t), int(i)) for t, i in pairs]
        if self._mapper is None and (self._workers < 2 or len(pairs) < 2):
            return self._local(pairs)
        if self._mapper is None and self._pool is None:
            self._pool = parallel.WorkerPool(self.plan, self._workers)
        n = self._threads() if self._mapper is not None else self._pool.workers
        groups = _split(pairs, n, self.settle)
        chunks = []
        for g in groups:
            mine = [pairs[k] for k in g]
            plants = {i: self.samples[i].plant for _, i in mine}
            chunks.append((plants, self.shape, mine, self._backend))
        self.calls += 1
        if self._mapper is not None:
            rebuild = self.plan.rebuild
            jobs = [(self._key, self._spec, rebuild, *c) for c in chunks]
            results = list(self._mapper(_dask_job, jobs))
        else:
            results = self._pool.map(_pool_job, chunks)
        out: list[Evaluation | None] = [None] * len(pairs)
        for g, evs in zip(groups, results, strict=True):
            for k, ev in zip(g, evs, strict=True):
                out[k] = ev
        return out  # type: ignore[return-value]

    def close(self) -> None:
        """Stop the worker processes, or let go of the dask client this runner opened."""
        parallel.close_workers(self)

    def __enter__(self) -> DistributedRunner:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is not None and self._pool is not None:
            self._pool.terminate()
            self._pool = None
        self.close()
