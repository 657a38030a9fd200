"""The IK gives up a seed stuck at a fixed point or a 2-cycle, and so finds exactly what
the plain iteration (every seed run for all its iterations) finds, in fewer steps."""

import numpy as np
import pinocchio as pin
import pytest

from planner import build as config
from planner.core.exceptions import UnreachablePose
from planner.model.ik import solve_ik, starting_points
from tests.conftest import planar3_spec


def plain_ik(robot, task, target, seeds, iterations=300, damping=1e-4, n_random=20, seed=0):
    """The damped least-squares iteration of solve_ik, from the same starts, without any
    early exit."""
    lim = robot.limits
    best, mask = np.inf, task.position_mask
    for x in starting_points(robot, seeds, n_random, seed):
        for _ in range(iterations):
            J = robot.frame_jacobian(robot.q_from_dofs(x))[task.indices]
            pose = robot.base_placement.actInv(robot.data.oMf[robot.frame_id])
            e = task.error(pose, target)
            ep, er = np.linalg.norm(e[mask]), np.linalg.norm(e[~mask])
            if ep < 1e-6 and er < 1e-6:
                return x
            step = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(task.dim), e)
            x = np.clip(x + step, lim.lower, lim.upper)
        best = min(best, ep + er)
    return best


@pytest.fixture(scope="module")
def planar3():
    return config.build(planar3_spec()).problem


def counted(robot, monkeypatch):
    calls = [0]
    jacobian = robot.frame_jacobian

    def frame_jacobian(q):
        calls[0] += 1
        return jacobian(q)

    monkeypatch.setattr(robot, "frame_jacobian", frame_jacobian)
    return calls


def test_the_paper_goal_is_found_as_by_the_plain_iteration_in_fewer_steps(planar3,
                                                                        monkeypatch):
    p = planar3
    q0 = p.robot.dofs_from_q(p.q0)
    want = plain_ik(p.robot, p.task, p.goal, [q0])
    calls = counted(p.robot, monkeypatch)
    got = solve_ik(p.robot, p.task, p.goal, [q0])
    np.testing.assert_array_equal(got, want)
    # the plain iteration takes 906 steps: a seed at a fixed point, one in a 2-cycle
    assert calls[0] < 100


# Unreachable points for planar3 (reach 2.4 m); the last two end their best seed in a
# 2-cycle whose two points miss the target by different amounts.
@pytest.mark.parametrize("x, y", [(4.0, 0.0), (6.0, 0.0), (3.545454545454546, -3.0),
                                  (6.3090909090909095, 1.0)])
def test_an_unreachable_goal_reports_the_plain_iterations_error(planar3, x, y):
    p = planar3
    q0 = p.robot.dofs_from_q(p.q0)
    target = pin.SE3(p.goal.rotation, np.array([x, y, 0.0]))
    want = plain_ik(p.robot, p.task, target, [q0])
    assert np.isscalar(want)
    with pytest.raises(UnreachablePose) as info:
        solve_ik(p.robot, p.task, target, [q0])
    assert info.value.error == want
