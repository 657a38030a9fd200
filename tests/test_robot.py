"""Loading URDFs: limits, frames, continuous joints, locking, overrides."""

import numpy as np
import pytest

from planner.exceptions import ConfigError, MissingLimit, UnknownName
from planner.robot import RobotModel
from planner.robots import resolve_robot
from planner.task_space import COMPONENTS, infer_components

from .conftest import PLANAR3


def test_planar3_limits_follow_table2(planar3):
    lim = planar3.limits
    assert lim.names == ("joint1", "joint2", "joint3")
    np.testing.assert_allclose(lim.lower, [-0.3, -3, -2.7])
    np.testing.assert_allclose(lim.upper, [4, 3, 2.7])
    np.testing.assert_allclose(lim.velocity, 10)
    np.testing.assert_allclose(lim.effort, 25)
    assert planar3.frame_name == "tip"


def test_unknown_frame_lists_valid_frames():
    with pytest.raises(UnknownName) as exc:
        RobotModel.from_urdf(PLANAR3, frame="hand")
    assert "tip" in str(exc.value) and "link3" in str(exc.value)


def test_missing_velocity_limit_names_the_joint(urdf_factory):
    path = urdf_factory([{"limit": {"lower": -1, "upper": 1, "effort": 5, "velocity": 0}}])
    with pytest.raises(MissingLimit) as exc:
        RobotModel.from_urdf(path)
    assert exc.value.joint == "j1" and exc.value.quantity == "velocity"
    assert "--limit j1.velocity=" in exc.value.cli_message()
    assert "limits['j1']['velocity']" in str(exc.value)


def test_override_fixes_missing_limit(urdf_factory):
    path = urdf_factory([{"limit": {"lower": -1, "upper": 1, "effort": 0, "velocity": 2}}])
    robot = RobotModel.from_urdf(path, limit_overrides={"j1": {"effort": 7.5, "upper": 0.5}})
    assert robot.limits.effort[0] == 7.5 and robot.limits.upper[0] == 0.5


def test_revolute_without_limit_tag_needs_all_overrides(urdf_factory):
    path = urdf_factory([{"limit": None}])
    with pytest.raises(MissingLimit):
        RobotModel.from_urdf(path, limit_overrides={"j1": {"effort": 1, "velocity": 1}})
    robot = RobotModel.from_urdf(
        path, limit_overrides={"j1": {"effort": 1, "velocity": 1, "lower": -1, "upper": 1}})
    assert robot.limits.upper[0] == 1


def test_continuous_joints_have_no_position_limit(urdf_factory):
    path = urdf_factory([{"type": "continuous", "limit": {"effort": 5, "velocity": 2}},
                         {"type": "revolute"}])
    robot = RobotModel.from_urdf(path)
    assert (robot.nq, robot.nv) == (3, 2)
    assert not robot.limits.has_position_limit[0] and robot.limits.has_position_limit[1]
    q = robot.q_from_dofs([3.0, 0.5])
    np.testing.assert_allclose(robot.dofs_from_q(q), [3.0, 0.5])


def test_kinova_continuous_joints_load():
    src = resolve_robot("kinova")
    robot = RobotModel.from_urdf(src.urdf, package_dirs=src.package_dirs)
    assert robot.nq > robot.nv
    assert robot.continuous.sum() == robot.nq - robot.nv


def test_panda_fingers_can_be_locked():
    src = resolve_robot("panda")
    with pytest.raises(ConfigError, match="with frame "):
        RobotModel.from_urdf(src.urdf, package_dirs=src.package_dirs)
    full = RobotModel.from_urdf(src.urdf, package_dirs=src.package_dirs, frame="panda_hand")
    fingers = [n for n in full.dof_names if "finger" in n]
    assert fingers
    robot = RobotModel.from_urdf(src.urdf, package_dirs=src.package_dirs,
                                 locked={n: 0.02 for n in fingers})
    assert robot.nv == full.nv - len(fingers) == 7
    assert infer_components(robot, robot.q_from_dofs(robot.neutral_dofs())) == COMPONENTS


def test_planar_arm_components_are_inferred(planar3):
    assert infer_components(planar3, planar3.q_from_dofs([0.1, 0.2, 0.3])) == ("x", "y", "rz")


def test_planar_about_y_is_inferred(urdf_factory):
    path = urdf_factory([{"axis": "0 1 0"}, {"axis": "0 1 0"}])
    robot = RobotModel.from_urdf(path)
    assert infer_components(robot, robot.q_from_dofs([0.0, 0.0])) == ("x", "z", "ry")


def test_spatial_arm_with_few_joints_needs_components(urdf_factory):
    path = urdf_factory([{"axis": "0 0 1"}, {"axis": "0 1 0"}])
    robot = RobotModel.from_urdf(path)
    with pytest.raises(ConfigError, match="give components, "):
        infer_components(robot, robot.q_from_dofs([0.0, 0.0]))


def test_base_frame_must_be_fixed(planar3):
    with pytest.raises(ConfigError, match="fixed to the world"):
        RobotModel.from_urdf(PLANAR3, base_frame="link2")
    robot = RobotModel.from_urdf(PLANAR3, base_frame="base_link")
    q = robot.q_from_dofs([0.1, 0.2, 0.3])
    np.testing.assert_allclose(robot.frame_pose(q).translation,
                               planar3.frame_pose(q).translation)
