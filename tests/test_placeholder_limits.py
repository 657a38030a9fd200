"""A note when every joint has the same URDF limit (issue 22): a description filled in with
one number, not the actuators' ratings."""

import numpy as np

from planner.build import placeholder_notes
from planner.core.exceptions import render
from planner.model.robot import JointLimits


def _limits(velocity, effort) -> JointLimits:
    n = len(velocity)
    return JointLimits(tuple(f"j{i}" for i in range(n)), np.full(n, -1.0), np.full(n, 1.0),
                       np.array(velocity, float), np.array(effort, float))


def test_equal_limits_on_every_joint_are_noted_per_quantity():
    notes = [render(n, cli=True) for n in placeholder_notes(_limits([10, 10, 10], [300] * 3), {})]
    assert len(notes) == 2
    assert "same velocity limit in the URDF (10 rad/s or m/s)" in notes[0]
    assert "--limit JOINT.velocity=VALUE" in notes[0]
    assert "same effort limit in the URDF (300 N·m or N)" in notes[1]


def test_limits_that_differ_or_that_the_user_gave_are_not_questioned():
    assert placeholder_notes(_limits([3.1, 3.1, 2.6], [150, 150, 28]), {}) == []
    given = {"*": {"velocity": 10.0, "effort": 300.0}}
    assert placeholder_notes(_limits([10, 10, 10], [300] * 3), given) == []


def test_two_joints_are_too_few_to_tell():
    assert placeholder_notes(_limits([5, 5], [1, 1]), {}) == []
