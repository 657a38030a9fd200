"""Waypoints of a sequence of segments (#24): the task file's ``[[segment]]`` entries
and ``--via``, checked and resolved to poses (part of the composition root beside
:mod:`planner.build`).

A segment is a table with ``goal`` (one value per task component, as ``task.goal``) or
``goal_q`` (one value per joint), ``path = "line"`` (the default) or ``"joint"``
(straight in joint space to the configuration of ``goal_q``, or the IK of ``goal``
continued from the previous one; every segment of a sequence takes the same path),
``stop`` (true by default; false passes through) and ``dwell`` (seconds the arm holds a
stop before the next segment; 0 by default). The last segment always stops.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from planner.core.exceptions import ConfigError, option
from planner.model.ik import solve_ik
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace
from planner.reference.sequence import Waypoint
from planner.spec.config import as_floats

SEGMENT_KEYS = ("goal", "goal_q", "path", "stop", "name", "dwell")
PATHS = ("line", "joint")


def sequence_waypoints(spec: Mapping[str, Any], robot: RobotModel, task: TaskSpace,
                       start: pin.SE3, q0_dofs: np.ndarray, notes: list
                       ) -> tuple[tuple[Waypoint, ...], pin.SE3, np.ndarray]:
    """The waypoints of ``task.segments``, the last pose and its joint values.

    Raises:
        ConfigError: a bad segment (named by its number and key).
    """
    segments = spec["task.segments"]
    if not isinstance(segments, Sequence) or not all(isinstance(s, Mapping) for s in segments):
        raise ConfigError("[[segment]] must be a list of tables")
    if spec.get("task.goal") is not None or spec.get("task.goal_q") is not None:
        notes.append("the task's goal is replaced by the [[segment]] goals")
    joints = robot.dof_names
    out: list[Waypoint] = []
    dofs = np.asarray(q0_dofs, dtype=float)
    for k, seg in enumerate(segments):
        where = f"segment {k + 1}"
        for key in seg:
            if key not in SEGMENT_KEYS:
                raise ConfigError(f"{where}: unknown key '{key}' (valid: "
                                  f"{', '.join(SEGMENT_KEYS)})")
        path = seg.get("path", "line")
        if path not in PATHS:
            raise ConfigError(f"{where}: path = {path!r}: choose \"line\" or \"joint\"")
        if out and path != out[0].path:
            raise ConfigError(
                f"{where}: path = {path!r} after {out[0].path!r} segments; a sequence is all "
                "line or all joint segments: give every [[segment]] the same path")
        stop = seg.get("stop", True)
        if not isinstance(stop, bool):
            raise ConfigError(f"{where}: stop = {stop!r} must be true or false")
        if k == len(segments) - 1 and not stop:
            raise ConfigError(f"{where}: the last segment must stop (stop = true)")
        has_goal, has_q = seg.get("goal") is not None, seg.get("goal_q") is not None
        if has_goal == has_q:
            raise ConfigError(f"{where}: give goal ({task.dim} values: "
                              f"{', '.join(task.components)}) or goal_q ({robot.nv} joint "
                              "values), one of them")
        if has_q:
            dofs = as_floats(seg["goal_q"], f"{where} goal_q", robot.nv, joints)
            robot.check_within_limits(dofs, f"{where} goal configuration")
            pose = robot.frame_pose(robot.q_from_dofs(dofs))
        else:
            pose = task.goal_pose(as_floats(seg["goal"], f"{where} goal", task.dim,
                                            task.components), start)
            dofs = solve_ik(robot, task, pose, [dofs, q0_dofs],
                            what=f"the goal pose of {where}")
        label = str(seg.get("name", f"segment {k + 1}"))
        out.append(Waypoint(pose, stop, path, label, robot.q_from_dofs(dofs),
                            dwell=_dwell(seg, where, stop, k == len(segments) - 1)))
    if not out:
        raise ConfigError("[[segment]] is empty; give at least one segment")
    return tuple(out), out[-1].pose, dofs


def _dwell(seg: Mapping[str, Any], where: str, stop: bool, last: bool) -> float:
    """A segment's ``dwell`` [s]: a number >= 0 at a stop that is not the last one."""
    value = seg.get("dwell", 0.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            np.isfinite(value) and value >= 0.0):
        raise ConfigError(f"{where}: dwell = {value!r} must be a number of seconds >= 0")
    value = float(value)
    if value > 0.0 and not stop:
        raise ConfigError(f"{where}: dwell = {value:g} s needs a stop; set stop = true "
                          "or drop the dwell")
    if value > 0.0 and last:
        raise ConfigError(f"{where}: a dwell at the last stop adds nothing (the arm holds "
                          "the goal after the motion); drop it")
    return value


def dwell_note(waypoints: Sequence[Waypoint]) -> str | None:
    """The note on the dwells of a sequence, or None without them."""
    held = [w for w in waypoints if w.dwell > 0.0]
    if not held:
        return None
    total = sum(w.dwell for w in held)
    each = ", ".join(f"{w.label} {w.dwell:g} s" for w in held)
    return (f"dwells {each}: T_f counts them ({total:g} s in all, not searched); the "
            f"search interval is shifted by them: {option('t_min')} and "
            f"{option('t_max')} bound the moving time")


def shift_for_dwells(search, waypoints: Sequence[Waypoint], notes: list):
    """``search`` (:class:`planner.search.ga.GASettings`) with its T_f interval moved up by
    the sequence's dwells, so that the given interval bounds the moving time; itself
    without dwells."""
    from dataclasses import replace

    note = dwell_note(waypoints)
    if note is None:
        return search
    total = float(sum(w.dwell for w in waypoints))
    notes.append(note)
    return replace(search, t_min=search.t_min + total, t_max=search.t_max + total)


def via_waypoints(values: Any, robot: RobotModel, task: TaskSpace, start: pin.SE3,
                  goal: pin.SE3, q0_dofs: np.ndarray) -> tuple[Waypoint, ...]:
    """``--via X Y Z``: pass through that position [m, base frame], the orientation half
    way between the start's and the goal's, then on to the goal."""
    xyz = as_floats(values, "via", 3)
    half = pin.exp3(0.5 * pin.log3(goal.rotation @ start.rotation.T)) @ start.rotation
    pose = pin.SE3(half, xyz)
    solve_ik(robot, task, pose, [q0_dofs], what=f"the via point {option('via')}")
    return (Waypoint(pose, False, "line", "via"), Waypoint(goal, True, "line", "goal"))
