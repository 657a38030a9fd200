"""Exceptions raised by the planner.

Every exception carries the data a user needs to fix the problem, and a one-line
message that says what is wrong and how to fix it. The CLI maps them to exit codes:
:class:`InputError` and its subclasses give exit code 2, :class:`NoFeasiblePlan` gives 3.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Sequence

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2
EXIT_INFEASIBLE = 3
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143


def _shown(names: Sequence[str], limit: int = 80) -> str:
    """Comma-separated names, cut after ``limit``."""
    return ", ".join(names[:limit]) + (", ..." if len(names) > limit else "")


_REF = re.compile("\x1f([a-z_0-9]+)\x1f([^\x1e]*)\x1e")


def option(name: str, value: str = "") -> str:
    """Name an option inside an exception message.

    ``str(exc)`` shows it as the keyword of :func:`planner.plan` (``t_max``,
    ``limits['joint1']['effort']``); the command line shows it as its flag (``--t-max``,
    ``--limit joint1.effort=VALUE``), through :meth:`PlannerError.cli_message`.

    Args:
        name: the keyword, snake_case (``t_max``, ``limit``, ``lock``).
        value: what follows the flag on the command line (``joint1.effort=VALUE``).
    """
    return f"\x1f{name}\x1f{value}\x1e"


def _as_keyword(m: re.Match) -> str:
    name, value = m.group(1), m.group(2)
    if name == "limit" and value:
        joint, _, rest = value.partition(".")
        quantity = rest.split("=")[0]
        return f"limits['{joint}']['{quantity}']"
    if name == "lock" and value:
        return f"lock['{value.split('=')[0]}']"
    return name


def _as_flag(m: re.Match) -> str:
    name, value = m.group(1), m.group(2)
    return f"--{name.replace('_', '-')}" + (f" {value}" if value else "")


def render(message: str, cli: bool = False) -> str:
    """A message with its option references shown as keywords, or as flags (``cli``)."""
    return _REF.sub(_as_flag if cli else _as_keyword, message)


class PlannerError(Exception):
    """Base class of all planner exceptions.

    Messages name options with :func:`option`: as keywords in ``str(exc)``, as command-line
    flags in :meth:`cli_message`.
    """

    exit_code = EXIT_INTERNAL

    def __str__(self) -> str:
        return render(super().__str__())

    def cli_message(self) -> str:
        """The message with options shown as ``plan`` flags."""
        return render(super().__str__(), cli=True)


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
    """The robot has a floating (free-flyer) or planar root joint.

    Attributes:
        joint: the floating joint.
        kind: the joint type.
        valid: fixed-base robots that can be planned instead, if known.
        robot: the robot's name when it was asked for by name.
    """

    def __init__(
        self, joint: str, kind: str, valid: Sequence[str] = (), robot: str | None = None
    ):
        self.joint = joint
        self.kind = kind
        self.valid = list(valid)
        self.robot = robot
        if robot:
            what = f"robot '{robot}' has a {kind} base"
        else:
            what = f"joint '{joint}' is a {kind} joint"
        if self.valid:
            fix = "choose a fixed-base robot: " + _shown(self.valid)
        else:
            fix = "make the root joint 'fixed' in the URDF, or load the arm's own URDF"
        super().__init__(f"{what}: this planner needs a fixed-base arm; {fix}")


class MissingLimit(InputError):
    """One or more joints have no usable velocity, effort or position limit.

    Attributes:
        joint: the first joint named.
        quantity: its first missing quantity ("effort", "velocity", "lower", "upper").
        quantities: every missing quantity of that joint.
        value: the unusable value found for it (zero, negative or infinite; or a text such
            as "an empty range [0, 0]"), None if absent.
        problems: every (joint, quantities, value) found, in joint order.
    """

    def __init__(
        self,
        joint: str,
        quantity: str | Sequence[str],
        value: float | None = None,
        more: Sequence[tuple[str, Sequence[str], float | None]] = (),
    ):
        names = [quantity] if isinstance(quantity, str) else list(quantity)
        self.joint = joint
        self.quantity = names[0]
        self.quantities = names
        self.value = value
        self.problems = [(joint, names, value), *((j, list(q), v) for j, q, v in more)]
        grouped: list[tuple[str, list[str], str]] = []
        for j, qs, v in self.problems:
            if isinstance(v, str):
                found = v
            else:
                found = "missing" if v is None or not math.isfinite(v) else f"{v:g}"
            if grouped and grouped[-1][0] == j and grouped[-1][2] == found:
                grouped[-1][1].extend(qs)  # one joint, one value: one phrase
            else:
                grouped.append((j, list(qs), found))
        parts, flags = [], []
        per_quantity: dict[str, int] = {}
        for j, qs, found in grouped:
            what = qs[0] if len(qs) == 1 else ", ".join(qs[:-1]) + " and " + qs[-1]
            plural = "limits are" if len(qs) > 1 else "limit is"
            parts.append(f"joint '{j}': {what} {plural} {found}")
            flags += [option("limit", f"{j}.{q}=VALUE") for q in qs]
            for q in qs:
                per_quantity[q] = per_quantity.get(q, 0) + 1
        several = len(flags) > 1
        shared = [q for q, n in per_quantity.items() if n > 1 and q in ("velocity", "effort")]
        every = (
            f" (or {' '.join(option('limit', f'*.{q}=VALUE') for q in shared)} for every joint)"
            if shared else ""
        )
        super().__init__(
            f"{'; '.join(parts)}; give {'them' if several else 'it'} in the URDF <limit> "
            f"tag{'s' if len(self.problems) > 1 else ''} or with {' '.join(flags)}{every}"
        )

    @classmethod
    def raise_all(cls, problems: Sequence[tuple[str, Sequence[str], float | None]]) -> None:
        """Raise one exception naming every (joint, quantities, value) problem, if any."""
        if problems:
            (joint, quantities, value), *more = problems
            raise cls(joint, list(quantities), value, more)


class UnknownName(InputError):
    """A frame, joint, robot or component name that does not exist."""

    def __init__(self, kind: str, name: str, valid: Sequence[str]):
        self.kind = kind
        self.name = name
        self.valid = list(valid)
        folded = [v for v in self.valid if v.casefold() == str(name).casefold()]
        close = folded or difflib.get_close_matches(name, self.valid, n=3, cutoff=0.6)
        if not close:  # a near miss in another case: 'Tool0' for 'tool0'
            lower = {v.casefold(): v for v in self.valid}
            close = [lower[c] for c in difflib.get_close_matches(
                str(name).casefold(), list(lower), n=3, cutoff=0.6)]
        hint = f"did you mean {' or '.join(repr(c) for c in close)}? " if close else ""
        super().__init__(f"unknown {kind} '{name}'; {hint}valid choices: {_shown(self.valid)}")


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


class PostureBeyondLimit(InputError):
    """Holding the arm still at a configuration already needs more torque than a joint's
    effort limit: no motion from (or to) there can be feasible.

    Attributes:
        what: "start configuration" or "goal configuration".
        joint: the joint.
        torque: the gravity torque needed there in [N·m] or [N].
        limit: its effort limit.
    """

    def __init__(self, what: str, joint: str, torque: float, limit: float):
        self.what = what
        self.joint = joint
        self.torque = torque
        self.limit = limit
        fix = option("q0") if what.startswith("start") else option("goal")
        super().__init__(
            f"{what}: holding the arm still there already needs {abs(torque):.4g} at joint "
            f"'{joint}' against gravity, beyond its effort limit {limit:.4g}; choose another "
            f"{fix} or raise the limit with {option('limit', f'{joint}.effort=VALUE')}"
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


class SearchSettingError(ConfigError):
    """A GA setting is unusable (population, generations, elites, or the series budget
    they imply): ``plan-compare`` shares it between all jobs, so it stops with exit 2
    instead of skipping every row."""


class UnstableGains(InputError):
    """The closed loop diverges even for the slowest motion: the gains are too high for
    the controller rate.

    Attributes:
        rate: controller rate in [Hz].
        duration: motion time T_f in [s] of the test run (the upper search bound).
        time: when the simulation diverged, in [s].
        kp: largest stiffness.
        kd: largest damping.
        from_task_file: the gains are the robot's default task file's, tuned for that
            file's start and goal.
    """

    def __init__(self, rate: float, duration: float, time: float, kp: float, kd: float,
                 from_task_file: bool = False):
        self.rate = rate
        self.duration = duration
        self.time = time
        self.kp = kp
        self.kd = kd
        self.from_task_file = from_task_file
        fix = f"lower {option('kp')}/{option('kd')} or raise {option('rate')}"
        if from_task_file:
            fix = (f"they are the robot's task-file gains, chosen for its own start and goal: "
                   f"give {option('gains', 'auto')} to tune them for this task, or {fix}")
        super().__init__(
            f"the closed loop diverges at t = {time:.3g} s even for the slowest motion "
            f"(T_f = t-max = {duration:g} s): gains up to Kp = {kp:g}, Kd = {kd:g} are too "
            f"high for the {rate:g} Hz controller rate; {fix}"
        )


class PlaceholderLimits(InputError):
    """No joint limit binds even at the shortest motion the default search tries: the
    velocity and effort limits are far above what the motion needs (placeholders in the
    URDF, or values given that are not the actuators'), so T_f would be set by the
    controller rate and the interval, not by the robot.

    Attributes:
        duration: the motion time tried, in [s] (the default interval's floor).
        ticks: controller ticks in it.
        used: per quantity, (quantity, joint, fraction, limit, unit, every, given): the
            joint using the largest ``fraction`` of its ``limit`` [unit]; ``every``: all
            joints have that limit; ``given``: it was set with ``--limit``.
    """

    def __init__(self, duration: float, ticks: int,
                 used: Sequence[tuple[str, str, float, float, str, bool, bool]]):
        self.duration = duration
        self.ticks = ticks
        self.used = list(used)
        parts, flags = [], []
        for quantity, joint, fraction, limit, unit, every, given in self.used:
            where = "every joint" if every else f"joint '{joint}'"
            src = "given" if given else "URDF"
            parts.append(f"{quantity} {limit:g} {unit} ({src}, {where}) at most "
                         f"{100 * fraction:.2g} % used ({joint})")
            flags.append(option("limit", f"JOINT.{quantity}=VALUE"))
        super().__init__(
            f"no joint limit binds even at T_f = {duration:g} s ({ticks} controller ticks, "
            f"the shortest motion the default search tries): {'; '.join(parts)}; such "
            f"limits look like placeholders, not the actuators' ratings, and T_f would rest "
            f"on the search interval: give the real ones with {' and '.join(flags)} (JOINT "
            f"'*' for every joint), or {option('t_min')} to plan with these limits in an "
            "interval of your own"
        )


class NoFeasiblePlan(PlannerError):
    """No motion time in the search interval satisfies every constraint."""

    exit_code = EXIT_INFEASIBLE

    def __init__(
        self, t_lo: float, t_hi: float, best_t: float, broken: str, result=None,
        advice: str | None = None,
    ):
        self.t_lo = t_lo
        self.t_hi = t_hi
        self.best_t = best_t
        self.broken = broken
        self.result = result
        advice = advice or f"widen {option('t_max')} or lower the gains"
        super().__init__(
            f"no feasible T_f in [{t_lo:g}, {t_hi:g}] s; the closest individual, "
            f"T_f = {best_t:.6g} s, broke {broken}; {advice}"
        )
