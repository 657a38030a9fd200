"""Building a plan from its specification: the composition root of the planner.

:func:`build` turns a merged specification (dotted keys, :mod:`planner.spec.config`) into
a :class:`Plan`: the robot model, its task space, start and goal, the controller and its
gains, the planning problem and the search settings. It imports every layer it
assembles and sits above them, beside the API.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from planner.control.base import Gains
from planner.control.choice import choose_law
from planner.core import budget
from planner.core.exceptions import (
    ConfigError,
    PostureBeyondLimit,
    UnknownName,
    option,
)
from planner.evaluation.constraints import ArrivalTolerance
from planner.evaluation.problem import PlanningProblem
from planner.model.ik import solve_ik
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace, infer_components
from planner.reference.timing import check_timing
from planner.search.ga import GASettings
from planner.search.plan import Plan
from planner.sim.types import SimulationSettings
from planner.spec.config import as_floats, as_number, locked_values, merge, task_file
from planner.spec.defaults import DEFAULTS
from planner.spec.laws import CONTROLLERS, LAWS
from planner.spec.options import NULL_DAMPING, ZETA


def build(spec: Mapping[str, Any], robot: RobotModel | None = None, *,
          task_file_gains: bool = False, first_notes: Sequence[str] = (),
          last_notes: Sequence[str] = ()) -> Plan:
    """Resolve a merged specification into a :class:`Plan` (complete: nothing changes it
    afterwards).

    Args:
        spec: dotted keys (see :data:`DEFAULTS`), already merged.
        robot: a loaded robot; if None it is loaded from ``robot.urdf``.
        task_file_gains: the gains are the robot's default task file's
            (:attr:`Plan.task_file_gains`).
        first_notes: the caller's remarks, before the builder's.
        last_notes: the caller's remarks on the task file's gains, after the builder's;
            dropped (with ``task_file_gains``) when the law is not ``jtpd``, whose gains
            they are.
    """
    unknown = sorted(set(spec) - set(DEFAULTS))
    if unknown:
        raise UnknownName("specification key", unknown[0], sorted(DEFAULTS))
    spec = merge(DEFAULTS, spec)
    notes: list[str] = []
    if robot is None:
        if not spec.get("robot.urdf"):
            raise ConfigError(
                f"no robot given; give {option('urdf', 'PATH')} or {option('robot', 'NAME')}"
            )
        robot = RobotModel.from_urdf(
            spec["robot.urdf"],
            frame=spec.get("robot.frame"),
            base_frame=spec.get("robot.base_frame"),
            locked=locked_values(spec),
            limit_overrides=spec.get("limits", {}),
            package_dirs=spec.get("robot.package_dirs"),
            chain=spec.get("robot.chain"),
            srdf=spec.get("robot.srdf"),
            group=spec.get("robot.group"),
            inertia_from_geometry=spec.get("robot.inertia_from_geometry"),
        )
    if spec.get("task.q0") is not None and spec.get("task.start_pose") is not None:
        raise ConfigError(
            f"give the start either as {option('q0')} or as {option('start_pose')}, not both"
        )
    if spec.get("task.goal") is not None and spec.get("task.goal_q") is not None:
        raise ConfigError(
            f"give the goal either as {option('goal')} or as {option('goal_q')}, not both"
        )
    if spec.get("robot.name"):
        robot.name = str(spec["robot.name"])
        if task_file(robot.name):
            notes.append(f"default task of '{robot.name}': planner/tasks/{robot.name}.toml")
    if robot.auto_locked:
        names = ", ".join(f"{j} = {v:g}" for j, v in robot.auto_locked.items())
        notes.append(
            f"joints that cannot move frame '{robot.frame_name}' are locked: {names} "
            f"(lock them elsewhere with {option('lock', 'JOINT=VALUE')})"
        )
    no_task = "" if task_file(robot.name) else f" (no default task for '{robot.name}')"
    lim = robot.limits
    if not task_file(robot.name):
        notes += placeholder_notes(lim, spec.get("limits", {}))

    # Task components are inferred at the start (or neutral) configuration.
    probe = spec.get("task.q0")
    joints = robot.dof_names
    probe_dofs = (
        as_floats(probe, "q0", robot.nv, joints) if probe is not None else robot.neutral_dofs()
    )
    comps = spec.get("robot.components")
    if comps is None:
        comps = infer_components(robot, robot.q_from_dofs(probe_dofs))
        notes.append(f"task components inferred from the joint axes: {', '.join(comps)}")
    elif isinstance(comps, str):
        comps = comps.split(",")
    comps = list(comps)

    if spec.get("task.start_pose") is not None:
        pose_task = TaskSpace.create(
            comps, robot.frame_pose(robot.q_from_dofs(probe_dofs)).rotation
        )
        target = pose_task.goal_pose(
            as_floats(spec["task.start_pose"], "start_pose"),
            robot.frame_pose(robot.q_from_dofs(probe_dofs)),
        )
        what = f"the start pose of frame '{robot.frame_name}'"
        q0_dofs = solve_ik(robot, pose_task, target, [probe_dofs], what=what)
        notes.append("start configuration solved by IK from the start pose")
    elif spec.get("task.q0") is not None:
        q0_dofs = probe_dofs
    else:
        raise ConfigError(
            f"no start configuration for robot '{robot.name}'{no_task}; give {option('q0')} with "
            f"{robot.nv} values ({', '.join(lim.names)}) or {option('start_pose')}"
        )
    robot.check_within_limits(q0_dofs, "start configuration")
    check_holding_torque(robot, q0_dofs, "start configuration")
    q0 = robot.q_from_dofs(q0_dofs)
    start = robot.frame_pose(q0)
    task = TaskSpace.create(comps, start.rotation)
    if task.dim > robot.nv:
        raise ConfigError(
            f"{task.dim} task components ({', '.join(task.components)}) but only {robot.nv} "
            f"joints; control fewer components with {option('components')}"
        )

    waypoints: tuple = ()
    if spec.get("task.segments"):
        if spec.get("task.via") is not None:
            raise ConfigError(f"give the via points as [[segment]] entries or "
                              f"{option('via')}, not both")
        from planner.build_sequence import sequence_waypoints

        waypoints, goal, goal_dofs = sequence_waypoints(spec, robot, task, start, q0_dofs,
                                                        notes)
    else:
        if spec.get("task.goal_q") is not None:
            goal_dofs = as_floats(spec["task.goal_q"], "goal_q", robot.nv, joints)
            robot.check_within_limits(goal_dofs, "goal configuration")
            goal = robot.frame_pose(robot.q_from_dofs(goal_dofs))
        elif spec.get("task.goal") is not None:
            goal = task.goal_pose(as_floats(spec["task.goal"], "goal"), start)
            goal_dofs = solve_ik(
                robot, task, goal, [q0_dofs], what=f"the goal pose of frame '{robot.frame_name}'"
            )
        else:
            raise ConfigError(
                f"no goal for robot '{robot.name}'{no_task}; give {option('goal')} with "
                f"{task.dim} values ({', '.join(task.components)}) or {option('goal_q')} "
                f"with {robot.nv} joint values"
            )

    if spec.get("task.via") is not None and not waypoints:
        from planner.build_sequence import via_waypoints

        waypoints = via_waypoints(spec["task.via"], robot, task, start, goal, q0_dofs)
    check_holding_torque(robot, goal_dofs, "goal configuration")
    collision = work_cell(spec, robot, notes)
    if collision is not None:
        collision.check_configuration(q0_dofs, "start configuration")
        collision.check_configuration(goal_dofs, "goal configuration")
        for w in waypoints[:-1]:  # the stops before the goal (given, or their IK branch)
            if w.stop and w.q is not None:
                how = "" if w.path == "joint" else " (IK, continued from the start)"
                collision.check_configuration(robot.dofs_from_q(w.q[None, :])[0],
                                              f"configuration at stop '{w.label}'{how}")
    rate = as_number(spec, "controller.rate")
    law, law_choice = spec.get("controller.law"), None
    if law is None:  # no --controller, task file or configuration chose one
        # the task file's layer was merged (by name or file), not a URDF's <robot name>
        has_task = bool(spec.get("robot.name")) and task_file(robot.name) is not None
        law, law_choice = choose_law(robot, task, q0, goal, spec, task_file=has_task,
                                     posture=_posture(spec, robot, task, goal_dofs, waypoints))
        spec["controller.law"] = law  # a rebuilt plan (worker, variant) keeps the choice
        if not has_task:  # a task-file robot's output stays as it was (JSON: the reason)
            notes.append(f"controller {law} chosen: {law_choice} (give "
                         f"{option('controller')} to choose another)")
    if law not in CONTROLLERS:
        raise ConfigError(f"controller {law!r}: choose one of {', '.join(CONTROLLERS)}")
    own_gains = not task_file_gains  # given Kp/Kd are the user's (jtc's joint gains)
    if law != "jtpd" and task_file_gains:  # a task file's gains are J^T-PD ones: unused
        task_file_gains, last_notes = False, ()
    posture = None
    if LAWS[law].space == "joint":
        posture = _posture(spec, robot, task, goal_dofs, waypoints)
    if posture is not None:
        notes.append(
            f"the joint path of the line moves the {robot.nv - task.dim} joints that "
            f"{', '.join(task.components)} leave free toward the joint line from "
            f"{option('q0')} to {option('goal_q')}, so the motion ends at the goal "
            "configuration (its uncontrolled components reached too)"
        )
    timing = spec["task.timing"]
    check_timing(timing)
    if timing == "topp" and spec.get("task.order") not in (None, DEFAULTS["task.order"]):
        notes.append(
            f"{option('order')} {spec['task.order']} is not used by {option('timing')} topp: "
            "its timing is the smoothed TOPP-RA one, not a polynomial"
        )
    if timing != "topp" and spec.get("task.topp_grid") != DEFAULTS["task.topp_grid"]:
        notes.append(f"{option('topp_grid')} is read by {option('timing')} topp only")
    path = spec["task.path"]
    if path == "joint" and not waypoints:
        how = ("the given goal configuration" if spec.get("task.goal_q") is not None
               else "the goal configuration solved by IK from the goal pose")
        notes.append(f"joint-space move: straight in joint space from q0 to {how}")
    if LAWS[law].space == "joint":  # no null space: every joint has its own gains
        kp, kd, tuning = _joint_gains(spec, law, robot, q0_dofs, goal_dofs, rate, notes,
                                      own_gains)
        null_damping = 0.0
    elif law == "osc":
        _null_damping(spec, robot, task, q0_dofs, goal_dofs, rate, notes)  # its checks
        from planner.control.gains import require_task_inertia

        require_task_inertia(robot, task, q0_dofs, goal_dofs)
        kp, kd, tuning = _osc_gains(spec, task, rate, notes)
        # the null-space velocity gain k_n [1/s] of the resolved acceleration (redundant)
        null_damping = float(np.min(kd)) if robot.nv > task.dim else 0.0
    else:
        null_damping = _null_damping(spec, robot, task, q0_dofs, goal_dofs, rate, notes)
        kp, kd, tuning = _choose_gains(spec, robot, task, q0_dofs, goal_dofs, rate,
                                       null_damping)
        unused = [n for n in ("omega", "zeta") if spec.get(f"controller.{n}") is not None]
        if unused:
            notes.append(
                f"{' and '.join(option(n) for n in unused)} set the gains of "
                f"{option('controller')} osc and are not used by {option('controller')} "
                f"{law}; give {option('kp')}/{option('kd')} for its gains"
            )
    if tuning is not None and law == "jtpd":
        notes.append(
            f"automatic gains (omega {', '.join(f'{w:.3g}' for w in tuning.omega)} rad/s, "
            f"zeta {tuning.zeta:g}, h*l_max {tuning.hl_max:.2f} at {rate:g} Hz): "
            f"Kp {', '.join(f'{k:.3g}' for k in tuning.kp)}, "
            f"Kd {', '.join(f'{k:.3g}' for k in tuning.kd)}"
        )
        weak = tuning.weakness(robot.frame_name)
        if weak:
            notes.append(weak)
    pid = {n: spec.get(f"controller.{n}") for n in ("ki", "i_clamp", "ff_velocity_scale")}
    if LAWS[law].space == "joint":
        gains = Gains.create(kp, kd, robot.nv, null_damping, robot.dof_names)
        if law == "jtc":
            from planner.control.joint_gains import jtc_integral

            gains = gains.with_integral(*jtc_integral(
                robot, gains.kp, tuning, q0_dofs, goal_dofs, *pid.values()), robot.dof_names)
    else:
        gains = Gains.create(kp, kd, task.dim, null_damping, task.components)
    if law != "jtc" and any(v is not None for v in pid.values()):
        notes.append(f"{', '.join(option(n) for n, v in pid.items() if v is not None)} "
                     f"set the PID of {option('controller')} jtc and are not used by {law}")
    order = spec["task.order"]
    if order not in (3, 5):
        raise ConfigError(f"unsupported order {order!r}; choose 3 (cubic) or 5 (quintic)")
    settings = SimulationSettings(
        rate=rate,
        substeps=as_number(spec, "simulation.substeps", int),
        settle=as_number(spec, "simulation.settle"),
        integrator=spec["simulation.integrator"],
    )
    arrival = _arrival(spec, robot, task, q0, goal, notes)
    search = GASettings(
        t_min=as_number(spec, "search.t_min"),
        t_max=as_number(spec, "search.t_max"),
        population=as_number(spec, "search.population", int),
        generations=as_number(spec, "search.generations", int),
        elites=as_number(spec, "search.elites", int),
        tolerance=as_number(spec, "search.tolerance"),
        stall_generations=as_number(spec, "search.stall_generations", int),
        seed=as_number(spec, "search.seed", int),
        polish_resolution=as_number(spec, "search.polish_resolution"),
        objective=str(spec["search.objective"]),
    )
    if waypoints:
        from planner.build_sequence import shift_for_dwells

        search = shift_for_dwells(search, waypoints, notes)
    budget.check(settings, search, robot.nq, robot.nv, task.dim)  # before any allocation
    if any(k.startswith("robust.") and v is not None and v != DEFAULTS.get(k)
           for k, v in spec.items()):  # the robustness options given, checked up front
        from planner.evaluation.uncertainty import Uncertainty

        Uncertainty.from_spec(spec, search.seed)
    boundary = {}
    for key in ("v0", "vf", "a0", "af"):
        value = spec.get(f"task.{key}")
        boundary[key] = None if value is None else as_floats(value, key, task.dim, task.components)
    if order == 3 and (boundary["a0"] is not None or boundary["af"] is not None):
        raise ConfigError(
            f"boundary accelerations ({option('a0')}/{option('af')}) need {option('order')} 5"
        )
    if timing != "poly":
        moving = [k for k, v in boundary.items() if v is not None and np.any(v != 0.0)]
        if moving:
            raise ConfigError(
                f"{option('timing')} {timing} is rest to rest; drop {option(moving[0])} or use "
                f"{option('timing')} poly"
            )
    problem = PlanningProblem(
        robot=robot,
        task=task,
        gains=gains,
        q0=q0,
        goal=goal,
        order=int(order),
        settings=settings,
        arrival=arrival,
        **boundary,
        backend=spec["simulation.backend"],
        objective=search.objective,
        timing=timing,
        topp_grid=spec["task.topp_grid"],
        controller_law=law,
        collision=collision,
        waypoints=tuple(waypoints),
        path=path,
        goal_q=robot.q_from_dofs(goal_dofs),
        posture=posture,
    )
    return Plan(problem, search, spec, q0_dofs, goal_dofs,
                (*first_notes, *notes, *last_notes), tuning, task_file_gains, rebuild=build,
                law_choice=law_choice)


def _arrival(spec, robot: RobotModel, task, q0, goal, notes: list) -> ArrivalTolerance:
    """The arrival tolerances: the three given values, or (``arrival.band = "scaled"``)
    the task-scaled band of :func:`planner.evaluation.settling.scaled_arrival`."""
    band = spec.get("arrival.band", "fixed")
    if band not in ("fixed", "scaled"):
        raise ConfigError(f"{option('arrival_band')} {band!r}: choose fixed or scaled")
    if band == "fixed":
        return ArrivalTolerance(
            position=as_number(spec, "arrival.position"),
            orientation=as_number(spec, "arrival.orientation"),
            velocity=as_number(spec, "arrival.velocity"),
        )
    from types import SimpleNamespace

    from planner.evaluation.settling import scaled_arrival

    where = SimpleNamespace(robot=robot, task=task, q0=q0, goal=goal,
                            start=robot.frame_pose(q0))
    arrival = scaled_arrival(where)
    notes.append(f"arrival tolerances {arrival.rule} ({option('arrival_band')} scaled; "
                 f"{option('pos_tol')}, {option('rot_tol')} and {option('vel_tol')} "
                 "are not used)")
    return arrival


GAIN_MODES = ("auto", "manual")


def _posture(spec, robot: RobotModel, task: TaskSpace, goal_dofs, waypoints):
    """The goal configuration (DOF values) a joint-space law's path resolves the free
    joints toward: the given ``task.goal_q`` of a single move on an arm with more joints
    than controlled components; else None (a goal pose, a sequence, no freedom)."""
    if (spec.get("task.goal_q") is None or waypoints or robot.nv <= task.dim
            or spec.get("task.path") == "joint"):  # a joint move ends at goal_q anyway
        return None
    return np.array(goal_dofs, dtype=float)


def work_cell(spec, robot: RobotModel, notes: list):
    """The collision model of the plan's scene (``scene.file``: a path, a document or a list
    of obstacle tables; ``scene.obstacle``: a task file's inline obstacles), or None
    without a scene."""
    from os import fspath

    clearance = as_number(spec, "scene.clearance")
    if not (np.isfinite(clearance) and clearance >= 0):
        raise ConfigError(f"{option('clearance')} {clearance!r} must be >= 0 and finite [m]")
    given, inline = spec.get("scene.file"), spec.get("scene.obstacle")
    if given is None and inline is None:
        return None
    from planner.scene.collision import CollisionModel  # here: most plans have no scene
    from planner.scene.obstacles import Scene, load_scene, scene_from_data

    if given is None:
        scene = Scene(source="scene")
    elif isinstance(given, Scene):
        scene = given
    elif isinstance(given, str) or hasattr(given, "__fspath__"):
        scene = load_scene(fspath(given))
    else:
        scene = scene_from_data(given, ".", f"{option('scene')}")
    if inline:
        extra = scene_from_data(list(inline), ".", "[[scene.obstacle]] of the task")
        scene = Scene((*scene.obstacles, *extra.obstacles), scene.srdf, scene.ignore,
                      scene.source)
        names = [o.name for o in scene.obstacles]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ConfigError(f"two obstacles are named '{twice[0]}' (scene file and task)")
    model = CollisionModel(robot, scene, clearance)
    self_pairs = sum(1 for a, b in model.pairs if b < model.n_robot)
    notes.append(
        f"scene {scene.source}: {len(scene.obstacles)} obstacles, {len(model.pairs)} body "
        f"pairs checked ({self_pairs} between links"
        f"{', SRDF ' + model.srdf if model.srdf else ''}), clearance {clearance * 1e3:g} mm"
    )
    return model


def _omega_zeta(spec, law: str) -> tuple[np.ndarray | None, float]:
    """``controller.omega`` [rad/s] as numbers (None: the budget rule chooses) and
    ``controller.zeta`` [-] (default :data:`ZETA`) of the laws tuned by omega and zeta.

    Raises:
        ConfigError: manual gains without omega, or values that are not numbers.
    """
    zeta = ZETA if spec.get("controller.zeta") is None else as_number(spec, "controller.zeta")
    omega = spec.get("controller.omega")
    if omega is None and spec["controller.gains"] == "manual":
        raise ConfigError(
            f"{option('controller')} {law} with {option('gains')} manual needs {option('omega')}"
        )
    return (None if omega is None else as_floats(omega, "omega")), zeta


def _osc_gains(spec, task: TaskSpace, rate: float, notes: list):
    """(Kp, Kd, tuning) of the osc law: Kp = omega^2 [1/s^2], Kd = 2 zeta omega [1/s] per
    component; omega given (``controller.omega``) or by :func:`planner.control.gains.osc_gains`.
    J^T-PD gains (``controller.kp``/``kd``, of the task files) are in other units and
    not used."""
    from planner.control.osc_gains import osc_gains

    if not (np.isfinite(rate) and rate > 0):
        raise ConfigError(f"controller rate {rate!r} Hz must be positive")
    omega, zeta = _omega_zeta(spec, "osc")
    if omega is not None:
        if omega.size == 1:
            omega = np.full(task.dim, omega[0])
        if omega.size != task.dim:
            raise ConfigError(f"omega needs 1 or {task.dim} values ({', '.join(task.components)})")
    tuning = osc_gains(task, rate, omega, zeta)
    if spec.get("controller.kp") is not None:
        notes.append(
            f"the J^T-PD gains Kp/Kd given (task file or options) are not used by "
            f"{option('controller')} osc; its gains follow from {option('omega')} and "
            f"{option('zeta')}"
        )
    notes.append(
        f"osc gains (omega {', '.join(f'{w:.3g}' for w in tuning.omega)} rad/s, zeta "
        f"{tuning.zeta:g}, h*Kd {tuning.hl_max:.2f} at {rate:g} Hz): Kp "
        f"{', '.join(f'{k:.3g}' for k in tuning.kp)} 1/s^2, Kd "
        f"{', '.join(f'{k:.3g}' for k in tuning.kd)} 1/s"
    )
    return tuning.kp, tuning.kd, tuning


def _joint_gains(spec, law: str, robot, q0_dofs, goal_dofs, rate: float, notes: list,
                 own_gains: bool):
    """(Kp, Kd, tuning) of a joint-space law per joint, from omega (``controller.omega``)
    and zeta, or the budget rule (:func:`planner.control.joint_gains.joint_gains`). The
    task-space gains Kp/Kd (of the task files) are in other units and not used; jtc
    takes the user's Kp/Kd (``own_gains``) as its joint gains (tuning None)."""
    from planner.control.joint_gains import joint_gains

    kp, kd = spec.get("controller.kp"), spec.get("controller.kd")
    if law == "jtc" and own_gains and (kp is not None or kd is not None):
        if kp is None or kd is None:
            given, missing = ("kp", "kd") if kd is None else ("kd", "kp")
            raise ConfigError(f"{option(given)} is given without {option(missing)}; give "
                              "both, or neither for automatic gains")
        kp, kd = as_floats(kp, "kp"), as_floats(kd, "kd")
        notes.append(f"jtc joint gains given: Kp {', '.join(f'{k:.3g}' for k in kp)} N m/rad, "
                     f"Kd {', '.join(f'{k:.3g}' for k in kd)} N m s/rad")
        return kp, kd, None
    omega, zeta = _omega_zeta(spec, law)
    tuning = joint_gains(law, robot, q0_dofs, goal_dofs, rate, omega, zeta)
    if spec.get("controller.kp") is not None:
        notes.append(
            f"the task-space gains Kp/Kd given (task file or options) are not used by "
            f"{option('controller')} {law}; its joint gains follow from {option('omega')} and "
            f"{option('zeta')}"
        )
    unit = "1/s^2, 1/s" if law == "ctc" else "N m/rad, N m s/rad"
    notes.append(
        f"{law} joint gains (omega {', '.join(f'{w:.3g}' for w in tuning.omega)} rad/s, zeta "
        f"{tuning.zeta:g}, h*l_max {tuning.hl_max:.2f} at {rate:g} Hz): Kp "
        f"{', '.join(f'{k:.3g}' for k in tuning.kp)}, Kd "
        f"{', '.join(f'{k:.3g}' for k in tuning.kd)} ({unit})"
    )
    return tuning.kp, tuning.kd, tuning



def _null_damping(spec, robot, task, q0_dofs, goal_dofs, rate: float, notes: list) -> float:
    """The given null-space damping, else 1 N m s/rad, lowered under automatic gains to what
    the stability budget allows for this arm (:func:`planner.control.gains.null_damping_limit`)."""
    if spec.get("controller.null_damping") is not None:
        return as_number(spec, "controller.null_damping")
    if robot.nv <= task.dim or spec["controller.gains"] != "auto" or (
        spec.get("controller.kp") is not None
    ):
        return NULL_DAMPING
    from planner.control.gains import null_damping_limit

    if not (np.isfinite(rate) and rate > 0):
        raise ConfigError(f"controller rate {rate!r} Hz must be positive")
    cap = null_damping_limit(robot, task, q0_dofs, goal_dofs, rate)
    if cap >= NULL_DAMPING:
        return NULL_DAMPING
    d = float(f"{cap:.2g}")
    notes.append(f"null-space damping {d:g} N m s/rad (the stability budget of this arm)")
    return d


def _choose_gains(spec, robot, task, q0_dofs, goal_dofs, rate: float, null_damping: float):
    """(Kp, Kd, tuning): given gains win; without them ``controller.gains = auto``
    computes them with :func:`planner.control.gains.auto_gains` (tuning is then its result)."""
    mode = spec["controller.gains"]
    if mode not in GAIN_MODES:
        raise ConfigError(f"gains {mode!r}: choose one of {', '.join(GAIN_MODES)}")
    kp, kd = spec.get("controller.kp"), spec.get("controller.kd")
    if (kp is None) != (kd is None):
        given, missing = ("kp", "kd") if kd is None else ("kd", "kp")
        raise ConfigError(
            f"{option(given)} is given without {option(missing)}; give both, or neither for "
            f"automatic gains"
        )
    if kp is not None:
        return kp, kd, None
    if mode == "manual":
        raise ConfigError(
            f"{option('gains')} manual needs {option('kp')} and {option('kd')}; give them, or "
            f"use {option('gains')} auto"
        )
    from planner.control.gains import auto_gains

    if not (np.isfinite(rate) and rate > 0):
        raise ConfigError(f"controller rate {rate!r} Hz must be positive")
    tuning = auto_gains(robot, task, q0_dofs, goal_dofs, rate, null_damping)
    return tuning.kp, tuning.kd, tuning


PLACEHOLDER_JOINTS = 3  # equal limits on this many joints or more look like placeholders


def placeholder_notes(limits, overrides) -> list[str]:
    """A note when every joint has the same velocity or effort limit from the URDF (a
    description whose limits were filled in with one number, not the actuators' ratings):
    the answer then rests on that number. Limits the user set are not questioned."""
    given = {q for joint in overrides.values() for q in joint}
    out = []
    for quantity, unit in (("velocity", "rad/s or m/s"), ("effort", "N·m or N")):
        values = getattr(limits, quantity)
        if quantity in given or values.size < PLACEHOLDER_JOINTS or np.ptp(values) != 0.0:
            continue
        out.append(
            f"every joint has the same {quantity} limit in the URDF ({values[0]:g} {unit}): "
            "it looks like a placeholder, not the actuators' rating, and T_f rests on it; "
            f"give the real ones with {option('limit', f'JOINT.{quantity}=VALUE')}"
        )
    return out


def check_holding_torque(robot: RobotModel, dofs: np.ndarray, what: str) -> None:
    """Raise :class:`PostureBeyondLimit` when gravity alone needs more than a joint's effort
    limit at ``dofs`` (one value per DOF, [rad] or [m])."""
    q = robot.q_from_dofs(dofs)
    g = np.reshape(pin.computeGeneralizedGravity(robot.model, robot.data, q), -1)
    over = np.abs(g) > robot.limits.effort
    if over.any():
        k = int(np.argmax(np.abs(g) / robot.limits.effort))
        raise PostureBeyondLimit(what, robot.dof_names[k], float(g[k]),
                                 float(robot.limits.effort[k]))


