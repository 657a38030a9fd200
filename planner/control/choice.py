"""The controller law chosen when nobody chose one (issue 22, item 2).

A law given as ``--controller``, in a ``--config`` file or in a task file always wins;
this rule runs only when none of them sets ``controller.law``:

1. a robot with a default task file (``planner/tasks/<name>.toml``) keeps ``jtpd``: its
   task, gains and the pinned results (``tests/test_pins.py``) are J^T-PD ones;
2. given ``--kp``/``--kd`` (J^T-PD gains in N/m, N·m/rad) keep ``jtpd``, the law they are
   written for;
3. a reference that is not rest to rest (``--v0``/``--vf``/``--a0``/``--af``) gets
   ``osc``: the joint-space laws follow the straight line rest to rest only;
4. a joint-space move (``--path joint``) gets ``ctc``, which tracks that path directly;
5. otherwise (a URDF without a task file) ``ctc`` when the joint path of the line (the
   IK of :func:`planner.reference.topp.joint_path`, which the joint-space laws track)
   exists, else ``osc``.

The evidence is the arms suite of ``docs/robots.md`` ("Default controller"): with the
defaults, ``jtpd`` is limit-bound on few of the third-party arms (slow null-space or
rotation settling, interior T_f with more than 1 % free), while the feed-forward laws
are limit-bound on most of them; among those ``ctc`` tracks the IK joint path, which
does not depend on a well-conditioned task-space inertia.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from planner.core.exceptions import ConfigError, InputError, option


def choose_law(robot, task, q0, goal, spec: Mapping[str, Any], *,
               task_file: bool, posture=None) -> tuple[str, str]:
    """(law, reason) for a plan whose specification sets no ``controller.law``.

    Args:
        robot: the :class:`~planner.model.robot.RobotModel`.
        task: its :class:`~planner.model.task_space.TaskSpace`.
        q0: the start configuration (nq); goal: the goal pose (``pin.SE3``).
        spec: the merged specification.
        task_file: the robot has a default task file.
        posture: the goal DOF values ctc's joint path would resolve the free joints
            toward (:attr:`planner.evaluation.problem.PlanningProblem.posture`), or None.
    """
    if task_file:
        return "jtpd", (f"the default task of '{robot.name}' (planner/tasks/{robot.name}.toml) "
                        "is written for the paper's J^T-PD law")
    given = [n for n in ("kp", "kd") if spec.get(f"controller.{n}") is not None]
    if given:
        return "jtpd", (f"{'/'.join(option(n) for n in given)} are J^T-PD gains "
                        "(N/m, N·m/rad)")
    moving = [k for k in ("v0", "vf", "a0", "af")
              if spec.get(f"task.{k}") is not None and np.any(np.asarray(
                  spec[f"task.{k}"], dtype=float) != 0.0)]
    if moving:
        return "osc", (f"{option(moving[0])} makes the reference not rest to rest, which the "
                       "joint-space laws need; osc is the feed-forward task-space law")
    if spec.get("task.path") == "joint":
        return "ctc", (f"no task file: computed torque on the straight joint-space path of "
                       f"{option('path')} joint (feed-forward, gains per joint, no IK)")
    problem = _LineProblem(robot, task, q0, goal, posture)
    from planner.reference.topp import joint_path

    try:
        joint_path(problem)
    except (ConfigError, InputError) as exc:
        return "osc", (f"no task file; the joint path of the line, which ctc tracks, does not "
                       f"exist ({_first_clause(exc)}), so the task-space law with "
                       "feed-forward")
    redundant = (f", {robot.nv} joints for {task.dim} components"
                 if robot.nv > task.dim else "")
    return "ctc", ("no task file: computed torque on the IK joint path of the line "
                   f"(feed-forward, gains per joint{redundant}), the law limit-bound on most "
                   "arms of docs/robots.md 'Default controller'")


class _LineProblem:
    """The fields :func:`planner.reference.topp.joint_path` reads, before the planning
    problem exists (rest to rest: the caller has checked the boundary rates)."""

    v0 = vf = a0 = af = None
    timing = "poly"

    def __init__(self, robot, task, q0, goal, posture=None):
        self.robot, self.task, self.q0, self.goal = robot, task, q0, goal
        self.posture = posture
        self.start = robot.frame_pose(q0)


def _first_clause(exc: Exception) -> str:
    text = str(exc).split(";")[0]
    return text if len(text) <= 160 else text[:157] + "..."
