"""The options of a plan: one table for :func:`planner.plan` keywords and ``plan`` flags.

Each :class:`Option` is a keyword of :func:`planner.plan` (snake_case) and a flag of the
``plan`` command (the same name with dashes). Its default is the one of
:data:`planner.build.DEFAULTS`, and the command's ``--help`` shows it from there, so a
default is written once.
"""

from __future__ import annotations

import difflib
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.spec.defaults import DEFAULTS


@dataclass(frozen=True)
class Option:
    """One plan option.

    Attributes:
        name: keyword of :func:`planner.plan`; the flag is ``--`` + name with dashes.
        key: dotted specification key (:data:`planner.build.DEFAULTS`), or None for an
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
           "[rad/s or m/s] or effort [N·m or N]; JOINT '*' sets every joint (a joint's "
           "own value wins) (repeatable)", "limits",
           "JOINT.QUANTITY=VALUE"),
    Option("package_dir", "robot.package_dirs", ROBOT,
           "folder searched for package:// meshes of the URDF (repeatable; only the HTML "
           "export reads meshes)", "dirs", "DIR"),
    Option("order", "task.order", TASK, "polynomial order: 3 (cubic) or 5 (quintic)", "int",
           "N"),
    Option("timing", "task.timing", TASK,
           "timing law along the straight path: poly (the --order polynomial) or topp (the "
           "TOPP-RA timing of the path, smoothed; its smoothing is optimised with T_f, "
           "docs/modelling.md)", "choice", None, ("poly", "topp")),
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
    Option("controller", "controller.law", CONTROL,
           "torque law: jtpd (the paper's J^T-PD with gravity compensation) or osc "
           "(operational-space control with feed-forward; docs/modelling.md)", "choice", None,
           ("jtpd", "osc")),
    Option("omega", "controller.omega", CONTROL,
           "osc natural frequency per component [rad/s]; one value for all (default: "
           "automatic, from the stability budget of the rate)", "floats", "W"),
    Option("zeta", "controller.zeta", CONTROL, "osc damping ratio [-] (default: 0.7)",
           "float", "Z"),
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
           "plant integration with the torque held per tick: Heun's second-order method "
           "(heun: peaks within about 1e-5 at 1 kHz), classical Runge-Kutta (rk4: about "
           "1e-11, twice the cost) or first-order semi-implicit Euler (euler: about 1e-2, "
           "the earlier default, to reproduce old results); docs/modelling.md", "choice",
           None, ("heun", "rk4", "euler")),
    Option("settle", "simulation.settle", CONTROL,
           "horizon simulated after T_f with the goal held [s]; the motion must arrive "
           "within it", "float", "S"),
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
    Option("objective", "search.objective", SEARCH,
           "what is minimised: arrival, the time until the end effector is within the "
           "arrival tolerances with every joint at rest for good; reference, the reference "
           "duration T_f (the paper's). T_f is the searched variable in both", "choice",
           None, ("arrival", "reference")),
    Option("t_min", "search.t_min", SEARCH, "lower bound of T_f [s]", "float", "S"),
    Option("t_max", "search.t_max", SEARCH, "upper bound of T_f [s]", "float", "S"),
    Option("population", "search.population", SEARCH, "population size", "int", "N"),
    Option("generations", "search.generations", SEARCH, "generations", "int", "N"),
    Option("elites", "search.elites", SEARCH, "elite individuals", "int", "N"),
    Option("tolerance", "search.tolerance", SEARCH, "function tolerance on T_f [s]", "float",
           "S"),
    Option("stall_generations", "search.stall_generations", SEARCH,
           "end the GA after this many generations without improvement (0: automatic, 5 "
           "for T_f alone, off with shape parameters)", "int", "N"),
    Option("seed", "search.seed", SEARCH, "random seed", "int", "N"),
    Option("polish_resolution", "search.polish_resolution", SEARCH,
           "narrow the GA's best bracket down to this width [s] (bisection for reference, "
           "grid refinement for arrival); 0 = pure GA", "float", "S"),
    Option("workers", None, SEARCH,
           "processes evaluating the population in parallel (default: one per core; with "
           "the compiled kernel one process, whose rollouts already run on one thread per "
           "core)", "int", "N"),
)

BY_NAME: dict[str, Option] = {o.name: o for o in OPTIONS}

BUDGET = "within the resource budget, docs/errors.md"
# The valid range of every numeric option, shown by --help and checked where the value
# is used (the messages are in docs/errors.md).
RANGES: dict[str, str] = {
    "order": "3 or 5",
    "q0": "finite, within the joint limits",
    "start_pose": "finite",
    "goal": "finite",
    "goal_q": "finite, within the joint limits",
    "v0": "finite",
    "vf": "finite",
    "a0": "finite",
    "af": "finite",
    "lock": "finite",
    "limit": "velocity and effort > 0",
    "kp": "> 0, finite",
    "omega": "> 0, finite",
    "zeta": "> 0, finite",
    "kd": "> 0, finite",
    "null_damping": ">= 0, finite",
    "rate": f"> 0, {BUDGET}",
    "substeps": f">= 1, {BUDGET}",
    "settle": f">= 0, {BUDGET}",
    "pos_tol": "> 0, finite",
    "rot_tol": "> 0, finite",
    "vel_tol": "> 0, finite",
    "t_min": "> 0, below --t-max",
    "t_max": f"> 0, {BUDGET}",
    "population": f">= 2, {BUDGET}",
    "generations": ">= 1",
    "elites": "0 to population - 1",
    "tolerance": "> 0, finite",
    "stall_generations": ">= 0",
    "seed": f"0 to {2**32 - 1}",
    "polish_resolution": ">= 0, finite",
    "workers": ">= 1; capped at the cores and the population",
}

# What each kind of value must be, in a TOML file or as a planner.plan() keyword.
KIND_OF_KEY: dict[str, str] = {
    **{o.key: o.kind for o in OPTIONS if o.key},
    "robot.urdf": "str",
    "robot.name": "str",
    "robot.components": "strs",
}
EXPECTED: dict[str, str] = {
    "float": "a number",
    "int": "an integer",
    "floats": "a number or a list of numbers",
    "str": "a string",
    "strs": "a string or a list of strings",
    "choice": "a string",
    "assign": "a table of JOINT = number",
    "limits": "a table of JOINT tables of QUANTITY = number",
    "dirs": "a list of strings (folders)",
}


def _is_number(x: Any) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _is_integer(x: Any) -> bool:
    if isinstance(x, (bool, np.bool_)):
        return False
    if isinstance(x, numbers.Integral):
        return True
    return isinstance(x, float) and x.is_integer()


def _is_numbers(x: Any) -> bool:
    if _is_number(x):
        return True
    if isinstance(x, np.ndarray):
        return x.dtype.kind in "iuf"
    return isinstance(x, (list, tuple)) and all(_is_number(v) for v in x)


def _is_strings(x: Any) -> bool:
    return isinstance(x, str) or (
        isinstance(x, (list, tuple)) and all(isinstance(v, str) for v in x)
    )


_CHECKS = {
    "float": _is_number,
    "int": _is_integer,
    "floats": _is_numbers,
    "str": lambda x: isinstance(x, str),
    "strs": _is_strings,
    "choice": lambda x: isinstance(x, str),
    "assign": lambda x: isinstance(x, Mapping)
    and all(isinstance(k, str) and _is_number(v) for k, v in x.items()),
    "limits": lambda x: isinstance(x, Mapping)
    and all(
        isinstance(v, Mapping) and all(isinstance(q, str) and _is_number(n) for q, n in v.items())
        for v in x.values()
    ),
    "dirs": lambda x: isinstance(x, (list, tuple)) and all(isinstance(v, str) for v in x),
}


def expected_type(key: str, value: Any) -> str | None:
    """What a specification key's value must be, if ``value`` is not that; else None.

    Args:
        key: dotted key (:data:`planner.build.DEFAULTS`).
        value: the value given (None: not given, always fine).
    """
    if value is None or key not in KIND_OF_KEY:
        return None
    kind = KIND_OF_KEY[key]
    return None if _CHECKS[kind](value) else EXPECTED[kind]


def shown_value(value: Any, keep: int = 40) -> str:
    """A value for a one-line message, cut after ``keep`` characters."""
    text = repr(value)
    return text if len(text) <= keep else text[: keep - 3] + "..."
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
    """``--help`` text: the option's help, its valid range (:data:`RANGES`) and its
    default from :data:`DEFAULTS`."""
    text = option.help
    if option.name in RANGES:
        text = f"{text} (valid: {RANGES[option.name]})"
    default = option.default
    if default is None or default == {}:
        return text
    return f"{text} [default: {_shown(default)}]"


def _shown(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)
