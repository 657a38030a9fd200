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
robust-feasible T_f within the resolution, and never below the nominal T_f.
:func:`fraction_search` is the chance-constrained reading: the least T_f at which a stated
fraction of the samples holds, on a lattice below the robust T_f. The samples
run on the plan's backend (:func:`planner.sim.backends.plant_backend`: the compiled kernel's
threads when the plan uses them, else, or for a plant it cannot run, the Python lockstep
loop, with the reason). A run's numbers depend only on its T_f and its sample, so the
result is the same, bit for bit, whatever batches or processes ran it on one backend
(:mod:`planner.search.robust_runners`: worker processes, a dask cluster), and the same
within float noise on the other.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from planner.core.exceptions import NoFeasiblePlan
from planner.evaluation.problem import Evaluation, PlanningProblem
from planner.evaluation.uncertainty import Sample
from planner.sim.backends import Backend, plant_backend
from planner.sim.plant import Plant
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
        worst_arrival: the latest arrival over the samples [s] (with samples allowed to
            fail: over those that hold; None: one did not arrive).
        simulations: sample runs simulated.
        steps: T_f values tried.
        wall: seconds.
        trail: (T_f, samples simulated, all of them feasible) per step.
        backend: the backend the samples ran on (the runner's ``backend`` attribute,
            ``"unknown"`` for a runner without one).
        backend_note: why that is not the compiled one (None when it is).
        fraction: the fraction of samples that must hold (1: every one).
        allowed: how many samples may fail at ``t_f`` (0 with fraction 1).
        all_samples_t_f: with a fraction below 1, the T_f at which every sample holds [s].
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
    fraction: float = 1.0
    allowed: int = 0
    all_samples_t_f: float | None = None

    @property
    def n_feasible(self) -> int:
        """Samples feasible at :attr:`t_f`."""
        return sum(1 for ev in self.evaluations if ev.feasible)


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
    return plant_runner(problem, lambda i: samples[i].plant, shape, backend, stop, note)


def plant_runner(problem: PlanningProblem, plant_of: Callable[[int], Plant], shape=(),
                 backend: Backend | None = None, stop: bool = True,
                 note: str | None = None) -> BatchRunner:
    """:func:`sample_runner` with the plant of sample index i given by ``plant_of(i)``
    (default backend: the plan's, as :func:`planner.sim.backends.plant_backend` picks it
    for the plants of each call)."""
    rule = EarlyStop.from_robot(problem.robot) if stop else None

    def run(pairs: Sequence[tuple[float, int]]) -> list[Evaluation]:
        refs = [problem.reference(float(t), shape) for t, _ in pairs]
        plants = [plant_of(i) for _, i in pairs]
        here = backend or plant_backend(problem.backend, problem.controller, plants)[0]
        ros = simulate_batch(problem.controller, refs, problem.q0, problem.settings,
                             backend=here, stop=rule, plants=plants)
        return [problem.judge((t, *shape) if shape else t, ro)
                for (t, _), ro in zip(pairs, ros, strict=True)]

    run.backend = backend.name if backend is not None else "per batch"
    run.backend_note = note
    return run


def simulate_sample_rollouts(problem, samples, t_f, which, shape=(), backend=None, stop=None,
                             record: bool = False, reference=None) -> list[Rollout]:
    """The rollouts of samples ``which`` at ``t_f`` (one batch, by default on
    :func:`sample_backend`), or of a given ``reference`` (a
    :class:`~planner.reference.pose.PoseReference`; ``t_f`` unused)."""
    ref = reference if reference is not None else problem.reference(float(t_f), shape)
    backend = backend or sample_backend(problem, [samples[i] for i in which])[0]
    return simulate_batch(problem.controller, [ref] * len(which), problem.q0, problem.settings,
                          backend=backend, stop=stop, record=record,
                          plants=[samples[i].plant for i in which])


GROWTH = (1, 3, 7, 15, 31, 63)  # the upward bracket: lo + these x 2 % of the nominal T_f
SECTIONS = 4  # each narrowing round splits the bracket in this many parts (one batch)


class _Probe:
    """The evaluated (T_f, sample) pairs of a search, its trail and simulation count."""

    def __init__(self, runner: BatchRunner, cache: dict | None = None):
        self.runner = runner
        self.cache: dict[tuple[float, int], Evaluation] = {} if cache is None else cache
        self.trail: list[tuple[float, int, bool]] = []
        self.sims = 0

    def infeasible(self, points: Sequence[float], which: Sequence[int]) -> list[list[int]]:
        """Per T_f of ``points``, the samples of ``which`` infeasible there (the new
        pairs simulated as one batch)."""
        cache = self.cache
        new = [(t, i) for t in points for i in which if (t, i) not in cache]
        if new:
            for pair, ev in zip(new, self.runner(new), strict=True):
                cache[pair] = ev
            self.sims += len(new)
        out = []
        for t in points:
            bad = [i for i in which if not cache[(t, i)].feasible]
            self.trail.append((t, sum(1 for p in new if p[0] == t), not bad))
            out.append(bad)
        return out

    def known(self, t: float, i: int) -> bool | None:
        """Sample ``i``'s feasibility at ``t`` as its runs at other T_f imply it, with
        feasibility monotone in T_f: True if it held at some T_f <= t, False if it
        failed at some T_f >= t, else None."""
        for (t2, j), ev in self.cache.items():
            if j == i and (t2 <= t if ev.feasible else t2 >= t):
                return ev.feasible
        return None

    def worst(self, t: float, bad: Sequence[int], k: int = 1) -> list[int]:
        """The ``k`` samples of ``bad`` with the largest constraint value at ``t`` (ties:
        the lowest index)."""
        g = {i: float(np.max(self.cache[(t, i)].feasibility.g)) for i in bad}
        return sorted(bad, key=lambda i: (-g[i], i))[:k]

    def outcome(self, t_f: float, nominal_t_f: float, n: int, start: float,
                **extra) -> RobustOutcome:
        evaluations = [self.cache[(t_f, i)] for i in range(n)]
        held = [ev for ev in evaluations if ev.feasible] if extra.get("allowed") else []
        arrivals = [ev.arrival_time for ev in held or evaluations]
        worst = None if any(a is None for a in arrivals) else float(max(arrivals))
        return RobustOutcome(t_f, float(nominal_t_f), evaluations, worst, self.sims,
                             len(self.trail), time.perf_counter() - start, self.trail,
                             getattr(self.runner, "backend", "unknown"),
                             getattr(self.runner, "backend_note", None), **extra)


def robust_search(problem: PlanningProblem, samples: Sequence[Sample], nominal_t_f: float,
                  resolution: float, t_max: float, runner: BatchRunner | None = None,
                  shape=(), cache: dict | None = None) -> RobustOutcome:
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
        cache: evaluations by (T_f, sample index), read and filled (default: a new one).

    Raises:
        NoFeasiblePlan: some sample is infeasible up to ``t_max``.
    """
    start = time.perf_counter()
    probe = _Probe(runner or sample_runner(problem, samples, shape), cache)
    infeasible = probe.infeasible
    S = len(samples)
    everyone = list(range(S))
    lo = hi = float(nominal_t_f)
    bad = infeasible([hi], everyone)[0]
    active: list[int] = []
    unit = 0.02 * nominal_t_f
    resolution = max(float(resolution), 1e-9)
    while bad:
        active = sorted(set(active) | set(probe.worst(hi, bad)))
        lo = hi  # infeasible for some sample
        grid = sorted({min(lo + g * unit, t_max) for g in GROWTH})
        verdicts = infeasible(grid, active)
        ok = [t for t, b in zip(grid, verdicts, strict=True) if not b]
        if not ok:
            t = grid[-1]
            i = verdicts[-1][0]
            raise NoFeasiblePlan(nominal_t_f, t_max, t,
                                 _violation(probe.cache[(t, i)], samples[i]), None,
                                 "the robust T_f is above --t-max for this uncertainty; "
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
    return probe.outcome(hi, nominal_t_f, S, start)


def allowed_failures(fraction: float, n: int) -> int:
    """How many of ``n`` samples may fail when a fraction ``fraction`` must hold:
    n - ceil(fraction n) (a product within 1e-9 of a whole number counts as it)."""
    need = math.ceil(float(fraction) * n - 1e-9)
    return n - min(max(need, 0), n)


def fraction_search(problem: PlanningProblem, samples: Sequence[Sample], nominal_t_f: float,
                    robust_t_f: float, resolution: float, fraction: float,
                    runner: BatchRunner | None = None, shape=(),
                    cache: dict | None = None) -> RobustOutcome:
    """The chance-constrained T_f: the least T_f, at or above the nominal, at which at
    least ``fraction`` of the samples hold every limit and arrive (docs/robustness.md).

    The T_f values tried lie on the lattice ``robust_t_f - j resolution`` (j = 0, 1, ...,
    down to the nominal T_f), and the result is the least lattice point where enough
    samples are feasible (or the nominal T_f itself when enough already are there). With
    each sample's feasibility monotone in T_f that point does not depend on the order the
    search probes, so a smaller fraction never gives a larger T_f, and none gives more
    than ``robust_t_f`` (every sample feasible there). An active set spares runs as in
    :func:`robust_search`: more than the allowed failures among it prove a T_f too short;
    otherwise the other samples are judged there (run, unless a run at another T_f
    settles it by monotonicity), and their worst violators join it. The samples at the
    result are all run; its latest arrival is over the samples that hold.

    Args:
        robust_t_f: the T_f of :func:`robust_search` for the same samples [s].
        fraction: the fraction of samples that must hold, in (0, 1].
        others: as :func:`robust_search`; ``cache`` is best the one it filled.
    """
    start = time.perf_counter()
    probe = _Probe(runner or sample_runner(problem, samples, shape), cache)
    S = len(samples)
    allowed = allowed_failures(fraction, S)
    everyone = list(range(S))
    nominal, top = float(nominal_t_f), float(robust_t_f)
    bad = probe.infeasible([nominal], everyone)[0]
    extra = {"fraction": float(fraction), "allowed": allowed, "all_samples_t_f": top}
    if len(bad) <= allowed:
        return probe.outcome(nominal, nominal, S, start, **extra)
    if allowed == 0:  # the same condition as the robust T_f's
        probe.infeasible([top], everyone)
        return probe.outcome(top, nominal, S, start, **extra)
    step = max(float(resolution), 1e-9)
    n = int(math.floor((top - nominal) / step))  # lattice points above the nominal
    while n > 0 and top - n * step < nominal:
        n -= 1

    def at(u: int) -> float:  # u = 0: the nominal T_f; u = n + 1: the robust T_f
        return nominal if u == 0 else top - (n + 1 - u) * step

    active = sorted(probe.worst(nominal, bad, allowed + 1))
    lo, verified = 0, n + 1  # too short at lo; enough samples feasible at verified
    while True:
        hi = verified
        while hi - lo > 1:  # narrow on the active set
            us = sorted({lo + (hi - lo) * k // SECTIONS for k in range(1, SECTIONS)} - {lo, hi})
            verdicts = probe.infeasible([at(u) for u in us], active)
            first = next((u for u, b in zip(us, verdicts, strict=True) if len(b) <= allowed),
                         hi)
            lo = max([lo] + [u for u, b in zip(us, verdicts, strict=True)
                             if len(b) > allowed and u < first])
            hi = first
        if hi == verified:
            break
        t = at(hi)  # enough of the active set hold: judge the others here
        in_set = len(probe.infeasible([t], active)[0])
        rest = [i for i in everyone if i not in active]
        known = {i: probe.known(t, i) for i in rest}  # by monotonicity, from other T_f
        others = probe.infeasible([t], [i for i in rest if known[i] is None])[0]
        others += [i for i in rest if known[i] is False]
        if in_set + len(others) <= allowed:
            verified = hi
            break
        ran = [i for i in others if (t, i) in probe.cache]
        worst = probe.worst(t, ran, allowed + 1 - in_set)
        worst += [i for i in others if i not in ran][: allowed + 1 - in_set - len(worst)]
        active = sorted(set(active) | set(worst))
        lo = hi  # too short: more than the allowed failures there
    hi = verified
    t = at(hi)
    probe.infeasible([t], everyone)
    return probe.outcome(t, nominal, S, start, **extra)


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
