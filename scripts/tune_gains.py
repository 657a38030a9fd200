"""Recompute the controller gains of the default task files from the task-space inertia.

The gains of ``planner/tasks/<robot>.toml`` for the spatial arms follow one rule,
:func:`planner.control.gains.auto_gains` (its module docstring and docs/robots.md, "Gains"):
Kp_i = Lambda_i w_i^2, Kd_i = 2 zeta Lambda_i w_i with Lambda_i sampled along the joint
line from ``q0`` to ``goal_q``, w lowered per component until h * l_max <= 0.8 at the
task file's controller rate and null-space damping, both rounded to two significant
digits. This script is its command line over the task files.

``--check`` recomputes the gains of every robot task file (all but planar3, whose gains
are fitted to the paper by scripts/calibrate_gains.py) and prints them next to the file's
values. A file value agrees when it has at most two significant digits and lies within
half a unit of the second significant digit of the unrounded recomputed gain (the
rounding tolerance), i.e. when it is that gain correctly rounded. ``--write`` prints the
``[controller]`` table to paste into a task file; it never edits files.

Exit codes: 0 every gain agrees (or ``--write`` printed), 1 a gain differs beyond the
rounding tolerance, 2 bad input (unknown robot, unreadable task file, bad rule value).

Examples::

    python scripts/tune_gains.py --check
    python scripts/tune_gains.py --check ur5 panda
    python scripts/tune_gains.py --write xarm7
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from planner import build_plan
from planner.cli.errors import print_stdout
from planner.control.gains import (
    DEFAULT_RULE,
    GainCheck,
    GainRule,
    GainTuning,
    auto_gains,
    check_gains,
)
from planner.core.exceptions import ConfigError, PlannerError, UnknownName
from planner.model.registry import robots_with_default_task
from planner.search.plan import Plan
from planner.spec import config as spec_config

EXIT_AGREE = 0
EXIT_DIFFER = 1
# planar3 holds the paper's fitted gains (scripts/calibrate_gains.py), not this rule.
NOT_TUNED = ("planar3",)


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
    path = spec_config.task_file(name)
    if name not in tuned_robots() or path is None:
        raise UnknownName("robot", name, tuned_robots())
    return path


def load_plan(name: str, path: Path | None = None) -> Plan:
    """Build the plan of robot ``name`` from its task file (``path`` on top of it, if given)."""
    task_path(name)
    return build_plan(name, config=path)


def tune(plan: Plan, rule: GainRule = DEFAULT_RULE) -> GainTuning:
    """The rule's gains for a task plan (its robot, task, joint line, rate and null damping).

    Raises:
        ConfigError: see :func:`planner.control.gains.auto_gains`.
    """
    problem = plan.problem
    return auto_gains(
        problem.robot, problem.task, plan.q0_dofs, plan.goal_q_dofs,
        problem.settings.rate, problem.gains.null_damping, rule,
    )


def check_robot(
    name: str, rule: GainRule = DEFAULT_RULE, path: Path | None = None
) -> tuple[GainTuning, list[GainCheck]]:
    """Recompute robot ``name``'s gains and check them against its task file (or ``path``)."""
    plan = load_plan(name, path)
    tuning = tune(plan, rule)
    return tuning, check_gains(tuning, plan.problem.gains.kp, plan.problem.gains.kd)


def report(tuning: GainTuning, rows: Sequence[GainCheck]) -> list[str]:
    """The ``--check`` table of one robot."""
    lines = [f"{tuning.robot} ({task_path(tuning.robot).name})"]
    lines += ["  " + line for line in tuning.describe()]
    lines.append(
        f"  {'comp':<5}{'gain':<5}{'recomputed':>13}{'rounded':>10}{'task file':>11}"
        f"{'tolerance':>11}  status"
    )
    for r in rows:
        status = "ok" if r.agrees else "DIFFERS"
        lines.append(
            f"  {r.component:<5}{r.gain:<5}{r.raw:>13.5g}{r.rounded:>10.6g}{r.given:>11.6g}"
            f"{r.tolerance:>11.3g}  {status}"
        )
    return lines


def controller_snippet(tuning: GainTuning) -> str:
    """The ``[controller]`` table of a task file with the recomputed gains."""
    rule = tuning.rule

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
    parser.add_argument("--omega", type=float, default=GainRule.omega,
                        help="starting natural frequency [rad/s] (default %(default)s)")
    parser.add_argument("--zeta", type=float, default=GainRule.zeta,
                        help="damping ratio [-] (default %(default)s)")
    parser.add_argument("--budget", type=float, default=GainRule.budget,
                        help="largest h * l_max [-] (default %(default)s)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``--check`` or ``--write``; returns the exit code."""
    args = get_argument_parser().parse_args(argv)
    names = args.robots or tuned_robots()
    try:
        rule = GainRule(omega=args.omega, zeta=args.zeta, budget=args.budget)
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
            blocks.append("# " + "\n# ".join(tuning.describe()))
            blocks.append(controller_snippet(tuning) + "\n")
        else:
            blocks.append("\n".join(report(tuning, rows)) + "\n")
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
