"""Warnings of a plan result that a user must not miss (issue 22, item 4): a "binding"
limit with more than 1 % free, and a goal configuration's pose missed in components the
controller does not control."""

import numpy as np
import pytest

from planner import build_plan
from planner.core.exceptions import render
from planner.evaluation.constraints import Feasibility, Margin
from planner.output.result import SLACK, goal_warnings, slack_warnings
from tests.conftest import ROOT

PALLETISER = ROOT / "urdf" / "examples" / "palletiser4.urdf"
TINY = {"population": 4, "generations": 1, "elites": 1}


def _feasibility(margin: float, quantity: str = "velocity") -> Feasibility:
    loose = Margin("joint1", quantity, 1.0 - margin, 1.0, 0.5, -margin)
    rest = Margin("joint2", "effort", 0.1, 1.0, 0.2, -0.9)
    return Feasibility((loose, rest), np.array([loose.g, rest.g]), False)


@pytest.fixture(scope="module")
def planar3_plan():
    return build_plan("planar3", order=5, **TINY)


@pytest.mark.parametrize("margin", [0.5 * SLACK, SLACK])
def test_a_binding_limit_gives_no_slack_warning(planar3_plan, margin):
    assert slack_warnings(planar3_plan, _feasibility(margin)) == []


def test_a_limit_with_slack_is_named_with_what_binds_instead(planar3_plan):
    (line,) = map(lambda w: render(w, cli=True), slack_warnings(planar3_plan, _feasibility(0.18)))
    assert "joint1 velocity" in line and "18.0 % of it free" in line
    assert "arrival time is least" in line and "--objective reference" in line


def test_an_arrival_bound_plan_is_left_to_the_arrival_warning(planar3_plan):
    assert slack_warnings(planar3_plan, _feasibility(0.3, "arrival_rest")) == []


def test_a_missed_uncontrolled_orientation_is_a_warning():
    # a task-space law: the joint-space ones resolve the free joints toward --goal-q
    # (tests/reference/test_joint_path_posture.py)
    plan = build_plan(str(PALLETISER), q0=[0, 0.3, 0.2, 0], goal_q=[1.2, 0.6, -0.2, 1.0],
                      components="x,y,z", controller="osc", **TINY)
    rollout = plan.problem.rollout(2.0)
    (line,) = map(lambda w: render(w, cli=True), goal_warnings(plan, rollout))
    # the flange yaw is not controlled: it stays at the start's 0 rad, the goal has 1 rad
    assert "--goal-q" in line and "orientation by 1.000 rad" in line
    assert "--components" in line


def test_a_goal_reached_in_every_component_gives_no_warning():
    plan = build_plan(str(PALLETISER), q0=[0, 0.3, 0.2, 0], goal_q=[1.2, 0.6, -0.2, 0.0],
                      components="x,y,z", **TINY)
    assert goal_warnings(plan, plan.problem.rollout(2.0)) == []


def test_a_goal_pose_given_by_components_is_not_second_guessed(planar3_plan):
    rollout = planar3_plan.problem.rollout(2.0)
    assert planar3_plan.spec.get("task.goal_q") is None
    assert goal_warnings(planar3_plan, rollout) == []
    assert np.isfinite(rollout.q).all()
