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
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from planner import __version__
from planner.cli.errors import OneLineParser, print_stdout, run_guarded
from planner.core.exceptions import (
    EXIT_OK,
    ConfigError,
    option,
)
from planner.output.suite import FILE_NAMES, Row, _fmt, _law, _short, markdown_table, write_outputs
from planner.suite import ORDERS, SUITE, Job, Mapper, run_suite, suite_file, suite_jobs

PROG = "plan-compare"


# ------------------------------------------------------------------ jobs


# ------------------------------------------------------------------ outputs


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
    print_stdout(markdown_table(rows), end="")
    if not args.quiet:
        for path in written:
            print(f"wrote {path}", file=sys.stderr)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
