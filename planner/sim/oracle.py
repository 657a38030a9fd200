"""The closed loop written the plain way: the reference the backends are checked against.

:func:`plain_rollout` is the straightforward per-tick loop, with nothing of the fast
paths, for every law: at every tick the law's oracle step
(:meth:`~planner.control.base.Controller.oracle_torque`: the law written plainly from
docs/modelling.md with Pinocchio's one-state functions, ``pinocchio.log3`` and
``numpy.linalg.pinv``/``inv``, sharing no code with its ``batch_torque``) gives the
torque (a law with state, ``jtc``, carries it from tick to tick:
:meth:`~planner.control.base.Controller.oracle_next_state` once per tick), and the plant
is integrated with ``pinocchio.aba`` and ``pinocchio.integrate``,
the Runge-Kutta method written from its Butcher tableau (:data:`TABLEAUS`). It shares no
code with the laws' batch forms or :mod:`planner.sim.backends`, so it is an
independent oracle for their torque laws and integrator (the law's per-tick inputs,
:meth:`~planner.control.base.Controller.feed`, are the one shared piece). The tests compare every
backend with it (``tests/sim/test_fast_path.py``), and ``scripts/bench.py`` uses it as the
baseline the speed-ups are measured against.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from planner.sim.types import DIVERGENCE_FACTOR, Rollout

# Explicit Runge-Kutta tableaus (A, b) of the integrators of planner.sim.simulator. Stage i
# sees x + h sum_j A[i][j] k_j; the step is x + h sum_i b[i] k_i, with x = (q, v) and
# k = (v, ABA(q, v, tau)). Semi-implicit Euler is not a one-stage explicit method (its
# position update uses the new velocity); it is written out in plain_rollout.
TABLEAUS = {
    "rk4": ([[], [0.5], [0.0, 0.5], [0.0, 0.0, 1.0]], [1 / 6, 1 / 3, 1 / 3, 1 / 6]),
    "heun": ([[], [1.0]], [0.5, 0.5]),
}

if TYPE_CHECKING:
    from planner.evaluation.problem import PlanningProblem


def plain_rollout(problem: PlanningProblem, duration: float) -> Rollout:
    """Simulate ``problem``'s closed loop for motion time ``duration`` in [s], in full.

    The run stops at the first tick with a non-finite torque or a speed beyond
    ``DIVERGENCE_FACTOR`` times its limit (flagged diverged), else covers [0, T_f +
    settle]; no early stop.

    Returns:
        The rollout; joint positions per DOF as :meth:`RobotModel.dofs_from_q` gives
        them (continuous joints are not unwrapped).
    """
    robot, s = problem.robot, problem.settings
    model, data = robot.model, robot.model.createData()
    n = s.n_ticks(duration) + 1
    h = s.h
    reference = problem.reference(duration)
    p_d, R_d, _ = reference.sample(s.dt, n)
    law = problem.controller
    feed = law.feed(reference, s.dt, n)
    v_blowup = DIVERGENCE_FACTOR * robot.limits.velocity
    q, v = problem.q0.copy(), np.zeros(robot.nv)
    Q, V, TAU = np.empty((n, model.nq)), np.empty((n, robot.nv)), np.empty((n, robot.nv))
    last, diverged = n, False
    state = law.initial_state() if law.state_size else None  # the law's own (jtc: I)
    for k in range(n):
        row = {name: x[k] for name, x in feed.items()}
        if state is None:
            tau = law.oracle_torque(model, data, q, v, p_d[k], R_d[k], row)
        else:
            tau = law.oracle_torque(model, data, q, v, p_d[k], R_d[k], row, state=state)
            state = law.oracle_next_state(model, data, q, v, row, state, s.dt)
        Q[k], V[k], TAU[k] = q, v, tau
        if not (np.all(np.isfinite(tau)) and np.all(np.abs(v) < v_blowup)):
            last, diverged = k + 1, True
            break
        if k == n - 1:
            break
        for _ in range(s.substeps):
            if s.integrator == "euler":
                v = v + h * pin.aba(model, data, q, v, tau)
                q = pin.integrate(model, q, h * v)
            else:
                q, v = _runge_kutta(model, data, TABLEAUS[s.integrator], h, q, v, tau)
    Q, V, TAU = Q[:last], V[:last], TAU[:last]
    e_pos = e_rot = float("inf")
    if not diverged:
        goal = pin.SE3(R_d[-1], p_d[-1])
        e_pos, e_rot = problem.task.split_error(robot.frame_pose(Q[-1]), goal)
    return Rollout(np.arange(last) * s.dt, robot.dofs_from_q(Q), V, TAU, duration, diverged,
                   e_pos, e_rot)


def _runge_kutta(model, data, tableau, h: float, q, v, tau):
    """One explicit Runge-Kutta step of h [s] from (q, v) with ``tau`` held."""
    A, b = tableau
    kq, kv = [], []  # stage derivatives: velocities and accelerations
    for row in A:
        dq = h * sum((a * k for a, k in zip(row, kq, strict=True)), np.zeros(model.nv))
        dv = h * sum((a * k for a, k in zip(row, kv, strict=True)), np.zeros(model.nv))
        qi, vi = pin.integrate(model, q, dq), v + dv
        kq.append(vi)
        kv.append(pin.aba(model, data, qi, vi, tau))
    dq = h * sum((c * k for c, k in zip(b, kq, strict=True)), np.zeros(model.nv))
    dv = h * sum((c * k for c, k in zip(b, kv, strict=True)), np.zeros(model.nv))
    return pin.integrate(model, q, dq), v + dv
