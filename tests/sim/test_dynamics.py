"""Physics checks of the model and the integrator."""

import numpy as np
import pinocchio as pin
import pytest

from planner.control.base import Gains
from planner.control.jtpd import JtPDController
from planner.evaluation.problem import PlanningProblem
from planner.model.task_space import TaskSpace
from planner.sim.backends import plant_step
from planner.sim.types import SimulationSettings
from tests.conftest import Q0_PAPER


def test_rnea_inverts_aba(planar3):
    model, data = planar3.model, planar3.model.createData()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = planar3.q_from_dofs(rng.uniform(-2, 2, 3))
        v = rng.uniform(-5, 5, 3)
        tau = rng.uniform(-25, 25, 3)
        a = pin.aba(model, data, q, v, tau)
        np.testing.assert_allclose(pin.rnea(model, data, q, v, a), tau, atol=1e-10)


def test_planar3_moves_in_the_horizontal_plane(planar3):
    """Gravity is along -z and every joint turns about z: G(q) is zero everywhere."""
    data = planar3.model.createData()
    for q in ([0, 0, 0], Q0_PAPER, [2.0, -1.0, 0.5]):
        g = pin.computeGeneralizedGravity(planar3.model, data, planar3.q_from_dofs(q))
        np.testing.assert_allclose(g, 0.0, atol=1e-12)


def test_planar3_mass_and_inertia_follow_table1(planar3):
    masses = [planar3.model.inertias[j].mass for j in range(1, 4)]
    np.testing.assert_allclose(masses, [1.5, 1.2, 1.0])
    for j, (m, L) in enumerate([(1.5, 1.0), (1.2, 0.8), (1.0, 0.6)], start=1):
        inertia = planar3.model.inertias[j]
        np.testing.assert_allclose(inertia.lever, [L / 2, 0, 0])
        np.testing.assert_allclose(inertia.inertia[2, 2], m * L**2 / 12)


def _free_motion(model, q, v, h, duration, integrator="euler"):
    """Zero-torque motion with the planner's step (planner.sim.backends); returns the initial
    energy, the largest energy error and the final (q, v)."""
    data = model.createData()
    tau = np.zeros((1, model.nv))

    def accel(Q, V, T):
        return np.array([pin.aba(model, data, Q[0], V[0], T[0])])

    def advance(Q, dQ):
        return np.array([pin.integrate(model, Q[0], dQ[0])])

    def energy(q, v):
        return pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(
            model, data, q)

    Q, V = q[None], v[None]
    e0, worst = energy(q, v), 0.0
    for _ in range(int(round(duration / h))):
        Q, V = plant_step(integrator, accel, advance, h, Q, V, tau)
        worst = max(worst, abs(energy(Q[0], V[0]) - e0))
    return e0, worst, (Q[0], V[0])


def test_energy_is_conserved_without_torque(planar3):
    """Zero torque, no damping, no gravity, 2 s at the default 1 kHz step: the total
    energy stays within 0.5 % with semi-implicit Euler (bounded error, symplectic) and
    within 1e-7 with RK4, at least 1e4 times closer."""
    q = planar3.q_from_dofs(Q0_PAPER)
    v = np.array([2.0, -3.0, 4.0])
    e0, euler, _ = _free_motion(planar3.model, q, v, 1e-3, 2.0)
    _, rk4, _ = _free_motion(planar3.model, q, v, 1e-3, 2.0, "rk4")
    assert e0 > 1.0
    assert euler < 5e-3 * e0
    assert rk4 < 1e-7 * e0 and rk4 < 1e-4 * euler, (euler / e0, rk4 / e0)


@pytest.mark.parametrize("integrator, order", [("euler", 1), ("heun", 2), ("rk4", 4)])
def test_free_motion_converges_at_the_order_of_the_integrator(planar3, integrator, order):
    """Vertical plane (gravity along -y), a smooth conservative motion: the energy error
    and the final-state error shrink by 2^order per halving of the step (RK4: ~16)."""
    model = pin.Model(planar3.model)
    model.gravity.linear = np.array([0.0, -9.81, 0.0])
    q = planar3.q_from_dofs([0.3, 0.5, -0.4])
    steps = (2e-3, 1e-3, 5e-4)
    runs = [_free_motion(model, q, np.zeros(3), h, 1.0, integrator) for h in steps]
    _, _, (q_ref, v_ref) = _free_motion(model, q, np.zeros(3), steps[-1] / 8, 1.0, integrator)
    energy = [r[1] for r in runs]
    state = [np.linalg.norm(np.concatenate([r[2][0] - q_ref, r[2][1] - v_ref])) for r in runs]
    lo, hi = 0.75 * 2**order, 1.3 * 2**order
    for errors in (energy, state):
        ratios = [errors[0] / errors[1], errors[1] / errors[2]]
        assert all(lo < r < hi for r in ratios), (errors, ratios)


@pytest.mark.parametrize("integrator, order", [("euler", 1), ("heun", 2), ("rk4", 4)])
def test_closed_loop_converges_as_substeps_grow(planar3, backend, integrator, order):
    """The zero-order-hold closed loop at a fixed controller rate converges at the order of
    the integrator in the plant step (the torque is constant within a period, so the
    plant is smooth there): error ratios ~2 per halving for Euler, ~16 for RK4."""
    q0 = planar3.q_from_dofs(Q0_PAPER)
    start = planar3.frame_pose(q0)
    task = TaskSpace.create(["x", "y", "rz"], start.rotation)
    goal = task.goal_pose([-1.2, 0.78, 2.618], start)

    def final_q(substeps):
        problem = PlanningProblem(
            planar3, task, Gains.create(200, 30, 3), q0, goal, order=5,
            settings=SimulationSettings(rate=500, substeps=substeps, settle=0.0,
                                        integrator=integrator),
            backend=backend,
        )
        return problem.rollout(1.5).q[-1]

    ref = final_q(64 if order == 1 else 16)
    err = [np.linalg.norm(final_q(s) - ref) for s in (1, 2, 4)]
    lo, hi = 0.75 * 2**order, 1.3 * 2**order
    assert lo < err[0] / err[1] < hi and lo < err[1] / err[2] < hi, err


def test_controller_torque_matches_eq2_by_hand(planar3):
    """tau = J^T (Kp e - Kd J v) + G computed independently with Pinocchio."""
    q0 = planar3.q_from_dofs(Q0_PAPER)
    start = planar3.frame_pose(q0)
    task = TaskSpace.create(["x", "y", "rz"], start.rotation)
    ctrl = JtPDController(planar3, task, Gains.create([100, 150, 20], [10, 12, 3], 3))
    q = planar3.q_from_dofs([0.4, 0.3, -0.2])
    v = np.array([0.5, -1.0, 2.0])
    target = pin.SE3(pin.exp3(np.array([0, 0, 1.3])), np.array([1.2, 1.0, 0.0]))
    tau = ctrl.compute_torque(q, v, target.translation, target.rotation)
    data = planar3.model.createData()
    pin.framesForwardKinematics(planar3.model, data, q)
    M = data.oMf[planar3.frame_id]
    J6 = pin.computeFrameJacobian(planar3.model, data, q, planar3.frame_id,
                                  pin.LOCAL_WORLD_ALIGNED)
    J = J6[[0, 1, 5]]
    theta = np.arctan2(M.rotation[1, 0], M.rotation[0, 0])
    e = np.array([1.2 - M.translation[0], 1.0 - M.translation[1], 1.3 - theta])
    expected = J.T @ (np.array([100, 150, 20]) * e - np.array([10, 12, 3]) * (J @ v))
    np.testing.assert_allclose(tau, expected, atol=1e-10)


def test_frame_jacobian_matches_finite_differences(planar3):
    q = planar3.q_from_dofs([0.4, 0.3, -0.2])
    J = planar3.frame_jacobian(q)
    p0 = planar3.frame_pose(q)
    h = 1e-7
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = h
        p1 = planar3.frame_pose(pin.integrate(planar3.model, q, dq))
        lin = (p1.translation - p0.translation) / h
        ang = pin.log3(p1.rotation @ p0.rotation.T) / h
        np.testing.assert_allclose(J[:3, k], lin, atol=1e-5)
        np.testing.assert_allclose(J[3:, k], ang, atol=1e-5)


@pytest.mark.parametrize("rate", [1000.0, 500.0])
def test_torque_is_held_between_ticks(planar3, rate, backend):
    q0 = planar3.q_from_dofs(Q0_PAPER)
    start = planar3.frame_pose(q0)
    task = TaskSpace.create(["x", "y", "rz"], start.rotation)
    goal = task.goal_pose([-1.2, 0.78, 2.618], start)
    problem = PlanningProblem(planar3, task, Gains.create(200, 30, 3), q0, goal,
                              settings=SimulationSettings(rate=rate, settle=0.2), backend=backend)
    ro = problem.rollout(1.5)
    np.testing.assert_allclose(np.diff(ro.t), 1.0 / rate)
    assert len(ro.t) == int(round(1.7 * rate)) + 1
