"""Rollout types shared by the simulation backends, the kernel, the oracle and the
evaluation: the simulation settings, one simulated run, the early-stop limits, and the
constants every backend obeys.

Imports nothing of the project but :mod:`planner.core.exceptions` and the defaults
(:mod:`planner.spec.defaults`), which import nothing else, so every layer above can use it
without a cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from planner.core.exceptions import ConfigError
from planner.spec.defaults import DEFAULTS

if TYPE_CHECKING:
    from planner.model.robot import RobotModel

DIVERGENCE_FACTOR = 100.0
# Plant integration schemes and their order of accuracy in h.
INTEGRATOR_ORDER = {"rk4": 4, "euler": 1, "heun": 2}
INTEGRATORS = tuple(INTEGRATOR_ORDER)  # this order is the kernel's integrator index


@dataclass(frozen=True)
class SimulationSettings:
    """How the closed loop is simulated.

    Attributes:
        rate: controller rate in [Hz].
        substeps: integrator steps per controller period.
        settle: time simulated after T_f with the goal held, in [s].
        integrator: plant integration scheme, one of :data:`INTEGRATORS`.
    """

    rate: float = DEFAULTS["controller.rate"]
    substeps: int = DEFAULTS["simulation.substeps"]
    settle: float = DEFAULTS["simulation.settle"]
    integrator: str = DEFAULTS["simulation.integrator"]

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate) and self.rate > 0):
            raise ConfigError(f"controller rate {self.rate!r} Hz must be positive")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ConfigError(f"substeps {self.substeps!r} must be a positive integer")
        if not (np.isfinite(self.settle) and self.settle >= 0):
            raise ConfigError(f"settle time {self.settle!r} s must be >= 0")
        if self.integrator not in INTEGRATORS:
            raise ConfigError(
                f"integrator {self.integrator!r}: choose one of {', '.join(INTEGRATORS)}"
            )

    @property
    def dt(self) -> float:
        """Controller period in [s]."""
        return 1.0 / self.rate

    @property
    def h(self) -> float:
        """Integration step in [s]."""
        return 1.0 / (self.rate * self.substeps)

    def n_ticks(self, duration: float) -> int:
        """Number of controller periods covering [0, duration + settle]."""
        return int(np.ceil(round((duration + self.settle) * self.rate, 9)))


@dataclass
class Rollout:
    """Samples of one closed-loop run at every controller tick t_k = k dt, k = 0..N.

    Attributes:
        t: times in [s], (N+1,).
        q: joint positions per DOF in [rad] or [m], (N+1, nv) (continuous joints
            unwrapped).
        v: joint velocities in [rad/s] or [m/s], (N+1, nv).
        tau: controller torques in [N·m] or [N], (N+1, nv); tau[k] is held on
            [t_k, t_k+1).
        z: measured controlled coordinates, (N+1, m), or None if not recorded.
        z_d: reference controlled coordinates, (N+1, m), or None if not recorded.
        e_pos: norm of the task error z_d - z over the controlled position components
            at every tick in [m], (N+1,); from tick :attr:`motion_end` on the reference
            holds the goal, so it is the distance to the goal (None if not computed).
        e_rot: the same over the controlled orientation components in [rad] (zeros
            when none is controlled).
        motion_end: first tick at or after T_f (:func:`motion_ticks`).
        duration: motion time T_f in [s].
        diverged: True if the state became non-finite or blew up.
        final_position_error: [m] at the last tick.
        final_orientation_error: [rad] at the last tick.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    duration: float
    diverged: bool = False
    final_position_error: float = float("nan")
    final_orientation_error: float = float("nan")
    z: np.ndarray | None = None
    z_d: np.ndarray | None = None
    extra: dict = field(default_factory=dict)
    e_pos: np.ndarray | None = None
    e_rot: np.ndarray | None = None
    motion_end: int = 0

    @property
    def n_samples(self) -> int:
        """Number of samples that were simulated (fewer than len(t) after divergence)."""
        return len(self.t)


@dataclass(frozen=True)
class EarlyStop:
    """When a run may end before T_f + settle: a joint-limit violation is certain.

    A run with a sample beyond a position, velocity or effort limit is infeasible
    whatever follows, so it is stopped at tick ``max(k_violation, k_motion_end)``: the
    first violating tick, but never before the reference motion has ended, so the
    limit peaks of the motion phase are all observed and the violation handed to the
    GA stays graded. Only the settle phase (and so arrival) of such a run is skipped.
    With ``graded`` false it is stopped at the first violating tick itself: for a
    search that reads only the verdict (the nested search of ``--timing topp``), where
    the size of a violation decides nothing; the verdict is the same.
    The test is the same arithmetic as :func:`planner.evaluation.constraints.evaluate`
    (``peak / limit - 1 > 0``, ``(q - upper) / span > 0``), so a stopped run is always
    judged infeasible there.

    Attributes:
        q_index: Pinocchio configuration index of each position-limited DOF.
        lower: lower position limits of those DOF in [rad] or [m].
        upper: upper position limits of those DOF in [rad] or [m].
        velocity: velocity limit per DOF in [rad/s] or [m/s].
        effort: effort limit per DOF in [N·m] or [N].
        graded: a violating run goes on to the end of the reference motion (True), or
            ends at its first violating tick (False).
    """

    q_index: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    graded: bool = True

    @classmethod
    def from_robot(cls, robot: RobotModel, graded: bool = True) -> EarlyStop:
        """Stop rule for the limits of ``robot``."""
        lim = robot.limits
        has = lim.has_position_limit
        dof_joints = [j for j in range(1, robot.model.njoints) if robot.model.joints[j].nv == 1]
        iq = np.array([robot.model.idx_qs[j] for j in dof_joints], dtype=int)[has]
        return cls(iq, lim.lower[has], lim.upper[has], lim.velocity, lim.effort, graded)

    def earliest_end(self, duration: float, rate: float) -> int:
        """The first tick a violating run of motion time ``duration`` [s] may end at, at
        ``rate`` [Hz]: the end of the motion (:func:`motion_ticks`) when graded, else 0."""
        return motion_ticks(duration, rate) if self.graded else 0

    def violated(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Per sample (leading axes of the arrays): True where a limit is broken."""
        bad = ((np.abs(v) / self.velocity - 1.0) > 0.0).any(axis=-1)
        bad |= ((np.abs(tau) / self.effort - 1.0) > 0.0).any(axis=-1)
        if self.q_index.size:
            qq = q[..., self.q_index]
            span = self.upper - self.lower
            bad |= (((qq - self.upper) / span) > 0.0).any(axis=-1)
            bad |= (((self.lower - qq) / span) > 0.0).any(axis=-1)
        return bad


def motion_ticks(duration: float, rate: float) -> int:
    """First tick at or after the end of the reference motion."""
    return int(np.ceil(round(duration * rate, 9)))


def joint_speed(v: np.ndarray) -> np.ndarray:
    """The largest |q_dot| over the joints at every tick, (N,) from (N, nv) [rad/s or
    m/s]: ``np.abs(v).max(axis=1)`` (the same values), column by column, which is many
    times faster than NumPy's reduction along the short rows."""
    v = np.asarray(v)
    if v.ndim != 2 or v.shape[1] == 0:
        return np.abs(v).max(axis=1)
    out = np.abs(v[:, 0])
    for j in range(1, v.shape[1]):
        np.maximum(out, np.abs(v[:, j]), out=out)
    return out
