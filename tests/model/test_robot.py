"""Loading URDFs: limits, frames, continuous joints, locking, overrides."""

import numpy as np
import pinocchio as pin
import pytest

from planner.core.exceptions import ConfigError, MissingLimit, UnknownName, URDFError
from planner.model.registry import resolve_robot
from planner.model.robot import RobotModel
from planner.model.task_space import COMPONENTS, infer_components
from tests.conftest import PLANAR3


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
    # the two fingers are the deepest joints: the default frame is the hand's tool point
    default = RobotModel.from_urdf(src.urdf, package_dirs=src.package_dirs)
    assert default.frame_name == "panda_hand_tcp" and default.nv == 7
    # the fingers cannot move the hand frame: locked automatically (at 0, inside limits)
    hand = RobotModel.from_urdf(src.urdf, package_dirs=src.package_dirs, frame="panda_hand")
    fingers = ["panda_finger_joint1", "panda_finger_joint2"]
    assert hand.auto_locked == dict.fromkeys(fingers, 0.0)
    assert hand.nv == 7 and not set(fingers) & set(hand.dof_names)
    robot = RobotModel.from_urdf(src.urdf, package_dirs=src.package_dirs,
                                 locked={n: 0.02 for n in fingers})
    assert robot.nv == 7 and robot.auto_locked == {}
    assert infer_components(robot, robot.q_from_dofs(robot.neutral_dofs())) == COMPONENTS


def test_planar_arm_components_are_inferred(planar3):
    assert infer_components(planar3, planar3.q_from_dofs([0.1, 0.2, 0.3])) == ("x", "y", "rz")


def test_planar_about_y_is_inferred(urdf_factory):
    path = urdf_factory([{"axis": "0 1 0"}, {"axis": "0 1 0"}, {"axis": "0 1 0"}])
    robot = RobotModel.from_urdf(path)
    assert infer_components(robot, robot.q_from_dofs([0.0, 0.0, 0.0])) == ("x", "z", "ry")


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


# ---------------------------------------------------------------- URDF content checks


def _tweak(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("mass", ["nan", "-1", "inf"])
def test_bad_mass_names_the_link(urdf_factory, mass):
    path = _tweak(urdf_factory([{}, {}]), '<mass value="1"/>', f'<mass value="{mass}"/>')
    with pytest.raises(URDFError, match=rf"link 'l1' has mass '{mass}'"):
        RobotModel.from_urdf(path)


def test_zero_mass_last_link_is_refused(urdf_factory):
    path = urdf_factory([{}, {}])
    text = path.read_text()
    last = text.rindex("<inertial>")
    end = text.index("</inertial>", last)
    path.write_text(text[:last] + text[end + len("</inertial>"):])  # l2 without <inertial>
    with pytest.raises(URDFError, match="joint 'j2' moves no mass .*link 'l2'"):
        RobotModel.from_urdf(path)


def test_link_with_two_parents_is_a_closed_loop(urdf_factory):
    loop = ('<joint name="loop" type="fixed"><parent link="base"/><child link="l2"/>'
            '</joint>')
    path = urdf_factory([{}, {}], extra=loop)
    with pytest.raises(URDFError, match="link 'l2' has two parents .*'j2' and 'loop'"):
        RobotModel.from_urdf(path)


def test_mimic_joint_on_the_chain_is_refused_and_lockable(urdf_factory):
    path = _tweak(urdf_factory([{}, {}, {}]), '<joint name="j3" type="revolute">',
                  '<joint name="j3" type="revolute"><mimic joint="j2" multiplier="1"/>')
    with pytest.raises(ConfigError) as exc:
        RobotModel.from_urdf(path)
    assert "joint 'j3' mimics joint 'j2'" in str(exc.value)
    assert "--lock j3=VALUE" in exc.value.cli_message()
    assert RobotModel.from_urdf(path, locked={"j3": 0.0}).nv == 2


def test_every_missing_limit_is_reported_at_once(urdf_factory):
    path = urdf_factory([{"limit": {"lower": -1, "upper": 1, "velocity": 0, "effort": 5}},
                         {"limit": None}, {"limit": {"lower": 0, "upper": 0, "velocity": 1,
                                                     "effort": 0}}])
    with pytest.raises(MissingLimit) as exc:
        RobotModel.from_urdf(path)
    text = exc.value.cli_message()
    assert [p[0] for p in exc.value.problems] == ["j2"] or "j2" in text
    with pytest.raises(MissingLimit) as exc:
        RobotModel.from_urdf(path, limit_overrides={"j2": {"lower": -1, "upper": 1,
                                                           "velocity": 1, "effort": 1}})
    text = exc.value.cli_message()
    for fragment in ("joint 'j1': velocity limit is 0", "joint 'j3': lower and upper limits "
                     "are an empty range [0, 0]", "joint 'j3': effort limit is 0",
                     "--limit j1.velocity=VALUE", "--limit j3.effort=VALUE"):
        assert fragment in text


@pytest.mark.parametrize(
    "joints, expected",
    [
        ([{"axis": "0 0 1"}], ("rz",)),
        ([{"axis": "0 0 1"}, {"axis": "0 0 1"}], ("x", "y")),
        ([{"axis": "0 1 0"}, {"axis": "0 1 0"}], ("x", "z")),
        ([{"type": "prismatic", "axis": "1 0 0"}, {"type": "prismatic", "axis": "0 0 1"}],
         ("x", "z")),
    ],
)
def test_components_of_one_and_two_joint_arms(urdf_factory, joints, expected):
    robot = RobotModel.from_urdf(urdf_factory(joints))
    assert infer_components(robot, robot.q_from_dofs(robot.neutral_dofs())) == expected


def test_a_link_and_a_joint_may_share_a_name(urdf_factory):
    # so100's "gripper" is both a joint and a link: locking it used to fail in Pinocchio
    path = _tweak(urdf_factory([{}, {}, {}]), '<link name="l3">', '<link name="j3">')
    text = path.read_text().replace('<child link="l3"/>', '<child link="j3"/>').replace(
        '<parent link="l3"/>', '<parent link="j3"/>')
    path.write_text(text)
    robot = RobotModel.from_urdf(path, locked={"j3": 0.1}, frame="j3")
    assert robot.nv == 2
    assert robot.model.frames[robot.frame_id].type == pin.FrameType.BODY


def test_a_spatial_arm_with_three_to_five_joints_controls_position(urdf_factory):
    robot = RobotModel.from_urdf(urdf_factory([{"axis": "0 0 1"}, {"axis": "0 1 0"},
                                               {"axis": "0 1 0"}, {"axis": "1 0 0"}]))
    assert infer_components(robot, robot.q_from_dofs(robot.neutral_dofs())) == ("x", "y", "z")


BRANCH = ('<link name="side"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" '
          'iyy="0.01" iyz="0" izz="0.01"/></inertial></link><joint name="side_joint" '
          'type="revolute"><parent link="base"/><child link="side"/><axis xyz="0 0 1"/>'
          '<limit lower="0.5" upper="1.5" velocity="1" effort="10"/></joint>')


def test_a_chain_keeps_the_joints_between_root_and_tip(urdf_factory):
    path = urdf_factory([{}, {}, {}], extra=BRANCH)
    robot = RobotModel.from_urdf(path, chain="base..l2")
    assert robot.dof_names == ("j1", "j2") and robot.frame_name == "l2"
    assert robot.locked == {"j3": 0.0, "side_joint": 1.0}  # mid-range where 0 is outside
    with pytest.raises(ConfigError, match="expected ROOT_LINK..TIP_FRAME"):
        RobotModel.from_urdf(path, chain="base-l2")
    with pytest.raises(ConfigError, match="frame 'l1' is not below link 'l2'"):
        RobotModel.from_urdf(path, chain="l2..l1")


def test_an_srdf_group_names_the_joints(urdf_factory, tmp_path):
    path = urdf_factory([{}, {}, {}], extra=BRANCH)
    srdf = tmp_path / "arm.srdf"
    srdf.write_text('<robot name="test_arm"><group name="arm"><chain base_link="base" '
                    'tip_link="l2"/></group><group name="wrist"><joint name="prefix/j3"/>'
                    '</group><group name="both"><group name="arm"/><group name="wrist"/>'
                    '</group></robot>')
    arm = RobotModel.from_urdf(path, srdf=srdf, group="arm")
    assert arm.dof_names == ("j1", "j2") and arm.frame_name == "l2"
    both = RobotModel.from_urdf(path, srdf=srdf, group="both", frame="tool")
    assert both.dof_names == ("j1", "j2", "j3")
    with pytest.raises(UnknownName, match="unknown group in .* 'hand'.*arm, both, wrist"):
        RobotModel.from_urdf(path, srdf=srdf, group="hand")


def test_frame_pose_is_right_when_threads_call_it_at_once(planar3):
    """The compiled backend's threads assemble their runs with frame_pose() on the shared
    Pinocchio data; another thread must never come between its forward kinematics and
    its read (before the lock, about 1 call in 140 returned the other thread's pose)."""
    import sys
    import threading

    qs = [np.array([0.1, 0.2, 0.3]), np.array([1.0, -0.5, 0.7])]
    want = [planar3.frame_pose(q).translation.copy() for q in qs]
    wrong = [0, 0]

    def work(i):
        for _ in range(5000):
            if not np.array_equal(planar3.frame_pose(qs[i]).translation, want[i]):
                wrong[i] += 1

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    assert wrong == [0, 0]
