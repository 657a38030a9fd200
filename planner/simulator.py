"""Closed-loop simulation: the controller at a fixed rate driving Pinocchio's forward
dynamics.

The controller runs every ``1 / rate`` seconds and its torque is held (zero-order hold)
until the next tick. Between ticks the plant ``q_ddot = ABA(q, q_dot, tau)`` is
integrated with ``substeps`` steps of semi-implicit (symplectic) Euler::

    q_dot <- q_dot + h ABA(q, q_dot, tau)
    q     <- q (+) h q_dot          (pinocchio.integrate, exact on continuous joints)

with h = 1 / (rate * substeps). The method is first order in h; a test checks that.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .controller import JtPDController
from .exceptions import ConfigError
from .reference import PoseReference

DIVERGENCE_FACTOR = 100.0


@dataclass(frozen=True)
class SimulationSettings:
    """How the closed loop is simulated.

    Attributes:
        rate: controller rate in [Hz].
        substeps: integrator steps per controller period.
        settle: time simulated after T_f with the goal held, in [s].
    """

    rate: float = 1000.0
    substeps: int = 1
    settle: float = 1.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate) and self.rate > 0):
            raise ConfigError(f"controller rate {self.rate!r} Hz must be positive")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ConfigError(f"substeps {self.substeps!r} must be a positive integer")
        if not (np.isfinite(self.settle) and self.settle >= 0):
            raise ConfigError(f"settle time {self.settle!r} s must be >= 0")

    @property
    def dt(self) -> float:
        """Controller period in [s]."""
        return 1.0 / self.rate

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

    @property
    def n_samples(self) -> int:
        """Number of samples that were simulated (fewer than len(t) after divergence)."""
        return len(self.t)


def simulate(
    controller: JtPDController,
    reference: PoseReference,
    q0: np.ndarray,
    settings: SimulationSettings,
    *,
    record: bool = False,
) -> Rollout:
    """Run the closed loop from rest at ``q0`` over [0, T_f + settle].

    Args:
        controller: the J^T-PD controller (it holds the robot).
        reference: the target pose trajectory.
        q0: start configuration (Pinocchio, size nq).
        settings: rate, substeps and settle time.
        record: also store the measured and reference task coordinates.

    Returns:
        The sampled :class:`Rollout`. A run that diverges stops there and is flagged.
    """
    robot = controller.robot
    model, data = robot.model, robot.data
    task = reference.task
    n = settings.n_ticks(reference.duration) + 1
    dt = settings.dt
    h = dt / settings.substeps
    substeps = settings.substeps
    p_d, R_d, z_d = reference.sample(dt, n)
    nv = robot.nv
    qs = np.empty((n, model.nq))
    vs = np.empty((n, nv))
    taus = np.empty((n, nv))
    zs = np.empty((n, task.dim)) if record else None
    v_blowup = DIVERGENCE_FACTOR * robot.limits.velocity
    q = np.array(q0, dtype=float)
    v = np.zeros(nv)
    compute_torque = controller.compute_torque
    aba, integrate = pin.aba, pin.integrate
    diverged = False
    last = n
    for k in range(n):
        tau = compute_torque(q, v, p_d[k], R_d[k])
        qs[k] = q
        vs[k] = v
        taus[k] = tau
        if record:
            zs[k] = task.coordinates(robot.base_placement.actInv(data.oMf[robot.frame_id]))[
                task.indices
            ]
        if not (np.all(np.isfinite(tau)) and np.all(np.abs(v) < v_blowup)):
            diverged = True
            last = k + 1
            break
        if k == n - 1:
            break
        for _ in range(substeps):
            v = v + h * aba(model, data, q, v, tau)
            q = integrate(model, q, h * v)
    qs, vs, taus = qs[:last], vs[:last], taus[:last]
    dofs = robot.dofs_from_q(qs)
    if robot.continuous.any():
        dofs[:, robot.continuous] = np.unwrap(dofs[:, robot.continuous], axis=0)
    goal = pin.SE3(R_d[-1], p_d[-1])
    if diverged or not np.all(np.isfinite(qs[-1])):
        e_pos = e_rot = float("inf")
        diverged = True
    else:
        e_pos, e_rot = task.split_error(robot.frame_pose(qs[-1]), goal)
    return Rollout(
        t=np.arange(last) * dt,
        q=dofs,
        v=vs,
        tau=taus,
        duration=reference.duration,
        diverged=diverged,
        final_position_error=e_pos,
        final_orientation_error=e_rot,
        z=zs[:last] if record else None,
        z_d=z_d[:last] if record else None,
    )
