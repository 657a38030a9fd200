"""The library's entry points: :func:`plan`, :func:`build_plan`, :func:`compare`.

::

    import planner
    result = planner.plan("urdf/planar3.urdf", order=5)
    print(result.t_f, result.active)

A robot is a URDF path, a robot name (``"planar3"``, ``"ur5"``, ...: its default task
file applies, as with ``plan --robot``), a ``pinocchio.Model`` or a
:class:`~planner.model.robot.RobotModel`. Every keyword mirrors a ``plan`` option
(:mod:`planner.spec.options`) with the same default; the ``plan`` command is a thin layer
over these functions and gives the same T_f bit for bit.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pinocchio as pin

from planner import build as config
from planner.core.exceptions import ConfigError, option, render
from planner.model.robot import RobotModel
from planner.output.result import PlanResult
from planner.search.ga import GenerationRecord
from planner.search.plan import Plan
from planner.spec import config as spec_config
from planner.spec.options import BY_NAME, check_keywords

logger = logging.getLogger("planner")

RobotLike = str | os.PathLike | pin.Model | RobotModel


def _robot_layers(robot: RobotLike) -> tuple[list[dict[str, Any]], RobotModel | None]:
    """Specification layers that load ``robot`` (its default task first), or a model."""
    from planner.model.registry import LOCAL_ROBOTS, available_robots, registered_name, robot_layer

    if isinstance(robot, RobotModel):
        return [{"robot.name": robot.name}], robot
    if isinstance(robot, pin.Model):
        return [], None
    if not isinstance(robot, (str, os.PathLike)):
        raise ConfigError(
            f"robot must be a URDF path, a robot name or a pinocchio.Model, "
            f"not {type(robot).__name__}"
        )
    text = os.fspath(robot)
    is_name = not os.path.exists(text) and os.sep not in text and not text.endswith(".urdf")
    if is_name and (text in LOCAL_ROBOTS or text in available_robots()):
        layer = robot_layer(text)
        name = text
    else:
        if is_name:
            from planner.core.exceptions import UnknownName

            raise UnknownName("robot", text, available_robots())
        layer = {"robot.urdf": text}
        name = registered_name(text)
    layers = []
    task = spec_config.task_file(name) if name else None
    if task is not None:
        layers.append({**spec_config.load_toml(task), "robot.name": name})
    layers.append(layer)
    return layers, None


def options_to_spec(options: Mapping[str, Any]) -> dict[str, Any]:
    """Dotted specification keys from :func:`plan` keywords (already checked)."""
    from planner.spec.options import KIND_OF_KEY, expected_type, shown_value

    spec: dict[str, Any] = {}
    for name, value in options.items():
        if name == "config" and value is not None and not isinstance(value, (str, os.PathLike)):
            raise ConfigError(f"{option('config')} = {shown_value(value)}: expected a file path")
        if value is None or name in ("config", "progress", "workers"):
            continue
        key = {"limits": "limits", "package_dirs": "robot.package_dirs", "name": "robot.name",
               "segments": "task.segments"}.get(
            name, BY_NAME[name].key if name in BY_NAME else None
        )
        expected = expected_type(key, value) if key in KIND_OF_KEY else None
        if expected:
            raise ConfigError(f"{option(name)} = {shown_value(value)}: expected {expected}")
        if name == "limits":
            spec["limits"] = {j: dict(v) for j, v in value.items()}
        elif name == "package_dirs":
            spec["robot.package_dirs"] = [str(d) for d in value]
        elif name == "name":
            spec["robot.name"] = str(value)
        elif name == "segments":
            spec["task.segments"] = [dict(v) for v in value]
        elif name == "components" and isinstance(value, str):
            spec["robot.components"] = [c for c in value.split(",") if c.strip()]
        else:
            spec[BY_NAME[name].key] = value
    return spec


def build_plan(robot: RobotLike | None, **options: Any) -> Plan:
    """Resolve a robot and options into a :class:`~planner.build.Plan`, without searching.

    Args:
        robot: URDF path, robot name, ``pinocchio.Model`` or RobotModel; None takes
            ``robot.urdf`` of the ``config`` file.
        **options: the keywords of :func:`plan` except ``progress`` and ``workers``.

    Raises:
        TypeError: an unknown keyword (the message names the closest valid one).
        InputError: a bad value (a subclass of :class:`~planner.core.exceptions.PlannerError`).
    """
    check_keywords(options, "planner.build_plan()")
    from_options = options_to_spec(options)  # first: a bad value is named before any file is read
    user = spec_config.load_toml(options["config"]) if options.get("config") is not None else {}
    if robot is None:
        robot = user.get("robot.urdf")
        if robot is None:
            raise ConfigError(
                f"no robot given; give {option('urdf', 'PATH')} or {option('robot', 'NAME')}"
            )
    layers, model = _robot_layers(robot)
    given = {**user, **from_options}
    if given.get("arrival.band") == "scaled":  # it derives all three: none may be given too
        fixed = [n for n in ("pos_tol", "rot_tol", "vel_tol")
                 if BY_NAME[n].key in given]
        if fixed:
            raise ConfigError(f"{option('arrival_band')} scaled derives the arrival "
                              f"tolerances from the task; drop {option(fixed[0])} or use "
                              f"{option('arrival_band')} fixed")
    spec = spec_config.merge(*layers, given)
    task_gains = "controller.kp" in spec and "controller.kp" not in given
    retune = task_gains and given.get("controller.gains") == "auto"
    if retune:  # an explicit gains = auto tunes for this task over the task file's gains
        for key in ("controller.kp", "controller.kd", "controller.null_damping"):
            if key not in given:
                spec.pop(key, None)
    if options.get("package_dirs") is not None:
        robot_dirs = next(
            (x["robot.package_dirs"] for x in layers if "robot.package_dirs" in x), []
        )
        spec["robot.package_dirs"] = [*map(str, options["package_dirs"]), *robot_dirs]
    if isinstance(robot, pin.Model):
        model = RobotModel.from_model(
            robot,
            name=spec.get("robot.name"),
            frame=spec.get("robot.frame"),
            base_frame=spec.get("robot.base_frame"),
            locked=spec_config.locked_values(spec),
            limit_overrides=spec.get("limits", {}),
        )
    task_file_gains = task_gains and not retune
    moved = [k for k in ("task.q0", "task.start_pose", "task.goal", "task.goal_q") if k in given]
    last = [
        f"the gains are the robot's task-file gains, chosen for its own start and goal; "
        f"{option('gains', 'auto')} tunes them for this task"
    ] if task_file_gains and moved else []
    first = [f"{option('gains', 'auto')}: gains tuned for this task instead "
             "of the robot's task-file gains"] if retune else []
    plan = config.build(spec, robot=model, task_file_gains=task_file_gains,
                        first_notes=first, last_notes=last)
    for note in plan.notes:
        logger.info("%s", render(note))
    return plan


def default_workers(plan: Plan) -> int:
    """Processes for the population: one per core on the Python backend (at most one per
    individual), one when the compiled kernel already spreads each generation over the
    cores."""
    if plan.problem.backend_name == "compiled":
        return 1
    from planner.core.budget import usable_cores

    return max(1, min(usable_cores(), plan.search.population))


def resolve_workers(plan: Plan, workers: int | None) -> tuple[int, str | None]:
    """The worker processes to start for ``plan``: the default, or ``workers`` capped at
    what can be used (the cores, the population), with a note saying so.

    Raises:
        ConfigError: ``workers`` is not a positive integer.
    """
    from planner.core.budget import usable_workers
    from planner.search.parallel import check_workers

    if workers is None:
        return default_workers(plan), None
    return usable_workers(check_workers(workers), plan.search.population)


def plan(
    robot: RobotLike | None = None,
    *,
    progress: Callable[[GenerationRecord], None] | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    **options: Any,
) -> PlanResult:
    """Find the minimum motion time T_f of a robot's end-effector trajectory under closed-
    loop control.

    Args:
        robot: URDF path, robot name (``"planar3"``, ``"ur5"``, ...), ``pinocchio.Model``
            or :class:`~planner.model.robot.RobotModel`.
        progress: called after every GA generation with a
            :class:`~planner.search.ga.GenerationRecord`.
        workers: processes evaluating the population; default: one per core on the
            Python backend, one with the compiled kernel.
        scheduler: a dask.distributed scheduler address (``tcp://HOST:PORT``) or
            ``Client`` running a robust plan's sample runs (docs/robustness.md).
        **options: the ``plan`` options in snake_case (``order``, ``q0``, ``goal``,
            ``goal_q``, ``path``, ``frame``, ``kp``, ``kd``, ``t_max``, ``population``, ``seed``,
            ``backend``, ...; see ``docs/api.md``), plus ``config`` (a TOML file),
            ``limits`` (``{joint: {quantity: value}}``), ``lock`` (``{joint: value}``),
            ``package_dirs`` and ``name``.

    Returns:
        The best feasible T_f and its simulated motion; with an uncertainty stated
        (``payload``, ``mass_error``, ... ``samples``) the robust plan, whose
        ``robustness`` is the :class:`~planner.output.robust.RobustResult` (nominal and
        robust side by side, the worst sample per constraint).

    Raises:
        TypeError: an unknown keyword.
        InputError: a bad robot, task or option value.
        NoFeasiblePlan: no T_f in [t_min, t_max] passed; ``exc.result`` holds the
            least-violating one.
    """
    from planner.run import solve

    check_keywords({**options, "progress": progress, "workers": workers,
                    "scheduler": scheduler})
    resolved = build_plan(robot, **options)
    n, note = resolve_workers(resolved, workers)
    if note:
        logger.info("%s", render(note))
    from planner.run import robust_requested, solve_robust

    if robust_requested(resolved.spec):  # docs/robustness.md
        return solve_robust(resolved, progress=progress, workers=n, scheduler=scheduler).robust
    if scheduler is not None:
        raise ConfigError("scheduler runs the sample runs of a robust plan: state an "
                          "uncertainty (payload, mass_error, ...); planner.front and "
                          "planner.minimise take their own scheduler")
    return solve(resolved, progress=progress, workers=n)


def compare(
    robots: Sequence[str],
    orders: Sequence[int] = (3, 5),
    *,
    population: int = 20,
    generations: int = 20,
    elites: int | None = None,
    seed: int = 1,
    bounds: bool = True,
    mapper: Callable | None = None,
    progress: Callable | None = None,
) -> list:
    """Plan every (robot, order) pair on the robots' default tasks.

    Args:
        robots: robot names with a default task file (``planner/tasks/NAME.toml``).
        orders: polynomial orders, 3 and/or 5.
        population, generations, seed: GA settings of every job.
        elites: elite individuals; default a quarter of the population, at least 1.
        bounds: also compute the TOPP-RA and open-loop bounds of each path.
        mapper: ``mapper(fn, jobs)`` running the jobs (builtin ``map`` by default; see
            :func:`planner.search.parallel.dask_mapper` for a cluster).
        progress: called with (1-based count, row) as each row arrives.

    Returns:
        One :class:`planner.output.suite.Row` per job, robots outermost. A robot that cannot
        be planned is a row with its reason, never an exception.
    """
    from planner.suite import run_suite, suite_jobs

    jobs = suite_jobs(
        list(robots),
        [int(o) for o in orders],
        population=population,
        generations=generations,
        elites=elites,
        seed=seed,
        bounds=bounds,
    )
    return run_suite(jobs, mapper or map, progress)


def task_options(name: str) -> dict[str, Any]:
    """The default task of a named robot as :func:`plan` keywords, to reuse on a model
    loaded elsewhere: ``planner.plan(model, **planner.task_options("ur5"))``."""
    path = spec_config.task_file(name)
    if path is None:
        from planner.core.exceptions import UnknownName
        from planner.model.registry import robots_with_default_task

        raise UnknownName("robot with a default task", name, robots_with_default_task())
    by_key = {o.key: o.name for o in BY_NAME.values() if o.key}
    out: dict[str, Any] = {}
    for key, value in spec_config.load_toml(Path(path)).items():
        if key == "limits":
            out["limits"] = value
        elif key == "robot.package_dirs":
            out["package_dirs"] = value
        elif key in by_key:
            out[by_key[key]] = value
    return out
