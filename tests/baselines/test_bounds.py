"""Perfect-tracking bounds (planner.baselines.bounds) against closed-form optima and each other."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner import build as config
from planner.baselines import bounds
from planner.core.exceptions import ConfigError, PostureBeyondLimit
from planner.model.robot import RobotModel
from tests.conftest import planar3_spec

# One horizontal rotor: link mass 1 kg, centre of mass 0.15 m from the axis, izz 0.01.
ROTOR_INERTIA = 0.01 + 1.0 * 0.15**2  # [kg m^2] about the joint axis
ROTOR_EFFORT = 0.1  # [N m]
STROKE = 1.0  # [rad]


def rotor_plan(urdf_factory, order: int, velocity: float = 3.0, axis: str = "0 0 1"):
    lim = {"lower": -2, "upper": 2, "velocity": velocity, "effort": ROTOR_EFFORT}
    path = urdf_factory([{"limit": lim, "axis": axis}], name=f"rotor_{order}")
    comp = "rz" if axis == "0 0 1" else "ry"
    spec = {
        "robot.urdf": str(path),
        "robot.components": [comp],
        "task.q0": [0.0],
        "task.goal": [STROKE],
        "task.order": order,
    }
    return config.build(spec)


@pytest.mark.parametrize("order", [3, 5])
def test_rotor_bounds_match_closed_form(urdf_factory, order):
    plan = rotor_plan(urdf_factory, order)
    # Time-optimal rest-to-rest with |tau| <= L and no speed limit reached: bang-bang.
    t_bang = 2.0 * math.sqrt(STROKE * ROTOR_INERTIA / ROTOR_EFFORT)
    assert bounds.toppra_bound(plan.problem) == pytest.approx(t_bang, rel=2e-3)
    # Polynomial timing: peak |sigma''| is 6 (cubic) or 10/sqrt(3) (quintic).
    peak_acc = 6.0 if order == 3 else 10.0 / math.sqrt(3.0)
    t_poly = math.sqrt(peak_acc * STROKE * ROTOR_INERTIA / ROTOR_EFFORT)
    assert bounds.open_loop_bound(plan.problem) == pytest.approx(t_poly, rel=1e-5)


def test_rotor_speed_limited_bound_coasts(urdf_factory):
    v_max = 1.0
    plan = rotor_plan(urdf_factory, 3, velocity=v_max)
    # Bang-coast-bang: accelerate to v_max, coast, brake.
    expected = STROKE / v_max + v_max * ROTOR_INERTIA / ROTOR_EFFORT
    assert bounds.toppra_bound(plan.problem) == pytest.approx(expected, rel=2e-3)
    # The cubic's peak speed is 1.5 stroke / T.
    assert bounds.open_loop_bound(plan.problem) == pytest.approx(1.5 * STROKE / v_max, rel=1e-6)


def test_gravity_beyond_the_limit_makes_every_timing_infeasible(urdf_factory, monkeypatch):
    # Axis along y: the rotor lifts its link against gravity; m g c = 1.47 N m > 0.1 N m.
    with pytest.raises(PostureBeyondLimit, match="needs 1.472 at joint 'j1'"):
        rotor_plan(urdf_factory, 3, axis="0 1 0")
    monkeypatch.setattr(config, "check_holding_torque", lambda *args: None)
    plan = rotor_plan(urdf_factory, 3, axis="0 1 0")
    assert bounds.open_loop_bound(plan.problem) == math.inf
    assert bounds.toppra_bound(plan.problem) == math.inf


@pytest.fixture(scope="module", params=[3, 5], ids=["cubic", "quintic"])
def planar3_case(request):
    plan = config.build(planar3_spec(**{"task.order": request.param}))
    return plan, bounds.joint_path(plan.problem)


def test_joint_path_follows_the_straight_task_line(planar3_case):
    plan, path = planar3_case
    problem = plan.problem
    robot = problem.robot
    np.testing.assert_allclose(path.q[0], plan.q0_dofs, atol=1e-12)
    np.testing.assert_allclose(path.q[-1], plan.goal_q_dofs, atol=1e-6)
    ref = problem.reference(1.0)
    z0, zf = ref.poly.evaluate(0.0), ref.poly.evaluate(1.0)
    idx = problem.task.indices
    for s in (0.1234, 0.5005, 0.8765):  # between IK grid points: the spline's accuracy
        q = robot.q_from_dofs(path(s))
        z = problem.task.coordinates(robot.frame_pose(q))
        np.testing.assert_allclose(z[idx], (z0 + s * (zf - z0))[idx], atol=1e-7)
        J = robot.frame_jacobian(q)[idx]
        np.testing.assert_allclose(J @ path(s, 1), (zf - z0)[idx], atol=1e-6)


def test_open_loop_bound_is_the_feasibility_threshold(planar3_case):
    plan, path = planar3_case
    t_star = bounds.open_loop_bound(plan.problem, path)
    assert bounds.open_loop_check(plan.problem, 1.001 * t_star, path)
    assert not bounds.open_loop_check(plan.problem, 0.999 * t_star, path)
    # Horizontal plane, no gravity torque: torques scale exactly as 1 / T^2.
    a = bounds.open_loop_profile(plan.problem, t_star, path).peaks
    b = bounds.open_loop_profile(plan.problem, 2.0 * t_star, path).peaks
    np.testing.assert_allclose(b.effort, a.effort / 4.0, rtol=1e-9)
    np.testing.assert_allclose(b.velocity, a.velocity / 2.0, rtol=1e-9)


def test_toppra_is_not_slower_than_the_polynomial(planar3_case):
    plan, path = planar3_case
    t_opt = bounds.toppra_bound(plan.problem, path)
    t_poly = bounds.open_loop_bound(plan.problem, path)
    assert 0.0 < t_opt <= t_poly


def test_toppra_profile_respects_the_limits_under_rnea(planar3_case):
    plan, path = planar3_case
    robot: RobotModel = plan.problem.robot
    prof = bounds.toppra_profile(plan.problem, path)
    # Re-checked every 0.1 ms with RNEA: within the limits up to the discretisation.
    assert prof.peaks.within_position
    assert prof.peaks.velocity_ratio <= 1.0 + 1e-3
    assert prof.peaks.effort_ratio <= 1.0 + 1e-3
    # Time-optimal: some torque limit is reached.
    assert prof.peaks.effort_ratio >= 0.999
    # Rest to rest, from q0 to the goal configuration.
    np.testing.assert_allclose(prof.v[0], 0.0, atol=1e-9)
    np.testing.assert_allclose(prof.v[-1], 0.0, atol=1e-6)
    np.testing.assert_allclose(prof.q[-1], plan.goal_q_dofs, atol=1e-6)
    assert robot.nv == prof.q.shape[1]


def test_bounds_refuse_a_reference_that_is_not_rest_to_rest():
    plan = config.build(planar3_spec(**{"task.v0": [0.1, 0.0, 0.0]}))
    with pytest.raises(ConfigError, match="rest-to-rest"):
        bounds.joint_path(plan.problem)
