"""Command line: ``plan --urdf urdf/planar3.urdf --order 5``.

Exit codes: 0 plan found, 1 internal error, 2 bad input, 3 no feasible T_f in the
search interval, 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from . import __version__
from .cli_errors import OneLineParser, print_stdout, run_guarded
from .exceptions import EXIT_OK, ConfigError


def get_argument_parser() -> argparse.ArgumentParser:
    """The parser of the ``plan`` command."""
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
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        argument_default=argparse.SUPPRESS,
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    g = p.add_argument_group("robot")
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
        "--package-dir",
        metavar="DIR",
        action="append",
        help="folder searched for package:// meshes of the URDF (repeatable; only the "
        "HTML export reads meshes)",
    )
    g.add_argument(
        "--frame",
        metavar="NAME",
        help="end-effector frame (default: the tip of the kinematic chain)",
    )
    g.add_argument(
        "--base-frame",
        metavar="NAME",
        help="frame fixed to the world in which the task is expressed (default: world)",
    )
    g.add_argument(
        "--components",
        metavar="LIST",
        help="controlled components, a subset of x,y,z,rx,ry,rz (default: inferred; "
        "planar arm about z -> x,y,rz, else all six)",
    )
    g.add_argument(
        "--lock",
        metavar="JOINT=VALUE",
        action="append",
        help="lock a joint at VALUE [rad or m] (repeatable)",
    )
    g.add_argument(
        "--limit",
        metavar="JOINT.QUANTITY=VALUE",
        action="append",
        help="override a URDF limit; QUANTITY is lower, upper [rad or m], "
        "velocity [rad/s or m/s] or effort [N·m or N] (repeatable)",
    )
    g.add_argument(
        "--limits", metavar="TOML", help="file of [limits.JOINT] tables overriding URDF limits"
    )

    g = p.add_argument_group("task")
    g.add_argument(
        "--order", type=int, help="polynomial order: 3 (cubic) or 5 (quintic) [default: 5]"
    )
    g.add_argument(
        "--q0", nargs="+", metavar="Q", help="start configuration, one value per joint [rad or m]"
    )
    g.add_argument(
        "--start-pose",
        nargs="+",
        metavar="Z",
        help="start pose, one value per component [m, rad]; solved by IK",
    )
    g.add_argument(
        "--goal",
        nargs="+",
        metavar="Z",
        help="goal pose, one value per component [m, rad] (all three angles: rotation vector)",
    )
    g.add_argument(
        "--goal-q",
        nargs="+",
        metavar="Q",
        help="goal as a joint configuration [rad or m]; its forward kinematics gives the goal pose",
    )
    for name, unit in (("v0", "unit/s"), ("vf", "unit/s"), ("a0", "unit/s^2"), ("af", "unit/s^2")):
        g.add_argument(
            f"--{name}",
            nargs="+",
            metavar="X",
            help=f"reference boundary {'velocity' if name[0] == 'v' else 'acceleration'} "
            f"per component [{unit}] [default: 0]",
        )

    g = p.add_argument_group("controller and simulation")
    g.add_argument(
        "--kp",
        nargs="+",
        metavar="K",
        help="stiffness per component [N/m, N·m/rad]; one value for all [default: 200]",
    )
    g.add_argument(
        "--kd",
        nargs="+",
        metavar="K",
        help="damping per component [N·s/m, N·m·s/rad] [default: 30]",
    )
    g.add_argument(
        "--null-damping",
        type=float,
        metavar="D",
        help="null-space joint damping for redundant arms [N·m·s/rad] [default: 1]",
    )
    g.add_argument("--rate", type=float, metavar="HZ", help="controller rate [Hz] [default: 1000]")
    g.add_argument(
        "--substeps",
        type=int,
        metavar="N",
        help="integrator steps per controller period [default: 1]",
    )
    g.add_argument(
        "--settle",
        type=float,
        metavar="S",
        help="time simulated after T_f with the goal held [s] [default: 1]",
    )
    g.add_argument(
        "--pos-tol", type=float, metavar="M", help="arrival position tolerance [m] [default: 0.005]"
    )
    g.add_argument(
        "--rot-tol",
        type=float,
        metavar="RAD",
        help="arrival orientation tolerance [rad] [default: 0.01]",
    )
    g.add_argument(
        "--vel-tol",
        type=float,
        metavar="V",
        help="at-rest joint speed tolerance [rad/s or m/s] [default: 0.05]",
    )
    g.add_argument(
        "--backend",
        choices=("auto", "python", "compiled"),
        help="rollout simulation: the compiled kernel if built (auto), the Python path, or "
        "the compiled kernel or an error [default: auto; see docs/performance.md]",
    )

    g = p.add_argument_group("search (genetic algorithm)")
    g.add_argument("--t-min", type=float, metavar="S", help="lower bound of T_f [s] [default: 0.2]")
    g.add_argument("--t-max", type=float, metavar="S", help="upper bound of T_f [s] [default: 5]")
    g.add_argument("--population", type=int, metavar="N", help="population size [default: 20]")
    g.add_argument("--generations", type=int, metavar="N", help="generations [default: 20]")
    g.add_argument("--elites", type=int, metavar="N", help="elite individuals [default: 5]")
    g.add_argument(
        "--tolerance", type=float, metavar="S", help="function tolerance on T_f [s] [default: 1e-8]"
    )
    g.add_argument("--seed", type=int, metavar="N", help="random seed [default: 1]")
    g.add_argument(
        "--polish-resolution",
        type=float,
        metavar="S",
        help="bisect the GA's last bracket down to this width [s]; 0 = pure GA [default: 1e-4]",
    )

    g = p.add_argument_group("output")
    g.add_argument("--json", metavar="PATH", help="write the full result (docs/result-json.md)")
    g.add_argument("--html", metavar="PATH",
                   help="write a standalone animated meshcat page of the simulated motion")
    g.add_argument("--html-geometry", choices=("visual", "collision"),
                   help="meshes for --html: the URDF's visual or (lighter) collision "
                   "geometry [default: visual for primitives, collision for large meshes; "
                   "see docs/visualisation.md]")
    g.add_argument("--plots", metavar="DIR",
                   help="write PNG (and SVG) figures of joints, torques, end effector and GA "
                   "convergence into DIR")
    g.add_argument("--workers", type=int, metavar="N",
                   help="processes evaluating the population in parallel [default: one per "
                   "core; with the compiled kernel one process, whose rollouts already run "
                   "on one thread per core]")
    g.add_argument("--quiet", action="store_true", help="print only the result summary")
    g.add_argument("--debug", action="store_true", help="show Python tracebacks on errors")
    return p


_KEYS = {
    "frame": "robot.frame",
    "base_frame": "robot.base_frame",
    "order": "task.order",
    "null_damping": "controller.null_damping",
    "rate": "controller.rate",
    "substeps": "simulation.substeps",
    "settle": "simulation.settle",
    "pos_tol": "arrival.position",
    "rot_tol": "arrival.orientation",
    "vel_tol": "arrival.velocity",
    "t_min": "search.t_min",
    "t_max": "search.t_max",
    "population": "search.population",
    "generations": "search.generations",
    "elites": "search.elites",
    "tolerance": "search.tolerance",
    "seed": "search.seed",
    "polish_resolution": "search.polish_resolution",
}
_LISTS = {
    "q0": "task.q0",
    "start_pose": "task.start_pose",
    "goal": "task.goal",
    "goal_q": "task.goal_q",
    "v0": "task.v0",
    "vf": "task.vf",
    "a0": "task.a0",
    "af": "task.af",
    "kp": "controller.kp",
    "kd": "controller.kd",
}


def parse_numbers(tokens: Sequence[str], option: str) -> list[float]:
    """Numbers from tokens separated by spaces and/or commas."""
    out = []
    for token in tokens:
        for part in token.replace(",", " ").split():
            try:
                out.append(float(part))
            except ValueError:
                raise ConfigError(f"--{option}: '{part}' is not a number") from None
    if not out:
        raise ConfigError(f"--{option} needs at least one number")
    return out


def _assignments(items: Sequence[str], option: str, dotted: bool) -> dict:
    out: dict = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            form = "JOINT.QUANTITY=VALUE" if dotted else "JOINT=VALUE"
            raise ConfigError(f"--{option} {item!r}: expected {form}")
        try:
            number = float(value)
        except ValueError:
            raise ConfigError(f"--{option} {item!r}: '{value}' is not a number") from None
        if dotted:
            joint, dot, quantity = key.rpartition(".")
            if not dot or not joint:
                raise ConfigError(f"--{option} {item!r}: expected JOINT.QUANTITY=VALUE")
            out.setdefault(joint, {})[quantity] = number
        else:
            out[key] = number
    return out


def spec_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """Merged plan specification (dotted keys) from parsed arguments."""
    from . import config
    from .robots import registered_name, resolve_robot

    ns = vars(args)
    layers: list[dict[str, Any]] = []
    cli: dict[str, Any] = {}
    robot_name = None
    if "robot" in ns:
        source = resolve_robot(ns["robot"])
        cli["robot.urdf"] = source.urdf
        cli["robot.package_dirs"] = source.package_dirs
        cli["robot.name"] = robot_name = source.name
    if "urdf" in ns:
        cli["robot.urdf"] = ns["urdf"]
        robot_name = registered_name(ns["urdf"])
    if "package_dir" in ns:
        cli["robot.package_dirs"] = [*ns["package_dir"], *cli.get("robot.package_dirs", [])]
    user = config.load_toml(ns["config"]) if "config" in ns else {}
    if robot_name is None and user.get("robot.urdf"):
        robot_name = registered_name(user["robot.urdf"])
    default = config.task_file(robot_name) if robot_name else None
    if default is not None:
        layers.append({**config.load_toml(default), "robot.name": robot_name})
    layers.append(user)
    if "limits" in ns:
        lim = config.load_toml(ns["limits"])
        extra = set(lim) - {"limits"}
        if extra:
            raise ConfigError(f"--limits file may only hold [limits.JOINT] tables, found {extra}")
        layers.append(lim)
    for name, key in _KEYS.items():
        if name in ns:
            cli[key] = ns[name]
    for name, key in _LISTS.items():
        if name in ns:
            cli[key] = parse_numbers(ns[name], name.replace("_", "-"))
    if "components" in ns:
        cli["robot.components"] = [c for c in ns["components"].split(",") if c.strip()]
    if "lock" in ns:
        cli["robot.lock"] = _assignments(ns["lock"], "lock", dotted=False)
    if "limit" in ns:
        cli["limits"] = _assignments(ns["limit"], "limit", dotted=True)
    layers.append(cli)
    return config.merge(*layers)


def _workers(args: argparse.Namespace, plan) -> int:
    """``--workers``, or its default: one process per core on the Python backend, one
    process when the compiled kernel spreads each batch over the cores itself."""
    import os

    from . import _kernel

    if "workers" in vars(args):
        return args.workers
    if _kernel.backend_name(plan.problem.controller) == "compiled":
        return 1
    return os.cpu_count() or 1


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``plan``; returns the exit code."""
    return run_guarded("plan", _run, argv)


def _run(argv: list[str]) -> int:
    from .io import check_writable, check_writable_dir

    parser = get_argument_parser()
    args = parser.parse_args(argv)
    json_path = getattr(args, "json", None)
    html_path = getattr(args, "html", None)
    plots_dir = getattr(args, "plots", None)
    if json_path:
        check_writable(json_path, "--json")
    if html_path:
        check_writable(html_path, "--html")
    if plots_dir:
        check_writable_dir(plots_dir, "--plots")
    from . import _kernel

    with _kernel.using_backend(getattr(args, "backend", None)):
        return _plan(args, json_path, html_path, plots_dir)


def _plan(args: argparse.Namespace, json_path, html_path, plots_dir) -> int:
    from . import config
    from .io import atomic_write_text
    from .solve import solve

    quiet = getattr(args, "quiet", False)
    spec = spec_from_args(args)
    plan = config.build(spec)
    if not quiet:
        for note in plan.notes:
            print(f"note: {note}", file=sys.stderr)
    from .progress import ga_progress

    with ga_progress(plan.search.generations, quiet=quiet) as progress:
        result = solve(plan, progress=progress, workers=_workers(args, plan))
    print_stdout(result.summary())
    if json_path:
        atomic_write_text(json_path, result.to_json())
        if not quiet:
            print(f"wrote {json_path}", file=sys.stderr)
    if html_path:
        from .exporters.html import export_html

        export_html(result, html_path, geometry=getattr(args, "html_geometry", None))
        if not quiet:
            print(f"wrote {html_path}", file=sys.stderr)
    if plots_dir:
        from .exporters.plots import export_plots

        written = export_plots(result, plots_dir)
        if not quiet:
            print(f"wrote {len(written)} files to {plots_dir}", file=sys.stderr)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
