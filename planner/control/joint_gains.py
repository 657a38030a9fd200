"""Automatic gains of the joint-space laws (``jpd``, ``ctc``, ``jtc``), mirroring the task-space
rule of :mod:`planner.control.gains` per joint instead of per component.

jpd: with exact gravity compensation the loop near a configuration is
M q_ddot + Kd q_dot + Kp e = 0, so per joint i::

    Kp_i = m_i w_i^2   [N m/rad] or [N/m],   Kd_i = 2 zeta m_i w_i   [N m s/rad] or [N s/m]

with zeta = 0.7, w_i = 40 rad/s to start with and m_i the geometric mean of the smallest
and largest M_ii over 21 configurations of the joint line q0 -> goal_q (the ends of the
IK path; [kg m^2] or [kg]). Stability budget at the controller rate, as for J^T-PD: the
held torque and explicit velocity update make the mode of M^-1 Kd with eigenvalue l
[1/s] decay by 1 - h l per tick; while the largest h l along the line exceeds 0.8 the
w of the joint with the largest share Kd_i v_i^2 / (v^T M v) of that mode (v its
eigenvector) is multiplied by 0.95. Kp and Kd are rounded to two significant digits.

jtc: Kp and Kd by the jpd rule (the same inertia, the same budget: the integral and the
missing gravity model do not change the damped modes), and the integral gain

    Ki_i = Kp_i w_i / INTEGRAL_SLOWDOWN   [N m/(rad s)] or [N/(m s)]

so that the integral's corner frequency Ki/Kp = w/5 [1/s] lies five times below the PD's
natural frequency: per joint the loop m s^3 + Kd s^2 + Kp s + Ki has a slow real root
near -Ki/Kp and the PD pair barely moved (Routh: stable while Ki < 2 zeta m w^3, here
Ki = m w^3 / 5, a margin of 2 zeta 5 = 7). With given Kp the same rule takes
w_i = sqrt(Kp_i / m_i) (:func:`integral_gain`). Rounded to two significant digits.

ctc: with an exact model the joint error obeys e_ddot + Kd e_dot + Kp e = 0 whatever the
inertia, so the rule is the osc one (:mod:`planner.control.osc_gains`): Kp = w^2
[1/s^2], Kd = 2 zeta w [1/s], the damped error decaying by 1 - h Kd per tick, with
h Kd = budget / 2: w = budget / (4 zeta h), 286 rad/s at 1 kHz.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.control.gains import (
    DEFAULT_RULE,
    GainRule,
    mass_matrix,
    numbers_text,
    round_significant,
)
from planner.core.exceptions import ConfigError, option
from planner.model.robot import RobotModel

INTEGRAL_SLOWDOWN = 5.0  # jtc: the PD's natural frequency over the integral's corner [-]


@dataclass(frozen=True)
class JointTuning:
    """Gains of a joint-space law, per joint.

    Attributes:
        law: ``"jpd"``, ``"ctc"`` or ``"jtc"``.
        joints: joint name per DOF.
        omega: natural frequency per joint in [rad/s].
        zeta: damping ratio [-].
        kp, kd: the gains (jpd, jtc: [N m/rad], [N m s/rad]; ctc: [1/s^2], [1/s]).
        inertia: m_i per joint (jpd, jtc; [kg m^2] or [kg]), None for ctc.
        hl_max: the largest decay per tick h l of the damped modes with these gains [-].
        steps: omega reduction steps taken (jpd).
        dt: controller period h in [s].
        source: "auto" (the budget rule) or "given" (omega given).
        ki: the integral gain of jtc [N m/(rad s)] (None for the others).
    """

    law: str
    joints: tuple[str, ...]
    omega: np.ndarray
    zeta: float
    kp: np.ndarray
    kd: np.ndarray
    inertia: np.ndarray | None
    hl_max: float
    steps: int
    dt: float
    source: str
    ki: np.ndarray | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON summary (``ki`` for jtc only)."""
        out = {
            "law": self.law,
            "joints": list(self.joints),
            "omega": self.omega.tolist(),
            "zeta": self.zeta,
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "inertia": None if self.inertia is None else self.inertia.tolist(),
            "hl_max": self.hl_max,
            "steps": self.steps,
            "rate": 1.0 / self.dt,
            "source": self.source,
        }
        if self.ki is not None:
            out["ki"] = self.ki.tolist()
            out["integral_slowdown"] = INTEGRAL_SLOWDOWN
        return out

    def describe(self) -> list[str]:
        """Summary line."""
        return [f"{self.law} omega [rad/s]: {numbers_text(self.omega, '.1f')}, zeta "
                f"{self.zeta:g}, h*l_max {self.hl_max:.3f}"]

    def weakness(self, frame: str) -> str | None:  # the task-space rule's hook; none here
        return None


def integral_gain(kp: np.ndarray, inertia: np.ndarray, omega: np.ndarray | None = None,
                  digits: int = DEFAULT_RULE.digits) -> np.ndarray:
    """The jtc integral gain Ki = Kp w / :data:`INTEGRAL_SLOWDOWN` per joint
    [N m/(rad s)], with w the natural frequency [rad/s] (default sqrt(Kp / m), m the
    joint inertia [kg m^2]), rounded to ``digits`` significant digits."""
    w = np.sqrt(kp / inertia) if omega is None else omega
    return round_significant(kp * w / INTEGRAL_SLOWDOWN, digits)


def line_inertia(robot: RobotModel, q0_dofs, goal_dofs,
                 samples: int = DEFAULT_RULE.samples) -> np.ndarray:
    """m_i per joint: the geometric mean of the smallest and largest M_ii over ``samples``
    configurations of the joint line q0 -> goal [kg m^2 or kg]."""
    M = _line_masses(robot, np.asarray(q0_dofs, dtype=float).reshape(-1),
                     np.asarray(goal_dofs, dtype=float).reshape(-1), samples)
    diag = np.diagonal(M, axis1=1, axis2=2)
    return np.sqrt(diag.min(axis=0) * diag.max(axis=0))


def _line_masses(robot: RobotModel, q0: np.ndarray, goal: np.ndarray, n: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)
    return np.array([mass_matrix(robot, robot.q_from_dofs((1 - x) * q0 + x * goal)) for x in s])


def _fastest(M: np.ndarray, kd: np.ndarray, dt: float) -> tuple[float, np.ndarray]:
    """(largest h l over the samples, each joint's share of it), l the eigenvalues of
    M^-1 diag(Kd)."""
    values, vectors = np.linalg.eig(np.linalg.solve(M, np.diag(kd)[None]))
    top = np.argmax(values.real, axis=1)
    hl = dt * values.real[np.arange(len(top)), top]
    k = int(np.argmax(hl))
    v = vectors[k][:, top[k]].real
    return float(hl[k]), dt * kd * v**2 / float(v @ M[k] @ v)


def joint_gains(
    law: str,
    robot: RobotModel,
    q0_dofs: Sequence[float],
    goal_dofs: Sequence[float],
    rate: float,
    omega: Sequence[float] | None = None,
    zeta: float = DEFAULT_RULE.zeta,
    rule: GainRule = DEFAULT_RULE,
) -> JointTuning:
    """The gains of ``law`` (module docstring): ``omega`` per joint, or the budget rule.

    Raises:
        ConfigError: a rate, omega or zeta that is not positive; jpd (jtc) gains that stay
            beyond the budget after ``rule.max_steps`` reductions; given ctc gains whose
            h Kd reaches 2.
    """
    if not (math.isfinite(rate) and rate > 0):
        raise ConfigError(f"controller rate {rate!r} Hz must be positive")
    if not (math.isfinite(zeta) and zeta > 0):
        raise ConfigError(f"zeta = {zeta!r} must be a positive number")
    dt, nv, names = 1.0 / rate, robot.nv, tuple(robot.dof_names)
    given = omega is not None
    if given:
        w = np.broadcast_to(np.asarray(omega, dtype=float).reshape(-1), (nv,)).copy() \
            if np.size(omega) in (1, nv) else None
        if w is None or not (np.all(np.isfinite(w)) and np.all(w > 0)):
            raise ConfigError(f"{option('omega')} needs 1 or {nv} positive values [rad/s], "
                              f"got {np.asarray(omega).tolist()}")
    if law == "ctc":
        if not given:
            w = np.full(nv, rule.budget / (4.0 * zeta * dt))
            kp = round_significant(w**2, rule.digits)
            kd = round_significant(2.0 * zeta * w, rule.digits)
        else:
            kp, kd = w**2, 2.0 * zeta * w
            if dt * kd.max() >= 2.0:
                raise ConfigError(
                    f"ctc gains: h*Kd = {dt * kd.max():.3g} >= 2 diverges at {rate:g} Hz; "
                    f"lower {option('omega')} below {1.0 / (zeta * dt):.3g} rad/s or raise "
                    "the rate")
        return JointTuning(law, names, w, float(zeta), kp, kd, None, float(dt * kd.max()), 0,
                           dt, "given" if given else "auto")
    q0 = np.asarray(q0_dofs, dtype=float).reshape(-1)
    goal = np.asarray(goal_dofs, dtype=float).reshape(-1)
    M = _line_masses(robot, q0, goal, rule.samples)
    diag = np.diagonal(M, axis1=1, axis2=2)
    m = np.sqrt(diag.min(axis=0) * diag.max(axis=0))
    if not np.all(m > 0):
        raise ConfigError(f"{law} automatic gains need a positive inertia M_ii on every joint")
    if not given:
        w = np.full(nv, rule.omega)
    steps = 0
    while True:
        kp = round_significant(m * w**2, rule.digits)
        kd = round_significant(2.0 * zeta * m * w, rule.digits)
        hl, share = _fastest(M, kd, dt)
        if given or hl <= rule.budget:
            break
        if steps >= rule.max_steps:
            raise ConfigError(
                f"{law} automatic gains stay beyond the stability budget (h*l_max {hl:.2f}) at "
                f"{rate:g} Hz; raise {option('rate')} or give {option('kp')}/{option('kd')}")
        w[int(np.argmax(share))] *= rule.step
        steps += 1
    ki = integral_gain(kp, m, w, rule.digits) if law == "jtc" else None
    return JointTuning(law, names, w, float(zeta), kp, kd, m, hl, steps, dt,
                       "given" if given else "auto", ki)


def jtc_integral(robot: RobotModel, kp: np.ndarray, tuning: JointTuning | None, q0_dofs,
                 goal_dofs, ki=None, i_clamp=None, ff_velocity=None):
    """(Ki, i_clamp, ff_velocity_scale) of jtc: the given values, else Ki by
    :func:`integral_gain` (the tuning's omega, or sqrt(Kp / m) with given Kp), the clamp
    at the joint's effort limit [N m] and no feed-forward (ros2_control's default)."""
    if ki is None:
        if tuning is not None:
            ki = tuning.ki
        else:
            kp = np.broadcast_to(np.asarray(kp, dtype=float).reshape(-1), (robot.nv,))
            ki = integral_gain(kp, line_inertia(robot, q0_dofs, goal_dofs))
    return (ki, robot.limits.effort.copy() if i_clamp is None else i_clamp,
            0.0 if ff_velocity is None else ff_velocity)
