"""The options of a plan: one table for :func:`planner.plan` keywords, ``plan`` flags and
the TOML keys.

Each :class:`Option` is a keyword of :func:`planner.plan` (snake_case), a flag of the
``plan`` command (the same name with dashes) and, through its ``key``, a TOML key. It owns
the option's default, kind of value, valid range, unit and target key; the defaults of the
specification (:data:`planner.spec.defaults.DEFAULTS`), ``plan --help``, the keyword check,
the TOML type check and the dataclasses of the lower layers read them from here, and
``tests/test_options.py`` holds ``docs/api.md`` and ``docs/configuration.md`` to it, so a
default is written once. Imports nothing of the project but the law registry
(:mod:`planner.spec.laws`, the ``--controller`` choices), itself a leaf.
"""

from __future__ import annotations

import difflib
import numbers
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.spec.laws import CONTROLLERS, LAWS


@dataclass(frozen=True)
class Option:
    """One plan option.

    Attributes:
        name: keyword of :func:`planner.plan`; the flag is ``--`` + name with dashes.
        key: dotted specification key (:data:`planner.spec.defaults.DEFAULTS`), its target,
            or None for an option that is not part of the specification.
        group: the ``--help`` section.
        help: what it sets, with its unit in brackets (:attr:`unit`).
        kind: ``float``, ``int``, ``floats`` (one or more numbers), ``str``, ``choice``,
            ``assign`` (JOINT=VALUE items), ``limits`` (JOINT.QUANTITY=VALUE items),
            ``dirs`` (folders).
        metavar: placeholder shown by ``--help``.
        choices: valid values of a ``choice`` option.
        default: the default value; None: none, or decided at run time (the help says how).
        valid: the valid range, shown by ``--help`` and checked where the value is used
            (the messages are in docs/errors.md); None for a choice or a name.
    """

    name: str
    key: str | None
    group: str
    help: str
    kind: str = "float"
    metavar: str | None = None
    choices: tuple[str, ...] = ()
    default: Any = None
    valid: str | None = None

    @property
    def flag(self) -> str:
        """The ``plan`` command's flag."""
        return "--" + self.name.replace("_", "-")

    @property
    def unit(self) -> str:
        """The unit, the first bracketed part of the help (``""``: none)."""
        found = re.search(r"\[([^\]]+)\]", self.help)
        return found.group(1) if found else ""


BUDGET = "within the resource budget, docs/errors.md"
# the GA's settings: the nested search of a one-shape timing (--timing topp) has no
# population, generations or randomness (planner.search.shaped)
GA_ONLY = "; GA only, unused by the nested search of --timing topp"
NULL_DAMPING = 1.0  # [N m s/rad] when not given, capped by the budget under automatic gains
ZETA = 0.7  # [-] damping ratio of the automatic gains (jtpd) and of osc when not given

ROBOT, TASK, CONTROL, SEARCH = "robot", "task", "controller and simulation", "search"
ROBUST = "robustness"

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
           "assign", "JOINT=VALUE", default={}, valid="finite"),
    Option("limit", "limits", ROBOT,
           "override a URDF limit; QUANTITY is lower, upper [rad or m], velocity "
           "[rad/s or m/s] or effort [N·m or N]; JOINT '*' sets every joint (a joint's "
           "own value wins) (repeatable)", "limits",
           "JOINT.QUANTITY=VALUE", default={}, valid="velocity and effort > 0"),
    Option("package_dir", "robot.package_dirs", ROBOT,
           "folder searched for package:// meshes of the URDF (repeatable; only the HTML "
           "export reads meshes)", "dirs", "DIR"),
    Option("inertia_from_geometry", "robot.inertia_from_geometry", ROBOT,
           "links without mass get the solid inertia of their collision (else visual) "
           "geometry at this density [kg/m^3] (aluminium 2700): an estimate, warned",
           "float", "DENSITY", valid="> 0"),
    Option("scene", "scene.file", ROBOT,
           "work cell: a TOML file of [[obstacle]] entries (box, sphere, cylinder or mesh "
           "in the base frame; docs/work-cells.md); the motion keeps --clearance from every "
           "obstacle and between the robot's own links", "scene", "FILE"),
    Option("clearance", "scene.clearance", ROBOT,
           "smallest allowed distance between two bodies along the simulated motion, with "
           "a scene [m]", "float", "M", default=0.01, valid=">= 0, finite"),
    Option("order", "task.order", TASK, "polynomial order: 3 (cubic) or 5 (quintic)", "int",
           "N", default=5, valid="3 or 5"),
    Option("timing", "task.timing", TASK,
           "timing law along the straight path: poly (the --order polynomial) or topp (the "
           "TOPP-RA timing of the path, smoothed; its smoothing is optimised with T_f, "
           "docs/modelling.md)", "choice", None, ("poly", "topp"), default="poly"),
    Option("topp_grid", "task.topp_grid", TASK,
           "points of the uniform path grid on which TOPP-RA computes the profile behind "
           "--timing topp; finer grids come closer to the grid limit of its duration, and "
           "on planar3 arrive later (docs/performance.md, the TOPP-RA grid)", "int", "N",
           default=501, valid=">= 11"),
    Option("path", "task.path", TASK,
           "the path from start to goal: line (straight end-effector line) or joint "
           "(straight in joint space from q0 to the goal configuration, --goal-q or the IK "
           "of --goal; docs/modelling.md)", "choice", None, ("line", "joint"),
           default="line"),
    Option("q0", "task.q0", TASK, "start configuration, one value per joint [rad or m]",
           "floats", "Q", valid="finite, within the joint limits"),
    Option("start_pose", "task.start_pose", TASK,
           "start pose, one value per component [m, rad]; solved by IK", "floats", "Z",
           valid="finite"),
    Option("goal", "task.goal", TASK,
           "goal pose, one value per component [m, rad] (all three angles: rotation vector)",
           "floats", "Z", valid="finite"),
    Option("goal_q", "task.goal_q", TASK,
           "goal as a joint configuration [rad or m]; its forward kinematics gives the "
           "goal pose", "floats", "Q", valid="finite, within the joint limits"),
    Option("via", "task.via", TASK,
           "a Cartesian via point the end effector passes through on the way to the goal, "
           "x y z in the base frame [m] (docs/work-cells.md)", "floats", "X",
           valid="three finite numbers"),
    Option("v0", "task.v0", TASK, "reference start velocity per component [unit/s]",
           "floats", "X", valid="finite"),
    Option("vf", "task.vf", TASK, "reference end velocity per component [unit/s]",
           "floats", "X", valid="finite"),
    Option("a0", "task.a0", TASK, "reference start acceleration per component [unit/s^2]",
           "floats", "X", valid="finite"),
    Option("af", "task.af", TASK, "reference end acceleration per component [unit/s^2]",
           "floats", "X", valid="finite"),
    Option("controller", "controller.law", CONTROL,
           "torque law (docs/modelling.md): " + "; ".join(
               f"{name}, {law.summary}" for name, law in LAWS.items()) + " (default: jtpd "
           "for a robot with a task file or with --kp/--kd, else chosen from the arm, "
           "docs/modelling.md 'Default controller')", "choice", None, CONTROLLERS),
    Option("omega", "controller.omega", CONTROL,
           "natural frequency of osc (per component), jpd, ctc and jtc (per joint) [rad/s]; one "
           "value for all (default: automatic, from the stability budget of the rate)",
           "floats", "W", valid="> 0, finite"),
    Option("zeta", "controller.zeta", CONTROL,
           f"damping ratio of osc, jpd, ctc and jtc [-] (default: {ZETA:g})", "float", "Z",
           valid="> 0, finite"),
    Option("gains", "controller.gains", CONTROL,
           "auto: Kp and Kd from the task-space inertia along the task, within the stability "
           "budget of the controller rate (docs/modelling.md); manual: only --kp/--kd. Given "
           "--kp/--kd (or a task file's) always win", "choice", None, ("auto", "manual"),
           default="auto"),
    Option("kp", "controller.kp", CONTROL,
           "stiffness per component [N/m, N·m/rad] (jtpd), or per joint in N·m/rad (N/m "
           "prismatic) for jtc; one value for all (default: automatic)",
           "floats", "K", valid="> 0, finite"),
    Option("kd", "controller.kd", CONTROL,
           "damping per component [N·s/m, N·m·s/rad] (jtpd), or per joint in N·m·s/rad "
           "(N·s/m prismatic) for jtc; one value for all (default: automatic)",
           "floats", "K", valid="> 0, finite"),
    Option("ki", "controller.ki", CONTROL,
           "integral gain of jtc per joint [N·m/(rad·s), N/(m·s)]; one value for all; 0: no "
           "integral (default: automatic, Kp w / 5, docs/modelling.md)",
           "floats", "K", valid=">= 0, finite"),
    Option("i_clamp", "controller.i_clamp", CONTROL,
           "bound of the jtc integral term per joint [N·m, N]; one value for all (default: "
           "the joint's effort limit)", "floats", "T", valid="> 0"),
    Option("ff_velocity_scale", "controller.ff_velocity_scale", CONTROL,
           "jtc velocity feed-forward per joint, times the reference velocity one period "
           "ahead [N·m·s/rad, N·s/m]; one value for all (default: 0, as in ros2_control)",
           "floats", "F", valid="finite"),
    Option("null_damping", "controller.null_damping", CONTROL,
           f"null-space joint damping for redundant arms [N·m·s/rad] (default: {NULL_DAMPING:g}, "
           "lowered "
           "to the stability budget of a light arm under automatic gains)", "float", "D",
           valid=">= 0, finite"),
    Option("rate", "controller.rate", CONTROL, "controller rate [Hz]", "float", "HZ",
           default=1000.0, valid=f"> 0, {BUDGET}"),
    Option("substeps", "simulation.substeps", CONTROL,
           "integrator steps per controller period", "int", "N",
           default=1, valid=f">= 1, {BUDGET}"),
    Option("integrator", "simulation.integrator", CONTROL,
           "plant integration with the torque held per tick: Heun's second-order method "
           "(heun: peaks within about 1e-5 at 1 kHz), classical Runge-Kutta (rk4: about "
           "1e-11, twice the cost) or first-order semi-implicit Euler (euler: about 1e-2, "
           "the earlier default, to reproduce old results); docs/modelling.md", "choice",
           None, ("heun", "rk4", "euler"), default="heun"),
    Option("settle", "simulation.settle", CONTROL,
           "horizon simulated after T_f with the goal held [s]; the motion must arrive "
           "within it", "float", "S", default=1.0, valid=f">= 0, {BUDGET}"),
    Option("pos_tol", "arrival.position", CONTROL, "arrival position tolerance [m]", "float",
           "M", default=5e-3, valid="> 0, finite"),
    Option("rot_tol", "arrival.orientation", CONTROL, "arrival orientation tolerance [rad]",
           "float", "RAD", default=1e-2, valid="> 0, finite"),
    Option("vel_tol", "arrival.velocity", CONTROL,
           "at-rest joint speed tolerance [rad/s or m/s]", "float", "V",
           default=5e-2, valid="> 0, finite"),
    Option("arrival_band", "arrival.band", CONTROL,
           "arrival tolerances: fixed, the three values above; scaled, ISO 9283's band "
           "scaled to the task (1e-3 of max(travel, reach)), at rest when the end "
           "effector's own speed |J(q) qd| is below the band crossed in 0.1 s "
           "(not with --pos-tol, --rot-tol, --vel-tol; docs/modelling.md)", "choice", None,
           ("fixed", "scaled"), default="fixed"),
    Option("backend", "simulation.backend", CONTROL,
           "rollout simulation: the compiled kernel if built (auto), the Python path, or "
           "the compiled kernel or an error (see docs/performance.md)", "choice", None,
           ("auto", "python", "compiled"), default="auto"),
    Option("objective", "search.objective", SEARCH,
           "what is minimised: arrival, the time until the end effector is within the "
           "arrival tolerances with every joint at rest for good; reference, the reference "
           "duration T_f (the paper's). T_f is the searched variable in both", "choice",
           None, ("arrival", "reference"), default="arrival"),
    Option("t_min", "search.t_min", SEARCH, "lower bound of T_f [s]", "float", "S",
           default=0.2, valid="> 0, below --t-max"),
    Option("t_max", "search.t_max", SEARCH, "upper bound of T_f [s]", "float", "S",
           default=5.0, valid=f"> 0, {BUDGET}"),
    Option("population", "search.population", SEARCH, f"population size{GA_ONLY}", "int", "N",
           default=20, valid=f">= 2, {BUDGET}"),
    Option("generations", "search.generations", SEARCH, f"generations{GA_ONLY}", "int", "N",
           default=20, valid=">= 1"),
    Option("elites", "search.elites", SEARCH, f"elite individuals{GA_ONLY}", "int", "N",
           default=5, valid="0 to population - 1"),
    Option("tolerance", "search.tolerance", SEARCH, f"the GA's function tolerance on T_f "
           f"[s]{GA_ONLY}", "float",
           "S", default=1e-8, valid="> 0, finite"),
    Option("stall_generations", "search.stall_generations", SEARCH,
           "end the GA after this many generations without improvement (0: automatic, 5 "
           f"for T_f alone, off with shape parameters){GA_ONLY}", "int", "N", default=0,
           valid=">= 0"),
    Option("seed", "search.seed", SEARCH, "random seed", "int", "N",
           default=1, valid=f"0 to {2**32 - 1}"),
    Option("polish_resolution", "search.polish_resolution", SEARCH,
           "narrow the search's best bracket down to this width [s] (bisection for "
           "reference, grid refinement for arrival; after the GA, or after the nested search "
           "of --timing topp); 0 = no polish", "float", "S",
           default=1e-4, valid=">= 0, finite"),
    Option("payload", "robust.payload", ROBUST,
           "payload mass at the tool frame, a value or a range LO..HI [kg]; any robustness "
           "option makes the plan robust (docs/robustness.md)", "range", "KG[..KG]",
           valid=">= 0, finite"),
    Option("payload_com", "robust.payload_com", ROBUST,
           "the payload's centre of mass in the tool frame [m] (default: the frame origin)",
           "floats", "X", valid="three finite numbers"),
    Option("payload_inertia", "robust.payload_inertia", ROBUST,
           "the payload's principal moments of inertia about its centre of mass, along the "
           "tool frame's axes [kg·m²] (default: a point mass)", "floats", "I",
           valid="three numbers >= 0"),
    Option("mass_error", "robust.mass_error", ROBUST,
           "relative error on every link mass: each in [1 - E, 1 + E] times the URDF's [-]",
           "float", "E", valid="0 to below 1"),
    Option("com_error", "robust.com_error", ROBUST,
           "relative error on every link's centre of mass (its offset from the joint) [-]",
           "float", "E", valid="0 to below 1"),
    Option("inertia_error", "robust.inertia_error", ROBUST,
           "relative error on every link's rotational inertia [-]", "float", "E",
           valid="0 to below 1"),
    Option("friction", "robust.friction", ROBUST,
           "joint friction of the robust plant: urdf (the URDF's <dynamics damping "
           "friction>, where --viscous/--coulomb give none) or none", "choice", None,
           ("urdf", "none"), default="urdf"),
    Option("viscous", "robust.viscous", ROBUST,
           "viscous friction of every joint, a value or a range LO..HI [N·m·s/rad]; "
           "overrides the URDF's damping", "range", "B[..B]", valid=">= 0, finite"),
    Option("coulomb", "robust.coulomb", ROBUST,
           "Coulomb friction of every joint, a value or a range LO..HI [N·m]; overrides the "
           "URDF's friction", "range", "C[..C]", valid=">= 0, finite"),
    Option("delay", "robust.delay", ROBUST,
           "torque-command delay of the robust plant [controller ticks]", "int", "N",
           valid="0 to 1000"),
    Option("noise_q", "robust.noise_q", ROBUST,
           "measurement noise on q, standard deviation [rad or m] (seeded by --seed)",
           "float", "SIGMA", valid=">= 0, finite"),
    Option("noise_v", "robust.noise_v", ROBUST,
           "measurement noise on q̇, standard deviation [rad/s or m/s] (seeded by --seed)",
           "float", "SIGMA", valid=">= 0, finite"),
    Option("samples", "robust.samples", ROBUST,
           "sampled plants besides the corners of the payload and mass ranges (default: 16 "
           "when a robustness option is given)", "int", "N", valid="0 to 4096"),
    Option("sampler", "robust.sampler", ROBUST,
           "how the samples are drawn (seeded by --seed): lhs, a Latin hypercube, or sobol",
           "choice", None, ("lhs", "sobol"), default="lhs"),
    Option("robust_fraction", "robust.fraction", ROBUST,
           "the fraction of the samples that must hold every limit and arrive: below 1, "
           "the least T_f at which at least that fraction does (a chance-constrained "
           "reading, next to the T_f of every sample) [-]", "float", "F", default=1.0,
           valid="0 < F <= 1"),
    Option("workers", None, SEARCH,
           "processes evaluating the population in parallel (default: one per core; with "
           "the compiled kernel one process, whose rollouts already run on one thread per "
           "core)", "int", "N", valid=">= 1; capped at the cores and the population"),
)

BY_NAME: dict[str, Option] = {o.name: o for o in OPTIONS}

# What each kind of value must be, in a TOML file or as a planner.plan() keyword.
KIND_OF_KEY: dict[str, str] = {
    **{o.key: o.kind for o in OPTIONS if o.key},
    "robot.urdf": "str",
    "robot.name": "str",
    "robot.components": "strs",
    "scene.obstacle": "tables",
    "task.segments": "tables",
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
    "range": "a number, a string LO..HI or a list [LO, HI]",
    "scene": "a file path, or a list of obstacle tables",
    "tables": "a list of tables",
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
    "range": lambda x: _is_number(x) or isinstance(x, str) or (
        isinstance(x, (list, tuple)) and len(x) in (1, 2) and all(_is_number(v) for v in x)),
    "scene": lambda x: isinstance(x, (str, Mapping)) or hasattr(x, "__fspath__") or (
        isinstance(x, (list, tuple)) and all(isinstance(v, Mapping) for v in x)),
    "tables": lambda x: isinstance(x, (list, tuple)) and all(isinstance(v, Mapping) for v in x),
}


def expected_type(key: str, value: Any) -> str | None:
    """What a specification key's value must be, if ``value`` is not that; else None.

    Args:
        key: dotted key (:data:`planner.spec.defaults.DEFAULTS`).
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
EXTRA_KEYWORDS = ("config", "limits", "package_dirs", "progress", "name", "segments",
                  "scheduler")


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
    progress = given.get("progress")
    if progress is not None and not callable(progress):
        from planner.core.exceptions import ConfigError

        raise ConfigError(
            f"progress = {shown_value(progress)}: expected a function called after every "
            "generation (or None)"
        )


def help_text(option: Option) -> str:
    """``--help`` text: the option's help, its valid range and its default."""
    text = option.help
    if option.valid:
        text = f"{text} (valid: {option.valid})"
    default = option.default
    if default is None or default == {}:
        return text
    return f"{text} [default: {_shown(default)}]"


def _shown(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)
