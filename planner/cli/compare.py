"""Command line: ``plan-compare`` -- the same planner on several robots, in one table.

``plan-compare --robots planar3,ur5 --orders 5 --out results`` plans every (robot, order)
pair of the suite on the robot's default task (``planner/tasks/<robot>.toml``) and
writes ``compare.md`` (Markdown table), ``compare.csv`` and ``compare.png`` (bar chart)
into the output folder, each atomically. A robot that cannot be planned (no limits in
its URDF, a floating base, no default task) is a row too, with the reason; no robot
stops the run.

Every job is the top-level function :func:`run_job` of a picklable :class:`Job`, and the
suite runs through a ``mapper`` (``map(run_job, jobs)``; builtin :func:`map` by default),
so a process pool or a cluster can run the jobs. A row depends only on its job (the GA
is seeded per job), never on which jobs ran before it or where; only the wall time
differs between runs.

Exit codes: 0 files written (skipped or infeasible robots are rows, not failures),
1 internal error, 2 bad input, 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from planner import __version__
from planner.cli.errors import OneLineParser, run_guarded
from planner.core.exceptions import (
    EXIT_OK,
    ConfigError,
    InputError,
    NoFeasiblePlan,
    PlannerError,
    UnknownName,
    option,
)
from planner.reference.polynomial import ORDER_NAMES
from planner.spec import config as spec_config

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
PROG = "plan-compare"
FILE_NAMES = {"markdown": "compare.md", "csv": "compare.csv", "chart": "compare.png"}

Mapper = Callable[[Callable[["Job"], "Row"], Iterable["Job"]], Iterable["Row"]]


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


@dataclass(frozen=True)
class Row:
    """The outcome of one :class:`Job`.

    Attributes:
        robot: robot name.
        order: polynomial order.
        status: "planned" (feasible T_f found), "infeasible" (none in the search
            interval; the values are those of the least-violating T_f), "skipped" (the
            robot cannot be planned) or "failed" (an error while planning).
        dof: degrees of freedom, None if the robot did not load.
        t_f: motion time in [s].
        active: the tightest constraint, "joint quantity".
        active_margin: its margin, fraction of the limit still free.
        effort_ratio: peak |tau| / tau_max over all joints and the whole run.
        velocity_ratio: peak |q_dot| / q_dot_max over all joints and the whole run.
        position_error: final end-effector position error in [m].
        orientation_error: final end-effector orientation error in [rad].
        toppra_bound: time-optimal duration of the same path with perfect tracking
            (TOPP-RA, on a grid where doubling changes it by < 0.1 %,
            :func:`planner.baselines.bounds.converged_toppra_bound`) in [s]; ``inf`` if no timing
            meets the limits.
        open_loop_bound: smallest T_f of the same polynomial with perfect tracking in [s].
        simulations: closed-loop simulations run by the search.
        wall_time: planning time (search and final rollout) in [s].
        arrival_time: when the end effector has arrived and the arm is at rest, in [s]
            from the start (None: not within the simulated horizon).
        warning: doubts about a planned T_f (at an end of the search interval).
        error: exception class behind a skipped or failed row.
        reason: why the row is skipped, failed or infeasible, or why a bound is missing.
        timing: the timing law (``poly``, ``topp``).
        controller: the torque law (``jtpd``, ``osc``).
    """

    robot: str
    order: int
    status: str
    dof: int | None = None
    t_f: float | None = None
    active: str = ""
    active_margin: float | None = None
    effort_ratio: float | None = None
    velocity_ratio: float | None = None
    position_error: float | None = None
    orientation_error: float | None = None
    toppra_bound: float | None = None
    open_loop_bound: float | None = None
    simulations: int | None = None
    wall_time: float | None = None
    arrival_time: float | None = None
    warning: str = ""
    error: str = ""
    reason: str = ""
    timing: str = "poly"
    controller: str = "jtpd"

    @property
    def bound_ratio(self) -> float | None:
        """T_f divided by the TOPP-RA bound (>= 1 up to discretisation)."""
        return self._over_bound(self.t_f)

    @property
    def arrival_ratio(self) -> float | None:
        """Arrival time divided by the TOPP-RA bound."""
        return self._over_bound(self.arrival_time)

    def _over_bound(self, x: float | None) -> float | None:
        if x is None or self.toppra_bound is None or not math.isfinite(self.toppra_bound):
            return None
        return x / self.toppra_bound


# ------------------------------------------------------------------ jobs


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
                f"no default task file planner/tasks/{job.robot}.toml; write one "
                "(docs/robots.md)",
                robot.nv,
            )
        spec = spec_config.merge(
            spec_config.load_toml(task), layer, {"task.order": job.order}, dict(job.overrides)
        )
        return config.build(spec)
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
        "simulations": int(problem.n_simulations),
        "wall_time": float(result.wall_time_s),
        "arrival_time": result.arrival_time,
        "warning": "; ".join(result.warnings),
    }


def path_bounds(problem) -> tuple[float | None, float | None, str]:
    """Perfect-tracking bounds of the problem's path: (TOPP-RA duration [s], open-loop
    polynomial T_f [s], note). A bound that cannot be computed is None and the note says
    why (for example a path through a singularity)."""
    try:
        from planner.baselines.bounds import converged_toppra_bound, joint_path, open_loop_bound
    except ImportError as exc:  # pragma: no cover - bounds.py ships with the planner
        return None, None, f"bounds not available ({exc})"
    try:
        path = joint_path(problem)
        ol = float(open_loop_bound(problem, path)) if problem.timing == "poly" else None
        bound, _ = converged_toppra_bound(problem, path)
        return float(bound), ol, ""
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


# ------------------------------------------------------------------ outputs

TABLE_COLUMNS = (
    "robot",
    "DOF",
    "timing",
    "controller",
    "T_f [s]",
    "arrival [s]",
    "active constraint",
    "peak abs(tau)/tau_max",
    "peak abs(qdot)/qdot_max",
    "final pos. error [mm]",
    "final rot. error [mrad]",
    "TOPP-RA bound [s]",
    "T_f / bound",
    "arrival / bound",
    "wall time [s]",
    "status",
)


def _fmt(x: float | int | None, spec: str) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return format(x, spec)


def _short(reason: str) -> str:
    """The first clause of a message: what is wrong, without the how-to-fix tail."""
    return reason.split("; ")[0]


def _scaled(x: float | None, factor: float) -> float | None:
    return None if x is None else x * factor


def markdown_table(rows: Sequence[Row]) -> str:
    """The rows as a Markdown table (one line per row, reasons shortened)."""

    def cell(text: str) -> str:
        return text.replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(TABLE_COLUMNS) + " |", "|" + "---|" * len(TABLE_COLUMNS)]
    for r in rows:
        if r.status == "planned":
            status = f"planned; warning: {_short(r.warning)}" if r.warning else "planned"
        else:
            why = _short(r.reason) if r.reason else ""
            status = f"{r.status}: {why}" if why else r.status
        values = [
            r.robot,
            _fmt(r.dof, "d"),
            ORDER_NAMES.get(r.order, str(r.order)) if r.timing == "poly" else r.timing,
            r.controller,
            _fmt(r.t_f, ".4f"),
            _fmt(r.arrival_time, ".3f"),
            r.active or "n/a",
            _fmt(r.effort_ratio, ".3f"),
            _fmt(r.velocity_ratio, ".3f"),
            _fmt(_scaled(r.position_error, 1e3), ".2g"),
            _fmt(_scaled(r.orientation_error, 1e3), ".2g"),
            _fmt(r.toppra_bound, ".4f"),
            _fmt(r.bound_ratio, ".3f"),
            _fmt(r.arrival_ratio, ".3f"),
            _fmt(r.wall_time, ".1f"),
            status,
        ]
        lines.append("| " + " | ".join(cell(v) for v in values) + " |")
    return "\n".join(lines) + "\n"


CSV_COLUMNS = tuple(f.name for f in fields(Row)) + ("bound_ratio", "arrival_ratio")


def csv_text(rows: Sequence[Row]) -> str:
    """The rows as CSV with a header line; SI units ([s], [m], [rad]); empty = n/a."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for r in rows:
        data = asdict(r)
        data["bound_ratio"] = r.bound_ratio
        data["arrival_ratio"] = r.arrival_ratio
        writer.writerow(["" if data[c] is None else _csv_value(data[c]) for c in CSV_COLUMNS])
    return buf.getvalue()


def _csv_value(x: Any) -> str:
    if isinstance(x, float):
        return "inf" if math.isinf(x) else repr(x)
    return str(x)


def bar_chart(rows: Sequence[Row], path: str | Path) -> None:
    """Bar chart of T_f and the TOPP-RA bound per row, written atomically as PNG.

    Rows without a T_f (skipped, failed) keep their place on the axis, labelled with
    their status.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planner.core.io import atomic_path

    x = np.arange(len(rows))
    t_f = [r.t_f if r.t_f is not None else 0.0 for r in rows]
    bound = [
        r.toppra_bound if r.toppra_bound is not None and math.isfinite(r.toppra_bound) else 0.0
        for r in rows
    ]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.6 * len(rows) + 2.0), 5.0), dpi=110)
    try:
        width = 0.4
        colors = ["tab:blue" if r.status == "planned" else "tab:orange" for r in rows]
        ax.bar(x - width / 2, t_f, width, color=colors, label="closed-loop T_f")
        ax.bar(x + width / 2, bound, width, color="0.6", hatch="//", label="TOPP-RA bound")
        top = max([*t_f, *bound, 1e-3])
        for k, r in enumerate(rows):
            if r.t_f is None:
                ax.text(k, 0.02 * top, r.status, rotation=90, ha="center", va="bottom",
                        color="tab:red", fontsize=8)
            elif r.status != "planned":
                ax.text(k - width / 2, t_f[k], r.status, rotation=90, ha="center",
                        va="bottom", color="tab:orange", fontsize=8)
        labels = [f"{r.robot} {_law(r)}" for r in rows]
        ax.set_xticks(x, labels, fontsize=8, rotation=35, ha="right", rotation_mode="anchor")
        ax.set_ylabel("motion time [s]")
        ax.set_title("Minimum motion time T_f (closed loop) and TOPP-RA bound of the same path")
        ax.set_ylim(0, 1.15 * top)
        ax.legend(loc="upper left", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
        fig.tight_layout()
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)


def _law(r: Row) -> str:
    """The timing (the order for poly) and, when not the paper's, the controller."""
    timing = ORDER_NAMES.get(r.order, str(r.order)) if r.timing == "poly" else r.timing
    return timing if r.controller == "jtpd" else f"{timing}/{r.controller}"


def write_outputs(rows: Sequence[Row], out_dir: str | Path, header: str = "") -> list[Path]:
    """Write the Markdown table, the CSV and the chart into ``out_dir`` atomically.

    Args:
        rows: the suite's rows.
        out_dir: output folder (created if missing; its parent must exist).
        header: Markdown text put above the table (for example the command line).

    Returns:
        The written paths: Markdown, CSV, PNG.
    """
    from planner.core.io import atomic_write_text

    out = Path(out_dir)
    out.mkdir(exist_ok=True)
    md, cs, png = (out / FILE_NAMES[k] for k in ("markdown", "csv", "chart"))
    atomic_write_text(md, (header + "\n\n" if header else "") + markdown_table(rows))
    atomic_write_text(cs, csv_text(rows))
    bar_chart(rows, png)
    return [md, cs, png]


# ------------------------------------------------------------------ command line


def get_argument_parser() -> argparse.ArgumentParser:
    """The parser of the ``plan-compare`` command."""
    p = OneLineParser(
        prog=PROG,
        description=(
            "Plan the minimum motion time T_f of every robot's default task "
            "(planner/tasks/ROBOT.toml) for each polynomial order, and write a Markdown "
            "table, a CSV file and a bar chart comparing T_f with the TOPP-RA bound of "
            "the same path. Robots that cannot be planned are rows with the reason."
        ),
        epilog="Exit codes: 0 files written (skipped or infeasible robots included), "
        "1 internal error, 2 bad input, 130 interrupted (Ctrl-C), 143 terminated (SIGTERM). "
        "See docs/robots.md.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    p.add_argument(
        "--robots",
        metavar="LIST",
        help="comma-separated robot names (planar3 or example-robot-data names) "
        f"[default: {','.join(SUITE)}, unless --task or --suite is given]",
    )
    p.add_argument(
        "--task",
        metavar="TOML",
        action="append",
        help="a task file of your own robot (a configuration naming [robot] urdf or name, "
        "docs/robots.md); repeatable",
    )
    p.add_argument(
        "--suite",
        metavar="TOML",
        help="a suite file: robots = [names], tasks = [task files relative to it]",
    )
    p.add_argument(
        "--orders",
        metavar="LIST",
        default=",".join(map(str, ORDERS)),
        help="comma-separated polynomial orders: 3 (cubic), 5 (quintic)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default="compare-results",
        help=f"output folder for {', '.join(FILE_NAMES.values())} (created if missing)",
    )
    g = p.add_argument_group("search (genetic algorithm, the same for every job)")
    g.add_argument("--population", type=int, metavar="N", default=20, help="population size")
    g.add_argument("--generations", type=int, metavar="N", default=20, help="generations")
    g.add_argument(
        "--elites",
        type=int,
        metavar="N",
        help="elite individuals [default: a quarter of the population, at least 1]",
    )
    g.add_argument("--seed", type=int, metavar="N", default=1, help="random seed of every job")
    p.add_argument("--timing", choices=("poly", "topp"), default="poly",
                   help="timing law of every job (poly: the --orders polynomials; topp: the "
                   "smoothed TOPP-RA timing, one job per robot)")
    p.add_argument("--controller", choices=("jtpd", "osc"), default="jtpd",
                   help="torque law of every job")
    p.add_argument(
        "--no-bounds",
        action="store_true",
        help="skip the TOPP-RA and open-loop bounds (their columns read n/a)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the jobs on a dask.distributed cluster whose scheduler listens at "
        "ADDRESS (tcp://HOST:PORT); the rows are the same as a local run",
    )
    p.add_argument("--quiet", action="store_true", help="print only the table")
    p.add_argument("--debug", action="store_true", help="show Python tracebacks on errors")
    return p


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
    from planner.control.controller import CONTROLLERS
    from planner.reference.timing import check_timing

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
    from planner.build import read_toml_document

    doc = read_toml_document(path)
    extra = set(doc) - {"robots", "tasks"}
    if extra:
        raise UnknownName(f"key of suite file '{path}'", sorted(extra)[0], ["robots", "tasks"])
    robots, tasks = doc.get("robots", []), doc.get("tasks", [])
    for key, value in (("robots", robots), ("tasks", tasks)):
        if not (isinstance(value, list) and all(isinstance(v, str) for v in value)):
            raise ConfigError(f"{path}: '{key}' must be a list of strings")
    return list(robots), [str(Path(path).parent / t) for t in tasks]


def jobs_from_args(args: argparse.Namespace) -> list[Job]:
    """The jobs the parsed ``plan-compare`` arguments ask for (see :func:`suite_jobs`)."""
    robots = _split(args.robots, "robots") if args.robots is not None else []
    tasks = list(args.task or [])
    if args.suite:
        more_robots, more_tasks = suite_file(args.suite)
        robots += [r for r in more_robots if r not in robots]
        tasks += more_tasks
    if args.robots is None and not tasks and not args.suite:
        robots = list(SUITE)
    return suite_jobs(
        robots,
        _orders(args.orders),
        population=args.population,
        generations=args.generations,
        elites=args.elites,
        seed=args.seed,
        bounds=not args.no_bounds,
        tasks=tasks,
        timing=args.timing,
        controller=args.controller,
    )


def _split(text: str, option_name: str) -> list[str]:
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise ConfigError(f"{option(option_name)} needs at least one value")
    return list(dict.fromkeys(items))


def _orders(text: str) -> list[int]:
    items = _split(text, "orders")
    bad = [i for i in items if i not in ("3", "5")]
    if bad:
        raise ConfigError(f"{option('orders')}: unsupported order '{bad[0]}'; choose 3 or 5")
    return [int(i) for i in items]


def select_mapper(args: argparse.Namespace) -> Mapper:
    """How the jobs are executed: builtin :func:`map` in this process, or a dask
    cluster with ``--scheduler`` (:func:`planner.search.parallel.dask_mapper`)."""
    if getattr(args, "scheduler", None):
        from planner.search.parallel import dask_mapper

        return dask_mapper(args.scheduler)
    return map


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``plan-compare``; returns the exit code."""
    return run_guarded(PROG, _run, argv)


def _run(argv: list[str]) -> int:
    from planner.core.io import check_writable, check_writable_dir

    args = get_argument_parser().parse_args(argv)
    check_writable_dir(args.out, "--out")
    if Path(args.out).is_dir():  # files already there must be regular files
        for name in FILE_NAMES.values():
            check_writable(Path(args.out) / name, "--out")
    jobs = jobs_from_args(args)
    mapper = select_mapper(args)
    start = time.perf_counter()

    def progress(k: int, row: Row) -> None:
        if args.quiet:
            return
        if row.t_f is not None:
            text = f"T_f = {row.t_f:.4f} s, TOPP-RA bound {_fmt(row.toppra_bound, '.4f')} s"
        else:
            text = _short(row.reason)
        print(f"[{k}/{len(jobs)}] {row.robot} {_law(row)}: {row.status}; {text}",
              file=sys.stderr)

    rows = run_suite(jobs, mapper, progress)
    header = (
        f"Generated by `{PROG} {' '.join(argv)}` (cl-planner {__version__}); "
        f"{len(rows)} jobs in {time.perf_counter() - start:.0f} s wall time."
    )
    written = write_outputs(rows, args.out, header)
    print(markdown_table(rows), end="")
    if not args.quiet:
        for path in written:
            print(f"wrote {path}", file=sys.stderr)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
