"""Arrival time and overshoot (planner.tracking) on series checked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

import planner
from planner.tracking import arrival_index, component_overshoot, path_overshoot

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
