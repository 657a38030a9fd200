"""Robots by name: ``planar3`` from this repository and the arms of example-robot-data.

URDFs and meshes are found through the ``example_robot_data`` Python module (PyPI
``example-robot-data-loaders`` 5.0.0, which pins the data package ``example-robot-data``
5.0.0). Only file locations are read from it, never a model: for a name it gives the
URDF's sub-path (``loader.path / loader.urdf_subpath / loader.urdf_filename``) and
``getModelPath`` finds the installed ``.../share/example-robot-data/robots`` folder that
holds it. The URDFs name their meshes ``package://example-robot-data/robots/...``, so the
folder two levels up (``.../share``) is the package folder handed to Pinocchio. The model
itself is always built by :class:`planner.model.robot.RobotModel` from the URDF file (see
``docs/robots.md``).

The project's own robots (``planar3``) are described in ``urdf/`` at the top of the
repository. A built package ships a copy in ``planner/data/`` (setup.py), found through
:data:`PACKAGE_DIR`; a checkout (editable install) reads ``urdf/`` directly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planner.core.exceptions import FloatingBaseError, PlannerError, UnknownName, URDFError

REPO_URDF_DIR = Path(__file__).resolve().parents[2] / "urdf"
# the installed package's folder (what importlib.resources.files("planner") is for an
# unzipped package, without its import: tempfile, zipfile, about 5 ms of start-up)
PACKAGE_DIR = Path(__file__).resolve().parents[1]
LOCAL_ROBOTS = ("planar3",)

# Entries of the example-robot-data-loaders 5.0.0 table that are wrong, checked against
# the files: ``ur3`` reads the UR5 file (ROBOTS maps it to UR5Loader), and the SO-100/101
# arms are flagged free-flyer although their URDFs are fixed-base table-top arms.
LOADER_FILE_FIXES = {"ur3": "ur3_robot.urdf"}
LOADER_FIXED_BASE = frozenset({"so100", "so101"})


def local_urdf(name: str) -> Path:
    """The URDF of this project's robot ``name``: the copy shipped in the package
    (``planner/data/``), else the checkout's ``urdf/`` folder.

    Raises:
        URDFError: neither file exists (a package built without its data).
    """
    shipped = PACKAGE_DIR / "data" / f"{name}.urdf"
    if shipped.is_file():
        return Path(str(shipped))
    path = REPO_URDF_DIR / f"{name}.urdf"
    if not path.is_file():
        raise URDFError(
            f"{name}.urdf", "not shipped in planner/data/ and no checkout urdf/ folder; "
            "reinstall cl-planner from a wheel or a clone of its repository"
        )
    return path


def packaged_urdfs(path: str) -> list[Path]:
    """The URDFs this project ships whose file name is ``path``, when ``path`` is a bare
    file name (no folder) that does not exist: the checkout's ``urdf/`` and
    ``urdf/examples/``, or the copy in the package (``planner/data/``)."""
    p = Path(path)
    if len(p.parts) != 1 or p.suffix.lower() != ".urdf" or p.exists():
        return []
    found = [d / p.name for d in (REPO_URDF_DIR, REPO_URDF_DIR / "examples")
             if (d / p.name).is_file()]
    shipped = PACKAGE_DIR / "data" / p.name
    if not found and shipped.is_file():
        found.append(Path(str(shipped)))
    return found


def missing_urdf_advice(path: str) -> str | None:
    """What to give instead of a missing bare URDF name that matches a packaged URDF
    (``--urdf urdf/planar3.urdf or --robot planar3``), or None."""
    import os

    found = packaged_urdfs(path)
    if not found:
        return None
    shown = []
    for f in found:
        try:
            rel = os.path.relpath(f)
        except ValueError:  # another drive (Windows)
            rel = str(f)
        shown.append(rel if not rel.startswith("..") else str(f))
    offers = [f"--urdf {s}" for s in shown]
    stem = Path(path).stem
    if stem in LOCAL_ROBOTS:
        offers.append(f"--robot {stem}")
    return "no such file here; the package has it: give " + " or ".join(offers)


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


def _loaders() -> dict:
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - the loaders are a dependency
        return {}
    return {name: loader for name, loader in ROBOTS.items() if loader.urdf_filename}


def available_robots() -> list[str]:
    """Names accepted by :func:`resolve_robot`: planar3, then example-robot-data's robots
    that ship a URDF, sorted."""
    return list(LOCAL_ROBOTS) + sorted(n for n in _loaders() if n not in LOCAL_ROBOTS)


def fixed_base_robots() -> list[str]:
    """The names of :func:`available_robots` without a floating base."""
    loaders = _loaders()
    return [
        n for n in available_robots()
        if n in LOCAL_ROBOTS or n in LOADER_FIXED_BASE or not loaders[n].free_flyer
    ]


def robots_with_default_task() -> list[str]:
    """The names of :func:`available_robots` that have a default task file
    ``planner/tasks/<name>.toml`` (what ``plan --robot NAME`` runs without more options)."""
    tasks = PACKAGE_DIR / "tasks"
    return [n for n in available_robots() if (tasks / f"{n}.toml").is_file()]


def resolve_robot(name: str, allow_floating: bool = False) -> RobotSource:
    """Locate a robot's URDF by name.

    Args:
        name: ``planar3`` or an example-robot-data robot name (``ur5``, ``panda``, ...).
        allow_floating: return free-flyer robots too instead of raising.

    Raises:
        UnknownName: the name is neither local nor in example-robot-data.
        FloatingBaseError: the robot has a floating base; it lists the robots that
            have a default task instead.
        URDFError: the example-robot-data files are not installed where the loaders
            look for them.
    """
    if name in LOCAL_ROBOTS:
        return RobotSource(name, str(local_urdf(name)))
    loader = _loaders().get(name)
    if loader is None:
        raise UnknownName("robot", name, available_robots())
    floating = bool(loader.free_flyer) and name not in LOADER_FIXED_BASE
    if floating and not allow_floating:
        raise FloatingBaseError(
            "root_joint", "floating (free-flyer)", robots_with_default_task(), robot=name
        )
    from example_robot_data.robots_loader import getModelPath

    filename = LOADER_FILE_FIXES.get(name, loader.urdf_filename)
    sub = str(Path(loader.path) / loader.urdf_subpath / filename)
    try:
        model_path = Path(loader.model_path or getModelPath(sub))
    except OSError:
        raise URDFError(
            sub,
            "not found in the example-robot-data folders; reinstall the data with "
            "'pip install --force-reinstall example-robot-data-loaders'",
        ) from None
    return RobotSource(
        name,
        str((model_path / sub).resolve()),
        [str(model_path.resolve()), str((model_path / ".." / "..").resolve())],
        floating,
    )


def robot_layer(name: str) -> dict[str, Any]:
    """Specification layer (dotted keys, see :mod:`planner.build`) that loads robot
    ``name``: its URDF and mesh folders.

    Raises:
        UnknownName, FloatingBaseError, URDFError: see :func:`resolve_robot`.
    """
    source = resolve_robot(name)
    return {
        "robot.name": source.name,
        "robot.urdf": source.urdf,
        "robot.package_dirs": list(source.package_dirs),
    }


def registered_name(urdf: str) -> str | None:
    """Name of the robot with a default task whose URDF is the file ``urdf``, if any.

    The match is by file. The ``<robot name>`` inside a file counts only for this
    project's own robots (a modified copy of ``planar3.urdf`` keeps the paper's task):
    example-robot-data names are not unique (its ``ur3`` loader even reads the UR5 file,
    which :func:`resolve_robot` corrects).
    """
    import os

    try:
        target = os.path.realpath(urdf)
    except (OSError, ValueError):
        return None
    for name in robots_with_default_task():
        try:
            if os.path.realpath(resolve_robot(name).urdf) == target:
                return name
        except PlannerError:
            continue
    inner = _root_name(target)
    return inner if inner in LOCAL_ROBOTS else None


def _root_name(path: str) -> str | None:
    """The ``name`` of a file's root XML element, or None if it is not a readable
    regular file or not XML. The file is checked before it is read (a pipe never
    blocks), and parsed in one pass that stops at the root element."""
    import contextlib
    import xml.parsers.expat

    from planner.core.budget import MAX_URDF_BYTES
    from planner.core.io import InputFileError, read_input_file

    try:
        data = read_input_file(path, MAX_URDF_BYTES)
    except InputFileError:
        return None  # RobotModel.from_urdf says why
    found: list[str | None] = []

    class _Root(Exception):
        pass

    def start(tag: str, attrs: dict) -> None:
        found.append(attrs.get("name"))
        raise _Root

    parser = xml.parsers.expat.ParserCreate()
    parser.StartElementHandler = start
    with contextlib.suppress(_Root, xml.parsers.expat.ExpatError):
        parser.Parse(data, True)
    return found[0] if found else None
