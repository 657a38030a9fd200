"""Frames and joint selection on a Pinocchio model: frames by name, the chain between two
links, the default end-effector frame, the base frame, and reducing a model by locking
joints."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np
import pinocchio as pin

from planner.core.exceptions import (
    ConfigError,
    UnknownName,
    option,
)


def locks_outside(
    model: pin.Model, keep: Iterable[str], overrides: Mapping[str, Mapping[str, float]]
) -> dict[str, float]:
    """Every movable joint not in ``keep``, with the value it is locked at: 0, or
    mid-range where 0 is outside its (overridden) position limits."""
    keep = set(keep)
    out = {}
    for j in range(1, model.njoints):
        name = model.names[j]
        if name in keep or model.joints[j].nv != 1:
            continue
        value = 0.0
        if model.joints[j].nq == 1:
            iq = model.idx_qs[j]
            lo = overrides.get(name, {}).get("lower", float(model.lowerPositionLimit[iq]))
            hi = overrides.get(name, {}).get("upper", float(model.upperPositionLimit[iq]))
            if math.isfinite(lo) and math.isfinite(hi) and not lo <= 0.0 <= hi:
                value = 0.5 * (lo + hi)
        out[name] = value
    return out


def ancestors(model: pin.Model, joint: int) -> list[str]:
    names = []
    while joint > 0:
        names.append(model.names[joint])
        joint = model.parents[joint]
    return names


def find_frame(model: pin.Model, name: str) -> pin.Frame:
    """The link (or fixed frame) called ``name``.

    Raises:
        UnknownName: no such link or frame.
    """
    for frame in model.frames:
        if frame.name == name and frame.type in (pin.BODY, pin.OP_FRAME, pin.FIXED_JOINT):
            return frame
    raise UnknownName("link", name, [f.name for f in model.frames if f.type == pin.BODY])


def chain_joints(model: pin.Model, root: str, tip: str) -> list[str]:
    """Movable joints between link ``root`` and frame ``tip``, root side first.

    Raises:
        UnknownName: a name that is not a link or frame of the model.
        ConfigError: ``tip`` is not below ``root``.
    """
    top = find_frame(model, root).parentJoint
    j = find_frame(model, tip).parentJoint
    path = []
    while j > 0 and j != top:
        path.append(j)
        j = model.parents[j]
    if j != top:
        raise ConfigError(f"frame '{tip}' is not below link '{root}'; no chain joins them")
    return [model.names[k] for k in reversed(path)]


def lock_joints(
    model: pin.Model, locked: Mapping[str, float]
) -> tuple[pin.Model, list[int], np.ndarray | None]:
    if not locked:
        return model, [], None
    names = [model.names[j] for j in range(1, model.njoints)]
    q_ref = pin.neutral(model)
    ids = []
    for name, value in locked.items():
        if not model.existJointName(name):
            raise UnknownName("joint to lock", name, names)
        j = model.getJointId(name)
        joint = model.joints[j]
        iq = model.idx_qs[j]
        if joint.nq == 2:
            q_ref[iq], q_ref[iq + 1] = math.cos(value), math.sin(value)
        elif joint.nq == 1:
            q_ref[iq] = float(value)
        else:
            raise ConfigError(f"cannot lock joint '{name}': only 1-DOF joints can be locked")
        ids.append(j)
    reduced = _reduce(model, ids, q_ref)
    return reduced, ids, q_ref


_CLASH = "@link"


def _reduce(model: pin.Model, ids: list[int], q_ref: np.ndarray) -> pin.Model:
    return reduce_model(model, ids, q_ref)


def reduce_model(model: pin.Model, ids: list[int], q_ref: np.ndarray,
                 geometry: pin.GeometryModel | None = None):
    """``pinocchio.buildReducedModel`` (of the model, or of the model and a geometry model
    when ``geometry`` is given: then the pair), also when a link and a joint share a name
    (its frame lookup by name then fails): such links are renamed for the call only."""
    joints = set(model.names)
    clash = [i for i, f in enumerate(model.frames) if f.type != pin.FrameType.JOINT
             and f.name in joints]
    work = model.copy() if clash else model
    for i in clash:
        frame = work.frames[i]
        frame.name += _CLASH
        work.frames[i] = frame
    if geometry is None:
        reduced = pin.buildReducedModel(work, ids, q_ref)
    else:
        reduced, geometry = pin.buildReducedModel(work, geometry, ids, q_ref)
    for i, frame in enumerate(reduced.frames):
        if clash and frame.name.endswith(_CLASH):
            frame.name = frame.name[: -len(_CLASH)]
            reduced.frames[i] = frame
    return reduced if geometry is None else (reduced, geometry)


def tip_frame(model: pin.Model) -> int:
    """Index of the frame at the tip of the kinematic chain.

    The tip is the last body or fixed frame attached to the deepest joint. Where the
    deepest joints are the fingers of one gripper (siblings on one parent joint), the tip
    is the single frame on the palm with nothing below it (a tool point). Any other tree
    with several branches of the same depth has no unique tip: :class:`ConfigError`.
    """
    leaves = set(range(1, model.njoints)) - {model.parents[j] for j in range(1, model.njoints)}
    if not leaves:
        raise ConfigError("the robot has no movable joint")
    deepest = max(_frame_depth_joint(model, j) for j in leaves)
    tips = [j for j in leaves if _frame_depth_joint(model, j) == deepest]
    candidates = [
        i
        for i, f in enumerate(model.frames)
        if f.parentJoint in tips and f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    ]
    if len({model.frames[i].parentJoint for i in candidates}) > 1:
        palm = _gripper_palm_frame(model, tips)
        if palm is not None:
            return palm
        names = sorted(model.frames[i].name for i in candidates)
        raise ConfigError(
            f"the kinematic tree has {len(tips)} branches of equal depth; "
            f"choose the end effector with {option('frame')} (for example {', '.join(names[:6])})"
        )
    if not candidates:
        return max(i for i, f in enumerate(model.frames) if f.parentJoint in tips)
    return max(candidates)


def _gripper_palm_frame(model: pin.Model, tips: list[int]) -> int | None:
    """The end effector of a gripper: when the deepest joints are siblings (fingers on one
    parent joint, the palm), the frame on the palm that nothing hangs below (a tool point
    such as ``tcp``), the farthest from the palm's joint if there are several (a sensor
    frame sits nearer the flange); None when there is none or two tie within 1 mm."""
    parents = {model.parents[j] for j in tips}
    if len(parents) != 1:
        return None
    palm = parents.pop()
    if palm == 0:
        return None
    has_child = {f.parentFrame for f in model.frames}
    leaves = [
        i for i, f in enumerate(model.frames)
        if f.parentJoint == palm and i not in has_child
        and f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    ]
    if not leaves:
        return None
    reach = sorted(((float(np.linalg.norm(model.frames[i].placement.translation)), i)
                    for i in leaves), reverse=True)
    if len(reach) > 1 and reach[0][0] - reach[1][0] < 1e-3:
        return None
    return reach[0][1]


def _frame_depth_joint(model: pin.Model, j: int) -> int:
    depth = 0
    while j > 0:
        depth += 1
        j = model.parents[j]
    return depth


def resolve_frame(model: pin.Model, frame: str | None) -> tuple[str, int]:
    if frame is None:
        fid = tip_frame(model)
        return model.frames[fid].name, fid
    names = [f.name for f in model.frames]
    if frame not in names:
        raise UnknownName("frame", frame, names)
    return frame, frame_index(model, frame)


def frame_index(model: pin.Model, name: str) -> int:
    """Index of the frame ``name``; where a link and a joint share it, the link's."""
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    links = [i for i in matches if model.frames[i].type in (pin.BODY, pin.OP_FRAME)]
    return (links or matches)[0]


def resolve_base(model: pin.Model, base_frame: str | None) -> tuple[str, pin.SE3]:
    if base_frame in (None, "world", "universe"):
        return "world", pin.SE3.Identity()
    names = [f.name for f in model.frames]
    if base_frame not in names:
        raise UnknownName("base frame", base_frame, ["world", *names])
    fid = names.index(base_frame)
    if model.frames[fid].parentJoint != 0:
        fixed = [f.name for f in model.frames if f.parentJoint == 0]
        raise ConfigError(
            f"base frame '{base_frame}' moves with joint "
            f"'{model.names[model.frames[fid].parentJoint]}'; pick a frame fixed to the "
            f"world: {', '.join(['world', *fixed])}"
        )
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    return base_frame, data.oMf[fid].copy()
