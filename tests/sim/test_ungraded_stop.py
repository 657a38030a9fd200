"""The ungraded early stop (``EarlyStop.graded = False``, the nested search's): a run with
a certain limit violation ends at its first violating tick, found here on the same
reference simulated in full without a stop rule; the verdict is that of the graded stop
and of the full run, on both backends; and the nested search gives the same answer with
either stop rule."""

from __future__ import annotations

import numpy as np
import pytest

from planner import build as config
from planner.evaluation.evaluator import Evaluator
from planner.search.shaped import nested_search
from planner.sim.simulator import simulate_batch
from planner.sim.types import EarlyStop
from tests.conftest import planar3_spec


@pytest.fixture(scope="module", name="problem")
def _problem():
    return config.build(planar3_spec()).problem


def test_an_ungraded_run_ends_at_its_first_violation(problem, backend):
    p = problem
    refs = [p.reference(d) for d in (0.3, 0.5, 0.8, 1.2, 1.6)]
    full = simulate_batch(p.controller, refs, p.q0, p.settings, backend=backend)
    graded = simulate_batch(p.controller, refs, p.q0, p.settings, backend=backend,
                            stop=EarlyStop.from_robot(p.robot))
    rule = EarlyStop.from_robot(p.robot, graded=False)
    ungraded = simulate_batch(p.controller, refs, p.q0, p.settings, backend=backend,
                              stop=rule)
    stopped_before_motion_end = 0
    for f, g, u in zip(full, graded, ungraded, strict=True):
        bad = np.flatnonzero(rule.violated(f.q, f.v, f.tau))
        verdict = p.check(f).feasible
        assert p.check(g).feasible == p.check(u).feasible == verdict
        if bad.size == 0:  # no limit broken: every rule runs to the end
            assert u.n_samples == g.n_samples == f.n_samples
            assert not u.extra.get("early_stop")
            continue
        first = int(bad[0])
        assert not verdict
        assert u.extra.get("early_stop") and u.n_samples == first + 1
        assert g.n_samples == max(first, g.motion_end) + 1
        np.testing.assert_array_equal(u.q, f.q[: first + 1])
        np.testing.assert_array_equal(u.tau, f.tau[: first + 1])
        stopped_before_motion_end += first < g.motion_end
    assert stopped_before_motion_end >= 1  # the case the rule is for occurs here
    assert any(p.check(f).feasible for f in full)  # and a run that keeps every limit


def test_the_nested_search_gives_the_same_answer_with_either_stop(problem):
    plan = config.build(planar3_spec(**{"simulation.settle": 0.3, "task.timing": "topp"}))
    p = plan.problem
    out = {}
    for graded in (True, False):
        ev = Evaluator(p, graded=graded)
        res = nested_search(plan.search, ev, None, p.shape_bounds)
        out[graded] = (res.best_duration, res.best_shape, res.best_value,
                       [(c, cv > 0.0) for c, cv in res.evaluated])
    assert out[True] == out[False]
