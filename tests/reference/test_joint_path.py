"""The joint-space move (``path = "joint"``): the straight joint path, the joint reference
the joint laws track and the end-effector image the task-space laws track, against
finite differences and forward kinematics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planner.api import build_plan
from planner.core.exceptions import ConfigError
from planner.evaluation.problem import PlanningProblem
from planner.reference.topp import straight_joint_path

DT = 1e-3


def joint_plan(controller: str, timing: str = "poly", **extra):
    return build_plan("planar3", path="joint", controller=controller, timing=timing, **extra)


def shape(problem) -> tuple:
    return (0.05,) if problem.timing == "topp" else ()


@pytest.mark.parametrize("timing", ["poly", "topp"])
def test_the_joint_reference_moves_along_goal_minus_q0_at_every_tick(timing):
    problem = joint_plan("ctc", timing).problem
    ref = problem.reference(1.3, shape(problem))
    n = int(1.6 / DT)
    feed = problem.controller.feed(ref, DT, n)
    model = problem.robot.model
    d = pin.difference(model, problem.q0, problem.goal_q)
    unit = d / np.linalg.norm(d)
    e = np.array([pin.difference(model, problem.q0, q) for q in feed["q_d"]])
    along = e @ unit
    across = e - along[:, None] * unit
    assert np.max(np.abs(across)) < 1e-12
    assert along[0] == pytest.approx(0.0, abs=1e-14)
    assert along[-1] == pytest.approx(np.linalg.norm(d), abs=1e-12)  # held at the goal
    assert np.all(np.diff(along) >= -1e-12)  # rest to rest, never back


@pytest.mark.parametrize("timing", ["poly", "topp"])
def test_the_joint_rates_are_the_finite_differences_of_the_joint_reference(timing):
    problem = joint_plan("ctc", timing).problem
    ref = problem.reference(1.3, shape(problem))
    h = 1e-4
    n = int(1.3 / h)
    feed = problem.controller.feed(ref, h, n)
    x = problem.robot.dofs_from_q(feed["q_d"])
    v_fd = (x[2:] - x[:-2]) / (2 * h)
    a_fd = (feed["qd_d"][2:] - feed["qd_d"][:-2]) / (2 * h)
    scale_v = np.max(np.abs(feed["qd_d"]))
    scale_a = np.max(np.abs(feed["qdd_d"]))
    assert np.max(np.abs(v_fd - feed["qd_d"][1:-1])) < 1e-5 * scale_v
    assert np.max(np.abs(a_fd - feed["qdd_d"][1:-1])) < 1e-3 * scale_a


@pytest.mark.parametrize("timing", ["poly", "topp"])
def test_the_image_rates_are_the_finite_differences_of_the_image(timing):
    problem = joint_plan("osc", timing, goal_q=[1.6, 2.2, -1.2]).problem
    line = problem.reference(1.3, shape(problem)).line
    h = 3e-5  # central differences: truncation h^2 |z'''| / 6 well below the 1e-6 asked
    t = np.linspace(0.05, 1.25, 41)
    z, zp, zm = line.evaluate(t), line.evaluate(t + h), line.evaluate(t - h)
    vel, acc = line.evaluate(t, 1), line.evaluate(t, 2)
    assert np.max(np.abs((zp[:, :3] - zm[:, :3]) / (2 * h) - vel[:, :3])) < 1e-6
    task = problem.task
    for k in range(len(t)):  # angular velocity from the rotations on either side
        Rp = task.rotation_from_chart(zp[k, 3:])
        Rm = task.rotation_from_chart(zm[k, 3:])
        omega = pin.log3(Rp @ Rm.T) / (2 * h)
        assert np.allclose(omega, vel[k, 3:], atol=1e-6)
    acc_fd = (line.evaluate(t + h, 1) - line.evaluate(t - h, 1)) / (2 * h)
    assert np.max(np.abs(acc_fd - acc)) < 1e-4 * np.max(np.abs(acc))
    assert np.allclose(z[:, 3:], line.evaluate(t)[:, 3:])


def test_forward_kinematics_of_the_joint_path_is_the_image_between_grid_points():
    for robot_name in ("planar3", "ur5"):
        problem = build_plan(robot_name, path="joint", controller="osc").problem
        image, robot, task = problem.joint_image, problem.robot, problem.task
        s = np.random.default_rng(3).uniform(0.0, 1.0, 25)
        z = image.at(s, "z")
        for k, sk in enumerate(s):
            pose = robot.frame_pose(robot.q_from_dofs(image.path(sk)))
            assert np.allclose(pose.translation, z[k, :3], atol=1e-9)
            R = task.rotation_from_chart(z[k, 3:])
            assert np.linalg.norm(pin.log3(R @ pose.rotation.T)) < 1e-8
        q = robot.q_from_dofs(image.path(0.37))  # velocity per unit s: J d
        J = robot.frame_jacobian(q)
        assert np.allclose(image.at(0.37, "V")[0], J @ image.path(0.37, 1), atol=1e-9)


def test_a_continuous_joint_takes_the_short_way_round(urdf_factory):
    path = urdf_factory([{"type": "continuous", "limit": {"velocity": 3, "effort": 50}},
                         {"axis": "0 0 1"}])
    plan = build_plan(str(path), q0=[3.0, 0.2], goal_q=[-3.0, 0.5], path="joint",
                      controller="jpd", limits={"*": {"effort": 50}})
    p = plan.problem
    assert p.robot.nq == 3 and p.robot.nv == 2
    jp = straight_joint_path(p.robot, p.q0, p.goal_q, 11)
    assert jp(0.0, 1)[0] == pytest.approx(2 * np.pi - 6.0)  # through pi, not through 0
    feed = p.controller.feed(p.reference(1.0), 0.01, 120)
    angles = np.unwrap(p.robot.dofs_from_q(feed["q_d"])[:, 0])
    assert angles[0] == pytest.approx(3.0) and angles[-1] == pytest.approx(2 * np.pi - 3.0)
    assert np.all(np.diff(angles) >= 0.0)


def test_a_joint_path_without_a_goal_configuration_is_refused():
    plan = joint_plan("ctc")
    p = plan.problem
    with pytest.raises(ConfigError, match="path joint needs the goal configuration"):
        PlanningProblem(p.robot, p.task, p.gains, p.q0, p.goal, controller_law="ctc",
                        path="joint", goal_q=None)


def test_a_joint_path_with_moving_boundary_rates_is_refused():
    with pytest.raises(ConfigError, match="path joint is rest to rest; drop (--)?vf"):
        joint_plan("osc", vf=[0.1, 0.0, 0.0])


# ---------------------------------------------------------------- joint sequences

THROUGH = """
[[segment]]
goal_q = [0.5, -1.5, 1.5, -1.5708, -1.2, 0.0]
path = "joint"
stop = {stop}
[[segment]]
goal_q = [1.0, -1.0, 1.0, -1.5708, -1.5708, 0.5]
path = "joint"
"""


def sequence_plan(tmp_path, stop: str, controller: str):
    f = tmp_path / "seq.toml"
    f.write_text(THROUGH.format(stop=stop))
    return build_plan("ur5", config=str(f), controller=controller)


def test_the_joint_velocity_is_continuous_through_a_pass_through_waypoint(tmp_path):
    p = sequence_plan(tmp_path, "false", "ctc").problem
    ref = p.reference(1.0, (1.0,))
    t1 = ref.line.starts[1]
    h = 1e-9
    feed = p.controller.feed(ref, h, 2)  # ticks 0 and h: only the shape of the call
    assert set(feed) == {"q_d", "qd_d", "qdd_d"}
    motion = ref.line
    for d in (1, 2):
        before, after = motion.joints(t1 - h, d)[0], motion.joints(t1 + h, d)[0]
        assert np.allclose(before, after, atol=1e-6), d
    v = motion.joints(t1, 1)[0]
    assert np.linalg.norm(v) > 0.1  # it passes through, it does not stop
    assert np.allclose(motion.joints(motion.duration, 1), 0.0)  # the last one stops
    # the controller's feed is that motion at its ticks
    dt = 1e-3
    feed = p.controller.feed(ref, dt, 1200)
    k = int(t1 / dt)
    assert np.allclose(feed["qd_d"][k], motion.joints(k * dt, 1)[0])
    assert np.allclose(feed["qd_d"][1000:], 0.0)


def test_a_joint_segment_that_stops_is_straight_in_joint_space(tmp_path):
    p = sequence_plan(tmp_path, "true", "jpd").problem
    ref = p.reference(1.0, (1.0,))
    motion = ref.line
    t = np.linspace(0.0, motion.starts[1], 50)
    e = motion.joints(t) - motion.joints(0.0)
    d = motion.joints(motion.starts[1]) - motion.joints(0.0)
    unit = d[0] / np.linalg.norm(d[0])
    assert np.max(np.abs(e - (e @ unit)[:, None] * unit)) < 1e-12
    assert np.allclose(motion.joints(motion.starts[1], 1), 0.0)  # at rest at the stop
    q1 = p.robot.q_from_dofs(motion.joints(motion.starts[1])[0])
    assert np.allclose(pin.difference(p.robot.model, q1, p.waypoints[0].q), 0.0, atol=1e-12)


def test_the_image_of_a_joint_sequence_is_its_forward_kinematics_with_its_rates(tmp_path):
    p = sequence_plan(tmp_path, "false", "osc").problem
    motion = p.reference(1.0, (1.0,)).line
    robot, h = p.robot, 1e-5
    t = np.linspace(0.02, 0.98, 13)
    z, vel, acc = motion.evaluate(t), motion.evaluate(t, 1), motion.evaluate(t, 2)
    for k, tk in enumerate(t):
        pose = robot.frame_pose(robot.q_from_dofs(motion.joints(tk)[0]))
        assert np.allclose(pose.translation, z[k, :3], atol=1e-12)
        R = p.task.rotation_from_chart(z[k, 3:])
        assert np.linalg.norm(pin.log3(R @ pose.rotation.T)) < 1e-9
    vel_fd = (motion.evaluate(t + h)[:, :3] - motion.evaluate(t - h)[:, :3]) / (2 * h)
    assert np.max(np.abs(vel_fd - vel[:, :3])) < 1e-6
    acc_fd = (motion.evaluate(t + h, 1) - motion.evaluate(t - h, 1)) / (2 * h)
    assert np.max(np.abs(acc_fd - acc)) < 1e-4 * np.max(np.abs(acc))


def test_mixed_line_and_joint_segments_are_refused(tmp_path):
    f = tmp_path / "seq.toml"
    f.write_text(THROUGH.format(stop="true").replace('path = "joint"', 'path = "line"', 1))
    with pytest.raises(ConfigError, match="all line or all joint segments"):
        build_plan("ur5", config=str(f))


def test_a_line_sequence_under_a_joint_law_is_refused():
    with pytest.raises(ConfigError, match="follows joint segments of a sequence only"):
        build_plan("ur5", via=[0.45, 0.45, 0.45], controller="ctc")
