"""The ``scaled`` arrival tolerances (issue 23 item 1): the lever bounds behind the rest
speed hold on arms with revolute, prismatic and continuous joints, are reached by a
stretched arm, and a plan under the scaled band keeps the end effector at rest in the
standard's sense from its arrival on."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from planner.evaluation.settling import lever_bounds, scaled_tolerance, task_band
from planner.model.robot import RobotModel

ROOT = Path(__file__).resolve().parents[2]
ARMS = [
    ("planar3", None),
    ("ur5", None),
    ("lift6", ROOT / "urdf" / "examples" / "lift6.urdf"),
    ("link2_continuous", ROOT / "urdf" / "examples" / "link2_continuous.urdf"),
    ("gantry4", ROOT / "urdf" / "examples" / "gantry4.urdf"),
]


def _robot(name, path):
    import planner

    return planner.build_plan(name).problem.robot if path is None else RobotModel.from_urdf(
        str(path))


def _frame_velocity(robot, q, v):
    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
    twist = J @ v
    return np.linalg.norm(twist[:3]), np.linalg.norm(twist[3:])


@pytest.mark.parametrize("name, path", ARMS, ids=[a[0] for a in ARMS])
def test_the_lever_bounds_hold_at_random_states(name, path):
    robot = _robot(name, path)
    lin, ang = lever_bounds(robot)
    rng = np.random.default_rng(7)
    model = robot.model
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.pi)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.pi)
    for _ in range(200):
        q = pin.randomConfiguration(model, lo, hi)
        v = rng.normal(size=robot.nv)
        speed, turn = _frame_velocity(robot, q, v)
        assert speed <= lin @ np.abs(v) * (1 + 1e-12) + 1e-15
        assert turn <= ang @ np.abs(v) * (1 + 1e-12) + 1e-15


TELESCOPE = """<robot name="telescope">
  <link name="base"/>
  <link name="boom"><inertial><mass value="2"/><origin xyz="0.25 0 0"/>
    <inertia ixx="0.01" iyy="0.05" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="slide"><inertial><mass value="1"/><origin xyz="0.1 0 0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="swing" type="revolute"><parent link="base"/><child link="boom"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="50"/></joint>
  <joint name="extend" type="prismatic"><parent link="boom"/><child link="slide"/>
    <origin xyz="0.5 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.4" velocity="0.5" effort="100"/></joint>
  <joint name="flange" type="fixed"><parent link="slide"/><child link="tip"/>
    <origin xyz="0.2 0 0"/></joint>
</robot>
"""


def test_a_revolute_joint_before_a_prismatic_one_counts_its_extension(tmp_path):
    path = tmp_path / "telescope.urdf"
    path.write_text(TELESCOPE)
    robot = RobotModel.from_urdf(str(path), frame="tip")
    lin, ang = lever_bounds(robot)
    assert lin == pytest.approx([0.5 + 0.4 + 0.2, 1.0]) and list(ang) == [1.0, 0.0]
    speed, _ = _frame_velocity(robot, np.array([0.3, 0.4]), np.array([1.0, 0.0]))
    assert speed == pytest.approx(lin[0])  # fully extended: the bound is reached


def test_a_stretched_planar_arm_reaches_the_lever_bound():
    robot = _robot("planar3", None)
    lin, _ = lever_bounds(robot)
    q = pin.neutral(robot.model)  # all links along one line
    for i in range(robot.nv):
        v = np.zeros(robot.nv)
        v[i] = 1.0
        speed, _ = _frame_velocity(robot, q, v)
        assert speed == pytest.approx(lin[i], rel=1e-9)
    assert lin[0] > lin[1] > lin[2] > 0.0


def test_the_scaled_tolerances_are_the_band_and_its_rest_speeds():
    import planner

    plan = planner.build_plan("planar3")
    p = plan.problem
    where = SimpleNamespace(robot=p.robot, task=p.task, q0=p.q0, goal=p.goal, start=p.start)
    position, orientation, velocity, rule = scaled_tolerance(where)
    band = task_band(p)
    lin, ang = lever_bounds(p.robot)
    assert (position, orientation) == (band.position, band.orientation)
    assert velocity == pytest.approx(min(band.speed / lin.sum(), band.angular_speed / ang.sum()))
    assert "scaled to the task" in rule


def test_a_plan_under_the_scaled_band_is_at_rest_from_its_arrival_on():
    import planner

    r = planner.plan("planar3", arrival_band="scaled", seed=1)
    p = r.plan.problem
    band = task_band(p)
    assert p.arrival.band == "scaled"
    assert p.arrival.position == band.position
    d = r.to_dict()["inputs"]["arrival"]
    assert d["band"] == "scaled" and d["velocity"] == p.arrival.velocity
    t_arr = r.arrival_time
    assert t_arr is not None
    ro = r.rollout
    robot = p.robot
    for k in np.flatnonzero(ro.t >= t_arr):
        q = robot.q_from_dofs(ro.q[k])
        speed, turn = _frame_velocity(robot, q, ro.v[k])
        assert speed <= band.speed and turn <= band.angular_speed
        e_p, e_r = p.task.split_error(robot.frame_pose(q), p.goal)
        assert e_p <= band.position and e_r <= band.orientation


@pytest.mark.parametrize("given", [{"pos_tol": 0.001}, {"vel_tol": 0.01}])
def test_the_scaled_band_with_a_given_tolerance_is_refused(given):
    import planner
    from planner.core.exceptions import ConfigError

    with pytest.raises(ConfigError, match=f"drop {next(iter(given))}"):
        planner.build_plan("planar3", arrival_band="scaled", **given)
    plan = planner.build_plan("planar3", arrival_band="fixed", **given)  # fixed takes them
    assert plan.problem.arrival.band == "fixed"


def test_the_cli_refuses_it_in_one_line(capsys):
    from planner.cli.plan import main

    code = main(["--robot", "planar3", "--arrival-band", "scaled", "--rot-tol", "0.002"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "drop --rot-tol" in err[0] and "Traceback" not in err[0]
