"""The options of a plan: one table for :func:`planner.plan` keywords and ``plan`` flags.

Each :class:`Option` is a keyword of :func:`planner.plan` (snake_case) and a flag of the
``plan`` command (the same name with dashes). Its default is the one of
:data:`planner.config.DEFAULTS`, and the command's ``--help`` shows it from there, so a
default is written once.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .config import DEFAULTS


@dataclass(frozen=True)
class Option:
    """One plan option.

    Attributes:
        name: keyword of :func:`planner.plan`; the flag is ``--`` + name with dashes.
        key: dotted specification key (:data:`planner.config.DEFAULTS`), or None for an
            option that is not part of the specification.
        group: the ``--help`` section.
        help: what it sets, with its unit in brackets.
        kind: ``float``, ``int``, ``floats`` (one or more numbers), ``str``, ``choice``,
            ``assign`` (JOINT=VALUE items), ``limits`` (JOINT.QUANTITY=VALUE items).
        metavar: placeholder shown by ``--help``.
        choices: valid values of a ``choice`` option.
    """

    name: str
    key: str | None
    group: str
    help: str
    kind: str = "float"
    metavar: str | None = None
    choices: tuple[str, ...] = ()

    @property
    def flag(self) -> str:
        """The ``plan`` command's flag."""
        return "--" + self.name.replace("_", "-")

    @property
    def default(self) -> Any:
        """The default value (None: none, or decided at run time)."""
        return DEFAULTS.get(self.key) if self.key else None


ROBOT, TASK, CONTROL, SEARCH = "robot", "task", "controller and simulation", "search"

OPTIONS: tuple[Option, ...] = (
    Option("frame", "robot.frame", ROBOT,
           "end-effector frame (default: the tip of the kinematic chain)", "str", "NAME"),
    Option("base_frame", "robot.base_frame", ROBOT,
           "frame fixed to the world in which the task is expressed (default: world)",
           "str", "NAME"),
    Option("components", "robot.components", ROBOT,
           "controlled components, a subset of x,y,z,rx,ry,rz (default: inferred; planar "
           "arm about z -> x,y,rz, else all six)", "str", "LIST"),
    Option("chain", "robot.chain", ROBOT,
           "plan only the joints from link ROOT to frame TIP (one arm of a multi-arm robot); "
           "the others are locked, TIP is the default frame", "str", "ROOT..TIP"),
    Option("srdf", "robot.srdf", ROBOT, "SRDF file whose --group names the joints to plan",
           "str", "FILE"),
    Option("group", "robot.group", ROBOT,
           "SRDF group to plan (its joints; the tip of its chain is the default frame)",
           "str", "NAME"),
    Option("lock", "robot.lock", ROBOT, "lock a joint at VALUE [rad or m] (repeatable)",
           "assign", "JOINT=VALUE"),
    Option("limit", "limits", ROBOT,
           "override a URDF limit; QUANTITY is lower, upper [rad or m], velocity "
           "[rad/s or m/s] or effort [N·m or N] (repeatable)", "limits",
           "JOINT.QUANTITY=VALUE"),
    Option("package_dir", "robot.package_dirs", ROBOT,
           "folder searched for package:// meshes of the URDF (repeatable; only the HTML "
           "export reads meshes)", "dirs", "DIR"),
    Option("order", "task.order", TASK, "polynomial order: 3 (cubic) or 5 (quintic)", "int",
           "N"),
    Option("q0", "task.q0", TASK, "start configuration, one value per joint [rad or m]",
           "floats", "Q"),
    Option("start_pose", "task.start_pose", TASK,
           "start pose, one value per component [m, rad]; solved by IK", "floats", "Z"),
    Option("goal", "task.goal", TASK,
           "goal pose, one value per component [m, rad] (all three angles: rotation vector)",
           "floats", "Z"),
    Option("goal_q", "task.goal_q", TASK,
           "goal as a joint configuration [rad or m]; its forward kinematics gives the "
           "goal pose", "floats", "Q"),
    Option("v0", "task.v0", TASK, "reference start velocity per component [unit/s]",
           "floats", "X"),
    Option("vf", "task.vf", TASK, "reference end velocity per component [unit/s]",
           "floats", "X"),
    Option("a0", "task.a0", TASK, "reference start acceleration per component [unit/s^2]",
           "floats", "X"),
    Option("af", "task.af", TASK, "reference end acceleration per component [unit/s^2]",
           "floats", "X"),
    Option("gains", "controller.gains", CONTROL,
           "auto: Kp and Kd from the task-space inertia along the task, within the stability "
           "budget of the controller rate (docs/modelling.md); manual: only --kp/--kd. Given "
           "--kp/--kd (or a task file's) always win", "choice", None, ("auto", "manual")),
    Option("kp", "controller.kp", CONTROL,
           "stiffness per component [N/m, N·m/rad]; one value for all (default: automatic)",
           "floats", "K"),
    Option("kd", "controller.kd", CONTROL,
           "damping per component [N·s/m, N·m·s/rad]; one value for all (default: automatic)",
           "floats", "K"),
    Option("null_damping", "controller.null_damping", CONTROL,
           "null-space joint damping for redundant arms [N·m·s/rad] (default: 1, lowered "
           "to the stability budget of a light arm under automatic gains)", "float", "D"),
    Option("rate", "controller.rate", CONTROL, "controller rate [Hz]", "float", "HZ"),
    Option("substeps", "simulation.substeps", CONTROL,
           "integrator steps per controller period", "int", "N"),
    Option("integrator", "simulation.integrator", CONTROL,
           "plant integration with the torque held per tick: classical Runge-Kutta (rk4, "
           "converged at 1 kHz) or first-order semi-implicit Euler (euler, the earlier "
           "default, to reproduce old results; docs/modelling.md)", "choice", None,
           ("rk4", "euler")),
    Option("settle", "simulation.settle", CONTROL,
           "time simulated after T_f with the goal held [s]", "float", "S"),
    Option("pos_tol", "arrival.position", CONTROL, "arrival position tolerance [m]", "float",
           "M"),
    Option("rot_tol", "arrival.orientation", CONTROL, "arrival orientation tolerance [rad]",
           "float", "RAD"),
    Option("vel_tol", "arrival.velocity", CONTROL,
           "at-rest joint speed tolerance [rad/s or m/s]", "float", "V"),
    Option("backend", "simulation.backend", CONTROL,
           "rollout simulation: the compiled kernel if built (auto), the Python path, or "
           "the compiled kernel or an error (see docs/performance.md)", "choice", None,
           ("auto", "python", "compiled")),
    Option("t_min", "search.t_min", SEARCH, "lower bound of T_f [s]", "float", "S"),
    Option("t_max", "search.t_max", SEARCH, "upper bound of T_f [s]", "float", "S"),
    Option("population", "search.population", SEARCH, "population size", "int", "N"),
    Option("generations", "search.generations", SEARCH, "generations", "int", "N"),
    Option("elites", "search.elites", SEARCH, "elite individuals", "int", "N"),
    Option("tolerance", "search.tolerance", SEARCH, "function tolerance on T_f [s]", "float",
           "S"),
    Option("seed", "search.seed", SEARCH, "random seed", "int", "N"),
    Option("polish_resolution", "search.polish_resolution", SEARCH,
           "bisect the GA's last bracket down to this width [s]; 0 = pure GA", "float", "S"),
    Option("workers", None, SEARCH,
           "processes evaluating the population in parallel (default: one per core; with "
           "the compiled kernel one process, whose rollouts already run on one thread per "
           "core)", "int", "N"),
)

BY_NAME: dict[str, Option] = {o.name: o for o in OPTIONS}
# Keywords of planner.plan beyond the table (not plan flags, or flags of another form).
EXTRA_KEYWORDS = ("config", "limits", "package_dirs", "progress", "name")


def keywords() -> list[str]:
    """Every keyword :func:`planner.plan` accepts."""
    table = [o.name for o in OPTIONS if o.name not in ("limit", "package_dir")]
    return table + list(EXTRA_KEYWORDS)


def check_keywords(given: Mapping[str, Any], where: str = "planner.plan()") -> None:
    """Raise TypeError naming the first unknown keyword and the closest valid one."""
    valid = keywords()
    for name in given:
        if name not in valid:
            close = difflib.get_close_matches(name, valid, n=1, cutoff=0.5)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise TypeError(
                f"{where} got an unexpected keyword argument '{name}'{hint} "
                f"(valid: {', '.join(sorted(valid))})"
            )


def help_text(option: Option) -> str:
    """``--help`` text: the option's help and its default from :data:`DEFAULTS`."""
    default = option.default
    if default is None or default == {}:
        return option.help
    return f"{option.help} [default: {_shown(default)}]"


def _shown(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)
