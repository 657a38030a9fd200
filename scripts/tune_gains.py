"""Recompute the controller gains of the default task files from the task-space inertia.

The gains of ``planner/tasks/<robot>.toml`` for the spatial arms follow one rule
(docs/robots.md, "Gains"). With exact gravity compensation the closed loop near a
configuration is Lambda z'' + Kd z' + Kp e = 0 per task direction, Lambda =
(J M^-1 J^T)^-1 the task-space inertia. Per component i:

    Kp_i = Lambda_i w_i^2     [N/m] or [N m/rad]
    Kd_i = 2 zeta Lambda_i w_i  [N s/m] or [N m s/rad]

with zeta = 0.7, w_i = 40 rad/s to start with, and Lambda_i the geometric mean of the
smallest and largest diagonal entry Lambda_ii over 21 equally spaced configurations of
the joint line from ``q0`` to ``goal_q`` (in [kg] for x, y, z and [kg m^2] for rx, ry,
rz). Kp and Kd are each rounded to two significant digits.

Stability budget: the torque is held for one controller period h = 1 / rate [s] and the
velocity update is explicit, so the mode of M^-1 (J^T Kd J + d N) with eigenvalue l
[1/s] decays by the factor 1 - h l per tick (N = I - J^+ J, d the task file's null-space
damping, present only on redundant arms). While the largest h l along the line exceeds
0.8, the w of the component with the largest share Kd_i (J_i v)^2 / (v^T M v) of that
mode (v its eigenvector) is multiplied by 0.95 and the rounded gains are recomputed.

``--check`` recomputes the gains of every robot task file (all but planar3, whose gains
are fitted to the paper by scripts/calibrate_gains.py) and prints them next to the file's
values. A file value agrees when it has at most two significant digits and lies within
half a unit of the second significant digit of the unrounded recomputed gain (the
rounding tolerance), i.e. when it is that gain correctly rounded. ``--write`` prints the
``[controller]`` table to paste into a task file; it never edits files.

Exit codes: 0 every gain agrees (or ``--write`` printed), 1 a gain differs beyond the
rounding tolerance, 2 bad input (unknown robot, unreadable task file).

Examples::

    python scripts/tune_gains.py --check
    python scripts/tune_gains.py --check ur5 panda
    python scripts/tune_gains.py --write xarm7
"""

from __future__ import annotations

import argparse
import math
import sys
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from planner import config
from planner.cli_errors import print_stdout
from planner.exceptions import EXIT_BAD_INPUT, ConfigError, PlannerError, UnknownName
from planner.robot import RobotModel
from planner.robots import robot_layer, robots_with_default_task

EXIT_AGREE = 0
EXIT_DIFFER = 1
# planar3 holds the paper's fitted gains (scripts/calibrate_gains.py), not this rule.
NOT_TUNED = ("planar3",)


@dataclass(frozen=True)
class Rule:
    """The tuning rule of the task files.

    Attributes:
        omega: starting natural frequency of every component in [rad/s].
        zeta: damping ratio [-].
        budget: largest allowed h * l_max [-] (explicit damping diverges at 2).
        step: factor applied to one component's omega per reduction step [-].
        samples: configurations on the joint line q0 -> goal_q, ends included.
        max_steps: reduction steps before giving up.
        digits: significant digits of the written gains.
    """

    omega: float = 40.0
    zeta: float = 0.7
    budget: float = 0.8
    step: float = 0.95
    samples: int = 21
    max_steps: int = 200
    digits: int = 2


@dataclass(frozen=True)
class Sample:
    """Dynamics at one configuration of the joint line.

    Attributes:
        s: line parameter in [0, 1] (0 = q0, 1 = goal_q).
        M: joint-space inertia matrix, nv x nv, in [kg m^2] (revolute joints).
        J: task Jacobian of the controlled components, dim x nv, in [m/rad] and [rad/rad].
    """

    s: float
    M: np.ndarray
    J: np.ndarray


@dataclass(frozen=True)
class Mode:
    """The fastest damped mode along the line.

    Attributes:
        hl: h * l_max [-], its decay per controller tick.
        s: line parameter where it occurs.
        share: each component's part of hl [-] (the null-space part is not included).
    """

    hl: float
    s: float
    share: np.ndarray


@dataclass(frozen=True)
class NullSpace:
    """Self-motion of a redundant arm along the line.

    Attributes:
        inertia: smallest and largest n^T M n in [kg m^2] (n the unit null vector of J).
        decay: longest time constant n^T M n / d in [s].
        hl: largest h d l_max(M^-1 N) [-].
    """

    inertia: tuple[float, float]
    decay: float
    hl: float


@dataclass(frozen=True)
class Tuning:
    """Gains recomputed for one task.

    Attributes:
        robot: robot name.
        components: controlled components.
        inertia: Lambda_i per component in [kg] or [kg m^2] (unrounded).
        inertia_range: (min, max) of Lambda_ii along the line per component.
        omega: final natural frequency per component in [rad/s].
        kp_raw, kd_raw: gains before rounding, in the units of :class:`Gains`.
        kp, kd: gains rounded to ``Rule.digits`` significant digits.
        null_damping: d in [N m s/rad] included in the budget (0 if not redundant).
        worst: the fastest damped mode with the final gains.
        worst_start: the same at the starting omega.
        steps: reduction steps taken.
        dt: controller period h in [s].
        null: self-motion figures (redundant arms only).
    """

    robot: str
    components: tuple[str, ...]
    inertia: np.ndarray
    inertia_range: tuple[np.ndarray, np.ndarray]
    omega: np.ndarray
    kp_raw: np.ndarray
    kd_raw: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    null_damping: float
    worst: Mode
    worst_start: Mode
    steps: int
    dt: float
    null: NullSpace | None


@dataclass(frozen=True)
class Row:
    """One gain of one component: recomputed against the task file.

    Attributes:
        component: component name.
        gain: "kp" or "kd".
        raw: recomputed value before rounding.
        rounded: recomputed value rounded as in the files.
        file: the task file's value.
        tolerance: largest accepted |file - raw| (half a unit of the last kept digit).
        digits: significant digits a file value may have.
    """

    component: str
    gain: str
    raw: float
    rounded: float
    file: float
    tolerance: float
    digits: int = 2

    @property
    def agrees(self) -> bool:
        """The file value is the raw value correctly rounded: it has at most ``digits``
        significant digits and lies within ``tolerance`` of ``raw`` (at an exact tie
        both neighbours pass)."""
        representable = float(f"{self.file:.{self.digits}g}") == self.file
        return representable and abs(self.file - self.raw) <= self.tolerance * (1 + 1e-9)


def tuned_robots() -> list[str]:
    """Robots with a default task file whose gains follow this rule."""
    return [n for n in robots_with_default_task() if n not in NOT_TUNED]


def task_path(name: str) -> Path:
    """The default task file of ``name``.

    Raises:
        ConfigError: ``name`` is planar3 (paper gains, not this rule).
        UnknownName: ``name`` has no task file tuned by this rule.
    """
    if name in NOT_TUNED:
        raise ConfigError(
            f"the gains of '{name}' are fitted to the paper by scripts/calibrate_gains.py, "
            f"not set by this rule; choose from {', '.join(tuned_robots())}"
        )
    path = config.task_file(name)
    if name not in tuned_robots() or path is None:
        raise UnknownName("robot", name, tuned_robots())
    return path


def load_plan(name: str, path: Path | None = None) -> config.Plan:
    """Build the plan of robot ``name`` from its task file (or from ``path``)."""
    task = config.load_toml(task_path(name) if path is None else path)
    return config.build(config.merge(task, robot_layer(name)))


def mass_matrix(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Joint-space inertia M(q) from ``pin.crba`` (which fills the upper triangle)."""
    M = pin.crba(robot.model, robot.data, q)
    return np.triu(M) + np.triu(M, 1).T


def task_inertia(M: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Task-space inertia Lambda = (J M^-1 J^T)^-1, in [kg] / [kg m^2] on the diagonal."""
    return np.linalg.inv(J @ np.linalg.solve(M, J.T))


def line_samples(plan: config.Plan, n: int) -> list[Sample]:
    """M and the task Jacobian at ``n`` configurations from q0 to goal_q (per-DOF
    interpolation, so continuous joints move along the plain angle)."""
    robot, rows = plan.problem.robot, plan.problem.task.indices
    out = []
    for s in np.linspace(0.0, 1.0, n):
        q = robot.q_from_dofs((1 - s) * plan.q0_dofs + s * plan.goal_q_dofs)
        out.append(Sample(float(s), mass_matrix(robot, q), robot.frame_jacobian(q)[rows]))
    return out


def round_significant(values: np.ndarray, digits: int) -> np.ndarray:
    """Each value rounded to ``digits`` significant digits."""
    return np.array([float(f"{x:.{digits}g}") for x in values])


def rounding_tolerance(value: float, digits: int) -> float:
    """Half a unit of the last of ``digits`` significant digits of ``value``."""
    if value == 0:
        return 0.0
    return 0.5 * 10.0 ** (math.floor(math.log10(abs(value))) - digits + 1)


def gains_for(
    inertia: np.ndarray, omega: np.ndarray, zeta: float
) -> tuple[np.ndarray, np.ndarray]:
    """Unrounded (Kp, Kd) = (Lambda w^2, 2 zeta Lambda w) per component."""
    return inertia * omega**2, 2.0 * zeta * inertia * omega


def null_projector(J: np.ndarray) -> np.ndarray:
    """N = I - J^+ J, the projector on the null space of J (as the controller uses it)."""
    return np.eye(J.shape[1]) - np.linalg.pinv(J) @ J


def fastest_mode(samples: Sequence[Sample], kd: np.ndarray, null_damping: float, dt: float) -> Mode:
    """Largest h l over the line, l the eigenvalues of M^-1 (J^T Kd J + d N) in [1/s].

    Args:
        samples: the line's dynamics.
        kd: damping gains per component.
        null_damping: d in [N m s/rad]; 0 for a non-redundant arm.
        dt: controller period h in [s].
    """
    best = Mode(0.0, 0.0, np.zeros(kd.size))
    for smp in samples:
        D = smp.J.T @ np.diag(kd) @ smp.J
        if null_damping:
            D = D + null_damping * null_projector(smp.J)
        values, vectors = np.linalg.eig(np.linalg.solve(smp.M, D))
        i = int(np.argmax(values.real))
        hl = dt * float(values[i].real)
        if hl > best.hl:
            v = vectors[:, i].real
            share = dt * kd * (smp.J @ v) ** 2 / float(v @ smp.M @ v)
            best = Mode(hl, smp.s, share)
    return best


def null_space(samples: Sequence[Sample], null_damping: float, dt: float) -> NullSpace:
    """Self-motion inertia, decay time and damping step of a redundant arm's null space."""
    inertias, hls = [], []
    for smp in samples:
        n = np.linalg.svd(smp.J)[2][-1]
        inertias.append(float(n @ smp.M @ n))
        rates = np.linalg.eigvals(np.linalg.solve(smp.M, null_projector(smp.J))).real
        hls.append(dt * null_damping * float(rates.max()))
    lo, hi = min(inertias), max(inertias)
    decay = hi / null_damping if null_damping > 0 else math.inf
    return NullSpace((lo, hi), decay, max(hls))


def tune(plan: config.Plan, rule: Rule = Rule()) -> Tuning:
    """Recompute the gains of one task by the rule (see the module docstring).

    Raises:
        ConfigError: the budget is still exceeded after ``rule.max_steps`` steps (the
            budget is too tight, or the null damping alone exceeds it).
    """
    problem = plan.problem
    robot, task = problem.robot, problem.task
    dt = problem.settings.dt
    samples = line_samples(plan, rule.samples)
    diagonals = np.array([np.diag(task_inertia(smp.M, smp.J)) for smp in samples])
    lo, hi = diagonals.min(axis=0), diagonals.max(axis=0)
    inertia = np.sqrt(lo * hi)
    redundant = robot.nv > task.dim
    d = problem.gains.null_damping if redundant else 0.0

    omega = np.full(task.dim, rule.omega)
    kd = round_significant(gains_for(inertia, omega, rule.zeta)[1], rule.digits)
    start = worst = fastest_mode(samples, kd, d, dt)
    steps = 0
    while worst.hl > rule.budget:
        if steps == rule.max_steps:
            raise ConfigError(
                f"{robot.name}: h*l_max is still {worst.hl:.3f} > budget {rule.budget:g} "
                f"after {steps} omega reductions; raise --budget or lower the task file's "
                "null_damping"
            )
        omega[int(np.argmax(worst.share))] *= rule.step
        kd = round_significant(gains_for(inertia, omega, rule.zeta)[1], rule.digits)
        worst = fastest_mode(samples, kd, d, dt)
        steps += 1
    kp_raw, kd_raw = gains_for(inertia, omega, rule.zeta)
    return Tuning(
        robot=robot.name,
        components=tuple(task.components),
        inertia=inertia,
        inertia_range=(lo, hi),
        omega=omega,
        kp_raw=kp_raw,
        kd_raw=kd_raw,
        kp=round_significant(kp_raw, rule.digits),
        kd=round_significant(kd_raw, rule.digits),
        null_damping=d,
        worst=worst,
        worst_start=start,
        steps=steps,
        dt=dt,
        null=null_space(samples, d, dt) if redundant else None,
    )


def compare(tuning: Tuning, plan: config.Plan, digits: int = Rule.digits) -> list[Row]:
    """Rows of recomputed against file gains, Kp then Kd per component."""
    gains = plan.problem.gains
    rows = []
    for i, comp in enumerate(tuning.components):
        for name, raw, rounded, file in (
            ("kp", tuning.kp_raw, tuning.kp, gains.kp),
            ("kd", tuning.kd_raw, tuning.kd, gains.kd),
        ):
            value = float(raw[i])
            rows.append(
                Row(comp, name, value, float(rounded[i]), float(file[i]),
                    rounding_tolerance(value, digits), digits)
            )
    return rows


def check_robot(
    name: str, rule: Rule = Rule(), path: Path | None = None
) -> tuple[Tuning, list[Row]]:
    """Recompute robot ``name``'s gains and compare them with its task file (or ``path``)."""
    plan = load_plan(name, path)
    tuning = tune(plan, rule)
    return tuning, compare(tuning, plan, rule.digits)


def _numbers(values: np.ndarray, fmt: str = ".3g") -> str:
    return " ".join(f"{x:{fmt}}" for x in values)


def describe(tuning: Tuning, rule: Rule) -> list[str]:
    """Summary lines of a tuning: inertia, omega, the stability budget, null space."""
    lines = [
        f"Lambda_i [kg | kg m^2]: {_numbers(tuning.inertia)}"
        f" (range along the line {_numbers(tuning.inertia_range[0])} .. "
        f"{_numbers(tuning.inertia_range[1])})",
        f"omega [rad/s]: {_numbers(tuning.omega, '.1f')} ({tuning.steps} reduction steps)",
        f"worst h*l_max along the line: {tuning.worst.hl:.3f} at s = {tuning.worst.s:.2f}"
        f" (at omega = {rule.omega:g} rad/s: {tuning.worst_start.hl:.3f}; budget "
        f"{rule.budget}; h = {tuning.dt * 1e3:g} ms)",
    ]
    if tuning.null is not None:
        ns = tuning.null
        lines.append(
            f"null space (d = {tuning.null_damping:g} N m s/rad from the task file): n^T M n "
            f"{ns.inertia[0]:.3g}-{ns.inertia[1]:.3g} kg m^2, decay <= {ns.decay:.3f} s, "
            f"h d l_max(M^-1 N) <= {ns.hl:.3f}"
        )
    return lines


def report(tuning: Tuning, rows: Sequence[Row], rule: Rule) -> list[str]:
    """The ``--check`` table of one robot."""
    lines = [f"{tuning.robot} ({task_path(tuning.robot).name})"]
    lines += ["  " + line for line in describe(tuning, rule)]
    lines.append(
        f"  {'comp':<5}{'gain':<5}{'recomputed':>13}{'rounded':>10}{'task file':>11}"
        f"{'tolerance':>11}  status"
    )
    for r in rows:
        status = "ok" if r.agrees else "DIFFERS"
        lines.append(
            f"  {r.component:<5}{r.gain:<5}{r.raw:>13.5g}{r.rounded:>10.6g}{r.file:>11.6g}"
            f"{r.tolerance:>11.3g}  {status}"
        )
    return lines


def controller_snippet(tuning: Tuning, rule: Rule) -> str:
    """The ``[controller]`` table of a task file with the recomputed gains."""
    def arr(a: np.ndarray) -> str:
        return "[" + ", ".join(repr(float(x)) for x in a) + "]"

    reduced = [
        f"{c} {w:.1f}"
        for c, w in zip(tuning.components, tuning.omega, strict=True)
        if w < rule.omega
    ]
    omega = (
        f"w reduced to {', '.join(reduced)} rad/s by the stability check ({rule.omega:g} "
        "rad/s elsewhere)" if reduced else f"w {rule.omega:g} rad/s on every component"
    )
    modes = "M^-1 (J^T Kd J + d N)" if tuning.null is not None else "M^-1 J^T Kd J"
    comment = (
        "Generated by scripts/tune_gains.py: Kp = Lambda_i w^2, Kd = 2 zeta Lambda_i w, "
        f"zeta = {rule.zeta:g}, {omega}. Worst h * max eig({modes}) along the joint line "
        f"q0 -> goal_q: {tuning.worst.hl:.3f} (budget {rule.budget:g})."
    )
    lines = [
        "[controller]",
        *textwrap.wrap(comment, 90, initial_indent="# ", subsequent_indent="# "),
        f"kp = {arr(tuning.kp)}",
        f"kd = {arr(tuning.kd)}",
    ]
    if tuning.null is not None:
        lines.append(f"null_damping = {tuning.null_damping!r}")
    return "\n".join(lines)


def get_argument_parser() -> argparse.ArgumentParser:
    """The command line of this script."""
    parser = argparse.ArgumentParser(
        prog="tune_gains.py",
        description=(
            "Recompute the controller gains of the default task files (planner/tasks/"
            "<robot>.toml) from the task-space inertia: Kp = Lambda w^2, Kd = 2 zeta Lambda "
            "w, w lowered per component until h * l_max <= budget along the joint line "
            "(docs/robots.md). A file gain agrees when it has two significant digits and lies "
            "within half a unit of the second one of the unrounded recomputed gain (i.e. it "
            "is that gain correctly rounded). Exit codes: 0 all agree, 1 a gain differs, 2 "
            "bad input."
        ),
    )
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument(
        "--check", action="store_true",
        help="compare the recomputed gains with the task files (exit 1 if any differs)",
    )
    mode.add_argument(
        "--write", action="store_true",
        help="print the recomputed [controller] table per robot (files are not edited)",
    )
    parser.add_argument(
        "robots", nargs="*", metavar="ROBOT",
        help=f"robots to tune (default: all with a task file: {', '.join(tuned_robots())})",
    )
    parser.add_argument("--omega", type=float, default=Rule.omega,
                        help="starting natural frequency [rad/s] (default %(default)s)")
    parser.add_argument("--zeta", type=float, default=Rule.zeta,
                        help="damping ratio [-] (default %(default)s)")
    parser.add_argument("--budget", type=float, default=Rule.budget,
                        help="largest h * l_max [-] (default %(default)s)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``--check`` or ``--write``; returns the exit code."""
    args = get_argument_parser().parse_args(argv)
    for name, value in (("--omega", args.omega), ("--zeta", args.zeta),
                        ("--budget", args.budget)):
        if not (math.isfinite(value) and value > 0):
            print(f"tune_gains.py: error: {name} = {value!r} must be a positive number",
                  file=sys.stderr)
            return EXIT_BAD_INPUT
    rule = Rule(omega=args.omega, zeta=args.zeta, budget=args.budget)
    names = args.robots or tuned_robots()
    try:
        for name in names:
            task_path(name)
        results = [check_robot(name, rule) for name in names]
    except PlannerError as exc:
        print(f"tune_gains.py: error: {exc}", file=sys.stderr)
        return exc.exit_code
    blocks = []
    for tuning, rows in results:
        if args.write:
            blocks.append(f"# {tuning.robot}: planner/tasks/{task_path(tuning.robot).name}")
            blocks.append("# " + "\n# ".join(describe(tuning, rule)))
            blocks.append(controller_snippet(tuning, rule) + "\n")
        else:
            blocks.append("\n".join(report(tuning, rows, rule)) + "\n")
    if args.write:
        print_stdout("\n".join(blocks))
        return EXIT_AGREE
    bad = [f"{t.robot} {r.component} {r.gain}" for t, rows in results for r in rows
           if not r.agrees]
    if bad:
        blocks.append(f"{len(bad)} gain(s) differ from the task files beyond the rounding "
                      "tolerance: " + ", ".join(bad))
    else:
        n = sum(len(rows) for _, rows in results)
        blocks.append(f"all {n} gains of {len(results)} robot(s) agree with the task files "
                      "(each is the recomputed gain rounded to 2 significant digits)")
    print_stdout("\n".join(blocks))
    return EXIT_DIFFER if bad else EXIT_AGREE


if __name__ == "__main__":
    sys.exit(main())
