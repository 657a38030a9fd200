"""Arrival time and overshoot (planner.evaluation.tracking) on series checked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

import planner
from planner import build as config
from planner.evaluation.tracking import (
    arrival_index,
    arrival_time,
    component_overshoot,
    measure,
    path_overshoot,
    track,
)
from planner.sim.types import Rollout
from tests.conftest import planar3_spec

TOL = (0.005, 0.01, 0.05)


def test_arrival_is_the_first_tick_that_stays_arrived():
    pos = np.array([0.5, 0.1, 0.004, 0.006, 0.004, 0.003, 0.001])
    speed = np.array([1.0, 1.0, 0.01, 0.01, 0.2, 0.01, 0.0])
    # tick 2 is inside, tick 3 leaves the position tolerance, tick 4 moves too fast:
    # arrived for good from tick 5
    assert arrival_index(pos, None, speed, TOL) == 5
    rot = np.array([0.1, 0.1, 0.0, 0.0, 0.0, 0.0, 0.02])
    assert arrival_index(pos, rot, speed, TOL) is None  # the last tick is not arrived
    assert arrival_index(np.zeros(3), None, np.zeros(3), TOL) == 0


def test_component_overshoot_is_the_excursion_past_the_goal_over_the_travel():
    t = np.linspace(0.0, 1.0, 101)
    x = 2.0 - 3.0 * t + 0.3 * np.sin(np.pi * t) ** 2 * (t > 0.5)  # 2 -> -1 and back a bit
    x[-20:] = -1.0 - 0.06 * np.sin(np.linspace(0, np.pi, 20))  # dips 0.06 past -1
    y = 0.5 + t  # monotone, never past 1.5
    z = np.stack([x, y, np.full_like(t, 3.0)], axis=1)
    over = component_overshoot(z, np.array([2.0, 0.5, 3.0]), np.array([-1.0, 1.5, 3.0]))
    assert over[0] == pytest.approx(0.06 * np.sin(np.pi * 9 / 19) / 3.0)
    assert over[1] == 0.0
    assert math.isnan(over[2])  # no travel


def test_path_overshoot_is_progress_past_the_end_of_the_line():
    s = np.concatenate([np.linspace(0.0, 1.03, 50), np.linspace(1.03, 1.0, 10)])
    p0, pf = np.array([1.0, 1.0]), np.array([-2.0, 5.0])
    p = p0 + s[:, None] * (pf - p0) + np.array([0.01, 0.0])  # a little off the line
    expected = 1.03 + 0.01 * (pf - p0)[0] / 25.0 - 1.0
    assert path_overshoot(p, p0, pf) == pytest.approx(expected)
    assert path_overshoot(p0 + 0.5 * (pf - p0)[None], p0, pf) == 0.0


def test_the_plan_reports_an_arrival_inside_the_horizon():
    r = planner.plan("planar3", order=5, population=8, generations=3, elites=2,
                     t_min=1.0, t_max=3.0)
    assert r.t_f < r.arrival_time <= r.t[-1]
    k = int(np.searchsorted(r.t, r.arrival_time))
    q, v, _ = r.sample(r.arrival_time)
    assert np.abs(r.v[k:]).max() <= r.plan.problem.arrival.velocity
    d = r.to_dict()["result"]
    assert d["arrival_time"] == r.arrival_time and set(d["overshoot"]) == {"x", "y", "rz"}
    assert "arrival: " in r.summary()


@pytest.fixture(scope="module")
def plan3():
    return config.build(planar3_spec(**{"task.order": 5}))


def _series(plan, e_pos, speed, at_goal_from, motion_end):
    """A hand-made rollout of 8 ticks at 1 kHz: the arm at its start configuration up to
    tick ``at_goal_from``, at the goal configuration after; stored error norms (valid from
    ``motion_end`` on) and joint speeds as given."""
    n = len(e_pos)
    q = np.array([plan.q0_dofs if k < at_goal_from else plan.goal_q_dofs for k in range(n)])
    v = np.zeros((n, 3))
    v[:, 1] = speed
    return Rollout(t=np.arange(n) * 1e-3, q=q, v=v, tau=np.zeros((n, 3)), duration=0.005,
                   e_pos=np.asarray(e_pos, dtype=float), e_rot=np.zeros(n),
                   motion_end=motion_end)


def test_arrival_time_from_the_stored_errors_checked_by_hand(plan3):
    p = plan3.problem
    slow = [1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # the reference ends at tick 5; tick 6 is 6 mm off: arrived for good from tick 7
    ro = _series(plan3, [9, 9, 9, 9, 9, 0.001, 0.006, 0.001], slow, 2, 5)
    assert arrival_time(p, ro) == pytest.approx(0.007)
    # the last tick is off: not arrived within the horizon
    ro = _series(plan3, [9, 9, 9, 9, 9, 0.001, 0.001, 0.006], slow, 2, 5)
    assert arrival_time(p, ro) is None
    # arrived from the end of the motion on: the ticks before it are judged by forward
    # kinematics (the stored 9 m are errors to the moving reference, not to the goal):
    # at the goal configuration from tick 2, at rest from tick 2 -> tick 2
    ro = _series(plan3, [9, 9, 9, 9, 9, 0.001, 0.001, 0.001], slow, 2, 5)
    assert arrival_time(p, ro) == pytest.approx(0.002)
    # ... but moving at tick 3 -> tick 4
    ro = _series(plan3, [9, 9, 9, 9, 9, 0.001, 0.001, 0.001],
                 [1.0, 1.0, 0.0, 0.2, 0.0, 0.0, 0.0, 0.0], 2, 5)
    assert arrival_time(p, ro) == pytest.approx(0.004)
    # the oracle (forward kinematics at every tick) agrees where the errors are real
    assert measure(p, ro).arrival_time == pytest.approx(0.004)


def test_arrival_time_of_every_candidate_is_the_oracle_s(plan3, backend):
    p = config.build(planar3_spec(**{"task.order": 5, "simulation.backend": backend})).problem
    for t_f in (0.9, 1.6, 2.4):
        ro = p.rollout(t_f)
        assert arrival_time(p, ro) == measure(p, ro).arrival_time
    assert arrival_time(p, p.rollout(1.6)) is not None


def test_a_result_s_tracking_is_the_oracle_s(plan3, backend):
    p = config.build(planar3_spec(**{"task.order": 5, "simulation.backend": backend})).problem
    for t_f in (1.6, 2.4):
        ro = p.rollout(t_f, record=True)
        fast, oracle = track(p, ro), measure(p, ro)
        assert fast.arrival_time == oracle.arrival_time is not None
        assert fast.overshoot == pytest.approx(oracle.overshoot, rel=1e-12, abs=1e-15)
        assert fast.path_overshoot == pytest.approx(oracle.path_overshoot, rel=1e-12)
