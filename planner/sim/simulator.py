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
from typing import TYPE_CHECKING

import numpy as np

from planner.control.base import Controller
from planner.reference.pose import PoseReference
from planner.sim.types import (
    Rollout,
    SimulationSettings,
)

if TYPE_CHECKING:
    from planner.sim.backends import Backend


def simulate_batch(
    controller: Controller,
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
        controller: the controller of any law (it holds the robot).
        references: the target pose trajectories.
        q0: common start configuration (Pinocchio, size nq).
        settings: rate, substeps, integrator and settle time.
        backend: ``"auto"``, ``"python"``, ``"compiled"`` or a
            :class:`.backends.Backend` (see :func:`.backends.resolve_backend`).
        **options: ``record`` (also store the measured and reference task coordinates),
            ``stop`` (end a run early once a limit violation is certain, see
            :class:`EarlyStop`; its ``extra["early_stop"]`` is then True) and ``then``
            (called with each run's index and rollout as soon as it is done), as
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
    controller: Controller,
    reference: PoseReference,
    q0: np.ndarray,
    settings: SimulationSettings,
    *,
    backend: Backend | str = "auto",
    **options,
) -> Rollout:
    """One run: :func:`simulate_batch` on a batch of one (same arguments)."""
    return simulate_batch(controller, [reference], q0, settings, backend=backend, **options)[0]
