"""The per-stage torque reading of the Python backend (``PythonBackend(torque="stage")``):
a continuous-time controller, against the project's torque held per tick."""

import pickle

import numpy as np
import pytest

from planner.control.base import Gains
from planner.core.exceptions import ConfigError
from planner.evaluation.problem import PlanningProblem
from planner.model.task_space import TaskSpace
from planner.sim.backends import PythonBackend
from planner.sim.types import SimulationSettings
from tests.conftest import Q0_PAPER


def _final(planar3, torque, rate, substeps=1, integrator="heun", kp=200.0, kd=30.0):
    """Final state (q, v) of the quintic paper task at 1.5 s, no settle."""
    q0 = planar3.q_from_dofs(Q0_PAPER)
    start = planar3.frame_pose(q0)
    task = TaskSpace.create(["x", "y", "rz"], start.rotation)
    goal = task.goal_pose([-1.2, 0.78, 2.618], start)
    problem = PlanningProblem(
        planar3, task, Gains.create(kp, kd, 3), q0, goal, order=5,
        settings=SimulationSettings(rate=rate, substeps=substeps, settle=0.0,
                                    integrator=integrator),
        backend=PythonBackend(torque),
    )
    r = problem.rollout(1.2)
    return np.concatenate([r.q[-1], r.v[-1]])


def test_stage_and_held_torque_differ_by_order_dt(planar3):
    """Both readings at the same plant step h = dt (Heun): their gap halves with the tick
    (O(dt), the zero-order hold's delay of dt / 2), so both tend to the same motion."""
    rates = (500.0, 1000.0, 2000.0)
    gaps = [np.linalg.norm(_final(planar3, "stage", r) - _final(planar3, "hold", r))
            for r in rates]
    assert gaps[0] > 1e-4, gaps  # the readings do differ
    ratios = [gaps[0] / gaps[1], gaps[1] / gaps[2]]
    assert all(1.6 < x < 2.5 for x in ratios), (gaps, ratios)


@pytest.mark.parametrize("integrator, order", [("heun", 2), ("rk4", 4)])
def test_stage_reading_converges_at_the_integrator_order(planar3, integrator, order):
    """With the torque recomputed per stage the closed loop is one smooth ODE, so the
    state converges at the integrator's order as the step shrinks (fixed controller
    rate: substeps 1, 2, 4 against 16)."""
    ref = _final(planar3, "stage", 500.0, 16, integrator)
    err = [np.linalg.norm(_final(planar3, "stage", 500.0, s, integrator) - ref)
           for s in (1, 2, 4)]
    lo, hi = 0.7 * 2**order, 1.4 * 2**order
    ratios = [err[0] / err[1], err[1] / err[2]]
    assert all(lo < x < hi for x in ratios), (err, ratios)


def test_euler_has_one_stage_so_both_readings_agree(planar3):
    """Semi-implicit Euler evaluates the law once per step, at the tick: with one step
    per tick the two readings are the same motion (to the rounding of the targets)."""
    a = _final(planar3, "stage", 500.0, 1, "euler")
    b = _final(planar3, "hold", 500.0, 1, "euler")
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)


def test_the_reading_is_checked_and_pickles():
    with pytest.raises(ConfigError, match="torque reading"):
        PythonBackend("sometimes")
    backend = pickle.loads(pickle.dumps(PythonBackend("stage")))
    assert backend.torque == "stage"
