"""Robots by name: ``planar3`` from this repository and the arms of example-robot-data.

URDFs and meshes are found through the ``example_robot_data`` Python module (PyPI
``example-robot-data-loaders``, which installs the data package ``example-robot-data``
5.0.0 alongside). Only file locations are read from it; the model itself is always
built by :class:`planner.robot.RobotModel` from the URDF file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .exceptions import FloatingBaseError, UnknownName

REPO_URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"
LOCAL_ROBOTS = {"planar3": REPO_URDF_DIR / "planar3.urdf"}


@dataclass(frozen=True)
class RobotSource:
    """Where a named robot's description lives.

    Attributes:
        name: the robot's name.
        urdf: URDF file path.
        package_dirs: folders searched for ``package://`` mesh paths.
        floating: the robot has a floating base (not plannable).
    """

    name: str
    urdf: str
    package_dirs: list[str] = field(default_factory=list)
    floating: bool = False


def available_robots() -> list[str]:
    """Names accepted by :func:`resolve_robot`."""
    names = list(LOCAL_ROBOTS)
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - the loaders are a dependency
        return names
    return names + sorted(n for n in ROBOTS if n not in LOCAL_ROBOTS)


def resolve_robot(name: str, allow_floating: bool = False) -> RobotSource:
    """Locate a robot's URDF by name.

    Raises:
        UnknownName: the name is neither local nor in example-robot-data.
        FloatingBaseError: the robot has a floating base.
    """
    if name in LOCAL_ROBOTS:
        return RobotSource(name, str(LOCAL_ROBOTS[name]))
    try:
        from example_robot_data.robots_loader import ROBOTS, getModelPath
    except ImportError:  # pragma: no cover
        raise UnknownName("robot", name, list(LOCAL_ROBOTS)) from None
    loader = ROBOTS.get(name)
    if loader is None or not loader.urdf_filename:
        raise UnknownName("robot", name, available_robots())
    sub = str(Path(loader.path) / loader.urdf_subpath / loader.urdf_filename)
    model_path = loader.model_path or getModelPath(sub)
    if loader.free_flyer and not allow_floating:
        raise FloatingBaseError("root_joint", "floating (free-flyer)", [n for n in available_robots() if n in LOCAL_ROBOTS or not ROBOTS[n].free_flyer], robot=name)  # noqa: E501
    return RobotSource(
        name,
        str(Path(model_path) / sub),
        [str(Path(model_path).resolve()), str((Path(model_path) / "../..").resolve())],
        bool(loader.free_flyer),
    )
