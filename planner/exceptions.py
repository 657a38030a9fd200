"""Exceptions raised by the planner.

Every exception carries the data a user needs to fix the problem, and a one-line
message that says what is wrong and how to fix it. The CLI maps them to exit codes:
:class:`InputError` and its subclasses give exit code 2, :class:`NoFeasiblePlan` gives 3.
"""

from __future__ import annotations

from collections.abc import Sequence

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2
EXIT_INFEASIBLE = 3
EXIT_INTERRUPTED = 130


class PlannerError(Exception):
    """Base class of all planner exceptions."""

    exit_code = EXIT_INTERNAL


class InputError(PlannerError):
    """The user's input (files, options, values) cannot be used."""

    exit_code = EXIT_BAD_INPUT


class URDFError(InputError):
    """A URDF file is missing, not XML, or not a valid robot description."""

    def __init__(self, path: str, reason: str):
        self.path = path
        self.reason = reason
        super().__init__(f"cannot load URDF '{path}': {reason}")


class FloatingBaseError(InputError):
    """The robot has a floating (free-flyer) or planar root joint."""

    def __init__(self, joint: str, kind: str):
        self.joint = joint
        self.kind = kind
        super().__init__(
            f"joint '{joint}' is a {kind} joint: this planner needs a fixed-base arm; "
            "load the arm alone, or lock the base joint with --lock"
        )


class MissingLimit(InputError):
    """A joint has no usable velocity or effort limit."""

    def __init__(self, joint: str, quantity: str, value: float | None = None):
        self.joint = joint
        self.quantity = quantity
        self.value = value
        found = "is missing" if value is None else f"is {value:g}"
        super().__init__(
            f"joint '{joint}': {quantity} limit {found}; give it in the URDF <limit> tag "
            f"or override it with --limit {joint}.{quantity}=VALUE"
        )


class UnknownName(InputError):
    """A frame, joint, robot or component name that does not exist."""

    def __init__(self, kind: str, name: str, valid: Sequence[str]):
        self.kind = kind
        self.name = name
        self.valid = list(valid)
        shown = ", ".join(self.valid[:40]) + (", ..." if len(self.valid) > 40 else "")
        super().__init__(f"unknown {kind} '{name}'; valid choices: {shown}")


class NotWithinLimits(InputError):
    """A joint value lies outside its limits."""

    def __init__(self, what: str, joint: str, value: float, lower: float, upper: float):
        self.what = what
        self.joint = joint
        self.value = value
        self.lower = lower
        self.upper = upper
        super().__init__(
            f"{what}: joint '{joint}' = {value:.6g} is outside its limits "
            f"[{lower:.6g}, {upper:.6g}]"
        )


class UnreachablePose(InputError):
    """Inverse kinematics found no configuration within limits for a pose."""

    def __init__(self, what: str, error: float, detail: str = ""):
        self.what = what
        self.error = error
        extra = f" ({detail})" if detail else ""
        super().__init__(
            f"{what} is unreachable: the closest configuration within the joint limits "
            f"misses it by {error:.4g}{extra}; move the pose into the workspace"
        )


class ConfigError(InputError):
    """A command-line option or configuration value is invalid."""


class NoFeasiblePlan(PlannerError):
    """No motion time in the search interval satisfies every constraint."""

    exit_code = EXIT_INFEASIBLE

    def __init__(self, t_lo: float, t_hi: float, best_t: float, broken: str, result=None):
        self.t_lo = t_lo
        self.t_hi = t_hi
        self.best_t = best_t
        self.broken = broken
        self.result = result
        super().__init__(
            f"no feasible T_f in [{t_lo:g}, {t_hi:g}] s; the closest individual, "
            f"T_f = {best_t:.6g} s, broke {broken}; widen --t-max or lower the gains"
        )
