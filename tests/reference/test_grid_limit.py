"""The TOPP-RA duration at the grid limit (issue 23, item 5): the planner's estimate
(:func:`planner.reference.timing.grid_limit`, reported in the plan JSON) against the
closed-form time-optimal motion of a rotor and against finer grids on planar3; the
bound plan-compare reports (:func:`planner.baselines.bounds.extrapolated_toppra_bound`)
within 0.02 % of its grid limit."""

from __future__ import annotations

import math

import pytest

from planner import build as config
from planner.api import build_plan
from planner.baselines import bounds
from planner.reference import topp
from planner.reference.timing import PATH_POINTS, TOPP_GRID, ToppProfile, grid_limit

INERTIA, EFFORT, STROKE = 0.01 + 0.15**2, 0.1, 1.0  # the rotor of tests/conftest.py's factory


def _rotor(urdf_factory, velocity: float):
    lim = {"lower": -2, "upper": 2, "velocity": velocity, "effort": EFFORT}
    path = urdf_factory([{"limit": lim}], name="rotor")
    spec = {"robot.urdf": str(path), "robot.components": ["rz"], "task.q0": [0.0],
            "task.goal": [STROKE], "task.timing": "topp"}
    return config.build(spec).problem


@pytest.mark.parametrize(("velocity", "optimum"), [
    (3.0, 2.0 * math.sqrt(STROKE * INERTIA / EFFORT)),  # bang-bang
    (1.0, STROKE / 1.0 + 1.0 * INERTIA / EFFORT),  # bang-coast-bang
])
def test_rotor_grid_limit_is_the_closed_form_optimum(urdf_factory, velocity, optimum):
    limit = grid_limit(_rotor(urdf_factory, velocity))
    assert limit.grids == (TOPP_GRID, 2 * TOPP_GRID - 1, 4 * TOPP_GRID - 3)
    # the rotor's grids are already at the optimum to ~1e-6: the estimate must stay there
    assert limit.value == pytest.approx(optimum, rel=2e-5)


def _duration(problem, path, n: int) -> float:
    return ToppProfile.from_speeds(*topp.toppra_speeds(problem, path, n)).duration


def test_planar3_grid_limit_agrees_with_finer_grids():
    problem = build_plan("planar3", timing="topp").problem
    limit = grid_limit(problem)
    path = topp.joint_path(problem, PATH_POINTS)
    b = [_duration(problem, path, n) for n in (2001, 4001, 8001)]
    reference = (4.0 * (2.0 * b[2] - b[1]) - (2.0 * b[1] - b[0])) / 3.0
    assert limit.durations[2] == b[0]  # the same path and grid
    assert abs(limit.value - reference) <= 2e-4 * reference  # within 0.02 %
    assert abs(limit.value - reference) <= limit.error  # the error estimate holds
    assert problem.profile.duration > 1.005 * reference  # the 501-point T0 is not converged


@pytest.mark.slow
def test_plan_compare_bound_within_two_hundredths_of_a_percent_of_its_grid_limit():
    problem = build_plan("planar3").problem
    path = topp.joint_path(problem)
    reported = bounds.extrapolated_toppra_bound(problem, path)
    b = [bounds.toppra_bound(problem, path, n) for n in (8001, 16001, 32001)]
    reference = (4.0 * (2.0 * b[2] - b[1]) - (2.0 * b[1] - b[0])) / 3.0
    assert abs(reported.value - reference) <= 2e-4 * reference
    assert abs(reported.finest - reference) > 2e-4 * reference  # the finest grid alone is not
