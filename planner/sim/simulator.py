"""Closed-loop simulation: the controller at a fixed rate driving Pinocchio's forward
dynamics.

The controller runs every ``1 / rate`` seconds and its torque is held (zero-order hold)
until the next tick. Between ticks the plant ``q_ddot = ABA(q, q_dot, tau)`` is
integrated with ``substeps`` steps of h = 1 / (rate * substeps) by one of
:data:`INTEGRATORS` (``settings.integrator``):

- ``heun`` (default): Heun's two-stage (trapezoidal) Runge-Kutta method, second order,
  ABA evaluated at both stages with tau held::

    a1 = ABA(q, v)                          v1 = v + h a1,    q1 = q (+) h v
    a2 = ABA(q1, v1)
    q <- q (+) h/2 (v + v1),                v <- v + h/2 (a1 + a2)

  Within a controller period the torque is constant, so the plant is smooth there and
  the method keeps its order; at 1 kHz its peaks are within about 1e-5 of the converged
  ones, a hundred times below the step-halving criterion of docs/modelling.md
  ("Integration"), at half the ABA calls of RK4 (planning time: the reason it is the
  default).
- ``rk4``: the classical fourth-order Runge-Kutta method, four stages::

    a1 = ABA(q, v)                          v1 = v + h/2 a1,  q1 = q (+) h/2 v
    a2 = ABA(q1, v1)                        v2 = v + h/2 a2,  q2 = q (+) h/2 v1
    a3 = ABA(q2, v2)                        v3 = v + h a3,    q3 = q (+) h v2
    a4 = ABA(q3, v3)
    q <- q (+) h/6 (v + 2 v1 + 2 v2 + v3),  v <- v + h/6 (a1 + 2 a2 + 2 a3 + a4)

  fourth order in h: converged to about 1e-11 at 1 kHz, for reference computations.
- ``euler``: semi-implicit (symplectic) Euler, the scheme of earlier versions, first
  order in h, kept to reproduce old results::

    q_dot <- q_dot + h ABA(q, q_dot, tau)
    q     <- q (+) h q_dot

``(+)`` is ``pinocchio.integrate`` (exact on continuous joints); when nq = nv (no
continuous joint) it is the plain sum q + dq, which is what ``pinocchio.integrate``
computes for such joints.

A run ends at the first tick of divergence (a non-finite torque, or a speed beyond
``DIVERGENCE_FACTOR`` times its limit) or, with the optional :class:`EarlyStop`, of a
certain limit violation; every backend ends it at that same tick.

:func:`simulate_batch` runs several motions of the same robot, :func:`simulate` one (a
batch of one), on a backend (:mod:`planner.sim.backends`) chosen per call: ``python``, the
lockstep loop over the batch with Pinocchio's Python bindings, or ``compiled``, the same
steps in C++ (:mod:`planner.sim.kernel`), agreeing with it to rounding (about 1e-14
relative) with the same end ticks. A run's numbers depend only on its own reference,
never on which other runs share its batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from planner.control.controller import JtPDController
from planner.core.exceptions import ConfigError
from planner.model.robot import RobotModel
from planner.reference.pose import PoseReference

if TYPE_CHECKING:
    from planner.sim.backends import Backend

DIVERGENCE_FACTOR = 100.0
# Plant integration schemes and their order of accuracy in h.
INTEGRATOR_ORDER = {"rk4": 4, "euler": 1, "heun": 2}
INTEGRATORS = tuple(INTEGRATOR_ORDER)  # this order is the kernel's integrator index
DEFAULT_INTEGRATOR = "heun"


@dataclass(frozen=True)
class SimulationSettings:
    """How the closed loop is simulated.

    Attributes:
        rate: controller rate in [Hz].
        substeps: integrator steps per controller period.
        settle: time simulated after T_f with the goal held, in [s].
        integrator: plant integration scheme, one of :data:`INTEGRATORS`.
    """

    rate: float = 1000.0
    substeps: int = 1
    settle: float = 1.0
    integrator: str = DEFAULT_INTEGRATOR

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
    The test is the same arithmetic as :func:`planner.evaluation.constraints.evaluate`
    (``peak / limit - 1 > 0``, ``(q - upper) / span > 0``), so a stopped run is always
    judged infeasible there.

    Attributes:
        q_index: Pinocchio configuration index of each position-limited DOF.
        lower: lower position limits of those DOF in [rad] or [m].
        upper: upper position limits of those DOF in [rad] or [m].
        velocity: velocity limit per DOF in [rad/s] or [m/s].
        effort: effort limit per DOF in [N·m] or [N].
    """

    q_index: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    @classmethod
    def from_robot(cls, robot: RobotModel) -> EarlyStop:
        """Stop rule for the limits of ``robot``."""
        lim = robot.limits
        has = lim.has_position_limit
        dof_joints = [j for j in range(1, robot.model.njoints) if robot.model.joints[j].nv == 1]
        iq = np.array([robot.model.idx_qs[j] for j in dof_joints], dtype=int)[has]
        return cls(iq, lim.lower[has], lim.upper[has], lim.velocity, lim.effort)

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


def assemble(
    robot: RobotModel,
    reference: PoseReference,
    settings: SimulationSettings,
    qs: np.ndarray,
    vs: np.ndarray,
    taus: np.ndarray,
    diverged: bool,
    stopped: bool,
    goal: pin.SE3,
    z_d: np.ndarray | None,
    errors: tuple[np.ndarray, np.ndarray] | None = None,
    z: np.ndarray | None = None,
) -> Rollout:
    """The :class:`Rollout` of one run from its samples (what every backend returns).

    Args:
        robot: the robot model.
        reference: the run's reference.
        settings: its simulation settings.
        qs: Pinocchio configurations at the simulated ticks, (N, nq).
        vs: joint velocities, (N, nv).
        taus: torques, (N, nv).
        diverged: the run diverged at its last tick.
        stopped: the run was stopped early (:class:`EarlyStop`).
        goal: the last reference pose (the arrival target).
        z_d: the reference task coordinates at every tick when recording, else None.
        errors: the task error norms (position [m], orientation [rad]) per simulated
            tick, (N,) each, or None.
        z: the measured task coordinates per simulated tick when recording, (N, m), if
            the backend has them; else they are computed here from ``qs``.
    """
    last = len(qs)
    dofs = robot.dofs_from_q(qs)
    if robot.continuous.any():
        dofs[:, robot.continuous] = np.unwrap(dofs[:, robot.continuous], axis=0)
    if diverged or not np.all(np.isfinite(qs[-1])):
        e_pos = e_rot = float("inf")
        diverged = True
    else:
        e_pos, e_rot = reference.task.split_error(robot.frame_pose(qs[-1]), goal)
    record = z_d is not None
    return Rollout(
        t=np.arange(last) * settings.dt,
        q=dofs,
        v=vs,
        tau=taus,
        duration=reference.duration,
        diverged=diverged,
        final_position_error=e_pos,
        final_orientation_error=e_rot,
        z=measured_coordinates(robot, reference.task, qs, z) if record else None,
        z_d=z_d[:last] if record else None,
        extra={"early_stop": True} if stopped else {},
        e_pos=None if errors is None else errors[0][:last],
        e_rot=None if errors is None else errors[1][:last],
        motion_end=motion_ticks(reference.duration, settings.rate),
    )


def measured_coordinates(robot: RobotModel, task, qs: np.ndarray, z: np.ndarray | None):
    """The measured task coordinates a backend stored (NaN where q is not finite), or
    :func:`task_coordinates` of ``qs`` when it stored none."""
    if z is None:
        return task_coordinates(robot, task, qs)
    z = np.array(z, dtype=float)
    z[~np.isfinite(qs).all(axis=1)] = np.nan
    return z


def task_coordinates(robot: RobotModel, task, qs: np.ndarray) -> np.ndarray:
    """Measured controlled coordinates at every sampled configuration, (N, m).

    Args:
        robot: the robot model.
        task: the task space.
        qs: Pinocchio configurations, (N, nq).
    """
    z = np.empty((len(qs), task.dim))
    idx = task.indices
    for k, q in enumerate(qs):
        if np.all(np.isfinite(q)):
            z[k] = task.coordinates(robot.frame_pose(q))[idx]
        else:
            z[k] = np.nan
    return z


def simulate_batch(
    controller: JtPDController,
    references: Sequence[PoseReference],
    q0: np.ndarray,
    settings: SimulationSettings,
    *,
    backend: Backend | str = "auto",
    **options,
) -> list[Rollout]:
    """Run the closed loop from rest at ``q0`` over [0, T_f + settle], once per reference.

    Each run's numbers depend only on its own reference, never on which other runs
    share the batch. A run that diverges stops there and is flagged.

    Args:
        controller: the J^T-PD controller (it holds the robot).
        references: the target pose trajectories.
        q0: common start configuration (Pinocchio, size nq).
        settings: rate, substeps, integrator and settle time.
        backend: ``"auto"``, ``"python"``, ``"compiled"`` or a
            :class:`~planner.sim.backends.Backend` (see :func:`planner.sim.backends.resolve_backend`).
        **options: ``record`` (also store the measured and reference task coordinates)
            and ``stop`` (end a run early once a limit violation is certain, see
            :class:`EarlyStop`; its ``extra["early_stop"]`` is then True), as
            :meth:`planner.sim.backends.Backend.run` takes them.

    Returns:
        One :class:`Rollout` per reference, in order.

    Raises:
        ConfigError: an unknown backend, or ``"compiled"`` where it cannot be used.
    """
    from planner.sim.backends import resolve_backend  # backends builds on this module

    if not references:
        return []
    runner = resolve_backend(backend, controller)
    return runner.run(controller, references, q0, settings, **options)


def simulate(
    controller: JtPDController,
    reference: PoseReference,
    q0: np.ndarray,
    settings: SimulationSettings,
    *,
    backend: Backend | str = "auto",
    **options,
) -> Rollout:
    """One run: :func:`simulate_batch` on a batch of one (same arguments)."""
    return simulate_batch(controller, [reference], q0, settings, backend=backend, **options)[0]
