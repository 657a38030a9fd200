"""Per-run work beside the simulation (docs/performance.md, issue 23 item 4).

A backend hands each run to ``then(b, rollout)`` as soon as it is assembled, in the
thread that simulated it; the evaluator judges its runs there. The judgement must be
the one of the finished batch, and the helpers that replaced NumPy's slow short-row
reductions must give the same numbers bit for bit.
"""

import threading

import numpy as np
import pytest

from planner import build as config
from planner.evaluation.evaluator import Evaluator
from planner.reference.polynomial import powers
from planner.sim.simulator import simulate_batch
from planner.sim.types import joint_speed
from tests.conftest import planar3_spec


@pytest.fixture(scope="module")
def problem():
    return config.build(planar3_spec(**{"simulation.settle": 0.3})).problem


def test_then_sees_every_run_once_with_its_own_rollout(problem, backend):
    durations = [0.4, 1.2, 0.7, 2.0, 0.9]
    refs = [problem.reference(d) for d in durations]
    seen: dict[int, object] = {}
    threads = set()
    lock = threading.Lock()

    def then(b, rollout):
        with lock:
            assert b not in seen
            seen[b] = rollout
            threads.add(threading.get_ident())

    out = simulate_batch(problem.controller, refs, problem.q0, problem.settings,
                         backend=backend, then=then)
    assert sorted(seen) == list(range(len(refs)))
    assert all(seen[b] is out[b] for b in seen)
    assert [ro.duration for ro in out] == durations
    if backend == "python":  # after the lockstep loop, in the caller's thread
        assert threads == {threading.get_ident()}


def test_runs_judged_in_their_threads_equal_the_judgement_afterwards(problem):
    candidates = [0.3, 0.5, 0.8, 1.1, 1.5, 2.2, 3.0]
    ev = Evaluator(problem)
    judged = ev.evaluate_many(candidates)
    for c, e in zip(candidates, judged, strict=True):
        later = problem.judge(c, _stopped_run(problem, ev, c))
        assert e.feasibility.g.tobytes() == later.feasibility.g.tobytes()
        assert (e.value, e.arrival_time, e.early_stop) == (
            later.value, later.arrival_time, later.early_stop)
    assert ev.simulations == len(candidates)


def _stopped_run(problem, ev, candidate):
    """The run as the search simulates it (with the evaluator's early stop)."""
    ref = problem.reference(candidate)
    return simulate_batch(problem.controller, [ref], problem.q0, problem.settings,
                          backend=ev.backend, stop=ev.stop)[0]


@pytest.mark.parametrize("n", [0, 1, 2, 4, 6, 7])
def test_powers_are_numpys_vandermonde_bit_for_bit(n):
    rng = np.random.default_rng(n)
    for t in (rng.uniform(0.0, 5.0, 1601), rng.normal(0.0, 100.0, 37), np.zeros(0)):
        assert powers(t, n).tobytes() == np.vander(t, n, increasing=True).tobytes()


def test_joint_speed_is_the_row_maximum_bit_for_bit():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(500, 7))
    v[10, 3], v[11, 0], v[12, 6] = np.nan, -np.inf, -0.0
    assert joint_speed(v).tobytes() == np.abs(v).max(axis=1).tobytes()
    assert joint_speed(v[:, :1]).tobytes() == np.abs(v[:, :1]).max(axis=1).tobytes()


def test_the_compiled_backend_keeps_its_threads_from_batch_to_batch(problem):
    from planner.sim import kernel
    from planner.sim.backends import CompiledBackend

    if not kernel.available() or kernel.threads() < 2:
        pytest.skip("needs the compiled kernel on two threads")
    backend = CompiledBackend()
    refs = [problem.reference(d) for d in (0.4, 0.6, 0.8, 1.0)]
    names: list[set] = []
    nested = []

    def batch(then=None):
        seen = set()

        def note(b, rollout):
            seen.add(threading.current_thread().name)
            if then is not None:
                then(b, rollout)

        simulate_batch(problem.controller, refs, problem.q0, problem.settings,
                       backend=backend, then=note)
        names.append(seen)

    batch()
    batch()
    used = names[0] | names[1]  # the same two threads serve both batches
    assert len(used) <= 2 and all(n.startswith("planner-kernel") for n in used)
    # a batch started from one of the backend's own threads runs (no deadlock)
    batch(then=lambda b, ro: nested.append(simulate_batch(
        problem.controller, refs[:2], problem.q0, problem.settings, backend=backend)))
    assert len(nested) == len(refs) and all(len(x) == 2 for x in nested)
