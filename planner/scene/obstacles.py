"""The scene file: obstacles of the work cell, in the robot's base frame.

A scene is a TOML document (``--scene FILE.toml``, the ``scene`` keyword of
:func:`planner.plan`, or ``[[scene.obstacle]]`` tables of a task file)::

    srdf = "robot.srdf"          # optional: <disable_collisions> pairs to skip
    ignore = [["wrist_3_link", "gripper_pad"]]   # optional: pairs never checked

    [[obstacle]]
    name = "table"
    shape = "box"                # box, sphere, cylinder or mesh
    size = [1.2, 0.8, 0.04]      # box: x, y, z edge lengths [m]
    xyz = [0.5, 0.0, -0.02]      # centre in the base frame [m]
    rpy = [0.0, 0.0, 0.0]        # roll, pitch, yaw [rad] (default 0)

Sizes: box ``[x, y, z]`` edge lengths, sphere ``[radius]`` (or a number), cylinder
``[radius, length]`` (axis along its local z). A mesh takes ``file`` (STL, OBJ, DAE; a
path relative to the scene file) and an optional ``scale`` (one number or three).
Every error is a :class:`~planner.core.exceptions.ConfigError` naming the entry and key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from planner.core.exceptions import ConfigError

SHAPES = ("box", "sphere", "cylinder", "mesh")
SIZE_COUNT = {"box": 3, "sphere": 1, "cylinder": 2}
SIZE_MEANING = {"box": "x, y, z edge lengths", "sphere": "radius",
                "cylinder": "radius, length"}
OBSTACLE_KEYS = ("name", "shape", "size", "file", "scale", "xyz", "rpy", "colour")
SCENE_KEYS = ("obstacle", "srdf", "ignore")


@dataclass(frozen=True)
class Obstacle:
    """One fixed obstacle.

    Attributes:
        name: unique name (messages and the JSON name it).
        shape: one of :data:`SHAPES`.
        size: box edge lengths, sphere radius, cylinder (radius, length) [m]; empty for
            a mesh.
        xyz: position of its centre (a mesh: its origin) in the base frame [m].
        rpy: orientation, roll-pitch-yaw about the base axes [rad].
        file: the mesh file (mesh only), resolved.
        scale: mesh scale per axis.
        colour: RGBA for the HTML page.
    """

    name: str
    shape: str
    size: tuple[float, ...] = ()
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    file: str = ""
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    colour: tuple[float, float, float, float] = (0.55, 0.6, 0.65, 0.6)

    def to_dict(self) -> dict:
        """Plain-data form (the JSON's ``inputs.scene``)."""
        out: dict[str, Any] = {"name": self.name, "shape": self.shape,
                               "xyz": list(self.xyz), "rpy": list(self.rpy)}
        if self.shape == "mesh":
            out.update(file=self.file, scale=list(self.scale))
        else:
            out["size"] = list(self.size)
        return out


@dataclass(frozen=True)
class Scene:
    """The obstacles of a work cell and which robot pairs not to check.

    Attributes:
        obstacles: the fixed obstacles.
        srdf: an SRDF file whose ``<disable_collisions>`` pairs are skipped ("" none;
            None: the SRDF beside the URDF, ``../srdf/<robot>.srdf``, if there is one).
        ignore: further (body, body) pairs never checked, by link or obstacle name.
        source: where it was read from (messages).
    """

    obstacles: tuple[Obstacle, ...] = ()
    srdf: str | None = None
    ignore: tuple[tuple[str, str], ...] = ()
    source: str = "scene"

    def to_dict(self) -> dict:
        """Plain-data form."""
        return {"source": self.source, "obstacles": [o.to_dict() for o in self.obstacles],
                "ignore": [list(p) for p in self.ignore]}


def load_scene(path: str | Path) -> Scene:
    """Read a scene file (module docstring).

    Raises:
        ConfigError: missing file, bad TOML, or a bad entry.
    """
    from planner.spec.config import read_toml_document

    p = Path(path)
    doc = read_toml_document(p)
    return scene_from_data(doc, p.parent, f"scene '{p}'")


def scene_from_data(doc: Any, base_dir: str | Path = ".", source: str = "scene") -> Scene:
    """A :class:`Scene` from a parsed document: a table with ``obstacle`` (a list of
    tables) and the optional keys, or a bare list of obstacle tables.

    Args:
        doc: the document.
        base_dir: folder that relative mesh and SRDF paths are relative to.
        source: named in messages.
    """
    if isinstance(doc, Sequence) and not isinstance(doc, str):
        doc = {"obstacle": list(doc)}
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{source}: expected a table with [[obstacle]] entries")
    for key in doc:
        if key not in SCENE_KEYS:
            raise ConfigError(
                f"{source}: unknown key '{key}' (valid: {', '.join(SCENE_KEYS)})")
    raw = doc.get("obstacle", [])
    if isinstance(raw, Mapping):
        raw = [raw]
    if not isinstance(raw, Sequence) or isinstance(raw, str):
        raise ConfigError(f"{source}: 'obstacle' must be a list of tables ([[obstacle]])")
    base = Path(base_dir)
    obstacles: list[Obstacle] = []
    for k, entry in enumerate(raw):
        ob = _obstacle(entry, k, base, source)
        if any(o.name == ob.name for o in obstacles):
            raise ConfigError(f"{source}: two obstacles are named '{ob.name}'")
        obstacles.append(ob)
    srdf = doc.get("srdf")
    if srdf is not None:
        if not isinstance(srdf, str):
            raise ConfigError(f"{source}: srdf = {srdf!r}: expected a file path")
        if srdf:
            f = Path(srdf) if Path(srdf).is_absolute() else base / srdf
            if not f.is_file():
                raise ConfigError(f"{source}: srdf file '{f}' does not exist")
            srdf = str(f)
    ignore = doc.get("ignore", [])
    if not (isinstance(ignore, Sequence) and all(
            isinstance(p, Sequence) and not isinstance(p, str) and len(p) == 2
            and all(isinstance(n, str) for n in p) for p in ignore)):
        raise ConfigError(f"{source}: ignore must be a list of [body, body] name pairs")
    return Scene(tuple(obstacles), srdf, tuple((str(a), str(b)) for a, b in ignore), source)


def _number(value: Any, what: str, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value):
        raise ConfigError(f"{where}: {what} = {value!r} must be a finite number")
    return float(value)


def _numbers(value: Any, n: int, what: str, where: str) -> tuple[float, ...]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != n:
        raise ConfigError(f"{where}: {what} needs {n} number{'s' if n > 1 else ''}, got "
                          f"{value!r}")
    return tuple(_number(v, what, where) for v in value)


def _obstacle(entry: Any, k: int, base: Path, source: str) -> Obstacle:
    where = f"{source}, obstacle {k + 1}"
    if not isinstance(entry, Mapping):
        raise ConfigError(f"{where}: expected a table ([[obstacle]])")
    name = entry.get("name")
    if not isinstance(name, str) or not name.strip():
        raise ConfigError(f"{where}: needs a name (name = \"table\")")
    where = f"{source}, obstacle '{name}'"
    for key in entry:
        if key not in OBSTACLE_KEYS:
            raise ConfigError(f"{where}: unknown key '{key}' (valid: {', '.join(OBSTACLE_KEYS)})")
    shape = entry.get("shape")
    if shape not in SHAPES:
        raise ConfigError(f"{where}: shape = {shape!r}: choose one of {', '.join(SHAPES)}")
    xyz = _numbers(entry.get("xyz", [0.0, 0.0, 0.0]), 3, "xyz [m]", where)
    rpy = _numbers(entry.get("rpy", [0.0, 0.0, 0.0]), 3, "rpy [rad]", where)
    colour = (0.55, 0.6, 0.65, 0.6)
    if "colour" in entry:
        colour = _numbers(entry["colour"], 4, "colour (RGBA in [0, 1])", where)
    if shape == "mesh":
        if "size" in entry:
            raise ConfigError(f"{where}: a mesh takes file (and scale), not size")
        file = entry.get("file")
        if not isinstance(file, str) or not file:
            raise ConfigError(f"{where}: a mesh needs file = \"PATH\" (STL, OBJ or DAE)")
        f = Path(file) if Path(file).is_absolute() else base / file
        if not f.is_file():
            raise ConfigError(f"{where}: mesh file '{f}' does not exist")
        scale = entry.get("scale", 1.0)
        if isinstance(scale, (int, float)) and not isinstance(scale, bool):
            scale = [scale] * 3
        sc = _numbers(scale, 3, "scale", where)
        if min(sc) <= 0:
            raise ConfigError(f"{where}: scale = {list(sc)} must be positive")
        return Obstacle(name, shape, (), xyz, rpy, str(f), sc, colour)
    if "file" in entry:
        raise ConfigError(f"{where}: a {shape} takes size, not file")
    if "size" not in entry:
        raise ConfigError(f"{where}: a {shape} needs size = [{SIZE_MEANING[shape]}] [m]")
    size = _numbers(entry["size"], SIZE_COUNT[shape], f"size ({SIZE_MEANING[shape]}) [m]",
                    where)
    if min(size) <= 0:
        raise ConfigError(f"{where}: size = {list(size)} must be positive [m]")
    return Obstacle(name, shape, size, xyz, rpy, "", (1.0, 1.0, 1.0), colour)
