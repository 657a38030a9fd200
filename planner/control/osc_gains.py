"""Automatic gains of the operational-space law (``osc``): omega per component from the
stability budget at the controller rate, Kp = omega^2 [1/s^2], Kd = 2 zeta omega [1/s]."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.control.gains import DEFAULT_RULE, GainRule, numbers_text, round_significant
from planner.core.exceptions import ConfigError, option
from planner.model.task_space import TaskSpace


@dataclass(frozen=True)
class OscTuning:
    """Gains of the osc law (:class:`planner.control.osc.OscController`).

    With an exact model the task error obeys e_ddot + Kd e_dot + Kp e = 0 per component,
    so the gains are a natural frequency and a damping ratio, whatever the arm::

        Kp_i = omega_i^2 [1/s^2],   Kd_i = 2 zeta omega_i [1/s]

    Stability budget: the held torque and explicit velocity update make the damped error
    decay by 1 - h Kd_i per tick, so the automatic omega gives h Kd_i = budget / 2 (the
    other half is the null-space damping's, :func:`null_damping_limit`): omega = budget
    / (4 zeta h), 286 rad/s at 1 kHz with the default rule; Kp and Kd are rounded to
    ``rule.digits`` significant digits.

    Attributes:
        components: controlled components.
        omega: natural frequency per component in [rad/s].
        zeta: damping ratio [-].
        kp: [1/s^2] per component.
        kd: [1/s] per component.
        dt: controller period h in [s].
        source: "auto" (the budget rule) or "given" (omega given).
    """

    components: tuple[str, ...]
    omega: np.ndarray
    zeta: float
    kp: np.ndarray
    kd: np.ndarray
    dt: float
    source: str

    @property
    def hl_max(self) -> float:
        """Largest h Kd_i [-] (the decay per tick of the fastest damped error mode)."""
        return float(self.dt * np.max(self.kd))

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON summary."""
        return {
            "law": "osc",
            "components": list(self.components),
            "omega": self.omega.tolist(),
            "zeta": self.zeta,
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "hl_max": self.hl_max,
            "rate": 1.0 / self.dt,
            "source": self.source,
        }

    def describe(self) -> list[str]:
        """Summary line."""
        return [f"osc omega [rad/s]: {numbers_text(self.omega, '.1f')}, zeta {self.zeta:g}, "
                f"h*Kd {self.hl_max:.3f}"]


ZETA_MAX = 100.0
"""Damping ratio at most: beyond it the automatic omega, budget / (4 zeta h), gives a
stiffness Kp = omega^2 of nothing (``--zeta 1e300``: Kp = 0)."""


def osc_gains(
    task: TaskSpace,
    rate: float,
    omega: Sequence[float] | None = None,
    zeta: float = DEFAULT_RULE.zeta,
    rule: GainRule = DEFAULT_RULE,
) -> OscTuning:
    """The osc gains of :class:`OscTuning`: ``omega`` per component, or the budget rule.

    Raises:
        ConfigError: a rate, omega or zeta that is not positive, or given gains whose
            h Kd reaches 2 (the damped mode diverges).
    """
    if not (math.isfinite(rate) and rate > 0):
        raise ConfigError(f"controller rate {rate!r} Hz must be positive")
    if not (math.isfinite(zeta) and zeta > 0):
        raise ConfigError(f"zeta = {zeta!r} must be a positive number")
    if zeta > ZETA_MAX:
        raise ConfigError(
            f"{option('zeta')} = {zeta:g} is beyond {ZETA_MAX:g}: so much damping leaves no "
            "stiffness (Kp = omega^2 vanishes); give a damping ratio near 1 (critical "
            "damping)"
        )
    dt = 1.0 / rate
    if omega is None:
        w = np.full(task.dim, rule.budget / (4.0 * zeta * dt))
        kp = round_significant(w**2, rule.digits)
        kd = round_significant(2.0 * zeta * w, rule.digits)
        return OscTuning(tuple(task.components), w, float(zeta), kp, kd, dt, "auto")
    w = np.asarray(omega, dtype=float).reshape(-1)
    if not (np.all(np.isfinite(w)) and np.all(w > 0)):
        raise ConfigError(f"omega = {w.tolist()} must be positive numbers [rad/s]")
    kp, kd = w**2, 2.0 * zeta * w
    if dt * kd.max() >= 2.0:
        raise ConfigError(
            f"osc gains: h*Kd = {dt * kd.max():.3g} >= 2 diverges at {rate:g} Hz; lower "
            f"{option('omega')} below {1.0 / (zeta * dt):.3g} rad/s or raise the rate"
        )
    return OscTuning(tuple(task.components), w, float(zeta), kp, kd, dt, "given")
