"""planner.evaluation.objectives: the criteria on hand-computed series and simulated motions."""

import numpy as np
import pytest

from planner.api import build_plan
from planner.core.exceptions import ConfigError
from planner.evaluation import objectives as crit
from planner.evaluation import tracking


def test_energy_is_the_integral_of_the_held_squared_torque():
    tau = np.array([[1.0, 2.0], [3.0, 0.0]])
    assert crit.torque_energy(tau, 0.5) == pytest.approx((1 + 4 + 9) * 0.5)


def test_work_uses_the_trapezoid_in_speed():
    tau = np.array([[2.0, 0.0], [1.0, -1.0]])
    v = np.array([[0.0, 0.0], [-2.0, 0.0], [2.0, 4.0]])
    # period 0: |2| (0 + 2) / 2 = 2; period 1: 1 (2 + 2) / 2 + 1 (0 + 4) / 2 = 4
    assert crit.mechanical_work(tau, v, 1.0) == pytest.approx(6.0)


def test_jerk_of_a_cubic_is_its_constant_third_derivative():
    dt = 0.1
    t = np.arange(11) * dt
    p = np.stack([t**3, -0.5 * t**3, np.zeros_like(t)], axis=1)  # jerk (6, -3, 0)
    assert crit.squared_jerk_integral(p, dt) == pytest.approx((36 + 9) * 8 * dt)
    assert crit.squared_jerk_integral(p[:3], dt) == 0.0


def test_peak_joint_jerk_from_second_differences_of_velocity():
    v = np.array([[0.0, 0.0], [1.0, -3.0], [4.0, -12.0], [9.0, -27.0]])  # t^2, -3 t^2
    assert crit.peak_joint_jerk(v, 1.0) == pytest.approx(6.0)


def test_unknown_objective_names_the_choices():
    with pytest.raises(ConfigError, match="choose from time, arrival, energy"):
        crit.check_names(["time", "speed"], "--pareto")
    with pytest.raises(ConfigError, match="twice"):
        crit.check_names(["time", "time"], "--pareto")


@pytest.fixture(scope="module")
def planar3():
    return build_plan("planar3").problem


def test_measure_matches_the_recorded_motion(planar3):
    ro = planar3.rollout(3.0, record=True)
    o = crit.measure(planar3, ro)
    arrival = tracking.measure(planar3, ro).arrival_time
    assert o.time == o.arrival == arrival  # default --objective arrival: time = arrival
    k = int(round(arrival * planar3.settings.rate))
    assert o.energy == pytest.approx(np.sum(ro.tau[:k] ** 2) * planar3.settings.dt)
    assert o.work > 0 and o.jerk > 0 and o.joint_jerk > 0


def test_time_is_t_f_under_the_reference_objective():
    problem = build_plan("planar3", objective="reference").problem
    o = crit.measure(problem, problem.rollout(3.0))
    assert o.time == 3.0 and o.arrival > 3.0


def test_inertial_energy_scales_as_the_inverse_cube_of_the_motion_time(planar3):
    # planar3 moves in the horizontal plane: no gravity torque, tau ~ 1/T^2 over ~T.
    e = [crit.measure(planar3, planar3.rollout(T)).energy * T**3 for T in (3.0, 4.5)]
    assert e[1] == pytest.approx(e[0], rel=0.1)


def test_jerk_is_a_property_of_the_motion_not_of_the_tick():
    got = []
    for rate in (1000.0, 2000.0):
        problem = build_plan("planar3", rate=rate).problem
        got.append(crit.measure(problem, problem.rollout(4.0)))
    assert got[1].jerk == pytest.approx(got[0].jerk, rel=0.01)
    assert got[1].joint_jerk == pytest.approx(got[0].joint_jerk, rel=0.01)
    assert got[1].energy == pytest.approx(got[0].energy, rel=0.01)


def test_a_motion_that_never_settles_has_no_criteria(planar3):
    from dataclasses import replace

    short = replace(planar3, settings=replace(planar3.settings, settle=0.0))
    assert crit.measure(short, short.rollout(1.0)) is None
