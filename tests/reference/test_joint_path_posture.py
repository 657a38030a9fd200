"""The joint path of a joint-space law resolves the free joints toward the goal
configuration the user gave (issue 22, item 5; planner.reference.topp.joint_path with a
posture): it still follows the straight line in the controlled components, and it ends
at --goal-q, so the components the task leaves out are reached too."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from planner import build_plan
from planner.core.exceptions import render
from planner.output.result import goal_warnings
from planner.reference.topp import joint_path
from tests.conftest import ROOT

PALLETISER = str(ROOT / "urdf" / "examples" / "palletiser4.urdf")
Q0, GOAL = [0.0, 0.3, 0.2, 0.0], [1.2, 0.6, -0.2, 1.0]  # 4 joints, x, y, z inferred
TINY = {"population": 4, "generations": 1, "elites": 1}


@pytest.fixture(scope="module")
def ctc_plan():
    return build_plan(PALLETISER, q0=Q0, goal_q=GOAL, **TINY)


def _pose(robot, dofs) -> pin.SE3:
    return robot.frame_pose(robot.q_from_dofs(np.asarray(dofs, dtype=float)))


def test_the_default_law_gets_the_goal_configuration_as_posture(ctc_plan):
    p = ctc_plan.problem
    assert p.controller_law == "ctc" and list(p.task.components) == ["x", "y", "z"]
    np.testing.assert_array_equal(p.posture, GOAL)
    notes = [render(n, cli=True) for n in ctc_plan.notes]
    assert any("toward the joint line from --q0 to --goal-q" in n for n in notes)


def test_the_posture_path_ends_at_the_goal_configuration(ctc_plan):
    path = ctc_plan.problem.controller.path
    np.testing.assert_allclose(path.q[0], Q0, atol=1e-12)
    np.testing.assert_allclose(path.q[-1], GOAL, atol=1e-8)
    robot = ctc_plan.problem.robot
    end, goal = _pose(robot, path.q[-1]), _pose(robot, GOAL)
    assert np.linalg.norm(pin.log3(goal.rotation.T @ end.rotation)) < 1e-8


def test_the_posture_path_still_follows_the_straight_line(ctc_plan):
    p = ctc_plan.problem
    path = p.controller.path
    start, goal = p.start.translation, p.goal.translation
    assert path.residual < 1e-9
    for k in range(0, len(path.s), 50):
        on_line = start + path.s[k] * (goal - start)
        assert np.linalg.norm(_pose(p.robot, path.q[k]).translation - on_line) < 1e-9


def test_the_posture_path_is_continuous(ctc_plan):
    """No jump between grid points: each step is of the order of the joint line's."""
    path = ctc_plan.problem.controller.path
    steps = np.abs(np.diff(path.q, axis=0)).max(axis=0)
    line_step = np.abs(np.subtract(GOAL, Q0)) / (len(path.s) - 1)
    assert np.all(steps < 5.0 * line_step + 1e-9), (steps, line_step)


def test_without_posture_the_minimum_norm_path_leaves_the_flange_yaw(ctc_plan):
    """The null-space term is what reaches the goal: minimum-norm steps never turn the
    flange yaw (it does not move x, y, z), so that path ends 1 rad from --goal-q."""
    plain = replace(ctc_plan.problem, posture=None)
    path = joint_path(plain)
    assert abs(path.q[-1][3] - Q0[3]) < 1e-9
    assert abs(path.q[-1][3] - GOAL[3]) > 0.99


def test_the_ctc_motion_reaches_the_goal_orientation(ctc_plan):
    p = ctc_plan.problem
    rollout = p.rollout(2.0)
    assert not rollout.diverged
    np.testing.assert_allclose(p.robot.dofs_from_q(rollout.q[-1:])[0], GOAL, atol=1e-4)
    assert goal_warnings(ctc_plan, rollout) == []


@pytest.mark.parametrize("options", [
    {"controller": "osc"},  # a task-space law keeps its own redundancy resolution
    {"controller": "jtpd"},
    {"components": "x,y,z,rz"},  # no joint left free
])
def test_no_posture_where_nothing_is_resolved_by_the_joint_path(options):
    plan = build_plan(PALLETISER, q0=Q0, goal_q=GOAL, **options, **TINY)
    assert plan.problem.posture is None
    assert not any("toward the joint line" in n for n in plan.notes)


def test_a_goal_pose_gives_no_posture():
    """--goal names the controlled components only: there is no goal configuration."""
    plan = build_plan(PALLETISER, q0=Q0, goal=[0.5, 0.4, 0.5], components="x,y,z",
                      controller="ctc", **TINY)
    assert plan.problem.posture is None
