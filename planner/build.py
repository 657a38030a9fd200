"""Plan specification: defaults, robot task files, TOML configuration and CLI values.

Every setting has a dotted key such as ``controller.kp``. Values are merged in this
order, later ones winning: built-in defaults, the robot's default task file
(``planner/tasks/<robot>.toml``), the ``--config`` file, then command-line options.
A TOML file uses the same sections and keys (see ``docs/configuration.md``).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from planner.control.controller import CONTROLLERS, Gains
from planner.core import budget
from planner.core.exceptions import (
    ConfigError,
    PostureBeyondLimit,
    UnknownName,
    UnstableGains,
    option,
)
from planner.evaluation.constraints import ArrivalTolerance
from planner.evaluation.problem import PlanningProblem
from planner.model.ik import solve_ik
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace, infer_components
from planner.reference.timing import check_timing
from planner.search.ga import GASettings
from planner.sim.simulator import SimulationSettings

DEFAULTS: dict[str, Any] = {
    "robot.urdf": None,
    "robot.name": None,
    "robot.frame": None,
    "robot.base_frame": None,
    "robot.components": None,
    "robot.lock": {},
    "robot.package_dirs": None,
    "robot.chain": None,
    "robot.srdf": None,
    "robot.group": None,
    "limits": {},
    "task.order": 5,
    "task.timing": "poly",
    "task.q0": None,
    "task.start_pose": None,
    "task.goal": None,
    "task.goal_q": None,
    "task.v0": None,
    "task.vf": None,
    "task.a0": None,
    "task.af": None,
    "controller.law": "jtpd",
    "controller.gains": "auto",
    "controller.kp": None,
    "controller.kd": None,
    "controller.null_damping": None,
    "controller.omega": None,
    "controller.zeta": None,
    "controller.rate": 1000.0,
    "simulation.substeps": 1,
    "simulation.integrator": "heun",
    "simulation.settle": 1.0,
    "simulation.backend": "auto",
    "arrival.position": 5e-3,
    "arrival.orientation": 1e-2,
    "arrival.velocity": 5e-2,
    "search.t_min": 0.2,
    "search.t_max": 5.0,
    "search.population": 20,
    "search.generations": 20,
    "search.elites": 5,
    "search.tolerance": 1e-8,
    "search.stall_generations": 0,
    "search.seed": 1,
    "search.polish_resolution": 1e-4,
    "search.objective": "arrival",
}

_SECTIONS = sorted({k.split(".")[0] for k in DEFAULTS})


def read_toml_document(path: str | Path) -> dict[str, Any]:
    """A TOML file as nested tables.

    Raises:
        ConfigError: missing or not a regular file, or bad TOML.
    """
    from planner.core.io import InputFileError, read_input_file

    p = Path(path)
    try:
        data = read_input_file(p, budget.MAX_TOML_BYTES)
    except InputFileError as exc:
        state = {
            "missing": "does not exist",
            "folder": "is not a regular file (a folder)",
            "special": exc.reason.replace("this ", "", 1),
        }.get(exc.kind, exc.reason)
        raise ConfigError(f"configuration file '{p}' {state}") from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"configuration file '{p}' is not valid TOML: {exc}") from None


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML configuration into dotted keys.

    Raises:
        ConfigError: missing file, bad TOML, or an unknown section or key.
    """
    return flatten(read_toml_document(path), str(path))


def flatten(raw: Mapping[str, Any], source: str) -> dict[str, Any]:
    """Nested TOML tables to dotted keys, checking names against :data:`DEFAULTS`."""
    from planner.spec.options import expected_type, shown_value

    out: dict[str, Any] = {}
    for section, table in raw.items():
        if section not in _SECTIONS:
            raise UnknownName(f"section in {source}", section, _SECTIONS)
        if section == "limits":
            if not isinstance(table, Mapping):
                raise ConfigError(f"{source}: [limits] must be a table of joints")
            for joint, values in table.items():
                if expected_type("limits", {joint: values}):
                    raise ConfigError(
                        f"{source}: [limits] {joint} = {shown_value(values)}: expected a "
                        "table of QUANTITY = number (lower, upper, velocity, effort)"
                    )
            out["limits"] = {j: dict(v) for j, v in table.items()}
            continue
        if not isinstance(table, Mapping):
            raise ConfigError(f"{source}: '{section}' must be a table")
        for key, value in table.items():
            dotted = f"{section}.{key}"
            if dotted not in DEFAULTS:
                valid = [k.split(".", 1)[1] for k in DEFAULTS if k.startswith(section + ".")]
                raise UnknownName(f"key in [{section}] of {source}", key, valid)
            expected = expected_type(dotted, value)
            if expected:
                raise ConfigError(
                    f"{source}: [{section}] {key} = {shown_value(value)}: expected {expected}"
                )
            out[dotted] = value
    return out


def task_file(robot_name: str) -> Path | None:
    """The default task file shipped for ``robot_name``, if any."""
    ref = resources.files("planner") / "tasks" / f"{robot_name}.toml"
    return Path(str(ref)) if ref.is_file() else None


_ALTERNATIVES = (("task.q0", "task.start_pose"), ("task.goal", "task.goal_q"))


def merge(*layers: Mapping[str, Any]) -> dict[str, Any]:
    """Later layers override earlier ones; ``limits`` and ``robot.lock`` merge per joint.

    A start (or goal) given one way in a later layer replaces one given the other way in an
    earlier layer: a ``--start-pose`` on the command line wins over a task file's ``q0``.
    """
    out: dict[str, Any] = {}
    for layer in layers:
        for a, b in _ALTERNATIVES:
            if layer.get(a) is not None and layer.get(b) is None:
                out.pop(b, None)
            elif layer.get(b) is not None and layer.get(a) is None:
                out.pop(a, None)
        for key, value in layer.items():
            if value is None:
                continue
            if key == "limits":
                merged = {j: dict(v) for j, v in out.get("limits", {}).items()}
                for j, v in value.items():
                    merged.setdefault(j, {}).update(v)
                out["limits"] = merged
            elif key == "robot.lock":
                out[key] = {**out.get(key, {}), **value}
            else:
                out[key] = value
    return out


def _floats(
    value: Any, key: str, n: int | None = None, labels: Sequence[str] = ()
) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"{key} = {value!r} must be a list of numbers") from None
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{key} = {arr.tolist()} must be finite numbers")
    if n is not None and arr.size != n:
        named = f" ({', '.join(labels)})" if labels else ""
        raise ConfigError(f"{key} needs {n} values{named}, got {arr.size}")
    return arr


def _number(spec: Mapping[str, Any], key: str, kind: type = float) -> Any:
    value = spec[key]
    try:
        x = kind(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{key} = {value!r} is not a number") from None
    # NaN passes here: each setting's own check rejects it and names the valid range.
    if kind is int and float(value) != x:
        raise ConfigError(f"{key} = {value!r} must be an integer")
    return x


def locked_values(spec: Mapping[str, Any]) -> dict[str, float]:
    """The ``robot.lock`` values in [rad] or [m], checked finite.

    Raises:
        ConfigError: a value that is not a finite number.
    """
    out = {}
    for joint, value in spec.get("robot.lock", {}).items():
        try:
            x = float(value)
        except (TypeError, ValueError):
            x = math.nan
        if not math.isfinite(x):
            raise ConfigError(
                f"{option('lock', f'{joint}=VALUE')}: {value!r} must be a finite number [rad or m]"
            )
        out[joint] = x
    return out


@dataclass
class Plan:
    """Everything :func:`build` resolved from a specification.

    Attributes:
        problem: the planning problem.
        search: GA settings.
        spec: the merged specification (dotted keys).
        q0_dofs: start joint values per DOF.
        goal_q_dofs: joint values reaching the goal (given, or found by IK).
        notes: human-readable remarks (defaults applied, IK used, ...).
        tuning: the :class:`~planner.control.gains.GainTuning` behind automatic gains, else None.
        task_file_gains: the gains are the robot's default task file's (tuned for that
            file's start and goal), not given by the user nor computed for this task.
    """

    problem: PlanningProblem
    search: GASettings
    spec: dict[str, Any]
    q0_dofs: np.ndarray
    goal_q_dofs: np.ndarray
    notes: list[str] = field(default_factory=list)
    tuning: Any = None
    task_file_gains: bool = False


def build(spec: Mapping[str, Any], robot: RobotModel | None = None) -> Plan:
    """Resolve a merged specification into a :class:`Plan`.

    Args:
        spec: dotted keys (see :data:`DEFAULTS`), already merged.
        robot: a loaded robot; if None it is loaded from ``robot.urdf``.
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

    # Task components are inferred at the start (or neutral) configuration.
    probe = spec.get("task.q0")
    joints = robot.dof_names
    probe_dofs = (
        _floats(probe, "q0", robot.nv, joints) if probe is not None else robot.neutral_dofs()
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
            _floats(spec["task.start_pose"], "start_pose"),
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

    if spec.get("task.goal_q") is not None:
        goal_dofs = _floats(spec["task.goal_q"], "goal_q", robot.nv, joints)
        robot.check_within_limits(goal_dofs, "goal configuration")
        goal = robot.frame_pose(robot.q_from_dofs(goal_dofs))
    elif spec.get("task.goal") is not None:
        goal = task.goal_pose(_floats(spec["task.goal"], "goal"), start)
        goal_dofs = solve_ik(
            robot, task, goal, [q0_dofs], what=f"the goal pose of frame '{robot.frame_name}'"
        )
    else:
        raise ConfigError(
            f"no goal for robot '{robot.name}'{no_task}; give {option('goal')} with {task.dim} "
            f"values ({', '.join(task.components)}) or {option('goal_q')} with {robot.nv} joint "
            "values"
        )

    check_holding_torque(robot, goal_dofs, "goal configuration")
    rate = _number(spec, "controller.rate")
    law = spec["controller.law"]
    if law not in CONTROLLERS:
        raise ConfigError(f"controller {law!r}: choose one of {', '.join(CONTROLLERS)}")
    timing = spec["task.timing"]
    check_timing(timing)
    null_damping = _null_damping(spec, robot, task, q0_dofs, goal_dofs, rate, notes)
    if law == "osc":
        kp, kd, tuning = _osc_gains(spec, task, rate, notes)
        # the null-space velocity gain k_n [1/s] of the resolved acceleration (redundant)
        null_damping = float(np.min(kd)) if robot.nv > task.dim else 0.0
    else:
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
    gains = Gains.create(kp, kd, task.dim, null_damping, task.components)
    order = spec["task.order"]
    if order not in (3, 5):
        raise ConfigError(f"unsupported order {order!r}; choose 3 (cubic) or 5 (quintic)")
    settings = SimulationSettings(
        rate=rate,
        substeps=_number(spec, "simulation.substeps", int),
        settle=_number(spec, "simulation.settle"),
        integrator=spec["simulation.integrator"],
    )
    arrival = ArrivalTolerance(
        position=_number(spec, "arrival.position"),
        orientation=_number(spec, "arrival.orientation"),
        velocity=_number(spec, "arrival.velocity"),
    )
    search = GASettings(
        t_min=_number(spec, "search.t_min"),
        t_max=_number(spec, "search.t_max"),
        population=_number(spec, "search.population", int),
        generations=_number(spec, "search.generations", int),
        elites=_number(spec, "search.elites", int),
        tolerance=_number(spec, "search.tolerance"),
        stall_generations=_number(spec, "search.stall_generations", int),
        seed=_number(spec, "search.seed", int),
        polish_resolution=_number(spec, "search.polish_resolution"),
        objective=str(spec["search.objective"]),
    )
    budget.check(settings, search, robot.nq, robot.nv, task.dim)  # before any allocation
    boundary = {}
    for key in ("v0", "vf", "a0", "af"):
        value = spec.get(f"task.{key}")
        boundary[key] = None if value is None else _floats(value, key, task.dim, task.components)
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
        controller_law=law,
    )
    return Plan(problem, search, spec, q0_dofs, goal_dofs, notes, tuning)


GAIN_MODES = ("auto", "manual")


def _osc_gains(spec, task: TaskSpace, rate: float, notes: list):
    """(Kp, Kd, tuning) of the osc law: Kp = omega^2 [1/s^2], Kd = 2 zeta omega [1/s] per
    component; omega given (``controller.omega``) or by :func:`planner.control.gains.osc_gains`.
    J^T-PD gains (``controller.kp``/``kd``, of the task files) are in other units and
    not used."""
    from planner.control.gains import DEFAULT_RULE, osc_gains

    if not (np.isfinite(rate) and rate > 0):
        raise ConfigError(f"controller rate {rate!r} Hz must be positive")
    zeta = DEFAULT_RULE.zeta if spec.get("controller.zeta") is None else _number(
        spec, "controller.zeta")
    omega = spec.get("controller.omega")
    if omega is None and spec["controller.gains"] == "manual":
        raise ConfigError(
            f"{option('controller')} osc with {option('gains')} manual needs {option('omega')}"
        )
    if omega is not None:
        omega = _floats(omega, "omega")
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
NULL_DAMPING = 1.0  # [N m s/rad] when not given, capped by the budget under automatic gains


def _null_damping(spec, robot, task, q0_dofs, goal_dofs, rate: float, notes: list) -> float:
    """The given null-space damping, else 1 N m s/rad, lowered under automatic gains to what
    the stability budget allows for this arm (:func:`planner.control.gains.null_damping_limit`)."""
    if spec.get("controller.null_damping") is not None:
        return _number(spec, "controller.null_damping")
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


def _check_reference(problem: PlanningProblem, duration: float) -> None:
    """The reference of the slowest motion must be finite: with a motion time too short
    for the boundary values (or absurd boundary values) its polynomial overflows, every
    run diverges, and the gains are not to blame.

    Raises:
        ConfigError: the reference, or its first two derivatives, is not finite.
    """
    t = np.linspace(0.0, duration, 101)
    with np.errstate(all="ignore"):
        poly = problem.reference(duration).poly
        finite = all(np.all(np.isfinite(poly.evaluate(t, d))) for d in range(3))
    if not finite:
        raise ConfigError(
            f"the reference trajectory for the slowest motion, T_f = {duration:g} s "
            f"({option('t_max')}), is not finite: the motion time is too short for the "
            f"start, goal and boundary values; raise {option('t_min')} and "
            f"{option('t_max')}, or lower {option('v0')}/{option('vf')}/{option('a0')}/"
            f"{option('af')}"
        )


def check_stable(plan: Plan) -> None:
    """Simulate the slowest motion of the search interval (T_f = t_max) once, before the
    GA, and fail fast if even that diverges: then no T_f can be feasible, and the cause
    is the gains being too high for the controller rate, not the search interval.

    Raises:
        UnstableGains: the closed loop diverged (exit code 2).
    """
    problem = plan.problem
    t_max = plan.search.t_max
    slowest = tuple(hi for _, hi in problem.shape_bounds)  # the smoothest shape
    if not slowest:
        _check_reference(problem, t_max)
    rollout = problem.rollout((t_max, *slowest) if slowest else t_max)
    if rollout.diverged:
        gains = problem.gains
        raise UnstableGains(
            problem.settings.rate,
            t_max,
            float(rollout.t[-1]) if rollout.n_samples else 0.0,
            float(np.max(gains.kp)),
            float(np.max(gains.kd)),
            from_task_file=plan.task_file_gains,
        )
