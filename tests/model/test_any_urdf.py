"""Arms without a task file, planned the way a new user would (docs/robots.md, "Any
URDF"): the inferences and messages that make it work, and the hand-written example arms
of urdf/examples/ planned end to end."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from planner.api import build_plan
from planner.cli.plan import main
from planner.core.exceptions import ConfigError, MissingLimit
from planner.evaluation.evaluator import Evaluator
from planner.evaluation.tracking import component_overshoot
from planner.model.registry import fixed_base_robots, resolve_robot
from planner.model.robot import RobotModel
from planner.model.task_space import infer_components
from planner.output.result import arrival_warnings
from planner.run import infeasible_advice

EXAMPLES = Path(__file__).resolve().parents[2] / "urdf" / "examples"
FINGERS = (
    '<joint name="finger_a" type="prismatic"><parent link="l{n}"/><child link="fa"/>'
    '<origin xyz="0.25 0 0"/><axis xyz="0 1 0"/>'
    '<limit lower="0" upper="0.04" velocity="0.1" effort="40"/></joint>'
    '<link name="fa"><inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" '
    'iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>'
    '<joint name="finger_b" type="prismatic"><parent link="l{n}"/><child link="fb"/>'
    '<origin xyz="0.25 0 0"/><axis xyz="0 -1 0"/>'
    '<limit lower="0" upper="0.04" velocity="0.1" effort="40"/>'
    '<mimic joint="finger_a"/></joint>'
    '<link name="fb"><inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" '
    'iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>'
)


def _q(robot: RobotModel, dofs) -> np.ndarray:
    return robot.q_from_dofs(np.asarray(dofs, dtype=float))


# --------------------------------------------------------------- the loader table


def test_ur3_is_the_ur3_file_and_the_so_arms_are_fixed_base():
    """example-robot-data-loaders 5.0.0 maps 'ur3' to the UR5 file and flags the SO-100
    and SO-101 table-top arms as free-flyers; resolve_robot corrects both."""
    assert Path(resolve_robot("ur3").urdf).name == "ur3_robot.urdf"
    assert Path(resolve_robot("ur5").urdf).name == "ur5_robot.urdf"
    for name in ("so100", "so101"):
        assert not resolve_robot(name).floating
        assert name in fixed_base_robots()
    assert resolve_robot("talos", allow_floating=True).floating


# ------------------------------------------------------------------ default frame


def test_a_grippers_fingers_leave_the_tool_point_as_the_default_frame(urdf_factory):
    """Two fingers on one palm are the deepest joints; the end effector is the frame on
    the palm that nothing hangs below (the tool), and the fingers (one a mimic) are
    locked because they cannot move it."""
    path = urdf_factory([{}, {"axis": "0 1 0"}, {"axis": "0 1 0"}],
                        extra=FINGERS.format(n=3))
    robot = RobotModel.from_urdf(path)
    assert robot.frame_name == "tool"
    assert robot.auto_locked == {"finger_a": 0.0, "finger_b": 0.0}
    assert robot.dof_names == ("j1", "j2", "j3")


def test_two_tool_points_at_the_same_reach_stay_ambiguous(urdf_factory):
    second = ('<link name="tool2"/><joint name="tool2_joint" type="fixed"><parent link="l3"/>'
              '<child link="tool2"/><origin xyz="0 0.3 0"/></joint>')
    path = urdf_factory([{}, {}, {}], extra=FINGERS.format(n=3) + second)
    with pytest.raises(ConfigError, match="branches of equal depth"):
        RobotModel.from_urdf(path)


def test_example_arm_with_a_mimic_gripper_plans_its_tool_point():
    robot = RobotModel.from_urdf(EXAMPLES / "arm6_gripper.urdf")
    assert robot.frame_name == "tcp" and robot.nv == 6
    assert set(robot.auto_locked) == {"finger_left", "finger_right"}
    assert robot.continuous.sum() == 1  # base_yaw


# ------------------------------------------------------------------ components


def test_scara_and_gantry_control_position_and_heading():
    """Revolute axes along z and one prismatic axis along z (a SCARA's quill, a gantry's
    z axis, with x and y prismatic axes perpendicular to it): x, y, z, rz."""
    for name, dofs in (("scara4", [0.3, 1.2, -0.05, 0.0]), ("gantry4", [0.1, 0.1, -0.05, 0])):
        robot = RobotModel.from_urdf(EXAMPLES / f"{name}.urdf")
        assert infer_components(robot, _q(robot, dofs)) == ("x", "y", "z", "rz")


def test_two_joint_arm_whose_frame_lies_on_the_last_axis_controls_the_heading():
    """double_pendulum_continuous ends at link2's origin, on joint2's axis: its position
    moves with joint1 alone, so (y, z) is singular everywhere; one position component and
    rx have a full-rank Jacobian."""
    src = resolve_robot("double_pendulum_continuous")
    robot = RobotModel.from_urdf(src.urdf, limit_overrides={"*": {"velocity": 5, "effort": 1}})
    q = _q(robot, [0.3, 0.5])
    J = robot.frame_jacobian(q)
    assert np.linalg.matrix_rank(J[[1, 2]]) == 1
    comps = infer_components(robot, q)
    assert comps in (("y", "rx"), ("z", "rx"))
    rows = [("x", "y", "z", "rx", "ry", "rz").index(c) for c in comps]
    assert np.linalg.matrix_rank(J[rows]) == 2


def test_two_joint_arm_with_a_tool_beyond_the_last_joint_keeps_x_and_y(urdf_factory):
    robot = RobotModel.from_urdf(urdf_factory([{"axis": "0 0 1"}, {"axis": "0 0 1"}]))
    assert infer_components(robot, _q(robot, [0.3, 0.8])) == ("x", "y")


# ------------------------------------------------------------------ limits


def test_star_limit_sets_every_joint_and_a_joints_own_value_wins():
    src = resolve_robot("double_pendulum_continuous")
    robot = RobotModel.from_urdf(src.urdf, limit_overrides={
        "*": {"velocity": 5.0, "effort": 1.0}, "joint2": {"effort": 0.5}})
    np.testing.assert_array_equal(robot.limits.velocity, [5.0, 5.0])
    np.testing.assert_array_equal(robot.limits.effort, [1.0, 0.5])


def test_star_limit_fills_missing_limit_tags():
    src = resolve_robot("bravo7_no_ee")
    robot = RobotModel.from_urdf(src.urdf, limit_overrides={
        "*": {"velocity": 0.5, "effort": 9.0}})
    assert np.all(robot.limits.velocity == 0.5) and np.all(robot.limits.effort == 9.0)


def test_every_zero_limit_in_one_line_grouped_per_joint(capsys):
    src = resolve_robot("double_pendulum_continuous")
    with pytest.raises(MissingLimit) as info:
        RobotModel.from_urdf(src.urdf)
    assert [p[0] for p in info.value.problems] == ["joint1", "joint1", "joint2", "joint2"]
    code = main(["--robot", "double_pendulum_continuous", "--q0", "0.3", "0.5",
                 "--goal-q", "1.2", "1.0"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err == (
        "plan: error: joint 'joint1': velocity and effort limits are 0; joint 'joint2': "
        "velocity and effort limits are 0; give them in the URDF <limit> tags or with "
        "--limit joint1.velocity=VALUE --limit joint1.effort=VALUE --limit "
        "joint2.velocity=VALUE --limit joint2.effort=VALUE (or --limit *.velocity=VALUE "
        "--limit *.effort=VALUE for every joint)"
    )


# ------------------------------------------------------------------ weak gains


def test_gains_lowered_on_a_singular_joint_line_say_so():
    """asr_twodof from elbow +0.5 to elbow -0.4 passes the stretched (singular) arm: the
    task-space inertia of x grows by 1e4 on the line, the rule has to lower omega to about
    1 rad/s, and the note, the no-feasible advice and the weakness name the cause."""
    plan = build_plan("asr_twodof", q0=[0.3, 0.5], goal_q=[1.2, -0.4], controller="jtpd")
    tuning = plan.tuning
    assert tuning.omega.min() < 0.25 * tuning.rule.omega
    weak = tuning.weakness(plan.problem.robot.frame_name)
    assert "passes near a singular configuration" in weak
    assert any("passes near a singular configuration" in n for n in plan.notes)
    slowest = Evaluator(plan.problem).evaluate(plan.search.t_max)
    assert not slowest.feasible
    advice = infeasible_advice(plan, slowest.feasibility)
    assert advice.startswith("the end effector does not settle within")
    assert "singular" in advice


def test_gains_of_a_well_placed_task_have_no_weakness():
    plan = build_plan("asr_twodof", q0=[0.3, 1.2], goal_q=[1.2, 0.6], controller="jtpd")
    assert plan.tuning.weakness(plan.problem.robot.frame_name) is None
    assert plan.tuning.omega.min() == plan.tuning.rule.omega


def test_arrival_bound_by_coupled_task_inertia_is_a_warning():
    """Baxter's gripper sits 0.3 m from the wrist centre: the task-space inertia couples
    position and tilt (correlation 0.9), diagonal gains lose a factor 7 of omega, and the
    fastest feasible motion is bound by the settling, which the warning says, naming the
    coupling and what helps."""
    plan = build_plan("baxter", frame="left_gripper", q0=[0, 0.5, 0, 1.2, 0, 0, 0],
                      goal_q=[0.5, 0.8, 0, 0.75, 0, 0, 0.5], controller="jtpd")
    a, b, corr = plan.tuning.coupling
    assert corr > 0.9
    ev = Evaluator(plan.problem).evaluate(0.925)  # the fastest feasible T_f is 0.918 s
    assert ev.feasible and ev.feasibility.active.quantity.startswith("arrival")
    (warning,) = arrival_warnings(plan, ev.feasibility)
    assert warning.startswith(f"T_f is bound by {ev.feasibility.active.quantity}")
    assert f"couples {a} and {b}" in warning and "wrist centre" in warning


def test_overshoot_of_a_component_that_barely_travels_is_undefined():
    """A travel inside the arrival tolerance (here 1e-6 rad against 0.01 rad) would turn
    rounding into an overshoot of thousands of percent."""
    z = np.array([[0.0, 0.0], [1.1, 2e-6], [1.0, 1e-6]])
    over = component_overshoot(z, np.zeros(2), np.array([1.0, 1e-6]), np.array([5e-3, 1e-2]))
    assert over[0] == pytest.approx(0.1) and math.isnan(over[1])


# ------------------------------------------------------------------ end to end


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, q0, goal_q, joint",
    [
        ("scara4", [0.3, 1.2, -0.05, 0], [1.2, 0.6, -0.15, 1.0], "shoulder"),
        ("gantry4", [0.1, 0.1, -0.05, 0], [0.8, 0.5, -0.3, 1.5], "x_axis"),
        ("arm6_gripper", [0, -0.3, 1.2, 0, 0.6708, 0], [0.6, 0, 1.3, 0, 0.2708, 0.5],
         "base_yaw"),
    ],
)
def test_hand_written_arm_plans_from_a_start_and_a_goal(tmp_path, capsys, name, q0, goal_q,
                                                        joint):
    """Only --q0 and --goal-q: exit 0, a joint limit binds (not arrival), no warning.
    The binding joints were checked by hand: the SCARA's shoulder and the gantry's x axis
    reach their speed limits (the longest strokes). The law is the default one (ctc, no
    task file): the arm's base yaw, 0.6 rad at 2.1 rad/s, binds at T_f 0.557 s (under
    jtpd, which lags, it was the wrist roll)."""
    out = tmp_path / "r.json"
    code = main(["--urdf", str(EXAMPLES / f"{name}.urdf"), "--q0", *map(str, q0),
                 "--goal-q", *map(str, goal_q), "--json", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    result = json.loads(out.read_text())["result"]
    active = result["active"]
    assert active["quantity"] in ("position", "velocity", "effort")
    assert active["joint"] == joint and abs(active["margin"]) < 1e-3
    assert result["warnings"] == []
    assert result["arrival_time"] is not None
