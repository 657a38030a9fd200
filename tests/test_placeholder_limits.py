"""Placeholder limits (issue 22): a note when every joint has the same URDF limit (a
description filled in with one number, not the actuators' ratings), and exit 2 when no
joint limit binds even at the shortest motion the default search tries
(:func:`planner.run.check_limits_bind`)."""

import numpy as np
import pytest

import planner
from planner import build_plan
from planner.build import placeholder_notes
from planner.core.exceptions import EXIT_BAD_INPUT, PlaceholderLimits, render
from planner.model.robot import JointLimits
from tests.conftest import ROOT, plan_refuses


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


# ---------------------------------------------- nothing binds at the floor: exit 2

SCARA = str(ROOT / "urdf" / "examples" / "scara4.urdf")
Q0, GOAL = [0.3, 1.2, -0.05, 0.0], [1.2, 0.6, -0.15, 1.0]
QUICK = {"population": 6, "generations": 3, "elites": 1}
LOOSE = {"*": {"velocity": 1e3, "effort": 1e5}}


def test_limits_free_at_the_shortest_motion_are_an_input_error():
    """1000 rad/s and 1e5 N·m leave every limit free even at 20 ticks (0.02 s at 1 kHz):
    no lowered interval can end on a limit, so the answer would be the interval's."""
    with pytest.raises(PlaceholderLimits) as caught:
        planner.plan(SCARA, q0=Q0, goal_q=GOAL, limits=LOOSE, **QUICK)
    exc = caught.value
    assert exc.exit_code == EXIT_BAD_INPUT
    assert exc.duration == pytest.approx(0.02) and exc.ticks == 20
    assert [u[0] for u in exc.used] == ["velocity", "effort"]
    for quantity, _joint, fraction, limit, unit, every, given in exc.used:
        assert unit == ("rad/s" if quantity == "velocity" else "N·m")
        assert 0.0 < fraction < 0.99 and every and given  # the '*' of LOOSE
        assert limit == LOOSE["*"][quantity]
    line = exc.cli_message()
    assert "velocity 1000 rad/s (given, every joint)" in line
    assert "--limit JOINT.velocity=VALUE and --limit JOINT.effort=VALUE" in line
    assert "--t-min" in line


def test_the_fraction_named_is_the_peak_of_a_run_at_the_floor():
    """The 'at most N % used' figure is the largest |qdot| / limit of a run at 0.02 s."""
    with pytest.raises(PlaceholderLimits) as caught:
        planner.plan(SCARA, q0=Q0, goal_q=GOAL, limits=LOOSE, **QUICK)
    _, joint, fraction, limit, *_ = caught.value.used[0]
    plan = build_plan(SCARA, q0=Q0, goal_q=GOAL, limits=LOOSE, **QUICK)
    rollout = plan.problem.rollout(0.02)
    k = plan.problem.robot.dof_names.index(joint)
    assert np.abs(rollout.v[:, k]).max() / limit == pytest.approx(fraction, rel=1e-9)
    assert np.abs(rollout.v).max(axis=0).max() / limit == pytest.approx(fraction, rel=1e-9)


def test_urdf_placeholders_exit_2_on_one_line(urdf_factory, capsys):
    limit = {"lower": -2, "upper": 2, "velocity": 1e4, "effort": 1e5}
    urdf = urdf_factory([{"limit": limit}] * 3, name="loose3")
    line = plan_refuses(capsys, ["--urdf", str(urdf), "--q0", "0.2", "0.5", "0.3",
                                 "--goal-q", "0.8", "0.1", "0.6", "--population", "6",
                                 "--generations", "3", "--elites", "1", "--quiet"])
    assert "no joint limit binds even at T_f = 0.02 s" in line
    assert "velocity 10000 rad/s (URDF, every joint)" in line
    assert "effort 100000 N·m (URDF, every joint)" in line


def test_a_given_t_min_keeps_the_interval_and_plans():
    """The opt-out: an interval of the user's own is searched as given (no lowering, no
    check), and the lower-end warning stays."""
    result = planner.plan(SCARA, q0=Q0, goal_q=GOAL, limits=LOOSE, t_min=0.05, **QUICK)
    assert result.plan.search.t_min == 0.05 and result.feasible
    assert any("lower end of the search interval" in w for w in result.warnings)


def test_a_fast_free_floor_run_stops_before_any_search(monkeypatch):
    """The floor run keeps every limit free and arrives before the default interval's
    0.2 s: no search of that interval can bind a limit, so none is run."""
    from planner import run

    def no_search(*args, **kwargs):
        raise AssertionError("a search ran")

    monkeypatch.setattr(run, "_solve_once", no_search)
    plan = build_plan(SCARA, q0=Q0, goal_q=GOAL, limits=LOOSE, **QUICK)
    with pytest.raises(PlaceholderLimits):
        run.solve(plan)
    with pytest.raises(AssertionError, match="a search ran"):  # real limits: searched
        run.solve(build_plan(SCARA, q0=Q0, goal_q=GOAL, **QUICK))
