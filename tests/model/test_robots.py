"""Robots by name and their default tasks (planner/tasks/<robot>.toml)."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from planner import build as config
from planner import build_plan
from planner.control.gains import damping_mode
from planner.core.exceptions import FloatingBaseError, UnknownName
from planner.evaluation.evaluator import Evaluator
from planner.model.registry import (
    available_robots,
    fixed_base_robots,
    resolve_robot,
    robot_layer,
    robots_with_default_task,
)
from planner.search.plan import Plan
from planner.spec import config as spec_config
from planner.suite import SUITE

PLANNED = [n for n in SUITE if spec_config.task_file(n) is not None]
SPATIAL = [n for n in PLANNED if n != "planar3"]
EXPECTED_DOF = {"planar3": 3, "ur5": 6, "ur10": 6, "panda": 7, "kinova": 6, "xarm7": 7,
                "z1": 6, "talos_arm": 6}


@pytest.fixture(scope="module")
def plans() -> dict[str, Plan]:
    return {name: build_plan(name) for name in PLANNED}


def test_the_suite_has_a_task_for_every_plannable_robot():
    assert set(PLANNED) == set(EXPECTED_DOF)
    assert set(PLANNED) <= set(robots_with_default_task())
    assert {"double_pendulum", "talos"} <= set(SUITE) - set(PLANNED)


@pytest.mark.parametrize("name", PLANNED)
def test_default_task_loads_starts_within_limits_and_reaches_its_goal(plans, name):
    plan = plans[name]
    robot = plan.problem.robot
    lim = robot.limits
    assert robot.nv == EXPECTED_DOF[name]
    assert np.all(plan.q0_dofs >= lim.lower) and np.all(plan.q0_dofs <= lim.upper)
    assert np.all(plan.goal_q_dofs >= lim.lower) and np.all(plan.goal_q_dofs <= lim.upper)
    # The goal pose is the forward kinematics of a configuration within the limits.
    reached = robot.frame_pose(robot.q_from_dofs(plan.goal_q_dofs))
    assert np.linalg.norm(reached.translation - plan.problem.goal.translation) < 1e-6
    assert np.linalg.norm(pin.log3(reached.rotation @ plan.problem.goal.rotation.T)) < 1e-6
    # A real motion, not a goal at the start.
    assert np.linalg.norm(plan.problem.goal.translation - plan.problem.start.translation) > 0.1
    if name in SPATIAL:
        assert plan.problem.task.components == ("x", "y", "z", "rx", "ry", "rz")


def test_locked_grippers_and_continuous_joints(plans):
    panda = plans["panda"].problem.robot
    assert set(panda.locked) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert not any("finger" in n for n in panda.dof_names)
    kinova = plans["kinova"].problem.robot
    assert kinova.nq == kinova.nv + 3 and kinova.continuous.sum() == 3
    for name, joint in (("z1", "jointGripper"), ("talos_arm", "gripper_left_joint")):
        robot = plans[name].problem.robot
        assert joint in robot.locked and joint not in robot.dof_names


@pytest.mark.parametrize("name", SPATIAL)
def test_gains_stay_inside_the_damping_budget_of_the_controller_rate(plans, name):
    """Semi-implicit Euler with the torque held for h = 1 / rate damps the mode of
    M^-1 (J^T Kd J + d N) with eigenvalue l by the factor 1 - h l per tick: it diverges
    for h l > 2 and chatters for h l > 1. The task files keep h l <= 0.8 along the joint
    line from q0 to goal_q (docs/robots.md; the figure is checked against forward
    dynamics in tests/control/test_tune_gains.py)."""
    plan = plans[name]
    p = plan.problem
    mode = damping_mode(p.robot, p.task, plan.q0_dofs, plan.goal_q_dofs, p.settings.rate,
                        p.gains.kd, p.gains.null_damping)
    assert 0.1 < mode.hl <= 0.8


@pytest.mark.parametrize("name", ["panda", "xarm7"])
def test_redundant_arms_need_their_null_space_damping(plans, name):
    """A 7-DOF arm under a 6-D task has a self-motion the task controller does not damp:
    without null-space damping it is still moving after the settle time even on the
    slowest motion; with the task file's damping it comes to rest."""
    plan = plans[name]
    p = plan.problem
    assert p.controller.redundant and p.gains.null_damping > 0
    t_max = plan.search.t_max
    damped = p.rollout(t_max)
    assert np.abs(damped.v[-1]).max() < 0.1 * p.arrival.velocity
    spec = dict(plan.spec, **{"controller.null_damping": 0.0})
    undamped_problem = config.build(spec, robot=p.robot).problem
    undamped = undamped_problem.rollout(t_max)
    assert np.abs(undamped.v[-1]).max() > p.arrival.velocity
    assert undamped.final_position_error < p.arrival.position  # the hand did arrive


@pytest.mark.parametrize("name", PLANNED)
def test_a_feasible_motion_time_exists_in_the_search_interval(plans, name):
    """The slowest motion of the interval keeps every limit and arrives (so the GA has a
    feasible region) and the fastest one does not (t_min lies below the minimum T_f)."""
    plan = plans[name]
    slow = Evaluator(plan.problem).evaluate(plan.search.t_max)
    assert slow.feasible, slow.feasibility.describe_violation()
    fast = Evaluator(plan.problem).evaluate(plan.search.t_min)
    assert not fast.feasible


def _mesh_uris(urdf: str) -> set[str]:
    root = ET.parse(urdf).getroot()
    return {m.get("filename") for m in root.iter("mesh")}


def _resolve(uri: str, package_dirs: list[str], urdf: str) -> Path | None:
    match = re.match(r"package://(.+)", uri)
    candidates = [Path(d) / match.group(1) for d in package_dirs] if match else [
        Path(urdf).parent / uri]
    return next((c for c in candidates if c.is_file()), None)


@pytest.mark.parametrize("name", SPATIAL)
def test_every_mesh_of_the_urdf_is_found_in_the_package_dirs(name):
    source = resolve_robot(name)
    uris = _mesh_uris(source.urdf)
    assert uris, "example-robot-data arms have meshes"
    missing = [u for u in uris if _resolve(u, source.package_dirs, source.urdf) is None]
    assert not missing


def test_unknown_robot_lists_the_valid_names():
    with pytest.raises(UnknownName) as err:
        resolve_robot("ur6")
    assert "ur5" in err.value.valid and "planar3" in err.value.valid
    assert err.value.valid == available_robots()


def test_floating_base_robot_is_refused_with_fixed_base_alternatives():
    with pytest.raises(FloatingBaseError) as err:
        resolve_robot("talos")
    assert err.value.robot == "talos"
    assert err.value.valid == robots_with_default_task()
    assert "talos_arm" in err.value.valid and "talos" not in err.value.valid
    assert resolve_robot("talos", allow_floating=True).floating
    assert set(fixed_base_robots()) >= set(PLANNED)


def test_robot_layer_points_at_existing_files():
    layer = robot_layer("ur5")
    assert layer["robot.name"] == "ur5"
    assert Path(layer["robot.urdf"]).is_file()
    assert all(Path(d).is_dir() for d in layer["robot.package_dirs"])
    assert robot_layer("planar3")["robot.urdf"].endswith("urdf/planar3.urdf")
