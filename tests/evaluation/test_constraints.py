"""The feasibility check catches each kind of limit violation and a failure to arrive."""

import numpy as np
import pytest

from planner.evaluation.constraints import DIVERGED, ArrivalTolerance, evaluate, n_constraints
from planner.model.robot import JointLimits
from planner.sim.types import Rollout

LIMITS = JointLimits(("a", "b"), np.array([-1.0, -2.0]), np.array([1.0, 2.0]),
                     np.array([3.0, 4.0]), np.array([10.0, 20.0]))
TOL = ArrivalTolerance(position=1e-3, orientation=1e-2, velocity=1e-2)


def _rollout(**changes):
    n = 101
    t = np.linspace(0, 1, n)
    q = np.stack([0.5 * np.sin(3 * t), -np.sin(2 * t)], axis=1)
    v = np.stack([1.5 * np.cos(3 * t), -2 * np.cos(2 * t)], axis=1) * (1 - t[:, None])
    tau = np.stack([5 * np.sin(t), 10 * np.cos(t)], axis=1)
    fields = dict(t=t, q=q, v=v, tau=tau, duration=0.8, final_position_error=2e-4,
                  final_orientation_error=1e-3)
    fields.update(changes)
    return Rollout(**fields)


def test_nominal_motion_is_feasible():
    f = evaluate(_rollout(), LIMITS, TOL, has_orientation=True)
    assert f.feasible
    assert len(f.g) == n_constraints(2)
    assert all(m.margin >= 0 for m in f.margins)


@pytest.mark.parametrize(
    "quantity, column, joint",
    [("position", "q", 1), ("velocity", "v", 0), ("effort", "tau", 1)],
)
def test_each_limit_kind_is_caught(quantity, column, joint):
    ro = _rollout()
    arr = getattr(ro, column).copy()
    limit = {"q": LIMITS.upper, "v": LIMITS.velocity, "tau": LIMITS.effort}[column][joint]
    arr[37, joint] = -1.05 * limit if column != "q" else 1.05 * limit
    f = evaluate(_rollout(**{column: arr}), LIMITS, TOL, has_orientation=True)
    assert not f.feasible
    worst = f.violated[0]
    assert (worst.joint, worst.quantity) == (LIMITS.names[joint], quantity)
    assert worst.time == pytest.approx(ro.t[37])
    assert worst.margin < 0


def test_lower_position_limit_is_caught():
    ro = _rollout()
    q = ro.q.copy()
    q[80, 0] = -1.2
    f = evaluate(_rollout(q=q), LIMITS, TOL, has_orientation=True)
    worst = f.violated[0]
    assert (worst.joint, worst.quantity, worst.limit) == ("a", "position", -1.0)
    assert worst.g == pytest.approx(0.2 / 2.0)


@pytest.mark.parametrize(
    "change, quantity",
    [
        ({"final_position_error": 5e-3}, "arrival_position"),
        ({"final_orientation_error": 0.2}, "arrival_orientation"),
    ],
)
def test_failure_to_arrive_is_caught(change, quantity):
    f = evaluate(_rollout(**change), LIMITS, TOL, has_orientation=True)
    assert not f.feasible
    assert f.violated[0].quantity == quantity


def test_still_moving_at_the_end_is_not_arrival():
    ro = _rollout()
    v = ro.v.copy()
    v[-1, 1] = 0.5
    f = evaluate(_rollout(v=v), LIMITS, TOL, has_orientation=True)
    assert [m.quantity for m in f.violated] == ["arrival_rest"]


def test_orientation_ignored_without_orientation_components():
    f = evaluate(_rollout(final_orientation_error=1.0), LIMITS, TOL, has_orientation=False)
    assert f.feasible


def test_diverged_rollout_is_infeasible_and_ranked_worst():
    bad = np.full((3, 2), np.nan)
    f = evaluate(_rollout(t=np.arange(3.0), q=bad, v=bad, tau=bad, diverged=True),
                 LIMITS, TOL, has_orientation=True)
    assert not f.feasible and f.diverged
    assert np.all(f.g == DIVERGED)
    assert "diverged" in f.describe_violation()


def test_continuous_joint_has_no_position_constraint():
    lim = JointLimits(("c",), np.array([-np.inf]), np.array([np.inf]), np.array([3.0]),
                      np.array([10.0]))
    ro = _rollout(q=np.full((101, 1), 50.0), v=np.zeros((101, 1)), tau=np.ones((101, 1)))
    f = evaluate(ro, lim, TOL, has_orientation=False)
    assert f.feasible
    assert "position" not in {m.quantity for m in f.margins}


def test_a_joint_past_its_position_limit_is_named_beside_the_worst_violation():
    import numpy as np

    from planner.core.exceptions import render
    from planner.evaluation.constraints import Feasibility, Margin

    rest = Margin("end_effector", "arrival_rest", 3.0, 0.05, 4.2, 59.0)  # worst by far
    wrist = Margin("a6", "position", 8.65, 6.11, 2.5, 0.2)
    fine = Margin("a1", "velocity", 1.0, 2.0, 0.3, -0.5)
    f = Feasibility((fine, wrist, rest), np.array([-0.5, 0.2, 59.0]), False)
    text = render(f.describe_violation(), cli=True)
    assert text.startswith("arrival_rest: the end effector did not arrive")
    assert "joint 'a6' left its position limit (8.65 against 6.11 at t = 2.500 s)" in text
    assert "a1" not in text
