"""The J^T-PD controller tracks slow references on planar3 and on a 6-DOF arm."""

import numpy as np
import pytest

from planner.control.base import Gains
from planner.evaluation.evaluator import Evaluator
from planner.evaluation.problem import PlanningProblem
from planner.model.registry import resolve_robot
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace
from planner.sim.types import SimulationSettings
from planner.spec import config as spec_config
from tests.conftest import Q0_PAPER


def _tracking(problem, T):
    ro = problem.rollout(T, record=True)
    assert not ro.diverged
    e = ro.z - ro.z_d
    mask = problem.task.position_mask
    return np.abs(e[:, mask]).max(), np.abs(e[:, ~mask]).max(), ro


def test_planar3_tracks_a_slow_reference(planar3, backend):
    """Eq. 2 damps the absolute velocity (-Kd z_dot), so on a slow motion the end effector
    lags the reference by about (Kd / Kp) |z_dot|; the lag halves when the motion is twice
    as slow, and the goal is reached exactly."""
    q0 = planar3.q_from_dofs(Q0_PAPER)
    start = planar3.frame_pose(q0)
    task = TaskSpace.create(["x", "y", "rz"], start.rotation)
    goal = task.goal_pose([-1.2, 0.78, 2.618], start)
    problem = PlanningProblem(planar3, task, Gains.create(200, 30, 3), q0, goal, order=5,
                              settings=SimulationSettings(settle=1.5), backend=backend)
    lag = []
    for T in (8.0, 16.0):
        pos, rot, ro = _tracking(problem, T)
        speed = np.linalg.norm(np.diff(ro.z_d[:, :2], axis=0), axis=1).max() / np.diff(ro.t)[0]
        predicted = 30.0 / 200.0 * speed
        assert 0.6 * predicted < pos < 1.3 * predicted
        assert rot < 0.15 * np.abs(np.diff(ro.z_d[:, 2])).max() / np.diff(ro.t)[0] + 1e-3
        assert ro.final_position_error < 1e-3 and ro.final_orientation_error < 1e-3
        lag.append(pos)
    assert 1.7 < lag[0] / lag[1] < 2.3


@pytest.fixture(scope="module")
def ur5():
    src = resolve_robot("ur5")
    return RobotModel.from_urdf(src.urdf, package_dirs=src.package_dirs)


def test_six_dof_arm_tracks_a_slow_reference_with_gravity(ur5, backend):
    q0 = ur5.q_from_dofs([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    goal = ur5.frame_pose(ur5.q_from_dofs([0.6, -1.0, 1.2, -1.6, -1.2, 0.4]))
    start = ur5.frame_pose(q0)
    task = TaskSpace.create(["x", "y", "z", "rx", "ry", "rz"], start.rotation)
    gains = Gains.create([1000] * 3 + [50] * 3, [100] * 3 + [2] * 3, 6)
    problem = PlanningProblem(ur5, task, gains, q0, goal, order=5,
                              settings=SimulationSettings(settle=0.5), backend=backend)
    pos, rot, ro = _tracking(problem, 4.0)
    assert pos < 0.03 and rot < 0.02
    assert ro.final_position_error < 1e-3 and ro.final_orientation_error < 1e-3
    # gravity compensation holds the arm still at the start: no drift in the first tick
    np.testing.assert_allclose(ro.v[1], 0.0, atol=1e-6)


def test_diverging_redundant_arm_is_flagged_not_raised(backend):
    """Null-space damping needs J^+; a blown-up Jacobian must give a diverged run (an
    infeasible individual), not an SVD error, on single and lockstep runs."""
    from planner import build as config
    from planner.model.registry import robot_layer

    spec = spec_config.merge(
        spec_config.load_toml(spec_config.task_file("panda")), robot_layer("panda"),
        {"controller.kp": 1e7, "controller.kd": 1e5,
                         "simulation.backend": backend})
    plan = config.build(spec)
    assert plan.problem.controller.redundant
    assert plan.problem.rollout(1.0).diverged
    evaluations = Evaluator(plan.problem).evaluate_many([1.1, 1.7])
    assert all(e.feasibility.diverged and not e.feasible for e in evaluations)


def test_right_inverse_is_the_pseudo_inverse_also_near_singularities():
    from planner.control.common import null_component, right_inverse

    rng = np.random.default_rng(3)
    J = rng.normal(size=(40, 6, 7))
    J[1, 5] = J[1, 4]  # rank 5: the SVD branch
    J[2, 5] = J[2, 4] + 1e-9  # nearly rank 5: the SVD branch too
    J[3, 2, 2] = np.nan  # a diverged run: NaN, not an exception
    X, V = rng.normal(size=(40, 6)), rng.normal(size=(40, 7))
    got = right_inverse(J, X)
    assert np.isnan(got[3]).all()
    ok = np.arange(40) != 3
    want = np.matmul(np.linalg.pinv(J[ok]), X[ok][:, :, None])[:, :, 0]
    np.testing.assert_allclose(got[ok], want, rtol=0, atol=1e-10 * np.abs(want).max())
    ok[2] = False  # sigma_min ~ 3e-9: J^+ ~ 1e9, the projector only to about 1e-7
    N = np.eye(7) - np.matmul(np.linalg.pinv(J[ok]), J[ok])
    np.testing.assert_allclose(null_component(J[ok], V[ok]),
                               np.matmul(N, V[ok][:, :, None])[:, :, 0], rtol=0, atol=1e-10)
    # the null-space part does not move the task
    assert np.abs(np.matmul(J[ok], null_component(J[ok], V[ok])[:, :, None])).max() < 1e-9
