"""Shared fixtures: the planar3 arm, a small URDF factory, quick plan specs, and the
simulation backends every simulation test runs on."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from planner.model.robot import RobotModel
from planner.sim import kernel as _kernel
from planner.sim.backends import BACKENDS, available_backends
from planner.spec import config as spec_config

ROOT = Path(__file__).resolve().parent.parent
PLANAR3 = ROOT / "urdf" / "planar3.urdf"
Q0_PAPER = [np.pi / 6, np.pi / 12, np.pi / 12]

def python_output(code: str) -> list[str]:
    """The words a child ``python -c code`` prints (it imports this checkout's planner);
    the child must exit 0."""
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=subprocess_env(), check=True).stdout.split()


def subprocess_env(**extra: str) -> dict[str, str]:
    """Environment for a ``python -m planner`` child that imports this checkout's
    ``planner`` (not an editable install elsewhere), whatever its working folder."""
    import os

    env = {**os.environ, **extra}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return env


# A small GA that still finds a feasible plan on planar3 in a few seconds.
QUICK_SEARCH = {
    "search.population": 8,
    "search.generations": 4,
    "search.elites": 2,
    "search.t_min": 1.0,
    "search.t_max": 3.0,
}


# Every concrete backend; one missing here (the compiled kernel not built) is skipped,
# unless PLANNER_REQUIRE_KERNEL is set (CI sets it): then its tests run and fail.
REQUIRE_KERNEL = bool(os.environ.get("PLANNER_REQUIRE_KERNEL"))
_MISSING = f"compiled rollout kernel: {_kernel.why_missing()}"
BACKEND_PARAMS = [
    name if name in available_backends() or REQUIRE_KERNEL
    else pytest.param(name, marks=pytest.mark.skip(reason=_MISSING))
    for name in BACKENDS
    if name != "auto"
]
needs_kernel = pytest.mark.skipif(not (_kernel.available() or REQUIRE_KERNEL), reason=_MISSING)


@pytest.fixture(params=BACKEND_PARAMS)
def backend(request) -> str:
    """The name of each concrete simulation backend in turn (as qpsolvers tests run over
    every available solver)."""
    return request.param


@pytest.fixture(scope="session")
def planar3() -> RobotModel:
    return RobotModel.from_urdf(PLANAR3)


def ur5_problem(settle: float = 1.0, backend: str = "auto"):
    """A UR5 task with stiff 6-D gains, used to compare simulation paths."""
    from planner.control.base import Gains
    from planner.evaluation.problem import PlanningProblem
    from planner.model.registry import resolve_robot
    from planner.model.task_space import TaskSpace
    from planner.sim.types import SimulationSettings

    src = resolve_robot("ur5")
    robot = RobotModel.from_urdf(src.urdf, frame="tool0", package_dirs=src.package_dirs)
    q0 = robot.q_from_dofs([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    goal = robot.frame_pose(robot.q_from_dofs([0.6, -1.0, 1.2, -1.6, -1.2, 0.4]))
    task = TaskSpace.create(["x", "y", "z", "rx", "ry", "rz"], robot.frame_pose(q0).rotation)
    gains = Gains.create([3000, 3000, 3000, 300, 300, 30], [200, 200, 200, 20, 20, 2], 6)
    return PlanningProblem(robot, task, gains, q0, goal, order=5,
                           settings=SimulationSettings(settle=settle), backend=backend)


def rotated_base_problem(urdf_factory, third_axis: str, substeps: int, backend: str = "auto"):
    """A 4-DOF arm on a rotated mount used as the base frame, with a continuous joint
    (nq != nv), gravity torques and null-space damping (x, y, z only: redundant)."""
    import pinocchio as pin

    from planner.control.base import Gains
    from planner.evaluation.problem import PlanningProblem
    from planner.model.task_space import TaskSpace
    from planner.sim.types import SimulationSettings

    mount = (
        '<link name="mount"/><joint name="mount_joint" type="fixed"><parent link="base"/>'
        '<child link="mount"/><origin xyz="0.1 -0.2 0.05" rpy="0.3 -0.2 0.7"/></joint>'
    )
    path = urdf_factory(
        [
            {"axis": "0 0 1"},
            {"type": "continuous", "axis": "0 1 0", "limit": {"velocity": 3, "effort": 50}},
            {"axis": third_axis},
            {"axis": "1 0 0"},
        ],
        extra=mount,
    )
    robot = RobotModel.from_urdf(path, base_frame="mount")
    q0 = robot.q_from_dofs([0.2, 0.4, -0.6, 0.3])
    start = robot.frame_pose(q0)
    task = TaskSpace.create(["x", "y", "z"], start.rotation)
    goal = pin.SE3(start.rotation, start.translation + np.array([0.05, -0.04, 0.03]))
    return PlanningProblem(
        robot, task, Gains.create(400, 40, 3, null_damping=0.5), q0, goal, order=3,
        settings=SimulationSettings(rate=500, substeps=substeps, settle=0.2), backend=backend,
    )


def every_joint_kind_problem(urdf_factory, backend: str = "auto"):
    """Every joint kind the compiled kernel builds: revolute about z and
    about a skew axis, prismatic along x and along a skew axis, continuous about a skew
    axis (nq != nv), on a 5-DOF chain (x, y, z: redundant); a side branch off the second
    link, which carries no tool, is locked by the model (its mass stays)."""
    import pinocchio as pin

    from planner.control.base import Gains
    from planner.evaluation.problem import PlanningProblem
    from planner.model.task_space import TaskSpace
    from planner.sim.types import SimulationSettings

    slide = {"lower": -0.3, "upper": 0.3, "velocity": 1, "effort": 200}
    side = (
        '<link name="side"><inertial><origin xyz="0 0.1 0.05"/><mass value="0.7"/>'
        '<inertia ixx="0.004" ixy="0.001" ixz="0" iyy="0.003" iyz="0" izz="0.005"/>'
        '</inertial></link><joint name="side_joint" type="revolute"><parent link="l2"/>'
        '<child link="side"/><origin xyz="0 0.1 0" rpy="0.2 0 0.4"/><axis xyz="1 0 0"/>'
        '<limit lower="-2" upper="2" velocity="3" effort="50"/></joint>'
    )
    path = urdf_factory(
        [
            {"axis": "0 0 1"},
            {"type": "prismatic", "axis": "0.6 0 0.8", "limit": slide},
            {"type": "continuous", "axis": "0 0.6 0.8", "limit": {"velocity": 3, "effort": 50}},
            {"axis": "0.48 0.6 0.64"},
            {"type": "prismatic", "axis": "1 0 0", "limit": slide},
        ],
        name="every_kind",
        extra=side,
    )
    robot = RobotModel.from_urdf(path)
    q0 = robot.q_from_dofs([0.2, 0.1, 0.4, -0.5, 0.05])
    start = robot.frame_pose(q0)
    task = TaskSpace.create(["x", "y", "z"], start.rotation)
    goal = pin.SE3(start.rotation, start.translation + np.array([0.04, -0.03, 0.02]))
    return PlanningProblem(
        robot, task, Gains.create(400, 40, 3, null_damping=0.5), q0, goal, order=3,
        settings=SimulationSettings(rate=500, substeps=2, settle=0.2), backend=backend,
    )


def planar3_spec(**overrides) -> dict:
    """The planar3 default task merged with ``overrides`` (dotted keys)."""
    task = spec_config.load_toml(spec_config.task_file("planar3"))
    return spec_config.merge(task, {"robot.urdf": str(PLANAR3)}, overrides)


@pytest.fixture
def urdf_factory(tmp_path):
    """Write a serial-chain URDF. ``joints`` is a list of dicts with keys type, axis,
    limit (dict or None), origin."""

    def make(joints, name="test_arm", extra="") -> Path:
        parts = [f'<robot name="{name}">', '<link name="base"/>']
        parent = "base"
        for i, j in enumerate(joints):
            link = f"l{i + 1}"
            parts.append(
                f'<link name="{link}"><inertial><origin xyz="0.15 0 0"/><mass value="1"/>'
                '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>'
                "</inertial></link>"
            )
            lim = j.get("limit", {"lower": -2, "upper": 2, "velocity": 3, "effort": 50})
            limit = "" if lim is None else "<limit " + " ".join(
                f'{k}="{v}"' for k, v in lim.items()) + "/>"
            origin = j.get("origin", "0.3 0 0" if i else "0 0 0")
            parts.append(
                f'<joint name="j{i + 1}" type="{j.get("type", "revolute")}">'
                f'<parent link="{parent}"/><child link="{link}"/>'
                f'<origin xyz="{origin}"/><axis xyz="{j.get("axis", "0 0 1")}"/>{limit}</joint>'
            )
            parent = link
        parts.append(
            f'<link name="tool"/><joint name="tool_joint" type="fixed"><parent link="{parent}"/>'
            '<child link="tool"/><origin xyz="0.3 0 0"/></joint>'
        )
        parts.append(extra)
        parts.append("</robot>")
        path = tmp_path / f"{name}.urdf"
        path.write_text("\n".join(parts))
        return path

    return make


def plan_refuses(capsys, argv) -> str:
    """Run ``plan argv``; check exit 2, nothing on stdout and one ``plan: error:`` line on
    stderr, and return that line."""
    from planner.cli.plan import main
    from planner.core.exceptions import EXIT_BAD_INPUT

    code = main(list(argv))
    out, err = capsys.readouterr()
    assert code == EXIT_BAD_INPUT, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("plan: error: "), err
    return lines[0]


def group_gone(pgid: int, timeout: float = 10.0, poll: float = 0.05) -> bool:
    """Wait up to ``timeout`` [s] for every process of group ``pgid`` to end."""
    import os
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(poll)
    return False
