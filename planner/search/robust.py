"""The robust minimum time: the least T_f at or above the nominal one for which every
sample of an uncertainty holds every limit and arrives (docs/robustness.md).

Each sample's feasibility is taken to be monotone in T_f (as the nominal polish takes it):
once a slower reference is feasible for a sample, every slower one is. The search is an
active-set bisection:

1. all samples are simulated at the nominal T_f as one lockstep batch; if every one is
   feasible, that is the robust T_f;
2. otherwise the violating samples form the active set; T_f is stepped up (2 %, 4 %,
   8 % ... of the nominal) until the active set is feasible, then bisected down to the
   resolution on the active set alone;
3. every other sample is simulated at the bracket's upper end; a new violator joins the
   active set and the search goes on from there (2.), else that T_f is the robust one.

The bracket's lower end is always infeasible for some sample, so the result is the least
robust-feasible T_f within the resolution, and never below the nominal T_f. The samples
run on the plan's backend (:func:`planner.sim.backends.plant_backend`: the compiled kernel's
threads when the plan uses them, else, or for a plant it cannot run, the Python lockstep
loop, with the reason). A run's numbers depend only on its T_f and its sample, so the
result is the same, bit for bit, whatever batches or processes ran it on one backend, and
the same within float noise on the other.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from planner.core.exceptions import NoFeasiblePlan
from planner.evaluation.problem import Evaluation, PlanningProblem
from planner.evaluation.uncertainty import Sample
from planner.sim.backends import Backend, plant_backend
from planner.sim.simulator import simulate_batch
from planner.sim.types import EarlyStop, Rollout

BatchRunner = Callable[[Sequence[tuple[float, int]]], list[Evaluation]]


@dataclass
class Worst:
    """The worst sample of one constraint at the robust T_f."""

    joint: str
    quantity: str
    sample: int
    label: str
    margin: float
    peak: float
    limit: float
    time: float
    nominal_margin: float = float("nan")

    def to_dict(self) -> dict:
        return {"joint": self.joint, "quantity": self.quantity, "sample": self.sample,
                "label": self.label, "margin": self.margin, "peak": self.peak,
                "limit": self.limit, "time": self.time, "nominal_margin": self.nominal_margin}


@dataclass
class RobustOutcome:
    """What the robust search found.

    Attributes:
        t_f: the robust T_f [s].
        nominal_t_f: the nominal T_f it started from [s].
        evaluations: each sample's evaluation at ``t_f``.
        worst_arrival: the latest arrival over the samples [s] (None: one did not arrive).
        simulations: sample runs simulated.
        steps: T_f values tried.
        wall: seconds.
        trail: (T_f, samples simulated, all of them feasible) per step.
        backend: the backend the samples ran on (the runner's ``backend`` attribute,
            ``"unknown"`` for a runner without one).
        backend_note: why that is not the compiled one (None when it is).
    """

    t_f: float
    nominal_t_f: float
    evaluations: list[Evaluation]
    worst_arrival: float | None
    simulations: int
    steps: int
    wall: float
    trail: list[tuple[float, int, bool]] = field(default_factory=list)
    backend: str = "python"
    backend_note: str | None = None


def sample_backend(problem: PlanningProblem, samples: Sequence[Sample]
                   ) -> tuple[Backend, str | None]:
    """The backend the samples run on, and why it is not the compiled one (None when it
    is): the plan's, unless the kernel cannot run these plants."""
    return plant_backend(problem.backend, problem.controller, [s.plant for s in samples])


def sample_runner(problem: PlanningProblem, samples: Sequence[Sample], shape=(),
                  backend: Backend | None = None, stop: bool = True) -> BatchRunner:
    """A function [(T_f, sample index), ...] -> their evaluations, simulated in this
    process as one batch (early stop on), on ``backend`` (default :func:`sample_backend`);
    its ``backend`` and ``backend_note`` attributes say which and why."""
    note = None
    if backend is None:
        backend, note = sample_backend(problem, samples)
    rule = EarlyStop.from_robot(problem.robot) if stop else None

    def run(pairs: Sequence[tuple[float, int]]) -> list[Evaluation]:
        refs = [problem.reference(float(t), shape) for t, _ in pairs]
        plants = [samples[i].plant for _, i in pairs]
        ros = simulate_batch(problem.controller, refs, problem.q0, problem.settings,
                             backend=backend, stop=rule, plants=plants)
        return [problem.judge((t, *shape) if shape else t, ro)
                for (t, _), ro in zip(pairs, ros, strict=True)]

    run.backend, run.backend_note = backend.name, note
    return run


def simulate_sample_rollouts(problem, samples, t_f, which, shape=(), backend=None, stop=None,
                             record: bool = False) -> list[Rollout]:
    """The rollouts of samples ``which`` at ``t_f`` (one batch, by default on
    :func:`sample_backend`)."""
    ref = problem.reference(float(t_f), shape)
    backend = backend or sample_backend(problem, [samples[i] for i in which])[0]
    return simulate_batch(problem.controller, [ref] * len(which), problem.q0, problem.settings,
                          backend=backend, stop=stop, record=record,
                          plants=[samples[i].plant for i in which])


GROWTH = (1, 3, 7, 15, 31, 63)  # the upward bracket: lo + these x 2 % of the nominal T_f
SECTIONS = 4  # each narrowing round splits the bracket in this many parts (one batch)


def robust_search(problem: PlanningProblem, samples: Sequence[Sample], nominal_t_f: float,
                  resolution: float, t_max: float, runner: BatchRunner | None = None,
                  shape=()) -> RobustOutcome:
    """The robust T_f (module docstring).

    Args:
        problem: the planning problem (its controller keeps the nominal model).
        samples: the samples (their plants).
        nominal_t_f: the nominal plan's T_f [s], where the search starts.
        resolution: the bracket width the search stops at [s].
        t_max: the largest T_f tried [s].
        runner: evaluates (T_f, sample) pairs (default: :func:`sample_runner`, this
            process); the result does not depend on how it batches or distributes them.
        shape: the timing law's shape parameters (kept at the nominal plan's).

    Raises:
        NoFeasiblePlan: some sample is infeasible up to ``t_max``.
    """
    start = time.perf_counter()
    runner = runner or sample_runner(problem, samples, shape)
    S = len(samples)
    cache: dict[tuple[float, int], Evaluation] = {}
    trail: list[tuple[float, int, bool]] = []
    sims = [0]

    def infeasible(points: Sequence[float], which: Sequence[int]) -> list[list[int]]:
        """Per T_f of ``points``, the samples of ``which`` infeasible there (the new
        pairs simulated as one batch)."""
        new = [(t, i) for t in points for i in which if (t, i) not in cache]
        if new:
            for pair, ev in zip(new, runner(new), strict=True):
                cache[pair] = ev
            sims[0] += len(new)
        out = []
        for t in points:
            bad = [i for i in which if not cache[(t, i)].feasible]
            trail.append((t, sum(1 for p in new if p[0] == t), not bad))
            out.append(bad)
        return out

    def worst_of(t: float, bad: Sequence[int]) -> int:
        return max(bad, key=lambda i: (float(np.max(cache[(t, i)].feasibility.g)), -i))

    everyone = list(range(S))
    lo = hi = float(nominal_t_f)
    bad = infeasible([hi], everyone)[0]
    active: list[int] = []
    unit = 0.02 * nominal_t_f
    resolution = max(float(resolution), 1e-9)
    while bad:
        active = sorted(set(active) | {worst_of(hi, bad)})
        lo = hi  # infeasible for some sample
        grid = sorted({min(lo + g * unit, t_max) for g in GROWTH})
        verdicts = infeasible(grid, active)
        ok = [t for t, b in zip(grid, verdicts, strict=True) if not b]
        if not ok:
            t = grid[-1]
            i = verdicts[-1][0]
            raise NoFeasiblePlan(nominal_t_f, t_max, t, _violation(cache[(t, i)], samples[i]),
                                 None, "the robust T_f is above --t-max for this uncertainty; "
                                 "raise --t-max or state a smaller one")
        hi = ok[0]
        lo = max([lo] + [t for t, b in zip(grid, verdicts, strict=True) if b and t < hi])
        while hi - lo > resolution:  # narrow on the active set
            pts = [lo + (hi - lo) * k / SECTIONS for k in range(1, SECTIONS)]
            verdicts = infeasible(pts, active)
            first = next((t for t, b in zip(pts, verdicts, strict=True) if not b), hi)
            lo = max([lo] + [t for t, b in zip(pts, verdicts, strict=True) if b and t < first])
            hi = first
        bad = infeasible([hi], [i for i in everyone if i not in active])[0]
    evaluations = [cache[(hi, i)] for i in everyone]
    arrivals = [ev.arrival_time for ev in evaluations]
    worst = None if any(a is None for a in arrivals) else float(max(arrivals))
    return RobustOutcome(hi, float(nominal_t_f), evaluations, worst, sims[0], len(trail),
                         time.perf_counter() - start, trail, getattr(runner, "backend", "unknown"),
                         getattr(runner, "backend_note", None))


def _violation(ev: Evaluation, sample: Sample) -> str:
    return f"{ev.feasibility.describe_violation()} (sample {sample.label})"


def worst_cases(evaluations: Sequence[Evaluation], samples: Sequence[Sample],
                nominal: Evaluation | None = None) -> list[Worst]:
    """Per constraint, the sample with the least margin (and the nominal plant's margin
    at the same T_f, when given)."""
    out: dict[tuple[str, str], Worst] = {}
    for ev, s in zip(evaluations, samples, strict=True):
        for m in ev.feasibility.margins:
            key = (m.joint, m.quantity)
            if key not in out or m.margin < out[key].margin:
                out[key] = Worst(m.joint, m.quantity, s.index, s.label, float(m.margin),
                                 float(m.peak), float(m.limit), float(m.time))
    if nominal is not None:
        for m in nominal.feasibility.margins:
            if (m.joint, m.quantity) in out:
                out[(m.joint, m.quantity)].nominal_margin = float(m.margin)
    return sorted(out.values(), key=lambda w: w.margin)


def peak_distribution(rollouts: Sequence[Rollout], problem: PlanningProblem) -> list[dict]:
    """Per constraint, the distribution of the peaks over ``rollouts`` (full runs): min,
    median, max and the fraction of runs over the limit."""
    table: dict[tuple[str, str], list] = {}
    for ro in rollouts:
        for m in problem.check(ro).margins:
            peak = m.peak if m.quantity == "position" else abs(m.peak)
            table.setdefault((m.joint, m.quantity), []).append((peak, m.limit, m.margin))
    out = []
    for (joint, quantity), rows in table.items():
        peaks = np.array([r[0] for r in rows])
        margins = np.array([r[2] for r in rows])
        out.append({"joint": joint, "quantity": quantity, "limit": float(rows[0][1]),
                    "min": float(peaks.min()), "median": float(np.median(peaks)),
                    "max": float(peaks.max()), "over": float(np.mean(margins < 0)),
                    "worst_margin": float(margins.min())})
    return out
