"""Joint groups of an SRDF file (MoveIt's semantic robot description), to pick one arm.

A ``<group>`` lists ``<joint name>``, ``<link name>`` (the joint above that link),
``<chain base_link tip_link>`` (every joint between the two) and ``<group name>``
(another group, included). Joint names may carry a prefix (``baxter/left_s0``); a name
not in the URDF is matched without what precedes its last ``/``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import pinocchio as pin

from planner.core.exceptions import ConfigError, UnknownName
from planner.model.frames import chain_joints, find_frame


@dataclass(frozen=True)
class Group:
    """The joints of an SRDF group.

    Attributes:
        name: group name.
        joints: joint names, as in the URDF.
        tip: the tip link of its (last) chain, if it has one.
    """

    name: str
    joints: frozenset[str]
    tip: str | None


def read_group(path: str | Path, name: str, model: pin.Model) -> Group:
    """The joints of group ``name`` in the SRDF file ``path``, resolved against ``model``.

    Raises:
        ConfigError: the file cannot be read or parsed.
        UnknownName: no such group, or a joint or link it names is not in the model.
    """
    from planner.core.budget import MAX_URDF_BYTES
    from planner.core.io import InputFileError, read_input_file
    from planner.core.shape import ShapeError, check_xml

    try:  # checked to be a regular file before any read; parsed in one pass
        data = read_input_file(path, MAX_URDF_BYTES)
        check_xml(data)
        root = ET.fromstring(data)
    except ShapeError as exc:
        raise ConfigError(f"cannot read SRDF '{path}': {exc}") from None
    except InputFileError as exc:
        raise ConfigError(f"cannot read SRDF '{path}': {exc.reason}") from None
    except ET.ParseError as exc:
        raise ConfigError(f"cannot read SRDF '{path}': {exc}") from None
    groups = {g.get("name"): g for g in root.findall("group")}
    if name not in groups:
        raise UnknownName(f"group in '{path}'", name, sorted(str(g) for g in groups))
    joints: set[str] = set()
    tip = _collect(groups, name, model, joints, set())
    return Group(name, frozenset(joints), tip)


def _collect(groups, name: str, model: pin.Model, joints: set[str], seen: set[str]):
    """The joints of group ``name`` and of the groups it names, walked without
    recursion (a chain of thousands of groups naming each other is fine); the tip of
    the last chain found in document order."""
    tip = None
    known = [model.names[j] for j in range(1, model.njoints)]
    stack = [name]
    while stack:
        current = stack.pop()
        if current in seen or current not in groups:
            continue
        seen.add(current)
        nested = []
        tip = _collect_one(groups[current], model, joints, known, nested) or tip
        stack.extend(reversed(nested))
    return tip


def _collect_one(group, model: pin.Model, joints: set[str], known: list[str], nested: list):
    tip = None
    for item in group:
        if item.tag == "joint":
            joints.add(_joint_name(item.get("name", ""), known))
        elif item.tag == "link":
            joint = find_frame(model, item.get("name", "")).parentJoint
            if joint > 0:
                joints.add(model.names[joint])
        elif item.tag == "chain":
            base, tip = item.get("base_link", ""), item.get("tip_link", "")
            joints.update(chain_joints(model, base, tip))
        elif item.tag == "group":
            nested.append(item.get("name"))
    return tip


def _joint_name(name: str, known: list[str]) -> str:
    if name in known:
        return name
    short = name.rsplit("/", 1)[-1]
    if short in known:
        return short
    raise UnknownName("joint of the SRDF group", name, known)
