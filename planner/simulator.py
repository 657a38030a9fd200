"""Closed-loop simulation: the controller at a fixed rate driving Pinocchio's forward
dynamics.

The controller runs every ``1 / rate`` seconds and its torque is held (zero-order hold)
until the next tick. Between ticks the plant ``q_ddot = ABA(q, q_dot, tau)`` is
integrated with ``substeps`` steps of semi-implicit (symplectic) Euler::

    q_dot <- q_dot + h ABA(q, q_dot, tau)
    q     <- q (+) h q_dot          (pinocchio.integrate, exact on continuous joints)

with h = 1 / (rate * substeps). The method is first order in h; a test checks that.
When nq = nv (no continuous joint) the position update is the plain sum q + h q_dot,
which is what ``pinocchio.integrate`` computes for such joints.

Divergence (a non-finite torque, or a speed beyond ``DIVERGENCE_FACTOR`` times its
limit) and the optional early stop (:class:`EarlyStop`) are checked every
``CHECK_EVERY`` ticks on the stored samples; the run is then cut at the exact tick
where it would have ended had it been checked at every tick.

:func:`simulate` runs one motion; :func:`simulate_batch` runs several motions of the
same robot in lockstep, with Pinocchio's ``abaInParallel`` for the dynamics, and gives
each the same samples as :func:`simulate` up to rounding (about 1e-12 relative).

Both hand their runs to the compiled kernel (:mod:`planner._kernel`) when it is built and
chosen: the same steps as one row of :func:`simulate_batch` in C++, agreeing with the
Python path to rounding (about 1e-14 relative), the same end ticks.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from . import _kernel
from .controller import JtPDController
from .exceptions import ConfigError
from .reference import PoseReference
from .robot import RobotModel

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


CHECK_EVERY = 64


@dataclass(frozen=True)
class EarlyStop:
    """When a run may end before T_f + settle: a joint-limit violation is certain.

    A run with a sample beyond a position, velocity or effort limit is infeasible
    whatever follows, so it is stopped at tick ``max(k_violation, k_motion_end)``: the
    first violating tick, but never before the reference motion has ended, so the
    limit peaks of the motion phase are all observed and the violation handed to the
    GA stays graded. Only the settle phase (and so arrival) of such a run is skipped.
    The test is the same arithmetic as :func:`planner.constraints.evaluate`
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


def _first(mask: np.ndarray, offset: int) -> np.ndarray:
    """Index (plus ``offset``) of the first True along axis 0 per column, -1 if none."""
    hit = mask.any(axis=0)
    return np.where(hit, mask.argmax(axis=0) + offset, -1)


class _Watch:
    """Divergence and early-stop bookkeeping of a batch of runs, checked block-wise.

    The outcome depends only on the first diverged tick, the first violating tick and
    the last tick of each run, never on where the blocks fall.
    """

    def __init__(self, last: np.ndarray, motion_end: np.ndarray, v_blowup, stop):
        self.last = last
        self.motion_end = motion_end
        self.v_blowup = v_blowup
        self.stop = stop
        self.k_div = np.full(last.shape, -1)
        self.k_viol = np.full(last.shape, -1)

    def check(self, rows, k0, q, v, tau):
        """Look at samples k0.. of ``rows`` and return (end tick, diverged, stopped) per
        row, end = -1 where the run goes on."""
        bad = ~np.isfinite(tau).all(axis=-1) | ~(np.abs(v) < self.v_blowup).all(axis=-1)
        first = _first(bad, k0)
        new = (self.k_div[rows] < 0) & (first >= 0)
        self.k_div[rows[new]] = first[new]
        end = self.last[rows].copy()
        k_div = self.k_div[rows]
        stopped = np.zeros(rows.shape, dtype=bool)
        if self.stop is not None:
            first = _first(self.stop.violated(q, v, tau), k0)
            new = (self.k_viol[rows] < 0) & (first >= 0)
            self.k_viol[rows[new]] = first[new]
            k_viol = self.k_viol[rows]
            s = np.maximum(k_viol, self.motion_end[rows])
            stopped = (k_viol >= 0) & (s < end)
            end = np.where(stopped, s, end)
        diverged = (k_div >= 0) & (k_div <= end)
        end = np.where(diverged, k_div, end)
        stopped &= ~diverged
        return end, diverged, stopped


def _motion_ticks(duration: float, rate: float) -> int:
    """First tick at or after the end of the reference motion."""
    return int(np.ceil(round(duration * rate, 9)))


def _finish(
    robot: RobotModel,
    task,
    reference: PoseReference,
    settings: SimulationSettings,
    qs: np.ndarray,
    vs: np.ndarray,
    taus: np.ndarray,
    diverged: bool,
    stopped: bool,
    record: bool,
    goal: pin.SE3,
    z_d: np.ndarray | None,
) -> Rollout:
    last = len(qs)
    dofs = robot.dofs_from_q(qs)
    if robot.continuous.any():
        dofs[:, robot.continuous] = np.unwrap(dofs[:, robot.continuous], axis=0)
    if diverged or not np.all(np.isfinite(qs[-1])):
        e_pos = e_rot = float("inf")
        diverged = True
    else:
        e_pos, e_rot = task.split_error(robot.frame_pose(qs[-1]), goal)
    extra = {"early_stop": True} if stopped else {}
    return Rollout(
        t=np.arange(last) * settings.dt,
        q=dofs,
        v=vs,
        tau=taus,
        duration=reference.duration,
        diverged=diverged,
        final_position_error=e_pos,
        final_orientation_error=e_rot,
        z=task_coordinates(robot, task, qs) if record else None,
        z_d=z_d[:last] if record else None,
        extra=extra,
    )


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


def _run_compiled(kernel, reference: PoseReference, q0, settings: SimulationSettings):
    """Reference samples and one compiled run (planner._kernel): the steps of one row of
    :func:`simulate_batch` with the same stop rules. Touches no shared Pinocchio data,
    so runs may go on in several threads (the kernel releases the GIL)."""
    n = settings.n_ticks(reference.duration) + 1
    p_d, R_d, z_d = reference.sample(settings.dt, n)
    motion_end = _motion_ticks(reference.duration, settings.rate)
    return kernel.run(p_d, R_d, q0, motion_end), pin.SE3(R_d[-1], p_d[-1]), z_d


def _simulate_compiled(
    controller: JtPDController,
    references: Sequence[PoseReference],
    q0: np.ndarray,
    settings: SimulationSettings,
    record: bool,
    stop: EarlyStop | None,
) -> list[Rollout]:
    """The runs of :func:`simulate_batch` through the compiled kernel, spread over
    ``planner._kernel.threads()`` threads, each with its own kernel. A run's numbers
    depend only on its own reference, never on the thread or the other runs."""
    threads = min(_kernel.threads(), len(references))
    kernels = [
        _kernel.kernel_for(controller, settings.rate, settings.substeps, stop, slot=i)
        for i in range(threads)
    ]
    raw: list = [None] * len(references)

    def work(i: int) -> None:
        for b in range(i, len(references), threads):
            raw[b] = _run_compiled(kernels[i], references[b], q0, settings)

    if threads == 1:
        work(0)
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(work, range(threads)))
    robot = controller.robot
    return [
        _finish(robot, r.task, r, settings, qs, vs, taus, diverged, stopped, record, goal, z_d)
        for r, ((qs, vs, taus, diverged, stopped), goal, z_d) in zip(references, raw, strict=True)
    ]


def simulate(
    controller: JtPDController,
    reference: PoseReference,
    q0: np.ndarray,
    settings: SimulationSettings,
    *,
    record: bool = False,
    stop: EarlyStop | None = None,
) -> Rollout:
    """Run the closed loop from rest at ``q0`` over [0, T_f + settle].

    Args:
        controller: the J^T-PD controller (it holds the robot).
        reference: the target pose trajectory.
        q0: start configuration (Pinocchio, size nq).
        settings: rate, substeps and settle time.
        record: also store the measured and reference task coordinates.
        stop: end the run early once a limit violation is certain (see
            :class:`EarlyStop`); ``extra["early_stop"]`` is then True.

    Returns:
        The sampled :class:`Rollout`. A run that diverges stops there and is flagged.
    """
    if _kernel.kernel_for(controller, settings.rate, settings.substeps, stop) is not None:
        return _simulate_compiled(controller, [reference], q0, settings, record, stop)[0]
    robot = controller.robot
    model, data = robot.model, robot.data
    n = settings.n_ticks(reference.duration) + 1
    dt = settings.dt
    substeps = settings.substeps
    h = dt / substeps
    p_d, R_d, z_d = reference.sample(dt, n)
    nv = robot.nv
    qs = np.empty((n, model.nq))
    vs = np.empty((n, nv))
    taus = np.empty((n, nv))
    law = controller.torque_law()
    aba, integrate = pin.aba, pin.integrate
    euclidean = model.nq == model.nv
    watch = _Watch(
        np.array([n - 1]),
        np.array([_motion_ticks(reference.duration, settings.rate)]),
        DIVERGENCE_FACTOR * robot.limits.velocity,
        stop,
    )
    one = np.array([0])
    q = np.array(q0, dtype=float)
    v = np.zeros(nv)
    k0, check_at = 0, min(CHECK_EVERY - 1, n - 1)
    with np.errstate(all="ignore"):
        for k in range(n):
            tau = law(q, v, p_d[k], R_d[k])
            qs[k] = q
            vs[k] = v
            taus[k] = tau
            if k == check_at:
                end, diverged, stopped = watch.check(
                    one, k0, qs[k0 : k + 1, None], vs[k0 : k + 1, None], taus[k0 : k + 1, None]
                )
                if end[0] >= 0 and end[0] <= k:
                    break
                k0, check_at = k + 1, min(k + CHECK_EVERY, n - 1)
            for _ in range(substeps):
                v = v + h * aba(model, data, q, v, tau)
                q = q + h * v if euclidean else integrate(model, q, h * v)
    last = int(end[0]) + 1
    return _finish(
        robot,
        reference.task,
        reference,
        settings,
        qs[:last],
        vs[:last],
        taus[:last],
        bool(diverged[0]),
        bool(stopped[0]),
        record,
        pin.SE3(R_d[-1], p_d[-1]),
        z_d,
    )


def simulate_batch(
    controller: JtPDController,
    references: Sequence[PoseReference],
    q0: np.ndarray,
    settings: SimulationSettings,
    *,
    record: bool = False,
    stop: EarlyStop | None = None,
) -> list[Rollout]:
    """Run several motions of the same robot in lockstep (one per reference).

    Every run follows exactly the steps of :func:`simulate`; the controller and the
    forward dynamics (``pinocchio.abaInParallel``) are evaluated for all runs still
    going at once. Each run's numbers depend only on its own reference, never on
    which other runs share the batch. A run leaves the batch at the first check after
    its end.

    Args:
        controller: the J^T-PD controller (it holds the robot).
        references: the target pose trajectories.
        q0: common start configuration (Pinocchio, size nq).
        settings: rate, substeps and settle time.
        record: also store the measured and reference task coordinates.
        stop: early-stop rule (see :class:`EarlyStop`).

    Returns:
        One :class:`Rollout` per reference, in order.
    """
    robot = controller.robot
    model = robot.model
    B = len(references)
    if B == 0:
        return []
    if _kernel.kernel_for(controller, settings.rate, settings.substeps, stop) is not None:
        return _simulate_compiled(controller, references, q0, settings, record, stop)
    dt = settings.dt
    substeps = settings.substeps
    h = dt / substeps
    nv, nq = robot.nv, model.nq
    ns = np.array([settings.n_ticks(r.duration) + 1 for r in references])
    n_max = int(ns.max())
    P_d = np.empty((n_max, B, 3))
    R_d = np.empty((n_max, B, 3, 3))
    zds = []
    for b, r in enumerate(references):
        p, R, z_d = r.sample(dt, int(ns[b]))
        P_d[: ns[b], b], P_d[ns[b] :, b] = p, p[-1]
        R_d[: ns[b], b], R_d[ns[b] :, b] = R, R[-1]
        zds.append(z_d)
    HQ = np.empty((n_max, B, nq))
    HV = np.empty((n_max, B, nv))
    HT = np.empty((n_max, B, nv))
    watch = _Watch(
        ns - 1,
        np.array([_motion_ticks(r.duration, settings.rate) for r in references]),
        DIVERGENCE_FACTOR * robot.limits.velocity,
        stop,
    )
    pool = controller._model_pool()
    aba, integrate = pin.abaInParallel, pin.integrate
    euclidean = nq == nv
    torque = controller.batch_torque
    rows = np.arange(B)
    full = True
    Q = np.tile(np.asarray(q0, dtype=float), (B, 1))
    V = np.zeros((B, nv))
    out: list[Rollout | None] = [None] * B
    k0, check_at = 0, min(CHECK_EVERY - 1, n_max - 1)
    with np.errstate(all="ignore"):
        for k in range(n_max):
            if full:
                TAU = torque(Q, V, P_d[k], R_d[k])
                HQ[k], HV[k], HT[k] = Q, V, TAU
            else:
                TAU = torque(Q, V, P_d[k, rows], R_d[k, rows])
                HQ[k, rows], HV[k, rows], HT[k, rows] = Q, V, TAU
            if k == check_at:
                sl = slice(k0, k + 1)
                end, diverged, stopped = watch.check(
                    rows, k0, HQ[sl][:, rows], HV[sl][:, rows], HT[sl][:, rows]
                )
                done = (end >= 0) & (end <= k)
                for i in np.flatnonzero(done):
                    b, last = rows[i], int(end[i]) + 1
                    out[b] = _finish(
                        robot,
                        references[b].task,
                        references[b],
                        settings,
                        HQ[:last, b].copy(),
                        HV[:last, b].copy(),
                        HT[:last, b].copy(),
                        bool(diverged[i]),
                        bool(stopped[i]),
                        record,
                        pin.SE3(R_d[ns[b] - 1, b], P_d[ns[b] - 1, b]),
                        zds[b],
                    )
                if done.any():
                    keep = ~done
                    rows, Q, V, TAU = rows[keep], Q[keep], V[keep], TAU[keep]
                    full = False
                    if rows.size == 0:
                        break
                k0, check_at = k + 1, min(k + CHECK_EVERY, n_max - 1)
            for _ in range(substeps):
                # reshape: Pinocchio returns a flat array when nv = 1
                V = V + h * aba(1, pool, Q.T, V.T, TAU.T).reshape(nv, -1).T
                if euclidean:
                    Q = Q + h * V
                else:
                    Q = np.array([integrate(model, Q[i], h * V[i]) for i in range(len(rows))])
    return out  # type: ignore[return-value]
