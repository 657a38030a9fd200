"""Command line: ``plan --urdf urdf/planar3.urdf --order 5``.

Exit codes: 0 plan found, 1 internal error, 2 bad input, 3 no feasible T_f in the
search interval, 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
"""

from __future__ import annotations

import os
import sys

# NumPy's OpenBLAS starts a thread per core that spins after each call; this process's
# matrices are small (no BLAS threading pays) and its rollouts already use every core,
# so those threads only take CPU from them (planar3: 3-6 % less wall and CPU time). Set
# before NumPy loads; a value the user gives is kept; pool workers inherit it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# Heavy modules (NumPy, Pinocchio, pymoo: the option table imports the configuration)
# load inside main(), where Ctrl-C already gives the one-line message, and Ctrl-C during
# the few light imports here gives it too: no traceback from the first moment of a run
# on (only the interpreter's own start-up, before this line, is out of reach).
try:
    import argparse
    from collections.abc import Sequence
    from typing import TYPE_CHECKING, Any

    from planner import __version__
    from planner.cli.errors import OneLineParser, print_stdout, run_guarded
    from planner.core.exceptions import EXIT_OK, ConfigError, render
except KeyboardInterrupt:  # pragma: no cover - timing dependent, tested in a loop
    sys.stderr.write("plan: interrupted; no file was left half-written\n")
    raise SystemExit(130) from None

if TYPE_CHECKING:
    from planner.spec.options import Option

_GROUPS = {
    "robot": "robot",
    "task": "task",
    "controller and simulation": "controller and simulation",
    "search": "search (a genetic algorithm; with --timing topp a nested bracketed search)",
    "robustness": "robustness (docs/robustness.md)",
}


def _add_option(group: argparse._ArgumentGroup, o: Option) -> None:
    from planner.spec.options import help_text

    kw: dict[str, Any] = {"help": help_text(o)}
    if o.kind in ("float", "int"):
        kw.update(type=float if o.kind == "float" else int, metavar=o.metavar)
    elif o.kind == "floats":
        kw.update(nargs="+", metavar=o.metavar)
    elif o.kind in ("assign", "limits", "dirs"):
        kw.update(action="append", metavar=o.metavar)
    elif o.kind == "choice":
        kw.update(choices=o.choices)
    else:
        kw.update(metavar=o.metavar)
    group.add_argument(o.flag, **kw)


def get_argument_parser() -> argparse.ArgumentParser:
    """The parser of the ``plan`` command (its options: :data:`planner.spec.options.OPTIONS`)."""
    from planner.spec.options import OPTIONS

    p = OneLineParser(
        prog="plan",
        description=(
            "Find the minimum motion time T_f of a polynomial end-effector trajectory that "
            "a robot driven by a task-space J^T-PD controller with gravity compensation "
            "executes in simulation without breaking any joint position, velocity or "
            "torque limit, and arriving at the goal. A genetic algorithm (pymoo) searches "
            "T_f. Lists of numbers may be given space- or comma-separated."
        ),
        epilog="Exit codes: 0 plan found, 1 internal error, 2 bad input, "
        "3 no feasible T_f in the search interval, 130 interrupted (Ctrl-C), "
        "143 terminated (SIGTERM).",
        argument_default=argparse.SUPPRESS,
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    groups = {key: p.add_argument_group(title) for key, title in _GROUPS.items()}
    g = groups["robot"]
    src = g.add_mutually_exclusive_group()
    src.add_argument("--urdf", metavar="PATH", help="URDF file of a fixed-base arm")
    src.add_argument(
        "--robot",
        metavar="NAME",
        help="robot by name (planar3 or an example-robot-data arm, with its default "
        "task); see docs/robots.md",
    )
    g.add_argument(
        "--config",
        metavar="TOML",
        help="configuration file (docs/configuration.md); command-line options override it",
    )
    g.add_argument(
        "--limits", metavar="TOML", help="file of [limits.JOINT] tables overriding URDF limits"
    )
    for o in OPTIONS:
        _add_option(groups[o.group], o)
    g = p.add_argument_group("output")
    g.add_argument("--json", metavar="PATH", help="write the full result (docs/result-json.md)")
    g.add_argument("--trajectory", metavar="FILE",
                   help="write the simulated joint trajectory (t, q, q̇, q̈, τ per "
                   "controller tick): FILE.csv, or FILE.json as a ROS JointTrajectory "
                   "(docs/result-json.md); FILE.mcap or FILE.db3 a rosbag2 with the "
                   "JointTrajectory and the JointStates, FILE.yaml a FollowJointTrajectory "
                   "action goal (docs/ros2.md; .mcap/.db3 need cl-planner[ros])")
    g.add_argument("--html", metavar="PATH",
                   help="write a standalone animated meshcat page of the simulated motion")
    g.add_argument("--html-geometry", choices=("visual", "collision"),
                   help="meshes for --html: the URDF's visual or (lighter) collision "
                   "geometry [default: visual for primitives, collision for large meshes; "
                   "see docs/visualisation.md]")
    g.add_argument("--plots", metavar="DIR",
                   help="write PNG (and SVG) figures of joints, torques, end effector and GA "
                   "convergence into DIR")
    g.add_argument("--cross-check", choices=("mujoco",),
                   help="re-run the best motion under the same controller in MuJoCo and "
                   "report every limit's peak and the arrival in both engines (needs "
                   "cl-planner[mujoco]; docs/cross-check.md)")
    g.add_argument("--check-robust", metavar="FILE",
                   help="re-simulate the T_f of a plan's JSON (plan --json), or a joint "
                   "trajectory (.csv of t, q_J[, qd_J]; a ROS JointTrajectory .json; a "
                   "FollowJointTrajectory .yaml) followed by the controller, on every sample "
                   "of the stated uncertainty and print per constraint the distribution of "
                   "the peaks (docs/robustness.md); with --plots, the torque envelope figure")
    g.add_argument("--quiet", action="store_true", help="print only the result summary")
    g.add_argument("--debug", action="store_true", help="show Python tracebacks on errors")
    from planner.cli.pareto_flags import add_arguments as add_objective_arguments

    add_objective_arguments(p)
    return p


def parse_numbers(tokens: Sequence[str], flag: str) -> list[float]:
    """Numbers from tokens separated by spaces and/or commas."""
    out = []
    for token in tokens:
        for part in token.replace(",", " ").split():
            try:
                out.append(float(part))
            except ValueError:
                raise ConfigError(f"{flag}: '{part}' is not a number") from None
    if not out:
        raise ConfigError(f"{flag} needs at least one number")
    return out


def _assignments(items: Sequence[str], flag: str, dotted: bool) -> dict:
    out: dict = {}
    form = "JOINT.QUANTITY=VALUE" if dotted else "JOINT=VALUE"
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"{flag} {item!r}: expected {form}")
        try:
            number = float(value)
        except ValueError:
            raise ConfigError(f"{flag} {item!r}: '{value}' is not a number") from None
        if dotted:
            joint, dot, quantity = key.rpartition(".")
            if not dot or not joint:
                raise ConfigError(f"{flag} {item!r}: expected {form}")
            out.setdefault(joint, {})[quantity] = number
        else:
            out[key] = number
    return out


def keywords_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """:func:`planner.plan` keywords from parsed ``plan`` arguments."""
    from planner.spec.options import OPTIONS

    ns = vars(args)
    kw: dict[str, Any] = {}
    if "config" in ns:
        kw["config"] = ns["config"]
    limits: dict = {}
    if "limits" in ns:
        from planner.spec import config as spec_config

        file = spec_config.load_toml(ns["limits"])
        extra = set(file) - {"limits"}
        if extra:
            raise ConfigError(f"--limits file may only hold [limits.JOINT] tables, found {extra}")
        limits = file.get("limits", {})
    for o in OPTIONS:
        if o.name not in ns:
            continue
        value = ns[o.name]
        if o.kind == "floats":
            kw[o.name] = parse_numbers(value, o.flag)
        elif o.kind == "assign":
            kw[o.name] = _assignments(value, o.flag, dotted=False)
        elif o.kind == "limits":
            for joint, values in _assignments(value, o.flag, dotted=True).items():
                limits.setdefault(joint, {}).update(values)
        elif o.kind == "dirs":
            kw["package_dirs"] = list(value)
        else:
            kw[o.name] = value
    if limits:
        kw["limits"] = limits
    return kw


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``plan``; returns the exit code."""
    return run_guarded("plan", _run, argv)


def _run(argv: list[str]) -> int:
    parser = get_argument_parser()
    args = parser.parse_args(argv)
    json_path = getattr(args, "json", None)
    html_path = getattr(args, "html", None)
    plots_dir = getattr(args, "plots", None)
    traj_path = getattr(args, "trajectory", None)
    check_output_args(args)
    check_extras(args)
    if getattr(args, "cross_check", None):
        from planner.output.crosscheck import require_mujoco

        require_mujoco()
    return _plan(args, json_path, html_path, plots_dir, traj_path)


def check_extras(args: argparse.Namespace) -> None:
    """The optional dependencies of the features asked for, before any work.

    Raises:
        MissingExtra: ``--html`` without meshcat, ``--scheduler`` without dask.
    """
    from planner.core.extras import require

    for feature in ("html", "scheduler"):
        if getattr(args, feature, None):
            require(feature)


def check_output_args(args: argparse.Namespace) -> None:
    """Every output of ``plan`` checked before any work: writable, a regular file (or a
    folder for ``--plots``), a name that fits, no two outputs on one path, and no output
    on an input file (``docs/errors.md``).

    Raises:
        ConfigError: the first output that cannot be used.
    """
    from planner.core.io import check_outputs
    from planner.output.plots import FIGURES, FORMATS

    traj_path = getattr(args, "trajectory", None)
    if traj_path:
        from planner.output.trajectory import trajectory_format

        trajectory_format(traj_path, "--trajectory")
    check_outputs(
        {"--json": getattr(args, "json", None), "--trajectory": traj_path,
         "--html": getattr(args, "html", None)},
        {"--plots": getattr(args, "plots", None)},
        [f"*-{name}.{fmt}" for name in FIGURES for fmt in FORMATS],
        {"--urdf": getattr(args, "urdf", None), "--config": getattr(args, "config", None),
         "--limits": getattr(args, "limits", None), "--srdf": getattr(args, "srdf", None)},
    )


def _plan(args: argparse.Namespace, json_path, html_path, plots_dir, traj_path=None) -> int:
    from planner.api import build_plan, resolve_workers
    from planner.cli.progress import search_progress
    from planner.run import solve

    quiet = getattr(args, "quiet", False)
    kw = keywords_from_args(args)
    workers = kw.pop("workers", None)
    plan = build_plan(getattr(args, "robot", None) or getattr(args, "urdf", None), **kw)
    from planner.core.budget import check_output_sizes

    check_output_sizes(plan.problem.settings, plan.search, plan.problem.robot.nv,
                       plan.problem.task.dim, json_path, traj_path)
    n, workers_note = resolve_workers(plan, workers)
    if not quiet:
        for note in [*plan.notes, *filter(None, [workers_note])]:
            print(f"note: {render(note, cli=True)}", file=sys.stderr)
    from planner.cli import pareto_flags as pareto_cli
    from planner.run import robust_requested

    robust = robust_requested(plan.spec)
    if pareto_cli.wanted(args, robust):
        if getattr(args, "cross_check", None):
            raise ConfigError("--cross-check checks the one plan of a minimum-time search; "
                              "drop it with the Pareto and gain-search options")
        return pareto_cli.run(args, plan, n, json_path, html_path, plots_dir, quiet)
    if getattr(args, "check_robust", None):
        return _check_robust(args, plan, json_path, plots_dir, quiet, n)
    if robust and getattr(args, "cross_check", None):
        raise ConfigError("--cross-check re-runs the nominal robot; drop it for a robust plan")
    with search_progress(plan, quiet=quiet) as progress:
        if robust:
            from planner.run import solve_robust

            full = solve_robust(plan, progress=progress, workers=n,
                                scheduler=getattr(args, "scheduler", None))
            print_stdout(full.summary(cli=True))
            print_stdout("robust plan (the nominal robot at the robust T_f):")
            result = full.robust
        else:
            result = solve(plan, progress=progress, workers=n)
    if not quiet:  # the search's own notes (a default interval searched again lower)
        for note in result.plan.notes[len(plan.notes):]:
            print(f"note: {render(note, cli=True)}", file=sys.stderr)
    if getattr(args, "cross_check", None):
        from planner.output.crosscheck import cross_check

        result.cross_check = cross_check(result, args.cross_check)
    print_stdout(result.summary(cli=True))
    if json_path:
        (full if robust else result).write_json(json_path)
        if not quiet:
            print(f"wrote {json_path}", file=sys.stderr)
    if traj_path:
        result.write_trajectory(traj_path)
        if not quiet:
            print(f"wrote {traj_path}", file=sys.stderr)
    if html_path:
        from planner.output.html import export_html

        export_html(result, html_path, geometry=getattr(args, "html_geometry", None))
        if not quiet:
            print(f"wrote {html_path}", file=sys.stderr)
    if plots_dir:
        from planner.output.plots import export_plots

        written = export_plots(result, plots_dir)
        if not quiet:
            print(f"wrote {len(written)} files to {plots_dir}", file=sys.stderr)
    return EXIT_OK


def _check_robust(args, plan, json_path, plots_dir, quiet, workers=None) -> int:
    """``--check-robust FILE``: a plan JSON's T_f, or a joint trajectory file followed by
    the controller, re-simulated on every sample (docs/robustness.md)."""
    from pathlib import Path

    from planner.run import check_robust, robust_requested

    path = args.check_robust
    if not robust_requested(plan.spec):
        raise ConfigError("--check-robust needs an uncertainty: give --payload, --mass-error, "
                          "--viscous, --delay, --noise-q, ... or --samples")
    data = _plan_json(path)
    if data is not None:
        t_f, shape = data
        check = check_robust(plan, t_f, shape, source=path, envelopes=bool(plots_dir))
    else:
        plan, traj = _trajectory_plan(args, plan, path, quiet)
        check = check_robust(plan, source=path, envelopes=bool(plots_dir), trajectory=traj)
    print_stdout(check.summary(cli=True))
    if json_path:
        check.write_json(json_path)
    if plots_dir:
        Path(plots_dir).mkdir(parents=True, exist_ok=True)
        figure = Path(plots_dir) / "robust-torque-envelope.png"
        check.plot(figure, plan.problem.robot.limits.effort)
        if not quiet:
            print(f"wrote {figure}", file=sys.stderr)
    return EXIT_OK


def _plan_json(path: str):
    """(T_f, timing shape) of a plan JSON of ``plan --json``; None for a file that is a
    joint trajectory (any other suffix, or JSON without ``result``).

    Raises:
        ConfigError: a plan JSON that cannot be read or lacks ``result.t_f``.
    """
    import json
    from pathlib import Path

    from planner.core.io import InputFileError, read_input_file

    if Path(path).suffix.lower() != ".json":
        return None
    try:
        data = json.loads(read_input_file(Path(path), 256 * 2**20).decode("utf-8"))
    except InputFileError as exc:
        raise ConfigError(f"--check-robust '{path}': {exc.reason}") from None
    except (ValueError, UnicodeDecodeError):
        raise ConfigError(f"--check-robust '{path}': not valid JSON; give a plan JSON "
                          "(plan --json) or a trajectory (.csv, ROS JointTrajectory .json, "
                          ".yaml)") from None
    if not isinstance(data, dict) or "result" not in data:
        return None
    try:
        t_f = float(data["result"]["t_f"])
        shape = list((data["inputs"].get("timing", {}).get("parameters") or {}).values())
    except (ValueError, KeyError, TypeError, AttributeError):
        raise ConfigError(f"--check-robust '{path}': not a plan JSON of plan --json "
                          "(needs result.t_f)") from None
    return t_f, shape


def _trajectory_plan(args, plan, path: str, quiet: bool):
    """The trajectory in ``path`` and the plan rebuilt to start at its first sample and
    end at its last (``q0``, ``goal_q``; a given start or goal pose gives way)."""
    from planner.api import build_plan
    from planner.output.trajectory_file import read_trajectory

    robot = plan.problem.robot
    traj = read_trajectory(path, tuple(robot.dof_names))
    robot.check_within_limits(traj.q[0], f"--check-robust '{path}': the first sample")
    kw = keywords_from_args(args)
    kw.pop("workers", None)
    dropped = [k for k in ("q0", "start_pose", "goal", "goal_q", "via") if kw.pop(k, None)
               is not None]
    if dropped and not quiet:
        print(f"note: {path} sets the start and the goal; "
              f"{', '.join('--' + k.replace('_', '-') for k in dropped)} ignored",
              file=sys.stderr)
    kw.update(q0=[float(x) for x in traj.q[0]], goal_q=[float(x) for x in traj.q[-1]])
    rebuilt = build_plan(getattr(args, "robot", None) or getattr(args, "urdf", None), **kw)
    return rebuilt, traj


if __name__ == "__main__":
    sys.exit(main())
