"""Running a suite of plans: the same planner on several robots and orders, one row each
(``plan-compare``, :func:`planner.compare`), locally, in processes or on dask."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.core.exceptions import (
    ConfigError,
    InputError,
    NoFeasiblePlan,
    PlannerError,
    SearchSettingError,
    UnknownName,
    option,
)
from planner.output.suite import Row
from planner.reference.polynomial import ORDER_NAMES
from planner.spec import config as spec_config

Mapper = Callable[[Callable[["Job"], "Row"], Iterable["Job"]], Iterable["Row"]]

SUITE = (
    "planar3",
    "ur5",
    "ur10",
    "panda",
    "kinova",
    "xarm7",
    "z1",
    "talos_arm",
    "double_pendulum",
    "talos",
)


ORDERS = (3, 5)


@dataclass(frozen=True)
class Job:
    """One (robot, order) task of the suite.

    Attributes:
        robot: robot name (:func:`planner.model.registry.resolve_robot`).
        order: polynomial order, 3 or 5.
        overrides: dotted specification keys applied over the robot's default task, as
            sorted (key, value) pairs (a tuple keeps the job hashable and picklable).
        bounds: also compute the perfect-tracking bounds of the path.
        task: a task file (a configuration TOML naming its robot: ``[robot] urdf = ...``
            relative to the file, or ``name = "ur5"``) used instead of the robot's
            default task; ``robot`` is then its label.
    """

    robot: str
    order: int
    overrides: tuple[tuple[str, Any], ...] = ()
    bounds: bool = True
    task: str | None = None


def make_jobs(
    robots: Sequence[str],
    orders: Sequence[int],
    overrides: dict[str, Any] | None = None,
    bounds: bool = True,
) -> list[Job]:
    """One job per (robot, order), robots outermost, in the given order."""
    frozen = tuple(sorted((overrides or {}).items()))
    return [Job(r, int(o), frozen, bounds) for r in robots for o in orders]


def run_job(job: Job) -> Row:
    """Plan one job. Never raises for a robot or task problem: the row says what happened.

    KeyboardInterrupt is not caught.
    """
    from planner.run import solve

    laws = dict(job.overrides)
    kind = {"timing": str(laws.get("task.timing", "poly")),
            "controller": str(laws.get("controller.law", "jtpd"))}
    try:
        plan = _build(job)
    except SearchSettingError:
        raise  # shared by every job: exit 2, as plan does
    except _Skip as skip:
        return Row(job.robot, job.order, "skipped", skip.dof, error=skip.error,
                   reason=skip.reason, **kind)
    except Exception as exc:  # noqa: BLE001 - one broken robot must not stop the suite
        return Row(job.robot, job.order, "failed", error=type(exc).__name__, reason=str(exc),
                   **kind)
    dof = plan.problem.robot.nv
    status, reason, error = "planned", "", ""
    try:
        result = solve(plan)
    except NoFeasiblePlan as exc:
        status, reason, error, result = "infeasible", str(exc), type(exc).__name__, exc.result
    except Exception as exc:  # noqa: BLE001
        return Row(job.robot, job.order, "failed", dof, error=type(exc).__name__,
                   reason=str(exc), **kind)
    values = _measure(result)
    toppra, open_loop, note = path_bounds(plan.problem) if job.bounds else (None, None, "")
    extra = {}
    if toppra is not None and not isinstance(toppra, float):
        extra = {"toppra_bound_error": toppra.error, "toppra_arrival": toppra.arrival}
        toppra = float(toppra.value)
    if note:
        reason = f"{reason}; {note}" if reason else note
    return Row(
        job.robot,
        job.order,
        status,
        dof,
        toppra_bound=toppra,
        open_loop_bound=open_loop,
        error=error,
        reason=reason,
        **kind,
        **values,
        **extra,
    )


class _Skip(Exception):
    def __init__(self, error: str, reason: str, dof: int | None = None):
        super().__init__(reason)
        self.error = error
        self.reason = reason
        self.dof = dof


def _build(job: Job):
    """The job's plan; :class:`_Skip` for a robot that cannot be planned."""
    from planner import build as config
    from planner.model.registry import robot_layer
    from planner.model.robot import RobotModel

    try:
        if job.task is not None:
            return config.build(
                spec_config.merge(
                    task_spec(job.task), {"task.order": job.order}, dict(job.overrides)
                )
            )
        layer = robot_layer(job.robot)
        task = spec_config.task_file(job.robot)
        if task is None:
            robot = RobotModel.from_urdf(
                layer["robot.urdf"], package_dirs=layer["robot.package_dirs"]
            )
            raise _Skip(
                "",
                f"no default task; write a task file ([robot] name = \"{job.robot}\", [task] "
                "q0 and goal_q) and give it with --task FILE (docs/robots.md)",
                robot.nv,
            )
        spec = spec_config.merge(
            spec_config.load_toml(task), layer, {"task.order": job.order}, dict(job.overrides)
        )
        return config.build(spec)
    except SearchSettingError:
        raise
    except InputError as exc:
        raise _Skip(type(exc).__name__, str(exc)) from None


def task_spec(path: str | Path) -> dict[str, Any]:
    """A user's task file as a specification: its URDF path made absolute (relative to the
    file), or its ``robot.name`` loaded by name with that robot's default task beneath.

    Raises:
        ConfigError: the file names no robot.
    """
    from planner.model.registry import available_robots, robot_layer

    spec = spec_config.load_toml(path)
    urdf = spec.get("robot.urdf")
    if urdf:
        spec["robot.urdf"] = str((Path(path).parent / str(urdf)).resolve())
        return spec
    name = spec.get("robot.name")
    if name in available_robots():
        default = spec_config.task_file(name)
        base = spec_config.load_toml(default) if default else {}
        return spec_config.merge(base, robot_layer(name), spec)
    raise ConfigError(
        f"task file '{path}' names no robot: give [robot] urdf = \"PATH\" (relative to the "
        "file) or name = \"ROBOT\" (planar3 or an example-robot-data name)"
    )


def task_label(path: str | Path) -> str:
    """A task file's label in the table: its ``robot.name``, else the file's stem."""

    return str(spec_config.load_toml(path).get("robot.name") or Path(path).stem)


def _measure(result) -> dict[str, Any]:
    """Table values of a plan result's recorded motion."""
    problem = result.plan.problem
    limits = problem.robot.limits
    ro = result.rollout
    active = result.active
    return {
        "t_f": float(result.t_f),
        "active": f"{active.joint} {active.quantity}",
        "active_margin": float(active.margin),
        "effort_ratio": float(np.max(np.abs(ro.tau) / limits.effort)),
        "velocity_ratio": float(np.max(np.abs(ro.v) / limits.velocity)),
        "position_error": float(ro.final_position_error),
        "orientation_error": float(ro.final_orientation_error),
        "simulations": int(result.simulations),
        "wall_time": float(result.wall_time_s),
        "arrival_time": result.arrival_time,
        "warning": "; ".join(result.warnings),
        "settle": None if result.horizon is None else float(result.horizon.settle),
    }


def path_bounds(problem) -> tuple[float | None, float | None, str]:
    """Perfect-tracking bounds of the problem's path: (TOPP-RA bound extrapolated to its
    grid limit, :class:`~planner.baselines.bounds.ExtrapolatedBound`, or inf; open-loop
    polynomial T_f [s], note). A bound that cannot be computed is None and the note says
    why (for example a path through a singularity)."""
    try:
        from planner.baselines.bounds import extrapolated_toppra_bound, joint_path, open_loop_bound
    except ImportError as exc:  # pragma: no cover - bounds.py ships with the planner
        return None, None, f"bounds not available ({exc})"
    try:
        path = joint_path(problem)
        ol = float(open_loop_bound(problem, path)) if problem.timing == "poly" else None
        bound = extrapolated_toppra_bound(problem, path)
        if not math.isfinite(bound.value):
            return math.inf, ol, ""
        return bound, ol, ""
    except PlannerError as exc:
        return None, None, f"no bound: {exc}"


def run_suite(
    jobs: Sequence[Job],
    mapper: Mapper = map,
    progress: Callable[[int, Row], None] | None = None,
) -> list[Row]:
    """Run every job through ``mapper`` and return the rows in job order.

    Args:
        jobs: the jobs.
        mapper: ``mapper(run_job, jobs)`` returns the rows in job order (builtin
            :func:`map`, ``multiprocessing.Pool.imap``, a cluster's map + gather, ...).
        progress: called with (1-based count, row) as each row arrives.
    """
    rows = []
    for k, row in enumerate(mapper(run_job, list(jobs)), start=1):
        rows.append(row)
        if progress is not None:
            progress(k, row)
    return rows


def suite_jobs(
    robots: Sequence[str],
    orders: Sequence[int] = ORDERS,
    *,
    population: int = 20,
    generations: int = 20,
    elites: int | None = None,
    seed: int = 1,
    bounds: bool = True,
    tasks: Sequence[str | Path] = (),
    timing: str = "poly",
    controller: str = "jtpd",
) -> list[Job]:
    """The jobs of a suite, checked before anything runs.

    Args:
        robots: robot names (planar3 or example-robot-data names).
        orders: polynomial orders, 3 and/or 5.
        population, generations, seed: GA settings of every job.
        elites: elite individuals; default a quarter of the population, at least 1.
        bounds: also compute the perfect-tracking bounds of each path.
        tasks: the user's task files (see :class:`Job`), planned after ``robots``.
        timing: timing law of every job; other than ``poly`` one job per robot (the
            order does not apply).
        controller: torque law of every job.

    Raises:
        UnknownName: a robot name is unknown.
        ConfigError: a bad order or GA setting.
    """
    from planner.model.registry import available_robots
    from planner.search.ga import GASettings

    known = set(available_robots())
    for name in robots:
        if name not in known:
            raise UnknownName(f"robot in {option('robots')}", name, available_robots())
    for order in orders:
        if order not in ORDER_NAMES:
            raise ConfigError(f"{option('orders')}: unsupported order '{order}'; choose 3 or 5")
    elites = max(1, round(population / 4)) if elites is None else elites
    GASettings(population=population, generations=generations, elites=elites, seed=seed)
    from planner.reference.timing import check_timing
    from planner.spec.laws import CONTROLLERS

    check_timing(timing)
    if controller not in CONTROLLERS:
        raise ConfigError(f"controller {controller!r}: choose one of {', '.join(CONTROLLERS)}")
    if timing != "poly":
        orders = list(orders)[:1] or [5]
    overrides = {
        "search.population": population,
        "search.generations": generations,
        "search.elites": elites,
        "search.seed": seed,
    }
    if timing != "poly":
        overrides["task.timing"] = timing
    if controller != "jtpd":
        overrides["controller.law"] = controller
    jobs = make_jobs(robots, orders, overrides, bounds=bounds)
    frozen = tuple(sorted(overrides.items()))
    for path in tasks:
        task_spec(path)  # checked now: a bad file is an input error, not a row
        label, file = task_label(path), str(Path(path).resolve())
        jobs += [Job(label, int(o), frozen, bounds, file) for o in orders]
    return jobs


def suite_file(path: str | Path) -> tuple[list[str], list[str]]:
    """Robot names and task files (relative to the suite file) of a suite TOML::

        robots = ["planar3", "ur5"]
        tasks = ["arms/my_arm.toml"]

    Raises:
        ConfigError: unreadable, or another key or a value of the wrong type.
    """
    from planner.spec.config import read_toml_document

    doc = read_toml_document(path)
    extra = set(doc) - {"robots", "tasks"}
    if extra:
        raise UnknownName(f"key of suite file '{path}'", sorted(extra)[0], ["robots", "tasks"])
    robots, tasks = doc.get("robots", []), doc.get("tasks", [])
    for key, value in (("robots", robots), ("tasks", tasks)):
        if not (isinstance(value, list) and all(isinstance(v, str) for v in value)):
            raise ConfigError(f"{path}: '{key}' must be a list of strings")
    return list(robots), [str(Path(path).parent / t) for t in tasks]
