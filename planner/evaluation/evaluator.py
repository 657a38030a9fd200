"""The evaluator of one search: it owns what a run of a search changes.

An :class:`Evaluator` is made per solve (or per Pareto search, per worker process) for an
immutable :class:`~planner.evaluation.problem.PlanningProblem`. It owns

- the backend object that simulates (:meth:`PlanningProblem.new_backend`, so its
  compiled kernels live as long as the search);
- the cache: each candidate (T_f in [s], or (T_f, *shape)) is simulated at most once per
  evaluator (:meth:`Evaluator.evaluate_many`);
- the rollout of the best feasible candidate seen so far, so that recording the chosen
  plan (:meth:`Evaluator.rollout` with ``record=True``) does not simulate it again;
- the counters: :attr:`Evaluator.simulations`, the candidates (and Pareto points) it
  simulated or had simulated, and :attr:`Evaluator.wall`, the seconds since it was made.

Evaluations for the search stop a run early once a limit violation is certain (see
:class:`planner.sim.types.EarlyStop`): such a run is infeasible whatever follows, its
limit constraints are measured over the whole reference motion, and its arrival
constraints, which can only be judged at the end, are reported as 0 (not judged, no
violation counted). Feasible runs are always simulated in full, so early stopping never
changes which T_f are feasible. An evaluator made with ``graded=False`` (the nested
search's, which reads only the verdicts) stops such a run at its first violating tick
instead: the same verdicts, fewer ticks, smaller violations.

A ``pool`` (:class:`planner.search.parallel.WorkerPool`, or anything with its
``evaluate(keys)`` method) simulates the batches of several new candidates elsewhere; the
evaluator keeps the cache and the counters, so no candidate is sent out twice and a
single one (the polish) is simulated here, as in a serial run.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace
from typing import Any, Protocol

import numpy as np

from planner.evaluation.constraints import Feasibility
from planner.evaluation.problem import Evaluation, PlanningProblem
from planner.reference.pose import PoseReference
from planner.sim.rollout import task_coordinates
from planner.sim.simulator import simulate, simulate_batch
from planner.sim.types import INTEGRATOR_ORDER, EarlyStop, Rollout


class Pool(Protocol):
    """Simulates batches of candidates elsewhere (worker processes)."""

    workers: int

    def evaluate(self, keys: list) -> list[tuple[Evaluation, Rollout | None]]:
        """Each key's evaluation, with its rollout when it may be the best feasible."""


class Evaluator:
    """Evaluations of one problem for one search (module docstring).

    Args:
        problem: the planning problem.
        pool: simulates batches of several new candidates (None: this process).
        graded: a run with a certain violation goes on to the end of its reference
            motion (True: the violation's size is measured, as the GA needs), or ends
            at the violation (False: only the verdict counts); see
            :class:`~planner.sim.types.EarlyStop`.
    """

    def __init__(self, problem: PlanningProblem, pool: Pool | None = None,
                 graded: bool = True):
        self.problem = problem
        self.backend = problem.new_backend()
        self.pool = pool
        self.stop = EarlyStop.from_robot(problem.robot, graded)
        self.simulations = 0
        self.started = time.perf_counter()
        self._cache: dict[Any, Evaluation] = {}
        self._best: tuple[Any, Rollout] | None = None
        self._best_key: tuple[float, ...] = (float("inf"), float("inf"))

    # ------------------------------------------------------------------ counters
    @property
    def wall(self) -> float:
        """Seconds since this evaluator was made."""
        return time.perf_counter() - self.started

    def count(self, n: int) -> None:
        """Count ``n`` simulations run elsewhere for this evaluator (worker processes, a
        dask cluster)."""
        self.simulations += int(n)

    # ------------------------------------------------------------------ the GA's view
    def __call__(self, candidates: Iterable[Any]) -> list[tuple[float, np.ndarray]]:
        """The GA's fitness: (objective value [s], constraint vector) per candidate."""
        return [(ev.value, ev.feasibility.g) for ev in self.evaluate_many(list(candidates))]

    def evaluate(self, candidate) -> Evaluation:
        """The evaluation of one candidate; each is simulated once."""
        return self.evaluate_many([candidate])[0]

    def evaluate_many(self, candidates: Sequence[Any]) -> list[Evaluation]:
        """Evaluations of several candidates, simulating the new ones together.

        New candidates run as one lockstep batch (:func:`~planner.sim.simulator.simulate_batch`),
        in the pool when there is one and more than one is new; a candidate's result
        depends only on that candidate, never on the rest of the batch.
        """
        problem = self.problem
        keys = [problem.key(c) for c in candidates]
        new = list(dict.fromkeys(k for k in keys if k not in self._cache))
        if len(new) > 1 and self.pool is not None:
            self.count(len(new))
            for ev, rollout in self.pool.evaluate(new):
                self.adopt(ev, rollout)
        elif new:
            judged: list[Evaluation | None] = [None] * len(new)

            def judge(b: int, rollout: Rollout) -> None:
                judged[b] = problem.judge(new[b], rollout)

            # each run judged in the thread that simulated it, beside the other runs
            # (not with a scene: the clearance check's collision data is not shared)
            rollouts = self.simulate([problem.reference(*problem.split(k)) for k in new],
                                     then=judge if problem.collision is None else None)
            for key, ro, ev in zip(new, rollouts, judged, strict=True):
                self.adopt(ev if ev is not None else problem.judge(key, ro), ro)
        return [self._cache[k] for k in keys]

    def simulate(self, references: Sequence[PoseReference], problem: PlanningProblem | None = None,
                 record: bool = False, then: Callable[[int, Rollout], None] | None = None
                 ) -> list[Rollout]:
        """Simulate ``references`` on ``problem`` (default: this evaluator's; another one
        with other gains, for the Pareto search) in one lockstep batch with the early stop
        (counted in :attr:`simulations`); ``then(b, rollout)`` is called per run as soon
        as it is simulated, in the thread that ran it (:meth:`.Backend.run`)."""
        problem = problem or self.problem
        self.simulations += len(references)
        return simulate_batch(problem.controller, list(references), problem.q0,
                              problem.settings, stop=self.stop, backend=self.backend,
                              record=record, then=then)

    def adopt(self, evaluation: Evaluation, rollout: Rollout | None = None) -> bool:
        """Record an evaluation (for example one made in another process).

        Args:
            evaluation: the verdict for its candidate.
            rollout: its rollout, kept if it is the best feasible one so far.

        Returns:
            True when ``rollout`` was kept.
        """
        self._cache.setdefault(evaluation.key, evaluation)
        if rollout is None or not evaluation.feasible:
            return False
        key = (evaluation.value, evaluation.duration, *evaluation.shape)
        if self._best is None or key < self._best_key:
            self._best = (evaluation.key, rollout)
            self._best_key = key
            return True
        return False

    def has_evaluated(self, candidate) -> bool:
        """True when ``candidate`` is in the cache."""
        return self.problem.key(candidate) in self._cache

    def evaluations(self) -> list[Evaluation]:
        """Every evaluation in the cache, in the order simulated."""
        return list(self._cache.values())

    @property
    def evaluated(self) -> int:
        """Distinct candidates in the cache."""
        return len(self._cache)

    @property
    def best_rollout(self) -> Rollout | None:
        """Rollout of the best feasible evaluation so far (None before any)."""
        return None if self._best is None else self._best[1]

    def is_best(self, candidate) -> bool:
        """True when ``candidate`` is the best feasible one seen so far."""
        return self._best is not None and self._best[0] == self.problem.key(candidate)

    # ------------------------------------------------------------------ full runs
    def rollout(self, candidate, record: bool = False) -> Rollout:
        """The closed loop for ``candidate``, in full (no early stop, not counted).

        The best feasible candidate evaluated so far is not simulated again: its stored
        rollout is returned, with the task coordinates added when ``record`` is set.
        """
        key = self.problem.key(candidate)
        if self._best is not None and self._best[0] == key:
            return self._with_record(self._best[1], key) if record else self._best[1]
        return self.problem.rollout(key, record=record, backend=self.backend)

    def _with_record(self, rollout: Rollout, key) -> Rollout:
        """The rollout with z (from its joint positions) and z_d (from its reference)."""
        if rollout.z is not None:
            return rollout
        p = self.problem
        if self.backend.name == "compiled":  # a rerun measures z in C++: faster than FK here
            return p.rollout(key, record=True, backend=self.backend)
        n = rollout.n_samples
        _, _, z_d = p.reference(*p.split(key)).sample(p.settings.dt, n)
        qs = np.array([p.robot.q_from_dofs(q) for q in rollout.q])
        z = task_coordinates(p.robot, p.task, qs)
        return replace(rollout, z=z, z_d=z_d)

    def fine_rollout(self, duration: float, shape: tuple[float, ...] = (),
                     problem: PlanningProblem | None = None) -> Rollout:
        """The run of T_f = ``duration`` [s] (and ``shape``) with the plant step halved,
        in full, not counted: what :meth:`margin_error` compares with. Safe beside
        another simulation of this evaluator on the compiled backend (its kernels are
        per step size)."""
        problem = problem or self.problem
        s = problem.settings
        fine = replace(s, substeps=2 * s.substeps)
        return simulate(problem.controller, problem.reference(duration, shape), problem.q0,
                        fine, backend=self.backend)

    def margin_error(self, rollout: Rollout, feasibility: Feasibility,
                     shape: tuple[float, ...] = (), problem: PlanningProblem | None = None,
                     fine: Rollout | None = None) -> float:
        """How far the integration may be off in the margins of ``rollout``: the largest
        change of a constraint (as a fraction of its limit) when the plant step is halved,
        scaled by Richardson's factor 2^p / (2^p - 1) for an integrator of order p (RK4:
        4, Euler: 1). NaN for a diverged run. One full simulation (not counted).

        Args:
            rollout: the recorded rollout of the chosen T_f.
            feasibility: its constraint checks.
            shape: the timing law's shape parameters of the rollout (empty for ``poly``).
            problem: the problem it was simulated for (default: this evaluator's).
            fine: :meth:`fine_rollout` of the same run, if it was simulated already.
        """
        if feasibility.diverged or not feasibility.margins:
            return float("nan")
        problem = problem or self.problem
        s = problem.settings
        ro = fine if fine is not None else self.fine_rollout(rollout.duration, shape, problem)
        g = problem.check(ro, full=True).g
        if ro.diverged or len(g) != len(feasibility.g):
            return float("nan")
        p = INTEGRATOR_ORDER[s.integrator]
        return float(np.max(np.abs(g - feasibility.g))) * 2**p / (2**p - 1)
