"""The objective (planner.search.ga, --objective): the arrival time or the reference's
duration T_f, with T_f the searched variable in both; the settle time is only a horizon."""

from __future__ import annotations

import math

import numpy as np
import pytest

import planner
from planner import build as config
from planner.core.exceptions import ConfigError, NoFeasiblePlan
from planner.run import solve
from planner.search.ga import GASettings, search
from tests.conftest import QUICK_SEARCH, planar3_spec


def _lagging_arm(durations):
    """A synthetic plant: T_f below 1 s breaks a limit; the arm arrives at
    T_f + 2 / T_f (a slower reference leaves less lag), counted in whole 1 ms ticks, so the
    earliest arrival, 2 sqrt(2) s, is at T_f = sqrt(2) s, not at the limit."""
    out = []
    for d in durations:
        arrival = math.ceil(1000.0 * (d + 2.0 / d)) / 1000.0
        out.append((arrival, np.array([1.0 - d])))
    return out


def _reference_of(evaluator):
    return lambda durations: [(d, g) for d, (_, g) in zip(durations, evaluator(durations),
                                                         strict=True)]


def test_the_arrival_objective_finds_the_earliest_arrival_not_the_limit():
    res = search(GASettings(t_min=0.2, t_max=5.0, seed=3), 1, _lagging_arm)
    assert res.feasible and res.objective == "arrival"
    assert res.best_value == pytest.approx(2.0 * math.sqrt(2.0), abs=1.5e-3)
    assert res.best_duration == pytest.approx(math.sqrt(2.0), abs=0.05)
    assert res.best_value <= res.ga_best_value
    assert res.polish_steps > 0
    # the same plant with the reference objective: the limit, T_f = 1 s
    ref = search(GASettings(t_min=0.2, t_max=5.0, seed=3, objective="reference"), 1,
                 _reference_of(_lagging_arm))
    assert 1.0 <= ref.best_duration <= 1.0 + 1e-4


def test_an_unknown_objective_is_a_config_error():
    with pytest.raises(ConfigError, match="objective 'fastest'"):
        GASettings(objective="fastest")
    with pytest.raises(ConfigError, match="objective"):
        config.build(planar3_spec(**{"search.objective": "fastest"}))


@pytest.fixture(scope="module")
def horizons():
    """planar3 quintic with its default gains, objective arrival, horizons 1 s and 2 s."""
    out = {}
    for settle in (1.0, 2.0):
        spec = planar3_spec(**QUICK_SEARCH, **{"task.order": 5, "simulation.settle": settle})
        out[settle] = solve(config.build(spec))
    return out


def test_the_arrival_does_not_depend_on_the_horizon(horizons):
    a1, a2 = horizons[1.0], horizons[2.0]
    assert a1.plan.problem.objective == "arrival"
    # arrival happens inside both horizons ...
    assert a1.arrival_time is not None and a1.arrival_time < a1.t_f + 1.0
    assert a2.arrival_time is not None and a2.arrival_time < a2.t_f + 1.0
    # ... so the result is the same within 0.5 %
    assert a2.arrival_time == pytest.approx(a1.arrival_time, rel=5e-3)
    # the minimised arrival is no later than that of the shortest feasible T_f
    ref = solve(config.build(planar3_spec(**QUICK_SEARCH, **{
        "task.order": 5, "search.objective": "reference"})))
    assert ref.t_f <= a1.t_f + 1e-3
    assert a1.arrival_time <= ref.arrival_time + 1e-9
    d = a1.to_dict()
    assert d["version"] == 3 and d["result"]["objective"] == "arrival"
    assert d["inputs"]["search"]["objective"] == "arrival"
    assert d["result"]["arrival_time"] == a1.arrival_time


def test_not_arriving_within_the_horizon_is_reported_as_such():
    with pytest.raises(NoFeasiblePlan) as info:
        planner.plan("planar3", order=5, settle=0.05, population=6, generations=2, elites=1,
                     t_min=1.0, t_max=3.0, workers=1)
    assert "did not arrive within the horizon" in str(info.value)
    assert "settle" in str(info.value)  # the horizon is named
    assert "did not arrive within the horizon" in info.value.result.summary()
