"""Task-space PD gains from the robot's inertia: the rule of the default task files.

With exact gravity compensation the closed loop near a configuration is
Lambda z'' + Kd z' + Kp e = 0 per task direction, Lambda = (J M^-1 J^T)^-1 the task-space
inertia. Per component i::

    Kp_i = Lambda_i w_i^2        [N/m] or [N m/rad]
    Kd_i = 2 zeta Lambda_i w_i   [N s/m] or [N m s/rad]

with zeta = 0.7, w_i = 40 rad/s to start with, and Lambda_i the geometric mean of the
smallest and largest diagonal entry Lambda_ii over 21 equally spaced configurations of
the joint line from q0 to goal_q (in [kg] for x, y, z and [kg m^2] for rx, ry, rz). Kp
and Kd are each rounded to two significant digits.

Stability budget: the torque is held for one controller period h = 1 / rate [s] and the
velocity update is explicit, so the mode of M^-1 (J^T Kd J + d N) with eigenvalue l
[1/s] decays by the factor 1 - h l per tick (N = I - J^+ J, d the null-space damping,
used only on redundant arms). While the largest h l along the line exceeds 0.8, the w of
the component with the largest share Kd_i (J_i v)^2 / (v^T M v) of that mode (v its
eigenvector) is multiplied by 0.95 and the rounded gains are recomputed.

:func:`auto_gains` needs only what is known before a plan exists (robot, task space,
start and goal joint values, controller rate, null damping); ``docs/robots.md``
("Gains") explains the rule and ``scripts/tune_gains.py`` checks the task files with it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from planner.control.common import null_projector
from planner.core.exceptions import ConfigError, option
from planner.model.robot import RobotModel
from planner.model.task_space import TaskSpace, singular_components
from planner.spec.options import ZETA


@dataclass(frozen=True)
class GainRule:
    """The tuning rule of the task files.

    Attributes:
        omega: starting natural frequency of every component in [rad/s].
        zeta: damping ratio [-].
        budget: largest allowed h * l_max [-] (explicit damping diverges at 2).
        step: factor applied to one component's omega per reduction step [-].
        samples: configurations on the joint line q0 -> goal_q, ends included.
        max_steps: reduction steps before giving up.
        digits: significant digits of the rounded gains.

    Raises:
        ConfigError: a value is not positive (``step`` not in (0, 1), ``samples`` < 2).
    """

    omega: float = 40.0
    zeta: float = ZETA
    budget: float = 0.8
    step: float = 0.95
    samples: int = 21
    max_steps: int = 200
    digits: int = 2

    def __post_init__(self) -> None:
        for name in ("omega", "zeta", "budget"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"gain rule {name} = {value!r} must be a positive number")
        if not 0 < self.step < 1:
            raise ConfigError(f"gain rule step = {self.step!r} must lie in (0, 1)")
        for name, least in (("samples", 2), ("max_steps", 0), ("digits", 1)):
            value = getattr(self, name)
            if int(value) != value or value < least:
                raise ConfigError(f"gain rule {name} = {value!r} must be an integer >= {least}")


DEFAULT_RULE = GainRule()
WEAK_OMEGA = 0.25  # [-] a final omega below this fraction of the start is reported
SINGULAR_SPREAD = 100.0  # [-] max / min of Lambda_ii along the line: near a singularity
STRONG_COUPLING = 0.5  # [-] correlation of two components of Lambda worth naming


@dataclass(frozen=True)
class Mode:
    """The fastest damped mode along the joint line.

    Attributes:
        hl: h * l_max [-], its decay per controller tick.
        s: line parameter where it occurs (0 = q0, 1 = goal_q).
        share: each component's part of ``hl`` [-] (the null-space part is not included).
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
class GainTuning:
    """Gains computed by :func:`auto_gains` for one task.

    Attributes:
        robot: robot name.
        components: controlled components.
        rule: the rule applied.
        inertia: Lambda_i per component in [kg] or [kg m^2] (the sampled task-space
            inertia; unrounded).
        inertia_range: (min, max) of Lambda_ii along the line per component.
        omega: final natural frequency per component in [rad/s].
        kp_raw, kd_raw: gains before rounding, in [N/m] / [N m/rad] and [N s/m] /
            [N m s/rad].
        kp, kd: the gains rounded to ``rule.digits`` significant digits.
        null_damping: d in [N m s/rad] included in the budget (0 if not redundant).
        worst: the fastest damped mode with the rounded gains.
        worst_start: the same at the starting omega.
        steps: omega reduction steps taken.
        dt: controller period h in [s].
        null: self-motion figures (redundant arms only).
        coupling: the most strongly coupled pair of components along the line and its
            correlation |Lambda_ij| / sqrt(Lambda_ii Lambda_jj) [-] (None with one
            component).
    """

    robot: str
    components: tuple[str, ...]
    rule: GainRule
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
    coupling: tuple[str, str, float] | None = None

    @property
    def zeta(self) -> float:
        """Damping ratio [-]."""
        return self.rule.zeta

    @property
    def hl_max(self) -> float:
        """The budget figure h * l_max [-] of the rounded gains along the line."""
        return self.worst.hl

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON summary (lists and floats; gains in the units of the attributes)."""
        out: dict[str, Any] = {
            "robot": self.robot,
            "components": list(self.components),
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "null_damping": self.null_damping,
            "omega": self.omega.tolist(),
            "zeta": self.zeta,
            "inertia": self.inertia.tolist(),
            "inertia_range": [a.tolist() for a in self.inertia_range],
            "hl_max": self.hl_max,
            "hl_max_at_s": self.worst.s,
            "budget": self.rule.budget,
            "rate": 1.0 / self.dt,
            "steps": self.steps,
        }
        if self.null is not None:
            out["null_space"] = {
                "inertia": list(self.null.inertia),
                "decay": self.null.decay,
                "hl": self.null.hl,
            }
        return out

    def weakness(self, frame: str) -> str | None:
        """Why the rule had to lower some component's omega below a quarter of its start
        (then the controller settles slowly, and arrival rather than a joint limit tends
        to bind T_f), or None when every omega stayed above that.

        Args:
            frame: the end-effector frame's name, for the message.
        """
        k = int(np.argmin(self.omega))
        if self.omega[k] >= WEAK_OMEGA * self.rule.omega:
            return None
        lo, hi = self.inertia_range
        spread = hi / lo
        s = int(np.argmax(spread))
        head = (
            f"automatic gains: omega of {self.components[k]} lowered to "
            f"{self.omega[k]:.3g} rad/s (of {self.rule.omega:g}) for stability at "
            f"{1.0 / self.dt:g} Hz"
        )
        if spread[s] > SINGULAR_SPREAD:
            return (
                f"{head}, because the joint line from {option('q0')} to {option('goal_q')} "
                f"passes near a singular configuration (task-space inertia of "
                f"{self.components[s]} {lo[s]:.3g} .. {hi[s]:.3g}); choose a start and goal "
                "away from it (a 2-link arm: the elbow on the same side at both)"
            )
        why = "the task-space inertia is strongly anisotropic"
        if self.coupling is not None and self.coupling[2] > STRONG_COUPLING:
            a, b, c = self.coupling
            why = (
                f"the task-space inertia at frame '{frame}' couples {a} and {b} "
                f"(correlation {c:.2f})"
            )
        return (
            f"{head}, because {why}, which gains per base axis cannot follow; a frame nearer "
            f"the wrist centre, fewer {option('components')} or a higher {option('rate')} "
            "let a joint limit bind"
        )

    def describe(self) -> list[str]:
        """Summary lines: inertia, omega, the stability budget, the null space."""
        rule = self.rule
        lines = [
            f"Lambda_i [kg | kg m^2]: {numbers_text(self.inertia)}"
            f" (range along the line {numbers_text(self.inertia_range[0])} .. "
            f"{numbers_text(self.inertia_range[1])})",
            f"omega [rad/s]: {numbers_text(self.omega, '.1f')} ({self.steps} reduction steps)",
            f"worst h*l_max along the line: {self.worst.hl:.3f} at s = {self.worst.s:.2f}"
            f" (at omega = {rule.omega:g} rad/s: {self.worst_start.hl:.3f}; budget "
            f"{rule.budget}; h = {self.dt * 1e3:g} ms)",
        ]
        if self.null is not None:
            ns = self.null
            lines.append(
                f"null space (d = {self.null_damping:g} N m s/rad): n^T M n "
                f"{ns.inertia[0]:.3g}-{ns.inertia[1]:.3g} kg m^2, decay <= {ns.decay:.3f} s, "
                f"h d l_max(M^-1 N) <= {ns.hl:.3f}"
            )
        return lines


@dataclass(frozen=True)
class GainCheck:
    """One given gain (e.g. a task file's) against the recomputed one.

    Attributes:
        component: component name.
        gain: "kp" or "kd".
        raw: recomputed value before rounding.
        rounded: recomputed value rounded as the rule does.
        given: the value checked.
        tolerance: largest accepted |given - raw| (half a unit of the last kept digit).
        digits: significant digits a given value may have.
    """

    component: str
    gain: str
    raw: float
    rounded: float
    given: float
    tolerance: float
    digits: int = 2

    @property
    def agrees(self) -> bool:
        """The given value is the raw value correctly rounded: it has at most ``digits``
        significant digits and lies within ``tolerance`` of ``raw`` (at an exact tie
        both neighbours pass)."""
        representable = float(f"{self.given:.{self.digits}g}") == self.given
        return representable and abs(self.given - self.raw) <= self.tolerance * (1 + 1e-9)


@dataclass(frozen=True)
class _Line:
    """Dynamics at the sampled configurations of the joint line, stacked.

    Attributes:
        s: line parameters (S,).
        M: joint-space inertia (S, nv, nv) in [kg m^2] (revolute joints).
        J: task Jacobian rows (S, dim, nv).
        N: null-space projectors I - J^+ J (S, nv, nv).
    """

    s: np.ndarray
    M: np.ndarray
    J: np.ndarray
    N: np.ndarray


def mass_matrix(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Joint-space inertia M(q) from ``pin.crba`` (which fills the upper triangle)."""
    M = pin.crba(robot.model, robot.data, q)
    return np.triu(M) + np.triu(M, 1).T


def task_inertia(M: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Task-space inertia Lambda = (J M^-1 J^T)^-1, in [kg] / [kg m^2] on the diagonal.
    ``M`` and ``J`` may be stacks (S, nv, nv) and (S, dim, nv)."""
    return np.linalg.inv(J @ np.linalg.solve(M, np.swapaxes(J, -1, -2)))


def round_significant(values: np.ndarray, digits: int) -> np.ndarray:
    """Each value rounded to ``digits`` significant digits."""
    return np.array([float(f"{x:.{digits}g}") for x in values])


def rounding_tolerance(value: float, digits: int) -> float:
    """Half a unit of the last of ``digits`` significant digits of ``value``."""
    if value == 0:
        return 0.0
    return 0.5 * 10.0 ** (math.floor(math.log10(abs(value))) - digits + 1)


def pd_gains(inertia: np.ndarray, omega: np.ndarray, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """Unrounded (Kp, Kd) = (Lambda w^2, 2 zeta Lambda w) per component."""
    return inertia * omega**2, 2.0 * zeta * inertia * omega


def _line_inertia(robot: RobotModel, task: TaskSpace, line: _Line):
    """(Lambda, its diagonals) on the line, (n, m, m) and (n, m); ConfigError naming the
    dependent components where J loses rank (Lambda undefined)."""
    try:
        lam = task_inertia(line.M, line.J)
        diagonals = np.diagonal(lam, axis1=1, axis2=2)
    except np.linalg.LinAlgError:
        lam, diagonals = None, np.full((len(line.s), task.dim), np.nan)
    if not (np.all(np.isfinite(diagonals)) and np.all(diagonals > 0)):
        raise ConfigError(
            f"{robot.name}: the task Jacobian ({', '.join(task.components)}) is singular on "
            "the joint line from the start to the goal; the task-space inertia is undefined"
            f"{singular_components(line.s, line.J, task.components)}")
    return lam, diagonals


def require_task_inertia(robot: RobotModel, task: TaskSpace, q0_dofs, goal_q_dofs) -> None:
    """:func:`auto_gains`' rank check alone, for ``osc`` (its gains need no inertia):
    ConfigError if J loses rank on the joint line from q0 to goal_q [rad or m]."""
    q0, goal = np.asarray(q0_dofs, dtype=float), np.asarray(goal_q_dofs, dtype=float)
    _line_inertia(robot, task, _line(robot, task, q0, goal, DEFAULT_RULE.samples))


def _line(
    robot: RobotModel, task: TaskSpace, q0_dofs: np.ndarray, goal_q_dofs: np.ndarray, n: int
) -> _Line:
    """M, J and N at ``n`` configurations from q0 to goal_q (per-DOF interpolation, so
    continuous joints move along the plain angle)."""
    s = np.linspace(0.0, 1.0, n)
    M, J = [], []
    for si in s:
        q = robot.q_from_dofs((1 - si) * q0_dofs + si * goal_q_dofs)
        M.append(mass_matrix(robot, q))
        J.append(robot.frame_jacobian(q)[task.indices])
    J_stack = np.array(J)
    return _Line(s, np.array(M), J_stack, null_projector(J_stack))


def _fastest_mode(line: _Line, kd: np.ndarray, null_damping: float, dt: float) -> Mode:
    """Largest h l over the line, l the eigenvalues of M^-1 (J^T Kd J + d N) in [1/s]."""
    D = np.matmul(np.swapaxes(line.J, 1, 2) * kd, line.J)
    if null_damping:
        D = D + null_damping * line.N
    values, vectors = np.linalg.eig(np.linalg.solve(line.M, D))
    top = np.argmax(values.real, axis=1)
    hl = dt * values.real[np.arange(len(top)), top]
    k = int(np.argmax(hl))
    if not hl[k] > 0.0:
        return Mode(0.0, 0.0, np.zeros(kd.size))
    v = vectors[k][:, top[k]].real
    share = dt * kd * (line.J[k] @ v) ** 2 / float(v @ line.M[k] @ v)
    return Mode(float(hl[k]), float(line.s[k]), share)


def _null_space(line: _Line, null_damping: float, dt: float) -> NullSpace:
    """Self-motion inertia, decay time and damping step of a redundant arm's null space."""
    n = np.linalg.svd(line.J)[2][:, -1]
    inertia = np.einsum("si,sij,sj->s", n, line.M, n)
    rates = np.linalg.eigvals(np.linalg.solve(line.M, line.N)).real.max(axis=1)
    lo, hi = float(inertia.min()), float(inertia.max())
    decay = hi / null_damping if null_damping > 0 else math.inf
    return NullSpace((lo, hi), decay, float(dt * null_damping * rates.max()))


def _check_inputs(
    robot: RobotModel, q0_dofs: Sequence[float], goal_q_dofs: Sequence[float], rate: float,
    null_damping: float,
) -> tuple[np.ndarray, np.ndarray]:
    ends = []
    for what, values in (("start", q0_dofs), ("goal", goal_q_dofs)):
        arr = np.asarray(values, dtype=float).reshape(-1)
        if arr.size != robot.nv or not np.all(np.isfinite(arr)):
            raise ConfigError(
                f"the {what} configuration needs {robot.nv} finite joint values, got {arr.tolist()}"
            )
        ends.append(arr)
    if not (math.isfinite(rate) and rate > 0):
        raise ConfigError(f"controller rate {rate!r} Hz must be positive")
    if not (math.isfinite(null_damping) and null_damping >= 0):
        raise ConfigError(f"null-space damping = {null_damping!r} must be >= 0")
    return ends[0], ends[1]


def damping_mode(
    robot: RobotModel,
    task: TaskSpace,
    q0_dofs: Sequence[float],
    goal_q_dofs: Sequence[float],
    rate: float,
    kd: Sequence[float],
    null_damping: float,
    samples: int = GainRule.samples,
) -> Mode:
    """The fastest damped mode of given gains along the joint line q0 -> goal_q: the
    budget figure h * l_max that :func:`auto_gains` keeps below ``GainRule.budget``.

    Args:
        robot: the robot.
        task: the controlled components.
        q0_dofs, goal_q_dofs: start and goal joint values per DOF in [rad] or [m].
        rate: controller rate in [Hz] (h = 1 / rate).
        kd: damping gain per component in [N s/m] or [N m s/rad].
        null_damping: d in [N m s/rad]; ignored unless the arm is redundant.
        samples: configurations on the line, ends included.

    Raises:
        ConfigError: bad joint values, rate or damping.
    """
    q0, goal = _check_inputs(robot, q0_dofs, goal_q_dofs, rate, null_damping)
    d = null_damping if robot.nv > task.dim else 0.0
    line = _line(robot, task, q0, goal, samples)
    return _fastest_mode(line, np.asarray(kd, dtype=float), d, 1.0 / rate)


def auto_gains(
    robot: RobotModel,
    task: TaskSpace,
    q0_dofs: Sequence[float],
    goal_q_dofs: Sequence[float],
    rate: float,
    null_damping: float,
    rule: GainRule = DEFAULT_RULE,
) -> GainTuning:
    """Kp and Kd of a task by the rule of the module docstring.

    Args:
        robot: the robot.
        task: the controlled components.
        q0_dofs, goal_q_dofs: start and goal joint values per DOF in [rad] or [m].
        rate: controller rate in [Hz] (h = 1 / rate).
        null_damping: d in [N m s/rad] counted in the budget of a redundant arm
            (nv > task dimension); ignored otherwise.
        rule: the tuning rule.

    Raises:
        ConfigError: bad inputs; the task Jacobian is singular on the line (the
            task-space inertia is undefined there); or the budget is still exceeded after
            ``rule.max_steps`` steps (the budget is too tight, or the null damping alone
            exceeds it).
    """
    q0, goal = _check_inputs(robot, q0_dofs, goal_q_dofs, rate, null_damping)
    dt = 1.0 / rate
    line = _line(robot, task, q0, goal, rule.samples)
    lam, diagonals = _line_inertia(robot, task, line)
    lo, hi = diagonals.min(axis=0), diagonals.max(axis=0)
    inertia = np.sqrt(lo * hi)
    coupling = _strongest_coupling(lam, task.components)
    redundant = robot.nv > task.dim
    d = null_damping if redundant else 0.0

    omega = np.full(task.dim, rule.omega)
    kd = round_significant(pd_gains(inertia, omega, rule.zeta)[1], rule.digits)
    start = worst = _fastest_mode(line, kd, d, dt)
    steps = 0
    while worst.hl > rule.budget:
        if steps == rule.max_steps:
            spread = hi / lo
            k = int(np.argmax(spread))
            if spread[k] > SINGULAR_SPREAD:
                why = (
                    f"the task-space inertia of {task.components[k]} ranges over "
                    f"{lo[k]:.3g} .. {hi[k]:.3g} along the path, which passes near a "
                    "singular configuration; choose a start and goal away from it"
                )
            elif coupling is not None and coupling[2] > STRONG_COUPLING:
                why = (
                    f"the task-space inertia at frame '{robot.frame_name}' couples "
                    f"{coupling[0]} and {coupling[1]} (correlation {coupling[2]:.2f}), which "
                    f"gains per base axis cannot follow; control fewer components "
                    f"({option('components')}, e.g. x,y,z), choose a frame nearer the wrist "
                    f"centre, or raise the controller rate"
                )
            else:
                why = "raise the controller rate or lower the null-space damping"
            raise ConfigError(
                f"{robot.name}: automatic gains stay beyond the stability budget (h*l_max "
                f"{worst.hl:.3g} > {rule.budget:g} after {steps} reductions): {why}; or give "
                f"{option('kp')} and {option('kd')}"
            )
        omega[int(np.argmax(worst.share))] *= rule.step
        kd = round_significant(pd_gains(inertia, omega, rule.zeta)[1], rule.digits)
        worst = _fastest_mode(line, kd, d, dt)
        steps += 1
    kp_raw, kd_raw = pd_gains(inertia, omega, rule.zeta)
    return GainTuning(
        robot=robot.name,
        components=tuple(task.components),
        rule=rule,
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
        null=_null_space(line, d, dt) if redundant else None,
        coupling=coupling,
    )


def _strongest_coupling(
    lam: np.ndarray | None, components: Sequence[str]
) -> tuple[str, str, float] | None:
    """The pair of components with the largest |Lambda_ij| / sqrt(Lambda_ii Lambda_jj)
    over the sampled configurations ``lam`` (S, dim, dim)."""
    if lam is None or lam.shape[-1] < 2:
        return None
    d = np.sqrt(np.abs(np.diagonal(lam, axis1=1, axis2=2)))
    corr = np.abs(lam) / (d[:, :, None] * d[:, None, :])
    n = lam.shape[-1]
    corr[:, np.arange(n), np.arange(n)] = 0.0
    worst = corr.max(axis=0)
    i, j = np.unravel_index(int(np.argmax(worst)), worst.shape)
    a, b = sorted((int(i), int(j)))
    return components[a], components[b], float(worst[i, j])


def null_damping_limit(
    robot: RobotModel,
    task: TaskSpace,
    q0_dofs: Sequence[float],
    goal_q_dofs: Sequence[float],
    rate: float,
    rule: GainRule = DEFAULT_RULE,
) -> float:
    """Largest null-space damping d [N m s/rad] whose mode alone uses half the stability
    budget: h d max eig(M^-1 N) = budget / 2 over the joint line (inf if the arm is not
    redundant). A light arm cannot take the 1 N m s/rad that suits an industrial one."""
    if robot.nv <= task.dim:
        return math.inf
    q0, goal = _check_inputs(robot, q0_dofs, goal_q_dofs, rate, 0.0)
    line = _line(robot, task, q0, goal, rule.samples)
    rates = np.linalg.eigvals(np.linalg.solve(line.M, line.N)).real.max(axis=1)
    top = float(rates.max())
    return math.inf if not top > 0 else 0.5 * rule.budget * rate / top


def check_gains(
    tuning: GainTuning, kp: Sequence[float], kd: Sequence[float]
) -> list[GainCheck]:
    """Given gains (e.g. a task file's) against ``tuning``: Kp then Kd per component."""
    digits = tuning.rule.digits
    rows = []
    for i, comp in enumerate(tuning.components):
        for name, raw, rounded, given in (
            ("kp", tuning.kp_raw, tuning.kp, kp),
            ("kd", tuning.kd_raw, tuning.kd, kd),
        ):
            value = float(raw[i])
            rows.append(
                GainCheck(comp, name, value, float(rounded[i]), float(given[i]),
                          rounding_tolerance(value, digits), digits)
            )
    return rows


def numbers_text(values: np.ndarray, fmt: str = ".3g") -> str:
    return " ".join(f"{x:{fmt}}" for x in values)


